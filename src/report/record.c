/* Records read back from CSV and MAT files (record.h). */
#define _POSIX_C_SOURCE 200809L
#include "record.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "io/mat5.h"
#include "io/matio_lazy.h"

char *hs_report_strdup(const char *s) {
  if (!s) return NULL;
  size_t n = strlen(s) + 1;
  char *d = malloc(n);
  if (d) memcpy(d, s, n);
  return d;
}

void hs_recfile_free(hs_recfile *r) {
  if (!r) return;
  for (int j = 0; j < r->ncols; ++j) {
    if (r->names) free(r->names[j]);
    if (r->units) free(r->units[j]);
  }
  free(r->names);
  free(r->units);
  free(r->data);
  free(r->version);
  free(r->commit);
  free(r->command);
  free(r->date_utc);
  free(r->scenario_name);
  free(r->scenario);
  memset(r, 0, sizeof *r);
}

int hs_recfile_col(const hs_recfile *r, const char *name) {
  for (int j = 0; j < r->ncols; ++j)
    if (strcmp(r->names[j], name) == 0) return j;
  return -1;
}

static const char *library_unit(const char *name) {
  int j = hs_record_column_index(name);
  return j >= 0 ? hs_record_columns()[j].unit : "";
}

/* Allocates names/units for ncols columns (data separately). */
static int alloc_columns(hs_recfile *r, int ncols, hs_error *err) {
  r->ncols = ncols;
  r->names = calloc((size_t)ncols, sizeof *r->names);
  r->units = calloc((size_t)ncols, sizeof *r->units);
  if (!r->names || !r->units) return hs_error_set(err, HS_ENOMEM, "%s: out of memory", r->path);
  return HS_OK;
}

int hs_recfile_from_record(const hs_record *rec, const char *name, hs_recfile *r,
                           hs_error *err) {
  memset(r, 0, sizeof *r);
  snprintf(r->path, sizeof r->path, "%s", name ? name : "record");
  int rc = alloc_columns(r, rec->ncol, err);
  if (rc) goto fail;
  r->nrows = rec->nrow;
  r->data = malloc(sizeof(double) * (size_t)(rec->nrow > 0 ? rec->nrow : 1) * (size_t)rec->ncol);
  if (!r->data) {
    rc = hs_error_set(err, HS_ENOMEM, "%s: out of memory", r->path);
    goto fail;
  }
  const hs_record_column *c = hs_record_columns();
  for (int j = 0; j < rec->ncol; ++j) {
    r->names[j] = hs_report_strdup(c[j].name);
    r->units[j] = hs_report_strdup(c[j].unit);
    if (!r->names[j] || !r->units[j]) {
      rc = hs_error_set(err, HS_ENOMEM, "%s: out of memory", r->path);
      goto fail;
    }
    for (long i = 0; i < rec->nrow; ++i) r->data[j * rec->nrow + i] = rec->data[i * rec->ncol + j];
  }
  return HS_OK;
fail:
  hs_recfile_free(r);
  return rc;
}

/* ------------------------------------------------------------------ CSV */

/* The whole file (a record is a regular file: its size is known up front). */
static char *slurp(const char *path, hs_error *err, int *rc) {
  FILE *f = fopen(path, "rb");
  if (!f) {
    *rc = hs_error_set(err, HS_EIO, "%s: cannot open: %s", path, strerror(errno));
    return NULL;
  }
  long size = fseek(f, 0, SEEK_END) == 0 ? ftell(f) : -1;
  char *buf = size >= 0 && fseek(f, 0, SEEK_SET) == 0 ? malloc((size_t)size + 1) : NULL;
  size_t got = buf ? fread(buf, 1, (size_t)size, f) : 0;
  fclose(f);
  if (!buf || got != (size_t)size) {
    free(buf);
    *rc = hs_error_set(err, size < 0 ? HS_EIO : HS_ENOMEM, "%s: cannot read (not a regular "
                       "file, or out of memory)", path);
    return NULL;
  }
  buf[got] = '\0';
  if (memchr(buf, '\0', got)) {
    free(buf);
    *rc = hs_error_set(err, HS_EPARSE, "%s: not a text file (NUL byte)", path);
    return NULL;
  }
  *rc = HS_OK;
  return buf;
}

