/* The default integrator of the built-in scenarios (issue 22 item 3): every built-in
 * scenario defaults to auto, which steps with AB3 (one derivative call a step) where the
 * plant's modes allow it and with Heun (two) where they do not, or during the rest of a
 * run whose modes outgrow AB3's region; both stay within 1e-4 mm of RK4 over the whole
 * end-effector path (every record row) on every built-in scenario, so the default is
 * accurate enough whichever it takes. A scenario where one did not would default to RK4.
 * The truth is RK4 at the same step and controller samples (order 4: within 1e-7 mm of
 * the converged solution at 10 us, docs/solvers.md), run here next to the default. */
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
  hs_sim_method method; /* the method the run stepped with (auto resolved) */
} path;

static path run_path(const hs_experiment_params *p) {
  hs_experiment *e = hs_test_run_experiment(p);
  const hs_record *r = hs_experiment_record(e);
  hs_summary sm;
  hs_experiment_summary(e, &sm);
  path o = {r->nrow, malloc(sizeof(double) * 2u * (size_t)r->nrow),
            malloc(sizeof(double) * (size_t)r->nrow), sm.method};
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

/* p's run with method m (p keeps m) */
static path run_with(hs_experiment_params *p, hs_sim_method m) {
  p->solver.method = m;
  return run_path(p);
}

static int same_path(const path *a, const path *b) {
  return a->n == b->n && memcmp(a->xy, b->xy, sizeof(double) * 2u * (size_t)a->n) == 0;
}

static void free_path(path *o) {
  free(o->xy);
  free(o->t);
}

static void test_builtin_default_is_auto_within_1e4_mm(void **state) {
  (void)state;
  int n_ab3 = 0, n_heun = 0;
  double d_max = 0.0, d3_max = 0.0;
  for (const char *const *name = hs_experiment_preset_names(); *name; ++name) {
    hs_experiment_params p;
    assert_int_equal(hs_experiment_preset(*name, &p), HS_OK);
    /* every built-in scenario is sampled: the choice applies to all */
    assert_int_equal(p.control.evaluation, HS_EVAL_SAMPLED);
    assert_int_equal(p.solver.method, HS_METHOD_AUTO);
    path def = run_path(&p), ref = run_with(&p, HS_METHOD_RK4);
    path heun = run_with(&p, HS_METHOD_HEUN), ab3 = run_with(&p, HS_METHOD_AB3);
    const double d = path_difference(&ref, &heun), d3 = path_difference(&ref, &ab3);
    print_message("%-20s vs RK4 at %g s: max EE path difference Heun %.3g mm, AB3 %.3g mm; "
                  "auto took %s\n",
                  *name, p.solver.dt, 1e3 * d, 1e3 * d3,
                  def.method == HS_METHOD_AB3 ? "ab3" : def.method == HS_METHOD_HEUN ? "heun" : "?");
    /* auto is the method it says it took, bit for bit */
    if (def.method == HS_METHOD_AB3) {
      assert_true(same_path(&def, &ab3));
      ++n_ab3;
    } else {
      assert_int_equal(def.method, HS_METHOD_HEUN);
      assert_true(same_path(&def, &heun));
      ++n_heun;
    }
    /* both methods auto may take are accurate enough here */
    assert_true(d <= PATH_TOL);
    assert_true(d3 <= PATH_TOL);
    if (d > d_max) d_max = d;
    if (d3 > d3_max) d3_max = d3;
    free_path(&def);
    free_path(&ref);
    free_path(&heun);
    free_path(&ab3);
  }
  assert_true(n_ab3 + n_heun > 10);
  print_message("largest over the scenarios vs RK4: Heun %.3g mm, AB3 %.3g mm; auto took AB3 "
                "in %d, Heun in %d\n", 1e3 * d_max, 1e3 * d3_max, n_ab3, n_heun);
  /* the built-in default (run and params without a scenario) is the line's */
  hs_experiment_params d;
  hs_experiment_params_default(&d);
  assert_int_equal(d.solver.method, HS_METHOD_AUTO);
}

/* auto takes Heun where AB3's region does not hold the plant's modes at the start: a
 * joint with 30 N m of Coulomb friction smoothed over 0.001 rad/s is a damper of 3e4 N m
 * s/rad at rest, beyond AB3's 6/11 at 10 us on rig-p2's load but within Heun's 2 (the
 * start's check names the friction and refuses AB3 asked for); the run is then Heun's bit
 * for bit. Under continuous control it takes Heun too (AB3 steps sampled control only). */
static void test_auto_takes_heun_beyond_ab3(void **state) {
  (void)state;
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("rig-p2", &p), HS_OK);
  p.solver.duration = 0.05;
  p.plant.actuator[0].coulomb = 30.0;
  p.plant.actuator[0].friction_reg_speed = 0.001;
  path def = run_path(&p);
  assert_int_equal(def.method, HS_METHOD_HEUN);
  path heun = run_with(&p, HS_METHOD_HEUN);
  assert_true(same_path(&def, &heun));
  free_path(&def);
  free_path(&heun);
  p.solver.method = HS_METHOD_AUTO;
  p.plant.actuator[0].coulomb = 0.0;
  /* a mode that outgrows AB3's region during the run: the joint overshoots into an end
   * stop whose damper (4e4 N m s/rad on about 0.4 kg m^2, h|lambda| about 1 at 10 us) AB3
   * cannot step and Heun can. AB3 asked for stops there with that message; auto goes on
   * with Heun. Stable is not accurate at h|lambda| = 1 (Heun's factor 1/2 a step against
   * e^-1): Heun alone is about 0.017 mm from RK4's path there, and auto, whose AB3 took
   * the step into the stop, within three times Heun's own difference */
  p.solver.duration = 0.2;
  p.control.joint[0].kp = 30.0;
  p.plant.actuator[0].angle_max = 19.0 * HS_DEG;
  p.plant.actuator[0].stop_damping = 4e4;
  path stop = run_path(&p);
  assert_int_equal(stop.method, HS_METHOD_HEUN);
  p.solver.method = HS_METHOD_AB3;
  hs_experiment *e = NULL;
  hs_error err = {0};
  assert_int_equal(hs_experiment_create(&p, &e, &err), HS_OK);
  assert_int_not_equal(hs_experiment_run(e, &err), HS_OK);
  assert_non_null(strstr(err.msg, "too long for AB3"));
  assert_non_null(strstr(err.msg, "end stop"));
  hs_experiment_free(&e);
  path stop_rk4 = run_with(&p, HS_METHOD_RK4), stop_heun = run_with(&p, HS_METHOD_HEUN);
  const double ds = path_difference(&stop_rk4, &stop), dh = path_difference(&stop_rk4, &stop_heun);
  print_message("rig-p2 into a damped end stop, vs RK4: auto (AB3, then Heun) %.3g mm, Heun "
                "%.3g mm\n", 1e3 * ds, 1e3 * dh);
  assert_true(dh > 0.0 && ds <= 3.0 * dh);
  free_path(&stop);
  free_path(&stop_rk4);
  free_path(&stop_heun);
  p.solver.method = HS_METHOD_AUTO;
  p.solver.duration = 0.05;
  p.control.evaluation = HS_EVAL_CONTINUOUS;
  path cont = run_path(&p);
  assert_int_equal(cont.method, HS_METHOD_HEUN);
  free_path(&cont);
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
      cmocka_unit_test(test_builtin_default_is_auto_within_1e4_mm),
      cmocka_unit_test(test_auto_takes_heun_beyond_ab3),
      cmocka_unit_test(test_rk4_a_key_away),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
