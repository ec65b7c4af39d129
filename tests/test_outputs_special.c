/* Outputs whose destination is not a plain new file (docs/io.md, "Where an output goes"),
 * the hscara tool ($HSCARA_BIN) run on each:
 *   - a FIFO as -o of run (CSV and MAT), results --csv and params is written as a stream:
 *     a reader at the other end gets exactly what a regular file gets, the FIFO is still a
 *     FIFO afterwards, and no scratch file stays in $TMPDIR;
 *   - a link to /dev/null stays a link and /dev/null a device; a link to this process's
 *     standard output (/proc/self/fd/1, what /dev/stdout is) writes into that descriptor
 *     where it stands (after what a shell already wrote there); a link to a regular file
 *     stays a link and the file it points to gets the output; a link to nothing, a
 *     directory, and another user's link in a sticky shared directory are refused;
 *   - `results -o FILE` never touches FILE.tmp, neither a file nor a symbolic link there;
 *   - `hscara fmu` puts no name into a shell (run from a directory named
 *     w';cd ..;touch X;'w no X appears, and the FMU is a valid zip with its members) and
 *     SIGTERM or SIGHUP at any moment leave nothing but, at most, the complete FMU;
 *   - a failed run and a failed report take away the output directory they made (and
 *     never one that was there);
 *   - a full disk while a sweep creates its database (fault injection:
 *     tests/faultinject/hs_fault.c) leaves no file and names the reason. */
#define _GNU_SOURCE
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "testutil.h"

static char g_dir[256];
static char g_bin[2048];

/* ------------------------------------------------------------------ helpers */

/* A shell line in the scratch directory (stderr into err.txt): its exit status. */
#define SH(...) hs_test_sh(g_dir, __VA_ARGS__)

static void path_of(char *out, size_t n, const char *name) {
  snprintf(out, n, "%s/%s", g_dir, name);
}

static char *slurp(const char *name) {
  char p[600];
  path_of(p, sizeof p, name);
  return hs_test_slurp(p);
}

static void put(const char *name, const char *text) {
  char p[600];
  path_of(p, sizeof p, name);
  hs_test_write_file(p, text, strlen(text));
}

static mode_t lmode(const char *name) {
  char p[600];
  struct stat st;
  path_of(p, sizeof p, name);
  return lstat(p, &st) == 0 ? st.st_mode : 0;
}

static int exists(const char *name) {
  char p[600];
  struct stat st;
  path_of(p, sizeof p, name);
  return lstat(p, &st) == 0;
}

static void expect_link(const char *name, const char *target) {
  char p[600], t[600];
  path_of(p, sizeof p, name);
  ssize_t k = readlink(p, t, sizeof t - 1);
  if (k < 0) print_error("%s is no longer a symbolic link\n", name);
  assert_true(k > 0);
  t[k] = '\0';
  assert_string_equal(t, target);
}

/* Text from the first line not starting with '#' on (a record's data without its
 * provenance, which names the command line). */
static const char *data_part(const char *s) {
  while (*s == '#') {
    const char *nl = strchr(s, '\n');
    if (!nl) return "";
    s = nl + 1;
  }
  return s;
}

/* Names in dir (relative to the scratch directory) other than . and .., each once
 * separated by '/', into out; how many. */
static int listing(const char *sub, char *out, size_t n) {
  char p[600];
  path_of(p, sizeof p, sub);
  DIR *d = opendir(p);
  if (!d) return -1;
  int count = 0;
  out[0] = '\0';
  struct dirent *e;
  while ((e = readdir(d)) != NULL) {
    if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, "..")) continue;
    size_t l = strlen(out);
    snprintf(out + l, n - l, "%s/", e->d_name);
    ++count;
  }
  closedir(d);
  return count;
}

static const char *k_small_study = "scenario: rig-p2\nset:\n  solver.duration_s: 0.05\n"
                                   "grid:\n  keys:\n    control.joint1.kp: [5, 6]\n";

/* ------------------------------------------------------------------ FIFOs */

