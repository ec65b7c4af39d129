/* Motion control on the twisting column: the reference table (inverse dynamics, predicted
 * twist, load flow), flow feed-forward, twist pre-compensation, the twist estimator and
 * active damping, called from hs_controller_update. See motion.h. */
#include "hscara/motion.h"

#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/control.h"
#include "hscara/damping.h"
#include "hscara/plant.h"
#include "hscara/sense.h"
#include "hscara/analysis.h"
#include "hscara/traj.h"

/* table columns */
enum {
  C_TH1, C_TH2,      /* rad, planned joint angles (joint 1 pre-compensated if on) */
  C_W1, C_W2,        /* rad/s */
  C_PL1, C_PL2,      /* Pa, planned load pressures */
  C_QL1, C_QL2,      /* m^3/s, load flows */
  C_PHI, C_DPHI,     /* rad, rad/s: predicted twist */
  C_DSP1,            /* rad, correction of joint 1's set point (-phi_p or 0) */
  C_FR1,             /* Pa, the friction's part of C_PL1 (at the planned speed) */
  C_NCOL
};

#define TAB_DT 1e-4         /* s, table spacing */
#define DP_FLOOR 0.3e6      /* Pa, smallest land drop the feed-forward divides by */
#define EST_TAU 1e-3        /* s, low pass of the pressure-based twist */
#define RATE_TAU 2e-3       /* s, filtered derivatives */
/* rad/s: the smallest smoothing speed of sign(w) in the friction the LQG's pressure
 * innovation takes (friction_innovation). At the plant's own 0.01 rad/s the law's slope at
 * rest, F_c / w_s, enters the sampled loop linearised at rest through the innovation's
 * dependence on the speed estimate: with 2 N m the disk margin at valve 1 fell to alpha 0.40
 * (3.5 dB, 22 deg; 0.84 without the correction) at 10 us and the 1 ms loop had a mode at
 * 500 Hz, |mu| 1.15-1.87 for 0.5-5 N m. At 0.1 rad/s: alpha 0.93 (2 N m) / 1.16 (10 N m),
 * accepted at 1 and 2 ms for 0.5-10 N m, and the cut as good (the speeds at the plan's
 * reversals, 0.01-0.2 rad/s, are the friction's sign either way). */
#define FRIC_SMOOTH_MIN 0.1

struct hs_motion {
  hs_motion_params p;
  const hs_model *m;
  const hs_arm *arm;
  double h;
  double t0;
  long n;
  double *tab;              /* n rows of C_NCOL */
  double *dtab;             /* n rows: the table's change per kg of payload (it is affine in
                               the payload); NULL unless hs_motion_payload_enable */
  double *ftab;             /* n rows: its change per newton of the cut's force (affine in
                               it too); NULL unless hs_motion_cut_force_enable */
  double lead;
  double k_col, dm[2], u_rated[2], k_land[2], underlap[2], cmd_max[2];
  double kp1, td1;
  int fric1;                /* joint 1's actuator has friction in the controller's model */
  hs_actuator_params fric_ap1; /* its law with the smoothing at >= FRIC_SMOOTH_MIN
                                * (friction_innovation) */
  double a0[2];
  /* estimator */
  double kappa_cam, kappa_sen, lat_cam, lat_sen;
  int hist_cap;
  double *hist;             /* (t, phi_m, theta1, theta2) per sample */
  /* damping */
  int damping;
  hs_lqg lqg;               /* gain and filter of the deviations from the plan */
  double tau_v;
  hs_motion_info info;
  /* a correction of the plan at this sample from outside (hs_motion_set_correction): set
   * before each hs_controller_update, so not part of the memory */
  double corr_th1, corr_pl1;
  double loop_off1;         /* rad, the loop's offset of joint 1's reference at this sample
                               (hs_motion_set_loop_offset; not part of the memory) */
  /* what a run changes (hs_motion_reset clears it; hs_motion_mem_save copies it with the
   * history) */
  struct motion_mem {
    int hist_head, hist_count;
    double phi_f, phi_f_prev, dphi, bias, phi_hat;
    double th_prev, dth;
    int primed;
    double xo[HS_LQG_NMAX];   /* the filter's prediction z_k|k-1 */
    double u_last;
    double dpay;              /* kg, payload estimate less the model's (hs_motion_set_payload) */
    double dforce;            /* N, cut force estimate less the model's (hs_motion_set_cut_force) */
    double ref_off[2];        /* rad, learnt offsets of the planned angles */
    double row[C_NCOL];       /* at t */
    double row_lead[C_NCOL];  /* at t + lead */
    hs_motion_sample smp;     /* this sample's extra readings */
  } s;
};

void hs_motion_params_default(hs_motion_params *p) {
  memset(p, 0, sizeof *p);
  p->ff_gain[0] = p->ff_gain[1] = 0.0;
  p->ff_valve_lead = 1;
  p->ff_hold_lead = 0;
  p->precomp = HS_PRECOMP_NONE;
  hs_damping_params_default(&p->damping);
  p->camera_crossover = 0.0;
  p->sensor_crossover = 0.0;
}

int hs_motion_active(const hs_motion_params *p) {
  return p->ff_gain[0] != 0.0 || p->ff_gain[1] != 0.0 || p->precomp != HS_PRECOMP_NONE ||
         p->damping.enabled;
}

