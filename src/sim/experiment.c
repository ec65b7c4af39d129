/* The experiment runner: parameters -> model, sensors, controller, trajectory, sim and
 * a pre-allocated record; the run (sensors -> controller -> hold -> RK4, or CVODE when
 * solver.method asks for it); the summary. See experiment.h. */
#include "hscara/experiment.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../util/bigbuf.h"

struct hs_experiment {
  hs_experiment_params p;
  hs_model *m;
  hs_sim sim;
  hs_cvode *cv;          /* CVODE integrator when solver.method is bdf or adams */
  hs_dopri *dp;          /* Dormand-Prince 5(4) when solver.method is dopri5 */
  hs_rosw *rw;           /* Rosenbrock-W when solver.method is rosenbrock */
  hs_continuous cont;    /* control.evaluation continuous: the controller in the RHS */
  int nc;                /* controller states appended to the plant's (continuous) */
  int sampler;           /* continuous: 1 if sampled sensors need the sample callback */
  double view_sp[2], view_phi, view_u[2]; /* continuous: the controller at the last row */
  /* Conventional control never reads the camera; an ideal camera (no frame rate,
   * latency or noise) then only fills the record's x_cam, y_cam with the EE at the last
   * sample. Its FK (three sincos per sample) is left to the observer, from the joint
   * coordinates kept here: the same function of the same numbers, bit-identical */
  int cam_lazy;
  double cam_q[3];
  hs_sensors sens;
  hs_twist_sensor tws;   /* optional twist sensor at the column top */
  hs_motion *motion;     /* feed-forward, pre-compensation, damping (motion.h); NULL = none */
  hs_controller ctl;
  hs_traj traj;
  hs_traj_cache traj_memo; /* the reference's kinematics while it rests */
  hs_sim_config cfg;
  double h;              /* s, controller sample period */
  double *x0, *x;        /* initial and current state (nx, + nc controller states) */
  hs_record rec;
  hs_sense_out sense;    /* last sensor readings */
  double a0[2];          /* m, joint 1 at zero twist */
  int have_sim, have_sens;
  long k_sampled;        /* step index of the controller's last sample, -1 before any */
  hs_timetable ref_table;  /* traj.kind table: joint references, read at create */
  hs_timetable cmd_table;  /* control.mode open_loop: valve commands, read at create */
  hs_progress_fn progress; /* optional, called after each record row */
  /* hydraulic quantities followed at every controller sample (summary, metrics.h) */
  struct {
    int started;
    double t_last, power_last;   /* s, W */
    double qs_last;              /* m^3/s, the supply flow at t_last */
    double ps_last;              /* Pa abs, the valves' supply pressure at t_last */
    double energy;               /* J */
    double p_min, p_min_time;    /* Pa absolute, s */
    double spool_peak, qs_peak;  /* -, m^3/s */
  } mon;
  void *progress_ctx;
  hs_sample_fn sample_hook; /* optional, called after each controller sample */
  void *sample_ctx;
};

static const hs_record_column k_columns[HS_REC_NCOL] = {
    {"t", "s", "time"},
    {"theta1", "rad", "joint 1 angle (link 1 relative to the column top)"},
    {"theta2", "rad", "joint 2 angle (link 2 relative to link 1)"},
    {"theta1_ref", "rad", "joint 1 reference from the trajectory (IK of the desired point at "
                          "zero twist)"},
    {"theta2_ref", "rad", "joint 2 reference from the trajectory"},
    {"theta1_sp", "rad", "joint 1 set point tracked by the loop (modified when compensated)"},
    {"theta2_sp", "rad", "joint 2 set point tracked by the loop"},
    {"omega1", "rad/s", "joint 1 speed"},
    {"omega2", "rad/s", "joint 2 speed"},
    {"pa1", "Pa", "actuator 1 chamber A pressure, GAUGE (absolute minus 101325 Pa)"},
    {"pb1", "Pa", "actuator 1 chamber B pressure, GAUGE"},
    {"pa2", "Pa", "actuator 2 chamber A pressure, GAUGE"},
    {"pb2", "Pa", "actuator 2 chamber B pressure, GAUGE"},
    {"torque1", "N m", "actuator 1 hydraulic torque D_M (pa1 - pb1)"},
    {"torque2", "N m", "actuator 2 hydraulic torque D_M (pa2 - pb2)"},
    {"spool1", "-", "valve 1 spool position, normalised to rated stroke"},
    {"spool2", "-", "valve 2 spool position, normalised to rated stroke"},
    {"u1", "V or A", "valve 1 command held by the controller (V voltage-driven, A current)"},
    {"u2", "V or A", "valve 2 command"},
    {"twist", "rad", "column top twist phi (0 on a rigid support)"},
    {"twist_rate", "rad/s", "column top twist rate"},
    {"twist_est", "rad", "controller's twist estimate from camera and encoders"},
    {"x_ee", "m", "actual end effector x, fixed frame"},
    {"y_ee", "m", "actual end effector y, fixed frame"},
    {"x_ref", "m", "desired end effector x (FK of the joint references for joint "
                   "trajectories)"},
    {"y_ref", "m", "desired end effector y"},
    {"x_enc", "m", "EE implied by the (unquantised) joint angles assuming no twist, x"},
    {"y_enc", "m", "EE implied by the joint angles assuming no twist, y"},
    {"dx_twist", "m", "x_ee - x_enc: EE deflection caused by the twist (paper 000 Figs. 16-17)"},
    {"dy_twist", "m", "y_ee - y_enc"},
    {"x_cam", "m", "camera measurement of the EE, x (delayed, noisy, held)"},
    {"y_cam", "m", "camera measurement of the EE, y"},
    {"v_ee", "m/s", "end effector speed in the fixed frame"},
    {"qa1", "m^3/s", "valve 1 flow into chamber A"},
    {"qa2", "m^3/s", "valve 2 flow into chamber A"},
    {"qs", "m^3/s", "total flow drawn from the supply port by both valves"},
    {"ps", "Pa", "supply pressure at the valves' P ports, GAUGE (constant unless "
                 "plant.power_unit.enabled)"},
};

