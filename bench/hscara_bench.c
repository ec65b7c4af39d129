#define _POSIX_C_SOURCE 200809L
/* Benchmark of the full plant: 2 valves, 2 actuators, a 50-segment column and the arm,
 * 1 s simulated with RK4 at 10 us under proportional joint control of a step move.
 * Prints ns per derivative evaluation and the real-time factor (simulated time / wall
 * time), medians over several runs on one core. A program, not a test.
 *   usage: hscara_bench [runs] [segments]
 *          hscara_bench --solvers [runs]     accuracy against CPU time, every method
 *                                            (see solvers_table below, docs/solvers.md) */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "hscara/hscara.h"
#include "hscara/io.h"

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

/* ------------------------------------------------------------------ --solvers */

static double cpu_now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* A case: a scenario and --set style overrides through the parameter registry, so a row
 * is one line (e.g. a modal column: {"line-compensated", "plant.column.model=modal",
 * "plant.column.modes=4"}). */
#define MAXSET 6
typedef struct bench_case {
  const char *label;
  const char *scenario;
  const char *set[MAXSET];
} bench_case;

static const bench_case k_cases[] = {
    {"rig-p2", "rig-p2", {"solver.duration_s=0.5"}},
    /* the same with the record every 1 ms instead of the scenario's 0.1 ms: at 10 kHz
     * the record alone (a controller evaluation per row under continuous control) costs
     * about 1 ms per 0.5 s simulated */
    {"rig-p2 1ms", "rig-p2", {"solver.duration_s=0.5", "solver.output_interval_s=1e-3"}},
    {"arm-step", "arm-step", {"solver.duration_s=0.8"}},
    /* the line's default column is the modal one (k = 2; plant.column.segments only
     * switches it on): segment columns, whose warping stiffness needs sub-microsecond RK4
     * steps, are compared with it in bench/column_bench.c */
    {"line k=2", "line-compensated", {"solver.duration_s=0.5"}},
    /* the whole line scenario, 1.5 s: the errors of the adaptive methods grow through the
     * settling that follows the motion (the largest at the end) */
    {"line 1.5 s", "line-compensated", {"solver.duration_s=1.5"}},
};

/* The methods, each as overrides on top of the case's. The reference (first) is BDF at
 * rtol 1e-10 under continuous control: the papers' continuous-time model, converged. */
static const bench_case k_methods[] = {
    {"reference: BDF continuous rtol 1e-10", NULL,
     {"control.evaluation=continuous", "solver.method=bdf", "solver.rtol=1e-10"}},
    {"RK4 sampled 10 us", NULL, {"solver.substeps=auto"}},
    {"Heun sampled 10 us", NULL, {"solver.method=heun", "solver.substeps=auto"}},
    {"RK4 continuous 10 us", NULL, {"control.evaluation=continuous", "solver.substeps=auto"}},
    {"Heun continuous 10 us", NULL,
     {"control.evaluation=continuous", "solver.method=heun", "solver.substeps=auto"}},
    {"DOPRI5 continuous rtol 1e-4", NULL,
     {"control.evaluation=continuous", "solver.method=dopri5", "solver.rtol=1e-4"}},
    {"DOPRI5 continuous rtol 1e-6", NULL,
     {"control.evaluation=continuous", "solver.method=dopri5", "solver.rtol=1e-6"}},
    {"Rosenbrock continuous rtol 1e-3", NULL,
     {"control.evaluation=continuous", "solver.method=rosenbrock", "solver.rtol=1e-3"}},
    {"Rosenbrock continuous rtol 5e-4", NULL,
     {"control.evaluation=continuous", "solver.method=rosenbrock", "solver.rtol=5e-4"}},
    {"Rosenbrock continuous rtol 3e-4", NULL,
     {"control.evaluation=continuous", "solver.method=rosenbrock", "solver.rtol=3e-4"}},
    {"Rosenbrock continuous rtol 1e-4", NULL,
     {"control.evaluation=continuous", "solver.method=rosenbrock", "solver.rtol=1e-4"}},
    {"Rosenbrock continuous rtol 1e-5", NULL,
     {"control.evaluation=continuous", "solver.method=rosenbrock", "solver.rtol=1e-5"}},
    {"BDF continuous rtol 1e-3", NULL,
     {"control.evaluation=continuous", "solver.method=bdf", "solver.rtol=1e-3"}},
    {"BDF continuous rtol 1e-4", NULL,
     {"control.evaluation=continuous", "solver.method=bdf", "solver.rtol=1e-4"}},
    {"BDF continuous rtol 1e-6", NULL,
     {"control.evaluation=continuous", "solver.method=bdf", "solver.rtol=1e-6"}},
    {"BDF sampled 10 us rtol 1e-6", NULL, {"solver.method=bdf", "solver.rtol=1e-6"}},
    {"BDF dense continuous rtol 1e-6", NULL,
     {"control.evaluation=continuous", "solver.method=bdf", "solver.rtol=1e-6",
      "solver.jacobian=dense"}},
};
#define NMETH ((int)(sizeof k_methods / sizeof k_methods[0]))

typedef struct bench_out {
  double cpu;      /* s, median CPU time of the run (hs_experiment_run only) */
  long nrow;
  double *rec;     /* copy of the record */
  long steps;
  int ok;
  char msg[160];
} bench_out;

