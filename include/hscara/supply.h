/* hscara supply: the hydraulic power unit as an optional plant component, and an external
 * force on the end effector (the knife's cutting force).
 *
 * Power unit (plant.power_unit.*; off by default: the supply is an ideal pressure source):
 * a fixed-displacement pump of flow Q_p into a supply node that holds the accumulator and
 * the hoses, a relief valve that returns what the node does not take, a supply line with a
 * linear loss to the valves' P ports. One state, the node's absolute pressure p_n:
 *   C(p_n) dp_n/dt = Q_p - Q_relief(p_n) - Q_s
 *   Q_relief = Q_p (p_n - p_crack) / dp_override   for p_n > p_crack (a relief that passes the
 *              whole pump flow dp_override above its setting), 0 below
 *   C(p)     = V_hose / beta_e(p) + V_gas(p) / (n p)   (accumulator, gas pre-charged to p_0 at
 *              volume V_0: V_gas = V_0 (p_0 / p)^(1/n) while p > p_0, no oil in it below;
 *              Merritt, Hydraulic Control Systems, 1967, sec. 9.4 on accumulators)
 *   p_s      = p_n - R_line Q_s    at the valves' P ports
 * Q_s is the two valves' supply flow (hs_valve_supply_flow). The line's drop uses Q_s at the
 * node pressure: with R_line Q_s a few per cent of p_n the difference is second order, and
 * the derivative stays explicit (no algebraic loop through the valves).
 *
 * External force on the end effector (set by the experiment from traj.cycle.cut_force_N):
 * a constant force F (fixed frame) acting in windows [t_on + k P, t_off + k P], k = 0..count-1,
 * switched on and off by a smoothstep over `ramp` seconds; it enters the chain as the
 * generalised forces J_C^T F, J_C the Jacobian of the end effector in the fixed frame with
 * respect to (phi, theta1, theta2). */
#ifndef HSCARA_SUPPLY_H
#define HSCARA_SUPPLY_H

#include "hscara/common.h"
#include "hscara/fluid.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct hs_power_unit_params {
  int enabled;              /* 0: ideal supply at supply_pressure (default) */
  double pump_flow;         /* m^3/s, fixed-displacement pump delivery */
  double relief;            /* Pa GAUGE, relief setting; 0 = the plant's supply_pressure */
  double relief_override;   /* Pa, pressure rise above the setting that passes the pump flow */
  double accumulator_volume;/* m^3, gas volume at pre-charge V_0; 0 = no accumulator */
  double precharge;         /* Pa GAUGE, gas pre-charge p_0 */
  double gas_index;         /* -, polytropic index n of the gas (1 isothermal ... 1.4) */
  double hose_volume;       /* m^3, oil between pump, accumulator and valves */
  double line_resistance;   /* Pa s/m^3, supply line loss R_line; 0 = none */
} hs_power_unit_params;

typedef struct hs_power_unit {
  hs_power_unit_params p;
  double p_crack;           /* Pa absolute */
  double p0;                /* Pa absolute, pre-charge */
} hs_power_unit;

void hs_power_unit_params_default(hs_power_unit_params *p);
/* p_supply_abs: the plant's nominal supply (absolute), the relief's default setting. */
int hs_power_unit_init(hs_power_unit *u, const hs_power_unit_params *p, double p_supply_abs,
                       hs_error *err);
/* The power unit's states as it declares them (common.h): the supply node's pressure
 * p_supply (Pa absolute, from -HS_STATE_P_NEG_TOL to ten times the plant's supply
 * p_supply_abs plus 1 MPa) when enabled. Returns the number written: 1, or 0 with the
 * ideal supply. */
int hs_power_unit_declare_states(const hs_power_unit *u, double p_supply_abs,
                                 hs_state_info *out);
/* Capacitance (m^3/Pa) of the supply node at absolute pressure p. */
double hs_power_unit_capacitance(const hs_power_unit *u, const hs_fluid *f, double p);
/* dp_n/dt (Pa/s) for node pressure p_n (absolute) and supply flow q_s (m^3/s). */
double hs_power_unit_deriv(const hs_power_unit *u, const hs_fluid *f, double p_n, double q_s);
/* Pressure at the valves' P ports (Pa absolute). */
double hs_power_unit_port(const hs_power_unit *u, double p_n, double q_s);

typedef struct hs_ee_load {
  double force[2];          /* N, fixed frame; 0 = no load */
  double t_on, t_off;       /* s, the first window */
  double period;            /* s, > 0 when count > 1 */
  int count;                /* windows */
  double ramp;              /* s, smoothstep at both ends of a window */
  int input;                /* 1: a further force on the end effector comes from the
                               plant's inputs u[2], u[3] (N, fixed frame; hs_model.nu = 4),
                               e.g. an FMU's f_ext_x, f_ext_y; 0: none (nu = 2) */
} hs_ee_load;

/* The load's scale factor in [0, 1] at time t. */
double hs_ee_load_factor(const hs_ee_load *l, double t);

#ifdef __cplusplus
}
#endif
#endif
