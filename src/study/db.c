/* The results database (SQLite). Schema (docs/studies.md):
 *   study(id = 1, format, name, kind, study_text, scenario_text, hscara_version,
 *         created_utc, ncases)
 *   keys(idx, name, unit, description)         the varied keys, in study order
 *   metrics(idx, name, unit, description)      the kept metrics, in study order
 *   cases(id PRIMARY KEY, status, message, wall_time_s, objective, feasible,
 *         "<key>"..., "<metric>"...)            one row per finished case
 * WAL journal, one transaction per case: a reader (hscara results, sqlite3) sees every
 * finished case while a sweep runs, and a killed sweep loses at most the cases that were
 * running. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <math.h>
#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "hscara/sweep.h"
#include "hscara/version.h"
#include "internal.h"
#include "../io/outfile.h"

#define HS_VERSION HS_VERSION_STRING

struct hs_study_db {
  sqlite3 *db;
  sqlite3_stmt *ins, *get;
  const hs_study *s;
  char path[1024];
};

static const char *kind_name(hs_study_kind k) {
  static const char *const n[] = {"grid", "monte_carlo", "morris", "optimize"};
  return n[k];
}

void hs_sql_quoted(const char *name, char *buf, size_t n) {
  size_t j = 0;
  if (n < 3) return;
  buf[j++] = '"';
  for (const char *c = name; *c && j + 3 < n; ++c) {
    if (*c == '"') buf[j++] = '"';
    buf[j++] = *c;
  }
  buf[j++] = '"';
  buf[j] = '\0';
}

static int db_error(hs_study_db *d, hs_error *err, const char *what) {
  return hs_error_set(err, HS_EIO, "%s: %s: %s", d->path, what, sqlite3_errmsg(d->db));
}

static int exec(hs_study_db *d, const char *sql, hs_error *err) {
  char *msg = NULL;
  if (sqlite3_exec(d->db, sql, NULL, NULL, &msg) != SQLITE_OK) {
    int rc = hs_error_set(err, HS_EIO, "%s: %s", d->path, msg ? msg : "SQL error");
    sqlite3_free(msg);
    return rc;
  }
  return HS_OK;
}


/* Appends to a growing SQL string; returns 0 on overflow. */
static int cat(char *sql, size_t cap, const char *s) {
  size_t n = strlen(sql), m = strlen(s);
  if (n + m + 1 > cap) return 0;
  memcpy(sql + n, s, m + 1);
  return 1;
}

#define SQL_CAP 32768

static void bind_double(sqlite3_stmt *st, int i, double v) {
  if (isnan(v)) sqlite3_bind_null(st, i); /* SQL NULL: not applicable, or failed */
  else sqlite3_bind_double(st, i, v);
}

/* The range a key covers in the study: the bounds of Morris and optimisation keys, the
 * extreme grid values, the truncation (or the support) of a distribution. */
static void key_range(const hs_study *s, int k, double *lo, double *hi) {
  const hs_study_key *key = &s->keys[k];
  *lo = *hi = NAN;
  if (!key->target.numeric) return;
  if (s->kind == HS_STUDY_MORRIS || s->kind == HS_STUDY_OPTIMIZE) {
    *lo = key->min;
    *hi = key->max;
  } else if (s->kind == HS_STUDY_MONTE_CARLO) {
    *lo = key->dist == HS_DIST_UNIFORM ? key->a : (isfinite(key->lo) ? key->lo : NAN);
    *hi = key->dist == HS_DIST_UNIFORM ? key->b : (isfinite(key->hi) ? key->hi : NAN);
  } else {
    for (int j = 0; j < key->nvalues; ++j) {
      if (!(key->values[j] >= *lo)) *lo = isnan(*lo) ? key->values[j] : fmin(*lo, key->values[j]);
      if (!(key->values[j] <= *hi)) *hi = isnan(*hi) ? key->values[j] : fmax(*hi, key->values[j]);
    }
  }
}

/* "100 x rms_path_error [m] + 10 x t_settle [s], minimised" */
static void objective_text(const hs_study *s, char *buf, size_t n) {
  size_t used = 0;
  buf[0] = '\0';
  for (int i = 0; i < s->opt.nobjective && used < n; ++i) {
    const hs_opt_term *t = &s->opt.objective[i];
    int w = snprintf(buf + used, n - used, "%s%g x %s [%s]", i ? " + " : "", t->weight,
                     hs_study_metric_name(t->metric), hs_study_metric_unit(t->metric));
    if (w < 0) break;
    used += (size_t)w;
  }
  if (used < n)
    snprintf(buf + used, n - used, "%s", s->opt.maximize ? ", maximised (stored negated)"
                                                           : ", minimised");
}

