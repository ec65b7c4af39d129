/* The plant derivative (hs_plant_deriv, with its constants derived once at model creation,
 * each square root and sine evaluated once) against a plain evaluation of the equations
 * of docs/model.md written here from the parameters (issue 22 item 2), at random states:
 * the rig (one joint, rigid support), the arm (two joints, rigid support) and the arm on
 * the modal column. The reference takes every constant from the parameters (the land
 * coefficient, the orifice's laminar branch, the air term, the spool's coefficients), the
 * chain's mass matrix as S^T M_psi S with R(psi_j - psi_i) from each relative angle's own
 * cosine and sine, the bias from dM_psi/d(delta), and solves the whole system, column
 * modes included (their full coupled mass matrix, no Schur complement), by Gaussian
 * elimination. Of the model it reads only the chain's body data (d_i, g_j, the diagonal
 * of M_psi: tests/test_arm.c checks them against paper 001 eq. (8)-(9)) and the column's
 * modal integrals (tests/test_column_modal.c). Agreement: within 1e-12 of each state's
 * scale (the magnitude of the terms its rate sums). Each of these plants takes a
 * specialised form of the derivative (hs_model.deriv_form); the general form must give
 * the same bits at every state. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "hscara/hscara.h"
#include "testutil.h"

#define NMAX 16 /* chain coordinates + column modes */

static double orifice(double k, double dp, double ptr) {
  if (fabs(dp) >= ptr) return k * (dp > 0.0 ? 1.0 : -1.0) * sqrt(fabs(dp));
  const double s = dp / ptr;
  return k * sqrt(ptr) * (5.0 * s - s * s * s) / 4.0;
}

/* beta_e(p), docs/model.md "Effective bulk modulus and cavitation" */
static double bulk(const hs_fluid_params *f, double p) {
  const double pe = p >= 1.0 ? p : 1.0 / (2.0 - p);
  const double R0 = f->air_fraction / (1.0 - f->air_fraction), n = f->polytropic_index;
  const double R = R0 * pow(f->air_ref_pressure / pe, 1.0 / n);
  const double ps = HS_P_ATM, x = HS_FLUID_AIR_RELEASE;
  double G = 0.0, dG = 0.0;
  if (pe < ps) {
    G = x * pow(ps - pe, 3) / (ps * ps * pe);
    dG = x * (-3.0 * pow(ps - pe, 2) * pe - pow(ps - pe, 3)) / (ps * ps * pe * pe);
  }
  return (1.0 + R + G) / (1.0 / f->bulk_modulus + R / (n * pe) - dG);
}

/* Gaussian elimination with partial pivoting: A z = b, n unknowns, b overwritten */
static void gauss(double A[NMAX][NMAX], double *b, int n) {
  for (int c = 0; c < n; ++c) {
    int piv = c;
    for (int r = c + 1; r < n; ++r)
      if (fabs(A[r][c]) > fabs(A[piv][c])) piv = r;
    for (int k = 0; k < n; ++k) {
      double t = A[c][k];
      A[c][k] = A[piv][k];
      A[piv][k] = t;
    }
    double t = b[c];
    b[c] = b[piv];
    b[piv] = t;
    for (int r = c + 1; r < n; ++r) {
      const double f = A[r][c] / A[c][c];
      for (int k = c; k < n; ++k) A[r][k] -= f * A[c][k];
      b[r] -= f * b[c];
    }
  }
  for (int c = n - 1; c >= 0; --c) {
    for (int k = c + 1; k < n; ++k) b[c] -= A[c][k] * b[k];
    b[c] /= A[c][c];
  }
}

