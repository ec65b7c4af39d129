/* Shared libraries loaded on first use: one dlopen per library and process, thread-safe,
 * the reason kept when it fails. PLplot and SQLite (src/io/plplot_lazy.h, sqlite_lazy.h)
 * and LAPACKE (src/sim/lapacke_lazy.h) are loaded so, as libmatio is (src/io/matio_lazy.c),
 * and the MPI driver's module (src/study/mpi): linked, every hscara process loaded them
 * and their dependencies at start (22e6 of the 34e6 instructions of `hscara list`). */
#ifndef HSCARA_SIM_LAZY_LIB_H
#define HSCARA_SIM_LAZY_LIB_H

#include <pthread.h>
#include <stddef.h>

typedef struct hs_lazy_lib {
  const char *soname;      /* what dlopen opens */
  const char *const *syms; /* the symbols to resolve, NULL-terminated */
  void **slots;            /* where their addresses go, one per symbol (same order) */
  pthread_once_t once;
  int ok;                  /* 1 once every symbol resolved */
  char why[512];           /* the loader's reason when not */
} hs_lazy_lib;

/* Loads lib once (later calls return at once). Returns 1 when every symbol resolved,
 * 0 with lib->why saying why not. */
int hs_lazy_lib_load(hs_lazy_lib *lib);

#endif
