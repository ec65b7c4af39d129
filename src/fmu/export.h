/* hscara fmu: export of the plant as an FMI 2.0 co-simulation FMU.
 *
 * FILE.fmu (a zip archive, packed in memory with libzip; no shell, no external program)
 * holds
 *   modelDescription.xml                 the variables (variables.h), units, structure
 *   binaries/linux64/hscara_plant.so     the plant, hscara linked in statically (PIC)
 *   resources/scenario.txt               the scenario fixed at export (key=value lines)
 *   documentation/index.html
 * The scenario's initial joint angles (the trajectory's start, when it gives them) become
 * the parameters initial.theta_rad[1], [2]. The archive is written by the output rules
 * (src/io/outfile.h): a temporary beside FILE renamed when complete, so an error or a
 * signal leaves no FMU and nothing else behind. Without libzip at build time
 * (HS_HAVE_LIBZIP unset) hs_fmu_export fails saying so. */
#ifndef HSCARA_FMU_EXPORT_H
#define HSCARA_FMU_EXPORT_H

#include "hscara/io.h"

#define HS_FMU_MODEL_IDENTIFIER "hscara_plant"

/* controlled: 0 the inputs are the valve commands; 1 the joint references, with hscara's
 * sensors and controllers inside (fmu.c). so_path: the built hscara_plant.so; generator:
 * "hscara 0.1.0". */
int hs_fmu_export(const char *out_path, const hs_experiment_params *p, const char *name,
                  int controlled, const char *so_path, const char *generator, hs_error *err);

#endif
