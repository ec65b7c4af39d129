/* Controllers against independent truths: the closed-form first-order closed loop, a
 * naive PI for wind-up, the continuous derivative filter, and the geometry of a base
 * rotated by a known angle. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "hscara/hscara.h"
#include "testutil.h"

/* First-order plant y' = (K u - y)/T, u held over each step: exact step (no
 * integration error), so any difference from the continuous closed form is the
 * controller's zero-order hold, O(h/tau). */
static double plant_step(double y, double u, double K, double T, double h) {
  double a = exp(-h / T);
  return a * y + (1.0 - a) * K * u;
}

static void pid_p(hs_pid_params *p, double kp) {
  hs_pid_params_default(p);
  p->kp = kp;
  p->ti = 0.0;
  p->td = 0.0;
}

/* P-only on K/(Ts+1): y(t) = r K Kp/(1 + K Kp) (1 - exp(-(1 + K Kp) t / T)). */
static void test_p_first_order_closed_form(void **state) {
  (void)state;
  const double K = 2.0, T = 0.1, kp = 1.5, r = 0.7, h = 1e-6;
  hs_pid c;
  hs_pid_params p;
  pid_p(&p, kp);
  assert_int_equal(hs_pid_init(&c, &p, h, 1e9, "test", NULL), HS_OK);
  const double gain = K * kp, tau = T / (1.0 + gain), yinf = r * gain / (1.0 + gain);
  double y = 0.0, maxerr = 0.0;
  for (long k = 0; k < 200000; ++k) { /* 0.2 s = 10 tau */
    double u = hs_pid_update(&c, r, 0.0, y);
    y = plant_step(y, u, K, T, h);
    double t = (double)(k + 1) * h;
    double truth = yinf * (1.0 - exp(-t / tau));
    if (fabs(y - truth) > maxerr) maxerr = fabs(y - truth);
  }
  /* ZOH delays the loop by about h/2: error ~ yinf (h/2)/tau * e^-1 ~ 4e-6 */
  printf("  P loop vs exponential: max error %.3g (yinf %.3g)\n", maxerr, yinf);
  assert_true(maxerr < 1e-5 * yinf / 0.5);
}

/* PI, conditional integration and back-calculation versus a naive PI (written here)
 * after a long saturation: the reference is unreachable for 5 s, then reachable. */
static double recovery_time(int mode, double *integral_peak) {
  const double K = 1.0, T = 0.05, h = 1e-4, umax = 1.0, kp = 2.0, ti = 0.2;
  hs_pid c;
  hs_pid_params p;
  pid_p(&p, kp);
  p.ti = ti;
  p.antiwindup = mode == 1 ? HS_AW_BACKCALC : HS_AW_CONDITIONAL;
  assert_int_equal(hs_pid_init(&c, &p, h, umax, "test", NULL), HS_OK);
  double y = 0.0, naive_i = 0.0, t_back = -1.0;
  *integral_peak = 0.0;
  for (long k = 0; k < 100000; ++k) {
    double t = (double)k * h;
    double r = t < 5.0 ? 5.0 : 0.5; /* y can reach at most K umax = 1 */
    double u;
    if (mode == 2) { /* naive: integrate always, clip the output */
      double e = r - y;
      double v = kp * e + naive_i;
      naive_i += kp * h / ti * e;
      u = v > umax ? umax : (v < -umax ? -umax : v);
      if (fabs(naive_i) > *integral_peak) *integral_peak = fabs(naive_i);
    } else {
      u = hs_pid_update(&c, r, 0.0, y);
      if (fabs(c.integral) > *integral_peak) *integral_peak = fabs(c.integral);
    }
    y = plant_step(y, u, K, T, h);
    if (t >= 5.0 && t_back < 0.0 && fabs(y - 0.5) < 0.05) t_back = t - 5.0;
  }
  return t_back;
}

