/* Scenario files: YAML -> hs_experiment_params through the registry, and back.
 *
 * The YAML is read into the bounded tree of yamltree.c (libyaml's event parser; limits on
 * size, nodes after alias expansion, depth, anchors; one document; no NUL), then walked
 * here against the registry.
 *
 * Everything is linear in the input's size: each key is looked up once in the registry (a
 * table of constant size); duplicate keys are found through a flag per registry key and a
 * short list of sections, never by comparing keys pairwise. */
#define _POSIX_C_SOURCE 200809L
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "hscara/io.h"
#include "../study/internal.h"
#include "scenario_node.h"
#include "yamltree.h"

#define KEY_MAX 160
#define VALUE_MAX 2048
/* sections a file may open (the registry has ~40): a list searched linearly */
#define SECTIONS_MAX 128

void hs_scenario_options_default(hs_scenario_options *opt) {
  hs_yt_limits lim;
  hs_yt_limits_default(&lim, "a scenario file", "a scenario");
  opt->max_bytes = lim.max_bytes;
  opt->max_nodes = lim.max_nodes;
  opt->max_depth = lim.max_depth;
  opt->max_anchors = lim.max_anchors;
  opt->wait_s = lim.wait_s;
  opt->migrations = hs_param_migrations();
}

/* The tree's limits from the scenario's options. */
static void scenario_limits(const hs_scenario_options *opt, hs_yt_limits *lim) {
  hs_yt_limits_default(lim, "a scenario file", "a scenario");
  lim->max_bytes = opt->max_bytes;
  lim->max_nodes = opt->max_nodes;
  lim->max_depth = opt->max_depth;
  lim->max_anchors = opt->max_anchors;
  lim->wait_s = opt->wait_s;
  lim->dash_is_stdin = true;
  lim->stdin_hint = " (pipe one in: hscara params | hscara run -)";
}

/* ------------------------------------------------------------------ the walk */

typedef struct section_seen {
  char path[KEY_MAX];
  int line;
} section_seen;

typedef struct reader {
  const char *name; /* file name for messages */
  const hs_yt_tree *t;
  const hs_scenario_options *opt;
  hs_experiment_params *p;
  hs_error *err;
  int format;       /* the file's scenario format */
  int *key_line;    /* per registry key: line where the file set it, 0 if not yet */
  section_seen *sections;
  int nsections;
  bool apply;       /* false: the first pass, keys and duplicates; true: the values */
} reader;

static const hs_yt_node *resolve(const reader *r, int i) { return hs_yt_resolve(r->t, &r->t->v[i]); }

static const char *scalar(const reader *r, const hs_yt_node *nd) { return r->t->text + nd->off; }

static void where_text(const reader *r, const hs_yt_node *nd, char *buf, size_t n) {
  hs_yt_where(r->name, nd, buf, n);
}

static int registry_index(const hs_param_info *info) { return (int)(info - hs_param_at(0)); }

static int unknown_key(const reader *r, const hs_yt_node *key, const char *path) {
  char where[KEY_MAX + 64];
  where_text(r, key, where, sizeof where);
  const char *near = hs_param_nearest(path);
  return hs_error_set(r->err, HS_EINVAL, "%s: unknown key '%s'%s%s%s", where, path,
                      near ? " (did you mean '" : "", near ? near : "", near ? "'?)" : "");
}

static int duplicate(const reader *r, const hs_yt_node *key, const char *path, int first_line) {
  return hs_yt_duplicate(r->err, r->name, key, path, first_line);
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
                      "name (%s, default)", where ? where : "", where ? ": " : "", name, list);
}

static const char *type_word(const hs_param_info *info) {
  switch (info->type) {
  case HS_PARAM_VEC2: return "a pair [a, b]";
  case HS_PARAM_POINTS: return "a list of pairs [[x, y], ...]";
  default: return "a scalar";
  }
}

static const char *node_word(const hs_yt_node *nd) {
  return nd->type == HS_YT_MAP ? "a mapping" : nd->type == HS_YT_SEQ ? "a sequence" : "a scalar";
}

