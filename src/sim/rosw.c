/* Rosenbrock-W integrator ROS34PW2 with step control and dense output (sim.h).
 *
 * The method: Rang & Angermann, "New Rosenbrock W-methods of order 3 for partial
 * differential algebraic equations of index 1", BIT Numer. Math. 45 (2005) 761-787,
 * method ROS34PW2: four stages, order 3 with an embedded order-2 solution, stiffly
 * accurate, L-stable, and a W-method: its order holds for any approximation of the
 * Jacobian. So the Jacobian is computed rarely (finite differences, reused over many
 * steps) and no time derivative of f is needed: the W order conditions cover a
 * non-autonomous f with the t-column of the augmented Jacobian taken as zero.
 *
 * Formulation (Hairer & Wanner, Solving ODEs II, 2nd ed., sec. IV.7, eq. 7.4 and the
 * transformed variables u = Gamma k of IV.7.25): with W = I/(h gamma) - J,
 *   W u_i = f(t + alpha_i h, y + sum_{j<i} a~_ij u_j) + sum_{j<i} (c_ij / h) u_j,
 *   y1 = y + sum_i m_i u_i, error = sum_i e_i u_i,
 * where a~ = A Gamma^-1, c_ij = -(Gamma^-1)_ij, m = b Gamma^-1, e = (b - b^) Gamma^-1,
 * computed here from the published A, Gamma, b, b^ (one LU of W per step size: four
 * back-substitutions per step). Why a linearly implicit method: under continuous control
 * the explicit DOPRI5 is held by the plant's fastest lightly damped modes (the chambers'
 * hydraulic resonance, 730 Hz on the rig's light joint; the modal column's third mode on
 * the line): ~2,000 steps per simulated second whatever the tolerance. L-stable, this
 * method's steps follow the accuracy asked for instead. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#ifdef HS_HAVE_KLU
#include <klu.h>
#else
#include "lapacke_lazy.h"
#endif

#include "adaptive.h"
#include "hscara/sim.h"
#include "system.h"

#define NS 4 /* stages */

/* ROS34PW2 (Rang & Angermann 2005, table of ROS34PW2): gamma, the lower part of A and
 * Gamma (row-major, strictly lower), b, the embedded b^, and the dense-output polynomial
 * y(t + th h) = y + sum_i (sum_p d_ip th^(p+1)) k_i (order 3; d_i summed over p is b_i). */
static const double k_gamma = 4.3586652150845900e-01;
static const double k_a[NS][NS] = {{0, 0, 0, 0},
                                   {8.7173304301691801e-01, 0, 0, 0},
                                   {8.4457060015369423e-01, -1.1299064236484185e-01, 0, 0},
                                   {0, 0, 1.0, 0}};
static const double k_g[NS][NS] = {
    {0, 0, 0, 0},
    {-8.7173304301691801e-01, 0, 0, 0},
    {-9.0338057013044082e-01, 5.4180672388095326e-02, 0, 0},
    {2.4212380706095346e-01, -1.2232505839045147e+00, 5.4526025533510214e-01, 0}};
static const double k_b[NS] = {2.4212380706095346e-01, -1.2232505839045147e+00,
                               1.5452602553351020e+00, 4.3586652150845900e-01};
static const double k_bh[NS] = {3.7810903145819369e-01, -9.6042292212423178e-02,
                                5.0000000000000000e-01, 2.1793326075422950e-01};
static const double k_d[NS][3] = {{1.0564298455794094, -1.3864882699759573, 0.5721822314575016},
                                  {2.296429974281067, -8.262611700275677, 4.742931142090097},
                                  {-1.307599564525376, 7.250979895056055, -4.398120075195578},
                                  {-1.045260255335102, 2.398120075195581, -0.9169932983520199}};

/* The transformed coefficients, from the tableau above (rosw_coeffs). */
typedef struct rosw_tab {
  double at[NS][NS], c[NS][NS], ginv[NS][NS], m[NS], e[NS], alpha[NS];
} rosw_tab;

