/* The `hscara` command line, end to end (the binary in $HSCARA_BIN):
 *   - help, version, list, run --columns;
 *   - params -> file -> params is the identity for every built-in scenario, and a run
 *     from the printed file writes the same CSV as a run from the name;
 *   - every input error exits 2 with "hscara: <what>: <where>: <detail>" and writes no
 *     output; a diverging simulation exits 1 with time, state and last good value, and
 *     writes no output;
 *   - every built-in scenario runs (shortened) to a CSV with the record's columns and the
 *     expected number of rows, and to a MAT file that matio reads back. */
#define _POSIX_C_SOURCE 200809L
#include <dirent.h>
#include <matio.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "cli/cli.h"
#include "hscara/io.h"
#include "report/report.h"
#include "testutil.h"

static char g_bin[2048];
static char g_dir[64];   /* scratch directory of this test run */

typedef struct result {
  int status;            /* exit code */
  char out[1 << 16];
  char err[1 << 14];
} result;

static result g_res;

static void slurp(const char *path, char *buf, size_t n) {
  buf[0] = '\0';
  FILE *f = fopen(path, "r");
  if (!f) return;
  size_t len = fread(buf, 1, n - 1, f);
  buf[len] = '\0';
  fclose(f);
}

/* Runs "hscara ARGS" (printf-style) in the scratch directory; fills g_res. */
static int hscara(const char *fmt, ...) {
  char args[2048], cmd[8192], out[128], err[128];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(args, sizeof args, fmt, ap);
  va_end(ap);
  snprintf(out, sizeof out, "%s/stdout.txt", g_dir);
  snprintf(err, sizeof err, "%s/stderr.txt", g_dir);
  int n = snprintf(cmd, sizeof cmd, "cd '%s' && '%s' %s >'%s' 2>'%s'", g_dir, g_bin, args, out,
                   err);
  assert_true(n > 0 && (size_t)n < sizeof cmd);
  int st = system(cmd);
  assert_true(st != -1 && WIFEXITED(st));
  g_res.status = WEXITSTATUS(st);
  slurp(out, g_res.out, sizeof g_res.out);
  slurp(err, g_res.err, sizeof g_res.err);
  return g_res.status;
}

static void expect_err(const char *frag) {
  if (!strstr(g_res.err, frag)) print_error("stderr '%s' lacks '%s'\n", g_res.err, frag);
  assert_non_null(strstr(g_res.err, frag));
}

static void expect_out(const char *frag) {
  if (!strstr(g_res.out, frag)) print_error("stdout lacks '%s'\n", frag);
  assert_non_null(strstr(g_res.out, frag));
}

static int file_exists(const char *fmt, ...) {
  char path[512];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(path, sizeof path, fmt, ap);
  va_end(ap);
  struct stat st;
  return stat(path, &st) == 0;
}

/* Entries of dir (relative to the scratch directory); -1 if it does not exist. */
static int count_entries(const char *sub) {
  char path[512];
  snprintf(path, sizeof path, "%s/%s", g_dir, sub);
  return hs_test_count_entries(path);
}

static void write_file(const char *name, const char *text) {
  char path[512];
  snprintf(path, sizeof path, "%s/%s", g_dir, name);
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  fputs(text, f);
  fclose(f);
}

static char *read_file(const char *fmt, ...) {
  char path[512];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(path, sizeof path, fmt, ap);
  va_end(ap);
  return hs_test_read_file(path, NULL);
}

/* The CSV after its provenance lines (those starting with '#'). */
static const char *data_part(const char *csv) {
  while (*csv == '#') {
    const char *nl = strchr(csv, '\n');
    if (!nl) return csv + strlen(csv);
    csv = nl + 1;
  }
  return csv;
}

static int setup(void **state) {
  (void)state;
  hs_test_tool_path(g_bin, sizeof g_bin); /* the commands run in the scratch directory */
  snprintf(g_dir, sizeof g_dir, "/tmp/hscara_test_cli_XXXXXX");
  assert_non_null(mkdtemp(g_dir));
  /* hscara plot (test_quiet_everywhere) draws with PLplot's cairo driver */
  return hs_test_lsan_for_children(g_dir);
}

static int teardown(void **state) {
  (void)state;
  return hs_test_scratch_remove(g_dir);
}

/* ------------------------------------------------------------------ basics */

