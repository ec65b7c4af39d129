/* Built-in scenario presets (papers 000 and 001). Every experiment shares the plant of
 * hs_plant_params_default (one physical parameter set, docs/parameters.md); a preset
 * changes only what the papers vary between experiments: supply pressure, load,
 * controller gains, trajectory, compensation on or off, and for the rig's "experiment"
 * variants the effects paper 001 sec. V names as missing from its own simulation
 * (friction, return-line pressure, potentiometer noise). Calibrated values name the
 * published result they were fitted to. */
#include <math.h>
#include <string.h>

#include "hscara/experiment.h"

/* Paper 000's line: 0.47 m from x = 0.3963 m to x = 0.7563 m. The y coordinates were lost
 * in the PDF extraction; dy = sqrt(0.47^2 - 0.36^2) = 0.302159 m. Among the reachable
 * pairs with the line running down and to the right (y0 from 0.2 to 0.8 m scanned), the
 * start y0 = 0.7 m (end y = 0.397841 m) is the one whose twist deflections match paper
 * 000's Figs. 16-17 under conventional control (R9.conv: 82 mm in x, 94 mm in y): the
 * deflection is the twist times the EE's distance from the column axis, split between x
 * and y by where the EE is. Both ends are 0.80-0.86 m from joint 1, joint 1 stays within
 * [-3, 26] deg and joint 2 within [60, 74] deg, clear of the stops. */
#define LINE_X0 0.3963
#define LINE_X1 0.7563
#define LINE_Y0 0.7
#define LINE_LEN 0.47

static void base_params(hs_experiment_params *p) {
  memset(p, 0, sizeof *p);
  hs_plant_params_default(&p->plant);
  hs_control_params_default(&p->control);
  hs_sense_params_default(&p->sense);
  hs_traj_params_default(&p->traj);
  p->solver.dt = 1e-5;
  /* auto: AB3 (one derivative call a step) where the plant's modes allow it, Heun (two)
   * where they do not. At the papers' 10 us every built-in scenario's end-effector path
   * is within 1e-4 mm of RK4's under both (AB3 at most 2.8e-6 mm, Heun 5e-5 mm;
   * tests/test_default_method.c). A scenario that failed that would set rk4 here. */
  p->solver.method = HS_METHOD_AUTO;
  p->solver.duration = 0.5;
  p->solver.output_interval = 1e-3;
  p->initial_from_traj = 1;
  p->settle_tol_pos = 2e-3;
  p->settle_tol_angle = 0.5 * HS_DEG;
}

/* The robot's joint controller: PD on both joints (paper 000 sec. 2e uses PD; paper 001's
 * eq. (16) PID with the integral switched off). Gains fitted to paper 001 Fig. 4 (R4, R5)
 * by Nelder-Mead on the nine published torque features, then joint 2's gain raised from
 * the fit's 0.75 to 1.5 V/rad so that the step settles within 0.8 s (the paper's
 * "less than 2 % error"); the same gains serve paper 000's line, which the paper tuned
 * "by trial and error" and does not report. */
static void robot_gains(hs_experiment_params *p) {
  p->control.joint[0].kp = 18.0;  /* V/rad */
  p->control.joint[0].td = 0.042; /* s */
  p->control.joint[1].kp = 1.5;   /* V/rad: the light outer link needs a low gain */
  p->control.joint[1].td = 0.05;  /* s */
  for (int i = 0; i < 2; ++i) {
    p->control.joint[i].ti = 0.0;
    p->control.joint[i].deriv_filter_n = 10.0;
  }
}

