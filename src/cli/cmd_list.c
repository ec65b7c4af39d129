/* hscara list: the built-in scenarios. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"

/* Whether a and b write the same complete scenario (hs_scenario_write): the same keys
 * unset and the same text for every value (the rest of the text is the same for any
 * parameters). Key by key, stopping at the first difference: writing every preset's
 * whole scenario to compare them was most of `hscara list`'s time. */
static int same_scenario(const hs_experiment_params *a, const hs_experiment_params *b) {
  char va[4096], vb[4096];
  for (int i = 0; i < hs_param_count(); ++i) {
    const hs_param_info *info = hs_param_at(i);
    const int ua = hs_param_is_unset(a, info), ub = hs_param_is_unset(b, info);
    if (ua != ub) return 0;
    if (ua) continue;
    /* the same bytes write the same text (a point list: with the same count): only
     * fields that differ are written out and compared as text (formatting every key of
     * every preset was most of what is left of `hscara list`'s instructions) */
    const char *fa = (const char *)a + info->offset, *fb = (const char *)b + info->offset;
    if (memcmp(fa, fb, info->size) == 0 &&
        (info->type != HS_PARAM_POINTS ||
         memcmp((const char *)a + info->count_offset, (const char *)b + info->count_offset,
                sizeof(int)) == 0))
      continue;
    hs_param_format(a, info, va, sizeof va);
    hs_param_format(b, info, vb, sizeof vb);
    if (strcmp(va, vb) != 0) return 0;
  }
  return 1;
}

/* The preset whose complete scenario is the default's, or NULL. */
static const char *default_preset(void) {
  hs_experiment_params def, p;
  hs_experiment_params_default(&def);
  for (const char *const *n = hs_experiment_preset_names(); *n; ++n)
    if (!hs_experiment_preset(*n, &p) && same_scenario(&def, &p)) return *n;
  return NULL;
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
