/* Study files: parsing, validation and the case set. The format is in docs/studies.md;
 * every error names file:line:col and the key.
 *
 * The YAML is read into the bounded tree of src/io/yamltree.c, the reader of scenario
 * files (libyaml's event parser; limits on size, nodes after alias expansion, depth and
 * anchors; one document; no NUL; devices refused), then walked here. */
#define _POSIX_C_SOURCE 200809L
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../io/scenario_node.h"
#include "../io/yamltree.h"
#include "hscara/io.h"
#include "hscara/handles.h"
#include "hscara/study.h"
#include "internal.h"

/* The public readers' bounds on the work a study asks for while it is read: values of a
 * linspace / logspace, and cases (each is applied to the scenario to check it). */
#define MAX_RANGE_VALUES 1000000L
#define MAX_CASES 10000000L

typedef struct sreader {
  const char *name; /* file name for messages */
  const char *dir;  /* for relative paths; NULL: working directory */
  const hs_yt_tree *t;
  hs_study *s;
  hs_error *err;
  long max_range; /* at most this many values of a linspace / logspace */
  long max_cases; /* at most this many cases */
} sreader;

/* ------------------------------------------------ the tree */

static int type_of(const sreader *r, const hs_yt_node *n) { return hs_yt_type(r->t, n); }
static bool is_map(const sreader *r, const hs_yt_node *n) { return type_of(r, n) == HS_YT_MAP; }
static bool is_seq(const sreader *r, const hs_yt_node *n) { return type_of(r, n) == HS_YT_SEQ; }

/* The text of a scalar (aliases resolved), NULL for a collection or no node. */
static const char *scalar(const sreader *r, const hs_yt_node *n, size_t *len) {
  return hs_yt_scalar(r->t, n, len);
}

/* An absent value: no node, or `key:` with nothing after it (an empty plain scalar). */
static bool is_null(const sreader *r, const hs_yt_node *n) {
  size_t len;
  const char *s = scalar(r, n, &len);
  return !n || (s && len == 0 && hs_yt_resolve(r->t, n)->plain);
}

/* The value of key k in map (NULL if absent, or if map is not a mapping); *key (may be
 * NULL) receives the key's node. */
static const hs_yt_node *get(const sreader *r, const hs_yt_node *map, const char *k,
                             const hs_yt_node **key) {
  return hs_yt_get(r->t, map, k, key);
}

/* The node of key k in map, for positions (NULL if absent). */
static const hs_yt_node *key_node(const sreader *r, const hs_yt_node *map, const char *k) {
  const hs_yt_node *key;
  get(r, map, k, &key);
  return key;
}

/* Entries of a mapping: for (k = first_key(r, map); k; k = next_key(r, map, k)), the
 * value being value_of(r, k). Items of a sequence: first_item, next_item. */
static const hs_yt_node *first_key(const sreader *r, const hs_yt_node *map) {
  return is_map(r, map) ? hs_yt_first(r->t, map) : NULL;
}
static const hs_yt_node *value_of(const sreader *r, const hs_yt_node *k) {
  return hs_yt_value(r->t, k);
}
static const hs_yt_node *next_key(const sreader *r, const hs_yt_node *map, const hs_yt_node *k) {
  return hs_yt_next(r->t, map, value_of(r, k));
}
static const hs_yt_node *first_item(const sreader *r, const hs_yt_node *seq) {
  return is_seq(r, seq) ? hs_yt_first(r->t, seq) : NULL;
}
static const hs_yt_node *next_item(const sreader *r, const hs_yt_node *seq,
                                   const hs_yt_node *item) {
  return hs_yt_next(r->t, seq, item);
}

static const char *node_word(const sreader *r, const hs_yt_node *n) {
  return is_map(r, n) ? "a mapping" : is_seq(r, n) ? "a sequence" : "a scalar";
}

/* ------------------------------------------------ positions and messages */

static void pos_of(const hs_yt_node *n, int *line, int *col) {
  *line = n ? n->line : 0;
  *col = n ? n->col : 0;
}

static void where_of(const sreader *r, const hs_yt_node *at, char *buf, size_t n) {
  hs_yt_where(r->name, at, buf, n);
}

/* Where to point for a problem with value n of key: the value where it is written, the
 * key where the value is absent. */
static const hs_yt_node *at_value(const sreader *r, const hs_yt_node *n, const hs_yt_node *key) {
  return is_null(r, n) && key ? key : n;
}

