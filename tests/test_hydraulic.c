/* Hydraulic natural frequency of a blocked actuator driving a pure inertia against
 * Merritt's w_h = sqrt(4 beta D_M^2 / (V_t J)) (Merritt, Hydraulic Control Systems,
 * 1967, sec. 5.2), at the symmetric (mid-stroke) position where Va = Vb = V_t/2 and the
 * oil spring K_h = beta D_M^2 (1/Va + 1/Vb) = 4 beta D_M^2 / V_t.
 *
 * Setup and why: rigid support; joint 2 carries only the rotor inertia J (no link mass,
 * no tip mass, rotor mass 0), so its equation is J psi2'' = -K_h theta2 with psi2 the
 * rotor's absolute angle. Joint 1 is also blocked and its body made heavy (I1 = 50
 * kg m^2, 2e4 J): the reaction of actuator 2 on link 1 then moves theta1 by a fraction
 * ~ J/I1 of theta2, so the joint-2 mode differs from the single-dof Merritt value by
 * O(J/I1) = 5e-5, far inside the 2 % tolerance. The test also solves the coupled 2-dof
 * linear problem exactly (generalised eigenvalues of K and the chain's M) and checks
 * the measured frequency against that, tighter. Small amplitude (2e-5 rad) keeps the
 * volume change and the pressure dependence out of it; constant beta (no air). The
 * period comes from linearly interpolated up-crossings of theta2 - theta2_mid over ten
 * cycles. */
#include <math.h>
#include <stdlib.h>

#include "hscara/plant.h"
#include "hscara/sim.h"
#include "testutil.h"

#define MAX_CROSS 64
typedef struct cross_ctx {
  const hs_model *m;
  double mid;
  double prev_t, prev_v;
  int have_prev;
  double t_up[MAX_CROSS];
  int n_up;
} cross_ctx;

static int observe(void *ctx, double t, const double *x, const double u[2]) {
  (void)u;
  cross_ctx *c = ctx;
  double v = x[c->m->off_q + 1] - c->mid;
  if (c->have_prev && c->prev_v < 0.0 && v >= 0.0 && c->n_up < MAX_CROSS)
    c->t_up[c->n_up++] = c->prev_t + (t - c->prev_t) * (-c->prev_v) / (v - c->prev_v);
  c->prev_t = t;
  c->prev_v = v;
  c->have_prev = 1;
  return 0;
}

static void test_merritt_frequency(void **state) {
  (void)state;
  hs_plant_params p;
  hs_plant_params_default(&p);
  p.column.segments = 0;
  p.fluid.air_fraction = 0.0;
  const double J = 0.0025, I1 = 50.0;
  p.arm.link_mass[1] = 0.0;
  p.arm.link_inertia[1] = 0.0;
  p.arm.ee_mass = 0.0;
  p.arm.payload_mass = 0.0;
  p.arm.rotor_mass[1] = 0.0;
  p.arm.rotor_inertia[1] = J;
  p.arm.link_inertia[0] = I1;
  for (int i = 0; i < 2; ++i) {
    p.actuator[i].leak_area = 0.0;
    p.actuator[i].leak_laminar = 0.0;
    p.actuator[i].viscous = 0.0;
    p.actuator[i].coulomb = 0.0;
    p.actuator[i].stiction = 0.0;
  }
  hs_model *m = NULL;
  hs_error err;
  assert_int_equal(hs_model_create(&p, &m, &err), HS_OK);
  const hs_actuator_params *a2 = &p.actuator[1], *a1 = &p.actuator[0];
  double mid2 = 0.5 * (a2->angle_min + a2->angle_max);
  double mid1 = 0.5 * (a1->angle_min + a1->angle_max);
  double *x = calloc((size_t)m->nx, sizeof *x);
  assert_non_null(x);
  double theta[2] = {mid1, mid2};
  hs_model_rest_state(m, theta, x);
  const double beta = p.fluid.bulk_modulus, D = a2->displacement;
  double vt2 = 2.0 * a2->dead_volume + D * (a2->angle_max - a2->angle_min);
  double w_merritt = sqrt(4.0 * beta * D * D / (vt2 * J));
  x[m->off_qd + 1] = 2e-5 * w_merritt; /* amplitude 2e-5 rad */

  cross_ctx c = {0};
  c.m = m;
  c.mid = mid2;
  hs_sim sim;
  assert_int_equal(hs_sim_create(&sim, m, &err), HS_OK);
  hs_sim_config cfg;
  hs_sim_config_default(&cfg);
  cfg.dt = 2e-6;
  cfg.duration = 11.5 * 2.0 * HS_PI / w_merritt;
  cfg.output_every = 1;
  assert_int_equal(hs_sim_run(&sim, &cfg, x, NULL, NULL, NULL, observe, &c, &err), HS_OK);
  assert_true(c.n_up >= 11);
  double period = (c.t_up[c.n_up - 1] - c.t_up[0]) / (c.n_up - 1);
  double w_meas = 2.0 * HS_PI / period;

  /* exact linear 2-dof: M = [[I1' + J, J], [J, J]] for q = (theta1, theta2) (rotor 2
   * turns with psi2 = theta1 + theta2; I1' = everything turning with link 1 about A),
   * K = diag(K1, K2) from both blocked actuators at mid-stroke */
  double vt1 = 2.0 * a1->dead_volume + a1->displacement * (a1->angle_max - a1->angle_min);
  double K1 = 4.0 * beta * a1->displacement * a1->displacement / vt1;
  double K2 = 4.0 * beta * D * D / vt2;
  const hs_arm_params *ap = &p.arm;
  double I1p = ap->link_inertia[0] + ap->link_mass[0] * ap->link_cog[0] * ap->link_cog[0] +
               ap->rotor_inertia[0] + ap->stator_inertia[1] +
               ap->stator_mass[1] * ap->link_length[0] * ap->link_length[0];
  double m11 = I1p + J, m12 = J, m22 = J;
  /* det(K - w^2 M) = 0: (m11 m22 - m12^2) w^4 - (K1 m22 + K2 m11) w^2 + K1 K2 = 0 */
  double qa = m11 * m22 - m12 * m12, qb = -(K1 * m22 + K2 * m11), qc = K1 * K2;
  double w2_hi = (-qb + sqrt(qb * qb - 4.0 * qa * qc)) / (2.0 * qa);
  double w_exact = sqrt(w2_hi);

  double err_merritt = fabs(w_meas - w_merritt) / w_merritt;
  double err_exact = fabs(w_meas - w_exact) / w_exact;
  print_message("Merritt: w = %.6g rad/s (%.2f Hz), measured %.6g rad/s, error %.3g %%; "
                "vs exact 2-dof %.6g: %.3g %%\n",
                w_merritt, w_merritt / (2.0 * HS_PI), w_meas, 100.0 * err_merritt, w_exact,
                100.0 * err_exact);
  assert_true(err_merritt < 0.02);
  assert_true(err_exact < 1e-5);
  hs_sim_free(&sim);
  free(x);
  hs_model_free(&m);
}

