/* LAPACKE loaded on first use (lapacke_lazy.h). */
#include "lapacke_lazy.h"

#include <stdio.h>
#include <string.h>

#include "lazy_lib.h"

#ifndef HS_LAPACKE_SONAME
#define HS_LAPACKE_SONAME "liblapacke.so"
#endif

const hs_lapacke *hs_lapacke_api = NULL;

static const char *const names[] = {"LAPACKE_dgeev", "LAPACKE_zgesv", "LAPACKE_dgetrf_work",
                                    "LAPACKE_dgetrs_work", NULL};
static void *slots[sizeof names / sizeof names[0]];
static hs_lazy_lib lib = {HS_LAPACKE_SONAME, names, slots, PTHREAD_ONCE_INIT, 0, {0}};
static hs_lapacke api;
static pthread_once_t once = PTHREAD_ONCE_INIT;

/* the addresses into typed pointers (memcpy: see src/io/plplot_lazy.c) */
static void fill(void) {
  memcpy(&api.dgeev, &slots[0], sizeof(void *));
  memcpy(&api.zgesv, &slots[1], sizeof(void *));
  memcpy(&api.dgetrf_work, &slots[2], sizeof(void *));
  memcpy(&api.dgetrs_work, &slots[3], sizeof(void *));
  hs_lapacke_api = &api;
}

const hs_lapacke *hs_lapacke_load(hs_error *err) {
  if (!hs_lazy_lib_load(&lib)) {
    hs_error_set(err, HS_EIO, "this needs LAPACKE (Debian liblapacke): %s", lib.why);
    return NULL;
  }
  pthread_once(&once, fill);
  return hs_lapacke_api;
}
