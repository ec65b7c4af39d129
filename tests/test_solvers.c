/* The integrators and the two evaluations of the controller against each other.
 *   - sampled vs continuous control: a zero-order hold at period h delays the command by
 *     h/2 on average, so the closed loops differ by O(h): the record difference must
 *     shrink about tenfold per decade of h and be small at h = 10 us;
 *   - Dormand-Prince 5(4), CVODE BDF (sparse KLU) and the Rosenbrock-W ROS34PW2 against
 *     RK4 at 10 us (converged, test_cvode.c) under continuous control on rig-p2 and on the
 *     line: within a small multiple of their tolerance, and closer at a tighter one;
 *   - the Rosenbrock-W method's steps follow the tolerance, not the plant's fastest
 *     lightly damped mode (the rig's 730 Hz hydraulic resonance holds DOPRI5 at about
 *     2,000 steps per second): far fewer steps than DOPRI5 at the same accuracy class;
 *     and under sampled control it reproduces RK4's zero-order-hold run;
 *   - Heun's method converges at order 2 under a sampled controller on rig-p2 and the
 *     line, and matches RK4 at 10 us under continuous control;
 *   - the probed Jacobian pattern of the segment column is the lumped model's stencil,
 *     and its colouring is valid (no two columns of a colour share a row). */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/hscara.h"
#include "testutil.h"

typedef struct run_rec {
  long nrow;
  double *data;
  long steps;
} run_rec;

