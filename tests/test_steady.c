/* The run loop's steady steps (src/sim/run.c, steady_steps) against its general path
 * (hs_sim.general_only = 1), which takes every step with the substep, retry and event
 * handling, under AB3, Heun and RK4: the same bits, state by state at every step, and the
 * same outcome
 * (return code, message, counters), on runs made to leave the steady state in every way
 * it can be left: a joint entering and leaving its end stop, saturated commands, a
 * payload changed between samples, a valve whose command does not enter additively (the
 * history restarts at each new command), a controller sampled every 10th step with rows
 * every 7th, substeps, the auto method moving to Heun, a controller that fails, and a
 * watch that finds the step unstable; on the rig (7 states), the rig with a power unit
 * (8), the two-joint arm (14) and the arm on the modal column (20). */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "hscara/hscara.h"
#include "testutil.h"

/* --------------------------------------------------------------- the run's trace */

typedef struct trace {
  int nx;
  long n, cap;
  double *v; /* per row: t, x (nx), u[0], u[1] */
} trace;

static int observe(void *ctx, double t, const double *x, const double u[2]) {
  trace *tr = ctx;
  const int w = tr->nx + 3;
  if (tr->n == tr->cap) {
    tr->cap = tr->cap ? 2 * tr->cap : 1024;
    tr->v = realloc(tr->v, sizeof(double) * (size_t)w * (size_t)tr->cap);
    assert_non_null(tr->v);
  }
  double *r = tr->v + tr->n * w;
  r[0] = t;
  memcpy(r + 1, x, sizeof(double) * (size_t)tr->nx);
  r[tr->nx + 1] = u[0];
  r[tr->nx + 2] = u[1];
  ++tr->n;
  return 0;
}

/* ------------------------------------------------------------------ controllers */

typedef enum { CTL_STOP, CTL_SATURATE, CTL_PAYLOAD, CTL_FAIL } ctl_kind;

typedef struct ctl {
  ctl_kind kind;
  hs_model *m; /* the run's model (the payload case changes it) */
  double duration;
  long calls;
  /* what the run went through, for the test to show its case happened */
  double theta_max, u_max, cmax;
  int payload_set;
} ctl;

static int control(void *ctx, double t, const double *x, double u[2]) {
  ctl *c = ctx;
  const hs_model *m = c->m;
  ++c->calls;
  const double th = x[m->off_theta[0]];
  if (th > c->theta_max) c->theta_max = th;
  const double cmax = m->valve[0].command_max;
  c->cmax = cmax;
  switch (c->kind) {
  case CTL_STOP: { /* joint 1 driven past its upper stop, then back to the middle */
    const double target = t < 0.5 * c->duration ? m->actuator[0].p.angle_max + 0.3 : 0.0;
    u[0] = 4.0 * cmax * (target - th);
    break;
  }
  case CTL_FAIL:
    if (c->calls == 300) return 7;
    __attribute__((fallthrough)); /* the saturating command up to then */
  case CTL_SATURATE:
  case CTL_PAYLOAD:
    u[0] = 2.0 * cmax * sin(2.0 * HS_PI * 40.0 * t) - 0.5 * cmax * th;
    if (c->kind == CTL_PAYLOAD && !c->payload_set && t >= 0.4 * c->duration) {
      hs_error err = {0};
      assert_int_equal(hs_model_set_payload(c->m, m->arm.p.payload_mass + 2.0, &err), HS_OK);
      c->payload_set = 1;
    }
    break;
  }
  /* joint 2 (when it moves) held near its start by a proportional law, its set point
   * moved a little */
  u[1] = m->njoints > 1 ? -4.0 * cmax * (x[m->off_theta[1]] - 1.2 - 0.05 * sin(2.0 * HS_PI * 15.0 * t))
                        : 0.0;
  if (fabs(u[0]) > c->u_max) c->u_max = fabs(u[0]);
  return 0;
}

/* ------------------------------------------------------------------- the pair */

typedef struct outcome {
  int rc;
  char msg[512];
  trace tr;
  double x[64];
  long steps, subdivided, retried;
  int substeps_max;
  double hlambda_max;
  hs_sim_method method;
  ctl c;
} outcome;

