/* Line figures through PLplot's cairo devices (PNG, SVG, PDF), written atomically
 * (outfile.h), verified complete and given provenance (PNG text chunks, an SVG
 * comment). */
#define _POSIX_C_SOURCE 200809L
#include "hscara/plot.h"

#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/io.h"
#include "outfile.h"
#include "plplot_lazy.h"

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

/* ---- PNG structure (ISO/IEC 15948, sec. 5): signature, then chunks of a 4-byte
 * big-endian length, a 4-byte type, the data and a CRC-32 of type and data; IHDR first,
 * IEND last. ---- */
static const unsigned char k_png_sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};

/* CRC-32 of the PNG standard (Annex D: polynomial 0xEDB88320, reflected, initial and
 * final complement); crc starts at 0 and is chained over pieces. */
static uint32_t png_crc(uint32_t crc, const unsigned char *p, size_t n) {
  static uint32_t table[256];
  static int ready;
  if (!ready) { /* idempotent: a race only recomputes the same values */
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = c & 1u ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      table[i] = c;
    }
    ready = 1;
  }
  crc = ~crc;
  for (size_t i = 0; i < n; ++i) crc = table[(crc ^ p[i]) & 0xffu] ^ (crc >> 8);
  return ~crc;
}

static uint32_t be32(const unsigned char *b) {
  return (uint32_t)b[0] << 24 | (uint32_t)b[1] << 16 | (uint32_t)b[2] << 8 | (uint32_t)b[3];
}
static void put_be32(unsigned char *b, uint32_t v) {
  b[0] = (unsigned char)(v >> 24), b[1] = (unsigned char)(v >> 16);
  b[2] = (unsigned char)(v >> 8), b[3] = (unsigned char)v;
}

/* NULL if buf is a complete PNG (signature, IHDR first, every CRC right, IEND last and
 * nothing after it); else what is wrong. *ihdr_end: offset after the IHDR chunk. */
static const char *png_check(const unsigned char *buf, size_t n, size_t *ihdr_end) {
  if (n < 8 || memcmp(buf, k_png_sig, 8) != 0) return "is not a PNG";
  size_t pos = 8;
  for (int first = 1;; first = 0) {
    if (n - pos < 12) return "is truncated";
    const uint32_t len = be32(buf + pos);
    if (len > n - pos - 12) return "is truncated";
    const unsigned char *type = buf + pos + 4;
    if (first && memcmp(type, "IHDR", 4) != 0) return "does not start with IHDR";
    if (png_crc(0, type, 4 + (size_t)len) != be32(type + 4 + len)) return "has a bad CRC";
    pos += 12 + (size_t)len;
    if (first) *ihdr_end = pos;
    if (memcmp(type, "IEND", 4) == 0) return pos == n ? NULL : "has data after IEND";
  }
}

/* One text chunk: tEXt for Latin-1-safe ASCII, iTXt (UTF-8) when the value has other
 * bytes. Keywords are 1-79 printable characters. */
static void put_text_chunk(hs_outfile *o, const char *key, const char *value) {
  int ascii = 1;
  for (const unsigned char *s = (const unsigned char *)value; *s; ++s)
    if (*s >= 0x80) ascii = 0;
  const size_t kl = strlen(key), vl = strlen(value);
  const size_t len = kl + 1 + (ascii ? 0 : 4) + vl;
  unsigned char *c = malloc(len + 12);
  if (!c) {
    if (!o->err) o->err = ENOMEM;
    return;
  }
  put_be32(c, (uint32_t)len);
  memcpy(c + 4, ascii ? "tEXt" : "iTXt", 4);
  unsigned char *p = c + 8;
  memcpy(p, key, kl + 1); /* with its NUL separator */
  p += kl + 1;
  if (!ascii) { /* uncompressed, no language tag, no translated keyword */
    memcpy(p, "\0\0\0\0", 4);
    p += 4;
  }
  memcpy(p, value, vl);
  put_be32(c + 8 + len, png_crc(0, c + 4, len + 4));
  hs_outfile_write(o, c, len + 12);
  free(c);
}

static unsigned char *read_whole(const char *path, size_t *n) {
  FILE *f = fopen(path, "rb");
  if (!f) return NULL;
  size_t cap = 1 << 16, len = 0;
  unsigned char *buf = malloc(cap);
  while (buf) {
    size_t got = fread(buf + len, 1, cap - len, f);
    len += got;
    if (len < cap) break;
    unsigned char *bigger = realloc(buf, cap * 2);
    if (!bigger) {
      free(buf);
      buf = NULL;
    } else {
      buf = bigger;
      cap *= 2;
    }
  }
  if (buf && ferror(f)) {
    free(buf);
    buf = NULL;
  }
  fclose(f);
  *n = len;
  return buf;
}

/* The cairo device for a format and the first and last bytes every complete file of it
 * has (cairo writes PDF's "%%EOF" and SVG's closing tag last). */
static const struct plot_format {
  const char *ext, *device, *magic, *tail;
} plot_formats[] = {{"png", "pngcairo", "\x89PNG\r\n\x1a\n", NULL},
                    {"svg", "svgcairo", "<?xml", "</svg>"},
                    {"pdf", "pdfcairo", "%PDF-", "%%EOF"}};

static int plot_impl(const char *path, const char *format, int width, int height,
                     const hs_panel *panels, int npanels, int ncols, unsigned flags,
                     const hs_png_text *extra, int nextra, hs_error *err);

int hs_plot_png(const char *path, int width, int height, const hs_panel *panels, int npanels,
                int ncols, hs_error *err) {
  return plot_impl(path, "png", width, height, panels, npanels, ncols, 0u, NULL, 0, err);
}

