/* hscara plot: line figures as PNG (PLplot, cairo driver), for the reproduction of the
 * papers' figures. A figure is a grid of panels; each panel holds line series. The PNG
 * is written to a temporary file beside the target, verified and renamed on success, so
 * an error never leaves a partial figure behind. */
#ifndef HSCARA_PLOT_H
#define HSCARA_PLOT_H

#include "hscara/common.h"

#ifdef __cplusplus
extern "C" {
#endif

enum hs_line_style { HS_LINE_SOLID = 0, HS_LINE_DASHED = 1, HS_LINE_DOTTED = 2,
                     HS_LINE_POINTS = 3 };

typedef struct hs_series {
  const double *x, *y;  /* n points each */
  int n;
  const char *label;    /* legend text, NULL for none */
  int style;            /* enum hs_line_style */
  int color;            /* 0..6 from a colour-blind-safe palette (Okabe-Ito) */
} hs_series;

typedef struct hs_panel {
  const char *title;
  const char *xlabel;   /* with units, e.g. "time t (s)" */
  const char *ylabel;
  const hs_series *series;
  int nseries;
  int equal_aspect;     /* 1: same scale on both axes (workspace plots) */
} hs_panel;

/* Draws npanels panels in a grid of ncols columns into a width x height PNG at path.
 * The PNG is checked complete (chunk structure, every CRC, IEND at the end: PLplot and
 * cairo do not report write errors) and carries text chunks saying what made it:
 * Software ("hscara VERSION"), hscara_version, hscara_commit, command (as given to
 * hs_provenance_set_command), date_utc and Creation Time (ISO 8601, UTC). On any error:
 * HS_EIO naming path, and no file at path. */
int hs_plot_png(const char *path, int width, int height, const hs_panel *panels, int npanels,
                int ncols, hs_error *err);
/* The same figure as format "png", "svg" or "pdf" (PLplot's cairo devices; for SVG and
 * PDF width x height is the page size in points). */
int hs_plot_file(const char *path, const char *format, int width, int height,
                 const hs_panel *panels, int npanels, int ncols, hs_error *err);

/* Options of hs_plot_png_flags. */
#define HS_PLOT_LOG_X 1u /* every series' x holds log10 values (e.g. of a frequency in Hz):
                            the x axis is labelled and gridded in powers of ten */
/* hs_plot_png with options (HS_PLOT_* bits); flags 0 is hs_plot_png. */
int hs_plot_png_flags(const char *path, int width, int height, const hs_panel *panels,
                      int npanels, int ncols, unsigned flags, hs_error *err);

/* A key and value for a PNG text chunk (tEXt; iTXt for non-ASCII values). Keys are 1-79
 * printable Latin-1 characters ("Title", "scenario_name"). */
typedef struct hs_png_text {
  const char *key, *value;
} hs_png_text;

/* hs_plot_png with ntext more text chunks after the standard ones. */
int hs_plot_png_text(const char *path, int width, int height, const hs_panel *panels,
                     int npanels, int ncols, const hs_png_text *text, int ntext,
                     hs_error *err);

#ifdef __cplusplus
}
#endif
#endif
