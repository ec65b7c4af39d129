/* Several experiments integrated at once, one per SIMD lane (include/hscara/ensemble.h):
 * the lanes' plant step in ensemble_kernel.h, compiled here for AVX2 and AVX-512 and
 * chosen at run time; the run loop around it (run.c hs_sim_run's, for a run in one
 * piece with no substeps), the callbacks each case's own. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "ensemble.h"
#include "hscara/plant.h"
#include "system.h"

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__)) && \
    !defined(HS_TEST_EXTRA_VALVE_STATE)
#define HS_HAVE_LANES 1
#include <immintrin.h>
#endif

#ifdef HS_HAVE_LANES
/* actuator.c's friction beyond the viscous term, for the lanes that have it */
static double hs_lane_friction_add(const hs_actuator_params *p, double omega, double t_f) {
  double level = p->coulomb;
  if (p->stiction > p->coulomb) {
    double r = omega / p->stribeck_speed;
    level += (p->stiction - p->coulomb) * exp(-r * r);
  }
  return t_f + level * tanh(omega / p->friction_reg_speed);
}

#define LW 4
#define LSUF _avx2
#define LTARGET __attribute__((target("avx2")))
#define LSQRT(a) ((hs_vd4)_mm256_sqrt_pd((__m256d)(a)))
#include "ensemble_kernel.h"
#undef LW
#undef LSUF
#undef LTARGET
#undef LSQRT
#define LW 8
#define LSUF _avx512
#define LTARGET __attribute__((target("avx512f")))
#define LSQRT(a) ((hs_vd8)_mm512_sqrt_pd((__m512d)(a)))
#include "ensemble_kernel.h"
#undef LW
#undef LSUF
#undef LTARGET
#undef LSQRT
#endif

static int cpu_has(int width) {
#ifdef HS_HAVE_LANES
  __builtin_cpu_init();
  if (width == 8) return __builtin_cpu_supports("avx512f");
  if (width == 4) return __builtin_cpu_supports("avx2");
#endif
  return width == 1;
}

int hs_lanes_choose(int lanes, int *width, const char **isa, hs_error *err) {
  static const char *const names[9] = {NULL, "scalar", NULL, NULL, "avx2",
                                       NULL, NULL,     NULL, "avx512"};
  *width = 1;
  *isa = "scalar";
  if (lanes != 0 && lanes != 1 && lanes != 4 && lanes != 8)
    return hs_error_set(err, HS_EINVAL, "lanes = %d: must be auto (0), 1, 4 or 8", lanes);
  int cap = 8;
  const char *env = getenv("HSCARA_ISA");
  if (env && *env) {
    if (strcmp(env, "scalar") == 0) cap = 1;
    else if (strcmp(env, "avx2") == 0) cap = 4;
    else if (strcmp(env, "avx512") == 0) cap = 8;
    else
      return hs_error_set(err, HS_EINVAL, "environment HSCARA_ISA = \"%.40s\": must be scalar, "
                          "avx2 or avx512", env);
  }
  if (lanes > 1 && !cpu_has(lanes))
    return hs_error_set(err, HS_EINVAL, "lanes = %d: this CPU has no %s", lanes,
                        lanes == 8 ? "AVX-512F" : "AVX2");
  int w = lanes;
  if (w == 0) w = cpu_has(8) ? 8 : (cpu_has(4) ? 4 : 1);
  if (w > cap) w = cap;
  if (w > 1 && !cpu_has(w)) w = 1;
  *width = w;
  *isa = names[w];
  return HS_OK;
}

