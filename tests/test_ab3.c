/* The three-step Adams-Bashforth method of the sampled run loop (solver.method: ab3):
 * its history's correction for the held command against fresh evaluations on every
 * built-in plant, its stability limit against the boundary locus' closed form, the
 * refusal of a step too long for it, its continuation in pieces, its restart when the
 * force input changes, and its order. */
#include <complex.h>
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "hscara/hscara.h"
#include "testutil.h"

/* ------------------------------------------------------------ command correction */

/* f(x, u_old) corrected to u_new against f(x, u_new) evaluated afresh: every row the
 * command does not enter bit for bit, the command's rows to 1e-15 of the largest term
 * of the row (the two evaluations' own round-off). */
static void check_correction(const hs_model *m, const char *what, uint64_t *rng) {
  const int nx = m->nx;
  double *x = calloc((size_t)nx, sizeof(double)), *f_old = calloc((size_t)nx, sizeof(double));
  double *f_new = calloc((size_t)nx, sizeof(double));
  assert_non_null(x);
  assert_non_null(f_old);
  assert_non_null(f_new);
  const double th[2] = {0.3, -0.4};
  int additive = 1, rows[2] = {-1, -1};
  double gains[2] = {0.0, 0.0};
  for (int i = 0; i < m->njoints; ++i)
    additive &= hs_plant_command_gain(m, i, &rows[i], &gains[i]);
  assert_true(additive); /* every built-in plant's command enters additively */
  for (int trial = 0; trial < 20; ++trial) {
    hs_model_rest_state(m, th, x);
    for (int i = 0; i < nx; ++i) /* a state anywhere in a tenth of its scale */
      x[i] += hs_test_uniform(rng, -0.1, 0.1) * m->states[i].scale;
    const double cmax = m->valve[0].command_max;
    /* inside the saturation, beyond it either way, and one command unchanged */
    double u_old[4] = {hs_test_uniform(rng, -1.5, 1.5) * cmax, hs_test_uniform(rng, -1.5, 1.5) * cmax,
                       0.0, 0.0};
    double u_new[4] = {hs_test_uniform(rng, -1.5, 1.5) * cmax, trial % 3 ? u_old[1] : -u_old[1],
                       0.0, 0.0};
    assert_int_equal(hs_plant_deriv(m, 0.01, x, u_old, f_old, NULL), 0);
    assert_int_equal(hs_plant_deriv(m, 0.01, x, u_new, f_new, NULL), 0);
    double corr[64];
    assert_true(nx <= 64);
    memcpy(corr, f_old, sizeof(double) * (size_t)nx);
    assert_int_equal(hs_plant_command_correct(m, u_old, u_new, corr), 1);
    for (int r = 0; r < nx; ++r) {
      int crow = -1;
      for (int i = 0; i < m->njoints; ++i)
        if (r == rows[i]) crow = i;
      if (crow < 0) {
        if (memcmp(&corr[r], &f_new[r], sizeof(double)) != 0)
          fail_msg("%s: row %s not the command's, corrected %.17g != fresh %.17g", what,
                   m->states[r].name, corr[r], f_new[r]);
        continue;
      }
      const hs_valve *v = &m->valve[crow];
      const double c_old = hs_valve_saturate(v, u_old[crow]), c_new = hs_valve_saturate(v, u_new[crow]);
      const double g = gains[crow];
      double scale = fmax(fabs(f_new[r]), fabs(f_old[r]));
      scale = fmax(scale, fmax(fabs(g * c_old), fabs(g * c_new)));
      scale = fmax(scale, fabs(f_old[r] - g * c_old)); /* the state's own term */
      const double rel = fabs(corr[r] - f_new[r]) / scale;
      if (!(rel <= 1e-15))
        fail_msg("%s: row %s corrected %.17g, fresh %.17g: %.3g relative", what,
                 m->states[r].name, corr[r], f_new[r], rel);
    }
  }
  free(x);
  free(f_old);
  free(f_new);
}

