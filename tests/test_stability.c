/* No silent garbage: the step checks of hs_sim_run and the state bounds (sim.h).
 *   - the largest stable RK4 step of a linear block against the closed forms of RK4's
 *     stability region: z = -2.7853 on the negative real axis (root of
 *     1 - z + z^2/2 - z^3/6 + z^4/24 = -1... i.e. |R(z)| = 1), 2 sqrt(2) on the imaginary
 *     axis (|R(iy)|^2 = 1 - y^6/72 + y^8/576 = 1 at y^2 = 8);
 *   - the spool mode's rate equals the second-order closed form wn (zeta + sqrt(zeta^2-1));
 *   - a slowly growing instability (the column's fastest mode at h lambda = 2.9, growth
 *     1.19 per step) is caught by the running h*lambda estimate alone while the state is
 *     still physical, long before the state bounds would trip;
 *   - a light joint driven into its end stop at 10 us fails naming "joint 2 end stop",
 *     and with substeps: auto runs through and matches a fine-step reference;
 *   - an absolute pressure below zero (issue: a large leak) and a spool beyond its range
 *     fail at once, naming the chamber / the spool and the probable cause. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/hscara.h"
#include "testutil.h"

static void test_rk4_region_closed_forms(void **state) {
  (void)state;
  /* real axis: |R(-a)| = 1 at a = 2.785293563405282 (Hairer, Norsett & Wanner I,
   * sec. IV.2 fig. 2.1) */
  for (double lam = 1.0; lam < 1e7; lam *= 37.0) {
    double J[HS_MODE_MAX_STATES][HS_MODE_MAX_STATES] = {{-lam}};
    double rate = 0.0;
    double h = hs_rk4_max_stable_step(1, J, &rate);
    assert_rel(rate, lam, 1e-12, 0.0);
    assert_rel(h * lam, 2.785293563405282, 2e-3, 0.0);
  }
  /* imaginary axis: an undamped oscillator x'' = -w^2 x as [[0, 1], [-w^2, 0]]: the
   * eigenvalues +-i w, RK4 stable for h w <= 2 sqrt(2) */
  const double w = 1234.5;
  double J[HS_MODE_MAX_STATES][HS_MODE_MAX_STATES] = {{0.0, 1.0}, {-w * w, 0.0}};
  double rate = 0.0, h = hs_rk4_max_stable_step(2, J, &rate);
  assert_rel(rate, w, 1e-3, 0.0);
  assert_rel(h * w, 2.0 * sqrt(2.0), 1e-2, 0.0);
  /* a free mass (x'' = 0: a defective double eigenvalue 0) never limits the step */
  double F[HS_MODE_MAX_STATES][HS_MODE_MAX_STATES] = {{0.0, 1.0}, {0.0, 0.0}};
  assert_true(isinf(hs_rk4_max_stable_step(2, F, NULL)));
}

/* Heun's region, |1 + z + z^2/2| <= 1: the real axis ends at z = -2; a damped oscillator
 * z = r (-zeta + i sqrt(1 - zeta^2)) is on the boundary where
 * |R|^2 - 1 = r (r^3/4 - zeta r^2 + 2 zeta^2 r - 2 zeta) = 0 (expand |R|^2 with
 * Re z = -zeta r, Re z^2 = (2 zeta^2 - 1) r^2): the cubic's real root; an undamped one
 * is unstable for every h (|R(iy)|^2 = 1 + y^4/4), within the block check's 1e-4. */
static double heun_cubic_root(double zeta) {
  double lo = 0.0, hi = 3.0; /* f(0) = -2 zeta < 0 < f(3) = 6.75 - 11 zeta + 6 zeta^2 */
  for (int it = 0; it < 100; ++it) {
    double r = 0.5 * (lo + hi);
    double f = r * r * r / 4.0 - zeta * r * r + 2.0 * zeta * zeta * r - 2.0 * zeta;
    if (f < 0.0) lo = r;
    else hi = r;
  }
  return lo;
}