int hs_plot_png_flags(const char *path, int width, int height, const hs_panel *panels,
                      int npanels, int ncols, unsigned flags, hs_error *err) {
  return plot_impl(path, "png", width, height, panels, npanels, ncols, flags, NULL, 0, err);
}

int hs_plot_file(const char *path, const char *format, int width, int height,
                 const hs_panel *panels, int npanels, int ncols, hs_error *err) {
  return plot_impl(path, format, width, height, panels, npanels, ncols, 0u, NULL, 0, err);
}

int hs_plot_png_text(const char *path, int width, int height, const hs_panel *panels,
                     int npanels, int ncols, const hs_png_text *extra, int nextra,
                     hs_error *err) {
  return plot_impl(path, "png", width, height, panels, npanels, ncols, 0u, extra, nextra, err);
}

/* NULL if buf ends in tail (then only white space), else what is wrong. */
static const char *tail_check(const unsigned char *buf, size_t n, const char *tail) {
  while (n > 0 && (buf[n - 1] == '\n' || buf[n - 1] == '\r' || buf[n - 1] == ' ')) --n;
  const size_t k = strlen(tail);
  return n >= k && memcmp(buf + n - k, tail, k) == 0 ? NULL : "is truncated";
}

/* The provenance of an SVG as a comment inside its root element ("--" may not occur in a
 * comment: written "- -"). */
static void put_svg_comment(hs_outfile *o, const char *date, const hs_png_text *extra,
                            int nextra) {
  char head[512];
  snprintf(head, sizeof head, "\n<!-- made by hscara %s (commit %s) on %s with: ", hs_version(),
           hs_commit(), date);
  hs_outfile_puts(o, head);
  for (int pass = 0; pass <= nextra; ++pass) {
    const char *v = pass == 0 ? hs_provenance_command() : extra[pass - 1].value;
    if (pass > 0) {
      if (!extra[pass - 1].key || !v) continue;
      hs_outfile_printf(o, "; %s: ", extra[pass - 1].key);
    }
    for (const char *c = v; *c; ++c)
      hs_outfile_write(o, *c == '-' && c[1] == '-' ? "- " : c, 1 + (*c == '-' && c[1] == '-'));
  }
  hs_outfile_puts(o, " -->\n");
}

static int plot_impl(const char *path, const char *format, int width, int height,
                     const hs_panel *panels, int npanels, int ncols, unsigned flags,
                     const hs_png_text *extra, int nextra, hs_error *err) {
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
  if (strcmp(path, "-") == 0)
    return hs_error_set(err, HS_EINVAL, "plot: a figure needs a file name, not '-'");
  if (!hs_plplot_load(err)) return HS_EIO;
  /* PLplot exits the process when it cannot open its output file: the temporary (or, for
   * a FIFO or device, the scratch file) exists and is ours before PLplot opens it by name */
  hs_outfile o;
  int rc = hs_outfile_begin_named(&o, path, err);
  if (rc) return rc;
  const char *tmp = o.tmp_path;

  int nrows = (npanels + ncols - 1) / ncols;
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
  /* cairo and PLplot ignore write errors: the file must prove itself complete */
  size_t n = 0;
  unsigned char *buf = read_whole(tmp, &n);
  size_t ihdr_end = 0;
  const size_t ml = strlen(fmt->magic);
  const char *bad = !buf                                  ? "cannot be read back"
                    : n < ml || memcmp(buf, fmt->magic, ml) ? "is not what PLplot should write"
                    : fmt->tail                           ? tail_check(buf, n, fmt->tail)
                                                          : png_check(buf, n, &ihdr_end);
  if (bad) {
    free(buf);
    char what[200];
    snprintf(what, sizeof what, "write failed: the %s written by PLplot %s", fmt->ext, bad);
    return hs_outfile_fail(&o, err, what);
  }
  char date[32];
  hs_provenance_now(date, sizeof date);
  if (strcmp(fmt->ext, "pdf") == 0) { /* as written: a PDF's byte offsets forbid insertion */
    free(buf);
    return hs_outfile_commit(&o, err);
  }
  hs_outfile_truncate(&o);
  if (strcmp(fmt->ext, "svg") == 0) { /* the comment as the root element's first child */
    const unsigned char *root = buf, *end = buf + n;
    while ((root = memchr(root, '<', (size_t)(end - root))) && end - root > 4 &&
           memcmp(root, "<svg", 4) != 0)
      ++root;
    const unsigned char *gt = root ? memchr(root, '>', (size_t)(end - root)) : NULL;
    size_t cut = gt ? (size_t)(gt - buf) + 1 : n;
    hs_outfile_write(&o, buf, cut);
    put_svg_comment(&o, date, extra, nextra);
    hs_outfile_write(&o, buf + cut, n - cut);
    free(buf);
    return hs_outfile_commit(&o, err);
  }
  /* PNG: the same image with the provenance text chunks after IHDR */
  char software[64];
  snprintf(software, sizeof software, "hscara %s", hs_version());
  hs_outfile_write(&o, buf, ihdr_end);
  put_text_chunk(&o, "Software", software);
  put_text_chunk(&o, "hscara_version", hs_version());
  put_text_chunk(&o, "hscara_commit", hs_commit());
  put_text_chunk(&o, "command", hs_provenance_command());
  put_text_chunk(&o, "date_utc", date);
  put_text_chunk(&o, "Creation Time", date);
  for (int i = 0; i < nextra; ++i)
    if (extra[i].key && *extra[i].key && extra[i].value)
      put_text_chunk(&o, extra[i].key, extra[i].value);
  hs_outfile_write(&o, buf + ihdr_end, n - ihdr_end);
  free(buf);
  return hs_outfile_commit(&o, err);
}
