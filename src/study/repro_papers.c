/* R1-R5 and R8-R10: the rows of the rig (paper 001's square-wave responses), the
 * arm-step torques and the line (paper 000), from their experiments' records. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "repro.h"

/* R1, R3.sim: the paper's SIMULATION of the rig at gains C1, C2, C3 */
static const char *const k_rig_sim[3] = {"rig-p1", "rig-p2", "rig-p3"};
/* R2, R3.exp: the rig EXPERIMENT (friction, tank pressure, noise); may not exist */
static const char *const k_rig_exp[3] = {"rig-exp-p1", "rig-exp-p2", "rig-exp-p3"};

/* ------------------------------------------------ R1-R3: the rig */

/* s after the first square-wave edge until joint 1 first reaches 98 % of the span
 * (linear interpolation between record rows); +inf if never. */
static double rig_time_to_reach(const hs_experiment *e) {
  const hs_experiment_params *p = hs_experiment_get_params(e);
  const hs_record *rec = hs_experiment_record(e);
  const double t0 = p->traj.start_time, span = p->traj.square.span;
  const double low = p->traj.square.centre[0] - 0.5 * span, level = low + 0.98 * span;
  for (long k = 1; k < rec->nrow; ++k) {
    const double *a = rec->data + (k - 1) * rec->ncol, *b = rec->data + k * rec->ncol;
    if (b[HS_REC_T] < t0 || b[HS_REC_THETA1] < level) continue;
    double ta = a[HS_REC_T], tb = b[HS_REC_T], ya = a[HS_REC_THETA1], yb = b[HS_REC_THETA1];
    double t = ya < level && yb > ya ? ta + (tb - ta) * (level - ya) / (yb - ya) : tb;
    return (t < t0 ? t0 : t) - t0;
  }
  return INFINITY;
}

void hs_rp_rig_rows(repro_ctx *c, repro_run sim[3], repro_run exp_[3]) {
  char id[32];
  for (int i = 0; i < 3; ++i) {
    for (int kind = 0; kind < 2; ++kind) {
      repro_run *u = kind == 0 ? &sim[i] : &exp_[i];
      const char *rid = kind == 0 ? "R1" : "R2", *tid = kind == 0 ? "R3.sim" : "R3.exp";
      if (c->o->groups & HS_REPRO_RIG) hs_rp_run_preset(c, u, kind == 0 ? k_rig_sim[i] : k_rig_exp[i]);
      else snprintf(u->why, sizeof u->why, "not run (group not selected)");
      snprintf(id, sizeof id, "%s.p%d", rid, i + 1);
      char tid_full[32];
      snprintf(tid_full, sizeof tid_full, "%s.p%d", tid, i + 1);
      if (!u->ok) {
        hs_rp_row_unavailable(c->r, id, u->why);
        hs_rp_row_unavailable(c->r, tid_full, u->why);
        continue;
      }
      double tr = rig_time_to_reach(u->e);
      hs_rp_row_set(c->r, id, tr);
      if (isinf(tr)) hs_rp_row_note(hs_rp_row_get(c->r, id), "never reached 98 %% of the span");
      hs_rp_row_note(hs_rp_row_get(c->r, id), "preset %s", u->name);
      hs_rp_row_set(c->r, tid_full, u->s.peak_torque[0]);
    }
  }
}

/* ------------------------------------------------ R4, R5: arm-step torques */

typedef struct torque_events {
  double max, max_time;     /* most positive (in the paper's sign), s after the step */
  double zero_time;         /* first sign change after the max; NaN if none */
  double rev, rev_time;     /* magnitude of the most negative after the zero crossing */
  int flipped;              /* 1: the simulated sign is opposite to the paper's */
} torque_events;

/* Sub-sample extremum of sgn * column col at row k (a local extremum): the vertex of the
 * parabola through rows k-1, k, k+1 (the record's rows are equally spaced). */
static void refine_peak(const hs_record *rec, int col, long k, double sgn, double *value,
                        double *time) {
  const int nc = rec->ncol;
  const double *d = rec->data;
  *value = sgn * d[k * nc + col];
  *time = d[k * nc + HS_REC_T];
  if (k < 1 || k + 1 >= rec->nrow) return;
  double ym = sgn * d[(k - 1) * nc + col], y0 = *value, yp = sgn * d[(k + 1) * nc + col];
  double den = ym - 2.0 * y0 + yp;
  if (den == 0.0) return;
  double off = 0.5 * (ym - yp) / den; /* in rows, |off| <= 0.5 at a true local extremum */
  if (!(fabs(off) <= 0.5)) return;
  double h = 0.5 * (d[(k + 1) * nc + HS_REC_T] - d[(k - 1) * nc + HS_REC_T]);
  *time += off * h;
  *value = y0 - 0.25 * (ym - yp) * off;
}

/* Torque events of record column col. The paper's T1 and T2 start positive (accelerating)
 * and reverse to brake; if the simulated torque's first large excursion (10 % of its peak
 * magnitude) is negative, the signal is negated and flipped = 1: magnitudes compared. */
