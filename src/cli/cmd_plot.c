/* hscara plot: quick figures of any columns of one or more records (PNG, SVG, PDF). */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "cli.h"
#include "hscara/plot.h"
#include "hscara/results.h"
#include "report/record.h"

enum { OPT_OUT = 1, OPT_X, OPT_SIZE, OPT_QUIET };

static const hs_cli_option options[] = {{"output", 'o', 1, OPT_OUT},
                                        {"x", 'x', 1, OPT_X},
                                        {"size", 0, 1, OPT_SIZE},
                                        {"quiet", 'q', 0, OPT_QUIET},
                                        {NULL, 0, 0, 0}};

#define MAX_RECORDS 6
#define MAX_COLUMNS 16
#define MAX_PANELS 8

static int has_suffix(const char *s, const char *suf) {
  size_t n = strlen(s), m = strlen(suf);
  return n >= m && strcmp(s + n - m, suf) == 0;
}

static int is_record_arg(const char *a) {
  struct stat st;
  return has_suffix(a, ".csv") || has_suffix(a, ".mat") || has_suffix(a, ".db") ||
         (stat(a, &st) == 0 && S_ISREG(st.st_mode));
}

/* A study database (`hscara sweep`, `hscara optimize`): the study's figures, each a PNG
 * with the CSV of its data beside it, in the directory -o names (default: DB's name
 * without .db). The columns given are the metrics to draw. */
static int plot_study(const char *db, const char *dir, const char *const *metrics,
                      int nmetrics, int quiet) {
  char dir_buf[4096];
  if (!dir) {
    size_t n = strlen(db) - 3; /* ".db" */
    snprintf(dir_buf, sizeof dir_buf, "%.*s-figures", (int)n, db);
    dir = dir_buf;
  }
  hs_error err = {0};
  int nfig = hs_study_plot(db, dir, nmetrics ? metrics : NULL, nmetrics, &err);
  if (nfig < 0) {
    hs_cli_error("plot", "%s", err.msg);
    return HS_EXIT_USAGE;
  }
  if (!quiet) printf("%d figures in %s\n", nfig, dir);
  return HS_EXIT_OK;
}

static const char *base_name(const char *path) {
  const char *s = strrchr(path, '/');
  return s ? s + 1 : path;
}

