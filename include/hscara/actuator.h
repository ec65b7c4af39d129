/* hscara actuator: double-vane rotary hydraulic actuator (paper 001 sec. II-B, IV).
 *
 * Chambers A and B (two vanes in parallel, lumped), joint angle theta (rad), speed w:
 *   Va = V0 + D_M (theta - theta_min),   Vb = V0 + D_M (theta_max - theta)
 *   dPa/dt = beta_e(Pa)/Va (Qa - D_M w - Q_L - Q_r)
 *   dPb/dt = beta_e(Pb)/Vb (Qb + D_M w + Q_L + Q_r)
 *   Q_L = K_L orifice(Pa - Pb) + C_L (Pa - Pb)      cross-port leakage, A -> B
 *   Q_r = G_r (|Pa - Pb| - p_crack)+ sign(Pa - Pb)   optional cross-port relief valves
 *   T_hyd = D_M (Pa - Pb)
 *   T_f   = sigma w + [Tc + (Ts - Tc) exp(-(w/w_s)^2)] tanh(w / w_reg)
 *   T_stop: k (theta - theta_max) + c w beyond a stop, never pulling (one-sided)
 *   torque on the joint: T_hyd - T_f + T_stop
 * theta_min and theta_max are the joint angles where the vanes meet the external stops
 * (paper 001 sec. IV: "fitted with external stops"). */
#ifndef HSCARA_ACTUATOR_H
#define HSCARA_ACTUATOR_H

#include "hscara/common.h"
#include "hscara/fluid.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct hs_actuator_params {
  double displacement;      /* m^3/rad, D_M (4.0e-5 in the papers) */
  double dead_volume;       /* m^3, V0 per chamber: manifold, passages, valve ports */
  double angle_min;         /* rad, joint angle at the lower stop */
  double angle_max;         /* rad, joint angle at the upper stop */
  double leak_area;         /* m^2, A_L of the turbulent cross-port leak (paper 001 eq. 12) */
  double leak_laminar;      /* m^3/(s Pa), C_L of a laminar cross-port leak */
  double leak_transition_dp;/* Pa, laminar-turbulent transition of the leak orifice */
  double viscous;           /* N m s/rad, sigma */
  double coulomb;           /* N m, Tc */
  double stiction;          /* N m, Ts >= Tc (breakaway) */
  double stribeck_speed;    /* rad/s, w_s */
  double friction_reg_speed;/* rad/s, w_reg of the tanh regularisation of sign(w) */
  double stop_stiffness;    /* N m/rad, k of the external stops */
  double stop_damping;      /* N m s/rad, c of the external stops */
  double relief_crack_dp;   /* Pa, cross-port relief cracking pressure difference; 0 = none */
  double relief_gain;       /* m^3/(s Pa), relief flow per Pa above cracking */
} hs_actuator_params;

typedef struct hs_actuator {
  hs_actuator_params p;
  double k_leak;            /* m^3/(s Pa^0.5), Cd A_L sqrt(2/rho) */
  double v_min;             /* m^3, floor on a chamber volume in trial states */
} hs_actuator;

/* Everything the actuator stage computes (units as in the header comment). */
typedef struct hs_actuator_eval {
  double va, vb;            /* m^3 */
  double q_leak, q_relief;  /* m^3/s, A -> B */
  double torque_hyd;        /* N m, D_M (Pa - Pb) */
  double torque_friction;   /* N m, opposing motion */
  double torque_stop;       /* N m, from the stops */
  double torque_net;        /* N m, on the joint */
  double dpa, dpb;          /* Pa/s */
} hs_actuator_eval;

void hs_actuator_params_default(hs_actuator_params *p);
/* The smooth part of T_f a controller's model compensates, N m: sigma w + Tc tanh(w /
 * w_reg) (no stiction hump), at the rate w (rad/s). */
double hs_actuator_friction_smooth(const hs_actuator_params *p, double w);
int hs_actuator_init(hs_actuator *a, const hs_actuator_params *p, const hs_fluid *f,
                     const char *name, hs_error *err);

/* The actuator's states as it declares them (common.h), numbered part + 1: out[0], out[1]
 * its shaft, which is joint part + 1 of the arm (theta, rad; omega, rad/s: the chain's
 * coordinates, placed in the arm's blocks of the state vector), out[2], out[3] its chambers
 * (pa, pb: Pa absolute). p_supply: the plant's supply pressure (Pa absolute). Ranges: the
 * shaft within its stops, given way by T/k under ten times the largest hydraulic torque
 * (supply across the vanes) or half a radian, whichever is more (20 pi without a stop
 * spring); speeds within HS_STATE_RATE_MAX; chambers from -HS_STATE_P_NEG_TOL to ten
 * times supply plus 1 MPa. The Jacobian's branch probes put the shaft 0.01 rad beyond a
 * stop, turning at 0.1 rad/s towards it, with the chambers 0.3 supply apart. */
void hs_actuator_declare_states(const hs_actuator *a, int part, double p_supply,
                                hs_state_info out[4]);

/* One pass of the actuator stage: volumes, leakage, torques, pressure rates. qa, qb:
 * valve flows into the chambers (m^3/s); pa, pb absolute (Pa). */
void hs_actuator_eval_all(const hs_actuator *a, const hs_fluid *f, double theta, double omega,
                          double pa, double pb, double qa, double qb, hs_actuator_eval *out);

#ifdef __cplusplus
}
#endif
#endif
