/* Confidence of identified parameters (docs/studies.md, "Identification").
 *
 * A least-squares fit of p parameters to n weighted residuals r_i(x) (measured_ssr =
 * sum r_i^2) has, to first order about the optimum x*, the covariance
 *   C = s^2 (J^T J)^-1,  s^2 = RSS / (n - p),  J_ik = d r_i / d x_k
 * (Bates & Watts, Nonlinear Regression Analysis and Its Applications, 1988, sec. 2.3;
 * Seber & Wild, Nonlinear Regression, 1989, sec. 5.1), and the interval
 * x_k +- t_{(1+level)/2, n-p} sqrt(C_kk) with Student's quantile. For a model linear in
 * x these are the exact intervals of linear regression under Gaussian noise. J is taken
 * by central differences at x* (each record run in this process). */
#include <math.h>
#include "../io/sqlite_lazy.h" /* SQLite loaded on first use, as db.c */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/handles.h"
#include "hscara/sweep.h"
#include "internal.h"

/* ---- Student's t: P(T <= t) = 1 - I_x(dof/2, 1/2) / 2, x = dof / (dof + t^2), t >= 0,
 * with the regularised incomplete beta function I by its continued fraction (modified
 * Lentz; Abramowitz & Stegun 26.5.8). */
static double beta_cf(double a, double b, double x) {
  const double tiny = 1e-300;
  double c = 1.0, d = 1.0 - (a + b) * x / (a + 1.0);
  if (fabs(d) < tiny) d = tiny;
  d = 1.0 / d;
  double h = d;
  for (int m = 1; m <= 500; ++m) {
    const double m2 = 2.0 * m;
    double aa = m * (b - m) * x / ((a + m2 - 1.0) * (a + m2));
    d = 1.0 + aa * d;
    c = 1.0 + aa / c;
    if (fabs(d) < tiny) d = tiny;
    if (fabs(c) < tiny) c = tiny;
    d = 1.0 / d;
    h *= d * c;
    aa = -(a + m) * (a + b + m) * x / ((a + m2) * (a + m2 + 1.0));
    d = 1.0 + aa * d;
    c = 1.0 + aa / c;
    if (fabs(d) < tiny) d = tiny;
    if (fabs(c) < tiny) c = tiny;
    d = 1.0 / d;
    const double del = d * c;
    h *= del;
    if (fabs(del - 1.0) < 1e-15) break;
  }
  return h;
}

static double inc_beta(double a, double b, double x) {
  if (x <= 0.0) return 0.0;
  if (x >= 1.0) return 1.0;
  const double front = exp(lgamma(a + b) - lgamma(a) - lgamma(b) + a * log(x) + b * log1p(-x));
  if (x < (a + 1.0) / (a + b + 2.0)) return front * beta_cf(a, b, x) / a;
  return 1.0 - front * beta_cf(b, a, 1.0 - x) / b;
}

static double t_cdf(double t, double dof) {
  const double tail = 0.5 * inc_beta(0.5 * dof, 0.5, dof / (dof + t * t));
  return t >= 0.0 ? 1.0 - tail : tail;
}

double hs_student_t_quantile(double p, double dof) {
  if (!(p > 0.0 && p < 1.0 && dof > 0.0)) return NAN;
  if (p < 0.5) return -hs_student_t_quantile(1.0 - p, dof);
  double lo = 0.0, hi = 1.0;
  while (t_cdf(hi, dof) < p && hi < 1e12) hi *= 2.0;
  for (int i = 0; i < 200 && hi - lo > 1e-14 * hi; ++i) {
    const double mid = 0.5 * (lo + hi);
    if (t_cdf(mid, dof) < p) lo = mid;
    else hi = mid;
  }
  return 0.5 * (lo + hi);
}

/* Inverts the symmetric positive definite a (p x p) in place by Gauss-Jordan with
 * partial pivoting; -1 if it is singular to working precision (relative to its
 * diagonal). */