/* The same oil spring off mid-stroke: K_h = beta D^2 (1/Va + 1/Vb) (Merritt's general
 * form) predicts the frequency at an asymmetric position too, where 4 beta D^2/V_t
 * does not hold; checks that the chamber volumes follow the joint angle. */
static void test_oil_spring_off_centre(void **state) {
  (void)state;
  hs_plant_params p;
  hs_plant_params_default(&p);
  p.column.segments = 0;
  p.fluid.air_fraction = 0.0;
  for (int i = 0; i < 2; ++i) p.actuator[i].leak_laminar = 0.0; /* a pure oil spring */
  const double J = 0.0025;
  p.arm.link_mass[1] = 0.0;
  p.arm.link_inertia[1] = 0.0;
  p.arm.ee_mass = 0.0;
  p.arm.payload_mass = 0.0;
  p.arm.rotor_mass[1] = 0.0;
  p.arm.rotor_inertia[1] = J;
  p.arm.link_inertia[0] = 1e4; /* joint 1 effectively fixed: J/I1 = 2.5e-7 */
  hs_model *m = NULL;
  assert_int_equal(hs_model_create(&p, &m, NULL), HS_OK);
  const hs_actuator_params *a2 = &p.actuator[1];
  double th2 = a2->angle_min + 0.2 * (a2->angle_max - a2->angle_min);
  double *x = calloc((size_t)m->nx, sizeof *x);
  assert_non_null(x);
  double theta[2] = {0.0, th2};
  hs_model_rest_state(m, theta, x);
  const double beta = p.fluid.bulk_modulus, D = a2->displacement;
  double va = a2->dead_volume + D * (th2 - a2->angle_min);
  double vb = a2->dead_volume + D * (a2->angle_max - th2);
  double w_ref = sqrt(beta * D * D * (1.0 / va + 1.0 / vb) / J);
  x[m->off_qd + 1] = 2e-5 * w_ref;
  cross_ctx c = {0};
  c.m = m;
  c.mid = th2;
  hs_sim sim;
  assert_int_equal(hs_sim_create(&sim, m, NULL), HS_OK);
  hs_sim_config cfg;
  hs_sim_config_default(&cfg);
  cfg.dt = 2e-6;
  cfg.duration = 11.5 * 2.0 * HS_PI / w_ref;
  cfg.output_every = 1;
  assert_int_equal(hs_sim_run(&sim, &cfg, x, NULL, NULL, NULL, observe, &c, NULL), HS_OK);
  assert_true(c.n_up >= 11);
  double w_meas = 2.0 * HS_PI * (c.n_up - 1) / (c.t_up[c.n_up - 1] - c.t_up[0]);
  print_message("off-centre oil spring: w_ref %.6g, measured %.6g, error %.3g %%\n", w_ref,
                w_meas, 100.0 * fabs(w_meas - w_ref) / w_ref);
  assert_rel(w_meas, w_ref, 1e-3, 1.0);
  hs_sim_free(&sim);
  free(x);
  hs_model_free(&m);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_merritt_frequency),
      cmocka_unit_test(test_oil_spring_off_centre),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
