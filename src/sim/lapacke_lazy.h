/* LAPACKE, loaded on first use (lapacke_lazy.c): linking it made every hscara process load
 * LAPACK, BLAS and libgfortran at start (4,100 of the 9,200 symbol bindings of `hscara
 * list`), though only the linearisation and the Rosenbrock method without KLU call it.
 * Call hs_lapacke_load() first; the LAPACKE_* names below then go through the loaded
 * library, with LAPACKE's own prototypes. Include this instead of <lapacke.h>. */
#ifndef HSCARA_SIM_LAPACKE_LAZY_H
#define HSCARA_SIM_LAPACKE_LAZY_H

#include <lapacke.h>

#include "hscara/common.h"

typedef struct hs_lapacke {
  __typeof__(LAPACKE_dgeev) *dgeev;
  __typeof__(LAPACKE_zgesv) *zgesv;
  __typeof__(LAPACKE_dgetrf_work) *dgetrf_work;
  __typeof__(LAPACKE_dgetrs_work) *dgetrs_work;
} hs_lapacke;

/* The loaded library (once, thread-safe), or NULL with err (may be NULL) saying why. */
const hs_lapacke *hs_lapacke_load(hs_error *err);
/* set by a successful hs_lapacke_load; read only after one */
extern const hs_lapacke *hs_lapacke_api;

#define LAPACKE_dgeev (*hs_lapacke_api->dgeev)
#define LAPACKE_zgesv (*hs_lapacke_api->zgesv)
#define LAPACKE_dgetrf_work (*hs_lapacke_api->dgetrf_work)
#define LAPACKE_dgetrs_work (*hs_lapacke_api->dgetrs_work)

#endif
