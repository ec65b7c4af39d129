/* Trajectories against analytic truths: path length and average speed, continuity of
 * position and velocity, exact rest-to-rest end points, square-wave timing, IK rates by
 * finite differences, unreachable points named in the message. */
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

static void line(hs_traj_params *p, hs_time_scaling sc) {
  hs_traj_params_default(p);
  p->kind = HS_TRAJ_LINE;
  p->start_time = 0.02;
  p->line.start[0] = 0.3963;
  p->line.start[1] = 0.5;
  p->line.end[0] = 0.7563;
  p->line.end[1] = 0.5 - sqrt(0.47 * 0.47 - 0.36 * 0.36);
  p->line.speed = 5.5;
  p->line.scaling = sc;
  p->line.accel_fraction = 0.2;
}

static void init_ok(hs_traj *tr, const hs_traj_params *p) {
  hs_error err = {0};
  int rc = hs_traj_init(tr, p, &g_arm, &err);
  if (rc) print_error("traj init: %s\n", err.msg);
  assert_int_equal(rc, HS_OK);
}

/* Length 0.47 m and T = L/v; integrating |v| over the motion gives the length back
 * (average speed = speed); the path is straight (distance from the chord). */
static void test_line_length_speed(void **state) {
  (void)state;
  const hs_time_scaling sc[3] = {HS_SCALING_TRAPEZOID, HS_SCALING_SCURVE, HS_SCALING_QUINTIC};
  for (int j = 0; j < 3; ++j) {
    hs_traj_params p;
    line(&p, sc[j]);
    hs_traj tr;
    init_ok(&tr, &p);
    assert_rel(tr.length, 0.47, 1e-12, 0.0);
    const double T = 0.47 / 5.5;
    assert_rel(tr.end_time - p.start_time, T, 1e-12, 0.0);
    /* Simpson over the motion */
    const int n = 20000;
    double integral = 0.0, vmax = 0.0, off = 0.0;
    for (int k = 0; k <= n; ++k) {
      hs_traj_point tp;
      assert_int_equal(hs_traj_eval(&tr, p.start_time + T * k / n, &tp), HS_OK);
      double v = hypot(tp.vel[0], tp.vel[1]);
      integral += (k == 0 || k == n ? 1.0 : (k % 2 ? 4.0 : 2.0)) * v;
      if (v > vmax) vmax = v;
      double ux = p.line.end[0] - p.line.start[0], uy = p.line.end[1] - p.line.start[1];
      double d = fabs((tp.pos[0] - p.line.start[0]) * uy - (tp.pos[1] - p.line.start[1]) * ux) / 0.47;
      if (d > off) off = d;
    }
    integral *= T / n / 3.0;
    double vpeak = sc[j] == HS_SCALING_QUINTIC ? 1.875 * 5.5 : 5.5 / (1.0 - 0.2);
    printf("  %s: integral |v| dt = %.12g m, average %.9g m/s, peak %.6g m/s (analytic %.6g)\n",
           hs_time_scaling_name(sc[j]), integral, integral / T, vmax, vpeak);
    /* trapezoid: |v| has kinks at the ramp ends, Simpson is O(h^2) there */
    assert_rel(integral, 0.47, 1e-7, 0.0);
    assert_rel(integral / T, 5.5, 1e-7, 0.0);
    assert_rel(vmax, vpeak, 1e-6, 0.0);
    assert_true(off < 1e-12);
  }
}

/* Position and velocity continuous (sampled at 1 us); velocity is the derivative of
 * position; at t0 + T exactly the end point with zero velocity; rest before and after. */
