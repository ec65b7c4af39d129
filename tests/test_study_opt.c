/* Optimisation and sensitivity (include/hscara/sweep.h, results.h) against closed forms:
 *   - an arm that cannot move (zero gains) under a quintic line reference: the RMS path
 *     error over the record rows is sqrt(|p - c|^2 + const), p the end effector, c the
 *     mean of the reference points, so the optimal initial joint angles are the inverse
 *     kinematics of c (BOBYQA, and multistart); with the constraint |p - e| <= r on the
 *     final error (e the line's end) the optimum is c projected onto that disk (COBYLA);
 *     a bound reaching past the actuator's stops makes some evaluations input errors:
 *     they are stored as infeasible and the optimum is still found;
 *   - a resumed optimisation replays its stored evaluations without running any;
 *   - the line of paper 000: optimised joint gains beat the built-in ones on the RMS
 *     path error (the built-in gains are the start point);
 *   - identification: the bulk modulus behind a "measured" record (a run at a known
 *     value) is recovered from the record's theta1 and pa1;
 *   - sensitivity: with the valves' null leakage (test_metrics' closed form), the peak
 *     supply flow is exactly linear in the two rated flows, Q_s = sum_i c_i Q_rated,i with
 *     c_i = 2 x_u sqrt((p_s - p_m) / (dp_rated / 2)): the regression recovers c_i with
 *     R^2 = 1 and SRC_i = c_i sd(Q_i) / sd(Q_s); Morris gives mu* = c_i (max_i - min_i)
 *     and sigma = 0. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "hscara/hscara.h"
#include "hscara/io.h"
#include "hscara/results.h"
#include "hscara/sweep.h"
#include "testutil.h"

static char g_dir[64];

static void path_in(char *buf, size_t n, const char *name) { snprintf(buf, n, "%s/%s", g_dir, name); }

static void read_study(const char *text, hs_study *s) {
  hs_error err = {0};
  int rc = hs_study_read_string(text, "t.yaml", g_dir, s, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
}

static void optimize(const hs_study *s, const char *db, hs_opt_result *res) {
  hs_sweep_options o;
  memset(&o, 0, sizeof o);
  char path[256];
  path_in(path, sizeof path, db);
  o.db_path = path;
  hs_error err = {0};
  int rc = hs_optimize_run(s, &o, res, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
}

/* ------------------------------------------------ the static arm under a line */

static const char *k_static_arm =
    "scenario: line-conventional\n"
    "set:\n"
    "  plant.column.segments: 0\n"
    "  solver.duration_s: 0.15\n"
    "  control.joint1.kp: 0\n"
    "  control.joint1.td_s: 0\n"
    "  control.joint2.kp: 0\n"
    "  control.joint2.td_s: 0\n"
    "  initial.from_traj: false\n"
    "optimize:\n"
    "  algorithm: %s\n"
    "  variables:\n"
    "    initial.theta_rad[0]: {min: -0.8, max: %s, start: %s}\n"
    "    initial.theta_rad[1]: {min: 0.3, max: 2.2, start: 1.0}\n"
    "  objective:\n"
    "    minimize: rms_path_error\n"
    "%s"
    "  budget: {evaluations: %d}\n"
    "  tolerance: {x_rel: 1e-8}\n"
    "metrics: [rms_path_error, final_error_pos]\n";

/* The mean of the reference points over the record rows from motion start to the end:
 * the quintic line s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 of the preset. */
static void reference_centroid(const hs_experiment_params *p, double c[2]) {
  const double *a = p->traj.line.start, *b = p->traj.line.end;
  const double len = hypot(b[0] - a[0], b[1] - a[1]), T = len / p->traj.line.speed;
  const double t0 = p->traj.start_time, h = p->solver.output_interval;
  const long rows = lround(p->solver.duration / h);
  double sx = 0, sy = 0;
  long n = 0;
  for (long k = 0; k <= rows; ++k) {
    double t = (double)k * h;
    if (t < t0 - 1e-12) continue;
    double tau = fmin(fmax((t - t0) / T, 0.0), 1.0);
    double s = tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau);
    sx += a[0] + s * (b[0] - a[0]);
    sy += a[1] + s * (b[1] - a[1]);
    ++n;
  }
  c[0] = sx / (double)n;
  c[1] = sy / (double)n;
}

/* Elbow-up inverse kinematics of a 2-link arm on the column axis. */
static void ik(const hs_experiment_params *p, const double pt[2], double th[2]) {
  const double l1 = p->plant.arm.link_length[0], l2 = p->plant.arm.link_length[1];
  const double c2 = (pt[0] * pt[0] + pt[1] * pt[1] - l1 * l1 - l2 * l2) / (2 * l1 * l2);
  th[1] = acos(c2);
  th[0] = atan2(pt[1], pt[0]) - atan2(l2 * sin(th[1]), l1 + l2 * cos(th[1]));
}

