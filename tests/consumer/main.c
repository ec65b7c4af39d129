/* A consumer of hscara built with add_subdirectory: the version it compiled against is
 * the version it runs with, and a preset builds into a model. */
#include <stdio.h>
#include <string.h>

#include <hscara/hscara.h>

int main(void) {
  hs_experiment_params p;
  hs_error err = {HS_OK, ""};
  hs_model *m = NULL;
  if (strcmp(hs_version(), HS_VERSION_STRING) != 0) {
    fprintf(stderr, "consumer: headers %s, library %s\n", HS_VERSION_STRING, hs_version());
    return 1;
  }
  if (hs_experiment_preset("arm-step", &p) || hs_model_create(&p.plant, &m, &err)) {
    fprintf(stderr, "consumer: %s\n", err.msg);
    return 1;
  }
  printf("consumer: hscara %s, arm-step plant with %d states\n", hs_version(), m->nx);
  hs_model_free(&m);
  return 0;
}
