/* The twist LQG designed at the controller's actual period (issue 18 items 4 and 5):
 *   - its design model holds joint 1's PD as pid.c samples it and the plant as a
 *     zero-order hold: one step of the model against hs_pid_update and an RK4 integration
 *     of the continuous model over the period (independent routes);
 *   - the loop broken at each valve input of the presets with an LQG (line-full, line-lqg,
 *     deboning) keeps gain margin >= 6 dB and phase margin >= 45 deg at 10 us, 0.5 ms,
 *     1 ms and 2 ms, and with a one-sample delay (the goal of docs/control.md 9);
 *   - the design predicts the sampled nonlinear loop: its regulator's slow pole pair is a
 *     mode of the linearised closed loop;
 *   - the filter's torque-bias state estimates an unmodelled constant joint-1 torque and
 *     keeps the twist estimate unbiased, which the filter without it does not;
 *   - at 1 kHz and 2 kHz the presets run (not refused) and hold still at standstill: each
 *     valve command's RMS below 1 % of its rated command, the supply flow below 1 % of
 *     valve 1's rated flow. */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/hscara.h"
#include "testutil.h"

#define GOAL_GM 6.0  /* dB */
#define GOAL_PM 45.0 /* deg */

/* joint 1's linear model at line-full's start pose, and its PD */
static void line_model(hs_j1_model *lm, hs_j1_pd *pd, hs_experiment_params *p, int paper_pd) {
  assert_int_equal(hs_experiment_preset("line-full", p), HS_OK);
  hs_model *m = NULL;
  assert_int_equal(hs_model_create(&p->plant, &m, NULL), HS_OK);
  double a0[2], th[2];
  hs_arm_base_point(&m->arm, 0.0, a0);
  const double loc[2] = {p->traj.line.start[0] - a0[0], p->traj.line.start[1] - a0[1]};
  hs_arm_ik(&m->arm, loc, 1, th);
  /* paper 000's PD, so that the PD's part of the model is exercised, or the preset's */
  hs_pid_params pp = p->control.joint[0];
  if (paper_pd) {
    pp.kp = 18.0;
    pp.td = 0.042;
  }
  hs_pid_j1_pd(&pp, pd);
  assert_int_equal(hs_j1_model_build(m, pd, th, lm, NULL), HS_OK);
  hs_model_free(&m);
}

/* x' = A x + B u + f (f may be NULL) over h with u held: RK4 in n equal steps (the
 * plant's six states of hs_j1_model without the PD, an integration independent of the
 * design's matrix exponential) */
static void rk4_held(double A[HS_LQG_NPLANT][HS_LQG_NPLANT], const double B[HS_LQG_NPLANT],
                     const double *f, double u, double h, int n, double x[HS_LQG_NPLANT]) {
  enum { NP = HS_LQG_NPLANT };
  const double dt = h / n;
  for (int s = 0; s < n; ++s) {
    double k1[NP], k2[NP], k3[NP], k4[NP], y[NP];
#define DERIV(out, in)                                                                         \
  for (int i = 0; i < NP; ++i) {                                                               \
    out[i] = B[i] * u + (f ? f[i] : 0.0);                                                      \
    for (int j = 0; j < NP; ++j) out[i] += A[i][j] * in[j];                                    \
  }
    DERIV(k1, x);
    for (int i = 0; i < NP; ++i) y[i] = x[i] + 0.5 * dt * k1[i];
    DERIV(k2, y);
    for (int i = 0; i < NP; ++i) y[i] = x[i] + 0.5 * dt * k2[i];
    DERIV(k3, y);
    for (int i = 0; i < NP; ++i) y[i] = x[i] + dt * k3[i];
    DERIV(k4, y);
#undef DERIV
    for (int i = 0; i < NP; ++i) x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
  }
}

