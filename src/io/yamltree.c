/* The bounded YAML tree (see yamltree.h): libyaml events -> a flat array of nodes, with
 * every limit checked as the events arrive, and the reading of files, pipes and stdin
 * with a size limit.
 *
 * Everything is linear in the input's size: each event adds one node, and each node adds
 * its weight to the collections that are open (at most max_depth of them). */
#define _POSIX_C_SOURCE 200809L
#include "yamltree.h"

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <yaml.h>

void hs_yt_limits_default(hs_yt_limits *lim, const char *file_word, const char *input_word) {
  lim->max_bytes = (size_t)1 << 20;
  lim->max_nodes = 50000;
  lim->max_depth = 32;
  lim->max_anchors = 256;
  lim->wait_s = 10.0;
  lim->file_word = file_word;
  lim->input_word = input_word;
  lim->dash_is_stdin = false;
  lim->stdin_hint = "";
}

/* ------------------------------------------------------------------ building */

/* An open collection while the tree is built. */
typedef struct open_node {
  int index;
  size_t anchor_off, anchor_len; /* anchor_len 0: none */
} open_node;

typedef struct builder {
  hs_yt_tree *t;
  const hs_yt_limits *lim;
  const char *name;
  hs_error *err;
  open_node *stack;
  int depth;
  long expanded; /* nodes of the document with every alias expanded */
} builder;

void hs_yt_free(hs_yt_tree *t) {
  free(t->v);
  free(t->text);
  free(t->anchors);
  memset(t, 0, sizeof *t);
}

/* Copies len bytes into the arena (NUL-terminated); *off receives their place. */
static int arena_put(builder *b, const unsigned char *s, size_t len, size_t *off) {
  hs_yt_tree *t = b->t;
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
  hs_yt_tree *t = b->t;
  if (t->n >= b->lim->max_nodes)
    return hs_error_set(b->err, HS_EPARSE, "%s:%d:%d: more than %d YAML nodes: %s is limited "
                        "to %d", b->name, (int)mark->line + 1, (int)mark->column + 1,
                        b->lim->max_nodes, b->lim->file_word, b->lim->max_nodes);
  b->expanded += weight;
  if (b->expanded > b->lim->max_nodes)
    return hs_error_set(b->err, HS_EPARSE, "%s:%d:%d: aliases expand to more than %d YAML "
                        "nodes: %s is limited to %d", b->name, (int)mark->line + 1,
                        (int)mark->column + 1, b->lim->max_nodes, b->lim->file_word,
                        b->lim->max_nodes);
  if (t->n == t->cap) {
    int cap = t->cap ? 2 * t->cap : 256;
    hs_yt_node *nv = realloc(t->v, sizeof *nv * (size_t)cap);
    if (!nv) return hs_error_set(b->err, HS_ENOMEM, "%s: out of memory", b->name);
    t->v = nv;
    t->cap = cap;
  }
  hs_yt_node *nd = &t->v[t->n];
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
  hs_yt_tree *t = b->t;
  if (t->nanchors >= b->lim->max_anchors)
    return hs_error_set(b->err, HS_EPARSE, "%s:%d:%d: more than %d anchors (&name)", b->name,
                        (int)mark->line + 1, (int)mark->column + 1, b->lim->max_anchors);
  if (!t->anchors) {
    t->anchors = malloc(sizeof *t->anchors * (size_t)b->lim->max_anchors);
    if (!t->anchors) return hs_error_set(b->err, HS_ENOMEM, "%s: out of memory", b->name);
  }
  hs_yt_anchor *a = &t->anchors[t->nanchors++];
  a->off = off;
  a->len = len;
  a->node = index;
  return HS_OK;
}

/* The latest complete node anchored as name (YAML lets an anchor be redefined; an alias
 * means the definition before it). Anchors are few (max_anchors): a linear search. */
