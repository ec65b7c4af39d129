/* hscara sim: integrators and the sampled-data run loop.
 *
 * RK4 is the papers' method (20-sim, fixed 10 us). The run loop advances the plant with
 * RK4 at step dt and calls a controller every control_every steps; its outputs are held
 * (zero-order hold) until the next sample, as on a real digital controller, or, under
 * continuous control (hs_continuous), evaluates the controller inside the derivative. An
 * observer is called every output_every steps and with the final state, for recording.
 * After every step every state is checked against its physical range (hs_state_bounds):
 * a non-finite value or a state outside stops the run with HS_EDIVERGED and a message
 * naming the time, the state, its range, its last good value and the probable cause.
 * The step itself is checked against the plant's named modes at the start and at stop
 * events, and by a running h*lambda estimate (hs_sim_config.step_check); a step too
 * long fails (HS_ESOLVER / HS_EDIVERGED, naming the mode) or, with substeps_auto, is
 * divided. DOPRI5 and CVODE (BDF on KLU, Adams) are the adaptive methods, with the same
 * contract. All memory is allocated by the create functions; the runs allocate nothing
 * (CVODE's internals aside). */
#ifndef HSCARA_SIM_H
#define HSCARA_SIM_H

#include "hscara/common.h"
#include "hscara/plant.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Any right-hand side x' = f(t, x): 0 ok, > 0 recoverable, < 0 fatal. */
typedef int (*hs_rhs_fn)(void *ctx, double t, const double *x, double *xdot);

/* Classical fourth-order Runge-Kutta with caller-owned scratch of 5 n doubles. */
typedef struct hs_rk4 {
  int n;
  double *k1, *k2, *k3, *k4, *xt;
} hs_rk4;
int hs_rk4_init(hs_rk4 *rk, int n, hs_error *err);
void hs_rk4_free(hs_rk4 *rk);
/* Advances x (length n) in place from t to t + h. Returns f's first non-zero code. */
int hs_rk4_step(hs_rk4 *rk, hs_rhs_fn f, void *ctx, double t, double h, double *x);
/* Heun's method (the explicit trapezoidal rule, order 2, two evaluations of f) on the
 * same scratch: x += h/2 (f(t, x) + f(t + h, x + h f(t, x))). */
int hs_heun_step(hs_rk4 *rk, hs_rhs_fn f, void *ctx, double t, double h, double *x);

/* Sampled-data controller: reads the true plant state (sensors are the controller's
 * business, see sense.h), writes the valve commands u[2]. 0 ok, non-zero stops the run
 * with that code (message in the controller's own error record). */
typedef int (*hs_controller_fn)(void *ctx, double t, const double *x, double u[2]);
/* Observer: called at t = 0, every output interval and at the end (t = steps * dt, also
 * when that is not a whole number of intervals); 0 ok, non-zero stops the run. */
typedef int (*hs_observer_fn)(void *ctx, double t, const double *x, const double u[2]);

/* Integration method. RK4 is hs_sim_run; the CVODE methods are hs_cvode_run; DOPRI5 is
 * hs_dopri_run. */
typedef enum hs_sim_method {
  HS_METHOD_RK4 = 0,      /* fixed-step classical RK4 at dt (default) */
  HS_METHOD_CVODE_BDF,    /* CVODE variable-order BDF, Newton; sparse KLU on a coloured
                             finite-difference Jacobian (dense LU without KLU) */
  HS_METHOD_CVODE_ADAMS,  /* CVODE Adams-Moulton, fixed-point iteration (non-stiff) */
  HS_METHOD_DOPRI5,       /* Dormand-Prince 5(4), PI step control, dense output */
  HS_METHOD_ROSW,         /* Rosenbrock-W ROS34PW2, linearly implicit, order 3(2) */
  HS_METHOD_HEUN,         /* fixed-step Heun (explicit trapezoidal rule, order 2) at dt,
                             in hs_sim_run's loop like RK4: half its derivative calls */
  HS_METHOD_AB3,          /* fixed-step Adams-Bashforth of order 3 at dt, in hs_sim_run's
                             loop: one derivative call a step (its history corrected for
                             the held command, started with RK4; see run.c) */
  HS_METHOD_AUTO          /* fixed step at dt, chosen by hs_sim_run for each run: AB3
                             under sampled control where the plant's modes at the start
                             (the extremes of its states included) are within 0.8 of
                             AB3's stability limit at dt, Heun otherwise (and under
                             continuous control); a mode that outgrows AB3's region
                             during the run (the running h*lambda estimate, an end stop)
                             moves the rest of the run to Heun (hs_sim.method_used) */
} hs_sim_method;

