/* Example 1: build the plant from its built-in defaults and integrate it for 0.1 s.
 *
 * The plant (two servo valves, two vane actuators, the arm, the torsion column as its
 * top twist and two fixed-interface modes) is built from hs_plant_params_default, put at rest with both joints at 0.3 rad,
 * and advanced with hscara's RK4 at the papers' 10 us step with the valve commands at
 * zero. A robot at rest with centred spools and balanced chambers is an equilibrium: no
 * flow, no torque, no motion. The program prints the largest change of any state over
 * the 0.1 s and exits 1 if the rest state drifted (a check against that physical fact).
 *
 * Build: cc plant_at_rest.c $(pkg-config --cflags --libs hscara) -o plant_at_rest */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include <hscara/hscara.h>

static int plant_rhs(void *ctx, double t, const double *x, double *xdot) {
  static const double u[2] = {0.0, 0.0}; /* V: valve commands */
  return hs_plant_deriv((const hs_model *)ctx, t, x, u, xdot, NULL);
}

int main(void) {
  hs_plant_params p;
  hs_plant_params_default(&p);
  hs_error err = {HS_OK, ""};
  hs_model *m = NULL;
  if (hs_model_create(&p, &m, &err)) {
    fprintf(stderr, "plant_at_rest: %s\n", err.msg);
    return 2;
  }
  double *x = (double *)malloc((size_t)m->nx * sizeof *x);
  double *x0 = (double *)malloc((size_t)m->nx * sizeof *x0);
  hs_rk4 rk;
  if (!x || !x0 || hs_rk4_init(&rk, m->nx, &err)) {
    fprintf(stderr, "plant_at_rest: out of memory\n");
    return 2;
  }
  const double theta[2] = {0.3, 0.3}; /* rad */
  hs_model_rest_state(m, theta, x);
  for (int i = 0; i < m->nx; ++i) x0[i] = x[i];

  const double dt = 1e-5; /* s */
  const int steps = 10000; /* 0.1 s */
  for (int k = 0; k < steps; ++k)
    if (hs_rk4_step(&rk, plant_rhs, m, k * dt, dt, x)) {
      fprintf(stderr, "plant_at_rest: derivative failed at step %d\n", k);
      return 1;
    }

  char column[64];
  printf("hscara %s: plant with %d states, column: %s\n", hs_version(), m->nx,
         hs_column_describe(&m->column, column, sizeof column));
  int worst = 0;
  double worst_rel = 0.0;
  for (int i = 0; i < m->nx; ++i) {
    /* relative to a scale per unit: pressures to supply, everything else absolute */
    double scale = m->states[i].unit[0] == 'P' ? m->p_supply : 1.0;
    double d = fabs(x[i] - x0[i]) / scale;
    if (d > worst_rel) { worst_rel = d; worst = i; }
  }
  printf("after %.3g s at rest: theta1 = %.9f rad, theta2 = %.9f rad, pa1 = %.6g Pa absolute\n",
         steps * dt, x[m->off_q + m->nq - 2], x[m->off_q + m->nq - 1], x[m->off_pa[0]]);
  printf("largest change: %s by %.3g (relative to its scale)\n", m->states[worst].name,
         worst_rel);
  const int ok = worst_rel < 1e-9;
  printf("check: the rest state is an equilibrium (change < 1e-9): %s\n", ok ? "ok" : "FAILED");
  hs_rk4_free(&rk);
  free(x);
  free(x0);
  hs_model_free(&m);
  return ok ? 0 : 1;
}
