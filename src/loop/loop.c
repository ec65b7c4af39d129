/* The closed loop assembled once: model, trajectory, instruments, controllers and the
 * scenario's time tables, and one controller sample (instruments -> reference ->
 * controller -> valve commands) for every driver. See loop.h. */
#include "hscara/loop.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/cascade.h"
#include "hscara/dob.h"
#include "hscara/timetable.h"
#include "adapt.h"
#include "learn.h"

struct hs_loop {
  hs_experiment_params p;
  hs_loop_inputs inputs;
  hs_model *m;           /* the plant the integrator sees */
  hs_model *mb;          /* the controller's model of it (control.model.*): what the
                            planner, feed-forward, observers, LQR and IK are built from;
                            == m (not owned twice) when the controller knows the plant */
  hs_traj traj;
  hs_traj_cache traj_memo; /* the reference's kinematics while it rests */
  hs_timetable ref_table;  /* traj.kind table: joint references, read at create */
  hs_timetable cmd_table;  /* control.mode open_loop: valve commands, read at create */
  hs_sensors sens;
  int have_sens;
  hs_twist_sensor tws;   /* optional twist sensor at the column top */
  hs_motion *motion;     /* feed-forward, pre-compensation, damping (motion.h); NULL = none */
  hs_dob *dob;           /* disturbance observer, pressure loop (dob.h); NULL = none */
  hs_cascade *casc;      /* torque cascade in absolute angles (cascade.h); NULL = none */
  hs_learn *learn;       /* cycle learning, payload estimate and schedule (learn.h); NULL = none */
  hs_adapt *adapt;       /* knife force sensor, load cell (adapt.h); NULL = none */
  hs_controller ctl;
  double h;              /* s, controller sample period */
  int ctl_every;         /* integration steps per sample */
  double theta0[2];      /* rad, initial joint angles */
  hs_sense_out sense;    /* last sensor readings */
  double a0[2];          /* m, joint 1 at zero twist */
  /* Conventional control never reads the camera; an ideal camera (no frame rate,
   * latency or noise) then only fills the record's x_cam, y_cam with the EE at the last
   * sample. Its FK (three sincos per sample) is left to the record, from the joint
   * coordinates kept here: the same function of the same numbers, bit-identical */
  int cam_lazy;
  double cam_q[3];
  /* Compensated control with exact instruments: the camera sees R(phi) (A0 + fk(theta))
   * of the very joint coordinates the encoders read, so the twist estimate is phi (see
   * hs_control_input.have_twist) and the camera's FK (three sincos) and the estimate's
   * atan2 are left out of the sample; the record's x_cam, y_cam come from cam_q as under
   * cam_lazy. 1 if the plant and the controller's model have the same arm with joint 1
   * on the column axis (A0 = 0) and unequal links (C_enc != 0), sampled control, no
   * motion controller or learning that reads the camera */
  int twist_lazy;
  /* continuous evaluation: the controller in the RHS */
  hs_continuous cont;
  int nc;                /* controller states appended to the plant's */
  hs_state_info cont_states[HS_SIM_MAX_CTRL_STATES]; /* their declarations (continuous) */
  int sampler;           /* 1 if sampled sensors need the sample callback */
  /* inputs from outside */
  double ext_ref[4];     /* HS_LOOP_REFERENCES: theta1, theta2 (rad), rates (rad/s) */
  double ext_desired[2]; /* m, their forward kinematics at zero twist */
  double ext_u[2];       /* HS_LOOP_VALVES: the commands */
  /* the user's controller */
  hs_loop_controller_fn user_fn;
  void *user_ctx;
  hs_loop_user_mode user_mode;
  double ref_offset[2];  /* rad, added to the joint references */
  int hold_slow;         /* hs_loop_hold_slow_sources */
  /* control.delay_s: the commands of the last nd samples, oldest first out */
  int nd;                /* delay in samples */
  double *dq;            /* 2 nd doubles: a ring of commands */
  int dq_head;
  double twist_reading;  /* rad, the twist sensor's held reading */
  int twist_valid;       /* 1 once it has delivered a sample */
  int twist_new;         /* 1 if a new sample arrived at the last controller sample */
  /* set up at create (and by hs_loop_set_controller), read by every sample */
  int off_p[2][2];       /* chamber A, B pressure offsets in x per joint, -1 held rigid */
  int only_pid;          /* 1: nothing but the instruments and hs_controller_update (no
                            learning, load sensors, open loop, continuous control, motion
                            controller, observer, cascade or user controller) */
  int pid_fast;          /* 1: only_pid with the conventional set point, the camera left to
                            the record (cam_lazy) and no delay: loop_sample_pid */
};

const char *hs_loop_inputs_name(hs_loop_inputs in) {
  switch (in) {
  case HS_LOOP_SCENARIO: return "none";
  case HS_LOOP_REFERENCES: return "references";
  case HS_LOOP_VALVES: return "valves";
  default: return "?";
  }
}

void hs_loop_free(hs_loop **Lp) {
  if (!Lp || !*Lp) return;
  hs_loop *L = *Lp;
  if (L->have_sens) hs_sensors_free(&L->sens);
  hs_twist_sensor_free(&L->tws);
  hs_motion_free(&L->motion);
  hs_dob_free(&L->dob);
  hs_cascade_free(&L->casc);
  hs_learn_free(&L->learn);
  hs_adapt_free(&L->adapt);
  if (L->mb != L->m) hs_model_free(&L->mb);
  hs_model_free(&L->m);
  hs_timetable_free(&L->ref_table);
  hs_timetable_free(&L->cmd_table);
  free(L->dq);
  free(L);
  *Lp = NULL;
}

/* Joint angles of the reference stay inside the actuator stops (sampled over the run). */
static int check_stops(const hs_loop *L, hs_error *err) {
  const hs_model *m = L->m;
  const int n = 2000;
  double tend = L->p.solver.duration;
  /* a table's extremes are at its rows: every row is checked */
  const long rows = L->traj.table ? L->traj.table->nrows : 0;
  for (long k = 0; k <= n + 2 + rows; ++k) {
    double t = k <= n ? tend * (double)k / n
             : k == n + 1 ? L->traj.end_time
             : k == n + 2 ? L->p.traj.start_time
                          : L->traj.table->t[k - n - 3];
    if (!(t >= 0.0 && t <= tend)) continue;
    hs_traj_point tp;
    if (hs_traj_eval(&L->traj, t, &tp) != HS_OK) continue; /* reported by hs_traj_init */
    for (int i = 0; i < m->njoints; ++i) { /* a joint held rigid has no actuator */
      const hs_actuator_params *ap = &m->actuator[i].p;
      if (tp.theta[i] < ap->angle_min || tp.theta[i] > ap->angle_max)
        return hs_error_set(err, HS_EUNREACHABLE,
                            "traj: at t = %.6g s the desired point (%.6g, %.6g) m needs joint "
                            "%d at %.4g deg, outside actuator%d's stops [%.4g, %.4g] deg",
                            t, tp.pos[0], tp.pos[1], i + 1, tp.theta[i] / HS_DEG, i + 1,
                            ap->angle_min / HS_DEG, ap->angle_max / HS_DEG);
    }
  }
  return HS_OK;
}