static int invert(double *a, int p) {
  double inv[HS_STUDY_MAX_KEYS * HS_STUDY_MAX_KEYS] = {0}, scale = 0.0;
  for (int i = 0; i < p; ++i) inv[i * p + i] = 1.0, scale = fmax(scale, fabs(a[i * p + i]));
  if (!(scale > 0.0)) return -1;
  for (int c = 0; c < p; ++c) {
    int piv = c;
    for (int r = c + 1; r < p; ++r)
      if (fabs(a[r * p + c]) > fabs(a[piv * p + c])) piv = r;
    if (!(fabs(a[piv * p + c]) > 1e-13 * scale)) return -1;
    for (int j = 0; j < p; ++j) {
      double t = a[c * p + j];
      a[c * p + j] = a[piv * p + j];
      a[piv * p + j] = t;
      t = inv[c * p + j];
      inv[c * p + j] = inv[piv * p + j];
      inv[piv * p + j] = t;
    }
    const double d = a[c * p + c];
    for (int j = 0; j < p; ++j) a[c * p + j] /= d, inv[c * p + j] /= d;
    for (int r = 0; r < p; ++r) {
      if (r == c) continue;
      const double f = a[r * p + c];
      for (int j = 0; j < p; ++j) a[r * p + j] -= f * a[c * p + j], inv[r * p + j] -= f * inv[c * p + j];
    }
  }
  memcpy(a, inv, sizeof(double) * (size_t)(p * p));
  return 0;
}

int hs_ident_covariance(const double *J, const double *r, long n, int p, const double *x,
                        double level, hs_ident_result *out) {
  memset(out, 0, sizeof *out);
  out->p = p;
  out->n = n;
  out->level = level;
  for (int k = 0; k < p; ++k) {
    out->value[k] = x[k];
    out->se[k] = out->lo[k] = out->hi[k] = NAN;
  }
  for (long i = 0; i < n; ++i) out->rss += r[i] * r[i];
  out->dof = (double)(n - p);
  if (n <= p) {
    snprintf(out->note, sizeof out->note, "%ld residuals for %d parameters: no degrees of "
             "freedom left", n, p);
    return HS_OK;
  }
  out->s2 = out->rss / out->dof;
  double a[HS_STUDY_MAX_KEYS * HS_STUDY_MAX_KEYS] = {0};
  for (long i = 0; i < n; ++i)
    for (int j = 0; j < p; ++j)
      for (int k = 0; k < p; ++k) a[j * p + k] += J[i * p + j] * J[i * p + k];
  if (invert(a, p) != 0) {
    snprintf(out->note, sizeof out->note, "J^T J is singular: the residuals do not determine "
             "every parameter (a parameter without effect, or two with the same)");
    return HS_OK;
  }
  out->t = hs_student_t_quantile(0.5 * (1.0 + level), out->dof);
  for (int k = 0; k < p; ++k) {
    out->se[k] = sqrt(out->s2 * a[k * p + k]);
    out->lo[k] = x[k] - out->t * out->se[k];
    out->hi[k] = x[k] + out->t * out->se[k];
  }
  for (int j = 0; j < p; ++j)
    for (int k = 0; k < p; ++k)
      out->corr[j * p + k] = a[j * p + k] / sqrt(a[j * p + j] * a[k * p + k]);
  out->ok = 1;
  return HS_OK;
}

