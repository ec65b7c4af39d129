#define _POSIX_C_SOURCE 200809L
/* Column models against a converged reference on the paper-000 line: for each model
 * (segments N, modal k) the largest end-effector distance (mm) and twist difference
 * (deg) from the reference over the run, and the CPU time per simulated second. A
 * program that prints figures, not a test.
 *
 *   usage: column_bench [--scenario NAME] [--runs R] [--quick]
 *
 * Two columns of the same length, mass and damping are compared:
 *   vlasov      the default column (W4x13, C_w = 3800 cm^6, warping restrained at the
 *               welded base): the segment model carries E C_w as a stencil whose top
 *               eigenvalue grows like N^2 (N^4 with Kelvin-Voigt damping), so RK4 needs
 *               tiny steps; runs needing more than 3e7 steps are listed, not run;
 *   saint-venant  the same column with C_w = 0 (no warping stiffness), where every
 *               segment count is affordable.
 * Reference: the modal model with 32 modes (16 for vlasov, whose Kelvin-Voigt damped
 * modes beyond that need steps below 0.1 us). Every run keeps the controller's sample at
 * 10 us (control.sample_period_s = 1e-5) and takes the largest RK4 step dividing it that
 * the column's step check accepts, so only the column model differs. CPU time is
 * CLOCK_PROCESS_CPUTIME_ID, median over R runs (1 run beyond 20 s). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "hscara/hscara.h"

static double cpu_now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int cmp(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

typedef struct trace {
  long n;
  double *x, *y, *phi; /* m, m, rad at the record rows */
} trace;

typedef struct result {
  int ok;
  double dt, cpu_per_s, ee_err_mm, twist_err_deg;
  long steps;
  char note[HS_ERRMSG_LEN + 80];
} result;

#define MAX_STEPS 3e7

/* Runs params with the column set by the caller; fills tr (if not NULL) and res. */
static void run_one(const hs_experiment_params *base, int runs, trace *tr, result *res) {
  memset(res, 0, sizeof *res);
  hs_experiment_params p = *base;
  p.control.sample_period = 1e-5;
  hs_model *m = NULL;
  hs_error err = {0};
  if (hs_model_create(&p.plant, &m, &err)) {
    snprintf(res->note, sizeof res->note, "%s", err.msg);
    return;
  }
  double rate = hs_column_fastest_rate(&m->column);
  hs_model_free(&m);
  int sub = 1;
  while (rate * (1e-5 / sub) > 2.4) ++sub;
  p.solver.dt = 1e-5 / sub;
  res->dt = p.solver.dt;
  double steps = p.solver.duration / p.solver.dt;
  if (steps > MAX_STEPS) {
    snprintf(res->note, sizeof res->note, "not run: RK4 needs dt <= %.2g s (%.2g steps)",
             2.4 / rate, steps);
    return;
  }
  hs_experiment *e = NULL;
  if (hs_experiment_create(&p, &e, &err)) {
    snprintf(res->note, sizeof res->note, "%s", err.msg);
    return;
  }
  double *cpu = malloc(sizeof(double) * (size_t)runs);
  int done = 0;
  for (int r = 0; r < runs; ++r) {
    double t0 = cpu_now();
    if (hs_experiment_run(e, &err)) {
      snprintf(res->note, sizeof res->note, "%s", err.msg);
      free(cpu);
      hs_experiment_free(&e);
      return;
    }
    cpu[done++] = (cpu_now() - t0) / p.solver.duration;
    if (cpu[0] * p.solver.duration > 20.0) break;
  }
  qsort(cpu, (size_t)done, sizeof *cpu, cmp);
  res->cpu_per_s = cpu[done / 2];
  free(cpu);
  hs_summary s;
  hs_experiment_summary(e, &s);
  res->steps = s.steps;
  if (tr) {
    const hs_record *rec = hs_experiment_record(e);
    tr->n = rec->nrow;
    tr->x = malloc(sizeof(double) * (size_t)rec->nrow);
    tr->y = malloc(sizeof(double) * (size_t)rec->nrow);
    tr->phi = malloc(sizeof(double) * (size_t)rec->nrow);
    for (long k = 0; k < rec->nrow; ++k) {
      const double *row = rec->data + k * rec->ncol;
      tr->x[k] = row[HS_REC_X_EE];
      tr->y[k] = row[HS_REC_Y_EE];
      tr->phi[k] = row[HS_REC_TWIST];
    }
  }
  res->ok = 1;
  hs_experiment_free(&e);
}

