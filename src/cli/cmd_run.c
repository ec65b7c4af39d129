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

enum { OPT_SET = 1, OPT_OUT, OPT_FORMAT, OPT_QUIET, OPT_COLUMNS };

static const hs_cli_option options[] = {{"set", 's', 1, OPT_SET},
                                        {"output", 'o', 1, OPT_OUT},
                                        {"format", 'f', 1, OPT_FORMAT},
                                        {"quiet", 'q', 0, OPT_QUIET},
                                        {"columns", 0, 0, OPT_COLUMNS},
                                        {"report", 0, 1, 'r'},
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

/* mkdir -p */
static int make_dirs(const char *dir) {
  char path[4096];
  if (snprintf(path, sizeof path, "%s", dir) >= (int)sizeof path) {
    errno = ENAMETOOLONG;
    return -1;
  }
  for (char *s = path + 1;; ++s) {
    if (*s == '/' || *s == '\0') {
      char c = *s;
      *s = '\0';
      if (mkdir(path, 0777) != 0 && errno != EEXIST) return -1;
      *s = c;
      if (!c) break;
    }
  }
  struct stat st;
  if (stat(path, &st) != 0) return -1;
  if (!S_ISDIR(st.st_mode)) {
    errno = ENOTDIR;
    return -1;
  }
  return 0;
}

static void print_columns(void) {
  const hs_record_column *c = hs_record_columns();
  printf("%-12s %-8s %s\n", "column", "unit", "description");
  for (int j = 0; j < HS_REC_NCOL; ++j)
    printf("%-12s %-8s %s\n", c[j].name, c[j].unit, c[j].description);
}

static void print_time(const char *label, double t) {
  if (t < 0.0) printf("%s never", label);
  else printf("%s %.4g s", label, t);
}

static void print_summary(const char *name, const hs_experiment_params *p, const hs_summary *s,
                          double wall, const char *out_path, const hs_record *r) {
  const double deg = 180.0 / HS_PI;
  printf("scenario %s: %.4g s simulated in %.3g s wall time (real-time factor %.3g), "
         "%ld %s steps\n",
         name, s->sim_time, wall, wall > 0.0 ? s->sim_time / wall : 0.0, s->steps,
         p->solver.method == HS_METHOD_CVODE_BDF     ? "CVODE BDF"
         : p->solver.method == HS_METHOD_CVODE_ADAMS ? "CVODE Adams"
                                                     : "RK4");
  printf("  column twist, max       %.4g deg (%.4g rad) at %.4g s\n", s->max_twist * deg,
         s->max_twist, s->max_twist_time);
  printf("  EE deviation from path  max x %.4g mm, y %.4g mm, norm %.4g mm\n",
         1e3 * s->max_dev_x, 1e3 * s->max_dev_y, 1e3 * s->max_dev);
  printf("  EE deflection by twist  max x %.4g mm, y %.4g mm (actual minus encoder-implied)\n",
         1e3 * s->max_dx_twist, 1e3 * s->max_dy_twist);
  for (int i = 0; i < 2; ++i)
    printf("  torque joint %d          peak |T| %.4g N m at %.4g s; max %+.4g N m at %.4g s, "
           "min %+.4g N m at %.4g s\n",
           i + 1, s->peak_torque[i], s->peak_torque_time[i], s->torque_max[i],
           s->torque_max_time[i], s->torque_min[i], s->torque_min_time[i]);
  printf("  joint speed, peak       joint 1 %.4g deg/s (%.4g rad/s), joint 2 %.4g deg/s "
         "(%.4g rad/s)\n",
         s->peak_joint_speed[0] * deg, s->peak_joint_speed[0], s->peak_joint_speed[1] * deg,
         s->peak_joint_speed[1]);
  printf("  EE speed                peak %.4g m/s, average %.4g m/s (%.4g m path)\n",
         s->peak_ee_speed, s->avg_ee_speed, s->path_length);
  char label[64];
  if (s->cartesian) snprintf(label, sizeof label, "tolerance %.4g mm", 1e3 * p->settle_tol_pos);
  else snprintf(label, sizeof label, "tolerance %.4g deg", p->settle_tol_angle * deg);
  printf("  %-23s", label);
  print_time(" reached", s->t_reach);
  print_time(", stays within from", s->t_settle);
  printf(" (after motion start at %.4g s)\n", s->motion_start);
  if (s->cartesian)
    printf("  final error             %.4g mm\n", 1e3 * s->final_error_pos);
  else
    printf("  final error             joint 1 %.4g deg, joint 2 %.4g deg (EE %.4g mm)\n",
           s->final_error_angle[0] * deg, s->final_error_angle[1] * deg,
           1e3 * s->final_error_pos);
  printf("  hydraulics              lowest chamber %.4g MPa absolute at %.4g s; peak spool "
         "%.3g; peak supply flow %.4g L/min; energy drawn %.4g J\n",
         1e-6 * s->min_chamber_pressure, s->min_chamber_pressure_time, s->peak_spool,
         6e4 * s->peak_supply_flow, s->hydraulic_energy);
  if (s->ik_failures || s->twist_rejects)
    printf("  controller              %ld unreachable set points, %ld rejected camera "
           "samples\n",
           s->ik_failures, s->twist_rejects);
  printf("  output                  %s (%d columns x %ld rows)\n", out_path, r->ncol, r->nrow);
}

/* The scenario as YAML text (for the MAT file's `scenario` variable); NULL on failure. */
static char *scenario_text(const hs_experiment_params *p, const char *name) {
  char *buf = NULL;
  size_t len = 0;
  FILE *f = open_memstream(&buf, &len);
  if (!f) return NULL;
  char title[320];
  snprintf(title, sizeof title, "scenario %s", name);
  int rc = hs_scenario_write(f, p, title);
  if (fclose(f) != 0 || rc) {
    free(buf);
    return NULL;
  }
  return buf;
}

static int run_main(int argc, char **argv) {
  hs_cli_parser ps = {argc, argv, 1, 0, "run"};
  hs_cli_scenario sc = {NULL, (const char **)argv, 0};
  const char *out_dir = "out", *format = "csv", *arg;
  int quiet = 0, id;
  const char *report_dir = NULL; /* --report DIR */
  while ((id = hs_cli_next(&ps, options, &arg)) != HS_CLI_END) {
    int taken = hs_cli_scenario_arg(&sc, "run", id, OPT_SET, arg);
    if (taken < 0) return HS_EXIT_USAGE;
    if (taken) continue;
    switch (id) {
    case 'h': fputs(hs_cmd_run.usage, stdout); return HS_EXIT_OK;
    case OPT_OUT: out_dir = arg; break;
    case OPT_FORMAT: format = arg; break;
    case OPT_QUIET: quiet = 1; break;
    case OPT_COLUMNS: print_columns(); return HS_EXIT_OK;
    case 'r': report_dir = arg; break;
    default: return HS_EXIT_USAGE;
    }
  }
  const int mat = strcmp(format, "mat") == 0;
  if (!mat && strcmp(format, "csv") != 0) {
    hs_cli_error("run", "--format %s: expected csv or mat", format);
    return HS_EXIT_USAGE;
  }
  if (!*out_dir) {
    hs_cli_error("run", "--output: empty directory name");
    return HS_EXIT_USAGE;
  }

  hs_experiment_params p;
  char name[256];
  int rc = hs_cli_load("run", &sc, &p, name, sizeof name);
  if (rc) return rc;

  hs_error err = {0};
  hs_experiment *e = NULL;
  if (hs_experiment_create(&p, &e, &err)) {
    hs_param_qualify_message(err.msg, sizeof err.msg);
    hs_cli_error("run", "%s: %s", name, err.msg);
    return HS_EXIT_USAGE;
  }
  char out_path[4096];
  if (snprintf(out_path, sizeof out_path, "%s/%s.%s", out_dir, name, mat ? "mat" : "csv") >=
      (int)sizeof out_path) {
    hs_cli_error("run", "%s: output path too long", out_dir);
    hs_experiment_free(&e);
    return HS_EXIT_USAGE;
  }
  if (make_dirs(out_dir) != 0) {
    hs_cli_error("run", "%s: cannot create the output directory: %s", out_dir, strerror(errno));
    hs_experiment_free(&e);
    return HS_EXIT_USAGE;
  }

  const double t0 = wall_now();
  progress_state prog = {t0, t0, 0};
  if (!quiet && isatty(STDERR_FILENO)) hs_experiment_set_progress(e, show_progress, &prog);
  rc = hs_experiment_run(e, &err);
  const double wall = wall_now() - t0;
  if (prog.shown) fputs("\r\033[K", stderr);
  if (rc) {
    hs_param_qualify_message(err.msg, sizeof err.msg);
    hs_cli_error("run", "%s: %s", name, err.msg);
    hs_experiment_free(&e);
    /* an input error found only when the run starts is still an input error */
    return rc == HS_EINVAL || rc == HS_EUNREACHABLE ? HS_EXIT_USAGE : HS_EXIT_SIM;
  }

  const hs_record *r = hs_experiment_record(e);
  hs_table t;
  hs_record_table(r, &t);
  if (mat) {
    char *text = scenario_text(&p, name);
    rc = hs_write_mat(out_path, &t, text, &err);
    free(text);
  } else {
    rc = hs_write_csv(out_path, &t, &err);
  }
  if (rc) {
    hs_cli_error("run", "%s", err.msg);
    hs_experiment_free(&e);
    return HS_EXIT_USAGE;
  }
  if (!quiet) {
    hs_summary s;
    hs_experiment_summary(e, &s);
    s.wall_time = wall;
    print_summary(name, &p, &s, wall, out_path, r);
  }
  if (report_dir && (rc = hs_cli_report_run(report_dir, name, &p, e, wall, 0))) {
    hs_experiment_free(&e);
    return rc;
  }
  hs_experiment_free(&e);
  return HS_EXIT_OK;
}

const hs_cli_command hs_cmd_run = {
    "run", "run one simulation, write its record and print a summary",
    "usage: hscara run [SCENARIO|NAME] [--set KEY=VALUE ...] [-o DIR] [--format csv|mat]\n"
    "                  [--quiet]\n"
    "       hscara run --columns\n"
    "\n"
    "Runs the scenario (default: the paper-000 line with set-point compensation) and writes\n"
    "its record to DIR/NAME.csv or DIR/NAME.mat, NAME being the built-in name or the\n"
    "file's base name. Prints a summary (twist, path deviation, torques, speeds, settling,\n"
    "real-time factor) with units.\n"
    "\n"
    "  SCENARIO           a YAML file, or a built-in name (hscara list)\n"
    "  -s, --set K=V      override one key (see hscara params); repeatable\n"
    "  -o, --output DIR   output directory, created if needed (default: out)\n"
    "  -f, --format FMT   csv (default): a header of column names, one row per sample;\n"
    "                     mat: MATLAB v5, one column vector per column plus the structs\n"
    "                     `units` and `descriptions` and the char `scenario`\n"
    "  -q, --quiet        no summary\n"
    "      --columns      list the record's columns (name, SI unit, description) and exit\n"
    "      --report DIR   also write the HTML report DIR/index.html (see hscara report)\n"
    "  -h, --help         this text\n"
    "\n"
    "Output is written to a temporary file and renamed: a failed run leaves no file.\n"
    "exit status: 0 ok, 1 simulation failed (message names time, state and last good\n"
    "value), 2 usage or input error.\n",
    run_main};
