/* Scenario files: YAML -> hs_experiment_params through the registry, and back.
 *
 * libyaml's event parser (not its document loader) feeds a small tree built here, so
 * that every limit is this file's: input size, nodes counted after alias expansion,
 * nesting depth, anchors, one document, no NUL. libyaml checks the encoding (UTF-8 or
 * UTF-16, no control characters) and the syntax, and never expands an alias itself: an
 * alias is one node here whose weight is the size of what it stands for, so a "billion
 * laughs" file is refused when it is read, before anything is expanded.
 *
 * Everything is linear in the input's size: each event adds one node; each key is looked
 * up once in the registry (a table of constant size); duplicate keys are found through a
 * flag per registry key and a short list of sections, never by comparing keys pairwise. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <yaml.h>

#include "hscara/io.h"

#define KEY_MAX 160
#define VALUE_MAX 2048
/* sections a file may open (the registry has ~40): a list searched linearly */
#define SECTIONS_MAX 128

void hs_scenario_options_default(hs_scenario_options *opt) {
  opt->max_bytes = (size_t)1 << 20;
  opt->max_nodes = 50000;
  opt->max_depth = 32;
  opt->max_anchors = 256;
  opt->wait_s = 10.0;
  opt->migrations = hs_param_migrations();
}

/* ------------------------------------------------------------------ the tree */

enum { N_SCALAR, N_SEQ, N_MAP, N_ALIAS };

typedef struct node {
  int type;
  int line, col;   /* 1-based position of the node's first character */
  int end;         /* one past the node's last descendant (pre-order) */
  int target;      /* N_ALIAS: the anchored node */
  long weight;     /* nodes this one stands for once aliases are expanded */
  size_t off, len; /* N_SCALAR: the value in the text arena, NUL-terminated there */
} node;

typedef struct anchor {
  size_t off, len; /* name in the arena */
  int node;
} anchor;

typedef struct tree {
  node *v;
  int n, cap;
  char *text;
  size_t tlen, tcap;
  anchor *anchors;
  int nanchors;
} tree;

/* An open collection while the tree is built. */
typedef struct open_node {
  int index;
  size_t anchor_off, anchor_len; /* anchor_len 0: none */
} open_node;

typedef struct builder {
  tree *t;
  const hs_scenario_options *opt;
  const char *name;
  hs_error *err;
  open_node *stack;
  int depth;
  long expanded; /* nodes of the document with every alias expanded */
} builder;

static void tree_free(tree *t) {
  free(t->v);
  free(t->text);
  free(t->anchors);
}

/* Copies len bytes into the arena (NUL-terminated); *off receives their place. */
static int arena_put(builder *b, const unsigned char *s, size_t len, size_t *off) {
  tree *t = b->t;
  if (t->tlen + len + 1 > t->tcap) {
    size_t cap = t->tcap ? t->tcap : 1024;
    while (cap < t->tlen + len + 1) cap *= 2;
    char *nt = realloc(t->text, cap);
    if (!nt) return hs_error_set(b->err, HS_ENOMEM, "%s: out of memory", b->name);
    t->text = nt;
    t->tcap = cap;
  }
  if (len) memcpy(t->text + t->tlen, s, len);
  t->text[t->tlen + len] = '\0';
  *off = t->tlen;
  t->tlen += len + 1;
  return HS_OK;
}

static int add_node(builder *b, int type, const yaml_mark_t *mark, long weight) {
  tree *t = b->t;
  if (t->n >= b->opt->max_nodes)
    return hs_error_set(b->err, HS_EPARSE, "%s:%d:%d: more than %d YAML nodes: a scenario file "
                        "is limited to %d", b->name, (int)mark->line + 1, (int)mark->column + 1,
                        b->opt->max_nodes, b->opt->max_nodes);
  b->expanded += weight;
  if (b->expanded > b->opt->max_nodes)
    return hs_error_set(b->err, HS_EPARSE, "%s:%d:%d: aliases expand to more than %d YAML "
                        "nodes: a scenario file is limited to %d", b->name,
                        (int)mark->line + 1, (int)mark->column + 1, b->opt->max_nodes,
                        b->opt->max_nodes);
  if (t->n == t->cap) {
    int cap = t->cap ? 2 * t->cap : 256;
    node *nv = realloc(t->v, sizeof *nv * (size_t)cap);
    if (!nv) return hs_error_set(b->err, HS_ENOMEM, "%s: out of memory", b->name);
    t->v = nv;
    t->cap = cap;
  }
  node *nd = &t->v[t->n];
  memset(nd, 0, sizeof *nd);
  nd->type = type;
  nd->line = (int)mark->line + 1;
  nd->col = (int)mark->column + 1;
  nd->end = t->n + 1;
  nd->target = -1;
  nd->weight = weight;
  /* the enclosing collections grow by what this node stands for */
  for (int d = 0; d < b->depth; ++d) t->v[b->stack[d].index].weight += weight;
  return t->n++;
}

