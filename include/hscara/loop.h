/* hscara loop: the closed loop, assembled once from a scenario and stepped by every driver
 * (hs_experiment_run, the FMU, hs_linearize_experiment, the real-time runner).
 *
 * At each controller sample (the sampled-data hook of sim.h):
 *   true state x -> instruments (encoders, potentiometer, camera, pressure transducers,
 *   twist sensor; sense.h) -> reference at t (the scenario's trajectory, or joint
 *   references given from outside) -> controller (set-point modification or conventional,
 *   PID per joint, the motion controller: feed-forward, pre-compensation, twist estimator,
 *   LQG damping; control.h, motion.h) and/or the user's controller (hs_loop_controller_fn)
 *   -> valve commands u, held by the integrator until the next sample.
 * Under control.evaluation continuous the same laws are evaluated inside the derivative
 * (hs_loop_continuous); under control.mode open_loop the commands come from the scenario's
 * table; with HS_LOOP_VALVES they come from outside.
 *
 * Owns the model the integrator sees, the trajectory, the instruments, the controllers and
 * the time tables the scenario names (read once, in hs_loop_create). Everything is
 * allocated by hs_loop_create; sampling allocates nothing and does no I/O. A loop is
 * mutable (the controllers' memories, the instruments' clocks and noise streams): one per
 * thread. */
#ifndef HSCARA_LOOP_H
#define HSCARA_LOOP_H

#include "hscara/common.h"
#include "hscara/control.h"
#include "hscara/plant.h"
#include "hscara/sense.h"
#include "hscara/sim.h"
#include "hscara/traj.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct hs_solver_params {
  double dt;               /* s, RK4 step (1e-5, the papers' 10 us); with CVODE the time
                              grid of controller samples and record rows */
  double duration;         /* s, simulated time */
  double output_interval;  /* s, record row spacing (1e-3); a multiple of dt */
  hs_sim_method method;    /* RK4 (default, 0) or CVODE BDF / Adams (sim.h) */
  double rtol;             /* -, CVODE relative tolerance; 0 = 1e-6 */
  double atol_scale;       /* -, CVODE atol_i = atol_scale rtol nominal_i (sim.h); 0 = 1 */
  double max_step;         /* s, CVODE largest step; 0 = no limit */
  int substeps_auto;       /* RK4: 0 = a step too long for a mode of the plant fails the
                              run naming the mode; 1 = such steps are divided (sim.h) */
  int dense_jacobian;      /* CVODE BDF: 0 = sparse KLU (when built with it), 1 = dense */
} hs_solver_params;
/* (The controller sample period is control.sample_period: 0 = every step, otherwise a
 * multiple of dt.) */

typedef struct hs_experiment_params {
  hs_plant_params plant;   /* valves, actuators, column, arm, supply (plant.h) */
  hs_control_params control;
  hs_sense_params sense;
  hs_traj_params traj;
  hs_solver_params solver;
  int initial_from_traj;   /* 1: initial joint angles = the trajectory's set points at
                              t = 0 (the IK of its start); 0: initial_theta */
  double initial_theta[2]; /* rad, joint 1 and 2 at t = 0 when initial_from_traj = 0 */
  double settle_tol_pos;   /* m, Cartesian trajectories: |EE - final desired point| */
  double settle_tol_angle; /* rad, joint trajectories: |theta_i - final reference_i|, both */
} hs_experiment_params;

/* Where the loop's inputs come from. */
typedef enum hs_loop_inputs {
  HS_LOOP_SCENARIO = 0,    /* nothing from outside: the scenario's trajectory and
                              controller (hs_experiment_run) */
  HS_LOOP_REFERENCES = 1,  /* joint references (rad) and their rates (rad/s) from outside
                              (hs_loop_set_references), the scenario's controller; the
                              desired point is their forward kinematics at zero twist.
                              The motion controller plans from the scenario's trajectory
                              and is refused here */
  HS_LOOP_VALVES = 2       /* valve commands from outside (hs_loop_set_commands): the
                              plant alone, no controller */
} hs_loop_inputs;
const char *hs_loop_inputs_name(hs_loop_inputs in); /* "none", "references", "valves" */

/* What a controller sees at a sample: the instruments, the reference, and (for a user's
 * controller beside the built-in one) the built-in command. */