static void test_design_model_is_the_sampled_loop(void **state) {
  (void)state;
  hs_j1_model lm;
  hs_j1_pd pd;
  hs_experiment_params p;
  line_model(&lm, &pd, &p, 1);
  const double h = 1e-3;
  hs_lqg g;
  hs_error err = {0};
  assert_int_equal(hs_lqg_design(&lm, &pd, &p.control.motion.damping, h, 0, &g, &err), HS_OK);
  assert_int_equal(g.n, HS_LQG_NBASE);
  /* the PD of pid.c on the same measurements: u_k = kp e_k + d_k,
   * d_k = ad d_{k-1} + bd (e_k - e_{k-1}), e = -theta1 */
  hs_pid_params pp;
  hs_pid_params_default(&pp);
  pp.kp = pd.kp;
  pp.td = pd.td;
  pp.deriv_filter_time = pd.tf;
  pp.deriv_weight = 1.0;
  hs_pid pid;
  assert_int_equal(hs_pid_init(&pid, &pp, h, 1e3, "control.joint1", &err), HS_OK);
  double z[HS_LQG_NMAX] = {1e-3, 2e-4, -0.01, 0.03, 1e5, 0.01, 0.05, 1.5e-4};
  hs_pid_update(&pid, 0.0, 0.0, z[HS_LQG_TP]); /* primes e_{k-1} = -theta1 of the last sample */
  pid.deriv = z[HS_LQG_DV];
  /* the plant's six states of lm without the PD, integrated by RK4 at 1 us with the
   * command held */
  enum { NP = HS_LQG_NPLANT };
  double A[NP][NP], B[NP];
  for (int i = 0; i < NP; ++i) {
    B[i] = lm.B[i];
    for (int j = 0; j < NP; ++j) A[i][j] = lm.A[i][j];
  }
  A[HS_J1_SPOOL][HS_J1_THETA] = 0.0;
  for (int k = 0; k < 4; ++k) {
    const double u_pid = hs_pid_update(&pid, 0.0, 0.0, z[HS_J1_THETA]);
    double u = 0.0;
    for (int j = 0; j < g.n; ++j) u += g.kpd[j] * z[j];
    print_message("step %d: PD of the design model %.12g, pid.c %.12g\n", k, u, u_pid);
    assert_rel(u, u_pid, 1e-12, 1e-15);
    double x[NP];
    memcpy(x, z, sizeof x);
    rk4_held(A, B, NULL, u, h, 1000, x);
    double zn[HS_LQG_NMAX];
    for (int i = 0; i < g.n; ++i) {
      zn[i] = 0.0;
      for (int j = 0; j < g.n; ++j) zn[i] += g.F[i][j] * z[j];
    }
    for (int i = 0; i < NP; ++i) {
      const double sc = i == HS_J1_PL ? 1e5 : 1e-3;
      assert_rel(zn[i], x[i], 1e-6, 1e-9 * sc);
    }
    assert_rel(zn[HS_LQG_DV], pid.deriv, 1e-12, 1e-15);
    assert_rel(zn[HS_LQG_TP], z[HS_J1_THETA], 1e-15, 0.0);
    memcpy(z, zn, sizeof(double) * (size_t)g.n);
  }
  /* with a delay of two samples the plant is driven by the oldest queued command */
  assert_int_equal(hs_lqg_design(&lm, &pd, &p.control.motion.damping, h, 2, &g, &err), HS_OK);
  assert_int_equal(g.n, HS_LQG_NBASE + 2);
  assert_true(g.G[HS_LQG_NBASE] == 1.0 && g.G[HS_J1_SPOOL] == 0.0);
  assert_true(g.F[HS_J1_SPOOL][HS_LQG_NBASE + 1] > 0.0 && g.F[HS_J1_SPOOL][HS_LQG_NBASE] == 0.0);
}

/* The filter's torque-bias state (control.damping.bias_torque_N_m): with a constant torque
 * T_f between the column top and the arm that the model lacks (joint 1's friction; the
 * plant's six states of lm without the PD, RK4 at 1 us per sample, the command held, PD
 * from pid.c, the estimator and gain as motion.c runs them), the estimate settles on the
 * truth: the bias on T_f / D_M, the twist on the plant's (offset-free estimation with a
 * constant disturbance model: Muske & Badgwell, J. Process Control 12, 2002). Without the
 * state the same loop reads the torque as twist. Returns the twist estimate's error and
 * fills the bias estimate (Pa, 0 without the state). */
