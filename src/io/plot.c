/* Line figures through PLplot's cairo devices (PNG, SVG, PDF). */
#define _POSIX_C_SOURCE 200809L
#include "hscara/plot.h"

#include <math.h>
#include <plplot.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

/* Okabe-Ito palette: distinguishable with the common colour-vision deficiencies. */
static const int palette[8][3] = {{0, 0, 0},       {0, 114, 178},  {213, 94, 0},
                                  {0, 158, 115},   {204, 121, 167}, {230, 159, 0},
                                  {86, 180, 233},  {215, 215, 215}};

static void data_range(const hs_panel *p, int axis, double *lo, double *hi) {
  double a = INFINITY, b = -INFINITY;
  for (int s = 0; s < p->nseries; ++s) {
    const double *v = axis == 0 ? p->series[s].x : p->series[s].y;
    for (int i = 0; i < p->series[s].n; ++i)
      if (isfinite(v[i])) {
        if (v[i] < a) a = v[i];
        if (v[i] > b) b = v[i];
      }
  }
  if (!(a <= b)) a = 0.0, b = 1.0;
  if (b - a < 1e-12 * (fabs(a) + fabs(b)) + 1e-300) {
    double d = fabs(a) > 0 ? 0.05 * fabs(a) : 1.0;
    a -= d;
    b += d;
  }
  double pad = axis == 1 ? 0.06 * (b - a) : 0.0;
  *lo = a - pad;
  *hi = b + pad;
}

/* The cairo device for a format and the first bytes every file of it starts with. */
static const struct plot_format {
  const char *ext, *device, *magic;
  size_t magic_len;
} plot_formats[] = {{"png", "pngcairo", "\x89PNG\r\n\x1a\n", 8},
                    {"svg", "svgcairo", "<?xml", 5},
                    {"pdf", "pdfcairo", "%PDF-", 5}};

static int plot_impl(const char *path, const char *format, int width, int height,
                     const hs_panel *panels, int npanels, int ncols, unsigned flags,
                     hs_error *err);

int hs_plot_png(const char *path, int width, int height, const hs_panel *panels, int npanels,
                int ncols, hs_error *err) {
  return plot_impl(path, "png", width, height, panels, npanels, ncols, 0u, err);
}

int hs_plot_png_flags(const char *path, int width, int height, const hs_panel *panels,
                      int npanels, int ncols, unsigned flags, hs_error *err) {
  return plot_impl(path, "png", width, height, panels, npanels, ncols, flags, err);
}

int hs_plot_file(const char *path, const char *format, int width, int height,
                 const hs_panel *panels, int npanels, int ncols, hs_error *err) {
  return plot_impl(path, format, width, height, panels, npanels, ncols, 0u, err);
}

