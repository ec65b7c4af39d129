/* The modal (Craig-Bampton) column and the Vlasov segment column against independent
 * truths:
 *  - fixed-interface frequencies, read back through hs_column_eval, equal the closed
 *    forms: St. Venant (n pi / L) sqrt(G J_t / (rho I_p)); Vlasov with free warping
 *    sqrt((G J_t b^2 + E C_w b^4) / (rho I_p)); Vlasov restrained at the base: a sign
 *    change of the 4 x 4 boundary-condition determinant written in the cosh/sinh/cos/sin
 *    basis (a second formulation), and its two limits: St. Venant (kL -> infinity) and
 *    the clamped-pinned beam (kL -> 0, Blevins' Table 8-1: lambda = 3.92660231, ...);
 *  - mode shapes satisfy the torsion equation and their boundary conditions (finite
 *    differences), are mass-orthogonal and couple to the static shape as the closed form
 *    says (St. Venant: M_bn = rho I_p L (-1)^(n+1) / (n pi));
 *  - static twist under a top torque: T L / (G J_t), and Timoshenko & Gere's
 *    T/(G J_t)(L - tanh(kL)/k) with its twist distribution along the column;
 *  - the column with a tip inertia converges to the continuous shaft (x tan x = mu) as k
 *    grows, and the segment column's clamped-interface spectrum (Vlasov stencil)
 *    converges to the modal frequencies as 1/N^2;
 *  - the step-size bound of hs_column_fastest_rate against the spectral radius of the
 *    probed first-order system (power iteration) and the segment Vlasov spectrum;
 *  (energy conservation of the undamped modal plant: tests/test_energy.c);
 *  - the full line scenario: segment columns converge to the modal one as N grows. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/experiment.h"
#include "hscara/plant.h"
#include "hscara/sim.h"
#include "testutil.h"

/* the default W4x13 column (C_w = 3800 cm^6), 1.4 m, undamped */
static void base_params(hs_column_params *p, hs_column_model model, int warp) {
  hs_column_params_default(p);
  p->model = model;
  p->length = 1.4;
  p->damping_time = 0.0;
  p->modes = 8;
  if (warp == 0) { /* St. Venant */
    p->warping_constant = 0.0;
    p->warping_restrained = 0;
  } else {
    p->warping_constant = 3800e-12;
    p->warping_restrained = warp == 2;
  }
}

static double gjt(const hs_column_params *p) { return p->shear_modulus * p->torsion_constant; }
static double rip(const hs_column_params *p) { return p->density * p->polar_moment; }
static double ecw(const hs_column_params *p) { return p->youngs_modulus * p->warping_constant; }

/* w_n read back through the column stage: with phi = 0 and eta = e_n the mode's own
 * acceleration is -w_n^2 (hs_column_finish adds nothing when the top does not move) */
static double probed_w(const hs_column *c, int n) {
  double q[HS_COLUMN_MAX_MODES] = {0}, qd[HS_COLUMN_MAX_MODES] = {0}, acc[HS_COLUMN_MAX_MODES];
  q[n - 1] = 1.0;
  hs_column_eval(c, q, qd, 0.0, 0.0, acc);
  hs_column_finish(c, 0.0, acc);
  for (int i = 0; i < c->nmodes; ++i)
    if (i != n - 1) assert_true(fabs(acc[i]) < 1e-9 * fabs(acc[n - 1])); /* decoupled */
  return sqrt(-acc[n - 1]);
}

/* 4 x 4 determinant by cofactors (small, exact enough here) */
static double det4(double a[4][4]) {
  double d = 0.0;
  for (int j = 0; j < 4; ++j) {
    double m[3][3];
    for (int r = 1; r < 4; ++r)
      for (int c = 0, cc = 0; c < 4; ++c)
        if (c != j) m[r - 1][cc++] = a[r][c];
    double d3 = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    d += (j % 2 ? -1.0 : 1.0) * a[0][j] * d3;
  }
  return d;
}

/* boundary-condition determinant of phi = A cosh ax + B sinh ax + C cos bx + D sin bx with
 * phi(0) = phi'(0) = phi(L) = phi''(L) = 0 at frequency w */
static double bc_det(const hs_column_params *p, double w) {
  const double e = ecw(p), g = gjt(p), m = rip(p), L = p->length;
  const double disc = sqrt(g * g + 4.0 * e * m * w * w);
  const double a = sqrt((g + disc) / (2.0 * e)), b = sqrt((disc - g) / (2.0 * e));
  double ch = cosh(a * L), sh = sinh(a * L), c = cos(b * L), s = sin(b * L);
  double A[4][4] = {{1.0, 0.0, 1.0, 0.0},
                    {0.0, a, 0.0, b},
                    {ch, sh, c, s},
                    {a * a * ch, a * a * sh, -b * b * c, -b * b * s}};
  return det4(A);
}