static void test_help_version_list(void **state) {
  (void)state;
  assert_int_equal(hscara("--help"), 0);
  expect_out("usage: hscara COMMAND");
  expect_out("run ");
  expect_out("params ");
  expect_out("list ");
  assert_int_equal(hscara("--version"), 0);
  expect_out("hscara 0.");
  const char *cmds[] = {"run", "params", "list"};
  for (int i = 0; i < 3; ++i) {
    assert_int_equal(hscara("%s --help", cmds[i]), 0);
    expect_out("usage: hscara ");
    expect_out(cmds[i]);
  }
  assert_int_equal(hscara(""), 2);
  expect_err("usage:");
  assert_int_equal(hscara("frobnicate"), 2);
  expect_err("hscara: frobnicate: unknown command");
  assert_int_equal(hscara("run --frob"), 2);
  expect_err("hscara: run: unknown option '--frob'");
  assert_int_equal(hscara("run --set"), 2);
  expect_err("needs a value");
  assert_int_equal(hscara("list"), 0);
  for (const char *const *n = hs_experiment_preset_names(); *n; ++n) expect_out(*n);
  assert_int_equal(hscara("run --columns"), 0);
  const hs_record_column *c = hs_record_columns();
  for (int j = 0; j < HS_REC_NCOL; ++j) expect_out(c[j].name);
}

/* ------------------------------------------------------------------ round trip */

static void test_params_roundtrip_every_preset(void **state) {
  (void)state;
  for (const char *const *n = hs_experiment_preset_names(); *n; ++n) {
    assert_int_equal(hscara("params %s --set solver.duration_s=0.125", *n), 0);
    char *first = strdup(g_res.out);
    write_file("p.yaml", first);
    assert_int_equal(hscara("params p.yaml"), 0);
    assert_string_equal(g_res.out, first);
    free(first);
  }
  /* no scenario: the default; the default equals its documented preset */
  assert_int_equal(hscara("params"), 0);
  char *def = strdup(g_res.out);
  assert_int_equal(hscara("params line-compensated"), 0);
  assert_string_equal(g_res.out, def);
  free(def);
}

/* A run from the printed file writes the same CSV, byte for byte, as a run from the
 * name with the same overrides. */
static void test_run_from_printed_file_equals_run_from_name(void **state) {
  (void)state;
  assert_int_equal(hscara("params rig-p2 --set solver.duration_s=0.04"), 0);
  char sub[600];
  snprintf(sub, sizeof sub, "%s/files", g_dir);
  assert_int_equal(mkdir(sub, 0777), 0);
  write_file("files/rig-p2.yaml", g_res.out);
  assert_int_equal(hscara("run rig-p2 --set solver.duration_s=0.04 -o byname -q"), 0);
  assert_int_equal(hscara("run files/rig-p2.yaml -o byfile -q"), 0);
  char *a = read_file("%s/byname/rig-p2.csv", g_dir);
  char *b = read_file("%s/byfile/rig-p2.csv", g_dir);
  assert_non_null(a);
  assert_non_null(b);
  assert_true(strlen(data_part(a)) > 1000);
  assert_string_equal(data_part(a), data_part(b));
  /* the same effective scenario is embedded in both */
  const char *sa = strstr(a, "\n# scenario:\n"), *sb = strstr(b, "\n# scenario:\n");
  assert_non_null(sa);
  assert_non_null(sb);
  assert_string_equal(sa, sb);
  free(a);
  free(b);
}

/* ------------------------------------------------------------------ errors */

/* Input errors: each row a scenario file to write first (or NULL), the arguments, and
 * a fragment of the expected message. Every one exits 2 and leaves no output in "err". */
