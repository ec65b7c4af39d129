/* hscara column: the I-beam support column in torsion, clamped at the floor, the arm on
 * its top (paper 000 sec. 2c, Figs. 5-7). Three models of the same uniform column
 * (docs/model.md):
 *
 *   rigid     no twist coordinate at all (paper 001's rigid support).
 *   segments  N lumped segments: node i = 1..N at height i L/N, a torsional spring
 *             k = G J_t N / L with a Kelvin-Voigt damper c = tau_d k between nodes i-1
 *             and i (node 0 is the floor), inertias rho I_p L/N at interior nodes and
 *             half of that at the top node. With a warping constant C_w > 0 each node
 *             also carries the Vlasov term E C_w phi'''' as the second difference of the
 *             second difference (stiffness E C_w (N/L)^3, the same tau_d), with the
 *             base's warping BC as a ghost node. Frequencies converge as 1/N^2.
 *   modal     Craig-Bampton: the top twist phi (the coordinate the arm sits on) times
 *             the static constraint shape psi(x) (psi(0) = 0, psi(L) = 1), plus k
 *             fixed-interface modes Phi_n(x) (phi = 0 at both ends), which do not depend
 *             on what the top carries. The retained modes are exact solutions of the
 *             continuum equation; the dropped ones cost a dynamic-stiffness error
 *             sum_{n>k} (M_bn^2/m_n) w^4 / (w_n^2 - w^2) at frequency w.
 *
 * Continuum (uniform column, doubly symmetric section, warping inertia rho C_w phi''_tt
 * neglected):  rho I_p phi_tt = G J_t phi'' - E C_w phi''''  (+ Kelvin-Voigt damping)
 * with phi(0) = 0 and the base's warping BC: free (phi''(0) = 0) or restrained
 * (phi'(0) = 0, a welded base); the top's warping is free (phi''(L) = 0). C_w = 0 is St.
 * Venant torsion. Closed forms:
 *   St. Venant, and Vlasov with free warping: Phi_n = sin(n pi x/L), psi = x/L,
 *     w_n^2 = (G J_t b^2 + E C_w b^4) / (rho I_p),  b = n pi / L.
 *   Vlasov, base restrained: alpha tan(beta L) = beta tanh(alpha L),
 *     alpha^2 - beta^2 = G J_t / (E C_w),  w_n = sqrt(E C_w/(rho I_p)) alpha beta;
 *     static twist under a top torque T: T/(G J_t) (L - tanh(kL)/k), k^2 = G J_t/(E C_w)
 *     (Timoshenko & Gere, Theory of Elastic Stability, ch. 5).
 *
 * Stiffness uses the St. Venant torsion constant J_t (open thin-walled section:
 * J_t ~ sum b t^3 / 3), not the polar moment: paper 000's eq. (17) says "polar moment",
 * which for an I-beam overestimates the torsional stiffness about a hundredfold. */
#ifndef HSCARA_COLUMN_H
#define HSCARA_COLUMN_H

#include "hscara/common.h"

