/* Sensitivity of each metric to each key, from a results database:
 *   - Monte Carlo: standardised regression coefficients (Saltelli et al., Global
 *     Sensitivity Analysis: The Primer, 2008, sec. 1.2.5): the least-squares fit of the
 *     standardised metric on the standardised keys; SRC_i^2 sums to R^2 for independent
 *     keys, and R^2 says how much of the variance the linear model explains.
 *   - Morris design: elementary effects EE = dy / du along each trajectory, u the key
 *     scaled to [0, 1] over its range (Morris 1991); mu* = mean |EE| (Campolongo et al.
 *     2007) ranks the keys, sigma (standard deviation) flags non-linearity and
 *     interaction. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/results.h"
#include "hscara/sweep.h"

/* Solves A x = b (n x n, row-major, overwritten) by Gaussian elimination with partial
 * pivoting; returns 0, or -1 if A is singular to working precision. */
static int solve(double *a, double *b, int n) {
  for (int c = 0; c < n; ++c) {
    int p = c;
    for (int r = c + 1; r < n; ++r)
      if (fabs(a[r * n + c]) > fabs(a[p * n + c])) p = r;
    if (!(fabs(a[p * n + c]) > 1e-12)) return -1;
    if (p != c) {
      for (int j = 0; j < n; ++j) {
        double t = a[c * n + j];
        a[c * n + j] = a[p * n + j];
        a[p * n + j] = t;
      }
      double t = b[c];
      b[c] = b[p];
      b[p] = t;
    }
    for (int r = c + 1; r < n; ++r) {
      double f = a[r * n + c] / a[c * n + c];
      for (int j = c; j < n; ++j) a[r * n + j] -= f * a[c * n + j];
      b[r] -= f * b[c];
    }
  }
  for (int c = n - 1; c >= 0; --c) {
    double s = b[c];
    for (int j = c + 1; j < n; ++j) s -= a[c * n + j] * b[j];
    b[c] = s / a[c * n + c];
  }
  return 0;
}

static void src_metric(const hs_results *r, int m, hs_sensitivity *s) {
  const int nk = r->nkeys;
  int use[HS_STUDY_MAX_KEYS], nu = 0;
  double mean[HS_STUDY_MAX_KEYS + 1] = {0}, sd[HS_STUDY_MAX_KEYS + 1] = {0};
  long n = 0;
  for (int k = 0; k < nk; ++k) s->value[m][k] = s->mu[m][k] = s->sigma[m][k] = NAN;
  s->r2[m] = NAN;
  /* the rows used: ok, finite metric, finite numeric keys */
  for (long i = 0; i < r->nrows; ++i) {
    double y = r->m[i * r->nmetrics + m];
    if (r->status[i] != HS_CASE_OK || !isfinite(y)) continue;
    ++n;
    mean[nk] += y;
    for (int k = 0; k < nk; ++k) mean[k] += r->x[i * nk + k];
  }
  s->n[m] = n;
  if (n < nk + 2) return;
  for (int k = 0; k <= nk; ++k) mean[k] /= (double)n;
  for (long i = 0; i < r->nrows; ++i) {
    double y = r->m[i * r->nmetrics + m];
    if (r->status[i] != HS_CASE_OK || !isfinite(y)) continue;
    sd[nk] += (y - mean[nk]) * (y - mean[nk]);
    for (int k = 0; k < nk; ++k)
      sd[k] += (r->x[i * nk + k] - mean[k]) * (r->x[i * nk + k] - mean[k]);
  }
  for (int k = 0; k <= nk; ++k) sd[k] = sqrt(sd[k] / (double)(n - 1));
  if (!(sd[nk] > 0.0)) return; /* a constant metric: no key moves it */
  for (int k = 0; k < nk; ++k)
    if (r->key[k].numeric && sd[k] > 0.0) use[nu++] = k;
  if (nu == 0) return;
  /* normal equations of the standardised variables: the correlation matrix */
  double a[HS_STUDY_MAX_KEYS * HS_STUDY_MAX_KEYS] = {0}, b[HS_STUDY_MAX_KEYS] = {0};
  for (long i = 0; i < r->nrows; ++i) {
    double y = r->m[i * r->nmetrics + m];
    if (r->status[i] != HS_CASE_OK || !isfinite(y)) continue;
    double z[HS_STUDY_MAX_KEYS], zy = (y - mean[nk]) / sd[nk];
    for (int p = 0; p < nu; ++p) z[p] = (r->x[i * nk + use[p]] - mean[use[p]]) / sd[use[p]];
    for (int p = 0; p < nu; ++p) {
      b[p] += z[p] * zy;
      for (int q = 0; q < nu; ++q) a[p * nu + q] += z[p] * z[q];
    }
  }
  double bb[HS_STUDY_MAX_KEYS];
  memcpy(bb, b, sizeof bb);
  if (solve(a, bb, nu) != 0) return;
  /* R^2 = 1 - SS_res / SS_tot, in standardised units SS_tot = n - 1 */
  double ss = 0.0;
  for (long i = 0; i < r->nrows; ++i) {
    double y = r->m[i * r->nmetrics + m];
    if (r->status[i] != HS_CASE_OK || !isfinite(y)) continue;
    double e = (y - mean[nk]) / sd[nk];
    for (int p = 0; p < nu; ++p) e -= bb[p] * (r->x[i * nk + use[p]] - mean[use[p]]) / sd[use[p]];
    ss += e * e;
  }
  s->r2[m] = 1.0 - ss / (double)(n - 1);
  for (int p = 0; p < nu; ++p) {
    s->value[m][use[p]] = bb[p];
    s->mu[m][use[p]] = bb[p] * sd[nk] / sd[use[p]];
  }
}