static void test_antiwindup(void **state) {
  (void)state;
  double ip_cond, ip_back, ip_naive;
  double t_cond = recovery_time(0, &ip_cond);
  double t_back = recovery_time(1, &ip_back);
  double t_naive = recovery_time(2, &ip_naive);
  printf("  recovery after 5 s saturation: conditional %.3f s (|I| <= %.3g), backcalc %.3f s "
         "(|I| <= %.3g), naive %.3f s (|I| <= %.3g)\n",
         t_cond, ip_cond, t_back, ip_back, t_naive, ip_naive);
  /* the unsaturated closed loop (tau = T/(1 + K kp) = 17 ms) gets there in ~0.05 s */
  assert_true(t_cond > 0.0 && t_cond < 0.3);
  /* back-calculation with Tt = Ti unwinds on the integral time scale: bounded, slower */
  assert_true(t_back > 0.0 && t_back < 1.0);
  /* the naive integral grows by kp/ti * 4 * 5 s = 200 and needs seconds to unwind */
  assert_true(t_naive > 2.0 || t_naive < 0.0);
  assert_true(ip_cond < 2.0 && ip_back < 2.0 && ip_naive > 50.0);
}

/* Integral over n samples of constant error: exactly Kp h/Ti e n (forward Euler). */
static void test_integral_per_sample(void **state) {
  (void)state;
  hs_pid c;
  hs_pid_params p;
  pid_p(&p, 3.0);
  p.ti = 0.25;
  const double h = 1e-3;
  assert_int_equal(hs_pid_init(&c, &p, h, 1e9, "test", NULL), HS_OK);
  double u = 0.0;
  for (int k = 0; k < 100; ++k) u = hs_pid_update(&c, 0.1, 0.0, 0.0);
  /* u_99 = Kp e + Kp h/Ti e * 99 */
  assert_rel(u, 3.0 * 0.1 + 3.0 * h / 0.25 * 0.1 * 99.0, 1e-12, 1e-12);
}

/* Derivative on the measurement, first-order filtered: for y = a t the continuous
 * filter gives D(t) = -Kp Td a (1 - exp(-t/Tf)); a reference step gives no kick. */
static void test_derivative_filter(void **state) {
  (void)state;
  hs_pid c;
  hs_pid_params p;
  pid_p(&p, 2.0);
  p.td = 0.05;
  p.deriv_filter_n = 10.0; /* Tf = 5 ms */
  const double h = 1e-5, a = 3.0;
  assert_int_equal(hs_pid_init(&c, &p, h, 1e9, "test", NULL), HS_OK);
  assert_rel(c.tf, 0.005, 1e-12, 0.0);
  double maxerr = 0.0;
  hs_pid_update(&c, 0.0, 0.0, 0.0);
  for (long k = 1; k <= 5000; ++k) {
    double t = (double)k * h;
    hs_pid_update(&c, 0.0, 0.0, a * t);
    double truth = -2.0 * 0.05 * a * (1.0 - exp(-t / 0.005));
    if (fabs(c.deriv - truth) > maxerr) maxerr = fabs(c.deriv - truth);
  }
  printf("  filtered derivative vs continuous: max error %.3g of %.3g\n", maxerr, 0.3);
  assert_true(maxerr < 0.3 * 2.0 * h / 0.005); /* backward Euler: O(h/Tf) */
  /* reference step, measurement constant: derivative stays 0 (weight c = 0) */
  hs_pid_reset(&c);
  hs_pid_update(&c, 0.0, 0.0, 0.2);
  double u = hs_pid_update(&c, 1.0, 0.0, 0.2);
  assert_true(c.deriv == 0.0);
  assert_rel(u, 2.0 * 0.8, 1e-14, 1e-14);
  /* with weight 1 the same step kicks by Kp Td/(Tf + h) */
  p.deriv_weight = 1.0;
  assert_int_equal(hs_pid_init(&c, &p, h, 1e9, "test", NULL), HS_OK);
  hs_pid_update(&c, 0.0, 0.0, 0.2);
  hs_pid_update(&c, 1.0, 0.0, 0.2);
  assert_rel(c.deriv, 2.0 * 0.05 / (0.005 + h), 1e-12, 0.0);
}

