/* Inputs from files: time tables (timetable.h), joint references from a table
 * (traj.kind table) and open-loop valve commands (control.mode open_loop).
 *   - reading: comments, header, CRLF; each malformed table (missing file, time not
 *     increasing, wrong number of columns, a cell that is not a number) is refused with
 *     the key, the file, the line and the column;
 *   - interpolation against closed forms: linear reproduces a ramp a + b t exactly at
 *     its samples and to rounding between them, with the ramp's slope as the rate;
 *     zero-order hold keeps each sample's value up to the next sample's time;
 *   - in an experiment, the record's references are the table's ramp, and an open-loop
 *     constant command gives the spool's closed-form step response: first-order lag
 *     behind an ideal current source, and the L-R coil in series with that lag for a
 *     voltage-driven valve; a hold table switches at the first controller sample after
 *     its time;
 *   - the scenario keys: names, quoting of file names, and the round trip. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "hscara/hscara.h"
#include "hscara/io.h"
#include "testutil.h"

static char g_dir[64];

static const char *write_file(const char *name, const char *text) {
  static char path[8][160];
  static int next;
  char *p = path[next++ % 8];
  snprintf(p, 160, "%s/%s", g_dir, name);
  FILE *f = fopen(p, "wb");
  assert_non_null(f);
  fputs(text, f);
  assert_int_equal(fclose(f), 0);
  return p;
}

static const char *const k_names[3] = {"t_s", "theta1_rad", "theta2_rad"};

static void expect_table_error(const char *text, int code, ...) {
  hs_timetable tb;
  hs_error err = {0};
  int rc = hs_timetable_parse(&tb, text, strlen(text), "cmd.csv", 2, HS_INTERP_LINEAR,
                              "traj.table.file", k_names, &err);
  if (rc != code) print_error("table:\n%s\ngave %d (%s), expected %d\n", text, rc, err.msg, code);
  assert_int_equal(rc, code);
  assert_null(tb.t);
  va_list ap;
  va_start(ap, code);
  hs_test_expect_fragments(err.msg, "table", ap);
  va_end(ap);
}

/* ------------------------------------------------------------------ reading */

static void test_read_format(void **state) {
  (void)state;
  const char *text = "# hscara-record 1\r\n"
                     "# a comment\n"
                     "t_s, theta1_rad, theta2_rad\r\n"
                     "\n"
                     "0, 0.1, -0.2\n"
                     "  0.5 ,0.3,  -0.4  \r\n"
                     "# comments between rows\n"
                     "1e0,5e-1,-6e-1";
  hs_timetable tb;
  hs_error err = {0};
  assert_int_equal(hs_timetable_parse(&tb, text, strlen(text), "cmd.csv", 2, HS_INTERP_HOLD,
                                      NULL, NULL, &err),
                   HS_OK);
  assert_int_equal(tb.nrows, 3);
  assert_int_equal(tb.ncols, 2);
  assert_true(tb.t[0] == 0 && tb.t[1] == 0.5 && tb.t[2] == 1.0);
  assert_true(tb.v[0] == 0.1 && tb.v[1] == -0.2 && tb.v[2] == 0.3 && tb.v[3] == -0.4);
  assert_true(tb.v[4] == 0.5 && tb.v[5] == -0.6);
  hs_timetable_free(&tb);
  assert_null(tb.t);
  hs_timetable_free(NULL);
  /* no header */
  assert_int_equal(hs_timetable_parse(&tb, "0,1,2\n", 6, "c", 2, HS_INTERP_LINEAR, NULL, NULL,
                                      &err),
                   HS_OK);
  assert_int_equal(tb.nrows, 1);
  hs_timetable_free(&tb);
}

