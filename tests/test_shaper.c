/* Input shapers against independent truths: the residual vibration of a simulated damped
 * oscillator driven by the shaped step against Singer & Seering's V(w/w_m, z) over +-10 %
 * frequency error, and against the closed forms of the undamped shapers; the EI shaper's
 * defining conditions; a spring-inertia driven by a shaped line reference left without
 * residual vibration; the model's twist mode against the plant's own ring-down and the
 * column's mode against the shaft's limits. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "hscara/damping.h"
#include "hscara/hscara.h"
#include "hscara/shaper.h"
#include "testutil.h"

/* x'' + 2 z w x' + w^2 (x - r(t)) = 0, r the shaped unit step; RK4 through the impulse
 * times exactly; returns the residual amplitude at t_n + 3 T relative to that of a single
 * unit step given at t_n (Singer & Seering's normalisation: the shaped train against the
 * unshaped input issued when the train ends). */
static double simulated_residual(const hs_shaper *s, double w, double z) {
  double amp[2];
  for (int pass = 0; pass < 2; ++pass) {
    const int n = pass == 0 ? s->n : 1;
    double x = 0.0, v = 0.0, t = 0.0;
    const double T = 2.0 * HS_PI / w, tend = hs_shaper_duration(s) + 3.0 * T;
    const double h = T / 4000.0;
    int next = 0;
    double r = 0.0;
    const hs_shaper *src = s;
    hs_shaper single = *s;
    if (pass == 1) {
      single.time[0] = hs_shaper_duration(s);
      src = &single;
    }
    while (t < tend - 1e-12) {
      while (next < n && src->time[next] <= t + 1e-12) {
        r += pass == 0 ? s->amp[next] : 1.0; /* pass 1: the unit step at t_n */
        ++next;
      }
      double dt = h;
      if (next < n && src->time[next] < t + dt) dt = src->time[next] - t;
      if (t + dt > tend) dt = tend - t;
#define F(xx, vv) (-2.0 * z * w * (vv) - w * w * ((xx) - r))
      double k1x = v, k1v = F(x, v);
      double k2x = v + 0.5 * dt * k1v, k2v = F(x + 0.5 * dt * k1x, k2x);
      double k3x = v + 0.5 * dt * k2v, k3v = F(x + 0.5 * dt * k2x, k3x);
      double k4x = v + dt * k3v, k4v = F(x + dt * k3x, k4x);
#undef F
      x += dt / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x);
      v += dt / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v);
      t += dt;
    }
    const double wd = w * sqrt(1.0 - z * z), e = x - 1.0;
    amp[pass] = hypot(e, (v + z * w * e) / wd);
  }
  return amp[0] / amp[1];
}

static void test_residual_matches_singer_seering(void **state) {
  (void)state;
  const hs_shaper_kind kinds[3] = {HS_SHAPER_ZV, HS_SHAPER_ZVD, HS_SHAPER_EI};
  const double zetas[2] = {0.0, 0.05};
  const double wm = 2.0 * HS_PI * 4.0;
  for (int k = 0; k < 3; ++k)
    for (int zi = 0; zi < 2; ++zi) {
      hs_shaper s;
      assert_int_equal(hs_shaper_design(kinds[k], wm, zetas[zi], 0.05, &s, NULL), HS_OK);
      double sum = 0.0;
      for (int i = 0; i < s.n; ++i) sum += s.amp[i];
      assert_rel(sum, 1.0, 1e-12, 0.0);
      for (int j = -5; j <= 5; ++j) {
        const double ratio = 1.0 + 0.02 * j, w = ratio * wm;
        const double vs = simulated_residual(&s, w, zetas[zi]);
        const double vf = hs_shaper_residual(&s, w, zetas[zi]);
        /* within 1 % of the unshaped vibration */
        if (fabs(vs - vf) > 0.01)
          print_error("%s z %g r %g: simulated %g, V %g\n", hs_shaper_kind_name(kinds[k]),
                      zetas[zi], ratio, vs, vf);
        assert_true(fabs(vs - vf) <= 0.01);
        if (zetas[zi] == 0.0) {
          /* closed forms of the undamped shapers (Singhose, Seering & Singer 1994) */
          const double c = cos(0.5 * HS_PI * ratio);
          const double closed = kinds[k] == HS_SHAPER_ZV    ? fabs(c)
                                : kinds[k] == HS_SHAPER_ZVD ? c * c
                                                            : fabs(0.475 + 0.525 * cos(HS_PI * ratio));
          assert_true(fabs(vs - closed) <= 0.01);
        }
      }
      /* designed to cancel (ZV, ZVD) or to leave V_tol (EI) at the design point */
      const double v0 = hs_shaper_residual(&s, wm, zetas[zi]);
      assert_true(kinds[k] == HS_SHAPER_EI ? fabs(v0 - 0.05) < 1e-9 : v0 < 1e-9);
    }
}

