/* hscara dob: a per-joint disturbance observer on the pressure transducers and encoders,
 * and an inner load-pressure loop, added to the built-in controller's valve commands
 * (control.dob.*, control.pressure_loop.*; both off by default).
 *
 * Disturbance observer (Ohnishi, Shibata & Murakami, IEEE/ASME T-Mech 1(1), 1996; its
 * hydraulic form: Jelali & Kroll, Hydraulic Servo-systems, 2003, ch. 7; Yao, Bu & Chiu,
 * IEEE/ASME T-Mech 6(2), 2001, use the same torque balance). The unmodelled torque of
 * joint j is what the actuator delivers beyond what the controller's model (the belief,
 * loop.h) says the measured motion needs:
 *   d_j = D_Mj (p_aj - p_bj) - f_j(w_j) + tau_ext,j - [M(q) q'' + h(q, q')]_j
 * with p_a, p_b the measured chamber pressures, D_M the believed displacement, f the
 * believed friction (viscous + Coulomb), tau_ext the process torque the controller
 * believes in (a cut it is told of), and q = (phi, theta_1, theta_2): the encoders and,
 * on the compliant column, the planned twist phi_p of the pre-compensation (motion.h):
 * with joint 1 on the column axis the arm needs the torque of its absolute angle
 * phi + theta_1, and the part of the twist the plan does not know (-d/k_col, slow) adds
 * only M (d/k_col)'' to the estimate. Neither q'' nor the
 * twist are measured directly: every signal passes the same second-order low pass
 *   Q(s) = w_q^2 / (s^2 + 2 z_q w_q s + w_q^2)       (w_q = 2 pi control.dob.bandwidth_Hz)
 * whose states give q_f, q_f' and q_f'' = w_q^2 (q - q_f) - 2 z_q w_q q_f' without a
 * numerical derivative; the estimate is d_hat = Q[D_M p_L - f + tau_ext] - M(q_f) q_f'' -
 * h(q_f, q_f'). For a constant d and a model that is exact, d_hat -> d with Q's step
 * response (zero steady-state error); the filters are discretised exactly (zero-order hold
 * of the samples) at the controller's period.
 *
 * The estimate is fed forward in two ways:
 *   torque     the load pressure it needs, d_hat / D_M, enters the flow feed-forward's
 *              path: the extra load flow C_L d_hat/D_M + V_t/(4 beta) d/dt (d_hat/D_M)
 *              (leak and compression, motion.h) as a spool opening at the measured
 *              chamber pressures (hs_ff_opening), times control.dob.joint<j>_gain;
 *   twist      on the compliant column the actuator's extra torque twists the column by
 *              -d_hat_1 / k_col that the planned pre-compensation does not know: joint 1
 *              takes it up as the pre-compensation does for the plan, here as the
 *              proportional action K_p1 d_hat_1 / k_col on its command, times
 *              control.dob.twist_gain.
 *
 * Load-pressure loop (the hydraulic servo's force cascade: Merritt, Hydraulic Control
 * Systems, 1967, sec. 7; Jelali & Kroll ch. 7): the load pressure the motion needs is the
 * plan's (the feed-forward table's p_L, motion.h) plus the observer's d_hat / D_M; the
 * inner loop drives the valve on the measured p_L = p_a - p_b,
 *   u_j += g_j U_rj (p_Lref,j - p_Lj) / (p_s - p_t)
 * (g: control.pressure_loop.joint<j>_gain, U_r the rated command): a full-scale pressure
 * error opens the valve by g of its rating. Without the motion controller's table the
 * reference is the observer's alone.
 *
 * Integral action on the end effector's angle (control.dob.ee_integral_time_s T_i > 0, with
 * the motion controller on the compliant column): the angle of the arm in the fixed frame
 * is the encoder's theta_1 plus the twist, and the twist is known from the measured load
 * pressure, phi_m = -(D_M1 p_L1 - f_1)/k_col (the column carries actuator 1's reaction;
 * motion.h's estimator), so a constant unknown force (a cut) that twists the column leaves
 * e = (theta_1p + phi_p) - (theta_1 + phi_m) which neither the PD (it sees theta_1) nor the
 * LQR (no integrator) removes. u_1 += I, I += K_p1 h / T_i e, with conditional integration
 * (frozen while the command is saturated and e would drive it further; Astrom &
 * Hagglund, Advanced PID Control, 2006, sec. 3.5) and |I| held within half the rated
 * command. The PID's own integral (control.joint<j>.ti_s, with its anti-windup) acts on
 * the encoder's error only and does not see the twist. */
