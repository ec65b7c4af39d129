/* Time-optimal rest-to-rest motion along a Cartesian segment: the plant's limits as
 * intervals of the path acceleration, TOPP-RA, the jerk-limited double-S profile of least
 * duration inside the same limits. See plan.h. */
#include "hscara/plan.h"

#include "hscara/traj.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void hs_plan_config_default(hs_plan_config *c) {
  c->torque_fraction = 1.0;
  c->flow_fraction = 1.0;
  c->jerk = 0.0;
  c->intervals = 1000;
}

void hs_limit_describe(int code, char *buf, size_t n) {
  const int kind = HS_LIMIT_KIND(code), j = HS_LIMIT_JOINT(code) + 1;
  const char sign = HS_LIMIT_UPPER(code) ? '+' : '-';
  switch (kind) {
  case HS_LIMIT_TORQUE: snprintf(buf, n, "torque joint %d (%c)", j, sign); break;
  case HS_LIMIT_FLOW: snprintf(buf, n, "valve flow joint %d (%c)", j, sign); break;
  case HS_LIMIT_STOP: snprintf(buf, n, "stop joint %d (%c)", j, sign); break;
  default: snprintf(buf, n, "none"); break;
  }
}

int hs_plan_limits_init(hs_plan_limits *l, const hs_model *m, int elbow,
                        const hs_plan_config *c, hs_error *err) {
  if (!(isfinite(c->torque_fraction) && c->torque_fraction > 0.0 && c->torque_fraction <= 1.0))
    return hs_error_set(err, HS_EINVAL, "traj.line.torque_fraction = %g: must be in (0, 1]",
                        c->torque_fraction);
  if (!(isfinite(c->flow_fraction) && c->flow_fraction > 0.0 && c->flow_fraction <= 1.0))
    return hs_error_set(err, HS_EINVAL, "traj.line.flow_fraction = %g: must be in (0, 1]",
                        c->flow_fraction);
  if (!(isfinite(c->jerk) && c->jerk >= 0.0))
    return hs_error_set(err, HS_EINVAL, "traj.line.jerk_limit_m_s3 = %g m/s^3: must be >= 0 "
                        "(0 = no jerk limit)", c->jerk);
  if (c->intervals < 0 || c->intervals > 1000000)
    return hs_error_set(err, HS_EINVAL, "plan: %d intervals: must be in [0, 1e6] (0 = 1000)",
                        c->intervals);
  memset(l, 0, sizeof *l);
  l->arm = &m->arm;
  l->elbow = elbow;
  hs_arm_base_point(&m->arm, 0.0, l->a0);
  l->p_avail = m->p_supply - m->p_tank;
  for (int j = 0; j < 2; ++j) {
    const hs_actuator_params *ap = &m->actuator[j].p;
    const hs_valve_params *vp = &m->valve[j].p;
    l->dm[j] = ap->displacement;
    double tmax = ap->displacement * l->p_avail;
    /* cross-port relief valves cap the pressure difference */
    if (ap->relief_crack_dp > 0.0 && ap->relief_crack_dp < l->p_avail)
      tmax = ap->displacement * ap->relief_crack_dp;
    l->torque_max[j] = c->torque_fraction * tmax;
    l->q_coef[j] = c->flow_fraction * vp->rated_flow / sqrt(vp->rated_dp);
    l->leak[j] = ap->leak_laminar;
    l->viscous[j] = ap->viscous;
    l->coulomb[j] = ap->coulomb;
    l->angle_min[j] = ap->angle_min;
    l->angle_max[j] = ap->angle_max;
  }
  l->k_col = m->compliant ? m->column.k_static : 0.0;
  return HS_OK;
}

