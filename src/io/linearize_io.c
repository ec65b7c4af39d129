/* Writers of a linear model (linearize.h): matrices and modes as CSV, everything as MAT. */
#include <errno.h>
#include "matio_lazy.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/linearize.h"
#include "outfile.h"


typedef struct matrix_view {
  const hs_linear *l;
  char which;                  /* 'A', 'B', 'C', 'D' */
  const double *m;
  int rows, cols;
  const hs_state_info *rinfo, *cinfo;
} matrix_view;

static int matrix_view_of(const hs_linear *l, char which, matrix_view *v) {
  v->l = l;
  v->which = which;
  switch (which) {
  case 'A': v->m = l->A; v->rows = l->nx; v->cols = l->nx; v->rinfo = l->states; v->cinfo = l->states; break;
  case 'B': v->m = l->B; v->rows = l->nx; v->cols = l->nu; v->rinfo = l->states; v->cinfo = l->inputs; break;
  case 'C': v->m = l->C; v->rows = l->ny; v->cols = l->nx; v->rinfo = l->outputs; v->cinfo = l->states; break;
  case 'D': v->m = l->D; v->rows = l->ny; v->cols = l->nu; v->rinfo = l->outputs; v->cinfo = l->inputs; break;
  default: return -1;
  }
  return 0;
}

static void units_line(FILE *f, const char *what, const hs_state_info *s, int n) {
  fprintf(f, "# %s units:", what);
  for (int i = 0; i < n; ++i) fprintf(f, " %s=%s", s[i].name, s[i].unit);
  fputc('\n', f);
}

static int fill_matrix(FILE *f, void *ctx) {
  const matrix_view *v = ctx;
  const hs_linear *l = v->l;
  const char *rows = v->rinfo == l->states ? "state" : "output";
  const char *cols = v->cinfo == l->states ? "state" : "input";
  fprintf(f, "# hscara linear model, %s loop, about t = %.9g s: %c[i][j] = d %s%s_i / d %s_j\n",
          l->kind == HS_LINEAR_CLOSED_LOOP ? "closed" : "open", l->t, v->which,
          rows, v->rinfo == l->states ? "'" : "", cols);
  fprintf(f, "# unit of each entry: (unit of the row%s) / (unit of the column)\n",
          v->rinfo == l->states ? " per second" : "");
  units_line(f, "row", v->rinfo, v->rows);
  units_line(f, "column", v->cinfo, v->cols);
  fputs(rows, f);
  for (int j = 0; j < v->cols; ++j) fprintf(f, ",%s", v->cinfo[j].name);
  fputc('\n', f);
  for (int i = 0; i < v->rows; ++i) {
    fputs(v->rinfo[i].name, f);
    for (int j = 0; j < v->cols; ++j) fprintf(f, ",%.17g", v->m[(size_t)i * v->cols + j]);
    fputc('\n', f);
  }
  return 0;
}

int hs_linear_write_csv(const char *path, const hs_linear *l, char which, hs_error *err) {
  matrix_view v;
  if (matrix_view_of(l, which, &v))
    return hs_error_set(err, HS_EINVAL, "%s: no matrix '%c' (A, B, C or D)", path, which);
  return hs_write_stdio(path, fill_matrix, &v, err);
}

typedef struct modes_view {
  const hs_linear *l;
  const hs_mode *modes;
  int n;
} modes_view;

static int fill_modes(FILE *f, void *ctx) {
  const modes_view *v = ctx;
  fputs("# hscara modes: eigenvalue re + i im (1/s; a conjugate pair once, im > 0), natural "
        "frequency |lambda|/(2 pi) (Hz), damping ratio -re/|lambda| (-), the state with the "
        "largest participation factor and its share (-), the named group's share (-)\n",
        f);
  fputs("mode,label,re_1_s,im_1_s,freq_Hz,zeta,dominant_state,participation,group_share\n", f);
  for (int k = 0; k < v->n; ++k) {
    const hs_mode *m = &v->modes[k];
    fprintf(f, "%d,%s,%.10g,%.10g,%.10g,", k + 1, m->label, m->re, m->im, m->freq);
    if (isnan(m->zeta)) fputs("", f);
    else fprintf(f, "%.6g", m->zeta);
    fprintf(f, ",%s,%.4f,%.4f\n", v->l->states[m->dominant].name, m->participation,
            m->group_share);
  }
  return 0;
}

int hs_linear_write_modes_csv(const char *path, const hs_linear *l, const hs_mode *modes,
                              int nmodes, hs_error *err) {
  modes_view v = {l, modes, nmodes};
  return hs_write_stdio(path, fill_modes, &v, err);
}

/* ---------------------------------------------------------------- MAT */

static matvar_t *mat_double(const char *name, size_t rows, size_t cols, const double *data) {
  size_t dims[2] = {rows, cols};
  return Mat_VarCreate(name, MAT_C_DOUBLE, MAT_T_DOUBLE, 2, dims, (void *)(size_t)data, 0);
}

static matvar_t *mat_string(const char *name, const char *s) {
  size_t dims[2] = {1, strlen(s)};
  return Mat_VarCreate(name, MAT_C_CHAR, MAT_T_UINT8, 2, dims, (void *)(size_t)s, 0);
}

