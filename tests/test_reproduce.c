/* The reproduction of the papers' results (include/hscara/reproduce.h):
 *   - the rows the calibration declares as met (k_expected_pass below) are within
 *     HS_REPRO_TOL of the published values;
 *   - structure, whatever the calibration: every row id present in order, the CSV's exact
 *     header and one line a row, sizing.csv and every figure written as PNG, no temporary
 *     files left, groups not run reported "not available", R10's qualitative pass
 *     consistent, a bad output directory rejected before anything runs (no files);
 *   - the sizing criterion on known data;
 *   - `hscara reproduce --help`, a bad option and a bad output directory via the CLI.
 * Release runs the full reproduction; under AddressSanitizer (slow) the sizing sweep is
 * cut to 2 points (the envelope and every other row still run). */
#define _POSIX_C_SOURCE 200809L
#include <dirent.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "hscara/reproduce.h"
#include "testutil.h"

/* Rows the calibration meets: each must stay within HS_REPRO_TOL. The lead extends this
 * list as calibration proceeds (docs/reproduce.md, "Status"). */
static const char *const k_expected_pass[] = {
    "R1.p1",     "R1.p2",      "R1.p3",
    "R2.p1",     "R2.p3",
    "R3.sim.p1", "R3.sim.p3",
    "R3.exp.p1", "R3.exp.p2",  "R3.exp.p3",
    "R4.t1max",  "R4.t1max_time", "R4.t1_zero", "R4.t1rev",  "R4.t1rev_time",
    "R5.t2max",  "R5.t2rev",   "R5.t2rev_time",
    "R8.conv",   "R9.conv.x",  "R9.conv.y",
    /* within tolerance too but left out: R7 (the sweep is cut to 2 points under ASan, and
     * the settling-time criterion is jumpy: see docs/reproduce.md). The rows outside
     * tolerance are explained in docs/findings.md. */
    NULL};

static const char *const k_figures[] = {
    "fig000_13_twist.png", "fig000_14_joint1.png", "fig000_15_joint2.png", "fig000_16_x.png",
    "fig000_17_y.png",     "fig000_18_path.png",   "fig001_03_speed.png",  "fig001_04_torque.png",
    "fig001_07_rig.png",   "sizing_speed_dm.png",  "sizing_torque_dm.png", NULL};

#if defined(__SANITIZE_ADDRESS__)
#define HS_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define HS_TEST_ASAN 1
#endif
#endif


static char g_dir[64];
static hs_repro_result g_res;
static int g_rc;

static int count_entries(const char *dir, const char *containing) {
  DIR *d = opendir(dir);
  if (!d) return -1;
  int n = 0;
  struct dirent *e;
  while ((e = readdir(d)) != NULL) {
    if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0) continue;
    if (!containing || strstr(e->d_name, containing)) ++n;
  }
  closedir(d);
  return n;
}

static void remove_tree(const char *dir) {
  DIR *d = opendir(dir);
  if (!d) return;
  struct dirent *e;
  char path[512];
  while ((e = readdir(d)) != NULL) {
    if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0) continue;
    snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
    remove(path);
  }
  closedir(d);
  rmdir(dir);
}

static int setup(void **state) {
  (void)state;
  snprintf(g_dir, sizeof g_dir, "/tmp/hs_test_repro_XXXXXX");
  if (!mkdtemp(g_dir)) return -1;
  hs_repro_options o;
  hs_repro_options_default(&o);
  o.out_dir = g_dir;
#ifdef HS_TEST_ASAN
  o.sweep_points = 2;
#endif
  hs_error err = {0};
  g_rc = hs_reproduce(&o, &g_res, &err);
  if (g_rc != HS_OK) fprintf(stderr, "hs_reproduce: %s\n", err.msg);
  return 0;
}

static int teardown(void **state) {
  (void)state;
  hs_repro_result_free(&g_res);
  remove_tree(g_dir);
  return 0;
}

static void test_runs_without_failure(void **state) {
  (void)state;
  assert_int_equal(g_rc, HS_OK);
  assert_int_equal(g_res.failures, 0);
}

