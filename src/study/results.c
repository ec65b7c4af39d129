/* Reading a results database, and the results table as text and CSV. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include "../io/sqlite_lazy.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/io.h"
#include "hscara/results.h"
#include "hscara/sweep.h"
#include "internal.h"
#include "../io/line_text.h"
#include "../io/yamltree.h"

static void copy_text(sqlite3_stmt *st, int c, char *buf, size_t n) {
  const unsigned char *t = sqlite3_column_text(st, c);
  snprintf(buf, n, "%s", t ? (const char *)t : "");
}

/* A text from the database on one line (hs_line_copy, in place): the table, the CSV,
 * the figures' CSVs and the page print names, units and messages as they are. */
static char *one_line(char *s) {
  if (s) hs_line_copy(s, s, strlen(s));
  return s;
}

/* The study's goals from its stored text (validated when the sweep read it): each
 * `goals:` entry METRIC: {min, max} of a stored metric. A text that does not parse has
 * none (an older database's study text always parses; the goals are only a reading). */
static void load_goals(hs_results *r) {
  for (int m = 0; m < HS_STUDY_MAX_METRICS; ++m) {
    r->has_goal[m] = 0;
    r->goal_lo[m] = -INFINITY;
    r->goal_hi[m] = INFINITY;
  }
  hs_yt_limits lim;
  hs_yt_limits_default(&lim, "a study file", "a study");
  hs_yt_tree t;
  hs_error err = {0};
  if (hs_yt_build(r->study_text, strlen(r->study_text), r->path, &lim, &t, &err)) return;
  const hs_yt_node *g = hs_yt_get(&t, hs_yt_root(&t), "goals", NULL);
  for (const hs_yt_node *k = hs_yt_type(&t, g) == HS_YT_MAP ? hs_yt_first(&t, g) : NULL; k;
       k = hs_yt_next(&t, g, hs_yt_value(&t, k))) {
    const char *name = hs_yt_scalar(&t, k, NULL);
    const int m = name ? hs_results_metric(r, name) : -1;
    const hs_yt_node *v = hs_yt_value(&t, k);
    if (m < 0 || hs_yt_type(&t, v) != HS_YT_MAP) continue;
    for (int b = 0; b < 2; ++b) {
      const char *x = hs_yt_scalar(&t, hs_yt_get(&t, v, b ? "max" : "min", NULL), NULL);
      char *end = NULL;
      const double d = x ? strtod(x, &end) : NAN;
      if (!x || end == x || isnan(d)) continue;
      r->has_goal[m] = 1;
      if (b) r->goal_hi[m] = d;
      else r->goal_lo[m] = d;
    }
  }
  hs_yt_free(&t);
}

long hs_results_within_goal(const hs_results *r, int m) {
  if (m < 0 || m >= r->nmetrics || !r->has_goal[m]) return -1;
  long n = 0;
  for (long i = 0; i < r->nrows; ++i) {
    const double y = r->m[i * r->nmetrics + m];
    if (r->status[i] != HS_CASE_OK || isnan(y) || y == -INFINITY) continue;
    n += y >= r->goal_lo[m] && y <= r->goal_hi[m];
  }
  return n;
}

static double col_double(sqlite3_stmt *st, int c) {
  return sqlite3_column_type(st, c) == SQLITE_NULL ? NAN : sqlite3_column_double(st, c);
}

void hs_results_free(hs_results *r) {
  if (!r) return;
  for (long i = 0; r->message && i < r->nrows; ++i) free(r->message[i]);
  for (int k = 0; k < HS_STUDY_MAX_KEYS; ++k) {
    for (int j = 0; r->levels[k] && j < r->nlevels[k]; ++j) free(r->levels[k][j]);
    free(r->levels[k]);
  }
  free(r->message);
  free(r->id);
  free(r->status);
  free(r->wall);
  free(r->objective);
  free(r->feasible);
  free(r->x);
  free(r->m);
  free(r->study_text);
  memset(r, 0, sizeof *r);
}

