/* `hscara sweep` and `hscara results` end to end (the binary in $HSCARA_BIN):
 *   - a sweep killed with SIGKILL part-way and run again ends with every case exactly
 *     once, each equal (every column but the wall times) to an uninterrupted -j 1 run;
 *   - -j 2, and mpirun -n 2 when MPI is built in (not under the sanitizers), write the
 *     same database content as -j 1;
 *   - a diverging case and one past case_timeout_s are stored as failed with their
 *     messages while the others finish;
 *   - a database of another study is refused (exit 2) and --new starts afresh; a foreign
 *     SQLite file is never touched; a bad study file exits 2 naming the key and the line
 *     and creates no database;
 *   - --keep-records keeps one record per case; results --csv has one row per case;
 *     --plot writes PNG figures with their CSV. */
#define _POSIX_C_SOURCE 200809L
#include <dirent.h>
#include <math.h>
#include <signal.h>
#include <sqlite3.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "hscara/results.h"
#include "hscara/sweep.h"
#include "testutil.h"

#if defined(__SANITIZE_ADDRESS__)
#define HS_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define HS_TEST_ASAN 1
#endif
#endif

static char g_bin[2048];
static char g_dir[64];
static char g_err[1 << 14];

static void slurp(const char *path, char *buf, size_t n) {
  buf[0] = '\0';
  FILE *f = fopen(path, "r");
  if (!f) return;
  size_t len = fread(buf, 1, n - 1, f);
  buf[len] = '\0';
  fclose(f);
}

/* Runs "PREFIX hscara ARGS" in the scratch directory; returns the exit status. */
static int run(const char *prefix, const char *fmt, ...) {
  char args[2048], cmd[8192];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(args, sizeof args, fmt, ap);
  va_end(ap);
  snprintf(cmd, sizeof cmd, "cd '%s' && %s '%s' %s >out.txt 2>err.txt", g_dir, prefix, g_bin, args);
  int st = system(cmd);
  char path[256];
  snprintf(path, sizeof path, "%s/err.txt", g_dir);
  slurp(path, g_err, sizeof g_err);
  assert_true(st != -1 && WIFEXITED(st));
  return WEXITSTATUS(st);
}

static void write_file(const char *name, const char *text) {
  char path[256];
  snprintf(path, sizeof path, "%s/%s", g_dir, name);
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  fputs(text, f);
  fclose(f);
}

static void expect_err(const char *frag) {
  if (!strstr(g_err, frag)) print_error("stderr '%s' lacks '%s'\n", g_err, frag);
  assert_non_null(strstr(g_err, frag));
}

