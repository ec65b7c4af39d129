/* The figures of a results database, PNG through PLplot's pngcairo device (as the
 * reproduction's figures), each with the CSV of the data it draws beside it. Titles name
 * the study; axis labels carry the units. Files are written to a temporary name and
 * renamed, so that an error leaves no partial figure. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "hscara/results.h"
#include "hscara/sweep.h"
#include "../io/outfile.h"
#include "../io/plplot_lazy.h"

static const int palette[8][3] = {{0, 0, 0},     {0, 114, 178},   {213, 94, 0},
                                  {0, 158, 115}, {204, 121, 167}, {230, 159, 0},
                                  {86, 180, 233}, {215, 215, 215}};

typedef struct fig {
  hs_outfile png, data; /* by the output rules (docs/io.md); PLplot fills png by name */
  FILE *csv;            /* on data */
  int open;
} fig;

typedef struct plotter {
  const hs_results *r;
  const char *dir;
  int nfig;
  int rc;
  hs_error *err;
} plotter;

/* "metric [unit]" */
static void label(char *buf, size_t n, const hs_results_column *c) {
  snprintf(buf, n, "%.200s (%.60s)", c->name, c->unit);
}

/* File-name-safe form of a key or metric name. */
static void slug(const char *s, char *out, size_t n) {
  size_t j = 0;
  for (; *s && j + 1 < n; ++s) out[j++] = (*s == '.' || *s == '[' || *s == ']' || *s == '/') ? '_' : *s;
  out[j] = '\0';
}

static int fig_begin(plotter *p, fig *f, const char *base, int w, int h, int nx, int ny) {
  f->open = 0;
  if (p->rc) return -1;
  if (!hs_plplot_load(p->err)) {
    p->rc = HS_EIO;
    return -1;
  }
  char png[4096], csv[4096];
  snprintf(png, sizeof png, "%.3000s/%.300s.png", p->dir, base);
  snprintf(csv, sizeof csv, "%.3000s/%.300s.csv", p->dir, base);
  /* PLplot exits when it cannot open its file: the temporary exists before it does */
  if ((p->rc = hs_outfile_begin(&f->data, csv, p->err))) return -1;
  if ((p->rc = hs_outfile_begin_named(&f->png, png, p->err))) {
    hs_outfile_abort(&f->data);
    return -1;
  }
  if (!(f->csv = hs_outfile_stdio(&f->data))) {
    p->rc = hs_outfile_fail(&f->data, p->err, "cannot write");
    hs_outfile_abort(&f->png);
    return -1;
  }
  fprintf(f->csv, "# hscara study figure %s.png, study %s\n", base, p->r->name);
  plsdev("pngcairo");
  plsfnam(f->png.tmp_path);
  plspage(0.0, 0.0, w, h, 0, 0);
  plscolbg(255, 255, 255);
  for (int c = 0; c < 8; ++c) plscol0(c + 1, palette[c][0], palette[c][1], palette[c][2]);
  plssub(nx, ny);
  plinit();
  plschr(0.0, nx * ny > 4 ? 0.6 : 0.9);
  f->open = 1;
  return 0;
}

static void fig_end(plotter *p, fig *f) {
  if (!f->open) return;
  plend();
  hs_outfile_stdio_end(&f->data, f->csv);
  int rc = hs_outfile_commit(&f->data, p->err);
  if (rc) hs_outfile_abort(&f->png);
  else rc = hs_outfile_commit(&f->png, p->err);
  if (rc) {
    if (!p->rc) p->rc = rc;
    return;
  }
  ++p->nfig;
}

static void range_of(const double *v, long n, long stride, double *lo, double *hi) {
  double a = INFINITY, b = -INFINITY;
  for (long i = 0; i < n; ++i)
    if (isfinite(v[i * stride])) a = fmin(a, v[i * stride]), b = fmax(b, v[i * stride]);
  if (!(a <= b)) a = 0.0, b = 1.0;
  if (b - a <= 1e-12 * (fabs(a) + fabs(b)) + 1e-300) {
    double d = a != 0.0 ? 0.05 * fabs(a) : 1.0;
    a -= d, b += d;
  }
  *lo = a;
  *hi = b;
}

/* The x label below the axis, far enough down to clear the exponent PLplot writes
 * under the numbers ("(x10^-3)"), which pllab's label would overwrite. */
