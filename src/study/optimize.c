/* Optimisation studies with NLopt (Johnson, The NLopt nonlinear-optimization package).
 *
 * The variables are mapped to u in [0, 1] over their bounds (linearly, or in log for
 * `scale: log`), so that tolerances and initial steps mean the same for every variable
 * and algorithm. Each evaluation is case id 0, 1, 2, ... of the results database, run in
 * a worker process. The algorithms are deterministic given their evaluations (the
 * stochastic ones seeded by the study's seed), so a resumed optimisation asks for the
 * same points again: the stored ones are answered from the database without running,
 * and the optimisation goes on from where it stopped.
 *
 * A failed simulation is an infeasible point, not an error: its objective is the worst
 * finite objective seen so far plus a margin that grows with the distance (in u) to the
 * nearest point that ran, so that a model-based method is led back to where the model
 * runs; its constraints are violated. Inequality
 * constraints are handled natively by COBYLA and ISRES and through NLopt's augmented
 * Lagrangian (AUGLAG) around BOBYQA, Nelder-Mead and CRS2. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <nlopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "hscara/io.h"
#include "hscara/sense.h"
#include "hscara/sweep.h"
#include "internal.h"

typedef struct optctx {
  const hs_study *s;
  const hs_sweep_options *o;
  hs_study_db *db;
  hs_exec *pool;
  hs_study_runner runner;
  hs_opt_result *res;
  hs_error *err;
  int rc;                 /* first error: stops the optimisation */
  long evals;             /* evaluations so far (the next case id) */
  double worst;           /* largest finite objective seen (for failed points) */
  double *ok_u;           /* u of the evaluations that ran (n_ok x nkeys) */
  long n_ok, cap_ok;
  double t0;
  /* the last evaluation, for the constraint callbacks that follow it */
  double last_u[HS_STUDY_MAX_KEYS];
  int have_last;
  hs_case_result last;
} optctx;

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double to_x(const hs_study_key *k, double u) {
  if (u < 0.0) u = 0.0;
  if (u > 1.0) u = 1.0;
  double x = k->log_scale ? exp(log(k->min) + u * (log(k->max) - log(k->min)))
                          : k->min + u * (k->max - k->min);
  if (u == 0.0) x = k->min; /* the bounds exactly */
  if (u == 1.0) x = k->max;
  if (k->target.info && k->target.info->type == HS_PARAM_INT) x = floor(x + 0.5);
  return x;
}

static double to_u(const hs_study_key *k, double x) {
  return k->log_scale ? (log(x) - log(k->min)) / (log(k->max) - log(k->min))
                      : (x - k->min) / (k->max - k->min);
}

/* The minimised objective J (the weighted sum, negated to maximise) of a finished case;
 * NaN if it has none. */
static double objective_of(const hs_study *s, const hs_case_result *r) {
  if (r->status != HS_CASE_OK) return NAN;
  double j = 0.0;
  for (int i = 0; i < s->opt.nobjective; ++i)
    j += s->opt.objective[i].weight * r->metrics[s->opt.objective[i].metric];
  return s->opt.maximize ? -j : j;
}

/* Constraint c as g <= 0, scaled by its bound so that NLopt's tolerances are relative. */
static double constraint_of(const hs_study *s, const hs_case_result *r, int c) {
  const hs_opt_term *t = &s->opt.constraints[c / 2];
  const int upper = c % 2 == 0;
  const double bound = upper ? t->hi : t->lo;
  if (!isfinite(bound)) return -1.0; /* this side is open */
  const double v = r->status == HS_CASE_OK ? r->metrics[t->metric] : NAN;
  if (!isfinite(v)) return 1.0;      /* failed, or a metric that does not exist: violated */
  const double scale = fabs(bound) > 0.0 ? fabs(bound) : 1.0;
  return (upper ? v - bound : bound - v) / scale;
}

static int feasible_of(const hs_study *s, const hs_case_result *r) {
  if (!isfinite(objective_of(s, r))) return 0;
  for (int c = 0; c < 2 * s->opt.nconstraints; ++c)
    if (constraint_of(s, r, c) > 0.0) return 0;
  return 1;
}

