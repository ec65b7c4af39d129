/* hscara fmu: a scenario as an FMI 2.0 co-simulation FMU (export.h). */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "cli.h"
#include "fmu/export.h"
#include "fmu/variables.h"

enum { OPT_SET = 1, OPT_OUT, OPT_LIB, OPT_INPUTS, OPT_QUIET, OPT_SOURCES, OPT_WIN64 };

static const hs_cli_option options[] = {{"set", 's', 1, OPT_SET},
                                        {"output", 'o', 1, OPT_OUT},
                                        {"library", 0, 1, OPT_LIB},
                                        {"inputs", 0, 1, OPT_INPUTS},
                                        {"sources", 0, 1, OPT_SOURCES},
                                        {"win64", 0, 1, OPT_WIN64},
                                        {"quiet", 'q', 0, OPT_QUIET},
                                        {NULL, 0, 0, 0}};

/* The FMU's parts are built beside the hscara executable: hscara_plant.so, the sources
 * hscara_fmu_sources/ and, with mingw-w64, hscara_plant.dll. */
static int find_beside(const char *file, char *out, size_t n) {
  char exe[4096];
  ssize_t len = readlink("/proc/self/exe", exe, sizeof exe - 1);
  if (len <= 0) return -1;
  exe[len] = '\0';
  char *slash = strrchr(exe, '/');
  if (!slash) return -1;
  *slash = '\0';
  if (snprintf(out, n, "%s/%s", exe, file) >= (int)n) return -1;
  return access(out, R_OK);
}

static int fmu_main(int argc, char **argv) {
  hs_cli_parser ps = {argc, argv, 1, 0, "fmu"};
  hs_cli_scenario sc = {NULL, (const char **)argv, 0};
  const char *out = NULL, *lib = NULL, *sources = NULL, *win64 = NULL, *arg;
  int id, quiet = 0;
  hs_loop_inputs variant = HS_LOOP_VALVES;
  while ((id = hs_cli_next(&ps, options, &arg)) != HS_CLI_END) {
    int taken = hs_cli_scenario_arg(&sc, "fmu", id, OPT_SET, arg);
    if (taken < 0) return HS_EXIT_USAGE;
    if (taken) continue;
    switch (id) {
    case 'h': fputs(hs_cmd_fmu.usage, stdout); return HS_EXIT_OK;
    case OPT_OUT: out = arg; break;
    case OPT_LIB: lib = arg; break;
    case OPT_QUIET: quiet = 1; break;
    case OPT_SOURCES: sources = arg; break;
    case OPT_WIN64: win64 = arg; break;
    case OPT_INPUTS:
      if (strcmp(arg, "valves") == 0) variant = HS_LOOP_VALVES;
      else if (strcmp(arg, "references") == 0) variant = HS_LOOP_REFERENCES;
      else if (strcmp(arg, "none") == 0) variant = HS_LOOP_SCENARIO;
      else {
        hs_cli_error("fmu", "--inputs %s: expected valves, references or none", arg);
        return HS_EXIT_USAGE;
      }
      break;
    default: return HS_EXIT_USAGE;
    }
  }
  char outname[64];
  snprintf(outname, sizeof outname, "%s.fmu", hs_fmu_model_identifier(variant));
  if (!out) out = outname;
  size_t n = strlen(out);
  if (n < 5 || strcmp(out + n - 4, ".fmu") != 0) {
    hs_cli_error("fmu", "-o %s: the file name must end in .fmu", out);
    return HS_EXIT_USAGE;
  }
  char libpath[4096], srcpath[4096], dllpath[4096];
  if (lib) snprintf(libpath, sizeof libpath, "%s", lib);
  else if (find_beside("hscara_plant.so", libpath, sizeof libpath) != 0) {
    hs_cli_error("fmu", "%s: not found beside the hscara executable (build the target "
                        "hscara_plant, or give --library PATH)", libpath);
    return HS_EXIT_USAGE;
  }
  /* the sources when the build made them, or as given */
  const int have_src = sources ? (snprintf(srcpath, sizeof srcpath, "%s", sources), 1)
                               : find_beside("hscara_fmu_sources", srcpath, sizeof srcpath) == 0;
  /* the win64 binary when the build made one (mingw-w64), or as given */
  const int have_dll = win64 ? (snprintf(dllpath, sizeof dllpath, "%s", win64), 1)
                             : find_beside("hscara_plant.dll", dllpath, sizeof dllpath) == 0;
  const hs_fmu_files files = {libpath, have_src ? srcpath : NULL, have_dll ? dllpath : NULL};
  hs_experiment_params p;
  char name[256];
  int rc = hs_cli_load("fmu", &sc, &p, name, sizeof name);
  if (rc) return rc;
  hs_error err = {0};
  if (hs_fmu_export(out, &p, name, variant, &files, "hscara " HS_CLI_VERSION, &err)) {
    hs_param_qualify_message(err.msg, sizeof err.msg);
    hs_cli_error("fmu", "%s: %s", name, err.msg);
    return HS_EXIT_USAGE;
  }
  if (!quiet)
    printf("fmu: %s (FMI 2.0 co-simulation, %s, inputs %s, scenario %s; binaries linux64%s%s)\n",
           out, hs_fmu_model_identifier(variant), hs_loop_inputs_name(variant), name,
           have_dll ? ", win64" : "", have_src ? ", sources" : "");
  return HS_EXIT_OK;
}

