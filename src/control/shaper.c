/* Input shapers (ZV, ZVD, EI) and the column's first torsional mode from the model.
 * See shaper.h. */
#include "hscara/shaper.h"

#include <math.h>
#include <string.h>

#include "hscara/plant.h"

double hs_shaper_residual(const hs_shaper *s, double omega, double zeta) {
  const double wd = omega * sqrt(1.0 - zeta * zeta);
  double c = 0.0, sn = 0.0;
  for (int i = 0; i < s->n; ++i) {
    double e = s->amp[i] * exp(zeta * omega * s->time[i]);
    c += e * cos(wd * s->time[i]);
    sn += e * sin(wd * s->time[i]);
  }
  return exp(-zeta * omega * s->time[s->n - 1]) * sqrt(c * c + sn * sn);
}

double hs_shaper_duration(const hs_shaper *s) { return s->n > 0 ? s->time[s->n - 1] : 0.0; }

/* EI with impulses at (0, T_d/2, T_d): A_1 and A_3 (A_2 = 1 - A_1 - A_3) by Newton's method
 * on F = (V(w_m) - V_tol, w dV/dw(w_m)), derivatives by central differences. Undamped, the
 * classical closed form solves F = 0 exactly; it is the starting point, weighted by the
 * damping's decay as ZVD's impulses are. */
static void ei_conditions(hs_shaper *s, double a1, double a3, double vtol, double F[2]) {
  s->amp[0] = a1;
  s->amp[1] = 1.0 - a1 - a3;
  s->amp[2] = a3;
  const double w = s->omega, z = s->zeta, hw = 1e-5 * w;
  F[0] = hs_shaper_residual(s, w, z) - vtol;
  F[1] = (hs_shaper_residual(s, w + hw, z) - hs_shaper_residual(s, w - hw, z)) * w / (2.0 * hw);
}

static int design_ei(hs_shaper *s, double vtol) {
  const double zeta = s->zeta;
  const double K = exp(-zeta * HS_PI / sqrt(1.0 - zeta * zeta));
  double a1 = (1.0 + vtol) / 4.0, a2 = (1.0 - vtol) / 2.0 * K, a3 = (1.0 + vtol) / 4.0 * K * K;
  const double sum = a1 + a2 + a3;
  a1 /= sum;
  a3 /= sum;
  const double da = 1e-7;
  for (int it = 0; it < 50; ++it) {
    double F[2], F1[2], F3[2];
    ei_conditions(s, a1, a3, vtol, F);
    if (fabs(F[0]) < 1e-13 && fabs(F[1]) < 1e-10) break;
    ei_conditions(s, a1 + da, a3, vtol, F1);
    ei_conditions(s, a1, a3 + da, vtol, F3);
    const double j00 = (F1[0] - F[0]) / da, j01 = (F3[0] - F[0]) / da;
    const double j10 = (F1[1] - F[1]) / da, j11 = (F3[1] - F[1]) / da;
    const double det = j00 * j11 - j01 * j10;
    if (!(fabs(det) > 0.0)) return HS_EINVAL;
    a1 -= (j11 * F[0] - j01 * F[1]) / det;
    a3 -= (-j10 * F[0] + j00 * F[1]) / det;
  }
  s->amp[0] = a1;
  s->amp[1] = 1.0 - a1 - a3;
  s->amp[2] = a3;
  return s->amp[0] > 0.0 && s->amp[1] > 0.0 && s->amp[2] > 0.0 ? HS_OK : HS_EINVAL;
}

int hs_shaper_design(hs_shaper_kind kind, double omega, double zeta, double vtol,
                     hs_shaper *out, hs_error *err) {
  memset(out, 0, sizeof *out);
  out->kind = kind;
  out->omega = omega;
  out->zeta = zeta;
  out->vtol = vtol;
  out->n = 1;
  out->amp[0] = 1.0;
  if (kind == HS_SHAPER_NONE) return HS_OK;
  if (kind != HS_SHAPER_ZV && kind != HS_SHAPER_ZVD && kind != HS_SHAPER_EI)
    return hs_error_set(err, HS_EINVAL, "traj.shaper.kind = %d: must be none, zv, zvd or ei",
                        (int)kind);
  if (!(isfinite(omega) && omega > 0.0))
    return hs_error_set(err, HS_EINVAL, "traj.shaper.frequency_Hz = %g Hz: must be > 0",
                        omega / (2.0 * HS_PI));
  if (!(isfinite(zeta) && zeta >= 0.0 && zeta < 0.5))
    return hs_error_set(err, HS_EINVAL, "traj.shaper.damping = %g: must be in [0, 0.5)", zeta);
  const double sq = sqrt(1.0 - zeta * zeta);
  const double K = exp(-zeta * HS_PI / sq), Td = 2.0 * HS_PI / (omega * sq);
  if (kind == HS_SHAPER_ZV) {
    out->n = 2;
    out->amp[0] = 1.0 / (1.0 + K);
    out->amp[1] = K / (1.0 + K);
    out->time[1] = 0.5 * Td;
    return HS_OK;
  }
  out->n = 3;
  out->time[1] = 0.5 * Td;
  out->time[2] = Td;
  if (kind == HS_SHAPER_ZVD) {
    double d = (1.0 + K) * (1.0 + K);
    out->amp[0] = 1.0 / d;
    out->amp[1] = 2.0 * K / d;
    out->amp[2] = K * K / d;
    return HS_OK;
  }
  if (!(isfinite(vtol) && vtol > 0.0 && vtol < 0.5))
    return hs_error_set(err, HS_EINVAL, "traj.shaper.ei_vtol = %g: must be in (0, 0.5)", vtol);
  if (design_ei(out, vtol) != HS_OK)
    return hs_error_set(err, HS_EINVAL, "traj.shaper: no EI shaper with positive impulses for "
                        "damping %g and V_tol %g", zeta, vtol);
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

const char *hs_shaper_kind_name(hs_shaper_kind k) {
  switch (k) {
  case HS_SHAPER_NONE: return "none";
  case HS_SHAPER_ZV: return "zv";
  case HS_SHAPER_ZVD: return "zvd";
  case HS_SHAPER_EI: return "ei";
  default: return "?";
  }
}

int hs_shaper_kind_parse(const char *s, hs_shaper_kind *out) {
  static const hs_shaper_kind all[4] = {HS_SHAPER_NONE, HS_SHAPER_ZV, HS_SHAPER_ZVD,
                                        HS_SHAPER_EI};
  if (!s) return HS_EINVAL;
  for (int i = 0; i < 4; ++i)
    if (strcmp(s, hs_shaper_kind_name(all[i])) == 0) {
      *out = all[i];
      return HS_OK;
    }
  return HS_EINVAL;
}
