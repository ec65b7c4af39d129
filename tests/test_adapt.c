/* Measured loads (issue 18, robustness goals): the knife force sensor reads the force it is
 * given within its configured delay and noise (mean and standard deviation against the
 * configured values); its reading, fed to the cut's feed-forward, holds the deboning cut
 * under a force the controller's model does not have; the load cell's weighing and the
 * payload estimate adopted inside one planned move recover a payload the controller was
 * not told (independent truth: the plant's value); bad keys are refused naming them. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "hscara/hscara.h"
#include "testutil.h"

/* ---- the instrument alone ---- */

/* A known force f(t) = 40 N + 200 N/s t (a ramp, so a wrong delay shows as a bias) read at
 * 1 kHz with 2 ms latency and 3 N noise through 1 s at a 10 us call period: the error
 * against f(t_new - latency) has mean 0 and standard deviation 3 N within their sampling
 * error; readings are held between samples. */
static void test_force_sensor_statistics(void **state) {
  (void)state;
  hs_sense_params sp;
  hs_sense_params_default(&sp);
  sp.force_rate = 1000.0;
  sp.force_latency = 2e-3;
  sp.force_noise = 3.0;
  sp.seed = 7;
  hs_twist_sensor fs;
  hs_error err = {0};
  const double h = 1e-5;
  assert_int_equal(hs_force_sensor_init(&fs, &sp, h, &err), HS_OK);
  double sum = 0.0, sum2 = 0.0, held = NAN;
  long n = 0, calls = (long)(1.0 / h);
  for (long i = 0; i <= calls; ++i) {
    const double t = (double)i * h;
    double r;
    int valid;
    const int fresh = hs_twist_sensor_sample(&fs, t, 40.0 + 200.0 * t, &r, &valid);
    if (!fresh) {
      if (valid) assert_true(r == held); /* held between samples */
      continue;
    }
    held = r;
    if (t < sp.force_latency + 1e-3) continue; /* before the delay line is full */
    const double e = r - (40.0 + 200.0 * (t - sp.force_latency));
    sum += e;
    sum2 += e * e;
    ++n;
  }
  const double mean = sum / (double)n, sd = sqrt(sum2 / (double)n - mean * mean);
  print_message("force sensor: %ld samples, error mean %.4f N, std %.4f N (configured 0, 3 N)\n",
                n, mean, sd);
  assert_true(labs(n - 997) <= 2);                    /* 1 kHz over ~1 s */
  assert_true(fabs(mean) < 4.0 * 3.0 / sqrt((double)n)); /* 4 standard errors */
  assert_true(fabs(sd - 3.0) < 4.0 * 3.0 / sqrt(2.0 * (double)n));
  hs_twist_sensor_free(&fs);
}

/* ---- in the loop ---- */

