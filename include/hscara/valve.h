/* hscara valve: two-stage, four-way flow-control servo valve of the MOOG G761 class.
 *
 * Chain: command (V or A) -> torque-motor coil current -> spool position x in [-1, 1]
 * (normalised to the rated stroke) -> four metering lands -> flows into chambers A, B.
 *
 * Coil, voltage-driven (the papers' form):   L di/dt = u - R i
 * Coil, current-driven (servo amplifier):    tau_amp di/dt = u - i   (tau_amp = 0: i = u)
 * Spool, first order:                        tau_s dx/dt = i/i_rated - x
 * Spool, second order:                       x'' = wn^2 (i/i_rated - x) - 2 zeta wn x'
 *   written as x'' = 2 zeta wn (v_s - x'), v_s = wn (i/i_rated - x) / (2 zeta): the spool
 *   follows the speed v_s the pilot stage asks for. Large steps saturate the pilot's flow:
 *   with a rate limit r, v_s -> v_s / sqrt(1 + (v_s/r)^2) (first order: dx/dt likewise), which
 *   leaves small signals and so the catalogue's frequency response unchanged.
 * Lands (x_u: underlap, 0 = critically lapped; x clipped to [-1, 1]):
 *     P->A opening  max(0, x_u + x)     A->T opening  max(0, x_u - x)
 *     P->B opening  max(0, x_u - x)     B->T opening  max(0, x_u + x)
 *     each land: q = K_land * opening * orifice(dp)      (fluid.h two-regime law)
 * Datasheet parameterisation: rated_flow at rated_dp (the total valve drop, two lands in
 * series: rated_dp/2 per land, 7 MPa -> 3.5 MPa per land for the G761) at full opening:
 *     K_land = rated_flow / sqrt(rated_dp / 2),  Cd k_v x_max = K_land / sqrt(2/rho). */
#ifndef HSCARA_VALVE_H
#define HSCARA_VALVE_H

#include "hscara/common.h"
#include "hscara/fluid.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum hs_coil_mode { HS_COIL_VOLTAGE = 0, HS_COIL_CURRENT = 1 } hs_coil_mode;
typedef enum hs_spool_order { HS_SPOOL_FIRST = 1, HS_SPOOL_SECOND = 2 } hs_spool_order;

typedef struct hs_valve_params {
  double rated_flow;          /* m^3/s at full opening and rated_dp (38 L/min = 6.33e-4) */
  double rated_dp;            /* Pa, total valve drop of rated_flow (7e6 for the G761) */
  double rated_current;       /* A, coil current for full opening (0.040) */
  hs_coil_mode coil_mode;     /* how the command drives the coil */
  double coil_resistance;     /* ohm, coil (both coils as connected) */
  double coil_inductance;     /* H */
  double amp_time_constant;   /* s, current mode only: amplifier lag; 0 = ideal */
  hs_spool_order spool_order; /* 1 or 2 */
  double spool_time_constant; /* s, first-order spool lag */
  double spool_wn;            /* rad/s, second-order natural frequency */
  double spool_zeta;          /* -, second-order damping ratio */
  double spool_rate_limit;    /* 1/s, largest spool speed (strokes per second) the pilot
                                 stage can drive (pilot-flow saturation); 0 = no limit */
  double transition_dp;       /* Pa, laminar-turbulent transition of the land orifices */
  double underlap;            /* -, land underlap as a fraction of rated stroke (>= 0) */
  double command_limit;       /* V or A (per coil_mode): saturation; 0 = rated command */
} hs_valve_params;

/* Derived, immutable. */
typedef struct hs_valve {
  hs_valve_params p;
  double k_land;          /* m^3/(s Pa^0.5), full-opening land coefficient */
  double rated_command;   /* V or A: command that gives rated current at steady state */
  double command_max;     /* V or A: saturation actually applied */
  int has_coil_state;     /* 1 if coil current is a state */
  /* constants of the derivative, derived once at init (the same arithmetic as from p) */
  double orifice_lam;     /* Pa^0.5, sqrt(transition_dp)/4: the laminar branch's factor */
  double spool_wn2;       /* 1/s^2, spool_wn^2 */
  double spool_2zw;       /* 1/s, 2 spool_zeta spool_wn */
  int nstate;             /* coil? + spool + spool rate? */
  int off_coil, off_spool, off_spool_rate; /* offsets within the valve's states, -1 absent */
#ifdef HS_TEST_EXTRA_VALVE_STATE
  int off_lvdt;           /* test builds only (tests/CMakeLists: test_state_extra): the
                             filtered output of a spool-position transducer, an extra state
                             every consumer must see from its declaration alone */
#endif
} hs_valve;

void hs_valve_params_default(hs_valve_params *p);
/* name prefixes error messages ("valve1"). */
int hs_valve_init(hs_valve *v, const hs_valve_params *p, const char *name, hs_error *err);

/* Second-order spool (wn, zeta) from the datasheet's frequency response: -90 deg phase at
 * f90 (Hz) fixes wn = 2 pi f90; the -3 dB point at f3 (Hz) then fixes zeta. Returns
 * HS_EINVAL if no second-order system has these two points: (1 - r^2)^2 + 4 zeta^2 r^2 = 2
 * with r = f3/f90 needs |1 - r^2| < sqrt(2), i.e. f3 < f90 sqrt(1 + sqrt(2)) ~ 1.554 f90. */
int hs_valve_fit_second_order(double f3db, double f90, double *wn, double *zeta);
/* First-order spool time constant from the -3 dB frequency (Hz): tau = 1/(2 pi f3). */
double hs_valve_fit_first_order(double f3db);

/* The valve's states as it declares them (common.h), nstate entries of out in the order
 * of its state vector: coil current (A, if a state), spool position (-), spool rate (1/s,
 * second order); names and mode groups numbered part + 1 ("spool1", "valve 1 spool").
 * Ranges: ten times the largest current and spool target a saturated command can ask for
 * (no transient of these linear lags overshoots by more than a small factor). Returns
 * nstate. */
int hs_valve_declare_states(const hs_valve *v, int part, hs_state_info *out);

/* Saturates a command to +-command_max. */
double hs_valve_saturate(const hs_valve *v, double u);

/* Coil current (A) from the valve's states and the (saturated) command. */
double hs_valve_current(const hs_valve *v, const double *xv, double u);

/* Valve state derivatives. xv, dxv: the valve's nstate entries; u: saturated command. */
void hs_valve_deriv(const hs_valve *v, const double *xv, double u, double *dxv);

/* Flows through the metering lands into chamber A and into chamber B (m^3/s; negative =
 * out of the chamber). spool: normalised position; pressures absolute (Pa). */
void hs_valve_flows(const hs_valve *v, double spool, double ps, double pt,
                    double pa, double pb, double *qa, double *qb);

/* Flow drawn from the supply port P (m^3/s): the P->A and P->B lands together, so it
 * includes the underlap's null leakage and, through the chambers, the actuator's
 * cross-port leakage. Negative only if a chamber is above supply pressure (backflow). */
double hs_valve_supply_flow(const hs_valve *v, double spool, double ps, double pa, double pb);

/* The valve's lag from command to spool as one time constant (s): the coil's L/R (or the
 * current amplifier's time constant) plus the spool's first-order time constant or, for
 * the second-order spool, 2 zeta / w_n (the first moment of its step response). What the
 * linear models and the feed-forward's lead use (analysis.h, motion.h). */
double hs_valve_lag_time(const hs_valve *v);

#ifdef __cplusplus
}
#endif
#endif
