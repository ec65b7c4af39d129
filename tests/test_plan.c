/* The planner against independent truths: TOPP-RA on a double integrator (the bang-bang
 * and trapezoid times in closed form), the double-S profile's kinematics (Biagiotti &
 * Melchiorri's durations, its own derivatives by finite differences), the planned move of
 * paper 000's line checked against the plant's own torque, valve-flow, leak and stop
 * functions along the path, and the keys' errors. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "hscara/hscara.h"
#include "hscara/plan.h"
#include "testutil.h"

/* ---- TOPP-RA on s'' in [-a, a], optionally sdot <= v ---- */
typedef struct di_ctx {
  double a, v;
} di_ctx;

static int di_interval(void *c, int i, double x, double *lo, double *hi, int *blo, int *bhi) {
  (void)i;
  const di_ctx *d = c;
  *lo = -d->a;
  *hi = d->a;
  if (blo) *blo = HS_LIMIT_CODE(HS_LIMIT_TORQUE, 0, 0);
  if (bhi) *bhi = HS_LIMIT_CODE(HS_LIMIT_TORQUE, 0, 1);
  return d->v <= 0.0 || x <= d->v * d->v;
}

static double toppra_time(double L, double a, double v, int n) {
  static double x[4001], mvc[4001], xc[4001];
  static int bind[4001];
  di_ctx c = {a, v};
  double T = 0.0;
  hs_error err = {0};
  int rc = hs_toppra(di_interval, &c, L, n, x, bind, mvc, xc, &T, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  return T;
}

/* Bang-bang: T = 2 sqrt(L/a); with the speed reached, T = L/v + v/a. With a constant
 * acceleration bound sdot^2 is linear in s, for which TOPP-RA's time per interval
 * 2 ds / (sdot_i + sdot_i+1) is exact: only the switch point's position on the grid (the
 * cruise case) costs O(1/N). */
static void test_toppra_double_integrator(void **state) {
  (void)state;
  const double L = 0.47, a = 70.0;
  assert_rel(toppra_time(L, a, 0.0, 250), 2.0 * sqrt(L / a), 1e-9, 0.0);
  assert_rel(toppra_time(L, a, 0.0, 4000), 2.0 * sqrt(L / a), 1e-9, 0.0);
  const double v = 3.0; /* v^2 / a = 0.13 m < L: the cruise is reached */
  assert_rel(toppra_time(L, a, v, 250), L / v + v / a, 4e-3, 0.0);
  assert_rel(toppra_time(L, a, v, 4000), L / v + v / a, 3e-4, 0.0);
}

/* Double-S: the distance, the limits reached, the durations of Biagiotti & Melchiorri's
 * example 3.9 (q1 - q0 = 10, v = 5, a = 10, j = 30: T_a = 0.8333, T_v = 1.1667, T = 2.8333),
 * and continuity of s, sdot, sddot with sdot, sddot equal to finite differences. */
static void test_double_s(void **state) {
  (void)state;
  hs_double_s d;
  hs_double_s_init(&d, 10.0, 5.0, 10.0, 30.0);
  assert_rel(d.ta, 0.8333333333, 1e-8, 0.0);
  assert_rel(d.tv, 1.1666666667, 1e-8, 0.0);
  assert_rel(d.duration, 2.8333333333, 1e-8, 0.0);
  const double cases[4][4] = {{10.0, 5.0, 10.0, 30.0}, {0.47, 20.0, 70.0, 4000.0},
                              {0.47, 2.0, 70.0, 0.0}, {0.05, 5.0, 70.0, 300.0}};
  for (int c = 0; c < 4; ++c) {
    hs_double_s_init(&d, cases[c][0], cases[c][1], cases[c][2], cases[c][3]);
    double s, sd, sdd, vmax = 0.0, amax = 0.0;
    hs_double_s_eval(&d, d.duration, &s, &sd, &sdd);
    assert_rel(s, cases[c][0], 1e-12, 0.0);
    const int n = 20000;
    const double h = d.duration / n;
    for (int k = 1; k < n; ++k) {
      double t = k * h, s0, v0, a0, sp, vp, ap, sm, vm, am;
      hs_double_s_eval(&d, t, &s0, &v0, &a0);
      hs_double_s_eval(&d, t + 1e-7, &sp, &vp, &ap);
      hs_double_s_eval(&d, t - 1e-7, &sm, &vm, &am);
      assert_rel((sp - sm) / 2e-7, v0, 1e-5, cases[c][1]); /* roundoff of s ~ L */
      if (cases[c][3] > 0.0) /* the acceleration is continuous only with a jerk limit */
        assert_rel((vp - vm) / 2e-7, a0, 1e-4, cases[c][2]);
      vmax = fmax(vmax, v0);
      amax = fmax(amax, fabs(a0));
    }
    assert_true(vmax <= cases[c][1] * (1.0 + 1e-12));
    assert_true(amax <= cases[c][2] * (1.0 + 1e-12));
    assert_rel(vmax, d.v_lim, 1e-3, 0.0);
  }
}

static hs_model *line_model(hs_experiment_params *p) {
  hs_experiment_preset("line-optimal", p);
  hs_model *m = NULL;
  assert_int_equal(hs_model_create(&p->plant, &m, NULL), HS_OK);
  return m;
}

/* The planned move of paper 000's line (margin 1: the minimum time itself) against the
 * plant's own functions at 5000 instants: hydraulic torque (hs_arm_dynamics on joint
 * accelerations by central differences of the trajectory's rates) within D_M (p_s - p_t);
 * the flow the joint speed and the leak need (hs_actuator_eval_all's cross-port leak at
 * the steady-state chamber pressures) within what the fully open valve passes there
 * (hs_valve_flows); joint 1 with the twist it takes up, and joint 2, inside the stops. At
 * least one limit is reached within 1 %: the plan is not merely slow. */
static void test_plan_respects_plant_limits(void **state) {
  (void)state;
  hs_experiment_params p;
  hs_model *m = line_model(&p);
  p.traj.line.margin = 1.0;
  hs_traj tr;
  hs_error err = {0};
  assert_int_equal(hs_traj_init(&tr, &p.traj, &m->arm, &err), HS_OK);
  hs_j1_pd pd1;
  hs_pid_j1_pd(&p.control.joint[0], &pd1);
  assert_int_equal(hs_traj_prepare(&tr, m, &pd1, &err), HS_OK);
  assert_true(tr.seg_tmin[0] >= tr.seg_ttopp[0] * (1.0 - 1e-3)); /* nothing beats TOPP-RA */
  const double t0 = p.traj.start_time, T = tr.end_time - t0;
  const double ps = m->p_supply, pt = m->p_tank, P = ps - pt, k_col = m->column.k_static;
  double worst = 0.0;
  const int n = 5000;
  for (int k = 1; k < n; ++k) {
    const double t = t0 + T * k / n, h = 1e-6;
    hs_traj_point a, b, c;
    hs_traj_eval(&tr, t - h, &a);
    hs_traj_eval(&tr, t, &b);
    hs_traj_eval(&tr, t + h, &c);
    const double acc[2] = {(c.theta_rate[0] - a.theta_rate[0]) / (2 * h),
                           (c.theta_rate[1] - a.theta_rate[1]) / (2 * h)};
    const double q[3] = {0.0, b.theta[0], b.theta[1]}, qd[3] = {0.0, b.theta_rate[0], b.theta_rate[1]};
    double M[3][3], hv[3];
    hs_arm_dynamics(&m->arm, q, qd, M, hv);
    for (int j = 0; j < 2; ++j) {
      const hs_actuator *act = &m->actuator[j];
      const double tq = M[j + 1][1] * acc[0] + M[j + 1][2] * acc[1] + hv[j + 1];
      const double dm = act->p.displacement;
      const double tmax = dm * P;
      assert_true(fabs(tq) <= tmax * (1.0 + 2e-3));
      worst = fmax(worst, fabs(tq) / tmax);
      /* steady-state chamber pressures at this load, the leak, the valve fully open */
      const double pl = tq / dm, pa = 0.5 * (ps + pt + pl), pb = 0.5 * (ps + pt - pl);
      const double w = b.theta_rate[j];
      hs_actuator_eval ae;
      hs_actuator_eval_all(act, &m->fluid, b.theta[j], w, pa, pb, 0.0, 0.0, &ae);
      const double need = dm * w + ae.q_leak; /* into A, = out of B */
      double qa, qb;
      hs_valve_flows(&m->valve[j], need >= 0.0 ? 1.0 : -1.0, ps, pt, pa, pb, &qa, &qb);
      const double avail = 0.5 * (qa - qb);
      assert_true(fabs(need) <= fabs(avail) * (1.0 + 2e-3));
      worst = fmax(worst, fabs(need) / fabs(avail));
      double ang = b.theta[j] + (j == 0 ? tq / k_col : 0.0);
      assert_true(ang >= act->p.angle_min && ang <= act->p.angle_max);
    }
  }
  assert_true(worst >= 0.99);
  hs_model_free(&m);
}

/* With margin m the move takes m T_min and uses 1/m^2 of the acceleration: the demand
 * check sees torque and flow below the limits. */
static void test_margin_and_demand(void **state) {
  (void)state;
  hs_experiment_params p;
  hs_model *m = line_model(&p);
  hs_traj tr;
  assert_int_equal(hs_traj_init(&tr, &p.traj, &m->arm, NULL), HS_OK);
  hs_j1_pd pd1;
  hs_pid_j1_pd(&p.control.joint[0], &pd1);
  assert_int_equal(hs_traj_prepare(&tr, m, &pd1, NULL), HS_OK);
  assert_rel(tr.end_time - p.traj.start_time, 1.2 * tr.seg_tmin[0], 1e-12, 0.0);
  hs_plan_config cfg;
  hs_plan_config_default(&cfg);
  hs_plan_limits lim;
  assert_int_equal(hs_plan_limits_init(&lim, m, 1, &cfg, NULL), HS_OK);
  hs_plan_demand d;
  assert_int_equal(hs_plan_demand_traj(&lim, m, &tr, p.traj.start_time, tr.end_time, 2000, &d),
                   HS_OK);
  for (int j = 0; j < 2; ++j) {
    assert_true(d.torque_ratio[j] < 1.0);
    assert_true(d.flow_ratio[j] < 1.0);
  }
  /* paper 000's 85 ms quintic needs more than the stall torque (docs/findings.md 2) */
  hs_experiment_params q;
  hs_experiment_preset("line-conventional", &q);
  hs_traj tq;
  assert_int_equal(hs_traj_init(&tq, &q.traj, &m->arm, NULL), HS_OK);
  assert_int_equal(hs_plan_demand_traj(&lim, m, &tq, q.traj.start_time, tq.end_time, 2000, &d),
                   HS_OK);
  assert_true(d.torque_ratio[0] > 1.0);
  assert_true(d.supply_needed > q.plant.supply_pressure);
  hs_model_free(&m);
}


static void test_optimal_keys(void **state) {
  (void)state;
  hs_experiment_params p;
  hs_experiment_preset("line-optimal", &p);
  p.traj.line.speed = 5.5; /* an error with optimal, not ignored */
  hs_test_expect_create_error(&p, "traj.line.speed_m_s");
  hs_experiment_preset("line-optimal", &p);
  p.traj.line.margin = 0.9;
  hs_test_expect_create_error(&p, "traj.line.margin");
  hs_experiment_preset("line-optimal", &p);
  p.traj.line.jerk_limit = -1.0;
  hs_test_expect_create_error(&p, "traj.line.jerk_limit_m_s3");
  hs_experiment_preset("line-optimal", &p);
  p.traj.line.torque_fraction = 0.0;
  hs_test_expect_create_error(&p, "traj.line.torque_fraction");
  hs_experiment_preset("line-optimal", &p);
  p.traj.line.flow_fraction = 1.5;
  hs_test_expect_create_error(&p, "traj.line.flow_fraction");
  /* a path through a stop is named by the planner */
  hs_experiment_preset("line-optimal", &p);
  p.traj.line.start[0] = 0.1;
  p.traj.line.start[1] = 0.9;
  hs_test_expect_create_error(&p, "stop");
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_toppra_double_integrator),
      cmocka_unit_test(test_double_s),
      cmocka_unit_test(test_plan_respects_plant_limits),
      cmocka_unit_test(test_margin_and_demand),
      cmocka_unit_test(test_optimal_keys),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