static int create_schema(hs_study_db *d, hs_error *err) {
  const hs_study *s = d->s;
  int rc = exec(d,
                "CREATE TABLE study(id INTEGER PRIMARY KEY CHECK (id = 1), format INTEGER NOT "
                "NULL, name TEXT NOT NULL, kind TEXT NOT NULL, study_text TEXT NOT NULL, "
                "scenario_text TEXT NOT NULL, hscara_version TEXT NOT NULL, created_utc TEXT NOT "
                "NULL, ncases INTEGER, objective TEXT);"
                "CREATE TABLE keys(idx INTEGER PRIMARY KEY, name TEXT NOT NULL, unit TEXT, "
                "description TEXT, min REAL, max REAL, log_scale INTEGER);"
                "CREATE TABLE metrics(idx INTEGER PRIMARY KEY, name TEXT NOT NULL, unit TEXT, "
                "description TEXT);",
                err);
  if (rc) return rc;
  static char sql[SQL_CAP];
  char col[300];
  snprintf(sql, sizeof sql,
           "CREATE TABLE cases(id INTEGER PRIMARY KEY, status TEXT NOT NULL CHECK (status IN "
           "('ok', 'failed', 'input')), message TEXT, wall_time_s REAL, objective REAL, "
           "feasible INTEGER");
  for (int k = 0; k < s->nkeys; ++k) {
    hs_sql_quoted(s->keys[k].name, col, sizeof col);
    if (!cat(sql, sizeof sql, ", ") || !cat(sql, sizeof sql, col) ||
        !cat(sql, sizeof sql, s->keys[k].target.numeric ? " REAL" : " TEXT"))
      return hs_error_set(err, HS_EINVAL, "%s: too many columns", d->path);
  }
  for (int m = 0; m < s->nmetrics; ++m) {
    hs_sql_quoted(hs_study_metric_name(s->metrics[m]), col, sizeof col);
    if (!cat(sql, sizeof sql, ", ") || !cat(sql, sizeof sql, col) || !cat(sql, sizeof sql, " REAL"))
      return hs_error_set(err, HS_EINVAL, "%s: too many columns", d->path);
  }
  if (!cat(sql, sizeof sql, ");")) return hs_error_set(err, HS_EINVAL, "%s: too many columns", d->path);
  if ((rc = exec(d, sql, err))) return rc;

  sqlite3_stmt *st;
  char when[32];
  time_t t = time(NULL);
  struct tm tm;
  gmtime_r(&t, &tm);
  strftime(when, sizeof when, "%Y-%m-%dT%H:%M:%SZ", &tm);
  if (sqlite3_prepare_v2(d->db, "INSERT INTO study VALUES(1, ?, ?, ?, ?, ?, ?, ?, ?, ?)", -1, &st,
                         NULL) != SQLITE_OK)
    return db_error(d, err, "prepare");
  sqlite3_bind_int(st, 1, s->format);
  sqlite3_bind_text(st, 2, s->name, -1, SQLITE_TRANSIENT);
  sqlite3_bind_text(st, 3, kind_name(s->kind), -1, SQLITE_STATIC);
  sqlite3_bind_text(st, 4, s->text, -1, SQLITE_TRANSIENT);
  sqlite3_bind_text(st, 5, s->scenario_text, -1, SQLITE_TRANSIENT);
  sqlite3_bind_text(st, 6, HS_VERSION, -1, SQLITE_STATIC);
  sqlite3_bind_text(st, 7, when, -1, SQLITE_TRANSIENT);
  if (s->kind == HS_STUDY_OPTIMIZE) sqlite3_bind_null(st, 8);
  else sqlite3_bind_int64(st, 8, s->ncases);
  if (s->kind == HS_STUDY_OPTIMIZE) {
    char obj[512];
    objective_text(s, obj, sizeof obj);
    sqlite3_bind_text(st, 9, obj, -1, SQLITE_TRANSIENT);
  }
  int ok = sqlite3_step(st) == SQLITE_DONE;
  sqlite3_finalize(st);
  if (!ok) return db_error(d, err, "insert study");
  for (int pass = 0; pass < 2; ++pass) {
    const int n = pass == 0 ? s->nkeys : s->nmetrics;
    const char *q = pass == 0 ? "INSERT INTO keys VALUES(?, ?, ?, ?, ?, ?, ?)"
                              : "INSERT INTO metrics VALUES(?, ?, ?, ?)";
    if (sqlite3_prepare_v2(d->db, q, -1, &st, NULL) != SQLITE_OK) return db_error(d, err, "prepare");
    for (int i = 0; i < n && ok; ++i) {
      const int m = pass ? s->metrics[i] : 0;
      sqlite3_bind_int(st, 1, i);
      sqlite3_bind_text(st, 2, pass ? hs_study_metric_name(m) : s->keys[i].name, -1, SQLITE_TRANSIENT);
      sqlite3_bind_text(st, 3, pass ? hs_study_metric_unit(m) : s->keys[i].target.unit, -1,
                        SQLITE_TRANSIENT);
      sqlite3_bind_text(st, 4, pass ? hs_study_metric_description(m) : s->keys[i].target.doc, -1,
                        SQLITE_TRANSIENT);
      if (pass == 0) {
        double lo, hi;
        key_range(s, i, &lo, &hi);
        bind_double(st, 5, lo);
        bind_double(st, 6, hi);
        sqlite3_bind_int(st, 7, s->keys[i].log_scale);
      }
      ok = sqlite3_step(st) == SQLITE_DONE;
      sqlite3_reset(st);
    }
    sqlite3_finalize(st);
    if (!ok) return db_error(d, err, "insert keys/metrics");
  }
  return HS_OK;
}

