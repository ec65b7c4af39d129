/* hscara run: one closed-loop simulation; writes the record (CSV or MAT) and prints a
 * summary with units. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "cli.h"
#include "hscara/metrics.h"
#include "io/outfile.h"

enum { OPT_SET = 1, OPT_OUT, OPT_FORMAT, OPT_QUIET, OPT_COLUMNS, OPT_NAME, OPT_SUMMARY,
       OPT_SUMMARY_FILE };

static const hs_cli_option options[] = {{"set", 's', 1, OPT_SET},
                                        {"output", 'o', 1, OPT_OUT},
                                        {"format", 'f', 1, OPT_FORMAT},
                                        {"quiet", 'q', 0, OPT_QUIET},
                                        {"columns", 0, 0, OPT_COLUMNS},
                                        {"name", 0, 1, OPT_NAME},
                                        {"report", 0, 1, 'r'},
                                        {"summary", 0, 1, OPT_SUMMARY},
                                        {"summary-file", 0, 1, OPT_SUMMARY_FILE},
                                        {NULL, 0, 0, 0}};

static double wall_now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Progress on stderr for runs that take more than a couple of seconds of wall time:
 * a percentage rewritten in place every half second, only on a terminal. */
typedef struct progress_state {
  double start, next;  /* s, wall clock */
  int shown;
} progress_state;

static int show_progress(void *ctx, double t, double duration) {
  progress_state *ps = ctx;
  double now = wall_now();
  if (now < ps->next) return 0;
  ps->next = now + 0.5;
  if (now - ps->start < 2.0) return 0;
  fprintf(stderr, "\rhscara: run: %3.0f %% (%.3g of %.3g s simulated)", 100.0 * t / duration, t,
          duration);
  ps->shown = 1;
  return 0;
}

static void print_columns(void) {
  const hs_record_column *c = hs_record_columns();
  printf("%-12s %-8s %s\n", "column", "unit", "description");
  for (int j = 0; j < HS_REC_NCOL; ++j)
    printf("%-12s %-8s %s\n", c[j].name, c[j].unit, c[j].description);
}

static void print_time(FILE *f, const char *label, double t) {
  if (t < 0.0) fprintf(f, "%s never", label);
  else fprintf(f, "%s %.4g s", label, t);
}

/* The repeated cycle's learning and payload estimate (control.ilc.*, control.rls.*). */
static void print_learning(FILE *f, const hs_experiment *e) {
  hs_loop_learn_info li;
  if (hs_experiment_learn_info(e, &li)) return;
  if (li.ilc) {
    if (li.ilc_converged_at > 0)
      fprintf(f, "  ILC                     converged after cycle %d (%d cycles learnt; last "
              "cycle's error %.3g mrad RMS, last change %.3g mrad RMS)\n", li.ilc_converged_at,
              li.ilc_cycles, 1e3 * li.ilc_last_error, 1e3 * li.ilc_last_change);
    else
      fprintf(f, "  ILC                     not converged in %d cycles learnt (last cycle's "
              "error %.3g mrad RMS, last change %.3g mrad RMS)\n", li.ilc_cycles,
              1e3 * li.ilc_last_error, 1e3 * li.ilc_last_change);
  }
  if (li.rls)
    fprintf(f, "  payload estimate        %.4g kg (RLS, %ld updates; plant's payload at the "
            "end %.4g kg)\n", li.payload_estimate, li.rls_updates, li.plant_payload);
  else if (li.payload_schedule)
    fprintf(f, "  payload                 %.4g kg at the end (traj.cycle.payload_file)\n",
            li.plant_payload);
}

