/* hscara: command-line front end. Dispatches to one subcommand per file (cli.h). */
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
             "exit status: 0 ok, 1 simulation failed, 2 usage or input error.\n");
}

int main(int argc, char **argv) {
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
    printf("hscara %s\n", HS_CLI_VERSION);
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
