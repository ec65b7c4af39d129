/* The derivative's stage kernels (internal to src/plant).
 *
 * Each public stage function (hs_valve_deriv, hs_valve_flows, hs_actuator_eval_all,
 * hs_fluid_bulk_modulus, hs_arm_dynamics, hs_column_eval, hs_model_coords) is its kernel
 * here called with the configuration read from the component (form 0), and
 * hs_plant_deriv's specialised forms (plant.c, hs_model.deriv_form, decided once at
 * create) call the same kernels with the configuration a compile-time constant: the
 * branches on it and the loads of offsets and flags vanish, and what remains is the same
 * floating-point operations in the same order, so the same bits (no operation is
 * reassociated: a constant 0.0 that is added stays added, as it turns -0 into +0). */
#ifndef HSCARA_PLANT_HOT_H
#define HSCARA_PLANT_HOT_H

#include <math.h>

#include "hscara/actuator.h"
#include "hscara/arm.h"
#include "hscara/column.h"
#include "hscara/fluid.h"
#include "hscara/plant.h"
#include "hscara/valve.h"

#define HS_HOT static inline __attribute__((always_inline))

/* ---- valve ---- */
#ifdef HS_TEST_EXTRA_VALVE_STATE
/* the test build's transducer: HS_TEST_LVDT_GAIN V per stroke, first-order output filter */
#define HS_TEST_LVDT_GAIN 10.0
#define HS_TEST_LVDT_TAU 5e-4
#endif

/*
 * Form 1, a plain valve: voltage-driven coil, second-order spool without a rate limit,
 * critically lapped lands; its states coil, spool, spool rate at 0, 1, 2. */
HS_HOT int hs_valve_is_plain(const hs_valve *v) {
  return v->p.coil_mode == HS_COIL_VOLTAGE && v->p.spool_order == HS_SPOOL_SECOND &&
         v->p.spool_rate_limit == 0.0 && v->p.underlap == 0.0 && v->has_coil_state &&
         v->nstate == 3 && v->off_coil == 0 && v->off_spool == 1 && v->off_spool_rate == 2;
}

HS_HOT double hs_valve_current_k(const hs_valve *v, const double *xv, double u, int plain) {
  return (plain || v->has_coil_state) ? xv[plain ? 0 : v->off_coil] : u;
}

HS_HOT void hs_valve_deriv_k(const hs_valve *v, const double *xv, double u, double *dxv,
                             int plain) {
  const hs_valve_params *p = &v->p;
  const int oc = plain ? 0 : v->off_coil, os = plain ? 1 : v->off_spool,
            orate = plain ? 2 : v->off_spool_rate;
  if (plain || v->has_coil_state) {
    double i = xv[oc];
    dxv[oc] = (plain || p->coil_mode == HS_COIL_VOLTAGE)
                  ? (u - p->coil_resistance * i) / p->coil_inductance
                  : (u - i) / p->amp_time_constant;
  }
  double target = hs_valve_current_k(v, xv, u, plain) / p->rated_current;
  double x = xv[os];
  const double r = plain ? 0.0 : p->spool_rate_limit;
  if (!plain && p->spool_order == HS_SPOOL_FIRST) {
    double vs = (target - x) / p->spool_time_constant;
    if (r > 0.0) vs /= sqrt(1.0 + (vs / r) * (vs / r)); /* pilot-flow saturation */
    dxv[os] = vs;
  } else {
    double xd = xv[orate];
    const double two_zw = v->spool_2zw;
    double vs = v->spool_wn2 * (target - x) / two_zw;
    if (r > 0.0) vs /= sqrt(1.0 + (vs / r) * (vs / r));
    dxv[os] = xd;
    dxv[orate] = two_zw * (vs - xd);
  }
#ifdef HS_TEST_EXTRA_VALVE_STATE
  dxv[v->off_lvdt] = (HS_TEST_LVDT_GAIN * x - xv[v->off_lvdt]) / HS_TEST_LVDT_TAU;
#endif
}

/* One land's flow per unit opening, hs_orifice_flow(1, dp, transition_dp) with its
 * constant sqrt(transition_dp)/4 from init: the same value to the bit (k = 1 and the
 * factor 1/4 are exact), one square root per open land. */
