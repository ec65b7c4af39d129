/* Linearisation of the plant and of the closed joint loops; modes, RK4 step bound and
 * frequency responses (linearize.h). */
#include "hscara/linearize.h"
#include "hscara/handles.h"
#include "lapacke_lazy.h"
#include "system.h"

#include <complex.h>
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ------------------------------------------------------------------ allocation */

static hs_linear *linear_alloc(int nx, int nu, int ny, hs_error *err) {
  hs_linear *l = calloc(1, sizeof *l);
  if (!l) goto fail;
  l->nx = nx;
  l->nu = nu;
  l->ny = ny;
  l->broken = -1;
  const size_t sx = (size_t)nx, su = (size_t)nu, sy = (size_t)ny;
  l->x0 = calloc(sx, sizeof(double));
  l->u0 = calloc(su, sizeof(double));
  l->A = calloc(sx * sx, sizeof(double));
  l->B = calloc(sx * su, sizeof(double));
  l->C = calloc(sy * sx, sizeof(double));
  l->D = calloc(sy * su, sizeof(double));
  l->states = calloc(sx, sizeof *l->states);
  l->inputs = calloc(su, sizeof *l->inputs);
  l->outputs = calloc(sy, sizeof *l->outputs);
  if (l->x0 && l->u0 && l->A && l->B && l->C && l->D && l->states && l->inputs && l->outputs)
    return l;
fail:
  hs_linear_free(&l);
  hs_error_set(err, HS_ENOMEM, "linearize: cannot allocate a %d-state model", nx);
  return NULL;
}

void hs_linear_free(hs_linear **l) {
  if (!l || !*l) return;
  hs_linear *p = *l;
  free(p->x0);
  free(p->u0);
  free(p->A);
  free(p->B);
  free(p->C);
  free(p->D);
  free(p->states);
  free(p->inputs);
  free(p->outputs);
  free(p);
  *l = NULL;
}

static void set_info(hs_state_info *s, const char *name, const char *unit) {
  snprintf(s->name, sizeof s->name, "%s", name);
  s->unit = unit;
}

static int find_info(const hs_state_info *s, int n, const char *name) {
  if (!name) return -1;
  for (int i = 0; i < n; ++i)
    if (strcmp(s[i].name, name) == 0) return i;
  return -1;
}
int hs_linear_input_index(const hs_linear *l, const char *name) {
  return find_info(l->inputs, l->nu, name);
}
int hs_linear_output_index(const hs_linear *l, const char *name) {
  return find_info(l->outputs, l->ny, name);
}
int hs_linear_state_index(const hs_linear *l, const char *name) {
  return find_info(l->states, l->nx, name);
}

/* ------------------------------------------------------------------ plant */

/* Plant outputs: theta1, theta2, spool1, spool2 (and phi): the selected states. */
static int plant_outputs(const hs_model *m, int *idx) {
  static const char *const names[] = {"theta1", "theta2", "spool1", "spool2", "phi"};
  int ny = 0;
  for (int k = 0; k < 5; ++k) {
    int i = hs_model_state_index(m, names[k]);
    if (i >= 0) idx[ny++] = i;
  }
  return ny;
}

/* Central-difference A (n x n) and B (n x 2) of hs_plant_deriv at (x, u), into
 * caller-sized row-major arrays with leading dimensions lda, ldb. */
static int plant_jacobians(const hs_model *m, double t, const double *x, const double u[2],
                           double *A, int lda, double *B, int ldb, hs_error *err) {
  const int n = m->nx;
  double *xp = malloc(3 * (size_t)n * sizeof *xp);
  if (!xp) return hs_error_set(err, HS_ENOMEM, "linearize: cannot allocate %d states", n);
  double *fp = xp + n, *fm = fp + n;
  const double rel = cbrt(DBL_EPSILON);
  memcpy(xp, x, (size_t)n * sizeof *xp);
  for (int j = 0; j < n; ++j) {
    const double nominal = hs_model_state_scale(m, j);
    double s = fabs(x[j]) > nominal ? fabs(x[j]) : nominal;
    double h = rel * s;
    xp[j] = x[j] + h;
    hs_plant_deriv(m, t, xp, u, fp, NULL);
    xp[j] = x[j] - h;
    hs_plant_deriv(m, t, xp, u, fm, NULL);
    xp[j] = x[j];
    for (int i = 0; i < n; ++i) A[i * lda + j] = (fp[i] - fm[i]) / (2.0 * h);
  }
  for (int k = 0; k < 2; ++k) {
    double h = rel * (fabs(u[k]) > m->valve[k].command_max ? fabs(u[k]) : m->valve[k].command_max);
    double up[2] = {u[0], u[1]}, um[2] = {u[0], u[1]};
    up[k] += h;
    um[k] -= h;
    hs_plant_deriv(m, t, x, up, fp, NULL);
    hs_plant_deriv(m, t, x, um, fm, NULL);
    for (int i = 0; i < n; ++i) B[i * ldb + k] = (fp[i] - fm[i]) / (2.0 * h);
  }
  int bad = -1;
  for (int i = 0; i < n * lda && bad < 0; ++i)
    if (!isfinite(A[i])) bad = i;
  free(xp);
  if (bad >= 0)
    return hs_error_set(err, HS_EDIVERGED,
                        "linearize: the derivative is not finite near the operating point "
                        "(d %s'/d %s)",
                        m->states[bad / lda].name, m->states[bad % lda].name);
  return HS_OK;
}

