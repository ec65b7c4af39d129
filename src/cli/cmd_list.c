/* hscara list: the built-in scenarios. */
#include <stdio.h>

#include "cli.h"

static int list_main(int argc, char **argv) {
  hs_cli_parser ps = {argc, argv, 1, 0, "list"};
  const char *arg;
  int id;
  while ((id = hs_cli_next(&ps, NULL, &arg)) != HS_CLI_END) {
    if (id == 'h') {
      fputs(hs_cmd_list.usage, stdout);
      return HS_EXIT_OK;
    }
    if (id == HS_CLI_POSITIONAL) hs_cli_error("list", "unexpected argument '%s'", arg);
    return HS_EXIT_USAGE;
  }
  for (const char *const *n = hs_experiment_preset_names(); *n; ++n) {
    const char *d = hs_experiment_preset_description(*n);
    printf("%-20s %s\n", *n, d ? d : "");
  }
  return HS_EXIT_OK;
}

const hs_cli_command hs_cmd_list = {
    "list", "list the built-in scenarios",
    "usage: hscara list\n"
    "\n"
    "Prints the built-in scenario names, each with a one-line description. Any of them\n"
    "can be run (hscara run NAME), printed (hscara params NAME) or used as the base of a\n"
    "scenario file (base: NAME).\n",
    list_main};