/* The reference derivative and, per state, the scale of the terms summed into it. */
static void reference(const hs_model *m, const double *x, const double *u, double *xd,
                      double *scale) {
  const hs_plant_params *P = &m->params;
  const double ps = P->supply_pressure + HS_P_ATM, pt = P->tank_pressure + HS_P_ATM;
  double q[3] = {0.0, 0.0, P->arm.fixed_theta2}, qd[3] = {0.0, 0.0, 0.0}, tau[3] = {0, 0, 0};
  double tau_scale[3] = {0, 0, 0};
  const int o = m->compliant ? 1 : 0;
  if (m->compliant) {
    q[0] = x[m->off_q];
    qd[0] = x[m->off_qd];
  }
  for (int i = 0; i < m->njoints; ++i) {
    q[1 + i] = x[m->off_q + o + i];
    qd[1 + i] = x[m->off_qd + o + i];
  }
  for (int i = 0; i < m->njoints; ++i) {
    const hs_valve_params *V = &P->valve[i];
    const hs_actuator_params *A = &P->actuator[i];
    const double *xv = x + m->off_valve[i];
    double *dv = xd + m->off_valve[i], *sv = scale + m->off_valve[i];
    const hs_valve *vm = &m->valve[i];
    /* coil: L di/dt = u - R i (voltage-driven, the default) */
    const double ulim = vm->command_max, ui = fmin(fmax(u[i], -ulim), ulim);
    const double cur = xv[vm->off_coil];
    dv[vm->off_coil] = (ui - V->coil_resistance * cur) / V->coil_inductance;
    sv[vm->off_coil] = (fabs(ui) + fabs(V->coil_resistance * cur)) / V->coil_inductance;
    /* spool: x'' = wn^2 (i/i_rated - x) - 2 zeta wn x' */
    const double xs = xv[vm->off_spool], xsd = xv[vm->off_spool_rate];
    dv[vm->off_spool] = xsd;
    sv[vm->off_spool] = fabs(xsd);
    const double wn = V->spool_wn, z = V->spool_zeta;
    dv[vm->off_spool_rate] = wn * wn * (cur / V->rated_current - xs) - 2.0 * z * wn * xsd;
    sv[vm->off_spool_rate] =
        wn * wn * (fabs(cur / V->rated_current) + fabs(xs)) + 2.0 * z * wn * fabs(xsd);
    /* lands, critically lapped (underlap 0) */
    const double kl = V->rated_flow / sqrt(V->rated_dp / 2.0), xc = fmin(fmax(xs, -1.0), 1.0);
    const double pa = x[m->off_pa[i]], pb = x[m->off_pb[i]];
    const double op = fmax(0.0, V->underlap + xc), on = fmax(0.0, V->underlap - xc);
    const double qa = kl * op * orifice(1.0, ps - pa, V->transition_dp) -
                      kl * on * orifice(1.0, pa - pt, V->transition_dp);
    const double qb = -kl * op * orifice(1.0, pb - pt, V->transition_dp) +
                      kl * on * orifice(1.0, ps - pb, V->transition_dp);
    /* actuator */
    const double th = q[1 + i], om = qd[1 + i], D = A->displacement;
    const double va = fmax(A->dead_volume + D * (th - A->angle_min), 1e-3 * A->dead_volume);
    const double vb = fmax(A->dead_volume + D * (A->angle_max - th), 1e-3 * A->dead_volume);
    const double kleak = P->fluid.discharge_coeff * A->leak_area * sqrt(2.0 / P->fluid.density);
    const double qL = A->leak_laminar * (pa - pb) +
                      (kleak > 0.0 ? orifice(kleak, pa - pb, A->leak_transition_dp) : 0.0);
    const double ba = bulk(&P->fluid, pa), bb = bulk(&P->fluid, pb);
    xd[m->off_pa[i]] = ba / va * (qa - D * om - qL);
    scale[m->off_pa[i]] = ba / va * (fabs(qa) + fabs(D * om) + fabs(qL));
    xd[m->off_pb[i]] = bb / vb * (qb + D * om + qL);
    scale[m->off_pb[i]] = bb / vb * (fabs(qb) + fabs(D * om) + fabs(qL));
    double tstop = 0.0;
    if (th > A->angle_max)
      tstop = fmin(0.0, -A->stop_stiffness * (th - A->angle_max) - A->stop_damping * om);
    else if (th < A->angle_min)
      tstop = fmax(0.0, A->stop_stiffness * (A->angle_min - th) - A->stop_damping * om);
    /* T_friction = sigma omega + [Tc + (Ts - Tc) exp(-(omega/w_s)^2)] tanh(omega/w_reg) */
    double tf = A->viscous * om;
    if (A->coulomb > 0.0 || A->stiction > 0.0) {
      const double lev = A->coulomb + (A->stiction > A->coulomb
                                           ? (A->stiction - A->coulomb) *
                                                 exp(-pow(om / A->stribeck_speed, 2))
                                           : 0.0);
      tf += lev * tanh(om / A->friction_reg_speed);
    }
    tau[1 + i] = D * (pa - pb) - tf + tstop;
    tau_scale[1 + i] = fabs(D * pa) + fabs(D * pb) + fabs(tf) + fabs(tstop);
  }
  /* chain: M_psi[i][j] = d_i . R(psi_j - psi_i) g_j, M = S^T M_psi S, h = S^T h_psi */
  const hs_arm *arm = &m->arm;
  const double psi[3] = {q[0], q[0] + q[1], q[0] + q[1] + q[2]};
  const double w[3] = {qd[0], qd[0] + qd[1], qd[0] + qd[1] + qd[2]};
  double Mp[3][3], dMp[3][3];
  for (int i = 0; i < 3; ++i) {
    Mp[i][i] = arm->m_diag[i];
    dMp[i][i] = 0.0;
    for (int j = i + 1; j < 3; ++j) {
      const double dl = psi[j] - psi[i], c = cos(dl), s = sin(dl);
      const double *di = arm->d[i], *gj = arm->g[j];
      /* R(dl) g = (c g0 - s g1, s g0 + c g1) */
      Mp[i][j] = Mp[j][i] = di[0] * (c * gj[0] - s * gj[1]) + di[1] * (s * gj[0] + c * gj[1]);
      dMp[i][j] = di[0] * (-s * gj[0] - c * gj[1]) + di[1] * (c * gj[0] - s * gj[1]);
      dMp[j][i] = -dMp[i][j]; /* d/d(psi_i - psi_j) */
    }
  }
  double hp[3];
  for (int i = 0; i < 3; ++i) {
    hp[i] = 0.0;
    for (int j = 0; j < 3; ++j)
      if (j != i) hp[i] += dMp[i][j] * w[j] * w[j];
  }
  double Mc[3][3], hc[3];
  for (int a = 0; a < 3; ++a) {
    hc[a] = 0.0;
    for (int i = a; i < 3; ++i) hc[a] += hp[i];
    for (int b = 0; b < 3; ++b) {
      Mc[a][b] = 0.0;
      for (int i = a; i < 3; ++i)
        for (int j = b; j < 3; ++j) Mc[a][b] += Mp[i][j];
    }
  }
  /* the system's coordinates: phi (compliant), the joints that move, the column modes */
  const hs_column *col = &m->column;
  const int nm = m->compliant ? m->n_col_interior : 0;
  int idx[3], nc = 0;
  if (m->compliant) idx[nc++] = 0;
  for (int i = 0; i < m->njoints; ++i) idx[nc++] = 1 + i;
  const int n = nc + nm;
  double A[NMAX][NMAX], b[NMAX], bs[NMAX], bs_f[NMAX];
  memset(A, 0, sizeof A);
  if (m->compliant) {
    const double phi = q[0], dphi = qd[0];
    tau[0] = -col->k_static * phi - col->c_static * dphi;
    tau_scale[0] = fabs(col->k_static * phi) + fabs(col->c_static * dphi);
  }
  for (int r = 0; r < nc; ++r) {
    for (int c = 0; c < nc; ++c) A[r][c] = Mc[idx[r]][idx[c]];
    b[r] = tau[idx[r]] - hc[idx[r]];
    bs[r] = tau_scale[idx[r]] + fabs(hc[idx[r]]);
  }
  if (m->compliant) A[0][0] += nm > 0 ? col->j_static : col->j_top;
  for (int k = 0; k < nm; ++k) {
    const double eta = x[m->off_col_phi + k], deta = x[m->off_col_omega + k];
    const double mn = col->mode_mass[k], wn = col->mode_w[k];
    const double cn = 2.0 * col->mode_zeta[k] * mn * wn;
    A[nc + k][nc + k] = mn;
    A[0][nc + k] = A[nc + k][0] = col->mode_coupling[k];
    b[nc + k] = -mn * wn * wn * eta - cn * deta;
    bs[nc + k] = bs_f[k] = fabs(mn * wn * wn * eta) + fabs(cn * deta);
    xd[m->off_col_phi + k] = deta;
    scale[m->off_col_phi + k] = fabs(deta);
  }
  /* the accelerations' scale: the solve applied to the forces' magnitudes */
  double Acopy[NMAX][NMAX];
  memcpy(Acopy, A, sizeof A);
  gauss(A, b, n);
  gauss(Acopy, bs, n);
  for (int r = 0; r < nc; ++r) {
    xd[m->off_q + r] = x[m->off_qd + r];
    scale[m->off_q + r] = fabs(x[m->off_qd + r]);
    xd[m->off_qd + r] = b[r];
    scale[m->off_qd + r] = fabs(bs[r]) + fabs(b[r]);
  }
  /* a mode's acceleration is the difference (f_n - M_bn phi'')/m_n of its force and its
   * share of the top's: its scale is theirs */
  for (int k = 0; k < nm; ++k) {
    xd[m->off_col_omega + k] = b[nc + k];
    scale[m->off_col_omega + k] = fabs(bs[nc + k]) + fabs(b[nc + k]) +
                                  (bs_f[k] + fabs(col->mode_coupling[k] * b[0])) /
                                      col->mode_mass[k];
  }
}

