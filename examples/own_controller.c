/* Example 3: your own controller through the sampled-controller hook.
 *
 * hs_sim_run advances the plant with RK4 and calls a controller function every
 * control_every steps; the commands it writes are held until the next sample (zero-order
 * hold), as on a digital controller. Here the controller is a plain PD loop per joint,
 * u = Kp (r - theta) - Kp Td omega, sampled at 1 kHz, moving both joints of the default
 * plant, here on a rigid support, by a step, with an observer printing a line every
 * 50 ms. A valve-controlled actuator integrates flow into motion, so with no load and no
 * Coulomb friction a proportional loop has no steady-state error: the program exits 1
 * unless both joints end within 1 mrad of their targets.
 *
 * Build: cc own_controller.c $(pkg-config --cflags --libs hscara) -o own_controller */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include <hscara/hscara.h>

typedef struct pd_loop {
  const hs_model *m;
  double target[2]; /* rad */
  double kp[2];     /* V/rad */
  double td[2];     /* s */
  long samples;
} pd_loop;

/* Called at every controller sample with the true state (a real controller would read
 * sensors: see sense.h); writes the two valve commands. */
static int pd_control(void *ctx, double t, const double *x, double u[2]) {
  pd_loop *c = (pd_loop *)ctx;
  const hs_model *m = c->m;
  (void)t;
  for (int i = 0; i < 2; ++i) {
    /* joints are the last two coordinates (the first is the twist on a compliant column) */
    double theta = x[m->off_q + m->nq - 2 + i], omega = x[m->off_qd + m->nq - 2 + i];
    u[i] = c->kp[i] * (c->target[i] - theta) - c->kp[i] * c->td[i] * omega;
  }
  c->samples++;
  return 0; /* non-zero would stop the run with that code */
}

static int print_row(void *ctx, double t, const double *x, const double u[2]) {
  const hs_model *m = (const hs_model *)ctx;
  printf("  t = %.3f s  theta1 = %8.5f rad  theta2 = %8.5f rad  u = %+6.3f %+6.3f V\n", t,
         x[m->off_q + m->nq - 2], x[m->off_q + m->nq - 1], u[0], u[1]);
  return 0;
}

int main(void) {
  hs_plant_params p;
  hs_plant_params_default(&p);
  p.column.segments = 0; /* rigid support (the default column twists and rings for ~1 s) */
  hs_error err = {HS_OK, ""};
  hs_model *m = NULL;
  hs_sim sim;
  if (hs_model_create(&p, &m, &err) || hs_sim_create(&sim, m, &err)) {
    fprintf(stderr, "own_controller: %s\n", err.msg);
    return 2;
  }
  double *x = (double *)malloc((size_t)m->nx * sizeof *x);
  if (!x) return 2;
  const double start[2] = {0.2, 1.2}; /* rad */
  hs_model_rest_state(m, start, x);

  pd_loop c = {m, {0.5, 1.0}, {18.0, 5.0}, {0.042, 0.05}, 0};
  hs_sim_config cfg;
  hs_sim_config_default(&cfg);
  cfg.dt = 1e-5;          /* s, RK4 step */
  cfg.duration = 0.8;     /* s */
  cfg.control_every = 100; /* 1 kHz controller */
  cfg.output_every = 5000; /* a line every 50 ms */
  printf("PD step from (%.2f, %.2f) to (%.2f, %.2f) rad on the default plant, rigid support:\n", start[0],
         start[1], c.target[0], c.target[1]);
  int rc = hs_sim_run(&sim, &cfg, x, NULL, pd_control, &c, print_row, m, &err);
  if (rc) {
    fprintf(stderr, "own_controller: %s\n", err.msg);
    return 1;
  }
  double e1 = c.target[0] - x[m->off_q + m->nq - 2], e2 = c.target[1] - x[m->off_q + m->nq - 1];
  printf("%ld controller samples, %ld RK4 steps; final errors %.3g and %.3g rad\n", c.samples,
         sim.steps, e1, e2);
  int ok = fabs(e1) < 1e-3 && fabs(e2) < 1e-3;
  printf("check: no steady-state error under proportional control (< 1 mrad): %s\n",
         ok ? "ok" : "FAILED");
  free(x);
  hs_sim_free(&sim);
  hs_model_free(&m);
  return ok ? 0 : 1;
}