typedef struct hs_loop_io {
  double t;                  /* s */
  double h;                  /* s, the controller's sample period */
  const hs_sense_out *sense; /* the instruments at this sample (sense.h) */
  double twist_sensor;       /* rad, the twist sensor's held reading (0 if not fitted) */
  int twist_sensor_valid;    /* 1 once it has delivered a sample */
  double theta_ref[2];       /* rad, joint references */
  double theta_ref_rate[2];  /* rad/s */
  double desired[2];         /* m, desired end-effector point, fixed frame */
  double u_builtin[2];       /* V or A, the built-in controller's command at this sample
                                (0 when the user's controller replaces it) */
  double command_max[2];     /* V or A, each valve's saturation */
  const hs_model *model;     /* the plant's parameters and layout, for reference; a real
                                controller reads only the instruments */
} hs_loop_io;

/* A user's sampled controller (in the spirit of MuJoCo's mjcb_control): called at every
 * controller sample with io, writes the valve commands u[2] (V or A; saturated by the
 * valves). 0 ok; non-zero stops the run with that code. It must not allocate or do I/O
 * if the run is to stay real-time capable. */
typedef int (*hs_loop_controller_fn)(void *ctx, const hs_loop_io *io, double u[2]);
typedef enum hs_loop_user_mode {
  HS_LOOP_USER_REPLACE = 0,  /* the user's command goes to the valves; the built-in
                                controller is not evaluated */
  HS_LOOP_USER_ADD = 1       /* the built-in command is computed (io->u_builtin) and the
                                user's added to it (then saturated at command_max) */
} hs_loop_user_mode;

/* What the record shows of the loop at a time t (the controller's view). */
typedef struct hs_loop_view {
  double theta_ref[2];       /* rad, references at t */
  double desired[2];         /* m, desired point at t */
  double setpoint[2];        /* rad, the set points the joint loops track */
  double twist_est;          /* rad, the controller's twist estimate */
  double ee_camera[2];       /* m, the camera's reading */
  double u[2];               /* V or A, the command: held (sampled) or evaluated now
                                (continuous) */
} hs_loop_view;

typedef struct hs_loop hs_loop; /* opaque */

/* Validates the scenario's control, sensing and trajectory, builds the model, reads the
 * time tables, plans the trajectory, designs the controllers. *out is NULL on error;
 * messages name the key. A scheme this variant cannot carry is refused with a message
 * (e.g. the motion controller with HS_LOOP_REFERENCES). */
int hs_loop_create(const hs_experiment_params *p, hs_loop_inputs inputs, hs_loop **out,
                   hs_error *err);
/* The same with options: HS_LOOP_FORCE_INPUT gives the plant an end-effector force input
 * (hs_ee_load.input: hs_model.nu = 4, the force in u[2], u[3], N, fixed frame, held by
 * hs_sim_run from u0), e.g. an FMU's f_ext_x, f_ext_y. A deboning cycle's cuts act on
 * the plant whatever the inputs (the task's force, timed by the cycle). */
enum { HS_LOOP_FORCE_INPUT = 1u };
int hs_loop_create_ex(const hs_experiment_params *p, hs_loop_inputs inputs, unsigned options,
                      hs_loop **out, hs_error *err);
void hs_loop_free(hs_loop **L); /* NULL-safe; sets *L = NULL */

const hs_model *hs_loop_model(const hs_loop *L);
/* The controller's model of the plant (control.model.*): the plant itself when the
 * controller knows it exactly, else a model of the same layout with the believed
 * parameters and cut. */
const hs_model *hs_loop_belief(const hs_loop *L);
const hs_traj *hs_loop_traj(const hs_loop *L);
const hs_experiment_params *hs_loop_params(const hs_loop *L);
hs_loop_inputs hs_loop_get_inputs(const hs_loop *L);
/* Integration steps per controller sample (control.sample_period_s / solver.dt_s, 1 when
 * the period is 0) and the sample period (s). */
int hs_loop_steps_per_sample(const hs_loop *L);
double hs_loop_sample_period(const hs_loop *L);
/* Controller states appended to the plant's under continuous evaluation (0 sampled). */
int hs_loop_nc(const hs_loop *L);
/* Continuous evaluation: the controller-in-the-derivative description for the
 * integrators (sim.h), or NULL when sampled. */