/* Continuous control: the controller evaluated inside the derivative, at every stage,
 * with its own states (PID integral, derivative filter, twist filter) integrated as part
 * of the ODE. The integrators then advance y = (x, xc), nx + nc entries, and their
 * callbacks (the "controller" becomes the sampler of the sensors that are sampled by
 * nature, its u ignored) and observer receive y. fn: (t, x, xc) -> u[2], xcdot[nc];
 * 0 ok, non-zero stops the run. */
#define HS_SIM_MAX_CTRL_STATES 8
typedef int (*hs_cont_fn)(void *ctx, double t, const double *x, const double *xc,
                          double u[2], double *xcdot);
typedef struct hs_continuous {
  int nc;                 /* controller states, 0..HS_SIM_MAX_CTRL_STATES */
  hs_cont_fn fn;          /* NULL: sampled control (zero-order hold) */
  void *ctx;
  const hs_state_info *states; /* their nc declarations (hs_controller_cont_states): the
                             solvers' scales (tolerances, difference steps) and, by their
                             flags, the Jacobian's forced couplings; NULL: scale 1, every
                             coupling */
} hs_continuous;

/* Sparsity of a right-hand side, found by probing it (sparsity.c): entry (i, j) is in
 * the pattern if f_i changed when y_j was perturbed at any of the probe states; the
 * diagonal always is. Columns are coloured so that no two columns of one colour share
 * a row: one evaluation of f per colour gives every column of that colour by forward
 * differences (Curtis, Powell & Reid 1974). CSC storage, rows sorted. */
typedef struct hs_sparsity {
  int n, nnz, ncolors;
  int *colptr;            /* n + 1 */
  int *rowidx;            /* nnz */
  int *color;             /* n */
} hs_sparsity;
/* probes: nprobes states of n entries; scale[n]: nominal magnitudes (difference steps);
 * force (optional, n x n, column-major: force[j * n + i]): entries to include whatever
 * the probes showed (couplings a saturated controller hides at every probe state). */
int hs_sparsity_probe(hs_sparsity *sp, int n, hs_rhs_fn f, void *ctx,
                      const double *const *probes, int nprobes, const double *scale,
                      const unsigned char *force, hs_error *err);
void hs_sparsity_free(hs_sparsity *sp);
/* J at (t, y), fy = f(t, y), into values[nnz] (CSC order of sp). work: 2 n doubles. */
int hs_sparsity_jacobian(const hs_sparsity *sp, hs_rhs_fn f, void *ctx, double t,
                         const double *y, const double *fy, const double *scale,
                         double *values, double *work);

