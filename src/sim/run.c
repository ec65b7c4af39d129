/* Sampled-data run loop: controller at its own rate, zero-order hold, RK4 plant. */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/sim.h"

void hs_sim_config_default(hs_sim_config *c) {
  c->dt = 1e-5;
  c->duration = 1.0;
  c->control_every = 1;
  c->output_every = 100;
  c->method = HS_METHOD_RK4;
  c->rtol = 1e-6;
  c->atol_scale = 1.0;
  c->max_step = 0.0;
}

int hs_sim_create(hs_sim *s, const hs_model *m, hs_error *err) {
  memset(s, 0, sizeof *s);
  s->model = m;
  int rc = hs_rk4_init(&s->rk, m->nx, err);
  if (rc) return rc;
  s->x_prev = calloc((size_t)m->nx, sizeof(double));
  if (!s->x_prev) {
    hs_rk4_free(&s->rk);
    return hs_error_set(err, HS_ENOMEM, "sim: cannot allocate %d states", m->nx);
  }
  return HS_OK;
}

void hs_sim_free(hs_sim *s) {
  if (!s) return;
  hs_rk4_free(&s->rk);
  free(s->x_prev);
  s->x_prev = NULL;
}

/* The magnitude half of hs_state_check, for a state already known to be finite. */
static int state_bounds_check(const hs_model *m, const double *x) {
  /* bounds far outside anything physical: an absolute pressure of 10x supply, a joint
   * beyond 10 turns or faster than 1e4 rad/s means the integration has blown up */
  const double p_max = 10.0 * m->p_supply + 1e6;
  for (int i = 0; i < 2; ++i) {
    if (fabs(x[m->off_pa[i]]) > p_max) return m->off_pa[i];
    if (fabs(x[m->off_pb[i]]) > p_max) return m->off_pb[i];
  }
  for (int i = 0; i < m->nq; ++i) {
    if (fabs(x[m->off_q + i]) > 20.0 * HS_PI) return m->off_q + i;
    if (fabs(x[m->off_qd + i]) > 1e4) return m->off_qd + i;
  }
  return -1;
}

/* A double is NaN or Inf iff its exponent bits are all ones. Adding one unit of the
 * exponent's lowest bit to the masked exponent carries into bit 63 exactly then, so an
 * OR over a vector of these has bit 63 set iff some entry is not finite: integer-only
 * and branch-free, which the compiler vectorises (also fused into the RK4 update). */
static inline uint64_t nonfinite_bits(double v) {
  const uint64_t exp_mask = 0x7ff0000000000000ull, exp_lsb = 0x0010000000000000ull;
  uint64_t b;
  memcpy(&b, &v, sizeof b);
  return (b & exp_mask) + exp_lsb;
}
static inline int any_nonfinite(uint64_t or_of_bits) { return (int)(or_of_bits >> 63); }

int hs_state_check(const hs_model *m, const double *x) {
  uint64_t any = 0;
  for (int i = 0; i < m->nx; ++i) any |= nonfinite_bits(x[i]);
  if (any_nonfinite(any))
    for (int i = 0; i < m->nx; ++i)
      if (!isfinite(x[i])) return i;
  return state_bounds_check(m, x);
}

/* The RK4 stage loops stream the whole state vector and are a large part of a step's
 * time outside the derivative. On x86-64 an AVX2 clone of plant_step, picked once at
 * load time on CPUs that have AVX2, does them 4 wide; the binary still runs on baseline
 * x86-64. Results are bit-identical on either path: the loops are element-wise IEEE
 * multiplies and adds (no FMA: -ffp-contract=off, and "avx2" does not enable fma).
 * GCC only: clang (14) under LTO drops the clones of a target_clones function but keeps
 * its resolver's references to them, and the link fails; clang builds take the default
 * loop (same results, without the AVX2 speed-up of these loops). */
#if defined(__x86_64__) && defined(__has_attribute) && !defined(__clang__)
#if __has_attribute(target_clones)
#define HS_CLONE_AVX2 __attribute__((target_clones("avx2", "default")))
#endif
#endif
#ifndef HS_CLONE_AVX2
#define HS_CLONE_AVX2
#endif

/* One RK4 step of the plant: the same arithmetic, in the same order, as
 * hs_rk4_step(plant_rhs), so results are bit-identical to it. The run loop's per-step
 * bookkeeping is fused into the final update: saving the last good state into x_prev
 * and the non-finite scan of hs_state_check happen in the same pass over x, instead of
 * a memcpy before the step and a second scan after it. *nonfinite is set to 1 if any
 * entry of the new x is NaN or Inf. hs_plant_deriv is called directly, not through a
 * function pointer. */
