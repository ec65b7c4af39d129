/* The study metrics: the run summary's metrics table (hscara/metrics.h) followed by the
 * quantities a design study derives from the parameters and the record. */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "hscara/metrics.h"
#include "hscara/study.h"

typedef struct derived_metric {
  const char *name, *unit, *description;
} derived_metric;

enum { D_MOVE_DISTANCE = 0, D_MOVE_SPEED, D_MAX_PRESSURE, D_COLUMN_MASS, D_MEASURED, D_MEASURED_1,
       D_MIN_SUPPLY = 10, D_MEASURED_SSR, NDERIVED };

static const derived_metric k_derived[NDERIVED] = {
    {"move_distance", "m", "straight-line EE distance of the move: between the FK images of "
                           "a joint step's set points, a line's end points, else the first and "
                           "last desired point"},
    {"move_avg_speed", "m/s", "move_distance / t_settle: the average speed of a rest-to-rest "
                              "move (0 if it never settles)"},
    {"max_chamber_pressure", "Pa", "highest ABSOLUTE chamber pressure (pa1, pb1, pa2, pb2) at "
                                   "the record rows"},
    {"column_mass", "kg", "column mass: density x I-beam section area x length (NaN for a "
                          "direct section)"},
    {"measured_rms", "-", "weighted sum of the measured_rms_i (identification objective)"},
    {"measured_rms_1", "(column 1)", "RMS of simulated minus measured, first measured column"},
    {"measured_rms_2", "(column 2)", "the same, second measured column"},
    {"measured_rms_3", "(column 3)", "the same, third measured column"},
    {"measured_rms_4", "(column 4)", "the same, fourth measured column"},
    {"measured_rms_5", "(column 5)", "the same, fifth measured column"},
    {"min_supply_pressure", "Pa", "lowest ABSOLUTE supply pressure at the valves' P ports at "
                                  "the record rows (sags only with plant.power_unit)"},
    {"measured_ssr", "-", "sum of the squared weighted residuals w_c (simulated - measured) "
                          "over every measured record, column and time: the least-squares "
                          "identification objective (confidence intervals)"},
};

int hs_study_metric_count(void) { return hs_metric_count() + NDERIVED; }

static const derived_metric *derived_at(int i) {
  i -= hs_metric_count();
  return i >= 0 && i < NDERIVED ? &k_derived[i] : NULL;
}

const char *hs_study_metric_name(int i) {
  const hs_metric_info *m = hs_metric_at(i);
  if (m) return m->name;
  const derived_metric *d = derived_at(i);
  return d ? d->name : NULL;
}

const char *hs_study_metric_unit(int i) {
  const hs_metric_info *m = hs_metric_at(i);
  if (m) return m->unit;
  const derived_metric *d = derived_at(i);
  return d ? d->unit : NULL;
}

const char *hs_study_metric_description(int i) {
  const hs_metric_info *m = hs_metric_at(i);
  if (m) return m->description;
  const derived_metric *d = derived_at(i);
  return d ? d->description : NULL;
}

int hs_study_metric_index(const char *name) {
  int i = hs_metric_index(name);
  if (i >= 0 || !name) return i;
  for (int k = 0; k < NDERIVED; ++k)
    if (strcmp(k_derived[k].name, name) == 0) return hs_metric_count() + k;
  return -1;
}

/* I-beam area: two flanges b t_f and the web (h - 2 t_f) t_w. */
static double column_mass(const hs_column_params *c) {
  if (c->section != HS_SECTION_IBEAM) return NAN;
  const double area = 2.0 * c->flange_width * c->flange_thickness +
                      (c->depth - 2.0 * c->flange_thickness) * c->web_thickness;
  return c->density * area * c->length;
}

/* Planar 2-link forward kinematics relative to joint 1 (distances do not depend on the
 * base's place or orientation). */
static void fk(const hs_arm_params *a, const double th[2], double p[2]) {
  p[0] = a->link_length[0] * cos(th[0]) + a->link_length[1] * cos(th[0] + th[1]);
  p[1] = a->link_length[0] * sin(th[0]) + a->link_length[1] * sin(th[0] + th[1]);
}

/* Joint steps: between the FK images of the two set points; lines: between the end
 * points; otherwise between the first and last desired point of the record. */
static double move_distance(const hs_experiment_params *p, const hs_record *r) {
  if (p->traj.kind == HS_TRAJ_JOINT_STEP) {
    double a[2], b[2];
    fk(&p->plant.arm, p->traj.step.from, a);
    fk(&p->plant.arm, p->traj.step.to, b);
    return hypot(b[0] - a[0], b[1] - a[1]);
  }
  if (p->traj.kind == HS_TRAJ_LINE)
    return hypot(p->traj.line.end[0] - p->traj.line.start[0],
                 p->traj.line.end[1] - p->traj.line.start[1]);
  const double *a = r->data, *b = r->data + (r->nrow - 1) * r->ncol;
  return hypot(b[HS_REC_X_REF] - a[HS_REC_X_REF], b[HS_REC_Y_REF] - a[HS_REC_Y_REF]);
}

void hs_study_metrics_of(const hs_experiment *e, const hs_summary *sum,
                         const hs_measured *measured, double *values) {
  const int m0 = hs_metric_count();
  hs_summary_metrics(sum, values);
  for (int k = 0; k < NDERIVED; ++k) values[m0 + k] = NAN;
  const hs_record *r = hs_experiment_record(e);
  if (r->nrow > 0) {
    double d = move_distance(hs_experiment_get_params(e), r);
    values[m0 + D_MOVE_DISTANCE] = d;
    values[m0 + D_MOVE_SPEED] = sum->t_settle > 0.0 ? d / sum->t_settle : 0.0;
    double pmax = -INFINITY;
    for (long k = 0; k < r->nrow; ++k)
      for (int c = HS_REC_PA1; c <= HS_REC_PB2; ++c) pmax = fmax(pmax, r->data[k * r->ncol + c]);
    values[m0 + D_MAX_PRESSURE] = pmax + HS_P_ATM; /* the record holds gauge pressures */
    double psmin = INFINITY;
    for (long k = 0; k < r->nrow; ++k) psmin = fmin(psmin, r->data[k * r->ncol + HS_REC_PS]);
    values[m0 + D_MIN_SUPPLY] = psmin + HS_P_ATM;
  }
  values[m0 + D_COLUMN_MASS] = column_mass(&hs_experiment_get_params(e)->plant.column);
  if (measured && measured->ncols > 0) {
    values[m0 + D_MEASURED] = 0.0;
    values[m0 + D_MEASURED_SSR] = 0.0;
    hs_measured_add_metrics(measured, r, 0, &values[m0 + D_MEASURED], &values[m0 + D_MEASURED_1],
                            D_MIN_SUPPLY - D_MEASURED_1, &values[m0 + D_MEASURED_SSR]);
  }
}
