/* hscara: shared definitions (status codes, error record, physical constants).
 *
 * Errors come in two tiers:
 *   - misuse and bad input: a function returns a negative HS_E* code and fills an
 *     hs_error with a message that names the place and the value;
 *   - numerical trouble inside a simulation (NaN, runaway state): the run loop stops at
 *     once and reports time, state name and last good value (HS_EDIVERGED).
 * A derivative callback returns 0 on success, > 0 for a recoverable failure (an adaptive
 * solver may retry with a smaller step) and < 0 for a fatal one, as SUNDIALS expects. */
#ifndef HSCARA_COMMON_H
#define HSCARA_COMMON_H

/* No floating-point contraction (a*b+c fused into one rounding) in any hscara source:
 * results must not depend on the compiler or its flags. Clang honours the standard
 * pragma (every hscara file includes this header; without it Clang contracts wherever
 * the target has FMA). GCC ignores the pragma: the build passes -ffp-contract=off to
 * every compile and link step, and where the flags enable FMA (-march=native, -mfma)
 * it also turns GCC's SLP vectoriser off, which fuses add/sub pairs into vfmaddsub
 * despite the option (CMakeLists.txt, docs/model.md). FMA instructions stay available
 * to code that asks for them (no -mno-fma). On baseline x86-64 neither compiler has an
 * FMA instruction to contract into, so scripts/compare_builds.sh's gcc/clang record
 * comparison holds there with or without the option; the option is what keeps builds
 * for FMA targets (-march=native, aarch64) the same. */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

enum hs_status {
  HS_OK = 0,
  HS_EINVAL = -1,       /* a parameter or argument out of range */
  HS_ENOMEM = -2,       /* allocation failed at creation */
  HS_EUNREACHABLE = -3, /* a Cartesian point outside the workspace */
  HS_EDIVERGED = -4,    /* the simulation produced NaN/Inf or left its physical bounds */
  HS_EIO = -5,          /* file could not be read or written */
  HS_EPARSE = -6,       /* malformed input file */
  HS_ESOLVER = -7       /* the ODE solver failed */
};

#define HS_ERRMSG_LEN 512

typedef struct hs_error {
  int code;                    /* one of enum hs_status */
  char msg[HS_ERRMSG_LEN];     /* human-readable: what, where, which value, which unit */
} hs_error;

