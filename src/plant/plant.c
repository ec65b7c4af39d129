/* Plant assembly: parameters -> model, state layout, the staged derivative. */
#include "hscara/plant.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "plant_hot.h"

void hs_plant_params_default(hs_plant_params *p) {
  memset(p, 0, sizeof *p);
  hs_fluid_params_default(&p->fluid);
  for (int i = 0; i < 2; ++i) {
    hs_valve_params_default(&p->valve[i]);
    hs_actuator_params_default(&p->actuator[i]);
  }
  /* joint 2 works around a bent elbow: its stops straddle +60 deg so that the whole
   * right-handed (theta2 > 0) workspace of the papers' moves is inside them */
  p->actuator[1].angle_min = 10.0 * HS_DEG;
  p->actuator[1].angle_max = 130.0 * HS_DEG;
  hs_column_params_default(&p->column);
  hs_arm_params_default(&p->arm);
  p->supply_pressure = 20.7e6;
  p->tank_pressure = 0.0;
  hs_power_unit_params_default(&p->power_unit);
}

void hs_state_declare(hs_state_info *s, const char *name, const char *unit, double lo,
                      double hi, double scale, int mode, int part, const char *mode_name) {
  memset(s, 0, sizeof *s);
  snprintf(s->name, sizeof s->name, "%s", name);
  s->unit = unit;
  s->lo = lo;
  s->hi = hi;
  s->scale = scale;
  s->mode = mode;
  s->part = part;
  snprintf(s->mode_name, sizeof s->mode_name, "%s", mode_name);
  s->probe[0] = s->probe[1] = s->extreme[0] = s->extreme[1] = NAN;
}

/* A one-joint chain's inertia about joint 1 (kg m^2): M11 depends on theta2 alone (the
 * column top does not move), held at fixed_theta2; 0 for a chain with more coordinates. */
static double locked_inertia(const hs_model *m) {
  if (m->nq != 1) return 0.0;
  double q[3] = {0.0, 0.0, m->arm.p.fixed_theta2}, qd[3] = {0.0, 0.0, 0.0}, M[3][3], h[3];
  hs_arm_dynamics(&m->arm, q, qd, M, h);
  return M[1][1];
}

/* The specialised forms of the derivative (hs_model.deriv_form, hs_plant_deriv). Each
 * has the ideal supply, no end-effector force, plain valves and actuators and isothermal
 * entrained air (plant_hot.h) and, with two joints, joint 1 on the column axis: the rig
 * (one joint, rigid support), the arm (two joints, rigid support) and the arm on the
 * modal column. The rig's and the arm's state layouts are constants of their forms. */
enum { FORM_GENERAL = 0, FORM_RIG = 1, FORM_ARM = 2, FORM_LINE = 3 };

/* The layout of each form (nq coordinates, k column modes, nj joints): q, qd, the
 * modes' amplitudes and rates, each joint's chambers, each valve's 3 states. */
#define LINE_MODES 2 /* the modal column's default */
#define LAYOUT_PA(nq, k, i) (2 * (nq) + 2 * (k) + 2 * (i))
#define LAYOUT_VALVE(nq, k, nj, i) (2 * (nq) + 2 * (k) + 2 * (nj) + 3 * (i))

