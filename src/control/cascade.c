/* Torque (load-pressure) cascade in absolute coordinates. See cascade.h. */
#include "hscara/cascade.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/control.h"
#include "hscara/plant.h"

#define MIN_DROP 0.3e6 /* Pa, smallest land drop the flow gain is taken at (as motion.h) */

/* filtered derivatives: psi_hat, theta_2, and each joint's angle against the plan */
enum { D_PSI, D_TH2, D_REL1, D_REL2, D_N };

struct hs_cascade {
  hs_cascade_params p;
  const hs_model *m;
  double h;
  int nj;
  double wo, zo, wp, ad;  /* rad/s, -, rad/s, derivative filter's factor per sample */
  double dm[2], cl[2], beta, k_land[2], u_rated[2], cmd_max[2];
  struct cascade_mem {
    double prev[D_N], rate[D_N];
    double ei[2];          /* rad s, the outer loop's error integral */
    double pref[2];        /* Pa, last load-pressure reference */
    int primed;
  } s;
};

void hs_cascade_params_default(hs_cascade_params *p) {
  memset(p, 0, sizeof *p);
  p->bandwidth = 15.0;
  p->damping = 1.0;
  p->integral_time = 0.0;
  p->pressure_bandwidth = 40.0;
  p->velocity_comp = 1.0;
  p->rate_filter = 300.0;
}

int hs_cascade_create(const hs_cascade_params *p, const hs_model *m, double h,
                      hs_cascade **out, hs_error *err) {
  *out = NULL;
  if (!(isfinite(p->bandwidth) && p->bandwidth > 0.0))
    return hs_error_set(err, HS_EINVAL, "control.cascade.bandwidth_Hz = %g Hz: must be > 0",
                        p->bandwidth);
  if (!(isfinite(p->damping) && p->damping > 0.0 && p->damping <= 10.0))
    return hs_error_set(err, HS_EINVAL, "control.cascade.damping = %g: must be in (0, 10]",
                        p->damping);
  if (!(isfinite(p->integral_time) && p->integral_time >= 0.0))
    return hs_error_set(err, HS_EINVAL, "control.cascade.integral_time_s = %g s: must be >= 0 "
                        "(0 = no integral)", p->integral_time);
  if (!(isfinite(p->pressure_bandwidth) && p->pressure_bandwidth > 0.0))
    return hs_error_set(err, HS_EINVAL, "control.cascade.pressure_bandwidth_Hz = %g Hz: must "
                        "be > 0", p->pressure_bandwidth);
  if (!(isfinite(p->velocity_comp) && p->velocity_comp >= 0.0 && p->velocity_comp <= 2.0))
    return hs_error_set(err, HS_EINVAL, "control.cascade.velocity_comp_gain = %g: must be in [0, 2]",
                        p->velocity_comp);
  if (!(isfinite(p->rate_filter) && p->rate_filter > 0.0))
    return hs_error_set(err, HS_EINVAL, "control.cascade.rate_filter_Hz = %g Hz: must be > 0",
                        p->rate_filter);
  if (!p->enabled) return HS_OK;
  /* the sampled loops must be resolved by the samples: each below a tenth of Nyquist
   * (the inner one) and a twentieth of the sample rate (the outer one) */
  if (2.0 * HS_PI * p->pressure_bandwidth * h > 0.1 * HS_PI)
    return hs_error_set(err, HS_EINVAL, "control.cascade.pressure_bandwidth_Hz = %g Hz: must "
                        "be below a twentieth of the controller's sample rate (%g Hz at "
                        "control.sample_period_s = %g s)", p->pressure_bandwidth, 0.05 / h, h);
  if (p->bandwidth >= p->pressure_bandwidth)
    return hs_error_set(err, HS_EINVAL, "control.cascade.bandwidth_Hz = %g Hz: must be below "
                        "the inner loop's control.cascade.pressure_bandwidth_Hz (%g Hz)",
                        p->bandwidth, p->pressure_bandwidth);
  if (!m->arm.d0_zero)
    return hs_error_set(err, HS_EINVAL, "control.cascade.enabled: needs joint 1 on the column "
                        "axis (the arm's equations in absolute angles)");
  hs_cascade *c = calloc(1, sizeof *c);
  if (!c) return hs_error_set(err, HS_ENOMEM, "control.cascade: cannot allocate");
  c->p = *p;
  c->m = m;
  c->h = h;
  c->nj = m->njoints;
  c->wo = 2.0 * HS_PI * p->bandwidth;
  c->zo = p->damping;
  c->wp = 2.0 * HS_PI * p->pressure_bandwidth;
  const double tf = 1.0 / (2.0 * HS_PI * p->rate_filter);
  c->ad = h / (tf + h);
  c->beta = hs_fluid_bulk_modulus(&m->fluid, 0.5 * (m->p_supply + m->p_tank));
  for (int j = 0; j < 2; ++j) {
    c->dm[j] = m->actuator[j].p.displacement;
    c->cl[j] = m->actuator[j].p.leak_laminar;
    c->k_land[j] = m->valve[j].k_land;
    c->u_rated[j] = m->valve[j].rated_command;
    c->cmd_max[j] = m->valve[j].command_max;
  }
  hs_cascade_reset(c);
  *out = c;
  return HS_OK;
}

