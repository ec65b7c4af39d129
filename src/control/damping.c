/* The linear model of joint 1 on the column, its twist mode, and the LQR gain of active
 * twist damping. See damping.h. Small dense matrices only (n <= 16), no allocation. */
#include "hscara/damping.h"

#include <complex.h>
#include <math.h>
#include <string.h>

#include "hscara/plant.h"

#define N HS_J1_NSTATE
#define NMAX 16

void hs_damping_params_default(hs_damping_params *p) {
  p->enabled = 0;
  p->ee_tol = 1e-3;
  p->ee_rate_tol = 0.05;
  p->command_max = 0.0;
}

int hs_j1_model_build(const hs_model *m, const hs_pid_params *pd, const double theta[2],
                      hs_j1_model *out, hs_error *err) {
  memset(out, 0, sizeof *out);
  if (!m->compliant)
    return hs_error_set(err, HS_EINVAL, "control.damping: the support is rigid "
                        "(plant.column.segments = 0): there is no twist to damp");
  const hs_column *col = &m->column;
  const hs_arm *arm = &m->arm;
  const hs_valve *v = &m->valve[0];
  const hs_actuator_params *ap = &m->actuator[0].p;
  const double q[3] = {0.0, theta[0], theta[1]}, qd[3] = {0.0, 0.0, 0.0};
  double M[3][3], h[3];
  hs_arm_dynamics(arm, q, qd, M, h);
  const double jcol = col->p.density * col->i_p * col->p.length;
  /* [phi, theta1] block with joint 2 held; a third of the column's inertia (Rayleigh) */
  const double m00 = M[0][0] + jcol / 3.0, m01 = M[0][1], m11 = M[1][1];
  out->k = col->k_static;
  out->c = col->p.damping_time * col->k_static;
  out->jc = m00 - m11;
  out->ja = m11;
  double a0[2], fk[2];
  hs_arm_base_point(arm, 0.0, a0);
  hs_arm_fk(arm, theta[0], theta[1], fk);
  out->r_ee = hypot(a0[0] + fk[0], a0[1] + fk[1]);
  /* valve: one lag, flow gain of a land at null */
  double tau = 0.0;
  if (v->p.coil_mode == HS_COIL_VOLTAGE) tau += v->p.coil_inductance / v->p.coil_resistance;
  else tau += v->p.amp_time_constant;
  tau += v->p.spool_order == HS_SPOOL_FIRST ? v->p.spool_time_constant
                                            : 2.0 * v->p.spool_zeta / v->p.spool_wn;
  out->tau_v = tau;
  out->u_rated = v->rated_command;
  const double kq = v->k_land * sqrt(0.5 * (m->p_supply - m->p_tank));
  const double pm = 0.5 * (m->p_supply + m->p_tank);
  const double beta = hs_fluid_bulk_modulus(&m->fluid, pm);
  const double va = ap->dead_volume + ap->displacement * (theta[0] - ap->angle_min);
  const double vb = ap->dead_volume + ap->displacement * (ap->angle_max - theta[0]);
  const double cp = beta * (1.0 / va + 1.0 / vb); /* Pa per m^3 */
  const double dm = ap->displacement;
  /* inverse of the 2x2 mass block */
  const double det = m00 * m11 - m01 * m01;
  const double i00 = m11 / det, i01 = -m01 / det, i11 = m00 / det;
  double (*A)[N] = out->A;
  /* generalised forces: f_phi = -k phi - c phi', f_theta = D p_L - sigma theta1' */
  A[HS_J1_PHI][HS_J1_DPHI] = 1.0;
  A[HS_J1_THETA][HS_J1_DTHETA] = 1.0;
  const int rows[2] = {HS_J1_DPHI, HS_J1_DTHETA};
  const double inv[2][2] = {{i00, i01}, {i01, i11}};
  for (int r = 0; r < 2; ++r) {
    A[rows[r]][HS_J1_PHI] = inv[r][0] * -out->k;
    A[rows[r]][HS_J1_DPHI] = inv[r][0] * -out->c;
    A[rows[r]][HS_J1_PL] = inv[r][1] * dm;
    A[rows[r]][HS_J1_DTHETA] = inv[r][1] * -ap->viscous;
  }
  out->cp = cp;
  A[HS_J1_PL][HS_J1_SPOOL] = cp * kq;
  A[HS_J1_PL][HS_J1_DTHETA] = -cp * dm;
  A[HS_J1_PL][HS_J1_PL] = -cp * ap->leak_laminar;
  /* PD: u = -Kp theta1 + d; d' = (-d - Kp Td theta1') / Tf */
  const double kp = pd->kp;
  A[HS_J1_SPOOL][HS_J1_SPOOL] = -1.0 / tau;
  A[HS_J1_SPOOL][HS_J1_THETA] = -kp / (out->u_rated * tau);
  A[HS_J1_SPOOL][HS_J1_DTERM] = 1.0 / (out->u_rated * tau);
  out->B[HS_J1_SPOOL] = 1.0 / (out->u_rated * tau);
  if (pd->td > 0.0) {
    const double tf = pd->deriv_filter_time > 0.0 ? pd->deriv_filter_time
                                                  : pd->td / pd->deriv_filter_n;
    A[HS_J1_DTERM][HS_J1_DTERM] = -1.0 / tf;
    A[HS_J1_DTERM][HS_J1_DTHETA] = -kp * pd->td / tf;
  } else {
    A[HS_J1_DTERM][HS_J1_DTERM] = -1.0 / tau; /* unused: d stays 0 */
  }
  return HS_OK;
}

