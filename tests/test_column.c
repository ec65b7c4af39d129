/* Torsion column against the continuous shaft and statics.
 *
 * The lumped model's stiffness matrix is PROBED from hs_column_eval (unit twists of each
 * node, torques read back: interior accelerations times the node inertia, and the top
 * torque), never rebuilt from k_seg; inertias are the column struct's plus a tip inertia.
 * Its eigenvalues (Sturm bisection on the symmetric tridiagonal M^-1/2 K M^-1/2) are
 * compared with the clamped-free shaft carrying a tip inertia J_tip:
 *     x tan x = mu,  mu = rho I_p L / J_tip,  w = (x / L) sqrt(G J_t / (rho I_p))
 * (Blevins, Formulas for Natural Frequency and Mode Shape, torsion of a shaft fixed at one
 * end with an end inertia: tan(bL) = mu/(bL), b = w sqrt(rho I_p/(G J_t))).
 * Statics: tip twist under a tip torque T is T L / (G J_t) (series springs), both from
 * the probed stiffness and in the time domain with Kelvin-Voigt damping; with restrained
 * warping, Timoshenko & Gere's phi = T/(G J_t) (L - tanh(kL)/k). I-beam section against
 * thin-walled formulas written independently (parallel-axis for I_x, I_f h0^2/2 for C_w). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/column.h"
#include "hscara/sim.h"
#include "testutil.h"

/* St. Venant segment column (C_w = 0): the Vlasov stencil has tests of its own below */
static void column_params(hs_column_params *p, int n) {
  hs_column_params_default(p);
  p->model = HS_COLUMN_SEGMENTS;
  p->segments = n;
  p->length = 1.5; /* the geometry the damping and step choices below were made for */
  p->damping_time = 0.0;
  p->warping_constant = 0.0;
  p->warping_restrained = 0;
}

/* K (n x n, row-major, nodes 1..N, top = N) by unit twists through hs_column_eval. */
static void probe_stiffness(const hs_column *c, double *K) {
  const int n = c->n, ni = n - 1;
  double *phi = calloc((size_t)(ni > 0 ? ni : 1), sizeof *phi);
  double *om = calloc((size_t)(ni > 0 ? ni : 1), sizeof *om);
  double *acc = calloc((size_t)(ni > 0 ? ni : 1), sizeof *acc);
  assert_true(phi && om && acc);
  for (int j = 0; j < n; ++j) {
    memset(phi, 0, sizeof(double) * (size_t)(ni > 0 ? ni : 1));
    double top = 0.0;
    if (j < ni) phi[j] = 1.0;
    else top = 1.0;
    double t_top = hs_column_eval(c, ni > 0 ? phi : NULL, ni > 0 ? om : NULL, top, 0.0,
                                  ni > 0 ? acc : NULL);
    /* torque on node i = -(K phi)_i */
    for (int i = 0; i < ni; ++i) K[i * n + j] = -acc[i] * c->j_node;
    K[ni * n + j] = -t_top;
  }
  free(phi);
  free(om);
  free(acc);
}

/* number of eigenvalues < x of the symmetric tridiagonal (d, e) (Sturm sequence) */
static int sturm_count(const double *d, const double *e, int n, double x) {
  int cnt = 0;
  double q = d[0] - x;
  if (q < 0.0) ++cnt;
  for (int i = 1; i < n; ++i) {
    if (q == 0.0) q = 1e-300;
    q = d[i] - x - e[i - 1] * e[i - 1] / q;
    if (q < 0.0) ++cnt;
  }
  return cnt;
}

/* k-th smallest eigenvalue (k = 0, 1, ...) by bisection */
static double tridiag_eig(const double *d, const double *e, int n, int k) {
  double lo = 0.0, hi = 0.0;
  for (int i = 0; i < n; ++i) {
    double r = fabs(i > 0 ? e[i - 1] : 0.0) + fabs(i < n - 1 ? e[i] : 0.0);
    if (d[i] + r > hi) hi = d[i] + r; /* Gershgorin */
  }
  lo = -hi;
  for (int it = 0; it < 200; ++it) {
    double mid = 0.5 * (lo + hi);
    if (sturm_count(d, e, n, mid) > k) hi = mid;
    else lo = mid;
  }
  return 0.5 * (lo + hi);
}

