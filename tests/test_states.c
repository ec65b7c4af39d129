/* Components declare their states (common.h): the model's state table, and every consumer
 * of it (the run loop's bounds and messages, the solvers' scales, the step check's mode
 * groups, the Jacobian's sparsity probes, the linearisation's state list, the bindings'
 * handles) reads the declarations, never a per-state rule of its own.
 *
 * Built twice:
 *   test_states        the plant as shipped: every declared state is complete, and the
 *                      table's ranges, scales and groups are the physical rules of
 *                      docs/model.md (chambers between -1 kPa and ten times supply, a
 *                      coil within ten times its largest current, ...);
 *   test_states_extra  the core compiled again with HS_TEST_EXTRA_VALVE_STATE, which adds
 *                      one state to each valve: the filtered output of a spool-position
 *                      transducer (LVDT), 10 V per stroke through a 0.5 ms first-order lag,
 *                      declared with its own unit (V), range (+-1.5 x 10 V x the spool's
 *                      range), scale (10 V) and mode group ("valve N LVDT filter"). Every
 *                      consumer must see that declaration: before the table existed, such
 *                      a state got the column's +-pi/2 bounds, a scale of 1 and the spool's
 *                      mode. The same build adds one state to the continuous
 *                      controller (HS_TEST_EXTRA_CONTROLLER_STATE, setpoint.c): valve 1's
 *                      command through a 1 ms lag, a command monitor's reading, declared
 *                      with its unit, range, scale and flags (COMMANDED alone); the
 *                      continuous system's scales, the Jacobian's pattern, the
 *                      linearisation and BDF and Rosenbrock runs must see it as declared.
 * Both builds also check the controllers' own declarations (PID integrals and filters,
 * the motion controller's estimator and LQG observer) and that their consumers (the
 * solvers' scales, the linearisation's state list) read them. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/hscara.h"
#include "sim/system.h"
#include "testutil.h"

/* A built-in scenario's plant; "rig-arm": rig-p2's on the two-joint arm (joint 2 moving,
 * plant.arm.joints = 2) with its two valves. */
