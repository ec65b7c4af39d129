/* hscara report: records read back from disk (CSV or MAT), with their provenance.
 *
 * A record is what `hscara run` writes: a table of named columns with units, and (since
 * record format 1) a provenance header: version, commit, command, date, scenario name and
 * the complete effective scenario. Records written before the header existed are read
 * too: the provenance is then empty and the units come from the library's own column
 * table (hs_record_columns) by name, "" for a column it does not know.
 *
 * CSV provenance (lines before the column names):
 *   # hscara-record 1
 *   # version: 0.2.0            # commit: ...   # command: ...   # date_utc: ...
 *   # scenario_name: NAME       # units: t=s theta1=rad ... ('_' for spaces in a unit)
 *   # scenario:                 then every scenario line prefixed by "#   "
 * MAT: the column vectors, char variables hscara_version, hscara_commit, command,
 * date_utc, scenario_name, scenario, and the struct `units`.
 *
 * Private to the report, plot and fmu modules (and their tests). */
#ifndef HSCARA_REPORT_RECORD_H
#define HSCARA_REPORT_RECORD_H

#include "hscara/common.h"
#include "hscara/experiment.h"

typedef struct hs_recfile {
  char path[1024];
  int ncols;
  long nrows;
  char **names;          /* ncols column names */
  char **units;          /* ncols units ("" when unknown) */
  double *data;          /* column-major: data[j * nrows + i] */
  /* provenance; NULL when the record does not carry it */
  char *version, *commit, *command, *date_utc, *scenario_name;
  char *scenario;        /* the effective scenario text (YAML) */
  int format;            /* record format from "# hscara-record N" (0: none) */
} hs_recfile;

/* Reads a .csv or .mat record (by extension; anything else is tried as CSV). Errors name
 * the file and, for CSV, the line and column. On error *r is empty (hs_recfile_free'd). */
int hs_recfile_read(const char *path, hs_recfile *r, hs_error *err);

/* A copy of an in-memory record (from hs_experiment_record), columns from the library's
 * table; provenance left NULL for the caller to fill (strings it sets are freed by
 * hs_recfile_free, so they must be malloc'd). */
int hs_recfile_from_record(const hs_record *rec, const char *name, hs_recfile *r,
                           hs_error *err);

void hs_recfile_free(hs_recfile *r);

/* Index of column name, or -1. */
int hs_recfile_col(const hs_recfile *r, const char *name);
/* Column j as a contiguous array of nrows values. */
static inline const double *hs_recfile_column(const hs_recfile *r, int j) {
  return r->data + (long)j * r->nrows;
}

/* The structure of a MAT 5 file checked before libmatio reads it (mat_check.c): every
 * element inside the one that holds it, every array's dimensions within its data, the
 * variables tiling the file (and as many as hscara's header names). HS_OK for a MAT 4
 * or 7.3 file (libmatio's to read), or for one too short for a header. *size: the
 * file's size in bytes. */
int hs_mat5_check_file(const char *path, double *size, hs_error *err);

/* strdup for C11 (NULL on allocation failure or NULL input). */
char *hs_report_strdup(const char *s);

#endif