/* Registers the anchor whose name is already in the arena at off (never a pointer into
 * the arena: the next arena_put may move it). */
static int add_anchor(builder *b, size_t off, size_t len, int index, const yaml_mark_t *mark) {
  tree *t = b->t;
  if (t->nanchors >= b->opt->max_anchors)
    return hs_error_set(b->err, HS_EPARSE, "%s:%d:%d: more than %d anchors (&name)", b->name,
                        (int)mark->line + 1, (int)mark->column + 1, b->opt->max_anchors);
  if (!t->anchors) {
    t->anchors = malloc(sizeof *t->anchors * (size_t)b->opt->max_anchors);
    if (!t->anchors) return hs_error_set(b->err, HS_ENOMEM, "%s: out of memory", b->name);
  }
  anchor *a = &t->anchors[t->nanchors++];
  a->off = off;
  a->len = len;
  a->node = index;
  return HS_OK;
}

/* The latest complete node anchored as name (YAML lets an anchor be redefined; an alias
 * means the definition before it). Anchors are few (max_anchors): a linear search. */
static int find_anchor(const tree *t, const char *name) {
  for (int i = t->nanchors - 1; i >= 0; --i)
    if (strcmp(t->text + t->anchors[i].off, name) == 0) return t->anchors[i].node;
  return -1;
}

/* 1-based line and column of byte offset in text (columns in bytes). */
static void line_col_at(const char *text, size_t len, size_t offset, int *line, int *col) {
  *line = 1;
  *col = 1;
  for (size_t i = 0; i < offset && i < len; ++i) {
    if (text[i] == '\n') {
      ++*line;
      *col = 1;
    } else {
      ++*col;
    }
  }
}

/* Every failed parse is an error with a message, whether or not libyaml gave one: a
 * parse that stops is never taken for an empty file. */
static int parse_error(const yaml_parser_t *ps, const char *text, size_t len, const char *name,
                       hs_error *err) {
  const char *problem = ps->problem ? ps->problem : "the parser stopped without a reason";
  switch (ps->error) {
  case YAML_MEMORY_ERROR:
    return hs_error_set(err, HS_ENOMEM, "%s: out of memory while reading the YAML", name);
  case YAML_READER_ERROR: {
    int line, col;
    line_col_at(text, len, ps->problem_offset, &line, &col);
    if (ps->problem_value >= 0)
      return hs_error_set(err, HS_EPARSE, "%s:%d:%d: not valid UTF-8 text: %s (byte 0x%02X)",
                          name, line, col, problem, (unsigned)ps->problem_value & 0xFFu);
    return hs_error_set(err, HS_EPARSE, "%s:%d:%d: not valid UTF-8 text: %s", name, line, col,
                        problem);
  }
  default:
    /* libyaml calls a '\\' that is the file's last byte an "unknown escape character": the
     * real trouble is that the string never ends */
    if (ps->context && strstr(ps->context, "quoted scalar") && ps->problem_mark.index + 1 >= len)
      return hs_error_set(err, HS_EPARSE, "%s:%d:%d: YAML syntax error: the file ends inside "
                          "the quoted string begun at %d:%d (no closing quote%s)", name,
                          (int)ps->problem_mark.line + 1, (int)ps->problem_mark.column + 1,
                          (int)ps->context_mark.line + 1, (int)ps->context_mark.column + 1,
                          len && text[len - 1] == '\\' ? ", and a '\\' with nothing to escape" : "");
    if (ps->context)
      return hs_error_set(err, HS_EPARSE, "%s:%d:%d: YAML syntax error: %s %s (from %d:%d)",
                          name, (int)ps->problem_mark.line + 1, (int)ps->problem_mark.column + 1,
                          problem, ps->context, (int)ps->context_mark.line + 1,
                          (int)ps->context_mark.column + 1);
    return hs_error_set(err, HS_EPARSE, "%s:%d:%d: YAML syntax error: %s", name,
                        (int)ps->problem_mark.line + 1, (int)ps->problem_mark.column + 1, problem);
  }
}

