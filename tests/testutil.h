/* Shared helpers for hscara's cmocka tests. */
#ifndef HSCARA_TESTUTIL_H
#define HSCARA_TESTUTIL_H
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include "hscara/common.h"

/* HS_TEST_ASAN: defined in a build under AddressSanitizer (GCC or clang). */
#if defined(__SANITIZE_ADDRESS__)
#define HS_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define HS_TEST_ASAN 1
#endif
#endif

/* |a - b| <= tol * max(|b|, floor), with a message naming what was compared. */
#define assert_rel(a, b, tol, floor_) hs_assert_rel_((a), (b), (tol), (floor_), #a, __FILE__, __LINE__)
void hs_assert_rel_(double a, double b, double tol, double floor_, const char *what,
                    const char *file, int line);

/* Deterministic uniform random numbers in [lo, hi) (xorshift64*, seeded). */
double hs_test_uniform(uint64_t *state, double lo, double hi);

/* Energy (J) stored in the oil of the four chambers for constant bulk modulus beta, each
 * chamber's oil mass fixed and its energy referenced to p_ref[2i] (A) and p_ref[2i+1]
 * (B) of actuator i (derivation in tests/test_energy.c):
 *   E = V [ (p_ref + beta) exp((p - p_ref)/beta) - (p + beta) ]. */
struct hs_model;
double hs_test_hydraulic_energy(const struct hs_model *m, const double *x,
                                const double p_ref[4], double beta);
/* Mechanical (hs_model_mechanical_energy) plus that hydraulic energy, J. */
double hs_test_total_energy(const struct hs_model *m, const double *x, const double p_ref[4],
                            double beta);

/* The whole file, NUL-terminated (malloc'd; its length in *n if n); NULL if it cannot
 * be read. */
char *hs_test_read_file(const char *path, size_t *n);
/* Entries of a directory other than . and ..; -1 if it cannot be opened. */
int hs_test_count_entries(const char *dir);
/* The hscara tool as an absolute path ($HSCARA_BIN/hscara, relative to the working
 * directory if not absolute) into out; asserts it fits. */
void hs_test_tool_path(char *out, size_t n);
/* Gives the processes a test starts (hscara drawing with PLplot's cairo driver) the same
 * LeakSanitizer suppressions as the tests' own: writes dir/lsan.supp and sets
 * LSAN_OPTIONS. 0 on success. */
int hs_test_lsan_for_children(const char *dir);
/* The whole file as a NUL-terminated string (malloc'd), or NULL. */
char *hs_test_slurp(const char *path);
/* Asserts that msg contains every fragment of the NULL-terminated list ap; what names the
 * case in the failure message. */
void hs_test_expect_fragments(const char *msg, const char *what, va_list ap);

/* A fresh scratch directory /tmp/hscara_TAG_XXXXXX in dir[n] (0 on success), and its
 * removal with everything in it (0 on success): cmocka group setup and teardown. */
int hs_test_scratch_make(char *dir, size_t n, const char *tag);
int hs_test_scratch_remove(const char *dir);

/* Asserts that hs_experiment_create refuses p with a message (qualified to the registry's
 * key names) that contains needle; prints the message otherwise. */
struct hs_experiment_params;
void hs_test_expect_create_error(const struct hs_experiment_params *p, const char *needle);
/* p created and run to its end (the test fails with the message otherwise); the caller
 * frees it */
struct hs_experiment *hs_test_run_experiment(const struct hs_experiment_params *p);

/* ---- hostile input (test_scenario_hostile.c, test_study_hostile.c) */

/* What a read returned: its code and, on failure, its message. */
typedef struct hs_test_outcome {
  int rc;
  char msg[HS_ERRMSG_LEN];
} hs_test_outcome;
/* Runs fn(arg, err) in a child process that alarm() kills after seconds, so that a hang
 * fails the test instead of stalling the suite; asserts that the child ran to the end. */
hs_test_outcome hs_test_guarded(int (*fn)(const void *arg, hs_error *err), const void *arg,
                                unsigned seconds);
/* Asserts o->rc == code, a message of some length, and every fragment of the
 * NULL-terminated list ap in it; what names the case. */
void hs_test_expect_outcome(const hs_test_outcome *o, int code, const char *what, va_list ap);

/* A growing text buffer for generated inputs ({0} is empty; free s). */
typedef struct hs_test_text {
  char *s;
  size_t len, cap;
} hs_test_text;
/* Appends printf-style. */
void hs_test_put(hs_test_text *t, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
/* "Billion laughs" YAML (malloc'd): 10 levels of 9 aliases, ~450 bytes, 10^9 nodes if
 * expanded. */
char *hs_test_alias_bomb(void);

/* hs_test_tool_path's path, in a buffer of its own. */
const char *hs_test_bin(void);
/* Runs a shell command line in dir, its stderr into dir/err.txt; returns the exit status. */
int hs_test_sh(const char *dir, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
/* Asserts that dir/err.txt (from hs_test_sh) contains frag. */
void hs_test_expect_stderr(const char *dir, const char *frag);
/* Writes len bytes to path (asserting success). */
void hs_test_write_file(const char *path, const void *data, size_t len);


/* A loop's memory round trip: from the loop's initial state, 200 samples 10 us apart from
 * 0.02 s, the memory saved, chamber A of joint 1 raised by 0.1 MPa, two samples (0.03 s,
 * 0.03001 s), the memory restored and the same two samples again: the commands must be
 * equal to the bit. Also asserts that the states named in names[0..nnames) are exposed. */
struct hs_loop;
void hs_test_loop_memory_roundtrip(struct hs_loop *L, const char *const *names, int nnames);

#endif
