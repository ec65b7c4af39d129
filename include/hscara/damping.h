/* hscara damping: active damping of the column's twist mode through joint 1, with gains
 * from the linear model of joint 1 on the column (analysis.h: the states z and their
 * equations; Merritt, Hydraulic Control Systems, 1967, ch. 5 and 7 for the
 * valve-actuator part).
 *
 * Active damping adds u_d = -K (z - z_ref) with K the infinite-horizon LQR gain (Anderson
 * & Moore, Optimal Control: Linear Quadratic Methods, 1990) for the cost  integral of (e/e_max)^2 + (e'/v_max)^2 + (u_d/u_max)^2,
 * e = r_ee (phi + theta1) the end effector's displacement along its arc in the fixed
 * frame (r_ee its distance from the column axis), i.e. Bryson's rule with the stated
 * tolerances. The gain is computed for the zero-order-hold discretisation at a period
 * well below the closed loop's time constants (the doubling algorithm for the discrete
 * Riccati equation: Chu, Fan & Lin, Linear Algebra Appl. 396, 2005), which reproduces
 * the continuous gain the controller, sampled every 10 us, applies. */
#ifndef HSCARA_DAMPING_H
#define HSCARA_DAMPING_H

#include "hscara/analysis.h"
#include "hscara/common.h"
#include "hscara/motion.h"

#ifdef __cplusplus
extern "C" {
#endif

/* hs_damping_params: motion.h */
void hs_damping_params_default(hs_damping_params *p);
/* exp(A) of an n x n row-major matrix (n <= 16): scaling and squaring with a Taylor series
 * of degree 18 (the zero-order-hold discretisations of damping.c and dob.c). */
void hs_matexp(int n, const double *a, double *e);

/* The LQR gain K[7] (command units per state unit, SI) for lm and p, the discrete-time
 * regulator of the ZOH model at the sample period h (s; periods below 0.1 ms are
 * designed at 0.1 ms). The eigenvalues of A - B K are written to poles_re/im[7] when they
 * are not NULL. */
int hs_damping_design(const hs_j1_model *lm, const hs_damping_params *p, double h,
                      double K[HS_J1_NSTATE],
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
