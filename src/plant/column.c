/* The torsion column: lumped segments or Craig-Bampton modes. See column.h. */
#include "hscara/column.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "plant_hot.h"

void hs_column_params_default(hs_column_params *p) {
  /* W4x13 wide-flange (CISC tables) in steel: see docs/parameters.md */
  p->model = HS_COLUMN_MODAL;
  p->segments = 50;
  p->modes = 2;
  p->length = 1.41; /* calibrated to paper 000 Figs. 13, 16, 17 (R8.conv, R9.conv) */
  p->shear_modulus = 81e9;
  p->youngs_modulus = 210e9;
  p->density = 7850.0;
  p->section = HS_SECTION_DIRECT;
  p->depth = 0.106;
  p->flange_width = 0.103;
  p->web_thickness = 0.0071;
  p->flange_thickness = 0.0088;
  p->torsion_constant = 6.29e-8;
  p->polar_moment = 0.050 / 7850.0;
  p->warping_constant = 3800e-12; /* 3800 cm^6 = 3.8e-9 m^6 */
  p->warping_restrained = 1;      /* welded base plate (docs/model.md) */
  p->damping_time = 2e-4;
  p->modal_damping = HS_COLUMN_DAMPING_KELVIN_VOIGT;
  p->damping_ratio = 0.005;
}

void hs_ibeam_section(double h, double b, double tw, double tf, double *j_t, double *i_p,
                      double *c_w) {
  double hw = h - 2.0 * tf;
  *j_t = (2.0 * b * tf * tf * tf + hw * tw * tw * tw) / 3.0;
  double ix = (b * h * h * h - (b - tw) * hw * hw * hw) / 12.0;
  double iy = (2.0 * tf * b * b * b + hw * tw * tw * tw) / 12.0;
  *i_p = ix + iy;
  *c_w = tf * b * b * b * (h - tf) * (h - tf) / 24.0;
}

/* ---- closed forms of the uniform column ---- */

/* z - tanh z, accurate for small z (the cancellation would cost (1/z)^2 of precision) */
static double z_minus_tanh(double z) {
  if (fabs(z) < 0.1) {
    double z2 = z * z;
    return z * z2 * (1.0 / 3.0 - z2 * (2.0 / 15.0 - z2 * (17.0 / 315.0 - z2 * 62.0 / 2835.0)));
  }
  return z - tanh(z);
}

/* z - sinh z, likewise */
static double z_minus_sinh(double z) {
  if (fabs(z) < 0.1) {
    double z2 = z * z;
    return -z * z2 * (1.0 / 6.0 + z2 * (1.0 / 120.0 + z2 * (1.0 / 5040.0 + z2 / 362880.0)));
  }
  return z - sinh(z);
}

/* Static constraint shape with the base's warping restrained (phi(0) = phi'(0) = 0,
 * phi(L) = 1, phi''(L) = 0): Timoshenko & Gere's cantilever under a tip torque,
 * psi = [kx - sinh kx + tanh kL (cosh kx - 1)] / (kL - tanh kL). For kL > 1 the
 * hyperbolic pair is rewritten as sinh(k(L - x)) / cosh(kL) - tanh kL, which neither
 * overflows nor cancels. */
static double psi_restrained(double k, double L, double x) {
  const double kl = k * L, kx = k * x, den = z_minus_tanh(kl);
  if (kl <= 1.0) {
    double ch1 = 2.0 * sinh(0.5 * kx) * sinh(0.5 * kx); /* cosh kx - 1 */
    return (z_minus_sinh(kx) + tanh(kl) * ch1) / den;
  }
  const double e2l = exp(-2.0 * kl);
  double hyp = (exp(-kx) - exp(-k * (2.0 * L - x))) / (1.0 + e2l);
  return (kx - tanh(kl) + hyp) / den;
}

/* Characteristic function of the fixed-interface modes with the base's warping
 * restrained (phi(0) = phi'(0) = phi(L) = phi''(L) = 0) at beta L = bl: alpha tan(beta L)
 * = beta tanh(alpha L), multiplied by cos(beta L) so that it has no poles. */
static double restrained_char(double bl, double kl) {
  double al = sqrt(bl * bl + kl * kl);
  return al * sin(bl) - bl * cos(bl) * tanh(al);
}

/* Root in (n pi, (n + 1/2) pi), where the function changes sign (at n pi it is
 * -(-1)^n bl tanh(al), at (n + 1/2) pi it is (-1)^n al), by bisection to the last bit. */
