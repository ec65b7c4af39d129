#define _POSIX_C_SOURCE 200809L
/* Benchmark of the full plant: 2 valves, 2 actuators, a 50-segment column and the arm,
 * 1 s simulated with RK4 at 10 us under proportional joint control of a step move.
 * Prints ns per derivative evaluation and the real-time factor (simulated time / wall
 * time), medians over several runs on one core. A program, not a test.
 *   usage: hscara_bench [runs] [segments] */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "hscara/hscara.h"

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int cmp(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

typedef struct pctl {
  const hs_model *m;
  double target[2], gain;
} pctl;

static int p_control(void *ctx, double t, const double *x, double u[2]) {
  (void)t;
  const pctl *c = ctx;
  double q[3], qd[3];
  hs_model_coords(c->m, x, q, qd);
  for (int i = 0; i < 2; ++i) u[i] = c->gain * (c->target[i] - q[i + 1]);
  return 0;
}

int main(int argc, char **argv) {
  int runs = argc > 1 ? atoi(argv[1]) : 7;
  int segments = argc > 2 ? atoi(argv[2]) : 50;
  if (runs < 1) runs = 1;
  hs_plant_params pp;
  hs_plant_params_default(&pp);
  /* the plant this benchmark has always timed: a St. Venant segment column (the default
   * modal column with warping would not test the segment stencil, and a Vlasov segment
   * column needs RK4 steps far below 10 us; bench/column_bench.c compares the models) */
  pp.column.model = HS_COLUMN_SEGMENTS;
  pp.column.segments = segments;
  pp.column.length = 1.0;
  pp.column.warping_constant = 0.0;
  pp.column.warping_restrained = 0;
  hs_model *m = NULL;
  hs_error err = {0};
  if (hs_model_create(&pp, &m, &err)) {
    fprintf(stderr, "hscara_bench: %s\n", err.msg);
    return 1;
  }
  hs_sim sim;
  if (hs_sim_create(&sim, m, &err)) {
    fprintf(stderr, "hscara_bench: %s\n", err.msg);
    return 1;
  }
  double *x = malloc(sizeof(double) * (size_t)m->nx);
  double *xd = malloc(sizeof(double) * (size_t)m->nx);
  hs_sim_config cfg;
  hs_sim_config_default(&cfg);
  cfg.duration = 1.0;
  cfg.output_every = 1000000;
  double th0[2] = {-20.0 * HS_DEG, 60.0 * HS_DEG};
  pctl c = {m, {20.0 * HS_DEG, 80.0 * HS_DEG}, 40.0}; /* V/rad */
  double *rtf = malloc(sizeof(double) * (size_t)runs);
  double *nsf = malloc(sizeof(double) * (size_t)runs);

  /* ns per derivative evaluation, isolated from the loop, at a state taken mid-move
   * (valves open, pressures and column in motion) */
  hs_model_rest_state(m, th0, x);
  hs_sim_config mid = cfg;
  mid.duration = 0.05;
  if (hs_sim_run(&sim, &mid, x, NULL, p_control, &c, NULL, NULL, &err)) {
    fprintf(stderr, "hscara_bench: %s\n", err.msg);
    return 1;
  }
  double u[2] = {sim.u[0], sim.u[1]};
  for (int r = 0; r < runs; ++r) {
    const int n = 400000;
    double t0 = now();
    for (int i = 0; i < n; ++i) {
      x[0] += 1e-12; /* keep the compiler from hoisting the call */
      hs_plant_deriv(m, 0.0, x, u, xd, NULL);
    }
    nsf[r] = (now() - t0) / n * 1e9;
  }
  for (int r = 0; r < runs; ++r) {
    hs_model_rest_state(m, th0, x);
    double t0 = now();
    if (hs_sim_run(&sim, &cfg, x, NULL, p_control, &c, NULL, NULL, &err)) {
      fprintf(stderr, "hscara_bench: %s\n", err.msg);
      return 1;
    }
    rtf[r] = cfg.duration / (now() - t0);
  }
  qsort(rtf, (size_t)runs, sizeof *rtf, cmp);
  qsort(nsf, (size_t)runs, sizeof *nsf, cmp);
  printf("hscara_bench: full plant, %d column segments, %d states, RK4 dt = %g s, %g s "
         "simulated, %d runs\n",
         segments, m->nx, cfg.dt, cfg.duration, runs);
  printf("derivative evaluation: %.1f ns (median; min %.1f, max %.1f)\n", nsf[runs / 2], nsf[0],
         nsf[runs - 1]);
  printf("wall time per simulated second: %.1f ms (median)\n", 1e3 / rtf[runs / 2]);
  printf("real-time factor: %.1f\n", rtf[runs / 2]);
  printf("(min %.1f, max %.1f; final theta = %.2f, %.2f deg)\n", rtf[0], rtf[runs - 1],
         x[m->off_q + (m->compliant ? 1 : 0)] / HS_DEG,
         x[m->off_q + (m->compliant ? 2 : 1)] / HS_DEG);
  free(rtf);
  free(nsf);
  free(x);
  free(xd);
  hs_sim_free(&sim);
  hs_model_free(&m);
  return 0;
}
