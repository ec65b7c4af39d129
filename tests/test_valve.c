/* Servo valve against the datasheet and closed-form responses:
 *   - rated flow at the rated drop (G761: 7 MPa total = 3.5 MPa per land), the square-root
 *     law Q = Cd A sqrt(2 dp / rho) away from it;
 *   - flow continuous, monotone and of finite slope through zero land pressure drop;
 *   - port directions for spool > 0 and < 0;
 *   - underlap null leakage 2 K x_u sqrt((Ps - Pt)/2) at Pa = Pb = (Ps + Pt)/2 and the
 *     doubled null flow gain of an underlapped valve;
 *   - the fitted second-order spool: |H| = -3 dB at f3 and -90 deg at f90, by evaluating
 *     H(jw) = wn^2 / (wn^2 - w^2 + 2 j zeta wn w) and by driving hs_valve_deriv with a sine;
 *   - step responses integrated with hs_rk4_step on hs_valve_deriv: first-order spool
 *     1 - exp(-t/tau), coil current u/R (1 - exp(-t R/L)), the two lags in cascade, the
 *     overdamped second-order spool. */
#include <math.h>
#include <string.h>

#include "hscara/sim.h"
#include "hscara/valve.h"
#include "testutil.h"

static const double PS = 20.7e6 + HS_P_ATM, PT = HS_P_ATM;

static void make_valve(hs_valve *v, hs_valve_params *p) {
  hs_valve_params_default(p);
  p->rated_flow = 38.0 / 60000.0; /* the datasheet size these tests quote */
  assert_int_equal(hs_valve_init(v, p, "valve", NULL), HS_OK);
}

static void test_rated_flow(void **state) {
  (void)state;
  hs_valve_params p;
  hs_valve v;
  make_valve(&v, &p);
  const double q_rated = 38.0 / 60000.0, land = 3.5e6, rho = 870.0;
  double qa, qb;
  /* full opening, 3.5 MPa across each land: P -> A and B -> T */
  hs_valve_flows(&v, 1.0, PS, PT, PS - land, PT + land, &qa, &qb);
  assert_rel(qa, q_rated, 1e-12, 0.0);
  assert_rel(qb, -q_rated, 1e-12, 0.0);
  /* reversed spool, same drops on the other lands */
  hs_valve_flows(&v, -1.0, PS, PT, PT + land, PS - land, &qa, &qb);
  assert_rel(qa, -q_rated, 1e-12, 0.0);
  assert_rel(qb, q_rated, 1e-12, 0.0);
  /* beyond the stroke the spool is at its end: same flow */
  hs_valve_flows(&v, 1.7, PS, PT, PS - land, PT + land, &qa, &qb);
  assert_rel(qa, q_rated, 1e-12, 0.0);
  /* orifice law: Q = Cd A(x) sqrt(2 dp / rho), A linear in x; Cd A_max from the datasheet */
  double cd_a = q_rated / sqrt(2.0 * land / rho);
  const double xs[3] = {0.1, 0.37, 0.8}, dps[3] = {2e5, 5e6, 1.9e7};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      hs_valve_flows(&v, xs[i], PS, PT, PS - dps[j], PT + dps[j], &qa, &qb);
      double ref = cd_a * xs[i] * sqrt(2.0 * dps[j] / rho);
      assert_rel(qa, ref, 1e-12, 0.0);
      assert_rel(qb, -ref, 1e-12, 0.0);
    }
  /* critically lapped: blocked at spool 0 whatever the pressures */
  hs_valve_flows(&v, 0.0, PS, PT, 3e6, 15e6, &qa, &qb);
  assert_true(qa == 0.0 && qb == 0.0);
}

