/* `hscara report` and the record reader, end to end, in a real browser.
 *
 * The page is opened by headless Chromium (--dump-dom, with the page's test hook
 * #hs-test=T1,T2, which moves the time slider as a user would, presses play, and writes
 * what was drawn). Truth is the library's own run of the same scenario, in this process:
 *   - at each slider time the drawn frame is the record's row at that time, and the end
 *     effector drawn (the page's forward kinematics of theta1, theta2 and the twist,
 *     mapped back from canvas pixels) is the library's x_ee, y_ee there (1e-6 m: the
 *     record's 9 significant digits); the two times show positions more than 1 cm apart;
 *   - pressing play advances the time;
 *   - every plot has one point per kept row, and its first series' colour is on its canvas;
 *   - no script error.
 * A record with the provenance header (and a non-default arm, so that only its embedded
 * scenario can give the right drawing), a MAT record decimated by --max-rows, and bad
 * inputs (exit 2, no page) are covered too. Without Chromium the browser checks skip
 * with a message. Each browser start is bounded by `timeout`. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "hscara/io.h"
#include "report/record.h"
#include "testutil.h"

static char g_bin[2048];
static char g_dir[64];
static char g_chromium[1024];

static int run(const char *cmd) {
  int st = system(cmd);
  return st != -1 && WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

static int hscara(const char *args) {
  char cmd[8192];
  snprintf(cmd, sizeof cmd, "cd '%s' && '%s' %s >>log.txt 2>>err.txt", g_dir, g_bin, args);
  return run(cmd);
}

static long file_size(const char *path) {
  struct stat st;
  return stat(path, &st) == 0 ? (long)st.st_size : -1;
}

/* The library's run of a built-in scenario with overrides ("k=v;k=v"). */
static hs_experiment *library_run(const char *preset, const char *sets) {
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset(preset, &p), HS_OK);
  hs_error err = {0};
  char buf[512];
  snprintf(buf, sizeof buf, "%s", sets);
  for (char *s = strtok(buf, ";"); s; s = strtok(NULL, ";"))
    assert_int_equal(hs_param_set(&p, s, &err), HS_OK);
  hs_experiment *e = NULL;
  assert_int_equal(hs_experiment_create(&p, &e, &err), HS_OK);
  assert_int_equal(hs_experiment_run(e, &err), HS_OK);
  return e;
}

typedef struct page_result {
  int found, done, errors, nplots;
  long plot_points[16];
  int plot_series[16];
  long plot_inked[16];
  int nframes;
  double frame_req[4], frame_t[4], frame_x[4], frame_y[4];
  long frame_row[4];
  double play_t0, play_t1;
  char first_error[256];
} page_result;

/* Opens dir/index.html#hs-test=times in headless Chromium and parses #hs-test-result. */
static void browse(const char *dir, const char *times, page_result *r) {
  memset(r, 0, sizeof *r);
  char ud[128], dom[256], cmd[4096];
  snprintf(ud, sizeof ud, "%s/chromium-profile-XXXXXX", g_dir);
  assert_non_null(mkdtemp(ud));
  snprintf(dom, sizeof dom, "%s/dom.html", g_dir);
  /* the flags that keep Chromium off the network and quiet on a machine without one */
  snprintf(cmd, sizeof cmd,
           "timeout 90 '%s' --headless --no-sandbox --disable-gpu --disable-quic --no-first-run "
           "--disable-background-networking --disable-component-update --disable-sync "
           "--disable-extensions --user-data-dir='%s' --virtual-time-budget=2000 --dump-dom "
           "'file://%s/%s/index.html#hs-test=%s' >'%s' 2>'%s/chromium.err'",
           g_chromium, ud, g_dir, dir, times, dom, g_dir);
  int rc = run(cmd);
  if (rc != 0) fprintf(stderr, "chromium exited %d (see %s/chromium.err)\n", rc, g_dir);
  assert_int_equal(rc, 0);
  char *s = hs_test_slurp(dom);
  assert_non_null(s);
  char *p = strstr(s, "<pre id=\"hs-test-result\">");
  if (p) {
    r->found = 1;
    p += strlen("<pre id=\"hs-test-result\">");
    char *end = strstr(p, "</pre>");
    if (end) *end = '\0';
    for (char *line = strtok(p, "\n"); line; line = strtok(NULL, "\n")) {
      int k;
      long pts, ink;
      int ser;
      if (sscanf(line, "plots %d", &r->nplots) == 1) continue;
      if (sscanf(line, "plot %d %ld %d %ld", &k, &pts, &ser, &ink) == 4 && k >= 0 && k < 16) {
        r->plot_points[k] = pts;
        r->plot_series[k] = ser;
        r->plot_inked[k] = ink;
      } else if (r->nframes < 4 &&
                 sscanf(line, "frame %lf %ld %lf %lf %lf", &r->frame_req[r->nframes],
                        &r->frame_row[r->nframes], &r->frame_t[r->nframes],
                        &r->frame_x[r->nframes], &r->frame_y[r->nframes]) == 5) {
        r->nframes++;
      } else if (sscanf(line, "play %lf %lf", &r->play_t0, &r->play_t1) == 2) {
      } else if (sscanf(line, "errors %d", &r->errors) == 1) {
      } else if (strncmp(line, "error ", 6) == 0 && !r->first_error[0]) {
        snprintf(r->first_error, sizeof r->first_error, "%s", line + 6);
      } else if (strcmp(line, "done") == 0) {
        r->done = 1;
      }
    }
  }
  free(s);
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", ud);
  run(cmd);
}

