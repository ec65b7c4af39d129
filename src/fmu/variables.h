/* The variables of hscara's FMU (FMI 2.0 co-simulation), shared by the exporter
 * (modelDescription.xml) and the shared library that runs inside the importer.
 *
 * Value references, unique over all types:
 *   1..      outputs (Real): the plant's measurable quantities, below
 *   101, 102 valve commands u1, u2 (V or A, by the valve's coil mode): the inputs, or,
 *            in the variant with hscara's controllers inside, outputs
 *   111..114 inputs of that variant (Real): theta1_ref, theta2_ref (rad) and their
 *            rates theta1_ref_rate, theta2_ref_rate (rad/s, for the feedforward)
 *   201, 202 parameters initial.theta_rad[1], [2] (Real, rad): joint angles at t = 0
 *   1001 + i parameter = entry i of the scenario registry (io.h), named by its key:
 *            every double, int and bool key of the plant, and solver.dt_s (the
 *            integrator's substep); with the controllers inside also those of control.*
 *            and sense.*. Enums, pairs, lists and plant.column.segments change the
 *            model's structure or state count and are fixed at export (resources/). */
#ifndef HSCARA_FMU_VARIABLES_H
#define HSCARA_FMU_VARIABLES_H

#include "hscara/io.h"
#include "hscara/plant.h"

enum { HS_FMU_VR_OUT = 1, HS_FMU_VR_IN = 101, HS_FMU_VR_REF = 111, HS_FMU_VR_INIT = 201,
       HS_FMU_VR_PARAM = 1001 };

enum hs_fmu_output {
  HS_FMU_THETA1, HS_FMU_THETA2, HS_FMU_OMEGA1, HS_FMU_OMEGA2,
  HS_FMU_PA1, HS_FMU_PB1, HS_FMU_PA2, HS_FMU_PB2,
  HS_FMU_TORQUE1, HS_FMU_TORQUE2, HS_FMU_TWIST, HS_FMU_TWIST_RATE,
  HS_FMU_X_EE, HS_FMU_Y_EE, HS_FMU_SPOOL1, HS_FMU_SPOOL2,
  HS_FMU_NOUT
};

typedef struct hs_fmu_signal {
  const char *name, *unit, *description;
} hs_fmu_signal;

const hs_fmu_signal *hs_fmu_outputs(void); /* HS_FMU_NOUT entries */

/* The reference inputs of the variant with the controllers inside (4 entries). */
const hs_fmu_signal *hs_fmu_references(void);

/* 'R' Real, 'I' Integer, 'B' Boolean if registry entry info is an FMU parameter, else 0;
 * controlled: the variant with hscara's controllers and sensors inside. */
int hs_fmu_param_kind(const hs_param_info *info, int controlled);

/* The outputs at state x (pressures gauge, as in the record). */
void hs_fmu_compute_outputs(const hs_model *m, const double *x, double out[HS_FMU_NOUT]);

#endif
