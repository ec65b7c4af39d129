/* Sampled-data run loop: controller at its own rate, zero-order hold, RK4 (Heun, AB3) plant. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/sim.h"
#include "system.h"
#include "ensemble.h"

void hs_sim_config_default(hs_sim_config *c) {
  memset(c, 0, sizeof *c); /* t0, dense_jacobian and any field added later: 0 */
  c->dt = 1e-5;
  c->duration = 1.0;
  c->control_every = 1;
  c->output_every = 100;
  c->method = HS_METHOD_RK4;
  c->rtol = 1e-6;
  c->atol_scale = 1.0;
  c->max_step = 0.0;
  c->step_check = 1;
  c->substeps_auto = 0;
}

int hs_sim_create(hs_sim *s, const hs_model *m, hs_error *err) {
  memset(s, 0, sizeof *s);
  s->model = m;
  int rc = hs_rk4_init(&s->rk, m->nx, err);
  if (rc) return rc;
  /* x_prev, lo, hi, w, 4 nx of scan work, AB3's 6 nx of history and the steady steps'
   * range (2 nx) in one block */
  s->x_prev = calloc((size_t)m->nx * 16u, sizeof(double));
  if (!s->x_prev) {
    hs_rk4_free(&s->rk);
    return hs_error_set(err, HS_ENOMEM, "sim: cannot allocate %d states", m->nx);
  }
  s->lo = s->x_prev + m->nx;
  s->hi = s->lo + m->nx;
  s->w = s->hi + m->nx;
  s->work = s->w + m->nx;
  for (int k = 0; k < 3; ++k) s->ab_f[k] = s->work + (4 + k) * m->nx;
  s->ab_dx = s->work + 7 * m->nx;
  s->ab_xend = s->work + 8 * m->nx;
  s->ab_dx_new = s->work + 9 * m->nx;
  s->lo_steady = s->work + 10 * m->nx;
  s->hi_steady = s->work + 11 * m->nx;
  hs_state_bounds(m, s->lo, s->hi);
  for (int i = 0; i < m->nx; ++i) s->w[i] = 1.0 / hs_state_nominal(m, i);
  hs_modes_init(&s->modes, m);
  s->substeps = 1;
  return HS_OK;
}

void hs_sim_free(hs_sim *s) {
  if (!s) return;
  hs_rk4_free(&s->rk);
  if (s->rkc.k1) hs_rk4_free(&s->rkc);
  free(s->x_prev);
  s->x_prev = s->lo = s->hi = s->w = s->work = s->ab_dx = s->ab_dx_new = s->ab_xend = NULL;
  s->lo_steady = s->hi_steady = NULL;
  s->ab_f[0] = s->ab_f[1] = s->ab_f[2] = NULL;
}

typedef struct carry_head {
  int substeps, substeps_base, n_hi, n_vhi;
  long hl_phase;
  int ab_n, method_used;
  double ab_h, ab_force[2], ab_payload, ab_cmd[3][2];
} carry_head;

size_t hs_sim_carry_size(int nx) {
  return sizeof(carry_head) + sizeof(double) * 5u * (size_t)(nx > 0 ? nx : 0);
}

void hs_sim_carry_save(const hs_sim *s, int nx, void *buf) {
  memset(buf, 0, hs_sim_carry_size(nx));
  if (!s->x_prev || !s->model || s->model->nx != nx) return;
  carry_head h;
  memset(&h, 0, sizeof h);
  h.substeps = s->substeps;
  h.substeps_base = s->substeps_base;
  h.n_hi = s->n_hi;
  h.n_vhi = s->n_vhi;
  h.hl_phase = s->hl_phase;
  h.ab_n = s->ab_n;
  h.method_used = (int)s->method_used;
  h.ab_h = s->ab_h;
  memcpy(h.ab_force, s->ab_force, sizeof h.ab_force);
  h.ab_payload = s->ab_payload;
  memcpy(h.ab_cmd, s->ab_cmd, sizeof h.ab_cmd);
  memcpy(buf, &h, sizeof h);
  double *v = (double *)((char *)buf + sizeof h);
  const size_t n = sizeof(double) * (size_t)nx;
  for (int k = 0; k < 3; ++k) memcpy(v + k * nx, s->ab_f[k], n);
  memcpy(v + 3 * nx, s->ab_dx, n);
  memcpy(v + 4 * nx, s->ab_xend, n);
}

void hs_sim_carry_restore(hs_sim *s, int nx, const void *buf) {
  if (!s->x_prev || !s->model || s->model->nx != nx) return;
  carry_head h;
  memcpy(&h, buf, sizeof h);
  s->substeps = h.substeps;
  s->substeps_base = h.substeps_base;
  s->n_hi = h.n_hi;
  s->n_vhi = h.n_vhi;
  s->hl_phase = h.hl_phase;
  s->ab_n = h.ab_n;
  s->method_used = (hs_sim_method)h.method_used;
  s->ab_h = h.ab_h;
  memcpy(s->ab_force, h.ab_force, sizeof h.ab_force);
  s->ab_payload = h.ab_payload;
  memcpy(s->ab_cmd, h.ab_cmd, sizeof h.ab_cmd);
  const double *v = (const double *)((const char *)buf + sizeof h);
  const size_t n = sizeof(double) * (size_t)nx;
  for (int k = 0; k < 3; ++k) memcpy(s->ab_f[k], v + k * nx, n);
  memcpy(s->ab_dx, v + 3 * nx, n);
  memcpy(s->ab_xend, v + 4 * nx, n);
}

/* The physical range of every state, the scale of its norms and the name of its mode:
 * as its component declared them (the model's state table, common.h). */
void hs_state_bounds(const hs_model *m, double *lo, double *hi) {
  for (int i = 0; i < m->nx; ++i) {
    lo[i] = m->states[i].lo;
    hi[i] = m->states[i].hi;
  }
}

void hs_state_mode_name(const hs_model *m, int i, char *buf, size_t len) {
  snprintf(buf, len, "%s", m->states[i].mode_name);
}

static int state_bounds_check(const hs_model *m, const double *x) {
  for (int i = 0; i < m->nx; ++i)
    if (x[i] < m->states[i].lo || x[i] > m->states[i].hi) return i;
  return -1;
}

int hs_state_check(const hs_model *m, const double *x) {
  int bad = hs_first_nonfinite(x, m->nx);
  return bad >= 0 ? bad : state_bounds_check(m, x);
}

/* The RK4 stage loops stream the whole state vector and are a large part of a step's
 * time outside the derivative. On x86-64 an AVX2 clone of plant_step, picked once at
 * load time on CPUs that have AVX2, does them 4 wide; the binary still runs on baseline
 * x86-64. Results are bit-identical on either path: the loops are element-wise IEEE
 * multiplies and adds (no FMA: -ffp-contract=off, and "avx2" does not enable fma).
 * GCC only: clang (14) under LTO drops the clones of a target_clones function but keeps
 * its resolver's references to them, and the link fails; clang builds take the default
 * loop (same results, without the AVX2 speed-up of these loops). */
#if defined(__x86_64__) && defined(__has_attribute) && !defined(__clang__) && !defined(_WIN32)
#if __has_attribute(target_clones) /* (an ELF ifunc: not in a Windows DLL) */
#define HS_CLONE_AVX2 __attribute__((target_clones("avx2", "default")))
#endif
#endif
#ifndef HS_CLONE_AVX2
#define HS_CLONE_AVX2
#endif
/* GCC turns the x_prev copy of the update loop into a memcpy call (a PLT call and the
 * library's size dispatch: more than the copy of a few states costs inline) */
#if defined(__GNUC__) && !defined(__clang__)
#define HS_NO_MEMCPY_IDIOM __attribute__((optimize("no-tree-loop-distribute-patterns")))
#else
#define HS_NO_MEMCPY_IDIOM
#endif