/* k-th root (k = 0, 1) of x tan x = mu, i.e. of x sin x - mu cos x on (k pi, k pi + pi/2) */
static double shaft_root(double mu, int k) {
  double lo = k * HS_PI + 1e-15, hi = k * HS_PI + 0.5 * HS_PI;
  for (int it = 0; it < 200; ++it) {
    double mid = 0.5 * (lo + hi);
    double f = mid * sin(mid) - mu * cos(mid);
    double flo = lo * sin(lo) - mu * cos(lo);
    if ((f < 0.0) == (flo < 0.0)) lo = mid;
    else hi = mid;
  }
  return 0.5 * (lo + hi);
}

/* first two lumped frequencies (rad/s) of column c with tip inertia j_tip, and in w[2]
 * the highest one */
static void lumped_frequencies(const hs_column *c, double j_tip, double w[3]) {
  const int n = c->n;
  double *K = calloc((size_t)n * (size_t)n, sizeof *K);
  double *d = calloc((size_t)n, sizeof *d), *e = calloc((size_t)n, sizeof *e);
  double *mass = calloc((size_t)n, sizeof *mass);
  assert_true(K && d && e && mass);
  probe_stiffness(c, K);
  for (int i = 0; i < n; ++i) mass[i] = i < n - 1 ? c->j_node : c->j_top + j_tip;
  double kmax = 0.0;
  for (int i = 0; i < n * n; ++i) kmax = fmax(kmax, fabs(K[i]));
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      /* a chain of springs couples neighbours only, symmetrically */
      if (abs(i - j) > 1) assert_true(K[i * n + j] == 0.0);
      assert_rel(K[i * n + j], K[j * n + i], 1e-14, kmax);
    }
  for (int i = 0; i < n; ++i) {
    d[i] = K[i * n + i] / mass[i];
    if (i < n - 1) e[i] = K[i * n + i + 1] / sqrt(mass[i] * mass[i + 1]);
  }
  for (int k = 0; k < 2; ++k) w[k] = sqrt(tridiag_eig(d, e, n, k));
  w[2] = sqrt(tridiag_eig(d, e, n, n - 1));
  free(K);
  free(d);
  free(e);
  free(mass);
}

static void test_torsion_modes(void **state) {
  (void)state;
  const double j_tip = 0.06; /* kg m^2: comparable with the shaft's rho I_p L = 0.075 */
  hs_column_params p;
  column_params(&p, 50);
  const double rho_ip = p.density * p.polar_moment, gjt = p.shear_modulus * p.torsion_constant;
  const double L = p.length, mu = rho_ip * L / j_tip;
  double w_cont[2];
  for (int k = 0; k < 2; ++k) w_cont[k] = shaft_root(mu, k) / L * sqrt(gjt / rho_ip);
  const int ns[3] = {10, 50, 200};
  double errs[3][2];
  for (int t = 0; t < 3; ++t) {
    column_params(&p, ns[t]);
    hs_column c;
    assert_int_equal(hs_column_init(&c, &p, NULL), HS_OK);
    double w[3];
    lumped_frequencies(&c, j_tip, w);
    for (int k = 0; k < 2; ++k) errs[t][k] = fabs(w[k] - w_cont[k]) / w_cont[k];
    print_message("N = %3d: w1 = %.6g (shaft %.6g, err %.3g %%), w2 = %.6g (shaft %.6g, "
                  "err %.3g %%)\n",
                  ns[t], w[0], w_cont[0], 100.0 * errs[t][0], w[1], w_cont[1],
                  100.0 * errs[t][1]);
  }
  for (int k = 0; k < 2; ++k) {
    assert_true(errs[1][k] < 0.01);                 /* N = 50 within 1 % */
    assert_true(errs[2][k] < errs[1][k] && errs[1][k] < errs[0][k]);
    /* the lumped chain converges as 1/N^2: (50/10)^2 = 25, (200/50)^2 = 16 */
    assert_true(errs[0][k] / errs[1][k] > 15.0 && errs[0][k] / errs[1][k] < 35.0);
    assert_true(errs[1][k] / errs[2][k] > 10.0 && errs[1][k] / errs[2][k] < 22.0);
  }
}