static void line_params(hs_experiment_params *p, hs_setpoint_mode mode) {
  base_params(p);
  /* compliant column (plant default: W4x13, welded base, modal model), 20.7 MPa */
  p->plant.supply_pressure = 20.7e6;
  p->control.mode = mode;
  robot_gains(p);
  p->plant.arm.payload_mass = 5.0; /* paper 000 sec. 4 */
  p->control.sample_period = 0.0;    /* every 10 us step, like the 20-sim model */
  double dy = sqrt(LINE_LEN * LINE_LEN - (LINE_X1 - LINE_X0) * (LINE_X1 - LINE_X0));
  p->traj.kind = HS_TRAJ_LINE;
  p->traj.start_time = 0.02;
  p->traj.elbow = 1;
  p->traj.line.start[0] = LINE_X0;
  p->traj.line.start[1] = LINE_Y0;
  p->traj.line.end[0] = LINE_X1;
  p->traj.line.end[1] = LINE_Y0 - dy;
  /* 5.5 m/s AVERAGE set-point speed (paper 000 sec. 4): T = 0.47/5.5 = 85.5 ms */
  p->traj.line.speed = 5.5;
  p->traj.line.scaling = HS_SCALING_QUINTIC;
  p->traj.line.accel_fraction = 0.25;
  /* long enough for the column's ~3.5 Hz twist mode to ring down (R10 compares the
   * settling times), tolerance 5 mm on the end effector */
  p->solver.duration = 1.5;
  p->settle_tol_pos = 5e-3;
}

static void arm_step_params(hs_experiment_params *p) {
  base_params(p);
  p->plant.column.segments = 0; /* rigid support (paper 001) */
  p->plant.supply_pressure = 20.7e6;
  p->control.mode = HS_SETPOINT_CONVENTIONAL;
  robot_gains(p);
  /* paper 001 does not state the simulated payload ("m3, the prismatic link"): fitted
   * with the gains to R4/R5 */
  p->plant.arm.payload_mass = 2.8;
  /* step of the joint set points from IK(0.9, 0) to IK(0.5, 0.6) (elbow +1), at t = 0 */
  hs_arm arm;
  hs_arm_init(&arm, &p->plant.arm, NULL);
  const double from[2] = {0.9, 0.0}, to[2] = {0.5, 0.6};
  double a0[2];
  hs_arm_base_point(&arm, 0.0, a0);
  double lf[2] = {from[0] - a0[0], from[1] - a0[1]}, lt[2] = {to[0] - a0[0], to[1] - a0[1]};
  hs_arm_ik(&arm, lf, 1, p->traj.step.from);
  hs_arm_ik(&arm, lt, 1, p->traj.step.to);
  p->traj.kind = HS_TRAJ_JOINT_STEP;
  p->traj.start_time = 0.0;
  p->traj.elbow = 1;
  p->solver.duration = 0.8;
  p->settle_tol_angle = 0.5 * HS_DEG;
}

/* Paper 001's rig: one actuator on a rigid support at 14.9 MPa, 13 kg at the end of its
 * link, 18 deg square wave at 0.2 Hz, P-only. The plant is the rig as built: one joint
 * (plant.arm.joints = 1), one valve, one actuator; link 1 carries the 13 kg as a point
 * mass at its end (put where joint 2 would be, with no inertia of its own), and joint 2
 * is held rigid at 60 deg with everything beyond it massless but actuator 2's rotor
 * inertia (0.0025 kg m^2), which turns with link 1 as part of its load. Before the
 * one-joint plant the rig was this same arm with joint 2 moving, held at 60 deg by its
 * own P loop: joint 1's response differs from it by under 0.01 % (docs/reproduce.md).
 * The rig's link length is not published: 0.17 m
 * (13 kg at 0.17 m, 0.40 kg m^2 about the shaft) is fitted to the simulated torques of
 * R3; a 0.5 m link cannot reach 17.64 deg in 0.074 s with 395 N m even bang-bang. The
 * wave goes from 0 to 18 deg (17.64 deg = 98 % of the span is the paper's "reached"
 * level, so the settle tolerance is 0.36 deg). exp = 1 adds what paper 001 sec. V names
 * as missing from its simulation: friction, return-line pressure, potentiometer noise. */