/* First line where a and b differ (1-based). */
static int first_diff_line(const char *a, const char *b) {
  int line = 1;
  for (; *a && *a == *b; ++a, ++b)
    if (*a == '\n') ++line;
  return line;
}

/* The kept metrics must be the database's, in order: `metrics: all` keeps every metric of
 * the hscara that reads the study, and a newer one has more (its cases could not be
 * stored in the old columns). 1 if they are. */
static int check_metrics(hs_study_db *d, hs_error *err) {
  const hs_study *s = d->s;
  sqlite3_stmt *st;
  if (sqlite3_prepare_v2(d->db, "SELECT name FROM metrics ORDER BY idx", -1, &st, NULL) !=
      SQLITE_OK)
    return db_error(d, err, "read metrics");
  int i = 0, rc = 1;
  for (; rc == 1 && sqlite3_step(st) == SQLITE_ROW; ++i) {
    const char *have = (const char *)sqlite3_column_text(st, 0);
    const char *want = i < s->nmetrics ? hs_study_metric_name(s->metrics[i]) : NULL;
    if (!have || !want || strcmp(have, want) != 0)
      rc = hs_error_set(err, HS_EINVAL, "%s was started with other metrics (its metric %d is "
                        "'%s', this study's '%s'; `metrics: all` grows when hscara gains "
                        "metrics): use --new to start afresh, or another -o", d->path, i + 1,
                        have ? have : "?", want ? want : "(none)");
  }
  sqlite3_finalize(st);
  if (rc == 1 && i != s->nmetrics)
    rc = hs_error_set(err, HS_EINVAL, "%s was started with %d metrics, this study keeps %d "
                      "(`metrics: all` grows when hscara gains metrics): use --new to start "
                      "afresh, or another -o", d->path, i, s->nmetrics);
  return rc;
}

