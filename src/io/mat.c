/* MAT v5 writer (libmatio). MATLAB: S = load('run.mat'); plot(S.t, S.theta1). */
#include <matio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/io.h"
#include "outfile.h"

static int write_column(mat_t *mat, const hs_table *t, int j, double *buf) {
  char name[64];
  hs_mat_identifier(t->cols[j].name, name, sizeof name);
  for (long i = 0; i < t->nrows; ++i) buf[i] = t->data[i * t->row_stride + (long)j * t->col_stride];
  size_t dims[2] = {(size_t)t->nrows, 1};
  matvar_t *v = Mat_VarCreate(name, MAT_C_DOUBLE, MAT_T_DOUBLE, 2, dims, buf, MAT_F_DONT_COPY_DATA);
  if (!v) return -1;
  int rc = Mat_VarWrite(mat, v, MAT_COMPRESSION_NONE);
  Mat_VarFree(v);
  return rc;
}

static matvar_t *char_row(const char *name, const char *s) {
  size_t dims[2] = {1, strlen(s)};
  /* matio copies the data (no MAT_F_DONT_COPY_DATA) */
  return Mat_VarCreate(name, MAT_C_CHAR, MAT_T_UINT8, 2, dims, (void *)(size_t)s, 0);
}

/* A 1x1 struct whose fields are the column names and whose values are strings taken
 * from each column (unit or description). */
static int write_string_struct(mat_t *mat, const char *name, const hs_table *t, int which) {
  const char **fields = calloc((size_t)t->ncols, sizeof *fields);
  char(*ids)[64] = calloc((size_t)t->ncols, sizeof *ids);
  int rc = -1;
  matvar_t *st = NULL;
  if (!fields || !ids) goto done;
  for (int j = 0; j < t->ncols; ++j) {
    hs_mat_identifier(t->cols[j].name, ids[j], sizeof ids[j]);
    fields[j] = ids[j];
  }
  size_t dims[2] = {1, 1};
  st = Mat_VarCreateStruct(name, 2, dims, fields, (unsigned)t->ncols);
  if (!st) goto done;
  for (int j = 0; j < t->ncols; ++j) {
    const char *s = which ? t->cols[j].description : t->cols[j].unit;
    matvar_t *f = char_row(ids[j], s ? s : "");
    if (!f) goto done;
    /* returns the field's previous value (NULL in a new struct); st now owns f */
    Mat_VarFree(Mat_VarSetStructFieldByName(st, ids[j], 0, f));
  }
  rc = Mat_VarWrite(mat, st, MAT_COMPRESSION_NONE);
done:
  Mat_VarFree(st);
  free(fields);
  free(ids);
  return rc;
}

int hs_write_mat(const char *path, const hs_table *t, const char *scenario, hs_error *err) {
  if (t->ncols < 1 || t->nrows < 0)
    return hs_error_set(err, HS_EINVAL, "%s: empty table (%d columns)", path, t->ncols);
  hs_outfile o;
  int rc = hs_outfile_begin(&o, path, err);
  if (rc) return rc;
  mat_t *mat = Mat_CreateVer(o.tmp_path, "hscara simulation record", MAT_FT_MAT5);
  double *buf = malloc(sizeof(double) * (size_t)(t->nrows > 0 ? t->nrows : 1));
  const char *what = NULL;
  if (!mat) what = "cannot create the MAT file";
  else if (!buf) what = "out of memory";
  for (int j = 0; !what && j < t->ncols; ++j)
    if (write_column(mat, t, j, buf)) what = "cannot write a column";
  if (!what && write_string_struct(mat, "units", t, 0)) what = "cannot write 'units'";
  if (!what && write_string_struct(mat, "descriptions", t, 1))
    what = "cannot write 'descriptions'";
  if (!what && scenario) {
    matvar_t *v = char_row("scenario", scenario);
    if (!v || Mat_VarWrite(mat, v, MAT_COMPRESSION_NONE)) what = "cannot write 'scenario'";
    Mat_VarFree(v);
  }
  free(buf);
  if (mat && Mat_Close(mat) != 0 && !what) what = "cannot close the MAT file";
  if (what) {
    hs_outfile_abort(&o);
    return hs_error_set(err, HS_EIO, "%s: %s", path, what);
  }
  return hs_outfile_commit(&o, err);
}
