/* The results database as `hscara sweep`, `results`, `report` and `plot` open it (the
 * binary in $HSCARA_BIN):
 *   - identity: a new database carries PRAGMA application_id "HSdb" and user_version 1;
 *     one of an earlier hscara (neither set) is recognised by its exact schema and
 *     stamped; an SQLite file of another program (tables `study` and `cases` of its own,
 *     or another application_id on hscara's very tables) is refused and left as it was,
 *     `sweep --new` included;
 *   - a database on a read-only directory (the file read-only too), read by a user who
 *     cannot write there: results, report and plot read it and leave nothing beside it;
 *   - a metric or key column missing from `cases` is named (exit 2), not read as its own
 *     name;
 *   - a newline in the study's name stays inside its line in `results --csv` and in the
 *     figures' CSVs;
 *   - a second sweep on a database that a sweep is writing exits 2 naming the writer's
 *     pid; once the writer is killed (SIGKILL) the same sweep resumes and completes;
 *   - `results DB --case N --scenario` prints the case's complete scenario, which
 *     `hscara run` reruns to the stored metrics, bit for bit;
 *   - a damaged SQLite file (a b-tree cell outside its page) is refused as such. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <signal.h>
#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "testutil.h"

static char g_dir[64];

/* 2 x 2 cases of 0.05 s: a number key and a name key */
static const char k_study[] = "name: mixed\n"
                              "scenario: rig-p2\n"
                              "set:\n"
                              "  solver.duration_s: 0.05\n"
                              "grid:\n"
                              "  keys:\n"
                              "    control.joint1.kp: [4, 7.3]\n"
                              "    control.mode: [conventional, compensated]\n"
                              "metrics: [peak_torque1, rms_path_error]\n";

static void path_of(const char *name, char *buf, size_t n) {
  snprintf(buf, n, "%s/%s", g_dir, name);
}

static void write_text(const char *name, const char *text) {
  char path[256];
  path_of(name, path, sizeof path);
  hs_test_write_file(path, text, strlen(text));
}

static int tool(const char *fmt, const char *arg) {
  char cmd[1024];
  snprintf(cmd, sizeof cmd, fmt, arg);
  char line[1200];
  snprintf(line, sizeof line, "'%s' %s >out.txt", hs_test_bin(), cmd);
  return hs_test_sh(g_dir, "%s", line);
}

static sqlite3 *open_db(const char *name, int flags) {
  char path[256];
  path_of(name, path, sizeof path);
  sqlite3 *db = NULL;
  assert_int_equal(sqlite3_open_v2(path, &db, flags, NULL), SQLITE_OK);
  sqlite3_busy_timeout(db, 5000);
  return db;
}

static void exec_sql(const char *name, const char *sql) {
  sqlite3 *db = open_db(name, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE);
  char *msg = NULL;
  if (sqlite3_exec(db, sql, NULL, NULL, &msg) != SQLITE_OK) print_error("%s: %s\n", sql, msg);
  assert_null(msg);
  sqlite3_close(db);
}

/* The first column of the first row of sql as text into buf ("" if none). */
static void query(const char *name, const char *sql, char *buf, size_t n) {
  sqlite3 *db = open_db(name, SQLITE_OPEN_READONLY);
  sqlite3_stmt *st;
  buf[0] = '\0';
  /* "" when the statement does not prepare (a database still being created) */
  if (sqlite3_prepare_v2(db, sql, -1, &st, NULL) == SQLITE_OK && sqlite3_step(st) == SQLITE_ROW &&
      sqlite3_column_text(st, 0))
    snprintf(buf, n, "%s", (const char *)sqlite3_column_text(st, 0));
  sqlite3_finalize(st);
  sqlite3_close(db);
}

static long query_long(const char *name, const char *sql) {
  char buf[64];
  query(name, sql, buf, sizeof buf);
  return buf[0] ? strtol(buf, NULL, 10) : -1;
}