/* 1: the database holds this study; 0: it is empty (no study table); < 0: error. */
static int check_identity(hs_study_db *d, hs_error *err) {
  sqlite3_stmt *st;
  if (sqlite3_prepare_v2(d->db, "SELECT count(*) FROM sqlite_master WHERE name = 'study'", -1,
                         &st, NULL) != SQLITE_OK)
    return hs_error_set(err, HS_EINVAL, "%s: not an hscara results database: %s", d->path,
                        sqlite3_errmsg(d->db));
  int have = sqlite3_step(st) == SQLITE_ROW && sqlite3_column_int(st, 0) > 0;
  sqlite3_finalize(st);
  if (!have) {
    if (sqlite3_prepare_v2(d->db, "SELECT count(*) FROM sqlite_master", -1, &st, NULL) != SQLITE_OK)
      return db_error(d, err, "read");
    int other = sqlite3_step(st) == SQLITE_ROW && sqlite3_column_int(st, 0) > 0;
    sqlite3_finalize(st);
    if (other)
      return hs_error_set(err, HS_EINVAL, "%s: an SQLite database, but not an hscara results "
                          "database: refusing to touch it", d->path);
    return 0;
  }
  if (sqlite3_prepare_v2(d->db, "SELECT study_text, scenario_text, hscara_version, name, "
                         "created_utc FROM study WHERE id = 1", -1, &st, NULL) != SQLITE_OK)
    return db_error(d, err, "read study");
  if (sqlite3_step(st) != SQLITE_ROW) {
    sqlite3_finalize(st);
    return hs_error_set(err, HS_EINVAL, "%s: the study table is empty", d->path);
  }
  const char *text = (const char *)sqlite3_column_text(st, 0);
  const char *scen = (const char *)sqlite3_column_text(st, 1);
  const char *ver = (const char *)sqlite3_column_text(st, 2);
  const char *name = (const char *)sqlite3_column_text(st, 3);
  const char *when = (const char *)sqlite3_column_text(st, 4);
  int rc = 1;
  const hs_study *s = d->s;
  if (!text || strcmp(text, s->text) != 0)
    rc = hs_error_set(err, HS_EINVAL, "%s holds another study ('%s', created %s): its study text "
                      "differs from this one from line %d on; use --new to start this study "
                      "afresh in that file (its cases are deleted), or another -o",
                      d->path, name ? name : "?", when ? when : "?",
                      first_diff_line(text ? text : "", s->text));
  else if (!scen || strcmp(scen, s->scenario_text) != 0)
    rc = hs_error_set(err, HS_EINVAL, "%s: the same study text, but its base scenario has "
                      "changed since the database was started (line %d of the effective "
                      "scenario); use --new to start afresh", d->path,
                      first_diff_line(scen ? scen : "", s->scenario_text));
  else if (!ver || strcmp(ver, HS_VERSION) != 0)
    rc = hs_error_set(err, HS_EINVAL, "%s was written by hscara %s, this is %s: its results "
                      "may differ; use --new to start afresh", d->path, ver ? ver : "?",
                      HS_VERSION);
  sqlite3_finalize(st);
  return rc == 1 ? check_metrics(d, err) : rc;
}

static int prepare_statements(hs_study_db *d, hs_error *err) {
  const hs_study *s = d->s;
  static char sql[SQL_CAP];
  char sel[SQL_CAP / 2] = "SELECT status, message, wall_time_s";
  char col[300];
  snprintf(sql, sizeof sql, "INSERT INTO cases(id, status, message, wall_time_s, objective, feasible");
  for (int k = 0; k < s->nkeys; ++k) {
    hs_sql_quoted(s->keys[k].name, col, sizeof col);
    cat(sql, sizeof sql, ", ");
    cat(sql, sizeof sql, col);
    cat(sel, sizeof sel, ", ");
    cat(sel, sizeof sel, col);
  }
  for (int m = 0; m < s->nmetrics; ++m) {
    hs_sql_quoted(hs_study_metric_name(s->metrics[m]), col, sizeof col);
    cat(sql, sizeof sql, ", ");
    cat(sql, sizeof sql, col);
    cat(sel, sizeof sel, ", ");
    cat(sel, sizeof sel, col);
  }
  cat(sql, sizeof sql, ") VALUES(?, ?, ?, ?, ?, ?");
  for (int i = 0; i < s->nkeys + s->nmetrics; ++i) cat(sql, sizeof sql, ", ?");
  if (!cat(sql, sizeof sql, ")") || !cat(sel, sizeof sel, " FROM cases WHERE id = ?"))
    return hs_error_set(err, HS_EINVAL, "%s: too many columns", d->path);
  if (sqlite3_prepare_v2(d->db, sql, -1, &d->ins, NULL) != SQLITE_OK ||
      sqlite3_prepare_v2(d->db, sel, -1, &d->get, NULL) != SQLITE_OK)
    return db_error(d, err, "prepare");
  return HS_OK;
}

/* The system's reason for SQLite's last failure when it is the storage's (a full disk,
 * a quota, an I/O error); 0 otherwise (SQLite probes files that need not exist, so its
 * last errno alone says nothing). */
static int storage_errno(sqlite3 *db) {
  if (db && sqlite3_errcode(db) == SQLITE_FULL) return ENOSPC; /* SQLite drops that errno */
  const int e = db ? sqlite3_system_errno(db) : 0;
  return e == ENOSPC || e == EDQUOT || e == EIO || e == EFBIG || e == EROFS ? e : 0;
}

