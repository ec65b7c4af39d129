#define _POSIX_C_SOURCE 200809L
/* Linearisation against closed forms: the valve's coil and second-order spool, Merritt's
 * hydraulic natural frequency and damping of blocked actuators on the arm's inertia, the
 * clamped-free torsion shaft with a tip inertia, RK4's stability limit, the closed loop's
 * static gain; and `hscara linearize` end to end. */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "hscara/io.h"
#include "hscara/linearize.h"
#include "testutil.h"

static hs_linear *linearize_preset(const char *name, hs_experiment_params *p, int closed) {
  assert_int_equal(hs_experiment_preset(name, p), HS_OK);
  hs_error err = {0};
  hs_linear *l = NULL;
  int rc = hs_linearize_experiment(p, 0.0, closed, &l, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  return l;
}

static int modes_of(const hs_linear *l, hs_mode *md) {
  hs_error err = {0};
  int n = 0;
  assert_int_equal(hs_linear_modes(l, md, &n, &err), HS_OK);
  return n;
}

/* The eigenvalue of the modes nearest to z (conjugates: im >= 0 in the table). */
static double complex nearest(const hs_mode *md, int n, double complex z) {
  double complex best = NAN;
  double d = INFINITY;
  for (int k = 0; k < n; ++k) {
    double complex e = md[k].re + I * md[k].im;
    double complex zz = cimag(z) < 0 ? conj(z) : z;
    if (cabs(e - zz) < d) {
      d = cabs(e - zz);
      best = cimag(z) < 0 ? conj(e) : e;
    }
  }
  return best;
}

static int count_label(const hs_mode *md, int n, const char *label) {
  int c = 0;
  for (int k = 0; k < n; ++k) c += strcmp(md[k].label, label) == 0;
  return c;
}

/* Coil L di/dt = u - R i and spool x'' = wn^2 (i/i_r - x) - 2 zeta wn x' are linear and
 * driven one way (nothing feeds back into them), so they are exact eigenvalues of the
 * plant: -R/L and the roots of s^2 + 2 zeta wn s + wn^2; and the spool's frequency
 * response to the command is their product. */
static void test_valve_closed_form(void **state) {
  (void)state;
  hs_experiment_params p;
  hs_linear *l = linearize_preset("arm-step", &p, 0);
  hs_mode md[64];
  int n = modes_of(l, md);
  const hs_valve_params *v = &p.plant.valve[0];
  assert_int_equal(v->coil_mode, HS_COIL_VOLTAGE);
  assert_int_equal(v->spool_order, HS_SPOOL_SECOND);
  assert_true(v->spool_rate_limit == 0.0);
  const double R = v->coil_resistance, L = v->coil_inductance, wn = v->spool_wn,
               z = v->spool_zeta, ir = v->rated_current;
  double complex coil = nearest(md, n, -R / L);
  assert_rel(creal(coil), -R / L, 1e-6, 0.0);
  double complex disc = csqrt((double complex)(z * z - 1.0));
  double complex s1 = -z * wn + wn * disc, s2 = -z * wn - wn * disc;
  double complex e1 = nearest(md, n, s1), e2 = nearest(md, n, s2);
  assert_true(cabs(e1 - s1) < 1e-6 * wn);
  assert_true(cabs(e2 - s2) < 1e-6 * wn);
  /* the modes there are named after the valve */
  assert_int_equal(count_label(md, n, "spool 1"), z < 1.0 ? 1 : 2);
  assert_int_equal(count_label(md, n, "coil 1"), 1);

  const double f[4] = {1.0, 50.0, 200.0, 1000.0};
  double mag[4], ph[4];
  hs_error err = {0};
  assert_int_equal(hs_linear_freq_response(l, hs_linear_input_index(l, "u1"),
                                           hs_linear_output_index(l, "spool1"), f, 4, mag, ph,
                                           &err),
                   HS_OK);
  for (int k = 0; k < 4; ++k) {
    double w = 2.0 * HS_PI * f[k];
    double complex g = (1.0 / (R + I * w * L)) / ir * wn * wn / (wn * wn - w * w + 2.0 * I * z * wn * w);
    assert_rel(mag[k], cabs(g), 1e-5, 0.0);
    double dph = fmod(ph[k] - carg(g) * 180.0 / HS_PI + 540.0, 360.0) - 180.0;
    assert_true(fabs(dph) < 1e-3);
  }
  hs_linear_free(&l);
}

/* Durand-Kerner: the 4 roots of c[4] s^4 + ... + c[0]. */
static void quartic_roots(const double c[5], double complex r[4]) {
  double complex a[4];
  for (int i = 0; i < 4; ++i) a[i] = c[i] / c[4];
  for (int i = 0; i < 4; ++i) r[i] = cpow(0.4 + 0.9 * I, i) * 100.0;
  for (int it = 0; it < 500; ++it)
    for (int i = 0; i < 4; ++i) {
      double complex pz = ((((r[i] + a[3]) * r[i] + a[2]) * r[i] + a[1]) * r[i]) + a[0];
      double complex den = 1.0;
      for (int j = 0; j < 4; ++j)
        if (j != i) den *= r[i] - r[j];
      r[i] -= pz / den;
    }
}

/* Merritt (Hydraulic Control Systems, 1967, sec. 5.2): a vane actuator with its valve
 * closed (critically lapped, at null: no flow gain with pressure) is an oil spring
 * K = D^2 (beta_a/V_a + beta_b/V_b) (= 4 beta D^2 / V_t at mid-stroke) with a load-
 * pressure leak C: (s + C k) p_L = -k D s theta, k = beta_a/V_a + beta_b/V_b. On the arm's
 * 2 x 2 inertia matrix M the joints obey, after dividing out the two free positions,
 *     det[ M_ij s (s + k_i C_i) + delta_ij K_i ] = 0,
 * a quartic whose roots must be the plant's hydraulic eigenvalues; without leakage they
 * are +-j w with w^2 the roots of det M w^4 - (K1 M22 + K2 M11) w^2 + K1 K2 = 0, each
 * reducing to Merritt's w_h = sqrt(K / J) for a single joint. */
static void check_hydraulic(const hs_experiment_params *p, double tol) {
  hs_error err = {0};
  hs_linear *l = NULL;
  assert_int_equal(hs_linearize_experiment(p, 0.0, 0, &l, &err), HS_OK);
  hs_mode md[64];
  int n = modes_of(l, md);
  hs_model *m = NULL;
  assert_int_equal(hs_model_create(&p->plant, &m, &err), HS_OK);
  assert_int_equal(m->compliant, 0);
  double q[3] = {0.0, l->x0[hs_linear_state_index(l, "theta1")],
                 l->x0[hs_linear_state_index(l, "theta2")]};
  double qd[3] = {0, 0, 0}, M[3][3], h[3];
  hs_arm_dynamics(&m->arm, q, qd, M, h);
  double K[2], a[2];
  for (int i = 0; i < 2; ++i) {
    const hs_actuator_params *ap = &p->plant.actuator[i];
    assert_true(ap->leak_area == 0.0 && ap->viscous == 0.0 && ap->coulomb == 0.0);
    assert_true(p->plant.valve[i].underlap == 0.0);
    double pm = l->x0[m->off_pa[i]];
    double beta = hs_fluid_bulk_modulus(&m->fluid, pm);
    double va = ap->dead_volume + ap->displacement * (q[1 + i] - ap->angle_min);
    double vb = ap->dead_volume + ap->displacement * (ap->angle_max - q[1 + i]);
    double k = beta / va + beta / vb;
    K[i] = ap->displacement * ap->displacement * k;
    a[i] = k * ap->leak_laminar;
  }
  const double m11 = M[1][1], m12 = M[1][2], m22 = M[2][2], det = m11 * m22 - m12 * m12;
  const double c[5] = {K[0] * K[1], m11 * K[1] * a[0] + m22 * K[0] * a[1],
                       det * a[0] * a[1] + m11 * K[1] + m22 * K[0], det * (a[0] + a[1]), det};
  double complex r[4];
  quartic_roots(c, r);
  for (int i = 0; i < 4; ++i) {
    double complex e = nearest(md, n, r[i]);
    print_message("  hydraulic root %d: closed form %10.4f %+10.4fi, linearised %10.4f %+10.4fi 1/s\n",
                  i + 1, creal(r[i]), cimag(r[i]), creal(e), cimag(e));
    assert_true(cabs(e - r[i]) <= tol * cabs(r[i]));
  }
  if (a[0] == 0.0 && a[1] == 0.0) {
    double b = K[0] * m22 + K[1] * m11, w2[2] = {(b - sqrt(b * b - 4.0 * det * K[0] * K[1])) / (2.0 * det),
                                                  (b + sqrt(b * b - 4.0 * det * K[0] * K[1])) / (2.0 * det)};
    for (int i = 0; i < 2; ++i) {
      double complex e = nearest(md, n, I * sqrt(w2[i]));
      assert_rel(cimag(e), sqrt(w2[i]), tol, 0.0);
      assert_true(fabs(creal(e)) < 1e-6 * sqrt(w2[i]));
    }
  }
  hs_model_free(&m);
  hs_linear_free(&l);
}

static void test_merritt_arm_step(void **state) {
  (void)state;
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("arm-step", &p), HS_OK);
  check_hydraulic(&p, 1e-4); /* as the preset is: leaky vanes, one joint overdamped */
  for (int i = 0; i < 2; ++i) p.plant.actuator[i].leak_laminar = 0.0;
  check_hydraulic(&p, 1e-4); /* blocked and leak-free: undamped */
  /* a single joint on its own: joint 2 massless and inertia-free leaves joint 1 the
   * textbook case, w_h = sqrt(4 beta D^2 / (V_t J)) at mid-stroke */
  hs_arm_params *arm = &p.plant.arm;
  arm->link_mass[1] = arm->link_inertia[1] = arm->rotor_mass[1] = arm->ee_mass = 0.0;
  arm->payload_mass = arm->stator_mass[1] = 0.0;
  arm->rotor_inertia[1] = 1e-4; /* joint 2: a tiny inertia, its mode far above joint 1's */
  hs_actuator_params *a1 = &p.plant.actuator[0];
  p.initial_from_traj = 0;
  p.initial_theta[0] = 0.5 * (a1->angle_min + a1->angle_max);
  p.initial_theta[1] = 1.0;
  p.plant.fluid.air_fraction = 0.0; /* beta is the liquid's */
  hs_error err = {0};
  hs_linear *l = NULL;
  assert_int_equal(hs_linearize_experiment(&p, 0.0, 0, &l, &err), HS_OK);
  hs_mode md[64];
  int n = modes_of(l, md);
  hs_model *m = NULL;
  assert_int_equal(hs_model_create(&p.plant, &m, &err), HS_OK);
  double q[3] = {0, p.initial_theta[0], p.initial_theta[1]}, qd[3] = {0, 0, 0}, M[3][3], h[3];
  hs_arm_dynamics(&m->arm, q, qd, M, h);
  const double vt = 2.0 * a1->dead_volume + a1->displacement * (a1->angle_max - a1->angle_min);
  const double j = M[1][1] - M[1][2] * M[1][2] / M[2][2]; /* joint 2 follows freely */
  const double wh = sqrt(4.0 * p.plant.fluid.bulk_modulus * a1->displacement *
                         a1->displacement / (vt * j));
  double complex e = nearest(md, n, I * wh);
  print_message("  Merritt w_h = %.4f rad/s (%.4f Hz), linearised %.4f rad/s\n", wh,
                wh / (2 * HS_PI), cabs(e));
  assert_rel(cabs(e), wh, 1e-3, 0.0);
  hs_model_free(&m);
  hs_linear_free(&l);
}

