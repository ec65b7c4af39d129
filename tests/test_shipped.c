/* The files shipped with hscara stay valid as the keys evolve: every study in studies/
 * reads and validates (every key, value and case) and every scenario in scenarios/ reads
 * and builds an experiment. HSCARA_SRC (set by ctest) is the source tree. */
#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/hscara.h"
#include "testutil.h"

typedef int (*check_fn)(const char *path, hs_error *err);

static int check_study(const char *path, hs_error *err) {
  hs_study s;
  int rc = hs_study_read_file(path, &s, err);
  if (rc == HS_OK && s.kind != HS_STUDY_OPTIMIZE && s.ncases < 1)
    rc = hs_error_set(err, HS_EINVAL, "%s: no cases", path);
  hs_study_free(&s);
  return rc;
}

static int check_scenario(const char *path, hs_error *err) {
  hs_experiment_params p;
  int rc = hs_scenario_read_file(path, &p, err);
  if (rc) return rc;
  hs_experiment *e = NULL;
  rc = hs_experiment_create(&p, &e, err);
  hs_experiment_free(&e);
  return rc;
}

/* Checks every *.yaml in HSCARA_SRC/sub; returns how many there were. */
static int check_dir(const char *sub, check_fn fn) {
  const char *src = getenv("HSCARA_SRC");
  assert_non_null(src);
  char dir[4096];
  snprintf(dir, sizeof dir, "%s/%s", src, sub);
  DIR *d = opendir(dir);
  assert_non_null(d);
  int n = 0;
  struct dirent *de;
  while ((de = readdir(d))) {
    const size_t len = strlen(de->d_name);
    if (len < 6 || strcmp(de->d_name + len - 5, ".yaml") != 0) continue;
    char path[8192];
    snprintf(path, sizeof path, "%s/%s", dir, de->d_name);
    hs_error err = {0};
    int rc = fn(path, &err);
    if (rc) print_error("%s: %s\n", path, err.msg);
    assert_int_equal(rc, HS_OK);
    ++n;
  }
  closedir(d);
  return n;
}

static void test_studies_read(void **state) {
  (void)state;
  assert_true(check_dir("studies", check_study) >= 6);
}

static void test_scenarios_build(void **state) {
  (void)state;
  assert_true(check_dir("scenarios", check_scenario) >= 3);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_studies_read),
      cmocka_unit_test(test_scenarios_build),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