/* One pair [a, b] of numbers, element by element: out of seq, the node of a pair. */
static int read_pair(const reader *r, const hs_param_info *info, const hs_yt_node *seq, int seq_i,
                     int outer, double v[2]) {
  char where[KEY_MAX + 64], elem[32], point[16] = "";
  where_text(r, seq, where, sizeof where);
  if (outer >= 0) snprintf(point, sizeof point, "[%d]", outer);
  if (seq->type != HS_YT_SEQ)
    return hs_error_set(r->err, HS_EINVAL, "%s: %s%s: expected a pair [a, b] of numbers, got %s",
                        where, info->key, point, node_word(seq));
  int count = 0;
  for (int i = seq_i + 1; i < seq->end; i = r->t->v[i].end, ++count) {
    const hs_yt_node *e = resolve(r, i);
    where_text(r, &r->t->v[i], where, sizeof where);
    if (outer >= 0) snprintf(elem, sizeof elem, "[%d][%d]", outer, count);
    else snprintf(elem, sizeof elem, "[%d]", count);
    if (count >= 2) {
      count = 3; /* "more than 2" */
      break;
    }
    if (e->type != HS_YT_SCALAR)
      return hs_error_set(r->err, HS_EINVAL, "%s: %s%s: expected a number, got %s", where,
                          info->key, elem, node_word(e));
    int rc = hs_param_parse_element(info, scalar(r, e), elem, where, &v[count], r->err);
    if (rc) return rc;
  }
  if (count != 2) {
    where_text(r, seq, where, sizeof where);
    char range[160];
    hs_param_range_text(info, range, sizeof range);
    const bool has_unit = strcmp(info->unit, "-") != 0;
    return hs_error_set(r->err, HS_EINVAL, "%s: %s%s: not a pair of numbers (%s%d element%s); "
                        "expected [a, b], each in %s%s%s", where, info->key, point,
                        count > 2 ? "more than " : "", count > 2 ? 2 : count,
                        count == 1 ? "" : "s", range, has_unit ? " " : "",
                        has_unit ? info->unit : "");
  }
  return HS_OK;
}

static int apply_sequence(const reader *r, const hs_param_info *info, const hs_yt_node *seq) {
  char where[KEY_MAX + 64];
  where_text(r, seq, where, sizeof where);
  const int seq_i = (int)(seq - r->t->v);
  if (info->type == HS_PARAM_VEC2) {
    double v[1][2];
    int rc = read_pair(r, info, seq, seq_i, -1, v[0]);
    return rc ? rc : hs_param_store_pairs(r->p, info, (const double (*)[2])v, 1, where, r->err);
  }
  double pts[64][2];
  const int cap = hs_param_points_capacity(info);
  int count = 0;
  for (int i = seq_i + 1; i < seq->end; i = r->t->v[i].end, ++count) {
    if (count >= cap || count >= 64)
      return hs_error_set(r->err, HS_EINVAL, "%s: %s: more than %d points", where, info->key,
                          cap);
    const hs_yt_node *e = resolve(r, i);
    int rc = read_pair(r, info, e, (int)(e - r->t->v), count, pts[count]);
    if (rc) return rc;
  }
  return hs_param_store_pairs(r->p, info, (const double (*)[2])pts, count, where, r->err);
}

static int apply_leaf(const reader *r, const hs_param_info *info, const hs_yt_node *key,
                      const hs_yt_node *val, const char *path) {
  char where[KEY_MAX + 64];
  where_text(r, key, where, sizeof where);
  const bool is_list = info->type == HS_PARAM_VEC2 || info->type == HS_PARAM_POINTS;
  if (val->type == HS_YT_MAP)
    return hs_error_set(r->err, HS_EINVAL, "%s: %s: expected %s, got a mapping", where, path,
                        type_word(info));
  if (val->type == HS_YT_SEQ) {
    if (!is_list)
      return hs_error_set(r->err, HS_EINVAL, "%s: %s: expected %s, got a sequence", where, path,
                          type_word(info));
    return apply_sequence(r, info, val);
  }
  if (val->len == 0 && info->type != HS_PARAM_STRING)
    return hs_error_set(r->err, HS_EINVAL, "%s: %s: missing value", where, path);
  if (is_list)
    return hs_error_set(r->err, HS_EINVAL, "%s: %s: expected %s, got the scalar '%.60s'", where,
                        path, type_word(info), scalar(r, val));
  return hs_param_parse(r->p, info, scalar(r, val), where, r->err);
}

int hs_scenario_apply_node(const hs_yt_tree *t, const char *name, const hs_param_info *info,
                           const hs_yt_node *key, const hs_yt_node *val, hs_experiment_params *p,
                           hs_error *err) {
  const reader r = {name, t, NULL, p, err, 0, NULL, NULL, 0, true};
  return apply_leaf(&r, info, key, hs_yt_resolve(t, val), info->key);
}

