/* The run loop of the adaptive one-step integrators (adaptive.h). */
#include "adaptive.h"

#include <math.h>
#include <string.h>

int hs_onestep_run(hs_onestep *os, const hs_sim_config *cfg, double *x, const double u0[2],
                   hs_controller_fn controller, void *cctx, hs_observer_fn observer,
                   void *octx, hs_error *err) {
  const hs_model *m = os->model;
  const int n = os->n;
  hs_onestep_stats *st = os->stats;
  memset(st, 0, sizeof *st);
  st->h_min = INFINITY;
  int rc = hs_sim_check_start(m, cfg, x, err);
  if (rc) return rc;
  if (!(cfg->rtol >= 1e-12 && cfg->rtol <= 0.1))
    return hs_error_set(err, HS_EINVAL, "solver.rtol = %g: must be in [1e-12, 0.1]", cfg->rtol);
  if (!(isfinite(cfg->atol_scale) && cfg->atol_scale > 0.0))
    return hs_error_set(err, HS_EINVAL, "solver.atol_scale = %g: must be > 0", cfg->atol_scale);
  const double rtol = cfg->rtol;
  for (int i = 0; i < n; ++i) os->atol[i] = cfg->atol_scale * rtol * os->atol_nom[i];
  hs_system *sys = os->sys;
  sys->u[0] = u0 ? u0[0] : 0.0;
  sys->u[1] = u0 ? u0[1] : 0.0;
  sys->rhs_code = 0;
  memcpy(os->y, x, sizeof(double) * (size_t)n);
  const long nsteps = (long)ceil(cfg->duration / cfg->dt - 1e-9);
  const long ce = controller ? cfg->control_every : nsteps, oe = cfg->output_every;
  const double dt = cfg->dt, hmax = cfg->max_step > 0.0 ? cfg->max_step : INFINITY;
  double h = fmin(1e-6, hmax);
  long k_c = 0;
  double t = 0.0;
#define FAILED()                                                                              \
  hs_error_set(err, HS_ESOLVER, "derivative failed (code %d) at t = %.6g s",                  \
               sys->rhs_code ? sys->rhs_code : rc, t)
  for (;;) {
    /* at a controller sample (or the start / end): the sample, then the observer */
    if (controller && k_c % ce == 0 && k_c < nsteps) {
      double u_s[2] = {sys->u[0], sys->u[1]};
      if ((rc = controller(cctx, t, os->y, u_s))) return rc;
      if (!sys->cont.fn) {
        sys->u[0] = u_s[0];
        sys->u[1] = u_s[1];
      }
    }
    if (observer && (k_c % oe == 0 || k_c == nsteps)) {
      if ((rc = observer(octx, t, os->y, sys->u))) return rc;
    }
    if (k_c >= nsteps) break;
    long k_stop = controller ? (k_c / ce + 1) * ce : nsteps;
    if (k_stop > nsteps) k_stop = nsteps;
    const double t_stop = (double)k_stop * dt;
    long next_obs = observer ? (k_c / oe + 1) * oe : k_stop;
    /* the input (or a sampled sensor) may have changed: a fresh first stage */
    if ((rc = os->first(os->self, t))) return FAILED();
    int last = 0;
    while (!last) {
      if (h > hmax) h = hmax;
      const double h_full = h;
      /* end on the sample exactly; stretch a step that would leave a sliver */
      if (t + 1.01 * h >= t_stop) {
        h = t_stop - t;
        last = 1;
      }
      if (!(h > 1e-14 * fmax(1.0, t)))
        return hs_error_set(err, HS_ESOLVER, "%s: step size %g s too small at t = %.6g s",
                            os->name, h, t);
      double errn;
      rc = os->trial(os->self, t, h, rtol, &errn);
      if (rc < 0) return FAILED();
      if (rc > 0) errn = 1e10; /* a non-finite trial: reject and shrink */
      if (errn <= 1.0) {
        const double t0 = t;
        t = last ? t_stop : t + h;
        if ((rc = os->accept(os->self, t, h, last))) return FAILED();
        ++st->steps;
        if (h < st->h_min) st->h_min = h;
        if (h > st->h_max) st->h_max = h;
        st->t = t;
        int bad = hs_state_check_ranges(m, os->lo, os->hi, os->y);
        if (bad >= 0)
          return hs_error_set(err, HS_EDIVERGED,
                              "simulation diverged at t = %.6g s: state %s = %g %s (last good "
                              "value %g %s at t = %.6g s)",
                              t, m->states[bad].name, os->y[bad], m->states[bad].unit,
                              os->y_prev[bad], m->states[bad].unit, t0);
        /* observer times inside the step, from the dense output */
        while (observer && next_obs < k_stop && (double)next_obs * dt <= t) {
          const double to = (double)next_obs * dt;
          os->dense(os->self, (to - t0) / (t - t0), os->yint);
          if ((rc = observer(octx, to, os->yint, sys->u))) return rc;
          next_obs += oe;
        }
        h = os->next_h(os->self, h, h_full, errn, 1, last);
      } else {
        h = os->next_h(os->self, h, h_full, errn, 0, last);
        last = 0;
        ++st->rejected;
        if (st->rejected > 10000000L)
          return hs_error_set(err, HS_ESOLVER, "%s: too many rejected steps at t = %.6g s",
                              os->name, t);
      }
    }
    k_c = k_stop;
    t = (double)k_c * dt;
  }
#undef FAILED
  memcpy(x, os->y, sizeof(double) * (size_t)n);
  st->t = (double)nsteps * dt;
  return HS_OK;
}