static void test_frequencies_closed_forms(void **state) {
  (void)state;
  hs_column_params p;
  hs_column c;
  /* St. Venant and Vlasov with free warping: sin(n pi x/L) */
  for (int warp = 0; warp <= 1; ++warp) {
    base_params(&p, HS_COLUMN_MODAL, warp);
    assert_int_equal(hs_column_init(&c, &p, NULL), HS_OK);
    for (int n = 1; n <= 8; ++n) {
      double b = n * HS_PI / p.length;
      double ref = sqrt((gjt(&p) * b * b + (warp ? ecw(&p) * b * b * b * b : 0.0)) / rip(&p));
      assert_rel(probed_w(&c, n), ref, 1e-12, 0.0);
      assert_rel(c.mode_w[n - 1], ref, 1e-14, 0.0);
    }
  }
  /* restrained: the determinant of the other basis changes sign at each w_n, and no
   * root is missed in between (one sign change per interval between the model's roots) */
  base_params(&p, HS_COLUMN_MODAL, 2);
  assert_int_equal(hs_column_init(&c, &p, NULL), HS_OK);
  double prev = 0.0;
  for (int n = 1; n <= 5; ++n) {
    double w = probed_w(&c, n);
    assert_rel(w, c.mode_w[n - 1], 1e-12, 0.0);
    double dlo = bc_det(&p, w * (1.0 - 1e-9)), dhi = bc_det(&p, w * (1.0 + 1e-9));
    assert_true((dlo < 0.0) != (dhi < 0.0));
    int changes = 0;
    const int steps = 400;
    for (int i = 0; i < steps; ++i) {
      double w0 = prev + (w * (1.0 - 1e-6) - prev) * i / steps;
      double w1 = prev + (w * (1.0 - 1e-6) - prev) * (i + 1) / steps;
      if (i == 0) w0 = fmax(w0, 1e-3);
      if ((bc_det(&p, w0) < 0.0) != (bc_det(&p, w1) < 0.0)) ++changes;
    }
    assert_int_equal(changes, 0);
    print_message("restrained mode %d: w = %.8g rad/s (free warping %.6g, St. Venant %.6g)\n", n,
                  w, sqrt((gjt(&p) * pow(n * HS_PI / p.length, 2) +
                           ecw(&p) * pow(n * HS_PI / p.length, 4)) / rip(&p)),
                  n * HS_PI / p.length * sqrt(gjt(&p) / rip(&p)));
    prev = w * (1.0 + 1e-6);
  }
  /* kL -> 0 (G J_t -> 0): clamped-pinned beam, w = lambda^2 / L^2 sqrt(E C_w / (rho I_p)) */
  static const double lambda_cp[5] = {3.92660231, 7.06858275, 10.21017612, 13.35176878,
                                      16.49336143};
  base_params(&p, HS_COLUMN_MODAL, 2);
  p.torsion_constant *= 1e-10; /* kL = 3.8e-5 */
  assert_int_equal(hs_column_init(&c, &p, NULL), HS_OK);
  for (int n = 1; n <= 5; ++n) {
    double ref = lambda_cp[n - 1] * lambda_cp[n - 1] / (p.length * p.length) *
                 sqrt(ecw(&p) / rip(&p));
    assert_rel(probed_w(&c, n), ref, 1e-8, 0.0);
  }
  /* kL -> infinity (C_w -> 0): St. Venant */
  base_params(&p, HS_COLUMN_MODAL, 2);
  p.warping_constant *= 1e-12; /* kL = 3.8e6 */
  assert_int_equal(hs_column_init(&c, &p, NULL), HS_OK);
  for (int n = 1; n <= 5; ++n)
    assert_rel(probed_w(&c, n), n * HS_PI / p.length * sqrt(gjt(&p) / rip(&p)), 1e-5, 0.0);
}

/* composite Simpson on [0, L] with m (even) intervals, written independently of the
 * model's Gauss-Legendre panels */
static double simpson(const hs_column *c, int f1, int f2, int m) {
  const double L = c->p.length, h = L / m;
  double s = 0.0;
  for (int i = 0; i <= m; ++i) {
    double x = i * h, w = (i == 0 || i == m) ? 1.0 : (i % 2 ? 4.0 : 2.0);
    s += w * hs_column_shape(c, f1, x) * hs_column_shape(c, f2, x);
  }
  return s * h / 3.0;
}

