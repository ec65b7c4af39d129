/* Sensors: quantisation step, camera latency and frame rate on known signals, noise
 * statistics, reproducibility of the seeded streams. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "hscara/hscara.h"
#include "testutil.h"

static const double zero2[2] = {0.0, 0.0};

static void init(hs_sensors *s, const hs_sense_params *p, double h) {
  hs_error err = {0};
  int rc = hs_sensors_init(s, p, h, &err);
  if (rc) print_error("init: %s\n", err.msg);
  assert_int_equal(rc, HS_OK);
}

static void test_encoder_quantisation(void **state) {
  (void)state;
  hs_sense_params p;
  hs_sense_params_default(&p);
  p.encoder_cpr[0] = 4096.0;
  p.encoder_cpr[1] = 1000.0;
  hs_sensors s;
  init(&s, &p, 1e-3);
  const double q[2] = {2.0 * HS_PI / 4096.0, 2.0 * HS_PI / 1000.0};
  double prev[2] = {NAN, NAN}, min_step[2] = {INFINITY, INFINITY}, max_err[2] = {0, 0};
  hs_sense_out o;
  for (int k = 0; k <= 200000; ++k) {
    double th = -1.0 + 2.0 * k / 200000.0;
    double theta[2] = {th, 0.37 * th};
    hs_sensors_sample(&s, 1e-3 * k, theta, zero2, zero2, zero2, &o);
    for (int i = 0; i < 2; ++i) {
      double r = o.theta_encoder[i];
      /* a reading is an integer number of counts */
      double n = r / q[i];
      assert_true(fabs(n - round(n)) < 1e-6);
      if (fabs(r - theta[i]) > max_err[i]) max_err[i] = fabs(r - theta[i]);
      if (!isnan(prev[i]) && r != prev[i] && fabs(r - prev[i]) < min_step[i])
        min_step[i] = fabs(r - prev[i]);
      prev[i] = r;
      assert_true(o.theta[i] == r); /* encoder is the default angle source */
    }
  }
  for (int i = 0; i < 2; ++i) {
    printf("  encoder %d: step %.6g rad (2 pi/cpr %.6g), max error %.6g rad\n", i + 1,
           min_step[i], q[i], max_err[i]);
    assert_rel(min_step[i], q[i], 1e-9, 0.0);
    assert_true(max_err[i] <= 0.5 * q[i] * (1.0 + 1e-9));
  }
  hs_sensors_free(&s);
  /* ideal */
  hs_sense_params_default(&p);
  init(&s, &p, 1e-3);
  double th[2] = {0.123456789, -2.5};
  hs_sensors_sample(&s, 0.0, th, zero2, zero2, zero2, &o);
  assert_true(o.theta_encoder[0] == th[0] && o.theta_encoder[1] == th[1]);
  hs_sensors_free(&s);
}

static void signal(double t, double p[2]) {
  p[0] = 0.3 + 0.1 * sin(2.0 * HS_PI * 3.0 * t);
  p[1] = -0.2 + 0.05 * t;
}

/* Latency: the camera reports the signal at t - L (linear between samples: exact for
 * a multiple of h and for the linear y signal, O(h^2 f'') otherwise). */
static void check_latency(double L, double h, double tol) {
  hs_sense_params p;
  hs_sense_params_default(&p);
  p.camera_latency = L;
  hs_sensors s;
  init(&s, &p, h);
  hs_sense_out o;
  double max_err = 0.0, p0[2];
  signal(0.0, p0);
  for (int k = 0; k < 2000; ++k) {
    double t = h * k, ee[2], truth[2];
    signal(t, ee);
    hs_sensors_sample(&s, t, zero2, ee, zero2, zero2, &o);
    assert_true(o.camera_valid);
    if (t < L) {
      truth[0] = p0[0];
      truth[1] = p0[1];
    } else {
      signal(t - L, truth);
    }
    double e = fmax(fabs(o.ee_camera[0] - truth[0]), fabs(o.ee_camera[1] - truth[1]));
    if (e > max_err) max_err = e;
  }
  printf("  camera latency %.4g s at h = %.4g s: max error %.3g m\n", L, h, max_err);
  assert_true(max_err <= tol);
  hs_sensors_free(&s);
}

/* Ideal instruments (the default: exact encoders, no noise, a camera frame every sample
 * without latency) read the truth at every sample, with either angle source: the straight
 * path hs_sensors_sample takes for them returns what the general one does. */