static hs_model *preset_model(const char *name) {
  hs_experiment_params p;
  const int arm = strcmp(name, "rig-arm") == 0;
  assert_int_equal(hs_experiment_preset(arm ? "rig-p2" : name, &p), HS_OK);
  if (arm) p.plant.arm.joints = 2;
  hs_model *m = NULL;
  hs_error err = {0};
  int rc = hs_model_create(&p.plant, &m, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  return m;
}

static int index_of(const hs_model *m, const char *name) {
  int i = hs_model_state_index(m, name);
  if (i < 0) print_error("no state %s\n", name);
  assert_true(i >= 0);
  return i;
}

/* Every state of the shipped scenarios is declared completely, and the consumers'
 * views are the table's. */
static void test_every_state_declared(void **state) {
  (void)state;
  const char *const names[] = {"line-conventional", "rig-p2", "deboning", "arm-step"};
  for (size_t k = 0; k < sizeof names / sizeof names[0]; ++k) {
    hs_model *m = preset_model(names[k]);
    double *lo = calloc((size_t)m->nx * 2u, sizeof(double)), *hi = lo + m->nx;
    assert_non_null(lo);
    hs_state_bounds(m, lo, hi);
    for (int i = 0; i < m->nx; ++i) {
      const hs_state_info *s = &m->states[i];
      assert_true(s->name[0] != '\0' && s->unit && s->mode_name[0] != '\0');
      assert_true(s->lo < s->hi && s->scale > 0.0 && isfinite(s->scale));
      assert_true(s->mode >= 0 && s->mode < HS_MODE_NKINDS);
      assert_true(lo[i] == s->lo && hi[i] == s->hi);
      assert_true(hs_state_nominal(m, i) == s->scale && hs_model_state_scale(m, i) == s->scale);
      char mode[HS_MODE_NAME_LEN];
      hs_state_mode_name(m, i, mode, sizeof mode);
      assert_string_equal(mode, s->mode_name);
    }
    free(lo);
    hs_model_free(&m);
  }
}

/* The physical rules of the ranges and scales (docs/model.md, "State bounds"), on the
 * line's compliant plant: chambers from -1 kPa to ten times supply + 1 MPa; a coil within
 * ten times the current of a saturated command (voltage-driven: command_max / R); the
 * spool within ten times that target; joints within their stops given way; the column a
 * quarter turn; the pressure scale the supply, the coil's its rated current, the spool
 * rate's its natural frequency. */
static void test_declared_ranges_are_the_physical_rules(void **state) {
  (void)state;
  hs_model *m = preset_model("line-conventional");
  const double ps = m->p_supply;
  const int pa2 = index_of(m, "pa2"), coil1 = index_of(m, "coil1");
  assert_rel(m->states[pa2].lo, -1e3, 0.0, 1.0);
  assert_rel(m->states[pa2].hi, 10.0 * (20.7e6 + 101325.0) + 1e6, 1e-15, 0.0);
  assert_rel(m->states[pa2].scale, 20.7e6 + 101325.0, 1e-15, 0.0);
  assert_true(m->states[pa2].flags & HS_STATE_PRESSURE);
  const hs_valve *v = &m->valve[0];
  const double i_max = v->command_max / v->p.coil_resistance; /* 0.040 A at rated */
  assert_rel(m->states[coil1].hi, 10.0 * i_max, 1e-15, 0.0);
  assert_rel(m->states[coil1].scale, v->p.rated_current, 0.0, 0.0);
  const int sr2 = index_of(m, "spool_rate2"), sp2 = index_of(m, "spool2");
  assert_rel(m->states[sp2].hi, 10.0, 1e-15, 0.0); /* i_max = rated current */
  assert_rel(m->states[sr2].hi, 10.0 * m->valve[1].p.spool_wn, 1e-15, 0.0);
  assert_rel(m->states[sr2].scale, m->valve[1].p.spool_wn, 0.0, 0.0);
  const int phi = index_of(m, "phi"), col = index_of(m, "col_eta_rate_2");
  assert_rel(m->states[phi].hi, 0.5 * HS_PI, 1e-15, 0.0);
  assert_rel(m->states[col].hi, 1e4, 0.0, 0.0);
  const hs_actuator_params *ap = &m->actuator[1].p;
  const int th2 = index_of(m, "theta2");
  double pen = 20.0 * HS_PI;
  if (ap->stop_stiffness > 0.0)
    pen = fmin(pen, fmax(0.5, 10.0 * ap->displacement * ps / ap->stop_stiffness));
  assert_rel(m->states[th2].lo, ap->angle_min - pen, 1e-15, 0.0);
  assert_rel(m->states[th2].hi, ap->angle_max + pen, 1e-15, 0.0);
  /* the groups of the step check, in their order: per joint coil, spool, chambers, the
   * pair, the joint; the twisting column has its closed form */
  hs_modes md;
  hs_modes_init(&md, m);
  const char *const want[] = {"valve 1 coil", "valve 1 spool", "chamber 1A", "chamber 1B",
                              "chambers 1A-1B across the leakage", "joint",
                              "valve 2 coil", "valve 2 spool", "chamber 2A", "chamber 2B",
                              "chambers 2A-2B across the leakage", "joint"};
  const int nwant = (int)(sizeof want / sizeof want[0]);
#ifdef HS_TEST_EXTRA_VALVE_STATE
  assert_int_equal(md.ngroups, nwant + 2);
#else
  assert_int_equal(md.ngroups, nwant);
  for (int g = 0; g < nwant; ++g) assert_string_equal(md.group[g].name, want[g]);
  /* the joint's group: its angle, its speed, its chambers */
  const hs_mode_group *j2 = &md.group[11];
  assert_int_equal(j2->n, 4);
  assert_int_equal(j2->idx[0], th2);
  assert_int_equal(j2->idx[1], index_of(m, "omega2"));
  assert_int_equal(j2->idx[2], index_of(m, "pa2"));
  assert_int_equal(j2->idx[3], pa2 + 1);
#endif
  hs_model_free(&m);
}

/* ------------------------------------------------ the controllers' states */

#ifdef HS_TEST_EXTRA_CONTROLLER_STATE
#define MONITOR_TAU 1e-3 /* s, the command monitor's lag (setpoint.c) */
#endif

/* rig-p2 on its two-joint arm with a PID on each joint (Ti 0.5 s, Td 5 ms: integrals and
 * filters), sampled or continuous. */
static hs_experiment_params rig_pid_params(int continuous) {
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("rig-p2", &p), HS_OK);
  p.plant.arm.joints = 2;
  for (int i = 0; i < 2; ++i) {
    p.control.joint[i].ti = 0.5;
    p.control.joint[i].td = 5e-3;
  }
  p.control.evaluation = continuous ? HS_EVAL_CONTINUOUS : HS_EVAL_SAMPLED;
  p.solver.duration = 0.03;
  return p;
}