HS_HOT double hs_land_flow(const hs_valve *v, double dp) {
  const double a = fabs(dp), ptr = v->p.transition_dp;
  if (a >= ptr) return dp > 0.0 ? sqrt(a) : -sqrt(a);
  const double s = dp / ptr;
  return v->orifice_lam * s * (5.0 - s * s);
}

/* Critically lapped (plain), the openings xu + x and xu - x are 0.0 + x and 0.0 - x: at
 * most one of them is positive, and then it is x or -x exactly. */
/* *qp: what the supply delivers through the P -> A and P -> B lands, the same sum in the
 * same order as hs_valve_supply_flow (so the same bits) */
HS_HOT void hs_valve_flows_k(const hs_valve *v, double spool, double ps, double pt, double pa,
                             double pb, double *qa, double *qb, double *qp, int plain) {
  double x = spool > 1.0 ? 1.0 : (spool < -1.0 ? -1.0 : spool);
  double xu = plain ? 0.0 : v->p.underlap, k = v->k_land;
  double open_pos = xu + x, open_neg = xu - x; /* P->A & B->T ; A->T & P->B */
  double q_a = 0.0, q_b = 0.0, q_p = 0.0;
  if (open_pos > 0.0) {
    const double pta = k * open_pos * hs_land_flow(v, ps - pa); /* P -> A */
    q_a += pta;
    q_p += pta;
    q_b -= k * open_pos * hs_land_flow(v, pb - pt); /* B -> T */
  }
  if ((!plain || !(open_pos > 0.0)) && open_neg > 0.0) {
    q_a -= k * open_neg * hs_land_flow(v, pa - pt); /* A -> T */
    const double ptb = k * open_neg * hs_land_flow(v, ps - pb); /* P -> B */
    q_b += ptb;
    q_p += ptb;
  }
  *qa = q_a;
  *qb = q_b;
  *qp = q_p;
}

/* ---- fluid ----
 * Form 1: isothermal entrained air (air_fraction > 0, polytropic_index = 1). */
HS_HOT int hs_fluid_is_isothermal_air(const hs_fluid *f) {
  return f->air_ratio_ref > 0.0 && f->inv_n == 1.0;
}

/* fluid.c: below HS_P_ATM (rare: not inlined) */
double hs_fluid_cavitating_bulk_modulus(const hs_fluid *f, double p);

/* Above HS_P_ATM the positive floor of fluid.c is p itself (HS_P_ATM > its 1 Pa). */
HS_HOT double hs_fluid_bulk_modulus_k(const hs_fluid *f, double p, int iso) {
  if (p < HS_P_ATM) return hs_fluid_cavitating_bulk_modulus(f, p);
  if (!iso && f->air_ratio_ref <= 0.0) return f->p.bulk_modulus;
  const double pe = p, b = f->p.bulk_modulus;
  if (iso || f->inv_n == 1.0) {
    /* isothermal: R = R0 p0/p, so beta_e = beta (p + R0 p0) p / (p^2 + R0 p0 beta):
     * one division and no pow() on the hot path */
    return b * (pe + f->r0p0) * pe / (pe * pe + f->r0p0_beta);
  }
  double r = f->air_ratio_ref * pow(f->p.air_ref_pressure / pe, f->inv_n);
  /* beta_e = beta (1 + R) / (1 + R beta/(n p)), multiplied through by p to stay finite */
  return b * (1.0 + r) * pe / (pe + r * f->beta_over_n);
}

/* ---- actuator ----
 * Form 1, a plain actuator: no turbulent leak orifice, no relief valves, no Coulomb or
 * stiction friction (the laminar leak and the viscous friction stay). */
HS_HOT int hs_actuator_is_plain(const hs_actuator *a) {
  return !(a->k_leak > 0.0) && !(a->p.relief_crack_dp > 0.0) && !(a->p.coulomb > 0.0) &&
         !(a->p.stiction > 0.0);
}

