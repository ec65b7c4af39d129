/* hscara column: the I-beam support column in torsion, as N lumped segments
 * (paper 000 sec. 2c, Figs. 5-7), clamped at the floor, the arm on its top.
 *
 * Node i = 1..N sits at height i L/N; a torsional spring k = G J_t N / L with a
 * Kelvin-Voigt damper c = tau_d k joins node i-1 to node i (node 0 is the floor).
 * Inertias: rho I_p L/N at interior nodes, half of that at the top node (a lumped-mass
 * discretisation of the continuous shaft whose frequencies converge as 1/N^2), plus
 * whatever sits on the top (the arm, through the chain in arm.h).
 * N = 0 means a rigid support: there is no twist coordinate at all.
 *
 * Stiffness uses the St. Venant torsion constant J_t (open thin-walled section:
 * J_t ~ sum b t^3 / 3), not the polar moment: paper 000's eq. (17) says "polar moment",
 * which for an I-beam overestimates the torsional stiffness by two orders of magnitude
 * (docs/model.md). Warping restraint at the clamped base (option): the static tip
 * rotation of a cantilever under end torque with restrained warping is
 * phi = T/(G J_t) (L - tanh(kL)/k), k = sqrt(G J_t / (E C_w)) (Timoshenko & Gere,
 * Theory of Elastic Stability, ch. 5); the option scales every segment's stiffness by
 * 1/(1 - tanh(kL)/(kL)) so that the column's static stiffness matches it. */
#ifndef HSCARA_COLUMN_H
#define HSCARA_COLUMN_H

#include "hscara/common.h"

#ifdef __cplusplus
extern "C" {
#endif

#define HS_COLUMN_MAX_SEGMENTS 2000

typedef enum hs_section_kind {
  HS_SECTION_IBEAM = 0,   /* from h, b, t_w, t_f (thin-walled formulas) */
  HS_SECTION_DIRECT = 1   /* J_t, I_p, C_w given */
} hs_section_kind;

typedef struct hs_column_params {
  int segments;              /* N; 0 = rigid support */
  double length;             /* m */
  double shear_modulus;      /* Pa, G */
  double youngs_modulus;     /* Pa, E (warping option only) */
  double density;            /* kg/m^3 */
  hs_section_kind section;
  double depth, flange_width, web_thickness, flange_thickness; /* m: h, b, t_w, t_f */
  double torsion_constant;   /* m^4, J_t (direct) */
  double polar_moment;       /* m^4, I_p = I_x + I_y of the area (direct) */
  double warping_constant;   /* m^6, C_w (direct) */
  int warping_restrained;    /* 0: free warping (St. Venant only); 1: restrained at base */
  double damping_time;       /* s, Kelvin-Voigt tau_d: c_segment = tau_d k_segment */
} hs_column_params;

typedef struct hs_column {
  hs_column_params p;
  int n;                     /* segments */
  double j_t, i_p, c_w;      /* m^4, m^4, m^6: the section actually used */
  double k_seg;              /* N m/rad per segment spring */
  double c_seg;              /* N m s/rad per segment damper */
  double j_node;             /* kg m^2, interior node inertia */
  double j_top;              /* kg m^2, top node's own inertia (half segment) */
  double k_static;           /* N m/rad, whole column G J_t/L (times the warping factor) */
  double warping_factor;     /* -, >= 1 */
} hs_column;

void hs_column_params_default(hs_column_params *p);
int hs_column_init(hs_column *c, const hs_column_params *p, hs_error *err);

/* I-beam section properties, thin-walled (no fillets): J_t = (2 b t_f^3 + (h - 2 t_f)
 * t_w^3)/3, I_p = I_x + I_y, C_w = t_f b^3 (h - t_f)^2 / 24. */
void hs_ibeam_section(double h, double b, double tw, double tf, double *j_t, double *i_p,
                      double *c_w);

/* Column stage. phi[0..n-2], omega[0..n-2]: interior nodes 1..N-1; phi_top, omega_top:
 * node N (the arm's phi). Writes the interior nodes' accelerations to acc[0..n-2] and
 * returns the spring + damper torque that the column applies to its top node (N m).
 * phi, omega and acc must not overlap (the definition declares them restrict; the
 * prototype does not, so that C++ can include this header). */
double hs_column_eval(const hs_column *c, const double *phi, const double *omega,
                      double phi_top, double omega_top, double *acc);

/* Upper bound (1/s) on the magnitude of the column's fastest eigenvalue, for choosing an
 * explicit integrator's step: by Gershgorin the segment modes have w^2 <= 4 k/J_node, and
 * with Kelvin-Voigt damping a mode's eigenvalues are -zeta w +- w sqrt(zeta^2 - 1),
 * zeta = tau w / 2: |lambda| = w while underdamped, w (zeta + sqrt(zeta^2 - 1)) when
 * overdamped, both increasing in w, so the top mode bounds them. 0 for a rigid support. */
double hs_column_fastest_rate(const hs_column *c);

/* Elastic energy (J) stored in the column's springs. */
double hs_column_potential_energy(const hs_column *c, const double *phi, double phi_top);

#ifdef __cplusplus
}
#endif
#endif
