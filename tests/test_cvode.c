/* CVODE (sim.h hs_cvode_run) as an independent second method against RK4.
 *   (a) the same closed-loop scenario, RK4 at the papers' 10 us and CVODE BDF at
 *       rtol 1e-8, ends in the same state and writes the same record: the rigid arm
 *       step (0.2 s; and closer at rtol 1e-10) and the compliant line (0.05 s, a
 *       10-segment column);
 *   (b) on the passive, energy-conserving plant of test_energy.c (valves blocked, no
 *       friction or leakage, undamped column) CVODE keeps the total energy to within a
 *       small multiple of its tolerance;
 *   (c) the grid contract: controller and observer called at exactly the times RK4 uses;
 *   (d) bad tolerances and methods give HS_EINVAL naming the key; a CVODE failure is
 *       HS_ESOLVER with CVODE's flag name and the time.
 * The two methods share only hs_plant_deriv: RK4 is a fixed-step one-step method, CVODE
 * a variable-order multistep method with its own error control, so agreement to well
 * below the physical resolution of interest is evidence that both integrate the model
 * correctly (and that RK4's 10 us is converged). */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "hscara/hscara.h"
#include "hscara/io.h"
#include "testutil.h"

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

typedef struct run_out {
  double *x;          /* final state (nx) */
  hs_record rec;      /* copy of the record */
  hs_summary sum;
  double wall;        /* s */
  int nx;
} run_out;

