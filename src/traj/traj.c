/* Reference trajectories: joint steps and square waves, Cartesian lines and waypoint
 * paths with rest-to-rest time scalings. See traj.h. */
#include <math.h>
#include <stdio.h>
#include <stdint.h>
#include <string.h>

#include "hscara/traj.h"

#include "hscara/analysis.h"
#include "traj_internal.h"

#define HS_TRAJ_CHECK_SAMPLES 1000

void hs_traj_params_default(hs_traj_params *p) {
  memset(p, 0, sizeof *p);
  p->kind = HS_TRAJ_LINE;
  p->start_time = 0.0;
  p->elbow = 1;
  p->square.span = 18.0 * HS_DEG;
  p->square.frequency = 0.2;
  p->square.joints = 1;
  p->line.speed = 1.0;
  p->line.scaling = HS_SCALING_QUINTIC;
  p->line.accel_fraction = 0.25;
  /* the planned move leaves the feedback 1 - 1/1.2^2 = 31 % of the binding limit */
  p->line.margin = 1.2;
  /* ramps of the path acceleration of ~17 ms at the ~70 m/s^2 this arm reaches: about one
   * period of the column's own first mode with the arm's motion prescribed (56-64 Hz for
   * the column models, hs_column_top_mode), which a compensated move drives */
  p->line.jerk_limit = 4000.0;
  p->line.torque_fraction = 1.0;
  p->line.flow_fraction = 1.0;
  p->waypoints.count = 0;
  p->waypoints.dwell = 0.0;
  p->shaper.kind = HS_SHAPER_NONE;
  p->shaper.from_model = 1;
  p->shaper.frequency = 0.0;
  p->shaper.damping = 0.0;
  p->shaper.ei_vtol = 0.05;
  p->shaper.along_path = 0;
  hs_traj_cycle_params_default(&p->cycle);
}

void hs_time_scaling_eval2(hs_time_scaling kind, double fa, double tau, double *s, double *ds,
                           double *dds) {
  hs_time_scaling_eval(kind, fa, tau, s, ds);
  *dds = 0.0;
  if (tau <= 0.0 || tau >= 1.0) return;
  if (kind == HS_SCALING_QUINTIC) {
    *dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau);
    return;
  }
  const double vp = 1.0 / (1.0 - fa);
  double sign = 1.0, u;
  if (tau > 1.0 - fa) {
    sign = -1.0;
    u = (1.0 - tau) / fa;
  } else if (tau < fa) {
    u = tau / fa;
  } else {
    return;
  }
  /* d/dtau of the ramp speed: vp/fa (linear ramp) or vp/fa (6u - 6u^2) (smoothstep) */
  *dds = sign * vp / fa * (kind == HS_SCALING_SCURVE ? 6.0 * u * (1.0 - u) : 1.0);
}

void hs_time_scaling_eval(hs_time_scaling kind, double fa, double tau, double *s, double *ds) {
  if (tau <= 0.0) {
    *s = 0.0;
    *ds = 0.0;
    return;
  }
  if (tau >= 1.0) {
    *s = 1.0;
    *ds = 0.0;
    return;
  }
  if (kind == HS_SCALING_QUINTIC) {
    double t2 = tau * tau, t3 = t2 * tau;
    *s = t3 * (10.0 + tau * (-15.0 + 6.0 * tau));
    *ds = 30.0 * t2 * (1.0 - tau) * (1.0 - tau);
    return;
  }
  /* trapezoid / scurve: ramps of length fa, cruise at vp = 1/(1 - fa) in between; each
   * ramp covers vp fa / 2 for both ramp shapes */
  const double vp = 1.0 / (1.0 - fa);
  const int smooth = kind == HS_SCALING_SCURVE;
  double mirror = 0.0, u;
  if (tau > 1.0 - fa) { /* deceleration: mirror image of the acceleration ramp */
    mirror = 1.0;
    u = (1.0 - tau) / fa;
  } else if (tau < fa) {
    u = tau / fa;
  } else {
    *s = vp * (tau - 0.5 * fa);
    *ds = vp;
    return;
  }
  /* distance covered within a ramp of normalised time u, and the speed there */
  double dist, vel;
  if (smooth) {
    double u3 = u * u * u;
    dist = vp * fa * (u3 - 0.5 * u3 * u);   /* integral of 3u^2 - 2u^3 */
    vel = vp * u * u * (3.0 - 2.0 * u);
  } else {
    dist = 0.5 * vp * fa * u * u;
    vel = vp * u;
  }
  *s = mirror > 0.0 ? 1.0 - dist : dist;
  *ds = vel;
}