HS_HOT void hs_actuator_eval_k(const hs_actuator *a, const hs_fluid *f, double theta,
                               double omega, double pa, double pb, double qa, double qb,
                               hs_actuator_eval *o, int plain, int iso) {
  const hs_actuator_params *p = &a->p;
  const double D = p->displacement;
  double va = p->dead_volume + D * (theta - p->angle_min);
  double vb = p->dead_volume + D * (p->angle_max - theta);
  /* a trial state deep beyond a stop must not flip the sign of a volume */
  if (va < a->v_min) va = a->v_min;
  if (vb < a->v_min) vb = a->v_min;
  double dp = pa - pb;

  double q_leak = p->leak_laminar * dp;
  if (!plain && a->k_leak > 0.0) q_leak += hs_orifice_flow(a->k_leak, dp, p->leak_transition_dp);
  double q_rel = 0.0;
  if (!plain && p->relief_crack_dp > 0.0) {
    double over = fabs(dp) - p->relief_crack_dp;
    if (over > 0.0) q_rel = (dp > 0.0 ? 1.0 : -1.0) * p->relief_gain * over;
  }

  double t_f = p->viscous * omega;
  if (!plain && (p->coulomb > 0.0 || p->stiction > 0.0)) {
    double level = p->coulomb;
    if (p->stiction > p->coulomb) {
      double r = omega / p->stribeck_speed;
      level += (p->stiction - p->coulomb) * exp(-r * r);
    }
    t_f += level * tanh(omega / p->friction_reg_speed);
  }

  double t_stop = 0.0;
  if (theta > p->angle_max) {
    t_stop = -p->stop_stiffness * (theta - p->angle_max) - p->stop_damping * omega;
    if (t_stop > 0.0) t_stop = 0.0;
  } else if (theta < p->angle_min) {
    t_stop = p->stop_stiffness * (p->angle_min - theta) - p->stop_damping * omega;
    if (t_stop < 0.0) t_stop = 0.0;
  }

  double t_hyd = D * dp;
  double q_ab = q_leak + q_rel;
  o->va = va;
  o->vb = vb;
  o->q_leak = q_leak;
  o->q_relief = q_rel;
  o->torque_hyd = t_hyd;
  o->torque_friction = t_f;
  o->torque_stop = t_stop;
  o->torque_net = t_hyd - t_f + t_stop;
  o->dpa = hs_fluid_bulk_modulus_k(f, pa, iso) / va * (qa - D * omega - q_ab);
  o->dpb = hs_fluid_bulk_modulus_k(f, pb, iso) / vb * (qb + D * omega + q_ab);
}

/* ---- arm ----
 * d0 = 1: joint 1 on the column axis (hs_arm.d0_zero); 0: read from the arm. */