static void test_heun_region_closed_forms(void **state) {
  (void)state;
  for (double lam = 1.0; lam < 1e7; lam *= 37.0) {
    double J[HS_MODE_MAX_STATES][HS_MODE_MAX_STATES] = {{-lam}};
    assert_rel(hs_rk_max_stable_step(1, J, 2, NULL) * lam, 2.0, 1e-3, 0.0);
  }
  const double w = 4587.0; /* the rig's hydraulic resonance, 730 Hz */
  const double zetas[4] = {0.035, 0.1, 0.3, 0.7};
  for (int k = 0; k < 4; ++k) {
    const double z = zetas[k];
    double J[HS_MODE_MAX_STATES][HS_MODE_MAX_STATES] = {{0.0, 1.0}, {-w * w, -2.0 * z * w}};
    const double h = hs_rk_max_stable_step(2, J, 2, NULL), r = heun_cubic_root(z);
    print_message("zeta %.3g: Heun h w = %.4f, closed form %.4f (RK4 %.4f)\n", z, h * w, r,
                  hs_rk4_max_stable_step(2, J, NULL) * w);
    assert_rel(h * w, r, 1e-2, 0.0);
    assert_rel(hs_rk4_max_stable_step(2, J, NULL), hs_rk_max_stable_step(2, J, 4, NULL), 1e-12,
               0.0);
  }
  double U[HS_MODE_MAX_STATES][HS_MODE_MAX_STATES] = {{0.0, 1.0}, {-w * w, 0.0}};
  assert_true(hs_rk_max_stable_step(2, U, 2, NULL) * w < 0.2); /* (8e-4)^(1/4) = 0.168 */
}

static hs_model *model_from(const hs_plant_params *p) {
  hs_model *m = NULL;
  hs_error err;
  assert_int_equal(hs_model_create(p, &m, &err), HS_OK);
  return m;
}

/* Every mode of m at rest at joint angles th, valves closed; x: 4 nx doubles. */
static void scan_at_rest(const hs_model *m, const double th[2], double *x,
                         hs_mode_result all[HS_MODE_MAX_GROUPS + 1], int *n,
                         hs_mode_result *worst) {
  hs_modes md;
  hs_modes_init(&md, m);
  hs_model_rest_state(m, th, x);
  const double u[2] = {0.0, 0.0};
  assert_int_equal(hs_modes_scan(&md, x, u, x + m->nx, worst, n, all), 0);
}

static void test_spool_mode_rate(void **state) {
  (void)state;
  hs_plant_params p;
  hs_plant_params_default(&p);
  p.column.segments = 0;
  hs_model *m = model_from(&p);
  double *x = calloc((size_t)m->nx * 4u, sizeof *x);
  const double th[2] = {0.0, 1.0};
  hs_mode_result all[HS_MODE_MAX_GROUPS + 1], worst;
  int n = 0;
  scan_at_rest(m, th, x, all, &n, &worst);
  const double wn = p.valve[0].spool_wn, z = p.valve[0].spool_zeta;
  const double fast = wn * (z + sqrt(z * z - 1.0)); /* overdamped: both roots real */
  int found = 0;
  for (int k = 0; k < n; ++k)
    if (strcmp(all[k].name, "valve 1 spool") == 0) {
      assert_rel(all[k].rate, fast, 1e-3, 0.0);
      assert_rel(all[k].h_max * fast, 2.785293563405282, 3e-3, 0.0);
      found = 1;
    }
  assert_true(found);
  free(x);
  hs_model_free(&m);
}

/* The default plant on an N-segment St. Venant column (no warping stiffness). */
static hs_model *st_venant_column(int segments) {
  hs_plant_params p;
  hs_plant_params_default(&p);
  p.column.model = HS_COLUMN_SEGMENTS;
  p.column.warping_restrained = 0;
  p.column.warping_constant = 0.0;
  p.column.segments = segments;
  return model_from(&p);
}

/* The column's top mode at h lambda = 2.9 with every other check off but the running
 * estimate: caught, named, and while the twist is still a small fraction of a degree. */
