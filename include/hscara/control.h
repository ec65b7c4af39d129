/* hscara control: independent joint PID (paper 001 eq. 16) and PD joint control with
 * vision-based set-point modification against the column twist (paper 000 sec. 2e).
 *
 * Everything here is allocation-free and I/O-free: the structs are plain data that a
 * robot controller could hold in static memory. One update per controller sample; the
 * run loop holds the output between samples (zero-order hold, sim.h).
 *
 * PID, per joint, positional form with the ideal (ISA) parameterisation of eq. (16):
 *     u = Kp e + (Kp/Ti) int e dt + Kp Td d/dt (c r - y),     e = r - y
 * discretised at the sample period h (Astrom & Hagglund, Advanced PID Control, 2006,
 * sec. 3.6 and 13.3):
 *     P_k = Kp (r_k - y_k)
 *     D_k = Tf/(Tf + h) D_{k-1} + Kp Td/(Tf + h) ((c r_k - y_k) - (c r_{k-1} - y_{k-1}))
 *           (first-order filtered derivative, backward difference: stable for any h;
 *           Tf = Td/N, or the explicit filter time constant)
 *     v_k = P_k + I_k + D_k + Kff rdot_k,     u_k = sat(v_k, +-u_max)
 *     I_{k+1} = I_k + Kp h/Ti e_k + anti-windup term
 * c = derivative set-point weight: 0 = derivative on the measurement only (default, no
 * derivative kick on steps), 1 = derivative on the error.
 * Anti-windup (selectable):
 *   HS_AW_CONDITIONAL  conditional integration (clamping): the integral is frozen while
 *                      the output is saturated AND the error would drive it further
 *                      into saturation;
 *   HS_AW_BACKCALC     back-calculation: I_{k+1} += h/Tt (u_k - v_k), tracking time Tt
 *                      (0 selects Tt = sqrt(Ti Td), or Ti when Td = 0; Astrom sec. 3.5).
 * P-only (Ti = 0, Td = 0) is the rig's controller (paper 001 sec. V).
 *
 * Set-point modification (paper 000, Figs. 10 and 12), all in the fixed frame x-y with
 * origin O' on the column axis:
 *   C  = A0 + fk(theta_enc)       EE implied by the encoders if there were no twist
 *                                 (A0 = joint 1 at phi = 0, hs_arm_base_point(arm, 0))
 *   C' = camera measurement       actual EE
 *   phi_est = signed angle from O'C to O'C' = atan2(C x C', C . C')
 *   D_local = R(-phi_est) (D - A(phi_est))  = R(-phi_est) D - A0
 *   theta_sp = IK(D_local)        (configured elbow branch)
 * and the PD loops track theta_sp with the encoder angles. If the base is twisted by
 * exactly phi, C' = R(phi) C, so phi_est = phi and FK in the twisted frame puts the EE on
 * D exactly. Conventional joint control = the same loops on theta_sp = IK(D - A0)
 * (phi_est = 0), which is the trajectory's own joint set point. An IK failure (D_local
 * outside the annulus) keeps the previous valid set point and is counted. With joint 1
 * on the column axis (A0 = 0, the default) a twist of the base is a turn of joint 1
 * alone, fk(theta1 - phi, theta2) = R(-phi) fk(theta1, theta2), so theta_sp is
 * (theta_ref1 - phi_est, theta_ref2) when theta_ref is on the configured elbow: the
 * controller takes that (no IK; it stays on the reference's branch of theta1, where the
 * IK's atan2 would wrap it into (-2 pi, 2 pi]). */
#ifndef HSCARA_CONTROL_H
#define HSCARA_CONTROL_H

#include "hscara/analysis.h"
#include "hscara/arm.h"
#include "hscara/common.h"
#include "hscara/ilc.h"
#include "hscara/rls.h"
#include "hscara/timetable.h"
#include "hscara/cascade.h"
#include "hscara/dob.h"
#include "hscara/motion.h"
#include "hscara/plant.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum hs_antiwindup {
  HS_AW_CONDITIONAL = 0, /* conditional integration (clamping) */
  HS_AW_BACKCALC = 1     /* back-calculation with tracking time */
} hs_antiwindup;

