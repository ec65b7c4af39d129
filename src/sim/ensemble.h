/* Internal to src/sim: the pieces of a sampled fixed-step run that the ensemble driver
 * (ensemble.c) takes from an experiment and from the run loop, and the lane kernels'
 * shared layout. See include/hscara/ensemble.h. */
#ifndef HSCARA_SIM_ENSEMBLE_H
#define HSCARA_SIM_ENSEMBLE_H

#include "hscara/ensemble.h"
#include "hscara/experiment.h"
#include "hscara/sim.h"

/* What a sampled RK4 / Heun run of an experiment is made of (experiment.c). */
typedef struct hs_lane_parts {
  hs_sim *sim;
  const hs_sim_config *cfg;
  double *x;                /* the run's state (nx), the initial state on begin */
  hs_controller_fn controller;
  hs_observer_fn observer;
  void *ctx;                /* both callbacks' */
} hs_lane_parts;
/* hs_experiment_run's start (initial state, instruments, controllers and record reset)
 * and its parts: 1 if the run is a sampled RK4 / Heun run (lp filled), 0 if not (another
 * method or continuous control: lp zeroed). */
int hs_experiment_lane_begin(hs_experiment *e, hs_lane_parts *lp);
/* hs_experiment_run's end after a run that succeeded (the monitor's last interval). */
void hs_experiment_lane_end(hs_experiment *e);
/* hs_sim_run's start for a sampled run (run.c): the start checks, the held inputs, the
 * counters and the start's mode scan, with the error hs_sim_run would return. */
int hs_sim_lane_begin(hs_sim *s, const hs_sim_config *cfg, const double *x, const double *u0,
                      hs_error *err);

/* ---- the lane kernels (ensemble_kernel.h), up to HS_LANES_MAX lanes in structure of
 * arrays: [quantity][lane] */
#define HS_LANE_NX 7 /* theta1, omega1, pa1, pb1, coil1, spool1, spool_rate1 */
enum { LX_TH = 0, LX_OM, LX_PA, LX_PB, LX_COIL, LX_SP, LX_SR };

typedef struct hs_lane_consts {
  /* valve */
  double cmax[HS_LANES_MAX], coil_r[HS_LANES_MAX], coil_l[HS_LANES_MAX];
  double rated_i[HS_LANES_MAX], wn2[HS_LANES_MAX], two_zw[HS_LANES_MAX];
  double rate_lim[HS_LANES_MAX], k_land[HS_LANES_MAX], xu[HS_LANES_MAX];
  double ptr[HS_LANES_MAX], lam[HS_LANES_MAX], ps[HS_LANES_MAX], pt[HS_LANES_MAX];
  /* actuator */
  double D[HS_LANES_MAX], dead[HS_LANES_MAX], amin[HS_LANES_MAX], amax[HS_LANES_MAX];
  double vmin[HS_LANES_MAX], leak_lam[HS_LANES_MAX], k_leak[HS_LANES_MAX];
  double leak_tr[HS_LANES_MAX], crack[HS_LANES_MAX], relief_gain[HS_LANES_MAX];
  double viscous[HS_LANES_MAX], stop_k[HS_LANES_MAX], stop_c[HS_LANES_MAX];
  /* fluid */
  double beta[HS_LANES_MAX], air_ratio[HS_LANES_MAX], inv_n[HS_LANES_MAX];
  double r0p0[HS_LANES_MAX], air_ref[HS_LANES_MAX], beta_over_n[HS_LANES_MAX];
  /* chain */
  double j[HS_LANES_MAX];
  /* the run loop's bounds and h*lambda weights */
  double lo[HS_LANE_NX][HS_LANES_MAX], hi[HS_LANE_NX][HS_LANES_MAX];
  double w[HS_LANE_NX][HS_LANES_MAX];
  /* the lanes whose friction or air law needs libm (tanh, exp, pow) lane by lane */
  unsigned fric_mask, pow_mask;
  const hs_actuator_params *act[HS_LANES_MAX]; /* for the friction law */
} hs_lane_consts;

/* The stage state of one step of all lanes. */
typedef struct hs_lane_state {
  double x[HS_LANE_NX][HS_LANES_MAX];      /* the state */
  double x_prev[HS_LANE_NX][HS_LANES_MAX]; /* the last good state */
  double u[HS_LANES_MAX];                  /* held valve command */
  double hl[HS_LANES_MAX];                 /* h*lambda of the step (want_hl) */
  /* the scratch of the stages */
  double k[4][HS_LANE_NX][HS_LANES_MAX], xt[HS_LANE_NX][HS_LANES_MAX];
} hs_lane_state;

/* One RK4 (heun = 0) or Heun step of h of every lane: the arithmetic of run.c's
 * plant_step lane by lane; returns a bit mask of the lanes whose new state is not finite
 * or outside its bounds (their x is then the failed state). */
typedef unsigned (*hs_lane_step_fn)(const hs_lane_consts *c, hs_lane_state *s, double h,
                                    int heun, int want_hl);
/* The plant derivative of every lane (for the test of the kernel against hs_plant_deriv). */
typedef void (*hs_lane_deriv_fn)(const hs_lane_consts *c, const double x[HS_LANE_NX][HS_LANES_MAX],
                                 const double *u, double dx[HS_LANE_NX][HS_LANES_MAX]);

#endif