/* The one-joint rig in the lane kernel's layout, and a run loop the lanes follow. */
static int eligible(const hs_lane_parts *lp, const hs_model *m) {
#ifndef HS_HAVE_LANES
  (void)lp, (void)m;
  return 0;
#else
  const hs_valve *v = &m->valve[0];
  const hs_sim_config *c = lp->cfg;
  return m->nx == HS_LANE_NX && m->njoints == 1 && m->nq == 1 && !m->compliant &&
         m->off_supply < 0 && m->load.count == 0 && m->nu == 2 && m->off_theta[0] == LX_TH &&
         m->off_omega[0] == LX_OM && m->off_pa[0] == LX_PA && m->off_pb[0] == LX_PB &&
         m->off_valve[0] == LX_COIL && v->p.coil_mode == HS_COIL_VOLTAGE && v->has_coil_state &&
         v->off_coil == 0 && v->off_spool == 1 && v->off_spool_rate == 2 &&
         v->p.spool_order == HS_SPOOL_SECOND && m->j_locked > 0.0 &&
         (c->method == HS_METHOD_RK4 || c->method == HS_METHOD_HEUN) && c->step_check == 1 &&
         c->t0 == 0.0 && lp->controller && lp->observer;
#endif
}

int hs_lanes_params_eligible(const hs_experiment_params *p) {
#ifndef HS_HAVE_LANES
  (void)p;
  return 0;
#else
  if (!(p->solver.method == HS_METHOD_RK4 || p->solver.method == HS_METHOD_HEUN) ||
      p->control.evaluation != HS_EVAL_SAMPLED || p->traj.kind == HS_TRAJ_CYCLE)
    return 0;
  hs_model *m = NULL;
  hs_error err = {0};
  if (hs_model_create(&p->plant, &m, &err) != HS_OK) return 0;
  const hs_valve *v = &m->valve[0];
  const int ok = m->nx == HS_LANE_NX && m->njoints == 1 && m->nq == 1 && !m->compliant &&
                 m->off_supply < 0 && v->p.coil_mode == HS_COIL_VOLTAGE &&
                 v->p.spool_order == HS_SPOOL_SECOND;
  hs_model_free(&m);
  return ok;
#endif
}

/* Runs in the same group must share the time grid and the method. */
static int same_grid(const hs_sim_config *a, const hs_sim_config *b) {
  return a->dt == b->dt && a->duration == b->duration && a->control_every == b->control_every &&
         a->output_every == b->output_every && a->method == b->method;
}

static void fill_consts(hs_lane_consts *c, int l, const hs_model *m, const hs_sim *s) {
  const hs_valve *v = &m->valve[0];
  const hs_actuator *a = &m->actuator[0];
  const hs_fluid *f = &m->fluid;
  c->cmax[l] = v->command_max;
  c->coil_r[l] = v->p.coil_resistance;
  c->coil_l[l] = v->p.coil_inductance;
  c->rated_i[l] = v->p.rated_current;
  c->wn2[l] = v->spool_wn2;
  c->two_zw[l] = v->spool_2zw;
  c->rate_lim[l] = v->p.spool_rate_limit;
  c->k_land[l] = v->k_land;
  c->xu[l] = v->p.underlap;
  c->ptr[l] = v->p.transition_dp;
  c->lam[l] = v->orifice_lam;
  c->ps[l] = m->p_supply;
  c->pt[l] = m->p_tank;
  c->D[l] = a->p.displacement;
  c->dead[l] = a->p.dead_volume;
  c->amin[l] = a->p.angle_min;
  c->amax[l] = a->p.angle_max;
  c->vmin[l] = a->v_min;
  c->leak_lam[l] = a->p.leak_laminar;
  c->k_leak[l] = a->k_leak;
  c->leak_tr[l] = a->p.leak_transition_dp;
  c->crack[l] = a->p.relief_crack_dp;
  c->relief_gain[l] = a->p.relief_gain;
  c->viscous[l] = a->p.viscous;
  c->stop_k[l] = a->p.stop_stiffness;
  c->stop_c[l] = a->p.stop_damping;
  c->beta[l] = f->p.bulk_modulus;
  c->air_ratio[l] = f->air_ratio_ref;
  c->inv_n[l] = f->inv_n;
  c->r0p0[l] = f->r0p0;
  c->air_ref[l] = f->p.air_ref_pressure;
  c->beta_over_n[l] = f->beta_over_n;
  c->j[l] = m->j_locked;
  for (int i = 0; i < HS_LANE_NX; ++i) {
    c->lo[i][l] = s->lo[i];
    c->hi[i][l] = s->hi[i];
    c->w[i][l] = s->w[i];
  }
  c->act[l] = &a->p;
  const unsigned bit = 1u << l;
  c->fric_mask &= ~bit;
  c->pow_mask &= ~bit;
  if (a->p.coulomb > 0.0 || a->p.stiction > 0.0) c->fric_mask |= bit;
  if (f->air_ratio_ref > 0.0 && f->inv_n != 1.0) c->pow_mask |= bit;
}

