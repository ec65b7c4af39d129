/* hscara sim: integrators and the sampled-data run loop.
 *
 * RK4 is the papers' method (20-sim, fixed 10 us). The run loop advances the plant with
 * RK4 at step dt and calls a controller every control_every steps; its outputs are held
 * (zero-order hold) until the next sample, as on a real digital controller. An observer
 * is called every output_every steps and with the final state, for recording. After
 * every step the state is checked: a non-finite value, or a pressure or speed beyond
 * physical bounds, stops the run with HS_EDIVERGED and a message naming the time, the
 * state and its last good value. All memory is allocated by hs_sim_create; hs_sim_run
 * allocates nothing. */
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

/* Sampled-data controller: reads the true plant state (sensors are the controller's
 * business, see sense.h), writes the valve commands u[2]. 0 ok, non-zero stops the run
 * with that code (message in the controller's own error record). */
typedef int (*hs_controller_fn)(void *ctx, double t, const double *x, double u[2]);
/* Observer: called at t = 0, every output interval and at the end (t = steps * dt, also
 * when that is not a whole number of intervals); 0 ok, non-zero stops the run. */
typedef int (*hs_observer_fn)(void *ctx, double t, const double *x, const double u[2]);

typedef struct hs_sim_config {
  double dt;              /* s, RK4 step (1e-5 default, the papers' value) */
  double duration;        /* s, simulated time */
  int control_every;      /* steps per controller sample (1 = every step) */
  int output_every;       /* steps per observer call */
} hs_sim_config;

void hs_sim_config_default(hs_sim_config *c);

typedef struct hs_sim {
  const hs_model *model;
  hs_rk4 rk;
  double *x_prev;         /* last good state, for the divergence report */
  double u[2];            /* held controller output */
  long steps;             /* steps taken in the last run */
} hs_sim;

int hs_sim_create(hs_sim *s, const hs_model *m, hs_error *err);
void hs_sim_free(hs_sim *s);

/* Runs from t = 0 with x as the initial state (updated in place to the final state).
 * controller and observer may be NULL (then u stays at u0). */
int hs_sim_run(hs_sim *s, const hs_sim_config *cfg, double *x, const double u0[2],
               hs_controller_fn controller, void *cctx, hs_observer_fn observer, void *octx,
               hs_error *err);

/* Checks x for non-finite values and physically impossible magnitudes. Returns the
 * index of the offending state or -1. */
int hs_state_check(const hs_model *m, const double *x);

#ifdef __cplusplus
}
#endif
#endif
