/* hscara report: one self-contained HTML page per run.
 *
 * The page (DIR/index.html) carries everything inline: its script and style (web/), the
 * plotting library uPlot with its licence, and the record as JSON. It opens from disk
 * with no network. It shows
 *   - the top view of the robot at its true pose, frame by frame at the record's own
 *     time base (column section, twist dial exaggerated by a stated factor, both links,
 *     the actuators, the end effector, the desired path and the trace of the actual);
 *   - time plots (zoom by dragging, values on hover, series toggled in the legend, a
 *     plot of any chosen columns);
 *   - the summary table, the effective scenario and the provenance.
 * A long record is decimated to at most max_rows rows (every k-th row, the last one
 * always kept); the page says so.
 *
 * A study database (`hscara sweep`, `hscara optimize`) is the second kind of input
 * (HS_REPORT_STUDY): provenance and the study text, the counts by status, the results
 * table (one row per case, sortable, paginated) and the study's figures (each kept metric
 * against each varied key, interactive). A large study keeps at most max_rows cases in
 * the page (every k-th); the page says so. */
#ifndef HSCARA_REPORT_REPORT_H
#define HSCARA_REPORT_REPORT_H

#include <stdio.h>

#include "hscara/experiment.h"
#include "report/record.h"

typedef struct hs_report_metric {
  const char *name;        /* snake_case */
  double value;            /* SI; +inf: does not exist for the run; NaN: not applicable */
  const char *unit;        /* as a person writes it */
  const char *description; /* one line */
} hs_report_metric;

#define HS_REPORT_MAX_METRICS 64

typedef enum hs_report_kind {
  HS_REPORT_RUN = 0,       /* one record (a run or a record file) */
  HS_REPORT_STUDY          /* a study's results database */
} hs_report_kind;

struct hs_results;

typedef struct hs_report_input {
  hs_report_kind kind;
  const hs_recfile *rec;               /* the record with its provenance */
  const hs_experiment_params *params;  /* the arm's geometry; NULL: the built-in default */
  const char *geometry_source;         /* where params came from, said on the page */
  const hs_report_metric *metrics;
  int nmetrics;
  const char *metrics_source;          /* e.g. "hscara run summary" */
  long max_rows;                       /* decimation limit (record rows, study cases);
                                          0: 4000 */
  const char *generator;               /* "hscara 0.1.0" */
  const struct hs_results *study;      /* HS_REPORT_STUDY: the database as read; rec,
                                          params and metrics unused */
} hs_report_input;

/* s with <, >, & and " escaped for HTML and XML text and attribute values. */
void hs_report_write_escaped(FILE *f, const char *s);

/* 1 if the page's plotting library was embedded at build time (npm was available). */
int hs_report_available(void);

/* Writes dir/index.html (dir is created if needed), atomically: an error leaves no page. */
int hs_report_write(const char *dir, const hs_report_input *in, hs_error *err);

/* Summary rows from a run's summary: every metric of the metrics table (hscara/metrics.h:
 * the names of `run --summary json` and of the studies), values in SI. Returns the
 * count. */
int hs_report_metrics_from_summary(const hs_summary *s, double wall_time,
                                   hs_report_metric *out);
/* Summary rows computed from a record's columns alone (the quantities that need no
 * trajectory: extremes, final error, RMS path error). Returns the count. */
int hs_report_metrics_from_record(const hs_recfile *r, hs_report_metric *out);

#endif