/* Clamped-free shaft of torsional stiffness G J_t, inertia rho I_p per length, length L,
 * with a tip inertia J: b L tan(b L) = rho I_p L / J, w = b sqrt(G J_t / (rho I_p))
 * (Den Hartog, Mechanical Vibrations, sec. 5.3 / Blevins, Formulas for Natural Frequency
 * and Mode Shape, table 8-19). Joints locked by a very stiff oil: the tip inertia is the
 * whole arm about the column axis (leak-free vanes). The 50 lumped segments converge as 1/N^2: ~1e-3 at
 * the third mode. */
static double shaft_root(double mu, int k) {
  /* the k-th root of x tan x = mu lies in ((k-1) pi, (k-1) pi + pi/2) */
  double lo = (k - 1) * HS_PI + 1e-12, hi = (k - 1) * HS_PI + 0.5 * HS_PI - 1e-12;
  for (int it = 0; it < 200; ++it) {
    double mid = 0.5 * (lo + hi);
    if (mid * tan(mid) < mu) lo = mid;
    else hi = mid;
  }
  return 0.5 * (lo + hi);
}

static void test_column_torsion(void **state) {
  (void)state;
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("line-conventional", &p), HS_OK);
  /* stiff oil and no leak across the vanes: a leak would let the locked joints creep */
  p.plant.fluid.bulk_modulus = 1e14;
  p.plant.fluid.air_fraction = 0.0;
  for (int i = 0; i < 2; ++i) p.plant.actuator[i].leak_laminar = 0.0;
  /* the closed form below is St. Venant torsion: no warping stiffness (C_w = 0, which
   * also frees the base); the modal column with enough modes represents that shaft */
  p.plant.column.warping_restrained = 0;
  p.plant.column.warping_constant = 0.0;
  p.plant.column.model = HS_COLUMN_MODAL;
  p.plant.column.modes = 5;
  hs_error err = {0};
  hs_linear *l = NULL;
  assert_int_equal(hs_linearize_experiment(&p, 0.0, 0, &l, &err), HS_OK);
  hs_mode *md = malloc((size_t)l->nx * sizeof *md);
  int n = modes_of(l, md);
  hs_model *m = NULL;
  assert_int_equal(hs_model_create(&p.plant, &m, &err), HS_OK);
  const hs_column *c = &m->column;
  double q[3] = {0, l->x0[hs_linear_state_index(l, "theta1")],
                 l->x0[hs_linear_state_index(l, "theta2")]};
  double qd[3] = {0, 0, 0}, M[3][3], h[3];
  hs_arm_dynamics(&m->arm, q, qd, M, h);
  const double len = c->p.length, gj = c->p.shear_modulus * c->j_t,
               rho_ip = c->p.density * c->i_p;
  /* with the joints locked the arm turns with the column top: its inertia about the axis
   * is the (phi, phi) entry of the chain's mass matrix in relative coordinates */
  const double mu = rho_ip * len / M[0][0];
  int found = 0;
  for (int k = 1; k <= 3; ++k) {
    char label[32];
    snprintf(label, sizeof label, "column torsion %d", k);
    double w = shaft_root(mu, k) / len * sqrt(gj / rho_ip);
    for (int j = 0; j < n; ++j)
      if (strcmp(md[j].label, label) == 0) {
        print_message("  %s: clamped-free shaft %.4f Hz, linearised %.4f Hz\n", label,
                      w / (2 * HS_PI), md[j].freq);
        assert_rel(md[j].freq * 2 * HS_PI, w, 0.01, 0.0);
        ++found;
      }
  }
  assert_int_equal(found, 3);
  free(md);
  hs_model_free(&m);
  hs_linear_free(&l);
}