int hs_traj_cart_point(const hs_traj *tr, const double p[2], double theta[2]) {
  double local[2] = {p[0] - tr->a0[0], p[1] - tr->a0[1]};
  return hs_arm_ik(tr->arm, local, tr->p.elbow, theta);
}

int hs_traj_unreachable(const hs_traj *tr, hs_error *err, const char *where, const double p[2]) {
  const hs_arm_params *ap = &tr->arm->p;
  double rmax = ap->link_length[0] + ap->link_length[1];
  double rmin = fabs(ap->link_length[0] - ap->link_length[1]);
  double r = hypot(p[0] - tr->a0[0], p[1] - tr->a0[1]);
  return hs_error_set(err, HS_EUNREACHABLE,
                      "%s = (%.6g, %.6g) m: unreachable (%.6g m from joint 1; reach %.6g to "
                      "%.6g m)", where, p[0], p[1], r, rmin, rmax);
}

int hs_traj_init(hs_traj *tr, const hs_traj_params *p, const hs_arm *arm, hs_error *err) {
  return hs_traj_init_table(tr, p, arm, NULL, err);
}

int hs_traj_init_table(hs_traj *tr, const hs_traj_params *p, const hs_arm *arm,
                       const hs_timetable *table, hs_error *err) {
  memset(tr, 0, sizeof *tr);
  tr->p = *p;
  tr->arm = arm;
  hs_arm_base_point(arm, 0.0, tr->a0);
  if (p->elbow != 1 && p->elbow != -1)
    return hs_error_set(err, HS_EINVAL, "traj.elbow = %d: must be +1 or -1", p->elbow);
  if (!(isfinite(p->start_time) && p->start_time >= 0.0))
    return hs_error_set(err, HS_EINVAL, "traj.start_time_s = %g: must be >= 0", p->start_time);
  switch (p->kind) {
  case HS_TRAJ_JOINT_STEP:
    for (int i = 0; i < 2; ++i)
      if (!(isfinite(p->step.from[i]) && isfinite(p->step.to[i])))
        return hs_error_set(err, HS_EINVAL, "traj.step: joint %d from %g rad to %g rad must be "
                            "finite", i + 1, p->step.from[i], p->step.to[i]);
    tr->end_time = p->start_time;
    return HS_OK;
  case HS_TRAJ_JOINT_SQUARE:
    if (!(isfinite(p->square.span) && p->square.span >= 0.0))
      return hs_error_set(err, HS_EINVAL, "traj.square.span_rad = %g: must be >= 0",
                          p->square.span);
    if (!(isfinite(p->square.frequency) && p->square.frequency > 0.0))
      return hs_error_set(err, HS_EINVAL, "traj.square.frequency_Hz = %g: must be > 0",
                          p->square.frequency);
    if (p->square.joints < 1 || p->square.joints > 3)
      return hs_error_set(err, HS_EINVAL,
                          "traj.square.joints = %d: must be 1 (joint 1), 2 (joint 2) or 3 (both)",
                          p->square.joints);
    for (int i = 0; i < 2; ++i)
      if (!isfinite(p->square.centre[i]))
        return hs_error_set(err, HS_EINVAL, "traj.square.centre_rad[%d] = %g: must be finite",
                            i, p->square.centre[i]);
    tr->end_time = INFINITY;
    return HS_OK;
  case HS_TRAJ_TABLE:
    if (!table || table->ncols != 2 || table->nrows < 1)
      return hs_error_set(err, HS_EINVAL, "traj.kind table: the table of traj.table.file (t_s, "
                          "theta1_rad, theta2_rad) is not loaded");
    tr->table = table;
    tr->end_time = table->t[table->nrows - 1];
    return HS_OK;
  case HS_TRAJ_LINE:
  case HS_TRAJ_WAYPOINTS:
    break;
  case HS_TRAJ_CYCLE:
    tr->cartesian = 1;
    tr->prepared = 1;
    return hs_traj_cycle_init(tr, err);
  default:
    return hs_error_set(err, HS_EINVAL, "traj.kind = %d: must be step, square, line, waypoints, "
                        "table or cycle", (int)p->kind);
  }
  tr->cartesian = 1;
  const hs_traj_line_params *lp = &p->line;
  if (lp->scaling != HS_SCALING_TRAPEZOID && lp->scaling != HS_SCALING_SCURVE &&
      lp->scaling != HS_SCALING_QUINTIC && lp->scaling != HS_SCALING_OPTIMAL)
    return hs_error_set(err, HS_EINVAL,
                        "traj.line.scaling = %d: must be trapezoid, scurve, quintic or optimal",
                        (int)lp->scaling);
  const int optimal = lp->scaling == HS_SCALING_OPTIMAL;
  if (optimal) {
    if (lp->speed != 0.0)
      return hs_error_set(err, HS_EINVAL,
                          "traj.line.speed_m_s = %g m/s: not used with traj.line.scaling = "
                          "optimal (the planner sets the duration, traj.line.margin stretches "
                          "it): set it to 0", lp->speed);
    if (!(isfinite(lp->margin) && lp->margin >= 1.0 && lp->margin <= 100.0))
      return hs_error_set(err, HS_EINVAL, "traj.line.margin = %g: must be in [1, 100] (the "
                          "factor on the minimum time)", lp->margin);
    if (!(isfinite(lp->jerk_limit) && lp->jerk_limit >= 0.0))
      return hs_error_set(err, HS_EINVAL, "traj.line.jerk_limit_m_s3 = %g m/s^3: must be >= 0 "
                          "(0 = none)", lp->jerk_limit);
    if (!(isfinite(lp->torque_fraction) && lp->torque_fraction > 0.0 &&
          lp->torque_fraction <= 1.0))
      return hs_error_set(err, HS_EINVAL, "traj.line.torque_fraction = %g: must be in (0, 1]",
                          lp->torque_fraction);
    if (!(isfinite(lp->flow_fraction) && lp->flow_fraction > 0.0 && lp->flow_fraction <= 1.0))
      return hs_error_set(err, HS_EINVAL, "traj.line.flow_fraction = %g: must be in (0, 1]",
                          lp->flow_fraction);
  } else if (!(isfinite(lp->speed) && lp->speed > 0.0)) {
    return hs_error_set(err, HS_EINVAL, "traj.line.speed_m_s = %g: must be > 0", lp->speed);
  }
  int rc = hs_traj_shaper_check(tr, err);
  if (rc) return rc;
  if ((lp->scaling == HS_SCALING_TRAPEZOID || lp->scaling == HS_SCALING_SCURVE) &&
      !(lp->accel_fraction > 0.0 && lp->accel_fraction <= 0.5))
    return hs_error_set(err, HS_EINVAL, "traj.line.accel_fraction = %g: must be in (0, 0.5]",
                        lp->accel_fraction);
  /* the points of the path, as a list */
  const double(*pts)[2];
  int npts;
  double line_pts[2][2];
  if (p->kind == HS_TRAJ_LINE) {
    memcpy(line_pts[0], lp->start, sizeof line_pts[0]);
    memcpy(line_pts[1], lp->end, sizeof line_pts[1]);
    pts = (const double(*)[2])line_pts;
    npts = 2;
  } else {
    npts = p->waypoints.count;
    if (npts < 2 || npts > HS_TRAJ_MAX_WAYPOINTS)
      return hs_error_set(err, HS_EINVAL, "traj.waypoints.points_m: %d points, must be in [2, %d]", npts,
                          HS_TRAJ_MAX_WAYPOINTS);
    if (!(isfinite(p->waypoints.dwell) && p->waypoints.dwell >= 0.0))
      return hs_error_set(err, HS_EINVAL, "traj.waypoints.dwell_s = %g: must be >= 0",
                          p->waypoints.dwell);
    pts = (const double(*)[2])p->waypoints.point;
  }
  char where[96];
  for (int k = 0; k < npts; ++k) {
    if (p->kind == HS_TRAJ_LINE) snprintf(where, sizeof where, "traj.line.%s", k ? "end_m" : "start_m");
    else snprintf(where, sizeof where, "traj.waypoints.points_m[%d]", k);
    if (!(isfinite(pts[k][0]) && isfinite(pts[k][1])))
      return hs_error_set(err, HS_EINVAL, "%s = (%g, %g) m: must be finite", where, pts[k][0],
                          pts[k][1]);
    double th[2];
    if (hs_traj_cart_point(tr, pts[k], th) != HS_OK) return hs_traj_unreachable(tr, err, where, pts[k]);
  }
  tr->nseg = npts - 1;
  for (int k = 0; k < tr->nseg; ++k) {
    double dx = pts[k + 1][0] - pts[k][0], dy = pts[k + 1][1] - pts[k][1];
    double len = hypot(dx, dy);
    if (!(len > 0.0)) {
      if (p->kind == HS_TRAJ_LINE)
        return hs_error_set(err, HS_EINVAL,
                            "traj.line: start = end = (%g, %g) m: the line has zero length",
                            pts[k][0], pts[k][1]);
      return hs_error_set(err, HS_EINVAL,
                          "traj.waypoints.points_m[%d] = points_m[%d] = (%g, %g) m: zero-length "
                          "segment", k, k + 1, pts[k][0], pts[k][1]);
    }
    tr->seg_length[k] = len;
    tr->seg_base[k] = optimal ? NAN : len / lp->speed;
    tr->length += len;
    /* the whole segment must be reachable: the annulus is not convex (a chord can pass
     * through the inner hole) */
    for (int j = 1; j < HS_TRAJ_CHECK_SAMPLES; ++j) {
      double w = (double)j / HS_TRAJ_CHECK_SAMPLES;
      double q[2] = {pts[k][0] + w * dx, pts[k][1] + w * dy}, th[2];
      if (hs_traj_cart_point(tr, q, th) != HS_OK) {
        if (p->kind == HS_TRAJ_LINE)
          snprintf(where, sizeof where, "traj.line: point at %.4g m along the line", w * len);
        else
          snprintf(where, sizeof where, "traj.waypoints: point at %.4g m along segment %d -> %d",
                   w * len, k, k + 1);
        return hs_traj_unreachable(tr, err, where, q);
      }
    }
  }
  if (hs_traj_needs_prepare(tr)) {
    tr->end_time = NAN;
    return HS_OK;
  }
  tr->prepared = 1;
  hs_traj_layout(tr);
  return HS_OK;
}