static int level_of(hs_results *r, int k, const char *text) {
  char *name = one_line(strdup(text));
  if (!name) return -1;
  for (int j = 0; j < r->nlevels[k]; ++j)
    if (strcmp(r->levels[k][j], name) == 0) {
      free(name);
      return j;
    }
  char **nl = realloc(r->levels[k], sizeof(char *) * (size_t)(r->nlevels[k] + 1));
  if (!nl) {
    free(name);
    return -1;
  }
  r->levels[k] = nl;
  nl[r->nlevels[k]] = name;
  return r->nlevels[k]++;
}


/* The next row of st: SQLITE_ROW, SQLITE_DONE, or an error named in err. */
static int step(sqlite3 *db, sqlite3_stmt *st, const char *path, const char *what, int *rc,
                hs_error *err) {
  int s = sqlite3_step(st);
  if (s != SQLITE_ROW && s != SQLITE_DONE)
    *rc = hs_error_set(err, HS_EINVAL, "%s: cannot read %s: %s", path, what, sqlite3_errmsg(db));
  return s;
}

/* Prepares "head, "name1", ... tail": the columns by name, each one the schema check
 * found in the table (quoted: a name is never an SQL string, with double-quoted strings
 * off as well). */
static int select_columns(sqlite3 *db, const char *head, const char *const *names, int n,
                          const char *tail, sqlite3_stmt **st, const char *path, hs_error *err) {
  char sql[32768], col[2 * HS_DB_NAME_MAX + 4];
  snprintf(sql, sizeof sql, "%s", head);
  for (int k = 0; k < n; ++k) {
    if (!hs_sql_quoted(names[k], col, sizeof col))
      return hs_error_set(err, HS_EINVAL, "%s: a column name too long", path);
    strncat(sql, ", ", sizeof sql - strlen(sql) - 1);
    strncat(sql, col, sizeof sql - strlen(sql) - 1);
  }
  strncat(sql, tail, sizeof sql - strlen(sql) - 1);
  if (sqlite3_prepare_v2(db, sql, -1, st, NULL) != SQLITE_OK)
    return hs_error_set(err, HS_EINVAL, "%s: %s", path, sqlite3_errmsg(db));
  return HS_OK;
}