static int deriv_form_of(const hs_model *m) {
  int ok = m->off_supply < 0 && m->load.count == 0 && m->nu == 2 &&
           hs_fluid_is_isothermal_air(&m->fluid);
  for (int i = 0; i < m->njoints; ++i)
    ok = ok && hs_valve_is_plain(&m->valve[i]) && hs_actuator_is_plain(&m->actuator[i]);
  if (!ok) return FORM_GENERAL;
  int form;
  if (m->njoints == 2 && m->compliant && m->column.model == HS_COLUMN_MODAL &&
      m->column.nmodes == LINE_MODES && m->arm.d0_zero)
    form = FORM_LINE;
  else if (m->njoints == 1 && !m->compliant)
    form = FORM_RIG;
  else if (m->njoints == 2 && !m->compliant && m->arm.d0_zero)
    form = FORM_ARM;
  else
    return FORM_GENERAL;
  /* the layout the form assumes (hs_model_create_loaded builds it so; checked all the
   * same, a layout that differs takes the general form) */
  const int nq = m->nq, nj = m->njoints, k = form == FORM_LINE ? LINE_MODES : 0, c = m->compliant;
  ok = m->off_q == 0 && m->off_qd == nq && m->nx == LAYOUT_VALVE(nq, k, nj, nj) &&
       m->n_col_interior == k &&
       (k == 0 || (m->off_col_phi == 2 * nq && m->off_col_omega == 2 * nq + k));
  for (int i = 0; i < nj; ++i)
    ok = ok && m->off_pa[i] == LAYOUT_PA(nq, k, i) && m->off_pb[i] == LAYOUT_PA(nq, k, i) + 1 &&
         m->off_valve[i] == LAYOUT_VALVE(nq, k, nj, i) && m->off_theta[i] == c + i &&
         m->off_omega[i] == nq + c + i;
  return ok ? form : FORM_GENERAL;
}

int hs_model_create(const hs_plant_params *p, hs_model **out, hs_error *err) {
  return hs_model_create_loaded(p, NULL, out, err);
}