static void rosw_coeffs(rosw_tab *t) {
  double G[NS][NS];
  for (int i = 0; i < NS; ++i)
    for (int j = 0; j < NS; ++j) G[i][j] = i == j ? k_gamma : k_g[i][j];
  /* Gamma^-1 of the lower-triangular Gamma, column by column (forward substitution) */
  memset(t->ginv, 0, sizeof t->ginv);
  for (int j = 0; j < NS; ++j) {
    t->ginv[j][j] = 1.0 / G[j][j];
    for (int i = j + 1; i < NS; ++i) {
      double s = 0.0;
      for (int k = j; k < i; ++k) s += G[i][k] * t->ginv[k][j];
      t->ginv[i][j] = -s / G[i][i];
    }
  }
  for (int i = 0; i < NS; ++i) {
    t->alpha[i] = 0.0;
    for (int j = 0; j < NS; ++j) {
      t->alpha[i] += k_a[i][j];
      double s = 0.0;
      for (int k = 0; k < NS; ++k) s += k_a[i][k] * t->ginv[k][j];
      t->at[i][j] = s;
      t->c[i][j] = j < i ? -t->ginv[i][j] : 0.0;
    }
  }
  for (int j = 0; j < NS; ++j) {
    double sm = 0.0, se = 0.0;
    for (int i = 0; i < NS; ++i) {
      sm += k_b[i] * t->ginv[i][j];
      se += (k_b[i] - k_bh[i]) * t->ginv[i][j];
    }
    t->m[j] = sm;
    t->e[j] = se;
  }
}

struct hs_rosw {
  const hs_model *model;
  hs_system sys;
  int n;
  rosw_tab tab;
  double *y, *y1, *yt, *f0, *rhs, *u[NS], *yint, *atol_nom, *atol, *lo, *hi, *y0;
  hs_sparsity sp;            /* J's pattern (probed, with the diagonal) and colours */
  double *jv, *jwork;        /* J's values in sp's CSC order; 2 n of difference work */
  int *dpos;                 /* n: position of (j, j) in sp's CSC order */
#ifdef HS_HAVE_KLU
  double *wv;                /* W's values in sp's CSC order */
  klu_common kc;
  klu_symbolic *ksym;        /* KLU's ordering, from the pattern, once */
  klu_numeric *knum;         /* factors: klu_factor once, then klu_refactor */
#else
  double *lu;                /* W dense, column-major, factorised by LAPACK */
  lapack_int *piv;
#endif
  double h_lu;               /* the step lu was factorised for (0: none) */
  int jac_age;               /* accepted steps since the Jacobian was computed (-1: none) */
  int rejected_last;         /* the last trial was rejected */
  long jac_evals, lu_factors;
  hs_onestep_stats stats;
  hs_onestep os;             /* the shared run loop (adaptive.c) */
};

void hs_rosw_free(hs_rosw **sp) {
  if (!sp || !*sp) return;
  hs_rosw *s = *sp;
#ifdef HS_HAVE_KLU
  if (s->knum) klu_free_numeric(&s->knum, &s->kc);
  if (s->ksym) klu_free_symbolic(&s->ksym, &s->kc);
  free(s->wv);
#else
  free(s->lu);
  free(s->piv);
#endif
  hs_sparsity_free(&s->sp);
  free(s->jv);
  free(s->jwork);
  free(s->dpos);
  free(s->y);
  free(s);
  *sp = NULL;
}