/* Every measured record's weighted residuals at x, appended into *buf (grown). */
static int residuals_at(const hs_study *s, const double *x, double **buf, long *cap, long *n,
                        hs_error *err) {
  *n = 0;
  for (int j = 0; j <= s->nmore; ++j) {
    const hs_measured *m = j == 0 ? &s->measured : &s->more[j - 1];
    hs_experiment_params p;
    int rc = hs_study_params_from(s, m->base ? m->base : &s->base, x, &p, err);
    if (rc) return rc;
    hs_experiment *e = NULL;
    if ((rc = hs_experiment_create(&p, &e, err)) == HS_OK &&
        (rc = hs_experiment_run(e, err)) == HS_OK) {
      const hs_record *rec = hs_experiment_record(e);
      long need = hs_measured_residuals(m, rec, NULL, 0);
      if (*n + need > *cap) {
        long nc = 2 * (*n + need);
        double *nb = realloc(*buf, sizeof(double) * (size_t)nc);
        if (!nb) rc = hs_error_set(err, HS_ENOMEM, "out of memory");
        else *buf = nb, *cap = nc;
      }
      if (!rc) *n += hs_measured_residuals(m, rec, *buf + *n, *cap - *n);
    }
    hs_experiment_free(&e);
    if (rc) return rc;
  }
  return HS_OK;
}

int hs_ident_confidence(const hs_study *s, const double *x, double level, hs_ident_result *out,
                        hs_error *err) {
  memset(out, 0, sizeof *out);
  const int p = s->nkeys;
  double *r0 = NULL, *rp = NULL, *rm = NULL, *J = NULL;
  long c0 = 0, cp = 0, cm = 0, n = 0, np = 0, nm = 0;
  int rc = residuals_at(s, x, &r0, &c0, &n, err);
  if (!rc && n > 0 && !(J = malloc(sizeof(double) * (size_t)n * (size_t)p)))
    rc = hs_error_set(err, HS_ENOMEM, "out of memory");
  for (int k = 0; k < p && !rc; ++k) {
    const hs_study_key *key = &s->keys[k];
    double xp[HS_STUDY_MAX_KEYS], xm[HS_STUDY_MAX_KEYS];
    memcpy(xp, x, sizeof(double) * (size_t)p);
    memcpy(xm, x, sizeof(double) * (size_t)p);
    const double d = 1e-3;
    if (key->log_scale) {
      const double f = exp(d * log(key->max / key->min));
      xp[k] = fmin(key->max, x[k] * f);
      xm[k] = fmax(key->min, x[k] / f);
    } else {
      const double h = d * (key->max - key->min);
      xp[k] = fmin(key->max, x[k] + h);
      xm[k] = fmax(key->min, x[k] - h);
    }
    if ((rc = residuals_at(s, xp, &rp, &cp, &np, err)) || (rc = residuals_at(s, xm, &rm, &cm, &nm, err)))
      break;
    if (np != n || nm != n) {
      rc = hs_error_set(err, HS_EINVAL, "%s: the records cover %ld, %ld and %ld measured points "
                        "about the optimum (they must cover the same)", key->name, n, np, nm);
      break;
    }
    for (long i = 0; i < n; ++i) J[i * p + k] = (rp[i] - rm[i]) / (xp[k] - xm[k]);
  }
  if (!rc) rc = hs_ident_covariance(J, r0, n, p, x, level, out);
  free(r0);
  free(rp);
  free(rm);
  free(J);
  return rc;
}

void hs_ident_print(FILE *f, const hs_study *s, const hs_ident_result *o) {
  fprintf(f, "  confidence (%g %%): %ld residuals, %d parameters, RSS %.6g, s = %.6g "
          "(weighted residual), Student t %.6g with %g degrees of freedom\n",
          100.0 * o->level, o->n, o->p, o->rss, sqrt(o->s2), o->t, o->dof);
  if (!o->ok) {
    fprintf(f, "  no interval: %s\n", o->note);
    return;
  }
  fprintf(f, "  %-40s %-14s %-12s %-29s %s\n", "parameter", "value", "std error",
          "interval", "unit");
  for (int k = 0; k < o->p; ++k)
    fprintf(f, "  %-40s %-14.8g %-12.4g [%.8g, %.8g] %s\n", s->keys[k].name, o->value[k],
            o->se[k], o->lo[k], o->hi[k], s->keys[k].target.unit);
  if (o->p > 1) {
    fprintf(f, "  correlation:\n");
    for (int j = 0; j < o->p; ++j) {
      fprintf(f, "  %-40s", s->keys[j].name);
      for (int k = 0; k < o->p; ++k) fprintf(f, " %+7.4f", o->corr[j * o->p + k]);
      fputc('\n', f);
    }
  }
}

