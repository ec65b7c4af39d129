/* What the deboning cycle adds to the plant, against independent truths: the power unit's
 * node capacitance is the derivative of the accumulator's gas law plus the hoses' oil,
 * the node conserves oil (integrated pressure against the volume drawn), the relief holds
 * the pressure where its law passes the pump's flow; the cutting force's generalised
 * forces do the force's virtual work (finite differences of the kinematics); with 50 N of
 * cutting force and a power unit the cycle still meets its goal; the keys' errors. */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <stdio.h>
#include <string.h>

#include "hscara/hscara.h"
#include "testutil.h"

static hs_model *pu_model(double accumulator, double air) {
  hs_plant_params pp;
  hs_plant_params_default(&pp);
  pp.fluid.air_fraction = air;
  pp.power_unit.enabled = 1;
  pp.power_unit.accumulator_volume = accumulator;
  hs_model *m = NULL;
  hs_error err = {0};
  int rc = hs_model_create(&pp, &m, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  return m;
}

/* V_oil(p) = V_0 (1 - (p_0/p)^(1/n)) + V_hose p / beta (constant beta without air): its
 * derivative by central differences is the capacitance. */
static double oil_volume(const hs_model *m, double p) {
  const hs_power_unit *u = &m->power_unit;
  double v = u->p.hose_volume * p / m->fluid.p.bulk_modulus;
  if (p > u->p0) v += u->p.accumulator_volume * (1.0 - pow(u->p0 / p, 1.0 / u->p.gas_index));
  return v;
}

static void test_capacitance_and_conservation(void **state) {
  (void)state;
  hs_model *m = pu_model(1e-3, 0.0);
  const hs_power_unit *u = &m->power_unit;
  for (double p = 15e6; p < 21e6; p += 1e6) {
    const double h = 1e2;
    const double c = (oil_volume(m, p + h) - oil_volume(m, p - h)) / (2 * h);
    assert_rel(hs_power_unit_capacitance(u, &m->fluid, p), c, 1e-6, 0.0);
  }
  /* drawing 60 L/min for 0.3 s from the relief's pressure: the volume lost equals the
   * pump's delivery minus the draw (the relief closed below its setting) */
  double p = u->p_crack - 1.0;
  const double qs = 60.0 / 60000.0, dt = 1e-5;
  double t = 0.0;
  const double v0 = oil_volume(m, p);
  while (t < 0.3 - 1e-12) {
    double k1 = hs_power_unit_deriv(u, &m->fluid, p, qs);
    double k2 = hs_power_unit_deriv(u, &m->fluid, p + 0.5 * dt * k1, qs);
    double k3 = hs_power_unit_deriv(u, &m->fluid, p + 0.5 * dt * k2, qs);
    double k4 = hs_power_unit_deriv(u, &m->fluid, p + dt * k3, qs);
    p += dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4);
    t += dt;
    assert_true(p < u->p_crack && p > u->p0);
  }
  assert_rel(oil_volume(m, p) - v0, (u->p.pump_flow - qs) * 0.3, 1e-6, 0.0);
  hs_model_free(&m);
}

/* With no draw the relief passes the pump's whole flow dp_override above its setting; the
 * rest state sits there, and the record's supply pressure is the node's less the line. */
static void test_relief_equilibrium(void **state) {
  (void)state;
  hs_model *m = pu_model(1e-3, 0.005);
  const hs_power_unit *u = &m->power_unit;
  const double pe = u->p_crack + u->p.relief_override;
  assert_true(fabs(hs_power_unit_deriv(u, &m->fluid, pe, 0.0)) < 1e-9);
  assert_true(hs_power_unit_deriv(u, &m->fluid, pe - 1e5, 0.0) > 0.0);
  assert_true(hs_power_unit_deriv(u, &m->fluid, pe + 1e5, 0.0) < 0.0);
  const double th[2] = {0.3, 1.2};
  double x[512];
  assert_true(m->nx <= 512);
  hs_model_rest_state(m, th, x);
  assert_int_equal(hs_model_state_index(m, "p_supply"), m->off_supply);
  assert_rel(x[m->off_supply], pe, 1e-12, 0.0);
  hs_model_free(&m);
}