static void random_state(const hs_model *m, uint64_t *rng, double *x, double u[2]) {
  const double th0[2] = {0.2, 60.0 * HS_DEG};
  hs_model_rest_state(m, th0, x);
  const int o = m->compliant ? 1 : 0;
  if (m->compliant) {
    x[m->off_q] = hs_test_uniform(rng, -0.15, 0.15);
    x[m->off_qd] = hs_test_uniform(rng, -2.0, 2.0);
  }
  for (int i = 0; i < m->njoints; ++i) {
    const hs_actuator_params *A = &m->params.actuator[i];
    /* inside the stops mostly, sometimes a little beyond one */
    x[m->off_q + o + i] = hs_test_uniform(rng, A->angle_min - 0.02, A->angle_max + 0.02);
    x[m->off_qd + o + i] = hs_test_uniform(rng, -3.0, 3.0);
    /* from cavitation (below 1 atm) to above supply */
    x[m->off_pa[i]] = hs_test_uniform(rng, 2e4, 22e6);
    x[m->off_pb[i]] = hs_test_uniform(rng, 2e4, 22e6);
    const hs_valve *v = &m->valve[i];
    double *xv = x + m->off_valve[i];
    xv[v->off_coil] = hs_test_uniform(rng, -0.06, 0.06);
    xv[v->off_spool] = hs_test_uniform(rng, -1.3, 1.3);
    xv[v->off_spool_rate] = hs_test_uniform(rng, -800.0, 800.0);
    /* near zero lands too: the laminar branch of the orifice law */
    if (hs_test_uniform(rng, 0.0, 1.0) < 0.2) x[m->off_pa[i]] = m->p_supply - 5e4;
  }
  for (int k = 0; k < (m->compliant ? m->n_col_interior : 0); ++k) {
    x[m->off_col_phi + k] = hs_test_uniform(rng, -1e-3, 1e-3);
    x[m->off_col_omega + k] = hs_test_uniform(rng, -1.0, 1.0);
  }
  u[0] = hs_test_uniform(rng, -4.0, 4.0);
  u[1] = hs_test_uniform(rng, -4.0, 4.0);
}