static void test_slow_instability_caught(void **state) {
  (void)state;
  /* the 50-segment St. Venant column: its top mode is underdamped, so at h lambda = 2.9
   * RK4's growth per step is small and the instability builds slowly */
  hs_model *m = st_venant_column(50);
  const double rate = hs_column_fastest_rate(&m->column);
  double *x = calloc((size_t)m->nx, sizeof *x);
  const double th[2] = {0.0, 1.0};
  hs_sim sim;
  assert_int_equal(hs_sim_create(&sim, m, NULL), HS_OK);
  hs_sim_config cfg;
  hs_sim_config_default(&cfg);
  cfg.dt = 2.9 / rate;
  cfg.duration = 2000 * cfg.dt;
  hs_error err;
  /* reference: only the bounds */
  hs_model_rest_state(m, th, x);
  x[m->off_qd] = 1e-3;
  cfg.step_check = 0;
  int rc = hs_sim_run(&sim, &cfg, x, NULL, NULL, NULL, NULL, NULL, &err);
  assert_int_equal(rc, HS_EDIVERGED);
  const long steps_bounds = sim.steps;
  /* the running estimate alone */
  hs_model_rest_state(m, th, x);
  x[m->off_qd] = 1e-3;
  cfg.step_check = 2;
  rc = hs_sim_run(&sim, &cfg, x, NULL, NULL, NULL, NULL, NULL, &err);
  print_message("bounds tripped after %ld steps; running estimate: %s (after %ld steps)\n",
                steps_bounds, err.msg, sim.steps);
  assert_int_equal(rc, HS_EDIVERGED);
  assert_non_null(strstr(err.msg, "simulation unstable"));
  assert_non_null(strstr(err.msg, "column torsion modes"));
  assert_true(sim.steps < steps_bounds / 2);
  assert_true(fabs(x[m->off_q]) < 1e-3 * HS_DEG * 1e3); /* < 1 deg: still physical */
  hs_sim_free(&sim);
  free(x);
  hs_model_free(&m);
}

/* The rig's reduction (rigid support, joint 2 only its 0.0025 kg m^2 rotor) with a
 * constant command that drives joint 2 into its upper stop: the stop's damper gives
 * the eigenvalue -c/J = -2e3/0.0025 = -8e5 1/s, far beyond RK4 at 10 us. */
typedef struct hold {
  double u[2];
} hold;
static int hold_ctl(void *ctx, double t, const double *x, double u[2]) {
  (void)t;
  (void)x;
  const hold *h = ctx;
  u[0] = h->u[0];
  u[1] = h->u[1];
  return 0;
}

static void light_joint_params(hs_plant_params *p) {
  hs_experiment_params e;
  assert_int_equal(hs_experiment_preset("rig-p2", &e), HS_OK);
  *p = e.plant;
  p->arm.joints = 2; /* the rig's arm with its light joint 2 moving */
}