/* tau = J_C^T F is the force's virtual work: tau . dq = F . dC for each coordinate, dC by
 * central differences of the end effector's fixed-frame position. */
static void test_load_virtual_work(void **state) {
  (void)state;
  hs_plant_params pp;
  hs_plant_params_default(&pp);
  hs_ee_load load = {{30.0, -40.0}, 0.1, 0.3, 0.0, 1, 0.01, 0};
  hs_model *m = NULL;
  assert_int_equal(hs_model_create_loaded(&pp, &load, &m, NULL), HS_OK);
  const double q[3] = {0.05, 0.4, 1.1};
  double tau[3] = {0.0, 0.0, 0.0};
  hs_model_load_torques(m, 0.2, q, tau); /* mid-window: full force */
  for (int k = 0; k < 3; ++k) {
    double qp[3] = {q[0], q[1], q[2]}, qm[3] = {q[0], q[1], q[2]}, cp[2], cm[2];
    const double h = 1e-6, zero[3] = {0.0, 0.0, 0.0};
    qp[k] += h;
    qm[k] -= h;
    hs_arm_ee_fixed(&m->arm, qp, zero, cp, NULL);
    hs_arm_ee_fixed(&m->arm, qm, zero, cm, NULL);
    const double work = (load.force[0] * (cp[0] - cm[0]) + load.force[1] * (cp[1] - cm[1])) / (2 * h);
    assert_rel(tau[k], work, 1e-7, 1.0);
  }
  /* outside the window and at its edges nothing acts; halfway up the ramp, half */
  double none[3] = {0.0, 0.0, 0.0};
  hs_model_load_torques(m, 0.05, q, none);
  assert_true(none[1] == 0.0 && none[2] == 0.0);
  assert_rel(hs_ee_load_factor(&load, 0.105), 0.5, 1e-12, 0.0);
  hs_model_free(&m);
}

/* The end-effector force as a plant input (u[2], u[3], hs_ee_load.input: an FMU's f_ext)
 * acts as the same force given as a load window does, at every state: the two models'
 * derivatives agree at random states in the window (the second path is the cut's), and
 * with u[2] = u[3] = 0 the input model's derivative is the plain model's bit for bit. */
static void test_force_input(void **state) {
  (void)state;
  hs_plant_params pp;
  hs_plant_params_default(&pp);
  const hs_ee_load win = {{25.0, -60.0}, 0.0, 10.0, 0.0, 1, 0.0, 0};
  const hs_ee_load in = {{0.0, 0.0}, 0.0, 0.0, 0.0, 0, 0.0, 1};
  hs_model *mw = NULL, *mi = NULL, *m0 = NULL;
  assert_int_equal(hs_model_create_loaded(&pp, &win, &mw, NULL), HS_OK);
  assert_int_equal(hs_model_create_loaded(&pp, &in, &mi, NULL), HS_OK);
  assert_int_equal(hs_model_create(&pp, &m0, NULL), HS_OK);
  assert_int_equal(mi->nu, 4);
  assert_int_equal(mw->nu, 2);
  const int n = mw->nx;
  double *x = calloc((size_t)n, sizeof *x), *fa = calloc((size_t)n, sizeof *fa),
         *fb = calloc((size_t)n, sizeof *fb), *fc = calloc((size_t)n, sizeof *fc);
  assert_non_null(x);
  uint64_t seed = 7;
  for (int trial = 0; trial < 200; ++trial) {
    const double th[2] = {hs_test_uniform(&seed, -0.5, 0.5), hs_test_uniform(&seed, 0.3, 2.0)};
    hs_model_rest_state(mw, th, x);
    for (int i = 0; i < mw->nq; ++i) x[mw->off_qd + i] = hs_test_uniform(&seed, -2.0, 2.0);
    if (mw->compliant) x[mw->off_q] = hs_test_uniform(&seed, -0.02, 0.02);
    const double u2[2] = {hs_test_uniform(&seed, -5, 5), hs_test_uniform(&seed, -5, 5)};
    const double u4[4] = {u2[0], u2[1], win.force[0], win.force[1]};
    const double z4[4] = {u2[0], u2[1], 0.0, 0.0};
    hs_plant_deriv(mw, 1.0, x, u2, fa, NULL);
    hs_plant_deriv(mi, 1.0, x, u4, fb, NULL);
    for (int i = 0; i < n; ++i) assert_rel(fb[i], fa[i], 1e-12, 1e-9);
    hs_plant_deriv(mi, 1.0, x, z4, fb, NULL);
    hs_plant_deriv(m0, 1.0, x, u2, fc, NULL);
    assert_memory_equal(fb, fc, sizeof(double) * (size_t)n);
  }
  free(x);
  free(fa);
  free(fb);
  free(fc);
  hs_model_free(&mw);
  hs_model_free(&mi);
  hs_model_free(&m0);
}