int hs_rosw_create(const hs_model *m, const hs_continuous *cont, const double *y_probe,
                   hs_rosw **out, hs_error *err) {
  *out = NULL;
#ifndef HS_HAVE_KLU
  if (!hs_lapacke_load(err)) return HS_EIO;
#endif
  if (m->nu > 2)
    return hs_error_set(err, HS_EINVAL, "%s: a model with an end-effector force input (hs_model.nu "
                        "= 4) runs under hs_sim_run (RK4 or Heun) only", "Rosenbrock-W");
  if (cont && cont->fn && !(cont->nc >= 0 && cont->nc <= HS_SIM_MAX_CTRL_STATES))
    return hs_error_set(err, HS_EINVAL, "rosenbrock: %d controller states: must be in [0, %d]",
                        cont->nc, HS_SIM_MAX_CTRL_STATES);
  hs_rosw *s = calloc(1, sizeof *s);
  if (!s) return hs_error_set(err, HS_ENOMEM, "rosenbrock: cannot allocate");
  s->model = m;
  hs_system_init(&s->sys, m, cont);
  const int n = s->n = s->sys.n;
  const size_t nv = 11u + NS;
  s->y = calloc(nv * (size_t)n, sizeof(double));
  if (!s->y) {
    hs_rosw_free(&s);
    return hs_error_set(err, HS_ENOMEM, "rosenbrock: cannot allocate %d states", n);
  }
  double **v[] = {&s->y,  &s->y1,   &s->yt,       &s->f0,   &s->rhs, &s->yint,
                  &s->atol_nom, &s->atol, &s->lo, &s->hi,   &s->y0, &s->u[0], &s->u[1],
                  &s->u[2], &s->u[3]};
  for (size_t i = 0; i < sizeof v / sizeof v[0]; ++i) *v[i] = s->y + i * (size_t)n;
  for (int i = 0; i < n; ++i) s->atol_nom[i] = hs_system_nominal(&s->sys, i);
  /* the plant's physical ranges; controller states are unbounded */
  for (int i = m->nx; i < n; ++i) {
    s->lo[i] = -INFINITY;
    s->hi[i] = INFINITY;
  }
  hs_state_bounds(m, s->lo, s->hi);
  rosw_coeffs(&s->tab);
  int rc = hs_system_probe_pattern(&s->sys, s->atol_nom, y_probe, &s->sp, err);
  if (rc) {
    hs_rosw_free(&s);
    return rc;
  }
  const int nnz = s->sp.nnz;
  s->jv = calloc((size_t)nnz, sizeof(double));
  s->jwork = calloc(2u * (size_t)n, sizeof(double));
  s->dpos = malloc(sizeof(int) * (size_t)n);
#ifdef HS_HAVE_KLU
  s->wv = calloc((size_t)nnz, sizeof(double));
  int ok = s->jv && s->jwork && s->dpos && s->wv;
#else
  s->lu = calloc((size_t)n * (size_t)n, sizeof(double));
  s->piv = malloc(sizeof(lapack_int) * (size_t)n);
  int ok = s->jv && s->jwork && s->dpos && s->lu && s->piv;
#endif
  if (!ok) {
    hs_rosw_free(&s);
    return hs_error_set(err, HS_ENOMEM, "rosenbrock: cannot allocate a %d x %d Jacobian (%d "
                        "nonzeros)", n, n, nnz);
  }
  for (int j = 0; j < n; ++j) { /* the probe keeps the diagonal in the pattern */
    s->dpos[j] = -1;
    for (int q = s->sp.colptr[j]; q < s->sp.colptr[j + 1]; ++q)
      if (s->sp.rowidx[q] == j) s->dpos[j] = q;
  }
#ifdef HS_HAVE_KLU
  klu_defaults(&s->kc);
  s->ksym = klu_analyze(n, s->sp.colptr, s->sp.rowidx, &s->kc);
  if (!s->ksym) {
    hs_rosw_free(&s);
    return hs_error_set(err, HS_ESOLVER, "rosenbrock: KLU analysis of the %d x %d pattern "
                        "failed (status %d)", n, n, s->kc.status);
  }
#endif
  *out = s;
  return HS_OK;
}

void hs_rosw_get_stats(const hs_rosw *s, hs_rosw_stats *out) {
  out->steps = s->stats.steps;
  out->rejected = s->stats.rejected;
  out->rhs_evals = s->stats.rhs_evals;
  out->jac_evals = s->jac_evals;
  out->lu_factors = s->lu_factors;
  out->h_min = s->stats.h_min;
  out->h_max = s->stats.h_max;
  out->t = s->stats.t;
}

#define RHS(t_, y_, k_) hs_system_rhs(&s->sys, (t_), (y_), (k_))

/* J = df/dy at (t, y) with f0 = f(t, y): coloured forward differences (one derivative
 * call per colour, steps from the states' nominal magnitudes). Returns f's code. */
static int jacobian(hs_rosw *s, double t) {
  int rc = hs_sparsity_jacobian(&s->sp, hs_system_rhs, &s->sys, t, s->y, s->f0, s->atol_nom,
                                s->jv, s->jwork);
  s->stats.rhs_evals += s->sp.ncolors;
  if (rc) return rc;
  ++s->jac_evals;
  s->jac_age = 0;
  s->h_lu = 0.0;
  return 0;
}

/* W = I/(h gamma) - J, factorised (KLU: the first factorisation, then refactorisations
 * on the same pivot order while its reciprocal condition estimate stays sane; without
 * KLU, LAPACK's dense LU). 0, or 1 if W is singular. */