/* tip twist from the probed stiffness: solve K phi = T e_top by Gaussian elimination */
static double static_tip_twist(const hs_column *c, double T) {
  const int n = c->n;
  double *K = calloc((size_t)n * (size_t)n, sizeof *K), *b = calloc((size_t)n, sizeof *b);
  assert_true(K && b);
  probe_stiffness(c, K);
  b[n - 1] = T;
  for (int col = 0; col < n; ++col)
    for (int r = col + 1; r < n; ++r) {
      double f = K[r * n + col] / K[col * n + col];
      if (f == 0.0) continue;
      for (int k = col; k < n; ++k) K[r * n + k] -= f * K[col * n + k];
      b[r] -= f * b[col];
    }
  for (int r = n - 1; r >= 0; --r) {
    double s = b[r];
    for (int k = r + 1; k < n; ++k) s -= K[r * n + k] * b[k];
    b[r] = s / K[r * n + r];
  }
  double tip = b[n - 1];
  free(K);
  free(b);
  return tip;
}

static void test_static_twist_probed(void **state) {
  (void)state;
  const double T = 250.0;
  hs_column_params p;
  for (int n = 1; n <= 64; n *= 4) {
    column_params(&p, n);
    hs_column c;
    assert_int_equal(hs_column_init(&c, &p, NULL), HS_OK);
    double ref = T * p.length / (p.shear_modulus * p.torsion_constant);
    assert_rel(static_tip_twist(&c, T), ref, 1e-10, 0.0);
  }
  /* Vlasov torsion (W4x13, C_w = 3800 cm^6). Warping free at both ends: uniform
   * torsion, exactly T L / (G J_t) for any N (the linear twist has no curvature).
   * Restrained at the base (Timoshenko & Gere): phi = T/(G J_t)(L - tanh(kL)/k), which the
   * finite-difference warping stencil approaches as 1/N^2 */
  const double cw = 3800e-12;
  column_params(&p, 24);
  p.warping_constant = cw;
  hs_column c;
  assert_int_equal(hs_column_init(&c, &p, NULL), HS_OK);
  assert_rel(static_tip_twist(&c, T), T * p.length / (p.shear_modulus * p.torsion_constant),
             1e-10, 0.0);
  const double k = sqrt(p.shear_modulus * p.torsion_constant / (p.youngs_modulus * cw));
  const double ref =
      T / (p.shear_modulus * p.torsion_constant) * (p.length - tanh(k * p.length) / k);
  double err[3];
  for (int i = 0; i < 3; ++i) {
    column_params(&p, 16 << i);
    p.warping_constant = cw;
    p.warping_restrained = 1;
    assert_int_equal(hs_column_init(&c, &p, NULL), HS_OK);
    err[i] = fabs(static_tip_twist(&c, T) - ref) / ref;
    print_message("restrained warping, N = %d: tip twist error %.3g (kL = %.3f)\n", 16 << i, err[i],
                  k * p.length);
  }
  assert_true(err[0] < 0.02 && err[2] < 1e-3);
  for (int i = 0; i < 2; ++i) assert_true(err[i] / err[i + 1] > 3.5 && err[i] / err[i + 1] < 4.5);
}

/* time domain: a damped column with a tip inertia under a constant tip torque settles
 * at T L / (G J_t); the elastic energy then equals T phi / 2 */
typedef struct col_ctx {
  const hs_column *c;
  double j_tip, torque;
} col_ctx;

static int col_rhs(void *ctx, double t, const double *x, double *xd) {
  (void)t;
  const col_ctx *cc = ctx;
  const int ni = cc->c->n - 1, n = cc->c->n;
  /* x = [phi_1..phi_N, w_1..w_N] */
  for (int i = 0; i < n; ++i) xd[i] = x[n + i];
  double t_top = hs_column_eval(cc->c, x, x + n, x[n - 1], x[2 * n - 1], xd + n);
  xd[n + ni] = (t_top + cc->torque) / (cc->c->j_top + cc->j_tip);
  return 0;
}

