/* The default integrator of the built-in scenarios (issue 22 item 3): every built-in
 * scenario defaults to Heun's method where Heun stays within 1e-4 mm of RK4 over the
 * whole end-effector path (every record row), and to RK4 where it does not. The truth
 * is RK4 at the same step and controller samples (order 4: within 1e-7 mm of the
 * converged solution at 10 us, docs/solvers.md), run here next to the default, and AB3
 * (one derivative call a step) measured beside Heun. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "hscara/hscara.h"
#include "testutil.h"

#define PATH_TOL 1e-7 /* m: 1e-4 mm */

typedef struct path {
  long n;
  double *xy, *t;
} path;

static path run_path(const hs_experiment_params *p) {
  hs_experiment *e = NULL;
  hs_error err = {0};
  int rc = hs_experiment_create(p, &e, &err);
  if (rc) print_error("create: %s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  rc = hs_experiment_run(e, &err);
  if (rc) print_error("run: %s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  const hs_record *r = hs_experiment_record(e);
  path o = {r->nrow, malloc(sizeof(double) * 2u * (size_t)r->nrow),
            malloc(sizeof(double) * (size_t)r->nrow)};
  assert_non_null(o.xy);
  assert_non_null(o.t);
  for (long k = 0; k < r->nrow; ++k) {
    const double *row = r->data + k * r->ncol;
    o.xy[2 * k] = row[HS_REC_X_EE];
    o.xy[2 * k + 1] = row[HS_REC_Y_EE];
    o.t[k] = row[HS_REC_T];
  }
  hs_experiment_free(&e);
  return o;
}

/* The largest distance between two paths over every record row (m), at the same times. */
static double path_difference(const path *ref, const path *o) {
  assert_int_equal(ref->n, o->n);
  double d = 0.0;
  for (long k = 0; k < ref->n; ++k) {
    assert_true(ref->t[k] == o->t[k]);
    const double dk = hypot(ref->xy[2 * k] - o->xy[2 * k], ref->xy[2 * k + 1] - o->xy[2 * k + 1]);
    if (dk > d) d = dk;
  }
  return d;
}

static void test_builtin_default_is_heun_within_1e4_mm(void **state) {
  (void)state;
  int n_heun = 0, n_rk4 = 0;
  double d3_max = 0.0;
  for (const char *const *name = hs_experiment_preset_names(); *name; ++name) {
    hs_experiment_params p;
    assert_int_equal(hs_experiment_preset(*name, &p), HS_OK);
    /* every built-in scenario is sampled: the choice applies to all */
    assert_int_equal(p.control.evaluation, HS_EVAL_SAMPLED);
    const hs_sim_method chosen = p.solver.method;
    p.solver.method = HS_METHOD_RK4;
    path ref = run_path(&p);
    p.solver.method = HS_METHOD_HEUN;
    path heun = run_path(&p);
    const double d = path_difference(&ref, &heun);
    /* AB3 (one derivative a step) measured beside it: docs/solvers.md's table */
    p.solver.method = HS_METHOD_AB3;
    path ab3 = run_path(&p);
    const double d3 = path_difference(&ref, &ab3);
    print_message("%-20s vs RK4 at %g s: max EE path difference Heun %.3g mm, AB3 %.3g mm; "
                  "default %s\n",
                  *name, p.solver.dt, 1e3 * d, 1e3 * d3, chosen == HS_METHOD_HEUN ? "heun" : "rk4");
    if (d3 > d3_max) d3_max = d3;
    free(ab3.xy);
    free(ab3.t);
    /* the default is Heun exactly where Heun is accurate enough */
    if (d <= PATH_TOL) {
      assert_int_equal(chosen, HS_METHOD_HEUN);
      ++n_heun;
    } else {
      assert_int_equal(chosen, HS_METHOD_RK4);
      ++n_rk4;
    }
    free(ref.xy);
    free(ref.t);
    free(heun.xy);
    free(heun.t);
  }
  assert_true(n_heun + n_rk4 > 10);
  /* AB3 (solver.method: ab3) is within the same 1e-4 mm on every built-in scenario; it is
   * not (yet) their default: docs/solvers.md, "AB3" */
  print_message("AB3 vs RK4, largest over the scenarios: %.3g mm\n", 1e3 * d3_max);
  assert_true(d3_max <= PATH_TOL);
  /* the built-in default (run and params without a scenario) is the line's */
  hs_experiment_params d;
  hs_experiment_params_default(&d);
  assert_int_equal(d.solver.method, HS_METHOD_HEUN);
}

/* RK4 stays a key away: solver.method = rk4 on a scenario file */
static void test_rk4_a_key_away(void **state) {
  (void)state;
  hs_experiment_params p;
  hs_experiment_params_default(&p);
  hs_error err = {0};
  assert_int_equal(hs_param_set(&p, "solver.method=rk4", &err), HS_OK);
  assert_int_equal(p.solver.method, HS_METHOD_RK4);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_builtin_default_is_heun_within_1e4_mm),
      cmocka_unit_test(test_rk4_a_key_away),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