static void static_arm(const char *algo, const char *max0, const char *start0,
                       const char *constraint, int evals, const char *db, hs_study *s,
                       hs_opt_result *res) {
  char text[4096];
  snprintf(text, sizeof text, k_static_arm, algo, max0, start0, constraint, evals);
  read_study(text, s);
  assert_true(s->base.plant.arm.base_radius == 0.0 && s->base.plant.arm.base_angle == 0.0);
  optimize(s, db, res);
}

static void test_bobyqa_finds_centroid(void **state) {
  (void)state;
  hs_study s;
  hs_opt_result res;
  static_arm("bobyqa", "0.8", "0.5", "", 100, "bobyqa.db", &s, &res);
  double c[2], th[2];
  reference_centroid(&s.base, c);
  ik(&s.base, c, th);
  assert_true(res.best_id >= 0);
  assert_rel(res.best_x[0], th[0], 1e-6, 1.0);
  assert_rel(res.best_x[1], th[1], 1e-6, 1.0);
  /* resumed: every evaluation replayed from the database, the same optimum */
  hs_opt_result again;
  optimize(&s, "bobyqa.db", &again);
  assert_int_equal(again.ran, 0);
  assert_int_equal(again.evaluations, res.evaluations);
  assert_true(again.best_x[0] == res.best_x[0] && again.best_x[1] == res.best_x[1]);
  hs_study_free(&s);
}

static void test_multistart_finds_centroid(void **state) {
  (void)state;
  hs_study s;
  hs_opt_result res;
  char text[4096];
  snprintf(text, sizeof text, k_static_arm, "multistart", "0.8", "0.5", "  starts: 2\n", 160);
  read_study(text, &s);
  optimize(&s, "multi.db", &res);
  double c[2], th[2];
  reference_centroid(&s.base, c);
  ik(&s.base, c, th);
  assert_rel(res.best_x[0], th[0], 1e-5, 1.0);
  assert_rel(res.best_x[1], th[1], 1e-5, 1.0);
  hs_study_free(&s);
}

static void test_cobyla_constrained_projection(void **state) {
  (void)state;
  hs_study s;
  hs_opt_result res;
  const double r = 0.05;
  char con[128];
  snprintf(con, sizeof con, "  constraints:\n    final_error_pos: {max: %g}\n", r);
  static_arm("cobyla", "0.8", "0.5", con, 300, "cobyla.db", &s, &res);
  double c[2], th[2], e[2] = {s.base.traj.line.end[0], s.base.traj.line.end[1]};
  reference_centroid(&s.base, c);
  const double d = hypot(c[0] - e[0], c[1] - e[1]);
  assert_true(d > r); /* the constraint is active */
  double pstar[2] = {e[0] + r * (c[0] - e[0]) / d, e[1] + r * (c[1] - e[1]) / d};
  ik(&s.base, pstar, th);
  assert_true(res.best_id >= 0);
  assert_rel(res.best_x[0], th[0], 1e-4, 1.0);
  assert_rel(res.best_x[1], th[1], 1e-4, 1.0);
  hs_study_free(&s);
}

static void test_failed_evaluations_are_infeasible(void **state) {
  (void)state;
  hs_study s;
  hs_opt_result res;
  /* joint 1's stops are +-50 deg (0.87 rad): most of [-0.8, 3] is an input error */
  static_arm("bobyqa", "3.0", "0.8", "", 100, "stops.db", &s, &res);
  hs_results r;
  hs_error err = {0};
  char path[256];
  path_in(path, sizeof path, "stops.db");
  assert_int_equal(hs_results_load(path, &r, &err), HS_OK);
  long bad = 0;
  for (long i = 0; i < r.nrows; ++i)
    if (r.status[i] != HS_CASE_OK) {
      ++bad;
      assert_int_equal(r.feasible[i], 0);
      assert_non_null(r.message[i]);
      assert_non_null(strstr(r.message[i], "outside actuator1's stops"));
    }
  assert_true(bad >= 1);
  hs_results_free(&r);
  double c[2], th[2];
  reference_centroid(&s.base, c);
  ik(&s.base, c, th);
  assert_rel(res.best_x[0], th[0], 1e-5, 1.0);
  assert_rel(res.best_x[1], th[1], 1e-5, 1.0);
  hs_study_free(&s);
}

/* ------------------------------------------------ the line's gains */

static double run_rms(const hs_experiment_params *p) {
  hs_experiment *e = NULL;
  hs_error err = {0};
  assert_int_equal(hs_experiment_create(p, &e, &err), HS_OK);
  assert_int_equal(hs_experiment_run(e, &err), HS_OK);
  hs_summary s;
  hs_experiment_summary(e, &s);
  hs_experiment_free(&e);
  return s.rms_path_error;
}

