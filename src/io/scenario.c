/* Scenario files: YAML (libfyaml) <-> hs_experiment_params through the registry. */
#include <errno.h>
#include <libfyaml.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/io.h"

#define KEY_MAX 160
#define VALUE_MAX 2048

typedef struct reader {
  const char *name;          /* file name for messages */
  hs_experiment_params *p;
  hs_error *err;
} reader;

/* 1-based line and column of a node's first token (its key for a mapping entry). */
static void node_pos(struct fy_node *n, int *line, int *col) {
  *line = *col = 0;
  struct fy_token *t = n ? fy_node_get_scalar_token(n) : NULL;
  const struct fy_mark *m = t ? fy_token_start_mark(t) : NULL;
  if (m) {
    *line = m->line + 1;
    *col = m->column + 1;
  }
}

static void where_text(const reader *r, struct fy_node *key, char *buf, size_t n) {
  int line, col;
  node_pos(key, &line, &col);
  if (line > 0) snprintf(buf, n, "%s:%d:%d", r->name, line, col);
  else snprintf(buf, n, "%s", r->name);
}

static bool is_group(const char *path) {
  size_t n = strlen(path);
  for (int i = 0; i < hs_param_count(); ++i) {
    const char *k = hs_param_at(i)->key;
    if (strncmp(k, path, n) == 0 && k[n] == '.') return true;
  }
  return false;
}

static int unknown_key(const reader *r, struct fy_node *key, const char *path) {
  char where[KEY_MAX + 64];
  where_text(r, key, where, sizeof where);
  const char *near = hs_param_nearest(path);
  return hs_error_set(r->err, HS_EINVAL, "%s: unknown key '%s'%s%s%s", where, path,
                      near ? " (did you mean '" : "", near ? near : "", near ? "'?)" : "");
}

/* "unknown scenario 'x' (built-in: a, b, c)" */
static int unknown_preset(hs_error *err, const char *where, const char *name) {
  char list[400];
  size_t used = 0;
  list[0] = '\0';
  for (const char *const *n = hs_experiment_preset_names(); *n && used < sizeof list; ++n) {
    int w = snprintf(list + used, sizeof list - used, "%s%s", used ? ", " : "", *n);
    if (w < 0) break;
    used += (size_t)w;
  }
  return hs_error_set(err, HS_EINVAL, "%s%sunknown scenario '%s': not a file, nor a built-in "
                      "name (%s)", where ? where : "", where ? ": " : "", name, list);
}

static const char *type_word(const hs_param_info *info) {
  switch (info->type) {
  case HS_PARAM_VEC2: return "a pair [a, b]";
  case HS_PARAM_POINTS: return "a list of pairs [[x, y], ...]";
  default: return "a scalar";
  }
}

/* Flattens a sequence of scalars (or of sequences of scalars) into "[a, b]" /
 * "[[a, b], [c, d]]" text for hs_param_parse. Returns false if it is anything else. */
static bool sequence_text(struct fy_node *seq, int depth, char *buf, size_t n, size_t *used) {
  void *it = NULL;
  struct fy_node *item;
  bool first = true;
#define PUT(s, len)                                                                           \
  do {                                                                                        \
    if (*used + (len) + 1 >= n) return false;                                                \
    memcpy(buf + *used, (s), (len));                                                          \
    *used += (len);                                                                           \
    buf[*used] = '\0';                                                                        \
  } while (0)
  PUT("[", 1u);
  while ((item = fy_node_sequence_iterate(seq, &it)) != NULL) {
    if (!first) PUT(", ", 2u);
    first = false;
    if (fy_node_is_scalar(item)) {
      size_t len;
      const char *s = fy_node_get_scalar(item, &len);
      if (!s) return false;
      PUT(s, len);
    } else if (fy_node_is_sequence(item) && depth == 0) {
      if (!sequence_text(item, 1, buf, n, used)) return false;
    } else {
      return false;
    }
  }
  PUT("]", 1u);
#undef PUT
  return true;
}

static int apply_leaf(const reader *r, struct fy_node *key, struct fy_node *val,
                      const char *path) {
  const hs_param_info *info = hs_param_find(path);
  char where[KEY_MAX + 64];
  where_text(r, key, where, sizeof where);
  if (!info) {
    if (is_group(path))
      return hs_error_set(r->err, HS_EINVAL, "%s: '%s' is a group of keys: expected a mapping",
                          where, path);
    return unknown_key(r, key, path);
  }
  char text[VALUE_MAX];
  bool is_list = info->type == HS_PARAM_VEC2 || info->type == HS_PARAM_POINTS;
  if (val && fy_node_is_scalar(val) && !fy_node_is_alias(val)) {
    size_t len;
    const char *s = fy_node_get_scalar(val, &len);
    if (!s || len == 0)
      return hs_error_set(r->err, HS_EINVAL, "%s: %s: missing value", where, path);
    if (len >= sizeof text)
      return hs_error_set(r->err, HS_EINVAL, "%s: %s: value too long", where, path);
    memcpy(text, s, len);
    text[len] = '\0';
  } else if (val && fy_node_is_sequence(val)) {
    size_t used = 0;
    if (!is_list || !sequence_text(val, 0, text, sizeof text, &used))
      return hs_error_set(r->err, HS_EINVAL, "%s: %s: expected %s, got a sequence", where, path,
                          type_word(info));
  } else if (!val) {
    return hs_error_set(r->err, HS_EINVAL, "%s: %s: missing value", where, path);
  } else {
    return hs_error_set(r->err, HS_EINVAL, "%s: %s: expected %s, got a mapping", where, path,
                        type_word(info));
  }
  return hs_param_parse(r->p, info, text, where, r->err);
}