static void print_summary(FILE *f, const char *name, const hs_experiment_params *p,
                          const hs_summary *s, double wall, const char *out_path,
                          const hs_record *r) {
  const double deg = 180.0 / HS_PI;
  fprintf(f,
          "scenario %s: %.4g s simulated in %.3g s wall time (real-time factor %.3g), "
          "%ld %s steps\n",
          name, s->sim_time, wall, wall > 0.0 ? s->sim_time / wall : 0.0, s->steps,
          s->method == HS_METHOD_CVODE_BDF     ? "CVODE BDF"
          : s->method == HS_METHOD_CVODE_ADAMS ? "CVODE Adams"
          : s->method == HS_METHOD_DOPRI5      ? "DOPRI5"
          : s->method == HS_METHOD_ROSW        ? "Rosenbrock-W ROS34PW2"
          : s->method == HS_METHOD_HEUN        ? (p->solver.method == HS_METHOD_AUTO ? "Heun (auto)" : "Heun")
          : s->method == HS_METHOD_AB3         ? (p->solver.method == HS_METHOD_AUTO ? "AB3 (auto)" : "AB3")
                                               : "RK4");
  fprintf(f, "  column twist, max       %.4g deg (%.4g rad) at %.4g s\n", s->max_twist * deg,
          s->max_twist, s->max_twist_time);
  fprintf(f, "  EE deviation from path  max x %.4g mm, y %.4g mm, norm %.4g mm\n",
          1e3 * s->max_dev_x, 1e3 * s->max_dev_y, 1e3 * s->max_dev);
  fprintf(f, "  EE deflection by twist  max x %.4g mm, y %.4g mm (actual minus encoder-implied)\n",
          1e3 * s->max_dx_twist, 1e3 * s->max_dy_twist);
  for (int i = 0; i < 2; ++i)
    if (isnan(s->peak_torque[i])) /* a joint without an actuator */
      fprintf(f, "  torque joint %d          none: held rigid at %.4g deg (plant.arm.joints: 1)\n",
              i + 1, p->plant.arm.fixed_theta2 * deg);
    else
      fprintf(f,
              "  torque joint %d          peak |T| %.4g N m at %.4g s; max %+.4g N m at %.4g s, "
              "min %+.4g N m at %.4g s\n",
              i + 1, s->peak_torque[i], s->peak_torque_time[i], s->torque_max[i],
              s->torque_max_time[i], s->torque_min[i], s->torque_min_time[i]);
  fprintf(f,
          "  joint speed, peak       joint 1 %.4g deg/s (%.4g rad/s), joint 2 %.4g deg/s "
          "(%.4g rad/s)\n",
          s->peak_joint_speed[0] * deg, s->peak_joint_speed[0], s->peak_joint_speed[1] * deg,
          s->peak_joint_speed[1]);
  fprintf(f, "  EE speed                peak %.4g m/s, average %.4g m/s (%.4g m path)\n",
          s->peak_ee_speed, s->avg_ee_speed, s->path_length);
  char label[64];
  if (s->cartesian)
    snprintf(label, sizeof label, "tolerance %.4g mm", 1e3 * p->settle_tol_pos);
  else
    snprintf(label, sizeof label, "tolerance %.4g deg", p->settle_tol_angle * deg);
  fprintf(f, "  %-23s", label);
  print_time(f, " reached", s->t_reach);
  print_time(f, ", stays within from", s->t_settle);
  fprintf(f, " (after motion start at %.4g s)\n", s->motion_start);
  if (s->cartesian)
    fprintf(f, "  final error             %.4g mm\n", 1e3 * s->final_error_pos);
  else
    fprintf(f, "  final error             joint 1 %.4g deg, joint 2 %.4g deg (EE %.4g mm)\n",
            s->final_error_angle[0] * deg, s->final_error_angle[1] * deg, 1e3 * s->final_error_pos);
  fprintf(f,
          "  hydraulics              lowest chamber %.4g MPa absolute at %.4g s; peak spool "
          "%.3g; peak supply flow %.4g L/min; energy drawn %.4g J\n",
          1e-6 * s->min_chamber_pressure, s->min_chamber_pressure_time, s->peak_spool,
          6e4 * s->peak_supply_flow, s->hydraulic_energy);
  if (!isnan(s->cycles_late))
    fprintf(f, "  deboning cycle          cut error RMS %.4g mm, max %.4g mm; %.0f of %d cycles "
            "late (not within %.3g mm of home at the end of their period)\n",
            1e3 * s->cut_rms_error, 1e3 * s->cut_max_error, s->cycles_late, p->traj.cycle.count,
            1e3 * HS_CYCLE_HOME_TOL);
  if (!isnan(s->standstill_supply_flow))
    fprintf(f, "  at standstill           valve command RMS about its mean %.3g V, %.3g V; mean "
            "supply flow %.4g L/min (the reference at rest %.3g s or more)\n",
            s->standstill_cmd_rms[0], s->standstill_cmd_rms[1], 6e4 * s->standstill_supply_flow,
            HS_STANDSTILL_REST_S);
  if (s->rhs_evals > 0) { /* what each adaptive method counts */
    const hs_sim_method me = s->method;
    fputs("  integrator              ", f);
    if (me == HS_METHOD_DOPRI5 || me == HS_METHOD_ROSW)
      fprintf(f, "%ld rejected steps, ", s->steps_rejected);
    if (me == HS_METHOD_ROSW || me == HS_METHOD_CVODE_BDF)
      fprintf(f, "%ld Jacobians, ", s->jacobians);
    fprintf(f, "%ld derivative evaluations\n", s->rhs_evals);
  }
  if (s->substeps_max > 1)
    fprintf(f,
            "  %s substeps%s up to %d per %g s step, in %ld of %ld steps "
            "(solver.substeps: auto)\n",
            s->method == HS_METHOD_HEUN ? "Heun" : s->method == HS_METHOD_AB3 ? "AB3" : "RK4",
            s->method == HS_METHOD_HEUN ? "          " : "           ", s->substeps_max,
            p->solver.dt, s->steps_subdivided, s->steps);
  if (s->ik_failures || s->twist_rejects)
    fprintf(f,
            "  controller              %ld unreachable set points, %ld rejected camera "
            "samples\n",
            s->ik_failures, s->twist_rejects);
  fprintf(f, "  output                  %s (%d columns x %ld rows)\n", out_path, r->ncol, r->nrow);
}

