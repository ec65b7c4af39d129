/* Internal to src/sim: the ODE the adaptive integrators advance, y = (x, xc), with the
 * input either held (sampled control) or computed from y at every evaluation
 * (continuous control, sim.h hs_continuous). */
#ifndef HSCARA_SIM_SYSTEM_H
#define HSCARA_SIM_SYSTEM_H

#include <math.h>
#include <stdint.h>
#include <string.h>

#include "hscara/sim.h"

/* hs_experiment_create with check = 0 leaves out hs_sampled_loop_check (the
 * linearisation's own experiment, which the check itself builds). */
struct hs_experiment_params;
struct hs_experiment;
int hs_experiment_create_checked(const struct hs_experiment_params *p, int check,
                                 struct hs_experiment **out, hs_error *err);
/* A controller sampled slower than 1e-4 s (the papers' designs were made for 10 us): its
 * closed loop linearised at rest (hs_linearize_experiment) must have every multiplier
 * inside the unit circle, else HS_EINVAL naming control.sample_period_s, the mode and
 * its multiplier: a design that cannot be made at the period. HS_OK when the loop cannot
 * be linearised there (open loop, a sampled camera under set-point modification) or the
 * period is shorter. (linearize.c) */
int hs_sampled_loop_check(const struct hs_experiment_params *p, hs_error *err);

typedef struct hs_system {
  const hs_model *m;
  int nx, nc, n;          /* plant, controller and total states */
  hs_continuous cont;     /* fn NULL: sampled */
  double u[2];            /* held input (sampled) */
  int rhs_code;           /* last non-zero code of the derivative or the controller */
} hs_system;

static inline void hs_system_init(hs_system *s, const hs_model *m, const hs_continuous *c) {
  memset(s, 0, sizeof *s);
  s->m = m;
  s->nx = m->nx;
  if (c && c->fn) s->cont = *c;
  s->nc = s->cont.fn ? s->cont.nc : 0;
  s->n = s->nx + s->nc;
}

/* A double is NaN or Inf iff its exponent bits are all ones. Adding one unit of the
 * exponent's lowest bit to the masked exponent carries into bit 63 exactly then, so an
 * OR over a vector of these has bit 63 set iff some entry is not finite: integer-only
 * and branch-free, which the compiler vectorises (also fused into the RK4 update). */
static inline uint64_t hs_nonfinite_bits(double v) {
  const uint64_t exp_mask = 0x7ff0000000000000ull, exp_lsb = 0x0010000000000000ull;
  uint64_t b;
  memcpy(&b, &v, sizeof b);
  return (b & exp_mask) + exp_lsb;
}
static inline int hs_any_nonfinite(uint64_t or_of_bits) { return (int)(or_of_bits >> 63); }

/* Four doubles as one value (GCC's and clang's vector extension): element-wise IEEE
 * arithmetic, so the same bits as four scalar operations; the compiler lowers it to the
 * widest registers the target (or the function's target clone) has. */
#if defined(__GNUC__)
#define HS_HAVE_VEC4 1
typedef double hs_v4d __attribute__((vector_size(32)));
typedef uint64_t hs_v4u __attribute__((vector_size(32)));
/* Macros, not functions: a vector passed to or returned from a function has an ABI that
 * depends on whether the target has AVX (GCC's -Wpsabi); a macro passes none. Loads and
 * stores through memcpy (no alignment assumed). */
#define HS_V4_LOAD(p) __extension__({ hs_v4d v4l_; memcpy(&v4l_, (p), sizeof v4l_); v4l_; })
#define HS_V4_STORE(p, v)                                                                   \
  do {                                                                                      \
    const hs_v4d v4s_ = (v);                                                                \
    memcpy((p), &v4s_, sizeof v4s_);                                                        \
  } while (0)
/* hs_nonfinite_bits of each entry */
#define HS_V4_NONFINITE_BITS(v) ((((hs_v4u)(v)) & 0x7ff0000000000000ull) + 0x0010000000000000ull)
#else
#define HS_HAVE_VEC4 0
#endif

