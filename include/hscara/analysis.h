/* hscara analysis: what the planner, the shapers and the controllers all need to know
 * of the plant's dynamics, below all three: the linear model of joint 1 on the twisting
 * column with its PD loop and the loop's twist mode, the column's first torsional modes
 * with the arm on top, and small dense eigenvalue routines.
 *
 * Linear model about a pose theta (joint 2 held, joint 1 on the column axis), states
 *   z = (phi, theta1, phi', theta1', p_L, x, d)
 *   [J_c + J_a  J_a] [phi''   ]   [-k phi - c phi'             ]
 *   [J_a        J_a] [theta1''] = [D_M p_L - sigma theta1'      ]
 *   p_L'  = beta_e (1/V_a + 1/V_b) (K_q x - D_M theta1' - C_L p_L)
 *   x'    = (u / U_r - x) / tau_v
 *   d'    = (-d - K_p T_d theta1') / T_f,       u = K_p (r - theta1) + d + u_d
 * k, c: the column's static stiffness and Kelvin-Voigt damping; J_c: what turns with the
 * column top alone (bracket, actuator 1's housing) plus a third of the column's own
 * inertia (Rayleigh's quotient with the static, linear twist shape: valid far below the
 * column's own modes, 64 Hz here); J_a: the arm about the column axis with joint 2 held;
 * K_q = K_land sqrt((p_s - p_t)/2): the flow gain of each metering land at null (a
 * critically lapped valve has no flow-pressure coefficient there), the leak C_L; tau_v:
 * the valve's lag as one time constant (coil L/R, or the amplifier's, plus 2 zeta/w_n of
 * the spool); U_r the rated command; joint 1's PD (hs_j1_pd) with its derivative
 * filter (T_f) on the measurement. r = 0: deviations from a reference trajectory.
 * (Merritt, Hydraulic Control Systems, 1967, ch. 5 and 7 for the valve-actuator part.)
 *
 * The twist mode is the closed loop's lightly damped complex pair nearest sqrt(k / J)
 * (found by inverse iteration).
 *
 * The column's mode (hs_column_arm_mode): the column (a continuous shaft clamped at the
 * floor; G J_t, rho I_p, L) carries at its top the top bracket, actuator 1's housing and,
 * through the oil column of actuator 1 (stiffness k_h = beta D_M^2 (1/V_a + 1/V_b) with the valve closed), the arm's
 * inertia about the column axis with joint 2 held (hs_arm_dynamics M[0][0] minus body 0).
 * The tip's dynamic inertia J(w) = J_0 + J_a k_h / (k_h - w^2 J_a) enters the shaft's tip
 * condition beta L tan(beta L) = rho I_p L / J(w), w = beta sqrt(G J_t / (rho I_p)),
 * whose lowest root is the mode (the shaft's stiffness is the column's static one,
 * k_static L, warping restraint included). Its damping ratio is the column's: Kelvin-Voigt
 * z = tau_d w / 2, or the modal model's damping_ratio. */
#ifndef HSCARA_ANALYSIS_H
#define HSCARA_ANALYSIS_H

#include "hscara/common.h"

#ifdef __cplusplus
extern "C" {
#endif

struct hs_model;

#define HS_J1_NSTATE 7
enum { HS_J1_PHI = 0, HS_J1_THETA, HS_J1_DPHI, HS_J1_DTHETA, HS_J1_PL, HS_J1_SPOOL, HS_J1_DTERM };

typedef struct hs_j1_model {
  double A[HS_J1_NSTATE][HS_J1_NSTATE]; /* closed loop with the PD, SI units */
  double B[HS_J1_NSTATE];               /* input u_d (command units) */
  double k, c;              /* N m/rad, N m s/rad: column */
  double jc, ja;            /* kg m^2 */
  double r_ee;              /* m, end effector from the column axis */
  double tau_v;             /* s */
  double u_rated;           /* V or A */
  double cp;                /* Pa/m^3: beta_e (1/V_a + 1/V_b), load pressure per volume */
  double dm;                /* m^3/rad: actuator 1's displacement (torque per load pressure) */
} hs_j1_model;

/* Joint 1's PD loop as the model sees it (control.h's PID: hs_pid_j1_pd). */
typedef struct hs_j1_pd {
  double kp;                /* command units per rad */
  double td;                /* s, derivative time (0: none) */
  double tf;                /* s, derivative filter time constant (when td > 0) */
} hs_j1_pd;

/* The model at joint angles theta (rad) with joint 1's PD pd. HS_EINVAL on a rigid
 * support. */
int hs_j1_model_build(const struct hs_model *m, const hs_j1_pd *pd, const double theta[2],
                      hs_j1_model *out, hs_error *err);

/* The eigenvalue (re, im, 1/s) of the n x n real matrix A (row-major, n <= 16) nearest the
 * complex shift (sigma_re, sigma_im), by shifted inverse iteration. HS_OK or HS_EINVAL.
 * (Own small routines rather than LAPACK: the control code also builds into the FMU's
 * plant, which links libm only.) */
int hs_eig_near(const double *A, int n, double sigma_re, double sigma_im, double *re,
                double *im);

/* All eigenvalues of A (n <= 16): roots of the characteristic polynomial, each polished by
 * hs_eig_near. HS_OK or HS_EINVAL. */
int hs_eig_all(const double *A, int n, double *re, double *im);

/* The closed loop's twist mode: frequency (rad/s, undamped natural) and damping ratio. */
int hs_j1_twist_mode(const hs_j1_model *lm, double *omega, double *zeta);

/* First torsional mode of the column with the arm at joint angles theta (rad), see above. omega (rad/s) and zeta (-); either may be NULL. HS_EINVAL for a rigid
 * support (no mode). */
int hs_column_arm_mode(const struct hs_model *m, const double theta[2], double *omega,
                       double *zeta);
/* The column's first mode with only what is bolted to its top (body 0: bracket and
 * actuator 1's housing), the arm's absolute motion prescribed: the mode through which a
 * compensated move's reaction torque twists the column. */
int hs_column_top_mode(const struct hs_model *m, double *omega, double *zeta);

#ifdef __cplusplus
}
#endif
#endif