static void test_saturation_and_errors(void **state) {
  (void)state;
  hs_pid c;
  hs_pid_params p;
  pid_p(&p, 100.0);
  assert_int_equal(hs_pid_init(&c, &p, 1e-3, 3.2, "control.joint1", NULL), HS_OK);
  assert_rel(hs_pid_update(&c, 1.0, 0.0, 0.0), 3.2, 0.0, 1.0);
  assert_rel(hs_pid_update(&c, -1.0, 0.0, 0.0), -3.2, 0.0, 1.0);
  assert_true(c.saturated);
  hs_error err = {0};
  p.ti = -1.0;
  assert_int_equal(hs_pid_init(&c, &p, 1e-3, 3.2, "control.joint1", &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "control.joint1.ti_s = -1"));
}

/* An arm with its joint 1 off the column axis, so that the twist moves A. */
static void offset_arm(hs_arm *arm) {
  hs_arm_params ap;
  hs_arm_params_default(&ap);
  ap.base_radius = 0.25;
  ap.base_angle = 0.7;
  assert_int_equal(hs_arm_init(arm, &ap, NULL), HS_OK);
}

static void rot(double phi, const double v[2], double out[2]) {
  double c = cos(phi), s = sin(phi);
  out[0] = c * v[0] - s * v[1];
  out[1] = s * v[0] + c * v[1];
}

/* The identity behind hs_control_input.have_twist: with joint 1 on the column axis
 * (A0 = 0) and exact instruments, the camera reads the EE as hs_arm_ee_fixed computes it,
 * R(phi) fk(theta), and the estimate from it and the encoders' fk(theta) is phi itself:
 * the formula (FK, FK turned by phi, atan2) within a few roundings of phi over the whole
 * range |phi| < pi and the joint-2 range, and the controller's set points and commands
 * from the value the same as from the formula's result to 1e-15. */
static void test_twist_identity(void **state) {
  (void)state;
  hs_arm_params ap;
  hs_arm_params_default(&ap);
  hs_arm arm;
  assert_int_equal(hs_arm_init(&arm, &ap, NULL), HS_OK);
  uint64_t seed = 777;
  double worst = 0.0, worst_sp = 0.0;
  hs_control_params cp;
  hs_control_params_default(&cp);
  const double umax[2] = {10.0, 10.0};
  for (int trial = 0; trial < 20000; ++trial) {
    const double phi = trial < 10000 ? hs_test_uniform(&seed, -3.14, 3.14)
                                     : hs_test_uniform(&seed, -1e-3, 1e-3);
    const double q[3] = {phi, hs_test_uniform(&seed, -0.9, 0.9),
                         hs_test_uniform(&seed, 10.0 * HS_DEG, 130.0 * HS_DEG)};
    const double qd[3] = {0.0, 0.0, 0.0};
    double fk[2], cam[2];
    hs_arm_fk(&arm, q[1], q[2], fk);
    hs_arm_ee_fixed(&arm, q, qd, cam, NULL);
    const double est = hs_twist_estimate(fk, cam);
    worst = fmax(worst, fabs(est - phi));
    /* the controller from the formula's inputs and from the value */
    hs_controller c1, c2;
    assert_int_equal(hs_controller_init(&c1, &cp, &arm, 1e-5, umax, NULL), HS_OK);
    assert_int_equal(hs_controller_init(&c2, &cp, &arm, 1e-5, umax, NULL), HS_OK);
    hs_control_input in = {{q[1], q[2]}, {cam[0], cam[1]}, 1, {0.0, 0.0},
                           {q[1] + 0.01, q[2] - 0.01}, {0.1, -0.2}, 1, {fk[0], fk[1]}, 0, 0.0};
    double u1[2], u2[2];
    hs_controller_update(&c1, &in, u1);
    in.have_twist = 1;
    in.twist = phi;
    in.ee_camera[0] = in.ee_camera[1] = NAN; /* not read */
    hs_controller_update(&c2, &in, u2);
    for (int i = 0; i < 2; ++i) {
      worst_sp = fmax(worst_sp, fabs(c1.setpoint[i] - c2.setpoint[i]));
      assert_true(fabs(u1[i] - u2[i]) <= 1e-12 * fmax(1.0, fabs(u1[i])));
    }
    assert_true(fabs(c1.phi_est - c2.phi_est) <= 1e-15);
  }
  printf("  twist estimate of exact instruments against the twist: %.3g rad, set points %.3g "
         "rad\n", worst, worst_sp);
  assert_true(worst <= 1e-15);
  assert_true(worst_sp <= 1e-15);
}