typedef struct hs_pid_params {
  double kp;                /* command units per rad (V/rad for the voltage-driven valve,
                               A/rad for a current-driven one): proportional gain */
  double ti;                /* s, reset (integral) time; 0 = no integral action */
  double td;                /* s, derivative time; 0 = no derivative action */
  double deriv_filter_n;    /* -, N: derivative filter time constant Tf = Td/N (10) */
  double deriv_filter_time; /* s, explicit derivative filter time constant; > 0 overrides
                               Td/N */
  double deriv_weight;      /* -, c: set-point weight in the derivative, 0 = derivative on
                               the measurement (default), 1 = on the error */
  hs_antiwindup antiwindup; /* how the integral is kept from winding up */
  double tracking_time;     /* s, Tt of back-calculation; 0 = sqrt(Ti Td) (Ti if Td = 0) */
  double velocity_ff;       /* command units per rad/s, Kff: feedforward of the set-point
                               rate; 0 = none (the papers) */
} hs_pid_params;

/* Controller state of one PID loop (plain data, no allocation). */
typedef struct hs_pid {
  hs_pid_params p;
  double h;                 /* s, sample period */
  double u_max;             /* command units, output saturation (hs_valve.command_max) */
  double tf;                /* s, derivative filter time constant actually used */
  double ad, bd;            /* -, command/rad: derivative filter coefficients */
  double ki_h;              /* command units/(rad sample): Kp h / Ti, 0 without integral */
  double kt_h;              /* -, h / Tt of back-calculation */
  double integral;          /* command units, I_k */
  double deriv;             /* command units, D_k */
  double dsig_prev;         /* rad, c r - y at the previous sample */
  int primed;               /* 0 until the first update (no derivative kick at start) */
  int saturated;            /* 1 if the last output was clipped */
  double v_last, u_last;    /* command units: unsaturated and saturated last output */
} hs_pid;

void hs_pid_params_default(hs_pid_params *p);
/* h: sample period (s, > 0); u_max: saturation (> 0). name prefixes error messages
 * ("control.joint1"). */
int hs_pid_init(hs_pid *c, const hs_pid_params *p, double h, double u_max, const char *name,
                hs_error *err);
/* Clears integral and derivative; the next update starts without derivative kick. */
void hs_pid_reset(hs_pid *c);
/* One sample: reference r (rad), its rate rdot (rad/s, for the feedforward; 0 if
 * unknown), measurement y (rad). Returns the saturated command. */
double hs_pid_update(hs_pid *c, double r, double rdot, double y);
/* The same law evaluated in continuous time (control.evaluation continuous): the
 * integral *xi (command units) and the derivative filter's state *xd (rad, the filtered
 * c r - y) are ODE states, NULL where the loop has none (Ti = 0, Td = 0); writes their
 * rates (*dxi: Kp/Ti e, with back-calculation (u - v)/Tt or conditional integration;
 * *dxd: (c r - y - xd)/Tf) and returns the saturated command. */
double hs_pid_cont_eval(const hs_pid *c, double r, double rdot, double y, const double *xi,
                        const double *xd, double *dxi, double *dxd);
/* Joint 1's PD as the linear models see it (analysis.h): Kp, Td and the filter's Tf. */
void hs_pid_j1_pd(const hs_pid_params *p, hs_j1_pd *out);
/* Declares a controller's state s (common.h, hs_state_ref): name, unit, physical range
 * lo..hi (-inf..inf where there is none: an integral, which the anti-windup governs),
 * scale (its nominal magnitude: difference steps, the solvers' tolerances), part (the
 * joint 0, 1 it serves, -1 none); mode HS_MODE_NONE, flags HS_STATE_COMMANDED |
 * HS_STATE_MEASURED (the controller both computes and reads it), group name
 * "controller NAME". */
