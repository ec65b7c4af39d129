/* PD joint control with vision-based set-point modification (paper 000 sec. 2e) and
 * its conventional counterpart. See control.h for the geometry. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "hscara/control.h"

void hs_control_params_default(hs_control_params *p) {
  memset(p, 0, sizeof *p);
  p->mode = HS_SETPOINT_COMPENSATED;
  for (int i = 0; i < 2; ++i) hs_pid_params_default(&p->joint[i]);
  p->sample_period = 0.0;
  p->elbow = 1;
  p->twist_limit = 0.0;
  p->twist_gain = 1.0;
  p->twist_filter_time = 0.0;
  hs_motion_params_default(&p->motion);
  hs_dob_params_default(&p->dob);
  hs_cascade_params_default(&p->cascade);
  hs_plant_params_unset(&p->model.plant);
  p->model.cut_force = NAN;
  p->gain_displacement = 4.0e-5;
  hs_ilc_params_default(&p->ilc);
  hs_rls_params_default(&p->rls);
  p->force_crossover = 0.0;
}

int hs_controller_init(hs_controller *c, const hs_control_params *p, const hs_arm *arm,
                       double h, const double u_max[2], hs_error *err) {
  if (p->mode != HS_SETPOINT_CONVENTIONAL && p->mode != HS_SETPOINT_COMPENSATED &&
      p->mode != HS_SETPOINT_OPEN_LOOP)
    return hs_error_set(err, HS_EINVAL,
                        "control.mode = %d: must be conventional (0), compensated (1) or "
                        "open_loop (2)", (int)p->mode);
  if (p->elbow != 1 && p->elbow != -1)
    return hs_error_set(err, HS_EINVAL, "control.elbow = %d: must be +1 or -1", p->elbow);
  if (!(isfinite(p->sample_period) && p->sample_period >= 0.0))
    return hs_error_set(err, HS_EINVAL, "control.sample_period_s = %g: must be >= 0",
                        p->sample_period);
  if (!(isfinite(p->twist_limit) && p->twist_limit >= 0.0))
    return hs_error_set(err, HS_EINVAL, "control.twist_limit_rad = %g: must be >= 0",
                        p->twist_limit);
  if (!(isfinite(p->twist_gain) && fabs(p->twist_gain) <= 10.0))
    return hs_error_set(err, HS_EINVAL, "control.twist_gain = %g: must be in [-10, 10]",
                        p->twist_gain);
  if (!(isfinite(p->twist_filter_time) && p->twist_filter_time >= 0.0))
    return hs_error_set(err, HS_EINVAL, "control.twist_filter_time_s = %g s: must be >= 0",
                        p->twist_filter_time);
  memset(c, 0, sizeof *c);
  c->h = h;
  static const char *const names[2] = {"control.joint1", "control.joint2"};
  for (int i = 0; i < 2; ++i) {
    int rc = hs_pid_init(&c->pid[i], &p->joint[i], h, u_max[i], names[i], err);
    if (rc) return rc;
  }
  if (p->evaluation != HS_EVAL_SAMPLED && p->evaluation != HS_EVAL_CONTINUOUS)
    return hs_error_set(err, HS_EINVAL,
                        "control.evaluation = %d: must be sampled (0) or continuous (1)",
                        (int)p->evaluation);
  c->p = *p;
  c->arm = arm;
  hs_arm_base_point(arm, 0.0, c->a0);
  int n = 0;
  for (int i = 0; i < 2; ++i) {
    c->xc_int[i] = p->joint[i].ti > 0.0 ? n++ : -1;
    c->xc_der[i] = p->joint[i].td > 0.0 ? n++ : -1;
  }
  c->xc_phi = p->mode == HS_SETPOINT_COMPENSATED && p->twist_filter_time > 0.0 ? n++ : -1;
#ifdef HS_TEST_EXTRA_CONTROLLER_STATE
  ++n; /* the command monitor (below), last */
#endif
  c->nxc = n;
  return HS_OK;
}

int hs_controller_nstates(const hs_controller *c) { return c->nxc; }