static void x_label(const char *xl) {
  if (xl && *xl) plmtex("b", 5.2, 0.5, 0.5, xl);
}

/* A tick interval of 1, 2 or 5 x 10^k giving at most about 4 intervals over [a, b]: the
 * numbers of a narrow panel then never run into each other. */
static double nice_tick(double a, double b) {
  const double span = fabs(b - a);
  if (!(span > 0.0) || !isfinite(span)) return 0.0;
  const double raw = span / 4.0, mag = pow(10.0, floor(log10(raw))), f = raw / mag;
  return (f <= 1.0 ? 1.0 : f <= 2.0 ? 2.0 : f <= 5.0 ? 5.0 : 10.0) * mag;
}

static void panel(double x0, double x1, double y0, double y1, const char *xl, const char *yl,
                  const char *title) {
  pladv(0);
  /* room below for the numbers, their exponent and the label under it (x_label) */
  plvpor(0.22, 0.88, 0.27, 0.88);
  plwind(x0, x1, y0, y1);
  plcol0(1);
  plbox("bcnst", nice_tick(x0, x1), 0, "bcnstv", 0.0, 0);
  pllab("", yl, title);
  x_label(xl);
}

/* A range with 4 % of room on each side, so that points on its edges are drawn whole. */
static void padded_range(const double *v, long n, double *lo, double *hi) {
  range_of(v, n, 1, lo, hi);
  const double d = 0.04 * (*hi - *lo);
  *lo -= d;
  *hi += d;
}

static int is_ok(const hs_results *r, long i, int m) {
  return r->status[i] == HS_CASE_OK && isfinite(r->m[i * r->nmetrics + m]);
}

/* ------------------------------------------------ grids */

/* Rows whose keys other than a and b are at their first-row values. */
static int on_slice(const hs_results *r, long i, int a, int b) {
  for (int k = 0; k < r->nkeys; ++k)
    if (k != a && k != b && r->x[i * r->nkeys + k] != r->x[k]) return 0;
  return 1;
}

/* The distinct values of key k on the slice, ascending. */
static int distinct(const hs_results *r, int k, int a, int b, double *out, int cap) {
  int n = 0;
  for (long i = 0; i < r->nrows; ++i) {
    if (!on_slice(r, i, a, b)) continue;
    double v = r->x[i * r->nkeys + k];
    int seen = 0;
    for (int j = 0; j < n && !seen; ++j) seen = out[j] == v;
    if (!seen && n < cap) out[n++] = v;
  }
  for (int i = 1; i < n; ++i)
    for (int j = i; j > 0 && out[j] < out[j - 1]; --j) {
      double t = out[j];
      out[j] = out[j - 1];
      out[j - 1] = t;
    }
  return n;
}

static void key_value_text(const hs_results *r, int k, double v, char *buf, size_t n) {
  if (!r->key[k].numeric && v >= 0 && v < r->nlevels[k]) snprintf(buf, n, "%s", r->levels[k][(int)v]);
  else snprintf(buf, n, "%.4g", v);
}

#define MAXV 512

