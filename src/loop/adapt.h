/* The loop's measured loads (internal to loop.c): the knife force sensor's reading of the
 * cut (sense.force.*) and the gripper's load cell weighing the payload at rest
 * (sense.load_cell.*), each fed to the motion controller's plan in place of the model's
 * value (control.model.cut_force_N, control.model.plant.arm.payload_mass_kg). */
#ifndef HSCARA_LOOP_ADAPT_H
#define HSCARA_LOOP_ADAPT_H

#include "hscara/loop.h"
#include "hscara/motion.h"

typedef struct hs_adapt hs_adapt;

/* NULL in *out (and HS_OK) when no such sensor is fitted. m: the plant (its cut and payload
 * are what the sensors measure), bp: the controller's model's parameters, bload: the cut it
 * assumes (its timing is the cycle's whatever the force; count 0 when it assumes none). */
int hs_adapt_create(const hs_experiment_params *p, hs_loop_inputs inputs, const hs_model *m,
                    const hs_model *mb, const hs_plant_params *bp, const hs_traj *tr,
                    hs_motion *motion, double h, hs_adapt **out, hs_error *err);
void hs_adapt_free(hs_adapt **a);
void hs_adapt_reset(hs_adapt *a);
/* At a controller sample at t, before the controller: the sensors read, the plan told. */
void hs_adapt_sample(hs_adapt *a, double t);
/* The last readings: the cut's force estimate (N, NaN without the sensor) and the load
 * cell's payload (kg, NaN without it). */
void hs_adapt_estimates(const hs_adapt *a, double *cut_force, double *payload);
size_t hs_adapt_mem_size(const hs_adapt *a);
void hs_adapt_mem_save(const hs_adapt *a, void *buf);
void hs_adapt_mem_restore(hs_adapt *a, const void *buf);

#endif
