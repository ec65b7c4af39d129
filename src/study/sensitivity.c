/* Sensitivity of each metric to each key, from a results database:
 *   - Monte Carlo: standardised regression coefficients (Saltelli et al., Global
 *     Sensitivity Analysis: The Primer, 2008, sec. 1.2.5): the least-squares fit of the
 *     standardised metric on the standardised keys; SRC_i^2 sums to R^2 for independent
 *     keys, and R^2 says how much of the variance the linear model explains.
 *   - Morris design: elementary effects EE = dy / du along each trajectory, u the key
 *     scaled to [0, 1] over its range (Morris 1991); mu* = mean |EE| (Campolongo et al.
 *     2007) ranks the keys, sigma (standard deviation) flags non-linearity and
 *     interaction.
 *   - Monte Carlo, beside the SRC: Spearman's rank correlation of each key with the metric
 *     (Pearson's correlation of the ranks, ties given their mean rank), which ranks a
 *     monotone but non-linear influence; and the correlation ratio eta^2 = Var(E[y | x_k])
 *     / Var(y) (Pearson 1905; the first-order index of Saltelli et al. 2008, sec. 1.2.8,
 *     estimated from the sample itself by a one-way analysis of variance over B equally
 *     populated bins of x_k, B ~ sqrt(n)), bias-corrected as epsilon^2 = (SS_between -
 *     (B - 1) MS_within) / SS_total (Kelley 1935), which sees an error that grows with a
 *     deviation of either sign, where SRC and Spearman see none. */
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

/* The ok rows with a finite metric m and finite key values: their count, rows into row. */
static long usable_rows(const hs_results *r, int m, long *row) {
  long n = 0;
  for (long i = 0; i < r->nrows; ++i) {
    if (r->status[i] != HS_CASE_OK || !isfinite(r->m[i * r->nmetrics + m])) continue;
    int ok = 1;
    for (int k = 0; k < r->nkeys; ++k) ok &= isfinite(r->x[i * r->nkeys + k]) != 0;
    if (ok) row[n++] = i;
  }
  return n;
}

typedef struct ranked {
  double v;
  long i;
} ranked;

static int by_value(const void *a, const void *b) {
  const ranked *x = a, *y = b;
  if (x->v < y->v) return -1;
  if (x->v > y->v) return 1;
  return x->i < y->i ? -1 : x->i > y->i;
}

/* rank[j] (1-based, ties their mean rank) of v[j], j < n; tmp holds n entries. */
static void ranks_of(const double *v, long n, double *rank, ranked *tmp) {
  for (long j = 0; j < n; ++j) tmp[j].v = v[j], tmp[j].i = j;
  qsort(tmp, (size_t)n, sizeof *tmp, by_value);
  for (long a = 0; a < n;) {
    long b = a;
    while (b + 1 < n && tmp[b + 1].v == tmp[a].v) ++b;
    const double mean = 0.5 * (double)(a + b) + 1.0;
    for (long j = a; j <= b; ++j) rank[tmp[j].i] = mean;
    a = b + 1;
  }
}

static double pearson(const double *a, const double *b, long n) {
  double ma = 0.0, mb = 0.0, sab = 0.0, saa = 0.0, sbb = 0.0;
  for (long j = 0; j < n; ++j) ma += a[j], mb += b[j];
  ma /= (double)n;
  mb /= (double)n;
  for (long j = 0; j < n; ++j) {
    sab += (a[j] - ma) * (b[j] - mb);
    saa += (a[j] - ma) * (a[j] - ma);
    sbb += (b[j] - mb) * (b[j] - mb);
  }
  return saa > 0.0 && sbb > 0.0 ? sab / sqrt(saa * sbb) : NAN;
}