int hs_plan_path_point(const hs_plan_limits *l, const double p0[2], const double e[2], double s,
                       hs_path_point *pp) {
  const hs_arm *arm = l->arm;
  pp->s = s;
  pp->pos[0] = p0[0] + s * e[0];
  pp->pos[1] = p0[1] + s * e[1];
  double local[2] = {pp->pos[0] - l->a0[0], pp->pos[1] - l->a0[1]};
  if (hs_arm_ik(arm, local, l->elbow, pp->theta) != HS_OK) return HS_EUNREACHABLE;
  const double t1 = pp->theta[0], t2 = pp->theta[1];
  double J[2][2];
  hs_arm_jacobian(arm, t1, t2, J);
  const double det = J[0][0] * J[1][1] - J[0][1] * J[1][0];
  const double a1 = arm->p.link_length[0], a2 = arm->p.link_length[1];
  if (!(fabs(det) > 1e-9 * a1 * a2)) return HS_EINVAL;
  pp->dtheta[0] = (J[1][1] * e[0] - J[0][1] * e[1]) / det;
  pp->dtheta[1] = (-J[1][0] * e[0] + J[0][0] * e[1]) / det;
  /* J theta'' = (a1 c1 th1'^2 + a2 c12 (th1' + th2')^2, a1 s1 th1'^2 + a2 s12 (..)^2):
   * the second derivative of fk along a straight line is zero */
  const double w1 = pp->dtheta[0], w12 = pp->dtheta[0] + pp->dtheta[1];
  const double r0 = a1 * cos(t1) * w1 * w1 + a2 * cos(t1 + t2) * w12 * w12;
  const double r1 = a1 * sin(t1) * w1 * w1 + a2 * sin(t1 + t2) * w12 * w12;
  pp->ddtheta[0] = (J[1][1] * r0 - J[0][1] * r1) / det;
  pp->ddtheta[1] = (-J[1][0] * r0 + J[0][0] * r1) / det;
  /* rigid-base inverse dynamics: T = M (th' u + th'' x) + h(th, th') x */
  const double q[3] = {0.0, t1, t2}, qd[3] = {0.0, pp->dtheta[0], pp->dtheta[1]};
  double M[3][3], h[3];
  hs_arm_dynamics(arm, q, qd, M, h);
  for (int j = 0; j < 2; ++j) {
    pp->a[j] = M[j + 1][1] * pp->dtheta[0] + M[j + 1][2] * pp->dtheta[1];
    pp->b[j] = M[j + 1][1] * pp->ddtheta[0] + M[j + 1][2] * pp->ddtheta[1] + h[j + 1];
  }
  return HS_OK;
}

/* Load pressures [lo, hi] (Pa) at which the valve, fully open, passes the flow of joint
 * speed w plus the cross-port leak (plan.h, flow limit). For w >= 0 the branch Q >= 0
 * gives the upper bound from D w + C p = q sqrt(P - p), the branch Q < 0 the lower one
 * from -(D w + C p) = q sqrt(P + p); both are quadratics in r = sqrt(P -+ p). */
static void flow_bounds(const hs_plan_limits *l, int j, double w, double *plo, double *phi) {
  const double P = l->p_avail, q = l->q_coef[j], C = l->leak[j], D = l->dm[j];
  const double dw = D * fabs(w);
  double r, up, low;
  if (C > 0.0) r = (-q + sqrt(q * q + 4.0 * C * (dw + C * P))) / (2.0 * C);
  else r = dw / q;
  up = P - r * r;
  if (C > 0.0 && C * P - dw >= 0.0) {
    r = (-q + sqrt(q * q - 4.0 * C * (dw - C * P))) / (2.0 * C);
    low = r * r - P;
  } else {
    low = -P;
  }
  if (w >= 0.0) {
    *plo = low;
    *phi = up;
  } else { /* mirror image: p -> -p */
    *plo = -up;
    *phi = -low;
  }
}

/* Intersects [*lo, *hi] with the set of u for which c_lo <= A u + B <= c_hi. */
static void clip(double A, double B, double c_lo, double c_hi, int code_lo, int code_hi,
                 double *lo, double *hi, int *blo, int *bhi, int *empty) {
  if (c_lo > c_hi) {
    *empty = 1;
    return;
  }
  if (fabs(A) < 1e-12) {
    if (B < c_lo || B > c_hi) *empty = 1;
    return;
  }
  double u1 = (c_lo - B) / A, u2 = (c_hi - B) / A;
  int k1 = code_lo, k2 = code_hi;
  if (A < 0.0) {
    double t = u1;
    u1 = u2;
    u2 = t;
    int kt = k1;
    k1 = k2;
    k2 = kt;
  }
  if (u1 > *lo) {
    *lo = u1;
    *blo = k1;
  }
  if (u2 < *hi) {
    *hi = u2;
    *bhi = k2;
  }
}

