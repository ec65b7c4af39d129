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
 * inputs (exit 2, no page) are covered too.
 * A study's results database (a 2-key grid swept here, with ok, failed and refused
 * cases): the table's every row and cell against the database read with SQLite in this
 * test, the header's units against the library's metrics table, the counts, sorting,
 * pagination and the figures' data in the browser; a capped page; bad databases and an
 * unwritable directory (exit 2, no page).
 * Without Chromium the browser checks skip with a message. Each browser start is bounded
 * by `timeout`. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <sqlite3.h>

#include "hscara/io.h"
#include "hscara/metrics.h"
#include "report/record.h"
#include "report/report.h"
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

/* Opens dir/index.html#fragment in headless Chromium; returns the text of the page's
 * #hs-test-result (malloc'd, the HTML entities of the DOM dump decoded), or NULL when the
 * page wrote none; *whole (if not NULL) the DOM as dumped (malloc'd). */
static char *browse_dom_all(const char *dir, const char *fragment, char **whole) {
  char ud[128], dom[256], cmd[4096];
  snprintf(ud, sizeof ud, "%s/chromium-profile-XXXXXX", g_dir);
  assert_non_null(mkdtemp(ud));
  snprintf(dom, sizeof dom, "%s/dom.html", g_dir);
  /* the flags that keep Chromium off the network and quiet on a machine without one */
  snprintf(cmd, sizeof cmd,
           "timeout 90 '%s' --headless --no-sandbox --disable-gpu --disable-quic --no-first-run "
           "--disable-background-networking --disable-component-update --disable-sync "
           "--disable-extensions --user-data-dir='%s' --virtual-time-budget=2000 --dump-dom "
           "'file://%s/%s/index.html#%s' >'%s' 2>'%s/chromium.err'",
           g_chromium, ud, g_dir, dir, fragment, dom, g_dir);
  int rc = run(cmd);
  if (rc != 0) fprintf(stderr, "chromium exited %d (see %s/chromium.err)\n", rc, g_dir);
  assert_int_equal(rc, 0);
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", ud);
  run(cmd);
  char *s = hs_test_slurp(dom);
  assert_non_null(s);
  const char *tag = "<pre id=\"hs-test-result\">";
  char *p = strstr(s, tag), *out = NULL;
  if (p) {
    p += strlen(tag);
    char *end = strstr(p, "</pre>");
    if (end) *end = '\0';
    out = malloc(strlen(p) + 1);
    assert_non_null(out);
    /* the text's entities as a DOM dump writes them */
    static const char *const ent[][2] = {{"&amp;", "&"}, {"&lt;", "<"}, {"&gt;", ">"},
                                         {"&quot;", "\""}, {"&nbsp;", " "}};
    char *o = out;
    while (*p) {
      size_t k = 0;
      while (k < 5 && strncmp(p, ent[k][0], strlen(ent[k][0])) != 0) ++k;
      if (k < 5) {
        *o++ = ent[k][1][0];
        p += strlen(ent[k][0]);
      } else {
        *o++ = *p++;
      }
    }
    *o = '\0';
  }
  if (whole) *whole = s;
  else free(s);
  return out;
}

static char *browse_dom(const char *dir, const char *fragment) {
  return browse_dom_all(dir, fragment, NULL);
}

