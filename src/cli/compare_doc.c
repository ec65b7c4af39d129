/* hscara compare --update-doc FILE: the blocks compare.md marks as generated, put in
 * place of the same blocks of a Markdown file (docs/control.md), so that the document's
 * tables are the command's output. A block is everything from a line starting
 * "<!-- begin generated: NAME" to the line "<!-- end generated: NAME -->", both
 * included. */
#define _POSIX_C_SOURCE 200809L
#include <stdlib.h>
#include <string.h>

#include "compare_robust.h"
#include "io/outfile.h"
#include "io/yamltree.h"

/* The block NAME in text[0..n): its start (the begin line's first byte) and its end (after
 * the end line's newline); 0 if found, -1 if not, -2 if its begin or end is not alone. */
static int find_block(const char *text, size_t n, const char *name, size_t *a, size_t *b) {
  char begin[160], end[160];
  snprintf(begin, sizeof begin, "<!-- begin generated: %s", name);
  snprintf(end, sizeof end, "<!-- end generated: %s -->", name);
  const size_t bl = strlen(begin), el = strlen(end);
  int found = 0;
  for (size_t i = 0; i < n;) {
    size_t j = i;
    while (j < n && text[j] != '\n') ++j;
    const size_t len = j - i;
    if (!found && len >= bl && strncmp(text + i, begin, bl) == 0 &&
        (text[i + bl] == ',' || text[i + bl] == ' ')) {
      *a = i;
      found = 1;
    } else if (found && len == el && strncmp(text + i, end, el) == 0) {
      *b = j < n ? j + 1 : j;
      return 0;
    } else if (len >= bl && strncmp(text + i, begin, bl) == 0) {
      return -2; /* a second begin before the end */
    }
    i = j + 1;
  }
  return found ? -2 : -1;
}

static const char *const k_names[] = {"comparison", "robustness"};

static int read_doc(const char *doc_path, char **doc, size_t *len) {
  hs_yt_limits lim;
  hs_yt_limits_default(&lim, "a Markdown file", "a document");
  lim.max_bytes = 4u << 20;
  hs_error err = {0};
  if (hs_yt_read_file(doc_path, &lim, doc, len, &err)) {
    hs_cli_error("compare", "--update-doc %s", err.msg);
    return HS_EXIT_USAGE;
  }
  return HS_EXIT_OK;
}

static int doc_block(const char *doc_path, const char *doc, size_t len, int k, size_t *da,
                     size_t *db) {
  const int f = find_block(doc, len, k_names[k], da, db);
  if (f)
    hs_cli_error("compare", "--update-doc %s: %s block '<!-- begin generated: %s ...' to "
                 "'<!-- end generated: %s -->' (each on its own line)", doc_path,
                 f == -1 ? "no" : "an unterminated or repeated", k_names[k], k_names[k]);
  return f ? HS_EXIT_USAGE : HS_EXIT_OK;
}

int hs_compare_check_doc(const char *doc_path, int comparison, int robustness) {
  char *doc = NULL;
  size_t len = 0, a, b;
  if (read_doc(doc_path, &doc, &len)) return HS_EXIT_USAGE;
  int rc = HS_EXIT_OK;
  if (comparison) rc = doc_block(doc_path, doc, len, 0, &a, &b);
  if (!rc && robustness) rc = doc_block(doc_path, doc, len, 1, &a, &b);
  free(doc);
  return rc;
}

int hs_compare_update_doc(const char *doc_path, const char *gen, size_t gen_len) {
  const char *const *names = k_names;
  char *doc = NULL;
  size_t len = 0;
  hs_error err = {0};
  if (read_doc(doc_path, &doc, &len)) return HS_EXIT_USAGE;
  int rc = HS_EXIT_OK, any = 0;
  for (int k = 0; k < 2 && rc == HS_EXIT_OK; ++k) {
    size_t ga, gb, da, db;
    if (find_block(gen, gen_len, names[k], &ga, &gb)) continue; /* not generated this time */
    if ((rc = doc_block(doc_path, doc, len, k, &da, &db))) break;
    const size_t nl = len - (db - da) + (gb - ga);
    char *next = malloc(nl + 1);
    if (!next) {
      hs_cli_error("compare", "--update-doc %s: out of memory", doc_path);
      rc = HS_EXIT_USAGE;
      break;
    }
    memcpy(next, doc, da);
    memcpy(next + da, gen + ga, gb - ga);
    memcpy(next + da + (gb - ga), doc + db, len - db);
    next[nl] = '\0';
    free(doc);
    doc = next;
    len = nl;
    any = 1;
  }
  if (rc == HS_EXIT_OK && !any) {
    hs_cli_error("compare", "--update-doc %s: nothing generated to put there", doc_path);
    rc = HS_EXIT_USAGE;
  }
  if (rc == HS_EXIT_OK && hs_write_text(doc_path, doc, len, &err) != HS_OK) {
    hs_cli_error("compare", "%s", err.msg);
    rc = HS_EXIT_USAGE;
  }
  free(doc);
  return rc;
}