/* One RK4 step of the plant: the same arithmetic, in the same order, as
 * hs_rk4_step(plant_rhs), so results are bit-identical to it. The run loop's per-step
 * bookkeeping is fused into the final update: saving the last good state into x_prev
 * and the checks of hs_state_check (non-finite, outside the range) happen in the same
 * pass over x, instead of a memcpy before the step and two scans after it. hs_plant_deriv is called directly, not through a
 * function pointer.
 *
 * *hl gets the running stiffness estimate of Hairer & Wanner (Solving ODEs II, sec. IV.2,
 * as in their DOPRI5): the last two stages are evaluated at g3 = x + h/2 k2 and
 * g4 = x + h k3, so |lambda| ~ ||k4 - k3|| / ||g4 - g3|| along the direction in which
 * the solution's error actually grows (a power iteration the step performs for free);
 * h |lambda| beyond RK4's stability limit (2.785 on the real axis) step after step means
 * the step is unstable for the mode that dominates k4 - k3, however slowly it grows.
 * Norms weighted by 1/nominal of each state (w), so that units do not mix. */
/* Heun (heun = 1) takes the same path with two stages, x + h/2 (k1 + k2), and its
 * estimate from its two stages, at g1 = x and g2 = x + h k1: ||k2 - k1|| / ||h k1||. */
/* Bit 63 set iff x < lo or x > hi (hs_first_out_of_range's test: the sign of x - lo or
 * hi - x), for the fused check of the update loop. */
static inline uint64_t out_of_range_bits(double x, double lo, double hi) {
  const double a = x - lo, b = hi - x;
  uint64_t ba, bb;
  memcpy(&ba, &a, sizeof ba);
  memcpy(&bb, &b, sizeof bb);
  return ba | bb;
}

static inline __attribute__((always_inline)) int
plant_step_n(hs_sim *s, double t, double h, double *restrict x, int *flagged, double *hl,
             int want_hl, int heun, double *cap, const int n, double *restrict k1, double *restrict k2,
             double *restrict k3, double *restrict k4, double *restrict xt,
             double *restrict x_prev, const double *restrict w, const double *restrict lo,
             const double *restrict hi) {
  const hs_model *m = s->model;
  /* restrict (parameters: GCC keeps them through the inlining): the scratch vectors,
   * x_prev and the caller's x never overlap */
  const double *u = s->u;
  int rc;
  const double hh = 0.5 * h;
  uint64_t any = 0;
  /* the estimate's stage differences: dk = ka - kb over dg = ga kc - gb kd */
  const double *ka, *kb, *kc, *kd;
  double ga, gb;
  if ((rc = cap ? hs_plant_deriv_supply(m, t, x, u, k1, cap) : hs_plant_deriv(m, t, x, u, k1, NULL)))
    return rc;
  if (heun) {
    for (int i = 0; i < n; ++i) xt[i] = x[i] + h * k1[i];
    if ((rc = hs_plant_deriv(m, t + h, xt, u, k2, NULL))) return rc;
    for (int i = 0; i < n; ++i) {
      double xi = x[i];
      double xn = xi + hh * (k1[i] + k2[i]);
      x_prev[i] = xi;
      x[i] = xn;
      any |= hs_nonfinite_bits(xn) | out_of_range_bits(xn, lo[i], hi[i]);
    }
    ka = k2, kb = k1, kc = k1, kd = k1, ga = h, gb = 0.0;
  } else {
    for (int i = 0; i < n; ++i) xt[i] = x[i] + hh * k1[i];
    if ((rc = hs_plant_deriv(m, t + hh, xt, u, k2, NULL))) return rc;
    for (int i = 0; i < n; ++i) xt[i] = x[i] + hh * k2[i];
    if ((rc = hs_plant_deriv(m, t + hh, xt, u, k3, NULL))) return rc;
    for (int i = 0; i < n; ++i) xt[i] = x[i] + h * k3[i];
    if ((rc = hs_plant_deriv(m, t + h, xt, u, k4, NULL))) return rc;
    const double h6 = h / 6.0;
    for (int i = 0; i < n; ++i) {
      double xi = x[i];
      double xn = xi + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
      x_prev[i] = xi;
      x[i] = xn;
      any |= hs_nonfinite_bits(xn) | out_of_range_bits(xn, lo[i], hi[i]);
    }
    ka = k4, kb = k3, kc = k3, kd = k2, ga = h, gb = hh;
  }
  *flagged = hs_any_nonfinite(any);
  *hl = 0.0;
  if (!want_hl) return 0;
  /* a separate pass: a floating-point sum in the update loop would keep it from
   * vectorising (the sum may not be reassociated); four partial sums instead */
  double num[4] = {0.0, 0.0, 0.0, 0.0}, den[4] = {0.0, 0.0, 0.0, 0.0};
  int i = 0;
  for (; i + 4 <= n; i += 4)
    for (int l = 0; l < 4; ++l) {
      double dk = w[i + l] * (ka[i + l] - kb[i + l]);
      double dg = w[i + l] * (ga * kc[i + l] - gb * kd[i + l]);
      num[l] += dk * dk;
      den[l] += dg * dg;
    }
  for (; i < n; ++i) {
    double dk = w[i] * (ka[i] - kb[i]), dg = w[i] * (ga * kc[i] - gb * kd[i]);
    num[0] += dk * dk;
    den[0] += dg * dg;
  }
  const double nu = (num[0] + num[1]) + (num[2] + num[3]), de = (den[0] + den[1]) + (den[2] + den[3]);
  *hl = de > 0.0 ? h * sqrt(nu / de) : 0.0;
  return 0;
}

/* The step for the state counts of the built-in plants (the rig 7, with a power unit 8,
 * two joints 14, on the modal column 20) and each method with n and the method known at
 * compile time (loops unrolled, no run-time overlap checks or remainder loops, one
 * method's registers), the general loop otherwise; the same
 * element-wise arithmetic in the same order either way, so the same bits.
 * *flagged is set to 1 if some entry of the new x is NaN or Inf or outside [lo, hi]
 * (the non-finite scan and the bounds check fused into the update). */
HS_CLONE_AVX2 HS_NO_MEMCPY_IDIOM
static int plant_step(hs_sim *s, double t, double h, double *restrict x, int *flagged,
                      double *hl, int want_hl, int heun, double *cap) {
  switch (s->rk.n) {
#define HS_STEP_ARGS s->rk.k1, s->rk.k2, s->rk.k3, s->rk.k4, s->rk.xt, s->x_prev, s->w, s->lo, s->hi
#define HS_STEP_N(N)                                                                        \
  case N:                                                                                   \
    return heun ? plant_step_n(s, t, h, x, flagged, hl, want_hl, 1, cap, N, HS_STEP_ARGS)   \
                : plant_step_n(s, t, h, x, flagged, hl, want_hl, 0, cap, N, HS_STEP_ARGS);
    HS_STEP_N(7) HS_STEP_N(8) HS_STEP_N(14) HS_STEP_N(20)
#undef HS_STEP_N
  default: return plant_step_n(s, t, h, x, flagged, hl, want_hl, heun, cap, s->rk.n, HS_STEP_ARGS);
#undef HS_STEP_ARGS
  }
}

/* One step of the three-step Adams-Bashforth method (Hairer, Norsett & Wanner I,
 * sec. III.1): x_{n+1} = x_n + h/12 (23 f_n - 16 f_{n-1} + 5 f_{n-2}), f_n = f(t_n, x_n)
 * the one derivative evaluation of the step (into f0), f1 and f2 the history as the
 * caller corrected it to the held command (f(x_{n-k}, u_n), hs_plant_command_correct).
 * The same fused bookkeeping as plant_step_n (x_prev, the non-finite and range checks),
 * and dx_new = x_{n+1} - x_n for the next step's estimate (the caller swaps it with dx,
 * x_n - x_{n-1}, once it keeps the step). *hl: the running estimate with
 * one evaluation a step, h ||f_n - f_{n-1}|| / ||x_n - x_{n-1}|| in the weighted norm:
 * the difference quotient of f along the last increment, which a growing mode comes to
 * dominate (as the stages' difference does in RK4's). */