static hs_lane_step_fn step_for(int width) {
#ifdef HS_HAVE_LANES
  if (width == 8) return step_avx512;
  if (width == 4) return step_avx2;
#endif
  (void)width;
  return NULL;
}

hs_lane_deriv_fn hs_lane_deriv_for(int width);
hs_lane_deriv_fn hs_lane_deriv_for(int width) {
#ifdef HS_HAVE_LANES
  if (width == 8) return deriv_avx512;
  if (width == 4) return deriv_avx2;
#endif
  (void)width;
  return NULL;
}

void hs_lane_consts_fill(hs_lane_consts *c, int l, const hs_model *m, const hs_sim *s);
void hs_lane_consts_fill(hs_lane_consts *c, int l, const hs_model *m, const hs_sim *s) {
  fill_consts(c, l, m, s);
}

/* A group of up to width runs (lanes[0..n-1], indices into e), begun and eligible, on one
 * grid: stepped together. A lane that fails or meets an event is marked in *left. */
static void run_group(hs_experiment **e, hs_lane_parts *lp, const int *lanes, int n, int width,
                      int *rc, hs_error *err, unsigned *left) {
  hs_lane_consts *c = calloc(1, sizeof *c);
  hs_lane_state *st = calloc(1, sizeof *st);
  if (!c || !st) {
    free(c);
    free(st);
    *left = (1u << n) - 1u; /* each alone, then */
    return;
  }
  const hs_lane_step_fn step = step_for(width);
  const hs_sim_config *cfg = lp[lanes[0]].cfg;
  const int heun = cfg->method == HS_METHOD_HEUN;
  const double limit = heun ? 2.0 : 2.785; /* run.c HS_HEUN_LIMIT, HS_RK4_LIMIT */
  const long nsteps = (long)ceil(cfg->duration / cfg->dt - 1e-9);
  const double dt = cfg->dt;
  unsigned live = 0;
  for (int l = 0; l < width; ++l) {
    const int j = lanes[l < n ? l : 0]; /* the spare lanes repeat the first run, unused */
    fill_consts(c, l, hs_experiment_model(e[j]), lp[j].sim);
    for (int i = 0; i < HS_LANE_NX; ++i) st->x[i][l] = lp[j].x[i];
    st->u[l] = lp[j].sim->u[0];
    if (l < n) live |= 1u << l;
  }
  /* the spare lanes compute nothing that matters: no libm calls for them */
  const unsigned used = (1u << n) - 1u;
  c->fric_mask &= used;
  c->pow_mask &= used;
  *left = 0;
  for (long k = 0; k < nsteps && live; ++k) {
    const double t = cfg->t0 + (double)k * dt;
    const int ctl = k % cfg->control_every == 0, obs = k % cfg->output_every == 0;
    for (int l = 0; l < n && (ctl || obs); ++l) {
      if (!(live >> l & 1u)) continue;
      const hs_lane_parts *p = &lp[lanes[l]];
      for (int i = 0; i < HS_LANE_NX; ++i) p->x[i] = st->x[i][l];
      int r = 0;
      if (ctl) r = p->controller(p->ctx, t, p->x, p->sim->u);
      if (!r && obs) r = p->observer(p->ctx, t, p->x, p->sim->u);
      if (r) { /* the callback's code, as hs_sim_run returns it */
        rc[lanes[l]] = r;
        live &= ~(1u << l);
        continue;
      }
      st->u[l] = p->sim->u[0];
    }
    const int want_hl = k % 4 == 0; /* run.c HS_HL_EVERY, from a checked start */
    const unsigned bad = step(c, st, dt, heun, want_hl);
    for (int l = 0; l < n; ++l) {
      if (!(live >> l & 1u)) continue;
      const double th = st->x[LX_TH][l];
      int out = (bad >> l & 1u) || th > c->amax[l] || th < c->amin[l];
      hs_sim *s = lp[lanes[l]].sim;
      if (!out && want_hl) {
        const double hl = st->hl[l] > 0.0 ? st->hl[l] : 0.0;
        if (hl > s->hlambda_max) s->hlambda_max = hl;
        out = hl > 0.99 * limit; /* the watch may act: the run loop's business */
      }
      if (out) {
        *left |= 1u << l;
        live &= ~(1u << l);
        continue;
      }
      s->steps = k + 1;
    }
  }
  for (int l = 0; l < n; ++l) {
    if (!(live >> l & 1u)) continue;
    const int j = lanes[l];
    hs_lane_parts *p = &lp[j];
    for (int i = 0; i < HS_LANE_NX; ++i) {
      p->x[i] = st->x[i][l];
      p->sim->x_prev[i] = st->x_prev[i][l];
    }
    hs_sim *s = p->sim;
    s->n_hi = s->n_vhi = 0;
    s->hl_phase = nsteps % 4;
    int r = p->observer(p->ctx, cfg->t0 + (double)nsteps * dt, p->x, s->u);
    rc[j] = r;
    if (r == HS_OK) hs_experiment_lane_end(e[j]);
  }
  (void)err;
  free(c);
  free(st);
}