int hs_controller_states(hs_controller *c, const char *unit, hs_state_ref *out, int max) {
  static const char *const prefix[2] = {"pid1", "pid2"};
  int n = 0;
  for (int i = 0; i < 2; ++i)
    n += hs_pid_states(&c->pid[i], prefix[i], i, unit, out + (n < max ? n : max),
                       n < max ? max - n : 0);
  if (c->p.mode == HS_SETPOINT_COMPENSATED && c->p.twist_filter_time > 0.0) {
    if (n < max) { /* a filter of the twist estimate, an angle: within +-pi */
      hs_controller_state_declare(&out[n].info, "twist_filter", "rad", -HS_PI, HS_PI, 1e-2, -1);
      out[n].value = &c->phi_filt;
    }
    ++n;
  }
  return n;
}

int hs_controller_cont_states(const hs_controller *c, const char *unit, hs_state_info *out,
                              int n) {
  for (int i = 0; i < 2; ++i) {
    char name[HS_STATE_NAME_LEN];
    const int ki = c->xc_int[i], kd = c->xc_der[i];
    if (ki >= 0 && ki < n) {
      snprintf(name, sizeof name, "pid%d_integral", i + 1);
      hs_controller_state_declare(&out[ki], name, unit, -INFINITY, INFINITY, c->pid[i].u_max, i);
    }
    if (kd >= 0 && kd < n) {
      snprintf(name, sizeof name, "pid%d_filter", i + 1);
      hs_controller_state_declare(&out[kd], name, "rad", -INFINITY, INFINITY, 1.0, i);
    }
  }
  if (c->xc_phi >= 0 && c->xc_phi < n)
    hs_controller_state_declare(&out[c->xc_phi], "twist_filter", "rad", -HS_PI, HS_PI, 1.0, -1);
#ifdef HS_TEST_EXTRA_CONTROLLER_STATE
  if (c->nxc - 1 < n) {
    hs_state_info *s = &out[c->nxc - 1];
    hs_controller_state_declare(s, "cmd1_monitor", unit, -c->pid[0].u_max, c->pid[0].u_max,
                                c->pid[0].u_max, 0);
    s->flags = HS_STATE_COMMANDED;
  }
#endif
  return c->nxc;
}

const char *hs_evaluation_name(hs_evaluation e) {
  return e == HS_EVAL_CONTINUOUS ? "continuous" : e == HS_EVAL_SAMPLED ? "sampled" : "?";
}

/* fk of the measured joint angles: the caller's, when it has it */
static void encoder_fk(const hs_controller *c, const hs_control_input *in, double fk[2]) {
  if (in->have_theta_fk) {
    fk[0] = in->theta_fk[0];
    fk[1] = in->theta_fk[1];
  } else {
    hs_arm_fk(c->arm, in->theta[0], in->theta[1], fk);
  }
}

/* The twist from the camera and the encoders (paper 000 sec. 2e): the angle from the
 * encoders' point C_enc = A0 + fk(theta) to the camera's C_cam, or its value when the
 * caller has it (have_twist: the instruments are exact, C_cam = R(phi) C_enc, and the
 * angle is phi up to the rounding of the FK and atan2, about 1e-16 rad) */
static double measured_twist(const hs_controller *c, const hs_control_input *in) {
  if (in->have_twist) return in->twist;
  double fk[2];
  encoder_fk(c, in, fk);
  double c_enc[2] = {c->a0[0] + fk[0], c->a0[1] + fk[1]};
  return hs_twist_estimate(c_enc, in->ee_camera);
}

/* The twist estimate the set points see (before the filter), with the sampled
 * fallback for an implausible one; *rejected set if it was. */
static double cont_twist(const hs_controller *c, const hs_control_input *in, int *rejected) {
  double phi = 0.0;
  *rejected = 0;
  if (in->camera_valid) {
    phi = measured_twist(c, in);
    if (c->p.twist_limit > 0.0 && fabs(phi) > c->p.twist_limit) {
      *rejected = 1;
      phi = c->phi_est;
    }
  }
  return phi;
}

/* The set points for desired point D at the twist phi the modification uses: IK of
 * R(-phi) D - A0 (hs_setpoint_modify). With joint 1 on the column axis (A0 = 0, the
 * default base_radius) a twist of the base is a turn of joint 1 alone,
 * fk(theta1 - phi, theta2) = R(-phi) fk(theta1, theta2), so that IK is the reference's
 * own angles (theta_ref = IK(D), same elbow) with theta1 - phi: no IK and no sincos in
 * the controller's step (the IK's two atan2 put theta1 in (-2 pi, 2 pi]; this keeps the
 * reference's branch, which the joint is on). Elsewhere, the IK. */
