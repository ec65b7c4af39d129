/* Hostile scenario input: one regression test per defect found by fuzzing the scenario
 * loader and the --set parser (items 1-13 of the hardening issue), plus the limits.
 *   - every malformed input fails with a message naming the place, never hangs (each
 *     read that once hung runs in a child process under alarm()), never passes for an
 *     empty file, and leaks nothing (the sanitizer build checks leaks);
 *   - the limits (size, nodes after alias expansion, depth, anchors, one document, no
 *     NUL) refuse with their own message, and inputs inside them still read;
 *   - pipes, FIFOs and stdin are read with the size limit; devices and directories are
 *     refused; a FIFO no one writes to is given up;
 *   - numbers: the printed range of every key reads back to its exact bounds, integers
 *     reach INT_MAX, long numbers read to what the C library reads, and subnormals get
 *     their own reason;
 *   - the scenario format and the migration of renamed or removed keys. */
#define _POSIX_C_SOURCE 200809L
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <float.h>
#include <limits.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "hscara/io.h"
#include "testutil.h"

static char g_dir[64]; /* scratch directory */

/* ------------------------------------------------------------------ helpers */

static hs_test_outcome read_buffer(const char *text, size_t len, const hs_scenario_options *opt) {
  hs_test_outcome o = {0, ""};
  hs_experiment_params p;
  hs_experiment_params_default(&p);
  hs_error err = {0};
  o.rc = hs_scenario_read_buffer(text, len, "s.yaml", opt, &p, &err);
  if (o.rc) snprintf(o.msg, sizeof o.msg, "%s", err.msg);
  return o;
}

typedef struct input {
  const char *text;
  size_t len;
} input;

static int read_input(const void *arg, hs_error *err) {
  const input *in = arg;
  hs_experiment_params p;
  hs_experiment_params_default(&p);
  return hs_scenario_read_buffer(in->text, in->len, "s.yaml", NULL, &p, err);
}

/* Reads text in a child process that alarm() kills after 20 s, so that a hang fails
 * this test instead of stalling the suite; asserts the code and the message fragments
 * (NULL-terminated). */
static void expect_refused(const char *text, size_t len, int code, ...) {
  const input in = {text, len};
  hs_test_outcome o = hs_test_guarded(read_input, &in, 20);
  va_list ap;
  va_start(ap, code);
  hs_test_expect_outcome(&o, code, "refused", ap);
  va_end(ap);
}

static void expect_set_error(const char *assignment, ...) {
  hs_experiment_params p;
  hs_experiment_params_default(&p);
  hs_error err = {0};
  hs_test_outcome o = {hs_param_set(&p, assignment, &err), ""};
  snprintf(o.msg, sizeof o.msg, "%s", err.msg);
  if (o.rc != HS_EINVAL) print_error("--set %s gave %d\n", assignment, o.rc);
  assert_int_equal(o.rc, HS_EINVAL);
  va_list ap;
  va_start(ap, assignment);
  hs_test_expect_fragments(o.msg, assignment, ap);
  va_end(ap);
}

/* ------------------------------------------------------------------ 1-8: scenario input */

/* 1: '%' then the byte 0xD6 hung the directive scanner of the former YAML library. */
static void test_1_truncated_directive_does_not_hang(void **state) {
  (void)state;
  expect_refused("%\xD6", 2, HS_EPARSE, "s.yaml:1:", "not valid UTF-8", NULL);
  expect_refused("%YAML \xD6", 7, HS_EPARSE, "not valid UTF-8", NULL);
  expect_refused("%", 1, HS_EPARSE, "s.yaml:1:", NULL);
  expect_refused("%YAML 9.9\n--- {}\n", 17, HS_EPARSE, "YAML syntax error", NULL);
  /* and through the command: exit 2 (the shell's timeout would give 124) */
  char path[128];
  snprintf(path, sizeof path, "%s/d6.yaml", g_dir);
  hs_test_write_file(path, "%\xD6", 2);
  assert_int_equal(hs_test_sh(g_dir, "timeout 20 '%s' params d6.yaml >/dev/null", hs_test_bin()), 2);
  hs_test_expect_stderr(g_dir, "hscara: params: d6.yaml:1:");
}

/* 2: a parse that fails is an error, never an empty file: the alias bomb is refused
 * before anything is expanded, and a parse that runs out of memory says so. */