static void test_correction_every_builtin_plant(void **state) {
  (void)state;
  uint64_t rng = 0x9e3779b97f4a7c15ull;
  int n = 0;
  for (const char *const *name = hs_experiment_preset_names(); *name; ++name) {
    hs_experiment_params p;
    assert_int_equal(hs_experiment_preset(*name, &p), HS_OK);
    hs_model *m = NULL;
    hs_error err = {0};
    assert_int_equal(hs_model_create(&p.plant, &m, &err), HS_OK);
    check_correction(m, *name, &rng);
    hs_model_free(&m);
    ++n;
  }
  assert_true(n > 10);
}

/* The valve forms the built-in plants do not all have: a current amplifier with a lag (a
 * coil state), the ideal amplifier (no coil state) with each spool order; and the one
 * form whose command is not additive (no coil state, a saturating pilot stage). */
static void test_correction_valve_forms(void **state) {
  (void)state;
  uint64_t rng = 12345;
  hs_plant_params p;
  hs_plant_params_default(&p);
  for (int form = 0; form < 4; ++form) {
    hs_plant_params q = p;
    for (int i = 0; i < 2; ++i) {
      hs_valve_params *v = &q.valve[i];
      v->coil_mode = HS_COIL_CURRENT;
      v->amp_time_constant = form == 0 ? 1e-3 : 0.0;
      v->spool_order = form == 1 ? HS_SPOOL_FIRST : HS_SPOOL_SECOND;
      v->spool_time_constant = 2e-3;
      v->spool_rate_limit = form == 3 ? 50.0 : 0.0;
    }
    hs_model *m = NULL;
    hs_error err = {0};
    assert_int_equal(hs_model_create(&q, &m, &err), HS_OK);
    if (form < 3) {
      char what[32];
      snprintf(what, sizeof what, "valve form %d", form);
      check_correction(m, what, &rng);
    } else {
      int row;
      double gain;
      assert_int_equal(hs_plant_command_gain(m, 0, &row, &gain), 0);
      double x[64], f[64], f0[64];
      const double th[2] = {0.1, 0.2};
      hs_model_rest_state(m, th, x);
      const double u_old[2] = {0.01, 0.0}, u_new[2] = {0.02, 0.0};
      assert_int_equal(hs_plant_deriv(m, 0.0, x, u_old, f, NULL), 0);
      memcpy(f0, f, sizeof f);
      /* refused, the derivative left as it was (the run loop restarts its history) */
      assert_int_equal(hs_plant_command_correct(m, u_old, u_new, f), 0);
      assert_memory_equal(f, f0, sizeof(double) * (size_t)m->nx);
    }
    hs_model_free(&m);
  }
}

/* ------------------------------------------------------------ stability limit */

static double complex locus(double theta) {
  const double complex z = cexp(I * theta);
  return (z * z * z - z * z) / ((23.0 * z * z - 16.0 * z + 5.0) / 12.0);
}

static void test_limit_boundary_locus(void **state) {
  (void)state;
  /* the boundary locus meets the negative real axis at theta = pi: -2 / (44/12) */
  const double complex zpi = locus(HS_PI);
  assert_rel(creal(zpi), -6.0 / 11.0, 1e-15, 0.0);
  assert_true(fabs(cimag(zpi)) < 1e-15);
  /* the root condition changes exactly there */
  assert_rel(hs_ab3_root_max(-6.0 / 11.0, 0.0), 1.0, 1e-9, 0.0);
  assert_true(hs_ab3_root_max(-6.0 / 11.0 + 1e-6, 0.0) < 1.0);
  assert_true(hs_ab3_root_max(-6.0 / 11.0 - 1e-6, 0.0) > 1.0);
  /* every point of the locus is on the boundary: a root on the unit circle */
  for (double th = 0.2; th < HS_PI; th += 0.2) {
    const double complex z = locus(th);
    assert_rel(hs_ab3_root_max(creal(z), cimag(z)), 1.0, 1e-9, 0.0);
  }
  /* the locus' arc in the left half-plane is nowhere nearer to 0 than at theta = pi (so
   * the half-disk |z| <= 6/11 is inside the region, what the mode check assumes), and near
   * 0 the locus is in the right half-plane */
  double lo = 1.0, hi = 2.0; /* where it crosses the imaginary axis */
  for (int it = 0; it < 60; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (creal(locus(mid)) > 0.0) lo = mid;
    else hi = mid;
  }
  const double y_lim = cimag(locus(lo)), th_cross = lo;
  assert_true(y_lim > 0.72 && y_lim < 0.73);
  for (double th = th_cross; th <= HS_PI; th += 1e-4) assert_true(cabs(locus(th)) >= 6.0 / 11.0 - 1e-12);
  for (double th = 0.01; th < th_cross - 0.01; th += 0.01) assert_true(creal(locus(th)) > 0.0);
  /* inside the half-disk every root is inside the unit circle */
  for (double a = 0.0; a < HS_PI / 2; a += 0.05) {
    const double rr = 6.0 / 11.0 * (1.0 - 1e-6);
    assert_true(hs_ab3_root_max(-rr * cos(a), rr * sin(a)) <= 1.0 + 1e-12);
  }
  /* the block check: 6/11 over the spectral radius, exact on the real axis, inside the
   * imaginary-axis limit on an oscillator */
  double J[HS_MODE_MAX_STATES][HS_MODE_MAX_STATES] = {{0.0}}, rate;
  J[0][0] = -1000.0;
  assert_rel(hs_rk_max_stable_step(1, J, HS_MODES_AB3, &rate), 6.0 / 11.0 / 1000.0, 1e-9, 0.0);
  assert_rel(rate, 1000.0, 1e-9, 0.0);
  memset(J, 0, sizeof J);
  J[0][1] = 1.0;
  J[1][0] = -1e6; /* w = 1000 rad/s */
  const double hw = hs_rk_max_stable_step(2, J, HS_MODES_AB3, NULL);
  assert_true(hw * 1000.0 < y_lim);
  assert_true(hs_ab3_root_max(0.0, hw * 1000.0) <= 1.0);
}