/* EI's definition for a damped mode: V(w_m) = V_tol and dV/dw(w_m) = 0, positive impulses. */
static void test_ei_conditions(void **state) {
  (void)state;
  const double wm = 20.0;
  for (double z = 0.0; z <= 0.2; z += 0.05) {
    hs_shaper s;
    assert_int_equal(hs_shaper_design(HS_SHAPER_EI, wm, z, 0.05, &s, NULL), HS_OK);
    assert_true(fabs(hs_shaper_residual(&s, wm, z) - 0.05) < 1e-9);
    const double h = 1e-4 * wm;
    const double d = (hs_shaper_residual(&s, wm + h, z) - hs_shaper_residual(&s, wm - h, z)) / (2 * h);
    assert_true(fabs(d * wm) < 1e-6);
    for (int i = 0; i < s.n; ++i) assert_true(s.amp[i] > 0.0);
    /* more insensitive than ZVD at +-20 %: V below V_tol there */
    assert_true(hs_shaper_residual(&s, 0.8 * wm, z) < 0.05 + 1e-3);
    assert_true(hs_shaper_residual(&s, 1.2 * wm, z) < 0.05 + 1e-3);
  }
}

/* A mass on a spring (w = 2 pi 4 Hz, undamped) dragged along the line by the reference:
 * m y'' = k (u(t) - y), u the distance along the line. After the reference stops, the
 * ZV- and ZVD-shaped references leave no vibration, the unshaped one does. */
static double spring_residual(hs_shaper_kind kind, double f, double f_spring) {
  hs_arm_params ap;
  hs_arm_params_default(&ap);
  hs_arm arm;
  hs_arm_init(&arm, &ap, NULL);
  hs_traj_params p;
  hs_traj_params_default(&p);
  p.kind = HS_TRAJ_LINE;
  p.line.start[0] = 0.3963;
  p.line.start[1] = 0.7;
  p.line.end[0] = 0.7563;
  p.line.end[1] = 0.397841;
  p.line.speed = 2.0;
  p.line.scaling = HS_SCALING_QUINTIC;
  p.shaper.kind = kind;
  p.shaper.from_model = 0;
  p.shaper.frequency = f;
  p.shaper.damping = 0.0;
  hs_traj tr;
  hs_error err = {0};
  int rc = hs_traj_init(&tr, &p, &arm, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  const double w = 2.0 * HS_PI * f_spring, L = tr.length;
  double y = 0.0, v = 0.0;
  const double h = 1e-5, tend = tr.end_time + 0.5;
  for (double t = 0.0; t < tend; t += h) {
    /* RK4 with u(t) at the stage times */
    hs_traj_point a, b, c;
    hs_traj_eval(&tr, t, &a);
    hs_traj_eval(&tr, t + 0.5 * h, &b);
    hs_traj_eval(&tr, t + h, &c);
    const double ua = hypot(a.pos[0] - p.line.start[0], a.pos[1] - p.line.start[1]);
    const double ub = hypot(b.pos[0] - p.line.start[0], b.pos[1] - p.line.start[1]);
    const double uc = hypot(c.pos[0] - p.line.start[0], c.pos[1] - p.line.start[1]);
    double k1y = v, k1v = w * w * (ua - y);
    double k2y = v + 0.5 * h * k1v, k2v = w * w * (ub - (y + 0.5 * h * k1y));
    double k3y = v + 0.5 * h * k2v, k3v = w * w * (ub - (y + 0.5 * h * k2y));
    double k4y = v + h * k3v, k4v = w * w * (uc - (y + h * k3y));
    y += h / 6.0 * (k1y + 2 * k2y + 2 * k3y + k4y);
    v += h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v);
  }
  return hypot(y - L, v / w);
}

