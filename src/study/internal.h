/* Private helpers of the studies layer (src/study). */
#ifndef HSCARA_STUDY_INTERNAL_H
#define HSCARA_STUDY_INTERNAL_H

#include <stddef.h>

/* An SQL identifier: "name" with embedded quotes doubled. */
void hs_sql_quoted(const char *name, char *buf, size_t n);

#include "hscara/common.h"
/* DB_PATH.records/, created if needed, for --keep-records; its path into buf. */
int hs_records_dir(const char *db_path, char *buf, size_t n, hs_error *err);

#include "hscara/study.h"
/* hs_study_read_buffer with at most max_cases cases (sampled counts, the grid's product)
 * and at most min(max_cases, 10^6) values in a linspace / logspace, for a caller that
 * must bound the work of reading (the fuzz target); hs_study_read_* allow 10^7 cases. */
int hs_study_read_bounded(const char *text, size_t len, const char *name, const char *dir,
                          long max_cases, hs_study *s, hs_error *err);

/* A derived key of the studies (actuators.displacement_m3_rad, valves.rated_flow_m3_s:
 * several registry keys set together, from the values p holds) given as text, on p:
 * HS_OK, HS_EINVAL with a message that starts with where (may be NULL), or 1 when name
 * is no derived key. For --set, scenario files and a study's set:, so that a study's
 * key names rerun a case anywhere. */
int hs_derived_key_set(hs_experiment_params *p, const char *name, const char *text,
                       const char *where, hs_error *err);

/* How many values the study readers have applied to a base scenario to check them, since
 * the process started (for the test that a sampled study is checked per key, not per
 * case). */
long hs_study_value_checks(void);

#endif