static void test_continuity_and_ends(void **state) {
  (void)state;
  const hs_time_scaling sc[3] = {HS_SCALING_TRAPEZOID, HS_SCALING_SCURVE, HS_SCALING_QUINTIC};
  for (int j = 0; j < 3; ++j) {
    hs_traj_params p;
    line(&p, sc[j]);
    hs_traj tr;
    init_ok(&tr, &p);
    const double T = tr.end_time - p.start_time, h = 1e-6;
    /* analytic maximum acceleration of the path (m/s^2) */
    double amax = sc[j] == HS_SCALING_QUINTIC     ? 10.0 / sqrt(3.0) * 0.47 / (T * T)
                  : sc[j] == HS_SCALING_TRAPEZOID ? 0.47 / (0.8 * 0.2 * T * T)
                                                  : 1.5 * 0.47 / (0.8 * 0.2 * T * T);
    hs_traj_point a, b, c;
    double max_dp = 0.0, max_dv = 0.0, max_fd = 0.0;
    hs_traj_eval(&tr, 0.0, &a);
    for (long k = 1; (double)k * h < tr.end_time + 0.01; ++k) {
      double t = (double)k * h;
      hs_traj_eval(&tr, t, &b);
      double dp = hypot(b.pos[0] - a.pos[0], b.pos[1] - a.pos[1]);
      double dv = hypot(b.vel[0] - a.vel[0], b.vel[1] - a.vel[1]);
      if (dp > max_dp) max_dp = dp;
      if (dv > max_dv) max_dv = dv;
      if (k % 97 == 0) { /* central difference of the position */
        hs_traj_eval(&tr, t + h, &c);
        hs_traj_point m;
        hs_traj_eval(&tr, t - h, &m);
        double fd = hypot((c.pos[0] - m.pos[0]) / (2 * h) - b.vel[0],
                          (c.pos[1] - m.pos[1]) / (2 * h) - b.vel[1]);
        if (fd > max_fd) max_fd = fd;
      }
      a = b;
    }
    printf("  %s: max |dp| %.3g m, max |dv| %.3g m/s per 1 us (a_max h = %.3g), |v - dp/dt| "
           "%.3g m/s\n", hs_time_scaling_name(sc[j]), max_dp, max_dv, amax * h, max_fd);
    double vpk = sc[j] == HS_SCALING_QUINTIC ? 1.875 * 5.5 : 5.5 / 0.8;
    assert_true(max_dp <= vpk * h * (1.0 + 1e-6));
    assert_true(max_dv <= amax * h * (1.0 + 1e-3));
    assert_true(max_fd < amax * h); /* O(h) at kinks of the acceleration, O(h^2) elsewhere */
    hs_traj_eval(&tr, p.start_time + T, &b);
    assert_true(b.pos[0] == p.line.end[0] && b.pos[1] == p.line.end[1]);
    assert_true(b.vel[0] == 0.0 && b.vel[1] == 0.0);
    hs_traj_eval(&tr, p.start_time, &b);
    assert_true(b.pos[0] == p.line.start[0] && b.pos[1] == p.line.start[1]);
    assert_true(b.vel[0] == 0.0 && b.vel[1] == 0.0);
    hs_traj_eval(&tr, 0.0, &b);
    assert_true(b.pos[0] == p.line.start[0]);
    hs_traj_eval(&tr, 10.0, &b);
    assert_true(b.pos[0] == p.line.end[0] && b.vel[0] == 0.0);
  }
}

/* The scalings themselves: s(0) = 0, s(1) = 1 exactly, zero end slopes, monotone,
 * and s = integral of ds (trapezoidal rule, fine grid). */
