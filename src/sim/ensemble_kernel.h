/* The lane kernel: the one-joint rig plant's derivative (plant.c hs_plant_deriv with
 * valve.c, actuator.c and fluid.c, for plant.arm.joints = 1 on a rigid support, a
 * voltage-driven coil and a second-order spool, the supply constant) and run.c's RK4 /
 * Heun step, for LW lanes at once in GCC vector extensions. Included by ensemble.c once
 * per instruction set with LW (lanes), LSUF (name suffix), LTARGET (function attribute)
 * and LSQRT (the vector square root) defined.
 *
 * Every lane computes exactly the scalar code's operations in the scalar code's order
 * (IEEE addition, multiplication, division and square root are correctly rounded on
 * either path; no contraction into FMA: -ffp-contract=off and no SLP vectoriser for this
 * file): the lane's numbers are the scalar run's to the bit, which test_ensemble checks
 * against hs_plant_deriv and hs_sim_run. A branch of the scalar code is both sides
 * computed and the lane's side selected; tanh, exp and pow are libm's, lane by lane,
 * where a lane needs them. Keep this file in step with those functions. */

#define LCAT2(a, b) a##b
#define LCAT(a, b) LCAT2(a, b)
#define LVD LCAT(hs_vd, LW)
#define LVL LCAT(hs_vl, LW)
#define LFN(name) LCAT(name, LSUF)

typedef double LVD __attribute__((vector_size(8 * LW)));
typedef long long LVL __attribute__((vector_size(8 * LW)));

static LTARGET inline LVD LFN(ld)(const double *p) {
  LVD v;
  memcpy(&v, p, sizeof v);
  return v;
}
static LTARGET inline void LFN(st)(double *p, LVD v) { memcpy(p, &v, sizeof v); }
static LTARGET inline LVD LFN(bc)(double a) {
  LVD v;
  for (int l = 0; l < LW; ++l) v[l] = a;
  return v;
}
/* m ? a : b, lane by lane (m: all ones or all zeros) */
static LTARGET inline LVD LFN(sel)(LVL m, LVD a, LVD b) {
  return (LVD)(((LVL)a & m) | ((LVL)b & ~m));
}
/* 1 if any lane's mask is set: a branch no lane takes is not computed */
static LTARGET inline int LFN(any)(LVL m) {
  long long r = 0;
  for (int l = 0; l < LW; ++l) r |= m[l];
  return r != 0;
}
static LTARGET inline LVD LFN(vabs)(LVD a) {
  const LVL mask = (LVL)LFN(bc)(0.0) | 0x7fffffffffffffffLL;
  return (LVD)((LVL)a & mask);
}

/* valve.c land_flow */
static LTARGET inline LVD LFN(land_flow)(LVD dp, LVD ptr, LVD lam) {
  const LVD a = LFN(vabs)(dp), sq = LSQRT(a);
  const LVD turb = LFN(sel)((LVL)(dp > 0.0), sq, -sq);
  const LVL big = (LVL)(a >= ptr);
  if (!LFN(any)(~big)) return turb;
  const LVD s = dp / ptr;
  const LVD lamv = lam * s * (5.0 - s * s);
  return LFN(sel)(big, turb, lamv);
}

/* fluid.c hs_orifice_flow */
static LTARGET inline LVD LFN(orifice)(LVD k, LVD dp, LVD p_tr) {
  const LVD a = LFN(vabs)(dp), sq = LSQRT(a);
  const LVD turb = LFN(sel)((LVL)(dp > 0.0), k * sq, -k * sq);
  const LVD s = dp / p_tr;
  const LVD lamv = k * LSQRT(p_tr) * 0.25 * s * (5.0 - s * s);
  return LFN(sel)((LVL)(a >= p_tr), turb, lamv);
}

