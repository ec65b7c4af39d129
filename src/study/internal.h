/* Private helpers of the studies layer (src/study). */
#ifndef HSCARA_STUDY_INTERNAL_H
#define HSCARA_STUDY_INTERNAL_H

#include <stddef.h>

#include "hscara/common.h"

/* An SQL identifier: "name" with embedded quotes doubled; 0 (and "") if it does not fit
 * in buf[n]. */
int hs_sql_quoted(const char *name, char *buf, size_t n);

/* ---- the results database's identity (db.c; docs/studies.md) */
#define HS_DB_APPLICATION_ID 0x48536462 /* PRAGMA application_id: "HSdb" */
#define HS_DB_SCHEMA_VERSION 1          /* PRAGMA user_version of the current schema */
#define HS_DB_NAME_MAX 128              /* a key's or metric's name: fewer bytes */

/* What hs_db_schema_check found. */
typedef struct hs_db_schema {
  int empty;          /* no tables at all (a new file) */
  int stamped;        /* application_id is hscara's */
  int damaged;        /* stamped, but the tables are not the schema */
  int has_objective;  /* study.objective (every schema but the first) */
  int nkeys, nmetrics;
} hs_db_schema;
struct sqlite3;
/* HS_OK if db is empty or holds exactly hscara's schema (application_id hscara's or 0:
 * an earlier hscara's): the tables study, keys and metrics with their columns, and cases
 * with the fixed columns, then one per row of keys and one per row of metrics, in order.
 * Otherwise HS_EINVAL with the first difference (a missing column named). Reads only. */
int hs_db_schema_check(struct sqlite3 *db, const char *path, hs_db_schema *sc, hs_error *err);
/* Opens an hscara results database read-only (mode=ro; immutable=1 where SQLite cannot
 * make its WAL index because the directory is not writable) and checks its schema
 * (an empty file is refused). */
int hs_db_open_read(const char *path, struct sqlite3 **db, hs_db_schema *sc, hs_error *err);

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

/* hs_study_params_at on another base (a measured record's own scenario). */
int hs_study_params_from(const hs_study *s, const hs_experiment_params *base, const double *x,
                         hs_experiment_params *p, hs_error *err);

#endif