int hs_results_load(const char *path, hs_results *r, hs_error *err) {
  memset(r, 0, sizeof *r);
  snprintf(r->path, sizeof r->path, "%s", path);
  sqlite3 *db = NULL;
  hs_db_schema sc;
  int rc = hs_db_open_read(path, &db, &sc, err);
  if (rc) {
    hs_results_free(r);
    return rc;
  }
  sqlite3_stmt *st = NULL;
  if (sqlite3_prepare_v2(db, sc.has_objective
                                 ? "SELECT name, kind, hscara_version, created_utc, study_text, "
                                   "ncases, objective FROM study WHERE id = 1"
                                 : "SELECT name, kind, hscara_version, created_utc, study_text, "
                                   "ncases, NULL FROM study WHERE id = 1",
                         -1, &st, NULL) != SQLITE_OK ||
      step(db, st, path, "the study", &rc, err) != SQLITE_ROW) {
    if (!rc) rc = hs_error_set(err, HS_EINVAL, "%s: the study table has no row", path);
    goto done;
  }
  copy_text(st, 0, r->name, sizeof r->name);
  copy_text(st, 1, r->kind, sizeof r->kind);
  copy_text(st, 2, r->version, sizeof r->version);
  copy_text(st, 3, r->created, sizeof r->created);
  r->study_text = strdup(sqlite3_column_text(st, 4) ? (const char *)sqlite3_column_text(st, 4) : "");
  r->ncases = sqlite3_column_type(st, 5) == SQLITE_NULL ? -1 : sqlite3_column_int64(st, 5);
  copy_text(st, 6, r->objective_text, sizeof r->objective_text);
  sqlite3_finalize(st);
  st = NULL;
  if (!r->study_text) {
    rc = hs_error_set(err, HS_ENOMEM, "%s: out of memory", path);
    goto done;
  }
  for (int pass = 0; pass < 2; ++pass) {
    const char *q = pass == 0 ? "SELECT name, unit, description, min, max, log_scale FROM keys "
                                "ORDER BY idx"
                              : "SELECT name, unit, description FROM metrics ORDER BY idx";
    if (sqlite3_prepare_v2(db, q, -1, &st, NULL) != SQLITE_OK) {
      rc = hs_error_set(err, HS_EINVAL, "%s: %s", path, sqlite3_errmsg(db));
      goto done;
    }
    /* at most the counts the schema check saw (bounded by HS_STUDY_MAX_*) */
    int *n = pass == 0 ? &r->nkeys : &r->nmetrics;
    const int max = pass == 0 ? sc.nkeys : sc.nmetrics;
    while (*n < max && step(db, st, path, pass ? "the metrics" : "the keys", &rc, err) == SQLITE_ROW) {
      hs_results_column *c = pass == 0 ? &r->key[*n] : &r->metric[*n];
      copy_text(st, 0, c->name, sizeof c->name);
      copy_text(st, 1, c->unit, sizeof c->unit);
      copy_text(st, 2, c->description, sizeof c->description);
      c->numeric = 1;
      c->min = c->max = NAN;
      if (pass == 0) {
        c->min = col_double(st, 3);
        c->max = col_double(st, 4);
        c->log_scale = sqlite3_column_int(st, 5);
      }
      ++*n;
    }
    sqlite3_finalize(st);
    st = NULL;
    if (rc) goto done;
  }
  long n = 0;
  if (sqlite3_prepare_v2(db, "SELECT count(*) FROM cases", -1, &st, NULL) != SQLITE_OK ||
      step(db, st, path, "the cases", &rc, err) != SQLITE_ROW) {
    if (!rc) rc = hs_error_set(err, HS_EINVAL, "%s: %s", path, sqlite3_errmsg(db));
    goto done;
  }
  n = sqlite3_column_int64(st, 0);
  sqlite3_finalize(st);
  st = NULL;
  const size_t nn = (size_t)(n > 0 ? n : 1);
  r->id = calloc(nn, sizeof *r->id);
  r->status = calloc(nn, sizeof *r->status);
  r->message = calloc(nn, sizeof *r->message);
  r->wall = calloc(nn, sizeof *r->wall);
  r->objective = calloc(nn, sizeof *r->objective);
  r->feasible = calloc(nn, sizeof *r->feasible);
  r->x = calloc(nn * (size_t)(r->nkeys ? r->nkeys : 1), sizeof *r->x);
  r->m = calloc(nn * (size_t)(r->nmetrics ? r->nmetrics : 1), sizeof *r->m);
  if (!r->id || !r->status || !r->message || !r->wall || !r->objective || !r->feasible || !r->x ||
      !r->m) {
    rc = hs_error_set(err, HS_ENOMEM, "%s: out of memory", path);
    goto done;
  }
  const char *names[HS_STUDY_MAX_KEYS + HS_STUDY_MAX_METRICS];
  for (int k = 0; k < r->nkeys + r->nmetrics; ++k)
    names[k] = k < r->nkeys ? r->key[k].name : r->metric[k - r->nkeys].name;
  if ((rc = select_columns(db, "SELECT id, status, message, wall_time_s, objective, feasible",
                           names, r->nkeys + r->nmetrics, " FROM cases ORDER BY id", &st, path,
                           err)))
    goto done;
  one_line(r->name);
  one_line(r->kind);
  one_line(r->version);
  one_line(r->created);
  one_line(r->objective_text);
  for (int k = 0; k < r->nkeys + r->nmetrics; ++k) {
    hs_results_column *c = k < r->nkeys ? &r->key[k] : &r->metric[k - r->nkeys];
    one_line(c->name);
    one_line(c->unit);
    one_line(c->description);
  }
  /* a name key holds names (TEXT) in every case that has a value: its x are the
   * indices into its levels, which the table, CSV and figures look up */
  int text[HS_STUDY_MAX_KEYS] = {0}, number[HS_STUDY_MAX_KEYS] = {0};
  while (r->nrows < n && step(db, st, path, "the cases", &rc, err) == SQLITE_ROW) {
    const long i = r->nrows;
    r->id[i] = sqlite3_column_int64(st, 0);
    const char *s = (const char *)sqlite3_column_text(st, 1);
    r->status[i] = s && strcmp(s, "ok") == 0 ? HS_CASE_OK
                   : s && strcmp(s, "input") == 0 ? HS_CASE_INPUT
                                                  : HS_CASE_FAILED;
    const char *msg = (const char *)sqlite3_column_text(st, 2);
    r->message[i] = msg && *msg ? one_line(strdup(msg)) : NULL;
    r->wall[i] = col_double(st, 3);
    r->objective[i] = col_double(st, 4);
    r->feasible[i] = sqlite3_column_type(st, 5) == SQLITE_NULL ? -1 : sqlite3_column_int(st, 5);
    for (int k = 0; k < r->nkeys; ++k) {
      const int c = 6 + k, type = sqlite3_column_type(st, c);
      if (type == SQLITE_TEXT) {
        r->key[k].numeric = 0;
        text[k] = 1;
        r->x[i * r->nkeys + k] = level_of(r, k, (const char *)sqlite3_column_text(st, c));
        if (r->x[i * r->nkeys + k] < 0) rc = hs_error_set(err, HS_ENOMEM, "%s: out of memory", path);
      } else {
        number[k] |= type != SQLITE_NULL;
        r->x[i * r->nkeys + k] = col_double(st, c);
      }
      if (text[k] && number[k] && !rc)
        rc = hs_error_set(err, HS_EINVAL, "%s: key '%s' holds names and numbers (case %ld): not "
                          "a results table hscara wrote", path, r->key[k].name, r->id[i]);
    }
    for (int m = 0; m < r->nmetrics; ++m) r->m[i * r->nmetrics + m] = col_double(st, 6 + r->nkeys + m);
    ++r->nrows;
    if (rc) goto done;
  }
  if (!rc && r->nrows < n)
    rc = hs_error_set(err, HS_EINVAL, "%s: %ld cases counted, %ld read", path, n, r->nrows);
  if (!rc) load_goals(r);
done:
  sqlite3_finalize(st);
  sqlite3_close(db);
  if (rc) hs_results_free(r);
  return rc;
}

