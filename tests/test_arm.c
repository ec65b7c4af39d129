/* Arm kinematics and dynamics against independent truths:
 *   - paper 001 eq. (8)-(9) (uniform rods m1, m2, tip mass m3, rigid support), written
 *     out here from the paper's text;
 *   - the kinetic energy of every body and point mass, computed from positions that this
 *     file derives from the geometry and differentiated by central differences;
 *   - the Lagrangian bias h_i = sum_jk (dM_ij/dq_k - 1/2 dM_jk/dq_i) qd_j qd_k with dM/dq
 *     from central differences of hs_arm_dynamics' M;
 *   - FK(IK(p)) = p on a workspace grid, Jacobian = finite differences of FK, the EE
 *     velocity in the fixed frame = finite differences of its position. */
#include <math.h>
#include <string.h>

#include "hscara/arm.h"
#include "testutil.h"

/* uniform-rod arm with a tip mass and no actuator masses: the paper 001 configuration */
static void rod_params(hs_arm_params *p, double m1, double m2, double m3) {
  memset(p, 0, sizeof *p);
  p->link_length[0] = 0.5;
  p->link_length[1] = 0.49;
  p->link_mass[0] = m1;
  p->link_mass[1] = m2;
  for (int i = 0; i < 2; ++i) {
    p->link_cog[i] = 0.5 * p->link_length[i];
    p->link_inertia[i] = p->link_mass[i] * p->link_length[i] * p->link_length[i] / 12.0;
  }
  p->ee_mass = 0.4 * m3;
  p->payload_mass = 0.6 * m3;
  p->joints = 2;
}

/* Paper 001 eq. (8)-(9), T = M qdd + V for the uniform-rod SCARA (the paper's own text). */
static void paper001_torques(double m1, double m2, double m3, double a1, double a2,
                             const double th[2], const double thd[2], const double thdd[2],
                             double T[2]) {
  double c2 = cos(th[1]), s2 = sin(th[1]);
  double m11 = (m1 / 3.0 + m2 + m3) * a1 * a1 + (m2 / 3.0 + m3) * a2 * a2 +
               (m2 + 2.0 * m3) * a1 * a2 * c2;
  double m12 = (m2 / 3.0 + m3) * a2 * a2 + (m2 / 2.0 + m3) * a1 * a2 * c2;
  double m22 = (m2 / 3.0 + m3) * a2 * a2;
  T[0] = m11 * thdd[0] + m12 * thdd[1] -
         (m2 + 2.0 * m3) * a1 * a2 * s2 * (thd[0] * thd[1] + 0.5 * thd[1] * thd[1]);
  T[1] = m12 * thdd[0] + m22 * thdd[1] + 0.5 * (m2 + 2.0 * m3) * a1 * a2 * s2 * thd[0] * thd[0];
}

static void test_paper001_eq8_9(void **state) {
  (void)state;
  uint64_t rng = 0x1234abcdULL;
  double worst = 0.0;
  for (int trial = 0; trial < 200; ++trial) {
    double m1 = hs_test_uniform(&rng, 0.5, 5.0), m2 = hs_test_uniform(&rng, 0.5, 5.0);
    double m3 = hs_test_uniform(&rng, 0.0, 15.0);
    hs_arm_params p;
    rod_params(&p, m1, m2, m3);
    hs_arm a;
    assert_int_equal(hs_arm_init(&a, &p, NULL), HS_OK);
    double q[3] = {0.0, hs_test_uniform(&rng, -3.0, 3.0), hs_test_uniform(&rng, -3.0, 3.0)};
    double qd[3] = {0.0, hs_test_uniform(&rng, -10.0, 10.0), hs_test_uniform(&rng, -10.0, 10.0)};
    double qdd[2] = {hs_test_uniform(&rng, -300.0, 300.0), hs_test_uniform(&rng, -300.0, 300.0)};
    double M[3][3], h[3];
    hs_arm_dynamics(&a, q, qd, M, h);
    double T[2];
    paper001_torques(m1, m2, m3, p.link_length[0], p.link_length[1], q + 1, qd + 1, qdd, T);
    double scale = fabs(T[0]) + fabs(T[1]);
    for (int i = 0; i < 2; ++i) {
      double tau = M[i + 1][1] * qdd[0] + M[i + 1][2] * qdd[1] + h[i + 1];
      worst = fmax(worst, fabs(tau - T[i]) / scale);
      assert_rel(tau, T[i], 1e-9, scale);
    }
  }
  print_message("paper 001 eq. (8)-(9): max relative torque error %.3g over 200 states\n", worst);
}

