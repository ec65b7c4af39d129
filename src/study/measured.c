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
  free(m->base);
  m->base = NULL;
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

/* ---- units of a log's columns: name, factor to SI, the SI unit (as the record's
 * column table spells it) */
typedef struct unit_def {
  const char *name;
  double factor;
  const char *si;
} unit_def;

#define HS_PI 3.14159265358979323846
static const unit_def k_units[] = {
    {"s", 1.0, "s"}, {"ms", 1e-3, "s"}, {"us", 1e-6, "s"}, {"min", 60.0, "s"},
    {"rad", 1.0, "rad"}, {"mrad", 1e-3, "rad"}, {"deg", HS_PI / 180.0, "rad"},
    {"rad/s", 1.0, "rad/s"}, {"deg/s", HS_PI / 180.0, "rad/s"}, {"rpm", HS_PI / 30.0, "rad/s"},
    {"Pa", 1.0, "Pa"}, {"kPa", 1e3, "Pa"}, {"MPa", 1e6, "Pa"}, {"bar", 1e5, "Pa"},
    {"mbar", 1e2, "Pa"}, {"psi", 6894.757293168361, "Pa"},
    {"m", 1.0, "m"}, {"cm", 1e-2, "m"}, {"mm", 1e-3, "m"}, {"um", 1e-6, "m"},
    {"m/s", 1.0, "m/s"}, {"mm/s", 1e-3, "m/s"},
    {"m^3/s", 1.0, "m^3/s"}, {"L/s", 1e-3, "m^3/s"}, {"L/min", 1e-3 / 60.0, "m^3/s"},
    {"l/min", 1e-3 / 60.0, "m^3/s"}, {"cm^3/s", 1e-6, "m^3/s"},
    {"N m", 1.0, "N m"}, {"Nm", 1.0, "N m"}, {"N*m", 1.0, "N m"}, {"kN m", 1e3, "N m"},
    {"-", 1.0, "-"}, {"%", 1e-2, "-"},
    {"V", 1.0, "V or A"}, {"mV", 1e-3, "V or A"}, {"A", 1.0, "V or A"}, {"mA", 1e-3, "V or A"},
};

int hs_measured_unit(const char *unit, const char *si, double *factor, char *why, size_t n) {
  const unit_def *u = NULL;
  for (size_t i = 0; i < sizeof k_units / sizeof k_units[0]; ++i)
    if (strcmp(k_units[i].name, unit) == 0) u = &k_units[i];
  if (!u || strcmp(u->si, si) != 0) {
    /* the units this column takes, for the message */
    char list[256] = "";
    size_t used = 0;
    for (size_t i = 0; i < sizeof k_units / sizeof k_units[0] && used < sizeof list; ++i)
      if (strcmp(k_units[i].si, si) == 0) {
        int w = snprintf(list + used, sizeof list - used, "%s%s", used ? ", " : "", k_units[i].name);
        if (w > 0) used += (size_t)w;
      }
    if (!u) snprintf(why, n, "unknown unit '%.40s' (a column in %s takes: %s)", unit, si, list);
    else snprintf(why, n, "unit '%.40s' is of %s, the column is in %s (it takes: %s)", unit, u->si,
                  si, list);
    return -1;
  }
  *factor = u->factor;
  return 0;
}

int hs_measured_read(const char *path, const char *const *columns, int ncols, hs_measured *m,
                     hs_error *err) {
  hs_measured_map map;
  memset(&map, 0, sizeof map);
  map.time_name = "t";
  map.time_scale = 1.0;
  map.ncols = ncols;
  for (int c = 0; c < ncols && c < HS_STUDY_MAX_COLUMNS; ++c) {
    map.log_name[c] = columns[c];
    map.record_name[c] = columns[c];
    map.scale[c] = 1.0;
  }
  return hs_measured_read_map(path, &map, m, err);
}

