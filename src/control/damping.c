/* The linear model of joint 1 on the column, its twist mode, and the LQR gain of active
 * twist damping. See damping.h. Small dense matrices only (n <= 16), no allocation. */
#include "hscara/damping.h"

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

int hs_eig_near(const double *A, int n, double complex sigma, double complex *lambda) {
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

int hs_eig_all(const double *A, int n, double complex *lambda) {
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
    if (hs_eig_near(A, n, seed, &lambda[i]) != HS_OK) lambda[i] = seed;
  }
  return HS_OK;
}

int hs_j1_twist_mode(const hs_j1_model *lm, double *omega, double *zeta) {
  /* the locked-joint estimate sqrt(k / J_total) as the shift */
  const double w0 = sqrt(lm->k / (lm->jc + lm->ja));
  double complex lam;
  if (hs_eig_near(&lm->A[0][0], N, I * w0, &lam) != HS_OK) return HS_EINVAL;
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

int hs_damping_design(const hs_j1_model *lm, const hs_damping_params *p, double K[N],
                      double complex poles[N], hs_error *err) {
  if (!(isfinite(p->ee_tol) && p->ee_tol > 0.0))
    return hs_error_set(err, HS_EINVAL, "control.damping.ee_tol_m = %g m: must be > 0", p->ee_tol);
  if (!(isfinite(p->ee_rate_tol) && p->ee_rate_tol > 0.0))
    return hs_error_set(err, HS_EINVAL, "control.damping.ee_rate_tol_m_s = %g m/s: must be > 0",
                        p->ee_rate_tol);
  if (!(isfinite(p->command_max) && p->command_max >= 0.0))
    return hs_error_set(err, HS_EINVAL, "control.damping.command_max = %g: must be >= 0 "
                        "(0 = half the rated command)", p->command_max);
  const double umax = p->command_max > 0.0 ? p->command_max : 0.5 * lm->u_rated;
  /* state scaling to comparable magnitudes: angles in mrad-ish units do not matter, the
   * pressure (Pa) does: z_s = S z with the load pressure in MPa */
  double S[N];
  for (int i = 0; i < N; ++i) S[i] = 1.0;
  S[HS_J1_PL] = 1e-6;
  double As[N * N], Bs[N];
  for (int i = 0; i < N; ++i) {
    Bs[i] = S[i] * lm->B[i];
    for (int j = 0; j < N; ++j) As[i * N + j] = S[i] * lm->A[i][j] / S[j];
  }
  /* zero-order hold at hd: exp([[A, B], [0, 0]] hd) = [[Ad, Bd], [0, 1]] */
  const double hd = 1e-4;
  const int n1 = N + 1;
  double aug[NMAX * NMAX] = {0}, eaug[NMAX * NMAX];
  for (int i = 0; i < N; ++i) {
    for (int j = 0; j < N; ++j) aug[i * n1 + j] = As[i * N + j] * hd;
    aug[i * n1 + N] = Bs[i] * hd;
  }
  matexp(n1, aug, eaug);
  double Ad[N * N], Bd[N];
  for (int i = 0; i < N; ++i) {
    for (int j = 0; j < N; ++j) Ad[i * N + j] = eaug[i * n1 + j];
    Bd[i] = eaug[i * n1 + N];
  }
  /* cost: (e/emax)^2 + (e'/vmax)^2, e = r (phi + theta1); (u/umax)^2; times hd */
  double c1[N] = {0}, c2[N] = {0};
  c1[HS_J1_PHI] = c1[HS_J1_THETA] = lm->r_ee / p->ee_tol;
  c2[HS_J1_DPHI] = c2[HS_J1_DTHETA] = lm->r_ee / p->ee_rate_tol;
  double Q[N * N], G[N * N];
  const double R = hd / (umax * umax);
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) {
      Q[i * N + j] = hd * (c1[i] * c1[j] + c2[i] * c2[j]) / (S[i] * S[j]);
      G[i * N + j] = Bd[i] * Bd[j] / R;
    }
  /* structure-preserving doubling: A_{k+1} = A W^-1 A, G_{k+1} = G + A W^-1 G A^T,
   * H_{k+1} = H + A^T H W^-1 A, W = I + G H; H -> the Riccati solution P */
  double Ak[N * N], Hk[N * N];
  memcpy(Ak, Ad, sizeof Ak);
  memcpy(Hk, Q, sizeof Hk);
  int converged = 0;
  for (int it = 0; it < 60 && !converged; ++it) {
    double W[N * N], WiA[N * N], WiG[N * N], T1[N * N], At[N * N];
    matmul(N, G, Hk, W);
    for (int i = 0; i < N; ++i) W[i * N + i] += 1.0;
    if (matdiv(N, W, Ak, WiA) || matdiv(N, W, G, WiG))
      return hs_error_set(err, HS_EINVAL, "control.damping: the Riccati iteration is singular");
    for (int i = 0; i < N; ++i)
      for (int j = 0; j < N; ++j) At[i * N + j] = Ak[j * N + i];
    double Hn[N * N], Gn[N * N], An[N * N];
    matmul(N, At, Hk, T1);
    matmul(N, T1, WiA, T1);
    for (int i = 0; i < N * N; ++i) Hn[i] = Hk[i] + T1[i];
    matmul(N, Ak, WiG, T1);
    matmul(N, T1, At, T1);
    for (int i = 0; i < N * N; ++i) Gn[i] = G[i] + T1[i];
    matmul(N, Ak, WiA, An);
    double dh = 0.0, hn = 0.0;
    for (int i = 0; i < N * N; ++i) {
      dh = fmax(dh, fabs(Hn[i] - Hk[i]));
      hn = fmax(hn, fabs(Hn[i]));
    }
    memcpy(Hk, Hn, sizeof Hk);
    memcpy(G, Gn, sizeof G);
    memcpy(Ak, An, sizeof Ak);
    converged = dh <= 1e-12 * hn;
  }
  if (!converged)
    return hs_error_set(err, HS_EINVAL, "control.damping: the Riccati equation did not converge");
  /* K = (R + Bd' P Bd)^-1 Bd' P Ad, back to SI states */
  double PB[N], den = R;
  for (int i = 0; i < N; ++i) {
    PB[i] = 0.0;
    for (int j = 0; j < N; ++j) PB[i] += Hk[i * N + j] * Bd[j];
    den += Bd[i] * PB[i];
  }
  for (int j = 0; j < N; ++j) {
    double s = 0.0;
    for (int i = 0; i < N; ++i) s += PB[i] * Ad[i * N + j];
    K[j] = s / den * S[j];
  }
  if (poles) {
    double Acl[N * N];
    for (int i = 0; i < N; ++i)
      for (int j = 0; j < N; ++j) Acl[i * N + j] = lm->A[i][j] - lm->B[i] * K[j];
    if (hs_eig_all(Acl, N, poles) != HS_OK)
      return hs_error_set(err, HS_EINVAL, "control.damping: closed-loop eigenvalues failed");
  }
  return HS_OK;
}