static void run(const hs_experiment_params *p, hs_summary *s, hs_loop_learn_info *info) {
  hs_experiment *e = NULL;
  hs_error err = {0};
  int rc = hs_experiment_create(p, &e, &err);
  if (rc) print_message("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  rc = hs_experiment_run(e, &err);
  if (rc) print_message("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  hs_experiment_summary(e, s);
  if (info && hs_experiment_learn_info(e, info) != 0) memset(info, 0, sizeof *info);
  hs_experiment_free(&e);
}

static void deboning(hs_experiment_params *p, int cycles) {
  assert_int_equal(hs_experiment_preset("deboning", p), HS_OK);
  p->traj.cycle.count = cycles;
  p->solver.duration = p->traj.start_time + cycles * 0.6 + 0.05;
}

/* A 100 N cut the controller's model does not have (control.model.cut_force_N = 0): 11 mm
 * of cut RMS without a sensor; the knife force sensor's reading in the feed-forward takes
 * it below the goal's 0.5 mm, no cycle late, from the first cut on. */
static void test_force_sensor_lifts_unknown_cut(void **state) {
  (void)state;
  hs_experiment_params p;
  deboning(&p, 2);
  p.traj.cycle.cut_force = 100.0;
  p.control.model.cut_force = 0.0;
  hs_summary s0, s1;
  run(&p, &s0, NULL);
  p.sense.force_rate = 1000.0;
  p.sense.force_latency = 1e-3;
  p.sense.force_noise = 1.0;
  run(&p, &s1, NULL);
  print_message("unknown 100 N cut: cut RMS %.3f mm without the sensor, %.3f mm with it, "
                "%g / %g cycles late\n", 1e3 * s0.cut_rms_error, 1e3 * s1.cut_rms_error,
                s0.cycles_late, s1.cycles_late);
  assert_true(s0.cut_rms_error > 5e-3);
  assert_true(s1.cut_rms_error < 0.5e-3);
  assert_true(s1.cycles_late == 0.0);
}

static void line(hs_experiment_params *p, double plant_payload) {
  assert_int_equal(hs_experiment_preset("line-full", p), HS_OK);
  p->plant.arm.payload_mass = plant_payload;     /* the part is heavier or lighter ... */
  p->control.model.plant.arm.payload_mass = 5.0; /* ... than the controller believes */
}

/* The load cell's weighing (0.02 kg noise) lets the plan carry the part's real mass: the
 * line within 1 mm with the part 20 % heavier or lighter than the model (14-16 mm
 * without). */
static void test_load_cell_lifts_payload(void **state) {
  (void)state;
  const double m[2] = {6.0, 4.0};
  for (int i = 0; i < 2; ++i) {
    hs_experiment_params p;
    line(&p, m[i]);
    hs_summary s0, s1;
    run(&p, &s0, NULL);
    p.sense.load_cell = 1;
    p.sense.load_cell_noise = 0.02;
    run(&p, &s1, NULL);
    print_message("line, plant payload %g kg (model 5 kg): max path error %.3f mm without, "
                  "%.3f mm with the load cell\n", m[i], 1e3 * s0.max_dev,
                  1e3 * s1.max_dev);
    assert_true(s0.max_dev > 5e-3);
    assert_true(s1.max_dev < 1e-3);
  }
}

/* The payload estimate adopted inside the line's single move (control.rls.adopt_after_s)
 * recovers the plant's payload within 2 % from that one planned move. */
static void test_rls_in_move_recovers_payload(void **state) {
  (void)state;
  const double m[2] = {5.5, 4.0};
  for (int i = 0; i < 2; ++i) {
    hs_experiment_params p;
    line(&p, m[i]);
    p.control.rls.enabled = 1;
    p.control.rls.adopt_after = 0.04;
    hs_summary s;
    hs_loop_learn_info info;
    run(&p, &s, &info);
    print_message("line, plant payload %g kg: estimate %.4f kg after one move (%ld updates), "
                  "max path error %.3f mm\n", m[i], info.payload_estimate, info.rls_updates,
                  1e3 * s.max_dev);
    assert_true(info.rls);
    assert_true(fabs(info.payload_estimate - m[i]) < 0.02 * m[i]);
  }
}

/* ---- the feed-forward's opening for an underlapped valve ---- */

/* The opening hs_ff_opening_lapped gives for a load flow, put through the valve's own flow
 * law (hs_valve_flows, the plant's four lands), passes that flow: inside the underlap, where
 * all four lands are open, and beyond it on either side. */
static void test_lapped_opening_inverts_the_valve(void **state) {
  (void)state;
  hs_valve_params vp;
  hs_valve_params_default(&vp);
  vp.underlap = 0.02;
  hs_valve v;
  hs_error err = {0};
  assert_int_equal(hs_valve_init(&v, &vp, "valve1", &err), HS_OK);
  const double ps = 20.8e6, pt = 0.1e6;
  const double pab[3][2] = {{10e6, 10e6}, {14e6, 6e6}, {5e6, 13e6}};
  const double frac[7] = {-0.5, -0.03, -0.005, 0.0, 0.004, 0.03, 0.6}; /* of the flow at x = 1 */
  for (int c = 0; c < 3; ++c)
    for (int k = 0; k < 7; ++k) {
      double qa1, qb1;
      hs_valve_flows(&v, 1.0, ps, pt, pab[c][0], pab[c][1], &qa1, &qb1);
      const double q = frac[k] * 0.5 * (qa1 - qb1);
      const double x = hs_ff_opening_lapped(v.k_land, vp.underlap, q, ps, pt, pab[c][0], pab[c][1]);
      double qa, qb;
      hs_valve_flows(&v, x, ps, pt, pab[c][0], pab[c][1], &qa, &qb);
      const double got = 0.5 * (qa - qb);
      assert_true(fabs(got - q) <= 1e-9 * fabs(0.5 * (qa1 - qb1)));
    }
  /* no underlap: the critically lapped opening */
  assert_true(hs_ff_opening_lapped(v.k_land, 0.0, 1e-4, ps, pt, 9e6, 9e6) ==
              hs_ff_opening(v.k_land, 1e-4, ps, pt, 9e6, 9e6));
}

/* ---- refused, naming the key ---- */
static void test_bad_keys(void **state) {
  (void)state;
  hs_experiment_params p;
  deboning(&p, 1);
  p.sense.force_rate = -1.0;
  hs_test_expect_create_error(&p, "sense.force.rate_Hz");
  deboning(&p, 1);
  p.sense.force_rate = 1000.0;
  p.sense.force_latency = 20.0;
  hs_test_expect_create_error(&p, "sense.force.latency_s");
  deboning(&p, 1);
  p.sense.force_rate = 1000.0;
  p.sense.force_noise = -1.0;
  hs_test_expect_create_error(&p, "sense.force.noise_N");
  deboning(&p, 1);
  p.sense.force_rate = 1000.0;
  p.control.force_crossover = 600.0; /* above half the sensor's rate */
  hs_test_expect_create_error(&p, "control.force.crossover_Hz");
  deboning(&p, 1);
  p.sense.load_cell_noise = -0.1;
  hs_test_expect_create_error(&p, "sense.load_cell.noise_kg");
  deboning(&p, 1);
  p.sense.load_cell = 1;
  p.control.rls.enabled = 1; /* two sources of the payload */
  hs_test_expect_create_error(&p, "sense.load_cell.enabled");
  deboning(&p, 1);
  p.control.rls.enabled = 1;
  p.control.rls.adopt_after = -1.0;
  hs_test_expect_create_error(&p, "control.rls.adopt_after_s");
  line(&p, 5.0);
  p.sense.force_rate = 1000.0; /* no cut on a line */
  hs_test_expect_create_error(&p, "sense.force.rate_Hz");
  line(&p, 5.0);
  p.control.motion.ff_gain[0] = p.control.motion.ff_gain[1] = 0.0;
  p.control.motion.precomp = HS_PRECOMP_NONE;
  p.control.motion.damping.enabled = 0;
  p.control.motion.camera_crossover = 0.0;
  p.sense.load_cell = 1; /* nothing to feed */
  hs_test_expect_create_error(&p, "sense.load_cell.enabled");
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_force_sensor_statistics),
      cmocka_unit_test(test_force_sensor_lifts_unknown_cut),
      cmocka_unit_test(test_load_cell_lifts_payload),
      cmocka_unit_test(test_rls_in_move_recovers_payload),
      cmocka_unit_test(test_lapped_opening_inverts_the_valve),
      cmocka_unit_test(test_bad_keys),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