static int walk(const reader *r, struct fy_node *map, const char *prefix) {
  void *it = NULL;
  struct fy_node_pair *pair;
  while ((pair = fy_node_mapping_iterate(map, &it)) != NULL) {
    struct fy_node *key = fy_node_pair_key(pair);
    struct fy_node *val = fy_node_pair_value(pair);
    char where[KEY_MAX + 64];
    where_text(r, key, where, sizeof where);
    size_t klen = 0;
    const char *k = key && fy_node_is_scalar(key) ? fy_node_get_scalar(key, &klen) : NULL;
    if (!k || klen == 0)
      return hs_error_set(r->err, HS_EINVAL, "%s: keys must be plain names", where);
    char path[KEY_MAX];
    int w = snprintf(path, sizeof path, "%s%s%.*s", prefix, *prefix ? "." : "", (int)klen, k);
    if (w < 0 || (size_t)w >= sizeof path)
      return hs_error_set(r->err, HS_EINVAL, "%s: key too long", where);
    if (!*prefix && strcmp(path, "base") == 0) continue; /* applied before the walk */
    int rc;
    if (val && fy_node_is_mapping(val)) {
      const hs_param_info *info = hs_param_find(path);
      if (info)
        return hs_error_set(r->err, HS_EINVAL, "%s: %s: expected %s, got a mapping", where, path,
                            type_word(info));
      if (!is_group(path)) return unknown_key(r, key, path);
      rc = walk(r, val, path);
    } else {
      rc = apply_leaf(r, key, val, path);
    }
    if (rc) return rc;
  }
  return HS_OK;
}

static void diag_silent(struct fy_diag *diag, void *user, const char *buf, size_t len) {
  (void)diag;
  (void)user;
  (void)buf;
  (void)len;
}

/* Builds the document (*doc NULL for an empty stream); on a syntax error returns
 * HS_EPARSE with "name:line:col: message". */
static int parse_yaml(const char *text, size_t len, const char *name, struct fy_document **doc,
                      hs_error *err) {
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
  *doc = fy_document_build_from_string(&cfg, text, len);
  if (!*doc) {
    void *it = NULL;
    /* collected errors carry 1-based positions (node marks are 0-based) */
    struct fy_diag_error *e = fy_diag_errors_iterate(diag, &it);
    /* no error and no document: an empty stream (or only comments) */
    if (e)
      rc = hs_error_set(err, HS_EPARSE, "%s:%d:%d: YAML syntax error: %s", name, e->line,
                        e->column, e->msg ? e->msg : "?");
  }
  fy_diag_destroy(diag);
  return rc;
}

int hs_scenario_read_string(const char *text, const char *name, hs_experiment_params *p,
                            hs_error *err) {
  struct fy_document *doc;
  int rc = parse_yaml(text, strlen(text), name, &doc, err);
  if (rc || !doc) return rc;
  struct fy_node *root = fy_document_root(doc);
  reader r = {name, p, err};
  if (!root) goto done; /* an empty file: the defaults */
  if (!fy_node_is_mapping(root)) {
    rc = hs_error_set(err, HS_EINVAL, "%s: the top level must be a mapping of keys", name);
    goto done;
  }
  struct fy_node *base = fy_node_mapping_lookup_by_string(root, "base", FY_NT);
  if (base) {
    size_t len = 0;
    const char *s = fy_node_is_scalar(base) ? fy_node_get_scalar(base, &len) : NULL;
    char bname[128];
    if (!s || len == 0 || len >= sizeof bname) {
      rc = hs_error_set(err, HS_EINVAL, "%s: base: expected a preset name", name);
      goto done;
    }
    memcpy(bname, s, len);
    bname[len] = '\0';
    if (hs_experiment_preset(bname, p)) {
      char where[KEY_MAX + 64];
      where_text(&r, base, where, sizeof where);
      rc = unknown_preset(err, where, bname);
      goto done;
    }
  }
  rc = walk(&r, root, "");
done:
  fy_document_destroy(doc);
  return rc;
}

