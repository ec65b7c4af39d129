/* Example 4: evaluate the plant derivative for your own solver.
 *
 * hs_plant_deriv(model, t, x, u, xdot, out) is a pure function: no allocation, no I/O,
 * no hidden state, so any integrator can call it at any trial state. This program
 * integrates the plant on a rigid support for 50 ms with a constant command on valve 1
 * by Heun's method (explicit trapezoidal rule, second order), written here in a few
 * lines, and compares the result with hscara's own RK4 run loop (hs_sim_run) at a ten
 * times finer step. Two checks: the two methods agree on the joint angle, and Heun's
 * error falls by 4 when its step is halved, as a second-order method's must. The
 * derivative's `out` argument also gives every intermediate quantity (here the
 * hydraulic torque). Exits 1 if a check fails.
 *
 * Build: cc own_solver.c $(pkg-config --cflags --libs hscara) -o own_solver */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <hscara/hscara.h>

/* Heun's method from t = 0 to t_end with n steps; x updated in place. */
static int heun(const hs_model *m, const double u[2], double t_end, long n, double *x) {
  const int nx = m->nx;
  double *k1 = (double *)malloc(3 * (size_t)nx * sizeof(double));
  if (!k1) return -1;
  double *k2 = k1 + nx, *xp = k2 + nx;
  const double h = t_end / (double)n;
  for (long s = 0; s < n; ++s) {
    double t = (double)s * h;
    hs_plant_deriv(m, t, x, u, k1, NULL);
    for (int i = 0; i < nx; ++i) xp[i] = x[i] + h * k1[i];
    hs_plant_deriv(m, t + h, xp, u, k2, NULL);
    for (int i = 0; i < nx; ++i) x[i] += 0.5 * h * (k1[i] + k2[i]);
  }
  free(k1);
  return 0;
}

int main(void) {
  hs_plant_params p;
  hs_plant_params_default(&p);
  p.column.segments = 0; /* rigid support: 2 joints, 4 chambers, 2 valves */
  hs_error err = {HS_OK, ""};
  hs_model *m = NULL;
  hs_sim sim;
  if (hs_model_create(&p, &m, &err) || hs_sim_create(&sim, m, &err)) {
    fprintf(stderr, "own_solver: %s\n", err.msg);
    return 2;
  }
  const int nx = m->nx, j1 = hs_model_state_index(m, "theta1");
  const double u[2] = {1.0, 0.0}; /* V on valve 1, valve 2 closed */
  const double theta0[2] = {0.0, 1.0}, t_end = 0.05; /* rad, s */
  double *x0 = (double *)malloc(4 * (size_t)nx * sizeof(double));
  if (!x0) return 2;
  double *x = x0 + nx, *xr = x + nx, *xdot = xr + nx;
  hs_model_rest_state(m, theta0, x0);

  /* reference: hscara's RK4 at 1 us */
  memcpy(xr, x0, (size_t)nx * sizeof *xr);
  hs_sim_config cfg;
  hs_sim_config_default(&cfg);
  cfg.dt = 1e-6;
  cfg.duration = t_end;
  if (hs_sim_run(&sim, &cfg, xr, u, NULL, NULL, NULL, NULL, &err)) {
    fprintf(stderr, "own_solver: %s\n", err.msg);
    return 1;
  }
  hs_plant_out out;
  hs_plant_deriv(m, t_end, xr, u, xdot, &out);
  printf("RK4 (hscara, 1 us): theta1(%.3g s) = %.9f rad, hydraulic torque %.2f N m\n", t_end,
         xr[j1], out.torque_hyd[0]);

  double err_h[2];
  const long steps[2] = {5000, 10000}; /* 10 us and 5 us */
  for (int k = 0; k < 2; ++k) {
    memcpy(x, x0, (size_t)nx * sizeof *x);
    if (heun(m, u, t_end, steps[k], x)) return 2;
    err_h[k] = fabs(x[j1] - xr[j1]);
    printf("Heun (own, %4.1f us): theta1 = %.9f rad, |difference| %.3g rad\n",
           1e6 * t_end / (double)steps[k], x[j1], err_h[k]);
  }
  const double ratio = err_h[0] / err_h[1];
  int ok_agree = err_h[1] < 1e-6 * fabs(xr[j1] - theta0[0]);
  int ok_order = ratio > 3.5 && ratio < 4.5;
  printf("check: Heun and RK4 agree to 1e-6 of the motion: %s\n", ok_agree ? "ok" : "FAILED");
  printf("check: halving Heun's step divides its error by %.3f (second order: 4): %s\n", ratio,
         ok_order ? "ok" : "FAILED");
  free(x0);
  hs_sim_free(&sim);
  hs_model_free(&m);
  return ok_agree && ok_order ? 0 : 1;
}