/* A key the file sets: the registry's, or an older name the migration table maps to one. */
static int set_key(reader *r, const hs_yt_node *key, const hs_yt_node *val, const char *path) {
  const hs_param_info *info = hs_param_find(path);
  if (!info) {
    const hs_param_migration *m = hs_param_migration_find(r->opt->migrations, path);
    if (!m && val->type == HS_YT_SCALAR) {
      /* a study's derived key, applied where it stands (keys after it override) */
      char where[KEY_MAX + 64];
      where_text(r, key, where, sizeof where);
      hs_experiment_params scratch = *r->p;
      int rc = hs_derived_key_set(r->apply ? r->p : &scratch, path, scalar(r, val), where,
                                  r->err);
      if (rc != 1) return rc;
    }
    if (!m) return unknown_key(r, key, path);
    char where[KEY_MAX + 64];
    where_text(r, key, where, sizeof where);
    /* a file older than the change keeps working; a newer one is told the new name */
    if (!m->new_key || r->format >= m->format || !(info = hs_param_find(m->new_key)))
      return hs_param_migration_error(r->err, where, m);
  }
  if (r->apply) return apply_leaf(r, info, key, val, info->key);
  int *line = &r->key_line[registry_index(info)];
  if (*line) return duplicate(r, key, info->key, *line);
  *line = key->line;
  return HS_OK;
}

static int open_section(reader *r, const hs_yt_node *key, const char *path) {
  if (r->apply) return HS_OK;
  for (int i = 0; i < r->nsections; ++i)
    if (strcmp(r->sections[i].path, path) == 0) return duplicate(r, key, path, r->sections[i].line);
  if (r->nsections < SECTIONS_MAX) {
    snprintf(r->sections[r->nsections].path, KEY_MAX, "%s", path);
    r->sections[r->nsections++].line = key->line;
  }
  return HS_OK;
}

static int walk(reader *r, const hs_yt_node *map, const char *prefix) {
  const hs_yt_node *v = r->t->v;
  const int map_i = (int)(map - v);
  for (int k = map_i + 1; k < map->end;) {
    const hs_yt_node *key = &v[k], *kres = resolve(r, k);
    const int val_i = key->end;
    const hs_yt_node *val = resolve(r, val_i);
    k = v[val_i].end;
    char where[KEY_MAX + 64];
    where_text(r, key, where, sizeof where);
    if (kres->type != HS_YT_SCALAR || kres->len == 0)
      return hs_error_set(r->err, HS_EINVAL, "%s: keys must be plain names", where);
    char path[KEY_MAX];
    int w = snprintf(path, sizeof path, "%s%s%s", prefix, *prefix ? "." : "", scalar(r, kres));
    if (w < 0 || (size_t)w >= sizeof path)
      return hs_error_set(r->err, HS_EINVAL, "%s: key too long", where);
    /* applied before the walk */
    if (!*prefix && (strcmp(path, "base") == 0 || strcmp(path, "format") == 0)) continue;
    int rc;
    if (hs_param_find(path)) {
      rc = set_key(r, key, val, path);
    } else if (hs_param_group_children(path, NULL, 0) > 0) {
      if (val->type != HS_YT_MAP) return hs_param_section_error(r->err, where, path);
      rc = open_section(r, key, path);
      if (!rc) rc = walk(r, val, path);
    } else {
      rc = set_key(r, key, val, path); /* a migrated key, or unknown */
    }
    if (rc) return rc;
  }
  return HS_OK;
}

/* The top-level scalar value of key (NULL if absent); *dup: it appears twice. */
static const hs_yt_node *top_value(const reader *r, const char *key, const hs_yt_node **key_node,
                             const hs_yt_node **dup) {
  const hs_yt_node *v = r->t->v, *found = NULL;
  *dup = NULL;
  for (int k = 1; k < v[0].end;) {
    const hs_yt_node *kres = resolve(r, k);
    const int val_i = v[k].end;
    if (kres->type == HS_YT_SCALAR && strcmp(scalar(r, kres), key) == 0) {
      if (found) {
        *dup = &v[k];
        return found;
      }
      found = resolve(r, val_i);
      *key_node = &v[k];
    }
    k = v[val_i].end;
  }
  return found;
}