/* fluid.c hs_fluid_bulk_modulus (with cavitating_bulk_modulus and positive_floor) */
static LTARGET inline LVD LFN(bulk)(const hs_lane_consts *c, LVD p) {
  const LVD b = LFN(ld)(c->beta), ar = LFN(ld)(c->air_ratio), inv_n = LFN(ld)(c->inv_n);
  const LVD r0p0 = LFN(ld)(c->r0p0);
  const LVD one = LFN(bc)(1.0);
  const LVL floor_ok = (LVL)(p >= 1.0);
  const LVD pe = LFN(any)(~floor_ok) ? LFN(sel)(floor_ok, p, 1.0 / (2.0 - p)) : p;
  /* pow(air_ref / pe, inv_n) where a lane's law needs it (the same argument on both
   * branches) */
  LVD pw = LFN(bc)(0.0);
  if (c->pow_mask) {
    const LVD arg = LFN(ld)(c->air_ref) / pe;
    for (int l = 0; l < LW; ++l)
      if (c->pow_mask >> l & 1u) pw[l] = pow(arg[l], inv_n[l]);
  }
  const LVL iso = (LVL)(inv_n == 1.0), air = (LVL)(ar > 0.0);
  const LVL low = (LVL)(p < HS_P_ATM);
  LVD cav = b, above = b;
  if (LFN(any)(low)) {
    /* below the saturation pressure */
    const double ps = HS_P_ATM, xr = HS_FLUID_AIR_RELEASE;
    const LVD d = ps - pe;
    const LVD pg = xr * d * d * d / (ps * ps);
    const LVD sg = xr * d * d * (ps + 2.0 * pe) / (ps * ps);
    const LVD pr = LFN(sel)(air, LFN(sel)(iso, r0p0, ar * pw * pe), LFN(bc)(0.0));
    cav = b * pe * (pe + pr + pg) / (pe * pe + b * pr * inv_n + b * sg);
  }
  if (LFN(any)(~low & air)) {
    /* above it */
    LVD e_iso = b, e_pow = b;
    if (LFN(any)(iso)) e_iso = b * (pe + r0p0) * pe / (pe * pe + r0p0 * b);
    if (c->pow_mask) {
      const LVD r = ar * pw;
      e_pow = b * (one + r) * pe / (pe + r * LFN(ld)(c->beta_over_n));
    }
    above = LFN(sel)(air, LFN(sel)(iso, e_iso, e_pow), b);
  }
  return LFN(sel)(low, cav, above);
}

