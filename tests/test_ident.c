/* Identification from measured records (docs/studies.md, "Identification from rig
 * logs") against independent truths:
 *   - Student's t quantiles against the printed tables (Abramowitz & Stegun, table 26.10);
 *   - a model linear in its parameter: an arm that cannot move (zero gains, rigid
 *     column, critically lapped valves at zero command) holds theta1(t) = its initial
 *     angle, so fitting initial.theta_rad[0] to a log theta1 = truth + Gaussian noise is
 *     the mean of n samples: the fit is the sample mean, its standard error s / sqrt(n)
 *     with s the sample standard deviation, its 95 % interval mean +- t_{0.975, n-1} se
 *     (linear regression's, computed here from the log alone), and it covers the truth;
 *   - the worked example studies/ident/rig-ident.yaml (two logs in the logger's names and
 *     units, made at known parameters plus noise of known sd): each parameter's interval
 *     covers the truth, and s is near 1 (the noise as the study states it);
 *   - a malformed column map or unit, a log without the mapped column or with a bad
 *     number: an error naming the place (the study's line and column, the log's line and
 *     column), exit status 2 from the tool, and no database. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "hscara/hscara.h"
#include "hscara/results.h"
#include "hscara/sweep.h"
#include "testutil.h"

static char g_dir[64];

static void path_in(char *buf, size_t n, const char *name) { snprintf(buf, n, "%s/%s", g_dir, name); }

static void write_file(const char *name, const char *text) {
  char path[256];
  path_in(path, sizeof path, name);
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  fputs(text, f);
  fclose(f);
}

static void test_t_quantiles(void **state) {
  (void)state;
  assert_rel(hs_student_t_quantile(0.975, 1), 12.7062047, 1e-7, 0);
  assert_rel(hs_student_t_quantile(0.975, 19), 2.0930241, 1e-7, 0);
  assert_rel(hs_student_t_quantile(0.95, 5), 2.0150484, 1e-7, 0);
  assert_rel(hs_student_t_quantile(0.995, 30), 2.7499957, 1e-7, 0);
  assert_rel(hs_student_t_quantile(0.975, 1e7), 1.9599640, 1e-6, 0); /* the normal's */
  assert_rel(hs_student_t_quantile(0.025, 19), -2.0930241, 1e-7, 0);
}