static void test_joint_into_stop(void **state) {
  (void)state;
  hs_plant_params p;
  light_joint_params(&p);
  hs_model *m = model_from(&p);
  double *x = calloc((size_t)m->nx * 2u, sizeof *x), *xref = x + m->nx;
  const double th[2] = {0.0, 125.0 * HS_DEG}; /* 5 deg below joint 2's upper stop */
  hs_sim sim;
  assert_int_equal(hs_sim_create(&sim, m, NULL), HS_OK);
  hs_sim_config cfg;
  hs_sim_config_default(&cfg);
  cfg.dt = 1e-5;
  cfg.duration = 0.1;
  hold h = {{0.0, 2.0}}; /* V: joint 2 accelerates into its stop and stays there */
  hs_error err;
  hs_model_rest_state(m, th, x);
  int rc = hs_sim_run(&sim, &cfg, x, NULL, hold_ctl, &h, NULL, NULL, &err);
  print_message("%s\n", err.msg);
  assert_int_equal(rc, HS_ESOLVER);
  assert_non_null(strstr(err.msg, "when joint 2 reached its end stop"));
  assert_non_null(strstr(err.msg, "joint 2 end stop"));
  /* substeps: runs through, says how many, and agrees with RK4 at 0.1 us */
  hs_model_rest_state(m, th, x);
  cfg.substeps_auto = 1;
  rc = hs_sim_run(&sim, &cfg, x, NULL, hold_ctl, &h, NULL, NULL, &err);
  assert_int_equal(rc, HS_OK);
  print_message("substeps up to %d, %ld of %ld steps subdivided\n", sim.substeps_max,
                sim.steps_subdivided, sim.steps);
  assert_true(sim.substeps_max >= 3);
  assert_true(sim.steps_subdivided > 0 && sim.steps_subdivided < sim.steps);
  assert_true(hs_joint_in_stop(m, x, 1) > 0);
  hs_model_rest_state(m, th, xref);
  hs_sim_config fine = cfg;
  fine.dt = 1e-7;
  fine.substeps_auto = 0;
  assert_int_equal(hs_sim_run(&sim, &fine, xref, NULL, hold_ctl, &h, NULL, NULL, &err), HS_OK);
  const int j2 = m->off_q + 1;
  assert_rel(x[j2], xref[j2], 1e-6, 1.0);
  assert_rel(x[m->off_pa[1]], xref[m->off_pa[1]], 1e-3, m->p_supply);
  /* the L-stable Rosenbrock-W method through the same stop with its own steps (one
   * sample for the constant command): no subdivision needed, the same end state */
  hs_rosw *rw = NULL;
  assert_int_equal(hs_rosw_create(m, NULL, NULL, &rw, &err), HS_OK);
  hs_sim_config ad = cfg;
  ad.substeps_auto = 0;
  ad.control_every = 1000000;
  ad.rtol = 1e-7;
  hs_model_rest_state(m, th, x);
  rc = hs_rosw_run(rw, &ad, x, NULL, hold_ctl, &h, NULL, NULL, &err);
  if (rc) print_message("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  hs_rosw_stats st;
  hs_rosw_get_stats(rw, &st);
  /* a tolerance out of range is refused, naming the key */
  hs_sim_config bad = ad;
  bad.rtol = 0.5;
  double xb[64];
  memcpy(xb, x, sizeof(double) * (size_t)m->nx);
  assert_int_equal(hs_rosw_run(rw, &bad, xb, NULL, hold_ctl, &h, NULL, NULL, &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "solver.rtol = 0.5"));
  print_message("Rosenbrock-W: %ld steps (%ld rejected), longest %.3g s\n", st.steps,
                st.rejected, st.h_max);
  assert_true(st.steps < sim.steps / 10);
  assert_true(hs_joint_in_stop(m, x, 1) > 0);
  assert_rel(x[j2], xref[j2], 1e-6, 1.0);
  assert_rel(x[m->off_pa[1]], xref[m->off_pa[1]], 1e-3, m->p_supply);
  hs_rosw_free(&rw);
  /* Heun: its real-axis limit is 2 (RK4's 2.785): the same stop fails it at 10 us, and
   * with substeps it runs through to the same state */
  hs_sim_config hc = cfg;
  hc.method = HS_METHOD_HEUN;
  hc.substeps_auto = 0;
  hs_model_rest_state(m, th, x);
  rc = hs_sim_run(&sim, &hc, x, NULL, hold_ctl, &h, NULL, NULL, &err);
  print_message("Heun: %s\n", err.msg);
  assert_int_equal(rc, HS_ESOLVER);
  assert_non_null(strstr(err.msg, "joint 2 end stop"));
  assert_non_null(strstr(err.msg, "too long for Heun"));
  hc.substeps_auto = 1;
  hs_model_rest_state(m, th, x);
  rc = hs_sim_run(&sim, &hc, x, NULL, hold_ctl, &h, NULL, NULL, &err);
  if (rc) print_message("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  print_message("Heun substeps up to %d, %ld of %ld steps subdivided\n", sim.substeps_max,
                sim.steps_subdivided, sim.steps);
  assert_true(sim.substeps_max >= 4);
  assert_true(hs_joint_in_stop(m, x, 1) > 0);
  assert_rel(x[j2], xref[j2], 1e-6, 1.0);
  assert_rel(x[m->off_pa[1]], xref[m->off_pa[1]], 1e-3, m->p_supply);
  hs_sim_free(&sim);
  free(x);
  hs_model_free(&m);
}

/* The column under Heun: its modes are damped oscillators, stable only through their
 * damping (Heun's region touches the imaginary axis only at 0). The 20-segment St.
 * Venant column with Kelvin-Voigt damping, its top given a twist rate: at 0.9 times
 * hs_column_max_stable_step's Heun step the free vibration decays with only the state
 * bounds checked; at 1.5 times it grows (the bound's Gershgorin w_max is an upper bound
 * of the true frequencies, so not sharp), and the start check refuses it, naming the
 * column. */
static void test_heun_column_limit(void **state) {
  (void)state;
  hs_model *m = st_venant_column(20);
  const double h_heun = hs_column_max_stable_step(&m->column, 2);
  const double h_rk4 = hs_column_max_stable_step(&m->column, 4);
  print_message("column: fastest rate %.4g 1/s, Heun step %.4g s, RK4 step %.4g s\n",
                hs_column_fastest_rate(&m->column), h_heun, h_rk4);
  assert_true(h_heun > 0.0 && h_heun < h_rk4);
  double *x = calloc((size_t)m->nx, sizeof *x);
  const double th[2] = {0.0, 1.0};
  hs_sim sim;
  assert_int_equal(hs_sim_create(&sim, m, NULL), HS_OK);
  hs_sim_config cfg;
  hs_sim_config_default(&cfg);
  cfg.method = HS_METHOD_HEUN;
  hs_error err;
  const double fac[2] = {0.9, 1.5};
  for (int k = 0; k < 2; ++k) {
    cfg.dt = fac[k] * h_heun;
    cfg.duration = 3000 * cfg.dt;
    cfg.step_check = 0;
    hs_model_rest_state(m, th, x);
    x[m->off_qd] = 1e-2;
    const double e0 = hs_model_mechanical_energy(m, x);
    int rc = hs_sim_run(&sim, &cfg, x, NULL, NULL, NULL, NULL, NULL, &err);
    const double e1 = rc == HS_OK ? hs_model_mechanical_energy(m, x) : INFINITY;
    print_message("Heun at %.2f x its column step: rc %d, energy %.3g -> %.3g J\n", fac[k], rc,
                  e0, e1);
    if (k == 0) {
      assert_int_equal(rc, HS_OK);
      assert_true(e1 < e0);
    } else {
      assert_true(rc == HS_EDIVERGED || e1 > e0);
      cfg.step_check = 1;
      hs_model_rest_state(m, th, x);
      rc = hs_sim_run(&sim, &cfg, x, NULL, NULL, NULL, NULL, NULL, &err);
      print_message("%s\n", err.msg);
      assert_int_equal(rc, HS_ESOLVER);
      assert_non_null(strstr(err.msg, "column torsion modes"));
    }
  }
  hs_sim_free(&sim);
  free(x);
  hs_model_free(&m);
}

/* Issue: a 8.9e-4 m^2 leak across actuator 2 froze its chambers at -0.56/-0.94 MPa
 * absolute with exit 0. With the step check off, the bounds stop the run at the first
 * absolute pressure below zero and name the chamber; with it on, the run is refused up
 * front naming the chambers' leakage mode. */
static void test_negative_pressure_fails(void **state) {
  (void)state;
  hs_experiment_params e;
  assert_int_equal(hs_experiment_preset("line-conventional", &e), HS_OK);
  e.plant.actuator[1].leak_area = 8.9e-4;
  hs_model *m = model_from(&e.plant);
  double *x = calloc((size_t)m->nx, sizeof *x);
  const double th[2] = {0.44, 1.24};
  hs_sim sim;
  assert_int_equal(hs_sim_create(&sim, m, NULL), HS_OK);
  hs_sim_config cfg;
  hs_sim_config_default(&cfg);
  cfg.duration = 0.3;
  cfg.step_check = 0;
  hold h = {{3.0, -3.0}};
  hs_error err;
  hs_model_rest_state(m, th, x);
  int rc = hs_sim_run(&sim, &cfg, x, NULL, hold_ctl, &h, NULL, NULL, &err);
  print_message("%s\n", err.msg);
  assert_int_equal(rc, HS_EDIVERGED);
  assert_true(strstr(err.msg, "state pa2 = -") || strstr(err.msg, "state pb2 = -"));
  assert_non_null(strstr(err.msg, "absolute pressure below 0"));
  assert_non_null(strstr(err.msg, "probable cause"));
  hs_model_rest_state(m, th, x);
  cfg.step_check = 1;
  rc = hs_sim_run(&sim, &cfg, x, NULL, hold_ctl, &h, NULL, NULL, &err);
  print_message("%s\n", err.msg);
  assert_int_equal(rc, HS_ESOLVER);
  assert_non_null(strstr(err.msg, "chambers 2A-2B across the leakage"));
  hs_sim_free(&sim);
  free(x);
  hs_model_free(&m);
}

/* (M^-1)[i][i] of a symmetric positive definite n x n matrix (n <= 3), by Gauss-Jordan. */
static double inverse_diag(int n, double A[3][3], int i) {
  double a[3][6];
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < 2 * n; ++c) a[r][c] = c < n ? A[r][c] : (c - n == r);
  for (int k = 0; k < n; ++k) {
    double piv = a[k][k];
    for (int c = 0; c < 2 * n; ++c) a[k][c] /= piv;
    for (int r = 0; r < n; ++r)
      if (r != k) {
        double f = a[r][k];
        for (int c = 0; c < 2 * n; ++c) a[r][c] -= f * a[k][c];
      }
  }
  return a[i][n + i];
}

