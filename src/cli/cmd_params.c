/* hscara params: prints the complete effective scenario as YAML, which `run` and `params`
 * accept back unchanged. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"

enum { OPT_SET = 1, OPT_OUT };

static const hs_cli_option options[] = {
    {"set", 's', 1, OPT_SET}, {"output", 'o', 1, OPT_OUT}, {NULL, 0, 0, 0}};

static int params_main(int argc, char **argv) {
  hs_cli_parser ps = {argc, argv, 1, 0, "params"};
  hs_cli_scenario sc = {NULL, (const char **)argv, 0};
  const char *out = "-", *arg;
  int id;
  while ((id = hs_cli_next(&ps, options, &arg)) != HS_CLI_END) {
    int taken = hs_cli_scenario_arg(&sc, "params", id, OPT_SET, arg);
    if (taken < 0) return HS_EXIT_USAGE;
    if (taken > 0) continue;
    if (id == 'h') {
      fputs(hs_cmd_params.usage, stdout);
      return HS_EXIT_OK;
    }
    if (id == OPT_OUT && *arg) {
      out = arg;
      continue;
    }
    if (id == OPT_OUT) hs_cli_error("params", "--output: empty name");
    return HS_EXIT_USAGE;
  }
  hs_experiment_params p;
  char name[256];
  int rc = hs_cli_load("params", &sc, &p, name, sizeof name);
  if (rc) return rc;
  /* no title naming the source: printing a printed file must give the same text */
  if (strcmp(out, "-") == 0) {
    hs_scenario_write(stdout, &p, NULL); /* stdout is checked by main on the way out */
    return HS_EXIT_OK;
  }
  char *text = hs_cli_scenario_text(&p);
  hs_error err = {0};
  if (!text) {
    hs_cli_error("params", "%s: out of memory", name);
    return HS_EXIT_USAGE;
  }
  rc = hs_write_text(out, text, strlen(text), &err);
  free(text);
  if (rc) {
    hs_cli_error("params", "%s", err.msg);
    return HS_EXIT_USAGE;
  }
  return HS_EXIT_OK;
}

const hs_cli_command hs_cmd_params = {
    "params", "print the complete effective scenario as YAML",
    "usage: hscara params [SCENARIO|NAME|-] [--set KEY=VALUE ...] [-o FILE]\n"
    "\n"
    "Prints every parameter of the scenario (default: the built-in default, the paper-000\n"
    "line with set-point compensation) as YAML, one key a line with a comment giving its\n"
    "unit, valid range and meaning. The output is a scenario file: `hscara run FILE` and\n"
    "`hscara params FILE` accept it unchanged.\n"
    "\n"
    "  SCENARIO         a YAML file, a built-in name (hscara list), `default`, or - for\n"
    "                   standard input. A file if it contains '/', ends in .yaml/.yml or\n"
    "                   names an existing file; a directory never is\n"
    "  -s, --set K=V    override one key (dotted, e.g. plant.supply_pressure_Pa=14.9e6);\n"
    "                   repeatable, applied in order after the scenario\n"
    "  -o, --output FILE  write the scenario to FILE (a temporary renamed when complete)\n"
    "                   instead of standard output (- , the default)\n"
    "  -h, --help       this text\n"
    "\n"
    "Scenario files: nested mappings that follow the dotted keys; any subset of the keys;\n"
    "`base: NAME` at the top starts from a built-in scenario instead of the default.\n"
    "exit status: 0 ok, 2 usage, input or output error (stdout included).\n",
    params_main};