/* The initial joint angles, inside the stops. */
static int initial_angles(hs_loop *L, hs_error *err) {
  const hs_experiment_params *p = &L->p;
  const hs_model *m = L->m;
  double *th0 = L->theta0;
  const int from_traj = p->initial_from_traj && L->inputs == HS_LOOP_SCENARIO;
  if (from_traj) {
    hs_traj_point tp;
    int rc = hs_traj_eval_initial(&L->traj, &tp);
    if (rc)
      return hs_error_set(err, rc, "traj: start point (%g, %g) m is unreachable", tp.pos[0],
                          tp.pos[1]);
    th0[0] = tp.theta[0];
    th0[1] = tp.theta[1];
  } else {
    th0[0] = p->initial_theta[0];
    th0[1] = p->initial_theta[1];
  }
  if (m->njoints < 2) th0[1] = m->arm.p.fixed_theta2; /* held there whatever is asked */
  for (int i = 0; i < m->njoints; ++i) {
    const hs_actuator_params *ap = &m->actuator[i].p;
    if (isfinite(th0[i]) && th0[i] >= ap->angle_min && th0[i] <= ap->angle_max) continue;
    if (from_traj) {
      hs_traj_point tp;
      hs_traj_eval_initial(&L->traj, &tp);
      return hs_error_set(err, HS_EUNREACHABLE,
                          "traj: start point (%.6g, %.6g) m needs joint %d at %.4g deg, outside "
                          "actuator%d's stops [%.4g, %.4g] deg", tp.pos[0], tp.pos[1], i + 1,
                          th0[i] / HS_DEG, i + 1, ap->angle_min / HS_DEG, ap->angle_max / HS_DEG);
    }
    return hs_error_set(err, HS_EINVAL,
                        "initial joint %d angle = %g rad (%.4g deg): outside actuator%d's stops "
                        "[%.4g, %.4g] deg", i + 1, th0[i], th0[i] / HS_DEG, i + 1,
                        ap->angle_min / HS_DEG, ap->angle_max / HS_DEG);
  }
  return HS_OK;
}

static int loop_cont(void *ctx, double t, const double *x, const double *xc, double u[2],
                     double *xcdot);

/* L->only_pid from what the loop holds (at create, and when a user controller comes). */
static void set_only_pid(hs_loop *L) {
  L->only_pid = L->inputs != HS_LOOP_VALVES && !L->learn && !L->adapt &&
                L->p.control.mode != HS_SETPOINT_OPEN_LOOP && !L->cont.fn && !L->motion &&
                !L->dob && !L->casc && !L->user_fn;
  L->pid_fast = L->only_pid && L->cam_lazy && L->p.control.mode == HS_SETPOINT_CONVENTIONAL &&
                !L->ctl.ext && L->nd == 0;
}

/* The process force of a deboning cycle's cuts: it opposes the knife's motion relative
 * to the part, during each cut. */
static void cycle_load(const hs_traj *tr, const hs_traj_params *tp, hs_ee_load *load) {
  memset(load, 0, sizeof *load);
  if (tp->kind != HS_TRAJ_CYCLE || !(tp->cycle.cut_force > 0.0)) return;
  load->force[0] = -tp->cycle.cut_force * tr->cycle_e_cut[0];
  load->force[1] = -tp->cycle.cut_force * tr->cycle_e_cut[1];
  load->period = tr->cycle_period;
  load->count = tp->cycle.count;
  load->ramp = 5e-3;
  hs_traj_cycle_cut(tr, 0, &load->t_on, &load->t_off);
}

/* The controller's model (control.model.*) from its parameters bp, with the cut's force
 * it assumes (load, or NULL); its errors name the keys it was given by. */
static int belief_model(const hs_plant_params *bp, const hs_ee_load *load, hs_model **out,
                        hs_error *err) {
  hs_error e = {0};
  int rc = load ? hs_model_create_loaded(bp, load, out, &e) : hs_model_create(bp, out, &e);
  if (rc)
    return hs_error_set(err, rc, "control.model (the controller's model of the plant): %s "
                        "(its keys are control.model.plant.*)", e.msg);
  return HS_OK;
}

int hs_loop_create(const hs_experiment_params *p, hs_loop_inputs inputs, hs_loop **out,
                   hs_error *err) {
  return hs_loop_create_ex(p, inputs, 0u, out, err);
}

