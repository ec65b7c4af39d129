/* The experiment runner end to end: every preset creates and runs; the record's derived
 * columns against an independent recomputation; the summary against the record; the
 * rigid arm step reaches its target; zero-order hold at the control sample period;
 * input errors name the key. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "hscara/hscara.h"
#include "testutil.h"

static hs_experiment *make(const hs_experiment_params *p) {
  hs_experiment *e = NULL;
  hs_error err = {0};
  int rc = hs_experiment_create(p, &e, &err);
  if (rc) print_error("create: %s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  return e;
}

static void run_ok(hs_experiment *e) {
  hs_error err = {0};
  int rc = hs_experiment_run(e, &err);
  if (rc) print_error("run: %s\n", err.msg);
  assert_int_equal(rc, HS_OK);
}

static void test_presets_run(void **state) {
  (void)state;
  const char *const *names = hs_experiment_preset_names();
  int n = 0;
  for (; names[n]; ++n) {
    hs_experiment_params p;
    assert_int_equal(hs_experiment_preset(names[n], &p), HS_OK);
    assert_non_null(hs_experiment_preset_description(names[n]));
    p.solver.duration = 0.05;
    p.solver.output_interval = 1e-3; /* presets differ; the row count below assumes 1 ms */
    hs_experiment *e = make(&p);
    run_ok(e);
    const hs_record *r = hs_experiment_record(e);
    assert_int_equal(r->nrow, 51); /* 0 .. 0.05 s every 1 ms */
    assert_rel(r->data[50 * r->ncol + HS_REC_T], 0.05, 1e-12, 0.0);
    /* every value is finite, but those of a joint the plant does not have (the rig has
     * one: plant.arm.joints = 1), which are NaN */
    static const int joint2_hw[] = {HS_REC_PA2, HS_REC_PB2, HS_REC_TORQUE2, HS_REC_SPOOL2,
                                    HS_REC_U2, HS_REC_QA2};
    for (long k = 0; k < r->nrow * r->ncol; ++k) {
      int hw = 0;
      for (size_t j = 0; j < sizeof joint2_hw / sizeof *joint2_hw; ++j)
        hw |= k % r->ncol == joint2_hw[j];
      if (hw && p.plant.arm.joints == 1) assert_true(isnan(r->data[k]));
      else assert_true(isfinite(r->data[k]));
    }
    hs_summary s;
    hs_experiment_summary(e, &s);
    assert_int_equal(s.steps, 5000);
    printf("  %-18s ok: max twist %.3g deg, peak T1 %.0f N m, peak v_ee %.2f m/s\n", names[n],
           s.max_twist / HS_DEG, s.peak_torque[0], s.peak_ee_speed);
    hs_experiment_free(&e);
    assert_null(e);
  }
  /* line x2, arm-step, rig-p1..3, rig-exp-p1..3, line-damped; line-optimal and its five
   * schemes (ff, shaped, precomp, lqg, full), deboning-pd, deboning */
  assert_int_equal(n, 18);
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("no-such", &p), HS_EINVAL);
  /* the default is the compensated line */
  hs_experiment_params d, c;
  hs_experiment_params_default(&d);
  hs_experiment_preset("line-compensated", &c);
  assert_true(memcmp(&d, &c, sizeof d) == 0);
  assert_int_equal(d.control.mode, HS_SETPOINT_COMPENSATED);
  assert_true(d.plant.column.segments > 0);
}

/* x_ee, y_ee = R(phi)(A0 + fk(theta)) recomputed here from the parameters; dx_twist is
 * x_ee - x_enc; torque = D_M (pa - pb); pressures gauge. Joint 1 is put off the column
 * axis so that the twist moves it. */
