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

/* The deboning cycle: cycle k's distance (m) between the end effector and the cycle's home
 * at the last record row of its period [start + k P, start + (k + 1) P] (+inf when no row
 * falls in it), and how many of cycles 0..count-1 are late: not back within
 * HS_CYCLE_HOME_TOL of home at the end of their period (NaN when the trajectory is not a
 * cycle). The one definition behind `hscara run`'s summary, the studies' cycles_late and
 * `hscara compare`'s "home in time" column. */
#define HS_CYCLE_HOME_TOL 1e-3 /* m */
double hs_record_cycle_home_error(const hs_record *r, const hs_traj *tr, int k);
double hs_record_cycles_late(const hs_record *r, const hs_traj *tr);

/* Standstill: of each stretch of record rows in which the joint references (theta1_ref,
 * theta2_ref) do not change by more than 1e-9 rad from row to row, the rows `rest`
 * seconds or more after its start (HS_STANDSTILL_REST_S in the summary), and of these the
 * last half: the reference at rest and the loop's transient given time to die out, so
 * what remains is what the loop sustains. Over these rows: the RMS of each valve command
 * about its mean (each stretch about its own mean, so rests at different holding commands
 * add nothing), V or A, and the mean supply flow (m^3/s). A settled loop reads ~0 and the
 * valves' leakage; a limit cycle its amplitude / sqrt(2) and the flow it pumps. NaN when
 * no row is at standstill; *rows (may be NULL) receives how many rows are. */
#define HS_STANDSTILL_REST_S 0.2 /* s */
void hs_record_standstill(const hs_record *r, double rest, double cmd_rms[2], double *flow,
                          long *rows);

#ifdef __cplusplus
}
#endif
#endif