static void test_shapes_solve_the_torsion_equation(void **state) {
  (void)state;
  for (int warp = 0; warp <= 2; ++warp) {
    hs_column_params p;
    base_params(&p, HS_COLUMN_MODAL, warp);
    hs_column c;
    assert_int_equal(hs_column_init(&c, &p, NULL), HS_OK);
    const double L = p.length, h = 1e-3 * L;
    for (int n = 0; n <= 6; ++n) {
      const double w2 = n > 0 ? c.mode_w[n - 1] * c.mode_w[n - 1] : 0.0;
#define F(x) hs_column_shape(&c, n, (x))
      /* E C_w phi'''' - G J_t phi'' = rho I_p w^2 phi (w = 0 for the static shape), by
       * central differences at interior points; residual relative to the largest term */
      for (int i = 1; i < 10; ++i) {
        double x = L * i / 10.0;
        double d2 = (F(x - h) - 2.0 * F(x) + F(x + h)) / (h * h);
        double d4 = (F(x - 2 * h) - 4.0 * F(x - h) + 6.0 * F(x) - 4.0 * F(x + h) + F(x + 2 * h)) /
                    (h * h * h * h);
        double e4 = warp ? ecw(&p) * d4 : 0.0, g2 = gjt(&p) * d2, m0 = rip(&p) * w2 * F(x);
        /* plus the differences' rounding, 16 eps |F| / h^4 and 4 eps |F| / h^2 */
        double fx = fmax(fabs(F(x)), 1.0);
        double scale = fmax(fabs(e4), fmax(fabs(g2), fabs(m0)));
        double rounding = (warp ? ecw(&p) * 64.0 * 2.2e-16 * fx / (h * h * h * h) : 0.0) +
                          gjt(&p) * 16.0 * 2.2e-16 * fx / (h * h);
        assert_true(fabs(e4 - g2 - m0) < 5e-4 * scale + rounding);
      }
      /* boundary conditions: phi(0) = 0, the base's warping, phi(L) = 1 (psi) or 0 */
      assert_true(fabs(F(0.0)) < 1e-12);
      assert_true(fabs(F(L) - (n == 0 ? 1.0 : 0.0)) < 1e-12);
      if (warp == 2) { /* phi'(0) = 0, by a fourth-order one-sided difference */
        double d1 = (-25.0 * F(0) + 48.0 * F(h) - 36.0 * F(2 * h) + 16.0 * F(3 * h) -
                     3.0 * F(4 * h)) / (12.0 * h);
        assert_true(fabs(d1) < 1e-6 * fmax(1.0, n) * HS_PI / L);
      }
      if (warp >= 1) { /* free warping at the top; at the base unless restrained */
        /* second-order one-sided second differences */
        double c_top = (2.0 * F(L) - 5.0 * F(L - h) + 4.0 * F(L - 2.0 * h) - F(L - 3.0 * h)) / (h * h);
        double c_base = (2.0 * F(0) - 5.0 * F(h) + 4.0 * F(2.0 * h) - F(3.0 * h)) / (h * h);
        double c_scale = fmax(1.0, n * n) * HS_PI * HS_PI / (L * L);
        if (!(fabs(c_top) < 1e-3 * c_scale))
          print_message("warp %d n %d: phi''(L) = %.3g against %.3g\n", warp, n, c_top, c_scale);
        assert_true(fabs(c_top) < 1e-3 * c_scale);
        if (warp == 1) assert_true(fabs(c_base) < 1e-3 * c_scale);
      }
#undef F
    }
    /* normalised like sin (int Phi^2 = L/2), mass-orthogonal, coupled to psi as the
     * model's integrals say */
    for (int n = 1; n <= 6; ++n) {
      assert_rel(simpson(&c, n, n, 4000), 0.5 * L, 1e-9, 0.0);
      for (int m = 1; m < n; ++m) assert_true(fabs(simpson(&c, n, m, 4000)) < 1e-9 * L);
      assert_rel(rip(&p) * simpson(&c, 0, n, 4000), c.mode_coupling[n - 1], 1e-9,
                 rip(&p) * L * 1e-3);
      if (warp < 2) /* closed form of int (x/L) sin(n pi x/L) dx */
        assert_rel(c.mode_coupling[n - 1], rip(&p) * L * (n % 2 ? 1.0 : -1.0) / (n * HS_PI),
                   1e-12, 0.0);
    }
    assert_rel(rip(&p) * simpson(&c, 0, 0, 4000), c.j_static, 1e-10, 0.0);
    if (warp < 2) {
      assert_rel(c.j_static, rip(&p) * L / 3.0, 1e-13, 0.0);
      /* the top's residual inertia is that of the dropped modes: rho I_p L (2/pi^2)
       * sum_{n>k} 1/n^2 (from sum 1/n^2 = pi^2/6) */
      double tail = HS_PI * HS_PI / 6.0;
      for (int n = 1; n <= c.nmodes; ++n) tail -= 1.0 / ((double)n * n);
      assert_rel(c.j_top, rip(&p) * L * 2.0 / (HS_PI * HS_PI) * tail, 1e-9, 0.0);
    }
  }
}

/* x tan x = mu: the continuous clamped shaft carrying a tip inertia (Blevins) */
static double shaft_root(double mu, int k) {
  double lo = k * HS_PI + 1e-15, hi = k * HS_PI + 0.5 * HS_PI;
  for (int it = 0; it < 200; ++it) {
    double mid = 0.5 * (lo + hi);
    double f = mid * sin(mid) - mu * cos(mid), flo = lo * sin(lo) - mu * cos(lo);
    if ((f < 0.0) == (flo < 0.0)) lo = mid;
    else hi = mid;
  }
  return 0.5 * (lo + hi);
}

/* The column with a tip inertia j_tip as a linear system: accelerations of (phi, eta)
 * as the plant forms them (top solved with j_top + j_tip, then hs_column_finish).
 * Writes the n x n matrix D (positions -> -accelerations) and, if A is not NULL, the
 * 2n x 2n first-order matrix. */