static int modified_setpoint(const hs_controller *c, const hs_control_input *in, double phi,
                             double sp[2]) {
  if (c->a0[0] == 0.0 && c->a0[1] == 0.0 && c->p.elbow * in->theta_ref[1] > 0.0) {
    sp[0] = in->theta_ref[0] - phi;
    sp[1] = in->theta_ref[1];
    return HS_OK;
  }
  return hs_setpoint_modify(c->arm, in->desired, phi, c->p.elbow, sp);
}

/* Set points from the filtered estimate; *valid 0 if the IK failed (held set point). */
static void cont_setpoint(const hs_controller *c, const hs_control_input *in, double phi_f,
                          double sp[2], int *valid) {
  sp[0] = in->theta_ref[0];
  sp[1] = in->theta_ref[1];
  *valid = 1;
  if (c->p.mode != HS_SETPOINT_COMPENSATED) return;
  const double phi_used = c->p.twist_gain * phi_f;
  if (phi_used != 0.0 && modified_setpoint(c, in, phi_used, sp) != HS_OK) {
    *valid = 0;
    sp[0] = c->have_setpoint ? c->setpoint[0] : in->theta_ref[0];
    sp[1] = c->have_setpoint ? c->setpoint[1] : in->theta_ref[1];
  }
}

#ifdef HS_TEST_EXTRA_CONTROLLER_STATE
/* tests/test_states.c (test_states_extra): one more state of the continuous controller,
 * the last of xc: valve 1's command through a first-order lag of HS_TEST_MONITOR_TAU (a
 * command monitor's reading), which nothing reads back. Declared with its own name, unit
 * (the command's), range (+-u_max: a lag of a saturated command stays within it), scale
 * (u_max) and flags (the controller computes it, reads it nowhere: COMMANDED alone). */
#define HS_TEST_MONITOR_TAU 1e-3
#endif

void hs_controller_cont_init(const hs_controller *c, const hs_control_input *in, double *xc) {
  int rej;
  const double phi = cont_twist(c, in, &rej);
  if (c->xc_phi >= 0) xc[c->xc_phi] = phi;
  double sp[2];
  int valid;
  cont_setpoint(c, in, phi, sp, &valid);
  for (int i = 0; i < 2; ++i) {
    if (c->xc_int[i] >= 0) xc[c->xc_int[i]] = 0.0;
    if (c->xc_der[i] >= 0)
      xc[c->xc_der[i]] = c->pid[i].p.deriv_weight * sp[i] - in->theta[i];
  }
#ifdef HS_TEST_EXTRA_CONTROLLER_STATE
  xc[c->nxc - 1] = 0.0;
#endif
}

void hs_controller_cont_eval(const hs_controller *c, const hs_control_input *in,
                             const double *xc, double u[2], double *xcdot, double sp_out[2],
                             double *phi_out) {
  int rej = 0, valid;
  /* the estimate moves the set points (and its filter state) only when compensated; else
   * it is only reported, and the derivative (phi_out NULL) skips its FK and atan2 */
  const double phi =
      c->p.mode == HS_SETPOINT_COMPENSATED || phi_out ? cont_twist(c, in, &rej) : 0.0;
  double phi_f = phi;
  if (c->xc_phi >= 0) {
    phi_f = xc[c->xc_phi];
    xcdot[c->xc_phi] = (phi - phi_f) / c->p.twist_filter_time;
  }
  double sp[2];
  cont_setpoint(c, in, phi_f, sp, &valid);
  for (int i = 0; i < 2; ++i) {
    const int ki = c->xc_int[i], kd = c->xc_der[i];
    u[i] = hs_pid_cont_eval(&c->pid[i], sp[i], in->theta_ref_rate[i], in->theta[i],
                            ki >= 0 ? &xc[ki] : NULL, kd >= 0 ? &xc[kd] : NULL,
                            ki >= 0 ? &xcdot[ki] : NULL, kd >= 0 ? &xcdot[kd] : NULL);
  }
#ifdef HS_TEST_EXTRA_CONTROLLER_STATE
  xcdot[c->nxc - 1] = (u[0] - xc[c->nxc - 1]) / HS_TEST_MONITOR_TAU;
#endif
  if (sp_out) {
    sp_out[0] = sp[0];
    sp_out[1] = sp[1];
  }
  if (phi_out) *phi_out = phi;
}

