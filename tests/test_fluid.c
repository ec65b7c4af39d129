/* Fluid properties and the cavitation behaviour of the plant.
 *   - effective bulk modulus against an independently written series-compliance formula
 *     (liquid volume V_l with compliance V_l/beta, air volume V_a = V_a0 (p0/p)^(1/n)
 *     with compliance V_a/(n p), and below 1 atm the released gas of fluid.h, its
 *     compliance by differences of its volume), its liquid limit at high pressure and
 *     beta_e -> n p as p -> 0;
 *   - a closed chamber of air-free oil expanded: the pressure from integrating the
 *     modulus equals the one at which liquid plus released gas fill the new volume (the
 *     oil's mass conserved), approaches 0 Pa absolute and never crosses it;
 *   - the two-regime orifice law: turbulent value k sqrt(dp), value and slope continuous
 *     at the transition, odd, monotone, slope = finite differences of the value;
 *   - braking with blocked valves: an expanding chamber's absolute pressure stays > 0 and
 *     the braking torque never exceeds D_M (p_other - 0), with 0.5 % air and without any
 *     entrained air (which drove the pressure below absolute zero before the released
 *     gas was modelled);
 *   - arm-step without entrained air under every solver: exit OK with the lowest chamber
 *     pressure >= 0 absolute (it was -0.45 MPa with exit 0). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "hscara/experiment.h"
#include "hscara/fluid.h"
#include "hscara/io.h"
#include "hscara/plant.h"
#include "hscara/sim.h"
#include "testutil.h"

/* Volume of gas released from solution per volume of liquid at absolute pressure p
 * (fluid.h): x (ps - p)^3 / (ps^2 p) below ps = 1 atm, none above. */
static double released(double p) {
  const double ps = 101325.0, x = HS_FLUID_AIR_RELEASE;
  return p < ps ? x * pow(ps - p, 3.0) / (ps * ps * p) : 0.0;
}

static double beta_series(double beta_l, double air_frac, double p0, double n, double p) {
  double vl = 1.0 - air_frac;                       /* liquid volume (its own change ignored,
                                                       as R = V_a/V_l in fluid.h) */
  double va = air_frac * pow(p0 / p, 1.0 / n);      /* p V^n = const */
  double vr = vl * released(p);                     /* gas out of solution */
  const double h = 1e-6 * p;                        /* its compliance by differences */
  double cr = -vl * (released(p + h) - released(p - h)) / (2.0 * h);
  return (vl + va + vr) / (vl / beta_l + va / (n * p) + cr); /* -V / (dV/dp) */
}