/* Rotate the base by phi: C' = R(phi)(A0 + fk(theta)). The estimate recovers phi, and
 * the modified set points put the EE on D in the rotated frame. */
static void test_setpoint_geometry(void **state) {
  (void)state;
  hs_arm arm;
  offset_arm(&arm);
  /* A0 from the parameters, independently of hs_arm_base_point */
  const double a0[2] = {0.25 * cos(0.7), 0.25 * sin(0.7)};
  uint64_t seed = 12345;
  double max_phi_err = 0.0, max_pos_err = 0.0;
  int checked = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    double phi = hs_test_uniform(&seed, -0.3, 0.3);
    double th[2] = {hs_test_uniform(&seed, -1.0, 1.0), hs_test_uniform(&seed, 0.2, 2.5)};
    double l1 = 0.5, l2 = 0.49;
    double fk[2] = {l1 * cos(th[0]) + l2 * cos(th[0] + th[1]),
                    l1 * sin(th[0]) + l2 * sin(th[0] + th[1])};
    double c_enc[2] = {a0[0] + fk[0], a0[1] + fk[1]}, c_cam[2];
    rot(phi, c_enc, c_cam);
    double est = hs_twist_estimate(c_enc, c_cam);
    if (fabs(est - phi) > max_phi_err) max_phi_err = fabs(est - phi);
    /* a desired point in the fixed frame; skip it if the rotated frame cannot reach it */
    double d[2] = {hs_test_uniform(&seed, -0.6, 0.9), hs_test_uniform(&seed, -0.6, 0.9)}, tm[2];
    if (hs_setpoint_modify(&arm, d, est, 1, tm) != HS_OK) continue;
    double q[3] = {phi, tm[0], tm[1]}, qd[3] = {0, 0, 0}, pos[2];
    hs_arm_ee_fixed(&arm, q, qd, pos, NULL);
    double e = hypot(pos[0] - d[0], pos[1] - d[1]);
    if (e > max_pos_err) max_pos_err = e;
    ++checked;
  }
  printf("  set-point modification: %d points, twist error %.3g rad, EE error %.3g m\n",
         checked, max_phi_err, max_pos_err);
  assert_true(checked > 500);
  assert_true(max_phi_err < 1e-9);
  assert_true(max_pos_err < 1e-9);
}

static void make_controller(hs_controller *c, const hs_arm *arm, hs_setpoint_mode mode) {
  hs_control_params cp;
  hs_control_params_default(&cp);
  cp.mode = mode;
  for (int i = 0; i < 2; ++i) {
    cp.joint[i].kp = 1.0;
    cp.joint[i].td = 0.0;
  }
  const double umax[2] = {1e9, 1e9};
  assert_int_equal(hs_controller_init(c, &cp, arm, 1e-3, umax, NULL), HS_OK);
}

/* Joint 1 on the column axis (the default arm, A0 = 0): the controller's modified set
 * points are the reference's with theta1 - phi (no IK). Against the geometry: FK in the
 * base twisted by the estimate lands on D, and the IK of the rotated point
 * (hs_setpoint_modify) gives the same angles modulo 2 pi. */