/* The row of the record at or before t (the page's rule). */
static long row_at(const hs_record *rec, double t, long stride) {
  long best = 0;
  for (long i = 0; i < rec->nrow; i += stride)
    if (rec->data[i * rec->ncol + HS_REC_T] <= t + 1e-12) best = i;
  return best;
}

/* Every browser check of one page against the library's record. */
static void check_page(const char *dir, const hs_record *rec, double ta, double tb, int nplots,
                       long stride) {
  if (!g_chromium[0]) {
    skip();
    return;
  }
  char times[64];
  snprintf(times, sizeof times, "%g,%g", ta, tb);
  page_result r;
  browse(dir, times, &r);
  assert_true(r.found);
  assert_true(r.done);
  if (r.errors) fprintf(stderr, "script error: %s\n", r.first_error);
  assert_int_equal(r.errors, 0);
  assert_int_equal(r.nplots, nplots);
  long kept = (rec->nrow - 1) / stride + 1 + ((rec->nrow - 1) % stride != 0);
  for (int k = 0; k < r.nplots; ++k) {
    assert_int_equal(r.plot_points[k], kept);
    assert_true(r.plot_series[k] >= 2);
    assert_true(r.plot_inked[k] > 50); /* the first series was drawn */
  }
  assert_int_equal(r.nframes, 2);
  for (int f = 0; f < 2; ++f) {
    long row = row_at(rec, r.frame_req[f], stride);
    const double *d = rec->data + row * rec->ncol;
    assert_int_equal(r.frame_row[f] * stride, row);
    assert_rel(r.frame_t[f], d[HS_REC_T], 1e-9, 1e-12);
    assert_true(fabs(r.frame_x[f] - d[HS_REC_X_EE]) < 1e-6);
    assert_true(fabs(r.frame_y[f] - d[HS_REC_Y_EE]) < 1e-6);
  }
  assert_true(hypot(r.frame_x[1] - r.frame_x[0], r.frame_y[1] - r.frame_y[0]) > 0.01);
  assert_true(r.play_t1 > r.play_t0);
}

static void no_network_references(const char *dir) {
  char path[256];
  snprintf(path, sizeof path, "%s/%s/index.html", g_dir, dir);
  char *s = hs_test_slurp(path);
  assert_non_null(s);
  assert_null(strstr(s, "src=\"http"));
  assert_null(strstr(s, "href=\"http"));
  assert_null(strstr(s, "<link"));
  assert_null(strstr(s, "@import"));
  assert_non_null(strstr(s, "MIT License")); /* the plotting library's licence is inline */
  free(s);
}

static void report_from_scenario(void **state) {
  (void)state;
  assert_int_equal(hscara("report line-compensated --set solver.duration_s=0.3 -o rep_scen"), 0);
  no_network_references("rep_scen");
  hs_experiment *e = library_run("line-compensated", "solver.duration_s=0.3");
  check_page("rep_scen", hs_experiment_record(e), 0.05, 0.2, 6, 1);
  hs_experiment_free(&e);
}

