/* Feed-forward, estimator and damping against independent truths: feed-forward alone
 * (no feedback at all) tracks a slow line on a rigid support within a stated error; the
 * opening it commands passes the requested flow through the valve model's own lands; the
 * LQR gain equals the closed form of a double integrator; the eigenvalue solver finds
 * known roots; the designed loops are stable; the twist estimate follows the plant's
 * twist; the twist sensor samples, delays and holds; every key is validated. */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "hscara/damping.h"
#include "hscara/hscara.h"
#include "hscara/motion.h"
#include "testutil.h"

static double max_path_error(const hs_experiment_params *p, double *final_err) {
  hs_experiment *e = hs_test_run_experiment(p);
  const hs_record *r = hs_experiment_record(e);
  double worst = 0.0;
  for (long k = 0; k < r->nrow; ++k) {
    const double *row = r->data + k * r->ncol;
    worst = fmax(worst, hypot(row[HS_REC_X_EE] - row[HS_REC_X_REF], row[HS_REC_Y_EE] - row[HS_REC_Y_REF]));
  }
  hs_summary s;
  hs_experiment_summary(e, &s);
  if (final_err) *final_err = s.final_error_pos;
  hs_experiment_free(&e);
  return worst;
}

/* Stated requirement: on a rigid support, with every feedback gain zero, flow feed-forward
 * alone moves the arm along paper 000's line at 0.5 m/s (a 0.94 s quintic move) within 1 mm
 * of the reference (0.2 % of the path): it inverts the valve's flow law at the measured
 * pressures, so only the valve's lag (undone to first order by the lead) and the
 * inverse dynamics' neglected terms remain. Without it the arm does not move. */
static void test_ff_alone_tracks_slow_move(void **state) {
  (void)state;
  hs_experiment_params p;
  hs_experiment_preset("line-conventional", &p);
  p.plant.column.segments = 0;
  p.traj.line.speed = 0.5;
  p.solver.duration = 1.2;
  for (int i = 0; i < 2; ++i) {
    p.control.joint[i].kp = 0.0;
    p.control.joint[i].td = 0.0;
    p.control.motion.ff_gain[i] = 1.0;
  }
  double fin;
  assert_true(max_path_error(&p, &fin) <= 1e-3);
  assert_true(fin <= 1e-3);
  for (int i = 0; i < 2; ++i) p.control.motion.ff_gain[i] = 0.0;
  assert_true(max_path_error(&p, &fin) > 0.4);
}

/* The opening passes the requested load flow (Q_A - Q_B)/2 through hs_valve_flows' lands. */
static void test_ff_opening_passes_flow(void **state) {
  (void)state;
  hs_plant_params pp;
  hs_plant_params_default(&pp);
  hs_model *m = NULL;
  assert_int_equal(hs_model_create(&pp, &m, NULL), HS_OK);
  const hs_valve *v = &m->valve[0];
  uint64_t seed = 7;
  int tested = 0;
  for (int k = 0; k < 2000; ++k) {
    const double pa = hs_test_uniform(&seed, 1e6, 20e6), pb = hs_test_uniform(&seed, 1e6, 20e6);
    const double q = hs_test_uniform(&seed, -4e-4, 4e-4);
    const double x = hs_ff_opening(v->k_land, q, m->p_supply, m->p_tank, pa, pb);
    const double din = q >= 0.0 ? m->p_supply - pa : pa - m->p_tank;
    const double dout = q >= 0.0 ? pb - m->p_tank : m->p_supply - pb;
    if (fabs(x) >= 1.0 || din < 0.3e6 || dout < 0.3e6) continue; /* clipped or floored */
    double qa, qb;
    hs_valve_flows(v, x, m->p_supply, m->p_tank, pa, pb, &qa, &qb);
    assert_rel(0.5 * (qa - qb), q, 1e-9, 1e-12);
    ++tested;
  }
  assert_true(tested > 500);
  hs_model_free(&m);
}

/* LQR of theta'' = b u with cost q1 theta^2 + q2 theta'^2 + R u^2 (q1 = (r/e)^2,
 * q2 = (r/v)^2, R = 1/u_m^2), the other states decoupled and stable: for theta'' = u' the
 * gain is K' = [sqrt(q1/R'), sqrt(q2/R' + 2 sqrt(q1/R'))] (the double integrator's closed
 * form, Anderson & Moore 1990), and u' = b u makes R' = R/b^2 and K = K'/b. */