/* A general compliant-support chain: every mass and inertia non-zero, r1 > 0, alpha != 0,
 * COGs not at mid-length. */
static void general_params(hs_arm_params *p) {
  memset(p, 0, sizeof *p);
  p->link_length[0] = 0.5;
  p->link_length[1] = 0.49;
  p->link_mass[0] = 2.1;
  p->link_mass[1] = 1.7;
  p->link_cog[0] = 0.21;
  p->link_cog[1] = 0.29;
  p->link_inertia[0] = 0.051;
  p->link_inertia[1] = 0.033;
  p->stator_mass[0] = 6.0;
  p->stator_mass[1] = 5.5;
  p->stator_inertia[0] = 0.013;
  p->stator_inertia[1] = 0.011;
  p->rotor_mass[0] = 0.9;
  p->rotor_mass[1] = 0.8;
  p->rotor_inertia[0] = 0.0025;
  p->rotor_inertia[1] = 0.0021;
  p->ee_mass = 1.3;
  p->payload_mass = 5.0;
  p->base_radius = 0.23;
  p->base_angle = 0.7;
  p->top_inertia = 0.04;
  p->joints = 2;
}

/* Independent bookkeeping of the chain: positions of every point mass and COG in the
 * fixed frame, and the absolute angle each rotating inertia turns with. */
#define NPTS 8
typedef struct bodies {
  double pos[NPTS][2];
  double mass[NPTS];
  double inertia[NPTS];  /* about the point's own axis */
  int angle_of[NPTS];    /* 0, 1, 2: turns with psi0 = phi, psi1, psi2 */
} bodies;

static void place(const hs_arm_params *p, const double q[3], bodies *b) {
  double psi[3] = {q[0], q[0] + q[1], q[0] + q[1] + q[2]};
  double A[2] = {p->base_radius * cos(psi[0] + p->base_angle),
                 p->base_radius * sin(psi[0] + p->base_angle)};
  double e1[2] = {cos(psi[1]), sin(psi[1])}, e2[2] = {cos(psi[2]), sin(psi[2])};
  double B[2] = {A[0] + p->link_length[0] * e1[0], A[1] + p->link_length[0] * e1[1]};
  double C[2] = {B[0] + p->link_length[1] * e2[0], B[1] + p->link_length[1] * e2[1]};
  double G1[2] = {A[0] + p->link_cog[0] * e1[0], A[1] + p->link_cog[0] * e1[1]};
  double G2[2] = {B[0] + p->link_cog[1] * e2[0], B[1] + p->link_cog[1] * e2[1]};
  const double *pt[NPTS] = {A, A, A, G1, B, B, G2, C};
  double m[NPTS] = {p->stator_mass[0], 0.0, p->rotor_mass[0], p->link_mass[0],
                    p->stator_mass[1], p->rotor_mass[1], p->link_mass[1],
                    p->ee_mass + p->payload_mass};
  /* index 1: the top bracket, an inertia about O' turning with phi (its mass does not
   * matter: it sits on the axis) */
  double I[NPTS] = {p->stator_inertia[0], p->top_inertia, p->rotor_inertia[0], p->link_inertia[0],
                    p->stator_inertia[1], p->rotor_inertia[1], p->link_inertia[1], 0.0};
  int ang[NPTS] = {0, 0, 1, 1, 1, 2, 2, 2};
  for (int k = 0; k < NPTS; ++k) {
    b->pos[k][0] = pt[k][0];
    b->pos[k][1] = pt[k][1];
    b->mass[k] = m[k];
    b->inertia[k] = I[k];
    b->angle_of[k] = ang[k];
  }
}

