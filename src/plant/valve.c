/* Servo valve: coil, spool and metering lands. See valve.h for the equations. */
#include "hscara/valve.h"

#include "plant_hot.h"

#include <math.h>
#include <stdio.h>

void hs_valve_params_default(hs_valve_params *p) {
  /* MOOG G761 class (catalogue figures; see docs/parameters.md) */
  p->rated_flow = 19.0 / 60000.0; /* 19 L/min catalogue size: see docs/parameters.md */
  p->rated_dp = 7.0e6;
  p->rated_current = 0.040;
  p->coil_mode = HS_COIL_VOLTAGE;
  p->coil_resistance = 80.0;
  p->coil_inductance = 0.22; /* L/R = 2.75 ms */
  p->amp_time_constant = 0.0;
  p->spool_order = HS_SPOOL_SECOND;
  p->spool_time_constant = 1.0 / (2.0 * HS_PI * 120.0);
  double wn = 2.0 * HS_PI * 200.0, zeta = 1.05;
  hs_valve_fit_second_order(120.0, 200.0, &wn, &zeta);
  p->spool_wn = wn;
  p->spool_zeta = zeta;
  /* none: the catalogue response at 40 % amplitude (-3 dB at 120 Hz) already needs
   * spool speeds above 300 1/s, and its 4 ms 0-100 % step is the linear lag itself */
  p->spool_rate_limit = 0.0;
  p->transition_dp = 1.0e5;
  p->underlap = 0.0;
  p->command_limit = 0.0;
}

int hs_valve_fit_second_order(double f3db, double f90, double *wn, double *zeta) {
  if (!(f3db > 0.0 && f90 > 0.0)) return HS_EINVAL;
  double r = f3db / f90, a = 1.0 - r * r;
  double num = 2.0 - a * a; /* |H(j r)|^2 = 1/2  <=>  a^2 + 4 zeta^2 r^2 = 2 */
  if (!(num > 0.0)) return HS_EINVAL;
  *wn = 2.0 * HS_PI * f90;
  *zeta = sqrt(num / (4.0 * r * r));
  return HS_OK;
}

double hs_valve_fit_first_order(double f3db) { return 1.0 / (2.0 * HS_PI * f3db); }

int hs_valve_init(hs_valve *v, const hs_valve_params *p, const char *name, hs_error *err) {
  if (!(p->rated_flow > 0.0))
    return hs_error_set(err, HS_EINVAL, "%s.rated_flow_m3_s = %g: must be > 0", name, p->rated_flow);
  if (!(p->rated_dp > 0.0))
    return hs_error_set(err, HS_EINVAL, "%s.rated_dp_Pa = %g: must be > 0", name, p->rated_dp);
  if (!(p->rated_current > 0.0))
    return hs_error_set(err, HS_EINVAL, "%s.rated_current_A = %g: must be > 0", name,
                        p->rated_current);
  if (p->coil_mode != HS_COIL_VOLTAGE && p->coil_mode != HS_COIL_CURRENT)
    return hs_error_set(err, HS_EINVAL, "%s.coil_mode = %d: must be voltage or current", name,
                        (int)p->coil_mode);
  if (p->coil_mode == HS_COIL_VOLTAGE && !(p->coil_resistance > 0.0 && p->coil_inductance > 0.0))
    return hs_error_set(err, HS_EINVAL,
                        "%s.coil_resistance_ohm = %g, coil_inductance_H = %g: both "
                        "must be > 0 for a voltage-driven coil", name,
                        p->coil_resistance, p->coil_inductance);
  if (!(p->amp_time_constant >= 0.0))
    return hs_error_set(err, HS_EINVAL, "%s.amp_time_constant_s = %g: must be >= 0", name,
                        p->amp_time_constant);
  if (p->spool_order == HS_SPOOL_FIRST) {
    if (!(p->spool_time_constant > 0.0))
      return hs_error_set(err, HS_EINVAL, "%s.spool_time_constant_s = %g: must be > 0", name,
                          p->spool_time_constant);
  } else if (p->spool_order == HS_SPOOL_SECOND) {
    if (!(p->spool_wn > 0.0))
      return hs_error_set(err, HS_EINVAL, "%s.spool_wn_rad_s = %g: must be > 0", name, p->spool_wn);
    if (!(p->spool_rate_limit >= 0.0))
      return hs_error_set(err, HS_EINVAL, "%s.spool_rate_limit_1_s = %g: must be >= 0 (0 = none)",
                          name, p->spool_rate_limit);
    if (!(p->spool_zeta > 0.0))
      return hs_error_set(err, HS_EINVAL, "%s.spool_zeta = %g: must be > 0", name, p->spool_zeta);
  } else {
    return hs_error_set(err, HS_EINVAL, "%s.spool_order = %d: must be 1 or 2", name,
                        (int)p->spool_order);
  }
  if (!(p->transition_dp > 0.0 && p->transition_dp < 0.5 * p->rated_dp))
    return hs_error_set(err, HS_EINVAL,
                        "%s.transition_dp_Pa = %g: must be > 0 and below the per-land rated "
                        "drop %g Pa", name,
                        p->transition_dp, 0.5 * p->rated_dp);
  if (!(p->underlap >= 0.0 && p->underlap < 0.2))
    return hs_error_set(err, HS_EINVAL, "%s.underlap = %g: must be in [0, 0.2) of stroke", name,
                        p->underlap);
  if (!(p->command_limit >= 0.0))
    return hs_error_set(err, HS_EINVAL, "%s.command_limit = %g: must be >= 0 (0 = rated)", name,
                        p->command_limit);
  v->p = *p;
  v->k_land = p->rated_flow / sqrt(0.5 * p->rated_dp);
  v->rated_command =
      p->coil_mode == HS_COIL_VOLTAGE ? p->rated_current * p->coil_resistance : p->rated_current;
  v->command_max = p->command_limit > 0.0 ? p->command_limit : v->rated_command;
  v->has_coil_state = p->coil_mode == HS_COIL_VOLTAGE || p->amp_time_constant > 0.0;
  v->orifice_lam = sqrt(p->transition_dp) * 0.25;
  v->spool_wn2 = p->spool_wn * p->spool_wn;
  v->spool_2zw = 2.0 * p->spool_zeta * p->spool_wn;
  int n = 0;
  v->off_coil = v->has_coil_state ? n++ : -1;
  v->off_spool = n++;
  v->off_spool_rate = p->spool_order == HS_SPOOL_SECOND ? n++ : -1;
#ifdef HS_TEST_EXTRA_VALVE_STATE
  v->off_lvdt = n++;
#endif
  v->nstate = n;
  return HS_OK;
}