static void copy(const char *from, const char *to) {
  assert_int_equal(hs_test_sh(g_dir, "cp '%s' '%s'", from, to), 0);
}

static int setup(void **state) {
  (void)state;
  if (hs_test_scratch_make(g_dir, sizeof g_dir, "resultsdb")) return -1;
  /* the tool draws with PLplot: its caches under LeakSanitizer are not ours */
  if (hs_test_lsan_for_children(g_dir)) return -1;
  write_text("mixed.yaml", k_study);
  return tool("sweep mixed.yaml -o %s -q", "mixed.db") == 0 ? 0 : -1;
}

static int teardown(void **state) {
  (void)state;
  chmod(g_dir, 0700);
  return hs_test_scratch_remove(g_dir);
}

static void test_new_database_is_stamped(void **state) {
  (void)state;
  const long hsdb = (long)'H' << 24 | (long)'S' << 16 | (long)'d' << 8 | (long)'b';
  assert_int_equal(query_long("mixed.db", "PRAGMA application_id"), hsdb);
  assert_int_equal(query_long("mixed.db", "PRAGMA user_version"), 1);
  assert_int_equal(query_long("mixed.db", "SELECT count(*) FROM cases"), 4);
}

static void test_foreign_database_untouched(void **state) {
  (void)state;
  /* another program's tables named like hscara's */
  exec_sql("foreign.db", "CREATE TABLE study(title TEXT); CREATE TABLE cases(x REAL);"
                         "INSERT INTO study VALUES('mine'); INSERT INTO cases VALUES(1), (2);");
  for (int fresh = 0; fresh < 2; ++fresh) {
    assert_int_equal(tool(fresh ? "sweep mixed.yaml -o %s --new -q" : "sweep mixed.yaml -o %s -q",
                          "foreign.db"), 2);
    hs_test_expect_stderr(g_dir, "foreign.db: not an hscara results database (table study "
                                 "has no column \"id\"): left untouched");
  }
  assert_int_equal(tool("results %s", "foreign.db"), 2);
  hs_test_expect_stderr(g_dir, "not an hscara results database");
  char buf[64];
  query("foreign.db", "SELECT title FROM study", buf, sizeof buf);
  assert_string_equal(buf, "mine");
  assert_int_equal(query_long("foreign.db", "SELECT count(*) FROM cases"), 2);
  assert_int_equal(query_long("foreign.db", "SELECT count(*) FROM sqlite_master"), 2);
  assert_int_equal(query_long("foreign.db", "PRAGMA application_id"), 0);
  /* hscara's very schema, but stamped by another application */
  copy("mixed.db", "other.db");
  exec_sql("other.db", "PRAGMA application_id = 305419896"); /* 0x12345678 */
  assert_int_equal(tool("sweep mixed.yaml -o %s --new -q", "other.db"), 2);
  hs_test_expect_stderr(g_dir, "other.db: not an hscara results database (an SQLite database "
                               "of another application, application_id 0x12345678)");
  assert_int_equal(tool("results %s", "other.db"), 2);
  assert_int_equal(query_long("other.db", "SELECT count(*) FROM cases"), 4);
  assert_int_equal(query_long("other.db", "PRAGMA application_id"), 0x12345678);
}

static void test_earlier_database_stamped(void **state) {
  (void)state;
  /* as hscara wrote it before the identity: neither pragma set */
  copy("mixed.db", "old.db");
  exec_sql("old.db", "PRAGMA application_id = 0; PRAGMA user_version = 0");
  assert_int_equal(tool("results %s", "old.db"), 0);
  assert_int_equal(query_long("old.db", "PRAGMA application_id"), 0); /* a reader changes nothing */
  assert_int_equal(tool("sweep mixed.yaml -o %s -q", "old.db"), 0); /* every case stored */
  assert_int_equal(query_long("old.db", "PRAGMA application_id"), 0x48536462);
  assert_int_equal(query_long("old.db", "PRAGMA user_version"), 1);
  assert_int_equal(query_long("old.db", "SELECT count(*) FROM cases"), 4);
  /* --new on an earlier one starts afresh */
  copy("mixed.db", "old2.db");
  exec_sql("old2.db", "PRAGMA application_id = 0; PRAGMA user_version = 0; "
                      "DELETE FROM cases WHERE id > 0");
  assert_int_equal(tool("sweep mixed.yaml -o %s --new -q", "old2.db"), 0);
  assert_int_equal(query_long("old2.db", "SELECT count(*) FROM cases"), 4);
  assert_int_equal(query_long("old2.db", "PRAGMA application_id"), 0x48536462);
}