int hs_plan_interval(const hs_plan_limits *l, const hs_path_point *pp, double x, double *lo,
                     double *hi, int *bind_lo, int *bind_hi) {
  if (x < 0.0) x = 0.0;
  const double sd = sqrt(x);
  double u_lo = -INFINITY, u_hi = INFINITY;
  int b_lo = 0, b_hi = 0, empty = 0;
  for (int j = 0; j < 2; ++j) {
    const double w = pp->dtheta[j] * sd;
    const double fr = l->viscous[j] * w + (w > 0.0 ? l->coulomb[j] : (w < 0.0 ? -l->coulomb[j] : 0.0));
    /* hydraulic torque T_hyd = a u + (b x + fr) */
    const double A = pp->a[j], B = pp->b[j] * x + fr;
    clip(A, B, -l->torque_max[j], l->torque_max[j], HS_LIMIT_CODE(HS_LIMIT_TORQUE, j, 0),
         HS_LIMIT_CODE(HS_LIMIT_TORQUE, j, 1), &u_lo, &u_hi, &b_lo, &b_hi, &empty);
    double plo, phi;
    flow_bounds(l, j, w, &plo, &phi);
    clip(A, B, l->dm[j] * plo, l->dm[j] * phi, HS_LIMIT_CODE(HS_LIMIT_FLOW, j, 0),
         HS_LIMIT_CODE(HS_LIMIT_FLOW, j, 1), &u_lo, &u_hi, &b_lo, &b_hi, &empty);
    /* joint 1 relative to the twisted column top: theta1 + T_net1 / k (T_net = A u + b x) */
    if (j == 0 && l->k_col > 0.0)
      clip(A, pp->b[j] * x, l->k_col * (l->angle_min[0] - pp->theta[0]),
           l->k_col * (l->angle_max[0] - pp->theta[0]), HS_LIMIT_CODE(HS_LIMIT_STOP, 0, 0),
           HS_LIMIT_CODE(HS_LIMIT_STOP, 0, 1), &u_lo, &u_hi, &b_lo, &b_hi, &empty);
  }
  *lo = u_lo;
  *hi = u_hi;
  if (bind_lo) *bind_lo = b_lo;
  if (bind_hi) *bind_hi = b_hi;
  return !empty && u_lo <= u_hi;
}

/* ---------------------------------------------------------------- TOPP-RA */

/* Largest x in [0, xtop] for which ok(x) holds, assuming ok holds on [0, x*] only. */
typedef int (*pred_fn)(void *ctx, double x);
static double sup_true(pred_fn ok, void *ctx, double xtop) {
  if (ok(ctx, xtop)) return xtop;
  /* bracket geometrically first: xtop may be orders of magnitude above the answer */
  double hi = xtop, lo = 0.25 * xtop;
  while (lo > 1e-300 && !ok(ctx, lo)) {
    hi = lo;
    lo *= 0.25;
  }
  if (!(lo > 1e-300)) return 0.0;
  for (int k = 0; k < 60 && hi - lo > 1e-12 * hi; ++k) {
    double mid = 0.5 * (lo + hi);
    if (ok(ctx, mid)) lo = mid;
    else hi = mid;
  }
  return lo;
}

typedef struct topp_ctx {
  hs_interval_fn f;
  void *ctx;
  int i;
  double delta;
  double xnext;   /* controllable bound at i + 1 */
} topp_ctx;

static int pred_mvc(void *c, double x) {
  topp_ctx *t = c;
  double lo, hi;
  return t->f(t->ctx, t->i, x, &lo, &hi, NULL, NULL);
}

/* from x at i, some admissible u reaches [0, xnext] at i + 1 */
static int pred_ctrl(void *c, double x) {
  topp_ctx *t = c;
  double lo, hi;
  if (!t->f(t->ctx, t->i, x, &lo, &hi, NULL, NULL)) return 0;
  double umin = -x / (2.0 * t->delta), umax = (t->xnext - x) / (2.0 * t->delta);
  return fmax(lo, umin) <= fmin(hi, umax);
}