/* Appends line (len bytes) and a newline to the growing string *s. */
static int append_line(char **s, size_t *len, size_t *cap, const char *line, size_t n) {
  if (*len + n + 2 > *cap) {
    size_t nc = (*cap ? *cap : 1024);
    while (*len + n + 2 > nc) nc *= 2;
    char *ns = realloc(*s, nc);
    if (!ns) return -1;
    *s = ns;
    *cap = nc;
  }
  memcpy(*s + *len, line, n);
  *len += n;
  (*s)[(*len)++] = '\n';
  (*s)[*len] = '\0';
  return 0;
}

static char *dup_range(const char *s, size_t n) {
  while (n > 0 && (s[n - 1] == ' ' || s[n - 1] == '\r' || s[n - 1] == '\t')) --n;
  char *d = malloc(n + 1);
  if (d) {
    memcpy(d, s, n);
    d[n] = '\0';
  }
  return d;
}

/* "# key: value" -> the field it fills, or NULL. */
static char **provenance_field(hs_recfile *r, const char *key, size_t klen) {
  static const struct { const char *key; size_t off; } keys[] = {
      {"version", offsetof(hs_recfile, version)},
      {"commit", offsetof(hs_recfile, commit)},
      {"command", offsetof(hs_recfile, command)},
      {"date_utc", offsetof(hs_recfile, date_utc)},
      {"scenario_name", offsetof(hs_recfile, scenario_name)},
  };
  for (size_t k = 0; k < sizeof keys / sizeof keys[0]; ++k)
    if (strlen(keys[k].key) == klen && strncmp(keys[k].key, key, klen) == 0)
      return (char **)(void *)((char *)r + keys[k].off);
  return NULL;
}

/* Counts comma-separated fields of a line. */
static int count_fields(const char *s, size_t n) {
  int c = 1;
  for (size_t i = 0; i < n; ++i) c += s[i] == ',';
  return c;
}

