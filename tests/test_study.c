/* Study files and designs (include/hscara/study.h), against their definitions:
 *   - a factorial grid is the Cartesian product (last key fastest), zip pairs the lists,
 *     linspace / logspace hit their end points and are equally spaced (in log);
 *   - Monte Carlo: the count asked for, the same cases for the same seed and other cases
 *     for another, every value inside its support; Latin hypercube: each key's samples
 *     fall one per stratum [j/n, (j+1)/n); the sample moments of a large normal and the
 *     median of a lognormal match their parameters, and the normal quantile matches
 *     tabulated values (Abramowitz & Stegun, table 26.5);
 *   - Morris: consecutive points of a trajectory differ in exactly one key, by
 *     Delta = p / (2 (p - 1)), every key moving once per trajectory, every point on the
 *     p-level grid;
 *   - derived keys: both actuators scaled geometrically (dead volume ~ D_M, inertia ~
 *     D_M^(5/3)); an entry of a pair sets only that entry;
 *   - bad study files: each error names file:line:col, the key, and (values) the unit
 *     and the range. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/hscara.h"
#include "hscara/study.h"
#include "../src/study/internal.h"
#include "testutil.h"

static hs_study g_s;

static int read_text(const char *text, hs_error *err) {
  hs_study_free(&g_s);
  return hs_study_read_string(text, "t.yaml", NULL, &g_s, err);
}

static void read_ok(const char *text) {
  hs_error err = {0};
  int rc = read_text(text, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
}

static void expect_error(const char *text, const char *const *fragments) {
  hs_error err = {0};
  int rc = read_text(text, &err);
  if (rc == HS_OK) print_error("no error for:\n%s\n", text);
  assert_true(rc != HS_OK);
  for (const char *const *f = fragments; *f; ++f) {
    if (!strstr(err.msg, *f)) print_error("message '%s' lacks '%s'\n", err.msg, *f);
    assert_non_null(strstr(err.msg, *f));
  }
}

static double val(long i, int k) { return g_s.cases[i * g_s.nkeys + k]; }

static void test_factorial_grid(void **state) {
  (void)state;
  read_ok("scenario: rig-p2\n"
          "grid:\n"
          "  keys:\n"
          "    control.joint1.kp: [1, 2, 3]\n"
          "    control.joint1.td_s: {linspace: [0, 0.01, 3]}\n"
          "    plant.fluid.bulk_modulus_Pa: {logspace: [1e8, 1e10, 3]}\n");
  assert_int_equal(g_s.kind, HS_STUDY_GRID);
  assert_int_equal(g_s.ncases, 27);
  const double kp[3] = {1, 2, 3}, td[3] = {0, 0.005, 0.01}, beta[3] = {1e8, 1e9, 1e10};
  for (long i = 0; i < 27; ++i) {
    assert_true(val(i, 0) == kp[i / 9]);
    assert_rel(val(i, 1), td[(i / 3) % 3], 1e-15, 1e-15);
    assert_rel(val(i, 2), beta[i % 3], 1e-14, 0);
  }
  /* the end points exactly */
  assert_true(val(0, 2) == 1e8 && val(2, 2) == 1e10 && val(2, 1) == 0.0 && val(8, 1) == 0.01);
  hs_experiment_params p;
  hs_error err = {0};
  assert_int_equal(hs_study_case_params(&g_s, 14, &p, &err), HS_OK);
  assert_true(p.control.joint[0].kp == 2.0);
  assert_rel(p.control.joint[0].td, 0.005, 1e-15, 0);
  assert_rel(p.plant.fluid.bulk_modulus, 1e10, 1e-14, 0); /* case 14 = (1, 1, 2) */
}

static void test_zip_grid_and_names(void **state) {
  (void)state;
  read_ok("scenario: line-conventional\n"
          "grid:\n"
          "  mode: zip\n"
          "  keys:\n"
          "    control.mode: [conventional, compensated]\n"
          "    control.joint1.kp: [10, 20]\n");
  assert_int_equal(g_s.ncases, 2);
  hs_experiment_params p;
  hs_error err = {0};
  assert_int_equal(hs_study_case_params(&g_s, 1, &p, &err), HS_OK);
  assert_int_equal(p.control.mode, HS_SETPOINT_COMPENSATED);
  assert_true(p.control.joint[0].kp == 20.0);
  char buf[64];
  hs_study_value_text(&g_s, 0, 0, buf, sizeof buf);
  assert_string_equal(buf, "conventional");
}

