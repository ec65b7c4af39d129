/* hscara sweep: every case of a study file into a results database (hscara/sweep.h,
 * docs/studies.md). */
#define _POSIX_C_SOURCE 200809L
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "cli.h"
#include "hscara/results.h"
#include "hscara/sweep.h"
#include "study/mpi/mpi_exec.h"

enum { OPT_OUT = 1, OPT_JOBS, OPT_NEW, OPT_KEEP, OPT_PLOT, OPT_QUIET, OPT_METRICS, OPT_MAX,
       OPT_CASES, OPT_LANES };

static const hs_cli_option options[] = {{"output", 'o', 1, OPT_OUT},
                                        {"jobs", 'j', 1, OPT_JOBS},
                                        {"new", 0, 0, OPT_NEW},
                                        {"keep-records", 0, 0, OPT_KEEP},
                                        {"plot", 0, 1, OPT_PLOT},
                                        {"quiet", 'q', 0, OPT_QUIET},
                                        {"metrics", 0, 0, OPT_METRICS},
                                        {"max-cases", 0, 1, OPT_MAX},
                                        {"cases", 0, 0, OPT_CASES},
                                        {"lanes", 0, 1, OPT_LANES},
                                        {NULL, 0, 0, 0}};

void hs_cli_print_metrics(FILE *f) {
  fprintf(f, "%-28s %-12s %s\n", "metric", "unit", "description");
  for (int i = 0; i < hs_study_metric_count(); ++i)
    fprintf(f, "%-28s %-12s %s\n", hs_study_metric_name(i), hs_study_metric_unit(i),
            hs_study_metric_description(i));
}

int hs_cli_parse_count(const char *cmd, const char *opt, const char *arg, long lo, long hi,
                       long *out) {
  char *end;
  long n = strtol(arg, &end, 10);
  if (end == arg || *end || n < lo || n > hi) {
    hs_cli_error(cmd, "%s %s: expected an integer in [%ld, %ld]", opt, arg, lo, hi);
    return -1;
  }
  *out = n;
  return 0;
}

static void print_cases(const hs_study *s) {
  printf("%6s", "case");
  for (int k = 0; k < s->nkeys; ++k) printf(" %s [%s]", s->keys[k].name, s->keys[k].target.unit);
  printf("\n");
  char buf[64];
  for (long i = 0; i < s->ncases; ++i) {
    printf("%6ld", i);
    for (int k = 0; k < s->nkeys; ++k) {
      hs_study_value_text(s, i, k, buf, sizeof buf);
      printf(" %s", buf);
    }
    printf("\n");
  }
}

/* Ctrl-C (SIGINT) or SIGTERM during a sweep: the first asks the sweep to stop after
 * storing what has arrived (hs_sweep_options.on_progress); a second one ends the process
 * at once, as before (the database is consistent after a kill too). */
static volatile sig_atomic_t g_stop_signal;
static struct sigaction g_old_int, g_old_term;

static void on_stop_signal(int sig) {
  if (g_stop_signal) {
    sigaction(SIGINT, &g_old_int, NULL);
    sigaction(SIGTERM, &g_old_term, NULL);
    raise(sig);
    return;
  }
  g_stop_signal = sig;
}

static int stop_requested(void *ctx, const hs_sweep_stats *st) {
  (void)ctx;
  (void)st;
  return g_stop_signal != 0;
}

static void catch_stop_signals(int on) {
  if (!on) {
    sigaction(SIGINT, &g_old_int, NULL);
    sigaction(SIGTERM, &g_old_term, NULL);
    return;
  }
  struct sigaction sa;
  memset(&sa, 0, sizeof sa);
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  g_stop_signal = 0;
  sigaction(SIGINT, &sa, &g_old_int);
  sigaction(SIGTERM, &sa, &g_old_term);
}