static void grid_lines(plotter *p, int m) {
  const hs_results *r = p->r;
  const int kx = 0, kl = r->nkeys > 1 ? 1 : -1;
  double xs[MAXV], ls[16];
  int nx = distinct(r, kx, kx, kl, xs, MAXV);
  int nl = kl >= 0 ? distinct(r, kl, kx, kl, ls, 16) : 1;
  if (kl < 0) ls[0] = 0.0;
  if (nx < 2) return;
  char base[300], ms[128], ks[128], xl[300], yl[300], title[400];
  slug(r->metric[m].name, ms, sizeof ms);
  slug(r->key[kx].name, ks, sizeof ks);
  snprintf(base, sizeof base, "%s_vs_%s", ms, ks);
  /* the legend beside the plot: a heading (the second key and its unit) and one value a
   * line, the figure as wide as they need (about 8 px a character at this size) */
  char heading[300];
  size_t chars = 0;
  if (kl >= 0) {
    snprintf(heading, sizeof heading, "%.200s (%.60s):", r->key[kl].name, r->key[kl].unit);
    chars = strlen(heading);
    for (int l = 0; l < nl; ++l) {
      char v[64];
      key_value_text(r, kl, ls[l], v, sizeof v);
      if (strlen(v) > chars) chars = strlen(v);
    }
  }
  const int margin = kl >= 0 ? (int)(8 * chars) + 50 : 40;
  const int width = 100 + 640 + margin > 1000 ? 100 + 640 + margin : 1000;
  fig f;
  if (fig_begin(p, &f, base, width, 650, 1, 1)) return;
  label(xl, sizeof xl, &r->key[kx]);
  label(yl, sizeof yl, &r->metric[m]);
  snprintf(title, sizeof title, "study %s: %s", r->name, r->metric[m].name);
  double lo = INFINITY, hi = -INFINITY;
  for (long i = 0; i < r->nrows; ++i)
    if (is_ok(r, i, m) && on_slice(r, i, kx, kl))
      lo = fmin(lo, r->m[i * r->nmetrics + m]), hi = fmax(hi, r->m[i * r->nmetrics + m]);
  if (!(lo <= hi)) lo = 0, hi = 1;
  if (hi - lo < 1e-12 * (fabs(lo) + fabs(hi)) + 1e-300) lo -= 0.5 * fabs(lo) + 1e-12, hi += 0.5 * fabs(hi) + 1e-12;
  pladv(0);
  plvpor(100.0 / width, 1.0 - (double)margin / width, 0.14, 0.9);
  const double dx = 0.02 * (xs[nx - 1] - xs[0]);
  plwind(xs[0] - dx, xs[nx - 1] + dx, lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo));
  plcol0(1);
  plbox("bcnst", 0.0, 0, "bcnstv", 0.0, 0);
  pllab("", yl, title);
  x_label(xl);
  const double line = fmin(0.07, 0.95 / (nl + 1.5)); /* every entry inside the height */
  if (kl >= 0) {
    plschr(0.0, 0.7);
    plmtex("rv", 1.0, 1.0 - 0.5 * line, 0.0, heading);
    plschr(0.0, 0.9);
  }
  fprintf(f.csv, "%s,%s%s%s\n", r->key[kx].name, kl >= 0 ? r->key[kl].name : "",
          kl >= 0 ? "," : "", r->metric[m].name);
  for (int l = 0; l < nl; ++l) {
    PLFLT px[MAXV], py[MAXV];
    int n = 0;
    for (int j = 0; j < nx; ++j)
      for (long i = 0; i < r->nrows; ++i) {
        if (!on_slice(r, i, kx, kl) || r->x[i * r->nkeys + kx] != xs[j]) continue;
        if (kl >= 0 && r->x[i * r->nkeys + kl] != ls[l]) continue;
        double y = is_ok(r, i, m) ? r->m[i * r->nmetrics + m] : NAN;
        if (kl >= 0) fprintf(f.csv, "%.9g,%.9g,%.9g\n", xs[j], ls[l], y);
        else fprintf(f.csv, "%.9g,%.9g\n", xs[j], y);
        if (isfinite(y)) px[n] = xs[j], py[n++] = y;
        break;
      }
    plcol0(2 + (l % 6));
    plwidth(2.0);
    if (n > 1) plline(n, px, py);
    plpoin(n, px, py, 17);
    if (kl >= 0) { /* one key alone needs no legend: the title names the metric */
      char v[64];
      key_value_text(r, kl, ls[l], v, sizeof v);
      plschr(0.0, 0.7);
      plmtex("rv", 1.0, 1.0 - line * (l + 1.5), 0.0, v);
      plschr(0.0, 0.9);
    }
  }
  plwidth(1.0);
  fig_end(p, &f);
}