int hs_model_create_loaded(const hs_plant_params *p, const hs_ee_load *load, hs_model **out,
                           hs_error *err) {
  *out = NULL;
  hs_model tmp;
  memset(&tmp, 0, sizeof tmp);
  tmp.params = *p;
  int rc;
  if ((rc = hs_fluid_init(&tmp.fluid, &p->fluid, err))) return rc;
  static const char *const act_name[2] = {"actuator1", "actuator2"};
  static const char *const valve_name[2] = {"valve1", "valve2"};
  for (int i = 0; i < 2; ++i) {
    if ((rc = hs_valve_init(&tmp.valve[i], &p->valve[i], valve_name[i], err))) return rc;
    if ((rc = hs_actuator_init(&tmp.actuator[i], &p->actuator[i], &tmp.fluid, act_name[i], err)))
      return rc;
  }
  if ((rc = hs_column_init(&tmp.column, &p->column, err))) return rc;
  if ((rc = hs_arm_init(&tmp.arm, &p->arm, err))) return rc;
  if (!(p->supply_pressure > 0.0 && p->supply_pressure < 100e6))
    return hs_error_set(err, HS_EINVAL, "supply_pressure_Pa = %g: must be in (0, 1e8) (gauge)",
                        p->supply_pressure);
  if (!(p->tank_pressure >= -0.9 * HS_P_ATM && p->tank_pressure < p->supply_pressure))
    return hs_error_set(err, HS_EINVAL,
                        "tank_pressure_Pa = %g: must be above vacuum and below supply (gauge)",
                        p->tank_pressure);
  tmp.p_supply = p->supply_pressure + HS_P_ATM;
  if ((rc = hs_power_unit_init(&tmp.power_unit, &p->power_unit, tmp.p_supply, err))) return rc;
  tmp.p_tank = p->tank_pressure + HS_P_ATM;
  static const hs_ee_load none = {{0.0, 0.0}, 0.0, 0.0, 0.0, 0, 0.0, 0};
  const hs_ee_load *ld = load ? load : &none;
  if (ld->count != 0 &&
      !(ld->count > 0 && isfinite(ld->force[0]) && isfinite(ld->force[1]) &&
        isfinite(ld->t_on) && isfinite(ld->t_off) && ld->t_on <= ld->t_off &&
        isfinite(ld->ramp) && ld->ramp >= 0.0 && isfinite(ld->period) &&
        (ld->count == 1 || ld->period > 0.0)))
    return hs_error_set(err, HS_EINVAL, "load: %d windows of (%g, %g) N from %g s to %g s "
                        "every %g s, ramp %g s: the force must be finite, the window ordered, "
                        "a repeated one periodic", ld->count, ld->force[0], ld->force[1],
                        ld->t_on, ld->t_off, ld->period, ld->ramp);
  tmp.load = *ld;
  tmp.nu = ld->input ? 4 : 2;
  tmp.compliant = tmp.column.model != HS_COLUMN_RIGID;
  tmp.njoints = tmp.arm.p.joints;
  tmp.nq = (tmp.compliant ? 1 : 0) + tmp.njoints;
  tmp.n_col_interior = tmp.compliant ? tmp.column.ncoord : 0;

  int n = 0;
  tmp.off_q = n;
  n += tmp.nq;
  tmp.off_qd = n;
  n += tmp.nq;
  tmp.off_col_phi = tmp.n_col_interior > 0 ? n : -1;
  n += tmp.n_col_interior;
  tmp.off_col_omega = tmp.n_col_interior > 0 ? n : -1;
  n += tmp.n_col_interior;
  /* a joint the plant does not have (one joint: joint 2 held rigid) has no states */
  for (int i = 0; i < 2; ++i) {
    const int has = i < tmp.njoints;
    tmp.off_theta[i] = has ? tmp.off_q + (tmp.compliant ? 1 : 0) + i : -1;
    tmp.off_omega[i] = has ? tmp.off_qd + (tmp.compliant ? 1 : 0) + i : -1;
    tmp.off_pa[i] = has ? n++ : -1;
    tmp.off_pb[i] = has ? n++ : -1;
  }
  for (int i = 0; i < 2; ++i) {
    tmp.off_valve[i] = i < tmp.njoints ? n : -1;
    if (i < tmp.njoints) n += tmp.valve[i].nstate;
  }
  tmp.off_supply = tmp.power_unit.p.enabled ? n++ : -1;
  tmp.nx = n;
  tmp.j_locked = locked_inertia(&tmp);
  tmp.deriv_form = deriv_form_of(&tmp);

  hs_model *m = malloc(sizeof *m);
  hs_state_info *states = calloc((size_t)n, sizeof *states);
  if (!m || !states) {
    free(m);
    free(states);
    return hs_error_set(err, HS_ENOMEM, "model: cannot allocate %d states", n);
  }
  *m = tmp;
  m->states = states;
  /* the table from the components' declarations, each placed at its offsets: an actuator
   * declares its shaft (the arm's joint coordinate) with its chambers */
  hs_state_info top[2], shaft[4];
  if (m->compliant) {
    hs_column_declare_states(&m->column, top,
                             m->n_col_interior > 0 ? states + m->off_col_phi : NULL);
    states[m->off_q] = top[0];
    states[m->off_qd] = top[1];
  }
  for (int i = 0; i < m->njoints; ++i) {
    hs_actuator_declare_states(&m->actuator[i], i, m->p_supply, shaft);
    states[m->off_theta[i]] = shaft[0];
    states[m->off_omega[i]] = shaft[1];
    states[m->off_pa[i]] = shaft[2];
    states[m->off_pb[i]] = shaft[3];
    hs_valve_declare_states(&m->valve[i], i, states + m->off_valve[i]);
  }
  if (m->off_supply >= 0)
    hs_power_unit_declare_states(&m->power_unit, m->p_supply, states + m->off_supply);
  *out = m;
  return HS_OK;
}

void hs_model_free(hs_model **m) {
  if (!m || !*m) return;
  free((*m)->states);
  free(*m);
  *m = NULL;
}

int hs_model_set_payload(hs_model *m, double mass, hs_error *err) {
  if (mass == m->arm.p.payload_mass) return HS_OK;
  hs_arm_params ap = m->arm.p;
  ap.payload_mass = mass;
  hs_arm a;
  int rc = hs_arm_init(&a, &ap, err);
  if (rc) return rc;
  m->arm = a;
  m->params.arm.payload_mass = mass;
  m->j_locked = locked_inertia(m);
  return HS_OK;
}

