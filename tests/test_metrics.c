/* The metrics table and the summary quantities added for design studies, against closed
 * forms:
 *   - a valve with underlap x_u at rest, both chambers at p_m = (p_s + p_t)/2, command 0:
 *     an equilibrium in which the P->A and P->B lands each pass the null leakage
 *     Q = Q_rated x_u sqrt((p_s - p_m) / (dp_rated / 2)) (turbulent law, the valve's
 *     datasheet parameterisation), so the supply flow is 2Q per valve, the energy drawn is
 *     (p_s - p_t) 4Q T, the lowest chamber pressure p_m, the spool never moves;
 *   - an arm that does not move (zero gains) while the reference runs a quintic line of
 *     length L: the path error is L s(tau), s = 10 tau^3 - 15 tau^4 + 6 tau^5, so the max
 *     deviation is L and the RMS over the record rows follows from s alone;
 *   - the table itself: unique names, units everywhere, "never" reported as +inf. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "hscara/hscara.h"
#include "testutil.h"

static void run_params(const hs_experiment_params *p, hs_experiment **e, hs_summary *s) {
  hs_error err = {0};
  int rc = hs_experiment_create(p, e, &err);
  if (rc) print_error("create: %s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  rc = hs_experiment_run(*e, &err);
  if (rc) print_error("run: %s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  hs_experiment_summary(*e, s);
}

static void zero_gains(hs_experiment_params *p) {
  for (int i = 0; i < 2; ++i) {
    p->control.joint[i].kp = 0.0;
    p->control.joint[i].ti = 0.0;
    p->control.joint[i].td = 0.0;
  }
}

static void test_null_leakage_energy(void **state) {
  (void)state;
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("rig-p2", &p), HS_OK);
  zero_gains(&p);
  const double xu = 0.01, T = 0.2;
  for (int i = 0; i < 2; ++i) p.plant.valve[i].underlap = xu;
  p.solver.duration = T;
  hs_experiment *e = NULL;
  hs_summary s;
  run_params(&p, &e, &s);
  const double ps = p.plant.supply_pressure + HS_P_ATM, pt = p.plant.tank_pressure + HS_P_ATM;
  const double pm = 0.5 * (ps + pt);
  double q_total = 0.0;
  for (int i = 0; i < p.plant.arm.joints; ++i) { /* the rig: one valve */
    const hs_valve_params *v = &p.plant.valve[i];
    q_total += 2.0 * v->rated_flow * xu * sqrt((ps - pm) / (0.5 * v->rated_dp));
  }
  assert_rel(s.peak_supply_flow, q_total, 1e-9, 0.0);
  assert_rel(s.hydraulic_energy, (ps - pt) * q_total * T, 1e-9, 0.0);
  assert_rel(s.min_chamber_pressure, pm, 1e-9, 0.0);
  assert_true(s.peak_spool == 0.0);
  /* the record's supply-flow column carries the same flow */
  const hs_record *r = hs_experiment_record(e);
  assert_rel(r->data[(r->nrow - 1) * r->ncol + HS_REC_QS], q_total, 1e-9, 0.0);
  hs_experiment_free(&e);
}

static double quintic(double tau) {
  if (tau <= 0.0) return 0.0;
  if (tau >= 1.0) return 1.0;
  return tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau));
}

static void test_path_error_of_a_still_arm(void **state) {
  (void)state;
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("line-conventional", &p), HS_OK);
  zero_gains(&p);
  p.traj.line.scaling = HS_SCALING_QUINTIC;
  p.solver.duration = 0.2;
  hs_experiment *e = NULL;
  hs_summary s;
  run_params(&p, &e, &s);
  const double dx = p.traj.line.end[0] - p.traj.line.start[0];
  const double dy = p.traj.line.end[1] - p.traj.line.start[1];
  const double len = hypot(dx, dy), t0 = p.traj.start_time, tm = len / p.traj.line.speed;
  const double h = p.solver.output_interval;
  double sum = 0.0;
  long rows = 0;
  for (long k = 0; (double)k * h <= p.solver.duration + 1e-12; ++k) {
    double t = (double)k * h;
    if (t + 1e-12 < t0) continue;
    double sv = quintic((t - t0) / tm);
    sum += sv * sv;
    ++rows;
  }
  assert_rel(s.max_dev, len, 1e-9, 0.0);
  assert_rel(s.rms_path_error, len * sqrt(sum / (double)rows), 1e-9, 0.0);
  assert_true(s.max_twist == 0.0 && s.max_twist_deflection == 0.0);
  assert_true(s.hydraulic_energy == 0.0); /* critically lapped, spool centred: no flow */
  /* it never reaches the end point: "never" is +inf in the metrics */
  assert_true(s.t_reach < 0.0);
  double v[128];
  assert_true(hs_metric_count() <= 128);
  hs_summary_metrics(&s, v);
  assert_true(isinf(v[hs_metric_index("t_reach")]) && v[hs_metric_index("t_reach")] > 0.0);
  assert_true(isinf(v[hs_metric_index("t_settle")]));
  assert_true(isnan(v[hs_metric_index("realtime_factor")])); /* no wall time given */
  assert_rel(v[hs_metric_index("max_path_dev")], len, 1e-9, 0.0);
  s.wall_time = 0.05;
  hs_summary_metrics(&s, v);
  assert_rel(v[hs_metric_index("realtime_factor")], s.sim_time / 0.05, 1e-15, 0.0);
  hs_experiment_free(&e);
}