static void test_fifo_is_written_as_a_stream(void **state) {
  (void)state;
  /* run: the CSV record through the FIFO equals the record written to a file */
  assert_int_equal(SH("'%s' run arm-step -q -o ref.csv", g_bin), 0);
  assert_int_equal(SH("mkfifo p.csv"), 0);
  assert_int_equal(SH("timeout 10 cat p.csv > got.csv & '%s' run arm-step -q -o p.csv; "
                      "st=$?; wait; exit $st", g_bin), 0);
  assert_true(S_ISFIFO(lmode("p.csv")));
  char *ref = slurp("ref.csv"), *got = slurp("got.csv");
  assert_non_null(ref);
  assert_non_null(got);
  assert_true(strlen(data_part(ref)) > 1000);
  assert_string_equal(data_part(got), data_part(ref));
  free(ref);
  free(got);

  /* results --csv: the same bytes as on standard output */
  put("small.yaml", k_small_study);
  assert_int_equal(SH("'%s' sweep small.yaml -o small.db -q", g_bin), 0);
  assert_int_equal(SH("'%s' results small.db --csv > ref2.csv", g_bin), 0);
  assert_int_equal(SH("mkfifo q.csv"), 0);
  assert_int_equal(SH("timeout 10 cat q.csv > got2.csv & '%s' results small.db --csv -o q.csv; "
                      "st=$?; wait; exit $st", g_bin), 0);
  assert_true(S_ISFIFO(lmode("q.csv")));
  ref = slurp("ref2.csv");
  got = slurp("got2.csv");
  assert_non_null(ref);
  assert_non_null(got);
  assert_non_null(strstr(ref, "# hscara-results 1"));
  assert_string_equal(got, ref);
  free(ref);
  free(got);

  /* params, and a MAT file (matio writes it by name: through a scratch file in $TMPDIR
   * that is gone afterwards) */
  assert_int_equal(SH("mkfifo s.yaml p.mat && mkdir -p tmp"), 0);
  assert_int_equal(SH("'%s' params arm-step > ref3.yaml", g_bin), 0);
  assert_int_equal(SH("timeout 10 cat s.yaml > got3.yaml & '%s' params arm-step -o s.yaml; "
                      "st=$?; wait; exit $st", g_bin), 0);
  assert_int_equal(SH("cmp ref3.yaml got3.yaml"), 0);
  assert_int_equal(SH("timeout 10 cat p.mat > got.mat & TMPDIR='%s/tmp' '%s' run arm-step -q "
                      "-o p.mat; st=$?; wait; exit $st", g_dir, g_bin), 0);
  assert_true(S_ISFIFO(lmode("s.yaml")) && S_ISFIFO(lmode("p.mat")));
  char mat[600];
  size_t mat_len = 0;
  path_of(mat, sizeof mat, "got.mat");
  got = hs_test_read_file(mat, &mat_len);
  assert_non_null(got);
  assert_true(mat_len > 128); /* a MAT 5 header: version 0x0100, endian "IM" at 124 */
  assert_memory_equal(got + 124, "\0\001IM", 4);
  free(got);
  char names[4096];
  assert_int_equal(listing("tmp", names, sizeof names), 0);
  assert_int_equal(SH("rm -rf p.csv q.csv s.yaml p.mat tmp ref*.* got*.* small.*"), 0);
}

/* ------------------------------------------------------------------ links, devices */

static void test_links_and_devices(void **state) {
  (void)state;
  /* a link to /dev/null: written into the device; link and device stay what they are */
  assert_int_equal(SH("ln -s /dev/null null.csv"), 0);
  assert_int_equal(SH("'%s' run arm-step -q -o null.csv", g_bin), 0);
  expect_link("null.csv", "/dev/null");
  struct stat st;
  assert_int_equal(stat("/dev/null", &st), 0);
  assert_true(S_ISCHR(st.st_mode));

  /* a link to the process's own standard output (as /dev/stdout is): the descriptor as
   * the shell opened it, for appending after what the shell wrote */
  assert_int_equal(SH("ln -s /proc/self/fd/1 out.yaml"), 0);
  assert_int_equal(SH("'%s' params arm-step > ref.yaml", g_bin), 0);
  assert_int_equal(SH("{ echo first line; '%s' params arm-step -o out.yaml; } > both.yaml",
                      g_bin), 0);
  expect_link("out.yaml", "/proc/self/fd/1");
  char *ref = slurp("ref.yaml"), *both = slurp("both.yaml");
  assert_non_null(ref);
  assert_non_null(both);
  assert_memory_equal(both, "first line\n", 11);
  assert_string_equal(both + 11, ref);
  free(both);

  /* a link to a regular file: the link stays, the file it points to is replaced */
  put("real.yaml", "old\n");
  assert_int_equal(SH("ln -s real.yaml link.yaml"), 0);
  assert_int_equal(SH("'%s' params arm-step -o link.yaml", g_bin), 0);
  expect_link("link.yaml", "real.yaml");
  char *real = slurp("real.yaml");
  assert_non_null(real);
  assert_string_equal(real, ref);
  free(real);
  free(ref);

  /* refused before anything is written: a link to nothing, a directory */
  assert_int_equal(SH("ln -s nothing.yaml dangling.yaml && mkdir adir"), 0);
  assert_int_equal(SH("'%s' params arm-step -o dangling.yaml", g_bin), 2);
  hs_test_expect_stderr(g_dir, "dangling.yaml: a symbolic link to nothing");
  expect_link("dangling.yaml", "nothing.yaml");
  assert_false(exists("nothing.yaml"));
  assert_int_equal(SH("'%s' params arm-step -o adir", g_bin), 2);
  hs_test_expect_stderr(g_dir, "adir: a directory: no output is written over it");
  char names[4096];
  assert_int_equal(listing("adir", names, sizeof names), 0);

  /* another user's link in a sticky, world-writable directory is not followed (root
   * can make one: lchown) */
  if (geteuid() == 0) {
    assert_int_equal(SH("mkdir shared && chmod 1777 shared && ln -s ../victim.yaml "
                        "shared/trap.yaml && chown -h 4242 shared/trap.yaml"), 0);
    put("victim.yaml", "victim\n");
    assert_int_equal(SH("'%s' params arm-step -o shared/trap.yaml", g_bin), 2);
    hs_test_expect_stderr(g_dir, "shared/trap.yaml: a symbolic link of another user (uid 4242)");
    char *v = slurp("victim.yaml");
    assert_non_null(v);
    assert_string_equal(v, "victim\n");
    free(v);
    expect_link("shared/trap.yaml", "../victim.yaml");
  } else {
    print_message("not root: another user's link in a sticky directory not tested\n");
  }
  /* nothing temporary anywhere */
  assert_int_equal(SH("! ls -a | grep -q tmp-"), 0);
  assert_int_equal(SH("rm -rf null.csv out.yaml ref.yaml both.yaml real.yaml link.yaml "
                      "dangling.yaml adir shared victim.yaml"), 0);
}