int hs_toppra(hs_interval_fn f, void *ctx, double length, int n, double *x, int *bind,
              double *mvc, double *xc, double *time, hs_error *err) {
  if (!(length > 0.0) || n < 2)
    return hs_error_set(err, HS_EINVAL, "plan: path length %g m, %d intervals", length, n);
  const double delta = length / n;
  topp_ctx t = {f, ctx, 0, delta, 0.0};
  /* a ceiling for the maximum velocity curve: raise until infeasible */
  for (int i = 0; i <= n; ++i) {
    t.i = i;
    double top = 1.0;
    if (!pred_mvc(&t, 0.0))
      return hs_error_set(err, HS_EINVAL, "plan: the arm cannot stand still at %.4g m along "
                          "the segment (a limit excludes zero acceleration at rest)", i * delta);
    /* no speed limit at all (a pure acceleration bound): the controllable sets bound x */
    int k = 0;
    while (k < 60 && pred_mvc(&t, top)) {
      top *= 4.0;
      ++k;
    }
    mvc[i] = k < 60 ? sup_true(pred_mvc, &t, top) : top;
  }
  /* backward pass: controllable sets [0, xc_i] */
  xc[n] = 0.0;
  for (int i = n - 1; i >= 0; --i) {
    t.i = i;
    t.xnext = xc[i + 1];
    xc[i] = sup_true(pred_ctrl, &t, mvc[i]);
  }
  /* forward pass: greatest admissible u that stays controllable */
  x[0] = 0.0;
  double T = 0.0;
  for (int i = 0; i < n; ++i) {
    double lo, hi;
    int blo = 0, bhi = 0;
    f(ctx, i, x[i], &lo, &hi, &blo, &bhi);
    double ucap = (xc[i + 1] - x[i]) / (2.0 * delta);
    double u = hi;
    int b = bhi;
    if (ucap < hi) {
      u = ucap;
      /* braking: the limit that decides is the one that bounds the deceleration ahead */
      double lo1, hi1;
      int blo1 = 0, bhi1 = 0;
      f(ctx, i + 1, xc[i + 1], &lo1, &hi1, &blo1, &bhi1);
      b = xc[i + 1] >= mvc[i + 1] * (1.0 - 1e-9) && i + 1 < n
              ? bhi1  /* riding the maximum velocity curve */
              : blo1; /* braking in the limit that bounds the deceleration */
    }
    if (u < fmax(lo, -x[i] / (2.0 * delta)) - 1e-9 * (fabs(lo) + fabs(hi) + 1.0))
      return hs_error_set(err, HS_EINVAL, "plan: no admissible path acceleration at %.4g m "
                          "along the segment (sdot = %.4g m/s)", i * delta, sqrt(x[i]));
    x[i + 1] = x[i] + 2.0 * delta * u;
    if (x[i + 1] < 0.0 || i + 1 == n) x[i + 1] = 0.0;
    bind[i] = b;
    const double den = sqrt(x[i]) + sqrt(x[i + 1]);
    if (!(den > 0.0))
      return hs_error_set(err, HS_EINVAL, "plan: the profile stops at %.4g m along the segment "
                          "(a limit allows no motion there)", (i + 1) * delta);
    T += 2.0 * delta / den;
  }
  *time = T;
  return HS_OK;
}

/* ---------------------------------------------------------------- double-S */

void hs_double_s_init(hs_double_s *d, double L, double v, double a, double j) {
  memset(d, 0, sizeof *d);
  d->length = L;
  d->v = v;
  d->a = a;
  d->j = j;
  double tj, ta, tv;
  if (j > 0.0) {
    /* Biagiotti & Melchiorri eq. (3.19)-(3.23), v0 = v1 = 0 */
    if (v * j >= a * a) {
      tj = a / j;
      ta = tj + v / a;
    } else {
      tj = sqrt(v / j);
      ta = 2.0 * tj;
    }
    tv = L / v - ta;
    if (tv < 0.0) { /* v not reached */
      tv = 0.0;
      tj = a / j;
      double delta = a * a * a * a / (j * j) + 4.0 * L * a;
      ta = (a * a / j + sqrt(delta)) / (2.0 * a);
      if (ta < 2.0 * tj) { /* a not reached either: pure jerk phases */
        tj = cbrt(L / (2.0 * j));
        ta = 2.0 * tj;
      }
    }
    d->a_lim = j * tj;
  } else {
    tj = 0.0;
    ta = v / a;
    tv = L / v - ta;
    if (tv < 0.0) {
      tv = 0.0;
      ta = sqrt(L / a);
    }
    d->a_lim = a;
  }
  d->tj = tj;
  d->ta = ta;
  d->tv = tv;
  d->v_lim = d->a_lim * (ta - tj);
  d->duration = 2.0 * ta + tv;
}

