/* hscara plan: the shortest rest-to-rest time scaling of a straight Cartesian segment that
 * the plant can follow, and the check of a time scaling against the same limits.
 *
 * Path: p(s) = p0 + s e, s in [0, L], e the unit direction in the fixed frame; joints
 * theta(s) = IK(p(s) - A0) on the configured elbow branch. With theta' = dtheta/ds and
 * theta'' = d2theta/ds2 (J theta' = e and J theta'' = -(dJ/ds) theta', J the arm's
 * Jacobian), joint speeds are theta' sdot and joint accelerations theta' sddot + theta''
 * sdot^2, so the torque that moves the arm (rigid-base inverse dynamics, hs_arm_dynamics)
 * is affine in (sddot, sdot^2):
 *     T_net(s) = M theta' sddot + (M theta'' + h(theta, theta')) sdot^2 = a(s) sddot + b(s) x
 * (Bobrow, Dubowsky & Gibson, Int. J. Robotics Research 4(3), 1985; Shin & McKay, IEEE
 * Trans. Automatic Control 30(6), 1985). With joint 1 on the column axis (base radius 0)
 * the arm's motion in absolute angles needs the same torques whatever the column's twist:
 * the column only carries actuator 1's reaction, so these are the torques of a move whose
 * end effector stays on the path in the fixed frame.
 *
 * Limits, per joint j, at every point of the path (x = sdot^2, w = theta_j' sdot):
 *   torque  |T_hyd| <= f_T D_M (p_s - p_t),  T_hyd = T_net + sigma w + Tc sign(w)
 *   flow    |Q| <= f_Q Q_r sqrt((p_s - p_t - sign(Q) p_L) / dp_r),
 *           Q = D_M w + C_L p_L, p_L = T_hyd / D_M: the valve at full opening passes the
 *           flow that the motion and the cross-port leak need at the load pressure (steady
 *           state of a symmetric, critically lapped valve: Merritt, Hydraulic Control
 *           Systems, Wiley 1967, sec. 5.2). This is the joint speed limit at the load.
 *   stops   theta_j inside actuator j's stops; for joint 1 on a compliant column the angle
 *           relative to the twisted column top, theta_1 + T_net1 / k_col, because a
 *           controller that keeps the end effector on the path takes up the twist
 *           phi = -T_net1 / k_col (quasi-static) with joint 1.
 * For given (s, x) every limit is an interval of sddot; their intersection [lo, hi] is
 * empty above the maximum velocity curve.
 *
 * Acceleration-limited optimum (TOPP-RA: Pham & Pham, A new approach to time-optimal
 * path parameterization based on reachability analysis, IEEE Trans. Robotics 34(3), 2018):
 * on N equal intervals with x_i = sdot^2 at s_i and sddot = u_i constant on interval i,
 * x_{i+1} = x_i + 2 (L/N) u_i. A backward pass computes the controllable sets [0, X_i]
 * (the largest x_i from which rest at s = L is still reachable within the limits), a
 * forward pass takes the largest admissible u_i that keeps x_{i+1} controllable. Here u is
 * scalar, so the per-step linear programs of the paper are interval intersections, which
 * also admits the flow limit's square root exactly. The result is the time no time
 * scaling within these limits can beat (to O(1/N)); it is bang-bang in the binding limit.
 *
 * The move that is executed is jerk-limited: a double-S (seven-phase) profile s(t) with
 * peak path speed v, path acceleration a and path jerk J (Biagiotti & Melchiorri,
 * Trajectory Planning for Automatic Machines and Robots, Springer 2008, sec. 3.4), with J
 * the jerk limit and (v, a) the pair of least duration for which every sample of the
 * profile lies inside [lo, hi] at its (s, x). J = 0 means no jerk limit (the trapezoidal
 * profile of sec. 3.2.2). Its duration is the minimum time T_min that the planner reports;
 * a move executes it stretched in time by the margin m >= 1, s(t / m), which leaves the
 * feedback 1 - 1/m^2 of the binding limit's acceleration share. */
#ifndef HSCARA_PLAN_H
#define HSCARA_PLAN_H

#include "hscara/arm.h"
#include "hscara/common.h"
#include "hscara/plant.h"