static int check_point(const hs_model *m, const double *x, const double u[2], hs_error *err) {
  int bad = hs_state_check(m, x);
  if (bad >= 0)
    return hs_error_set(err, HS_EINVAL, "linearize: operating point %s = %g %s is not valid",
                        m->states[bad].name, x[bad], m->states[bad].unit);
  if (!u || !isfinite(u[0]) || !isfinite(u[1]))
    return hs_error_set(err, HS_EINVAL, "linearize: the valve commands are not finite");
  return HS_OK;
}

int hs_linearize_plant(const hs_model *m, double t, const double *x, const double u[2],
                       hs_linear **out, hs_error *err) {
  *out = NULL;
  if (m->nu > 2)
    return hs_error_set(err, HS_EINVAL, "%s: a model with an end-effector force input (hs_model.nu "
                        "= 4) runs under hs_sim_run (RK4 or Heun) only", "linearize");
  int rc = check_point(m, x, u, err);
  if (rc) return rc;
  int yidx[5];
  const int n = m->nx, ny = plant_outputs(m, yidx);
  hs_linear *l = linear_alloc(n, 2, ny, err);
  if (!l) return HS_ENOMEM;
  l->kind = HS_LINEAR_PLANT;
  l->n_plant = n;
  l->t = t;
  memcpy(l->x0, x, (size_t)n * sizeof *x);
  l->u0[0] = u[0];
  l->u0[1] = u[1];
  if ((rc = plant_jacobians(m, t, x, u, l->A, n, l->B, 2, err))) {
    hs_linear_free(&l);
    return rc;
  }
  memcpy(l->states, m->states, (size_t)n * sizeof *l->states);
  const char *cu = m->valve[0].p.coil_mode == HS_COIL_CURRENT ? "A" : "V";
  set_info(&l->inputs[0], "u1", cu);
  set_info(&l->inputs[1], "u2", m->valve[1].p.coil_mode == HS_COIL_CURRENT ? "A" : "V");
  for (int k = 0; k < ny; ++k) {
    l->outputs[k] = m->states[yidx[k]];
    l->C[k * n + yidx[k]] = 1.0;
  }
  *out = l;
  return HS_OK;
}

/* ------------------------------------------------------------------ closed loop */

/* The loop's linearisation (linearize.h): a map of the sampled loop over one controller
 * period, or the continuous closed loop's derivative, differenced about the operating
 * point (t, x, the loop's memory). */
typedef struct lin_loop {
  hs_loop *L;
  const hs_model *m;
  double t;                 /* s, the operating point's time */
  int nx, nc, n;            /* plant states, controller states, n = nx + nc */
  int nr;                   /* 2 reference offsets, or 1 broken-loop command */
  int broken;               /* -1: closed, 0/1: the valve input broken */
  int cont;                 /* continuous evaluation */
  hs_state_ref *refs;       /* nc controller states (sampled) */
  void *mem0;               /* the loop's memory at the operating point */
  double *x0;               /* nx (+ continuous controller states) */
  hs_sim sim;
  int have_sim;
  hs_sim_config cfg;
  double w;                 /* broken: the command applied to the broken input */
  double dr0[2];            /* rad, the loop's reference offset at the operating point */
  double u_sample[2];       /* the commands the controller computed at the sample */
} lin_loop;

static int lin_controller(void *ctx, double t, const double *x, double u[2]) {
  lin_loop *ll = ctx;
  int rc = hs_loop_sample(ll->L, t, x, u);
  ll->u_sample[0] = u[0];
  ll->u_sample[1] = u[1];
  if (ll->broken >= 0) u[ll->broken] = ll->w;
  return rc;
}

/* One evaluation at z = (x, controller states) and input v (offsets or w): the state one
 * period later (sampled) or z' (continuous) into zout, the commands into uout. */
static int lin_eval(lin_loop *ll, const double *z, const double *v, double *zout,
                    double uout[2], hs_error *err) {
  const hs_model *m = ll->m;
  hs_loop_mem_restore(ll->L, ll->mem0);
  double dr[2] = {ll->dr0[0], ll->dr0[1]};
  if (ll->broken < 0) {
    dr[0] += v[0];
    dr[1] += v[1];
  } else {
    ll->w = v[0];
  }
  hs_loop_set_reference_offset(ll->L, dr);
  if (ll->cont) {
    const hs_continuous *c = hs_loop_continuous(ll->L);
    double u[2];
    int rc = c->fn(c->ctx, ll->t, z, z + ll->nx, u, zout + ll->nx);
    if (rc) return hs_error_set(err, HS_ESOLVER, "linearize: the controller failed (%d)", rc);
    uout[0] = u[0];
    uout[1] = u[1];
    if (ll->broken >= 0) u[ll->broken] = ll->w;
    return hs_plant_deriv(m, ll->t, z, u, zout, NULL);
  }
  for (int j = 0; j < ll->nc; ++j) *ll->refs[j].value = z[ll->nx + j];
  memcpy(zout, z, sizeof(double) * (size_t)ll->nx);
  int rc = hs_sim_run(&ll->sim, &ll->cfg, zout, NULL, lin_controller, ll, NULL, NULL, err);
  if (rc) return rc;
  for (int j = 0; j < ll->nc; ++j) zout[ll->nx + j] = *ll->refs[j].value;
  uout[0] = ll->u_sample[0];
  uout[1] = ll->u_sample[1];
  return HS_OK;
}

static double lin_scale(const lin_loop *ll, int j) {
  if (j < ll->nx) return hs_model_state_scale(ll->m, j);
  if (ll->cont) return hs_loop_continuous(ll->L)->states[j - ll->nx].scale;
  return ll->refs[j - ll->nx].info.scale;
}

