/* The loop's learning and adaptation of a repeated cycle, and the cycle's payload schedule
 * (internal to loop.c): the plant's payload per cycle (traj.cycle.payload_file), iterative
 * learning of a joint-reference correction (control.ilc.*, ilc.h) and the online payload
 * estimate feeding the feed-forward (control.rls.*, rls.h). */
#ifndef HSCARA_LOOP_LEARN_H
#define HSCARA_LOOP_LEARN_H

#include "hscara/loop.h"
#include "hscara/motion.h"

typedef struct hs_learn hs_learn;

/* NULL in *out (and HS_OK) when the scenario asks for none of them. m: the plant the
 * integrator sees (its payload is changed per cycle), mb: the controller's model. */
int hs_learn_create(const hs_experiment_params *p, hs_loop_inputs inputs, hs_model *m,
                    const hs_model *mb, const hs_traj *tr, hs_motion *motion, double h,
                    hs_learn **out, hs_error *err);
void hs_learn_free(hs_learn **lr);
void hs_learn_reset(hs_learn *lr);
/* 1 if the controller's camera reading must be computed at every sample (the learning's
 * error is measured by it). */
int hs_learn_needs_camera(const hs_learn *lr);
/* The learning of the cycle, NULL if none (its inverse filter is designed by the owner). */
hs_ilc *hs_learn_ilc(hs_learn *lr);
/* At a sample at t, before anything else: the plant's payload of t's cycle. */
void hs_learn_plant(hs_learn *lr, double t);
/* At a controller sample, after the instruments (so, in) and before the controller: the
 * learnt correction added to in->theta_ref, the error recorded, the estimate updated and
 * handed to the feed-forward. ref_offset: the loop's reference offsets (a linearisation's
 * input), which the damping's plan follows with the correction. */
void hs_learn_sample(hs_learn *lr, double t, const hs_sense_out *so, hs_control_input *in,
                     const double ref_offset[2]);
size_t hs_learn_mem_size(const hs_learn *lr);
void hs_learn_mem_save(const hs_learn *lr, void *buf);
void hs_learn_mem_restore(hs_learn *lr, const void *buf);
void hs_learn_info(const hs_learn *lr, hs_loop_learn_info *info);

#endif