/* Filled rectangles coloured by value on PLplot's colour map 1, and a colour bar. */
static void grid_heat(plotter *p, int m) {
  const hs_results *r = p->r;
  if (r->nkeys < 2 || !r->key[0].numeric || !r->key[1].numeric) return;
  double xs[MAXV], ys[MAXV];
  int nx = distinct(r, 0, 0, 1, xs, MAXV), ny = distinct(r, 1, 0, 1, ys, MAXV);
  if (nx < 2 || ny < 2) return;
  char base[300], ms[128], xl[300], yl[300], title[400];
  slug(r->metric[m].name, ms, sizeof ms);
  snprintf(base, sizeof base, "heat_%s", ms);
  double lo = INFINITY, hi = -INFINITY;
  for (long i = 0; i < r->nrows; ++i)
    if (is_ok(r, i, m) && on_slice(r, i, 0, 1))
      lo = fmin(lo, r->m[i * r->nmetrics + m]), hi = fmax(hi, r->m[i * r->nmetrics + m]);
  if (!(lo < hi)) hi = lo + 1.0;
  if (!isfinite(lo)) lo = 0.0, hi = 1.0;
  fig f;
  if (fig_begin(p, &f, base, 1000, 800, 1, 1)) return;
  plscmap1n(256);
  label(xl, sizeof xl, &r->key[0]);
  label(yl, sizeof yl, &r->key[1]);
  snprintf(title, sizeof title, "study %s: %s (%s)", r->name, r->metric[m].name, r->metric[m].unit);
  /* cell edges half-way between the grid values */
  double ex[MAXV + 1], ey[MAXV + 1];
  for (int pass = 0; pass < 2; ++pass) {
    const double *v = pass ? ys : xs;
    double *e = pass ? ey : ex;
    int n = pass ? ny : nx;
    for (int j = 1; j < n; ++j) e[j] = 0.5 * (v[j - 1] + v[j]);
    e[0] = v[0] - 0.5 * (v[1] - v[0]);
    e[n] = v[n - 1] + 0.5 * (v[n - 1] - v[n - 2]);
  }
  pladv(0);
  plvpor(0.1, 0.8, 0.1, 0.9);
  plwind(ex[0], ex[nx], ey[0], ey[ny]);
  fprintf(f.csv, "%s,%s,%s\n", r->key[0].name, r->key[1].name, r->metric[m].name);
  for (long i = 0; i < r->nrows; ++i) {
    if (!on_slice(r, i, 0, 1)) continue;
    double x = r->x[i * r->nkeys], y = r->x[i * r->nkeys + 1];
    double v = is_ok(r, i, m) ? r->m[i * r->nmetrics + m] : NAN;
    fprintf(f.csv, "%.9g,%.9g,%.9g\n", x, y, v);
    int jx = 0, jy = 0;
    while (jx < nx && xs[jx] != x) ++jx;
    while (jy < ny && ys[jy] != y) ++jy;
    if (jx == nx || jy == ny) continue;
    PLFLT cx[4] = {ex[jx], ex[jx + 1], ex[jx + 1], ex[jx]}, cy[4] = {ey[jy], ey[jy], ey[jy + 1], ey[jy + 1]};
    if (isfinite(v)) plcol1((v - lo) / (hi - lo));
    else plcol0(8); /* failed cases grey */
    plfill(4, cx, cy);
  }
  plcol0(1);
  plbox("bcnst", 0.0, 0, "bcnstv", 0.0, 0);
  pllab("", yl, title);
  x_label(xl);
  /* colour bar */
  plvpor(0.86, 0.89, 0.1, 0.9);
  plwind(0.0, 1.0, lo, hi);
  for (int k = 0; k < 64; ++k) {
    double a = lo + (hi - lo) * k / 64.0, b = lo + (hi - lo) * (k + 1) / 64.0;
    PLFLT cx[4] = {0, 1, 1, 0}, cy[4] = {a, a, b, b};
    plcol1((k + 0.5) / 64.0);
    plfill(4, cx, cy);
  }
  plcol0(1);
  plbox("bc", 0.0, 0, "bcmstv", 0.0, 0);
  char ul[96];
  snprintf(ul, sizeof ul, "%s", r->metric[m].unit);
  plmtex("t", 1.0, 0.5, 0.5, ul);
  fig_end(p, &f);
}

/* ------------------------------------------------ Monte Carlo */