int hs_loop_create_ex(const hs_experiment_params *p, hs_loop_inputs inputs, unsigned options,
                      hs_loop **out, hs_error *err) {
  *out = NULL;
  if (inputs != HS_LOOP_SCENARIO && inputs != HS_LOOP_REFERENCES && inputs != HS_LOOP_VALVES)
    return hs_error_set(err, HS_EINVAL, "loop: inputs = %d: must be none, references or "
                        "valves", (int)inputs);
  int rc;
  hs_loop *L = calloc(1, sizeof *L);
  if (!L) return hs_error_set(err, HS_ENOMEM, "loop: cannot allocate");
  L->p = *p;
  L->inputs = inputs;
  const double dt = p->solver.dt;
  long ctl_every = 1;
  if (p->control.sample_period > 0.0 &&
      (rc = hs_sim_steps_per(p->control.sample_period, dt, "control.sample_period_s", &ctl_every, err)))
    goto fail;
  L->ctl_every = (int)ctl_every;
  L->h = (double)ctl_every * dt;
  if (!(isfinite(p->control.delay) && p->control.delay >= 0.0 && p->control.delay <= 1.0)) {
    rc = hs_error_set(err, HS_EINVAL, "control.delay_s = %g s: must be in [0, 1]",
                      p->control.delay);
    goto fail;
  }
  if (p->control.delay > 0.0) {
    long nd = 0;
    const double r = p->control.delay / L->h;
    nd = (long)floor(r + 0.5);
    if (fabs(r - (double)nd) > 1e-6 * fmax(1.0, (double)nd)) {
      rc = hs_error_set(err, HS_EINVAL, "control.delay_s = %g s: must be a whole number of "
                        "controller sample periods (%g s)", p->control.delay, L->h);
      goto fail;
    }
    if (p->control.evaluation == HS_EVAL_CONTINUOUS) {
      rc = hs_error_set(err, HS_EINVAL, "control.delay_s = %g s: a delay of whole samples "
                        "applies to sampled control (control.evaluation = sampled)",
                        p->control.delay);
      goto fail;
    }
    L->nd = (int)nd;
    L->dq = calloc((size_t)(2 * L->nd), sizeof(double));
    if (!L->dq) {
      rc = hs_error_set(err, HS_ENOMEM, "loop: cannot allocate the command delay");
      goto fail;
    }
  }
  if ((rc = hs_model_create(&p->plant, &L->m, err))) goto fail;
  /* the controller's model: the plant with what control.model.* says differently */
  hs_plant_params bp;
  /* (a payload schedule changes the plant alone: the controller keeps its own model) */
  const int belief = hs_plant_params_overlay(&p->plant, &p->control.model.plant, &bp) > 0 ||
                     !isnan(p->control.model.cut_force) || p->traj.cycle.payload_file[0];
  L->mb = L->m;
  if (belief && (rc = belief_model(&bp, NULL, &L->mb, err))) goto fail;
  const hs_model *mb = L->mb;
  /* control.gain_displacement_m3_rad: a smaller (believed) actuator than the gains were
   * tuned for raises the velocity-loop gain kp K_q / D_M beyond its tuning, towards the
   * hydraulic resonance (line-full at 2.5e-5 m^3/rad limit-cycles at 80 Hz): the gains are
   * scaled back to it. A larger one lowers it and keeps its margins: not raised */
  for (int i = 0; L->p.control.gain_displacement > 0.0 && i < 2; ++i) {
    const double r = mb->actuator[i].p.displacement / L->p.control.gain_displacement;
    if (!(r < 1.0)) continue;
    L->p.control.joint[i].kp *= r;
    L->p.control.joint[i].velocity_ff *= r;
  }
  const hs_control_params *cp = &L->p.control;
  const int scenario = inputs == HS_LOOP_SCENARIO;
  /* input tables are read here, once: the step only interpolates them */
  if (scenario && p->traj.kind == HS_TRAJ_TABLE) {
    static const char *const names[3] = {"t_s", "theta1_rad", "theta2_rad"};
    if ((rc = hs_timetable_read(&L->ref_table, p->traj.table.file, 2, p->traj.table.interpolation,
                                "traj.table.file", names, err)))
      goto fail;
  }
  const int open_loop = p->control.mode == HS_SETPOINT_OPEN_LOOP && inputs != HS_LOOP_VALVES;
  if (open_loop && p->control.evaluation == HS_EVAL_CONTINUOUS) {
    rc = hs_error_set(err, HS_EINVAL, "control.evaluation = continuous: does not apply to "
                      "control.mode = open_loop (no controller: the table's commands are held "
                      "between samples); use sampled");
    goto fail;
  }
  if (open_loop && inputs == HS_LOOP_REFERENCES) {
    rc = hs_error_set(err, HS_EINVAL, "control.mode = open_loop: the commands come from a "
                      "table, not from joint references; use the valve-command inputs");
    goto fail;
  }
  if (open_loop) {
    static const char *const names[3] = {"t_s", "u1", "u2"};
    if ((rc = hs_timetable_read(&L->cmd_table, p->control.open_loop.file, 2,
                                p->control.open_loop.interpolation, "control.open_loop.file",
                                names, err)))
      goto fail;
  }
  hs_ee_load load, bload; /* the plant's cut force and the controller's idea of it */
  memset(&load, 0, sizeof load);
  memset(&bload, 0, sizeof bload);
  if (scenario) {
    if ((rc = hs_traj_init_table(&L->traj, &p->traj, &mb->arm, &L->ref_table, err))) goto fail;
    hs_j1_pd pd1;
    hs_pid_j1_pd(&cp->joint[0], &pd1);
    if ((rc = hs_traj_prepare(&L->traj, mb, &pd1, err))) goto fail;
    cycle_load(&L->traj, &p->traj, &load);
    /* the cut the controller feeds forward: the scenario's unless control.model says */
    hs_traj_params tb = p->traj;
    if (!isnan(p->control.model.cut_force)) tb.cycle.cut_force = p->control.model.cut_force;
    cycle_load(&L->traj, &tb, &bload);
  } else if (p->traj.kind == HS_TRAJ_CYCLE) {
    /* the cuts' force is the task's, not the controller's: it acts on the plant whatever
     * the inputs (their timing from the cycle's geometry alone) */
    if ((rc = hs_traj_init(&L->traj, &p->traj, &mb->arm, err))) goto fail;
    cycle_load(&L->traj, &p->traj, &load);
  }
  load.input = (options & HS_LOOP_FORCE_INPUT) != 0;
  if (load.count > 0 || load.input) {
    /* the model with the cuts' force (and the force input): the same plant otherwise
     * (the plan above does not depend on the load) */
    if (!belief) L->mb = NULL; /* it was L->m: not freed twice if the new one fails */
    hs_model_free(&L->m);
    if ((rc = hs_model_create_loaded(&p->plant, &load, &L->m, err))) goto fail;
    if (!belief) L->mb = L->m;
  }
  if (belief && bload.count > 0) {
    hs_model_free(&L->mb);
    if ((rc = belief_model(&bp, &bload, &L->mb, err))) goto fail;
  }
  mb = L->mb;
  L->traj.arm = &mb->arm; /* the trajectory's kinematics were a freed model's */
  double umax[2] = {mb->valve[0].command_max, mb->valve[1].command_max};
  if ((rc = hs_controller_init(&L->ctl, cp, &mb->arm, L->h, umax, err))) goto fail;
  if ((rc = hs_sensors_init(&L->sens, &p->sense, L->h, err))) goto fail;
  L->have_sens = 1;
  if ((rc = hs_twist_sensor_init(&L->tws, &p->sense, L->h, err))) goto fail;
  if (hs_motion_active(&p->control.motion) && inputs != HS_LOOP_SCENARIO) {
    rc = hs_error_set(err, HS_EINVAL, "control: feed-forward, pre-compensation and damping "
                      "(control.ff.*, control.precomp.mode, control.damping.enabled) plan from "
                      "the scenario's trajectory and cannot run on %s from outside; keep the "
                      "trajectory inside (inputs none) or switch them off",
                      inputs == HS_LOOP_VALVES ? "valve commands" : "joint references");
    goto fail;
  }
  if (scenario &&
      (rc = hs_motion_create(&p->control.motion, mb, &L->traj, &p->sense, &cp->joint[0],
                             L->h, L->nd, p->solver.duration, &L->motion, err)))
    goto fail;
  L->ctl.ext = L->motion;
  if (L->motion && p->control.evaluation == HS_EVAL_CONTINUOUS) {
    rc = hs_error_set(err, HS_EINVAL, "control.evaluation = continuous: does not apply to the "
                      "motion controllers (feed-forward, pre-compensation, damping, estimator: "
                      "sampled designs with observers at the sample period); use sampled");
    goto fail;
  }
  if (hs_dob_active(&p->control.dob) && inputs != HS_LOOP_VALVES) {
    if (p->control.evaluation == HS_EVAL_CONTINUOUS) {
      rc = hs_error_set(err, HS_EINVAL, "control.evaluation = continuous: does not apply to "
                        "the disturbance observer and pressure loop (control.dob.enabled, "
                        "control.pressure_loop.enabled: sampled filters); use sampled");
      goto fail;
    }
    if ((rc = hs_dob_create(&p->control.dob, mb, L->h, p->control.joint[0].kp, &L->dob, err)))
      goto fail;
  }
  /* the cascade plans from the scenario's own trajectory (the feed-forward's table): with
   * references or valve commands from outside it is not built (as the feed-forward) */
  if (p->control.cascade.enabled && scenario) {
    if (!L->motion || p->control.evaluation == HS_EVAL_CONTINUOUS) {
      rc = hs_error_set(err, HS_EINVAL, "control.cascade.enabled: the torque cascade is "
                        "sampled and takes its plan from the flow feed-forward (control.ff."
                        "joint1_gain, joint2_gain > 0) of the scenario's own trajectory");
      goto fail;
    }
    if ((rc = hs_cascade_create(&p->control.cascade, mb, L->h, &L->casc, err))) goto fail;
  }
  if ((rc = hs_learn_create(p, inputs, L->m, mb, &L->traj, L->motion, L->h, &L->learn, err)))
    goto fail;
  if ((rc = hs_adapt_create(p, inputs, L->m, mb, &bp, &L->traj, L->motion, L->h, &L->adapt,
                            err)))
    goto fail;
  hs_arm_base_point(&mb->arm, 0.0, L->a0);
  L->cam_lazy = !L->motion && !hs_learn_needs_camera(L->learn) && p->control.mode == HS_SETPOINT_CONVENTIONAL &&
                p->sense.camera_rate == 0.0 &&
                p->sense.camera_latency == 0.0 && p->sense.camera_noise == 0.0;
  {
    const hs_arm *pa = &L->m->arm, *ba = &mb->arm;
    L->twist_lazy = !L->motion && !hs_learn_needs_camera(L->learn) &&
                    p->control.mode == HS_SETPOINT_COMPENSATED &&
                    p->control.evaluation == HS_EVAL_SAMPLED && L->sens.ideal &&
                    pa->d[0][0] == 0.0 && pa->d[0][1] == 0.0 && ba->d[0][0] == 0.0 &&
                    ba->d[0][1] == 0.0 && pa->p.link_length[0] == ba->p.link_length[0] &&
                    pa->p.link_length[1] == ba->p.link_length[1] &&
                    pa->p.link_length[0] != pa->p.link_length[1];
  }
  if (p->control.evaluation == HS_EVAL_CONTINUOUS && inputs != HS_LOOP_VALVES) {
    L->nc = hs_controller_nstates(&L->ctl);
    L->cont.nc = L->nc;
    hs_loop_cont_state_names(L, L->cont_states, HS_SIM_MAX_CTRL_STATES);
    L->cont.states = L->cont_states;
    L->cont.fn = loop_cont;
    L->cont.ctx = L;
    L->sampler = hs_sensors_sampled(&L->sens);
  }
  for (int i = 0; i < 2; ++i) {
    L->off_p[i][0] = i < L->m->njoints ? L->m->off_pa[i] : -1;
    L->off_p[i][1] = i < L->m->njoints ? L->m->off_pb[i] : -1;
  }
  set_only_pid(L);
  if ((rc = initial_angles(L, err))) goto fail;
  if (scenario && (rc = check_stops(L, err))) goto fail;
  if (!scenario) {
    L->ext_ref[0] = L->theta0[0];
    L->ext_ref[1] = L->theta0[1];
    hs_loop_set_references(L, L->ext_ref);
  }
  *out = L;
  return HS_OK;
fail:
  hs_loop_free(&L);
  return rc;
}

