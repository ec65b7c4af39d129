/* hscara reproduce: published numbers vs simulation, the sizing study, the figures.
 * Definitions of every quantity are in docs/reproduce.md. */
#define _POSIX_C_SOURCE 200809L
#include "hscara/reproduce.h"

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "hscara/arm.h"
#include "hscara/experiment.h"
#include "hscara/plot.h"
#include "outfile.h"

/* ------------------------------------------------ which preset gives which rows */

/* R1, R3.sim: the paper's SIMULATION of the rig at gains C1, C2, C3 */
static const char *const k_rig_sim[3] = {"rig-p1", "rig-p2", "rig-p3"};
/* R2, R3.exp: the rig EXPERIMENT (friction, tank pressure, noise); may not exist */
static const char *const k_rig_exp[3] = {"rig-exp-p1", "rig-exp-p2", "rig-exp-p3"};
#define PRESET_ARM "arm-step"           /* R4, R5 */
#define PRESET_CONV "line-conventional" /* R8, R9, R10 */
#define PRESET_COMP "line-compensated"  /* R8, R9, R10 */
#define PRESET_DAMPED "line-damped"     /* Fig. 13's third curve (docs/findings.md 1) */
#define PRESET_SIZING "arm-step"        /* R6, R7: controller, plant and payload */

/* ------------------------------------------------ the sizing study's fixed choices */

#define SIZING_SUPPLY_HIGH 20.7e6   /* Pa gauge: paper 001's simulation */
#define SIZING_SUPPLY_LOW 14.9e6    /* Pa gauge: the lab's supply */
#define SIZING_DMAX 1.13            /* m: the published displacement of R6 */
#define SIZING_STOP_MARGIN (10.0 * HS_DEG) /* rad: set points stay this far from stops */
#define SIZING_MIN_DURATION 1.2     /* s: runs at least this long (settling of slow sizes) */
#define VALVE_MASS 1.0              /* kg: G761-class valve, not scaled with D_M */
static const double k_envelope_d[] = {0.10, 0.20, 0.30, 0.40, 0.50, 0.60,
                                      0.70, 0.80, 0.90, 1.00, SIZING_DMAX};
#define N_ENVELOPE ((int)(sizeof k_envelope_d / sizeof k_envelope_d[0]))
static const double k_sweep_dm[] = {1.5e-5, 2.0e-5, 2.5e-5, 3.0e-5, 3.5e-5,
                                    4.0e-5, 5.0e-5, 6.5e-5, 8.0e-5};
#define N_SWEEP_DEFAULT ((int)(sizeof k_sweep_dm / sizeof k_sweep_dm[0]))
#define DM_PUBLISHED 4.0e-5
#define RAD2DEG (180.0 / HS_PI)

/* ------------------------------------------------ the rows */

typedef struct row_spec {
  const char *id, *quantity, *unit;
  double published; /* in unit */
  double scale;     /* unit per SI unit */
} row_spec;

#define NA NAN
static const row_spec k_rows[] = {
    {"R1.p1", "rig sim C1 (low P): time to reach 17.64 deg", "s", 0.217, 1.0},
    {"R1.p2", "rig sim C2 (mid P): time to reach 17.64 deg", "s", 0.077, 1.0},
    {"R1.p3", "rig sim C3 (high P): time to reach 17.64 deg", "s", 0.074, 1.0},
    {"R2.p1", "rig exp C1 (low P): time to reach 17.64 deg", "s", 0.320, 1.0},
    {"R2.p2", "rig exp C2 (mid P): time to reach 17.64 deg", "s", 0.239, 1.0},
    {"R2.p3", "rig exp C3 (high P): time to reach 17.64 deg", "s", 0.117, 1.0},
    {"R3.sim.p1", "rig sim C1: peak |torque|", "N m", 220.0, 1.0},
    {"R3.sim.p2", "rig sim C2: peak |torque|", "N m", 320.0, 1.0},
    {"R3.sim.p3", "rig sim C3: peak |torque|", "N m", 395.0, 1.0},
    {"R3.exp.p1", "rig exp C1: peak |torque|", "N m", 270.0, 1.0},
    {"R3.exp.p2", "rig exp C2: peak |torque|", "N m", 390.0, 1.0},
    {"R3.exp.p3", "rig exp C3: peak |torque|", "N m", 440.0, 1.0},
    {"R4.t1max", "arm step: T1 max", "N m", 770.0, 1.0},
    {"R4.t1max_time", "arm step: time of T1 max", "s", 0.014, 1.0},
    {"R4.t1_zero", "arm step: T1 zero crossing after its max", "s", 0.079, 1.0},
    {"R4.t1rev", "arm step: T1 reverse max (magnitude)", "N m", 860.0, 1.0},
    {"R4.t1rev_time", "arm step: time of T1 reverse max", "s", 0.104, 1.0},
    {"R5.t2max", "arm step: T2 max", "N m", 283.0, 1.0},
    {"R5.t2max_time", "arm step: time of T2 max", "s", 0.015, 1.0},
    {"R5.t2rev", "arm step: T2 reverse max (magnitude)", "N m", 245.0, 1.0},
    {"R5.t2rev_time", "arm step: time of T2 reverse max", "s", 0.105, 1.0},
    {"R6.avg_speed", "envelope 1.13 m move: average EE speed", "m/s", 4.8, 1.0},
    {"R6.peak_speed", "envelope 1.13 m move: peak EE speed", "m/s", 6.1, 1.0},
    {"R6.joint1_speed", "envelope: max joint 1 speed", "deg/s", 490.0, RAD2DEG},
    {"R6.joint2_speed", "envelope: max joint 2 speed", "deg/s", 550.0, RAD2DEG},
    {"R6.torque1", "envelope: max |T1|", "N m", 1470.0, 1.0},
    {"R6.torque2", "envelope: max |T2|", "N m", 480.0, 1.0},
    {"R7.displacement", "sizing: D_M of the fastest 1.13 m move", "m^3/rad", DM_PUBLISHED, 1.0},
    {"R8.conv", "line conventional: max column twist", "deg", 7.2, RAD2DEG},
    {"R8.comp", "line compensated: max column twist", "deg", 2.4, RAD2DEG},
    {"R9.conv.x", "line conventional: max EE x deflection by twist", "mm", 82.0, 1e3},
    {"R9.conv.y", "line conventional: max EE y deflection by twist", "mm", 94.0, 1e3},
    {"R9.comp.x", "line compensated: max EE x deflection by twist", "mm", 30.0, 1e3},
    {"R9.comp.y", "line compensated: max EE y deflection by twist", "mm", 21.0, 1e3},
    {"R10.conv", "line conventional: settling time (comp < conv?)", "s", NA, 1.0},
    {"R10.comp", "line compensated: settling time (comp < conv?)", "s", NA, 1.0},
};
#define N_ROWS ((int)(sizeof k_rows / sizeof k_rows[0]))

const char *const *hs_repro_row_ids(void) {
  static const char *ids[N_ROWS + 1];
  if (!ids[0])
    for (int i = 0; i < N_ROWS; ++i) ids[i] = k_rows[i].id;
  return ids;
}

static hs_repro_row *row_get(hs_repro_result *r, const char *id) {
  for (int i = 0; i < r->nrows; ++i)
    if (strcmp(r->rows[i].id, id) == 0) return &r->rows[i];
  return NULL; /* cannot happen for the ids of k_rows */
}

