/* Heap-allocated studies for callers that cannot size struct hs_study themselves
 * (language bindings through a foreign-function interface, e.g. the Python package's
 * ctypes). The same reading and validation as hs_study_read_file/_string. */
#include <stdlib.h>

#include "hscara/study.h"

int hs_study_open(const char *path, const char *text, const char *dir, hs_study **out,
                  hs_error *err) {
  *out = NULL;
  if ((path == NULL) == (text == NULL))
    return hs_error_set(err, HS_EINVAL, "hs_study_open: give a file path or a text, not %s",
                        path ? "both" : "neither");
  hs_study *s = calloc(1, sizeof *s);
  if (!s) return hs_error_set(err, HS_ENOMEM, "hs_study_open: out of memory");
  int rc = path ? hs_study_read_file(path, s, err) : hs_study_read_string(text, "study", dir, s, err);
  if (rc != HS_OK) {
    hs_study_free(s);
    free(s);
    return rc;
  }
  *out = s;
  return HS_OK;
}

void hs_study_close(hs_study **s) {
  if (!s || !*s) return;
  hs_study_free(*s);
  free(*s);
  *s = NULL;
}