static int read_format(reader *r) {
  const hs_yt_node *key = NULL, *dup;
  const hs_yt_node *val = top_value(r, "format", &key, &dup);
  r->format = 0; /* no `format:` key: written before formats were numbered */
  if (!val) return HS_OK;
  if (dup) return duplicate(r, dup, "format", key->line);
  char where[KEY_MAX + 64];
  where_text(r, key, where, sizeof where);
  char *end = NULL;
  long f = val->type == HS_YT_SCALAR ? strtol(scalar(r, val), &end, 10) : -1;
  if (val->type != HS_YT_SCALAR || end == scalar(r, val) || *end || f < 0)
    return hs_error_set(r->err, HS_EINVAL, "%s: format: expected the scenario format number "
                        "(0 to %d)", where, HS_SCENARIO_FORMAT);
  if (f > HS_SCENARIO_FORMAT)
    return hs_error_set(r->err, HS_EINVAL, "%s: format: %ld is newer than this hscara reads "
                        "(formats 0 to %d): use a newer hscara", where, f, HS_SCENARIO_FORMAT);
  r->format = (int)f;
  return HS_OK;
}

static int read_base(reader *r) {
  const hs_yt_node *key = NULL, *dup;
  const hs_yt_node *val = top_value(r, "base", &key, &dup);
  if (!val) return HS_OK;
  if (dup) return duplicate(r, dup, "base", key->line);
  char where[KEY_MAX + 64];
  where_text(r, key, where, sizeof where);
  if (val->type != HS_YT_SCALAR || val->len == 0 || val->len >= 128)
    return hs_error_set(r->err, HS_EINVAL, "%s: base: expected a preset name", where);
  if (hs_experiment_preset(scalar(r, val), r->p)) return unknown_preset(r->err, where, scalar(r, val));
  return HS_OK;
}

int hs_scenario_read_buffer(const char *text, size_t len, const char *name,
                            const hs_scenario_options *opt, hs_experiment_params *p,
                            hs_error *err) {
  hs_scenario_options def;
  if (!opt) {
    hs_scenario_options_default(&def);
    opt = &def;
  }
  hs_yt_limits lim;
  scenario_limits(opt, &lim);
  hs_yt_tree t;
  int rc = hs_yt_build(text, len, name, &lim, &t, err);
  if (rc || t.n == 0) { /* an empty stream, or only comments: the start values */
    hs_yt_free(&t);
    return rc;
  }
  /* the file goes into a copy, so that a failure leaves *p as it was */
  hs_experiment_params *q = malloc(sizeof *q);
  reader r = {name, &t, opt, q, err, 0, NULL, NULL, 0, false};
  r.key_line = calloc((size_t)hs_param_count(), sizeof *r.key_line);
  r.sections = malloc(sizeof *r.sections * SECTIONS_MAX);
  if (!q || !r.key_line || !r.sections) {
    rc = hs_error_set(err, HS_ENOMEM, "%s: out of memory", name);
  } else if (t.v[0].type != HS_YT_MAP) {
    rc = hs_error_set(err, HS_EINVAL, "%s: the top level must be a mapping of keys", name);
  } else {
    *q = *p;
    rc = read_format(&r);
    if (!rc) rc = read_base(&r);
    /* keys first (unknown, duplicate, migrated), so that a structural error is the one
     * reported, then the values */
    if (!rc) rc = walk(&r, &t.v[0], "");
    r.apply = true;
    if (!rc) rc = walk(&r, &t.v[0], "");
    if (!rc) *p = *q;
  }
  free(r.sections);
  free(r.key_line);
  free(q);
  hs_yt_free(&t);
  return rc;
}

int hs_scenario_read_string(const char *text, const char *name, hs_experiment_params *p,
                            hs_error *err) {
  return hs_scenario_read_buffer(text, strlen(text), name, NULL, p, err);
}

/* ------------------------------------------------------------------ reading input */

int hs_scenario_read_file_opt(const char *path, const hs_scenario_options *opt,
                              hs_experiment_params *p, hs_error *err) {
  hs_scenario_options def;
  if (!opt) {
    hs_scenario_options_default(&def);
    opt = &def;
  }
  hs_yt_limits lim;
  scenario_limits(opt, &lim);
  char *buf;
  size_t len;
  int rc = hs_yt_read_file(path, &lim, &buf, &len, err);
  if (rc) return rc;
  rc = hs_scenario_read_buffer(buf, len, strcmp(path, "-") == 0 ? "stdin" : path, opt, p, err);
  free(buf);
  return rc;
}

int hs_scenario_read_file(const char *path, hs_experiment_params *p, hs_error *err) {
  return hs_scenario_read_file_opt(path, NULL, p, err);
}

/* Whether arg names a file (without opening it: a FIFO would block): it contains '/',
 * ends in .yaml or .yml, or exists and is not a directory. A bare name that is a
 * directory (the record directory `run -o default` makes) is never a scenario file, so
 * `default` and every built-in name mean the same whatever the current directory holds. */