int hs_valve_declare_states(const hs_valve *v, int part, hs_state_info *out) {
  const hs_valve_params *p = &v->p;
  char name[HS_STATE_NAME_LEN], mode[HS_STATE_MODE_LEN];
  /* the largest coil current and spool target a saturated command can ask for */
  const double i_max =
      p->coil_mode == HS_COIL_VOLTAGE ? v->command_max / p->coil_resistance : v->command_max;
  const double x_max = 10.0 * fmax(1.0, i_max / p->rated_current);
  if (v->off_coil >= 0) {
    hs_state_info *s = &out[v->off_coil];
    snprintf(name, sizeof name, "coil%d", part + 1);
    snprintf(mode, sizeof mode, "valve %d coil", part + 1);
    hs_state_declare(s, name, "A", -10.0 * i_max, 10.0 * i_max, p->rated_current,
                     HS_MODE_COIL, part, mode);
    s->flags = HS_STATE_COMMANDED;
  }
  snprintf(mode, sizeof mode, "valve %d spool", part + 1);
  hs_state_info *s = &out[v->off_spool];
  snprintf(name, sizeof name, "spool%d", part + 1);
  hs_state_declare(s, name, "-", -x_max, x_max, 1.0, HS_MODE_SPOOL, part, mode);
  s->flags = HS_STATE_COMMANDED;
  /* the lands open either way at the probes; the start's check has them wide open */
  s->probe[0] = 0.6;
  s->probe[1] = -0.6;
  s->extreme[0] = 1.0;
  s->extreme[1] = -1.0;
  if (v->off_spool_rate >= 0) {
    s = &out[v->off_spool_rate];
    snprintf(name, sizeof name, "spool_rate%d", part + 1);
    hs_state_declare(s, name, "1/s", -x_max * p->spool_wn, x_max * p->spool_wn, p->spool_wn,
                     HS_MODE_SPOOL, part, mode);
    s->flags = HS_STATE_COMMANDED;
  }
#ifdef HS_TEST_EXTRA_VALVE_STATE
  s = &out[v->off_lvdt];
  snprintf(name, sizeof name, "lvdt%d", part + 1);
  snprintf(mode, sizeof mode, "valve %d LVDT filter", part + 1);
  hs_state_declare(s, name, "V", -1.5 * HS_TEST_LVDT_GAIN * x_max,
                   1.5 * HS_TEST_LVDT_GAIN * x_max, HS_TEST_LVDT_GAIN, HS_MODE_SPOOL, part,
                   mode);
#endif
  return v->nstate;
}

/* Hot-path functions of hs_plant_deriv are defined inline: see plant.c. */
inline double hs_valve_saturate(const hs_valve *v, double u) {
  if (u > v->command_max) return v->command_max;
  if (u < -v->command_max) return -v->command_max;
  return u;
}

inline double hs_valve_current(const hs_valve *v, const double *xv, double u) {
  return hs_valve_current_k(v, xv, u, 0);
}

inline void hs_valve_deriv(const hs_valve *v, const double *xv, double u, double *dxv) {
  hs_valve_deriv_k(v, xv, u, dxv, 0);
}

inline void hs_valve_flows(const hs_valve *v, double spool, double ps, double pt,
                           double pa, double pb, double *qa, double *qb) {
  double qp;
  hs_valve_flows_k(v, spool, ps, pt, pa, pb, qa, qb, &qp, 0);
}

double hs_valve_supply_flow(const hs_valve *v, double spool, double ps, double pa, double pb) {
  double x = spool > 1.0 ? 1.0 : (spool < -1.0 ? -1.0 : spool);
  double xu = v->p.underlap, k = v->k_land;
  double open_pos = xu + x, open_neg = xu - x, q = 0.0;
  if (open_pos > 0.0) q += k * open_pos * hs_land_flow(v, ps - pa); /* P -> A */
  if (open_neg > 0.0) q += k * open_neg * hs_land_flow(v, ps - pb); /* P -> B */
  return q;
}

double hs_valve_lag_time(const hs_valve *v) {
  const hs_valve_params *vp = &v->p;
  return (vp->coil_mode == HS_COIL_VOLTAGE ? vp->coil_inductance / vp->coil_resistance
                                           : vp->amp_time_constant) +
         (vp->spool_order == HS_SPOOL_FIRST ? vp->spool_time_constant
                                            : 2.0 * vp->spool_zeta / vp->spool_wn);
}
