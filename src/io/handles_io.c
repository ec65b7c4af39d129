/* Entry points for language bindings, io part (handles.h): the scenario as text, the
 * method's key. */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>

#include "hscara/handles.h"
#include "hscara/io.h"

char *hs_scenario_to_text(const hs_experiment_params *p, const char *title) {
  char *buf = NULL;
  size_t len = 0;
  FILE *f = open_memstream(&buf, &len);
  if (!f) return NULL;
  int rc = hs_scenario_write(f, p, title);
  if (fclose(f) != 0 || rc) {
    free(buf);
    return NULL;
  }
  return buf;
}

const char *hs_experiment_solver_method(const hs_experiment *e) {
  hs_summary s;
  hs_experiment_summary(e, &s);
  return hs_solver_method_key(s.method);
}