static void test_bulk_modulus(void **state) {
  (void)state;
  const double ns[2] = {1.0, 1.4};
  for (int k = 0; k < 2; ++k) {
    hs_fluid_params fp;
    hs_fluid_params_default(&fp);
    fp.polytropic_index = ns[k];
    hs_fluid f;
    assert_int_equal(hs_fluid_init(&f, &fp, NULL), HS_OK);
    double prev = 0.0, prev_dev = INFINITY;
    for (double p = 1.0; p <= 2e8; p *= 1.1) {
      double b = hs_fluid_bulk_modulus(&f, p);
      double ref = beta_series(fp.bulk_modulus, fp.air_fraction, fp.air_ref_pressure, ns[k], p);
      /* exact where there is no released gas, else to the differences' accuracy */
      assert_rel(b, ref, p >= 101325.0 ? 1e-12 : 1e-8, 0.0);
      assert_true(b > prev); /* stiffer as the air is compressed */
      prev = b;
    }
    /* liquid value at high pressure */
    double hi = hs_fluid_bulk_modulus(&f, 100e6);
    assert_true(hi < fp.bulk_modulus && hi > 0.999 * fp.bulk_modulus);
    /* isothermal: beta_e / p -> 1 from above as p -> 0 (the deviation ~ 1/R shrinks);
     * adiabatic entrained air: between the released gas's p and the air's n p, nearer
     * p as the released gas (~1/p) outgrows the air (~p^(-1/n)) */
    for (double p = 1e4; p >= 1.0; p /= 10.0) {
      double b = hs_fluid_bulk_modulus(&f, p);
      double dev = b / (ns[k] * p) - 1.0;
      if (ns[k] == 1.0) assert_true(dev > 0.0 && dev < prev_dev);
      else if (p <= 10.0) assert_true(b > p && b < ns[k] * p);
      prev_dev = dev;
    }
    print_message("n = %.1f: beta_e(100 MPa)/beta = %.6f, beta_e(1 Pa)/(n p) - 1 = %.3g\n",
                  ns[k], hi / fp.bulk_modulus, prev_dev);
    if (ns[k] == 1.0) assert_true(prev_dev < 3e-3);
    /* trial states of a solver at p <= 0 stay defined and positive */
    for (double p = 0.0; p >= -1e7; p = p * 10.0 - 1.0) {
      double b = hs_fluid_bulk_modulus(&f, p);
      assert_true(isfinite(b) && b > 0.0);
    }
  }
  /* no entrained air: the liquid's modulus from 1 atm up, the released gas below it */
  hs_fluid_params fp;
  hs_fluid_params_default(&fp);
  fp.air_fraction = 0.0;
  hs_fluid f;
  assert_int_equal(hs_fluid_init(&f, &fp, NULL), HS_OK);
  assert_true(hs_fluid_bulk_modulus(&f, 101325.0) == fp.bulk_modulus);
  assert_true(hs_fluid_bulk_modulus(&f, 3e7) == fp.bulk_modulus);
  double prev = 0.0;
  for (double p = 1.0; p < 101325.0; p *= 1.05) {
    double b = hs_fluid_bulk_modulus(&f, p);
    assert_rel(b, beta_series(fp.bulk_modulus, 0.0, 1e5, 1.0, p), 1e-8, 0.0);
    assert_true(b > prev && b < fp.bulk_modulus);
    prev = b;
  }
  /* beta_e -> p (isothermal released gas) as p -> 0, the deviation ~ 1/G = p/(x ps):
   * 1 % at 1 Pa; finite and positive below 0 */
  assert_rel(hs_fluid_bulk_modulus(&f, 1.0), 1.0, 1.2 / (HS_FLUID_AIR_RELEASE * 101325.0), 0.0);
  for (double p = 0.0; p >= -1e7; p = p * 10.0 - 1.0) {
    double b = hs_fluid_bulk_modulus(&f, p);
    assert_true(isfinite(b) && b > 0.0);
  }
  /* continuous with its slope at 1 atm */
  const double ps = 101325.0, e = 1e-3;
  double b0 = hs_fluid_bulk_modulus(&f, ps - e), b1 = hs_fluid_bulk_modulus(&f, ps + e);
  assert_rel(b0, b1, 1e-9, 0.0);
  double s0 = (hs_fluid_bulk_modulus(&f, ps - e) - hs_fluid_bulk_modulus(&f, ps - 1e3)) / (1e3 - e);
  assert_true(fabs(s0) < 5e-3 * fp.bulk_modulus / 1e3); /* slope -> 0 as the gas vanishes */
}

/* Liquid volume per unit of liquid at p0: V_l(p) = exp(-(p - p0)/beta) (constant beta);
 * the chamber holds that liquid and the gas released from it. */
static double chamber_volume(double p, double p0, double beta) {
  return exp(-(p - p0) / beta) * (1.0 + released(p));
}

/* The pressure at which the oil of a chamber fills volume v (bisection on the monotone
 * chamber_volume). */
static double pressure_for_volume(double v, double p0, double beta) {
  double lo = 1e-9, hi = p0;
  for (int i = 0; i < 200; ++i) {
    double mid = 0.5 * (lo + hi);
    if (chamber_volume(mid, p0, beta) > v) lo = mid;
    else hi = mid;
  }
  return 0.5 * (lo + hi);
}