static double settle_with_torque(const hs_j1_model *lm, const hs_j1_pd *pd,
                                 const hs_damping_params *dp, double h, double tf,
                                 double *bias) {
  hs_lqg g;
  hs_error err = {0};
  assert_int_equal(hs_lqg_design(lm, pd, dp, h, 0, &g, &err), HS_OK);
  assert_int_equal(g.n, HS_LQG_NBASE + (dp->bias_torque > 0.0));
  hs_pid_params pp;
  hs_pid_params_default(&pp);
  pp.kp = pd->kp;
  pp.td = pd->td;
  pp.deriv_filter_time = pd->tf;
  pp.deriv_weight = 1.0;
  hs_pid pid;
  assert_int_equal(hs_pid_init(&pid, &pp, h, 1e3, "control.joint1", &err), HS_OK);
  enum { NP = HS_LQG_NPLANT };
  double A[NP][NP], B[NP], fd[NP] = {0};
  for (int i = 0; i < NP; ++i) {
    B[i] = lm->B[i];
    for (int j = 0; j < NP; ++j) A[i][j] = lm->A[i][j];
  }
  A[HS_J1_SPOOL][HS_J1_THETA] = 0.0;
  /* the torque on the arm's coordinate theta1 (relative to the column top), as D_M p_L's */
  const double b = tf / lm->dm;
  fd[HS_J1_DPHI] = -A[HS_J1_DPHI][HS_J1_PL] * b;
  fd[HS_J1_DTHETA] = -A[HS_J1_DTHETA][HS_J1_PL] * b;
  double x[NP] = {0}, xo[HS_LQG_NMAX] = {0}, zc[HS_LQG_NMAX];
  const int samples = (int)lround(8.0 / h), steps = (int)lround(h / 1e-6);
  for (int k = 0; k < samples; ++k) {
    const double e[2] = {x[HS_J1_THETA] - xo[HS_J1_THETA], x[HS_J1_PL] - xo[HS_J1_PL]};
    double w = 0.0;
    for (int i = 0; i < g.n; ++i) zc[i] = xo[i] + g.M[i][0] * e[0] + g.M[i][1] * e[1];
    for (int i = 0; i < g.n; ++i) w -= g.K[i] * zc[i];
    const double u = hs_pid_update(&pid, 0.0, 0.0, x[HS_J1_THETA]) + w;
    rk4_held(A, B, fd, u, h, steps, x);
    double xn[HS_LQG_NMAX];
    for (int i = 0; i < g.n; ++i) {
      xn[i] = g.G[i] * w;
      for (int j = 0; j < g.n; ++j) xn[i] += g.F[i][j] * zc[j];
    }
    memcpy(xo, xn, sizeof(double) * (size_t)g.n);
  }
  *bias = g.bias ? zc[g.n - 1] : 0.0;
  print_message("h %g s, bias state %s: plant twist %.4g rad, estimate %.4g rad; bias estimate "
                "%.6g Pa for %.6g Pa (%.4g N m)\n", h, g.bias ? "on" : "off", x[HS_J1_PHI],
                zc[HS_J1_PHI], *bias, b, tf);
  return fabs(zc[HS_J1_PHI] - x[HS_J1_PHI]);
}

static void test_bias_state_is_offset_free(void **state) {
  (void)state;
  hs_j1_model lm;
  hs_j1_pd pd;
  hs_experiment_params p;
  line_model(&lm, &pd, &p, 0);
  hs_damping_params dp = p.control.motion.damping;
  const double tf = 5.0; /* N m */
  for (int k = 0; k < 2; ++k) {
    const double h = k ? 1e-3 : 1e-4;
    double bias;
    dp.bias_torque = 200.0;
    const double err_on = settle_with_torque(&lm, &pd, &dp, h, tf, &bias);
    assert_rel(bias * lm.dm, tf, 1e-2, 0.0);
    dp.bias_torque = 0.0;
    const double err_off = settle_with_torque(&lm, &pd, &dp, h, tf, &bias);
    /* without the state the torque is read as twist: T_f / k_col of it, or its order */
    assert_true(err_off > 0.1 * tf / lm.k);
    assert_true(err_on < 1e-2 * err_off);
  }
}