/* Optimises s into g_dir/name (its path into db) and expects intervals. */
static void fit(const hs_study *s, const char *name, char *db, size_t n, hs_opt_result *res) {
  hs_sweep_options o;
  memset(&o, 0, sizeof o);
  path_in(db, n, name);
  o.db_path = db;
  hs_error err = {0};
  int rc = hs_optimize_run(s, &o, res, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  assert_true(res->have_ci && res->ci.ok);
}

/* ------------------------------------------------ a model linear in its parameter */

static const char *k_static_arm =
    "scenario: line-conventional\n"
    "set:\n"
    "  plant.column.segments: 0\n"
    "  solver.duration_s: 0.02\n"
    "  control.joint1.kp: 0\n"
    "  control.joint1.td_s: 0\n"
    "  control.joint2.kp: 0\n"
    "  control.joint2.td_s: 0\n"
    "  initial.from_traj: false\n"
    "  initial.theta_rad: [0.3, 1.2]\n"
    "optimize:\n"
    "  algorithm: bobyqa\n"
    "  variables:\n"
    "    initial.theta_rad[0]: {min: 0, max: 1, start: 0.5}\n"
    "  objective:\n"
    "    minimize: measured_ssr\n"
    "  measured:\n"
    "    file: arm.csv\n"
    "    columns:\n"
    "      time: t_ms [ms]\n"
    "      theta1: enc_deg [deg]\n"
    "  budget: {evaluations: 60}\n"
    "  tolerance: {x_rel: 1e-10}\n"
    "metrics: [measured_ssr]\n";

static double gauss(uint64_t *st) {
  const double u1 = hs_test_uniform(st, 1e-300, 1.0), u2 = hs_test_uniform(st, 0.0, 1.0);
  return sqrt(-2.0 * log(u1)) * cos(2.0 * 3.14159265358979323846 * u2);
}

static void test_linear_case_is_linear_regression(void **state) {
  (void)state;
  const int n = 20;
  const double truth = 0.4, sigma = 0.01; /* rad */
  uint64_t st = 99;
  double y[32], mean = 0.0, ss = 0.0;
  char log[4096] = "# the arm at rest, noisy encoder\nt_ms,enc_deg,other\n";
  for (int k = 0; k < n; ++k) {
    y[k] = truth + sigma * gauss(&st);
    mean += y[k] / n;
    char row[128];
    /* the log in ms and deg: the reader converts */
    snprintf(row, sizeof row, "%.17g,%.17g,0\n", 1.0 * (k + 0.5), y[k] * 180.0 / 3.14159265358979323846);
    strcat(log, row);
  }
  for (int k = 0; k < n; ++k) ss += (y[k] - mean) * (y[k] - mean);
  const double se = sqrt(ss / (n - 1)) / sqrt((double)n), t19 = 2.0930241;
  write_file("arm.csv", log);
  hs_study s;
  hs_error err = {0};
  int rc = hs_study_read_string(k_static_arm, "t.yaml", g_dir, &s, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  char db[256];
  hs_opt_result res;
  fit(&s, "arm.db", db, sizeof db, &res);
  assert_int_equal(res.ci.n, n);
  assert_rel(res.best_x[0], mean, 1e-7, 0);
  assert_rel(res.ci.se[0], se, 1e-4, 0);
  assert_rel(res.ci.t, t19, 1e-6, 0);
  assert_rel(res.ci.hi[0] - res.ci.lo[0], 2.0 * t19 * se, 1e-4, 0);
  assert_true(res.ci.lo[0] < truth && truth < res.ci.hi[0]);
  /* stored with the study */
  hs_results r;
  assert_int_equal(hs_results_load(db, &r, &err), HS_OK);
  hs_results_free(&r);
  hs_study_free(&s);
}

/* ------------------------------------------------ the worked example */

static void test_rig_example_covers_the_truth(void **state) {
  (void)state;
  const char *src = getenv("HSCARA_SRC");
  assert_non_null(src);
  char path[1024], db[256];
  snprintf(path, sizeof path, "%s/studies/ident/rig-ident.yaml", src);
  hs_study s;
  hs_error err = {0};
  int rc = hs_study_read_file(path, &s, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  assert_int_equal(s.nmore, 1);
  assert_non_null(s.more[0].base);
  assert_rel(s.more[0].base->plant.supply_pressure, 10e6, 0, 0);
  hs_opt_result res;
  fit(&s, "rig.db", db, sizeof db, &res);
  const double truth[2] = {2.85e-4, 8.0}; /* studies/ident/make_logs.py */
  for (int k = 0; k < 2; ++k) {
    assert_true(res.ci.lo[k] < truth[k] && truth[k] < res.ci.hi[k]);
    assert_true(res.ci.se[k] < 0.02 * truth[k]); /* the logs do determine them */
  }
  assert_true(fabs(sqrt(res.ci.s2) - 1.0) < 0.1);
  assert_int_equal(res.ci.n, 2 * 601 * 3);
  hs_study_free(&s);
}

/* ------------------------------------------------ errors */

static const char *k_bad_head =
    "scenario: rig-p2\n"
    "set:\n"
    "  solver.duration_s: 0.01\n"
    "optimize:\n"
    "  variables:\n"
    "    plant.valve1.rated_flow_m3_s: {min: 2e-4, max: 4e-4, start: 3e-4}\n"
    "  objective:\n"
    "    minimize: measured_ssr\n"
    "  measured:\n"
    "    file: log.csv\n"
    "    columns:\n"
    "      time: t_ms [ms]\n";

static void expect_error(const char *columns, const char *log, const char *want) {
  char text[2048];
  snprintf(text, sizeof text, "%s%s", k_bad_head, columns);
  write_file("log.csv", log);
  hs_study s;
  hs_error err = {0};
  assert_int_not_equal(hs_study_read_string(text, "bad.yaml", g_dir, &s, &err), HS_OK);
  if (!strstr(err.msg, want)) print_error("got: %s\nwant: %s\n", err.msg, want);
  assert_non_null(strstr(err.msg, want));
  hs_study_free(&s);
}

static const char *k_log = "t_ms,PA1_bar\n0,70\n1,70.5\n2,71\n";

static void test_bad_maps_name_the_place(void **state) {
  (void)state;
  expect_error("      pa1: PA1_bar [barr]\n", k_log,
               "bad.yaml:13:12: measured.columns.pa1: unknown unit 'barr' (a column in Pa takes: "
               "Pa, kPa, MPa, bar, mbar, psi)");
  expect_error("      pa1: PA1_bar [deg]\n", k_log,
               "bad.yaml:13:12: measured.columns.pa1: unit 'deg' is of rad, the column is in Pa");
  expect_error("      p1a: PA1_bar [bar]\n", k_log,
               "bad.yaml:13:7: measured.columns: 'p1a' is not a record column");
  expect_error("      pa1: PA1_bar [bar\n", k_log, "bad.yaml:13:12: measured.columns.pa1:");
  expect_error("      pa1: PA2_bar [bar]\n", k_log, "log.csv:1: no column 'PA2_bar' in the header");
  expect_error("      pa1: PA1_bar [bar]\n", "# a log\nt_ms,PA1_bar\n0,70\n1,7x0.5\n",
               "log.csv:4: column 'PA1_bar' (field 2): '7x0.5' is not a number");
  expect_error("      pa1: PA1_bar [bar]\n", "ms,PA1_bar\n0,70\n1,70.5\n",
               "log.csv:1: no column 't_ms' (time) in the header");
}

/* The tool: exit status 2, the message, and no database. */
static void test_cli_refuses_without_output(void **state) {
  (void)state;
  const char *bin = getenv("HSCARA_BIN");
  assert_non_null(bin);
  char exe[1024], study[256], db[256], errpath[256];
  snprintf(exe, sizeof exe, "%s/hscara", bin);
  char text[2048];
  snprintf(text, sizeof text, "%s      pa1: PA1_bar [barr]\n", k_bad_head);
  write_file("log.csv", k_log);
  write_file("cli.yaml", text);
  path_in(study, sizeof study, "cli.yaml");
  path_in(db, sizeof db, "cli.db");
  path_in(errpath, sizeof errpath, "cli.err");
  pid_t pid = fork();
  assert_true(pid >= 0);
  if (pid == 0) {
    FILE *e = freopen(errpath, "w", stderr);
    if (!e) _exit(99);
    execl(exe, exe, "optimize", study, "-o", db, "-q", (char *)NULL);
    _exit(98);
  }
  int status = 0;
  assert_int_equal(waitpid(pid, &status, 0), pid);
  assert_true(WIFEXITED(status));
  assert_int_equal(WEXITSTATUS(status), 2);
  struct stat sb;
  assert_int_not_equal(stat(db, &sb), 0); /* nothing written */
  char *msg = hs_test_read_file(errpath, NULL);
  assert_non_null(msg);
  assert_non_null(strstr(msg, "cli.yaml:13:12: measured.columns.pa1: unknown unit 'barr'"));
  free(msg);
}

static int setup(void **state) {
  (void)state;
  snprintf(g_dir, sizeof g_dir, "/tmp/hscara-ident-XXXXXX");
  return mkdtemp(g_dir) ? 0 : -1;
}

static int teardown(void **state) {
  (void)state;
  const char *names[] = {"arm.csv", "arm.db", "rig.db", "log.csv", "cli.yaml", "cli.err",
                         "arm.db-lock", "rig.db-lock", "arm.db-wal", "arm.db-shm", "rig.db-wal",
                         "rig.db-shm"};
  for (size_t i = 0; i < sizeof names / sizeof names[0]; ++i) {
    char p[256];
    path_in(p, sizeof p, names[i]);
    unlink(p);
  }
  return rmdir(g_dir);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_t_quantiles),
      cmocka_unit_test(test_linear_case_is_linear_regression),
      cmocka_unit_test(test_rig_example_covers_the_truth),
      cmocka_unit_test(test_bad_maps_name_the_place),
      cmocka_unit_test(test_cli_refuses_without_output),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
