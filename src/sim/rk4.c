/* Classical RK4 (Butcher 1/6, 1/3, 1/3, 1/6) and Heun's method (1/2, 1/2). */
#include <stdlib.h>

#include "hscara/sim.h"

int hs_rk4_init(hs_rk4 *rk, int n, hs_error *err) {
  rk->n = n;
  rk->k1 = calloc((size_t)(5 * n), sizeof(double));
  if (!rk->k1) return hs_error_set(err, HS_ENOMEM, "rk4: cannot allocate %d doubles", 5 * n);
  rk->k2 = rk->k1 + n;
  rk->k3 = rk->k2 + n;
  rk->k4 = rk->k3 + n;
  rk->xt = rk->k4 + n;
  return HS_OK;
}

void hs_rk4_free(hs_rk4 *rk) {
  free(rk->k1);
  rk->k1 = rk->k2 = rk->k3 = rk->k4 = rk->xt = NULL;
}

int hs_rk4_step(hs_rk4 *rk, hs_rhs_fn f, void *ctx, double t, double h, double *x) {
  const int n = rk->n;
  double *k1 = rk->k1, *k2 = rk->k2, *k3 = rk->k3, *k4 = rk->k4, *xt = rk->xt;
  int rc;
  const double hh = 0.5 * h;
  if ((rc = f(ctx, t, x, k1))) return rc;
  for (int i = 0; i < n; ++i) xt[i] = x[i] + hh * k1[i];
  if ((rc = f(ctx, t + hh, xt, k2))) return rc;
  for (int i = 0; i < n; ++i) xt[i] = x[i] + hh * k2[i];
  if ((rc = f(ctx, t + hh, xt, k3))) return rc;
  for (int i = 0; i < n; ++i) xt[i] = x[i] + h * k3[i];
  if ((rc = f(ctx, t + h, xt, k4))) return rc;
  const double h6 = h / 6.0;
  for (int i = 0; i < n; ++i) x[i] += h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
  return 0;
}

int hs_heun_step(hs_rk4 *rk, hs_rhs_fn f, void *ctx, double t, double h, double *x) {
  const int n = rk->n;
  double *k1 = rk->k1, *k2 = rk->k2, *xt = rk->xt;
  int rc;
  if ((rc = f(ctx, t, x, k1))) return rc;
  for (int i = 0; i < n; ++i) xt[i] = x[i] + h * k1[i];
  if ((rc = f(ctx, t + h, xt, k2))) return rc;
  const double hh = 0.5 * h;
  for (int i = 0; i < n; ++i) x[i] += hh * (k1[i] + k2[i]);
  return 0;
}
