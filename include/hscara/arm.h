/* hscara arm: planar two-link SCARA on a (possibly twisting) base, as one serial chain.
 *
 * Generalised coordinates q = (phi, theta1, theta2):
 *   phi     rad  rotation (twist) of the column top about the column axis O'
 *   theta1  rad  joint 1, link 1 relative to the column top (actuator 1)
 *   theta2  rad  joint 2, link 2 relative to link 1 (actuator 2)
 * Joint 1 (point A) sits at distance r1 = base_radius from O', at angle alpha =
 * base_angle measured in the column-top frame, so A = R(phi) r1 (cos alpha, sin alpha).
 * The fixed (task) frame has its origin on the column axis O'; with r1 = 0 it is the
 * frame of joint 1 used in paper 001.
 *
 * Bodies (each a rigid body in the plane, collected from links and point masses):
 *   body 0  column top: actuator 1 stator (mass at A) + extra top inertia
 *   body 1  link 1: link mass at its COG, actuator 1 rotor (at A), actuator 2 stator (at B)
 *   body 2  link 2: link mass at its COG, actuator 2 rotor (at B), end effector + payload (C)
 * Dynamics from the Lagrangian in absolute angles psi = S q (S lower-triangular ones),
 *   M_psi[i][j] = d_i . R(psi_j - psi_i) g_j            (i < j),
 *   M_psi[i][i] = I_i + m_out(i) |d_i|^2,
 *   h_psi[i]    = sum_j dM_psi[i][j]/d(psi_j - psi_i) psidot_j^2,
 * with d_i the vector pivot i -> pivot i+1 and g_j the first mass moment of everything
 * outboard of pivot j, both in body frames; then M = S^T M_psi S and h = S^T h_psi, so
 * M(q) qdd + h(q, qd) = tau. With phi fixed and uniform rods this is exactly paper 001
 * eq. (8)-(9). No gravity acts in the horizontal plane.
 *
 * One joint (joints = 1): theta2 is held at fixed_theta2 (theta2' = 0), so the chain's
 * coordinates are (phi, theta1) and its equations the rows and columns of M and h for
 * them, at theta2 = fixed_theta2 and theta2' = 0: exactly the two-joint chain with joint 2
 * locked (the locking torque is the dropped row's). */
#ifndef HSCARA_ARM_H
#define HSCARA_ARM_H

#include "hscara/common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct hs_arm_params {
  double link_length[2];    /* m, a1 (A->B), a2 (B->C): 0.5, 0.49 */
  double link_mass[2];      /* kg, structure of each link */
  double link_cog[2];       /* m, COG distance from the link's proximal joint, on its axis */
  double link_inertia[2];   /* kg m^2, about the link's own COG */
  double stator_mass[2];    /* kg, actuator housing + valve: 1 at A (column top), 2 at B */
  double stator_inertia[2]; /* kg m^2, about its own axis */
  double rotor_mass[2];     /* kg, vane rotor + shaft: 1 at A on link 1, 2 at B on link 2 */
  double rotor_inertia[2];  /* kg m^2, about the joint axis (0.0025) */
  double ee_mass;           /* kg, end effector / z stage at C */
  double payload_mass;      /* kg, payload at C (5 kg in paper 000) */
  double base_radius;       /* m, r1: column axis O' to joint 1 */
  double base_angle;        /* rad, alpha: direction of O'A in the column-top frame */
  double top_inertia;       /* kg m^2, flange/bracket on the column top about O' */
  int joints;               /* 2: both joints move (default); 1: joint 2 is held rigid at
                               fixed_theta2, everything beyond it part of link 1's load (a
                               one-actuator rig: the plant has no joint-2 states) */
  double fixed_theta2;      /* rad, joint 2's angle with joints = 1 */
} hs_arm_params;

