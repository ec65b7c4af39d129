/* The deboning cycle's geometry against its definition: the period from pitch and speed,
 * the knife in the conveyor's frame on the straight cut (the quintic rest-to-rest scaling,
 * to rounding), meeting each part at the station with the conveyor's velocity, home at
 * rest between, position, velocity and acceleration continuous at every phase boundary
 * and consistent with each other (finite differences); the keys' errors. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "hscara/hscara.h"
#include "testutil.h"

static hs_arm g_arm;

static int setup(void **state) {
  (void)state;
  hs_arm_params ap;
  hs_arm_params_default(&ap);
  return hs_arm_init(&g_arm, &ap, NULL);
}

static void cycle_params(hs_traj_params *p) {
  hs_traj_params_default(p);
  p->kind = HS_TRAJ_CYCLE;
  p->start_time = 0.02;
  p->cycle.conveyor_direction = 0.3; /* not along an axis: the frames must be right */
  p->cycle.cut_direction = -1.2;
}

static void init_ok(hs_traj *tr, const hs_traj_params *p) {
  hs_error err = {0};
  int rc = hs_traj_init(tr, p, &g_arm, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
}

static void test_period_and_cut_in_conveyor_frame(void **state) {
  (void)state;
  hs_traj_params p;
  cycle_params(&p);
  hs_traj tr;
  init_ok(&tr, &p);
  const hs_traj_cycle_params *c = &p.cycle;
  assert_rel(tr.cycle_period, c->pitch / c->conveyor_speed, 1e-15, 0.0);
  assert_rel(60.0 / tr.cycle_period, 100.0, 1e-12, 0.0); /* 100 parts a minute */
  assert_rel(tr.end_time, p.start_time + c->count * tr.cycle_period, 1e-15, 0.0);
  const double ec[2] = {cos(c->conveyor_direction), sin(c->conveyor_direction)};
  const double ang = c->conveyor_direction + c->cut_direction;
  for (int k = 0; k < c->count; ++k) {
    double t0, t1;
    assert_int_equal(hs_traj_cycle_cut(&tr, k, &t0, &t1), 0);
    assert_rel(t1 - t0, c->cut_time, 1e-12, 0.0);
    for (int j = 0; j <= 200; ++j) {
      const double t = t0 + (t1 - t0) * j / 200.0, tau = (t - t0) / c->cut_time;
      hs_traj_point tp;
      assert_int_equal(hs_traj_eval(&tr, t, &tp), HS_OK);
      /* the part (at the station at t0) has moved v (t - t0) along the conveyor */
      const double part[2] = {c->station[0] + c->conveyor_speed * (t - t0) * ec[0],
                              c->station[1] + c->conveyor_speed * (t - t0) * ec[1]};
      const double s = tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau);
      /* in the part's frame the knife is l s(tau) along the cut */
      const double rel[2] = {tp.pos[0] - part[0], tp.pos[1] - part[1]};
      assert_true(fabs(rel[0] - c->cut_length * s * cos(ang)) < 1e-12);
      assert_true(fabs(rel[1] - c->cut_length * s * sin(ang)) < 1e-12);
      double fr[2];
      hs_traj_cycle_part_frame(&tr, k, t, tp.pos, fr);
      assert_true(fabs(fr[0] - c->cut_length * s * cos(c->cut_direction)) < 1e-12);
      assert_true(fabs(fr[1] - c->cut_length * s * sin(c->cut_direction)) < 1e-12);
    }
    /* meets the part with the conveyor's velocity, leaves it the same way */
    hs_traj_point a, b;
    hs_traj_eval(&tr, t0, &a);
    hs_traj_eval(&tr, t1 - 1e-12, &b);
    assert_true(hypot(a.pos[0] - c->station[0], a.pos[1] - c->station[1]) < 1e-12);
    for (int i = 0; i < 2; ++i) {
      assert_true(fabs(a.vel[i] - c->conveyor_speed * ec[i]) < 1e-9);
      assert_true(fabs(b.vel[i] - c->conveyor_speed * ec[i]) < 1e-6);
    }
    /* home at rest at the start of each period */
    hs_traj_eval(&tr, p.start_time + k * tr.cycle_period, &a);
    assert_true(hypot(a.pos[0] - c->home[0], a.pos[1] - c->home[1]) < 1e-12);
    assert_true(hypot(a.vel[0], a.vel[1]) < 1e-12);
  }
  /* and after the last cycle */
  hs_traj_point z;
  hs_traj_eval(&tr, tr.end_time + 0.1, &z);
  assert_true(hypot(z.pos[0] - c->home[0], z.pos[1] - c->home[1]) < 1e-12);
}

/* C2 continuity at the phase boundaries and velocity/acceleration equal to the finite
 * differences of position/velocity everywhere in one period. */