/* RK4's stability limit: h |lambda| = 2.78529 on the negative real axis (the real root
 * of 1 + z + z^2/2 + z^3/6 + z^4/24 = 1 other than 0) and 2 sqrt(2) on the imaginary
 * axis; and the bound the plant's modes give is where an RK4 run of the plant starts to
 * grow. */
static int closed_valves(void *ctx, double t, const double *x, double *xdot) {
  static const double u[2] = {0.0, 0.0};
  return hs_plant_deriv((const hs_model *)ctx, t, x, u, xdot, NULL);
}

static void test_rk4_bound(void **state) {
  (void)state;
  hs_mode md[2] = {{-1000.0, 0.0, 0, 0, 0, 0, 0, ""}, {-1e-9, 1.0, 0, 0, 0, 0, 0, ""}};
  int lim;
  assert_rel(hs_linear_rk4_max_step(md, 1, &lim), 2.785293563 / 1000.0, 1e-8, 0.0);
  assert_int_equal(lim, 0);
  assert_rel(hs_linear_rk4_max_step(md + 1, 1, NULL), 2.0 * sqrt(2.0), 1e-5, 0.0);

  hs_experiment_params p;
  hs_linear *l = linearize_preset("arm-step", &p, 0);
  hs_mode mm[64];
  int n = modes_of(l, mm);
  double hmax = hs_linear_rk4_max_step(mm, n, NULL);
  hs_error err = {0};
  hs_model *m = NULL;
  assert_int_equal(hs_model_create(&p.plant, &m, &err), HS_OK);
  double growth[2];
  const double fac[2] = {0.97, 1.03};
  for (int k = 0; k < 2; ++k) {
    hs_rk4 rk;
    assert_int_equal(hs_rk4_init(&rk, m->nx, &err), HS_OK);
    double *x = malloc((size_t)m->nx * sizeof *x);
    memcpy(x, l->x0, (size_t)m->nx * sizeof *x);
    const int js = hs_model_state_index(m, "spool_rate1");
    x[js] = 1e-3 * m->valve[0].p.spool_wn;
    for (int s = 0; s < 400; ++s)
      assert_int_equal(hs_rk4_step(&rk, closed_valves, m, 0.0, fac[k] * hmax, x), 0);
    growth[k] = fabs(x[js]) / (1e-3 * m->valve[0].p.spool_wn);
    free(x);
    hs_rk4_free(&rk);
  }
  print_message("  RK4 bound %.4g s: spool rate after 400 steps x%.3g (0.97 h) and x%.3g (1.03 h)\n",
                hmax, growth[0], growth[1]);
  assert_true(growth[0] < 1.0);
  assert_true(growth[1] > 1.0);
  hs_model_free(&m);
  hs_linear_free(&l);
}