static int run_line_full(const char *const *sets, hs_error *err, hs_summary *sum) {
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("line-full", &p), HS_OK);
  assert_int_equal(hs_param_set(&p, "solver.duration_s=0.2", err), HS_OK);
  for (const char *const *s = sets; *s; ++s) assert_int_equal(hs_param_set(&p, *s, err), HS_OK);
  hs_experiment *e = NULL;
  assert_int_equal(hs_experiment_create(&p, &e, err), HS_OK);
  int rc = hs_experiment_run(e, err);
  if (sum) hs_experiment_summary(e, sum);
  hs_experiment_free(&e);
  return rc;
}

/* hscara issue 21 item 15: `run line-full --set plant.actuator1.coulomb_N_m=10` failed
 * with "joint 1 on its oil column has an eigenvalue of 5.51e5 1/s": the cause is the
 * regularised Coulomb friction, whose slope at w = 0 is Tc / w_reg (10 N m / 1e-3 rad/s).
 * The mode is named so, with the key that widens it and substeps: auto; the rate agrees
 * with Tc / w_reg (M^-1)[1][1] of the chain; substeps: auto and a wider w_reg both run. */
static void test_friction_smoothing_named(void **state) {
  (void)state;
  hs_error err = {0};
  static const char *const fric[] = {"plant.actuator1.coulomb_N_m=10", NULL};
  int rc = run_line_full(fric, &err, NULL);
  print_message("%s\n", err.msg);
  assert_int_equal(rc, HS_ESOLVER);
  assert_non_null(strstr(err.msg, "Coulomb friction smoothing of actuator 1 (coulomb_N_m = 10 "
                                  "N m, smoothing speed 0.001 rad/s)"));
  assert_non_null(strstr(err.msg, "solver.substeps: auto"));
  assert_non_null(strstr(err.msg, "plant.actuator1.friction_reg_speed_rad_s"));
  assert_null(strstr(err.msg, "oil column"));
  /* the rate against the chain's inertia: c (M^-1)[1][1], c = Tc / w_reg, between the
   * rigid-support bound (column top held) and the chain without the column top's own
   * inertia (which the plant adds to M[0][0]) */
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("line-full", &p), HS_OK);
  p.plant.actuator[0].coulomb = 10.0;
  hs_model *m = model_from(&p.plant);
  assert_true(m->compliant);
  double *x = calloc((size_t)m->nx * 4u, sizeof *x);
  const double th[2] = {0.3, 1.1};
  hs_mode_result all[HS_MODE_MAX_GROUPS + 1], worst;
  int n = 0;
  scan_at_rest(m, th, x, all, &n, &worst);
  assert_int_equal(worst.friction, 1);
  double M[3][3], h[3];
  const double q[3] = {0.0, th[0], th[1]}, qd[3] = {0.0, 0.0, 0.0};
  hs_arm_dynamics(&m->arm, q, qd, M, h);
  double Ms[3][3] = {{M[1][1], M[1][2], 0}, {M[2][1], M[2][2], 0}, {0, 0, 0}};
  const double c = 10.0 / p.plant.actuator[0].friction_reg_speed;
  const double lo = c * inverse_diag(2, Ms, 0), hi = c * inverse_diag(3, M, 1);
  print_message("friction mode %.4g 1/s, bounds [%.4g, %.4g]\n", worst.rate, lo, hi);
  assert_true(worst.rate > 0.95 * lo && worst.rate < 1.05 * hi);
  /* a real eigenvalue: RK4's real-axis limit 2.785 */
  assert_rel(worst.h_max * worst.rate, 2.785293563405282, 0.05, 0.0);
  /* on a rigid support the chain is the 2 x 2 block: the rate is c (M^-1)[0][0] itself
   * (1000 N m over 1e-3 rad/s, well above the oil column's rate) */
  {
    hs_plant_params pr;
    hs_plant_params_default(&pr);
    pr.column.segments = 0;
    pr.actuator[0].coulomb = 1000.0;
    hs_model *mr = model_from(&pr);
    assert_false(mr->compliant);
    double *xr = calloc((size_t)mr->nx * 4u, sizeof *xr);
    hs_mode_result ar[HS_MODE_MAX_GROUPS + 1], wr;
    int nr = 0;
    scan_at_rest(mr, th, xr, ar, &nr, &wr);
    double Mr[3][3], hr[3];
    hs_arm_dynamics(&mr->arm, q, qd, Mr, hr);
    double M2[3][3] = {{Mr[1][1], Mr[1][2], 0}, {Mr[2][1], Mr[2][2], 0}, {0, 0, 0}};
    const double want = 1000.0 / pr.actuator[0].friction_reg_speed * inverse_diag(2, M2, 0);
    print_message("rigid support: %s %.5g 1/s, c (M^-1)[0][0] = %.5g 1/s\n", wr.name, wr.rate,
                  want);
    assert_int_equal(wr.friction, 1);
    assert_rel(wr.rate, want, 0.02, 0.0);
    free(xr);
    hs_model_free(&mr);
  }
  hs_model_free(&m);
  /* without Coulomb friction no mode is named friction */
  p.plant.actuator[0].coulomb = 0.0;
  m = model_from(&p.plant);
  scan_at_rest(m, th, x, all, &n, &worst);
  for (int k = 0; k < n; ++k) assert_int_equal(all[k].friction, 0);
  assert_null(strstr(worst.name, "friction"));
  free(x);
  hs_model_free(&m);
  /* the remedies the message names */
  static const char *const sub[] = {"plant.actuator1.coulomb_N_m=10", "solver.substeps=auto",
                                    NULL};
  hs_summary sum;
  rc = run_line_full(sub, &err, &sum);
  if (rc) print_message("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  static const char *const wide[] = {"plant.actuator1.coulomb_N_m=10",
                                     "plant.actuator1.friction_reg_speed_rad_s=0.003", NULL};
  rc = run_line_full(wide, &err, &sum);
  if (rc) print_message("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
}