static inline __attribute__((always_inline)) int
ab3_step_n(hs_sim *s, double t, double h, double *restrict x, int *flagged, double *hl,
           int want_hl, double *cap, const int n, double *restrict f0, const double *restrict f1,
           const double *restrict f2, const double *restrict dx, double *restrict dx_new,
           double *restrict x_prev, const double *restrict w, const double *restrict lo,
           const double *restrict hi) {
  int rc;
  if ((rc = cap ? hs_plant_deriv_supply(s->model, t, x, s->u, f0, cap)
                : hs_plant_deriv(s->model, t, x, s->u, f0, NULL)))
    return rc;
  *hl = 0.0;
  if (want_hl) { /* before the update: dx is still x_n - x_{n-1} */
    double num[4] = {0.0, 0.0, 0.0, 0.0}, den[4] = {0.0, 0.0, 0.0, 0.0};
    int i = 0;
    for (; i + 4 <= n; i += 4)
      for (int l = 0; l < 4; ++l) {
        double dk = w[i + l] * (f0[i + l] - f1[i + l]), dg = w[i + l] * dx[i + l];
        num[l] += dk * dk;
        den[l] += dg * dg;
      }
    for (; i < n; ++i) {
      double dk = w[i] * (f0[i] - f1[i]), dg = w[i] * dx[i];
      num[0] += dk * dk;
      den[0] += dg * dg;
    }
    const double nu = (num[0] + num[1]) + (num[2] + num[3]), de = (den[0] + den[1]) + (den[2] + den[3]);
    *hl = de > 0.0 ? h * sqrt(nu / de) : 0.0;
  }
  const double h12 = h / 12.0;
  uint64_t any = 0;
#if HS_HAVE_VEC4
  if (n >= 4) {
    /* 4 at a time, the last block ending at n (overlapping the one before it where n is
     * not a multiple of 4: its entries are computed twice from the same inputs, so
     * stored twice with the same bits; its x read before the blocks overwrite it) */
    const hs_v4d x_last = HS_V4_LOAD(x + n - 4);
    hs_v4u anyv = {0, 0, 0, 0};
    for (int i = 0;; i += 4) {
      const int last = i + 4 >= n;
      if (last) i = n - 4;
      const hs_v4d xi = last ? x_last : HS_V4_LOAD(x + i);
      const hs_v4d xn = xi + h12 * ((23.0 * HS_V4_LOAD(f0 + i) - 16.0 * HS_V4_LOAD(f1 + i)) +
                                    5.0 * HS_V4_LOAD(f2 + i));
      HS_V4_STORE(x_prev + i, xi);
      HS_V4_STORE(x + i, xn);
      HS_V4_STORE(dx_new + i, xn - xi);
      anyv |= HS_V4_NONFINITE_BITS(xn) | (hs_v4u)(xn - HS_V4_LOAD(lo + i)) |
              (hs_v4u)(HS_V4_LOAD(hi + i) - xn);
      if (last) break;
    }
    any = (anyv[0] | anyv[1]) | (anyv[2] | anyv[3]);
    *flagged = hs_any_nonfinite(any);
    return 0;
  }
#endif
  for (int i = 0; i < n; ++i) {
    const double xi = x[i];
    const double xn = xi + h12 * ((23.0 * f0[i] - 16.0 * f1[i]) + 5.0 * f2[i]);
    x_prev[i] = xi;
    x[i] = xn;
    dx_new[i] = xn - xi;
    any |= hs_nonfinite_bits(xn) | out_of_range_bits(xn, lo[i], hi[i]);
  }
  *flagged = hs_any_nonfinite(any);
  return 0;
}

/* The AB3 step for the built-in plants' state counts (as plant_step). */
HS_CLONE_AVX2 HS_NO_MEMCPY_IDIOM
static int ab3_step(hs_sim *s, double t, double h, double *restrict x, int *flagged,
                    double *hl, int want_hl, double *cap) {
  switch (s->rk.n) {
#define HS_AB3_ARGS                                                                         \
  s->ab_f[0], s->ab_f[1], s->ab_f[2], s->ab_dx, s->ab_dx_new, s->x_prev, s->w, s->lo, s->hi
#define HS_AB3_N(N)                                                                         \
  case N: return ab3_step_n(s, t, h, x, flagged, hl, want_hl, cap, N, HS_AB3_ARGS);
    HS_AB3_N(7) HS_AB3_N(8) HS_AB3_N(14) HS_AB3_N(20)
#undef HS_AB3_N
  default: return ab3_step_n(s, t, h, x, flagged, hl, want_hl, cap, s->rk.n, HS_AB3_ARGS);
#undef HS_AB3_ARGS
  }
}

/* Before an AB3 step under the held command u: the history's entries evaluated under
 * another command corrected to this one (exactly, where the command enters additively:
 * hs_plant_command_gain), or the history dropped (ab_n = 0: the step restarts it with
 * RK4) where it does not. cmd: the saturated commands now. */
static inline __attribute__((always_inline)) void
ab3_correct(hs_sim *s, int nj, const double cmd[2], const int row[2], const double gain[2],
            const int additive[2]) {
  for (int k = 1; k <= 2; ++k)
    for (int i = 0; i < nj; ++i) {
      const double d = cmd[i] - s->ab_cmd[k][i];
      if (d == 0.0) continue;
      if (!additive[i]) {
        s->ab_n = 0;
        return;
      }
      s->ab_f[k][row[i]] += gain[i] * d;
      s->ab_cmd[k][i] = cmd[i];
    }
}

/* After an AB3 step kept: f_n becomes f_{n-1} (the ring turns), with the saturated
 * commands cmd it was evaluated under; and (ab3_swap_dx) x_{n+1} - x_n becomes the
 * history's last increment. */
static inline __attribute__((always_inline)) void ab3_turn(hs_sim *s, const double cmd[2]) {
  double *f2 = s->ab_f[2];
  s->ab_f[2] = s->ab_f[1];
  s->ab_f[1] = s->ab_f[0];
  s->ab_f[0] = f2;
  s->ab_cmd[2][0] = s->ab_cmd[1][0], s->ab_cmd[2][1] = s->ab_cmd[1][1];
  s->ab_cmd[1][0] = cmd[0], s->ab_cmd[1][1] = cmd[1];
}