#ifdef __cplusplus
extern "C" {
#endif

#define HS_COLUMN_MAX_SEGMENTS 2000
#define HS_COLUMN_MAX_MODES 64

typedef enum hs_section_kind {
  HS_SECTION_IBEAM = 0,   /* from h, b, t_w, t_f (thin-walled formulas) */
  HS_SECTION_DIRECT = 1   /* J_t, I_p, C_w given */
} hs_section_kind;

typedef enum hs_column_model {
  HS_COLUMN_RIGID = 0,
  HS_COLUMN_SEGMENTS = 1,
  HS_COLUMN_MODAL = 2
} hs_column_model;

/* Damping of the modal model's fixed-interface modes. */
typedef enum hs_column_damping {
  /* zeta_n = tau_d w_n / 2: the Kelvin-Voigt damping of the segment model projected on
   * the modes (C = tau_d K is block-diagonal in the Craig-Bampton basis), so both models
   * describe the same column */
  HS_COLUMN_DAMPING_KELVIN_VOIGT = 0,
  /* zeta_n = damping_ratio for every mode (frequency-independent, as measured for welded
   * steel structures); the top's constraint mode keeps c = tau_d k_static */
  HS_COLUMN_DAMPING_RATIO = 1
} hs_column_damping;

typedef struct hs_column_params {
  hs_column_model model;
  int segments;              /* N (segment model); 0 = rigid support, whatever the model
                                (its meaning before there was a model field) */
  int modes;                 /* k (modal model), 0 = the static shape alone */
  double length;             /* m */
  double shear_modulus;      /* Pa, G */
  double youngs_modulus;     /* Pa, E (warping term) */
  double density;            /* kg/m^3 */
  hs_section_kind section;
  double depth, flange_width, web_thickness, flange_thickness; /* m: h, b, t_w, t_f */
  double torsion_constant;   /* m^4, J_t (direct) */
  double polar_moment;       /* m^4, I_p = I_x + I_y of the area (direct) */
  double warping_constant;   /* m^6, C_w (direct); 0 = St. Venant torsion */
  int warping_restrained;    /* 0: warping free at the base; 1: restrained (welded base) */
  double damping_time;       /* s, Kelvin-Voigt tau_d: c_segment = tau_d k_segment */
  hs_column_damping modal_damping;
  double damping_ratio;      /* -, zeta of every mode with HS_COLUMN_DAMPING_RATIO */
} hs_column_params;

typedef struct hs_column {
  hs_column_params p;
  hs_column_model model;     /* RIGID also for the segment model with N = 0 */
  int n;                     /* segments (segment model), else 0 */
  int nmodes;                /* k (modal model), else 0 */
  int ncoord;                /* internal coordinates: N - 1 node twists, or k modes */
  int vlasov;                /* 1 if the E C_w term is modelled (C_w > 0) */
  double j_t, i_p, c_w;      /* m^4, m^4, m^6: the section actually used */
  double kw2;                /* 1/m^2, k^2 = G J_t / (E C_w) (0 if St. Venant) */
  /* segment model */
  double k_seg;              /* N m/rad per segment spring, G J_t N / L */
  double c_seg;              /* N m s/rad per segment damper */
  double kw_seg;             /* N m/rad, warping stencil stiffness E C_w (N/L)^3 */
  double j_node;             /* kg m^2, interior node inertia */
  /* both compliant models */
  double j_top;              /* kg m^2, inertia the column adds to the top coordinate:
                                half a segment, or the modal Schur complement
                                M_bb - sum M_bn^2 / m_n */
  double k_static;           /* N m/rad, the continuum's static stiffness T / phi(L) */
  double c_static;           /* N m s/rad, tau_d k_static (modal constraint mode) */
  double warping_factor;     /* -, k_static L / (G J_t), >= 1 */
  double fastest_rate;       /* 1/s, see hs_column_fastest_rate */
  double w_max;              /* rad/s, bound on the undamped frequencies (bare top): the
                                modal spectrum, or Gershgorin for the segments */
  /* modal model: shape data, per mode n = 1..k at index n-1 */
  double j_static;                          /* kg m^2, M_bb = rho I_p int psi^2 */
  double mode_w[HS_COLUMN_MAX_MODES];       /* rad/s, fixed-interface frequencies */
  double mode_beta[HS_COLUMN_MAX_MODES];    /* 1/m, oscillatory wave number */
  double mode_alpha[HS_COLUMN_MAX_MODES];   /* 1/m, decaying wave number (0: none) */
  double mode_zeta[HS_COLUMN_MAX_MODES];    /* -, damping ratio */
  double mode_mass[HS_COLUMN_MAX_MODES];    /* kg m^2, m_n = rho I_p int Phi_n^2 */
  double mode_coupling[HS_COLUMN_MAX_MODES];/* kg m^2, M_bn = rho I_p int psi Phi_n */
  double mode_k[HS_COLUMN_MAX_MODES];       /* N m/rad, m_n w_n^2 */
  double mode_c[HS_COLUMN_MAX_MODES];       /* N m s/rad, 2 zeta_n m_n w_n */
  double mode_inv_m[HS_COLUMN_MAX_MODES];   /* 1/(kg m^2) */
  double mode_a[HS_COLUMN_MAX_MODES];       /* -, M_bn / m_n */
  double shape_c[HS_COLUMN_MAX_MODES][4];   /* coefficients of Phi_n (hs_column_shape) */
} hs_column;

void hs_column_params_default(hs_column_params *p);
int hs_column_init(hs_column *c, const hs_column_params *p, hs_error *err);

/* The column's states as it declares them (common.h), for a compliant support: top[0],
 * top[1] its top's twist and rate (phi, rad; dphi, rad/s: the chain's first coordinate,
 * placed in the arm's blocks of the state vector), interior[0 .. 2 ncoord - 1] its
 * internal coordinates then their rates (segment model: col_phi_i, col_omega_i; modal:
 * col_eta_i, col_eta_rate_i). Ranges: a quarter turn of twist (far beyond the yield of
 * any steel column), rates within HS_STATE_RATE_MAX. Either output may be NULL. */
void hs_column_declare_states(const hs_column *c, hs_state_info top[2],
                              hs_state_info *interior);

/* I-beam section properties, thin-walled (no fillets): J_t = (2 b t_f^3 + (h - 2 t_f)
 * t_w^3)/3, I_p = I_x + I_y, C_w = t_f b^3 (h - t_f)^2 / 24. */
void hs_ibeam_section(double h, double b, double tw, double tf, double *j_t, double *i_p,
                      double *c_w);

/* Column stage. q[0..ncoord-1], qd[...]: the internal coordinates (segment model:
 * interior nodes 1..N-1, rad; modal model: mode amplitudes eta_n, rad, each Phi_n
 * normalised like sin(n pi x/L): int Phi_n^2 dx = L/2); phi_top, omega_top: the top.
 * Writes the internal accelerations to acc[0..ncoord-1] and returns the torque that the
 * column applies to the top (N m), to be solved with the inertia j_top added to the
 * top's mass. The modal accelerations also depend on the top's acceleration:
 * hs_column_finish adds that part once the chain has been solved. q, qd and acc must not
 * overlap (the definitions declare them restrict; the prototypes do not, for C++). */
double hs_column_eval(const hs_column *c, const double *q, const double *qd, double phi_top,
                      double omega_top, double *acc);
/* acc[n] -= (M_bn/m_n) phi_top_dd for the modal model; nothing for the others. */
void hs_column_finish(const hs_column *c, double phi_top_dd, double *acc);

/* Upper bound (1/s) on the magnitude of the column's fastest eigenvalue whatever the
 * top carries (adding inertia lowers every frequency), for an explicit integrator's step:
 * segments: by Gershgorin w^2 <= (4 k_seg + 16 kw_seg) / j_node; modal: the exact
 * spectrum of the Craig-Bampton column with a bare top. With Kelvin-Voigt damping a
 * mode's eigenvalues are -zeta w +- w sqrt(zeta^2 - 1), zeta = tau_d w / 2: |lambda| = w
 * while underdamped, w (zeta + sqrt(zeta^2 - 1)) when overdamped, increasing in w. With
 * a damping ratio per mode (non-proportional damping) every eigenvalue is a root of
 * m l^2 + c l + k = 0 with Rayleigh quotients m, c, k, so |lambda| <= max(w_max,
 * lambda_max(C, M)). 0 for a rigid support. */
double hs_column_fastest_rate(const hs_column *c);

/* "plant.column.segments = 50", "plant.column.modes = 4" or "rigid support": for
 * messages. */
const char *hs_column_describe(const hs_column *c, char *buf, size_t len);

/* Elastic energy (J) stored in the column at internal coordinates q and top twist. */
double hs_column_potential_energy(const hs_column *c, const double *q, double phi_top);
/* Kinetic energy (J) of the column's own inertia (including j_top's share). */
double hs_column_kinetic_energy(const hs_column *c, const double *qd, double omega_top);

/* Mode shape Phi_n(x) (n = 1..k) and the static constraint shape psi(x) of the modal
 * model, x in [0, L]; n = 0 gives psi. */
double hs_column_shape(const hs_column *c, int n, double x);

/* Twist phi(x) along the column (x in [0, L]) for internal coordinates q and top twist:
 * the segment model interpolates its nodes linearly, the modal model sums its shapes. */
double hs_column_twist_at(const hs_column *c, const double *q, double phi_top, double x);

#ifdef __cplusplus
}
#endif
#endif