static void run_one(const hs_plant_params *pp, const hs_sim_config *cfg, ctl_kind kind,
                    int general_only, outcome *o) {
  memset(o, 0, sizeof *o);
  hs_error err = {0};
  hs_model *m = NULL;
  assert_int_equal(hs_model_create(pp, &m, &err), HS_OK);
  assert_true(m->nx <= 64);
  hs_sim s;
  assert_int_equal(hs_sim_create(&s, m, &err), HS_OK);
  s.general_only = general_only;
  const double th[2] = {0.1, 1.2}; /* inside the stops of both joints */
  hs_model_rest_state(m, th, o->x);
  o->tr.nx = m->nx;
  o->c.kind = kind;
  o->c.m = m;
  o->c.duration = cfg->duration;
  const double u0[2] = {0.0, 0.0};
  o->rc = hs_sim_run(&s, cfg, o->x, u0, control, &o->c, observe, &o->tr, &err);
  snprintf(o->msg, sizeof o->msg, "%s", err.msg);
  o->steps = s.steps;
  o->subdivided = s.steps_subdivided;
  o->retried = s.steps_retried;
  o->substeps_max = s.substeps_max;
  o->hlambda_max = s.hlambda_max;
  o->method = s.method_used;
  o->c.m = NULL;
  hs_sim_free(&s);
  hs_model_free(&m);
}

/* The steady steps' run against the general path's under one method: the same bits
 * throughout. Returns the steady run's outcome (the caller frees its trace). */
static outcome *run_pair_method(const char *what, const hs_plant_params *pp,
                                const hs_sim_config *cfg, ctl_kind kind) {
  outcome *a = malloc(sizeof *a), *b = malloc(sizeof *b);
  assert_non_null(a);
  assert_non_null(b);
  run_one(pp, cfg, kind, 0, a);
  run_one(pp, cfg, kind, 1, b);
  print_message("%-34s %-4s %2d states, rc %d, %ld steps, %ld rows, stepped %s, substeps <= %d, "
                "h*lambda <= %.3g%s%s\n", what, hs_solver_method_key(cfg->method), a->tr.nx,
                a->rc, a->steps, a->tr.n, hs_solver_method_key(a->method), a->substeps_max,
                a->hlambda_max, a->rc ? ": " : "", a->rc ? a->msg : "");
  assert_int_equal(a->rc, b->rc);
  assert_string_equal(a->msg, b->msg);
  assert_int_equal(a->tr.n, b->tr.n);
  const int w = a->tr.nx + 3;
  for (long r = 0; r < a->tr.n; ++r)
    if (memcmp(a->tr.v + r * w, b->tr.v + r * w, sizeof(double) * (size_t)w) != 0)
      fail_msg("%s: row %ld (t = %.9g s) differs between the steady steps and the general "
               "path", what, r, a->tr.v[r * w]);
  assert_memory_equal(a->x, b->x, sizeof(double) * (size_t)a->tr.nx);
  assert_int_equal(a->steps, b->steps);
  assert_int_equal(a->subdivided, b->subdivided);
  assert_int_equal(a->retried, b->retried);
  assert_int_equal(a->substeps_max, b->substeps_max);
  assert_true(a->hlambda_max == b->hlambda_max);
  assert_int_equal(a->method, b->method);
  assert_int_equal(a->c.calls, b->c.calls);
  free(b->tr.v);
  free(b);
  return a;
}

static void done(outcome *o) {
  free(o->tr.v);
  free(o);
}

/* run_pair_method under cfg's method, then under Heun and RK4 (each has steady steps of
 * its own); returns the outcome under cfg's method. */
static outcome *run_pair(const char *what, const hs_plant_params *pp, const hs_sim_config *cfg,
                         ctl_kind kind) {
  static const hs_sim_method others[2] = {HS_METHOD_HEUN, HS_METHOD_RK4};
  for (int i = 0; i < 2; ++i) {
    if (others[i] == cfg->method) continue;
    hs_sim_config c = *cfg;
    c.method = others[i];
    done(run_pair_method(what, pp, &c, kind));
  }
  return run_pair_method(what, pp, cfg, kind);
}

static void config(hs_sim_config *c, double duration) {
  hs_sim_config_default(c);
  c->dt = 1e-5;
  c->duration = duration;
  c->method = HS_METHOD_AB3;
  c->output_every = 1;
}

static hs_plant_params preset_plant(const char *name) {
  hs_experiment_params ep;
  assert_int_equal(hs_experiment_preset(name, &ep), HS_OK);
  return ep.plant;
}

/* ------------------------------------------------------------------------ tests */

/* Joint 1 into its upper stop and out again (the events: AB3 restarts past each), with
 * every step observed; then sampled every 10th step with rows every 7th; then with
 * substeps: auto. The stop (1e6 N m/rad, 2e3 N m s/rad) suits AB3 at 10 us. */