static void test_line_gains_improve(void **state) {
  (void)state;
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("line-conventional", &p), HS_OK);
  p.solver.duration = 0.5;
  const double baseline = run_rms(&p);
  char text[2048];
  snprintf(text, sizeof text,
           "scenario: line-conventional\n"
           "set:\n"
           "  solver.duration_s: 0.5\n"
           "optimize:\n"
           "  variables:\n"
           "    control.joint1.kp: {min: 4, max: 60, start: %.17g, scale: log}\n"
           "    control.joint2.kp: {min: 0.3, max: 10, start: %.17g, scale: log}\n"
           "  objective:\n"
           "    minimize: rms_path_error\n"
           "  budget: {evaluations: 12}\n",
           p.control.joint[0].kp, p.control.joint[1].kp);
  hs_study s;
  read_study(text, &s);
  hs_opt_result res;
  optimize(&s, "line.db", &res);
  assert_true(res.best_id > 0);
  print_message("line RMS path error: built-in gains %.6g m, optimised %.6g m\n", baseline,
                res.best_objective);
  assert_true(res.best_objective < baseline);
  /* the optimum stands on its own: a direct run with those gains */
  p.control.joint[0].kp = res.best_x[0];
  p.control.joint[1].kp = res.best_x[1];
  assert_true(run_rms(&p) == res.best_objective);
  hs_study_free(&s);
}

/* ------------------------------------------------ identification */

static void test_identify_bulk_modulus(void **state) {
  (void)state;
  const double truth = 1.3e9;
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("rig-p2", &p), HS_OK);
  p.solver.duration = 0.25;
  p.plant.fluid.bulk_modulus = truth;
  hs_experiment *e = NULL;
  hs_error err = {0};
  assert_int_equal(hs_experiment_create(&p, &e, &err), HS_OK);
  assert_int_equal(hs_experiment_run(e, &err), HS_OK);
  hs_table t;
  hs_record_table(hs_experiment_record(e), &t);
  char path[256];
  path_in(path, sizeof path, "measured.csv");
  assert_int_equal(hs_write_csv(path, &t, &err), HS_OK);
  hs_experiment_free(&e);
  hs_study s;
  read_study("scenario: rig-p2\n"
             "set:\n"
             "  solver.duration_s: 0.25\n"
             "optimize:\n"
             "  algorithm: bobyqa\n"
             "  measured: {file: measured.csv, columns: [theta1, pa1]}\n"
             "  variables:\n"
             "    plant.fluid.bulk_modulus_Pa: {min: 0.5e9, max: 3e9, start: 0.8e9, scale: log}\n"
             "  objective:\n"
             "    minimize: measured_rms\n"
             "  budget: {evaluations: 40}\n"
             "  tolerance: {x_rel: 1e-6}\n",
             &s);
  assert_int_equal(s.measured.ncols, 2);
  hs_opt_result res;
  optimize(&s, "ident.db", &res);
  assert_rel(res.best_x[0], truth, 1e-3, 0);
  hs_study_free(&s);
}

/* ------------------------------------------------ sensitivity */

static const char *k_leak_base =
    "scenario: rig-p2\n"
    "set:\n"
    "  solver.duration_s: 0.02\n"
    "  plant.arm.joints: 2\n" /* the rig's arm: two valves */
    "  control.joint1.kp: 0\n"
    "  control.joint1.td_s: 0\n"
    "  control.joint2.kp: 0\n"
    "  control.joint2.td_s: 0\n"
    "  plant.valve1.underlap: 0.01\n"
    "  plant.valve2.underlap: 0.01\n"
    "metrics: [peak_supply_flow]\n";

/* c_i: supply flow per unit rated flow of valve i at rest (the null leakage). */
static double leak_coefficient(const hs_experiment_params *p, int i) {
  const double ps = p->plant.supply_pressure + HS_P_ATM, pt = p->plant.tank_pressure + HS_P_ATM;
  const double pm = 0.5 * (ps + pt);
  return 2.0 * p->plant.valve[i].underlap * sqrt((ps - pm) / (0.5 * p->plant.valve[i].rated_dp));
}

