/* hscara timetable: a signal given as a table of samples in time, read from a CSV file,
 * so that a measured valve command or an externally planned joint trajectory can drive a
 * simulation (traj.kind table, control.mode open_loop).
 *
 * File: one row per sample, comma-separated, a time column (s) then ncols value columns
 * (their units are the consumer's: rad for joint references, V or A for valve commands).
 * Blank lines and lines that start with '#' are skipped (so hscara's own records, with
 * their provenance comments, read as they are); the first other line is a header of
 * column names if its first cell is not a number. Times must increase strictly.
 *
 * Between samples the value is interpolated linearly or held (zero-order hold: the value
 * of the last sample at or before t); before the first sample it is the first row's,
 * after the last the last row's. Linear interpolation returns each sample's value
 * exactly at its time.
 *
 * The table is read and allocated once (at experiment creation); evaluation allocates
 * nothing, has no side effects, and costs a binary search, O(log rows). */
#ifndef HSCARA_TIMETABLE_H
#define HSCARA_TIMETABLE_H

#include <stddef.h>

#include "hscara/common.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Longest file name a scenario key holds, with its terminating NUL. */
#define HS_PATH_MAX 256

/* Most value columns of a table, and limits on what is read. */
#define HS_TIMETABLE_MAX_COLS 8
#define HS_TIMETABLE_MAX_BYTES ((size_t)256 << 20)  /* 256 MiB of text */
#define HS_TIMETABLE_MAX_VALUE 1e9                   /* |value| and |time| bound */

typedef enum hs_interp {
  HS_INTERP_LINEAR = 0, /* straight lines between samples */
  HS_INTERP_HOLD = 1    /* zero-order hold: the last sample at or before t */
} hs_interp;

typedef struct hs_timetable {
  long nrows;          /* samples, >= 1 */
  int ncols;           /* value columns */
  hs_interp interp;
  double *t;           /* s, nrows strictly increasing times */
  double *v;           /* nrows x ncols values, row-major */
} hs_timetable;

/* Reads the CSV file path (a regular file) into tb with exactly ncols value columns.
 * key names the scenario key in messages ("traj.table.file: cmd.csv:5:2: 'x' is not a
 * number"); colnames (ncols + 1 names, for messages) may be NULL. On error tb is empty
 * (and needs no free). */
int hs_timetable_read(hs_timetable *tb, const char *path, int ncols, hs_interp interp,
                      const char *key, const char *const *colnames, hs_error *err);
/* The same from text[0..len); name stands for the file in messages. */
int hs_timetable_parse(hs_timetable *tb, const char *text, size_t len, const char *name,
                       int ncols, hs_interp interp, const char *key,
                       const char *const *colnames, hs_error *err);
void hs_timetable_free(hs_timetable *tb); /* NULL-safe; leaves tb empty */

/* The values at time t (value[ncols]) and, if rate is not NULL, their time derivatives
 * (rate[ncols]: the segment's slope for linear interpolation inside the table, else 0). */
void hs_timetable_eval(const hs_timetable *tb, double t, double *value, double *rate);

const char *hs_interp_name(hs_interp k);
int hs_interp_parse(const char *s, hs_interp *out); /* "linear" "hold" */

#ifdef __cplusplus
}
#endif
#endif
