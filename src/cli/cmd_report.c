/* hscara report: the HTML report of a scenario (run first), of a record file or of a
 * study's results database. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>

#include "cli.h"
#include "hscara/handles.h"
#include "hscara/results.h"
#include "report/report.h"

enum { OPT_SET = 1, OPT_OUT, OPT_MAX_ROWS, OPT_QUIET };

static const hs_cli_option options[] = {{"set", 's', 1, OPT_SET},
                                        {"output", 'o', 1, OPT_OUT},
                                        {"max-rows", 0, 1, OPT_MAX_ROWS},
                                        {"quiet", 'q', 0, OPT_QUIET},
                                        {NULL, 0, 0, 0}};

static int has_suffix(const char *s, const char *suf) {
  size_t n = strlen(s), m = strlen(suf);
  return n >= m && strcmp(s + n - m, suf) == 0;
}

/* The scenario as YAML, titled with its name (free with free). */
static char *scenario_text(const hs_experiment_params *p, const char *name) {
  char title[320];
  snprintf(title, sizeof title, "scenario %s", name);
  return hs_scenario_to_text(p, title);
}

static int write_report(const char *dir, const hs_report_input *in, int quiet) {
  hs_error err = {0};
  if (hs_report_write(dir, in, &err)) {
    hs_cli_error("report", "%s", err.msg);
    return HS_EXIT_USAGE;
  }
  if (!quiet)
    printf("report: %s/index.html (%ld rows of %s)\n", dir, in->rec->nrows, in->rec->path);
  return HS_EXIT_OK;
}

int hs_cli_report_run(const char *dir, const char *name, const hs_experiment_params *p,
                      const hs_experiment *e, double wall, long max_rows, int quiet) {
  hs_error err = {0};
  hs_recfile rec;
  if (hs_recfile_from_record(hs_experiment_record(e), name, &rec, &err)) {
    hs_cli_error("report", "%s", err.msg);
    return HS_EXIT_USAGE;
  }
  /* the provenance a record of this run carries (hs_write_record_csv's): version, the
   * build's commit, the command line as typed, the date */
  char now[32];
  hs_provenance_now(now, sizeof now);
  rec.version = hs_report_strdup(HS_CLI_VERSION);
  rec.commit = hs_report_strdup(hs_commit());
  const char *command = hs_provenance_command();
  rec.command = *command ? hs_report_strdup(command) : NULL;
  rec.date_utc = hs_report_strdup(now);
  rec.scenario_name = hs_report_strdup(name);
  rec.scenario = scenario_text(p, name);
  hs_summary s;
  hs_experiment_summary(e, &s);
  hs_report_metric m[HS_REPORT_MAX_METRICS];
  hs_report_input in = {HS_REPORT_RUN, &rec, p, "the scenario that was run", m,
                        hs_report_metrics_from_summary(&s, wall, m), "hscara run summary", max_rows,
                        "hscara " HS_CLI_VERSION, NULL};
  int rc = write_report(dir, &in, quiet);
  hs_recfile_free(&rec);
  return rc;
}

/* A record file: geometry from its embedded scenario, else from the preset it names, else
 * the built-in default (said on the page). */
static int report_record(const char *path, const char *dir, long max_rows, int quiet) {
  hs_error err = {0};
  hs_recfile rec;
  if (hs_recfile_read(path, &rec, &err)) {
    hs_cli_error("report", "%s", err.msg);
    return HS_EXIT_USAGE;
  }
  hs_experiment_params p;
  const char *source = NULL;
  if (rec.scenario) {
    if (hs_scenario_read_string(rec.scenario, "embedded scenario", &p, &err) == HS_OK)
      source = "the scenario embedded in the record";
    else
      fprintf(stderr, "hscara: report: %s: the embedded scenario does not read (%s); the arm "
                      "is drawn with other dimensions\n", path, err.msg);
  }
  if (!source && rec.scenario_name && hs_experiment_preset(rec.scenario_name, &p) == HS_OK)
    source = "the built-in scenario the record names";
  hs_report_metric m[HS_REPORT_MAX_METRICS];
  hs_report_input in = {HS_REPORT_RUN, &rec, source ? &p : NULL, source, m,
                        hs_report_metrics_from_record(&rec, m), "computed from the record",
                        max_rows, "hscara " HS_CLI_VERSION, NULL};
  int rc = write_report(dir, &in, quiet);
  hs_recfile_free(&rec);
  return rc;
}

