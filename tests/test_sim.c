/* The sampled-data run loop:
 *   - the controller is called exactly every control_every steps, at t = k * control_every
 *     * dt, and its output is held between samples (zero-order hold), checked both on the
 *     command the observer sees and on the plant: a voltage-driven coil under a held
 *     command follows i_{k+1} = u_k/R + (i_k - u_k/R) exp(-R T_s / L) exactly, the
 *     analytic solution of L di/dt = u - R i over one sample period;
 *   - the observer runs at t = 0, every output_every steps and at the end (also when the
 *     duration is not a whole number of output intervals);
 *   - divergence (a controller producing NaN, an unstable step) returns HS_EDIVERGED with
 *     a message naming the state and the time; bad configuration returns HS_EINVAL. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/plant.h"
#include "hscara/sim.h"
#include "testutil.h"

static hs_model *make_model(int segments) {
  hs_plant_params p;
  hs_plant_params_default(&p);
  /* the St. Venant segment column these tests were written for */
  p.column.model = HS_COLUMN_SEGMENTS;
  p.column.warping_restrained = 0;
  p.column.warping_constant = 0.0; /* St. Venant: no warping stiffness */
  p.column.segments = segments;
  hs_model *m = NULL;
  hs_error err;
  assert_int_equal(hs_model_create(&p, &m, &err), HS_OK);
  return m;
}

#define MAXREC 4096
typedef struct rec {
  const hs_model *m;
  int n_ctrl;
  double t_ctrl[MAXREC], u_ctrl[MAXREC], coil_at_ctrl[MAXREC];
  int n_obs;
  double t_obs[MAXREC], u_obs[MAXREC];
  double nan_after; /* controller emits NaN from this time on (inf: never) */
} rec;

/* a distinct command every sample: a pseudo-random staircase in +-2 V */
static int controller(void *ctx, double t, const double *x, double u[2]) {
  rec *r = ctx;
  const hs_model *m = r->m;
  double v = 2.0 * sin(12345.678 * (r->n_ctrl + 1));
  if (t >= r->nan_after) v = NAN;
  u[0] = v;
  u[1] = -0.5 * v;
  if (r->n_ctrl < MAXREC) {
    r->t_ctrl[r->n_ctrl] = t;
    r->u_ctrl[r->n_ctrl] = v;
    r->coil_at_ctrl[r->n_ctrl] = x[m->off_valve[0] + m->valve[0].off_coil];
  }
  ++r->n_ctrl;
  return 0;
}

static int observer(void *ctx, double t, const double *x, const double u[2]) {
  (void)x;
  rec *r = ctx;
  if (r->n_obs < MAXREC) {
    r->t_obs[r->n_obs] = t;
    r->u_obs[r->n_obs] = u[0];
  }
  ++r->n_obs;
  return 0;
}

/* The common fixture: a model at rest (joint 2 bent at 70 deg), its run loop. */
static const double k_theta_rest[2] = {0.0, 70.0 * HS_DEG};

static double *rest_state(const hs_model *m) {
  double *x = calloc((size_t)m->nx, sizeof *x);
  assert_non_null(x);
  hs_model_rest_state(m, k_theta_rest, x);
  return x;
}

static void sim_open(hs_sim *sim, const hs_model *m) {
  assert_int_equal(hs_sim_create(sim, m, NULL), HS_OK);
}

static void teardown(hs_sim *sim, double *x, hs_model **m) {
  hs_sim_free(sim);
  free(x);
  hs_model_free(m);
}