void hs_cascade_free(hs_cascade **c) {
  if (!c || !*c) return;
  free(*c);
  *c = NULL;
}

void hs_cascade_reset(hs_cascade *c) { memset(&c->s, 0, sizeof c->s); }

double hs_cascade_pressure_flow(const hs_cascade *c, int j, double theta, double dp) {
  const hs_actuator_params *ap = &c->m->actuator[j].p;
  double va = ap->dead_volume + c->dm[j] * (theta - ap->angle_min);
  double vb = ap->dead_volume + c->dm[j] * (ap->angle_max - theta);
  if (va < ap->dead_volume) va = ap->dead_volume;
  if (vb < ap->dead_volume) vb = ap->dead_volume;
  const double ch = 1.0 / (c->beta * (1.0 / va + 1.0 / vb));
  return ch * c->wp * dp;
}

double hs_cascade_flow_gain(const hs_cascade *c, int j, int s, double pa, double pb) {
  const double ps = c->m->p_supply, pt = c->m->p_tank;
  double d1 = s >= 0 ? ps - pa : ps - pb; /* P -> the chamber that fills */
  double d2 = s >= 0 ? pb - pt : pa - pt; /* the other chamber -> T */
  if (d1 < MIN_DROP) d1 = MIN_DROP;
  if (d2 < MIN_DROP) d2 = MIN_DROP;
  return 0.5 * c->k_land[j] * (sqrt(d1) + sqrt(d2));
}

/* first-order filtered derivative of signal k */
static double rate_step(hs_cascade *c, int k, double x) {
  if (!c->s.primed) c->s.prev[k] = x;
  c->s.rate[k] += c->ad * ((x - c->s.prev[k]) / c->h - c->s.rate[k]);
  c->s.prev[k] = x;
  return c->s.rate[k];
}