static int read_csv(const char *path, hs_recfile *r, hs_error *err) {
  int rc;
  char *text = slurp(path, err, &rc);
  if (!text) return rc;
  char *units_line = NULL, *scen = NULL;
  size_t scen_len = 0, scen_cap = 0;
  int in_scenario = 0;
  long lineno = 0, header_line = 0;
  char *p = text, *header = NULL;
  size_t header_len = 0;
  /* pass 1: provenance and header; count data rows */
  long nrows = 0;
  char *data_start = NULL;
  while (*p) {
    char *eol = strchr(p, '\n');
    size_t n = eol ? (size_t)(eol - p) : strlen(p);
    ++lineno;
    if (n > 0 && p[n - 1] == '\r') --n;
    if (!header && p[0] == '#') {
      if (in_scenario) {
        /* each scenario line is written as "#   " + line */
        size_t skip = n >= 4 && strncmp(p, "#   ", 4) == 0 ? 4 : 1;
        while (skip < n && skip < 4 && p[skip] == ' ') ++skip;
        if (append_line(&scen, &scen_len, &scen_cap, p + skip, n - (skip < n ? skip : n))) {
          rc = hs_error_set(err, HS_ENOMEM, "%s: out of memory", path);
          goto done;
        }
      } else if (n >= 16 && strncmp(p, "# hscara-record ", 16) == 0) {
        long f = strtol(p + 16, NULL, 10); /* strtol: atoi's overflow is undefined */
        r->format = f < 0 ? 0 : f > 1000 ? 1000 : (int)f;
      } else if (n > 2) {
        const char *key = p + 2, *colon = memchr(key, ':', n - 2);
        if (colon) {
          size_t klen = (size_t)(colon - key);
          const char *val = colon + 1;
          while (val < p + n && *val == ' ') ++val;
          size_t vlen = (size_t)(p + n - val);
          char **field = provenance_field(r, key, klen);
          if (klen == 8 && strncmp(key, "scenario", 8) == 0) {
            in_scenario = 1;
          } else if (klen == 5 && strncmp(key, "units", 5) == 0) {
            free(units_line);
            units_line = dup_range(val, vlen);
          } else if (field) {
            free(*field);
            *field = dup_range(val, vlen);
          }
        }
      }
    } else if (!header) {
      if (n == 0) { /* blank lines before the header are tolerated */
        p = eol ? eol + 1 : p + strlen(p);
        continue;
      }
      header = p;
      header_len = n;
      header_line = lineno;
      data_start = eol ? eol + 1 : p + strlen(p);
    } else if (n > 0) {
      ++nrows;
    }
    p = eol ? eol + 1 : p + strlen(p);
  }
  if (!header) {
    rc = hs_error_set(err, HS_EPARSE, "%s: no header line of column names", path);
    goto done;
  }
  const int ncols = count_fields(header, header_len);
  if ((rc = alloc_columns(r, ncols, err))) goto done;
  {
    const char *s = header;
    for (int j = 0; j < ncols; ++j) {
      const char *e = memchr(s, ',', (size_t)(header + header_len - s));
      size_t len = e ? (size_t)(e - s) : (size_t)(header + header_len - s);
      while (len > 0 && *s == ' ') ++s, --len;
      r->names[j] = dup_range(s, len);
      if (!r->names[j]) {
        rc = hs_error_set(err, HS_ENOMEM, "%s: out of memory", path);
        goto done;
      }
      if (!r->names[j][0]) {
        rc = hs_error_set(err, HS_EPARSE, "%s:%ld: column %d has no name", path, header_line,
                          j + 1);
        goto done;
      }
      s = e ? e + 1 : s + len;
    }
  }
  /* units: from the provenance line (NAME=UNIT tokens, '_' for a space), else the table */
  for (int j = 0; j < ncols; ++j) {
    const char *u = NULL;
    char buf[64] = "";
    if (units_line) {
      size_t nl = strlen(r->names[j]);
      for (const char *t = units_line; *t;) {
        while (*t == ' ') ++t;
        const char *te = t;
        while (*te && *te != ' ') ++te;
        if ((size_t)(te - t) > nl + 1 && strncmp(t, r->names[j], nl) == 0 && t[nl] == '=') {
          size_t ul = (size_t)(te - t) - nl - 1;
          if (ul >= sizeof buf) ul = sizeof buf - 1;
          for (size_t k = 0; k < ul; ++k) buf[k] = t[nl + 1 + k] == '_' ? ' ' : t[nl + 1 + k];
          buf[ul] = '\0';
          u = buf;
          break;
        }
        t = te;
      }
    }
    r->units[j] = hs_report_strdup(u ? u : library_unit(r->names[j]));
    if (!r->units[j]) {
      rc = hs_error_set(err, HS_ENOMEM, "%s: out of memory", path);
      goto done;
    }
  }
  r->nrows = nrows;
  r->data = malloc(sizeof(double) * (size_t)(nrows > 0 ? nrows : 1) * (size_t)ncols);
  if (!r->data) {
    rc = hs_error_set(err, HS_ENOMEM, "%s: out of memory (%ld rows)", path, nrows);
    goto done;
  }
  /* pass 2: the numbers: finite, t increasing from row to row */
  lineno = header_line;
  long i = 0;
  const int tcol = hs_recfile_col(r, "t");
  for (p = data_start; *p;) {
    char *eol = strchr(p, '\n');
    size_t n = eol ? (size_t)(eol - p) : strlen(p);
    ++lineno;
    if (n > 0 && p[n - 1] == '\r') --n;
    if (n > 0) {
      if (p[0] == '#') {
        rc = hs_error_set(err, HS_EPARSE, "%s:%ld: comment line inside the data", path, lineno);
        goto done;
      }
      int got = count_fields(p, n);
      if (got != ncols) {
        rc = hs_error_set(err, HS_EPARSE, "%s:%ld: %d values, but the header names %d columns",
                          path, lineno, got, ncols);
        goto done;
      }
      const char *s = p;
      for (int j = 0; j < ncols; ++j) {
        char *end;
        errno = 0;
        double v = strtod(s, &end);
        while (end < p + n && (*end == ' ' || *end == '\t')) ++end;
        const int bad = end == s || (end < p + n && *end != ',') || end > p + n;
        if (bad || !isfinite(v) || (j == tcol && i > 0 && !(v > r->data[(long)j * nrows + i - 1]))) {
          const char *fe = memchr(s, ',', (size_t)(p + n - s));
          int flen = (int)(fe ? fe - s : p + n - s);
          if (j == tcol && !bad && isfinite(v))
            rc = hs_error_set(err, HS_EPARSE, "%s:%ld:%ld: t = %.*s s does not increase (the row "
                              "before: %.10g s)", path, lineno, (long)(s - p) + 1,
                              flen > 40 ? 40 : flen, s, r->data[(long)j * nrows + i - 1]);
          else
            rc = hs_error_set(err, HS_EPARSE, "%s:%ld:%ld: '%.*s' is not a %snumber (column %s)",
                              path, lineno, (long)(s - p) + 1, flen > 40 ? 40 : flen, s,
                              bad ? "" : "finite ", r->names[j]);
          goto done;
        }
        r->data[(long)j * nrows + i] = v;
        s = end + 1;
      }
      ++i;
    }
    p = eol ? eol + 1 : p + strlen(p);
  }
  r->scenario = scen;
  scen = NULL;
  rc = HS_OK;
done:
  free(text);
  free(units_line);
  free(scen);
  return rc;
}

