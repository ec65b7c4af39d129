/* hscara plant: the assembled model (2 servo valves, 2 vane actuators, the arm, the
 * column; or 1 valve and 1 actuator on a one-joint arm), its state layout, and the pure derivative f(t, x, u) -> xdot.
 *
 * Model vs data: an hs_model is built once from hs_plant_params, owns
 * every derived constant and the state table, and is never changed by a simulation.
 * State vectors, inputs and outputs are the caller's (see sim.h for the run loop's).
 *
 * State vector (offsets in hs_model; names and units in hs_model.states):
 *   q      phi (compliant only), theta1, theta2          rad
 *   qd     dphi (compliant only), omega1, omega2         rad/s
 *   column internal coordinates, segment model: interior node angles col_phi_1..N-1
 *   (rad) then their rates col_omega_1..N-1 (rad/s); modal model: mode amplitudes
 *   col_eta_1..k (rad) then col_eta_rate_1..k (rad/s); none for a rigid support
 *   pa1, pb1, pa2, pb2  chamber pressures, ABSOLUTE      Pa
 *   valve 1 then valve 2: coil current (A, if a state), spool (-), spool rate (1/s, 2nd
 *   order only)
 *   p_supply (power unit only)                          Pa
 * With one joint (plant.arm.joints = 1: the rig of paper 001, one actuator on its load)
 * theta2, omega2, pa2, pb2 and valve 2's states are absent: joint 2 is held rigid at
 * plant.arm.fixed_theta2_rad and what lies beyond it is part of link 1's load.
 * Inputs u[2]: valve commands, V (voltage-driven coil) or A (current-driven); u[1] is
 * not read with one joint. With a model created with an end-effector force input
 * (hs_ee_load.input), u[4]: then also the force on the end effector (N, fixed frame) in
 * u[2], u[3].
 *
 * Forward pass inside hs_plant_deriv (each stage fills the named fields of hs_plant_out):
 *   valve dynamics (coil, spool) -> land flows -> actuator stage (volumes, leakage,
 *   torques, pressure rates) -> column stage (segment or modal torques) -> chain
 *   dynamics M(q) qdd = tau - h(q, qd), solved in closed form (Cramer's rule with the
 *   adjugate) -> modal accelerations (their share of the top's acceleration). */
#ifndef HSCARA_PLANT_H
#define HSCARA_PLANT_H

#include "hscara/actuator.h"
#include "hscara/arm.h"
#include "hscara/column.h"
#include "hscara/common.h"
#include "hscara/fluid.h"
#include "hscara/supply.h"
#include "hscara/valve.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct hs_plant_params {
  hs_fluid_params fluid;
  hs_valve_params valve[2];
  hs_actuator_params actuator[2];
  hs_column_params column;
  hs_arm_params arm;
  double supply_pressure; /* Pa, GAUGE: what the pump's gauge reads (20.7e6) */
  double tank_pressure;   /* Pa, GAUGE: return line (0) */
  hs_power_unit_params power_unit; /* optional pump, relief, accumulator, line (supply.h) */
} hs_plant_params;

/* The state table (hs_model.states) is made of the components' declarations
 * (hs_state_info, common.h): hs_valve_declare_states, hs_actuator_declare_states,
 * hs_column_declare_states, hs_power_unit_declare_states. */