/* Runs (or replays) the evaluation at u. */
static int evaluate(optctx *c, const double *u, hs_case_result *out) {
  const hs_study *s = c->s;
  hs_case_cmd cmd;
  memset(&cmd, 0, sizeof cmd);
  cmd.id = c->evals;
  cmd.nx = s->nkeys;
  for (int k = 0; k < s->nkeys; ++k) cmd.x[k] = to_x(&s->keys[k], u[k]);
  double stored_x[HS_STUDY_MAX_KEYS];
  int have = hs_db_lookup(c->db, cmd.id, out, stored_x, c->err);
  if (have < 0) return have;
  if (have) {
    for (int k = 0; k < s->nkeys; ++k)
      if (stored_x[k] != cmd.x[k])
        return hs_error_set(c->err, HS_EINVAL, "%s: evaluation %ld is stored with %s = %.17g, "
                            "the optimisation now asks for %.17g: the database does not "
                            "replay (use --new)", c->o->db_path, cmd.id, s->keys[k].name,
                            stored_x[k], cmd.x[k]);
  } else {
    if (!c->pool) {
      int rc = hs_pool_create(1, hs_study_run_case, &c->runner, s->case_timeout, &c->pool, c->err);
      if (rc) return rc;
    }
    int rc = c->pool->submit(c->pool, &cmd, c->err);
    if (rc) return rc;
    int got = c->pool->wait(c->pool, out, -1, c->err);
    if (got != 1) return got < 0 ? got : hs_error_set(c->err, HS_EIO, "worker: no result");
    double j = objective_of(s, out);
    if ((rc = hs_db_insert(c->db, &cmd, out, j, feasible_of(s, out), c->err))) return rc;
    ++c->res->ran;
    if (c->o->progress) {
      fprintf(stderr, "\r\033[Koptimize %s: evaluation %ld, objective %.6g%s", s->name, cmd.id, j,
              feasible_of(s, out) ? "" : " (infeasible)");
    }
  }
  ++c->evals;
  if (out->status == HS_CASE_OK) {
    if (c->n_ok == c->cap_ok) {
      long cap = c->cap_ok ? 2 * c->cap_ok : 256;
      double *nu = realloc(c->ok_u, sizeof(double) * (size_t)(cap * s->nkeys));
      if (!nu) return hs_error_set(c->err, HS_ENOMEM, "out of memory");
      c->ok_u = nu;
      c->cap_ok = cap;
    }
    memcpy(c->ok_u + c->n_ok++ * s->nkeys, u, sizeof(double) * (size_t)s->nkeys);
  }
  const double j = objective_of(s, out);
  if (isfinite(j) && (!isfinite(c->worst) || j > c->worst)) c->worst = j;
  if (feasible_of(s, out) && (c->res->best_id < 0 || j < c->res->best_objective)) {
    c->res->best_id = cmd.id;
    c->res->best_objective = j;
    memcpy(c->res->best_x, cmd.x, sizeof(double) * (size_t)s->nkeys);
  }
  c->res->evaluations = c->evals;
  return HS_OK;
}

/* The case at u: the last one if u is the same point (NLopt calls the constraints right
 * after the objective at one point), a new evaluation otherwise. */
static const hs_case_result *at(optctx *c, const double *u, nlopt_opt opt) {
  const int n = c->s->nkeys;
  if (c->have_last && memcmp(u, c->last_u, sizeof(double) * (size_t)n) == 0) return &c->last;
  if (c->rc) return NULL;
  if (c->evals >= c->s->opt.max_evals) {
    /* the budget is spent: NLopt stops at once */
    nlopt_force_stop(opt);
    return NULL;
  }
  int rc = evaluate(c, u, &c->last);
  if (rc) {
    c->rc = rc;
    nlopt_force_stop(opt);
    return NULL;
  }
  memcpy(c->last_u, u, sizeof(double) * (size_t)n);
  c->have_last = 1;
  return &c->last;
}

typedef struct cb {
  optctx *c;
  nlopt_opt opt;        /* the outermost optimiser (for force_stop) */
  int index;            /* constraint index */
} cb;