static const struct {
  const char *file, *text, *args, *message;
} input_errors[] = {
    {"typo.yaml", "plant:\n  valve1:\n    rated_flow: 1e-3\n", "run typo.yaml",
     "hscara: run: typo.yaml:3:5: unknown key 'plant.valve1.rated_flow' (did you mean "
     "'plant.valve1.rated_flow_m3_s'?)"},
    {"syntax.yaml", "solver:\n  dt_s: 1e-5\n  dt_s: 2e-5\n", "run syntax.yaml",
     "hscara: run: syntax.yaml:3:3: YAML syntax error"},
    {NULL, NULL, "run --set plant.supply_pressure_Pa=-1",
     "hscara: run: --set: plant.supply_pressure_Pa = '-1': out of range; expected (0, 1e+08) Pa"},
    {"range.yaml", "plant:\n  column:\n    length_m: 0\n", "run range.yaml",
     "range.yaml:3:5: plant.column.length_m = '0': out of range; expected (0, 100] m"},
    {"type.yaml", "solver: {dt_s: {a: 1}}\n", "run type.yaml",
     "type.yaml:1:10: solver.dt_s: expected a scalar, got a mapping"},
    {NULL, NULL, "run missing.yaml", "hscara: run: missing.yaml: cannot open"},
    {NULL, NULL, "run no-such-scenario", "unknown scenario 'no-such-scenario'"},
    /* physical validation by the model, reported under the registry's key names */
    {NULL, NULL, "run --set plant.actuator1.angle_max_rad=-1",
     "hscara: run: default: plant.actuator1.angle_max_rad"},
    {NULL, NULL, "run --format xls", "--format xls: expected csv or mat"},
    {NULL, NULL, "params --set control.mode=compensate", "conventional | compensated"},
    {NULL, NULL, "params a.yaml b.yaml", "more than one scenario"},
};

static void test_input_errors_exit_2_without_output(void **state) {
  (void)state;
  for (size_t i = 0; i < sizeof input_errors / sizeof input_errors[0]; ++i) {
    if (input_errors[i].file) write_file(input_errors[i].file, input_errors[i].text);
    const int is_run = strncmp(input_errors[i].args, "run", 3) == 0;
    int rc = hscara("%s%s", input_errors[i].args, is_run ? " -o err" : "");
    if (rc != 2) print_error("'%s' exited %d\n", input_errors[i].args, rc);
    assert_int_equal(rc, 2);
    expect_err(input_errors[i].message);
    int n = count_entries("err");
    if (n > 0) print_error("'%s' left %d files in err/\n", input_errors[i].args, n);
    assert_true(n <= 0);
  }
}

static void test_divergence_exits_1_without_output(void **state) {
  (void)state;
  /* a step too long for a mode of the plant is a failed simulation (exit 1) that names
   * the mode, its time constant and the largest stable step, before any output. The
   * valve's spool (second order, wn = 2 pi 200 rad/s, zeta 1.05) has the eigenvalue
   * -wn (zeta + sqrt(zeta^2 - 1)) = -1.72e3 1/s, RK4 allows 2.785/1.72e3 = 1.62 ms (RK4
   * asked for: the presets default to Heun) */
  assert_int_equal(
      hscara("run arm-step --set solver.method=rk4 --set solver.dt_s=2e-3 --set solver.output_interval_s=2e-3 -o div"),
      1);
  expect_err("hscara: run: arm-step: simulation unstable at t = 0 s: solver.dt_s = 0.002 s "
             "is too long for RK4: valve 1 spool has an eigenvalue of magnitude 1.73e+03 1/s");
  expect_err("the largest stable step is 0.0016");
  assert_true(count_entries("div") <= 0);
  /* 500 column segments: the column's fastest mode */
  assert_int_equal(
      hscara("run --set solver.method=rk4 --set plant.column.model=segments --set plant.column.segments=500 -o div"), 1);
  expect_err("too long for RK4: column torsion modes (500 segments)");
  assert_true(count_entries("div") <= 0);
  /* 12 modes of the default (modal) column: its overdamped top modes */
  assert_int_equal(hscara("run --set solver.method=rk4 --set plant.column.modes=12 -o div"), 1);
  expect_err("too long for RK4: column torsion modes");
  assert_true(count_entries("div") <= 0);
  /* asked to, RK4 divides the steps and says so */
  assert_int_equal(hscara("run arm-step --set solver.method=rk4 --set solver.dt_s=2e-3 --set "
                          "solver.output_interval_s=2e-3 --set solver.substeps=auto -o div"),
                   0);
  expect_out("RK4 substeps            up to ");
  expect_out("(solver.substeps: auto)");
}

/* ------------------------------------------------------------------ every preset */