/* Sampled at every controller sample, the lowest chamber pressure is the minimum over a
 * record taken at the same instants (a second, independent reading of the same run). */
static void test_min_pressure_against_record(void **state) {
  (void)state;
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("arm-step", &p), HS_OK);
  p.solver.duration = 0.15;
  p.solver.output_interval = p.solver.dt;
  hs_experiment *e = NULL;
  hs_summary s;
  run_params(&p, &e, &s);
  const hs_record *r = hs_experiment_record(e);
  double pmin = INFINITY, spmax = 0.0;
  for (long k = 0; k < r->nrow; ++k) {
    const double *row = r->data + k * r->ncol;
    for (int c = HS_REC_PA1; c <= HS_REC_PB2; ++c)
      if (row[c] + HS_P_ATM < pmin) pmin = row[c] + HS_P_ATM;
    for (int c = HS_REC_SPOOL1; c <= HS_REC_SPOOL2; ++c)
      if (fabs(row[c]) > spmax) spmax = fabs(row[c]);
  }
  assert_rel(s.min_chamber_pressure, pmin, 1e-12, 1e-9);
  assert_rel(s.peak_spool, spmax, 1e-12, 0.0);
  assert_true(s.peak_spool > 0.1 && s.hydraulic_energy > 0.0);
  hs_experiment_free(&e);
}

static void test_table(void **state) {
  (void)state;
  const int n = hs_metric_count();
  assert_true(n > 30);
  for (int i = 0; i < n; ++i) {
    const hs_metric_info *m = hs_metric_at(i);
    assert_non_null(m);
    assert_true(m->name[0] && m->unit[0] && m->description[0]);
    assert_int_equal(hs_metric_index(m->name), i);
    for (const char *c = m->name; *c; ++c)
      assert_true((*c >= 'a' && *c <= 'z') || (*c >= '0' && *c <= '9') || *c == '_');
  }
  assert_null(hs_metric_at(n));
  assert_int_equal(hs_metric_index("no_such_metric"), -1);
}

/* hscara issue 21: the run report named max_path_deviation what studies call
 * max_path_dev; one table now, the report's old names read as aliases; and the planned
 * move's duration is a metric: for a line, its length over its average speed. */
static void test_one_name_and_move_duration(void **state) {
  (void)state;
  static const char *const pairs[][2] = {
      {"max_path_deviation", "max_path_dev"},     {"max_dev_x", "max_path_dev_x"},
      {"max_dev_y", "max_path_dev_y"},            {"max_dx_twist", "max_twist_deflection_x"},
      {"max_dy_twist", "max_twist_deflection_y"}, {"real_time_factor", "realtime_factor"}};
  for (size_t i = 0; i < sizeof pairs / sizeof pairs[0]; ++i) {
    int k = hs_metric_index(pairs[i][1]);
    assert_true(k >= 0);
    assert_int_equal(hs_metric_index(pairs[i][0]), k);
    assert_int_equal(hs_study_metric_index(pairs[i][0]), k);
  }
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("line-conventional", &p), HS_OK);
  p.solver.duration = 0.15;
  hs_experiment *e = NULL;
  hs_error err = {0};
  assert_int_equal(hs_experiment_create(&p, &e, &err), HS_OK);
  assert_int_equal(hs_experiment_run(e, &err), HS_OK);
  hs_summary sum;
  hs_experiment_summary(e, &sum);
  double v[128];
  assert_true(hs_metric_count() <= 128);
  hs_summary_metrics(&sum, v);
  const double len = hypot(p.traj.line.end[0] - p.traj.line.start[0],
                           p.traj.line.end[1] - p.traj.line.start[1]);
  print_message("line %.4g m at %.4g m/s: move_duration %.6g s, motion_start %.4g s\n", len,
                p.traj.line.speed, v[hs_metric_index("move_duration")],
                v[hs_metric_index("motion_start")]);
  assert_rel(v[hs_metric_index("move_duration")], len / p.traj.line.speed, 1e-9, 0.0);
  assert_rel(v[hs_metric_index("motion_start")], p.traj.start_time, 1e-12, 1e-12);
  hs_experiment_free(&e);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_null_leakage_energy),
      cmocka_unit_test(test_path_error_of_a_still_arm),
      cmocka_unit_test(test_min_pressure_against_record),
      cmocka_unit_test(test_table),
      cmocka_unit_test(test_one_name_and_move_duration),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
