/* The per-joint disturbance observer and the inner load-pressure loop. See dob.h. */
#include "hscara/dob.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/control.h"
#include "hscara/damping.h"
#include "hscara/motion.h"
#include "hscara/plant.h"

/* filtered signals: q = (phi, theta1, theta2) and the hydraulic torques of the joints */
enum { S_PHI, S_TH1, S_TH2, S_T1, S_T2, S_N };

struct hs_dob {
  hs_dob_params p;
  const hs_model *m;
  double h, kp1;
  double ad[3][3], bd[3];   /* the Q filter at h, exact zero-order hold */
  double wq, zq;
  int nj;
  double dm[2], cl[2], vt4b[2], k_col;
  struct dob_mem {
    double y[S_N][3];       /* each signal's filter state (lag, value, rate) */
    double d[2], d_prev[2]; /* N m, estimate now and at the last sample */
    double ei;              /* command units, the integral of joint 1's absolute-angle error */
    double e_abs;           /* rad, that error at the last sample */
    int primed;
  } s;
};

void hs_dob_params_default(hs_dob_params *p) {
  memset(p, 0, sizeof *p);
  p->bandwidth = 20.0;
  p->damping = 0.70710678118654752;
  p->gain[0] = p->gain[1] = 1.0;
  p->twist_gain = 0.0;
  p->pl_gain[0] = p->pl_gain[1] = 0.5;
}

int hs_dob_active(const hs_dob_params *p) { return p->enabled || p->pl_enabled; }

int hs_dob_create(const hs_dob_params *p, const hs_model *m, double h, double kp1,
                  hs_dob **out, hs_error *err) {
  *out = NULL;
  if (!(isfinite(p->bandwidth) && p->bandwidth > 0.0))
    return hs_error_set(err, HS_EINVAL, "control.dob.bandwidth_Hz = %g Hz: must be > 0",
                        p->bandwidth);
  if (!(isfinite(p->damping) && p->damping > 0.0 && p->damping <= 10.0))
    return hs_error_set(err, HS_EINVAL, "control.dob.damping = %g: must be in (0, 10]",
                        p->damping);
  for (int j = 0; j < 2; ++j) {
    if (!(isfinite(p->gain[j]) && p->gain[j] >= 0.0 && p->gain[j] <= 2.0))
      return hs_error_set(err, HS_EINVAL, "control.dob.joint%d_gain = %g: must be in [0, 2]",
                          j + 1, p->gain[j]);
    if (!(isfinite(p->pl_gain[j]) && p->pl_gain[j] >= 0.0 && p->pl_gain[j] <= 100.0))
      return hs_error_set(err, HS_EINVAL, "control.pressure_loop.joint%d_gain = %g: must be "
                          "in [0, 100]", j + 1, p->pl_gain[j]);
  }
  if (!(isfinite(p->ee_ti) && p->ee_ti >= 0.0))
    return hs_error_set(err, HS_EINVAL, "control.dob.ee_integral_time_s = %g s: must be >= 0 "
                        "(0 = no integral)", p->ee_ti);
  if (!(isfinite(p->twist_gain) && p->twist_gain >= 0.0 && p->twist_gain <= 2.0))
    return hs_error_set(err, HS_EINVAL, "control.dob.twist_gain = %g: must be in [0, 2]",
                        p->twist_gain);
  if (!hs_dob_active(p)) return HS_OK;
  /* the filter must be resolved by the samples: its frequency below a tenth of Nyquist */
  if (2.0 * HS_PI * p->bandwidth * h > 0.1 * HS_PI)
    return hs_error_set(err, HS_EINVAL, "control.dob.bandwidth_Hz = %g Hz: must be below a "
                        "twentieth of the controller's sample rate (%g Hz at "
                        "control.sample_period_s = %g s)", p->bandwidth, 0.05 / h, h);
  hs_dob *d = calloc(1, sizeof *d);
  if (!d) return hs_error_set(err, HS_ENOMEM, "control.dob: cannot allocate");
  d->p = *p;
  d->m = m;
  d->h = h;
  d->kp1 = kp1;
  d->nj = m->njoints;
  d->wq = 2.0 * HS_PI * p->bandwidth;
  d->zq = p->damping;
  d->k_col = m->compliant ? m->column.k_static : 0.0;
  const double beta = hs_fluid_bulk_modulus(&m->fluid, 0.5 * (m->p_supply + m->p_tank));
  for (int j = 0; j < 2; ++j) {
    const hs_actuator_params *ap = &m->actuator[j].p;
    d->dm[j] = ap->displacement;
    d->cl[j] = ap->leak_laminar;
    const double vt = 2.0 * ap->dead_volume + ap->displacement * (ap->angle_max - ap->angle_min);
    d->vt4b[j] = vt / (4.0 * beta);
  }
  /* Q(s) = w/(s + w) w^2/(s^2 + 2 z w s + w^2): states (first-order lag, value, rate) */
  const double w = d->wq, z = d->zq;
  const double a[4][4] = {{-w * h, 0.0, 0.0, w * h},
                          {0.0, 0.0, h, 0.0},
                          {w * w * h, -w * w * h, -2.0 * z * w * h, 0.0},
                          {0.0, 0.0, 0.0, 0.0}};
  double e[4][4];
  hs_matexp(4, &a[0][0], &e[0][0]);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) d->ad[i][j] = e[i][j];
    d->bd[i] = e[i][3];
  }
  hs_dob_reset(d);
  *out = d;
  return HS_OK;
}