static void test_every_preset_runs_to_csv_and_mat(void **state) {
  (void)state;
  const double duration = 0.05;
  const hs_record_column *c = hs_record_columns();
  char header[2048] = "";
  for (int j = 0; j < HS_REC_NCOL; ++j) {
    strcat(header, j ? "," : "");
    strcat(header, c[j].name);
  }
  strcat(header, "\n");
  for (const char *const *n = hs_experiment_preset_names(); *n; ++n) {
    hs_experiment_params p;
    assert_int_equal(hs_experiment_preset(*n, &p), HS_OK);
    long rows = (long)(duration / p.solver.output_interval + 0.5) + 1;

    int rc = hscara("run %s --set solver.duration_s=%g -o all", *n, duration);
    if (rc) print_error("%s: %s\n", *n, g_res.err);
    assert_int_equal(rc, 0);
    expect_out("column twist, max");
    expect_out("real-time factor");
    expect_out(" N m at ");
    char *csv = read_file("%s/all/%s.csv", g_dir, *n);
    assert_non_null(csv);
    const char *data = data_part(csv);
    assert_memory_equal(data, header, strlen(header));
    long lines = 0;
    for (const char *s = data; *s; ++s) lines += *s == '\n';
    assert_int_equal(lines - 1, rows);
    free(csv);

    rc = hscara("run %s --set solver.duration_s=%g -o all --format mat --quiet", *n, duration);
    assert_int_equal(rc, 0);
    assert_string_equal(g_res.out, "");
    char path[512];
    snprintf(path, sizeof path, "%s/all/%s.mat", g_dir, *n);
    mat_t *mat = Mat_Open(path, MAT_ACC_RDONLY);
    assert_non_null(mat);
    for (int j = 0; j < HS_REC_NCOL; ++j) {
      matvar_t *v = Mat_VarReadInfo(mat, c[j].name);
      if (!v) print_error("%s.mat: no variable %s\n", *n, c[j].name);
      assert_non_null(v);
      assert_int_equal(v->dims[0], rows);
      assert_int_equal(v->dims[1], 1);
      Mat_VarFree(v);
    }
    matvar_t *s = Mat_VarRead(mat, "scenario");
    assert_non_null(s);
    Mat_VarFree(s);
    Mat_Close(mat);
  }
  assert_true(file_exists("%s/all", g_dir));
  /* only the finished files: no temporaries */
  int n = 0;
  for (const char *const *p = hs_experiment_preset_names(); *p; ++p) n += 2;
  assert_int_equal(count_entries("all"), n);
}

/* ------------------------------------------------------------------ conventions */

/* hs_cli_next directly: getopt_long's rules. */
static void test_option_parser_rules(void **state) {
  (void)state;
  static const hs_cli_option opts[] = {{"output", 'o', 1, 1}, {"quiet", 'q', 0, 2},
                                       {"set", 's', 1, 3},    {"summary", 0, 1, 4},
                                       {NULL, 0, 0, 0}};
  static const struct {
    const char *argv[6];
    int ids[6];         /* expected ids in order, then HS_CLI_END (or HS_CLI_BAD) */
    const char *val[6]; /* expected values */
  } k[] = {
      {{"run", "-qo", "DIR"}, {2, 1, HS_CLI_END}, {NULL, "DIR"}},
      {{"run", "-qoDIR"}, {2, 1, HS_CLI_END}, {NULL, "DIR"}},
      {{"run", "-oDIR", "-q"}, {1, 2, HS_CLI_END}, {"DIR", NULL}},
      {{"run", "--output=DIR"}, {1, HS_CLI_END}, {"DIR"}},
      {{"run", "--out", "DIR"}, {1, HS_CLI_END}, {"DIR"}},    /* an unambiguous start */
      {{"run", "--su=json"}, {4, HS_CLI_END}, {"json"}},
      {{"run", "--s", "x"}, {HS_CLI_BAD}, {NULL}},              /* set or summary? */
      {{"run", "-qz"}, {2, HS_CLI_BAD}, {NULL}},                /* unknown in a bundle */
      {{"run", "--quiet=1"}, {HS_CLI_BAD}, {NULL}},
      {{"run", "-o"}, {HS_CLI_BAD}, {NULL}},
      {{"run", "-", "x", "-q"}, {0, 0, 2, HS_CLI_END}, {"-", "x", NULL}},
      {{"run", "--", "-q", "-o"}, {0, 0, HS_CLI_END}, {"-q", "-o"}},
      {{"run", "-hq"}, {'h', 2, HS_CLI_END}, {NULL, NULL}},
  };
  for (size_t c = 0; c < sizeof k / sizeof k[0]; ++c) {
    int argc = 0;
    while (argc < 6 && k[c].argv[argc]) ++argc;
    hs_cli_parser ps = {argc, (char **)k[c].argv, 1, 0, "run"};
    for (int n = 0;; ++n) {
      const char *arg;
      int id = hs_cli_next(&ps, opts, &arg);
      if (id != k[c].ids[n]) print_error("case %zu, item %d: id %d\n", c, n, id);
      assert_int_equal(id, k[c].ids[n]);
      if (id == HS_CLI_END || id == HS_CLI_BAD) break;
      if (k[c].val[n]) assert_string_equal(arg, k[c].val[n]);
      else assert_null(arg);
    }
  }
}