/* The acceleration half: 0 <= t <= ta. */
static void dbls_accel(const hs_double_s *d, double t, double *s, double *sd, double *sdd) {
  const double j = d->j, tj = d->tj, ta = d->ta, al = d->a_lim, vl = d->v_lim;
  if (t < tj) {
    *s = j * t * t * t / 6.0;
    *sd = 0.5 * j * t * t;
    *sdd = j * t;
  } else if (t < ta - tj) {
    *s = al / 6.0 * (3.0 * t * t - 3.0 * tj * t + tj * tj);
    *sd = al * (t - 0.5 * tj);
    *sdd = al;
  } else {
    const double tau = ta - t;
    *s = 0.5 * vl * ta - vl * tau + (tj > 0.0 ? j * tau * tau * tau / 6.0 : 0.0);
    *sd = vl - (tj > 0.0 ? 0.5 * j * tau * tau : 0.0);
    *sdd = tj > 0.0 ? j * tau : al;
  }
}

void hs_double_s_eval(const hs_double_s *d, double t, double *s, double *sd, double *sdd) {
  if (t <= 0.0) {
    *s = *sd = *sdd = 0.0;
    return;
  }
  if (t >= d->duration) {
    *s = d->length;
    *sd = *sdd = 0.0;
    return;
  }
  if (t <= d->ta) {
    dbls_accel(d, t, s, sd, sdd);
  } else if (t <= d->ta + d->tv) {
    *s = 0.5 * d->v_lim * d->ta + d->v_lim * (t - d->ta);
    *sd = d->v_lim;
    *sdd = 0.0;
  } else { /* symmetric: s(T - tau) = L - s(tau) */
    dbls_accel(d, d->duration - t, s, sd, sdd);
    *s = d->length - *s;
    *sdd = -*sdd;
  }
}

/* ---------------------------------------------------------------- segment planning */

typedef struct seg_ctx {
  const hs_plan_limits *l;
  const hs_path_point *pts; /* n + 1 grid points */
  int n;
  double delta;
} seg_ctx;

static int seg_interval(void *c, int i, double x, double *lo, double *hi, int *blo, int *bhi) {
  const seg_ctx *s = c;
  return hs_plan_interval(s->l, &s->pts[i], x, lo, hi, blo, bhi);
}

/* Path coefficients at s by linear interpolation on the grid (the coefficients are
 * smooth in s; the error is O(delta^2)). */
static void seg_point(const seg_ctx *c, double s, hs_path_point *pp) {
  double r = s / c->delta;
  int i = (int)floor(r);
  if (i < 0) i = 0;
  if (i > c->n - 1) i = c->n - 1;
  double w = r - i;
  if (w < 0.0) w = 0.0;
  if (w > 1.0) w = 1.0;
  const hs_path_point *a = &c->pts[i], *b = &c->pts[i + 1];
#define LERP(f) pp->f = (1.0 - w) * a->f + w * b->f
  pp->s = s;
  for (int k = 0; k < 2; ++k) {
    LERP(pos[k]);
    LERP(theta[k]);
    LERP(dtheta[k]);
    LERP(ddtheta[k]);
    LERP(a[k]);
    LERP(b[k]);
  }
#undef LERP
}

/* Largest violation of the profile stretched by m, relative to the local acceleration
 * scale; < 0 inside. */
static double profile_violation(const seg_ctx *c, const hs_double_s *d, double m, int n,
                                double *where, int *bind) {
  double worst = -INFINITY;
  const double T = d->duration * m;
  for (int k = 0; k <= n; ++k) {
    double t = T * k / n, s, sd, sdd;
    hs_double_s_eval(d, t / m, &s, &sd, &sdd);
    sd /= m;
    sdd /= m * m;
    hs_path_point pp;
    seg_point(c, s, &pp);
    double lo, hi;
    int blo = 0, bhi = 0;
    int ok = hs_plan_interval(c->l, &pp, sd * sd, &lo, &hi, &blo, &bhi);
    double scale = fabs(lo) + fabs(hi);
    if (!isfinite(scale) || scale <= 0.0) scale = 1.0;
    double v, b;
    if (!ok) {
      v = 1.0 + (lo - hi) / scale;
      b = blo;
    } else if (sdd - hi > lo - sdd) {
      v = (sdd - hi) / scale;
      b = bhi;
    } else {
      v = (lo - sdd) / scale;
      b = blo;
    }
    if (v > worst) {
      worst = v;
      if (where) *where = s;
      if (bind) *bind = (int)b;
    }
  }
  return worst;
}

