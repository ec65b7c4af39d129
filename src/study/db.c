/* The results database (SQLite). Schema (docs/studies.md):
 *   study(id = 1, format, name, kind, study_text, scenario_text, hscara_version,
 *         created_utc, ncases)
 *   keys(idx, name, unit, description)         the varied keys, in study order
 *   metrics(idx, name, unit, description)      the kept metrics, in study order
 *   cases(id PRIMARY KEY, status, message, wall_time_s, objective, feasible,
 *         "<key>"..., "<metric>"...)            one row per finished case
 * WAL journal, one transaction per case: a reader (hscara results, sqlite3) sees every
 * finished case while a sweep runs, and a killed sweep loses at most the cases that were
 * running.
 * Identity: PRAGMA application_id HS_DB_APPLICATION_ID and user_version (the schema
 * version) are set when the database is created; a database of an earlier hscara (no
 * application_id) is recognised by its exact schema and stamped when a sweep opens it.
 * Anything else is refused, and never changed. One writer: the sweep holds a POSIX lock
 * on DB-lock while the database is open (take_lock), taken before a new database is made
 * whole under a temporary name and renamed into place (create_database). */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include "../io/sqlite_lazy.h"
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
  int lock_fd; /* the writer's lock on lock_path (-1: none) */
  char path[1024];
  char lock_path[1040];
};

static const char *kind_name(hs_study_kind k) {
  static const char *const n[] = {"grid", "monte_carlo", "morris", "optimize"};
  return n[k];
}

