/* hscara experiment: one closed-loop simulation from plain parameters to a record and a
 * summary. No printing, and no file I/O (the io and cli layers do that) except reading the
 * time tables a scenario names (traj.table.file, control.open_loop.file, timetable.h),
 * once, in hs_experiment_create.
 *
 * Data flow at each controller sample (sim.h's sampled-data hook):
 *   true state x -> sensors (encoders, potentiometer, camera, pressure) -> trajectory at t
 *   -> controller (set-point modification or conventional; PID per joint) -> u, held by
 *   the run loop until the next sample.
 * At each output interval the observer writes one row of the record. The record is
 * allocated in full by hs_experiment_create (rows = duration / output_interval + 1);
 * hs_experiment_run allocates nothing.
 *
 * Lifetime: create -> run (once or again: every run starts from the initial state with
 * reset sensors and controller) -> summary -> free. */
#ifndef HSCARA_EXPERIMENT_H
#define HSCARA_EXPERIMENT_H

#include "hscara/common.h"
#include "hscara/control.h"
#include "hscara/loop.h"
#include "hscara/plant.h"
#include "hscara/sense.h"
#include "hscara/sim.h"
#include "hscara/traj.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Record columns, in order. */
enum hs_record_col {
  HS_REC_T = 0,
  HS_REC_THETA1, HS_REC_THETA2,
  HS_REC_THETA1_REF, HS_REC_THETA2_REF,
  HS_REC_THETA1_SP, HS_REC_THETA2_SP,
  HS_REC_OMEGA1, HS_REC_OMEGA2,
  HS_REC_PA1, HS_REC_PB1, HS_REC_PA2, HS_REC_PB2,
  HS_REC_TORQUE1, HS_REC_TORQUE2,
  HS_REC_SPOOL1, HS_REC_SPOOL2,
  HS_REC_U1, HS_REC_U2,
  HS_REC_TWIST, HS_REC_TWIST_RATE, HS_REC_TWIST_EST,
  HS_REC_X_EE, HS_REC_Y_EE,
  HS_REC_X_REF, HS_REC_Y_REF,
  HS_REC_X_ENC, HS_REC_Y_ENC,
  HS_REC_DX_TWIST, HS_REC_DY_TWIST,
  HS_REC_X_CAM, HS_REC_Y_CAM,
  HS_REC_V_EE,
  HS_REC_QA1, HS_REC_QA2,
  HS_REC_QS,
  HS_REC_PS,
  HS_REC_NCOL
};

typedef struct hs_record_column {
  const char *name;        /* CSV header / MAT variable name, e.g. "theta1" */
  const char *unit;        /* "rad", "Pa", "m", ... */
  const char *description; /* one line */
} hs_record_column;

/* The column table (HS_REC_NCOL entries, in enum order). */
const hs_record_column *hs_record_columns(void);
/* Index of the column called name, or -1. */
int hs_record_column_index(const char *name);

/* One row of the record (HS_REC_NCOL values into row) of loop L's plant at time t (s) and
 * state x, with the command u_now (V or A) in its u columns and the loop's view of t
 * (references, set points, estimate, camera; hs_loop_view_at, after the sample at t).
 * supply (optional): {supply flow m^3/s, absolute supply pressure Pa} already evaluated at
 * x, else computed. The row hs_experiment_run records; for drivers that step a loop
 * themselves (the real-time runner). */
void hs_record_row(hs_loop *L, double t, const double *x, const double u_now[2],
                   const double *supply, double *row);

typedef struct hs_record {
  int ncol;                /* HS_REC_NCOL */
  long nrow;               /* rows written by the last run */
  long capacity;           /* rows allocated */
  double *data;            /* row-major: data[row * ncol + col] */
} hs_record;

