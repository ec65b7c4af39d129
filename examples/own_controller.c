/* Example 3: your own controller in hscara's closed loop.
 *
 * A controller written against the public headers replaces the built-in one of a
 * built-in scenario ("arm-step", paper 001's joint step on a rigid support) through the
 * loop's controller hook (hs_experiment_set_controller, loop.h), in the spirit of
 * MuJoCo's mjcb_control: it is called at every controller sample (here 1 kHz, with a
 * 1 ms computation delay: control.delay_s) with what the instruments read and the
 * reference, and returns the two valve commands, held until the next sample. Everything
 * else is the scenario's: the plant, the sensors, the trajectory, the record, the summary
 * and its metrics, exactly as `hscara run` makes them.
 *
 * The law is a PD per joint on the encoders with a first-order filtered derivative,
 *   u = Kp (r - theta) - Kp Td w_f,   w_f += h/(Tf + h) ((theta - theta_prev)/h - w_f),
 * Kp = 18 and 1.5 V/rad, Td = 42 and 50 ms, Tf = Td/10, over 2 s. The program writes the record
 * (own_controller.csv, with the scenario that made it in its '#' lines) and prints the
 * summary's settling time and final errors. A valve-controlled actuator integrates flow
 * into motion, so with no load a proportional loop has no steady-state error: it exits 1
 * unless both joints end within 1 mrad of their references.
 *
 * Build: cc own_controller.c $(pkg-config --cflags --libs hscara) -o own_controller */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include <hscara/hscara.h>

typedef struct my_pd {
  double kp[2], td[2]; /* V/rad, s */
  double theta_prev[2], w_f[2];
  int primed;
  long samples;
} my_pd;

static int my_pd_law(void *ctx, const hs_loop_io *io, double u[2]) {
  my_pd *c = (my_pd *)ctx;
  for (int i = 0; i < 2; ++i) {
    const double theta = io->sense->theta[i]; /* the encoder, as the robot reads it */
    if (!c->primed) c->theta_prev[i] = theta;
    const double tf = c->td[i] / 10.0;
    c->w_f[i] += io->h / (tf + io->h) * ((theta - c->theta_prev[i]) / io->h - c->w_f[i]);
    c->theta_prev[i] = theta;
    u[i] = c->kp[i] * (io->theta_ref[i] - theta) - c->kp[i] * c->td[i] * c->w_f[i];
  }
  c->primed = 1;
  c->samples++;
  return 0; /* non-zero would stop the run with that code */
}

int main(void) {
  hs_experiment_params p;
  if (hs_experiment_preset("arm-step", &p)) return 2;
  p.control.sample_period = 1e-3; /* s: a 1 kHz digital controller */
  p.control.delay = 1e-3;         /* s: its computation and transport delay */
  p.solver.duration = 2.0;        /* s: joint 2 (Kp 1.5 V/rad) settles in about 1.5 s */
  hs_error err = {HS_OK, ""};
  hs_experiment *e = NULL;
  my_pd c = {{18.0, 1.5}, {0.042, 0.05}, {0.0, 0.0}, {0.0, 0.0}, 0, 0};
  if (hs_experiment_create(&p, &e, &err) ||
      hs_experiment_set_controller(e, my_pd_law, &c, HS_LOOP_USER_REPLACE, &err) ||
      hs_experiment_run(e, &err)) {
    fprintf(stderr, "own_controller: %s: %s\n", hs_status_name(err.code), err.msg);
    hs_experiment_free(&e);
    return 1;
  }
  /* the record, with its provenance, as hscara run writes it */
  const hs_record *r = hs_experiment_record(e);
  hs_table t = {r->ncol, r->nrow, hs_record_columns(), r->data, r->ncol, 1};
  char *scenario = hs_scenario_to_text(&p, "arm-step with a controller of my own");
  hs_provenance prov = {"own_controller (examples/own_controller.c)", "arm-step", scenario, NULL};
  int rc = hs_write_record_csv("own_controller.csv", &t, &prov, &err);
  hs_free(scenario);
  if (rc) {
    fprintf(stderr, "own_controller: %s\n", err.msg);
    hs_experiment_free(&e);
    return 2;
  }
  hs_summary s;
  hs_experiment_summary(e, &s);
  printf("arm-step with my PD at 1 kHz (1 ms delay): %ld samples; settled %.3f s after the "
         "step; final errors %.3g and %.3g rad; peak torques %.1f and %.1f N m\n",
         c.samples, s.t_settle, s.final_error_angle[0], s.final_error_angle[1],
         s.peak_torque[0], s.peak_torque[1]);
  printf("wrote own_controller.csv (%ld rows of %d columns)\n", r->nrow, r->ncol);
  int ok = fabs(s.final_error_angle[0]) < 1e-3 && fabs(s.final_error_angle[1]) < 1e-3;
  printf("check: no steady-state error under proportional control (< 1 mrad): %s\n",
         ok ? "ok" : "FAILED");
  hs_experiment_free(&e);
  return ok ? 0 : 1;
}