static void test_every_row_present_in_order(void **state) {
  (void)state;
  const char *const *ids = hs_repro_row_ids();
  int n = 0;
  while (ids[n]) ++n;
  assert_int_equal(g_res.nrows, n);
  assert_true(n >= 36);
  int npass = 0;
  for (int i = 0; i < n; ++i) {
    assert_string_equal(g_res.rows[i].id, ids[i]);
    assert_ptr_equal(hs_repro_find(&g_res, ids[i]), &g_res.rows[i]);
    assert_non_null(g_res.rows[i].unit);
    assert_null(strchr(g_res.rows[i].quantity, ','));
    npass += g_res.rows[i].pass;
    if (g_res.rows[i].pass) assert_true(g_res.rows[i].available);
  }
  assert_int_equal(npass, g_res.npass);
  static const char *const must[] = {
      "R1.p1", "R1.p2", "R1.p3", "R2.p1", "R2.p2", "R2.p3", "R3.sim.p1", "R3.sim.p2",
      "R3.sim.p3", "R3.exp.p1", "R3.exp.p2", "R3.exp.p3", "R4.t1max", "R4.t1max_time",
      "R4.t1_zero", "R4.t1rev", "R4.t1rev_time", "R5.t2max", "R5.t2max_time", "R5.t2rev",
      "R5.t2rev_time", "R6.avg_speed", "R6.peak_speed", "R6.joint1_speed",
      "R6.joint2_speed", "R6.torque1", "R6.torque2", "R7.displacement", "R8.conv",
      "R8.comp", "R9.conv.x", "R9.conv.y", "R9.comp.x", "R9.comp.y", "R10.conv",
      "R10.comp", NULL};
  for (int i = 0; must[i]; ++i) assert_non_null(hs_repro_find(&g_res, must[i]));
}

static void test_expected_rows_within_tolerance(void **state) {
  (void)state;
  int bad = 0;
  for (int i = 0; k_expected_pass[i]; ++i) {
    const hs_repro_row *w = hs_repro_find(&g_res, k_expected_pass[i]);
    assert_non_null(w);
    if (!w->available || !(fabs(w->rel_error) <= HS_REPRO_TOL)) {
      fprintf(stderr, "%s (%s): published %g, simulated %g %s, deviation %+.1f %% (%s)\n",
              w->id, w->quantity, w->published, w->simulated, w->unit, 100.0 * w->rel_error,
              w->note);
      ++bad;
    }
  }
  assert_int_equal(bad, 0);
}

static void test_row_consistency(void **state) {
  (void)state;
  for (int i = 0; i < g_res.nrows; ++i) {
    const hs_repro_row *w = &g_res.rows[i];
    if (!w->available || !isfinite(w->published)) continue;
    if (isfinite(w->simulated)) {
      assert_rel(w->rel_error, (w->simulated - w->published) / w->published, 1e-12, 1e-12);
      assert_int_equal(w->pass, fabs(w->rel_error) <= HS_REPRO_TOL);
    }
  }
  /* R10: qualitative, both rows carry the same verdict: comp settles and sooner */
  const hs_repro_row *c = hs_repro_find(&g_res, "R10.conv"), *m = hs_repro_find(&g_res, "R10.comp");
  assert_int_equal(c->pass, m->pass);
  if (c->available && m->available)
    assert_int_equal(m->pass, isfinite(m->simulated) && m->simulated < c->simulated);
  /* the sweep and the envelope */
  assert_true(g_res.nenvelope >= 5);
  assert_true(g_res.nsweep >= 2);
  assert_rel(g_res.envelope[g_res.nenvelope - 1].displacement, 1.13, 1e-12, 0.0);
  for (int k = 1; k < g_res.nenvelope; ++k)
    assert_true(g_res.envelope[k].displacement > g_res.envelope[k - 1].displacement);
}