/* point velocities by central differences along q + s qd, Richardson-extrapolated
 * (4 D(eps/2) - D(eps)) / 3 to fourth order */
static void fd_velocities(const hs_arm_params *p, const double q[3], const double qd[3],
                          double eps, double v[NPTS][2]) {
  double qp[3], qm[3];
  for (int i = 0; i < 3; ++i) {
    qp[i] = q[i] + eps * qd[i];
    qm[i] = q[i] - eps * qd[i];
  }
  bodies bp, bm;
  place(p, qp, &bp);
  place(p, qm, &bm);
  for (int k = 0; k < NPTS; ++k)
    for (int c = 0; c < 2; ++c) v[k][c] = (bp.pos[k][c] - bm.pos[k][c]) / (2.0 * eps);
}

/* T = sum 1/2 m |v|^2 + 1/2 I psidot^2 over every point mass and rotating inertia */
static double kinetic_energy_fd(const hs_arm_params *p, const double q[3], const double qd[3]) {
  const double eps = 1e-4;
  double v1[NPTS][2], v2[NPTS][2];
  fd_velocities(p, q, qd, eps, v1);
  fd_velocities(p, q, qd, 0.5 * eps, v2);
  bodies b;
  place(p, q, &b);
  double psid[3] = {qd[0], qd[0] + qd[1], qd[0] + qd[1] + qd[2]};
  double e = 0.0;
  for (int k = 0; k < NPTS; ++k) {
    double vx = (4.0 * v2[k][0] - v1[k][0]) / 3.0, vy = (4.0 * v2[k][1] - v1[k][1]) / 3.0;
    double w = psid[b.angle_of[k]];
    e += 0.5 * b.mass[k] * (vx * vx + vy * vy) + 0.5 * b.inertia[k] * w * w;
  }
  return e;
}

static void test_kinetic_energy_second_method(void **state) {
  (void)state;
  hs_arm_params p;
  general_params(&p);
  hs_arm a;
  assert_int_equal(hs_arm_init(&a, &p, NULL), HS_OK);
  uint64_t rng = 0x9e3779b97f4a7c15ULL;
  double worst = 0.0;
  for (int trial = 0; trial < 200; ++trial) {
    double q[3], qd[3];
    for (int i = 0; i < 3; ++i) {
      q[i] = hs_test_uniform(&rng, -3.0, 3.0);
      qd[i] = hs_test_uniform(&rng, -8.0, 8.0);
    }
    double M[3][3], h[3];
    hs_arm_dynamics(&a, q, qd, M, h);
    double e = 0.0;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) e += 0.5 * qd[i] * M[i][j] * qd[j];
    double e_ref = kinetic_energy_fd(&p, q, qd);
    worst = fmax(worst, fabs(e - e_ref) / e_ref);
    assert_rel(e, e_ref, 1e-9, 1e-12);
    assert_rel(hs_arm_kinetic_energy(&a, q, qd), e_ref, 1e-9, 1e-12);
    /* M is symmetric */
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < i; ++j) assert_rel(M[i][j], M[j][i], 1e-14, 1.0);
  }
  print_message("kinetic energy vs body velocities: max relative error %.3g\n", worst);
}

