/* hscara results: a results database as a table, CSV or sensitivity ranking. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "io/outfile.h"
#include "hscara/results.h"

enum { OPT_CSV = 1, OPT_OUT, OPT_SENS, OPT_CASE, OPT_SCENARIO };

static const hs_cli_option options[] = {{"csv", 0, 0, OPT_CSV},
                                        {"output", 'o', 1, OPT_OUT},
                                        {"sensitivity", 0, 0, OPT_SENS},
                                        {"case", 0, 1, OPT_CASE},
                                        {"scenario", 0, 0, OPT_SCENARIO},
                                        {NULL, 0, 0, 0}};

typedef struct results_out {
  const hs_results *r;
  const hs_sensitivity *sens; /* NULL: the table or CSV */
  int csv;
  const hs_experiment_params *scenario; /* --case N --scenario: that case's scenario */
  const char *title;
} results_out;

static int fill_results(FILE *f, void *ctx) {
  const results_out *o = ctx;
  if (o->scenario) return hs_scenario_write(f, o->scenario, o->title) != 0;
  if (o->sens) hs_sensitivity_print(f, o->r, o->sens);
  else if (o->csv) return hs_results_write_csv(f, o->r);
  else hs_results_print(f, o->r);
  return 0;
}

static int results_main(int argc, char **argv) {
  hs_cli_parser ps = {argc, argv, 1, 0, "results"};
  const char *db = NULL, *out = NULL, *arg;
  int csv = 0, sens = 0, scenario = 0, id;
  long case_id = -1;
  while ((id = hs_cli_next(&ps, options, &arg)) != HS_CLI_END) {
    switch (id) {
    case 'h': fputs(hs_cmd_results.usage, stdout); return HS_EXIT_OK;
    case OPT_CSV: csv = 1; break;
    case OPT_OUT: out = arg; break;
    case OPT_SENS: sens = 1; break;
    case OPT_SCENARIO: scenario = 1; break;
    case OPT_CASE: {
      char *end;
      errno = 0;
      case_id = strtol(arg, &end, 10);
      if (end == arg || *end || errno || case_id < 0) {
        hs_cli_error("results", "--case '%s': expected a case id (0, 1, 2, ...)", arg);
        return HS_EXIT_USAGE;
      }
      break;
    }
    case HS_CLI_POSITIONAL:
      if (db) {
        hs_cli_error("results", "more than one database ('%s' and '%s')", db, arg);
        return HS_EXIT_USAGE;
      }
      db = arg;
      break;
    default: return HS_EXIT_USAGE;
    }
  }
  if (!db) {
    hs_cli_error("results", "no results database (see hscara results --help)");
    return HS_EXIT_USAGE;
  }
  if (scenario != (case_id >= 0) || (scenario && (csv || sens))) {
    hs_cli_error("results", "--case N goes with --scenario (and neither with --csv or "
                 "--sensitivity)");
    return HS_EXIT_USAGE;
  }
  hs_results r;
  hs_error err = {0};
  static hs_experiment_params p;
  char title[1024];
  if (scenario ? hs_results_case_params(db, case_id, &p, title, sizeof title, &err) != HS_OK
               : hs_results_load(db, &r, &err) != HS_OK) {
    hs_cli_error("results", "%s", err.msg);
    return HS_EXIT_USAGE;
  }
  int status = HS_EXIT_OK;
  static hs_sensitivity sv;
  results_out ro = {&r, sens ? &sv : NULL, csv, scenario ? &p : NULL, title};
  if (sens && hs_sensitivity_compute(&r, &sv, &err) != HS_OK) {
    hs_cli_error("results", "%s", err.msg);
    status = HS_EXIT_USAGE;
  } else if (!out) {
    fill_results(stdout, &ro);
  } else if (hs_write_stdio(out, fill_results, &ro, &err) != HS_OK) { /* docs/io.md */
    hs_cli_error("results", "%s", err.msg);
    status = HS_EXIT_USAGE;
  }
  if (!scenario) hs_results_free(&r);
  return status;
}

const hs_cli_command hs_cmd_results = {
    "results", "print or export a results database (table, CSV, sensitivity)",
    "usage: hscara results RESULTS.db [--csv] [--sensitivity] [-o FILE]\n"
    "       hscara results RESULTS.db --case N --scenario [-o FILE]\n"
    "\n"
    "Prints the cases of a study's results database (hscara sweep, hscara optimize): id,\n"
    "status, the varied keys and the kept metrics, units in the header, then the messages\n"
    "of the failed cases.\n"
    "\n"
    "  --csv           CSV instead: '#' lines (study, version, units NAME=UNIT), a header\n"
    "                  row and one row per case; empty fields for missing values\n"
    "  --sensitivity   rank the keys by their influence on each metric: standardised\n"
    "                  regression coefficients (Monte Carlo) or Morris mu* and sigma\n"
    "  --case N --scenario\n"
    "                  the complete effective scenario of case N (the study's base\n"
    "                  scenario with the case's values), which hscara run reruns\n"
    "  -o, --output F  write to F (atomically) instead of stdout\n"
    "  -h, --help      this text\n"
    "\n"
    "The database is plain SQLite: sqlite3 RESULTS.db 'SELECT * FROM cases' works too\n"
    "(schema: docs/studies.md).\n"
    "The database is only read (read-only, also on a read-only mount); a file that is\n"
    "not an hscara results database, or one missing a column, is refused.\n"
    "exit status: 0 ok, 2 usage error, not a results database or no such case.\n",
    results_main};