void hs_dob_free(hs_dob **d) {
  if (!d || !*d) return;
  free(*d);
  *d = NULL;
}

void hs_dob_reset(hs_dob *d) { memset(&d->s, 0, sizeof d->s); }

/* one filter step with the input held over the sample */
static void q_step(const hs_dob *d, double y[3], double u) {
  double n[3];
  for (int i = 0; i < 3; ++i)
    n[i] = d->ad[i][0] * y[0] + d->ad[i][1] * y[1] + d->ad[i][2] * y[2] + d->bd[i] * u;
  memcpy(y, n, sizeof n);
}

void hs_dob_observe(hs_dob *d, double t, const double theta[2], const double pa[2],
                    const double pb[2], const hs_dob_plan *plan) {
  const hs_model *m = d->m;
  double in[S_N] = {0.0, theta[0], d->nj > 1 ? theta[1] : m->arm.p.fixed_theta2, 0.0, 0.0};
  for (int j = 0; j < d->nj; ++j) in[S_T1 + j] = d->dm[j] * (pa[j] - pb[j]);
  /* the column's twist: the plan's (measured pressures give it only quasi-statically, and
   * their fast part, the column-top mode, would pass the observer's s^2 Q at w_q^2) */
  if (d->k_col > 0.0 && plan) in[S_PHI] = plan->phi;
  if (!d->s.primed) {
    /* start at rest on the first sample's readings: no transient from zero */
    for (int k = 0; k < S_N; ++k) {
      d->s.y[k][0] = d->s.y[k][1] = in[k];
      d->s.y[k][2] = 0.0;
    }
  }
  for (int k = 0; k < S_N; ++k) q_step(d, d->s.y[k], in[k]);
  const double w2 = d->wq * d->wq, zw2 = 2.0 * d->zq * d->wq;
  double q[3], qd[3], qdd[3];
  for (int k = 0; k < 3; ++k) {
    q[k] = d->s.y[k][1];
    qd[k] = d->s.y[k][2];
    qdd[k] = w2 * (d->s.y[k][0] - q[k]) - zw2 * qd[k];
  }
  if (d->nj < 2) qd[2] = qdd[2] = 0.0;
  double M[3][3], hb[3], ext[3] = {0.0, 0.0, 0.0};
  hs_arm_dynamics(&m->arm, q, qd, M, hb);
  if (m->load.count > 0) hs_model_load_torques(m, t, q, ext);
  for (int j = 0; j < 2; ++j) d->s.d_prev[j] = d->s.d[j];
  for (int j = 0; j < d->nj; ++j) {
    const int r = j + 1;
    const double need = M[r][0] * qdd[0] + M[r][1] * qdd[1] + M[r][2] * qdd[2] + hb[r] - ext[r];
    d->s.d[j] = d->s.y[S_T1 + j][1] - hs_actuator_friction_smooth(&m->actuator[j].p, qd[r]) -
                need;
  }
  if (!d->s.primed) memcpy(d->s.d_prev, d->s.d, sizeof d->s.d);
  d->s.primed = 1;
  if (d->k_col > 0.0 && plan) {
    const double phi_m = -(d->dm[0] * (pa[0] - pb[0]) -
                           hs_actuator_friction_smooth(&m->actuator[0].p, d->s.y[S_TH1][2])) /
                          d->k_col;
    d->s.e_abs = (plan->theta1 + plan->phi) - (theta[0] + phi_m);
  }
}

void hs_dob_twist_correction(const hs_dob *d, double *dtheta1, double *dpl1) {
  const int on = d->p.enabled && d->k_col > 0.0 && d->p.twist_gain > 0.0;
  *dtheta1 = on ? d->p.twist_gain * d->s.d[0] / d->k_col : 0.0;
  *dpl1 = on ? d->s.d[0] / d->dm[0] : 0.0;
}