static void test_read_errors(void **state) {
  (void)state;
  expect_table_error("t,a,b\n0,1,2\n0.5,1,2\n0.5,3,4\n", HS_EPARSE, "traj.table.file: cmd.csv:4",
                     "time 0.5 s is not after the previous row's 0.5 s", NULL);
  expect_table_error("0,1,2\n0.2,1,2\n0.1,1,2\n", HS_EPARSE, "cmd.csv:3", "times must increase",
                     NULL);
  expect_table_error("0,1,2\n0.1,1\n", HS_EPARSE, "cmd.csv:2: 2 columns; expected 3 (t_s, "
                     "theta1_rad, theta2_rad)", NULL);
  expect_table_error("0,1,2,3\n", HS_EPARSE, "cmd.csv:1: 4 columns; expected 3", NULL);
  expect_table_error("time,a\n0,1,2\n", HS_EPARSE, "cmd.csv:1: the header has 2 columns", NULL);
  expect_table_error("t,a,b\n0,1,2\n0.1, abc ,2\n", HS_EPARSE,
                     "traj.table.file: cmd.csv:3:2: 'abc' is not a number (column theta1_rad)",
                     NULL);
  expect_table_error("0,1,2\n0.1,1,nan\n", HS_EPARSE, "cmd.csv:2:3: 'nan' is not a number", NULL);
  expect_table_error("0,1,2\n0.1,1,\n", HS_EPARSE, "cmd.csv:2:3: '' is not a number", NULL);
  expect_table_error("0,1,2\n0.1,1,1e12\n", HS_EPARSE, "'1e12' is beyond 1e9", NULL);
  expect_table_error("t,a,b\n# nothing\n", HS_EPARSE, "no data rows", NULL);
  expect_table_error("", HS_EPARSE, "no data rows", NULL);

  hs_timetable tb;
  hs_error err = {0};
  assert_int_equal(hs_timetable_read(&tb, "/nonexistent/cmd.csv", 2, HS_INTERP_LINEAR,
                                     "control.open_loop.file", NULL, &err),
                   HS_EIO);
  assert_non_null(strstr(err.msg, "control.open_loop.file: /nonexistent/cmd.csv: cannot open"));
  assert_int_equal(hs_timetable_read(&tb, "", 2, HS_INTERP_LINEAR, "control.open_loop.file", NULL,
                                     &err),
                   HS_EINVAL);
  assert_non_null(strstr(err.msg, "control.open_loop.file: no file given"));
  assert_int_equal(hs_timetable_read(&tb, g_dir, 2, HS_INTERP_LINEAR, "k", NULL, &err), HS_EIO);
  assert_non_null(strstr(err.msg, "not a regular file"));
}

/* ------------------------------------------------------------------ interpolation */

/* Samples of the ramp v = a + b t at irregular times; linear interpolation is the ramp
 * itself (exactly at the samples, to rounding between), hold keeps each sample. */
static void test_linear_ramp_and_hold(void **state) {
  (void)state;
  const double a[2] = {0.25, -1.5}, b[2] = {2.0, 0.75};
  const double ts[6] = {0.0, 0.013, 0.05, 0.0625, 0.2, 0.31};
  char text[1024];
  size_t used = 0;
  for (int i = 0; i < 6; ++i)
    used += (size_t)snprintf(text + used, sizeof text - used, "%.17g,%.17g,%.17g\n", ts[i],
                             a[0] + b[0] * ts[i], a[1] + b[1] * ts[i]);
  hs_timetable lin, zoh;
  hs_error err = {0};
  assert_int_equal(hs_timetable_parse(&lin, text, used, "r", 2, HS_INTERP_LINEAR, NULL, NULL, &err),
                   HS_OK);
  assert_int_equal(hs_timetable_parse(&zoh, text, used, "r", 2, HS_INTERP_HOLD, NULL, NULL, &err),
                   HS_OK);
  double v[2], r[2];
  for (int i = 0; i < 6; ++i) {
    hs_timetable_eval(&lin, ts[i], v, NULL);
    for (int j = 0; j < 2; ++j) assert_true(v[j] == a[j] + b[j] * ts[i]); /* exact */
  }
  uint64_t seed = 7;
  for (int k = 0; k < 1000; ++k) {
    double t = hs_test_uniform(&seed, 0.0, 0.31);
    hs_timetable_eval(&lin, t, v, r);
    for (int j = 0; j < 2; ++j) {
      assert_rel(v[j], a[j] + b[j] * t, 1e-14, 1.0);
      assert_rel(r[j], b[j], 1e-12, 1.0);
    }
    /* hold: the sample at or before t */
    int i = 0;
    while (i + 1 < 6 && ts[i + 1] <= t) ++i;
    hs_timetable_eval(&zoh, t, v, r);
    for (int j = 0; j < 2; ++j) {
      assert_true(v[j] == a[j] + b[j] * ts[i]);
      assert_true(r[j] == 0.0);
    }
  }
  /* at a sample's time hold already has the new value; outside: the end rows, at rest */
  hs_timetable_eval(&zoh, 0.05, v, NULL);
  assert_true(v[0] == a[0] + b[0] * 0.05);
  hs_timetable_eval(&zoh, nextafter(0.05, 0.0), v, NULL);
  assert_true(v[0] == a[0] + b[0] * 0.013);
  hs_timetable_eval(&lin, -1.0, v, r);
  assert_true(v[0] == a[0] && r[0] == 0.0);
  hs_timetable_eval(&lin, 5.0, v, r);
  assert_true(v[1] == a[1] + b[1] * 0.31 && r[1] == 0.0);
  hs_timetable_free(&lin);
  hs_timetable_free(&zoh);
}

