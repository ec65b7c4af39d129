/* PLplot loaded on first use (plplot_lazy.h). */
#include "plplot_lazy.h"

#include <stdio.h>
#include <string.h>

#include "../sim/lazy_lib.h"

#ifndef HS_PLPLOT_SONAME
#define HS_PLPLOT_SONAME "libplplot.so"
#endif

const hs_plplot *hs_plplot_api = NULL;

#define HS_PLPLOT_NAME(n) "c_" #n,
static const char *const names[] = {HS_PLPLOT_FUNCS(HS_PLPLOT_NAME) NULL};
#undef HS_PLPLOT_NAME
static void *slots[sizeof names / sizeof names[0]];
static hs_lazy_lib lib = {HS_PLPLOT_SONAME, names, slots, PTHREAD_ONCE_INIT, 0, {0}};
static hs_plplot api;
static pthread_once_t once = PTHREAD_ONCE_INIT;

/* the addresses into typed pointers (POSIX: a void * holding a function address converts
 * back; memcpy keeps the conversion defined in ISO C) */
static void fill(void) {
  size_t k = 0;
#define HS_PLPLOT_COPY(n) memcpy(&api.n##_, &slots[k++], sizeof(void *));
  HS_PLPLOT_FUNCS(HS_PLPLOT_COPY)
#undef HS_PLPLOT_COPY
  hs_plplot_api = &api;
}

const hs_plplot *hs_plplot_load(hs_error *err) {
  if (!hs_lazy_lib_load(&lib)) {
    hs_error_set(err, HS_EIO, "figures need PLplot (Debian libplplot17): %s", lib.why);
    return NULL;
  }
  pthread_once(&once, fill);
  return hs_plplot_api;
}