/* ------------------------------------------------------------ runs */

static int run_case(hs_experiment_params *p, hs_error *err, double *final_xy) {
  hs_experiment *e = NULL;
  int rc = hs_experiment_create(p, &e, err);
  if (rc) return rc;
  rc = hs_experiment_run(e, err);
  if (!rc && final_xy) {
    const hs_record *r = hs_experiment_record(e);
    const double *row = r->data + (r->nrow - 1) * r->ncol;
    final_xy[0] = row[HS_REC_X_EE];
    final_xy[1] = row[HS_REC_Y_EE];
  }
  hs_experiment_free(&e);
  return rc;
}

/* rig-exp-p2's fastest mode (about 12,600 1/s) at 0.1 ms: h |lambda| ~ 1.26, inside
 * Heun's limit 2 and beyond AB3's 6/11. */
static void stiff_case(hs_experiment_params *p) {
  assert_int_equal(hs_experiment_preset("rig-exp-p2", p), HS_OK);
  hs_error err = {0};
  assert_int_equal(hs_param_set(p, "solver.dt_s=1e-4", &err), HS_OK);
  assert_int_equal(hs_param_set(p, "control.sample_period_s=1e-4", &err), HS_OK);
  assert_int_equal(hs_param_set(p, "solver.duration_s=0.05", &err), HS_OK);
}

static void test_stiff_refused(void **state) {
  (void)state;
  hs_experiment_params p;
  hs_error err = {0};
  stiff_case(&p);
  p.solver.method = HS_METHOD_HEUN; /* the same case is stable for Heun */
  assert_int_equal(run_case(&p, &err, NULL), HS_OK);
  p.solver.method = HS_METHOD_AB3;
  int rc = run_case(&p, &err, NULL);
  print_message("ab3, start check: %s\n", err.msg);
  assert_int_equal(rc, HS_ESOLVER);
  assert_non_null(strstr(err.msg, "too long for AB3"));
  assert_non_null(strstr(err.msg, "solver.method: heun, rk4 or bdf"));
  /* the running estimate alone (step_check 2: no start scan) on a coil made stiff (R/L =
   * 12,000 1/s: h |lambda| = 1.2 at 0.1 ms, inside Heun's limit 2, beyond AB3's 6/11)
   * under a held command: the watch of h*lambda fires, naming AB3 and its limit */
  hs_plant_params pp;
  hs_plant_params_default(&pp);
  pp.column.model = HS_COLUMN_RIGID;
  for (int i = 0; i < 2; ++i) pp.valve[i].coil_inductance = pp.valve[i].coil_resistance / 12000.0;
  hs_model *m = NULL;
  assert_int_equal(hs_model_create(&pp, &m, &err), HS_OK);
  hs_sim s;
  assert_int_equal(hs_sim_create(&s, m, &err), HS_OK);
  hs_sim_config c;
  hs_sim_config_default(&c);
  c.dt = 1e-4;
  c.duration = 0.02;
  c.method = HS_METHOD_AB3;
  c.step_check = 2;
  double x[64];
  const double th[2] = {0.0, 0.0}, u0[2] = {0.3, -0.2};
  hs_model_rest_state(m, th, x);
  memset(&err, 0, sizeof err);
  rc = hs_sim_run(&s, &c, x, u0, NULL, NULL, NULL, NULL, &err);
  print_message("ab3, running estimate: %s\n", err.msg);
  /* the watch (h*lambda beyond the limit at consecutive checks) or the range check,
   * whichever sees it first; either names the coil, AB3 and its limit */
  assert_int_equal(rc, HS_EDIVERGED);
  assert_true(strstr(err.msg, "beyond AB3's limit 0.545") != NULL ||
              strstr(err.msg, "largest stable AB3 step 4.55e-05 s") != NULL);
  assert_non_null(strstr(err.msg, "valve 1 coil"));
  hs_sim_free(&s);
  hs_model_free(&m);
}