typedef struct hs_summary {
  double max_twist;            /* rad, max |phi| */
  double max_twist_time;       /* s */
  double max_dev_x, max_dev_y; /* m, max |x_ee - x_ref|, max |y_ee - y_ref| over the run */
  double max_dev;              /* m, max |EE - desired| (Euclidean) */
  double max_dx_twist;         /* m, max |dx_twist| (actual minus encoder-implied EE) */
  double max_dy_twist;         /* m, max |dy_twist| */
  double peak_torque[2];       /* N m, max |D_M (pa - pb)| per joint */
  double peak_torque_time[2];  /* s */
  double torque_max[2];        /* N m, most positive hydraulic torque per joint */
  double torque_max_time[2];   /* s */
  double torque_min[2];        /* N m, most negative hydraulic torque per joint */
  double torque_min_time[2];   /* s */
  double peak_joint_speed[2];  /* rad/s, max |omega| */
  double peak_ee_speed;        /* m/s, max |v_ee| */
  double avg_ee_speed;         /* m/s, actual EE path length from motion start to the
                                  settle time (or the end of the run if it never
                                  settles) divided by that time */
  double path_length;          /* m, actual EE path length used for avg_ee_speed */
  double motion_start;         /* s, hs_traj_motion_start at the end of the run */
  double ref_duration;         /* s, duration of the reference motion (0 for jumps) */
  double ref_length;           /* m, length of the desired Cartesian path (0 joint kinds) */
  int cartesian;               /* 1: tolerances in m on the EE, 0: in rad on the joints */
  double t_reach;              /* s after motion start: first time within tolerance; -1
                                  if never */
  double t_settle;             /* s after motion start: from then on within tolerance to
                                  the end; -1 if not within tolerance at the end */
  double final_error_pos;      /* m, |EE - final desired point| at the end */
  double final_error_angle[2]; /* rad, theta_i - final reference_i at the end */
  long ik_failures;            /* controller samples whose modified set point was
                                  unreachable (previous set point kept) */
  long twist_rejects;          /* camera samples rejected by control.twist_limit */
  double rms_path_error;       /* m, RMS of |EE - desired| over the record rows from motion
                                  start to the end of the run */
  double max_twist_deflection; /* m, max |(dx_twist, dy_twist)| (Euclidean) */
  /* Hydraulics, sampled at every controller sample (and the final state), not only at the
   * record rows: */
  double min_chamber_pressure; /* Pa ABSOLUTE, lowest of pa1, pb1, pa2, pb2 (cavitation
                                  margin: 0 is vacuum) */
  double min_chamber_pressure_time; /* s */
  double peak_spool;           /* -, max |spool| of either valve (1 = rated stroke) */
  double peak_supply_flow;     /* m^3/s, max of the total flow drawn from the supply port */
  double hydraulic_energy;     /* J, integral of (p_s - p_t) Q_s dt, Q_s the supply flow of
                                  both valves (trapezoid rule between samples) */
  long steps;                  /* integrator steps taken: RK4 steps, or CVODE's internal
                                  steps */
  double sim_time;             /* s, simulated time; real-time factor = sim_time / wall
                                  time measured by the caller */
  double wall_time;            /* s, wall time of the run; 0 unless the caller sets it
                                  (hs_experiment_summary cannot know it) */
  int substeps_max;            /* RK4 with solver.substeps auto: most substeps per step
                                  (1 = none were needed) */
  long steps_subdivided;       /* RK4: steps taken in substeps */
  long steps_rejected;         /* DOPRI5, Rosenbrock-W: trial steps rejected by the error
                                  test (0 for the other methods) */
  long jacobians;              /* Rosenbrock-W and CVODE BDF: Jacobian evaluations */
  long rhs_evals;              /* adaptive methods: derivative evaluations, the
                                  Jacobians' included (0 for RK4) */
  /* A deboning cycle's results (NaN for other trajectories; metrics.h): */
  double cut_max_error;        /* m, max |EE - desired| during the cuts, every cycle */
  double cut_rms_error;        /* m, RMS of |EE - desired| during the cuts */
  double cycles_late;          /* -, cycles not back within 1 mm of home at the end of their
                                  period */
  /* Chatter at standstill (the reference at rest for HS_STANDSTILL_REST_S; NaN if it never
   * is; hs_record_standstill): */
  double standstill_cmd_rms[2];  /* V or A, RMS of each valve command about its mean */
  double standstill_supply_flow; /* m^3/s, mean flow drawn from the supply */
  hs_sim_method method;          /* the integrator the run stepped with (solver.method, with
                                    auto resolved to ab3 or heun) */
} hs_summary;

typedef struct hs_experiment hs_experiment; /* opaque */

/* The paper-000 line WITH set-point modification on the compliant column
 * (= preset "line-compensated"). */
void hs_experiment_params_default(hs_experiment_params *p);

/* Built-in scenarios: "line-compensated", "line-conventional", "arm-step", "rig-p1",
 * "rig-p2", "rig-p3", "rig-exp-p1", "rig-exp-p2", "rig-exp-p3", "line-damped" (the list
 * is hs_experiment_preset_names()), and "default" (hs_experiment_params_default; not in
 * the list, which names each scenario once). Returns HS_OK or HS_EINVAL for an unknown
 * name. */
