/* Measured records for identification: a CSV time table (the columns of `hscara run`'s
 * record, any subset, `t` among them; '#' lines are comments, as in hscara's own
 * records) compared with a simulated record at the measured times. */
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../io/yamltree.h"
#include "hscara/study.h"

#define LINE_MAX_LEN 65536
#define MAX_FIELDS 64

void hs_measured_free(hs_measured *m) {
  if (!m) return;
  free(m->t);
  free(m->y);
  m->t = m->y = NULL;
  m->nrows = 0;
}

/* Splits line in place at commas; returns the number of fields. */
static int split(char *line, char **field, int max) {
  int n = 0;
  char *s = line;
  for (;;) {
    if (n == max) return n + 1;
    while (*s == ' ' || *s == '\t') ++s;
    field[n++] = s;
    char *c = strchr(s, ',');
    char *end = c ? c : s + strlen(s);
    while (end > s && isspace((unsigned char)end[-1])) --end;
    char *next = c ? c + 1 : NULL;
    *end = '\0';
    if (!next) return n;
    s = next;
  }
}

int hs_measured_read(const char *path, const char *const *columns, int ncols, hs_measured *m,
                     hs_error *err) {
  snprintf(m->path, sizeof m->path, "%s", path);
  m->ncols = 0;
  m->nrows = 0;
  m->t = m->y = NULL;
  if (ncols < 1 || ncols > HS_STUDY_MAX_COLUMNS)
    return hs_error_set(err, HS_EINVAL, "%s: 1 to %d measured columns", path, HS_STUDY_MAX_COLUMNS);
  /* /dev/zero would be read for ever, one empty line after another */
  int rc = hs_yt_refuse_special(path, "a measured record (CSV)", err);
  if (rc) return rc;
  FILE *f = fopen(path, "r");
  if (!f) return hs_error_set(err, HS_EIO, "%s: cannot open: %s", path, strerror(errno));
  static char line[LINE_MAX_LEN];
  char *field[MAX_FIELDS + 1];
  int where[HS_STUDY_MAX_COLUMNS], tcol = -1, nfields = 0, lineno = 0;
  long cap = 0;
  while (fgets(line, sizeof line, f)) {
    ++lineno;
    if (line[0] == '#' || line[strspn(line, " \t\r\n")] == '\0') continue;
    line[strcspn(line, "\r\n")] = '\0';
    int n = split(line, field, MAX_FIELDS);
    if (nfields == 0) { /* the header */
      if (n > MAX_FIELDS) {
        rc = hs_error_set(err, HS_EPARSE, "%s:%d: more than %d columns", path, lineno, MAX_FIELDS);
        break;
      }
      nfields = n;
      for (int j = 0; j < n; ++j)
        if (strcmp(field[j], "t") == 0) tcol = j;
      if (tcol < 0) {
        rc = hs_error_set(err, HS_EPARSE, "%s:%d: no column 't' (time, s) in the header", path,
                          lineno);
        break;
      }
      for (int c = 0; c < ncols && rc == HS_OK; ++c) {
        int rec = hs_record_column_index(columns[c]);
        if (rec < 0) {
          rc = hs_error_set(err, HS_EINVAL, "%s: '%s' is not a record column (hscara run "
                            "--columns)", path, columns[c]);
          break;
        }
        where[c] = -1;
        for (int j = 0; j < n; ++j)
          if (strcmp(field[j], columns[c]) == 0) where[c] = j;
        if (where[c] < 0)
          rc = hs_error_set(err, HS_EPARSE, "%s:%d: no column '%s' in the header", path, lineno,
                            columns[c]);
        m->rec_col[c] = rec;
      }
      continue;
    }
    if (n != nfields) {
      rc = hs_error_set(err, HS_EPARSE, "%s:%d: %d fields, the header has %d", path, lineno, n,
                        nfields);
      break;
    }
    if (m->nrows == cap) {
      cap = cap ? 2 * cap : 1024;
      double *nt = realloc(m->t, sizeof(double) * (size_t)cap);
      if (nt) m->t = nt;
      double *ny = nt ? realloc(m->y, sizeof(double) * (size_t)cap * (size_t)ncols) : NULL;
      if (ny) m->y = ny;
      if (!nt || !ny) {
        rc = hs_error_set(err, HS_ENOMEM, "%s: out of memory", path);
        break;
      }
    }
    double v[HS_STUDY_MAX_COLUMNS + 1];
    for (int c = 0; c <= ncols && rc == HS_OK; ++c) {
      const char *s = field[c == ncols ? tcol : where[c]];
      char *end;
      errno = 0;
      v[c] = strtod(s, &end);
      if (end == s || *end || !isfinite(v[c]))
        rc = hs_error_set(err, HS_EPARSE, "%s:%d: '%s' is not a number", path, lineno, s);
    }
    if (rc) break;
    if (m->nrows > 0 && !(v[ncols] > m->t[m->nrows - 1])) {
      rc = hs_error_set(err, HS_EPARSE, "%s:%d: time %g s does not increase", path, lineno,
                        v[ncols]);
      break;
    }
    m->t[m->nrows] = v[ncols];
    memcpy(m->y + m->nrows * ncols, v, sizeof(double) * (size_t)ncols);
    ++m->nrows;
  }
  fclose(f);
  if (rc == HS_OK && m->nrows < 2)
    rc = hs_error_set(err, HS_EPARSE, "%s: fewer than 2 data rows", path);
  if (rc) {
    hs_measured_free(m);
    return rc;
  }
  m->ncols = ncols;
  /* default weights: 1 / RMS of each measured column, so that angles in rad and
   * pressures in Pa add up as relative errors */
  for (int c = 0; c < ncols; ++c) {
    double s = 0.0;
    for (long k = 0; k < m->nrows; ++k) s += m->y[k * ncols + c] * m->y[k * ncols + c];
    s = sqrt(s / (double)m->nrows);
    m->weight[c] = ncols == 1 ? 1.0 : (s > 0.0 ? 1.0 / s : 1.0);
  }
  return HS_OK;
}

double hs_measured_rms(const hs_measured *m, const hs_record *r, int c) {
  if (!m || c < 0 || c >= m->ncols || r->nrow < 2) return NAN;
  const int nc = r->ncol, col = m->rec_col[c];
  const double *d = r->data;
  const double t0 = d[HS_REC_T], h = d[nc + HS_REC_T] - t0, t_end = d[(r->nrow - 1) * nc];
  double sum = 0.0;
  long n = 0;
  for (long k = 0; k < m->nrows; ++k) {
    const double t = m->t[k];
    if (t < t0 || t > t_end + 1e-12 * h) continue;
    /* record rows are equally spaced (solver.output_interval_s) */
    long j = (long)floor((t - t0) / h);
    if (j >= r->nrow - 1) j = r->nrow - 2;
    if (j < 0) j = 0;
    const double ta = d[j * nc], w = (t - ta) / h;
    const double ys = d[j * nc + col] + w * (d[(j + 1) * nc + col] - d[j * nc + col]);
    const double e = ys - m->y[k * m->ncols + c];
    sum += e * e;
    ++n;
  }
  return n ? sqrt(sum / (double)n) : NAN;
}