/* "PATH: WHAT: REASON", the reason the storage's where it is. */
static int db_failure(sqlite3 *db, const char *path, const char *what, hs_error *err) {
  const int e = storage_errno(db);
  return hs_error_set(err, HS_EIO, "%s: %s: %s", path, what,
                      e ? strerror(e) : db ? sqlite3_errmsg(db) : "out of memory");
}

/* A new database is made under a temporary name beside path (src/io/outfile.h: unique,
 * registered for removal on a signal) with its schema, no journal beside it, and renamed
 * into place: a failure, a full disk among them, leaves no file at all. */
static int create_database(const char *path, const hs_study *s, hs_error *err) {
  hs_outfile o;
  int rc = hs_outfile_begin(&o, path, err);
  if (rc) return rc;
  close(o.fd); /* SQLite opens it by name; closing a second descriptor later would drop its
                  locks */
  o.fd = -1;
  hs_study_db d = {NULL, NULL, NULL, s, ""};
  snprintf(d.path, sizeof d.path, "%s", path);
  if (sqlite3_open_v2(o.tmp_path, &d.db, SQLITE_OPEN_READWRITE, NULL) != SQLITE_OK ||
      exec(&d, "PRAGMA journal_mode = OFF; BEGIN IMMEDIATE", err) || create_schema(&d, err) ||
      exec(&d, "COMMIT; PRAGMA journal_mode = WAL", err)) {
    rc = db_failure(d.db, path, "cannot create the database", err);
    sqlite3_close(d.db);
    hs_outfile_abort(&o);
    return rc;
  }
  sqlite3_close(d.db);
  return hs_outfile_commit(&o, err);
}

int hs_db_open(const char *path, const hs_study *s, int fresh, hs_study_db **out,
               hs_error *err) {
  *out = NULL;
  struct stat st;
  if (stat(path, &st) == 0 && !S_ISREG(st.st_mode))
    return hs_error_set(err, HS_EINVAL, "%s: not a regular file: a results database is one",
                        path);
  if (lstat(path, &st) != 0 && errno == ENOENT) {
    int rc = create_database(path, s, err);
    if (rc) return rc;
  }
  hs_study_db *d = calloc(1, sizeof *d);
  if (!d) return hs_error_set(err, HS_ENOMEM, "out of memory");
  d->s = s;
  snprintf(d->path, sizeof d->path, "%s", path);
  if (sqlite3_open_v2(path, &d->db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, NULL) != SQLITE_OK) {
    int rc = hs_error_set(err, HS_EIO, "%s: cannot open: %s", path,
                          d->db ? sqlite3_errmsg(d->db) : "out of memory");
    sqlite3_close(d->db);
    free(d);
    return rc;
  }
  sqlite3_busy_timeout(d->db, 10000);
  /* WAL: readers never block the sweep; NORMAL sync: a committed case survives the
   * process being killed (the WAL is in the OS's hands), at a fraction of FULL's cost */
  int rc = exec(d, "PRAGMA journal_mode = WAL; PRAGMA synchronous = NORMAL;", err);
  if (rc) {
    rc = storage_errno(d->db) ? db_failure(d->db, path, "cannot write", err)
         : rc == HS_EIO ? hs_error_set(err, HS_EINVAL, "%s: not an SQLite database (or not "
                                       "writable)", path) : rc;
    hs_db_close(&d);
    return rc;
  }
  int have = check_identity(d, err);
  if (have < 0 && !(fresh && err && strstr(err->msg, "not an hscara") == NULL)) {
    hs_db_close(&d);
    return have;
  }
  if (fresh && have != 0) {
    rc = exec(d, "BEGIN IMMEDIATE; DROP TABLE IF EXISTS cases; DROP TABLE IF EXISTS keys; "
                 "DROP TABLE IF EXISTS metrics; DROP TABLE IF EXISTS study; COMMIT;", err);
    if (rc) {
      hs_db_close(&d);
      return rc;
    }
    have = 0;
  }
  if (have == 0) {
    rc = exec(d, "BEGIN IMMEDIATE", err);
    if (!rc) rc = create_schema(d, err);
    if (!rc) rc = exec(d, "COMMIT", err);
    else exec(d, "ROLLBACK", NULL);
    if (rc) {
      hs_db_close(&d);
      return rc;
    }
  }
  if ((rc = prepare_statements(d, err))) {
    hs_db_close(&d);
    return rc;
  }
  *out = d;
  return HS_OK;
}

