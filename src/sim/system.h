/* Internal to src/sim: the ODE the adaptive integrators advance, y = (x, xc), with the
 * input either held (sampled control) or computed from y at every evaluation
 * (continuous control, sim.h hs_continuous). */
#ifndef HSCARA_SIM_SYSTEM_H
#define HSCARA_SIM_SYSTEM_H

#include <math.h>
#include <string.h>

#include "hscara/sim.h"

typedef struct hs_system {
  const hs_model *m;
  int nx, nc, n;          /* plant, controller and total states */
  hs_continuous cont;     /* fn NULL: sampled */
  double u[2];            /* held input (sampled) */
  int rhs_code;           /* last non-zero code of the derivative or the controller */
} hs_system;

static inline void hs_system_init(hs_system *s, const hs_model *m, const hs_continuous *c) {
  memset(s, 0, sizeof *s);
  s->m = m;
  s->nx = m->nx;
  if (c && c->fn) s->cont = *c;
  s->nc = s->cont.fn ? s->cont.nc : 0;
  s->n = s->nx + s->nc;
}

/* y' = f(t, y). 0 ok, > 0 recoverable (a trial state with a non-finite derivative),
 * < 0 fatal, as SUNDIALS expects; the same codes for DOPRI5. */
static inline int hs_system_rhs(void *ctx, double t, const double *y, double *ydot) {
  hs_system *s = ctx;
  double uc[2];
  const double *u = s->u;
  if (s->cont.fn) {
    int rc = s->cont.fn(s->cont.ctx, t, y, y + s->nx, uc, ydot + s->nx);
    if (rc) {
      s->rhs_code = rc;
      return rc < 0 ? rc : -rc;
    }
    u = uc;
  }
  int rc = hs_plant_deriv(s->m, t, y, u, ydot, NULL);
  if (rc) {
    s->rhs_code = rc;
    return rc;
  }
  for (int i = 0; i < s->n; ++i)
    if (!isfinite(ydot[i])) return 1;
  return 0;
}

/* Nominal magnitude of y_i (tolerance and difference scales): the plant's (modes.c), 1
 * for a controller state (command units or rad). */
static inline double hs_system_nominal(const hs_system *s, int i) {
  return i < s->nx ? hs_state_nominal(s->m, i) : 1.0;
}

#endif