const char *hs_precomp_mode_name(hs_precomp_mode m) {
  switch (m) {
  case HS_PRECOMP_NONE: return "none";
  case HS_PRECOMP_STATIC: return "static";
  case HS_PRECOMP_MODAL: return "modal";
  default: return "?";
  }
}

int hs_precomp_mode_parse(const char *s, hs_precomp_mode *out) {
  static const hs_precomp_mode all[3] = {HS_PRECOMP_NONE, HS_PRECOMP_STATIC, HS_PRECOMP_MODAL};
  if (!s) return HS_EINVAL;
  for (int i = 0; i < 3; ++i)
    if (strcmp(s, hs_precomp_mode_name(all[i])) == 0) {
      *out = all[i];
      return HS_OK;
    }
  return HS_EINVAL;
}

double hs_ff_opening(double k_land, double q, double ps, double pt, double pa, double pb) {
  double din, dout;
  if (q >= 0.0) {
    din = ps - pa;
    dout = pb - pt;
  } else {
    din = pa - pt;
    dout = ps - pb;
  }
  if (din < DP_FLOOR) din = DP_FLOOR;
  if (dout < DP_FLOOR) dout = DP_FLOOR;
  double x = 2.0 * q / (k_land * (sqrt(din) + sqrt(dout)));
  return x > 1.0 ? 1.0 : (x < -1.0 ? -1.0 : x);
}

double hs_ff_opening_lapped(double k_land, double xu, double q, double ps, double pt, double pa,
                            double pb) {
  if (!(xu > 0.0)) return hs_ff_opening(k_land, q, ps, pt, pa, pb);
  /* the drops across the four lands, each at least DP_FLOOR */
  double d[4] = {ps - pa, pb - pt, pa - pt, ps - pb}; /* P->A, B->T, A->T, P->B */
  for (int i = 0; i < 4; ++i)
    if (d[i] < DP_FLOOR) d[i] = DP_FLOOR;
  const double s1 = sqrt(d[0]) + sqrt(d[1]), s2 = sqrt(d[2]) + sqrt(d[3]);
  /* Q_L = k/2 [(xu + x)+ s1 - (xu - x)+ s2]: linear on each of three pieces */
  const double r = 2.0 * q / k_land;
  double x = (r - xu * (s1 - s2)) / (s1 + s2); /* |x| <= xu: all four lands open */
  if (x > xu) x = r / s1 - xu;                 /* P->A and B->T only */
  else if (x < -xu) x = r / s2 + xu;           /* A->T and P->B only */
  return x > 1.0 ? 1.0 : (x < -1.0 ? -1.0 : x);
}