static void test_missing_column_named(void **state) {
  (void)state;
  static const struct { const char *column, *frag; } gone[] = {
      {"peak_torque1", "table cases has no column \"peak_torque1\" (a metric listed in table "
                       "metrics)"},
      {"control.mode", "table cases has no column \"control.mode\" (a key listed in table keys)"},
  };
  for (int k = 0; k < 2; ++k) {
    copy("mixed.db", "gone.db");
    char sql[128];
    snprintf(sql, sizeof sql, "ALTER TABLE cases DROP COLUMN \"%s\"", gone[k].column);
    exec_sql("gone.db", sql);
    static const char *const cmds[] = {"results %s", "results %s --csv", "report %s -o page -q",
                                       "plot %s -o figs -q", "results %s --case 0 --scenario"};
    for (int c = 0; c < 5; ++c) {
      assert_int_equal(tool(cmds[c], "gone.db"), 2);
      hs_test_expect_stderr(g_dir, "gone.db: a damaged hscara results database");
      hs_test_expect_stderr(g_dir, gone[k].frag);
    }
    /* the sweep does not write into it either */
    assert_int_equal(tool("sweep mixed.yaml -o %s -q", "gone.db"), 2);
    hs_test_expect_stderr(g_dir, gone[k].frag);
    assert_int_equal(hs_test_sh(g_dir, "test ! -e page && test ! -e figs"), 0);
  }
}

/* Runs "hscara ARGS..." as a user who cannot write to ro/: this user if not root, else
 * root without its permission-override capabilities (root passes every permission check
 * otherwise); returns the exit status. */
static int run_unprivileged(const char *out, const char *const *args) {
  pid_t pid = fork();
  assert_true(pid >= 0);
  if (pid == 0) {
    if (chdir(g_dir) != 0) _exit(97);
    if (!freopen(out, "w", stdout) || !freopen("err.txt", "w", stderr)) _exit(96);
    /* root: without the capabilities that pass over permission bits (CAP_DAC_OVERRIDE,
     * CAP_DAC_READ_SEARCH: out of the bounding set, so the executed tool has neither),
     * root is bound by the bits as the owner; the tool and its build stay reachable
     * wherever the clone is. Where they cannot be dropped: nobody. */
    if (geteuid() == 0 && (prctl(PR_CAPBSET_DROP, 1 /* CAP_DAC_OVERRIDE */, 0, 0, 0) != 0 ||
                           prctl(PR_CAPBSET_DROP, 2 /* CAP_DAC_READ_SEARCH */, 0, 0, 0) != 0) &&
        (setgid(65534) != 0 || setuid(65534) != 0))
      _exit(95);
    char *argv[16];
    int n = 0;
    argv[n++] = (char *)hs_test_bin();
    for (; args[n - 1] && n < 15; ++n) argv[n] = (char *)args[n - 1];
    argv[n] = NULL;
    execv(hs_test_bin(), argv);
    _exit(94);
  }
  int st;
  assert_int_equal(waitpid(pid, &st, 0), pid);
  assert_true(WIFEXITED(st));
  return WEXITSTATUS(st);
}

