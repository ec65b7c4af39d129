/* The experiment runner end to end: every preset creates and runs; the record's derived
 * columns against an independent recomputation; the summary against the record; the
 * rigid arm step reaches its target; zero-order hold at the control sample period;
 * input errors name the key. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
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
    /* every value is finite; those of a joint the plant does not have (the rig has one:
     * plant.arm.joints = 1) are 0 */
    static const int joint2_hw[] = {HS_REC_PA2, HS_REC_PB2, HS_REC_TORQUE2, HS_REC_SPOOL2,
                                    HS_REC_U2, HS_REC_QA2};
    for (long k = 0; k < r->nrow * r->ncol; ++k) {
      int hw = 0;
      for (size_t j = 0; j < sizeof joint2_hw / sizeof *joint2_hw; ++j)
        hw |= k % r->ncol == joint2_hw[j];
      assert_true(isfinite(r->data[k]));
      if (hw && p.plant.arm.joints == 1) assert_true(r->data[k] == 0.0);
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

/* The run of p, and the same run with a user's controller that adds zero (the general
 * sample path, through every stage), both ended; *calls: the user's calls. */
static void run_pair_zero(const hs_experiment_params *p, hs_experiment **a, hs_experiment **b,
                          long *calls) {
  *a = make(p);
  *b = make(p);
  run_ok(*a);
  *calls = 0;
  hs_error err = {0};
  assert_int_equal(hs_experiment_set_controller(*b, user_zero, calls, HS_LOOP_USER_ADD, &err),
                   HS_OK);
  run_ok(*b);
}

/* The controller's own model (control.model.*). Independent truths: a belief that
 * equals the plant, given key by key, is the plant (the record bit for bit); a belief
 * that a controller without a model never reads changes nothing; a plant change that the
 * belief also makes is a controller that knows the plant (bit for bit the run where the
 * belief follows); and the overlay puts every belief key on its own plant field. */
static void set_ok(hs_experiment_params *p, const char *a) {
  hs_error err = {0};
  int rc = hs_param_set(p, a, &err);
  if (rc) print_error("%s: %s\n", a, err.msg);
  assert_int_equal(rc, HS_OK);
}

static const hs_record *run_rec(const hs_experiment_params *p, hs_experiment **e) {
  *e = make(p);
  run_ok(*e);
  return hs_experiment_record(*e);
}

static void test_belief_model(void **state) {
  (void)state;
  hs_experiment_params p, q;
  hs_experiment *a = NULL, *b = NULL;
  /* every numeric plant key given to the controller at the plant's own value */
  assert_int_equal(hs_experiment_preset("line-full", &p), HS_OK);
  p.solver.duration = 0.25;
  q = p;
  int given = 0;
  for (int i = 0; i < hs_param_count(); ++i) {
    const hs_param_info *bi = hs_param_at(i);
    if (strncmp(bi->key, "control.model.plant.", 20) != 0) continue;
    const hs_param_info *pi = hs_param_find(bi->key + 14);
    assert_non_null(pi);
    assert_int_equal(pi->type, HS_PARAM_DOUBLE);
    assert_true(hs_param_is_unset(&q, bi));
    char v[64], as[256];
    hs_param_format(&q, pi, v, sizeof v);
    snprintf(as, sizeof as, "%s=%s", bi->key, v);
    set_ok(&q, as);
    assert_false(hs_param_is_unset(&q, bi));
    ++given;
  }
  assert_true(given > 100);
  /* a scenario file carries the belief it gives and nothing for the rest (no NaN) */
  for (int pass = 0; pass < 2; ++pass) {
    const hs_experiment_params *src = pass ? &q : &p;
    FILE *f = tmpfile();
    assert_non_null(f);
    assert_int_equal(hs_scenario_write(f, src, NULL), HS_OK);
    long n = ftell(f);
    rewind(f);
    char *text = calloc((size_t)n + 1, 1);
    assert_non_null(text);
    assert_int_equal(fread(text, 1, (size_t)n, f), (size_t)n);
    fclose(f);
    assert_null(strstr(text, ": nan"));
    hs_experiment_params back;
    hs_experiment_params_default(&back); /* the reader starts from what it is given */
    hs_error err = {0};
    int rc = hs_scenario_read_string(text, "belief.yaml", &back, &err);
    if (rc) print_error("%s\n", err.msg);
    assert_int_equal(rc, HS_OK);
    free(text);
    for (int i = 0; i < hs_param_count(); ++i) {
      const hs_param_info *bi = hs_param_at(i);
      if (!hs_param_is_belief(bi)) continue;
      assert_int_equal(hs_param_is_unset(&back, bi), hs_param_is_unset(src, bi));
      if (!hs_param_is_unset(src, bi))
        assert_memory_equal((const char *)&back + bi->offset, (const char *)src + bi->offset, 8);
    }
  }
  assert_null(records_equal(run_rec(&p, &a), run_rec(&q, &b)));
  hs_experiment_free(&b);
  /* the overlay takes each key from the belief onto its own plant field: a distinct value
   * per key, read back through the plant's key */
  hs_plant_params eff;
  hs_experiment_params r = p;
  int k = 0;
  for (int i = 0; i < hs_param_count(); ++i) {
    const hs_param_info *bi = hs_param_at(i);
    if (strncmp(bi->key, "control.model.plant.", 20) != 0) continue;
    const double v = bi->min + (bi->max - bi->min) * (0.25 + 0.5 * (double)(++k) / 1000.0);
    memcpy((char *)&r + bi->offset, &v, sizeof v);
  }
  assert_int_equal(hs_plant_params_overlay(&p.plant, &r.control.model.plant, &eff), given);
  hs_experiment_params x = p;
  x.plant = eff;
  k = 0;
  for (int i = 0; i < hs_param_count(); ++i) {
    const hs_param_info *bi = hs_param_at(i);
    if (strncmp(bi->key, "control.model.plant.", 20) != 0) continue;
    const double v = bi->min + (bi->max - bi->min) * (0.25 + 0.5 * (double)(++k) / 1000.0);
    double got;
    memcpy(&got, (const char *)&x + hs_param_find(bi->key + 14)->offset, sizeof got);
    assert_true(got == v);
  }
  /* a plant 10 % heavier: the controller that is told equals the one that follows; the
   * one that is not told differs, and it alone */
  hs_experiment_params heavy = p, told = p, untold = p;
  set_ok(&heavy, "plant.arm.payload_mass_kg=5.5");
  told = heavy;
  set_ok(&told, "control.model.plant.arm.payload_mass_kg=5.5");
  untold = heavy;
  set_ok(&untold, "control.model.plant.arm.payload_mass_kg=5");
  hs_experiment *c = NULL, *d = NULL, *e = NULL;
  const hs_record *rh = run_rec(&heavy, &c), *rt = run_rec(&told, &d), *ru = run_rec(&untold, &e);
  assert_null(records_equal(rh, rt));
  assert_non_null(records_equal(rh, ru));
  /* the controller that believes the nominal part on the heavy plant: its motion plan is
   * the nominal one (the reference columns are the nominal run's, bit for bit) */
  const hs_record *rn = hs_experiment_record(a);
  for (long row = 0; row < rn->nrow; ++row)
    for (int col = HS_REC_X_REF; col <= HS_REC_Y_REF; ++col)
      assert_memory_equal(&rn->data[row * rn->ncol + col], &ru->data[row * ru->ncol + col],
                          sizeof(double));
  hs_experiment_free(&c);
  hs_experiment_free(&d);
  hs_experiment_free(&e);
  hs_experiment_free(&a);
  /* arm-step's PD has no model: a belief it never reads changes nothing */
  assert_int_equal(hs_experiment_preset("arm-step", &p), HS_OK);
  p.solver.duration = 0.2;
  q = p;
  set_ok(&q, "control.model.plant.arm.payload_mass_kg=9");
  set_ok(&q, "control.model.plant.column.shear_modulus_Pa=60e9");
  assert_null(records_equal(run_rec(&p, &a), run_rec(&q, &b)));
  hs_experiment_free(&a);
  hs_experiment_free(&b);
  /* the cut the controller feeds forward: the scenario's unless told */
  assert_int_equal(hs_experiment_preset("deboning", &p), HS_OK);
  p.solver.duration = 0.7;
  set_ok(&p, "traj.cycle.cut_force_N=50");
  q = p;
  set_ok(&q, "control.model.cut_force_N=50");
  hs_experiment_params u = p;
  set_ok(&u, "control.model.cut_force_N=0");
  hs_experiment *f = NULL;
  const hs_record *r0 = run_rec(&p, &a), *r1 = run_rec(&q, &b), *r2 = run_rec(&u, &f);
  assert_null(records_equal(r0, r1));
  assert_non_null(records_equal(r0, r2));
  hs_experiment_free(&a);
  hs_experiment_free(&b);
  hs_experiment_free(&f);
  /* a belief that is not a plant: named as the controller's */
  assert_int_equal(hs_experiment_preset("line-full", &p), HS_OK);
  set_ok(&p, "control.model.plant.actuator1.angle_min_rad=2");
  set_ok(&p, "control.model.plant.actuator1.angle_max_rad=1");
  hs_error err = {0};
  assert_int_not_equal(hs_experiment_create(&p, &a, &err), HS_OK);
  assert_null(a);
  assert_non_null(strstr(err.msg, "control.model"));
  assert_non_null(strstr(err.msg, "angle"));
  /* a belief key takes a number, not NaN */
  assert_int_not_equal(hs_param_set(&p, "control.model.plant.arm.payload_mass_kg=nan", &err), HS_OK);
  assert_non_null(strstr(err.msg, "control.model.plant.arm.payload_mass_kg"));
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
  long calls;
  run_pair_zero(&p, &a, &b, &calls);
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

/* The sample of a loop with nothing but the joint PIDs takes a path of its own
 * (loop.c, loop_sample_pid). The independent path is the general one: the same run with
 * a user's controller that adds zero goes through every stage of the general sample.
 * The records are the same bit for bit, with exact instruments and with quantised,
 * noisy ones, on the one-joint rig (whose joint held rigid has no valve: its command is
 * 0 on both paths) and on the two-joint arm. */
static void test_pid_sample_path(void **state) {
  (void)state;
  static const char *const presets[] = {"rig-p2", "line-conventional", "deboning-pd"};
  for (int q = 0; q < 2; ++q)
    for (size_t i = 0; i < sizeof presets / sizeof *presets; ++i) {
      hs_experiment_params p;
      assert_int_equal(hs_experiment_preset(presets[i], &p), HS_OK);
      p.solver.duration = 0.1;
      if (q) { /* instruments that are not exact: the sensors' general path */
        set_ok(&p, "sense.encoder1.cpr=4096");
        set_ok(&p, "sense.encoder2.cpr=4096");
        set_ok(&p, "sense.angle_source=encoder");
        set_ok(&p, "sense.pressure.noise_Pa=1e4");
      }
      hs_experiment *a, *b;
      long calls;
      run_pair_zero(&p, &a, &b, &calls);
      assert_true(calls > 0);
      assert_null(records_equal(hs_experiment_record(a), hs_experiment_record(b)));
      const hs_record *r = hs_experiment_record(a);
      if (hs_experiment_model(a)->njoints == 1)
        for (long k = 0; k < r->nrow; ++k) assert_true(r->data[k * r->ncol + HS_REC_U2] == 0.0);
      hs_experiment_free(&a);
      hs_experiment_free(&b);
    }
}

/* Exact instruments under compensated control: the sample takes the twist estimate's
 * value (the twist, hs_control_input.have_twist) without the camera's FK and the atan2,
 * and the record computes x_cam, y_cam itself. The independent path is the same run with
 * a user controller that adds nothing: the loop then gives it the camera's reading, so
 * the sample computes the FK and the controller the atan2 (the code before the shortcut).
 * The two differ by the rounding of the estimate (about 1e-16 rad): every record value
 * within 1e-12 of its column's largest magnitude, and not every twist estimate the same
 * bits (the shortcut did run). */
static void test_twist_shortcut(void **state) {
  (void)state;
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("line-compensated", &p), HS_OK);
  p.solver.duration = 0.2;
  hs_experiment *a, *b;
  long calls;
  run_pair_zero(&p, &a, &b, &calls);
  const hs_record *ra = hs_experiment_record(a), *rb = hs_experiment_record(b);
  assert_int_equal(ra->nrow, rb->nrow);
  double worst = 0.0;
  int est_differs = 0;
  for (int j = 0; j < ra->ncol; ++j) {
    double scale = 0.0, d = 0.0;
    for (long k = 0; k < ra->nrow; ++k) {
      const double va = ra->data[k * ra->ncol + j], vb = rb->data[k * rb->ncol + j];
      scale = fmax(scale, fabs(vb));
      d = fmax(d, fabs(va - vb));
      if (j == HS_REC_TWIST_EST && va != vb) est_differs = 1;
    }
    if (scale > 0.0 && d / scale > worst) worst = d / scale;
  }
  printf("  twist from the identity against FK + atan2: worst %.3g of a column's largest\n",
         worst);
  assert_true(worst < 1e-12);
  assert_true(est_differs);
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
      cmocka_unit_test(test_user_controller), cmocka_unit_test(test_pid_sample_path),
      cmocka_unit_test(test_command_delay),
      cmocka_unit_test(test_belief_model), cmocka_unit_test(test_twist_shortcut),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