int hs_model_state_index(const hs_model *m, const char *name) {
  for (int i = 0; i < m->nx; ++i)
    if (strcmp(m->states[i].name, name) == 0) return i;
  return -1;
}

void hs_model_rest_state(const hs_model *m, const double theta[2], double *x) {
  memset(x, 0, sizeof(double) * (size_t)m->nx);
  double pm = 0.5 * (m->p_supply + m->p_tank);
  /* the pump has filled the node to where the relief passes its whole flow */
  if (m->off_supply >= 0)
    x[m->off_supply] = m->power_unit.p_crack + m->power_unit.p.relief_override;
  for (int i = 0; i < m->njoints; ++i) {
    x[m->off_theta[i]] = theta[i];
    x[m->off_pa[i]] = x[m->off_pb[i]] = pm;
  }
}

void hs_model_coords(const hs_model *m, const double *x, double q3[3], double qd3[3]) {
  hs_model_coords_k(m, x + m->off_q, x + m->off_qd, q3, qd3, m->compliant, m->nq);
}

double hs_model_chamber_pressure(const hs_model *m, const double *x, int i, int b) {
  if (i < 0 || i >= m->njoints) return NAN;
  return x[b ? m->off_pb[i] : m->off_pa[i]];
}

double hs_model_spool(const hs_model *m, const double *x, int i) {
  if (i < 0 || i >= m->njoints) return NAN;
  return x[m->off_valve[i] + m->valve[i].off_spool];
}

/* Solves M z = b for the chain's symmetric positive-definite mass matrix: the
 * n x n block starting at (o, o) (o = 0 compliant, 1 rigid; n = nq: 3 or 2 with both
 * joints, 2 or 1 with joint 2 held rigid). Cramer's rule
 * with the adjugate: independent products and a single division, which keeps the
 * derivative's critical path short; M is well conditioned (all its diagonal entries are
 * physical inertias of comparable size). */
static inline void spd_solve(double A[3][3], int o, int n, double *b) {
  if (n == 1) {
    b[0] /= A[o][o];
    return;
  }
  if (n == 2) {
    double a = A[o][o], c = A[o][o + 1], d = A[o + 1][o + 1];
    double inv = 1.0 / (a * d - c * c);
    double z0 = (d * b[0] - c * b[1]) * inv, z1 = (a * b[1] - c * b[0]) * inv;
    b[0] = z0;
    b[1] = z1;
    return;
  }
  double a00 = A[0][0], a01 = A[0][1], a02 = A[0][2], a11 = A[1][1], a12 = A[1][2],
         a22 = A[2][2];
  double c00 = a11 * a22 - a12 * a12, c01 = a02 * a12 - a01 * a22, c02 = a01 * a12 - a02 * a11;
  double c11 = a00 * a22 - a02 * a02, c12 = a01 * a02 - a00 * a12, c22 = a00 * a11 - a01 * a01;
  double inv = 1.0 / (a00 * c00 + a01 * c01 + a02 * c02);
  double z0 = (c00 * b[0] + c01 * b[1] + c02 * b[2]) * inv;
  double z1 = (c01 * b[0] + c11 * b[1] + c12 * b[2]) * inv;
  double z2 = (c02 * b[0] + c12 * b[1] + c22 * b[2]) * inv;
  b[0] = z0;
  b[1] = z1;
  b[2] = z2;
}

/* The stage functions called here (hs_valve_*, hs_actuator_eval_all, hs_fluid_bulk_modulus,
 * hs_orifice_flow, hs_column_eval, hs_column_finish, hs_arm_dynamics) are defined with the inline
 * specifier. As their header declarations are not inline, those are still ordinary
 * external definitions (C11 6.7.4); the specifier only makes GCC apply its limits for
 * inline functions, under which whole-program optimisation does inline them here (about
 * a sixth of the derivative's time was call overhead and lost scheduling across stages). */
/* Supply stage of the power unit: the valves' supply flow at the node pressure gives the
 * line's drop, and the port pressure gives the flow the node loses (supply.h). */
