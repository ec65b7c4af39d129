/* Jacobian sparsity by probing, column colouring, coloured forward differences (sim.h).
 *
 * The pattern is found from the right-hand side itself, so it follows whatever the
 * model's state layout is (a segment column's tridiagonal chain, a modal column's dense
 * block, controller states): no hand-written structure to keep in step with the model.
 * A probe perturbs one state by 1e-4 of its nominal magnitude (large enough that any
 * real dependence changes f in the last bits) and records every f_i that changed; the
 * union over several probe states covers branches (a stop engaged or not, a land open
 * either way). An entry a probe missed only slows Newton's convergence, never the
 * accuracy: the BDF corrector's residual is the true f. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/sim.h"
#include "system.h"

void hs_sparsity_free(hs_sparsity *sp) {
  if (!sp) return;
  free(sp->colptr);
  free(sp->rowidx);
  free(sp->color);
  memset(sp, 0, sizeof *sp);
}

int hs_sparsity_probe(hs_sparsity *sp, int n, hs_rhs_fn f, void *ctx,
                      const double *const *probes, int nprobes, const double *scale,
                      const unsigned char *force, hs_error *err) {
  memset(sp, 0, sizeof *sp);
  unsigned char *mark = calloc((size_t)n * (size_t)n, 1); /* mark[j * n + i]: column-major */
  double *y = malloc(sizeof(double) * 3u * (size_t)n);
  if (!mark || !y) {
    free(mark);
    free(y);
    return hs_error_set(err, HS_ENOMEM, "sparsity: cannot allocate a %d x %d probe map", n, n);
  }
  double *f0 = y + n, *f1 = f0 + n;
  for (int p = 0; p < nprobes; ++p) {
    memcpy(y, probes[p], sizeof(double) * (size_t)n);
    int rc = f(ctx, 0.0, y, f0);
    for (int j = 0; j < n && !rc; ++j) {
      const double yj = y[j];
      y[j] = yj + 1e-4 * fmax(fabs(yj), scale[j]);
      rc = f(ctx, 0.0, y, f1);
      y[j] = yj;
      for (int i = 0; i < n && !rc; ++i)
        if (f1[i] != f0[i]) mark[(size_t)j * n + i] = 1;
    }
    if (rc) {
      free(mark);
      free(y);
      return hs_error_set(err, HS_ESOLVER, "sparsity: the derivative failed (code %d) at "
                          "probe state %d", rc, p);
    }
  }
  for (int j = 0; j < n; ++j) mark[(size_t)j * n + j] = 1; /* CVODE forms I - gamma J */
  if (force)
    for (size_t q = 0; q < (size_t)n * n; ++q) mark[q] |= force[q];
  long nnz = 0;
  for (size_t k = 0; k < (size_t)n * n; ++k) nnz += mark[k];
  sp->n = n;
  sp->nnz = (int)nnz;
  sp->colptr = malloc(sizeof(int) * (size_t)(n + 1));
  sp->rowidx = malloc(sizeof(int) * (size_t)nnz);
  sp->color = malloc(sizeof(int) * (size_t)n);
  int *rowptr = calloc((size_t)n + 1, sizeof(int)), *rowcol = malloc(sizeof(int) * (size_t)nnz);
  int *forbid = malloc(sizeof(int) * (size_t)n);
  if (!sp->colptr || !sp->rowidx || !sp->color || !rowptr || !rowcol || !forbid) {
    free(mark);
    free(y);
    free(rowptr);
    free(rowcol);
    free(forbid);
    hs_sparsity_free(sp);
    return hs_error_set(err, HS_ENOMEM, "sparsity: cannot allocate %ld nonzeros", nnz);
  }
  int k = 0;
  for (int j = 0; j < n; ++j) {
    sp->colptr[j] = k;
    for (int i = 0; i < n; ++i)
      if (mark[(size_t)j * n + i]) sp->rowidx[k++] = i;
  }
  sp->colptr[n] = k;
  /* the rows' column lists, for the colouring */
  for (int j = 0; j < n; ++j)
    for (int q = sp->colptr[j]; q < sp->colptr[j + 1]; ++q) ++rowptr[sp->rowidx[q] + 1];
  for (int i = 0; i < n; ++i) rowptr[i + 1] += rowptr[i];
  int *fill = forbid; /* reused as a cursor first */
  memcpy(fill, rowptr, sizeof(int) * (size_t)n);
  for (int j = 0; j < n; ++j)
    for (int q = sp->colptr[j]; q < sp->colptr[j + 1]; ++q) rowcol[fill[sp->rowidx[q]]++] = j;
  /* greedy colouring: column j takes the smallest colour no column sharing a row with
   * it has (forbid[c] == j marks colour c as taken for j) */
  for (int j = 0; j < n; ++j) {
    forbid[j] = -1;
    sp->color[j] = -1;
  }
  int ncol = 0;
  for (int j = 0; j < n; ++j) {
    for (int q = sp->colptr[j]; q < sp->colptr[j + 1]; ++q) {
      const int i = sp->rowidx[q];
      for (int r = rowptr[i]; r < rowptr[i + 1]; ++r) {
        const int c = sp->color[rowcol[r]];
        if (c >= 0) forbid[c] = j;
      }
    }
    int c = 0;
    while (forbid[c] == j) ++c;
    sp->color[j] = c;
    if (c + 1 > ncol) ncol = c + 1;
  }
  sp->ncolors = ncol;
  free(mark);
  free(y);
  free(rowptr);
  free(rowcol);
  free(forbid);
  return HS_OK;
}