static LTARGET void LFN(deriv)(const hs_lane_consts *c, const double x[HS_LANE_NX][HS_LANES_MAX],
                               const double *uu, double dx[HS_LANE_NX][HS_LANES_MAX]) {
  const LVD zero = LFN(bc)(0.0);
  const LVD theta = LFN(ld)(x[LX_TH]), omega = LFN(ld)(x[LX_OM]);
  const LVD pa = LFN(ld)(x[LX_PA]), pb = LFN(ld)(x[LX_PB]);
  const LVD coil = LFN(ld)(x[LX_COIL]), spool = LFN(ld)(x[LX_SP]), xd = LFN(ld)(x[LX_SR]);
  /* valve stage: hs_valve_saturate, hs_valve_deriv (voltage coil, second-order spool) */
  const LVD cmax = LFN(ld)(c->cmax), u = LFN(ld)(uu);
  const LVD cmd = LFN(sel)((LVL)(u > cmax), cmax, LFN(sel)((LVL)(u < -cmax), -cmax, u));
  LFN(st)(dx[LX_COIL], (cmd - LFN(ld)(c->coil_r) * coil) / LFN(ld)(c->coil_l));
  const LVD target = coil / LFN(ld)(c->rated_i);
  const LVD two_zw = LFN(ld)(c->two_zw), rl = LFN(ld)(c->rate_lim);
  LVD vs = LFN(ld)(c->wn2) * (target - spool) / two_zw;
  const LVL lim = (LVL)(rl > 0.0);
  if (LFN(any)(lim)) {
    const LVD vr = vs / rl;
    vs = LFN(sel)(lim, vs / LSQRT(1.0 + vr * vr), vs);
  }
  LFN(st)(dx[LX_SP], xd);
  LFN(st)(dx[LX_SR], two_zw * (vs - xd));
  /* flow stage: hs_valve_flows */
  const LVD ps = LFN(ld)(c->ps), pt = LFN(ld)(c->pt), ptr = LFN(ld)(c->ptr);
  const LVD lam = LFN(ld)(c->lam), k = LFN(ld)(c->k_land), xu = LFN(ld)(c->xu);
  const LVD xs = LFN(sel)((LVL)(spool > 1.0), LFN(bc)(1.0),
                          LFN(sel)((LVL)(spool < -1.0), LFN(bc)(-1.0), spool));
  const LVD open_pos = xu + xs, open_neg = xu - xs;
  const LVL mp = (LVL)(open_pos > 0.0), mn = (LVL)(open_neg > 0.0);
  LVD qa = LFN(sel)(mp, zero + k * open_pos * LFN(land_flow)(ps - pa, ptr, lam), zero);
  LVD qb = LFN(sel)(mp, zero - k * open_pos * LFN(land_flow)(pb - pt, ptr, lam), zero);
  qa = LFN(sel)(mn, qa - k * open_neg * LFN(land_flow)(pa - pt, ptr, lam), qa);
  qb = LFN(sel)(mn, qb + k * open_neg * LFN(land_flow)(ps - pb, ptr, lam), qb);
  /* actuator stage: hs_actuator_eval_all */
  const LVD D = LFN(ld)(c->D), dead = LFN(ld)(c->dead), amin = LFN(ld)(c->amin);
  const LVD amax = LFN(ld)(c->amax), vmin = LFN(ld)(c->vmin);
  LVD va = dead + D * (theta - amin);
  LVD vb = dead + D * (amax - theta);
  va = LFN(sel)((LVL)(va < vmin), vmin, va);
  vb = LFN(sel)((LVL)(vb < vmin), vmin, vb);
  const LVD dp = pa - pb;
  LVD q_leak = LFN(ld)(c->leak_lam) * dp;
  const LVD kl = LFN(ld)(c->k_leak);
  const LVL leak = (LVL)(kl > 0.0);
  if (LFN(any)(leak))
    q_leak = LFN(sel)(leak, q_leak + LFN(orifice)(kl, dp, LFN(ld)(c->leak_tr)), q_leak);
  const LVD crack = LFN(ld)(c->crack);
  LVD q_rel = zero;
  if (LFN(any)((LVL)(crack > 0.0))) {
    const LVD over = LFN(vabs)(dp) - crack;
    const LVD sgn = LFN(sel)((LVL)(dp > 0.0), LFN(bc)(1.0), LFN(bc)(-1.0));
    q_rel = LFN(sel)((LVL)(crack > 0.0) & (LVL)(over > 0.0), sgn * LFN(ld)(c->relief_gain) * over,
                     zero);
  }
  LVD t_f = LFN(ld)(c->viscous) * omega;
  for (int l = 0; l < LW && c->fric_mask; ++l)
    if (c->fric_mask >> l & 1u) t_f[l] = hs_lane_friction_add(c->act[l], omega[l], t_f[l]);
  LVD t_stop = zero;
  const LVL hi = (LVL)(theta > amax), lo = (LVL)(theta < amin);
  if (LFN(any)(hi | lo)) {
    const LVD sk = LFN(ld)(c->stop_k), sc = LFN(ld)(c->stop_c);
    LVD up = -sk * (theta - amax) - sc * omega;
    up = LFN(sel)((LVL)(up > 0.0), zero, up);
    LVD dn = sk * (amin - theta) - sc * omega;
    dn = LFN(sel)((LVL)(dn < 0.0), zero, dn);
    t_stop = LFN(sel)(hi, up, LFN(sel)(lo, dn, zero));
  }
  const LVD t_hyd = D * dp;
  const LVD q_ab = q_leak + q_rel;
  const LVD torque = t_hyd - t_f + t_stop;
  LFN(st)(dx[LX_PA], LFN(bulk)(c, pa) / va * (qa - D * omega - q_ab));
  LFN(st)(dx[LX_PB], LFN(bulk)(c, pb) / vb * (qb + D * omega + q_ab));
  /* chain stage: one joint on a rigid support */
  LFN(st)(dx[LX_TH], omega);
  LFN(st)(dx[LX_OM], torque / LFN(ld)(c->j));
}

