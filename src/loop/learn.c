/* The loop's learning of a repeated cycle, its payload estimate and the cycle's payload
 * schedule. See learn.h, ilc.h, rls.h.
 *
 * The learnt correction is an offset of the joint references (the serial architecture of
 * Bristow et al. 2006, fig. 3): the closed loop from reference to motion has unit gain and
 * small phase below its bandwidth, so a plain gain with a little phase lead learns it
 * robustly, and the correction passes every part of the controller (feedback, feed-forward
 * rows, pre-compensation) as a reference change would; an added valve command would meet
 * the valve's saturation, its flow law and the integrating actuator (a loop from command to
 * angle whose low-frequency gain the feedback suppresses).
 *
 * The error learnt is the end effector's, measured by the camera: at each new frame,
 * e = J(theta_ref)^-1 (D(t_exp) - C_cam), the Cartesian error at the frame's exposure
 * time t_exp = t - latency mapped to joint angles by the inverse Jacobian of the
 * controller's kinematics at the reference. It is recorded at t_exp's place in its cycle
 * and the cycle is learnt once its last exposure is in. */
#include "learn.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/ilc.h"
#include "hscara/rls.h"
#include "hscara/timetable.h"

#define CUT_GUARD 0.02 /* s, no payload estimate this close to a cut (its force is not
                          modelled) */

struct hs_learn {
  hs_model *m;              /* the plant (payload schedule) */
  const hs_model *mb;       /* the controller's model */
  const hs_traj *tr;
  hs_motion *motion;
  double h, t0, period, t_end, latency;
  int count;
  double *payload;          /* count masses (kg), NULL = no schedule */
  hs_ilc *ilc;
  long n;                   /* ILC samples per cycle */
  int rls_on;
  hs_rls rls;
  double m_belief;          /* kg, the controller's payload at create */
  struct learn_mem {
    int rec_cycle;          /* cycle whose errors are being recorded; -1 none */
    int ff_cycle;           /* cycle the feed-forward's payload was last set for */
    int adopted;            /* control.rls.adopt_after_s: cycles whose estimate was adopted */
  } s;
};

static int payload_table(hs_learn *lr, const char *path, hs_error *err) {
  static const char *const names[2] = {"t_s", "payload_mass_kg"};
  static const char key[] = "traj.cycle.payload_file";
  hs_timetable tb;
  int rc = hs_timetable_read(&tb, path, 1, HS_INTERP_HOLD, key, names, err);
  if (rc) return rc;
  for (long r = 0; r < tb.nrows; ++r)
    if (!(tb.v[r] >= 0.0 && tb.v[r] <= 1e3)) {
      rc = hs_error_set(err, HS_EINVAL, "%s: %s: data row %ld (t = %g s): payload_mass_kg = "
                        "%g kg: must be in [0, 1000] kg", key, path, r + 1, tb.t[r], tb.v[r]);
      hs_timetable_free(&tb);
      return rc;
    }
  lr->payload = malloc(sizeof(double) * (size_t)lr->count);
  if (!lr->payload) {
    hs_timetable_free(&tb);
    return hs_error_set(err, HS_ENOMEM, "%s: cannot allocate", key);
  }
  for (int k = 0; k < lr->count; ++k)
    hs_timetable_eval(&tb, lr->t0 + k * lr->period, &lr->payload[k], NULL);
  hs_timetable_free(&tb);
  return HS_OK;
}