/* line-full's max path error (m) with joint 1's Coulomb friction tc (N m) in the plant and
 * not in the controller's model (the robustness studies' 0.01 rad/s smoothing), the
 * filter's torque-bias state bt (N m, 0 = none) */
static double path_with_unknown_friction(double tc, double bt) {
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("line-full", &p), HS_OK);
  p.plant.actuator[0].friction_reg_speed = 0.01;
  p.plant.actuator[0].coulomb = tc;
  p.control.model.plant.actuator[0].coulomb = 0.0;
  p.control.motion.damping.bias_torque = bt;
  hs_experiment *e = hs_test_run_experiment(&p);
  hs_summary s;
  hs_experiment_summary(e, &s);
  hs_experiment_free(&e);
  print_message("line-full, joint-1 friction %g N m unknown, bias state %g N m: max path "
                "error %.4f mm\n", tc, bt, s.max_dev * 1e3);
  return s.max_dev;
}

/* The same state on the nonlinear run: 5 N m of friction the controller does not know
 * leaves the path error within 25 % of the frictionless run's with the state, and more
 * than doubles it without (the filter reads the friction as twist). */
static void test_bias_state_holds_unknown_friction(void **state) {
  (void)state;
  const double on0 = path_with_unknown_friction(0.0, 200.0);
  const double on5 = path_with_unknown_friction(5.0, 200.0);
  const double off0 = path_with_unknown_friction(0.0, 0.0);
  const double off5 = path_with_unknown_friction(5.0, 0.0);
  assert_true(on5 <= 1.25 * on0);
  assert_true(off5 > 2.0 * off0);
}

static void margins_of(const char *name, double h, double delay, double *gm, double *pm) {
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset(name, &p), HS_OK);
  p.control.sample_period = h;
  p.control.delay = delay;
  for (int i = 0; i < 2; ++i) {
    hs_linear *l = NULL;
    hs_error err = {0};
    hs_margins mg;
    int rc = hs_linearize_experiment(&p, 0.0, 2 + i, &l, &err);
    if (!rc) rc = hs_linear_margins(l, 0.01, 1e5, &mg, &err);
    if (rc) print_error("%s at %g s: %s\n", name, h, err.msg);
    assert_int_equal(rc, HS_OK);
    hs_linear_free(&l);
    print_message("%-9s h %-6g delay %-6g valve %d: GM %.3g dB at %.4g Hz, PM %.3g deg at "
                  "%.4g Hz, disk %.3f\n", name, h, delay, i + 1, mg.gain_margin_db,
                  mg.gain_margin_freq, mg.phase_margin_deg, mg.phase_margin_freq, mg.disk_alpha);
    gm[i] = mg.gain_margin_db;
    pm[i] = mg.phase_margin_deg;
  }
}

static void test_margins_at_each_period(void **state) {
  (void)state;
  static const struct {
    const char *name;
    double h, delay;
  } cases[] = {{"line-full", 0.0, 0.0},  {"line-full", 5e-4, 0.0}, {"line-full", 1e-3, 0.0},
               {"line-full", 2e-3, 0.0}, {"line-full", 1e-3, 1e-3}, {"deboning", 1e-3, 0.0},
               {"line-lqg", 2e-3, 0.0}};
  for (size_t k = 0; k < sizeof cases / sizeof cases[0]; ++k) {
    double gm[2], pm[2];
    margins_of(cases[k].name, cases[k].h, cases[k].delay, gm, pm);
    for (int i = 0; i < 2; ++i) {
      assert_true(gm[i] >= GOAL_GM);
      assert_true(pm[i] >= GOAL_PM);
    }
  }
}

/* The design's slowest regulator pole pair (s = ln(mu) / h: the twist mode it damps) is a mode of the
 * sampled nonlinear loop linearised at rest (hs_linearize_experiment: the loop's map over
 * one period, finite differences of the whole simulation), within 15 % in s (the design
 * model has the valve as one lag: 8 % at 1 ms, 10 % at 2 ms). */