static int build_table(hs_motion *mo, const hs_traj *tr, double t_end, hs_error *err) {
  const hs_model *m = mo->m;
  mo->t0 = 0.0;
  mo->n = (long)ceil(t_end / TAB_DT) + 3;
  if (mo->n > 50000000L)
    return hs_error_set(err, HS_EINVAL, "control: the reference table of %.4g s at %g s is too "
                        "long", t_end, TAB_DT);
  mo->tab = calloc((size_t)mo->n * C_NCOL, sizeof(double));
  if (!mo->tab)
    return hs_error_set(err, HS_ENOMEM, "control: cannot allocate the reference table (%ld "
                        "rows)", mo->n);
  double *tnet1 = malloc(sizeof(double) * (size_t)mo->n);
  if (!tnet1) return hs_error_set(err, HS_ENOMEM, "control: cannot allocate the table");
  for (long r = 0; r < mo->n; ++r) {
    double *row = mo->tab + r * C_NCOL;
    hs_traj_point tp;
    if (hs_traj_eval(tr, mo->t0 + (double)r * TAB_DT, &tp) != HS_OK) {
      free(tnet1);
      return hs_error_set(err, HS_EINVAL, "control: the trajectory cannot be evaluated at "
                          "%g s", mo->t0 + (double)r * TAB_DT);
    }
    const double q[3] = {0.0, tp.theta[0], tp.theta[1]};
    const double qd[3] = {0.0, tp.theta_rate[0], tp.theta_rate[1]};
    double M[3][3], hb[3], ext[3] = {0.0, 0.0, 0.0};
    hs_arm_dynamics(mo->arm, q, qd, M, hb);
    /* a known process force (the cut) is supplied by the actuators too */
    if (m->load.count > 0) hs_model_load_torques(m, mo->t0 + (double)r * TAB_DT, q, ext);
    for (int j = 0; j < 2; ++j) {
      const double tn = M[j + 1][1] * tp.theta_acc[0] + M[j + 1][2] * tp.theta_acc[1] +
                        hb[j + 1] - ext[j + 1];
      if (j == 0) tnet1[r] = tn;
      row[C_TH1 + j] = tp.theta[j];
      row[C_W1 + j] = tp.theta_rate[j];
      row[C_PL1 + j] = tn / mo->dm[j]; /* friction added below, at the actuator's speed */
    }
  }
  /* predicted twist */
  if (mo->k_col > 0.0) {
    if (mo->p.precomp == HS_PRECOMP_MODAL || mo->p.damping.enabled) {
      double wc, zc;
      hs_column_top_mode(m, &wc, &zc);
      const double jm = mo->k_col / (wc * wc), cm = 2.0 * zc * wc * jm;
      /* RK4 on jm phi'' + cm phi' + k phi = -T_net1(t), the forcing linear in t */
      double y0 = 0.0, y1 = 0.0;
      const int sub = 4;
      const double hh = TAB_DT / sub;
      for (long r = 0; r < mo->n; ++r) {
        double *row = mo->tab + r * C_NCOL;
        row[C_PHI] = y0;
        row[C_DPHI] = y1;
        if (r + 1 == mo->n) break;
        for (int s = 0; s < sub; ++s) {
          double f0 = tnet1[r] + (tnet1[r + 1] - tnet1[r]) * s / sub;
          double fm = tnet1[r] + (tnet1[r + 1] - tnet1[r]) * (s + 0.5) / sub;
          double f1 = tnet1[r] + (tnet1[r + 1] - tnet1[r]) * (s + 1.0) / sub;
#define ACC(p, v, f) ((-(f) - cm * (v) - mo->k_col * (p)) / jm)
          double k1p = y1, k1v = ACC(y0, y1, f0);
          double k2p = y1 + 0.5 * hh * k1v, k2v = ACC(y0 + 0.5 * hh * k1p, k2p, fm);
          double k3p = y1 + 0.5 * hh * k2v, k3v = ACC(y0 + 0.5 * hh * k2p, k3p, fm);
          double k4p = y1 + hh * k3v, k4v = ACC(y0 + hh * k3p, k4p, f1);
#undef ACC
          y0 += hh / 6.0 * (k1p + 2.0 * k2p + 2.0 * k3p + k4p);
          y1 += hh / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        }
      }
    }
    if (mo->p.precomp == HS_PRECOMP_STATIC || (mo->p.precomp == HS_PRECOMP_NONE &&
                                               !mo->p.damping.enabled)) {
      for (long r = 0; r < mo->n; ++r) mo->tab[r * C_NCOL + C_PHI] = -tnet1[r] / mo->k_col;
      for (long r = 0; r < mo->n; ++r) {
        long a = r > 0 ? r - 1 : r, b = r + 1 < mo->n ? r + 1 : r;
        mo->tab[r * C_NCOL + C_DPHI] =
            b > a ? (mo->tab[b * C_NCOL + C_PHI] - mo->tab[a * C_NCOL + C_PHI]) / ((double)(b - a) * TAB_DT)
                  : 0.0;
      }
    }
  }
  free(tnet1);
  /* the damping's reference is always the pre-compensated plan: with the end effector on
   * the path, joint 1 takes up the twist */
  const int compensate = mo->p.precomp != HS_PRECOMP_NONE || mo->p.damping.enabled;
  for (long r = 0; r < mo->n; ++r) {
    double *row = mo->tab + r * C_NCOL;
    const double dsp = compensate ? -row[C_PHI] : 0.0;
    row[C_DSP1] = dsp;
    row[C_TH1] += dsp;
    row[C_W1] -= compensate ? row[C_DPHI] : 0.0;
    /* the hydraulic torque also overcomes the actuator's friction at the speed the
     * actuator is planned to turn relative to its housing on the column top: joint 1's
     * includes the pre-compensation's -dphi/dt, which moves its reversals */
    for (int j = 0; j < 2; ++j) {
      const double fr = hs_actuator_friction_smooth(&m->actuator[j].p, row[C_W1 + j]) / mo->dm[j];
      row[C_PL1 + j] += fr;
      if (j == 0) row[C_FR1] = fr;
    }
  }
  /* load flow with the compression term */
  const double beta = hs_fluid_bulk_modulus(&m->fluid, 0.5 * (m->p_supply + m->p_tank));
  for (long r = 0; r < mo->n; ++r) {
    double *row = mo->tab + r * C_NCOL;
    long a = r > 0 ? r - 1 : r, b = r + 1 < mo->n ? r + 1 : r;
    for (int j = 0; j < 2; ++j) {
      const hs_actuator_params *ap = &m->actuator[j].p;
      const double dpl = b > a ? (mo->tab[b * C_NCOL + C_PL1 + j] - mo->tab[a * C_NCOL + C_PL1 + j]) /
                                     ((double)(b - a) * TAB_DT)
                               : 0.0;
      /* V_a + V_b is the same at every angle */
      const double vt = 2.0 * ap->dead_volume + ap->displacement * (ap->angle_max - ap->angle_min);
      const double pl = row[C_PL1 + j];
      const double ql = mo->dm[j] * row[C_W1 + j] + ap->leak_laminar * pl + vt / (4.0 * beta) * dpl;
      row[C_QL1 + j] = ql;
    }
  }
  return HS_OK;
}

static void lookup_tab(const hs_motion *mo, const double *tab, double t, double *out) {
  double r = (t - mo->t0) / TAB_DT;
  long i = (long)floor(r);
  if (i < 0) {
    i = 0;
    r = 0.0;
  }
  if (i >= mo->n - 1) {
    memcpy(out, tab + (mo->n - 1) * C_NCOL, sizeof(double) * C_NCOL);
    return;
  }
  const double w = r - (double)i;
  const double *a = tab + i * C_NCOL, *b = a + C_NCOL;
  for (int c = 0; c < C_NCOL; ++c) out[c] = a[c] + w * (b[c] - a[c]);
}

/* The plan's row at t, for the payload and the cut the controller now believes. */
static void lookup(const hs_motion *mo, double t, double *out) {
  lookup_tab(mo, mo->tab, t, out);
  double d[C_NCOL];
  if (mo->dtab && mo->s.dpay != 0.0) {
    lookup_tab(mo, mo->dtab, t, d);
    for (int c = 0; c < C_NCOL; ++c) out[c] += mo->s.dpay * d[c];
  }
  if (mo->ftab && mo->s.dforce != 0.0) {
    lookup_tab(mo, mo->ftab, t, d);
    for (int c = 0; c < C_NCOL; ++c) out[c] += mo->s.dforce * d[c];
  }
}