static void rig_params(hs_experiment_params *p, double kp, int exp) {
  base_params(p);
  p->plant.column.segments = 0;
  p->plant.supply_pressure = 14.9e6;
  hs_arm_params *a = &p->plant.arm;
  a->link_length[0] = 0.17;
  a->link_cog[0] = 0.085;
  a->link_inertia[0] = a->link_mass[0] * 0.17 * 0.17 / 12.0;
  a->stator_mass[1] = 13.0;
  a->stator_inertia[1] = 0.0;
  a->link_mass[1] = 0.0;
  a->link_inertia[1] = 0.0;
  a->rotor_mass[1] = 0.0;
  a->ee_mass = 0.0;
  a->payload_mass = 0.0;
  a->joints = 1;
  a->fixed_theta2 = 60.0 * HS_DEG;
  p->control.mode = HS_SETPOINT_CONVENTIONAL;
  p->control.joint[0].kp = kp;
  p->control.joint[0].ti = 0.0;
  p->control.joint[0].td = 0.0;
  p->control.joint[1].kp = 5.0; /* V/rad: the arm's joint 2 with plant.arm.joints = 2 */
  p->control.joint[1].ti = 0.0;
  p->control.joint[1].td = 0.0;
  p->sense.angle_source = HS_ANGLE_POTENTIOMETER;
  p->sense.seed = 1;
  if (exp) {
    /* fitted to the rig's measured times R2 (the torques R3.exp are then predictions) */
    p->plant.actuator[0].viscous = 30.0;   /* N m s/rad: shaft seals and bearings */
    p->plant.actuator[0].coulomb = 5.0;    /* N m */
    p->plant.tank_pressure = 0.5e6;        /* Pa gauge: return line of a remote power unit */
    p->sense.pot_noise[0] = 1e-3;          /* rad: "relatively high" noise (sec. V) */
  }
  p->traj.kind = HS_TRAJ_JOINT_SQUARE;
  p->traj.start_time = 0.0;
  p->traj.square.span = 18.0 * HS_DEG;
  p->traj.square.frequency = 0.2;
  p->traj.square.centre[0] = 9.0 * HS_DEG;
  p->traj.square.centre[1] = 60.0 * HS_DEG;
  p->traj.square.joints = 1;
  p->solver.duration = 1.0;
  p->solver.output_interval = 1e-4;
  p->settle_tol_angle = 0.36 * HS_DEG;
}

/* ---- motion-control schemes (motion.h, plan.h, shaper.h), each a set of keys on top of a
 * move; the same for every move so that the comparison is on one plant ---- */

/* flow feed-forward with the PD acting on the tracking error (derivative on the error: the
 * feed-forward supplies the motion, the loops only correct it) */
static void scheme_ff(hs_experiment_params *p) {
  for (int i = 0; i < 2; ++i) {
    p->control.motion.ff_gain[i] = 1.0;
    p->control.joint[i].deriv_weight = 1.0;
  }
}

/* the LQG takes over joint 1's feedback: its design model holds the sampled PD, but a PD
 * at paper 000's gains crosses over at ~70 Hz next to the hydraulic resonance and leaves
 * the loop at valve 1 with 3.5 dB and 27 deg at 10 us (docs/control.md 9), which no gain
 * added to it recovers; the LQR's own position and rate feedback on the end effector, its
 * state from the Kalman filter with loop-transfer recovery, keeps >= 6 dB and 45 deg at
 * every period up to 2 ms */
static void scheme_lqg(hs_experiment_params *p) {
  p->control.motion.damping.enabled = 1;
  p->control.joint[0].kp = 0.0;
  p->control.joint[0].td = 0.0;
}

/* what a robot would have: a PSD camera at 500 Hz with 2 ms delay and 0.05 mm noise, used
 * for the slow correction of the model's twist estimate only (0.2 Hz, a twentieth of the
 * ~4 Hz twist mode) */
static void scheme_camera(hs_experiment_params *p) {
  p->sense.camera_rate = 500.0;
  p->sense.camera_latency = 2e-3;
  p->sense.camera_noise = 5e-5;
  p->control.motion.camera_crossover = 0.2;
}

static const char *const k_schemes[] = {"pd",      "paper000", "damped", "ff", "shaped",
                                        "precomp", "lqg",      "full",   NULL};