typedef struct hs_model {
  hs_plant_params params;   /* as given (SI) */
  hs_fluid fluid;
  hs_valve valve[2];
  hs_actuator actuator[2];
  hs_column column;
  hs_arm arm;
  double p_supply;          /* Pa absolute */
  double p_tank;            /* Pa absolute */
  int compliant;            /* 1 unless the support is rigid (phi is a coordinate) */
  int njoints;              /* joints that move: 2, or 1 with joint 2 held rigid at
                               arm.p.fixed_theta2 (hs_arm_params.joints): then joint 2,
                               its actuator and its valve have no states (offsets -1) */
  int nq;                   /* chain coordinates: phi if compliant, then njoints angles */
  double j_locked;          /* kg m^2, with one joint on a rigid support (nq = 1): the
                               chain's constant inertia about joint 1 (M11 at theta2 =
                               arm.p.fixed_theta2); 0 otherwise */
  int nx;                   /* length of the state vector */
  int deriv_form;           /* which specialised form of hs_plant_deriv serves this model
                               (decided at create from the configuration; 0 = the general
                               one): the same arithmetic, without the branches on what
                               cannot change within a run */
  int nu;                   /* inputs: 2 valve commands, or 4 with the end-effector force
                               (N, fixed frame) in u[2], u[3] (hs_ee_load.input) */
  int off_q, off_qd;        /* arm coordinates and rates */
  int off_col_phi, off_col_omega; /* column internal coordinates and rates; -1 if none */
  int n_col_interior;       /* column internal coordinates: N - 1 nodes or k modes, or 0 */
  int off_theta[2], off_omega[2]; /* joint i's angle and speed (in the q, qd blocks) */
  int off_pa[2], off_pb[2];
  int off_valve[2];
  hs_power_unit power_unit; /* supply.h; its node pressure is state off_supply if enabled */
  int off_supply;           /* -1 with the ideal supply */
  hs_ee_load load;          /* process force on the end effector (hs_model_create_loaded;
                               none from hs_model_create) */
  hs_state_info *states;    /* nx entries, allocated with the model: every state's name,
                               unit, range, scale, mode group and probe values, as its
                               component declares it */
} hs_model;

/* Everything a derivative evaluation computes, by stage. Units SI, pressures absolute. */
typedef struct hs_plant_out {
  double command[2];        /* V or A, after saturation (input stage) */
  double current[2];        /* A, coil (valve stage) */
  double spool[2];          /* -, normalised spool position (valve stage) */
  double qa[2], qb[2];      /* m^3/s, valve flows into chambers A, B (flow stage) */
  double q_leak[2];         /* m^3/s, cross-port A -> B incl. relief (actuator stage) */
  double va[2], vb[2];      /* m^3, chamber volumes (actuator stage) */
  double torque_hyd[2];     /* N m, D_M (pa - pb) (actuator stage) */
  double torque_friction[2];/* N m (actuator stage) */
  double torque_stop[2];    /* N m (actuator stage) */
  double torque_joint[2];   /* N m, net on each joint (actuator stage) */
  double column_torque;     /* N m, column springs + dampers on the top (column stage; the
                               modal model's includes its modes' inertial reaction) */
  double qdd[3];            /* rad/s^2: phi (0 if rigid), theta1, theta2 (chain stage) */
} hs_plant_out;

/* Sets every parameter to the built-in default (the papers' robot; docs/parameters.md). */
void hs_plant_params_default(hs_plant_params *p);
/* A parameter set that says "as the plant" in every field: every numeric field NaN (the
 * controller's own model, hs_control_model, starts so; hs_plant_params_overlay reads it). */
void hs_plant_params_unset(hs_plant_params *p);
/* out = base with every numeric field that over gives (not NaN) taken from over; the
 * structure (column model, segments, modes, section, coil mode, spool order, power unit
 * on or off) is always base's. Returns how many fields over gave. out may be base. */
int hs_plant_params_overlay(const hs_plant_params *base, const hs_plant_params *over,
                            hs_plant_params *out);

/* Validates p, derives every constant, builds the state table. *out is NULL on error. */
int hs_model_create(const hs_plant_params *p, hs_model **out, hs_error *err);
/* The same with a process force on the end effector (supply.h): not a plant parameter
 * but the task's, e.g. the deboning cycle's cuts (traj.cycle.cut_force_N), which the loop
 * derives from the trajectory (loop.h). load NULL: none. */
int hs_model_create_loaded(const hs_plant_params *p, const hs_ee_load *load, hs_model **out,
                           hs_error *err);
void hs_model_free(hs_model **m); /* NULL-safe; sets *m = NULL */

/* The payload at the tip (kg, arm.payload_mass_kg) changed in place: the arm's composite
 * bodies (and a one-joint chain's inertia) recomputed, nothing else; between integration
 * steps only (a deboning cycle's payload schedule, traj.cycle.payload_file). */
int hs_model_set_payload(hs_model *m, double mass, hs_error *err);