/* ------------------------------------------------------------------ results -o FILE */

static void test_results_output_leaves_tmp_names_alone(void **state) {
  (void)state;
  put("small.yaml", k_small_study);
  assert_int_equal(SH("'%s' sweep small.yaml -o r.db -q && '%s' results r.db --csv > ref.csv",
                      g_bin, g_bin), 0);
  /* a file at FILE.tmp is not destroyed, a link at FILE.tmp is not followed */
  put("out.csv.tmp", "mine\n");
  put("victim.txt", "victim\n");
  assert_int_equal(SH("ln -s victim.txt out2.csv.tmp"), 0);
  assert_int_equal(SH("'%s' results r.db --csv -o out.csv", g_bin), 0);
  assert_int_equal(SH("'%s' results r.db --csv -o out2.csv", g_bin), 0);
  char *t = slurp("out.csv.tmp"), *v = slurp("victim.txt");
  assert_non_null(t);
  assert_non_null(v);
  assert_string_equal(t, "mine\n");
  assert_string_equal(v, "victim\n");
  free(t);
  free(v);
  expect_link("out2.csv.tmp", "victim.txt");
  assert_int_equal(SH("cmp ref.csv out.csv && cmp ref.csv out2.csv"), 0);
  /* the table and the sensitivity ranking go the same way */
  assert_int_equal(SH("'%s' results r.db -o table.txt && grep -q 'cases stored' table.txt",
                      g_bin), 0);
  assert_int_equal(SH("! ls -a | grep -q 'tmp-'"), 0);
  assert_int_equal(SH("rm -rf small.yaml r.db* ref.csv out.csv* out2.csv* victim.txt "
                      "table.txt"), 0);
}

/* ------------------------------------------------------------------ fmu */

/* Runs argv in dir (no shell), stdout into out (may be NULL), stderr to /dev/null; the
 * exit status, or 128 + the signal. */
static int run_argv(const char *dir, char *const argv[], char *out, size_t n) {
  int fds[2];
  assert_int_equal(pipe(fds), 0);
  pid_t pid = fork();
  assert_true(pid >= 0);
  if (pid == 0) {
    int null = open("/dev/null", O_WRONLY);
    if (chdir(dir) != 0) _exit(126);
    dup2(fds[1], STDOUT_FILENO);
    dup2(null, STDERR_FILENO);
    close(fds[0]);
    execv(argv[0], argv);
    _exit(127);
  }
  close(fds[1]);
  size_t len = 0;
  char buf[4096];
  ssize_t k;
  while ((k = read(fds[0], buf, sizeof buf)) > 0)
    if (out && len + 1 < n) {
      size_t c = (size_t)k < n - 1 - len ? (size_t)k : n - 1 - len;
      memcpy(out + len, buf, c);
      len += c;
    }
  close(fds[0]);
  if (out) out[len] = '\0';
  int st;
  assert_int_equal(waitpid(pid, &st, 0), pid);
  return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}