static void test_closed_chamber_expansion(void **state) {
  (void)state;
  hs_fluid_params fp;
  hs_fluid_params_default(&fp);
  fp.air_fraction = 0.0;
  hs_fluid f;
  assert_int_equal(hs_fluid_init(&f, &fp, NULL), HS_OK);
  /* dp/d(ln V) = -beta_e(p), from 2 bar absolute, RK4 in ln V */
  const double p0 = 2e5;
  double p = p0, lnv = 0.0, pmin = INFINITY;
  const double targets[] = {1.0001, 1.001, 1.01, 1.1, 2.0, 10.0, 100.0};
  int next = 0;
  const int nstep = 2000000;
  const double lnv_end = log(100.0), h = lnv_end / nstep;
  for (int i = 0; i < nstep && next < 7; ++i) {
    double k1 = -hs_fluid_bulk_modulus(&f, p), k2 = -hs_fluid_bulk_modulus(&f, p + 0.5 * h * k1);
    double k3 = -hs_fluid_bulk_modulus(&f, p + 0.5 * h * k2), k4 = -hs_fluid_bulk_modulus(&f, p + h * k3);
    p += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    lnv += h;
    pmin = fmin(pmin, p);
    assert_true(p > 0.0);
    while (next < 7 && lnv >= log(targets[next]) - 0.5 * h) {
      /* the liquid's own expansion (p0 - p)/beta ~ 2e-4 is first-order in the modulus
       * (fluid.h ignores it in the gas term): well inside 1e-3 */
      double ref = pressure_for_volume(exp(lnv), p0, fp.bulk_modulus);
      print_message("V/V0 = %-7g p = %.6g Pa abs (volumes of liquid and gas: %.6g)\n",
                    targets[next], p, ref);
      assert_rel(p, ref, 1e-3, 1e-3);
      ++next;
    }
  }
  assert_int_equal(next, 7);
  /* at 100 V0 nearly all of the volume is released gas: p ~ x ps / 99 */
  assert_true(pmin > 0.0 && pmin < 2.0 * HS_FLUID_AIR_RELEASE * 101325.0 / 99.0);
}

/* The figures docs/model.md quotes for the default oil (0.5 % air at 1 atm, isothermal):
 * with y = R0 p0 = 0.005/0.995 * 101325 Pa, beta_e/beta_l = (1 + y/p)/(1 + y beta_l/p^2)
 * is 0.9466 at 3 MPa absolute, and 0.99 where 0.01 p^2 + y p - 0.99 y beta_l = 0, i.e. at
 * p = (-y + sqrt(y^2 + 0.0396 y beta_l)) / 0.02 = 7.07 MPa absolute. */
static void test_bulk_modulus_documented_figures(void **state) {
  (void)state;
  hs_fluid_params fp;
  hs_fluid_params_default(&fp);
  hs_fluid f;
  assert_int_equal(hs_fluid_init(&f, &fp, NULL), HS_OK);
  const double y = 0.005 / 0.995 * 101325.0, bl = 1e9;
  assert_rel(hs_fluid_bulk_modulus(&f, 3e6) / bl, 0.9466, 2e-4, 0.0);
  const double p1 = (-y + sqrt(y * y + 0.0396 * y * bl)) / 0.02;
  assert_rel(p1, 7.07e6, 1e-3, 0.0);
  assert_rel(hs_fluid_bulk_modulus(&f, p1) / bl, 0.99, 1e-9, 0.0);
}