/* ---------------------------------------------------------------- small linear algebra */

/* Solves (A - sigma I) y = b in place of b by complex Gaussian elimination with partial
 * pivoting. Returns 0, or 1 if singular. */
static int csolve(const double *A, int n, double complex sigma, double complex *b) {
  double complex M[NMAX][NMAX];
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) M[i][j] = A[i * n + j] - (i == j ? sigma : 0.0);
  for (int c = 0; c < n; ++c) {
    int p = c;
    for (int r = c + 1; r < n; ++r)
      if (cabs(M[r][c]) > cabs(M[p][c])) p = r;
    if (cabs(M[p][c]) == 0.0) return 1;
    if (p != c) {
      for (int j = 0; j < n; ++j) {
        double complex t = M[c][j];
        M[c][j] = M[p][j];
        M[p][j] = t;
      }
      double complex t = b[c];
      b[c] = b[p];
      b[p] = t;
    }
    for (int r = c + 1; r < n; ++r) {
      double complex f = M[r][c] / M[c][c];
      for (int j = c; j < n; ++j) M[r][j] -= f * M[c][j];
      b[r] -= f * b[c];
    }
  }
  for (int i = n - 1; i >= 0; --i) {
    double complex s = b[i];
    for (int j = i + 1; j < n; ++j) s -= M[i][j] * b[j];
    b[i] = s / M[i][i];
  }
  return 0;
}

static int eig_near(const double *A, int n, double complex sigma, double complex *lambda) {
  if (n < 1 || n > NMAX) return HS_EINVAL;
  double complex x[NMAX], y[NMAX];
  for (int i = 0; i < n; ++i) x[i] = 1.0 + 0.1 * i + 0.05 * I * i;
  double complex mu = sigma;
  for (int it = 0; it < 60; ++it) {
    memcpy(y, x, sizeof(double complex) * (size_t)n);
    /* a shift exactly on an eigenvalue: nudge it */
    if (csolve(A, n, mu, y)) {
      mu += 1e-9 * (1.0 + cabs(mu));
      continue;
    }
    double nrm = 0.0;
    int imax = 0;
    for (int i = 0; i < n; ++i) {
      nrm += creal(y[i] * conj(y[i]));
      if (cabs(y[i]) > cabs(y[imax])) imax = i;
    }
    nrm = sqrt(nrm);
    /* y = (A - mu)^-1 x  =>  lambda ~ mu + x_k / y_k on the dominant component */
    double complex est = mu + x[imax] / y[imax];
    for (int i = 0; i < n; ++i) x[i] = y[i] / nrm;
    double change = cabs(est - mu);
    /* Rayleigh-like refinement after the shift has locked on */
    if (it >= 6) mu = est;
    *lambda = est;
    if (it >= 6 && change <= 1e-13 * (1.0 + cabs(est))) break;
  }
  return isfinite(creal(*lambda)) && isfinite(cimag(*lambda)) ? HS_OK : HS_EINVAL;
}