/* The key's value scaled to [0, 1] over its range. */
static double unit_of(const hs_results_column *k, double v) {
  if (k->log_scale) return (log(v) - log(k->min)) / (log(k->max) - log(k->min));
  return (v - k->min) / (k->max - k->min);
}

static int morris_metric(const hs_results *r, int m, const long *row_of, long nid,
                         hs_sensitivity *s) {
  const int nk = r->nkeys;
  double sum[HS_STUDY_MAX_KEYS] = {0}, sabs[HS_STUDY_MAX_KEYS] = {0}, ssq[HS_STUDY_MAX_KEYS] = {0};
  long cnt[HS_STUDY_MAX_KEYS] = {0}, total = 0;
  const long per = nk + 1;
  for (long t = 0; (t + 1) * per <= nid; ++t)
    for (long j = 1; j < per; ++j) {
      long a = row_of[t * per + j - 1], b = row_of[t * per + j];
      if (a < 0 || b < 0 || r->status[a] != HS_CASE_OK || r->status[b] != HS_CASE_OK) continue;
      double ya = r->m[a * r->nmetrics + m], yb = r->m[b * r->nmetrics + m];
      if (!isfinite(ya) || !isfinite(yb)) continue;
      int moved = -1;
      for (int k = 0; k < nk; ++k)
        if (r->x[a * nk + k] != r->x[b * nk + k]) moved = moved == -1 ? k : -2;
      if (moved < 0) continue;
      const hs_results_column *key = &r->key[moved];
      double du = unit_of(key, r->x[b * nk + moved]) - unit_of(key, r->x[a * nk + moved]);
      if (!(fabs(du) > 0.0)) continue;
      double ee = (yb - ya) / du;
      sum[moved] += ee;
      sabs[moved] += fabs(ee);
      ssq[moved] += ee * ee;
      ++cnt[moved];
      ++total;
    }
  s->n[m] = total;
  s->r2[m] = NAN;
  for (int k = 0; k < nk; ++k) {
    const double c = (double)cnt[k];
    s->value[m][k] = cnt[k] ? sabs[k] / c : NAN;
    s->mu[m][k] = cnt[k] ? sum[k] / c : NAN;
    s->sigma[m][k] = cnt[k] > 1 ? sqrt(fmax(0.0, (ssq[k] - sum[k] * sum[k] / c) / (c - 1.0))) : NAN;
  }
  return HS_OK;
}