const hs_model *hs_loop_model(const hs_loop *L) { return L->m; }
const hs_model *hs_loop_belief(const hs_loop *L) { return L->mb; }
const hs_traj *hs_loop_traj(const hs_loop *L) { return &L->traj; }
const hs_experiment_params *hs_loop_params(const hs_loop *L) { return &L->p; }
hs_loop_inputs hs_loop_get_inputs(const hs_loop *L) { return L->inputs; }
int hs_loop_steps_per_sample(const hs_loop *L) { return L->ctl_every; }
double hs_loop_sample_period(const hs_loop *L) { return L->h; }
int hs_loop_nc(const hs_loop *L) { return L->nc; }
const hs_continuous *hs_loop_continuous(const hs_loop *L) { return L->cont.fn ? &L->cont : NULL; }
int hs_loop_needs_sampler(const hs_loop *L) { return L->sampler; }
long hs_loop_ik_failures(const hs_loop *L) { return L->ctl.ik_failures; }
long hs_loop_twist_rejects(const hs_loop *L) { return L->ctl.twist_rejects; }

hs_ilc *hs_loop_ilc(hs_loop *L) { return hs_learn_ilc(L->learn); }

int hs_loop_learn_info_get(const hs_loop *L, hs_loop_learn_info *info) {
  memset(info, 0, sizeof *info);
  if (!L->learn) return -1;
  hs_learn_info(L->learn, info);
  return 0;
}

void hs_loop_initial_angles(const hs_loop *L, double theta[2]) {
  theta[0] = L->theta0[0];
  theta[1] = L->theta0[1];
}

void hs_loop_set_references(hs_loop *L, const double ref[4]) {
  memcpy(L->ext_ref, ref, sizeof L->ext_ref);
  double fk[2];
  hs_arm_fk(&L->mb->arm, ref[0], ref[1], fk);
  L->ext_desired[0] = L->a0[0] + fk[0];
  L->ext_desired[1] = L->a0[1] + fk[1];
}

void hs_loop_set_commands(hs_loop *L, const double u[2]) {
  L->ext_u[0] = u[0];
  L->ext_u[1] = u[1];
}

int hs_loop_set_controller(hs_loop *L, hs_loop_controller_fn fn, void *ctx,
                           hs_loop_user_mode mode, hs_error *err) {
  if (fn && L->inputs == HS_LOOP_VALVES)
    return hs_error_set(err, HS_EINVAL, "loop: a user controller needs the loop closed "
                        "inside (the valve commands come from outside here)");
  if (fn && L->cont.fn)
    return hs_error_set(err, HS_EINVAL, "loop: a user controller is sampled; "
                        "control.evaluation = continuous does not apply to it");
  if (fn && mode != HS_LOOP_USER_REPLACE && mode != HS_LOOP_USER_ADD)
    return hs_error_set(err, HS_EINVAL, "loop: user controller mode = %d: must be replace "
                        "(0) or add (1)", (int)mode);
  L->user_fn = fn;
  L->user_ctx = ctx;
  L->user_mode = mode;
  set_only_pid(L);
  return HS_OK;
}