static void probe_system(const hs_column *c, double j_tip, double *D, double *A) {
  const int n = c->ncoord + 1, ni = c->ncoord;
  double *q = calloc((size_t)n, sizeof *q), *qd = calloc((size_t)n, sizeof *qd);
  double *acc = calloc((size_t)n, sizeof *acc);
  assert_true(q && qd && acc);
  for (int pass = 0; pass < (A ? 2 : 1); ++pass)
    for (int j = 0; j < n; ++j) {
      memset(q, 0, sizeof(double) * (size_t)n);
      memset(qd, 0, sizeof(double) * (size_t)n);
      double *v = pass == 0 ? q : qd;
      v[j] = 1.0; /* index 0 = top, 1.. = internal */
      double t = hs_column_eval(c, q + 1, qd + 1, q[0], qd[0], acc + 1);
      acc[0] = t / (c->j_top + j_tip);
      hs_column_finish(c, acc[0], acc + 1);
      (void)ni;
      for (int i = 0; i < n; ++i) {
        if (pass == 0 && D) D[i * n + j] = -acc[i];
        if (A) {
          /* state (q, qd): d/dt q = qd, d/dt qd = acc */
          A[(n + i) * 2 * n + pass * n + j] = acc[i];
          A[i * 2 * n + n + i] = 1.0;
        }
      }
    }
  free(q);
  free(qd);
  free(acc);
}

/* sign of det(D - x I) by Gaussian elimination with partial pivoting */
static int det_sign(const double *D, int n, double x) {
  double *a = malloc(sizeof(double) * (size_t)(n * n));
  assert_non_null(a);
  memcpy(a, D, sizeof(double) * (size_t)(n * n));
  for (int i = 0; i < n; ++i) a[i * n + i] -= x;
  int sign = 1;
  for (int col = 0; col < n; ++col) {
    int piv = col;
    for (int r = col + 1; r < n; ++r)
      if (fabs(a[r * n + col]) > fabs(a[piv * n + col])) piv = r;
    if (piv != col) {
      sign = -sign;
      for (int k = 0; k < n; ++k) {
        double t = a[col * n + k];
        a[col * n + k] = a[piv * n + k];
        a[piv * n + k] = t;
      }
    }
    double d = a[col * n + col];
    if (d < 0.0) sign = -sign;
    if (d == 0.0) {
      free(a);
      return 0;
    }
    for (int r = col + 1; r < n; ++r) {
      double f = a[r * n + col] / d;
      for (int k = col; k < n; ++k) a[r * n + k] -= f * a[col * n + k];
    }
  }
  free(a);
  return sign;
}

/* the eigenvalue of D in (lo, hi) (it must be the only one) by bisection */
static double eig_in(const double *D, int n, double lo, double hi) {
  int slo = det_sign(D, n, lo);
  assert_true(slo != det_sign(D, n, hi));
  for (int it = 0; it < 200 && hi - lo > 1e-15 * hi; ++it) {
    double mid = 0.5 * (lo + hi);
    if (det_sign(D, n, mid) == slo) lo = mid;
    else hi = mid;
  }
  return 0.5 * (lo + hi);
}

static void test_tip_inertia_converges_to_the_shaft(void **state) {
  (void)state;
  const double j_tip = 0.06; /* kg m^2, comparable with the column's rho I_p L = 0.07 */
  hs_column_params p;
  base_params(&p, HS_COLUMN_MODAL, 0);
  const double mu = rip(&p) * p.length / j_tip, cw = sqrt(gjt(&p) / rip(&p)) / p.length;
  double w_ref[2] = {shaft_root(mu, 0) * cw, shaft_root(mu, 1) * cw};
  static const int ks[4] = {1, 2, 4, 8};
  double err[4][2];
  for (int t = 0; t < 4; ++t) {
    p.modes = ks[t];
    hs_column c;
    assert_int_equal(hs_column_init(&c, &p, NULL), HS_OK);
    const int n = c.ncoord + 1;
    double *D = calloc((size_t)(n * n), sizeof *D);
    assert_non_null(D);
    probe_system(&c, j_tip, D, NULL);
    for (int m = 0; m < 2; ++m) {
      double w2 = w_ref[m] * w_ref[m];
      err[t][m] = fabs(sqrt(eig_in(D, n, 0.7 * w2, 1.3 * w2)) - w_ref[m]) / w_ref[m];
    }
    print_message("k = %d: w1 error %.3g, w2 error %.3g (shaft %.6g, %.6g rad/s)\n", ks[t],
                  err[t][0], err[t][1], w_ref[0], w_ref[1]);
    free(D);
  }
  /* Craig-Bampton converges from above, fast: the dropped modes' residual flexibility
   * is all that is missing */
  assert_true(err[3][0] < 1e-4 && err[3][1] < 1e-3);
  for (int t = 0; t < 3; ++t)
    for (int m = 0; m < 2; ++m) assert_true(err[t + 1][m] < err[t][m]);
}

/* Eigenvalue count below x of K - x M for symmetric banded K (|i - j| <= bw) and
 * diagonal M, by the signs of the LDL^T pivots (Sylvester's law of inertia). */
static int inertia_count(const double *K, const double *mass, int n, int bw, double x) {
  double *a = malloc(sizeof(double) * (size_t)(n * n));
  assert_non_null(a);
  memcpy(a, K, sizeof(double) * (size_t)(n * n));
  for (int i = 0; i < n; ++i) a[i * n + i] -= x * mass[i];
  int neg = 0;
  for (int col = 0; col < n; ++col) {
    double d = a[col * n + col];
    if (d == 0.0) d = 1e-300;
    if (d < 0.0) ++neg;
    int end = col + bw + 1 < n ? col + bw + 1 : n;
    for (int r = col + 1; r < end; ++r) {
      double f = a[r * n + col] / d;
      for (int k = col; k < end; ++k) a[r * n + k] -= f * a[col * n + k];
    }
  }
  free(a);
  return neg;
}

