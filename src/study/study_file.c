/* Study files (YAML, libfyaml): parsing, validation and the case set. The format is in
 * docs/studies.md; every error names file:line:col and the key. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <libfyaml.h>
#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/io.h"
#include "hscara/study.h"

typedef struct sreader {
  const char *name; /* file name for messages */
  const char *dir;  /* for relative paths; NULL: working directory */
  hs_study *s;
  hs_error *err;
} sreader;

/* ------------------------------------------------ positions and messages */

static void pos_of(struct fy_node *n, int *line, int *col) {
  *line = *col = 0;
  struct fy_token *t = n && fy_node_is_scalar(n) ? fy_node_get_scalar_token(n) : NULL;
  const struct fy_mark *m = t ? fy_token_start_mark(t) : NULL;
  if (m) {
    *line = m->line + 1;
    *col = m->column + 1;
  }
}

static void where_of(const sreader *r, struct fy_node *at, char *buf, size_t n) {
  int line, col;
  pos_of(at, &line, &col);
  if (line > 0) snprintf(buf, n, "%s:%d:%d", r->name, line, col);
  else snprintf(buf, n, "%s", r->name);
}

static int fail(const sreader *r, struct fy_node *at, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
static int fail(const sreader *r, struct fy_node *at, const char *fmt, ...) {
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

/* ------------------------------------------------ scalar access */

static const char *scalar(struct fy_node *n, size_t *len) {
  if (!n || !fy_node_is_scalar(n) || fy_node_is_alias(n)) return NULL;
  return fy_node_get_scalar(n, len);
}

static int text_of(const sreader *r, struct fy_node *n, struct fy_node *key, const char *what,
                   char *buf, size_t cap) {
  size_t len;
  const char *s = scalar(n, &len);
  if (!s || len == 0) return fail(r, n ? n : key, "%s: expected a value", what);
  if (len >= cap) return fail(r, n, "%s: value too long", what);
  memcpy(buf, s, len);
  buf[len] = '\0';
  return HS_OK;
}

static int number_of(const sreader *r, struct fy_node *n, struct fy_node *key, const char *what,
                     double *v) {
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

static int long_of(const sreader *r, struct fy_node *n, struct fy_node *key, const char *what,
                   long lo, long hi, long *v) {
  double d;
  int rc = number_of(r, n, key, what, &d);
  if (rc) return rc;
  if (d != floor(d) || d < (double)lo || d > (double)hi)
    return fail(r, n, "%s = %g: expected an integer in [%ld, %ld]", what, d, lo, hi);
  *v = (long)d;
  return HS_OK;
}

/* Every key of map must be one of allowed. */
static int check_keys(const sreader *r, struct fy_node *map, const char *ctx,
                      const char *const *allowed) {
  void *it = NULL;
  struct fy_node_pair *pair;
  while ((pair = fy_node_mapping_iterate(map, &it)) != NULL) {
    struct fy_node *key = fy_node_pair_key(pair);
    size_t len;
    const char *k = scalar(key, &len);
    char buf[128];
    if (!k || len == 0 || len >= sizeof buf) return fail(r, key, "%s: keys must be plain names", ctx);
    memcpy(buf, k, len);
    buf[len] = '\0';
    bool ok = false;
    for (const char *const *a = allowed; *a && !ok; ++a) ok = strcmp(*a, buf) == 0;
    if (!ok)
      return fail(r, key, "unknown key '%s'%s%s (did you mean '%s'?)", buf, *ctx ? " in " : "",
                  ctx, nearest_word(buf, allowed));
  }
  return HS_OK;
}

static struct fy_node *lookup(struct fy_node *map, const char *k) {
  return fy_node_mapping_lookup_by_string(map, k, FY_NT);
}

/* The key node of entry k of map (for positions). */
static struct fy_node *key_node(struct fy_node *map, const char *k) {
  void *it = NULL;
  struct fy_node_pair *pair;
  while ((pair = fy_node_mapping_iterate(map, &it)) != NULL) {
    size_t len;
    const char *s = scalar(fy_node_pair_key(pair), &len);
    if (s && strlen(k) == len && strncmp(s, k, len) == 0) return fy_node_pair_key(pair);
  }
  return NULL;
}

static int need_mapping(const sreader *r, struct fy_node *n, struct fy_node *key,
                        const char *what) {
  if (!n || !fy_node_is_mapping(n)) return fail(r, n && fy_node_is_scalar(n) ? n : key,
                                                "%s: expected a mapping", what);
  return HS_OK;
}

/* ------------------------------------------------ the scenario and its overrides */

static bool looks_like_path(const char *s) {
  size_t n = strlen(s);
  return strchr(s, '/') || (n > 5 && strcmp(s + n - 5, ".yaml") == 0) ||
         (n > 4 && strcmp(s + n - 4, ".yml") == 0);
}

static int read_scenario(const sreader *r, struct fy_node *root) {
  hs_study *s = r->s;
  struct fy_node *n = lookup(root, "scenario"), *key = key_node(root, "scenario");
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
  struct fy_node *set = lookup(root, "set");
  if (!set) return HS_OK;
  int rc = need_mapping(r, set, key_node(root, "set"), "set");
  if (rc) return rc;
  void *it = NULL;
  struct fy_node_pair *pair;
  while ((pair = fy_node_mapping_iterate(set, &it)) != NULL) {
    struct fy_node *k = fy_node_pair_key(pair), *v = fy_node_pair_value(pair);
    char name[160], text[2048], where[1200];
    rc = text_of(r, k, k, "set", name, sizeof name);
    if (rc) return rc;
    const hs_param_info *info = hs_param_find(name);
    if (!info) {
      const char *near = hs_param_nearest(name);
      return fail(r, k, "set: unknown key '%s'%s%s%s", name, near ? " (did you mean '" : "",
                  near ? near : "", near ? "'?)" : "");
    }
    if (v && fy_node_is_sequence(v)) {
      /* a pair or a list of points, as in a scenario file: its flow text */
      char *flow = fy_emit_node_to_string(v, FYECF_MODE_FLOW_ONELINE);
      if (!flow) return fail(r, k, "%s: cannot read the sequence", name);
      snprintf(text, sizeof text, "%s", flow);
      free(flow);
    } else {
      rc = text_of(r, v, k, name, text, sizeof text);
      if (rc) return rc;
    }
    where_of(r, k, where, sizeof where);
    rc = hs_param_parse(&s->base, info, text, where, r->err);
    if (rc) return rc;
  }
  return HS_OK;
}

/* ------------------------------------------------ metrics */

static int add_metric(hs_study *s, int m) {
  for (int i = 0; i < s->nmetrics; ++i)
    if (s->metrics[i] == m) return i;
  if (s->nmetrics >= HS_STUDY_MAX_METRICS) return -1;
  s->metrics[s->nmetrics] = m;
  return s->nmetrics++;
}

static int metric_by_name(const sreader *r, struct fy_node *n, const char *what, int *m) {
  char name[96];
  int rc = text_of(r, n, n, what, name, sizeof name);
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

static int read_metrics(const sreader *r, struct fy_node *root) {
  hs_study *s = r->s;
  struct fy_node *n = lookup(root, "metrics");
  size_t len;
  const char *all = scalar(n, &len);
  if (!n || (all && len == 3 && strncmp(all, "all", 3) == 0)) {
    /* every metric, the measured-record ones only when there is a record */
    for (int i = 0; i < hs_study_metric_count(); ++i)
      if (strncmp(hs_study_metric_name(i), "measured_rms", 12) != 0) add_metric(s, i);
    return HS_OK;
  }
  if (!fy_node_is_sequence(n))
    return fail(r, all ? n : key_node(root, "metrics"), "metrics: expected a list of metric "
                "names or 'all'");
  void *it = NULL;
  struct fy_node *item;
  while ((item = fy_node_sequence_iterate(n, &it)) != NULL) {
    int m, rc = metric_by_name(r, item, "metrics", &m);
    if (rc) return rc;
    if (add_metric(s, m) < 0) return fail(r, item, "metrics: too many");
  }
  return HS_OK;
}

/* ------------------------------------------------ varied keys */

static int new_key(const sreader *r, struct fy_node *kn, hs_study_key **out) {
  hs_study *s = r->s;
  if (s->nkeys >= HS_STUDY_MAX_KEYS) return fail(r, kn, "at most %d varied keys", HS_STUDY_MAX_KEYS);
  hs_study_key *k = &s->keys[s->nkeys];
  memset(k, 0, sizeof *k);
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

/* Checks that v (or text) is a valid value of key k on the base scenario. */
static int check_value(const sreader *r, const hs_study_key *k, struct fy_node *at, double v,
                       const char *text) {
  hs_experiment_params p = r->s->base;
  char where[1200];
  where_of(r, at, where, sizeof where);
  return hs_study_target_apply(&k->target, k->name, &p, v, text, where, r->err);
}

static int push_value(hs_study_key *k, double v, const char *name) {
  double *nv = realloc(k->values, sizeof(double) * (size_t)(k->nvalues + 1));
  if (!nv) return HS_ENOMEM;
  k->values = nv;
  if (name) {
    char **nn = realloc(k->names, sizeof(char *) * (size_t)(k->nvalues + 1));
    if (!nn) return HS_ENOMEM;
    k->names = nn;
    k->names[k->nvalues] = strdup(name);
    if (!k->names[k->nvalues]) return HS_ENOMEM;
  }
  k->values[k->nvalues++] = v;
  return HS_OK;
}

static int grid_scalar(const sreader *r, hs_study_key *k, struct fy_node *n) {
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

static int grid_key(const sreader *r, struct fy_node *kn, struct fy_node *v) {
  hs_study_key *k;
  int rc = new_key(r, kn, &k);
  if (rc) return rc;
  if (v && fy_node_is_sequence(v)) {
    void *it = NULL;
    struct fy_node *item;
    while ((item = fy_node_sequence_iterate(v, &it)) != NULL)
      if ((rc = grid_scalar(r, k, item)) != HS_OK) return rc;
  } else if (v && fy_node_is_mapping(v)) {
    static const char *const forms[] = {"linspace", "logspace", NULL};
    if ((rc = check_keys(r, v, k->name, forms)) != HS_OK) return rc;
    struct fy_node *lin = lookup(v, "linspace"), *lg = lookup(v, "logspace");
    struct fy_node *spec = lin ? lin : lg;
    struct fy_node *sk = key_node(v, lin ? "linspace" : "logspace");
    if (!spec || (lin && lg)) return fail(r, kn, "%s: give one of linspace or logspace", k->name);
    if (!k->target.numeric) return fail(r, sk, "%s: takes names, not a range", k->name);
    if (!fy_node_is_sequence(spec) || fy_node_sequence_item_count(spec) != 3)
      return fail(r, sk, "%s: expected [start, stop, n]", k->name);
    double a, b;
    long n;
    if ((rc = number_of(r, fy_node_sequence_get_by_index(spec, 0), sk, k->name, &a)) ||
        (rc = number_of(r, fy_node_sequence_get_by_index(spec, 1), sk, k->name, &b)) ||
        (rc = long_of(r, fy_node_sequence_get_by_index(spec, 2), sk, "n", 1, 1000000, &n)))
      return rc;
    if (lg && !(a > 0.0 && b > 0.0))
      return fail(r, sk, "%s: logspace needs start and stop > 0", k->name);
    for (long i = 0; i < n; ++i) {
      double t = n > 1 ? (double)i / (double)(n - 1) : 0.0;
      double x = lg ? exp(log(a) + t * (log(b) - log(a))) : a + t * (b - a);
      if (i == n - 1 && n > 1) x = b; /* the end point exactly */
      if (i == 0) x = a;
      if ((rc = check_value(r, k, sk, x, NULL)) != HS_OK) return rc;
      if (push_value(k, x, NULL)) return hs_error_set(r->err, HS_ENOMEM, "out of memory");
    }
  } else if (v) {
    if ((rc = grid_scalar(r, k, v)) != HS_OK) return rc;
  }
  if (k->nvalues == 0) return fail(r, kn, "%s: no values", k->name);
  return HS_OK;
}

static int read_grid(const sreader *r, struct fy_node *g, struct fy_node *gk) {
  static const char *const allowed[] = {"mode", "keys", NULL};
  int rc = need_mapping(r, g, gk, "grid");
  if (!rc) rc = check_keys(r, g, "grid", allowed);
  if (rc) return rc;
  struct fy_node *mode = lookup(g, "mode");
  if (mode) {
    char m[32];
    if ((rc = text_of(r, mode, mode, "grid.mode", m, sizeof m))) return rc;
    if (strcmp(m, "zip") == 0) r->s->zip = 1;
    else if (strcmp(m, "factorial") != 0)
      return fail(r, mode, "grid.mode = '%s': expected factorial or zip", m);
  }
  struct fy_node *keys = lookup(g, "keys");
  if ((rc = need_mapping(r, keys, key_node(g, "keys") ? key_node(g, "keys") : gk, "grid.keys")))
    return rc;
  void *it = NULL;
  struct fy_node_pair *pair;
  while ((pair = fy_node_mapping_iterate(keys, &it)) != NULL)
    if ((rc = grid_key(r, fy_node_pair_key(pair), fy_node_pair_value(pair))) != HS_OK) return rc;
  if (r->s->nkeys == 0) return fail(r, gk, "grid: no keys");
  if (r->s->zip)
    for (int i = 1; i < r->s->nkeys; ++i)
      if (r->s->keys[i].nvalues != r->s->keys[0].nvalues) {
        struct fy_node *kn = key_node(keys, r->s->keys[i].name);
        return fail(r, kn, "grid.mode zip: %s has %d values, %s has %d", r->s->keys[i].name,
                    r->s->keys[i].nvalues, r->s->keys[0].name, r->s->keys[0].nvalues);
      }
  return HS_OK;
}

/* Reads an optional number entry of a mapping. */
static int opt_number(const sreader *r, struct fy_node *map, const char *k, const char *what,
                      double *v, int *present) {
  struct fy_node *n = lookup(map, k);
  *present = n != NULL;
  if (!n) return HS_OK;
  char full[200];
  snprintf(full, sizeof full, "%s.%s", what, k);
  return number_of(r, n, key_node(map, k), full, v);
}

static int read_bounds(const sreader *r, hs_study_key *k, struct fy_node *kn, struct fy_node *v,
                       int with_start) {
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
  struct fy_node *sc = lookup(v, "scale");
  if (sc) {
    char w[16];
    if ((rc = text_of(r, sc, sc, "scale", w, sizeof w))) return rc;
    if (strcmp(w, "log") == 0) k->log_scale = 1;
    else if (strcmp(w, "linear") != 0) return fail(r, sc, "%s.scale = '%s': expected linear or log", k->name, w);
    if (k->log_scale && !(k->min > 0.0)) return fail(r, sc, "%s: log scale needs min > 0", k->name);
  }
  if (!has_start) k->start = k->log_scale ? sqrt(k->min * k->max) : 0.5 * (k->min + k->max);
  if (k->start < k->min || k->start > k->max)
    return fail(r, key_node(v, "start"), "%s.start = %g: outside [%g, %g]", k->name, k->start,
                k->min, k->max);
  struct fy_node *at = key_node(v, "min");
  if ((rc = check_value(r, k, at, k->min, NULL)) != HS_OK) return rc;
  at = key_node(v, "max");
  if ((rc = check_value(r, k, at, k->max, NULL)) != HS_OK) return rc;
  return check_value(r, k, kn, k->start, NULL);
}

static int read_distribution(const sreader *r, hs_study_key *k, struct fy_node *kn,
                             struct fy_node *v) {
  static const char *const allowed[] = {"dist", "min", "max", "mean", "sd", "median", "sigma", NULL};
  int rc = need_mapping(r, v, kn, k->name);
  if (!rc) rc = check_keys(r, v, k->name, allowed);
  if (rc) return rc;
  if (!k->target.numeric) return fail(r, kn, "%s: not a numeric key", k->name);
  char d[32] = "uniform";
  struct fy_node *dn = lookup(v, "dist");
  if (dn && (rc = text_of(r, dn, dn, "dist", d, sizeof d))) return rc;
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
    if (!(k->b > 0.0)) return fail(r, key_node(v, c2), "%s.%s = %g: must be > 0", k->name, c2, k->b);
    if (logn && !(k->a > 0.0))
      return fail(r, key_node(v, c1), "%s.median = %g: must be > 0", k->name, k->a);
  } else {
    return fail(r, dn, "%s.dist = '%s': expected uniform, normal or lognormal", k->name, d);
  }
  if (has_min && has_max && !(mn < mx))
    return fail(r, kn, "%s: min %g must be below max %g", k->name, mn, mx);
  /* the support's bounds are values the key must accept */
  if (has_min && (rc = check_value(r, k, key_node(v, "min"), mn, NULL))) return rc;
  if (has_max && (rc = check_value(r, k, key_node(v, "max"), mx, NULL))) return rc;
  return HS_OK;
}

static int read_sampled(const sreader *r, struct fy_node *g, struct fy_node *gk, const char *ctx) {
  hs_study *s = r->s;
  const int morris = s->kind == HS_STUDY_MORRIS;
  static const char *const mc_allowed[] = {"count", "seed", "sampling", "keys", NULL};
  static const char *const mo_allowed[] = {"trajectories", "levels", "seed", "keys", NULL};
  int rc = need_mapping(r, g, gk, ctx);
  if (!rc) rc = check_keys(r, g, ctx, morris ? mo_allowed : mc_allowed);
  if (rc) return rc;
  const char *cname = morris ? "trajectories" : "count";
  struct fy_node *cn = lookup(g, cname);
  if (!cn) return fail(r, gk, "%s: needs %s", ctx, cname);
  if ((rc = long_of(r, cn, cn, cname, 1, 10000000, &s->count))) return rc;
  long seed = 1;
  struct fy_node *sn = lookup(g, "seed");
  if (sn && (rc = long_of(r, sn, sn, "seed", 0, 4294967295L, &seed))) return rc;
  s->seed = (uint64_t)seed;
  if (morris) {
    long lev = 4;
    struct fy_node *ln = lookup(g, "levels");
    if (ln && (rc = long_of(r, ln, ln, "levels", 2, 64, &lev))) return rc;
    if (lev % 2) return fail(r, ln, "levels = %ld: must be even", lev);
    s->levels = (int)lev;
  } else {
    struct fy_node *sm = lookup(g, "sampling");
    if (sm) {
      char w[32];
      if ((rc = text_of(r, sm, sm, "sampling", w, sizeof w))) return rc;
      if (strcmp(w, "lhs") == 0) s->lhs = 1;
      else if (strcmp(w, "random") != 0) return fail(r, sm, "sampling = '%s': expected random or lhs", w);
    }
  }
  struct fy_node *keys = lookup(g, "keys");
  if ((rc = need_mapping(r, keys, gk, "keys"))) return rc;
  void *it = NULL;
  struct fy_node_pair *pair;
  while ((pair = fy_node_mapping_iterate(keys, &it)) != NULL) {
    hs_study_key *k;
    struct fy_node *kn = fy_node_pair_key(pair);
    if ((rc = new_key(r, kn, &k))) return rc;
    rc = morris ? read_bounds(r, k, kn, fy_node_pair_value(pair), 0)
                : read_distribution(r, k, kn, fy_node_pair_value(pair));
    if (rc) return rc;
  }
  if (s->nkeys == 0) return fail(r, gk, "%s: no keys", ctx);
  return HS_OK;
}

/* ------------------------------------------------ optimize */

static int read_algorithm(const sreader *r, struct fy_node *n, hs_opt_algorithm *a, int local) {
  static const char *const names[] = {"bobyqa", "cobyla", "neldermead", "crs2", "isres",
                                      "multistart", NULL};
  char w[32];
  int rc = text_of(r, n, n, "algorithm", w, sizeof w);
  if (rc) return rc;
  for (int i = 0; names[i]; ++i)
    if (strcmp(w, names[i]) == 0) {
      *a = (hs_opt_algorithm)i;
      if (local && i > HS_OPT_NELDERMEAD)
        return fail(r, n, "local = '%s': expected bobyqa, cobyla or neldermead", w);
      return HS_OK;
    }
  return fail(r, n, "algorithm = '%s': expected one of bobyqa, cobyla, neldermead, crs2, "
              "isres, multistart (did you mean '%s'?)", w, nearest_word(w, names));
}

static int read_objective(const sreader *r, struct fy_node *o, struct fy_node *ok) {
  hs_opt_spec *opt = &r->s->opt;
  static const char *const allowed[] = {"minimize", "maximize", NULL};
  int rc = need_mapping(r, o, ok, "objective");
  if (!rc) rc = check_keys(r, o, "objective", allowed);
  if (rc) return rc;
  struct fy_node *mn = lookup(o, "minimize"), *mx = lookup(o, "maximize");
  if (!mn == !mx) return fail(r, ok, "objective: give one of minimize or maximize");
  opt->maximize = mx != NULL;
  struct fy_node *v = mn ? mn : mx, *vk = key_node(o, mn ? "minimize" : "maximize");
  if (v && fy_node_is_scalar(v)) {
    hs_opt_term *t = &opt->objective[opt->nobjective++];
    t->weight = 1.0;
    pos_of(v, &t->line, &t->col);
    return metric_by_name(r, v, "objective", &t->metric);
  }
  if ((rc = need_mapping(r, v, vk, "objective"))) return rc;
  void *it = NULL;
  struct fy_node_pair *pair;
  while ((pair = fy_node_mapping_iterate(v, &it)) != NULL) {
    if (opt->nobjective >= 8) return fail(r, fy_node_pair_key(pair), "objective: at most 8 terms");
    hs_opt_term *t = &opt->objective[opt->nobjective++];
    pos_of(fy_node_pair_key(pair), &t->line, &t->col);
    if ((rc = metric_by_name(r, fy_node_pair_key(pair), "objective", &t->metric)) ||
        (rc = number_of(r, fy_node_pair_value(pair), fy_node_pair_key(pair), "weight", &t->weight)))
      return rc;
  }
  if (opt->nobjective == 0) return fail(r, vk, "objective: no metric");
  return HS_OK;
}

static int read_constraints(const sreader *r, struct fy_node *c, struct fy_node *ck) {
  hs_opt_spec *opt = &r->s->opt;
  int rc = need_mapping(r, c, ck, "constraints");
  if (rc) return rc;
  static const char *const allowed[] = {"min", "max", NULL};
  void *it = NULL;
  struct fy_node_pair *pair;
  while ((pair = fy_node_mapping_iterate(c, &it)) != NULL) {
    struct fy_node *kn = fy_node_pair_key(pair), *v = fy_node_pair_value(pair);
    if (opt->nconstraints >= 16) return fail(r, kn, "constraints: at most 16");
    hs_opt_term *t = &opt->constraints[opt->nconstraints++];
    pos_of(kn, &t->line, &t->col);
    if ((rc = metric_by_name(r, kn, "constraints", &t->metric))) return rc;
    if ((rc = need_mapping(r, v, kn, "constraint")) || (rc = check_keys(r, v, "constraint", allowed)))
      return rc;
    int has_lo, has_hi;
    t->lo = -INFINITY;
    t->hi = INFINITY;
    if ((rc = opt_number(r, v, "min", "constraint", &t->lo, &has_lo)) ||
        (rc = opt_number(r, v, "max", "constraint", &t->hi, &has_hi)))
      return rc;
    if (!has_lo && !has_hi) return fail(r, kn, "constraint: needs min or max");
    if (!has_lo) t->lo = -INFINITY;
    if (!has_hi) t->hi = INFINITY;
  }
  return HS_OK;
}

static int read_measured(const sreader *r, struct fy_node *m, struct fy_node *mk) {
  static const char *const allowed[] = {"file", "columns", NULL};
  int rc = need_mapping(r, m, mk, "measured");
  if (!rc) rc = check_keys(r, m, "measured", allowed);
  if (rc) return rc;
  char file[1024], path[2048];
  if ((rc = text_of(r, lookup(m, "file"), mk, "measured.file", file, sizeof file))) return rc;
  if (file[0] != '/' && r->dir && *r->dir) snprintf(path, sizeof path, "%s/%s", r->dir, file);
  else snprintf(path, sizeof path, "%s", file);
  struct fy_node *cols = lookup(m, "columns");
  if (!cols || !fy_node_is_sequence(cols))
    return fail(r, key_node(m, "columns") ? key_node(m, "columns") : mk,
                "measured.columns: expected a list of record column names");
  char names[HS_STUDY_MAX_COLUMNS][64];
  const char *np[HS_STUDY_MAX_COLUMNS];
  int n = 0;
  void *it = NULL;
  struct fy_node *item;
  while ((item = fy_node_sequence_iterate(cols, &it)) != NULL) {
    if (n >= 5) return fail(r, item, "measured.columns: at most 5");
    if ((rc = text_of(r, item, item, "measured.columns", names[n], sizeof names[n]))) return rc;
    if (hs_record_column_index(names[n]) < 0)
      return fail(r, item, "measured.columns: '%s' is not a record column (hscara run --columns)",
                  names[n]);
    np[n] = names[n];
    ++n;
  }
  hs_error e = {0};
  if (hs_measured_read(path, np, n, &r->s->measured, &e)) return fail(r, lookup(m, "file"), "%s", e.msg);
  return HS_OK;
}

static int read_optimize(const sreader *r, struct fy_node *g, struct fy_node *gk) {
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
  struct fy_node *n;
  if ((n = lookup(g, "algorithm")) && (rc = read_algorithm(r, n, &opt->algorithm, 0))) return rc;
  if ((n = lookup(g, "local")) && (rc = read_algorithm(r, n, &opt->local, 1))) return rc;
  long v;
  if ((n = lookup(g, "starts"))) {
    if ((rc = long_of(r, n, n, "starts", 1, 1000, &v))) return rc;
    opt->starts = (int)v;
  }
  if ((n = lookup(g, "seed"))) {
    if ((rc = long_of(r, n, n, "seed", 0, 4294967295L, &v))) return rc;
    opt->seed = (uint64_t)v;
  }
  if ((n = lookup(g, "measured")) && (rc = read_measured(r, n, key_node(g, "measured")))) return rc;
  struct fy_node *vars = lookup(g, "variables");
  if ((rc = need_mapping(r, vars, gk, "optimize.variables"))) return rc;
  void *it = NULL;
  struct fy_node_pair *pair;
  while ((pair = fy_node_mapping_iterate(vars, &it)) != NULL) {
    hs_study_key *k;
    struct fy_node *kn = fy_node_pair_key(pair);
    if ((rc = new_key(r, kn, &k)) || (rc = read_bounds(r, k, kn, fy_node_pair_value(pair), 1)))
      return rc;
  }
  if (s->nkeys == 0) return fail(r, gk, "optimize: no variables");
  if ((rc = read_objective(r, lookup(g, "objective"), key_node(g, "objective") ? key_node(g, "objective") : gk)))
    return rc;
  if ((n = lookup(g, "constraints")) && (rc = read_constraints(r, n, key_node(g, "constraints"))))
    return rc;
  if ((n = lookup(g, "budget"))) {
    static const char *const b_allowed[] = {"evaluations", "time_s", NULL};
    if ((rc = need_mapping(r, n, key_node(g, "budget"), "budget")) ||
        (rc = check_keys(r, n, "budget", b_allowed)))
      return rc;
    struct fy_node *e = lookup(n, "evaluations");
    if (e && (rc = long_of(r, e, e, "budget.evaluations", 1, 100000000, &opt->max_evals))) return rc;
    int has;
    if ((rc = opt_number(r, n, "time_s", "budget", &opt->max_time, &has))) return rc;
    if (has && !(opt->max_time > 0.0)) return fail(r, lookup(n, "time_s"), "budget.time_s: must be > 0");
  }
  if ((n = lookup(g, "tolerance"))) {
    static const char *const t_allowed[] = {"x_rel", "f_rel", "f_abs", NULL};
    if ((rc = need_mapping(r, n, key_node(g, "tolerance"), "tolerance")) ||
        (rc = check_keys(r, n, "tolerance", t_allowed)))
      return rc;
    int has;
    if ((rc = opt_number(r, n, "x_rel", "tolerance", &opt->x_rel, &has)) ||
        (rc = opt_number(r, n, "f_rel", "tolerance", &opt->f_rel, &has)) ||
        (rc = opt_number(r, n, "f_abs", "tolerance", &opt->f_abs, &has)))
      return rc;
    if (opt->x_rel < 0 || opt->f_rel < 0 || opt->f_abs < 0)
      return fail(r, n, "tolerance: must be >= 0");
  }
  int uses_measured = 0;
  for (int i = 0; i < opt->nobjective; ++i)
    uses_measured |= strncmp(hs_study_metric_name(opt->objective[i].metric), "measured_rms", 12) == 0;
  for (int i = 0; i < opt->nconstraints; ++i)
    uses_measured |= strncmp(hs_study_metric_name(opt->constraints[i].metric), "measured_rms", 12) == 0;
  if (uses_measured && s->measured.ncols == 0)
    return fail(r, key_node(g, "objective"), "objective: measured_rms needs optimize.measured "
                "(a record to compare with)");
  return HS_OK;
}

/* ------------------------------------------------ the case set */

static double round_if_int(const hs_study_key *k, double v) {
  return k->target.info && k->target.info->type == HS_PARAM_INT ? floor(v + 0.5) : v;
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
    if (n > 10000000) return fail(r, NULL, "grid: %ld cases (at most 10^7)", n);
    s->cases = malloc(sizeof(double) * (size_t)(n * nk));
    if (!s->cases) return hs_error_set(r->err, HS_ENOMEM, "out of memory");
    hs_design_grid(nv, vals, nk, s->zip, s->cases);
  } else {
    n = s->kind == HS_STUDY_MORRIS ? s->count * (nk + 1) : s->count;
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
  /* every case's values on the base scenario, before anything runs */
  for (long i = 0; i < n; ++i) {
    hs_experiment_params p = s->base;
    for (int k = 0; k < nk; ++k) {
      const hs_study_key *key = &s->keys[k];
      if (s->kind == HS_STUDY_GRID) continue; /* grid values were checked one by one */
      char where[1200];
      snprintf(where, sizeof where, "%s:%d:%d: case %ld", r->name, key->line, key->col, i);
      int rc = hs_study_target_apply(&key->target, key->name, &p, s->cases[i * nk + k], NULL,
                                     where, r->err);
      if (rc) return rc;
    }
  }
  return HS_OK;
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
  memset(s, 0, sizeof *s);
}

static void diag_silent(struct fy_diag *diag, void *user, const char *buf, size_t len) {
  (void)diag;
  (void)user;
  (void)buf;
  (void)len;
}

static int parse_doc(const char *text, const char *name, struct fy_document **doc, hs_error *err) {
  *doc = NULL;
  struct fy_diag_cfg dcfg;
  fy_diag_cfg_default(&dcfg);
  dcfg.fp = NULL;
  dcfg.output_fn = diag_silent;
  struct fy_diag *diag = fy_diag_create(&dcfg);
  if (!diag) return hs_error_set(err, HS_ENOMEM, "%s: cannot create the YAML diagnostics", name);
  fy_diag_set_collect_errors(diag, true);
  struct fy_parse_cfg cfg;
  memset(&cfg, 0, sizeof cfg);
  cfg.flags = (enum fy_parse_cfg_flags)(FYPCF_QUIET | FYPCF_RESOLVE_DOCUMENT |
                                        FYPCF_DEFAULT_VERSION_1_2);
  cfg.diag = diag;
  int rc = HS_OK;
  *doc = fy_document_build_from_string(&cfg, text, strlen(text));
  if (!*doc) {
    void *it = NULL;
    struct fy_diag_error *e = fy_diag_errors_iterate(diag, &it);
    rc = e ? hs_error_set(err, HS_EPARSE, "%s:%d:%d: YAML syntax error: %s", name, e->line,
                          e->column, e->msg ? e->msg : "?")
           : hs_error_set(err, HS_EINVAL, "%s: empty study file", name);
  }
  fy_diag_destroy(diag);
  return rc;
}

static char *scenario_text(const hs_experiment_params *p, const char *name) {
  char *buf = NULL;
  size_t len = 0;
  FILE *f = open_memstream(&buf, &len);
  if (!f) return NULL;
  char title[300];
  snprintf(title, sizeof title, "base scenario %s with the study's overrides", name);
  int rc = hs_scenario_write(f, p, title);
  if (fclose(f) != 0 || rc) {
    free(buf);
    return NULL;
  }
  return buf;
}

static int read_root(const sreader *r, struct fy_node *root) {
  hs_study *s = r->s;
  static const char *const allowed[] = {"format", "name", "description", "scenario", "set",
                                        "metrics", "case_timeout_s", "grid", "monte_carlo",
                                        "morris", "optimize", NULL};
  if (!root || !fy_node_is_mapping(root))
    return hs_error_set(r->err, HS_EINVAL, "%s: the top level must be a mapping of keys", r->name);
  int rc = check_keys(r, root, "", allowed);
  if (rc) return rc;
  struct fy_node *n;
  s->format = HS_STUDY_FORMAT;
  if ((n = lookup(root, "format"))) {
    long f;
    if ((rc = long_of(r, n, n, "format", 0, 1000, &f))) return rc;
    if (f != HS_STUDY_FORMAT)
      return fail(r, n, "format %ld: this hscara reads study format %d", f, HS_STUDY_FORMAT);
  }
  if ((n = lookup(root, "name")) && (rc = text_of(r, n, n, "name", s->name, sizeof s->name)))
    return rc;
  if ((n = lookup(root, "case_timeout_s"))) {
    if ((rc = number_of(r, n, n, "case_timeout_s", &s->case_timeout))) return rc;
    if (!(s->case_timeout > 0.0)) return fail(r, n, "case_timeout_s: must be > 0");
  }
  if ((rc = read_scenario(r, root))) return rc;
  static const char *const kinds[] = {"grid", "monte_carlo", "morris", "optimize"};
  int found = -1;
  for (int i = 0; i < 4; ++i)
    if (lookup(root, kinds[i])) {
      if (found >= 0)
        return fail(r, key_node(root, kinds[i]), "a study is one of grid, monte_carlo, morris, "
                    "optimize: '%s' and '%s' both given", kinds[found], kinds[i]);
      found = i;
    }
  if (found < 0)
    return hs_error_set(r->err, HS_EINVAL, "%s: no design: give one of grid, monte_carlo, "
                        "morris, optimize", r->name);
  s->kind = (hs_study_kind)found;
  struct fy_node *g = lookup(root, kinds[found]), *gk = key_node(root, kinds[found]);
  if (s->kind == HS_STUDY_GRID) rc = read_grid(r, g, gk);
  else if (s->kind == HS_STUDY_OPTIMIZE) rc = read_optimize(r, g, gk);
  else rc = read_sampled(r, g, gk, kinds[found]);
  if (rc) return rc;
  if ((rc = read_metrics(r, root))) return rc;
  if (s->measured.ncols)
    for (int i = 0; i < hs_study_metric_count(); ++i)
      if (strncmp(hs_study_metric_name(i), "measured_rms", 12) == 0 &&
          (i - hs_study_metric_index("measured_rms_1") < s->measured.ncols))
        add_metric(s, i);
  for (int i = 0; i < s->opt.nobjective; ++i) add_metric(s, s->opt.objective[i].metric);
  for (int i = 0; i < s->opt.nconstraints; ++i) add_metric(s, s->opt.constraints[i].metric);
  return generate_cases(r);
}

int hs_study_read_string(const char *text, const char *name, const char *dir, hs_study *s,
                         hs_error *err) {
  memset(s, 0, sizeof *s);
  sreader r = {name, dir, s, err};
  s->text = strdup(text);
  if (!s->text) return hs_error_set(err, HS_ENOMEM, "out of memory");
  struct fy_document *doc;
  int rc = parse_doc(text, name, &doc, err);
  if (!rc) {
    rc = read_root(&r, fy_document_root(doc));
    fy_document_destroy(doc);
  }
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

int hs_study_read_file(const char *path, hs_study *s, hs_error *err) {
  memset(s, 0, sizeof *s);
  FILE *f = fopen(path, "rb");
  if (!f) return hs_error_set(err, HS_EIO, "%s: cannot open: %s", path, strerror(errno));
  char *buf = NULL;
  size_t len = 0, cap = 0;
  int rc = HS_OK;
  for (;;) {
    if (len + 4096 + 1 > cap) {
      cap = cap ? 2 * cap : 8192;
      char *nb = realloc(buf, cap);
      if (!nb) {
        rc = hs_error_set(err, HS_ENOMEM, "%s: out of memory", path);
        break;
      }
      buf = nb;
    }
    size_t got = fread(buf + len, 1, cap - len - 1, f);
    len += got;
    if (got == 0) break;
  }
  if (!rc && ferror(f)) rc = hs_error_set(err, HS_EIO, "%s: read error", path);
  fclose(f);
  if (rc) {
    free(buf);
    return rc;
  }
  buf[len] = '\0';
  if (strlen(buf) != len) {
    free(buf);
    return hs_error_set(err, HS_EPARSE, "%s: contains a NUL byte", path);
  }
  char dir[1024];
  const char *slash = strrchr(path, '/');
  snprintf(dir, sizeof dir, "%.*s", slash ? (int)(slash - path) : 0, path);
  if (slash && slash == path) snprintf(dir, sizeof dir, "/");
  rc = hs_study_read_string(buf, path, dir, s, err);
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

int hs_study_params_at(const hs_study *s, const double *x, hs_experiment_params *p,
                       hs_error *err) {
  *p = s->base;
  for (int k = 0; k < s->nkeys; ++k) {
    const hs_study_key *key = &s->keys[k];
    const char *text = !key->target.numeric && key->names ? key->names[(int)x[k]] : NULL;
    int rc = hs_study_target_apply(&key->target, key->name, p, x[k], text, NULL, err);
    if (rc) return rc;
  }
  return HS_OK;
}

int hs_study_case_params(const hs_study *s, long i, hs_experiment_params *p, hs_error *err) {
  if (i < 0 || i >= s->ncases) return hs_error_set(err, HS_EINVAL, "case %ld: no such case", i);
  return hs_study_params_at(s, s->cases + i * s->nkeys, p, err);
}