/* Where the record goes: "-" (stdout), a file ending in .csv or .mat, or a directory
 * (DIR/NAME.EXT). Sets *mat from the extension when a file is named. */
static int output_path(const char *out, const char *name, const char *format, int *mat, char *path,
                       size_t n) {
  size_t len = strlen(out);
  int ext_csv = len > 4 && strcmp(out + len - 4, ".csv") == 0;
  int ext_mat = len > 4 && strcmp(out + len - 4, ".mat") == 0;
  if (strcmp(out, "-") == 0 || ext_csv || ext_mat) {
    if (ext_csv || ext_mat) {
      if (format && (ext_mat != *mat)) {
        hs_cli_error("run", "-o %s: the name says %s, --format says %s", out,
                     ext_mat ? "mat" : "csv", format);
        return HS_EXIT_USAGE;
      }
      *mat = ext_mat;
    }
    if (snprintf(path, n, "%s", out) >= (int)n) {
      hs_cli_error("run", "-o %s: path too long", out);
      return HS_EXIT_USAGE;
    }
    return HS_EXIT_OK;
  }
  if (snprintf(path, n, "%s/%s.%s", out, name, *mat ? "mat" : "csv") >= (int)n) {
    hs_cli_error("run", "%s: output path too long", out);
    return HS_EXIT_USAGE;
  }
  return HS_EXIT_OK;
}

/* Called after every record row: the progress display, and the rows of a record that is
 * streamed to stdout as the run goes. */
typedef struct row_ctx {
  progress_state prog;
  int show_progress;
  hs_experiment *e;
  hs_csv_writer *stream; /* NULL unless streaming */
  long written;          /* rows streamed so far */
  double next_flush;     /* s, wall clock */
  int cycle;             /* the cycle of the last row seen (payload estimate), -1 none */
  double payload_at_cycle; /* kg, the payload estimate at that cycle's first row */
} row_ctx;

/* The payload estimate at the first row of each cycle (the summary's final relative
 * change of the estimate is over the last cycle). */
static void track_payload(row_ctx *c, double t) {
  const hs_traj *tr = hs_experiment_traj(c->e);
  if (tr->p.kind != HS_TRAJ_CYCLE || !(tr->cycle_period > 0.0) || t < tr->p.start_time) return;
  int k = (int)floor((t - tr->p.start_time) / tr->cycle_period);
  if (k >= tr->p.cycle.count) k = tr->p.cycle.count - 1;
  if (k <= c->cycle) return;
  hs_loop_learn_info li;
  if (hs_experiment_learn_info(c->e, &li) || !li.rls) return;
  c->cycle = k;
  c->payload_at_cycle = li.payload_estimate;
}

static int on_row(void *ctx, double t, double duration) {
  row_ctx *c = ctx;
  if (c->stream) {
    const hs_record *r = hs_experiment_record(c->e);
    for (; c->written < r->nrow; ++c->written)
      if (hs_csv_write_row(c->stream, r->data + c->written * r->ncol)) return HS_EIO;
    double now = wall_now();
    if (now >= c->next_flush) { /* a reader following the stream sees it move */
      c->next_flush = now + 0.25;
      if (hs_csv_flush(c->stream)) return HS_EIO;
    }
  }
  track_payload(c, t);
  if (c->show_progress) show_progress(&c->prog, t, duration);
  return 0;
}

