/* hscara results: reading a study's results database (hscara/sweep.h writes it), the
 * results table as text or CSV, sensitivity measures, and the study figures. Everything
 * here reads only the database: a results file is self-contained (it holds the study
 * text, the keys' and metrics' units and every case). */
#ifndef HSCARA_RESULTS_H
#define HSCARA_RESULTS_H

#include <stdio.h>

#include "hscara/common.h"
#include "hscara/study.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct hs_results_column {
  char name[128];
  char unit[32];
  char description[256];
  int numeric;        /* keys: 0 for names (enum / bool keys) */
  double min, max;    /* keys: the range the study covers (NaN if not known) */
  int log_scale;      /* keys */
} hs_results_column;

typedef struct hs_results {
  char path[1024];
  char name[HS_STUDY_NAME_LEN];
  char kind[32];          /* grid | monte_carlo | morris | optimize */
  char version[32];
  char created[32];
  char *study_text;
  char objective_text[512]; /* optimize: the objective as text ("" otherwise) */
  long ncases;            /* the study's case count (optimize: -1) */
  int nkeys, nmetrics;
  hs_results_column key[HS_STUDY_MAX_KEYS];
  hs_results_column metric[HS_STUDY_MAX_METRICS];
  long nrows;             /* stored cases, by id */
  long *id;
  int *status;            /* enum hs_case_status */
  char **message;         /* NULL when none */
  double *wall;           /* s */
  double *objective;      /* optimize; NaN otherwise */
  int *feasible;          /* optimize; -1 otherwise */
  double *x;              /* nrows x nkeys; a name key: the index of its name in levels */
  char **levels[HS_STUDY_MAX_KEYS]; /* name keys: the distinct names, in order of case id */
  int nlevels[HS_STUDY_MAX_KEYS];
  double *m;              /* nrows x nmetrics, NaN for SQL NULL */
  /* the study's goals (its `goals:` map, read from the stored study text): metric m's
   * goal is goal_lo[m] <= value <= goal_hi[m] where has_goal[m] */
  int has_goal[HS_STUDY_MAX_METRICS];
  double goal_lo[HS_STUDY_MAX_METRICS], goal_hi[HS_STUDY_MAX_METRICS];
} hs_results;

int hs_results_load(const char *path, hs_results *r, hs_error *err);
void hs_results_free(hs_results *r);
/* The complete effective scenario of stored case id: the database's base scenario (the
 * study's, with its `set:` overrides) with that case's value of every key applied as the
 * sweep applied them, so that running *p reruns the case. title (n bytes, may be NULL)
 * gets one line naming the study, the case and its values. Errors: a case that is not
 * stored, a key without a value in it. */
int hs_results_case_params(const char *path, long id, hs_experiment_params *p, char *title,
                           size_t n, hs_error *err);
/* Index of a key or metric by name, -1 if none. */
int hs_results_key(const hs_results *r, const char *name);
int hs_results_metric(const hs_results *r, const char *name);
/* The stored cases by status: ok, failed (the run failed or timed out) and input errors
 * (the case's parameters were refused). Any pointer may be NULL. */
void hs_results_counts(const hs_results *r, long *ok, long *failed, long *input);
/* The value of key k in case i as text: the name for a name key, else %.6g ("-" for a
 * missing value). */
void hs_results_key_text(const hs_results *r, long i, int k, char *buf, size_t n);

/* Aligned table: id, status, keys, metrics (units in the header); the failed cases'
 * messages after it. */
void hs_results_print(FILE *f, const hs_results *r);
/* CSV: '#' provenance lines (study name, kind, version, units), then a header row and one
 * row per case; empty fields for NULL. */
int hs_results_write_csv(FILE *f, const hs_results *r);

/* ---------------------------------------------------------------- sensitivity */

typedef enum hs_sens_method { HS_SENS_SRC = 0, HS_SENS_MORRIS = 1 } hs_sens_method;

