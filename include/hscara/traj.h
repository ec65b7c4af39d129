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
 * Joint set points of Cartesian trajectories are the IK (configured elbow) of the
 * desired point relative to joint 1 at zero twist, D - A0; their rates are J^-1 v.
 * For joint trajectories the desired point is the FK image A0 + fk(theta_ref).
 * Every Cartesian point of the path is checked at init (each segment sampled at 1000
 * points plus its end points): an unreachable one is an input error (HS_EUNREACHABLE)
 * whose message names the point in metres. */
#ifndef HSCARA_TRAJ_H
#define HSCARA_TRAJ_H

#include "hscara/arm.h"
#include "hscara/common.h"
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
  HS_TRAJ_TABLE = 4
} hs_traj_kind;

typedef enum hs_time_scaling {
  HS_SCALING_TRAPEZOID = 0,
  HS_SCALING_SCURVE = 1,
  HS_SCALING_QUINTIC = 2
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

typedef struct hs_traj_params {
  hs_traj_kind kind;
  double start_time;       /* s, t0: the step, the first square edge, the start of motion */
  int elbow;               /* +1: theta2 >= 0 IK branch, -1: theta2 <= 0 */
  hs_traj_step_params step;
  hs_traj_square_params square;
  hs_traj_line_params line;          /* also speed/scaling of waypoint segments */
  hs_traj_waypoint_params waypoints;
  hs_traj_table_params table;
} hs_traj_params;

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
} hs_traj;

/* The reference at one instant. */
typedef struct hs_traj_point {
  double theta[2];         /* rad, joint set points */
  double theta_rate[2];    /* rad/s (0 for steps and square waves, which jump) */
  double pos[2];           /* m, desired EE in the fixed frame */
  double vel[2];           /* m/s */
} hs_traj_point;

void hs_traj_params_default(hs_traj_params *p);
/* Validates p (messages name the key: "traj.line.speed = -1 m/s: ..."), computes the
 * timing and checks the whole path is reachable. */
int hs_traj_init(hs_traj *tr, const hs_traj_params *p, const hs_arm *arm, hs_error *err);
/* The same with the table of kind table (2 value columns, rad; it must outlive tr). */
int hs_traj_init_table(hs_traj *tr, const hs_traj_params *p, const hs_arm *arm,
                       const hs_timetable *table, hs_error *err);
/* Reference at time t. Returns HS_OK, or HS_EUNREACHABLE if IK fails (impossible after
 * a successful init; then out holds the last path point's values it could compute). */
int hs_traj_eval(const hs_traj *tr, double t, hs_traj_point *out);
/* The reference before any motion: the step's `from`, the square wave's low level
 * (centre - span/2 on the selected joints), the path's first point. The experiment
 * starts the arm at rest there by default. */
int hs_traj_eval_initial(const hs_traj *tr, hs_traj_point *out);
/* Start of the last motion before t_end, from which settling times are measured: the
 * step time, the last square-wave edge at or before t_end, or t0 of a path. */
double hs_traj_motion_start(const hs_traj *tr, double t_end);

/* Time scaling at tau in [0, 1] (clamped): s and ds/dtau. fa: accel fraction. */
void hs_time_scaling_eval(hs_time_scaling kind, double fa, double tau, double *s, double *ds);

const char *hs_traj_kind_name(hs_traj_kind k);
int hs_traj_kind_parse(const char *s, hs_traj_kind *out);  /* "step" "square" "line" "waypoints"
                                                             "table" */
const char *hs_time_scaling_name(hs_time_scaling k);
int hs_time_scaling_parse(const char *s, hs_time_scaling *out); /* "trapezoid" "scurve" "quintic" */

#ifdef __cplusplus
}
#endif
#endif