/* The joint loops close around an integrating plant (valve flow -> joint speed), so the
 * static gain from reference to joint angle is exactly 1; the reference reaches the valve
 * command within the sample: D = Kp + Kp Td c / (Tf + h), the sampled PID of control.h
 * (its filtered derivative's input gain Kp Td / (Tf + h)). The map is over one period h. */
static void test_closed_loop(void **state) {
  (void)state;
  hs_experiment_params p;
  hs_linear *l = linearize_preset("arm-step", &p, 1);
  assert_int_equal(l->kind, HS_LINEAR_CLOSED_LOOP);
  const double h = p.control.sample_period > 0.0 ? p.control.sample_period : p.solver.dt;
  assert_rel(l->ts, h, 1e-12, 0.0);
  const double f[1] = {1e-4};
  double mag[1], ph[1];
  hs_error err = {0};
  for (int i = 0; i < 2; ++i) {
    char in[16], out[16];
    snprintf(in, sizeof in, "theta%d_ref", i + 1);
    snprintf(out, sizeof out, "theta%d", i + 1);
    assert_int_equal(hs_linear_freq_response(l, hs_linear_input_index(l, in),
                                             hs_linear_output_index(l, out), f, 1, mag, ph, &err),
                     HS_OK);
    assert_rel(mag[0], 1.0, 1e-3, 0.0);
    snprintf(out, sizeof out, "u%d", i + 1);
    const hs_pid_params *c = &p.control.joint[i];
    double tf = c->deriv_filter_time > 0 ? c->deriv_filter_time : c->td / c->deriv_filter_n;
    double d = c->kp + (c->td > 0 ? c->kp * c->td / (tf + h) * c->deriv_weight : 0.0);
    assert_rel(l->D[hs_linear_output_index(l, out) * l->nu + i], d, 1e-6, 1e-9);
  }
  hs_mode md[64];
  int n = modes_of(l, md);
  for (int k = 0; k < n; ++k) assert_true(md[k].re <= 0.0); /* the preset's loops are stable */
  hs_linear_free(&l);
}

