/* The robustness study's statistics (include/hscara/results.h) on results built in
 * memory, against closed forms:
 *   - y = 3 x1 + x2 + 0 x3, x_i independent uniform on [0, 1]: the first-order indices
 *     are S_i = a_i^2 / sum a_j^2 = 0.9, 0.1, 0; the correlation ratio eta^2 estimates
 *     them, SRC_i = sqrt(S_i) exactly (R^2 = 1), and every measure ranks x1, x2, x3;
 *   - y = (x1 - 1/2)^2 + 0.1 x2: x1 dominates (Var((x1 - 1/2)^2) = 1/80 - 1/144 = 1/180
 *     against 0.01/12: S_1 = 0.870, S_2 = 0.130), yet neither the SRC nor Spearman's rho
 *     see it (both ~0 by symmetry); eta^2 ranks it first;
 *   - y = exp(5 x1): monotone, so Spearman's rho is 1 exactly;
 *   - percentiles (type 7: 1 + q (n - 1) of 1..100), the worst case, failed and
 *     missing values left out, an infinite value (a tolerance never reached) the
 *     largest. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/results.h"
#include "hscara/sweep.h"
#include "testutil.h"

#define NK 3

/* A Monte Carlo "database" of n rows with NK uniform keys and one metric f(x). */
static void make(hs_results *r, long n, double (*f)(const double *x), uint64_t seed) {
  memset(r, 0, sizeof *r);
  snprintf(r->kind, sizeof r->kind, "monte_carlo");
  snprintf(r->name, sizeof r->name, "synthetic");
  r->nkeys = NK;
  r->nmetrics = 1;
  r->nrows = n;
  for (int k = 0; k < NK; ++k) {
    snprintf(r->key[k].name, sizeof r->key[k].name, "x%d", k + 1);
    r->key[k].numeric = 1;
    r->key[k].min = 0.0;
    r->key[k].max = 1.0;
  }
  snprintf(r->metric[0].name, sizeof r->metric[0].name, "y");
  r->id = calloc((size_t)n, sizeof(long));
  r->status = calloc((size_t)n, sizeof(int));
  r->x = calloc((size_t)(n * NK), sizeof(double));
  r->m = calloc((size_t)n, sizeof(double));
  assert_non_null(r->m);
  uint64_t st = seed;
  for (long i = 0; i < n; ++i) {
    r->id[i] = i;
    r->status[i] = HS_CASE_OK;
    for (int k = 0; k < NK; ++k) r->x[i * NK + k] = hs_test_uniform(&st, 0.0, 1.0);
    r->m[i] = f(r->x + i * NK);
  }
}

static void unmake(hs_results *r) {
  free(r->id);
  free(r->status);
  free(r->x);
  free(r->m);
}

static double linear(const double *x) { return 3.0 * x[0] + x[1]; }
static double bowl(const double *x) { return (x[0] - 0.5) * (x[0] - 0.5) + 0.1 * x[1]; }
static double expo(const double *x) { return exp(5.0 * x[0]); }

static void test_linear_ranking(void **state) {
  (void)state;
  hs_results r;
  make(&r, 4000, linear, 11);
  static hs_sensitivity s;
  hs_error err = {0};
  assert_int_equal(hs_sensitivity_compute(&r, &s, &err), HS_OK);
  assert_rel(s.r2[0], 1.0, 1e-9, 0);
  const double S[NK] = {0.9, 0.1, 0.0};
  for (int k = 0; k < NK; ++k) {
    /* sampling error of eta^2 with 63 bins of 63: ~0.01 */
    assert_true(fabs(s.eta2[0][k] - S[k]) < 0.03);
    /* the SRC of an exact linear model: a_i sd(x_i) / sd(y) of the sample */
    assert_true(fabs(s.value[0][k] - sqrt(S[k])) < 0.03);
  }
  assert_true(s.rho[0][0] > s.rho[0][1] && s.rho[0][1] > fabs(s.rho[0][2]));
  int order[NK];
  hs_sensitivity_rank_eta2(&s, 0, order);
  assert_int_equal(order[0], 0);
  assert_int_equal(order[1], 1);
  assert_int_equal(order[2], 2);
  hs_sensitivity_rank(&s, 0, order);
  assert_int_equal(order[0], 0);
  assert_int_equal(order[1], 1);
  unmake(&r);
}