static inline __attribute__((always_inline)) void ab3_swap_dx(hs_sim *s) {
  double *d = s->ab_dx;
  s->ab_dx = s->ab_dx_new;
  s->ab_dx_new = d;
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

/* RK4's stability limit on the negative real axis (|1 + z + z^2/2 + z^3/6 + z^4/24| = 1
 * at z = -2.785); the imaginary axis reaches 2.828. Heun's: |1 + z + z^2/2| = 1 at -2. */
#define HS_RK4_LIMIT 2.785
#define HS_HEUN_LIMIT 2.0
/* AB3's (a multistep method: its region is bounded by the boundary locus
 * z(theta) = rho(e^(i theta)) / sigma(e^(i theta)), rho(zeta) = zeta^3 - zeta^2,
 * sigma(zeta) = (23 zeta^2 - 16 zeta + 5) / 12; at theta = pi: -2 / (44/12) = -6/11).
 * The imaginary axis reaches about 0.724 (hs_ab3_root_max). */
#define HS_AB3_LIMIT (6.0 / 11.0)

static const char *fixed_name(const hs_sim_config *cfg) {
  return cfg->method == HS_METHOD_HEUN ? "Heun" : cfg->method == HS_METHOD_AB3 ? "AB3" : "RK4";
}
static double fixed_limit(const hs_sim_config *cfg) {
  return cfg->method == HS_METHOD_HEUN  ? HS_HEUN_LIMIT
         : cfg->method == HS_METHOD_AB3 ? HS_AB3_LIMIT
                                        : HS_RK4_LIMIT;
}
static int fixed_stages(const hs_sim_config *cfg) {
  return cfg->method == HS_METHOD_HEUN ? 2 : cfg->method == HS_METHOD_AB3 ? HS_MODES_AB3 : 4;
}
/* substeps are sized for this fraction of a mode's largest stable step */
#define HS_SUBSTEP_MARGIN 0.8
#define HS_SUBSTEPS_MAX 100000
/* steps between two evaluations of the running h*lambda estimate */
#define HS_HL_EVERY 4
/* with substeps: auto, times one step may be taken again after leaving the range */
#define HS_RETRIES_MAX 8

/* The worst mode at the start: at x and with both valves fully open either way (the
 * chambers are stiffest with a port wide open), since the run will get there. */
static int scan_start(hs_sim *s, const double *x, hs_mode_result *worst) {
  const hs_model *m = s->model;
  double *xs = s->work + 3 * m->nx;
  hs_mode_result r;
  int rc = hs_modes_scan(&s->modes, x, s->u, s->work, worst, NULL, NULL);
  if (rc) return rc;
  for (int side = 1; side >= 0; --side) { /* lower, then upper */
    memcpy(xs, x, sizeof(double) * (size_t)m->nx);
    for (int i = 0; i < m->nx; ++i)
      if (!isnan(m->states[i].extreme[side])) xs[i] = m->states[i].extreme[side];
    if ((rc = hs_modes_scan(&s->modes, xs, s->u, s->work, &r, NULL, NULL))) return rc;
    if (r.h_max < worst->h_max) *worst = r;
  }
  return 0;
}

static int substeps_for(double dt, double h_max) {
  if (!(h_max < INFINITY)) return 1;
  double n = ceil(dt / (HS_SUBSTEP_MARGIN * h_max));
  return n < 1.0 ? 1 : (n > HS_SUBSTEPS_MAX ? HS_SUBSTEPS_MAX : (int)n);
}

static int too_long(const hs_sim_config *cfg, const hs_mode_result *r, double t,
                    const char *when, hs_error *err) {
  char widen[160] = "";
  if (r->friction) /* the step it needs grows in proportion to the smoothing speed */
    snprintf(widen, sizeof widen, ", widen plant.actuator%d.friction_reg_speed_rad_s (the "
             "largest stable step grows in proportion)", r->friction);
  return hs_error_set(err, HS_ESOLVER,
                      "simulation unstable at t = %.6g s%s: solver.dt_s = %g s is too long "
                      "for %s: %s has an eigenvalue of magnitude %.3g 1/s (time constant "
                      "%.3g s), the largest stable step is %.3g s; reduce solver.dt_s, set "
                      "solver.substeps: auto%s, or use solver.method: %s",
                      t, when, cfg->dt, fixed_name(cfg), r->name, r->rate, 1.0 / r->rate,
                      r->h_max, widen,
                      cfg->method == HS_METHOD_HEUN  ? "rk4 or bdf"
                      : cfg->method == HS_METHOD_AB3 ? "heun, rk4 or bdf"
                                                     : "bdf");
}

/* The divergence message (the diverged state is in s->rk.xt): the state, its range, the last good value, and the probable
 * cause (the mode the state belongs to, if the step is too long for it). */
static int diverged(hs_sim *s, const hs_sim_config *cfg, int bad, double t_bad,
                    double t_good, double h, hs_error *err) {
  const hs_model *m = s->model;
  char cause[200 + 2 * HS_MODE_NAME_LEN] = "";
  if (isfinite(s->x_prev[bad]) && hs_state_check(m, s->x_prev) < 0) {
    hs_mode_result all[HS_MODE_MAX_GROUPS + 1], worst;
    int nres = 0;
    if (hs_modes_scan(&s->modes, s->x_prev, s->u, s->work, &worst, &nres, all) == 0) {
      char mode[HS_MODE_NAME_LEN];
      hs_state_mode_name(m, bad, mode, sizeof mode);
      const hs_mode_result *own = NULL;
      for (int k = 0; k < nres; ++k)
        if (strncmp(all[k].name, mode, strlen(mode)) == 0 && all[k].h_max < h) own = &all[k];
      if (!own && worst.h_max < h) own = &worst;
      if (own)
        snprintf(cause, sizeof cause, "; probable cause: the step %g s is too long for %s "
                 "(eigenvalue %.3g 1/s, time constant %.3g s, largest stable %s step "
                 "%.3g s)", h, own->name, own->rate, 1.0 / own->rate, fixed_name(cfg),
                 own->h_max);
      else
        snprintf(cause, sizeof cause, "; at the last good state no mode of the plant needs "
                 "a shorter step than %g s (the fastest, %s, allows %.3g s)", h, worst.name,
                 worst.h_max);
    }
  }
  char range[96] = "";
  if (isfinite(s->x_prev[bad]))
    snprintf(range, sizeof range, ", outside its physical range [%g, %g]", s->lo[bad],
             s->hi[bad]);
  const char *what = "";
  if ((m->states[bad].flags & HS_STATE_PRESSURE) && s->rk.xt[bad] < 0.0)
    what = " (absolute pressure below 0: the oil cannot hold tension)";
  return hs_error_set(err, HS_EDIVERGED,
                      "simulation diverged at t = %.6g s: state %s = %g %s%s (last good "
                      "value %g %s at t = %.6g s)%s%s",
                      t_bad, m->states[bad].name, s->rk.xt[bad], m->states[bad].unit, range, s->x_prev[bad],
                      m->states[bad].unit, t_good, what, cause);
}

int hs_sim_set_continuous(hs_sim *s, const hs_continuous *c, hs_error *err) {
  if (s->rkc.k1) hs_rk4_free(&s->rkc);
  memset(&s->cont, 0, sizeof s->cont);
  if (!c || !c->fn) return HS_OK;
  if (!(c->nc >= 0 && c->nc <= HS_SIM_MAX_CTRL_STATES))
    return hs_error_set(err, HS_EINVAL, "sim: %d controller states: must be in [0, %d]", c->nc,
                        HS_SIM_MAX_CTRL_STATES);
  s->cont = *c;
  return hs_rk4_init(&s->rkc, s->model->nx + c->nc, err);
}

/* y' for continuous control: the controller at (t, y), then the plant under its u. */
static int cont_rhs(void *ctx, double t, const double *y, double *ydot) {
  hs_sim *s = ctx;
  const int nx = s->model->nx;
  int rc = s->cont.fn(s->cont.ctx, t, y, y + nx, s->u, ydot + nx);
  if (rc) return rc < 0 ? rc : -rc;
  return hs_plant_deriv(s->model, t, y, s->u, ydot, NULL);
}

/* The run loop under continuous control: classical RK4 (or Heun) on y = (x, xc),
 * the controller callback as the sampler of the sampled sensors, the same grid, bounds,
 * start check and substeps as the sampled loop. */
static int run_continuous(hs_sim *s, const hs_sim_config *cfg, double *y,
                          hs_controller_fn controller, void *cctx, hs_observer_fn observer,
                          void *octx, hs_error *err) {
  const hs_model *m = s->model;
  const long nsteps = (long)ceil(cfg->duration / cfg->dt - 1e-9);
  const double dt = cfg->dt;
  double ydot[HS_SIM_MAX_CTRL_STATES];
  int rc = s->cont.fn(s->cont.ctx, cfg->t0, y, y + m->nx, s->u, ydot);
  if (rc) return rc;
  if (cfg->step_check == 1) {
    hs_mode_result worst;
    if ((rc = scan_start(s, y, &worst)))
      return hs_error_set(err, HS_ESOLVER, "plant derivative failed (code %d) at t = 0 s", rc);
    if (worst.h_max < dt) {
      if (!cfg->substeps_auto) return too_long(cfg, &worst, cfg->t0, "", err);
      s->substeps = s->substeps_max = substeps_for(dt, worst.h_max);
    }
  }
  for (long k = 0; k < nsteps; ++k) {
    const double t = cfg->t0 + (double)k * dt;
    if (controller && k % cfg->control_every == 0) {
      double u_dummy[2] = {s->u[0], s->u[1]};
      if ((rc = controller(cctx, t, y, u_dummy))) return rc;
    }
    if (observer && k % cfg->output_every == 0) {
      if ((rc = observer(octx, t, y, s->u))) return rc;
    }
    const int ns = s->substeps;
    const double h = dt / ns;
    for (int j = 0; j < ns; ++j) {
      const double ts = t + (double)j * h;
      memcpy(s->x_prev, y, sizeof(double) * (size_t)m->nx);
      rc = cfg->method == HS_METHOD_HEUN ? hs_heun_step(&s->rkc, cont_rhs, s, ts, h, y)
                                         : hs_rk4_step(&s->rkc, cont_rhs, s, ts, h, y);
      if (rc < 0)
        return hs_error_set(err, HS_ESOLVER, "derivative or controller failed (code %d) at "
                            "t = %.6g s", rc, ts);
      int bad = hs_state_check(m, y);
      if (bad >= 0) {
        s->steps = k + 1;
        memcpy(s->rk.xt, y, sizeof(double) * (size_t)m->nx);
        return diverged(s, cfg, bad, ts + h, ts, h, err);
      }
    }
    s->steps = k + 1;
    if (ns > 1) ++s->steps_subdivided;
  }
  if (observer) {
    if ((rc = observer(octx, cfg->t0 + (double)nsteps * dt, y, s->u))) return rc;
  }
  return HS_OK;
}

/* The sampled run's start (hs_sim_run after the checks shared with continuous control):
 * the held inputs from u0, the counters reset, the substeps a continuation keeps, and
 * the start's scan of the plant's modes (step_check 1): HS_OK, or the error of a step
 * too long for a mode (or its substeps under substeps: auto). */
static int sampled_begin(hs_sim *s, const hs_sim_config *cfg, const double *x,
                         const double *u0, hs_error *err) {
  const double dt = cfg->dt;
  int rc;
  s->u[0] = u0 ? u0[0] : 0.0;
  s->u[1] = u0 ? u0[1] : 0.0;
  s->steps = 0;
  /* a continuation (step_check 3) keeps the substeps the run before it found */
  const int cont_run = cfg->step_check == 3;
  if (!cont_run || s->substeps < 1) s->substeps = 1;
  s->substeps_max = s->substeps;
  s->steps_subdivided = 0;
  s->steps_retried = 0;
  s->hlambda_max = 0.0;
  if (cfg->step_check == 1) {
    hs_mode_result worst;
    if ((rc = scan_start(s, x, &worst)))
      return hs_error_set(err, HS_ESOLVER, "plant derivative failed (code %d) at t = 0 s", rc);
    if (worst.h_max < dt) {
      if (!cfg->substeps_auto) return too_long(cfg, &worst, cfg->t0, "", err);
      s->substeps = substeps_for(dt, worst.h_max);
    }
  }
  if (!cont_run || s->substeps_base < 1) s->substeps_base = s->substeps;
  return HS_OK;
}

int hs_sim_lane_begin(hs_sim *s, const hs_sim_config *cfg, const double *x, const double *u0,
                      hs_error *err) {
  const hs_model *m = s->model;
  int rc = hs_sim_check_start(m, cfg, x, err);
  if (rc) return rc;
  if (s->cont.fn) return hs_error_set(err, HS_EINVAL, "sim: lanes: continuous control");
  s->method_used = cfg->method;
  hs_modes_set_stages(&s->modes, fixed_stages(cfg));
  s->u[2] = u0 && m->nu > 2 ? u0[2] : 0.0;
  s->u[3] = u0 && m->nu > 2 ? u0[3] : 0.0;
  return sampled_begin(s, cfg, x, u0, err);
}

/* solver.method: auto for this run (see sim.h): AB3 under sampled control where every
 * mode at the start's probes (the state and the extremes of its states) allows at least
 * dt / HS_AUTO_MARGIN in AB3's region, Heun otherwise; a continuation keeps the method
 * of the run it continues. u0: the commands held at the start. */
#define HS_AUTO_MARGIN 0.8
static hs_sim_method auto_method(hs_sim *s, const hs_sim_config *cfg, const double *x,
                                 const double *u0) {
  if (s->cont.fn) return HS_METHOD_HEUN;
  if (cfg->step_check == 3 && (s->method_used == HS_METHOD_AB3 || s->method_used == HS_METHOD_HEUN))
    return s->method_used;
  s->u[0] = u0 ? u0[0] : 0.0;
  s->u[1] = u0 ? u0[1] : 0.0;
  hs_modes_set_stages(&s->modes, HS_MODES_AB3);
  hs_mode_result worst;
  if (scan_start(s, x, &worst) == 0 && cfg->dt <= HS_AUTO_MARGIN * worst.h_max)
    return HS_METHOD_AB3;
  return HS_METHOD_HEUN;
}

/* auto: the rest of the run (and its continuations) with Heun. */
static void auto_to_heun(hs_sim *s, hs_sim_config *c, int *heun, int *ab3, double *limit) {
  c->method = HS_METHOD_HEUN;
  s->method_used = HS_METHOD_HEUN;
  s->ab_n = 0;
  *heun = 1;
  *ab3 = 0;
  *limit = fixed_limit(c);
  hs_modes_set_stages(&s->modes, fixed_stages(c));
}

/* AB3's held commands, saturated as the valves saturate them (hs_valve_saturate, inline):
 * what the history is corrected to. */
static inline __attribute__((always_inline)) void
ab3_saturate(const double *u, const double cmax[2], int nj, double c[2]) {
  for (int i = 0; i < nj; ++i) {
    const double ui = u[i], cm = cmax[i];
    c[i] = ui > cm ? cm : (ui < -cm ? -cm : ui);
  }
}

/* The watch after a check whose h*lambda estimate is hl_step: *n_hi and *n_vhi count the
 * checks running beyond the limit and far beyond it; 1 when they say the step is too
 * long for a mode (5 checks running, 20 steps, or 2 far beyond). */
static inline __attribute__((always_inline)) int
watch_fires(double hl_step, double limit, int *n_hi, int *n_vhi) {
  *n_hi = hl_step > 0.99 * limit ? *n_hi + 1 : 0;
  *n_vhi = hl_step > 1.5 * limit ? *n_vhi + 1 : 0;
  return *n_hi >= 5 || *n_vhi >= 2;
}

/* The steady state of a fixed-step run: one step per sample period's step, no substeps,
 * (AB3) a full history, nothing flagged. hs_sim_run's general loop takes any step; steady_steps takes
 * those whose outcome is the usual one with less bookkeeping (no substep loop, no retry
 * or event handling, the step inline), the same arithmetic in the same order, so the
 * same bits. A step whose outcome is not the usual one (the state flagged, a joint's stop
 * comparison changed, the running estimate beyond the limit, the history to restart, a
 * derivative failure) is undone, x back to x_prev and the history as before it, and left
 * to the general loop, which takes it again from the same state after its sample
 * (st->sampled = 1); the correction of the history to the held command, done already, is
 * idempotent. What the two loops share is in steady.
 *
 * The usual outcome is checked in the update's one pass (ab3_step_n's range check) on a
 * narrower range than the physical one (steady_range): each joint angle is also kept on
 * its side of its stops, where it was at the entry, so that a step which crosses a stop
 * (an event for the general loop) is flagged as one outside the range would be. A flag
 * is never missed; one raised without cause (an angle of -0 at a stop of +0) only sends
 * the step to the general loop, which finds nothing. */
enum { STEADY_AB3, STEADY_HEUN, STEADY_RK4 };
typedef struct steady {
  hs_controller_fn controller;
  void *cctx;
  hs_observer_fn observer;
  void *octx;
  double t_start, dt, limit;
  long nsteps, hl_k0;
  int nj, ctl_every, out_every, watch;
  int ab_row[2], ab_add[2];
  double ab_gain[2], ab_cmax[2];
  double *cap;
  /* carried both ways */
  int ctl_phase, out_phase, n_hi, n_vhi;
  int sampled; /* out: the step it stopped at has been sampled (controller and observer) */
} steady;

/* Steps k (*kp) on while the outcome is the usual one; *kp the step it stopped at (nsteps
 * at the end). Returns the controller's or the observer's non-zero code, else 0. */
static inline __attribute__((always_inline)) int
steady_steps_n(hs_sim *s, steady *st, double *restrict x, long *kp, const int meth, const int n,
               const int nj) {
  const hs_model *m = s->model;
  const double dt = st->dt, t_start = st->t_start;
  const long nsteps = st->nsteps, hl_k0 = st->hl_k0;
  int ctl_phase = st->ctl_phase, out_phase = st->out_phase, n_hi = st->n_hi, n_vhi = st->n_vhi;
  const int ctl_every = st->ctl_every, out_every = st->out_every;
  double ab_c[2] = {0.0, 0.0};
  int rc = 0, sampled = 0;
  long k = *kp;
  /* steps to the next check of the running estimate (k + hl_k0 a multiple of HS_HL_EVERY) */
  int hl_left = (int)((HS_HL_EVERY - (k + hl_k0) % HS_HL_EVERY) % HS_HL_EVERY);
  for (; k < nsteps; ++k) {
    const double t = t_start + (double)k * dt;
    if (st->controller && ctl_phase == 0 && (rc = st->controller(st->cctx, t, x, s->u))) break;
    if (st->observer && out_phase == 0 && (rc = st->observer(st->octx, t, x, s->u))) break;
    if (ctl_every > 1 && ++ctl_phase == ctl_every) ctl_phase = 0; /* 0 at ctl_every 1 */
    if (++out_phase == out_every) out_phase = 0;
    const int want_hl = st->watch && hl_left == 0;
    hl_left = hl_left == 0 ? HS_HL_EVERY - 1 : hl_left - 1;
    sampled = 1;
    int flagged;
    double hl;
    if (meth == STEADY_AB3) {
      if (m->arm.p.payload_mass != s->ab_payload) break; /* the history restarts */
      ab3_saturate(s->u, st->ab_cmax, nj, ab_c);
      ab3_correct(s, nj, ab_c, st->ab_row, st->ab_gain, st->ab_add);
      if (s->ab_n != 2) break;
      if (ab3_step_n(s, t, dt, x, &flagged, &hl, want_hl, st->cap, n, s->ab_f[0], s->ab_f[1],
                     s->ab_f[2], s->ab_dx, s->ab_dx_new, s->x_prev, s->w, s->lo_steady,
                     s->hi_steady))
        break; /* x untouched: the general loop reports the failure */
    } else if (plant_step_n(s, t, dt, x, &flagged, &hl, want_hl, meth == STEADY_HEUN, st->cap, n,
                            s->rk.k1, s->rk.k2, s->rk.k3, s->rk.k4, s->rk.xt, s->x_prev, s->w,
                            s->lo_steady, s->hi_steady)) {
      break; /* as above */
    }
    int usual = !flagged;
    int hi = n_hi, vhi = n_vhi;
    double hl_step = 0.0;
    if (want_hl) {
      if (hl > hl_step) hl_step = hl;
      usual &= !watch_fires(hl_step, st->limit, &hi, &vhi);
    }
    if (!usual) {
      memcpy(x, s->x_prev, sizeof(double) * (size_t)n);
      break;
    }
    /* kept */
    if (meth == STEADY_AB3) {
      ab3_swap_dx(s);
      ab3_turn(s, ab_c);
    }
    if (st->cap) s->q_supply_new = 1;
    sampled = 0;
    if (want_hl) {
      if (hl_step > s->hlambda_max) s->hlambda_max = hl_step;
      n_hi = hi;
      n_vhi = vhi;
    }
  }
  *kp = k;
  s->steps = k; /* the steps before k are taken */
  st->sampled = sampled;
  st->ctl_phase = ctl_phase;
  st->out_phase = out_phase;
  st->n_hi = n_hi;
  st->n_vhi = n_vhi;
  return rc;
}

/* steady_steps_n for each method and the built-in plants' state counts (as plant_step). */
#define HS_STEADY_NJ(M)                                                                     \
  do {                                                                                      \
    if (st->nj == 1) {                                                                      \
      if (n == 7) return steady_steps_n(s, st, x, kp, M, 7, 1);                             \
      if (n == 8) return steady_steps_n(s, st, x, kp, M, 8, 1);                             \
      return steady_steps_n(s, st, x, kp, M, n, 1);                                         \
    }                                                                                       \
    if (n == 14) return steady_steps_n(s, st, x, kp, M, 14, st->nj);                        \
    if (n == 20) return steady_steps_n(s, st, x, kp, M, 20, st->nj);                        \
    return steady_steps_n(s, st, x, kp, M, n, st->nj);                                      \
  } while (0)
HS_CLONE_AVX2 HS_NO_MEMCPY_IDIOM
static int steady_steps(hs_sim *s, steady *st, double *restrict x, long *kp, int meth) {
  const int n = s->rk.n;
  if (meth == STEADY_AB3) HS_STEADY_NJ(STEADY_AB3);
  if (meth == STEADY_HEUN) HS_STEADY_NJ(STEADY_HEUN);
  HS_STEADY_NJ(STEADY_RK4);
}
#undef HS_STEADY_NJ

/* The range of the steady steps (see steady): the physical one, and with the events
 * checked (scan) each joint angle on the side of its stops in_stop says: within
 * [angle_min, angle_max] (0), above angle_max (+1) or below angle_min (-1). A state
 * outside it is, for joint i, one with (th > max) - (th < min) != in_stop[i], the
 * general loop's event test. */
static void steady_range(hs_sim *s, int scan, const int in_stop[2]) {
  const hs_model *m = s->model;
  const size_t n = sizeof(double) * (size_t)m->nx;
  memcpy(s->lo_steady, s->lo, n);
  memcpy(s->hi_steady, s->hi, n);
  for (int i = 0; i < m->njoints && scan; ++i) {
    const int j = m->off_theta[i];
    const double th_min = m->actuator[i].p.angle_min, th_max = m->actuator[i].p.angle_max;
    double lo = th_min, hi = th_max; /* between the stops */
    if (in_stop[i] > 0) lo = nextafter(th_max, INFINITY), hi = INFINITY;
    else if (in_stop[i] < 0) lo = -INFINITY, hi = nextafter(th_min, -INFINITY);
    if (lo > s->lo_steady[j]) s->lo_steady[j] = lo;
    if (hi < s->hi_steady[j]) s->hi_steady[j] = hi;
  }
}

int hs_sim_run(hs_sim *s, const hs_sim_config *cfg, double *x, const double *u0,
               hs_controller_fn controller, void *cctx, hs_observer_fn observer, void *octx,
               hs_error *err) {
  const hs_model *m = s->model;
  int bad, rc0 = hs_sim_check_start(m, cfg, x, err);
  if (rc0) return rc0;
  /* auto: the run's configuration with the method it steps with (cfg points to it from
   * here on); is_auto lets a mode that outgrows AB3's region move the run to Heun */
  hs_sim_config cfg_auto;
  const int is_auto = cfg->method == HS_METHOD_AUTO;
  if (is_auto) {
    cfg_auto = *cfg;
    cfg_auto.method = auto_method(s, cfg, x, u0);
    cfg = &cfg_auto;
  }
  s->method_used = cfg->method;
  int heun = cfg->method == HS_METHOD_HEUN, ab3 = cfg->method == HS_METHOD_AB3;
  double limit = fixed_limit(cfg);
  hs_modes_set_stages(&s->modes, fixed_stages(cfg));
  /* an end-effector force input (nu = 4) is held from u0 for the whole run */
  s->u[2] = u0 && m->nu > 2 ? u0[2] : 0.0;
  s->u[3] = u0 && m->nu > 2 ? u0[3] : 0.0;
  if (s->cont.fn) {
    if (ab3)
      return hs_error_set(err, HS_EINVAL, "solver.method: ab3 steps sampled control only (its "
                          "history is corrected for the held command): under continuous "
                          "control use heun or rk4");
    s->steps = 0;
    if (cfg->step_check != 3 || s->substeps < 1) s->substeps = 1;
    s->substeps_max = s->substeps;
    s->steps_subdivided = 0;
    s->hlambda_max = 0.0;
    return run_continuous(s, cfg, x, controller, cctx, observer, octx, err);
  }
  const long nsteps = (long)ceil(cfg->duration / cfg->dt - 1e-9);
  const double dt = cfg->dt;
  int rc;
  if ((rc = sampled_begin(s, cfg, x, u0, err))) return rc;
  const int cont_run = cfg->step_check == 3;
  /* what the steps read of the model and the configuration, in locals: the controller and
   * the observer are called through pointers, after which everything behind a pointer
   * would be read again */
  const int nj = m->njoints, sub_auto = cfg->substeps_auto;
  const int ctl_every = cfg->control_every, out_every = cfg->output_every;
  const double t_start = cfg->t0;
  int in_stop[2] = {hs_joint_in_stop(m, x, 0), hs_joint_in_stop(m, x, 1)};
  const int th_idx[2] = {m->off_theta[0], m->off_theta[1]};
  const double th_min[2] = {m->actuator[0].p.angle_min, m->actuator[1].p.angle_min};
  const double th_max[2] = {m->actuator[0].p.angle_max, m->actuator[1].p.angle_max};
  /* scan: the events' mode checks (and substeps: auto's); the start's only with 1 */
  const int scan = cfg->step_check == 1 || cont_run;
  const int watch = cfg->step_check >= 1 && cfg->step_check <= 3;
  const int ns_base = s->substeps_base;
  /* consecutive checks with h lambda beyond the limit, and the checks' phase: a
   * continuation carries on those of the run before it */
  int n_hi = cont_run ? s->n_hi : 0, n_vhi = cont_run ? s->n_vhi : 0;
  const long hl_k0 = cont_run ? s->hl_phase : 0;
  /* k % control_every and k % output_every, counted (two 64-bit divisions a step) */
  int ctl_phase = 0, out_phase = 0;
  /* AB3: how each valve's command enters the derivative (the history's correction), and
   * whether the history of the run before it still holds: a continuation from the state
   * it ended at, under the same force input, the same payload (the step is checked at
   * every step) */
  int ab_row[2] = {0, 0}, ab_add[2] = {0, 0};
  double ab_gain[2] = {0.0, 0.0}, ab_c[2] = {0.0, 0.0};
  const double ab_cmax[2] = {m->valve[0].command_max, m->valve[1].command_max};
  if (ab3) {
    for (int i = 0; i < m->njoints; ++i)
      ab_add[i] = hs_plant_command_gain(m, i, &ab_row[i], &ab_gain[i]);
    if (!(cont_run && s->ab_n > 0 && s->ab_force[0] == s->u[2] && s->ab_force[1] == s->u[3] &&
          memcmp(x, s->ab_xend, sizeof(double) * (size_t)m->nx) == 0))
      s->ab_n = 0;
  } else {
    s->ab_n = 0;
  }
  /* the difference pair that gave the last h*lambda estimate (the mode's name) */
  const double *est_a = NULL, *est_b = NULL;
  /* capture_supply: every step begins at a sample (a controller at every step) */
  double *const cap = s->capture_supply && controller && cfg->control_every == 1 ? &s->q_supply : NULL;
  steady sty = {.controller = controller, .cctx = cctx, .observer = observer, .octx = octx,
               .t_start = t_start, .dt = dt, .nsteps = nsteps, .hl_k0 = hl_k0, .nj = nj,
               .ctl_every = ctl_every, .out_every = out_every, .watch = watch,
               .cap = cap};
  for (int i = 0; i < 2; ++i) {
    sty.ab_row[i] = ab_row[i], sty.ab_add[i] = ab_add[i], sty.ab_gain[i] = ab_gain[i];
    sty.ab_cmax[i] = ab_cmax[i];
  }
  for (long k = 0; k < nsteps; ++k) {
    int sampled = 0;
    if (s->substeps == 1 && (!ab3 || (s->ab_n == 2 && s->ab_h == dt)) && !s->general_only) {
      sty.limit = limit;
      steady_range(s, scan, in_stop);
      sty.ctl_phase = ctl_phase, sty.out_phase = out_phase, sty.n_hi = n_hi, sty.n_vhi = n_vhi;
      rc = steady_steps(s, &sty, x, &k, ab3 ? STEADY_AB3 : heun ? STEADY_HEUN : STEADY_RK4);
      ctl_phase = sty.ctl_phase, out_phase = sty.out_phase, n_hi = sty.n_hi, n_vhi = sty.n_vhi;
      if (rc) return rc;
      if (k == nsteps) break;
      sampled = sty.sampled;
    }
    /* t from the step count, not by accumulation: no drift over 1e5+ steps */
    double t = t_start + (double)k * dt;
    if (!sampled) {
      if (controller && ctl_phase == 0) {
        if ((rc = controller(cctx, t, x, s->u))) return rc;
      }
      if (observer && out_phase == 0) {
        if ((rc = observer(octx, t, x, s->u))) return rc;
      }
      if (++ctl_phase == ctl_every) ctl_phase = 0;
      if (++out_phase == out_every) out_phase = 0;
    }
    if (ab3) ab3_saturate(s->u, ab_cmax, nj, ab_c);
    int ns = s->substeps, retries = 0;
    double h = ns == 1 ? dt : dt / ns, t0 = t; /* t0: where the substeps in force began */
    double hl = 0.0, hl_step = 0.0, ts = t;
    /* the h*lambda estimate every HS_HL_EVERY-th step (and every substep): a growing
     * mode stays dominant from one step to the next */
    const int want_hl = watch && (ns > 1 || (k + hl_k0) % HS_HL_EVERY == 0);
    for (int j = 0; j < ns; ++j) {
      ts = j == 0 ? t0 : t0 + (double)j * h;
      int flagged = 1; /* the full check, unless plant_step completes the step */
      /* the flow the supply delivers at the sampled state, from its first stage */
      double *cap_j = j == 0 && retries == 0 ? cap : NULL;
      if (!ab3) {
        rc = plant_step(s, ts, h, x, &flagged, &hl, want_hl, heun, cap_j);
        if (want_hl) est_a = heun ? s->rk.k2 : s->rk.k4, est_b = heun ? s->rk.k1 : s->rk.k3;
      } else {
        /* a history for another step or payload is restarted */
        if (s->ab_n > 0 && (h != s->ab_h || m->arm.p.payload_mass != s->ab_payload)) s->ab_n = 0;
        if (s->ab_n == 2) {
          if (nj == 1) ab3_correct(s, 1, ab_c, ab_row, ab_gain, ab_add); /* the rig */
          else ab3_correct(s, nj, ab_c, ab_row, ab_gain, ab_add);
        }
        if (s->ab_n == 2) {
          rc = ab3_step(s, ts, h, x, &flagged, &hl, want_hl, cap_j);
          if (want_hl) est_a = s->ab_f[0], est_b = s->ab_f[1];
          if (rc == 0) ab3_swap_dx(s);
        } else { /* the start (and a restart): RK4, whose k1 is f_n */
          rc = plant_step(s, ts, h, x, &flagged, &hl, want_hl, 0, cap_j);
          if (want_hl) est_a = s->rk.k4, est_b = s->rk.k3;
          if (rc == 0) {
            memcpy(s->ab_f[0], s->rk.k1, sizeof(double) * (size_t)m->nx);
            for (int i = 0; i < m->nx; ++i) s->ab_dx[i] = x[i] - s->x_prev[i];
          }
        }
        if (rc == 0) {
          ab3_turn(s, ab_c);
          if (s->ab_n < 2) { /* a full history was checked against both above */
            ++s->ab_n;
            s->ab_h = h;
            s->ab_payload = m->arm.p.payload_mass;
          }
        }
      }
      if (rc < 0)
        return hs_error_set(err, HS_ESOLVER, "plant derivative failed (code %d) at t = %.6g s",
                            rc, ts);
      if (cap_j) s->q_supply_new = 1;
      /* exactly hs_state_check: its two scans were done by plant_step */
      bad = flagged ? hs_state_check(m, x) : -1;
      /* With substeps: auto a substep is taken again, from the last good state, when it
       * left the physical range (a stiffness that rose within it, faster than the
       * running estimate looks: a chamber emptying as a joint leaves its stop) or when
       * a joint entered its end stop in it and the engaged stop needs a shorter step
       * (the substep that enters the stop's damper at the old step would bounce the
       * joint off it): the rest of the step in at least twice as many substeps and as
       * many as the modes need. */
      double h_need = INFINITY;
      int redo = bad >= 0;
      if (!redo && scan && sub_auto)
        for (int i = 0; i < nj; ++i) {
          const double th = x[th_idx[i]];
          if ((th > th_max[i]) - (th < th_min[i]) == in_stop[i]) continue;
          const int st = hs_joint_in_stop(m, x, i);
          if (st == 0 || st == in_stop[i]) continue;
          hs_mode_result worst;
          if (hs_modes_scan(&s->modes, x, s->u, s->work, &worst, NULL, NULL)) continue;
          if (worst.h_max < h) {
            redo = 1;
            h_need = fmin(h_need, worst.h_max);
          } else {
            in_stop[i] = st; /* the step suits the engaged stop: the event is handled */
            s->ab_n = 0;
          }
        }
      if (redo && cfg->substeps_auto && retries < HS_RETRIES_MAX && ns < HS_SUBSTEPS_MAX) {
        const double left = t + dt - ts;
        s->ab_n = 0; /* from the last good state again, at another step */
        int want = 2 * (ns - j);
        memcpy(x, s->x_prev, sizeof(double) * (size_t)m->nx);
        hs_mode_result worst;
        if (bad >= 0 && hs_modes_scan(&s->modes, x, s->u, s->work, &worst, NULL, NULL) == 0)
          h_need = worst.h_max;
        const int need = substeps_for(left, h_need);
        if (need > want) want = need;
        if (want > HS_SUBSTEPS_MAX) want = HS_SUBSTEPS_MAX;
        t0 = ts;
        ns = want;
        h = left / want;
        j = -1;
        ++retries;
        const int per_step = (int)fmin((double)HS_SUBSTEPS_MAX, ceil(dt / h - 1e-9));
        if (per_step > s->substeps) s->substeps = per_step;
        ++s->steps_retried;
        continue;
      }
      if (bad >= 0) {
        s->steps = k + 1;
        memcpy(s->rk.xt, x, sizeof(double) * (size_t)m->nx);
        return diverged(s, cfg, bad, ts + h, ts, h, err);
      }
      if (hl > hl_step) hl_step = hl;
    }
    s->steps = k + 1;
    if (ns > 1) ++s->steps_subdivided;
    if (!want_hl) goto events;
    if (hl_step > s->hlambda_max) s->hlambda_max = hl_step;
    const int fires = watch_fires(hl_step, limit, &n_hi, &n_vhi);
    if (fires && is_auto && ab3) {
      /* auto: a mode has outgrown AB3's region; Heun's is larger */
      auto_to_heun(s, &cfg_auto, &heun, &ab3, &limit);
      n_hi = n_vhi = 0;
    } else if (fires) {
      if (cfg->substeps_auto && ns < HS_SUBSTEPS_MAX) {
        int want = (int)fmin((double)HS_SUBSTEPS_MAX, ceil(ns * hl_step / (HS_SUBSTEP_MARGIN * limit)));
        s->substeps = want > ns ? want : ns + 1;
        n_hi = n_vhi = 0;
      } else {
        /* the state that dominates the last two stages' difference names the mode */
        const double *ka = est_a, *kb = est_b;
        int arg = 0;
        double best = -1.0;
        for (int i = 0; i < m->nx; ++i) {
          double d = fabs(s->w[i] * (ka[i] - kb[i]));
          if (d > best) {
            best = d;
            arg = i;
          }
        }
        char mode[HS_MODE_NAME_LEN];
        hs_state_mode_name(m, arg, mode, sizeof mode);
        const double rate = hl_step / h;
        return hs_error_set(err, HS_EDIVERGED,
                            "simulation unstable at t = %.6g s: the running estimate of "
                            "h*lambda is %.3g at %d checks running, beyond %s's limit %.3g; the "
                            "growing mode is in %s (state %s): eigenvalue ~%.3g 1/s, time "
                            "constant %.3g s, largest stable step ~%.3g s; reduce "
                            "solver.dt_s, set solver.substeps: auto, or use "
                            "solver.method: bdf",
                            ts + h, hl_step, n_hi > n_vhi ? n_hi : n_vhi, fixed_name(cfg), limit,
                            mode, m->states[arg].name, rate, 1.0 / rate, limit / rate);
      }
    }
  events:
    /* events: a joint reaching or leaving its stop changes its fastest mode (the
     * comparisons inline; hs_joint_in_stop only when one may have changed) */
    for (int i = 0; i < nj && scan; ++i) {
      const double th = x[th_idx[i]];
      if ((th > th_max[i]) - (th < th_min[i]) == in_stop[i]) continue;
      int st = hs_joint_in_stop(m, x, i);
      if (st == in_stop[i]) continue;
      in_stop[i] = st;
      s->ab_n = 0; /* the stop's force engages or lets go: AB3 restarts past it */
      hs_mode_result worst;
      if (hs_modes_scan(&s->modes, x, s->u, s->work, &worst, NULL, NULL)) continue;
      if (worst.h_max < h && is_auto && ab3) { /* auto: Heun's region, before substeps */
        auto_to_heun(s, &cfg_auto, &heun, &ab3, &limit);
        if (hs_modes_scan(&s->modes, x, s->u, s->work, &worst, NULL, NULL)) continue;
      }
      if (worst.h_max < h || (cfg->substeps_auto && !st)) {
        if (!cfg->substeps_auto) {
          char when[64];
          snprintf(when, sizeof when, ", when joint %d reached its end stop", i + 1);
          return too_long(cfg, &worst, ts + h, when, err);
        }
        int want = substeps_for(dt, worst.h_max);
        /* on release the stop's demand goes, never below what the start needed */
        if (st) s->substeps = want > s->substeps ? want : s->substeps;
        else s->substeps = want > ns_base ? want : ns_base;
      }
    }
    if (s->substeps > s->substeps_max) s->substeps_max = s->substeps;
  }
  s->n_hi = n_hi;
  s->n_vhi = n_vhi;
  s->hl_phase = (hl_k0 + nsteps) % HS_HL_EVERY;
  if (ab3) { /* what a continuation checks its history against */
    memcpy(s->ab_xend, x, sizeof(double) * (size_t)m->nx);
    s->ab_force[0] = s->u[2];
    s->ab_force[1] = s->u[3];
  }
  /* the final state is always observed, also when the duration is not a whole number of
   * output intervals (the last interval is then shorter) */
  if (observer) {
    if ((rc = observer(octx, cfg->t0 + (double)nsteps * dt, x, s->u))) return rc;
  }
  return HS_OK;
}

int hs_sim_steps_per(double period, double dt, const char *key, long *out, hs_error *err) {
  double r = period / dt;
  double n = floor(r + 0.5);
  if (!(n >= 1.0) || fabs(r - n) > 1e-6 * n || n > 2e9)
    return hs_error_set(err, HS_EINVAL,
                        "%s = %g s: must be a positive integer multiple of solver.dt_s = %g s",
                        key, period, dt);
  *out = (long)n;
  return HS_OK;
}
