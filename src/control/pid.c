/* Independent joint PID of paper 001 eq. (16): filtered derivative, anti-windup,
 * saturation. See control.h for the discretisation. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "hscara/control.h"

void hs_pid_params_default(hs_pid_params *p) {
  memset(p, 0, sizeof *p);
  p->kp = 10.0; /* V/rad */
  p->ti = 0.0;
  p->td = 0.0;
  p->deriv_filter_n = 10.0;
  p->deriv_filter_time = 0.0;
  p->deriv_weight = 0.0;
  p->antiwindup = HS_AW_CONDITIONAL;
  p->tracking_time = 0.0;
  p->velocity_ff = 0.0;
}

int hs_pid_init(hs_pid *c, const hs_pid_params *p, double h, double u_max, const char *name,
                hs_error *err) {
#define REQ(cond, key, val, what)                                                             \
  if (!(cond)) return hs_error_set(err, HS_EINVAL, "%s." key " = %g: " what, name, (double)(val))
  REQ(isfinite(p->kp) && p->kp >= 0.0, "kp", p->kp, "must be finite and >= 0");
  REQ(isfinite(p->ti) && p->ti >= 0.0, "ti_s", p->ti, "must be >= 0 (0 = no integral)");
  REQ(isfinite(p->td) && p->td >= 0.0, "td_s", p->td, "must be >= 0 (0 = no derivative)");
  REQ(isfinite(p->deriv_filter_time) && p->deriv_filter_time >= 0.0, "deriv_filter_time_s",
      p->deriv_filter_time, "must be >= 0 (0 = Td/N)");
  REQ(p->td == 0.0 || p->deriv_filter_time > 0.0 || p->deriv_filter_n > 0.0, "deriv_filter_n",
      p->deriv_filter_n, "must be > 0 when td_s > 0 and no deriv_filter_time_s is given");
  REQ(isfinite(p->deriv_weight) && p->deriv_weight >= 0.0 && p->deriv_weight <= 1.0,
      "deriv_weight", p->deriv_weight, "must be in [0, 1]");
  REQ(p->antiwindup == HS_AW_CONDITIONAL || p->antiwindup == HS_AW_BACKCALC, "antiwindup",
      (int)p->antiwindup, "must be conditional (0) or backcalc (1)");
  REQ(isfinite(p->tracking_time) && p->tracking_time >= 0.0, "tracking_time_s",
      p->tracking_time, "must be >= 0 (0 = automatic)");
  REQ(isfinite(p->velocity_ff), "velocity_ff", p->velocity_ff, "must be finite");
  REQ(isfinite(h) && h > 0.0, "sample_period_s", h, "must be > 0");
  REQ(isfinite(u_max) && u_max > 0.0, "command_max", u_max, "must be > 0");
#undef REQ
  memset(c, 0, sizeof *c);
  c->p = *p;
  c->h = h;
  c->u_max = u_max;
  if (p->td > 0.0) {
    c->tf = p->deriv_filter_time > 0.0 ? p->deriv_filter_time : p->td / p->deriv_filter_n;
    c->ad = c->tf / (c->tf + h);
    c->bd = p->kp * p->td / (c->tf + h);
  }
  c->ki_h = p->ti > 0.0 ? p->kp * h / p->ti : 0.0;
  if (p->ti > 0.0 && p->antiwindup == HS_AW_BACKCALC) {
    double tt = p->tracking_time;
    if (tt <= 0.0) tt = p->td > 0.0 ? sqrt(p->ti * p->td) : p->ti;
    /* h/Tt > 1 would overshoot the reset in one sample: cap at a deadbeat reset */
    c->kt_h = h / tt > 1.0 ? 1.0 : h / tt;
  }
  return HS_OK;
}

void hs_pid_reset(hs_pid *c) {
  c->integral = 0.0;
  c->deriv = 0.0;
  c->dsig_prev = 0.0;
  c->primed = 0;
  c->saturated = 0;
  c->v_last = c->u_last = 0.0;
}

