#define _POSIX_C_SOURCE 200809L
#include "outfile.h"

#include <ctype.h>
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdarg.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "hscara/io.h"

/* ---- registry of live temporaries, read by a signal handler ----
 * A slot is claimed (0 -> 1) by compare-and-swap, its path written, then published
 * (-> 2). The handler only reads published slots and only calls unlink(2), which is
 * async-signal-safe; lock-free atomics are too. More outputs open at once than slots
 * are still written correctly, only not removed on a signal. */
enum { SLOTS = 32 };
static char g_paths[SLOTS][4096];
static atomic_int g_state[SLOTS];

static int registry_add(const char *path) {
  for (int i = 0; i < SLOTS; ++i) {
    int expect = 0;
    if (atomic_compare_exchange_strong(&g_state[i], &expect, 1)) {
      snprintf(g_paths[i], sizeof g_paths[i], "%s", path);
      atomic_store(&g_state[i], 2);
      return i;
    }
  }
  return -1;
}

static void registry_remove(int slot) {
  if (slot >= 0) atomic_store(&g_state[slot], 0);
}

void hs_io_remove_temporaries(void) {
  for (int i = 0; i < SLOTS; ++i)
    if (atomic_load(&g_state[i]) == 2) unlink(g_paths[i]);
}

static const int k_cleanup_signals[] = {SIGINT, SIGTERM, SIGHUP};

static void on_fatal_signal(int sig) {
  hs_io_remove_temporaries();
  /* die of the same signal, so the parent sees it (shell status 128 + sig) */
  signal(sig, SIG_DFL);
  raise(sig); /* pending until the handler returns: the signal is blocked in here */
}

int hs_io_install_signal_cleanup(void) {
  struct sigaction sa;
  memset(&sa, 0, sizeof sa);
  sa.sa_handler = on_fatal_signal;
  sigemptyset(&sa.sa_mask);
  for (size_t i = 0; i < sizeof k_cleanup_signals / sizeof k_cleanup_signals[0]; ++i)
    sigaddset(&sa.sa_mask, k_cleanup_signals[i]);
  int rc = 0;
  for (size_t i = 0; i < sizeof k_cleanup_signals / sizeof k_cleanup_signals[0]; ++i) {
    struct sigaction old;
    if (sigaction(k_cleanup_signals[i], NULL, &old) != 0) {
      rc = -1;
      continue;
    }
    /* a signal the caller ignores (SIGHUP under nohup) or handles stays as it is */
    if ((old.sa_flags & SA_SIGINFO) || old.sa_handler != SIG_DFL) continue;
    if (sigaction(k_cleanup_signals[i], &sa, NULL) != 0) rc = -1;
  }
  return rc;
}

/* ---- the file ---- */

const char *hs_outfile_name(const hs_outfile *o) {
  return o->to_stdout ? "stdout" : o->final_path;
}

