/* hscara metrics: every number of a run's summary as one named table, for machine-readable
 * summaries, study databases, optimisation objectives and constraints.
 *
 * The table is the single list of what a run measures: its names are the column names of
 * a study's results, the keys of `hscara run --summary json`, and the words a study file
 * uses for objectives and constraints. Units are SI, as a person writes them. */
#ifndef HSCARA_METRICS_H
#define HSCARA_METRICS_H

#include "hscara/experiment.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct hs_metric_info {
  const char *name;        /* snake_case, unique, e.g. "max_twist" */
  const char *unit;        /* "rad", "m", "N m", "J", "-" */
  const char *description; /* one line */
} hs_metric_info;

int hs_metric_count(void);
/* NULL when i is out of range. */
const hs_metric_info *hs_metric_at(int i);
/* Index of the metric called name, or -1. The names the run report used before it took
 * this table's (max_path_deviation, max_dev_x, max_dev_y, max_dx_twist, max_dy_twist,
 * real_time_factor) are read as the metrics they named. */
int hs_metric_index(const char *name);

/* Every metric of s in table order into values[hs_metric_count()]. A quantity that does
 * not occur in the run (a tolerance never reached, never settled) is +inf; one that does
 * not apply (no wall time measured) is NaN. */
void hs_summary_metrics(const hs_summary *s, double *values);

/* The deboning cycle's cut errors from a record: the largest and the RMS distance between
 * the end effector and its reference (m) over the rows inside cycles first..first+n-1's
 * cuts (hs_traj_cycle_cut; n < 0: every cycle). Both NaN when the trajectory is not a
 * cycle or no row falls in a cut. */
void hs_record_cut_errors(const hs_record *r, const hs_traj *tr, int first, int n, double *max,
                          double *rms);

#ifdef __cplusplus
}
#endif
#endif