void hs_controller_state_declare(hs_state_info *s, const char *name, const char *unit,
                                 double lo, double hi, double scale, int part);
/* The sampled loop's memory as named states (common.h) "PREFIX_integral" (Ti > 0; unit
 * the command's, scale u_max, no range), "PREFIX_deriv" (the filtered derivative, Td > 0;
 * the command's, u_max, none) and "PREFIX_meas_prev" (the last c r - y, Td > 0; rad,
 * 1, none), of joint part; at most max into out, returns how many. */
int hs_pid_states(hs_pid *c, const char *prefix, int part, const char *unit,
                  hs_state_ref *out, int max);

typedef enum hs_setpoint_mode {
  HS_SETPOINT_CONVENTIONAL = 0, /* joint loops on IK of the desired point, no twist */
  HS_SETPOINT_COMPENSATED = 1,  /* set-point modification from the camera (paper 000) */
  HS_SETPOINT_OPEN_LOOP = 2     /* no controller: the valve commands come from a time table
                                   (control.open_loop.file: t_s, u1, u2 in V or A), for
                                   valve and actuator identification; the experiment reads
                                   and applies it, hs_controller_update is not called */
} hs_setpoint_mode;

typedef struct hs_open_loop_params {
  char file[HS_PATH_MAX];  /* CSV: t_s, u1, u2 (valve commands, V or A as the coil mode) */
  hs_interp interpolation; /* linear or hold between rows */
} hs_open_loop_params;
/* How the controller is evaluated (see "Continuous evaluation" below). */
typedef enum hs_evaluation {
  HS_EVAL_SAMPLED = 0,     /* digital controller: once per sample, output held (ZOH) */
  HS_EVAL_CONTINUOUS = 1   /* inside the derivative at every stage, as the papers' 20-sim
                              and Simulink models: an analogue controller */
} hs_evaluation;

/* What the controller believes of the robot and its loads. A real cell differs from the
 * model it was designed on (a heavier part, a stiffer column, a valve that flows less, a
 * cutting force nobody measured): every model-based part of the control (planner,
 * feed-forward, pre-compensation, observer, LQR, twist estimate, IK, the supply pressure
 * it assumes) is built from this model, and only the integrator sees the plant. A field
 * not given (NaN) follows the plant (or the scenario's cut), so by default the controller
 * knows the plant exactly. */
typedef struct hs_control_model {
  hs_plant_params plant;   /* numeric fields, NaN = as plant.* (hs_plant_params_overlay) */
  double cut_force;        /* N, the cutting force fed forward; NaN = traj.cycle.cut_force_N */
} hs_control_model;

typedef struct hs_control_params {
  hs_setpoint_mode mode;   /* conventional or compensated */
  hs_pid_params joint[2];  /* loop of joint 1 and joint 2 (PD in paper 000, P on the rig) */
  double sample_period;    /* s, controller sample period; 0 = every integration step */
  double delay;            /* s, computation and transport delay: the command computed at
                              a sample reaches the valves this long after it (a whole number
                              of sample periods; 0 = at once); sampled control only */
  int elbow;               /* +1: theta2 >= 0 branch of the IK, -1: theta2 <= 0 */
  double twist_limit;      /* rad, |phi_est| above this is treated as a bad camera
                              sample (set points held, counted); 0 = no limit */
  double twist_gain;       /* -, g: the set points are modified for g phi_f (1 = paper 000's
                              full compensation; 0 = none; < 0 moves with the twist) */
  double twist_filter_time;/* s, T: first-order low-pass of the twist estimate before it
                              modifies the set points, phi_f += h/(T + h) (phi - phi_f)
                              (backward Euler); 0 = none (paper 000) */
  hs_open_loop_params open_loop; /* mode open_loop: the command table */
  hs_motion_params motion; /* feed-forward, pre-compensation, damping (motion.h) */
  hs_dob_params dob;       /* disturbance observer, load-pressure loop (dob.h) */
  hs_cascade_params cascade; /* torque cascade in absolute angles (cascade.h), off */
  hs_evaluation evaluation;/* sampled (default) or continuous */
  hs_control_model model;  /* the controller's belief (control.model.*): NaN = as the plant */
  double gain_displacement;/* m^3/rad, the actuator displacement D_M the joint gains (kp,
                              velocity_ff; ti, td are times) are tuned for: a joint whose D_M
                              in the controller's model is smaller has its gains scaled by
                              D_M / this, which keeps the position loop's velocity gain
                              kp K_q / D_M and so its crossover (a larger D_M keeps them:
                              its loop gain is lower); 4e-5, the papers' D_M and the
                              presets' own; 0 = the gains as given */
  hs_ilc_params ilc;       /* learning of a repeated cycle (ilc.h), off by default */
  hs_rls_params rls;       /* online payload estimate (rls.h), off by default */
  double force_crossover;  /* Hz, low pass of the cut force estimate from the knife force
                              sensor (sense.force.*, adapt.c); 0 = each reading as it is */
} hs_control_params;

