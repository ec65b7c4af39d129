/* Shared libraries loaded on first use (lazy_lib.h). */
#include "lazy_lib.h"

#include <dlfcn.h>
#include <stdio.h>
#include <string.h>

/* pthread_once takes no argument: the library being loaded is passed through this
 * (loads are serialised by a mutex, so one variable serves every library) */
static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static hs_lazy_lib *loading;

static void load(void) {
  hs_lazy_lib *lib = loading;
  void *h = dlopen(lib->soname, RTLD_NOW | RTLD_LOCAL);
  if (!h) {
    const char *e = dlerror();
    snprintf(lib->why, sizeof lib->why, "%s", e ? e : "cannot be loaded");
    return;
  }
  for (size_t k = 0; lib->syms[k]; ++k) {
    void *p = dlsym(h, lib->syms[k]);
    if (!p) {
      snprintf(lib->why, sizeof lib->why, "%s has no %s", lib->soname, lib->syms[k]);
      return;
    }
    lib->slots[k] = p;
  }
  lib->ok = 1; /* the library stays loaded for the life of the process */
}

int hs_lazy_lib_load(hs_lazy_lib *lib) {
  pthread_mutex_lock(&lock);
  loading = lib;
  pthread_once(&lib->once, load);
  pthread_mutex_unlock(&lock);
  return lib->ok;
}