static void test_flow_through_zero_drop(void **state) {
  (void)state;
  hs_valve_params p;
  hs_valve v;
  make_valve(&v, &p);
  const double x = 0.6, ptr = p.transition_dp;
  const double k = (38.0 / 60000.0) / sqrt(3.5e6);
  /* the steepest a regularised land may be: its laminar slope at dp = 0 (finite) */
  const double slope_max = 1.25 * k * x / sqrt(ptr);
  const int n = 20001;
  const double span = 4.0 * ptr, step = 2.0 * span / (n - 1);
  double q_prev = 0.0, max_slope = 0.0;
  for (int i = 0; i < n; ++i) {
    double pa = PS - span + i * step; /* drop Ps - Pa from +span to -span */
    double qa, qb;
    hs_valve_flows(&v, x, PS, PT, pa, 2e6, &qa, &qb);
    if (i > 0) {
      double s = (q_prev - qa) / step;
      assert_true(s > 0.0);                         /* strictly monotone */
      assert_true(s <= slope_max * (1.0 + 1e-6));   /* finite, bounded slope */
      if (s > max_slope) max_slope = s;
    }
    q_prev = qa;
  }
  /* no flow at zero drop, and the slope there is the laminar one */
  double qa0, qb0, qa1, qb1;
  hs_valve_flows(&v, x, PS, PT, PS, 2e6, &qa0, &qb0);
  assert_rel(qa0, 0.0, 1e-15, 1e-9);
  hs_valve_flows(&v, x, PS, PT, PS - 1.0, 2e6, &qa1, &qb1);
  assert_rel(qa1 - qa0, slope_max * 1.0, 1e-6, 0.0);
  print_message("through zero drop: largest discrete slope %.4g of the bound %.4g m^3/(s Pa)\n",
                max_slope, slope_max);
}

static void test_directions(void **state) {
  (void)state;
  hs_valve_params p;
  hs_valve v;
  make_valve(&v, &p);
  uint64_t rng = 99;
  for (int i = 0; i < 500; ++i) {
    double pa = hs_test_uniform(&rng, PT + 2e5, PS - 2e5);
    double pb = hs_test_uniform(&rng, PT + 2e5, PS - 2e5);
    double x = hs_test_uniform(&rng, 0.01, 1.0);
    double qa, qb;
    hs_valve_flows(&v, x, PS, PT, pa, pb, &qa, &qb);
    assert_true(qa > 0.0 && qb < 0.0); /* supply -> A, B -> tank */
    hs_valve_flows(&v, -x, PS, PT, pa, pb, &qa, &qb);
    assert_true(qa < 0.0 && qb > 0.0); /* A -> tank, supply -> B */
  }
}

static void test_underlap_null_leakage(void **state) {
  (void)state;
  hs_valve_params p;
  hs_valve_params_default(&p);
  const double xu = 0.03;
  p.underlap = xu;
  hs_valve v;
  assert_int_equal(hs_valve_init(&v, &p, "valve", NULL), HS_OK);
  const double K = p.rated_flow / sqrt(0.5 * p.rated_dp); /* per land at full opening */
  const double pm = 0.5 * (PS + PT);
  double qa, qb;
  /* blocked ports hold at the mean pressure: A and B each receive as much as they lose */
  hs_valve_flows(&v, 0.0, PS, PT, pm, pm, &qa, &qb);
  assert_rel(qa, 0.0, 1e-12, K * xu * sqrt(PS - pm));
  assert_rel(qb, 0.0, 1e-12, K * xu * sqrt(PS - pm));
  /* the supply flow P -> A and P -> B: set the tank argument to pm so the A -> T and
   * B -> T lands see no drop and only the supply lands remain */
  double qpa, qpb, dummy;
  hs_valve_flows(&v, 0.0, PS, pm, pm, pm, &qpa, &dummy);
  hs_valve_flows(&v, 0.0, PS, pm, pm, pm, &dummy, &qpb);
  double q_null = qpa + qpb;
  double ref = 2.0 * K * xu * sqrt(0.5 * (PS - PT));
  print_message("null leakage %.6g L/min (analytic %.6g L/min)\n", q_null * 60000.0,
                ref * 60000.0);
  assert_rel(q_null, ref, 1e-12, 0.0);
  /* null flow gain at Pa = Pb = pm: both lands of a port act, twice the lapped gain */
  const double dx = 1e-4;
  hs_valve_flows(&v, dx, PS, PT, pm, pm, &qa, &qb);
  double gain = qa / dx;
  assert_rel(gain, K * (sqrt(PS - pm) + sqrt(pm - PT)), 1e-12, 0.0);
  /* beyond the underlap the valve is a lapped valve shifted by xu */
  hs_valve_flows(&v, 0.5, PS, PT, 8e6, 6e6, &qa, &qb);
  assert_rel(qa, K * (0.5 + xu) * sqrt(PS - 8e6), 1e-12, 0.0);
}