static void torque_events_of(const hs_record *rec, int col, double t_step, torque_events *ev) {
  const int nc = rec->ncol;
  const double *d = rec->data;
  double peak = 0.0, sgn = 1.0;
  for (long k = 0; k < rec->nrow; ++k) peak = fmax(peak, fabs(d[k * nc + col]));
  for (long k = 0; k < rec->nrow; ++k)
    if (fabs(d[k * nc + col]) >= 0.1 * peak) {
      sgn = d[k * nc + col] < 0.0 ? -1.0 : 1.0;
      break;
    }
  ev->flipped = sgn < 0.0;
  long kmax = 0;
  for (long k = 0; k < rec->nrow; ++k)
    if (sgn * d[k * nc + col] > sgn * d[kmax * nc + col]) kmax = k;
  refine_peak(rec, col, kmax, sgn, &ev->max, &ev->max_time);
  ev->max_time -= t_step;
  ev->zero_time = ev->rev = ev->rev_time = NAN;
  long kz = -1;
  for (long k = kmax + 1; k < rec->nrow; ++k)
    if (sgn * d[k * nc + col] <= 0.0) {
      kz = k;
      break;
    }
  if (kz < 0) return;
  double ya = sgn * d[(kz - 1) * nc + col], yb = sgn * d[kz * nc + col];
  double ta = d[(kz - 1) * nc + HS_REC_T], tb = d[kz * nc + HS_REC_T];
  ev->zero_time = (ya > yb ? ta + (tb - ta) * ya / (ya - yb) : tb) - t_step;
  long kr = kz;
  for (long k = kz; k < rec->nrow; ++k)
    if (sgn * d[k * nc + col] < sgn * d[kr * nc + col]) kr = k;
  refine_peak(rec, col, kr, -sgn, &ev->rev, &ev->rev_time);
  ev->rev_time -= t_step;
}

void hs_rp_arm_rows(repro_ctx *c, repro_run *arm) {
  static const char *const ids[2][5] = {
      {"R4.t1max", "R4.t1max_time", "R4.t1_zero", "R4.t1rev", "R4.t1rev_time"},
      {"R5.t2max", "R5.t2max_time", NULL, "R5.t2rev", "R5.t2rev_time"}};
  memset(arm, 0, sizeof *arm);
  if (c->o->groups & HS_REPRO_ARM) hs_rp_run_preset(c, arm, PRESET_ARM);
  else snprintf(arm->why, sizeof arm->why, "not run (group not selected)");
  for (int j = 0; j < 2; ++j) {
    if (!arm->ok) {
      for (int q = 0; q < 5; ++q)
        if (ids[j][q]) hs_rp_row_unavailable(c->r, ids[j][q], arm->why);
      continue;
    }
    torque_events ev;
    const hs_experiment_params *p = hs_experiment_get_params(arm->e);
    torque_events_of(hs_experiment_record(arm->e), HS_REC_TORQUE1 + j, p->traj.start_time, &ev);
    const double v[5] = {ev.max, ev.max_time, ev.zero_time, ev.rev, ev.rev_time};
    for (int q = 0; q < 5; ++q) {
      if (!ids[j][q]) continue;
      if (isnan(v[q])) hs_rp_row_unavailable(c->r, ids[j][q], "no sign change after the max");
      else hs_rp_row_set(c->r, ids[j][q], v[q]);
      if (ev.flipped && (q == 0 || q == 3))
        hs_rp_row_note(hs_rp_row_get(c->r, ids[j][q]), "simulated sign opposite to the paper's: magnitudes");
    }
  }
}

/* ------------------------------------------------ R8-R10: the line */

void hs_rp_line_rows(repro_ctx *c, repro_run *conv, repro_run *comp, repro_run *damped) {
  memset(conv, 0, sizeof *conv);
  memset(comp, 0, sizeof *comp);
  memset(damped, 0, sizeof *damped);
  if (c->o->groups & HS_REPRO_LINE) {
    hs_rp_run_preset(c, conv, PRESET_CONV);
    hs_rp_run_preset(c, comp, PRESET_COMP);
    hs_rp_run_preset(c, damped, PRESET_DAMPED);
  } else {
    snprintf(conv->why, sizeof conv->why, "not run (group not selected)");
    snprintf(comp->why, sizeof comp->why, "not run (group not selected)");
  }
  static const char *const ids[2][4] = {{"R8.conv", "R9.conv.x", "R9.conv.y", "R10.conv"},
                                        {"R8.comp", "R9.comp.x", "R9.comp.y", "R10.comp"}};
  const repro_run *u[2] = {conv, comp};
  for (int k = 0; k < 2; ++k) {
    if (!u[k]->ok) {
      for (int q = 0; q < 4; ++q) hs_rp_row_unavailable(c->r, ids[k][q], u[k]->why);
      continue;
    }
    const hs_summary *s = &u[k]->s;
    hs_rp_row_set(c->r, ids[k][0], s->max_twist);
    hs_rp_row_set(c->r, ids[k][1], s->max_dx_twist);
    hs_rp_row_set(c->r, ids[k][2], s->max_dy_twist);
    hs_rp_row_set(c->r, ids[k][3], s->t_settle >= 0.0 ? s->t_settle : INFINITY);
    hs_repro_row *w = hs_rp_row_get(c->r, ids[k][3]);
    const hs_experiment_params *p = hs_experiment_get_params(u[k]->e);
    hs_rp_row_note(w, "within %.3g mm of the end point from then on%s", 1e3 * p->settle_tol_pos,
             s->t_settle < 0.0 ? " (never within the run)" : "");
  }
  if (conv->ok && comp->ok) {
    /* qualitative claim: compensation settles faster (never settling = slowest) */
    double tc = hs_rp_row_get(c->r, "R10.conv")->simulated, tm = hs_rp_row_get(c->r, "R10.comp")->simulated;
    int pass = isfinite(tm) && tm < tc;
    hs_rp_row_get(c->r, "R10.conv")->pass = pass;
    hs_rp_row_get(c->r, "R10.comp")->pass = pass;
  }
}
