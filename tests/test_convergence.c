/* Fourth-order convergence of the RK4 plant integration on smooth problems: halving the
 * step must divide the error against a much finer reference (h0/16) by 2^4 = 16
 * (asserted within 12..20 for two successive halvings).
 *   case 1: the full plant on a rigid support, entrained air, laminar cross-port leak,
 *           viscous friction; valves driven by a constant open-loop voltage from t = 0
 *           (the coil's L-R lag and the spool's second-order lag make the flows smooth);
 *   case 2: the same on a compliant column of 10 damped segments;
 *   case 3: the passive plant of test_energy (blocked valves, undamped column, moving
 *           arm, unequal chamber pressures), 10 segments.
 * Smooth means the right-hand side is C4 along the trajectory. The two-regime orifice law
 * (fluid.h) is only C1 at |dp| = p_tr: a turbulent vane leak starting at dp = 0 crosses
 * that point once and the measured ratio then drops to ~10 (a third-order local error at
 * the crossing), which is why these cases use a laminar leak. The 50-segment column at
 * h = 1e-5..2e-5 is not in RK4's asymptotic range (its top modes have |h lambda| ~ 0.4..1.8),
 * so the column here has 10 segments. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/plant.h"
#include "hscara/sim.h"
#include "testutil.h"

typedef void (*setup_fn)(hs_plant_params *p);
typedef void (*init_fn)(const hs_model *m, double *x);

static void active_params(hs_plant_params *p) {
  hs_plant_params_default(p);
  p->column.segments = 0;
  for (int i = 0; i < 2; ++i) {
    p->actuator[i].leak_laminar = 2e-12;
    p->actuator[i].viscous = 2.0;
  }
}
/* a St. Venant segment column, as these cases were written for */
static void segment_column(hs_plant_params *p) {
  p->column.model = HS_COLUMN_SEGMENTS;
  p->column.segments = 10;
  p->column.warping_constant = 0.0;
  p->column.warping_restrained = 0;
}
static void active_compliant_params(hs_plant_params *p) {
  active_params(p);
  segment_column(p);
}
static void active_init(const hs_model *m, double *x) {
  double theta[2] = {-30.0 * HS_DEG, 80.0 * HS_DEG};
  hs_model_rest_state(m, theta, x);
}
static void passive_params(hs_plant_params *p) {
  hs_plant_params_default(p);
  p->fluid.air_fraction = 0.0;
  p->column.damping_time = 0.0;
  p->arm.base_radius = 0.2;
  p->arm.base_angle = 0.4;
  segment_column(p);
}
static void passive_init(const hs_model *m, double *x) {
  double theta[2] = {0.0, 70.0 * HS_DEG};
  hs_model_rest_state(m, theta, x);
  x[m->off_qd + 1] = 2.0;
  x[m->off_qd + 2] = -3.0;
  x[m->off_pa[0]] += 2.0e6;
  x[m->off_pb[0]] -= 1.5e6;
}

/* state after duration at step dt */
static void run(const hs_model *m, init_fn init, const double u[2], double dt, double duration,
                double *x) {
  init(m, x);
  hs_sim sim;
  assert_int_equal(hs_sim_create(&sim, m, NULL), HS_OK);
  hs_sim_config cfg;
  hs_sim_config_default(&cfg);
  cfg.dt = dt;
  cfg.duration = duration;
  hs_error err;
  int rc = hs_sim_run(&sim, &cfg, x, u, NULL, NULL, NULL, NULL, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  assert_int_equal(sim.steps, (long)llround(duration / dt));
  hs_sim_free(&sim);
}

/* error norm: max over the states, each scaled by a typical magnitude of its unit
 * (rad: 1, rad/s: 100, Pa: 1e7, valve states: 1) */
static double err_norm(const hs_model *m, const double *x, const double *ref) {
  double e = 0.0;
  for (int i = 0; i < m->nx; ++i) {
    const char *u = m->states[i].unit;
    double scale = u[0] == 'P' ? 1e7 : (u[0] == 'r' && u[3] == '/' ? 100.0 : 1.0);
    e = fmax(e, fabs(x[i] - ref[i]) / scale);
  }
  return e;
}

static void convergence_case(const char *name, setup_fn setup, init_fn init, const double u[2],
                             double h0, double duration) {
  hs_plant_params p;
  setup(&p);
  hs_model *m = NULL;
  assert_int_equal(hs_model_create(&p, &m, NULL), HS_OK);
  double *ref = calloc((size_t)m->nx, sizeof *ref), *x = calloc((size_t)m->nx, sizeof *x);
  assert_true(ref && x);
  run(m, init, u, h0 / 16.0, duration, ref);
  double e[3];
  for (int k = 0; k < 3; ++k) {
    run(m, init, u, h0 / (double)(1 << k), duration, x);
    e[k] = err_norm(m, x, ref);
  }
  /* the reference's own error is 1/16 of e(h0/4)'s at most: the ratios are biased by
   * under 7 % */
  double r1 = e[0] / e[1], r2 = e[1] / e[2];
  print_message("%s: errors %.3g, %.3g, %.3g at h = %.3g, %.3g, %.3g s; ratios %.2f, %.2f\n",
                name, e[0], e[1], e[2], h0, h0 / 2.0, h0 / 4.0, r1, r2);
  assert_true(e[2] > 0.0);
  assert_true(r1 > 12.0 && r1 < 20.0);
  assert_true(r2 > 12.0 && r2 < 20.0);
  free(ref);
  free(x);
  hs_model_free(&m);
}

static void test_convergence_active(void **state) {
  (void)state;
  const double u[2] = {0.8, -0.64}; /* V: 25 % and 20 % of the rated command */
  convergence_case("active plant, rigid", active_params, active_init, u, 1e-4, 0.04);
}

static void test_convergence_active_compliant(void **state) {
  (void)state;
  const double u[2] = {0.8, -0.64};
  convergence_case("active plant, 10-segment column", active_compliant_params, active_init, u,
                   5e-5, 0.04);
}

static void test_convergence_passive(void **state) {
  (void)state;
  const double u[2] = {0.0, 0.0};
  convergence_case("passive plant, 10-segment column", passive_params, passive_init, u, 4e-5,
                   0.05);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_convergence_active),
      cmocka_unit_test(test_convergence_active_compliant),
      cmocka_unit_test(test_convergence_passive),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