static void test_record_columns(void **state) {
  (void)state;
  hs_experiment_params p;
  hs_experiment_preset("line-conventional", &p);
  p.plant.arm.base_radius = 0.1;
  p.plant.arm.base_angle = 0.3;
  p.traj.line.start[0] += 0.1 * cos(0.3);
  p.traj.line.start[1] += 0.1 * sin(0.3);
  p.traj.line.end[0] += 0.1 * cos(0.3);
  p.traj.line.end[1] += 0.1 * sin(0.3);
  p.solver.duration = 0.08;
  hs_experiment *e = make(&p);
  run_ok(e);
  const hs_record *r = hs_experiment_record(e);
  const double a1 = p.plant.arm.link_length[0], a2 = p.plant.arm.link_length[1];
  const double ax = 0.1 * cos(0.3), ay = 0.1 * sin(0.3);
  double max_err = 0.0, max_twist = 0.0, max_tq = 0.0;
  for (long k = 0; k < r->nrow; ++k) {
    const double *row = r->data + k * r->ncol;
    double t1 = row[HS_REC_THETA1], t2 = row[HS_REC_THETA2], phi = row[HS_REC_TWIST];
    double lx = ax + a1 * cos(t1) + a2 * cos(t1 + t2), ly = ay + a1 * sin(t1) + a2 * sin(t1 + t2);
    double x = cos(phi) * lx - sin(phi) * ly, y = sin(phi) * lx + cos(phi) * ly;
    max_err = fmax(max_err, fmax(fabs(x - row[HS_REC_X_EE]), fabs(y - row[HS_REC_Y_EE])));
    max_err = fmax(max_err, fabs(lx - row[HS_REC_X_ENC]) + fabs(ly - row[HS_REC_Y_ENC]));
    max_err = fmax(max_err, fabs(row[HS_REC_DX_TWIST] - (x - lx)) + fabs(row[HS_REC_DY_TWIST] - (y - ly)));
    double tq = 4.0e-5 * (row[HS_REC_PA1] - row[HS_REC_PB1]);
    assert_rel(row[HS_REC_TORQUE1], tq, 1e-9, 1e-6);
    max_twist = fmax(max_twist, fabs(phi));
    max_tq = fmax(max_tq, fabs(row[HS_REC_TORQUE1]));
  }
  printf("  EE columns vs recomputation: max error %.3g m; twist up to %.3g deg\n", max_err,
         max_twist / HS_DEG);
  assert_true(max_err < 1e-12);
  assert_true(max_twist > 1e-3); /* the test exercises a twisted base */
  /* gauge pressure: at rest both chambers sit at (supply + tank)/2 gauge */
  assert_rel(r->data[HS_REC_PA1], 0.5 * p.plant.supply_pressure, 1e-9, 1.0);
  /* summary against the record */
  hs_summary s;
  hs_experiment_summary(e, &s);
  assert_rel(s.max_twist, max_twist, 1e-15, 1e-15);
  assert_rel(s.peak_torque[0], max_tq, 1e-15, 1e-15);
  assert_true(s.cartesian);
  assert_rel(s.ref_length, 0.47, 1e-9, 0.0);
  assert_rel(s.ref_duration, 0.47 / 5.5, 1e-9, 0.0);
  hs_experiment_free(&e);
}

static void test_column_table(void **state) {
  (void)state;
  const hs_record_column *c = hs_record_columns();
  for (int i = 0; i < HS_REC_NCOL; ++i) {
    assert_non_null(c[i].name);
    assert_non_null(c[i].unit);
    assert_non_null(c[i].description);
    assert_int_equal(hs_record_column_index(c[i].name), i);
  }
  assert_int_equal(hs_record_column_index("dx_twist"), HS_REC_DX_TWIST);
  assert_int_equal(hs_record_column_index("nope"), -1);
  assert_non_null(strstr(c[HS_REC_PA1].description, "GAUGE"));
}

/* The rigid-support arm step (paper 001) reaches IK(0.5, 0.6) and stays within the
 * tolerance; the final EE is at (0.5, 0.6) m. */
