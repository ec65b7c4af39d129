/* The disturbance observer (dob.h).
 *
 * Independent truths:
 *   - a known constant torque d0 on the one-joint rig (paper 001's, rigid support): the
 *     chamber pressures are made here from the rigid-body balance of an analytic motion,
 *     D_M (p_a - p_b) = J theta'' + b theta' + d0 with theta = A sin(w t) (J the joint's
 *     inertia from the arm's mass matrix, b the viscous friction), sampled as a controller
 *     would; the observer must return d0 within 1 % once its Q filter has settled, for a
 *     slow and a fast motion, at the 10 us and 1 ms periods;
 *   - with no torque beyond the model it returns zero (to the same 1 % of d0);
 *   - keys: a bandwidth the period cannot resolve is refused naming the key; the loop
 *     exposes the observer's states and its memory round-trips (the next sample's command
 *     after a restore is the one before it, bit for bit). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/hscara.h"
#include "hscara/io.h"
#include "testutil.h"

static hs_model *rig_model(void) {
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("rig-p2", &p), HS_OK);
  assert_int_equal(p.plant.arm.joints, 1);
  p.plant.actuator[0].coulomb = 0.0; /* viscous friction only: the balance is linear */
  p.plant.actuator[0].stiction = 0.0;
  p.plant.actuator[0].viscous = 30.0;
  hs_model *m = NULL;
  hs_error err = {0};
  int rc = hs_model_create(&p.plant, &m, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  assert_false(m->compliant);
  return m;
}

/* Drives the observer with the pressures of the analytic motion for t_end s at period h;
 * returns the largest |d_hat - d0| over the last 0.2 s. */
static double drive(const hs_model *m, double h, double bw, double amp, double freq,
                    double d0) {
  hs_dob_params dp;
  hs_dob_params_default(&dp);
  dp.enabled = 1;
  dp.bandwidth = bw;
  hs_dob *d = NULL;
  hs_error err = {0};
  int rc = hs_dob_create(&dp, m, h, 1.0, &d, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  assert_non_null(d);
  /* the joint's inertia with joint 2 held: the mass matrix at the held angle (constant) */
  const double q[3] = {0.0, 0.3, m->arm.p.fixed_theta2}, qd[3] = {0.0, 0.0, 0.0};
  double M[3][3], hb[3];
  hs_arm_dynamics(&m->arm, q, qd, M, hb);
  const double J = M[1][1], b = m->actuator[0].p.viscous, D = m->actuator[0].p.displacement;
  const double w = 2.0 * HS_PI * freq, p0 = 0.5 * (m->p_supply + m->p_tank);
  const double t_end = 1.5;
  double worst = 0.0;
  const long n = (long)(t_end / h + 0.5);
  for (long k = 0; k <= n; ++k) {
    const double t = (double)k * h;
    const double th = 0.3 + amp * sin(w * t), om = amp * w * cos(w * t);
    const double acc = -amp * w * w * sin(w * t);
    const double dp_ab = (J * acc + b * om + d0) / D;
    const double theta[2] = {th, 0.0};
    const double pa[2] = {p0 + 0.5 * dp_ab, 0.0}, pb[2] = {p0 - 0.5 * dp_ab, 0.0};
    hs_dob_observe(d, t, theta, pa, pb, NULL);
    double dh[2];
    hs_dob_estimate(d, dh);
    if (t > t_end - 0.2) worst = fmax(worst, fabs(dh[0] - d0));
  }
  hs_dob_free(&d);
  return worst;
}

static void test_constant_torque(void **state) {
  (void)state;
  hs_model *m = rig_model();
  const double d0 = 40.0; /* N m */
  /* slow (0.5 Hz, 20 deg) and fast (3 Hz, 5 deg) motions; 10 us and 1 ms periods */
  const double cases[4][4] = {{1e-5, 20.0, 0.35, 0.5}, {1e-5, 20.0, 0.09, 3.0},
                              {1e-3, 20.0, 0.35, 0.5}, {1e-3, 10.0, 0.09, 3.0}};
  for (int c = 0; c < 4; ++c) {
    const double e = drive(m, cases[c][0], cases[c][1], cases[c][2], cases[c][3], d0);
    print_message("h = %g s, Q %g Hz, %g rad at %g Hz: |d_hat - d0| <= %.3g N m (%.3g %%)\n",
                  cases[c][0], cases[c][1], cases[c][2], cases[c][3], e, 100.0 * e / d0);
    assert_true(e < 0.01 * d0);
    /* and nothing where there is nothing */
    const double e0 = drive(m, cases[c][0], cases[c][1], cases[c][2], cases[c][3], 0.0);
    assert_true(e0 < 0.01 * d0);
  }
  hs_model_free(&m);
}

static void test_keys(void **state) {
  (void)state;
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("line-full", &p), HS_OK);
  p.control.dob.enabled = 1;
  p.control.sample_period = 1e-3;
  p.control.dob.bandwidth = 100.0; /* Hz: a tenth of the 1 kHz sample rate */
  hs_loop *L = NULL;
  hs_error err = {0};
  assert_int_not_equal(hs_loop_create(&p, HS_LOOP_SCENARIO, &L, &err), HS_OK);
  assert_null(L);
  assert_non_null(strstr(err.msg, "control.dob.bandwidth_Hz"));
  /* the default bandwidth at the default period: states exposed, memory round-trips */
  assert_int_equal(hs_experiment_preset("line-full", &p), HS_OK);
  p.control.dob.enabled = 1;
  p.control.dob.pl_enabled = 1;
  memset(&err, 0, sizeof err);
  int rc = hs_loop_create(&p, HS_LOOP_SCENARIO, &L, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  static const char *const names[] = {"dob_theta1"};
  hs_test_loop_memory_roundtrip(L, names, 1);
  hs_loop_free(&L);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_constant_torque),
      cmocka_unit_test(test_keys),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
