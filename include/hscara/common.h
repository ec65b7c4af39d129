/* hscara: shared definitions (status codes, error record, physical constants).
 *
 * Errors come in two tiers:
 *   - misuse and bad input: a function returns a negative HS_E* code and fills an
 *     hs_error with a message that names the place and the value;
 *   - numerical trouble inside a simulation (NaN, runaway state): the run loop stops at
 *     once and reports time, state name and last good value (HS_EDIVERGED).
 * A derivative callback returns 0 on success, > 0 for a recoverable failure (an adaptive
 * solver may retry with a smaller step) and < 0 for a fatal one, as SUNDIALS expects. */
#ifndef HSCARA_COMMON_H
#define HSCARA_COMMON_H

/* No floating-point contraction (a*b+c fused into one rounding) in any hscara source:
 * results must not depend on the compiler or its flags. Clang honours the standard
 * pragma (every hscara file includes this header; without it Clang contracts wherever
 * the target has FMA). GCC ignores the pragma: the build passes -ffp-contract=off to
 * every compile and link step, and where the flags enable FMA (-march=native, -mfma)
 * it also turns GCC's SLP vectoriser off, which fuses add/sub pairs into vfmaddsub
 * despite the option (CMakeLists.txt, docs/model.md). FMA instructions stay available
 * to code that asks for them (no -mno-fma). On baseline x86-64 neither compiler has an
 * FMA instruction to contract into, so scripts/compare_builds.sh's gcc/clang record
 * comparison holds there with or without the option; the option is what keeps builds
 * for FMA targets (-march=native, aarch64) the same. */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

enum hs_status {
  HS_OK = 0,
  HS_EINVAL = -1,       /* a parameter or argument out of range */
  HS_ENOMEM = -2,       /* allocation failed at creation */
  HS_EUNREACHABLE = -3, /* a Cartesian point outside the workspace */
  HS_EDIVERGED = -4,    /* the simulation produced NaN/Inf or left its physical bounds */
  HS_EIO = -5,          /* file could not be read or written */
  HS_EPARSE = -6,       /* malformed input file */
  HS_ESOLVER = -7       /* the ODE solver failed */
};

#define HS_ERRMSG_LEN 512

typedef struct hs_error {
  int code;                    /* one of enum hs_status */
  char msg[HS_ERRMSG_LEN];     /* human-readable: what, where, which value, which unit */
} hs_error;

/* Sets err (if not NULL) and returns code. printf-style message. */
int hs_error_set(hs_error *err, int code, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
const char *hs_status_name(int code);

/* Standard atmosphere, Pa. Pressures inside hscara are absolute; parameters that a
 * person reads off a gauge (supply, tank) are given as gauge pressure and converted. */
#define HS_P_ATM 101325.0
#define HS_PI 3.14159265358979323846
#define HS_DEG (HS_PI / 180.0)

/* A named state of a component's memory, by reference: what a controller, estimator or
 * filter carries from one sample to the next, for the drivers that need it as a vector
 * (the linearisation of the sampled loop, loop.h). */
#define HS_STATE_REF_NAME_LEN 24
typedef struct hs_state_ref {
  char name[HS_STATE_REF_NAME_LEN]; /* e.g. "pid1_integral" */
  const char *unit;                 /* "rad", "V or A", ... */
  double scale;                     /* nominal magnitude (difference steps) */
  double *value;                    /* where it lives */
} hs_state_ref;

#ifdef __cplusplus
}
#endif
#endif