void hs_db_close(hs_study_db **d) {
  if (!d || !*d) return;
  sqlite3_finalize((*d)->ins);
  sqlite3_finalize((*d)->get);
  sqlite3_close((*d)->db);
  free(*d);
  *d = NULL;
}

long hs_db_done(hs_study_db *d, unsigned char *done, long n, hs_error *err) {
  sqlite3_stmt *st;
  if (sqlite3_prepare_v2(d->db, "SELECT id FROM cases", -1, &st, NULL) != SQLITE_OK)
    return db_error(d, err, "read cases");
  long count = 0;
  int rc;
  while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
    sqlite3_int64 id = sqlite3_column_int64(st, 0);
    if (id >= 0 && id < n && !done[id]) {
      done[id] = 1;
      ++count;
    }
  }
  sqlite3_finalize(st);
  if (rc != SQLITE_DONE) return db_error(d, err, "read cases");
  return count;
}


int hs_db_insert(hs_study_db *d, const hs_case_cmd *cmd, const hs_case_result *r,
                 double objective, int feasible, hs_error *err) {
  const hs_study *s = d->s;
  sqlite3_stmt *st = d->ins;
  sqlite3_reset(st);
  sqlite3_clear_bindings(st);
  sqlite3_bind_int64(st, 1, cmd->id);
  sqlite3_bind_text(st, 2, hs_case_status_name(r->status), -1, SQLITE_STATIC);
  if (r->message[0]) sqlite3_bind_text(st, 3, r->message, -1, SQLITE_TRANSIENT);
  bind_double(st, 4, r->wall_time);
  bind_double(st, 5, objective);
  if (feasible >= 0) sqlite3_bind_int(st, 6, feasible);
  int i = 7;
  for (int k = 0; k < s->nkeys; ++k, ++i) {
    const hs_study_key *key = &s->keys[k];
    if (!key->target.numeric && key->names)
      sqlite3_bind_text(st, i, key->names[(int)cmd->x[k]], -1, SQLITE_TRANSIENT);
    else
      bind_double(st, i, cmd->x[k]);
  }
  for (int m = 0; m < s->nmetrics; ++m, ++i)
    bind_double(st, i, r->status == HS_CASE_OK ? r->metrics[s->metrics[m]] : NAN);
  int rc = exec(d, "BEGIN IMMEDIATE", err);
  if (rc) return rc;
  if (sqlite3_step(st) != SQLITE_DONE) {
    rc = db_error(d, err, "store a case");
    exec(d, "ROLLBACK", NULL);
    return rc;
  }
  return exec(d, "COMMIT", err);
}

int hs_db_lookup(hs_study_db *d, long id, hs_case_result *r, double *x, hs_error *err) {
  const hs_study *s = d->s;
  sqlite3_stmt *st = d->get;
  sqlite3_reset(st);
  sqlite3_bind_int64(st, 1, id);
  int rc = sqlite3_step(st);
  if (rc == SQLITE_DONE) return 0;
  if (rc != SQLITE_ROW) return db_error(d, err, "read a case");
  memset(r, 0, sizeof *r);
  r->id = id;
  const char *status = (const char *)sqlite3_column_text(st, 0);
  r->status = status && strcmp(status, "ok") == 0 ? HS_CASE_OK
              : status && strcmp(status, "input") == 0 ? HS_CASE_INPUT
                                                      : HS_CASE_FAILED;
  const char *msg = (const char *)sqlite3_column_text(st, 1);
  snprintf(r->message, sizeof r->message, "%s", msg ? msg : "");
  r->wall_time = sqlite3_column_double(st, 2);
  for (int i = 0; i < HS_STUDY_MAX_METRICS; ++i) r->metrics[i] = NAN;
  int c = 3;
  for (int k = 0; k < s->nkeys; ++k, ++c) {
    const hs_study_key *key = &s->keys[k];
    if (!key->target.numeric && key->names) {
      const char *t = (const char *)sqlite3_column_text(st, c);
      x[k] = -1.0;
      for (int j = 0; t && j < key->nvalues; ++j)
        if (strcmp(key->names[j], t) == 0) x[k] = j;
    } else {
      x[k] = sqlite3_column_type(st, c) == SQLITE_NULL ? NAN : sqlite3_column_double(st, c);
    }
  }
  for (int m = 0; m < s->nmetrics; ++m, ++c)
    r->metrics[s->metrics[m]] =
        sqlite3_column_type(st, c) == SQLITE_NULL ? NAN : sqlite3_column_double(st, c);
  return 1;
}
