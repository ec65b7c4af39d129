/* hscara compare under a deviation (--set, --mismatch FILE): the file's errors name the
 * file and line and exit 2 before anything runs, leaving no output directory; a mismatch
 * is the plant's alone (control.* and sense.* keys are refused there). What a mismatch
 * does to the loop is test_experiment's test_belief_model. */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "hscara/io.h"
#include "testutil.h"

static char g_dir[64];

static void write_text(const char *name, const char *text) {
  char path[200];
  snprintf(path, sizeof path, "%s/%s", g_dir, name);
  hs_test_write_file(path, text, strlen(text));
}

static void expect_refused(const char *file_text, const char *frag) {
  write_text("m.txt", file_text);
  assert_int_equal(hs_test_sh(g_dir, "'%s' compare --mismatch m.txt -o outdir -q --no-figures",
                              hs_test_bin()),
                   2);
  hs_test_expect_stderr(g_dir, frag);
  char path[200];
  struct stat st;
  snprintf(path, sizeof path, "%s/outdir", g_dir);
  assert_int_not_equal(stat(path, &st), 0); /* nothing was made */
}

static void test_mismatch_file_errors(void **state) {
  (void)state;
  expect_refused("# heavier\nplant.arm.payload_mass_kgg=5.5\n",
                 "m.txt:2: unknown key 'plant.arm.payload_mass_kgg' (did you mean "
                 "plant.arm.payload_mass_kg?)");
  expect_refused("control.sample_period_s=1e-3\n", "m.txt:1: 'control.sample_period_s=1e-3': a "
                 "mismatch is the plant differing");
  expect_refused("plant.arm.payload_mass_kg*=abc\n", "m.txt:1: plant.arm.payload_mass_kg*=abc: "
                 "the factor is not a number");
  expect_refused("plant.column.model=rigid\n", "the controller's model takes numeric keys only");
  expect_refused("plant.arm.payload_mass_kg=-1\n", "m.txt:1");
  expect_refused("# nothing\n\n", "no KEY=VALUE line");
  assert_int_equal(hs_test_sh(g_dir, "'%s' compare --mismatch /dev/zero -q", hs_test_bin()), 2);
  hs_test_expect_stderr(g_dir, "/dev/zero: is a device");
  assert_int_equal(hs_test_sh(g_dir, "'%s' compare --set plant.nope=1 -q", hs_test_bin()), 2);
  hs_test_expect_stderr(g_dir, "--set");
}

static int setup(void **state) {
  (void)state;
  return hs_test_scratch_make(g_dir, sizeof g_dir, "compare_mismatch");
}

static int teardown(void **state) {
  (void)state;
  return hs_test_scratch_remove(g_dir);
}

int main(void) {
  const struct CMUnitTest tests[] = {cmocka_unit_test(test_mismatch_file_errors)};
  return cmocka_run_group_tests(tests, setup, teardown);
}