/* j-th eigenvalue (0 = smallest) of (K, M) by bisection on the inertia count */
static double banded_eig(const double *K, const double *mass, int n, int bw, int j, double hi) {
  double lo = 0.0;
  for (int it = 0; it < 200 && hi - lo > 1e-14 * hi; ++it) {
    double mid = 0.5 * (lo + hi);
    if (inertia_count(K, mass, n, bw, mid) > j) hi = mid;
    else lo = mid;
  }
  return 0.5 * (lo + hi);
}

/* N x N stiffness of a segment column by unit twists through hs_column_eval (the torque
 * on node i is -(K phi)_i), and its band */
static void probe_segments(const hs_column *c, double *K) {
  const int n = c->n, ni = n - 1;
  double *phi = calloc((size_t)n, sizeof *phi), *om = calloc((size_t)n, sizeof *om);
  double *acc = calloc((size_t)n, sizeof *acc);
  assert_true(phi && om && acc);
  for (int j = 0; j < n; ++j) {
    memset(phi, 0, sizeof(double) * (size_t)n);
    double top = 0.0;
    if (j < ni) phi[j] = 1.0;
    else top = 1.0;
    double t = hs_column_eval(c, phi, om, top, 0.0, acc);
    for (int i = 0; i < ni; ++i) K[i * n + j] = -acc[i] * c->j_node;
    K[ni * n + j] = -t;
  }
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      if (abs(i - j) > 2) assert_true(K[i * n + j] == 0.0); /* pentadiagonal */
      assert_rel(K[i * n + j], K[j * n + i], 1e-12, K[0]);
    }
  free(phi);
  free(om);
  free(acc);
}

/* The segment column's elastic energy is the quadratic form of its probed forces,
 * 1/2 phi^T K phi, for St. Venant and both Vlasov stencils */
static void test_segment_energy_is_the_force_potential(void **state) {
  (void)state;
  uint64_t seed = 7;
  for (int warp = 0; warp <= 2; ++warp) {
    hs_column_params p;
    base_params(&p, HS_COLUMN_SEGMENTS, warp);
    p.segments = 12;
    hs_column c;
    assert_int_equal(hs_column_init(&c, &p, NULL), HS_OK);
    const int n = c.n;
    double K[144], phi[12];
    probe_segments(&c, K);
    for (int i = 0; i < n; ++i) phi[i] = hs_test_uniform(&seed, -0.1, 0.1);
    double e = 0.0;
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) e += 0.5 * phi[i] * K[i * n + j] * phi[j];
    assert_rel(hs_column_potential_energy(&c, phi, phi[n - 1]), e, 1e-12, 0.0);
  }
}

static void test_segments_converge_to_modes(void **state) {
  (void)state;
  for (int warp = 0; warp <= 2; warp += 2) {
    hs_column_params p;
    base_params(&p, HS_COLUMN_MODAL, warp);
    hs_column cm;
    assert_int_equal(hs_column_init(&cm, &p, NULL), HS_OK);
    static const int ns[3] = {20, 40, 80};
    double err[3][3];
    for (int t = 0; t < 3; ++t) {
      base_params(&p, HS_COLUMN_SEGMENTS, warp);
      p.segments = ns[t];
      hs_column cs;
      assert_int_equal(hs_column_init(&cs, &p, NULL), HS_OK);
      const int n = cs.n, ni = n - 1;
      double *K = calloc((size_t)(n * n), sizeof *K), *Ki = calloc((size_t)(ni * ni), sizeof *Ki);
      double *mass = calloc((size_t)n, sizeof *mass);
      assert_true(K && Ki && mass);
      probe_segments(&cs, K);
      /* the fixed interface: the top node clamped (its row and column dropped) */
      for (int i = 0; i < ni; ++i) {
        mass[i] = cs.j_node;
        for (int j = 0; j < ni; ++j) Ki[i * ni + j] = K[i * n + j];
      }
      for (int m = 0; m < 3; ++m) {
        double w2 = banded_eig(Ki, mass, ni, 2, m, 4.0 * cm.mode_w[m] * cm.mode_w[m]);
        err[t][m] = fabs(sqrt(w2) - cm.mode_w[m]) / cm.mode_w[m];
      }
      print_message("%s, N = %d: clamped-interface modes 1-3 differ from the modal "
                    "frequencies by %.3g, %.3g, %.3g\n",
                    warp ? "restrained" : "St. Venant", ns[t], err[t][0], err[t][1], err[t][2]);
      free(K);
      free(Ki);
      free(mass);
    }
    for (int m = 0; m < 3; ++m) {
      assert_true(err[2][m] < 2e-3);
      for (int t = 0; t < 2; ++t) /* 1/N^2 */
        assert_true(err[t][m] / err[t + 1][m] > 3.5 && err[t][m] / err[t + 1][m] < 4.5);
    }
  }
}

