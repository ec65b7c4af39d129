/* The linear model of joint 1 on the column, its twist mode, and the LQR gain of active
 * twist damping. See damping.h. Small dense matrices only (n <= 16), no allocation. */
#include "hscara/damping.h"
#include "hscara/analysis.h"

#include <complex.h>
#include <math.h>
#include <string.h>

#include "hscara/plant.h"

#define N HS_J1_NSTATE
#define NMAX 16

void hs_damping_params_default(hs_damping_params *p) {
  p->enabled = 0;
  p->ee_tol = 3e-3;
  p->ee_rate_tol = 0.15;
  p->command_max = 0.0;
  p->recovery = 100.0;
  p->tol_period = 1e-3;
  p->bias_torque = 0.0;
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
void hs_matexp(int n, const double *a, double *e) {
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
  hs_matexp(na, aug, e);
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

#define DESIGN_DT 1e-4 /* s, the sample whose measurement noise the sensors' figures are */

/* ---------------------------------------------------------------- the sampled LQG */

/* See damping.h (hs_lqg_design). Scaled states as above (p_L in MPa); the indices of z:
 * the six plant states of hs_j1_model (HS_J1_PHI .. HS_J1_SPOOL), then HS_LQG_DV (the
 * sampled PD's derivative term of the last sample), HS_LQG_TP (theta1 at the last
 * sample), then the nd queued commands (newest first). */
int hs_lqg_design(const hs_j1_model *lm, const hs_j1_pd *pd, const hs_damping_params *p,
                  double h, int nd, hs_lqg *g, hs_error *err) {
  memset(g, 0, sizeof *g);
  if (!(isfinite(p->ee_tol) && p->ee_tol > 0.0))
    return hs_error_set(err, HS_EINVAL, "control.damping.ee_tol_m = %g m: must be > 0", p->ee_tol);
  if (!(isfinite(p->ee_rate_tol) && p->ee_rate_tol > 0.0))
    return hs_error_set(err, HS_EINVAL, "control.damping.ee_rate_tol_m_s = %g m/s: must be > 0",
                        p->ee_rate_tol);
  if (!(isfinite(p->command_max) && p->command_max >= 0.0))
    return hs_error_set(err, HS_EINVAL, "control.damping.command_max = %g: must be >= 0 "
                        "(0 = half the rated command)", p->command_max);
  if (!(isfinite(p->recovery) && p->recovery >= 0.0))
    return hs_error_set(err, HS_EINVAL, "control.damping.recovery_gain = %g: must be >= 0 "
                        "(0 = no loop-transfer recovery)", p->recovery);
  if (!(isfinite(h) && h > 0.0))
    return hs_error_set(err, HS_EINVAL, "control.damping: sample period %g s", h);
  /* a delay longer than the model's queue holds (8 samples, e.g. 1 ms at 10 us) is left
   * out of the design, as before the design held it; its margins: linearize */
  if (!(isfinite(p->bias_torque) && p->bias_torque >= 0.0))
    return hs_error_set(err, HS_EINVAL, "control.damping.bias_torque_N_m = %g N m: must be >= 0 "
                        "(0 = no torque-bias state)", p->bias_torque);
  const int bias = p->bias_torque > 0.0;
  if (nd < 0 || HS_LQG_NBASE + nd + bias > HS_LQG_NMAX) nd = 0;
  const int n = HS_LQG_NBASE + nd, np = HS_LQG_NPLANT;
  const int nf = n + bias; /* the filter's states: the regulator's and the bias */
  const int q1 = HS_LQG_NBASE, qn = HS_LQG_NBASE + nd - 1;
  g->n = n;
  g->nd = nd;
  g->h = h;
  if (!(isfinite(p->tol_period) && p->tol_period >= 0.0))
    return hs_error_set(err, HS_EINVAL, "control.damping.tol_period_s = %g s: must be >= 0 "
                        "(0 = the tolerances at every period)", p->tol_period);
  const double umax = p->command_max > 0.0 ? p->command_max : 0.5 * lm->u_rated;
  /* the per-period rule: above tol_period the tolerances grow with the period, the
   * regulator's bandwidth falling with the phase the hold and the sampling take */
  const double lag = (1.0 + nd) * h; /* the hold's period and the delay */
  const double stretch = p->tol_period > 0.0 && lag > p->tol_period ? lag / p->tol_period : 1.0;
  const double ee_tol = p->ee_tol * stretch, ee_rate_tol = p->ee_rate_tol * stretch;
  double S7[N], As7[N * N], Bs7[N];
  scaled(lm, S7, As7, Bs7);
  double S[HS_LQG_NMAX];
  for (int i = 0; i < n; ++i) S[i] = i < np ? S7[i] : 1.0;
  if (bias) S[n] = S7[HS_J1_PL]; /* the bias is a load pressure (MPa scaled) */
  /* the plant without the PD (its proportional path into the spool, its derivative
   * state), held over h */
  double A6[HS_LQG_NPLANT * HS_LQG_NPLANT], B6[HS_LQG_NPLANT], Ad6[HS_LQG_NPLANT * HS_LQG_NPLANT],
      Bd6[HS_LQG_NPLANT];
  for (int i = 0; i < np; ++i) {
    B6[i] = Bs7[i];
    for (int j = 0; j < np; ++j) A6[i * np + j] = As7[i * N + j];
  }
  A6[HS_J1_SPOOL * np + HS_J1_THETA] = 0.0;
  zoh(np, 1, A6, B6, h, Ad6, Bd6);
  /* the PD as pid.c samples it: d_k = ad d_{k-1} + bd (e_k - e_{k-1}), u = kp e_k + d_k */
  const double ad = pd->td > 0.0 ? pd->tf / (pd->tf + h) : 0.0;
  const double bd = pd->td > 0.0 ? pd->kp * pd->td / (pd->tf + h) : 0.0;
  double kpd[HS_LQG_NMAX] = {0};
  kpd[HS_J1_THETA] = -(pd->kp + bd);
  kpd[HS_LQG_DV] = ad;
  kpd[HS_LQG_TP] = bd;
  double Az[HS_LQG_NMAX * HS_LQG_NMAX] = {0}, Bu[HS_LQG_NMAX] = {0};
  for (int i = 0; i < np; ++i) {
    for (int j = 0; j < np; ++j) Az[i * n + j] = Ad6[i * np + j];
    if (nd > 0) Az[i * n + qn] = Bd6[i];
    else Bu[i] = Bd6[i];
  }
  Az[HS_LQG_DV * n + HS_J1_THETA] = -bd;
  Az[HS_LQG_DV * n + HS_LQG_DV] = ad;
  Az[HS_LQG_DV * n + HS_LQG_TP] = bd;
  Az[HS_LQG_TP * n + HS_J1_THETA] = 1.0;
  for (int i = q1 + 1; i <= qn; ++i) Az[i * n + i - 1] = 1.0;
  if (nd > 0) Bu[q1] = 1.0;
  double F[HS_LQG_NMAX * HS_LQG_NMAX];
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) F[i * n + j] = Az[i * n + j] + Bu[i] * kpd[j];
  /* the regulator: the cost of hs_damping_design summed over the samples */
  double c1[HS_LQG_NMAX] = {0}, c2[HS_LQG_NMAX] = {0};
  c1[HS_J1_PHI] = c1[HS_J1_THETA] = lm->r_ee / ee_tol;
  c2[HS_J1_DPHI] = c2[HS_J1_DTHETA] = lm->r_ee / ee_rate_tol;
  g->ee_tol = ee_tol;
  g->ee_rate_tol = ee_rate_tol;
  double Q[HS_LQG_NMAX * HS_LQG_NMAX], G[HS_LQG_NMAX * HS_LQG_NMAX], P[HS_LQG_NMAX * HS_LQG_NMAX];
  const double R = h / (umax * umax);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      Q[i * n + j] = h * (c1[i] * c1[j] + c2[i] * c2[j]) / (S[i] * S[j]);
      G[i * n + j] = Bu[i] * Bu[j] / R;
    }
  if (dare(n, F, G, Q, P))
    return hs_error_set(err, HS_EINVAL, "control.damping: the Riccati equation did not "
                        "converge at control.sample_period_s = %g s", h);
  double K[HS_LQG_NMAX];
  {
    double PB[HS_LQG_NMAX], den = R;
    for (int i = 0; i < n; ++i) {
      PB[i] = 0.0;
      for (int j = 0; j < n; ++j) PB[i] += P[i * n + j] * Bu[j];
      den += Bu[i] * PB[i];
    }
    for (int j = 0; j < n; ++j) {
      double s = 0.0;
      for (int i = 0; i < n; ++i) s += PB[i] * F[i * n + j];
      K[j] = s / den;
    }
  }
  /* the filter: process noise a torque on each body and a flow into the load (as
   * hs_damping_observer), and for loop-transfer recovery a fictitious noise at the
   * command's input (Doyle & Stein, IEEE TAC 26, 1981); measurement noise of the
   * sensors, its density that of a sample of 0.1 ms whatever h, so that the filter's
   * bandwidth does not depend on the period */
  double Gw[HS_LQG_NPLANT * 3] = {0};
  const double m00 = lm->jc + lm->ja, m01 = lm->ja, m11 = lm->ja;
  const double det = m00 * m11 - m01 * m01;
  const double inv[2][2] = {{m11 / det, -m01 / det}, {-m01 / det, m00 / det}};
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 2; ++c) Gw[(r == 0 ? HS_J1_DPHI : HS_J1_DTHETA) * 3 + c] = inv[r][c];
  Gw[HS_J1_PL * 3 + 2] = S[HS_J1_PL] * lm->cp;
  const double w[3] = {HS_OBS_TORQUE_NOISE * HS_OBS_TORQUE_NOISE * HS_OBS_NOISE_TIME,
                       HS_OBS_TORQUE_NOISE * HS_OBS_TORQUE_NOISE * HS_OBS_NOISE_TIME,
                       HS_OBS_FLOW_NOISE * HS_OBS_FLOW_NOISE * HS_OBS_NOISE_TIME};
  const double wu = p->recovery * umax * umax * HS_OBS_NOISE_TIME / h; /* per sample */
  /* the filter's model: the regulator's, and with the bias state b (a load pressure whose
   * torque D_M b acts between the column top and the arm but is not in the measured p_L:
   * joint 1's friction the model lacks) a random walk entering as an input held over h */
  double Ff[HS_LQG_NMAX * HS_LQG_NMAX] = {0}, Ftf[HS_LQG_NMAX * HS_LQG_NMAX];
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) Ff[i * nf + j] = F[i * n + j];
  if (bias) {
    double Bb[HS_LQG_NPLANT] = {0}, Adb[HS_LQG_NPLANT * HS_LQG_NPLANT], Bdb[HS_LQG_NPLANT];
    Bb[HS_J1_DPHI] = -A6[HS_J1_DPHI * np + HS_J1_PL];
    Bb[HS_J1_DTHETA] = -A6[HS_J1_DTHETA * np + HS_J1_PL];
    zoh(np, 1, A6, Bb, h, Adb, Bdb);
    for (int i = 0; i < np; ++i) Ff[i * nf + n] = Bdb[i];
    Ff[n * nf + n] = 1.0;
  }
  for (int i = 0; i < nf; ++i)
    for (int j = 0; j < nf; ++j) Ftf[i * nf + j] = Ff[j * nf + i];
  double Qn[HS_LQG_NMAX * HS_LQG_NMAX], Gy[HS_LQG_NMAX * HS_LQG_NMAX], Pp[HS_LQG_NMAX * HS_LQG_NMAX];
  for (int i = 0; i < nf; ++i)
    for (int j = 0; j < nf; ++j) {
      double q = 0.0;
      if (i < np && j < np)
        for (int k = 0; k < 3; ++k) q += Gw[i * 3 + k] * w[k] * Gw[j * 3 + k];
      Qn[i * nf + j] = q * h + (i < n && j < n ? wu * Bu[i] * Bu[j] : 0.0);
    }
  if (bias) {
    const double sb = S[n] * p->bias_torque / lm->dm; /* scaled pressure */
    Qn[n * nf + n] = sb * sb * h / HS_OBS_BIAS_TIME;
  }
  const double rv[2] = {HS_OBS_ANGLE_NOISE * HS_OBS_ANGLE_NOISE * DESIGN_DT / h,
                        1e-12 * HS_OBS_PRESSURE_NOISE * HS_OBS_PRESSURE_NOISE * DESIGN_DT / h};
  const int iy[2] = {HS_J1_THETA, HS_J1_PL};
  for (int i = 0; i < nf * nf; ++i) Gy[i] = 0.0;
  for (int k = 0; k < 2; ++k) Gy[iy[k] * nf + iy[k]] = 1.0 / rv[k];
  if (dare(nf, Ftf, Gy, Qn, Pp))
    return hs_error_set(err, HS_EINVAL, "control.damping: the filter's Riccati equation did "
                        "not converge at control.sample_period_s = %g s", h);
  /* the current estimator's gain M = P C' (C P C' + R)^-1 (P the prediction's covariance) */
  double S2[4], Si[4];
  for (int a = 0; a < 2; ++a)
    for (int b = 0; b < 2; ++b) S2[a * 2 + b] = Pp[iy[a] * nf + iy[b]] + (a == b ? rv[a] : 0.0);
  const double d2 = S2[0] * S2[3] - S2[1] * S2[2];
  Si[0] = S2[3] / d2;
  Si[1] = -S2[1] / d2;
  Si[2] = -S2[2] / d2;
  Si[3] = S2[0] / d2;
  /* back to SI states */
  const double Sy[2] = {1.0, 1e-6};
  for (int i = 0; i < nf; ++i) {
    g->K[i] = i < n ? K[i] * S[i] : 0.0; /* the bias is not regulated */
    g->G[i] = i < n ? Bu[i] / S[i] : 0.0;
    g->kpd[i] = i < n ? kpd[i] : 0.0; /* the PD's states are unscaled */
    for (int j = 0; j < nf; ++j) g->F[i][j] = Ff[i * nf + j] / S[i] * S[j];
    for (int k = 0; k < 2; ++k)
      g->M[i][k] = (Pp[i * nf + iy[0]] * Si[0 * 2 + k] + Pp[i * nf + iy[1]] * Si[1 * 2 + k]) /
                   S[i] * Sy[k];
  }
  g->n = nf;
  g->bias = bias;
  /* the regulator's and the filter's multipliers: F - G K and (I - M C) F */
  double Acl[HS_LQG_NMAX * HS_LQG_NMAX];
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) Acl[i * n + j] = g->F[i][j] - g->G[i] * g->K[j];
  if (hs_eig_all(Acl, n, g->mu_re, g->mu_im) != HS_OK)
    return hs_error_set(err, HS_EINVAL, "control.damping: closed-loop multipliers failed");
  for (int i = 0; i < nf; ++i)
    for (int j = 0; j < nf; ++j) {
      double s = g->F[i][j];
      for (int k = 0; k < 2; ++k) s -= g->M[i][k] * g->F[iy[k]][j];
      Acl[i * nf + j] = s;
    }
  if (hs_eig_all(Acl, nf, g->nu_re, g->nu_im) != HS_OK)
    return hs_error_set(err, HS_EINVAL, "control.damping: the filter's multipliers failed");
  return HS_OK;
}
