/* The torque cascade's inner load-pressure loop (cascade.h).
 *
 * Independent truths:
 *   - the first-order pressure loop: at rest, with no outer-loop error, a load-pressure
 *     error dp makes the cascade command a spool opening x = u/U_r whose flow through the
 *     two open lands of valve.h (turbulent law, q = K_land x sqrt(drop)) raises the load
 *     pressure by chamber continuity, p_L' = beta Q_L (1/V_a + 1/V_b) (V_a, V_b from the
 *     dead volume and the displacement at the joint's angle), at w_p dp: the closed-loop
 *     bandwidth w_p = 2 pi control.cascade.pressure_bandwidth_Hz of an ideal valve, for
 *     both signs of the error and at two angles;
 *   - off by default: no controller is made; out-of-range keys are refused naming them;
 *   - the loop with the cascade on exposes its states and round-trips its memory. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/hscara.h"
#include "hscara/io.h"
#include "testutil.h"

static void test_pressure_bandwidth(void **state) {
  (void)state;
  hs_plant_params pp;
  hs_plant_params_default(&pp);
  pp.supply_pressure = 20.7e6;
  hs_model *m = NULL;
  hs_error err = {0};
  assert_int_equal(hs_model_create(&pp, &m, &err), HS_OK);
  hs_cascade_params cp;
  hs_cascade_params_default(&cp);
  cp.enabled = 1;
  cp.pressure_bandwidth = 40.0;
  const double ps = m->p_supply, pt = m->p_tank;
  const double beta = hs_fluid_bulk_modulus(&m->fluid, 0.5 * (ps + pt));
  const double angles[2] = {0.1, 0.5}, dps[2] = {2e5, -3e5};
  for (int a = 0; a < 2; ++a)
    for (int k = 0; k < 2; ++k) {
      hs_cascade *c = NULL;
      assert_int_equal(hs_cascade_create(&cp, m, 1e-5, &c, &err), HS_OK);
      assert_non_null(c);
      hs_cascade_input in;
      memset(&in, 0, sizeof in);
      for (int j = 0; j < 2; ++j) {
        in.theta[j] = in.plan_theta[j] = in.ref[j] = j ? 1.2 : angles[a];
        in.pa[j] = 0.55 * ps;
        in.pb[j] = 0.45 * ps;
        in.plan_pl[j] = in.pa[j] - in.pb[j] + dps[k];
      }
      in.ref[0] = in.theta[0]; /* psi = theta_1 + 0: no outer-loop error */
      double u[2] = {0.0, 0.0};
      for (int s = 0; s < 3; ++s) { /* primed, at rest */
        u[0] = u[1] = 0.0;
        hs_cascade_command(c, &in, u);
      }
      const hs_valve *v = &m->valve[0];
      const double x = u[0] / v->rated_command;
      /* the lands x opens: P->A and B->T for x > 0, P->B and A->T otherwise */
      const double d_in = x > 0.0 ? ps - in.pa[0] : ps - in.pb[0];
      const double d_out = x > 0.0 ? in.pb[0] - pt : in.pa[0] - pt;
      const double ql = 0.5 * v->k_land * x * (sqrt(d_in) + sqrt(d_out));
      const hs_actuator_params *ap = &m->actuator[0].p;
      const double va = ap->dead_volume + ap->displacement * (angles[a] - ap->angle_min);
      const double vb = ap->dead_volume + ap->displacement * (ap->angle_max - angles[a]);
      /* the laminar leak's share of the flow is C_L dp (the cascade's leak term is on the
       * outer loop's pressure only, zero here): leave it out of the continuity */
      const double pl_rate = beta * ql * (1.0 / va + 1.0 / vb);
      const double wp = 2.0 * HS_PI * cp.pressure_bandwidth;
      assert_true(fabs(pl_rate - wp * dps[k]) <= 1e-9 * fabs(wp * dps[k]));
      assert_true(x * dps[k] > 0.0);
      hs_cascade_free(&c);
    }
  hs_model_free(&m);
}

static void test_keys(void **state) {
  (void)state;
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("line-optimal", &p), HS_OK);
  assert_int_equal(p.control.cascade.enabled, 0);
  hs_model *m = NULL;
  hs_error err = {0};
  assert_int_equal(hs_model_create(&p.plant, &m, &err), HS_OK);
  hs_cascade *c = (hs_cascade *)1;
  assert_int_equal(hs_cascade_create(&p.control.cascade, m, 1e-5, &c, &err), HS_OK);
  assert_null(c);
  hs_cascade_params cp = p.control.cascade;
  cp.enabled = 1;
  cp.bandwidth = -1.0;
  assert_int_equal(hs_cascade_create(&cp, m, 1e-5, &c, &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "control.cascade.bandwidth_Hz"));
  cp.bandwidth = 50.0; /* above the inner loop's 40 Hz */
  assert_int_equal(hs_cascade_create(&cp, m, 1e-5, &c, &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "control.cascade.bandwidth_Hz"));
  cp.bandwidth = 5.0;
  cp.pressure_bandwidth = 60.0; /* above a twentieth of 1 kHz */
  assert_int_equal(hs_cascade_create(&cp, m, 1e-3, &c, &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "control.cascade.pressure_bandwidth_Hz"));
  hs_model_free(&m);
}

static void test_loop_memory(void **state) {
  (void)state;
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("line-optimal", &p), HS_OK);
  p.control.motion.ff_gain[0] = p.control.motion.ff_gain[1] = 1.0;
  p.control.motion.precomp = HS_PRECOMP_STATIC;
  p.control.joint[0].kp = p.control.joint[1].kp = 0.0;
  p.sense.twist_rate = 1000.0;
  p.sense.twist_latency = 5e-4;
  p.control.cascade.enabled = 1;
  p.control.cascade.integral_time = 0.1;
  hs_loop *L = NULL;
  hs_error err = {0};
  assert_int_equal(hs_loop_create(&p, HS_LOOP_SCENARIO, &L, &err), HS_OK);
  static const char *const names[] = {"cascade_psi", "cascade_integral1"};
  hs_test_loop_memory_roundtrip(L, names, 2);
  hs_loop_free(&L);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_pressure_bandwidth),
      cmocka_unit_test(test_keys),
      cmocka_unit_test(test_loop_memory),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