HS_HOT void hs_arm_dynamics_k(const hs_arm *a, const double q[3], const double qd[3],
                              double M[3][3], double h[3], int d0) {
  /* relative angles of the three body pairs (0,1), (0,2), (1,2): theta1, theta1 + theta2,
   * theta2; the sum by the addition theorem saves a sincos */
  double s2 = sin(q[2]), c2 = cos(q[2]);
  double f[3] = {0.0, 0.0, 0.0}, fp[3] = {0.0, 0.0, 0.0};
  /* With joint 1 on the column axis (base_radius = 0, the default) d_0 = 0: the pairs
   * (0,1) and (0,2) do not couple (their terms would be exactly 0), so theta1 needs no
   * sincos, which saves one of the derivative's two libm calls; and M and h are the
   * general sums below with those zero terms dropped (adding an exact +0 changes no
   * bit of a positive inertia, and the zero products keep their place where a sign of
   * zero could differ). */
  if (d0 || a->d0_zero) {
    const double c = c2, s = s2;
    const double f2 = c * a->dg_dot[2] - s * a->dg_cross[2];
    const double fp2 = -s * a->dg_dot[2] - c * a->dg_cross[2];
    const double m0 = a->m_diag[0], m1 = a->m_diag[1], m2 = a->m_diag[2];
    const double r2 = f2 + m2, r1 = m1 + f2, m11 = r1 + r2;
    M[2][2] = m2;
    M[2][1] = M[2][0] = r2;
    M[1][2] = r2;
    M[1][1] = M[1][0] = m11;
    M[0][2] = 0.0 + r2;
    M[0][1] = 0.0 + m11;
    M[0][0] = m0 + m11;
    const double w0 = qd[0], w1 = qd[0] + qd[1], w2 = qd[0] + qd[1] + qd[2];
    const double hp0 = 0.0 * w1 * w1 + 0.0 * w2 * w2;
    const double hp1 = -0.0 * w0 * w0 + fp2 * w2 * w2;
    const double hp2 = -0.0 * w0 * w0 - fp2 * w1 * w1;
    h[2] = hp2;
    h[1] = hp1 + h[2];
    h[0] = hp0 + h[1];
    return;
  }
  const double s1 = sin(q[1]), c1 = cos(q[1]);
  const double cs_[3] = {c1, c1 * c2 - s1 * s2, c2}, sn_[3] = {s1, s1 * c2 + c1 * s2, s2};
  for (int k = 0; k < 3; ++k) {
    double c = cs_[k], s = sn_[k];
    f[k] = c * a->dg_dot[k] - s * a->dg_cross[k];     /* M_psi[i][j] */
    fp[k] = -s * a->dg_dot[k] - c * a->dg_cross[k];   /* its derivative in delta */
  }
  double Mp[3][3] = {{a->m_diag[0], f[0], f[1]},
                     {f[0], a->m_diag[1], f[2]},
                     {f[1], f[2], a->m_diag[2]}};
  double w0 = qd[0], w1 = qd[0] + qd[1], w2 = qd[0] + qd[1] + qd[2]; /* psidot */
  double hp[3];
  hp[0] = fp[0] * w1 * w1 + fp[1] * w2 * w2;
  hp[1] = -fp[0] * w0 * w0 + fp[2] * w2 * w2;
  hp[2] = -fp[1] * w0 * w0 - fp[2] * w1 * w1;
  /* M = S^T Mp S with S lower-triangular ones: M[i][j] = sum_{a>=i, b>=j} Mp[a][b] */
  double cs[3][3]; /* column suffix sums: cs[a][j] = sum_{b>=j} Mp[a][b] */
  for (int r = 0; r < 3; ++r) {
    cs[r][2] = Mp[r][2];
    cs[r][1] = Mp[r][1] + cs[r][2];
    cs[r][0] = Mp[r][0] + cs[r][1];
  }
  for (int j = 0; j < 3; ++j) {
    M[2][j] = cs[2][j];
    M[1][j] = cs[1][j] + M[2][j];
    M[0][j] = cs[0][j] + M[1][j];
  }
  h[2] = hp[2];
  h[1] = hp[1] + h[2];
  h[0] = hp[0] + h[1];
}

/* ---- column ----
 * The modal model's forces: m_n eta_n'' + M_bn phi'' = f_n; the top row gets
 * -sum (M_bn/m_n) f_n once eta'' is eliminated (its inertia is then the Schur
 * complement j_top). nmodes: c->nmodes (a constant in a specialised form). */
HS_HOT double hs_column_modal_eval_k(const hs_column *c, const double *restrict q,
                                     const double *restrict qd, double phi_top,
                                     double omega_top, double *restrict acc, int nmodes) {
  double s = 0.0;
  for (int i = 0; i < nmodes; ++i) {
    double f = -c->mode_k[i] * q[i] - c->mode_c[i] * qd[i];
    acc[i] = f * c->mode_inv_m[i];
    s += c->mode_a[i] * f;
  }
  return -c->k_static * phi_top - c->c_static * omega_top - s;
}

HS_HOT void hs_column_modal_finish_k(const hs_column *c, double phi_top_dd,
                                     double *restrict acc, int nmodes) {
  for (int i = 0; i < nmodes; ++i) acc[i] -= c->mode_a[i] * phi_top_dd;
}

/* ---- plant ----
 * hs_model_coords from the coordinates q and rates qd (the state's blocks), with the
 * support and the chain's length given. */
HS_HOT void hs_model_coords_k(const hs_model *m, const double *q, const double *qd,
                              double q3[3], double qd3[3], int compliant, int nq) {
  const int o = compliant ? 0 : 1;
  q3[0] = qd3[0] = 0.0;
  /* joint 2 held rigid: at its angle, at rest */
  q3[2] = m->arm.p.fixed_theta2;
  qd3[2] = 0.0;
  /* element by element (nq is 1 to 3): the loop this was became two memcpy calls per
   * derivative */
  q3[o] = q[0];
  qd3[o] = qd[0];
  if (nq > 1) {
    q3[o + 1] = q[1];
    qd3[o + 1] = qd[1];
  }
  if (nq > 2) {
    q3[2] = q[2];
    qd3[2] = qd[2];
  }
}

#endif