/* The deboning cycle with a 50 N cutting force, a 10 L/min pump and a 1 L accumulator:
 * the cut stays within 2 mm RMS (the goal) and the supply sags, but stays above the
 * accumulator's pre-charge while it has oil. */
static void test_cycle_with_force_and_power_unit(void **state) {
  (void)state;
  hs_experiment_params p;
  hs_experiment_preset("deboning", &p);
  p.traj.cycle.cut_force = 50.0;
  p.plant.power_unit.enabled = 1;
  p.plant.power_unit.pump_flow = 10.0 / 60000.0;
  hs_experiment *e = hs_test_run_experiment(&p);
  const hs_record *r = hs_experiment_record(e);
  const hs_traj *tr = hs_experiment_traj(e);
  double sum = 0.0, ps_min = INFINITY;
  long n = 0;
  for (long i = 0; i < r->nrow; ++i) {
    const double *row = r->data + i * r->ncol;
    ps_min = fmin(ps_min, row[HS_REC_PS]);
    for (int k = 0; k < p.traj.cycle.count; ++k) {
      double t0, t1;
      hs_traj_cycle_cut(tr, k, &t0, &t1);
      if (row[HS_REC_T] < t0 || row[HS_REC_T] > t1) continue;
      const double d = hypot(row[HS_REC_X_EE] - row[HS_REC_X_REF], row[HS_REC_Y_EE] - row[HS_REC_Y_REF]);
      sum += d * d;
      ++n;
    }
  }
  assert_true(sqrt(sum / (double)n) <= 2e-3);
  assert_true(ps_min < p.plant.supply_pressure + p.plant.power_unit.relief_override);
  assert_true(ps_min > p.plant.power_unit.precharge - 1e6);
  hs_experiment_free(&e);
}


static void test_power_unit_keys(void **state) {
  (void)state;
  hs_experiment_params p;
  hs_experiment_preset("deboning", &p);
  p.plant.power_unit.enabled = 1;
  p.plant.power_unit.pump_flow = 0.0;
  hs_test_expect_create_error(&p, "plant.power_unit.pump_flow_m3_s");
  hs_experiment_preset("deboning", &p);
  p.plant.power_unit.enabled = 1;
  p.plant.power_unit.precharge = 25e6; /* above the relief setting */
  hs_test_expect_create_error(&p, "plant.power_unit.precharge_Pa");
  hs_experiment_preset("deboning", &p);
  p.plant.power_unit.enabled = 1;
  p.plant.power_unit.gas_index = 2.0;
  hs_test_expect_create_error(&p, "plant.power_unit.gas_index");
  hs_experiment_preset("deboning", &p);
  p.plant.power_unit.enabled = 1;
  p.plant.power_unit.hose_volume = 0.0;
  hs_test_expect_create_error(&p, "plant.power_unit.hose_volume_m3");
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_capacitance_and_conservation),
      cmocka_unit_test(test_relief_equilibrium),
      cmocka_unit_test(test_load_virtual_work),
      cmocka_unit_test(test_force_input),
      cmocka_unit_test(test_cycle_with_force_and_power_unit),
      cmocka_unit_test(test_power_unit_keys),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