/* The specialised forms of hs_plant_deriv (hs_model.deriv_form, decided at create) are
 * the general form's arithmetic with the configuration fixed: the same bits. */
static void check_form_bits(const hs_model *m, const double *x, const double *u,
                            const double *xd) {
  hs_model g = *m;
  g.deriv_form = 0; /* the general form */
  double xg[64];
  hs_plant_out o1, o2;
  assert_int_equal(hs_plant_deriv(&g, 0.0, x, u, xg, &o2), 0);
  assert_memory_equal(xd, xg, sizeof(double) * (size_t)m->nx);
  assert_int_equal(hs_plant_deriv(m, 0.0, x, u, xg, &o1), 0);
  assert_memory_equal(xd, xg, sizeof(double) * (size_t)m->nx);
  /* the joint a one-joint plant lacks reads NaN in both: compare the joints it has */
  for (int i = 0; i < m->njoints; ++i) {
    assert_memory_equal(&o1.qa[i], &o2.qa[i], sizeof(double));
    assert_memory_equal(&o1.qb[i], &o2.qb[i], sizeof(double));
    assert_memory_equal(&o1.torque_joint[i], &o2.torque_joint[i], sizeof(double));
    assert_memory_equal(&o1.current[i], &o2.current[i], sizeof(double));
  }
  assert_memory_equal(o1.qdd, o2.qdd, sizeof o1.qdd);
  assert_memory_equal(&o1.column_torque, &o2.column_torque, sizeof(double));
  /* the supply flow the run loop's first stage hands to the hydraulic monitor is
   * hs_model_supply's (which sums hs_valve_supply_flow over the valves), in every form,
   * with the same derivative */
  double qm, qd_spec, qd_gen;
  hs_model_supply(m, x, &qm);
  assert_int_equal(hs_plant_deriv_supply(m, 0.0, x, u, xg, &qd_spec), 0);
  assert_memory_equal(xd, xg, sizeof(double) * (size_t)m->nx);
  assert_int_equal(hs_plant_deriv_supply(&g, 0.0, x, u, xg, &qd_gen), 0);
  assert_memory_equal(&qm, &qd_spec, sizeof qm);
  assert_memory_equal(&qm, &qd_gen, sizeof qm);
}