static int eig_all(const double *A, int n, double complex *lambda) {
  if (n < 1 || n > NMAX) return HS_EINVAL;
  /* characteristic polynomial of A / rho (Faddeev-LeVerrier), rho the row-sum norm, so
   * that its roots lie in the unit disc; Durand-Kerner for the roots; each root then
   * polished as an eigenvalue of A itself by inverse iteration */
  double rho = 0.0;
  for (int i = 0; i < n; ++i) {
    double r = 0.0;
    for (int j = 0; j < n; ++j) r += fabs(A[i * n + j]);
    if (r > rho) rho = r;
  }
  if (!(rho > 0.0)) {
    for (int i = 0; i < n; ++i) lambda[i] = 0.0;
    return HS_OK;
  }
  long double As[NMAX][NMAX], Mk[NMAX][NMAX], T[NMAX][NMAX], c[NMAX + 1];
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      As[i][j] = A[i * n + j] / rho;
      Mk[i][j] = 0.0L;
    }
  c[n] = 1.0L;
  for (int k = 1; k <= n; ++k) {
    /* M_k = A M_{k-1} + c_{n-k+1} I;  c_{n-k} = -tr(A M_k) / k */
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        long double s = 0.0L;
        for (int l = 0; l < n; ++l) s += As[i][l] * Mk[l][j];
        T[i][j] = s + (i == j ? c[n - k + 1] : 0.0L);
      }
    long double tr = 0.0L;
    for (int i = 0; i < n; ++i)
      for (int l = 0; l < n; ++l) tr += As[i][l] * T[l][i];
    c[n - k] = -tr / k;
    memcpy(Mk, T, sizeof Mk);
  }
  long double complex z[NMAX];
  for (int i = 0; i < n; ++i) z[i] = cpowl(0.4L + 0.9L * I, i);
  for (int it = 0; it < 500; ++it) {
    long double delta = 0.0L;
    for (int i = 0; i < n; ++i) {
      long double complex num = c[n];
      for (int k = n - 1; k >= 0; --k) num = num * z[i] + c[k];
      long double complex den = 1.0L;
      for (int j = 0; j < n; ++j)
        if (j != i) den *= z[i] - z[j];
      long double complex step = num / den;
      z[i] -= step;
      if (cabsl(step) > delta) delta = cabsl(step);
    }
    if (delta < 1e-18L) break;
  }
  for (int i = 0; i < n; ++i) {
    double complex seed = (double complex)(z[i] * rho);
    if (eig_near(A, n, seed, &lambda[i]) != HS_OK) lambda[i] = seed;
  }
  return HS_OK;
}

int hs_eig_near(const double *A, int n, double sigma_re, double sigma_im, double *re,
                double *im) {
  double complex lam;
  int rc = eig_near(A, n, sigma_re + I * sigma_im, &lam);
  *re = creal(lam);
  *im = cimag(lam);
  return rc;
}

int hs_eig_all(const double *A, int n, double *re, double *im) {
  double complex lam[NMAX];
  if (n < 1 || n > NMAX) return HS_EINVAL;
  int rc = eig_all(A, n, lam);
  for (int i = 0; i < n; ++i) {
    re[i] = creal(lam[i]);
    im[i] = cimag(lam[i]);
  }
  return rc;
}

