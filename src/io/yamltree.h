/* The bounded YAML tree: the one YAML reader of hscara (scenario files, study files).
 * Private to the library (src/io, src/study); not installed.
 *
 * libyaml's event parser (not its document loader) feeds a flat tree built here, so that
 * every limit is hscara's own: input size, nodes counted after alias expansion, nesting
 * depth, anchors, one document, no NUL. libyaml checks the encoding (UTF-8 or UTF-16, no
 * control characters) and the syntax, and never expands an alias itself: an alias is one
 * node here that refers to its anchored node and weighs what that node stands for, so a
 * "billion laughs" file is refused while it is read, before anything is expanded, and
 * walking the tree never expands anything either (an alias is followed, not copied).
 *
 * The tree is an array of nodes in document order (pre-order): a collection's children
 * follow it, and node.end is one past its last descendant, so the next sibling of node i
 * is node v[i].end. A mapping's children alternate key, value. Every failure is an error
 * with a message "NAME:LINE:COL: ..." (or "NAME: ..." where there is no position); a
 * parse that stops is never taken for an empty file. */
#ifndef HSCARA_IO_YAMLTREE_H
#define HSCARA_IO_YAMLTREE_H

#include <stdbool.h>
#include <stddef.h>

#include "hscara/common.h"

enum { HS_YT_SCALAR, HS_YT_SEQ, HS_YT_MAP, HS_YT_ALIAS };

typedef struct hs_yt_node {
  int type;        /* HS_YT_* */
  int line, col;   /* 1-based position of the node's first character (columns in bytes) */
  int end;         /* one past the node's last descendant (pre-order) */
  int target;      /* HS_YT_ALIAS: index of the anchored node; -1 otherwise */
  bool plain;      /* HS_YT_SCALAR: written as is (no quotes, no | or >) */
  long weight;     /* nodes this one stands for once aliases are expanded */
  size_t off, len; /* HS_YT_SCALAR: the text in the tree's arena, NUL-terminated there */
} hs_yt_node;

typedef struct hs_yt_anchor {
  size_t off, len; /* name in the arena */
  int node;
} hs_yt_anchor;

typedef struct hs_yt_tree {
  hs_yt_node *v; /* v[0] is the document's root; n == 0: an empty stream */
  int n, cap;
  char *text; /* arena: scalars and anchor names */
  size_t tlen, tcap;
  hs_yt_anchor *anchors;
  int nanchors;
} hs_yt_tree;

/* What an input may be; beyond it, it is refused naming the limit. The two phrases name
 * the kind of input in messages: file_word "a scenario file" ("... a scenario file is
 * limited to 50000", "is a device, not a scenario file"), input_word "a scenario" (the
 * size limit: "a scenario is limited to 1048576"). */
typedef struct hs_yt_limits {
  size_t max_bytes;       /* input size: files, pipes and stdin alike */
  int max_nodes;          /* nodes, counting every node reached through an alias */
  int max_depth;          /* nesting of mappings and sequences */
  int max_anchors;        /* &anchor definitions */
  double wait_s;          /* pipe, FIFO or stdin: longest wait for the next byte, s */
  const char *file_word;  /* "a scenario file" */
  const char *input_word; /* "a scenario" */
  bool dash_is_stdin;     /* path "-" is the standard input (named "stdin") */
  const char *stdin_hint; /* added when stdin is not readable, e.g. " (pipe one in: ...)" */
} hs_yt_limits;

/* The defaults: 1 MiB, 50,000 nodes, depth 32, 256 anchors, 10 s; "-" is a file name. */
void hs_yt_limits_default(hs_yt_limits *lim, const char *file_word, const char *input_word);

/* Builds the tree of text[0..len): the size limit, a NUL byte, the YAML, the limits, one
 * document. On success t->n == 0 for a stream with no document (empty, or comments); on
 * failure *t is empty and err says why. name stands for the input in messages. */
int hs_yt_build(const char *text, size_t len, const char *name, const hs_yt_limits *lim,
                hs_yt_tree *t, hs_error *err);
void hs_yt_free(hs_yt_tree *t);

/* Refuses (HS_EIO, "PATH: is a device, not FILE_WORD") a directory or a device without
 * opening it; HS_OK for anything else, a missing file too (opening it says why). For any
 * file a study or scenario names, YAML or not. */
int hs_yt_refuse_special(const char *path, const char *file_word, hs_error *err);

/* Reads all of path (or stdin, see dash_is_stdin) into *text (malloc'd, *len bytes, NUL
 * after them): a regular file, a pipe, a FIFO or a socket up to max_bytes; a directory or
 * a device is refused before it is opened; a pipe that delivers nothing for wait_s is
 * given up. */
int hs_yt_read_file(const char *path, const hs_yt_limits *lim, char **text, size_t *len,
                    hs_error *err);

/* ---------------------------------------------------------------- walking the tree
 * Every function takes the node as written (an alias where the file has one, for its
 * position) and looks through aliases for the content. NULL stands for "no node". */

/* The root, NULL for an empty stream. */
const hs_yt_node *hs_yt_root(const hs_yt_tree *t);
/* The node an alias stands for (n itself otherwise). */
const hs_yt_node *hs_yt_resolve(const hs_yt_tree *t, const hs_yt_node *n);
/* HS_YT_SCALAR, HS_YT_SEQ or HS_YT_MAP, aliases resolved; -1 for NULL. */
int hs_yt_type(const hs_yt_tree *t, const hs_yt_node *n);
/* The text of a scalar (aliases resolved) and its length (may be NULL); NULL if n is not
 * a scalar. */
const char *hs_yt_scalar(const hs_yt_tree *t, const hs_yt_node *n, size_t *len);
/* The children of a collection in order, as written: for (c = hs_yt_first(t, seq); c;
 * c = hs_yt_next(t, seq, c)). In a mapping they alternate key, value. NULL at the end
 * and for a scalar. */
const hs_yt_node *hs_yt_first(const hs_yt_tree *t, const hs_yt_node *coll);
const hs_yt_node *hs_yt_next(const hs_yt_tree *t, const hs_yt_node *coll,
                             const hs_yt_node *child);
/* The value that follows key k of a mapping (as written). */
const hs_yt_node *hs_yt_value(const hs_yt_tree *t, const hs_yt_node *k);
/* Number of children (of entries, for a mapping). */
int hs_yt_count(const hs_yt_tree *t, const hs_yt_node *coll);
/* The value of the first entry of map whose key is the scalar key (NULL if none, or if
 * map is not a mapping); *key_node (may be NULL) receives that key's node. Linear in the
 * mapping's size. */
const hs_yt_node *hs_yt_get(const hs_yt_tree *t, const hs_yt_node *map, const char *key,
                            const hs_yt_node **key_node);

/* "NAME:LINE:COL" of n, or "NAME" for NULL. */
void hs_yt_where(const char *name, const hs_yt_node *n, char *buf, size_t cap);
/* The duplicate-key error (HS_EPARSE), at the second key. */
int hs_yt_duplicate(hs_error *err, const char *name, const hs_yt_node *key, const char *what,
                    int first_line);
/* Refuses a mapping anywhere in the tree with two equal scalar keys (HS_EPARSE, the
 * first duplicate in document order). O(n log n) in the number of nodes. */
int hs_yt_check_unique_keys(const hs_yt_tree *t, const char *name, hs_error *err);

#endif