static void test_read_only_directory(void **state) {
  (void)state;
  /* ro/mixed.db: the file and its directory read-only; out/ writable by anyone; the
   * scratch directory open to the other user */
  assert_int_equal(hs_test_sh(g_dir, "mkdir ro out && cp mixed.db ro/ && chmod 444 ro/mixed.db "
                                     "&& chmod 555 ro && chmod 777 out"), 0);
  assert_int_equal(chmod(g_dir, 0755), 0);
  const char *const results[] = {"results", "ro/mixed.db", NULL};
  assert_int_equal(run_unprivileged("out/table.txt", results), 0);
  char path[256];
  path_of("out/table.txt", path, sizeof path);
  char *table = hs_test_slurp(path);
  assert_non_null(table);
  if (!strstr(table, "4 cases stored of 4 (4 ok")) print_error("%s\n", table);
  assert_non_null(strstr(table, "4 cases stored of 4 (4 ok"));
  free(table);
  const char *const csv[] = {"results", "ro/mixed.db", "--csv", NULL};
  assert_int_equal(run_unprivileged("out/table.csv", csv), 0);
  const char *const report[] = {"report", "ro/mixed.db", "-o", "out/page", "-q", NULL};
  assert_int_equal(run_unprivileged("out/report.txt", report), 0);
  assert_int_equal(hs_test_sh(g_dir, "test -s out/page/index.html"), 0);
  const char *const plot[] = {"plot", "ro/mixed.db", "-o", "out/figs", "-q", NULL};
  assert_int_equal(run_unprivileged("out/plot.txt", plot), 0);
  assert_int_equal(hs_test_sh(g_dir, "ls out/figs/*.png >/dev/null"), 0);
  const char *const scen[] = {"results", "ro/mixed.db", "--case", "1", "--scenario", NULL};
  assert_int_equal(run_unprivileged("out/case1.yaml", scen), 0);
  /* nothing beside the database: no -wal, no -shm */
  path_of("ro", path, sizeof path);
  assert_int_equal(hs_test_count_entries(path), 1);
  assert_int_equal(chmod(g_dir, 0700), 0);
}

/* Lines of a file: count, and whether each one not starting with '#' has `fields`
 * comma-separated fields (no quotes in these files). */
static int csv_lines(const char *name, int fields, int *comments) {
  char path[256];
  path_of(name, path, sizeof path);
  char *text = hs_test_slurp(path);
  assert_non_null(text);
  int lines = 0;
  *comments = 0;
  for (char *s = text, *e; *s; s = e + 1) {
    e = strchr(s, '\n');
    assert_non_null(e);
    *e = '\0';
    ++lines;
    if (s[0] == '#') {
      ++*comments;
      continue;
    }
    int n = 1;
    for (const char *c = s; *c; ++c) n += *c == ',';
    if (n != fields) print_error("%s:%d: '%s': %d fields, not %d\n", name, lines, s, n, fields);
    assert_int_equal(n, fields);
  }
  free(text);
  return lines;
}

static void test_study_name_on_one_line(void **state) {
  (void)state;
  char text[1024];
  /* the name with a newline, a fake comment, a fake header and a fake row */
  snprintf(text, sizeof text, "name: \"evil\\n# x\\nid,status\\n0,ok\"\n%s",
           strchr(k_study, '\n') + 1);
  write_text("evil.yaml", text);
  assert_int_equal(tool("sweep evil.yaml -o %s -q --plot evilfigs", "evil.db"), 0);
  assert_int_equal(tool("results %s --csv -o evil.csv", "evil.db"), 0);
  /* 6 '#' lines, the header, 4 rows; 6 + 2 keys + 2 metrics fields each */
  int comments;
  assert_int_equal(csv_lines("evil.csv", 10, &comments), 11);
  assert_int_equal(comments, 6);
  hs_test_sh(g_dir, "grep -c '^# study: evil?# x?id,status?0,ok$' evil.csv > n.txt");
  char path[256];
  path_of("n.txt", path, sizeof path);
  char *n = hs_test_slurp(path);
  assert_string_equal(n, "1\n");
  free(n);
  /* the figures' CSVs: one comment line, then the table */
  assert_int_equal(hs_test_sh(g_dir, "ls evilfigs/*.csv > list.txt"), 0);
  path_of("list.txt", path, sizeof path);
  char *list = hs_test_slurp(path);
  int figures = 0;
  for (char *s = strtok(list, "\n"); s; s = strtok(NULL, "\n"), ++figures) {
    char first[512] = "";
    int lines = 0, fields = 0;
    FILE *f = fopen(s[0] == '/' ? s : strcat(strcat(strcpy(path, g_dir), "/"), s), "r");
    assert_non_null(f);
    for (char line[512]; fgets(line, sizeof line, f); ++lines) {
      if (lines == 0) snprintf(first, sizeof first, "%s", line);
      else if (line[0] == '#') fail_msg("%s: a second comment line '%s'", s, line);
      if (lines == 1) fields = 1 + (int)(strchr(line, ',') != NULL);
    }
    fclose(f);
    assert_non_null(strstr(first, "study evil?# x?id,status?0,ok\n"));
    assert_true(lines > 2 && fields == 2);
  }
  free(list);
  assert_true(figures > 0);
}