typedef struct hs_sim_config {
  double dt;              /* s, RK4 step (1e-5 default, the papers' value); with CVODE the
                             time grid of controller and observer calls (their periods are
                             control_every dt and output_every dt on both methods) */
  double duration;        /* s, simulated time */
  int control_every;      /* steps per controller sample (1 = every step) */
  int output_every;       /* steps per observer call */
  hs_sim_method method;   /* which run loop the caller uses (informational for the loops) */
  double rtol;            /* -, CVODE relative tolerance (1e-6 default), in [1e-12, 0.1] */
  double atol_scale;      /* -, CVODE absolute tolerances: atol_i = atol_scale rtol
                             nominal_i (1 default; see hs_cvode_run), > 0 */
  double max_step;        /* s, CVODE largest internal step; 0 = no limit beyond the
                             controller sample period (CVODE never steps across one) */
  int step_check;         /* RK4: 1 (default) checks the step against the plant's modes
                             at the start and at events and watches h*lambda while it
                             runs (see hs_sim_run); 2 = the running h*lambda watch only;
                             3 = a run continuing one that was checked (an FMU's or the
                             real-time runner's next step): the events and the watch, not
                             the start's scan, and the substeps in force kept; 0 = only the
                             state bounds */
  int substeps_auto;      /* RK4: 0 (default) fails a step too long for a mode; 1 divides
                             each step into as many equal substeps as the fastest mode
                             needs (the controller and observer keep their grid) */
  int dense_jacobian;     /* CVODE BDF: 1 = dense LU on CVODE's own difference quotients
                             (the method before KLU), 0 = sparse KLU when built with it */
  double t0;              /* s, RK4 and Heun (hs_sim_run): the time the run starts at
                             (0 default), for a driver that continues a run in pieces (the
                             FMU's steps, the real-time runner): the callbacks and the
                             plant's time-dependent loads see t0 + k dt. The adaptive
                             methods start at 0 */
} hs_sim_config;

void hs_sim_config_default(hs_sim_config *c);
/* The whole number of steps dt in period (to 1e-6 relative) into *out, or HS_EINVAL naming
 * key ("control.sample_period_s = ... s: must be a positive integer multiple of
 * solver.dt_s"). */
int hs_sim_steps_per(double period, double dt, const char *key, long *out, hs_error *err);

/* ---- the plant's modes and the RK4 step each allows (modes.c) ---- */
#define HS_MODE_MAX_STATES 4
#define HS_MODE_MAX_GROUPS 16 /* 6 per joint, the power unit's supply node, spares */
#define HS_MODE_NAME_LEN 128
/* the groups' kinds: enum hs_mode_kind (common.h), which every state declares */
typedef struct hs_mode_group {
  char name[HS_MODE_NAME_LEN]; /* "valve 1 spool", "chamber 2B", ... */
  int kind;                    /* enum hs_mode_kind */
  int joint;                   /* valve / actuator / joint index 0 or 1; -1 the supply */
  int n;                       /* states in the group */
  int idx[HS_MODE_MAX_STATES]; /* their indices in the state vector */
} hs_mode_group;
typedef struct hs_modes {
  const hs_model *model;
  int ngroups;
  hs_mode_group group[HS_MODE_MAX_GROUPS];
  int stages;             /* the explicit method whose steps are checked: 4 = RK4 (the
                             default of hs_modes_init), 2 = Heun, HS_MODES_AB3 = the
                             three-step Adams-Bashforth method (hs_modes_set_stages) */
  double column_h_max;    /* s, the column's largest stable step for that method */
} hs_modes;
typedef struct hs_mode_result {
  char name[HS_MODE_NAME_LEN]; /* e.g. "joint 2 end stop", "column torsion modes (50 ...)" */
  double rate;                 /* 1/s, magnitude of the mode's fastest eigenvalue */
  double h_max;                /* s, largest stable step of the checked method (RK4 or
                                  Heun, hs_modes.stages) for it (inf: any) */
  int friction;                /* 1 or 2: the mode is the regularised Coulomb friction
                                  of that actuator (its slope Tc / w_reg at w = 0, the
                                  joint's fastest rate), named so with its keys; 0 none */
} hs_mode_result;
/* The groups of a model, from its state table (each state's declared mode, common.h):
 * coil, spool, each chamber, the chamber pair, each joint, the supply node; the steps are
 * checked for RK4. */
void hs_modes_init(hs_modes *md, const hs_model *m);
/* Checks the steps of the s-stage explicit method of order s instead: 4 (RK4) or 2
 * (Heun), whose amplification is the Taylor polynomial of exp of degree s; or, with
 * HS_MODES_AB3, of the Adams-Bashforth method of order 3 (see hs_rk_max_stable_step). */