int hs_j1_twist_mode(const hs_j1_model *lm, double *omega, double *zeta) {
  /* the locked-joint estimate sqrt(k / J_total) as the shift */
  const double w0 = sqrt(lm->k / (lm->jc + lm->ja));
  double complex lam;
  if (eig_near(&lm->A[0][0], N, I * w0, &lam) != HS_OK) return HS_EINVAL;
  if (omega) *omega = cabs(lam);
  if (zeta) *zeta = -creal(lam) / cabs(lam);
  return HS_OK;
}

static void matmul(int n, const double *a, const double *b, double *c) {
  double t[NMAX * NMAX];
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      double s = 0.0;
      for (int k = 0; k < n; ++k) s += a[i * n + k] * b[k * n + j];
      t[i * n + j] = s;
    }
  memcpy(c, t, sizeof(double) * (size_t)(n * n));
}

/* X = A^-1 B (n x n each) by Gauss-Jordan with partial pivoting; 1 if singular. */
static int matdiv(int n, const double *a, const double *b, double *x) {
  double M[NMAX][NMAX], R[NMAX][NMAX];
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      M[i][j] = a[i * n + j];
      R[i][j] = b[i * n + j];
    }
  for (int c = 0; c < n; ++c) {
    int p = c;
    for (int r = c + 1; r < n; ++r)
      if (fabs(M[r][c]) > fabs(M[p][c])) p = r;
    if (M[p][c] == 0.0) return 1;
    for (int j = 0; j < n; ++j) {
      double t = M[c][j];
      M[c][j] = M[p][j];
      M[p][j] = t;
      t = R[c][j];
      R[c][j] = R[p][j];
      R[p][j] = t;
    }
    double piv = M[c][c];
    for (int j = 0; j < n; ++j) {
      M[c][j] /= piv;
      R[c][j] /= piv;
    }
    for (int r = 0; r < n; ++r)
      if (r != c && M[r][c] != 0.0) {
        double f = M[r][c];
        for (int j = 0; j < n; ++j) {
          M[r][j] -= f * M[c][j];
          R[r][j] -= f * R[c][j];
        }
      }
  }
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) x[i * n + j] = R[i][j];
  return 0;
}

/* exp(A) for an n x n matrix: scaling and squaring with a Taylor series of degree 18. */
static void matexp(int n, const double *a, double *e) {
  double nrm = 0.0;
  for (int i = 0; i < n; ++i) {
    double r = 0.0;
    for (int j = 0; j < n; ++j) r += fabs(a[i * n + j]);
    if (r > nrm) nrm = r;
  }
  int sq = 0;
  while (nrm > 0.25 && sq < 60) {
    nrm *= 0.5;
    ++sq;
  }
  const double scale = ldexp(1.0, -sq);
  double as[NMAX * NMAX], term[NMAX * NMAX];
  for (int i = 0; i < n * n; ++i) as[i] = a[i] * scale;
  for (int i = 0; i < n * n; ++i) e[i] = term[i] = (i % (n + 1) == 0) ? 1.0 : 0.0;
  for (int k = 1; k <= 18; ++k) {
    matmul(n, term, as, term);
    for (int i = 0; i < n * n; ++i) {
      term[i] /= k;
      e[i] += term[i];
    }
  }
  for (int s = 0; s < sq; ++s) matmul(n, e, e, e);
}

/* Discrete algebraic Riccati equation P = A'PA - A'PB (R + B'PB)^-1 B'PA + Q in the form
 * of the structure-preserving doubling algorithm (Chu, Fan & Lin 2005): with G = B R^-1 B',
 *   W = I + G H,  A <- A W^-1 A,  G <- G + A W^-1 G A',  H <- H + A' H W^-1 A,
 * H converging quadratically to P. n x n row-major; 0, or 1 if it fails. */