int hs_outfile_begin(hs_outfile *o, const char *path, hs_error *err) {
  o->tmp_path[0] = '\0';
  o->fd = -1;
  o->slot = -1;
  o->err = 0;
  o->len = 0;
  o->buf = NULL;
  o->to_stdout = strcmp(path, "-") == 0;
  if (snprintf(o->final_path, sizeof o->final_path, "%s", path) >= (int)sizeof o->final_path)
    return hs_error_set(err, HS_EIO, "%.200s...: path too long", path);
  o->buf = malloc(HS_OUTFILE_BUF);
  if (!o->buf) return hs_error_set(err, HS_ENOMEM, "%s: out of memory", path);
  if (o->to_stdout) {
    fflush(stdout); /* what stdio holds goes first */
    o->fd = STDOUT_FILENO;
    return HS_OK;
  }
  const char *slash = strrchr(path, '/');
  int dir_len = slash ? (int)(slash - path + 1) : 0;
  const char *base = slash ? slash + 1 : path;
  if (!*base) {
    free(o->buf);
    o->buf = NULL;
    return hs_error_set(err, HS_EIO, "%s: not a file name", path);
  }
  /* O_EXCL with 0666: the file gets the user's umask like any other output (mkstemp
   * would force 0600); the pid and a counter make the name unique */
  static atomic_uint counter;
  int e = 0;
  for (int attempt = 0; attempt < 100; ++attempt) {
    if (snprintf(o->tmp_path, sizeof o->tmp_path, "%.*s.%s.tmp-%ld-%u", dir_len, path, base,
                 (long)getpid(), atomic_fetch_add(&counter, 1u)) >= (int)sizeof o->tmp_path) {
      e = ENAMETOOLONG;
      break;
    }
    /* registered before it exists: a signal between open and registration would
     * otherwise leave it; unlinking a name not (yet) there is harmless */
    o->slot = registry_add(o->tmp_path);
    o->fd = open(o->tmp_path, O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (o->fd >= 0) return HS_OK;
    e = errno;
    registry_remove(o->slot);
    o->slot = -1;
    if (e != EEXIST) break;
  }
  o->tmp_path[0] = '\0';
  free(o->buf);
  o->buf = NULL;
  return hs_error_set(err, HS_EIO, "%s: cannot create a file there: %s", path, strerror(e));
}

/* write(2) until done; records the first error */
static int write_all(hs_outfile *o, const char *p, size_t n) {
  while (n > 0 && !o->err) {
    ssize_t w = write(o->fd, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      o->err = errno;
    } else if (w == 0) {
      o->err = EIO;
    } else {
      p += w;
      n -= (size_t)w;
    }
  }
  return o->err ? -1 : 0;
}

int hs_outfile_flush(hs_outfile *o) {
  if (o->err) return -1;
  int rc = write_all(o, o->buf, o->len);
  o->len = 0;
  return rc;
}

char *hs_outfile_space(hs_outfile *o, size_t n) {
  if (o->err || n > HS_OUTFILE_BUF) return NULL;
  if (HS_OUTFILE_BUF - o->len < n && hs_outfile_flush(o)) return NULL;
  return o->buf + o->len;
}

int hs_outfile_write(hs_outfile *o, const void *data, size_t n) {
  if (o->err) return -1;
  if (n > HS_OUTFILE_BUF - o->len) {
    if (hs_outfile_flush(o)) return -1;
    if (n > HS_OUTFILE_BUF) return write_all(o, data, n);
  }
  memcpy(o->buf + o->len, data, n);
  o->len += n;
  return 0;
}

int hs_outfile_puts(hs_outfile *o, const char *s) { return hs_outfile_write(o, s, strlen(s)); }

int hs_outfile_printf(hs_outfile *o, const char *fmt, ...) {
  char small[1024];
  va_list ap;
  va_start(ap, fmt);
  int n = vsnprintf(small, sizeof small, fmt, ap);
  va_end(ap);
  if (n < 0) return -1;
  if ((size_t)n < sizeof small) return hs_outfile_write(o, small, (size_t)n);
  char *big = malloc((size_t)n + 1);
  if (!big) {
    if (!o->err) o->err = ENOMEM;
    return -1;
  }
  va_start(ap, fmt);
  vsnprintf(big, (size_t)n + 1, fmt, ap);
  va_end(ap);
  int rc = hs_outfile_write(o, big, (size_t)n);
  free(big);
  return rc;
}

int hs_outfile_truncate(hs_outfile *o) {
  if (o->err) return -1;
  o->len = 0;
  if (ftruncate(o->fd, 0) != 0 || lseek(o->fd, 0, SEEK_SET) != 0) o->err = errno;
  return o->err ? -1 : 0;
}

int hs_outfile_commit(hs_outfile *o, hs_error *err) {
  hs_outfile_flush(o);
  if (o->to_stdout) {
    o->fd = -1;
    free(o->buf);
    o->buf = NULL;
    if (o->err) return hs_error_set(err, HS_EIO, "stdout: write failed: %s", strerror(o->err));
    return HS_OK;
  }
  if (o->fd >= 0) {
    if (close(o->fd) != 0 && !o->err) o->err = errno;
    o->fd = -1;
  }
  if (o->err) {
    int e = o->err;
    hs_outfile_abort(o);
    return hs_error_set(err, HS_EIO, "%s: write failed: %s", o->final_path, strerror(e));
  }
  if (rename(o->tmp_path, o->final_path) != 0) {
    int e = errno;
    hs_outfile_abort(o);
    return hs_error_set(err, HS_EIO, "%s: cannot rename the finished file into place: %s",
                        o->final_path, strerror(e));
  }
  registry_remove(o->slot);
  o->slot = -1;
  o->tmp_path[0] = '\0';
  free(o->buf);
  o->buf = NULL;
  return HS_OK;
}

void hs_outfile_abort(hs_outfile *o) {
  if (o->to_stdout) {
    o->fd = -1;
  } else if (o->fd >= 0) {
    close(o->fd);
    o->fd = -1;
  }
  if (o->tmp_path[0]) unlink(o->tmp_path);
  o->tmp_path[0] = '\0';
  registry_remove(o->slot);
  o->slot = -1;
  free(o->buf);
  o->buf = NULL;
}

int hs_outfile_fail(hs_outfile *o, hs_error *err, const char *what) {
  char name[4096];
  snprintf(name, sizeof name, "%s", hs_outfile_name(o));
  hs_outfile_abort(o);
  return hs_error_set(err, HS_EIO, "%s: %s", name, what);
}

int hs_write_text(const char *path, const char *text, size_t n, hs_error *err) {
  hs_outfile o;
  int rc = hs_outfile_begin(&o, path, err);
  if (rc) return rc;
  hs_outfile_write(&o, text, n);
  return hs_outfile_commit(&o, err);
}

void hs_mat_identifier(const char *name, char *out, size_t n) {
  size_t j = 0;
  if (n == 0) return;
  if (!isalpha((unsigned char)name[0]) && j + 1 < n) out[j++] = 'c';
  for (size_t i = 0; name[i] && j + 1 < n && j < 63; ++i) {
    unsigned char c = (unsigned char)name[i];
    out[j++] = (char)(isalnum(c) ? c : '_');
  }
  out[j] = '\0';
}