static void test_stop_entry_and_release(void **state) {
  (void)state;
  const hs_plant_params pp = preset_plant("rig-p2");
  hs_sim_config c;
  config(&c, 0.2);
  outcome *o = run_pair("rig, stop, every step", &pp, &c, CTL_STOP);
  assert_int_equal(o->rc, HS_OK);
  assert_true(o->c.theta_max > pp.actuator[0].angle_max); /* the stop engaged */
  assert_true(o->x[0] < pp.actuator[0].angle_max);        /* and let go */
  done(o);
  c.control_every = 10;
  c.output_every = 7;
  o = run_pair("rig, stop, sampled 1/10, rows 1/7", &pp, &c, CTL_STOP);
  assert_int_equal(o->rc, HS_OK);
  assert_true(o->c.theta_max > pp.actuator[0].angle_max);
  done(o);
  /* a stop too stiff for the step (1e10 N m/rad): substeps: auto takes the steps in the
   * stop in substeps, after the substep that entered it is taken again */
  hs_plant_params stiff = pp;
  stiff.actuator[0].stop_stiffness = 1e10;
  c.control_every = c.output_every = 1;
  c.substeps_auto = 1;
  o = run_pair("rig, stiff stop, substeps: auto", &stiff, &c, CTL_STOP);
  assert_int_equal(o->rc, HS_OK);
  assert_true(o->subdivided > 0);
  assert_true(o->retried > 0);
  done(o);
}

/* Commands beyond the valve's saturation half the time, on each built-in plant size. */
static void test_saturation_every_plant(void **state) {
  (void)state;
  const char *names[] = {"rig-p2", "arm-step", "line-conventional"};
  for (int i = 0; i < 3; ++i) {
    const hs_plant_params pp = preset_plant(names[i]);
    hs_sim_config c;
    config(&c, 0.05);
    char what[64];
    snprintf(what, sizeof what, "%s, saturating", names[i]);
    outcome *o = run_pair(what, &pp, &c, CTL_SATURATE);
    assert_int_equal(o->rc, HS_OK);
    assert_true(o->c.u_max > 1.5 * o->c.cmax);
    assert_int_equal(o->method, HS_METHOD_AB3);
    done(o);
  }
  /* the rig with a power unit (8 states) */
  hs_plant_params pp = preset_plant("rig-p2");
  pp.power_unit.enabled = 1;
  hs_sim_config c;
  config(&c, 0.05);
  outcome *o = run_pair("rig + power unit, saturating", &pp, &c, CTL_SATURATE);
  assert_int_equal(o->rc, HS_OK);
  assert_int_equal(o->tr.nx, 8);
  done(o);
}

/* A payload changed by the controller (the history restarts), and a valve with a
 * rate-limited pilot (its command does not enter additively: the history restarts at
 * every new command). */
static void test_payload_and_restarts(void **state) {
  (void)state;
  hs_plant_params pp = preset_plant("arm-step");
  hs_sim_config c;
  config(&c, 0.05);
  outcome *o = run_pair("arm, payload changed", &pp, &c, CTL_PAYLOAD);
  assert_int_equal(o->rc, HS_OK);
  assert_true(o->c.payload_set);
  done(o);
  pp = preset_plant("rig-p2");
  pp.valve[0].coil_mode = HS_COIL_CURRENT; /* an ideal current amplifier: no coil state */
  pp.valve[0].amp_time_constant = 0.0;
  pp.valve[0].spool_rate_limit = 50.0;
  c.control_every = 5;
  o = run_pair("rig, rate-limited pilot, 1/5", &pp, &c, CTL_SATURATE);
  assert_int_equal(o->rc, HS_OK);
  done(o);
}

/* A controller that fails at its 300th call: the same code at the same step. */
static void test_controller_failure(void **state) {
  (void)state;
  const hs_plant_params pp = preset_plant("rig-p2");
  hs_sim_config c;
  config(&c, 0.05);
  outcome *o = run_pair("rig, controller fails", &pp, &c, CTL_FAIL);
  assert_int_equal(o->rc, 7);
  assert_int_equal(o->steps, 299);
  done(o);
}

/* The watch: a coil made stiff (R/L = 12,000 1/s; h |lambda| = 0.12 at 10 us, then at
 * 0.1 ms 1.2, beyond AB3's 6/11) under the running estimate alone (no start scan):
 * explicit AB3 stops with the watch's message, auto goes on with Heun. */
static void test_watch_and_auto(void **state) {
  (void)state;
  hs_plant_params pp = preset_plant("rig-p2");
  pp.valve[0].coil_inductance = pp.valve[0].coil_resistance / 12000.0;
  hs_sim_config c;
  config(&c, 0.03);
  c.dt = 1e-4;
  c.step_check = 2;
  outcome *o = run_pair("rig, stiff coil, ab3", &pp, &c, CTL_SATURATE);
  assert_int_equal(o->rc, HS_EDIVERGED);
  done(o);
  c.method = HS_METHOD_AUTO;
  o = run_pair("rig, stiff coil, auto", &pp, &c, CTL_SATURATE);
  assert_int_equal(o->rc, HS_OK);
  assert_int_equal(o->method, HS_METHOD_HEUN);
  done(o);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_stop_entry_and_release),
      cmocka_unit_test(test_saturation_every_plant),
      cmocka_unit_test(test_payload_and_restarts),
      cmocka_unit_test(test_controller_failure),
      cmocka_unit_test(test_watch_and_auto),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