/* ------------------------------------------------------------------ experiments */

/* The arm-step preset on its rigid support, shortened. */
static void base_params(hs_experiment_params *p, double duration) {
  assert_int_equal(hs_experiment_preset("arm-step", p), HS_OK);
  p->solver.duration = duration;
  p->solver.output_interval = 1e-4;
}

static hs_experiment *create_ok(const hs_experiment_params *p) {
  hs_experiment *e = NULL;
  hs_error err = {0};
  int rc = hs_experiment_create(p, &e, &err);
  if (rc) print_error("create: %s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  rc = hs_experiment_run(e, &err);
  if (rc) print_error("run: %s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  return e;
}

/* The references of a linear table are the ramp through its samples at every row. */
static void test_traj_table_is_the_ramp(void **state) {
  (void)state;
  hs_experiment_params p;
  base_params(&p, 0.05);
  hs_traj_point p0;
  hs_traj tr;
  hs_error err = {0};
  /* start from the preset's own initial joint angles, then ramp 0.1 rad and 0.05 rad/s */
  hs_model *m = NULL;
  assert_int_equal(hs_model_create(&p.plant, &m, &err), HS_OK);
  assert_int_equal(hs_traj_init(&tr, &p.traj, &m->arm, &err), HS_OK);
  assert_int_equal(hs_traj_eval_initial(&tr, &p0), HS_OK);
  hs_model_free(&m);
  const double b[2] = {2.0, -1.0};
  char text[512];
  int n = snprintf(text, sizeof text, "t_s,theta1_rad,theta2_rad\n");
  for (int i = 0; i <= 5; ++i) {
    double t = 0.01 * i;
    n += snprintf(text + n, sizeof text - (size_t)n, "%.17g,%.17g,%.17g\n", t,
                  p0.theta[0] + b[0] * t, p0.theta[1] + b[1] * t);
  }
  p.traj.kind = HS_TRAJ_TABLE;
  snprintf(p.traj.table.file, sizeof p.traj.table.file, "%s", write_file("ramp.csv", text));
  p.traj.table.interpolation = HS_INTERP_LINEAR;
  hs_experiment *e = create_ok(&p);
  const hs_record *rec = hs_experiment_record(e);
  assert_true(rec->nrow > 400);
  for (long k = 0; k < rec->nrow; ++k) {
    const double *r = rec->data + k * rec->ncol;
    double t = r[HS_REC_T];
    if (t > 0.05) break;
    assert_rel(r[HS_REC_THETA1_REF], p0.theta[0] + b[0] * t, 1e-13, 1.0);
    assert_rel(r[HS_REC_THETA2_REF], p0.theta[1] + b[1] * t, 1e-13, 1.0);
  }
  /* the loops follow it: each joint has moved the way its reference ramps */
  const double *last = rec->data + (rec->nrow - 1) * rec->ncol;
  print_message("after 50 ms: joint 1 moved %.4g rad (reference %.4g), joint 2 %.4g (%.4g)\n",
                last[HS_REC_THETA1] - p0.theta[0], b[0] * 0.05, last[HS_REC_THETA2] - p0.theta[1],
                b[1] * 0.05);
  assert_true((last[HS_REC_THETA1] - p0.theta[0]) * b[0] > 0.0);
  assert_true((last[HS_REC_THETA2] - p0.theta[1]) * b[1] > 0.0);
  hs_experiment_free(&e);

  /* a 2 us spike outside the stops, between the instants the whole run is sampled at
   * (25 us apart): caught at create by the check of every row */
  n = snprintf(text, sizeof text, "0,%.17g,%.17g\n0.0123,%.17g,%.17g\n0.012301,4,%.17g\n"
               "0.012302,%.17g,%.17g\n", p0.theta[0], p0.theta[1], p0.theta[0], p0.theta[1],
               p0.theta[1], p0.theta[0], p0.theta[1]);
  snprintf(p.traj.table.file, sizeof p.traj.table.file, "%s", write_file("stops.csv", text));
  hs_experiment *bad = NULL;
  assert_int_equal(hs_experiment_create(&p, &bad, &err), HS_EUNREACHABLE);
  if (!strstr(err.msg, "t = 0.012301 s")) print_error("%s\n", err.msg);
  assert_non_null(strstr(err.msg, "t = 0.012301 s"));
  assert_null(bad);
  /* missing file: the key and the file named */
  snprintf(p.traj.table.file, sizeof p.traj.table.file, "%s/none.csv", g_dir);
  assert_int_equal(hs_experiment_create(&p, &bad, &err), HS_EIO);
  assert_non_null(strstr(err.msg, "traj.table.file: "));
  assert_non_null(strstr(err.msg, "none.csv: cannot open"));
}

/* Open loop, valve 1 current-driven through an ideal amplifier, valve 2 voltage-driven
 * (the preset's L-R coil), both with a first-order spool and no rate limit. A constant
 * command c i_rated (a one-row table) from t = 0 gives
 *   current source:  x(t) = c (1 - exp(-t/tau_s))
 *   L-R coil:        x(t) = c [1 - (tau_s exp(-t/tau_s) - tau_c exp(-t/tau_c)) /
 *                                  (tau_s - tau_c)],   tau_c = L/R
 * (the step response of the two lags in series). */
static void test_open_loop_spool_step(void **state) {
  (void)state;
  hs_experiment_params p;
  base_params(&p, 0.02);
  for (int i = 0; i < 2; ++i) {
    hs_valve_params *v = &p.plant.valve[i];
    v->spool_order = HS_SPOOL_FIRST;
    v->spool_rate_limit = 0.0;
    v->underlap = 0.0;
  }
  p.plant.valve[0].coil_mode = HS_COIL_CURRENT;
  p.plant.valve[0].amp_time_constant = 0.0;
  p.plant.valve[1].coil_mode = HS_COIL_VOLTAGE;
  const double c[2] = {0.4, -0.3};
  p.solver.method = HS_METHOD_RK4; /* the accuracy below is RK4's */
  const hs_valve_params *v0 = &p.plant.valve[0], *v1 = &p.plant.valve[1];
  const double u[2] = {c[0] * v0->rated_current, c[1] * v1->rated_current * v1->coil_resistance};
  char text[256];
  snprintf(text, sizeof text, "t_s,u1,u2\n0,%.17g,%.17g\n", u[0], u[1]);
  p.control.mode = HS_SETPOINT_OPEN_LOOP;
  snprintf(p.control.open_loop.file, sizeof p.control.open_loop.file, "%s",
           write_file("const.csv", text));
  hs_experiment *e = create_ok(&p);
  const hs_record *rec = hs_experiment_record(e);
  const double ts0 = v0->spool_time_constant, ts1 = v1->spool_time_constant;
  const double tc = v1->coil_inductance / v1->coil_resistance;
  assert_true(fabs(ts1 - tc) > 1e-4); /* distinct lags: the formula's form */
  double worst = 0.0;
  for (long k = 0; k < rec->nrow; ++k) {
    const double *r = rec->data + k * rec->ncol;
    double t = r[HS_REC_T];
    double x0 = c[0] * (1.0 - exp(-t / ts0));
    double x1 = c[1] * (1.0 - (ts1 * exp(-t / ts1) - tc * exp(-t / tc)) / (ts1 - tc));
    /* RK4 at 10 us on lags of 1.3 ms and 2.75 ms: error well below 1e-8 */
    assert_rel(r[HS_REC_SPOOL1], x0, 1e-7, 1e-6);
    assert_rel(r[HS_REC_SPOOL2], x1, 1e-7, 1e-6);
    if (fabs(r[HS_REC_SPOOL1] - x0) > worst) worst = fabs(r[HS_REC_SPOOL1] - x0);
    assert_true(r[HS_REC_U1] == u[0] && r[HS_REC_U2] == u[1]);
  }
  print_message("open loop: largest spool error %.3g (stroke) over %ld rows\n", worst, rec->nrow);
  hs_experiment_free(&e);

  /* hold: 0 until 5.005 ms, then the command: the switch takes effect at the first
   * controller sample after it (every step here: 5.01 ms), so x = c (1 - exp(-(t -
   * 5.01 ms)/tau_s)) from there, and 0 before */
  snprintf(text, sizeof text, "t_s,u1,u2\n0,0,0\n0.005005,%.17g,0\n", u[0]);
  snprintf(p.control.open_loop.file, sizeof p.control.open_loop.file, "%s",
           write_file("hold.csv", text));
  p.control.open_loop.interpolation = HS_INTERP_HOLD;
  e = create_ok(&p);
  rec = hs_experiment_record(e);
  const double tsw = 0.00501;
  for (long k = 0; k < rec->nrow; ++k) {
    const double *r = rec->data + k * rec->ncol;
    double t = r[HS_REC_T];
    double x0 = t < tsw - 1e-9 ? 0.0 : c[0] * (1.0 - exp(-(t - tsw) / ts0));
    assert_rel(r[HS_REC_SPOOL1], x0, 1e-7, 1e-6);
    assert_true(fabs(r[HS_REC_SPOOL2]) < 1e-15);
    assert_true(r[HS_REC_U1] == (t < 0.005005 ? 0.0 : u[0]));
  }
  hs_experiment_free(&e);

  /* errors name the key */
  hs_error err = {0};
  hs_experiment *bad = NULL;
  p.control.open_loop.file[0] = '\0';
  assert_int_equal(hs_experiment_create(&p, &bad, &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "control.open_loop.file: no file given"));
  snprintf(p.control.open_loop.file, sizeof p.control.open_loop.file, "%s",
           write_file("bad.csv", "t_s,u1,u2\n0,0,0\n0.1,x,0\n"));
  assert_int_equal(hs_experiment_create(&p, &bad, &err), HS_EPARSE);
  assert_non_null(strstr(err.msg, "bad.csv:3:2: 'x' is not a number (column u1)"));
}

/* ------------------------------------------------------------------ scenario keys */

static void test_scenario_keys(void **state) {
  (void)state;
  hs_experiment_params p, q;
  hs_experiment_params_default(&p);
  hs_error err = {0};
  const char *yaml = "traj:\n"
                     "  kind: table\n"
                     "  table: {file: \"in \\\"q\\\" \\\\ \\u00e9.csv\", interpolation: hold}\n"
                     "control:\n"
                     "  mode: open_loop\n"
                     "  open_loop:\n"
                     "    file: cmd.csv\n";
  assert_int_equal(hs_scenario_read_string(yaml, "s.yaml", &p, &err), HS_OK);
  assert_int_equal(p.traj.kind, HS_TRAJ_TABLE);
  assert_string_equal(p.traj.table.file, "in \"q\" \\ \xc3\xa9.csv");
  assert_int_equal(p.traj.table.interpolation, HS_INTERP_HOLD);
  assert_int_equal(p.control.mode, HS_SETPOINT_OPEN_LOOP);
  assert_string_equal(p.control.open_loop.file, "cmd.csv");
  /* printed with quotes and escapes, read back to the same */
  char *buf = NULL;
  size_t len = 0;
  FILE *f = open_memstream(&buf, &len);
  assert_non_null(f);
  assert_int_equal(hs_scenario_write(f, &p, NULL), HS_OK);
  assert_int_equal(fclose(f), 0);
  assert_non_null(strstr(buf, "file: \"in \\\"q\\\" \\\\ \xc3\xa9.csv\""));
  assert_non_null(strstr(buf, "file: \"cmd.csv\""));
  hs_experiment_params_default(&q);
  assert_int_equal(hs_scenario_read_string(buf, "printed", &q, &err), HS_OK);
  assert_string_equal(q.traj.table.file, p.traj.table.file);
  free(buf);
  /* empty is "no file"; control characters and bad UTF-8 are refused */
  assert_int_equal(hs_scenario_read_string("traj: {table: {file: \"\"}}\n", "s", &p, &err), HS_OK);
  assert_string_equal(p.traj.table.file, "");
  assert_int_equal(hs_scenario_read_string("traj: {table: {file: \"a\\tb\"}}\n", "s", &p, &err),
                   HS_EINVAL);
  assert_non_null(strstr(err.msg, "traj.table.file = 'a\tb': a control character"));
  assert_int_equal(hs_param_set(&p, "control.open_loop.file=a\xff.csv", &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "not valid UTF-8"));
  char longname[400];
  memset(longname, 'a', sizeof longname - 1);
  longname[sizeof longname - 1] = '\0';
  char set[450];
  snprintf(set, sizeof set, "traj.table.file=%s", longname);
  assert_int_equal(hs_param_set(&p, set, &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "too long"));
  assert_int_equal(hs_param_set(&p, "traj.table.interpolation=cubic", &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "linear | hold"));
}

static int setup(void **state) {
  (void)state;
  return hs_test_scratch_make(g_dir, sizeof g_dir, "timetable");
}

static int teardown(void **state) {
  (void)state;
  return hs_test_scratch_remove(g_dir);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_read_format),
      cmocka_unit_test(test_read_errors),
      cmocka_unit_test(test_linear_ramp_and_hold),
      cmocka_unit_test(test_traj_table_is_the_ramp),
      cmocka_unit_test(test_open_loop_spool_step),
      cmocka_unit_test(test_scenario_keys),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