static void lin_free(lin_loop *ll) {
  if (ll->have_sim) hs_sim_free(&ll->sim);
  free(ll->refs);
  free(ll->mem0);
  free(ll->x0);
}

int hs_linearize_loop(hs_loop *L, double t, const double *x, int broken, hs_linear **out,
                      hs_error *err) {
  *out = NULL;
  const hs_model *m = hs_loop_model(L);
  const hs_experiment_params *p = hs_loop_params(L);
  const double u_chk[2] = {0.0, 0.0};
  int rc = check_point(m, x, u_chk, err);
  if (rc) return rc;
  if (broken < -1 || broken > 1)
    return hs_error_set(err, HS_EINVAL, "linearize: valve input %d: must be 1 or 2", broken + 1);
  if (hs_loop_get_inputs(L) == HS_LOOP_VALVES || p->control.mode == HS_SETPOINT_OPEN_LOOP)
    return hs_error_set(err, HS_EINVAL, "linearize --closed-loop: control.mode = open_loop has "
                        "no controller to close the loop with");
  if (p->control.mode == HS_SETPOINT_COMPENSATED && hs_loop_camera_sampled(L))
    return hs_error_set(err, HS_EINVAL, "linearize --closed-loop: the set-point modification "
                        "reads a camera with a frame rate, latency or noise (sense.camera.*), "
                        "which a linearisation at the controller's period holds: set them to 0 "
                        "to linearise the camera's path");
  lin_loop ll;
  memset(&ll, 0, sizeof ll);
  ll.L = L;
  ll.m = m;
  ll.t = t;
  ll.broken = broken;
  ll.cont = hs_loop_continuous(L) != NULL;
  ll.nx = m->nx;
  ll.nr = broken < 0 ? 2 : 1;
  hs_loop_get_reference_offset(L, ll.dr0);
  const size_t memsz = hs_loop_mem_size(L);
  ll.mem0 = malloc(memsz);
  if (!ll.mem0) return hs_error_set(err, HS_ENOMEM, "linearize: cannot allocate");
  hs_loop_mem_save(L, ll.mem0);
  hs_loop_hold_slow_sources(L, 1);
  if (ll.cont) {
    ll.nc = hs_loop_nc(L);
  } else {
    ll.nc = hs_loop_states(L, NULL, 0);
    ll.refs = calloc((size_t)(ll.nc > 0 ? ll.nc : 1), sizeof *ll.refs);
    if (!ll.refs) {
      rc = hs_error_set(err, HS_ENOMEM, "linearize: cannot allocate");
      goto done;
    }
    hs_loop_states(L, ll.refs, ll.nc);
    if ((rc = hs_sim_create(&ll.sim, m, err))) goto done;
    ll.have_sim = 1;
    hs_sim_config_default(&ll.cfg);
    ll.cfg.dt = p->solver.dt;
    ll.cfg.control_every = hs_loop_steps_per_sample(L);
    ll.cfg.duration = (double)ll.cfg.control_every * p->solver.dt;
    ll.cfg.output_every = ll.cfg.control_every;
    /* the one-period map of a one-step method: Heun for heun and auto (auto's AB3 is
     * within 2.8e-6 mm of RK4, its Heun is Heun), RK4 for rk4 and ab3 */
    ll.cfg.method = p->solver.method == HS_METHOD_HEUN || p->solver.method == HS_METHOD_AUTO
                        ? HS_METHOD_HEUN
                        : HS_METHOD_RK4;
    ll.cfg.step_check = 0;
    ll.cfg.t0 = t;
  }
  ll.n = ll.nx + ll.nc;
  const int n = ll.n, nr = ll.nr;
  int yidx[5];
  const int nyp = plant_outputs(m, yidx);
  const int ny = broken < 0 ? nyp + 2 : 1;
  hs_linear *l = linear_alloc(n, nr, ny, err);
  if (!l) {
    rc = HS_ENOMEM;
    goto done;
  }
  l->kind = HS_LINEAR_CLOSED_LOOP;
  l->n_plant = ll.nx;
  l->t = t;
  l->ts = ll.cont ? 0.0 : hs_loop_sample_period(L);
  l->broken = broken;
  double *z0 = l->x0;
  memcpy(z0, x, sizeof(double) * (size_t)(ll.cont ? n : ll.nx));
  for (int j = 0; !ll.cont && j < ll.nc; ++j) z0[ll.nx + j] = *ll.refs[j].value;
  const char *cu[2] = {m->valve[0].p.coil_mode == HS_COIL_CURRENT ? "A" : "V",
                       m->valve[1].p.coil_mode == HS_COIL_CURRENT ? "A" : "V"};
  /* the operating point's input: no offset, or the command the controller holds there */
  double v0[2] = {0.0, 0.0}, u0[2];
  double *zc = malloc(sizeof(double) * (size_t)(4 * n + 8));
  if (!zc) {
    hs_linear_free(&l);
    rc = hs_error_set(err, HS_ENOMEM, "linearize: cannot allocate");
    goto done;
  }
  double *zp = zc + n, *fp = zp + n, *fm = fp + n;
  ll.broken = -1;
  if ((rc = lin_eval(&ll, z0, v0, fp, u0, err))) goto fail;
  ll.broken = broken;
  if (broken >= 0) v0[0] = u0[broken];
  memcpy(l->u0, v0, sizeof(double) * (size_t)nr);
  const double rel = cbrt(DBL_EPSILON);
  double up[2], um[2];
  for (int j = 0; j < n + nr; ++j) {
    double vp[2] = {v0[0], v0[1]}, vm[2] = {v0[0], v0[1]}, hj;
    memcpy(zp, z0, sizeof(double) * (size_t)n);
    memcpy(zc, z0, sizeof(double) * (size_t)n);
    if (j < n) {
      const double sc = lin_scale(&ll, j);
      hj = rel * (fabs(z0[j]) > sc ? fabs(z0[j]) : sc);
      zp[j] += hj;
      zc[j] -= hj;
    } else {
      const int k = j - n;
      const double sc = broken < 0 ? 1.0 : m->valve[broken].command_max;
      hj = rel * (fabs(v0[k]) > sc ? fabs(v0[k]) : sc);
      vp[k] += hj;
      vm[k] -= hj;
    }
    if ((rc = lin_eval(&ll, zp, vp, fp, up, err)) || (rc = lin_eval(&ll, zc, vm, fm, um, err)))
      goto fail;
    for (int i = 0; i < n; ++i) {
      const double d = (fp[i] - fm[i]) / (2.0 * hj);
      if (j < n) l->A[i * n + j] = d;
      else l->B[i * nr + (j - n)] = d;
    }
    /* the commands at the sample: C and D of the u outputs */
    for (int i = 0; i < 2; ++i) {
      const double d = (up[i] - um[i]) / (2.0 * hj);
      const int row = broken < 0 ? nyp + i : (i == broken ? 0 : -1);
      if (row < 0) continue;
      if (j < n) l->C[row * n + j] = d;
      else l->D[row * nr + (j - n)] = d;
    }
  }
  memcpy(l->states, m->states, (size_t)ll.nx * sizeof *l->states);
  char name[HS_STATE_NAME_LEN];
  if (ll.cont) {
    hs_loop_cont_state_names(L, l->states + ll.nx, ll.nc);
  } else {
    for (int j = 0; j < ll.nc; ++j) l->states[ll.nx + j] = ll.refs[j].info;
  }
  if (broken < 0) {
    for (int i = 0; i < 2; ++i) {
      snprintf(name, sizeof name, "theta%d_ref", i + 1);
      set_info(&l->inputs[i], name, "rad");
    }
    for (int k = 0; k < nyp; ++k) {
      l->outputs[k] = m->states[yidx[k]];
      l->C[k * n + yidx[k]] = 1.0;
    }
    for (int i = 0; i < 2; ++i) {
      snprintf(name, sizeof name, "u%d", i + 1);
      set_info(&l->outputs[nyp + i], name, cu[i]);
    }
  } else {
    snprintf(name, sizeof name, "u%d_in", broken + 1);
    set_info(&l->inputs[0], name, cu[broken]);
    snprintf(name, sizeof name, "u%d", broken + 1);
    set_info(&l->outputs[0], name, cu[broken]);
  }
  free(zc);
  *out = l;
  goto done;
fail:
  free(zc);
  hs_linear_free(&l);
done:
  hs_loop_mem_restore(L, ll.mem0);
  hs_loop_hold_slow_sources(L, 0);
  lin_free(&ll);
  return rc;
}