int hs_learn_create(const hs_experiment_params *p, hs_loop_inputs inputs, hs_model *m,
                    const hs_model *mb, const hs_traj *tr, hs_motion *motion, double h,
                    hs_learn **out, hs_error *err) {
  *out = NULL;
  const int sched = p->traj.cycle.payload_file[0] != '\0';
  const int ilc = p->control.ilc.enabled, rls = p->control.rls.enabled;
  if (!sched && !ilc && !rls) return HS_OK;
  const char *what = ilc ? "control.ilc.enabled" : rls ? "control.rls.enabled"
                                                       : "traj.cycle.payload_file";
  /* the estimate adopted during the move (control.rls.adopt_after_s) needs no cycle */
  const int any_traj = rls && p->control.rls.adopt_after > 0.0 && !ilc && !sched;
  if (p->traj.kind != HS_TRAJ_CYCLE && !any_traj)
    return hs_error_set(err, HS_EINVAL, "%s: applies to a repeated cycle (traj.kind cycle), "
                        "not %s%s", what, hs_traj_kind_name(p->traj.kind),
                        rls && !ilc && !sched ? " (control.rls.adopt_after_s > 0 adopts the "
                                                "estimate inside a single move)" : "");
  if (p->control.evaluation == HS_EVAL_CONTINUOUS)
    return hs_error_set(err, HS_EINVAL, "%s: needs sampled control (control.evaluation = "
                        "sampled)", what);
  if ((ilc || rls) && inputs != HS_LOOP_SCENARIO)
    return hs_error_set(err, HS_EINVAL, "%s: learns the scenario's own cycle; the references "
                        "or commands come from outside here", ilc ? "control.ilc.enabled"
                                                                  : "control.rls.enabled");
  if ((ilc || rls) && p->control.mode == HS_SETPOINT_OPEN_LOOP)
    return hs_error_set(err, HS_EINVAL, "%s: there is no controller (control.mode = "
                        "open_loop)", ilc ? "control.ilc.enabled" : "control.rls.enabled");
  if (rls && !motion)
    return hs_error_set(err, HS_EINVAL, "control.rls.enabled: the payload estimate feeds the "
                        "feed-forward (control.ff.joint1_gain / joint2_gain > 0); there is none");
  hs_learn *lr = calloc(1, sizeof *lr);
  if (!lr) return hs_error_set(err, HS_ENOMEM, "loop: cannot allocate the learning");
  int rc = HS_OK;
  lr->m = m;
  lr->mb = mb;
  lr->tr = tr;
  lr->motion = motion;
  lr->h = h;
  lr->t0 = p->traj.start_time;
  lr->period = tr->cycle_period;
  lr->count = p->traj.cycle.count;
  lr->t_end = tr->end_time;
  lr->latency = p->sense.camera_latency;
  lr->m_belief = mb->arm.p.payload_mass;
  if (sched && (rc = payload_table(lr, p->traj.cycle.payload_file, err))) goto fail;
  if (ilc) {
    lr->n = (long)floor(lr->period / h + 0.5) + 1;
    if ((rc = hs_ilc_create(&p->control.ilc, 2, lr->n, h, &lr->ilc, err))) goto fail;
  }
  if (rls) {
    if ((rc = hs_rls_init(&lr->rls, &p->control.rls, mb, h, err))) goto fail;
    if ((rc = hs_motion_payload_enable(motion, tr, p->solver.duration, err))) goto fail;
    lr->rls_on = 1;
  }
  hs_learn_reset(lr);
  *out = lr;
  return HS_OK;
fail:
  hs_learn_free(&lr);
  return rc;
}

void hs_learn_free(hs_learn **lrp) {
  if (!lrp || !*lrp) return;
  hs_learn *lr = *lrp;
  hs_ilc_free(&lr->ilc);
  free(lr->payload);
  free(lr);
  *lrp = NULL;
}

void hs_learn_reset(hs_learn *lr) {
  if (lr->ilc) hs_ilc_reset(lr->ilc);
  if (lr->rls_on) {
    hs_rls_reset(&lr->rls);
    hs_motion_set_payload(lr->motion, 0.0);
  }
  lr->s.rec_cycle = -1;
  lr->s.ff_cycle = 0;
  lr->s.adopted = 0;
}

int hs_learn_needs_camera(const hs_learn *lr) { return lr && lr->ilc; }

hs_ilc *hs_learn_ilc(hs_learn *lr) { return lr ? lr->ilc : NULL; }

/* The cycle t falls in, or -1 outside the cycles. */
static int cycle_of(const hs_learn *lr, double t) {
  if (!(lr->period > 0.0)) return t < lr->t0 ? -1 : 0; /* one move */
  if (t < lr->t0 || t >= lr->t_end) return -1;
  int k = (int)floor((t - lr->t0) / lr->period);
  return k < 0 ? 0 : (k >= lr->count ? lr->count - 1 : k);
}

void hs_learn_plant(hs_learn *lr, double t) {
  if (!lr->payload) return;
  int k = t < lr->t0 ? 0 : (int)floor((t - lr->t0) / lr->period);
  if (k >= lr->count) k = lr->count - 1;
  if (k < 0) k = 0;
  hs_model_set_payload(lr->m, lr->payload[k], NULL); /* checked at create */
}

static long index_in(const hs_learn *lr, double t, int k) {
  return lround((t - lr->t0 - k * lr->period) / lr->h);
}