static void test_setpoint_on_axis_is_a_joint1_turn(void **state) {
  (void)state;
  hs_arm arm;
  hs_arm_params ap;
  hs_arm_params_default(&ap);
  assert_true(ap.base_radius == 0.0);
  assert_int_equal(hs_arm_init(&arm, &ap, NULL), HS_OK);
  hs_controller c;
  make_controller(&c, &arm, HS_SETPOINT_COMPENSATED);
  uint64_t seed = 777;
  double max_pos = 0.0, max_ang = 0.0;
  for (int trial = 0; trial < 2000; ++trial) {
    const double phi = hs_test_uniform(&seed, -0.3, 0.3);
    const double th[2] = {hs_test_uniform(&seed, -3.0, 3.0), hs_test_uniform(&seed, 0.1, 2.8)};
    double fk[2], cam[2];
    hs_arm_fk(&arm, th[0], th[1], fk);
    rot(phi, fk, cam);
    /* the arm is where the reference wants it (encoders = reference), the base twisted */
    hs_control_input in = {{th[0], th[1]}, {cam[0], cam[1]}, 1, {fk[0], fk[1]},
                           {th[0], th[1]}, {0, 0}, 0, {0, 0}, 0, 0.0};
    double u[2], tm[2];
    hs_controller_update(&c, &in, u);
    double q[3] = {phi, c.setpoint[0], c.setpoint[1]}, qd[3] = {0, 0, 0}, pos[2];
    hs_arm_ee_fixed(&arm, q, qd, pos, NULL);
    max_pos = fmax(max_pos, hypot(pos[0] - fk[0], pos[1] - fk[1]));
    assert_int_equal(hs_setpoint_modify(&arm, in.desired, c.phi_est, 1, tm), HS_OK);
    for (int i = 0; i < 2; ++i) {
      double d = remainder(c.setpoint[i] - tm[i], 2.0 * HS_PI);
      max_ang = fmax(max_ang, fabs(d));
    }
    assert_rel(c.setpoint[1], th[1], 1e-15, 0.0);
  }
  printf("  on-axis set points: EE error %.3g m, IK difference (mod 2 pi) %.3g rad\n", max_pos,
         max_ang);
  assert_true(max_pos < 1e-9);
  assert_true(max_ang < 1e-9);
  assert_int_equal(c.ik_failures, 0);
}

/* The controller end to end: camera of a twisted arm -> modified set points; an
 * unreachable modified point keeps the last set point and is counted; conventional
 * mode tracks the trajectory's own set points. */
static void test_controller_modes(void **state) {
  (void)state;
  hs_arm arm;
  offset_arm(&arm);
  const double a0[2] = {0.25 * cos(0.7), 0.25 * sin(0.7)};
  hs_controller c;
  make_controller(&c, &arm, HS_SETPOINT_COMPENSATED);
  const double phi = 0.05, th[2] = {0.2, 1.2};
  double fk[2], c_enc[2], cam[2];
  hs_arm_fk(&arm, th[0], th[1], fk);
  c_enc[0] = a0[0] + fk[0];
  c_enc[1] = a0[1] + fk[1];
  rot(phi, c_enc, cam);
  hs_control_input in = {{th[0], th[1]}, {cam[0], cam[1]}, 1, {0.6, 0.4}, {0.1, 1.0}, {0, 0}, 0, {0, 0}, 0, 0.0};
  double u[2];
  hs_controller_update(&c, &in, u);
  assert_rel(c.phi_est, phi, 1e-9, 1.0);
  double q[3] = {phi, c.setpoint[0], c.setpoint[1]}, qd[3] = {0, 0, 0}, pos[2];
  hs_arm_ee_fixed(&arm, q, qd, pos, NULL);
  assert_true(hypot(pos[0] - 0.6, pos[1] - 0.4) < 1e-9);
  assert_rel(u[0], c.setpoint[0] - th[0], 1e-12, 1e-12); /* Kp = 1 */
  double held[2] = {c.setpoint[0], c.setpoint[1]};
  /* a desired point at the edge of reach in a direction where rotating it by -phi about
   * O' (not A) takes it out of the annulus around A */
  double tm[2];
  int found = 0;
  for (int k = 0; k < 64 && !found; ++k) {
    double dir = 2.0 * HS_PI * k / 64.0;
    in.desired[0] = a0[0] + 0.9899 * cos(dir);
    in.desired[1] = a0[1] + 0.9899 * sin(dir);
    found = hs_setpoint_modify(&arm, in.desired, phi, 1, tm) == HS_EUNREACHABLE;
  }
  assert_true(found);
  hs_controller_update(&c, &in, u);
  assert_int_equal(c.ik_failures, 1);
  assert_true(c.setpoint[0] == held[0] && c.setpoint[1] == held[1]);
  /* conventional: set points are the trajectory's */
  hs_controller cc;
  make_controller(&cc, &arm, HS_SETPOINT_CONVENTIONAL);
  hs_controller_update(&cc, &in, u);
  assert_true(cc.setpoint[0] == in.theta_ref[0] && cc.setpoint[1] == in.theta_ref[1]);
  assert_int_equal(cc.ik_failures, 0);
  assert_true(cc.phi_est == 0.0);
}