/* ------------------------------------------------------------------ from a scenario */

/* The scenario's loop at its operating point: at = 0 the rest state the run starts
 * from; else the state its run reaches at `at` (rounded to a controller sample), with the
 * controllers' memories of the samples before. *x is the loop's (nx, + nc under
 * continuous evaluation), *t the time. */
static int loop_at(const hs_experiment_params *p, double at, hs_loop **Lout, double **xout,
                   double *t, hs_error *err) {
  *Lout = NULL;
  *xout = NULL;
  hs_experiment *e = NULL;
  hs_experiment_params q = *p;
  /* the experiment's checks of the solver keys; its own loop is not used */
  int rc = hs_experiment_create_checked(&q, 0, &e, err);
  hs_experiment_free(&e);
  if (rc) return rc;
  hs_loop *L = NULL;
  if ((rc = hs_loop_create(&q, HS_LOOP_SCENARIO, &L, err))) return rc;
  const hs_model *m = hs_loop_model(L);
  const int ny = m->nx + hs_loop_nc(L);
  double *x = calloc((size_t)ny, sizeof *x);
  if (!x) {
    hs_loop_free(&L);
    return hs_error_set(err, HS_ENOMEM, "linearize: cannot allocate");
  }
  hs_loop_initial_state(L, x);
  *t = 0.0;
  const int every = hs_loop_steps_per_sample(L);
  const double h = (double)every * q.solver.dt;
  const long samples = (long)floor(at / h + 0.5);
  if (samples > 0) {
    hs_sim sim;
    if ((rc = hs_sim_create(&sim, m, err))) goto fail;
    const hs_continuous *c = hs_loop_continuous(L);
    if (c && (rc = hs_sim_set_continuous(&sim, c, err))) {
      hs_sim_free(&sim);
      goto fail;
    }
    hs_sim_config cfg;
    hs_sim_config_default(&cfg);
    cfg.dt = q.solver.dt;
    cfg.duration = (double)samples * h;
    cfg.control_every = every;
    cfg.output_every = every;
    cfg.method = q.solver.method == HS_METHOD_HEUN || q.solver.method == HS_METHOD_AUTO
                     ? HS_METHOD_HEUN
                     : HS_METHOD_RK4;
    cfg.substeps_auto = q.solver.substeps_auto;
    const double u0[2] = {0.0, 0.0};
    const int sampler = !c || hs_loop_needs_sampler(L);
    rc = hs_sim_run(&sim, &cfg, x, u0, sampler ? hs_loop_sample : NULL, L, NULL, NULL, err);
    hs_sim_free(&sim);
    if (rc) goto fail;
    *t = (double)samples * h;
  }
  *Lout = L;
  *xout = x;
  return HS_OK;
fail:
  free(x);
  hs_loop_free(&L);
  return rc;
}

