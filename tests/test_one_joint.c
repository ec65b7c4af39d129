/* The one-joint plant (plant.arm.joints = 1): paper 001's rig as built, one valve and one
 * actuator on a load, joint 2 held rigid at plant.arm.fixed_theta2_rad.
 *
 * Independent truths:
 *   - the two-joint arm with joint 2 locked: the two-joint plant's own hydraulics (its
 *     hs_plant_deriv and hs_plant_out) with the chain's equations for the coordinates left
 *     (phi, theta1) written here from the arm's mass matrix and bias (hs_arm_dynamics,
 *     checked against paper 001 eq. (8)-(9) in test_arm.c) at theta2 fixed and theta2' =
 *     0, the locking torque being the dropped row; joint 1's response must be the one-joint
 *     plant's to 1e-9 of each state's scale, on a rigid and on a compliant support;
 *   - Merritt's hydraulic natural frequency of a rotary actuator on an inertia, valve
 *     blocked: w_h^2 = D^2 (beta(p_a)/V_a + beta(p_b)/V_b) / J (H. E. Merritt, Hydraulic
 *     Control Systems, 1967, sec. 5.2, for unequal volumes);
 *   - the layout: no joint-2 state, names and units as the two-joint plant's joint 1;
 *   - a bad joint count is refused with its key and value.
 * The energy balance of the passive one-joint plant is in test_energy.c. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/hscara.h"
#include "hscara/io.h"
#include "testutil.h"

static hs_plant_params rig_plant(int joints, int compliant) {
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("rig-p2", &p), HS_OK);
  assert_int_equal(p.plant.arm.joints, 1); /* the rig scenarios are the rig as built */
  p.plant.arm.joints = joints;
  if (compliant) { /* one lumped segment: phi a coordinate, no interior nodes */
    p.plant.column.model = HS_COLUMN_SEGMENTS;
    p.plant.column.segments = 1;
  }
  return p.plant;
}