static sqlite3 *open_db(const char *name) {
  char path[256];
  snprintf(path, sizeof path, "%s/%s", g_dir, name);
  sqlite3 *db = NULL;
  assert_int_equal(sqlite3_open_v2(path, &db, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
  sqlite3_busy_timeout(db, 5000);
  return db;
}

static long query_long(const char *name, const char *sql) {
  sqlite3 *db = open_db(name);
  sqlite3_stmt *st;
  long v = -1;
  if (sqlite3_prepare_v2(db, sql, -1, &st, NULL) == SQLITE_OK) {
    if (sqlite3_step(st) == SQLITE_ROW) v = sqlite3_column_int64(st, 0);
    sqlite3_finalize(st);
  }
  sqlite3_close(db);
  return v;
}

/* Every case exactly once: ids 0 .. n-1, n rows. */
static void expect_every_case_once(const char *name, long n) {
  assert_int_equal(query_long(name, "SELECT count(*) FROM cases"), n);
  assert_int_equal(query_long(name, "SELECT count(DISTINCT id) FROM cases"), n);
  assert_int_equal(query_long(name, "SELECT min(id) FROM cases"), 0);
  assert_int_equal(query_long(name, "SELECT max(id) FROM cases"), n - 1);
}

static int machine_dependent(const char *col) {
  return strcmp(col, "wall_time_s") == 0 || strcmp(col, "wall_time") == 0 ||
         strcmp(col, "realtime_factor") == 0;
}

/* The cases tables of a and b are equal in every column but the wall times. */
static void expect_same_cases(const char *a, const char *b) {
  sqlite3 *da = open_db(a), *db = open_db(b);
  sqlite3_stmt *sa, *sb;
  const char *q = "SELECT * FROM cases ORDER BY id";
  assert_int_equal(sqlite3_prepare_v2(da, q, -1, &sa, NULL), SQLITE_OK);
  assert_int_equal(sqlite3_prepare_v2(db, q, -1, &sb, NULL), SQLITE_OK);
  const int nc = sqlite3_column_count(sa);
  assert_int_equal(nc, sqlite3_column_count(sb));
  long rows = 0, compared = 0;
  for (;;) {
    int ra = sqlite3_step(sa), rb = sqlite3_step(sb);
    assert_int_equal(ra, rb);
    if (ra != SQLITE_ROW) break;
    ++rows;
    for (int c = 0; c < nc; ++c) {
      const char *name = sqlite3_column_name(sa, c);
      assert_string_equal(name, sqlite3_column_name(sb, c));
      if (machine_dependent(name)) continue;
      int ta = sqlite3_column_type(sa, c), tb = sqlite3_column_type(sb, c);
      if (ta != tb) print_error("row %ld column %s: types differ\n", rows, name);
      assert_int_equal(ta, tb);
      if (ta == SQLITE_FLOAT) {
        double va = sqlite3_column_double(sa, c), vb = sqlite3_column_double(sb, c);
        if (memcmp(&va, &vb, sizeof va) != 0)
          print_error("row %ld column %s: %.17g != %.17g\n", rows, name, va, vb);
        assert_memory_equal(&va, &vb, sizeof va);
      } else if (ta == SQLITE_TEXT || ta == SQLITE_INTEGER) {
        assert_string_equal((const char *)sqlite3_column_text(sa, c),
                            (const char *)sqlite3_column_text(sb, c));
      }
      ++compared;
    }
  }
  sqlite3_finalize(sa);
  sqlite3_finalize(sb);
  sqlite3_close(da);
  sqlite3_close(db);
  assert_true(rows > 0 && compared > rows);
}

static int count_files(const char *sub, const char *suffix) {
  char path[256];
  snprintf(path, sizeof path, "%s/%s", g_dir, sub);
  DIR *d = opendir(path);
  if (!d) return -1;
  int n = 0;
  struct dirent *e;
  while ((e = readdir(d)) != NULL) {
    size_t l = strlen(e->d_name), s = strlen(suffix);
    n += l > s && strcmp(e->d_name + l - s, suffix) == 0;
  }
  closedir(d);
  return n;
}

static int exists(const char *name) {
  char path[256];
  snprintf(path, sizeof path, "%s/%s", g_dir, name);
  struct stat st;
  return stat(path, &st) == 0;
}

/* 30 rig runs of 0.5 s: long enough to kill the sweep part-way. */
#define N_RIG 30
static const char *k_rig =
    "format: 1\n"
    "name: rig-gains\n"
    "scenario: rig-p2\n"
    "set:\n"
    "  solver.duration_s: 0.5\n"
    "grid:\n"
    "  keys:\n"
    "    control.joint1.kp: {linspace: [3, 12, 10]}\n"
    "    plant.supply_pressure_Pa: [12e6, 14.9e6, 18e6]\n"
    "metrics: [t_reach, peak_torque1, min_chamber_pressure, hydraulic_energy, wall_time]\n";

static int setup(void **state) {
  (void)state;
  const char *bin = getenv("HSCARA_BIN");
  snprintf(g_bin, sizeof g_bin, "%s/hscara", bin ? bin : ".");
  snprintf(g_dir, sizeof g_dir, "/tmp/hscara-sweep-XXXXXX");
  if (!mkdtemp(g_dir)) return -1;
  write_file("rig.yaml", k_rig);
#if defined(HS_TEST_ASAN)
  /* the tool under LeakSanitizer: PLplot's cairo driver leaves fontconfig's, libltdl's,
   * cairo's and pango's caches allocated at exit (not ours), as testutil.c's hook says for
   * the in-process tests */
  write_file("lsan.supp", "leak:libfontconfig.so\nleak:libltdl.so\nleak:libcairo.so\n"
                          "leak:libpango\n");
  char supp[256];
  snprintf(supp, sizeof supp, "suppressions=%s/lsan.supp", g_dir);
  setenv("LSAN_OPTIONS", supp, 1);
#endif
  /* the reference: an uninterrupted run on one worker */
  if (run("", "sweep rig.yaml -o ref.db -j 1 -q") != 0) {
    print_error("reference sweep failed: %s\n", g_err);
    return -1;
  }
  return 0;
}

static int teardown(void **state) {
  (void)state;
  char cmd[256];
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", g_dir);
  return system(cmd) == 0 ? 0 : -1;
}

static void test_reference_complete(void **state) {
  (void)state;
  expect_every_case_once("ref.db", N_RIG);
  assert_int_equal(query_long("ref.db", "SELECT count(*) FROM cases WHERE status = 'ok'"), N_RIG);
  /* the values stored are the grid's */
  assert_int_equal(query_long("ref.db", "SELECT count(*) FROM cases WHERE \"control.joint1.kp\" "
                                        "= 4 AND \"plant.supply_pressure_Pa\" = 18e6"), 1);
}

static void test_parallel_same_database(void **state) {
  (void)state;
  assert_int_equal(run("", "sweep rig.yaml -o j2.db -j 2 -q"), 0);
  expect_every_case_once("j2.db", N_RIG);
  expect_same_cases("ref.db", "j2.db");
}

static void test_kill_and_resume(void **state) {
  (void)state;
  char db[256];
  snprintf(db, sizeof db, "%s/killed.db", g_dir);
  pid_t pid = fork();
  assert_true(pid >= 0);
  if (pid == 0) {
    if (chdir(g_dir) != 0) _exit(99);
    freopen("/dev/null", "w", stdout);
    freopen("/dev/null", "w", stderr);
    execl(g_bin, g_bin, "sweep", "rig.yaml", "-o", "killed.db", "-j", "2", "-q", (char *)NULL);
    _exit(98);
  }
  /* kill -9 once a few cases are stored */
  long stored = 0;
  struct timespec nap = {0, 2000000};
  for (int i = 0; i < 30000 && stored < 3; ++i) {
    nanosleep(&nap, NULL);
    if (exists("killed.db")) stored = query_long("killed.db", "SELECT count(*) FROM cases");
  }
  kill(pid, SIGKILL);
  int st;
  waitpid(pid, &st, 0);
  assert_true(WIFSIGNALED(st) && WTERMSIG(st) == SIGKILL);
  stored = query_long("killed.db", "SELECT count(*) FROM cases");
  if (!(stored > 0 && stored < N_RIG)) print_error("%ld cases stored when killed\n", stored);
  assert_true(stored > 0 && stored < N_RIG);
  /* the same command again: only the missing cases */
  assert_int_equal(run("", "sweep rig.yaml -o killed.db -j 2"), 0);
  char out[4096], path[256];
  snprintf(path, sizeof path, "%s/out.txt", g_dir);
  slurp(path, out, sizeof out);
  char expect[128];
  snprintf(expect, sizeof expect, "(%ld run now, the rest stored before)", N_RIG - stored);
  if (!strstr(out, expect)) print_error("'%s' lacks '%s'\n", out, expect);
  assert_non_null(strstr(out, expect));
  expect_every_case_once("killed.db", N_RIG);
  expect_same_cases("ref.db", "killed.db");
}

static void test_mpi_same_database(void **state) {
  (void)state;
#if defined(HS_TEST_ASAN)
  skip(); /* OpenMPI under the sanitizers: not run */
#else
  const char *mpirun = getenv("HSCARA_MPIRUN");
  if (!mpirun || !*mpirun) {
    print_message("hscara built without MPI (or no mpirun): MPI sweep not tested\n");
    skip();
  }
  setenv("OMPI_ALLOW_RUN_AS_ROOT", "1", 1);
  setenv("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1", 1);
  char prefix[1024];
  snprintf(prefix, sizeof prefix, "timeout 120 '%s' -n 2 --oversubscribe", mpirun);
  int rc = run(prefix, "sweep rig.yaml -o mpi.db -q");
  if (rc) print_error("mpirun: %s\n", g_err);
  assert_int_equal(rc, 0);
  expect_every_case_once("mpi.db", N_RIG);
  expect_same_cases("ref.db", "mpi.db");
  /* resumed under MPI: nothing left to run, nothing changes */
  assert_int_equal(run(prefix, "sweep rig.yaml -o mpi.db -q"), 0);
  expect_same_cases("ref.db", "mpi.db");
#endif
}

static void test_failed_cases_stored_with_message(void **state) {
  (void)state;
  /* case 1: RK4 at 10 ms steps is unstable for the valve's and chambers' modes (the step
   * check refuses it before the first step); case 3
   * runs 1000 s against a 2 s limit (about 30 s of CPU time on a fast idle core: 60 s
   * took 2.0 s there once the step got cheaper, and the case finished within its limit) */
  write_file("fail.yaml", "scenario: arm-step\n"
                          "case_timeout_s: 2\n"
                          "set:\n"
                          "  solver.method: rk4\n"
                          "  solver.output_interval_s: 0.01\n"
                          "grid:\n"
                          "  mode: zip\n"
                          "  keys:\n"
                          "    solver.dt_s: [1e-5, 1e-2, 1e-5, 1e-5]\n"
                          "    solver.duration_s: [0.05, 0.5, 0.05, 1000]\n"
                          "metrics: [peak_torque1]\n");
  assert_int_equal(run("", "sweep fail.yaml -o fail.db -j 2 -q"), 0);
  expect_every_case_once("fail.db", 4);
  assert_int_equal(query_long("fail.db", "SELECT count(*) FROM cases WHERE status = 'ok' AND id "
                                         "IN (0, 2) AND peak_torque1 > 0"), 2);
  assert_int_equal(query_long("fail.db", "SELECT count(*) FROM cases WHERE id = 1 AND status = "
                                         "'failed' AND message LIKE '%too long for RK4%' AND "
                                         "peak_torque1 IS NULL"), 1);
  assert_int_equal(query_long("fail.db", "SELECT count(*) FROM cases WHERE id = 3 AND status = "
                                         "'failed' AND message LIKE 'timed out%'"), 1);
  assert_int_equal(run("", "results fail.db"), 0);
}

static void test_other_study_refused(void **state) {
  (void)state;
  char text[2048];
  snprintf(text, sizeof text, "%s", k_rig);
  char *p = strstr(text, "[12e6, 14.9e6, 18e6]");
  memcpy(p, "[12e6, 15.0e6, 18e6]", 20);
  write_file("other.yaml", text);
  assert_int_equal(run("", "sweep other.yaml -o ref.db -q"), 2);
  expect_err("ref.db holds another study ('rig-gains'");
  expect_err("from line 9 on");
  expect_err("--new");
  expect_every_case_once("ref.db", N_RIG); /* untouched */
  /* --new starts afresh in a copy */
  char cmd[512];
  snprintf(cmd, sizeof cmd, "cp '%s/ref.db' '%s/renew.db'", g_dir, g_dir);
  assert_int_equal(system(cmd), 0);
  write_file("small.yaml", "scenario: rig-p2\nset:\n  solver.duration_s: 0.05\ngrid:\n  keys:\n"
                           "    control.joint1.kp: [5, 6]\n");
  assert_int_equal(run("", "sweep small.yaml -o renew.db --new -q"), 0);
  expect_every_case_once("renew.db", 2);
  /* a foreign SQLite database is never touched, --new or not */
  snprintf(cmd, sizeof cmd, "cd '%s' && sqlite3 foreign.db 'CREATE TABLE t(x); INSERT INTO t "
                            "VALUES(1)' 2>/dev/null", g_dir);
  if (system(cmd) == 0) {
    assert_int_equal(run("", "sweep small.yaml -o foreign.db --new -q"), 2);
    expect_err("not an hscara results database");
    assert_int_equal(query_long("foreign.db", "SELECT count(*) FROM t"), 1);
  }
}

static void test_bad_study_exit_2(void **state) {
  (void)state;
  write_file("bad.yaml", "scenario: rig-p2\ngrid:\n  keys:\n    control.joint1.kp: [1, 2]\n"
                         "    plant.valve1.rated_flow: [1e-4]\n");
  assert_int_equal(run("", "sweep bad.yaml -o bad.db"), 2);
  expect_err("hscara: sweep: bad.yaml:5:5: unknown key 'plant.valve1.rated_flow' (did you mean "
             "'plant.valve1.rated_flow_m3_s'?)");
  assert_false(exists("bad.db"));
  write_file("bad2.yaml", "scenario: rig-p2\nmonte_carlo:\n  count: 4\n  keys:\n"
                          "    plant.fluid.bulk_modulus_Pa: {dist: uniform, min: -1, max: 1e9}\n");
  assert_int_equal(run("", "sweep bad2.yaml -o bad.db"), 2);
  expect_err("bad2.yaml:5:50: plant.fluid.bulk_modulus_Pa = '-1': out of range");
  expect_err("(0, 1e+10] Pa");
  assert_false(exists("bad.db"));
  assert_int_equal(run("", "sweep rig.yaml"), 2);
  expect_err("-o RESULTS.db is required");
}

static void test_records_csv_and_plots(void **state) {
  (void)state;
  write_file("small2.yaml", "scenario: rig-p2\nset:\n  solver.duration_s: 0.05\ngrid:\n  keys:\n"
                            "    control.joint1.kp: [4, 6, 8]\n    control.joint1.td_s: [0, 0.01]\n"
                            "metrics: [peak_torque1, hydraulic_energy]\n");
  assert_int_equal(run("", "sweep small2.yaml -o s2.db --keep-records --plot figs -q"), 0);
  assert_int_equal(count_files("s2.db.records", ".csv"), 6);
  assert_true(count_files("figs", ".png") >= 4);
  assert_int_equal(count_files("figs", ".png"), count_files("figs", ".csv"));
  char path[256], buf[8];
  snprintf(path, sizeof path, "%s/figs/heat_peak_torque1.png", g_dir);
  slurp(path, buf, sizeof buf);
  assert_memory_equal(buf + 1, "PNG", 3);
  /* the same figures through `hscara plot RESULTS.db`, one metric asked for */
  assert_int_equal(run("", "plot s2.db hydraulic_energy -o figs2"), 0);
  assert_true(count_files("figs2", ".png") >= 2);
  assert_int_equal(count_files("figs2", ".png"), count_files("figs2", ".csv"));
  snprintf(path, sizeof path, "%s/figs2/heat_hydraulic_energy.png", g_dir);
  slurp(path, buf, sizeof buf);
  assert_memory_equal(buf + 1, "PNG", 3);
  assert_int_equal(run("", "results s2.db --csv -o s2.csv"), 0);
  static char csv[1 << 16];
  snprintf(path, sizeof path, "%s/s2.csv", g_dir);
  slurp(path, csv, sizeof csv);
  int data = 0, header = 0;
  for (char *line = strtok(csv, "\n"); line; line = strtok(NULL, "\n")) {
    if (line[0] == '#') continue;
    if (!header++) {
      assert_string_equal(line, "id,status,message,wall_time_s,objective,feasible,"
                                "control.joint1.kp,control.joint1.td_s,peak_torque1,"
                                "hydraulic_energy");
      continue;
    }
    ++data;
  }
  assert_int_equal(data, 6);
}

/* hscara issue 21: Ctrl-C on a sweep printed nothing (the process died of SIGINT). Now
 * the first SIGINT, sent to the whole process group as a terminal does, stops it: the
 * finished cases are stored, none of the running ones is stored as failed, it says how
 * many are stored and that rerunning resumes, exits 130, leaves no temporary record; the
 * same command then completes the study with the reference's results. */
static void test_interrupt_stores_and_resumes(void **state) {
  (void)state;
  pid_t pid = fork();
  assert_true(pid >= 0);
  if (pid == 0) {
    setpgid(0, 0); /* its own group, as a shell's foreground job */
    if (chdir(g_dir) != 0) _exit(99);
    if (!freopen("/dev/null", "w", stdout) || !freopen("int.err", "w", stderr)) _exit(97);
    execl(g_bin, g_bin, "sweep", "rig.yaml", "-o", "int.db", "-j", "2", "--keep-records",
          (char *)NULL);
    _exit(98);
  }
  setpgid(pid, pid);
  long stored = 0;
  struct timespec nap = {0, 2000000};
  for (int i = 0; i < 30000 && stored < 3; ++i) {
    nanosleep(&nap, NULL);
    if (exists("int.db")) stored = query_long("int.db", "SELECT count(*) FROM cases");
  }
  assert_int_equal(kill(-pid, SIGINT), 0);
  int st;
  assert_int_equal(waitpid(pid, &st, 0), pid);
  char err[4096], path[256];
  snprintf(path, sizeof path, "%s/int.err", g_dir);
  slurp(path, err, sizeof err);
  print_message("%s", err);
  assert_true(WIFEXITED(st));
  assert_int_equal(WEXITSTATUS(st), 130);
  stored = query_long("int.db", "SELECT count(*) FROM cases");
  assert_true(stored >= 3 && stored < N_RIG);
  /* every stored case ran to its end: Ctrl-C failed none of them */
  assert_int_equal(query_long("int.db", "SELECT count(*) FROM cases WHERE status = 'ok'"), stored);
  char expect[200];
  snprintf(expect, sizeof expect, "interrupted (SIGINT): %ld of %d cases stored", stored, N_RIG);
  if (!strstr(err, expect)) print_error("'%s' lacks '%s'\n", err, expect);
  assert_non_null(strstr(err, expect));
  snprintf(expect, sizeof expect, "run the same command again to resume (it runs only the %ld "
           "cases not stored)", N_RIG - stored);
  assert_non_null(strstr(err, expect));
  /* one kept record per stored case, no temporary left */
  assert_int_equal(count_files("int.db.records", ".csv"), (int)stored);
  assert_int_equal(count_files("int.db.records", ""), (int)stored + 2); /* . and .. */
  assert_int_equal(run("", "sweep rig.yaml -o int.db -j 2 --keep-records -q"), 0);
  expect_every_case_once("int.db", N_RIG);
  expect_same_cases("ref.db", "int.db");
}

/* The kept metrics of a database that vary over its ok cases, the machine-dependent
 * times left out: what the figures are to draw, each of them. */
static int varying_metrics(const char *db, char names[][96], int cap) {
  hs_results r;
  hs_error err = {0};
  char path[256];
  snprintf(path, sizeof path, "%s/%s", g_dir, db);
  assert_int_equal(hs_results_load(path, &r, &err), HS_OK);
  int n = 0;
  for (int m = 0; m < r.nmetrics && n < cap; ++m) {
    double lo = INFINITY, hi = -INFINITY;
    for (long i = 0; i < r.nrows; ++i) {
      double v = r.m[i * r.nmetrics + m];
      if (r.status[i] == HS_CASE_OK && isfinite(v)) lo = fmin(lo, v), hi = fmax(hi, v);
    }
    if (lo < hi && strcmp(r.metric[m].name, "wall_time") != 0 &&
        strcmp(r.metric[m].name, "realtime_factor") != 0)
      snprintf(names[n++], 96, "%s", r.metric[m].name);
  }
  hs_results_free(&r);
  return n;
}

/* hscara issue 21: `sweep --plot` drew at most 8 metrics where the docs say each, and a
 * Monte Carlo's scatter matrix dropped every metric past the sixth. */
static void test_plots_every_metric(void **state) {
  (void)state;
  write_file("allm.yaml", "scenario: rig-p2\nset:\n  solver.duration_s: 0.1\ngrid:\n  keys:\n"
                          "    control.joint1.kp: [4, 12]\n"
                          "    plant.supply_pressure_Pa: [12e6, 18e6]\n");
  assert_int_equal(run("", "sweep allm.yaml -o allm.db --plot allfigs -q"), 0);
  static char names[HS_STUDY_MAX_METRICS][96];
  int n = varying_metrics("allm.db", names, HS_STUDY_MAX_METRICS);
  print_message("grid: %d metrics vary\n", n);
  assert_true(n > 8);
  for (int i = 0; i < n; ++i) {
    char f[160];
    snprintf(f, sizeof f, "allfigs/%s_vs_control_joint1_kp.png", names[i]);
    if (!exists(f)) print_error("no figure %s\n", f);
    assert_true(exists(f));
    snprintf(f, sizeof f, "allfigs/heat_%s.png", names[i]);
    assert_true(exists(f));
  }
  assert_int_equal(count_files("allfigs", "_vs_control_joint1_kp.png"), n);
  write_file("allmc.yaml", "scenario: rig-p2\nset:\n  solver.duration_s: 0.1\nmonte_carlo:\n"
                           "  count: 8\n  keys:\n"
                           "    control.joint1.kp: {dist: uniform, min: 4, max: 12}\n");
  assert_int_equal(run("", "sweep allmc.yaml -o allmc.db --plot mcfigs -q"), 0);
  n = varying_metrics("allmc.db", names, HS_STUDY_MAX_METRICS);
  assert_true(n > 6);
  /* every varying metric is a column of one of the scatter matrices' data */
  static char csv[1 << 16], header[1 << 14];
  header[0] = '\0';
  for (int part = 1; part <= (n + 5) / 6; ++part) {
    char path[256];
    if (part == 1) snprintf(path, sizeof path, "%s/mcfigs/scatter_matrix.csv", g_dir);
    else snprintf(path, sizeof path, "%s/mcfigs/scatter_matrix_%d.csv", g_dir, part);
    slurp(path, csv, sizeof csv);
    const char *line = csv;
    while (*line == '#') line = strchr(line, '\n') + 1;
    size_t len = strcspn(line, "\n"), used = strlen(header);
    snprintf(header + used, sizeof header - used, ",%.*s,", (int)len, line);
  }
  for (int i = 0; i < n; ++i) {
    char col[100];
    snprintf(col, sizeof col, ",%s,", names[i]);
    if (!strstr(header, col)) print_error("metric %s in no scatter matrix (%s)\n", names[i], header);
    assert_non_null(strstr(header, col));
  }
  assert_int_equal(count_files("mcfigs", ".png"), count_files("mcfigs", ".csv"));
}

/* A database started by an hscara with fewer metrics (`metrics: all` grows with the
 * table: motion_start and move_duration came in with issue 21) is refused on resume
 * with the metric that differs, not with an SQL error about a missing column. */
static void test_other_metrics_refused(void **state) {
  (void)state;
  write_file("mall.yaml", "scenario: rig-p2\nset:\n  solver.duration_s: 0.02\ngrid:\n"
                          "  keys:\n    control.joint1.kp: [4, 6, 8]\n");
  assert_int_equal(run("", "sweep mall.yaml -o mall.db --max-cases 1 -q"), 0);
  /* as an older hscara wrote it: no metric move_duration, in the metrics table nor as a
   * column of cases (the schema stays whole: only the kept metrics differ) */
  char path[256];
  snprintf(path, sizeof path, "%s/mall.db", g_dir);
  sqlite3 *db = NULL;
  assert_int_equal(sqlite3_open(path, &db), SQLITE_OK);
  assert_int_equal(sqlite3_exec(db, "DELETE FROM metrics WHERE name = 'move_duration'; "
                                "ALTER TABLE cases DROP COLUMN move_duration", NULL, NULL, NULL),
                   SQLITE_OK);
  sqlite3_close(db);
  assert_int_equal(run("", "sweep mall.yaml -o mall.db -q"), 2);
  expect_err("mall.db was started with other metrics");
  expect_err("this study's 'move_duration'");
  expect_err("use --new");
  assert_int_equal(run("", "sweep mall.yaml -o mall.db --new -q"), 0);
  expect_every_case_once("mall.db", 3);
}

typedef struct progress_log {
  long calls, planned, last_ran;
  int stop_after;
} progress_log;

static int log_progress(void *ctx, const hs_sweep_stats *st) {
  progress_log *l = ctx;
  ++l->calls;
  l->planned = st->planned;
  l->last_ran = st->ran;
  return l->stop_after > 0 && st->ran >= l->stop_after;
}

/* The hook a binding's progress display uses (hs_sweep_options.on_progress): called with
 * the cases this call plans (--max-cases counted: the ETA's base), and its non-zero
 * return stops the sweep with what is stored. */
static void test_progress_hook(void **state) {
  (void)state;
  hs_study s;
  hs_error err = {0};
  char path[256];
  snprintf(path, sizeof path, "%s/rig.yaml", g_dir);
  assert_int_equal(hs_study_read_file(path, &s, &err), HS_OK);
  hs_sweep_options o;
  memset(&o, 0, sizeof o);
  snprintf(path, sizeof path, "%s/hook.db", g_dir);
  o.db_path = path;
  o.jobs = 1;
  o.max_cases = 4;
  progress_log log = {0, 0, 0, 0};
  o.on_progress = log_progress;
  o.progress_ctx = &log;
  hs_sweep_stats st;
  assert_int_equal(hs_sweep_run(&s, &o, &st, &err), HS_OK);
  assert_int_equal(st.planned, 4);
  assert_int_equal(st.ran, 4);
  assert_false(st.stopped);
  assert_true(log.calls >= 4);
  assert_int_equal(log.planned, 4);
  /* the rest, stopped by the hook after 2 */
  o.max_cases = 0;
  log = (progress_log){0, 0, 0, 2};
  assert_int_equal(hs_sweep_run(&s, &o, &st, &err), HS_OK);
  assert_int_equal(st.planned, N_RIG - 4);
  assert_true(st.stopped);
  assert_int_equal(st.ran, 2);
  assert_int_equal(query_long("hook.db", "SELECT count(*) FROM cases"), 6);
  hs_study_free(&s);
}

/* The data rows (lines not starting with '#') of a CSV file in the scratch directory. */
static void data_rows(const char *name, char *out, size_t n) {
  static char buf[1 << 20];
  char path[256];
  snprintf(path, sizeof path, "%s/%s", g_dir, name);
  slurp(path, buf, sizeof buf);
  size_t used = 0;
  out[0] = '\0';
  for (char *line = strtok(buf, "\n"); line; line = strtok(NULL, "\n")) {
    if (line[0] == '#') continue;
    int w = snprintf(out + used, n - used, "%s\n", line);
    assert_true(w > 0 && (size_t)w < n - used);
    used += (size_t)w;
  }
}

/* hscara issue 21: a study case could not be rerun alone: --keep-records CSVs had no
 * provenance header, and the study's derived keys were 'unknown key' in `run`. The kept
 * record now carries a run record's header with the case's effective scenario; that
 * scenario, and `run --set` with the derived keys, give the kept rows exactly. */
static void test_kept_record_reruns(void **state) {
  (void)state;
  write_file("keep.yaml", "name: keep\nscenario: rig-p2\nset:\n  solver.duration_s: 0.05\n"
                          "grid:\n  keys:\n    actuators.displacement_m3_rad: [3e-5, 5e-5]\n"
                          "    valves.rated_flow_m3_s: [4e-4]\nmetrics: [peak_torque1]\n");
  assert_int_equal(run("", "sweep keep.yaml -o keep.db --keep-records -q"), 0);
  static char kept[1 << 20], rows[1 << 20];
  char path[256];
  snprintf(path, sizeof path, "%s/keep.db.records/case-000001.csv", g_dir);
  slurp(path, kept, sizeof kept);
  assert_true(strncmp(kept, "# hscara-record 1\n", 18) == 0);
  assert_non_null(strstr(kept, "\n# scenario_name: keep-case-000001\n"));
  assert_non_null(strstr(kept, "\n# command: hscara sweep keep.yaml -o keep.db --keep-records"));
  assert_non_null(strstr(kept, "\n# scenario_sha256: "));
  /* the scenario lines, their "#   " removed, as a scenario file (io.h) */
  const char *sc = strstr(kept, "\n# scenario:\n");
  assert_non_null(sc);
  sc += strlen("\n# scenario:\n");
  snprintf(path, sizeof path, "%s/case1.yaml", g_dir);
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  while (strncmp(sc, "#   ", 4) == 0 || strncmp(sc, "#\n", 2) == 0) {
    const char *nl = strchr(sc, '\n');
    assert_non_null(nl);
    if (sc[1] == ' ') fwrite(sc + 4, 1, (size_t)(nl - sc - 3), f);
    else fputc('\n', f);
    sc = nl + 1;
  }
  fclose(f);
  data_rows("keep.db.records/case-000001.csv", rows, sizeof rows);
  static char again[1 << 20];
  assert_int_equal(run("", "run case1.yaml -o rerun.csv -q"), 0);
  data_rows("rerun.csv", again, sizeof again);
  assert_true(strlen(rows) > 1000);
  assert_string_equal(again, rows);
  /* the study's key names as --set keys: the same case */
  int rc = run("", "run rig-p2 --set solver.duration_s=0.05 --set "
                   "actuators.displacement_m3_rad=5e-5 --set valves.rated_flow_m3_s=4e-4 "
                   "-o alias.csv -q");
  if (rc) print_error("%s\n", g_err);
  assert_int_equal(rc, 0);
  data_rows("alias.csv", again, sizeof again);
  assert_string_equal(again, rows);
  /* and in a scenario file and a study's set: */
  write_file("alias.yaml", "base: rig-p2\nsolver.duration_s: 0.05\n"
                           "actuators.displacement_m3_rad: 5e-5\nvalves.rated_flow_m3_s: 4e-4\n");
  assert_int_equal(run("", "run alias.yaml -o alias2.csv -q"), 0);
  data_rows("alias2.csv", again, sizeof again);
  assert_string_equal(again, rows);
  assert_int_equal(run("", "run rig-p2 --set actuators.displacement_m3_rad=0.5 -q -o x.csv"), 2);
  expect_err("actuators.displacement_m3_rad = '0.5': out of range; expected (0, 0.01] m^3/rad");
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_reference_complete),
      cmocka_unit_test(test_parallel_same_database),
      cmocka_unit_test(test_kill_and_resume),
      cmocka_unit_test(test_mpi_same_database),
      cmocka_unit_test(test_failed_cases_stored_with_message),
      cmocka_unit_test(test_other_study_refused),
      cmocka_unit_test(test_bad_study_exit_2),
      cmocka_unit_test(test_records_csv_and_plots),
      cmocka_unit_test(test_kept_record_reruns),
      cmocka_unit_test(test_interrupt_stores_and_resumes),
      cmocka_unit_test(test_progress_hook),
      cmocka_unit_test(test_plots_every_metric),
      cmocka_unit_test(test_other_metrics_refused),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
