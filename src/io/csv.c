/* CSV writer: header of column names, then %.9g values (9 significant digits: the
 * recorder's values are physical quantities, far from needing the 17 of an exact
 * double, and 9 keep a 1e-5 s time step distinct over 1e4 s). */
#include <errno.h>
#include <stdio.h>
#include <string.h>

#include "hscara/io.h"
#include "outfile.h"

static double table_value(const hs_table *t, long i, int j) {
  return t->data[i * t->row_stride + (long)j * t->col_stride];
}

int hs_write_csv(const char *path, const hs_table *t, hs_error *err) {
  if (t->ncols < 1 || t->nrows < 0)
    return hs_error_set(err, HS_EINVAL, "%s: empty table (%d columns)", path, t->ncols);
  hs_outfile o;
  int rc = hs_outfile_begin(&o, path, err);
  if (rc) return rc;
  FILE *f = fopen(o.tmp_path, "w");
  if (!f) {
    int e = errno;
    hs_outfile_abort(&o);
    return hs_error_set(err, HS_EIO, "%s: cannot write: %s", path, strerror(e));
  }
  for (int j = 0; j < t->ncols; ++j) fprintf(f, "%s%s", j ? "," : "", t->cols[j].name);
  fputc('\n', f);
  for (long i = 0; i < t->nrows; ++i) {
    for (int j = 0; j < t->ncols; ++j) fprintf(f, "%s%.9g", j ? "," : "", table_value(t, i, j));
    fputc('\n', f);
  }
  int bad = ferror(f);
  int e = errno;
  if (fclose(f) != 0 && !bad) {
    bad = 1;
    e = errno;
  }
  if (bad) {
    hs_outfile_abort(&o);
    return hs_error_set(err, HS_EIO, "%s: write failed: %s", path, strerror(e));
  }
  return hs_outfile_commit(&o, err);
}

void hs_record_table(const hs_record *r, hs_table *t) {
  t->ncols = r->ncol;
  t->nrows = r->nrow;
  t->cols = hs_record_columns();
  t->data = r->data;
  t->row_stride = r->ncol;
  t->col_stride = 1;
}
