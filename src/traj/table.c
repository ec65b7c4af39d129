/* Time tables from CSV files: reading (once, at experiment creation) and evaluation
 * (allocation-free). See timetable.h. */
#define _POSIX_C_SOURCE 200809L
#include "hscara/timetable.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

void hs_timetable_free(hs_timetable *tb) {
  if (!tb) return;
  free(tb->t);
  free(tb->v);
  memset(tb, 0, sizeof *tb);
}

/* One line of the text: [s, e) without its line end. */
typedef struct line {
  const char *s, *e;
  long number; /* 1-based */
} line;

static int next_line(const char **cur, const char *end, line *ln) {
  if (*cur >= end) return 0;
  const char *s = *cur, *nl = memchr(s, '\n', (size_t)(end - s));
  const char *e = nl ? nl : end;
  *cur = nl ? nl + 1 : end;
  if (e > s && e[-1] == '\r') --e;
  ln->s = s;
  ln->e = e;
  ++ln->number;
  return 1;
}

static const char *skip_blank(const char *s, const char *e) {
  while (s < e && (*s == ' ' || *s == '\t')) ++s;
  return s;
}

/* Blank, or a comment. */
static int ignorable(const line *ln) {
  const char *s = skip_blank(ln->s, ln->e);
  return s == ln->e || *s == '#';
}

/* The number that is all of the cell [s, e) (blanks around allowed). */
static int cell_number(const char *s, const char *e, double *out) {
  s = skip_blank(s, e);
  while (e > s && (e[-1] == ' ' || e[-1] == '\t')) --e;
  if (s == e || e - s > 400) return 0;
  char buf[401];
  memcpy(buf, s, (size_t)(e - s));
  buf[e - s] = '\0';
  char *stop;
  errno = 0;
  double v = strtod(buf, &stop);
  if (*stop || errno == ERANGE || !isfinite(v)) return 0;
  *out = v;
  return 1;
}

static int count_cells(const line *ln) {
  int n = 1;
  for (const char *p = ln->s; p < ln->e; ++p) n += *p == ',';
  return n;
}

/* "traj.table.file: cmd.csv:5" */
static void where(char *buf, size_t n, const char *key, const char *name, long line_no) {
  snprintf(buf, n, "%s%s%s:%ld", key ? key : "", key ? ": " : "", name, line_no);
}

static void columns_text(char *buf, size_t n, int ncols, const char *const *colnames) {
  size_t used = 0;
  buf[0] = '\0';
  if (!colnames) {
    snprintf(buf, n, "time and %d value%s", ncols, ncols == 1 ? "" : "s");
    return;
  }
  for (int j = 0; j <= ncols && used < n; ++j) {
    int w = snprintf(buf + used, n - used, "%s%s", j ? ", " : "", colnames[j]);
    if (w < 0) break;
    used += (size_t)w;
  }
}

