/* Oil properties, entrained-air bulk modulus and the two-regime orifice law. */
#include "hscara/fluid.h"

#include <math.h>

#include "plant_hot.h"

void hs_fluid_params_default(hs_fluid_params *p) {
  p->density = 870.0;
  p->viscosity = 32e-6;
  p->bulk_modulus = 1.0e9;
  p->air_fraction = 0.005;
  p->air_ref_pressure = HS_P_ATM;
  p->polytropic_index = 1.0; /* isothermal air, as Simscape's isothermal-liquid domain */
  p->discharge_coeff = 0.61;
}

int hs_fluid_init(hs_fluid *f, const hs_fluid_params *p, hs_error *err) {
  if (!(p->density > 0.0))
    return hs_error_set(err, HS_EINVAL, "fluid.density_kg_m3 = %g: must be > 0", p->density);
  if (!(p->viscosity > 0.0))
    return hs_error_set(err, HS_EINVAL, "fluid.viscosity_m2_s = %g: must be > 0", p->viscosity);
  if (!(p->bulk_modulus > 0.0))
    return hs_error_set(err, HS_EINVAL, "fluid.bulk_modulus_Pa = %g: must be > 0",
                        p->bulk_modulus);
  if (!(p->air_fraction >= 0.0 && p->air_fraction < 0.5))
    return hs_error_set(err, HS_EINVAL, "fluid.air_fraction = %g: must be in [0, 0.5)",
                        p->air_fraction);
  if (!(p->air_ref_pressure > 0.0))
    return hs_error_set(err, HS_EINVAL, "fluid.air_ref_pressure_Pa = %g: must be > 0 (absolute)",
                        p->air_ref_pressure);
  if (!(p->polytropic_index >= 1.0 && p->polytropic_index <= 1.4))
    return hs_error_set(err, HS_EINVAL, "fluid.polytropic_index = %g: must be in [1, 1.4]",
                        p->polytropic_index);
  if (!(p->discharge_coeff > 0.0 && p->discharge_coeff <= 1.0))
    return hs_error_set(err, HS_EINVAL, "fluid.discharge_coeff = %g: must be in (0, 1]",
                        p->discharge_coeff);
  f->p = *p;
  f->air_ratio_ref = p->air_fraction / (1.0 - p->air_fraction);
  f->inv_n = 1.0 / p->polytropic_index;
  f->beta_over_n = p->bulk_modulus / p->polytropic_index;
  f->sqrt_2_over_rho = sqrt(2.0 / p->density);
  f->r0p0 = f->air_ratio_ref * p->air_ref_pressure;
  f->r0p0_beta = f->r0p0 * p->bulk_modulus;
  return HS_OK;
}

/* C1 positive floor: p itself above eps, eps^2/(2 eps - p) below, which tends to 0+ as
 * p -> -inf. eps = 1 Pa: far below any pressure that matters, so the floor only keeps
 * trial states of a solver at p <= 0 defined. */
static double positive_floor(double p) {
  const double eps = 1.0; /* Pa */
  return p >= eps ? p : eps * eps / (2.0 * eps - p);
}

/* Below the saturation pressure (HS_P_ATM) the gas that comes out of solution joins the
 * entrained air (fluid.h):
 *   G(p)   = x (ps - p)^3 / (ps^2 p)                       (released gas / liquid volume)
 *   beta_e = (1 + R + G) / (1/beta + R/(n p) - G'(p))
 * multiplied through by p^2 so that every term stays finite as p -> 0, where beta_e -> p
 * (the released gas is isothermal) whatever the entrained air: 0 Pa absolute is a
 * barrier with air_fraction = 0 too. G and G' vanish at ps with their first derivatives,
 * so beta_e and its slope are continuous there. */
double hs_fluid_cavitating_bulk_modulus(const hs_fluid *f, double p) {
  const double pe = positive_floor(p), b = f->p.bulk_modulus;
  const double ps = HS_P_ATM, x = HS_FLUID_AIR_RELEASE, d = ps - pe;
  const double pg = x * d * d * d / (ps * ps);             /* p G(p) */
  const double sg = x * d * d * (ps + 2.0 * pe) / (ps * ps); /* -p^2 G'(p) */
  double pr = 0.0;                                          /* p R(p), entrained air */
  if (f->air_ratio_ref > 0.0)
    pr = f->inv_n == 1.0 ? f->r0p0
                         : f->air_ratio_ref * pow(f->p.air_ref_pressure / pe, f->inv_n) * pe;
  return b * pe * (pe + pr + pg) / (pe * pe + b * pr * f->inv_n + b * sg);
}

/* Hot-path functions of hs_plant_deriv are defined inline: see plant.c. */
inline double hs_fluid_bulk_modulus(const hs_fluid *f, double p) {
  return hs_fluid_bulk_modulus_k(f, p, 0);
}

inline double hs_orifice_flow(double k, double dp, double p_tr) {
  double a = fabs(dp);
  if (a >= p_tr) return dp > 0.0 ? k * sqrt(a) : -k * sqrt(a);
  double s = dp / p_tr;
  return k * sqrt(p_tr) * 0.25 * s * (5.0 - s * s);
}

double hs_orifice_slope(double k, double dp, double p_tr) {
  double a = fabs(dp);
  if (a >= p_tr) return 0.5 * k / sqrt(a);
  double s = dp / p_tr;
  return k / sqrt(p_tr) * 0.25 * (5.0 - 3.0 * s * s);
}