static int on_event(builder *b, const yaml_event_t *ev, int *docs) {
  tree *t = b->t;
  const yaml_mark_t *mark = &ev->start_mark;
  int idx, rc;
  switch (ev->type) {
  case YAML_DOCUMENT_START_EVENT:
    if (++*docs > 1)
      return hs_error_set(b->err, HS_EPARSE, "%s:%d:%d: a second YAML document: a scenario "
                          "file is one document (remove the '---' and what follows, or split "
                          "the file)", b->name, (int)mark->line + 1, (int)mark->column + 1);
    return HS_OK;
  case YAML_ALIAS_EVENT: {
    const char *name = (const char *)ev->data.alias.anchor;
    int target = find_anchor(t, name);
    if (target < 0)
      return hs_error_set(b->err, HS_EPARSE, "%s:%d:%d: alias '*%s' names no anchor defined "
                          "before it", b->name, (int)mark->line + 1, (int)mark->column + 1, name);
    idx = add_node(b, N_ALIAS, mark, t->v[target].weight);
    if (idx < 0) return idx;
    t->v[idx].target = target;
    return HS_OK;
  }
  case YAML_SCALAR_EVENT: {
    const unsigned char *s = ev->data.scalar.value;
    size_t len = ev->data.scalar.length;
    if (memchr(s, '\0', len))
      return hs_error_set(b->err, HS_EPARSE, "%s:%d:%d: a NUL character (\\0) in a key or "
                          "value", b->name, (int)mark->line + 1, (int)mark->column + 1);
    idx = add_node(b, N_SCALAR, mark, 1);
    if (idx < 0) return idx;
    if ((rc = arena_put(b, s, len, &t->v[idx].off)) != HS_OK) return rc;
    t->v[idx].len = len;
    if (ev->data.scalar.anchor) {
      size_t off, alen = strlen((const char *)ev->data.scalar.anchor);
      if ((rc = arena_put(b, ev->data.scalar.anchor, alen, &off)) != HS_OK) return rc;
      return add_anchor(b, off, alen, idx, mark);
    }
    return HS_OK;
  }
  case YAML_SEQUENCE_START_EVENT:
  case YAML_MAPPING_START_EVENT: {
    const yaml_char_t *an = ev->type == YAML_SEQUENCE_START_EVENT
                                ? ev->data.sequence_start.anchor
                                : ev->data.mapping_start.anchor;
    if (b->depth >= b->opt->max_depth)
      return hs_error_set(b->err, HS_EPARSE, "%s:%d:%d: nested deeper than %d levels",
                          b->name, (int)mark->line + 1, (int)mark->column + 1,
                          b->opt->max_depth);
    idx = add_node(b, ev->type == YAML_SEQUENCE_START_EVENT ? N_SEQ : N_MAP, mark, 1);
    if (idx < 0) return idx;
    open_node *o = &b->stack[b->depth++];
    o->index = idx;
    o->anchor_len = 0;
    /* the anchor becomes usable when its node is complete: an alias inside it (a cycle)
     * finds no anchor */
    if (an) {
      o->anchor_len = strlen((const char *)an);
      if ((rc = arena_put(b, an, o->anchor_len, &o->anchor_off)) != HS_OK) return rc;
    }
    return HS_OK;
  }
  case YAML_SEQUENCE_END_EVENT:
  case YAML_MAPPING_END_EVENT: {
    if (b->depth == 0) return HS_OK; /* libyaml never sends an unmatched end */
    open_node *o = &b->stack[--b->depth];
    t->v[o->index].end = t->n;
    if (o->anchor_len) return add_anchor(b, o->anchor_off, o->anchor_len, o->index, mark);
    return HS_OK;
  }
  default: return HS_OK; /* stream start/end, document end, no event */
  }
}