/* tip twist of a column carrying j_tip under a constant tip torque, damped to rest by
 * Kelvin-Voigt damping, by RK4 on the probed linear system */
static void settle(const hs_column *c, double j_tip, double torque, double dt, long steps,
                   double *top, double *q_out) {
  const int n = c->ncoord + 1;
  double *A = calloc((size_t)(4 * n * n), sizeof *A);
  double *x = calloc((size_t)(2 * n), sizeof *x), *k[4], *xt = calloc((size_t)(2 * n), sizeof *xt);
  assert_true(A && x && xt);
  for (int i = 0; i < 4; ++i) {
    k[i] = calloc((size_t)(2 * n), sizeof(double));
    assert_non_null(k[i]);
  }
  probe_system(c, j_tip, NULL, A);
  /* the torque's input vector: the top's acceleration T / (j_top + j_tip), then the
   * modes' share through hs_column_finish */
  double *bvec = calloc((size_t)(2 * n), sizeof *bvec), *accm = calloc((size_t)n, sizeof *accm);
  assert_true(bvec && accm);
  bvec[n] = torque / (c->j_top + j_tip);
  hs_column_finish(c, bvec[n], accm);
  for (int i = 1; i < n; ++i) bvec[n + i] = accm[i - 1];
  for (long s = 0; s < steps; ++s)
    for (int stage = 0; stage < 4; ++stage) {
      const double f = stage == 0 ? 0.0 : (stage == 3 ? 1.0 : 0.5);
      for (int i = 0; i < 2 * n; ++i) xt[i] = x[i] + (stage ? f * dt * k[stage - 1][i] : 0.0);
      for (int i = 0; i < 2 * n; ++i) {
        double v = bvec[i];
        for (int j = 0; j < 2 * n; ++j) v += A[i * 2 * n + j] * xt[j];
        k[stage][i] = v;
      }
      if (stage == 3)
        for (int i = 0; i < 2 * n; ++i)
          x[i] += dt / 6.0 * (k[0][i] + 2.0 * (k[1][i] + k[2][i]) + k[3][i]);
    }
  *top = x[0];
  for (int i = 1; i < n; ++i) q_out[i - 1] = x[i];
  free(A);
  free(x);
  free(xt);
  free(bvec);
  free(accm);
  for (int i = 0; i < 4; ++i) free(k[i]);
}

static void test_static_twist(void **state) {
  (void)state;
  const double T = 150.0;
  for (int warp = 0; warp <= 2; warp += 2) {
    hs_column_params p;
    base_params(&p, HS_COLUMN_MODAL, warp);
    p.modes = 2;
    p.damping_time = 1e-2; /* heavy, to settle quickly */
    hs_column c;
    assert_int_equal(hs_column_init(&c, &p, NULL), HS_OK);
    const double L = p.length, k = sqrt(gjt(&p) / ecw(&p));
    const double ref = warp ? T / gjt(&p) * (L - tanh(k * L) / k) : T * L / gjt(&p);
    /* probed: the top's spring is the static stiffness and the modes carry no static load */
    double q[HS_COLUMN_MAX_MODES] = {0}, qd[HS_COLUMN_MAX_MODES] = {0}, acc[HS_COLUMN_MAX_MODES];
    assert_rel(-hs_column_eval(&c, q, qd, 1.0, 0.0, acc), T / ref, 1e-12, 0.0);
    for (int i = 0; i < c.nmodes; ++i) assert_true(acc[i] == 0.0);
    /* time domain: settle under the torque (slowest mode ~ 60 rad/s with 1 kg m^2 on
     * top, zeta = tau w / 2 ~ 0.3: 3 s is ~ 50 of its decay times) */
    double top, eta[HS_COLUMN_MAX_MODES];
    settle(&c, 1.0, T, 1e-5, 300000, &top, eta);
    print_message("%s: static twist %.9g rad, closed form %.9g rad\n",
                  warp ? "restrained (Timoshenko & Gere)" : "St. Venant, T L/(G J_t)", top, ref);
    assert_rel(top, ref, 1e-6, 0.0);
    for (int i = 0; i < c.nmodes; ++i) assert_true(fabs(eta[i]) < 1e-6 * ref);
    /* the twist along the column: linear, or Timoshenko & Gere's
     * phi(x) = T/(G J_t k) [kx - sinh kx + tanh kL (cosh kx - 1)] */
    for (int i = 1; i < 10; ++i) {
      double x = L * i / 10.0;
      double ex = warp ? T / (gjt(&p) * k) * (k * x - sinh(k * x) + tanh(k * L) * (cosh(k * x) - 1.0))
                       : T * x / gjt(&p);
      assert_rel(hs_column_twist_at(&c, eta, top, x), ex, 1e-6, ref);
    }
  }
}

