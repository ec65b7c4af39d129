/* hscara sweep: running the cases of a study, in parallel, into a results database.
 *
 * Cases run in worker processes (fork): a case that crashes, hangs past the study's
 * case_timeout_s or diverges fails alone and is stored with its message while the others
 * go on. The parent process owns the SQLite database (WAL mode, one transaction per
 * finished case), so a sweep killed at any moment (kill -9 included) resumes where it
 * stopped: the same command runs only the cases not yet stored. Any other executor can
 * take the workers' place (hs_exec): the tool's MPI driver hands cases to the ranks of
 * an `mpirun` job that way, rank 0 owning the database (docs/studies.md). */
#ifndef HSCARA_SWEEP_H
#define HSCARA_SWEEP_H

#include <stdio.h>

#include "hscara/study.h"

#ifdef __cplusplus
extern "C" {
#endif

enum hs_case_status {
  HS_CASE_OK = 0,     /* ran to its end: metrics valid */
  HS_CASE_FAILED = 1, /* the simulation failed (diverged, solver, crashed, timed out) */
  HS_CASE_INPUT = 2   /* the parameters were rejected when the experiment was built */
};
const char *hs_case_status_name(int status); /* "ok", "failed", "input" */

/* What a worker is asked to run: a case id and its values (study keys in order). */
typedef struct hs_case_cmd {
  long id;
  int nx;
  double x[HS_STUDY_MAX_KEYS];
} hs_case_cmd;

typedef struct hs_case_result {
  long id;
  int status;                             /* enum hs_case_status */
  double wall_time;                       /* s, the worker's */
  char message[HS_ERRMSG_LEN];            /* "" when ok */
  double metrics[HS_STUDY_MAX_METRICS];   /* every study metric (hs_study_metric_at) */
} hs_case_result;

/* Runs one case inside a worker process. */
typedef void (*hs_case_fn)(void *ctx, const hs_case_cmd *cmd, hs_case_result *out);
/* Runs n cases at once (the ensemble's lanes, ensemble.h): out[i] for cmd[i]. */
typedef void (*hs_case_batch_fn)(void *ctx, const hs_case_cmd *cmd, int n, hs_case_result *out);

/* ---------------------------------------------------------------- executors */

/* Something that runs cases: a pool of local worker processes, or MPI ranks. */
typedef struct hs_exec {
  int (*idle)(struct hs_exec *x);   /* workers free for a case */
  int (*busy)(struct hs_exec *x);   /* cases running */
  int (*submit)(struct hs_exec *x, const hs_case_cmd *cmd, hs_error *err);
  /* One finished case into *out: 1, or 0 after timeout_ms (-1: wait), < 0 on error. */
  int (*wait)(struct hs_exec *x, hs_case_result *out, int timeout_ms, hs_error *err);
  void (*destroy)(struct hs_exec *x);
  void *impl;
  /* Optional (0 / NULL: one case at a time): a worker takes up to `batch` cases at once,
   * submitted together; idle() then counts the workers free for a batch. */
  int batch;
  int (*submit_batch)(struct hs_exec *x, const hs_case_cmd *cmd, int n, hs_error *err);
} hs_exec;

/* n worker processes forked now; each runs fn(ctx, ...) for the cases submitted. A case
 * running longer than timeout seconds (0: no limit) is killed and reported failed. */
int hs_pool_create(int n, hs_case_fn fn, void *ctx, double timeout, hs_exec **out,
                   hs_error *err);
/* The same with workers that run up to batch cases at once through bfn (batch 1: fn one
 * at a time). A batch may run timeout seconds per case it holds. A worker lost with a
 * batch (a crash, the time limit) reports each of its unfinished cases failed. */
int hs_pool_create_batch(int n, hs_case_fn fn, hs_case_batch_fn bfn, int batch, void *ctx,
                         double timeout, hs_exec **out, hs_error *err);
/* Worker process ids (up to n of them); returns how many. For the benchmark. */
int hs_pool_pids(hs_exec *x, long *pids, int n);
void hs_exec_free(hs_exec **x);

/* The number of online processors (at least 1). */
int hs_cpu_count(void);

/* ---------------------------------------------------------------- study cases */

/* The worker side of a study: its parameters, an optional directory to keep each case's
 * record in (case-NNNNNN.csv, with the provenance lines of a run's record, its scenario
 * name STUDY-case-NNNNNN), and the measured record for identification metrics. */
typedef struct hs_study_runner {
  const hs_study *study;
  const char *records_dir;  /* NULL: no records kept */
  int lanes;                /* cases integrated at once in SIMD lanes (ensemble.h): the
                               width from hs_lanes_choose; 0 or 1: one at a time */
} hs_study_runner;
/* hs_case_fn for a study: params from cmd->x, create, run, summary, metrics. */
void hs_study_run_case(void *ctx, const hs_case_cmd *cmd, hs_case_result *out);
/* hs_case_batch_fn for a study: the n cases' runs in the runner's lanes, each result as
 * hs_study_run_case gives it. */
void hs_study_run_cases(void *ctx, const hs_case_cmd *cmd, int n, hs_case_result *out);
/* Runs one experiment from parameters into *out (the common part of every case). With
 * record_path, the record is kept there as `hscara run` writes it, provenance lines
 * included (hs_write_record_csv): the scenario name record_name (may be NULL) and the
 * case's complete effective scenario, so that `hscara run` of those lines reruns the
 * case alone. hs_case_run_params is the same with no name. */
void hs_case_run_named(const hs_experiment_params *p, const hs_measured *measured,
                       const char *record_path, const char *record_name, hs_case_result *out);
void hs_case_run_params(const hs_experiment_params *p, const hs_measured *measured,
                        const char *record_path, hs_case_result *out);

/* ---------------------------------------------------------------- results database */

typedef struct hs_study_db hs_study_db;

/* Opens or creates path for study s. An existing database of another study (its study
 * text or effective base scenario differ), or of another hscara version, is refused with
 * HS_EINVAL and a message, unless fresh = 1, which empties it first. */
int hs_db_open(const char *path, const hs_study *s, int fresh, hs_study_db **out,
               hs_error *err);
void hs_db_close(hs_study_db **db);
/* done[i] = 1 for every case id i < n already stored; returns how many. */
long hs_db_done(hs_study_db *db, unsigned char *done, long n, hs_error *err);
/* Stores one finished case (values x of the study's keys) in one transaction. objective
 * and feasible: optimisation only (NaN and -1 otherwise). */
int hs_db_insert(hs_study_db *db, const hs_case_cmd *cmd, const hs_case_result *r,
                 double objective, int feasible, hs_error *err);
/* The stored case id, if there is one: 1 and *r filled (and its values into x), 0 if
 * none. */
int hs_db_lookup(hs_study_db *db, long id, hs_case_result *r, double *x, hs_error *err);

/* ---------------------------------------------------------------- sweeps */

typedef struct hs_sweep_stats hs_sweep_stats;
/* Called by hs_sweep_run, in the process that owns the database, after every stored case
 * and at least every 0.25 s while cases run, with the counts so far (st->planned: the
 * cases this call runs). A non-zero return stops the sweep: no further case is handed
 * out, the running ones are ended without being stored (a rerun runs them), the
 * database keeps every case stored so far, st->stopped is set and hs_sweep_run returns
 * HS_OK. The hook of a progress display (a binding's) and of an interrupt (the tool's
 * Ctrl-C): a handler sets a flag, the hook returns it. */
typedef int (*hs_sweep_progress_fn)(void *ctx, const hs_sweep_stats *st);

typedef struct hs_sweep_options {
  const char *db_path;
  int jobs;            /* worker processes (0: hs_cpu_count()) */
  int fresh;           /* 1: empty an existing database first (--new) */
  int keep_records;    /* 1: each case's record as CSV in DB_PATH.records/ */
  int progress;        /* 1: a progress line on stderr (a terminal) */
  long max_cases;      /* stop after this many new cases (0: all); for tests and demos */
  hs_exec *exec;       /* NULL: a pool of `jobs` local workers; otherwise the caller's
                          executor (e.g. the tool's MPI ranks), not freed here */
  hs_sweep_progress_fn on_progress; /* may be NULL (hs_sweep_run only) */
  void *progress_ctx;  /* its ctx */
  int lanes;           /* cases integrated at once in SIMD lanes: 0 auto (the CPU's
                          widest, HSCARA_ISA caps it), 1 one at a time, 4 (AVX2), 8
                          (AVX-512); see ensemble.h */
} hs_sweep_options;

struct hs_sweep_stats {
  long total, stored_before, ran, failed, input_errors;
  double wall;         /* s */
  long planned;        /* cases this call runs: those not stored, at most max_cases */
  int stopped;         /* 1: on_progress stopped the sweep before the planned cases ran */
  int lanes;           /* cases a worker integrated at once (1: one at a time) */
  const char *isa;     /* the lanes' instruction set: "scalar", "avx2" or "avx512" */
};

/* Runs every case of s (grid, Monte Carlo or Morris) not yet in the database. Returns
 * HS_OK when every case is stored (failed cases included: they are results). */
int hs_sweep_run(const hs_study *s, const hs_sweep_options *o, hs_sweep_stats *st,
                 hs_error *err);

/* Confidence of fitted parameters (identification: minimize measured_ssr). With the
 * weighted residuals r (n of them) at the optimum x and their Jacobian J (n x p, central
 * differences), the covariance is s^2 (J^T J)^-1 with s^2 = RSS / (n - p); the
 * interval x_k +- t se_k, t Student's quantile of (1 + level) / 2 with n - p degrees of
 * freedom, se_k = sqrt(C_kk); corr the correlation matrix C_ij / (se_i se_j). */
typedef struct hs_ident_result {
  int ok;                            /* 0: no interval (note says why) */
  int p;                             /* parameters */
  long n;                            /* residuals */
  double rss, s2, dof, level, t;     /* -, -, -, -, Student's quantile */
  double value[HS_STUDY_MAX_KEYS], se[HS_STUDY_MAX_KEYS];
  double lo[HS_STUDY_MAX_KEYS], hi[HS_STUDY_MAX_KEYS];
  double corr[HS_STUDY_MAX_KEYS * HS_STUDY_MAX_KEYS];
  char note[256];
} hs_ident_result;
/* The covariance, intervals and correlations from J (n x p, row-major), the residuals r
 * and the parameters x; HS_OK (out->ok 0 when J^T J is singular or n <= p). */
int hs_ident_covariance(const double *J, const double *r, long n, int p, const double *x,
                        double level, hs_ident_result *out);
/* The same for study s at x: every measured record run in this process at x and at
 * x +- a step of 1e-3 of each variable's range (in log for scale: log; one-sided at a
 * bound). Errors: a run that fails. */
int hs_ident_confidence(const hs_study *s, const double *x, double level, hs_ident_result *out,
                        hs_error *err);
/* Student's t quantile: P(T <= t) = p for dof degrees of freedom (dof > 0, 0 < p < 1). */
double hs_student_t_quantile(double p, double dof);
/* Prints out's table (value, standard error, interval, unit; the correlation matrix). */
void hs_ident_print(FILE *f, const hs_study *s, const hs_ident_result *out);
/* Stores out in the database at path (tables estimates and estimate_correlation,
 * replacing what they held). */
int hs_db_store_estimates(const char *path, const hs_study *s, const hs_ident_result *out,
                          hs_error *err);

/* Optimisation (NLopt): every evaluation is case id 0, 1, 2, ... in the database; a
 * resumed optimisation replays the stored evaluations without running them. */
typedef struct hs_opt_result {
  long evaluations;    /* all, stored ones included */
  long ran;            /* run in this call */
  long best_id;        /* -1 if no feasible evaluation */
  double best_objective;
  double best_x[HS_STUDY_MAX_KEYS];
  int nlopt_code;      /* NLopt's return code */
  const char *stop_reason;
  /* identification (the objective is measured_ssr alone): the fitted parameters'
   * confidence at the best point, also stored in the database */
  int have_ci;
  hs_ident_result ci;
} hs_opt_result;
int hs_optimize_run(const hs_study *s, const hs_sweep_options *o, hs_opt_result *res,
                    hs_error *err);

#ifdef __cplusplus
}
#endif
#endif