static void test_shaping_cancels_spring_inertia(void **state) {
  (void)state;
  const double f = 4.0;
  const double r0 = spring_residual(HS_SHAPER_NONE, f, f);
  assert_true(r0 > 1e-3); /* the unshaped move leaves millimetres of vibration */
  assert_true(spring_residual(HS_SHAPER_ZV, f, f) < 1e-3 * r0);
  assert_true(spring_residual(HS_SHAPER_ZVD, f, f) < 1e-3 * r0);
  assert_true(spring_residual(HS_SHAPER_EI, f, f) < 0.06 * r0);
  /* a spring 10 % stiffer in frequency: ZV leaves |cos(pi/2 1.1)| = 15.6 % */
  assert_rel(spring_residual(HS_SHAPER_ZV, f, 1.1 * f) / spring_residual(HS_SHAPER_NONE, f, 1.1 * f),
             fabs(cos(0.5 * HS_PI * 1.1)), 0.02, 0.0);
}

/* The twist mode of the joint-1 model at the line's end pose against the ring-down of the
 * full nonlinear plant (50 column segments, valve, pressures) after the conventional move:
 * frequency within 5 %. */
static void test_twist_mode_against_plant(void **state) {
  (void)state;
  hs_experiment_params p;
  hs_experiment_preset("line-conventional", &p);
  hs_experiment *e = NULL;
  assert_int_equal(hs_experiment_create(&p, &e, NULL), HS_OK);
  assert_int_equal(hs_experiment_run(e, NULL), HS_OK);
  const hs_record *rec = hs_experiment_record(e);
  double first = -1.0, last = -1.0, prev = 0.0;
  int crossings = 0;
  for (long k = 0; k < rec->nrow; ++k) {
    const double t = rec->data[k * rec->ncol + HS_REC_T];
    const double tw = rec->data[k * rec->ncol + HS_REC_TWIST];
    if (t > 0.4 && prev * tw < 0.0) {
      if (first < 0.0) first = t;
      last = t;
      ++crossings;
    }
    prev = tw;
  }
  assert_true(crossings >= 6);
  const double f_sim = (crossings - 1) / (2.0 * (last - first));
  hs_traj_point end;
  hs_traj_eval(hs_experiment_traj(e), 1.0, &end);
  hs_j1_model lm;
  hs_j1_pd pd1;
  hs_pid_j1_pd(&p.control.joint[0], &pd1);
  assert_int_equal(hs_j1_model_build(hs_experiment_model(e), &pd1, end.theta, &lm,
                                     NULL), HS_OK);
  double w, z;
  assert_int_equal(hs_j1_twist_mode(&lm, &w, &z), HS_OK);
  assert_rel(w / (2.0 * HS_PI), f_sim, 0.05, 0.0);
  assert_true(z > 0.0 && z < 0.3);
  hs_experiment_free(&e);
}

/* The column's top mode between its two limits: no top inertia, the clamped-free shaft's
 * pi/2 sqrt(G J_t / (rho I_p)) / L; a top inertia far above the column's, sqrt(k / (J_0 +
 * J_col / 3)) (Rayleigh). */