static bool looks_like_path(const char *arg) {
  size_t n = strlen(arg);
  if (strchr(arg, '/')) return true;
  if (n > 5 && strcmp(arg + n - 5, ".yaml") == 0) return true;
  if (n > 4 && strcmp(arg + n - 4, ".yml") == 0) return true;
  struct stat st;
  return stat(arg, &st) == 0 && !S_ISDIR(st.st_mode);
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
  if (strcmp(arg, "-") == 0) {
    hs_experiment_params_default(p);
    int rc = hs_scenario_read_file("-", p, err);
    if (rc) return rc;
    snprintf(name_out, name_n, "stdin");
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
  if (hs_experiment_preset(arg, p)) {
    struct stat st;
    if (stat(arg, &st) == 0 && S_ISDIR(st.st_mode))
      return hs_error_set(err, HS_EINVAL, "%s: is a directory, not a scenario file (nor a "
                          "built-in name: hscara list)", arg);
    return unknown_preset(err, NULL, arg);
  }
  snprintf(name_out, name_n, "%s", arg);
  return HS_OK;
}

/* ------------------------------------------------------------------ writing */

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

/* s as a YAML double-quoted string, in place ('"' and '\\' escaped, and the three
 * characters YAML reads as line breaks, U+0085, U+2028 and U+2029, as \N, \L and \P: raw,
 * a reader would fold them into a space; the registry admits no control characters).
 * Truncated if buf is too small, which a HS_PATH_MAX value never makes it. */
static void quote(char *buf, size_t n) {
  char tmp[VALUE_MAX];
  size_t used = 0;
  tmp[used++] = '"';
  for (const char *c = buf; *c && used + 3 < sizeof tmp; ++c) {
    const unsigned char u0 = (unsigned char)c[0], u1 = (unsigned char)c[1];
    const unsigned char u2 = u1 ? (unsigned char)c[2] : 0;
    if (u0 == 0xC2 && u1 == 0x85) { /* NEL */
      tmp[used++] = '\\';
      tmp[used++] = 'N';
      c += 1;
      continue;
    }
    if (u0 == 0xE2 && u1 == 0x80 && (u2 == 0xA8 || u2 == 0xA9)) { /* LS, PS */
      tmp[used++] = '\\';
      tmp[used++] = u2 == 0xA8 ? 'L' : 'P';
      c += 2;
      continue;
    }
    if (*c == '"' || *c == '\\') tmp[used++] = '\\';
    tmp[used++] = *c;
  }
  tmp[used++] = '"';
  tmp[used] = '\0';
  snprintf(buf, n, "%s", tmp);
}

int hs_scenario_write(FILE *f, const hs_experiment_params *p, const char *title) {
  if (title) fprintf(f, "# %s\n", title);
  fprintf(f, "# hscara scenario: every key, SI units (the unit ends each key's name).\n"
             "# Comments: unit, valid range, description. A file may give any subset of the\n"
             "# keys, and 'base: NAME' to start from a preset instead of the default.\n");
  char format[32];
  snprintf(format, sizeof format, "format: %d", HS_SCENARIO_FORMAT);
  fprintf(f, "%-48s# version of the keys' names (older files are migrated)\n", format);
  const char *prev = "";
  int belief_noted = 0;
  for (int i = 0; i < hs_param_count(); ++i) {
    const hs_param_info *info = hs_param_at(i);
    const char *key = info->key;
    if (hs_param_is_belief(info) && !belief_noted) {
      belief_noted = 1;
      fprintf(f, "  # model: what the controller believes of the robot (its planner, "
                 "feed-forward, observers,\n  # LQR, IK): cut_force_N (N; absent = "
                 "traj.cycle.cut_force_N) and plant.<key> for every numeric\n  # plant.<key> "
                 "(same unit and range). A key not given follows the plant.\n");
    }
    if (hs_param_is_unset(p, info)) continue;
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
    if (info->type == HS_PARAM_STRING) quote(value, sizeof value);
    int w = snprintf(line, sizeof line, "%*s%s: %s", 2 * level, "", s, value);
    int pad = w < 48 ? 48 - w : 1;
    /* unit, then range; names alone for enums, booleans and text */
    const int named = info->type == HS_PARAM_ENUM || info->type == HS_PARAM_BOOL ||
                      info->type == HS_PARAM_STRING;
    fprintf(f, "%s%*s# %s%s%s: %s\n", line, pad, "", named ? "" : info->unit,
            named ? "" : " ", range, info->doc);
    prev = key;
  }
  return ferror(f) ? HS_EIO : HS_OK;
}
