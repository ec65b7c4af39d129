/* libFuzzer target: the results-database reader (hs_results_load, what `hscara results`,
 * `report` and `plot` read, and hs_results_case_params, `results --case N --scenario`)
 * on arbitrary bytes as an SQLite file. SQLite reads a path: each input is written to
 * a file of this process's own in $TMPDIR (default /tmp), its -wal and -shm removed
 * before and after (a journal left by one input must not apply to the next).
 *
 * Besides the sanitizers' findings, hangs (-timeout) and allocations past -rss_limit_mb,
 * it checks, for every input:
 *   - a refused input has a message and leaves the results empty (all zero);
 *   - an accepted one has its counts within the limits (keys, metrics, rows), reads again
 *     to the same cases, prints (the table, the sensitivity if it has one) without a
 *     failure, and its CSV has exactly one line per case after its 6 '#' lines and the
 *     header (no text from the database breaks a line), every line ending in '\n';
 *   - the scenario of its first stored case is refused with a message or applies.
 * A violation aborts, which libFuzzer reports as a crash with the input saved. */
#define _POSIX_C_SOURCE 200809L
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "hscara/results.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void fail(const char *what, const char *msg) {
  fprintf(stderr, "fuzz_resultsdb: %s: %s\n", what, msg);
  abort();
}

static char g_path[512], g_wal[530], g_shm[530];

static void remove_journals(void) {
  remove(g_wal);
  remove(g_shm);
}

static void check_results(const hs_results *r) {
  if (r->nkeys < 0 || r->nkeys > HS_STUDY_MAX_KEYS || r->nmetrics < 0 ||
      r->nmetrics > HS_STUDY_MAX_METRICS || r->nrows < 0)
    fail("counts out of their limits", r->path);
  char *buf = NULL;
  size_t len = 0;
  FILE *f = open_memstream(&buf, &len);
  if (!f) abort();
  hs_results_print(f, r);
  static hs_sensitivity s;
  hs_error err = {0};
  if (hs_sensitivity_compute(r, &s, &err) == HS_OK) hs_sensitivity_print(f, r, &s);
  else if (strlen(err.msg) < 8) fail("sensitivity refused without a message", err.msg);
  if (fclose(f) != 0) abort();
  free(buf);
  f = open_memstream(&buf, &len);
  if (!f || hs_results_write_csv(f, r) != HS_OK || fclose(f) != 0) fail("the CSV fails", "");
  long lines = 0, comments = 0;
  for (size_t i = 0; i < len; ++i)
    if (buf[i] == '\n') {
      ++lines;
      if (buf[i + 1] == '#') ++comments; /* the byte after the last newline is the NUL */
    }
  if (len == 0 || buf[len - 1] != '\n' || lines != 7 + r->nrows || comments != 5 || buf[0] != '#')
    fail("the CSV is not 6 comment lines, the header and one line per case", r->path);
  free(buf);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  if (!g_path[0]) {
    const char *tmp = getenv("TMPDIR");
    snprintf(g_path, sizeof g_path, "%s/fuzz_resultsdb-%ld.db", tmp && *tmp ? tmp : "/tmp",
             (long)getpid());
    snprintf(g_wal, sizeof g_wal, "%s-wal", g_path);
    snprintf(g_shm, sizeof g_shm, "%s-shm", g_path);
  }
  remove_journals();
  FILE *f = fopen(g_path, "wb");
  if (!f || fwrite(data, 1, size, f) != size || fclose(f) != 0) fail("cannot write", g_path);
  static hs_results r, again, zero;
  hs_error err = {0};
  int rc = hs_results_load(g_path, &r, &err);
  if (rc != HS_OK) {
    if (strlen(err.msg) < 8) fail("refused without a message", err.msg);
    if (memcmp(&r, &zero, sizeof r) != 0) fail("a refused input left results behind", err.msg);
  } else {
    check_results(&r);
    if (hs_results_load(g_path, &again, &err) != HS_OK) fail("a second read refused it", err.msg);
    if (again.nrows != r.nrows || again.nkeys != r.nkeys || again.nmetrics != r.nmetrics ||
        (r.nrows && memcmp(again.id, r.id, sizeof *r.id * (size_t)r.nrows) != 0))
      fail("two reads of the same input differ", "");
    hs_results_free(&again);
    if (r.nrows > 0) {
      static hs_experiment_params p;
      char title[256];
      if (hs_results_case_params(g_path, r.id[0], &p, title, sizeof title, &err) != HS_OK &&
          strlen(err.msg) < 8)
        fail("a case's scenario refused without a message", err.msg);
    }
    hs_results_free(&r);
  }
  remove(g_path);
  remove_journals();
  return 0;
}