static int run_main(int argc, char **argv) {
  hs_cli_parser ps = {argc, argv, 1, 0, "run"};
  hs_cli_scenario sc = {NULL, (const char **)argv, 0};
  const char *out = "out", *format = NULL, *base_name = NULL, *arg;
  int quiet = 0, id;
  const char *report_dir = NULL; /* --report DIR */
  const char *summary_fmt = NULL, *summary_path = "-";
  while ((id = hs_cli_next(&ps, options, &arg)) != HS_CLI_END) {
    int taken = hs_cli_scenario_arg(&sc, "run", id, OPT_SET, arg);
    if (taken < 0) return HS_EXIT_USAGE;
    if (taken) continue;
    switch (id) {
    case 'h': fputs(hs_cmd_run.usage, stdout); return HS_EXIT_OK;
    case OPT_OUT: out = arg; break;
    case OPT_FORMAT: format = arg; break;
    case OPT_QUIET: quiet = 1; break;
    case OPT_NAME: base_name = arg; break;
    case OPT_COLUMNS: print_columns(); return HS_EXIT_OK;
    case 'r': report_dir = arg; break;
    case OPT_SUMMARY: summary_fmt = arg; break;
    case OPT_SUMMARY_FILE: summary_path = arg; break;
    default: return HS_EXIT_USAGE;
    }
  }
  int mat = format && strcmp(format, "mat") == 0;
  if (format && !mat && strcmp(format, "csv") != 0) {
    hs_cli_error("run", "--format %s: expected csv or mat", format);
    return HS_EXIT_USAGE;
  }
  if (!*out) {
    hs_cli_error("run", "--output: empty name");
    return HS_EXIT_USAGE;
  }
  if (hs_cli_check_summary_name("run", summary_fmt, summary_path, base_name))
    return HS_EXIT_USAGE;

  hs_experiment_params p;
  char name[256];
  int rc = hs_cli_load("run", &sc, &p, name, sizeof name);
  if (rc) return rc;
  if (!base_name) base_name = name;
  char out_path[4096];
  if ((rc = output_path(out, base_name, format, &mat, out_path, sizeof out_path))) return rc;
  const int to_stdout = strcmp(out_path, "-") == 0;
  if (to_stdout && mat) {
    hs_cli_error("run", "-o -: a MAT file cannot be streamed; write CSV to stdout or name a file");
    return HS_EXIT_USAGE;
  }
  const int summary_stdout = summary_fmt && strcmp(summary_path, "-") == 0;
  if (to_stdout && summary_stdout) {
    hs_cli_error("run", "--summary: stdout carries the record (-o -); give --summary-file PATH");
    return HS_EXIT_USAGE;
  }
  /* the printed summary goes where neither the record nor the machine summary does */
  FILE *report = to_stdout || summary_stdout ? stderr : stdout;

  hs_error err = {0};
  hs_experiment *e = NULL;
  if (hs_experiment_create(&p, &e, &err)) {
    hs_param_qualify_message(err.msg, sizeof err.msg);
    hs_cli_error("run", "%s: %s", name, err.msg);
    return HS_EXIT_USAGE;
  }

  /* Before simulating: the directory exists and takes a file (a long run is not lost to
   * a typo in -o). The CSV's temporary is created now and filled after the run (or as
   * it goes, on stdout); the MAT writer creates its own, so its directory is checked. */
  char *scenario = hs_cli_scenario_text(&p);
  const hs_provenance prov = {NULL, name, scenario, NULL};
  hs_csv_writer *csv = NULL;
  struct stat old;
  const int had_old = !to_stdout && stat(out_path, &old) == 0;
  /* a FIFO or a device is written in place, row by row as the run goes, like stdout */
  const int streamed = to_stdout || (had_old && !S_ISREG(old.st_mode) && !S_ISDIR(old.st_mode));
  struct stat so; /* -o /dev/stdout: the record has standard output, the summary goes aside */
  if (streamed && !to_stdout && fstat(STDOUT_FILENO, &so) == 0 && so.st_dev == old.st_dev &&
      so.st_ino == old.st_ino)
    report = stderr;
  char dir[4096];
  hs_cli_dir_of(out_path, dir, sizeof dir);
  hs_outdir od = {"", 0, 0}; /* what is made here goes again if the run fails */
  if (!to_stdout && hs_outdir_make(&od, dir) != 0) {
    hs_cli_error("run", "%s: cannot create the output directory: %s", dir, strerror(errno));
    rc = HS_EXIT_USAGE;
  } else if (!scenario) {
    hs_cli_error("run", "%s: out of memory", name);
    rc = HS_EXIT_USAGE;
  } else if (mat && !streamed && access(dir, W_OK | X_OK) != 0) {
    hs_cli_error("run", "%s: cannot write there: %s", dir, strerror(errno));
    rc = HS_EXIT_USAGE;
  } else if (!mat && hs_csv_open(&csv, out_path, hs_record_columns(), HS_REC_NCOL, &prov, &err)) {
    hs_cli_error("run", "%s", err.msg);
    rc = HS_EXIT_USAGE;
  }
  if (rc) {
    hs_outdir_undo(&od);
    free(scenario);
    hs_experiment_free(&e);
    return rc;
  }

  const double t0 = wall_now();
  row_ctx rows = {{t0, t0, 0}, !quiet && isatty(STDERR_FILENO), e, streamed ? csv : NULL, 0,
                  t0 + 0.25, -1, NAN};
  hs_experiment_set_progress(e, on_row, &rows);
  int run_rc = hs_experiment_run(e, &err);
  const double wall = wall_now() - t0;
  if (rows.prog.shown) fputs("\r\033[K", stderr);
  const hs_record *r = hs_experiment_record(e);
  if (run_rc == HS_OK) {
    if (mat) {
      hs_table t;
      hs_record_table(r, &t);
      rc = hs_write_record_mat(out_path, &t, &prov, &err);
    } else {
      for (long i = rows.written; i < r->nrow; ++i)
        if (hs_csv_write_row(csv, r->data + i * r->ncol)) break;
      rc = hs_csv_close(csv, &err);
    }
    csv = NULL;
    if (rc) {
      hs_cli_error("run", "%s", err.msg);
      rc = HS_EXIT_USAGE;
    }
  } else if (csv && run_rc == HS_EIO) { /* the stream broke: its error is the news */
    rc = hs_csv_close(csv, &err);
    csv = NULL;
    hs_cli_error("run", "%s", rc ? err.msg : "stdout: write failed");
    rc = HS_EXIT_USAGE;
  } else {
    hs_error werr = {0};
    if (streamed && csv) hs_csv_close(csv, &werr); /* what was streamed goes out: partial */
    else hs_csv_abort(csv);
    csv = NULL;
    hs_param_qualify_message(err.msg, sizeof err.msg);
    hs_cli_error("run", "%s: %s", name, err.msg);
    if (streamed && !mat)
      hs_cli_error("run", "%s: the record streamed so far is incomplete",
                   to_stdout ? "stdout" : out_path);
    else if (had_old)
      hs_cli_error("run", "%s: left as it was, from an earlier run (not this one's record)",
                   out_path);
    /* an input error found only when the run starts is still an input error */
    rc = run_rc == HS_EINVAL || run_rc == HS_EUNREACHABLE ? HS_EXIT_USAGE : HS_EXIT_SIM;
  }
  hs_summary s;
  hs_experiment_summary(e, &s);
  s.wall_time = wall;
  if (rc == HS_EXIT_OK && !quiet) {
    print_summary(report, name, &p, &s, wall, to_stdout ? "stdout" : out_path, r);
    print_learning(report, e);
  }
  if (rc == HS_EXIT_OK && summary_fmt) {
    /* a cycle's figures: each cycle's cut RMS from the record, the learning's state */
    const hs_traj *tr = hs_experiment_traj(e);
    hs_loop_learn_info li;
    const int learn = hs_experiment_learn_info(e, &li) == 0;
    hs_summary_cycle cyc = {0, NULL, HS_SUMMARY_CUT_RMS_GOAL, 0, learn ? &li : NULL,
                            rows.payload_at_cycle};
    double *cut = NULL;
    if (tr->p.kind == HS_TRAJ_CYCLE && tr->p.cycle.count > 0 &&
        (cut = malloc(sizeof(double) * (size_t)tr->p.cycle.count))) {
      for (int k = 0; k < tr->p.cycle.count; ++k) {
        double mx;
        hs_record_cut_errors(r, tr, k, 1, &mx, &cut[k]);
      }
      cyc.ncycles = tr->p.cycle.count;
      cyc.cut_rms = cut;
      cyc.within_goal_from = hs_summary_cycle_within(cut, cyc.ncycles, cyc.cut_rms_goal);
    }
    if (hs_write_summary_cycle(summary_path, summary_fmt, &s, &cyc, &prov, &err)) {
      hs_cli_error("run", "%s", err.msg);
      rc = HS_EXIT_USAGE;
    }
    free(cut);
  }
  if (rc == HS_EXIT_OK && report_dir) rc = hs_cli_report_run(report_dir, name, &p, e, wall, 0, quiet);
  if (rc != HS_EXIT_OK) hs_outdir_undo(&od);
  free(scenario);
  hs_experiment_free(&e);
  return rc;
}