void hs_cascade_command(hs_cascade *c, const hs_cascade_input *in, double u[2]) {
  const hs_model *m = c->m;
  const int nj = c->nj;
  const double th2 = nj > 1 ? in->theta[1] : m->arm.p.fixed_theta2;
  const double psi = in->theta[0] + in->phi_hat;
  const double meas[2] = {psi, th2};
  double e[2], ed[2];
  for (int i = 0; i < 2; ++i) {
    const double r = rate_step(c, D_PSI + i, meas[i]);
    e[i] = in->ref[i] - meas[i];
    ed[i] = in->ref_rate[i] - r;
  }
  double rel_rate[2];
  for (int j = 0; j < 2; ++j)
    rel_rate[j] = rate_step(c, D_REL1 + j, in->theta[j] - in->plan_theta[j]);
  c->s.primed = 1;
  if (nj < 2) e[1] = ed[1] = rel_rate[1] = 0.0;
  /* the outer loop's acceleration, through the believed mass matrix in absolute angles */
  const double w2 = c->wo * c->wo, zw = 2.0 * c->zo * c->wo;
  const double ti = c->p.integral_time;
  double acc[2];
  for (int i = 0; i < 2; ++i) acc[i] = w2 * (e[i] + (ti > 0.0 ? c->s.ei[i] / ti : 0.0)) + zw * ed[i];
  const double q[3] = {0.0, psi, th2}, qd[3] = {0.0, 0.0, 0.0};
  double M[3][3], hb[3];
  hs_arm_dynamics(&m->arm, q, qd, M, hb);
  double dtau[2];
  if (nj > 1) {
    dtau[0] = M[1][1] * acc[0] + M[1][2] * acc[1];
    dtau[1] = M[2][1] * acc[0] + M[2][2] * acc[1];
  } else {
    dtau[0] = (m->compliant ? M[1][1] : m->j_locked) * acc[0];
    dtau[1] = 0.0;
  }
  int sat[2] = {0, 0};
  for (int j = 0; j < nj; ++j) {
    const double dp = dtau[j] / c->dm[j];
    const double pref = in->plan_pl[j] + dp;
    c->s.pref[j] = pref;
    const double pl = in->pa[j] - in->pb[j];
    const double ql = hs_cascade_pressure_flow(c, j, in->theta[j], pref - pl) +
                      c->p.velocity_comp * c->dm[j] * rel_rate[j] + c->cl[j] * dp;
    /* the lands the total command opens */
    const double guess = u[j] + ql / hs_cascade_flow_gain(c, j, ql >= 0.0 ? 1 : -1, in->pa[j],
                                                          in->pb[j]) * c->u_rated[j];
    const int s = guess >= 0.0 ? 1 : -1;
    double v = u[j] + c->u_rated[j] * ql / hs_cascade_flow_gain(c, j, s, in->pa[j], in->pb[j]);
    const double cm = c->cmd_max[j];
    if (v >= cm) v = cm, sat[j] = 1;
    if (v <= -cm) v = -cm, sat[j] = -1;
    u[j] = v;
  }
  if (ti > 0.0)
    for (int i = 0; i < nj; ++i) {
      /* conditional integration: not while the valve is saturated and e drives it further
       * (joint i's torque is mostly its own error's) */
      if ((sat[i] > 0 && e[i] > 0.0) || (sat[i] < 0 && e[i] < 0.0)) continue;
      c->s.ei[i] += c->h * e[i];
    }
}

void hs_cascade_pressure_reference(const hs_cascade *c, double pref[2]) {
  pref[0] = c->s.pref[0];
  pref[1] = c->s.pref[1];
}

size_t hs_cascade_mem_size(const hs_cascade *c) { return sizeof c->s; }
void hs_cascade_mem_save(const hs_cascade *c, void *buf) { memcpy(buf, &c->s, sizeof c->s); }
void hs_cascade_mem_restore(hs_cascade *c, const void *buf) { memcpy(&c->s, buf, sizeof c->s); }

int hs_cascade_states(hs_cascade *c, hs_state_ref *out, int max) {
  static const char *const pname[D_N] = {"cascade_psi", "cascade_theta2", "cascade_rel1",
                                         "cascade_rel2"};
  int n = 0;
  for (int k = 0; k < D_N; ++k) {
    const int part = k == D_TH2 || k == D_REL2;
    if (part && c->nj < 2) continue;
    for (int w = 0; w < 2; ++w, ++n) {
      if (n >= max) continue;
      char nm[HS_STATE_NAME_LEN];
      snprintf(nm, sizeof nm, "%s%s", pname[k], w ? "_rate" : "");
      hs_controller_state_declare(&out[n].info, nm, w ? "rad/s" : "rad", -INFINITY, INFINITY,
                                  w ? 1.0 : 1e-2, part);
      out[n].value = w ? &c->s.rate[k] : &c->s.prev[k];
    }
  }
  for (int i = 0; c->p.integral_time > 0.0 && i < c->nj; ++i, ++n) {
    if (n >= max) continue;
    hs_controller_state_declare(&out[n].info, i ? "cascade_integral2" : "cascade_integral1",
                                "rad s", -INFINITY, INFINITY, 1e-3, i);
    out[n].value = &c->s.ei[i];
  }
  return n;
}