static int dare(int n, const double *A, const double *G0, const double *Q, double *P) {
  double Ak[NMAX * NMAX], G[NMAX * NMAX], Hk[NMAX * NMAX];
  const size_t sz = sizeof(double) * (size_t)(n * n);
  memcpy(Ak, A, sz);
  memcpy(G, G0, sz);
  memcpy(Hk, Q, sz);
  for (int it = 0; it < 80; ++it) {
    double W[NMAX * NMAX], WiA[NMAX * NMAX], WiG[NMAX * NMAX], T1[NMAX * NMAX], At[NMAX * NMAX];
    matmul(n, G, Hk, W);
    for (int i = 0; i < n; ++i) W[i * n + i] += 1.0;
    if (matdiv(n, W, Ak, WiA) || matdiv(n, W, G, WiG)) return 1;
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) At[i * n + j] = Ak[j * n + i];
    double Hn[NMAX * NMAX];
    matmul(n, At, Hk, T1);
    matmul(n, T1, WiA, T1);
    for (int i = 0; i < n * n; ++i) Hn[i] = Hk[i] + T1[i];
    matmul(n, Ak, WiG, T1);
    matmul(n, T1, At, T1);
    for (int i = 0; i < n * n; ++i) G[i] += T1[i];
    matmul(n, Ak, WiA, Ak);
    double dh = 0.0, hn = 0.0;
    for (int i = 0; i < n * n; ++i) {
      dh = fmax(dh, fabs(Hn[i] - Hk[i]));
      hn = fmax(hn, fabs(Hn[i]));
    }
    memcpy(Hk, Hn, sz);
    if (dh <= 1e-12 * hn) {
      memcpy(P, Hk, sz);
      return 0;
    }
  }
  return 1;
}

/* Zero-order hold of x' = A x + B u (n states, m inputs) over h:
 * exp([[A, B], [0, 0]] h) = [[Ad, Bd], [0, I]]. */
static void zoh(int n, int m, const double *A, const double *B, double h, double *Ad, double *Bd) {
  const int na = n + m;
  double aug[NMAX * NMAX] = {0}, e[NMAX * NMAX];
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) aug[i * na + j] = A[i * n + j] * h;
    for (int j = 0; j < m; ++j) aug[i * na + n + j] = B[i * m + j] * h;
  }
  matexp(na, aug, e);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) Ad[i * n + j] = e[i * na + j];
    for (int j = 0; j < m; ++j) Bd[i * m + j] = e[i * na + n + j];
  }
}

/* The model in scaled states (load pressure in MPa), so that the Riccati iterations see
 * entries of comparable size. */
static void scaled(const hs_j1_model *lm, double S[N], double As[N * N], double Bs[N]) {
  for (int i = 0; i < N; ++i) S[i] = 1.0;
  S[HS_J1_PL] = 1e-6;
  for (int i = 0; i < N; ++i) {
    Bs[i] = S[i] * lm->B[i];
    for (int j = 0; j < N; ++j) As[i * N + j] = S[i] * lm->A[i][j] / S[j];
  }
}

#define DESIGN_DT 1e-4 /* s, discretisation of the designs (far below every time constant) */