static void test_design_predicts_the_loop(void **state) {
  (void)state;
  const double hs[2] = {1e-3, 2e-3};
  for (int c = 0; c < 2; ++c) {
    hs_experiment_params p;
    hs_j1_model lm;
    hs_j1_pd pd;
    line_model(&lm, &pd, &p, 0);
    p.control.sample_period = hs[c];
    hs_lqg g;
    hs_error err = {0};
    assert_int_equal(hs_lqg_design(&lm, &pd, &p.control.motion.damping, hs[c], 0, &g, &err),
                     HS_OK);
    double complex sd = 0.0;
    double zmin = NAN, fmin_s = INFINITY;
    for (int i = 0; i < g.n; ++i) {
      const double complex s = clog(g.mu_re[i] + I * g.mu_im[i]) / hs[c];
      if (!(cimag(s) > 1e-3 * cabs(s))) continue; /* complex pairs: the modes, not the lags */
      if (cabs(s) < fmin_s) {
        fmin_s = cabs(s);
        zmin = -creal(s) / cabs(s);
        sd = s;
      }
    }
    assert_true(isfinite(zmin));
    hs_linear *l = NULL;
    assert_int_equal(hs_linearize_experiment(&p, 0.0, 1, &l, &err), HS_OK);
    hs_mode *md = malloc(sizeof *md * (size_t)l->nx);
    assert_non_null(md);
    int nm = 0;
    assert_int_equal(hs_linear_modes(l, md, &nm, &err), HS_OK);
    double best = INFINITY;
    int kb = -1;
    for (int k = 0; k < nm; ++k) {
      if (!isfinite(md[k].re)) continue;
      const double d = cabs(md[k].re + I * fabs(md[k].im) - sd);
      if (d < best) {
        best = d;
        kb = k;
      }
    }
    assert_true(kb >= 0);
    print_message("h %g s: design pair %.4g%+.4gi 1/s (%.3g Hz, zeta %.3f); loop mode %d "
                  "%.4g%+.4gi (%s), |difference| %.3g 1/s\n", hs[c], creal(sd), cimag(sd),
                  cabs(sd) / (2.0 * HS_PI), zmin, kb + 1, md[kb].re,
                  fabs(md[kb].im), md[kb].label, best);
    assert_true(best < 0.15 * cabs(sd));
    free(md);
    hs_linear_free(&l);
  }
}

static void test_no_chatter_at_1_and_2_khz(void **state) {
  (void)state;
  static const char *const names[] = {"line-full", "line-lqg", "deboning"};
  const double hs[2] = {1e-3, 5e-4};
  for (int c = 0; c < 3; ++c)
    for (int k = 0; k < 2; ++k) {
      hs_experiment_params p;
      assert_int_equal(hs_experiment_preset(names[c], &p), HS_OK);
      p.control.sample_period = hs[k];
      hs_experiment *e = NULL;
      hs_error err = {0};
      int rc = hs_experiment_create(&p, &e, &err);
      if (rc) print_error("%s at %g s: %s\n", names[c], hs[k], err.msg);
      assert_int_equal(rc, HS_OK);
      rc = hs_experiment_run(e, &err);
      assert_int_equal(rc, HS_OK);
      hs_summary s;
      hs_experiment_summary(e, &s);
      const hs_model *m = hs_experiment_model(e);
      print_message("%-9s at %g s: standstill valve commands %.3g, %.3g V RMS, supply %.4g "
                    "L/min; path %.4g mm, cut RMS %.4g mm\n", names[c], hs[k],
                    s.standstill_cmd_rms[0], s.standstill_cmd_rms[1],
                    6e4 * s.standstill_supply_flow, 1e3 * s.max_dev, 1e3 * s.cut_rms_error);
      for (int i = 0; i < 2; ++i) {
        assert_true(isfinite(s.standstill_cmd_rms[i]));
        assert_true(s.standstill_cmd_rms[i] < 0.01 * m->valve[i].rated_command);
      }
      assert_true(s.standstill_supply_flow < 0.01 * m->valve[0].p.rated_flow);
      hs_experiment_free(&e);
    }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_design_model_is_the_sampled_loop),
      cmocka_unit_test(test_bias_state_is_offset_free),
      cmocka_unit_test(test_bias_state_holds_unknown_friction),
      cmocka_unit_test(test_margins_at_each_period),
      cmocka_unit_test(test_design_predicts_the_loop),
      cmocka_unit_test(test_no_chatter_at_1_and_2_khz),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
