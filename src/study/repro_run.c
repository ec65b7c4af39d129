/* Running the reproduction's experiments: the presets, one run each, the records kept
 * for the figures. */
#define _POSIX_C_SOURCE 200809L
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "repro.h"


double hs_rp_wall_now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

void hs_rp_progress(repro_ctx *c, const char *fmt, ...) {
  if (!c->o->progress) return;
  char msg[512];
  int n = snprintf(msg, sizeof msg, "[%6.2f s] ", hs_rp_wall_now() - c->t0);
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(msg + n, sizeof msg - (size_t)n, fmt, ap);
  va_end(ap);
  c->o->progress(c->o->progress_ctx, msg);
}


void hs_rp_run_failed(repro_ctx *c, repro_run *u, const hs_error *err) {
  ++c->r->failures;
  if (c->first.code == HS_OK) {
    c->first.code = err->code;
    snprintf(c->first.msg, sizeof c->first.msg, "%.60s: %.400s", u->name, err->msg);
  }
  snprintf(u->why, sizeof u->why, "simulation %s failed: %.120s", u->name, err->msg);
  hs_rp_progress(c, "%s FAILED: %s", u->name, err->msg);
}

/* Creates and runs p; keep_record: 1 keeps the experiment in u->e. */
void hs_rp_run_params(repro_ctx *c, repro_run *u, const hs_experiment_params *p, int keep_record) {
  hs_error err = {0};
  double t = hs_rp_wall_now();
  u->ok = 0;
  if (hs_experiment_create(p, &u->e, &err) != HS_OK) {
    hs_rp_run_failed(c, u, &err);
    return;
  }
  int rc = hs_experiment_run(u->e, &err);
  ++c->nrun;
  if (rc != HS_OK) {
    hs_rp_run_failed(c, u, &err);
  } else {
    u->ok = 1;
    hs_experiment_summary(u->e, &u->s);
    hs_rp_progress(c, "%-34s %.3g s simulated in %.3g s", u->name, u->s.sim_time, hs_rp_wall_now() - t);
  }
  if (!keep_record || !u->ok) hs_experiment_free(&u->e);
}

void hs_rp_run_preset(repro_ctx *c, repro_run *u, const char *name) {
  memset(u, 0, sizeof *u);
  u->name = name;
  hs_experiment_params p;
  if (hs_experiment_preset(name, &p) != HS_OK) {
    snprintf(u->why, sizeof u->why, "not available: no preset '%s'", name);
    hs_rp_progress(c, "%-34s not available (no such preset)", name);
    return;
  }
  u->present = 1;
  hs_rp_run_params(c, u, &p, 1);
}

/* A column of the record as a new array times scale (free with free()). */
double *hs_rp_rec_column(const hs_record *rec, int col, double scale) {
  double *v = malloc(sizeof(double) * (size_t)(rec->nrow > 0 ? rec->nrow : 1));
  if (!v) return NULL;
  for (long k = 0; k < rec->nrow; ++k) v[k] = scale * rec->data[k * rec->ncol + col];
  return v;
}