#define CHECK_SAMPLES 400

static int feasible(const seg_ctx *c, double L, double v, double a, double j) {
  hs_double_s d;
  hs_double_s_init(&d, L, v, a, j);
  return profile_violation(c, &d, 1.0, CHECK_SAMPLES, NULL, NULL) <= 0.0;
}

/* Largest feasible peak speed for path acceleration a, or 0 if none. */
static double best_speed(const seg_ctx *c, double L, double a, double j, double vtop) {
  if (feasible(c, L, vtop, a, j)) return vtop;
  double lo = 0.0, hi = vtop;
  if (!feasible(c, L, 1e-3 * vtop, a, j)) return 0.0;
  lo = 1e-3 * vtop;
  for (int k = 0; k < 40; ++k) {
    double mid = 0.5 * (lo + hi);
    if (feasible(c, L, mid, a, j)) lo = mid;
    else hi = mid;
  }
  return lo;
}

static double dur(double L, double v, double a, double j) {
  hs_double_s d;
  hs_double_s_init(&d, L, v, a, j);
  return d.duration;
}

int hs_plan_segment(const hs_plan_limits *l, const hs_plan_config *cfg, const double p0[2],
                    const double p1[2], hs_segment_plan *out, hs_error *err) {
  memset(out, 0, sizeof *out);
  memcpy(out->p0, p0, sizeof out->p0);
  memcpy(out->p1, p1, sizeof out->p1);
  const double L = hypot(p1[0] - p0[0], p1[1] - p0[1]);
  if (!(L > 0.0))
    return hs_error_set(err, HS_EINVAL, "plan: segment (%g, %g) -> (%g, %g) m has zero length",
                        p0[0], p0[1], p1[0], p1[1]);
  out->length = L;
  const double e[2] = {(p1[0] - p0[0]) / L, (p1[1] - p0[1]) / L};
  const int n = cfg->intervals > 0 ? cfg->intervals : 1000;
  const size_t N1 = (size_t)n + 1;
  hs_path_point *pts = malloc(N1 * sizeof *pts);
  double *x = malloc(N1 * sizeof *x), *mvc = malloc(N1 * sizeof *mvc),
         *xc = malloc(N1 * sizeof *xc);
  int *bind = malloc(N1 * sizeof *bind);
  int rc = HS_OK;
  if (!pts || !x || !mvc || !xc || !bind) {
    rc = hs_error_set(err, HS_ENOMEM, "plan: cannot allocate %d grid points", n + 1);
    goto done;
  }
  for (int i = 0; i <= n; ++i) {
    double s = L * i / n;
    int r = hs_plan_path_point(l, p0, e, s, &pts[i]);
    if (r != HS_OK) {
      rc = hs_error_set(err, r, "plan: the point (%.6g, %.6g) m at %.4g m along the segment "
                        "is %s", p0[0] + s * e[0], p0[1] + s * e[1], s,
                        r == HS_EUNREACHABLE ? "unreachable" : "singular (arm stretched or folded)");
      goto done;
    }
    for (int j = 0; j < 2; ++j)
      if (pts[i].theta[j] < l->angle_min[j] || pts[i].theta[j] > l->angle_max[j]) {
        rc = hs_error_set(err, HS_EUNREACHABLE, "plan: the point (%.6g, %.6g) m at %.4g m along "
                          "the segment needs joint %d at %.4g deg, outside its stops "
                          "[%.4g, %.4g] deg", pts[i].pos[0], pts[i].pos[1], s, j + 1,
                          pts[i].theta[j] / HS_DEG, l->angle_min[j] / HS_DEG,
                          l->angle_max[j] / HS_DEG);
        goto done;
      }
  }
  seg_ctx c = {l, pts, n, L / n};
  if ((rc = hs_toppra(seg_interval, &c, L, n, x, bind, mvc, xc, &out->t_topp, err))) goto done;
  /* binding stretches */
  double vpk = 0.0;
  for (int i = 0; i < n; ++i) {
    if (sqrt(x[i]) > vpk) vpk = sqrt(x[i]);
    if (out->nruns > 0 && out->runs[out->nruns - 1].bind == bind[i]) {
      out->runs[out->nruns - 1].s1 = L * (i + 1) / n;
    } else if (out->nruns < HS_PLAN_MAX_RUNS) {
      hs_plan_run *r = &out->runs[out->nruns++];
      r->s0 = L * i / n;
      r->s1 = L * (i + 1) / n;
      r->bind = bind[i];
    } else {
      out->runs_truncated = 1;
      out->runs[out->nruns - 1].s1 = L * (i + 1) / n;
    }
  }
  out->peak_speed_topp = vpk;
  /* the double-S of least duration inside the limits: for each path acceleration a on a
   * geometric grid the largest feasible peak speed, then golden-section refinement of a */
  double amax = 0.0;
  for (int i = 0; i < n; ++i) amax = fmax(amax, fabs((x[i + 1] - x[i]) / (2.0 * L / n)));
  double vtop = 0.0;
  for (int i = 0; i <= n; ++i) vtop = fmax(vtop, sqrt(mvc[i]));
  const double j = cfg->jerk;
  const int NA = 24;
  double best_t = INFINITY, best_a = 0.0, best_v = 0.0;
  int best_k = -1;
  double ak[24], tk[24];
  for (int k = 0; k < NA; ++k) {
    ak[k] = amax * pow(10.0, -2.0 * (NA - 1 - k) / (NA - 1.0));
    double v = best_speed(&c, L, ak[k], j, vtop);
    tk[k] = v > 0.0 ? dur(L, v, ak[k], j) : INFINITY;
    if (tk[k] < best_t) {
      best_t = tk[k];
      best_a = ak[k];
      best_v = v;
      best_k = k;
    }
  }
  if (best_k < 0) {
    rc = hs_error_set(err, HS_EINVAL, "plan: no jerk-limited profile fits the limits "
                      "(traj.line.jerk_limit_m_s3 = %g m/s^3)", j);
    goto done;
  }
  {
    double lo = ak[best_k > 0 ? best_k - 1 : 0], hi = ak[best_k < NA - 1 ? best_k + 1 : NA - 1];
    const double g = 0.5 * (sqrt(5.0) - 1.0);
    for (int it = 0; it < 20; ++it) {
      double a1 = hi - g * (hi - lo), a2 = lo + g * (hi - lo);
      double v1 = best_speed(&c, L, a1, j, vtop), v2 = best_speed(&c, L, a2, j, vtop);
      double t1 = v1 > 0.0 ? dur(L, v1, a1, j) : INFINITY;
      double t2 = v2 > 0.0 ? dur(L, v2, a2, j) : INFINITY;
      if (t1 < best_t) { best_t = t1; best_a = a1; best_v = v1; }
      if (t2 < best_t) { best_t = t2; best_a = a2; best_v = v2; }
      if (t1 < t2) hi = a2;
      else lo = a1;
    }
  }
  hs_double_s_init(&out->profile, L, best_v, best_a, j);
  out->t_min = out->profile.duration;
  out->slack = -profile_violation(&c, &out->profile, 1.0, 4 * CHECK_SAMPLES,
                                  &out->bind_profile_s, &out->bind_profile);
done:
  free(pts);
  free(x);
  free(mvc);
  free(xc);
  free(bind);
  return rc;
}