static const char *const k_scheme_desc[] = {
    "conventional PD joint control",
    "paper 000's set-point modification from the camera (twist gain 1)",
    "the twist estimate fed back with gain -1 through a 50 ms low-pass (line-damped)",
    "PD + flow feed-forward from the inverse dynamics (derivative on the error)",
    "PD on a ZVD-shaped reference at the model's twist mode",
    "PD + flow feed-forward + modal twist pre-compensation of joint 1",
    "PD on joint 2, joint 1 by the twist-damping LQG (LQR, Kalman filter, the period's)",
    "feed-forward + pre-compensated LQG damping + camera correction of the twist estimate",
};

const char *const *hs_experiment_scheme_names(void) { return k_schemes; }

const char *hs_experiment_scheme_description(const char *name) {
  for (int i = 0; k_schemes[i]; ++i)
    if (name && strcmp(name, k_schemes[i]) == 0) return k_scheme_desc[i];
  return NULL;
}

int hs_experiment_apply_scheme(const char *name, hs_experiment_params *p) {
  if (!name) return HS_EINVAL;
  if (strcmp(name, "pd") == 0) {
    p->control.mode = HS_SETPOINT_CONVENTIONAL;
  } else if (strcmp(name, "paper000") == 0) {
    p->control.mode = HS_SETPOINT_COMPENSATED;
    p->control.twist_gain = 1.0;
    p->control.twist_filter_time = 0.0;
  } else if (strcmp(name, "damped") == 0) {
    p->control.mode = HS_SETPOINT_COMPENSATED;
    p->control.twist_gain = -1.0;
    p->control.twist_filter_time = 0.05;
  } else if (strcmp(name, "ff") == 0) {
    scheme_ff(p);
  } else if (strcmp(name, "shaped") == 0) {
    p->traj.shaper.kind = HS_SHAPER_ZVD;
    p->traj.shaper.from_model = 1;
  } else if (strcmp(name, "precomp") == 0) {
    scheme_ff(p);
    p->control.motion.precomp = HS_PRECOMP_MODAL;
  } else if (strcmp(name, "lqg") == 0) {
    scheme_lqg(p);
  } else if (strcmp(name, "full") == 0) {
    scheme_ff(p);
    scheme_lqg(p);
    scheme_camera(p);
  } else {
    return HS_EINVAL;
  }
  return HS_OK;
}

/* Paper 000's line as fast as the plant allows: the planner's minimum time (plan.h) x 1.2,
 * PD control; settling tolerance 1 mm (the goal of docs/control.md). */
static void line_optimal_params(hs_experiment_params *p) {
  line_params(p, HS_SETPOINT_CONVENTIONAL);
  p->traj.line.scaling = HS_SCALING_OPTIMAL;
  p->traj.line.speed = 0.0;
  p->settle_tol_pos = 1e-3;
}

/* The deboning cycle (traj.h, cycle.c) on the line's plant: 5 parts at 100 parts/min,
 * PD control; 0.3 s after the last part for the ring-down, tolerance 1 mm. */
static void deboning_params(hs_experiment_params *p) {
  line_params(p, HS_SETPOINT_CONVENTIONAL);
  p->traj.kind = HS_TRAJ_CYCLE;
  p->traj.start_time = 0.02;
  p->solver.duration = 0.02 + p->traj.cycle.count * p->traj.cycle.pitch /
                                  p->traj.cycle.conveyor_speed + 0.3;
  p->settle_tol_pos = 1e-3;
}

typedef struct preset {
  const char *name;
  const char *description;
} preset;

static const char *const k_names[] = {"line-compensated", "line-conventional", "arm-step",
                                      "rig-p1",           "rig-p2",            "rig-p3",
                                      "rig-exp-p1",       "rig-exp-p2",        "rig-exp-p3",
                                      "line-damped",      "line-optimal",      "line-ff",
                                      "line-shaped",      "line-precomp",      "line-lqg",
                                      "line-full",        "deboning-pd",       "deboning",
                                      NULL};