#define HS_MODES_AB3 (-3)
void hs_modes_set_stages(hs_modes *md, int stages);
/* AB3 on y' = lambda y with z = h lambda = re + i im: the largest modulus of the roots of
 * its characteristic polynomial zeta^3 - zeta^2 - z (23 zeta^2 - 16 zeta + 5) / 12 (the
 * method is stable at z iff it is <= 1: the region's boundary is the locus
 * z(theta) = (zeta^3 - zeta^2) / ((23 zeta^2 - 16 zeta + 5) / 12), zeta = e^(i theta),
 * which meets the real axis at -6/11 and the imaginary axis at about +-0.724 i). */
double hs_ab3_root_max(double re, double im);
/* Every mode at state x under input u: its rate and largest stable RK4 step (see
 * modes.c for the method); *worst gets the one with the smallest h_max; all (optional,
 * HS_MODE_MAX_GROUPS + 1 entries) every mode, *nresults their count. work: 3 nx doubles.
 * Returns hs_plant_deriv's first non-zero code, else 0. */
int hs_modes_scan(hs_modes *md, const double *x, const double u[2], double *work,
                  hs_mode_result *worst, int *nresults, hs_mode_result *all);
/* Largest h with RK4 stable on x' = J x (n <= HS_MODE_MAX_STATES, row-major); *rate
 * (optional) = the spectral radius of J (1/s). */
double hs_rk4_max_stable_step(int n, double J[HS_MODE_MAX_STATES][HS_MODE_MAX_STATES],
                              double *rate);
/* The same for the s-stage explicit method of order s (s = 2: Heun, 4: RK4), or for AB3
 * (stages = HS_MODES_AB3: 6/11 over the spectral radius, the half-disk inside its
 * region: exact for real eigenvalues, short for complex ones). */
double hs_rk_max_stable_step(int n, double J[HS_MODE_MAX_STATES][HS_MODE_MAX_STATES],
                             int stages, double *rate);
/* Largest h with the s-stage method stable on the column's modes (s = 2 or 4; see
 * modes.c): every mode is a damped oscillator of frequency w <= the column's w_max. */
double hs_column_max_stable_step(const hs_column *c, int stages);
/* +1 if joint i (0, 1) is beyond its upper stop, -1 below its lower one, 0 otherwise. */
int hs_joint_in_stop(const hs_model *m, const double *x, int i);
/* The display name of group g at state x (a joint's depends on its stop). */
void hs_mode_group_name(const hs_modes *md, const hs_mode_group *g, const double *x,
                        char *buf, size_t len);
/* Nominal magnitude of state i (the CVODE tolerance scales below): its declared scale. */
double hs_state_nominal(const hs_model *m, int i);
/* Physical range of every state: lo[i] <= x[i] <= hi[i] for any state the plant can
 * reach (see hs_state_check), as its component declared it. */
void hs_state_bounds(const hs_model *m, double *lo, double *hi);
/* Name of the mode state i belongs to, for a message ("valve 1 spool", "chamber 2A",
 * "column", "joint 1"). */
void hs_state_mode_name(const hs_model *m, int i, char *buf, size_t len);