static void compare(const trace *ref, const trace *t, result *res) {
  double ee = 0.0, tw = 0.0;
  long n = ref->n < t->n ? ref->n : t->n;
  for (long k = 0; k < n; ++k) {
    ee = fmax(ee, hypot(t->x[k] - ref->x[k], t->y[k] - ref->y[k]));
    tw = fmax(tw, fabs(t->phi[k] - ref->phi[k]));
  }
  res->ee_err_mm = 1e3 * ee;
  res->twist_err_deg = tw / HS_DEG;
}

static void trace_free(trace *t) {
  free(t->x);
  free(t->y);
  free(t->phi);
  memset(t, 0, sizeof *t);
}

static void print_row(const char *physics, const char *model, int size, const result *r) {
  if (!r->ok) {
    printf("%-13s %-9s %4d  %s\n", physics, model, size, r->note);
    return;
  }
  printf("%-13s %-9s %4d  %9.2g  %12.4g  %14.4g  %12.4g\n", physics, model, size, r->dt,
         r->ee_err_mm, r->twist_err_deg, r->cpu_per_s);
}

int main(int argc, char **argv) {
  const char *scenarios[4] = {"line-conventional", "line-compensated", NULL, NULL};
  int nscen = 2, runs = 3, quick = 0, user_scen = 0;
  for (int i = 1; i < argc; ++i) {
    if (strcmp(argv[i], "--scenario") == 0 && i + 1 < argc) {
      if (!user_scen) nscen = 0;
      user_scen = 1;
      if (nscen < 4) scenarios[nscen++] = argv[++i];
    } else if (strcmp(argv[i], "--runs") == 0 && i + 1 < argc) {
      runs = atoi(argv[++i]);
      if (runs < 1) runs = 1;
    } else if (strcmp(argv[i], "--quick") == 0) {
      quick = 1;
    } else {
      fprintf(stderr, "usage: column_bench [--scenario NAME]... [--runs R] [--quick]\n");
      return 2;
    }
  }
  static const int seg_n[] = {10, 20, 50, 200, 500};
  static const int seg_quick[] = {10, 20, 50};
  const int *segs = quick ? seg_quick : seg_n;
  const int nseg = quick ? 3 : 5;
  for (int s = 0; s < nscen; ++s) {
    hs_experiment_params base;
    if (hs_experiment_preset(scenarios[s], &base)) {
      fprintf(stderr, "column_bench: unknown scenario '%s'\n", scenarios[s]);
      return 2;
    }
    printf("scenario %s, %.3g s simulated, controller sampled at 10 us; reference: modal "
           "model, 16 (vlasov) or 32 (saint-venant) modes\n",
           scenarios[s], base.solver.duration);
    printf("%-13s %-9s %4s  %9s  %12s  %14s  %12s\n", "physics", "model", "N/k", "dt_s",
           "EE_err_mm", "twist_err_deg", "cpu_s_per_s");
    for (int phys = 0; phys < 2; ++phys) {
      const char *pname = phys == 0 ? "vlasov" : "saint-venant";
      hs_experiment_params pb = base;
      if (phys == 1) {
        pb.plant.column.warping_constant = 0.0;
        pb.plant.column.warping_restrained = 0;
      }
      trace ref = {0};
      result rr;
      hs_experiment_params pr = pb;
      pr.plant.column.model = HS_COLUMN_MODAL;
      const int kref = phys == 0 ? 16 : 32;
      pr.plant.column.modes = kref;
      run_one(&pr, 1, &ref, &rr);
      if (!rr.ok) {
        printf("%-13s reference failed: %s\n", pname, rr.note);
        continue;
      }
      print_row(pname, "modal-ref", kref, &rr);
      for (int k = 0; k <= 8; ++k) {
        hs_experiment_params pm = pb;
        pm.plant.column.model = HS_COLUMN_MODAL;
        pm.plant.column.modes = k;
        trace t = {0};
        result r;
        run_one(&pm, runs, &t, &r);
        if (r.ok) compare(&ref, &t, &r);
        print_row(pname, "modal", k, &r);
        trace_free(&t);
      }
      for (int i = 0; i < nseg; ++i) {
        hs_experiment_params ps = pb;
        ps.plant.column.model = HS_COLUMN_SEGMENTS;
        ps.plant.column.segments = segs[i];
        trace t = {0};
        result r;
        run_one(&ps, segs[i] >= 200 ? 1 : runs, &t, &r);
        if (r.ok) compare(&ref, &t, &r);
        print_row(pname, "segments", segs[i], &r);
        trace_free(&t);
      }
      trace_free(&ref);
    }
    printf("\n");
  }
  return 0;
}