int hs_sql_quoted(const char *name, char *buf, size_t n) {
  size_t j = 0;
  if (n < 3) return 0;
  buf[j++] = '"';
  for (const char *c = name; *c; ++c) {
    if (j + (*c == '"' ? 2 : 1) + 2 > n) { /* the closing quote and the NUL must fit */
      buf[0] = '\0';
      return 0;
    }
    if (*c == '"') buf[j++] = '"';
    buf[j++] = *c;
  }
  buf[j++] = '"';
  buf[j] = '\0';
  return 1;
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

/* ---------------------------------------------------------------- identity */

/* SQLite's settings for a file that may come from anyone: a double-quoted name that is
 * not a column stays an error (not the string it spells), the schema cannot be changed
 * behind SQLite's back, and functions named in the schema (views, triggers) are not run. */
static void harden(sqlite3 *db) {
  sqlite3_db_config(db, SQLITE_DBCONFIG_DQS_DML, 0, NULL);
  sqlite3_db_config(db, SQLITE_DBCONFIG_DQS_DDL, 0, NULL);
  sqlite3_db_config(db, SQLITE_DBCONFIG_DEFENSIVE, 1, NULL);
  sqlite3_db_config(db, SQLITE_DBCONFIG_TRUSTED_SCHEMA, 0, NULL);
}

static int pragma_int(sqlite3 *db, const char *sql, int *v) {
  sqlite3_stmt *st = NULL;
  int rc = sqlite3_prepare_v2(db, sql, -1, &st, NULL);
  if (rc == SQLITE_OK) rc = sqlite3_step(st);
  if (rc == SQLITE_ROW) {
    *v = sqlite3_column_int(st, 0);
    rc = SQLITE_OK;
  }
  sqlite3_finalize(st);
  return rc;
}

/* The first column of st's rows as strings into names[*n] (malloc'd), up to max + 1 of
 * them; st is finalized. 0, or -1 if a step fails. */
static int collect_names(sqlite3_stmt *st, char **names, int max, int *n) {
  int rc = SQLITE_DONE;
  while (*n <= max && (rc = sqlite3_step(st)) == SQLITE_ROW) {
    const char *c = (const char *)sqlite3_column_text(st, 0);
    names[*n] = malloc(strlen(c ? c : "") + 1);
    if (!names[*n]) break;
    strcpy(names[(*n)++], c ? c : "");
  }
  sqlite3_finalize(st);
  return rc == SQLITE_DONE || rc == SQLITE_ROW ? 0 : -1;
}

/* The column names of a table in order (names[n] malloc'd, up to max + 1: more than max
 * is not hscara's), or -1 if db has no table of that name (a view is not one). */
static int table_columns(sqlite3 *db, const char *table, char **names, int max, int *n) {
  sqlite3_stmt *st = NULL;
  *n = 0;
  int have = 0;
  if (sqlite3_prepare_v2(db, "SELECT count(*) FROM sqlite_master WHERE type = 'table' AND "
                         "name = ?1 COLLATE NOCASE", -1, &st, NULL) == SQLITE_OK) {
    sqlite3_bind_text(st, 1, table, -1, SQLITE_STATIC);
    have = sqlite3_step(st) == SQLITE_ROW && sqlite3_column_int(st, 0) == 1;
  }
  sqlite3_finalize(st);
  if (!have) return -1;
  if (sqlite3_prepare_v2(db, "SELECT name FROM pragma_table_info(?1)", -1, &st, NULL) != SQLITE_OK)
    return -1;
  sqlite3_bind_text(st, 1, table, -1, SQLITE_STATIC);
  return collect_names(st, names, max, n);
}

/* The names of table's column `name` in order of idx (keys, metrics), up to max + 1. */
static int listed_names(sqlite3 *db, const char *table, char **names, int max, int *n) {
  char sql[96];
  sqlite3_stmt *st = NULL;
  snprintf(sql, sizeof sql, "SELECT name FROM %s ORDER BY idx", table);
  *n = 0;
  if (sqlite3_prepare_v2(db, sql, -1, &st, NULL) != SQLITE_OK) return -1;
  return collect_names(st, names, max, n);
}

static void free_names(char **names, int n) {
  for (int i = 0; i < n; ++i) free(names[i]);
}

enum { MAX_CASE_COLUMNS = 6 + HS_STUDY_MAX_KEYS + HS_STUDY_MAX_METRICS };

/* Whether table holds exactly the columns want[0..nwant) (whose origins: what[i], e.g.
 * "metric 2 in table metrics"); "" if so, else the first difference in why. */
static void compare_columns(const char *table, char *const *have, int nhave,
                            const char *const *want, const char *const *what, int nwant,
                            char *why, size_t n) {
  why[0] = '\0';
  for (int i = 0; i < nwant; ++i) {
    int found = 0;
    for (int j = 0; j < nhave && !found; ++j) found = strcmp(have[j], want[i]) == 0;
    if (!found) {
      snprintf(why, n, "table %s has no column \"%.128s\"%s%s%s", table, want[i],
               what[i] ? " (" : "", what[i] ? what[i] : "", what[i] ? ")" : "");
      return;
    }
  }
  for (int j = 0; j < nhave; ++j) {
    int known = 0;
    for (int i = 0; i < nwant && !known; ++i) known = strcmp(have[j], want[i]) == 0;
    if (!known) {
      snprintf(why, n, "table %s has a column \"%.128s\" that hscara's does not", table, have[j]);
      return;
    }
  }
  for (int i = 0; i < nwant && i < nhave; ++i)
    if (strcmp(have[i], want[i]) != 0) {
      snprintf(why, n, "table %s: column %d is \"%.128s\", hscara's is \"%.128s\"", table, i + 1,
               have[i], want[i]);
      return;
    }
  if (nhave != nwant) snprintf(why, n, "table %s has %d columns, hscara's %d", table, nhave, nwant);
}

int hs_db_schema_check(sqlite3 *db, const char *path, hs_db_schema *sc, hs_error *err) {
  memset(sc, 0, sizeof *sc);
  int aid = 0, ver = 0, nobj = 0;
  int rc = pragma_int(db, "PRAGMA application_id", &aid);
  if (rc == SQLITE_OK) rc = pragma_int(db, "PRAGMA user_version", &ver);
  if (rc == SQLITE_OK) rc = pragma_int(db, "SELECT count(*) FROM sqlite_master", &nobj);
  if (rc != SQLITE_OK)
    return hs_error_set(err, HS_EINVAL, "%s: %s: %s", path, (rc & 0xff) == SQLITE_NOTADB
                        ? "not an SQLite database" : "cannot read", sqlite3_errstr(rc));
  if (aid != 0 && aid != HS_DB_APPLICATION_ID)
    return hs_error_set(err, HS_EINVAL, "%s: not an hscara results database (an SQLite "
                        "database of another application, application_id 0x%08x): left "
                        "untouched", path, (unsigned)aid);
  sc->stamped = aid == HS_DB_APPLICATION_ID;
  if (sc->stamped && ver > HS_DB_SCHEMA_VERSION)
    return hs_error_set(err, HS_EINVAL, "%s: written by a newer hscara (schema version %d; this "
                        "one reads up to %d)", path, ver, HS_DB_SCHEMA_VERSION);
  if (nobj == 0) {
    sc->empty = 1;
    return HS_OK;
  }
  /* a damaged file (a torn copy, flipped bits) is refused before its tables are read:
   * SQLite may read such a b-tree differently from one connection to the next */
  sqlite3_stmt *qc = NULL;
  char check[160] = "";
  rc = sqlite3_prepare_v2(db, "PRAGMA quick_check(1)", -1, &qc, NULL);
  if (rc == SQLITE_OK && (rc = sqlite3_step(qc)) == SQLITE_ROW) {
    const char *t = (const char *)sqlite3_column_text(qc, 0);
    snprintf(check, sizeof check, "%s", t ? t : "");
    rc = SQLITE_OK;
  }
  if (rc != SQLITE_OK) snprintf(check, sizeof check, "%s", sqlite3_errmsg(db));
  sqlite3_finalize(qc);
  if (strcmp(check, "ok") != 0) {
    for (char *c = check; *c; ++c) *c = *c == '\n' ? ' ' : *c;
    return hs_error_set(err, HS_EINVAL, "%s: a damaged SQLite file (its own check says: %s)",
                        path, check);
  }
  static const char *const study_cols[] = {"id", "format", "name", "kind", "study_text",
                                           "scenario_text", "hscara_version", "created_utc",
                                           "ncases", "objective"};
  static const char *const keys_cols[] = {"idx", "name", "unit", "description", "min", "max",
                                          "log_scale"};
  static const char *const fixed[] = {"id", "status", "message", "wall_time_s", "objective",
                                      "feasible"};
  static const char *const none[MAX_CASE_COLUMNS];
  char *have[MAX_CASE_COLUMNS + 1], *keys[HS_STUDY_MAX_KEYS + 1],
      *metrics[HS_STUDY_MAX_METRICS + 1];
  int nhave = 0, nkeys = 0, nmetrics = 0;
  char why[512] = "";
  static const struct { const char *table; const char *const *cols; int n; } fixed_tables[] = {
      {"study", study_cols, 10}, {"keys", keys_cols, 7}, {"metrics", keys_cols, 4}};
  for (int t = 0; t < 3 && !why[0]; ++t) {
    if (table_columns(db, fixed_tables[t].table, have, MAX_CASE_COLUMNS, &nhave) < 0) {
      snprintf(why, sizeof why, "no table %s", fixed_tables[t].table);
      break;
    }
    /* study without objective: the schema of the first hscara with studies */
    const int n = t == 0 && nhave == 9 ? 9 : fixed_tables[t].n;
    if (t == 0) sc->has_objective = n == 10;
    compare_columns(fixed_tables[t].table, have, nhave, fixed_tables[t].cols, none, n, why,
                    sizeof why);
    free_names(have, nhave);
    nhave = 0;
  }
  if (!why[0]) {
    listed_names(db, "keys", keys, HS_STUDY_MAX_KEYS, &nkeys);
    listed_names(db, "metrics", metrics, HS_STUDY_MAX_METRICS, &nmetrics);
    if (nkeys > HS_STUDY_MAX_KEYS || nmetrics > HS_STUDY_MAX_METRICS)
      snprintf(why, sizeof why, "more than %d keys or %d metrics", HS_STUDY_MAX_KEYS,
               HS_STUDY_MAX_METRICS);
    for (int i = 0; i < nkeys + nmetrics && !why[0]; ++i) {
      const char *name = i < nkeys ? keys[i] : metrics[i - nkeys];
      if (!name[0] || strlen(name) >= HS_DB_NAME_MAX)
        snprintf(why, sizeof why, "a %s in table %s has a name of %zu bytes (1 to %d)",
                 i < nkeys ? "key" : "metric", i < nkeys ? "keys" : "metrics", strlen(name),
                 HS_DB_NAME_MAX - 1);
    }
  }
  if (!why[0] && table_columns(db, "cases", have, MAX_CASE_COLUMNS, &nhave) < 0)
    snprintf(why, sizeof why, "no table cases");
  if (!why[0]) {
    const char *want[MAX_CASE_COLUMNS], *what[MAX_CASE_COLUMNS];
    char origin[MAX_CASE_COLUMNS][48];
    int nw = 0;
    for (int i = 0; i < 6; ++i, ++nw) want[nw] = fixed[i], what[nw] = NULL;
    for (int i = 0; i < nkeys + nmetrics; ++i, ++nw) {
      want[nw] = i < nkeys ? keys[i] : metrics[i - nkeys];
      snprintf(origin[nw], sizeof origin[nw], "a %s listed in table %s",
               i < nkeys ? "key" : "metric", i < nkeys ? "keys" : "metrics");
      what[nw] = origin[nw];
    }
    compare_columns("cases", have, nhave, want, what, nw, why, sizeof why);
  }
  free_names(have, nhave);
  free_names(keys, nkeys);
  free_names(metrics, nmetrics);
  sc->nkeys = nkeys;
  sc->nmetrics = nmetrics;
  if (!why[0]) return HS_OK;
  sc->damaged = 1;
  return sc->stamped ? hs_error_set(err, HS_EINVAL, "%s: a damaged hscara results database: %s",
                                    path, why)
                     : hs_error_set(err, HS_EINVAL, "%s: not an hscara results database (%s): "
                                    "left untouched", path, why);
}

/* A results database that this process may only read: mode=ro, and where the directory
 * is not writable (a read-only mount, another user's directory) and SQLite cannot create
 * the WAL index beside the file, immutable=1 (no locks, no -shm: nothing can be writing
 * it then, as a writer would need that directory too). */
static int open_uri(const char *path, int immutable, sqlite3 **db) {
  char uri[3 * 1024 + 64] = "file:";
  size_t j = strlen(uri);
  for (const unsigned char *c = (const unsigned char *)path; *c && j + 4 < sizeof uri - 32; ++c) {
    if ((*c >= 'a' && *c <= 'z') || (*c >= 'A' && *c <= 'Z') || (*c >= '0' && *c <= '9') ||
        strchr("-._~/", *c))
      uri[j++] = (char)*c;
    else
      j += (size_t)snprintf(uri + j, 4, "%%%02X", *c);
  }
  snprintf(uri + j, sizeof uri - j, "?mode=ro%s", immutable ? "&immutable=1" : "");
  *db = NULL;
  int rc = sqlite3_open_v2(uri, db, SQLITE_OPEN_READONLY | SQLITE_OPEN_URI, NULL);
  if (rc == SQLITE_OK) {
    harden(*db);
    sqlite3_busy_timeout(*db, 10000);
    rc = sqlite3_exec(*db, "SELECT count(*) FROM sqlite_master", NULL, NULL, NULL);
  }
  if (rc != SQLITE_OK) {
    rc = *db ? sqlite3_extended_errcode(*db) : rc;
    sqlite3_close(*db);
    *db = NULL;
  }
  return rc;
}

static int dir_writable(const char *path) {
  char dir[1024];
  snprintf(dir, sizeof dir, "%s", path);
  char *slash = strrchr(dir, '/');
  if (!slash) snprintf(dir, sizeof dir, ".");
  else if (slash == dir) dir[1] = '\0';
  else *slash = '\0';
  return access(dir, W_OK) == 0;
}

int hs_db_open_read(const char *path, sqlite3 **out, hs_db_schema *sc, hs_error *err) {
  *out = NULL;
  struct stat st;
  if (strlen(path) >= 1024) return hs_error_set(err, HS_EINVAL, "%s: path too long", path);
  if (stat(path, &st) != 0)
    return hs_error_set(err, HS_EIO, "%s: cannot open: %s", path, strerror(errno));
  if (!S_ISREG(st.st_mode)) return hs_error_set(err, HS_EIO, "%s: not a regular file", path);
  sqlite3 *db = NULL;
  int rc = open_uri(path, 0, &db);
  const int code = rc & 0xff;
  if ((code == SQLITE_CANTOPEN || code == SQLITE_READONLY) && !dir_writable(path)) {
    char wal[1100];
    snprintf(wal, sizeof wal, "%s-wal", path);
    if (stat(wal, &st) == 0 && st.st_size > 0)
      return hs_error_set(err, HS_EIO, "%s: cannot read: its write-ahead log %s holds cases "
                          "not yet in the database file, and the directory is not writable; "
                          "copy both files to a writable directory", path, wal);
    rc = open_uri(path, 1, &db);
  }
  if (rc != SQLITE_OK)
    return hs_error_set(err, HS_EINVAL, "%s: %s: %s", path, (rc & 0xff) == SQLITE_NOTADB
                        ? "not an SQLite database" : "cannot read", sqlite3_errstr(rc));
  if ((rc = hs_db_schema_check(db, path, sc, err)) == HS_OK && sc->empty)
    rc = hs_error_set(err, HS_EINVAL, "%s: an empty SQLite database, not an hscara results "
                      "database", path);
  if (rc) {
    sqlite3_close(db);
    return rc;
  }
  *out = db;
  return HS_OK;
}

/* The writer's lock, or the message naming its holder: a POSIX write lock on DB-lock,
 * an empty file beside the database (beside its -wal and -shm). Not on the database
 * itself: SQLite releases every lock of the process on its file whenever it unlocks.
 * The kernel releases the lock when the process ends, however it ends (kill -9 too), so
 * a lock is never stale; forked workers do not inherit it. The file is removed when the
 * database is closed; a lock taken on a file that was removed meanwhile (the path no
 * longer leads to it) is taken again on the new one. */
static int take_lock(hs_study_db *d, hs_error *err) {
  if (snprintf(d->lock_path, sizeof d->lock_path, "%s-lock", d->path) >= (int)sizeof d->lock_path)
    return hs_error_set(err, HS_EINVAL, "%s: path too long", d->path);
  for (int attempt = 0; attempt < 8; ++attempt) {
    d->lock_fd = open(d->lock_path, O_RDWR | O_CREAT | O_CLOEXEC | O_NOFOLLOW | O_NONBLOCK, 0644);
    struct stat st, now;
    if (d->lock_fd < 0 || fstat(d->lock_fd, &st) != 0 || !S_ISREG(st.st_mode)) {
      int rc = hs_error_set(err, HS_EIO, "%s: cannot create the sweep's lock file: %s",
                            d->lock_path, d->lock_fd < 0 ? strerror(errno) : "not a regular file");
      if (d->lock_fd >= 0) close(d->lock_fd);
      d->lock_fd = -1;
      return rc;
    }
    struct flock fl;
    memset(&fl, 0, sizeof fl);
    fl.l_type = F_WRLCK;
    fl.l_whence = SEEK_SET;
    if (fcntl(d->lock_fd, F_SETLK, &fl) != 0) {
      const int e = errno;
      long pid = 0;
      if (fcntl(d->lock_fd, F_GETLK, &fl) == 0 && fl.l_type != F_UNLCK) pid = (long)fl.l_pid;
      close(d->lock_fd);
      d->lock_fd = -1;
      if (e != EACCES && e != EAGAIN)
        return hs_error_set(err, HS_EIO, "%s: cannot lock it for writing: %s", d->lock_path,
                            strerror(e));
      return hs_error_set(err, HS_EINVAL, "%s: another hscara sweep (pid %ld) is writing this "
                          "database; wait for it to end, or stop it (a sweep that ends, even "
                          "by kill -9, leaves no lock behind)", d->path, pid);
    }
    if (stat(d->lock_path, &now) == 0 && now.st_dev == st.st_dev && now.st_ino == st.st_ino)
      return HS_OK;
    close(d->lock_fd); /* removed by the sweep that held it: again, on the new file */
    d->lock_fd = -1;
  }
  return hs_error_set(err, HS_EIO, "%s: cannot lock it for writing (it keeps being replaced)",
                      d->lock_path);
}

/* Removes the lock file (if it is still the empty file locked: never a file someone put
 * there) and releases the lock. */
static void drop_lock(hs_study_db *d) {
  if (d->lock_fd < 0) return;
  struct stat st, now;
  if (fstat(d->lock_fd, &st) == 0 && st.st_size == 0 && stat(d->lock_path, &now) == 0 &&
      now.st_dev == st.st_dev && now.st_ino == st.st_ino)
    unlink(d->lock_path);
  close(d->lock_fd);
  d->lock_fd = -1;
}

static int stamp(hs_study_db *d, hs_error *err) {
  char sql[96];
  snprintf(sql, sizeof sql, "PRAGMA application_id = %d; PRAGMA user_version = %d;",
           HS_DB_APPLICATION_ID, HS_DB_SCHEMA_VERSION);
  return exec(d, sql, err);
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
  char *have[HS_STUDY_MAX_METRICS + 1];
  int n = 0, rc = 1;
  if (listed_names(d->db, "metrics", have, HS_STUDY_MAX_METRICS, &n) < 0) {
    free_names(have, n);
    return db_error(d, err, "read metrics");
  }
  for (int i = 0; rc == 1 && i < n; ++i) {
    const char *want = i < s->nmetrics ? hs_study_metric_name(s->metrics[i]) : NULL;
    if (!want || strcmp(have[i], want) != 0)
      rc = hs_error_set(err, HS_EINVAL, "%s was started with other metrics (its metric %d is "
                        "'%s', this study's '%s'; `metrics: all` grows when hscara gains "
                        "metrics): use --new to start afresh, or another -o", d->path, i + 1,
                        have[i], want ? want : "(none)");
  }
  free_names(have, n);
  if (rc == 1 && n != s->nmetrics)
    rc = hs_error_set(err, HS_EINVAL, "%s was started with %d metrics, this study keeps %d "
                      "(`metrics: all` grows when hscara gains metrics): use --new to start "
                      "afresh, or another -o", d->path, n, s->nmetrics);
  return rc;
}

/* 1: the database (an hscara one: hs_db_schema_check) holds this study; < 0: error. */
static int check_identity(hs_study_db *d, hs_error *err) {
  sqlite3_stmt *st;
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
  hs_study_db d = {.s = s, .lock_fd = -1};
  snprintf(d.path, sizeof d.path, "%s", path);
  if (sqlite3_open_v2(o.tmp_path, &d.db, SQLITE_OPEN_READWRITE, NULL) != SQLITE_OK ||
      exec(&d, "PRAGMA journal_mode = OFF; BEGIN IMMEDIATE", err) || create_schema(&d, err) ||
      stamp(&d, err) || exec(&d, "COMMIT; PRAGMA journal_mode = WAL", err)) {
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
  hs_study_db *d = calloc(1, sizeof *d);
  if (!d) return hs_error_set(err, HS_ENOMEM, "out of memory");
  d->s = s;
  d->lock_fd = -1;
  snprintf(d->path, sizeof d->path, "%s", path);
  /* the writer's lock first: a second sweep neither creates nor changes anything */
  int rc = take_lock(d, err);
  if (!rc && lstat(path, &st) != 0 && errno == ENOENT) {
    rc = create_database(path, s, err);
    fresh = 0; /* made just now, for this study */
  }
  if (rc) {
    hs_db_close(&d);
    return rc;
  }
  if (sqlite3_open_v2(path, &d->db, SQLITE_OPEN_READWRITE, NULL) != SQLITE_OK) {
    rc = hs_error_set(err, HS_EIO, "%s: cannot open: %s", path,
                      d->db ? sqlite3_errmsg(d->db) : "out of memory");
    hs_db_close(&d);
    return rc;
  }
  harden(d->db);
  sqlite3_busy_timeout(d->db, 10000);
  if (sqlite3_db_readonly(d->db, "main") == 1)
    rc = hs_error_set(err, HS_EIO, "%s: not writable (a read-only file or file system)", path);
  /* what the file is, before anything changes it */
  hs_db_schema sc = {0};
  if (!rc) rc = hs_db_schema_check(d->db, path, &sc, err);
  if (rc && !(fresh && sc.stamped && sc.damaged)) { /* --new may rebuild a damaged one */
    hs_db_close(&d);
    return rc;
  }
  /* WAL: readers never block the sweep; NORMAL sync: a committed case survives the
   * process being killed (the WAL is in the OS's hands), at a fraction of FULL's cost */
  rc = exec(d, "PRAGMA journal_mode = WAL; PRAGMA synchronous = NORMAL;", err);
  if (rc && storage_errno(d->db)) rc = db_failure(d->db, path, "cannot write", err);
  int have = !sc.empty;
  if (!rc && have && !fresh) {
    const int same = check_identity(d, err);
    if (same < 0) rc = same;
  }
  if (!have) fresh = 1;
  if (!rc) rc = exec(d, "BEGIN IMMEDIATE", err);
  if (!rc && fresh) {
    /* only hscara's own tables go: the schema check found them to be hscara's */
    rc = exec(d, "DROP TABLE IF EXISTS cases; DROP TABLE IF EXISTS keys; DROP TABLE IF EXISTS "
                 "metrics; DROP TABLE IF EXISTS study; DROP TABLE IF EXISTS estimates; DROP "
                 "TABLE IF EXISTS estimate_correlation;", err);
    if (!rc) rc = create_schema(d, err);
  }
  /* a database of an earlier hscara is stamped once recognised (not the first schema's,
   * without study.objective: it is read, but only --new makes it current) */
  if (!rc && (fresh || (!sc.stamped && sc.has_objective))) rc = stamp(d, err);
  if (!rc) rc = exec(d, "COMMIT", err);
  else exec(d, "ROLLBACK", NULL);
  if (!rc) rc = prepare_statements(d, err);
  if (rc) {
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
  drop_lock(*d);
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