/* 20 rig cases of 0.5 s at -j 1: a second or more of work to collide with */
static const char k_long[] = "scenario: rig-p2\n"
                             "set:\n"
                             "  solver.duration_s: 0.5\n"
                             "grid:\n"
                             "  keys:\n"
                             "    control.joint1.kp: {linspace: [3, 12, 20]}\n"
                             "metrics: [peak_torque1]\n";

static void test_second_sweep_refused(void **state) {
  (void)state;
  write_text("long.yaml", k_long);
  pid_t pid = fork();
  assert_true(pid >= 0);
  if (pid == 0) {
    if (chdir(g_dir) != 0) _exit(99);
    if (!freopen("/dev/null", "w", stdout) || !freopen("/dev/null", "w", stderr)) _exit(98);
    execl(hs_test_bin(), hs_test_bin(), "sweep", "long.yaml", "-o", "long.db", "-j", "1", "-q",
          (char *)NULL);
    _exit(97);
  }
  /* once it has stored a case */
  struct timespec nap = {0, 5000000};
  char path[256];
  path_of("long.db", path, sizeof path);
  long stored = 0;
  for (int i = 0; i < 4000 && stored < 1; ++i) {
    nanosleep(&nap, NULL);
    struct stat st;
    if (stat(path, &st) == 0 && st.st_size > 0)
      stored = query_long("long.db", "SELECT count(*) FROM cases");
  }
  assert_true(stored >= 1);
  char frag[200];
  snprintf(frag, sizeof frag, "long.db: another hscara sweep (pid %ld) is writing this database",
           (long)pid);
  for (int fresh = 0; fresh < 2; ++fresh) {
    assert_int_equal(tool(fresh ? "sweep long.yaml -o %s --new -q" : "sweep long.yaml -o %s -q",
                          "long.db"), 2);
    hs_test_expect_stderr(g_dir, frag);
  }
  kill(pid, SIGKILL);
  int st;
  assert_int_equal(waitpid(pid, &st, 0), pid);
  assert_true(WIFSIGNALED(st));
  stored = query_long("long.db", "SELECT count(*) FROM cases");
  assert_true(stored >= 1 && stored < 20);
  /* the killed writer's lock went with it: the same sweep resumes, on two workers */
  assert_int_equal(tool("sweep long.yaml -o %s -j 2 -q", "long.db"), 0);
  assert_int_equal(query_long("long.db", "SELECT count(DISTINCT id) FROM cases"), 20);
  assert_int_equal(query_long("long.db", "SELECT count(*) FROM cases WHERE status = 'ok'"), 20);
  /* and leaves nothing behind but the database */
  assert_int_equal(hs_test_sh(g_dir, "test ! -e long.db-lock"), 0);
}