static hs_model *model_of(const hs_plant_params *p) {
  hs_model *m = NULL;
  hs_error err = {0};
  int rc = hs_model_create(p, &m, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  return m;
}

/* The two-joint plant with joint 2 locked at theta2 = x[theta2], theta2' = 0: the
 * hydraulics as the plant computes them, the chain's rows for phi and theta1 here. */
static void locked_deriv(const hs_model *m, double t, const double *x, const double u[2],
                         double *xd) {
  hs_plant_out out;
  hs_plant_deriv(m, t, x, u, xd, &out);
  double q[3], qd[3], M[3][3], h[3];
  hs_model_coords(m, x, q, qd);
  qd[2] = 0.0;
  hs_arm_dynamics(&m->arm, q, qd, M, h);
  const double r1 = out.torque_joint[0] - h[1];
  double a0 = 0.0, a1;
  if (m->compliant) {
    const double m00 = M[0][0] + m->column.j_top, m01 = M[0][1], m11 = M[1][1];
    const double r0 = out.column_torque - h[0];
    const double det = m00 * m11 - m01 * m01;
    a0 = (m11 * r0 - m01 * r1) / det;
    a1 = (m00 * r1 - m01 * r0) / det;
    xd[m->off_q] = x[m->off_qd];
    xd[m->off_qd] = a0;
  } else {
    a1 = r1 / M[1][1];
  }
  xd[m->off_theta[0]] = x[m->off_omega[0]];
  xd[m->off_omega[0]] = a1;
  xd[m->off_theta[1]] = 0.0;
  xd[m->off_omega[1]] = 0.0;
}

static void plant_deriv(const hs_model *m, double t, const double *x, const double u[2],
                        double *xd) {
  hs_plant_deriv(m, t, x, u, xd, NULL);
}

typedef void (*deriv_fn)(const hs_model *, double, const double *, const double *, double *);

/* valve 1's command (V): a 6 Hz sine of 3 V, enough to swing the load some 10 degrees
 * and load the chambers by MPa, inside the stops */
static double command(double t) { return 3.0 * sin(2.0 * HS_PI * 6.0 * t); }

/* classical RK4 of f at step dt for n steps, the command held over each step */
static void rk4(const hs_model *m, deriv_fn f, double *x, double dt, long n, double *work) {
  const int nx = m->nx;
  double *k1 = work, *k2 = k1 + nx, *k3 = k2 + nx, *k4 = k3 + nx, *y = k4 + nx;
  for (long s = 0; s < n; ++s) {
    const double t = (double)s * dt, u[2] = {command(t), 0.0};
    f(m, t, x, u, k1);
    for (int i = 0; i < nx; ++i) y[i] = x[i] + 0.5 * dt * k1[i];
    f(m, t + 0.5 * dt, y, u, k2);
    for (int i = 0; i < nx; ++i) y[i] = x[i] + 0.5 * dt * k2[i];
    f(m, t + 0.5 * dt, y, u, k3);
    for (int i = 0; i < nx; ++i) y[i] = x[i] + dt * k3[i];
    f(m, t + dt, y, u, k4);
    for (int i = 0; i < nx; ++i) x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
  }
}

static void against_locked_arm(int compliant) {
  const hs_plant_params p1 = rig_plant(1, compliant), p2 = rig_plant(2, compliant);
  hs_model *m1 = model_of(&p1), *m2 = model_of(&p2);
  /* the one-joint plant is the two-joint one without joint 2's states */
  assert_int_equal(m1->nx, m2->nx - 2 - 2 - m2->valve[1].nstate);
  const double th[2] = {5.0 * HS_DEG, p1.arm.fixed_theta2};
  double *x1 = calloc((size_t)(m1->nx + m2->nx) * 6u, sizeof(double));
  assert_non_null(x1);
  double *x2 = x1 + m1->nx, *work = x2 + m2->nx;
  hs_model_rest_state(m1, th, x1);
  hs_model_rest_state(m2, th, x2);
  const double dt = 1e-5;
  double worst = 0.0;
  int worst_i = 0;
  for (int seg = 0; seg < 20; ++seg) { /* 0.2 s in 10 ms pieces, compared after each */
    rk4(m1, plant_deriv, x1, dt, 1000, work);
    rk4(m2, locked_deriv, x2, dt, 1000, work);
    for (int i = 0; i < m1->nx; ++i) {
      const int j = hs_model_state_index(m2, m1->states[i].name);
      assert_true(j >= 0);
      const double d = fabs(x1[i] - x2[j]) / m1->states[i].scale;
      if (d > worst) {
        worst = d;
        worst_i = i;
      }
    }
    assert_true(x2[m2->off_theta[1]] == p1.arm.fixed_theta2); /* locked */
  }
  double q[3], qd[3];
  hs_model_coords(m1, x1, q, qd);
  print_message("one joint vs the two-joint arm with joint 2 locked, %s support, 0.2 s: "
                "theta1 %.4g deg, largest difference %.3g of %s's scale\n",
                compliant ? "compliant" : "rigid", q[1] / HS_DEG, worst,
                m1->states[worst_i].name);
  /* the motion is real: the load swings and the chambers carry MPa */
  assert_true(fabs(q[1] - th[0]) > 1.0 * HS_DEG || fabs(qd[1]) > 0.1);
  if (compliant) assert_true(fabs(q[0]) > 1e-6);
  assert_true(worst < 1e-9);
  free(x1);
  hs_model_free(&m1);
  hs_model_free(&m2);
}

static void test_locked_arm_rigid(void **state) {
  (void)state;
  against_locked_arm(0);
}

static void test_locked_arm_compliant(void **state) {
  (void)state;
  against_locked_arm(1);
}

/* Valve blocked (critically lapped at null), no leakage or friction: the load on its two
 * oil springs. The linearised plant's hydraulic pair is Merritt's w_h. */
static void test_merritt_frequency(void **state) {
  (void)state;
  hs_plant_params p = rig_plant(1, 0);
  p.valve[0].underlap = 0.0;
  p.actuator[0].leak_area = 0.0;
  p.actuator[0].leak_laminar = 0.0;
  p.actuator[0].viscous = 0.0;
  p.actuator[0].coulomb = 0.0;
  p.actuator[0].stiction = 0.0;
  hs_model *m = model_of(&p);
  const hs_actuator_params *ap = &m->actuator[0].p;
  const double th[2] = {0.3 * ap->angle_min + 0.7 * ap->angle_max, p.arm.fixed_theta2};
  double *x = calloc((size_t)m->nx, sizeof *x);
  assert_non_null(x);
  hs_model_rest_state(m, th, x);
  x[m->off_pa[0]] += 1.0e6; /* unequal pressures: the moduli differ with air */
  x[m->off_pb[0]] -= 1.0e6;
  const double pa = x[m->off_pa[0]], pb = x[m->off_pb[0]];
  const double D = ap->displacement;
  const double va = ap->dead_volume + D * (th[0] - ap->angle_min);
  const double vb = ap->dead_volume + D * (ap->angle_max - th[0]);
  double q[3] = {0.0, th[0], p.arm.fixed_theta2}, qd[3] = {0.0, 0.0, 0.0}, M[3][3], h[3];
  hs_arm_dynamics(&m->arm, q, qd, M, h);
  const double J = M[1][1];
  const double k = D * D * (hs_fluid_bulk_modulus(&m->fluid, pa) / va +
                            hs_fluid_bulk_modulus(&m->fluid, pb) / vb);
  const double wh = sqrt(k / J);
  /* the pressure difference accelerates the load: linearise where it is balanced, i.e.
   * about the state itself with the torque as an offset (the Jacobian does not see it) */
  const double u[2] = {0.0, 0.0};
  hs_linear *l = NULL;
  hs_error err = {0};
  assert_int_equal(hs_linearize_plant(m, 0.0, x, u, &l, &err), HS_OK);
  hs_mode *md = calloc((size_t)m->nx, sizeof *md);
  int n = 0;
  assert_int_equal(hs_linear_modes(l, md, &n, &err), HS_OK);
  double best = INFINITY, f_pair = 0.0;
  for (int i = 0; i < n; ++i)
    if (md[i].im > 0.0 && fabs(md[i].freq - wh / (2.0 * HS_PI)) < best) {
      best = fabs(md[i].freq - wh / (2.0 * HS_PI));
      f_pair = md[i].freq;
    }
  print_message("Merritt: J = %.4g kg m^2, w_h = %.6g rad/s (%.5g Hz); linearised plant %.5g "
                "Hz\n", J, wh, wh / (2.0 * HS_PI), f_pair);
  assert_rel(f_pair, wh / (2.0 * HS_PI), 1e-6, 0.0);
  /* the rig's inertia about joint 1: 13 kg at 0.17 m, the link, both rotors */
  assert_true(J > 13.0 * 0.17 * 0.17 && J < 13.0 * 0.17 * 0.17 + 0.1);
  free(md);
  hs_linear_free(&l);
  free(x);
  hs_model_free(&m);
}

/* No joint-2 state; joint 1's states named as in the two-joint plant; joint 2's views
 * are its fixed angle, at rest, and NaN for the hardware it does not have. */
static void test_layout(void **state) {
  (void)state;
  const hs_plant_params p1 = rig_plant(1, 0), p2 = rig_plant(2, 0);
  hs_model *m1 = model_of(&p1), *m2 = model_of(&p2);
  assert_int_equal(m1->njoints, 1);
  assert_int_equal(m1->nq, 1);
  assert_int_equal(m2->njoints, 2);
  for (int i = 0; i < m1->nx; ++i) {
    const char *nm = m1->states[i].name;
    assert_null(strchr(nm, '2'));
    const int j = hs_model_state_index(m2, nm);
    assert_true(j >= 0);
    assert_string_equal(m1->states[i].unit, m2->states[j].unit);
    assert_true(m1->states[i].lo == m2->states[j].lo && m1->states[i].hi == m2->states[j].hi);
  }
  assert_int_equal(m1->off_pa[1], -1);
  assert_int_equal(m1->off_valve[1], -1);
  assert_int_equal(m1->off_theta[1], -1);
  double *x = calloc((size_t)m1->nx, sizeof *x), q[3], qd[3];
  const double th[2] = {0.1, 0.0};
  hs_model_rest_state(m1, th, x);
  hs_model_coords(m1, x, q, qd);
  assert_true(q[1] == 0.1 && q[2] == p1.arm.fixed_theta2 && qd[2] == 0.0);
  assert_true(isnan(hs_model_chamber_pressure(m1, x, 1, 0)));
  assert_true(isnan(hs_model_spool(m1, x, 1)));
  assert_true(hs_model_chamber_pressure(m1, x, 0, 1) == x[m1->off_pb[0]]);
  free(x);
  hs_model_free(&m1);
  hs_model_free(&m2);
}

/* A joint count other than 1 or 2, or a held angle out of range, is refused naming the
 * key and the value. */
static void test_bad_joint_count(void **state) {
  (void)state;
  hs_plant_params p = rig_plant(3, 0);
  hs_model *m = NULL;
  hs_error err = {0};
  assert_int_equal(hs_model_create(&p, &m, &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "arm.joints = 3"));
  p = rig_plant(1, 0);
  p.arm.fixed_theta2 = NAN;
  assert_int_equal(hs_model_create(&p, &m, &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "arm.fixed_theta2_rad = nan"));
  assert_null(m);
  /* through the scenario keys */
  hs_experiment_params e;
  assert_int_equal(hs_experiment_preset("rig-p2", &e), HS_OK);
  assert_int_equal(hs_param_set(&e, "plant.arm.joints=0", &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "plant.arm.joints"));
}

/* A joint held rigid has no actuator: its stops do not constrain the reference (the rig
 * was refused when actuator 2's stops excluded the held angle), and the loop starts joint
 * 2 at the held angle whatever initial angle the scenario gives it. */
static void test_held_joint_has_no_stops(void **state) {
  (void)state;
  hs_experiment_params e;
  assert_int_equal(hs_experiment_preset("rig-p2", &e), HS_OK);
  e.plant.actuator[1].angle_min = e.plant.arm.fixed_theta2 + 0.3; /* held angle outside */
  e.initial_from_traj = 0;
  e.initial_theta[0] = 0.1;
  e.initial_theta[1] = -2.0; /* ignored: joint 2 is held at fixed_theta2 */
  hs_loop *L = NULL;
  hs_error err = {0};
  assert_int_equal(hs_loop_create(&e, HS_LOOP_SCENARIO, &L, &err), HS_OK);
  double th[2];
  hs_loop_initial_angles(L, th);
  assert_true(th[0] == 0.1);
  assert_true(th[1] == e.plant.arm.fixed_theta2);
  hs_loop_free(&L);
  /* the two-joint arm still refuses a reference outside actuator 2's stops */
  e.plant.arm.joints = 2;
  e.initial_from_traj = 1;
  assert_int_equal(hs_loop_create(&e, HS_LOOP_SCENARIO, &L, &err), HS_EUNREACHABLE);
  assert_non_null(strstr(err.msg, "actuator2's stops"));
  assert_null(L);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_locked_arm_rigid),     cmocka_unit_test(test_locked_arm_compliant),
      cmocka_unit_test(test_merritt_frequency),    cmocka_unit_test(test_layout),
      cmocka_unit_test(test_bad_joint_count),      cmocka_unit_test(test_held_joint_has_no_stops),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