void hs_loop_reset(hs_loop *L) {
  hs_sensors_reset(&L->sens);
  hs_controller_reset(&L->ctl);
  hs_twist_sensor_reset(&L->tws);
  if (L->motion) hs_motion_reset(L->motion);
  if (L->dob) hs_dob_reset(L->dob);
  if (L->casc) hs_cascade_reset(L->casc);
  memset(&L->sense, 0, sizeof L->sense);
  L->twist_reading = 0.0;
  L->twist_valid = 0;
  L->twist_new = 0;
  if (L->nd) memset(L->dq, 0, sizeof(double) * 2u * (size_t)L->nd);
  L->dq_head = 0;
  if (L->learn) hs_learn_reset(L->learn);
  if (L->adapt) hs_adapt_reset(L->adapt);
}

/* The reference at t: the scenario's trajectory, or the one given from outside; in *tp,
 * or (returned) the trajectory memo's own point while the reference rests there. */
static inline __attribute__((always_inline)) const hs_traj_point *
reference_at_rest(const hs_loop *L, double t) {
  const hs_traj_cache *c = &L->traj_memo;
  if (L->inputs == HS_LOOP_SCENARIO && t >= c->rest_from && t < c->rest_until &&
      L->ref_offset[0] == 0.0 && L->ref_offset[1] == 0.0)
    return &c->pt; /* what hs_traj_eval_cached would copy out */
  return NULL;
}

static const hs_traj_point *reference(hs_loop *L, double t, hs_traj_point *tp) {
  const hs_traj_point *rest = reference_at_rest(L, t);
  if (rest) return rest;
  if (L->inputs == HS_LOOP_SCENARIO) {
    hs_traj_eval_cached(&L->traj, &L->traj_memo, t, tp); /* reachable: checked at create */
  } else {
    memset(tp, 0, sizeof *tp);
    for (int i = 0; i < 2; ++i) {
      tp->theta[i] = L->ext_ref[i];
      tp->theta_rate[i] = L->ext_ref[2 + i];
      tp->pos[i] = L->ext_desired[i];
    }
  }
  if (L->ref_offset[0] != 0.0 || L->ref_offset[1] != 0.0) {
    tp->theta[0] += L->ref_offset[0];
    tp->theta[1] += L->ref_offset[1];
  }
  return tp;
}

/* The controller's input at (t, x): the instruments sampled now (sampled: advances
 * their clocks and noise, into L->sense) or read continuously (pure, into *so). ee_fk
 * (optional): {EE in the fixed frame, fk of the joint angles} already computed at x.
 * need_ee 2 (L->twist_lazy): the EE only if the twist is beyond +-pi (else the twist
 * estimate's value goes to the controller, have_twist). */
static void loop_input(hs_loop *L, double t, const double *x, int sample, int need_ee,
                       const double *ee_fk, hs_sense_out *so, hs_control_input *in) {
  const hs_model *m = L->m;
  double q[3], qd[3], ee[2] = {0.0, 0.0}, fk[2] = {0.0, 0.0}, pa[2], pb[2];
  hs_model_coords(m, x, q, qd);
  const int twist_id = need_ee == 2 && sample && fabs(q[0]) < HS_PI;
  if (twist_id) need_ee = 0;
  if (need_ee && ee_fk) {
    memcpy(ee, ee_fk, sizeof ee);
    memcpy(fk, ee_fk + 2, sizeof fk);
  } else if (need_ee) {
    hs_arm_ee_fixed_fk(&m->arm, q, qd, ee, NULL, fk);
  }
  /* the sample's joint coordinates, for a record that computes the camera's reading
   * itself (cam_lazy, twist_lazy: the same function of the same numbers) */
  if (sample && (!need_ee || L->twist_lazy)) memcpy(L->cam_q, q, sizeof q);
  if (sample) {
    for (int i = 0; i < 2; ++i) { /* NaN for a joint held rigid */
      pa[i] = L->off_p[i][0] >= 0 ? x[L->off_p[i][0]] : NAN; /* hs_model_chamber_pressure */
      pb[i] = L->off_p[i][1] >= 0 ? x[L->off_p[i][1]] : NAN;
    }
    const double cam[2] = {so->ee_camera[0], so->ee_camera[1]};
    const int cam_valid = so->camera_valid;
    hs_sensors_sample(&L->sens, t, q + 1, ee, pa, pb, so);
    if (L->hold_slow && hs_loop_camera_sampled(L)) {
      so->ee_camera[0] = cam[0];
      so->ee_camera[1] = cam[1];
      so->camera_valid = cam_valid;
      so->camera_new = 0;
    }
  } else {
    hs_sensors_read(&L->sens, q + 1, ee, so);
  }
  hs_traj_point buf;
  const hs_traj_point *tp = reference(L, t, &buf);
  for (int i = 0; i < 2; ++i) {
    in->theta[i] = so->theta[i];
    in->ee_camera[i] = so->ee_camera[i];
    in->desired[i] = tp->pos[i];
    in->theta_ref[i] = tp->theta[i];
    in->theta_ref_rate[i] = tp->theta_rate[i];
  }
  in->camera_valid = so->camera_valid;
  /* exact encoders: the controller's FK of them is the one just computed */
  in->have_theta_fk = need_ee && so->theta[0] == q[1] && so->theta[1] == q[2];
  in->theta_fk[0] = fk[0];
  in->theta_fk[1] = fk[1];
  in->have_twist = twist_id;
  in->twist = q[0];
}

/* The user's controller at this sample; u holds the built-in command (ADD) on entry. */
static int user_sample(hs_loop *L, double t, const hs_control_input *in, double u[2]) {
  const hs_model *m = L->mb; /* what the controller knows */
  hs_loop_io io;
  memset(&io, 0, sizeof io);
  io.t = t;
  io.h = L->h;
  io.sense = &L->sense;
  io.twist_sensor = L->twist_reading;
  io.twist_sensor_valid = L->twist_valid;
  io.model = m;
  const int add = L->user_mode == HS_LOOP_USER_ADD;
  for (int i = 0; i < 2; ++i) {
    io.theta_ref[i] = in->theta_ref[i];
    io.theta_ref_rate[i] = in->theta_ref_rate[i];
    io.desired[i] = in->desired[i];
    io.u_builtin[i] = add ? u[i] : 0.0;
    io.command_max[i] = m->valve[i].command_max;
  }
  double uu[2] = {0.0, 0.0};
  int rc = L->user_fn(L->user_ctx, &io, uu);
  if (rc) return rc;
  for (int i = 0; i < 2; ++i) {
    double v = add ? u[i] + uu[i] : uu[i];
    const double cm = io.command_max[i];
    u[i] = v > cm ? cm : (v < -cm ? -cm : v);
    L->ctl.u[i] = u[i];
  }
  if (!add) {
    L->ctl.setpoint[0] = in->theta_ref[0];
    L->ctl.setpoint[1] = in->theta_ref[1];
  }
  return 0;
}