int hs_sparsity_jacobian(const hs_sparsity *sp, hs_rhs_fn f, void *ctx, double t,
                         const double *y, const double *fy, const double *scale,
                         double *values, double *work) {
  const int n = sp->n;
  double *yp = work, *fp = work + n;
  const double sq_eps = 1.4901161193847656e-08; /* sqrt(DBL_EPSILON) */
  for (int c = 0; c < sp->ncolors; ++c) {
    memcpy(yp, y, sizeof(double) * (size_t)n);
    for (int j = 0; j < n; ++j)
      if (sp->color[j] == c) yp[j] = y[j] + sq_eps * fmax(fabs(y[j]), scale[j]);
    int rc = f(ctx, t, yp, fp);
    if (rc) return rc;
    for (int j = 0; j < n; ++j) {
      if (sp->color[j] != c) continue;
      const double d = yp[j] - y[j]; /* the step actually represented */
      for (int q = sp->colptr[j]; q < sp->colptr[j + 1]; ++q)
        values[q] = (fp[sp->rowidx[q]] - fy[sp->rowidx[q]]) / d;
    }
  }
  return 0;
}

/* Probe states for the pattern: every branch of the model taken somewhere (stops engaged
 * either side, lands open either way, pressures apart), plus a perturbed rest state. */
int hs_system_probe_pattern(hs_system *sys, const double *scale, const double *y_probe,
                            hs_sparsity *sp, hs_error *err) {
  const hs_model *m = sys->m;
  const int n = sys->n, nx = m->nx;
  double *buf = calloc((size_t)n * 4u, sizeof(double));
  if (!buf) return hs_error_set(err, HS_ENOMEM, "sparsity: cannot allocate the probe states");
  const double *probes[4] = {buf, buf + n, buf + 2 * n, buf + 3 * n};
  const int np = y_probe ? 4 : 3;
  if (y_probe)
    for (int i = 0; i < n; ++i) buf[3 * n + i] = y_probe[i] + 1e-6 * scale[i];
  double th[2];
  for (int i = 0; i < 2; ++i)
    th[i] = 0.5 * (m->actuator[i].p.angle_min + m->actuator[i].p.angle_max);
  uint64_t r = 0x9e3779b97f4a7c15ull;
  for (int p = 0; p < 3; ++p) {
    double *y = buf + p * n;
    hs_model_rest_state(m, th, y);
    for (int i = 0; i < n; ++i) { /* a small irregular offset: no accidental symmetry */
      r ^= r << 13;
      r ^= r >> 7;
      r ^= r << 17;
      y[i] += 1e-3 * scale[i] * ((double)(r >> 11) * 0x1.0p-53 - 0.5);
    }
    if (p == 0) continue;
    /* the branch probes: each state where its component declared (the upper side at
     * p = 1, the lower at p = 2) */
    for (int i = 0; i < nx; ++i)
      if (!isnan(m->states[i].probe[p - 1])) y[i] = m->states[i].probe[p - 1];
  }
  /* a continuous controller reads the measured states (joint angles, the twist) and its
   * own states and drives the states within the valve command's reach (and its own)
   * through u: those couplings, as the states' declarations flag them (MEASURED columns,
   * COMMANDED rows), are kept even where every probe finds the controller saturated (a
   * step at t = 0) */
  unsigned char *force = NULL;
  if (sys->cont.fn) {
    force = calloc((size_t)n * (size_t)n, 1);
    if (!force) {
      free(buf);
      return hs_error_set(err, HS_ENOMEM, "sparsity: cannot allocate the pattern mask");
    }
    for (int row = 0; row < n; ++row) {
      if (!(hs_system_flags(sys, row) & HS_STATE_COMMANDED)) continue;
      for (int j = 0; j < n; ++j)
        if (hs_system_flags(sys, j) & HS_STATE_MEASURED) force[(size_t)j * n + row] = 1;
    }
  }
  int rc = hs_sparsity_probe(sp, n, hs_system_rhs, sys, probes, np, scale, force,
                             err);
  free(force);
  free(buf);
  return rc;
}
