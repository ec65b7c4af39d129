/* libFuzzer target: the record reader (hs_recfile_read, what `hscara report` and `hscara
 * plot` read) on arbitrary bytes, as a MAT file when they carry a MAT 5 header's endian
 * mark (bytes 126-127 "IM" or "MI"), else as CSV. The reader takes a path: each input is
 * written to a file of this process's own in $TMPDIR (default /tmp) first.
 *
 * Besides the sanitizers' findings (memory errors, leaks, undefined behaviour), hangs
 * (-timeout) and allocations past -rss_limit_mb, it checks, for every input:
 *   - a refused input has a message and leaves the record empty (all zero);
 *   - an accepted record has rows and columns, a time column `t` increasing from row to
 *     row, every value finite, distinct non-empty column names, a unit for every column,
 *     and reads again to the same names, units and values.
 * A violation aborts, which libFuzzer reports as a crash with the input saved. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "report/record.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void fail(const char *what, const char *msg) {
  fprintf(stderr, "fuzz_record: %s: %s\n", what, msg);
  abort();
}

static void check_record(const hs_recfile *r) {
  if (r->nrows < 1 || r->ncols < 1 || !r->names || !r->units || !r->data)
    fail("an accepted record without rows or columns", r->path);
  const int t = hs_recfile_col(r, "t");
  if (t < 0) fail("an accepted record without t", r->path);
  for (int j = 0; j < r->ncols; ++j) {
    if (!r->names[j] || !r->names[j][0] || !r->units[j]) fail("a column without a name or unit", "");
    for (int k = 0; k < j; ++k)
      if (strcmp(r->names[j], r->names[k]) == 0) fail("two columns of one name", r->names[j]);
    const double *c = hs_recfile_column(r, j);
    for (long i = 0; i < r->nrows; ++i) {
      if (!isfinite(c[i])) fail("a value that is not finite", r->names[j]);
      if (j == t && i > 0 && !(c[i] > c[i - 1])) fail("t does not increase", "");
    }
  }
}

static int same(const hs_recfile *a, const hs_recfile *b) {
  if (a->ncols != b->ncols || a->nrows != b->nrows || a->format != b->format) return 0;
  for (int j = 0; j < a->ncols; ++j)
    if (strcmp(a->names[j], b->names[j]) != 0 || strcmp(a->units[j], b->units[j]) != 0) return 0;
  return memcmp(a->data, b->data, sizeof(double) * (size_t)a->nrows * (size_t)a->ncols) == 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  static char path[2][512];
  if (!path[0][0]) {
    const char *tmp = getenv("TMPDIR");
    for (int k = 0; k < 2; ++k)
      snprintf(path[k], sizeof path[k], "%s/fuzz_record-%ld.%s", tmp && *tmp ? tmp : "/tmp",
               (long)getpid(), k ? "mat" : "csv");
  }
  const int mat = size >= 128 && ((data[126] == 'I' && data[127] == 'M') ||
                                  (data[126] == 'M' && data[127] == 'I'));
  FILE *f = fopen(path[mat], "wb");
  if (!f || fwrite(data, 1, size, f) != size || fclose(f) != 0) fail("cannot write", path[mat]);
  static hs_recfile r, again, zero;
  hs_error err = {0};
  int rc = hs_recfile_read(path[mat], &r, &err);
  if (rc != HS_OK) {
    if (strlen(err.msg) < 8) fail("refused without a message", err.msg);
    if (memcmp(&r, &zero, sizeof r) != 0) fail("a refused input left a record behind", err.msg);
  } else {
    check_record(&r);
    if (hs_recfile_read(path[mat], &again, &err) != HS_OK) fail("a second read refused it", err.msg);
    if (!same(&r, &again)) fail("two reads of the same input differ", "");
    hs_recfile_free(&again);
    hs_recfile_free(&r);
  }
  remove(path[mat]);
  return 0;
}