/* The disturbance observer and the pressure loop on this sample's instruments (dob.h):
 * before the controller (cmd = NULL) the estimate and the motion controller's correction,
 * after it (cmd = u) the commands added to the built-in one. */
static void dob_sample(hs_loop *L, double t, const hs_control_input *in, double *cmd) {
  hs_dob_plan plan;
  if (L->motion) {
    hs_motion_planned_load_pressure(L->motion, plan.pl);
    plan.phi = hs_motion_twist_planned(L->motion);
    plan.theta1 = hs_motion_planned_theta1(L->motion);
  }
  const hs_dob_plan *pp = L->motion ? &plan : NULL;
  if (!cmd) {
    hs_dob_observe(L->dob, t, in->theta, L->sense.pa, L->sense.pb, pp);
    double dth, dpl;
    hs_dob_twist_correction(L->dob, &dth, &dpl);
    if (L->motion) hs_motion_set_correction(L->motion, dth, dpl);
    return;
  }
  hs_dob_command(L->dob, L->sense.pa, L->sense.pb, pp, cmd);
  L->ctl.u[0] = cmd[0];
  L->ctl.u[1] = cmd[1];
}

/* The torque cascade on this sample's instruments and the motion controller's plan and
 * twist estimate (cascade.h): added to the feed-forward's command. */
static void cascade_sample(hs_loop *L, const hs_control_input *in, double u[2]) {
  hs_cascade_input ci;
  for (int i = 0; i < 2; ++i) {
    ci.theta[i] = in->theta[i];
    ci.pa[i] = L->sense.pa[i];
    ci.pb[i] = L->sense.pb[i];
    ci.ref[i] = in->theta_ref[i];
    ci.ref_rate[i] = in->theta_ref_rate[i];
  }
  /* psi = theta_1 + phi: the column-top twist sensor's reading where one is fitted (the
   * sum is then the arm's absolute angle whatever the column does, up to the sensor's
   * latency); otherwise the motion controller's estimate, whose quasi-static part
   * -D_M p_L/k_col closes a loop of gain J w_o^2/k_col through the cascade's own torque */
  ci.phi_hat = L->p.sense.twist_rate > 0.0 ? (L->twist_valid ? L->twist_reading : 0.0)
                                           : hs_motion_twist_estimate(L->motion);
  ci.plan_theta[0] = hs_motion_planned_theta1(L->motion);
  ci.plan_theta[1] = in->theta_ref[1];
  hs_motion_planned_load_pressure(L->motion, ci.plan_pl);
  hs_cascade_command(L->casc, &ci, u);
  L->ctl.u[0] = u[0];
  L->ctl.u[1] = u[1];
}

/* The sample of a conventional PID loop (L->pid_fast): what loop_input (sampled, the
 * camera left to the record) and hs_controller_update (the conventional set point, no
 * motion controller) come to when nothing else is in the loop, in one function: the same
 * operations on the same numbers in the same order, without the general path's tests
 * and copies. A joint held rigid has no valve: its command is 0 (as hs_loop_sample sets
 * it on the general path). */
__attribute__((noinline)) static int
loop_sample_pid(hs_loop *L, double t, const double *x, double u[2]) {
  const hs_model *m = L->m;
  double q[3], qd[3], pa[2], pb[2];
  const double ee[2] = {0.0, 0.0};
  hs_model_coords(m, x, q, qd);
  memcpy(L->cam_q, q, sizeof q);
  for (int i = 0; i < 2; ++i) {
    pa[i] = L->off_p[i][0] >= 0 ? x[L->off_p[i][0]] : NAN;
    pb[i] = L->off_p[i][1] >= 0 ? x[L->off_p[i][1]] : NAN;
  }
  hs_sensors_sample(&L->sens, t, q + 1, ee, pa, pb, &L->sense);
  hs_traj_point buf;
  const hs_traj_point *tp = reference_at_rest(L, t);
  if (!tp) tp = reference(L, t, &buf);
  hs_controller *c = &L->ctl;
  c->setpoint[0] = tp->theta[0];
  c->setpoint[1] = tp->theta[1];
  c->have_setpoint = 1;
  const int nj = m->njoints;
  c->u[0] = u[0] = hs_pid_update(&c->pid[0], c->setpoint[0], tp->theta_rate[0], L->sense.theta[0]);
  c->u[1] = u[1] = nj > 1 ? hs_pid_update(&c->pid[1], c->setpoint[1], tp->theta_rate[1],
                                          L->sense.theta[1])
                          : 0.0;
  return 0;
}

__attribute__((noinline)) static int loop_sample_now(hs_loop *L, double t, const double *x,
                                                   double u[2]) {
  if (L->inputs == HS_LOOP_VALVES) {
    u[0] = L->ext_u[0];
    u[1] = L->ext_u[1];
    L->ctl.u[0] = u[0];
    L->ctl.u[1] = u[1];
    return 0;
  }
  hs_control_input in;
  /* a user controller sees the camera's reading (L->sense) */
  const int need_ee = L->user_fn ? 1 : L->cam_lazy ? 0 : L->twist_lazy ? 2 : 1;
  loop_input(L, t, x, 1, need_ee, NULL, &L->sense, &in);
  if (L->only_pid) { /* what the tests below come to when none of them holds */
    hs_controller_update(&L->ctl, &in, u);
    return 0;
  }
  if (L->learn) hs_learn_sample(L->learn, t, &L->sense, &in, L->ref_offset);
  if (L->adapt) hs_adapt_sample(L->adapt, t);
  if (L->p.control.mode == HS_SETPOINT_OPEN_LOOP) {
    /* no loop: the table's command goes to the valves (which saturate it themselves);
     * the set-point columns show the reference no loop tracks */
    hs_timetable_eval(&L->cmd_table, t, u, NULL);
    for (int i = 0; i < 2; ++i) {
      L->ctl.u[i] = u[i];
      L->ctl.setpoint[i] = in.theta_ref[i];
    }
    return 0;
  }
  if (L->cont.fn) {
    /* continuous control: this is the sensors' sample; the law runs in the RHS */
    hs_controller_cont_sample(&L->ctl, &in, x + L->m->nx);
    return 0;
  }
  if (L->motion || L->user_fn) {
    /* the twist sensor, for the motion controller's estimator and the user's controller */
    double q[3], qd[3];
    hs_model_coords(L->m, x, q, qd);
    if (!L->hold_slow)
      L->twist_new = hs_twist_sensor_sample(&L->tws, t, q[0], &L->twist_reading, &L->twist_valid);
    else
      L->twist_new = 0;
  }
  if (L->user_fn && L->user_mode == HS_LOOP_USER_REPLACE) return user_sample(L, t, &in, u);
  if (L->motion) {
    /* the motion controller's observers see this sample's instruments and twist */
    hs_motion_sample ms = {t, L->sense.camera_new, {0, 0}, {0, 0}, 0.0, 0};
    for (int i = 0; i < 2; ++i) {
      ms.pa[i] = L->sense.pa[i];
      ms.pb[i] = L->sense.pb[i];
    }
    ms.twist_sensor = L->twist_reading;
    ms.twist_new = L->twist_new;
    hs_motion_observe(L->motion, &ms);
    hs_motion_set_loop_offset(L->motion, L->ref_offset[0]);
  }
  if (L->dob) dob_sample(L, t, &in, NULL);
  hs_controller_update(&L->ctl, &in, u);
  if (L->dob) dob_sample(L, t, &in, u);
  if (L->casc) cascade_sample(L, &in, u);
  if (L->user_fn) return user_sample(L, t, &in, u);
  return 0;
}

