/* Oil mass balance of every chamber during an active move (valves open, cross-port
 * leakage laminar + turbulent on, compliant column).
 *
 * With constant beta the oil density is rho = rho0 exp((p - p0)/beta), so the oil mass
 * in a chamber over rho0 is m/rho0 = V exp((p - p0)/beta) and, with Q_net the volume
 * flow entering the chamber at the port (valve flow in, cross-port leak out of A and
 * into B, counted at the chamber's density),
 *     d/dt [ V exp((p - p0)/beta) ] = exp((p - p0)/beta) Q_net.
 * The test integrates the right-hand side alongside the plant as extra RK4 states of a
 * system written here (flows from hs_plant_out, volumes from the actuator geometry
 * computed in the test), and compares the integral with the change of the left-hand
 * side between start and end. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/plant.h"
#include "hscara/sim.h"
#include "testutil.h"

typedef struct mb_ctx {
  const hs_model *m;
  double p0[4];
  double beta;
  double u[2];
  double *xd; /* scratch, nx */
} mb_ctx;

static void chamber_volumes(const hs_model *m, const double *x, double v[4]) {
  double q[3], qd[3];
  hs_model_coords(m, x, q, qd);
  for (int i = 0; i < 2; ++i) {
    const hs_actuator_params *a = &m->actuator[i].p;
    v[2 * i] = a->dead_volume + a->displacement * (q[i + 1] - a->angle_min);
    v[2 * i + 1] = a->dead_volume + a->displacement * (a->angle_max - q[i + 1]);
  }
}

static double pressure(const hs_model *m, const double *x, int k) {
  return x[k % 2 == 0 ? m->off_pa[k / 2] : m->off_pb[k / 2]];
}

/* z = [plant state, 4 integrals of exp((p - p0)/beta) Q_net] */
static int augmented_rhs(void *ctx, double t, const double *z, double *zd) {
  mb_ctx *c = ctx;
  const hs_model *m = c->m;
  hs_plant_out out;
  int rc = hs_plant_deriv(m, t, z, c->u, zd, &out);
  if (rc) return rc;
  for (int i = 0; i < 2; ++i) {
    double qnet[2] = {out.qa[i] - out.q_leak[i], out.qb[i] + out.q_leak[i]};
    for (int s = 0; s < 2; ++s) {
      int k = 2 * i + s;
      zd[m->nx + k] = exp((pressure(m, z, k) - c->p0[k]) / c->beta) * qnet[s];
    }
  }
  return 0;
}

static void test_oil_mass_balance(void **state) {
  (void)state;
  hs_plant_params p;
  hs_plant_params_default(&p);
  p.fluid.air_fraction = 0.0; /* constant beta */
  for (int i = 0; i < 2; ++i) {
    p.valve[i].rated_flow = 38.0 / 60000.0; /* a fast move whatever the default valve */
    p.actuator[i].leak_area = 2e-7;      /* turbulent vane leak, m^2 */
    p.actuator[i].leak_laminar = 2e-12;  /* laminar, m^3/(s Pa) */
  }
  hs_model *m = NULL;
  assert_int_equal(hs_model_create(&p, &m, NULL), HS_OK);
  const int nz = m->nx + 4;
  double *z = calloc((size_t)nz, sizeof *z);
  assert_non_null(z);
  double theta[2] = {-30.0 * HS_DEG, 80.0 * HS_DEG};
  hs_model_rest_state(m, theta, z);
  mb_ctx c;
  c.m = m;
  c.beta = p.fluid.bulk_modulus;
  for (int k = 0; k < 4; ++k) c.p0[k] = pressure(m, z, k);
  c.u[0] = 0.25 * m->valve[0].rated_command;
  c.u[1] = -0.2 * m->valve[1].rated_command;
  double v0[4], lhs0[4];
  chamber_volumes(m, z, v0);
  for (int k = 0; k < 4; ++k) lhs0[k] = v0[k] * exp((pressure(m, z, k) - c.p0[k]) / c.beta);

  hs_rk4 rk;
  assert_int_equal(hs_rk4_init(&rk, nz, NULL), HS_OK);
  const double dt = 1e-5;
  const int nsteps = 6000; /* 60 ms */
  double leak_max = 0.0;
  for (int k = 0; k < nsteps; ++k) {
    assert_int_equal(hs_rk4_step(&rk, augmented_rhs, &c, k * dt, dt, z), 0);
    if (k % 100 == 0) {
      double *xd = malloc(sizeof(double) * (size_t)m->nx);
      hs_plant_out out;
      hs_plant_deriv(m, (k + 1) * dt, z, c.u, xd, &out);
      free(xd);
      leak_max = fmax(leak_max, fabs(out.q_leak[0]));
    }
  }
  double v1[4];
  chamber_volumes(m, z, v1);
  double worst = 0.0;
  for (int k = 0; k < 4; ++k) {
    double lhs1 = v1[k] * exp((pressure(m, z, k) - c.p0[k]) / c.beta);
    double d_lhs = lhs1 - lhs0[k], integral = z[m->nx + k];
    /* a real move: each chamber's oil content changed by more than 10 % */
    assert_true(fabs(d_lhs) > 0.1 * v0[k]);
    double rel = fabs(d_lhs - integral) / fabs(d_lhs);
    if (rel > worst) worst = rel;
    assert_true(rel < 1e-6);
  }
  double q[3], qd[3];
  hs_model_coords(m, z, q, qd);
  print_message("mass balance: worst relative mismatch %.3g; joints moved to %.2f, %.2f deg; "
                "leak up to %.3g L/min\n",
                worst, q[1] / HS_DEG, q[2] / HS_DEG, leak_max * 60000.0);
  assert_true(leak_max > 0.1 / 60000.0);
  /* stayed off the stops (no stop torque involved) */
  for (int i = 0; i < 2; ++i)
    assert_true(q[i + 1] > p.actuator[i].angle_min && q[i + 1] < p.actuator[i].angle_max);
  hs_rk4_free(&rk);
  free(z);
  hs_model_free(&m);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_oil_mass_balance),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