double hs_pid_update(hs_pid *c, double r, double rdot, double y) {
  const hs_pid_params *p = &c->p;
  const double e = r - y;
  const double dsig = p->deriv_weight * r - y;
  if (!c->primed) {
    c->dsig_prev = dsig; /* no derivative kick from the initial condition */
    c->primed = 1;
  }
  if (p->td > 0.0) c->deriv = c->ad * c->deriv + c->bd * (dsig - c->dsig_prev);
  c->dsig_prev = dsig;
  const double v = p->kp * e + c->integral + c->deriv + p->velocity_ff * rdot;
  double u = v;
  if (u > c->u_max) u = c->u_max;
  if (u < -c->u_max) u = -c->u_max;
  c->saturated = u != v;
  if (c->ki_h > 0.0) {
    if (p->antiwindup == HS_AW_BACKCALC) {
      c->integral += c->ki_h * e + c->kt_h * (u - v);
    } else {
      /* conditional integration: integrate unless saturated and e pushes v further out */
      int winding = (v > c->u_max && e > 0.0) || (v < -c->u_max && e < 0.0);
      if (!winding) c->integral += c->ki_h * e;
    }
  }
  c->v_last = v;
  c->u_last = u;
  return u;
}

double hs_pid_cont_eval(const hs_pid *c, double r, double rdot, double y, const double *xi,
                        const double *xd, double *dxi, double *dxd) {
  const hs_pid_params *p = &c->p;
  const double e = r - y;
  double v = p->kp * e + p->velocity_ff * rdot;
  if (xi) v += *xi;
  if (xd) {
    const double dsig = p->deriv_weight * r - y;
    v += p->kp * p->td / c->tf * (dsig - *xd);
    *dxd = (dsig - *xd) / c->tf;
  }
  const double u = v > c->u_max ? c->u_max : (v < -c->u_max ? -c->u_max : v);
  if (xi) {
    double di = p->kp / p->ti * e;
    if (p->antiwindup == HS_AW_BACKCALC) {
      const double tt = p->tracking_time > 0.0 ? p->tracking_time
                        : p->td > 0.0            ? sqrt(p->ti * p->td)
                                                 : p->ti;
      di += (u - v) / tt;
    } else if ((v > c->u_max && e > 0.0) || (v < -c->u_max && e < 0.0)) {
      di = 0.0; /* conditional integration, as the sampled law */
    }
    *dxi = di;
  }
  return u;
}

void hs_pid_j1_pd(const hs_pid_params *p, hs_j1_pd *out) {
  out->kp = p->kp;
  out->td = p->td;
  out->tf = p->td > 0.0 ? (p->deriv_filter_time > 0.0 ? p->deriv_filter_time
                                                      : p->td / p->deriv_filter_n)
                        : 0.0;
}

void hs_controller_state_declare(hs_state_info *s, const char *name, const char *unit,
                                 double lo, double hi, double scale, int part) {
  char group[HS_STATE_MODE_LEN];
  snprintf(group, sizeof group, "controller %.20s", name); /* names are shorter */
  hs_state_declare(s, name, unit, lo, hi, scale, HS_MODE_NONE, part, group);
  s->flags = HS_STATE_COMMANDED | HS_STATE_MEASURED;
}

static void ref(hs_state_ref *r, const char *prefix, const char *what, const char *unit,
                double scale, int part, double *value) {
  char name[HS_STATE_NAME_LEN];
  snprintf(name, sizeof name, "%s_%s", prefix, what);
  hs_controller_state_declare(&r->info, name, unit, -INFINITY, INFINITY, scale, part);
  r->value = value;
}

int hs_pid_states(hs_pid *c, const char *prefix, int part, const char *unit,
                  hs_state_ref *out, int max) {
  hs_state_ref all[3];
  int n = 0;
  if (c->ki_h > 0.0) ref(&all[n++], prefix, "integral", unit, c->u_max, part, &c->integral);
  if (c->p.td > 0.0) {
    ref(&all[n++], prefix, "deriv", unit, c->u_max, part, &c->deriv);
    ref(&all[n++], prefix, "meas_prev", "rad", 1.0, part, &c->dsig_prev);
  }
  for (int i = 0; i < n && i < max; ++i) out[i] = all[i];
  return n;
}

const char *hs_antiwindup_name(hs_antiwindup a) {
  switch (a) {
  case HS_AW_CONDITIONAL: return "conditional";
  case HS_AW_BACKCALC: return "backcalc";
  default: return "?";
  }
}

int hs_antiwindup_parse(const char *s, hs_antiwindup *out) {
  if (!s) return HS_EINVAL;
  if (strcmp(s, "conditional") == 0 || strcmp(s, "clamp") == 0) *out = HS_AW_CONDITIONAL;
  else if (strcmp(s, "backcalc") == 0 || strcmp(s, "back-calculation") == 0) *out = HS_AW_BACKCALC;
  else return HS_EINVAL;
  return HS_OK;
}
