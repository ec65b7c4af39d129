/* libFuzzer target: the study reader (hs_study_read_bounded, the reader of
 * hs_study_read_buffer with a smaller bound on the cases it generates) on arbitrary bytes.
 *
 * Besides the sanitizers' findings (memory errors, leaks, undefined behaviour) and hangs
 * (-timeout), it checks, for every input:
 *   - a refused input has a message, and leaves the study empty (all zero);
 *   - an accepted input is read the same way twice (the same case set, values and
 *     scenario text: the designs are seeded), keeps its text as read, and its base
 *     scenario's text reads back as a scenario that prints to the same text; its first and
 *     last cases apply to the scenario.
 * Relative paths in the study (a scenario file, a measured record) are taken from
 * $HSCARA_FUZZ_DIR (tests/fuzz/run.sh sets it to studies/), the working directory without.
 * The bound of 1,000 cases keeps one input's work to milliseconds; the public readers'
 * 10^7 would let a 60-byte input run for minutes, by design, which libFuzzer would take
 * for a hang. A violation aborts, which libFuzzer reports as a crash with the input saved. */
#define _POSIX_C_SOURCE 200809L
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/io.h"
#include "hscara/study.h"
#include "study/internal.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

enum { MAX_CASES = 1000 };

static void fail(const char *what, const char *msg) {
  fprintf(stderr, "fuzz_study: %s: %s\n", what, msg);
  abort();
}

static int read_study(const uint8_t *data, size_t size, hs_study *s, hs_error *err) {
  return hs_study_read_bounded((const char *)data, size, "fuzz.yaml", getenv("HSCARA_FUZZ_DIR"),
                               MAX_CASES, s, err);
}

/* The base scenario's text reads back, and prints to the same text under the same title. */
static void check_scenario_text(const hs_study *s) {
  hs_experiment_params p;
  hs_experiment_params_default(&p);
  hs_error err = {0};
  if (hs_scenario_read_string(s->scenario_text, "base.yaml", &p, &err) != HS_OK)
    fail("the base scenario's text does not read back", err.msg);
  char *buf = NULL, title[300];
  size_t len = 0;
  snprintf(title, sizeof title, "base scenario %s with the study's overrides", s->scenario_name);
  FILE *f = open_memstream(&buf, &len);
  if (!f || hs_scenario_write(f, &p, title) != HS_OK || fclose(f) != 0) abort();
  if (strcmp(buf, s->scenario_text) != 0) fail("the base scenario does not print the same", "");
  free(buf);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  static hs_study s, again, zero;
  hs_error err = {0};
  int rc = read_study(data, size, &s, &err);
  if (rc != HS_OK) {
    if (strlen(err.msg) < 8) fail("refused without a message", err.msg);
    if (memcmp(&s, &zero, sizeof s) != 0) fail("a refused input left a study behind", err.msg);
    return 0;
  }
  if (strlen(s.text) != size || memcmp(s.text, data, size) != 0)
    fail("the study's text is not the input", "");
  if (s.kind != HS_STUDY_OPTIMIZE && s.ncases < 1) fail("a design without cases", "");
  if (read_study(data, size, &again, &err) != HS_OK) fail("a second read refused it", err.msg);
  if (again.kind != s.kind || again.nkeys != s.nkeys || again.ncases != s.ncases ||
      again.nmetrics != s.nmetrics || strcmp(again.scenario_text, s.scenario_text) != 0 ||
      (s.ncases && memcmp(again.cases, s.cases, sizeof(double) * (size_t)(s.ncases * s.nkeys))))
    fail("two reads of the same input differ", "");
  check_scenario_text(&s);
  for (long i = 0; i < s.ncases; i += s.ncases > 1 ? s.ncases - 1 : 1) {
    hs_experiment_params p;
    if (hs_study_case_params(&s, i, &p, &err) != HS_OK) fail("a case does not apply", err.msg);
  }
  hs_study_free(&again);
  hs_study_free(&s);
  return 0;
}