static int plot_main(int argc, char **argv) {
  hs_cli_parser ps = {argc, argv, 1, 0, "plot"};
  const char *records[MAX_RECORDS], *columns[MAX_COLUMNS], *out = NULL, *xcol = "t", *arg;
  int nrec = 0, ncol = 0, id, width = 1000, height = 0, quiet = 0;
  while ((id = hs_cli_next(&ps, options, &arg)) != HS_CLI_END) {
    switch (id) {
    case 'h': fputs(hs_cmd_plot.usage, stdout); return HS_EXIT_OK;
    case OPT_OUT: out = arg; break;
    case OPT_X: xcol = arg; break;
    case OPT_QUIET: quiet = 1; break;
    case OPT_SIZE:
      if (sscanf(arg, "%dx%d", &width, &height) != 2 || width < 200 || height < 150 ||
          width > 10000 || height > 10000) {
        hs_cli_error("plot", "--size %s: expected WIDTHxHEIGHT in pixels, 200x150 to "
                             "10000x10000", arg);
        return HS_EXIT_USAGE;
      }
      break;
    case HS_CLI_POSITIONAL:
      if (is_record_arg(arg)) {
        if (nrec == MAX_RECORDS) {
          hs_cli_error("plot", "%s: at most %d records in one figure", arg, MAX_RECORDS);
          return HS_EXIT_USAGE;
        }
        records[nrec++] = arg;
      } else {
        if (ncol == MAX_COLUMNS) {
          hs_cli_error("plot", "%s: at most %d columns in one figure", arg, MAX_COLUMNS);
          return HS_EXIT_USAGE;
        }
        columns[ncol++] = arg;
      }
      break;
    default: return HS_EXIT_USAGE;
    }
  }
  if (nrec == 0) {
    hs_cli_error("plot", "no record given (a .csv or .mat file; see hscara plot --help)");
    return HS_EXIT_USAGE;
  }
  for (int k = 0; k < nrec; ++k)
    if (has_suffix(records[k], ".db")) {
      if (nrec > 1) {
        hs_cli_error("plot", "%s: a study database is plotted on its own", records[k]);
        return HS_EXIT_USAGE;
      }
      return plot_study(records[k], out, columns, ncol, quiet);
    }

  /* output file and format from its extension */
  char out_buf[4096];
  if (!out) {
    const char *b = base_name(records[0]);
    size_t stem = strlen(b) - (strrchr(b, '.') ? strlen(strrchr(b, '.')) : 0);
    snprintf(out_buf, sizeof out_buf, "%.*s.png", (int)stem, b);
    out = out_buf;
  }
  const char *format = has_suffix(out, ".png") ? "png"
                       : has_suffix(out, ".svg") ? "svg"
                       : has_suffix(out, ".pdf") ? "pdf"
                                                 : NULL;
  if (!format) {
    hs_cli_error("plot", "-o %s: the file name must end in .png, .svg or .pdf", out);
    return HS_EXIT_USAGE;
  }

  hs_recfile recs[MAX_RECORDS];
  memset(recs, 0, sizeof recs);
  int rc = HS_EXIT_OK;
  hs_error err = {0};
  for (int k = 0; k < nrec; ++k) {
    if (hs_recfile_read(records[k], &recs[k], &err)) {
      hs_cli_error("plot", "%s", err.msg);
      rc = HS_EXIT_USAGE;
      goto done;
    }
  }
  if (ncol == 0) { /* default: both joint angles, or the first column after time */
    if (hs_recfile_col(&recs[0], "theta1") >= 0 && hs_recfile_col(&recs[0], "theta2") >= 0) {
      columns[ncol++] = "theta1";
      columns[ncol++] = "theta2";
    } else if (recs[0].ncols > 1) {
      columns[ncol++] = recs[0].names[recs[0].names[0][0] == 't' && !recs[0].names[0][1]];
    }
  }
  for (int k = 0; k < nrec; ++k) {
    const char *need[MAX_COLUMNS + 1];
    for (int c = 0; c < ncol; ++c) need[c] = columns[c];
    need[ncol] = xcol;
    for (int c = 0; c <= ncol; ++c)
      if (hs_recfile_col(&recs[k], need[c]) < 0) {
        hs_cli_error("plot", "%s: no column '%s' (hscara run --columns lists them)",
                     records[k], need[c]);
        rc = HS_EXIT_USAGE;
        goto done;
      }
  }

  /* one panel per unit, in the order the columns were named */
  const char *panel_unit[MAX_PANELS];
  int npanels = 0, col_panel[MAX_COLUMNS];
  for (int c = 0; c < ncol; ++c) {
    const char *u = recs[0].units[hs_recfile_col(&recs[0], columns[c])];
    int p = 0;
    while (p < npanels && strcmp(panel_unit[p], u) != 0) ++p;
    if (p == npanels) {
      if (npanels == MAX_PANELS) {
        hs_cli_error("plot", "columns of more than %d different units", MAX_PANELS);
        rc = HS_EXIT_USAGE;
        goto done;
      }
      panel_unit[npanels++] = u;
    }
    col_panel[c] = p;
  }
  hs_series series[MAX_RECORDS * MAX_COLUMNS];
  char labels[MAX_RECORDS * MAX_COLUMNS][160];
  char ylabels[MAX_PANELS][512], xlabel[160];
  hs_panel panels[MAX_PANELS];
  const int xj0 = hs_recfile_col(&recs[0], xcol);
  snprintf(xlabel, sizeof xlabel, "%s (%s)", xcol, recs[0].units[xj0][0] ? recs[0].units[xj0] : "-");
  int ns = 0;
  for (int p = 0; p < npanels; ++p) {
    panels[p] = (hs_panel){NULL, xlabel, ylabels[p], series + ns, 0, 0};
    ylabels[p][0] = '\0';
    size_t used = 0;
    for (int c = 0; c < ncol; ++c) {
      if (col_panel[c] != p) continue;
      used += (size_t)snprintf(ylabels[p] + used, used < sizeof ylabels[p] ? sizeof ylabels[p] - used : 0,
                               "%s%s", used ? ", " : "", columns[c]);
      for (int k = 0; k < nrec; ++k) {
        const hs_recfile *r = &recs[k];
        if (nrec > 1) snprintf(labels[ns], sizeof labels[ns], "%.40s (%.100s)", columns[c], r->path);
        else snprintf(labels[ns], sizeof labels[ns], "%s", columns[c]);
        series[ns] = (hs_series){hs_recfile_column(r, hs_recfile_col(r, xcol)),
                                 hs_recfile_column(r, hs_recfile_col(r, columns[c])),
                                 (int)r->nrows, labels[ns], k % 3, c % 7};
        ++ns;
        ++panels[p].nseries;
      }
    }
    if (used < sizeof ylabels[p])
      snprintf(ylabels[p] + used, sizeof ylabels[p] - used, " (%s)",
               panel_unit[p][0] ? panel_unit[p] : "-");
    /* a path in the plane is drawn to scale */
    panels[p].equal_aspect = strcmp(recs[0].units[xj0], "m") == 0 && strcmp(panel_unit[p], "m") == 0;
    if (p == 0 && nrec == 1)
      panels[p].title = recs[0].scenario_name ? recs[0].scenario_name : base_name(records[0]);
  }
  if (height == 0) height = npanels == 1 ? 600 : 300 * npanels + 60;
  if (hs_plot_file(out, format, width, height, panels, npanels, 1, &err)) {
    hs_cli_error("plot", "%s", err.msg);
    rc = HS_EXIT_USAGE;
    goto done;
  }
  if (!quiet)
    printf("%s: %d column%s of %d record%s\n", out, ncol, ncol == 1 ? "" : "s", nrec,
           nrec == 1 ? "" : "s");
done:
  for (int k = 0; k < nrec; ++k) hs_recfile_free(&recs[k]);
  return rc;
}