/* |H(jw)| and arg H(jw) of wn^2 / (s^2 + 2 zeta wn s + wn^2) */
static void h2(double wn, double zeta, double w, double *mag, double *phase) {
  double re = wn * wn - w * w, im = 2.0 * zeta * wn * w;
  *mag = wn * wn / sqrt(re * re + im * im);
  *phase = -atan2(im, re);
}

static void test_second_order_fit(void **state) {
  (void)state;
  double wn, zeta, mag, ph;
  assert_int_equal(hs_valve_fit_second_order(120.0, 200.0, &wn, &zeta), HS_OK);
  h2(wn, zeta, 2.0 * HS_PI * 120.0, &mag, &ph);
  assert_rel(20.0 * log10(mag), -10.0 * log10(2.0), 1e-10, 0.0); /* -3.0103 dB */
  h2(wn, zeta, 2.0 * HS_PI * 200.0, &mag, &ph);
  assert_rel(ph, -0.5 * HS_PI, 1e-12, 0.0);
  /* a second-order fit through the catalogue's -3 dB / 120 Hz and -90 deg / 200 Hz points
   has zeta ~ 1.05 (by hand: 200 Hz is then wn, and |H(120 Hz)| = 1/sqrt(2) gives zeta) */
  assert_rel(zeta, 1.05, 0.01, 0.0);
  print_message("G761 fit: wn = %.6g rad/s, zeta = %.6g\n", wn, zeta);
  /* other valid pairs, including an underdamped fit with f3 > f90 */
  const double pairs[3][2] = {{60.0, 90.0}, {150.0, 160.0}, {280.0, 200.0}};
  for (int i = 0; i < 3; ++i) {
    assert_int_equal(hs_valve_fit_second_order(pairs[i][0], pairs[i][1], &wn, &zeta), HS_OK);
    h2(wn, zeta, 2.0 * HS_PI * pairs[i][0], &mag, &ph);
    assert_rel(mag * mag, 0.5, 1e-10, 0.0);
    h2(wn, zeta, 2.0 * HS_PI * pairs[i][1], &mag, &ph);
    assert_rel(ph, -0.5 * HS_PI, 1e-12, 0.0);
  }
  /* the limit: a -3 dB point exists only for f3 / f90 < sqrt(1 + sqrt(2)) = 1.5538 */
  const double rlim = sqrt(1.0 + sqrt(2.0));
  assert_int_equal(hs_valve_fit_second_order(200.0 * rlim * 0.999, 200.0, &wn, &zeta), HS_OK);
  h2(wn, zeta, 2.0 * HS_PI * 200.0 * rlim * 0.999, &mag, &ph);
  assert_rel(mag * mag, 0.5, 1e-9, 0.0);
  assert_int_equal(hs_valve_fit_second_order(200.0 * rlim * 1.001, 200.0, &wn, &zeta), HS_EINVAL);
  assert_int_equal(hs_valve_fit_second_order(400.0, 200.0, &wn, &zeta), HS_EINVAL);
  assert_int_equal(hs_valve_fit_second_order(-1.0, 200.0, &wn, &zeta), HS_EINVAL);
  /* first order: |1/(1 + j w tau)| = 1/sqrt(2) at f3 */
  double tau = hs_valve_fit_first_order(120.0), w3 = 2.0 * HS_PI * 120.0;
  assert_rel(1.0 / sqrt(1.0 + w3 * w3 * tau * tau), sqrt(0.5), 1e-12, 0.0);
}