static void test_2_failed_parse_is_never_empty(void **state) {
  (void)state;
  char *bomb = hs_test_alias_bomb();
  assert_true(strlen(bomb) < 600);
  expect_refused(bomb, strlen(bomb), HS_EPARSE, "aliases expand to more than 50000", NULL);
#ifndef HS_TEST_ASAN
  /* a child with 2 MB of address space beyond what it uses now reads a file whose tree
   * needs more (a flow sequence of 49,000 numbers: ~3 MB of nodes, growing by doubling) */
  hs_test_text t = {0};
  hs_test_put(&t, "x: [");
  for (int i = 0; i < 49000; ++i) hs_test_put(&t, "%s1", i ? "," : "");
  hs_test_put(&t, "]\n");
  long pages = 0, page = sysconf(_SC_PAGESIZE);
  FILE *statm = fopen("/proc/self/statm", "r");
  assert_non_null(statm);
  assert_int_equal(fscanf(statm, "%ld", &pages), 1);
  fclose(statm);
  pid_t pid = fork();
  assert_true(pid >= 0);
  if (pid == 0) {
    struct rlimit rl = {(rlim_t)(pages * page) + (2u << 20), RLIM_INFINITY};
    rl.rlim_max = rl.rlim_cur;
    if (setrlimit(RLIMIT_AS, &rl) != 0) _exit(4);
    hs_test_outcome o = read_buffer(t.s, t.len, NULL);
    /* 0: refused with a message (out of memory); 5: passed as if it were fine */
    _exit(o.rc == HS_ENOMEM && strstr(o.msg, "out of memory") ? 0 : o.rc == HS_OK ? 5 : 6);
  }
  int st;
  assert_int_equal(waitpid(pid, &st, 0), pid);
  if (!WIFEXITED(st) || WEXITSTATUS(st) != 0)
    print_error("child: %s %d\n", WIFEXITED(st) ? "exit" : "signal",
                WIFEXITED(st) ? WEXITSTATUS(st) : WTERMSIG(st));
  assert_true(WIFEXITED(st) && WEXITSTATUS(st) == 0);
  free(t.s);
#else
  print_message("address-space limit skipped under AddressSanitizer (it reserves the "
                "address space itself); the Release build runs it\n");
#endif
  /* through the command: exit 2, nothing on stdout */
  char path[128];
  snprintf(path, sizeof path, "%s/bomb.yaml", g_dir);
  hs_test_write_file(path, bomb, strlen(bomb));
  assert_int_equal(hs_test_sh(g_dir, "timeout 20 '%s' params bomb.yaml >out.txt && test ! -s out.txt", hs_test_bin()),
                   2);
  hs_test_expect_stderr(g_dir, "aliases expand");
  free(bomb);
}

/* 3: every limit refuses with its own message, and an input just inside it reads. */
static void test_3_limits(void **state) {
  (void)state;
  hs_scenario_options def;
  hs_scenario_options_default(&def);
  /* size: a comment one byte beyond the limit */
  char *big = malloc(def.max_bytes + 2);
  assert_non_null(big);
  big[0] = '#';
  memset(big + 1, ' ', def.max_bytes);
  big[def.max_bytes + 1] = '\0';
  expect_refused(big, def.max_bytes + 1, HS_EIO, "limited to 1048576", NULL);
  assert_int_equal(read_buffer(big, def.max_bytes, NULL).rc, HS_OK);
  free(big);

  /* nodes: a sequence of max_nodes scalars is one node too many with its mapping */
  hs_test_text t = {0};
  hs_test_put(&t, "plant: [");
  for (int i = 0; i < def.max_nodes; ++i) hs_test_put(&t, "%s0", i ? "," : "");
  hs_test_put(&t, "]\n");
  expect_refused(t.s, t.len, HS_EPARSE, "more than 50000 YAML nodes", NULL);
  free(t.s);

  /* depth */
  hs_test_text d = {0};
  for (int i = 0; i < def.max_depth + 1; ++i) hs_test_put(&d, "[");
  for (int i = 0; i < def.max_depth + 1; ++i) hs_test_put(&d, "]");
  expect_refused(d.s, d.len, HS_EPARSE, "nested deeper than 32 levels", NULL);
  d.len = 0;
  hs_test_put(&d, "plant:\n  valve1: ");
  for (int i = 0; i < def.max_depth - 2; ++i) hs_test_put(&d, "{a: ");
  for (int i = 0; i < def.max_depth - 2; ++i) hs_test_put(&d, "}");
  hs_test_put(&d, "\n");
  /* inside the limit the depth passes and the key is what is wrong */
  expect_refused(d.s, d.len, HS_EINVAL, "unknown key 'plant.valve1.a'", NULL);
  free(d.s);

  /* anchors */
  hs_test_text a = {0};
  for (int i = 0; i <= def.max_anchors; ++i) hs_test_put(&a, "k%d: &n%d 1\n", i, i);
  expect_refused(a.s, a.len, HS_EPARSE, "more than 256 anchors", NULL);
  free(a.s);

  /* aliases within the limits work: two valves from one anchor */
  const char *shared = "plant:\n"
                       "  valve1: &v {rated_flow_m3_s: 5e-4, spool_wn_rad_s: 900}\n"
                       "  valve2: *v\n"
                       "traj:\n"
                       "  line: {start_m: &p [0.55, 0.05], end_m: *p}\n";
  hs_experiment_params p;
  hs_experiment_params_default(&p);
  hs_error err = {0};
  assert_int_equal(hs_scenario_read_string(shared, "s.yaml", &p, &err), HS_OK);
  assert_true(p.plant.valve[0].rated_flow == 5e-4 && p.plant.valve[1].rated_flow == 5e-4);
  assert_true(p.plant.valve[1].spool_wn == 900 && p.traj.line.end[0] == 0.55);
  /* a cycle: the anchor is not defined inside its own node */
  expect_refused("a: &x [*x]\n", 11, HS_EPARSE, "alias '*x' names no anchor", NULL);
}

