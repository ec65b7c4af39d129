/* Internal to src/sim: the run loop shared by the adaptive one-step integrators (DOPRI5,
 * Rosenbrock-W). It owns what is the same for any such method: the controller samples
 * and the observer times of hs_sim_run's contract, steps cut to end on every sample (a
 * held input or a sampled sensor changes there: a fresh first stage after it), the
 * tolerance vector, the step-size floor, the accepted state's range check, the observer
 * rows from the method's dense output inside a step, and the step counts. The method
 * supplies its stages, error estimate, dense output and step-size controller. */
#ifndef HSCARA_SIM_ADAPTIVE_H
#define HSCARA_SIM_ADAPTIVE_H

#include "hscara/sim.h"
#include "system.h"

typedef struct hs_onestep_stats {
  long steps, rejected;   /* accepted and rejected steps */
  long rhs_evals;         /* derivative evaluations (the method counts its own) */
  double h_min, h_max;    /* s, smallest and largest accepted step */
  double t;               /* s, time reached */
} hs_onestep_stats;

typedef struct hs_onestep {
  const char *name;       /* in messages: "dopri5", "rosenbrock" */
  const hs_model *model;
  hs_system *sys;
  int n;
  double *y;              /* the state the method advances (n) */
  double *y_prev;         /* the state before the last accepted step (n), set by accept */
  double *yint;           /* n of scratch for the dense output */
  double *atol;           /* n: filled by the driver, atol_scale rtol nominal_i */
  const double *atol_nom; /* n: nominal magnitudes */
  const double *lo, *hi;  /* the plant states' physical ranges (nx) */
  hs_onestep_stats *stats;
  void *self;
  /* f(t, y) into the method's first stage (after a sample or an accepted step that does
   * not carry it over). Returns f's code. */
  int (*first)(void *self, double t);
  /* a trial step (t, h) from y: the new state and the weighted RMS error *errn. < 0
   * fatal (f failed), > 0 a trial state with a non-finite derivative (rejected). */
  int (*trial)(void *self, double t, double h, double rtol, double *errn);
  /* the trial is accepted: y_prev <- y, y <- the new state, the dense output kept;
   * last: the step ends on the sample. Returns f's code if it evaluates f. */
  int (*accept)(void *self, double t_new, double h, int last);
  /* dense output at th in [0, 1] of the step just accepted */
  void (*dense)(void *self, double th, double *out);
  /* the next step after an accepted (accepted = 1) or rejected trial of step h;
   * h_full: the step before it was cut to end on the sample */
  double (*next_h)(void *self, double h, double h_full, double errn, int accepted, int last);
} hs_onestep;

/* hs_sim_run's contract (sim.h) for the method os. */
int hs_onestep_run(hs_onestep *os, const hs_sim_config *cfg, double *x, const double u0[2],
                   hs_controller_fn controller, void *cctx, hs_observer_fn observer,
                   void *octx, hs_error *err);

#endif