static void test_time_scalings(void **state) {
  (void)state;
  const hs_time_scaling sc[3] = {HS_SCALING_TRAPEZOID, HS_SCALING_SCURVE, HS_SCALING_QUINTIC};
  const double fas[3] = {0.1, 0.25, 0.5};
  for (int j = 0; j < 3; ++j)
    for (int f = 0; f < 3; ++f) {
      double s, ds, prev = 0.0, integ = 0.0, prev_ds = 0.0, maxerr = 0.0;
      hs_time_scaling_eval(sc[j], fas[f], 0.0, &s, &ds);
      assert_true(s == 0.0 && ds == 0.0);
      hs_time_scaling_eval(sc[j], fas[f], 1.0, &s, &ds);
      assert_true(s == 1.0 && ds == 0.0);
      const int n = 100000;
      for (int k = 1; k <= n; ++k) {
        double tau = (double)k / n;
        hs_time_scaling_eval(sc[j], fas[f], tau, &s, &ds);
        assert_true(s >= prev - 1e-15);
        integ += 0.5 * (ds + prev_ds) / n;
        if (fabs(integ - s) > maxerr) maxerr = fabs(integ - s);
        prev = s;
        prev_ds = ds;
      }
      assert_true(maxerr < 1e-8);
      /* quintic value at the midpoint */
      if (sc[j] == HS_SCALING_QUINTIC) {
        hs_time_scaling_eval(sc[j], fas[f], 0.5, &s, &ds);
        assert_rel(s, 0.5, 1e-15, 0.0);
        assert_rel(ds, 1.875, 1e-15, 0.0);
      }
    }
}

/* Square wave: levels centre +- span/2, edges at t0 + k/(2f), low before t0, only the
 * selected joint moves. */
/* An 18 deg square wave about (9 deg, 1 rad) from t0 at f Hz on the joints selected. */
static void square_wave(hs_traj_params *p, double t0, double f, int joints) {
  hs_traj_params_default(p);
  p->kind = HS_TRAJ_JOINT_SQUARE;
  p->start_time = t0;
  p->square.span = 18.0 * HS_DEG;
  p->square.frequency = f;
  p->square.centre[0] = 9.0 * HS_DEG;
  p->square.centre[1] = 1.0;
  p->square.joints = joints;
}

/* A joint step (-0.4, 0.8) -> (0.2, 1.3) rad at t0. */
static void joint_step(hs_traj_params *p, double t0) {
  hs_traj_params_default(p);
  p->kind = HS_TRAJ_JOINT_STEP;
  p->start_time = t0;
  p->step.from[0] = -0.4;
  p->step.from[1] = 0.8;
  p->step.to[0] = 0.2;
  p->step.to[1] = 1.3;
}

static void test_square_wave(void **state) {
  (void)state;
  hs_traj_params p;
  square_wave(&p, 0.1, 0.2, 1);
  hs_traj tr;
  init_ok(&tr, &p);
  hs_traj_point tp;
  int edges = 0;
  double last = NAN, t_last_edge = 0.0;
  for (long k = 0; k <= 120000; ++k) { /* 0 .. 12 s at 0.1 ms */
    double t = 1e-4 * (double)k;
    hs_traj_eval(&tr, t, &tp);
    assert_true(tp.theta[1] == 1.0);
    double lo = 0.0, hi = 18.0 * HS_DEG;
    assert_true(fabs(tp.theta[0] - lo) < 1e-15 || fabs(tp.theta[0] - hi) < 1e-15);
    if (t < 0.1) assert_true(fabs(tp.theta[0]) < 1e-15);
    if (!isnan(last) && tp.theta[0] != last) {
      /* an edge at t0 + n * 2.5 s */
      double n = (t - 0.1) / 2.5;
      assert_true(fabs(n - round(n)) * 2.5 < 1.01e-4);
      if (edges == 0) assert_true(tp.theta[0] > last); /* first edge goes up */
      ++edges;
      t_last_edge = t;
    }
    last = tp.theta[0];
  }
  assert_int_equal(edges, 5); /* 0.1, 2.6, 5.1, 7.6, 10.1 s */
  assert_rel(hs_traj_motion_start(&tr, 12.0), 10.1, 1e-12, 0.0);
  assert_rel(t_last_edge, 10.1, 1e-4, 0.0);
  hs_traj_eval_initial(&tr, &tp);
  assert_true(fabs(tp.theta[0]) < 1e-15);
}