static void test_lqr_double_integrator(void **state) {
  (void)state;
  hs_j1_model lm;
  memset(&lm, 0, sizeof lm);
  const double b = 50.0;
  for (int i = 0; i < HS_J1_NSTATE; ++i) lm.A[i][i] = -5.0;
  lm.A[HS_J1_THETA][HS_J1_THETA] = 0.0;
  lm.A[HS_J1_DTHETA][HS_J1_DTHETA] = 0.0;
  lm.A[HS_J1_THETA][HS_J1_DTHETA] = 1.0;
  lm.B[HS_J1_DTHETA] = b;
  lm.k = 1000.0;
  lm.jc = 1.0;
  lm.ja = 1.0;
  lm.r_ee = 0.8;
  lm.tau_v = 0.004;
  lm.u_rated = 3.2;
  hs_damping_params dp;
  hs_damping_params_default(&dp);
  dp.ee_tol = 0.01;
  dp.ee_rate_tol = 0.5;
  dp.command_max = 1.0;
  /* no PD (kp = 0): the regulator on the plant alone; at 0.1 ms the sampled design is the
   * continuous one within the 1 % asked */
  const hs_j1_pd pd = {0.0, 0.0, 0.0};
  hs_lqg g;
  assert_int_equal(hs_lqg_design(&lm, &pd, &dp, 1e-4, 0, &g, NULL), HS_OK);
  const double *K = g.K;
  const double q1 = pow(lm.r_ee / dp.ee_tol, 2), q2 = pow(lm.r_ee / dp.ee_rate_tol, 2);
  const double R = 1.0 / (dp.command_max * dp.command_max), Rp = R / (b * b);
  const double k1 = sqrt(q1 / Rp) / b, k2 = sqrt(q2 / Rp + 2.0 * sqrt(q1 / Rp)) / b;
  assert_rel(K[HS_J1_THETA], k1, 0.01, 0.0);
  assert_rel(K[HS_J1_DTHETA], k2, 0.01, 0.0);
}

/* Eigenvalues of the companion matrix of (s + 1)(s + 20)(s^2 + 2 s + 101)(s + 300). */
static void test_eigenvalues(void **state) {
  (void)state;
  const double complex roots[5] = {-1.0, -20.0, -1.0 + 10.0 * I, -1.0 - 10.0 * I, -300.0};
  double complex c[6] = {1.0, 0, 0, 0, 0, 0}; /* monic, highest first */
  for (int r = 0; r < 5; ++r)
    for (int k = r + 1; k >= 1; --k) c[k] -= roots[r] * c[k - 1];
  double A[25] = {0};
  for (int j = 0; j < 5; ++j) A[j] = -creal(c[j + 1]);
  for (int i = 1; i < 5; ++i) A[i * 5 + i - 1] = 1.0;
  double er[5], ei[5];
  assert_int_equal(hs_eig_all(A, 5, er, ei), HS_OK);
  for (int r = 0; r < 5; ++r) {
    double best = INFINITY;
    for (int i = 0; i < 5; ++i) best = fmin(best, cabs(er[i] + I * ei[i] - roots[r]));
    assert_true(best < 1e-8 * (1.0 + cabs(roots[r])));
  }
  double lr, li;
  assert_int_equal(hs_eig_near(A, 5, 0.0, 9.0, &lr, &li), HS_OK);
  assert_true(cabs(lr + I * li - roots[2]) < 1e-9);
}

/* At the line's start pose: the PD loop leaves the twist mode lightly damped; the
 * sampled LQG (regulator and current estimator, at 10 us and at 1 ms) is stable on the
 * model and damps the mode well. */
