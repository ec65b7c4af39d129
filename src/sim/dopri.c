/* Dormand-Prince 5(4) with PI step control, dense output and stiffness detection (sim.h).
 *
 * Coefficients: Dormand & Prince, J. Comput. Appl. Math. 6 (1980) 19-26; the dense
 * output and the step-size controller as in Hairer, Norsett & Wanner, Solving ODEs I,
 * 2nd ed., sec. II.4-II.6 (their DOPRI5). A one-step method needs no history, so a jump
 * of the held input at a controller sample costs nothing but a fresh first stage (no
 * FSAL reuse across the sample); steps are cut to end on the samples. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "adaptive.h"
#include "hscara/sim.h"
#include "system.h"

struct hs_dopri {
  const hs_model *model;
  hs_system sys;
  int n;
  double *y, *y1, *ysti, *k1, *k2, *k3, *k4, *k5, *k6, *k7, *yint, *atol_nom, *x_prev;
  double *r1, *r2, *r3, *r4, *r5; /* dense output: y0, k1 and h of the last step */
  double *lo, *hi;                /* the plant states' physical ranges (hs_state_bounds) */
  hs_onestep_stats stats;
  long stiff_steps;               /* accepted steps with h rho > 3.25 */
  double hrho, facold;            /* the last trial's stiffness quotient; PI memory */
  hs_onestep os;                  /* the shared run loop (adaptive.c) */
};

void hs_dopri_free(hs_dopri **sp) {
  if (!sp || !*sp) return;
  free((*sp)->y);
  free(*sp);
  *sp = NULL;
}

int hs_dopri_create(const hs_model *m, const hs_continuous *cont, hs_dopri **out,
                    hs_error *err) {
  *out = NULL;
  if (m->nu > 2)
    return hs_error_set(err, HS_EINVAL, "%s: a model with an end-effector force input (hs_model.nu "
                        "= 4) runs under hs_sim_run (RK4 or Heun) only", "DOPRI5");
  if (cont && cont->fn && !(cont->nc >= 0 && cont->nc <= HS_SIM_MAX_CTRL_STATES))
    return hs_error_set(err, HS_EINVAL, "dopri5: %d controller states: must be in [0, %d]",
                        cont->nc, HS_SIM_MAX_CTRL_STATES);
  hs_dopri *s = calloc(1, sizeof *s);
  if (!s) return hs_error_set(err, HS_ENOMEM, "dopri5: cannot allocate");
  s->model = m;
  hs_system_init(&s->sys, m, cont);
  const int n = s->n = s->sys.n;
  double *b = calloc((size_t)n * 20u, sizeof(double));
  if (!b) {
    free(s);
    return hs_error_set(err, HS_ENOMEM, "dopri5: cannot allocate 20 x %d doubles", n);
  }
  double **v[] = {&s->y,  &s->y1, &s->ysti, &s->k1, &s->k2, &s->k3, &s->k4,
                  &s->k5, &s->k6, &s->k7,   &s->yint, &s->atol_nom, &s->x_prev,
                  &s->r1, &s->r2, &s->r3,   &s->r4, &s->r5, &s->lo, &s->hi};
  for (size_t i = 0; i < sizeof v / sizeof v[0]; ++i) *v[i] = b + i * (size_t)n;
  for (int i = 0; i < n; ++i) s->atol_nom[i] = hs_system_nominal(&s->sys, i);
  hs_state_bounds(m, s->lo, s->hi);
  *out = s;
  return HS_OK;
}

void hs_dopri_get_stats(const hs_dopri *s, hs_dopri_stats *out) {
  out->steps = s->stats.steps;
  out->rejected = s->stats.rejected;
  out->rhs_evals = s->stats.rhs_evals;
  out->stiff_steps = s->stiff_steps;
  out->h_min = s->stats.h_min;
  out->h_max = s->stats.h_max;
  out->t = s->stats.t;
}

