/* SCARA arm on a rotating base: kinematics and Lagrangian dynamics. See arm.h. */
#include "hscara/arm.h"

#include <math.h>
#include <stdio.h>

#include "plant_hot.h"

void hs_arm_params_default(hs_arm_params *p) {
  /* Links of paper 000/001; masses and inertias are estimates (aluminium links as
   * uniform rods), see docs/parameters.md. */
  p->link_length[0] = 0.50;
  p->link_length[1] = 0.49;
  p->link_mass[0] = 2.0;
  p->link_mass[1] = 1.8;
  p->link_cog[0] = 0.25;
  p->link_cog[1] = 0.245;
  p->link_inertia[0] = 2.0 * 0.50 * 0.50 / 12.0;
  p->link_inertia[1] = 1.8 * 0.49 * 0.49 / 12.0;
  /* actuator: 6.9 kg with valve (paper 001 sec. IV), split housing/rotor */
  p->stator_mass[0] = 6.0;
  p->stator_mass[1] = 6.0;
  p->stator_inertia[0] = 6.0 * (2.0 * 0.1143 * 0.1143) / 12.0;
  p->stator_inertia[1] = 6.0 * (2.0 * 0.1143 * 0.1143) / 12.0;
  p->rotor_mass[0] = 0.9;
  p->rotor_mass[1] = 0.9;
  p->rotor_inertia[0] = 0.0025;
  p->rotor_inertia[1] = 0.0025;
  p->ee_mass = 1.0;
  p->payload_mass = 5.0;
  p->base_radius = 0.0;
  p->base_angle = 0.0;
  p->top_inertia = 0.0;
  p->joints = 2;
  p->fixed_theta2 = 0.0;
}

static int check_nonneg(hs_error *err, const char *name, double v) {
  if (!(v >= 0.0 && isfinite(v)))
    return hs_error_set(err, HS_EINVAL, "%s = %g: must be finite and >= 0", name, v);
  return HS_OK;
}