#ifndef HSCARA_DOB_H
#define HSCARA_DOB_H

#include "hscara/common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct hs_dob_params {
  int enabled;             /* 0/1: the observer and its feed-forward */
  double bandwidth;        /* Hz, the Q filter's natural frequency (20) */
  double damping;          /* -, its damping ratio (0.7071) */
  double gain[2];          /* -, fraction of the estimate fed forward per joint (1) */
  double twist_gain;       /* -, fraction of the estimate's twist joint 1 takes up (0) */
  double ee_ti;            /* s, reset time of the integral of joint 1's absolute-angle
                              error (0 = none) */
  int pl_enabled;          /* 0/1: the inner load-pressure loop */
  double pl_gain[2];       /* -, its gain per joint (0.5) */
} hs_dob_params;

void hs_dob_params_default(hs_dob_params *p);
/* 1 if the observer or the pressure loop is on. */
int hs_dob_active(const hs_dob_params *p);

struct hs_model;
typedef struct hs_dob hs_dob; /* opaque */

/* The observer at sample period h (s) on the controller's model m; kp1: joint 1's
 * proportional gain (command per rad, for the twist). *out is NULL when neither part is
 * on. Messages name the keys. */
int hs_dob_create(const hs_dob_params *p, const struct hs_model *m, double h, double kp1,
                  hs_dob **out, hs_error *err);
void hs_dob_free(hs_dob **d);
void hs_dob_reset(hs_dob *d);

/* What the motion controller plans at this sample (motion.h): load pressures (Pa) and the
 * column's twist (rad). */
typedef struct hs_dob_plan {
  double pl[2];
  double phi;
  double theta1;  /* rad, joint 1's planned (pre-compensated) angle */
} hs_dob_plan;
/* One sample at time t (s): encoders theta[2] (rad), chamber pressures pa, pb (Pa
 * absolute), the plan (NULL: none: zero load pressure and twist): the estimate. */
void hs_dob_observe(hs_dob *d, double t, const double theta[2], const double pa[2],
                    const double pb[2], const hs_dob_plan *plan);
/* The motion controller's plan correction from the estimate (hs_motion_set_correction):
 * joint 1's set point by twist_gain d_hat_1 / k_col (rad) and the load pressure by
 * d_hat_1 / D_M1 (Pa); 0, 0 when the observer or its twist_gain is off or the support rigid. */
void hs_dob_twist_correction(const hs_dob *d, double *dtheta1, double *dpl1);
/* Adds the observer's feed-forward and the pressure loop's command to u[2] (saturated):
 * pa, pb the sample's pressures, plan as for hs_dob_observe (with no plan, joint 1 takes up
 * the twist through its proportional gain instead). */
void hs_dob_command(hs_dob *d, const double pa[2], const double pb[2],
                    const hs_dob_plan *plan, double u[2]);
/* The last estimate of the unmodelled torque per joint (N m; what the actuator has to
 * supply beyond the model: a load that opposes motion counts positive along it). */
void hs_dob_estimate(const hs_dob *d, double dhat[2]);

size_t hs_dob_mem_size(const hs_dob *d);
void hs_dob_mem_save(const hs_dob *d, void *buf);
void hs_dob_mem_restore(hs_dob *d, const void *buf);
/* The observer's filter states as named references (dob_q1, dob_q1_rate, ...). */
int hs_dob_states(hs_dob *d, hs_state_ref *out, int max);

#ifdef __cplusplus
}
#endif
#endif
