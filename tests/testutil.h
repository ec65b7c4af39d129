/* Shared helpers for hscara's cmocka tests. */
#ifndef HSCARA_TESTUTIL_H
#define HSCARA_TESTUTIL_H
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

/* |a - b| <= tol * max(|b|, floor), with a message naming what was compared. */
#define assert_rel(a, b, tol, floor_) hs_assert_rel_((a), (b), (tol), (floor_), #a, __FILE__, __LINE__)
void hs_assert_rel_(double a, double b, double tol, double floor_, const char *what,
                    const char *file, int line);

/* Deterministic uniform random numbers in [lo, hi) (xorshift64*, seeded). */
double hs_test_uniform(uint64_t *state, double lo, double hi);

#endif