/* The memo of hs_traj_eval_cached: the kinematics of a point are a pure function of the
 * point's key (joint set points, or the desired point's position, velocity and
 * acceleration), compared bit for bit, so a hit returns exactly what the computation
 * would. tag tells the two kinds of key apart. */
static int cache_hit(const hs_traj_cache *c, int tag, const double *key, int n,
                     hs_traj_point *out) {
  if (!c || c->tag != tag) return 0;
  /* bit for bit, as memcmp, inline (the call was a third of a resting reference's cost) */
  for (int i = 0; i < n; ++i) {
    uint64_t a, b;
    memcpy(&a, &c->key[i], sizeof a);
    memcpy(&b, &key[i], sizeof b);
    if (a != b) return 0;
  }
  *out = c->pt;
  return 1;
}

static void cache_store(hs_traj_cache *c, int tag, const double *key, int n,
                        const hs_traj_point *pt, int rc) {
  if (!c) return;
  c->tag = rc == HS_OK ? tag : 0; /* a failure is not memoised */
  memcpy(c->key, key, sizeof(double) * (size_t)n);
  c->pt = *pt;
}

enum { TAG_JOINT = 1, TAG_CART = 2 };

static void fill_joint_uncached(const hs_traj *tr, const double th[2], hs_traj_point *out) {
  out->theta[0] = th[0];
  out->theta[1] = th[1];
  out->theta_rate[0] = out->theta_rate[1] = 0.0;
  double fk[2];
  hs_arm_fk(tr->arm, th[0], th[1], fk);
  out->pos[0] = tr->a0[0] + fk[0];
  out->pos[1] = tr->a0[1] + fk[1];
  out->vel[0] = out->vel[1] = 0.0;
  out->acc[0] = out->acc[1] = 0.0;
  out->theta_acc[0] = out->theta_acc[1] = 0.0;
}