const hs_cli_command hs_cmd_run = {
    "run", "run one simulation, write its record and print a summary",
    "usage: hscara run [SCENARIO|NAME|-] [--set KEY=VALUE ...] [-o DIR|FILE|-] [--name NAME]\n"
    "                  [--format csv|mat] [--summary json|csv [--summary-file PATH]]\n"
    "                  [--report DIR] [--quiet]\n"
    "       hscara run --columns\n"
    "\n"
    "Runs the scenario (default: the paper-000 line with set-point compensation, named\n"
    "`default`) and writes its record, one row per output interval, to DIR/NAME.csv (or\n"
    ".mat); NAME is the built-in name, the file's base name, or `stdin`. Prints a summary\n"
    "(twist, path deviation, torques, speeds, settling, real-time factor) with units.\n"
    "\n"
    "  SCENARIO           a YAML file, a built-in name (hscara list), `default`, or - to\n"
    "                     read the scenario from standard input (hscara params | hscara run -).\n"
    "                     A file if it contains '/', ends in .yaml/.yml or names an\n"
    "                     existing file; a directory never is (./NAME for a file NAME)\n"
    "  -s, --set K=V      override one key (see hscara params); repeatable\n"
    "  -o, --output OUT   where the record goes: a directory (created if needed; default\n"
    "                     out), a file name ending in .csv or .mat, or - for standard\n"
    "                     output (CSV, streamed while the run goes; the summary then goes\n"
    "                     to stderr). A FIFO or a device named as FILE is streamed to\n"
    "                     in the same way. A run that fails leaves a partial stream there\n"
    "                     and exits non-zero.\n"
    "      --name NAME    base name of the record in DIR (default: the scenario's name), so\n"
    "                     that runs in a loop do not overwrite each other\n"
    "  -f, --format FMT   csv (default): provenance lines starting with '#' (version,\n"
    "                     commit, command, date, scenario name, units, the complete\n"
    "                     scenario), a header of column names, one row per sample, every\n"
    "                     number exact (shortest form that reads back to the same double);\n"
    "                     mat: MATLAB v5, one column vector per column, the structs\n"
    "                     `units` and `descriptions`, and char rows hscara_version,\n"
    "                     hscara_commit, command, date_utc, scenario_name, scenario\n"
    "  -q, --quiet        print nothing but errors (no progress, no summary)\n"
    "      --columns      list the record's columns (name, SI unit, description) and exit\n"
    "      --report DIR   also write the HTML report DIR/index.html (see hscara report)\n"
    "      --summary FMT  also write the summary in machine form, FMT json or csv: every\n"
    "                     metric (name, value, SI unit) with the provenance; to stdout\n"
    "                     (the printed summary then goes to stderr) or to\n"
    "      --summary-file PATH  a file instead (written atomically; - is stdout)\n"
    "  -h, --help         this text\n"
    "\n"
    "The output directory is checked before the run. The record is written to a temporary\n"
    "file (.NAME.csv.tmp-PID-N) and renamed when complete: a failed run or write leaves no\n"
    "new file (an older NAME.csv from an earlier run stays, and the message says so) and\n"
    "no output directory it made, and\n"
    "SIGINT, SIGTERM and SIGHUP remove the temporary (SIGKILL cannot: then it remains).\n"
    "exit status: 0 ok, 1 simulation failed (message names time, state and last good\n"
    "value), 2 usage, input or output error (the message names the file).\n",
    run_main};