int hs_linearize_experiment(const hs_experiment_params *p, double at, int closed_loop,
                            hs_linear **out, hs_error *err) {
  *out = NULL;
  if (!(at >= 0.0 && isfinite(at)))
    return hs_error_set(err, HS_EINVAL, "linearize: --at %g s: must be >= 0", at);
  if (closed_loop) {
    hs_loop *L = NULL;
    double *x = NULL, t = 0.0;
    int rc = loop_at(p, at, &L, &x, &t, err);
    if (!rc && t == 0.0) {
      /* about the initial state: the plant at rest with the references at its angles (a
       * step of the references at t = 0 is the input, not the operating point) */
      double th0[2], dr[2];
      hs_traj_point tp;
      hs_loop_initial_angles(L, th0);
      if (hs_traj_eval(hs_loop_traj(L), 0.0, &tp) == HS_OK) {
        dr[0] = th0[0] - tp.theta[0];
        dr[1] = th0[1] - tp.theta[1];
        hs_loop_set_reference_offset(L, dr);
      }
      /* and the controllers primed at rest, as after samples there: a first sample takes
       * no derivative of the measurement (control.h), so the map from the reset memory
       * would not be the loop's */
      double u[2];
      hs_loop_sample(L, 0.0, x, u);
    }
    if (!rc) rc = hs_linearize_loop(L, t, x, closed_loop >= 2 ? closed_loop - 2 : -1, out, err);
    free(x);
    hs_loop_free(&L);
    return rc;
  }
  hs_experiment_params q = *p;
  if (at > 0.0) q.solver.duration = at;
  hs_experiment *e = NULL;
  int rc = hs_experiment_create(&q, &e, err);
  if (rc) return rc;
  double u[2] = {0.0, 0.0}, t = 0.0;
  const hs_model *m = hs_experiment_model(e);
  const double *x = hs_experiment_state(e); /* the initial state until a run */
  if (at > 0.0) {
    if ((rc = hs_experiment_run(e, err))) {
      hs_experiment_free(&e);
      return rc;
    }
    const hs_record *r = hs_experiment_record(e);
    const double *last = r->data + (r->nrow - 1) * r->ncol;
    t = last[HS_REC_T];
    u[0] = last[HS_REC_U1];
    u[1] = last[HS_REC_U2];
    x = hs_experiment_state(e);
  }
  rc = hs_linearize_plant(m, t, x, u, out, err);
  hs_experiment_free(&e);
  return rc;
}

/* ------------------------------------------------------------------ modes */

/* Named groups of states (linearize.h). */
enum { G_COLUMN, G_CHAMBER, G_JOINT, G_SPOOL, G_COIL, G_CONTROL, G_OTHER };

static int state_group(const char *name, int *which) {
  size_t n = strlen(name);
  *which = n > 0 && name[n - 1] == '2' ? 2 : 1;
  if (strcmp(name, "phi") == 0 || strcmp(name, "dphi") == 0 || strncmp(name, "col_", 4) == 0)
    return G_COLUMN;
  if (strncmp(name, "pa", 2) == 0 || strncmp(name, "pb", 2) == 0 ||
      strncmp(name, "omega", 5) == 0)
    return G_CHAMBER;
  if (strncmp(name, "theta", 5) == 0) return G_JOINT;
  if (strncmp(name, "spool", 5) == 0) return G_SPOOL;
  if (strncmp(name, "coil", 4) == 0) return G_COIL;
  if (strncmp(name, "pid", 3) == 0) {
    *which = name[3] == '2' ? 2 : 1;
    return G_CONTROL;
  }
  if (strncmp(name, "lqg_", 4) == 0 || strncmp(name, "est_", 4) == 0 ||
      strcmp(name, "twist_filter") == 0) {
    *which = 1;
    return G_CONTROL;
  }
  return G_OTHER;
}

/* A real mode of actuator i's chambers that moves both pressures the same way is their
 * mean pressure (the load pressure pa - pb, which drives the joint, moves them apart). */
static int same_sign_chambers(const hs_linear *l, const double *vr, int n, int j, int i) {
  char a[8], b[8];
  snprintf(a, sizeof a, "pa%d", i);
  snprintf(b, sizeof b, "pb%d", i);
  int ia = hs_linear_state_index(l, a), ib = hs_linear_state_index(l, b);
  return ia >= 0 && ib >= 0 && vr[ia * n + j] * vr[ib * n + j] > 0.0;
}

static int cmp_modes(const void *a, const void *b) {
  const hs_mode *x = a, *y = b;
  if (x->freq != y->freq) return x->freq < y->freq ? -1 : 1;
  return x->re < y->re ? -1 : (x->re > y->re);
}