static void fill_joint(const hs_traj *tr, hs_traj_cache *c, const double th[2],
                       hs_traj_point *out) {
  if (cache_hit(c, TAG_JOINT, th, 2, out)) return;
  fill_joint_uncached(tr, th, out);
  cache_store(c, TAG_JOINT, th, 2, out, HS_OK);
}

static int cart_fill(const hs_traj *tr, hs_traj_cache *c, const double pos[2],
                     const double vel[2], const double acc[2], hs_traj_point *out) {
  const double key[6] = {pos[0], pos[1], vel[0], vel[1], acc[0], acc[1]};
  if (cache_hit(c, TAG_CART, key, 6, out)) return HS_OK;
  int rc = hs_traj_cart_fill(tr, pos, vel, acc, out);
  cache_store(c, TAG_CART, key, 6, out, rc);
  return rc;
}

static int traj_eval_memo(const hs_traj *tr, hs_traj_cache *c, double t, hs_traj_point *out);

int hs_traj_eval(const hs_traj *tr, double t, hs_traj_point *out) {
  return traj_eval_memo(tr, NULL, t, out);
}

/* The interval [*from, *until) around t over which the reference is the one at t, by the
 * structure of the evaluation below (empty, from = until = 0, where none is known: a
 * table, a move, a dwell). Exact where a predicate on t alone decides (a step's start,
 * a path before its start, a cycle outside its parts); where the evaluation's own
 * rounding decides (a square wave's level, a path's clamp after its end) the interval
 * keeps 1e-9 of the period (of the time) from the boundary, far beyond that rounding. */