typedef struct valve_ctx {
  const hs_valve *v;
  double amp, w;   /* command u(t) = amp for w = 0, amp sin(w t) otherwise */
} valve_ctx;

static int valve_rhs(void *ctx, double t, const double *x, double *xd) {
  const valve_ctx *c = ctx;
  double u = c->w == 0.0 ? c->amp : c->amp * sin(c->w * t);
  hs_valve_deriv(c->v, x, u, xd);
  return 0;
}

/* the spool of hs_valve_deriv driven by a sine: amplitude ratio and phase by projecting
 * the steady response on sin/cos over whole periods */
static void measured_response(const hs_valve *v, double f, double *mag, double *phase) {
  hs_rk4 rk;
  assert_int_equal(hs_rk4_init(&rk, v->nstate, NULL), HS_OK);
  double x[3] = {0, 0, 0};
  const double w = 2.0 * HS_PI * f, period = 1.0 / f;
  const int per = 2000;
  const double dt = period / per;
  valve_ctx c = {v, v->p.rated_current * 0.5, w};
  const int settle = (int)ceil(0.03 / period); /* 30 ms: > 25 time constants */
  double t = 0.0, sc = 0.0, cc = 0.0;
  long k = 0;
  for (; k < (long)settle * per; ++k, t = (double)k * dt) hs_rk4_step(&rk, valve_rhs, &c, t, dt, x);
  const int ncyc = 10;
  /* trapezoid over whole periods of a periodic signal: spectrally accurate */
  for (long j = 0; j < (long)ncyc * per; ++j, ++k) {
    t = (double)k * dt;
    double xs = x[v->off_spool];
    sc += xs * sin(w * t);
    cc += xs * cos(w * t);
    hs_rk4_step(&rk, valve_rhs, &c, t, dt, x);
  }
  sc *= 2.0 / (ncyc * per);
  cc *= 2.0 / (ncyc * per);
  *mag = sqrt(sc * sc + cc * cc) / 0.5;
  *phase = atan2(cc, sc);
  hs_rk4_free(&rk);
}

static void test_second_order_spool_frequency_response(void **state) {
  (void)state;
  hs_valve_params p;
  hs_valve_params_default(&p);
  p.coil_mode = HS_COIL_CURRENT;
  p.amp_time_constant = 0.0;
  p.spool_order = HS_SPOOL_SECOND;
  assert_int_equal(hs_valve_fit_second_order(120.0, 200.0, &p.spool_wn, &p.spool_zeta), HS_OK);
  hs_valve v;
  assert_int_equal(hs_valve_init(&v, &p, "valve", NULL), HS_OK);
  double mag, ph;
  measured_response(&v, 120.0, &mag, &ph);
  print_message("spool at 120 Hz: %.7f dB\n", 20.0 * log10(mag));
  assert_rel(20.0 * log10(mag), -10.0 * log10(2.0), 1e-4, 0.0);
  measured_response(&v, 200.0, &mag, &ph);
  print_message("spool at 200 Hz: %.7f deg\n", ph / HS_DEG);
  assert_rel(ph / HS_DEG, -90.0, 1e-5, 0.0);
}

static void step_run(const hs_valve *v, double u, double dt, int nsteps, double *x, double *t_end) {
  hs_rk4 rk;
  assert_int_equal(hs_rk4_init(&rk, v->nstate, NULL), HS_OK);
  valve_ctx c = {v, u, 0.0};
  for (int k = 0; k < nsteps; ++k) assert_int_equal(hs_rk4_step(&rk, valve_rhs, &c, k * dt, dt, x), 0);
  *t_end = nsteps * dt;
  hs_rk4_free(&rk);
}