/* The same loops evaluated continuously (control.evaluation continuous: the PID's
 * filters as ODE states) linearise to an ODE whose modes are the sampled map's at 10 us
 * to the hold's half-sample delay: a second derivation of the same closed loop. */
static void test_continuous_matches_sampled(void **state) {
  (void)state;
  hs_experiment_params p;
  hs_linear *ls = linearize_preset("arm-step", &p, 1);
  p.control.evaluation = HS_EVAL_CONTINUOUS;
  hs_error err = {0};
  hs_linear *lc = NULL;
  assert_int_equal(hs_linearize_experiment(&p, 0.0, 1, &lc, &err), HS_OK);
  assert_true(lc->ts == 0.0);
  assert_true(hs_linear_state_index(lc, "pid1_filter") >= 0);
  hs_mode ms[64], mc[64];
  const int ns = modes_of(ls, ms), nc = modes_of(lc, mc);
  int matched = 0;
  for (int k = 0; k < nc; ++k) {
    if (!(mc[k].re < 0.0) || mc[k].freq > 1000.0) continue;
    const double complex e = nearest(ms, ns, mc[k].re + I * mc[k].im);
    const double d = cabs(e - (mc[k].re + I * mc[k].im)) / cabs(mc[k].re + I * mc[k].im);
    if (d > 5e-3) print_error("mode %s %g%+gi: sampled %g%+gi\n", mc[k].label, mc[k].re,
                              mc[k].im, creal(e), cimag(e));
    assert_true(d < 5e-3);
    ++matched;
  }
  assert_true(matched >= 8);
  hs_linear_free(&ls);
  hs_linear_free(&lc);
}

/* The sampled loop's linear map against the nonlinear loop: line-full (feed-forward,
 * pre-compensation, the estimator and the LQG with its observer) at rest (its line starts
 * at 0.5 s), a step of 2e-5 rad in one joint reference at a time; the linear model's
 * response over 60 ms (6,000 periods of x_{k+1} = A x_k + B r) against the difference of
 * two nonlinear runs of the same loop, with and without the step (the second method).
 * The model carries the LQG observer's and the estimator's states by name. The camera's
 * slow bias correction (a 0.2 Hz loop on 500 Hz frames) is an offset the linear model
 * holds; it is off in both runs here (camera_crossover_Hz = 0), so that the two methods
 * describe the same system (with it on they part by 4 % of the peak over 60 ms). */