static void test_ideal_reads_the_truth(void **state) {
  (void)state;
  for (int src = 0; src < 2; ++src) {
    hs_sense_params p;
    hs_sense_params_default(&p);
    p.angle_source = src ? HS_ANGLE_POTENTIOMETER : HS_ANGLE_ENCODER;
    hs_sensors s;
    init(&s, &p, 1e-4);
    assert_int_equal(s.ideal, 1);
    hs_sense_out o;
    for (int k = 0; k < 1000; ++k) {
      const double t = 1e-4 * k;
      const double th[2] = {sin(3.0 * t) - 0.25, 1.0 + 0.5 * cos(7.0 * t)};
      const double ee[2] = {0.4 + 0.1 * t, -0.3 * t};
      const double pa[2] = {1e5 + 3e7 * t, 2e6 - 1e3 * k}, pb[2] = {5e6, 7e6 + t};
      hs_sensors_sample(&s, t, th, ee, pa, pb, &o);
      for (int i = 0; i < 2; ++i) {
        assert_true(o.theta[i] == th[i] && o.theta_encoder[i] == th[i] && o.theta_pot[i] == th[i]);
        assert_true(o.pa[i] == pa[i] && o.pb[i] == pb[i]);
        assert_true(o.ee_camera[i] == ee[i]);
      }
      assert_int_equal(o.camera_new, 1);
      assert_int_equal(o.camera_valid, 1);
      /* the continuous reading between samples holds no noise either */
      hs_sense_out r;
      hs_sensors_read(&s, th, ee, &r);
      for (int i = 0; i < 2; ++i) assert_true(r.theta[i] == th[i] && r.ee_camera[i] == ee[i]);
    }
    hs_sensors_free(&s);
  }
  /* any imperfection leaves the straight path */
  hs_sense_params p;
  for (int c = 0; c < 6; ++c) {
    hs_sense_params_default(&p);
    if (c == 0) p.encoder_cpr[1] = 4096.0;
    if (c == 1) p.pot_noise[0] = 1e-4;
    if (c == 2) p.pressure_noise = 1e3;
    if (c == 3) p.camera_rate = 100.0;
    if (c == 4) p.camera_latency = 1e-3;
    if (c == 5) p.camera_noise = 1e-4;
    hs_sensors s;
    init(&s, &p, 1e-4);
    assert_int_equal(s.ideal, 0);
    hs_sensors_free(&s);
  }
}

static void test_camera_latency(void **state) {
  (void)state;
  check_latency(5e-3, 1e-3, 1e-14);
  /* between samples: h^2/8 max|x''| = 1e-6/8 * 0.1 (6 pi)^2 = 4.4e-6 */
  check_latency(5.5e-3, 1e-3, 5e-6);
  check_latency(0.0, 1e-3, 0.0);
}

/* Frame rate: 100 Hz frames while sampled every 1 ms: a new frame every 10 samples,
 * held in between. */
static void test_camera_rate(void **state) {
  (void)state;
  hs_sense_params p;
  hs_sense_params_default(&p);
  p.camera_rate = 100.0;
  hs_sensors s;
  init(&s, &p, 1e-3);
  hs_sense_out o;
  int frames = 0;
  double held[2] = {NAN, NAN};
  for (int k = 0; k < 1000; ++k) {
    double t = 1e-3 * k, ee[2];
    signal(t, ee);
    hs_sensors_sample(&s, t, zero2, ee, zero2, zero2, &o);
    if (k % 10 == 0) {
      assert_true(o.camera_new);
      assert_true(o.ee_camera[0] == ee[0] && o.ee_camera[1] == ee[1]);
      held[0] = ee[0];
      held[1] = ee[1];
      ++frames;
    } else {
      assert_false(o.camera_new);
      assert_true(o.ee_camera[0] == held[0] && o.ee_camera[1] == held[1]);
    }
  }
  assert_int_equal(frames, 100);
  hs_sensors_free(&s);
}

static void stats(const double *x, long n, double *mean, double *sd) {
  double m = 0.0, v = 0.0;
  for (long i = 0; i < n; ++i) m += x[i];
  m /= (double)n;
  for (long i = 0; i < n; ++i) v += (x[i] - m) * (x[i] - m);
  *mean = m;
  *sd = sqrt(v / (double)(n - 1));
}

