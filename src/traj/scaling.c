/* Segment timing of Cartesian paths: the planned (optimal) profiles, input shaping of the
 * normalised profile, the layout of segments and dwells. See traj.h. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "hscara/analysis.h"
#include "hscara/plant.h"
#include "traj_internal.h"

static int is_path(const hs_traj *tr) {
  return tr->p.kind == HS_TRAJ_LINE || tr->p.kind == HS_TRAJ_WAYPOINTS;
}

int hs_traj_needs_prepare(const hs_traj *tr) {
  if (!is_path(tr)) return 0;
  return tr->p.line.scaling == HS_SCALING_OPTIMAL ||
         (tr->p.shaper.kind != HS_SHAPER_NONE && tr->p.shaper.from_model);
}

int hs_traj_shaper_check(hs_traj *tr, hs_error *err) {
  const hs_traj_shaper_params *sp = &tr->p.shaper;
  hs_shaper_design(HS_SHAPER_NONE, 1.0, 0.0, 0.0, &tr->shaper, NULL);
  tr->shaper_stretch = 1.0;
  if (sp->kind != HS_SHAPER_NONE && sp->kind != HS_SHAPER_ZV && sp->kind != HS_SHAPER_ZVD &&
      sp->kind != HS_SHAPER_EI)
    return hs_error_set(err, HS_EINVAL, "traj.shaper.kind = %d: must be none, zv, zvd or ei",
                        (int)sp->kind);
  if (sp->kind == HS_SHAPER_NONE) return HS_OK;
  if (sp->along_path && !sp->from_model)
    return hs_error_set(err, HS_EINVAL, "traj.shaper.along_path = true needs "
                        "traj.shaper.from_model = true (the frequency along the path comes "
                        "from the model)");
  if (sp->kind == HS_SHAPER_EI && !(isfinite(sp->ei_vtol) && sp->ei_vtol > 0.0 &&
                                    sp->ei_vtol < 0.5))
    return hs_error_set(err, HS_EINVAL, "traj.shaper.ei_vtol = %g: must be in (0, 0.5)",
                        sp->ei_vtol);
  if (sp->from_model) return HS_OK; /* designed by hs_traj_prepare */
  if (!(isfinite(sp->frequency) && sp->frequency > 0.0))
    return hs_error_set(err, HS_EINVAL, "traj.shaper.frequency_Hz = %g Hz: must be > 0 when "
                        "traj.shaper.from_model is false", sp->frequency);
  return hs_shaper_design(sp->kind, 2.0 * HS_PI * sp->frequency, sp->damping, sp->ei_vtol,
                          &tr->shaper, err);
}

void hs_traj_layout(hs_traj *tr) {
  const double extra = hs_shaper_duration(&tr->shaper) * tr->shaper_stretch;
  double t = tr->p.start_time;
  for (int k = 0; k < tr->nseg; ++k) {
    tr->seg_start[k] = t;
    tr->seg_duration[k] = tr->seg_base[k] + extra;
    t += tr->seg_duration[k];
    if (k + 1 < tr->nseg) t += tr->p.waypoints.dwell;
  }
  tr->end_time = t;
}

/* The unshaped normalised profile of segment k at local time tl. */
static void base_sigma(const hs_traj *tr, int k, double tl, double *sg, double *dsg,
                       double *ddsg) {
  const hs_traj_line_params *lp = &tr->p.line;
  if (lp->scaling == HS_SCALING_OPTIMAL) {
    const double m = lp->margin, L = tr->seg_length[k];
    double s, sd, sdd;
    hs_double_s_eval(&tr->seg_profile[k], tl / m, &s, &sd, &sdd);
    *sg = s / L;
    *dsg = sd / (m * L);
    *ddsg = sdd / (m * m * L);
    return;
  }
  const double T = tr->seg_base[k];
  double s, ds, dds;
  hs_time_scaling_eval2(lp->scaling, lp->accel_fraction, tl / T, &s, &ds, &dds);
  *sg = s;
  *dsg = ds / T;
  *ddsg = dds / (T * T);
}

/* The mode's frequency at sigma of segment k (along_path table, linear). */
static double mode_at(const hs_traj *tr, int k, double sg) {
  double r = sg * (HS_TRAJ_MODE_POINTS - 1);
  int j = (int)floor(r);
  if (j < 0) j = 0;
  if (j > HS_TRAJ_MODE_POINTS - 2) j = HS_TRAJ_MODE_POINTS - 2;
  double w = r - j;
  if (w > 1.0) w = 1.0;
  if (w < 0.0) w = 0.0;
  return (1.0 - w) * tr->seg_mode[k][j] + w * tr->seg_mode[k][j + 1];
}

static double shaped_value(const hs_traj *tr, int k, double tl) {
  const hs_shaper *sh = &tr->shaper;
  double sg0, d1, d2;
  base_sigma(tr, k, tl, &sg0, &d1, &d2);
  const double scale = sh->omega / mode_at(tr, k, sg0);
  double v = 0.0;
  for (int i = 0; i < sh->n; ++i) {
    double s, a, b;
    base_sigma(tr, k, tl - sh->time[i] * scale, &s, &a, &b);
    v += sh->amp[i] * s;
  }
  return v;
}

