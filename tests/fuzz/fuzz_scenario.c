/* libFuzzer target: the scenario reader (hs_scenario_read_buffer) on arbitrary bytes.
 *
 * Besides the sanitizers' findings (memory errors, leaks, undefined behaviour) and hangs
 * (-timeout), it checks two properties of every input:
 *   - a refused input has a message, and leaves the parameters untouched;
 *   - an accepted input prints (hs_scenario_write) to a scenario that reads back to the
 *     same parameters and prints to the same text again.
 * A violation aborts, which libFuzzer reports as a crash with the input saved. */
#define _POSIX_C_SOURCE 200809L
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/io.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static char *print(const hs_experiment_params *p, size_t *len) {
  char *buf = NULL;
  FILE *f = open_memstream(&buf, len);
  if (!f || hs_scenario_write(f, p, NULL) != HS_OK || fclose(f) != 0) abort();
  return buf;
}

static void fail(const char *what, const char *msg) {
  fprintf(stderr, "fuzz_scenario: %s: %s\n", what, msg);
  abort();
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  hs_experiment_params p, before;
  hs_experiment_params_default(&p);
  before = p;
  hs_error err = {0};
  int rc = hs_scenario_read_buffer((const char *)data, size, "fuzz.yaml", NULL, &p, &err);
  if (rc != HS_OK) {
    if (strlen(err.msg) < 8) fail("refused without a message", err.msg);
    if (memcmp(&p, &before, sizeof p) != 0) fail("a refused input changed the parameters", err.msg);
    return 0;
  }
  size_t len1, len2;
  char *t1 = print(&p, &len1);
  hs_experiment_params q;
  hs_experiment_params_default(&q);
  if (hs_scenario_read_buffer(t1, len1, "printed.yaml", NULL, &q, &err) != HS_OK)
    fail("the printed scenario does not read back", err.msg);
  char *t2 = print(&q, &len2);
  if (len1 != len2 || memcmp(t1, t2, len1) != 0) fail("printing is not stable", "");
  free(t1);
  free(t2);
  return 0;
}