/* The table's change (*out, n rows) when the plan is made with the arm arm and the model m
 * (its load) instead of the controller's own: the same trajectory and everything else. */
static int delta_table(hs_motion *mo, const hs_traj *tr, double t_end, const hs_arm *arm,
                       const hs_model *m, double **out, hs_error *err) {
  double *tab0 = mo->tab;
  const long n0 = mo->n;
  const hs_arm *arm0 = mo->arm;
  const hs_model *m0 = mo->m;
  mo->arm = arm;
  mo->m = m;
  mo->tab = NULL;
  int rc = build_table(mo, tr, t_end + mo->lead, err); /* as hs_motion_create */
  double *tab1 = mo->tab;
  mo->tab = tab0;
  mo->arm = arm0;
  mo->m = m0;
  if (rc || mo->n != n0) {
    mo->n = n0;
    free(tab1);
    return rc ? rc : hs_error_set(err, HS_EINVAL, "control: the changed table differs");
  }
  for (long i = 0; i < n0 * C_NCOL; ++i) tab1[i] -= tab0[i];
  *out = tab1;
  return HS_OK;
}

int hs_motion_payload_enable(hs_motion *mo, const hs_traj *tr, double t_end, hs_error *err) {
  if (mo->dtab) return HS_OK;
  hs_arm_params ap = mo->arm->p;
  ap.payload_mass += 1.0;
  hs_arm a1;
  int rc = hs_arm_init(&a1, &ap, err);
  if (rc) return rc;
  return delta_table(mo, tr, t_end, &a1, mo->m, &mo->dtab, err);
}

int hs_motion_cut_force_enable(hs_motion *mo, const hs_traj *tr, double t_end,
                               const hs_model *plus1, hs_error *err) {
  if (mo->ftab) return HS_OK;
  return delta_table(mo, tr, t_end, mo->arm, plus1, &mo->ftab, err);
}

void hs_motion_set_cut_force(hs_motion *mo, double df) { mo->s.dforce = mo->ftab ? df : 0.0; }

void hs_motion_set_payload(hs_motion *mo, double dm) { mo->s.dpay = mo->dtab ? dm : 0.0; }

void hs_motion_set_reference_offset(hs_motion *mo, const double d[2]) {
  mo->s.ref_off[0] = d[0];
  mo->s.ref_off[1] = d[1];
}

