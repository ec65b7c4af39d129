/* Entry points for language bindings, core part (handles.h). */
#include "hscara/handles.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/metrics.h"

hs_experiment_params *hs_params_create(void) {
  hs_experiment_params *p = malloc(sizeof *p);
  if (p) hs_experiment_params_default(p);
  return p;
}

hs_experiment_params *hs_params_copy(const hs_experiment_params *p) {
  hs_experiment_params *q = malloc(sizeof *q);
  if (q) *q = *p;
  return q;
}

void hs_params_free(hs_experiment_params **p) {
  if (!p) return;
  free(*p);
  *p = NULL;
}

void hs_free(void *ptr) { free(ptr); }

void hs_experiment_metrics(const hs_experiment *e, double wall_time, double *values) {
  hs_summary s;
  hs_experiment_summary(e, &s);
  s.wall_time = wall_time;
  hs_summary_metrics(&s, values);
}

int hs_model_nx(const hs_model *m) { return m->nx; }

const char *hs_model_state_name(const hs_model *m, int i) {
  return i >= 0 && i < m->nx ? m->states[i].name : NULL;
}

const char *hs_model_state_unit(const hs_model *m, int i) {
  return i >= 0 && i < m->nx ? m->states[i].unit : NULL;
}

double hs_model_state_scale(const hs_model *m, int i) {
  return i >= 0 && i < m->nx ? m->states[i].scale : NAN;
}

double hs_model_command_max(const hs_model *m, int i) {
  return i == 0 || i == 1 ? m->valve[i].command_max : NAN;
}