int hs_scenario_read_file(const char *path, hs_experiment_params *p, hs_error *err) {
  FILE *f = fopen(path, "rb");
  if (!f) return hs_error_set(err, HS_EIO, "%s: cannot open: %s", path, strerror(errno));
  size_t cap = 4096, len = 0;
  char *buf = malloc(cap);
  int rc = HS_OK;
  while (buf) {
    if (len + 1 >= cap) {
      char *nb = realloc(buf, cap *= 2);
      if (!nb) {
        free(buf);
        buf = NULL;
        break;
      }
      buf = nb;
    }
    size_t got = fread(buf + len, 1, cap - len - 1, f);
    len += got;
    if (got == 0) break;
  }
  if (!buf) rc = hs_error_set(err, HS_ENOMEM, "%s: out of memory", path);
  else if (ferror(f)) rc = hs_error_set(err, HS_EIO, "%s: read error: %s", path, strerror(errno));
  fclose(f);
  if (rc) {
    free(buf);
    return rc;
  }
  buf[len] = '\0';
  if (strlen(buf) != len) rc = hs_error_set(err, HS_EPARSE, "%s: contains a NUL byte", path);
  else rc = hs_scenario_read_string(buf, path, p, err);
  free(buf);
  return rc;
}

static bool looks_like_path(const char *arg) {
  size_t n = strlen(arg);
  if (strchr(arg, '/')) return true;
  if (n > 5 && strcmp(arg + n - 5, ".yaml") == 0) return true;
  if (n > 4 && strcmp(arg + n - 4, ".yml") == 0) return true;
  FILE *f = fopen(arg, "rb");
  if (f) fclose(f);
  return f != NULL;
}

int hs_scenario_resolve(const char *arg, hs_experiment_params *p, char *name_out,
                        size_t name_n, hs_error *err) {
  char dummy[8];
  if (!name_out) {
    name_out = dummy;
    name_n = sizeof dummy;
  }
  if (!arg || !*arg) {
    hs_experiment_params_default(p);
    snprintf(name_out, name_n, "default");
    return HS_OK;
  }
  if (looks_like_path(arg)) {
    hs_experiment_params_default(p);
    int rc = hs_scenario_read_file(arg, p, err);
    if (rc) return rc;
    const char *slash = strrchr(arg, '/');
    const char *base = slash ? slash + 1 : arg;
    const char *ext = strrchr(base, '.');
    size_t n = ext && ext != base ? (size_t)(ext - base) : strlen(base);
    snprintf(name_out, name_n, "%.*s", (int)n, base);
    return HS_OK;
  }
  if (hs_experiment_preset(arg, p)) return unknown_preset(err, NULL, arg);
  snprintf(name_out, name_n, "%s", arg);
  return HS_OK;
}

/* Number of leading dotted components two keys share, not counting the last one of
 * either (a leaf is never a group). */
static int shared_groups(const char *a, const char *b) {
  int n = 0;
  for (;;) {
    const char *da = strchr(a, '.'), *db = strchr(b, '.');
    if (!da || !db || da - a != db - b || strncmp(a, b, (size_t)(da - a)) != 0) return n;
    ++n;
    a = da + 1;
    b = db + 1;
  }
}

int hs_scenario_write(FILE *f, const hs_experiment_params *p, const char *title) {
  if (title) fprintf(f, "# %s\n", title);
  fprintf(f, "# hscara scenario: every key, SI units (the unit ends each key's name).\n"
             "# Comments: unit, valid range, description. A file may give any subset of the\n"
             "# keys, and 'base: NAME' to start from a preset instead of the default.\n");
  const char *prev = "";
  for (int i = 0; i < hs_param_count(); ++i) {
    const hs_param_info *info = hs_param_at(i);
    const char *key = info->key;
    int depth = shared_groups(prev, key);
    /* open the groups this key needs beyond the shared ones */
    const char *s = key;
    for (int d = 0; d < depth; ++d) s = strchr(s, '.') + 1;
    int level = depth;
    for (const char *dot; (dot = strchr(s, '.')) != NULL; s = dot + 1, ++level)
      fprintf(f, "%*s%.*s:\n", 2 * level, "", (int)(dot - s), s);
    char value[VALUE_MAX], range[160], line[VALUE_MAX + 200];
    hs_param_format(p, info, value, sizeof value);
    hs_param_range_text(info, range, sizeof range);
    int w = snprintf(line, sizeof line, "%*s%s: %s", 2 * level, "", s, value);
    int pad = w < 48 ? 48 - w : 1;
    /* unit, then range; names alone for enums and booleans */
    const int named = info->type == HS_PARAM_ENUM || info->type == HS_PARAM_BOOL;
    fprintf(f, "%s%*s# %s%s%s: %s\n", line, pad, "", named ? "" : info->unit,
            named ? "" : " ", range, info->doc);
    prev = key;
  }
  return ferror(f) ? HS_EIO : HS_OK;
}