void hs_dob_command(hs_dob *d, const double pa[2], const double pb[2],
                    const hs_dob_plan *plan, double u[2]) {
  const hs_model *m = d->m;
  for (int j = 0; j < d->nj; ++j) {
    const hs_valve *v = &m->valve[j];
    double du = 0.0;
    if (d->p.enabled && d->p.gain[j] > 0.0) {
      /* the load pressure the estimate needs, through the flow feed-forward's path */
      const double dpl = d->s.d[j] / d->dm[j];
      const double dpl_rate = (d->s.d[j] - d->s.d_prev[j]) / (d->dm[j] * d->h);
      const double ql = d->cl[j] * dpl + d->vt4b[j] * dpl_rate;
      du += d->p.gain[j] * v->rated_command *
            hs_ff_opening(v->k_land, ql, m->p_supply, m->p_tank, pa[j], pb[j]);
    }
    if (d->p.enabled && j == 0 && d->k_col > 0.0 && d->p.twist_gain > 0.0 && !plan)
      du += d->p.twist_gain * d->kp1 * d->s.d[0] / d->k_col;
    if (d->p.pl_enabled && d->p.pl_gain[j] > 0.0) {
      double ref = plan ? plan->pl[j] : 0.0;
      if (d->p.enabled) ref += d->s.d[j] / d->dm[j];
      du += d->p.pl_gain[j] * v->rated_command * (ref - (pa[j] - pb[j])) /
            (m->p_supply - m->p_tank);
    }
    const double cm = v->command_max;
    if (j == 0 && d->p.enabled && d->p.ee_ti > 0.0 && d->k_col > 0.0 && plan) {
      const double inc = d->kp1 * d->h / d->p.ee_ti * d->s.e_abs;
      const double v0 = u[0] + du + d->s.ei;
      /* conditional integration: not further into saturation */
      if (!((v0 >= cm && inc > 0.0) || (v0 <= -cm && inc < 0.0))) d->s.ei += inc;
      const double lim = 0.5 * v->rated_command;
      d->s.ei = d->s.ei > lim ? lim : (d->s.ei < -lim ? -lim : d->s.ei);
      du += d->s.ei;
    }
    double uj = u[j] + du;
    u[j] = uj > cm ? cm : (uj < -cm ? -cm : uj);
  }
}

void hs_dob_estimate(const hs_dob *d, double dhat[2]) {
  dhat[0] = d->s.d[0];
  dhat[1] = d->s.d[1];
}

size_t hs_dob_mem_size(const hs_dob *d) { return sizeof d->s; }
void hs_dob_mem_save(const hs_dob *d, void *buf) { memcpy(buf, &d->s, sizeof d->s); }
void hs_dob_mem_restore(hs_dob *d, const void *buf) { memcpy(&d->s, buf, sizeof d->s); }

/* An observer's state: the joint it serves (the twist's and the integral's: joint 1), no
 * physical range of its own (-inf..inf). */
static void dob_ref(hs_state_ref *r, const char *name, const char *unit, double scale,
                    int part, double *value) {
  hs_controller_state_declare(&r->info, name, unit, -INFINITY, INFINITY, scale, part);
  r->value = value;
}

int hs_dob_states(hs_dob *d, hs_state_ref *out, int max) {
  static const char *const name[S_N] = {"dob_twist", "dob_theta1", "dob_theta2", "dob_torque1",
                                        "dob_torque2"};
  static const char *const unit[S_N][3] = {{"rad", "rad", "rad/s"}, {"rad", "rad", "rad/s"},
                                           {"rad", "rad", "rad/s"}, {"N m", "N m", "N m/s"},
                                           {"N m", "N m", "N m/s"}};
  static const char *const suffix[3] = {"_lag", "", "_rate"};
  const double torque = d->dm[0] * (d->m->p_supply - d->m->p_tank);
  const double scale[S_N] = {1e-2, 1.0, 1.0, torque, torque};
  int n = 0;
  for (int k = 0; k < S_N; ++k) {
    if (k == S_PHI && d->k_col <= 0.0) continue;
    if ((k == S_TH2 || k == S_T2) && d->nj < 2) continue;
    for (int c = 0; c < 3; ++c, ++n) {
      if (n >= max) continue;
      char nm[HS_STATE_NAME_LEN];
      snprintf(nm, sizeof nm, "%s%s", name[k], suffix[c]);
      dob_ref(&out[n], nm, unit[k][c], c == 2 ? scale[k] * d->wq : scale[k],
              k == S_TH2 || k == S_T2 ? 1 : 0, &d->s.y[k][c]);
    }
  }
  if (d->p.ee_ti > 0.0 && n < max) {
    dob_ref(&out[n], "dob_ee_integral",
            d->m->valve[0].p.coil_mode == HS_COIL_CURRENT ? "A" : "V", /* the command's */
            d->m->valve[0].rated_command, 0, &d->s.ei);
  }
  if (d->p.ee_ti > 0.0) ++n;
  /* the estimate's last value: the feed-forward's rate term reads it */
  for (int j = 0; j < d->nj; ++j, ++n) {
    if (n >= max) continue;
    dob_ref(&out[n], j ? "dob_estimate2" : "dob_estimate1", "N m", torque, j, &d->s.d[j]);
  }
  return n;
}
