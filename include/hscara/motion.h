/* hscara motion: model-based motion control on the twisting column, added to the joint
 * loops of control.h through one hook in hs_controller_update. Everything a sample needs
 * is precomputed when the experiment is created; a sample interpolates a table, takes a
 * few square roots and allocates nothing.
 *
 * Reference table (from the trajectory, at 0.1 ms): joint references theta_r, their rates
 * and accelerations (IK, J^-1); the torque that moves the arm, T_net = M theta_r'' + h
 * (rigid-base inverse dynamics: with joint 1 on the column axis the same whatever the
 * twist, plan.h), the hydraulic torque T = T_net + friction, the load pressure p_L = T/D_M.
 *
 * Twist pre-compensation (precomp.mode): the column carries actuator 1's reaction, so
 * the twist that a move on the path causes is predicted from the planned reaction torque:
 *   static  phi_p = -T_net1 / k_col (quasi-static)
 *   modal   J_m phi_p'' + c_m phi_p' + k_col phi_p = -T_net1, the column's first mode
 *           with the arm's motion prescribed (hs_column_top_mode: w_c, z_c; J_m = k/w_c^2
 *           keeps the static twist exact, c_m = 2 z_c w_c J_m)
 * and joint 1's set point becomes theta_1r - phi_p (ahead of time: the table is known),
 * so that the end effector, not joint 1, follows the path in the fixed frame.
 *
 * Flow feed-forward (ff.joint*_gain g): the planned joint motion (with the pre-compensation
 * if on) needs the load flow
 *   Q_L = D_M w + C_L p_L + (V_a + V_b)/(4 beta_e) dp_L/dt
 * (motion, cross-port leak, compression of the oil: Merritt 1967, sec. 5.4), which the
 * valve passes at the CURRENT measured chamber pressures for the spool opening
 *   x = 2 Q_L / (K_land (sqrt(dp_in) + sqrt(dp_out))),
 * dp_in, dp_out the drops across the two open lands (P->A and B->T for Q_L > 0, A->T and
 * P->B otherwise), each at least 0.3 MPa (no division by a vanishing drop); the command
 * g x U_r is added to the PD's (U_r: the rated command; static valve gain). With
 * ff.valve_lead the table is read tau_v ahead (the valve's lag, damping.h), which undoes the
 * valve's delay to first order; with ff.hold_lead h / 2 + delay further: a command held over
 * the period h acts on average h / 2 late, and a delayed one the delay later (at 2 ms the
 * hold alone costs the deboning cut ~0.5 mm RMS, docs/control.md sec. 9).
 *
 * Twist estimate (estimator): the column's twist follows actuator 1's torque closely at
 * the frequencies a move excites (the column-top mode is at ~64 Hz), so the model gives it
 * from the pressure transducers without delay: phi_m = -(D_M (p_a - p_b) - friction)/k_col,
 * low-passed at 1 ms, its rate by a 2 ms filtered derivative. Its error (model and
 * friction) is slow; slow sources correct it as a bias b, phi_hat = phi_m + b:
 *   camera   each new frame (delay L, period T_f) gives phi_cam, the angle between the
 *            encoder-implied and the measured end effector at the exposure time t - L
 *            (control.h); b += kappa (phi_cam - phi_m(t - L) - b), kappa = 1 - exp(-2 pi
 *            f_c T_f): the model part is compared at the exposure time (a history of
 *            phi_m and the encoders), the bias now;
 *   sensor   the optional twist sensor at the column top (sense.twist.*) the same way with
 *            its own delay and crossover f_s.
 * Because the delayed measurement is compared with the model's value at its own exposure
 * time, the bias loop has no delay: b_err <- (1 - kappa) b_err at each frame, stable for
 * every 0 < kappa < 2 (here kappa < 1), whatever the latency (the construction of a Smith
 * predictor; Astrom & Wittenmark, Computer-Controlled Systems, 3rd ed. 1997, sec. 5.9). A
 * camera used directly in the loop instead (paper 000) puts its whole delay into the twist
 * feedback. The bias reaches the set points only through the low pass f_c, which the
 * experiment requires to lie below a tenth of the twist mode (time-scale separation from
 * the damping loop).
 *
 * Active damping (damping.*): u_1 += -K (z - z_r) with the LQR gain of damping.h on
 * z = (phi_hat, theta1, phi_hat', theta1', p_L, x_hat, d) (x_hat: the spool by the valve's
 * one-lag model driven by the command, d: the PD's derivative term) about the plan's
 * z_r = (phi_p, theta_1r - phi_p, ..., p_Lr, x_r, -K_p T_d w_1r), designed at the first
 * pose of the path. */