/* ------------------------------------------------------------------ MAT */

/* A char variable as a C string into *out (1-byte or 2-byte storage; non-ASCII becomes
 * '?'); *out NULL if v is absent or not text. An error (naming what) when its dimensions
 * declare more characters than it holds. */
static int mat_string(const matvar_t *v, const char *path, const char *what, char **out,
                      hs_error *err) {
  *out = NULL;
  if (!v || v->class_type != MAT_C_CHAR) return HS_OK;
  size_t n = 1;
  for (int k = 0; k < v->rank; ++k) {
    if (v->dims[k] && n > ((size_t)-1 >> 1) / v->dims[k]) n = (size_t)-1 >> 1;
    else n *= v->dims[k];
  }
  if (v->rank < 1) n = 0;
  const size_t width = v->data_size == 2 ? 2 : 1;
  if (n > 0 && (!v->data || (v->data_size != 1 && v->data_size != 2) || n > v->nbytes / width))
    return hs_error_set(err, HS_EPARSE, "%s: %s: declares %zu characters but holds %zu bytes "
                        "(a damaged file)", path, what, n, v->data ? v->nbytes : (size_t)0);
  char *s = malloc(n + 1);
  if (!s) return hs_error_set(err, HS_ENOMEM, "%s: out of memory", path);
  for (size_t i = 0; i < n; ++i) {
    unsigned c = width == 2 ? ((const unsigned short *)v->data)[i] : ((const unsigned char *)v->data)[i];
    s[i] = (char)(c < 128 ? c : '?');
  }
  s[n] = '\0';
  *out = s;
  return HS_OK;
}

/* The column list (names and length) from the variables' headers: every real double
 * vector, all of them holding no more than max_values values together. */