static double restrained_root(int n, double kl) {
  double lo = n * HS_PI, hi = (n + 0.5) * HS_PI;
  double flo = restrained_char(lo, kl);
  for (int it = 0; it < 200 && hi - lo > 4e-16 * hi; ++it) {
    double mid = 0.5 * (lo + hi), fm = restrained_char(mid, kl);
    if ((fm < 0.0) == (flo < 0.0)) {
      lo = mid;
      flo = fm;
    } else {
      hi = mid;
    }
  }
  return 0.5 * (lo + hi);
}

double hs_column_shape(const hs_column *c, int n, double x) {
  const double L = c->p.length;
  if (n == 0) {
    if (c->vlasov && c->p.warping_restrained) return psi_restrained(sqrt(c->kw2), L, x);
    return x / L;
  }
  if (n < 1 || n > c->nmodes) return 0.0;
  const double b = c->mode_beta[n - 1], a = c->mode_alpha[n - 1];
  const double *s = c->shape_c[n - 1];
  if (a == 0.0) return s[1] * sin(b * x);
  return s[0] * cos(b * x) + s[1] * sin(b * x) + s[2] * exp(-a * x) + s[3] * exp(-a * (L - x));
}

/* ---- quadrature over [0, L] for the modal integrals ---- */

#define GL_N 16

/* Gauss-Legendre nodes and weights on [-1, 1]: Newton on P_n from the three-term
 * recurrence, started from Tricomi's approximation of the roots. */
static void gauss_legendre(double *xg, double *wg) {
  for (int i = 0; i < GL_N; ++i) {
    double z = cos(HS_PI * (i + 0.75) / (GL_N + 0.5)), pp = 1.0;
    for (int it = 0; it < 100; ++it) {
      double p0 = 1.0, p1 = 0.0;
      for (int j = 1; j <= GL_N; ++j) {
        double p2 = p1;
        p1 = p0;
        p0 = ((2.0 * j - 1.0) * z * p1 - (j - 1.0) * p2) / j;
      }
      pp = GL_N * (z * p0 - p1) / (z * z - 1.0);
      double dz = p0 / pp;
      z -= dz;
      if (fabs(dz) < 1e-16) break;
    }
    xg[i] = z;
    wg[i] = 2.0 / ((1.0 - z * z) * pp * pp);
  }
}

/* Panel edges over [0, L]: uniform panels no wider than a quarter of the shortest
 * wavelength, and near both ends geometric panels down to a fifth of the shortest
 * boundary-layer length 1/alpha, so that 16-point rules integrate every shape to
 * rounding. Returns the edge count. */
#define MAX_EDGES 1024
static int panel_edges(double L, double beta_max, double alpha_max, double *e) {
  int pu = (int)ceil(2.0 * beta_max * L / HS_PI) + 16;
  if (pu > 400) pu = 400;
  const double w = L / pu;
  double layer[128];
  int nl = 0;
  if (alpha_max > 0.0) {
    double d = 0.2 / alpha_max;
    while (d < w && nl < 120) {
      layer[nl++] = d;
      d *= 2.0;
    }
  }
  int ne = 0;
  e[ne++] = 0.0;
  for (int i = 0; i < nl; ++i) e[ne++] = layer[i];
  for (int i = 1; i < pu; ++i) e[ne++] = i * w;
  for (int i = nl - 1; i >= 0; --i) e[ne++] = L - layer[i];
  e[ne++] = L;
  return ne;
}

