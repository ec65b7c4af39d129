#define _POSIX_C_SOURCE 200809L
/* Margins, chatter and the cycle's results in the summary (issue 18 items 4-6):
 *   - margins of a continuous textbook loop L(s) = K / (s (tau s + 1)) against the closed
 *     forms: gain crossover w_c^2 = (sqrt(1 + 4 K^2 tau^2) - 1) / (2 tau^2), phase margin
 *     90 deg - atan(tau w_c), no phase crossover (infinite gain margin); the symmetric disk
 *     margin 1 / max |S - 1/2| against S = 1 / (1 + L) evaluated here on a fine grid;
 *   - the chatter metrics: a synthetic record of a limit cycle at standstill reads its
 *     amplitude / sqrt(2) and the mean flow, exactly (whole periods); a settled run reads
 *     ~0;
 *   - the deboning cycle's cut errors and late cycles in the run's summary, recomputed
 *     here from the record and the cycle's timing, and equal to what a study stores. */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "hscara/hscara.h"
#include "testutil.h"

/* The broken loop of L(s) = K / (s (tau s + 1)): x1' = x2, x2' = (w - x2) / tau, the
 * controller's command u = -K x1 (L = -G). */
static hs_linear *first_order_loop(double K, double tau) {
  hs_linear *l = calloc(1, sizeof *l);
  assert_non_null(l);
  l->kind = HS_LINEAR_CLOSED_LOOP;
  l->nx = 2;
  l->nu = l->ny = 1;
  l->ts = 0.0;
  l->broken = 0;
  l->A = calloc(4, sizeof(double));
  l->B = calloc(2, sizeof(double));
  l->C = calloc(2, sizeof(double));
  l->D = calloc(1, sizeof(double));
  l->x0 = calloc(2, sizeof(double));
  l->u0 = calloc(1, sizeof(double));
  l->states = calloc(2, sizeof *l->states);
  l->inputs = calloc(1, sizeof *l->inputs);
  l->outputs = calloc(1, sizeof *l->outputs);
  l->A[1] = 1.0;
  l->A[3] = -1.0 / tau;
  l->B[1] = 1.0 / tau;
  l->C[0] = -K;
  return l;
}

static void test_continuous_textbook_margins(void **state) {
  (void)state;
  const double K = 40.0, tau = 0.02; /* 1/s, s */
  hs_linear *l = first_order_loop(K, tau);
  hs_margins mg;
  hs_error err = {0};
  assert_int_equal(hs_linear_margins(l, 1e-2, 1e4, &mg, &err), HS_OK);
  const double wc = sqrt((sqrt(1.0 + 4.0 * K * K * tau * tau) - 1.0) / (2.0 * tau * tau));
  const double pm = 90.0 - atan(tau * wc) * 180.0 / HS_PI;
  print_message("K/(s(tau s+1)), K = %g 1/s, tau = %g s: PM %.6f deg at %.6f Hz (closed form "
                "%.6f at %.6f), disk alpha %.6f\n", K, tau, mg.phase_margin_deg,
                mg.phase_margin_freq, pm, wc / (2.0 * HS_PI), mg.disk_alpha);
  assert_rel(mg.phase_margin_deg, pm, 1e-6, 0.0);
  assert_rel(mg.phase_margin_freq, wc / (2.0 * HS_PI), 1e-6, 0.0);
  assert_true(isinf(mg.gain_margin_db) && isnan(mg.gain_margin_freq));
  /* the disk margin from S = s (tau s + 1) / (s (tau s + 1) + K) on a fine grid */
  double dmax = 0.0;
  for (int k = 0; k < 200000; ++k) {
    const double w = 2.0 * HS_PI * 1e-2 * pow(1e6, k / 199999.0);
    const double complex s = I * w, S = s * (tau * s + 1.0) / (s * (tau * s + 1.0) + K);
    dmax = fmax(dmax, cabs(S - 0.5));
  }
  assert_rel(mg.disk_alpha, 1.0 / dmax, 1e-5, 0.0);
  const double a = 1.0 / dmax;
  assert_rel(mg.disk_gain_db, 20.0 * log10((2.0 + a) / (2.0 - a)), 1e-5, 0.0);
  hs_linear_free(&l);
}

/* A record of 1000 rows at 1 ms: the reference at rest, ramping over 0.4-0.5 s, at rest
 * again; valve 1 in an 80 Hz limit cycle of amplitude A about a different mean in each
 * rest, valve 2 steady; the supply flow pulsing about q0. */
