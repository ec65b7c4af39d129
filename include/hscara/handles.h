/* hscara handles: entry points for language bindings (the Python package `hscara` uses
 * them through ctypes) and for any program that should not depend on the layout of
 * hscara's structs. Everything here is a thin layer over the other headers: heap-made
 * parameter sets, the scenario as text in memory, a run's summary as the metrics table
 * (metrics.h), and a model's state table by index.
 *
 * Ownership: hs_params_create / hs_params_copy return a parameter set that the caller
 * frees with hs_params_free; hs_scenario_to_text returns a string the caller frees with
 * hs_free. Errors as everywhere (docs/api.md): a negative HS_E* code and a message in
 * the caller's hs_error. */
#ifndef HSCARA_HANDLES_H
#define HSCARA_HANDLES_H

#include <stddef.h>

#include "hscara/common.h"
#include "hscara/experiment.h"
#include "hscara/plant.h"

#ifdef __cplusplus
extern "C" {
#endif

/* A parameter set holding the built-in default experiment; NULL if out of memory. */
hs_experiment_params *hs_params_create(void);
/* A copy of p; NULL if out of memory. */
hs_experiment_params *hs_params_copy(const hs_experiment_params *p);
void hs_params_free(hs_experiment_params **p); /* NULL-safe; sets *p = NULL */

/* The complete scenario as YAML text (`hscara params`), title as its first comment line
 * (may be NULL); NULL if out of memory. Free with hs_free. */
char *hs_scenario_to_text(const hs_experiment_params *p, const char *title);
/* Frees memory that an hs_* function returned for the caller to free. NULL-safe. */
void hs_free(void *ptr);

/* The summary of e's last run as the metrics table's values (values[hs_metric_count()],
 * metrics.h), with the run's wall time (s; 0 if not measured). */
void hs_experiment_metrics(const hs_experiment *e, double wall_time, double *values);
/* The solver.method key of the method e's last run stepped with (what auto took: "ab3"
 * or "heun"; otherwise the method set), as the machine summary's solver_method. */
const char *hs_experiment_solver_method(const hs_experiment *e);

/* A model's state table by index (0 <= i < hs_model_nx(m)): name, SI unit and nominal
 * size, as the state's component declared it (common.h): the scale the solvers use for
 * the state (supply pressure for Pa, 1 rad, 1 rad/s, the valve's rated current for A, 1
 * for the spool stroke, the spool's natural frequency for its rate). NULL / NaN outside
 * the range. */
int hs_model_nx(const hs_model *m);
const char *hs_model_state_name(const hs_model *m, int i);
const char *hs_model_state_unit(const hs_model *m, int i);
double hs_model_state_scale(const hs_model *m, int i);
/* The largest command valve i (0, 1) accepts (V or A, per coil mode): the saturation
 * applied to u in hs_plant_deriv. NaN for another i. */
double hs_model_command_max(const hs_model *m, int i);

#ifdef __cplusplus
}
#endif
#endif