/* Builds the tree of text[0..len) (t->n == 0 for an empty stream). */
static int build_tree(const char *text, size_t len, const char *name,
                      const hs_scenario_options *opt, tree *t, hs_error *err) {
  memset(t, 0, sizeof *t);
  builder b = {t, opt, name, err, NULL, 0, 0};
  b.stack = malloc(sizeof *b.stack * (size_t)(opt->max_depth > 0 ? opt->max_depth : 1));
  yaml_parser_t ps;
  if (!b.stack || !yaml_parser_initialize(&ps)) {
    free(b.stack);
    return hs_error_set(err, HS_ENOMEM, "%s: out of memory", name);
  }
  yaml_parser_set_input_string(&ps, (const unsigned char *)text, len);
  int rc = HS_OK, docs = 0;
  for (bool done = false; !done && rc == HS_OK;) {
    yaml_event_t ev;
    if (!yaml_parser_parse(&ps, &ev)) {
      rc = parse_error(&ps, text, len, name, err);
      break;
    }
    done = ev.type == YAML_STREAM_END_EVENT;
    rc = on_event(&b, &ev, &docs);
    yaml_event_delete(&ev);
  }
  yaml_parser_delete(&ps);
  free(b.stack);
  return rc;
}

/* ------------------------------------------------------------------ the walk */

typedef struct section_seen {
  char path[KEY_MAX];
  int line;
} section_seen;

typedef struct reader {
  const char *name; /* file name for messages */
  const tree *t;
  const hs_scenario_options *opt;
  hs_experiment_params *p;
  hs_error *err;
  int format;       /* the file's scenario format */
  int *key_line;    /* per registry key: line where the file set it, 0 if not yet */
  section_seen *sections;
  int nsections;
  bool apply;       /* false: the first pass, keys and duplicates; true: the values */
} reader;

static const node *resolve(const reader *r, int i) {
  const node *nd = &r->t->v[i];
  return nd->type == N_ALIAS ? &r->t->v[nd->target] : nd;
}

static const char *scalar(const reader *r, const node *nd) { return r->t->text + nd->off; }

static void where_text(const reader *r, const node *nd, char *buf, size_t n) {
  if (nd) snprintf(buf, n, "%s:%d:%d", r->name, nd->line, nd->col);
  else snprintf(buf, n, "%s", r->name);
}

static int registry_index(const hs_param_info *info) { return (int)(info - hs_param_at(0)); }

static int unknown_key(const reader *r, const node *key, const char *path) {
  char where[KEY_MAX + 64];
  where_text(r, key, where, sizeof where);
  const char *near = hs_param_nearest(path);
  return hs_error_set(r->err, HS_EINVAL, "%s: unknown key '%s'%s%s%s", where, path,
                      near ? " (did you mean '" : "", near ? near : "", near ? "'?)" : "");
}