static void test_step_responses(void **state) {
  (void)state;
  hs_valve_params p;
  hs_valve v;
  double x[3], t;
  /* current-driven ideal amplifier, first-order spool: x = (u/i_r)(1 - exp(-t/tau)) */
  hs_valve_params_default(&p);
  p.coil_mode = HS_COIL_CURRENT;
  p.spool_order = HS_SPOOL_FIRST;
  p.spool_time_constant = 1.33e-3;
  assert_int_equal(hs_valve_init(&v, &p, "valve", NULL), HS_OK);
  assert_int_equal(v.nstate, 1);
  const double u = 0.6 * p.rated_current, tau = p.spool_time_constant;
  for (int n = 1; n <= 400; n *= 20) {
    memset(x, 0, sizeof x);
    step_run(&v, u, tau / 100.0, n * 5, x, &t);
    assert_rel(x[v.off_spool], 0.6 * (1.0 - exp(-t / tau)), 1e-9, 0.6);
  }
  /* voltage-driven coil, first-order spool: i = u/R (1 - exp(-t R/L)); the spool follows
   * the two lags in cascade, x = X [1 - (tc e^(-t/tc) - ts e^(-t/ts)) / (tc - ts)] */
  hs_valve_params_default(&p);
  p.coil_mode = HS_COIL_VOLTAGE;
  p.spool_order = HS_SPOOL_FIRST;
  p.spool_time_constant = 1.33e-3;
  assert_int_equal(hs_valve_init(&v, &p, "valve", NULL), HS_OK);
  const double R = p.coil_resistance, L = p.coil_inductance, tc = L / R, ts = p.spool_time_constant;
  const double uv = 2.0; /* V */
  const double X = uv / R / p.rated_current;
  const int ns[3] = {100, 1000, 3000};
  for (int k = 0; k < 3; ++k) {
    memset(x, 0, sizeof x);
    step_run(&v, uv, 1e-5, ns[k], x, &t);
    assert_rel(x[v.off_coil], uv / R * (1.0 - exp(-t * R / L)), 1e-9, uv / R);
    double xs = X * (1.0 - (tc * exp(-t / tc) - ts * exp(-t / ts)) / (tc - ts));
    assert_rel(x[v.off_spool], xs, 1e-8, X);
  }
  /* current mode with an amplifier lag: i = u (1 - exp(-t/tau_amp)) */
  hs_valve_params_default(&p);
  p.coil_mode = HS_COIL_CURRENT;
  p.amp_time_constant = 5e-4;
  p.spool_order = HS_SPOOL_FIRST;
  assert_int_equal(hs_valve_init(&v, &p, "valve", NULL), HS_OK);
  memset(x, 0, sizeof x);
  step_run(&v, 0.02, 5e-6, 200, x, &t);
  assert_rel(x[v.off_coil], 0.02 * (1.0 - exp(-t / 5e-4)), 1e-9, 0.02);
  /* second-order overdamped spool, ideal current: roots s1,2 = -wn (zeta -+ sqrt(zeta^2-1)),
   * x = X [1 - (s2 e^(s1 t) - s1 e^(s2 t)) / (s2 - s1)] */
  hs_valve_params_default(&p);
  p.coil_mode = HS_COIL_CURRENT;
  p.spool_order = HS_SPOOL_SECOND;
  assert_int_equal(hs_valve_init(&v, &p, "valve", NULL), HS_OK);
  const double wn = p.spool_wn, z = p.spool_zeta;
  assert_true(z > 1.0);
  const double s1 = -wn * (z - sqrt(z * z - 1.0)), s2 = -wn * (z + sqrt(z * z - 1.0));
  for (int n = 50; n <= 800; n *= 4) {
    memset(x, 0, sizeof x);
    step_run(&v, 0.01, 2e-6, n * 5, x, &t);
    double Xs = 0.01 / p.rated_current;
    double ref = Xs * (1.0 - (s2 * exp(s1 * t) - s1 * exp(s2 * t)) / (s2 - s1));
    assert_rel(x[v.off_spool], ref, 1e-9, Xs);
  }
}