int hs_arm_init(hs_arm *a, const hs_arm_params *p, hs_error *err) {
  static const char *const idx[2] = {"1", "2"};
  char name[64];
  for (int i = 0; i < 2; ++i) {
    if (!(p->link_length[i] > 0.0))
      return hs_error_set(err, HS_EINVAL, "arm.link%s.length_m = %g: must be > 0", idx[i],
                          p->link_length[i]);
#define NONNEG(field, label)                                                                  \
  do {                                                                                        \
    snprintf(name, sizeof name, "arm.link%s." label, idx[i]);                                 \
    int rc_ = check_nonneg(err, name, p->field[i]);                                           \
    if (rc_) return rc_;                                                                      \
  } while (0)
    NONNEG(link_mass, "mass_kg");
    NONNEG(link_inertia, "inertia_kg_m2");
    NONNEG(stator_mass, "stator_mass_kg");
    NONNEG(stator_inertia, "stator_inertia_kg_m2");
    NONNEG(rotor_mass, "rotor_mass_kg");
    NONNEG(rotor_inertia, "rotor_inertia_kg_m2");
#undef NONNEG
  }
  if (check_nonneg(err, "arm.ee_mass_kg", p->ee_mass)) return HS_EINVAL;
  if (check_nonneg(err, "arm.payload_mass_kg", p->payload_mass)) return HS_EINVAL;
  if (check_nonneg(err, "arm.base_radius_m", p->base_radius)) return HS_EINVAL;
  if (check_nonneg(err, "arm.top_inertia_kg_m2", p->top_inertia)) return HS_EINVAL;
  if (p->joints != 1 && p->joints != 2)
    return hs_error_set(err, HS_EINVAL, "arm.joints = %d: must be 1 (joint 2 held rigid) or 2",
                        p->joints);
  if (!(isfinite(p->fixed_theta2) && fabs(p->fixed_theta2) <= 2.0 * HS_PI))
    return hs_error_set(err, HS_EINVAL, "arm.fixed_theta2_rad = %g rad: must be in [-2 pi, 2 pi]",
                        p->fixed_theta2);
  a->p = *p;
  const double a1 = p->link_length[0], a2 = p->link_length[1];
  const double m_tip = p->ee_mass + p->payload_mass;

  /* body 2: link 2 + rotor 2 at B + tip masses at C; pivot B */
  double m2 = p->link_mass[1] + p->rotor_mass[1] + m_tip;
  double s2 = p->link_mass[1] * p->link_cog[1] + m_tip * a2;
  double i2 = p->link_inertia[1] + p->link_mass[1] * p->link_cog[1] * p->link_cog[1] +
              p->rotor_inertia[1] + m_tip * a2 * a2;
  /* body 1: link 1 + rotor 1 at A + stator 2 at B; pivot A */
  double m1 = p->link_mass[0] + p->rotor_mass[0] + p->stator_mass[1];
  double s1 = p->link_mass[0] * p->link_cog[0] + p->stator_mass[1] * a1;
  double i1 = p->link_inertia[0] + p->link_mass[0] * p->link_cog[0] * p->link_cog[0] +
              p->rotor_inertia[0] + p->stator_inertia[1] + p->stator_mass[1] * a1 * a1;
  /* body 0: stator 1 at A + top bracket; pivot O' */
  double r1 = p->base_radius;
  double m0 = p->stator_mass[0];
  double i0 = p->top_inertia + p->stator_inertia[0] + m0 * r1 * r1;

  a->body_mass[0] = m0;
  a->body_mass[1] = m1;
  a->body_mass[2] = m2;
  a->body_inertia[0] = i0;
  a->body_inertia[1] = i1;
  a->body_inertia[2] = i2;
  a->total_mass = m1 + m2;
  a->d[0][0] = r1 * cos(p->base_angle);
  a->d[0][1] = r1 * sin(p->base_angle);
  a->d[1][0] = a1;
  a->d[1][1] = 0.0;
  /* g_j = s_j + m_out(j) d_j, needed for j = 1, 2 only (body 0 is nobody's outboard) */
  a->g[0][0] = a->g[0][1] = 0.0;
  a->g[2][0] = s2;
  a->g[2][1] = 0.0;
  a->g[1][0] = s1 + m2 * a1;
  a->g[1][1] = 0.0;
  a->m_diag[0] = i0 + (m1 + m2) * r1 * r1;
  a->m_diag[1] = i1 + m2 * a1 * a1;
  a->m_diag[2] = i2;
  static const int pi[3] = {0, 0, 1}, pj[3] = {1, 2, 2};
  for (int k = 0; k < 3; ++k) {
    const double *dv = a->d[pi[k]], *gv = a->g[pj[k]];
    a->dg_dot[k] = dv[0] * gv[0] + dv[1] * gv[1];
    a->dg_cross[k] = dv[0] * gv[1] - dv[1] * gv[0];
  }
  a->d0_zero = a->dg_dot[0] == 0.0 && a->dg_cross[0] == 0.0 && a->dg_dot[1] == 0.0 &&
               a->dg_cross[1] == 0.0;
  return HS_OK;
}

/* sin and cos of theta1 and theta1 + theta2, computed once for the FK and its Jacobian
 * (libm's sincos is a large part of a kinematic evaluation's time) */
typedef struct arm_trig {
  double s1, c1, s12, c12;
} arm_trig;

/* sin and cos of x; of +-0 (a rigid column's twist, the base point's phi = 0) without
 * the libm calls: sin(+-0) = +-0 and cos(+-0) = 1 exactly, so the same bits */
static inline void sincos_or_zero(double x, double *s, double *c) {
  if (x == 0.0) {
    *s = x;
    *c = 1.0;
  } else {
    *s = sin(x);
    *c = cos(x);
  }
}

static void arm_trig_of(double theta1, double theta2, arm_trig *tr) {
  tr->s1 = sin(theta1);
  tr->c1 = cos(theta1);
  tr->s12 = sin(theta1 + theta2);
  tr->c12 = cos(theta1 + theta2);
}

static void fk_of(const hs_arm *a, const arm_trig *tr, double p[2]) {
  const double a1 = a->p.link_length[0], a2 = a->p.link_length[1];
  p[0] = a1 * tr->c1 + a2 * tr->c12;
  p[1] = a1 * tr->s1 + a2 * tr->s12;
}

static void jacobian_of(const hs_arm *a, const arm_trig *tr, double J[2][2]) {
  const double a1 = a->p.link_length[0], a2 = a->p.link_length[1];
  J[0][0] = -a1 * tr->s1 - a2 * tr->s12;
  J[0][1] = -a2 * tr->s12;
  J[1][0] = a1 * tr->c1 + a2 * tr->c12;
  J[1][1] = a2 * tr->c12;
}