int hs_damping_design(const hs_j1_model *lm, const hs_damping_params *p, double K[N],
                      double *poles_re, double *poles_im, hs_error *err) {
  if (!(isfinite(p->ee_tol) && p->ee_tol > 0.0))
    return hs_error_set(err, HS_EINVAL, "control.damping.ee_tol_m = %g m: must be > 0", p->ee_tol);
  if (!(isfinite(p->ee_rate_tol) && p->ee_rate_tol > 0.0))
    return hs_error_set(err, HS_EINVAL, "control.damping.ee_rate_tol_m_s = %g m/s: must be > 0",
                        p->ee_rate_tol);
  if (!(isfinite(p->command_max) && p->command_max >= 0.0))
    return hs_error_set(err, HS_EINVAL, "control.damping.command_max = %g: must be >= 0 "
                        "(0 = half the rated command)", p->command_max);
  const double umax = p->command_max > 0.0 ? p->command_max : 0.5 * lm->u_rated;
  double S[N], As[N * N], Bs[N], Ad[N * N], Bd[N];
  scaled(lm, S, As, Bs);
  const double hd = DESIGN_DT;
  zoh(N, 1, As, Bs, hd, Ad, Bd);
  /* cost: (e/emax)^2 + (e'/vmax)^2, e = r (phi + theta1); (u/umax)^2; times hd */
  double c1[N] = {0}, c2[N] = {0};
  c1[HS_J1_PHI] = c1[HS_J1_THETA] = lm->r_ee / p->ee_tol;
  c2[HS_J1_DPHI] = c2[HS_J1_DTHETA] = lm->r_ee / p->ee_rate_tol;
  double Q[N * N], G[N * N], P[N * N];
  const double R = hd / (umax * umax);
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) {
      Q[i * N + j] = hd * (c1[i] * c1[j] + c2[i] * c2[j]) / (S[i] * S[j]);
      G[i * N + j] = Bd[i] * Bd[j] / R;
    }
  if (dare(N, Ad, G, Q, P))
    return hs_error_set(err, HS_EINVAL, "control.damping: the Riccati equation did not converge");
  /* K = (R + Bd' P Bd)^-1 Bd' P Ad, back to SI states */
  double PB[N], den = R;
  for (int i = 0; i < N; ++i) {
    PB[i] = 0.0;
    for (int j = 0; j < N; ++j) PB[i] += P[i * N + j] * Bd[j];
    den += Bd[i] * PB[i];
  }
  for (int j = 0; j < N; ++j) {
    double s = 0.0;
    for (int i = 0; i < N; ++i) s += PB[i] * Ad[i * N + j];
    K[j] = s / den * S[j];
  }
  if (poles_re && poles_im) {
    double Acl[N * N];
    for (int i = 0; i < N; ++i)
      for (int j = 0; j < N; ++j) Acl[i * N + j] = lm->A[i][j] - lm->B[i] * K[j];
    if (hs_eig_all(Acl, N, poles_re, poles_im) != HS_OK)
      return hs_error_set(err, HS_EINVAL, "control.damping: closed-loop eigenvalues failed");
  }
  return HS_OK;
}