/* What the controller sees at a sample (from sense.h and traj.h). */
typedef struct hs_control_input {
  double theta[2];         /* rad, measured joint angles (encoder or potentiometer) */
  double ee_camera[2];     /* m, EE measured in the fixed frame (compensated mode) */
  int camera_valid;        /* 0: no camera sample yet, set points use phi_est = 0 */
  double desired[2];       /* m, desired EE point D in the fixed frame */
  double theta_ref[2];     /* rad, trajectory joint set points = IK(D - A0) */
  double theta_ref_rate[2];/* rad/s, their rates (feedforward) */
  int have_theta_fk;       /* 1: theta_fk holds hs_arm_fk(theta), saving its sincos; 0:
                              the controller computes it */
  double theta_fk[2];      /* m */
  int have_twist;          /* 1: twist holds the twist estimate's value without its FK and
                              atan2: exact encoders and a camera that sees this sample's EE
                              of the same arm, so c_cam = R(phi) c_enc and the estimate
                              atan2(c_enc x c_cam, c_enc . c_cam) is the column's twist phi
                              itself (|phi| < pi; ee_camera is then not filled) */
  double twist;            /* rad */
} hs_control_input;

typedef struct hs_controller {
  hs_control_params p;
  hs_pid pid[2];
  const hs_arm *arm;       /* kinematics (not owned) */
  double a0[2];            /* m, joint 1 at phi = 0 in the fixed frame */
  double phi_est;          /* rad, last twist estimate (camera vs encoders) */
  double phi_filt;         /* rad, its low-passed value phi_f */
  double h;                /* s, sample period */
  double setpoint[2];      /* rad, set points tracked by the loops at the last sample */
  double u[2];             /* command units, last (saturated) outputs */
  int have_setpoint;       /* 0 until a valid set point exists */
  long ik_failures;        /* samples whose modified set point was unreachable */
  long twist_rejects;      /* samples whose |phi_est| exceeded twist_limit */
  hs_motion *ext;          /* motion control (motion.h), not owned; NULL = none */
  /* continuous evaluation: offsets of the controller's states in xc, -1 if absent */
  int nxc;                 /* number of states */
  int xc_int[2];           /* PID integral I (command units), when Ti > 0 */
  int xc_der[2];           /* derivative filter state z (rad), when Td > 0 */
  int xc_phi;              /* filtered twist phi_f (rad), compensated with T > 0 */
} hs_controller;

void hs_control_params_default(hs_control_params *p);
/* h: sample period actually used (s); u_max[2]: per-valve saturation (hs_valve.command_max). */
int hs_controller_init(hs_controller *c, const hs_control_params *p, const hs_arm *arm,
                       double h, const double u_max[2], hs_error *err);
void hs_controller_reset(hs_controller *c);
/* One sample: in -> u[2] (saturated valve commands). Never fails. */
void hs_controller_update(hs_controller *c, const hs_control_input *in, double u[2]);

