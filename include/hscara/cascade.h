/* hscara cascade: torque control of the arm in absolute coordinates on the twisting
 * column (control.cascade.*, off by default): an inner load-pressure loop per joint that
 * makes each actuator a torque source, under an outer computed-torque PD(+I) loop on the
 * arm's angles in the fixed frame.
 *
 * Why it escapes the twist mode. Actuator 1 acts between the column top and link 1, so in
 * the inertial frame the arm obeys the fixed-base SCARA equations in q_abs = (psi, theta_2),
 * psi = phi + theta_1 (phi: the column's twist):
 *     M(theta_2) q_abs'' + h(q_abs, q_abs') = tau - f(w)
 * (joint 1 on the column axis, hs_arm.d0_zero). The column's stiffness does not appear:
 * it only carries tau_1's reaction. A position loop on the encoder's theta_1 sees the twist
 * as a moving set point and its feedback on the end effector is bounded by the ~4 Hz twist
 * mode (docs/control.md sec. 7); a torque loop acting on psi is bounded only by the torque
 * (pressure) loop under it.
 *
 * Inner loop (Merritt, Hydraulic Control Systems, 1967, ch. 7; Jelali & Kroll, Hydraulic
 * Servo-systems, 2003, ch. 7): the load pressure obeys C_h p_L' = Q_L - D_M w - C_L p_L,
 * C_h = 1/(beta (1/V_a + 1/V_b)) (V_a = V_b = V_t/2: V_t/(4 beta)). The valve is asked for
 *     Q_L = Q_plan + C_h w_p (p_Lref - p_L) + k_v D_M (w - w_plan) + C_L (p_Lref - p_Lplan)
 * (Q_plan: the flow feed-forward of motion.h, which the scheme keeps on; w - w_plan: the
 * joint's measured rate against the plan's, the velocity compensation that removes the
 * actuator's own velocity feedback D_M w, k_v = control.cascade.velocity_comp_gain), so that
 * with an ideal valve p_L follows p_Lref as the first-order lag w_p/(s + w_p),
 * w_p = 2 pi control.cascade.pressure_bandwidth_Hz. The extra flow becomes a spool opening
 * through the valve's flow gain at the measured chamber pressures,
 * K_q = K_land (sqrt(dp_in) + sqrt(dp_out))/2 (the lands the command opens, each drop at
 * least 0.3 MPa), all from the controller's model (control.model.*).
 *
 * Outer loop (computed torque; Spong, Hutchinson & Vidyasagar, Robot Modeling and Control,
 * 2006, sec. 8.3): the plan's load pressure (the inverse dynamics in absolute coordinates,
 * motion.h's table) plus
 *     dtau = M(theta_2) [w_o^2 (e + (1/T_i) int e) + 2 z_o w_o e']   / D_M per joint
 * with e = (psi_r - psi_hat, theta_2r - theta_2), psi_hat = theta_1 + phi_hat, phi_hat the
 * twist estimate of motion.h (the measured load pressure's quasi-static twist corrected by
 * the column-top twist sensor, sense.twist.*, at control.estimator.sensor_crossover_Hz),
 * e' from the reference's rates and a first-order filtered derivative of the measured
 * angles (control.cascade.rate_filter_Hz). The integral (T_i = control.cascade.
 * integral_time_s, 0 = none) is frozen while a valve is saturated and would drive it
 * further (conditional integration; Astrom & Hagglund, Advanced PID Control, 2006,
 * sec. 3.5).
 *
 * Status (docs/control.md sec. 10.2): stable on the line only with a slow outer loop
 * (2 Hz, no velocity compensation: 4.4 mm); the velocity compensation destabilises it at
 * ~160 Hz through the valve's lag, and the twist sensor's delay limits the outer loop to a
 * few Hz. */
#ifndef HSCARA_CASCADE_H
#define HSCARA_CASCADE_H

#include "hscara/common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct hs_cascade_params {
  int enabled;              /* 0/1 */
  double bandwidth;         /* Hz, outer loop's natural frequency w_o / 2 pi (15) */
  double damping;           /* -, its damping ratio z_o (1) */
  double integral_time;     /* s, T_i of the outer loop's integral; 0 = none (0) */
  double pressure_bandwidth;/* Hz, inner load-pressure loop w_p / 2 pi (40) */
  double velocity_comp;     /* -, k_v of the velocity compensation (1) */
  double rate_filter;       /* Hz, cutoff of the measured angles' filtered derivative (300) */
} hs_cascade_params;

void hs_cascade_params_default(hs_cascade_params *p);

struct hs_model;
typedef struct hs_cascade hs_cascade; /* opaque */

/* The controller on the controller's model m at sample period h (s). *out is NULL when the
 * cascade is off. Messages name the keys. */
int hs_cascade_create(const hs_cascade_params *p, const struct hs_model *m, double h,
                      hs_cascade **out, hs_error *err);
void hs_cascade_free(hs_cascade **c);
void hs_cascade_reset(hs_cascade *c);

/* One sample's inputs: encoders (rad), chamber pressures (Pa absolute), the twist estimate
 * (rad), the absolute references (psi_r, theta_2r), their rates and accelerations, the
 * plan's joint angles (theta_1 with the twist pre-compensation, theta_2) and load
 * pressures (Pa). */
typedef struct hs_cascade_input {
  double theta[2];
  double pa[2], pb[2];
  double phi_hat;
  double ref[2], ref_rate[2];
  double plan_theta[2];
  double plan_pl[2];
} hs_cascade_input;

/* Adds the cascade's command to u[2] (the feed-forward's on entry) and saturates it at the
 * valves' command_max. */
void hs_cascade_command(hs_cascade *c, const hs_cascade_input *in, double u[2]);

/* The load-pressure reference of the last sample (Pa) per joint. */
void hs_cascade_pressure_reference(const hs_cascade *c, double pref[2]);
/* The extra load flow (m^3/s) the inner loop asks of valve j for the load-pressure error
 * dp (Pa) with the chamber pressures pa, pb and the joint at angle theta: C_h w_p dp. */
double hs_cascade_pressure_flow(const hs_cascade *c, int j, double theta, double dp);
/* The valve's flow gain (m^3/s per unit opening) the command is divided by, for an opening
 * of sign s (+1: P->A, B->T). */
double hs_cascade_flow_gain(const hs_cascade *c, int j, int s, double pa, double pb);

size_t hs_cascade_mem_size(const hs_cascade *c);
void hs_cascade_mem_save(const hs_cascade *c, void *buf);
void hs_cascade_mem_restore(hs_cascade *c, const void *buf);
/* The filter and integral states as named references (cascade_*). */
int hs_cascade_states(hs_cascade *c, hs_state_ref *out, int max);

#ifdef __cplusplus
}
#endif
#endif