static double supply_stage(const hs_model *m, const double *x, double *q_s) {
  const double p_n = x[m->off_supply];
  double q = 0.0;
  for (int i = 0; i < m->njoints; ++i)
    q += hs_valve_supply_flow(&m->valve[i], x[m->off_valve[i] + m->valve[i].off_spool], p_n,
                              x[m->off_pa[i]], x[m->off_pb[i]]);
  const double p_s = hs_power_unit_port(&m->power_unit, p_n, q);
  q = 0.0;
  for (int i = 0; i < m->njoints; ++i)
    q += hs_valve_supply_flow(&m->valve[i], x[m->off_valve[i] + m->valve[i].off_spool], p_s,
                              x[m->off_pa[i]], x[m->off_pb[i]]);
  *q_s = q;
  return p_s;
}

double hs_model_supply_pressure(const hs_model *m, const double *x) {
  double q;
  return m->off_supply >= 0 ? supply_stage(m, x, &q) : m->p_supply;
}

double hs_model_supply(const hs_model *m, const double *x, double *q_s) {
  if (m->off_supply >= 0) return supply_stage(m, x, q_s);
  double q = 0.0;
  for (int i = 0; i < m->njoints; ++i)
    q += hs_valve_supply_flow(&m->valve[i], x[m->off_valve[i] + m->valve[i].off_spool],
                              m->p_supply, x[m->off_pa[i]], x[m->off_pb[i]]);
  *q_s = q;
  return m->p_supply;
}

/* Generalised forces of a force F (N, fixed frame) on the end effector: J_C^T F, with
 * dC/dphi = E C (a turn about the column axis) and dC/dtheta = R(phi) J(theta). */
static void ee_force_torques(const hs_model *m, const double q[3], double fx, double fy,
                             double tau[3]) {
  const double F[2] = {fx, fy};
  /* each angle's sine and cosine once: the Jacobian's give C too (hs_arm_ee_fixed's
   * arithmetic: fk of the joint angles, plus d_0, turned by phi) */
  double c[2], J[2][2], sc[4];
  hs_arm_jacobian_sc(&m->arm, q[1], q[2], J, sc);
  const double a1 = m->arm.p.link_length[0], a2 = m->arm.p.link_length[1];
  const double local[2] = {a1 * sc[1] + a2 * sc[3] + m->arm.d[0][0],
                           a1 * sc[0] + a2 * sc[2] + m->arm.d[0][1]};
  const double cp = cos(q[0]), sp = sin(q[0]);
  c[0] = cp * local[0] - sp * local[1];
  c[1] = sp * local[0] + cp * local[1];
  const double Fl[2] = {cp * F[0] + sp * F[1], -sp * F[0] + cp * F[1]}; /* R(phi)^T F */
  if (m->compliant) tau[0] += c[0] * F[1] - c[1] * F[0];
  tau[1] += J[0][0] * Fl[0] + J[1][0] * Fl[1];
  tau[2] += J[0][1] * Fl[0] + J[1][1] * Fl[1];
}

void hs_model_load_torques(const hs_model *m, double t, const double q[3], double tau[3]) {
  const double f = hs_ee_load_factor(&m->load, t);
  if (f == 0.0) return;
  const double F[2] = {f * m->load.force[0], f * m->load.force[1]};
  ee_force_torques(m, q, F[0], F[1], tau);
}

/* The derivative in form F (a constant in each call below): the general form reads the
 * configuration from the model, the others have it fixed (deriv_form_of). x, u, xdot and
 * out are distinct arrays (xdot is written while x is still read: they never could be
 * one), so restrict: what was written to xdot need not be read back from x. */
