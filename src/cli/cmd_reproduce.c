/* hscara reproduce: the papers' published numbers against the model (R1-R10), the
 * actuator sizing study and the papers' figures (include/hscara/reproduce.h,
 * docs/reproduce.md). */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "cli.h"
#include "io/outfile.h"
#include "hscara/reproduce.h"

enum { OPT_OUT = 1, OPT_NO_FIGURES, OPT_QUIET, OPT_SWEEP, OPT_JOBS };

static const hs_cli_option options[] = {{"output", 'o', 1, OPT_OUT},
                                        {"no-figures", 0, 0, OPT_NO_FIGURES},
                                        {"quiet", 'q', 0, OPT_QUIET},
                                        {"sweep-points", 0, 1, OPT_SWEEP},
                                        {"jobs", 'j', 1, OPT_JOBS},
                                        {NULL, 0, 0, 0}};

static void to_stderr(void *ctx, const char *msg) {
  (void)ctx;
  fprintf(stderr, "reproduce: %s\n", msg);
}

static int reproduce_main(int argc, char **argv) {
  hs_cli_parser ps = {argc, argv, 1, 0, "reproduce"};
  hs_repro_options o;
  hs_repro_options_default(&o);
  const char *out_dir = "reproduce", *arg;
  int quiet = 0, id;
  while ((id = hs_cli_next(&ps, options, &arg)) != HS_CLI_END) {
    switch (id) {
    case 'h': fputs(hs_cmd_reproduce.usage, stdout); return HS_EXIT_OK;
    case OPT_OUT: out_dir = arg; break;
    case OPT_NO_FIGURES: o.figures = 0; break;
    case OPT_QUIET: quiet = 1; break;
    case OPT_SWEEP: {
      char *end;
      long n = strtol(arg, &end, 10);
      if (*end || end == arg || n < 2 || n > HS_SIZING_MAX_DM) {
        hs_cli_error("reproduce", "--sweep-points %s: expected an integer in [2, %d]", arg,
                     HS_SIZING_MAX_DM);
        return HS_EXIT_USAGE;
      }
      o.sweep_points = (int)n;
      break;
    }
    case OPT_JOBS: {
      long n;
      if (hs_cli_parse_count("reproduce", "--jobs", arg, 1, 256, &n)) return HS_EXIT_USAGE;
      o.jobs = (int)n;
      break;
    }
    case HS_CLI_POSITIONAL:
      hs_cli_error("reproduce", "unexpected argument '%s' (see hscara reproduce --help)", arg);
      return HS_EXIT_USAGE;
    default: return HS_EXIT_USAGE;
    }
  }
  if (!*out_dir) {
    hs_cli_error("reproduce", "--output: empty directory name");
    return HS_EXIT_USAGE;
  }
  hs_outdir od; /* taken away again if the run fails before writing into it */
  if (hs_outdir_make(&od, out_dir) != 0) {
    hs_cli_error("reproduce", "%s: cannot create the output directory: %s", out_dir,
                 strerror(errno));
    return HS_EXIT_USAGE;
  }
  o.out_dir = out_dir;
  if (!quiet) o.progress = to_stderr;
  hs_repro_result r;
  hs_error err = {0};
  int rc = hs_reproduce(&o, &r, &err);
  if (rc == HS_EINVAL || (rc == HS_EIO && r.nrows == 0)) {
    hs_cli_error("reproduce", "%s", err.msg);
    hs_repro_result_free(&r);
    hs_outdir_undo(&od);
    return HS_EXIT_USAGE;
  }
  if (!quiet) {
    hs_repro_print_sizing(stdout, &r);
    hs_repro_print(stdout, &r);
  }
  int status = HS_EXIT_OK;
  if (rc == HS_EIO) {
    hs_cli_error("reproduce", "%s", err.msg);
    status = HS_EXIT_USAGE;
  } else if (rc != HS_OK) {
    hs_cli_error("reproduce", "%d simulation(s) failed; first: %s", r.failures, err.msg);
    status = HS_EXIT_SIM;
  }
  hs_repro_result_free(&r);
  if (status != HS_EXIT_OK) hs_outdir_undo(&od); /* only while it is empty */
  return status;
}

const hs_cli_command hs_cmd_reproduce = {
    "reproduce", "reproduce the papers' results (table R1-R10, sizing study, figures)",
    "usage: hscara reproduce [-o DIR] [--no-figures] [--sweep-points N] [-j N] [--quiet]\n"
    "\n"
    "Runs the built-in presets behind the published results of papers 000 and 001\n"
    "(rows R1-R10 of docs/reproduce.md) and the actuator sizing study (an envelope of step moves and a\n"
    "sweep of the actuator displacement D_M at 14.9 and 20.7 MPa). Prints the sizing\n"
    "tables and one row per published number: id, quantity, published, simulated, unit,\n"
    "deviation in %, within tolerance (|deviation| <= 15 %, R10: compensation settles\n"
    "faster); the last line counts the rows within tolerance. Writes into DIR:\n"
    "  reproduce.csv  id,quantity,published,simulated,unit,rel_error,pass\n"
    "  sizing.csv     every move of the sizing study\n"
    "  fig000_13_twist.png ... fig000_18_path.png, fig001_03_speed.png,\n"
    "  fig001_04_torque.png, fig001_07_rig.png, sizing_speed_dm.png, sizing_torque_dm.png\n"
    "Definitions: docs/reproduce.md. Progress goes to stderr.\n"
    "\n"
    "  -o, --output DIR     output directory (several files), created if needed\n"
    "                       (default: reproduce)\n"
    "      --no-figures     write the CSV files only\n"
    "      --sweep-points N D_M values of the sizing sweep, 2..16 (default 9: 1.5e-5 ...\n"
    "                       8e-5 m^3/rad; other N: log-spaced over the same range)\n"
    "  -j, --jobs N         worker processes for the sizing study's moves (default: the\n"
    "                       number of cores)\n"
    "  -q, --quiet          print nothing but errors (no progress, no tables; the files\n"
    "                       are still written)\n"
    "  -h, --help           this text\n"
    "\n"
    "Each file is written to a temporary (.NAME.tmp-PID-N) and renamed when complete;\n"
    "figures are checked to be complete PNGs and carry text chunks (version, commit,\n"
    "command, date, scenarios). A write error leaves no partial file and names the file;\n"
    "SIGINT, SIGTERM and SIGHUP remove the temporary.\n"
    "exit status: 0 ok (rows outside tolerance are findings, not failures), 1 a simulation\n"
    "failed (everything else is still reported and written), 2 usage error or a file that\n"
    "could not be written.\n",
    reproduce_main};
