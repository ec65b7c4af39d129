/* hscara fmu: the plant of a scenario as an FMI 2.0 co-simulation FMU. */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "cli.h"
#include "fmu/export.h"

enum { OPT_SET = 1, OPT_OUT, OPT_LIB, OPT_INPUTS, OPT_QUIET };

static const hs_cli_option options[] = {{"set", 's', 1, OPT_SET},
                                        {"output", 'o', 1, OPT_OUT},
                                        {"library", 0, 1, OPT_LIB},
                                        {"inputs", 0, 1, OPT_INPUTS},
                                        {"quiet", 'q', 0, OPT_QUIET},
                                        {NULL, 0, 0, 0}};

/* hscara_plant.so is built beside the hscara executable. */
static int find_library(char *out, size_t n) {
  char exe[4096];
  ssize_t len = readlink("/proc/self/exe", exe, sizeof exe - 1);
  if (len <= 0) return -1;
  exe[len] = '\0';
  char *slash = strrchr(exe, '/');
  if (!slash) return -1;
  *slash = '\0';
  if (snprintf(out, n, "%s/" HS_FMU_MODEL_IDENTIFIER ".so", exe) >= (int)n) return -1;
  return access(out, R_OK);
}

static int fmu_main(int argc, char **argv) {
  hs_cli_parser ps = {argc, argv, 1, 0, "fmu"};
  hs_cli_scenario sc = {NULL, (const char **)argv, 0};
  const char *out = HS_FMU_MODEL_IDENTIFIER ".fmu", *lib = NULL, *arg;
  int id, controlled = 0, quiet = 0;
  while ((id = hs_cli_next(&ps, options, &arg)) != HS_CLI_END) {
    int taken = hs_cli_scenario_arg(&sc, "fmu", id, OPT_SET, arg);
    if (taken < 0) return HS_EXIT_USAGE;
    if (taken) continue;
    switch (id) {
    case 'h': fputs(hs_cmd_fmu.usage, stdout); return HS_EXIT_OK;
    case OPT_OUT: out = arg; break;
    case OPT_LIB: lib = arg; break;
    case OPT_QUIET: quiet = 1; break;
    case OPT_INPUTS:
      if (strcmp(arg, "valves") == 0) controlled = 0;
      else if (strcmp(arg, "references") == 0) controlled = 1;
      else {
        hs_cli_error("fmu", "--inputs %s: expected valves or references", arg);
        return HS_EXIT_USAGE;
      }
      break;
    default: return HS_EXIT_USAGE;
    }
  }
  size_t n = strlen(out);
  if (n < 5 || strcmp(out + n - 4, ".fmu") != 0) {
    hs_cli_error("fmu", "-o %s: the file name must end in .fmu", out);
    return HS_EXIT_USAGE;
  }
  char libpath[4096];
  if (lib) snprintf(libpath, sizeof libpath, "%s", lib);
  else if (find_library(libpath, sizeof libpath) != 0) {
    hs_cli_error("fmu", "%s: not found beside the hscara executable (build the target "
                        "hscara_plant, or give --library PATH)", libpath);
    return HS_EXIT_USAGE;
  }
  hs_experiment_params p;
  char name[256];
  int rc = hs_cli_load("fmu", &sc, &p, name, sizeof name);
  if (rc) return rc;
  hs_error err = {0};
  if (hs_fmu_export(out, &p, name, controlled, libpath, "hscara " HS_CLI_VERSION, &err)) {
    hs_param_qualify_message(err.msg, sizeof err.msg);
    hs_cli_error("fmu", "%s: %s", name, err.msg);
    return HS_EXIT_USAGE;
  }
  if (!quiet) printf("fmu: %s (FMI 2.0 co-simulation, scenario %s)\n", out, name);
  return HS_EXIT_OK;
}

const hs_cli_command hs_cmd_fmu = {
    "fmu", "export the plant as an FMI 2.0 co-simulation FMU",
    "usage: hscara fmu [SCENARIO|NAME] [--set KEY=VALUE ...] [-o FILE.fmu]\n"
    "                  [--inputs valves|references] [--library SO] [--quiet]\n"
    "\n"
    "Writes FILE.fmu (default hscara_plant.fmu): the plant of the scenario (servo valves,\n"
    "vane actuators, arm, twisting column) for FMI 2.0 co-simulation in Simulink,\n"
    "OpenModelica, Dymola, FMPy and others (docs/fmu.md).\n"
    "  inputs      u1, u2: the valve commands (V or A by the valve's coil mode), held over\n"
    "              each communication step\n"
    "  outputs     theta1, theta2 (rad), omega1, omega2 (rad/s), pa1 pb1 pa2 pb2 (Pa,\n"
    "              gauge), torque1, torque2 (N m), twist (rad), twist_rate (rad/s), x_ee,\n"
    "              y_ee (m), spool1, spool2 (-)\n"
    "  parameters  every scalar plant key of the scenario under its own name (with its\n"
    "              unit), solver.dt_s (the RK4 substep) and initial.theta_rad[1], [2];\n"
    "              enums, pairs, lists and plant.column.segments are fixed at export\n"
    "With --inputs references the inputs are instead theta1_ref, theta2_ref (rad) and\n"
    "their rates theta1_ref_rate, theta2_ref_rate (rad/s), hscara's sensors and joint\n"
    "controllers run inside at control.sample_period_s (their control.* and sense.* keys\n"
    "are parameters too), and u1, u2 are outputs.\n"
    "A communication step must be a whole multiple of solver.dt_s (and, with references,\n"
    "of the controller's sample period).\n"
    "\n"
    "  SCENARIO           a YAML file, or a built-in name (hscara list)\n"
    "  -s, --set K=V      override one key; repeatable\n"
    "  -o, --output FILE  the FMU (must end in .fmu)\n"
    "      --inputs KIND  valves (default): u1, u2 in; references: joint references in,\n"
    "                     hscara's controllers inside\n"
    "      --library SO   the hscara_plant.so to pack (default: beside this executable)\n"
    "  -q, --quiet        print nothing but errors\n"
    "  -h, --help         this text\n"
    "\n"
    "exit status: 0 ok, 2 usage or input error (nothing is left at FILE).\n",
    fmu_main};