static void test_column_top_mode_limits(void **state) {
  (void)state;
  hs_plant_params pp;
  hs_plant_params_default(&pp);
  pp.arm.stator_inertia[0] = 0.0;
  pp.arm.stator_mass[0] = 0.0;
  hs_model *m = NULL;
  assert_int_equal(hs_model_create(&pp, &m, NULL), HS_OK);
  double w;
  assert_int_equal(hs_column_top_mode(m, &w, NULL), HS_OK);
  const double rho_ip = m->column.p.density * m->column.i_p, L = m->column.p.length;
  assert_rel(w, 0.5 * HS_PI * sqrt(m->column.k_static * L / rho_ip) / L, 1e-9, 0.0);
  hs_model_free(&m);
  pp.arm.top_inertia = 100.0 * rho_ip * L;
  assert_int_equal(hs_model_create(&pp, &m, NULL), HS_OK);
  assert_int_equal(hs_column_top_mode(m, &w, NULL), HS_OK);
  assert_rel(w, sqrt(m->column.k_static / (pp.arm.top_inertia + rho_ip * L / 3.0)), 1e-4, 0.0);
  hs_model_free(&m);
}


static void test_shaper_keys(void **state) {
  (void)state;
  hs_experiment_params p;
  hs_experiment_preset("line-shaped", &p);
  p.traj.shaper.from_model = 0;
  p.traj.shaper.frequency = 0.0;
  hs_test_expect_create_error(&p, "traj.shaper.frequency_Hz");
  hs_experiment_preset("line-shaped", &p);
  p.traj.shaper.from_model = 0;
  p.traj.shaper.frequency = 4.0;
  p.traj.shaper.along_path = 1;
  hs_test_expect_create_error(&p, "traj.shaper.along_path");
  hs_experiment_preset("line-shaped", &p);
  p.traj.shaper.kind = HS_SHAPER_EI;
  p.traj.shaper.ei_vtol = 0.7;
  hs_test_expect_create_error(&p, "traj.shaper.ei_vtol");
  hs_experiment_preset("line-shaped", &p);
  p.traj.shaper.kind = (hs_shaper_kind)7;
  hs_test_expect_create_error(&p, "traj.shaper.kind");
  hs_experiment_preset("line-shaped", &p);
  p.plant.column.segments = 0; /* a rigid support has no twist mode */
  hs_test_expect_create_error(&p, "rigid");
  /* the time-varying shaper keeps the path on the line and ends at rest */
  hs_experiment_preset("line-shaped", &p);
  p.traj.shaper.along_path = 1;
  hs_experiment *e = NULL;
  assert_int_equal(hs_experiment_create(&p, &e, NULL), HS_OK);
  const hs_traj *tr = hs_experiment_traj(e);
  hs_traj_point a;
  double prev = -1.0;
  for (int k = 0; k <= 2000; ++k) {
    hs_traj_eval(tr, tr->end_time * k / 2000.0, &a);
    const double s = hypot(a.pos[0] - p.traj.line.start[0], a.pos[1] - p.traj.line.start[1]);
    assert_true(s >= prev - 1e-12);
    prev = s;
  }
  hs_traj_eval(tr, tr->end_time, &a);
  assert_rel(a.pos[0], p.traj.line.end[0], 1e-12, 0.0);
  assert_true(hypot(a.vel[0], a.vel[1]) < 1e-9);
  hs_experiment_free(&e);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_residual_matches_singer_seering),
      cmocka_unit_test(test_ei_conditions),
      cmocka_unit_test(test_shaping_cancels_spring_inertia),
      cmocka_unit_test(test_twist_mode_against_plant),
      cmocka_unit_test(test_column_top_mode_limits),
      cmocka_unit_test(test_shaper_keys),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