/* spectral radius of A by normalised power iteration: the mean log growth per step */
static double spectral_radius(const double *A, int n) {
  double *v = malloc(sizeof(double) * (size_t)n), *w = malloc(sizeof(double) * (size_t)n);
  assert_true(v && w);
  uint64_t seed = 12345;
  for (int i = 0; i < n; ++i) v[i] = hs_test_uniform(&seed, -1.0, 1.0);
  double logsum = 0.0;
  const int burn = 2000, iters = 40000;
  for (int it = 0; it < burn + iters; ++it) {
    double nrm = 0.0;
    for (int i = 0; i < n; ++i) {
      double s = 0.0;
      for (int j = 0; j < n; ++j) s += A[i * n + j] * v[j];
      w[i] = s;
      nrm += s * s;
    }
    nrm = sqrt(nrm);
    if (it >= burn) logsum += log(nrm);
    for (int i = 0; i < n; ++i) v[i] = w[i] / nrm;
  }
  free(v);
  free(w);
  return exp(logsum / iters);
}

static void test_fastest_rate(void **state) {
  (void)state;
  /* modal: Kelvin-Voigt and per-mode ratio damping, bare top (where the bound is the
   * exact spectrum) and with an inertia on it (where it must stay an upper bound) */
  for (int warp = 0; warp <= 2; warp += 2)
    for (int damp = 0; damp < 2; ++damp)
      for (int kk = 1; kk <= 6; kk += 5) {
        hs_column_params p;
        base_params(&p, HS_COLUMN_MODAL, warp);
        p.modes = kk;
        p.damping_time = 2e-4;
        p.modal_damping = damp ? HS_COLUMN_DAMPING_RATIO : HS_COLUMN_DAMPING_KELVIN_VOIGT;
        p.damping_ratio = 0.05;
        hs_column c;
        assert_int_equal(hs_column_init(&c, &p, NULL), HS_OK);
        const int n = 2 * (c.ncoord + 1);
        double *A = calloc((size_t)(n * n), sizeof *A);
        assert_non_null(A);
        for (int tip = 0; tip < 2; ++tip) {
          memset(A, 0, sizeof(double) * (size_t)(n * n));
          probe_system(&c, tip ? 3.0 : 0.0, NULL, A);
          double rho = spectral_radius(A, n), bound = hs_column_fastest_rate(&c);
          print_message("%s, %s damping, k = %d, tip %g kg m^2: spectral radius %.5g 1/s, "
                        "bound %.5g 1/s\n",
                        warp ? "restrained" : "St. Venant", damp ? "ratio" : "Kelvin-Voigt", kk,
                        tip ? 3.0 : 0.0, rho, bound);
          assert_true(bound >= rho * (1.0 - 2e-3));
          if (!tip) assert_true(bound <= 1.25 * rho);
        }
        free(A);
      }
  /* segments with the Vlasov stencil: the Gershgorin bound against the probed spectrum
   * with a tip inertia */
  static const int ns[3] = {10, 20, 40};
  for (int t = 0; t < 3; ++t)
    for (int warp = 1; warp <= 2; ++warp) {
      hs_column_params p;
      base_params(&p, HS_COLUMN_SEGMENTS, warp);
      p.segments = ns[t];
      p.damping_time = 2e-6;
      hs_column c;
      assert_int_equal(hs_column_init(&c, &p, NULL), HS_OK);
      const int n = c.n;
      double *K = calloc((size_t)(n * n), sizeof *K), *mass = calloc((size_t)n, sizeof *mass);
      assert_true(K && mass);
      probe_segments(&c, K);
      for (int i = 0; i < n; ++i) mass[i] = i < n - 1 ? c.j_node : c.j_top + 3.0;
      double hi = 0.0;
      for (int i = 0; i < n; ++i) {
        double r = 0.0;
        for (int j = 0; j < n; ++j) r += fabs(K[i * n + j]);
        hi = fmax(hi, r / mass[i]);
      }
      double w = sqrt(banded_eig(K, mass, n, 2, n - 1, 1.01 * hi));
      double zeta = 0.5 * p.damping_time * w;
      double fastest = zeta < 1.0 ? w : w * (zeta + sqrt(zeta * zeta - 1.0));
      double bound = hs_column_fastest_rate(&c);
      print_message("Vlasov segments (%s), N = %d: fastest |lambda| %.4g 1/s, bound %.4g 1/s\n",
                    warp == 2 ? "restrained" : "free", n, fastest, bound);
      assert_true(bound >= fastest && bound <= 1.25 * fastest);
      free(K);
      free(mass);
    }
}

/* ---- the modal column in the plant ---- */

/* EE and twist of the line under conventional control; the controller sampled at 10 us
 * whatever the step */
static void line_run(hs_column_model model, int size, int warp, double duration, double dt,
                     long *n, double **xy, double **phi) {
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("line-conventional", &p), HS_OK);
  p.solver.method = HS_METHOD_RK4; /* the steps below are RK4's limits */
  p.plant.column.model = model;
  if (model == HS_COLUMN_MODAL) p.plant.column.modes = size;
  else p.plant.column.segments = size;
  if (!warp) {
    p.plant.column.warping_constant = 0.0;
    p.plant.column.warping_restrained = 0;
  }
  p.solver.duration = duration;
  p.solver.dt = dt;
  p.control.sample_period = 1e-5;
  hs_experiment *e = NULL;
  hs_error err;
  int rc = hs_experiment_create(&p, &e, &err);
  if (rc) print_message("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  assert_int_equal(hs_experiment_run(e, &err), HS_OK);
  const hs_record *r = hs_experiment_record(e);
  *n = r->nrow;
  *xy = malloc(sizeof(double) * (size_t)(2 * r->nrow));
  *phi = malloc(sizeof(double) * (size_t)r->nrow);
  assert_true(*xy && *phi);
  for (long k = 0; k < r->nrow; ++k) {
    (*xy)[2 * k] = r->data[k * r->ncol + HS_REC_X_EE];
    (*xy)[2 * k + 1] = r->data[k * r->ncol + HS_REC_Y_EE];
    (*phi)[k] = r->data[k * r->ncol + HS_REC_TWIST];
  }
  hs_experiment_free(&e);
}