static void test_joint_step(void **state) {
  (void)state;
  hs_traj_params p;
  joint_step(&p, 0.0);
  hs_traj tr;
  init_ok(&tr, &p);
  hs_traj_point tp;
  hs_traj_eval(&tr, 0.0, &tp);
  assert_true(tp.theta[0] == 0.2 && tp.theta[1] == 1.3);
  /* desired point = FK of the reference */
  assert_rel(tp.pos[0], 0.5 * cos(0.2) + 0.49 * cos(1.5), 1e-14, 1.0);
  assert_rel(tp.pos[1], 0.5 * sin(0.2) + 0.49 * sin(1.5), 1e-14, 1.0);
  hs_traj_eval_initial(&tr, &tp);
  assert_true(tp.theta[0] == -0.4 && tp.theta[1] == 0.8);
}

/* Waypoints (0.6, 0) -> (0.6, 0.4) -> (0.3, 0.4) at 2 m/s from 0.05 s, a 0.1 s dwell. */
static void three_waypoints(hs_traj_params *q) {
  hs_traj_params p;
  hs_traj_params_default(&p);
  p.kind = HS_TRAJ_WAYPOINTS;
  p.start_time = 0.05;
  p.line.speed = 2.0;
  p.waypoints.count = 3;
  p.waypoints.point[0][0] = 0.6;
  p.waypoints.point[0][1] = 0.0;
  p.waypoints.point[1][0] = 0.6;
  p.waypoints.point[1][1] = 0.4;
  p.waypoints.point[2][0] = 0.3;
  p.waypoints.point[2][1] = 0.4;
  p.waypoints.dwell = 0.1;
  *q = p;
}

/* The memo returns exactly what the evaluation computes, also across a rest, a move, a
 * dwell and back (waypoints), and for the joint kinds (a square wave's levels). */
static void test_cached_eval_is_exact(void **state) {
  (void)state;
  hs_traj_params p;
  three_waypoints(&p);
  for (int kind = 0; kind < 2; ++kind) {
    if (kind == 1) {
      p.kind = HS_TRAJ_JOINT_SQUARE;
      p.square.frequency = 5.0;
      p.square.centre[1] = 1.0;
    }
    hs_traj tr;
    init_ok(&tr, &p);
    hs_traj_cache c = {0};
    int hits = 0;
    for (int k = 0; k <= 700; ++k) {
      const double t = 0.001 * k;
      hs_traj_point a, b;
      hs_traj_cache before = c;
      const int rc = hs_traj_eval(&tr, t, &a);
      if (rc) fprintf(stderr, "  t = %.17g s: rc %d\n", t, rc);
      assert_int_equal(rc, HS_OK);
      assert_int_equal(hs_traj_eval_cached(&tr, &c, t, &b), HS_OK);
      assert_memory_equal(&a, &b, sizeof a);
      hits += before.tag != 0 && memcmp(&before.pt, &b, sizeof b) == 0;
    }
    assert_true(hits > 100); /* the rests and levels came from the memo */
  }
}

/* The memo's rest intervals (before the start, after the end, a step's and a square
 * wave's levels) return exactly what a fresh evaluation computes: at every 0.1 ms, at
 * each level's edges and one ulp either side of them, visited forwards and then out of
 * order; and the intervals are used (the share of the forward calls they answer). */
static void rest_case(const hs_traj_params *p, const double *edges, int nedges, double t_end,
                      double min_share) {
  hs_traj tr;
  init_ok(&tr, p);
  enum { NGRID = 4000 };
  static double ts[NGRID + 3 * 16];
  int n = 0;
  for (int k = 0; k < NGRID; ++k) ts[n++] = t_end * (double)k / NGRID;
  for (int j = 0; j < nedges && j < 16; ++j) {
    ts[n++] = nextafter(edges[j], -INFINITY);
    ts[n++] = edges[j];
    ts[n++] = nextafter(edges[j], INFINITY);
  }
  hs_traj_cache c = {0};
  int rest = 0;
  for (int pass = 0; pass < 2; ++pass)
    for (int k = 0; k < n; ++k) {
      /* the second pass jumps about: index k * 7919 mod n */
      const double t = pass == 0 ? ts[k] : ts[(int)(((long)k * 7919) % n)];
      hs_traj_point a, b;
      rest += pass == 0 && t >= c.rest_from && t < c.rest_until;
      const int rc = hs_traj_eval(&tr, t, &a);
      if (rc) fprintf(stderr, "  t = %.17g s: rc %d\n", t, rc);
      assert_int_equal(rc, HS_OK);
      assert_int_equal(hs_traj_eval_cached(&tr, &c, t, &b), HS_OK);
      assert_memory_equal(&a, &b, sizeof a);
    }
  printf("  rest memo: %d of %d forward calls\n", rest, n);
  assert_true(rest >= min_share * n);
}