static void test_arm_step_reaches_target(void **state) {
  (void)state;
  hs_experiment_params p;
  hs_experiment_preset("arm-step", &p);
  hs_experiment *e = make(&p);
  run_ok(e);
  hs_summary s;
  hs_experiment_summary(e, &s);
  printf("  arm-step: reach %.3f s, settle %.3f s, final error %.3g / %.3g deg, EE %.3g mm; "
         "T1 %+.0f @ %.3f s / %+.0f @ %.3f s; T2 %+.0f / %+.0f N m; peak v_ee %.2f m/s, avg "
         "%.2f m/s\n",
         s.t_reach, s.t_settle, s.final_error_angle[0] / HS_DEG, s.final_error_angle[1] / HS_DEG,
         s.final_error_pos * 1e3, s.torque_max[0], s.torque_max_time[0], s.torque_min[0],
         s.torque_min_time[0], s.torque_max[1], s.torque_min[1], s.peak_ee_speed, s.avg_ee_speed);
  assert_false(s.cartesian);
  assert_true(s.t_settle > 0.0 && s.t_settle < p.solver.duration);
  assert_true(fabs(s.final_error_angle[0]) <= p.settle_tol_angle);
  assert_true(fabs(s.final_error_angle[1]) <= p.settle_tol_angle);
  const hs_record *r = hs_experiment_record(e);
  const double *last = r->data + (r->nrow - 1) * r->ncol;
  assert_true(hypot(last[HS_REC_X_EE] - 0.5, last[HS_REC_Y_EE] - 0.6) < 0.01);
  assert_true(s.max_twist == 0.0);
  assert_int_equal(s.ik_failures, 0);
  hs_experiment_free(&e);
}

/* Zero-order hold: with a 1 ms control period and a 10 us record, u changes only at
 * multiples of 1 ms; and a second run reproduces the first exactly (noise reseeded). */
static void test_sample_and_hold(void **state) {
  (void)state;
  hs_experiment_params p;
  hs_experiment_preset("rig-p2", &p);
  p.control.sample_period = 1e-3;
  p.solver.output_interval = 1e-5;
  p.solver.duration = 0.03;
  hs_experiment *e = make(&p);
  run_ok(e);
  const hs_record *r = hs_experiment_record(e);
  assert_int_equal(r->nrow, 3001);
  int changes = 0;
  for (long k = 1; k < r->nrow; ++k) {
    const double *a = r->data + (k - 1) * r->ncol, *b = a + r->ncol;
    if (b[HS_REC_U1] != a[HS_REC_U1]) {
      ++changes;
      assert_int_equal(k % 100, 0);
    }
  }
  assert_true(changes > 20);
  double u_end = r->data[(r->nrow - 1) * r->ncol + HS_REC_U1];
  run_ok(e);
  assert_true(r->data[(r->nrow - 1) * r->ncol + HS_REC_U1] == u_end);
  hs_experiment_free(&e);
}

static void expect_error(const hs_experiment_params *p, int code, const char *needle) {
  hs_experiment *e = NULL;
  hs_error err = {0};
  assert_int_equal(hs_experiment_create(p, &e, &err), code);
  assert_null(e);
  printf("  message: %s\n", err.msg);
  assert_non_null(strstr(err.msg, needle));
}

static void test_input_errors(void **state) {
  (void)state;
  hs_experiment_params p;
  hs_experiment_params_default(&p);
  p.solver.output_interval = 1.5e-5;
  expect_error(&p, HS_EINVAL, "solver.output_interval_s = 1.5e-05 s");
  hs_experiment_params_default(&p);
  p.traj.line.end[0] = 1.2;
  p.traj.line.end[1] = 0.9;
  expect_error(&p, HS_EUNREACHABLE, "traj.line.end_m = (1.2, 0.9) m: unreachable");
  hs_experiment_params_default(&p);
  p.control.joint[1].kp = -3.0;
  expect_error(&p, HS_EINVAL, "control.joint2.kp = -3");
  /* reachable, but joint 1 would have to pass its stop */
  hs_experiment_params_default(&p);
  p.traj.line.start[0] = -0.6;
  p.traj.line.start[1] = 0.3;
  expect_error(&p, HS_EUNREACHABLE, "traj: start point (-0.6, 0.3) m needs joint 1 at");
  hs_experiment_params_default(&p);
  p.initial_from_traj = 0;
  p.initial_theta[0] = 1.0;
  p.initial_theta[1] = 1.5;
  expect_error(&p, HS_EINVAL, "initial joint 1 angle = 1 rad");
  hs_experiment_free(NULL);
}