int hs_experiment_preset(const char *name, hs_experiment_params *out);
/* Names of the presets (NULL-terminated) and a one-line description of each. */
const char *const *hs_experiment_preset_names(void);
const char *hs_experiment_preset_description(const char *name);

/* Motion-control schemes (docs/control.md): "pd", "paper000", "damped", "ff", "shaped",
 * "precomp", "lqg", "full". Applying one sets its keys on top of any move (the presets
 * line-ff, ..., line-full are line-optimal with the scheme). HS_EINVAL if unknown. */
int hs_experiment_apply_scheme(const char *name, hs_experiment_params *p);
const char *const *hs_experiment_scheme_names(void); /* NULL-terminated */
const char *hs_experiment_scheme_description(const char *name);

/* Validates everything, builds model, sensors, controller, trajectory, sim and the full
 * record. *out is NULL on error. */
int hs_experiment_create(const hs_experiment_params *p, hs_experiment **out, hs_error *err);
void hs_experiment_free(hs_experiment **e); /* NULL-safe; sets *e = NULL */

/* Runs the whole duration. On HS_EDIVERGED (or any failure) the record holds the rows
 * up to the failure. */
int hs_experiment_run(hs_experiment *e, hs_error *err);

const hs_record *hs_experiment_record(const hs_experiment *e);
const hs_model *hs_experiment_model(const hs_experiment *e);
const hs_traj *hs_experiment_traj(const hs_experiment *e);
const hs_experiment_params *hs_experiment_get_params(const hs_experiment *e);
/* The cycle's learning, payload estimate and schedule after the last run (loop.h); -1 if
 * the scenario has none of them. */
int hs_experiment_learn_info(const hs_experiment *e, hs_loop_learn_info *info);
/* Final state of the last run (model->nx entries). */
const double *hs_experiment_state(const hs_experiment *e);

/* Progress callback: called after every record row with the simulated time and the
 * run's duration (s); a non-zero return stops the run with that code. For a display;
 * it must be cheap (it runs inside the simulation loop). */
typedef int (*hs_progress_fn)(void *ctx, double t, double duration);
void hs_experiment_set_progress(hs_experiment *e, hs_progress_fn fn, void *ctx);

/* Per-sample hook: called at every controller sample, after the controller, with the time
 * (s), the true plant state and the commands u (V or A) held until the next sample. For
 * tools that replay a run's inputs elsewhere (the FMU round-trip test); it must change
 * nothing. NULL removes it. */
typedef void (*hs_sample_fn)(void *ctx, double t, const double *x, const double u[2]);
void hs_experiment_set_sample_hook(hs_experiment *e, hs_sample_fn fn, void *ctx);

/* The closed loop under control.evaluation continuous as one ODE y' = f(t, y) for an
 * outside integrator (SciPy's solve_ivp through the Python package, a benchmark): y is
 * the plant state followed by the controller's states, exactly as hs_experiment_run
 * integrates it. _size: the length of y, or -1 when the experiment is not continuous or
 * has an instrument that is sampled by nature (camera rate or latency, noise: its hold is
 * not a function of y). _init: the run's initial y (the plant at rest, the controller's
 * states without a derivative kick); it resets the instruments and the controller.
 * _rhs: y' at (t, y); 0 ok, else the derivative's code. Not thread-safe on one e. */
int hs_experiment_closed_loop_size(const hs_experiment *e);
int hs_experiment_closed_loop_init(hs_experiment *e, double *y0);
int hs_experiment_closed_loop_rhs(hs_experiment *e, double t, const double *y, double *ydot);

/* Your own controller in the loop (loop.h): fn is called at every controller sample with
 * what the instruments read and the reference, and its command replaces the built-in
 * controller's (HS_LOOP_USER_REPLACE) or is added to it (HS_LOOP_USER_ADD). Records,
 * summary and metrics are the run's as for a built-in controller. NULL removes it.
 * HS_EINVAL under continuous evaluation. */
int hs_experiment_set_controller(hs_experiment *e, hs_loop_controller_fn fn, void *ctx,
                                 hs_loop_user_mode mode, hs_error *err);

/* Summary of the last run, computed from the record (and the trajectory for the final
 * target). */
void hs_experiment_summary(const hs_experiment *e, hs_summary *s);

#ifdef __cplusplus
}
#endif
#endif
