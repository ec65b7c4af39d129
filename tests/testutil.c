#include "testutil.h"

#include <math.h>
#include <stdio.h>

void hs_assert_rel_(double a, double b, double tol, double floor_, const char *what,
                    const char *file, int line) {
  double scale = fabs(b) > floor_ ? fabs(b) : floor_;
  double err = fabs(a - b) / scale;
  if (!(err <= tol)) {
    print_error("%s:%d: %s = %.12g, expected %.12g (relative error %.3g > %.3g)\n", file, line,
                what, a, b, err, tol);
    _fail(file, line);
  }
}

double hs_test_uniform(uint64_t *s, double lo, double hi) {
  uint64_t x = *s;
  x ^= x >> 12;
  x ^= x << 25;
  x ^= x >> 27;
  *s = x;
  double u = (double)((x * 2685821657736338717ull) >> 11) * (1.0 / 9007199254740992.0);
  return lo + (hi - lo) * u;
}

#if defined(__has_feature)
#if __has_feature(address_sanitizer)
#define HS_TEST_ASAN 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__)
#define HS_TEST_ASAN 1
#endif

#ifdef HS_TEST_ASAN
/* PLplot's cairo driver leaves fontconfig's, libltdl's, cairo's and pango's caches
 * allocated at exit (not ours); LeakSanitizer reads this hook in every test. */
const char *__lsan_default_suppressions(void);
const char *__lsan_default_suppressions(void) {
  return "leak:libfontconfig.so\nleak:libltdl.so\nleak:libcairo.so\nleak:libpango\n";
}
#endif