typedef struct hs_sensitivity {
  hs_sens_method method;
  int nkeys, nmetrics;
  double value[HS_STUDY_MAX_METRICS][HS_STUDY_MAX_KEYS]; /* SRC, or Morris mu* */
  double sigma[HS_STUDY_MAX_METRICS][HS_STUDY_MAX_KEYS]; /* Morris sigma; NaN for SRC */
  double mu[HS_STUDY_MAX_METRICS][HS_STUDY_MAX_KEYS];    /* Morris mu (signed); regression
                                                            coefficient b for SRC */
  double r2[HS_STUDY_MAX_METRICS];   /* SRC: R^2 of the linear fit; NaN for Morris */
  long n[HS_STUDY_MAX_METRICS];      /* samples (SRC) or elementary effects (Morris) used */
  /* Monte Carlo only (NaN otherwise): Spearman's rank correlation of each key with the
   * metric (monotone influence), and the correlation ratio eta^2 (the share of the
   * metric's variance explained by the key alone, E[y | x_k] estimated over equally
   * populated bins of x_k, bias-corrected: a first-order index that sees non-monotone
   * influence, such as an error that grows with a deviation of either sign) */
  double rho[HS_STUDY_MAX_METRICS][HS_STUDY_MAX_KEYS];
  double eta2[HS_STUDY_MAX_METRICS][HS_STUDY_MAX_KEYS];
} hs_sensitivity;

/* Standardised regression coefficients (Monte Carlo: SRC_i = b_i sd(x_i) / sd(y) of the
 * least-squares fit y = b_0 + sum b_i x_i over the ok cases with a finite metric), or
 * Morris elementary effects EE = dy / du, u the key scaled to [0, 1] over its range
 * (mu* = mean |EE|, sigma = standard deviation). */
int hs_sensitivity_compute(const hs_results *r, hs_sensitivity *s, hs_error *err);
/* The keys in order of influence on metric m (|SRC| or mu*, largest first, NaN last). */
void hs_sensitivity_rank(const hs_sensitivity *s, int m, int *order);
/* The same by the correlation ratio eta^2 (Monte Carlo), largest first, NaN last: the
 * ranking that also holds for a metric not monotone in the keys. */
void hs_sensitivity_rank_eta2(const hs_sensitivity *s, int m, int *order);

/* The distribution of metric m over the ok cases with a finite value: their number,
 * min, mean, the 5th, 50th and 95th percentiles (linear interpolation between order
 * statistics, Hyndman & Fan type 7, as numpy's default), max, and the row of the
 * largest value (the worst case of an error metric; -1 if there is none). An infinite
 * value (a tolerance never reached) counts as the largest. */
typedef struct hs_metric_distribution {
  long n;
  double min, mean, p5, p50, p95, max;
  long worst_row;
} hs_metric_distribution;
int hs_results_distribution(const hs_results *r, int m, hs_metric_distribution *d);
/* Of the cases hs_results_distribution counts for metric m (d->n), how many meet its goal
 * (goal_lo <= value <= goal_hi; an infinite value only an open bound); -1 when m has no
 * goal. */
long hs_results_within_goal(const hs_results *r, int m);
/* Per metric the keys ranked by |SRC| or mu*. */
void hs_sensitivity_print(FILE *f, const hs_results *r, const hs_sensitivity *s);

/* ---------------------------------------------------------------- figures */

/* The study's figures as PNG in dir (created if needed), each with the CSV of its data
 * beside it: grid: each kept metric against the first key (one line per value of the
 * second key), and a heat map of each metric over two keys; Monte Carlo: histograms of
 * the metrics and a scatter matrix of keys against metrics, and the sensitivity bar
 * charts; Morris: mu* / sigma bar charts; optimize: the convergence history. metrics:
 * names of the metrics to draw (NULL: every kept metric, up to 8). Returns the number of
 * figures written, or a negative code. */
int hs_study_plot(const char *db_path, const char *dir, const char *const *metrics,
                  int nmetrics, hs_error *err);

#ifdef __cplusplus
}
#endif
#endif
