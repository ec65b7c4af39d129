/* hscara study: many runs of one scenario as one design study.
 *
 * A study file (YAML, the conventions of scenario files, docs/studies.md) names a base
 * scenario (a file or a built-in name) with `set:` overrides, the keys it varies and how
 * (a grid, a Monte Carlo sample, a Morris design, or the variables of an optimisation)
 * and the metrics it keeps. Reading a study generates its whole case set and applies
 * every value of every case to a copy of the base scenario through the parameter
 * registry, so a bad key or value is reported before the first case runs, with the
 * study file's line and column and the registry's message (unit and range).
 *
 * Layer: above sim/ and io/ (it uses the registry and the scenario reader), below cli/.
 * The runner (hscara/sweep.h) executes cases; this header only defines them. */
#ifndef HSCARA_STUDY_H
#define HSCARA_STUDY_H

#include <stdint.h>

#include "hscara/common.h"
#include "hscara/experiment.h"

#ifdef __cplusplus
extern "C" {
#endif

#define HS_STUDY_FORMAT 1
#define HS_STUDY_MAX_KEYS 16
#define HS_STUDY_MAX_METRICS 96
#define HS_STUDY_MAX_GOALS 16
#define HS_STUDY_MAX_SETS 64
#define HS_STUDY_MAX_COLUMNS 8 /* measured columns */
#define HS_STUDY_MAX_RECORDS 16 /* measured records of one identification */
#define HS_STUDY_NAME_LEN 128

typedef enum hs_study_kind {
  HS_STUDY_GRID = 0,
  HS_STUDY_MONTE_CARLO,
  HS_STUDY_MORRIS,
  HS_STUDY_OPTIMIZE
} hs_study_kind;

typedef enum hs_study_dist {
  HS_DIST_UNIFORM = 0, /* a, b: min, max */
  HS_DIST_NORMAL,      /* a, b: mean, sd; truncated to [lo, hi] (default: +-inf) */
  HS_DIST_LOGNORMAL    /* a, b: median, sigma of ln x; truncated to [lo, hi] */
} hs_study_dist;

/* How a key's value reaches the parameters: a registry key (a scalar, or one element of
 * a pair written KEY[0] / KEY[1]), or one of the study layer's derived keys (both
 * actuators sized together, both valves). */
typedef struct hs_study_target {
  const struct hs_param_info *info; /* registry entry, NULL for a derived key */
  int element;                      /* -1: the whole scalar; 0 or 1: entry of a pair */
  int derived;                      /* index into the derived-key table, -1 if none */
  const char *unit, *doc;
  int numeric;                      /* 1: values are numbers; 0: names (enum / bool) */
  double min, max;                  /* valid range (numeric keys) */
  unsigned flags;                   /* HS_PARAM_MIN_OPEN | HS_PARAM_MAX_OPEN */
} hs_study_target;

typedef struct hs_study_key {
  char name[128];                   /* as written in the study */
  hs_study_target target;
  int line, col;                    /* 1-based position of the key in the study file */
  /* grid: nvalues values; names (non-numeric keys) are held as text */
  int nvalues;
  double *values;
  char **names;                     /* non-numeric keys only, nvalues entries */
  /* Monte Carlo */
  hs_study_dist dist;
  double a, b, lo, hi;
  /* Morris and optimize: bounds; optimize: start and log scaling */
  double min, max, start;
  int log_scale;
} hs_study_key;

typedef enum hs_opt_algorithm {
  HS_OPT_BOBYQA = 0,
  HS_OPT_COBYLA,
  HS_OPT_NELDERMEAD,
  HS_OPT_CRS2,
  HS_OPT_ISRES,
  HS_OPT_MULTISTART     /* local runs of opt.local from random starts (MLSL-free, plain) */
} hs_opt_algorithm;

typedef struct hs_opt_term {
  int metric;                       /* index into the study's metric list */
  double weight;                    /* objective: weight; constraint: unused */
  double lo, hi;                    /* constraint: lo <= metric <= hi (+-inf if open) */
  int line, col;
} hs_opt_term;

typedef struct hs_opt_spec {
  hs_opt_algorithm algorithm;
  hs_opt_algorithm local;           /* multistart's local algorithm (BOBYQA, COBYLA, NM) */
  int starts;                       /* multistart: local runs (first from the start point) */
  int maximize;                     /* 1: maximise the objective */
  hs_opt_term objective[8];
  int nobjective;
  hs_opt_term constraints[16];
  int nconstraints;
  long max_evals;                   /* budget: evaluations (0: 200) */
  double max_time;                  /* s, budget: wall time (0: none) */
  double x_rel, f_rel, f_abs;       /* tolerances (0: NLopt's default: off) */
  uint64_t seed;                    /* stochastic algorithms and multistart */
} hs_opt_spec;

/* A measured record for identification: a CSV time table (header row of record column
 * names, `t` first; '#' lines are comments), compared with the simulated record at the
 * measured times. */
typedef struct hs_measured {
  char path[1024];
  int ncols;                        /* compared columns */
  int rec_col[HS_STUDY_MAX_COLUMNS];/* record column index of each */
  double weight[HS_STUDY_MAX_COLUMNS]; /* per column; default 1 / RMS of the measured
                                          column (dimensionless sum) */
  long nrows;
  double *t;                        /* nrows, s */
  double *y;                        /* nrows x ncols, row-major, SI (the record's units) */
  /* the scenario this record was taken under: the study's base with the record's own
   * `set:` overrides (malloc'd; NULL: the study's base) */
  hs_experiment_params *base;
} hs_measured;

/* How a log's own columns map to record columns: the time column's name and its unit's
 * factor to s, and per compared column the log's name, the record column it is and the
 * factor of the log's unit to the record column's SI unit. */
typedef struct hs_measured_map {
  const char *time_name;
  double time_scale;
  int ncols;
  const char *log_name[HS_STUDY_MAX_COLUMNS];
  const char *record_name[HS_STUDY_MAX_COLUMNS];
  double scale[HS_STUDY_MAX_COLUMNS];
} hs_measured_map;

typedef struct hs_study {
  int format;
  char name[HS_STUDY_NAME_LEN];
  char path[1024];                  /* the study file ("" when read from a string) */
  char *text;                       /* the study file's text, as read */
  char scenario[1024];              /* as written (resolved relative to the file) */
  char scenario_name[HS_STUDY_NAME_LEN];
  char *scenario_text;              /* the effective base scenario (hs_scenario_write) */
  hs_experiment_params base;        /* the base scenario with the `set:` overrides */
  hs_study_kind kind;
  int zip;                          /* grid: 1 = keys zipped, 0 = full factorial */
  int lhs;                          /* Monte Carlo: Latin hypercube sampling */
  long count;                       /* Monte Carlo samples; Morris trajectories */
  int levels;                       /* Morris grid levels (even) */
  uint64_t seed;
  double case_timeout;              /* s, a case running longer fails; 0 = none */
  hs_study_key keys[HS_STUDY_MAX_KEYS];
  int nkeys;
  int metrics[HS_STUDY_MAX_METRICS];/* kept metrics: indices into hs_study_metric_at */
  int nmetrics;
  hs_opt_spec opt;
  /* goals: METRIC: {min, max}: what a case must meet (the report's and hscara compare
   * --robustness's "within the goal" counts); kept metrics */
  hs_opt_term goals[HS_STUDY_MAX_GOALS];
  int ngoals;
  hs_measured measured;             /* ncols == 0: none; the first measured record */
  hs_measured *more;                /* the further measured records (identification from
                                       several logs at once), nmore of them */
  int nmore;
  /* the case set: ncases x nkeys values (numeric keys: the value; names: the index into
   * the key's names); optimisation studies have none (cases come from the optimiser) */
  long ncases;
  double *cases;
} hs_study;

/* Reads and validates a study file (every key, value and case; see the header comment).
 * On error *s is left empty (hs_study_free is still safe). Errors: HS_EIO (file),
 * HS_EPARSE (YAML syntax), HS_EINVAL (a key or value), each "file:line:col: ...". */
int hs_study_read_file(const char *path, hs_study *s, hs_error *err);
/* Same from text; name stands for the file in messages and dir for relative paths (may
 * be NULL: the working directory). */
int hs_study_read_string(const char *text, const char *name, const char *dir, hs_study *s,
                         hs_error *err);
/* Same from text[0..len), which may hold any bytes (a NUL among them is refused). */
int hs_study_read_buffer(const char *text, size_t len, const char *name, const char *dir,
                         hs_study *s, hs_error *err);
void hs_study_free(hs_study *s);
/* The same into a study allocated here, for callers that cannot size hs_study (bindings
 * through a foreign-function interface): exactly one of path (a study file) and text (its
 * YAML; dir for its relative paths, may be NULL) is given. *out is NULL on error. Free
 * with hs_study_close, which also sets *s to NULL. */
int hs_study_open(const char *path, const char *text, const char *dir, hs_study **out,
                  hs_error *err);
void hs_study_close(hs_study **s);

/* The value of key k in case i as the registry would read it (shortest exact decimal,
 * or the name). */
void hs_study_value_text(const hs_study *s, long i, int k, char *buf, size_t n);
/* Applies value v (numeric) or the text to p through the key's target. where: message
 * prefix (may be NULL). */
int hs_study_target_apply(const hs_study_target *t, const char *name, hs_experiment_params *p,
                          double v, const char *text, const char *where, hs_error *err);
/* Resolves a key name (registry key, KEY[i] of a pair, or a derived key). Message names
 * the nearest valid key. */
int hs_study_target_find(const char *name, hs_study_target *t, hs_error *err);
/* The parameters of case i: the base with every key's value of that case. */
int hs_study_case_params(const hs_study *s, long i, hs_experiment_params *p, hs_error *err);
/* The parameters for the values x[nkeys] (optimisation). */
int hs_study_params_at(const hs_study *s, const double *x, hs_experiment_params *p,
                       hs_error *err);

/* ---------------------------------------------------------------- designs */

/* Full factorial (zip = 0: the last key varies fastest) or zip (every key the same number
 * of values n): writes the case values into out (ncases x nk) and returns ncases, -1 if
 * zip lengths differ (or a key has no value), -2 if the factorial's count exceeds
 * LONG_MAX. out may be NULL to count. */
long hs_design_grid(const int *nvalues, const double *const *values, int nk, int zip,
                    double *out);
/* n samples of nk keys as unit-cube coordinates u in (0, 1): independent uniform, or
 * Latin hypercube (each key's n samples in distinct strata [j/n, (j+1)/n)). */
void hs_design_unit(long n, int nk, int lhs, uint64_t seed, double *u);
/* The quantile of a key's distribution at u in (0, 1) (truncation included). */
double hs_design_quantile(const hs_study_key *k, double u);
/* Morris trajectories: r trajectories of nk+1 points on a p-level grid in [0, 1]^nk
 * (Morris 1991), out: r (nk + 1) x nk; consecutive points of a trajectory differ in one
 * key by Delta = p / (2 (p - 1)). */
void hs_design_morris(long r, int nk, int p, uint64_t seed, double *out);

/* ---------------------------------------------------------------- metrics */

/* The study metrics: every metric of the run summary (hscara/metrics.h, same order and
 * names) followed by the study layer's derived metrics (move speed, column mass,
 * measured-record errors). */
int hs_study_metric_count(void);
const char *hs_study_metric_name(int i);
const char *hs_study_metric_unit(int i);
const char *hs_study_metric_description(int i);
int hs_study_metric_index(const char *name);

/* Every study metric of a finished run into values[hs_study_metric_count()]; measured
 * may be NULL (its metrics NaN). */
void hs_study_metrics_of(const hs_experiment *e, const hs_summary *sum,
                         const hs_measured *measured, double *values);

/* Reads a measured CSV record for the columns named (record column names). */
int hs_measured_read(const char *path, const char *const *columns, int ncols, hs_measured *m,
                     hs_error *err);
void hs_measured_free(hs_measured *m);
/* The same for a log with its own column names and units (map); the values are
 * converted to SI on reading. Errors name the file, the line and the column. */
int hs_measured_read_map(const char *path, const hs_measured_map *map, hs_measured *m,
                         hs_error *err);
/* The factor from unit (e.g. "bar", "deg", "ms", "L/min") to si, the SI unit of a record
 * column as its table spells it ("Pa", "rad", "s", "m^3/s"); 0, or -1 with why (the units
 * si takes) when unit is unknown or of another quantity. */
int hs_measured_unit(const char *unit, const char *si, double *factor, char *why, size_t n);
/* The weighted residuals w_c (simulated - measured) of every compared column at every
 * measured time the record covers, column by column, into out[cap]; returns how many
 * there are (more than cap: only cap written). */
long hs_measured_residuals(const hs_measured *m, const hs_record *r, double *out, long cap);
/* Adds record m's part of the identification metrics: per column its RMS into
 * slots[slot0 + c] (while < nslots), sum of w_c RMS_c to *rms, sum of the squared
 * weighted residuals to *ssr. */
void hs_measured_add_metrics(const hs_measured *m, const hs_record *r, int slot0, double *rms,
                             double *slots, int nslots, double *ssr);
/* RMS of simulated minus measured for column c at the measured times (the record
 * interpolated linearly); NaN if the record does not cover them. */
double hs_measured_rms(const hs_measured *m, const hs_record *r, int c);

/* ---------------------------------------------------------------- derived keys */

/* Scales both rotary actuators geometrically to displacement dm from the reference
 * parameters ref (same shape, length scale (dm/dm_ref)^(1/3)): dead volume, housing and
 * rotor masses with dm, inertias with dm^(5/3); the valve's mass (1 kg, a G761-class
 * valve) does not scale. Used by the sizing studies. */
void hs_study_scale_actuators(hs_experiment_params *p, const hs_experiment_params *ref,
                              double dm);

#ifdef __cplusplus
}
#endif
#endif