static void sweep_and_load(const char *text, const char *db, hs_study *s, hs_results *r) {
  char full[4096];
  snprintf(full, sizeof full, "%s%s", k_leak_base, text);
  read_study(full, s);
  hs_sweep_options o;
  memset(&o, 0, sizeof o);
  char path[256];
  path_in(path, sizeof path, db);
  o.db_path = path;
  o.jobs = 2;
  hs_sweep_stats st;
  hs_error err = {0};
  int rc = hs_sweep_run(s, &o, &st, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  assert_int_equal(st.failed + st.input_errors, 0);
  assert_int_equal(hs_results_load(path, r, &err), HS_OK);
}

static void test_src_of_a_linear_metric(void **state) {
  (void)state;
  hs_study s;
  hs_results r;
  sweep_and_load("monte_carlo:\n"
                 "  count: 24\n"
                 "  seed: 4\n"
                 "  keys:\n"
                 "    plant.valve1.rated_flow_m3_s: {dist: uniform, min: 2e-4, max: 6e-4}\n"
                 "    plant.valve2.rated_flow_m3_s: {dist: normal, mean: 3e-4, sd: 5e-5, min: 1e-4}\n",
                 "src.db", &s, &r);
  static hs_sensitivity sens;
  hs_error err = {0};
  assert_int_equal(hs_sensitivity_compute(&r, &sens, &err), HS_OK);
  assert_int_equal(sens.method, HS_SENS_SRC);
  const int m = hs_results_metric(&r, "peak_supply_flow");
  assert_true(m >= 0);
  assert_int_equal(sens.n[m], 24);
  assert_rel(sens.r2[m], 1.0, 1e-9, 0);
  /* sample standard deviations, for SRC's definition */
  double mean[3] = {0}, sd[3] = {0};
  const double nr = (double)r.nrows;
  for (long i = 0; i < r.nrows; ++i) {
    mean[0] += r.x[i * 2] / nr;
    mean[1] += r.x[i * 2 + 1] / nr;
    mean[2] += r.m[i * r.nmetrics + m] / nr;
  }
  for (long i = 0; i < r.nrows; ++i) {
    sd[0] += pow(r.x[i * 2] - mean[0], 2);
    sd[1] += pow(r.x[i * 2 + 1] - mean[1], 2);
    sd[2] += pow(r.m[i * r.nmetrics + m] - mean[2], 2);
  }
  for (int k = 0; k < 2; ++k) {
    const double c = leak_coefficient(&s.base, k);
    assert_rel(sens.mu[m][k], c, 1e-7, 0);
    assert_rel(sens.value[m][k], c * sqrt(sd[k] / sd[2]), 1e-7, 0);
  }
  int order[HS_STUDY_MAX_KEYS];
  hs_sensitivity_rank(&sens, m, order);
  assert_int_equal(order[0], 0); /* the wider range of valve 1 matters more */
  hs_results_free(&r);
  hs_study_free(&s);
}

static void test_morris_of_a_linear_metric(void **state) {
  (void)state;
  hs_study s;
  hs_results r;
  sweep_and_load("morris:\n"
                 "  trajectories: 4\n"
                 "  levels: 4\n"
                 "  seed: 2\n"
                 "  keys:\n"
                 "    plant.valve1.rated_flow_m3_s: {min: 2e-4, max: 6e-4}\n"
                 "    plant.valve2.rated_flow_m3_s: {min: 1e-4, max: 3e-4}\n",
                 "morris.db", &s, &r);
  static hs_sensitivity sens;
  hs_error err = {0};
  assert_int_equal(hs_sensitivity_compute(&r, &sens, &err), HS_OK);
  assert_int_equal(sens.method, HS_SENS_MORRIS);
  const int m = hs_results_metric(&r, "peak_supply_flow");
  assert_int_equal(sens.n[m], 8); /* 4 trajectories x 2 keys */
  const double range[2] = {4e-4, 2e-4};
  for (int k = 0; k < 2; ++k) {
    const double c = leak_coefficient(&s.base, k);
    assert_rel(sens.value[m][k], c * range[k], 1e-7, 0);
    assert_rel(sens.mu[m][k], c * range[k], 1e-7, 0);
    assert_true(sens.sigma[m][k] < 1e-6 * c * range[k]);
  }
  hs_results_free(&r);
  hs_study_free(&s);
}

static int setup(void **state) {
  (void)state;
  snprintf(g_dir, sizeof g_dir, "/tmp/hscara-opt-XXXXXX");
  return mkdtemp(g_dir) ? 0 : -1;
}

static int teardown(void **state) {
  (void)state;
  char cmd[128];
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", g_dir);
  return system(cmd) == 0 ? 0 : -1;
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_bobyqa_finds_centroid),
      cmocka_unit_test(test_multistart_finds_centroid),
      cmocka_unit_test(test_cobyla_constrained_projection),
      cmocka_unit_test(test_failed_evaluations_are_infeasible),
      cmocka_unit_test(test_line_gains_improve),
      cmocka_unit_test(test_identify_bulk_modulus),
      cmocka_unit_test(test_src_of_a_linear_metric),
      cmocka_unit_test(test_morris_of_a_linear_metric),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