void hs_arm_fk(const hs_arm *a, double theta1, double theta2, double p[2]) {
  arm_trig tr;
  arm_trig_of(theta1, theta2, &tr);
  fk_of(a, &tr, p);
}

int hs_arm_ik(const hs_arm *a, const double p[2], int elbow, double theta[2]) {
  const double a1 = a->p.link_length[0], a2 = a->p.link_length[1];
  double r2 = p[0] * p[0] + p[1] * p[1];
  double c = (r2 - a1 * a1 - a2 * a2) / (2.0 * a1 * a2);
  /* a point a rounding error outside the boundary is on it */
  if (!(c <= 1.0 + 1e-12 && c >= -1.0 - 1e-12)) return HS_EUNREACHABLE;
  if (c > 1.0) c = 1.0;
  if (c < -1.0) c = -1.0;
  double s = (elbow >= 0 ? 1.0 : -1.0) * sqrt(1.0 - c * c);
  double t2 = atan2(s, c);
  theta[1] = t2;
  theta[0] = atan2(p[1], p[0]) - atan2(a2 * s, a1 + a2 * c);
  return HS_OK;
}

void hs_arm_jacobian(const hs_arm *a, double theta1, double theta2, double J[2][2]) {
  arm_trig tr;
  arm_trig_of(theta1, theta2, &tr);
  jacobian_of(a, &tr, J);
}

void hs_arm_jacobian_sc(const hs_arm *a, double theta1, double theta2, double J[2][2],
                        double sc[4]) {
  arm_trig tr;
  arm_trig_of(theta1, theta2, &tr);
  jacobian_of(a, &tr, J);
  sc[0] = tr.s1;
  sc[1] = tr.c1;
  sc[2] = tr.s12;
  sc[3] = tr.c12;
}

void hs_arm_base_point(const hs_arm *a, double phi, double pA[2]) {
  double c, s;
  sincos_or_zero(phi, &s, &c);
  pA[0] = c * a->d[0][0] - s * a->d[0][1];
  pA[1] = s * a->d[0][0] + c * a->d[0][1];
}

void hs_arm_ee_fixed(const hs_arm *a, const double q[3], const double qd[3], double pos[2],
                     double vel[2]) {
  hs_arm_ee_fixed_fk(a, q, qd, pos, vel, NULL);
}

void hs_arm_ee_fixed_fk(const hs_arm *a, const double q[3], const double qd[3], double pos[2],
                        double vel[2], double fk[2]) {
  double local[2], J[2][2];
  arm_trig tr;
  arm_trig_of(q[1], q[2], &tr);
  fk_of(a, &tr, local);
  if (fk) {
    fk[0] = local[0];
    fk[1] = local[1];
  }
  local[0] += a->d[0][0];
  local[1] += a->d[0][1];
  double c, s;
  sincos_or_zero(q[0], &s, &c);
  pos[0] = c * local[0] - s * local[1];
  pos[1] = s * local[0] + c * local[1];
  if (vel) {
    jacobian_of(a, &tr, J);
    double vl0 = J[0][0] * qd[1] + J[0][1] * qd[2];
    double vl1 = J[1][0] * qd[1] + J[1][1] * qd[2];
    /* d/dt R(phi) x = phidot E R(phi) x + R(phi) xdot, E = rotation by +90 deg */
    vel[0] = -qd[0] * pos[1] + c * vl0 - s * vl1;
    vel[1] = qd[0] * pos[0] + s * vl0 + c * vl1;
  }
}

/* Hot-path functions of hs_plant_deriv are defined inline: see plant.c. */
inline void hs_arm_dynamics(const hs_arm *a, const double q[3], const double qd[3],
                            double M[3][3], double h[3]) {
  hs_arm_dynamics_k(a, q, qd, M, h, 0);
}

double hs_arm_kinetic_energy(const hs_arm *a, const double q[3], const double qd[3]) {
  double M[3][3], h[3];
  hs_arm_dynamics(a, q, qd, M, h);
  double e = 0.0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) e += qd[i] * M[i][j] * qd[j];
  return 0.5 * e;
}

double hs_twist_estimate(const double c_enc[2], const double c_cam[2]) {
  double cross = c_enc[0] * c_cam[1] - c_enc[1] * c_cam[0];
  double dot = c_enc[0] * c_cam[0] + c_enc[1] * c_cam[1];
  return atan2(cross, dot);
}