/* The file's text (at most n - 1 bytes) into buf; "" if it cannot be read. */
static void slurp(const char *path, char *buf, size_t n) {
  size_t used = 0;
  buf[0] = '\0';
  FILE *f = fopen(path, "r");
  if (!f) return;
  while (used + 1 < n && fgets(buf + used, (int)(n - used), f)) used += strlen(buf + used);
  fclose(f);
}

static void test_files_written(void **state) {
  (void)state;
  char path[256], buf[1 << 14];
  snprintf(path, sizeof path, "%s/reproduce.csv", g_dir);
  slurp(path, buf, sizeof buf);
  const char *header = "id,quantity,published,simulated,unit,rel_error,pass\n";
  assert_memory_equal(buf, header, strlen(header));
  int lines = 0;
  for (const char *s = buf; *s; ++s) lines += *s == '\n';
  assert_int_equal(lines, 1 + g_res.nrows);
  /* each data line starts with its row id */
  const char *line = strchr(buf, '\n') + 1;
  for (int i = 0; i < g_res.nrows; ++i) {
    size_t len = strlen(g_res.rows[i].id);
    assert_memory_equal(line, g_res.rows[i].id, len);
    assert_int_equal(line[len], ',');
    line = strchr(line, '\n') + 1;
  }
  snprintf(path, sizeof path, "%s/sizing.csv", g_dir);
  slurp(path, buf, sizeof buf);
  assert_memory_equal(buf, "set,supply_Pa,", 14);
  for (int i = 0; k_figures[i]; ++i) {
    snprintf(path, sizeof path, "%s/%s", g_dir, k_figures[i]);
    FILE *f = fopen(path, "rb");
    if (!f) fprintf(stderr, "missing %s\n", path);
    assert_non_null(f);
    unsigned char sig[8] = {0};
    assert_int_equal(fread(sig, 1, 8, f), 8);
    fclose(f);
    assert_memory_equal(sig, "\x89PNG\r\n\x1a\n", 8);
  }
  assert_int_equal(g_res.nfigures, 11);
  assert_int_equal(count_entries(g_dir, "tmp"), 0);
  assert_int_equal(count_entries(g_dir, NULL), 13);
}

static void test_bad_output_dir(void **state) {
  (void)state;
  char file[128], sub[160];
  snprintf(file, sizeof file, "%s/not_a_dir", g_dir);
  FILE *f = fopen(file, "w");
  assert_non_null(f);
  fclose(f);
  const char *bad[] = {file, "/nonexistent/hscara/reproduce", sub};
  snprintf(sub, sizeof sub, "%s/sub", file);
  for (int i = 0; i < 3; ++i) {
    hs_repro_options o;
    hs_repro_options_default(&o);
    o.out_dir = bad[i];
    hs_repro_result r;
    hs_error err = {0};
    assert_int_equal(hs_reproduce(&o, &r, &err), HS_EIO);
    assert_non_null(strstr(err.msg, bad[i]));
    assert_int_equal(r.nrows, 0);
    hs_repro_result_free(&r);
  }
  remove(file);
  assert_int_equal(count_entries(g_dir, NULL), 13); /* nothing new */
}

static void test_subset_not_available(void **state) {
  (void)state;
  hs_repro_options o;
  hs_repro_options_default(&o);
  o.groups = HS_REPRO_ARM; /* one fast run, no files */
  hs_repro_result r;
  hs_error err = {0};
  assert_int_equal(hs_reproduce(&o, &r, &err), HS_OK);
  assert_true(hs_repro_find(&r, "R4.t1max")->available);
  const char *absent[] = {"R1.p1", "R3.exp.p2", "R6.avg_speed", "R7.displacement", "R8.conv",
                          "R10.comp"};
  for (int i = 0; i < 6; ++i) {
    const hs_repro_row *w = hs_repro_find(&r, absent[i]);
    assert_false(w->available);
    assert_false(w->pass);
    assert_true(isnan(w->simulated));
    assert_non_null(strstr(w->note, "not run"));
  }
  /* the same arm-step run gives the same rows as in the full reproduction */
  assert_rel(hs_repro_find(&r, "R4.t1max")->simulated,
             hs_repro_find(&g_res, "R4.t1max")->simulated, 1e-12, 0.0);
  hs_repro_result_free(&r);
  o.groups = 99;
  assert_int_equal(hs_reproduce(&o, &r, &err), HS_EINVAL);
  hs_repro_result_free(&r);
}