int hs_motion_create(const hs_motion_params *p, const hs_model *m, const hs_traj *tr,
                     const hs_sense_params *sense, const hs_pid_params *pd1, double h,
                     int delay_samples, double t_end, hs_motion **out, hs_error *err) {
  *out = NULL;
  for (int j = 0; j < 2; ++j)
    if (!(isfinite(p->ff_gain[j]) && p->ff_gain[j] >= 0.0 && p->ff_gain[j] <= 2.0))
      return hs_error_set(err, HS_EINVAL, "control.ff.joint%d_gain = %g: must be in [0, 2] "
                          "(0 = off, 1 = full feed-forward)", j + 1, p->ff_gain[j]);
  if (p->precomp != HS_PRECOMP_NONE && p->precomp != HS_PRECOMP_STATIC &&
      p->precomp != HS_PRECOMP_MODAL)
    return hs_error_set(err, HS_EINVAL, "control.precomp.mode = %d: must be none, static or "
                        "modal", (int)p->precomp);
  if (!(isfinite(p->camera_crossover) && p->camera_crossover >= 0.0))
    return hs_error_set(err, HS_EINVAL, "control.estimator.camera_crossover_Hz = %g: must be "
                        ">= 0 (0 = camera not used)", p->camera_crossover);
  if (!(isfinite(p->sensor_crossover) && p->sensor_crossover >= 0.0))
    return hs_error_set(err, HS_EINVAL, "control.estimator.sensor_crossover_Hz = %g: must be "
                        ">= 0 (0 = twist sensor not used)", p->sensor_crossover);
  if (p->sensor_crossover > 0.0 && !(sense->twist_rate > 0.0))
    return hs_error_set(err, HS_EINVAL, "control.estimator.sensor_crossover_Hz = %g Hz needs "
                        "a twist sensor: sense.twist.rate_Hz = 0 (not fitted)",
                        p->sensor_crossover);
  if (!hs_motion_active(p)) return HS_OK;
  if (!tr->cartesian)
    return hs_error_set(err, HS_EINVAL, "control: feed-forward, pre-compensation and damping "
                        "need a Cartesian trajectory (traj.kind line, waypoints or cycle), not %s",
                        hs_traj_kind_name(tr->p.kind));
  if ((p->precomp != HS_PRECOMP_NONE || p->damping.enabled) && !m->compliant)
    return hs_error_set(err, HS_EINVAL, "control.%s: the support is rigid "
                        "(plant.column.segments = 0): there is no twist",
                        p->damping.enabled ? "damping.enabled" : "precomp.mode");
  hs_motion *mo = calloc(1, sizeof *mo);
  if (!mo) return hs_error_set(err, HS_ENOMEM, "control: cannot allocate");
  int rc = HS_OK;
  mo->p = *p;
  mo->m = m;
  mo->arm = &m->arm;
  mo->h = h;
  mo->k_col = m->compliant ? m->column.k_static : 0.0;
  mo->kp1 = pd1->kp;
  mo->fric1 = m->actuator[0].p.coulomb != 0.0 || m->actuator[0].p.viscous != 0.0;
  mo->fric_ap1 = m->actuator[0].p;
  if (mo->fric_ap1.friction_reg_speed < FRIC_SMOOTH_MIN)
    mo->fric_ap1.friction_reg_speed = FRIC_SMOOTH_MIN;
  mo->td1 = pd1->td;
  hs_arm_base_point(&m->arm, 0.0, mo->a0);
  for (int j = 0; j < 2; ++j) {
    mo->dm[j] = m->actuator[j].p.displacement;
    mo->u_rated[j] = m->valve[j].rated_command;
    mo->k_land[j] = m->valve[j].k_land;
    mo->underlap[j] = m->valve[j].p.underlap;
    mo->cmd_max[j] = m->valve[j].command_max;
  }
  /* the valve's lag and the damping gain at the first pose of the path */
  hs_traj_point tp0;
  hs_traj_eval_initial(tr, &tp0);
  if (m->compliant) {
    hs_j1_model lm;
    hs_j1_pd jpd;
    hs_pid_j1_pd(pd1, &jpd);
    if ((rc = hs_j1_model_build(m, &jpd, tp0.theta, &lm, err))) goto fail;
    mo->tau_v = lm.tau_v;
    hs_j1_twist_mode(&lm, &mo->info.mode_omega, &mo->info.mode_zeta);
    if (p->damping.enabled) {
      if ((rc = hs_lqg_design(&lm, &jpd, &p->damping, h, delay_samples, &mo->lqg, err)))
        goto fail;
      mo->damping = 1;
      memcpy(mo->info.K, mo->lqg.K, sizeof mo->info.K);
      /* the slowest pole pair, s = ln(mu) / h: the twist mode as the gain damps it; a
       * multiplier on or outside the unit circle: the design cannot be made at this
       * period */
      double wmin = INFINITY;
      for (int i = 0; i < mo->lqg.n - mo->lqg.bias; ++i) {
        const double complex mu = mo->lqg.mu_re[i] + I * mo->lqg.mu_im[i];
        if (!(cabs(mu) < 1.0)) {
          rc = hs_error_set(err, HS_EINVAL, "control.damping: the designed loop is unstable "
                            "at control.sample_period_s = %g s (multiplier %g%+gi)", h,
                            creal(mu), cimag(mu));
          goto fail;
        }
        const double complex sp = clog(mu) / h;
        const double mag = cabs(sp);
        if (!(cimag(sp) > 1e-3 * mag)) continue; /* the pairs, not the real lags */
        if (mag < wmin) {
          wmin = mag;
          mo->info.damped_omega = mag;
          mo->info.damped_zeta = -creal(sp) / mag;
        }
      }
    }
  } else {
    mo->tau_v = hs_valve_lag_time(&m->valve[0]);
  }
  mo->lead = p->ff_valve_lead ? mo->tau_v : 0.0;
  if (p->ff_hold_lead) mo->lead += 0.5 * h + (double)delay_samples * h;
  mo->info.ff_lead = mo->lead;
  /* estimator: bias gains per frame; history long enough for the longer latency */
  const double fcam = sense->camera_rate > 0.0 ? sense->camera_rate : 1.0 / h;
  if (p->camera_crossover > 0.0) {
    /* the twist mode the correction must stay below: the damped one with the damping on */
    const double wt = mo->damping ? mo->info.damped_omega : mo->info.mode_omega;
    if (wt > 0.0 && 2.0 * HS_PI * p->camera_crossover > 0.1 * wt) {
      rc = hs_error_set(err, HS_EINVAL, "control.estimator.camera_crossover_Hz = %g Hz: must be "
                        "below a tenth of the twist mode (%.3g Hz), so that the slow "
                        "correction stays apart from the damping loop", p->camera_crossover,
                        wt / (2.0 * HS_PI));
      goto fail;
    }
    if (p->camera_crossover >= 0.5 * fcam) {
      rc = hs_error_set(err, HS_EINVAL, "control.estimator.camera_crossover_Hz = %g Hz: must be "
                        "below half the camera's frame rate (%g Hz)", p->camera_crossover, fcam);
      goto fail;
    }
    mo->kappa_cam = 1.0 - exp(-2.0 * HS_PI * p->camera_crossover / fcam);
  }
  if (p->sensor_crossover > 0.0) {
    if (p->sensor_crossover >= 0.5 * sense->twist_rate) {
      rc = hs_error_set(err, HS_EINVAL, "control.estimator.sensor_crossover_Hz = %g Hz: must be "
                        "below half the twist sensor's rate (%g Hz)", p->sensor_crossover,
                        sense->twist_rate);
      goto fail;
    }
    mo->kappa_sen = 1.0 - exp(-2.0 * HS_PI * p->sensor_crossover / sense->twist_rate);
  }
  mo->info.camera_kappa = mo->kappa_cam;
  mo->info.sensor_kappa = mo->kappa_sen;
  mo->lat_cam = sense->camera_latency;
  mo->lat_sen = sense->twist_latency;
  {
    double lat = fmax(mo->lat_cam, mo->lat_sen);
    double cap = ceil(lat / h) + 3.0;
    if (cap > 1e7) {
      rc = hs_error_set(err, HS_EINVAL, "control.estimator: a latency of %g s is %.3g samples, "
                        "more than the history limit of 1e7", lat, cap);
      goto fail;
    }
    mo->hist_cap = (int)cap;
    mo->hist = calloc((size_t)mo->hist_cap * 4u, sizeof(double));
    if (!mo->hist) {
      rc = hs_error_set(err, HS_ENOMEM, "control: cannot allocate the estimator's history");
      goto fail;
    }
  }
  if ((rc = build_table(mo, tr, t_end + mo->lead, err))) goto fail;
  hs_motion_reset(mo);
  *out = mo;
  return HS_OK;
fail:
  hs_motion_free(&mo);
  return rc;
}

