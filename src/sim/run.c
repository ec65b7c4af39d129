/* Sampled-data run loop: controller at its own rate, zero-order hold, RK4 plant. */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/sim.h"

void hs_sim_config_default(hs_sim_config *c) {
  c->dt = 1e-5;
  c->duration = 1.0;
  c->control_every = 1;
  c->output_every = 100;
}

int hs_sim_create(hs_sim *s, const hs_model *m, hs_error *err) {
  memset(s, 0, sizeof *s);
  s->model = m;
  int rc = hs_rk4_init(&s->rk, m->nx, err);
  if (rc) return rc;
  s->x_prev = calloc((size_t)m->nx, sizeof(double));
  if (!s->x_prev) {
    hs_rk4_free(&s->rk);
    return hs_error_set(err, HS_ENOMEM, "sim: cannot allocate %d states", m->nx);
  }
  return HS_OK;
}

void hs_sim_free(hs_sim *s) {
  if (!s) return;
  hs_rk4_free(&s->rk);
  free(s->x_prev);
  s->x_prev = NULL;
}

typedef struct plant_ctx {
  const hs_model *m;
  const double *u;
} plant_ctx;

static int plant_rhs(void *ctx, double t, const double *x, double *xdot) {
  const plant_ctx *c = ctx;
  return hs_plant_deriv(c->m, t, x, c->u, xdot, NULL);
}

int hs_state_check(const hs_model *m, const double *x) {
  /* bounds far outside anything physical: an absolute pressure of 10x supply, a joint
   * beyond 10 turns or faster than 1e4 rad/s means the integration has blown up */
  const double p_max = 10.0 * m->p_supply + 1e6;
  /* a double is NaN or Inf iff its exponent bits are all ones: an OR-reduction over the
   * bit patterns is one vectorisable pass in the common, all-finite case */
  const uint64_t exp_mask = 0x7ff0000000000000ull;
  uint64_t any = 0;
  for (int i = 0; i < m->nx; ++i) {
    uint64_t b;
    memcpy(&b, &x[i], sizeof b);
    any |= (uint64_t)((b & exp_mask) == exp_mask);
  }
  if (any)
    for (int i = 0; i < m->nx; ++i)
      if (!isfinite(x[i])) return i;
  for (int i = 0; i < 2; ++i) {
    if (fabs(x[m->off_pa[i]]) > p_max) return m->off_pa[i];
    if (fabs(x[m->off_pb[i]]) > p_max) return m->off_pb[i];
  }
  for (int i = 0; i < m->nq; ++i) {
    if (fabs(x[m->off_q + i]) > 20.0 * HS_PI) return m->off_q + i;
    if (fabs(x[m->off_qd + i]) > 1e4) return m->off_qd + i;
  }
  return -1;
}

int hs_sim_run(hs_sim *s, const hs_sim_config *cfg, double *x, const double u0[2],
               hs_controller_fn controller, void *cctx, hs_observer_fn observer, void *octx,
               hs_error *err) {
  const hs_model *m = s->model;
  if (!(cfg->dt > 0.0 && cfg->dt <= 1e-2))
    return hs_error_set(err, HS_EINVAL, "solver.dt_s = %g: must be in (0, 0.01]", cfg->dt);
  if (!(cfg->duration > 0.0))
    return hs_error_set(err, HS_EINVAL, "duration_s = %g: must be > 0", cfg->duration);
  if (cfg->control_every < 1)
    return hs_error_set(err, HS_EINVAL, "control_every = %d: must be >= 1", cfg->control_every);
  if (cfg->output_every < 1)
    return hs_error_set(err, HS_EINVAL, "output_every = %d: must be >= 1", cfg->output_every);
  int bad = hs_state_check(m, x);
  if (bad >= 0)
    return hs_error_set(err, HS_EINVAL, "initial state %s = %g %s is not valid",
                        m->states[bad].name, x[bad], m->states[bad].unit);
  s->u[0] = u0 ? u0[0] : 0.0;
  s->u[1] = u0 ? u0[1] : 0.0;
  plant_ctx pc = {m, s->u};
  const long nsteps = (long)ceil(cfg->duration / cfg->dt - 1e-9);
  const size_t xbytes = sizeof(double) * (size_t)m->nx;
  int rc;
  s->steps = 0;
  for (long k = 0; k < nsteps; ++k) {
    /* t from the step count, not by accumulation: no drift over 1e5+ steps */
    double t = (double)k * cfg->dt;
    if (controller && k % cfg->control_every == 0) {
      if ((rc = controller(cctx, t, x, s->u))) return rc;
    }
    if (observer && k % cfg->output_every == 0) {
      if ((rc = observer(octx, t, x, s->u))) return rc;
    }
    memcpy(s->x_prev, x, xbytes);
    rc = hs_rk4_step(&s->rk, plant_rhs, &pc, t, cfg->dt, x);
    s->steps = k + 1;
    if (rc < 0)
      return hs_error_set(err, HS_ESOLVER, "plant derivative failed (code %d) at t = %.6g s",
                          rc, t);
    bad = hs_state_check(m, x);
    if (bad >= 0) {
      return hs_error_set(err, HS_EDIVERGED,
                          "simulation diverged at t = %.6g s: state %s = %g %s (last good "
                          "value %g %s at t = %.6g s)",
                          t + cfg->dt, m->states[bad].name, x[bad], m->states[bad].unit,
                          s->x_prev[bad], m->states[bad].unit, t);
    }
  }
  /* the final state is always observed, also when the duration is not a whole number of
   * output intervals (the last interval is then shorter) */
  if (observer) {
    if ((rc = observer(octx, (double)nsteps * cfg->dt, x, s->u))) return rc;
  }
  return HS_OK;
}