/* The final row is recorded at a controller sample instant like every other row: it must
 * equal the row that a longer run records at the same time (twist estimate, set points,
 * camera, command included), not carry the previous sample's values. */
static void test_final_row_is_sampled(void **state) {
  (void)state;
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("line-compensated", &p), HS_OK);
  p.control.sample_period = 1e-3; /* one sample per record row */
  p.solver.duration = 0.3;
  hs_experiment *a = make(&p);
  run_ok(a);
  p.solver.duration = 0.302;
  hs_experiment *b = make(&p);
  run_ok(b);
  const hs_record *ra = hs_experiment_record(a), *rb = hs_experiment_record(b);
  const long k = ra->nrow - 1;
  assert_true(rb->nrow > k + 1);
  const double *last = ra->data + k * HS_REC_NCOL, *same = rb->data + k * HS_REC_NCOL;
  assert_true(last[HS_REC_T] == same[HS_REC_T]);
  for (int c = 0; c < HS_REC_NCOL; ++c) {
    if (last[c] != same[c])
      print_error("column %s: %.17g against %.17g\n", hs_record_columns()[c].name, last[c],
                  same[c]);
    assert_true(last[c] == same[c]);
  }
  /* and the estimate does move between samples here (the test would be empty if not) */
  assert_true(last[HS_REC_TWIST_EST] != ra->data[(k - 1) * HS_REC_NCOL + HS_REC_TWIST_EST]);
  hs_experiment_free(&a);
  hs_experiment_free(&b);
}

/* ---- the user's controller in the loop (loop.h) ---- */

/* rig-p2's P loop written against the public headers: u = Kp (r - theta) from the
 * instruments, saturated as the built-in PID saturates (control.h) */
typedef struct user_p {
  double kp[2];
  long calls;
} user_p;

static int user_p_law(void *ctx, const hs_loop_io *io, double u[2]) {
  user_p *c = ctx;
  for (int i = 0; i < 2; ++i) {
    const double e = io->theta_ref[i] - io->sense->theta[i];
    double v = c->kp[i] * e;
    u[i] = v > io->command_max[i] ? io->command_max[i] : v < -io->command_max[i] ? -io->command_max[i] : v;
  }
  ++c->calls;
  return 0;
}

static int user_zero(void *ctx, const hs_loop_io *io, double u[2]) {
  (void)io;
  ++*(long *)ctx;
  u[0] = u[1] = 0.0;
  return 0;
}

static const double *records_equal(const hs_record *a, const hs_record *b) {
  assert_int_equal(a->nrow, b->nrow);
  for (long k = 0; k < a->nrow * a->ncol; ++k)
    if (memcmp(&a->data[k], &b->data[k], sizeof(double)) != 0) return &a->data[k];
  return NULL;
}

/* A user's P law in place of the built-in one (rig-p2's controller is P only) gives the
 * built-in run's record bit for bit; a user's zero added to the built-in (the "beside"
 * mode) leaves a line-full record unchanged; the user's controller is called at every
 * sample (and once more for the final row). */