const hs_cli_command hs_cmd_plot = {
    "plot", "figures of any columns of records (PNG, SVG, PDF)",
    "usage: hscara plot RECORD.csv|RECORD.mat [RECORD ...] [COLUMN ...] [-x COLUMN]\n"
    "                   [-o FILE.png|FILE.svg|FILE.pdf] [--size WxH] [--quiet]\n"
    "       hscara plot RESULTS.db [METRIC ...] [-o DIR] [--quiet]\n"
    "\n"
    "Draws the named columns of each record against time (or against the column given\n"
    "with -x, e.g. `-x x_ee y_ee` for the end effector's path, drawn to scale), one panel\n"
    "per unit, the unit taken from the record. Several records are overlaid (solid,\n"
    "dashed, dotted) for comparison. Default columns: theta1 theta2.\n"
    "\n"
    "A study database (hscara sweep or optimize) gets the study's figures instead, as PNG\n"
    "with the CSV of each figure's data beside it, in DIR (default: RESULTS-figures):\n"
    "metrics against the varied keys, heat maps, histograms and scatter matrices of a\n"
    "Monte Carlo, sensitivity bar charts, an optimisation's convergence history. METRIC\n"
    "names the metrics to draw (default: every kept metric that varies, wall times\n"
    "left out).\n"
    "\n"
    "  RECORD             a record written by hscara run (CSV or MAT); up to 6\n"
    "  COLUMN             a column name (hscara run --columns); up to 16\n"
    "  -x, --x COLUMN     the horizontal axis (default: t, time in s)\n"
    "  -o, --output FILE  the figure; its extension picks the format (default:\n"
    "                     RECORD's name with .png, in the current directory)\n"
    "      --size WxH     pixels for PNG, points for SVG and PDF (default 1000 wide)\n"
    "  -q, --quiet        print nothing but errors\n"
    "  -h, --help         this text\n"
    "\n"
    "The figure is written to a temporary file and renamed: an error leaves no file.\n"
    "exit status: 0 ok, 2 usage or input error (unknown column, unreadable record).\n",
    plot_main};
