/* A friction the controller knows costs the deboning cut (almost) nothing (issue 18,
 * robust-deboning-identified). The controller's model carries joint 1's Coulomb friction
 * (the belief follows the plant's 10 N m, the same smoothing speed), so the plant's
 * derivative differs from the frictionless plant's only by a torque the controller can
 * compute from the actuator's speed: the cut's RMS error must stay that of the same cell
 * without friction (the independent truth: a separate run of the frictionless plant) within
 * X = 10 % of it, an order below the frictionless error, at the 10 us default and at 1 kHz.
 * (On the base the LQG read the plan's friction, taken at the planned speed, against a
 * pressure the actuator's actual speed sets: 0.53 -> 0.58 mm at 10 N m, 11 times the
 * frictionless 0.053 mm; 0.28 -> 0.77 mm at 1 kHz.) */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "hscara/hscara.h"
#include "testutil.h"

static double cut_rms(double coulomb, double period) {
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("deboning", &p), HS_OK);
  p.traj.cycle.count = 2;
  p.solver.duration = p.traj.start_time + 2 * 0.6 + 0.05;
  p.control.sample_period = period;
  /* the robustness studies' smoothing of sign(w), which the belief follows */
  p.plant.actuator[0].friction_reg_speed = 0.01;
  p.plant.actuator[0].coulomb = coulomb;
  hs_experiment *e = hs_test_run_experiment(&p);
  hs_summary s;
  hs_experiment_summary(e, &s);
  hs_experiment_free(&e);
  assert_true(s.cycles_late == 0.0);
  return s.cut_rms_error;
}

static void check(double period) {
  const double e0 = cut_rms(0.0, period), e10 = cut_rms(10.0, period);
  print_message("period %g s: cut RMS %.4f mm without friction, %.4f mm with 10 N m known "
                "(allowed %.4f mm)\n", period, 1e3 * e0, 1e3 * e10, 1e3 * 1.1 * e0);
  assert_true(e0 > 0.0);
  assert_true(e10 <= 1.1 * e0);
}

static void test_known_friction_10us(void **state) {
  (void)state;
  check(0.0);
}

static void test_known_friction_1khz(void **state) {
  (void)state;
  check(1e-3);
}

/* ... and a model with friction is not refused at 1 kHz where the plan's friction was not:
 * the correction in the innovation keeps the sampled loop at rest stable (0.5-5 N m gave a
 * 500 Hz mode, |mu| 1.15-1.87, with the model's own 0.01 rad/s smoothing in it) */
static void test_known_friction_1khz_accepted(void **state) {
  (void)state;
  const double c[3] = {0.5, 2.0, 5.0};
  for (int i = 0; i < 3; ++i) {
    hs_experiment_params p;
    assert_int_equal(hs_experiment_preset("deboning", &p), HS_OK);
    p.solver.duration = 0.01;
    p.control.sample_period = 1e-3;
    p.plant.actuator[0].friction_reg_speed = 0.01;
    p.plant.actuator[0].coulomb = c[i];
    hs_experiment *e = NULL;
    hs_error err = {0};
    const int rc = hs_experiment_create(&p, &e, &err);
    if (rc) print_message("%g N m: %s\n", c[i], err.msg);
    assert_int_equal(rc, HS_OK);
    hs_experiment_free(&e);
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_known_friction_10us),
      cmocka_unit_test(test_known_friction_1khz),
      cmocka_unit_test(test_known_friction_1khz_accepted),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