const hs_continuous *hs_loop_continuous(const hs_loop *L);
/* 1 if continuous control still needs the sample callback (an instrument sampled by
 * nature: camera rate or latency, noise). */
int hs_loop_needs_sampler(const hs_loop *L);

/* The initial joint angles (rad): the trajectory's start (initial.from_traj) or
 * initial.theta_rad, inside the actuators' stops (checked by hs_loop_create). */
void hs_loop_initial_angles(const hs_loop *L, double theta[2]);
/* The plant at rest at the initial angles into x (nx entries); under continuous control
 * also the controller's states at t = 0 into x + nx (no derivative kick). Resets the
 * loop. */
void hs_loop_initial_state(hs_loop *L, double *x);
/* Back to the state after create: instruments (same seed), controllers, held commands. */
void hs_loop_reset(hs_loop *L);

/* HS_LOOP_REFERENCES: the joint references (rad) and rates (rad/s) in force from the
 * next sample: ref = {theta1, theta2, omega1, omega2}. */
void hs_loop_set_references(hs_loop *L, const double ref[4]);
/* HS_LOOP_VALVES: the valve commands (V or A) in force from the next sample. */
void hs_loop_set_commands(hs_loop *L, const double u[2]);
/* The user's controller (NULL removes it). Works with every inputs variant but
 * HS_LOOP_VALVES, under sampled evaluation. */
int hs_loop_set_controller(hs_loop *L, hs_loop_controller_fn fn, void *ctx,
                           hs_loop_user_mode mode, hs_error *err);

/* One controller sample at time t (s) of the true plant state x: instruments ->
 * reference -> controller -> u[2]. An hs_controller_fn (sim.h) with ctx = the loop.
 * Under continuous evaluation this is the instruments' sample (u untouched). */
int hs_loop_sample(void *loop, double t, const double *x, double u[2]);
/* The record's view of the loop at t: after a sample at t (sampled) or evaluated at y
 * (continuous; ee_fk optional: {EE fixed frame x, y, fk(theta) x, y} at y). */
void hs_loop_view_at(hs_loop *L, double t, const double *y, const double *ee_fk,
                     const double u_held[2], hs_loop_view *v);

/* The loop's memory (controllers' states, instruments' clocks, rings and noise streams,
 * the inputs held from outside): its size in bytes, a copy into buf, and back. A driver's
 * snapshot (an FMU state, the linearisation's operating point) is this with the plant's
 * state. */
size_t hs_loop_mem_size(const hs_loop *L);
void hs_loop_mem_save(const hs_loop *L, void *buf);
void hs_loop_mem_restore(hs_loop *L, const void *buf);
/* The sampled controllers' states as named references (hs_controller_states, then
 * hs_motion_states, then hs_dob_states): at most max into out; returns how many there are. */
int hs_loop_states(hs_loop *L, hs_state_ref *out, int max);
/* Offsets (rad) added to the joint references at every sample from now on (0, 0 after
 * create): the input of the closed loop's linearisation and of its check. */
void hs_loop_set_reference_offset(hs_loop *L, const double dr[2]);
void hs_loop_get_reference_offset(const hs_loop *L, double dr[2]);
/* on = 1: the measurements that are sampled by nature (a camera with a frame rate,
 * latency or noise; the twist sensor) keep their last values at the next samples, and
 * the motion controller sees no new frame: the setting of a linearisation at the
 * controller's period, in which these slow corrections are constants. */
void hs_loop_hold_slow_sources(hs_loop *L, int on);
/* 1 if the camera is sampled by nature (frame rate, latency or noise). */
int hs_loop_camera_sampled(const hs_loop *L);

/* Under continuous evaluation: the declarations of the nc controller states in y (after
 * the plant's) as the controller makes them (hs_controller_cont_states: "pid1_integral",
 * "pid1_filter", ..., "twist_filter", with unit, range, scale and flags); the same table
 * hs_loop_continuous(L)->states points to. */
void hs_loop_cont_state_names(const hs_loop *L, hs_state_info *out, int n);