const hs_repro_row *hs_repro_find(const hs_repro_result *r, const char *id) {
  for (int i = 0; r && id && i < r->nrows; ++i)
    if (strcmp(r->rows[i].id, id) == 0) return &r->rows[i];
  return NULL;
}

static void row_note(hs_repro_row *w, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
static void row_note(hs_repro_row *w, const char *fmt, ...) {
  size_t used = strlen(w->note);
  if (used + 3 >= sizeof w->note) return;
  if (used) {
    strcpy(w->note + used, "; ");
    used += 2;
  }
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(w->note + used, sizeof w->note - used, fmt, ap);
  va_end(ap);
}

/* Fills a quantitative row from its SI value (+inf: "never"). */
static void row_set(hs_repro_result *r, const char *id, double si) {
  hs_repro_row *w = row_get(r, id);
  const row_spec *s = &k_rows[w - r->rows];
  w->available = 1;
  w->simulated = isinf(si) ? si : si * s->scale;
  w->rel_error = isfinite(w->published) && w->published != 0.0
                     ? (w->simulated - w->published) / w->published
                     : NAN;
  w->pass = isfinite(w->rel_error) && fabs(w->rel_error) <= HS_REPRO_TOL;
}

static void row_unavailable(hs_repro_result *r, const char *id, const char *why) {
  hs_repro_row *w = row_get(r, id);
  w->available = 0;
  w->pass = 0;
  w->simulated = w->rel_error = NAN;
  row_note(w, "%s", why);
}

/* ------------------------------------------------ running experiments */

typedef struct ctx {
  const hs_repro_options *o;
  hs_repro_result *r;
  hs_error first;      /* first failure */
  double t0;           /* wall clock at the start */
  int nrun;
} ctx;

static double wall_now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void progress(ctx *c, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
static void progress(ctx *c, const char *fmt, ...) {
  if (!c->o->progress) return;
  char msg[512];
  int n = snprintf(msg, sizeof msg, "[%6.2f s] ", wall_now() - c->t0);
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(msg + n, sizeof msg - (size_t)n, fmt, ap);
  va_end(ap);
  c->o->progress(c->o->progress_ctx, msg);
}

/* One experiment, its record kept for the figures. */
typedef struct run {
  const char *name;
  int present;         /* the preset exists */
  int ok;              /* ran to the end */
  hs_experiment *e;
  hs_summary s;
  char why[160];       /* why not ok */
} run;

static void run_failed(ctx *c, run *u, const hs_error *err) {
  ++c->r->failures;
  if (c->first.code == HS_OK) {
    c->first.code = err->code;
    snprintf(c->first.msg, sizeof c->first.msg, "%.60s: %.400s", u->name, err->msg);
  }
  snprintf(u->why, sizeof u->why, "simulation %s failed: %.120s", u->name, err->msg);
  progress(c, "%s FAILED: %s", u->name, err->msg);
}

/* Creates and runs p; keep_record: 1 keeps the experiment in u->e. */
static void run_params(ctx *c, run *u, const hs_experiment_params *p, int keep_record) {
  hs_error err = {0};
  double t = wall_now();
  u->ok = 0;
  if (hs_experiment_create(p, &u->e, &err) != HS_OK) {
    run_failed(c, u, &err);
    return;
  }
  int rc = hs_experiment_run(u->e, &err);
  ++c->nrun;
  if (rc != HS_OK) {
    run_failed(c, u, &err);
  } else {
    u->ok = 1;
    hs_experiment_summary(u->e, &u->s);
    progress(c, "%-34s %.3g s simulated in %.3g s", u->name, u->s.sim_time, wall_now() - t);
  }
  if (!keep_record || !u->ok) hs_experiment_free(&u->e);
}

static void run_preset(ctx *c, run *u, const char *name) {
  memset(u, 0, sizeof *u);
  u->name = name;
  hs_experiment_params p;
  if (hs_experiment_preset(name, &p) != HS_OK) {
    snprintf(u->why, sizeof u->why, "not available: no preset '%s'", name);
    progress(c, "%-34s not available (no such preset)", name);
    return;
  }
  u->present = 1;
  run_params(c, u, &p, 1);
}

/* A column of the record as a new array times scale (free with free()). */
static double *rec_column(const hs_record *rec, int col, double scale) {
  double *v = malloc(sizeof(double) * (size_t)(rec->nrow > 0 ? rec->nrow : 1));
  if (!v) return NULL;
  for (long k = 0; k < rec->nrow; ++k) v[k] = scale * rec->data[k * rec->ncol + col];
  return v;
}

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

static void rig_rows(ctx *c, run sim[3], run exp_[3]) {
  char id[32];
  for (int i = 0; i < 3; ++i) {
    for (int kind = 0; kind < 2; ++kind) {
      run *u = kind == 0 ? &sim[i] : &exp_[i];
      const char *rid = kind == 0 ? "R1" : "R2", *tid = kind == 0 ? "R3.sim" : "R3.exp";
      if (c->o->groups & HS_REPRO_RIG) run_preset(c, u, kind == 0 ? k_rig_sim[i] : k_rig_exp[i]);
      else snprintf(u->why, sizeof u->why, "not run (group not selected)");
      snprintf(id, sizeof id, "%s.p%d", rid, i + 1);
      char tid_full[32];
      snprintf(tid_full, sizeof tid_full, "%s.p%d", tid, i + 1);
      if (!u->ok) {
        row_unavailable(c->r, id, u->why);
        row_unavailable(c->r, tid_full, u->why);
        continue;
      }
      double tr = rig_time_to_reach(u->e);
      row_set(c->r, id, tr);
      if (isinf(tr)) row_note(row_get(c->r, id), "never reached 98 %% of the span");
      row_note(row_get(c->r, id), "preset %s", u->name);
      row_set(c->r, tid_full, u->s.peak_torque[0]);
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

static void arm_rows(ctx *c, run *arm) {
  static const char *const ids[2][5] = {
      {"R4.t1max", "R4.t1max_time", "R4.t1_zero", "R4.t1rev", "R4.t1rev_time"},
      {"R5.t2max", "R5.t2max_time", NULL, "R5.t2rev", "R5.t2rev_time"}};
  memset(arm, 0, sizeof *arm);
  if (c->o->groups & HS_REPRO_ARM) run_preset(c, arm, PRESET_ARM);
  else snprintf(arm->why, sizeof arm->why, "not run (group not selected)");
  for (int j = 0; j < 2; ++j) {
    if (!arm->ok) {
      for (int q = 0; q < 5; ++q)
        if (ids[j][q]) row_unavailable(c->r, ids[j][q], arm->why);
      continue;
    }
    torque_events ev;
    const hs_experiment_params *p = hs_experiment_get_params(arm->e);
    torque_events_of(hs_experiment_record(arm->e), HS_REC_TORQUE1 + j, p->traj.start_time, &ev);
    const double v[5] = {ev.max, ev.max_time, ev.zero_time, ev.rev, ev.rev_time};
    for (int q = 0; q < 5; ++q) {
      if (!ids[j][q]) continue;
      if (isnan(v[q])) row_unavailable(c->r, ids[j][q], "no sign change after the max");
      else row_set(c->r, ids[j][q], v[q]);
      if (ev.flipped && (q == 0 || q == 3))
        row_note(row_get(c->r, ids[j][q]), "simulated sign opposite to the paper's: magnitudes");
    }
  }
}

/* ------------------------------------------------ R8-R10: the line */

static void line_rows(ctx *c, run *conv, run *comp, run *damped) {
  memset(conv, 0, sizeof *conv);
  memset(comp, 0, sizeof *comp);
  memset(damped, 0, sizeof *damped);
  if (c->o->groups & HS_REPRO_LINE) {
    run_preset(c, conv, PRESET_CONV);
    run_preset(c, comp, PRESET_COMP);
    run_preset(c, damped, PRESET_DAMPED);
  } else {
    snprintf(conv->why, sizeof conv->why, "not run (group not selected)");
    snprintf(comp->why, sizeof comp->why, "not run (group not selected)");
  }
  static const char *const ids[2][4] = {{"R8.conv", "R9.conv.x", "R9.conv.y", "R10.conv"},
                                        {"R8.comp", "R9.comp.x", "R9.comp.y", "R10.comp"}};
  const run *u[2] = {conv, comp};
  for (int k = 0; k < 2; ++k) {
    if (!u[k]->ok) {
      for (int q = 0; q < 4; ++q) row_unavailable(c->r, ids[k][q], u[k]->why);
      continue;
    }
    const hs_summary *s = &u[k]->s;
    row_set(c->r, ids[k][0], s->max_twist);
    row_set(c->r, ids[k][1], s->max_dx_twist);
    row_set(c->r, ids[k][2], s->max_dy_twist);
    row_set(c->r, ids[k][3], s->t_settle >= 0.0 ? s->t_settle : INFINITY);
    hs_repro_row *w = row_get(c->r, ids[k][3]);
    const hs_experiment_params *p = hs_experiment_get_params(u[k]->e);
    row_note(w, "within %.3g mm of the end point from then on%s", 1e3 * p->settle_tol_pos,
             s->t_settle < 0.0 ? " (never within the run)" : "");
  }
  if (conv->ok && comp->ok) {
    /* qualitative claim: compensation settles faster (never settling = slowest) */
    double tc = row_get(c->r, "R10.conv")->simulated, tm = row_get(c->r, "R10.comp")->simulated;
    int pass = isfinite(tm) && tm < tc;
    row_get(c->r, "R10.conv")->pass = pass;
    row_get(c->r, "R10.comp")->pass = pass;
  }
}

/* ------------------------------------------------ R6, R7: the sizing study */

typedef struct envelope_geom {
  double theta1c;  /* rad, joint 1 centre line: mid-way between its stops */
  double theta2;   /* rad, joint 2, fixed during the moves */
  double reach;    /* m, |joint 1 -> EE| at theta2 */
} envelope_geom;

/* Joint 2 fixed, joint 1 symmetric about the middle of its stops; the reach is chosen so
 * that the largest move (SIZING_DMAX) uses joint 1 up to SIZING_STOP_MARGIN from its
 * stops. Fails if that reach needs joint 2 closer than the margin to its stops. */
static int envelope_geometry(const hs_experiment_params *p, envelope_geom *g, hs_error *err) {
  const hs_actuator_params *a1 = &p->plant.actuator[0], *a2 = &p->plant.actuator[1];
  const double l1 = p->plant.arm.link_length[0], l2 = p->plant.arm.link_length[1];
  const double half = 0.5 * (a1->angle_max - a1->angle_min) - SIZING_STOP_MARGIN;
  if (!(half > 0.0 && half < 0.5 * HS_PI))
    return hs_error_set(err, HS_EINVAL, "sizing: joint 1 stops [%g, %g] deg leave no room",
                        a1->angle_min * RAD2DEG, a1->angle_max * RAD2DEG);
  g->theta1c = 0.5 * (a1->angle_min + a1->angle_max);
  g->reach = SIZING_DMAX / (2.0 * sin(half));
  double c2 = (g->reach * g->reach - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
  if (!(c2 >= -1.0 && c2 <= 1.0))
    return hs_error_set(err, HS_EINVAL, "sizing: a %.3g m move does not fit the arm (reach %.3g m)",
                        SIZING_DMAX, g->reach);
  g->theta2 = acos(c2); /* elbow +1 */
  if (g->theta2 < a2->angle_min + SIZING_STOP_MARGIN || g->theta2 > a2->angle_max - SIZING_STOP_MARGIN)
    return hs_error_set(err, HS_EINVAL, "sizing: joint 2 at %.3g deg is too near its stops",
                        g->theta2 * RAD2DEG);
  return HS_OK;
}

/* The actuator scaled geometrically to displacement dm from the reference ref (same
 * shape, length scale (dm/dm_ref)^(1/3)): housing and rotor masses and the dead volume
 * scale with dm, inertias with dm^(5/3); the valve's mass does not scale. */
static void scale_actuators(hs_experiment_params *p, const hs_experiment_params *ref, double dm) {
  for (int i = 0; i < 2; ++i) {
    const double s = dm / ref->plant.actuator[i].displacement, s53 = pow(s, 5.0 / 3.0);
    const hs_arm_params *ra = &ref->plant.arm;
    hs_arm_params *a = &p->plant.arm;
    p->plant.actuator[i].displacement = dm;
    p->plant.actuator[i].dead_volume = ref->plant.actuator[i].dead_volume * s;
    double valve = fmin(VALVE_MASS, ra->stator_mass[i]);
    a->stator_mass[i] = valve + (ra->stator_mass[i] - valve) * s;
    a->rotor_mass[i] = ra->rotor_mass[i] * s;
    a->stator_inertia[i] = ra->stator_inertia[i] * s53;
    a->rotor_inertia[i] = ra->rotor_inertia[i] * s53;
  }
}

static void sizing_move_params(const hs_experiment_params *base, const envelope_geom *g, double d,
                               double dm, double supply, hs_experiment_params *p) {
  *p = *base;
  p->plant.column.segments = 0;
  p->plant.supply_pressure = supply;
  if (dm != base->plant.actuator[0].displacement || dm != base->plant.actuator[1].displacement)
    scale_actuators(p, base, dm);
  const double h = asin(d / (2.0 * g->reach));
  p->traj.kind = HS_TRAJ_JOINT_STEP;
  p->traj.step.from[0] = g->theta1c - h;
  p->traj.step.to[0] = g->theta1c + h;
  p->traj.step.from[1] = p->traj.step.to[1] = g->theta2;
  p->initial_from_traj = 1;
  if (p->solver.duration < SIZING_MIN_DURATION) p->solver.duration = SIZING_MIN_DURATION;
}

static void move_from_summary(const hs_summary *s, int ok, double d, double dm, double supply,
                              hs_sizing_move *m) {
  memset(m, 0, sizeof *m);
  m->displacement = d;
  m->dm = dm;
  m->supply = supply;
  m->ok = ok;
  m->t_settle = ok ? s->t_settle : -1.0;
  m->avg_speed = ok && s->t_settle > 0.0 ? d / s->t_settle : NAN;
  m->peak_speed = ok ? s->peak_ee_speed : NAN;
  for (int i = 0; i < 2; ++i) {
    m->joint_speed[i] = ok ? s->peak_joint_speed[i] : NAN;
    m->torque[i] = ok ? s->peak_torque[i] : NAN;
  }
}

static void sizing_one(ctx *c, const hs_experiment_params *base, const envelope_geom *g, double d,
                       double dm, double supply, hs_sizing_move *m) {
  hs_experiment_params p;
  sizing_move_params(base, g, d, dm, supply, &p);
  char name[96];
  snprintf(name, sizeof name, "sizing %.2f m, D_M %.3g, %.1f MPa", d, dm, 1e-6 * supply);
  run u;
  memset(&u, 0, sizeof u);
  u.name = name;
  u.present = 1;
  run_params(c, &u, &p, 0);
  move_from_summary(&u.s, u.ok, d, dm, supply, m);
}

double hs_sizing_criterion(const double *dm, const double *avg_speed, int n) {
  int best = -1;
  for (int i = 0; i < n; ++i)
    if (isfinite(avg_speed[i]) && (best < 0 || avg_speed[i] > avg_speed[best])) best = i;
  if (best < 0) return NAN;
  if (best == 0 || best == n - 1 || !isfinite(avg_speed[best - 1]) ||
      !isfinite(avg_speed[best + 1]))
    return dm[best];
  /* vertex of the parabola through the three points in x = ln D_M */
  const double x0 = log(dm[best - 1]), x1 = log(dm[best]), x2 = log(dm[best + 1]);
  const double y0 = avg_speed[best - 1], y1 = avg_speed[best], y2 = avg_speed[best + 1];
  const double den = (x0 - x1) * (x0 - x2) * (x1 - x2);
  const double a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / den;
  const double b = (x2 * x2 * (y0 - y1) + x1 * x1 * (y2 - y0) + x0 * x0 * (y1 - y2)) / den;
  if (!(a < 0.0)) return dm[best];
  double xv = -b / (2.0 * a);
  if (xv < x0) xv = x0;
  if (xv > x2) xv = x2;
  return exp(xv);
}

static void sizing_rows(ctx *c, const run *arm) {
  hs_repro_result *r = c->r;
  static const char *const ids[] = {"R6.avg_speed", "R6.peak_speed", "R6.joint1_speed",
                                    "R6.joint2_speed", "R6.torque1", "R6.torque2",
                                    "R7.displacement"};
  const int nids = (int)(sizeof ids / sizeof ids[0]);
  r->sizing_dm = r->sizing_dm_low = NAN;
  if (!(c->o->groups & HS_REPRO_SIZING)) {
    for (int q = 0; q < nids; ++q) row_unavailable(r, ids[q], "not run (group not selected)");
    return;
  }
  hs_experiment_params base;
  hs_error err = {0};
  envelope_geom g;
  if (hs_experiment_preset(PRESET_SIZING, &base) != HS_OK ||
      envelope_geometry(&base, &g, &err) != HS_OK) {
    char why[200];
    snprintf(why, sizeof why, "not available: %.150s", err.msg[0] ? err.msg : "no preset " PRESET_SIZING);
    for (int q = 0; q < nids; ++q) row_unavailable(r, ids[q], why);
    return;
  }
  progress(c, "sizing: joint 2 fixed at %.1f deg (reach %.3f m), joint 1 symmetric about %.1f deg",
           g.theta2 * RAD2DEG, g.reach, g.theta1c * RAD2DEG);
  const double dm0 = base.plant.actuator[0].displacement;
  /* the envelope at the preset's D_M */
  r->nenvelope = N_ENVELOPE;
  for (int k = 0; k < N_ENVELOPE; ++k)
    sizing_one(c, &base, &g, k_envelope_d[k], dm0, SIZING_SUPPLY_HIGH, &r->envelope[k]);
  /* the D_M sweep of the largest move; the envelope's last move is the sweep's point at
   * the preset's D_M and 20.7 MPa: not run twice */
  int n = c->o->sweep_points > 0 ? c->o->sweep_points : N_SWEEP_DEFAULT;
  if (n > HS_SIZING_MAX_DM) n = HS_SIZING_MAX_DM;
  double dms[HS_SIZING_MAX_DM];
  for (int i = 0; i < n; ++i)
    dms[i] = n == N_SWEEP_DEFAULT ? k_sweep_dm[i]
                                  : k_sweep_dm[0] * pow(k_sweep_dm[N_SWEEP_DEFAULT - 1] / k_sweep_dm[0],
                                                        (double)i / (double)(n - 1));
  r->nsweep = n;
  const double supplies[2] = {SIZING_SUPPLY_LOW, SIZING_SUPPLY_HIGH};
  for (int ps = 0; ps < 2; ++ps)
    for (int i = 0; i < n; ++i) {
      if (ps == 1 && fabs(dms[i] - dm0) <= 1e-9 * dm0 &&
          base.plant.actuator[1].displacement == dm0)
        r->sweep[ps][i] = r->envelope[N_ENVELOPE - 1];
      else
        sizing_one(c, &base, &g, SIZING_DMAX, dms[i], supplies[ps], &r->sweep[ps][i]);
    }
  double v[2][HS_SIZING_MAX_DM];
  for (int ps = 0; ps < 2; ++ps)
    for (int i = 0; i < n; ++i) v[ps][i] = r->sweep[ps][i].avg_speed;
  r->sizing_dm_low = hs_sizing_criterion(dms, v[0], n);
  r->sizing_dm = hs_sizing_criterion(dms, v[1], n);

  const hs_sizing_move *big = &r->envelope[N_ENVELOPE - 1];
  if (!big->ok) {
    row_unavailable(r, ids[0], "the 1.13 m move failed");
    row_unavailable(r, ids[1], "the 1.13 m move failed");
  } else {
    row_set(r, ids[0], isfinite(big->avg_speed) ? big->avg_speed : 0.0);
    if (!isfinite(big->avg_speed)) row_note(row_get(r, ids[0]), "never settled: 0");
    row_set(r, ids[1], big->peak_speed);
  }
  /* maxima over the envelope (and the arm-step move, where joint 2 moves too) */
  double w[2] = {0.0, 0.0}, tq[2] = {0.0, 0.0};
  int have = 0;
  for (int k = 0; k < N_ENVELOPE; ++k) {
    if (!r->envelope[k].ok) continue;
    have = 1;
    for (int i = 0; i < 2; ++i) {
      w[i] = fmax(w[i], r->envelope[k].joint_speed[i]);
      tq[i] = fmax(tq[i], r->envelope[k].torque[i]);
    }
  }
  if (arm && arm->ok) {
    have = 1;
    for (int i = 0; i < 2; ++i) {
      w[i] = fmax(w[i], arm->s.peak_joint_speed[i]);
      tq[i] = fmax(tq[i], arm->s.peak_torque[i]);
    }
  }
  for (int q = 2; q < 6; ++q) {
    if (!have) {
      row_unavailable(r, ids[q], "no envelope move ran");
      continue;
    }
    int i = (q - 2) % 2;
    row_set(r, ids[q], q < 4 ? w[i] : tq[i]);
    row_note(row_get(r, ids[q]), arm && arm->ok ? "max over the envelope and the arm-step move"
                                                : "max over the envelope (arm-step not run)");
  }
  if (isfinite(r->sizing_dm)) {
    row_set(r, ids[6], r->sizing_dm);
    row_note(row_get(r, ids[6]), "20.7 MPa; at 14.9 MPa: %.3g m^3/rad", r->sizing_dm_low);
  } else {
    row_unavailable(r, ids[6], "no size settled");
  }
}

/* ------------------------------------------------ figures */

typedef struct figs {
  ctx *c;
  double *mem[128];
  int nmem;
  int rc;              /* first error */
  hs_error err;
} figs;

static double *keep(figs *f, double *v) {
  if (!v) return NULL;
  if (f->nmem >= (int)(sizeof f->mem / sizeof f->mem[0])) {
    free(v);
    return NULL;
  }
  f->mem[f->nmem++] = v;
  return v;
}

static double *col_of(figs *f, const run *u, int col, double scale) {
  return keep(f, rec_column(hs_experiment_record(u->e), col, scale));
}

/* Rows of u's record with t <= t_max. */
static int rows_until(const run *u, double t_max) {
  const hs_record *rec = hs_experiment_record(u->e);
  long n = 0;
  while (n < rec->nrow && rec->data[n * rec->ncol + HS_REC_T] <= t_max + 1e-12) ++n;
  return (int)n;
}

static hs_series ser(const double *x, const double *y, int n, const char *label, int style,
                     int color) {
  hs_series s = {x, y, n, label, style, color};
  return s;
}

/* scenarios: the presets whose runs the figure shows (its scenario_name text chunk). */
static void fig_write(figs *f, const char *file, const char *scenarios, int w, int h,
                      const hs_panel *p, int np, int ncols) {
  for (int k = 0; k < np; ++k)
    for (int s = 0; s < p[k].nseries; ++s)
      if ((!p[k].series[s].x || !p[k].series[s].y) && p[k].series[s].n > 0) {
        if (!f->rc) f->rc = hs_error_set(&f->err, HS_ENOMEM, "figure %s: out of memory", file);
        return;
      }
  char path[4096];
  snprintf(path, sizeof path, "%s/%s", f->c->o->out_dir, file);
  hs_error err = {0};
  const hs_png_text text[2] = {{"Title", p[0].title ? p[0].title : file},
                               {"scenario_name", scenarios}};
  if (hs_plot_png_text(path, w, h, p, np, ncols, text, 2, &err) != HS_OK) {
    if (!f->rc) {
      f->rc = err.code;
      f->err = err;
    }
    progress(f->c, "figure %s FAILED: %s", file, err.msg);
    return;
  }
  ++f->c->r->nfigures;
  progress(f->c, "wrote %s", path);
}

static void figs_line(figs *f, const run *conv, const run *comp, const run *damped) {
  if (!conv->ok || !comp->ok) return;
  const run *u[2] = {comp, conv};
  const char *which[2] = {"compensated", "conventional"};
  const int n[2] = {(int)hs_experiment_record(comp->e)->nrow,
                    (int)hs_experiment_record(conv->e)->nrow};
  double *t[2];
  for (int k = 0; k < 2; ++k) t[k] = col_of(f, u[k], HS_REC_T, 1.0);
  /* Fig. 13: twist */
  hs_series tw[3] = {ser(t[1], col_of(f, conv, HS_REC_TWIST, RAD2DEG), n[1], "conventional", 0, 2),
                     ser(t[0], col_of(f, comp, HS_REC_TWIST, RAD2DEG), n[0], "compensated", 0, 1),
                     {0}};
  int ntw = 2;
  if (damped->ok) {
    const int nd = (int)hs_experiment_record(damped->e)->nrow;
    tw[ntw++] = ser(col_of(f, damped, HS_REC_T, 1.0), col_of(f, damped, HS_REC_TWIST, RAD2DEG),
                    nd, "reversed, damping (line-damped)", HS_LINE_DASHED, 3);
  }
  hs_panel p13 = {"Fig. 13 (paper 000): angle of twist of the support column", "time t (s)",
                  "twist phi (deg)", tw, ntw, 0};
  fig_write(f, "fig000_13_twist.png",
            damped->ok ? PRESET_CONV ", " PRESET_COMP ", " PRESET_DAMPED
                       : PRESET_CONV ", " PRESET_COMP,
            1000, 550, &p13, 1, 1);
  /* Figs. 14, 15: joint angles against their set points */
  for (int j = 0; j < 2; ++j) {
    hs_series s[2][2];
    hs_panel p[2];
    char title[2][96], ylab[64];
    snprintf(ylab, sizeof ylab, "joint %d angle theta%d (deg)", j + 1, j + 1);
    for (int k = 0; k < 2; ++k) {
      int spcol = k == 0 ? HS_REC_THETA1_SP + j : HS_REC_THETA1_REF + j;
      s[k][0] = ser(t[k], col_of(f, u[k], spcol, RAD2DEG), n[k],
                    k == 0 ? "modified set point" : "set point", HS_LINE_DASHED, 2);
      s[k][1] = ser(t[k], col_of(f, u[k], HS_REC_THETA1 + j, RAD2DEG), n[k], "actual", 0, 1);
      snprintf(title[k], sizeof title[k], "Fig. %d(%c) (paper 000): joint %d, %s", 14 + j,
               'a' + k, j + 1, which[k]);
      hs_panel pk = {title[k], "time t (s)", ylab, s[k], 2, 0};
      p[k] = pk;
    }
    fig_write(f, j == 0 ? "fig000_14_joint1.png" : "fig000_15_joint2.png",
              PRESET_CONV ", " PRESET_COMP, 1000, 1000, p, 2, 1);
  }
  /* Figs. 16, 17: EE x and y: desired, actual, encoder-implied */
  for (int ax = 0; ax < 2; ++ax) {
    hs_series s[2][3];
    hs_panel p[2];
    char title[2][96], ylab[64];
    snprintf(ylab, sizeof ylab, "EE %c position (mm)", ax ? 'y' : 'x');
    for (int k = 0; k < 2; ++k) {
      s[k][0] = ser(t[k], col_of(f, u[k], HS_REC_X_REF + ax, 1e3), n[k], "desired", HS_LINE_DASHED, 0);
      s[k][1] = ser(t[k], col_of(f, u[k], HS_REC_X_EE + ax, 1e3), n[k], "actual", 0, 1);
      s[k][2] = ser(t[k], col_of(f, u[k], HS_REC_X_ENC + ax, 1e3), n[k], "encoder-implied",
                    HS_LINE_DOTTED, 2);
      snprintf(title[k], sizeof title[k], "Fig. %d(%c) (paper 000): EE %c, %s", 16 + ax, 'a' + k,
               ax ? 'y' : 'x', which[k]);
      hs_panel pk = {title[k], "time t (s)", ylab, s[k], 3, 0};
      p[k] = pk;
    }
    fig_write(f, ax == 0 ? "fig000_16_x.png" : "fig000_17_y.png", PRESET_CONV ", " PRESET_COMP,
              1000, 1000, p, 2, 1);
  }
  /* Fig. 18: the path in the workspace */
  hs_series path[3] = {
      ser(col_of(f, comp, HS_REC_X_REF, 1.0), col_of(f, comp, HS_REC_Y_REF, 1.0), n[0], "desired",
          HS_LINE_DASHED, 0),
      ser(col_of(f, conv, HS_REC_X_EE, 1.0), col_of(f, conv, HS_REC_Y_EE, 1.0), n[1],
          "actual, conventional", 0, 2),
      ser(col_of(f, comp, HS_REC_X_EE, 1.0), col_of(f, comp, HS_REC_Y_EE, 1.0), n[0],
          "actual, compensated", 0, 1)};
  hs_panel p18 = {"Fig. 18 (paper 000): EE path in the workspace", "x (m)", "y (m)", path, 3, 1};
  fig_write(f, "fig000_18_path.png", PRESET_CONV ", " PRESET_COMP, 900, 900, &p18, 1, 1);
}

static void figs_arm(figs *f, const run *arm) {
  if (!arm->ok) return;
  int n = rows_until(arm, 0.4);
  double *t = col_of(f, arm, HS_REC_T, 1.0);
  hs_series s[2] = {ser(t, col_of(f, arm, HS_REC_TORQUE1, 1.0), n, "T1 (joint 1)", 0, 1),
                    ser(t, col_of(f, arm, HS_REC_TORQUE2, 1.0), n, "T2 (joint 2)", 0, 2)};
  hs_panel p = {"Fig. 4 (paper 001): actuator torque, step (0.9, 0) -> (0.5, 0.6) m",
                "time t (s)", "hydraulic torque D_M (pa - pb) (N m)", s, 2, 0};
  fig_write(f, "fig001_04_torque.png", PRESET_ARM, 1000, 550, &p, 1, 1);
}

static void figs_rig(figs *f, const run sim[3], const run exp_[3]) {
  hs_series s[6][3];
  hs_panel p[6];
  char title[6][96];
  int any = 0;
  for (int i = 0; i < 3; ++i) {
    int ns = 0, nt = 0;
    hs_series *pos = s[2 * i], *tq = s[2 * i + 1];
    if (sim[i].ok) {
      int n = rows_until(&sim[i], 0.5);
      double *t = col_of(f, &sim[i], HS_REC_T, 1.0);
      pos[ns++] = ser(t, col_of(f, &sim[i], HS_REC_THETA1_REF, RAD2DEG), n, "reference",
                      HS_LINE_DASHED, 0);
      pos[ns++] = ser(t, col_of(f, &sim[i], HS_REC_THETA1, RAD2DEG), n, "simulation", 0, 1);
      tq[nt++] = ser(t, col_of(f, &sim[i], HS_REC_TORQUE1, 1.0), n, "simulation", 0, 1);
      any = 1;
    }
    if (exp_[i].ok) {
      int n = rows_until(&exp_[i], 0.5);
      double *t = col_of(f, &exp_[i], HS_REC_T, 1.0);
      pos[ns++] = ser(t, col_of(f, &exp_[i], HS_REC_THETA1, RAD2DEG), n, "experiment variant", 0, 2);
      tq[nt++] = ser(t, col_of(f, &exp_[i], HS_REC_TORQUE1, 1.0), n, "experiment variant", 0, 2);
      any = 1;
    }
    snprintf(title[2 * i], sizeof title[0], "Fig. 7(%c) (paper 001): C%d position", 'a' + 2 * i, i + 1);
    snprintf(title[2 * i + 1], sizeof title[0], "Fig. 7(%c) (paper 001): C%d torque", 'b' + 2 * i,
             i + 1);
    hs_panel a = {title[2 * i], "time t (s)", "joint angle (deg)", pos, ns, 0};
    hs_panel b = {title[2 * i + 1], "time t (s)", "torque (N m)", tq, nt, 0};
    p[2 * i] = a;
    p[2 * i + 1] = b;
  }
  if (any)
    fig_write(f, "fig001_07_rig.png", "rig-p1, rig-p2, rig-p3, rig-exp-p1, rig-exp-p2, rig-exp-p3",
              1300, 1300, p, 6, 2);
}

static void figs_sizing(figs *f) {
  const hs_repro_result *r = f->c->r;
  if (r->nenvelope == 0) return;
  /* Fig. 3 */
  double *d = keep(f, malloc(sizeof(double) * HS_SIZING_MAX_MOVES));
  double *va = keep(f, malloc(sizeof(double) * HS_SIZING_MAX_MOVES));
  double *vp = keep(f, malloc(sizeof(double) * HS_SIZING_MAX_MOVES));
  if (!d || !va || !vp) return;
  for (int k = 0; k < r->nenvelope; ++k) {
    d[k] = r->envelope[k].displacement;
    va[k] = r->envelope[k].avg_speed;
    vp[k] = r->envelope[k].peak_speed;
  }
  const int ne = r->nenvelope;
  hs_series s3[4] = {ser(d, vp, ne, "peak EE speed", 0, 2), ser(d, vp, ne, NULL, HS_LINE_POINTS, 2),
                     ser(d, va, ne, "average EE speed", 0, 1),
                     ser(d, va, ne, NULL, HS_LINE_POINTS, 1)};
  hs_panel p3 = {"Fig. 3 (paper 001): EE speed of step moves, D_M 4e-5 m^3/rad, 20.7 MPa",
                 "EE displacement (m)", "EE speed (m/s)", s3, 4, 0};
  fig_write(f, "fig001_03_speed.png", PRESET_SIZING " (sizing study)", 1000, 600, &p3, 1, 1);
  /* sizing: speed, torque and joint speed against D_M at both pressures */
  const int n = r->nsweep;
  if (n == 0) return;
  double *x = keep(f, malloc(sizeof(double) * HS_SIZING_MAX_DM));
  double *y[2][6];
  for (int ps = 0; ps < 2; ++ps)
    for (int q = 0; q < 6; ++q) y[ps][q] = keep(f, malloc(sizeof(double) * HS_SIZING_MAX_DM));
  for (int ps = 0; ps < 2; ++ps)
    for (int q = 0; q < 6; ++q)
      if (!y[ps][q]) return;
  if (!x) return;
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (int i = 0; i < n; ++i) {
    x[i] = 1e5 * r->sweep[1][i].dm;
    for (int ps = 0; ps < 2; ++ps) {
      const hs_sizing_move *m = &r->sweep[ps][i];
      const double v[6] = {m->avg_speed, m->peak_speed, m->torque[0], m->torque[1],
                           m->joint_speed[0] * RAD2DEG, m->joint_speed[1] * RAD2DEG};
      for (int q = 0; q < 6; ++q) {
        y[ps][q][i] = v[q];
        int pan = q < 2 ? 0 : (q < 4 ? 1 : 2);
        if (isfinite(v[q])) {
          lo[pan] = fmin(lo[pan], v[q]);
          hi[pan] = fmax(hi[pan], v[q]);
        }
      }
    }
  }
  double *mx = keep(f, malloc(sizeof(double) * 2)), *my[3];
  for (int pan = 0; pan < 3; ++pan) {
    my[pan] = keep(f, malloc(sizeof(double) * 2));
    if (!my[pan]) return;
    my[pan][0] = isfinite(lo[pan]) ? lo[pan] : 0.0;
    my[pan][1] = isfinite(hi[pan]) ? hi[pan] : 1.0;
  }
  if (!mx) return;
  mx[0] = mx[1] = 1e5 * DM_PUBLISHED;
  const char *ps_label[2][2] = {{"average, 14.9 MPa", "average, 20.7 MPa"},
                                {"peak, 14.9 MPa", "peak, 20.7 MPa"}};
  hs_series sv[5] = {ser(x, y[1][0], n, ps_label[0][1], 0, 1), ser(x, y[0][0], n, ps_label[0][0], 0, 2),
                     ser(x, y[1][1], n, ps_label[1][1], HS_LINE_DASHED, 1),
                     ser(x, y[0][1], n, ps_label[1][0], HS_LINE_DASHED, 2),
                     ser(mx, my[0], 2, "published 4.0e-5", HS_LINE_DOTTED, 0)};
  hs_panel pv = {"Sizing: EE speed of the 1.13 m move against actuator displacement",
                 "actuator displacement D_M (1e-5 m^3/rad)", "EE speed (m/s)", sv, 5, 0};
  fig_write(f, "sizing_speed_dm.png", PRESET_SIZING " (sizing study)", 1000, 600, &pv, 1, 1);
  hs_series st[5] = {ser(x, y[1][2], n, "T1, 20.7 MPa", 0, 1), ser(x, y[0][2], n, "T1, 14.9 MPa", 0, 2),
                     ser(x, y[1][3], n, "T2, 20.7 MPa", HS_LINE_DASHED, 1),
                     ser(x, y[0][3], n, "T2, 14.9 MPa", HS_LINE_DASHED, 2),
                     ser(mx, my[1], 2, "published 4.0e-5", HS_LINE_DOTTED, 0)};
  hs_series sw[5] = {ser(x, y[1][4], n, "joint 1, 20.7 MPa", 0, 1),
                     ser(x, y[0][4], n, "joint 1, 14.9 MPa", 0, 2),
                     ser(x, y[1][5], n, "joint 2, 20.7 MPa", HS_LINE_DASHED, 1),
                     ser(x, y[0][5], n, "joint 2, 14.9 MPa", HS_LINE_DASHED, 2),
                     ser(mx, my[2], 2, "published 4.0e-5", HS_LINE_DOTTED, 0)};
  hs_panel pt[2] = {{"Sizing: peak |torque| of the 1.13 m move", "actuator displacement D_M (1e-5 m^3/rad)",
                     "peak |torque| (N m)", st, 5, 0},
                    {"Sizing: peak joint speed of the 1.13 m move",
                     "actuator displacement D_M (1e-5 m^3/rad)", "peak joint speed (deg/s)", sw, 5, 0}};
  fig_write(f, "sizing_torque_dm.png", PRESET_SIZING " (sizing study)", 1000, 1000, pt, 2, 1);
}

/* ------------------------------------------------ output */

static void fmt_value(char *buf, size_t n, double v) {
  if (isnan(v)) snprintf(buf, n, "-");
  else if (isinf(v)) snprintf(buf, n, "never");
  else snprintf(buf, n, "%.4g", v);
}

void hs_repro_print(FILE *f, const hs_repro_result *r) {
  fprintf(f, "%-16s %-50s %10s %10s %-8s %8s  %s\n", "id", "quantity", "published", "simulated",
          "unit", "dev %", "within tolerance");
  int npass = 0;
  for (int i = 0; i < r->nrows; ++i) {
    const hs_repro_row *w = &r->rows[i];
    char pub[32], sim[32], dev[32];
    fmt_value(pub, sizeof pub, w->published);
    if (!w->available) snprintf(sim, sizeof sim, "n/a");
    else fmt_value(sim, sizeof sim, w->simulated);
    if (isfinite(w->rel_error)) snprintf(dev, sizeof dev, "%+.1f", 100.0 * w->rel_error);
    else snprintf(dev, sizeof dev, "-");
    const char *within = w->pass ? "yes" : "no";
    if (!w->available) within = "not available";
    fprintf(f, "%-16s %-50s %10s %10s %-8s %8s  %s\n", w->id, w->quantity, pub, sim, w->unit, dev,
            within);
    npass += w->pass;
  }
  fprintf(f, "notes:\n");
  for (int i = 0; i < r->nrows; ++i)
    if (r->rows[i].note[0]) fprintf(f, "  %-16s %s\n", r->rows[i].id, r->rows[i].note);
  fprintf(f, "%d of %d rows within tolerance\n", npass, r->nrows);
}

static void print_move(FILE *f, const hs_sizing_move *m) {
  char ts[32], va[32];
  fmt_value(ts, sizeof ts, m->t_settle >= 0.0 ? m->t_settle : INFINITY);
  fmt_value(va, sizeof va, m->avg_speed);
  if (!m->ok) {
    fprintf(f, "  %6.3f %9.3g %6.1f   simulation failed\n", m->displacement, m->dm,
            1e-6 * m->supply);
    return;
  }
  fprintf(f, "  %6.3f %9.3g %6.1f %9s %8s %8.3g %8.4g %8.4g %8.4g %8.4g\n", m->displacement,
          m->dm, 1e-6 * m->supply, ts, va, m->peak_speed, m->joint_speed[0] * RAD2DEG,
          m->joint_speed[1] * RAD2DEG, m->torque[0], m->torque[1]);
}

void hs_repro_print_sizing(FILE *f, const hs_repro_result *r) {
  if (r->nenvelope == 0) return;
  const char *head = "  %6s %9s %6s %9s %8s %8s %8s %8s %8s %8s\n";
  fprintf(f, "envelope of step moves (joint 2 fixed, rigid support):\n");
  fprintf(f, head, "d_m", "D_M", "MPa", "settle_s", "avg_m/s", "peak_m/s", "w1_deg/s", "w2_deg/s",
          "T1_Nm", "T2_Nm");
  for (int k = 0; k < r->nenvelope; ++k) print_move(f, &r->envelope[k]);
  fprintf(f, "actuator sizing, 1.13 m move:\n");
  fprintf(f, head, "d_m", "D_M", "MPa", "settle_s", "avg_m/s", "peak_m/s", "w1_deg/s", "w2_deg/s",
          "T1_Nm", "T2_Nm");
  for (int ps = 0; ps < 2; ++ps)
    for (int i = 0; i < r->nsweep; ++i) print_move(f, &r->sweep[ps][i]);
  fprintf(f, "fastest 1.13 m move: D_M = %.3g m^3/rad at 20.7 MPa, %.3g m^3/rad at 14.9 MPa "
             "(published 4.0e-5)\n\n",
          r->sizing_dm, r->sizing_dm_low);
}

static void csv_num(hs_outfile *f, double v) {
  if (isnan(v)) return;
  if (isinf(v)) hs_outfile_puts(f, v > 0 ? "inf" : "-inf");
  else hs_outfile_printf(f, "%.9g", v);
}

int hs_repro_write_csv(const char *path, const hs_repro_result *r, hs_error *err) {
  hs_outfile of;
  int rc = hs_outfile_begin(&of, path, err);
  if (rc) return rc;
  hs_outfile_puts(&of, "id,quantity,published,simulated,unit,rel_error,pass\n");
  for (int i = 0; i < r->nrows; ++i) {
    const hs_repro_row *w = &r->rows[i];
    hs_outfile_printf(&of, "%s,\"%s\",", w->id, w->quantity);
    csv_num(&of, w->published);
    hs_outfile_puts(&of, ",");
    csv_num(&of, w->available ? w->simulated : NAN);
    hs_outfile_printf(&of, ",%s,", w->unit);
    csv_num(&of, w->rel_error);
    hs_outfile_printf(&of, ",%d\n", w->pass);
  }
  return hs_outfile_commit(&of, err);
}

static int write_sizing_csv(const char *path, const hs_repro_result *r, hs_error *err) {
  hs_outfile of;
  int rc = hs_outfile_begin(&of, path, err);
  if (rc) return rc;
  hs_outfile_puts(&of, "set,supply_Pa,displacement_m3_rad,move_m,t_settle_s,avg_speed_m_s,"
                       "peak_speed_m_s,joint1_speed_rad_s,joint2_speed_rad_s,torque1_N_m,"
                       "torque2_N_m\n");
  for (int set = 0; set < 3; ++set) {
    int n = set == 0 ? r->nenvelope : r->nsweep;
    for (int i = 0; i < n; ++i) {
      const hs_sizing_move *m = set == 0 ? &r->envelope[i] : &r->sweep[set - 1][i];
      hs_outfile_printf(&of, "%s,%.9g,%.9g,%.9g,", set == 0 ? "envelope" : "sweep", m->supply,
                        m->dm, m->displacement);
      const double v[7] = {m->t_settle >= 0.0 ? m->t_settle : INFINITY,
                           m->avg_speed, m->peak_speed, m->joint_speed[0], m->joint_speed[1],
                           m->torque[0], m->torque[1]};
      for (int q = 0; q < 7; ++q) {
        if (q) hs_outfile_puts(&of, ",");
        csv_num(&of, m->ok ? v[q] : NAN);
      }
      hs_outfile_puts(&of, "\n");
    }
  }
  return hs_outfile_commit(&of, err);
}

/* ------------------------------------------------ driver */

void hs_repro_options_default(hs_repro_options *o) {
  memset(o, 0, sizeof *o);
  o->figures = 1;
  o->groups = HS_REPRO_ALL;
}

void hs_repro_result_free(hs_repro_result *r) {
  if (!r) return;
  free(r->rows);
  r->rows = NULL;
  r->nrows = 0;
}

static int check_dir(const char *dir, hs_error *err) {
  struct stat st;
  if (!*dir) return hs_error_set(err, HS_EIO, "output directory: empty name");
  if (stat(dir, &st) != 0)
    return hs_error_set(err, HS_EIO, "%s: output directory: %s", dir, strerror(errno));
  if (!S_ISDIR(st.st_mode))
    return hs_error_set(err, HS_EIO, "%s: output directory: not a directory", dir);
  if (access(dir, W_OK | X_OK) != 0)
    return hs_error_set(err, HS_EIO, "%s: output directory: not writable: %s", dir,
                        strerror(errno));
  return HS_OK;
}

/* Why a row is not met with the one parameter set: docs/findings.md gives the analysis.
 * Matched by id prefix; only rows outside tolerance get the note. */
static void explain_misses(hs_repro_result *r) {
  static const struct {
    const char *prefix, *why;
  } k_why[] = {
      {"R8.comp", "set-point modification feeds the twist (docs/findings.md 1)"},
      {"R9.comp", "set-point modification feeds the twist (docs/findings.md 1)"},
      {"R10.", "set-point modification feeds the twist (docs/findings.md 1)"},
      {"R6.", "move set not published; stops limit the swing (docs/findings.md 6)"},
      {"R5.t2max_time", "torque peaks come early (docs/findings.md 7)"},
      {"R4.t1max_time", "torque peaks come early (docs/findings.md 7)"},
      {"R2.p2", "out of line with the other gains (docs/findings.md 5)"},
      {"R3.sim.p2", "near-equal published times force near-equal gains (docs/findings.md 5)"},
      {"R7.", "sizing criterion on a settling time (docs/reproduce.md)"},
  };
  for (int i = 0; i < r->nrows; ++i) {
    hs_repro_row *w = &r->rows[i];
    if (w->pass) continue;
    for (size_t k = 0; k < sizeof k_why / sizeof k_why[0]; ++k)
      if (strncmp(w->id, k_why[k].prefix, strlen(k_why[k].prefix)) == 0) {
        row_note(w, "%s", k_why[k].why);
        break;
      }
  }
}

int hs_reproduce(const hs_repro_options *o, hs_repro_result *r, hs_error *err) {
  memset(r, 0, sizeof *r);
  r->sizing_dm = r->sizing_dm_low = NAN;
  if (!o || (o->groups & ~(unsigned)HS_REPRO_ALL) || o->sweep_points == 1 || o->sweep_points < 0)
    return hs_error_set(err, HS_EINVAL, "reproduce: bad options (groups or sweep_points)");
  if (o->out_dir && check_dir(o->out_dir, err) != HS_OK) return HS_EIO;
  r->rows = calloc((size_t)N_ROWS, sizeof *r->rows);
  if (!r->rows) return hs_error_set(err, HS_ENOMEM, "reproduce: out of memory");
  r->nrows = N_ROWS;
  for (int i = 0; i < N_ROWS; ++i) {
    r->rows[i].id = k_rows[i].id;
    r->rows[i].quantity = k_rows[i].quantity;
    r->rows[i].unit = k_rows[i].unit;
    r->rows[i].published = k_rows[i].published;
    r->rows[i].simulated = r->rows[i].rel_error = NAN;
  }
  ctx c;
  memset(&c, 0, sizeof c);
  c.o = o;
  c.r = r;
  c.t0 = wall_now();
  run sim[3], exp_[3], arm, conv, comp, damped;
  memset(sim, 0, sizeof sim);
  memset(exp_, 0, sizeof exp_);
  rig_rows(&c, sim, exp_);
  arm_rows(&c, &arm);
  line_rows(&c, &conv, &comp, &damped);
  sizing_rows(&c, &arm);
  explain_misses(r);
  for (int i = 0; i < r->nrows; ++i) r->npass += r->rows[i].pass;

  int rc = HS_OK;
  if (o->out_dir) {
    char path[4096];
    hs_error werr = {0};
    snprintf(path, sizeof path, "%s/reproduce.csv", o->out_dir);
    if (hs_repro_write_csv(path, r, &werr) != HS_OK) rc = werr.code;
    snprintf(path, sizeof path, "%s/sizing.csv", o->out_dir);
    if (r->nenvelope && rc == HS_OK && write_sizing_csv(path, r, &werr) != HS_OK)
      rc = werr.code;
    if (o->figures) {
      figs f;
      memset(&f, 0, sizeof f);
      f.c = &c;
      figs_line(&f, &conv, &comp, &damped);
      figs_arm(&f, &arm);
      figs_rig(&f, sim, exp_);
      figs_sizing(&f);
      for (int k = 0; k < f.nmem; ++k) free(f.mem[k]);
      if (f.rc && rc == HS_OK) {
        rc = f.rc;
        werr = f.err;
      }
    }
    if (rc != HS_OK && err) *err = werr;
  }
  for (int i = 0; i < 3; ++i) {
    hs_experiment_free(&sim[i].e);
    hs_experiment_free(&exp_[i].e);
  }
  hs_experiment_free(&arm.e);
  hs_experiment_free(&conv.e);
  hs_experiment_free(&comp.e);
  hs_experiment_free(&damped.e);
  progress(&c, "%d simulations, %d failed", c.nrun, r->failures);
  if (r->failures) {
    if (err) *err = c.first;
    return c.first.code ? c.first.code : HS_EDIVERGED;
  }
  return rc;
}