static const double
    c2 = 1.0 / 5, c3 = 3.0 / 10, c4 = 4.0 / 5, c5 = 8.0 / 9,
    a21 = 1.0 / 5,
    a31 = 3.0 / 40, a32 = 9.0 / 40,
    a41 = 44.0 / 45, a42 = -56.0 / 15, a43 = 32.0 / 9,
    a51 = 19372.0 / 6561, a52 = -25360.0 / 2187, a53 = 64448.0 / 6561, a54 = -212.0 / 729,
    a61 = 9017.0 / 3168, a62 = -355.0 / 33, a63 = 46732.0 / 5247, a64 = 49.0 / 176,
    a65 = -5103.0 / 18656,
    a71 = 35.0 / 384, a73 = 500.0 / 1113, a74 = 125.0 / 192, a75 = -2187.0 / 6784,
    a76 = 11.0 / 84,
    e1 = 71.0 / 57600, e3 = -71.0 / 16695, e4 = 71.0 / 1920, e5 = -17253.0 / 339200,
    e6 = 22.0 / 525, e7 = -1.0 / 40;

#define RHS(t_, y_, k_)                                                                       \
  do {                                                                                        \
    int rc_ = hs_system_rhs(&s->sys, (t_), (y_), (k_));                                       \
    ++s->stats.rhs_evals;                                                                     \
    if (rc_) return rc_;                                                                      \
  } while (0)

/* One trial step of size h from (t, y) with k1 = f(t, y): y1, k7 = f(t + h, y1), the
 * weighted RMS error estimate *errn and the stiffness quotient *hrho. Returns f's code
 * (> 0: a trial state with a non-finite derivative, treated as a rejection). */
static int trial(hs_dopri *s, double t, double h, const double *w_atol, double rtol,
                 double *errn, double *hrho) {
  const int n = s->n;
  double *y = s->y, *y1 = s->y1, *yt = s->ysti;
  double *k1 = s->k1, *k2 = s->k2, *k3 = s->k3, *k4 = s->k4, *k5 = s->k5, *k6 = s->k6,
         *k7 = s->k7;
  for (int i = 0; i < n; ++i) y1[i] = y[i] + h * a21 * k1[i];
  RHS(t + c2 * h, y1, k2);
  for (int i = 0; i < n; ++i) y1[i] = y[i] + h * (a31 * k1[i] + a32 * k2[i]);
  RHS(t + c3 * h, y1, k3);
  for (int i = 0; i < n; ++i) y1[i] = y[i] + h * (a41 * k1[i] + a42 * k2[i] + a43 * k3[i]);
  RHS(t + c4 * h, y1, k4);
  for (int i = 0; i < n; ++i)
    y1[i] = y[i] + h * (a51 * k1[i] + a52 * k2[i] + a53 * k3[i] + a54 * k4[i]);
  RHS(t + c5 * h, y1, k5);
  for (int i = 0; i < n; ++i)
    yt[i] = y[i] + h * (a61 * k1[i] + a62 * k2[i] + a63 * k3[i] + a64 * k4[i] + a65 * k5[i]);
  RHS(t + h, yt, k6);
  for (int i = 0; i < n; ++i)
    y1[i] = y[i] + h * (a71 * k1[i] + a73 * k3[i] + a74 * k4[i] + a75 * k5[i] + a76 * k6[i]);
  RHS(t + h, y1, k7);
  double e2 = 0.0, num = 0.0, den = 0.0;
  for (int i = 0; i < n; ++i) {
    const double sk = w_atol[i] + rtol * fmax(fabs(y[i]), fabs(y1[i]));
    const double ei =
        h * (e1 * k1[i] + e3 * k3[i] + e4 * k4[i] + e5 * k5[i] + e6 * k6[i] + e7 * k7[i]);
    e2 += (ei / sk) * (ei / sk);
    const double dk = (k7[i] - k6[i]) / s->atol_nom[i], dy = (y1[i] - yt[i]) / s->atol_nom[i];
    num += dk * dk;
    den += dy * dy;
  }
  *errn = sqrt(e2 / n);
  *hrho = den > 0.0 ? h * sqrt(num / den) : 0.0;
  return 0;
}

/* Dense output: y(t0 + th h) = y0 + h sum_j b_j(th) k_j with Shampine's 4th-order
 * continuous extension of DOPRI5 (Hairer, Norsett & Wanner I, sec. II.6): the stages of
 * the step just accepted are kept (y0 and k1 copied into r1, r2; k3..k7 stay until the
 * next trial), so an observer time costs one pass over the state. */