static const char *const k_desc[] = {
    "paper 000: 0.47 m line at 5.5 m/s average on the compliant column, PD with set-point "
    "modification",
    "paper 000: the same line with conventional PD joint control (no compensation)",
    "paper 001: rigid support, 20.7 MPa, joint step from IK(0.9, 0) to IK(0.5, 0.6) m, PD",
    "paper 001 rig: 14.9 MPa, 13 kg on a 0.17 m link, 18 deg 0.2 Hz square wave, low P gain",
    "paper 001 rig: medium P gain",
    "paper 001 rig: high P gain",
    "paper 001 rig as measured: low P gain with friction, return pressure, noisy pot",
    "paper 001 rig as measured: medium P gain",
    "paper 001 rig as measured: high P gain",
    "beyond paper 000: the line with the twist estimate fed back with gain -1 through a "
    "50 ms low-pass, which damps the column (docs/findings.md 1)",
    "paper 000's line at the planner's minimum time x 1.2 (jerk-limited), PD control",
    "the planned line with flow feed-forward from the inverse dynamics",
    "the planned line with a ZVD shaper at the model's twist mode",
    "the planned line with feed-forward and modal twist pre-compensation",
    "the planned line with active twist damping (LQG from the model)",
    "the planned line: feed-forward, pre-compensated LQG damping, camera correction",
    "deboning cycle, 5 parts at 100 parts/min on a 0.5 m/s conveyor, PD control",
    "deboning cycle with feed-forward, LQG damping and camera correction (docs/control.md)",
};

/* Rig P gains (V/rad), low < medium < high: each fitted to the simulated time to reach
 * 17.64 deg of R1 (0.217, 0.077, 0.074 s). The two higher gains come out nearly equal
 * because the published times nearly are. */
static const double k_rig_kp[3] = {4.65, 10.09, 10.2};

const char *const *hs_experiment_preset_names(void) { return k_names; }

const char *hs_experiment_preset_description(const char *name) {
  for (int i = 0; k_names[i]; ++i)
    if (name && strcmp(name, k_names[i]) == 0) return k_desc[i];
  return NULL;
}

int hs_experiment_preset(const char *name, hs_experiment_params *out) {
  if (!name) return HS_EINVAL;
  if (strcmp(name, "default") == 0) hs_experiment_params_default(out);
  else if (strcmp(name, "line-compensated") == 0) line_params(out, HS_SETPOINT_COMPENSATED);
  else if (strcmp(name, "line-conventional") == 0) line_params(out, HS_SETPOINT_CONVENTIONAL);
  else if (strcmp(name, "arm-step") == 0) arm_step_params(out);
  else if (strcmp(name, "line-damped") == 0) {
    /* the set-point modification machinery with the sign reversed (g = -1) and the
     * estimate low-passed at 50 ms: joint 1 moves with the twist and the actuator's
     * reaction then damps the column instead of driving it (docs/findings.md 1) */
    line_params(out, HS_SETPOINT_COMPENSATED);
    out->control.twist_gain = -1.0;
    out->control.twist_filter_time = 0.05;
  }
  else if (strcmp(name, "line-optimal") == 0) line_optimal_params(out);
  else if (strncmp(name, "line-", 5) == 0 && hs_experiment_preset_description(name) &&
           hs_experiment_scheme_description(name + 5)) {
    line_optimal_params(out);
    hs_experiment_apply_scheme(name + 5, out);
  }
  else if (strcmp(name, "deboning-pd") == 0) deboning_params(out);
  else if (strcmp(name, "deboning") == 0) {
    deboning_params(out);
    hs_experiment_apply_scheme("full", out);
  }
  else if (strncmp(name, "rig-p", 5) == 0 && name[5] >= '1' && name[5] <= '3' && !name[6])
    rig_params(out, k_rig_kp[name[5] - '1'], 0);
  else if (strncmp(name, "rig-exp-p", 9) == 0 && name[9] >= '1' && name[9] <= '3' && !name[10])
    rig_params(out, k_rig_kp[name[9] - '1'], 1);
  else return HS_EINVAL;
  return HS_OK;
}

void hs_experiment_params_default(hs_experiment_params *p) {
  line_params(p, HS_SETPOINT_COMPENSATED);
}
