/* Fault injection for output paths, as an LD_PRELOAD library (the way SQLite and Lua test
 * their I/O error paths without a full disk): the N-th call, among the calls that write
 * to, close or rename a file whose path contains a given string, fails, and with
 * "sticky" every later one too, as on a full disk.
 *
 * Environment:
 *   HSCARA_FAULT_MATCH   substring of the paths whose calls count (unset: no effect)
 *   HSCARA_FAULT_AT      N >= 1: the call that fails; 0 or unset: count only
 *   HSCARA_FAULT_STICKY  1 (default): calls after the N-th fail too; 0: only the N-th
 *   HSCARA_FAULT_ERRNO   ENOSPC (default), EIO or EPIPE
 *   HSCARA_FAULT_COUNT   file that receives the number of counted calls at exit
 * A program under the shim can also re-arm it between writes (hs_fault_arm, found with
 * dlsym), to loop over every N in one process.
 *
 * Intercepted: write, pwrite, pwrite64 (SQLite's), close, rename, fwrite, fputs, fputc,
 * fflush, fclose. The stdio
 * calls are the ones libraries make (matio, PLplot's cairo driver); glibc's own
 * internal writes under them are not interposable, so a failed fflush/fclose also
 * discards the stream's buffer (__fpurge), as a real failed flush loses the data. A
 * failed close closes the descriptor anyway (Linux semantics); a failed rename does not
 * rename. Standard input, output and error never count (messages must get out). */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdio_ext.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static const char *g_match;
static long g_at, g_count;
static int g_sticky = 1, g_errno = ENOSPC, g_ready;

static void init(void) {
  if (g_ready) return;
  g_ready = 1;
  g_match = getenv("HSCARA_FAULT_MATCH");
  if (g_match && !*g_match) g_match = NULL;
  const char *s = getenv("HSCARA_FAULT_AT");
  g_at = s ? atol(s) : 0;
  s = getenv("HSCARA_FAULT_STICKY");
  if (s) g_sticky = atoi(s) != 0;
  s = getenv("HSCARA_FAULT_ERRNO");
  if (s && strcmp(s, "EIO") == 0) g_errno = EIO;
  else if (s && strcmp(s, "EPIPE") == 0) g_errno = EPIPE;
}

/* Descriptors known to match (a readlink per call would make an exhaustive loop over a
 * MAT file's thousands of writes quadratic in time); forgotten when closed. */
enum { KNOWN = 1024 };
static unsigned char g_known[KNOWN];

static void forget(int fd) {
  if (fd >= 0 && fd < KNOWN) g_known[fd] = 0;
}

static int fd_matches(int fd) {
  if (!g_match || fd <= 2) return 0;
  if (fd < KNOWN && g_known[fd]) return 1;
  char link[64], path[4096];
  snprintf(link, sizeof link, "/proc/self/fd/%d", fd);
  ssize_t n = readlink(link, path, sizeof path - 1);
  if (n <= 0) return 0;
  path[n] = '\0';
  int hit = strstr(path, g_match) != NULL;
  if (hit && fd < KNOWN) g_known[fd] = 1;
  return hit;
}

/* For a program that loops over N itself: match (NULL: off), the failing call (0: none),
 * sticky, errno; the count starts again at 0. */
void hs_fault_arm(const char *match, long at, int sticky, int err);
void hs_fault_arm(const char *match, long at, int sticky, int err) {
  init();
  g_match = match;
  g_at = at;
  g_sticky = sticky;
  g_errno = err;
  g_count = 0;
}
long hs_fault_calls(void);
long hs_fault_calls(void) { return g_count; }

/* Counts a matching call; 1 if it is to fail (errno is then set). */
static int fault(int matches) {
  if (!matches) return 0;
  ++g_count;
  if (g_at > 0 && (g_count == g_at || (g_sticky && g_count > g_at))) {
    errno = g_errno;
    return 1;
  }
  return 0;
}

#define REAL(ret, name, args)                                                                  \
  static ret(*real_##name) args;                                                               \
  if (!real_##name) *(void **)(&real_##name) = dlsym(RTLD_NEXT, #name)

ssize_t write(int fd, const void *buf, size_t n) {
  REAL(ssize_t, write, (int, const void *, size_t));
  init();
  if (fault(fd_matches(fd))) return -1;
  return real_write(fd, buf, n);
}

ssize_t pwrite(int fd, const void *buf, size_t n, off_t off) {
  REAL(ssize_t, pwrite, (int, const void *, size_t, off_t));
  init();
  if (fault(fd_matches(fd))) return -1;
  return real_pwrite(fd, buf, n, off);
}

ssize_t pwrite64(int fd, const void *buf, size_t n, off64_t off) {
  REAL(ssize_t, pwrite64, (int, const void *, size_t, off64_t));
  init();
  if (fault(fd_matches(fd))) return -1;
  return real_pwrite64(fd, buf, n, off);
}

int close(int fd) {
  REAL(int, close, (int));
  init();
  int failing = fault(fd_matches(fd));
  forget(fd);
  int rc = real_close(fd);
  if (failing) {
    errno = g_errno;
    return -1;
  }
  return rc;
}

int rename(const char *a, const char *b) {
  REAL(int, rename, (const char *, const char *));
  init();
  if (fault(g_match && (strstr(a, g_match) || strstr(b, g_match)))) return -1;
  return real_rename(a, b);
}

size_t fwrite(const void *p, size_t size, size_t n, FILE *f) {
  REAL(size_t, fwrite, (const void *, size_t, size_t, FILE *));
  init();
  if (fault(fd_matches(fileno(f)))) return 0;
  return real_fwrite(p, size, n, f);
}

int fputs(const char *s, FILE *f) {
  REAL(int, fputs, (const char *, FILE *));
  init();
  if (fault(fd_matches(fileno(f)))) return EOF;
  return real_fputs(s, f);
}

int fputc(int c, FILE *f) {
  REAL(int, fputc, (int, FILE *));
  init();
  if (fault(fd_matches(fileno(f)))) return EOF;
  return real_fputc(c, f);
}

int fflush(FILE *f) {
  REAL(int, fflush, (FILE *));
  init();
  if (f && fault(fd_matches(fileno(f)))) {
    __fpurge(f);
    errno = g_errno;
    return EOF;
  }
  return real_fflush(f);
}

int fclose(FILE *f) {
  REAL(int, fclose, (FILE *));
  init();
  const int fd = fileno(f);
  const int failing = fault(fd_matches(fd));
  forget(fd);
  if (failing) {
    __fpurge(f);
    real_fclose(f);
    errno = g_errno;
    return EOF;
  }
  return real_fclose(f);
}

__attribute__((destructor)) static void report(void) {
  const char *out = getenv("HSCARA_FAULT_COUNT");
  if (!out || !g_match) return;
  REAL(ssize_t, write, (int, const void *, size_t));
  REAL(int, close, (int));
  int fd = open(out, O_WRONLY | O_CREAT | O_TRUNC, 0666);
  if (fd < 0) return;
  char buf[32];
  int n = snprintf(buf, sizeof buf, "%ld\n", g_count);
  if (real_write(fd, buf, (size_t)n) != n) g_count = -1;
  real_close(fd);
}