static void test_orifice_law(void **state) {
  (void)state;
  const double k = 3.3e-7, ptr = 1e5;
  /* turbulent branch: k sqrt(dp) */
  for (double dp = ptr; dp < 3e7; dp *= 1.7) {
    assert_rel(hs_orifice_flow(k, dp, ptr), k * sqrt(dp), 1e-14, 0.0);
    assert_rel(hs_orifice_slope(k, dp, ptr), 0.5 * k / sqrt(dp), 1e-14, 0.0);
  }
  /* continuity of value and slope at |dp| = p_tr, from both sides */
  const double e = 1e-9;
  for (int s = -1; s <= 1; s += 2) {
    double lo = s * ptr * (1.0 - e), hi = s * ptr * (1.0 + e);
    double q0 = hs_orifice_flow(k, lo, ptr), q1 = hs_orifice_flow(k, hi, ptr);
    double g0 = hs_orifice_slope(k, lo, ptr), g1 = hs_orifice_slope(k, hi, ptr);
    assert_rel(q1 - q0, g1 * (hi - lo), 1e-3, 1e-30); /* no jump beyond the slope */
    assert_rel(g0, g1, 1e-8, 0.0);
    assert_rel(g1, 0.5 * k / sqrt(ptr), 1e-8, 0.0);
  }
  /* odd, monotone, slope = derivative of the value */
  double prev = -INFINITY;
  for (int i = -4000; i <= 4000; ++i) {
    double dp = 3.0 * ptr * i / 4000.0;
    double q = hs_orifice_flow(k, dp, ptr);
    assert_true(q == -hs_orifice_flow(k, -dp, ptr));
    assert_true(q > prev);
    prev = q;
    double h = 1e-3;
    double fd = (hs_orifice_flow(k, dp + h, ptr) - hs_orifice_flow(k, dp - h, ptr)) / (2.0 * h);
    if (fabs(fabs(dp) - ptr) > 2.0 * h)
      assert_rel(hs_orifice_slope(k, dp, ptr), fd, 1e-6, 0.0);
  }
  /* finite slope at zero drop: 5/4 k / sqrt(p_tr) (laminar regime) */
  assert_rel(hs_orifice_slope(k, 0.0, ptr), 1.25 * k / sqrt(ptr), 1e-14, 0.0);
}

typedef struct brake_ctx {
  const hs_model *m;
  double p_min;        /* Pa abs, lowest chamber pressure seen */
  double excess;       /* max of |T_hyd| - D (p_high - 0), should stay <= 0 */
  double t_max;        /* N m, largest braking torque seen */
  double omega_min;    /* rad/s, joint 1 speed: it must actually be braked */
} brake_ctx;

static int brake_observe(void *ctx, double t, const double *x, const double u[2]) {
  brake_ctx *c = ctx;
  const hs_model *m = c->m;
  double *xd = malloc(sizeof(double) * (size_t)m->nx);
  assert_non_null(xd);
  hs_plant_out out;
  hs_plant_deriv(m, t, x, u, xd, &out);
  free(xd);
  for (int i = 0; i < 2; ++i) {
    double pa = x[m->off_pa[i]], pb = x[m->off_pb[i]];
    c->p_min = fmin(c->p_min, fmin(pa, pb));
    double bound = m->actuator[i].p.displacement * fmax(pa, pb);
    c->excess = fmax(c->excess, fabs(out.torque_hyd[i]) - bound);
    if (i == 0) c->t_max = fmax(c->t_max, fabs(out.torque_hyd[i]));
  }
  c->omega_min = fmin(c->omega_min, x[m->off_qd]);
  return 0;
}

