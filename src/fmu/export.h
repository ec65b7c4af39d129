/* hscara fmu: export of the plant as an FMI 2.0 co-simulation FMU.
 *
 * FILE.fmu (a zip, written with Info-ZIP's zip) holds
 *   modelDescription.xml                 the variables (variables.h), units, structure
 *   binaries/linux64/hscara_plant.so     the plant, hscara linked in statically (PIC)
 *   resources/scenario.txt               the scenario fixed at export (key=value lines)
 *   documentation/index.html
 * The scenario's initial joint angles (the trajectory's start, when it gives them) become
 * the parameters initial.theta_rad[1], [2]. Written beside FILE and renamed: an error
 * leaves no FMU behind. */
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