/* A column cell array of strings: field 0 names, 1 units of the infos; or mode labels. */
static matvar_t *mat_cells(const char *name, int n, const char *(*get)(const void *, int),
                           const void *ctx) {
  size_t dims[2] = {(size_t)n, 1};
  matvar_t *c = Mat_VarCreate(name, MAT_C_CELL, MAT_T_CELL, 2, dims, NULL, 0);
  if (!c) return NULL;
  for (int i = 0; i < n; ++i) {
    matvar_t *s = mat_string("", get(ctx, i));
    if (!s) {
      Mat_VarFree(c);
      return NULL;
    }
    Mat_VarSetCell(c, i, s); /* c owns s */
  }
  return c;
}

static const char *info_name(const void *ctx, int i) {
  return ((const hs_state_info *)ctx)[i].name;
}
static const char *info_unit(const void *ctx, int i) {
  return ((const hs_state_info *)ctx)[i].unit;
}
static const char *mode_label(const void *ctx, int i) { return ((const hs_mode *)ctx)[i].label; }

static int mat_put(mat_t *mat, matvar_t *v) {
  int rc = v ? Mat_VarWrite(mat, v, MAT_COMPRESSION_NONE) : -1;
  Mat_VarFree(v);
  return rc;
}

int hs_linear_write_mat(const char *path, const hs_linear *l, const hs_mode *modes, int nmodes,
                        hs_error *err) {
  if (!hs_matio_load(err)) return HS_EIO;
  hs_outfile o;
  int rc = hs_outfile_begin_named(&o, path, err); /* matio writes it by name */
  if (rc) return rc;
  mat_t *mat = Mat_CreateVer(o.tmp_path, "hscara linear model", MAT_FT_MAT5);
  size_t big = (size_t)l->nx * (size_t)l->nx + 5 * (size_t)(nmodes > 0 ? nmodes : 1);
  double *buf = malloc(big * sizeof *buf);
  const char *what = NULL;
  if (!mat) what = "cannot create the MAT file";
  else if (!buf) what = "out of memory";
  static const char names[4] = {'A', 'B', 'C', 'D'};
  for (int k = 0; k < 4 && !what; ++k) {
    matrix_view v = {l, names[k], NULL, 0, 0, NULL, NULL};
    matrix_view_of(l, names[k], &v);
    /* MAT is column-major */
    for (int i = 0; i < v.rows; ++i)
      for (int j = 0; j < v.cols; ++j)
        buf[(size_t)j * v.rows + i] = v.m[(size_t)i * v.cols + j];
    char nm[2] = {names[k], '\0'};
    if (mat_put(mat, mat_double(nm, (size_t)v.rows, (size_t)v.cols, buf)))
      what = "cannot write a matrix";
  }
  const struct {
    const char *name;
    const hs_state_info *s;
    int n;
  } lists[3] = {{"state", l->states, l->nx}, {"input", l->inputs, l->nu},
                {"output", l->outputs, l->ny}};
  for (int k = 0; k < 3 && !what; ++k) {
    char nm[32];
    snprintf(nm, sizeof nm, "%s_names", lists[k].name);
    if (mat_put(mat, mat_cells(nm, lists[k].n, info_name, lists[k].s))) what = "cannot write names";
    snprintf(nm, sizeof nm, "%s_units", lists[k].name);
    if (!what && mat_put(mat, mat_cells(nm, lists[k].n, info_unit, lists[k].s)))
      what = "cannot write units";
  }
  if (!what && (mat_put(mat, mat_double("x0", (size_t)l->nx, 1, l->x0)) ||
                mat_put(mat, mat_double("u0", (size_t)l->nu, 1, l->u0)) ||
                mat_put(mat, mat_double("t", 1, 1, &l->t)) ||
                mat_put(mat, mat_string("kind", l->kind == HS_LINEAR_CLOSED_LOOP ? "closed loop"
                                                                                : "open loop"))))
    what = "cannot write the operating point";
  if (!what && nmodes > 0) {
    const size_t n = (size_t)nmodes;
    double *re = buf, *im = re + n, *fr = im + n, *ze = fr + n;
    for (size_t k = 0; k < n; ++k) {
      re[k] = modes[k].re;
      im[k] = modes[k].im;
      fr[k] = modes[k].freq;
      ze[k] = modes[k].zeta;
    }
    if (mat_put(mat, mat_double("eig_re", n, 1, re)) || mat_put(mat, mat_double("eig_im", n, 1, im)) ||
        mat_put(mat, mat_double("mode_freq_Hz", n, 1, fr)) ||
        mat_put(mat, mat_double("mode_zeta", n, 1, ze)) ||
        mat_put(mat, mat_cells("mode_labels", nmodes, mode_label, modes)))
      what = "cannot write the modes";
  }
  free(buf);
  if (mat && Mat_Close(mat) != 0 && !what) what = "cannot close the MAT file";
  if (what) {
    hs_outfile_abort(&o);
    return hs_error_set(err, HS_EIO, "%s: %s", path, what);
  }
  return hs_outfile_commit(&o, err);
}