/* The value of "name": in a JSON summary (a number), as a double. */
static double json_metric(const char *json, const char *name) {
  char key[80];
  snprintf(key, sizeof key, "\"%s\": ", name);
  const char *p = strstr(json, key);
  assert_non_null(p);
  return strtod(p + strlen(key), NULL);
}

static void test_case_scenario_reruns(void **state) {
  (void)state;
  for (long id = 0; id < 4; ++id) {
    char cmd[200];
    snprintf(cmd, sizeof cmd, "results %%s --case %ld --scenario -o case.yaml", id);
    assert_int_equal(tool(cmd, "mixed.db"), 0);
    assert_int_equal(tool("run %s --summary json --summary-file case.json -o case.csv -q",
                          "case.yaml"), 0);
    char path[256];
    path_of("case.json", path, sizeof path);
    char *json = hs_test_slurp(path);
    assert_non_null(json);
    static const char *const metrics[] = {"peak_torque1", "rms_path_error"};
    for (int m = 0; m < 2; ++m) {
      char sql[200], stored[64];
      snprintf(sql, sizeof sql, "SELECT printf('%%!.17g', %s) FROM cases WHERE id = %ld",
               metrics[m], id);
      query("mixed.db", sql, stored, sizeof stored);
      const double a = json_metric(json, metrics[m]), b = strtod(stored, NULL);
      if (a != b) print_error("case %ld %s: rerun %.17g, stored %.17g\n", id, metrics[m], a, b);
      assert_true(a == b && b > 0);
    }
    free(json);
    /* the case's values, as the grid gives them: kp = 4 or 7.3, mode by the last index */
    path_of("case.yaml", path, sizeof path);
    char *yaml = hs_test_slurp(path);
    assert_non_null(strstr(yaml, id < 2 ? "\n    kp: 4 " : "\n    kp: 7.3 "));
    assert_non_null(strstr(yaml, id % 2 ? "\n  mode: compensated " : "\n  mode: conventional "));
    char title[128];
    snprintf(title, sizeof title, "# study mixed, case %ld: control.joint1.kp = %s, control.mode "
             "= %s\n", id, id < 2 ? "4" : "7.3", id % 2 ? "compensated" : "conventional");
    assert_memory_equal(yaml, title, strlen(title));
    free(yaml);
  }
  assert_int_equal(tool("results %s --case 4 --scenario", "mixed.db"), 2);
  hs_test_expect_stderr(g_dir, "mixed.db: no case 4 stored");
  assert_int_equal(tool("results %s --case 1", "mixed.db"), 2);
  hs_test_expect_stderr(g_dir, "--case N goes with --scenario");
}

/* A b-tree cell pointing outside its page (found by fuzzing: SQLite read that file's
 * cases differently from one connection to the next): refused as damaged. */
static void test_damaged_file_refused(void **state) {
  (void)state;
  const char *src = getenv("HSCARA_SRC");
  assert_non_null(src);
  assert_int_equal(hs_test_sh(g_dir, "cp '%s/tests/fuzz/seeds/resultsdb/"
                                     "found_damaged_btree_reads_differently.db' damaged.db", src), 0);
  static const char *const cmds[] = {"results %s", "report %s -o page -q", "plot %s -o figs -q"};
  for (int c = 0; c < 3; ++c) {
    assert_int_equal(tool(cmds[c], "damaged.db"), 2);
    hs_test_expect_stderr(g_dir, "damaged.db: a damaged SQLite file (its own check says: *** in "
                                 "database main *** On tree page 7 cell 4: Offset 65535 out of "
                                 "range");
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_new_database_is_stamped),
      cmocka_unit_test(test_foreign_database_untouched),
      cmocka_unit_test(test_earlier_database_stamped),
      cmocka_unit_test(test_missing_column_named),
      cmocka_unit_test(test_read_only_directory),
      cmocka_unit_test(test_study_name_on_one_line),
      cmocka_unit_test(test_second_sweep_refused),
      cmocka_unit_test(test_case_scenario_reruns),
      cmocka_unit_test(test_damaged_file_refused),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