static double max_ee_diff(const double *a, const double *b, long n) {
  double d = 0.0;
  for (long k = 0; k < n; ++k) d = fmax(d, hypot(a[2 * k] - b[2 * k], a[2 * k + 1] - b[2 * k + 1]));
  return d;
}

static double max_diff(const double *a, const double *b, long n) {
  double d = 0.0;
  for (long k = 0; k < n; ++k) d = fmax(d, fabs(a[k] - b[k]));
  return d;
}

static void test_line_segments_converge_to_modal(void **state) {
  (void)state;
  /* St. Venant column: N = 10, 20, 40 against 8 modes over the whole 1.5 s line */
  long n0, n;
  double *ref, *ref_phi, *xy, *phi;
  line_run(HS_COLUMN_MODAL, 8, 0, 1.5, 1e-5, &n0, &ref, &ref_phi);
  double *k2, *k2_phi;
  line_run(HS_COLUMN_MODAL, 2, 0, 1.5, 1e-5, &n, &k2, &k2_phi);
  assert_true(n == n0);
  double e_modal = max_ee_diff(k2, ref, n);
  print_message("St. Venant line: modal k = 2 vs k = 8: EE %.3g mm, twist %.3g rad\n",
                1e3 * e_modal, max_diff(k2_phi, ref_phi, n));
  assert_true(e_modal < 1e-7); /* 0.1 um */
  free(k2);
  free(k2_phi);
  static const int ns[3] = {10, 20, 40};
  double ee[3], tw[3];
  for (int t = 0; t < 3; ++t) {
    line_run(HS_COLUMN_SEGMENTS, ns[t], 0, 1.5, 1e-5, &n, &xy, &phi);
    assert_true(n == n0);
    ee[t] = max_ee_diff(xy, ref, n);
    tw[t] = max_diff(phi, ref_phi, n);
    print_message("St. Venant line, N = %d: EE %.3g mm, twist %.3g rad from the modal column\n",
                  ns[t], 1e3 * ee[t], tw[t]);
    free(xy);
    free(phi);
  }
  assert_true(ee[0] < 1e-5 && tw[0] < 1e-5); /* N = 10 within 0.01 mm, 1e-5 rad */
  for (int t = 0; t < 2; ++t) assert_true(ee[t] / ee[t + 1] > 3.0 && tw[t] / tw[t + 1] > 3.0);
  free(ref);
  free(ref_phi);

  /* the default Vlasov column (restrained): segments need dt ~ 1 us at N = 20; over the
   * move and the twist's first peak (0.3 s), N = 10 and 20 converge as 1/N^2 towards the
   * modal column, and their Richardson extrapolation (4 x_20 - x_10) / 3 lands far closer */
  line_run(HS_COLUMN_MODAL, 4, 1, 0.3, 1e-5, &n0, &ref, &ref_phi);
  double *s10, *p10, *s20, *p20;
  line_run(HS_COLUMN_SEGMENTS, 10, 1, 0.3, 1e-5, &n, &s10, &p10);
  assert_true(n == n0);
  line_run(HS_COLUMN_SEGMENTS, 20, 1, 0.3, 1e-6, &n, &s20, &p20);
  assert_true(n == n0);
  double e10 = max_ee_diff(s10, ref, n), e20 = max_ee_diff(s20, ref, n);
  double *rich = malloc(sizeof(double) * (size_t)(2 * n));
  assert_non_null(rich);
  for (long k = 0; k < 2 * n; ++k) rich[k] = (4.0 * s20[k] - s10[k]) / 3.0;
  double er = max_ee_diff(rich, ref, n);
  print_message("restrained line (0.3 s): N = 10 %.3g mm, N = 20 %.3g mm, Richardson %.3g mm "
                "from the modal column\n",
                1e3 * e10, 1e3 * e20, 1e3 * er);
  assert_true(e10 / e20 > 3.0 && e10 / e20 < 5.0);
  assert_true(er < 0.1 * e20);
  free(rich);
  free(s10);
  free(p10);
  free(s20);
  free(p20);
  free(ref);
  free(ref_phi);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_frequencies_closed_forms),
      cmocka_unit_test(test_shapes_solve_the_torsion_equation),
      cmocka_unit_test(test_tip_inertia_converges_to_the_shaft),
      cmocka_unit_test(test_segment_energy_is_the_force_potential),
      cmocka_unit_test(test_segments_converge_to_modes),
      cmocka_unit_test(test_static_twist),
      cmocka_unit_test(test_fastest_rate),
      cmocka_unit_test(test_line_segments_converge_to_modal),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
