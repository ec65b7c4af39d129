/* hscara fmu: export of a scenario as an FMI 2.0 co-simulation FMU.
 *
 * FILE.fmu (a zip archive, packed in memory with libzip; no shell, no external program)
 * holds, for the variant's modelIdentifier ID (variables.h: hscara_plant, hscara_controlled,
 * hscara_loop)
 *   modelDescription.xml          the variables (variables.h), units, structure
 *   binaries/linux64/ID.so        the FMU's library (hscara_plant.so), hscara linked in
 *   binaries/win64/ID.dll         the same sources cross-compiled with mingw-w64, when the
 *                                 build made one
 *   sources/                      the C sources of the library, flat, and
 *                                 buildDescription.xml (cc -shared -fPIC sources/NAME.c ... -lm)
 *   resources/scenario.txt        the scenario fixed at export (key=value lines)
 *   documentation/index.html
 * The scenario's initial joint angles (the trajectory's start, when it gives them) become
 * the parameters initial.theta_rad[1], [2] (in the variant none the loop keeps starting
 * from its trajectory, as hscara run does, when the scenario says so). The archive is
 * written by the output rules (src/io/outfile.h): a temporary beside FILE renamed when
 * complete, so an error or a signal leaves no FMU and nothing else behind. Without libzip
 * at build time (HS_HAVE_LIBZIP unset) hs_fmu_export fails saying so. */
#ifndef HSCARA_FMU_EXPORT_H
#define HSCARA_FMU_EXPORT_H

#include "hscara/io.h"
#include "hscara/loop.h"

/* What the build made for the FMU. */
typedef struct hs_fmu_files {
  const char *so_path;     /* the built hscara_plant.so (Linux x86-64) */
  const char *sources_dir; /* the FMU's sources (hscara_fmu_sources/, with the list of its
                              files in FILES.txt), or NULL: none */
  const char *dll_path;    /* the win64 hscara_plant.dll, or NULL: none */
} hs_fmu_files;

/* variant: the loop's inputs (HS_LOOP_VALVES, HS_LOOP_REFERENCES, HS_LOOP_SCENARIO). A
 * variant the scenario's loop cannot carry is refused with the loop's message (the motion
 * controller with references from outside). generator: "hscara 0.1.0". */
int hs_fmu_export(const char *out_path, const hs_experiment_params *p, const char *name,
                  hs_loop_inputs variant, const hs_fmu_files *files, const char *generator,
                  hs_error *err);

#endif
