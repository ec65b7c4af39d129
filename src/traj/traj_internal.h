/* Functions shared by the trajectory module's files (traj.c, scaling.c, cycle.c); not
 * part of the public API. */
#ifndef HSCARA_TRAJ_INTERNAL_H
#define HSCARA_TRAJ_INTERNAL_H

#include "hscara/traj.h"

/* IK of a fixed-frame point relative to joint 1 at zero twist (configured elbow). */
int hs_traj_cart_point(const hs_traj *tr, const double p[2], double theta[2]);
/* HS_EUNREACHABLE naming where, the point and the reach. */
int hs_traj_unreachable(const hs_traj *tr, hs_error *err, const char *where, const double p[2]);
/* Fills out from a Cartesian position, velocity and acceleration (IK, J^-1). */
int hs_traj_cart_fill(const hs_traj *tr, const double pos[2], const double vel[2],
                      const double acc[2], hs_traj_point *out);

/* scaling.c: the shaper's keys (designed at once unless it needs the model), the segments'
 * timing, and the normalised profile sigma of segment k at local time tl (s) with its
 * first and second time derivatives. */
int hs_traj_shaper_check(hs_traj *tr, hs_error *err);
void hs_traj_layout(hs_traj *tr);
void hs_traj_segment_sigma(const hs_traj *tr, int k, double tl, double *sg, double *dsg,
                           double *ddsg);

/* cycle.c */
void hs_traj_cycle_params_default(hs_traj_cycle_params *c);
int hs_traj_cycle_init(hs_traj *tr, hs_error *err);
void hs_traj_cycle_eval(const hs_traj *tr, double t, double pos[2], double vel[2],
                        double acc[2]);

#endif