/* m_n = rho I_p int Phi_n^2, M_bn = rho I_p int psi Phi_n, M_bb = rho I_p int psi^2 */
static void modal_integrals(hs_column *c) {
  const int k = c->nmodes;
  const double L = c->p.length, rip = c->p.density * c->i_p;
  double xg[GL_N], wg[GL_N], edges[MAX_EDGES];
  gauss_legendre(xg, wg);
  double bmax = 1.0 / L, amax = c->vlasov && c->p.warping_restrained ? sqrt(c->kw2) : 0.0;
  for (int n = 0; n < k; ++n) {
    if (c->mode_beta[n] > bmax) bmax = c->mode_beta[n];
    if (c->mode_alpha[n] > amax) amax = c->mode_alpha[n];
  }
  const int ne = panel_edges(L, bmax, amax, edges);
  double mm[HS_COLUMN_MAX_MODES] = {0}, mb[HS_COLUMN_MAX_MODES] = {0}, bb = 0.0;
  for (int p = 0; p + 1 < ne; ++p) {
    const double a = edges[p], b = edges[p + 1], h = 0.5 * (b - a), mid = 0.5 * (a + b);
    for (int g = 0; g < GL_N; ++g) {
      const double x = mid + h * xg[g], w = h * wg[g];
      const double psi = hs_column_shape(c, 0, x);
      bb += w * psi * psi;
      for (int n = 0; n < k; ++n) {
        const double f = hs_column_shape(c, n + 1, x);
        mm[n] += w * f * f;
        mb[n] += w * psi * f;
      }
    }
  }
  c->j_static = rip * bb;
  for (int n = 0; n < k; ++n) {
    c->mode_mass[n] = rip * mm[n];
    c->mode_coupling[n] = rip * mb[n];
  }
}

/* ---- small dense symmetric eigenproblems (model creation only) ---- */

/* Cholesky A = L L^T in place (lower triangle), n x n row-major; 0 if not SPD */
static int cholesky(double *a, int n) {
  for (int j = 0; j < n; ++j) {
    double d = a[j * n + j];
    for (int k = 0; k < j; ++k) d -= a[j * n + k] * a[j * n + k];
    if (!(d > 0.0)) return 0;
    d = sqrt(d);
    a[j * n + j] = d;
    for (int i = j + 1; i < n; ++i) {
      double s = a[i * n + j];
      for (int k = 0; k < j; ++k) s -= a[i * n + k] * a[j * n + k];
      a[i * n + j] = s / d;
    }
  }
  return 1;
}

/* S = L^-1 B L^-T for symmetric B (overwritten), L from cholesky() */
static void congruence(const double *l, double *b, int n) {
  /* B <- L^-1 B: forward substitution on every column */
  for (int col = 0; col < n; ++col)
    for (int i = 0; i < n; ++i) {
      double s = b[i * n + col];
      for (int k = 0; k < i; ++k) s -= l[i * n + k] * b[k * n + col];
      b[i * n + col] = s / l[i * n + i];
    }
  /* B <- B L^-T: forward substitution on every row */
  for (int row = 0; row < n; ++row)
    for (int j = 0; j < n; ++j) {
      double s = b[row * n + j];
      for (int k = 0; k < j; ++k) s -= b[row * n + k] * l[j * n + k];
      b[row * n + j] = s / l[j * n + j];
    }
  for (int i = 0; i < n; ++i) /* symmetric up to rounding: make it exactly so */
    for (int j = 0; j < i; ++j) b[i * n + j] = b[j * n + i] = 0.5 * (b[i * n + j] + b[j * n + i]);
}