static int sweep_main(int argc, char **argv) {
  hs_cli_parser ps = {argc, argv, 1, 0, "sweep"};
  hs_sweep_options o;
  memset(&o, 0, sizeof o);
  const char *study_path = NULL, *plot_dir = NULL, *arg;
  int quiet = 0, list_cases = 0, id;
  long v;
  while ((id = hs_cli_next(&ps, options, &arg)) != HS_CLI_END) {
    switch (id) {
    case 'h': fputs(hs_cmd_sweep.usage, stdout); return HS_EXIT_OK;
    case OPT_OUT: o.db_path = arg; break;
    case OPT_JOBS:
      if (hs_cli_parse_count("sweep", "--jobs", arg, 1, 256, &v)) return HS_EXIT_USAGE;
      o.jobs = (int)v;
      break;
    case OPT_NEW: o.fresh = 1; break;
    case OPT_KEEP: o.keep_records = 1; break;
    case OPT_PLOT: plot_dir = arg; break;
    case OPT_QUIET: quiet = 1; break;
    case OPT_METRICS: hs_cli_print_metrics(stdout); return HS_EXIT_OK;
    case OPT_MAX:
      if (hs_cli_parse_count("sweep", "--max-cases", arg, 1, 1000000000L, &o.max_cases))
        return HS_EXIT_USAGE;
      break;
    case OPT_CASES: list_cases = 1; break;
    case OPT_LANES:
      if (strcmp(arg, "auto") == 0) {
        o.lanes = 0;
        break;
      }
      if (strcmp(arg, "1") && strcmp(arg, "4") && strcmp(arg, "8")) {
        hs_cli_error("sweep", "--lanes %s: expected auto, 1, 4 or 8", arg);
        return HS_EXIT_USAGE;
      }
      o.lanes = atoi(arg);
      break;
    case HS_CLI_POSITIONAL:
      if (study_path) {
        hs_cli_error("sweep", "more than one study file ('%s' and '%s')", study_path, arg);
        return HS_EXIT_USAGE;
      }
      study_path = arg;
      break;
    default: return HS_EXIT_USAGE;
    }
  }
  if (!study_path) {
    hs_cli_error("sweep", "no study file (see hscara sweep --help)");
    return HS_EXIT_USAGE;
  }
  if (!list_cases && (!o.db_path || !*o.db_path)) {
    hs_cli_error("sweep", "-o RESULTS.db is required");
    return HS_EXIT_USAGE;
  }
  int rank = 0, size = 1;
  const int mpi = hs_mpi_begin(NULL, NULL, &rank, &size);
  hs_study s;
  hs_error err = {0};
  int status = HS_EXIT_OK;
  if (hs_study_read_file(study_path, &s, &err) != HS_OK) {
    if (rank == 0) hs_cli_error("sweep", "%s", err.msg);
    hs_mpi_end();
    return HS_EXIT_USAGE;
  }
  if (s.kind == HS_STUDY_OPTIMIZE) {
    if (rank == 0)
      hs_cli_error("sweep", "%s: an optimisation study: run it with hscara optimize", study_path);
    status = HS_EXIT_USAGE;
  } else if (list_cases) {
    if (rank == 0) print_cases(&s);
  } else if (mpi && rank != 0) {
    char rdir[4096];
    snprintf(rdir, sizeof rdir, "%s.records", o.db_path);
    hs_study_runner runner = {&s, o.keep_records ? rdir : NULL, 1};
    if (hs_mpi_worker(hs_study_run_case, &runner, s.case_timeout, &err) != HS_OK) {
      hs_cli_error("sweep", "rank %d: %s", rank, err.msg);
      status = HS_EXIT_SIM;
    }
  } else {
    o.progress = !quiet && isatty(STDERR_FILENO);
    hs_sweep_stats st;
    hs_exec *ranks = NULL;
    if (mpi && hs_mpi_exec_create(&ranks, &err) != HS_OK) {
      hs_cli_error("sweep", "%s", err.msg);
      status = HS_EXIT_USAGE;
    }
    o.exec = ranks;
    o.on_progress = stop_requested;
    catch_stop_signals(1);
    int run_rc = status == HS_EXIT_OK ? hs_sweep_run(&s, &o, &st, &err) : HS_OK;
    catch_stop_signals(0);
    if (status != HS_EXIT_OK) {
    } else if (run_rc != HS_OK) {
      hs_cli_error("sweep", "%s", err.msg);
      status = HS_EXIT_USAGE;
    } else if (st.stopped) {
      /* said even with --quiet: the user asked for the stop and must know where it is */
      fprintf(stderr, "hscara: sweep: %s: interrupted (%s): %ld of %ld cases stored (%ld run "
              "now, %ld failed), the running ones not; run the same command again to resume "
              "(it runs only the %ld cases not stored)\n",
              s.name, g_stop_signal == SIGTERM ? "SIGTERM" : "SIGINT",
              st.stored_before + st.ran, st.total, st.ran, st.failed + st.input_errors,
              st.total - st.stored_before - st.ran);
      status = 128 + (g_stop_signal ? (int)g_stop_signal : SIGINT);
    } else {
      if (!quiet)
        printf("sweep %s: %ld of %ld cases stored (%ld run now%s%s), %ld failed, %ld input "
               "errors; %.3g s, %.3g cases/s; lanes %d (%s); results in %s\n",
               s.name, st.stored_before + st.ran, st.total, st.ran,
               st.stored_before ? ", the rest stored before" : "",
               mpi ? ", MPI" : "", st.failed, st.input_errors, st.wall,
               st.wall > 0 ? (double)st.ran / st.wall : 0.0, st.lanes > 0 ? st.lanes : 1,
               st.isa ? st.isa : "scalar", o.db_path);
      if (plot_dir) {
        int n = hs_study_plot(o.db_path, plot_dir, NULL, 0, &err);
        if (n < 0) {
          hs_cli_error("sweep", "%s", err.msg);
          status = HS_EXIT_USAGE;
        } else if (!quiet) {
          printf("%d figures in %s\n", n, plot_dir);
        }
      }
    }
    hs_exec_free(&ranks);
  }
  hs_study_free(&s);
  hs_mpi_end();
  return status;
}

