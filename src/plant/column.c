/* Lumped-segment torsion column. See column.h. */
#include "hscara/column.h"

#include <math.h>

void hs_column_params_default(hs_column_params *p) {
  /* W4x13 wide-flange (CISC tables) in steel: see docs/parameters.md */
  p->segments = 50;
  p->length = 1.0; /* calibrated to paper 000 Figs. 13, 16, 17 (R8.conv, R9.conv) */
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
  p->warping_constant = 3800e-12;
  p->warping_restrained = 0;
  p->damping_time = 2e-4;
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

int hs_column_init(hs_column *c, const hs_column_params *p, hs_error *err) {
  if (p->segments < 0 || p->segments > HS_COLUMN_MAX_SEGMENTS)
    return hs_error_set(err, HS_EINVAL, "column.segments = %d: must be in [0, %d] (0 = rigid)",
                        p->segments, HS_COLUMN_MAX_SEGMENTS);
  c->p = *p;
  c->n = p->segments;
  if (c->n == 0) {
    c->j_t = c->i_p = c->c_w = 0.0;
    c->k_seg = c->c_seg = c->j_node = c->j_top = c->k_static = 0.0;
    c->warping_factor = 1.0;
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
    c->j_t = p->torsion_constant;
    c->i_p = p->polar_moment;
    c->c_w = p->warping_constant;
  } else {
    return hs_error_set(err, HS_EINVAL, "column.section = %d: must be ibeam or direct",
                        (int)p->section);
  }
  c->warping_factor = 1.0;
  if (p->warping_restrained) {
    if (!(c->c_w > 0.0 && p->youngs_modulus > 0.0))
      return hs_error_set(err, HS_EINVAL,
                          "column.warping_restrained needs warping_constant_m6 = %g > 0 and "
                          "youngs_modulus_Pa = %g > 0",
                          c->c_w, p->youngs_modulus);
    double kl = sqrt(p->shear_modulus * c->j_t / (p->youngs_modulus * c->c_w)) * p->length;
    c->warping_factor = 1.0 / (1.0 - tanh(kl) / kl);
  }
  double dl = p->length / c->n;
  c->k_seg = c->warping_factor * p->shear_modulus * c->j_t / dl;
  c->c_seg = p->damping_time * c->k_seg;
  c->j_node = p->density * c->i_p * dl;
  c->j_top = 0.5 * c->j_node;
  c->k_static = c->k_seg / c->n;
  return HS_OK;
}

/* Hot-path functions of hs_plant_deriv are defined inline: see plant.c. */
inline double hs_column_eval(const hs_column *c, const double *restrict phi,
                             const double *restrict omega, double phi_top, double omega_top,
                             double *restrict acc) {
  const int n = c->n;
  if (n == 0) return 0.0;
  const double k = c->k_seg, d = c->c_seg, inv_j = 1.0 / c->j_node;
  if (n == 1) return -k * phi_top - d * omega_top;
  /* node i (1..N-1, array index i-1) feels the springs below and above it:
   *   J acc_i = k (phi_{i-1} - 2 phi_i + phi_{i+1}) + c (w_{i-1} - 2 w_i + w_{i+1})
   * written as a stencil without a loop-carried dependence so that it vectorises; k/J
   * and c/J are formed once, saving a multiply per node */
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
  return k * (phi[ni - 1] - phi_top) + d * (omega[ni - 1] - omega_top);
}

double hs_column_potential_energy(const hs_column *c, const double *phi, double phi_top) {
  double e = 0.0, prev = 0.0;
  for (int i = 0; i < c->n - 1; ++i) {
    double dphi = phi[i] - prev;
    e += dphi * dphi;
    prev = phi[i];
  }
  if (c->n > 0) e += (phi_top - prev) * (phi_top - prev);
  return 0.5 * c->k_seg * e;
}

double hs_column_fastest_rate(const hs_column *c) {
  if (c->n == 0) return 0.0;
  /* interior nodes; the top node carries the arm and is far slower */
  const double w_max = 2.0 * sqrt(c->k_seg / c->j_node);
  /* |lambda| grows with w for every damping ratio, so the top mode is the fastest */
  const double zeta = 0.5 * c->p.damping_time * w_max;
  return zeta <= 1.0 ? w_max : w_max * (zeta + sqrt(zeta * zeta - 1.0));
}