static int find_anchor(const hs_yt_tree *t, const char *name) {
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
  hs_yt_tree *t = b->t;
  const yaml_mark_t *mark = &ev->start_mark;
  int idx, rc;
  switch (ev->type) {
  case YAML_DOCUMENT_START_EVENT:
    if (++*docs > 1)
      return hs_error_set(b->err, HS_EPARSE, "%s:%d:%d: a second YAML document: %s is one "
                          "document (remove the '---' and what follows, or split the file)",
                          b->name, (int)mark->line + 1, (int)mark->column + 1,
                          b->lim->file_word);
    return HS_OK;
  case YAML_ALIAS_EVENT: {
    const char *name = (const char *)ev->data.alias.anchor;
    int target = find_anchor(t, name);
    if (target < 0)
      return hs_error_set(b->err, HS_EPARSE, "%s:%d:%d: alias '*%s' names no anchor defined "
                          "before it", b->name, (int)mark->line + 1, (int)mark->column + 1, name);
    idx = add_node(b, HS_YT_ALIAS, mark, t->v[target].weight);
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
    idx = add_node(b, HS_YT_SCALAR, mark, 1);
    if (idx < 0) return idx;
    if ((rc = arena_put(b, s, len, &t->v[idx].off)) != HS_OK) return rc;
    t->v[idx].len = len;
    t->v[idx].plain = ev->data.scalar.style == YAML_PLAIN_SCALAR_STYLE;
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
    if (b->depth >= b->lim->max_depth)
      return hs_error_set(b->err, HS_EPARSE, "%s:%d:%d: nested deeper than %d levels",
                          b->name, (int)mark->line + 1, (int)mark->column + 1,
                          b->lim->max_depth);
    idx = add_node(b, ev->type == YAML_SEQUENCE_START_EVENT ? HS_YT_SEQ : HS_YT_MAP, mark, 1);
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

int hs_yt_build(const char *text, size_t len, const char *name, const hs_yt_limits *lim,
                hs_yt_tree *t, hs_error *err) {
  memset(t, 0, sizeof *t);
  if (len > lim->max_bytes)
    return hs_error_set(err, HS_EIO, "%s: more than %zu bytes: %s is limited to %zu", name,
                        lim->max_bytes, lim->input_word, lim->max_bytes);
  const char *nul = memchr(text, '\0', len);
  if (nul) {
    int line, col;
    line_col_at(text, len, (size_t)(nul - text), &line, &col);
    return hs_error_set(err, HS_EPARSE, "%s:%d:%d: a NUL byte: not a text file", name, line, col);
  }
  builder b = {t, lim, name, err, NULL, 0, 0};
  b.stack = malloc(sizeof *b.stack * (size_t)(lim->max_depth > 0 ? lim->max_depth : 1));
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
  if (rc) hs_yt_free(t);
  return rc;
}

/* ------------------------------------------------------------------ reading input */

/* The size-limit refusal of a stream or file. */
static int too_big(const char *name, const hs_yt_limits *lim, hs_error *err) {
  return hs_error_set(err, HS_EIO, "%s: more than %zu bytes: %s is limited to %zu", name,
                      lim->max_bytes, lim->input_word, lim->max_bytes);
}

/* Reads all of fd, at most lim->max_bytes. A pipe is polled, so that one nobody writes to
 * (a FIFO without a writer: poll reports nothing until one opens it) is given up after
 * wait_s instead of blocking for ever. */
static int read_all(int fd, bool is_pipe, const char *name, const hs_yt_limits *lim,
                    char **out, size_t *out_len, hs_error *err) {
  size_t cap = 4096, len = 0;
  char *buf = malloc(cap);
  if (!buf) return hs_error_set(err, HS_ENOMEM, "%s: out of memory", name);
  const int wait_ms = lim->wait_s > 0 ? (int)(lim->wait_s * 1000.0 + 0.5) : 0;
  for (;;) {
    if (len == cap) {
      size_t ncap = cap * 2 > lim->max_bytes + 1 ? lim->max_bytes + 1 : cap * 2;
      char *nb = ncap > cap ? realloc(buf, ncap) : NULL;
      if (!nb) {
        free(buf);
        if (ncap <= cap) return too_big(name, lim, err);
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
                            "no program writes to?)", name, lim->wait_s);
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
    if (len > lim->max_bytes) {
      free(buf);
      return too_big(name, lim, err);
    }
  }
  /* room for the NUL: len < cap unless len == cap == max_bytes + 1, refused above */
  if (len == cap) {
    char *nb = realloc(buf, cap + 1);
    if (!nb) {
      free(buf);
      return hs_error_set(err, HS_ENOMEM, "%s: out of memory", name);
    }
    buf = nb;
  }
  buf[len] = '\0';
  *out = buf;
  *out_len = len;
  return HS_OK;
}

/* What st is, for a refusal; NULL if it can be read. */
static const char *unreadable_kind(const struct stat *st) {
  if (S_ISDIR(st->st_mode)) return "a directory";
  if (S_ISCHR(st->st_mode) || S_ISBLK(st->st_mode)) return "a device";
  if (S_ISREG(st->st_mode) || S_ISFIFO(st->st_mode) || S_ISSOCK(st->st_mode)) return NULL;
  return "not a regular file";
}

int hs_yt_refuse_special(const char *path, const char *file_word, hs_error *err) {
  struct stat st;
  const char *kind;
  /* before it is opened: opening some devices has effects (a tape rewinds) */
  if (stat(path, &st) == 0 && (kind = unreadable_kind(&st)) != NULL)
    return hs_error_set(err, HS_EIO, "%s: is %s, not %s", path, kind, file_word);
  return HS_OK;
}

int hs_yt_read_file(const char *path, const hs_yt_limits *lim, char **text, size_t *len,
                    hs_error *err) {
  *text = NULL;
  *len = 0;
  const bool is_stdin = lim->dash_is_stdin && strcmp(path, "-") == 0;
  const char *name = is_stdin ? "stdin" : path;
  struct stat st;
  const char *kind;
  int rc = is_stdin ? HS_OK : hs_yt_refuse_special(path, lim->file_word, err);
  if (rc) return rc;
  /* O_NONBLOCK: opening a FIFO for reading would otherwise wait for a writer */
  int fd = is_stdin ? STDIN_FILENO : open(path, O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
  if (fd < 0) return hs_error_set(err, HS_EIO, "%s: cannot open: %s", name, strerror(errno));
  if (fstat(fd, &st) != 0) {
    rc = hs_error_set(err, HS_EIO, "%s: cannot stat: %s", name, strerror(errno));
  } else if ((kind = unreadable_kind(&st)) != NULL) {
    rc = hs_error_set(err, HS_EIO, "%s: is %s, not %s%s", name, kind, lim->file_word,
                      is_stdin && lim->stdin_hint ? lim->stdin_hint : "");
  } else if (S_ISREG(st.st_mode) && (unsigned long long)st.st_size > lim->max_bytes) {
    rc = hs_error_set(err, HS_EIO, "%s: %lld bytes: %s is limited to %zu", name,
                      (long long)st.st_size, lim->input_word, lim->max_bytes);
  } else if (!is_stdin) {
    /* reads block again (poll does the waiting); stdin's flags are the caller's */
    int fl = fcntl(fd, F_GETFL);
    if (fl < 0 || fcntl(fd, F_SETFL, fl & ~O_NONBLOCK) < 0)
      rc = hs_error_set(err, HS_EIO, "%s: %s", name, strerror(errno));
  }
  if (!rc) rc = read_all(fd, !S_ISREG(st.st_mode), name, lim, text, len, err);
  if (!is_stdin) close(fd);
  return rc;
}

/* ------------------------------------------------------------------ walking */

const hs_yt_node *hs_yt_root(const hs_yt_tree *t) { return t->n > 0 ? &t->v[0] : NULL; }

const hs_yt_node *hs_yt_resolve(const hs_yt_tree *t, const hs_yt_node *n) {
  return n && n->type == HS_YT_ALIAS ? &t->v[n->target] : n;
}

int hs_yt_type(const hs_yt_tree *t, const hs_yt_node *n) {
  return n ? hs_yt_resolve(t, n)->type : -1;
}

const char *hs_yt_scalar(const hs_yt_tree *t, const hs_yt_node *n, size_t *len) {
  n = hs_yt_resolve(t, n);
  if (!n || n->type != HS_YT_SCALAR) return NULL;
  if (len) *len = n->len;
  return t->text + n->off;
}

const hs_yt_node *hs_yt_first(const hs_yt_tree *t, const hs_yt_node *coll) {
  coll = hs_yt_resolve(t, coll);
  if (!coll || coll->type == HS_YT_SCALAR) return NULL;
  const int i = (int)(coll - t->v) + 1;
  return i < coll->end ? &t->v[i] : NULL;
}

const hs_yt_node *hs_yt_next(const hs_yt_tree *t, const hs_yt_node *coll,
                             const hs_yt_node *child) {
  coll = hs_yt_resolve(t, coll);
  return child && child->end < coll->end ? &t->v[child->end] : NULL;
}

const hs_yt_node *hs_yt_value(const hs_yt_tree *t, const hs_yt_node *k) { return &t->v[k->end]; }

int hs_yt_count(const hs_yt_tree *t, const hs_yt_node *coll) {
  int n = 0;
  for (const hs_yt_node *c = hs_yt_first(t, coll); c; c = hs_yt_next(t, coll, c)) ++n;
  return hs_yt_type(t, coll) == HS_YT_MAP ? n / 2 : n;
}

const hs_yt_node *hs_yt_get(const hs_yt_tree *t, const hs_yt_node *map, const char *key,
                            const hs_yt_node **key_node) {
  if (key_node) *key_node = NULL;
  if (hs_yt_type(t, map) != HS_YT_MAP) return NULL;
  for (const hs_yt_node *k = hs_yt_first(t, map); k; k = hs_yt_next(t, map, hs_yt_value(t, k))) {
    const char *s = hs_yt_scalar(t, k, NULL);
    if (s && strcmp(s, key) == 0) {
      if (key_node) *key_node = k;
      return hs_yt_value(t, k);
    }
  }
  return NULL;
}

void hs_yt_where(const char *name, const hs_yt_node *n, char *buf, size_t cap) {
  if (n) snprintf(buf, cap, "%s:%d:%d", name, n->line, n->col);
  else snprintf(buf, cap, "%s", name);
}

int hs_yt_duplicate(hs_error *err, const char *name, const hs_yt_node *key, const char *what,
                    int first_line) {
  return hs_error_set(err, HS_EPARSE, "%s:%d:%d: YAML syntax error: duplicate key '%s' "
                      "(first on line %d)", name, key->line, key->col, what, first_line);
}

/* A key of one mapping, for sorting: by text, then by place. */
typedef struct key_ref {
  const char *s;
  int index;
} key_ref;

static int key_ref_cmp(const void *a, const void *b) {
  const key_ref *x = a, *y = b;
  int c = strcmp(x->s, y->s);
  return c ? c : (x->index > y->index) - (x->index < y->index);
}

int hs_yt_check_unique_keys(const hs_yt_tree *t, const char *name, hs_error *err) {
  /* the keys of each mapping sorted: equal keys are neighbours; the earliest second
   * occurrence over the whole file is the one reported */
  key_ref *keys = malloc(sizeof *keys * (size_t)(t->n > 0 ? t->n : 1));
  if (!keys) return hs_error_set(err, HS_ENOMEM, "%s: out of memory", name);
  int dup = -1, first = -1;
  for (int m = 0; m < t->n; ++m) {
    const hs_yt_node *map = &t->v[m];
    if (map->type != HS_YT_MAP) continue;
    size_t nk = 0;
    for (const hs_yt_node *k = hs_yt_first(t, map); k; k = hs_yt_next(t, map, hs_yt_value(t, k))) {
      const char *s = hs_yt_scalar(t, k, NULL);
      if (s) keys[nk++] = (key_ref){s, (int)(k - t->v)};
    }
    qsort(keys, nk, sizeof *keys, key_ref_cmp);
    for (size_t i = 1; i < nk; ++i)
      if (strcmp(keys[i].s, keys[i - 1].s) == 0 && (dup < 0 || keys[i].index < dup)) {
        dup = keys[i].index;
        /* the group's first member: the earliest of the equal run */
        size_t j = i - 1;
        while (j > 0 && strcmp(keys[j - 1].s, keys[i].s) == 0) --j;
        first = keys[j].index;
      }
  }
  int rc = HS_OK;
  if (dup >= 0) {
    size_t len;
    const char *s = hs_yt_scalar(t, &t->v[dup], &len);
    rc = hs_yt_duplicate(err, name, &t->v[dup], s, t->v[first].line);
  }
  free(keys);
  return rc;
}