/* Continuous evaluation (control.evaluation: continuous). The same laws in continuous
 * time, their memories as ODE states xc that the integrator advances with the plant:
 *   PID   u = sat(Kp e + I + D + Kff rdot),  I' = Kp/Ti e (conditional integration: 0
 *         while saturated and e drives further; back-calculation: + (u - v)/Tt),
 *         D = Kp Td/Tf (c r - y - z),  z' = (c r - y - z)/Tf  (= Kp Td s/(1 + Tf s) on
 *         c r - y; z starts at c r - y: no derivative kick);
 *   twist filter phi_f' = (phi - phi_f)/T (T = 0: phi_f = phi).
 * The sampled laws of the header are these discretised at h (backward Euler filters),
 * so the two agree to O(h) as h -> 0. What stays discrete: a twist estimate beyond
 * twist_limit and an unreachable modified set point fall back to the last plausible
 * value, which hs_controller_cont_sample records (and counts) at the sampling instants
 * of the sensors; between them the fallbacks are held. */
int hs_controller_nstates(const hs_controller *c);
/* The sampled controller's memory as named states: both PID loops' (hs_pid_states,
 * "pid1_*", "pid2_*") and, compensated with a twist filter, "twist_filter" (rad). The
 * motion controller's are hs_motion_states. unit: the valve command's ("V" or "A"). */
int hs_controller_states(hs_controller *c, const char *unit, hs_state_ref *out, int max);
/* The continuous evaluation's states (xc, nxc of them) as the controller declares them,
 * out[k] the declaration of xc[k] (at most n): "pidN_integral" (unit the command's,
 * scale u_max of valve N, no range), "pidN_filter" (the derivative's filter of c r - y:
 * rad, 1 as the joint angles, no range), "twist_filter" (rad, 1 as the column's twist,
 * within +-pi: a filter of an angle); mode HS_MODE_NONE, flags COMMANDED | MEASURED.
 * Read by the solvers' scales and the Jacobian's couplings (hs_continuous.states), the
 * linearisation's state list. unit: the valve command's ("V" or "A"). Returns nxc. */
int hs_controller_cont_states(const hs_controller *c, const char *unit, hs_state_info *out,
                              int n);
/* xc at t = 0 for the input in (integrals 0, filters at their input: no kick). */
void hs_controller_cont_init(const hs_controller *c, const hs_control_input *in, double *xc);
/* u[2] and xcdot[nxc] at the input in and states xc; sp (optional): the set points used,
 * phi (optional): the twist estimate. Pure: c is not changed. */
void hs_controller_cont_eval(const hs_controller *c, const hs_control_input *in,
                             const double *xc, double u[2], double *xcdot, double sp[2],
                             double *phi);
/* At a sensor sample: records the fallbacks (last plausible twist estimate, last valid
 * set point) and counts rejects and IK failures, as hs_controller_update does. */
void hs_controller_cont_sample(hs_controller *c, const hs_control_input *in, const double *xc);
const char *hs_evaluation_name(hs_evaluation e);

/* Geometry of set-point modification, exposed for tests and analysis (the twist estimate
 * from two points is the arm's: hs_twist_estimate, arm.h).
 * Modified joint set points for desired point d (fixed frame) at twist phi: IK of
 * R(-phi) d - A0. Returns HS_OK or HS_EUNREACHABLE (theta untouched). */
int hs_setpoint_modify(const hs_arm *arm, const double d[2], double phi, int elbow,
                       double theta[2]);

const char *hs_setpoint_mode_name(hs_setpoint_mode m);
int hs_setpoint_mode_parse(const char *s, hs_setpoint_mode *out); /* "conventional"/"compensated"/
                                                                     "open_loop" */
const char *hs_antiwindup_name(hs_antiwindup a);
int hs_antiwindup_parse(const char *s, hs_antiwindup *out);        /* "conditional"/"backcalc" */

#ifdef __cplusplus
}
#endif
#endif
