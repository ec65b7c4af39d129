/* libzip loaded on first use (zip_lazy.h). */
#if HS_HAVE_LIBZIP
#include "zip_lazy.h"

#include <stdio.h>
#include <string.h>

#include "sim/lazy_lib.h"

#ifndef HS_ZIP_SONAME
#define HS_ZIP_SONAME "libzip.so"
#endif

const hs_zip *hs_zip_api = NULL;

#define HS_ZIP_NAME(n) "zip_" #n,
static const char *const names[] = {HS_ZIP_FUNCS(HS_ZIP_NAME) NULL};
#undef HS_ZIP_NAME
static void *slots[sizeof names / sizeof names[0]];
static hs_lazy_lib lib = {HS_ZIP_SONAME, names, slots, PTHREAD_ONCE_INIT, 0, {0}};
static hs_zip api;
static pthread_once_t once = PTHREAD_ONCE_INIT;

/* the addresses into typed pointers (memcpy: see src/io/plplot_lazy.c) */
static void fill(void) {
  size_t k = 0;
#define HS_ZIP_COPY(n) memcpy(&api.n, &slots[k++], sizeof(void *));
  HS_ZIP_FUNCS(HS_ZIP_COPY)
#undef HS_ZIP_COPY
  hs_zip_api = &api;
}

const hs_zip *hs_zip_load(hs_error *err) {
  if (!hs_lazy_lib_load(&lib)) {
    hs_error_set(err, HS_EIO, "FMUs are packed with libzip (Debian libzip4): %s", lib.why);
    return NULL;
  }
  pthread_once(&once, fill);
  return hs_zip_api;
}
#else
typedef int hs_zip_lazy_unused; /* built without libzip: hscara fmu says so */
#endif
