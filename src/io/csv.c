/* CSV writer: optional provenance comment lines, a header of column names, then one row
 * per line with every value in its shortest round-trip form (hs_format_double): exact,
 * and about as short as %.9g on the record's values, at a fraction of printf's cost. */
#include <errno.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/io.h"
#include "line_text.h"
#include "outfile.h"

/* Each column's last value and its text: a value equal in every bit to the one above it
 * (a held reference, a rigid column's zero twist: about 40 % of a rig record's values)
 * is copied, not formatted again. Bits, not ==: -0 and 0 print differently. */
typedef struct csv_last {
  uint64_t bits;
  unsigned char len; /* 0: nothing yet */
  char txt[HS_FORMAT_DOUBLE_MAX];
} csv_last;

struct hs_csv_writer {
  hs_outfile o;
  int ncols;
  csv_last *last; /* ncols entries */
};

/* v's shortest round-trip text at p (no terminator), through the column's cache. */
static int put_value(csv_last *c, double v, char *p) {
  uint64_t b;
  memcpy(&b, &v, sizeof b);
  if (c->len && b == c->bits) {
    memcpy(p, c->txt, c->len);
    return c->len;
  }
  const int n = hs_format_double(v, p);
  c->bits = b;
  c->len = (unsigned char)n;
  memcpy(c->txt, p, (size_t)n);
  return n;
}

/* A header value on one line: control characters (from a file name) become '?'. */
static void put_line_value(hs_outfile *o, const char *key, const char *value) {
  hs_outfile_printf(o, "# %s: ", key);
  for (const char *s = value; *s; ++s) {
    char c;
    hs_line_copy(&c, s, 1);
    hs_outfile_write(o, &c, 1);
  }
  hs_outfile_write(o, "\n", 1);
}

static void put_provenance(hs_outfile *o, const hs_record_column *cols, int ncols,
                           const hs_provenance *prov) {
  char date[32];
  if (prov->date_utc) snprintf(date, sizeof date, "%s", prov->date_utc);
  else hs_provenance_now(date, sizeof date);
  hs_outfile_puts(o, "# hscara-record 1\n");
  put_line_value(o, "version", hs_version());
  put_line_value(o, "commit", hs_commit());
  put_line_value(o, "command", prov->command ? prov->command : hs_provenance_command());
  put_line_value(o, "date_utc", date);
  if (prov->scenario_name) put_line_value(o, "scenario_name", prov->scenario_name);
  hs_outfile_puts(o, "# units:");
  for (int j = 0; j < ncols; ++j) {
    hs_outfile_printf(o, " %s=", cols[j].name);
    const char *u = cols[j].unit && *cols[j].unit ? cols[j].unit : "-";
    for (const char *s = u; *s; ++s) hs_outfile_write(o, *s == ' ' ? "_" : s, 1);
  }
  hs_outfile_puts(o, "\n");
  if (!prov->scenario) return;
  /* the text as embedded: every line ends in a newline, the last one too */
  const char *text = prov->scenario;
  size_t n = strlen(text);
  int add_nl = n > 0 && text[n - 1] != '\n';
  char *hashed = malloc(n + 2);
  char hex[65] = "";
  if (hashed) {
    memcpy(hashed, text, n);
    if (add_nl) hashed[n++] = '\n';
    hs_sha256_hex(hashed, n, hex);
    free(hashed);
  } else if (!o->err) {
    o->err = ENOMEM;
  }
  hs_outfile_printf(o, "# scenario_sha256: %s\n# scenario:\n", hex);
  for (const char *s = text; *s;) {
    const char *e = strchr(s, '\n');
    size_t len = e ? (size_t)(e - s) : strlen(s);
    hs_outfile_puts(o, "#   ");
    hs_outfile_write(o, s, len);
    hs_outfile_write(o, "\n", 1);
    s += len + (e ? 1 : 0);
  }
}

int hs_csv_open(hs_csv_writer **wp, const char *path, const hs_record_column *cols, int ncols,
                const hs_provenance *prov, hs_error *err) {
  *wp = NULL;
  if (ncols < 1) return hs_error_set(err, HS_EINVAL, "%s: empty table (%d columns)", path, ncols);
  hs_csv_writer *w = malloc(sizeof *w);
  csv_last *last = calloc((size_t)ncols, sizeof *last);
  if (!w || !last) {
    free(w);
    free(last);
    return hs_error_set(err, HS_ENOMEM, "%s: out of memory", path);
  }
  w->last = last;
  int rc = hs_outfile_begin(&w->o, path, err);
  if (rc) {
    free(last);
    free(w);
    return rc;
  }
  w->ncols = ncols;
  if (prov) put_provenance(&w->o, cols, ncols, prov);
  for (int j = 0; j < ncols; ++j) {
    if (j) hs_outfile_write(&w->o, ",", 1);
    hs_outfile_puts(&w->o, cols[j].name);
  }
  hs_outfile_write(&w->o, "\n", 1);
  *wp = w;
  return HS_OK;
}

/* One row: values at v[0], v[stride], ... */
static int put_row(hs_csv_writer *w, const double *v, long stride) {
  hs_outfile *o = &w->o;
  const size_t per = HS_FORMAT_DOUBLE_MAX + 1;
  if ((size_t)w->ncols * per <= HS_OUTFILE_BUF) {
    char *p = hs_outfile_space(o, (size_t)w->ncols * per);
    if (!p) return -1;
    char *start = p;
    for (int j = 0; j < w->ncols; ++j) {
      p += put_value(&w->last[j], v[j * stride], p);
      *p++ = ',';
    }
    p[-1] = '\n';
    o->len += (size_t)(p - start);
    return 0;
  }
  for (int j = 0; j < w->ncols; ++j) { /* a very wide table: value by value */
    char *p = hs_outfile_space(o, per);
    if (!p) return -1;
    int n = put_value(&w->last[j], v[j * stride], p);
    p[n] = j + 1 < w->ncols ? ',' : '\n';
    o->len += (size_t)n + 1;
  }
  return 0;
}

int hs_csv_write_row(hs_csv_writer *w, const double *row) { return put_row(w, row, 1); }

int hs_csv_flush(hs_csv_writer *w) { return hs_outfile_flush(&w->o); }

int hs_csv_close(hs_csv_writer *w, hs_error *err) {
  if (!w) return hs_error_set(err, HS_EINVAL, "csv: no writer");
  int rc = hs_outfile_commit(&w->o, err);
  free(w->last);
  free(w);
  return rc;
}

void hs_csv_abort(hs_csv_writer *w) {
  if (!w) return;
  hs_outfile_abort(&w->o);
  free(w->last);
  free(w);
}

int hs_write_record_csv(const char *path, const hs_table *t, const hs_provenance *prov,
                        hs_error *err) {
  if (t->ncols < 1 || t->nrows < 0)
    return hs_error_set(err, HS_EINVAL, "%s: empty table (%d columns)", path, t->ncols);
  hs_csv_writer *w;
  int rc = hs_csv_open(&w, path, t->cols, t->ncols, prov, err);
  if (rc) return rc;
  for (long i = 0; i < t->nrows; ++i)
    if (put_row(w, t->data + i * t->row_stride, t->col_stride)) break;
  return hs_csv_close(w, err);
}

int hs_write_csv(const char *path, const hs_table *t, hs_error *err) {
  return hs_write_record_csv(path, t, NULL, err);
}

void hs_record_table(const hs_record *r, hs_table *t) {
  t->ncols = r->ncol;
  t->nrows = r->nrow;
  t->cols = hs_record_columns();
  t->data = r->data;
  t->row_stride = r->ncol;
  t->col_stride = 1;
}