static hs_loop *make_loop(const hs_experiment_params *p) {
  hs_loop *L = NULL;
  hs_error err = {0};
  int rc = hs_loop_create(p, HS_LOOP_SCENARIO, &L, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  return L;
}

static const hs_state_info *info_named(const hs_state_info *s, int n, const char *name) {
  for (int i = 0; i < n; ++i)
    if (strcmp(s[i].name, name) == 0) return &s[i];
  print_error("no controller state %s\n", name);
  fail();
  return NULL;
}

/* Every controller state a declaration like the plant's: a name, a unit, a range, a
 * finite scale > 0, no group of the plant's step check (HS_MODE_NONE), a group name,
 * flags within COMMANDED | MEASURED. */
static void assert_controller_declared(const hs_state_info *s) {
  assert_true(s->name[0] != '\0' && s->unit && s->mode_name[0] != '\0');
  assert_true(s->lo < s->hi && s->scale > 0.0 && isfinite(s->scale));
  assert_int_equal(s->mode, HS_MODE_NONE);
  assert_true(s->flags & HS_STATE_COMMANDED);
  assert_int_equal(s->flags & ~(HS_STATE_COMMANDED | HS_STATE_MEASURED), 0);
}

/* The sampled controllers' states (PID integrals and filters, the motion controller's
 * estimator and LQG observer) are declared by their components, and the closed loop's
 * linearisation lists them as declared: line-full's LQG observer's pressure state is in
 * Pa on the supply's scale, joint 1's derivative filter in the valve command's unit on
 * its saturation; the rig's PID integrals in A on the command's saturation. */
static void test_sampled_controller_states_declared(void **state) {
  (void)state;
  hs_experiment_params pl;
  assert_int_equal(hs_experiment_preset("line-full", &pl), HS_OK);
  hs_loop *L = make_loop(&pl);
  const hs_model *m = hs_loop_model(L);
  const int n = hs_loop_states(L, NULL, 0);
  assert_true(n >= 10);
  hs_state_ref *r = calloc((size_t)n, sizeof *r);
  hs_state_info *si = calloc((size_t)n, sizeof *si);
  assert_non_null(r);
  assert_non_null(si);
  assert_int_equal(hs_loop_states(L, r, n), n);
  for (int i = 0; i < n; ++i) {
    assert_controller_declared(&r[i].info);
    assert_non_null(r[i].value);
    si[i] = r[i].info;
  }
  const char *cu = m->valve[0].p.coil_mode == HS_COIL_CURRENT ? "A" : "V";
  const hs_state_info *pl_ = info_named(si, n, "lqg_pl");
  assert_string_equal(pl_->unit, "Pa");
  assert_rel(pl_->scale, m->p_supply, 0.0, 0.0);
  /* joint 1's feedback is the LQG's (no derivative there); joint 2's PD has one */
  const hs_state_info *d1 = info_named(si, n, "pid2_deriv");
  assert_string_equal(d1->unit, m->valve[1].p.coil_mode == HS_COIL_CURRENT ? "A" : "V");
  assert_rel(d1->scale, m->valve[1].command_max, 0.0, 0.0);
  (void)cu;
  assert_string_equal(info_named(si, n, "est_twist")->unit, "rad");
  free(si);
  free(r);
  hs_loop_free(&L);

  /* the rig's PIDs: the loop's declarations are the linearisation's state list */
  hs_experiment_params p = rig_pid_params(0);
  L = make_loop(&p);
  m = hs_loop_model(L);
  const int nr = hs_loop_states(L, NULL, 0);
  assert_int_equal(nr, 6); /* per joint: integral, deriv, meas_prev */
  r = calloc((size_t)nr, sizeof *r);
  assert_non_null(r);
  hs_loop_states(L, r, nr);
  hs_linear *l = NULL;
  hs_error err = {0};
  int rc = hs_linearize_experiment(&p, 0.0, 1, &l, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  assert_int_equal(l->nx, m->nx + nr);
  for (int j = 0; j < nr; ++j) {
    const hs_state_info *a = &l->states[m->nx + j], *b = &r[j].info;
    assert_string_equal(a->name, b->name);
    assert_string_equal(a->unit, b->unit);
    assert_true(a->scale == b->scale && a->lo == b->lo && a->hi == b->hi && a->flags == b->flags);
  }
  const hs_state_info *i1 = info_named(l->states + m->nx, nr, "pid1_integral");
  assert_string_equal(i1->unit, m->valve[0].p.coil_mode == HS_COIL_CURRENT ? "A" : "V");
  assert_rel(i1->scale, m->valve[0].command_max, 0.0, 0.0);
  hs_linear_free(&l);
  free(r);
  hs_loop_free(&L);
}

/* Under continuous evaluation the controller's states in the solvers' vector are its
 * declarations: the continuous system's table (hs_continuous.states), the solvers' scales
 * (the integral on its command's saturation, where it had 1 in any unit), the
 * linearisation's state list. */
static void test_continuous_controller_states_declared(void **state) {
  (void)state;
  hs_experiment_params p = rig_pid_params(1);
  hs_loop *L = make_loop(&p);
  const hs_model *m = hs_loop_model(L);
  const hs_continuous *c = hs_loop_continuous(L);
  assert_non_null(c);
  assert_non_null(c->states);
  assert_int_equal(c->nc, hs_loop_nc(L));
#ifdef HS_TEST_EXTRA_CONTROLLER_STATE
  assert_int_equal(c->nc, 5);
#else
  assert_int_equal(c->nc, 4); /* per joint: integral, filter */
#endif
  hs_system sys;
  hs_system_init(&sys, m, c);
  for (int k = 0; k < c->nc; ++k) {
    assert_controller_declared(&c->states[k]);
    assert_true(hs_system_nominal(&sys, m->nx + k) == c->states[k].scale);
  }
  for (int i = 0; i < 2; ++i) {
    char name[32];
    snprintf(name, sizeof name, "pid%d_integral", i + 1);
    const hs_state_info *s = info_named(c->states, c->nc, name);
    assert_string_equal(s->unit, m->valve[i].p.coil_mode == HS_COIL_CURRENT ? "A" : "V");
    assert_rel(s->scale, m->valve[i].command_max, 0.0, 0.0);
    assert_true(m->valve[i].command_max != 1.0); /* not the 1 a controller state had */
    snprintf(name, sizeof name, "pid%d_filter", i + 1);
    s = info_named(c->states, c->nc, name);
    assert_string_equal(s->unit, "rad");
    assert_rel(s->scale, 1.0, 0.0, 0.0);
  }
  hs_linear *l = NULL;
  hs_error err = {0};
  int rc = hs_linearize_experiment(&p, 0.0, 1, &l, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  assert_int_equal(l->nx, m->nx + c->nc);
  for (int k = 0; k < c->nc; ++k) {
    assert_string_equal(l->states[m->nx + k].name, c->states[k].name);
    assert_string_equal(l->states[m->nx + k].unit, c->states[k].unit);
    assert_true(l->states[m->nx + k].scale == c->states[k].scale);
  }
#ifdef HS_TEST_EXTRA_CONTROLLER_STATE
  /* the monitor's row of A: d/dt z = (u1 - z) / tau */
  const int z = m->nx + c->nc - 1;
  assert_rel(l->A[z * l->nx + z], -1.0 / MONITOR_TAU, 1e-6, 0.0);
#endif
  hs_linear_free(&l);
  hs_loop_free(&L);
}

#ifndef HS_TEST_EXTRA_VALVE_STATE
/* hscara linearize line-full --closed-loop (the closed loop with the LQG twist damping):
 * the state list it writes (the A matrix file's units line) names the controllers'
 * states with their declared units: the LQG observer's, the estimator's, the PID's
 * filter in the valve command's V. */
static void test_linearize_cli_lists_declared_states(void **state) {
  (void)state;
  char dir[256], tool[1024], cmd[2600], path[300];
  assert_int_equal(hs_test_scratch_make(dir, sizeof dir, "states"), 0);
  hs_test_tool_path(tool, sizeof tool);
  snprintf(cmd, sizeof cmd,
           "'%s' linearize line-full --closed-loop --no-figures -o '%s' >'%s/log.txt' 2>&1", tool,
           dir, dir);
  assert_int_equal(system(cmd), 0);
  snprintf(path, sizeof path, "%s/line-full.closed.A.csv", dir);
  char *a = hs_test_slurp(path);
  assert_non_null(a);
  const char *units = strstr(a, "# row units:");
  assert_non_null(units);
  const char *end = strchr(units, '\n');
  const char *want[] = {" lqg_phi=rad ", " lqg_theta1=rad ", " lqg_dphi=rad/s ",
                        " lqg_omega1=rad/s ", " lqg_pl=Pa ", " lqg_spool=- ", " lqg_dterm=V",
                        " est_twist=rad ", " est_omega1=rad/s ", " pid2_deriv=V "};
  for (size_t k = 0; k < sizeof want / sizeof want[0]; ++k) {
    const char *f = strstr(units, want[k]);
    if (!f || f > end) print_error("no '%s' in the state list\n", want[k]);
    assert_true(f && f < end);
  }
  const char *either = strstr(units, "V or A"); /* a unit is one unit */
  assert_true(!either || either > end);
  free(a);
  assert_int_equal(hs_test_scratch_remove(dir), 0);
}
#endif

#ifdef HS_TEST_EXTRA_VALVE_STATE
/* ------------------------------------------------ the test build's extra valve state */

#define LVDT_GAIN 10.0 /* V per stroke */
#define LVDT_TAU 5e-4  /* s */

/* The mode group called name, or NULL. */
static const hs_mode_group *group_named(const hs_modes *md, const char *name) {
  for (int g = 0; g < md->ngroups; ++g)
    if (strcmp(md->group[g].name, name) == 0) return &md->group[g];
  return NULL;
}

/* RK4's stability limit on the negative real axis: the real root of
 * 1 + z/2 + z^2/6 + z^3/24 = 0 (R(z) = 1 at z != 0), by bisection. */
static double rk4_real_limit(void) {
  double lo = -3.0, hi = -2.5;
  for (int it = 0; it < 200; ++it) {
    const double z = 0.5 * (lo + hi), f = 1.0 + z / 2.0 + z * z / 6.0 + z * z * z / 24.0;
    if (f > 0.0) hi = z;
    else lo = z;
  }
  return -0.5 * (lo + hi);
}


/* The rig's arm on a rigid support: q, qd of two joints, four chambers, two valves of
 * coil, spool, spool rate and the LVDT: 2 + 2 + 4 + 2 x 4 = 16 states. Its table names
 * the transducers with their own unit, range and scale, and the bindings see them. */
static void test_extra_state_in_the_table(void **state) {
  (void)state;
  hs_model *m = preset_model("rig-arm");
  assert_int_equal(m->nx, 16);
  assert_int_equal(hs_model_nx(m), 16);
  for (int v = 0; v < 2; ++v) {
    char name[16];
    snprintf(name, sizeof name, "lvdt%d", v + 1);
    const int i = index_of(m, name);
    /* the valve's block: coil, spool, spool rate, then the transducer */
    assert_int_equal(i, m->off_valve[v] + 3);
    assert_string_equal(hs_model_state_name(m, i), name);
    assert_string_equal(hs_model_state_unit(m, i), "V");
    assert_rel(hs_model_state_scale(m, i), LVDT_GAIN, 0.0, 0.0);
    /* the spool's range is +-10 strokes (a saturated command asks for 1): the reading's is
     * 1.5 x 10 V x 10 = 150 V */
    double lo[16], hi[16];
    hs_state_bounds(m, lo, hi);
    assert_rel(lo[i], -150.0, 1e-15, 0.0);
    assert_rel(hi[i], 150.0, 1e-15, 0.0);
    assert_rel(hs_state_nominal(m, i), LVDT_GAIN, 0.0, 0.0);
    char mode[HS_MODE_NAME_LEN], want[64];
    hs_state_mode_name(m, i, mode, sizeof mode);
    snprintf(want, sizeof want, "valve %d LVDT filter", v + 1);
    assert_string_equal(mode, want);
    /* the run's bounds check: 149 V passes, 151 V is out (the column's pi/2 would stop
     * any reading above 1.6 V) */
    double x[16];
    const double th[2] = {0.1, 1.0};
    hs_model_rest_state(m, th, x);
    x[i] = 149.0;
    assert_int_equal(hs_state_check(m, x), -1);
    x[i] = 151.0;
    assert_int_equal(hs_state_check(m, x), i);
  }
  hs_model_free(&m);
}

/* The step check groups it on its own, and finds its rate 1/tau and RK4's limit
 * 2.7853 tau for it. */
static void test_extra_state_mode_group(void **state) {
  (void)state;
  hs_model *m = preset_model("rig-arm");
  hs_modes md;
  hs_modes_init(&md, m);
  const hs_mode_group *g = group_named(&md, "valve 1 LVDT filter");
  assert_non_null(g);
  assert_int_equal(g->n, 1);
  assert_int_equal(g->idx[0], index_of(m, "lvdt1"));
  assert_int_equal(g->joint, 0);
  /* the spool's own group did not take it */
  const hs_mode_group *sp = group_named(&md, "valve 1 spool");
  assert_non_null(sp);
  assert_int_equal(sp->n, 2);
  double x[16], work[3 * 16];
  const double th[2] = {0.1, 1.0}, u[2] = {0.0, 0.0};
  hs_model_rest_state(m, th, x);
  hs_mode_result all[HS_MODE_MAX_GROUPS + 1], worst;
  int n = 0;
  assert_int_equal(hs_modes_scan(&md, x, u, work, &worst, &n, all), 0);
  int found = 0;
  for (int k = 0; k < n; ++k) {
    if (strcmp(all[k].name, "valve 2 LVDT filter") != 0) continue;
    found = 1;
    assert_rel(all[k].rate, 1.0 / LVDT_TAU, 1e-6, 0.0);
    assert_rel(all[k].h_max, rk4_real_limit() * LVDT_TAU, 1e-4, 0.0); /* the check allows growth 1 + 1e-4 */
  }
  assert_true(found);
  hs_model_free(&m);
}

/* A continuous controller for the pattern: reads theta1, drives both valves. */
static int dummy_cont(void *ctx, double t, const double *x, const double *xc, double u[2],
                      double *xcdot) {
  (void)t;
  const hs_model *m = ctx;
  u[0] = 2.0 * (0.3 - x[m->off_theta[0]]) + xc[0];
  u[1] = 0.0;
  xcdot[0] = 0.3 - x[m->off_theta[0]];
  return 0;
}

static int pattern_has(const hs_sparsity *sp, int row, int col) {
  for (int q = sp->colptr[col]; q < sp->colptr[col + 1]; ++q)
    if (sp->rowidx[q] == row) return 1;
  return 0;
}

/* The Jacobian's probed pattern: the reading's row depends on the spool and itself, and
 * nothing depends on the reading; under continuous control its row keeps no forced
 * coupling (the valve command does not reach it), the spool's does. */
static void test_extra_state_sparsity(void **state) {
  (void)state;
  hs_model *m = preset_model("rig-arm");
  for (int with_cont = 0; with_cont <= 1; ++with_cont) {
    hs_continuous c = {1, dummy_cont, m, NULL};
    hs_system sys;
    hs_system_init(&sys, m, with_cont ? &c : NULL);
    double scale[17];
    for (int i = 0; i < sys.n; ++i) scale[i] = hs_system_nominal(&sys, i);
    hs_sparsity sp;
    hs_error err = {0};
    assert_int_equal(hs_system_probe_pattern(&sys, scale, NULL, &sp, &err), HS_OK);
    for (int v = 0; v < 2; ++v) {
      char name[16];
      snprintf(name, sizeof name, "lvdt%d", v + 1);
      const int l = index_of(m, name), s = m->off_valve[v] + m->valve[v].off_spool;
      for (int j = 0; j < sys.n; ++j)
        assert_int_equal(pattern_has(&sp, l, j), j == l || j == s);
      for (int i = 0; i < sys.n; ++i) assert_int_equal(pattern_has(&sp, i, l), i == l);
      if (with_cont) /* the spool's row keeps the controller's coupling to theta1 */
        assert_true(pattern_has(&sp, s, m->off_theta[0]));
    }
    hs_sparsity_free(&sp);
  }
  hs_model_free(&m);
}

/* The linearisation's state list and A: the reading's row is 1/tau (G x - v). */
static void test_extra_state_linearised(void **state) {
  (void)state;
  hs_model *m = preset_model("rig-arm");
  double x[16];
  const double th[2] = {0.1, 1.0}, u[2] = {0.0, 0.0};
  hs_model_rest_state(m, th, x);
  hs_linear *l = NULL;
  hs_error err = {0};
  int rc = hs_linearize_plant(m, 0.0, x, u, &l, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  assert_int_equal(l->nx, 16);
  const int i = index_of(m, "lvdt2"), s = m->off_valve[1] + m->valve[1].off_spool;
  assert_string_equal(l->states[i].name, "lvdt2");
  assert_string_equal(l->states[i].unit, "V");
  assert_rel(l->A[i * l->nx + i], -1.0 / LVDT_TAU, 1e-6, 0.0);
  assert_rel(l->A[i * l->nx + s], LVDT_GAIN / LVDT_TAU, 1e-6, 0.0);
  hs_linear_free(&l);
  hs_model_free(&m);
}

/* The messages: an invalid start and a divergence name the reading, its unit, its range
 * and its own mode. At rest every other state is an exact equilibrium; a reading off
 * its input decays, but RK4 at 2 ms (h/tau = 4, |R(-4)| = 5) makes it grow out of its
 * range in a few steps. */
static void test_extra_state_messages(void **state) {
  (void)state;
  hs_model *m = preset_model("rig-arm");
  double x[16];
  const double th[2] = {0.1, 1.0};
  hs_model_rest_state(m, th, x);
  const int i = index_of(m, "lvdt1");
  hs_sim_config cfg;
  hs_sim_config_default(&cfg);
  hs_error err = {0};
  x[i] = 200.0;
  assert_int_equal(hs_sim_check_start(m, &cfg, x, &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "initial state lvdt1 = 200 V is not valid"));
  x[i] = 5.0;
  hs_sim sim;
  assert_int_equal(hs_sim_create(&sim, m, &err), HS_OK);
  cfg.dt = 2e-3;
  cfg.duration = 0.1;
  cfg.step_check = 0;
  const double u0[2] = {0.0, 0.0};
  int rc = hs_sim_run(&sim, &cfg, x, u0, NULL, NULL, NULL, NULL, &err);
  assert_int_equal(rc, HS_EDIVERGED);
  assert_non_null(strstr(err.msg, "state lvdt1 = "));
  assert_non_null(strstr(err.msg, " V, outside its physical range [-150, 150]"));
  assert_non_null(strstr(err.msg, "too long for valve 1 LVDT filter"));
  hs_sim_free(&sim);
  hs_model_free(&m);
}

/* A whole scenario runs with it, under the checked RK4 and under BDF (its tolerances and
 * Jacobian from the table), and the transducer reads 10 V per stroke of the spool. */
static void test_extra_state_in_a_run(void **state) {
  (void)state;
  for (int bdf = 0; bdf <= 1; ++bdf) {
    hs_experiment_params p;
    hs_experiment_preset("rig-p2", &p);
    p.plant.arm.joints = 2;
    p.solver.duration = 0.03; /* the first edge: the spool still open, moving */
    if (bdf) p.solver.method = HS_METHOD_CVODE_BDF;
    hs_experiment *e = hs_test_run_experiment(&p);
    const hs_model *m = hs_experiment_model(e);
    const double *x = hs_experiment_state(e);
    const int i = index_of(m, "lvdt1"), s = m->off_valve[0] + m->valve[0].off_spool;
    /* the lag's error, tau x the reading's rate: a few per cent while the spool closes
     * over tens of milliseconds */
    assert_true(fabs(x[s]) > 0.01);
    assert_rel(x[i], LVDT_GAIN * x[s], 0.05, 0.0);
    hs_experiment_free(&e);
  }
}

#ifdef HS_TEST_EXTRA_CONTROLLER_STATE
/* The test build's extra controller state (setpoint.c): the monitor of valve 1's command,
 * declared COMMANDED alone. The continuous system's Jacobian pattern keeps its row's
 * couplings to the measured joint angle (it follows u1, which reads theta1) and gives no
 * other row its column (nothing reads it); a continuous run under BDF and under the
 * Rosenbrock method, their tolerances from its declared scale, ends with it on the
 * command (within the lag, tau x du/dt, of the command's slow settling). */
static void test_extra_controller_state_sparsity_and_run(void **state) {
  (void)state;
  hs_experiment_params p = rig_pid_params(1);
  hs_loop *L = make_loop(&p);
  const hs_model *m = hs_loop_model(L);
  const hs_continuous *c = hs_loop_continuous(L);
  const int nc = c->nc, z = m->nx + nc - 1;
  const hs_state_info *s = &c->states[nc - 1];
  assert_string_equal(s->name, "cmd1_monitor");
  assert_string_equal(s->unit, m->valve[0].p.coil_mode == HS_COIL_CURRENT ? "A" : "V");
  assert_rel(s->hi, m->valve[0].command_max, 0.0, 0.0);
  assert_rel(s->lo, -m->valve[0].command_max, 0.0, 0.0);
  assert_rel(s->scale, m->valve[0].command_max, 0.0, 0.0);
  assert_int_equal(s->flags, HS_STATE_COMMANDED);
  hs_system sys;
  hs_system_init(&sys, m, c);
  double *scale = calloc((size_t)sys.n, sizeof *scale), *y0 = calloc((size_t)sys.n, sizeof *y0);
  assert_non_null(scale);
  assert_non_null(y0);
  for (int i = 0; i < sys.n; ++i) scale[i] = hs_system_nominal(&sys, i);
  hs_sparsity sp;
  hs_error err = {0};
  assert_int_equal(hs_system_probe_pattern(&sys, scale, NULL, &sp, &err), HS_OK);
  assert_true(pattern_has(&sp, z, z));
  assert_true(pattern_has(&sp, z, m->off_theta[0]));
  for (int i = 0; i < sys.n; ++i)
    if (i != z && pattern_has(&sp, i, z)) {
      print_error("row %d reads the monitor\n", i);
      fail();
    }
  /* another controller state (MEASURED) keeps its forced column in a commanded row */
  const int integral = m->nx + (int)(info_named(c->states, c->nc, "pid1_integral") - c->states);
  assert_true(pattern_has(&sp, m->off_valve[0], integral));
  hs_sparsity_free(&sp);
  free(scale);
  free(y0);
  hs_loop_free(&L);
  for (int k = 0; k < 2; ++k) {
    p.solver.method = k ? HS_METHOD_ROSW : HS_METHOD_CVODE_BDF;
    p.solver.duration = 0.3;
    hs_experiment *e = hs_test_run_experiment(&p);
    const hs_model *me = hs_experiment_model(e);
    const hs_record *rec = hs_experiment_record(e);
    const double u1 = rec->data[(rec->nrow - 1) * rec->ncol + hs_record_column_index("u1")];
    const double mon = hs_experiment_state(e)[me->nx + nc - 1];
    print_message("%s: u1 %.6g, monitor %.6g\n", k ? "rosenbrock" : "bdf", u1, mon);
    assert_true(fabs(mon) <= me->valve[0].command_max);
    assert_rel(mon, u1, 0.02, 1e-3 * me->valve[0].command_max);
    hs_experiment_free(&e);
  }
}
#endif
#endif

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_every_state_declared),
      cmocka_unit_test(test_declared_ranges_are_the_physical_rules),
      cmocka_unit_test(test_sampled_controller_states_declared),
      cmocka_unit_test(test_continuous_controller_states_declared),
#ifndef HS_TEST_EXTRA_VALVE_STATE
      cmocka_unit_test(test_linearize_cli_lists_declared_states),
#endif
#ifdef HS_TEST_EXTRA_VALVE_STATE
      cmocka_unit_test(test_extra_state_in_the_table),
      cmocka_unit_test(test_extra_state_mode_group),
      cmocka_unit_test(test_extra_state_sparsity),
      cmocka_unit_test(test_extra_state_linearised),
      cmocka_unit_test(test_extra_state_messages),
      cmocka_unit_test(test_extra_state_in_a_run),
#ifdef HS_TEST_EXTRA_CONTROLLER_STATE
      cmocka_unit_test(test_extra_controller_state_sparsity_and_run),
#endif
#endif
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