static int duplicate(const reader *r, const node *key, const char *path, int first_line) {
  return hs_error_set(r->err, HS_EPARSE, "%s:%d:%d: YAML syntax error: duplicate key '%s' "
                      "(first on line %d)", r->name, key->line, key->col, path, first_line);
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

static const char *node_word(const node *nd) {
  return nd->type == N_MAP ? "a mapping" : nd->type == N_SEQ ? "a sequence" : "a scalar";
}

/* One pair [a, b] of numbers, element by element: out of seq, the node of a pair. */
static int read_pair(const reader *r, const hs_param_info *info, const node *seq, int seq_i,
                     int outer, double v[2]) {
  char where[KEY_MAX + 64], elem[32], point[16] = "";
  where_text(r, seq, where, sizeof where);
  if (outer >= 0) snprintf(point, sizeof point, "[%d]", outer);
  if (seq->type != N_SEQ)
    return hs_error_set(r->err, HS_EINVAL, "%s: %s%s: expected a pair [a, b] of numbers, got %s",
                        where, info->key, point, node_word(seq));
  int count = 0;
  for (int i = seq_i + 1; i < seq->end; i = r->t->v[i].end, ++count) {
    const node *e = resolve(r, i);
    where_text(r, &r->t->v[i], where, sizeof where);
    if (outer >= 0) snprintf(elem, sizeof elem, "[%d][%d]", outer, count);
    else snprintf(elem, sizeof elem, "[%d]", count);
    if (count >= 2) {
      count = 3; /* "more than 2" */
      break;
    }
    if (e->type != N_SCALAR)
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

static int apply_sequence(const reader *r, const hs_param_info *info, const node *seq) {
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
    const node *e = resolve(r, i);
    int rc = read_pair(r, info, e, (int)(e - r->t->v), count, pts[count]);
    if (rc) return rc;
  }
  return hs_param_store_pairs(r->p, info, (const double (*)[2])pts, count, where, r->err);
}

static int apply_leaf(const reader *r, const hs_param_info *info, const node *key,
                      const node *val, const char *path) {
  char where[KEY_MAX + 64];
  where_text(r, key, where, sizeof where);
  const bool is_list = info->type == HS_PARAM_VEC2 || info->type == HS_PARAM_POINTS;
  if (val->type == N_MAP)
    return hs_error_set(r->err, HS_EINVAL, "%s: %s: expected %s, got a mapping", where, path,
                        type_word(info));
  if (val->type == N_SEQ) {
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

/* A key the file sets: the registry's, or an older name the migration table maps to one. */
static int set_key(reader *r, const node *key, const node *val, const char *path) {
  const hs_param_info *info = hs_param_find(path);
  if (!info) {
    const hs_param_migration *m = hs_param_migration_find(r->opt->migrations, path);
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

static int open_section(reader *r, const node *key, const char *path) {
  if (r->apply) return HS_OK;
  for (int i = 0; i < r->nsections; ++i)
    if (strcmp(r->sections[i].path, path) == 0) return duplicate(r, key, path, r->sections[i].line);
  if (r->nsections < SECTIONS_MAX) {
    snprintf(r->sections[r->nsections].path, KEY_MAX, "%s", path);
    r->sections[r->nsections++].line = key->line;
  }
  return HS_OK;
}

static int walk(reader *r, const node *map, const char *prefix) {
  const node *v = r->t->v;
  const int map_i = (int)(map - v);
  for (int k = map_i + 1; k < map->end;) {
    const node *key = &v[k], *kres = resolve(r, k);
    const int val_i = key->end;
    const node *val = resolve(r, val_i);
    k = v[val_i].end;
    char where[KEY_MAX + 64];
    where_text(r, key, where, sizeof where);
    if (kres->type != N_SCALAR || kres->len == 0)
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
      if (val->type != N_MAP) return hs_param_section_error(r->err, where, path);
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
static const node *top_value(const reader *r, const char *key, const node **key_node,
                             const node **dup) {
  const node *v = r->t->v, *found = NULL;
  *dup = NULL;
  for (int k = 1; k < v[0].end;) {
    const node *kres = resolve(r, k);
    const int val_i = v[k].end;
    if (kres->type == N_SCALAR && strcmp(scalar(r, kres), key) == 0) {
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
  const node *key = NULL, *dup;
  const node *val = top_value(r, "format", &key, &dup);
  r->format = 0; /* no `format:` key: written before formats were numbered */
  if (!val) return HS_OK;
  if (dup) return duplicate(r, dup, "format", key->line);
  char where[KEY_MAX + 64];
  where_text(r, key, where, sizeof where);
  char *end = NULL;
  long f = val->type == N_SCALAR ? strtol(scalar(r, val), &end, 10) : -1;
  if (val->type != N_SCALAR || end == scalar(r, val) || *end || f < 0)
    return hs_error_set(r->err, HS_EINVAL, "%s: format: expected the scenario format number "
                        "(0 to %d)", where, HS_SCENARIO_FORMAT);
  if (f > HS_SCENARIO_FORMAT)
    return hs_error_set(r->err, HS_EINVAL, "%s: format: %ld is newer than this hscara reads "
                        "(formats 0 to %d): use a newer hscara", where, f, HS_SCENARIO_FORMAT);
  r->format = (int)f;
  return HS_OK;
}

static int read_base(reader *r) {
  const node *key = NULL, *dup;
  const node *val = top_value(r, "base", &key, &dup);
  if (!val) return HS_OK;
  if (dup) return duplicate(r, dup, "base", key->line);
  char where[KEY_MAX + 64];
  where_text(r, key, where, sizeof where);
  if (val->type != N_SCALAR || val->len == 0 || val->len >= 128)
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
  if (len > opt->max_bytes)
    return hs_error_set(err, HS_EIO, "%s: more than %zu bytes: a scenario is limited to %zu",
                        name, opt->max_bytes, opt->max_bytes);
  const char *nul = memchr(text, '\0', len);
  if (nul) {
    int line, col;
    line_col_at(text, len, (size_t)(nul - text), &line, &col);
    return hs_error_set(err, HS_EPARSE, "%s:%d:%d: a NUL byte: not a text file", name, line, col);
  }
  tree t;
  int rc = build_tree(text, len, name, opt, &t, err);
  if (rc || t.n == 0) { /* an empty stream, or only comments: the start values */
    tree_free(&t);
    return rc;
  }
  /* the file goes into a copy, so that a failure leaves *p as it was */
  hs_experiment_params *q = malloc(sizeof *q);
  reader r = {name, &t, opt, q, err, 0, NULL, NULL, 0, false};
  r.key_line = calloc((size_t)hs_param_count(), sizeof *r.key_line);
  r.sections = malloc(sizeof *r.sections * SECTIONS_MAX);
  if (!q || !r.key_line || !r.sections) {
    rc = hs_error_set(err, HS_ENOMEM, "%s: out of memory", name);
  } else if (t.v[0].type != N_MAP) {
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
  tree_free(&t);
  return rc;
}

int hs_scenario_read_string(const char *text, const char *name, hs_experiment_params *p,
                            hs_error *err) {
  return hs_scenario_read_buffer(text, strlen(text), name, NULL, p, err);
}

/* ------------------------------------------------------------------ reading input */

/* Reads all of fd, at most opt->max_bytes. A pipe is polled, so that one nobody writes to
 * (a FIFO without a writer: poll reports nothing until one opens it) is given up after
 * wait_s instead of blocking for ever. */
static int read_all(int fd, bool is_pipe, const char *name, const hs_scenario_options *opt,
                    char **out, size_t *out_len, hs_error *err) {
  size_t cap = 4096, len = 0;
  char *buf = malloc(cap);
  if (!buf) return hs_error_set(err, HS_ENOMEM, "%s: out of memory", name);
  const int wait_ms = opt->wait_s > 0 ? (int)(opt->wait_s * 1000.0 + 0.5) : 0;
  for (;;) {
    if (len == cap) {
      size_t ncap = cap * 2 > opt->max_bytes + 1 ? opt->max_bytes + 1 : cap * 2;
      char *nb = ncap > cap ? realloc(buf, ncap) : NULL;
      if (!nb) {
        free(buf);
        if (ncap <= cap)
          return hs_error_set(err, HS_EIO, "%s: more than %zu bytes: a scenario is limited "
                              "to %zu", name, opt->max_bytes, opt->max_bytes);
        return hs_error_set(err, HS_ENOMEM, "%s: out of memory", name);
      }
      buf = nb;
      cap = ncap;
    }
    if (is_pipe) {
      struct pollfd pfd = {fd, POLLIN, 0};
      int ready = poll(&pfd, 1, wait_ms);
      if (ready < 0 && errno == EINTR) continue;
      if (ready <= 0) {
        int e = errno;
        free(buf);
        if (ready < 0) return hs_error_set(err, HS_EIO, "%s: %s", name, strerror(e));
        return hs_error_set(err, HS_EIO, "%s: nothing to read for %g s (a pipe or FIFO that "
                            "no program writes to?)", name, opt->wait_s);
      }
    }
    ssize_t got = read(fd, buf + len, cap - len);
    if (got < 0 && (errno == EINTR || errno == EAGAIN)) continue;
    if (got < 0) {
      int e = errno;
      free(buf);
      return hs_error_set(err, HS_EIO, "%s: read error: %s", name, strerror(e));
    }
    if (got == 0) break;
    len += (size_t)got;
    if (len > opt->max_bytes) {
      free(buf);
      return hs_error_set(err, HS_EIO, "%s: more than %zu bytes: a scenario is limited to %zu",
                          name, opt->max_bytes, opt->max_bytes);
    }
  }
  *out = buf;
  *out_len = len;
  return HS_OK;
}

/* What st is, for a refusal; NULL if it can be read as a scenario. */
static const char *unreadable_kind(const struct stat *st) {
  if (S_ISDIR(st->st_mode)) return "a directory";
  if (S_ISCHR(st->st_mode) || S_ISBLK(st->st_mode)) return "a device";
  if (S_ISREG(st->st_mode) || S_ISFIFO(st->st_mode) || S_ISSOCK(st->st_mode)) return NULL;
  return "not a regular file";
}

int hs_scenario_read_file_opt(const char *path, const hs_scenario_options *opt,
                              hs_experiment_params *p, hs_error *err) {
  hs_scenario_options def;
  if (!opt) {
    hs_scenario_options_default(&def);
    opt = &def;
  }
  const bool is_stdin = strcmp(path, "-") == 0;
  const char *name = is_stdin ? "stdin" : path;
  struct stat st;
  const char *kind;
  /* a device is refused before it is opened: opening some has effects (a tape rewinds) */
  if (!is_stdin && stat(path, &st) == 0 && (kind = unreadable_kind(&st)) != NULL)
    return hs_error_set(err, HS_EIO, "%s: is %s, not a scenario file", name, kind);
  /* O_NONBLOCK: opening a FIFO for reading would otherwise wait for a writer */
  int fd = is_stdin ? STDIN_FILENO : open(path, O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
  if (fd < 0) return hs_error_set(err, HS_EIO, "%s: cannot open: %s", name, strerror(errno));
  int rc = HS_OK;
  if (fstat(fd, &st) != 0) {
    rc = hs_error_set(err, HS_EIO, "%s: cannot stat: %s", name, strerror(errno));
  } else if ((kind = unreadable_kind(&st)) != NULL) {
    rc = hs_error_set(err, HS_EIO, "%s: is %s, not a scenario file%s", name, kind,
                      is_stdin ? " (pipe one in: hscara params | hscara run -)" : "");
  } else if (S_ISREG(st.st_mode) && (unsigned long long)st.st_size > opt->max_bytes) {
    rc = hs_error_set(err, HS_EIO, "%s: %lld bytes: a scenario is limited to %zu", name,
                      (long long)st.st_size, opt->max_bytes);
  } else if (!is_stdin) {
    /* reads block again (poll does the waiting); stdin's flags are the caller's */
    int fl = fcntl(fd, F_GETFL);
    if (fl < 0 || fcntl(fd, F_SETFL, fl & ~O_NONBLOCK) < 0)
      rc = hs_error_set(err, HS_EIO, "%s: %s", name, strerror(errno));
  }
  char *buf = NULL;
  size_t len = 0;
  if (!rc) rc = read_all(fd, !S_ISREG(st.st_mode), name, opt, &buf, &len, err);
  if (!is_stdin) close(fd);
  if (rc) return rc;
  rc = hs_scenario_read_buffer(buf, len, name, opt, p, err);
  free(buf);
  return rc;
}

int hs_scenario_read_file(const char *path, hs_experiment_params *p, hs_error *err) {
  return hs_scenario_read_file_opt(path, NULL, p, err);
}

/* Whether arg names a file (without opening it: a FIFO would block). */
static bool looks_like_path(const char *arg) {
  size_t n = strlen(arg);
  if (strchr(arg, '/')) return true;
  if (n > 5 && strcmp(arg + n - 5, ".yaml") == 0) return true;
  if (n > 4 && strcmp(arg + n - 4, ".yml") == 0) return true;
  struct stat st;
  return stat(arg, &st) == 0;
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
  if (hs_experiment_preset(arg, p)) return unknown_preset(err, NULL, arg);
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

/* s as a YAML double-quoted string, in place ('"' and '\\' escaped; the registry admits
 * no control characters). Truncated if buf is too small, which a HS_PATH_MAX value
 * never makes it. */
static void quote(char *buf, size_t n) {
  char tmp[VALUE_MAX];
  size_t used = 0;
  tmp[used++] = '"';
  for (const char *c = buf; *c && used + 3 < sizeof tmp; ++c) {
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