/* Opens dir/index.html#hs-test=times in headless Chromium and parses #hs-test-result. */
static void browse(const char *dir, const char *times, page_result *r) {
  memset(r, 0, sizeof *r);
  char fragment[128];
  snprintf(fragment, sizeof fragment, "hs-test=%s", times);
  char *p = browse_dom(dir, fragment), *s = p;
  if (p) {
    r->found = 1;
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

/* The `# commit:` line of a record that `hscara run` writes (malloc'd): the build's
 * provenance by the record writer's path. */
static char *record_commit(void) {
  assert_int_equal(hscara("run rig-p2 -q --set solver.duration_s=0.01 -o rec_commit"), 0);
  char path[256];
  snprintf(path, sizeof path, "%s/rec_commit/rig-p2.csv", g_dir);
  char *s = hs_test_slurp(path);
  assert_non_null(s);
  char *c = strstr(s, "\n# commit: ");
  assert_non_null(c);
  c += strlen("\n# commit: ");
  char *out = strndup(c, strcspn(c, "\n"));
  free(s);
  assert_non_null(out);
  assert_true(out[0] != '\0');
  return out;
}

static void report_from_scenario(void **state) {
  (void)state;
  assert_int_equal(hscara("report line-compensated --set solver.duration_s=0.3 -o rep_scen"), 0);
  no_network_references("rep_scen");
  /* the page's provenance has the commit a record of the same run would carry (it said
   * "commit: not recorded") */
  char *commit = record_commit(), want[256], path[256];
  snprintf(want, sizeof want, "\"commit\":\"%s\"", commit);
  snprintf(path, sizeof path, "%s/rep_scen/index.html", g_dir);
  char *page = hs_test_slurp(path);
  assert_non_null(page);
  if (!strstr(page, want)) fprintf(stderr, "the page lacks %s\n", want);
  assert_non_null(strstr(page, want));
  free(page);
  free(commit);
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

/* Boxes [x0, y0, x1, y1] overlap (by more than a pixel's rounding). */
static int boxes_overlap(const double *a, const double *b) {
  return fmin(a[2], b[2]) - fmax(a[0], b[0]) > 0.5 && fmin(a[3], b[3]) - fmax(a[1], b[1]) > 0.5;
}

/* The top view's labels, the pressures' unit and a decimated page's wording, on the
 * deboning cycle, whose end effector works right under the twist dial (where "end
 * effector" was drawn over the dial's value):
 *   - at every frame asked for, each label lies on the 560 px canvas, next to its anchor,
 *     clear of the dial, the legend, the caption and the other labels;
 *   - the chamber pressures are plotted in MPa: the drawn value is the record's / 1e6;
 *   - every 3rd row kept reads "every 3rd", not "every 3th". */
static void report_labels_units_and_ordinals(void **state) {
  (void)state;
  if (!g_chromium[0]) {
    skip();
    return;
  }
  assert_int_equal(hscara("report deboning --set solver.duration_s=0.3 --max-rows 120 -o rep_lab"),
                   0);
  hs_experiment *e = library_run("deboning", "solver.duration_s=0.3");
  const hs_record *rec = hs_experiment_record(e);
  assert_int_equal(rec->nrow, 301); /* 301 rows into at most 120: every 3rd */
  char *dom = NULL;
  char *text = browse_dom_all("rep_lab", "hs-test=0,0.03,0.06,0.09,0.12,0.15,0.18,0.21,0.24,0.27,0.3",
                              &dom);
  assert_non_null(text);
  assert_non_null(dom);
  assert_non_null(strstr(dom, "every 3rd of 301 rows"));
  assert_non_null(strstr(dom, "(every 3rd in this page)"));
  assert_null(strstr(dom, "every 3th"));
  double over[8][4];
  int nover = 0, nlab = 0, frames = 0;
  double lab[8][4];
  long lab_frame = -1;
  int pressure_checked = 0;
  for (char *line = strtok(text, "\n"); line; line = strtok(NULL, "\n")) {
    double b[6];
    long fr;
    int k, n;
    char name[64];
    if (nover < 8 && sscanf(line, "overlay %lf %lf %lf %lf %63s", &over[nover][0], &over[nover][1],
                            &over[nover][2], &over[nover][3], name) == 5) {
      ++nover;
    } else if (sscanf(line, "label %ld %lf %lf %lf %lf %lf %lf %n", &fr, &b[0], &b[1], &b[2],
                      &b[3], &b[4], &b[5], &n) == 7) {
      if (fr != lab_frame) {
        lab_frame = fr;
        nlab = 0;
        ++frames;
      }
      const char *what = line + n;
      /* on the canvas, beside its anchor (within the clearance of the largest label, the
       * column's, and the label's own size) */
      if (!(b[0] >= 0 && b[1] >= 0 && b[2] <= 560 && b[3] <= 560))
        fprintf(stderr, "frame %ld: '%s' off the canvas\n", fr, what);
      assert_true(b[0] >= 0 && b[1] >= 0 && b[2] <= 560 && b[3] <= 560);
      assert_true(b[4] >= b[0] - 60 && b[4] <= b[2] + 60 && b[5] >= b[1] - 60 && b[5] <= b[3] + 60);
      for (int o = 0; o < nover; ++o) {
        if (boxes_overlap(b, over[o])) fprintf(stderr, "frame %ld: '%s' over an overlay\n", fr, what);
        assert_false(boxes_overlap(b, over[o]));
      }
      for (int o = 0; o < nlab; ++o) {
        if (boxes_overlap(b, lab[o])) fprintf(stderr, "frame %ld: '%s' over a label\n", fr, what);
        assert_false(boxes_overlap(b, lab[o]));
      }
      if (nlab < 8) memcpy(lab[nlab++], b, sizeof lab[0]);
    } else if (sscanf(line, "value %d %ld %lf %63s", &k, &fr, &b[0], name) == 4 && k == 1) {
      /* plot 1: the chamber pressures, pa1 first */
      assert_string_equal(name, "MPa");
      assert_rel(b[0], rec->data[fr * 3 * rec->ncol + HS_REC_PA1] * 1e-6, 1e-8, 1e-12);
      pressure_checked = 1;
    }
  }
  assert_int_equal(nover, 3); /* the hook writes them before the frames */
  assert_int_equal(frames, 11);
  assert_true(pressure_checked);
  free(text);
  free(dom);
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

/* ------------------------------------------------------------ study databases */

/* A 2-key grid of 12 short runs (0.2 s): joint 1's gain times the integrator's step,
 * whose last two values make an input error (the output interval is not a multiple of
 * 3e-5 s) and a failed run (0.01 s is too long for RK4); the metrics include one that is
 * infinite in some cases (t_reach) and one that is the same in every case. */
static const char *k_study = "name: report-grid\n"
                             "scenario: rig-p2\n"
                             "set:\n"
                             "  solver.duration_s: 0.2\n"
                             "  solver.output_interval_s: 0.01\n"
                             "grid:\n"
                             "  keys:\n"
                             "    control.joint1.kp: [4, 6, 8]\n"
                             "    solver.dt_s: [1e-5, 2e-5, 3e-5, 1e-2]\n"
                             "metrics: [peak_torque1, t_reach, hydraulic_energy, max_path_dev]\n";

/* grid.db in the scratch directory, swept once. */
static void study_db(void) {
  static int made;
  if (made) return;
  char path[256];
  snprintf(path, sizeof path, "%s/grid.yaml", g_dir);
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  fputs(k_study, f);
  fclose(f);
  assert_int_equal(hscara("sweep grid.yaml -o grid.db -q -j 2"), 0);
  made = 1;
}

static sqlite3 *open_db(const char *name) {
  char path[256];
  snprintf(path, sizeof path, "%s/%s", g_dir, name);
  sqlite3 *db = NULL;
  assert_int_equal(sqlite3_open_v2(path, &db, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
  return db;
}

static double query_double(sqlite3 *db, const char *sql) {
  sqlite3_stmt *st;
  assert_int_equal(sqlite3_prepare_v2(db, sql, -1, &st, NULL), SQLITE_OK);
  assert_int_equal(sqlite3_step(st), SQLITE_ROW);
  double v = sqlite3_column_type(st, 0) == SQLITE_NULL ? NAN : sqlite3_column_double(st, 0);
  sqlite3_finalize(st);
  return v;
}

/* The database's value as the page's cell writes it: "" for NULL, "inf" for an infinite
 * REAL; a number equal to the double (the page keeps 17 digits). */
static void expect_cell(sqlite3_stmt *st, int c, const char *cell) {
  const int type = sqlite3_column_type(st, c);
  if (type == SQLITE_NULL) {
    assert_string_equal(cell, "");
  } else if (type == SQLITE_TEXT) {
    char want[1024];
    snprintf(want, sizeof want, "%s", (const char *)sqlite3_column_text(st, c));
    for (char *q = want; *q; ++q)
      if (*q == '\t' || *q == '\n' || *q == '\r') *q = ' ';
    assert_string_equal(cell, want);
  } else {
    const double v = sqlite3_column_double(st, c);
    if (isinf(v)) {
      assert_string_equal(cell, v > 0 ? "inf" : "-inf");
    } else {
      char *end;
      double got = strtod(cell, &end);
      if (*end || end == cell || got != v)
        print_error("column %s: page '%s', database %.17g\n", sqlite3_column_name(st, c), cell, v);
      assert_true(*end == '\0' && end != cell);
      assert_true(got == v);
    }
  }
}

/* Splits line at tabs into cells (in place); returns the count. */
static int split_tabs(char *line, char **cells, int cap) {
  int n = 0;
  for (char *q = line;; ++q) {
    if (n < cap) cells[n] = q;
    ++n;
    q = strchr(q, '\t');
    if (!q) break;
    *q = '\0';
  }
  return n;
}

/* The page's table against the database, read here with SQLite: one row per case in
 * the order of id, over every page (5 rows a page: 3 pages), each cell the database's
 * value; the header names every key and metric with its unit (the metrics' from the
 * library's metrics table); the counts by status; sorting by the first metric; every
 * figure with data on its canvas; no script error. */
static void report_from_study_database(void **state) {
  (void)state;
  study_db();
  assert_int_equal(hscara("report grid.db -o rep_study"), 0);
  no_network_references("rep_study");
  if (!g_chromium[0]) {
    skip();
    return;
  }
  char *text = browse_dom("rep_study", "hs-test&page=5");
  assert_non_null(text);
  sqlite3 *db = open_db("grid.db");
  /* the table's columns: id, status, the keys, the metrics, message */
  char want[64][160];
  int nwant = 0;
  snprintf(want[nwant++], sizeof want[0], "id");
  snprintf(want[nwant++], sizeof want[0], "status");
  sqlite3_stmt *st;
  assert_int_equal(sqlite3_prepare_v2(db, "SELECT name, unit FROM keys ORDER BY idx", -1, &st, NULL),
                   SQLITE_OK);
  char select[2048] = "SELECT id, status";
  int nkeys = 0, nmetrics = 0;
  while (sqlite3_step(st) == SQLITE_ROW) {
    const char *name = (const char *)sqlite3_column_text(st, 0);
    snprintf(want[nwant++], sizeof want[0], "%s (%s)", name, sqlite3_column_text(st, 1));
    snprintf(select + strlen(select), sizeof select - strlen(select), ", \"%s\"", name);
    ++nkeys;
  }
  sqlite3_finalize(st);
  assert_int_equal(nkeys, 2);
  char metric[8][64];
  assert_int_equal(sqlite3_prepare_v2(db, "SELECT name FROM metrics ORDER BY idx", -1, &st, NULL),
                   SQLITE_OK);
  while (sqlite3_step(st) == SQLITE_ROW) {
    const char *name = (const char *)sqlite3_column_text(st, 0);
    const hs_metric_info *mi = hs_metric_at(hs_metric_index(name));
    assert_non_null(mi); /* every metric of this study is in the library's table */
    snprintf(want[nwant++], sizeof want[0], "%s (%s)", name, mi->unit);
    snprintf(metric[nmetrics++], sizeof metric[0], "%s", name);
    snprintf(select + strlen(select), sizeof select - strlen(select), ", \"%s\"", name);
  }
  sqlite3_finalize(st);
  assert_int_equal(nmetrics, 4);
  snprintf(want[nwant++], sizeof want[0], "message");
  strcat(select, ", message FROM cases ORDER BY id");

  const long ncases = (long)query_double(db, "SELECT count(*) FROM cases");
  assert_int_equal(ncases, 12);
  assert_int_equal(sqlite3_prepare_v2(db, select, -1, &st, NULL), SQLITE_OK);
  int counts_seen = 0, header_seen = 0, pages = -1, done = 0, errors = -1, nplots = -1;
  int plots_checked = 0, sorted = 0;
  long rows = 0, page_rows = 0;
  for (char *line = strtok(text, "\n"); line; line = strtok(NULL, "\n")) {
    long ok, failed, input, stored;
    int k, pg, series, nonnull;
    long points, ink;
    char *cells[64];
    if (sscanf(line, "counts %ld %ld %ld %ld", &ok, &failed, &input, &stored) == 4) {
      assert_int_equal(ok, (long)query_double(db, "SELECT count(*) FROM cases WHERE status = 'ok'"));
      assert_int_equal(failed, (long)query_double(db, "SELECT count(*) FROM cases WHERE status = 'failed'"));
      assert_int_equal(input, (long)query_double(db, "SELECT count(*) FROM cases WHERE status = 'input'"));
      assert_int_equal(ok, 6);
      assert_int_equal(failed, 3);
      assert_int_equal(input, 3);
      assert_int_equal(stored, ncases);
      counts_seen = 1;
    } else if (strncmp(line, "header\t", 7) == 0) {
      int n = split_tabs(line + 7, cells, 64);
      assert_int_equal(n, nwant);
      for (int c = 0; c < n; ++c) assert_string_equal(cells[c], want[c]);
      header_seen = 1;
    } else if (sscanf(line, "pages %d", &pages) == 1) {
      assert_int_equal(pages, 3);
    } else if (sscanf(line, "page %d %ld", &pg, &page_rows) == 2) {
      assert_int_equal(page_rows, pg < 2 ? 5 : 2);
    } else if (strncmp(line, "row\t", 4) == 0) {
      int n = split_tabs(line + 4, cells, 64);
      assert_int_equal(n, nwant);
      assert_int_equal(sqlite3_step(st), SQLITE_ROW); /* one row per case, by id */
      for (int c = 0; c < n; ++c) expect_cell(st, c, cells[c]);
      ++rows;
    } else if (strncmp(line, "sorted ", 7) == 0) {
      /* ascending, then descending by the first metric: the extremes of the ok cases */
      char sql[256];
      const int asc = strncmp(line + 7, "asc ", 4) == 0;
      snprintf(sql, sizeof sql, "SELECT %s(\"%s\") FROM cases WHERE status = 'ok'",
               asc ? "min" : "max", metric[0]);
      assert_true(strtod(line + (asc ? 11 : 12), NULL) == query_double(db, sql));
      ++sorted;
    } else if (sscanf(line, "plots %d", &nplots) == 1) {
      /* the metrics that vary over the ok cases (t_reach among its finite values, not
       * max_path_dev), each against both keys */
      assert_int_equal(nplots, 3 * nkeys);
    } else if (sscanf(line, "plot %d %ld %d %d %ld", &k, &points, &series, &nonnull, &ink) == 5) {
      /* against the gain: 3 gains, one line for each step; against the step: 4 steps,
       * one line for each gain; ok cases only */
      const int against_kp = k % 2 == 0;
      assert_int_equal(points, against_kp ? 3 : 4);
      assert_int_equal(series, against_kp ? 4 : 3);
      assert_int_equal(nonnull, k / 2 == 1 ? 4 : 6); /* t_reach: infinite for kp = 4 */
      if (ink <= 20) print_error("plot %d: %ld pixels of its colour\n", k, ink);
      assert_true(ink > 20);
      ++plots_checked;
    } else if (sscanf(line, "errors %d", &errors) == 1) {
    } else if (strncmp(line, "error ", 6) == 0) {
      fprintf(stderr, "script error: %s\n", line + 6);
    } else if (strcmp(line, "done") == 0) {
      done = 1;
    }
  }
  assert_int_equal(sqlite3_step(st), SQLITE_DONE);
  sqlite3_finalize(st);
  sqlite3_close(db);
  free(text);
  assert_true(counts_seen && header_seen && done);
  assert_int_equal(rows, ncases);
  assert_int_equal(sorted, 2);
  assert_int_equal(plots_checked, nplots);
  assert_int_equal(errors, 0);
}

/* A study larger than --max-rows keeps every k-th case, and says so. */
static void report_from_study_capped(void **state) {
  (void)state;
  study_db();
  assert_int_equal(hscara("report grid.db --max-rows 4 -o rep_study_cap"), 0);
  char path[256];
  snprintf(path, sizeof path, "%s/rep_study_cap/index.html", g_dir);
  char *s = hs_test_slurp(path);
  assert_non_null(s);
  /* 12 cases into at most 4: every 3rd, ids 0, 3, 6, 9; the counts over all 12 */
  assert_non_null(strstr(s, "\"cases_total\":12,\"stride\":3,"));
  assert_non_null(strstr(s, "\"id\":[0,3,6,9]"));
  assert_non_null(strstr(s, "\"counts\":{\"ok\":6,\"failed\":3,\"input\":3,\"stored\":12}"));
  free(s);
}

static long count_entries(const char *sub) {
  char cmd[512];
  snprintf(cmd, sizeof cmd, "test -z \"$(ls -A '%s/%s' 2>/dev/null)\"", g_dir, sub);
  return run(cmd) == 0 ? 0 : 1;
}

/* A missing database, a file that is not SQLite, an SQLite file that is not a study and
 * an unwritable directory: exit 2, a message naming the file, no page and no temporary
 * file left. */
static void study_bad_inputs_leave_no_page(void **state) {
  (void)state;
  study_db();
  char cmd[1024], path[256];
  snprintf(cmd, sizeof cmd, "cd '%s' && : > err.txt && printf 'name: x\\n' > text.db && "
                            "printf 'x' > afile", g_dir);
  assert_int_equal(run(cmd), 0);
  snprintf(path, sizeof path, "%s/foreign.db", g_dir);
  sqlite3 *db = NULL;
  assert_int_equal(sqlite3_open(path, &db), SQLITE_OK);
  assert_int_equal(sqlite3_exec(db, "CREATE TABLE t(x); INSERT INTO t VALUES(1);", NULL, NULL, NULL),
                   SQLITE_OK);
  sqlite3_close(db);
  static const struct { const char *args, *dir, *message; } bad[] = {
      {"report missing.db -o rep_sbad1", "rep_sbad1",
       "hscara: report: missing.db: cannot open: No such file or directory"},
      {"report text.db -o rep_sbad2", "rep_sbad2", "hscara: report: text.db: not an SQLite database"},
      {"report foreign.db -o rep_sbad3", "rep_sbad3",
       "hscara: report: foreign.db: not an hscara results database"},
      {"report grid.db -o afile/rep", "afile/rep",
       "hscara: report: afile/rep: cannot create the directory: Not a directory"},
      {"report grid.db --set solver.dt_s=1e-5 -o rep_sbad5", "rep_sbad5",
       "--set applies to scenarios, not to the study database grid.db"},
  };
  for (size_t k = 0; k < sizeof bad / sizeof bad[0]; ++k) {
    assert_int_equal(hscara(bad[k].args), 2);
    snprintf(path, sizeof path, "%s/err.txt", g_dir);
    char *err = hs_test_slurp(path);
    assert_non_null(err);
    if (!strstr(err, bad[k].message)) print_error("'%s' lacks '%s'\n", err, bad[k].message);
    assert_non_null(strstr(err, bad[k].message));
    free(err);
    snprintf(cmd, sizeof cmd, "cd '%s' && : > err.txt", g_dir);
    assert_int_equal(run(cmd), 0);
    assert_int_equal(count_entries(bad[k].dir), 0); /* no page, no temporary file */
  }
  /* an existing page is not replaced by a failed report */
  assert_int_equal(hscara("report grid.db -o rep_keep"), 0);
  snprintf(path, sizeof path, "%s/rep_keep/index.html", g_dir);
  const long before = file_size(path);
  assert_true(before > 0);
  assert_int_equal(hscara("report foreign.db -o rep_keep"), 2);
  assert_int_equal(file_size(path), before);
}

/* A screenshot of page (a report's directory and fragment) into the file env names, or
 * into the scratch directory; checked to be a PNG of some substance. */
static void take_screenshot(const char *page, const char *env, const char *size) {
  const char *out = getenv(env);
  char shot[512], ud[128], cmd[4096];
  if (out && *out) snprintf(shot, sizeof shot, "%s", out);
  else snprintf(shot, sizeof shot, "%s/%s.png", g_dir, env);
  snprintf(ud, sizeof ud, "%s/chromium-shot-XXXXXX", g_dir);
  assert_non_null(mkdtemp(ud));
  snprintf(cmd, sizeof cmd,
           "timeout 90 '%s' --headless --no-sandbox --disable-gpu --disable-quic --no-first-run "
           "--disable-background-networking --disable-component-update --disable-sync "
           "--disable-extensions --hide-scrollbars --user-data-dir='%s' "
           "--virtual-time-budget=2000 --window-size=%s --screenshot='%s' "
           "'file://%s/%s' >/dev/null 2>&1; rm -rf '%s'",
           g_chromium, ud, size, shot, g_dir, page, ud);
  run(cmd);
  FILE *f = fopen(shot, "rb");
  assert_non_null(f);
  unsigned char sig[8];
  assert_int_equal(fread(sig, 1, 8, f), 8);
  fclose(f);
  assert_memory_equal(sig, "\x89PNG\r\n\x1a\n", 8);
  assert_true(file_size(shot) > 20000);
}

/* The screenshots in docs/report.png and docs/report-study.png come from here
 * (HSCARA_REPORT_SHOT=PATH, HSCARA_REPORT_STUDY_SHOT=PATH). */
static void screenshot(void **state) {
  (void)state;
  if (!g_chromium[0]) {
    skip();
    return;
  }
  take_screenshot("rep_scen/index.html#t=0.16", "HSCARA_REPORT_SHOT", "1300,1500");
  take_screenshot("rep_study/index.html#page=6", "HSCARA_REPORT_STUDY_SHOT", "1300,1500");
}

/* hscara issue 21: the report's summary rows were named apart from the metrics table
 * (max_path_deviation, max_dev_x, ...): now they are the table, in its order, and the
 * record-computed rows of the same quantities take its names (the record's gauge
 * pressures reported absolute, as the table's min_chamber_pressure is). */
static void report_metrics_are_the_table(void **state) {
  (void)state;
  assert_true(hs_metric_count() <= HS_REPORT_MAX_METRICS);
  hs_summary s;
  memset(&s, 0, sizeof s);
  s.max_dev = 1.5e-3;
  s.sim_time = 2.0;
  hs_report_metric rows[HS_REPORT_MAX_METRICS];
  int n = hs_report_metrics_from_summary(&s, 4.0, rows);
  assert_int_equal(n, hs_metric_count());
  for (int i = 0; i < n; ++i) {
    assert_string_equal(rows[i].name, hs_metric_at(i)->name);
    assert_string_equal(rows[i].unit, hs_metric_at(i)->unit);
  }
  assert_true(rows[hs_metric_index("max_path_dev")].value == 1.5e-3);
  assert_rel(rows[hs_metric_index("realtime_factor")].value, 0.5, 1e-15, 0.0);
  for (int i = 0; i < n; ++i) assert_true(strcmp(rows[i].name, "max_path_deviation") != 0);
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
      cmocka_unit_test(report_labels_units_and_ordinals),
      cmocka_unit_test(bad_inputs_leave_no_page),
      cmocka_unit_test(report_from_study_database),
      cmocka_unit_test(report_from_study_capped),
      cmocka_unit_test(study_bad_inputs_leave_no_page),
      cmocka_unit_test(screenshot),
      cmocka_unit_test(report_metrics_are_the_table),
  };
  int failed = cmocka_run_group_tests(tests, NULL, NULL);
  if (!failed) {
    char cmd[128];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", g_dir);
    run(cmd);
  }
  return failed;
}