int hs_results_case_params(const char *path, long id, hs_experiment_params *p, char *title,
                           size_t n, hs_error *err) {
  sqlite3 *db = NULL;
  hs_db_schema sc;
  int rc = hs_db_open_read(path, &db, &sc, err);
  if (rc) return rc;
  sqlite3_stmt *st = NULL;
  char name[HS_STUDY_NAME_LEN] = "", keys[HS_STUDY_MAX_KEYS][HS_DB_NAME_MAX];
  int nkeys = 0;
  /* the base scenario, as the sweep read it */
  if (sqlite3_prepare_v2(db, "SELECT scenario_text, name FROM study WHERE id = 1", -1, &st,
                         NULL) != SQLITE_OK ||
      step(db, st, path, "the study", &rc, err) != SQLITE_ROW) {
    if (!rc) rc = hs_error_set(err, HS_EINVAL, "%s: the study table has no row", path);
    goto done;
  }
  copy_text(st, 1, name, sizeof name);
  one_line(name);
  char where[1100];
  snprintf(where, sizeof where, "%s: the base scenario", path);
  hs_experiment_params_default(p);
  const char *text = (const char *)sqlite3_column_text(st, 0);
  if ((rc = hs_scenario_read_string(text ? text : "", where, p, err))) goto done;
  sqlite3_finalize(st);
  if (sqlite3_prepare_v2(db, "SELECT name FROM keys ORDER BY idx", -1, &st, NULL) != SQLITE_OK) {
    rc = hs_error_set(err, HS_EINVAL, "%s: %s", path, sqlite3_errmsg(db));
    goto done;
  }
  while (nkeys < sc.nkeys && step(db, st, path, "the keys", &rc, err) == SQLITE_ROW)
    copy_text(st, 0, keys[nkeys++], sizeof keys[0]);
  sqlite3_finalize(st);
  st = NULL;
  if (rc) goto done;
  /* the case's values, by the columns the schema check found */
  const char *names[HS_STUDY_MAX_KEYS];
  for (int k = 0; k < nkeys; ++k) names[k] = keys[k];
  if ((rc = select_columns(db, "SELECT status", names, nkeys, " FROM cases WHERE id = ?1", &st,
                           path, err)))
    goto done;
  sqlite3_bind_int64(st, 1, id);
  if (step(db, st, path, "the case", &rc, err) != SQLITE_ROW) {
    if (!rc) rc = hs_error_set(err, HS_EINVAL, "%s: no case %ld stored", path, id);
    goto done;
  }
  size_t used = title ? (size_t)snprintf(title, n, "study %s, case %ld:", name, id) : 0;
  for (int k = 0; k < nkeys; ++k) {
    const int c = 1 + k, type = sqlite3_column_type(st, c);
    snprintf(where, sizeof where, "%s: case %ld", path, id);
    hs_study_target t;
    if (type == SQLITE_NULL) {
      rc = hs_error_set(err, HS_EINVAL, "%s: key %s has no value", where, keys[k]);
    } else if ((rc = hs_study_target_find(keys[k], &t, err)) == HS_OK) {
      const char *value = type == SQLITE_TEXT ? (const char *)sqlite3_column_text(st, c) : NULL;
      rc = hs_study_target_apply(&t, keys[k], p, sqlite3_column_double(st, c), value, where, err);
    }
    if (rc) goto done;
    if (title && used < n) {
      char v[64];
      if (type == SQLITE_TEXT) copy_text(st, c, v, sizeof v);
      else v[hs_format_double(sqlite3_column_double(st, c), v)] = '\0';
      used += (size_t)snprintf(title + used, n - used, "%s %s = %s", k ? "," : "", keys[k],
                               one_line(v));
    }
  }
done:
  sqlite3_finalize(st);
  sqlite3_close(db);
  return rc;
}

