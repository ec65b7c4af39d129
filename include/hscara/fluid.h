/* hscara fluid: hydraulic oil properties, effective bulk modulus with entrained air,
 * and the regularised orifice law shared by valve lands and leakage paths.
 *
 * Pressures are ABSOLUTE (Pa) here. */
#ifndef HSCARA_FLUID_H
#define HSCARA_FLUID_H

#include "hscara/common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct hs_fluid_params {
  double density;          /* kg/m^3, oil at working temperature (870 for ISO VG 32) */
  double viscosity;        /* m^2/s, kinematic (32e-6 for ISO VG 32 at 40 C) */
  double bulk_modulus;     /* Pa, liquid plus the compliance of housing and passages,
                              air-free (1.0e9 typical effective value) */
  double air_fraction;     /* -, entrained (undissolved) air volume fraction at
                              air_ref_pressure; 0: none (the air released below 1 atm
                              remains, hs_fluid_bulk_modulus) */
  double air_ref_pressure; /* Pa absolute, where air_fraction is given (1 atm) */
  double polytropic_index; /* -, gas law exponent of the air: 1 isothermal, 1.4 adiabatic */
  double discharge_coeff;  /* -, Cd of sharp-edged spool ports (0.61) */
} hs_fluid_params;

/* Derived, immutable. */
typedef struct hs_fluid {
  hs_fluid_params p;
  double air_ratio_ref;    /* -, V_air/V_liquid at air_ref_pressure */
  double inv_n;            /* -, 1/polytropic_index */
  double beta_over_n;      /* Pa, bulk_modulus / polytropic_index */
  double sqrt_2_over_rho;  /* m^1.5/kg^0.5, sqrt(2/rho) of the orifice law */
  double r0p0;             /* Pa, air_ratio_ref air_ref_pressure (isothermal air's term) */
  double r0p0_beta;        /* Pa^2, r0p0 bulk_modulus (the isothermal denominator's term) */
} hs_fluid;

void hs_fluid_params_default(hs_fluid_params *p);
int hs_fluid_init(hs_fluid *f, const hs_fluid_params *p, hs_error *err);

/* Free gas that comes out of solution below the saturation pressure HS_P_ATM (gaseous
 * cavitation), per volume of liquid, as p -> 0 and referred to HS_P_ATM: about 1 % of
 * the roughly 10 % of air by volume that mineral oil holds dissolved at 1 atm (Merritt
 * 1967, ch. 2), the share that comes out in a cavitation event of milliseconds when the
 * release takes of the order of a second. See hs_fluid_bulk_modulus. */
#define HS_FLUID_AIR_RELEASE 1e-3

/* Effective bulk modulus (Pa) at absolute pressure p (Pa), liquid in series with
 * entrained air that follows p V^n = const:
 *     R(p)   = R0 (p0/p)^(1/n)                      (air-to-liquid volume ratio)
 *     beta_e = beta_l (1 + R) / (1 + R beta_l / (n p))
 * and, below ps = HS_P_ATM, the air released from solution (isothermal, x =
 * HS_FLUID_AIR_RELEASE; onset smooth so that beta_e and its slope are continuous at ps):
 *     G(p)   = x (ps - p)^3 / (ps^2 p)
 *     beta_e = (1 + R + G) / (1/beta_l + R/(n p) - dG/dp)
 * As p -> 0, beta_e -> p (n p without the release): a chamber's pressure decays
 * exponentially towards 0 Pa abs and never crosses it, with air_fraction = 0 too
 * (Merritt 1967 sec. 2.3 and Manring, Hydraulic Control Systems, ch. 2). Above ps
 * (every built-in scenario's chambers) the released gas is 0. The pressure is evaluated
 * through a smooth positive floor so trial states of an ODE solver at p <= 0 stay
 * defined. */
double hs_fluid_bulk_modulus(const hs_fluid *f, double p);

/* Two-regime orifice law (after Ellman & Piche, ASME J. Dyn. Syst. Meas. Control
 * 121(4):721-724, 1999): turbulent square-root law above the transition pressure p_tr,
 * an odd cubic below it chosen so that flow and slope are continuous at |dp| = p_tr:
 *     |dp| >= p_tr:  q = k sign(dp) sqrt(|dp|)
 *     |dp| <  p_tr:  q = k sqrt(p_tr) (5 s - s^3) / 4,   s = dp / p_tr
 * k in m^3/(s Pa^0.5), dp in Pa, returns m^3/s. Monotone, odd, Lipschitz. */
double hs_orifice_flow(double k, double dp, double p_tr);

/* Derivative of hs_orifice_flow with respect to dp, m^3/(s Pa). */
double hs_orifice_slope(double k, double dp, double p_tr);

#ifdef __cplusplus
}
#endif
#endif