/* eigenvalues of a symmetric matrix (destroyed) by cyclic Jacobi rotations */
static void jacobi_eigenvalues(double *a, int n, double *ev) {
  for (int sweep = 0; sweep < 100; ++sweep) {
    double off = 0.0, diag = 0.0;
    for (int i = 0; i < n; ++i) {
      diag += a[i * n + i] * a[i * n + i];
      for (int j = i + 1; j < n; ++j) off += a[i * n + j] * a[i * n + j];
    }
    if (off <= 1e-30 * diag) break;
    for (int p = 0; p < n; ++p)
      for (int q = p + 1; q < n; ++q) {
        double apq = a[p * n + q];
        if (apq == 0.0) continue;
        double theta = (a[q * n + q] - a[p * n + p]) / (2.0 * apq);
        double t = (theta >= 0.0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
        double cs = 1.0 / sqrt(t * t + 1.0), sn = t * cs;
        for (int k = 0; k < n; ++k) { /* columns p, q */
          double akp = a[k * n + p], akq = a[k * n + q];
          a[k * n + p] = cs * akp - sn * akq;
          a[k * n + q] = sn * akp + cs * akq;
        }
        for (int k = 0; k < n; ++k) { /* rows p, q */
          double apk = a[p * n + k], aqk = a[q * n + k];
          a[p * n + k] = cs * apk - sn * aqk;
          a[q * n + k] = sn * apk + cs * aqk;
        }
      }
  }
  for (int i = 0; i < n; ++i) ev[i] = a[i * n + i];
}

/* |lambda| of the fastest eigenvalue of a mode w with Kelvin-Voigt ratio zeta */
static double kv_rate(double w, double zeta) {
  return zeta <= 1.0 ? w : w * (zeta + sqrt(zeta * zeta - 1.0));
}

/* The Craig-Bampton column with a bare top: M = [[M_bb, M_bn], [M_bn, diag m_n]],
 * K = diag(k_static, m_n w_n^2), C = diag(c_static, c_n). */
static int modal_fastest_rate(hs_column *c, hs_error *err) {
  const int k = c->nmodes, n = k + 1;
  double *mm = calloc((size_t)(3 * n * n + n), sizeof *mm);
  if (!mm) return hs_error_set(err, HS_ENOMEM, "column: cannot allocate %d modes", k);
  double *kk = mm + n * n, *cc = kk + n * n, *ev = cc + n * n;
  mm[0] = c->j_static;
  kk[0] = c->k_static;
  cc[0] = c->c_static;
  for (int i = 1; i < n; ++i) {
    mm[i] = mm[i * n] = c->mode_coupling[i - 1];
    mm[i * n + i] = c->mode_mass[i - 1];
    kk[i * n + i] = c->mode_k[i - 1];
    cc[i * n + i] = c->mode_c[i - 1];
  }
  if (!cholesky(mm, n)) {
    free(mm);
    return hs_error_set(err, HS_EINVAL, "column: the modal mass matrix of %d modes is not "
                        "positive definite (too many modes for double precision?)", k);
  }
  congruence(mm, kk, n);
  jacobi_eigenvalues(kk, n, ev);
  double rate = 0.0, w_max = 0.0;
  for (int i = 0; i < n; ++i) {
    double w = sqrt(fmax(ev[i], 0.0));
    w_max = fmax(w_max, w);
    if (c->p.modal_damping == HS_COLUMN_DAMPING_KELVIN_VOIGT)
      rate = fmax(rate, kv_rate(w, 0.5 * c->p.damping_time * w));
  }
  if (c->p.modal_damping == HS_COLUMN_DAMPING_RATIO) {
    congruence(mm, cc, n);
    jacobi_eigenvalues(cc, n, ev);
    double c_max = 0.0;
    for (int i = 0; i < n; ++i) c_max = fmax(c_max, ev[i]);
    rate = fmax(w_max, c_max);
  }
  c->fastest_rate = rate;
  c->w_max = w_max;
  free(mm);
  return HS_OK;
}

static int modal_init(hs_column *c, hs_error *err) {
  const int k = c->nmodes;
  const double L = c->p.length, rip = c->p.density * c->i_p;
  const double gj = c->p.shear_modulus * c->j_t, ecw = c->vlasov ? c->p.youngs_modulus * c->c_w : 0.0;
  const int restrained = c->vlasov && c->p.warping_restrained;
  const double kl = restrained ? sqrt(c->kw2) * L : 0.0;
  for (int i = 0; i < k; ++i) {
    const int n = i + 1;
    double b, a = 0.0, w2;
    if (!restrained) {
      b = n * HS_PI / L;
      w2 = (gj * b * b + ecw * b * b * b * b) / rip;
      c->shape_c[i][1] = 1.0;
    } else {
      b = restrained_root(n, kl) / L;
      a = sqrt(b * b + c->kw2);
      w2 = ecw * a * a * b * b / rip;
      /* Phi = (1 - E^2) cos bx - (a/b)(1 + E^2) sin bx - e^{-ax} + E e^{-a(L-x)},
       * E = e^{-aL}: the solution with Phi(0) = Phi'(0) = 0 and Phi(L) = Phi''(L) = 0
       * written on decaying exponentials, so nothing overflows or cancels */
      const double e = exp(-a * L);
      double *s = c->shape_c[i];
      s[0] = 1.0 - e * e;
      s[1] = -(a / b) * (1.0 + e * e);
      s[2] = -1.0;
      s[3] = e;
    }
    c->mode_beta[i] = b;
    c->mode_alpha[i] = a;
    c->mode_w[i] = sqrt(w2);
  }
  modal_integrals(c);
  /* normalise like sin(n pi x/L): int Phi^2 = L/2, and the sign of Phi'(L) as sin's,
   * (-1)^n */
  for (int i = 0; i < k; ++i) {
    double scale = sqrt(0.5 * L * rip / c->mode_mass[i]);
    const double h = 1e-6 * L;
    const double slope = hs_column_shape(c, i + 1, L) - hs_column_shape(c, i + 1, L - h);
    const int odd = (i + 1) % 2 == 1;
    if (restrained && (slope < 0.0) != odd) scale = -scale;
    for (int j = 0; j < 4; ++j) c->shape_c[i][j] *= scale;
    c->mode_mass[i] *= scale * scale;
    c->mode_coupling[i] *= scale;
  }
  double schur = c->j_static;
  for (int i = 0; i < k; ++i) {
    const double zeta = c->p.modal_damping == HS_COLUMN_DAMPING_RATIO
                            ? c->p.damping_ratio
                            : 0.5 * c->p.damping_time * c->mode_w[i];
    c->mode_zeta[i] = zeta;
    c->mode_k[i] = c->mode_mass[i] * c->mode_w[i] * c->mode_w[i];
    c->mode_c[i] = 2.0 * zeta * c->mode_mass[i] * c->mode_w[i];
    c->mode_inv_m[i] = 1.0 / c->mode_mass[i];
    c->mode_a[i] = c->mode_coupling[i] / c->mode_mass[i];
    schur -= c->mode_coupling[i] * c->mode_a[i];
  }
  /* the Schur complement is the inertia of the dropped modes, sum_{n>k} M_bn^2/m_n
   * (-> 0 as k grows); rounding must not make it negative */
  if (!(schur > 1e-12 * c->j_static)) schur = 1e-12 * c->j_static;
  c->j_top = schur;
  return modal_fastest_rate(c, err);
}

void hs_column_declare_states(const hs_column *c, hs_state_info top[2],
                              hs_state_info *interior) {
  const double quarter = 0.5 * HS_PI, w = HS_STATE_RATE_MAX;
  const char *mode = "column torsion modes";
  if (top) {
    hs_state_declare(&top[0], "phi", "rad", -quarter, quarter, 1.0, HS_MODE_COLUMN, -1, mode);
    top[0].flags = HS_STATE_MEASURED; /* the twist: the camera sees it */
    hs_state_declare(&top[1], "dphi", "rad/s", -w, w, 1.0, HS_MODE_COLUMN, -1, mode);
    top[1].probe[0] = 0.05;
    top[1].probe[1] = -0.05;
  }
  if (!interior) return;
  /* segment model: node twists; modal model: mode amplitudes (rad: each shape is
   * normalised like sin(n pi x/L)) */
  const int modal = c->model == HS_COLUMN_MODAL, n = c->ncoord;
  char name[HS_STATE_NAME_LEN];
  for (int i = 0; i < n; ++i) {
    snprintf(name, sizeof name, modal ? "col_eta_%d" : "col_phi_%d", i + 1);
    hs_state_declare(&interior[i], name, "rad", -quarter, quarter, 1.0, HS_MODE_COLUMN, -1,
                     mode);
    snprintf(name, sizeof name, modal ? "col_eta_rate_%d" : "col_omega_%d", i + 1);
    hs_state_declare(&interior[n + i], name, "rad/s", -w, w, 1.0, HS_MODE_COLUMN, -1, mode);
  }
}

int hs_column_init(hs_column *c, const hs_column_params *p, hs_error *err) {
  memset(c, 0, sizeof *c);
  c->p = *p;
  c->warping_factor = 1.0;
  if (p->model != HS_COLUMN_RIGID && p->model != HS_COLUMN_SEGMENTS && p->model != HS_COLUMN_MODAL)
    return hs_error_set(err, HS_EINVAL, "column.model = %d: must be rigid, segments or modal",
                        (int)p->model);
  if (p->segments < 0 || p->segments > HS_COLUMN_MAX_SEGMENTS)
    return hs_error_set(err, HS_EINVAL, "column.segments = %d: must be in [0, %d] (0 = rigid)",
                        p->segments, HS_COLUMN_MAX_SEGMENTS);
  if (p->model == HS_COLUMN_MODAL && (p->modes < 0 || p->modes > HS_COLUMN_MAX_MODES))
    return hs_error_set(err, HS_EINVAL, "column.modes = %d: must be in [0, %d]", p->modes,
                        HS_COLUMN_MAX_MODES);
  c->model = p->model;
  /* "segments: 0" asked for a rigid support before there was a model key, and keeps
   * meaning it for every model, so that older scenario files run unchanged */
  if (p->model == HS_COLUMN_RIGID || p->segments == 0) {
    c->model = HS_COLUMN_RIGID;
    return HS_OK;
  }
  if (!(p->length > 0.0))
    return hs_error_set(err, HS_EINVAL, "column.length_m = %g: must be > 0", p->length);
  if (!(p->shear_modulus > 0.0))
    return hs_error_set(err, HS_EINVAL, "column.shear_modulus_Pa = %g: must be > 0",
                        p->shear_modulus);
  if (!(p->density > 0.0))
    return hs_error_set(err, HS_EINVAL, "column.density_kg_m3 = %g: must be > 0", p->density);
  if (!(p->damping_time >= 0.0))
    return hs_error_set(err, HS_EINVAL, "column.damping_time_s = %g: must be >= 0",
                        p->damping_time);
  if (p->modal_damping != HS_COLUMN_DAMPING_KELVIN_VOIGT &&
      p->modal_damping != HS_COLUMN_DAMPING_RATIO)
    return hs_error_set(err, HS_EINVAL, "column.modal_damping = %d: must be kelvin-voigt or "
                        "ratio", (int)p->modal_damping);
  if (!(p->damping_ratio >= 0.0 && p->damping_ratio < 1.0))
    return hs_error_set(err, HS_EINVAL, "column.damping_ratio = %g: must be in [0, 1)",
                        p->damping_ratio);
  if (p->section == HS_SECTION_IBEAM) {
    if (!(p->depth > 0 && p->flange_width > 0 && p->web_thickness > 0 &&
          p->flange_thickness > 0 && 2.0 * p->flange_thickness < p->depth &&
          p->web_thickness < p->flange_width))
      return hs_error_set(err, HS_EINVAL,
                          "column.section: I-beam h = %g m, b = %g m, t_w = %g m, t_f = %g m "
                          "is not a valid section (all > 0, 2 t_f < h, t_w < b)",
                          p->depth, p->flange_width, p->web_thickness, p->flange_thickness);
    hs_ibeam_section(p->depth, p->flange_width, p->web_thickness, p->flange_thickness, &c->j_t,
                     &c->i_p, &c->c_w);
  } else if (p->section == HS_SECTION_DIRECT) {
    if (!(p->torsion_constant > 0.0))
      return hs_error_set(err, HS_EINVAL, "column.torsion_constant_m4 = %g: must be > 0",
                          p->torsion_constant);
    if (!(p->polar_moment > 0.0))
      return hs_error_set(err, HS_EINVAL, "column.polar_moment_m4 = %g: must be > 0",
                          p->polar_moment);
    if (!(p->warping_constant >= 0.0))
      return hs_error_set(err, HS_EINVAL, "column.warping_constant_m6 = %g: must be >= 0",
                          p->warping_constant);
    c->j_t = p->torsion_constant;
    c->i_p = p->polar_moment;
    c->c_w = p->warping_constant;
  } else {
    return hs_error_set(err, HS_EINVAL, "column.section = %d: must be ibeam or direct",
                        (int)p->section);
  }
  const double L = p->length, gj = p->shear_modulus * c->j_t;
  c->vlasov = c->c_w > 0.0;
  if (c->vlasov && !(p->youngs_modulus > 0.0))
    return hs_error_set(err, HS_EINVAL, "column.youngs_modulus_Pa = %g: must be > 0 with "
                        "warping_constant_m6 = %g", p->youngs_modulus, c->c_w);
  if (p->warping_restrained && !c->vlasov)
    return hs_error_set(err, HS_EINVAL, "column.warping_restrained needs warping_constant_m6 "
                        "= %g > 0", c->c_w);
  c->k_static = gj / L;
  if (c->vlasov) {
    c->kw2 = gj / (p->youngs_modulus * c->c_w);
    if (p->warping_restrained) {
      /* Timoshenko & Gere: phi(L) = T/(G J_t) (L - tanh(kL)/k) */
      const double kl = sqrt(c->kw2) * L;
      c->k_static = gj * kl / (L * z_minus_tanh(kl));
    }
  }
  c->warping_factor = c->k_static * L / gj;
  c->c_static = p->damping_time * c->k_static;

  if (c->model == HS_COLUMN_SEGMENTS) {
    c->n = p->segments;
    c->ncoord = c->n - 1;
    const double dl = L / c->n;
    c->k_seg = gj / dl;
    c->c_seg = p->damping_time * c->k_seg;
    c->kw_seg = c->vlasov ? p->youngs_modulus * c->c_w / (dl * dl * dl) : 0.0;
    c->j_node = p->density * c->i_p * dl;
    c->j_top = 0.5 * c->j_node;
    /* Gershgorin on J^-1 K: every row's absolute sum is at most 4 k_seg + 16 kw_seg over
     * an interior node's inertia (the top node has half the inertia and at most half
     * the row sum) */
    const double w_max = sqrt((4.0 * c->k_seg + 16.0 * c->kw_seg) / c->j_node);
    c->fastest_rate = kv_rate(w_max, 0.5 * p->damping_time * w_max);
    c->w_max = w_max;
    return HS_OK;
  }
  c->nmodes = p->modes;
  c->ncoord = c->nmodes;
  return modal_init(c, err);
}

/* Warping force on the segment nodes: -kw D^T W D y, D the second difference (nodes 0 =
 * floor .. N = top, y_0 = 0), W = 1 at interior nodes, the base's curvature 2 y_1 with
 * weight 1/2 when restrained (ghost y_{-1} = y_1) and omitted when free, the top's
 * curvature omitted (free warping). Row i: the standard finite-difference beam stencil
 * (1, -4, 6, -4, 1) inside, 7 (restrained) or 5 (free) on the diagonal of node 1. y is
 * phi + tau_d omega, so the Kelvin-Voigt damper shares the stencil. Adds to acc (scaled
 * by inv_j) and returns the force on the top node. */
static double warping_forces(const hs_column *c, const double *restrict phi,
                             const double *restrict omega, double phi_top, double omega_top,
                             double *restrict acc, double inv_j) {
  const int n = c->n;
  const double tau = c->p.damping_time, kw = c->kw_seg;
#define Y(i) ((i) <= 0 ? 0.0 : (i) >= n ? phi_top + tau * omega_top \
                                        : phi[(i) - 1] + tau * omega[(i) - 1])
#define KAPPA(j) ((j) >= 1 && (j) <= n - 1 ? Y((j) - 1) - 2.0 * Y(j) + Y((j) + 1) : 0.0)
  const double base = c->p.warping_restrained ? 2.0 * Y(1) : 0.0;
  for (int i = 1; i <= n - 1; ++i) {
    double f = KAPPA(i - 1) - 2.0 * KAPPA(i) + KAPPA(i + 1);
    if (i == 1) f += base;
    acc[i - 1] -= kw * inv_j * f;
  }
  double f_top = KAPPA(n - 1);
  if (n == 1) f_top += base;
#undef KAPPA
#undef Y
  return -kw * f_top;
}

