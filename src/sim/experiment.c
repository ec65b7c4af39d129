/* The experiment runner: parameters -> model, sensors, controller, trajectory, sim and
 * a pre-allocated record; the run (sensors -> controller -> hold -> RK4, or CVODE when
 * solver.method asks for it); the summary. See experiment.h. */
#include "hscara/experiment.h"
#include "hscara/metrics.h"
#include "system.h"
#include "ensemble.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../util/bigbuf.h"

struct hs_experiment {
  hs_experiment_params p;
  hs_loop *loop;         /* model, trajectory, instruments, controllers (loop.h) */
  const hs_model *m;     /* the loop's plant */
  hs_sim sim;
  hs_cvode *cv;          /* CVODE integrator when solver.method is bdf or adams */
  hs_dopri *dp;          /* Dormand-Prince 5(4) when solver.method is dopri5 */
  hs_rosw *rw;           /* Rosenbrock-W when solver.method is rosenbrock */
  const hs_continuous *cont; /* control.evaluation continuous: the controller in the RHS */
  int nc;                /* controller states appended to the plant's (continuous) */
  hs_sim_config cfg;
  double *x0, *x;        /* initial and current state (nx, + nc controller states) */
  double a0[2];          /* m, joint 1 at zero twist (the encoder-implied EE's origin) */
  hs_record rec;
  int have_sim;
  double t_sampled;      /* s, time of the controller's last sample, NaN before any (its
                            step index lround(t_sampled / dt) is taken only where a row
                            asks: an lround per sample was a sixtieth of rig-p2's step) */
  hs_progress_fn progress; /* optional, called after each record row */
  /* hydraulic quantities followed at every controller sample (summary, metrics.h) */
  struct {
    int started;                 /* a sample's state taken (the pressures and spools) */
    int flow_started;            /* a sample's supply flow taken (the energy's first point) */
    int pending;                 /* the sample at t_pend waits for its supply flow */
    double t_seen;               /* s, the last sample taken, pending or not */
    double t_pend;               /* s */
    double t_last, power_last;   /* s, W: the last sample whose flow was taken */
    double qs_last;              /* m^3/s, the supply flow at t_last */
    double ps_last;              /* Pa abs, the valves' supply pressure at t_last */
    double energy;               /* J */
    double p_min, p_min_time;    /* Pa absolute, s */
    double spool_peak, qs_peak;  /* -, m^3/s */
  } mon;
  /* the monitor's offsets in x, set up at create: chamber pressures (A, B of each joint
   * with an actuator, in that order) and spools */
  int mon_np, mon_ns;
  int mon_p[4], mon_s[2];
  void *progress_ctx;
  hs_sample_fn sample_hook; /* optional, called after each controller sample */
  /* the monitor takes a sample's supply flow from the run loop's next derivative (the
   * step's first stage, hs_sim.capture_supply) instead of evaluating the valves again:
   * fixed-step sampled runs one at a time, the supply constant */
  int mon_defer;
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

static void exp_release(hs_experiment *e) {
  if (!e) return;
  if (e->have_sim) hs_sim_free(&e->sim);
  hs_cvode_free(&e->cv);
  hs_dopri_free(&e->dp);
  hs_rosw_free(&e->rw);
  hs_loop_free(&e->loop);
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

int hs_experiment_create(const hs_experiment_params *p, hs_experiment **out, hs_error *err) {
  return hs_experiment_create_checked(p, 1, out, err);
}

int hs_experiment_create_checked(const hs_experiment_params *p, int check, hs_experiment **out,
                                 hs_error *err) {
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
  if ((rc = hs_sim_steps_per(sp->output_interval, sp->dt, "solver.output_interval_s", &out_every, err)))
    goto fail;
  if (p->control.sample_period > 0.0 &&
      (rc = hs_sim_steps_per(p->control.sample_period, sp->dt, "control.sample_period_s", &ctl_every,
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
      sp->method != HS_METHOD_ROSW && sp->method != HS_METHOD_HEUN &&
      sp->method != HS_METHOD_AB3 && sp->method != HS_METHOD_AUTO) {
    rc = hs_error_set(err, HS_EINVAL,
                      "solver.method = %d: must be auto, rk4, heun, ab3, bdf, adams, dopri5 "
                      "or rosenbrock",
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
  /* the step against the plant's modes is checked when the run starts (hs_sim_run):
   * a step too long for one is a failed simulation, exit 1, naming the mode */
  e->cfg.step_check = 1;
  e->cfg.substeps_auto = sp->substeps_auto;
  e->cfg.dense_jacobian = sp->dense_jacobian;

  if ((rc = hs_loop_create(p, HS_LOOP_SCENARIO, &e->loop, err))) goto fail;
  if ((rc = hs_loop_ilc_prepare(p, e->loop, err))) goto fail;
  const hs_model *m = e->m = hs_loop_model(e->loop);
  hs_arm_base_point(&m->arm, 0.0, e->a0);
  for (int i = 0; i < m->njoints && i < 2; ++i) {
    e->mon_p[e->mon_np++] = m->off_pa[i];
    e->mon_p[e->mon_np++] = m->off_pb[i];
    e->mon_s[e->mon_ns++] = m->off_valve[i] + m->valve[i].off_spool;
  }
  if ((rc = hs_sim_create(&e->sim, m, err))) goto fail;
  e->have_sim = 1;
  e->cont = hs_loop_continuous(e->loop);
  e->nc = hs_loop_nc(e->loop);
  if (e->cont && (rc = hs_sim_set_continuous(&e->sim, e->cont, err))) goto fail;
  if (sp->method == HS_METHOD_DOPRI5 && (rc = hs_dopri_create(m, e->cont, &e->dp, err)))
    goto fail;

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
  /* the plant at rest; under continuous control the controller's states at t = 0 */
  hs_loop_initial_state(e->loop, e->x0);
  memcpy(e->x, e->x0, sizeof(double) * (size_t)(m->nx + e->nc));
  if (sp->method == HS_METHOD_CVODE_BDF || sp->method == HS_METHOD_CVODE_ADAMS ||
      sp->method == HS_METHOD_ROSW) {
    /* the initial state (with the controller's) is one of the pattern's probe states */
    if (sp->method == HS_METHOD_ROSW) rc = hs_rosw_create(m, e->cont, e->x, &e->rw, err);
    else rc = hs_cvode_create_ex(m, sp->method, e->cont, sp->dense_jacobian, e->x, &e->cv, err);
    if (rc) goto fail;
    memcpy(e->x, e->x0, sizeof(double) * (size_t)(m->nx + e->nc));
  }
  if (check && (rc = hs_sampled_loop_check(p, err))) goto fail;
  *out = e;
  return HS_OK;
fail:
  exp_release(e);
  return rc;
}

/* Follows the hydraulic summary quantities at the sample times (controller samples and
 * the final state): the lowest chamber pressure, the largest spool opening and supply
 * flow, and the supply energy by the trapezoid rule between successive samples. A sample
 * is taken in two parts: its state's (monitor_state) and its supply flow's
 * (monitor_flow); under mon_defer the flow comes from the run loop's derivative at the
 * sampled state, one step later (monitor_flush). */
static void monitor_state(hs_experiment *e, double t, const double *x) {
  if (!e->mon.started) {
    e->mon.started = 1;
    e->mon.p_min = INFINITY;
  }
  e->mon.t_seen = t;
  for (int j = 0; j < e->mon_np; ++j) {
    const double p = x[e->mon_p[j]];
    if (p < e->mon.p_min) {
      e->mon.p_min = p;
      e->mon.p_min_time = t;
    }
  }
  for (int i = 0; i < e->mon_ns; ++i) {
    const double sp = fabs(x[e->mon_s[i]]);
    if (sp > e->mon.spool_peak) e->mon.spool_peak = sp;
  }
}

static void monitor_flow(hs_experiment *e, double t, double qs, double ps) {
  const double power = (ps - e->m->p_tank) * qs;
  if (!e->mon.flow_started) e->mon.flow_started = 1;
  else e->mon.energy += 0.5 * (power + e->mon.power_last) * (t - e->mon.t_last);
  e->mon.t_last = t;
  e->mon.power_last = power;
  e->mon.qs_last = qs;
  e->mon.ps_last = ps;
  if (qs > e->mon.qs_peak) e->mon.qs_peak = qs;
}

/* The pending sample's flow: the run loop's, if a step has been taken from the sampled
 * state since; otherwise the state is still x, and it is evaluated here. */
static void monitor_flush(hs_experiment *e, const double *x) {
  if (!e->mon.pending) return;
  e->mon.pending = 0;
  double qs, ps;
  if (e->sim.q_supply_new) {
    qs = e->sim.q_supply;
    ps = e->m->p_supply;
  } else {
    ps = hs_model_supply(e->m, x, &qs);
  }
  monitor_flow(e, e->mon.t_pend, qs, ps);
}

/* One sample at t (a no-op for a time already taken), its flow evaluated now. */
static void monitor_sample(hs_experiment *e, double t, const double *x) {
  monitor_flush(e, x);
  if (e->mon.started && !(t > e->mon.t_seen)) return;
  double qs;
  const double ps = hs_model_supply(e->m, x, &qs); /* the power unit's sag included */
  monitor_state(e, t, x);
  monitor_flow(e, t, qs, ps);
}

/* A controller sample: its flow left to the step that follows it (mon_defer). */
static void monitor_sample_deferred(hs_experiment *e, double t, const double *x) {
  monitor_flush(e, x);
  if (e->mon.started && !(t > e->mon.t_seen)) return;
  monitor_state(e, t, x);
  e->mon.pending = 1;
  e->mon.t_pend = t;
  e->sim.q_supply_new = 0;
}

static int exp_controller(void *ctx, double t, const double *x, double u[2]) {
  hs_experiment *e = ctx;
  if (e->mon_defer) monitor_sample_deferred(e, t, x);
  else monitor_sample(e, t, x);
  e->t_sampled = t;
  int rc = hs_loop_sample(e->loop, t, x, u);
  if (rc) return rc;
  if (e->sample_hook && !e->cont) e->sample_hook(e->sample_ctx, t, x, u);
  return 0;
}

/* One record row at (t, x) with the command u_now shown (see experiment.h). */
void hs_record_row(hs_loop *L, double t, const double *x, const double u_now[2],
                   const double *supply, double *r) {
  const hs_model *m = hs_loop_model(L);
  double q[3], qd[3], ee[2], vel[2], fk[2], a0[2];
  hs_arm_base_point(&m->arm, 0.0, a0);
  hs_model_coords(m, x, q, qd);
  hs_arm_ee_fixed_fk(&m->arm, q, qd, ee, vel, fk);
  const double ee_fk[4] = {ee[0], ee[1], fk[0], fk[1]};
  hs_loop_view v;
  hs_loop_view_at(L, t, x, ee_fk, u_now, &v);
  /* the supply stage once for the row: the caller's (a monitor that has just sampled
   * this state), or evaluated here */
  double qs, ps;
  if (supply) {
    qs = supply[0];
    ps = supply[1];
  } else {
    ps = hs_model_supply(m, x, &qs);
  }
  r[HS_REC_T] = t;
  for (int i = 0; i < 2; ++i) {
    r[HS_REC_THETA1 + i] = q[1 + i];
    r[HS_REC_THETA1_REF + i] = v.theta_ref[i];
    r[HS_REC_THETA1_SP + i] = v.setpoint[i];
    r[HS_REC_OMEGA1 + i] = qd[1 + i];
    if (i >= m->njoints) { /* joint 2 held rigid: no chambers, valve or command; a record
                              holds finite numbers (its readers refuse others), so 0 */
      r[HS_REC_PA1 + 2 * i] = r[HS_REC_PB1 + 2 * i] = r[HS_REC_TORQUE1 + i] = 0.0;
      r[HS_REC_SPOOL1 + i] = r[HS_REC_U1 + i] = r[HS_REC_QA1 + i] = 0.0;
      continue;
    }
    double pa = x[m->off_pa[i]], pb = x[m->off_pb[i]];
    r[HS_REC_PA1 + 2 * i] = pa - HS_P_ATM;
    r[HS_REC_PB1 + 2 * i] = pb - HS_P_ATM;
    r[HS_REC_TORQUE1 + i] = m->actuator[i].p.displacement * (pa - pb);
    const hs_valve *vv = &m->valve[i];
    double spool = x[m->off_valve[i] + vv->off_spool];
    r[HS_REC_SPOOL1 + i] = spool;
    r[HS_REC_U1 + i] = v.u[i];
    double qa, qb;
    hs_valve_flows(vv, spool, ps, m->p_tank, pa, pb, &qa, &qb);
    r[HS_REC_QA1 + i] = qa;
  }
  r[HS_REC_TWIST] = q[0];
  r[HS_REC_TWIST_RATE] = qd[0];
  r[HS_REC_TWIST_EST] = v.twist_est;
  r[HS_REC_X_EE] = ee[0];
  r[HS_REC_Y_EE] = ee[1];
  r[HS_REC_X_REF] = v.desired[0];
  r[HS_REC_Y_REF] = v.desired[1];
  r[HS_REC_X_ENC] = a0[0] + fk[0];
  r[HS_REC_Y_ENC] = a0[1] + fk[1];
  r[HS_REC_DX_TWIST] = ee[0] - r[HS_REC_X_ENC];
  r[HS_REC_DY_TWIST] = ee[1] - r[HS_REC_Y_ENC];
  r[HS_REC_X_CAM] = v.ee_camera[0];
  r[HS_REC_Y_CAM] = v.ee_camera[1];
  r[HS_REC_V_EE] = hypot(vel[0], vel[1]);
  r[HS_REC_QS] = qs;
  r[HS_REC_PS] = ps - HS_P_ATM;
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
  /* a row at the instant just sampled (the same t, computed the same way) needs no step
   * count: the test below is false there */
  if (!e->cont && !(t == e->t_sampled)) {
    const long k = lround(t / e->cfg.dt);
    if (k % e->cfg.control_every == 0 &&
        (isnan(e->t_sampled) || k != lround(e->t_sampled / e->cfg.dt))) {
      int rc = exp_controller(e, t, x, u_now);
      if (rc) return rc;
    }
  }
  /* under continuous control without sampled instruments the rows are the monitor's
   * samples (a no-op where a controller sample at t came first) */
  monitor_sample(e, t, x);
  double supply[2], *sup = NULL;
  if (e->mon.started && e->mon.t_last == t) {
    supply[0] = e->mon.qs_last;
    supply[1] = e->mon.ps_last;
    sup = supply;
  }
  hs_record_row(e->loop, t, x, u_now, sup, rec->data + rec->nrow * HS_REC_NCOL);
  ++rec->nrow;
  if (e->progress) return e->progress(e->progress_ctx, t, e->cfg.duration);
  return 0;
}

/* The run's start: the initial state (and the continuous controller's states at t = 0,
 * no derivative kick), the instruments and controllers reset, the record emptied. */
static void run_begin(hs_experiment *e) {
  hs_loop_initial_state(e->loop, e->x);
  e->rec.nrow = 0;
  memset(&e->mon, 0, sizeof e->mon);
  e->t_sampled = NAN;
}

/* The run's end: the final state closes the last interval of the hydraulic monitor. */
static void run_end(hs_experiment *e) {
  if (e->rec.nrow > 0)
    monitor_sample(e, e->rec.data[(e->rec.nrow - 1) * HS_REC_NCOL + HS_REC_T], e->x);
}

int hs_experiment_lane_begin(hs_experiment *e, hs_lane_parts *lp) {
  run_begin(e);
  e->mon_defer = e->sim.capture_supply = 0; /* the lanes' kernel has no capture */
  memset(lp, 0, sizeof *lp);
  if (e->cv || e->dp || e->rw || e->cont) return 0;
  lp->sim = &e->sim;
  lp->cfg = &e->cfg;
  lp->x = e->x;
  lp->controller = exp_controller;
  lp->observer = exp_observer;
  lp->ctx = e;
  return 1;
}

void hs_experiment_lane_end(hs_experiment *e) { run_end(e); }

int hs_experiment_run(hs_experiment *e, hs_error *err) {
  run_begin(e);
  const double u0[2] = {0.0, 0.0};
  /* continuous: the sample callback only where an instrument is sampled by nature */
  hs_controller_fn ctl = exp_controller;
  if (e->cont && !hs_loop_needs_sampler(e->loop)) ctl = NULL;
  e->mon_defer = !e->cv && !e->dp && !e->rw && !e->cont && e->m->off_supply < 0 &&
                 e->cfg.control_every == 1;
  e->sim.capture_supply = e->mon_defer;
  int rc;
  if (e->cv) rc = hs_cvode_run(e->cv, &e->cfg, e->x, u0, ctl, e, exp_observer, e, err);
  else if (e->dp) rc = hs_dopri_run(e->dp, &e->cfg, e->x, u0, ctl, e, exp_observer, e, err);
  else if (e->rw) rc = hs_rosw_run(e->rw, &e->cfg, e->x, u0, ctl, e, exp_observer, e, err);
  else rc = hs_sim_run(&e->sim, &e->cfg, e->x, u0, ctl, e, exp_observer, e, err);
  if (rc == HS_OK) run_end(e);
  return rc;
}

int hs_experiment_closed_loop_size(const hs_experiment *e) {
  if (!e->cont || hs_loop_needs_sampler(e->loop)) return -1;
  return e->m->nx + e->nc;
}

int hs_experiment_closed_loop_init(hs_experiment *e, double *y0) {
  if (hs_experiment_closed_loop_size(e) < 0) return HS_EINVAL;
  hs_loop_initial_state(e->loop, y0);
  return HS_OK;
}

int hs_experiment_closed_loop_rhs(hs_experiment *e, double t, const double *y, double *ydot) {
  if (hs_experiment_closed_loop_size(e) < 0) return HS_EINVAL;
  double u[2];
  int rc = e->cont->fn(e->cont->ctx, t, y, y + e->m->nx, u, ydot + e->m->nx);
  return rc ? rc : hs_plant_deriv(e->m, t, y, u, ydot, NULL);
}

const hs_record *hs_experiment_record(const hs_experiment *e) { return &e->rec; }
const hs_model *hs_experiment_model(const hs_experiment *e) { return e->m; }
const hs_traj *hs_experiment_traj(const hs_experiment *e) { return hs_loop_traj(e->loop); }
int hs_experiment_learn_info(const hs_experiment *e, hs_loop_learn_info *info) {
  return hs_loop_learn_info_get(e->loop, info);
}
int hs_experiment_set_controller(hs_experiment *e, hs_loop_controller_fn fn, void *ctx,
                                 hs_loop_user_mode mode, hs_error *err) {
  return hs_loop_set_controller(e->loop, fn, ctx, mode, err);
}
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
  s->ik_failures = hs_loop_ik_failures(e->loop);
  s->twist_rejects = hs_loop_twist_rejects(e->loop);
  s->steps = e->sim.steps;
  s->sim_time = (double)e->sim.steps * e->cfg.dt;
  s->substeps_max = e->sim.substeps_max;
  s->steps_subdivided = e->sim.steps_subdivided;
  s->method = e->cv || e->dp || e->rw ? e->cfg.method : e->sim.method_used;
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
  const hs_traj *tr = hs_loop_traj(e->loop);
  s->cartesian = tr->cartesian;
  s->ref_length = tr->length;
  s->ref_duration = tr->cartesian ? tr->end_time - e->p.traj.start_time : 0.0;
  for (int i = 0; i < 2; ++i) {
    s->torque_max[i] = -INFINITY;
    s->torque_min[i] = INFINITY;
  }
  hs_record_cut_errors(rec, tr, 0, -1, &s->cut_max_error, &s->cut_rms_error);
  s->cycles_late = hs_record_cycles_late(rec, tr);
  hs_record_standstill(rec, HS_STANDSTILL_REST_S, s->standstill_cmd_rms,
                       &s->standstill_supply_flow, NULL);
  if (n == 0) return;
  const double t_end = rec->data[(n - 1) * HS_REC_NCOL + HS_REC_T];
  s->motion_start = hs_traj_motion_start(tr, t_end);
  hs_traj_point fin;
  hs_traj_eval(tr, t_end, &fin);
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
  for (int i = e->m->njoints; i < 2; ++i) /* joint 2 held rigid: it has no torque */
    s->peak_torque[i] = s->peak_torque_time[i] = s->torque_max[i] = s->torque_max_time[i] =
        s->torque_min[i] = s->torque_min_time[i] = NAN;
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