static void mc_histograms(plotter *p, const int *ms, int nm) {
  const hs_results *r = p->r;
  int ncols = nm > 4 ? 3 : (nm > 1 ? 2 : 1), nrows = (nm + ncols - 1) / ncols;
  fig f;
  if (fig_begin(p, &f, "histograms", 420 * ncols, 340 * nrows, ncols, nrows)) return;
  fprintf(f.csv, "metric,bin_low,bin_high,count\n");
  PLFLT *v = malloc(sizeof(PLFLT) * (size_t)(r->nrows > 0 ? r->nrows : 1));
  for (int j = 0; j < nm && v; ++j) {
    const int m = ms[j];
    long n = 0;
    for (long i = 0; i < r->nrows; ++i)
      if (is_ok(r, i, m)) v[n++] = r->m[i * r->nmetrics + m];
    double lo, hi;
    range_of(v, n, 1, &lo, &hi);
    const int nb = n > 400 ? 30 : (n > 50 ? 15 : 8);
    long cnt[30] = {0}, cmax = 1;
    for (long i = 0; i < n; ++i) {
      int b = (int)((v[i] - lo) / (hi - lo) * nb);
      if (b >= nb) b = nb - 1;
      if (b < 0) b = 0;
      if (++cnt[b] > cmax) cmax = cnt[b];
    }
    char xl[300], title[300];
    label(xl, sizeof xl, &r->metric[m]);
    snprintf(title, sizeof title, "study %.100s: %ld cases", r->name, n);
    panel(lo, hi, 0.0, 1.1 * (double)cmax, xl, "cases", title);
    for (int b = 0; b < nb; ++b) {
      double a = lo + (hi - lo) * b / nb, c = lo + (hi - lo) * (b + 1) / nb;
      fprintf(f.csv, "%s,%.9g,%.9g,%ld\n", r->metric[m].name, a, c, cnt[b]);
      PLFLT bx[4] = {a, c, c, a}, by[4] = {0, 0, (PLFLT)cnt[b], (PLFLT)cnt[b]};
      plcol0(2);
      plfill(4, bx, by);
      plcol0(1);
      plline(4, bx, by);
    }
  }
  free(v);
  fig_end(p, &f);
}

/* Keys against metrics: every key (rows) and up to 6 metrics (columns) a figure,
 * scatter_matrix.png, then scatter_matrix_2.png ... for the next metrics. */
#define SCATTER_COLS 6
static void mc_scatter_part(plotter *p, const int *ms, int nm, int part);
static void mc_scatter(plotter *p, const int *ms, int nm) {
  for (int j = 0, part = 1; j < nm; j += SCATTER_COLS, ++part)
    mc_scatter_part(p, ms + j, nm - j < SCATTER_COLS ? nm - j : SCATTER_COLS, part);
}

static void mc_scatter_part(plotter *p, const int *ms, int nm, int part) {
  const hs_results *r = p->r;
  const int nk = r->nkeys;
  char base[64];
  if (part == 1) snprintf(base, sizeof base, "scatter_matrix");
  else snprintf(base, sizeof base, "scatter_matrix_%d", part);
  fig f;
  if (fig_begin(p, &f, base, 320 * nm + 100, 280 * nk + 80, nm, nk)) return;
  fprintf(f.csv, "id");
  for (int k = 0; k < nk; ++k) fprintf(f.csv, ",%s", r->key[k].name);
  for (int j = 0; j < nm; ++j) fprintf(f.csv, ",%s", r->metric[ms[j]].name);
  fputc('\n', f.csv);
  for (long i = 0; i < r->nrows; ++i) {
    fprintf(f.csv, "%ld", r->id[i]);
    for (int k = 0; k < nk; ++k) fprintf(f.csv, ",%.9g", r->x[i * r->nkeys + k]);
    for (int j = 0; j < nm; ++j)
      fprintf(f.csv, ",%.9g", is_ok(r, i, ms[j]) ? r->m[i * r->nmetrics + ms[j]] : NAN);
    fputc('\n', f.csv);
  }
  PLFLT *px = malloc(sizeof(PLFLT) * (size_t)(r->nrows > 0 ? r->nrows : 1));
  PLFLT *py = malloc(sizeof(PLFLT) * (size_t)(r->nrows > 0 ? r->nrows : 1));
  for (int k = 0; k < nk && px && py; ++k)
    for (int j = 0; j < nm; ++j) {
      const int m = ms[j];
      int n = 0;
      for (long i = 0; i < r->nrows; ++i)
        if (is_ok(r, i, m)) px[n] = r->m[i * r->nmetrics + m], py[n++] = r->x[i * r->nkeys + k];
      double x0, x1, y0, y1;
      padded_range(px, n, &x0, &x1);
      padded_range(py, n, &y0, &y1);
      char xl[300], yl[300], title[300];
      label(xl, sizeof xl, &r->metric[m]);
      label(yl, sizeof yl, &r->key[k]);
      if (k == 0 && j == 0 && part > 1) snprintf(title, sizeof title, "%s (%d)", r->name, part);
      else snprintf(title, sizeof title, "%s", k == 0 && j == 0 ? r->name : "");
      panel(x0, x1, y0, y1, k == nk - 1 ? xl : "", j == 0 ? yl : "", title);
      plcol0(2);
      plpoin(n, px, py, 17);
    }
  free(px);
  free(py);
  fig_end(p, &f);
}