/* Index of the first of n entries that is not finite, or -1: the branch-free scan, then
 * the search only when something is off. */
static inline int hs_first_nonfinite(const double *x, int n) {
  uint64_t any = 0;
  for (int i = 0; i < n; ++i) any |= hs_nonfinite_bits(x[i]);
  if (hs_any_nonfinite(any))
    for (int i = 0; i < n; ++i)
      if (!isfinite(x[i])) return i;
  return -1;
}

/* Index of the first finite x_i outside [lo_i, hi_i], or -1: x is outside iff x - lo or
 * hi - x is negative, so an OR of the differences' bit patterns has its sign bit set
 * then (x - x is +0); a branch-free pass that vectorises, then the search only when
 * something is out. */
static inline int hs_first_out_of_range(const double *restrict x, const double *restrict lo,
                                        const double *restrict hi, int n) {
  uint64_t neg = 0;
  for (int i = 0; i < n; ++i) {
    double a = x[i] - lo[i], b = hi[i] - x[i];
    uint64_t ba, bb;
    memcpy(&ba, &a, sizeof ba);
    memcpy(&bb, &b, sizeof bb);
    neg |= ba | bb;
  }
  if (!(neg >> 63)) return -1;
  for (int i = 0; i < n; ++i)
    if (x[i] < lo[i] || x[i] > hi[i]) return i;
  return -1;
}

/* hs_state_check with the ranges of hs_state_bounds computed once (lo, hi): the same
 * index, without re-deriving every state's range on every call. */
static inline int hs_state_check_ranges(const hs_model *m, const double *lo, const double *hi,
                                        const double *x) {
  int bad = hs_first_nonfinite(x, m->nx);
  return bad >= 0 ? bad : hs_first_out_of_range(x, lo, hi, m->nx);
}

/* y' = f(t, y). 0 ok, > 0 recoverable (a trial state with a non-finite derivative),
 * < 0 fatal, as SUNDIALS expects; the same codes for DOPRI5. */
static inline int hs_system_rhs(void *ctx, double t, const double *y, double *ydot) {
  hs_system *s = ctx;
  double uc[2];
  const double *u = s->u;
  if (s->cont.fn) {
    int rc = s->cont.fn(s->cont.ctx, t, y, y + s->nx, uc, ydot + s->nx);
    if (rc) {
      s->rhs_code = rc;
      return rc < 0 ? rc : -rc;
    }
    u = uc;
  }
  int rc = hs_plant_deriv(s->m, t, y, u, ydot, NULL);
  if (rc) {
    s->rhs_code = rc;
    return rc;
  }
  return hs_first_nonfinite(ydot, s->n) >= 0 ? 1 : 0;
}

/* Nominal magnitude of y_i (tolerance and difference scales): the plant's (modes.c), a
 * controller state's as its controller declared it (1 if it declared none). */
static inline double hs_system_nominal(const hs_system *s, int i) {
  if (i < s->nx) return hs_state_nominal(s->m, i);
  return s->cont.states ? s->cont.states[i - s->nx].scale : 1.0;
}

/* The flags of y_i's declaration: the plant's, a controller state's (COMMANDED and
 * MEASURED if it declared none). */
static inline unsigned hs_system_flags(const hs_system *s, int i) {
  if (i < s->nx) return s->m->states[i].flags;
  return s->cont.states ? s->cont.states[i - s->nx].flags
                        : HS_STATE_COMMANDED | HS_STATE_MEASURED;
}

/* The Jacobian pattern of the system (sparsity.c), probed at states where every branch
 * of the model is taken somewhere (stops engaged either side, lands open either way,
 * pressures apart) and at y_probe (optional: the run's initial state, where a
 * continuous controller is not saturated), with the couplings of a continuous
 * controller forced in. The probes call the controller, which must be ready. */
int hs_system_probe_pattern(hs_system *sys, const double *scale, const double *y_probe,
                            hs_sparsity *sp, hs_error *err);

#endif