/* Gain and low-pass on the twist estimate: with g the set points are exactly those of
 * a base twisted by g phi (FK in that frame lands on D); with a filter time T and a
 * constant twist, after k samples phi_f = phi (1 - (T/(T + h))^k) (backward Euler); and
 * g = 0 gives the conventional set points. */
static void test_twist_gain_and_filter(void **state) {
  (void)state;
  hs_arm arm;
  offset_arm(&arm);
  const double a0[2] = {0.25 * cos(0.7), 0.25 * sin(0.7)};
  const double phi = 0.04, th[2] = {0.2, 1.2}, h = 1e-3, T = 0.02;
  double fk[2], c_enc[2], cam[2];
  hs_arm_fk(&arm, th[0], th[1], fk);
  c_enc[0] = a0[0] + fk[0];
  c_enc[1] = a0[1] + fk[1];
  rot(phi, c_enc, cam);
  const double gains[3] = {-1.0, 0.0, 0.5};
  for (int gi = 0; gi < 3; ++gi) {
    hs_control_params cp;
    hs_control_params_default(&cp);
    cp.mode = HS_SETPOINT_COMPENSATED;
    cp.twist_gain = gains[gi];
    cp.twist_filter_time = T;
    for (int i = 0; i < 2; ++i) cp.joint[i].kp = 1.0;
    const double umax[2] = {1e9, 1e9};
    hs_controller c;
    assert_int_equal(hs_controller_init(&c, &cp, &arm, h, umax, NULL), HS_OK);
    hs_control_input in = {{th[0], th[1]}, {cam[0], cam[1]}, 1, {0.6, 0.4}, {0.1, 1.0}, {0, 0}, 0, {0, 0}, 0, 0.0};
    double u[2];
    for (int k = 1; k <= 30; ++k) {
      hs_controller_update(&c, &in, u);
      double expect = phi * (1.0 - pow(T / (T + h), k));
      assert_rel(c.phi_filt, expect, 1e-12, 1e-15);
      assert_rel(c.phi_est, phi, 1e-9, 1.0);
    }
    if (gains[gi] == 0.0) {
      assert_true(c.setpoint[0] == in.theta_ref[0] && c.setpoint[1] == in.theta_ref[1]);
    } else {
      double used = gains[gi] * c.phi_filt;
      double q[3] = {used, c.setpoint[0], c.setpoint[1]}, qd[3] = {0, 0, 0}, pos[2];
      hs_arm_ee_fixed(&arm, q, qd, pos, NULL);
      assert_true(hypot(pos[0] - 0.6, pos[1] - 0.4) < 1e-9);
    }
  }
  hs_control_params bad;
  hs_control_params_default(&bad);
  bad.twist_filter_time = -1.0;
  hs_controller c;
  hs_error err = {0};
  const double umax[2] = {1, 1};
  assert_int_equal(hs_controller_init(&c, &bad, &arm, h, umax, &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "control.twist_filter_time_s"));
}

