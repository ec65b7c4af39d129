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