/* 3 (continued): loading is linear, so 20,000 keys are refused at once. The figures are
 * bench/scenario_load.sh's; here the outcome is checked. */
static void test_3_many_keys_fail_at_the_first(void **state) {
  (void)state;
  hs_test_text t = {0};
  hs_test_put(&t, "plant:\n");
  for (int i = 0; i < 20000; ++i) hs_test_put(&t, "  unknown_key_number_%06d: 1.0\n", i);
  expect_refused(t.s, t.len, HS_EINVAL, "s.yaml:2:3: unknown key 'plant.unknown_key_number_000000'",
                 NULL);
  free(t.s);
}

/* 4: a second document is refused; one explicit document reads. */
static void test_4_one_document(void **state) {
  (void)state;
  const char *two = "solver: {dt_s: 1e-5}\n---\nsolver: {dt_s: 2e-5}\n";
  expect_refused(two, strlen(two), HS_EPARSE, "s.yaml:2:1: a second YAML document", NULL);
  const char *end_then_doc = "--- {solver: {dt_s: 1e-5}}\n...\n--- {}\n";
  expect_refused(end_then_doc, strlen(end_then_doc), HS_EPARSE, "second YAML document", NULL);
  hs_experiment_params p;
  hs_experiment_params_default(&p);
  hs_error err = {0};
  assert_int_equal(hs_scenario_read_string("%YAML 1.2\n---\nsolver: {dt_s: 2e-6}\n...\n", "s",
                                           &p, &err),
                   HS_OK);
  assert_true(p.solver.dt == 2e-6);
}

/* 5: NUL, as the escape \0 in a value or a key, or as a byte, is refused. */
static void test_5_nul_refused(void **state) {
  (void)state;
  const char *v = "plant:\n  supply_pressure_Pa: \"1e7\\0x\"\n";
  expect_refused(v, strlen(v), HS_EPARSE, "s.yaml:2:23: a NUL character", NULL);
  const char *k = "\"plant\\0x\":\n  supply_pressure_Pa: 1e7\n";
  expect_refused(k, strlen(k), HS_EPARSE, "s.yaml:1:1: a NUL character", NULL);
  const char *u = "solver:\n  dt_s: \"1e-5\\u0000\"\n";
  expect_refused(u, strlen(u), HS_EPARSE, "a NUL character", NULL);
  const char raw[] = "solver:\n  dt_s: 1e-5\0junk\n";
  expect_refused(raw, sizeof raw - 1, HS_EPARSE, "s.yaml:2:13: a NUL byte", NULL);
}