static double f_objective(unsigned n, const double *u, double *grad, void *data) {
  (void)grad; /* derivative-free algorithms only */
  cb *b = data;
  const hs_case_result *r = at(b->c, u, b->opt);
  if (!r) return HUGE_VAL;
  double j = objective_of(b->c->s, r);
  if (!isfinite(j)) {
    /* failed: worse than anything seen, finite so that model-based methods stay sane,
     * and sloping back towards the nearest point that ran */
    const optctx *c = b->c;
    double w = isfinite(c->worst) ? c->worst : 0.0, dmin = 0.0;
    for (long i = 0; i < c->n_ok; ++i) {
      double d = 0.0;
      for (unsigned k = 0; k < n; ++k) d += pow(u[k] - c->ok_u[i * n + k], 2);
      if (i == 0 || d < dmin) dmin = d;
    }
    j = w + (fabs(w) + 1.0) * (1.0 + sqrt(dmin));
  }
  return j;
}

static double f_constraint(unsigned n, const double *u, double *grad, void *data) {
  (void)n;
  (void)grad;
  cb *b = data;
  const hs_case_result *r = at(b->c, u, b->opt);
  return r ? constraint_of(b->c->s, r, b->index) : 1.0;
}

static nlopt_algorithm algo_of(hs_opt_algorithm a) {
  switch (a) {
  case HS_OPT_COBYLA: return NLOPT_LN_COBYLA;
  case HS_OPT_NELDERMEAD: return NLOPT_LN_NELDERMEAD;
  case HS_OPT_CRS2: return NLOPT_GN_CRS2_LM;
  case HS_OPT_ISRES: return NLOPT_GN_ISRES;
  default: return NLOPT_LN_BOBYQA;
  }
}

static void set_stops(nlopt_opt opt, const hs_opt_spec *o) {
  if (o->x_rel > 0) nlopt_set_xtol_abs1(opt, o->x_rel);
  if (o->f_rel > 0) nlopt_set_ftol_rel(opt, o->f_rel);
  if (o->f_abs > 0) nlopt_set_ftol_abs(opt, o->f_abs);
}

/* One NLopt run of algorithm a from u (in place). */
static nlopt_result run_one(optctx *c, hs_opt_algorithm a, double *u, double *fmin) {
  const hs_study *s = c->s;
  const hs_opt_spec *o = &s->opt;
  const unsigned n = (unsigned)s->nkeys;
  const int ncon = 2 * o->nconstraints;
  const int native = a == HS_OPT_COBYLA || a == HS_OPT_ISRES;
  nlopt_opt opt = nlopt_create(ncon && !native ? NLOPT_AUGLAG : algo_of(a), n);
  nlopt_opt local = NULL;
  if (!opt) return NLOPT_OUT_OF_MEMORY;
  if (ncon && !native) {
    local = nlopt_create(algo_of(a), n);
    set_stops(local, o);
    if (o->f_rel <= 0 && o->x_rel <= 0) nlopt_set_ftol_rel(local, 1e-6);
    nlopt_set_local_optimizer(opt, local);
  }
  double lo[HS_STUDY_MAX_KEYS], hi[HS_STUDY_MAX_KEYS];
  for (unsigned k = 0; k < n; ++k) lo[k] = 0.0, hi[k] = 1.0;
  nlopt_set_lower_bounds(opt, lo);
  nlopt_set_upper_bounds(opt, hi);
  cb fb = {c, opt, 0}, cbs[32];
  nlopt_set_min_objective(opt, f_objective, &fb);
  for (int i = 0; i < ncon; ++i) {
    cbs[i].c = c;
    cbs[i].opt = opt;
    cbs[i].index = i;
    const hs_opt_term *t = &o->constraints[i / 2];
    if (!isfinite(i % 2 == 0 ? t->hi : t->lo)) continue; /* an open side */
    nlopt_add_inequality_constraint(opt, f_constraint, &cbs[i], 1e-6);
  }
  set_stops(opt, o);
  nlopt_set_initial_step1(opt, 0.1);
  long left = o->max_evals - c->evals;
  nlopt_set_maxeval(opt, (int)(left > 0 ? left : 1));
  if (o->max_time > 0) nlopt_set_maxtime(opt, fmax(1e-3, o->max_time - (now_s() - c->t0)));
  c->have_last = 0;
  nlopt_result rc = nlopt_optimize(opt, u, fmin);
  nlopt_destroy(opt);
  if (local) nlopt_destroy(local);
  return rc;
}