static void test_rest_memo_is_exact(void **state) {
  (void)state;
  hs_traj_params p;
  joint_step(&p, 0.05);
  const double step_edge[1] = {0.05};
  rest_case(&p, step_edge, 1, 0.2, 0.99);
  /* square: 5 Hz from 0.1 s, edges every 0.1 s */
  square_wave(&p, 0.1, 5.0, 3);
  double sq_edge[12];
  for (int j = 0; j < 12; ++j) sq_edge[j] = 0.1 + 0.1 * j;
  rest_case(&p, sq_edge, 12, 1.3, 0.95);
  /* a line (trapezoid, ZV-shaped; quintic) and waypoints with dwells: the rests before
   * the start and after the end */
  for (int kind = 0; kind < 3; ++kind) {
    if (kind < 2) {
      line(&p, kind == 0 ? HS_SCALING_TRAPEZOID : HS_SCALING_QUINTIC);
      if (kind == 0) {
        p.shaper.kind = HS_SHAPER_ZV;
        p.shaper.frequency = 4.0;
        p.shaper.from_model = 0;
      }
    } else {
      three_waypoints(&p);
    }
    hs_traj tr;
    init_ok(&tr, &p);
    const double e[2] = {p.start_time, tr.end_time};
    rest_case(&p, e, 2, tr.end_time + 0.3, 0.3);
  }
}

/* IK set points and rates: FK of theta is the desired point; theta_rate is the time
 * derivative of theta (central differences). */
static void test_ik_rates(void **state) {
  (void)state;
  hs_traj_params p;
  line(&p, HS_SCALING_QUINTIC);
  hs_traj tr;
  init_ok(&tr, &p);
  double max_pos = 0.0, max_rate = 0.0;
  const double h = 1e-7;
  for (int k = 1; k < 100; ++k) {
    double t = p.start_time + (tr.end_time - p.start_time) * k / 100.0;
    hs_traj_point a, b, c;
    hs_traj_eval(&tr, t, &b);
    hs_traj_eval(&tr, t - h, &a);
    hs_traj_eval(&tr, t + h, &c);
    double fk[2];
    hs_arm_fk(&g_arm, b.theta[0], b.theta[1], fk);
    max_pos = fmax(max_pos, hypot(fk[0] - b.pos[0], fk[1] - b.pos[1]));
    for (int i = 0; i < 2; ++i)
      max_rate = fmax(max_rate, fabs((c.theta[i] - a.theta[i]) / (2 * h) - b.theta_rate[i]));
    assert_true(b.theta[1] > 0.0); /* elbow +1 */
  }
  printf("  IK: |fk(theta) - D| <= %.3g m, |theta_rate - dtheta/dt| <= %.3g rad/s\n", max_pos,
         max_rate);
  assert_true(max_pos < 1e-14);
  assert_true(max_rate < 1e-5);
}