/* 6: sequences are read element by element. */
static void test_6_sequences_node_by_node(void **state) {
  (void)state;
  const char *one = "traj:\n  line:\n    end_m: [\"0.4, 0.5\"]\n";
  expect_refused(one, strlen(one), HS_EINVAL, "traj.line.end_m[0] = '0.4, 0.5': not a number",
                 NULL);
  const char *three = "traj:\n  line:\n    end_m: [0.4, 0.5, 0.6]\n";
  expect_refused(three, strlen(three), HS_EINVAL, "not a pair of numbers (more than 2", NULL);
  const char *scalar = "traj:\n  line:\n    end_m: 0.4, 0.5\n";
  expect_refused(scalar, strlen(scalar), HS_EINVAL, "expected a pair [a, b], got the scalar",
                 NULL);
  const char *nested = "traj:\n  waypoints:\n    points_m: [[0.5, 0.1], [0.6, [0.2]]]\n";
  expect_refused(nested, strlen(nested), HS_EINVAL, "points_m[1][1]: expected a number, got a "
                 "sequence", NULL);
  const char *flat = "traj:\n  waypoints:\n    points_m: [0.5, 0.1]\n";
  expect_refused(flat, strlen(flat), HS_EINVAL, "points_m[0]: expected a pair [a, b] of numbers, "
                 "got a scalar", NULL);

  /* 31 waypoints, each number written with 70+ digits: accepted, and each value is the
   * one the C library reads from the same digits */
  hs_test_text t = {0};
  hs_test_put(&t, "traj:\n  kind: waypoints\n  waypoints:\n    points_m: [");
  char xs[31][96], ys[31][96];
  for (int i = 0; i < 31; ++i) {
    snprintf(xs[i], sizeof xs[i], "0.%02d00000000000000000000000000000000000000000000000000000000"
             "0000000000001", 40 + i);
    snprintf(ys[i], sizeof ys[i], "-0.%02d0000000000000000000000000000000000000000000000000000000"
             "00000000000007", 10 + i);
    hs_test_put(&t, "%s[%s, %s]", i ? ", " : "", xs[i], ys[i]);
  }
  hs_test_put(&t, "]\n");
  assert_true(t.len > 4000);
  hs_experiment_params p;
  hs_experiment_params_default(&p);
  hs_error err = {0};
  int rc = hs_scenario_read_buffer(t.s, t.len, "w.yaml", NULL, &p, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  assert_int_equal(p.traj.waypoints.count, 31);
  for (int i = 0; i < 31; ++i) {
    assert_true(p.traj.waypoints.point[i][0] == strtod(xs[i], NULL));
    assert_true(p.traj.waypoints.point[i][1] == strtod(ys[i], NULL));
  }
  free(t.s);
}

/* 7: inputs that are not files, and pipes, with the size limit. */
static void test_7_devices_fifos_pipes(void **state) {
  (void)state;
  hs_experiment_params p;
  hs_error err = {0};
  assert_int_equal(hs_scenario_read_file("/dev/zero", &p, &err), HS_EIO);
  assert_non_null(strstr(err.msg, "/dev/zero: is a device, not a scenario file"));
  assert_int_equal(hs_scenario_read_file(g_dir, &p, &err), HS_EIO);
  assert_non_null(strstr(err.msg, "is a directory"));

  /* a FIFO nobody writes to: given up after wait_s (in a child, alarm as the guard) */
  char fifo[128];
  snprintf(fifo, sizeof fifo, "%s/fifo", g_dir);
  assert_int_equal(mkfifo(fifo, 0600), 0);
  pid_t pid = fork();
  assert_true(pid >= 0);
  if (pid == 0) {
    alarm(20);
    hs_scenario_options opt;
    hs_scenario_options_default(&opt);
    opt.wait_s = 0.2;
    hs_experiment_params q;
    hs_error e = {0};
    int r = hs_scenario_read_file_opt(fifo, &opt, &q, &e);
    _exit(r == HS_EIO && strstr(e.msg, "nothing to read for 0.2 s") ? 0 : 1);
  }
  int st;
  assert_int_equal(waitpid(pid, &st, 0), pid);
  assert_true(WIFEXITED(st) && WEXITSTATUS(st) == 0);

  /* the same FIFO with a writer reads */
  pid = fork();
  assert_true(pid >= 0);
  if (pid == 0) {
    int fd = open(fifo, O_WRONLY);
    const char *s = "solver: {duration_s: 0.125}\n";
    ssize_t w = fd >= 0 ? write(fd, s, strlen(s)) : -1;
    _exit(w == (ssize_t)strlen(s) ? 0 : 1);
  }
  hs_experiment_params_default(&p);
  int rc = hs_scenario_read_file(fifo, &p, &err);
  assert_int_equal(waitpid(pid, &st, 0), pid);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  assert_true(p.solver.duration == 0.125);

  /* stdin: params | params - gives the same text; run <(...) reads a pipe by name */
  assert_int_equal(hs_test_sh(g_dir, "'%1$s' params --set solver.duration_s=0.25 > a.txt && "
                      "'%1$s' params < a.txt > b.txt && '%1$s' params - < a.txt > c.txt && "
                      "'%1$s' params --set solver.duration_s=0.25 | '%1$s' params - > d.txt && "
                      "cmp a.txt c.txt && cmp a.txt d.txt",
                      hs_test_bin()),
                   0);
  assert_int_equal(hs_test_sh(g_dir, "bash -c \"'%1$s' params <('%1$s' params --set solver.duration_s=0.25) "
                      "> e.txt\" && cmp a.txt e.txt", hs_test_bin()), 0);
  /* a stream beyond the size limit, a device as stdin */
  assert_int_equal(hs_test_sh(g_dir, "head -c 1100000 /dev/zero | tr '\\0' '#' | '%s' params - > /dev/null",
                      hs_test_bin()), 2);
  hs_test_expect_stderr(g_dir, "hscara: params: stdin: more than 1048576 bytes");
  assert_int_equal(hs_test_sh(g_dir, "'%s' params - < /dev/null > /dev/null", hs_test_bin()), 2);
  hs_test_expect_stderr(g_dir, "stdin: is a device");
  assert_int_equal(hs_test_sh(g_dir, "'%s' params /dev/zero > /dev/null", hs_test_bin()), 2);
  hs_test_expect_stderr(g_dir, "/dev/zero: is a device");
}

/* 8: a quoted key made of '' escapes (the former library leaked 512 bytes on it; the
 * sanitizer build's leak check runs this). */
static void test_8_quoted_escape_key(void **state) {
  (void)state;
  const char *k = "'''''''''''''''''''''''''''''''''''''''''''''''''''''''''''''''': 1\n";
  expect_refused(k, strlen(k), HS_EINVAL, "unknown key ''''", NULL);
  hs_experiment_params p;
  hs_experiment_params_default(&p);
  hs_error err = {0};
  for (int i = 0; i < 100; ++i) assert_int_equal(hs_scenario_read_string(k, "s", &p, &err), HS_EINVAL);
}

/* ------------------------------------------------------------------ 9-13: messages */

/* 9: the documented maximum of sense.seed, INT_MAX, is accepted. */
static void test_9_int_max(void **state) {
  (void)state;
  hs_experiment_params p;
  hs_experiment_params_default(&p);
  hs_error err = {0};
  assert_int_equal(hs_param_set(&p, "sense.seed=2147483647", &err), HS_OK);
  assert_int_equal(p.sense.seed, INT_MAX);
  assert_int_equal(hs_scenario_read_string("sense: {seed: 2147483647}\n", "s", &p, &err), HS_OK);
  expect_set_error("sense.seed=2147483648", "not an integer", "[0, 2147483647]", NULL);
  expect_set_error("sense.seed=-1", "out of range", NULL);
}

/* 10: every printed range reads back to the key's exact bounds, and an inclusive bound
 * is accepted as printed. */
static void test_10_ranges_exact(void **state) {
  (void)state;
  int checked = 0;
  for (int i = 0; i < hs_param_count(); ++i) {
    const hs_param_info *a = hs_param_at(i);
    if (a->type == HS_PARAM_ENUM || a->type == HS_PARAM_BOOL) continue;
    char range[160], lo[80], hi[80];
    hs_param_range_text(a, range, sizeof range);
    const char *comma = strstr(range, ", ");
    assert_non_null(comma);
    snprintf(lo, sizeof lo, "%.*s", (int)(comma - range - 1), range + 1);
    snprintf(hi, sizeof hi, "%.*s", (int)(strlen(comma + 2) - 1), comma + 2);
    if (strtod(lo, NULL) != a->min || strtod(hi, NULL) != a->max)
      print_error("%s: range '%s' is not [%.17g, %.17g]\n", a->key, range, a->min, a->max);
    assert_true(strtod(lo, NULL) == a->min && strtod(hi, NULL) == a->max);
    hs_experiment_params p;
    hs_experiment_params_default(&p);
    hs_error err = {0};
    if (!(a->flags & HS_PARAM_MAX_OPEN) && (a->type == HS_PARAM_DOUBLE || a->type == HS_PARAM_INT)) {
      int rc = hs_param_parse(&p, a, hi, NULL, &err);
      if (rc) print_error("%s = %s: %s\n", a->key, hi, err.msg);
      assert_int_equal(rc, HS_OK);
    }
    ++checked;
  }
  if (checked < 150) print_error("only %d keys checked\n", checked);
  assert_true(checked > 150);
  expect_set_error("plant.arm.base_angle_rad=6.28319", "out of range",
                   "[-6.283185307179586, 6.283185307179586] rad", NULL);
}

/* 11: tiny, huge and long numbers get the right reason, or are read exactly. */
static void test_11_number_reasons(void **state) {
  (void)state;
  expect_set_error("plant.arm.base_angle_rad=1e-310", "too small", "2.2250738585072014e-308",
                   NULL);
  expect_set_error("plant.arm.base_angle_rad=1e-400", "too small", NULL);
  expect_set_error("plant.arm.base_angle_rad=-4.9e-324", "too small", NULL);
  expect_set_error("plant.supply_pressure_Pa=1e400", "too large", NULL);
  expect_set_error("plant.supply_pressure_Pa=inf", "not a finite number", NULL);
  expect_set_error("plant.supply_pressure_Pa=12 MPa", "not a number", NULL);
  expect_set_error("traj.line.end_m=[0.5, 1e-320]", "too small", NULL);
  const char *y = "traj:\n  line:\n    end_m: [0.5, 1e-330]\n";
  expect_refused(y, strlen(y), HS_EINVAL, "s.yaml:3:18: traj.line.end_m[1] = '1e-330': too small",
                 NULL);
  /* 80 characters: read as the C library reads them */
  const char *digits = "20700000.000000000000000000000000000000000000000000000000000000000000000000001";
  assert_true(strlen(digits) >= 64);
  char set[160];
  snprintf(set, sizeof set, "plant.supply_pressure_Pa=%s", digits);
  hs_experiment_params p;
  hs_experiment_params_default(&p);
  hs_error err = {0};
  assert_int_equal(hs_param_set(&p, set, &err), HS_OK);
  assert_true(p.plant.supply_pressure == strtod(digits, NULL));
  assert_true(hs_param_set(&p, "plant.arm.base_angle_rad=0", &err) == HS_OK);
}

/* 12: a section named where a key belongs: the message lists the section's keys. */
static void test_12_section_lists_keys(void **state) {
  (void)state;
  expect_set_error("plant=1", "'plant' is a section, not a key", "supply_pressure_Pa",
                   "valve1.*", "column.*", "arm.*", NULL);
  hs_experiment_params p;
  hs_experiment_params_default(&p);
  hs_error err = {0};
  assert_int_equal(hs_param_set(&p, "plant.valve2=1", &err), HS_EINVAL);
  /* every key of the section is named */
  for (int i = 0; i < hs_param_count(); ++i) {
    const char *k = hs_param_at(i)->key;
    if (strncmp(k, "plant.valve2.", 13) != 0) continue;
    if (!strstr(err.msg, k + 13)) print_error("'%s' lacks %s\n", err.msg, k);
    assert_non_null(strstr(err.msg, k + 13));
  }
  const char *y = "control:\n  joint1: 3\n";
  expect_refused(y, strlen(y), HS_EINVAL, "s.yaml:2:3: 'control.joint1' is a section", "kp",
                 "antiwindup", NULL);
}

/* 13: a backslash at the end of the file, inside an unclosed string. */
static void test_13_escape_at_end(void **state) {
  (void)state;
  const char *s = "plant:\n  supply_pressure_Pa: \"\\";
  expect_refused(s, strlen(s), HS_EPARSE, "s.yaml:2:", "the file ends inside the quoted string "
                 "begun at 2:23", "a '\\' with nothing to escape", NULL);
  expect_refused("a: \"abc", 7, HS_EPARSE, "ends inside the quoted string begun at 1:4", NULL);
  expect_refused("a: \"\\q\"", 7, HS_EPARSE, "unknown escape character", NULL);
}

/* ------------------------------------------------------------------ format, migration */

static void test_format_key(void **state) {
  (void)state;
  hs_experiment_params p;
  hs_experiment_params_default(&p);
  char *buf = NULL;
  size_t len = 0;
  FILE *f = open_memstream(&buf, &len);
  assert_non_null(f);
  assert_int_equal(hs_scenario_write(f, &p, NULL), HS_OK);
  assert_int_equal(fclose(f), 0);
  char want[32];
  snprintf(want, sizeof want, "\nformat: %d ", HS_SCENARIO_FORMAT);
  assert_non_null(strstr(buf, want));
  free(buf);
  hs_error err = {0};
  assert_int_equal(hs_scenario_read_string("format: 0\nsolver: {dt_s: 2e-6}\n", "s", &p, &err),
                   HS_OK);
  const char *newer = "format: 99\n";
  expect_refused(newer, strlen(newer), HS_EINVAL, "format: 99 is newer than this hscara reads",
                 NULL);
  expect_refused("format: one\n", 12, HS_EINVAL, "format: expected the scenario format number",
                 NULL);
  expect_refused("format: 1\nformat: 1\n", 20, HS_EPARSE, "duplicate key 'format'", NULL);
}

/* The built-in table is empty so far (no key has changed since files were versioned),
 * so the mechanism is tested with a table of its own: a rename and a removal made in
 * format 1, which unversioned (format 0) files predate. */
static void test_migration_table(void **state) {
  (void)state;
  static const hs_param_migration table[] = {
      {"plant.supply_Pa", "plant.supply_pressure_Pa", 1, "the unit suffix names a gauge pressure"},
      {"plant.valve1.hysteresis", NULL, 1, "hysteresis is part of spool_rate_limit_1_s"},
      {NULL, NULL, 0, NULL}};
  hs_scenario_options opt;
  hs_scenario_options_default(&opt);
  opt.migrations = table;
  hs_experiment_params p;
  hs_experiment_params_default(&p);
  hs_error err = {0};
  /* a file older than the rename keeps working */
  const char *old = "format: 0\nplant:\n  supply_Pa: 1.5e7\n";
  assert_int_equal(hs_scenario_read_buffer(old, strlen(old), "s", &opt, &p, &err), HS_OK);
  assert_true(p.plant.supply_pressure == 1.5e7);
  const char *unversioned = "plant: {supply_Pa: 1.25e7}\n";
  assert_int_equal(hs_scenario_read_buffer(unversioned, strlen(unversioned), "s", &opt, &p, &err),
                   HS_OK);
  assert_true(p.plant.supply_pressure == 1.25e7);
  /* old and new name both set: a duplicate */
  const char *both = "plant: {supply_Pa: 1e7, supply_pressure_Pa: 2e7}\n";
  assert_int_equal(hs_scenario_read_buffer(both, strlen(both), "s", &opt, &p, &err), HS_EPARSE);
  assert_non_null(strstr(err.msg, "duplicate key 'plant.supply_pressure_Pa'"));
  /* a file that claims the newer format is told the new name; a removed key fails */
  const char *claims = "format: 1\nplant: {supply_Pa: 1e7}\n";
  assert_int_equal(hs_scenario_read_buffer(claims, strlen(claims), "s", &opt, &p, &err),
                   HS_EINVAL);
  if (!strstr(err.msg, "s:2:9: 'plant.supply_Pa' was renamed")) print_error("%s\n", err.msg);
  assert_non_null(strstr(err.msg, "s:2:9: 'plant.supply_Pa' was renamed to "
                                  "'plant.supply_pressure_Pa' in scenario format 1"));
  const char *removed = "plant:\n  valve1: {hysteresis: 0.01}\n";
  assert_int_equal(hs_scenario_read_buffer(removed, strlen(removed), "s", &opt, &p, &err),
                   HS_EINVAL);
  assert_non_null(strstr(err.msg, "'plant.valve1.hysteresis' was removed in scenario format 1: "
                                  "hysteresis is part of"));
  /* without the table the old name is just unknown */
  assert_int_equal(hs_scenario_read_string(unversioned, "s", &p, &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "unknown key 'plant.supply_Pa'"));
  /* the built-in table: every entry names a key that no longer exists and a replacement
   * that does */
  for (const hs_param_migration *m = hs_param_migrations(); m->old_key; ++m) {
    assert_null(hs_param_find(m->old_key));
    if (m->new_key) assert_non_null(hs_param_find(m->new_key));
    assert_true(m->format >= 1 && m->format <= HS_SCENARIO_FORMAT);
  }
}

/* Found by fuzz_scenario: the anchor of a mapping was copied, at the mapping's end, from
 * the text arena into the arena itself, and when that copy made the arena grow it read
 * freed memory. An anchored mapping with a value of 1,900 to 2,300 digits: for one of
 * the lengths the copy crosses the arena's capacity (the sanitizer build sees a stale
 * read); for all, both valves get the value the C library reads from those digits. */
static void test_anchor_after_arena_growth(void **state) {
  (void)state;
  static char digits[2400];
  for (size_t n = 1900; n <= 2300; ++n) {
    memcpy(digits, "0.0005", 6);
    memset(digits + 6, '0', n);
    strcpy(digits + 6 + n, "1");
    hs_test_text t = {0};
    hs_test_put(&t, "plant:\n  valve1: &v {rated_flow_m3_s: %s, spool_wn_rad_s: 900}\n  valve2: *v\n",
        digits);
    hs_experiment_params p;
    hs_experiment_params_default(&p);
    hs_error err = {0};
    int rc = hs_scenario_read_buffer(t.s, t.len, "s.yaml", NULL, &p, &err);
    if (rc) print_error("%s\n", err.msg);
    assert_int_equal(rc, HS_OK);
    assert_true(p.plant.valve[0].rated_flow == strtod(digits, NULL));
    assert_true(p.plant.valve[1].rated_flow == strtod(digits, NULL));
    assert_true(p.plant.valve[1].spool_wn == 900);
    free(t.s);
  }
}

/* A failed read leaves the parameters as they were. */
static void test_failed_read_changes_nothing(void **state) {
  (void)state;
  hs_experiment_params p, before;
  hs_experiment_params_default(&p);
  before = p;
  hs_error err = {0};
  const char *t = "base: rig-p2\nsolver: {duration_s: 3}\nplant: {supply_pressure_Pa: -1}\n";
  assert_int_equal(hs_scenario_read_string(t, "s", &p, &err), HS_EINVAL);
  assert_memory_equal(&p, &before, sizeof p);
}

static int setup(void **state) {
  (void)state;
  return hs_test_scratch_make(g_dir, sizeof g_dir, "hostile");
}

static int teardown(void **state) {
  (void)state;
  return hs_test_scratch_remove(g_dir);
}

/* A path holding the characters YAML reads as line breaks (U+2028 \\L and U+2029 \\P,
 * found by fuzz_scenario): printed and read back, the value is the same bytes (raw inside
 * quotes a reader folds them into a space). */
static void test_line_separators_print_and_read_back(void **state) {
  (void)state;
  hs_experiment_params p, q;
  hs_experiment_params_default(&p);
  hs_experiment_params_default(&q);
  hs_error err = {0};
  const char *text = "traj:\n  kind: table\n  table: {file: \"a \\L b \\P c.csv\"}\n";
  assert_int_equal(hs_scenario_read_string(text, "s", &p, &err), HS_OK);
  assert_string_equal(p.traj.table.file, "a \xE2\x80\xA8 b \xE2\x80\xA9 c.csv");
  /* U+0085 is a C1 control character: refused with the others */
  assert_int_not_equal(hs_scenario_read_string("traj:\n  table: {file: \"a\\Nb.csv\"}\n", "s", &q,
                                               &err), HS_OK);
  char *buf = NULL;
  size_t len = 0;
  FILE *f = open_memstream(&buf, &len);
  assert_non_null(f);
  assert_int_equal(hs_scenario_write(f, &p, "t"), 0);
  assert_int_equal(fclose(f), 0);
  int rc = hs_scenario_read_string(buf, "printed", &q, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  assert_string_equal(q.traj.table.file, p.traj.table.file);
  free(buf);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_1_truncated_directive_does_not_hang),
      cmocka_unit_test(test_2_failed_parse_is_never_empty),
      cmocka_unit_test(test_3_limits),
      cmocka_unit_test(test_3_many_keys_fail_at_the_first),
      cmocka_unit_test(test_4_one_document),
      cmocka_unit_test(test_5_nul_refused),
      cmocka_unit_test(test_6_sequences_node_by_node),
      cmocka_unit_test(test_7_devices_fifos_pipes),
      cmocka_unit_test(test_8_quoted_escape_key),
      cmocka_unit_test(test_9_int_max),
      cmocka_unit_test(test_10_ranges_exact),
      cmocka_unit_test(test_11_number_reasons),
      cmocka_unit_test(test_12_section_lists_keys),
      cmocka_unit_test(test_13_escape_at_end),
      cmocka_unit_test(test_format_key),
      cmocka_unit_test(test_migration_table),
      cmocka_unit_test(test_anchor_after_arena_growth),
      cmocka_unit_test(test_failed_read_changes_nothing),
      cmocka_unit_test(test_line_separators_print_and_read_back),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
