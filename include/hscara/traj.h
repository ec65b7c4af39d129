/* hscara traj: reference trajectories.
 *
 * Kinds:
 *   joint step      theta_ref = from for t < t0, to for t >= t0 (both joints)
 *   joint square    on the selected joint(s): centre - span/2 before t0, then a square
 *                   wave that starts HIGH at t0: centre + span/2 for the first half
 *                   period, centre - span/2 for the second, ... (rig: span 18 deg,
 *                   0.2 Hz); unselected joints stay at centre
 *   line            Cartesian straight line start -> end in the fixed frame, starting
 *                   at t0, duration T = length / speed (speed = AVERAGE speed), with a
 *                   time scaling s(tau), tau = (t - t0)/T in [0, 1]
 *   waypoints       straight segments through point[0..count-1]; each segment uses
 *                   line.speed / line.scaling / line.accel_fraction, and the arm dwells
 *                   waypoints.dwell seconds at each intermediate point
 *   table           joint references from a CSV time table (timetable.h: t_s, theta1_rad,
 *                   theta2_rad), interpolated linearly (theta_rate = the segment's slope)
 *                   or held; times are simulation times (start_time is not used); the
 *                   table is read by the experiment at creation (hs_traj_init_table)
 *   cycle           the deboning cycle (cycle.c): parts ride a conveyor; in every period
 *                   pitch / conveyor speed the knife leaves home at rest, meets the next
 *                   part at the station with the conveyor's velocity, cuts a line of the
 *                   given length and time in the conveyor's frame while the part moves,
 *                   and returns home to rest; count periods in a row
 * Time scalings (rest to rest, s(0) = 0, s(1) = 1, s'(0) = s'(1) = 0):
 *   trapezoid   constant acceleration over the first and last fa T, cruise between;
 *               peak speed = average / (1 - fa)
 *   scurve      the trapezoid with each velocity ramp replaced by a cubic smoothstep
 *               v = v_peak (3 u^2 - 2 u^3), u = ramp time fraction: acceleration is
 *               continuous (zero at the ends of each ramp), jerk finite; same peak speed
 *               v_peak = average / (1 - fa) (the smoothstep ramp covers the same
 *               distance as the linear one)
 *   quintic     s = 10 tau^3 - 15 tau^4 + 6 tau^5 (minimum-jerk rest-to-rest):
 *               peak speed = 1.875 average
 *   optimal     the jerk-limited minimum-time profile of plan.h, planned per segment from
 *               the plant's limits when the experiment is created (hs_traj_prepare), run
 *               stretched in time by line.margin; line.speed must then be 0 (unset)
 * Input shaping (shaper.h), any Cartesian scaling: each segment's normalised profile
 * sigma(t) in [0, 1] is replaced by sum A_i sigma(t - t_i). The path stays the same line
 * (a convex combination of points of one segment); the segment lasts t_n longer. With
 * shaper.along_path the delays follow the mode's frequency at the pose the unshaped
 * profile has reached, t_i w_0 / w(sigma(t)) (a time-varying shaper; the frequency
 * is tabulated along each segment at 17 points).
 * Joint set points of Cartesian trajectories are the IK (configured elbow) of the
 * desired point relative to joint 1 at zero twist, D - A0; their rates are J^-1 v.
 * For joint trajectories the desired point is the FK image A0 + fk(theta_ref).
 * Every Cartesian point of the path is checked at init (each segment sampled at 1000
 * points plus its end points): an unreachable one is an input error (HS_EUNREACHABLE)
 * whose message names the point in metres. */
#ifndef HSCARA_TRAJ_H
#define HSCARA_TRAJ_H

#include "hscara/analysis.h"
#include "hscara/arm.h"
#include "hscara/common.h"
#include "hscara/plan.h"
#include "hscara/shaper.h"
#include "hscara/timetable.h"