static void test_bias_is_lagrangian_coriolis(void **state) {
  (void)state;
  hs_arm_params p;
  general_params(&p);
  hs_arm a;
  assert_int_equal(hs_arm_init(&a, &p, NULL), HS_OK);
  uint64_t rng = 0x2545F4914F6CDD1DULL;
  const double dq = 1e-6;
  double worst = 0.0;
  for (int trial = 0; trial < 200; ++trial) {
    double q[3], qd[3], zero[3] = {0, 0, 0};
    for (int i = 0; i < 3; ++i) {
      q[i] = hs_test_uniform(&rng, -3.0, 3.0);
      qd[i] = hs_test_uniform(&rng, -8.0, 8.0);
    }
    double dM[3][3][3]; /* dM[k][i][j] = dM_ij / dq_k */
    for (int k = 0; k < 3; ++k) {
      double qp[3] = {q[0], q[1], q[2]}, qm[3] = {q[0], q[1], q[2]};
      qp[k] += dq;
      qm[k] -= dq;
      double Mp[3][3], Mm[3][3], hh[3];
      hs_arm_dynamics(&a, qp, zero, Mp, hh);
      hs_arm_dynamics(&a, qm, zero, Mm, hh);
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) dM[k][i][j] = (Mp[i][j] - Mm[i][j]) / (2.0 * dq);
    }
    double M[3][3], h[3];
    hs_arm_dynamics(&a, q, qd, M, h);
    double scale = 0.0;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) scale += fabs(M[i][j]) * fabs(qd[i] * qd[j]);
    for (int i = 0; i < 3; ++i) {
      double hl = 0.0;
      for (int j = 0; j < 3; ++j)
        for (int k = 0; k < 3; ++k) hl += (dM[k][i][j] - 0.5 * dM[i][j][k]) * qd[j] * qd[k];
      worst = fmax(worst, fabs(h[i] - hl) / scale);
      assert_rel(h[i], hl, 1e-7, scale);
    }
    /* no bias at rest */
    double h0[3];
    hs_arm_dynamics(&a, q, zero, M, h0);
    for (int i = 0; i < 3; ++i) assert_rel(h0[i], 0.0, 1e-15, scale);
  }
  print_message("bias vs Lagrangian Coriolis from dM/dq: max relative error %.3g\n", worst);
}

static void test_fk_ik_roundtrip(void **state) {
  (void)state;
  hs_arm_params p;
  general_params(&p);
  hs_arm a;
  assert_int_equal(hs_arm_init(&a, &p, NULL), HS_OK);
  const double a1 = p.link_length[0], a2 = p.link_length[1];
  const double rmin = fabs(a1 - a2), rmax = a1 + a2;
  int n = 0;
  for (int ir = 0; ir <= 40; ++ir) {
    double r = rmin + (rmax - rmin) * (0.001 + 0.998 * ir / 40.0);
    for (int ia = 0; ia < 72; ++ia) {
      double ang = -HS_PI + 2.0 * HS_PI * ia / 72.0;
      double pt[2] = {r * cos(ang), r * sin(ang)};
      for (int elbow = -1; elbow <= 1; elbow += 2) {
        double th[2], back[2];
        assert_int_equal(hs_arm_ik(&a, pt, elbow, th), HS_OK);
        /* the requested branch */
        assert_true(elbow > 0 ? th[1] >= 0.0 : th[1] <= 0.0);
        hs_arm_fk(&a, th[0], th[1], back);
        assert_rel(back[0], pt[0], 1e-12, 1.0);
        assert_rel(back[1], pt[1], 1e-12, 1.0);
        ++n;
      }
    }
  }
  assert_int_equal(n, 41 * 72 * 2);
  /* paper 001 eq. (1)-(2) directly at one configuration */
  double pp[2];
  hs_arm_fk(&a, 0.3, 1.1, pp);
  assert_rel(pp[0], a1 * cos(0.3) + a2 * cos(1.4), 1e-15, 1.0);
  assert_rel(pp[1], a1 * sin(0.3) + a2 * sin(1.4), 1e-15, 1.0);
}

static void test_ik_unreachable(void **state) {
  (void)state;
  hs_arm_params p;
  general_params(&p);
  hs_arm a;
  assert_int_equal(hs_arm_init(&a, &p, NULL), HS_OK);
  const double rmax = p.link_length[0] + p.link_length[1];
  const double rmin = fabs(p.link_length[0] - p.link_length[1]);
  double far[2] = {0.8 * rmax, 0.7 * rmax}; /* |p| = 1.06 rmax */
  double near[2] = {0.3 * rmin, -0.2 * rmin};
  double beyond[2] = {rmax * (1.0 + 1e-6), 0.0};
  const double *pts[3] = {far, near, beyond};
  for (int k = 0; k < 3; ++k)
    for (int elbow = -1; elbow <= 1; elbow += 2) {
      double th[2] = {123.0, -456.0};
      assert_int_equal(hs_arm_ik(&a, pts[k], elbow, th), HS_EUNREACHABLE);
      assert_true(th[0] == 123.0 && th[1] == -456.0); /* left untouched */
    }
  /* the fully stretched arm is on the boundary and reachable */
  double edge[2] = {0.0, rmax}, th[2], back[2];
  assert_int_equal(hs_arm_ik(&a, edge, 1, th), HS_OK);
  hs_arm_fk(&a, th[0], th[1], back);
  assert_rel(back[1], rmax, 1e-12, 1.0);
}