/* AB3 is of order 3: halving the step divides its error (against RK4 at a far smaller
 * step) by about 8, on a smooth problem: the rig open loop under a held command (no
 * controller: no sample). Under sampled control the command's jump at a sample puts a
 * kink into the field along the history (the corrected f(x(t), u_n) is continuous, its
 * slope is not), and the error falls only about fourfold per halving (docs/solvers.md). */
static void run_sim(const hs_model *m, hs_sim_method meth, double dt, double dur, double *x) {
  hs_sim s;
  hs_error err = {0};
  assert_int_equal(hs_sim_create(&s, m, &err), HS_OK);
  hs_sim_config c;
  hs_sim_config_default(&c);
  c.dt = dt;
  c.duration = dur;
  c.method = meth;
  const double th[2] = {0.1, 0.0};
  hs_model_rest_state(m, th, x);
  const double u0[2] = {1.5, 0.0};
  int rc = hs_sim_run(&s, &c, x, u0, NULL, NULL, NULL, NULL, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  hs_sim_free(&s);
}

static double wdist(const hs_model *m, const double *a, const double *b) {
  double d = 0.0;
  for (int i = 0; i < m->nx; ++i) d = fmax(d, fabs(a[i] - b[i]) / m->states[i].scale);
  return d;
}

static void test_order_three(void **state) {
  (void)state;
  hs_experiment_params ep;
  assert_int_equal(hs_experiment_preset("rig-p2", &ep), HS_OK);
  hs_model *m = NULL;
  hs_error err = {0};
  assert_int_equal(hs_model_create(&ep.plant, &m, &err), HS_OK);
  double ref[64], a[64], b[64];
  run_sim(m, HS_METHOD_RK4, 1.25e-6, 0.01, ref);
  run_sim(m, HS_METHOD_AB3, 1e-5, 0.01, a);
  run_sim(m, HS_METHOD_AB3, 5e-6, 0.01, b);
  const double ea = wdist(m, a, ref), eb = wdist(m, b, ref);
  print_message("AB3 error at 10 us %.3g, at 5 us %.3g: ratio %.2f (order 3: 8)\n", ea, eb,
                ea / eb);
  assert_true(ea / eb > 6.0 && ea / eb < 10.0);
  hs_model_free(&m);
}

/* A run in pieces (each a continuation, step_check 3) gives the bits of the run in one
 * piece: the history carries over. A change of the force input between two pieces
 * restarts it: the piece then equals a fresh integrator's from that state. */
static int hold_cmd(void *ctx, double t, const double *x, double u[2]) {
  (void)ctx;
  u[0] = 0.5 + 1.0 * sin(300.0 * t) + 0.1 * x[0];
  u[1] = -0.03;
  return 0;
}

static void test_continuation_and_force_restart(void **state) {
  (void)state;
  hs_experiment_params ep;
  assert_int_equal(hs_experiment_preset("rig-p2", &ep), HS_OK);
  const hs_plant_params p = ep.plant;
  hs_ee_load load;
  memset(&load, 0, sizeof load);
  load.input = 1;
  hs_model *m = NULL;
  hs_error err = {0};
  assert_int_equal(hs_model_create_loaded(&p, &load, &m, &err), HS_OK);
  assert_int_equal(m->nu, 4);
  const int nx = m->nx;
  double x1[64], x2[64], x3[64];
  const double th[2] = {0.1, 0.0};
  hs_sim_config c;
  hs_sim_config_default(&c);
  c.method = HS_METHOD_AB3;
  c.duration = 100 * c.dt;
  double u0[4] = {0.0, 0.0, 0.5, -0.3};
  /* one piece */
  hs_sim s;
  assert_int_equal(hs_sim_create(&s, m, &err), HS_OK);
  hs_model_rest_state(m, th, x1);
  c.duration = 300 * c.dt;
  int rc = hs_sim_run(&s, &c, x1, u0, hold_cmd, NULL, NULL, NULL, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  hs_sim_free(&s);
  /* three pieces of 100 steps */
  assert_int_equal(hs_sim_create(&s, m, &err), HS_OK);
  hs_model_rest_state(m, th, x2);
  c.duration = 100 * c.dt;
  for (int k = 0; k < 3; ++k) {
    c.t0 = k * 100 * c.dt;
    c.step_check = k == 0 ? 1 : 3;
    assert_int_equal(hs_sim_run(&s, &c, x2, u0, hold_cmd, NULL, NULL, NULL, &err), HS_OK);
  }
  assert_memory_equal(x1, x2, sizeof(double) * (size_t)nx);
  /* a fourth piece under another force, continuing: equals a fresh integrator's (whose
   * history starts there) from the same state */
  memcpy(x3, x2, sizeof(double) * (size_t)nx);
  double u1[4] = {0.0, 0.0, -2.0, 0.7};
  c.t0 = 300 * c.dt;
  c.step_check = 3;
  assert_int_equal(hs_sim_run(&s, &c, x2, u1, hold_cmd, NULL, NULL, NULL, &err), HS_OK);
  hs_sim s2;
  assert_int_equal(hs_sim_create(&s2, m, &err), HS_OK);
  assert_int_equal(hs_sim_run(&s2, &c, x3, u1, hold_cmd, NULL, NULL, NULL, &err), HS_OK);
  assert_memory_equal(x2, x3, sizeof(double) * (size_t)nx);
  hs_sim_free(&s2);
  hs_sim_free(&s);
  hs_model_free(&m);
}

/* Under continuous control AB3 is refused by name, not mapped to another method. */
static void test_continuous_refused(void **state) {
  (void)state;
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("rig-p2", &p), HS_OK);
  hs_error err = {0};
  assert_int_equal(hs_param_set(&p, "control.evaluation=continuous", &err), HS_OK);
  assert_int_equal(hs_param_set(&p, "solver.method=ab3", &err), HS_OK);
  assert_int_equal(hs_param_set(&p, "solver.duration_s=0.001", &err), HS_OK);
  int rc = run_case(&p, &err, NULL);
  assert_int_equal(rc, HS_EINVAL);
  assert_non_null(strstr(err.msg, "ab3"));
  assert_non_null(strstr(err.msg, "continuous"));
}

/* A sweep's SIMD lanes run RK4 and Heun only: an AB3 case is not eligible for them (it
 * takes the scalar path, the scalar run's results), where the same case under Heun is
 * whenever this build has lanes. */
static void test_lanes_take_scalar_path(void **state) {
  (void)state;
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("rig-p2", &p), HS_OK);
  p.solver.method = HS_METHOD_HEUN;
  const int heun_ok = hs_lanes_params_eligible(&p);
  p.solver.method = HS_METHOD_AB3;
  assert_int_equal(hs_lanes_params_eligible(&p), 0);
  print_message("lanes: heun %s, ab3 not eligible\n", heun_ok ? "eligible" : "not built");
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_correction_every_builtin_plant),
      cmocka_unit_test(test_correction_valve_forms),
      cmocka_unit_test(test_limit_boundary_locus),
      cmocka_unit_test(test_stiff_refused),
      cmocka_unit_test(test_order_three),
      cmocka_unit_test(test_continuation_and_force_restart),
      cmocka_unit_test(test_continuous_refused),
      cmocka_unit_test(test_lanes_take_scalar_path),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
