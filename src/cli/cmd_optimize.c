/* hscara optimize: an optimisation study (NLopt) into a results database. */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "cli.h"
#include "hscara/results.h"
#include "hscara/sweep.h"

enum { OPT_OUT = 1, OPT_NEW, OPT_KEEP, OPT_PLOT, OPT_QUIET };

static const hs_cli_option options[] = {{"output", 'o', 1, OPT_OUT},
                                        {"new", 0, 0, OPT_NEW},
                                        {"keep-records", 0, 0, OPT_KEEP},
                                        {"plot", 0, 1, OPT_PLOT},
                                        {"quiet", 'q', 0, OPT_QUIET},
                                        {NULL, 0, 0, 0}};

static int optimize_main(int argc, char **argv) {
  hs_cli_parser ps = {argc, argv, 1, 0, "optimize"};
  hs_sweep_options o;
  memset(&o, 0, sizeof o);
  const char *study_path = NULL, *plot_dir = NULL, *arg;
  int quiet = 0, id;
  while ((id = hs_cli_next(&ps, options, &arg)) != HS_CLI_END) {
    switch (id) {
    case 'h': fputs(hs_cmd_optimize.usage, stdout); return HS_EXIT_OK;
    case OPT_OUT: o.db_path = arg; break;
    case OPT_NEW: o.fresh = 1; break;
    case OPT_KEEP: o.keep_records = 1; break;
    case OPT_PLOT: plot_dir = arg; break;
    case OPT_QUIET: quiet = 1; break;
    case HS_CLI_POSITIONAL:
      if (study_path) {
        hs_cli_error("optimize", "more than one study file ('%s' and '%s')", study_path, arg);
        return HS_EXIT_USAGE;
      }
      study_path = arg;
      break;
    default: return HS_EXIT_USAGE;
    }
  }
  if (!study_path || !o.db_path || !*o.db_path) {
    hs_cli_error("optimize", "usage: hscara optimize STUDY.yaml -o RESULTS.db (see --help)");
    return HS_EXIT_USAGE;
  }
  hs_study s;
  hs_error err = {0};
  if (hs_study_read_file(study_path, &s, &err) != HS_OK) {
    hs_cli_error("optimize", "%s", err.msg);
    return HS_EXIT_USAGE;
  }
  if (s.kind != HS_STUDY_OPTIMIZE) {
    hs_cli_error("optimize", "%s: not an optimisation study (no optimize:); run it with hscara "
                 "sweep", study_path);
    hs_study_free(&s);
    return HS_EXIT_USAGE;
  }
  o.progress = !quiet && isatty(STDERR_FILENO);
  hs_opt_result res;
  int status = HS_EXIT_OK;
  if (hs_optimize_run(&s, &o, &res, &err) != HS_OK) {
    hs_cli_error("optimize", "%s", err.msg);
    status = HS_EXIT_USAGE;
  } else {
    if (!quiet) {
      printf("optimize %s: %ld evaluations (%ld run now), %s\n", s.name, res.evaluations, res.ran,
             res.stop_reason);
      if (res.best_id < 0) {
        printf("  no feasible point found\n");
      } else {
        printf("  best: case %ld, objective %.9g (%s", res.best_id,
               s.opt.maximize ? -res.best_objective : res.best_objective,
               s.opt.maximize ? "maximised" : "minimised");
        for (int i = 0; i < s.opt.nobjective; ++i)
          printf("%s%g x %s [%s]", i ? " + " : ": ", s.opt.objective[i].weight,
                 hs_study_metric_name(s.opt.objective[i].metric),
                 hs_study_metric_unit(s.opt.objective[i].metric));
        printf(")\n");
        for (int k = 0; k < s.nkeys; ++k)
          printf("  %-40s %.9g %s\n", s.keys[k].name, res.best_x[k], s.keys[k].target.unit);
        if (res.have_ci) hs_ident_print(stdout, &s, &res.ci);
      }
      printf("  results in %s (hscara results %s)\n", o.db_path, o.db_path);
    }
    if (res.best_id < 0) status = HS_EXIT_SIM;
    if (plot_dir) {
      int n = hs_study_plot(o.db_path, plot_dir, NULL, 0, &err);
      if (n < 0) {
        hs_cli_error("optimize", "%s", err.msg);
        status = HS_EXIT_USAGE;
      } else if (!quiet) {
        printf("%d figures in %s\n", n, plot_dir);
      }
    }
  }
  hs_study_free(&s);
  return status;
}

const hs_cli_command hs_cmd_optimize = {
    "optimize", "optimise keys of a scenario against metrics (NLopt) into a database",
    "usage: hscara optimize STUDY.yaml -o RESULTS.db [--new] [--keep-records] [--plot DIR]\n"
    "                       [--quiet]\n"
    "\n"
    "Reads an optimisation study (optimize: variables with bounds, an objective of metrics\n"
    "to minimise or maximise, constraints on metrics, the algorithm, a budget and\n"
    "tolerances; docs/studies.md) and runs the NLopt algorithm, each evaluation a case of\n"
    "RESULTS.db (SQLite; objective and feasible columns). A failed simulation is an\n"
    "infeasible point. Run again, the same command replays the stored evaluations without\n"
    "running them and goes on; a database of another study is refused.\n"
    "Prints the best feasible point: its case id, objective and variables. When the\n"
    "objective is measured_ssr (identification from measured records), also each fitted\n"
    "parameter's standard error and 95 % confidence interval (Student t) and their\n"
    "correlation, from the residual Jacobian at the optimum, stored in the database's\n"
    "table estimates (and estimate_correlation).\n"
    "\n"
    "  -o, --output DB     results database (created if needed)\n"
    "      --new           start afresh: delete the study's evaluations in DB first\n"
    "      --keep-records  keep each evaluation's record as DB.records/case-NNNNNN.csv\n"
    "      --plot DIR      write the convergence history (PNG + CSV) into DIR\n"
    "  -q, --quiet         no progress, no summary\n"
    "  -h, --help          this text\n"
    "\n"
    "exit status: 0 a feasible point found, 1 none found, 2 usage or input error.\n",
    optimize_main};