int hs_linear_modes(const hs_linear *l, hs_mode *modes, int *nmodes, hs_error *err) {
  if (!hs_lapacke_load(err)) return HS_EIO;
  const int n = l->nx;
  const size_t nn = (size_t)n * (size_t)n;
  double *a = malloc((3 * nn + 2 * (size_t)n) * sizeof *a);
  if (!a) return hs_error_set(err, HS_ENOMEM, "linearize: cannot allocate the eigenproblem");
  double *vl = a + nn, *vr = vl + nn, *wr = vr + nn, *wi = wr + n;
  memcpy(a, l->A, nn * sizeof *a);
  lapack_int info = LAPACKE_dgeev(LAPACK_ROW_MAJOR, 'V', 'V', n, a, n, wr, wi, vl, n, vr, n);
  if (info != 0) {
    free(a);
    return hs_error_set(err, HS_ESOLVER, "linearize: LAPACK dgeev failed (info %d)", (int)info);
  }
  if (l->ts > 0.0) {
    /* a map over one sample period: multiplier mu = exp(lambda ts), lambda = log(mu) / ts
     * on the principal branch (|Im lambda| <= pi / ts: a mode beyond the Nyquist
     * frequency appears at its alias); |mu| <= 1e-9, at the differences' noise (a pure
     * delay of one sample: mu = 0), is a mode that is gone after one sample: -inf */
    for (int j = 0; j < n; ++j) {
      const double complex mu = wr[j] + I * wi[j];
      if (cabs(mu) <= 1e-9) {
        wr[j] = -INFINITY;
        wi[j] = 0.0;
        continue;
      }
      const double complex lam = clog(mu) / l->ts;
      wr[j] = creal(lam);
      /* a real negative multiplier (mu < 0) is an oscillation at the Nyquist frequency */
      wi[j] = wi[j] == 0.0 ? (creal(mu) < 0.0 ? HS_PI / l->ts : 0.0) : cimag(lam);
    }
  }
  /* eigenvalues within rounding of zero (the joints' positions, the chambers' mean
   * pressure at a closed valve) are zero: a speck of the differences' noise must not
   * turn an integrator into an "unstable" or "damped" mode */
  double lmax = 0.0;
  for (int j = 0; j < n; ++j)
    if (isfinite(wr[j]) && hypot(wr[j], wi[j]) > lmax) lmax = hypot(wr[j], wi[j]);
  for (int j = 0; j < n; ++j)
    if (hypot(wr[j], wi[j]) <= (l->ts > 0.0 ? 1e-9 / l->ts : 1e-12 * lmax)) wr[j] = 0.0;
  int k = 0;
  for (int j = 0; j < n; ++j) {
    /* a conjugate pair is columns j (real part) and j+1 (imaginary part) of vl and vr */
    /* a pair's vectors are columns j, j+1; a real multiplier at -1 is not a pair */
    const int pair = wi[j] != 0.0 && j + 1 < n && wi[j + 1] == -wi[j];
    if (wi[j] < 0.0 && j > 0 && wi[j - 1] == -wi[j]) continue; /* the second of a pair */
    hs_mode *md = &modes[k++];
    memset(md, 0, sizeof *md);
    md->re = wr[j];
    md->im = fabs(wi[j]);
    double mag = isfinite(md->re) ? hypot(md->re, md->im) : INFINITY;
    md->freq = mag / (2.0 * HS_PI);
    md->zeta = !isfinite(mag) ? 1.0 : mag > 0.0 ? -md->re / mag : NAN;
    double total = 0.0, best = -1.0, group[G_OTHER + 1][3];
    memset(group, 0, sizeof group);
    for (int s = 0; s < n; ++s) {
      double lr = vl[s * n + j], li = pair ? vl[s * n + j + 1] : 0.0;
      double rr = vr[s * n + j], ri = pair ? vr[s * n + j + 1] : 0.0;
      double ps = hypot(lr, li) * hypot(rr, ri); /* |conj(l_s) r_s| */
      total += ps;
      if (ps > best) {
        best = ps;
        md->dominant = s;
      }
      int which, g = state_group(l->states[s].name, &which);
      group[g][which] += ps;
    }
    int gbest = G_OTHER, wbest = 1;
    double gmax = -1.0;
    for (int g = 0; g <= G_OTHER; ++g)
      for (int w = 1; w <= 2; ++w)
        if (group[g][w] > gmax) {
          gmax = group[g][w];
          gbest = g;
          wbest = w;
        }
    md->participation = total > 0.0 ? best / total : 1.0;
    md->group_share = total > 0.0 ? gmax / total : 1.0;
    const int osc = md->im > 0.0;
    switch (gbest) {
    case G_COLUMN:
      snprintf(md->label, sizeof md->label, "column torsion%s", osc ? "" : " (overdamped)");
      break;
    case G_CHAMBER:
      /* the oil spring against the inertia moves the joint; the chambers' mean pressure
       * does not */
      if (!osc && same_sign_chambers(l, vr, n, j, wbest))
        snprintf(md->label, sizeof md->label, "chamber %d mean pressure", wbest);
      else
        snprintf(md->label, sizeof md->label, "chamber %d hydraulic%s", wbest,
                 osc ? "" : " (overdamped)");
      break;
    case G_JOINT: snprintf(md->label, sizeof md->label, "joint %d position", wbest); break;
    case G_SPOOL: snprintf(md->label, sizeof md->label, "spool %d", wbest); break;
    case G_COIL: snprintf(md->label, sizeof md->label, "coil %d", wbest); break;
    case G_CONTROL: snprintf(md->label, sizeof md->label, "controller %d", wbest); break;
    default: snprintf(md->label, sizeof md->label, "%s", l->states[md->dominant].name); break;
    }
  }
  free(a);
  qsort(modes, (size_t)k, sizeof *modes, cmp_modes);
  /* number the column's oscillatory modes from the slowest: "column torsion 1", ... */
  int col = 0;
  for (int j = 0; j < k; ++j)
    if (strcmp(modes[j].label, "column torsion") == 0)
      snprintf(modes[j].label, sizeof modes[j].label, "column torsion %d", ++col);
  *nmodes = k;
  return HS_OK;
}

/* ------------------------------------------------------------------ RK4 step bound */