void hs_motion_free(hs_motion **mo) {
  if (!mo || !*mo) return;
  free((*mo)->tab);
  free((*mo)->dtab);
  free((*mo)->ftab);
  free((*mo)->hist);
  free(*mo);
  *mo = NULL;
}

void hs_motion_reset(hs_motion *mo) { memset(&mo->s, 0, sizeof mo->s); }

size_t hs_motion_mem_size(const hs_motion *mo) {
  return sizeof mo->s + sizeof(double) * 4u * (size_t)mo->hist_cap;
}

void hs_motion_mem_save(const hs_motion *mo, void *buf) {
  memcpy(buf, &mo->s, sizeof mo->s);
  memcpy((char *)buf + sizeof mo->s, mo->hist, sizeof(double) * 4u * (size_t)mo->hist_cap);
}

void hs_motion_mem_restore(hs_motion *mo, const void *buf) {
  memcpy(&mo->s, buf, sizeof mo->s);
  memcpy(mo->hist, (const char *)buf + sizeof mo->s, sizeof(double) * 4u * (size_t)mo->hist_cap);
}

/* the estimator's and the observer's states serve joint 1 (part 0); an estimate has no
 * physical range of its own (-inf..inf) */
static void ref_state(hs_state_ref *r, const char *name, const char *unit, double scale,
                      double *value) {
  hs_controller_state_declare(&r->info, name, unit, -INFINITY, INFINITY, scale, 0);
  r->value = value;
}

int hs_motion_states(hs_motion *mo, hs_state_ref *out, int max) {
  static const char *const obs_name[HS_LQG_NBASE] = {
      "lqg_phi", "lqg_theta1", "lqg_dphi", "lqg_omega1", "lqg_pl", "lqg_spool",
      "lqg_dterm", "lqg_theta1_prev"};
  const char *const cu = mo->m->valve[0].p.coil_mode == HS_COIL_CURRENT ? "A" : "V";
  const char *const obs_unit[HS_LQG_NBASE] = {"rad", "rad", "rad/s", "rad/s", "Pa", "-", cu,
                                              "rad"};
  const double obs_scale[HS_LQG_NBASE] = {1e-2, 1.0, 1.0, 1.0, mo->m->p_supply, 1.0,
                                          mo->u_rated[0], 1.0};
  static const char *const q_name[HS_LQG_NMAX - HS_LQG_NBASE] = {
      "lqg_cmd_1", "lqg_cmd_2", "lqg_cmd_3", "lqg_cmd_4",
      "lqg_cmd_5", "lqg_cmd_6", "lqg_cmd_7", "lqg_cmd_8"};
  hs_state_ref all[8 + HS_LQG_NMAX];
  int n = 0;
  ref_state(&all[n++], "est_theta1_prev", "rad", 1.0, &mo->s.th_prev);
  ref_state(&all[n++], "est_omega1", "rad/s", 1.0, &mo->s.dth);
  if (mo->k_col > 0.0) {
    ref_state(&all[n++], "est_twist", "rad", 1e-2, &mo->s.phi_f);
    ref_state(&all[n++], "est_twist_prev", "rad", 1e-2, &mo->s.phi_f_prev);
    ref_state(&all[n++], "est_twist_rate", "rad/s", 1.0, &mo->s.dphi);
  }
  if (mo->damping)
    for (int i = 0; i < mo->lqg.n; ++i) {
      if (i < HS_LQG_NBASE)
        ref_state(&all[n++], obs_name[i], obs_unit[i], obs_scale[i], &mo->s.xo[i]);
      else if (mo->lqg.bias && i == mo->lqg.n - 1)
        ref_state(&all[n++], "lqg_torque_bias", "Pa", mo->m->p_supply, &mo->s.xo[i]);
      else
        ref_state(&all[n++], q_name[i - HS_LQG_NBASE], cu, mo->u_rated[0], &mo->s.xo[i]);
    }
  for (int i = 0; i < n && i < max; ++i) out[i] = all[i];
  return n;
}

/* History entry nearest before tq, linear: phi_m and the joint angles at tq. */
static void hist_at(const hs_motion *mo, double tq, double out[3]) {
  const int cap = mo->hist_cap, n = mo->s.hist_count;
  int k = (mo->s.hist_head - 1 + cap) % cap;
  const double *r = mo->hist;
  if (n == 0) {
    out[0] = out[1] = out[2] = 0.0;
    return;
  }
  if (tq >= r[4 * k]) {
    memcpy(out, r + 4 * k + 1, 3 * sizeof(double));
    return;
  }
  for (int m = 1; m < n; ++m) {
    int prev = (k - 1 + cap) % cap;
    double t0 = r[4 * prev], t1 = r[4 * k];
    if (tq >= t0) {
      double w = t1 > t0 ? (tq - t0) / (t1 - t0) : 1.0;
      for (int c = 0; c < 3; ++c) out[c] = r[4 * prev + 1 + c] + w * (r[4 * k + 1 + c] - r[4 * prev + 1 + c]);
      return;
    }
    k = prev;
  }
  memcpy(out, r + 4 * k + 1, 3 * sizeof(double));
}