static int factor(hs_rosw *s, double h) {
  const int n = s->n, nnz = s->sp.nnz;
  const double d = 1.0 / (h * k_gamma);
  ++s->lu_factors;
  s->h_lu = 0.0;
#ifdef HS_HAVE_KLU
  for (int q = 0; q < nnz; ++q) s->wv[q] = -s->jv[q];
  for (int j = 0; j < n; ++j) s->wv[s->dpos[j]] += d;
  int ok = 0;
  if (s->knum) {
    ok = klu_refactor(s->sp.colptr, s->sp.rowidx, s->wv, s->ksym, s->knum, &s->kc) &&
         klu_rcond(s->ksym, s->knum, &s->kc) && s->kc.rcond > 1e-10;
    if (!ok) klu_free_numeric(&s->knum, &s->kc);
  }
  if (!s->knum) { /* allocates: the first step of a run, or after a poor pivot order */
    s->knum = klu_factor(s->sp.colptr, s->sp.rowidx, s->wv, s->ksym, &s->kc);
    ok = s->knum != NULL;
  }
  if (!ok) return 1;
#else
  memset(s->lu, 0, sizeof(double) * (size_t)n * (size_t)n);
  for (int j = 0; j < n; ++j)
    for (int q = s->sp.colptr[j]; q < s->sp.colptr[j + 1]; ++q)
      s->lu[(size_t)j * n + s->sp.rowidx[q]] = -s->jv[q];
  for (int j = 0; j < n; ++j) s->lu[(size_t)j * n + j] += d;
  (void)nnz;
  if (LAPACKE_dgetrf_work(LAPACK_COL_MAJOR, n, n, s->lu, n, s->piv) != 0) return 1;
#endif
  s->h_lu = h;
  return 0;
}

/* b <- W^-1 b with the factors of factor(). */
static void solve(hs_rosw *s, double *b) {
#ifdef HS_HAVE_KLU
  klu_solve(s->ksym, s->knum, s->n, 1, b, &s->kc);
#else
  LAPACKE_dgetrs_work(LAPACK_COL_MAJOR, 'N', s->n, 1, s->lu, s->n, s->piv, b, s->n);
#endif
}

/* The two tuning constants below may be set with -D for experiments. Accepted steps a
 * Jacobian is kept for. The W-method keeps its order with any, but the
 * valve's flow gains and the chambers' stiffness change within a few steps and a stale J
 * inflates the error estimate (more rejected steps); 10 was the cheapest on the line and
 * the rig of 3, 5, 10 and 40 (instruction counts). */
#ifndef HS_ROSW_JAC_AGE
#define HS_ROSW_JAC_AGE 10
#endif
/* A step that may grow by at most this factor is kept as it is, and so W's factors: one
 * refactorisation fewer for a slightly shorter step (2 cut the line's instructions by 8 %
 * against 1.2). */
#ifndef HS_ROSW_KEEP_H
#define HS_ROSW_KEEP_H 2.0
#endif

/* One trial step of size h from (t, y) with f0 = f(t, y): y1 and the weighted RMS norm of
 * the error estimate *errn. Returns f's code (> 0: a trial state with a non-finite
 * derivative, treated as a rejection). */
static int trial(hs_rosw *s, double t, double h, double rtol, double *errn) {
  const int n = s->n;
  const rosw_tab *tb = &s->tab;
  if (s->jac_age < 0 || s->jac_age >= HS_ROSW_JAC_AGE || (s->rejected_last && s->jac_age > 0)) {
    int rc = jacobian(s, t);
    if (rc) return rc < 0 ? rc : -rc; /* f failed at the accepted state itself */
  }
  if (h != s->h_lu && factor(s, h)) return 1; /* W singular at this step: shrink */
  for (int st = 0; st < NS; ++st) {
    const double *f = s->f0;
    if (st > 0) {
      for (int i = 0; i < n; ++i) {
        double acc = s->y[i];
        for (int j = 0; j < st; ++j) acc += tb->at[st][j] * s->u[j][i];
        s->yt[i] = acc;
      }
      int rc = RHS(t + tb->alpha[st] * h, s->yt, s->rhs);
      ++s->stats.rhs_evals;
      if (rc) return rc;
      f = s->rhs;
    }
    double *ui = s->u[st];
    for (int i = 0; i < n; ++i) {
      double acc = f[i];
      for (int j = 0; j < st; ++j) acc += (tb->c[st][j] / h) * s->u[j][i];
      ui[i] = acc;
    }
    solve(s, ui);
  }
  double e2 = 0.0;
  uint64_t bad = 0;
  for (int i = 0; i < n; ++i) {
    double y1 = s->y[i], ei = 0.0;
    for (int j = 0; j < NS; ++j) {
      y1 += tb->m[j] * s->u[j][i];
      ei += tb->e[j] * s->u[j][i];
    }
    s->y1[i] = y1;
    bad |= hs_nonfinite_bits(y1);
    const double sk = s->atol[i] + rtol * fmax(fabs(s->y[i]), fabs(y1));
    e2 += (ei / sk) * (ei / sk);
  }
  if (hs_any_nonfinite(bad)) return 1;
  *errn = sqrt(e2 / n);
  return 0;
}