#define NS 100000
static double buf[5][NS];

/* Noise: sample std within 2 % of the requested one (the standard error of a std from
 * 1e5 normal samples is 0.22 %), mean within 4 standard errors of 0. */
static void test_noise_std(void **state) {
  (void)state;
  hs_sense_params p;
  hs_sense_params_default(&p);
  p.camera_noise = 1e-3;
  p.pressure_noise = 2e4;
  p.pot_noise[0] = 5e-4;
  p.pot_noise[1] = 1e-3;
  p.angle_source = HS_ANGLE_POTENTIOMETER;
  p.seed = 7;
  hs_sensors s;
  init(&s, &p, 1e-3);
  hs_sense_out o;
  const double th[2] = {0.1, 0.2}, ee[2] = {0.5, 0.4}, pa[2] = {1e7, 2e7}, pb[2] = {3e6, 4e6};
  for (long k = 0; k < NS; ++k) {
    hs_sensors_sample(&s, 1e-3 * (double)k, th, ee, pa, pb, &o);
    buf[0][k] = o.ee_camera[0] - ee[0];
    buf[1][k] = o.ee_camera[1] - ee[1];
    buf[2][k] = o.pa[1] - pa[1];
    buf[3][k] = o.theta_pot[0] - th[0];
    buf[4][k] = o.theta[1] - th[1];
  }
  const double want[5] = {1e-3, 1e-3, 2e4, 5e-4, 1e-3};
  for (int j = 0; j < 5; ++j) {
    double m, sd;
    stats(buf[j], NS, &m, &sd);
    printf("  noise %d: std %.5g (want %.5g, rel %.2g), mean %.3g\n", j, sd, want[j],
           sd / want[j] - 1.0, m);
    assert_rel(sd, want[j], 0.02, 0.0);
    assert_true(fabs(m) < 4.0 * want[j] / sqrt((double)NS));
  }
  /* x and y camera noise independent */
  double c = 0.0;
  for (long k = 0; k < NS; ++k) c += buf[0][k] * buf[1][k];
  c /= (double)NS * 1e-6;
  assert_true(fabs(c) < 0.02);
  hs_sensors_free(&s);
}

static void test_seed_reproducible(void **state) {
  (void)state;
  hs_sense_params p;
  hs_sense_params_default(&p);
  p.camera_noise = 1e-3;
  p.pot_noise[0] = 1e-3;
  p.seed = 42;
  hs_sensors a, b, c;
  init(&a, &p, 1e-3);
  init(&b, &p, 1e-3);
  p.seed = 43;
  init(&c, &p, 1e-3);
  hs_sense_out oa, ob, oc;
  int differ = 0;
  double first = 0.0;
  for (int k = 0; k < 1000; ++k) {
    hs_sensors_sample(&a, 1e-3 * k, zero2, zero2, zero2, zero2, &oa);
    hs_sensors_sample(&b, 1e-3 * k, zero2, zero2, zero2, zero2, &ob);
    hs_sensors_sample(&c, 1e-3 * k, zero2, zero2, zero2, zero2, &oc);
    if (k == 0) first = oa.ee_camera[0];
    assert_true(memcmp(&oa, &ob, sizeof oa) == 0);
    differ += oa.ee_camera[0] != oc.ee_camera[0];
  }
  assert_true(differ > 990);
  /* reset replays the sequence */
  hs_sensors_reset(&a);
  hs_sensors_sample(&a, 0.0, zero2, zero2, zero2, zero2, &oa);
  assert_true(oa.ee_camera[0] == first);
  hs_sensors_free(&a);
  hs_sensors_free(&b);
  hs_sensors_free(&c);
}

static void test_bad_params(void **state) {
  (void)state;
  hs_sense_params p;
  hs_sense_params_default(&p);
  p.camera_noise = -1.0;
  hs_sensors s;
  hs_error err = {0};
  assert_int_equal(hs_sensors_init(&s, &p, 1e-3, &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "sense.camera.noise_m = -1"));
  hs_sensors_free(&s);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_encoder_quantisation), cmocka_unit_test(test_ideal_reads_the_truth),
      cmocka_unit_test(test_camera_latency),
      cmocka_unit_test(test_camera_rate),          cmocka_unit_test(test_noise_std),
      cmocka_unit_test(test_seed_reproducible),    cmocka_unit_test(test_bad_params),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