typedef struct hs_sim {
  const hs_model *model;
  hs_rk4 rk;
  double *x_prev;         /* last good state, for the divergence report */
  double u[4];            /* held inputs: the controller's commands u[0], u[1]; with an
                             end-effector force input (hs_model.nu = 4) the force u[2],
                             u[3], from u0 (N) */
  long steps;             /* steps taken in the last run */
  /* step control (hs_sim_config.step_check / substeps_auto) */
  hs_modes modes;
  double *lo, *hi;        /* physical range of each state (hs_state_bounds) */
  double *w;              /* 1 / nominal magnitude of each state, for h*lambda */
  double *work;           /* 3 nx doubles for hs_modes_scan */
  int substeps;           /* substeps per step in force (1 = none) */
  int substeps_max;       /* largest number used in the last run */
  long steps_subdivided;  /* steps of the last run taken in substeps */
  long steps_retried;     /* of those, steps taken again from the last good state after a
                             substep left the physical range (substeps: auto only) */
  double hlambda_max;     /* largest running h*lambda estimate of the last run */
  /* what a run leaves to the one continuing it (step_check 3), so that a run taken in
   * pieces watches and subdivides as the run in one piece does */
  int substeps_base;      /* substeps the start needed: the floor on a stop's release */
  int n_hi, n_vhi;        /* checks running with h*lambda beyond the limit (far beyond) */
  long hl_phase;          /* steps since the checked start, modulo the watch's period */
  /* AB3 (HS_METHOD_AB3): the history of derivatives, a ring of three nx vectors (ab_f[0]
   * the slot of the step's new f_n, ab_f[1] f_{n-1}, ab_f[2] f_{n-2}), the saturated
   * commands each was evaluated (or last corrected) under, x_n - x_{n-1} (ab_dx; a step
   * writes x_{n+1} - x_n into ab_dx_new, and the two swap when the step is kept), and
   * what the history is valid for: its step, the force input and payload, the state it
   * ended at */
  double *ab_f[3];
  double *ab_dx, *ab_dx_new, *ab_xend;
  double *lo_steady, *hi_steady; /* the steady steps' range (run.c, steady_range) */
  /* 1: every fixed step (AB3, Heun, RK4) through the run loop's general path, none
   * through its steady steps (run.c, steady); for the tests that hold the two to the same
   * bits */
  int general_only;
  double ab_cmd[3][2];
  int ab_n;               /* valid history entries: 0 (restart), 1 or 2 */
  double ab_h, ab_force[2], ab_payload;
  /* the method the last run stepped with (solver.method: auto resolved; a continuation
   * of an auto run keeps it) */
  hs_sim_method method_used;
  /* capture_supply (set by the caller, fixed-step runs with a controller sampled at
   * every step): the first derivative evaluation of each step also gives the flow the
   * supply delivers at the sampled state (hs_plant_deriv_supply) into q_supply, and sets
   * q_supply_new to 1 (the caller clears it) */
  int capture_supply;
  double q_supply;
  int q_supply_new;
  hs_continuous cont;     /* continuous control (hs_sim_set_continuous); fn NULL: sampled */
  hs_rk4 rkc;             /* RK4 scratch for y = (x, xc) of a continuous run */
} hs_sim;

/* Switches the run loop to continuous control (c->fn NULL: back to sampled). Then x of
 * hs_sim_run has nx + c->nc entries (plant, then controller states). HS_EINVAL if nc is
 * out of range. */
int hs_sim_set_continuous(hs_sim *s, const hs_continuous *c, hs_error *err);

int hs_sim_create(hs_sim *s, const hs_model *m, hs_error *err);
void hs_sim_free(hs_sim *s);
/* What a continuation (step_check 3) takes from the run before it: the substeps in force,
 * the running watch's counts and phase, the method auto chose, and AB3's history (its
 * derivatives, the commands they were corrected to, the state it ended at). A snapshot
 * of it taken after a run and restored before a continuation continues it bit for bit,
 * as if no other run had come between (fmi2GetFMUstate / fmi2SetFMUstate). The size is
 * for a plant of nx states; a sim not created (or of another plant) saves zeros. */
size_t hs_sim_carry_size(int nx);
void hs_sim_carry_save(const hs_sim *s, int nx, void *buf);
void hs_sim_carry_restore(hs_sim *s, int nx, const void *buf);

/* Runs from t = cfg->t0 with x as the initial state (updated in place to the final
 * state), the inputs u0 (u0[2]; u0[4] with an end-effector force input, nu = 4; NULL:
 * zero) held until the controller's first sample. controller and observer may be NULL
 * (then u stays at u0). */
int hs_sim_run(hs_sim *s, const hs_sim_config *cfg, double *x, const double *u0,
               hs_controller_fn controller, void *cctx, hs_observer_fn observer, void *octx,
               hs_error *err);