int hs_results_key(const hs_results *r, const char *name) {
  for (int k = 0; k < r->nkeys; ++k)
    if (strcmp(r->key[k].name, name) == 0) return k;
  return -1;
}

int hs_results_metric(const hs_results *r, const char *name) {
  for (int k = 0; k < r->nmetrics; ++k)
    if (strcmp(r->metric[k].name, name) == 0) return k;
  return -1;
}

static void cell(char *buf, size_t n, double v) {
  if (isnan(v)) snprintf(buf, n, "-");
  else if (isinf(v)) snprintf(buf, n, v > 0 ? "inf" : "-inf");
  else snprintf(buf, n, "%.6g", v);
}

void hs_results_key_text(const hs_results *r, long i, int k, char *buf, size_t n) {
  double v = r->x[i * r->nkeys + k];
  if (!r->key[k].numeric && v >= 0 && v < r->nlevels[k]) snprintf(buf, n, "%s", r->levels[k][(int)v]);
  else cell(buf, n, v);
}

void hs_results_counts(const hs_results *r, long *ok, long *failed, long *input) {
  long n[3] = {0, 0, 0};
  for (long i = 0; i < r->nrows; ++i)
    ++n[r->status[i] == HS_CASE_OK ? 0 : r->status[i] == HS_CASE_INPUT ? 2 : 1];
  if (ok) *ok = n[0];
  if (failed) *failed = n[1];
  if (input) *input = n[2];
}

