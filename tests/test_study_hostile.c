/* Hostile study files: the limits of the YAML reader that study files share with scenario
 * files (src/io/yamltree.c), seen through hs_study_read_* and `hscara sweep`.
 *   - each refusal is an input error whose message names the problem and the place
 *     (file:line:col where there is one), never a hang (each read runs in a child process
 *     under alarm()), never a crash or a leak (the sanitizer build checks leaks);
 *   - alias bomb, too many nodes, too deep, a second document, NUL (escaped in a key or a
 *     value, or as a byte), invalid UTF-8, a device (as the study, or named in it as its
 *     scenario or measured record), a directory, an empty file, a file over the size
 *     limit, duplicate keys: refused, and `hscara sweep` exits 2 with the message and
 *     prints nothing;
 *   - inside the limits the same constructions read: anchors and aliases shared between
 *     keys, nesting up to the limit, a study through a pipe (bash's <(...)). */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "hscara/study.h"
#include "testutil.h"

static char g_dir[64]; /* scratch directory */

/* A study that reads: the start of most inputs below. */
static const char k_good[] = "scenario: rig-p2\n"
                             "grid:\n"
                             "  keys:\n"
                             "    control.joint1.kp: [1, 2]\n";

/* ------------------------------------------------------------------ helpers */

typedef struct input {
  const char *text; /* text[0..len) as a buffer; len == (size_t)-1: text is a path */
  size_t len;
} input;

static int read_input(const void *arg, hs_error *err) {
  const input *in = arg;
  hs_study s;
  int rc = in->len == (size_t)-1 ? hs_study_read_file(in->text, &s, err)
                                 : hs_study_read_buffer(in->text, in->len, "t.yaml", NULL, &s, err);
  hs_study_free(&s);
  return rc;
}

static void expect_read(const input *in, int code, va_list ap) {
  hs_test_outcome o = hs_test_guarded(read_input, in, 20);
  hs_test_expect_outcome(&o, code, in->len == (size_t)-1 ? in->text : "t.yaml", ap);
}

/* text[0..len) is refused with code and a message holding every fragment (NULL-ended). */
static void expect_refused(const char *text, size_t len, int code, ...) {
  const input in = {text, len};
  va_list ap;
  va_start(ap, code);
  expect_read(&in, code, ap);
  va_end(ap);
}

/* The file path is refused the same way. */
static void expect_file_refused(const char *path, int code, ...) {
  const input in = {path, (size_t)-1};
  va_list ap;
  va_start(ap, code);
  expect_read(&in, code, ap);
  va_end(ap);
}