int hs_timetable_parse(hs_timetable *tb, const char *text, size_t len, const char *name,
                       int ncols, hs_interp interp, const char *key,
                       const char *const *colnames, hs_error *err) {
  memset(tb, 0, sizeof *tb);
  char at[HS_PATH_MAX + 128], cols[200];
  columns_text(cols, sizeof cols, ncols, colnames);
  if (ncols < 1 || ncols > HS_TIMETABLE_MAX_COLS)
    return hs_error_set(err, HS_EINVAL, "%s: %d value columns: must be 1 to %d", name, ncols,
                        HS_TIMETABLE_MAX_COLS);
  if (interp != HS_INTERP_LINEAR && interp != HS_INTERP_HOLD)
    return hs_error_set(err, HS_EINVAL, "%s: interpolation %d: must be linear or hold", name,
                        (int)interp);
  if (memchr(text, '\0', len))
    return hs_error_set(err, HS_EPARSE, "%s%s%s: a NUL byte: not a CSV text file", key ? key : "",
                        key ? ": " : "", name);
  /* pass 1: the rows that hold data, for an allocation of the exact size */
  const char *cur = text, *end = text + len;
  line ln = {NULL, NULL, 0};
  long rows = 0;
  int header_seen = 0;
  while (next_line(&cur, end, &ln)) {
    if (ignorable(&ln)) continue;
    double v;
    const char *comma = memchr(ln.s, ',', (size_t)(ln.e - ln.s));
    if (!header_seen && rows == 0 && !cell_number(ln.s, comma ? comma : ln.e, &v)) {
      header_seen = 1; /* column names */
      if (count_cells(&ln) != ncols + 1) {
        where(at, sizeof at, key, name, ln.number);
        return hs_error_set(err, HS_EPARSE, "%s: the header has %d columns; expected %d (%s)",
                            at, count_cells(&ln), ncols + 1, cols);
      }
      continue;
    }
    ++rows;
  }
  if (rows == 0)
    return hs_error_set(err, HS_EPARSE, "%s%s%s: no data rows; expected rows of %s", key ? key : "",
                        key ? ": " : "", name, cols);
  tb->t = malloc(sizeof(double) * (size_t)rows);
  tb->v = malloc(sizeof(double) * (size_t)rows * (size_t)ncols);
  if (!tb->t || !tb->v) {
    hs_timetable_free(tb);
    return hs_error_set(err, HS_ENOMEM, "%s: cannot allocate %ld rows", name, rows);
  }
  tb->ncols = ncols;
  tb->interp = interp;
  /* pass 2: the values */
  cur = text;
  ln.number = 0;
  header_seen = 0;
  long r = 0;
  while (next_line(&cur, end, &ln)) {
    if (ignorable(&ln)) continue;
    const char *comma = memchr(ln.s, ',', (size_t)(ln.e - ln.s));
    double first;
    if (!header_seen && r == 0 && !cell_number(ln.s, comma ? comma : ln.e, &first)) {
      header_seen = 1;
      continue;
    }
    where(at, sizeof at, key, name, ln.number);
    int n = count_cells(&ln);
    if (n != ncols + 1) {
      hs_timetable_free(tb);
      return hs_error_set(err, HS_EPARSE, "%s: %d column%s; expected %d (%s)", at, n,
                          n == 1 ? "" : "s", ncols + 1, cols);
    }
    const char *s = ln.s;
    for (int j = 0; j <= ncols; ++j) {
      const char *e = memchr(s, ',', (size_t)(ln.e - s));
      if (!e) e = ln.e;
      double v;
      const int is_number = cell_number(s, e, &v);
      if (!is_number || fabs(v) > HS_TIMETABLE_MAX_VALUE) {
        const char *a = skip_blank(s, e), *z = e;
        while (z > a && (z[-1] == ' ' || z[-1] == '\t')) --z;
        e = z;
        int shown = (int)(e - a) > 40 ? 40 : (int)(e - a);
        hs_error_set(err, HS_EPARSE, "%s:%d: '%.*s'%s %s (column %s)", at, j + 1, shown, a,
                     (int)(e - a) > 40 ? "..." : "",
                     is_number ? "is beyond 1e9 in magnitude" : "is not a number",
                     colnames ? colnames[j] : j == 0 ? "time" : "value");
        hs_timetable_free(tb);
        return HS_EPARSE;
      }
      if (j == 0) {
        if (r > 0 && !(v > tb->t[r - 1])) {
          hs_error_set(err, HS_EPARSE, "%s: time %.17g s is not after the previous row's "
                       "%.17g s: times must increase", at, v, tb->t[r - 1]);
          hs_timetable_free(tb);
          return HS_EPARSE;
        }
        tb->t[r] = v;
      } else {
        tb->v[r * ncols + (j - 1)] = v;
      }
      s = e + 1;
    }
    ++r;
  }
  tb->nrows = r;
  return HS_OK;
}

