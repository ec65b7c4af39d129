/* Plant analysis: the linear model of joint 1 on the twisting column and its twist mode,
 * the column's first modes with the arm on top, small dense eigenvalue routines. See
 * analysis.h. Below the trajectory planner, the shapers and the controllers, which all
 * use it. */
#include "hscara/analysis.h"

#include <complex.h>
#include <math.h>
#include <string.h>

#include "hscara/plant.h"

#define N HS_J1_NSTATE
#define NMAX 16

int hs_j1_model_build(const hs_model *m, const hs_j1_pd *pd, const double theta[2],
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
  const double tau = hs_valve_lag_time(v);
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
  out->dm = dm;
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
    const double tf = pd->tf;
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


/* ---------------------------------------------------------------- the column's mode */

/* Lowest root of beta L tan(beta L) = rho I_p L / J(w), J(w) = j0 + ja kh / (kh - w^2 ja)
 * (ja = 0: a rigid tip inertia j0). F(beta) = beta L tan(beta L) - mu(w) rises from
 * -mu(0) < 0 at beta = 0 to +inf at the first pole of tan or of J(w), so bisection. */
static double shaft_mode(double c_wave, double L, double jcol, double j0, double ja, double kh) {
  double bmax = 0.5 * HS_PI / L;
  if (ja > 0.0 && kh > 0.0) {
    double bh = sqrt(kh / ja) / c_wave; /* J(w) -> inf at the oil column's own resonance */
    if (bh < bmax) bmax = bh;
  }
  double lo = 0.0, hi = bmax;
  for (int k = 0; k < 200; ++k) {
    double b = 0.5 * (lo + hi), w = b * c_wave;
    double J = j0 + (ja > 0.0 ? ja * kh / (kh - w * w * ja) : 0.0);
    double F = b * L * tan(b * L) - jcol / J;
    if (F > 0.0) hi = b;
    else lo = b;
    if (hi - lo < 1e-15 * hi) break;
  }
  return 0.5 * (lo + hi) * c_wave;
}

/* Column constants for the continuous shaft: wave speed sqrt(G J_t / (rho I_p)) (the
 * warping factor scales the stiffness as in the lumped model), rho I_p L. */
static int column_shaft(const hs_model *m, double *c_wave, double *jcol) {
  const hs_column *c = &m->column;
  if (!m->compliant) return HS_EINVAL;
  const double L = c->p.length;
  const double k = c->k_static * L; /* G J_t times the warping factor */
  const double rho_ip = c->p.density * c->i_p;
  *c_wave = sqrt(k / rho_ip);
  *jcol = rho_ip * L;
  return HS_OK;
}

/* The column's damping ratio at w: Kelvin-Voigt tau_d w / 2, or the modal model's ratio. */
static double column_zeta(const hs_model *m, double w) {
  const hs_column_params *cp = &m->column.p;
  return cp->modal_damping == HS_COLUMN_DAMPING_RATIO ? cp->damping_ratio
                                                      : 0.5 * cp->damping_time * w;
}

int hs_column_arm_mode(const hs_model *m, const double theta[2], double *omega, double *zeta) {
  double cw, jcol;
  if (column_shaft(m, &cw, &jcol) != HS_OK) return HS_EINVAL;
  const hs_arm *arm = &m->arm;
  const double q[3] = {0.0, theta[0], theta[1]}, qd[3] = {0.0, 0.0, 0.0};
  double M[3][3], h[3];
  hs_arm_dynamics(arm, q, qd, M, h);
  /* J_0: what turns with the column top only; J_a: the arm about the column axis with
   * joint 2 held (M[0][0] is everything, body 0 included) */
  const double j0 = arm->m_diag[0];
  const double ja = M[0][0] - j0;
  /* oil column of actuator 1 with the valve closed, at the mean pressure */
  const hs_actuator_params *ap = &m->actuator[0].p;
  const double pm = 0.5 * (m->p_supply + m->p_tank);
  const double beta = hs_fluid_bulk_modulus(&m->fluid, pm);
  const double va = ap->dead_volume + ap->displacement * (theta[0] - ap->angle_min);
  const double vb = ap->dead_volume + ap->displacement * (ap->angle_max - theta[0]);
  const double kh = beta * ap->displacement * ap->displacement * (1.0 / va + 1.0 / vb);
  const double w = shaft_mode(cw, m->column.p.length, jcol, j0, ja, kh);
  if (omega) *omega = w;
  if (zeta) *zeta = column_zeta(m, w);
  return HS_OK;
}

int hs_column_top_mode(const hs_model *m, double *omega, double *zeta) {
  double cw, jcol;
  if (column_shaft(m, &cw, &jcol) != HS_OK) return HS_EINVAL;
  const double j0 = m->arm.m_diag[0];
  /* a top with no inertia at all: the clamped-free shaft's own first mode, pi/2 c / L */
  const double w = j0 > 0.0 ? shaft_mode(cw, m->column.p.length, jcol, j0, 0.0, 0.0)
                            : 0.5 * HS_PI * cw / m->column.p.length;
  if (omega) *omega = w;
  if (zeta) *zeta = column_zeta(m, w);
  return HS_OK;
}

