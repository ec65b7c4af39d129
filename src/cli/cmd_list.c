/* hscara list: the built-in scenarios. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"

/* The preset whose complete scenario is the default's, or NULL. */
static const char *default_preset(void) {
  hs_experiment_params p;
  hs_experiment_params_default(&p);
  char *def = hs_cli_scenario_text(&p);
  const char *hit = NULL;
  for (const char *const *n = hs_experiment_preset_names(); def && *n && !hit; ++n) {
    if (hs_experiment_preset(*n, &p)) continue;
    char *t = hs_cli_scenario_text(&p);
    if (t && strcmp(t, def) == 0) hit = *n;
    free(t);
  }
  free(def);
  return hit;
}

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
  const char *same = default_preset();
  if (same) printf("%-20s the built-in default: the same as %s\n", "default", same);
  else printf("%-20s the built-in default\n", "default");
  return HS_EXIT_OK; /* main checks that stdout took it all */
}

const hs_cli_command hs_cmd_list = {
    "list", "list the built-in scenarios",
    "usage: hscara list\n"
    "\n"
    "Prints the built-in scenario names, each with a one-line description, and `default`\n"
    "(what run and params use without a scenario). Any of them can be run (hscara run\n"
    "NAME), printed (hscara params NAME) or used as the base of a scenario file\n"
    "(base: NAME).\n"
    "exit status: 0 ok, 2 usage or output error (stdout included).\n",
    list_main};