const hs_cli_command hs_cmd_fmu = {
    "fmu", "export a scenario as an FMI 2.0 co-simulation FMU",
    "usage: hscara fmu [SCENARIO|NAME] [--set KEY=VALUE ...] [-o FILE.fmu]\n"
    "                  [--inputs valves|references|none] [--library SO] [--sources DIR]\n"
    "                  [--win64 DLL] [--quiet]\n"
    "\n"
    "Writes FILE.fmu: the scenario for FMI 2.0 co-simulation in Simulink, OpenModelica,\n"
    "Dymola, FMPy and others (docs/fmu.md). Three variants, each its own modelIdentifier:\n"
    "  valves      hscara_plant: the plant (servo valves, vane actuators, arm, twisting\n"
    "              column); inputs u1, u2, the valve commands (V or A by the valve's coil\n"
    "              mode), held over each communication step\n"
    "  references  hscara_controlled: inputs theta1_ref, theta2_ref (rad) and their rates\n"
    "              theta1_ref_rate, theta2_ref_rate (rad/s); hscara's instruments and joint\n"
    "              controller inside at control.sample_period_s; u1, u2 are outputs\n"
    "  none        hscara_loop: the scenario's whole loop and trajectory inside, as hscara\n"
    "              run; u1, u2 are outputs\n"
    "All three: optional inputs f_ext_x, f_ext_y (N, fixed frame), a force on the end\n"
    "effector; outputs theta1, theta2 (rad), omega1, omega2 (rad/s), pa1 pb1 pa2 pb2 (Pa,\n"
    "gauge), torque1, torque2 (N m), twist (rad), twist_rate (rad/s), x_ee, y_ee (m),\n"
    "spool1, spool2 (-); parameters: the numeric keys the variant's loop reads (plant.*,\n"
    "solver.dt_s; control.* and sense.* with a controller inside; traj.* in none) under\n"
    "their own names and units, and initial.theta_rad[1], [2]; keys that change the plant's\n"
    "states (plant.column.segments, plant.power_unit.enabled, ...) are fixed at export.\n"
    "A communication step must be a whole multiple of solver.dt_s (and, with a controller\n"
    "inside, of its sample period). The motion controller (control.ff.*, precomp, damping)\n"
    "plans from the scenario's trajectory: --inputs references refuses it.\n"
    "The FMU holds binaries/linux64/ID.so, binaries/win64/ID.dll when the build made one\n"
    "with mingw-w64, and sources/ (cc -shared -fPIC sources/*.c -lm builds the library).\n"
    "\n"
    "  SCENARIO           a YAML file, or a built-in name (hscara list)\n"
    "  -s, --set K=V      override one key; repeatable\n"
    "  -o, --output FILE  the FMU (must end in .fmu; default ID.fmu)\n"
    "      --inputs KIND  valves (default), references or none\n"
    "      --library SO   the hscara_plant.so to pack (default: beside this executable)\n"
    "      --sources DIR  the FMU's sources (default: hscara_fmu_sources beside it)\n"
    "      --win64 DLL    the win64 library (default: hscara_plant.dll beside it, if built)\n"
    "  -q, --quiet        print nothing but errors\n"
    "  -h, --help         this text\n"
    "\n"
    "exit status: 0 ok, 2 usage or input error (nothing is left at FILE).\n",
    fmu_main};