void hs_motion_observe(hs_motion *mo, const hs_motion_sample *s) { mo->s.smp = *s; }

void hs_motion_setpoint(hs_motion *mo, const hs_control_input *in, double sp[2]) {
  (void)in;
  const double t = mo->s.smp.t;
  lookup(mo, t, mo->s.row);
  if (mo->lead > 0.0) lookup(mo, t + mo->lead, mo->s.row_lead);
  else memcpy(mo->s.row_lead, mo->s.row, sizeof mo->s.row);
  if (mo->s.ref_off[0] != 0.0 || mo->s.ref_off[1] != 0.0)
    for (int j = 0; j < 2; ++j) {
      mo->s.row[C_TH1 + j] += mo->s.ref_off[j];
      mo->s.row_lead[C_TH1 + j] += mo->s.ref_off[j];
    }
  sp[0] += mo->s.row[C_DSP1] + mo->corr_th1;
}

void hs_motion_set_loop_offset(hs_motion *mo, double dtheta1) { mo->loop_off1 = dtheta1; }

void hs_motion_set_correction(hs_motion *mo, double dtheta1, double dpl1) {
  mo->corr_th1 = dtheta1;
  mo->corr_pl1 = dpl1;
}

static void estimate(hs_motion *mo, const hs_control_input *in) {
  const double h = mo->h;
  const hs_motion_sample *sm = &mo->s.smp;
  const hs_actuator_params *ap = &mo->m->actuator[0].p;
  if (!mo->s.primed) mo->s.th_prev = in->theta[0];
  const double dth_raw = (in->theta[0] - mo->s.th_prev) / h;
  mo->s.th_prev = in->theta[0];
  mo->s.dth += h / (RATE_TAU + h) * (dth_raw - mo->s.dth);
  if (mo->k_col <= 0.0) return;
  const double tq =
      mo->dm[0] * (sm->pa[0] - sm->pb[0]) - hs_actuator_friction_smooth(ap, mo->s.dth);
  const double phi_m = -tq / mo->k_col;
  if (!mo->s.primed) mo->s.phi_f = mo->s.phi_f_prev = phi_m;
  mo->s.phi_f += h / (EST_TAU + h) * (phi_m - mo->s.phi_f);
  mo->s.dphi += h / (RATE_TAU + h) * ((mo->s.phi_f - mo->s.phi_f_prev) / h - mo->s.dphi);
  mo->s.phi_f_prev = mo->s.phi_f;
  mo->s.primed = 1;
  /* history for the delayed sources */
  double *slot = mo->hist + 4 * mo->s.hist_head;
  slot[0] = sm->t;
  slot[1] = mo->s.phi_f;
  slot[2] = in->theta[0];
  slot[3] = in->theta[1];
  mo->s.hist_head = (mo->s.hist_head + 1) % mo->hist_cap;
  if (mo->s.hist_count < mo->hist_cap) ++mo->s.hist_count;
  if (mo->kappa_cam > 0.0 && sm->camera_new && in->camera_valid && sm->t >= mo->lat_cam) {
    double past[3], fk[2];
    hist_at(mo, sm->t - mo->lat_cam, past);
    hs_arm_fk(mo->arm, past[1], past[2], fk);
    const double c_enc[2] = {mo->a0[0] + fk[0], mo->a0[1] + fk[1]};
    const double phi_cam = hs_twist_estimate(c_enc, in->ee_camera);
    mo->s.bias += mo->kappa_cam * (phi_cam - past[0] - mo->s.bias);
  }
  if (mo->kappa_sen > 0.0 && sm->twist_new && sm->t >= mo->lat_sen) {
    double past[3];
    hist_at(mo, sm->t - mo->lat_sen, past);
    mo->s.bias += mo->kappa_sen * (sm->twist_sensor - past[0] - mo->s.bias);
  }
  mo->s.phi_hat = mo->s.phi_f + mo->s.bias;
}

/* The load-pressure innovation of joint 1 with the friction the actuator takes now instead
 * of the plan's. The plan's load pressure carries the friction at the planned speed; the
 * actuator's friction follows its actual speed, which near the plan's reversals (the
 * pre-compensation's ring) keeps its sign where the plan's turns, and the filter's linear
 * model would read the difference (up to 2 F_c / D_M) as twist (docs/control.md sec. 10.1).
 * The friction is taken at the filter's own estimate of the speed after this sample's
 * update, w = w_plan + z_dtheta|k, which itself depends on the innovation e1:
 *   e1 = e1p + (f(w_plan) - f(w)) / D_M,   w = c + m e1,
 * with e1p the innovation against the plan, c the speed the filter would estimate with the
 * encoder's innovation alone and m its gain per pascal. One scalar equation in w,
 *   g(w) = w - c - m e1p - (m / D_M) (f(w_plan) - f(w)) = 0,
 * increasing in w where m >= 0 (f is: viscous >= 0, tanh), solved by Newton's method kept
 * inside a bracket. (Iterating the substitution instead alternates between two values at
 * 1 ms: the tanh's slope 1/w_s times m / D_M exceeds one.) f is the model's friction law
 * with its smoothing speed at least FRIC_SMOOTH_MIN (the margins at rest). */