/* Derived, immutable: composite bodies of the chain. */
typedef struct hs_arm {
  hs_arm_params p;
  double body_mass[3];      /* kg */
  double body_inertia[3];   /* kg m^2 about the body's pivot */
  double d[2][2];           /* m, body-frame vector pivot i -> pivot i+1, i = 0, 1 */
  double g[3][2];           /* kg m, first moment of all mass outboard of pivot j, body j
                               frame; j = 1, 2 (g[0] is not needed and left 0) */
  double m_diag[3];         /* kg m^2, constant diagonal of M_psi */
  double dg_dot[3];         /* kg m^2, d_i . g_j for (i,j) = (0,1), (0,2), (1,2) */
  double dg_cross[3];       /* kg m^2, d_i x g_j for the same pairs */
  double total_mass;        /* kg, bodies 1 and 2 */
  int d0_zero;              /* 1 if joint 1 is on the column axis (d_0 = 0: the pairs (0,1)
                               and (0,2) do not couple; hs_arm_dynamics needs no theta1) */
} hs_arm;

void hs_arm_params_default(hs_arm_params *p);
int hs_arm_init(hs_arm *a, const hs_arm_params *p, hs_error *err);

/* Forward kinematics of C relative to joint 1, in the arm's base frame (paper 001
 * eq. (1)-(2)). p: m. */
void hs_arm_fk(const hs_arm *a, double theta1, double theta2, double p[2]);

/* Inverse kinematics (paper 001 eq. (3)-(6)): p relative to joint 1 in the base frame.
 * elbow = +1 gives theta2 >= 0, -1 gives theta2 <= 0. Returns HS_EUNREACHABLE (and
 * leaves theta untouched) when |p| is outside [|a1 - a2|, a1 + a2]. */
int hs_arm_ik(const hs_arm *a, const double p[2], int elbow, double theta[2]);

/* Jacobian dp/dtheta of hs_arm_fk, row-major J[row][col]. */
void hs_arm_jacobian(const hs_arm *a, double theta1, double theta2, double J[2][2]);
/* The same, also giving sc = {sin theta1, cos theta1, sin(theta1 + theta2),
 * cos(theta1 + theta2)}, the values J is made of. */
void hs_arm_jacobian_sc(const hs_arm *a, double theta1, double theta2, double J[2][2],
                        double sc[4]);

/* Position of joint 1 (A) in the fixed frame for a column-top twist phi. */
void hs_arm_base_point(const hs_arm *a, double phi, double pA[2]);

/* End effector C in the fixed frame: pos = A(phi) + R(phi) fk(theta); vel likewise. */
void hs_arm_ee_fixed(const hs_arm *a, const double q[3], const double qd[3], double pos[2],
                     double vel[2]);
/* The same, also giving fk(theta1, theta2) (hs_arm_fk) if fk is not NULL, from the same
 * sines and cosines; vel may be NULL. */
void hs_arm_ee_fixed_fk(const hs_arm *a, const double q[3], const double qd[3], double pos[2],
                        double vel[2], double fk[2]);

/* Mass matrix M (3x3, row-major) and bias h (Coriolis/centripetal) at (q, qd) for the
 * full chain q = (phi, theta1, theta2). The column's own top-node inertia is not in M:
 * the plant adds it to M[0][0]. For a rigid support use the lower-right 2x2 with
 * qd[0] = 0. */
void hs_arm_dynamics(const hs_arm *a, const double q[3], const double qd[3], double M[3][3],
                     double h[3]);

/* Kinetic energy (J) of the chain at (q, qd), arm bodies only. */
double hs_arm_kinetic_energy(const hs_arm *a, const double q[3], const double qd[3]);

/* The twist of the base that turns C into C' about the column axis O' (rad): the signed
 * angle from O'C to O'C', atan2(C x C', C . C'). With C = A0 + fk(theta_enc), the end
 * effector the encoders imply at zero twist, and C' a measurement of it in the fixed frame,
 * this is the twist estimate of paper 000's set-point modification (control.h) and of the
 * camera's correction of the model's estimate (motion.h). */
double hs_twist_estimate(const double c_enc[2], const double c_cam[2]);

#ifdef __cplusplus
}
#endif
#endif
