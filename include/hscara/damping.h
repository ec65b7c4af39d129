/* hscara damping: active damping of the column's twist mode through joint 1, with gains
 * from the linear model of joint 1 on the column (analysis.h: the states z and their
 * equations; Merritt, Hydraulic Control Systems, 1967, ch. 5 and 7 for the
 * valve-actuator part).
 *
 * Active damping adds u_d = -K (z - z_ref) with K the infinite-horizon LQR gain (Anderson
 * & Moore, Optimal Control: Linear Quadratic Methods, 1990) for the cost  integral of
 * (e/e_max)^2 + (e'/v_max)^2 + (u_d/u_max)^2, e = r_ee (phi + theta1) the end effector's
 * displacement along its arc in the fixed frame (r_ee its distance from the column axis),
 * i.e. Bryson's rule with the stated tolerances. The gain is the discrete regulator of
 * the loop that runs, at the controller's period (hs_lqg_design; the doubling algorithm
 * for the discrete Riccati equation: Chu, Fan & Lin, Linear Algebra Appl. 396, 2005). */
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

/* The process and measurement noise of the damping's Kalman filter (hs_lqg_design): a
 * torque on the column top and on the arm and a flow into the load (a 20 N m disturbance
 * and 1e-5 m^3/s of flow error correlated over 1 ms), an encoder of 1e-4 rad, a pressure
 * transducer of 0.05 MPa (0.25 % of a 20 MPa range). */
#define HS_OBS_TORQUE_NOISE 20.0   /* N m */
#define HS_OBS_FLOW_NOISE 1e-5     /* m^3/s */
#define HS_OBS_NOISE_TIME 1e-3     /* s */
#define HS_OBS_ANGLE_NOISE 1e-4    /* rad */
#define HS_OBS_PRESSURE_NOISE 0.05e6 /* Pa */
/* The time over which the torque-bias state's random walk (p->bias_torque) reaches its
 * size: friction that changes as the joint moves and stops. */
#define HS_OBS_BIAS_TIME 0.1       /* s */

/* The sampled LQG of the loop that really runs (Franklin, Powell & Workman, *Digital
 * Control of Dynamic Systems*, 3rd ed. 1998, ch. 9: the discrete design on the
 * zero-order-hold model; Doyle & Stein, IEEE TAC 26(1), 1981: loop-transfer recovery).
 * The design model at the controller's period h: the six plant states of hs_j1_model
 * (its PD taken out) held over h, joint 1's PD as pid.c samples it (backward-difference
 * filtered derivative: two states, the derivative term and theta1 at the last sample),
 * and the nd samples of control.delay_s as a queue of commands:
 *   z_{k+1} = F z_k + G w_k,   w = -K z   (w the damping command, u = u_PD + w)
 * K the infinite-horizon discrete LQR of the cost of hs_damping_design. The state comes
 * from the current estimator of the steady-state Kalman filter on the same model (the
 * encoder and the load pressure y_k of this sample):
 *   z_k|k = z_k|k-1 + M (y_k - C z_k|k-1),  w_k = -K z_k|k,  z_k+1|k = F z_k|k + G w_k
 * with the process noise of hs_damping_observer, the sensors' noise as a density (that of
 * a sample of 0.1 ms, whatever h), and, for p->recovery = q > 0, a fictitious white noise
 * at the command's input of intensity q u_max^2 1 ms: as q grows the loop broken at the
 * damping's input approaches the LQR's. Where the hold and the delay, (1 + nd) h, exceed
 * p->tol_period (> 0), both tolerances are multiplied by (1 + nd) h / tol_period. */
#define HS_LQG_NPLANT 6
#define HS_LQG_NBASE 8
#define HS_LQG_NMAX 16
enum { HS_LQG_DV = 6, HS_LQG_TP = 7 };
typedef struct hs_lqg {
  int n, nd;                /* states (8 + nd, + 1 with the bias), delay in samples */
  int bias;                 /* 1: the last state is the torque bias (a load pressure, Pa) */
  double h;                 /* s */
  double ee_tol, ee_rate_tol; /* m, m/s: the cost's tolerances at h (tol_period's rule) */
  double K[HS_LQG_NMAX];    /* command units per state unit (SI, p_L in Pa) */
  double F[HS_LQG_NMAX][HS_LQG_NMAX];
  double G[HS_LQG_NMAX];
  double M[HS_LQG_NMAX][2]; /* per rad of theta1, per Pa of p_L */
  double kpd[HS_LQG_NMAX];  /* the sampled PD as a row: u_PD = kpd z */
  double mu_re[HS_LQG_NMAX], mu_im[HS_LQG_NMAX]; /* multipliers of F - G K (the n - bias
                                                    regulated states) */
  double nu_re[HS_LQG_NMAX], nu_im[HS_LQG_NMAX]; /* of the estimator, (I - M C) F */
} hs_lqg;

/* The design for lm (its PD pd), p, period h (s) and nd samples of delay. Messages name
 * the keys. */
int hs_lqg_design(const hs_j1_model *lm, const hs_j1_pd *pd, const hs_damping_params *p,
                  double h, int nd, hs_lqg *g, hs_error *err);

#ifdef __cplusplus
}
#endif
#endif