static void test_jacobian_fd(void **state) {
  (void)state;
  hs_arm_params p;
  general_params(&p);
  hs_arm a;
  assert_int_equal(hs_arm_init(&a, &p, NULL), HS_OK);
  uint64_t rng = 77;
  const double d = 1e-6;
  for (int trial = 0; trial < 100; ++trial) {
    double t1 = hs_test_uniform(&rng, -3.0, 3.0), t2 = hs_test_uniform(&rng, -3.0, 3.0);
    double J[2][2];
    hs_arm_jacobian(&a, t1, t2, J);
    double pp[2], pm[2];
    for (int c = 0; c < 2; ++c) {
      hs_arm_fk(&a, t1 + (c == 0 ? d : 0.0), t2 + (c == 1 ? d : 0.0), pp);
      hs_arm_fk(&a, t1 - (c == 0 ? d : 0.0), t2 - (c == 1 ? d : 0.0), pm);
      for (int r = 0; r < 2; ++r) assert_rel(J[r][c], (pp[r] - pm[r]) / (2.0 * d), 1e-8, 1.0);
    }
  }
}

static void test_ee_fixed_velocity_fd(void **state) {
  (void)state;
  hs_arm_params p;
  general_params(&p);
  hs_arm a;
  assert_int_equal(hs_arm_init(&a, &p, NULL), HS_OK);
  uint64_t rng = 4242;
  const double d = 1e-6;
  for (int trial = 0; trial < 100; ++trial) {
    double q[3], qd[3], qp[3], qm[3];
    for (int i = 0; i < 3; ++i) {
      q[i] = hs_test_uniform(&rng, -3.0, 3.0);
      qd[i] = hs_test_uniform(&rng, -5.0, 5.0);
      qp[i] = q[i] + d * qd[i];
      qm[i] = q[i] - d * qd[i];
    }
    double pos[2], vel[2], pp[2], pm[2];
    hs_arm_ee_fixed(&a, q, qd, pos, vel);
    hs_arm_ee_fixed(&a, qp, qd, pp, NULL);
    hs_arm_ee_fixed(&a, qm, qd, pm, NULL);
    double vscale = fabs(vel[0]) + fabs(vel[1]);
    for (int r = 0; r < 2; ++r) assert_rel(vel[r], (pp[r] - pm[r]) / (2.0 * d), 1e-8, vscale);
    /* position: the end effector point of the independent geometry (index 7 = C) */
    bodies b;
    place(&p, q, &b);
    assert_rel(pos[0], b.pos[7][0], 1e-13, 1.0);
    assert_rel(pos[1], b.pos[7][1], 1e-13, 1.0);
    /* joint 1 in the fixed frame (index 0 = A) */
    double pA[2];
    hs_arm_base_point(&a, q[0], pA);
    assert_rel(pA[0], b.pos[0][0], 1e-13, 1.0);
    assert_rel(pA[1], b.pos[0][1], 1e-13, 1.0);
  }
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_paper001_eq8_9),
      cmocka_unit_test(test_kinetic_energy_second_method),
      cmocka_unit_test(test_bias_is_lagrangian_coriolis),
      cmocka_unit_test(test_fk_ik_roundtrip),
      cmocka_unit_test(test_ik_unreachable),
      cmocka_unit_test(test_jacobian_fd),
      cmocka_unit_test(test_ee_fixed_velocity_fd),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
