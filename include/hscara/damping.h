/* hscara damping: a linear model of joint 1 on the twisting column, its twist mode, and
 * active damping of that mode through joint 1 with gains from the model (LQR).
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
 * the spool); U_r the rated command; the joint-1 PD of control.h with its derivative
 * filter (T_f) on the measurement. r = 0: deviations from a reference trajectory.
 * (Merritt, Hydraulic Control Systems, 1967, ch. 5 and 7 for the valve-actuator part.)
 *
 * The twist mode is the closed loop's lightly damped complex pair nearest sqrt(k / J)
 * (found by inverse iteration). Active damping adds u_d = -K (z - z_ref) with K the
 * infinite-horizon LQR gain (Anderson & Moore, Optimal Control: Linear Quadratic
 * Methods, 1990) for the cost  integral of (e/e_max)^2 + (e'/v_max)^2 + (u_d/u_max)^2,
 * e = r_ee (phi + theta1) the end effector's displacement along its arc in the fixed
 * frame (r_ee its distance from the column axis), i.e. Bryson's rule with the stated
 * tolerances. The gain is computed for the zero-order-hold discretisation at a period
 * well below the closed loop's time constants (the doubling algorithm for the discrete
 * Riccati equation: Chu, Fan & Lin, Linear Algebra Appl. 396, 2005), which reproduces
 * the continuous gain the controller, sampled every 10 us, applies. */
#ifndef HSCARA_DAMPING_H
#define HSCARA_DAMPING_H

#include "hscara/common.h"
#include "hscara/control.h"
#include "hscara/motion.h"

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
} hs_j1_model;

/* The model at joint angles theta (rad) with joint 1's PD pd (control.h). HS_EINVAL on a
 * rigid support. */
int hs_j1_model_build(const struct hs_model *m, const hs_pid_params *pd, const double theta[2],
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

/* hs_damping_params: motion.h */
void hs_damping_params_default(hs_damping_params *p);

/* The LQR gain K[7] (command units per state unit, SI) for lm and p. The closed-loop
 * eigenvalues of A - B K are written to poles_re/im[7] when they are not NULL. */
int hs_damping_design(const hs_j1_model *lm, const hs_damping_params *p, double K[HS_J1_NSTATE],
                      double *poles_re, double *poles_im, hs_error *err);

/* The state for the damping law comes from an observer (a steady-state Kalman filter) on
 * the same model: measured theta1 (encoder) and p_L (pressure transducers), the damping
 * command u_d as the known input; process noise a torque on the column top and on the arm
 * and a flow into the load, measurement noise the sensors' (values below: a 20 N m
 * disturbance and 1e-5 m^3/s of flow error correlated over 1 ms; an encoder of 1e-4 rad;
 * a transducer of 0.05 MPa, 0.25 % of a 20 MPa range). Designed like the regulator (the
 * dual Riccati equation at the design period), then held over the controller's period h:
 *   z_{k+1} = Phi z_k + g_u u_k + g_y y_k   (exact zero-order hold of the observer). */
#define HS_OBS_TORQUE_NOISE 20.0   /* N m */
#define HS_OBS_FLOW_NOISE 1e-5     /* m^3/s */
#define HS_OBS_NOISE_TIME 1e-3     /* s */
#define HS_OBS_ANGLE_NOISE 1e-4    /* rad */
#define HS_OBS_PRESSURE_NOISE 0.05e6 /* Pa */

typedef struct hs_observer {
  double phi[HS_J1_NSTATE][HS_J1_NSTATE];
  double gu[HS_J1_NSTATE];
  double gy[HS_J1_NSTATE][2]; /* inputs: theta1 deviation (rad), p_L deviation (Pa) */
} hs_observer;

/* The observer for sample period h; its continuous poles to poles_re/im[7] if not NULL. */
int hs_damping_observer(const hs_j1_model *lm, double h, hs_observer *ob, double *poles_re,
                        double *poles_im, hs_error *err);

#ifdef __cplusplus
}
#endif
#endif