int hs_loop_sample(void *loop, double t, const double *x, double u[2]) {
  hs_loop *L = loop;
  if (L->pid_fast) return loop_sample_pid(L, t, x, u);
  if (L->learn) hs_learn_plant(L->learn, t);
  /* the delayed command: computed nd samples ago (zero, the valves' null, before) */
  double now[2] = {u[0], u[1]};
  int rc = loop_sample_now(L, t, x, L->nd ? now : u);
  if (rc) return rc;
  if (L->m->njoints < 2) { /* a joint held rigid has no valve to command */
    double *v = L->nd ? now : u;
    v[1] = L->ctl.u[1] = 0.0;
  }
  if (!L->nd) return 0;
  double *slot = L->dq + 2 * L->dq_head;
  u[0] = slot[0];
  u[1] = slot[1];
  slot[0] = now[0];
  slot[1] = now[1];
  L->dq_head = (L->dq_head + 1) % L->nd;
  return 0;
}

/* Continuous control: u and the controller states' rates at (t, x, xc). */
static int loop_cont(void *ctx, double t, const double *x, const double *xc, double u[2],
                     double *xcdot) {
  hs_loop *L = ctx;
  hs_sense_out so;
  hs_control_input in;
  loop_input(L, t, x, 0, L->p.control.mode == HS_SETPOINT_COMPENSATED, NULL, &so, &in);
  hs_controller_cont_eval(&L->ctl, &in, xc, u, xcdot, NULL, NULL);
  return 0;
}

void hs_loop_initial_state(hs_loop *L, double *x) {
  hs_model_rest_state(L->m, L->theta0, x);
  hs_loop_reset(L);
  if (L->cont.fn) {
    /* the controller's states at t = 0 (no derivative kick) */
    hs_sense_out so;
    hs_control_input in;
    loop_input(L, 0.0, x, 0, 1, NULL, &so, &in);
    hs_controller_cont_init(&L->ctl, &in, x + L->m->nx);
  }
}

void hs_loop_view_at(hs_loop *L, double t, const double *y, const double *ee_fk,
                     const double u_held[2], hs_loop_view *v) {
  const hs_model *m = L->m;
  hs_traj_point buf;
  const hs_traj_point *tp = reference(L, t, &buf);
  for (int i = 0; i < 2; ++i) {
    v->theta_ref[i] = tp->theta[i];
    v->desired[i] = tp->pos[i];
    v->setpoint[i] = L->ctl.setpoint[i];
    v->ee_camera[i] = L->sense.ee_camera[i];
    v->u[i] = u_held[i];
  }
  double phi = L->ctl.phi_est;
  if ((L->cam_lazy || L->twist_lazy) && !L->cont.fn && !L->user_fn) {
    /* a row at the last sample's state has its EE already (ee_fk: the same function of
     * the same joint coordinates): the camera's FK then is a copy */
    double qy[3], qdy[3];
    if (ee_fk) hs_model_coords(m, y, qy, qdy);
    if (ee_fk && memcmp(qy, L->cam_q, sizeof qy) == 0) {
      v->ee_camera[0] = ee_fk[0];
      v->ee_camera[1] = ee_fk[1];
    } else {
      double qd0[3] = {0.0, 0.0, 0.0};
      hs_arm_ee_fixed(&m->arm, L->cam_q, qd0, v->ee_camera, NULL);
    }
  }
  if (L->cont.fn) {
    /* continuous: what the controller outputs at this instant */
    hs_sense_out so;
    hs_control_input in;
    double xcd[HS_SIM_MAX_CTRL_STATES];
    loop_input(L, t, y, 0, 1, ee_fk, &so, &in);
    v->ee_camera[0] = so.ee_camera[0];
    v->ee_camera[1] = so.ee_camera[1];
    hs_controller_cont_eval(&L->ctl, &in, y + m->nx, v->u, xcd, v->setpoint, &phi);
  }
  v->twist_est = L->motion ? hs_motion_twist_estimate(L->motion) : phi;
}

int hs_loop_camera_sampled(const hs_loop *L) {
  const hs_sense_params *sp = &L->p.sense;
  return sp->camera_rate > 0.0 || sp->camera_latency > 0.0 || sp->camera_noise > 0.0;
}

void hs_loop_set_reference_offset(hs_loop *L, const double dr[2]) {
  L->ref_offset[0] = dr[0];
  L->ref_offset[1] = dr[1];
}

void hs_loop_get_reference_offset(const hs_loop *L, double dr[2]) {
  dr[0] = L->ref_offset[0];
  dr[1] = L->ref_offset[1];
}

void hs_loop_hold_slow_sources(hs_loop *L, int on) { L->hold_slow = on != 0; }

/* ---- the loop's memory ----
 * [controller][sensors][their ring][twist sensor][its ring][loop fields][motion][dob][cascade][learning]
 * [load sensors] */
struct loop_fields {
  hs_sense_out sense;
  hs_traj_cache traj_memo;
  double cam_q[3];
  double ext_ref[4], ext_desired[2], ext_u[2], ref_offset[2];
  double twist_reading;
  int twist_valid, twist_new, dq_head;
};

static size_t sens_ring_bytes(const hs_loop *L) {
  return sizeof(double) * 3u * (size_t)L->sens.capacity;
}