static void test_controller_rate_and_hold(void **state) {
  (void)state;
  hs_model *m = make_model(0);
  double *x = rest_state(m);
  hs_sim sim;
  sim_open(&sim, m);
  hs_sim_config cfg;
  hs_sim_config_default(&cfg);
  cfg.dt = 1e-5;
  cfg.duration = 0.02; /* 2000 steps */
  cfg.control_every = 7;
  cfg.output_every = 1;
  rec *r = calloc(1, sizeof *r);
  assert_non_null(r);
  r->m = m;
  r->nan_after = INFINITY;
  hs_error err;
  assert_int_equal(hs_sim_run(&sim, &cfg, x, NULL, controller, r, observer, r, &err), HS_OK);
  const long nsteps = 2000;
  assert_int_equal(sim.steps, nsteps);
  /* samples at k * 7 steps, k * 7 < 2000 */
  const int n_expected = (int)((nsteps + 6) / 7);
  assert_int_equal(r->n_ctrl, n_expected);
  for (int k = 0; k < r->n_ctrl; ++k) assert_rel(r->t_ctrl[k], k * 7 * cfg.dt, 1e-14, 1e-12);
  /* observer: every step, t = 0 .. duration inclusive */
  assert_int_equal(r->n_obs, nsteps + 1);
  assert_rel(r->t_obs[r->n_obs - 1], cfg.duration, 1e-14, 0.0);
  /* held: between samples the command is the last sample's output */
  for (int i = 0; i < r->n_obs; ++i) {
    int k = (i < (int)nsteps ? i : (int)nsteps - 1) / 7;
    assert_true(r->u_obs[i] == r->u_ctrl[k]);
  }
  /* the plant saw a held command: the coil current at each sample follows the exact
   * zero-order-hold recursion of the L-R circuit (u stays inside +-rated: no saturation) */
  const double R = m->valve[0].p.coil_resistance, L = m->valve[0].p.coil_inductance;
  const double decay = exp(-R * 7.0 * cfg.dt / L);
  double worst = 0.0;
  for (int k = 0; k + 1 < r->n_ctrl; ++k) {
    double uk = r->u_ctrl[k];
    assert_true(fabs(uk) < m->valve[0].rated_command);
    double pred = uk / R + (r->coil_at_ctrl[k] - uk / R) * decay;
    worst = fmax(worst, fabs(r->coil_at_ctrl[k + 1] - pred) / (2.0 / R));
    assert_rel(r->coil_at_ctrl[k + 1], pred, 1e-9, 2.0 / R);
  }
  print_message("ZOH: %d samples every 7 steps; coil current vs exact hold recursion: max "
                "error %.3g of full scale\n",
                r->n_ctrl, worst);
  free(r);
  teardown(&sim, x, &m);
}

static void test_observer_cadence(void **state) {
  (void)state;
  hs_model *m = make_model(0);
  double *x = rest_state(m);
  hs_sim sim;
  sim_open(&sim, m);
  hs_sim_config cfg;
  hs_sim_config_default(&cfg);
  cfg.dt = 1e-5;
  cfg.duration = 0.01; /* 1000 steps */
  cfg.output_every = 50;
  rec *r = calloc(1, sizeof *r);
  assert_non_null(r);
  r->m = m;
  assert_int_equal(hs_sim_run(&sim, &cfg, x, NULL, NULL, NULL, observer, r, NULL), HS_OK);
  assert_int_equal(r->n_obs, 1000 / 50 + 1);
  for (int i = 0; i < r->n_obs; ++i) assert_rel(r->t_obs[i], i * 50 * cfg.dt, 1e-14, 1e-12);
  /* a duration that is not a whole number of output intervals: the grid, then the final
   * state at t = duration */
  hs_model_rest_state(m, k_theta_rest, x);
  r->n_obs = 0;
  cfg.duration = 0.01013; /* 1013 steps */
  assert_int_equal(hs_sim_run(&sim, &cfg, x, NULL, NULL, NULL, observer, r, NULL), HS_OK);
  assert_int_equal(sim.steps, 1013);
  assert_int_equal(r->n_obs, 1000 / 50 + 1 + 1);
  for (int i = 0; i + 1 < r->n_obs; ++i) assert_rel(r->t_obs[i], i * 50 * cfg.dt, 1e-14, 1e-12);
  assert_rel(r->t_obs[r->n_obs - 1], 0.01013, 1e-12, 0.0);
  free(r);
  teardown(&sim, x, &m);
}

/* A recorder for controller(): NaN commands from nan_after on (INFINITY: never). */
static rec *rec_new(const hs_model *m, double nan_after) {
  rec *r = calloc(1, sizeof *r);
  assert_non_null(r);
  r->m = m;
  r->nan_after = nan_after;
  return r;
}

