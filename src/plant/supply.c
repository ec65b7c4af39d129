/* The hydraulic power unit (pump, relief, accumulator, supply line) and the external force on
 * the end effector. See supply.h. */
#include "hscara/supply.h"

#include <math.h>
#include <string.h>

void hs_power_unit_params_default(hs_power_unit_params *p) {
  memset(p, 0, sizeof *p);
  p->enabled = 0;
  p->pump_flow = 40.0 / 60000.0;  /* 40 L/min: about the two valves' rated flow together */
  p->relief = 0.0;                /* = supply_pressure */
  p->relief_override = 1.0e6;     /* full pump flow 1 MPa above the setting */
  p->accumulator_volume = 1.0e-3; /* 1 L bladder accumulator */
  p->precharge = 14.0e6;          /* gauge: ~0.7 x the working pressure, a common rule */
  p->gas_index = 1.4;             /* nitrogen, compressed within a cycle: near adiabatic */
  p->hose_volume = 0.5e-3;        /* 0.5 L of oil in hoses and manifold */
  p->line_resistance = 1.5e9;     /* Pa s/m^3: 1 MPa at 40 L/min */
}

int hs_power_unit_declare_states(const hs_power_unit *u, double p_supply_abs,
                                 hs_state_info *out) {
  if (!u->p.enabled) return 0;
  hs_state_declare(out, "p_supply", "Pa", -HS_STATE_P_NEG_TOL, 10.0 * p_supply_abs + 1e6,
                   p_supply_abs, HS_MODE_SUPPLY, -1, "power unit supply node");
  out->flags = HS_STATE_PRESSURE;
  return 1;
}

int hs_power_unit_init(hs_power_unit *u, const hs_power_unit_params *p, double p_supply_abs,
                       hs_error *err) {
  memset(u, 0, sizeof *u);
  u->p = *p;
  if (!p->enabled) return HS_OK;
#define REQ(cond, key, val, what)                                                             \
  if (!(cond)) return hs_error_set(err, HS_EINVAL, "power_unit." key " = %g: " what, (double)(val))
  REQ(isfinite(p->pump_flow) && p->pump_flow > 0.0, "pump_flow_m3_s", p->pump_flow, "must be > 0");
  REQ(isfinite(p->relief) && p->relief >= 0.0, "relief_Pa", p->relief,
      "must be >= 0 (gauge; 0 = supply_pressure_Pa)");
  REQ(isfinite(p->relief_override) && p->relief_override > 0.0, "relief_override_Pa",
      p->relief_override, "must be > 0");
  REQ(isfinite(p->accumulator_volume) && p->accumulator_volume >= 0.0, "accumulator_volume_m3",
      p->accumulator_volume, "must be >= 0 (0 = none)");
  REQ(isfinite(p->precharge) && p->precharge > 0.0, "precharge_Pa", p->precharge,
      "must be > 0 (gauge)");
  REQ(isfinite(p->gas_index) && p->gas_index >= 1.0 && p->gas_index <= 1.67, "gas_index",
      p->gas_index, "must be in [1, 1.67]");
  REQ(isfinite(p->hose_volume) && p->hose_volume > 0.0, "hose_volume_m3", p->hose_volume,
      "must be > 0");
  REQ(isfinite(p->line_resistance) && p->line_resistance >= 0.0, "line_resistance_Pa_s_m3",
      p->line_resistance, "must be >= 0");
#undef REQ
  u->p_crack = p->relief > 0.0 ? p->relief + HS_P_ATM : p_supply_abs;
  u->p0 = p->precharge + HS_P_ATM;
  if (!(u->p0 < u->p_crack))
    return hs_error_set(err, HS_EINVAL, "power_unit.precharge_Pa = %g: must be below the relief "
                        "setting (%g Pa gauge), or the accumulator never takes oil", p->precharge,
                        u->p_crack - HS_P_ATM);
  return HS_OK;
}

double hs_power_unit_capacitance(const hs_power_unit *u, const hs_fluid *f, double p) {
  double c = u->p.hose_volume / hs_fluid_bulk_modulus(f, p);
  if (u->p.accumulator_volume > 0.0 && p > u->p0) {
    const double n = u->p.gas_index;
    const double vg = u->p.accumulator_volume * pow(u->p0 / p, 1.0 / n);
    c += vg / (n * p);
  }
  return c;
}

double hs_power_unit_deriv(const hs_power_unit *u, const hs_fluid *f, double p_n, double q_s) {
  double q_relief = 0.0;
  if (p_n > u->p_crack) q_relief = u->p.pump_flow * (p_n - u->p_crack) / u->p.relief_override;
  return (u->p.pump_flow - q_relief - q_s) / hs_power_unit_capacitance(u, f, p_n);
}

double hs_power_unit_port(const hs_power_unit *u, double p_n, double q_s) {
  return p_n - u->p.line_resistance * q_s;
}

static double smoothstep(double u) {
  if (u <= 0.0) return 0.0;
  if (u >= 1.0) return 1.0;
  return u * u * (3.0 - 2.0 * u);
}

double hs_ee_load_factor(const hs_ee_load *l, double t) {
  if (l->count <= 0 || (l->force[0] == 0.0 && l->force[1] == 0.0)) return 0.0;
  double k = 0.0;
  if (l->count > 1 && l->period > 0.0) {
    k = floor((t - l->t_on) / l->period);
    if (k < 0.0) k = 0.0;
    if (k > l->count - 1) k = l->count - 1;
  }
  const double a = l->t_on + k * l->period, b = l->t_off + k * l->period;
  if (t <= a || t >= b) return 0.0;
  const double r = l->ramp > 0.0 ? l->ramp : 1e-12;
  return smoothstep((t - a) / r) * smoothstep((b - t) / r);
}