static void check_preset(const char *name, int joints, int column_model, int expect_nx) {
  hs_experiment_params ep;
  assert_int_equal(hs_experiment_preset(name, &ep), HS_OK);
  ep.plant.arm.joints = joints;
  ep.plant.column.model = column_model;
  hs_model *m = NULL;
  hs_error err = {0};
  assert_int_equal(hs_model_create(&ep.plant, &m, &err), HS_OK);
  if (expect_nx > 0) assert_int_equal(m->nx, expect_nx);
  /* the reference covers what these plants have: an ideal supply, no relief valve, no
   * end-effector force */
  assert_true(m->off_supply < 0);
  assert_true(m->params.actuator[0].relief_crack_dp == 0.0);
  assert_int_equal(m->load.count, 0);
  assert_int_equal(m->compliant, column_model != HS_COLUMN_RIGID);
  assert_true(m->nx <= 64);
  /* each of these plants has a specialised form of the derivative */
  assert_int_not_equal(m->deriv_form, 0);
  uint64_t rng = 0x9e3779b97f4a7c15u;
  double x[64], u[2], xd[64], xr[64], sc[64], worst = 0.0;
  int worst_i = -1;
  for (int trial = 0; trial < 2000; ++trial) {
    random_state(m, &rng, x, u);
    assert_int_equal(hs_plant_deriv(m, 0.0, x, u, xd, NULL), 0);
    check_form_bits(m, x, u, xd);
    reference(m, x, u, xr, sc);
    for (int i = 0; i < m->nx; ++i) {
      const double e = fabs(xd[i] - xr[i]) / (sc[i] + fabs(xr[i]) + 1e-300);
      if (!(e <= 1e-12)) print_error("%s trial %d state %s: derivative %.17g, reference %.17g, "
                                     "scale %.3g\n", name, trial, m->states[i].name, xd[i], xr[i], sc[i]);
      assert_true(e <= 1e-12);
      if (e > worst) {
        worst = e;
        worst_i = i;
      }
    }
  }
  print_message("%s (%d joints, %d states): worst relative difference %.3g (%s)\n", name,
                joints, m->nx, worst, worst_i >= 0 ? m->states[worst_i].name : "-");
  hs_model_free(&m);
}

/* The supply flow of hs_plant_deriv_supply on plants the reference does not cover:
 * underlapped valves (the lands' general path) and the power unit (its node's flow): the
 * bits of hs_model_supply at random states. */
static void test_supply_flow_general(void **state) {
  (void)state;
  for (int variant = 0; variant < 2; ++variant) {
    hs_experiment_params ep;
    assert_int_equal(hs_experiment_preset(variant ? "line-full" : "rig-p2", &ep), HS_OK);
    ep.plant.valve[0].underlap = ep.plant.valve[1].underlap = 0.02;
    ep.plant.power_unit.enabled = variant;
    hs_model *m = NULL;
    hs_error err = {0};
    assert_int_equal(hs_model_create(&ep.plant, &m, &err), HS_OK);
    assert_true(variant ? m->off_supply >= 0 : m->off_supply < 0);
    assert_true(m->nx <= 64);
    uint64_t rng = 0x243f6a8885a308d3u;
    double x[64], u[2], xd[64], xs[64];
    for (int trial = 0; trial < 500; ++trial) {
      random_state(m, &rng, x, u);
      double qm, qd;
      hs_model_supply(m, x, &qm);
      assert_int_equal(hs_plant_deriv(m, 0.0, x, u, xd, NULL), 0);
      assert_int_equal(hs_plant_deriv_supply(m, 0.0, x, u, xs, &qd), 0);
      assert_memory_equal(xd, xs, sizeof(double) * (size_t)m->nx);
      assert_memory_equal(&qm, &qd, sizeof qm);
    }
    hs_model_free(&m);
  }
}

static void test_rig(void **state) {
  (void)state;
  check_preset("rig-p2", 1, HS_COLUMN_RIGID, 7);
}

static void test_arm_rigid(void **state) {
  (void)state;
  check_preset("arm-step", 2, HS_COLUMN_RIGID, 14);
}

static void test_arm_modal_column(void **state) {
  (void)state;
  check_preset("line-full", 2, HS_COLUMN_MODAL, -1);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_rig), cmocka_unit_test(test_supply_flow_general),
      cmocka_unit_test(test_arm_rigid),
      cmocka_unit_test(test_arm_modal_column),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