/* What a file starts with: 1 an SQLite database (its 16-byte header), 0 something else,
 * -1 it cannot be read (errno says why). */
static int sqlite_header(const char *path) {
  FILE *f = fopen(path, "rb");
  if (!f) return -1;
  char head[16];
  size_t n = fread(head, 1, sizeof head, f);
  fclose(f);
  return n == sizeof head && memcmp(head, "SQLite format 3", 16) == 0;
}

static int is_regular_file(const char *path) {
  struct stat st;
  return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

/* A study's results database: its table and its figures. */
static int report_study(const char *path, const char *dir, long max_rows, int quiet) {
  int head = sqlite_header(path);
  if (head < 0) {
    hs_cli_error("report", "%s: cannot open: %s", path, strerror(errno));
    return HS_EXIT_USAGE;
  }
  if (head == 0) {
    hs_cli_error("report", "%s: not an SQLite database, so not a study's results database "
                           "(hscara sweep and hscara optimize write those)", path);
    return HS_EXIT_USAGE;
  }
  hs_error err = {0};
  hs_results r;
  if (hs_results_load(path, &r, &err)) {
    hs_cli_error("report", "%s", err.msg);
    return HS_EXIT_USAGE;
  }
  hs_report_input in = {HS_REPORT_STUDY, NULL, NULL, NULL, NULL, 0, NULL, max_rows,
                        "hscara " HS_CLI_VERSION, &r};
  int rc = HS_EXIT_OK;
  if (hs_report_write(dir, &in, &err)) {
    hs_cli_error("report", "%s", err.msg);
    rc = HS_EXIT_USAGE;
  } else {
    long ok, failed, input;
    hs_results_counts(&r, &ok, &failed, &input);
    if (!quiet)
      printf("report: %s/index.html (study %s: %ld cases, %ld ok, %ld failed, %ld input "
             "errors)\n", dir, r.name, r.nrows, ok, failed, input);
  }
  hs_results_free(&r);
  return rc;
}

static int report_main(int argc, char **argv) {
  hs_cli_parser ps = {argc, argv, 1, 0, "report"};
  hs_cli_scenario sc = {NULL, (const char **)argv, 0};
  const char *dir = "report", *arg;
  long max_rows = 0;
  int id, quiet = 0;
  while ((id = hs_cli_next(&ps, options, &arg)) != HS_CLI_END) {
    int taken = hs_cli_scenario_arg(&sc, "report", id, OPT_SET, arg);
    if (taken < 0) return HS_EXIT_USAGE;
    if (taken) continue;
    switch (id) {
    case 'h': fputs(hs_cmd_report.usage, stdout); return HS_EXIT_OK;
    case OPT_OUT: dir = arg; break;
    case OPT_QUIET: quiet = 1; break;
    case OPT_MAX_ROWS: {
      char *end;
      max_rows = strtol(arg, &end, 10);
      if (*end || max_rows < 2 || max_rows > 10000000) {
        hs_cli_error("report", "--max-rows %s: expected a whole number in [2, 10000000]", arg);
        return HS_EXIT_USAGE;
      }
      break;
    }
    default: return HS_EXIT_USAGE;
    }
  }
  if (!*dir) {
    hs_cli_error("report", "--output: empty directory name");
    return HS_EXIT_USAGE;
  }
  if (!hs_report_available()) {
    hs_error err = {0};
    hs_report_write(dir, &(hs_report_input){0}, &err);
    hs_cli_error("report", "%s", err.msg);
    return HS_EXIT_USAGE;
  }
  const char *a = sc.scenario;
  /* a study database by its header whatever its name, or by its name when it is missing
   * or not a database (the message says which) */
  if (a && ((is_regular_file(a) && sqlite_header(a) == 1) || has_suffix(a, ".db") ||
            has_suffix(a, ".sqlite"))) {
    if (sc.nsets) {
      hs_cli_error("report", "--set applies to scenarios, not to the study database %s", a);
      return HS_EXIT_USAGE;
    }
    return report_study(a, dir, max_rows, quiet);
  }
  if (a && (has_suffix(a, ".csv") || has_suffix(a, ".mat"))) {
    if (sc.nsets) {
      hs_cli_error("report", "--set applies to scenarios, not to the record %s", a);
      return HS_EXIT_USAGE;
    }
    return report_record(a, dir, max_rows, quiet);
  }
  hs_experiment_params p;
  char name[256];
  int rc = hs_cli_load("report", &sc, &p, name, sizeof name);
  if (rc) return rc;
  hs_error err = {0};
  hs_experiment *e = NULL;
  if (hs_experiment_create(&p, &e, &err)) {
    hs_param_qualify_message(err.msg, sizeof err.msg);
    hs_cli_error("report", "%s: %s", name, err.msg);
    return HS_EXIT_USAGE;
  }
  struct timespec t0, t1;
  clock_gettime(CLOCK_MONOTONIC, &t0);
  rc = hs_experiment_run(e, &err);
  clock_gettime(CLOCK_MONOTONIC, &t1);
  if (rc) {
    hs_param_qualify_message(err.msg, sizeof err.msg);
    hs_cli_error("report", "%s: %s", name, err.msg);
    hs_experiment_free(&e);
    return rc == HS_EINVAL || rc == HS_EUNREACHABLE ? HS_EXIT_USAGE : HS_EXIT_SIM;
  }
  double wall = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
  rc = hs_cli_report_run(dir, name, &p, e, wall, max_rows, quiet);
  hs_experiment_free(&e);
  return rc;
}

const hs_cli_command hs_cmd_report = {
    "report", "an HTML report: a run (arm animated, plots) or a study's results",
    "usage: hscara report [SCENARIO|NAME] [--set KEY=VALUE ...] [-o DIR] [--max-rows N] [-q]\n"
    "       hscara report RECORD.csv|RECORD.mat [-o DIR] [--max-rows N] [-q]\n"
    "       hscara report RESULTS.db [-o DIR] [--max-rows N] [-q]\n"
    "\n"
    "Writes DIR/index.html, one self-contained page that opens from disk without network:\n"
    "the top view of the robot at its true pose (column section, twist dial exaggerated\n"
    "by the factor it states, both links, actuators, end effector, desired path and the\n"
    "trace of the actual one) animated with play/pause, speed and a time slider at the\n"
    "record's time base; time plots with zoom (drag; double-click resets), values on\n"
    "hover and a plot of any columns you choose; the summary table, the effective\n"
    "scenario and the provenance (version, command, date).\n"
    "A scenario is run first (as hscara run would); a record written by hscara run is\n"
    "shown as it is, the arm drawn with the dimensions of the scenario it carries.\n"
    "For a study's results database (hscara sweep, hscara optimize; told by its SQLite\n"
    "header) the page shows the provenance and the study file, the cases counted by\n"
    "status, the results table (one row per case: key values and metrics with their\n"
    "units, each failed case's message; sorted by a click on a column's header, 50 rows\n"
    "a page) and the study's figures: each kept metric against each varied key.\n"
    "\n"
    "  SCENARIO           a YAML file, or a built-in name (hscara list)\n"
    "  RECORD             a .csv or .mat record of hscara run\n"
    "  RESULTS.db         a study's results database\n"
    "  -s, --set K=V      override one key of the scenario; repeatable\n"
    "  -o, --output DIR   the report's directory, created if needed (default: report)\n"
    "      --max-rows N   record rows (study: cases) kept in the page, every k-th\n"
    "                     (default 4000)\n"
    "  -q, --quiet        print nothing but errors\n"
    "  -h, --help         this text\n"
    "\n"
    "Also: hscara run ... --report DIR. The page is written to a temporary file and\n"
    "renamed: an error leaves no page.\n"
    "exit status: 0 ok, 1 simulation failed, 2 usage or input error.\n",
    report_main};
