/* hscara rls: online estimate of the payload mass by recursive least squares on the arm's
 * dynamics (control.rls.*).
 *
 * The arm's equations M(q) qdd + h(q, qd) = tau are affine in the tip mass (arm.h: the
 * payload is a point mass at C), so with the controller's model at payload 0 and at 1 kg
 *     tau - (M_0 qdd + h_0) = m_p ((M_1 - M_0) qdd + (h_1 - h_0)) = m_p y(q, qd, qdd),
 * one unknown m_p and one equation per joint, tau_i = D_M,i (p_a,i - p_b,i) - friction_i
 * from the measured chamber pressures and the model's friction. The joint angles (encoders)
 * pass a second-order state-variable filter F(s) = w_f^2 / (s^2 + 1.4 w_f s + w_f^2) that
 * gives their filtered rate and acceleration; the torques pass the same filter, so both
 * sides of the regression carry the same lag (Slotine & Li, "Composite adaptive control of
 * robot manipulators", Automatica 25(4), 1989). The rigid-support equations are used (the
 * twist's acceleration, from the controller's twist estimate, only enters through joint 2's
 * coupling term): on a compliant support only joint 2's equation, joint 1's carrying the
 * column's reaction in full.
 *
 * Estimate (Ljung & Soderstrom, Theory and Practice of Recursive Identification, 1983;
 * Astrom & Wittenmark, Adaptive Control, 2nd ed., sec. 2.2), with forgetting lambda, for
 * the vector measurement z = tau_f - tau_0 and regressor y (2 joints):
 *     P_k = (P_{k-1} - P_{k-1}^2 |y|^2 / (lambda + P_{k-1} |y|^2)) / lambda,
 *     m_k = m_{k-1} + P_{k-1} y.(z - y m_{k-1}) / (lambda + P_{k-1} |y|^2),
 * updated only while the regressor is excited (|y| above a threshold: at rest the data hold
 * no information and forgetting would blow P up) and while no known process force acts
 * (the cuts: their force is not part of the model). The estimate is kept in [0, 1e3] kg.
 * Sampling allocates nothing. */
#ifndef HSCARA_RLS_H
#define HSCARA_RLS_H

#include "hscara/common.h"
#include "hscara/plant.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct hs_rls_params {
  int enabled;           /* 0 (default): no estimation */
  double forgetting;     /* -, lambda in (0, 1] per update (0.9999) */
  double filter;         /* Hz, w_f / (2 pi) of the state-variable filter (20) */
  double initial_std;    /* kg, standard deviation of the initial payload belief (5) */
  double min_excitation; /* m^2/s^2, |y| below which (kg m^2 / s^2 per kg) no update (0.05) */
  double adopt_after;    /* s, 0 (default): the feed-forward takes the estimate at each
                            cycle's start; > 0: once in each move (cycle), this long after
                            its start (any trajectory: a line's single move too) */
} hs_rls_params;

void hs_rls_params_default(hs_rls_params *p);
int hs_rls_params_check(const hs_rls_params *p, double h, hs_error *err);

typedef struct hs_rls {
  hs_rls_params p;
  double h;
  hs_arm arm0, arm1;     /* the controller's arm at payload 0 and 1 kg */
  hs_actuator_params act[2];
  int njoints;
  int first;             /* first joint whose equation is used: 1 (joint 2 alone) on a
                            compliant support, whose twist acceleration is not measured and
                            enters joint 1's equation fully; 0 on a rigid one */
  double m_prior;        /* kg, the controller's belief */
  /* what a run changes */
  struct hs_rls_mem {
    double qf[3], vf[3], af[3];   /* filtered twist, joint angles: value, rate, acceleration */
    double tf[2], tv[2];          /* filtered torque and its rate (the same filter) */
    double m, P;                  /* kg, kg^2 */
    long updates;
    int primed;
  } s;
} hs_rls;

/* From the controller's model (belief: its arm, actuators, payload) at period h (s). */
int hs_rls_init(hs_rls *r, const hs_rls_params *p, const hs_model *belief, double h,
                hs_error *err);
void hs_rls_reset(hs_rls *r);
/* One sample: the column top's twist phi (rad; the controller's estimate, 0 on a rigid
 * support), joint angles theta (rad), chamber pressures pa, pb (Pa); update = 0 filters
 * without estimating (a process force acts). */
void hs_rls_sample(hs_rls *r, double phi, const double theta[2], const double pa[2],
                   const double pb[2], int update);
double hs_rls_estimate(const hs_rls *r); /* kg */
long hs_rls_updates(const hs_rls *r);

#ifdef __cplusplus
}
#endif
#endif