int hs_timetable_read(hs_timetable *tb, const char *path, int ncols, hs_interp interp,
                      const char *key, const char *const *colnames, hs_error *err) {
  memset(tb, 0, sizeof *tb);
  const char *k = key ? key : "", *sep = key ? ": " : "";
  if (!path || !*path)
    return hs_error_set(err, HS_EINVAL, "%s%sno file given", k, sep);
  struct stat st;
  if (stat(path, &st) != 0)
    return hs_error_set(err, HS_EIO, "%s%s%s: cannot open: %s", k, sep, path, strerror(errno));
  if (!S_ISREG(st.st_mode))
    return hs_error_set(err, HS_EIO, "%s%s%s: not a regular file", k, sep, path);
  if ((unsigned long long)st.st_size > HS_TIMETABLE_MAX_BYTES)
    return hs_error_set(err, HS_EIO, "%s%s%s: %lld bytes: a table is limited to %zu", k, sep, path,
                        (long long)st.st_size, HS_TIMETABLE_MAX_BYTES);
  FILE *f = fopen(path, "rb");
  if (!f) return hs_error_set(err, HS_EIO, "%s%s%s: cannot open: %s", k, sep, path, strerror(errno));
  size_t cap = (size_t)st.st_size + 1, len = 0;
  char *buf = malloc(cap);
  if (!buf) {
    fclose(f);
    return hs_error_set(err, HS_ENOMEM, "%s%s%s: cannot allocate %zu bytes", k, sep, path, cap);
  }
  /* read what is there now (the file may have changed since stat), at most the limit */
  while (len < cap) {
    size_t got = fread(buf + len, 1, cap - len, f);
    if (got == 0) break;
    len += got;
  }
  int rc = HS_OK;
  if (ferror(f)) rc = hs_error_set(err, HS_EIO, "%s%s%s: read error", k, sep, path);
  else if (len == cap) rc = hs_error_set(err, HS_EIO, "%s%s%s: grew while being read", k, sep, path);
  fclose(f);
  if (!rc) rc = hs_timetable_parse(tb, buf, len, path, ncols, interp, key, colnames, err);
  free(buf);
  return rc;
}

void hs_timetable_eval(const hs_timetable *tb, double t, double *value, double *rate) {
  const int nc = tb->ncols;
  const long n = tb->nrows;
  /* outside the table (and a one-row table): the end values, at rest */
  if (n == 1 || !(t > tb->t[0]) || t >= tb->t[n - 1]) {
    const double *row = tb->v + (n == 1 || !(t > tb->t[0]) ? 0 : (n - 1) * nc);
    for (int j = 0; j < nc; ++j) {
      value[j] = row[j];
      if (rate) rate[j] = 0.0;
    }
    return;
  }
  /* the interval t[i] <= t < t[i+1] */
  long lo = 0, hi = n - 1;
  while (hi - lo > 1) {
    long mid = lo + (hi - lo) / 2;
    if (tb->t[mid] <= t) lo = mid;
    else hi = mid;
  }
  const double *a = tb->v + lo * nc, *b = tb->v + hi * nc;
  const double span = tb->t[hi] - tb->t[lo];
  if (tb->interp == HS_INTERP_HOLD) {
    for (int j = 0; j < nc; ++j) {
      value[j] = a[j];
      if (rate) rate[j] = 0.0;
    }
    return;
  }
  /* (1 - f) a + f b: exactly a at f = 0, and no overflow of b - a */
  const double f = (t - tb->t[lo]) / span;
  for (int j = 0; j < nc; ++j) {
    value[j] = (1.0 - f) * a[j] + f * b[j];
    if (rate) rate[j] = (b[j] - a[j]) / span;
  }
}

const char *hs_interp_name(hs_interp k) {
  switch (k) {
  case HS_INTERP_LINEAR: return "linear";
  case HS_INTERP_HOLD: return "hold";
  default: return "?";
  }
}

int hs_interp_parse(const char *s, hs_interp *out) {
  if (!s) return HS_EINVAL;
  if (strcmp(s, "linear") == 0) *out = HS_INTERP_LINEAR;
  else if (strcmp(s, "hold") == 0) *out = HS_INTERP_HOLD;
  else return HS_EINVAL;
  return HS_OK;
}