/* The repeated cycle's learning and adaptation (control.ilc.*, control.rls.*) and its
 * payload schedule (traj.cycle.payload_file), as they stand. */
typedef struct hs_loop_learn_info {
  int ilc;                 /* 1 if the cycle is learnt */
  int ilc_cycles;          /* cycles learnt (updates made) */
  int ilc_converged_at;    /* the update (1-based) from which on every update changed the
                              correction by less than control.ilc.tolerance_rad RMS; 0 if
                              not (yet) */
  double ilc_last_error;   /* rad, RMS of the last learnt cycle's joint-mapped EE error */
  double ilc_last_change;  /* rad, RMS change of the correction at the last update */
  int rls;                 /* 1 if the payload is estimated */
  double payload_estimate; /* kg, the estimate fed forward (NaN without rls) */
  long rls_updates;        /* samples that updated it */
  int payload_schedule;    /* 1 if the plant's payload follows traj.cycle.payload_file */
  double plant_payload;    /* kg, the plant's payload now */
} hs_loop_learn_info;
/* 0 and *info filled if the loop has any of them, else -1 (info zeroed). */
int hs_loop_learn_info_get(const hs_loop *L, hs_loop_learn_info *info);
/* The cycle's learning (control.ilc.enabled), NULL if none. */
hs_ilc *hs_loop_ilc(hs_loop *L);

/* Convergence of the cycle's learning (control.ilc.*, ilc.h) on the loop linearised at
 * time at (s) of the scenario's run (hs_linearize_experiment, closed loop, the learning's
 * input: the joint references with the plan following them): per joint j, with P_j the
 * response of the end effector's joint angle (theta1 + phi, theta2) to its reference
 * offset, rho_j = max |Q (1 - L P_j)| over f in [0.05 Hz, min(0.45 / h, 2 kHz)] (< 1:
 * monotone convergence; the change of the correction shrinks by at least rho_j per
 * cycle), at f_rho_j, and the factor at 0.05 Hz (the slow error's rate). The joints'
 * coupling is left out (the diagonal of the loop). */
typedef struct hs_loop_ilc_analysis {
  double rho[2], f_rho[2];  /* -, Hz */
  double rate_low[2];       /* -, at 0.05 Hz */
  double f_max;             /* Hz, the top of the range */
  /* the joints' coupling: max ||Q (I - L P)||_2 of the 2 x 2 loop (the gain filter's L
   * diagonal, the inverse's the model's 2 x 2 inverse), at f_rho_coupled (< 1: monotone
   * in the 2-norm over both joints), and per joint the largest |P_ij| / |P_ii| (i != j)
   * up to 30 Hz. For the inverse filter rho_j is the diagonal of that 2 x 2 iteration. */
  double rho_coupled, f_rho_coupled;
  double coupling[2];
} hs_loop_ilc_analysis;
int hs_loop_ilc_analyse(const hs_experiment_params *p, double at, hs_loop_ilc_analysis *a,
                         hs_error *err);
/* control.ilc.filter = inverse: the analysis above is of the learning as the run builds it:
 * L = gamma P_hat^-1 designed on the controller's model (control.model.*: the plant, the
 * cut's force) linearised at hs_loop_ilc_inverse_time, against the loop of p's plant (the
 * robust case: the model's filter on a deviated plant), f up to 0.45 / grid period.
 * hs_loop_ilc_design installs that FIR in c (made with p->control.ilc, 2 channels);
 * the time: control.ilc.inverse.at_s, or 0 = half-way through the first cycle. */
int hs_loop_ilc_design(const hs_experiment_params *p, hs_ilc *c, hs_error *err);
double hs_loop_ilc_inverse_time(const hs_experiment_params *p);
/* The loop L made from p: its inverse learning filter designed (hs_loop_ilc_design) if p
 * asks for one; nothing otherwise. Whoever creates a scenario's loop calls it (the
 * experiment, the real-time runner); an inverse filter never designed learns nothing. */
int hs_loop_ilc_prepare(const hs_experiment_params *p, hs_loop *L, hs_error *err);

/* Counters of the last run for the summary. */
long hs_loop_ik_failures(const hs_loop *L);
long hs_loop_twist_rejects(const hs_loop *L);

#ifdef __cplusplus
}
#endif
#endif