static const char *reason(nlopt_result r, const optctx *c) {
  if (c->rc) return "error";
  if (c->evals >= c->s->opt.max_evals) return "evaluation budget spent";
  switch (r) {
  case NLOPT_STOPVAL_REACHED: return "stop value reached";
  case NLOPT_FTOL_REACHED: return "objective tolerance reached";
  case NLOPT_XTOL_REACHED: return "variable tolerance reached";
  case NLOPT_MAXEVAL_REACHED: return "evaluation budget spent";
  case NLOPT_MAXTIME_REACHED: return "time budget spent";
  case NLOPT_SUCCESS: return "converged";
  case NLOPT_ROUNDOFF_LIMITED: return "limited by round-off";
  case NLOPT_FORCED_STOP: return "stopped";
  default: return "NLopt failure";
  }
}

int hs_optimize_run(const hs_study *s, const hs_sweep_options *o, hs_opt_result *res,
                    hs_error *err) {
  memset(res, 0, sizeof *res);
  res->best_id = -1;
  res->best_objective = NAN;
  if (s->kind != HS_STUDY_OPTIMIZE)
    return hs_error_set(err, HS_EINVAL, "%s: not an optimisation study: use hscara sweep", s->name);
  optctx c;
  memset(&c, 0, sizeof c);
  c.s = s;
  c.o = o;
  c.res = res;
  c.err = err;
  c.worst = NAN;
  c.t0 = now_s();
  c.runner.study = s;
  char rdir[4096];
  int rc = hs_db_open(o->db_path, s, o->fresh, &c.db, err);
  if (rc) return rc;
  if (o->keep_records) {
    if ((rc = hs_records_dir(o->db_path, rdir, sizeof rdir, err))) {
      hs_db_close(&c.db);
      return rc;
    }
    c.runner.records_dir = rdir;
  }
  nlopt_srand(s->opt.seed);
  double u[HS_STUDY_MAX_KEYS], f = 0.0;
  for (int k = 0; k < s->nkeys; ++k) u[k] = to_u(&s->keys[k], s->keys[k].start);
  nlopt_result r;
  if (s->opt.algorithm == HS_OPT_MULTISTART) {
    hs_rng g;
    hs_rng_seed(&g, s->opt.seed);
    r = NLOPT_SUCCESS;
    for (int start = 0; start < s->opt.starts && !c.rc && c.evals < s->opt.max_evals; ++start) {
      if (start > 0)
        for (int k = 0; k < s->nkeys; ++k) u[k] = hs_rng_uniform(&g);
      r = run_one(&c, s->opt.local, u, &f);
      if (s->opt.max_time > 0 && now_s() - c.t0 >= s->opt.max_time) break;
    }
  } else {
    r = run_one(&c, s->opt.algorithm, u, &f);
  }
  if (o->progress && res->ran) fputc('\n', stderr);
  res->nlopt_code = (int)r;
  res->stop_reason = reason(r, &c);
  /* identification: the least-squares objective alone gives the fit's confidence */
  if (!c.rc && res->best_id >= 0 && !s->opt.maximize && s->opt.nobjective == 1 &&
      strcmp(hs_study_metric_name(s->opt.objective[0].metric), "measured_ssr") == 0) {
    hs_error e = {0};
    res->have_ci = 1;
    if (hs_ident_confidence(s, res->best_x, 0.95, &res->ci, &e) != HS_OK) {
      res->ci.ok = 0;
      snprintf(res->ci.note, sizeof res->ci.note, "%.250s", e.msg);
    }
    c.rc = hs_db_store_estimates(o->db_path, s, &res->ci, err);
  }
  hs_exec_free(&c.pool);
  hs_db_close(&c.db);
  free(c.ok_u);
  return c.rc;
}