static void test_static_twist_time_domain(void **state) {
  (void)state;
  hs_column_params p;
  column_params(&p, 10);
  const double j_tip = 1.0, T = 120.0;
  /* damping chosen so the first mode (~58 rad/s) has zeta = tau w / 2 ~ 0.7 and the
   * stiffest mode (rate ~ 4 tau k_seg / j_node ~ 4.5e5 1/s) stays inside RK4's stability
   * region (h lambda > -2.78) at dt = 4 us; 0.6 s is ~ 25 decay times of mode 1 */
  p.damping_time = 0.025;
  hs_column c;
  assert_int_equal(hs_column_init(&c, &p, NULL), HS_OK);
  const int n = c.n;
  hs_rk4 rk;
  assert_int_equal(hs_rk4_init(&rk, 2 * n, NULL), HS_OK);
  double *x = calloc((size_t)(2 * n), sizeof *x);
  assert_non_null(x);
  col_ctx cc = {&c, j_tip, T};
  const double dt = 4e-6;
  for (long k = 0; k < 150000; ++k)
    assert_int_equal(hs_rk4_step(&rk, col_rhs, &cc, (double)k * dt, dt, x), 0);
  double ref = T * p.length / (p.shear_modulus * p.torsion_constant);
  print_message("static twist: %.9g rad, T L/(G J_t) = %.9g rad\n", x[n - 1], ref);
  assert_rel(x[n - 1], ref, 1e-6, 0.0);
  /* linear twist distribution along the column */
  for (int i = 0; i < n; ++i) assert_rel(x[i], ref * (i + 1) / n, 1e-6, ref);
  assert_rel(hs_column_potential_energy(&c, x, x[n - 1]), 0.5 * T * ref, 1e-5, 0.0);
  free(x);
  hs_rk4_free(&rk);
}

/* The step-size bound of hs_column_fastest_rate against the probed spectrum: the
 * fastest mode's eigenvalues are -zeta w +- w sqrt(zeta^2 - 1), zeta = tau w / 2, so the
 * fastest |lambda| is w when underdamped and w (zeta + sqrt(zeta^2 - 1)) when overdamped.
 * The bound must never be below it (else RK4 runs it would accept could diverge) and
 * should be tight (within 25 %), or it would refuse steps that work. */
static void test_fastest_rate_bounds_spectrum(void **state) {
  (void)state;
  const int ns[3] = {10, 50, 200};
  const double taus[3] = {0.0, 2e-5, 2e-4};
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) {
      hs_column_params p;
      column_params(&p, ns[a]);
      p.damping_time = taus[b];
      hs_column c;
      assert_int_equal(hs_column_init(&c, &p, NULL), HS_OK);
      double w[3];
      lumped_frequencies(&c, 3.0, w);
      double zeta = 0.5 * taus[b] * w[2];
      double fastest = zeta < 1.0 ? w[2] : w[2] * (zeta + sqrt(zeta * zeta - 1.0));
      double bound = hs_column_fastest_rate(&c);
      print_message("N = %3d, tau = %g s: fastest |lambda| %.4g 1/s, bound %.4g 1/s\n", ns[a],
                    taus[b], fastest, bound);
      assert_true(bound >= fastest);
      assert_true(bound <= 1.25 * fastest);
    }
}