static void test_monte_carlo_seed_and_support(void **state) {
  (void)state;
  const char *fmt = "scenario: rig-p2\n"
                    "monte_carlo:\n"
                    "  count: 300\n"
                    "  seed: %d\n"
                    "  keys:\n"
                    "    plant.fluid.bulk_modulus_Pa: {dist: uniform, min: 0.8e9, max: 1.4e9}\n"
                    "    plant.arm.payload_mass_kg: {dist: normal, mean: 5, sd: 2, min: 3, max: 6}\n"
                    "    plant.actuator1.leak_laminar_m3_s_Pa: {dist: lognormal, median: 1e-11, "
                    "sigma: 0.7}\n";
  char text[1024];
  snprintf(text, sizeof text, fmt, 11);
  read_ok(text);
  assert_int_equal(g_s.ncases, 300);
  double *first = malloc(sizeof(double) * 900);
  memcpy(first, g_s.cases, sizeof(double) * 900);
  for (long i = 0; i < 300; ++i) {
    assert_true(val(i, 0) >= 0.8e9 && val(i, 0) <= 1.4e9);
    assert_true(val(i, 1) >= 3.0 && val(i, 1) <= 6.0);
    assert_true(val(i, 2) > 0.0);
  }
  read_ok(text);
  assert_memory_equal(first, g_s.cases, sizeof(double) * 900);
  snprintf(text, sizeof text, fmt, 12);
  read_ok(text);
  assert_true(memcmp(first, g_s.cases, sizeof(double) * 900) != 0);
  free(first);
}

static void test_latin_hypercube_strata(void **state) {
  (void)state;
  read_ok("scenario: rig-p2\n"
          "monte_carlo:\n"
          "  count: 50\n"
          "  sampling: lhs\n"
          "  seed: 3\n"
          "  keys:\n"
          "    plant.fluid.bulk_modulus_Pa: {dist: uniform, min: 1e9, max: 2e9}\n"
          "    plant.supply_pressure_Pa: {dist: uniform, min: 10e6, max: 20e6}\n");
  const double lo[2] = {1e9, 10e6}, hi[2] = {2e9, 20e6};
  for (int k = 0; k < 2; ++k) {
    int seen[50] = {0};
    for (long i = 0; i < 50; ++i) {
      int j = (int)floor((val(i, k) - lo[k]) / (hi[k] - lo[k]) * 50.0);
      assert_true(j >= 0 && j < 50);
      ++seen[j];
    }
    for (int j = 0; j < 50; ++j) assert_int_equal(seen[j], 1);
  }
}

/* An untruncated normal key of mean a and standard deviation b. */
static hs_study_key normal_key(double a, double b) {
  hs_study_key k;
  memset(&k, 0, sizeof k);
  k.dist = HS_DIST_NORMAL;
  k.a = a;
  k.b = b;
  k.lo = -INFINITY;
  k.hi = INFINITY;
  return k;
}

static void test_distribution_moments(void **state) {
  (void)state;
  /* normal quantiles, A&S table 26.5 */
  hs_study_key k = normal_key(0.0, 1.0);
  assert_rel(hs_design_quantile(&k, 0.975), 1.959963984540054, 1e-12, 0);
  assert_rel(hs_design_quantile(&k, 0.9995), 3.290526731491926, 1e-11, 0);
  assert_rel(hs_design_quantile(&k, 1e-6), -4.753424308822899, 1e-10, 0);
  assert_true(hs_design_quantile(&k, 0.5) == 0.0 || fabs(hs_design_quantile(&k, 0.5)) < 1e-15);
  /* sample moments of LHS samples (n = 4000: the strata make them exact to ~1e-3) */
  enum { N = 4000 };
  double *u = malloc(sizeof(double) * N);
  hs_design_unit(N, 1, 1, 99, u);
  k.a = 5.0;
  k.b = 2.0;
  double m = 0.0, s2 = 0.0;
  for (int i = 0; i < N; ++i) m += hs_design_quantile(&k, u[i]);
  m /= N;
  for (int i = 0; i < N; ++i) s2 += pow(hs_design_quantile(&k, u[i]) - m, 2);
  assert_rel(m, 5.0, 2e-3, 0);
  assert_rel(sqrt(s2 / (N - 1)), 2.0, 5e-3, 0);
  /* lognormal: half the samples below the median; mean exp(mu + sigma^2 / 2) */
  k.dist = HS_DIST_LOGNORMAL;
  k.a = 3e-11;
  k.b = 0.5;
  int below = 0;
  double mean = 0.0;
  for (int i = 0; i < N; ++i) {
    double v = hs_design_quantile(&k, u[i]);
    below += v < 3e-11;
    mean += v / N;
  }
  assert_int_equal(below, N / 2);
  assert_rel(mean, 3e-11 * exp(0.125), 5e-3, 0);
  /* truncation: the quantile of a truncated normal stays inside */
  k.dist = HS_DIST_NORMAL;
  k.lo = 4.0;
  k.hi = 4.5;
  for (int i = 0; i < N; i += 37) {
    double v = hs_design_quantile(&k, u[i]);
    assert_true(v >= 4.0 && v <= 4.5);
  }
  free(u);
}

