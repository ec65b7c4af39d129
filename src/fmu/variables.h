/* The variables of hscara's FMU (FMI 2.0 co-simulation), shared by the exporter
 * (modelDescription.xml) and the shared library that runs inside the importer.
 *
 * Three variants, the closed loop's inputs (loop.h), each its own modelIdentifier:
 *   valves      hscara_plant       the plant alone: the valve commands in
 *   references  hscara_controlled  the joint references in, hscara's instruments and
 *                                  controller inside, the valve commands out
 *   none        hscara_loop        the scenario's whole loop and trajectory inside
 * Every variant has the optional inputs f_ext_x, f_ext_y (N, fixed frame): a force on
 * the end effector from outside, added to the scenario's own process force.
 *
 * Value references, unique over all types:
 *   1..      outputs (Real): the plant's measurable quantities, below
 *   101, 102 valve commands u1, u2 (V or A, by the valve's coil mode): the inputs of
 *            valves, outputs of the others (the command held over the last step)
 *   111..114 inputs of references (Real): theta1_ref, theta2_ref (rad) and their rates
 *            theta1_ref_rate, theta2_ref_rate (rad/s, for the feedforward)
 *   121, 122 inputs f_ext_x, f_ext_y (Real, N)
 *   201, 202 parameters initial.theta_rad[1], [2] (Real, rad): joint angles at t = 0
 *            (not in none when the scenario starts from its trajectory)
 *   1001 + i parameter = entry i of the scenario registry (io.h), named by its key, if
 *            hs_fmu_param_kinds lists it. */
#ifndef HSCARA_FMU_VARIABLES_H
#define HSCARA_FMU_VARIABLES_H

#include "hscara/io.h"
#include "hscara/loop.h"
#include "hscara/plant.h"

enum { HS_FMU_VR_OUT = 1, HS_FMU_VR_IN = 101, HS_FMU_VR_REF = 111, HS_FMU_VR_FEXT = 121,
       HS_FMU_VR_INIT = 201, HS_FMU_VR_PARAM = 1001 };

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

/* The reference inputs of the variant references (4 entries). */
const hs_fmu_signal *hs_fmu_references(void);
/* The force inputs f_ext_x, f_ext_y (2 entries). */
const hs_fmu_signal *hs_fmu_forces(void);

/* The variant's modelIdentifier: the name of binaries/<platform>/<id>.so|.dll. */
const char *hs_fmu_model_identifier(hs_loop_inputs variant);

/* For every registry entry i (hs_param_count() of them), kinds[i] = 'R' (Real), 'I'
 * (Integer), 'B' (Boolean) if it is a parameter of this variant's FMU, else 0. Listed
 * are the numeric keys that the variant's loop reads when it is built at
 * fmi2ExitInitializationMode: plant.* and solver.dt_s; with references also control.*
 * and sense.* (without the motion controller's, which cannot run on references from
 * outside); with none also traj.*. Not listed: enums, pairs, lists and strings, the
 * controller's own model (control.model.*), the keys that lay out the plant's states
 * (plant.column.segments, plant.column.modes, plant.power_unit.enabled, plant.arm.joints)
 * and every other
 * integer or boolean plant key some other valid value of which changes the plant's
 * states (probed on p's model), since the state layout is fixed at export. p: the exported scenario. 0 ok, else HS_ENOMEM. */
int hs_fmu_param_kinds(const hs_experiment_params *p, hs_loop_inputs variant, char *kinds);

/* The parameters the variant's loop is built from: p itself, but for valves (the plant
 * alone) the default controller keys but the sample period, since no controller runs
 * there (the scenario's delay would delay the commands from outside, its motion
 * controller cannot run on them). */
void hs_fmu_loop_params(const hs_experiment_params *p, hs_loop_inputs variant,
                        hs_experiment_params *q);

/* 1 if models a and b have the same states (count, names and units, in order). */
int hs_fmu_same_states(const hs_model *a, const hs_model *b);

/* 1 if the FMU of model m has the output or valve command of value reference vr
 * (HS_FMU_VR_OUT + k, HS_FMU_VR_IN + i), else 0: a plant with joint 2 held rigid
 * (plant.arm.joints = 1) has no valve 2 (u2), no chambers 2A, 2B (pa2, pb2), no torque2
 * and no spool2; every other value reference: 1. */
int hs_fmu_has_variable(const hs_model *m, unsigned vr);

/* The outputs at state x (pressures gauge, as in the record). */
void hs_fmu_compute_outputs(const hs_model *m, const double *x, double out[HS_FMU_NOUT]);

#endif