/* A CSV with the provenance header of record format 1, written here from a run's CSV and
 * `hscara params`, for an arm whose joint 1 sits off the column axis. */
static void report_from_record_with_provenance(void **state) {
  (void)state;
  const char *sets = "--set solver.duration_s=0.3 --set plant.arm.base_radius_m=0.12 "
                     "--set plant.arm.base_angle_rad=0.5";
  char args[512];
  snprintf(args, sizeof args, "run arm-step -q -o rec %s", sets);
  assert_int_equal(hscara(args), 0);
  char cmd[8192];
  snprintf(cmd, sizeof cmd, "cd '%s' && '%s' params arm-step %s > rec/scenario.yaml", g_dir, g_bin,
           sets);
  assert_int_equal(run(cmd), 0);
  snprintf(cmd, sizeof cmd,
           "cd '%s' && { printf '# hscara-record 1\\n# version: 0.1.0\\n# commit: unknown\\n"
           "# command: hscara run arm-step\\n# date_utc: 2026-12-16T07:12:03Z\\n"
           "# scenario_name: arm-step\\n# units: t=s theta1=rad x_ee=m torque1=N_m\\n"
           "# scenario:\\n'; sed 's/^/#   /' rec/scenario.yaml; sed '/^#/d' rec/arm-step.csv; } "
           "> rec/prov.csv",
           g_dir);
  assert_int_equal(run(cmd), 0);
  /* the reader: provenance, units (with the '_' for a space), the scenario text */
  char path[256];
  snprintf(path, sizeof path, "%s/rec/prov.csv", g_dir);
  hs_recfile rf;
  hs_error err = {0};
  assert_int_equal(hs_recfile_read(path, &rf, &err), HS_OK);
  assert_int_equal(rf.format, 1);
  assert_string_equal(rf.scenario_name, "arm-step");
  assert_string_equal(rf.date_utc, "2026-12-16T07:12:03Z");
  assert_string_equal(rf.units[hs_recfile_col(&rf, "torque1")], "N m");
  hs_experiment_params p;
  assert_int_equal(hs_scenario_read_string(rf.scenario, "embedded", &p, &err), HS_OK);
  assert_rel(p.plant.arm.base_radius, 0.12, 0, 0);
  hs_recfile_free(&rf);

  assert_int_equal(hscara("report rec/prov.csv -o rep_rec"), 0);
  no_network_references("rep_rec");
  hs_experiment *e = library_run("arm-step", "solver.duration_s=0.3;plant.arm.base_radius_m=0.12;"
                                             "plant.arm.base_angle_rad=0.5");
  check_page("rep_rec", hs_experiment_record(e), 0.03, 0.25, 6, 1);
  hs_experiment_free(&e);
}

/* Decimation, checked in the page's data (the browser checks of the two pages above
 * cover the drawing of kept rows). */
static void report_from_mat_decimated(void **state) {
  (void)state;
  assert_int_equal(hscara("run arm-step -q --format mat -o mat --set solver.duration_s=0.3"), 0);
  assert_int_equal(hscara("report mat/arm-step.mat --max-rows 100 -o rep_mat"), 0);
  hs_experiment *e = library_run("arm-step", "solver.duration_s=0.3");
  const hs_record *rec = hs_experiment_record(e);
  assert_int_equal(rec->nrow, 301);
  char path[256];
  snprintf(path, sizeof path, "%s/rep_mat/index.html", g_dir);
  char *s = hs_test_slurp(path);
  assert_non_null(s);
  /* 301 rows into at most 100: every 4th row, 0, 4, ..., 300, i.e. 76 rows */
  assert_non_null(strstr(s, "\"rows_total\":301,\"stride\":4,"));
  char *d = strstr(s, "\"data\":[");
  assert_non_null(d);
  d = strchr(d + 8, '[');
  long n = 1;
  double last = 0.0;
  for (char *q = d + 1; *q && *q != ']'; ++q)
    if (*q == ',') {
      ++n;
      last = strtod(q + 1, NULL);
    }
  assert_int_equal(n, 76);
  assert_rel(last, rec->data[300 * rec->ncol + HS_REC_T], 1e-12, 0);
  free(s);
  hs_experiment_free(&e);
}