static void dense_coeffs(hs_dopri *s, double h) {
  memcpy(s->r1, s->y, sizeof(double) * (size_t)s->n);
  memcpy(s->r2, s->k1, sizeof(double) * (size_t)s->n);
  s->r3[0] = h;
}

static void dense_eval(hs_dopri *s, double th, double *out) {
  const double h = s->r3[0], q = th * th * (3.0 - 2.0 * th), w = th * th * (th - 1.0) * (th - 1.0);
  const double b1 = q * a71 + th * (th - 1.0) * (th - 1.0) -
                    w * 5.0 * (2558722523.0 - 31403016.0 * th) / 11282082432.0;
  const double b3 = q * a73 + w * 100.0 * (882725551.0 - 15701508.0 * th) / 32700410799.0;
  const double b4 = q * a74 - w * 25.0 * (443332067.0 - 31403016.0 * th) / 1880347072.0;
  const double b5 = q * a75 + w * 32805.0 * (23143187.0 - 3489224.0 * th) / 199316789632.0;
  const double b6 = q * a76 - w * 55.0 * (29972135.0 - 7076736.0 * th) / 822651844.0;
  const double b7 = th * th * (th - 1.0) + w * 10.0 * (7414447.0 - 829305.0 * th) / 29380423.0;
  for (int i = 0; i < s->n; ++i)
    out[i] = s->r1[i] + h * (b1 * s->r2[i] + b3 * s->k3[i] + b4 * s->k4[i] + b5 * s->k5[i] +
                             b6 * s->k6[i] + b7 * s->k7[i]);
}

/* the shared loop's callbacks (adaptive.h) */
static int os_first(void *self, double t) {
  hs_dopri *s = self;
  RHS(t, s->y, s->k1);
  return 0;
}

static int os_trial(void *self, double t, double h, double rtol, double *errn) {
  hs_dopri *s = self;
  return trial(s, t, h, s->x_prev, rtol, errn, &s->hrho);
}

static int os_accept(void *self, double t_new, double h, int last) {
  (void)t_new;
  (void)last;
  hs_dopri *s = self;
  dense_coeffs(s, h);
  memcpy(s->y, s->y1, sizeof(double) * (size_t)s->n);
  memcpy(s->k1, s->k7, sizeof(double) * (size_t)s->n); /* FSAL */
  if (s->hrho > 3.25) ++s->stiff_steps;
  return 0;
}

static void os_dense(void *self, double th, double *out) { dense_eval(self, th, out); }

/* PI controller of DOPRI5: beta = 0.04, safety 0.9, step ratio in [0.2, 10] */
static double os_next_h(void *self, double h, double h_full, double errn, int accepted,
                        int last) {
  (void)h_full;
  (void)last;
  hs_dopri *s = self;
  const double beta = 0.04, expo1 = 0.2 - 0.75 * beta, safe = 0.9, facc1 = 5.0, facc2 = 0.1;
  const double fac11 = pow(errn > 1e-300 ? errn : 1e-300, expo1);
  if (!accepted) return h / fmin(facc1, fac11 / safe);
  double fac = fac11 / pow(s->facold, beta);
  fac = fmax(facc2, fmin(facc1, fac / safe));
  s->facold = fmax(errn, 1e-4);
  return h / fac;
}

int hs_dopri_run(hs_dopri *s, const hs_sim_config *cfg, double *x, const double u0[2],
                 hs_controller_fn controller, void *cctx, hs_observer_fn observer, void *octx,
                 hs_error *err) {
  s->stiff_steps = 0;
  s->facold = 1e-4;
  s->hrho = 0.0;
  /* x_prev holds atol; the plant's last good state is r1 (the dense output's y0) */
  s->os = (hs_onestep){.name = "dopri5", .model = s->model, .sys = &s->sys, .n = s->n,
                       .y = s->y, .y_prev = s->r1, .yint = s->yint, .atol = s->x_prev,
                       .atol_nom = s->atol_nom, .lo = s->lo, .hi = s->hi,
                       .stats = &s->stats, .self = s, .first = os_first, .trial = os_trial,
                       .accept = os_accept, .dense = os_dense, .next_h = os_next_h};
  return hs_onestep_run(&s->os, cfg, x, u0, controller, cctx, observer, octx, err);
}