static void test_damping_design_on_plant(void **state) {
  (void)state;
  hs_experiment_params p;
  hs_experiment_preset("line-optimal", &p); /* paper 000's PD on joint 1 */
  hs_model *m = NULL;
  assert_int_equal(hs_model_create(&p.plant, &m, NULL), HS_OK);
  hs_arm arm = m->arm;
  double a0[2], th[2];
  hs_arm_base_point(&arm, 0.0, a0);
  const double loc[2] = {p.traj.line.start[0] - a0[0], p.traj.line.start[1] - a0[1]};
  hs_arm_ik(&arm, loc, 1, th);
  hs_j1_model lm;
  hs_j1_pd pd1;
  hs_pid_j1_pd(&p.control.joint[0], &pd1);
  assert_int_equal(hs_j1_model_build(m, &pd1, th, &lm, NULL), HS_OK);
  double w, z;
  assert_int_equal(hs_j1_twist_mode(&lm, &w, &z), HS_OK);
  assert_true(z < 0.15);
  const double hs[2] = {1e-5, 1e-3};
  for (int c = 0; c < 2; ++c) {
    hs_lqg g;
    assert_int_equal(hs_lqg_design(&lm, &pd1, &p.control.motion.damping, hs[c], 0, &g, NULL),
                     HS_OK);
    double zslow = NAN, wslow = INFINITY;
    for (int i = 0; i < g.n; ++i) {
      assert_true(hypot(g.mu_re[i], g.mu_im[i]) < 1.0);
      assert_true(hypot(g.nu_re[i], g.nu_im[i]) < 1.0);
      const double complex s = clog(g.mu_re[i] + I * g.mu_im[i]) / hs[c];
      if (cimag(s) > 1e-3 * cabs(s) && cabs(s) < wslow) {
        wslow = cabs(s);
        zslow = -creal(s) / cabs(s);
      }
    }
    printf("  h %g s: PD twist mode %.3g Hz, zeta %.3f; with the LQG %.3g Hz, zeta %.3f\n",
           hs[c], w / (2.0 * HS_PI), z, wslow / (2.0 * HS_PI), zslow);
    assert_true(zslow > 3.0 * z);
  }
  hs_model_free(&m);
}

/* The twist estimate follows the plant's twist: within 0.1 deg over the planned move with
 * the camera's bias correction on (line-full). */
static void test_twist_estimate(void **state) {
  (void)state;
  hs_experiment_params p;
  hs_experiment_preset("line-full", &p);
  p.solver.duration = 0.6;
  hs_experiment *e = NULL;
  assert_int_equal(hs_experiment_create(&p, &e, NULL), HS_OK);
  assert_int_equal(hs_experiment_run(e, NULL), HS_OK);
  const hs_record *r = hs_experiment_record(e);
  double worst = 0.0, peak = 0.0;
  for (long k = 0; k < r->nrow; ++k) {
    const double *row = r->data + k * r->ncol;
    worst = fmax(worst, fabs(row[HS_REC_TWIST_EST] - row[HS_REC_TWIST]));
    peak = fmax(peak, fabs(row[HS_REC_TWIST]));
  }
  assert_true(peak > 2.0 * HS_DEG);
  assert_true(worst < 0.1 * HS_DEG);
  hs_experiment_free(&e);
}

/* A 1 kHz twist sensor with 3 ms latency reads the true twist 3 ms late, held between
 * samples, with the stated noise. */
static void test_twist_sensor(void **state) {
  (void)state;
  hs_sense_params sp;
  hs_sense_params_default(&sp);
  sp.twist_rate = 1000.0;
  sp.twist_latency = 3e-3;
  hs_twist_sensor ts;
  const double h = 1e-5;
  assert_int_equal(hs_twist_sensor_init(&ts, &sp, h, NULL), HS_OK);
  double last_sample = -1.0, reading = 0.0;
  int valid = 0, n_new = 0;
  for (long k = 0; k <= 20000; ++k) {
    const double t = (double)k * h, phi = sin(20.0 * t);
    int fresh = hs_twist_sensor_sample(&ts, t, phi, &reading, &valid);
    if (fresh) {
      ++n_new;
      last_sample = t;
      if (t > 3e-3) assert_rel(reading, sin(20.0 * (t - 3e-3)), 1e-6, 1e-6);
    }
    if (valid) assert_rel(reading, t >= 3e-3 ? sin(20.0 * (last_sample - 3e-3)) : 0.0, 1e-6, 1e-6);
  }
  assert_int_equal(n_new, 201);
  hs_twist_sensor_free(&ts);
  /* noise: the sample standard deviation of a constant twist */
  sp.twist_latency = 0.0;
  sp.twist_noise = 1e-4;
  assert_int_equal(hs_twist_sensor_init(&ts, &sp, h, NULL), HS_OK);
  double s1 = 0.0, s2 = 0.0;
  int cnt = 0;
  for (long k = 0; k < 1000000; ++k)
    if (hs_twist_sensor_sample(&ts, (double)k * h, 0.0, &reading, &valid)) {
      s1 += reading;
      s2 += reading * reading;
      ++cnt;
    }
  assert_rel(sqrt(s2 / cnt - (s1 / cnt) * (s1 / cnt)), 1e-4, 0.05, 0.0);
  hs_twist_sensor_free(&ts);
}