#ifdef __cplusplus
extern "C" {
#endif

/* A binding limit is coded kind * 4 + joint * 2 + (upper side ? 1 : 0). */
enum hs_limit_kind {
  HS_LIMIT_NONE = 0,   /* nothing binds (unbounded, cannot happen on a real plant) */
  HS_LIMIT_TORQUE = 1, /* stall torque f_T D_M (p_s - p_t) */
  HS_LIMIT_FLOW = 2,   /* valve flow at the load pressure */
  HS_LIMIT_STOP = 3    /* actuator stop (joint 1: with the column's twist) */
};
#define HS_LIMIT_CODE(kind, joint, upper) ((kind) * 4 + (joint) * 2 + ((upper) ? 1 : 0))
#define HS_LIMIT_KIND(code) ((code) / 4)
#define HS_LIMIT_JOINT(code) (((code) / 2) % 2)
#define HS_LIMIT_UPPER(code) ((code) % 2)
/* "torque joint 1 (+)", "valve flow joint 2 (-)", "stop joint 1 (+)" into buf. */
void hs_limit_describe(int code, char *buf, size_t n);

typedef struct hs_plan_config {
  double torque_fraction; /* -, f_T in (0, 1]: share of the stall torque the plan may use */
  double flow_fraction;   /* -, f_Q in (0, 1]: share of the valve's full-opening flow */
  double jerk;            /* m/s^3, path jerk limit J; 0 = none (trapezoid) */
  int intervals;          /* -, N of TOPP-RA; 0 = 1000 */
} hs_plan_config;

/* The plant's limits as the planner uses them (derived from the model, immutable). */
typedef struct hs_plan_limits {
  const hs_arm *arm;        /* not owned */
  int elbow;                /* IK branch of the path */
  double a0[2];             /* m, joint 1 at zero twist */
  double torque_max[2];     /* N m, f_T D_M (p_s - p_t) */
  double dm[2];             /* m^3/rad */
  double p_avail;           /* Pa, p_s - p_t */
  double q_coef[2];         /* m^3/(s Pa^0.5), f_Q Q_r / sqrt(dp_r) */
  double leak[2];           /* m^3/(s Pa), laminar cross-port leak C_L */
  double viscous[2];        /* N m s/rad */
  double coulomb[2];        /* N m */
  double angle_min[2], angle_max[2]; /* rad, stops */
  double k_col;             /* N m/rad, column static stiffness; 0 = rigid support */
} hs_plan_limits;

int hs_plan_limits_init(hs_plan_limits *l, const hs_model *m, int elbow,
                        const hs_plan_config *c, hs_error *err);

/* Kinematic and dynamic coefficients of the path at one s. */
typedef struct hs_path_point {
  double s;                 /* m */
  double pos[2];            /* m, fixed frame */
  double theta[2];          /* rad */
  double dtheta[2];         /* rad/m, theta' */
  double ddtheta[2];        /* rad/m^2, theta'' */
  double a[2], b[2];        /* N m s^2/m and N m s^2/m^2: T_net = a sddot + b sdot^2 */
} hs_path_point;

/* Coefficients at s on the segment p0 + s e (e unit). HS_EUNREACHABLE off the workspace,
 * HS_EINVAL at a singular pose (stretched or folded arm). */
int hs_plan_path_point(const hs_plan_limits *l, const double p0[2], const double e[2], double s,
                       hs_path_point *pp);

/* Admissible path accelerations at (pp, x = sdot^2 >= 0): [lo, hi] and the limit codes
 * that set each end. Returns 1 if the interval is non-empty, 0 if it is empty. */
int hs_plan_interval(const hs_plan_limits *l, const hs_path_point *pp, double x, double *lo,
                     double *hi, int *bind_lo, int *bind_hi);

/* Admissible interval of a generic path at grid point i (position s, x = sdot^2): the
 * callback of hs_toppra. Returns 1 if non-empty. */
typedef int (*hs_interval_fn)(void *ctx, int i, double x, double *lo, double *hi, int *bind_lo,
                              int *bind_hi);

/* TOPP-RA on n intervals of a path of length L. Fills x[n + 1] (sdot^2 at the grid
 * points, x[0] = x[n] = 0), bind[n] (the limit that sets u_i: while the profile brakes to
 * reach rest, the limit that bounds the deceleration ahead), mvc[n + 1] (the
 * maximum velocity curve, sdot^2), and *time (s). Scratch: xc[n + 1] (controllable
 * upper bounds). HS_EINVAL if no feasible profile exists (message names the grid point). */
int hs_toppra(hs_interval_fn f, void *ctx, double length, int n, double *x, int *bind,
              double *mvc, double *xc, double *time, hs_error *err);

/* Double-S (jerk-limited) rest-to-rest profile over length L (Biagiotti & Melchiorri sec.
 * 3.4, v0 = v1 = 0). v, a, j are the limits asked for; j = 0 gives the trapezoid. The
 * limits actually reached (v_lim <= v, a_lim <= a) follow from L. */
typedef struct hs_double_s {
  double length;            /* m */
  double v, a, j;           /* asked: m/s, m/s^2, m/s^3 (j = 0: no jerk limit) */
  double tj, ta, tv;        /* s: jerk phase, acceleration phase (incl. jerk phases), cruise */
  double v_lim, a_lim;      /* reached peak speed and acceleration */
  double duration;          /* s, 2 ta + tv */
} hs_double_s;

void hs_double_s_init(hs_double_s *d, double length, double v, double a, double j);
/* s (m), sdot (m/s), sddot (m/s^2) at t in [0, duration] (clamped). */
void hs_double_s_eval(const hs_double_s *d, double t, double *s, double *sd, double *sdd);

#define HS_PLAN_MAX_RUNS 24

/* One binding stretch of the acceleration-limited optimum. */
typedef struct hs_plan_run {
  double s0, s1;            /* m along the segment */
  int bind;                 /* limit code */
} hs_plan_run;

typedef struct hs_segment_plan {
  double p0[2], p1[2];      /* m, fixed frame */
  double length;            /* m */
  double t_topp;            /* s, acceleration-limited minimum (TOPP-RA) */
  int nruns;                /* binding stretches of the TOPP-RA profile */
  hs_plan_run runs[HS_PLAN_MAX_RUNS];
  int runs_truncated;       /* 1 if there were more than HS_PLAN_MAX_RUNS */
  double peak_speed_topp;   /* m/s */
  hs_double_s profile;      /* the jerk-limited minimum-time profile (unstretched) */
  double t_min;             /* s, profile.duration */
  double slack;             /* -, smallest relative distance of the profile's samples
                               from [lo, hi] (0 = on a limit) */
  int bind_profile;         /* limit code closest to binding on the profile */
  double bind_profile_s;    /* m, where */
} hs_segment_plan;

/* Plans one segment p0 -> p1. HS_EUNREACHABLE / HS_EINVAL with a message naming the point
 * if the path leaves the workspace or its stops, or if no motion is possible. */
int hs_plan_segment(const hs_plan_limits *l, const hs_plan_config *c, const double p0[2],
                    const double p1[2], hs_segment_plan *out, hs_error *err);

/* Largest relative violation of the limits by the profile stretched by margin m, sampled
 * at n points: max over samples of (sddot - hi)/scale or (lo - sddot)/scale, scale the
 * path acceleration scale |lo| + |hi| (< 0: inside). where/bind: sample s and limit code. */
double hs_plan_check_profile(const hs_plan_limits *l, const double p0[2], const double p1[2],
                             const hs_double_s *d, double m, int n, double *where, int *bind);

void hs_plan_config_default(hs_plan_config *c);

/* What a given reference demands of the plant, sampled at n + 1 times over [t0, t1]:
 * the hydraulic torques (inverse dynamics of the reference's joint accelerations plus
 * friction), the load flows D_M w + C_L p_L, the twist a compensated move takes up. */
struct hs_traj;
typedef struct hs_plan_demand {
  double torque_ratio[2];   /* -, max |T_hyd| / torque_max */
  double torque_time[2];    /* s, where */
  double flow_ratio[2];     /* -, max |Q| / (the valve's full-opening flow at that load
                               pressure); inf where the load pressure exceeds p_s - p_t */
  double flow_time[2];      /* s */
  double supply_needed;     /* Pa gauge: the least supply pressure with which both torque and
                               flow fit (this valve, this D_M, f_T = f_Q = 1) */
  double rated_flow_needed[2]; /* m^3/s: the valve size (rated flow at rated_dp) with which
                               the flow fits at this supply; inf if the torque does not */
  double twist_max;         /* rad, max |T_net1| / k_col (0 on a rigid support) */
  double stop_margin[2];    /* rad, least distance of the joint (joint 1 with the twist) to
                               its stops; < 0: beyond a stop */
} hs_plan_demand;
int hs_plan_demand_traj(const hs_plan_limits *l, const struct hs_model *m,
                        const struct hs_traj *tr, double t0, double t1, int n,
                        hs_plan_demand *out);

#ifdef __cplusplus
}
#endif
#endif