static void test_standstill_synthetic(void **state) {
  (void)state;
  enum { N = 1000 };
  hs_record r = {HS_REC_NCOL, N, N, calloc((size_t)N * HS_REC_NCOL, sizeof(double))};
  assert_non_null(r.data);
  const double A = 0.5, q0 = 2.0e-4, f = 80.0;
  for (int k = 0; k < N; ++k) {
    double *row = r.data + (size_t)k * HS_REC_NCOL;
    const double t = 1e-3 * k;
    row[HS_REC_T] = t;
    const double ramp = k < 400 ? 0.0 : k >= 500 ? 1.0 : (k - 399) / 101.0;
    row[HS_REC_THETA1_REF] = 0.1 + 0.3 * ramp;
    row[HS_REC_THETA2_REF] = 0.2;
    row[HS_REC_U1] = (k < 450 ? 0.3 : -0.2) + A * sin(2.0 * HS_PI * f * t);
    row[HS_REC_U2] = -0.1;
    row[HS_REC_QS] = q0 + 1e-4 * sin(2.0 * HS_PI * f * t);
  }
  double rms[2], flow;
  long rows;
  hs_record_standstill(&r, 0.2, rms, &flow, &rows);
  /* standstill rows: the last halves of t in [0.2, 0.4) and [0.7, 0.999]: [0.3, 0.4)
   * (100 rows, 8 periods) and [0.85, 0.999] (150 rows, 12 periods): whole periods, so
   * sin^2 averages to exactly 1/2 and sin to 0 */
  assert_int_equal(rows, 250);
  assert_rel(rms[0], A / sqrt(2.0), 1e-9, 0.0);
  assert_true(fabs(rms[1]) < 1e-12);
  assert_rel(flow, q0, 1e-9, 0.0);
  /* never at rest long enough: NaN */
  hs_record_standstill(&r, 2.0, rms, &flow, &rows);
  assert_true(isnan(rms[0]) && isnan(rms[1]) && isnan(flow));
  assert_int_equal(rows, 0);
  free(r.data);
}

static void run_preset(const char *name, hs_experiment_params *p, hs_experiment **e,
                       hs_summary *s) {
  hs_error err = {0};
  int rc = hs_experiment_create(p, e, &err);
  if (rc) print_error("%s: create: %s\n", name, err.msg);
  assert_int_equal(rc, HS_OK);
  rc = hs_experiment_run(*e, &err);
  if (rc) print_error("%s: run: %s\n", name, err.msg);
  assert_int_equal(rc, HS_OK);
  hs_experiment_summary(*e, s);
}

/* arm-step over 3 s settles: at standstill the commands hold still and the supply gives
 * the valves' null leakage only (over its default 0.8 s the integral action is still
 * unwinding the step, which the metric shows as 0.05 V on valve 2). */
static void test_standstill_settled(void **state) {
  (void)state;
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("arm-step", &p), HS_OK);
  p.solver.duration = 3.0;
  hs_experiment *e = NULL;
  hs_summary s;
  run_preset("arm-step", &p, &e, &s);
  print_message("arm-step at standstill: command RMS %.3g V, %.3g V; supply flow %.4g L/min "
                "(peak %.4g)\n", s.standstill_cmd_rms[0], s.standstill_cmd_rms[1],
                6e4 * s.standstill_supply_flow, 6e4 * s.peak_supply_flow);
  for (int i = 0; i < 2; ++i) {
    assert_true(isfinite(s.standstill_cmd_rms[i]));
    assert_true(s.standstill_cmd_rms[i] < 1e-3); /* V */
  }
  assert_true(s.standstill_supply_flow < 0.05 * s.peak_supply_flow);
  assert_true(isnan(s.cycles_late) && isnan(s.cut_rms_error));
  hs_experiment_free(&e);
}

/* The deboning cycle's results: recomputed from the record and the cycle's timing, and
 * the study's stored values are the summary's. */