static inline __attribute__((always_inline)) int
deriv_in_form(const hs_model *m, double t, const double *restrict x, const double *restrict u,
              double *restrict xdot, hs_plant_out *restrict out, double *restrict qs_out,
              const int F) {
  const int general = F == FORM_GENERAL;
  const int njoints = F == FORM_RIG ? 1 : general ? m->njoints : 2;
  const int compliant = general ? m->compliant : F == FORM_LINE;
  const int nq = general ? m->nq : njoints + compliant;
  const int plain = !general; /* valves, actuators, air (plant_hot.h) */
  const int ni = general ? m->n_col_interior : F == FORM_LINE ? LINE_MODES : 0;
  const int off_q = general ? m->off_q : 0, off_qd = general ? m->off_qd : nq;
  const int off_col_phi = general ? m->off_col_phi : 2 * nq;
  const int off_col_omega = general ? m->off_col_omega : 2 * nq + ni;
#define OFF_PA(i) (general ? m->off_pa[i] : LAYOUT_PA(nq, ni, i))
#define OFF_PB(i) (general ? m->off_pb[i] : LAYOUT_PA(nq, ni, i) + 1)
#define OFF_VALVE(i) (general ? m->off_valve[i] : LAYOUT_VALVE(nq, ni, njoints, i))
  double q[3], qd[3];
  hs_model_coords_k(m, x + off_q, x + off_qd, q, qd, compliant, nq);
  double tau[3];
  hs_actuator_eval ae[2];
  double cmd[2], cur[2], spool[2], qa[2], qb[2];
  double p_s = m->p_supply, q_s = 0.0;
  if (general && m->off_supply >= 0) {
    p_s = supply_stage(m, x, &q_s);
    xdot[m->off_supply] = hs_power_unit_deriv(&m->power_unit, &m->fluid, x[m->off_supply], q_s);
  }

  tau[2] = 0.0; /* joint 2 held rigid: its row is dropped below */
  double q_supplied = 0.0; /* hs_model_supply's sum over the valves, in its order */
#pragma GCC unroll 2
  for (int i = 0; i < njoints; ++i) {
    /* valve stage: coil and spool dynamics */
    const hs_valve *v = &m->valve[i];
    const double *xv = x + OFF_VALVE(i);
    cmd[i] = hs_valve_saturate(v, u[i]);
    hs_valve_deriv_k(v, xv, cmd[i], xdot + OFF_VALVE(i), plain);
    cur[i] = hs_valve_current_k(v, xv, cmd[i], plain);
    spool[i] = xv[plain ? 1 : v->off_spool];
    /* flow stage */
    double pa = x[OFF_PA(i)], pb = x[OFF_PB(i)];
    double qp;
    hs_valve_flows_k(v, spool[i], p_s, m->p_tank, pa, pb, &qa[i], &qb[i], &qp, plain);
    q_supplied += qp;
    /* actuator stage: joint i+1 is generalised coordinate i+1 */
    hs_actuator_eval_k(&m->actuator[i], &m->fluid, q[i + 1], qd[i + 1], pa, pb, qa[i], qb[i],
                       &ae[i], plain, plain);
    xdot[OFF_PA(i)] = ae[i].dpa;
    xdot[OFF_PB(i)] = ae[i].dpb;
    tau[i + 1] = ae[i].torque_net;
  }

  /* column stage */
  double t_col = 0.0;
  if (compliant) {
    if (ni > 0) {
      /* element by element: ni is the modes' 2 or so, where memcpy's call cost more */
      for (int k = 0; k < ni; ++k) xdot[off_col_phi + k] = x[off_col_omega + k];
      t_col = F == FORM_LINE
                  ? hs_column_modal_eval_k(&m->column, x + off_col_phi, x + off_col_omega, q[0],
                                           qd[0], xdot + off_col_omega, LINE_MODES)
                  : hs_column_eval(&m->column, x + off_col_phi, x + off_col_omega, q[0], qd[0],
                                   xdot + off_col_omega);
    } else {
      t_col = hs_column_eval(&m->column, NULL, NULL, q[0], qd[0], NULL);
    }
  }
  tau[0] = t_col;
  if (general && m->load.count > 0) hs_model_load_torques(m, t, q, tau);
  if (general && m->nu > 2 && (u[2] != 0.0 || u[3] != 0.0))
    ee_force_torques(m, q, u[2], u[3], tau);

  /* chain stage: M(q) qdd = tau - h */
  double M[3][3], h[3], rhs[3];
  if (nq == 1) {
    /* one joint on a rigid support: the load turns about joint 1 as one body, with a
     * constant inertia and no bias torque (h1 = 0 exactly when only theta1 moves) */
    xdot[off_q] = x[off_qd];
    xdot[off_qd] = tau[1] / m->j_locked;
    if (out) {
      rhs[0] = rhs[2] = 0.0;
      rhs[1] = xdot[off_qd];
    }
    goto outputs;
  }
  hs_arm_dynamics_k(&m->arm, q, qd, M, h, plain);
  M[0][0] += m->column.j_top;
  for (int i = 0; i < 3; ++i) rhs[i] = tau[i] - h[i];
  const int o = compliant ? 0 : 1;
  spd_solve(M, o, nq, rhs + o);
  if (!compliant) rhs[0] = 0.0;
  if (njoints < 2) rhs[2] = 0.0;
  /* element by element (nq is 2 or 3): the loop this was became a memmove call */
  xdot[off_q] = x[off_qd];
  xdot[off_qd] = rhs[o];
  xdot[off_q + 1] = x[off_qd + 1];
  xdot[off_qd + 1] = rhs[o + 1];
  if (nq > 2) {
    xdot[off_q + 2] = x[off_qd + 2];
    xdot[off_qd + 2] = rhs[o + 2];
  }
  /* the modal coordinates' accelerations depend on the top's (their inertial coupling) */
  if (compliant && ni > 0) {
    if (F == FORM_LINE)
      hs_column_modal_finish_k(&m->column, rhs[0], xdot + off_col_omega, LINE_MODES);
    else
      hs_column_finish(&m->column, rhs[0], xdot + off_col_omega);
  }
#undef OFF_PA
#undef OFF_PB
#undef OFF_VALVE

outputs:
  if (qs_out) *qs_out = general && m->off_supply >= 0 ? q_s : q_supplied;
  if (out) {
    for (int i = njoints; i < 2; ++i) { /* a joint held rigid has no valve, no actuator */
      cmd[i] = cur[i] = spool[i] = qa[i] = qb[i] = NAN;
      ae[i].q_leak = ae[i].q_relief = ae[i].va = ae[i].vb = ae[i].torque_hyd = NAN;
      ae[i].torque_friction = ae[i].torque_stop = ae[i].torque_net = NAN;
    }
    for (int i = 0; i < 2; ++i) {
      out->command[i] = cmd[i];
      out->current[i] = cur[i];
      out->spool[i] = spool[i];
      out->qa[i] = qa[i];
      out->qb[i] = qb[i];
      out->q_leak[i] = ae[i].q_leak + ae[i].q_relief;
      out->va[i] = ae[i].va;
      out->vb[i] = ae[i].vb;
      out->torque_hyd[i] = ae[i].torque_hyd;
      out->torque_friction[i] = ae[i].torque_friction;
      out->torque_stop[i] = ae[i].torque_stop;
      out->torque_joint[i] = ae[i].torque_net;
    }
    out->column_torque = t_col;
    for (int i = 0; i < 3; ++i) out->qdd[i] = rhs[i];
  }
  return 0;
}

