/* Energy conservation of the passive plant: valves blocked, no friction or leakage, an
 * undamped compliant column (50 St. Venant segments, or the modal column with restrained
 * warping and 4 modes), constant bulk modulus, end stops never touched. Mechanical energy
 * (hs_model_mechanical_energy) plus the elastic energy of the oil in the four chambers
 * must be constant; RK4 at 10 us over 1 s keeps it to < 1e-6.
 *
 * Energy of a chamber's oil (derivation). With constant bulk modulus beta the density of
 * a fixed oil mass follows rho = rho_r exp((p - p_r)/beta), so the volume it fills at
 * pressure p' is V(p') = V exp(-(p' - p)/beta), V being the chamber volume now, at p.
 * The energy stored relative to the state at p_r is the work done on the oil while
 * compressing it from p_r to p:
 *   E = -int_{p_r}^{p} p' dV(p') = (V/beta) int_{p_r}^{p} p' exp(-(p' - p)/beta) dp'
 *     = V [ (p_r + beta) exp((p - p_r)/beta) - (p + beta) ].
 * dE/dt = -p dV/dt along dp/dt = -beta/V dV/dt (the actuator's continuity equation with
 * no flow), which is exactly minus the power p dV/dt the oil does on the vanes; the sum
 * D_M (pa - pb) omega over both chambers is the actuator's shaft power. Absolute
 * pressures: Va + Vb is constant, so the atmosphere does no net work. */
#include <math.h>
#include <stdlib.h>

#include "hscara/plant.h"
#include "hscara/sim.h"
#include "testutil.h"

typedef struct energy_ctx {
  const hs_model *m;
  double p_ref[4];  /* Pa, initial pressure of each chamber: its energy reference */
  double beta;
  double e0;
  double max_rel_drift;
  double max_hyd;   /* J, largest hydraulic energy seen (to show it is exercised) */
  double max_twist; /* rad, largest |phi| of the column top */
  double max_col;   /* largest |internal column coordinate| (rad) */
  int calls;
  int touched_stop;
} energy_ctx;


static int observe(void *ctx, double t, const double *x, const double u[2]) {
  (void)t;
  (void)u;
  energy_ctx *c = ctx;
  double e = hs_test_total_energy(c->m, x, c->p_ref, c->beta);
  double d = fabs(e - c->e0) / c->e0;
  if (d > c->max_rel_drift) c->max_rel_drift = d;
  double eh = hs_test_hydraulic_energy(c->m, x, c->p_ref, c->beta);
  if (eh > c->max_hyd) c->max_hyd = eh;
  double q[3], qd[3];
  hs_model_coords(c->m, x, q, qd);
  if (fabs(q[0]) > c->max_twist) c->max_twist = fabs(q[0]);
  for (int i = 0; i < c->m->n_col_interior; ++i)
    c->max_col = fmax(c->max_col, fabs(x[c->m->off_col_phi + i]));
  for (int i = 0; i < 2; ++i) {
    const hs_actuator_params *ap = &c->m->actuator[i].p;
    if (q[i + 1] <= ap->angle_min || q[i + 1] >= ap->angle_max) c->touched_stop = 1;
  }
  ++c->calls;
  return 0;
}

static void passive_params(hs_plant_params *p) {
  hs_plant_params_default(p);
  p->fluid.air_fraction = 0.0;          /* constant beta */
  p->column.model = HS_COLUMN_SEGMENTS; /* St. Venant segments (test_column_modal.c has */
  p->column.segments = 50;              /* the modal and Vlasov columns) */
  p->column.warping_constant = 0.0;
  p->column.warping_restrained = 0;
  p->column.damping_time = 0.0;         /* undamped column */
  p->arm.base_radius = 0.2;             /* joint 1 off the column axis */
  p->arm.base_angle = 0.4;
  for (int i = 0; i < 2; ++i) {
    p->actuator[i].leak_area = 0.0;
    p->actuator[i].leak_laminar = 0.0;
    p->actuator[i].viscous = 0.0;
    p->actuator[i].coulomb = 0.0;
    p->actuator[i].stiction = 0.0;
    p->valve[i].underlap = 0.0;          /* critically lapped: blocked at spool 0 */
  }
}