static void test_continuity(void **state) {
  (void)state;
  hs_traj_params p;
  cycle_params(&p);
  hs_traj tr;
  init_ok(&tr, &p);
  const double t0 = p.start_time + tr.cycle_period; /* the second cycle */
  const double bounds[3] = {t0 + tr.cycle_t_approach, t0 + tr.cycle_t_approach + p.cycle.cut_time,
                            t0 + tr.cycle_period};
  for (int b = 0; b < 3; ++b) {
    hs_traj_point l, r;
    hs_traj_eval(&tr, bounds[b] - 1e-9, &l);
    hs_traj_eval(&tr, bounds[b] + 1e-9, &r);
    for (int i = 0; i < 2; ++i) {
      assert_true(fabs(l.pos[i] - r.pos[i]) < 1e-8);
      assert_true(fabs(l.vel[i] - r.vel[i]) < 1e-6);
      assert_true(fabs(l.acc[i] - r.acc[i]) < 1e-4);
    }
  }
  for (int k = 1; k < 600; ++k) {
    const double t = t0 + tr.cycle_period * k / 600.0, h = 1e-6;
    hs_traj_point a, m, c;
    hs_traj_eval(&tr, t - h, &a);
    hs_traj_eval(&tr, t, &m);
    hs_traj_eval(&tr, t + h, &c);
    for (int i = 0; i < 2; ++i) {
      assert_rel((c.pos[i] - a.pos[i]) / (2 * h), m.vel[i], 1e-5, 1.0);
      assert_rel((c.vel[i] - a.vel[i]) / (2 * h), m.acc[i], 1e-4, 10.0);
    }
    /* joint rates and accelerations are consistent with the Cartesian motion */
    assert_rel((c.theta[0] - a.theta[0]) / (2 * h), m.theta_rate[0], 1e-5, 1.0);
    assert_rel((c.theta_rate[1] - a.theta_rate[1]) / (2 * h), m.theta_acc[1], 1e-4, 10.0);
  }
}

static void expect_error(const hs_traj_params *p, const char *needle) {
  hs_traj tr;
  hs_error err = {0};
  int rc = hs_traj_init(&tr, p, &g_arm, &err);
  if (rc == HS_OK || !strstr(err.msg, needle))
    print_error("expected an error naming '%s', got rc %d: %s\n", needle, rc, err.msg);
  assert_int_not_equal(rc, HS_OK);
  assert_non_null(strstr(err.msg, needle));
}

static void test_cycle_keys(void **state) {
  (void)state;
  hs_traj_params p;
  cycle_params(&p);
  p.cycle.conveyor_speed = 0.0;
  expect_error(&p, "traj.cycle.conveyor_speed_m_s");
  cycle_params(&p);
  p.cycle.pitch = -1.0;
  expect_error(&p, "traj.cycle.pitch_m");
  cycle_params(&p);
  p.cycle.cut_time = 0.7; /* longer than the 0.6 s period */
  expect_error(&p, "traj.cycle.cut_time_s");
  cycle_params(&p);
  p.cycle.cut_length = 0.0;
  expect_error(&p, "traj.cycle.cut_length_m");
  cycle_params(&p);
  p.cycle.approach_share = 1.0;
  expect_error(&p, "traj.cycle.approach_share");
  cycle_params(&p);
  p.cycle.count = 0;
  expect_error(&p, "traj.cycle.count");
  cycle_params(&p);
  p.cycle.cut_force = -5.0;
  expect_error(&p, "traj.cycle.cut_force_N");
  cycle_params(&p);
  p.cycle.station[0] = 1.5; /* beyond the arm's reach */
  expect_error(&p, "unreachable");
  cycle_params(&p);
  p.cycle.home[1] = NAN;
  expect_error(&p, "traj.cycle.home_m");
}

/* The deboning preset runs the cycle with the knife on the cut within the goal. */
static void test_deboning_preset(void **state) {
  (void)state;
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("deboning", &p), HS_OK);
  hs_experiment *e = NULL;
  assert_int_equal(hs_experiment_create(&p, &e, NULL), HS_OK);
  assert_int_equal(hs_experiment_run(e, NULL), HS_OK);
  const hs_record *r = hs_experiment_record(e);
  const hs_traj *tr = hs_experiment_traj(e);
  double sum = 0.0;
  long n = 0;
  for (int k = 0; k < p.traj.cycle.count; ++k) {
    double t0, t1;
    hs_traj_cycle_cut(tr, k, &t0, &t1);
    for (long i = 0; i < r->nrow; ++i) {
      const double *row = r->data + i * r->ncol;
      if (row[HS_REC_T] < t0 || row[HS_REC_T] > t1) continue;
      const double d = hypot(row[HS_REC_X_EE] - row[HS_REC_X_REF], row[HS_REC_Y_EE] - row[HS_REC_Y_REF]);
      sum += d * d;
      ++n;
    }
  }
  assert_true(n > 900);
  assert_true(sqrt(sum / (double)n) <= 2e-3);
  hs_experiment_free(&e);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_period_and_cut_in_conveyor_frame),
      cmocka_unit_test(test_continuity),
      cmocka_unit_test(test_cycle_keys),
      cmocka_unit_test(test_deboning_preset),
  };
  return cmocka_run_group_tests(tests, setup, NULL);
}
