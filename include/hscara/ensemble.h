/* hscara ensemble: several experiments integrated at once, one per SIMD lane.
 *
 * The runs of a study's cases on the one-joint rig plant (plant.arm.joints = 1 on a
 * rigid support, a voltage-driven coil with a second-order spool, the supply constant,
 * no end-effector load) with the sampled RK4 or Heun run loop are stepped together:
 * the plant's states of up to 8 cases in structure of arrays, the derivative and the
 * step computed for all lanes at once in AVX2 (4 lanes) or AVX-512 (8 lanes),
 * whichever the CPU has (chosen at run time), each lane's arithmetic the scalar run's
 * in the same order, so that each case's state, record and metrics are its scalar
 * run's to the bit. The controller, the instruments and the record stay each case's
 * own (the scalar code, lane by lane). A case that is not eligible runs alone; a lane
 * whose state leaves its bounds, whose joint reaches an end stop or whose running
 * h*lambda estimate nears the method's limit (an event or a failure the run loop
 * handles) leaves its lane and is run again alone from the start, so that it gives the
 * scalar run's result or error exactly. */
#ifndef HSCARA_ENSEMBLE_H
#define HSCARA_ENSEMBLE_H

#include "hscara/common.h"

#ifdef __cplusplus
extern "C" {
#endif

#define HS_LANES_MAX 8

struct hs_experiment;

/* The lane width for a request: lanes 0 = auto (the widest this CPU has: 8 with
 * AVX-512F, 4 with AVX2, else 1), 1 = scalar, 4 = AVX2, 8 = AVX-512 (refused with
 * HS_EINVAL if the CPU lacks it). The environment variable HSCARA_ISA (scalar, avx2 or
 * avx512) caps what auto may choose. *width gets the lanes (1 = scalar), *isa the
 * name ("scalar", "avx2", "avx512"). */
int hs_lanes_choose(int lanes, int *width, const char **isa, hs_error *err);

struct hs_experiment_params;
/* 1 if a run of p could take a lane (the plant, method and control above; the case's
 * own run decides the rest, e.g. the step the start needs): what a sweep's parent checks
 * on the study's base scenario before it hands out cases in batches. */
int hs_lanes_params_eligible(const struct hs_experiment_params *p);

typedef struct hs_lanes_stats {
  int in_lanes;   /* runs stepped in lanes to their end */
  int left;       /* runs that left their lane (an event or a failure) and ran alone */
  int alone;      /* runs not eligible for a lane */
} hs_lanes_stats;

/* Runs the n experiments e[0..n-1] (created, not yet run, or run before) as
 * hs_experiment_run would, the eligible ones width at a time in lanes: rc[i] and err[i]
 * are what hs_experiment_run(e[i], &err[i]) returns. st may be NULL. */
void hs_experiment_run_lanes(struct hs_experiment **e, int n, int width, int *rc,
                             hs_error *err, hs_lanes_stats *st);

#ifdef __cplusplus
}
#endif
#endif
