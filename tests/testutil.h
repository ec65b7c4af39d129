/* Shared helpers for hscara's cmocka tests. */
#ifndef HSCARA_TESTUTIL_H
#define HSCARA_TESTUTIL_H
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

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

#endif