/* hscara_plant.so beside the tool and libzip in the build: `hscara fmu` can work. */
static int fmu_available(void) {
  const char *z = getenv("HSCARA_HAVE_LIBZIP");
  if (!z || strcmp(z, "1") != 0) {
    print_message("hscara built without libzip: hscara fmu not tested\n");
    return 0;
  }
  char so[2100];
  snprintf(so, sizeof so, "%s", g_bin);
  char *slash = strrchr(so, '/');
  snprintf(slash + 1, sizeof so - (size_t)(slash + 1 - so), "hscara_plant.so");
  if (access(so, R_OK) != 0) {
    print_message("no %s: hscara fmu not tested\n", so);
    return 0;
  }
  return 1;
}

static void test_fmu_without_a_shell(void **state) {
  (void)state;
  if (!fmu_available()) return;
  const char *hostile = "w';cd ..;touch X;'w";
  char dir[600];
  path_of(dir, sizeof dir, "h");
  assert_int_equal(mkdir(dir, 0777), 0);
  snprintf(dir, sizeof dir, "%s/h/%s", g_dir, hostile);
  assert_int_equal(mkdir(dir, 0777), 0);
  char *fmu[] = {g_bin, "fmu", "arm-step", "-q", "-o", "x.fmu", NULL};
  const int status = run_argv(dir, fmu, NULL, 0);
  char names[4096];
  assert_int_equal(listing("h", names, sizeof names), 1); /* no X beside the directory */
  char sub[700];
  snprintf(sub, sizeof sub, "h/%s", hostile);
  listing(sub, names, sizeof names);
  assert_string_equal(names, "x.fmu/"); /* nor in it: only the FMU */
  assert_int_equal(status, 0);
  /* a valid zip holding the model description, checked by Info-ZIP's unzip */
  char *test[] = {"/usr/bin/unzip", "-tq", "x.fmu", NULL};
  char out[8192];
  assert_int_equal(run_argv(dir, test, out, sizeof out), 0);
  char *list[] = {"/usr/bin/unzip", "-Z1", "x.fmu", NULL};
  assert_int_equal(run_argv(dir, list, out, sizeof out), 0);
  assert_non_null(strstr(out, "modelDescription.xml\n"));
  assert_non_null(strstr(out, "binaries/linux64/hscara_plant.so\n"));
  assert_int_equal(SH("rm -rf h"), 0);
}

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void test_fmu_signal_leaves_nothing(void **state) {
  (void)state;
  if (!fmu_available()) return;
  char dir[600];
  path_of(dir, sizeof dir, "sig");
  assert_int_equal(mkdir(dir, 0777), 0);
  char *fmu[] = {g_bin, "fmu", "arm-step", "-q", "-o", "x.fmu", NULL};
  double t0 = now_s();
  assert_int_equal(run_argv(dir, fmu, NULL, 0), 0);
  const double whole = now_s() - t0; /* s, one export */
  assert_int_equal(SH("rm sig/x.fmu"), 0);
  const int sigs[2] = {SIGTERM, SIGHUP};
  int killed = 0;
  for (int s = 0; s < 2; ++s)
    for (int k = 1; k <= 12; ++k) { /* signals spread over the export */
      pid_t pid = fork();
      assert_true(pid >= 0);
      if (pid == 0) {
        int null = open("/dev/null", O_WRONLY);
        dup2(null, STDOUT_FILENO);
        dup2(null, STDERR_FILENO);
        if (chdir(dir) != 0) _exit(126);
        execv(g_bin, fmu);
        _exit(127);
      }
      struct timespec d = {0, (long)(1e9 * whole * k / 13.0)};
      nanosleep(&d, NULL);
      kill(pid, sigs[s]);
      int st;
      assert_int_equal(waitpid(pid, &st, 0), pid);
      killed += WIFSIGNALED(st);
      char names[4096];
      int n = listing("sig", names, sizeof names);
      if (n != 0 && strcmp(names, "x.fmu/") != 0)
        print_error("signal %d after %.0f ms left: %s\n", sigs[s], 1e3 * whole * k / 13.0,
                    names);
      assert_true(n == 0 || strcmp(names, "x.fmu/") == 0);
      if (n == 1) { /* finished before the signal: then complete */
        char *test[] = {"/usr/bin/unzip", "-tq", "x.fmu", NULL};
        assert_int_equal(run_argv(dir, test, NULL, 0), 0);
        assert_int_equal(SH("rm sig/x.fmu"), 0);
      }
    }
  if (killed == 0) print_error("every export finished before its signal\n");
  assert_true(killed > 0);
  assert_int_equal(SH("rm -rf sig"), 0);
}

