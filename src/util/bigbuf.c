/* Large buffers: see bigbuf.h. */
#define _GNU_SOURCE
#include "bigbuf.h"

#include <stdlib.h>
#if defined(__linux__)
#include <sys/mman.h>
#endif

#define HS_HUGE_PAGE ((size_t)2 << 20)

void *hs_bigbuf_alloc(size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  if (bytes >= HS_HUGE_PAGE) {
    void *p = NULL;
    /* whole huge pages, so that the tail is one too */
    const size_t n = (bytes + HS_HUGE_PAGE - 1) / HS_HUGE_PAGE * HS_HUGE_PAGE;
    if (posix_memalign(&p, HS_HUGE_PAGE, n) == 0) {
      (void)madvise(p, n, MADV_HUGEPAGE); /* advice: a refusal leaves ordinary pages */
      return p;
    }
  }
#endif
  return malloc(bytes);
}