static int plot_impl(const char *path, const char *format, int width, int height,
                     const hs_panel *panels, int npanels, int ncols, unsigned flags,
                     hs_error *err) {
  /* PLplot's "l" axis option labels log10 data as powers of ten */
  const int log_x = (flags & HS_PLOT_LOG_X) != 0;
  const struct plot_format *fmt = NULL;
  for (size_t k = 0; k < sizeof plot_formats / sizeof plot_formats[0]; ++k)
    if (format && strcmp(format, plot_formats[k].ext) == 0) fmt = &plot_formats[k];
  if (!fmt)
    return hs_error_set(err, HS_EINVAL, "plot %s: format '%s': expected png, svg or pdf", path,
                        format ? format : "");
  if (npanels < 1 || ncols < 1 || width < 100 || height < 100)
    return hs_error_set(err, HS_EINVAL, "plot %s: bad figure geometry", path);
  char tmp[4096];
  if (snprintf(tmp, sizeof tmp, "%s.tmp.%ld", path, (long)getpid()) >= (int)sizeof tmp)
    return hs_error_set(err, HS_EINVAL, "plot: path too long: %s", path);
  int nrows = (npanels + ncols - 1) / ncols;
  /* PLplot exits the process when it cannot open its output file: find out first */
  FILE *probe = fopen(tmp, "wb");
  if (!probe) return hs_error_set(err, HS_EIO, "plot %s: cannot create the file", path);
  fclose(probe);

  plsdev(fmt->device);
  plsfnam(tmp);
  plspage(0.0, 0.0, width, height, 0, 0);
  plscolbg(255, 255, 255);
  for (int c = 0; c < 8; ++c) plscol0(c + 1, palette[c][0], palette[c][1], palette[c][2]);
  plssub(ncols, nrows);
  plinit();
  plschr(0.0, nrows > 2 ? 0.8 : 0.95);
  for (int k = 0; k < npanels; ++k) {
    const hs_panel *p = &panels[k];
    pladv(0);
    plvpor(0.12, 0.95, 0.14, 0.88);
    double x0, x1, y0, y1;
    data_range(p, 0, &x0, &x1);
    data_range(p, 1, &y0, &y1);
    if (p->equal_aspect) {
      plvasp((y1 - y0) / (x1 - x0));
    }
    plwind(x0, x1, y0, y1);
    plcol0(8); /* light grid first, then the axes in black over it */
    plwidth(0.5);
    plbox(log_x ? "gl" : "g", 0.0, 0, "g", 0.0, 0);
    plcol0(1);
    plwidth(1.0);
    plbox(log_x ? "bcnstl" : "bcnst", 0.0, 0, "bcnstv", 0.0, 0);
    pllab(p->xlabel ? p->xlabel : "", p->ylabel ? p->ylabel : "", p->title ? p->title : "");
    PLINT opt[16], lcol[16], lsty[16], tcol[16];
    PLFLT lwid[16];
    const char *text[16];
    int nleg = 0;
    for (int s = 0; s < p->nseries; ++s) {
      const hs_series *se = &p->series[s];
      int col = 1 + (se->color % 7); /* colour 8 is the grid */
      plcol0(col);
      int sty = se->style == HS_LINE_DASHED ? 3 : (se->style == HS_LINE_DOTTED ? 2 : 1);
      pllsty(sty);
      plwidth(2.0);
      if (se->style == HS_LINE_POINTS) plpoin(se->n, se->x, se->y, 17);
      else plline(se->n, se->x, se->y);
      if (se->label && nleg < 16) {
        opt[nleg] = PL_LEGEND_LINE;
        lcol[nleg] = col;
        lsty[nleg] = sty;
        lwid[nleg] = 2.0;
        tcol[nleg] = 1;
        text[nleg] = se->label;
        ++nleg;
      }
    }
    pllsty(1);
    plwidth(1.0);
    if (nleg > 0) {
      PLFLT lw, lh;
      pllegend(&lw, &lh, PL_LEGEND_BACKGROUND | PL_LEGEND_BOUNDING_BOX,
               PL_POSITION_TOP | PL_POSITION_RIGHT | PL_POSITION_INSIDE, 0.01, 0.01, 0.08, 0, 1,
               1, 0, 0, nleg, opt, 0.8, 0.7, 1.8, 0.0, tcol, text, NULL, NULL, NULL, NULL, lcol,
               lsty, lwid, NULL, NULL, NULL, NULL);
    }
  }
  plend();
  FILE *f = fopen(tmp, "rb");
  char sig[8] = {0};
  size_t got = f ? fread(sig, 1, fmt->magic_len, f) : 0;
  if (f) fclose(f);
  if (got != fmt->magic_len || memcmp(sig, fmt->magic, fmt->magic_len) != 0) {
    unlink(tmp);
    return hs_error_set(err, HS_EIO, "plot %s: PLplot did not produce a %s file", path,
                        fmt->ext);
  }
  if (rename(tmp, path) != 0) {
    unlink(tmp);
    return hs_error_set(err, HS_EIO, "plot %s: cannot rename the temporary file", path);
  }
  return HS_OK;
}