/* ------------------------------------------------ sensitivity bar charts */

static void sens_bars(plotter *p, const hs_sensitivity *s, const int *ms, int nm) {
  const hs_results *r = p->r;
  const int morris = s->method == HS_SENS_MORRIS;
  int ncols = nm > 1 ? 2 : 1, nrows = (nm + ncols - 1) / ncols;
  fig f;
  if (fig_begin(p, &f, morris ? "sensitivity_morris" : "sensitivity_src", 700 * ncols,
                100 + (110 + 40 * r->nkeys) * nrows, ncols, nrows))
    return;
  fprintf(f.csv, morris ? "metric,rank,key,mu_star,sigma\n" : "metric,rank,key,src,r2\n");
  for (int j = 0; j < nm; ++j) {
    const int m = ms[j];
    int order[HS_STUDY_MAX_KEYS];
    hs_sensitivity_rank(s, m, order);
    double vmax = 0.0;
    for (int k = 0; k < r->nkeys; ++k)
      if (isfinite(s->value[m][k])) vmax = fmax(vmax, fabs(s->value[m][k]));
    if (!(vmax > 0.0)) vmax = 1.0;
    pladv(0);
    plvpor(0.45, 0.95, 0.25, 0.82);
    plwind(morris ? 0.0 : -1.05 * vmax, 1.05 * vmax, 0.0, (double)r->nkeys);
    char title[300], xl[300];
    snprintf(title, sizeof title, "study %s: %s", r->name, r->metric[m].name);
    if (morris) snprintf(xl, sizeof xl, "mu* (%s per key range); bar end: sigma", r->metric[m].unit);
    else snprintf(xl, sizeof xl, "SRC (-), R^2 = %.3g", s->r2[m]);
    for (int q = 0; q < r->nkeys; ++q) {
      const int k = order[q];
      const double v = s->value[m][k];
      const double y0 = r->nkeys - q - 0.8, y1 = r->nkeys - q - 0.2;
      if (morris)
        fprintf(f.csv, "%s,%d,%s,%.9g,%.9g\n", r->metric[m].name, q + 1, r->key[k].name, v,
                s->sigma[m][k]);
      else
        fprintf(f.csv, "%s,%d,%s,%.9g,%.9g\n", r->metric[m].name, q + 1, r->key[k].name, v, s->r2[m]);
      if (isfinite(v)) {
        PLFLT bx[4] = {0, v, v, 0}, by[4] = {y0, y0, y1, y1};
        plcol0(v >= 0 ? 2 : 3);
        plfill(4, bx, by);
        if (morris && isfinite(s->sigma[m][k])) {
          PLFLT sx[2] = {v, v + s->sigma[m][k]}, sy[2] = {0.5 * (y0 + y1), 0.5 * (y0 + y1)};
          plcol0(1);
          plline(2, sx, sy);
        }
      }
      plcol0(1);
      /* plmtex, not plptex: text outside the window is clipped */
      plschr(0.0, 0.75);
      plmtex("lv", 0.8, 0.5 * (y0 + y1) / (double)r->nkeys, 1.0, r->key[k].name);
      plschr(0.0, 0.9);
    }
    plcol0(1);
    plbox("bcnst", 0.0, 0, "bc", 0.0, 0);
    pllab(xl, "", title);
  }
  fig_end(p, &f);
}

/* ------------------------------------------------ optimisation history */