static void test_cycle_summary(void **state) {
  (void)state;
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("deboning", &p), HS_OK);
  p.traj.cycle.count = 2;
  const hs_traj_cycle_params *c = &p.traj.cycle;
  const double P = c->pitch / c->conveyor_speed;
  p.solver.duration = p.traj.start_time + 2.0 * P + 0.05;
  hs_experiment *e = NULL;
  hs_summary s;
  run_preset("deboning", &p, &e, &s);
  const hs_record *r = hs_experiment_record(e);
  const hs_traj *tr = hs_experiment_traj(e);
  double sum = 0.0, dmax = 0.0;
  long n = 0;
  int late = 0;
  for (int k = 0; k < c->count; ++k) {
    /* the cut of cycle k: from the end of its approach for cut_time */
    const double t0 = p.traj.start_time + k * P + tr->cycle_t_approach, t1 = t0 + c->cut_time;
    double home = INFINITY;
    for (long i = 0; i < r->nrow; ++i) {
      const double *row = r->data + i * r->ncol, t = row[HS_REC_T];
      if (t >= t0 - 1e-9 && t <= t1 + 1e-9) {
        const double d = hypot(row[HS_REC_X_EE] - row[HS_REC_X_REF],
                               row[HS_REC_Y_EE] - row[HS_REC_Y_REF]);
        sum += d * d;
        dmax = fmax(dmax, d);
        ++n;
      }
      if (t >= p.traj.start_time + k * P - 1e-9 && t <= p.traj.start_time + (k + 1) * P + 1e-9)
        home = hypot(row[HS_REC_X_EE] - c->home[0], row[HS_REC_Y_EE] - c->home[1]);
    }
    if (!(home <= 1e-3)) ++late;
  }
  assert_true(n > 100);
  print_message("deboning, 2 cycles: cut RMS %.4g mm (recomputed %.4g), max %.4g mm (%.4g), "
                "%g late (%d)\n", 1e3 * s.cut_rms_error, 1e3 * sqrt(sum / (double)n),
                1e3 * s.cut_max_error, 1e3 * dmax, s.cycles_late, late);
  assert_rel(s.cut_rms_error, sqrt(sum / (double)n), 1e-12, 0.0);
  assert_rel(s.cut_max_error, dmax, 1e-12, 0.0);
  assert_true(s.cycles_late == (double)late);
  /* the summary's table (run --summary json) and the study's metrics hold these numbers */
  const int nm = hs_metric_count(), ns = hs_study_metric_count();
  double *v = malloc(sizeof(double) * (size_t)nm), *vs = malloc(sizeof(double) * (size_t)ns);
  assert_non_null(v);
  assert_non_null(vs);
  hs_summary_metrics(&s, v);
  hs_study_metrics_of(e, &s, NULL, vs);
  static const char *const names[] = {"cut_rms_error", "cut_max_error", "cycles_late"};
  const double want[] = {s.cut_rms_error, s.cut_max_error, s.cycles_late};
  for (int k = 0; k < 3; ++k) {
    const int i = hs_metric_index(names[k]), j = hs_study_metric_index(names[k]);
    assert_true(i >= 0 && j >= 0);
    assert_true(v[i] == want[k]);
    assert_true(vs[j] == want[k]);
  }
  free(v);
  free(vs);
  hs_experiment_free(&e);
}

/* The sizing sweep's chatter (issue 18): line-full with 2.5e-5 m^3/rad actuators (the
 * papers' 4e-5) limit-cycled at ~80 Hz at standstill (valve 1 2.45 V RMS, 10.9 L/min
 * drawn for nothing) with paper 000's joint PD tuned for 4e-5; scaled with the
 * displacement (control.gain_displacement_m3_rad) it settles: the valves' null flow only.
 * The preset (its LQG in charge of joint 1) settles too; the PD put back at paper 000's
 * joint-1 gains is what the scaling is for. */
static void test_small_actuator_settles(void **state) {
  (void)state;
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("line-full", &p), HS_OK);
  for (int i = 0; i < 2; ++i) p.plant.actuator[i].displacement = 2.5e-5;
  hs_experiment *e = NULL;
  hs_summary s;
  for (int pd = 0; pd < 2; ++pd) {
    if (pd) {
      p.control.joint[0].kp = 18.0;
      p.control.joint[0].td = 0.042;
    }
    run_preset("line-full", &p, &e, &s);
    print_message("line-full%s, D_M 2.5e-5 m^3/rad: at standstill valve 1 %.3g V RMS, %.4g "
                  "L/min; path error %.4g mm, energy %.4g J\n", pd ? " with joint 1's PD" : "",
                  s.standstill_cmd_rms[0], 6e4 * s.standstill_supply_flow, 1e3 * s.max_dev,
                  s.hydraulic_energy);
    assert_true(s.standstill_cmd_rms[0] < 0.01); /* V */
    assert_true(s.standstill_supply_flow < 1e-6 / 60.0 * 100.0); /* < 0.1 L/min */
    assert_true(s.max_dev < 1e-3);
    hs_experiment_free(&e);
  }
  /* the same with the gains as given reproduces the limit cycle the metric shows */
  p.control.gain_displacement = 0.0;
  run_preset("line-full", &p, &e, &s);
  print_message("  gains as given: valve 1 %.3g V RMS, %.4g L/min\n", s.standstill_cmd_rms[0],
                6e4 * s.standstill_supply_flow);
  assert_true(s.standstill_cmd_rms[0] > 0.5);
  hs_experiment_free(&e);
}