static int mat_columns(mat_t *mat, const char *path, double max_values, hs_recfile *r,
                       hs_error *err) {
  int rc = HS_OK, cap = 0;
  matvar_t *info;
  r->nrows = -1;
  while (rc == HS_OK && (info = Mat_VarReadNextInfo(mat)) != NULL) {
    const int is_col = info->class_type == MAT_C_DOUBLE && info->rank == 2 && !info->isComplex &&
                       (info->dims[1] == 1 || info->dims[0] == 1);
    const double len = is_col ? (double)info->dims[0] * (double)info->dims[1] : 0.0;
    if (!is_col) {
    } else if (!info->name || !info->name[0]) {
      rc = hs_error_set(err, HS_EPARSE, "%s: column %d has no name", path, r->ncols + 1);
    } else if (len * (r->ncols + 1) > max_values) {
      rc = hs_error_set(err, HS_EPARSE, "%s: column '%s': the columns declare %.0f values, more "
                        "than the file can hold", path, info->name, len * (r->ncols + 1));
    } else if (r->nrows >= 0 && (long)len != r->nrows) {
      rc = hs_error_set(err, HS_EPARSE, "%s: column '%s' has %.0f rows, the others %ld", path,
                        info->name, len, r->nrows);
    } else {
      r->nrows = (long)len;
      if (r->ncols == cap) {
        cap = cap ? 2 * cap : 64;
        char **nn = realloc(r->names, sizeof *nn * (size_t)cap);
        if (nn) r->names = nn;
        char **nu = nn ? realloc(r->units, sizeof *nu * (size_t)cap) : NULL;
        if (nu) r->units = nu;
        if (!nn || !nu) rc = hs_error_set(err, HS_ENOMEM, "%s: out of memory", path);
      }
      if (!rc) {
        r->units[r->ncols] = NULL;
        r->names[r->ncols] = hs_report_strdup(info->name);
        if (!r->names[r->ncols++]) rc = hs_error_set(err, HS_ENOMEM, "%s: out of memory", path);
      }
    }
    Mat_VarFree(info);
  }
  if (!rc && r->ncols == 0)
    rc = hs_error_set(err, HS_EPARSE, "%s: no column vectors of doubles", path);
  if (!rc && r->nrows < 0) r->nrows = 0;
  return rc;
}

/* The units: the struct `units` (one text field per column) when the record has it, each
 * of its fields a column of the file; else the library's table by name. */
static int mat_units(mat_t *mat, const char *path, hs_recfile *r, hs_error *err) {
  matvar_t *units = Mat_VarRead(mat, "units");
  const int have = units && units->class_type == MAT_C_STRUCT;
  int rc = HS_OK;
  if (r->version && !have)
    rc = hs_error_set(err, HS_EPARSE, "%s: an hscara record without its struct 'units' (a "
                      "damaged file)", path);
  char *const *fields = have ? Mat_VarGetStructFieldnames(units) : NULL;
  const unsigned nf = have && fields ? Mat_VarGetNumberOfFields(units) : 0;
  for (unsigned k = 0; !rc && k < nf; ++k)
    if (!fields[k] || hs_recfile_col(r, fields[k]) < 0)
      rc = hs_error_set(err, HS_EPARSE, "%s: 'units' names a column '%s' that the file lacks "
                        "(a damaged file)", path, fields[k] ? fields[k] : "");
  for (int j = 0; !rc && j < r->ncols; ++j) {
    char what[300];
    snprintf(what, sizeof what, "units.%s", r->names[j]);
    rc = mat_string(have ? Mat_VarGetStructFieldByName(units, r->names[j], 0) : NULL, path, what,
                    &r->units[j], err);
    if (!rc && !r->units[j]) r->units[j] = hs_report_strdup(library_unit(r->names[j]));
    if (!rc && !r->units[j]) rc = hs_error_set(err, HS_ENOMEM, "%s: out of memory", path);
  }
  Mat_VarFree(units);
  return rc;
}