static void test_loop_matches_nonlinear_step(void **state) {
  (void)state;
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("line-full", &p), HS_OK);
  p.traj.start_time = 0.5;
  p.solver.duration = 0.6;
  p.control.motion.camera_crossover = 0.0;
  hs_error err = {0};
  hs_linear *l = NULL;
  int rc = hs_linearize_experiment(&p, 0.0, 1, &l, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  assert_true(l->ts > 0.0);
  const char *lqg[] = {"lqg_phi", "lqg_theta1", "lqg_dphi", "lqg_omega1", "lqg_pl",
                       "lqg_spool", "lqg_dterm", "est_twist", "pid2_deriv"};
  for (size_t k = 0; k < sizeof lqg / sizeof *lqg; ++k) {
    if (hs_linear_state_index(l, lqg[k]) < 0) print_error("no state %s\n", lqg[k]);
    assert_true(hs_linear_state_index(l, lqg[k]) >= 0);
  }
  const int n = l->nx, nsteps = 6000;
  const double step = 2e-5;
  double *z = calloc((size_t)n, sizeof *z), *zn = calloc((size_t)n, sizeof *zn);
  assert_non_null(z);
  assert_non_null(zn);
  for (int joint = 0; joint < 2; ++joint) {
    /* nonlinear: two runs of the loop, the second with the step */
    double *yn[2];
    for (int run = 0; run < 2; ++run) {
      hs_loop *L = NULL;
      assert_int_equal(hs_loop_create(&p, HS_LOOP_SCENARIO, &L, &err), HS_OK);
      const hs_model *m = hs_loop_model(L);
      double *x = calloc((size_t)m->nx, sizeof *x);
      yn[run] = calloc((size_t)nsteps + 1, sizeof(double));
      assert_non_null(x);
      hs_loop_initial_state(L, x);
      double u[2];
      hs_loop_sample(L, 0.0, x, u); /* the linearisation's priming sample at rest */
      double dr[2] = {0.0, 0.0};
      dr[joint] = run ? step : 0.0;
      hs_loop_set_reference_offset(L, dr);
      hs_sim sim;
      assert_int_equal(hs_sim_create(&sim, m, &err), HS_OK);
      hs_sim_config cfg;
      hs_sim_config_default(&cfg);
      cfg.dt = p.solver.dt;
      cfg.duration = p.solver.dt;
      cfg.control_every = 1;
      cfg.output_every = 1;
      cfg.step_check = 0;
      const int ith = hs_model_state_index(m, joint ? "theta2" : "theta1");
      yn[run][0] = x[ith];
      for (int k = 0; k < nsteps; ++k) {
        cfg.t0 = k * p.solver.dt;
        assert_int_equal(hs_sim_run(&sim, &cfg, x, NULL, hs_loop_sample, L, NULL, NULL, &err),
                         HS_OK);
        yn[run][k + 1] = x[ith];
      }
      hs_sim_free(&sim);
      free(x);
      hs_loop_free(&L);
    }
    /* linear */
    memset(z, 0, sizeof(double) * (size_t)n);
    const int iy = hs_linear_output_index(l, joint ? "theta2" : "theta1");
    double worst = 0.0, peak = 0.0;
    for (int k = 0; k < nsteps; ++k) {
      for (int i = 0; i < n; ++i) {
        double v = l->B[i * l->nu + joint] * step;
        for (int j = 0; j < n; ++j) v += l->A[i * n + j] * z[j];
        zn[i] = v;
      }
      memcpy(z, zn, sizeof(double) * (size_t)n);
      double yl = 0.0;
      for (int j = 0; j < n; ++j) yl += l->C[iy * n + j] * z[j];
      const double dy = yn[1][k + 1] - yn[0][k + 1];
      if (fabs(dy) > peak) peak = fabs(dy);
      if (fabs(dy - yl) > worst) worst = fabs(dy - yl);
    }
    print_message("line-full, joint %d reference step %g rad: linear vs nonlinear over 60 ms: "
                  "largest difference %.3g of a peak response %.3g rad\n", joint + 1, step,
                  worst, peak);
    assert_true(peak > 0.3 * step); /* the joint follows its reference */
    assert_true(worst < 1e-3 * peak);
    free(yn[0]);
    free(yn[1]);
  }
  free(z);
  free(zn);
  hs_linear_free(&l);
}

/* A textbook loop with closed forms: an integrator behind d samples of delay,
 * L(z) = K T z^-d / (z - 1) at sample period T. On the unit circle z = e^{j theta},
 * 1/(z - 1) = e^{-j theta/2} / (2 j sin(theta/2)), so |L| = K T / (2 sin(theta/2)) and
 * arg L = -pi/2 - theta/2 - d theta:
 *   phase crossover theta_180 = pi / (2 d + 1), gain margin 2 sin(theta_180/2) / (K T);
 *   gain crossover theta_c = 2 asin(K T / 2), phase margin pi/2 - (d + 1/2) theta_c;
 * and without delay the symmetric disk margin is alpha = 2 (2 - K T) / (2 + K T) (|S - 1/2|
 * = |z - (1 + K T)| / (2 |z - (1 - K T)|), largest at z = -1). Built as a broken loop:
 * delay line q, integrator p_{k+1} = p_k + T q_d, the controller's command u = -K p. */