static double rk4_amplification(double complex z) {
  return cabs(1.0 + z * (1.0 + z * (0.5 + z * (1.0 / 6.0 + z / 24.0))));
}

double hs_linear_rk4_max_step(const hs_mode *modes, int nmodes, int *limiting) {
  double hmin = INFINITY;
  if (limiting) *limiting = -1;
  for (int j = 0; j < nmodes; ++j) {
    const double mag = hypot(modes[j].re, modes[j].im);
    if (!(modes[j].re < 0.0) || mag == 0.0) continue;
    const double complex d = (modes[j].re + I * modes[j].im) / mag;
    /* the region along this ray is [0, r*]: scan to the first unstable radius, then
     * bisect (|R| <= 1 near 0 for Re(d) < 0; the region reaches no further than 2.79
     * on the real axis and 2.83 on the imaginary one) */
    double lo = 0.0, hi = 0.0;
    for (double r = 0.01; r <= 3.0; r += 0.01) {
      if (rk4_amplification(r * d) > 1.0) {
        hi = r;
        break;
      }
      lo = r;
    }
    if (hi == 0.0) continue; /* not reached: cannot happen for RK4's bounded region */
    for (int it = 0; it < 60; ++it) {
      double mid = 0.5 * (lo + hi);
      if (rk4_amplification(mid * d) > 1.0) hi = mid;
      else lo = mid;
    }
    double h = lo / mag;
    if (h < hmin) {
      hmin = h;
      if (limiting) *limiting = j;
    }
  }
  return hmin;
}

/* ------------------------------------------------------------------ frequency response */

int hs_linear_freq_response(const hs_linear *l, int input, int output, const double *f,
                            int nf, double *mag, double *phase_deg, hs_error *err) {
  if (input < 0 || input >= l->nu || output < 0 || output >= l->ny)
    return hs_error_set(err, HS_EINVAL, "linearize: no input %d / output %d", input, output);
  if (!hs_lapacke_load(err)) return HS_EIO;
  const int n = l->nx;
  const size_t nn = (size_t)n * (size_t)n;
  lapack_complex_double *m = malloc((nn + (size_t)n) * sizeof *m);
  lapack_int *ipiv = malloc((size_t)n * sizeof *ipiv);
  if (!m || !ipiv) {
    free(m);
    free(ipiv);
    return hs_error_set(err, HS_ENOMEM, "linearize: cannot allocate the frequency response");
  }
  lapack_complex_double *rhs = m + nn;
  double prev = 0.0;
  int rc = HS_OK;
  for (int k = 0; k < nf; ++k) {
    const double w = 2.0 * HS_PI * f[k];
    /* continuous: (j w I - A)^-1; a map over ts: (z I - A)^-1 at z = exp(j w ts) */
    const double complex s = l->ts > 0.0 ? cexp(I * w * l->ts) : I * w;
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < n; ++j) m[(size_t)i * n + j] = -l->A[(size_t)i * n + j];
      m[(size_t)i * n + i] += s;
      rhs[i] = l->B[(size_t)i * l->nu + input];
    }
    lapack_int info = LAPACKE_zgesv(LAPACK_ROW_MAJOR, n, 1, m, n, ipiv, rhs, 1);
    if (info != 0) {
      rc = hs_error_set(err, HS_ESOLVER,
                        "linearize: j w I - A is singular at f = %g Hz (a mode on the "
                        "imaginary axis: LAPACK zgesv info %d)",
                        f[k], (int)info);
      break;
    }
    double complex g = l->D[(size_t)output * l->nu + input];
    for (int j = 0; j < n; ++j) g += l->C[(size_t)output * n + j] * rhs[j];
    mag[k] = cabs(g);
    double ph = carg(g) * 180.0 / HS_PI;
    if (k > 0) {
      while (ph - prev > 180.0) ph -= 360.0;
      while (ph - prev <= -180.0) ph += 360.0;
    }
    phase_deg[k] = prev = ph;
  }
  free(m);
  free(ipiv);
  return rc;
}

/* ------------------------------------------------------------------ margins */

/* L at frequency f (Hz) of the broken loop l: L = -G (the controller's command for the
 * broken input against the command applied there; the loop closes with u_in = u). */
static int loop_gain(const hs_linear *l, double f, double complex *L, hs_error *err) {
  double mag, ph;
  int rc = hs_linear_freq_response(l, 0, 0, &f, 1, &mag, &ph, err);
  if (rc) return rc;
  *L = -mag * cexp(I * ph * HS_PI / 180.0);
  return HS_OK;
}