static void test_saturation(void **state) {
  (void)state;
  hs_valve_params p;
  hs_valve v;
  make_valve(&v, &p);
  /* voltage coil: the rated command is the voltage that drives the rated current */
  double umax = p.rated_current * p.coil_resistance;
  assert_rel(hs_valve_saturate(&v, 100.0), umax, 1e-15, 0.0);
  assert_rel(hs_valve_saturate(&v, -100.0), -umax, 1e-15, 0.0);
  assert_rel(hs_valve_saturate(&v, 0.3 * umax), 0.3 * umax, 1e-15, 0.0);
  p.command_limit = 1.5;
  assert_int_equal(hs_valve_init(&v, &p, "valve", NULL), HS_OK);
  assert_rel(hs_valve_saturate(&v, 2.0), 1.5, 1e-15, 0.0);
}

/* Pilot-flow saturation: a full-stroke step with rate limit r never moves the spool
 * faster than r and gets within 5 % of it; a 1 % step, whose linear speed v stays at
 * v/r <= 0.05, differs from the unlimited response by at most the saturation's
 * second-order term (v/r)^2/2 < 1.3e-3 of its value. */
static void test_spool_rate_limit(void **state) {
  (void)state;
  for (int order = 1; order <= 2; ++order) {
    hs_valve_params p;
    hs_valve_params_default(&p);
    p.coil_mode = HS_COIL_CURRENT; /* ideal amplifier: the command is the current */
    p.spool_order = order == 1 ? HS_SPOOL_FIRST : HS_SPOOL_SECOND;
    const double r = 150.0;
    double amp[2] = {1.0, 0.01}, vmax[2] = {0, 0}, xend[2][2];
    for (int lim = 0; lim < 2; ++lim) {
      p.spool_rate_limit = lim ? r : 0.0;
      hs_valve v;
      assert_int_equal(hs_valve_init(&v, &p, "valve", NULL), HS_OK);
      for (int a = 0; a < 2; ++a) {
        double x[3] = {0, 0, 0}, k[4][3], xt[3];
        const double h = 1e-6, u = amp[a] * p.rated_current;
        double peak = 0.0;
        for (int step = 0; step < 3000; ++step) { /* 3 ms, RK4 */
          hs_valve_deriv(&v, x, u, k[0]);
          for (int j = 0; j < v.nstate; ++j) xt[j] = x[j] + 0.5 * h * k[0][j];
          hs_valve_deriv(&v, xt, u, k[1]);
          for (int j = 0; j < v.nstate; ++j) xt[j] = x[j] + 0.5 * h * k[1][j];
          hs_valve_deriv(&v, xt, u, k[2]);
          for (int j = 0; j < v.nstate; ++j) xt[j] = x[j] + h * k[2][j];
          hs_valve_deriv(&v, xt, u, k[3]);
          for (int j = 0; j < v.nstate; ++j)
            x[j] += h / 6.0 * (k[0][j] + 2.0 * (k[1][j] + k[2][j]) + k[3][j]);
          double dx[3];
          hs_valve_deriv(&v, x, u, dx);
          peak = fmax(peak, fabs(dx[v.off_spool]));
        }
        if (lim && a == 0) vmax[order - 1] = peak;
        xend[lim][a] = x[v.off_spool];
      }
    }
    print_message("order %d: full step, peak spool speed %.4g 1/s with limit %g 1/s\n", order,
                  vmax[order - 1], r);
    assert_true(vmax[order - 1] <= r * (1.0 + 1e-9));
    assert_true(vmax[order - 1] >= 0.95 * r);
    assert_rel(xend[1][1], xend[0][1], 1.3e-3, 0.0); /* small step: essentially linear */
    assert_true(xend[1][0] < xend[0][0]);          /* large step: slowed */
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_spool_rate_limit),
      cmocka_unit_test(test_rated_flow),
      cmocka_unit_test(test_flow_through_zero_drop),
      cmocka_unit_test(test_directions),
      cmocka_unit_test(test_underlap_null_leakage),
      cmocka_unit_test(test_second_order_fit),
      cmocka_unit_test(test_second_order_spool_frequency_response),
      cmocka_unit_test(test_step_responses),
      cmocka_unit_test(test_saturation),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