static void test_option_forms_reach_the_command(void **state) {
  (void)state;
  const char *forms[] = {"-qo a1", "-qoa2", "-oa3 -q", "--output=a4 --quiet", "--out a5 --qu"};
  for (int i = 0; i < 5; ++i) {
    assert_int_equal(hscara("run rig-p2 --set solver.duration_s=0.01 %s", forms[i]), 0);
    assert_string_equal(g_res.out, ""); /* quiet */
    assert_string_equal(g_res.err, "");
    assert_true(file_exists("%s/a%d/rig-p2.csv", g_dir, i + 1));
  }
  /* --name, -o FILE.csv / FILE.mat */
  assert_int_equal(hscara("run rig-p2 --set solver.duration_s=0.01 -q -o n --name loop7"), 0);
  assert_true(file_exists("%s/n/loop7.csv", g_dir));
  assert_int_equal(hscara("run rig-p2 --set solver.duration_s=0.01 -q -o one.csv"), 0);
  assert_true(file_exists("%s/one.csv", g_dir));
  assert_int_equal(hscara("run rig-p2 --set solver.duration_s=0.01 -q -o sub/one.mat"), 0);
  mat_t *mat = NULL;
  char path[512];
  snprintf(path, sizeof path, "%s/sub/one.mat", g_dir);
  assert_non_null(mat = Mat_Open(path, MAT_ACC_RDONLY));
  Mat_Close(mat);
  assert_int_equal(hscara("run rig-p2 -q -o x.mat --format csv"), 2);
  expect_err("the name says mat, --format says csv");
  assert_int_equal(hscara("run rig-p2 -q -o - --format mat"), 2);
  expect_err("a MAT file cannot be streamed");
  assert_int_equal(hscara("run rig-p2 -q --name a/b"), 2);
  expect_err("--name 'a/b'");
  /* params -o FILE */
  assert_int_equal(hscara("params rig-p2 -o p.yaml"), 0);
  assert_string_equal(g_res.out, "");
  char *a = read_file("%s/p.yaml", g_dir);
  assert_int_equal(hscara("params rig-p2"), 0);
  assert_non_null(a);
  assert_string_equal(a, g_res.out);
  free(a);
}

/* `default` is a name; `-` reads the scenario from standard input. */
static void test_default_and_stdin(void **state) {
  (void)state;
  assert_int_equal(hscara("params"), 0);
  char *def = strdup(g_res.out);
  assert_int_equal(hscara("params default"), 0);
  assert_string_equal(g_res.out, def);
  assert_int_equal(hscara("list"), 0);
  expect_out("default ");
  assert_int_equal(hscara("run default --set solver.duration_s=0.01 -q -o d"), 0);
  assert_true(file_exists("%s/d/default.csv", g_dir));
  /* `default` stays the built-in name when a directory of that name is here (the record
   * directory `run -o default` makes), and is a base like any built-in name */
  assert_int_equal(hscara("run default --set solver.duration_s=0.01 -q -o default"), 0);
  assert_int_equal(hscara("params default"), 0);
  assert_string_equal(g_res.out, def);
  assert_int_equal(hscara("run default --set solver.duration_s=0.01 -q -o d2"), 0);
  assert_true(file_exists("%s/d2/default.csv", g_dir));
  assert_int_equal(hscara("params ./default"), 2); /* a directory is never a scenario */
  expect_err("hscara: params: ./default: is a directory, not a scenario file");
  write_file("base-default.yaml", "base: default\nsolver: {duration_s: 0.01}\n");
  assert_int_equal(hscara("params base-default.yaml"), 0);
  char *via_base = strdup(g_res.out);
  assert_int_equal(hscara("params default --set solver.duration_s=0.01"), 0);
  assert_string_equal(via_base, g_res.out);
  free(via_base);
  free(def);
  /* params | run -: the same data as the run by name */
  assert_int_equal(hscara("params rig-p2 --set solver.duration_s=0.02 | '%s' run - -q -o s", g_bin),
                   0);
  assert_int_equal(hscara("run rig-p2 --set solver.duration_s=0.02 -q -o s"), 0);
  char *a = read_file("%s/s/stdin.csv", g_dir), *b = read_file("%s/s/rig-p2.csv", g_dir);
  assert_non_null(a);
  assert_non_null(b);
  assert_string_equal(data_part(a), data_part(b));
  assert_non_null(strstr(a, "# scenario_name: stdin\n"));
  free(a);
  free(b);
  assert_int_equal(hscara("params - < /dev/null"), 2); /* a device is not a scenario */
  expect_err("hscara: params: stdin: ");
  assert_int_equal(hscara("run - -q < s/rig-p2.csv"), 2); /* not a scenario */
  expect_err("hscara: run: stdin:");
}