void hs_traj_segment_sigma(const hs_traj *tr, int k, double tl, double *sg, double *dsg,
                           double *ddsg) {
  const hs_shaper *sh = &tr->shaper;
  if (sh->n <= 1) {
    base_sigma(tr, k, tl, sg, dsg, ddsg);
    return;
  }
  if (tr->p.shaper.along_path) {
    /* delays vary with the pose: derivatives by central differences (the profile is C2) */
    const double d = 2e-5;
    const double vm = shaped_value(tr, k, tl - d), v0 = shaped_value(tr, k, tl),
                 vp = shaped_value(tr, k, tl + d);
    *sg = v0;
    *dsg = (vp - vm) / (2.0 * d);
    *ddsg = (vp - 2.0 * v0 + vm) / (d * d);
    if (tl >= tr->seg_duration[k]) *dsg = *ddsg = 0.0, *sg = 1.0;
    return;
  }
  double s = 0.0, ds = 0.0, dds = 0.0;
  for (int i = 0; i < sh->n; ++i) {
    double a, b, c;
    base_sigma(tr, k, tl - sh->time[i], &a, &b, &c);
    s += sh->amp[i] * a;
    ds += sh->amp[i] * b;
    dds += sh->amp[i] * c;
  }
  *sg = s;
  *dsg = ds;
  *ddsg = dds;
}

static void seg_points(const hs_traj *tr, int k, const double **a, const double **b) {
  if (tr->p.kind == HS_TRAJ_LINE) {
    *a = tr->p.line.start;
    *b = tr->p.line.end;
  } else {
    *a = tr->p.waypoints.point[k];
    *b = tr->p.waypoints.point[k + 1];
  }
}

/* The twist mode of the closed joint-1 loop at the pose of point p. */
static int mode_at_point(const hs_traj *tr, const hs_model *m, const hs_j1_pd *pd,
                         const double p[2], double *w, double *z, hs_error *err) {
  double th[2];
  if (hs_traj_cart_point(tr, p, th) != HS_OK)
    return hs_traj_unreachable(tr, err, "traj.shaper: pose", p);
  hs_j1_model lm;
  int rc = hs_j1_model_build(m, pd, th, &lm, err);
  if (rc && err) {
    char msg[HS_ERRMSG_LEN];
    snprintf(msg, sizeof msg, "%s", err->msg);
    return hs_error_set(err, rc, "traj.shaper.from_model: %s", msg);
  }
  if (rc) return rc;
  if (hs_j1_twist_mode(&lm, w, z) != HS_OK)
    return hs_error_set(err, HS_EINVAL, "traj.shaper.from_model: the twist mode at (%g, %g) m "
                        "was not found", p[0], p[1]);
  return HS_OK;
}

int hs_traj_prepare(hs_traj *tr, const hs_model *m, const hs_j1_pd *pd, hs_error *err) {
  if (!hs_traj_needs_prepare(tr) || tr->prepared) return HS_OK;
  const hs_traj_params *p = &tr->p;
  int rc;
  if (p->line.scaling == HS_SCALING_OPTIMAL) {
    hs_plan_config cfg;
    hs_plan_config_default(&cfg);
    cfg.torque_fraction = p->line.torque_fraction;
    cfg.flow_fraction = p->line.flow_fraction;
    cfg.jerk = p->line.jerk_limit;
    hs_plan_limits lim;
    if ((rc = hs_plan_limits_init(&lim, m, p->elbow, &cfg, err))) return rc;
    for (int k = 0; k < tr->nseg; ++k) {
      const double *a, *b;
      seg_points(tr, k, &a, &b);
      hs_segment_plan sp;
      if ((rc = hs_plan_segment(&lim, &cfg, a, b, &sp, err))) {
        if (err && tr->nseg > 1) {
          char msg[HS_ERRMSG_LEN];
          snprintf(msg, sizeof msg, "%s", err->msg);
          hs_error_set(err, rc, "traj.waypoints: segment %d -> %d: %s", k, k + 1, msg);
        }
        return rc;
      }
      tr->seg_profile[k] = sp.profile;
      tr->seg_tmin[k] = sp.t_min;
      tr->seg_ttopp[k] = sp.t_topp;
      tr->seg_base[k] = sp.t_min * p->line.margin;
    }
  }
  if (p->shaper.kind != HS_SHAPER_NONE && p->shaper.from_model) {
    const double *a, *b;
    seg_points(tr, 0, &a, &b);
    double w0, z0;
    if ((rc = mode_at_point(tr, m, pd, a, &w0, &z0, err))) return rc;
    if ((rc = hs_shaper_design(p->shaper.kind, w0, z0, p->shaper.ei_vtol, &tr->shaper, err)))
      return rc;
    tr->shaper_stretch = 1.0;
    for (int k = 0; k < tr->nseg; ++k) {
      seg_points(tr, k, &a, &b);
      for (int j = 0; j < HS_TRAJ_MODE_POINTS; ++j) {
        double w = w0;
        if (p->shaper.along_path) {
          const double f = (double)j / (HS_TRAJ_MODE_POINTS - 1);
          const double q[2] = {a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])};
          double z;
          if ((rc = mode_at_point(tr, m, pd, q, &w, &z, err))) return rc;
          if (w0 / w > tr->shaper_stretch) tr->shaper_stretch = w0 / w;
        }
        tr->seg_mode[k][j] = w;
      }
    }
  }
  tr->prepared = 1;
  hs_traj_layout(tr);
  return HS_OK;
}