/* Each form a function of its own: the rig's does not pay the general form's prologue
 * (its saved registers and stack frame); hs_plant_deriv's dispatch is a tail call. Each
 * twice: with the supply flow's output (name_qs) and without it, where the sum is not
 * computed at all. */
#define DERIV_FORM_FN(name, F)                                                               \
  static __attribute__((noinline)) int name(const hs_model *m, double t, const double *x,   \
                                            const double *u, double *xdot,                  \
                                            hs_plant_out *out) {                            \
    return deriv_in_form(m, t, x, u, xdot, out, NULL, F);                                    \
  }                                                                                         \
  static __attribute__((noinline)) int name##_qs(const hs_model *m, double t, const double *x, \
                                                 const double *u, double *xdot, double *qs) { \
    return deriv_in_form(m, t, x, u, xdot, NULL, qs, F);                                     \
  }
DERIV_FORM_FN(deriv_general, FORM_GENERAL)
DERIV_FORM_FN(deriv_rig, FORM_RIG)
DERIV_FORM_FN(deriv_arm, FORM_ARM)
DERIV_FORM_FN(deriv_line, FORM_LINE)
#undef DERIV_FORM_FN

/* The form's function: deriv_<form>SUF(args) */
#define DERIV_DISPATCH(SUF, ...)                                                            \
  switch (m->deriv_form) {                                                                  \
  case FORM_RIG: return deriv_rig##SUF(__VA_ARGS__);                                        \
  case FORM_ARM: return deriv_arm##SUF(__VA_ARGS__);                                        \
  case FORM_LINE: return deriv_line##SUF(__VA_ARGS__);                                      \
  default: return deriv_general##SUF(__VA_ARGS__);                                          \
  }