static void test_sizing_criterion(void **state) {
  (void)state;
  double dm[7], v[7];
  /* v = 5 - (ln dm - ln 3.3e-5)^2: the vertex is exact for a parabola in ln dm */
  for (int i = 0; i < 7; ++i) {
    dm[i] = 1.5e-5 * pow(1.3, i);
    double x = log(dm[i]) - log(3.3e-5);
    v[i] = 5.0 - x * x;
  }
  assert_rel(hs_sizing_criterion(dm, v, 7), 3.3e-5, 1e-9, 0.0);
  /* monotonic: the edge */
  double up[3] = {1.0, 2.0, 3.0};
  assert_rel(hs_sizing_criterion(dm, up, 3), dm[2], 1e-15, 0.0);
  /* NaN (never settled) points are skipped; all NaN gives NaN */
  double some[3] = {NAN, 2.0, NAN};
  assert_rel(hs_sizing_criterion(dm, some, 3), dm[1], 1e-15, 0.0);
  double none[3] = {NAN, NAN, NAN};
  assert_true(isnan(hs_sizing_criterion(dm, none, 3)));
  /* the reproduction's R7 is what the criterion says on its sweep */
  double d[HS_SIZING_MAX_DM], s[HS_SIZING_MAX_DM];
  for (int i = 0; i < g_res.nsweep; ++i) {
    d[i] = g_res.sweep[1][i].dm;
    s[i] = g_res.sweep[1][i].avg_speed;
  }
  double want = hs_sizing_criterion(d, s, g_res.nsweep);
  if (isfinite(want)) assert_rel(hs_repro_find(&g_res, "R7.displacement")->simulated, want, 1e-12, 0.0);
}

/* `hscara reproduce` through the binary, without running the reproduction. */
static int cli(const char *args, char *out, size_t n) {
  const char *bin = getenv("HSCARA_BIN");
  char cmd[2048], log[128];
  snprintf(log, sizeof log, "%s/cli_out.txt", g_dir);
  snprintf(cmd, sizeof cmd, "'%s/hscara' reproduce %s >'%s' 2>&1", bin ? bin : ".", args, log);
  int st = system(cmd);
  slurp(log, out, n);
  remove(log);
  return st != -1 && WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

static void test_cli(void **state) {
  (void)state;
  const char *bin = getenv("HSCARA_BIN");
  char path[2048], out[1 << 13];
  snprintf(path, sizeof path, "%s/hscara", bin ? bin : ".");
  if (access(path, X_OK) != 0) skip();
  assert_int_equal(cli("--help", out, sizeof out), 0);
  assert_non_null(strstr(out, "usage: hscara reproduce"));
  assert_int_equal(cli("--bogus", out, sizeof out), 2);
  assert_int_equal(cli("extra", out, sizeof out), 2);
  assert_int_equal(cli("--sweep-points 1", out, sizeof out), 2);
  char file[128], args[256];
  snprintf(file, sizeof file, "%s/plain_file", g_dir);
  FILE *f = fopen(file, "w");
  assert_non_null(f);
  fclose(f);
  snprintf(args, sizeof args, "-q -o '%s/x'", file);
  assert_int_equal(cli(args, out, sizeof out), 2);
  assert_non_null(strstr(out, "hscara: reproduce: "));
  remove(file);
  assert_int_equal(count_entries(g_dir, NULL), 13);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_runs_without_failure),
      cmocka_unit_test(test_every_row_present_in_order),
      cmocka_unit_test(test_expected_rows_within_tolerance),
      cmocka_unit_test(test_row_consistency),
      cmocka_unit_test(test_files_written),
      cmocka_unit_test(test_bad_output_dir),
      cmocka_unit_test(test_subset_not_available),
      cmocka_unit_test(test_sizing_criterion),
      cmocka_unit_test(test_cli),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