static void ilc_sample(hs_learn *lr, double t, const hs_sense_out *so, hs_control_input *in,
                       const double ref_offset[2]) {
  /* learn the cycle whose last exposure is in */
  const double te = t - lr->latency;
  const int ke = cycle_of(lr, te);
  if (ke != lr->s.rec_cycle) {
    if (lr->s.rec_cycle >= 0) hs_ilc_update(lr->ilc);
    lr->s.rec_cycle = ke;
  }
  const double th_ref[2] = {in->theta_ref[0], in->theta_ref[1]};
  const int k = cycle_of(lr, t);
  /* the plan follows the offsets: joint 1's own reference offset (a linearisation's input)
   * reaches the LQG's regulation through hs_motion_set_loop_offset already, so only the
   * learnt part is added here for it (both would count it twice: the linearised loop
   * moved joint 1 by 2 rad per rad of offset where the learning's correction moves it by
   * 1, and the analysis disagreed with the runs by that factor) */
  double du[2] = {0.0, ref_offset[1]};
  if (k >= 0) {
    const long i = index_in(lr, t, k);
    for (int j = 0; j < 2; ++j) {
      const double c = hs_ilc_correction(lr->ilc, j, i);
      du[j] += c;
      in->theta_ref[j] += c;
    }
  }
  if (lr->motion) hs_motion_set_reference_offset(lr->motion, du);
  if (ke < 0 || !so->camera_new || !so->camera_valid) return;
  double d[2], th[2];
  if (lr->latency > 0.0) {
    hs_traj_point tp;
    if (hs_traj_eval(lr->tr, te, &tp) != HS_OK) return;
    memcpy(d, tp.pos, sizeof d);
    memcpy(th, tp.theta, sizeof th);
  } else {
    memcpy(d, in->desired, sizeof d);
    th[0] = th_ref[0] - ref_offset[0]; /* the trajectory's own reference */
    th[1] = th_ref[1] - ref_offset[1];
  }
  double J[2][2];
  hs_arm_jacobian(&lr->mb->arm, th[0], th[1], J);
  const double det = J[0][0] * J[1][1] - J[0][1] * J[1][0];
  if (!(fabs(det) > 1e-9)) return;
  const double ex = d[0] - so->ee_camera[0], ey = d[1] - so->ee_camera[1];
  const double e[2] = {(J[1][1] * ex - J[0][1] * ey) / det, (-J[1][0] * ex + J[0][0] * ey) / det};
  hs_ilc_record(lr->ilc, index_in(lr, te, ke), e);
}

void hs_learn_sample(hs_learn *lr, double t, const hs_sense_out *so, hs_control_input *in,
                     const double ref_offset[2]) {
  if (lr->ilc) ilc_sample(lr, t, so, in, ref_offset);
  if (lr->rls_on) {
    const double adopt = lr->rls.p.adopt_after;
    const int k = cycle_of(lr, t);
    /* adopted in the move: no update before it starts (the loop settling from the rest
     * state is no information on the payload, and its transient throws the estimate) */
    int update = !(adopt > 0.0) || k >= 0;
    double c0, c1;
    if (k >= 0 && lr->tr->p.cycle.cut_force > 0.0 && !hs_traj_cycle_cut(lr->tr, k, &c0, &c1))
      update = !(t > c0 - CUT_GUARD && t < c1 + CUT_GUARD);
    const double phi = lr->motion ? hs_motion_twist_estimate(lr->motion) : 0.0;
    hs_rls_sample(&lr->rls, phi, so->theta, so->pa, so->pb, update);
    /* the feed-forward takes the estimate at each cycle's start: a cycle is planned with
     * one payload (the estimate's transients within a move do not reach the valves) */
    if (adopt > 0.0) {
      /* once per move, adopt_after_s after its start */
      if (k >= lr->s.adopted && t >= lr->t0 + k * lr->period + adopt - 0.5 * lr->h) {
        hs_motion_set_payload(lr->motion, hs_rls_estimate(&lr->rls) - lr->m_belief);
        lr->s.adopted = k + 1;
      }
    } else if (k > lr->s.ff_cycle) {
      hs_motion_set_payload(lr->motion, hs_rls_estimate(&lr->rls) - lr->m_belief);
      lr->s.ff_cycle = k;
    }
  }
}

size_t hs_learn_mem_size(const hs_learn *lr) {
  return sizeof lr->s + sizeof lr->rls.s + (lr->ilc ? hs_ilc_mem_size(lr->ilc) : 0);
}

void hs_learn_mem_save(const hs_learn *lr, void *buf) {
  char *b = buf;
  memcpy(b, &lr->s, sizeof lr->s);
  b += sizeof lr->s;
  memcpy(b, &lr->rls.s, sizeof lr->rls.s);
  b += sizeof lr->rls.s;
  if (lr->ilc) hs_ilc_mem_save(lr->ilc, b);
}

void hs_learn_mem_restore(hs_learn *lr, const void *buf) {
  const char *b = buf;
  memcpy(&lr->s, b, sizeof lr->s);
  b += sizeof lr->s;
  memcpy(&lr->rls.s, b, sizeof lr->rls.s);
  b += sizeof lr->rls.s;
  if (lr->ilc) hs_ilc_mem_restore(lr->ilc, b);
}

void hs_learn_info(const hs_learn *lr, hs_loop_learn_info *info) {
  memset(info, 0, sizeof *info);
  info->payload_estimate = NAN;
  info->plant_payload = lr->m->arm.p.payload_mass;
  info->payload_schedule = lr->payload != NULL;
  if (lr->ilc) {
    info->ilc = 1;
    info->ilc_cycles = hs_ilc_iterations(lr->ilc);
    info->ilc_converged_at = hs_ilc_converged_at(lr->ilc);
    info->ilc_last_error = hs_ilc_last_error(lr->ilc);
    info->ilc_last_change = hs_ilc_last_change(lr->ilc);
  }
  if (lr->rls_on) {
    info->rls = 1;
    info->payload_estimate = hs_rls_estimate(&lr->rls);
    info->rls_updates = hs_rls_updates(&lr->rls);
  }
}