int hs_measured_read_map(const char *path, const hs_measured_map *map, hs_measured *m,
                         hs_error *err) {
  const int ncols = map->ncols;
  const char *const *columns = map->log_name;
  memset(m, 0, sizeof *m);
  snprintf(m->path, sizeof m->path, "%s", path);
  if (ncols < 1 || ncols > HS_STUDY_MAX_COLUMNS)
    return hs_error_set(err, HS_EINVAL, "%s: 1 to %d measured columns", path, HS_STUDY_MAX_COLUMNS);
  for (int c = 0; c < ncols; ++c) {
    m->rec_col[c] = hs_record_column_index(map->record_name[c]);
    if (m->rec_col[c] < 0)
      return hs_error_set(err, HS_EINVAL, "%s: '%s' is not a record column (hscara run "
                          "--columns)", path, map->record_name[c]);
  }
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
    if (!strchr(line, '\n') && !feof(f)) {
      rc = hs_error_set(err, HS_EPARSE, "%s:%d: a line longer than %d bytes", path, lineno,
                        LINE_MAX_LEN - 2);
      break;
    }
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
        if (strcmp(field[j], map->time_name) == 0) tcol = j;
      if (tcol < 0) {
        rc = hs_error_set(err, HS_EPARSE, "%s:%d: no column '%s' (time) in the header", path,
                          lineno, map->time_name);
        break;
      }
      for (int c = 0; c < ncols && rc == HS_OK; ++c) {
        where[c] = -1;
        for (int j = 0; j < n; ++j)
          if (strcmp(field[j], columns[c]) == 0) where[c] = j;
        if (where[c] < 0)
          rc = hs_error_set(err, HS_EPARSE, "%s:%d: no column '%s' in the header", path, lineno,
                            columns[c]);
      }
      continue;
    }
    if (n != nfields) {
      rc = hs_error_set(err, HS_EPARSE, "%s:%d: %d fields, the header has %d", path, lineno, n,
                        nfields);
      break;
    }
    if (m->nrows == cap) {
      if (cap >= 10000000L) {
        rc = hs_error_set(err, HS_EPARSE, "%s:%d: more than %ld data rows", path, lineno, cap);
        break;
      }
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
      const int j = c == ncols ? tcol : where[c];
      const char *s = field[j];
      char *end;
      errno = 0;
      v[c] = strtod(s, &end) * (c == ncols ? map->time_scale : map->scale[c]);
      if (end == s || *end || !isfinite(v[c]))
        rc = hs_error_set(err, HS_EPARSE, "%s:%d: column '%s' (field %d): '%s' is not a number",
                          path, lineno, c == ncols ? map->time_name : columns[c], j + 1, s);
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

/* Calls f(ctx, c, k, e) with e = simulated minus measured of column c at measured row k
 * for every measured time the record covers (the record interpolated linearly). */
static void walk(const hs_measured *m, const hs_record *r, int c,
                 void (*f)(void *ctx, long k, double e), void *ctx) {
  const int nc = r->ncol, col = m->rec_col[c];
  const double *d = r->data;
  const double t0 = d[HS_REC_T], h = d[nc + HS_REC_T] - t0, t_end = d[(r->nrow - 1) * nc];
  for (long k = 0; k < m->nrows; ++k) {
    const double t = m->t[k];
    if (t < t0 || t > t_end + 1e-12 * h) continue;
    /* record rows are equally spaced (solver.output_interval_s) */
    long j = (long)floor((t - t0) / h);
    if (j >= r->nrow - 1) j = r->nrow - 2;
    if (j < 0) j = 0;
    const double ta = d[j * nc], w = (t - ta) / h;
    const double ys = d[j * nc + col] + w * (d[(j + 1) * nc + col] - d[j * nc + col]);
    f(ctx, k, ys - m->y[k * m->ncols + c]);
  }
}

typedef struct sumsq {
  double sum;
  long n;
} sumsq;

static void add_square(void *ctx, long k, double e) {
  (void)k;
  sumsq *s = ctx;
  s->sum += e * e;
  ++s->n;
}

double hs_measured_rms(const hs_measured *m, const hs_record *r, int c) {
  if (!m || c < 0 || c >= m->ncols || r->nrow < 2) return NAN;
  sumsq s = {0.0, 0};
  walk(m, r, c, add_square, &s);
  return s.n ? sqrt(s.sum / (double)s.n) : NAN;
}

typedef struct collect {
  double *out, w;
  long n, cap;
} collect;

static void put(void *ctx, long k, double e) {
  (void)k;
  collect *c = ctx;
  if (c->out && c->n < c->cap) c->out[c->n] = c->w * e;
  ++c->n;
}

long hs_measured_residuals(const hs_measured *m, const hs_record *r, double *out, long cap) {
  if (!m || r->nrow < 2) return 0;
  collect c = {out, 1.0, 0, cap};
  for (int col = 0; col < m->ncols; ++col) {
    c.w = m->weight[col];
    walk(m, r, col, put, &c);
  }
  return c.n;
}

void hs_measured_add_metrics(const hs_measured *m, const hs_record *r, int slot0, double *rms,
                             double *slots, int nslots, double *ssr) {
  for (int c = 0; c < m->ncols; ++c) {
    sumsq s = {0.0, 0};
    if (r->nrow >= 2) walk(m, r, c, add_square, &s);
    const double v = s.n ? sqrt(s.sum / (double)s.n) : NAN;
    if (slot0 + c < nslots) slots[slot0 + c] = v;
    *rms += m->weight[c] * v;
    *ssr += s.n ? m->weight[c] * m->weight[c] * s.sum : NAN;
  }
}