static void test_ibeam_section(void **state) {
  (void)state;
  /* IPE 120 (EN 10365): h 120, b 64, t_w 4.4, t_f 6.3 mm */
  const double h = 0.120, b = 0.064, tw = 0.0044, tf = 0.0063;
  double jt, ip, cw;
  hs_ibeam_section(h, b, tw, tf, &jt, &ip, &cw);
  const double hw = h - 2.0 * tf, yf = 0.5 * (h - tf);
  /* open thin-walled section: J_t = sum of b t^3 / 3 over the three plates */
  double jt_ref = b * tf * tf * tf / 3.0 + b * tf * tf * tf / 3.0 + hw * tw * tw * tw / 3.0;
  /* I_x by the parallel-axis theorem: two flanges at +-yf plus the web */
  double ix_ref = 2.0 * (b * tf * tf * tf / 12.0 + b * tf * yf * yf) + tw * hw * hw * hw / 12.0;
  double iy_ref = 2.0 * tf * b * b * b / 12.0 + hw * tw * tw * tw / 12.0;
  /* C_w = I_f h0^2 / 2, I_f = one flange about the web axis, h0 = flange centre distance */
  double i_f = tf * b * b * b / 12.0, h0 = h - tf;
  double cw_ref = i_f * h0 * h0 / 2.0;
  assert_rel(jt, jt_ref, 1e-12, 0.0);
  assert_rel(ip, ix_ref + iy_ref, 1e-12, 0.0);
  assert_rel(cw, cw_ref, 1e-12, 0.0);
  /* hand-computed numbers: J_t = 1.3718 cm^4, I_x = 306.3 cm^4, I_y = 27.55 cm^4,
   * C_w = 889.4 cm^6 */
  assert_rel(jt, 1.3718e-8, 1e-4, 0.0);
  assert_rel(ix_ref + iy_ref, 306.33e-8 + 27.55e-8, 1e-3, 0.0);
  assert_rel(cw, 889.4e-12, 1e-3, 0.0);
  /* the catalogue (with root fillets): J_t 1.74 cm^4, C_w 890 cm^6, I_x + I_y 345.5 cm^4.
   * The fillets stiffen torsion, so the thin-walled J_t is below the table but of its
   * order, and two orders of magnitude below the polar moment (paper 000's eq. (17)) */
  assert_true(jt < 1.74e-8 && jt > 0.7 * 1.74e-8);
  assert_rel(cw, 890e-12, 0.01, 0.0);
  assert_rel(ip, 345.5e-8, 0.05, 0.0);
  assert_true(ip / jt > 100.0);
}

/* The default W4x13's torsion numbers by hand from the section data (CISC: d 106 mm,
 * b 103 mm, t_w 7.1 mm, t_f 8.8 mm; J_t 6.29 cm^4, C_w 3800 cm^6 = 3.8e-9 m^6,
 * rho I_p 0.050 kg m^2/m):
 *   k = sqrt(G J_t / (E C_w)) = sqrt(81e9 * 6.29e-8 / (210e9 * 3.8e-9)) = 2.5269 1/m,
 *   stiffening 1/(1 - tanh(kL)/(kL)) = 1.6413 at 1 m, 1.2467 at 2 m;
 *   thin-walled C_w = t_f b^3 (d - t_f)^2 / 24 = 3785 cm^6, within 0.5 % of the table;
 *   thin-walled J_t = 5.734 cm^4: the fillets add 9.7 %;
 *   polar moment 0.050 / 7850 m^4 = 637 cm^4: 101 times J_t. */
static void test_w4x13_torsion_numbers(void **state) {
  (void)state;
  hs_column_params p;
  hs_column_params_default(&p);
  p.model = HS_COLUMN_SEGMENTS;
  const double lengths[2] = {1.0, 2.0}, factors[2] = {1.6413, 1.2467};
  for (int i = 0; i < 2; ++i) {
    p.length = lengths[i];
    hs_column c;
    assert_int_equal(hs_column_init(&c, &p, NULL), HS_OK);
    assert_rel(sqrt(c.kw2) * p.length, 2.5269 * p.length, 1e-4, 0.0);
    assert_rel(c.warping_factor, factors[i], 1e-4, 0.0);
  }
  double jt, ip, cw;
  hs_ibeam_section(0.106, 0.103, 0.0071, 0.0088, &jt, &ip, &cw);
  assert_rel(cw, 3785e-12, 1e-3, 0.0);
  assert_rel(cw, p.warping_constant, 5e-3, 0.0);
  assert_rel(jt, 5.734e-8, 1e-3, 0.0);
  assert_rel(p.torsion_constant / jt, 1.097, 2e-3, 0.0);
  assert_rel(p.polar_moment, 637e-8, 1e-3, 0.0);
  assert_rel(p.polar_moment / p.torsion_constant, 101.3, 2e-3, 0.0);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_torsion_modes),
      cmocka_unit_test(test_static_twist_probed),
      cmocka_unit_test(test_static_twist_time_domain),
      cmocka_unit_test(test_fastest_rate_bounds_spectrum),
      cmocka_unit_test(test_ibeam_section),
      cmocka_unit_test(test_w4x13_torsion_numbers),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