static void rest_interval(const hs_traj *tr, double t, double *from, double *until) {
  const hs_traj_params *p = &tr->p;
  const double t0 = p->start_time;
  *from = *until = 0.0;
  switch (p->kind) {
  case HS_TRAJ_JOINT_STEP:
    *from = t < t0 ? -INFINITY : t0;
    *until = t < t0 ? t0 : INFINITY;
    return;
  case HS_TRAJ_JOINT_SQUARE: {
    if (t < t0) {
      *from = -INFINITY;
      *until = t0;
      return;
    }
    /* the level is decided by cycles = (t - t0) f against n and n + 1/2 */
    const double f = p->square.frequency, cycles = (t - t0) * f, n = floor(cycles);
    const double lo = cycles - n < 0.5 ? n : n + 0.5, hi = lo + 0.5;
    const double eps = 1e-9 * (1.0 + hi + fabs(t0) * f);
    *from = lo == 0.0 ? t0 : t0 + (lo + eps) / f;
    *until = t0 + (hi - eps) / f;
    if (!(*from <= t && t < *until)) *from = *until = 0.0;
    return;
  }
  case HS_TRAJ_CYCLE:
    if (t < t0) {
      *from = -INFINITY;
      *until = t0;
    } else if (t >= tr->end_time) {
      *from = tr->end_time;
      *until = INFINITY;
    }
    return;
  case HS_TRAJ_LINE:
  case HS_TRAJ_WAYPOINTS: {
    /* before the start every profile's argument is negative: sigma and its rates are 0
     * (along the path the central differences reach 2e-5 s ahead: not there) */
    if (t < t0 && !(tr->shaper.n > 1 && p->shaper.along_path)) {
      *from = -INFINITY;
      *until = t0;
      return;
    }
    /* after the end the last segment's local time minus each impulse's delay is beyond
     * the profile's duration (seg_duration = profile + shaper, stretch >= 1): clamped */
    const double te = tr->end_time + 1e-9 * (1.0 + fabs(tr->end_time));
    if (tr->nseg > 0 && isfinite(te) && t >= te) {
      *from = te;
      *until = INFINITY;
    }
    return;
  }
  default:
    return;
  }
}

int hs_traj_eval_cached(const hs_traj *tr, hs_traj_cache *c, double t, hs_traj_point *out) {
  if (c && t >= c->rest_from && t < c->rest_until) {
    *out = c->pt;
    return HS_OK;
  }
  int rc = traj_eval_memo(tr, c, t, out);
  if (c && rc == HS_OK && c->tag) {
    rest_interval(tr, t, &c->rest_from, &c->rest_until);
    if (c->rest_from < c->rest_until) c->pt = *out;
  } else if (c) {
    c->rest_from = c->rest_until = 0.0;
  }
  return rc;
}