/* Sets err (if not NULL) and returns code. printf-style message. */
int hs_error_set(hs_error *err, int code, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
const char *hs_status_name(int code);

/* Standard atmosphere, Pa. Pressures inside hscara are absolute; parameters that a
 * person reads off a gauge (supply, tank) are given as gauge pressure and converted. */
#define HS_P_ATM 101325.0
#define HS_PI 3.14159265358979323846
#define HS_DEG (HS_PI / 180.0)

/* ---- a state as the component that owns it declares it ----
 *
 * Every component of the plant (valve, actuator, column, power unit) declares its states
 * once, beside its derivative, with everything a consumer needs to know about them: the
 * model's state table (plant.h, hs_model.states) is assembled from these declarations,
 * and the run loop's bounds, the solvers' scales, the step check's mode groups (sim.h)
 * and the Jacobian's sparsity probes read the table instead of re-deriving per state. */

/* Mode groups of the step check (sim.h, modes.c): a state's own group is one of these.
 * The groups a part's states form together (its chamber pair across the leakage, the
 * joint on its oil spring) are formed by the step check from the states' parts. */
enum hs_mode_kind {
  HS_MODE_COIL,    /* a valve's torque-motor coil (or amplifier lag) */
  HS_MODE_SPOOL,   /* a valve's spool stage: position, rate (one group per mode name) */
  HS_MODE_CHAMBER, /* one chamber's pressure (the oil spring of one volume) */
  HS_MODE_LEAK,    /* a part's chambers together, across the actuator's leakage */
  HS_MODE_JOINT,   /* a joint: its angle and speed (with its chambers: the oil spring) */
  HS_MODE_SUPPLY,  /* the power unit's supply node */
  HS_MODE_COLUMN,  /* the column's torsion modes (checked by a closed form, not blocks) */
  HS_MODE_NKINDS
};

/* flags of a declared state */
#define HS_STATE_COMMANDED 1u /* within the valve command's reach: its row keeps the
                                 continuous controller's couplings in the Jacobian */
#define HS_STATE_MEASURED 2u  /* a sensor reads it (joint angles, the twist): its column
                                 keeps those couplings */
#define HS_STATE_PRESSURE 4u  /* an absolute pressure: below 0 the oil cannot hold tension */

#define HS_STATE_NAME_LEN 24
#define HS_STATE_MODE_LEN 32
typedef struct hs_state_info {
  char name[HS_STATE_NAME_LEN]; /* e.g. "pa1", "col_phi_17" */
  const char *unit;             /* "rad", "rad/s", "Pa", "A", "-", "1/s" */
  double lo, hi;                /* physical range (unit): the run stops if the state leaves
                                   it (an integration error, never physics) */
  double scale;                 /* nominal magnitude (unit): tolerances, difference steps,
                                   weighted norms */
  int mode;                     /* enum hs_mode_kind: the step check's group it is in */
  int part;                     /* the joint (valve, actuator) 0, 1 it belongs to, -1 for
                                   the plant's shared parts (column, supply) */
  char mode_name[HS_STATE_MODE_LEN]; /* its group's name in messages ("valve 1 spool");
                                   states of one part, kind and name form one group */
  unsigned flags;               /* HS_STATE_* */
  double probe[2];              /* the values at the Jacobian's two branch probes (upper
                                   side: stops passed at the top, lands open one way;
                                   lower side), NaN: the rest state's */
  double extreme[2];            /* values the start's step check also scans it at (a spool
                                   wide open either way: upper, lower), NaN: none */
} hs_state_info;

/* Declares state s: name, unit, range, scale, mode group (kind, part, name); no flags, no
 * probe or extreme values (NaN). */
void hs_state_declare(hs_state_info *s, const char *name, const char *unit, double lo,
                      double hi, double scale, int mode, int part, const char *mode_name);

/* The mode of a controller's state: in no group of the plant's step check (the sampled
 * controllers run at their own period; a continuous one's states are filters and
 * integrals the solvers' error control keeps). */
#define HS_MODE_NONE (-1)

/* A named state of a component's memory, by reference: what a controller, estimator or
 * filter carries from one sample to the next (the PID loops' integrals and filters, the
 * motion controller's estimator and LQG observer, the command delay), for the drivers
 * that need it as a vector (the linearisation of the sampled loop, loop.h). Declared by
 * its component as a plant state is (hs_controller_state_declare, control.h): name,
 * unit, physical range, scale, mode HS_MODE_NONE, and the flags HS_STATE_COMMANDED (the
 * controller computes it: under continuous evaluation its row keeps the controller's
 * couplings in the Jacobian) and HS_STATE_MEASURED (the controller reads it: its column
 * keeps them). */
#define HS_STATE_REF_NAME_LEN HS_STATE_NAME_LEN
typedef struct hs_state_ref {
  hs_state_info info;               /* its declaration: info.name e.g. "pid1_integral" */
  double *value;                    /* where it lives */
} hs_state_ref;

/* The bounds every component shares: no joint or column node turns faster (rad/s), and
 * the absolute pressure a volume may dip below 0 by (Pa) before the run is stopped: the
 * gas of the fluid model (entrained, and released below 1 atm) makes 0 Pa absolute a
 * barrier the exact solution cannot cross (the modulus falls like p), so anything below
 * it beyond rounding is an integration error. */
#define HS_STATE_RATE_MAX 1e4
#define HS_STATE_P_NEG_TOL 1e3

#ifdef __cplusplus
}
#endif
#endif