/* A design that cannot be made at the period: line-full's LQG with joint 1's PD put back
 * at paper 000's gains (kp 18 V/rad, Td 42 ms; the preset hands joint 1 to the LQG) and
 * held for 2 ms leaves the sampled closed loop with a multiplier outside the unit circle
 * at ~66 Hz (the run would limit-cycle); refused naming control.sample_period_s. The same
 * at 1 ms is stable and runs; the preset itself runs at 2 ms. */
static void test_refused_at_period(void **state) {
  (void)state;
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("line-full", &p), HS_OK);
  p.control.joint[0].kp = 18.0;
  p.control.joint[0].td = 0.042;
  p.control.sample_period = 2e-3;
  hs_experiment *e = NULL;
  hs_error err = {0};
  assert_int_equal(hs_experiment_create(&p, &e, &err), HS_EINVAL);
  assert_null(e);
  print_message("refused: %s\n", err.msg);
  assert_non_null(strstr(err.msg, "control.sample_period_s"));
  /* the linearisation itself confirms it, independently of the check's reading: a
   * multiplier outside the unit circle */
  hs_linear *l = NULL;
  assert_int_equal(hs_linearize_experiment(&p, 0.0, 1, &l, &err), HS_OK);
  const int n = l->nx;
  hs_mode *md = malloc(sizeof *md * (size_t)n);
  int nm = 0;
  assert_int_equal(hs_linear_modes(l, md, &nm, &err), HS_OK);
  int outside = 0;
  for (int k = 0; k < nm; ++k) outside += isfinite(md[k].re) && exp(md[k].re * l->ts) > 1.0 + 1e-9;
  assert_true(outside > 0);
  free(md);
  hs_linear_free(&l);
  p.control.sample_period = 1e-3;
  assert_int_equal(hs_experiment_create(&p, &e, &err), HS_OK);
  hs_experiment_free(&e);
  assert_int_equal(hs_experiment_preset("line-full", &p), HS_OK);
  p.control.sample_period = 2e-3;
  assert_int_equal(hs_experiment_create(&p, &e, &err), HS_OK);
  hs_experiment_free(&e);
  /* the command line: exit 2, the key named, no record written */
  const char *bin = getenv("HSCARA_BIN");
  if (bin) {
    char dir[] = "/tmp/hscara-margins-XXXXXX", cmd[4600], path[4200];
    assert_non_null(mkdtemp(dir));
    snprintf(cmd, sizeof cmd, "'%s/hscara' run line-full -q -o %s --name x --set "
             "control.sample_period_s=2e-3 --set control.joint1.kp=18 --set control.joint1.td_s=0.042 "
             "2>%s/err.txt", bin, dir, dir);
    const int st = system(cmd);
    assert_true(WIFEXITED(st) && WEXITSTATUS(st) == 2);
    snprintf(path, sizeof path, "%s/err.txt", dir);
    FILE *f = fopen(path, "r");
    assert_non_null(f);
    char line[1024] = "";
    assert_non_null(fgets(line, sizeof line, f));
    fclose(f);
    assert_non_null(strstr(line, "control.sample_period_s"));
    snprintf(path, sizeof path, "%s/x.csv", dir);
    assert_int_not_equal(access(path, F_OK), 0);
    remove(path);
    snprintf(path, sizeof path, "%s/err.txt", dir);
    remove(path);
    rmdir(dir);
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_continuous_textbook_margins),
      cmocka_unit_test(test_standstill_synthetic),
      cmocka_unit_test(test_standstill_settled),
      cmocka_unit_test(test_cycle_summary),
      cmocka_unit_test(test_small_actuator_settles),
      cmocka_unit_test(test_refused_at_period),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