static void passive_energy(const hs_plant_params *pp, const char *label) {
  hs_plant_params p = *pp;
  hs_model *m = NULL;
  hs_error err;
  assert_int_equal(hs_model_create(&p, &m, &err), HS_OK);
  double *x = calloc((size_t)m->nx, sizeof *x);
  assert_non_null(x);
  double theta[2] = {0.0, 70.0 * HS_DEG}; /* both joints mid-range */
  hs_model_rest_state(m, theta, x);
  static const double w0[2] = {2.0, -3.0};                  /* rad/s, omega1, omega2 */
  static const double dp[2][2] = {{2.0e6, -1.5e6}, {-1.0e6, 0.5e6}}; /* Pa: unequal */
  for (int i = 0; i < m->njoints; ++i) { /* one joint: joint 2 held rigid, no states */
    x[m->off_omega[i]] = w0[i];
    x[m->off_pa[i]] += dp[i][0];
    x[m->off_pb[i]] += dp[i][1];
  }
  /* the modal column's second mode moving: exercises its inertial coupling to the top
   * (a segment node kicked alone would excite the stiffest segment modes, which RK4 at
   * 10 us damps slightly) */
  if (m->column.model == HS_COLUMN_MODAL) x[m->off_col_omega + 1] = 0.5;

  energy_ctx c = {0};
  c.m = m;
  c.beta = p.fluid.bulk_modulus;
  for (int i = 0; i < m->njoints; ++i) {
    c.p_ref[2 * i] = x[m->off_pa[i]];
    c.p_ref[2 * i + 1] = x[m->off_pb[i]];
  }
  c.e0 = hs_test_total_energy(c.m, x, c.p_ref, c.beta);
  assert_true(c.e0 > 1.0);

  hs_sim sim;
  assert_int_equal(hs_sim_create(&sim, m, &err), HS_OK);
  hs_sim_config cfg;
  hs_sim_config_default(&cfg);
  cfg.dt = 1e-5;
  cfg.duration = 1.0;
  cfg.output_every = 10;
  double u0[2] = {0.0, 0.0};
  int rc = hs_sim_run(&sim, &cfg, x, u0, NULL, NULL, observe, &c, &err);
  assert_int_equal(rc, HS_OK);
  assert_true(c.calls >= 10000);
  assert_false(c.touched_stop);
  /* the exchange is real: the oil stores a sizeable part of the energy at times, and
   * the column twists */
  assert_true(c.max_hyd > 0.05 * c.e0);
  assert_true(c.max_twist > 1e-3 && c.max_col > 1e-6);
  print_message("passive energy, %s: E0 = %.6g J, max hydraulic %.3g J, max twist %.3g rad, "
                "max internal column coordinate %.3g rad, max relative drift %.3g\n",
                label, c.e0, c.max_hyd, c.max_twist, c.max_col, c.max_rel_drift);
  assert_true(c.max_rel_drift < 1e-6);
  hs_sim_free(&sim);
  free(x);
  hs_model_free(&m);
}

static void test_passive_energy_conserved(void **state) {
  (void)state;
  hs_plant_params p;
  passive_params(&p);
  passive_energy(&p, "50 segments");
}

/* the undamped modal column: its inertial coupling to the top (M_bn) and the Schur
 * complement on the top must conserve the same energy */
static void test_passive_energy_conserved_modal(void **state) {
  (void)state;
  hs_plant_params p;
  passive_params(&p);
  p.column.model = HS_COLUMN_MODAL;
  p.column.modes = 4;
  p.column.warping_constant = 3800e-12;
  p.column.warping_restrained = 1;
  hs_model *m = NULL;
  assert_int_equal(hs_model_create(&p, &m, NULL), HS_OK);
  assert_int_equal(m->n_col_interior, 4);
  assert_string_equal(m->states[m->off_col_phi].name, "col_eta_1");
  assert_string_equal(m->states[m->off_col_omega + 3].name, "col_eta_rate_4");
  hs_model_free(&m);
  passive_energy(&p, "modal column, 4 modes, warping restrained");
}

/* the one-joint plant (plant.arm.joints = 1) on the 50 segments: joint 2 held rigid at
 * 70 deg with link 2, the end effector and the payload as link 1's load */
static void test_passive_energy_conserved_one_joint(void **state) {
  (void)state;
  hs_plant_params p;
  passive_params(&p);
  p.arm.joints = 1;
  p.arm.fixed_theta2 = 70.0 * HS_DEG;
  hs_model *m = NULL;
  assert_int_equal(hs_model_create(&p, &m, NULL), HS_OK);
  assert_int_equal(m->njoints, 1);
  hs_model_free(&m);
  passive_energy(&p, "one joint, 50 segments");
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_passive_energy_conserved),
      cmocka_unit_test(test_passive_energy_conserved_modal),
      cmocka_unit_test(test_passive_energy_conserved_one_joint),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