void hs_controller_cont_sample(hs_controller *c, const hs_control_input *in, const double *xc) {
  int rej, valid;
  const double phi = cont_twist(c, in, &rej);
  if (rej) ++c->twist_rejects;
  c->phi_est = phi;
  const double phi_f = c->xc_phi >= 0 ? xc[c->xc_phi] : phi;
  c->phi_filt = phi_f;
  double sp[2];
  cont_setpoint(c, in, phi_f, sp, &valid);
  if (!valid) ++c->ik_failures;
  if (valid || !c->have_setpoint) {
    c->setpoint[0] = sp[0];
    c->setpoint[1] = sp[1];
    c->have_setpoint = 1;
  }
}

void hs_controller_reset(hs_controller *c) {
  for (int i = 0; i < 2; ++i) hs_pid_reset(&c->pid[i]);
  c->phi_est = 0.0;
  c->phi_filt = 0.0;
  c->setpoint[0] = c->setpoint[1] = 0.0;
  c->u[0] = c->u[1] = 0.0;
  c->have_setpoint = 0;
  c->ik_failures = 0;
  c->twist_rejects = 0;
}

int hs_setpoint_modify(const hs_arm *arm, const double d[2], double phi, int elbow,
                       double theta[2]) {
  /* D_local = R(-phi) (D - A(phi)) = R(-phi) D - A0, since A(phi) = R(phi) A0 */
  const double a0[2] = {arm->d[0][0], arm->d[0][1]}; /* hs_arm_base_point at phi = 0 */
  double cph = cos(phi), sph = sin(phi);
  double local[2] = {cph * d[0] + sph * d[1] - a0[0], -sph * d[0] + cph * d[1] - a0[1]};
  return hs_arm_ik(arm, local, elbow, theta);
}

void hs_controller_update(hs_controller *c, const hs_control_input *in, double u[2]) {
  double sp[2] = {in->theta_ref[0], in->theta_ref[1]};
  int valid = 1;
  if (c->p.mode == HS_SETPOINT_COMPENSATED) {
    double phi = 0.0;
    if (in->camera_valid) {
      phi = measured_twist(c, in);
      if (c->p.twist_limit > 0.0 && fabs(phi) > c->p.twist_limit) {
        ++c->twist_rejects;
        phi = c->phi_est; /* keep the last plausible estimate */
      }
    }
    c->phi_est = phi;
    const double T = c->p.twist_filter_time;
    c->phi_filt = T > 0.0 ? c->phi_filt + c->h / (T + c->h) * (phi - c->phi_filt) : phi;
    const double phi_used = c->p.twist_gain * c->phi_filt;
    if (phi_used != 0.0) {
      if (modified_setpoint(c, in, phi_used, sp) != HS_OK) {
        ++c->ik_failures;
        valid = 0;
      }
    }
  }
  if (valid) {
    c->setpoint[0] = sp[0];
    c->setpoint[1] = sp[1];
    c->have_setpoint = 1;
  } else if (!c->have_setpoint) {
    /* nothing valid yet: fall back to the unmodified set point */
    c->setpoint[0] = in->theta_ref[0];
    c->setpoint[1] = in->theta_ref[1];
    c->have_setpoint = 1;
  }
  if (c->ext) hs_motion_setpoint(c->ext, in, c->setpoint);
  for (int i = 0; i < 2; ++i)
    c->u[i] = u[i] =
        hs_pid_update(&c->pid[i], c->setpoint[i], in->theta_ref_rate[i], in->theta[i]);
  if (c->ext) {
    hs_motion_command(c->ext, in, u);
    c->u[0] = u[0];
    c->u[1] = u[1];
  }
}

const char *hs_setpoint_mode_name(hs_setpoint_mode m) {
  switch (m) {
  case HS_SETPOINT_CONVENTIONAL: return "conventional";
  case HS_SETPOINT_COMPENSATED: return "compensated";
  case HS_SETPOINT_OPEN_LOOP: return "open_loop";
  default: return "?";
  }
}

int hs_setpoint_mode_parse(const char *s, hs_setpoint_mode *out) {
  if (!s) return HS_EINVAL;
  if (strcmp(s, "conventional") == 0) *out = HS_SETPOINT_CONVENTIONAL;
  else if (strcmp(s, "compensated") == 0) *out = HS_SETPOINT_COMPENSATED;
  else if (strcmp(s, "open_loop") == 0) *out = HS_SETPOINT_OPEN_LOOP;
  else return HS_EINVAL;
  return HS_OK;
}