#ifndef HSCARA_MOTION_H
#define HSCARA_MOTION_H

#include "hscara/common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum hs_precomp_mode {
  HS_PRECOMP_NONE = 0,
  HS_PRECOMP_STATIC = 1, /* -T_net1 / k_col */
  HS_PRECOMP_MODAL = 2   /* the column-top first mode driven by -T_net1 */
} hs_precomp_mode;

typedef struct hs_damping_params {
  int enabled;              /* 0/1: active damping through joint 1 */
  double ee_tol;            /* m, e_max of the cost (3e-3) */
  double ee_rate_tol;       /* m/s, v_max of the cost (0.15) */
  double command_max;       /* command units, u_max of the cost; 0 = half the rated command */
  double recovery;          /* -, loop-transfer recovery: fictitious input noise q (100;
                               0 = off) */
  double tol_period;        /* s, above this period both tolerances grow with it (1e-3;
                               0 = never) */
  double bias_torque;       /* N m, the filter's torque-bias state between the column top
                               and the arm (joint 1's unknown friction): its random walk's
                               size over HS_OBS_BIAS_TIME; 0 = no such state (0) */
} hs_damping_params;

typedef struct hs_motion_params {
  double ff_gain[2];        /* -, flow feed-forward per joint: 0 = off, 1 = full */
  int ff_valve_lead;        /* 0/1: read the table tau_v ahead */
  int ff_hold_lead;         /* 0/1: and h / 2 + the delay further (the hold's mean delay and
                               control.delay_s; 0, off: records unchanged) */
  hs_precomp_mode precomp;  /* twist pre-compensation of joint 1's set point */
  hs_damping_params damping;
  double camera_crossover;  /* Hz, bias correction of the twist estimate by the camera;
                               0 = not used */
  double sensor_crossover;  /* Hz, by the twist sensor; 0 = not used */
} hs_motion_params;

void hs_motion_params_default(hs_motion_params *p);

/* The feed-forward's spool opening (-, clipped to [-1, 1]) that passes the load flow q
 * (m^3/s, (Q_A - Q_B)/2) at the chamber pressures pa, pb (Pa absolute) from supply ps and
 * tank pt: 2 q / (k_land (sqrt(dp_in) + sqrt(dp_out))), each drop at least 0.3 MPa. */
double hs_ff_opening(double k_land, double q, double ps, double pt, double pa, double pb);
/* The same for a valve underlapped by xu (fraction of the stroke, valve.h): all four lands
 * pass flow while |x| < xu, Q_L = k_land/2 [(xu + x)+ (sqrt(dp_PA) + sqrt(dp_BT)) - (xu - x)+
 * (sqrt(dp_AT) + sqrt(dp_PB))], inverted piece by piece; xu = 0: hs_ff_opening. */
double hs_ff_opening_lapped(double k_land, double xu, double q, double ps, double pt, double pa,
                            double pb);
/* 1 if any scheme is on (the experiment then builds the reference table). */
int hs_motion_active(const hs_motion_params *p);

const char *hs_precomp_mode_name(hs_precomp_mode m);
int hs_precomp_mode_parse(const char *s, hs_precomp_mode *out); /* none static modal */

/* ---- runtime (motion.c): created by the experiment ---- */
struct hs_model;
struct hs_traj;
struct hs_control_input;
struct hs_sense_params;
struct hs_pid_params;
typedef struct hs_motion hs_motion; /* opaque */

/* Builds the table and the gains. h: controller sample period; delay_samples: the loop's
 * control.delay_s in samples (the damping is designed with it); t_end: last time a sample
 * can ask for (s); pd1: joint 1's PD (control.joint1). Messages name the keys. */
int hs_motion_create(const hs_motion_params *p, const struct hs_model *m,
                     const struct hs_traj *tr, const struct hs_sense_params *sense,
                     const struct hs_pid_params *pd1, double h, int delay_samples,
                     double t_end, hs_motion **out, hs_error *err);
void hs_motion_free(hs_motion **mo);
void hs_motion_reset(hs_motion *mo);

/* What the instruments report at this sample beyond hs_control_input, given by the
 * experiment before hs_controller_update: time t (s), whether the camera frame is new,
 * measured chamber pressures (Pa absolute), the twist sensor's reading (rad) and whether
 * it is new. */
typedef struct hs_motion_sample {
  double t;
  int camera_new;
  double pa[2], pb[2];
  double twist_sensor;
  int twist_new;
} hs_motion_sample;
void hs_motion_observe(hs_motion *mo, const hs_motion_sample *s);