static void read_ok(const char *text, size_t len, hs_study *s) {
  hs_error err = {0};
  int rc = hs_study_read_buffer(text, len, "t.yaml", NULL, s, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
}

/* Writes len bytes as g_dir/name; `hscara sweep name --cases` exits 2 within 20 s (the
 * shell's timeout would give 124), prints nothing, and its stderr holds frag. */
static void expect_sweep_refuses(const char *name, const void *data, size_t len,
                                 const char *frag) {
  char path[256];
  snprintf(path, sizeof path, "%s/%s", g_dir, name);
  hs_test_write_file(path, data, len);
  assert_int_equal(hs_test_sh(g_dir, "timeout 20 '%s' sweep '%s' --cases >out.txt && "
                              "test ! -s out.txt", hs_test_bin(), name), 2);
  hs_test_expect_stderr(g_dir, frag);
}

/* ------------------------------------------------------------------ the limits */

static void test_alias_bomb(void **state) {
  (void)state;
  /* the bomb as the value of a key the reader ignores: refused while it is read */
  hs_test_text t = {0};
  char *bomb = hs_test_alias_bomb();
  hs_test_put(&t, "%sdescription:\n", k_good);
  for (const char *line = bomb; *line;) {
    const char *nl = strchr(line, '\n');
    hs_test_put(&t, "  %.*s\n", (int)(nl - line), line);
    line = nl + 1;
  }
  assert_true(t.len < 1000);
  expect_refused(t.s, t.len, HS_EPARSE, "t.yaml:", "aliases expand to more than 50000 YAML "
                 "nodes: a study file is limited to 50000", NULL);
  expect_sweep_refuses("bomb.yaml", t.s, t.len, "bomb.yaml:");
  hs_test_expect_stderr(g_dir, "aliases expand to more than 50000");
  free(bomb);
  free(t.s);

  /* aliases inside the limits: one set of bounds for two keys */
  static const char shared[] = "scenario: rig-p2\n"
                               "morris:\n"
                               "  trajectories: 2\n"
                               "  keys:\n"
                               "    control.joint1.kp: &b {min: 2, max: 8}\n"
                               "    control.joint2.kp: *b\n";
  hs_study s;
  read_ok(shared, sizeof shared - 1, &s);
  assert_int_equal(s.nkeys, 2);
  assert_true(s.keys[1].min == 2.0 && s.keys[1].max == 8.0);
  assert_int_equal(s.keys[1].line, 6);
  hs_study_free(&s);
  /* a cycle: the anchor is not defined inside its own node */
  static const char cycle[] = "scenario: rig-p2\ndescription: &x [*x]\n";
  expect_refused(cycle, sizeof cycle - 1, HS_EPARSE, "t.yaml:2:18: alias '*x' names no anchor",
                 NULL);
}

static void test_too_many_nodes(void **state) {
  (void)state;
  hs_test_text t = {0};
  hs_test_put(&t, "%smetrics: [", k_good);
  for (int i = 0; i < 50000; ++i) hs_test_put(&t, "%st_reach", i ? "," : "");
  hs_test_put(&t, "]\n");
  expect_refused(t.s, t.len, HS_EPARSE, "t.yaml:5:", "more than 50000 YAML nodes: a study file "
                 "is limited to 50000", NULL);
  expect_sweep_refuses("nodes.yaml", t.s, t.len, "nodes.yaml:5:");
  free(t.s);
}

static void test_too_deep(void **state) {
  (void)state;
  /* the root mapping is level 1: 31 more levels read, 32 more are refused */
  for (int extra = 31; extra <= 32; ++extra) {
    hs_test_text t = {0};
    hs_test_put(&t, "%sdescription: ", k_good);
    for (int i = 0; i < extra; ++i) hs_test_put(&t, "[");
    for (int i = 0; i < extra; ++i) hs_test_put(&t, "]");
    hs_test_put(&t, "\n");
    if (extra == 31) {
      hs_study s;
      read_ok(t.s, t.len, &s);
      assert_int_equal(s.ncases, 2);
      hs_study_free(&s);
    } else {
      expect_refused(t.s, t.len, HS_EPARSE, "t.yaml:5:45: nested deeper than 32 levels", NULL);
      expect_sweep_refuses("deep.yaml", t.s, t.len, "deep.yaml:5:45: nested deeper");
    }
    free(t.s);
  }
}

static void test_several_documents(void **state) {
  (void)state;
  hs_test_text t = {0};
  hs_test_put(&t, "%s---\n%s", k_good, k_good);
  expect_refused(t.s, t.len, HS_EPARSE, "t.yaml:5:1: a second YAML document: a study file is "
                 "one document", NULL);
  expect_sweep_refuses("docs.yaml", t.s, t.len, "docs.yaml:5:1: a second YAML document");
  /* even an empty one after an explicit end */
  t.len = 0;
  hs_test_put(&t, "---\n%s...\n---\n", k_good);
  expect_refused(t.s, t.len, HS_EPARSE, "t.yaml:7:1: a second YAML document", NULL);
  free(t.s);
}

static void test_nul(void **state) {
  (void)state;
  static const char key[] = "\"scen\\0ario\": rig-p2\ngrid: {keys: {control.joint1.kp: [1]}}\n";
  expect_refused(key, sizeof key - 1, HS_EPARSE, "t.yaml:1:1: a NUL character (\\0) in a key "
                 "or value", NULL);
  static const char value[] = "scenario: \"rig-p2\\0.yaml\"\n"
                              "grid: {keys: {control.joint1.kp: [1]}}\n";
  expect_refused(value, sizeof value - 1, HS_EPARSE, "t.yaml:1:11: a NUL character", NULL);
  static const char uni[] = "scenario: rig-p2\ngrid: {keys: {control.joint1.kp: [\"1\\u0000\"]}}\n";
  expect_refused(uni, sizeof uni - 1, HS_EPARSE, "t.yaml:2:35: a NUL character", NULL);
  expect_sweep_refuses("nulkey.yaml", key, sizeof key - 1, "nulkey.yaml:1:1: a NUL character");
  /* a NUL byte: refused, not taken for the end of the text */
  static const char raw[] = "scenario: rig-p2\0\ngrid: {keys: {control.joint1.kp: [1]}}\n";
  expect_refused(raw, sizeof raw - 1, HS_EPARSE, "t.yaml:1:17: a NUL byte: not a text file", NULL);
  expect_sweep_refuses("nulbyte.yaml", raw, sizeof raw - 1, "nulbyte.yaml:1:17: a NUL byte");
}

static void test_invalid_utf8(void **state) {
  (void)state;
  static const char text[] = "scenario: rig-p2\nname: \"gains \xC3\x28\"\n"
                             "grid: {keys: {control.joint1.kp: [1]}}\n";
  expect_refused(text, sizeof text - 1, HS_EPARSE, "t.yaml:2:15: not valid UTF-8 text", NULL);
  expect_sweep_refuses("utf8.yaml", text, sizeof text - 1, "utf8.yaml:2:15: not valid UTF-8");
  /* in a key, unquoted */
  static const char key[] = "scenario: rig-p2\ngr\xFFid: {keys: {control.joint1.kp: [1]}}\n";
  expect_refused(key, sizeof key - 1, HS_EPARSE, "t.yaml:2:3: not valid UTF-8 text", NULL);
  /* valid UTF-8 beyond ASCII reads */
  static const char ok[] = "scenario: rig-p2\nname: \"gains \xC2\xB5\xE2\x82\xAC\"\n"
                           "grid: {keys: {control.joint1.kp: [1]}}\n";
  hs_study s;
  read_ok(ok, sizeof ok - 1, &s);
  assert_string_equal(s.name, "gains \xC2\xB5\xE2\x82\xAC");
  hs_study_free(&s);
}

static void test_devices_and_pipes(void **state) {
  (void)state;
  /* /dev/zero was read until memory ran out: now refused before it is opened */
  expect_file_refused("/dev/zero", HS_EIO, "/dev/zero: is a device, not a study file", NULL);
  expect_file_refused(g_dir, HS_EIO, "is a directory, not a study file", NULL);
  assert_int_equal(hs_test_sh(g_dir, "timeout 20 '%s' sweep /dev/zero --cases >out.txt && "
                              "test ! -s out.txt", hs_test_bin()), 2);
  hs_test_expect_stderr(g_dir, "hscara: sweep: /dev/zero: is a device, not a study file");
  /* a device named inside the study: as its scenario, as its measured record */
  static const char scen[] = "scenario: /dev/zero\ngrid: {keys: {control.joint1.kp: [1]}}\n";
  expect_refused(scen, sizeof scen - 1, HS_EINVAL, "t.yaml:1:11: scenario: /dev/zero: is a "
                 "device, not a scenario file", NULL);
  static const char rec[] = "scenario: rig-p2\n"
                            "optimize:\n"
                            "  measured: {file: /dev/zero, columns: [theta1]}\n"
                            "  variables: {control.joint1.kp: {min: 1, max: 10}}\n"
                            "  objective: {minimize: measured_rms}\n";
  expect_refused(rec, sizeof rec - 1, HS_EINVAL, "t.yaml:3:20: /dev/zero: is a device, not a "
                 "measured record (CSV)", NULL);
  /* a pipe by name reads, and is held to the size limit */
  char good[256];
  snprintf(good, sizeof good, "%s/good.yaml", g_dir);
  hs_test_write_file(good, k_good, sizeof k_good - 1);
  assert_int_equal(hs_test_sh(g_dir, "bash -c \"'%1$s' sweep <(cat good.yaml) --cases > a.txt\" "
                              "&& '%1$s' sweep good.yaml --cases > b.txt && cmp a.txt b.txt",
                              hs_test_bin()), 0);
  assert_int_equal(hs_test_sh(g_dir, "bash -c \"'%s' sweep <(head -c 1100000 /dev/zero | "
                              "tr '\\\\0' '#') --cases\" > /dev/null", hs_test_bin()), 2);
  hs_test_expect_stderr(g_dir, "more than 1048576 bytes: a study is limited to 1048576");
}

static void test_size_limit(void **state) {
  (void)state;
  const size_t max = (size_t)1 << 20;
  char *big = malloc(max + 2);
  assert_non_null(big);
  memcpy(big, k_good, sizeof k_good - 1);
  big[sizeof k_good - 1] = '#';
  memset(big + sizeof k_good, ' ', max + 1 - sizeof k_good);
  big[max + 1] = '\0';
  expect_refused(big, max + 1, HS_EIO, "t.yaml: more than 1048576 bytes: a study is limited to "
                 "1048576", NULL);
  /* one byte less: inside the limit */
  hs_study s;
  read_ok(big, max, &s);
  hs_study_free(&s);
  char path[256];
  snprintf(path, sizeof path, "%s/big.yaml", g_dir);
  hs_test_write_file(path, big, max + 1);
  expect_file_refused(path, HS_EIO, "big.yaml: 1048577 bytes: a study is limited to 1048576",
                      NULL);
  free(big);
}

static void test_empty_file(void **state) {
  (void)state;
  expect_refused("", 0, HS_EINVAL, "t.yaml: empty study file (no YAML document)", NULL);
  static const char comments[] = "# nothing but a comment\n\n   \n";
  expect_refused(comments, sizeof comments - 1, HS_EINVAL, "t.yaml: empty study file", NULL);
  expect_sweep_refuses("empty.yaml", "", 0, "hscara: sweep: empty.yaml: empty study file");
  /* a document that is only a scalar */
  expect_refused("rig-p2\n", 7, HS_EINVAL, "t.yaml:1:1: the top level must be a mapping of "
                 "keys, not a scalar", NULL);
}

static void test_duplicate_keys(void **state) {
  (void)state;
  hs_test_text t = {0};
  hs_test_put(&t, "%s    control.joint2.kp: [3]\n    control.joint1.kp: [4]\n", k_good);
  expect_refused(t.s, t.len, HS_EPARSE, "t.yaml:6:5: YAML syntax error: duplicate key "
                 "'control.joint1.kp' (first on line 4)", NULL);
  expect_sweep_refuses("dup.yaml", t.s, t.len, "dup.yaml:6:5: YAML syntax error: duplicate key");
  free(t.s);
}

static int setup(void **state) {
  (void)state;
  return hs_test_scratch_make(g_dir, sizeof g_dir, "study_hostile");
}

static int teardown(void **state) {
  (void)state;
  return hs_test_scratch_remove(g_dir);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_alias_bomb),
      cmocka_unit_test(test_too_many_nodes),
      cmocka_unit_test(test_too_deep),
      cmocka_unit_test(test_several_documents),
      cmocka_unit_test(test_nul),
      cmocka_unit_test(test_invalid_utf8),
      cmocka_unit_test(test_devices_and_pipes),
      cmocka_unit_test(test_size_limit),
      cmocka_unit_test(test_empty_file),
      cmocka_unit_test(test_duplicate_keys),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