/* ------------------------------------------------------------------ directories */

static const char *k_diverging =
    "arm-step --set solver.dt_s=1e-2 --set solver.output_interval_s=1e-2";

/* The fault-injection shim's environment: the first write (and every later one) of files
 * whose path contains match fails with ENOSPC. */
static const char *full_disk(const char *match) {
  static char env[3000];
  const char *shim = getenv("HSCARA_FAULT_SHIM");
  const char *asan = getenv("ASAN_OPTIONS");
  assert_non_null(shim);
  snprintf(env, sizeof env,
           "env LD_PRELOAD='%s' ASAN_OPTIONS='%s%sverify_asan_link_order=0' "
           "HSCARA_FAULT_MATCH='%s' HSCARA_FAULT_AT=1 HSCARA_FAULT_STICKY=1 "
           "HSCARA_FAULT_ERRNO=ENOSPC",
           shim, asan ? asan : "", asan && *asan ? ":" : "", match);
  return env;
}

static void test_failed_commands_take_their_directory_away(void **state) {
  (void)state;
  /* a run that fails: the directories it made go, one that was there stays */
  assert_int_equal(SH("'%s' run %s -q -o made/deeper", g_bin, k_diverging), 1);
  assert_false(exists("made"));
  assert_int_equal(SH("mkdir had"), 0);
  assert_int_equal(SH("'%s' run %s -q -o had/sub", g_bin, k_diverging), 1);
  assert_true(S_ISDIR(lmode("had")));
  assert_false(exists("had/sub"));
  /* a run whose record cannot be written (a full disk) */
  assert_int_equal(SH("%s '%s' run arm-step -q -o full/run", full_disk("full/run/"), g_bin), 2);
  hs_test_expect_stderr(g_dir, "No space left on device");
  assert_false(exists("full"));
  /* a report whose page cannot be written */
  const char *uplot = getenv("HSCARA_HAVE_UPLOT");
  if (uplot && strcmp(uplot, "1") == 0) {
    assert_int_equal(SH("'%s' run arm-step -q -o rec.csv", g_bin), 0);
    assert_int_equal(SH("%s '%s' report rec.csv -q -o rep/x", full_disk("rep/x/"), g_bin), 2);
    hs_test_expect_stderr(g_dir, "No space left on device");
    assert_false(exists("rep"));
  } else {
    print_message("no uPlot in this build: the report's directory not tested\n");
  }
  assert_int_equal(SH("rm -rf had rec.csv"), 0);
}

/* ------------------------------------------------------------------ database */

static void test_database_on_a_full_disk(void **state) {
  (void)state;
  put("small.yaml", k_small_study);
  assert_int_equal(SH("%s '%s' sweep small.yaml -o full.db -q", full_disk("full.db"), g_bin), 2);
  hs_test_expect_stderr(g_dir, "full.db: cannot create the database: No space left on device");
  assert_int_equal(SH("! ls -a | grep -q full.db"), 0); /* no file, no temporary, no journal */
  /* and with room, the same command makes it */
  assert_int_equal(SH("'%s' sweep small.yaml -o full.db -q && '%s' results full.db | grep -q "
                      "'2 cases stored'", g_bin, g_bin), 0);
  /* a FIFO is not a database */
  assert_int_equal(SH("mkfifo f.db && '%s' sweep small.yaml -o f.db -q", g_bin), 2);
  hs_test_expect_stderr(g_dir, "f.db: not a regular file");
  assert_true(S_ISFIFO(lmode("f.db")));
  assert_int_equal(SH("rm -rf small.yaml full.db* f.db"), 0);
}

static int setup(void **state) {
  (void)state;
  hs_test_tool_path(g_bin, sizeof g_bin);
  if (hs_test_scratch_make(g_dir, sizeof g_dir, "outspecial")) return -1;
  setenv("SOURCE_DATE_EPOCH", "1767225600", 1);
  return hs_test_lsan_for_children(g_dir);
}

static int teardown(void **state) {
  (void)state;
  return hs_test_scratch_remove(g_dir);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_fifo_is_written_as_a_stream),
      cmocka_unit_test(test_links_and_devices),
      cmocka_unit_test(test_results_output_leaves_tmp_names_alone),
      cmocka_unit_test(test_fmu_without_a_shell),
      cmocka_unit_test(test_fmu_signal_leaves_nothing),
      cmocka_unit_test(test_failed_commands_take_their_directory_away),
      cmocka_unit_test(test_database_on_a_full_disk),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