void hs_results_print(FILE *f, const hs_results *r) {
  long nok, nfail, ninput;
  hs_results_counts(r, &nok, &nfail, &ninput);
  fprintf(f, "study %s (%s), hscara %s, started %s: %ld cases stored", r->name, r->kind,
          r->version, r->created, r->nrows);
  if (r->ncases >= 0) fprintf(f, " of %ld", r->ncases);
  fprintf(f, " (%ld ok, %ld failed, %ld input errors)\n", nok, nfail, ninput);
  const int opt = strcmp(r->kind, "optimize") == 0;
  char head[512];
  fprintf(f, "%6s %-6s", "id", "status");
  for (int k = 0; k < r->nkeys; ++k) {
    snprintf(head, sizeof head, "%s [%s]", r->key[k].name, r->key[k].unit);
    fprintf(f, " %*s", (int)(strlen(head) > 12 ? strlen(head) : 12), head);
  }
  if (opt) fprintf(f, " %12s %8s", "objective", "feasible");
  for (int m = 0; m < r->nmetrics; ++m) {
    snprintf(head, sizeof head, "%s [%s]", r->metric[m].name, r->metric[m].unit);
    fprintf(f, " %*s", (int)(strlen(head) > 12 ? strlen(head) : 12), head);
  }
  fputc('\n', f);
  char buf[64];
  for (long i = 0; i < r->nrows; ++i) {
    fprintf(f, "%6ld %-6s", r->id[i], hs_case_status_name(r->status[i]));
    for (int k = 0; k < r->nkeys; ++k) {
      snprintf(head, sizeof head, "%s [%s]", r->key[k].name, r->key[k].unit);
      hs_results_key_text(r, i, k, buf, sizeof buf);
      fprintf(f, " %*s", (int)(strlen(head) > 12 ? strlen(head) : 12), buf);
    }
    if (opt) {
      cell(buf, sizeof buf, r->objective[i]);
      fprintf(f, " %12s %8s", buf, r->feasible[i] > 0 ? "yes" : r->feasible[i] == 0 ? "no" : "-");
    }
    for (int m = 0; m < r->nmetrics; ++m) {
      snprintf(head, sizeof head, "%s [%s]", r->metric[m].name, r->metric[m].unit);
      cell(buf, sizeof buf, r->m[i * r->nmetrics + m]);
      fprintf(f, " %*s", (int)(strlen(head) > 12 ? strlen(head) : 12), buf);
    }
    fputc('\n', f);
  }
  int any = 0;
  for (long i = 0; i < r->nrows; ++i)
    if (r->status[i] != HS_CASE_OK && r->message[i]) {
      if (!any++) fprintf(f, "messages:\n");
      fprintf(f, "  case %ld (%s): %s\n", r->id[i], hs_case_status_name(r->status[i]),
              r->message[i]);
    }
}

static void csv_value(FILE *f, double v) {
  if (isnan(v)) return;
  if (isinf(v)) fputs(v > 0 ? "inf" : "-inf", f);
  else fprintf(f, "%.17g", v);
}

int hs_results_write_csv(FILE *f, const hs_results *r) {
  /* every text from the database on one line (a study's name may hold a newline) */
  static const char *const head[] = {"version", "study", "kind", "started_utc"};
  const char *const value[] = {r->version, r->name, r->kind, r->created};
  fputs("# hscara-results 1\n", f);
  for (int k = 0; k < 4; ++k) {
    fprintf(f, "# %s: ", head[k]);
    hs_fput_line(f, value[k]);
    fputc('\n', f);
  }
  fprintf(f, "# units: id=- status=- message=- wall_time_s=s objective=- feasible=-");
  for (int k = 0; k < r->nkeys + r->nmetrics; ++k) {
    const hs_results_column *c = k < r->nkeys ? &r->key[k] : &r->metric[k - r->nkeys];
    fputc(' ', f);
    hs_fput_line(f, c->name);
    fputc('=', f);
    for (const char *u = c->unit; *u; ++u) {
      char ch;
      hs_line_copy(&ch, u, 1);
      fputc(ch == ' ' ? '_' : ch, f);
    }
  }
  fprintf(f, "\nid,status,message,wall_time_s,objective,feasible");
  for (int k = 0; k < r->nkeys + r->nmetrics; ++k) {
    fputc(',', f);
    hs_fput_csv_field(f, k < r->nkeys ? r->key[k].name : r->metric[k - r->nkeys].name);
  }
  fputc('\n', f);
  for (long i = 0; i < r->nrows; ++i) {
    fprintf(f, "%ld,%s,", r->id[i], hs_case_status_name(r->status[i]));
    hs_fput_csv_field(f, r->message[i]);
    fputc(',', f);
    csv_value(f, r->wall[i]);
    fputc(',', f);
    csv_value(f, r->objective[i]);
    fputc(',', f);
    if (r->feasible[i] >= 0) fprintf(f, "%d", r->feasible[i]);
    for (int k = 0; k < r->nkeys; ++k) {
      fputc(',', f);
      double v = r->x[i * r->nkeys + k];
      if (!r->key[k].numeric && v >= 0 && v < r->nlevels[k]) hs_fput_csv_field(f, r->levels[k][(int)v]);
      else csv_value(f, v);
    }
    for (int m = 0; m < r->nmetrics; ++m) {
      fputc(',', f);
      csv_value(f, r->m[i * r->nmetrics + m]);
    }
    fputc('\n', f);
  }
  return ferror(f) ? HS_EIO : HS_OK;
}