/* Index of the state called name, or -1. */
int hs_model_state_index(const hs_model *m, const char *name);

/* Adds the external force's generalised forces J_C^T F at time t and coordinates q
 * (phi, theta1, theta2) to tau[3] (tau[0] only on a compliant support). */
void hs_model_load_torques(const hs_model *m, double t, const double q[3], double tau[3]);
/* Supply pressure at the valves' P ports (Pa absolute) in state x: the ideal supply, or the
 * power unit's node less the line's drop. */
double hs_model_supply_pressure(const hs_model *m, const double *x);
/* The same pressure, and in *q_s the valves' supply flow at it (m^3/s): one evaluation of
 * the supply stage for both. */
double hs_model_supply(const hs_model *m, const double *x, double *q_s);

/* A consistent state at rest: joint angles theta (rad), column untwisted, both chambers
 * at the mean of supply and tank pressure, spool centred, no current. */
void hs_model_rest_state(const hs_model *m, const double theta[2], double *x);

/* The pure derivative. No allocation, no I/O, no global state: safe to call at any
 * trial state from any solver. out may be NULL. Returns 0 (this model has no
 * recoverable failures; non-finite states are caught by the run loop). */
int hs_plant_deriv(const hs_model *m, double t, const double *x, const double *u, double *xdot,
                   hs_plant_out *out);
/* The derivative and, in *q_s, the flow the supply delivers at x (m^3/s): what
 * hs_model_supply gives at x, to the bit, from the same evaluation (the run loop's first
 * stage of a step, for the hydraulic monitor of the sample before it). */
int hs_plant_deriv_supply(const hs_model *m, double t, const double *x, const double *u,
                          double *xdot, double *q_s);

/* How valve i's command enters the derivative (a multistep method's history, evaluated
 * under an older held command, is corrected with it: run.c). The valve commands u[0],
 * u[1] reach hs_plant_deriv only through the saturated command c_i = hs_valve_saturate
 * and the valve's own rows. When c_i enters ONE row linearly with a constant gain B,
 *   f(t, x, u') = f(t, x, u) + B (c_i' - c_i) e_row   for every t and x (to round-off),
 * *row gets that state's index and *gain B, and the result is 1: a coil state (voltage
 * coil L di/dt = c - R i: B = 1/L on the coil row; current amplifier tau di/dt = c - i:
 * B = 1/tau), or, without one, the spool's row of a pilot stage that does not saturate
 * (first order: B = 1/(i_rated tau_s); second order: the spool rate's, B = wn^2/i_rated).
 * 0 when it does not enter so (no coil state and spool_rate_limit > 0: the command then
 * passes the pilot flow's saturation) or i is not a valve of the plant. */
int hs_plant_command_gain(const hs_model *m, int i, int *row, double *gain);
/* xdot = f(t, x, u_old) becomes f(t, x, u_new) (to round-off, see hs_plant_command_gain)
 * for the valves whose command enters additively: xdot[row] += B (c_new - c_old). Returns
 * 1 if that made it exact, 0 if some valve's command changed that does not enter so
 * (then xdot is left unchanged and must be evaluated afresh). The end-effector force
 * u[2], u[3] is not corrected: it is the caller's to hold (it enters through the chain's
 * inverse inertia, which depends on x). */
int hs_plant_command_correct(const hs_model *m, const double *u_old, const double *u_new,
                             double *xdot);

/* Convenience views of a state vector. q3/qd3 always have 3 entries (phi = 0 if rigid;
 * theta2 = arm.p.fixed_theta2 and its rate 0 with one joint). */
void hs_model_coords(const hs_model *m, const double *x, double q3[3], double qd3[3]);
/* Chamber A (b = 0) or B (b = 1) pressure of actuator i (Pa absolute) and valve i's spool
 * position (-) in state x; NaN for a joint the plant does not have. */
double hs_model_chamber_pressure(const hs_model *m, const double *x, int i, int b);
double hs_model_spool(const hs_model *m, const double *x, int i);

/* Mechanical energy (J): arm kinetic + column kinetic and elastic. */
double hs_model_mechanical_energy(const hs_model *m, const double *x);

#ifdef __cplusplus
}
#endif
#endif