static hs_linear *textbook_loop(int d, double K, double T) {
  hs_linear *l = calloc(1, sizeof *l);
  assert_non_null(l);
  const int n = d + 1;
  l->kind = HS_LINEAR_CLOSED_LOOP;
  l->nx = n;
  l->nu = l->ny = 1;
  l->ts = T;
  l->broken = 0;
  l->A = calloc((size_t)(n * n), sizeof(double));
  l->B = calloc((size_t)n, sizeof(double));
  l->C = calloc((size_t)n, sizeof(double));
  l->D = calloc(1, sizeof(double));
  l->x0 = calloc((size_t)n, sizeof(double));
  l->u0 = calloc(1, sizeof(double));
  l->states = calloc((size_t)n, sizeof *l->states);
  l->inputs = calloc(1, sizeof *l->inputs);
  l->outputs = calloc(1, sizeof *l->outputs);
  /* state 0: the integrator p; states 1..d: the delay line, q_1 = w delayed once */
  l->A[0] = 1.0;
  if (d == 0) {
    l->B[0] = T;
  } else {
    l->A[0 * n + d] = T;
    l->B[1] = 1.0;
    for (int i = 2; i <= d; ++i) l->A[i * n + (i - 1)] = 1.0;
  }
  l->C[0] = -K;
  return l;
}

static void test_margins_closed_forms(void **state) {
  (void)state;
  const double T = 1e-3, K = 200.0, kt = K * T;
  hs_error err = {0};
  hs_margins mg;
  for (int d = 1; d <= 4; ++d) {
    hs_linear *l = textbook_loop(d, K, T);
    assert_int_equal(hs_linear_margins(l, 1e-2, 1e4, &mg, &err), HS_OK);
    const double th180 = HS_PI / (2.0 * d + 1.0), thc = 2.0 * asin(kt / 2.0);
    const double gm = -20.0 * log10(kt / (2.0 * sin(th180 / 2.0)));
    const double pm = (HS_PI / 2.0 - (d + 0.5) * thc) * 180.0 / HS_PI;
    print_message("integrator, %d-sample delay, KT = %g: GM %.6f dB (closed form %.6f) at "
                  "%.5g Hz, PM %.6f deg (%.6f)\n", d, kt, mg.gain_margin_db, gm,
                  mg.gain_margin_freq, mg.phase_margin_deg, pm);
    assert_rel(mg.gain_margin_db, gm, 1e-6, 0.0);
    assert_rel(mg.gain_margin_freq, th180 / (2.0 * HS_PI * T), 1e-6, 0.0);
    assert_rel(mg.phase_margin_deg, pm, 1e-6, 0.0);
    assert_rel(mg.phase_margin_freq, thc / (2.0 * HS_PI * T), 1e-6, 0.0);
    hs_linear_free(&l);
  }
  hs_linear *l = textbook_loop(0, K, T);
  assert_int_equal(hs_linear_margins(l, 1e-2, 1e4, &mg, &err), HS_OK);
  const double alpha = 2.0 * (2.0 - kt) / (2.0 + kt);
  assert_rel(mg.disk_alpha, alpha, 1e-6, 0.0);
  assert_rel(mg.disk_phase_deg, 2.0 * atan(alpha / 2.0) * 180.0 / HS_PI, 1e-6, 0.0);
  assert_true(isinf(mg.gain_margin_db)); /* no phase crossover without delay */
  hs_linear_free(&l);
}

static void test_bad_input(void **state) {
  (void)state;
  hs_experiment_params p;
  hs_linear *l = NULL;
  hs_error err = {0};
  assert_int_equal(hs_experiment_preset("arm-step", &p), HS_OK);
  assert_int_equal(hs_linearize_experiment(&p, -1.0, 0, &l, &err), HS_EINVAL);
  assert_null(l);
  assert_non_null(strstr(err.msg, "--at"));
  /* a closed loop without a controller, and a set-point modification on a slow camera */
  hs_experiment_params q = p;
  q.control.mode = HS_SETPOINT_OPEN_LOOP;
  snprintf(q.control.open_loop.file, sizeof q.control.open_loop.file, "/nonexistent.csv");
  assert_int_not_equal(hs_linearize_experiment(&q, 0.0, 1, &l, &err), HS_OK);
  assert_null(l);
  assert_int_equal(hs_experiment_preset("line-compensated", &q), HS_OK);
  q.sense.camera_rate = 500.0;
  assert_int_equal(hs_linearize_experiment(&q, 0.0, 1, &l, &err), HS_EINVAL);
  assert_null(l);
  assert_non_null(strstr(err.msg, "sense.camera"));
  hs_model *m = NULL;
  assert_int_equal(hs_model_create(&p.plant, &m, &err), HS_OK);
  double *x = calloc((size_t)m->nx, sizeof *x);
  x[m->off_pa[0]] = NAN;
  const double u[2] = {0, 0};
  assert_int_equal(hs_linearize_plant(m, 0, x, u, &l, &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "pa1"));
  free(x);
  hs_model_free(&m);
}