double hs_plan_check_profile(const hs_plan_limits *l, const double p0[2], const double p1[2],
                             const hs_double_s *d, double m, int n, double *where, int *bind) {
  /* exact coefficients at every sample (no grid) */
  const double L = hypot(p1[0] - p0[0], p1[1] - p0[1]);
  const double e[2] = {(p1[0] - p0[0]) / L, (p1[1] - p0[1]) / L};
  double worst = -INFINITY;
  const double T = d->duration * m;
  for (int k = 0; k <= n; ++k) {
    double s, sd, sdd;
    hs_double_s_eval(d, T * k / n / m, &s, &sd, &sdd);
    sd /= m;
    sdd /= m * m;
    hs_path_point pp;
    if (hs_plan_path_point(l, p0, e, s, &pp) != HS_OK) return INFINITY;
    double lo, hi;
    int blo = 0, bhi = 0;
    int ok = hs_plan_interval(l, &pp, sd * sd, &lo, &hi, &blo, &bhi);
    double scale = fabs(lo) + fabs(hi);
    if (!isfinite(scale) || scale <= 0.0) scale = 1.0;
    double v;
    int b;
    if (!ok) { v = 1.0 + (lo - hi) / scale; b = blo; }
    else if (sdd - hi > lo - sdd) { v = (sdd - hi) / scale; b = bhi; }
    else { v = (lo - sdd) / scale; b = blo; }
    if (v > worst) {
      worst = v;
      if (where) *where = s;
      if (bind) *bind = b;
    }
  }
  return worst;
}