static void run_experiment(const hs_experiment_params *p, run_out *o) {
  hs_experiment *e = NULL;
  hs_error err = {0};
  int rc = hs_experiment_create(p, &e, &err);
  if (rc) print_error("create: %s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  double t0 = now_s();
  rc = hs_experiment_run(e, &err);
  o->wall = now_s() - t0;
  if (rc) print_error("run: %s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  const hs_model *m = hs_experiment_model(e);
  o->nx = m->nx;
  o->x = malloc(sizeof(double) * (size_t)m->nx);
  assert_non_null(o->x);
  memcpy(o->x, hs_experiment_state(e), sizeof(double) * (size_t)m->nx);
  const hs_record *r = hs_experiment_record(e);
  o->rec = *r;
  o->rec.data = malloc(sizeof(double) * (size_t)(r->nrow * r->ncol));
  assert_non_null(o->rec.data);
  memcpy(o->rec.data, r->data, sizeof(double) * (size_t)(r->nrow * r->ncol));
  hs_experiment_summary(e, &o->sum);
  hs_experiment_free(&e);
}

static void run_free(run_out *o) {
  free(o->x);
  free(o->rec.data);
}

/* Largest |a - b| of record column col over all rows. */
static double max_col_diff(const hs_record *a, const hs_record *b, int col) {
  double d = 0.0;
  for (long k = 0; k < a->nrow; ++k) {
    double v = fabs(a->data[k * a->ncol + col] - b->data[k * b->ncol + col]);
    if (v > d) d = v;
  }
  return d;
}

/* Differences between two runs of the same scenario. */
typedef struct run_diff {
  double q, qd, p, twist;          /* final state: joint angles, joint speeds, pressures */
  double rec_q, rec_p, rec_twist;  /* largest over every record row */
} run_diff;

static run_diff diff_runs(const hs_experiment_params *p, const run_out *a, const run_out *b) {
  hs_model *m = NULL;
  hs_error err;
  assert_int_equal(hs_model_create(&p->plant, &m, &err), HS_OK);
  assert_int_equal(a->nx, b->nx);
  assert_int_equal(a->rec.nrow, b->rec.nrow);
  run_diff d = {0};
  for (int j = m->compliant ? 1 : 0; j < m->nq; ++j) { /* theta1, theta2 (after phi) */
    d.q = fmax(d.q, fabs(a->x[m->off_q + j] - b->x[m->off_q + j]));
    d.qd = fmax(d.qd, fabs(a->x[m->off_qd + j] - b->x[m->off_qd + j]));
  }
  for (int i = 0; i < 2; ++i) {
    d.p = fmax(d.p, fabs(a->x[m->off_pa[i]] - b->x[m->off_pa[i]]));
    d.p = fmax(d.p, fabs(a->x[m->off_pb[i]] - b->x[m->off_pb[i]]));
  }
  d.twist = m->compliant ? fabs(a->x[m->off_q] - b->x[m->off_q]) : 0.0;
  d.rec_q = fmax(max_col_diff(&a->rec, &b->rec, HS_REC_THETA1),
                 max_col_diff(&a->rec, &b->rec, HS_REC_THETA2));
  for (int c = HS_REC_PA1; c <= HS_REC_PB2; ++c)
    d.rec_p = fmax(d.rec_p, max_col_diff(&a->rec, &b->rec, c));
  d.rec_twist = max_col_diff(&a->rec, &b->rec, HS_REC_TWIST);
  hs_model_free(&m);
  return d;
}

/* RK4 at 10 us against BDF at rtol 1e-8 on a preset.
 *
 * What each method's error is. RK4 at 10 us is converged: halving its step changes the
 * record by < 1e-10 rad (arm step) and < 1e-14 rad (line), so the difference measured
 * here is CVODE's. CVODE controls the LOCAL error per step (weighted RMS <= 1 with
 * weights 1/(rtol |x_i| + atol_i): ~1e-8 rad, 1e-8 rad/s, 0.2 Pa on ~2e7 Pa) and, the
 * controller changing u at every 10 us sample, is restarted at order 1 every sample:
 * ~2e4 restarts and ~7e4 steps on the 0.2 s arm step. The local errors add up along the
 * run; the closed loop damps them. So the global difference is C rtol with C of order
 * 1e2-1e3 rad for the angles, not rtol itself; the test therefore checks
 *   - limits at rtol 1e-8 (final joint angles 2e-6 rad, i.e. 2 um at the 1 m reach; over
 *     the whole record 5e3 rtol = 5e-5 rad; pressures 1e3 Pa final, 3e3 Pa over the
 *     record, i.e. 1.5e-4 of supply; the column twist, an angle too, as the joint angles),
 *   - joint speeds to 1e3 s^-1 times the angle limit: the speeds carry the hydraulic
 *     (oil-spring) resonance, near 1e3 rad/s, at which a tiny phase difference in the
 *     angle shows up amplified by omega_n,
 *   - and, the part that makes it a convergence check, that at rtol 1e-10 the record
 *     difference is at least 5x smaller: the two methods approach the same solution.
 * The whole record (at the observer times, which here are controller samples where
 * CVODE stops exactly) is compared, not only the final state. */
static void compare_methods(const char *preset, double duration, int segments,
                            int check_convergence) {
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset(preset, &p), HS_OK);
  p.solver.duration = duration;
  if (segments >= 0) { /* a St. Venant segment column, as written for */
    p.plant.column.model = HS_COLUMN_SEGMENTS;
    p.plant.column.segments = segments;
    p.plant.column.warping_constant = 0.0;
    p.plant.column.warping_restrained = 0;
  }
  p.solver.method = HS_METHOD_RK4;
  run_out a, b;
  run_experiment(&p, &a);
  p.solver.method = HS_METHOD_CVODE_BDF;
  p.solver.rtol = 1e-8;
  run_experiment(&p, &b);
  run_diff d = diff_runs(&p, &a, &b);
  print_message("%s %.3g s (%d segments), RK4 10 us vs BDF rtol 1e-8: final |dtheta| %.3g "
                "rad, |domega| %.3g rad/s, |dp| %.3g Pa, |dphi| %.3g rad; record max |dtheta| "
                "%.3g rad, |dp| %.3g Pa, |dphi| %.3g rad; RK4 %ld steps %.3f s, BDF %ld steps "
                "%.3f s\n",
                preset, duration, p.plant.column.segments, d.q, d.qd, d.p, d.twist, d.rec_q,
                d.rec_p, d.rec_twist, a.sum.steps, a.wall, b.sum.steps, b.wall);
  assert_true(d.q < 2e-6);
  assert_true(d.qd < 2e-3);
  assert_true(d.p < 1e3);
  assert_true(d.twist < 2e-6);
  assert_true(d.rec_q < 5e-5);
  assert_true(d.rec_p < 3e3);
  assert_true(d.rec_twist < 5e-5);
  /* the motion is real: the comparison is not of two resting arms */
  assert_true(a.sum.peak_joint_speed[0] + a.sum.peak_joint_speed[1] > 0.1);
  assert_rel(b.sum.sim_time, a.sum.sim_time, 1e-12, 0.0);
  assert_true(b.sum.steps > 0);
  if (check_convergence) {
    run_out c;
    p.solver.rtol = 1e-10;
    run_experiment(&p, &c);
    run_diff d2 = diff_runs(&p, &a, &c);
    print_message("%s, BDF rtol 1e-10: final |dtheta| %.3g rad, |domega| %.3g rad/s, |dp| %.3g "
                  "Pa; record max |dtheta| %.3g rad, |dp| %.3g Pa; %ld steps %.3f s\n",
                  preset, d2.q, d2.qd, d2.p, d2.rec_q, d2.rec_p, c.sum.steps, c.wall);
    assert_true(d2.rec_q < 0.2 * d.rec_q);
    assert_true(d2.rec_p < 0.2 * d.rec_p);
    assert_true(d2.q < 0.2 * d.q);
    run_free(&c);
  }
  run_free(&a);
  run_free(&b);
}

static void test_arm_step_rk4_vs_bdf(void **state) {
  (void)state;
  compare_methods("arm-step", 0.2, -1, 1);
}

/* The compliant line with a 10-segment column (the preset has 50): the column's twist
 * mode is there, and BDF's finite-difference Jacobian, rebuilt at every restart, costs
 * nx RHS calls, so 10 segments keep the test fast (also under ASan). */
static void test_compliant_line_rk4_vs_bdf(void **state) {
  (void)state;
  compare_methods("line-conventional", 0.05, 10, 0);
}

/* ------------------------------------------------------------------ energy */

/* The passive plant and the oil's elastic energy, as in test_energy.c (see the
 * derivation there): E = E_mech + sum V [(p_r + beta) exp((p - p_r)/beta) - (p + beta)]. */
typedef struct energy_ctx {
  const hs_model *m;
  double p_ref[4], beta, e0, max_rel_drift, max_hyd;
  int calls;
} energy_ctx;


static int energy_observe(void *ctx, double t, const double *x, const double u[2]) {
  (void)t;
  (void)u;
  energy_ctx *c = ctx;
  double d = fabs(hs_test_total_energy(c->m, x, c->p_ref, c->beta) - c->e0) / c->e0;
  if (d > c->max_rel_drift) c->max_rel_drift = d;
  double eh = hs_test_hydraulic_energy(c->m, x, c->p_ref, c->beta);
  if (eh > c->max_hyd) c->max_hyd = eh;
  ++c->calls;
  return 0;
}

static void passive_params(hs_plant_params *p) {
  hs_plant_params_default(p);
  p->fluid.air_fraction = 0.0;
  p->column.model = HS_COLUMN_SEGMENTS; /* St. Venant segments, as in test_energy.c */
  p->column.warping_constant = 0.0;
  p->column.warping_restrained = 0;
  p->column.segments = 20; /* 50 in test_energy.c: 20 keeps BDF's dense Jacobian cheap */
  p->column.damping_time = 0.0;
  p->arm.base_radius = 0.2;
  p->arm.base_angle = 0.4;
  for (int i = 0; i < 2; ++i) {
    p->actuator[i].leak_area = 0.0;
    p->actuator[i].leak_laminar = 0.0;
    p->actuator[i].viscous = 0.0;
    p->actuator[i].coulomb = 0.0;
    p->actuator[i].stiction = 0.0;
    p->valve[i].underlap = 0.0;
  }
}

/* Energy drift of CVODE over 0.2 s (a 20-segment column, ~1e4 steps). BDF and Adams
 * do not conserve energy by construction: each step's local error (weighted RMS <= 1
 * with weights 1/(rtol |x_i| + atol_i)) can change the energy by about rtol relative,
 * and BDF damps the fast column modes a little. The error control holds the drift of
 * the whole run to the order of rtol (measured 1.2 rtol BDF at 1e-8, 0.2 rtol at 1e-6,
 * 0.08 rtol Adams at 1e-8); the bound is 10 rtol, and a tighter rtol must give a smaller
 * drift: the drift is integration error, controlled by rtol. */
static void energy_case(hs_sim_method method, double rtol, double *drift) {
  hs_plant_params p;
  passive_params(&p);
  hs_model *m = NULL;
  hs_error err = {0};
  assert_int_equal(hs_model_create(&p, &m, &err), HS_OK);
  double *x = calloc((size_t)m->nx, sizeof *x);
  assert_non_null(x);
  double theta[2] = {0.0, 70.0 * HS_DEG};
  hs_model_rest_state(m, theta, x);
  x[m->off_qd + 1] = 2.0;
  x[m->off_qd + 2] = -3.0;
  x[m->off_pa[0]] += 2.0e6;
  x[m->off_pb[0]] -= 1.5e6;
  x[m->off_pa[1]] -= 1.0e6;
  x[m->off_pb[1]] += 0.5e6;
  energy_ctx c = {0};
  c.m = m;
  c.beta = p.fluid.bulk_modulus;
  for (int i = 0; i < 2; ++i) {
    c.p_ref[2 * i] = x[m->off_pa[i]];
    c.p_ref[2 * i + 1] = x[m->off_pb[i]];
  }
  c.e0 = hs_test_total_energy(c.m, x, c.p_ref, c.beta);
  hs_cvode *cv = NULL;
  assert_int_equal(hs_cvode_create(m, method, &cv, &err), HS_OK);
  hs_sim_config cfg;
  hs_sim_config_default(&cfg);
  cfg.dt = 1e-5;
  cfg.duration = 0.2;
  cfg.output_every = 10;
  cfg.method = method;
  cfg.rtol = rtol;
  double u0[2] = {0.0, 0.0};
  double t0 = now_s();
  int rc = hs_cvode_run(cv, &cfg, x, u0, NULL, NULL, energy_observe, &c, &err);
  double wall = now_s() - t0;
  if (rc) print_error("cvode: %s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  hs_cvode_stats st;
  hs_cvode_get_stats(cv, &st);
  print_message("passive energy, CVODE %s rtol %.0e: max relative drift %.3g (E0 %.4g J, max "
                "hydraulic %.3g J), %ld steps, %ld RHS, %ld Jacobians, %.3f s\n",
                method == HS_METHOD_CVODE_BDF ? "BDF" : "Adams", rtol, c.max_rel_drift, c.e0,
                c.max_hyd, st.steps, st.rhs_evals, st.jac_evals, wall);
  assert_int_equal(c.calls, 2001); /* t = 0 and every 0.1 ms to the end */
  assert_true(c.max_hyd > 0.05 * c.e0);
  assert_int_equal(st.restarts, 0); /* no controller: one integration */
  assert_rel(st.t, 0.2, 1e-12, 0.0);
  assert_true(c.max_rel_drift < 10.0 * rtol);
  *drift = c.max_rel_drift;
  hs_cvode_free(&cv);
  assert_null(cv);
  free(x);
  hs_model_free(&m);
}

static void test_passive_energy_cvode(void **state) {
  (void)state;
  double d_bdf8, d_bdf6, d_adams8;
  energy_case(HS_METHOD_CVODE_BDF, 1e-8, &d_bdf8);
  energy_case(HS_METHOD_CVODE_BDF, 1e-6, &d_bdf6);
  energy_case(HS_METHOD_CVODE_ADAMS, 1e-8, &d_adams8);
  /* a tighter tolerance conserves better: the drift is integration error */
  assert_true(d_bdf8 < d_bdf6);
}

/* ------------------------------------------------------------------ grid contract */

typedef struct grid_ctx {
  double dt;
  long ce, oe, nsteps;
  long n_ctl, n_obs;
  int bad_time;
  double last_obs;
} grid_ctx;

static int grid_controller(void *ctx, double t, const double *x, double u[2]) {
  (void)x;
  grid_ctx *g = ctx;
  if (t != (double)(g->n_ctl * g->ce) * g->dt) g->bad_time = 1;
  ++g->n_ctl;
  /* a new input every sample, alternating: forces a restart each time */
  u[0] = (g->n_ctl % 2) ? 0.5 : -0.5;
  u[1] = 0.0;
  return 0;
}

static int grid_observer(void *ctx, double t, const double *x, const double u[2]) {
  (void)x;
  (void)u;
  grid_ctx *g = ctx;
  long k = g->n_obs * g->oe;
  if (k > g->nsteps) k = g->nsteps;
  if (t != (double)k * g->dt) g->bad_time = 1;
  ++g->n_obs;
  g->last_obs = t;
  return 0;
}

/* Controller every 7 steps, observer every 5, duration not a whole number of either:
 * the same call times as hs_sim_run, the final state observed at ceil(T/dt) dt. */
static void test_grid_contract(void **state) {
  (void)state;
  hs_plant_params p;
  hs_plant_params_default(&p);
  p.column.segments = 0;
  hs_model *m = NULL;
  hs_error err = {0};
  assert_int_equal(hs_model_create(&p, &m, &err), HS_OK);
  double *x = calloc((size_t)m->nx, sizeof *x);
  double *x2 = calloc((size_t)m->nx, sizeof *x2);
  assert_non_null(x);
  assert_non_null(x2);
  double theta[2] = {0.0, 70.0 * HS_DEG};
  hs_model_rest_state(m, theta, x);
  memcpy(x2, x, sizeof(double) * (size_t)m->nx);
  hs_sim_config cfg;
  hs_sim_config_default(&cfg);
  cfg.dt = 1e-5;
  cfg.duration = 1.234e-3; /* 123.4 -> 124 steps */
  cfg.control_every = 7;
  cfg.output_every = 5;
  cfg.method = HS_METHOD_CVODE_BDF;
  cfg.rtol = 1e-9;
  hs_cvode *cv = NULL;
  assert_int_equal(hs_cvode_create(m, HS_METHOD_CVODE_BDF, &cv, &err), HS_OK);
  grid_ctx g = {cfg.dt, 7, 5, 124, 0, 0, 0, 0.0};
  int rc = hs_cvode_run(cv, &cfg, x, NULL, grid_controller, &g, grid_observer, &g, &err);
  if (rc) print_error("cvode: %s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  assert_false(g.bad_time);
  assert_int_equal(g.n_ctl, 18);     /* k = 0, 7, ..., 119 */
  assert_int_equal(g.n_obs, 25 + 1); /* k = 0, 5, ..., 120, and the end at 124 */
  assert_true(g.last_obs == 124 * cfg.dt);
  hs_cvode_stats st;
  hs_cvode_get_stats(cv, &st);
  assert_int_equal(st.restarts, 17); /* every sample after the first changed u */
  /* and the same run with RK4 ends in the same state (a bang-bang input) */
  grid_ctx g2 = {cfg.dt, 7, 5, 124, 0, 0, 0, 0.0};
  hs_sim sim;
  assert_int_equal(hs_sim_create(&sim, m, &err), HS_OK);
  assert_int_equal(hs_sim_run(&sim, &cfg, x2, NULL, grid_controller, &g2, grid_observer, &g2,
                              &err), HS_OK);
  assert_int_equal(g2.n_ctl, g.n_ctl);
  assert_int_equal(g2.n_obs, g.n_obs);
  double dsp = 0.0;
  for (int v = 0; v < 2; ++v) {
    int j = m->off_valve[v] + m->valve[v].off_spool;
    dsp = fmax(dsp, fabs(x[j] - x2[j]));
  }
  print_message("grid contract: %ld controller, %ld observer calls, %ld restarts; final spool "
                "difference to RK4 %.3g\n", g.n_ctl, g.n_obs, st.restarts, dsp);
  assert_true(dsp < 1e-7);
  hs_sim_free(&sim);
  hs_cvode_free(&cv);
  hs_cvode_free(&cv); /* NULL-safe */
  free(x);
  free(x2);
  hs_model_free(&m);
}

/* ------------------------------------------------------------------ errors */

static void expect_create_error(const hs_experiment_params *p, const char *frag) {
  hs_experiment *e = NULL;
  hs_error err = {0};
  int rc = hs_experiment_create(p, &e, &err);
  if (rc != HS_EINVAL || !strstr(err.msg, frag))
    print_error("got %d '%s', expected HS_EINVAL naming '%s'\n", rc, err.msg, frag);
  assert_int_equal(rc, HS_EINVAL);
  assert_non_null(strstr(err.msg, frag));
  assert_null(e);
}

static void test_bad_tolerances(void **state) {
  (void)state;
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("arm-step", &p), HS_OK);
  p.solver.method = HS_METHOD_CVODE_BDF;
  p.solver.rtol = 0.5;
  expect_create_error(&p, "solver.rtol = 0.5");
  p.solver.rtol = -1e-6;
  expect_create_error(&p, "solver.rtol");
  p.solver.rtol = 1e-6;
  p.solver.atol_scale = -1.0;
  expect_create_error(&p, "solver.atol_scale");
  p.solver.atol_scale = 0.0;
  p.solver.max_step = NAN;
  expect_create_error(&p, "solver.max_step_s");
  p.solver.max_step = 0.0;
  p.solver.method = (hs_sim_method)99; /* past the last method */
  expect_create_error(&p, "solver.method");

  /* the registry: names, ranges */
  hs_experiment_params q;
  hs_experiment_params_default(&q);
  hs_error err = {0};
  assert_int_equal(hs_param_set(&q, "solver.method=bdf", &err), HS_OK);
  assert_int_equal(q.solver.method, HS_METHOD_CVODE_BDF);
  assert_int_equal(hs_param_set(&q, "solver.method=adams", &err), HS_OK);
  assert_int_equal(q.solver.method, HS_METHOD_CVODE_ADAMS);
  assert_int_equal(hs_param_set(&q, "solver.method=euler", &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "solver.method"));
  assert_int_equal(hs_param_set(&q, "solver.rtol=1", &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "solver.rtol"));
  assert_int_equal(hs_param_set(&q, "solver.atol_scale=-2", &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "solver.atol_scale"));

  /* the sim layer checks its own config (0 is not a default there) */
  hs_plant_params pp;
  hs_plant_params_default(&pp);
  pp.column.segments = 0;
  hs_model *m = NULL;
  assert_int_equal(hs_model_create(&pp, &m, &err), HS_OK);
  double *x = calloc((size_t)m->nx, sizeof *x);
  assert_non_null(x);
  double theta[2] = {0.0, 1.0};
  hs_model_rest_state(m, theta, x);
  hs_cvode *cv = NULL;
  assert_int_equal(hs_cvode_create(m, HS_METHOD_CVODE_ADAMS, &cv, &err), HS_OK);
  hs_sim_config cfg;
  hs_sim_config_default(&cfg);
  cfg.duration = 1e-3;
  cfg.method = HS_METHOD_CVODE_ADAMS;
  cfg.rtol = 0.0;
  assert_int_equal(hs_cvode_run(cv, &cfg, x, NULL, NULL, NULL, NULL, NULL, &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "solver.rtol = 0"));
  cfg.rtol = 1e-6;
  cfg.method = HS_METHOD_CVODE_BDF; /* not the handle's */
  assert_int_equal(hs_cvode_run(cv, &cfg, x, NULL, NULL, NULL, NULL, NULL, &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "solver.method"));
  cfg.method = HS_METHOD_CVODE_ADAMS;
  assert_int_equal(hs_cvode_run(cv, &cfg, x, NULL, NULL, NULL, NULL, NULL, &err), HS_OK);
  hs_cvode *none = NULL;
  assert_int_equal(hs_cvode_create(m, HS_METHOD_RK4, &none, &err), HS_EINVAL);
  assert_null(none);
  hs_cvode_free(&cv);
  free(x);
  hs_model_free(&m);
}

/* A CVODE failure is HS_ESOLVER with CVODE's flag name and the time, not a message on
 * stderr: a 1e-12 s step limit exhausts CVODE's 500000 steps per interval at 0.5 us. */
static void test_solver_failure_reported(void **state) {
  (void)state;
  hs_plant_params pp;
  hs_plant_params_default(&pp);
  pp.column.segments = 0;
  hs_model *m = NULL;
  hs_error err = {0};
  assert_int_equal(hs_model_create(&pp, &m, &err), HS_OK);
  double *x = calloc((size_t)m->nx, sizeof *x);
  assert_non_null(x);
  double theta[2] = {0.0, 1.0};
  hs_model_rest_state(m, theta, x);
  hs_cvode *cv = NULL;
  assert_int_equal(hs_cvode_create(m, HS_METHOD_CVODE_ADAMS, &cv, &err), HS_OK);
  hs_sim_config cfg;
  hs_sim_config_default(&cfg);
  cfg.duration = 1e-5;
  cfg.method = HS_METHOD_CVODE_ADAMS;
  cfg.max_step = 1e-12;
  int rc = hs_cvode_run(cv, &cfg, x, NULL, NULL, NULL, NULL, NULL, &err);
  print_message("forced failure: %s\n", err.msg);
  assert_int_equal(rc, HS_ESOLVER);
  assert_non_null(strstr(err.msg, "CV_TOO_MUCH_WORK"));
  assert_non_null(strstr(err.msg, "at t = 5e-07 s"));
  hs_cvode_free(&cv);
  free(x);
  hs_model_free(&m);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_arm_step_rk4_vs_bdf),
      cmocka_unit_test(test_compliant_line_rk4_vs_bdf),
      cmocka_unit_test(test_passive_energy_cvode),
      cmocka_unit_test(test_grid_contract),
      cmocka_unit_test(test_bad_tolerances),
      cmocka_unit_test(test_solver_failure_reported),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