void hs_experiment_run_lanes(hs_experiment **e, int n, int width, int *rc, hs_error *err,
                             hs_lanes_stats *stats) {
  hs_lanes_stats dummy;
  hs_lanes_stats *sts = stats ? stats : &dummy;
  memset(sts, 0, sizeof *sts);
  hs_lane_parts *lp = calloc((size_t)(n > 0 ? n : 1), sizeof *lp);
  unsigned char *mode = calloc((size_t)(n > 0 ? n : 1), 1); /* 0 alone, 1 lanes, 2 done */
  if (!lp || !mode) width = 1;
  if (!step_for(width)) width = 1;
  for (int i = 0; i < n && width > 1; ++i) {
    rc[i] = HS_OK;
    if (!hs_experiment_lane_begin(e[i], &lp[i]) || !eligible(&lp[i], hs_experiment_model(e[i])))
      continue;
    const double u0[2] = {0.0, 0.0};
    int r = hs_sim_lane_begin(lp[i].sim, lp[i].cfg, lp[i].x, u0, &err[i]);
    if (r) { /* the start's error is the run's */
      rc[i] = r;
      mode[i] = 2;
      ++sts->alone;
      continue;
    }
    if (lp[i].sim->substeps != 1 || hs_joint_in_stop(lp[i].sim->model, lp[i].x, 0)) continue;
    mode[i] = 1;
  }
  /* groups of up to width runs on one grid, in the order given */
  int *group = malloc(sizeof(int) * (size_t)(width > 1 ? width : 1));
  for (int i = 0; i < n && group && mode; ++i) {
    if (mode[i] != 1) continue;
    int g = 0;
    for (int j = i; j < n && g < width; ++j)
      if (mode[j] == 1 && same_grid(lp[j].cfg, lp[i].cfg)) {
        group[g++] = j;
        mode[j] = 2;
      }
    unsigned left = 0;
    run_group(e, lp, group, g, width, rc, err, &left);
    for (int l = 0; l < g; ++l)
      if (left >> l & 1u) {
        mode[group[l]] = 0;
        ++sts->left;
      } else {
        ++sts->in_lanes;
      }
  }
  free(group);
  int ran_alone = 0;
  for (int i = 0; i < n; ++i) {
    if (mode && mode[i] == 2) continue;
    ++ran_alone;
    rc[i] = hs_experiment_run(e[i], &err[i]);
  }
  sts->alone += ran_alone - sts->left;
  free(lp);
  free(mode);
}