/* The hook of hs_controller_update: before the PID loops, correct the set points (pre-
 * compensation); after them, add feed-forward and damping to u (then saturated). */
void hs_motion_setpoint(hs_motion *mo, const struct hs_control_input *in, double sp[2]);
void hs_motion_command(hs_motion *mo, const struct hs_control_input *in, double u[2]);

/* The memory a run changes (estimator, observer, history of the delayed sources): its
 * size in bytes, a copy into buf and back (the loop's snapshots: FMU states, the
 * linearisation's operating point). */
size_t hs_motion_mem_size(const hs_motion *mo);
void hs_motion_mem_save(const hs_motion *mo, void *buf);
void hs_motion_mem_restore(hs_motion *mo, const void *buf);
/* The states of the sampled motion controller that carry a small deviation from one sample
 * to the next (the estimator's filters, the LQG observer's state) as named references
 * into mo, at most max into out; returns how many there are. The camera's and twist
 * sensor's slow bias correction is not among them (an offset, corrected at the frame
 * rate: held in a linearisation). */
int hs_motion_states(hs_motion *mo, hs_state_ref *out, int max);

/* Last twist estimate (rad) and the planned (predicted) twist at the last sample. */
double hs_motion_twist_estimate(const hs_motion *mo);
/* The payload estimate (control.rls.*): hs_motion_payload_enable plans the table's change
 * per kg of payload once (the plan is affine in it: inverse dynamics, load pressures and
 * flows, predicted twist), over [0, t_end] s of trajectory tr; hs_motion_set_payload then
 * feeds forward the plan for the model's payload + dm (kg) from the next sample. */
int hs_motion_payload_enable(hs_motion *mo, const struct hs_traj *tr, double t_end,
                             hs_error *err);
void hs_motion_set_payload(hs_motion *mo, double dm);
/* The cut's force known at run time (the knife force sensor, sense.force.*):
 * hs_motion_cut_force_enable plans the table's change per newton of the cut once, from
 * plus1, the controller's model with its cut one newton stronger (the plan is affine in the
 * force: inverse dynamics, load pressures and flows, predicted twist); hs_motion_set_cut_force
 * then feeds forward the plan for the model's cut + df (N) from the next sample. */
int hs_motion_cut_force_enable(hs_motion *mo, const struct hs_traj *tr, double t_end,
                               const struct hs_model *plus1, hs_error *err);
void hs_motion_set_cut_force(hs_motion *mo, double df);
/* Offsets (rad) of the planned joint angles from the next sample (a learnt correction of
 * the references, control.ilc.*): the damping's observer then regulates about the planned
 * angles plus d, as the joint loops do, instead of fighting the correction. */
void hs_motion_set_reference_offset(hs_motion *mo, const double d[2]);
double hs_motion_twist_planned(const hs_motion *mo);
/* A correction of the plan for the next hs_controller_update (0, 0 unless set): joint 1's
 * set point and the damping's reference move by dtheta1 (rad), the damping's load-pressure
 * reference by dpl1 (Pa): the disturbance observer's twist and torque (dob.h). */
/* The loop's offset of joint 1's reference (rad, hs_loop_set_reference_offset) at this
 * sample: the damping's LQG, in charge of joint 1, regulates about the offset plan. */
void hs_motion_set_loop_offset(hs_motion *mo, double dtheta1);
void hs_motion_set_correction(hs_motion *mo, double dtheta1, double dpl1);
/* The planned load pressures (Pa) at the last sample (the table's p_L, at t). */
void hs_motion_planned_load_pressure(const hs_motion *mo, double pl[2]);
/* Joint 1's planned angle (rad, pre-compensated) at the last sample. */
double hs_motion_planned_theta1(const hs_motion *mo);

/* Design figures for reports: the damping gain K[7] (SI), the design pose's twist mode
 * with the PD only and with the damping (rad/s, -), the estimator's stability margins. */
typedef struct hs_motion_info {
  double K[16];                          /* the damping's gain on its design states (damping.h) */
  double mode_omega, mode_zeta;          /* PD only */
  double damped_omega, damped_zeta;      /* with the damping gain (its slowest pole pair,
                                            the twist mode it damps) */
  double camera_kappa;                   /* bias-loop gain per frame (0: camera unused) */
  double sensor_kappa;                   /* the same for the twist sensor */
  double ff_lead;                        /* s */
} hs_motion_info;
void hs_motion_get_info(const hs_motion *mo, hs_motion_info *info);

#ifdef __cplusplus
}
#endif
#endif