/* -o -: the record on stdout as the run goes, the summary on stderr. */
static void test_record_streamed_to_stdout(void **state) {
  (void)state;
  assert_int_equal(hscara("run rig-p2 --set solver.duration_s=0.02 -o -"), 0);
  assert_memory_equal(g_res.out, "# hscara-record 1\n", 18);
  expect_err("scenario rig-p2: ");
  expect_err("output                  stdout");
  char *streamed = read_file("%s/stdout.txt", g_dir); /* all of it: g_res.out is capped */
  assert_non_null(streamed);
  assert_int_equal(hscara("run rig-p2 --set solver.duration_s=0.02 -q -o f"), 0);
  char *file = read_file("%s/f/rig-p2.csv", g_dir);
  assert_non_null(file);
  assert_string_equal(data_part(streamed), data_part(file));
  free(streamed);
  free(file);
  /* a failed run (here refused by the step check: the valve spool's mode needs a step
   * under 1.6 ms) leaves a partial stream and exits non-zero */
  assert_int_equal(
      hscara("run arm-step --set solver.dt_s=1e-2 --set solver.output_interval_s=1e-2 -o -"), 1);
  expect_err("simulation unstable");
  expect_err("stdout: the record streamed so far is incomplete");
  assert_memory_equal(g_res.out, "# hscara-record 1\n", 18);
}

/* The output location is checked before the run: a run that would diverge (exit 1)
 * exits 2 for an unusable directory instead, so the check came first. */
static void test_output_checked_before_simulating(void **state) {
  (void)state;
  write_file("plain", "x");
  const char *diverging = "arm-step --set solver.dt_s=1e-2 --set solver.output_interval_s=1e-2";
  assert_int_equal(hscara("run %s -o plain/sub", diverging), 2);
  expect_err("plain/sub: cannot create the output directory");
  assert_int_equal(hscara("run %s -o plain/sub --format mat", diverging), 2);
  expect_err("plain/sub: cannot create the output directory");
  assert_int_equal(hscara("run %s -o plain/x.csv", diverging), 2);
}

/* A failed run leaves an older record in place and says so. */
static void test_failed_run_names_the_older_record(void **state) {
  (void)state;
  assert_int_equal(hscara("run arm-step --set solver.duration_s=0.01 -q -o old"), 0);
  char *before = read_file("%s/old/arm-step.csv", g_dir);
  assert_non_null(before);
  assert_int_equal(
      hscara("run arm-step --set solver.dt_s=1e-2 --set solver.output_interval_s=1e-2 -o old"), 1);
  expect_err("old/arm-step.csv: left as it was, from an earlier run");
  char *after = read_file("%s/old/arm-step.csv", g_dir);
  assert_non_null(after);
  assert_string_equal(before, after);
  assert_int_equal(count_entries("old"), 1);
  free(before);
  free(after);
}