/* Spearman's rho and the bias-corrected correlation ratio of every key with metric m. */
static int rank_metric(const hs_results *r, int m, hs_sensitivity *s) {
  const int nk = r->nkeys;
  for (int k = 0; k < nk; ++k) s->rho[m][k] = s->eta2[m][k] = NAN;
  const size_t cap = (size_t)(r->nrows > 0 ? r->nrows : 1);
  long *row = malloc(sizeof(long) * cap);
  double *y = malloc(sizeof(double) * cap), *x = malloc(sizeof(double) * cap);
  double *ry = malloc(sizeof(double) * cap), *rx = malloc(sizeof(double) * cap);
  ranked *tmp = malloc(sizeof(ranked) * cap);
  int rc = row && y && x && ry && rx && tmp ? HS_OK : HS_ENOMEM;
  const long n = rc ? 0 : usable_rows(r, m, row);
  if (n >= 4) {
    double my = 0.0, sst = 0.0;
    for (long j = 0; j < n; ++j) y[j] = r->m[row[j] * r->nmetrics + m], my += y[j];
    my /= (double)n;
    for (long j = 0; j < n; ++j) sst += (y[j] - my) * (y[j] - my);
    ranks_of(y, n, ry, tmp);
    /* B bins of about equal count: sqrt(n), at least 2, at most n / 2 */
    long nb = (long)floor(sqrt((double)n) + 0.5);
    if (nb < 2) nb = 2;
    if (nb > n / 2) nb = n / 2;
    for (int k = 0; k < nk && sst > 0.0; ++k) {
      if (!r->key[k].numeric) continue;
      for (long j = 0; j < n; ++j) x[j] = r->x[row[j] * nk + k];
      ranks_of(x, n, rx, tmp);
      s->rho[m][k] = pearson(rx, ry, n);
      /* tmp is x sorted; cut it into nb runs, never splitting equal values */
      double ssb = 0.0;
      long groups = 0;
      for (long a = 0; a < n;) {
        long b = (long)((double)(groups + 1) * (double)n / (double)nb + 0.5) - 1;
        if (b < a) b = a;
        if (b > n - 1) b = n - 1;
        while (b + 1 < n && tmp[b + 1].v == tmp[b].v) ++b;
        double sum = 0.0;
        for (long j = a; j <= b; ++j) sum += y[tmp[j].i];
        const double cnt = (double)(b - a + 1), mean = sum / cnt;
        ssb += cnt * (mean - my) * (mean - my);
        ++groups;
        a = b + 1;
      }
      if (groups < 2 || n - groups < 1) continue;
      const double msw = (sst - ssb) / (double)(n - groups);
      s->eta2[m][k] = (ssb - (double)(groups - 1) * msw) / sst;
    }
  }
  free(row);
  free(y);
  free(x);
  free(ry);
  free(rx);
  free(tmp);
  return rc;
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
  for (int m = 0; m < HS_STUDY_MAX_METRICS; ++m)
    for (int k = 0; k < HS_STUDY_MAX_KEYS; ++k) s->rho[m][k] = s->eta2[m][k] = NAN;
  if (strcmp(r->kind, "monte_carlo") == 0) {
    s->method = HS_SENS_SRC;
    for (int m = 0; m < r->nmetrics; ++m) {
      src_metric(r, m, s);
      if (rank_metric(r, m, s) != HS_OK) return hs_error_set(err, HS_ENOMEM, "out of memory");
    }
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

void hs_sensitivity_rank_eta2(const hs_sensitivity *s, int m, int *order) {
  for (int k = 0; k < s->nkeys; ++k) order[k] = k;
  for (int a = 1; a < s->nkeys; ++a)
    for (int b = a; b > 0; --b) {
      double u = s->eta2[m][order[b]], v = s->eta2[m][order[b - 1]];
      if (!(u > v || (isnan(v) && !isnan(u)))) break;
      int t = order[b];
      order[b] = order[b - 1];
      order[b - 1] = t;
    }
}

static int by_double(const void *a, const void *b) {
  const double x = *(const double *)a, y = *(const double *)b;
  return x < y ? -1 : x > y;
}

/* Quantile q of sorted v[n] (type 7). */
static double quantile(const double *v, long n, double q) {
  const double h = q * (double)(n - 1);
  const long lo = (long)floor(h);
  if (lo >= n - 1) return v[n - 1];
  if (v[lo] == v[lo + 1]) return v[lo];
  return v[lo] + (h - (double)lo) * (v[lo + 1] - v[lo]);
}

int hs_results_distribution(const hs_results *r, int m, hs_metric_distribution *d) {
  d->n = 0;
  d->min = d->mean = d->p5 = d->p50 = d->p95 = d->max = NAN;
  d->worst_row = -1;
  if (m < 0 || m >= r->nmetrics) return HS_EINVAL;
  double *v = malloc(sizeof(double) * (size_t)(r->nrows > 0 ? r->nrows : 1));
  if (!v) return HS_ENOMEM;
  long n = 0;
  double sum = 0.0;
  for (long i = 0; i < r->nrows; ++i) {
    const double y = r->m[i * r->nmetrics + m];
    if (r->status[i] != HS_CASE_OK || isnan(y) || y == -INFINITY) continue;
    if (d->worst_row < 0 || y > r->m[d->worst_row * r->nmetrics + m]) d->worst_row = i;
    v[n] = y;
    sum += y;
    ++n;
  }
  d->n = n;
  if (n > 0) {
    qsort(v, (size_t)n, sizeof *v, by_double);
    d->min = v[0];
    d->max = v[n - 1];
    d->mean = sum / (double)n;
    d->p5 = quantile(v, n, 0.05);
    d->p50 = quantile(v, n, 0.5);
    d->p95 = quantile(v, n, 0.95);
  }
  free(v);
  return HS_OK;
}

void hs_sensitivity_print(FILE *f, const hs_results *r, const hs_sensitivity *s) {
  const int morris = s->method == HS_SENS_MORRIS;
  fprintf(f, "sensitivity of study %s: %s\n", r->name,
          morris ? "Morris elementary effects per unit of each key's range (mu* = mean |EE|, "
                   "sigma = std of EE; metric units)"
                 : "standardised regression coefficients (SRC, -; R^2 of the linear fit), "
                   "Spearman's rank correlation (rho, -) and the correlation ratio (eta^2, -: "
                   "the share of the variance the key explains alone)");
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
        fprintf(f, "  %-44s SRC %+-10.4f rho %+-8.3f eta^2 %-8.3f (b = %.4g %s per %s)\n",
                r->key[k].name, s->value[m][k], s->rho[m][k], s->eta2[m][k], s->mu[m][k],
                r->metric[m].unit, r->key[k].unit);
    }
  }
}