/* CVODE as a second, adaptive integrator with the same contract as hs_sim_run: same
 * callbacks, same zero-order hold, same time grid (controller at k control_every dt,
 * observer at k output_every dt and at the end, t_end = ceil(duration/dt) dt), same
 * divergence checks and messages (after every interval between two grid events).
 *
 * Sampled data: the held input u jumps at every controller sample, so the plant's RHS is
 * only piecewise smooth. CVODE is stopped exactly at each controller sample
 * (CVodeSetStopTime) and, when the controller changed u, restarted there
 * (CVodeReInit): no step and no multistep history straddles a discontinuity. Observer
 * times in between are reached with CV_NORMAL (CVODE's interpolant, of the method's
 * order). CVODE's messages go to the error record, never to stderr.
 *
 * Absolute tolerances per state, from the unit in the state table:
 *   atol_i = atol_scale * rtol * nominal(unit_i), nominal:
 *     Pa     p_supply (absolute supply pressure: the scale of every chamber pressure)
 *     rad    1 rad     (joint, twist and column node angles)
 *     rad/s  1 rad/s
 *     A      rated_current of the state's valve (full-opening coil current)
 *     -      1         (normalised spool position)
 *     1/s    spool_wn of the state's valve (spool rate scale: full stroke at wn)
 * so rtol alone sets the accuracy: at rtol 1e-6 pressures are held to ~21 Pa absolute,
 * angles to 1 urad, the spool to 1e-6 of its stroke, wherever a state crosses zero.
 *
 * Memory: hs_cvode_create allocates every vector, the dense matrix and linear solver (BDF)
 * or fixed-point solver (Adams), CVODE's memory and its SUNContext; hs_cvode_run
 * allocates nothing itself (CVODE's internals aside). */
typedef struct hs_cvode hs_cvode; /* opaque */

typedef struct hs_cvode_stats {
  long steps;             /* CVODE internal steps, summed over restarts */
  long rhs_evals;         /* plant derivative calls, incl. finite-difference Jacobians */
  long jac_evals;         /* Jacobian evaluations (BDF) */
  long restarts;          /* CVodeReInit calls after an input change */
  double t;               /* s, time reached by the last run */
  int sparse;             /* 1: KLU on the coloured Jacobian; 0: dense */
  int nnz, ncolors;       /* its pattern: nonzeros and colours (f calls per Jacobian) */
} hs_cvode_stats;

/* method: HS_METHOD_CVODE_BDF or HS_METHOD_CVODE_ADAMS (fixed for the handle). *out is
 * NULL on error. */
int hs_cvode_create(const hs_model *m, hs_sim_method method, hs_cvode **out, hs_error *err);
void hs_cvode_free(hs_cvode **s); /* NULL-safe; sets *s = NULL */
/* The same with continuous control (cont may be NULL: sampled) and the choice of linear
 * solver (dense = 1: dense LU). The pattern of the sparse Jacobian is probed here, at
 * rest states with the joints at mid-range, in and beyond their stops, and the spools
 * open either way, and at y_probe (optional: the run's initial state, where a continuous
 * controller is not saturated, so that its couplings are seen; a coupling a probe misses
 * would make the coloured differences mix columns); the probes call cont->fn, which must
 * be ready. */
int hs_cvode_create_ex(const hs_model *m, hs_sim_method method, const hs_continuous *cont,
                       int dense, const double *y_probe, hs_cvode **out, hs_error *err);

/* hs_sim_run's contract (see there) with CVODE. cfg->method must be the handle's method;
 * rtol, atol_scale and max_step are checked (HS_EINVAL naming solver.rtol,
 * solver.atol_scale, solver.max_step_s). A CVODE failure returns HS_ESOLVER with CVODE's
 * flag name and the time reached. */
int hs_cvode_run(hs_cvode *s, const hs_sim_config *cfg, double *x, const double u0[2],
                 hs_controller_fn controller, void *cctx, hs_observer_fn observer,
                 void *octx, hs_error *err);
void hs_cvode_get_stats(const hs_cvode *s, hs_cvode_stats *out);