static void test_motion_keys(void **state) {
  (void)state;
  hs_experiment_params p;
  hs_experiment_preset("line-ff", &p);
  p.control.motion.ff_gain[1] = 3.0;
  hs_test_expect_create_error(&p, "control.ff.joint2_gain");
  hs_experiment_preset("line-precomp", &p);
  p.plant.column.segments = 0;
  hs_test_expect_create_error(&p, "control.precomp.mode");
  hs_experiment_preset("line-lqg", &p);
  p.plant.column.segments = 0;
  hs_test_expect_create_error(&p, "control.damping.enabled");
  hs_experiment_preset("arm-step", &p);
  p.control.motion.ff_gain[0] = 1.0;
  hs_test_expect_create_error(&p, "Cartesian");
  hs_experiment_preset("line-full", &p);
  p.control.motion.camera_crossover = 3.0; /* above a tenth of the damped ~24 Hz mode */
  hs_test_expect_create_error(&p, "control.estimator.camera_crossover_Hz");
  hs_experiment_preset("line-full", &p);
  p.control.motion.sensor_crossover = 1.0; /* no twist sensor fitted */
  hs_test_expect_create_error(&p, "sense.twist.rate_Hz");
  hs_experiment_preset("line-full", &p);
  p.sense.twist_rate = -1.0;
  hs_test_expect_create_error(&p, "sense.twist.rate_Hz");
  hs_experiment_preset("line-full", &p);
  p.sense.twist_rate = 1000.0;
  p.sense.twist_latency = 20.0;
  hs_test_expect_create_error(&p, "sense.twist.latency_s");
  hs_experiment_preset("line-full", &p);
  p.sense.twist_rate = 1000.0;
  p.control.motion.sensor_crossover = 600.0; /* above half the sensor's rate */
  hs_test_expect_create_error(&p, "control.estimator.sensor_crossover_Hz");
  hs_experiment_preset("line-lqg", &p);
  p.control.motion.damping.ee_tol = 0.0;
  hs_test_expect_create_error(&p, "control.damping.ee_tol_m");
  hs_experiment_preset("line-precomp", &p);
  p.control.motion.precomp = (hs_precomp_mode)5;
  hs_test_expect_create_error(&p, "control.precomp.mode");
  hs_experiment_preset("line-ff", &p); /* the motion controllers are sampled designs */
  p.control.evaluation = HS_EVAL_CONTINUOUS;
  hs_test_expect_create_error(&p, "control.evaluation");
}

/* The deboning cut at 2 ms control (issue 18: the presets at 1 and 2 kHz): a command held
 * over the period h acts on average h / 2 late, and the cut's RMS error grows with that lag
 * (0.58 mm at 2 ms against the 0.5 mm goal, 0.05 mm at 10 us). control.ff.hold_lead reads
 * the feed-forward h / 2 (plus control.delay_s) further ahead; it brings the cut within the
 * goal at 2 ms, and with an extra one-period delay as well (0.067 and 0.096 mm measured
 * against 0.58 and 1.76 without). The truth: the goal's 0.5 mm, and the same runs without
 * the key above it. */
static double deboning_cut_rms(double h, double delay, int hold_lead) {
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("deboning", &p), HS_OK);
  p.control.sample_period = h;
  p.control.delay = delay;
  p.control.motion.ff_hold_lead = hold_lead;
  hs_experiment *e = hs_test_run_experiment(&p);
  hs_summary s;
  hs_experiment_summary(e, &s);
  hs_experiment_free(&e);
  return s.cut_rms_error;
}

static void test_ff_hold_lead_2ms(void **state) {
  (void)state;
  const double off = deboning_cut_rms(2e-3, 0.0, 0), on = deboning_cut_rms(2e-3, 0.0, 1);
  const double off_d = deboning_cut_rms(2e-3, 2e-3, 0), on_d = deboning_cut_rms(2e-3, 2e-3, 1);
  printf("  2 ms: cut RMS %.4f mm, with hold_lead %.4f mm; one period of delay %.4f / %.4f mm\n",
         off * 1e3, on * 1e3, off_d * 1e3, on_d * 1e3);
  assert_true(off > 0.5e-3);
  assert_true(on <= 0.5e-3);
  assert_true(off_d > 0.5e-3 && on_d <= 0.5e-3);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_ff_alone_tracks_slow_move),
      cmocka_unit_test(test_ff_opening_passes_flow),
      cmocka_unit_test(test_lqr_double_integrator),
      cmocka_unit_test(test_eigenvalues),
      cmocka_unit_test(test_damping_design_on_plant),
      cmocka_unit_test(test_twist_estimate),
      cmocka_unit_test(test_twist_sensor),
      cmocka_unit_test(test_motion_keys),
      cmocka_unit_test(test_ff_hold_lead_2ms),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