static void opt_history(plotter *p) {
  const hs_results *r = p->r;
  if (r->nrows < 1) return;
  fig f;
  if (fig_begin(p, &f, "convergence", 1000, 650, 1, 1)) return;
  PLFLT *x = malloc(sizeof(PLFLT) * (size_t)r->nrows), *y = malloc(sizeof(PLFLT) * (size_t)r->nrows);
  PLFLT *bx = malloc(sizeof(PLFLT) * (size_t)r->nrows), *by = malloc(sizeof(PLFLT) * (size_t)r->nrows);
  if (x && y && bx && by) {
    int n = 0, nb = 0;
    double best = NAN;
    fprintf(f.csv, "evaluation,objective,feasible,best_feasible\n");
    for (long i = 0; i < r->nrows; ++i) {
      double o = r->objective[i];
      int feas = r->feasible[i] > 0 && isfinite(o);
      if (feas && (isnan(best) || o < best)) best = o;
      fprintf(f.csv, "%ld,%.9g,%d,%.9g\n", r->id[i], o, feas, best);
      if (isfinite(o)) x[n] = (PLFLT)r->id[i], y[n++] = o;
      if (isfinite(best)) bx[nb] = (PLFLT)r->id[i], by[nb++] = best;
    }
    double lo, hi;
    range_of(y, n, 1, &lo, &hi);
    char title[700];
    snprintf(title, sizeof title, "study %.100s: %.500s", r->name, r->objective_text);
    panel(0.0, (double)(r->nrows > 1 ? r->nrows - 1 : 1), lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo),
          "evaluation (case id)", "objective (the minimised value)", title);
    plcol0(3);
    plpoin(n, x, y, 17);
    plcol0(2);
    plwidth(2.0);
    if (nb > 1) plline(nb, bx, by);
    plwidth(1.0);
    plmtex("t", -1.5, 0.98, 1.0, "line: best feasible so far; points: every evaluation");
  }
  free(x);
  free(y);
  free(bx);
  free(by);
  fig_end(p, &f);
}

/* ------------------------------------------------ driver */

int hs_study_plot(const char *db_path, const char *dir, const char *const *metrics,
                  int nmetrics, hs_error *err) {
  hs_results r;
  int rc = hs_results_load(db_path, &r, err);
  if (rc) return rc;
  int ms[HS_STUDY_MAX_METRICS], nm = 0;
  if (metrics && nmetrics > 0) {
    for (int i = 0; i < nmetrics && nm < HS_STUDY_MAX_METRICS; ++i) {
      int m = hs_results_metric(&r, metrics[i]);
      if (m < 0) {
        rc = hs_error_set(err, HS_EINVAL, "%s: no metric '%s' in the study", db_path, metrics[i]);
        hs_results_free(&r);
        return rc;
      }
      ms[nm++] = m;
    }
  } else {
    /* every kept metric that varies (the machine-dependent times left out) */
    for (int m = 0; m < r.nmetrics && nm < HS_STUDY_MAX_METRICS; ++m) {
      double lo = INFINITY, hi = -INFINITY;
      for (long i = 0; i < r.nrows; ++i)
        if (is_ok(&r, i, m)) lo = fmin(lo, r.m[i * r.nmetrics + m]), hi = fmax(hi, r.m[i * r.nmetrics + m]);
      const char *nmn = r.metric[m].name;
      if (lo < hi && strcmp(nmn, "wall_time") != 0 && strcmp(nmn, "realtime_factor") != 0)
        ms[nm++] = m;
    }
  }
  hs_outdir od; /* taken away again if no figure could be written into it */
  if (hs_outdir_make(&od, dir) != 0) {
    rc = hs_error_set(err, HS_EIO, "%s: cannot create: %s", od.path, strerror(errno));
    hs_results_free(&r);
    return rc;
  }
  plotter p = {&r, dir, 0, HS_OK, err};
  if (strcmp(r.kind, "grid") == 0) {
    for (int j = 0; j < nm; ++j) {
      grid_lines(&p, ms[j]);
      grid_heat(&p, ms[j]);
    }
  } else if (strcmp(r.kind, "optimize") == 0) {
    opt_history(&p);
  } else {
    static hs_sensitivity s;
    if (strcmp(r.kind, "monte_carlo") == 0 && nm > 0) {
      mc_histograms(&p, ms, nm);
      mc_scatter(&p, ms, nm);
    }
    if (nm > 0 && hs_sensitivity_compute(&r, &s, err) == HS_OK) sens_bars(&p, &s, ms, nm);
  }
  hs_results_free(&r);
  if (p.rc) hs_outdir_undo(&od);
  return p.rc ? p.rc : p.nfig;
}