static void test_nan_command_diverges(void **state) {
  (void)state;
  hs_model *m = make_model(50);
  double *x = rest_state(m);
  hs_sim sim;
  sim_open(&sim, m);
  hs_sim_config cfg;
  hs_sim_config_default(&cfg);
  cfg.dt = 1e-5;
  cfg.duration = 0.01;
  cfg.control_every = 10;
  rec *r = rec_new(m, 1e-3); /* the sample at t = 1 ms is the first NaN */
  hs_error err;
  memset(&err, 0, sizeof err);
  int rc = hs_sim_run(&sim, &cfg, x, NULL, controller, r, NULL, NULL, &err);
  assert_int_equal(rc, HS_EDIVERGED);
  assert_int_equal(err.code, HS_EDIVERGED);
  /* stopped in the very step that consumed the NaN: t = 1 ms + dt */
  assert_int_equal(sim.steps, 101);
  int bad = -1;
  for (int i = 0; i < m->nx && bad < 0; ++i)
    if (!isfinite(x[i])) bad = i;
  assert_true(bad >= 0);
  char want[64];
  snprintf(want, sizeof want, "state %s ", m->states[bad].name);
  print_message("divergence message: %s\n", err.msg);
  assert_non_null(strstr(err.msg, want));
  assert_non_null(strstr(err.msg, "t = 0.00101 s"));
  /* the last good state is the one before the NaN step, and it was finite */
  for (int i = 0; i < m->nx; ++i) assert_true(isfinite(sim.x_prev[i]));
  free(r);
  teardown(&sim, x, &m);
}

static void test_unstable_step_diverges(void **state) {
  (void)state;
  /* 50-segment column with its stiffest mode at ~2e4 rad/s: a 1 ms RK4 step is far
   * outside the stability region and must be caught, not run to the end */
  hs_model *m = make_model(50);
  double *x = rest_state(m);
  x[m->off_qd + 1] = 1.0;
  hs_sim sim;
  sim_open(&sim, m);
  hs_sim_config cfg;
  hs_sim_config_default(&cfg);
  cfg.dt = 1e-3;
  cfg.duration = 1.0;
  cfg.step_check = 0; /* only the state bounds: the blow-up itself must be caught */
  hs_error err;
  int rc = hs_sim_run(&sim, &cfg, x, NULL, NULL, NULL, NULL, NULL, &err);
  assert_int_equal(rc, HS_EDIVERGED);
  assert_true(sim.steps < 1000);
  assert_non_null(strstr(err.msg, "diverged at t = "));
  assert_non_null(strstr(err.msg, "state "));
  print_message("bounds: %s\n", err.msg);
  /* with the step check (the default) the run is refused before its first step, naming
   * the column and the largest stable step: RK4's 2.5 over the column's closed-form
   * fastest rate (column.h) */
  hs_model_rest_state(m, k_theta_rest, x);
  cfg.step_check = 1;
  rc = hs_sim_run(&sim, &cfg, x, NULL, NULL, NULL, NULL, NULL, &err);
  assert_int_equal(rc, HS_ESOLVER);
  assert_int_equal(sim.steps, 0);
  print_message("step check: %s\n", err.msg);
  assert_non_null(strstr(err.msg, "column torsion modes (50 segments)"));
  char want[96];
  snprintf(want, sizeof want, "the largest stable step is %.3g s",
           2.5 / hs_column_fastest_rate(&m->column));
  assert_non_null(strstr(err.msg, want));
  teardown(&sim, x, &m);
}

/* The run loop's range check is fused into the fixed-step update, and the update is
 * specialised for the state counts of the built-in plants (run.c plant_step): a state
 * that leaves its physical range while staying finite must stop the run in the very
 * step it left, on the specialised path (one joint: 7 states, two joints: 14) and on the
 * general one (the 50-segment column), under RK4 and Heun. The truth is the state table
 * itself: the last good state the error reports is inside every range, the new one is
 * not. */
static void test_range_check_every_path(void **state) {
  (void)state;
  for (int plant = 0; plant < 3; ++plant)
    for (int meth = 0; meth < 2; ++meth) {
      hs_plant_params p;
      hs_plant_params_default(&p);
      if (plant < 2) {
        p.column.model = HS_COLUMN_RIGID;
        p.arm.joints = plant == 0 ? 1 : 2;
      } else {
        p.column.model = HS_COLUMN_SEGMENTS;
        p.column.warping_restrained = 0;
        p.column.warping_constant = 0.0;
        p.column.segments = 50;
      }
      p.valve[0].spool_wn = 1e6; /* the spool overshoots beyond 10x its stroke */
      hs_model *m = NULL;
      hs_error err;
      assert_int_equal(hs_model_create(&p, &m, &err), HS_OK);
      if (plant == 0) assert_int_equal(m->nx, 7);
      if (plant == 1) assert_int_equal(m->nx, 14);
      double *x = rest_state(m);
      rec *r = rec_new(m, INFINITY);
      hs_sim sim;
      sim_open(&sim, m);
      hs_sim_config cfg;
      hs_sim_config_default(&cfg);
      cfg.dt = 1e-5;
      cfg.duration = 0.01;
      cfg.step_check = 0;
      cfg.method = meth ? HS_METHOD_HEUN : HS_METHOD_RK4;
      memset(&err, 0, sizeof err);
      int rc = hs_sim_run(&sim, &cfg, x, NULL, controller, r, NULL, NULL, &err);
      print_message("nx %d, %s: %s\n", m->nx, meth ? "Heun" : "RK4", err.msg);
      assert_int_equal(rc, HS_EDIVERGED);
      assert_non_null(strstr(err.msg, "outside its physical range"));
      int out = 0;
      for (int i = 0; i < m->nx; ++i) {
        assert_true(sim.x_prev[i] >= m->states[i].lo && sim.x_prev[i] <= m->states[i].hi);
        if (isfinite(x[i]) && (x[i] < m->states[i].lo || x[i] > m->states[i].hi)) ++out;
      }
      assert_true(out > 0);
      free(r);
      teardown(&sim, x, &m);
    }
}