int hs_linear_margins(const hs_linear *l, double f_lo, double f_hi, hs_margins *mg,
                      hs_error *err) {
  memset(mg, 0, sizeof *mg);
  if (l->kind != HS_LINEAR_CLOSED_LOOP || l->broken < 0 || l->nu != 1 || l->ny != 1)
    return hs_error_set(err, HS_EINVAL, "margins: need the loop broken at a valve input "
                        "(hs_linearize_loop with broken = 0 or 1)");
  if (l->ts > 0.0) {
    const double nyq = 0.5 / l->ts;
    if (!(f_hi < nyq)) f_hi = nyq * (1.0 - 1e-9);
  }
  if (!(f_lo > 0.0 && f_hi > f_lo))
    return hs_error_set(err, HS_EINVAL, "margins: frequency range (%g, %g) Hz is empty", f_lo,
                        f_hi);
  mg->gain_margin_db = INFINITY;
  mg->phase_margin_deg = INFINITY;
  mg->gain_margin_freq = mg->phase_margin_freq = NAN;
  double smax = 0.0;
  enum { NG = 4000 };
  const double r = log(f_hi / f_lo) / (NG - 1);
  double complex Lp = 0.0;
  double fp = 0.0;
  for (int k = 0; k < NG; ++k) {
    const double f = f_lo * exp(r * k);
    double complex L;
    int rc = loop_gain(l, f, &L, err);
    if (rc) return rc;
    /* the disk margin: the largest |S - 1/2| (Seiler, Packard & Gahinet, IEEE Control
     * Systems 40(5), 2020: the symmetric disk, sigma = 0) */
    const double d = cabs(1.0 / (1.0 + L) - 0.5);
    if (d > smax) {
      smax = d;
      mg->disk_freq = f;
    }
    if (k > 0) {
      /* phase crossover: L crosses the negative real axis (Im L changes sign with Re L < 0) */
      if ((cimag(Lp) > 0.0) != (cimag(L) > 0.0) && creal(L) + creal(Lp) < 0.0) {
        double a = fp, b = f, fa = cimag(Lp);
        double complex Lm = L;
        for (int it = 0; it < 60; ++it) {
          const double c = sqrt(a * b);
          if ((rc = loop_gain(l, c, &Lm, err))) return rc;
          if ((cimag(Lm) > 0.0) == (fa > 0.0)) {
            a = c;
            fa = cimag(Lm);
          } else {
            b = c;
          }
        }
        if (creal(Lm) < 0.0) {
          const double gm = -20.0 * log10(cabs(Lm));
          if (fabs(gm) < fabs(mg->gain_margin_db)) {
            mg->gain_margin_db = gm;
            mg->gain_margin_freq = sqrt(a * b);
          }
        }
      }
      /* gain crossover: |L| crosses 1 */
      if ((cabs(Lp) > 1.0) != (cabs(L) > 1.0)) {
        double a = fp, b = f, ma = cabs(Lp);
        double complex Lm = L;
        for (int it = 0; it < 60; ++it) {
          const double c = sqrt(a * b);
          if ((rc = loop_gain(l, c, &Lm, err))) return rc;
          if ((cabs(Lm) > 1.0) == (ma > 1.0)) {
            a = c;
            ma = cabs(Lm);
          } else {
            b = c;
          }
        }
        double pm = 180.0 + carg(Lm) * 180.0 / HS_PI;
        if (pm > 180.0) pm -= 360.0;
        if (fabs(pm) < fabs(mg->phase_margin_deg)) {
          mg->phase_margin_deg = pm;
          mg->phase_margin_freq = sqrt(a * b);
        }
      }
    }
    Lp = L;
    fp = f;
  }
  mg->disk_alpha = smax > 0.0 ? 1.0 / smax : INFINITY;
  const double a = mg->disk_alpha;
  mg->disk_gain_db = a < 2.0 ? 20.0 * log10((2.0 + a) / (2.0 - a)) : INFINITY;
  mg->disk_phase_deg = 2.0 * atan(a / 2.0) * 180.0 / HS_PI;
  return HS_OK;
}

/* ------------------------------------------------------------------ design check */

/* The least stable mode of the scenario's sampled closed loop at rest: Re(lambda) (1/s)
 * into *re, its multiplier's modulus into *mu, its name and frequency; 0 if it was found,
 * -1 if the loop cannot be linearised there. */
static int least_stable(const hs_experiment_params *p, double *re, double *mu, hs_mode *worst) {
  hs_linear *l = NULL;
  hs_error e2 = {0};
  if (hs_linearize_experiment(p, 0.0, 1, &l, &e2) != HS_OK) return -1;
  hs_mode *md = malloc(sizeof *md * (size_t)l->nx);
  int nm = 0, found = -1;
  if (md && hs_linear_modes(l, md, &nm, &e2) == HS_OK) {
    int w = -1;
    for (int k = 0; k < nm; ++k)
      if (isfinite(md[k].re) && (w < 0 || md[k].re > md[w].re)) w = k;
    if (w >= 0) {
      *worst = md[w];
      *re = md[w].re;
      *mu = l->ts > 0.0 ? exp(md[w].re * l->ts) : NAN;
      found = 0;
    }
  }
  free(md);
  hs_linear_free(&l);
  return found;
}

int hs_sampled_loop_check(const hs_experiment_params *p, hs_error *err) {
  const double h = p->control.sample_period;
  if (!(h > 1e-4) || p->control.evaluation == HS_EVAL_CONTINUOUS ||
      p->control.mode == HS_SETPOINT_OPEN_LOOP)
    return HS_OK;
  double re, mu;
  hs_mode w;
  if (least_stable(p, &re, &mu, &w) || !(re * h > 1e-9)) return HS_OK;
  /* unstable at this period: refused when the same controller sampled at every step is
   * not (an unstable scheme, e.g. the set-point modification's twist mode, is the
   * scheme's and not the period's: it runs as it always has) */
  hs_experiment_params q = *p;
  q.control.sample_period = 0.0;
  q.control.delay = 0.0;
  double re0, mu0;
  hs_mode w0;
  if (least_stable(&q, &re0, &mu0, &w0) == 0 && re0 * q.solver.dt > 1e-9) return HS_OK;
  return hs_error_set(err, HS_EINVAL,
                      "control.sample_period_s = %g s: the controller designed at this period "
                      "leaves the sampled closed loop unstable at rest (mode '%s' at %.3g Hz, "
                      "multiplier |mu| = %.4f > 1; stable when sampled every step): see hscara "
                      "linearize --closed-loop for its modes and margins; use a shorter period "
                      "or a simpler scheme", h, w.label, w.freq, mu);
}