int hs_damping_observer(const hs_j1_model *lm, double h, hs_observer *ob, double *poles_re,
                        double *poles_im, hs_error *err) {
  memset(ob, 0, sizeof *ob);
  if (!(isfinite(h) && h > 0.0))
    return hs_error_set(err, HS_EINVAL, "control.damping: observer period %g s", h);
  double S[N], As[N * N], Bs[N];
  scaled(lm, S, As, Bs);
  /* measured: theta1 (rad) and p_L (MPa in the scaled states) */
  const int ny = 2;
  double C[2 * N] = {0};
  C[0 * N + HS_J1_THETA] = 1.0;
  C[1 * N + HS_J1_PL] = 1.0;
  /* process noise: a torque on each body and a flow into the load (intensities W per
   * second), measurement noise per sample of hd */
  const double hd = DESIGN_DT;
  double Gw[N * 3] = {0};
  const double m00 = lm->jc + lm->ja; /* [phi, theta] block with joint 2 held */
  const double m01 = lm->ja, m11 = lm->ja;
  const double det = m00 * m11 - m01 * m01;
  const double inv[2][2] = {{m11 / det, -m01 / det}, {-m01 / det, m00 / det}};
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 2; ++c) Gw[(r == 0 ? HS_J1_DPHI : HS_J1_DTHETA) * 3 + c] = inv[r][c];
  Gw[HS_J1_PL * 3 + 2] = S[HS_J1_PL] * lm->cp;
  const double w[3] = {HS_OBS_TORQUE_NOISE * HS_OBS_TORQUE_NOISE * HS_OBS_NOISE_TIME,
                       HS_OBS_TORQUE_NOISE * HS_OBS_TORQUE_NOISE * HS_OBS_NOISE_TIME,
                       HS_OBS_FLOW_NOISE * HS_OBS_FLOW_NOISE * HS_OBS_NOISE_TIME};
  double Ad[N * N], Bd[N], At[N * N], Qd[N * N], Gd[N * N], P[N * N];
  zoh(N, 1, As, Bs, hd, Ad, Bd);
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) {
      double q = 0.0;
      for (int k = 0; k < 3; ++k) q += Gw[i * 3 + k] * w[k] * Gw[j * 3 + k];
      Qd[i * N + j] = q * hd;
      At[i * N + j] = Ad[j * N + i];
    }
  const double rv[2] = {HS_OBS_ANGLE_NOISE * HS_OBS_ANGLE_NOISE,
                        1e-12 * HS_OBS_PRESSURE_NOISE * HS_OBS_PRESSURE_NOISE};
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) {
      double g = 0.0;
      for (int k = 0; k < ny; ++k) g += C[k * N + i] * C[k * N + j] / rv[k];
      Gd[i * N + j] = g;
    }
  /* the filter's Riccati equation is the regulator's for the dual system (A', C') */
  if (dare(N, At, Gd, Qd, P))
    return hs_error_set(err, HS_EINVAL, "control.damping: the observer's Riccati equation did "
                        "not converge");
  /* predictor gain L_d = Ad P C' (C P C' + R)^-1, continuous L = L_d / hd */
  double PC[N * 2], S2[4];
  for (int i = 0; i < N; ++i)
    for (int k = 0; k < ny; ++k) {
      double s = 0.0;
      for (int j = 0; j < N; ++j) s += P[i * N + j] * C[k * N + j];
      PC[i * 2 + k] = s;
    }
  for (int a = 0; a < ny; ++a)
    for (int b = 0; b < ny; ++b) {
      double s = a == b ? rv[a] : 0.0;
      for (int i = 0; i < N; ++i) s += C[a * N + i] * PC[i * 2 + b];
      S2[a * 2 + b] = s;
    }
  const double d2 = S2[0] * S2[3] - S2[1] * S2[2];
  const double Si[4] = {S2[3] / d2, -S2[1] / d2, -S2[2] / d2, S2[0] / d2};
  double L[N * 2];
  for (int i = 0; i < N; ++i) {
    double apc[2] = {0.0, 0.0};
    for (int j = 0; j < N; ++j)
      for (int k = 0; k < 2; ++k) apc[k] += Ad[i * N + j] * PC[j * 2 + k];
    for (int k = 0; k < 2; ++k) L[i * 2 + k] = (apc[0] * Si[0 * 2 + k] + apc[1] * Si[1 * 2 + k]) / hd;
  }
  /* x' = (A - L C) x + B u + L y, held over h: x_{k+1} = Phi x_k + Gu u_k + Gy y_k */
  double Ao[N * N], Bo[N * 3];
  for (int i = 0; i < N; ++i) {
    for (int j = 0; j < N; ++j) {
      double lc = L[i * 2 + 0] * C[0 * N + j] + L[i * 2 + 1] * C[1 * N + j];
      Ao[i * N + j] = As[i * N + j] - lc;
    }
    Bo[i * 3 + 0] = Bs[i];
    Bo[i * 3 + 1] = L[i * 2 + 0];
    Bo[i * 3 + 2] = L[i * 2 + 1];
  }
  if (poles_re && poles_im && hs_eig_all(Ao, N, poles_re, poles_im) != HS_OK)
    return hs_error_set(err, HS_EINVAL, "control.damping: observer eigenvalues failed");
  double Phi[N * N], Gm[N * 3];
  zoh(N, 3, Ao, Bo, h, Phi, Gm);
  /* back to SI states: x_SI = x_s / S */
  for (int i = 0; i < N; ++i) {
    for (int j = 0; j < N; ++j) ob->phi[i][j] = Phi[i * N + j] / S[i] * S[j];
    ob->gu[i] = Gm[i * 3 + 0] / S[i];
    ob->gy[i][0] = Gm[i * 3 + 1] / S[i];
    ob->gy[i][1] = Gm[i * 3 + 2] / S[i] * 1e-6; /* input p_L in Pa, scaled to MPa */
  }
  return HS_OK;
}