static int fail(const sreader *r, const hs_yt_node *at, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
static int fail(const sreader *r, const hs_yt_node *at, const char *fmt, ...) {
  char where[1200], msg[HS_ERRMSG_LEN];
  where_of(r, at, where, sizeof where);
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(msg, sizeof msg, fmt, ap);
  va_end(ap);
  return hs_error_set(r->err, HS_EINVAL, "%.200s: %.300s", where, msg);
}

static int edit_distance(const char *a, const char *b) {
  enum { M = 64 };
  size_t na = strlen(a), nb = strlen(b);
  if (na >= M) na = M - 1;
  if (nb >= M) nb = M - 1;
  int prev[M], cur[M];
  for (size_t j = 0; j <= nb; ++j) prev[j] = (int)j;
  for (size_t i = 1; i <= na; ++i) {
    cur[0] = (int)i;
    for (size_t j = 1; j <= nb; ++j) {
      int sub = prev[j - 1] + (a[i - 1] != b[j - 1]), del = prev[j] + 1, ins = cur[j - 1] + 1;
      cur[j] = sub < del ? (sub < ins ? sub : ins) : (del < ins ? del : ins);
    }
    memcpy(prev, cur, sizeof(int) * (nb + 1));
  }
  return prev[nb];
}

static const char *nearest_word(const char *w, const char *const *words) {
  const char *best = NULL;
  int bd = 1 << 20;
  for (const char *const *p = words; *p; ++p) {
    int d = edit_distance(w, *p);
    if (d < bd) bd = d, best = *p;
  }
  return best;
}

/* ------------------------------------------------ scalar values */

/* The text of value n of key (key may be n itself, or NULL) into buf[cap]. */
static int text_of(const sreader *r, const hs_yt_node *n, const hs_yt_node *key,
                   const char *what, char *buf, size_t cap) {
  size_t len;
  const char *s = scalar(r, n, &len);
  if (n && !s) return fail(r, n, "%s: expected a single value, got %s", what, node_word(r, n));
  if (!s || len == 0) return fail(r, at_value(r, n, key), "%s: expected a value", what);
  if (len >= cap) return fail(r, n, "%s: value too long (at most %zu characters)", what, cap - 1);
  memcpy(buf, s, len + 1);
  return HS_OK;
}

static int number_of(const sreader *r, const hs_yt_node *n, const hs_yt_node *key,
                     const char *what, double *v) {
  char buf[64];
  int rc = text_of(r, n, key, what, buf, sizeof buf);
  if (rc) return rc;
  char *end;
  errno = 0;
  *v = strtod(buf, &end);
  if (end == buf || *end || errno == ERANGE || !isfinite(*v))
    return fail(r, n, "%s = '%s': not a number", what, buf);
  return HS_OK;
}

static int long_of(const sreader *r, const hs_yt_node *n, const hs_yt_node *key,
                   const char *what, long lo, long hi, long *v) {
  double d;
  int rc = number_of(r, n, key, what, &d);
  if (rc) return rc;
  if (d != floor(d) || d < (double)lo || d > (double)hi)
    return fail(r, n, "%s = %g: expected an integer in [%ld, %ld]", what, d, lo, hi);
  *v = (long)d;
  return HS_OK;
}

/* Every key of map must be one of allowed. */
static int check_keys(const sreader *r, const hs_yt_node *map, const char *ctx,
                      const char *const *allowed) {
  for (const hs_yt_node *key = first_key(r, map); key; key = next_key(r, map, key)) {
    size_t len;
    const char *k = scalar(r, key, &len);
    if (!k || len == 0 || len >= 128) return fail(r, key, "%s: keys must be plain names", ctx);
    bool ok = false;
    for (const char *const *a = allowed; *a && !ok; ++a) ok = strcmp(*a, k) == 0;
    if (!ok)
      return fail(r, key, "unknown key '%s'%s%s (did you mean '%s'?)", k, *ctx ? " in " : "",
                  ctx, nearest_word(k, allowed));
  }
  return HS_OK;
}

static int need_mapping(const sreader *r, const hs_yt_node *n, const hs_yt_node *key,
                        const char *what) {
  if (is_map(r, n)) return HS_OK;
  if (!n || is_null(r, n)) return fail(r, key, "%s: expected a mapping", what);
  return fail(r, n, "%s: expected a mapping, got %s", what, node_word(r, n));
}

/* ------------------------------------------------ the scenario and its overrides */

static bool looks_like_path(const char *s) {
  size_t n = strlen(s);
  return strchr(s, '/') || (n > 5 && strcmp(s + n - 5, ".yaml") == 0) ||
         (n > 4 && strcmp(s + n - 4, ".yml") == 0);
}

/* The overrides of a `set:` mapping (registry keys, pairs, lists of points, derived keys)
 * applied to *p in order, as in a scenario file. */
static int apply_set(const sreader *r, const hs_yt_node *set, const hs_yt_node *set_key,
                     const char *ctx, hs_experiment_params *p) {
  int rc = need_mapping(r, set, set_key, ctx);
  if (rc) return rc;
  for (const hs_yt_node *k = first_key(r, set); k; k = next_key(r, set, k)) {
    char name[160];
    if ((rc = text_of(r, k, k, ctx, name, sizeof name))) return rc;
    const hs_param_info *info = hs_param_find(name);
    if (!info) {
      /* a derived key (both actuators, both valves), as a varied key would set it */
      const hs_yt_node *v = value_of(r, k);
      size_t len;
      const char *text = scalar(r, v, &len);
      if (text) {
        char where[1200];
        where_of(r, v, where, sizeof where);
        rc = hs_derived_key_set(p, name, text, where, r->err);
        if (rc != 1) {
          if (rc) return rc;
          continue;
        }
      }
      const char *near = hs_param_nearest(name);
      return fail(r, k, "%s: unknown key '%s'%s%s%s", ctx, name, near ? " (did you mean '" : "",
                  near ? near : "", near ? "'?)" : "");
    }
    /* a scalar, a pair or a list of points, read node by node as in a scenario file */
    rc = hs_scenario_apply_node(r->t, r->name, info, k, value_of(r, k), p, r->err);
    if (rc) return rc;
  }
  return HS_OK;
}

static int read_scenario(const sreader *r, const hs_yt_node *root) {
  hs_study *s = r->s;
  const hs_yt_node *key, *n = get(r, root, "scenario", &key);
  char arg[1024] = "";
  if (n) {
    int rc = text_of(r, n, key, "scenario", arg, sizeof arg);
    if (rc) return rc;
  }
  snprintf(s->scenario, sizeof s->scenario, "%s", arg);
  char path[2048];
  if (*arg && looks_like_path(arg) && arg[0] != '/' && r->dir && *r->dir)
    snprintf(path, sizeof path, "%s/%s", r->dir, arg);
  else
    snprintf(path, sizeof path, "%s", arg);
  hs_error e = {0};
  if (hs_scenario_resolve(*path ? path : NULL, &s->base, s->scenario_name,
                          sizeof s->scenario_name, &e))
    return fail(r, n, "scenario: %s", e.msg);
  const hs_yt_node *set_key, *set = get(r, root, "set", &set_key);
  if (!set) return HS_OK;
  return apply_set(r, set, set_key, "set", &s->base);
}

/* ------------------------------------------------ metrics */

static int add_metric(hs_study *s, int m) {
  for (int i = 0; i < s->nmetrics; ++i)
    if (s->metrics[i] == m) return i;
  if (s->nmetrics >= HS_STUDY_MAX_METRICS) return -1;
  s->metrics[s->nmetrics] = m;
  return s->nmetrics++;
}

/* The metric named by n (a value of key, or a key itself: key == n). */
static int metric_by_name(const sreader *r, const hs_yt_node *n, const hs_yt_node *key,
                          const char *what, int *m) {
  char name[96];
  int rc = text_of(r, n, key, what, name, sizeof name);
  if (rc) return rc;
  *m = hs_study_metric_index(name);
  if (*m >= 0) return HS_OK;
  const char *names[HS_STUDY_MAX_METRICS + 1];
  int nm = hs_study_metric_count();
  if (nm > HS_STUDY_MAX_METRICS) nm = HS_STUDY_MAX_METRICS;
  for (int i = 0; i < nm; ++i) names[i] = hs_study_metric_name(i);
  names[nm] = NULL;
  return fail(r, n, "%s: unknown metric '%s' (did you mean '%s'? hscara sweep --metrics lists "
              "them)", what, name, nearest_word(name, names));
}

static int read_metrics(const sreader *r, const hs_yt_node *root) {
  hs_study *s = r->s;
  const hs_yt_node *key, *n = get(r, root, "metrics", &key);
  const char *all = scalar(r, n, NULL);
  if (!n || (all && strcmp(all, "all") == 0)) {
    /* every metric, the measured-record ones only when there is a record */
    for (int i = 0; i < hs_study_metric_count(); ++i)
      if (strncmp(hs_study_metric_name(i), "measured_", 9) != 0) add_metric(s, i);
    return HS_OK;
  }
  if (!is_seq(r, n))
    return fail(r, at_value(r, n, key), "metrics: expected a list of metric names or 'all'");
  for (const hs_yt_node *item = first_item(r, n); item; item = next_item(r, n, item)) {
    int m, rc = metric_by_name(r, item, item, "metrics", &m);
    if (rc) return rc;
    if (add_metric(s, m) < 0) return fail(r, item, "metrics: too many");
  }
  return HS_OK;
}

/* ------------------------------------------------ varied keys */

static int new_key(const sreader *r, const hs_yt_node *kn, hs_study_key **out) {
  hs_study *s = r->s;
  if (s->nkeys >= HS_STUDY_MAX_KEYS) return fail(r, kn, "at most %d varied keys", HS_STUDY_MAX_KEYS);
  hs_study_key *k = &s->keys[s->nkeys];
  memset(k, 0, sizeof *k);
  size_t len;
  const char *name = scalar(r, kn, &len);
  if (!name || len == 0)
    return fail(r, kn, "a varied key must be a key's name, not %s",
                name ? "an empty string" : node_word(r, kn));
  int rc = text_of(r, kn, kn, "key", k->name, sizeof k->name);
  if (rc) return rc;
  pos_of(kn, &k->line, &k->col);
  hs_error e = {0};
  if (hs_study_target_find(k->name, &k->target, &e)) return fail(r, kn, "%s", e.msg);
  for (int i = 0; i < s->nkeys; ++i)
    if (strcmp(s->keys[i].name, k->name) == 0) return fail(r, kn, "'%s' is varied twice", k->name);
  ++s->nkeys;
  *out = k;
  return HS_OK;
}

/* Values applied to the base scenario while reading (hs_study_value_checks). */
static long g_value_checks;

/* Checks that v (or text) is a valid value of key k on the base scenario. */
static int check_value(const sreader *r, const hs_study_key *k, const hs_yt_node *at, double v,
                       const char *text) {
  ++g_value_checks;
  hs_experiment_params p = r->s->base;
  char where[1200];
  where_of(r, at, where, sizeof where);
  return hs_study_target_apply(&k->target, k->name, &p, v, text, where, r->err);
}

static int push_value(hs_study_key *k, double v, const char *name) {
  /* capacity: the power of two at or above nvalues, doubled when it is reached (grown
   * one by one under a realloc that moves, as AddressSanitizer's does, a linspace of
   * 65,536 values copied 17 GB) */
  const int n = k->nvalues;
  const size_t cap = n ? 2 * (size_t)n : 1;
  if ((n & (n - 1)) == 0) {
    double *nv = realloc(k->values, sizeof(double) * cap);
    if (!nv) return HS_ENOMEM;
    k->values = nv;
  }
  if (name && (n & (n - 1)) == 0) {
    char **nn = realloc(k->names, sizeof(char *) * cap);
    if (!nn) return HS_ENOMEM;
    k->names = nn;
  }
  if (name) {
    k->names[k->nvalues] = strdup(name);
    if (!k->names[k->nvalues]) return HS_ENOMEM;
  }
  k->values[k->nvalues++] = v;
  return HS_OK;
}

static int grid_scalar(const sreader *r, hs_study_key *k, const hs_yt_node *n) {
  if (k->target.numeric) {
    double v;
    int rc = number_of(r, n, n, k->name, &v);
    if (!rc) rc = check_value(r, k, n, v, NULL);
    if (!rc && push_value(k, v, NULL)) rc = hs_error_set(r->err, HS_ENOMEM, "out of memory");
    return rc;
  }
  char text[128];
  int rc = text_of(r, n, n, k->name, text, sizeof text);
  if (!rc) rc = check_value(r, k, n, 0.0, text);
  if (!rc && push_value(k, (double)k->nvalues, text))
    rc = hs_error_set(r->err, HS_ENOMEM, "out of memory");
  return rc;
}

/* {linspace: [start, stop, n]} or {logspace: [...]}: the values of k. */
static int grid_range(const sreader *r, hs_study_key *k, const hs_yt_node *kn,
                      const hs_yt_node *v) {
  static const char *const forms[] = {"linspace", "logspace", NULL};
  int rc = check_keys(r, v, k->name, forms);
  if (rc) return rc;
  const hs_yt_node *link, *logk;
  const hs_yt_node *lin = get(r, v, "linspace", &link), *lg = get(r, v, "logspace", &logk);
  const hs_yt_node *spec = lin ? lin : lg, *sk = lin ? link : logk;
  if (!spec || (lin && lg)) return fail(r, kn, "%s: give one of linspace or logspace", k->name);
  if (!k->target.numeric) return fail(r, sk, "%s: takes names, not a range", k->name);
  if (!is_seq(r, spec) || hs_yt_count(r->t, spec) != 3)
    return fail(r, sk, "%s: expected [start, stop, n]", k->name);
  const hs_yt_node *e0 = first_item(r, spec), *e1 = next_item(r, spec, e0),
                   *e2 = next_item(r, spec, e1);
  double a, b;
  long n;
  if ((rc = number_of(r, e0, sk, k->name, &a)) || (rc = number_of(r, e1, sk, k->name, &b)) ||
      (rc = long_of(r, e2, sk, "n", 1, r->max_range, &n)))
    return rc;
  if (lg && !(a > 0.0 && b > 0.0))
    return fail(r, sk, "%s: logspace needs start and stop > 0", k->name);
  const int first = k->nvalues;
  int ilo = first, ihi = first;
  for (long i = 0; i < n; ++i) {
    double t = n > 1 ? (double)i / (double)(n - 1) : 0.0;
    double x = lg ? exp(log(a) + t * (log(b) - log(a))) : a + t * (b - a);
    if (i == n - 1 && n > 1) x = b; /* the end point exactly */
    if (i == 0) x = a;
    if (push_value(k, x, NULL)) return hs_error_set(r->err, HS_ENOMEM, "out of memory");
    if (x < k->values[ilo]) ilo = k->nvalues - 1;
    if (x > k->values[ihi]) ihi = k->nvalues - 1;
  }
  /* the key's valid values are an interval (check_sampled_cases): the smallest and the
   * largest of the range stand for all; in order only to name the first bad one */
  hs_error scratch = {0};
  sreader quiet = *r;
  quiet.err = &scratch;
  if (!check_value(&quiet, k, sk, k->values[ilo], NULL) &&
      !check_value(&quiet, k, sk, k->values[ihi], NULL))
    return HS_OK;
  for (int i = first; i < k->nvalues; ++i)
    if ((rc = check_value(r, k, sk, k->values[i], NULL)) != HS_OK) return rc;
  return HS_OK;
}

static int grid_key(const sreader *r, const hs_yt_node *kn, const hs_yt_node *v) {
  hs_study_key *k;
  int rc = new_key(r, kn, &k);
  if (rc) return rc;
  if (is_seq(r, v)) {
    for (const hs_yt_node *item = first_item(r, v); item; item = next_item(r, v, item))
      if ((rc = grid_scalar(r, k, item)) != HS_OK) return rc;
  } else if (is_map(r, v)) {
    if ((rc = grid_range(r, k, kn, v)) != HS_OK) return rc;
  } else if (!is_null(r, v)) {
    if ((rc = grid_scalar(r, k, v)) != HS_OK) return rc;
  }
  if (k->nvalues == 0) return fail(r, kn, "%s: no values", k->name);
  return HS_OK;
}

static int read_grid(const sreader *r, const hs_yt_node *g, const hs_yt_node *gk) {
  static const char *const allowed[] = {"mode", "keys", NULL};
  int rc = need_mapping(r, g, gk, "grid");
  if (!rc) rc = check_keys(r, g, "grid", allowed);
  if (rc) return rc;
  const hs_yt_node *mk, *mode = get(r, g, "mode", &mk);
  if (mode) {
    char m[32];
    if ((rc = text_of(r, mode, mk, "grid.mode", m, sizeof m))) return rc;
    if (strcmp(m, "zip") == 0) r->s->zip = 1;
    else if (strcmp(m, "factorial") != 0)
      return fail(r, mode, "grid.mode = '%s': expected factorial or zip", m);
  }
  const hs_yt_node *kk, *keys = get(r, g, "keys", &kk);
  if ((rc = need_mapping(r, keys, kk ? kk : gk, "grid.keys"))) return rc;
  for (const hs_yt_node *kn = first_key(r, keys); kn; kn = next_key(r, keys, kn))
    if ((rc = grid_key(r, kn, value_of(r, kn))) != HS_OK) return rc;
  if (r->s->nkeys == 0) return fail(r, gk, "grid: no keys");
  if (r->s->zip)
    for (int i = 1; i < r->s->nkeys; ++i)
      if (r->s->keys[i].nvalues != r->s->keys[0].nvalues)
        return fail(r, key_node(r, keys, r->s->keys[i].name), "grid.mode zip: %s has %d values, "
                    "%s has %d", r->s->keys[i].name, r->s->keys[i].nvalues, r->s->keys[0].name,
                    r->s->keys[0].nvalues);
  return HS_OK;
}

/* Reads an optional number entry of a mapping. */
static int opt_number(const sreader *r, const hs_yt_node *map, const char *k, const char *what,
                      double *v, int *present) {
  const hs_yt_node *key, *n = get(r, map, k, &key);
  *present = n != NULL;
  if (!n) return HS_OK;
  char full[200];
  snprintf(full, sizeof full, "%s.%s", what, k);
  return number_of(r, n, key, full, v);
}

static int read_bounds(const sreader *r, hs_study_key *k, const hs_yt_node *kn,
                       const hs_yt_node *v, int with_start) {
  static const char *const allowed[] = {"min", "max", "start", "scale", NULL};
  static const char *const allowed_ns[] = {"min", "max", "scale", NULL};
  int rc = need_mapping(r, v, kn, k->name);
  if (!rc) rc = check_keys(r, v, k->name, with_start ? allowed : allowed_ns);
  if (rc) return rc;
  if (!k->target.numeric) return fail(r, kn, "%s: not a numeric key", k->name);
  int has_min, has_max, has_start;
  if ((rc = opt_number(r, v, "min", k->name, &k->min, &has_min)) ||
      (rc = opt_number(r, v, "max", k->name, &k->max, &has_max)) ||
      (rc = opt_number(r, v, "start", k->name, &k->start, &has_start)))
    return rc;
  if (!has_min || !has_max) return fail(r, kn, "%s: needs min and max", k->name);
  if (!(k->min < k->max)) return fail(r, kn, "%s: min %g must be below max %g", k->name, k->min, k->max);
  const hs_yt_node *sck, *sc = get(r, v, "scale", &sck);
  if (sc) {
    char w[16];
    if ((rc = text_of(r, sc, sck, "scale", w, sizeof w))) return rc;
    if (strcmp(w, "log") == 0) k->log_scale = 1;
    else if (strcmp(w, "linear") != 0) return fail(r, sc, "%s.scale = '%s': expected linear or log", k->name, w);
    if (k->log_scale && !(k->min > 0.0)) return fail(r, sc, "%s: log scale needs min > 0", k->name);
  }
  if (!has_start) k->start = k->log_scale ? sqrt(k->min * k->max) : 0.5 * (k->min + k->max);
  if (k->start < k->min || k->start > k->max)
    return fail(r, key_node(r, v, "start"), "%s.start = %g: outside [%g, %g]", k->name, k->start,
                k->min, k->max);
  if ((rc = check_value(r, k, key_node(r, v, "min"), k->min, NULL)) != HS_OK) return rc;
  if ((rc = check_value(r, k, key_node(r, v, "max"), k->max, NULL)) != HS_OK) return rc;
  return check_value(r, k, kn, k->start, NULL);
}

static int read_distribution(const sreader *r, hs_study_key *k, const hs_yt_node *kn,
                             const hs_yt_node *v) {
  static const char *const allowed[] = {"dist", "min", "max", "mean", "sd", "median", "sigma", NULL};
  int rc = need_mapping(r, v, kn, k->name);
  if (!rc) rc = check_keys(r, v, k->name, allowed);
  if (rc) return rc;
  if (!k->target.numeric) return fail(r, kn, "%s: not a numeric key", k->name);
  char d[32] = "uniform";
  const hs_yt_node *dk, *dn = get(r, v, "dist", &dk);
  if (dn && (rc = text_of(r, dn, dk, "dist", d, sizeof d))) return rc;
  int has_min, has_max, h1, h2;
  double mn = -INFINITY, mx = INFINITY;
  if ((rc = opt_number(r, v, "min", k->name, &mn, &has_min)) ||
      (rc = opt_number(r, v, "max", k->name, &mx, &has_max)))
    return rc;
  k->lo = has_min ? mn : -INFINITY;
  k->hi = has_max ? mx : INFINITY;
  if (strcmp(d, "uniform") == 0) {
    k->dist = HS_DIST_UNIFORM;
    if (!has_min || !has_max) return fail(r, kn, "%s: uniform needs min and max", k->name);
    k->a = mn;
    k->b = mx;
  } else if (strcmp(d, "normal") == 0 || strcmp(d, "lognormal") == 0) {
    const int logn = d[0] == 'l';
    k->dist = logn ? HS_DIST_LOGNORMAL : HS_DIST_NORMAL;
    const char *c1 = logn ? "median" : "mean", *c2 = logn ? "sigma" : "sd";
    if ((rc = opt_number(r, v, c1, k->name, &k->a, &h1)) ||
        (rc = opt_number(r, v, c2, k->name, &k->b, &h2)))
      return rc;
    if (!h1 || !h2) return fail(r, kn, "%s: %s needs %s and %s", k->name, d, c1, c2);
    if (!(k->b > 0.0)) return fail(r, key_node(r, v, c2), "%s.%s = %g: must be > 0", k->name, c2, k->b);
    if (logn && !(k->a > 0.0))
      return fail(r, key_node(r, v, c1), "%s.median = %g: must be > 0", k->name, k->a);
  } else {
    return fail(r, dn, "%s.dist = '%s': expected uniform, normal or lognormal", k->name, d);
  }
  if (has_min && has_max && !(mn < mx))
    return fail(r, kn, "%s: min %g must be below max %g", k->name, mn, mx);
  /* the support's bounds are values the key must accept */
  if (has_min && (rc = check_value(r, k, key_node(r, v, "min"), mn, NULL))) return rc;
  if (has_max && (rc = check_value(r, k, key_node(r, v, "max"), mx, NULL))) return rc;
  return HS_OK;
}

static int read_sampled(const sreader *r, const hs_yt_node *g, const hs_yt_node *gk,
                        const char *ctx) {
  hs_study *s = r->s;
  const int morris = s->kind == HS_STUDY_MORRIS;
  static const char *const mc_allowed[] = {"count", "seed", "sampling", "keys", NULL};
  static const char *const mo_allowed[] = {"trajectories", "levels", "seed", "keys", NULL};
  int rc = need_mapping(r, g, gk, ctx);
  if (!rc) rc = check_keys(r, g, ctx, morris ? mo_allowed : mc_allowed);
  if (rc) return rc;
  const char *cname = morris ? "trajectories" : "count";
  const hs_yt_node *ck, *cn = get(r, g, cname, &ck);
  if (!cn) return fail(r, gk, "%s: needs %s", ctx, cname);
  if ((rc = long_of(r, cn, ck, cname, 1, r->max_cases, &s->count))) return rc;
  long seed = 1;
  const hs_yt_node *sk, *sn = get(r, g, "seed", &sk);
  if (sn && (rc = long_of(r, sn, sk, "seed", 0, 4294967295L, &seed))) return rc;
  s->seed = (uint64_t)seed;
  if (morris) {
    long lev = 4;
    const hs_yt_node *lk, *ln = get(r, g, "levels", &lk);
    if (ln && (rc = long_of(r, ln, lk, "levels", 2, 64, &lev))) return rc;
    if (lev % 2) return fail(r, ln, "levels = %ld: must be even", lev);
    s->levels = (int)lev;
  } else {
    const hs_yt_node *smk, *sm = get(r, g, "sampling", &smk);
    if (sm) {
      char w[32];
      if ((rc = text_of(r, sm, smk, "sampling", w, sizeof w))) return rc;
      if (strcmp(w, "lhs") == 0) s->lhs = 1;
      else if (strcmp(w, "random") != 0) return fail(r, sm, "sampling = '%s': expected random or lhs", w);
    }
  }
  const hs_yt_node *kk, *keys = get(r, g, "keys", &kk);
  if ((rc = need_mapping(r, keys, kk ? kk : gk, "keys"))) return rc;
  for (const hs_yt_node *kn = first_key(r, keys); kn; kn = next_key(r, keys, kn)) {
    hs_study_key *k;
    if ((rc = new_key(r, kn, &k))) return rc;
    rc = morris ? read_bounds(r, k, kn, value_of(r, kn), 0)
                : read_distribution(r, k, kn, value_of(r, kn));
    if (rc) return rc;
  }
  if (s->nkeys == 0) return fail(r, gk, "%s: no keys", ctx);
  return HS_OK;
}

/* ------------------------------------------------ optimize */

static int read_algorithm(const sreader *r, const hs_yt_node *n, const hs_yt_node *key,
                          hs_opt_algorithm *a, int local) {
  static const char *const names[] = {"bobyqa", "cobyla", "neldermead", "crs2", "isres",
                                      "multistart", NULL};
  char w[32];
  int rc = text_of(r, n, key, local ? "local" : "algorithm", w, sizeof w);
  if (rc) return rc;
  for (int i = 0; names[i]; ++i)
    if (strcmp(w, names[i]) == 0) {
      *a = (hs_opt_algorithm)i;
      if (local && i > HS_OPT_NELDERMEAD)
        return fail(r, n, "local = '%s': expected bobyqa, cobyla or neldermead", w);
      return HS_OK;
    }
  return fail(r, n, "%s = '%s': expected one of bobyqa, cobyla, neldermead, crs2, isres, "
              "multistart (did you mean '%s'?)", local ? "local" : "algorithm", w,
              nearest_word(w, names));
}

static int read_objective(const sreader *r, const hs_yt_node *o, const hs_yt_node *ok) {
  hs_opt_spec *opt = &r->s->opt;
  static const char *const allowed[] = {"minimize", "maximize", NULL};
  int rc = need_mapping(r, o, ok, "objective");
  if (!rc) rc = check_keys(r, o, "objective", allowed);
  if (rc) return rc;
  const hs_yt_node *mnk, *mxk;
  const hs_yt_node *mn = get(r, o, "minimize", &mnk), *mx = get(r, o, "maximize", &mxk);
  if (!mn == !mx) return fail(r, ok, "objective: give one of minimize or maximize");
  opt->maximize = mx != NULL;
  const hs_yt_node *v = mn ? mn : mx, *vk = mn ? mnk : mxk;
  if (type_of(r, v) == HS_YT_SCALAR) {
    hs_opt_term *t = &opt->objective[opt->nobjective++];
    t->weight = 1.0;
    pos_of(at_value(r, v, vk), &t->line, &t->col);
    return metric_by_name(r, v, vk, "objective", &t->metric);
  }
  if ((rc = need_mapping(r, v, vk, "objective"))) return rc;
  for (const hs_yt_node *kn = first_key(r, v); kn; kn = next_key(r, v, kn)) {
    if (opt->nobjective >= 8) return fail(r, kn, "objective: at most 8 terms");
    hs_opt_term *t = &opt->objective[opt->nobjective++];
    pos_of(kn, &t->line, &t->col);
    if ((rc = metric_by_name(r, kn, kn, "objective", &t->metric)) ||
        (rc = number_of(r, value_of(r, kn), kn, "weight", &t->weight)))
      return rc;
  }
  if (opt->nobjective == 0) return fail(r, vk, "objective: no metric");
  return HS_OK;
}

/* A mapping METRIC: {min: A, max: B} (either or both) into terms (at most cap):
 * optimize's constraints and a study's goals. */
static int read_limits(const sreader *r, const hs_yt_node *c, const hs_yt_node *ck,
                       const char *what, const char *one, hs_opt_term *terms, int *n, int cap) {
  int rc = need_mapping(r, c, ck, what);
  if (rc) return rc;
  static const char *const allowed[] = {"min", "max", NULL};
  for (const hs_yt_node *kn = first_key(r, c); kn; kn = next_key(r, c, kn)) {
    const hs_yt_node *v = value_of(r, kn);
    if (*n >= cap) return fail(r, kn, "%s: at most %d", what, cap);
    hs_opt_term *t = &terms[(*n)++];
    pos_of(kn, &t->line, &t->col);
    if ((rc = metric_by_name(r, kn, kn, what, &t->metric))) return rc;
    if ((rc = need_mapping(r, v, kn, one)) || (rc = check_keys(r, v, one, allowed)))
      return rc;
    int has_lo, has_hi;
    t->lo = -INFINITY;
    t->hi = INFINITY;
    if ((rc = opt_number(r, v, "min", one, &t->lo, &has_lo)) ||
        (rc = opt_number(r, v, "max", one, &t->hi, &has_hi)))
      return rc;
    if (!has_lo && !has_hi) return fail(r, kn, "%s: needs min or max", one);
    if (!has_lo) t->lo = -INFINITY;
    if (!has_hi) t->hi = INFINITY;
    if (has_lo && has_hi && !(t->lo <= t->hi))
      return fail(r, kn, "%s: min %g > max %g", one, t->lo, t->hi);
  }
  return HS_OK;
}

static int read_constraints(const sreader *r, const hs_yt_node *c, const hs_yt_node *ck) {
  hs_opt_spec *opt = &r->s->opt;
  return read_limits(r, c, ck, "constraints", "constraint", opt->constraints,
                     &opt->nconstraints, 16);
}

/* "NAME" or "NAME [UNIT]" of a column map into name and unit ("" when none). */
static int split_unit(const char *text, char *name, size_t nn, char *unit, size_t nu) {
  const char *open = strrchr(text, '[');
  size_t len = strlen(text);
  while (len && isspace((unsigned char)text[len - 1])) --len;
  unit[0] = '\0';
  if (open && len && text[len - 1] == ']') {
    const char *u = open + 1, *ue = text + len - 1;
    while (u < ue && isspace((unsigned char)*u)) ++u;
    while (ue > u && isspace((unsigned char)ue[-1])) --ue;
    snprintf(unit, nu, "%.*s", (int)(ue - u), u);
    len = (size_t)(open - text);
    while (len && isspace((unsigned char)text[len - 1])) --len;
  } else if (open || strchr(text, ']')) {
    return -1;
  }
  while (len && isspace((unsigned char)*text)) ++text, --len;
  if (len == 0 || len >= nn) return -1;
  snprintf(name, nn, "%.*s", (int)len, text);
  return 0;
}

/* One measured record: file, columns (a list of record column names, or a map from
 * record column (and `time`) to the log's "NAME [UNIT]"), set (the scenario it was taken
 * under). */
static int read_one_measured(const sreader *r, const hs_yt_node *m, const hs_yt_node *mk,
                             hs_measured *out) {
  static const char *const allowed[] = {"file", "columns", "set", "sigma", NULL};
  int rc = need_mapping(r, m, mk, "measured");
  if (!rc) rc = check_keys(r, m, "measured", allowed);
  if (rc) return rc;
  char file[1024], path[2048];
  const hs_yt_node *fk, *fn = get(r, m, "file", &fk);
  if ((rc = text_of(r, fn, fk ? fk : mk, "measured.file", file, sizeof file))) return rc;
  if (file[0] != '/' && r->dir && *r->dir) snprintf(path, sizeof path, "%s/%s", r->dir, file);
  else snprintf(path, sizeof path, "%s", file);
  const hs_yt_node *colk, *cols = get(r, m, "columns", &colk);
  char names[HS_STUDY_MAX_COLUMNS][64], logs[HS_STUDY_MAX_COLUMNS][128], tname[128] = "t";
  hs_measured_map map;
  memset(&map, 0, sizeof map);
  map.time_name = tname;
  map.time_scale = 1.0;
  int n = 0;
  if (is_seq(r, cols)) {
    for (const hs_yt_node *item = first_item(r, cols); item; item = next_item(r, cols, item)) {
      if (n >= 5) return fail(r, item, "measured.columns: at most 5");
      if ((rc = text_of(r, item, item, "measured.columns", names[n], sizeof names[n]))) return rc;
      if (hs_record_column_index(names[n]) < 0)
        return fail(r, item, "measured.columns: '%s' is not a record column (hscara run --columns)",
                    names[n]);
      snprintf(logs[n], sizeof logs[n], "%s", names[n]);
      map.scale[n++] = 1.0;
    }
  } else if (is_map(r, cols)) {
    for (const hs_yt_node *kn = first_key(r, cols); kn; kn = next_key(r, cols, kn)) {
      char rec[64], text[256], unit[64], log[128];
      const hs_yt_node *v = value_of(r, kn);
      if ((rc = text_of(r, kn, kn, "measured.columns", rec, sizeof rec)) ||
          (rc = text_of(r, v, kn, "measured.columns", text, sizeof text)))
        return rc;
      const int is_time = strcmp(rec, "time") == 0 || strcmp(rec, "t") == 0;
      const int idx = is_time ? HS_REC_T : hs_record_column_index(rec);
      if (idx < 0)
        return fail(r, kn, "measured.columns: '%s' is not a record column (hscara run --columns) "
                    "nor time", rec);
      if (split_unit(text, log, sizeof log, unit, sizeof unit))
        return fail(r, v, "measured.columns.%s: '%s': expected the log's column name, then its "
                    "unit in brackets, e.g. 'enc1_deg [deg]'", rec, text);
      const char *si = hs_record_columns()[idx].unit;
      double factor = 1.0;
      char why[400];
      if (unit[0] && hs_measured_unit(unit, si, &factor, why, sizeof why))
        return fail(r, v, "measured.columns.%s: %s", rec, why);
      if (is_time) {
        snprintf(tname, sizeof tname, "%s", log);
        map.time_scale = factor;
        continue;
      }
      if (n >= 5) return fail(r, kn, "measured.columns: at most 5 compared columns");
      snprintf(names[n], sizeof names[n], "%s", rec);
      snprintf(logs[n], sizeof logs[n], "%s", log);
      map.scale[n++] = factor;
    }
  } else {
    return fail(r, colk ? colk : mk, "measured.columns: expected a list of record column names "
                "or a map of record column to the log's 'NAME [UNIT]'");
  }
  if (n == 0) return fail(r, colk ? colk : mk, "measured.columns: no compared column");
  map.ncols = n;
  for (int c = 0; c < n; ++c) {
    map.log_name[c] = logs[c];
    map.record_name[c] = names[c];
  }
  hs_experiment_params *base = NULL;
  const hs_yt_node *sk, *set = get(r, m, "set", &sk);
  if (set) {
    if (!(base = malloc(sizeof *base))) return hs_error_set(r->err, HS_ENOMEM, "out of memory");
    *base = r->s->base;
    if ((rc = apply_set(r, set, sk, "measured.set", base))) {
      free(base);
      return rc;
    }
  }
  /* sigma: the noise's standard deviation of a compared column, in the log's unit; its
   * weight is then 1 / sigma (SI), and s^2 of the fit near 1 says the noise is as given */
  double sigma[HS_STUDY_MAX_COLUMNS] = {0};
  const hs_yt_node *sgk, *sg = get(r, m, "sigma", &sgk);
  if (sg) {
    if ((rc = need_mapping(r, sg, sgk, "measured.sigma"))) {
      free(base);
      return rc;
    }
    for (const hs_yt_node *kn = first_key(r, sg); kn; kn = next_key(r, sg, kn)) {
      char rec[64];
      int c = -1;
      if (!(rc = text_of(r, kn, kn, "measured.sigma", rec, sizeof rec)))
        for (int j = 0; j < n; ++j)
          if (strcmp(names[j], rec) == 0) c = j;
      if (!rc && c < 0)
        rc = fail(r, kn, "measured.sigma: '%s' is not a compared column of this record", rec);
      if (!rc) rc = number_of(r, value_of(r, kn), kn, "measured.sigma", &sigma[c]);
      if (!rc && !(sigma[c] > 0.0 && isfinite(sigma[c])))
        rc = fail(r, value_of(r, kn), "measured.sigma.%s: must be > 0 (the log's unit)", rec);
      if (rc) {
        free(base);
        return rc;
      }
    }
  }
  hs_error e = {0};
  if (hs_measured_read_map(path, &map, out, &e)) {
    free(base);
    return fail(r, fn, "%s", e.msg);
  }
  for (int c = 0; c < n; ++c)
    if (sigma[c] > 0.0) out->weight[c] = 1.0 / (sigma[c] * map.scale[c]);
  out->base = base;
  return HS_OK;
}

/* optimize.measured: one record (a mapping) or several (a list of them). */
static int read_measured(const sreader *r, const hs_yt_node *m, const hs_yt_node *mk) {
  hs_study *s = r->s;
  if (!is_seq(r, m)) return read_one_measured(r, m, mk, &s->measured);
  int n = 0, rc;
  for (const hs_yt_node *item = first_item(r, m); item; item = next_item(r, m, item)) ++n;
  if (n < 1 || n > HS_STUDY_MAX_RECORDS)
    return fail(r, mk, "measured: 1 to %d records", HS_STUDY_MAX_RECORDS);
  if (n > 1 && !(s->more = calloc((size_t)(n - 1), sizeof *s->more)))
    return hs_error_set(r->err, HS_ENOMEM, "out of memory");
  int j = 0;
  for (const hs_yt_node *item = first_item(r, m); item; item = next_item(r, m, item), ++j) {
    if ((rc = read_one_measured(r, item, item, j == 0 ? &s->measured : &s->more[j - 1])))
      return rc;
    if (j > 0) s->nmore = j;
  }
  return HS_OK;
}

/* An optional sub-mapping of optimize (budget, tolerance) with its allowed keys; *n is
 * NULL when it is absent. */
static int sub_mapping(const sreader *r, const hs_yt_node *g, const char *name,
                       const char *const *allowed, const hs_yt_node **n) {
  const hs_yt_node *key;
  *n = get(r, g, name, &key);
  if (!*n) return HS_OK;
  int rc = need_mapping(r, *n, key, name);
  return rc ? rc : check_keys(r, *n, name, allowed);
}

static int read_optimize(const sreader *r, const hs_yt_node *g, const hs_yt_node *gk) {
  hs_study *s = r->s;
  hs_opt_spec *opt = &s->opt;
  static const char *const allowed[] = {"algorithm", "local", "starts", "seed", "variables",
                                        "objective", "constraints", "measured", "budget",
                                        "tolerance", NULL};
  int rc = need_mapping(r, g, gk, "optimize");
  if (!rc) rc = check_keys(r, g, "optimize", allowed);
  if (rc) return rc;
  opt->algorithm = HS_OPT_BOBYQA;
  opt->local = HS_OPT_BOBYQA;
  opt->starts = 4;
  opt->max_evals = 200;
  opt->seed = 1;
  const hs_yt_node *n, *nk;
  if ((n = get(r, g, "algorithm", &nk)) && (rc = read_algorithm(r, n, nk, &opt->algorithm, 0)))
    return rc;
  if ((n = get(r, g, "local", &nk)) && (rc = read_algorithm(r, n, nk, &opt->local, 1))) return rc;
  long v;
  if ((n = get(r, g, "starts", &nk))) {
    if ((rc = long_of(r, n, nk, "starts", 1, 1000, &v))) return rc;
    opt->starts = (int)v;
  }
  if ((n = get(r, g, "seed", &nk))) {
    if ((rc = long_of(r, n, nk, "seed", 0, 4294967295L, &v))) return rc;
    opt->seed = (uint64_t)v;
  }
  if ((n = get(r, g, "measured", &nk)) && (rc = read_measured(r, n, nk))) return rc;
  const hs_yt_node *vk, *vars = get(r, g, "variables", &vk);
  if ((rc = need_mapping(r, vars, vk ? vk : gk, "optimize.variables"))) return rc;
  for (const hs_yt_node *kn = first_key(r, vars); kn; kn = next_key(r, vars, kn)) {
    hs_study_key *k;
    if ((rc = new_key(r, kn, &k)) || (rc = read_bounds(r, k, kn, value_of(r, kn), 1))) return rc;
  }
  if (s->nkeys == 0) return fail(r, gk, "optimize: no variables");
  const hs_yt_node *ok, *obj = get(r, g, "objective", &ok);
  if ((rc = read_objective(r, obj, ok ? ok : gk))) return rc;
  if ((n = get(r, g, "constraints", &nk)) && (rc = read_constraints(r, n, nk))) return rc;
  static const char *const b_allowed[] = {"evaluations", "time_s", NULL};
  if ((rc = sub_mapping(r, g, "budget", b_allowed, &n))) return rc;
  if (n) {
    const hs_yt_node *ek, *e = get(r, n, "evaluations", &ek);
    if (e && (rc = long_of(r, e, ek, "budget.evaluations", 1, 100000000, &opt->max_evals)))
      return rc;
    int has;
    if ((rc = opt_number(r, n, "time_s", "budget", &opt->max_time, &has))) return rc;
    if (has && !(opt->max_time > 0.0))
      return fail(r, get(r, n, "time_s", NULL), "budget.time_s: must be > 0");
  }
  static const char *const t_allowed[] = {"x_rel", "f_rel", "f_abs", NULL};
  if ((rc = sub_mapping(r, g, "tolerance", t_allowed, &n))) return rc;
  if (n) {
    int has;
    if ((rc = opt_number(r, n, "x_rel", "tolerance", &opt->x_rel, &has)) ||
        (rc = opt_number(r, n, "f_rel", "tolerance", &opt->f_rel, &has)) ||
        (rc = opt_number(r, n, "f_abs", "tolerance", &opt->f_abs, &has)))
      return rc;
    if (opt->x_rel < 0 || opt->f_rel < 0 || opt->f_abs < 0)
      return fail(r, n, "tolerance: must be >= 0");
  }
  const char *uses_measured = NULL;
  for (int i = 0; i < opt->nobjective; ++i)
    if (strncmp(hs_study_metric_name(opt->objective[i].metric), "measured_", 9) == 0)
      uses_measured = hs_study_metric_name(opt->objective[i].metric);
  for (int i = 0; i < opt->nconstraints; ++i)
    if (strncmp(hs_study_metric_name(opt->constraints[i].metric), "measured_", 9) == 0)
      uses_measured = hs_study_metric_name(opt->constraints[i].metric);
  if (uses_measured && s->measured.ncols == 0)
    return fail(r, ok, "objective: %s needs optimize.measured (a record to compare with)",
                uses_measured);
  return HS_OK;
}

/* ------------------------------------------------ the case set */

static double round_if_int(const hs_study_key *k, double v) {
  return k->target.info && k->target.info->type == HS_PARAM_INT ? floor(v + 0.5) : v;
}

long hs_study_value_checks(void) { return g_value_checks; }

/* Applies the value of key k in case i to a copy of the base scenario. */
static int check_case_value(const sreader *r, long i, int k) {
  const hs_study *s = r->s;
  ++g_value_checks;
  const hs_study_key *key = &s->keys[k];
  hs_experiment_params p = s->base;
  char where[1200];
  snprintf(where, sizeof where, "%s:%d:%d: case %ld", r->name, key->line, key->col, i);
  return hs_study_target_apply(&key->target, key->name, &p, s->cases[i * s->nkeys + k], NULL,
                               where, r->err);
}

/* Every value of every sampled case on the base scenario, before anything runs. A key's
 * valid values are an interval (the registry's or a derived key's range, checked entry by
 * entry and independently of the other keys: hs_param_parse), so its smallest and its
 * largest value in the case set stand for all of them: two checks a key, not one per case
 * (a million-case Monte Carlo took 21 s here). When one of them fails, the cases are
 * checked in order, so that the message names the first bad case as before. */
static int check_sampled_cases(const sreader *r) {
  const hs_study *s = r->s;
  const int nk = s->nkeys;
  const long n = s->ncases;
  int bad = 0;
  for (int k = 0; k < nk && !bad; ++k) {
    long ilo = 0, ihi = 0;
    for (long i = 0; i < n && !bad; ++i) {
      const double v = s->cases[i * nk + k];
      if (!isfinite(v)) bad = 1;
      else if (v < s->cases[ilo * nk + k]) ilo = i;
      else if (v > s->cases[ihi * nk + k]) ihi = i;
    }
    if (!bad && n > 0) {
      hs_error scratch = {0};
      sreader quiet = *r;
      quiet.err = &scratch; /* the message comes from the ordered pass below */
      bad = check_case_value(&quiet, ilo, k) || check_case_value(&quiet, ihi, k);
    }
  }
  if (!bad) return HS_OK;
  for (long i = 0; i < n; ++i)
    for (int k = 0; k < nk; ++k) {
      int rc = check_case_value(r, i, k);
      if (rc) return rc;
    }
  return HS_OK;
}

static int generate_cases(const sreader *r) {
  hs_study *s = r->s;
  const int nk = s->nkeys;
  if (s->kind == HS_STUDY_OPTIMIZE) return HS_OK;
  long n;
  if (s->kind == HS_STUDY_GRID) {
    int nv[HS_STUDY_MAX_KEYS];
    const double *vals[HS_STUDY_MAX_KEYS];
    for (int k = 0; k < nk; ++k) {
      nv[k] = s->keys[k].nvalues;
      vals[k] = s->keys[k].values;
    }
    n = hs_design_grid(nv, vals, nk, s->zip, NULL);
    if (n < 0 || n > r->max_cases) {
      /* the count as the product of the value counts, in floating point: it may not fit */
      char sizes[200] = "";
      double prod = 1.0;
      for (int k = 0; k < nk; ++k) {
        size_t len = strlen(sizes);
        snprintf(sizes + len, sizeof sizes - len, "%s%d", k ? " x " : "", nv[k]);
        prod *= nv[k];
      }
      if (s->zip) snprintf(sizes, sizeof sizes, "%d (zip)", nv[0]);
      if (s->zip) prod = nv[0];
      char count[40];
      snprintf(count, sizeof count, prod < 1e15 ? "%.0f" : "%.4g", prod);
      return hs_error_set(r->err, HS_EINVAL, "%.200s:%d:%d: grid: %s values = %s cases: more "
                          "than the %ld a study may have", r->name, s->keys[0].line,
                          s->keys[0].col, sizes, count, r->max_cases);
    }
    s->cases = malloc(sizeof(double) * (size_t)(n * nk));
    if (!s->cases) return hs_error_set(r->err, HS_ENOMEM, "out of memory");
    hs_design_grid(nv, vals, nk, s->zip, s->cases);
  } else {
    n = s->kind == HS_STUDY_MORRIS ? s->count * (nk + 1) : s->count;
    if (n > r->max_cases) /* count <= max_cases, so Morris's product cannot overflow */
      return hs_error_set(r->err, HS_EINVAL, "%.200s:%d:%d: morris: %ld trajectories x %d "
                          "points = %ld cases: more than the %ld a study may have", r->name,
                          s->keys[0].line, s->keys[0].col, s->count, nk + 1, n, r->max_cases);
    s->cases = malloc(sizeof(double) * (size_t)(n * nk));
    if (!s->cases) return hs_error_set(r->err, HS_ENOMEM, "out of memory");
    if (s->kind == HS_STUDY_MORRIS) hs_design_morris(s->count, nk, s->levels, s->seed, s->cases);
    else hs_design_unit(n, nk, s->lhs, s->seed, s->cases);
    for (long i = 0; i < n; ++i)
      for (int k = 0; k < nk; ++k) {
        const hs_study_key *key = &s->keys[k];
        double u = s->cases[i * nk + k], v;
        if (s->kind == HS_STUDY_MONTE_CARLO) v = hs_design_quantile(key, u);
        else if (key->log_scale) v = exp(log(key->min) + u * (log(key->max) - log(key->min)));
        else v = key->min + u * (key->max - key->min);
        s->cases[i * nk + k] = round_if_int(key, v);
      }
  }
  s->ncases = n;
  /* a grid's values were checked one by one as they were read */
  return s->kind == HS_STUDY_GRID ? HS_OK : check_sampled_cases(r);
}

/* ------------------------------------------------ entry points */

void hs_study_free(hs_study *s) {
  if (!s) return;
  for (int k = 0; k < s->nkeys && k < HS_STUDY_MAX_KEYS; ++k) {
    free(s->keys[k].values);
    if (s->keys[k].names)
      for (int j = 0; j < s->keys[k].nvalues; ++j) free(s->keys[k].names[j]);
    free(s->keys[k].names);
  }
  free(s->text);
  free(s->scenario_text);
  free(s->cases);
  hs_measured_free(&s->measured);
  for (int j = 0; j < s->nmore; ++j) hs_measured_free(&s->more[j]);
  free(s->more);
  memset(s, 0, sizeof *s);
}

/* The tree's limits for study files: those of scenario files, named for studies. */
static void study_limits(hs_yt_limits *lim) {
  hs_yt_limits_default(lim, "a study file", "a study");
}

static char *scenario_text(const hs_experiment_params *p, const char *name) {
  char title[300];
  snprintf(title, sizeof title, "base scenario %s with the study's overrides", name);
  return hs_scenario_to_text(p, title);
}

static int read_root(const sreader *r, const hs_yt_node *root) {
  hs_study *s = r->s;
  static const char *const allowed[] = {"format", "name", "description", "scenario", "set",
                                        "metrics", "case_timeout_s", "grid", "monte_carlo",
                                        "morris", "optimize", "goals", NULL};
  /* duplicate keys anywhere, as a YAML error, before any key is read */
  int rc = hs_yt_check_unique_keys(r->t, r->name, r->err);
  if (rc) return rc;
  if (!root)
    return hs_error_set(r->err, HS_EINVAL, "%s: empty study file (no YAML document): give a "
                        "scenario and one of grid, monte_carlo, morris, optimize", r->name);
  if (!is_map(r, root))
    return fail(r, root, "the top level must be a mapping of keys, not %s", node_word(r, root));
  if ((rc = check_keys(r, root, "", allowed))) return rc;
  const hs_yt_node *n, *nk;
  s->format = HS_STUDY_FORMAT;
  if ((n = get(r, root, "format", &nk))) {
    long f;
    if ((rc = long_of(r, n, nk, "format", 0, 1000, &f))) return rc;
    if (f != HS_STUDY_FORMAT)
      return fail(r, n, "format %ld: this hscara reads study format %d", f, HS_STUDY_FORMAT);
  }
  if ((n = get(r, root, "name", &nk)) && (rc = text_of(r, n, nk, "name", s->name, sizeof s->name)))
    return rc;
  if ((n = get(r, root, "case_timeout_s", &nk))) {
    if ((rc = number_of(r, n, nk, "case_timeout_s", &s->case_timeout))) return rc;
    if (!(s->case_timeout > 0.0)) return fail(r, n, "case_timeout_s: must be > 0");
  }
  if ((rc = read_scenario(r, root))) return rc;
  static const char *const kinds[] = {"grid", "monte_carlo", "morris", "optimize"};
  const hs_yt_node *g = NULL, *gk = NULL;
  int found = -1;
  for (int i = 0; i < 4; ++i) {
    const hs_yt_node *ik, *in = get(r, root, kinds[i], &ik);
    if (!in) continue;
    if (found >= 0)
      return fail(r, ik, "a study is one of grid, monte_carlo, morris, optimize: '%s' and '%s' "
                  "both given", kinds[found], kinds[i]);
    found = i;
    g = in;
    gk = ik;
  }
  if (found < 0)
    return hs_error_set(r->err, HS_EINVAL, "%s: no design: give one of grid, monte_carlo, "
                        "morris, optimize", r->name);
  s->kind = (hs_study_kind)found;
  if (s->kind == HS_STUDY_GRID) rc = read_grid(r, g, gk);
  else if (s->kind == HS_STUDY_OPTIMIZE) rc = read_optimize(r, g, gk);
  else rc = read_sampled(r, g, gk, kinds[found]);
  if (rc) return rc;
  if ((rc = read_metrics(r, root))) return rc;
  if (s->measured.ncols) {
    int ncols = s->measured.ncols;
    for (int j = 0; j < s->nmore; ++j) ncols += s->more[j].ncols;
    for (int i = 0; i < hs_study_metric_count(); ++i)
      if (strncmp(hs_study_metric_name(i), "measured_rms", 12) == 0 &&
          (i - hs_study_metric_index("measured_rms_1") < ncols))
        add_metric(s, i);
    add_metric(s, hs_study_metric_index("measured_ssr"));
  }
  for (int i = 0; i < s->opt.nobjective; ++i) add_metric(s, s->opt.objective[i].metric);
  for (int i = 0; i < s->opt.nconstraints; ++i) add_metric(s, s->opt.constraints[i].metric);
  if ((n = get(r, root, "goals", &nk)) &&
      (rc = read_limits(r, n, nk, "goals", "goal", s->goals, &s->ngoals, HS_STUDY_MAX_GOALS)))
    return rc;
  for (int i = 0; i < s->ngoals; ++i)
    if (add_metric(s, s->goals[i].metric) < 0)
      return fail(r, n, "goals: too many metrics kept");
  return generate_cases(r);
}

int hs_study_read_bounded(const char *text, size_t len, const char *name, const char *dir,
                          long max_cases, hs_study *s, hs_error *err) {
  memset(s, 0, sizeof *s);
  hs_yt_limits lim;
  study_limits(&lim);
  hs_yt_tree t;
  int rc = hs_yt_build(text, len, name, &lim, &t, err);
  if (rc) return rc;
  /* the text as read, for the results database (no NUL in it: hs_yt_build refuses one) */
  s->text = malloc(len + 1);
  if (!s->text) {
    hs_yt_free(&t);
    return hs_error_set(err, HS_ENOMEM, "%s: out of memory", name);
  }
  memcpy(s->text, text, len);
  s->text[len] = '\0';
  const long max_range = max_cases < MAX_RANGE_VALUES ? max_cases : MAX_RANGE_VALUES;
  const sreader r = {name, dir, &t, s, err, max_range, max_cases};
  rc = read_root(&r, hs_yt_root(&t));
  hs_yt_free(&t);
  if (!rc && !s->name[0]) {
    const char *slash = strrchr(name, '/');
    const char *b = slash ? slash + 1 : name;
    const char *dot = strrchr(b, '.');
    snprintf(s->name, sizeof s->name, "%.*s", (int)(dot && dot != b ? dot - b : (long)strlen(b)), b);
  }
  if (!rc) {
    s->scenario_text = scenario_text(&s->base, s->scenario_name);
    if (!s->scenario_text) rc = hs_error_set(err, HS_ENOMEM, "out of memory");
  }
  if (rc) hs_study_free(s);
  return rc;
}

int hs_study_read_buffer(const char *text, size_t len, const char *name, const char *dir,
                         hs_study *s, hs_error *err) {
  return hs_study_read_bounded(text, len, name, dir, MAX_CASES, s, err);
}

int hs_study_read_string(const char *text, const char *name, const char *dir, hs_study *s,
                         hs_error *err) {
  return hs_study_read_buffer(text, strlen(text), name, dir, s, err);
}

int hs_study_read_file(const char *path, hs_study *s, hs_error *err) {
  memset(s, 0, sizeof *s);
  hs_yt_limits lim;
  study_limits(&lim);
  char *buf;
  size_t len;
  int rc = hs_yt_read_file(path, &lim, &buf, &len, err);
  if (rc) return rc;
  char dir[1024];
  const char *slash = strrchr(path, '/');
  snprintf(dir, sizeof dir, "%.*s", slash ? (int)(slash - path) : 0, path);
  if (slash && slash == path) snprintf(dir, sizeof dir, "/");
  rc = hs_study_read_buffer(buf, len, path, dir, s, err);
  free(buf);
  if (!rc) snprintf(s->path, sizeof s->path, "%s", path);
  return rc;
}

/* ------------------------------------------------ case values */

void hs_study_value_text(const hs_study *s, long i, int k, char *buf, size_t n) {
  const hs_study_key *key = &s->keys[k];
  double v = s->cases[i * s->nkeys + k];
  if (!key->target.numeric && key->names) {
    snprintf(buf, n, "%s", key->names[(int)v]);
    return;
  }
  for (int prec = 6; prec <= 17; ++prec) {
    snprintf(buf, n, "%.*g", prec, v);
    if (strtod(buf, NULL) == v) return;
  }
}

int hs_study_params_from(const hs_study *s, const hs_experiment_params *base, const double *x,
                         hs_experiment_params *p, hs_error *err) {
  *p = *base;
  for (int k = 0; k < s->nkeys; ++k) {
    const hs_study_key *key = &s->keys[k];
    const char *text = !key->target.numeric && key->names ? key->names[(int)x[k]] : NULL;
    int rc = hs_study_target_apply(&key->target, key->name, p, x[k], text, NULL, err);
    if (rc) return rc;
  }
  return HS_OK;
}

int hs_study_params_at(const hs_study *s, const double *x, hs_experiment_params *p,
                       hs_error *err) {
  return hs_study_params_from(s, &s->base, x, p, err);
}

int hs_study_case_params(const hs_study *s, long i, hs_experiment_params *p, hs_error *err) {
  if (i < 0 || i >= s->ncases) return hs_error_set(err, HS_EINVAL, "case %ld: no such case", i);
  return hs_study_params_at(s, s->cases + i * s->nkeys, p, err);
}