/* Dense output of the step just accepted (y0 and u kept until the next trial). */
static void dense_eval(hs_rosw *s, double th, double *out) {
  const int n = s->n;
  double bk[NS], bu[NS];
  for (int i = 0; i < NS; ++i) {
    bk[i] = th * (k_d[i][0] + th * (k_d[i][1] + th * k_d[i][2]));
  }
  for (int j = 0; j < NS; ++j) { /* k = Gamma^-1 u */
    double sj = 0.0;
    for (int i = j; i < NS; ++i) sj += bk[i] * s->tab.ginv[i][j];
    bu[j] = sj;
  }
  for (int i = 0; i < n; ++i) {
    double acc = s->y0[i];
    for (int j = 0; j < NS; ++j) acc += bu[j] * s->u[j][i];
    out[i] = acc;
  }
}

/* the shared loop's callbacks (adaptive.h) */
static int os_first(void *self, double t) {
  hs_rosw *s = self;
  ++s->stats.rhs_evals;
  return RHS(t, s->y, s->f0);
}

static int os_trial(void *self, double t, double h, double rtol, double *errn) {
  return trial(self, t, h, rtol, errn);
}

static int os_accept(void *self, double t_new, double h, int last) {
  (void)h;
  hs_rosw *s = self;
  memcpy(s->y0, s->y, sizeof(double) * (size_t)s->n);
  memcpy(s->y, s->y1, sizeof(double) * (size_t)s->n);
  ++s->jac_age;
  if (last) return 0; /* the sample's fresh first stage follows */
  ++s->stats.rhs_evals;
  return RHS(t_new, s->y, s->f0);
}

static void os_dense(void *self, double th, double *out) { dense_eval(self, th, out); }

/* step control for an embedded pair of orders 3(2): error ~ h^3 */
static double os_next_h(void *self, double h, double h_full, double errn, int accepted,
                        int last) {
  hs_rosw *s = self;
  const double safe = 0.9, fac_max = 5.0, fac_min = 0.2;
  double fac = safe * pow(errn > 1e-300 ? errn : 1e-300, -1.0 / 3.0);
  if (!accepted) {
    s->rejected_last = 1;
    return h * fmax(fac_min, fmin(1.0, fac));
  }
  if (s->rejected_last) fac = fmin(fac, 1.0); /* no growth right after a rejection */
  s->rejected_last = 0;
  fac = fmax(fac_min, fmin(fac_max, fac));
  /* keep h, and W's factors, when it could grow only a little */
  double hn = fac >= 1.0 && fac <= HS_ROSW_KEEP_H ? h : h * fac;
  /* a step cut short by the sample says nothing against the longer one */
  if (last && fac >= 1.0 && hn < h_full) hn = h_full;
  return hn;
}

int hs_rosw_run(hs_rosw *s, const hs_sim_config *cfg, double *x, const double u0[2],
                hs_controller_fn controller, void *cctx, hs_observer_fn observer, void *octx,
                hs_error *err) {
  s->jac_age = -1;
  s->h_lu = 0.0;
  s->rejected_last = 0;
  s->jac_evals = s->lu_factors = 0;
  s->os = (hs_onestep){.name = "rosenbrock", .model = s->model, .sys = &s->sys, .n = s->n,
                       .y = s->y, .y_prev = s->y0, .yint = s->yint, .atol = s->atol,
                       .atol_nom = s->atol_nom, .lo = s->lo, .hi = s->hi,
                       .stats = &s->stats, .self = s, .first = os_first, .trial = os_trial,
                       .accept = os_accept, .dense = os_dense, .next_h = os_next_h};
  return hs_onestep_run(&s->os, cfg, x, u0, controller, cctx, observer, octx, err);
}