/* --summary: the machine form on stdout, the printed one moves to stderr. */
static void test_machine_summary_options(void **state) {
  (void)state;
  assert_int_equal(hscara("run rig-p2 --set solver.duration_s=0.01 -o m --summary json"), 0);
  assert_memory_equal(g_res.out, "{\n  \"format\": \"hscara-summary 1\",", 32);
  expect_out("\"max_twist\": ");
  expect_err("scenario rig-p2: ");
  assert_int_equal(hscara("run rig-p2 --set solver.duration_s=0.01 -o m --summary csv "
                          "--summary-file m/s.csv"),
                   0);
  expect_out("scenario rig-p2: "); /* stdout is free again */
  char *t = read_file("%s/m/s.csv", g_dir);
  assert_non_null(t);
  assert_non_null(strstr(t, "\nmetric,value,unit,description\nmax_twist,"));
  free(t);
  /* the method the run stepped with: what auto took (as the printed summary says), or the
   * one set */
  assert_int_equal(hscara("run rig-p2 --set solver.duration_s=0.01 -o m --summary json"), 0);
  expect_out("\n  \"solver_method\": \"ab3\",\n");
  expect_err("AB3 (auto) steps");
  assert_int_equal(hscara("run rig-p2 --set solver.duration_s=0.01 -o m --summary json "
                          "--set plant.actuator1.coulomb_N_m=30"),
                   0);
  expect_out("\n  \"solver_method\": \"heun\",\n");
  expect_err("Heun (auto) steps");
  assert_int_equal(hscara("run rig-p2 --set solver.duration_s=0.01 -o m --summary csv "
                          "--set solver.method=rk4"),
                   0);
  expect_out("\n# solver_method: rk4\nmetric,value,unit,description\n");
  assert_int_equal(hscara("run rig-p2 -o - --summary json"), 2);
  expect_err("stdout carries the record");
  assert_int_equal(hscara("run rig-p2 --summary xml"), 2);
  expect_err("--summary xml: expected json or csv");
}

/* -q means quiet in every command that prints a line on success: nothing on stdout, the
 * output written all the same. The report and the FMU need pieces a build may lack (the
 * npm plotting library, the FMU module); without them those two are reported, not run. */
static void test_quiet_everywhere(void **state) {
  (void)state;
  assert_int_equal(hscara("run arm-step --set solver.duration_s=0.02 -q -o q"), 0);
  assert_string_equal(g_res.out, "");
  assert_int_equal(hscara("plot q/arm-step.csv theta1 -q -o q/f.png"), 0);
  assert_string_equal(g_res.out, "");
  assert_true(file_exists("%s/q/f.png", g_dir));
  if (hs_report_available()) {
    assert_int_equal(hscara("report q/arm-step.csv -q -o q/rep"), 0);
    assert_string_equal(g_res.out, "");
    assert_true(file_exists("%s/q/rep/index.html", g_dir));
  } else {
    print_message("report -q not checked: this build has no plotting library (npm)\n");
  }
  char so[2100];
  snprintf(so, sizeof so, "%s", g_bin);
  char *slash = strrchr(so, '/');
  if (slash) snprintf(slash + 1, sizeof so - (size_t)(slash + 1 - so), "hscara_plant.so");
  const char *zip = getenv("HSCARA_HAVE_LIBZIP");
  if (zip && strcmp(zip, "0") == 0) {
    print_message("fmu -q not checked: hscara built without libzip\n");
  } else if (slash && file_exists("%s", so)) {
    assert_int_equal(hscara("fmu arm-step -q -o q/a.fmu"), 0);
    assert_string_equal(g_res.out, "");
    assert_true(file_exists("%s/q/a.fmu", g_dir));
    /* an FMU steps with a fixed-step method: a variable-step one is refused at export
     * (it was replaced by RK4 without a word), and no file is written */
    assert_int_equal(hscara("fmu arm-step --set solver.method=bdf -q -o q/b.fmu"), 2);
    expect_err("solver.method = bdf: an FMU steps with a fixed-step method");
    assert_false(file_exists("%s/q/b.fmu", g_dir));
  } else {
    print_message("fmu -q not checked: no FMU module beside %s\n", g_bin);
  }
  assert_int_equal(hscara("plot q/arm-step.csv theta1 -o q/g.png"), 0); /* and not quiet */
  expect_out("q/g.png");
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_help_version_list),
      cmocka_unit_test(test_params_roundtrip_every_preset),
      cmocka_unit_test(test_run_from_printed_file_equals_run_from_name),
      cmocka_unit_test(test_input_errors_exit_2_without_output),
      cmocka_unit_test(test_divergence_exits_1_without_output),
      cmocka_unit_test(test_every_preset_runs_to_csv_and_mat),
      cmocka_unit_test(test_option_parser_rules),
      cmocka_unit_test(test_option_forms_reach_the_command),
      cmocka_unit_test(test_default_and_stdin),
      cmocka_unit_test(test_record_streamed_to_stdout),
      cmocka_unit_test(test_output_checked_before_simulating),
      cmocka_unit_test(test_failed_run_names_the_older_record),
      cmocka_unit_test(test_machine_summary_options),
      cmocka_unit_test(test_quiet_everywhere),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