/* Issue: with spool_wn = 1e6 rad/s the spool reached 1e295 before an error. Now the
 * run stops when the spool leaves 10x its largest commanded position. */
static void test_spool_bound(void **state) {
  (void)state;
  hs_plant_params p;
  hs_plant_params_default(&p);
  p.column.segments = 0;
  p.valve[0].spool_wn = 1e6;
  hs_model *m = model_from(&p);
  double *x = calloc((size_t)m->nx, sizeof *x);
  const double th[2] = {0.0, 1.0};
  hs_sim sim;
  assert_int_equal(hs_sim_create(&sim, m, NULL), HS_OK);
  hs_sim_config cfg;
  hs_sim_config_default(&cfg);
  cfg.duration = 0.01;
  cfg.step_check = 0;
  hold h = {{1.0, 0.0}};
  hs_error err;
  hs_model_rest_state(m, th, x);
  int rc = hs_sim_run(&sim, &cfg, x, NULL, hold_ctl, &h, NULL, NULL, &err);
  print_message("%s\n", err.msg);
  assert_int_equal(rc, HS_EDIVERGED);
  assert_non_null(strstr(err.msg, "state spool"));
  assert_non_null(strstr(err.msg, "outside its physical range [-10, 10]"));
  assert_non_null(strstr(err.msg, "too long for valve 1 spool"));
  hs_sim_free(&sim);
  free(x);
  hs_model_free(&m);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_rk4_region_closed_forms),
      cmocka_unit_test(test_heun_region_closed_forms),
      cmocka_unit_test(test_spool_mode_rate),
      cmocka_unit_test(test_slow_instability_caught),
      cmocka_unit_test(test_joint_into_stop),
      cmocka_unit_test(test_heun_column_limit),
      cmocka_unit_test(test_negative_pressure_fails),
      cmocka_unit_test(test_spool_bound),
      cmocka_unit_test(test_friction_smoothing_named),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