int hs_plan_demand_traj(const hs_plan_limits *l, const hs_model *m, const hs_traj *tr,
                        double t0, double t1, int n, hs_plan_demand *out) {
  memset(out, 0, sizeof *out);
  out->stop_margin[0] = out->stop_margin[1] = INFINITY;
  double need_p = 0.0; /* Pa, p_s - p_t needed */
  double qr_scale[2] = {0.0, 0.0};
  const double P = l->p_avail;
  for (int k = 0; k <= n; ++k) {
    const double t = t0 + (t1 - t0) * k / n;
    hs_traj_point tp;
    if (hs_traj_eval(tr, t, &tp) != HS_OK) return HS_EINVAL;
    const double q[3] = {0.0, tp.theta[0], tp.theta[1]};
    const double qd[3] = {0.0, tp.theta_rate[0], tp.theta_rate[1]};
    double M[3][3], h[3];
    hs_arm_dynamics(l->arm, q, qd, M, h);
    for (int j = 0; j < 2; ++j) {
      const double tn = M[j + 1][1] * tp.theta_acc[0] + M[j + 1][2] * tp.theta_acc[1] + h[j + 1];
      const double w = tp.theta_rate[j];
      const double th = tn + l->viscous[j] * w + (w > 0.0 ? l->coulomb[j] : (w < 0.0 ? -l->coulomb[j] : 0.0));
      const double tr_ = fabs(th) / l->torque_max[j];
      if (tr_ > out->torque_ratio[j]) {
        out->torque_ratio[j] = tr_;
        out->torque_time[j] = t;
      }
      const double pl = th / l->dm[j];
      const double Q = l->dm[j] * w + l->leak[j] * pl;
      const double sg = Q >= 0.0 ? 1.0 : -1.0;
      const double drop = P - sg * pl; /* Pa across the two open lands */
      double fr = drop > 0.0 ? fabs(Q) / (l->q_coef[j] * sqrt(drop)) : INFINITY;
      if (fr > out->flow_ratio[j]) {
        out->flow_ratio[j] = fr;
        out->flow_time[j] = t;
      }
      /* p_s - p_t >= |p_L| (torque) and >= sg p_L + (Q / q)^2 (flow) */
      need_p = fmax(need_p, fmax(fabs(pl), sg * pl + (Q / l->q_coef[j]) * (Q / l->q_coef[j])));
      if (fr > qr_scale[j]) qr_scale[j] = fr;
      double ang = tp.theta[j];
      if (j == 0 && l->k_col > 0.0) {
        ang += tn / l->k_col;
        if (fabs(tn) / l->k_col > out->twist_max) out->twist_max = fabs(tn) / l->k_col;
      }
      const double marg = fmin(ang - l->angle_min[j], l->angle_max[j] - ang);
      if (marg < out->stop_margin[j]) out->stop_margin[j] = marg;
    }
  }
  out->supply_needed = need_p + (m->p_tank - HS_P_ATM);
  for (int j = 0; j < 2; ++j) {
    /* the full-opening flow scales with the rated flow: q_coef = f_Q Q_r / sqrt(dp_r) */
    const double f_q = l->q_coef[j] * sqrt(m->valve[j].p.rated_dp) / m->valve[j].p.rated_flow;
    out->rated_flow_needed[j] = isfinite(qr_scale[j]) && out->torque_ratio[j] <= 1.0
                                    ? qr_scale[j] * m->valve[j].p.rated_flow / f_q
                                    : INFINITY;
  }
  return HS_OK;
}