int hs_plant_deriv(const hs_model *m, double t, const double *x, const double *u, double *xdot,
                   hs_plant_out *out) {
  DERIV_DISPATCH(, m, t, x, u, xdot, out)
}

int hs_plant_deriv_supply(const hs_model *m, double t, const double *x, const double *u,
                          double *xdot, double *q_s) {
  DERIV_DISPATCH(_qs, m, t, x, u, xdot, q_s)
}
#undef DERIV_DISPATCH

int hs_plant_command_gain(const hs_model *m, int i, int *row, double *gain) {
  if (i < 0 || i >= m->njoints) return 0;
  const hs_valve *v = &m->valve[i];
  const hs_valve_params *p = &v->p;
  if (v->has_coil_state) { /* hs_valve_deriv's coil row: (c - R i) / L or (c - i) / tau */
    *row = m->off_valve[i] + v->off_coil;
    *gain = 1.0 / (p->coil_mode == HS_COIL_VOLTAGE ? p->coil_inductance : p->amp_time_constant);
    return 1;
  }
  if (p->spool_rate_limit > 0.0) return 0; /* the pilot's saturation is not additive */
  if (p->spool_order == HS_SPOOL_FIRST) { /* (c / i_rated - x) / tau_s */
    *row = m->off_valve[i] + v->off_spool;
    *gain = 1.0 / (p->rated_current * p->spool_time_constant);
  } else { /* 2 zeta wn (wn^2 (c / i_rated - x) / (2 zeta wn) - x') */
    *row = m->off_valve[i] + v->off_spool_rate;
    *gain = v->spool_wn2 / p->rated_current;
  }
  return 1;
}

int hs_plant_command_correct(const hs_model *m, const double *u_old, const double *u_new,
                             double *xdot) {
  int row[2];
  double d[2], gain[2];
  for (int i = 0; i < m->njoints; ++i) {
    d[i] = hs_valve_saturate(&m->valve[i], u_new[i]) - hs_valve_saturate(&m->valve[i], u_old[i]);
    if (d[i] != 0.0 && !hs_plant_command_gain(m, i, &row[i], &gain[i])) return 0;
  }
  for (int i = 0; i < m->njoints; ++i)
    if (d[i] != 0.0) xdot[row[i]] += gain[i] * d[i];
  return 1;
}

double hs_model_mechanical_energy(const hs_model *m, const double *x) {
  double q[3], qd[3];
  hs_model_coords(m, x, q, qd);
  double e = hs_arm_kinetic_energy(&m->arm, q, qd);
  if (m->compliant) {
    const int ni = m->n_col_interior;
    e += hs_column_kinetic_energy(&m->column, ni > 0 ? x + m->off_col_omega : NULL, qd[0]);
    e += hs_column_potential_energy(&m->column, ni > 0 ? x + m->off_col_phi : NULL, q[0]);
  }
  return e;
}