static void bad_inputs_leave_no_page(void **state) {
  (void)state;
  assert_int_equal(hscara("report missing.csv -o rep_bad1"), 2);
  char cmd[512];
  snprintf(cmd, sizeof cmd, "cd '%s' && printf 't,theta1\\n0,1\\n0.001,zz\\n' > bad.csv", g_dir);
  assert_int_equal(run(cmd), 0);
  assert_int_equal(hscara("report bad.csv -o rep_bad2"), 2);
  char *err = NULL;
  char path[256];
  snprintf(path, sizeof path, "%s/err.txt", g_dir);
  err = hs_test_slurp(path);
  assert_non_null(err);
  assert_non_null(strstr(err, "bad.csv:3:7: 'zz' is not a number (column theta1)"));
  free(err);
  assert_int_equal(hscara("report arm-step --set solver.dt_s=-1 -o rep_bad3"), 2);
  for (int k = 1; k <= 3; ++k) {
    snprintf(path, sizeof path, "%s/rep_bad%d/index.html", g_dir, k);
    assert_int_equal(file_size(path), -1);
  }
}

/* The screenshot in docs/report.png comes from here (HSCARA_REPORT_SHOT=PATH). */
static void screenshot(void **state) {
  (void)state;
  if (!g_chromium[0]) {
    skip();
    return;
  }
  const char *out = getenv("HSCARA_REPORT_SHOT");
  char shot[512], ud[128], cmd[4096];
  if (out && *out) snprintf(shot, sizeof shot, "%s", out);
  else snprintf(shot, sizeof shot, "%s/report.png", g_dir);
  snprintf(ud, sizeof ud, "%s/chromium-shot-XXXXXX", g_dir);
  assert_non_null(mkdtemp(ud));
  snprintf(cmd, sizeof cmd,
           "timeout 90 '%s' --headless --no-sandbox --disable-gpu --disable-quic --no-first-run "
           "--disable-background-networking --disable-component-update --disable-sync "
           "--disable-extensions --hide-scrollbars --user-data-dir='%s' "
           "--virtual-time-budget=2000 --window-size=1300,1500 --screenshot='%s' "
           "'file://%s/rep_scen/index.html#t=0.16' >/dev/null 2>&1; rm -rf '%s'",
           g_chromium, ud, shot, g_dir, ud);
  run(cmd);
  FILE *f = fopen(shot, "rb");
  assert_non_null(f);
  unsigned char sig[8];
  assert_int_equal(fread(sig, 1, 8, f), 8);
  fclose(f);
  assert_memory_equal(sig, "\x89PNG\r\n\x1a\n", 8);
  assert_true(file_size(shot) > 20000);
}

int main(void) {
  const char *bin = getenv("HSCARA_BIN");
  snprintf(g_bin, sizeof g_bin, "%s/hscara", bin ? bin : ".");
  snprintf(g_dir, sizeof g_dir, "/tmp/hscara-report-XXXXXX");
  if (!mkdtemp(g_dir)) return 1;
  const char *ch = getenv("HSCARA_CHROMIUM");
  if (ch && ch[0] == '/' && access(ch, X_OK) == 0) snprintf(g_chromium, sizeof g_chromium, "%s", ch);
  else if (access("/usr/bin/chromium", X_OK) == 0) snprintf(g_chromium, sizeof g_chromium, "/usr/bin/chromium");
  if (!g_chromium[0])
    fprintf(stderr, "test_report: Chromium not found (install Debian's chromium, as "
                    "scripts/setup.sh does): the browser checks are skipped\n");
  const char *up = getenv("HSCARA_HAVE_UPLOT");
  if (up && strcmp(up, "0") == 0) {
    fprintf(stderr, "test_report: built without uPlot (npm was missing at configure time): "
                    "hscara report cannot write pages; skipped\n");
    return 0;
  }
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(report_from_scenario),
      cmocka_unit_test(report_from_record_with_provenance),
      cmocka_unit_test(report_from_mat_decimated),
      cmocka_unit_test(bad_inputs_leave_no_page),
      cmocka_unit_test(screenshot),
  };
  int failed = cmocka_run_group_tests(tests, NULL, NULL);
  if (!failed) {
    char cmd[128];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", g_dir);
    run(cmd);
  }
  return failed;
}