static void braking_run(double air_fraction, brake_ctx *c) {
  hs_plant_params p;
  hs_plant_params_default(&p);
  p.column.segments = 0;
  p.fluid.air_fraction = air_fraction;
  /* no cross-port leak: it would refill the expanding chamber and hide the cavitation */
  for (int i = 0; i < 2; ++i) p.actuator[i].leak_laminar = 0.0;
  hs_model *m = NULL;
  assert_int_equal(hs_model_create(&p, &m, NULL), HS_OK);
  double *x = calloc((size_t)m->nx, sizeof *x);
  assert_non_null(x);
  double theta[2] = {-20.0 * HS_DEG, 70.0 * HS_DEG};
  hs_model_rest_state(m, theta, x);
  x[m->off_qd] = 4.0;      /* joint 1 spinning towards +: chamber A expands */
  x[m->off_qd + 1] = -1.0;
  hs_sim sim;
  assert_int_equal(hs_sim_create(&sim, m, NULL), HS_OK);
  hs_sim_config cfg;
  hs_sim_config_default(&cfg);
  cfg.dt = 1e-5;
  cfg.duration = 0.04;
  cfg.output_every = 1;
  c->m = m;
  c->p_min = INFINITY;
  c->excess = -INFINITY;
  c->t_max = 0.0;
  c->omega_min = INFINITY;
  hs_error err;
  int rc = hs_sim_run(&sim, &cfg, x, NULL, NULL, NULL, brake_observe, c, &err);
  assert_int_equal(rc, HS_OK);
  /* the stops were not what braked it */
  assert_true(x[m->off_q] < p.actuator[0].angle_max);
  hs_sim_free(&sim);
  free(x);
  hs_model_free(&m);
}

static void test_cavitation_braking(void **state) {
  (void)state;
  brake_ctx c;
  braking_run(0.005, &c);
  print_message("braking with 0.5 %% air: min p = %.4g Pa abs, peak torque %.4g N m, "
                "omega1 reversed to %.3g rad/s\n",
                c.p_min, c.t_max, c.omega_min);
  assert_true(c.p_min > 0.0);
  assert_true(c.p_min < 0.1e6);   /* the expanding chamber did cavitate */
  assert_true(c.excess <= 1e-9);  /* |T| <= D_M (p_other - 0) */
  assert_true(c.omega_min < 0.0); /* the arm was stopped and thrown back */
  brake_ctx c0;
  braking_run(0.0, &c0);
  print_message("same without entrained air: min p = %.4g Pa abs, peak torque %.4g N m\n",
                c0.p_min, c0.t_max);
  assert_true(c0.p_min > 0.0);
  assert_true(c0.p_min < 0.1e6);
  assert_true(c0.excess <= 1e-9);
  assert_true(c0.omega_min < 0.0);
}

/* hscara issue 21 item 5: `run arm-step --set plant.fluid.air_fraction=0` ended with the
 * lowest chamber at -0.4455 MPa absolute and exit 0, under every solver. */
static void test_no_air_every_solver(void **state) {
  (void)state;
  static const char *const methods[] = {"rk4", "heun", "rosenbrock", "dopri5", "bdf", "adams"};
  for (int k = 0; k < 6; ++k) {
    hs_experiment_params p;
    assert_int_equal(hs_experiment_preset("arm-step", &p), HS_OK);
    hs_error err = {0};
    char set[64];
    assert_int_equal(hs_param_set(&p, "plant.fluid.air_fraction=0", &err), HS_OK);
    snprintf(set, sizeof set, "solver.method=%s", methods[k]);
    assert_int_equal(hs_param_set(&p, set, &err), HS_OK);
    assert_int_equal(hs_param_set(&p, "solver.duration_s=0.2", &err), HS_OK);
    hs_experiment *e = NULL;
    assert_int_equal(hs_experiment_create(&p, &e, &err), HS_OK);
    int rc = hs_experiment_run(e, &err);
    hs_summary s;
    hs_experiment_summary(e, &s);
    print_message("%-10s rc %d, lowest chamber %.5g Pa abs %s\n", methods[k], rc,
                  s.min_chamber_pressure, rc ? err.msg : "");
    assert_int_equal(rc, HS_OK);
    assert_true(s.min_chamber_pressure >= 0.0);
    /* it did cavitate: the expanding chamber went below the saturation pressure */
    assert_true(s.min_chamber_pressure < 101325.0);
    hs_experiment_free(&e);
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_bulk_modulus),
      cmocka_unit_test(test_bulk_modulus_documented_figures),
      cmocka_unit_test(test_orifice_law),
      cmocka_unit_test(test_cavitation_braking),
      cmocka_unit_test(test_closed_chamber_expansion),
      cmocka_unit_test(test_no_air_every_solver),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