static void test_morris_trajectories(void **state) {
  (void)state;
  enum { R = 20, K = 3, P = 4 };
  double pts[R * (K + 1) * K];
  hs_design_morris(R, K, P, 5, pts);
  const double delta = P / (2.0 * (P - 1));
  for (int t = 0; t < R; ++t) {
    int moved[K] = {0};
    for (int j = 0; j <= K; ++j)
      for (int k = 0; k < K; ++k) {
        double v = pts[(t * (K + 1) + j) * K + k] * (P - 1);
        assert_true(fabs(v - round(v)) < 1e-12 && v > -1e-12 && v < P - 1 + 1e-12);
      }
    for (int j = 1; j <= K; ++j) {
      int changed = 0, which = -1;
      for (int k = 0; k < K; ++k) {
        double d = pts[(t * (K + 1) + j) * K + k] - pts[(t * (K + 1) + j - 1) * K + k];
        if (d != 0.0) {
          ++changed;
          which = k;
          assert_rel(fabs(d), delta, 1e-12, 0);
        }
      }
      assert_int_equal(changed, 1);
      ++moved[which];
    }
    for (int k = 0; k < K; ++k) assert_int_equal(moved[k], 1);
  }
  read_ok("scenario: rig-p2\n"
          "morris:\n"
          "  trajectories: 6\n"
          "  levels: 4\n"
          "  keys:\n"
          "    plant.fluid.bulk_modulus_Pa: {min: 1e9, max: 2e9}\n"
          "    plant.supply_pressure_Pa: {min: 1e7, max: 2e7}\n");
  assert_int_equal(g_s.ncases, 6 * 3);
}

static void test_derived_and_pair_keys(void **state) {
  (void)state;
  read_ok("scenario: arm-step\n"
          "grid:\n"
          "  keys:\n"
          "    actuators.displacement_m3_rad: [8e-5]\n"
          "    traj.line.end_m[1]: [0.25]\n");
  hs_experiment_params base, p;
  assert_int_equal(hs_experiment_preset("arm-step", &base), HS_OK);
  hs_error err = {0};
  assert_int_equal(hs_study_case_params(&g_s, 0, &p, &err), HS_OK);
  const double s = 8e-5 / base.plant.actuator[0].displacement;
  for (int i = 0; i < 2; ++i) {
    assert_true(p.plant.actuator[i].displacement == 8e-5);
    assert_rel(p.plant.actuator[i].dead_volume, base.plant.actuator[i].dead_volume * s, 1e-14, 0);
    assert_rel(p.plant.arm.rotor_inertia[i], base.plant.arm.rotor_inertia[i] * pow(s, 5.0 / 3.0),
               1e-13, 0);
  }
  assert_true(p.traj.line.end[1] == 0.25);
  assert_true(p.traj.line.end[0] == base.traj.line.end[0]);
}