static int read_mat(const char *path, hs_recfile *r, hs_error *err) {
  if (!hs_matio_load(err)) return HS_EIO;
  double size = 0;
  int rc = hs_mat5_check_file(path, &size, err);
  if (rc) return rc;
  mat_t *mat = Mat_Open(path, MAT_ACC_RDONLY);
  if (!mat) return hs_error_set(err, HS_EIO, "%s: cannot open as a MAT file", path);
  rc = mat_columns(mat, path, size * HS_MAT_MAX_EXPANSION / sizeof(double), r, err);
  if (!rc) {
    r->data = malloc(sizeof(double) * (size_t)(r->nrows > 0 ? r->nrows : 1) * (size_t)r->ncols);
    if (!r->data) rc = hs_error_set(err, HS_ENOMEM, "%s: out of memory", path);
  }
  for (int j = 0; !rc && j < r->ncols; ++j) {
    matvar_t *v = Mat_VarRead(mat, r->names[j]);
    const size_t need = sizeof(double) * (size_t)r->nrows;
    if (!v || (r->nrows > 0 && !v->data) || v->class_type != MAT_C_DOUBLE || v->isComplex ||
        v->rank != 2 || v->dims[0] * v->dims[1] != (size_t)r->nrows ||
        (r->nrows > 0 && (v->data_size != (int)sizeof(double) || v->nbytes < need)))
      rc = hs_error_set(err, HS_EPARSE, "%s: column '%s' cannot be read as the %ld doubles it "
                        "declares (a damaged file)", path, r->names[j], r->nrows);
    else if (r->nrows > 0)
      memcpy(r->data + (long)j * r->nrows, v->data, need);
    Mat_VarFree(v);
  }
  static const char *const vars[] = {"hscara_version", "hscara_commit", "command",
                                     "date_utc", "scenario_name", "scenario"};
  char **fields[] = {&r->version, &r->commit, &r->command, &r->date_utc, &r->scenario_name,
                     &r->scenario};
  for (int k = 0; !rc && k < 6; ++k) {
    matvar_t *v = Mat_VarRead(mat, vars[k]);
    rc = mat_string(v, path, vars[k], fields[k], err);
    Mat_VarFree(v);
  }
  if (!rc && r->version) r->format = 1;
  if (!rc) rc = mat_units(mat, path, r, err);
  Mat_Close(mat);
  return rc;
}

/* What every record must be, CSV or MAT: rows, a time column t, distinct column names,
 * and (MAT: the CSV reader checks them as it reads, naming the line) every value finite
 * and t increasing from row to row. */
static int check_record(hs_recfile *r, int values, hs_error *err) {
  if (r->nrows < 1) return hs_error_set(err, HS_EPARSE, "%s: the record has no rows", r->path);
  const int tcol = hs_recfile_col(r, "t");
  if (tcol < 0) return hs_error_set(err, HS_EPARSE, "%s: no time column 't'", r->path);
  for (int j = 1; j < r->ncols; ++j)
    for (int k = 0; k < j; ++k)
      if (strcmp(r->names[j], r->names[k]) == 0)
        return hs_error_set(err, HS_EPARSE, "%s: column %d '%s' repeats column %d", r->path,
                            j + 1, r->names[j], k + 1);
  for (int j = 0; values && j < r->ncols; ++j) {
    const double *c = hs_recfile_column(r, j);
    for (long i = 0; i < r->nrows; ++i) {
      if (!isfinite(c[i]))
        return hs_error_set(err, HS_EPARSE, "%s: column '%s', row %ld: %g is not a finite "
                            "number", r->path, r->names[j], i + 1, c[i]);
      if (j == tcol && i > 0 && !(c[i] > c[i - 1]))
        return hs_error_set(err, HS_EPARSE, "%s: column 't', row %ld: t = %.10g s does not "
                            "increase (the row before: %.10g s)", r->path, i + 1, c[i], c[i - 1]);
    }
  }
  return HS_OK;
}

int hs_recfile_read(const char *path, hs_recfile *r, hs_error *err) {
  memset(r, 0, sizeof *r);
  if (snprintf(r->path, sizeof r->path, "%s", path) >= (int)sizeof r->path)
    return hs_error_set(err, HS_EINVAL, "%s: path too long", path);
  size_t n = strlen(path);
  const int mat = n > 4 && strcmp(path + n - 4, ".mat") == 0;
  int rc = mat ? read_mat(path, r, err) : read_csv(path, r, err);
  if (!rc) rc = check_record(r, mat, err);
  if (rc) hs_recfile_free(r);
  return rc;
}