/* Waypoints: the arm is at each point, at rest, through the dwell; segments in order. */
static void test_waypoints(void **state) {
  (void)state;
  hs_traj_params p;
  three_waypoints(&p);
  p.line.scaling = HS_SCALING_SCURVE;
  p.line.accel_fraction = 0.3;
  hs_traj tr;
  init_ok(&tr, &p);
  assert_rel(tr.length, 0.7, 1e-12, 0.0);
  assert_rel(tr.end_time, 0.05 + 0.4 / 2.0 + 0.1 + 0.3 / 2.0, 1e-12, 0.0);
  hs_traj_point tp;
  for (int k = 0; k <= 10; ++k) {
    hs_traj_eval(&tr, 0.25 + 0.01 * k, &tp); /* dwell 0.25 .. 0.35 s */
    assert_rel(tp.pos[0], 0.6, 1e-15, 1.0);
    assert_rel(tp.pos[1], 0.4, 1e-15, 1.0);
    assert_true(tp.vel[0] == 0.0 && tp.vel[1] == 0.0);
  }
  hs_traj_eval(&tr, 0.35 + 0.075, &tp); /* middle of segment 2 */
  assert_rel(tp.pos[0], 0.45, 1e-12, 1.0);
  assert_rel(tp.pos[1], 0.4, 1e-12, 1.0);
  hs_traj_eval(&tr, 1.0, &tp);
  assert_true(tp.pos[0] == 0.3 && tp.pos[1] == 0.4);
}

static void expect_unreachable(const hs_traj_params *p, const char *needle) {
  hs_traj tr;
  hs_error err = {0};
  assert_int_equal(hs_traj_init(&tr, p, &g_arm, &err), HS_EUNREACHABLE);
  printf("  message: %s\n", err.msg);
  assert_non_null(strstr(err.msg, needle));
}

static void test_unreachable(void **state) {
  (void)state;
  hs_traj_params p;
  line(&p, HS_SCALING_QUINTIC);
  p.line.end[0] = 1.2;
  p.line.end[1] = 0.9;
  expect_unreachable(&p, "traj.line.end_m = (1.2, 0.9) m: unreachable");
  /* both ends reachable, the chord passes through the hole around joint 1 */
  line(&p, HS_SCALING_QUINTIC);
  p.line.start[0] = -0.5;
  p.line.start[1] = 0.001;
  p.line.end[0] = 0.5;
  p.line.end[1] = 0.001;
  expect_unreachable(&p, "along the line");
  hs_traj_params_default(&p);
  p.kind = HS_TRAJ_WAYPOINTS;
  p.waypoints.count = 2;
  p.waypoints.point[0][0] = 0.5;
  p.waypoints.point[1][0] = 0.5;
  p.waypoints.point[1][1] = 1.0;
  expect_unreachable(&p, "traj.waypoints.points_m[1] = (0.5, 1) m");
  /* bad values name the key */
  line(&p, HS_SCALING_TRAPEZOID);
  p.line.speed = -1.0;
  hs_traj tr;
  hs_error err = {0};
  assert_int_equal(hs_traj_init(&tr, &p, &g_arm, &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "traj.line.speed_m_s = -1"));
}

static void test_names(void **state) {
  (void)state;
  hs_traj_kind k;
  hs_time_scaling s;
  assert_int_equal(hs_traj_kind_parse("square", &k), HS_OK);
  assert_int_equal(k, HS_TRAJ_JOINT_SQUARE);
  assert_int_equal(hs_time_scaling_parse("scurve", &s), HS_OK);
  assert_int_equal(s, HS_SCALING_SCURVE);
  assert_int_equal(hs_traj_kind_parse("circle", &k), HS_EINVAL);
  assert_string_equal(hs_traj_kind_name(HS_TRAJ_WAYPOINTS), "waypoints");
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_line_length_speed), cmocka_unit_test(test_continuity_and_ends),
      cmocka_unit_test(test_time_scalings),     cmocka_unit_test(test_square_wave),
      cmocka_unit_test(test_joint_step),        cmocka_unit_test(test_ik_rates),
      cmocka_unit_test(test_waypoints),         cmocka_unit_test(test_unreachable),
      cmocka_unit_test(test_names),            cmocka_unit_test(test_cached_eval_is_exact),
      cmocka_unit_test(test_rest_memo_is_exact),
  };
  return cmocka_run_group_tests(tests, setup, NULL);
}