const hs_record_column *hs_record_columns(void) { return k_columns; }

int hs_record_column_index(const char *name) {
  if (!name) return -1;
  for (int i = 0; i < HS_REC_NCOL; ++i)
    if (strcmp(k_columns[i].name, name) == 0) return i;
  return -1;
}

static int exp_cont(void *ctx, double t, const double *x, const double *xc, double u[2],
                    double *xcdot);
static void exp_input(hs_experiment *e, double t, const double *x, int sample, int need_ee,
                      hs_sense_out *so, hs_control_input *in);

/* Steps per period, requiring an integer multiple of dt (to 1e-6 relative). */
static int steps_per(double period, double dt, const char *key, long *out, hs_error *err) {
  double r = period / dt;
  double n = floor(r + 0.5);
  if (!(n >= 1.0) || fabs(r - n) > 1e-6 * n || n > 2e9)
    return hs_error_set(err, HS_EINVAL,
                        "%s = %g s: must be a positive integer multiple of solver.dt_s = %g s",
                        key, period, dt);
  *out = (long)n;
  return HS_OK;
}

static void exp_release(hs_experiment *e) {
  if (!e) return;
  if (e->have_sim) hs_sim_free(&e->sim);
  hs_cvode_free(&e->cv);
  hs_dopri_free(&e->dp);
  hs_rosw_free(&e->rw);
  if (e->have_sens) hs_sensors_free(&e->sens);
  hs_twist_sensor_free(&e->tws);
  hs_motion_free(&e->motion);
  hs_model_free(&e->m);
  hs_timetable_free(&e->ref_table);
  hs_timetable_free(&e->cmd_table);
  free(e->x0);
  free(e->x);
  free(e->rec.data);
  free(e);
}

void hs_experiment_free(hs_experiment **e) {
  if (!e || !*e) return;
  exp_release(*e);
  *e = NULL;
}