static void test_bad_study_files(void **state) {
  (void)state;
  static const struct {
    const char *text;
    const char *frag[5];
  } bad[] = {
      {"scenario: rig-p2\ngrid:\n  keys:\n    control.joint1.kpp: [1]\n",
       {"t.yaml:4:5", "unknown key 'control.joint1.kpp'", "did you mean 'control.joint1.kp'", NULL}},
      {"scenario: rig-p2\ngrid:\n  keys:\n    control.joint1.kp: [1, -3]\n",
       {"t.yaml:4:28", "control.joint1.kp = '-3'", "out of range", "V/rad"}},
      {"scenario: rig-p2\ngrid:\n  keys:\n    plant.supply_pressure_Pa: {linspace: [1e6, 2e8, 3]}\n",
       {"t.yaml:4", "plant.supply_pressure_Pa", "(0, 1e+08) Pa", NULL}},
      {"scenario: rig-p2\ngrdi:\n  keys: {}\n", {"t.yaml:2:1", "unknown key 'grdi'", "'grid'", NULL}},
      {"scenario: rig-p2\ngrid:\n  mode: zip\n  keys:\n    control.joint1.kp: [1, 2]\n"
       "    control.joint2.kp: [1, 2, 3]\n",
       {"t.yaml:6:5", "zip", "control.joint2.kp has 3 values", NULL}},
      {"scenario: rig-p2\nmetrics: [max_twsit]\ngrid:\n  keys:\n    control.joint1.kp: [1]\n",
       {"t.yaml:2:11", "unknown metric 'max_twsit'", "max_twist", NULL}},
      {"scenario: rig-p2\nmonte_carlo:\n  count: 5\n  keys:\n    plant.fluid.bulk_modulus_Pa: "
       "{dist: gauss, mean: 1, sd: 1}\n",
       {"t.yaml:5", "dist = 'gauss'", "uniform, normal or lognormal", NULL}},
      {"scenario: rig-p2\nmonte_carlo:\n  count: 5\n  keys:\n    plant.fluid.bulk_modulus_Pa: "
       "{dist: normal, mean: 1e9, sd: 5e9}\n",
       {"case ", "plant.fluid.bulk_modulus_Pa", "out of range", NULL}},
      {"scenario: rig-p9\ngrid:\n  keys:\n    control.joint1.kp: [1]\n",
       {"t.yaml:1:11", "unknown scenario 'rig-p9'", NULL}},
      {"scenario: rig-p2\ngrid:\n  keys:\n    control.joint1.kp: [1\n", {"t.yaml:", "YAML", NULL}},
      {"scenario: rig-p2\nset:\n  solver.durration_s: 1\ngrid:\n  keys:\n    control.joint1.kp: [1]\n",
       {"t.yaml:3:3", "solver.duration_s", NULL}},
      {"scenario: rig-p2\noptimize:\n  variables:\n    control.joint1.kp: {min: 1, max: 10}\n"
       "  objective:\n    minimize: measured_rms\n",
       {"measured_rms needs optimize.measured", NULL}},
      {"scenario: rig-p2\noptimize:\n  algorithm: bobyqua\n  variables:\n    control.joint1.kp: "
       "{min: 1, max: 10}\n  objective:\n    minimize: t_reach\n",
       {"t.yaml:3:14", "bobyqua", "did you mean 'bobyqa'", NULL}},
      {"format: 2\nscenario: rig-p2\ngrid:\n  keys:\n    control.joint1.kp: [1]\n",
       {"t.yaml:1:9", "format 2", NULL}},
  };
  for (size_t i = 0; i < sizeof bad / sizeof bad[0]; ++i) expect_error(bad[i].text, bad[i].frag);
}

/* hscara issue 21 item 6: a factorial of 4 keys x 65,536 values is 2^64 cases, which
 * overflowed the signed count: exit 0 with '0 of 0 cases'. Counted with overflow checks
 * and refused above the documented limit (10^7), naming the product. */