/* Dormand-Prince 5(4) (Dormand & Prince 1980; Hairer, Norsett & Wanner I, sec. II.5):
 * seven stages with FSAL, error of the embedded 4th-order solution in the weighted RMS
 * norm of the CVODE tolerances (sim.h), PI step control (Gustafsson; beta = 0.04 as in
 * Hairer's DOPRI5), the 4th-order dense output of Shampine for the observer times, and
 * Hairer's stiffness test (h * ||k7 - k6|| / ||y7 - y6|| > 3.25 for 15 accepted steps:
 * the problem is stiff, BDF will do better; counted in the stats). Steps end exactly on
 * controller samples (the held input or a sampled sensor changes there); observer times
 * in between come from the dense output. Same contract as hs_sim_run. */
typedef struct hs_dopri hs_dopri; /* opaque */
typedef struct hs_dopri_stats {
  long steps, rejected;   /* accepted and rejected steps */
  long rhs_evals;         /* derivative evaluations */
  long stiff_steps;       /* accepted steps with h rho > 3.25 (stiffness indicator) */
  double h_min, h_max;    /* s, smallest and largest accepted step */
  double t;               /* s, time reached */
} hs_dopri_stats;
int hs_dopri_create(const hs_model *m, const hs_continuous *cont, hs_dopri **out,
                    hs_error *err);
void hs_dopri_free(hs_dopri **s);
int hs_dopri_run(hs_dopri *s, const hs_sim_config *cfg, double *x, const double u0[2],
                 hs_controller_fn controller, void *cctx, hs_observer_fn observer,
                 void *octx, hs_error *err);
void hs_dopri_get_stats(const hs_dopri *s, hs_dopri_stats *out);

/* Rosenbrock-W ROS34PW2 (Rang & Angermann 2005): four linearly implicit stages, order 3
 * with an embedded order-2 error estimate in the weighted RMS norm of the CVODE
 * tolerances, L-stable, stiffly accurate, order-3 dense output. A W-method: its order
 * holds with any Jacobian, so J (coloured forward differences on the probed pattern) is
 * reused for many steps and recomputed after rejected steps; W = I/(h gamma) - J is
 * factorised (KLU; LAPACK's dense LU without it) only
 * when the step changes by more than 20 %. For stiff, lightly damped plants under
 * continuous control (the hydraulic resonances): the steps follow the tolerance, not the
 * fastest mode. Steps end on controller samples; observer times come from the dense
 * output. Same contract as hs_sim_run. */
typedef struct hs_rosw hs_rosw; /* opaque */
typedef struct hs_rosw_stats {
  long steps, rejected;   /* accepted and rejected steps */
  long rhs_evals;         /* derivative evaluations, Jacobians included */
  long jac_evals;         /* Jacobian evaluations */
  long lu_factors;        /* LU factorisations of W */
  double h_min, h_max;    /* s, smallest and largest accepted step */
  double t;               /* s, time reached */
} hs_rosw_stats;
/* y_probe (optional): the run's initial state (y = (x, xc)), one of the states the
 * Jacobian's pattern is probed at (see hs_cvode_create_ex); the probes call cont->fn,
 * which must be ready. */
int hs_rosw_create(const hs_model *m, const hs_continuous *cont, const double *y_probe,
                   hs_rosw **out, hs_error *err);
void hs_rosw_free(hs_rosw **s);
int hs_rosw_run(hs_rosw *s, const hs_sim_config *cfg, double *x, const double u0[2],
                hs_controller_fn controller, void *cctx, hs_observer_fn observer, void *octx,
                hs_error *err);
void hs_rosw_get_stats(const hs_rosw *s, hs_rosw_stats *out);

/* Validates a run's configuration and initial state (the checks every integrator makes
 * before its first step): HS_EINVAL naming the key or the state. */
int hs_sim_check_start(const hs_model *m, const hs_sim_config *cfg, const double *x,
                       hs_error *err);

/* Checks x for non-finite values and physically impossible magnitudes. Returns the
 * index of the offending state or -1. */
int hs_state_check(const hs_model *m, const double *x);

#ifdef __cplusplus
}
#endif
#endif