static int traj_eval_memo(const hs_traj *tr, hs_traj_cache *c, double t, hs_traj_point *out) {
  const hs_traj_params *p = &tr->p;
  if (p->kind == HS_TRAJ_JOINT_STEP) {
    fill_joint(tr, c, t < p->start_time ? p->step.from : p->step.to, out);
    return HS_OK;
  }
  if (p->kind == HS_TRAJ_JOINT_SQUARE) {
    const hs_traj_square_params *sq = &p->square;
    double level = -1.0;
    if (t >= p->start_time) {
      double cycles = (t - p->start_time) * sq->frequency;
      double frac = cycles - floor(cycles);
      level = frac < 0.5 ? 1.0 : -1.0;
    }
    double th[2];
    for (int i = 0; i < 2; ++i)
      th[i] = sq->centre[i] + ((sq->joints >> i) & 1 ? 0.5 * level * sq->span : 0.0);
    fill_joint(tr, c, th, out);
    return HS_OK;
  }
  if (p->kind == HS_TRAJ_TABLE) {
    double th[2], rate[2], J[2][2];
    hs_timetable_eval(tr->table, t, th, rate);
    fill_joint(tr, c, th, out);
    hs_arm_jacobian(tr->arm, th[0], th[1], J);
    for (int i = 0; i < 2; ++i) {
      out->theta_rate[i] = rate[i];
      out->vel[i] = J[i][0] * rate[0] + J[i][1] * rate[1];
    }
    return HS_OK;
  }
  if (!tr->prepared) return HS_EINVAL;
  double pos[2], vel[2], acc[2];
  if (p->kind == HS_TRAJ_CYCLE) {
    hs_traj_cycle_eval(tr, t, pos, vel, acc);
  } else {
    /* the segment (or the dwell/rest around it) */
    const double(*pts)[2] =
        p->kind == HS_TRAJ_LINE ? NULL : (const double(*)[2])p->waypoints.point;
    int k = 0;
    while (k + 1 < tr->nseg && t >= tr->seg_start[k + 1]) ++k;
    const double *a = pts ? pts[k] : p->line.start, *b = pts ? pts[k + 1] : p->line.end;
    double sg, dsg, ddsg;
    hs_traj_segment_sigma(tr, k, t - tr->seg_start[k], &sg, &dsg, &ddsg);
    const double dx = b[0] - a[0], dy = b[1] - a[1];
    pos[0] = a[0] + sg * dx;
    pos[1] = a[1] + sg * dy;
    vel[0] = dsg * dx;
    vel[1] = dsg * dy;
    acc[0] = ddsg * dx;
    acc[1] = ddsg * dy;
  }
  return cart_fill(tr, c, pos, vel, acc, out);
}

int hs_traj_cart_fill(const hs_traj *tr, const double pos[2], const double vel[2],
                      const double acc[2], hs_traj_point *out) {
  for (int i = 0; i < 2; ++i) {
    out->pos[i] = pos[i];
    out->vel[i] = vel[i];
    out->acc[i] = acc[i];
  }
  double th[2];
  if (hs_traj_cart_point(tr, out->pos, th) != HS_OK) return HS_EUNREACHABLE;
  out->theta[0] = th[0];
  out->theta[1] = th[1];
  /* joint rates from J theta_rate = v, accelerations from J theta_acc = a + (the
   * centripetal terms of fk's second derivative); J regular inside the annulus */
  double J[2][2], sc[4];
  hs_arm_jacobian_sc(tr->arm, th[0], th[1], J, sc);
  double det = J[0][0] * J[1][1] - J[0][1] * J[1][0];
  if (fabs(det) > 1e-12) {
    double w1 = (J[1][1] * vel[0] - J[0][1] * vel[1]) / det;
    double w2 = (-J[1][0] * vel[0] + J[0][0] * vel[1]) / det;
    out->theta_rate[0] = w1;
    out->theta_rate[1] = w2;
    const double a1 = tr->arm->p.link_length[0], a2 = tr->arm->p.link_length[1];
    const double w12 = w1 + w2;
    double r0 = acc[0] + a1 * sc[1] * w1 * w1 + a2 * sc[3] * w12 * w12;
    double r1 = acc[1] + a1 * sc[0] * w1 * w1 + a2 * sc[2] * w12 * w12;
    out->theta_acc[0] = (J[1][1] * r0 - J[0][1] * r1) / det;
    out->theta_acc[1] = (-J[1][0] * r0 + J[0][0] * r1) / det;
  } else {
    out->theta_rate[0] = out->theta_rate[1] = 0.0;
    out->theta_acc[0] = out->theta_acc[1] = 0.0;
  }
  return HS_OK;
}

