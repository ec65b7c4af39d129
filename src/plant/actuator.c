/* Double-vane rotary actuator: chamber continuity, leakage, friction, stops. */
#include "hscara/actuator.h"

#include <math.h>
#include <stdio.h>

#include "plant_hot.h"

void hs_actuator_params_default(hs_actuator_params *p) {
  p->displacement = 4.0e-5;
  p->dead_volume = 2.0e-5;
  p->angle_min = -50.0 * HS_DEG;
  p->angle_max = 50.0 * HS_DEG;
  p->leak_area = 0.0;
  /* unsealed vanes (paper 001 sec. IV): laminar gap flow, calibrated to paper 001
   * Fig. 4 and the rig torques (docs/parameters.md); ~40 um equivalent clearance */
  p->leak_laminar = 1.0e-11;
  p->leak_transition_dp = 1.0e5;
  p->viscous = 0.0;
  p->coulomb = 0.0;
  p->stiction = 0.0;
  p->stribeck_speed = 0.1;
  p->friction_reg_speed = 1e-3;
  p->stop_stiffness = 1.0e6;
  p->stop_damping = 2.0e3;
  p->relief_crack_dp = 0.0;
  p->relief_gain = 0.0;
}

double hs_actuator_friction_smooth(const hs_actuator_params *p, double w) {
  return p->viscous * w + p->coulomb * tanh(w / p->friction_reg_speed);
}

int hs_actuator_init(hs_actuator *a, const hs_actuator_params *p, const hs_fluid *f,
                     const char *name, hs_error *err) {
#define REQ(cond, key, val, what)                                                             \
  if (!(cond)) return hs_error_set(err, HS_EINVAL, "%s." key " = %g: " what, name, val)
  REQ(p->displacement > 0.0, "displacement_m3_rad", p->displacement, "must be > 0");
  REQ(p->dead_volume > 0.0, "dead_volume_m3", p->dead_volume, "must be > 0");
  REQ(p->angle_max > p->angle_min, "angle_max_rad", p->angle_max, "must exceed angle_min");
  REQ(p->angle_max - p->angle_min < 2.0 * HS_PI, "angle_max_rad", p->angle_max,
      "usable rotation must be below one turn");
  REQ(p->leak_area >= 0.0, "leak_area_m2", p->leak_area, "must be >= 0");
  REQ(p->leak_laminar >= 0.0, "leak_laminar_m3_s_Pa", p->leak_laminar, "must be >= 0");
  REQ(p->leak_transition_dp > 0.0, "leak_transition_dp_Pa", p->leak_transition_dp, "must be > 0");
  REQ(p->viscous >= 0.0, "viscous_N_m_s_rad", p->viscous, "must be >= 0");
  REQ(p->coulomb >= 0.0, "coulomb_N_m", p->coulomb, "must be >= 0");
  REQ(p->stiction == 0.0 || p->stiction >= p->coulomb, "stiction_N_m", p->stiction,
      "must be 0 or >= coulomb");
  REQ(p->stribeck_speed > 0.0, "stribeck_speed_rad_s", p->stribeck_speed, "must be > 0");
  REQ(p->friction_reg_speed > 0.0, "friction_reg_speed_rad_s", p->friction_reg_speed,
      "must be > 0");
  REQ(p->stop_stiffness >= 0.0, "stop_stiffness_N_m_rad", p->stop_stiffness, "must be >= 0");
  REQ(p->stop_damping >= 0.0, "stop_damping_N_m_s_rad", p->stop_damping, "must be >= 0");
  REQ(p->relief_crack_dp >= 0.0, "relief_crack_dp_Pa", p->relief_crack_dp, "must be >= 0");
  REQ(p->relief_gain >= 0.0, "relief_gain_m3_s_Pa", p->relief_gain, "must be >= 0");
#undef REQ
  a->p = *p;
  a->k_leak = f->p.discharge_coeff * p->leak_area * f->sqrt_2_over_rho;
  a->v_min = 1e-3 * p->dead_volume;
  return HS_OK;
}

void hs_actuator_declare_states(const hs_actuator *a, int part, double p_supply,
                                hs_state_info out[4]) {
  const hs_actuator_params *ap = &a->p;
  char name[HS_STATE_NAME_LEN], mode[HS_STATE_MODE_LEN];
  const double big_turn = 20.0 * HS_PI, p_max = 10.0 * p_supply + 1e6;
  double pen = big_turn;
  if (ap->stop_stiffness > 0.0)
    pen = fmin(big_turn, fmax(0.5, 10.0 * ap->displacement * p_supply / ap->stop_stiffness));
  snprintf(mode, sizeof mode, "joint %d", part + 1);
  snprintf(name, sizeof name, "theta%d", part + 1);
  hs_state_declare(&out[0], name, "rad", ap->angle_min - pen, ap->angle_max + pen, 1.0,
                   HS_MODE_JOINT, part, mode);
  out[0].flags = HS_STATE_MEASURED;
  out[0].probe[0] = ap->angle_max + 0.01;
  out[0].probe[1] = ap->angle_min - 0.01;
  snprintf(name, sizeof name, "omega%d", part + 1);
  hs_state_declare(&out[1], name, "rad/s", -HS_STATE_RATE_MAX, HS_STATE_RATE_MAX, 1.0,
                   HS_MODE_JOINT, part, mode);
  out[1].probe[0] = 0.1;
  out[1].probe[1] = -0.1;
  for (int c = 0; c < 2; ++c) {
    hs_state_info *s = &out[2 + c];
    snprintf(name, sizeof name, "p%c%d", "ab"[c], part + 1);
    snprintf(mode, sizeof mode, "chamber %d%c", part + 1, "AB"[c]);
    hs_state_declare(s, name, "Pa", -HS_STATE_P_NEG_TOL, p_max, p_supply, HS_MODE_CHAMBER, part,
                     mode);
    s->flags = HS_STATE_PRESSURE;
    const double sg = c == 0 ? 1.0 : -1.0; /* A high at the upper probe, B low */
    s->probe[0] = (0.5 + 0.3 * sg) * p_supply;
    s->probe[1] = (0.5 - 0.3 * sg) * p_supply;
  }
}

/* Hot-path functions of hs_plant_deriv are defined inline: see plant.c. */
inline void hs_actuator_eval_all(const hs_actuator *a, const hs_fluid *f, double theta,
                                 double omega, double pa, double pb, double qa, double qb,
                                 hs_actuator_eval *o) {
  hs_actuator_eval_k(a, f, theta, omega, pa, pb, qa, qb, o, 0, 0);
}