static void test_non_monotone_key(void **state) {
  (void)state;
  hs_results r;
  make(&r, 4000, bowl, 5);
  static hs_sensitivity s;
  hs_error err = {0};
  assert_int_equal(hs_sensitivity_compute(&r, &s, &err), HS_OK);
  const double v1 = 1.0 / 80.0 - 1.0 / 144.0, v2 = 0.01 / 12.0;
  assert_true(fabs(s.eta2[0][0] - v1 / (v1 + v2)) < 0.03);
  assert_true(fabs(s.eta2[0][1] - v2 / (v1 + v2)) < 0.03);
  assert_true(fabs(s.rho[0][0]) < 0.1);   /* blind to it */
  assert_true(fabs(s.value[0][0]) < 0.1); /* so is the SRC */
  int order[NK];
  hs_sensitivity_rank_eta2(&s, 0, order);
  assert_int_equal(order[0], 0);
  hs_sensitivity_rank(&s, 0, order);
  assert_int_equal(order[0], 1); /* the linear ranking gets it wrong: why eta^2 is shown */
  unmake(&r);
}

static void test_spearman_of_a_monotone_metric(void **state) {
  (void)state;
  hs_results r;
  make(&r, 64, expo, 3);
  static hs_sensitivity s;
  hs_error err = {0};
  assert_int_equal(hs_sensitivity_compute(&r, &s, &err), HS_OK);
  assert_rel(s.rho[0][0], 1.0, 1e-12, 0);
  assert_true(s.value[0][0] < 0.99); /* not linear */
  unmake(&r);
}

static double zero(const double *x) { (void)x; return 0.0; }

static void test_distribution(void **state) {
  (void)state;
  hs_results r;
  make(&r, 103, zero, 1);
  /* 1..100 in a shuffled order, then a failed case, a missing value */
  for (long i = 0; i < 100; ++i) r.m[i] = (double)((i * 37) % 100 + 1);
  r.status[100] = HS_CASE_FAILED;
  r.m[100] = 1e9;
  r.m[101] = NAN;
  r.m[102] = 50.5;
  hs_metric_distribution d;
  assert_int_equal(hs_results_distribution(&r, 0, &d), HS_OK);
  assert_int_equal(d.n, 101);
  /* sorted: 1..50, 50.5, 51..100 (101 values, type 7: index q * 100) */
  assert_rel(d.p50, 50.5, 1e-12, 0);
  assert_rel(d.p5, 5.0 + 1.0, 1e-12, 0);  /* index 5: the sixth value, 6 */
  assert_rel(d.p95, 95.0, 1e-12, 0);      /* index 95: 1..50, 50.5, 51..: the 96th is 95 */
  assert_rel(d.max, 100.0, 1e-12, 0);
  assert_rel(d.min, 1.0, 1e-12, 0);
  assert_rel(r.m[d.worst_row], 100.0, 0, 0);
  assert_rel(d.mean, (5050.0 + 50.5) / 101.0, 1e-12, 0);
  r.m[7] = INFINITY;
  assert_int_equal(hs_results_distribution(&r, 0, &d), HS_OK);
  assert_true(isinf(d.max));
  assert_int_equal(d.worst_row, 7);
  unmake(&r);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_linear_ranking),
      cmocka_unit_test(test_non_monotone_key),
      cmocka_unit_test(test_spearman_of_a_monotone_metric),
      cmocka_unit_test(test_distribution),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