static void test_grid_count_overflow(void **state) {
  (void)state;
  const int nv[4] = {65536, 65536, 65536, 65536};
  const double *vals[4] = {NULL, NULL, NULL, NULL};
  assert_int_equal(hs_design_grid(nv, vals, 4, 0, NULL), -2);
  const int nv3[3] = {65536, 65536, 65536}; /* 2^48 fits a long: counted exactly */
  assert_true(hs_design_grid(nv3, vals, 3, 0, NULL) == 281474976710656L);
  const int over[2] = {2147483647, 2147483647};
  assert_true(hs_design_grid(over, vals, 2, 0, NULL) == 4611686014132420609L);
  const int over3[3] = {2147483647, 2147483647, 3};
  assert_int_equal(hs_design_grid(over3, vals, 3, 0, NULL), -2);
  static const char *const frag[] = {"t.yaml:4:5", "65536 x 65536 x 65536 x 65536 values",
                                     "1.845e+19 cases", "more than the 10000000", NULL};
  expect_error("scenario: rig-p2\ngrid:\n  keys:\n"
               "    control.joint1.kp: {linspace: [3, 12, 65536]}\n"
               "    control.joint1.td_s: {linspace: [0, 0.02, 65536]}\n"
               "    control.joint2.kp: {linspace: [3, 12, 65536]}\n"
               "    control.joint2.td_s: {linspace: [0, 0.02, 65536]}\n", frag);
  /* just above the limit, exactly counted */
  static const char *const frag2[] = {"4000 x 2501 values = 10004000 cases", NULL};
  expect_error("scenario: rig-p2\ngrid:\n  keys:\n"
               "    control.joint1.kp: {linspace: [3, 12, 4000]}\n"
               "    control.joint1.td_s: {linspace: [0, 0.02, 2501]}\n", frag2);
  /* Morris: trajectories x (keys + 1) points */
  static const char *const frag3[] = {"5000000 trajectories x 3 points = 15000000 cases", NULL};
  expect_error("scenario: rig-p2\nmorris:\n  trajectories: 5000000\n  keys:\n"
               "    control.joint1.kp: {min: 1, max: 10}\n"
               "    control.joint2.kp: {min: 1, max: 10}\n", frag3);
}

/* hscara issue 21 item 14: a Monte Carlo study of 10^6 cases took 21 s to read, one
 * check of every key's value on the base scenario per case. A key's valid values are an
 * interval, so its extreme values are checked once: a bounded count of checks whatever
 * the count. And a bad case is still named, the first in case order. */
static void test_sampled_checks_per_key(void **state) {
  (void)state;
  long before = hs_study_value_checks();
  read_ok("scenario: rig-p2\nmonte_carlo:\n  count: 1000000\n  keys:\n"
          "    control.joint1.kp: {dist: uniform, min: 3, max: 12}\n"
          "    plant.fluid.bulk_modulus_Pa: {dist: normal, mean: 1e9, sd: 1e8, min: 5e8}\n");
  long checks = hs_study_value_checks() - before;
  print_message("10^6-case Monte Carlo of 2 keys: %ld value checks\n", checks);
  assert_int_equal(g_s.ncases, 1000000);
  /* the support's bounds as read (3), then each key's extremes (2 x 2) */
  assert_true(checks <= 8);
  /* a normal without truncation on a key that must be > 0: the first negative case, as
   * the design itself gives it (independent of the check's order) */
  const char *bad = "scenario: rig-p2\nmonte_carlo:\n  count: 400\n  seed: 5\n  keys:\n"
                    "    control.joint1.kp: {dist: uniform, min: 3, max: 12}\n"
                    "    plant.fluid.bulk_modulus_Pa: {dist: normal, mean: 1e9, sd: 5e8}\n";
  const hs_study_key k = normal_key(1e9, 5e8);
  double *u = malloc(sizeof(double) * 800);
  assert_non_null(u);
  hs_design_unit(400, 2, 0, 5, u);
  long first = -1;
  for (long i = 0; i < 400 && first < 0; ++i)
    if (!(hs_design_quantile(&k, u[2 * i + 1]) > 0.0)) first = i;
  free(u);
  assert_true(first > 0); /* some cases are good before it: the order matters */
  char want[64];
  snprintf(want, sizeof want, "t.yaml:7:5: case %ld: plant.fluid.bulk_modulus_Pa", first);
  const char *const frag[] = {want, "out of range", NULL};
  expect_error(bad, frag);
}

static int teardown(void **state) {
  (void)state;
  hs_study_free(&g_s);
  return 0;
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test_teardown(test_factorial_grid, teardown),
      cmocka_unit_test_teardown(test_zip_grid_and_names, teardown),
      cmocka_unit_test_teardown(test_monte_carlo_seed_and_support, teardown),
      cmocka_unit_test_teardown(test_latin_hypercube_strata, teardown),
      cmocka_unit_test_teardown(test_distribution_moments, teardown),
      cmocka_unit_test_teardown(test_morris_trajectories, teardown),
      cmocka_unit_test_teardown(test_derived_and_pair_keys, teardown),
      cmocka_unit_test_teardown(test_bad_study_files, teardown),
      cmocka_unit_test_teardown(test_grid_count_overflow, teardown),
      cmocka_unit_test_teardown(test_sampled_checks_per_key, teardown),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