static void test_bad_config(void **state) {
  (void)state;
  hs_model *m = make_model(0);
  double *x = rest_state(m);
  hs_sim sim;
  sim_open(&sim, m);
  hs_sim_config good;
  hs_sim_config_default(&good);
  good.duration = 1e-3;
  hs_error err;
  const double bad_dt[4] = {0.0, -1e-5, NAN, 0.5};
  for (int i = 0; i < 4; ++i) {
    hs_sim_config c = good;
    c.dt = bad_dt[i];
    memset(&err, 0, sizeof err);
    assert_int_equal(hs_sim_run(&sim, &c, x, NULL, NULL, NULL, NULL, NULL, &err), HS_EINVAL);
    assert_int_equal(err.code, HS_EINVAL);
    assert_non_null(strstr(err.msg, "dt"));
    assert_int_equal(sim.steps, 0);
  }
  hs_sim_config c = good;
  c.duration = 0.0;
  assert_int_equal(hs_sim_run(&sim, &c, x, NULL, NULL, NULL, NULL, NULL, &err), HS_EINVAL);
  c = good;
  c.control_every = 0;
  assert_int_equal(hs_sim_run(&sim, &c, x, NULL, NULL, NULL, NULL, NULL, &err), HS_EINVAL);
  c = good;
  c.output_every = 0;
  assert_int_equal(hs_sim_run(&sim, &c, x, NULL, NULL, NULL, NULL, NULL, &err), HS_EINVAL);
  /* a non-finite initial state is bad input, named in the message */
  x[m->off_pa[1]] = NAN;
  assert_int_equal(hs_sim_run(&sim, &good, x, NULL, NULL, NULL, NULL, NULL, &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "pa2"));
  teardown(&sim, x, &m);
  /* a bad parameter is refused at model creation with the field's name */
  hs_plant_params p;
  hs_plant_params_default(&p);
  p.actuator[1].displacement = -1.0;
  static hs_model dummy;
  hs_model *m2 = &dummy; /* must be reset to NULL */
  assert_int_equal(hs_model_create(&p, &m2, &err), HS_EINVAL);
  assert_null(m2);
  assert_non_null(strstr(err.msg, "actuator2.displacement"));
}

static int failing_controller(void *ctx, double t, const double *x, double u[2]) {
  (void)x;
  (void)u;
  int *calls = ctx;
  ++*calls;
  return t >= 5e-5 ? 42 : 0;
}

static void test_controller_error_stops_run(void **state) {
  (void)state;
  hs_model *m = make_model(0);
  double *x = rest_state(m);
  hs_sim sim;
  sim_open(&sim, m);
  hs_sim_config cfg;
  hs_sim_config_default(&cfg);
  cfg.duration = 1e-3;
  int calls = 0;
  assert_int_equal(hs_sim_run(&sim, &cfg, x, NULL, failing_controller, &calls, NULL, NULL, NULL), 42);
  assert_int_equal(calls, 6); /* t = 0, 1e-5, ..., 5e-5 */
  assert_int_equal(sim.steps, 5);
  teardown(&sim, x, &m);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_controller_rate_and_hold),
      cmocka_unit_test(test_observer_cadence),
      cmocka_unit_test(test_nan_command_diverges),
      cmocka_unit_test(test_unstable_step_diverges),
      cmocka_unit_test(test_range_check_every_path),
      cmocka_unit_test(test_bad_config),
      cmocka_unit_test(test_controller_error_stops_run),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