/* run.c plant_step, lane by lane, with hs_state_check's verdict */
static LTARGET unsigned LFN(step)(const hs_lane_consts *c, hs_lane_state *s, double h, int heun,
                                  int want_hl) {
  const int n = HS_LANE_NX;
  double(*k1)[HS_LANES_MAX] = s->k[0], (*k2)[HS_LANES_MAX] = s->k[1];
  double(*k3)[HS_LANES_MAX] = s->k[2], (*k4)[HS_LANES_MAX] = s->k[3];
  double(*xt)[HS_LANES_MAX] = s->xt, (*x)[HS_LANES_MAX] = s->x;
  const double hh = 0.5 * h;
  const double(*ka)[HS_LANES_MAX], (*kb)[HS_LANES_MAX], (*kc)[HS_LANES_MAX], (*kd)[HS_LANES_MAX];
  double ga, gb;
  LFN(deriv)(c, (const double(*)[HS_LANES_MAX])x, s->u, k1);
  if (heun) {
    for (int i = 0; i < n; ++i) LFN(st)(xt[i], LFN(ld)(x[i]) + h * LFN(ld)(k1[i]));
    LFN(deriv)(c, (const double(*)[HS_LANES_MAX])xt, s->u, k2);
    for (int i = 0; i < n; ++i) {
      const LVD xi = LFN(ld)(x[i]);
      LFN(st)(s->x_prev[i], xi);
      LFN(st)(x[i], xi + hh * (LFN(ld)(k1[i]) + LFN(ld)(k2[i])));
    }
    ka = (const double(*)[HS_LANES_MAX])k2, kb = kc = kd = (const double(*)[HS_LANES_MAX])k1;
    ga = h, gb = 0.0;
  } else {
    for (int i = 0; i < n; ++i) LFN(st)(xt[i], LFN(ld)(x[i]) + hh * LFN(ld)(k1[i]));
    LFN(deriv)(c, (const double(*)[HS_LANES_MAX])xt, s->u, k2);
    for (int i = 0; i < n; ++i) LFN(st)(xt[i], LFN(ld)(x[i]) + hh * LFN(ld)(k2[i]));
    LFN(deriv)(c, (const double(*)[HS_LANES_MAX])xt, s->u, k3);
    for (int i = 0; i < n; ++i) LFN(st)(xt[i], LFN(ld)(x[i]) + h * LFN(ld)(k3[i]));
    LFN(deriv)(c, (const double(*)[HS_LANES_MAX])xt, s->u, k4);
    const double h6 = h / 6.0;
    for (int i = 0; i < n; ++i) {
      const LVD xi = LFN(ld)(x[i]);
      LFN(st)(s->x_prev[i], xi);
      LFN(st)(x[i], xi + h6 * (LFN(ld)(k1[i]) + 2.0 * (LFN(ld)(k2[i]) + LFN(ld)(k3[i])) +
                               LFN(ld)(k4[i])));
    }
    ka = (const double(*)[HS_LANES_MAX])k4, kb = kc = (const double(*)[HS_LANES_MAX])k3;
    kd = (const double(*)[HS_LANES_MAX])k2;
    ga = h, gb = hh;
  }
  /* hs_state_check: not finite, or outside [lo, hi] (a NaN fails both comparisons) */
  LVL bad = (LVL)LFN(bc)(0.0);
  for (int i = 0; i < n; ++i) {
    const LVD xi = LFN(ld)(x[i]);
    bad |= ~((LVL)(xi >= LFN(ld)(c->lo[i])) & (LVL)(xi <= LFN(ld)(c->hi[i])));
    bad |= (LVL)(LFN(vabs)(xi) == __builtin_inf());
  }
  unsigned mask = 0;
  for (int l = 0; l < LW; ++l) mask |= (bad[l] != 0) ? 1u << l : 0u;
  if (!want_hl) return mask;
  /* the running h*lambda estimate: plant_step's four partial sums, in its order */
  LVD num[4], den[4];
  for (int q = 0; q < 4; ++q) num[q] = den[q] = LFN(bc)(0.0);
  int i = 0;
  for (; i + 4 <= n; i += 4)
    for (int q = 0; q < 4; ++q) {
      const LVD w = LFN(ld)(c->w[i + q]);
      const LVD dk = w * (LFN(ld)(ka[i + q]) - LFN(ld)(kb[i + q]));
      const LVD dg = w * (ga * LFN(ld)(kc[i + q]) - gb * LFN(ld)(kd[i + q]));
      num[q] += dk * dk;
      den[q] += dg * dg;
    }
  for (; i < n; ++i) {
    const LVD w = LFN(ld)(c->w[i]);
    const LVD dk = w * (LFN(ld)(ka[i]) - LFN(ld)(kb[i]));
    const LVD dg = w * (ga * LFN(ld)(kc[i]) - gb * LFN(ld)(kd[i]));
    num[0] += dk * dk;
    den[0] += dg * dg;
  }
  const LVD nu = (num[0] + num[1]) + (num[2] + num[3]);
  const LVD de = (den[0] + den[1]) + (den[2] + den[3]);
  const LVD hl = LFN(sel)((LVL)(de > 0.0), h * LSQRT(nu / de), LFN(bc)(0.0));
  LFN(st)(s->hl, hl);
  return mask;
}

#undef LVD
#undef LVL
#undef LFN