/* `hscara linearize arm-step`: names and frequencies printed, every file written and
 * readable; the A matrix in the CSV is the library's. */
static void test_cli(void **state) {
  (void)state;
  const char *bin = getenv("HSCARA_BIN");
  if (!bin) skip();
  char dir[] = "/tmp/hscara-linearize-XXXXXX", cmd[16384], path[4200];
  assert_non_null(mkdtemp(dir));
  /* in the sanitizer build the tool is instrumented too: the figure's font caches
   * (fontconfig, cairo, pango through PLplot) are not hscara's leaks (testutil.c) */
  snprintf(path, sizeof path, "%s/lsan.supp", dir);
  FILE *sup = fopen(path, "w");
  assert_non_null(sup);
  fputs("leak:libfontconfig.so\nleak:libltdl.so\nleak:libcairo.so\nleak:libpango\n", sup);
  fclose(sup);
  snprintf(cmd, sizeof cmd,
           "LSAN_OPTIONS=suppressions='%s' '%s/hscara' linearize arm-step -o '%s/out' > "
           "'%s/stdout.txt'",
           path, bin, dir, dir);
  int st = system(cmd);
  assert_true(WIFEXITED(st) && WEXITSTATUS(st) == 0);
  snprintf(path, sizeof path, "%s/stdout.txt", dir);
  FILE *f = fopen(path, "r");
  assert_non_null(f);
  char text[1 << 15];
  size_t len = fread(text, 1, sizeof text - 1, f);
  text[len] = '\0';
  fclose(f);
  const char *want[] = {"spool 1", "coil 2", "chamber 2 hydraulic", "joint 1 position",
                        "largest stable RK4 step", "fastest eigenvalue"};
  for (size_t i = 0; i < sizeof want / sizeof *want; ++i) {
    if (!strstr(text, want[i])) print_error("stdout lacks '%s':\n%s", want[i], text);
    assert_non_null(strstr(text, want[i]));
  }
  const char *files[] = {"arm-step.open.mat", "arm-step.open.A.csv", "arm-step.open.D.csv",
                         "arm-step.open.modes.csv", "arm-step.bode.csv", "arm-step.bode.png"};
  for (size_t i = 0; i < sizeof files / sizeof *files; ++i) {
    struct stat sb;
    snprintf(path, sizeof path, "%s/out/%s", dir, files[i]);
    assert_int_equal(stat(path, &sb), 0);
    assert_true(sb.st_size > 100);
  }
  /* the CSV's A row for omega2 against the library's */
  hs_experiment_params p;
  hs_linear *l = linearize_preset("arm-step", &p, 0);
  snprintf(path, sizeof path, "%s/out/arm-step.open.A.csv", dir);
  f = fopen(path, "r");
  assert_non_null(f);
  char line[1 << 14];
  int row = hs_linear_state_index(l, "omega2"), checked = 0;
  while (fgets(line, sizeof line, f))
    if (strncmp(line, "omega2,", 7) == 0) {
      char *s = line + 7;
      for (int j = 0; j < l->nx; ++j) {
        double v = strtod(s, &s);
        assert_true(v == l->A[row * l->nx + j]);
        if (*s == ',') ++s;
        ++checked;
      }
    }
  fclose(f);
  assert_int_equal(checked, l->nx);
  hs_linear_free(&l);
  snprintf(cmd, sizeof cmd, "'%s/hscara' linearize arm-step --at -1 -o '%s/out' 2>/dev/null",
           bin, dir);
  st = system(cmd);
  assert_true(WIFEXITED(st) && WEXITSTATUS(st) == 2);
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
  assert_int_equal(system(cmd), 0);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_valve_closed_form), cmocka_unit_test(test_merritt_arm_step),
      cmocka_unit_test(test_column_torsion),    cmocka_unit_test(test_rk4_bound),
      cmocka_unit_test(test_closed_loop),       cmocka_unit_test(test_bad_input),
      cmocka_unit_test(test_loop_matches_nonlinear_step),
      cmocka_unit_test(test_continuous_matches_sampled),
      cmocka_unit_test(test_margins_closed_forms),
      cmocka_unit_test(test_cli),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
