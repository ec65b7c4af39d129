/* Designs of experiments: grids, Monte Carlo (independent or Latin hypercube) and Morris
 * trajectories. Pure functions of their arguments and the seed: the same study gives the
 * same cases on every machine (xoshiro256** of the sensor noise, hscara/sense.h). */
#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/sense.h"
#include "hscara/study.h"

long hs_design_grid(const int *nvalues, const double *const *values, int nk, int zip,
                    double *out) {
  if (nk <= 0) return 0;
  long n = zip ? nvalues[0] : 1;
  for (int k = 0; k < nk; ++k) {
    if (nvalues[k] < 1 || (zip && nvalues[k] != n)) return -1;
    /* the product checked before it is formed: a factorial of a few long value lists
     * overflows a long (4 keys x 65536 values is 2^64) */
    if (!zip && n > LONG_MAX / nvalues[k]) return -2;
    if (!zip) n *= nvalues[k];
  }
  if (!out) return n;
  for (long i = 0; i < n; ++i) {
    long rest = i;
    for (int k = nk - 1; k >= 0; --k) {
      long j = zip ? i : rest % nvalues[k];
      if (!zip) rest /= nvalues[k];
      out[i * nk + k] = values[k][j];
    }
  }
  return n;
}

/* u in (0, 1): never exactly 0, so that every quantile is finite. */
static double open_uniform(hs_rng *r) {
  double u;
  do u = hs_rng_uniform(r);
  while (u == 0.0);
  return u;
}

void hs_design_unit(long n, int nk, int lhs, uint64_t seed, double *u) {
  hs_rng r;
  hs_rng_seed(&r, seed);
  if (!lhs) {
    for (long i = 0; i < n * nk; ++i) u[i] = open_uniform(&r);
    return;
  }
  long *perm = malloc(sizeof(long) * (size_t)(n > 0 ? n : 1));
  if (!perm) {
    for (long i = 0; i < n * nk; ++i) u[i] = NAN;
    return;
  }
  for (int k = 0; k < nk; ++k) {
    for (long j = 0; j < n; ++j) perm[j] = j;
    for (long j = n - 1; j > 0; --j) { /* Fisher-Yates */
      long m = (long)(hs_rng_uniform(&r) * (double)(j + 1));
      if (m > j) m = j;
      long t = perm[j];
      perm[j] = perm[m];
      perm[m] = t;
    }
    for (long i = 0; i < n; ++i) {
      double v = ((double)perm[i] + open_uniform(&r)) / (double)n;
      u[i * nk + k] = v < 1.0 ? v : nextafter(1.0, 0.0);
    }
  }
  free(perm);
}

static double norm_cdf(double z) { return 0.5 * erfc(-z / sqrt(2.0)); }

/* Inverse of the standard normal CDF: Acklam's rational approximation (relative error
 * 1.15e-9) polished by one Halley step on erfc, which brings it to double precision. */
static double norm_quantile(double p) {
  static const double a[] = {-3.969683028665376e+01, 2.209460984245205e+02,
                             -2.759285104469687e+02, 1.383577518672690e+02,
                             -3.066479806614716e+01, 2.506628277459239e+00};
  static const double b[] = {-5.447609879822406e+01, 1.615858368580409e+02,
                             -1.556989798598866e+02, 6.680131188771972e+01,
                             -1.328068155288572e+01};
  static const double c[] = {-7.784894002430293e-03, -3.223964580411365e-01,
                             -2.400758277161838e+00, -2.549732539343734e+00,
                             4.374664141464968e+00,  2.938163982698783e+00};
  static const double d[] = {7.784695709041462e-03, 3.224671290700398e-01,
                             2.445134137142996e+00, 3.754408661907416e+00};
  if (!(p > 0.0)) return -INFINITY;
  if (!(p < 1.0)) return INFINITY;
  double x;
  if (p < 0.02425) {
    double q = sqrt(-2.0 * log(p));
    x = (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
        ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0);
  } else if (p > 1.0 - 0.02425) {
    double q = sqrt(-2.0 * log1p(-p));
    x = -(((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
        ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0);
  } else {
    double q = p - 0.5, r = q * q;
    x = (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
        (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0);
  }
  double e = norm_cdf(x) - p;
  double u = e * sqrt(2.0 * HS_PI) * exp(0.5 * x * x);
  return x - u / (1.0 + 0.5 * x * u);
}

double hs_design_quantile(const hs_study_key *k, double u) {
  switch (k->dist) {
  case HS_DIST_UNIFORM: return k->a + u * (k->b - k->a);
  case HS_DIST_NORMAL:
  case HS_DIST_LOGNORMAL: {
    const int logn = k->dist == HS_DIST_LOGNORMAL;
    const double mu = logn ? log(k->a) : k->a, sd = k->b;
    double lo = k->lo, hi = k->hi;
    if (logn) {
      lo = lo > 0.0 ? log(lo) : -INFINITY;
      hi = hi > 0.0 ? log(hi) : -INFINITY;
    }
    /* truncation: u maps into [Phi(lo), Phi(hi)] */
    const double plo = isfinite(lo) ? norm_cdf((lo - mu) / sd) : 0.0;
    const double phi = isfinite(hi) ? norm_cdf((hi - mu) / sd) : 1.0;
    double z = norm_quantile(plo + u * (phi - plo));
    double x = mu + sd * z;
    if (x < lo) x = lo; /* rounding at the truncation points */
    if (x > hi) x = hi;
    return logn ? exp(x) : x;
  }
  }
  return NAN;
}

void hs_design_morris(long r, int nk, int p, uint64_t seed, double *out) {
  hs_rng g;
  hs_rng_seed(&g, seed);
  const double delta = (double)p / (2.0 * (double)(p - 1));
  const int nbase = p / 2; /* base levels 0 .. p/2 - 1: base + delta stays in [0, 1] */
  int order[HS_STUDY_MAX_KEYS];
  double x[HS_STUDY_MAX_KEYS], dir[HS_STUDY_MAX_KEYS];
  for (long t = 0; t < r; ++t) {
    double *pt = out + t * (nk + 1) * nk;
    for (int k = 0; k < nk; ++k) {
      int lev = (int)(hs_rng_uniform(&g) * nbase);
      if (lev >= nbase) lev = nbase - 1;
      x[k] = (double)lev / (double)(p - 1);
      dir[k] = 1.0;
      if (hs_rng_uniform(&g) < 0.5) { /* this factor starts high and moves down */
        x[k] += delta;
        dir[k] = -1.0;
      }
      order[k] = k;
    }
    for (int k = nk - 1; k > 0; --k) {
      int m = (int)(hs_rng_uniform(&g) * (k + 1));
      if (m > k) m = k;
      int s = order[k];
      order[k] = order[m];
      order[m] = s;
    }
    memcpy(pt, x, sizeof(double) * (size_t)nk);
    for (int j = 0; j < nk; ++j) {
      const int k = order[j];
      x[k] += dir[k] * delta;
      if (x[k] > 1.0) x[k] = 1.0; /* rounding */
      if (x[k] < 0.0) x[k] = 0.0;
      memcpy(pt + (j + 1) * nk, x, sizeof(double) * (size_t)nk);
    }
  }
}