#ifdef __cplusplus
extern "C" {
#endif

#define HS_TRAJ_MAX_WAYPOINTS 32

typedef enum hs_traj_kind {
  HS_TRAJ_JOINT_STEP = 0,
  HS_TRAJ_JOINT_SQUARE = 1,
  HS_TRAJ_LINE = 2,
  HS_TRAJ_WAYPOINTS = 3,
  HS_TRAJ_TABLE = 4,
  HS_TRAJ_CYCLE = 5
} hs_traj_kind;

typedef enum hs_time_scaling {
  HS_SCALING_TRAPEZOID = 0,
  HS_SCALING_SCURVE = 1,
  HS_SCALING_QUINTIC = 2,
  HS_SCALING_OPTIMAL = 3
} hs_time_scaling;

typedef struct hs_traj_step_params {
  double from[2];          /* rad, joint 1 and 2 set points before the step */
  double to[2];            /* rad, after */
} hs_traj_step_params;

typedef struct hs_traj_square_params {
  double span;             /* rad, peak-to-peak amplitude (18 deg on the rig) */
  double frequency;        /* Hz (0.2 on the rig) */
  double centre[2];        /* rad, mean set point of joint 1 and 2 */
  int joints;              /* bit mask of the joints that move: 1 = joint 1, 2 = joint 2,
                              3 = both */
} hs_traj_square_params;

typedef struct hs_traj_line_params {
  double start[2];         /* m, first point in the fixed frame */
  double end[2];           /* m, last point in the fixed frame */
  double speed;            /* m/s, AVERAGE speed = length / duration */
  hs_time_scaling scaling; /* velocity profile */
  double accel_fraction;   /* -, trapezoid/scurve: fraction of the duration spent in each
                              of the acceleration and deceleration ramps, (0, 0.5] */
  /* scaling optimal (plan.h): */
  double margin;           /* -, >= 1: the move takes margin times the minimum time (1.2) */
  double jerk_limit;       /* m/s^3, path jerk limit; 0 = none */
  double torque_fraction;  /* -, (0, 1]: share of the stall torque the plan may use (1) */
  double flow_fraction;    /* -, (0, 1]: share of the valve's full-opening flow (1) */
} hs_traj_line_params;

typedef struct hs_traj_waypoint_params {
  int count;                                /* number of points, 2..HS_TRAJ_MAX_WAYPOINTS */
  double point[HS_TRAJ_MAX_WAYPOINTS][2];   /* m, fixed frame */
  double dwell;                             /* s, rest at each intermediate point */
} hs_traj_waypoint_params;

typedef struct hs_traj_table_params {
  char file[HS_PATH_MAX];  /* CSV: t_s, theta1_rad, theta2_rad (kind table) */
  hs_interp interpolation; /* linear or hold between rows */
} hs_traj_table_params;

typedef struct hs_traj_shaper_params {
  hs_shaper_kind kind;     /* none, zv, zvd, ei */
  int from_model;          /* 1: frequency and damping of the column's twist mode from the
                              model at the first segment's start pose (damping.h: joint 1
                              with its PD loop); 0: frequency and damping below */
  double frequency;        /* Hz, design frequency when from_model = 0 */
  double damping;          /* -, design damping ratio when from_model = 0 */
  double ei_vtol;          /* -, EI: residual vibration at the design point (0.05) */
  int along_path;          /* 1: re-evaluate the mode along the path (from_model only) */
} hs_traj_shaper_params;

typedef struct hs_traj_cycle_params {
  double station[2];       /* m, fixed frame: where the knife meets each part */
  double home[2];          /* m, fixed frame: where the knife rests between cuts */
  double conveyor_direction; /* rad, direction of the conveyor's motion, fixed frame */
  double conveyor_speed;   /* m/s, > 0 */
  double pitch;            /* m, distance between parts: the period is pitch / speed */
  double cut_length;       /* m, length of the cut in the conveyor's frame */
  double cut_time;         /* s, duration of the cut */
  double cut_direction;    /* rad, direction of the cut in the conveyor's frame, from the
                              conveyor's direction of motion (-pi/2: across, to the right) */
  double cut_force;        /* N, cutting force on the knife along the cut, opposing it */
  double approach_share;   /* -, (0, 1): share of the time outside the cut spent reaching the
                              part (the rest returns home) */
  int count;               /* -, parts cut in a row (cycles) */
  char payload_file[HS_PATH_MAX]; /* CSV of t_s, payload_mass_kg: the plant's payload in
                              each cycle is the table's value (held) at the cycle's start;
                              "" = plant.arm.payload_mass_kg throughout. The controller is
                              not told (its belief: control.model.plant.arm.*) */
} hs_traj_cycle_params;

typedef struct hs_traj_params {
  hs_traj_kind kind;
  double start_time;       /* s, t0: the step, the first square edge, the start of motion */
  int elbow;               /* +1: theta2 >= 0 IK branch, -1: theta2 <= 0 */
  hs_traj_step_params step;
  hs_traj_square_params square;
  hs_traj_line_params line;          /* also speed/scaling of waypoint segments */
  hs_traj_waypoint_params waypoints;
  hs_traj_table_params table;
  hs_traj_shaper_params shaper;      /* Cartesian kinds (line, waypoints) */
  hs_traj_cycle_params cycle;
} hs_traj_params;

#define HS_TRAJ_MODE_POINTS 17

/* Derived, immutable. */
typedef struct hs_traj {
  hs_traj_params p;
  const hs_arm *arm;       /* kinematics (not owned) */
  double a0[2];            /* m, joint 1 at zero twist */
  int cartesian;           /* 1 for line and waypoints */
  int nseg;                /* Cartesian segments */
  double seg_start[HS_TRAJ_MAX_WAYPOINTS];    /* s, start time of each segment */
  double seg_duration[HS_TRAJ_MAX_WAYPOINTS]; /* s */
  double seg_length[HS_TRAJ_MAX_WAYPOINTS];   /* m */
  double length;           /* m, total Cartesian path length (0 for joint kinds) */
  double end_time;         /* s, when the reference comes to its final rest (square: inf) */
  const hs_timetable *table; /* kind table: the joint references (not owned) */
  /* scaling optimal and shaping (hs_traj_prepare): */
  int prepared;            /* 0 until hs_traj_prepare when the trajectory needs the model */
  double seg_base[HS_TRAJ_MAX_WAYPOINTS];     /* s, unshaped duration of each segment */
  hs_double_s seg_profile[HS_TRAJ_MAX_WAYPOINTS]; /* optimal: the planned profile */
  double seg_tmin[HS_TRAJ_MAX_WAYPOINTS];     /* s, optimal: minimum time (jerk-limited) */
  double seg_ttopp[HS_TRAJ_MAX_WAYPOINTS];    /* s, optimal: acceleration-limited bound */
  hs_shaper shaper;        /* kind none: a unit impulse */
  double seg_mode[HS_TRAJ_MAX_WAYPOINTS][HS_TRAJ_MODE_POINTS]; /* rad/s, along_path: the
                              mode's frequency at sigma = j / 16 of each segment */
  double shaper_stretch;   /* -, along_path: largest w_0 / w along the path */
  /* cycle (cycle.c): */
  double cycle_period;     /* s */
  double cycle_t_approach, cycle_t_return; /* s */
  double cycle_e_conv[2], cycle_e_cut[2];  /* -, unit vectors: conveyor motion, cut */
  double cycle_poly[2][2][6]; /* m, per phase (approach, return) and axis: quintic
                                 coefficients in the phase's local time */
} hs_traj;

/* The reference at one instant. */
typedef struct hs_traj_point {
  double theta[2];         /* rad, joint set points */
  double theta_rate[2];    /* rad/s (0 for steps and square waves, which jump) */
  double pos[2];           /* m, desired EE in the fixed frame */
  double vel[2];           /* m/s */
  double acc[2];           /* m/s^2 (0 for joint kinds) */
  double theta_acc[2];     /* rad/s^2 */
} hs_traj_point;

/* A memo for hs_traj_eval_cached, owned by its caller (one per thread): the kinematics
 * of the last point (the IK of a desired point, the FK of joint set points), which a
 * reference repeats while it rests before, between and after its moves. Zero it (= {0})
 * before the first use and whenever tr changes. */
typedef struct hs_traj_cache {
  int tag;                 /* 0: empty */
  double key[6];
  hs_traj_point pt;
  /* s: the reference rests at pt for every t in [rest_from, rest_until) (empty when
   * equal): before the start, after the end, a step's or a square wave's level; a call
   * inside it returns pt without evaluating anything */
  double rest_from, rest_until;
} hs_traj_cache;

void hs_traj_params_default(hs_traj_params *p);
/* Validates p (messages name the key: "traj.line.speed = -1 m/s: ..."), computes the
 * timing and checks the whole path is reachable. */
int hs_traj_init(hs_traj *tr, const hs_traj_params *p, const hs_arm *arm, hs_error *err);
/* The same with the table of kind table (2 value columns, rad; it must outlive tr). */
int hs_traj_init_table(hs_traj *tr, const hs_traj_params *p, const hs_arm *arm,
                       const hs_timetable *table, hs_error *err);

/* What needs the plant: the plan of every segment (scaling optimal) and the shaper's
 * mode (shaper.from_model), using joint 1's PD loop pd for the mode. A no-op for other
 * trajectories. Messages name the keys and, for an infeasible plan, the point. */
int hs_traj_prepare(hs_traj *tr, const struct hs_model *m, const hs_j1_pd *pd,
                    hs_error *err);
/* 1 if hs_traj_prepare must be called before hs_traj_eval. */
int hs_traj_needs_prepare(const hs_traj *tr);

/* Reference at time t. Returns HS_OK, or HS_EUNREACHABLE if IK fails (impossible after
 * a successful init; then out holds the last path point's values it could compute),
 * HS_EINVAL before hs_traj_prepare where it is needed. */
int hs_traj_eval(const hs_traj *tr, double t, hs_traj_point *out);
/* The same, bit for bit, reusing c's point where the reference is where it was at the
 * last call (c may be NULL: no memo). */
int hs_traj_eval_cached(const hs_traj *tr, hs_traj_cache *c, double t, hs_traj_point *out);
/* The reference before any motion: the step's `from`, the square wave's low level
 * (centre - span/2 on the selected joints), the path's first point. The experiment
 * starts the arm at rest there by default. */
int hs_traj_eval_initial(const hs_traj *tr, hs_traj_point *out);
/* Start of the last motion before t_end, from which settling times are measured: the
 * step time, the last square-wave edge at or before t_end, or t0 of a path. */
double hs_traj_motion_start(const hs_traj *tr, double t_end);

/* Time scaling at tau in [0, 1] (clamped): s and ds/dtau. fa: accel fraction. */
void hs_time_scaling_eval(hs_time_scaling kind, double fa, double tau, double *s, double *ds);
/* The same with d2s/dtau2 (dds may not be NULL). Not for optimal (see plan.h). */
void hs_time_scaling_eval2(hs_time_scaling kind, double fa, double tau, double *s, double *ds,
                           double *dds);

/* Cycle: start and end (s) of the cut of cycle k (0-based); 0 if k is a cycle, else -1. */
int hs_traj_cycle_cut(const hs_traj *tr, int k, double *t0, double *t1);
/* Cycle: the part's reference frame at t: the knife's desired position relative to the
 * station point carried by the conveyor, i.e. pos - v_c (t - t_meet_k) e_conv - station,
 * expressed along (e_conv, e_conv rotated by +90 deg); only meaningful during a cut. */
void hs_traj_cycle_part_frame(const hs_traj *tr, int k, double t, const double pos[2],
                              double rel[2]);

const char *hs_traj_kind_name(hs_traj_kind k);
int hs_traj_kind_parse(const char *s, hs_traj_kind *out);  /* "step" "square" "line" "waypoints"
                                                             "table" "cycle" */
const char *hs_time_scaling_name(hs_time_scaling k);
int hs_time_scaling_parse(const char *s, hs_time_scaling *out); /* "trapezoid" "scurve" "quintic" "optimal" */

#ifdef __cplusplus
}
#endif
#endif