static void test_user_controller(void **state) {
  (void)state;
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("rig-p2", &p), HS_OK);
  p.solver.duration = 0.3;
  p.control.sample_period = 1e-4;
  hs_experiment *a = make(&p), *b = make(&p);
  run_ok(a);
  user_p c = {{p.control.joint[0].kp, p.control.joint[1].kp}, 0};
  hs_error err = {0};
  assert_int_equal(hs_experiment_set_controller(b, user_p_law, &c, HS_LOOP_USER_REPLACE, &err),
                   HS_OK);
  run_ok(b);
  assert_null(records_equal(hs_experiment_record(a), hs_experiment_record(b)));
  assert_int_equal(c.calls, 3001);
  hs_experiment_free(&a);
  hs_experiment_free(&b);

  assert_int_equal(hs_experiment_preset("line-full", &p), HS_OK);
  p.solver.duration = 0.2;
  a = make(&p);
  b = make(&p);
  run_ok(a);
  long calls = 0;
  assert_int_equal(hs_experiment_set_controller(b, user_zero, &calls, HS_LOOP_USER_ADD, &err),
                   HS_OK);
  run_ok(b);
  assert_null(records_equal(hs_experiment_record(a), hs_experiment_record(b)));
  assert_int_equal(calls, 20001);
  /* continuous evaluation takes no sampled user controller */
  hs_experiment_free(&b);
  assert_int_equal(hs_experiment_preset("arm-step", &p), HS_OK);
  p.control.evaluation = HS_EVAL_CONTINUOUS;
  b = make(&p);
  assert_int_equal(hs_experiment_set_controller(b, user_zero, &calls, HS_LOOP_USER_ADD, &err),
                   HS_EINVAL);
  assert_non_null(strstr(err.msg, "continuous"));
  hs_experiment_free(&a);
  hs_experiment_free(&b);
}

/* control.delay_s: the command computed at a sample reaches the valves d samples later.
 * A user controller that writes a known function of time, f(t) = sin(2 pi 7 t) V, sees the
 * record's held command u1(t) = f(t - D) (0 before D), sample for sample. */
static int user_sine(void *ctx, const hs_loop_io *io, double u[2]) {
  (void)ctx;
  u[0] = 0.5 * sin(2.0 * HS_PI * 7.0 * io->t);
  u[1] = 0.0;
  return 0;
}

static void test_command_delay(void **state) {
  (void)state;
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("rig-p2", &p), HS_OK);
  p.solver.duration = 0.05;
  p.control.sample_period = 1e-3;
  p.solver.output_interval = 1e-3;
  p.control.delay = 3e-3;
  hs_experiment *e = make(&p);
  hs_error err = {0};
  assert_int_equal(hs_experiment_set_controller(e, user_sine, NULL, HS_LOOP_USER_REPLACE, &err),
                   HS_OK);
  run_ok(e);
  const hs_record *r = hs_experiment_record(e);
  assert_true(r->nrow > 40);
  for (long k = 0; k < r->nrow; ++k) {
    const double t = r->data[k * r->ncol + HS_REC_T];
    const double want = t < 3e-3 - 1e-12 ? 0.0 : 0.5 * sin(2.0 * HS_PI * 7.0 * (t - 3e-3));
    assert_rel(r->data[k * r->ncol + HS_REC_U1], want, 1e-9, 1e-12);
  }
  hs_experiment_free(&e);
  /* not a whole number of samples, and continuous evaluation: refused naming the key */
  p.control.delay = 1.5e-3;
  assert_int_equal(hs_experiment_create(&p, &e, &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "control.delay_s"));
  p.control.delay = 1e-3;
  p.control.evaluation = HS_EVAL_CONTINUOUS;
  assert_int_equal(hs_experiment_create(&p, &e, &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "control.delay_s"));
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_presets_run),     cmocka_unit_test(test_record_columns),
      cmocka_unit_test(test_column_table),    cmocka_unit_test(test_arm_step_reaches_target),
      cmocka_unit_test(test_sample_and_hold), cmocka_unit_test(test_input_errors),
      cmocka_unit_test(test_final_row_is_sampled),
      cmocka_unit_test(test_user_controller), cmocka_unit_test(test_command_delay),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