size_t hs_loop_mem_size(const hs_loop *L) {
  return sizeof(hs_controller) + sizeof(hs_sensors) + sens_ring_bytes(L) +
         hs_twist_sensor_mem_size(&L->tws) + sizeof(struct loop_fields) +
         sizeof(double) * 2u * (size_t)L->nd + (L->motion ? hs_motion_mem_size(L->motion) : 0) +
         (L->dob ? hs_dob_mem_size(L->dob) : 0) +
         (L->casc ? hs_cascade_mem_size(L->casc) : 0) +
         (L->learn ? hs_learn_mem_size(L->learn) : 0) +
         (L->adapt ? hs_adapt_mem_size(L->adapt) : 0);
}

void hs_loop_mem_save(const hs_loop *L, void *buf) {
  char *b = buf;
  memcpy(b, &L->ctl, sizeof L->ctl);
  b += sizeof L->ctl;
  memcpy(b, &L->sens, sizeof L->sens);
  b += sizeof L->sens;
  if (sens_ring_bytes(L)) memcpy(b, L->sens.ring, sens_ring_bytes(L));
  b += sens_ring_bytes(L);
  hs_twist_sensor_mem_save(&L->tws, b);
  b += hs_twist_sensor_mem_size(&L->tws);
  struct loop_fields f;
  memset(&f, 0, sizeof f);
  f.sense = L->sense;
  f.traj_memo = L->traj_memo;
  memcpy(f.cam_q, L->cam_q, sizeof f.cam_q);
  memcpy(f.ext_ref, L->ext_ref, sizeof f.ext_ref);
  memcpy(f.ext_desired, L->ext_desired, sizeof f.ext_desired);
  memcpy(f.ext_u, L->ext_u, sizeof f.ext_u);
  memcpy(f.ref_offset, L->ref_offset, sizeof f.ref_offset);
  f.twist_reading = L->twist_reading;
  f.twist_valid = L->twist_valid;
  f.twist_new = L->twist_new;
  f.dq_head = L->dq_head;
  memcpy(b, &f, sizeof f);
  b += sizeof f;
  if (L->nd) memcpy(b, L->dq, sizeof(double) * 2u * (size_t)L->nd);
  b += sizeof(double) * 2u * (size_t)L->nd;
  if (L->motion) hs_motion_mem_save(L->motion, b);
  if (L->motion) b += hs_motion_mem_size(L->motion);
  if (L->dob) hs_dob_mem_save(L->dob, b);
  if (L->dob) b += hs_dob_mem_size(L->dob);
  if (L->casc) hs_cascade_mem_save(L->casc, b);
  if (L->casc) b += hs_cascade_mem_size(L->casc);
  if (L->learn) hs_learn_mem_save(L->learn, b);
  if (L->learn) b += hs_learn_mem_size(L->learn);
  if (L->adapt) hs_adapt_mem_save(L->adapt, b);
}

void hs_loop_mem_restore(hs_loop *L, const void *buf) {
  const char *b = buf;
  const hs_arm *arm = L->ctl.arm;
  hs_motion *ext = L->ctl.ext;
  memcpy(&L->ctl, b, sizeof L->ctl);
  L->ctl.arm = arm;
  L->ctl.ext = ext;
  b += sizeof L->ctl;
  double *ring = L->sens.ring;
  memcpy(&L->sens, b, sizeof L->sens);
  L->sens.ring = ring;
  b += sizeof L->sens;
  if (sens_ring_bytes(L)) memcpy(L->sens.ring, b, sens_ring_bytes(L));
  b += sens_ring_bytes(L);
  hs_twist_sensor_mem_restore(&L->tws, b);
  b += hs_twist_sensor_mem_size(&L->tws);
  struct loop_fields f;
  memcpy(&f, b, sizeof f);
  b += sizeof f;
  L->sense = f.sense;
  L->traj_memo = f.traj_memo;
  memcpy(L->cam_q, f.cam_q, sizeof f.cam_q);
  memcpy(L->ext_ref, f.ext_ref, sizeof f.ext_ref);
  memcpy(L->ext_desired, f.ext_desired, sizeof f.ext_desired);
  memcpy(L->ext_u, f.ext_u, sizeof f.ext_u);
  memcpy(L->ref_offset, f.ref_offset, sizeof f.ref_offset);
  L->twist_reading = f.twist_reading;
  L->twist_valid = f.twist_valid;
  L->twist_new = f.twist_new;
  L->dq_head = f.dq_head;
  if (L->nd) memcpy(L->dq, b, sizeof(double) * 2u * (size_t)L->nd);
  b += sizeof(double) * 2u * (size_t)L->nd;
  if (L->motion) hs_motion_mem_restore(L->motion, b);
  if (L->motion) b += hs_motion_mem_size(L->motion);
  if (L->dob) hs_dob_mem_restore(L->dob, b);
  if (L->dob) b += hs_dob_mem_size(L->dob);
  if (L->casc) hs_cascade_mem_restore(L->casc, b);
  if (L->casc) b += hs_cascade_mem_size(L->casc);
  if (L->learn) hs_learn_mem_restore(L->learn, b);
  if (L->learn) b += hs_learn_mem_size(L->learn);
  if (L->adapt) hs_adapt_mem_restore(L->adapt, b);
}

int hs_loop_states(hs_loop *L, hs_state_ref *out, int max) {
  const char *unit = L->m->valve[0].p.coil_mode == HS_COIL_CURRENT ? "A" : "V";
  int n = hs_controller_states(&L->ctl, unit, out, max);
  if (L->motion)
    n += hs_motion_states(L->motion, out + (n < max ? n : max), n < max ? max - n : 0);
  if (L->dob) n += hs_dob_states(L->dob, out + (n < max ? n : max), n < max ? max - n : 0);
  if (L->casc)
    n += hs_cascade_states(L->casc, out + (n < max ? n : max), n < max ? max - n : 0);
  /* the delayed commands: a delay line of nd samples per valve */
  for (int k = 0; k < L->nd; ++k)
    for (int i = 0; i < 2; ++i, ++n) {
      if (n >= max) continue;
      char name[HS_STATE_NAME_LEN];
      snprintf(name, sizeof name, "delay%d_u%d", k + 1, i + 1);
      hs_controller_state_declare(&out[n].info, name, unit, -INFINITY, INFINITY,
                                  L->m->valve[i].command_max, i);
      out[n].value = &L->dq[2 * k + i];
    }
  return n;
}

void hs_loop_cont_state_names(const hs_loop *L, hs_state_info *out, int n) {
  hs_controller_cont_states(&L->ctl, L->m->valve[0].p.coil_mode == HS_COIL_CURRENT ? "A" : "V",
                            out, n);
}
