/* MAT v5 writer (libmatio). MATLAB: S = load('run.mat'); plot(S.t, S.theta1).
 *
 * matio 1.5 does not check its own writes: on a full disk Mat_VarWrite and Mat_Close
 * return success and leave a truncated file. So the file is verified before it is
 * renamed into place: parsed as MAT 5 from its header to its last byte, every variable
 * compared with what was written, byte for byte (verify below). */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <fcntl.h>
#include "matio_lazy.h"
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include "hscara/io.h"
#include "mat5.h"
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

/* ---- verification: the file parsed as MAT 5 (mat5.h) and compared with what was meant,
 * element by element, byte for byte ---- */
typedef hs_mat5_cursor cursor;

static uint32_t le32(const unsigned char *b) { /* the file written is little-endian */
  const hs_mat5_cursor le = {NULL, 0, 0, 0};
  return hs_mat5_u32(&le, b);
}

/* Enters the next miMATRIX of c and checks its flags, dimensions and name; *inner is its
 * content after the name. */
static int open_matrix(cursor *c, cursor *inner, int cls, uint32_t rows, uint32_t cols,
                       const char *name) {
  uint32_t type, n;
  const unsigned char *d;
  if (hs_mat5_next(c, &type, &d, &n) || type != MI_MATRIX) return -1;
  *inner = (cursor){c->b, (size_t)(d - c->b), (size_t)(d - c->b) + n, 0};
  if (hs_mat5_next(inner, &type, &d, &n) || type != MI_UINT32 || n != 8 || (int)(d[0] & 0xffu) != cls)
    return -1;
  if (hs_mat5_next(inner, &type, &d, &n) || type != MI_INT32 || n != 8 || le32(d) != rows ||
      le32(d + 4) != cols)
    return -1;
  if (hs_mat5_next(inner, &type, &d, &n) || type != MI_INT8 || n != strlen(name) ||
      memcmp(d, name, n) != 0)
    return -1;
  return 0;
}

static int check_char(cursor *c, const char *name, const char *text) {
  const uint32_t len = (uint32_t)strlen(text);
  cursor in;
  if (open_matrix(c, &in, MX_CHAR, 1, len, name)) return -1;
  if (in.pos == in.end) return len == 0 ? 0 : -1; /* an empty text may have no data */
  uint32_t type, n;
  const unsigned char *d;
  if (hs_mat5_next(&in, &type, &d, &n) || (type != MI_UTF8 && type != MI_UINT8) || n != len ||
      memcmp(d, text, len) != 0)
    return -1;
  return in.pos == in.end ? 0 : -1;
}

static int check_column(cursor *c, const hs_table *t, int j) {
  char name[64];
  hs_mat_identifier(t->cols[j].name, name, sizeof name);
  cursor in;
  if (open_matrix(c, &in, MX_DOUBLE, (uint32_t)t->nrows, 1, name)) return -1;
  uint32_t type, n;
  const unsigned char *d;
  if (hs_mat5_next(&in, &type, &d, &n) || type != MI_DOUBLE || n != 8u * (uint32_t)t->nrows)
    return -1;
  for (long i = 0; i < t->nrows; ++i) { /* the file is little-endian, like this machine */
    double v = table_value(t, i, j);
    if (memcmp(d + 8 * i, &v, 8) != 0) return -1;
  }
  return in.pos == in.end ? 0 : -1;
}

static int check_struct(cursor *c, const char *name, const hs_table *t, int which) {
  cursor in;
  if (open_matrix(c, &in, MX_STRUCT, 1, 1, name)) return -1;
  uint32_t type, n, len;
  const unsigned char *d;
  if (hs_mat5_next(&in, &type, &d, &n) || type != MI_INT32 || n != 4) return -1;
  len = le32(d);
  if (len == 0 || hs_mat5_next(&in, &type, &d, &n) || type != MI_INT8 ||
      n != len * (uint32_t)t->ncols)
    return -1;
  for (int j = 0; j < t->ncols; ++j) {
    char id[64];
    hs_mat_identifier(t->cols[j].name, id, sizeof id);
    const size_t k = strlen(id);
    if (k >= len || memcmp(d + (size_t)j * len, id, k) != 0 || d[(size_t)j * len + k]) return -1;
  }
  for (int j = 0; j < t->ncols; ++j) {
    const char *s = which ? t->cols[j].description : t->cols[j].unit;
    if (check_char(&in, "", s ? s : "")) return -1;
  }
  return in.pos == in.end ? 0 : -1;
}

/* NULL if the file at path holds exactly the variables written, else what is wrong. */
static const char *verify(const char *path, const hs_table *t, const char_var *chars,
                          int nchars) {
  int fd = open(path, O_RDONLY | O_CLOEXEC);
  if (fd < 0) return "cannot be opened again";
  struct stat st;
  const char *bad = NULL;
  void *map = MAP_FAILED;
  if (fstat(fd, &st) != 0) bad = "cannot be read back";
  else if (st.st_size < 128) bad = "is shorter than its header";
  else if ((map = mmap(NULL, (size_t)st.st_size, PROT_READ, MAP_PRIVATE, fd, 0)) == MAP_FAILED)
    bad = "cannot be read back";
  close(fd);
  if (bad) return bad;
  cursor c = {map, 128, (size_t)st.st_size, 0};
  const unsigned char *h = c.b;
  if (h[124] != 0x00 || h[125] != 0x01 || h[126] != 'I' || h[127] != 'M')
    bad = "has no MAT 5 header";
  for (int j = 0; !bad && j < t->ncols; ++j)
    if (check_column(&c, t, j)) bad = "does not read back as written (a column)";
  if (!bad && (check_struct(&c, "units", t, 0) || check_struct(&c, "descriptions", t, 1)))
    bad = "does not read back as written (units, descriptions)";
  for (int k = 0; !bad && k < nchars; ++k)
    if (check_char(&c, chars[k].name, chars[k].text)) bad = "does not read back as written";
  if (!bad && c.pos != c.end) bad = "holds more than was written";
  munmap(map, (size_t)st.st_size);
  return bad;
}

static int write_mat(const char *path, const hs_table *t, const char_var *chars, int nchars,
                     hs_error *err) {
  if (t->ncols < 1 || t->nrows < 0)
    return hs_error_set(err, HS_EINVAL, "%s: empty table (%d columns)", path, t->ncols);
  if (strcmp(path, "-") == 0)
    return hs_error_set(err, HS_EINVAL, "-: a MAT file cannot be written to standard output");
  if (!hs_matio_load(err)) return HS_EIO;
  hs_outfile o;
  int rc = hs_outfile_begin_named(&o, path, err); /* matio writes it by name */
  if (rc) return rc;
  errno = 0;
  /* the header names the count of variables (the columns, the two structs, the texts):
   * a reader tells a file cut short at a variable's end from a complete one by it */
  char header[116];
  snprintf(header, sizeof header, "hscara simulation record, %d variables", t->ncols + 2 + nchars);
  mat_t *mat = Mat_CreateVer(o.tmp_path, header, MAT_FT_MAT5);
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
  if (!what) what = verify(o.tmp_path, t, chars, nchars);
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