HS_CLONE_AVX2
static int plant_step(hs_sim *s, double t, double h, double *restrict x, int *nonfinite) {
  const hs_model *m = s->model;
  const int n = s->rk.n;
  /* restrict: the scratch vectors, x_prev and the caller's x never overlap */
  double *restrict k1 = s->rk.k1, *restrict k2 = s->rk.k2, *restrict k3 = s->rk.k3,
         *restrict k4 = s->rk.k4, *restrict xt = s->rk.xt, *restrict x_prev = s->x_prev;
  const double *u = s->u;
  int rc;
  const double hh = 0.5 * h;
  if ((rc = hs_plant_deriv(m, t, x, u, k1, NULL))) return rc;
  for (int i = 0; i < n; ++i) xt[i] = x[i] + hh * k1[i];
  if ((rc = hs_plant_deriv(m, t + hh, xt, u, k2, NULL))) return rc;
  for (int i = 0; i < n; ++i) xt[i] = x[i] + hh * k2[i];
  if ((rc = hs_plant_deriv(m, t + hh, xt, u, k3, NULL))) return rc;
  for (int i = 0; i < n; ++i) xt[i] = x[i] + h * k3[i];
  if ((rc = hs_plant_deriv(m, t + h, xt, u, k4, NULL))) return rc;
  const double h6 = h / 6.0;
  uint64_t any = 0;
  for (int i = 0; i < n; ++i) {
    double xi = x[i];
    double xn = xi + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
    x_prev[i] = xi;
    x[i] = xn;
    any |= nonfinite_bits(xn);
  }
  *nonfinite = any_nonfinite(any);
  return 0;
}

int hs_sim_check_start(const hs_model *m, const hs_sim_config *cfg, const double *x,
                       hs_error *err) {
  if (!(cfg->dt > 0.0 && cfg->dt <= 1e-2))
    return hs_error_set(err, HS_EINVAL, "solver.dt_s = %g: must be in (0, 0.01]", cfg->dt);
  if (!(cfg->duration > 0.0))
    return hs_error_set(err, HS_EINVAL, "duration_s = %g: must be > 0", cfg->duration);
  if (cfg->control_every < 1)
    return hs_error_set(err, HS_EINVAL, "control_every = %d: must be >= 1", cfg->control_every);
  if (cfg->output_every < 1)
    return hs_error_set(err, HS_EINVAL, "output_every = %d: must be >= 1", cfg->output_every);
  int bad = hs_state_check(m, x);
  if (bad >= 0)
    return hs_error_set(err, HS_EINVAL, "initial state %s = %g %s is not valid",
                        m->states[bad].name, x[bad], m->states[bad].unit);
  return HS_OK;
}

int hs_sim_run(hs_sim *s, const hs_sim_config *cfg, double *x, const double u0[2],
               hs_controller_fn controller, void *cctx, hs_observer_fn observer, void *octx,
               hs_error *err) {
  const hs_model *m = s->model;
  int bad, rc0 = hs_sim_check_start(m, cfg, x, err);
  if (rc0) return rc0;
  s->u[0] = u0 ? u0[0] : 0.0;
  s->u[1] = u0 ? u0[1] : 0.0;
  const long nsteps = (long)ceil(cfg->duration / cfg->dt - 1e-9);
  int rc;
  s->steps = 0;
  for (long k = 0; k < nsteps; ++k) {
    /* t from the step count, not by accumulation: no drift over 1e5+ steps */
    double t = (double)k * cfg->dt;
    if (controller && k % cfg->control_every == 0) {
      if ((rc = controller(cctx, t, x, s->u))) return rc;
    }
    if (observer && k % cfg->output_every == 0) {
      if ((rc = observer(octx, t, x, s->u))) return rc;
    }
    int nonfinite = 1; /* the full check, unless plant_step completes the step */
    rc = plant_step(s, t, cfg->dt, x, &nonfinite);
    s->steps = k + 1;
    if (rc < 0)
      return hs_error_set(err, HS_ESOLVER, "plant derivative failed (code %d) at t = %.6g s",
                          rc, t);
    /* exactly hs_state_check: the non-finite scan was done by plant_step */
    bad = nonfinite ? hs_state_check(m, x) : state_bounds_check(m, x);
    if (bad >= 0) {
      return hs_error_set(err, HS_EDIVERGED,
                          "simulation diverged at t = %.6g s: state %s = %g %s (last good "
                          "value %g %s at t = %.6g s)",
                          t + cfg->dt, m->states[bad].name, x[bad], m->states[bad].unit,
                          s->x_prev[bad], m->states[bad].unit, t);
    }
  }
  /* the final state is always observed, also when the duration is not a whole number of
   * output intervals (the last interval is then shorter) */
  if (observer) {
    if ((rc = observer(octx, (double)nsteps * cfg->dt, x, s->u))) return rc;
  }
  return HS_OK;
}