/* The continuous evaluation of the PID (control.evaluation continuous) against the
 * textbook law in ODE form (K. J. Astrom & T. Hagglund, Advanced PID Control, 2006,
 * sec. 3.5 and 3.6): u = sat(Kp e + I + Kp Td/Tf (c r - y - x_d)), I' = Kp/Ti e, x_d' =
 * (c r - y - x_d)/Tf; while saturated, conditional integration stops I' when e pushes
 * further out, back-calculation adds (u - v)/Tt with Tt = sqrt(Ti Td). */
static void test_pid_continuous_form(void **state) {
  (void)state;
  hs_pid_params p;
  hs_pid_params_default(&p);
  p.kp = 4.0;
  p.ti = 0.5;
  p.td = 0.02;
  p.deriv_filter_n = 10.0;
  p.deriv_weight = 0.0;
  hs_pid c;
  const double umax = 10.0, tf = 0.002;
  assert_int_equal(hs_pid_init(&c, &p, 1e-4, umax, "test", NULL), HS_OK);
  double xi = 0.3, xd = -0.05, dxi = NAN, dxd = NAN;
  const double r = 0.2, y = 0.1, e = r - y, ds = -y; /* derivative on the measurement */
  double u = hs_pid_cont_eval(&c, r, 0.0, y, &xi, &xd, &dxi, &dxd);
  const double v = p.kp * e + xi + p.kp * p.td / tf * (ds - xd);
  assert_true(fabs(u - v) < 1e-12 * fabs(v));
  assert_true(fabs(dxi - p.kp / p.ti * e) < 1e-12);
  assert_true(fabs(dxd - (ds - xd) / tf) < 1e-9);
  /* saturated and winding: conditional integration stops */
  xi = 20.0;
  u = hs_pid_cont_eval(&c, r, 0.0, y, &xi, &xd, &dxi, &dxd);
  assert_true(u == umax);
  assert_true(dxi == 0.0);
  /* back-calculation pulls the integral back at (u - v)/sqrt(Ti Td) */
  p.antiwindup = HS_AW_BACKCALC;
  assert_int_equal(hs_pid_init(&c, &p, 1e-4, umax, "test", NULL), HS_OK);
  u = hs_pid_cont_eval(&c, r, 0.0, y, &xi, &xd, &dxi, &dxd);
  const double v2 = p.kp * e + xi + p.kp * p.td / tf * (ds - xd);
  const double want = p.kp / p.ti * e + (umax - v2) / sqrt(p.ti * p.td);
  assert_true(u == umax);
  assert_true(fabs(dxi - want) < 1e-12 * fabs(want));
  /* no integral, no derivative: a P law with its feedforward */
  p.ti = 0.0;
  p.td = 0.0;
  p.velocity_ff = 0.5;
  assert_int_equal(hs_pid_init(&c, &p, 1e-4, umax, "test", NULL), HS_OK);
  u = hs_pid_cont_eval(&c, r, 2.0, y, NULL, NULL, NULL, NULL);
  assert_true(fabs(u - (p.kp * e + 0.5 * 2.0)) < 1e-12);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_p_first_order_closed_form),
      cmocka_unit_test(test_pid_continuous_form),
      cmocka_unit_test(test_antiwindup),
      cmocka_unit_test(test_integral_per_sample),
      cmocka_unit_test(test_derivative_filter),
      cmocka_unit_test(test_saturation_and_errors),
      cmocka_unit_test(test_setpoint_geometry), cmocka_unit_test(test_twist_identity),
      cmocka_unit_test(test_controller_modes),
      cmocka_unit_test(test_setpoint_on_axis_is_a_joint1_turn),
      cmocka_unit_test(test_twist_gain_and_filter),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