int hs_sensitivity_compute(const hs_results *r, hs_sensitivity *s, hs_error *err) {
  memset(s, 0, sizeof *s);
  s->nkeys = r->nkeys;
  s->nmetrics = r->nmetrics;
  if (strcmp(r->kind, "monte_carlo") == 0) {
    s->method = HS_SENS_SRC;
    for (int m = 0; m < r->nmetrics; ++m) src_metric(r, m, s);
    return HS_OK;
  }
  if (strcmp(r->kind, "morris") != 0)
    return hs_error_set(err, HS_EINVAL, "%s: a %s study: sensitivity needs a monte_carlo or "
                        "morris study", r->path, r->kind);
  s->method = HS_SENS_MORRIS;
  for (int k = 0; k < r->nkeys; ++k)
    if (!(r->key[k].max > r->key[k].min))
      return hs_error_set(err, HS_EINVAL, "%s: key %s has no range", r->path, r->key[k].name);
  long nid = r->ncases > 0 ? r->ncases : 0;
  for (long i = 0; i < r->nrows; ++i)
    if (r->id[i] + 1 > nid) nid = r->id[i] + 1;
  long *row_of = malloc(sizeof(long) * (size_t)(nid > 0 ? nid : 1));
  if (!row_of) return hs_error_set(err, HS_ENOMEM, "out of memory");
  for (long i = 0; i < nid; ++i) row_of[i] = -1;
  for (long i = 0; i < r->nrows; ++i) row_of[r->id[i]] = i;
  for (int m = 0; m < r->nmetrics; ++m) morris_metric(r, m, row_of, nid, s);
  free(row_of);
  return HS_OK;
}

void hs_sensitivity_rank(const hs_sensitivity *s, int m, int *order) {
  for (int k = 0; k < s->nkeys; ++k) order[k] = k;
  for (int a = 1; a < s->nkeys; ++a) /* insertion sort by |value|, NaN last */
    for (int b = a; b > 0; --b) {
      double u = fabs(s->value[m][order[b]]), v = fabs(s->value[m][order[b - 1]]);
      if (!(u > v || (isnan(v) && !isnan(u)))) break;
      int t = order[b];
      order[b] = order[b - 1];
      order[b - 1] = t;
    }
}

void hs_sensitivity_print(FILE *f, const hs_results *r, const hs_sensitivity *s) {
  const int morris = s->method == HS_SENS_MORRIS;
  fprintf(f, "sensitivity of study %s: %s\n", r->name,
          morris ? "Morris elementary effects per unit of each key's range (mu* = mean |EE|, "
                   "sigma = std of EE; metric units)"
                 : "standardised regression coefficients (SRC, -; R^2 of the linear fit)");
  for (int m = 0; m < s->nmetrics; ++m) {
    int order[HS_STUDY_MAX_KEYS];
    hs_sensitivity_rank(s, m, order);
    fprintf(f, "%s [%s]", r->metric[m].name, r->metric[m].unit);
    if (morris) fprintf(f, ": %ld elementary effects\n", s->n[m]);
    else fprintf(f, ": %ld cases, R^2 = %.3g\n", s->n[m], s->r2[m]);
    for (int j = 0; j < s->nkeys; ++j) {
      int k = order[j];
      if (morris)
        fprintf(f, "  %-44s mu* %-12.4g mu %-12.4g sigma %.4g\n", r->key[k].name, s->value[m][k],
                s->mu[m][k], s->sigma[m][k]);
      else
        fprintf(f, "  %-44s SRC %+-10.4f (b = %.4g %s per %s)\n", r->key[k].name, s->value[m][k],
                s->mu[m][k], r->metric[m].unit, r->key[k].unit);
    }
  }
}
