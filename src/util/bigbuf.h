/* Large buffers (a run's record: megabytes, written once per output row). */
#ifndef HS_BIGBUF_H
#define HS_BIGBUF_H
#include <stddef.h>

/* bytes of uninitialised memory, or NULL; freed with free(). At 2 MiB and more the block
 * is aligned to 2 MiB and offered to the kernel for transparent huge pages (Linux
 * madvise MADV_HUGEPAGE, where the kernel's policy is "madvise" or "always"): the record
 * of a 1 s run at 0.1 ms, 3 MB, is then faulted in as two pages instead of 730, which on
 * a virtual machine (about 15 us per fault) is 10 ms of a 60 ms process. Elsewhere, or
 * when refused, an ordinary block. */
void *hs_bigbuf_alloc(size_t bytes);

#endif