/* The segment column's forces (hs_column_eval), out of line: the modal branch alone is
 * small enough to be inlined into the derivative (the call and the whole function's
 * prologue were about a fifth of the modal column's cost per evaluation) */
static double __attribute__((noinline))
segments_eval(const hs_column *c, const double *restrict q, const double *restrict qd,
              double phi_top, double omega_top, double *restrict acc);

/* Hot-path functions of hs_plant_deriv are defined inline: see plant.c. */
inline double hs_column_eval(const hs_column *c, const double *restrict q,
                             const double *restrict qd, double phi_top, double omega_top,
                             double *restrict acc) {
  if (c->model == HS_COLUMN_MODAL)
    return hs_column_modal_eval_k(c, q, qd, phi_top, omega_top, acc, c->nmodes);
  return segments_eval(c, q, qd, phi_top, omega_top, acc);
}

static double segments_eval(const hs_column *c, const double *restrict q,
                            const double *restrict qd, double phi_top, double omega_top,
                            double *restrict acc) {
  const int n = c->n;
  if (n == 0) return 0.0;
  const double k = c->k_seg, d = c->c_seg, inv_j = 1.0 / c->j_node;
  double t_top;
  if (n == 1) {
    t_top = -k * phi_top - d * omega_top;
  } else {
    /* node i (1..N-1, array index i-1) feels the springs below and above it:
     *   J acc_i = k (phi_{i-1} - 2 phi_i + phi_{i+1}) + c (w_{i-1} - 2 w_i + w_{i+1})
     * written as a stencil without a loop-carried dependence so that it vectorises; k/J
     * and c/J are formed once, saving a multiply per node */
    const double *phi = q, *omega = qd;
    const int ni = n - 1;
    const double kj = k * inv_j, dj = d * inv_j;
    acc[0] = kj * (-2.0 * phi[0] + (ni > 1 ? phi[1] : phi_top)) +
             dj * (-2.0 * omega[0] + (ni > 1 ? omega[1] : omega_top));
    for (int i = 1; i < ni - 1; ++i)
      acc[i] = kj * (phi[i - 1] - 2.0 * phi[i] + phi[i + 1]) +
               dj * (omega[i - 1] - 2.0 * omega[i] + omega[i + 1]);
    if (ni > 1)
      acc[ni - 1] = kj * (phi[ni - 2] - 2.0 * phi[ni - 1] + phi_top) +
                    dj * (omega[ni - 2] - 2.0 * omega[ni - 1] + omega_top);
    t_top = k * (phi[ni - 1] - phi_top) + d * (omega[ni - 1] - omega_top);
  }
  if (c->kw_seg > 0.0) t_top += warping_forces(c, q, qd, phi_top, omega_top, acc, inv_j);
  return t_top;
}