static void bench_one(const bench_case *c, const bench_case *meth, int runs, bench_out *o) {
  hs_experiment_params p;
  hs_error err = {0};
  memset(o, 0, sizeof *o);
  if (hs_experiment_preset(c->scenario, &p)) {
    snprintf(o->msg, sizeof o->msg, "unknown scenario");
    return;
  }
  const bench_case *lists[2] = {c, meth};
  for (int l = 0; l < 2; ++l)
    for (int k = 0; k < MAXSET && lists[l]->set[k]; ++k)
      if (hs_param_set(&p, lists[l]->set[k], &err)) {
        snprintf(o->msg, sizeof o->msg, "%.150s", err.msg);
        return;
      }
  double *t = malloc(sizeof(double) * (size_t)runs);
  for (int r = 0; r < runs; ++r) {
    hs_experiment *e = NULL;
    if (hs_experiment_create(&p, &e, &err)) {
      snprintf(o->msg, sizeof o->msg, "%.150s", err.msg);
      free(t);
      return;
    }
    double t0 = cpu_now();
    int rc = hs_experiment_run(e, &err);
    t[r] = cpu_now() - t0;
    if (rc) {
      snprintf(o->msg, sizeof o->msg, "%.150s", err.msg);
      hs_experiment_free(&e);
      free(t);
      return;
    }
    if (r == 0) {
      const hs_record *rec = hs_experiment_record(e);
      o->nrow = rec->nrow;
      o->rec = malloc(sizeof(double) * (size_t)(rec->nrow * rec->ncol));
      memcpy(o->rec, rec->data, sizeof(double) * (size_t)(rec->nrow * rec->ncol));
      hs_summary s;
      hs_experiment_summary(e, &s);
      o->steps = s.steps;
    }
    hs_experiment_free(&e);
  }
  qsort(t, (size_t)runs, sizeof *t, cmp);
  o->cpu = t[runs / 2];
  o->ok = 1;
  free(t);
}

static void rec_error(const bench_out *a, const bench_out *ref, double *ee, double *tw) {
  *ee = *tw = 0.0;
  const long n = a->nrow < ref->nrow ? a->nrow : ref->nrow;
  for (long k = 0; k < n; ++k) {
    const double *x = a->rec + k * HS_REC_NCOL, *y = ref->rec + k * HS_REC_NCOL;
    double d = hypot(x[HS_REC_X_EE] - y[HS_REC_X_EE], x[HS_REC_Y_EE] - y[HS_REC_Y_EE]);
    if (d > *ee) *ee = d;
    d = fabs(x[HS_REC_TWIST] - y[HS_REC_TWIST]);
    if (d > *tw) *tw = d;
  }
}

static int solvers_table(int runs, const char *only, const char *case_only) {
  printf("hscara_bench --solvers: max EE error (mm) and max twist error (rad) over the record "
         "against the reference (BDF, continuous control, rtol 1e-10), CPU time of the run "
         "(median of %d), real-time factor = simulated / CPU time\n\n", runs);
  printf("%-11s %-32s %12s %12s %10s %10s %9s\n", "case", "method", "EE err mm", "twist err rad",
         "CPU s", "x real time", "steps");
  for (size_t c = 0; c < sizeof k_cases / sizeof k_cases[0]; ++c) {
    if (case_only && strcmp(k_cases[c].label, case_only) != 0) continue;
    bench_out out[NMETH];
    double dur = 0.0;
    for (int k = 0; k < MAXSET && k_cases[c].set[k]; ++k)
      if (strncmp(k_cases[c].set[k], "solver.duration_s=", 18) == 0)
        dur = atof(k_cases[c].set[k] + 18);
    for (int m = 0; m < NMETH; ++m) {
      if (m > 0 && only && !strstr(k_methods[m].label, only)) {
        memset(&out[m], 0, sizeof out[m]);
        continue;
      }
      /* the dense BDF costs minutes at N = 500: measured on the smaller cases only */
      const int skip = m == NMETH - 1 && strstr(k_cases[c].label, "500") != NULL;
      if (skip) {
        memset(&out[m], 0, sizeof out[m]);
        snprintf(out[m].msg, sizeof out[m].msg, "skipped (dense LU of %s)", "1000+ states");
      } else {
        bench_one(&k_cases[c], &k_methods[m], m == 0 ? 1 : runs, &out[m]);
      }
      if (!out[m].ok) {
        if (m > 0 && only && !strstr(k_methods[m].label, only)) continue;
        printf("%-11s %-32s %s\n", k_cases[c].label, k_methods[m].label, out[m].msg);
        fflush(stdout);
        continue;
      }
      double ee = 0.0, tw = 0.0;
      if (out[0].ok) rec_error(&out[m], &out[0], &ee, &tw);
      printf("%-11s %-32s %12.3g %12.3g %10.4g %10.4g %9ld\n", k_cases[c].label,
             k_methods[m].label, 1e3 * ee, tw, out[m].cpu, dur / out[m].cpu, out[m].steps);
      fflush(stdout);
    }
    for (int m = 0; m < NMETH; ++m) free(out[m].rec);
    printf("\n");
  }
  return 0;
}

int main(int argc, char **argv) {
  if (argc > 1 && strcmp(argv[1], "--solvers") == 0)
    return solvers_table(argc > 2 && atoi(argv[2]) > 0 ? atoi(argv[2]) : 3,
                         argc > 3 && argv[3][0] ? argv[3] : NULL, argc > 4 ? argv[4] : NULL);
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
