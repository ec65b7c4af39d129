/* MAT v5 writer (libmatio). MATLAB: S = load('run.mat'); plot(S.t, S.theta1).
 *
 * matio 1.5 does not check its own writes: on a full disk Mat_VarWrite and Mat_Close
 * return success and leave a truncated file. So the file is verified before it is
 * renamed into place: its element structure is walked to the exact end of the file, and
 * every variable is read back through matio and compared with what was written. */
#include <errno.h>
#include <matio.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/io.h"
#include "outfile.h"

enum { MAX_CHARS = 8 }; /* scenario + the provenance rows */

typedef struct char_var {
  const char *name, *text;
} char_var;

static double table_value(const hs_table *t, long i, int j) {
  return t->data[i * t->row_stride + (long)j * t->col_stride];
}

static int write_column(mat_t *mat, const hs_table *t, int j, double *buf) {
  char name[64];
  hs_mat_identifier(t->cols[j].name, name, sizeof name);
  for (long i = 0; i < t->nrows; ++i) buf[i] = table_value(t, i, j);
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

static uint32_t le32(const unsigned char *b) {
  return (uint32_t)b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16 | (uint32_t)b[3] << 24;
}

/* The file is a 128-byte header and then exactly nvars top-level miMATRIX elements that
 * end at the end of the file (MAT-File Format, MathWorks, sec. 1: "Data Element Format").
 * Returns NULL if so, else what is wrong. */
static const char *walk_elements(const char *path, int nvars) {
  FILE *f = fopen(path, "rb");
  if (!f) return "cannot be opened again";
  unsigned char head[128];
  const char *bad = NULL;
  if (fread(head, 1, 128, f) != 128) bad = "is shorter than its header";
  else if (head[126] != 'I' || head[127] != 'M' || head[124] != 0x00 || head[125] != 0x01)
    bad = "has no MAT 5 header";
  int n = 0;
  long pos = 128;
  while (!bad) {
    unsigned char tag[8];
    size_t got = fread(tag, 1, 8, f);
    if (got == 0 && feof(f)) break;
    if (got != 8) {
      bad = "ends inside an element";
      break;
    }
    const uint32_t type = le32(tag), nbytes = le32(tag + 4);
    if (type != 14 /* miMATRIX */) {
      bad = "holds an element that is not a variable";
      break;
    }
    pos += 8 + (long)nbytes;
    if (fseek(f, pos, SEEK_SET) != 0) {
      bad = "cannot be read back";
      break;
    }
    ++n;
  }
  if (!bad) {
    /* fseek past the end succeeds: compare with the size */
    if (fseek(f, 0, SEEK_END) != 0 || ftell(f) != pos) bad = "ends inside an element";
    else if (n != nvars) bad = "does not hold every variable";
  }
  fclose(f);
  return bad;
}

/* Reads every variable back in order and compares it with the table and texts. */
static const char *read_back(const char *path, const hs_table *t, const char_var *chars,
                             int nchars) {
  mat_t *mat = Mat_Open(path, MAT_ACC_RDONLY);
  if (!mat) return "cannot be opened by matio";
  const char *bad = NULL;
  for (int j = 0; !bad && j < t->ncols; ++j) {
    matvar_t *v = Mat_VarReadNext(mat);
    char name[64];
    hs_mat_identifier(t->cols[j].name, name, sizeof name);
    if (!v || !v->name || strcmp(v->name, name) != 0 || v->class_type != MAT_C_DOUBLE ||
        v->rank != 2 || v->dims[0] != (size_t)t->nrows || v->dims[1] != 1 ||
        (t->nrows > 0 && !v->data)) {
      bad = "does not read back as written (a column)";
    } else {
      const double *x = v->data;
      for (long i = 0; i < t->nrows && !bad; ++i) {
        double want = table_value(t, i, j);
        if (memcmp(&x[i], &want, sizeof want) != 0) bad = "does not read back as written";
      }
    }
    Mat_VarFree(v);
  }
  for (int k = 0; !bad && k < 2; ++k) { /* units, descriptions */
    matvar_t *v = Mat_VarReadNext(mat);
    if (!v || v->class_type != MAT_C_STRUCT) bad = "does not read back as written (a struct)";
    Mat_VarFree(v);
  }
  for (int k = 0; !bad && k < nchars; ++k) {
    matvar_t *v = Mat_VarReadNext(mat);
    size_t n = strlen(chars[k].text);
    if (!v || !v->name || strcmp(v->name, chars[k].name) != 0 || v->class_type != MAT_C_CHAR ||
        v->dims[1] != n || (n && (!v->data || memcmp(v->data, chars[k].text, n) != 0)))
      bad = "does not read back as written (a text)";
    Mat_VarFree(v);
  }
  Mat_Close(mat);
  return bad;
}

static int write_mat(const char *path, const hs_table *t, const char_var *chars, int nchars,
                     hs_error *err) {
  if (t->ncols < 1 || t->nrows < 0)
    return hs_error_set(err, HS_EINVAL, "%s: empty table (%d columns)", path, t->ncols);
  if (strcmp(path, "-") == 0)
    return hs_error_set(err, HS_EINVAL, "-: a MAT file cannot be written to standard output");
  hs_outfile o;
  int rc = hs_outfile_begin(&o, path, err);
  if (rc) return rc;
  errno = 0;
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
  for (int k = 0; !what && k < nchars; ++k) {
    matvar_t *v = char_row(chars[k].name, chars[k].text);
    if (!v || Mat_VarWrite(mat, v, MAT_COMPRESSION_NONE)) what = "cannot write a text";
    Mat_VarFree(v);
  }
  free(buf);
  if (mat && Mat_Close(mat) != 0 && !what) what = "cannot close the MAT file";
  /* matio's failed fwrite leaves its errno behind: the likely reason, if the check fails */
  const int e = errno;
  if (!what) what = walk_elements(o.tmp_path, t->ncols + 2 + nchars);
  if (!what) what = read_back(o.tmp_path, t, chars, nchars);
  if (what) {
    char msg[300];
    if (e == ENOSPC || e == EIO || e == EDQUOT || e == EFBIG || e == EPIPE)
      snprintf(msg, sizeof msg, "write failed: %s (the file %s)", strerror(e), what);
    else snprintf(msg, sizeof msg, "write failed: the file %s", what);
    return hs_outfile_fail(&o, err, msg);
  }
  return hs_outfile_commit(&o, err);
}

int hs_write_mat(const char *path, const hs_table *t, const char *scenario, hs_error *err) {
  char_var c = {"scenario", scenario};
  return write_mat(path, t, &c, scenario ? 1 : 0, err);
}

int hs_write_record_mat(const char *path, const hs_table *t, const hs_provenance *prov,
                        hs_error *err) {
  char date[32];
  if (prov && prov->date_utc) snprintf(date, sizeof date, "%s", prov->date_utc);
  else hs_provenance_now(date, sizeof date);
  char_var c[MAX_CHARS];
  int n = 0;
  c[n++] = (char_var){"hscara_version", hs_version()};
  c[n++] = (char_var){"hscara_commit", hs_commit()};
  c[n++] = (char_var){"command", prov && prov->command ? prov->command : hs_provenance_command()};
  c[n++] = (char_var){"date_utc", date};
  if (prov && prov->scenario_name) c[n++] = (char_var){"scenario_name", prov->scenario_name};
  if (prov && prov->scenario) c[n++] = (char_var){"scenario", prov->scenario};
  return write_mat(path, t, c, n, err);
}