const hs_cli_command hs_cmd_sweep = {
    "sweep", "run every case of a study (grid, Monte Carlo, Morris) into a database",
    "usage: hscara sweep STUDY.yaml -o RESULTS.db [-j N] [--new] [--keep-records]\n"
    "                    [--lanes auto|1|4|8] [--plot DIR] [--quiet]\n"
    "       hscara sweep STUDY.yaml --cases\n"
    "       hscara sweep --metrics\n"
    "       mpirun -n K hscara sweep STUDY.yaml -o RESULTS.db\n"
    "\n"
    "Reads the study (a base scenario, the keys it varies and the metrics it keeps; see\n"
    "docs/studies.md), checks every key and every case's value before anything runs, then\n"
    "runs the cases in worker processes and stores each finished case in RESULTS.db\n"
    "(SQLite): its key values, status (ok, failed with the message, input error), the\n"
    "kept metrics and its wall time. A case that diverges, crashes or exceeds the study's\n"
    "case_timeout_s fails alone. Run again, the same command runs only the cases not yet\n"
    "stored (after a crash or kill -9 too); a database of another study is refused.\n"
    "\n"
    "  -o, --output DB     results database (created if needed)\n"
    "  -j, --jobs N        worker processes (default: the number of cores)\n"
    "      --new           start afresh: delete the cases of the study in DB first\n"
    "      --keep-records  keep each case's record as DB.records/case-NNNNNN.csv, with\n"
    "                      a run record's provenance lines (the case's scenario: it\n"
    "                      reruns alone with hscara run)\n"
    "      --lanes N       cases a worker integrates at once in SIMD lanes: auto (default:\n"
    "                      8 with AVX-512, 4 with AVX2, else 1; HSCARA_ISA=scalar|avx2|\n"
    "                      avx512 caps it), 1 (one at a time), 4 (AVX2), 8 (AVX-512). Only\n"
    "                      the one-joint rig plant (plant.arm.joints: 1, rig-*) under RK4 or\n"
    "                      Heun runs in lanes, each case's results its scalar run's to the\n"
    "                      bit; a case that meets an end stop or fails runs alone again.\n"
    "                      The summary line names the lanes and instruction set used\n"
    "      --plot DIR      write the study's figures (PNG + CSV) into DIR afterwards\n"
    "      --max-cases N   stop after N new cases (resume later)\n"
    "      --cases         print the case set (case id and values) and exit\n"
    "      --metrics       list every metric (name, unit, description) and exit\n"
    "  -q, --quiet         no progress line, no summary\n"
    "  -h, --help          this text\n"
    "\n"
    "Under mpirun (hscara built with MPI) rank 0 owns the database and hands cases to the\n"
    "other ranks one at a time; -j is ignored. Read the results with hscara results DB,\n"
    "or with SQL: sqlite3 DB 'SELECT * FROM cases'.\n"
    "Ctrl-C (or SIGTERM) stops the sweep: the cases that have finished are stored, the\n"
    "running ones are not, and it says how many are stored; the same command resumes. A\n"
    "second Ctrl-C ends it at once (what is stored stays stored).\n"
    "exit status: 0 every case stored (failed cases are results), 2 usage or input error\n"
    "(bad study file, a database of another study, unwritable output), 130 stopped by\n"
    "Ctrl-C (143 by SIGTERM).\n",
    sweep_main};