inline void hs_column_finish(const hs_column *c, double phi_top_dd, double *restrict acc) {
  if (c->model == HS_COLUMN_MODAL) hs_column_modal_finish_k(c, phi_top_dd, acc, c->nmodes);
}

double hs_column_potential_energy(const hs_column *c, const double *q, double phi_top) {
  if (c->model == HS_COLUMN_MODAL) {
    double e = c->k_static * phi_top * phi_top;
    for (int i = 0; i < c->nmodes; ++i) e += c->mode_k[i] * q[i] * q[i];
    return 0.5 * e;
  }
  const int n = c->n;
  if (n == 0) return 0.0;
#define PH(i) ((i) <= 0 ? 0.0 : (i) >= n ? phi_top : q[(i) - 1])
  double e = 0.0;
  for (int i = 1; i <= n; ++i) e += (PH(i) - PH(i - 1)) * (PH(i) - PH(i - 1));
  e *= c->k_seg;
  if (c->kw_seg > 0.0) {
    double ew = c->p.warping_restrained ? 0.5 * (2.0 * PH(1)) * (2.0 * PH(1)) : 0.0;
    for (int j = 1; j <= n - 1; ++j) {
      double kap = PH(j - 1) - 2.0 * PH(j) + PH(j + 1);
      ew += kap * kap;
    }
    e += c->kw_seg * ew;
  }
#undef PH
  return 0.5 * e;
}