int hs_db_store_estimates(const char *path, const hs_study *s, const hs_ident_result *o,
                          hs_error *err) {
  sqlite3 *db = NULL;
  int rc = sqlite3_open_v2(path, &db, SQLITE_OPEN_READWRITE, NULL);
  sqlite3_stmt *st = NULL;
  const char *what = "open";
  if (rc == SQLITE_OK) {
    sqlite3_busy_timeout(db, 5000);
    what = "create the estimates";
    rc = sqlite3_exec(db,
                      "BEGIN IMMEDIATE;"
                      "CREATE TABLE IF NOT EXISTS estimates(idx INTEGER PRIMARY KEY, name TEXT "
                      "NOT NULL, unit TEXT, value REAL, std_error REAL, ci_low REAL, ci_high "
                      "REAL, level REAL, dof REAL, s2 REAL, rss REAL, n_residuals INTEGER);"
                      "CREATE TABLE IF NOT EXISTS estimate_correlation(i INTEGER, j INTEGER, "
                      "value REAL, PRIMARY KEY (i, j));"
                      "DELETE FROM estimates; DELETE FROM estimate_correlation;",
                      NULL, NULL, NULL);
  }
  if (rc == SQLITE_OK) {
    what = "store the estimates";
    rc = sqlite3_prepare_v2(db, "INSERT INTO estimates VALUES(?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                            -1, &st, NULL);
  }
  for (int k = 0; k < o->p && rc == SQLITE_OK; ++k) {
    sqlite3_reset(st);
    sqlite3_bind_int(st, 1, k);
    sqlite3_bind_text(st, 2, s->keys[k].name, -1, SQLITE_TRANSIENT);
    sqlite3_bind_text(st, 3, s->keys[k].target.unit, -1, SQLITE_TRANSIENT);
    const double v[] = {o->value[k], o->se[k], o->lo[k], o->hi[k], o->level, o->dof, o->s2, o->rss};
    for (int j = 0; j < 8; ++j) {
      if (isfinite(v[j])) sqlite3_bind_double(st, 4 + j, v[j]);
      else sqlite3_bind_null(st, 4 + j);
    }
    sqlite3_bind_int64(st, 12, o->n);
    rc = sqlite3_step(st) == SQLITE_DONE ? SQLITE_OK : SQLITE_ERROR;
  }
  sqlite3_finalize(st);
  st = NULL;
  if (rc == SQLITE_OK && o->ok)
    rc = sqlite3_prepare_v2(db, "INSERT INTO estimate_correlation VALUES(?, ?, ?)", -1, &st, NULL);
  for (int j = 0; j < o->p && rc == SQLITE_OK && o->ok; ++j)
    for (int k = 0; k < o->p && rc == SQLITE_OK; ++k) {
      sqlite3_reset(st);
      sqlite3_bind_int(st, 1, j);
      sqlite3_bind_int(st, 2, k);
      sqlite3_bind_double(st, 3, o->corr[j * o->p + k]);
      rc = sqlite3_step(st) == SQLITE_DONE ? SQLITE_OK : SQLITE_ERROR;
    }
  sqlite3_finalize(st);
  if (rc == SQLITE_OK) rc = sqlite3_exec(db, "COMMIT;", NULL, NULL, NULL);
  int out = HS_OK;
  if (rc != SQLITE_OK) {
    out = hs_error_set(err, HS_EIO, "%s: cannot %s: %s", path, what,
                       db ? sqlite3_errmsg(db) : sqlite3_errstr(rc));
    if (db) sqlite3_exec(db, "ROLLBACK;", NULL, NULL, NULL);
  }
  sqlite3_close(db);
  return out;
}