int hs_traj_eval_initial(const hs_traj *tr, hs_traj_point *out) {
  /* every kind holds its initial value for t < t0; at t0 = 0 evaluate just before */
  const double t0 = tr->p.start_time;
  if (tr->p.kind == HS_TRAJ_JOINT_STEP) {
    fill_joint(tr, NULL, tr->p.step.from, out);
    return HS_OK;
  }
  if (tr->p.kind == HS_TRAJ_JOINT_SQUARE) {
    const hs_traj_square_params *sq = &tr->p.square;
    double th[2];
    for (int i = 0; i < 2; ++i)
      th[i] = sq->centre[i] - ((sq->joints >> i) & 1 ? 0.5 * sq->span : 0.0);
    fill_joint(tr, NULL, th, out);
    return HS_OK;
  }
  if (tr->p.kind == HS_TRAJ_TABLE) return hs_traj_eval(tr, tr->table->t[0], out); /* first row */
  return hs_traj_eval(tr, t0, out); /* tau = 0: the first point, at rest */
}

double hs_traj_motion_start(const hs_traj *tr, double t_end) {
  const hs_traj_params *p = &tr->p;
  if (p->kind == HS_TRAJ_JOINT_SQUARE && t_end > p->start_time) {
    double half = 0.5 / p->square.frequency;
    double n = floor((t_end - p->start_time) / half + 1e-9);
    return p->start_time + n * half;
  }
  if (p->kind == HS_TRAJ_TABLE) return tr->table->t[0] > 0.0 ? tr->table->t[0] : 0.0;
  return p->start_time;
}

const char *hs_traj_kind_name(hs_traj_kind k) {
  switch (k) {
  case HS_TRAJ_JOINT_STEP: return "step";
  case HS_TRAJ_JOINT_SQUARE: return "square";
  case HS_TRAJ_LINE: return "line";
  case HS_TRAJ_WAYPOINTS: return "waypoints";
  case HS_TRAJ_TABLE: return "table";
  case HS_TRAJ_CYCLE: return "cycle";
  default: return "?";
  }
}

int hs_traj_kind_parse(const char *s, hs_traj_kind *out) {
  static const hs_traj_kind all[6] = {HS_TRAJ_JOINT_STEP, HS_TRAJ_JOINT_SQUARE, HS_TRAJ_LINE,
                                      HS_TRAJ_WAYPOINTS,  HS_TRAJ_TABLE,        HS_TRAJ_CYCLE};
  if (!s) return HS_EINVAL;
  for (int i = 0; i < 6; ++i)
    if (strcmp(s, hs_traj_kind_name(all[i])) == 0) {
      *out = all[i];
      return HS_OK;
    }
  return HS_EINVAL;
}

const char *hs_time_scaling_name(hs_time_scaling k) {
  switch (k) {
  case HS_SCALING_TRAPEZOID: return "trapezoid";
  case HS_SCALING_SCURVE: return "scurve";
  case HS_SCALING_QUINTIC: return "quintic";
  case HS_SCALING_OPTIMAL: return "optimal";
  default: return "?";
  }
}

int hs_time_scaling_parse(const char *s, hs_time_scaling *out) {
  static const hs_time_scaling all[4] = {HS_SCALING_TRAPEZOID, HS_SCALING_SCURVE,
                                         HS_SCALING_QUINTIC, HS_SCALING_OPTIMAL};
  if (!s) return HS_EINVAL;
  for (int i = 0; i < 4; ++i)
    if (strcmp(s, hs_time_scaling_name(all[i])) == 0) {
      *out = all[i];
      return HS_OK;
    }
  return HS_EINVAL;
}