double hs_column_kinetic_energy(const hs_column *c, const double *qd, double omega_top) {
  if (c->model == HS_COLUMN_RIGID) return 0.0;
  if (c->model == HS_COLUMN_MODAL) {
    /* 1/2 [M_bb w^2 + 2 sum M_bn w eta_n' + sum m_n eta_n'^2] */
    double e = c->j_static * omega_top * omega_top;
    for (int i = 0; i < c->nmodes; ++i)
      e += 2.0 * c->mode_coupling[i] * omega_top * qd[i] + c->mode_mass[i] * qd[i] * qd[i];
    return 0.5 * e;
  }
  double e = c->j_top * omega_top * omega_top;
  for (int i = 0; i < c->ncoord; ++i) e += c->j_node * qd[i] * qd[i];
  return 0.5 * e;
}

double hs_column_twist_at(const hs_column *c, const double *q, double phi_top, double x) {
  const double L = c->p.length;
  if (c->model == HS_COLUMN_RIGID) return 0.0;
  if (c->model == HS_COLUMN_MODAL) {
    double v = hs_column_shape(c, 0, x) * phi_top;
    for (int i = 0; i < c->nmodes; ++i) v += hs_column_shape(c, i + 1, x) * q[i];
    return v;
  }
  const int n = c->n;
  double s = x / L * n;
  int i = (int)floor(s);
  if (i < 0) i = 0;
  if (i > n - 1) i = n - 1;
  double lo = i == 0 ? 0.0 : q[i - 1], hi = i + 1 >= n ? phi_top : q[i];
  return lo + (s - i) * (hi - lo);
}

double hs_column_fastest_rate(const hs_column *c) {
  return c->model == HS_COLUMN_RIGID ? 0.0 : c->fastest_rate;
}

const char *hs_column_describe(const hs_column *c, char *buf, size_t len) {
  if (c->model == HS_COLUMN_SEGMENTS)
    snprintf(buf, len, "plant.column.segments = %d", c->n);
  else if (c->model == HS_COLUMN_MODAL)
    snprintf(buf, len, "plant.column.modes = %d", c->nmodes);
  else
    snprintf(buf, len, "a rigid support");
  return buf;
}
