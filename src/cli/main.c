/* hscara: command-line front end. Dispatches to one subcommand per file (cli.h). */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <signal.h>
#include <stdio.h>
#include <string.h>

#include "cli.h"

/* One row per subcommand. */
static const hs_cli_command *const commands[] = {
    &hs_cmd_run,
    &hs_cmd_params,
    &hs_cmd_list,
    &hs_cmd_reproduce,
    &hs_cmd_linearize,
    &hs_cmd_report,
    &hs_cmd_plot,
    &hs_cmd_fmu,
    &hs_cmd_plan,
    &hs_cmd_compare,
    &hs_cmd_sweep,
    &hs_cmd_results,
    &hs_cmd_optimize,
    &hs_cmd_rt,
};
#define NCOMMANDS ((int)(sizeof commands / sizeof commands[0]))

static void usage(FILE *f) {
  fprintf(f,
          "usage: hscara COMMAND [ARGS]\n"
          "       hscara COMMAND --help\n"
          "       hscara --version\n"
          "\n"
          "Simulates electro-hydraulic SCARA robots on a twisting support column.\n"
          "\n"
          "commands:\n");
  for (int i = 0; i < NCOMMANDS; ++i)
    fprintf(f, "  %-10s %s\n", commands[i]->name, commands[i]->summary);
  fprintf(f, "\n"
             "SCENARIO is a YAML file (see `hscara params` for every key) or a built-in\n"
             "name (`hscara list`). Units are SI, named in every key.\n"
             "exit status: 0 ok, 1 simulation failed, 2 usage, input or output error.\n");
}

static int dispatch(int argc, char **argv) {
  if (argc < 2) {
    usage(stderr);
    return HS_EXIT_USAGE;
  }
  const char *cmd = argv[1];
  if (strcmp(cmd, "--help") == 0 || strcmp(cmd, "-h") == 0 || strcmp(cmd, "help") == 0) {
    if (argc > 2 && strcmp(cmd, "help") == 0) {
      for (int i = 0; i < NCOMMANDS; ++i)
        if (strcmp(argv[2], commands[i]->name) == 0) {
          fputs(commands[i]->usage, stdout);
          return HS_EXIT_OK;
        }
    }
    usage(stdout);
    return HS_EXIT_OK;
  }
  if (strcmp(cmd, "--version") == 0 || strcmp(cmd, "-V") == 0) {
    printf("hscara %s\n", hs_version()); /* the commit: in every output's provenance */
    return HS_EXIT_OK;
  }
  for (int i = 0; i < NCOMMANDS; ++i)
    if (strcmp(cmd, commands[i]->name) == 0) return commands[i]->main(argc - 1, argv + 1);
  char names[256];
  size_t used = 0;
  names[0] = '\0';
  for (int i = 0; i < NCOMMANDS && used < sizeof names; ++i) {
    int w = snprintf(names + used, sizeof names - used, "%s%s", i ? ", " : "", commands[i]->name);
    if (w < 0) break;
    used += (size_t)w;
  }
  hs_cli_error(cmd, "unknown command (commands: %s; see hscara --help)", names);
  return HS_EXIT_USAGE;
}

/* Standard output is an output like any other: a command whose output could not be
 * written (a full disk, a closed pipe, /dev/full) has failed, exit status 2. */
static int finish_stdout(const char *cmd, int rc) {
  int bad = ferror(stdout), e = bad ? EIO : 0;
  if (fflush(stdout) != 0) {
    bad = 1;
    e = errno;
  }
  if (fclose(stdout) != 0 && !bad) {
    bad = 1;
    e = errno;
  }
  if (!bad) return rc;
  hs_cli_error(cmd, "stdout: write failed: %s", strerror(e));
  return rc ? rc : HS_EXIT_USAGE;
}

int main(int argc, char **argv) {
  hs_provenance_set_command(argc, argv);
  /* A write to a closed pipe fails with EPIPE and is reported like any write error
   * (instead of a silent death by SIGPIPE), and so does a write past the file-size limit
   * (EFBIG instead of SIGXFSZ). SIGINT, SIGTERM, SIGHUP remove the temporaries. */
  signal(SIGPIPE, SIG_IGN);
  signal(SIGXFSZ, SIG_IGN);
  hs_io_install_signal_cleanup();
  int rc = dispatch(argc, argv);
  return finish_stdout(argc > 1 ? argv[1] : "hscara", rc);
}