static run_rec run(const hs_experiment_params *p) {
  hs_experiment *e = NULL;
  hs_error err = {0};
  int rc = hs_experiment_create(p, &e, &err);
  if (rc) print_error("create: %s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  rc = hs_experiment_run(e, &err);
  if (rc) print_error("run: %s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  const hs_record *r = hs_experiment_record(e);
  run_rec o = {r->nrow, malloc(sizeof(double) * (size_t)(r->nrow * r->ncol)), 0};
  assert_non_null(o.data);
  memcpy(o.data, r->data, sizeof(double) * (size_t)(r->nrow * r->ncol));
  hs_summary s;
  hs_experiment_summary(e, &s);
  o.steps = s.steps;
  hs_experiment_free(&e);
  return o;
}

/* max over the record of the EE distance (m) and of |twist difference| (rad) */
static void rec_diff(const run_rec *a, const run_rec *b, double *ee, double *tw) {
  assert_int_equal(a->nrow, b->nrow);
  *ee = *tw = 0.0;
  for (long k = 0; k < a->nrow; ++k) {
    const double *ra = a->data + k * HS_REC_NCOL, *rb = b->data + k * HS_REC_NCOL;
    assert_rel(ra[HS_REC_T], rb[HS_REC_T], 1e-12, 1e-12);
    double d = hypot(ra[HS_REC_X_EE] - rb[HS_REC_X_EE], ra[HS_REC_Y_EE] - rb[HS_REC_Y_EE]);
    if (d > *ee) *ee = d;
    double t = fabs(ra[HS_REC_TWIST] - rb[HS_REC_TWIST]);
    if (t > *tw) *tw = t;
  }
}

/* the preset with RK4, these tests' reference (the presets default to Heun) */
static void preset(const char *name, double duration, hs_experiment_params *p) {
  assert_int_equal(hs_experiment_preset(name, p), HS_OK);
  p->solver.method = HS_METHOD_RK4;
  p->solver.duration = duration;
}

/* arm-step: PD with filtered derivative on both joints, a step at t = 0 */
static void test_sampled_converges_to_continuous(void **state) {
  (void)state;
  hs_experiment_params p;
  preset("arm-step", 0.3, &p);
  p.control.evaluation = HS_EVAL_CONTINUOUS;
  run_rec c = run(&p);
  p.control.evaluation = HS_EVAL_SAMPLED;
  const double periods[3] = {1e-3, 1e-4, 1e-5};
  double d[3];
  for (int k = 0; k < 3; ++k) {
    p.control.sample_period = periods[k];
    run_rec s = run(&p);
    double tw;
    rec_diff(&c, &s, &d[k], &tw);
    print_message("arm-step sampled at %g s vs continuous: max EE difference %.3g mm\n",
                  periods[k], 1e3 * d[k]);
    free(s.data);
  }
  /* O(h): each decade at least 5x closer, and at 10 us within 0.05 mm */
  assert_true(d[1] < 0.2 * d[0]);
  assert_true(d[2] < 0.2 * d[1]);
  assert_true(d[2] < 5e-5);
  free(c.data);
}

static void methods_vs_rk4(const char *name, double duration, double tol_ee, double tol_tw) {
  hs_experiment_params p;
  preset(name, duration, &p);
  p.control.evaluation = HS_EVAL_CONTINUOUS;
  run_rec ref = run(&p);
  const hs_sim_method meth[3] = {HS_METHOD_DOPRI5, HS_METHOD_CVODE_BDF, HS_METHOD_ROSW};
  const char *mname[3] = {"DOPRI5", "BDF (KLU)", "Rosenbrock-W"};
  for (int k = 0; k < 3; ++k) {
    double ee[2], tw[2];
    const double rtol[2] = {1e-6, 1e-9};
    for (int j = 0; j < 2; ++j) {
      p.solver.method = meth[k];
      p.solver.rtol = rtol[j];
      run_rec r = run(&p);
      rec_diff(&ref, &r, &ee[j], &tw[j]);
      print_message("%s continuous, %s rtol %g vs RK4 10 us: max EE %.3g mm, twist %.3g rad, "
                    "%ld steps (RK4 %ld)\n",
                    name, mname[k], rtol[j], 1e3 * ee[j], tw[j], r.steps, ref.steps);
      free(r.data);
    }
    assert_true(ee[0] < tol_ee);
    assert_true(tw[0] < tol_tw);
    /* converging on RK4's solution */
    assert_true(ee[1] < 0.2 * ee[0] || ee[1] < 1e-8);
  }
  free(ref.data);
}

/* the rig: one joint, 13 kg, P control; 0.3 s covers the first edge and settling */
static void test_methods_match_rk4_rig(void **state) {
  (void)state;
  methods_vs_rk4("rig-p2", 0.3, 1e-5, 1e-12);
}

/* the line on its modal column: the first 0.15 s (acceleration and the twist) */
static void test_methods_match_rk4_line(void **state) {
  (void)state;
  methods_vs_rk4("line-compensated", 0.15, 1e-5, 1e-5);
}

/* rig-p2's arm with joint 2 moving (the stiff mode of its light joint 2) under continuous
 * control, 0.5 s (two edges of the square wave): the
 * Rosenbrock-W method at rtol 1e-4 within 0.05 mm of RK4 at 10 us, in fewer than a
 * fifth of DOPRI5's steps at the same tolerance (DOPRI5 is held by the resonance; the
 * L-stable method is not); at rtol 1e-6 ten times closer. */
static void test_rosenbrock_steps_follow_accuracy(void **state) {
  (void)state;
  hs_experiment_params p;
  preset("rig-p2", 0.5, &p);
  p.plant.arm.joints = 2; /* with the light joint 2 and its 727 Hz chamber mode */
  p.control.evaluation = HS_EVAL_CONTINUOUS;
  run_rec ref = run(&p);
  p.solver.rtol = 1e-4;
  p.solver.method = HS_METHOD_DOPRI5;
  run_rec dp = run(&p);
  p.solver.method = HS_METHOD_ROSW;
  run_rec rw = run(&p);
  p.solver.rtol = 1e-6;
  run_rec rw6 = run(&p);
  double ee_dp, ee_rw, ee_rw6, tw;
  rec_diff(&ref, &dp, &ee_dp, &tw);
  rec_diff(&ref, &rw, &ee_rw, &tw);
  rec_diff(&ref, &rw6, &ee_rw6, &tw);
  print_message("rig-p2 continuous, rtol 1e-4: DOPRI5 %ld steps %.3g mm, Rosenbrock-W %ld steps "
                "%.3g mm (rtol 1e-6: %ld steps %.3g mm)\n", dp.steps, 1e3 * ee_dp, rw.steps,
                1e3 * ee_rw, rw6.steps, 1e3 * ee_rw6);
  assert_true(ee_rw < 5e-5);
  assert_true(rw.steps * 5 < dp.steps);
  assert_true(ee_rw6 < 0.1 * ee_rw);
  free(ref.data);
  free(dp.data);
  free(rw.data);
  free(rw6.data);
}

/* p, run first with its own method (the reference), then with the Rosenbrock-W method at
 * rtol: the records within ee_max (m) and tw_max (rad), at least min_steps steps (one
 * per sample). */
static void rosenbrock_vs(hs_experiment_params *p, double rtol, double ee_max, double tw_max,
                          long min_steps, const char *what) {
  run_rec ref = run(p);
  p->solver.method = HS_METHOD_ROSW;
  p->solver.rtol = rtol;
  run_rec rw = run(p);
  double ee, tw;
  rec_diff(&ref, &rw, &ee, &tw);
  print_message("%s: Rosenbrock-W rtol %g (%ld steps) vs the reference (%ld steps): max EE "
                "%.3g mm, twist %.3g rad\n", what, rtol, rw.steps, ref.steps, 1e3 * ee, tw);
  assert_true(ee < ee_max);
  assert_true(tw < tw_max);
  assert_true(rw.steps >= min_steps);
  free(ref.data);
  free(rw.data);
}

/* Sampled control at 1 ms (a zero-order hold): the Rosenbrock-W run ends its steps on
 * the samples and holds the same commands as RK4 at 10 us, so the two differ only by
 * integration error. */
static void test_rosenbrock_sampled_matches_rk4(void **state) {
  (void)state;
  hs_experiment_params p;
  preset("arm-step", 0.3, &p);
  p.control.sample_period = 1e-3;
  rosenbrock_vs(&p, 1e-7, 1e-5, 1e-12, 300, "arm-step sampled at 1 ms, reference RK4 10 us");
}

/* Continuous control with a camera at 1 kHz sampled at a 1 ms sample period (its frames
 * are samples: every step ends on one and the next starts afresh, several steps between
 * frames): the Rosenbrock-W method against DOPRI5 at a tight tolerance on the
 * compensated line, 0.15 s. */
static void test_rosenbrock_with_sampled_camera(void **state) {
  (void)state;
  hs_experiment_params p;
  preset("line-compensated", 0.15, &p);
  p.control.evaluation = HS_EVAL_CONTINUOUS;
  p.sense.camera_rate = 1000.0;
  p.control.sample_period = 1e-3;
  p.solver.method = HS_METHOD_DOPRI5;
  p.solver.rtol = 1e-9;
  rosenbrock_vs(&p, 1e-6, 1e-5, 1e-5, 150,
                "line, camera at 1 kHz, continuous, reference DOPRI5 rtol 1e-9");
}

/* Heun's method is of order 2: under a sampled controller held for 20 us, halving the
 * plant step from 20 to 10 to 5 us cuts its error about fourfold each time (the error
 * against RK4 at 2.5 us with the same controller samples, whose own error is ~16^2
 * times smaller still). Checked on rig-p2 (0.2 s: the first edge) and the line (0.1 s:
 * the acceleration and the twist); at the default 10 us within 1e-3 mm (a hundredth of
 * the accuracy goal) and 1e-6 rad of twist. */
static void heun_order(const char *name, double duration) {
  hs_experiment_params p;
  preset(name, duration, &p);
  p.control.sample_period = 2e-5;
  p.solver.output_interval = 1e-4;
  p.solver.dt = 2.5e-6;
  run_rec ref = run(&p);
  const double dts[3] = {2e-5, 1e-5, 5e-6};
  double ee[3], tw[3];
  p.solver.method = HS_METHOD_HEUN;
  for (int k = 0; k < 3; ++k) {
    p.solver.dt = dts[k];
    run_rec r = run(&p);
    rec_diff(&ref, &r, &ee[k], &tw[k]);
    print_message("%s sampled at 20 us, Heun at %g s vs RK4 at 2.5 us: max EE %.3g mm, twist "
                  "%.3g rad\n", name, dts[k], 1e3 * ee[k], tw[k]);
    free(r.data);
  }
  for (int k = 0; k < 2; ++k) {
    const double ratio = ee[k] / ee[k + 1];
    assert_true(ratio > 3.0 && ratio < 5.5);
  }
  assert_true(ee[1] < 1e-6);
  assert_true(tw[1] < 1e-6);
  free(ref.data);
}

static void test_heun_second_order_rig(void **state) {
  (void)state;
  heun_order("rig-p2", 0.2);
}

static void test_heun_second_order_line(void **state) {
  (void)state;
  heun_order("line-compensated", 0.1);
}

/* Under continuous control (the controller inside each of Heun's two stages) Heun at
 * 10 us against RK4 at 10 us on the line: within 1e-3 mm. */
static void test_heun_continuous_matches_rk4(void **state) {
  (void)state;
  hs_experiment_params p;
  preset("line-compensated", 0.15, &p);
  p.control.evaluation = HS_EVAL_CONTINUOUS;
  run_rec ref = run(&p);
  p.solver.method = HS_METHOD_HEUN;
  run_rec h = run(&p);
  double ee, tw;
  rec_diff(&ref, &h, &ee, &tw);
  print_message("line continuous, Heun vs RK4 at 10 us: max EE %.3g mm, twist %.3g rad\n",
                1e3 * ee, tw);
  assert_true(ee < 1e-6);
  assert_true(tw < 1e-6);
  assert_int_equal(h.steps, ref.steps);
  free(ref.data);
  free(h.data);
}

typedef struct col_ctx {
  const hs_model *m;
  double u[2];
} col_ctx;
static int plant_rhs(void *ctx, double t, const double *x, double *xd) {
  const col_ctx *c = ctx;
  return hs_plant_deriv(c->m, t, x, c->u, xd, NULL);
}

static void test_probed_pattern_is_the_stencil(void **state) {
  (void)state;
  hs_plant_params pp;
  hs_plant_params_default(&pp);
  pp.column.model = HS_COLUMN_SEGMENTS; /* St. Venant: the three-point stencil */
  pp.column.warping_restrained = 0;
  pp.column.warping_constant = 0.0; /* St. Venant: no warping stiffness */
  pp.column.segments = 10;
  hs_model *m = NULL;
  assert_int_equal(hs_model_create(&pp, &m, NULL), HS_OK);
  const int n = m->nx;
  double *x = calloc((size_t)n * 2u, sizeof *x), *scale = x + n;
  const double th[2] = {0.1, 1.0};
  hs_model_rest_state(m, th, x);
  for (int i = 0; i < n; ++i) {
    scale[i] = hs_state_nominal(m, i);
    x[i] += 1e-3 * scale[i] * sin(1.7 * i + 0.3);
  }
  const double *probes[1] = {x};
  col_ctx c = {m, {1.0, -1.0}};
  hs_sparsity sp;
  assert_int_equal(hs_sparsity_probe(&sp, n, plant_rhs, &c, probes, 1, scale, NULL, NULL), HS_OK);
  /* interior node i's acceleration row depends on nodes i-1, i, i+1 (angles and rates;
   * node 0 is the floor, node N the top phi/dphi) and on nothing else */
  const int ni = m->n_col_interior;
  for (int i = 0; i < ni; ++i) {
    const int row = m->off_col_omega + i;
    int count = 0, ok = 1;
    for (int j = 0; j < n; ++j)
      for (int q = sp.colptr[j]; q < sp.colptr[j + 1]; ++q) {
        if (sp.rowidx[q] != row) continue;
        ++count;
        const int is_phi = j >= m->off_col_phi && j < m->off_col_phi + ni &&
                           abs(j - m->off_col_phi - i) <= 1;
        const int is_om = j >= m->off_col_omega && j < m->off_col_omega + ni &&
                          abs(j - m->off_col_omega - i) <= 1;
        const int is_top = i == ni - 1 && (j == m->off_q || j == m->off_qd);
        if (!(is_phi || is_om || is_top)) ok = 0;
      }
    const int expect = (i == 0 || i == ni - 1 ? 4 : 6) + (i == ni - 1 ? 2 : 0);
    if (count != expect || !ok) print_error("node %d: %d entries (expected %d)\n", i + 1, count, expect);
    assert_true(ok);
    assert_int_equal(count, expect);
  }
  /* colouring: no row sees two columns of one colour */
  int *seen = calloc((size_t)n * (size_t)sp.ncolors, sizeof *seen);
  for (int j = 0; j < n; ++j)
    for (int q = sp.colptr[j]; q < sp.colptr[j + 1]; ++q) {
      int *slot = &seen[sp.rowidx[q] * sp.ncolors + sp.color[j]];
      assert_int_equal(*slot, 0);
      *slot = 1;
    }
  print_message("%d states: %d nonzeros, %d colours\n", n, sp.nnz, sp.ncolors);
  assert_true(sp.ncolors < n / 2);
  free(seen);
  hs_sparsity_free(&sp);
  free(x);
  hs_model_free(&m);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_probed_pattern_is_the_stencil),
      cmocka_unit_test(test_sampled_converges_to_continuous),
      cmocka_unit_test(test_methods_match_rk4_rig),
      cmocka_unit_test(test_methods_match_rk4_line),
      cmocka_unit_test(test_rosenbrock_steps_follow_accuracy),
      cmocka_unit_test(test_rosenbrock_sampled_matches_rk4),
      cmocka_unit_test(test_rosenbrock_with_sampled_camera),
      cmocka_unit_test(test_heun_second_order_rig),
      cmocka_unit_test(test_heun_second_order_line),
      cmocka_unit_test(test_heun_continuous_matches_rk4),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