/* Joint angles of the reference stay inside the actuator stops (sampled over the run). */
static int check_stops(const hs_experiment *e, hs_error *err) {
  const hs_model *m = e->m;
  const int n = 2000;
  double tend = e->p.solver.duration;
  /* a table's extremes are at its rows: every row is checked */
  const long rows = e->traj.table ? e->traj.table->nrows : 0;
  for (long k = 0; k <= n + 2 + rows; ++k) {
    double t = k <= n ? tend * (double)k / n
             : k == n + 1 ? e->traj.end_time
             : k == n + 2 ? e->p.traj.start_time
                          : e->traj.table->t[k - n - 3];
    if (!(t >= 0.0 && t <= tend)) continue;
    hs_traj_point tp;
    if (hs_traj_eval(&e->traj, t, &tp) != HS_OK) continue; /* reported by hs_traj_init */
    for (int i = 0; i < 2; ++i) {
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

int hs_experiment_create(const hs_experiment_params *p, hs_experiment **out, hs_error *err) {
  *out = NULL;
  int rc;
  hs_experiment *e = calloc(1, sizeof *e);
  if (!e) return hs_error_set(err, HS_ENOMEM, "experiment: cannot allocate");
  e->p = *p;
  const hs_solver_params *sp = &p->solver;
  if (!(isfinite(sp->dt) && sp->dt > 0.0 && sp->dt <= 1e-2)) {
    rc = hs_error_set(err, HS_EINVAL, "solver.dt_s = %g: must be in (0, 0.01]", sp->dt);
    goto fail;
  }
  if (!(isfinite(sp->duration) && sp->duration > 0.0 && sp->duration / sp->dt < 1e10)) {
    rc = hs_error_set(err, HS_EINVAL, "solver.duration_s = %g: must be > 0 (and below 1e10 "
                      "steps)", sp->duration);
    goto fail;
  }
  long out_every = 0, ctl_every = 1;
  if ((rc = steps_per(sp->output_interval, sp->dt, "solver.output_interval_s", &out_every, err)))
    goto fail;
  if (p->control.sample_period > 0.0 &&
      (rc = steps_per(p->control.sample_period, sp->dt, "control.sample_period_s", &ctl_every,
                      err)))
    goto fail;
  if (!(isfinite(p->settle_tol_pos) && p->settle_tol_pos > 0.0)) {
    rc = hs_error_set(err, HS_EINVAL, "settle.tol_pos_m = %g: must be > 0", p->settle_tol_pos);
    goto fail;
  }
  if (!(isfinite(p->settle_tol_angle) && p->settle_tol_angle > 0.0)) {
    rc = hs_error_set(err, HS_EINVAL, "settle.tol_angle_rad = %g: must be > 0",
                      p->settle_tol_angle);
    goto fail;
  }
  if (sp->method != HS_METHOD_RK4 && sp->method != HS_METHOD_CVODE_BDF &&
      sp->method != HS_METHOD_CVODE_ADAMS && sp->method != HS_METHOD_DOPRI5 &&
      sp->method != HS_METHOD_ROSW && sp->method != HS_METHOD_HEUN) {
    rc = hs_error_set(err, HS_EINVAL,
                      "solver.method = %d: must be rk4, heun, bdf, adams, dopri5 or rosenbrock",
                      (int)sp->method);
    goto fail;
  }
  /* 0 selects the default, so that presets written before CVODE existed stay valid */
  const double rtol = sp->rtol == 0.0 ? 1e-6 : sp->rtol;
  const double atol_scale = sp->atol_scale == 0.0 ? 1.0 : sp->atol_scale;
  if (!(rtol >= 1e-12 && rtol <= 0.1)) {
    rc = hs_error_set(err, HS_EINVAL, "solver.rtol = %g: must be in [1e-12, 0.1] (0 = 1e-6)",
                      sp->rtol);
    goto fail;
  }
  if (!(isfinite(atol_scale) && atol_scale > 0.0 && atol_scale <= 1e6)) {
    rc = hs_error_set(err, HS_EINVAL, "solver.atol_scale = %g: must be in (0, 1e6] (0 = 1)",
                      sp->atol_scale);
    goto fail;
  }
  if (!(isfinite(sp->max_step) && sp->max_step >= 0.0)) {
    rc = hs_error_set(err, HS_EINVAL, "solver.max_step_s = %g s: must be >= 0 (0 = no limit)",
                      sp->max_step);
    goto fail;
  }
  e->cfg.dt = sp->dt;
  e->cfg.duration = sp->duration;
  e->cfg.control_every = (int)ctl_every;
  e->cfg.output_every = (int)out_every;
  e->cfg.method = sp->method;
  e->cfg.rtol = rtol;
  e->cfg.atol_scale = atol_scale;
  e->cfg.max_step = sp->max_step;
  e->h = (double)ctl_every * sp->dt;

  if ((rc = hs_model_create(&p->plant, &e->m, err))) goto fail;
  /* the step against the plant's modes is checked when the run starts (hs_sim_run):
   * a step too long for one is a failed simulation, exit 1, naming the mode */
  e->cfg.step_check = 1;
  e->cfg.substeps_auto = sp->substeps_auto;
  e->cfg.dense_jacobian = sp->dense_jacobian;
  const hs_model *m = e->m;
  /* input tables are read here, once: the step only interpolates them */
  if (p->traj.kind == HS_TRAJ_TABLE) {
    static const char *const names[3] = {"t_s", "theta1_rad", "theta2_rad"};
    if ((rc = hs_timetable_read(&e->ref_table, p->traj.table.file, 2, p->traj.table.interpolation,
                                "traj.table.file", names, err)))
      goto fail;
  }
  if (p->control.mode == HS_SETPOINT_OPEN_LOOP && p->control.evaluation == HS_EVAL_CONTINUOUS) {
    rc = hs_error_set(err, HS_EINVAL, "control.evaluation = continuous: does not apply to "
                      "control.mode = open_loop (no controller: the table's commands are held "
                      "between samples); use sampled");
    goto fail;
  }
  if (p->control.mode == HS_SETPOINT_OPEN_LOOP) {
    static const char *const names[3] = {"t_s", "u1", "u2"};
    if ((rc = hs_timetable_read(&e->cmd_table, p->control.open_loop.file, 2,
                                p->control.open_loop.interpolation, "control.open_loop.file",
                                names, err)))
      goto fail;
  }
  if ((rc = hs_traj_init_table(&e->traj, &p->traj, &m->arm, &e->ref_table, err))) goto fail;
  if ((rc = hs_traj_prepare(&e->traj, m, &p->control.joint[0], err))) goto fail;
  if (p->traj.kind == HS_TRAJ_CYCLE && p->traj.cycle.cut_force > 0.0) {
    /* the cutting force opposes the knife's motion relative to the part, during each cut */
    const hs_traj *tr = &e->traj;
    hs_ee_load load = {{-p->traj.cycle.cut_force * tr->cycle_e_cut[0],
                        -p->traj.cycle.cut_force * tr->cycle_e_cut[1]},
                       0.0, 0.0, tr->cycle_period, p->traj.cycle.count, 5e-3};
    hs_traj_cycle_cut(tr, 0, &load.t_on, &load.t_off);
    hs_model_set_load(e->m, &load);
  }
  double umax[2] = {m->valve[0].command_max, m->valve[1].command_max};
  if ((rc = hs_controller_init(&e->ctl, &p->control, &m->arm, e->h, umax, err))) goto fail;
  if ((rc = hs_sensors_init(&e->sens, &p->sense, e->h, err))) goto fail;
  e->have_sens = 1;
  if ((rc = hs_twist_sensor_init(&e->tws, &p->sense, e->h, err))) goto fail;
  if ((rc = hs_motion_create(&p->control.motion, m, &e->traj, &p->sense, &p->control.joint[0],
                             e->h, sp->duration, &e->motion, err)))
    goto fail;
  e->ctl.ext = e->motion;
  if (e->motion && p->control.evaluation == HS_EVAL_CONTINUOUS) {
    rc = hs_error_set(err, HS_EINVAL, "control.evaluation = continuous: does not apply to the "
                      "motion controllers (feed-forward, pre-compensation, damping, estimator: "
                      "sampled designs with observers at the sample period); use sampled");
    goto fail;
  }
  if ((rc = hs_sim_create(&e->sim, m, err))) goto fail;
  e->have_sim = 1;
  hs_arm_base_point(&m->arm, 0.0, e->a0);
  e->cam_lazy = !e->motion && p->control.mode == HS_SETPOINT_CONVENTIONAL &&
                p->sense.camera_rate == 0.0 &&
                p->sense.camera_latency == 0.0 && p->sense.camera_noise == 0.0;
  const hs_continuous *cont = NULL;
  if (p->control.evaluation == HS_EVAL_CONTINUOUS) {
    e->nc = hs_controller_nstates(&e->ctl);
    e->cont.nc = e->nc;
    e->cont.fn = exp_cont;
    e->cont.ctx = e;
    e->sampler = hs_sensors_sampled(&e->sens);
    cont = &e->cont;
    if ((rc = hs_sim_set_continuous(&e->sim, cont, err))) goto fail;
  }
  if (sp->method == HS_METHOD_DOPRI5 && (rc = hs_dopri_create(m, cont, &e->dp, err)))
    goto fail;

  /* initial state at rest */
  double th0[2];
  if (p->initial_from_traj) {
    hs_traj_point tp;
    if ((rc = hs_traj_eval_initial(&e->traj, &tp))) {
      rc = hs_error_set(err, rc, "traj: start point (%g, %g) m is unreachable", tp.pos[0],
                        tp.pos[1]);
      goto fail;
    }
    th0[0] = tp.theta[0];
    th0[1] = tp.theta[1];
  } else {
    th0[0] = p->initial_theta[0];
    th0[1] = p->initial_theta[1];
  }
  for (int i = 0; i < 2; ++i) {
    const hs_actuator_params *ap = &m->actuator[i].p;
    if (!(isfinite(th0[i]) && th0[i] >= ap->angle_min && th0[i] <= ap->angle_max)) {
      if (p->initial_from_traj) {
        hs_traj_point tp;
        hs_traj_eval_initial(&e->traj, &tp);
        rc = hs_error_set(err, HS_EUNREACHABLE,
                          "traj: start point (%.6g, %.6g) m needs joint %d at %.4g deg, outside "
                          "actuator%d's stops [%.4g, %.4g] deg", tp.pos[0], tp.pos[1], i + 1,
                          th0[i] / HS_DEG, i + 1, ap->angle_min / HS_DEG, ap->angle_max / HS_DEG);
        goto fail;
      }
      rc = hs_error_set(err, HS_EINVAL,
                        "initial joint %d angle = %g rad (%.4g deg): outside actuator%d's stops "
                        "[%.4g, %.4g] deg", i + 1, th0[i], th0[i] / HS_DEG, i + 1,
                        ap->angle_min / HS_DEG, ap->angle_max / HS_DEG);
      goto fail;
    }
  }
  if ((rc = check_stops(e, err))) goto fail;
  e->x0 = calloc((size_t)(m->nx + e->nc), sizeof(double));
  e->x = calloc((size_t)(m->nx + e->nc), sizeof(double));
  long nsteps = (long)ceil(sp->duration / sp->dt - 1e-9);
  e->rec.ncol = HS_REC_NCOL;
  e->rec.capacity = nsteps / out_every + 2;
  e->rec.data = hs_bigbuf_alloc(sizeof(double) * (size_t)e->rec.capacity * HS_REC_NCOL);
  if (!e->x0 || !e->x || !e->rec.data) {
    rc = hs_error_set(err, HS_ENOMEM, "experiment: cannot allocate the record (%ld rows x %d "
                      "columns)", e->rec.capacity, HS_REC_NCOL);
    goto fail;
  }
  hs_model_rest_state(m, th0, e->x0);
  memcpy(e->x, e->x0, sizeof(double) * (size_t)(m->nx + e->nc));
  if (sp->method == HS_METHOD_CVODE_BDF || sp->method == HS_METHOD_CVODE_ADAMS ||
      sp->method == HS_METHOD_ROSW) {
    /* the initial state (with the controller's) is one of the pattern's probe states */
    if (e->cont.fn) {
      hs_sense_out so;
      hs_control_input in;
      exp_input(e, 0.0, e->x, 0, 1, &so, &in);
      hs_controller_cont_init(&e->ctl, &in, e->x + m->nx);
    }
    if (sp->method == HS_METHOD_ROSW) rc = hs_rosw_create(m, cont, e->x, &e->rw, err);
    else rc = hs_cvode_create_ex(m, sp->method, cont, sp->dense_jacobian, e->x, &e->cv, err);
    if (rc) goto fail;
    memcpy(e->x, e->x0, sizeof(double) * (size_t)(m->nx + e->nc));
  }
  *out = e;
  return HS_OK;
fail:
  exp_release(e);
  return rc;
}

/* Follows the hydraulic summary quantities at one sample time t (controller samples and
 * the final state): the lowest chamber pressure, the largest spool opening and supply
 * flow, and the supply energy by the trapezoid rule between successive samples. */
static void monitor_sample(hs_experiment *e, double t, const double *x) {
  const hs_model *m = e->m;
  if (e->mon.started && !(t > e->mon.t_last)) return;
  double qs;
  const double ps = hs_model_supply(m, x, &qs); /* the power unit's sag included */
  const double power = (ps - m->p_tank) * qs;
  if (!e->mon.started) {
    e->mon.started = 1;
    e->mon.p_min = INFINITY;
  } else {
    e->mon.energy += 0.5 * (power + e->mon.power_last) * (t - e->mon.t_last);
  }
  e->mon.t_last = t;
  e->mon.power_last = power;
  e->mon.qs_last = qs;
  e->mon.ps_last = ps;
  if (qs > e->mon.qs_peak) e->mon.qs_peak = qs;
  for (int i = 0; i < 2; ++i) {
    const double p[2] = {x[m->off_pa[i]], x[m->off_pb[i]]};
    for (int j = 0; j < 2; ++j)
      if (p[j] < e->mon.p_min) {
        e->mon.p_min = p[j];
        e->mon.p_min_time = t;
      }
    const double sp = fabs(x[m->off_valve[i] + m->valve[i].off_spool]);
    if (sp > e->mon.spool_peak) e->mon.spool_peak = sp;
  }
}

/* The controller's input at (t, x): the instruments sampled now (sampled: advances
 * their clocks and noise, into e->sense) or read continuously (pure, into *so). ee_fk
 * (optional): {EE in the fixed frame, fk of the joint angles} already computed at x. */
static void exp_input_ee(hs_experiment *e, double t, const double *x, int sample, int need_ee,
                         const double *ee_fk, hs_sense_out *so, hs_control_input *in) {
  const hs_model *m = e->m;
  double q[3], qd[3], ee[2] = {0.0, 0.0}, fk[2] = {0.0, 0.0}, pa[2], pb[2];
  hs_model_coords(m, x, q, qd);
  if (need_ee && ee_fk) {
    memcpy(ee, ee_fk, sizeof ee);
    memcpy(fk, ee_fk + 2, sizeof fk);
  } else if (need_ee) {
    hs_arm_ee_fixed_fk(&m->arm, q, qd, ee, NULL, fk);
  } else if (sample) {
    memcpy(e->cam_q, q, sizeof q);
  }
  if (sample) {
    for (int i = 0; i < 2; ++i) {
      pa[i] = x[m->off_pa[i]];
      pb[i] = x[m->off_pb[i]];
    }
    hs_sensors_sample(&e->sens, t, q + 1, ee, pa, pb, so);
  } else {
    hs_sensors_read(&e->sens, q + 1, ee, so);
  }
  hs_traj_point tp;
  hs_traj_eval_cached(&e->traj, &e->traj_memo, t, &tp); /* reachable: checked at create */
  for (int i = 0; i < 2; ++i) {
    in->theta[i] = so->theta[i];
    in->ee_camera[i] = so->ee_camera[i];
    in->desired[i] = tp.pos[i];
    in->theta_ref[i] = tp.theta[i];
    in->theta_ref_rate[i] = tp.theta_rate[i];
  }
  in->camera_valid = so->camera_valid;
  /* exact encoders: the controller's FK of them is the one just computed */
  in->have_theta_fk = need_ee && so->theta[0] == q[1] && so->theta[1] == q[2];
  in->theta_fk[0] = fk[0];
  in->theta_fk[1] = fk[1];
}

static void exp_input(hs_experiment *e, double t, const double *x, int sample, int need_ee,
                      hs_sense_out *so, hs_control_input *in) {
  exp_input_ee(e, t, x, sample, need_ee, NULL, so, in);
}

static int exp_controller(void *ctx, double t, const double *x, double u[2]) {
  hs_experiment *e = ctx;
  monitor_sample(e, t, x);
  e->k_sampled = lround(t / e->cfg.dt);
  hs_control_input in;
  exp_input(e, t, x, 1, !e->cam_lazy, &e->sense, &in);
  if (e->p.control.mode == HS_SETPOINT_OPEN_LOOP) {
    /* no loop: the table's command goes to the valves (which saturate it themselves);
     * the set-point columns show the reference no loop tracks */
    hs_timetable_eval(&e->cmd_table, t, u, NULL);
    for (int i = 0; i < 2; ++i) {
      e->ctl.u[i] = u[i];
      e->ctl.setpoint[i] = in.theta_ref[i];
    }
  } else if (e->cont.fn) {
    /* continuous control: this is the sensors' sample; the law runs in the RHS */
    hs_controller_cont_sample(&e->ctl, &in, x + e->m->nx);
    return 0;
  } else {
    if (e->motion) {
      /* the motion controller's observers see this sample's instruments and twist */
      double q[3], qd[3];
      hs_model_coords(e->m, x, q, qd);
      hs_motion_sample ms = {t, e->sense.camera_new, {0, 0}, {0, 0}, 0.0, 0};
      for (int i = 0; i < 2; ++i) {
        ms.pa[i] = e->sense.pa[i];
        ms.pb[i] = e->sense.pb[i];
      }
      int valid;
      ms.twist_new = hs_twist_sensor_sample(&e->tws, t, q[0], &ms.twist_sensor, &valid);
      hs_motion_observe(e->motion, &ms);
    }
    hs_controller_update(&e->ctl, &in, u);
  }
  if (e->sample_hook) e->sample_hook(e->sample_ctx, t, x, u);
  return 0;
}

/* Continuous control: u and the controller states' rates at (t, x, xc). */
static int exp_cont(void *ctx, double t, const double *x, const double *xc, double u[2],
                    double *xcdot) {
  hs_experiment *e = ctx;
  hs_sense_out so;
  hs_control_input in;
  exp_input(e, t, x, 0, e->p.control.mode == HS_SETPOINT_COMPENSATED, &so, &in);
  hs_controller_cont_eval(&e->ctl, &in, xc, u, xcdot, NULL, NULL);
  return 0;
}

static int exp_observer(void *ctx, double t, const double *x, const double u_held[2]) {
  hs_experiment *e = ctx;
  hs_record *rec = &e->rec;
  if (rec->nrow >= rec->capacity) return 0; /* cannot happen: sized at create */
  /* Every row on a controller sample instant shows that sample (the run loops call the
   * controller before the observer), except the final row: the run ends before sampling
   * at t = duration. Take that sample here, so that its estimate, set point, camera
   * reading and command are not one sample period old. */
  double u_now[2] = {u_held[0], u_held[1]};
  const double *u = u_now;
  const long k = lround(t / e->cfg.dt);
  if (!e->cont.fn && k % e->cfg.control_every == 0 && k != e->k_sampled) {
    int rc = exp_controller(e, t, x, u_now);
    if (rc) return rc;
  }
  /* under continuous control without sampled instruments the rows are the monitor's
   * samples (a no-op where a controller sample at t came first) */
  monitor_sample(e, t, x);
  const hs_model *m = e->m;
  double *r = rec->data + rec->nrow * HS_REC_NCOL;
  double q[3], qd[3], ee[2], vel[2], fk[2];
  hs_model_coords(m, x, q, qd);
  hs_arm_ee_fixed_fk(&m->arm, q, qd, ee, vel, fk);
  hs_traj_point tp;
  hs_traj_eval_cached(&e->traj, &e->traj_memo, t, &tp);
  const double *sp_rec = e->ctl.setpoint;
  double phi_rec = e->ctl.phi_est;
  double cam_rec[2] = {e->sense.ee_camera[0], e->sense.ee_camera[1]};
  if (e->cam_lazy && !e->cont.fn) {
    double qd0[3] = {0.0, 0.0, 0.0};
    hs_arm_ee_fixed(&m->arm, e->cam_q, qd0, cam_rec, NULL);
  }
  if (e->cont.fn) {
    /* continuous: what the controller outputs at this instant */
    hs_sense_out so;
    hs_control_input in;
    double xcd[HS_SIM_MAX_CTRL_STATES];
    const double ee_fk[4] = {ee[0], ee[1], fk[0], fk[1]};
    exp_input_ee(e, t, x, 0, 1, ee_fk, &so, &in);
    cam_rec[0] = so.ee_camera[0];
    cam_rec[1] = so.ee_camera[1];
    hs_controller_cont_eval(&e->ctl, &in, x + m->nx, e->view_u, xcd, e->view_sp, &e->view_phi);
    sp_rec = e->view_sp;
    phi_rec = e->view_phi;
    u = e->view_u;
  }
  /* the supply stage once for the row: the monitor's, which has just sampled this state
   * (monitor_sample above), or evaluated here */
  double qs, ps;
  if (e->mon.started && e->mon.t_last == t) {
    qs = e->mon.qs_last;
    ps = e->mon.ps_last;
  } else {
    ps = hs_model_supply(m, x, &qs);
  }
  r[HS_REC_T] = t;
  for (int i = 0; i < 2; ++i) {
    r[HS_REC_THETA1 + i] = q[1 + i];
    r[HS_REC_THETA1_REF + i] = tp.theta[i];
    r[HS_REC_THETA1_SP + i] = sp_rec[i];
    r[HS_REC_OMEGA1 + i] = qd[1 + i];
    double pa = x[m->off_pa[i]], pb = x[m->off_pb[i]];
    r[HS_REC_PA1 + 2 * i] = pa - HS_P_ATM;
    r[HS_REC_PB1 + 2 * i] = pb - HS_P_ATM;
    r[HS_REC_TORQUE1 + i] = m->actuator[i].p.displacement * (pa - pb);
    const hs_valve *v = &m->valve[i];
    double spool = x[m->off_valve[i] + v->off_spool];
    r[HS_REC_SPOOL1 + i] = spool;
    r[HS_REC_U1 + i] = u[i];
    double qa, qb;
    hs_valve_flows(v, spool, ps, m->p_tank, pa, pb, &qa, &qb);
    r[HS_REC_QA1 + i] = qa;
  }
  r[HS_REC_TWIST] = q[0];
  r[HS_REC_TWIST_RATE] = qd[0];
  r[HS_REC_TWIST_EST] = e->motion ? hs_motion_twist_estimate(e->motion) : phi_rec;
  r[HS_REC_X_EE] = ee[0];
  r[HS_REC_Y_EE] = ee[1];
  r[HS_REC_X_REF] = tp.pos[0];
  r[HS_REC_Y_REF] = tp.pos[1];
  r[HS_REC_X_ENC] = e->a0[0] + fk[0];
  r[HS_REC_Y_ENC] = e->a0[1] + fk[1];
  r[HS_REC_DX_TWIST] = ee[0] - r[HS_REC_X_ENC];
  r[HS_REC_DY_TWIST] = ee[1] - r[HS_REC_Y_ENC];
  r[HS_REC_X_CAM] = cam_rec[0];
  r[HS_REC_Y_CAM] = cam_rec[1];
  r[HS_REC_V_EE] = hypot(vel[0], vel[1]);
  r[HS_REC_QS] = qs;
  r[HS_REC_PS] = ps - HS_P_ATM;
  ++rec->nrow;
  if (e->progress) return e->progress(e->progress_ctx, t, e->cfg.duration);
  return 0;
}

int hs_experiment_run(hs_experiment *e, hs_error *err) {
  const hs_model *m = e->m;
  memcpy(e->x, e->x0, sizeof(double) * (size_t)m->nx);
  hs_sensors_reset(&e->sens);
  hs_controller_reset(&e->ctl);
  hs_twist_sensor_reset(&e->tws);
  if (e->motion) hs_motion_reset(e->motion);
  memset(&e->sense, 0, sizeof e->sense);
  e->rec.nrow = 0;
  memset(&e->mon, 0, sizeof e->mon);
  e->k_sampled = -1;
  const double u0[2] = {0.0, 0.0};
  /* continuous: the controller's states at t = 0 (no derivative kick), and the sample
   * callback only where an instrument is sampled by nature */
  hs_controller_fn ctl = exp_controller;
  if (e->cont.fn) {
    hs_sense_out so;
    hs_control_input in;
    exp_input(e, 0.0, e->x, 0, 1, &so, &in);
    hs_controller_cont_init(&e->ctl, &in, e->x + m->nx);
    if (!e->sampler) ctl = NULL;
  }
  int rc;
  if (e->cv) rc = hs_cvode_run(e->cv, &e->cfg, e->x, u0, ctl, e, exp_observer, e, err);
  else if (e->dp) rc = hs_dopri_run(e->dp, &e->cfg, e->x, u0, ctl, e, exp_observer, e, err);
  else if (e->rw) rc = hs_rosw_run(e->rw, &e->cfg, e->x, u0, ctl, e, exp_observer, e, err);
  else rc = hs_sim_run(&e->sim, &e->cfg, e->x, u0, ctl, e, exp_observer, e, err);
  /* the final state closes the last interval of the hydraulic monitor */
  if (rc == HS_OK && e->rec.nrow > 0)
    monitor_sample(e, e->rec.data[(e->rec.nrow - 1) * HS_REC_NCOL + HS_REC_T], e->x);
  return rc;
}

int hs_experiment_closed_loop_size(const hs_experiment *e) {
  if (!e->cont.fn || e->sampler) return -1;
  return e->m->nx + e->nc;
}

int hs_experiment_closed_loop_init(hs_experiment *e, double *y0) {
  if (hs_experiment_closed_loop_size(e) < 0) return HS_EINVAL;
  hs_sensors_reset(&e->sens);
  hs_controller_reset(&e->ctl);
  memcpy(y0, e->x0, sizeof(double) * (size_t)e->m->nx);
  hs_sense_out so;
  hs_control_input in;
  exp_input(e, 0.0, y0, 0, 1, &so, &in);
  hs_controller_cont_init(&e->ctl, &in, y0 + e->m->nx);
  return HS_OK;
}

int hs_experiment_closed_loop_rhs(hs_experiment *e, double t, const double *y, double *ydot) {
  if (hs_experiment_closed_loop_size(e) < 0) return HS_EINVAL;
  double u[2];
  int rc = exp_cont(e, t, y, y + e->m->nx, u, ydot + e->m->nx);
  return rc ? rc : hs_plant_deriv(e->m, t, y, u, ydot, NULL);
}

const hs_record *hs_experiment_record(const hs_experiment *e) { return &e->rec; }
const hs_model *hs_experiment_model(const hs_experiment *e) { return e->m; }
const hs_traj *hs_experiment_traj(const hs_experiment *e) { return &e->traj; }
const hs_experiment_params *hs_experiment_get_params(const hs_experiment *e) { return &e->p; }
const double *hs_experiment_state(const hs_experiment *e) { return e->x; }

static void track_max(double v, double t, double *best, double *when) {
  if (v > *best) {
    *best = v;
    *when = t;
  }
}

/* The counts of an adaptive integrator in the summary (instead of RK4's). */
static void adaptive_counts(hs_summary *s, long steps, double t, long rejected, long jacobians,
                            long rhs_evals) {
  s->steps = steps;
  s->sim_time = t;
  s->steps_rejected = rejected;
  s->jacobians = jacobians;
  s->rhs_evals = rhs_evals;
}

void hs_experiment_summary(const hs_experiment *e, hs_summary *s) {
  memset(s, 0, sizeof *s);
  const hs_record *rec = &e->rec;
  const long n = rec->nrow;
  s->t_reach = s->t_settle = -1.0;
  s->ik_failures = e->ctl.ik_failures;
  s->twist_rejects = e->ctl.twist_rejects;
  s->steps = e->sim.steps;
  s->sim_time = (double)e->sim.steps * e->cfg.dt;
  s->substeps_max = e->sim.substeps_max;
  s->steps_subdivided = e->sim.steps_subdivided;
  if (e->cv) {
    hs_cvode_stats st;
    hs_cvode_get_stats(e->cv, &st);
    adaptive_counts(s, st.steps, st.t, 0, st.jac_evals, st.rhs_evals);
  } else if (e->dp) {
    hs_dopri_stats st;
    hs_dopri_get_stats(e->dp, &st);
    adaptive_counts(s, st.steps, st.t, st.rejected, 0, st.rhs_evals);
  } else if (e->rw) {
    hs_rosw_stats st;
    hs_rosw_get_stats(e->rw, &st);
    adaptive_counts(s, st.steps, st.t, st.rejected, st.jac_evals, st.rhs_evals);
  }
  s->min_chamber_pressure = e->mon.started ? e->mon.p_min : NAN;
  s->min_chamber_pressure_time = e->mon.p_min_time;
  s->peak_spool = e->mon.spool_peak;
  s->peak_supply_flow = e->mon.qs_peak;
  s->hydraulic_energy = e->mon.energy;
  s->cartesian = e->traj.cartesian;
  s->ref_length = e->traj.length;
  s->ref_duration = e->traj.cartesian ? e->traj.end_time - e->p.traj.start_time : 0.0;
  for (int i = 0; i < 2; ++i) {
    s->torque_max[i] = -INFINITY;
    s->torque_min[i] = INFINITY;
  }
  if (n == 0) return;
  const double t_end = rec->data[(n - 1) * HS_REC_NCOL + HS_REC_T];
  s->motion_start = hs_traj_motion_start(&e->traj, t_end);
  hs_traj_point fin;
  hs_traj_eval(&e->traj, t_end, &fin);
  const double tol_p = e->p.settle_tol_pos, tol_a = e->p.settle_tol_angle;
  long last_out = -1;   /* last row at/after motion start outside tolerance */
  long first_in = -1;   /* first row at/after motion start within tolerance */
  long first_motion = -1;
  double sum_sq_dev = 0.0; /* m^2, over the rows from motion start */
  long n_dev = 0;
  for (long k = 0; k < n; ++k) {
    const double *r = rec->data + k * HS_REC_NCOL;
    double t = r[HS_REC_T];
    track_max(fabs(r[HS_REC_TWIST]), t, &s->max_twist, &s->max_twist_time);
    double dx = r[HS_REC_X_EE] - r[HS_REC_X_REF], dy = r[HS_REC_Y_EE] - r[HS_REC_Y_REF];
    if (fabs(dx) > s->max_dev_x) s->max_dev_x = fabs(dx);
    if (fabs(dy) > s->max_dev_y) s->max_dev_y = fabs(dy);
    if (hypot(dx, dy) > s->max_dev) s->max_dev = hypot(dx, dy);
    if (fabs(r[HS_REC_DX_TWIST]) > s->max_dx_twist) s->max_dx_twist = fabs(r[HS_REC_DX_TWIST]);
    if (fabs(r[HS_REC_DY_TWIST]) > s->max_dy_twist) s->max_dy_twist = fabs(r[HS_REC_DY_TWIST]);
    double defl = hypot(r[HS_REC_DX_TWIST], r[HS_REC_DY_TWIST]);
    if (defl > s->max_twist_deflection) s->max_twist_deflection = defl;
    for (int i = 0; i < 2; ++i) {
      double tq = r[HS_REC_TORQUE1 + i];
      track_max(fabs(tq), t, &s->peak_torque[i], &s->peak_torque_time[i]);
      track_max(tq, t, &s->torque_max[i], &s->torque_max_time[i]);
      if (tq < s->torque_min[i]) {
        s->torque_min[i] = tq;
        s->torque_min_time[i] = t;
      }
      double w = fabs(r[HS_REC_OMEGA1 + i]);
      if (w > s->peak_joint_speed[i]) s->peak_joint_speed[i] = w;
    }
    if (r[HS_REC_V_EE] > s->peak_ee_speed) s->peak_ee_speed = r[HS_REC_V_EE];
    if (t + 1e-12 < s->motion_start) continue;
    if (first_motion < 0) first_motion = k;
    sum_sq_dev += dx * dx + dy * dy;
    ++n_dev;
    int within;
    if (s->cartesian) {
      within = hypot(r[HS_REC_X_EE] - fin.pos[0], r[HS_REC_Y_EE] - fin.pos[1]) <= tol_p;
    } else {
      within = fabs(r[HS_REC_THETA1] - fin.theta[0]) <= tol_a &&
               fabs(r[HS_REC_THETA2] - fin.theta[1]) <= tol_a;
    }
    if (within && first_in < 0) first_in = k;
    if (!within) last_out = k;
  }
  if (n_dev > 0) s->rms_path_error = sqrt(sum_sq_dev / (double)n_dev);
  const double *last = rec->data + (n - 1) * HS_REC_NCOL;
  s->final_error_pos = hypot(last[HS_REC_X_EE] - fin.pos[0], last[HS_REC_Y_EE] - fin.pos[1]);
  s->final_error_angle[0] = last[HS_REC_THETA1] - fin.theta[0];
  s->final_error_angle[1] = last[HS_REC_THETA2] - fin.theta[1];
  if (first_in >= 0) s->t_reach = rec->data[first_in * HS_REC_NCOL + HS_REC_T] - s->motion_start;
  long settle_row = -1;
  if (first_motion >= 0 && last_out < n - 1) settle_row = last_out < 0 ? first_motion : last_out + 1;
  if (settle_row >= 0) s->t_settle = rec->data[settle_row * HS_REC_NCOL + HS_REC_T] - s->motion_start;
  /* average EE speed over the motion: path length of the actual EE from motion start to
   * the settle time (end of run if it never settles), over that time */
  long k_end = settle_row >= 0 ? settle_row : n - 1;
  if (first_motion >= 0 && k_end > first_motion) {
    double len = 0.0;
    for (long k = first_motion + 1; k <= k_end; ++k) {
      const double *a = rec->data + (k - 1) * HS_REC_NCOL, *b = rec->data + k * HS_REC_NCOL;
      len += hypot(b[HS_REC_X_EE] - a[HS_REC_X_EE], b[HS_REC_Y_EE] - a[HS_REC_Y_EE]);
    }
    double dur = rec->data[k_end * HS_REC_NCOL + HS_REC_T] -
                 rec->data[first_motion * HS_REC_NCOL + HS_REC_T];
    s->path_length = len;
    s->avg_ee_speed = dur > 0.0 ? len / dur : 0.0;
  }
}

void hs_experiment_set_progress(hs_experiment *e, hs_progress_fn fn, void *ctx) {
  e->progress = fn;
  e->progress_ctx = ctx;
}

void hs_experiment_set_sample_hook(hs_experiment *e, hs_sample_fn fn, void *ctx) {
  e->sample_hook = fn;
  e->sample_ctx = ctx;
}