static double friction_innovation(const hs_motion *mo, const double *r, double e0, double e1p) {
  const hs_actuator_params *ap = &mo->fric_ap1;
  const hs_lqg *g = &mo->lqg;
  const double dm = mo->dm[0], wp = r[C_W1];
  const double mg = g->M[HS_J1_DTHETA][1];
  const double c = wp + mo->s.xo[HS_J1_DTHETA] + g->M[HS_J1_DTHETA][0] * e0;
  const double fp = r[C_FR1] * dm; /* N m, the plan's friction */
  if (!(mg >= 0.0)) /* not monotone: at the speed the encoder's innovation alone gives */
    return e1p + (fp - hs_actuator_friction_smooth(ap, c)) / dm;
  const double k = mg / dm, rhs = c + mg * e1p + k * fp;
  /* g(w) = w + k f(w) - rhs, f = v w + F_c tanh(w / w_s): bracket from |tanh| <= 1 */
  const double sl = 1.0 + k * ap->viscous;
  double lo = (rhs - k * ap->coulomb) / sl, hi = (rhs + k * ap->coulomb) / sl;
  double w = 0.5 * (lo + hi);
  for (int it = 0; it < 60; ++it) {
    const double th = tanh(w / ap->friction_reg_speed);
    const double gw = sl * w + k * ap->coulomb * th - rhs;
    if (gw > 0.0) hi = w;
    else lo = w;
    const double dg = sl + k * ap->coulomb * (1.0 - th * th) / ap->friction_reg_speed;
    double wn = w - gw / dg;
    if (!(wn > lo && wn < hi)) wn = 0.5 * (lo + hi);
    const int done = fabs(wn - w) <= 1e-12 * (1e-3 + fabs(w));
    w = wn;
    if (done) break;
  }
  return e1p + (fp - hs_actuator_friction_smooth(ap, w)) / dm;
}

void hs_motion_command(hs_motion *mo, const hs_control_input *in, double u[2]) {
  const hs_model *m = mo->m;
  estimate(mo, in);
  const double *rl = mo->s.row_lead, *r = mo->s.row;
  double u_pre = 0.0;
  for (int j = 0; j < 2; ++j) {
    if (mo->p.ff_gain[j] == 0.0) continue;
    const double x = hs_ff_opening_lapped(mo->k_land[j], mo->underlap[j], rl[C_QL1 + j], m->p_supply, m->p_tank,
                             mo->s.smp.pa[j], mo->s.smp.pb[j]);
    u[j] += mo->p.ff_gain[j] * x * mo->u_rated[j];
  }
  u_pre = u[0];
  double du = 0.0;
  const hs_lqg *g = &mo->lqg;
  double zc[HS_LQG_NMAX];
  if (mo->damping) {
    /* the current estimate from this sample's encoder and load pressure, then the gain on
     * it, its twist corrected by the slow bias */
    const double y[2] = {in->theta[0] - r[C_TH1] - mo->corr_th1 - mo->loop_off1,
                         mo->s.smp.pa[0] - mo->s.smp.pb[0] - r[C_PL1] - mo->corr_pl1};
    double e[2] = {y[0] - mo->s.xo[HS_J1_THETA], y[1] - mo->s.xo[HS_J1_PL]};
    if (mo->fric1) e[1] = friction_innovation(mo, r, e[0], e[1]);
    for (int i = 0; i < g->n; ++i) zc[i] = mo->s.xo[i] + g->M[i][0] * e[0] + g->M[i][1] * e[1];
    for (int i = 0; i < g->n; ++i) du -= g->K[i] * zc[i];
    du -= g->K[HS_J1_PHI] * mo->s.bias;
    u[0] += du;
  }
  for (int j = 0; j < 2; ++j) {
    if (u[j] > mo->cmd_max[j]) u[j] = mo->cmd_max[j];
    if (u[j] < -mo->cmd_max[j]) u[j] = -mo->cmd_max[j];
  }
  if (mo->damping) {
    /* the prediction's input is the damping command as applied (after saturation) */
    const double applied = u[0] - u_pre;
    double xn[HS_LQG_NMAX];
    for (int i = 0; i < g->n; ++i) {
      double v = g->G[i] * applied;
      for (int j = 0; j < g->n; ++j) v += g->F[i][j] * zc[j];
      xn[i] = v;
    }
    memcpy(mo->s.xo, xn, sizeof(double) * (size_t)g->n);
    mo->s.phi_hat = r[C_PHI] + zc[HS_J1_PHI] + mo->s.bias;
  }
  mo->s.u_last = u[0];
}

double hs_motion_twist_estimate(const hs_motion *mo) { return mo->s.phi_hat; }
double hs_motion_twist_planned(const hs_motion *mo) { return mo->s.row[C_PHI]; }
double hs_motion_planned_theta1(const hs_motion *mo) { return mo->s.row[C_TH1]; }
void hs_motion_planned_load_pressure(const hs_motion *mo, double pl[2]) {
  pl[0] = mo->s.row[C_PL1];
  pl[1] = mo->s.row[C_PL2];
}

void hs_motion_get_info(const hs_motion *mo, hs_motion_info *info) { *info = mo->info; }
