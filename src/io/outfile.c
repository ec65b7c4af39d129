#define _XOPEN_SOURCE 700 /* realpath, S_ISVTX (and POSIX 2008) */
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
#include <sys/stat.h>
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

/* ---- where an output goes (outfile.h) ---- */

const char *hs_outfile_name(const hs_outfile *o) {
  return o->to_stdout ? "stdout" : o->final_path;
}

/* The directory part of path ("." for a bare name), into dir. */
static void dir_part(const char *path, char *dir, size_t n) {
  const char *slash = strrchr(path, '/');
  if (!slash) snprintf(dir, n, ".");
  else if (slash == path) snprintf(dir, n, "/");
  else snprintf(dir, n, "%.*s", (int)(slash - path), path);
}

/* 1 if dir is this process's descriptor directory (/proc/self/fd, /dev/fd, a thread's
 * /proc/PID/task/TID/fd). */
static int own_fd_dir(const char *dir) {
  char real[4096];
  if (!realpath(dir, real)) return 0;
  char self[64];
  int k = snprintf(self, sizeof self, "/proc/%ld/", (long)getpid());
  if (strncmp(real, self, (size_t)k) != 0) return 0;
  const char *rest = real + k;
  if (strcmp(rest, "fd") == 0) return 1;
  if (strncmp(rest, "task/", 5) != 0) return 0;
  rest += 5;
  while (*rest >= '0' && *rest <= '9') ++rest;
  return strcmp(rest, "/fd") == 0;
}

/* Follows the symbolic link at path, link by link. Returns 1 with *fdnum when a link of
 * the chain is one of this process's descriptors (/dev/stdout -> /proc/self/fd/1), 0
 * when the chain may be followed, or an error: a link of another user in a sticky,
 * world-writable directory (the kernel's fs.protected_symlinks rule, applied here too
 * because a file behind a link is replaced by rename, not opened). */
static int follow_links(const char *path, int *fdnum, hs_error *err) {
  char cur[4096], next[8192], dir[4096];
  snprintf(cur, sizeof cur, "%s", path);
  for (int hop = 0; hop < 40; ++hop) {
    struct stat ls, ds;
    if (lstat(cur, &ls) != 0 || !S_ISLNK(ls.st_mode)) return 0;
    dir_part(cur, dir, sizeof dir);
    const char *base = strrchr(cur, '/') ? strrchr(cur, '/') + 1 : cur;
    if (own_fd_dir(dir)) {
      char *end;
      long fd = strtol(base, &end, 10);
      if (*base && !*end && fd >= 0 && fd < 1 << 20) {
        *fdnum = (int)fd;
        return 1;
      }
    }
    if (stat(dir, &ds) == 0 && (ds.st_mode & S_ISVTX) && (ds.st_mode & S_IWOTH) &&
        ls.st_uid != geteuid() && ls.st_uid != ds.st_uid)
      return hs_error_set(err, HS_EIO,
                          "%s: a symbolic link of another user (uid %ld) in the shared "
                          "directory %s: not followed (give the file's own name)",
                          path, (long)ls.st_uid, dir);
    char target[4096];
    ssize_t k = readlink(cur, target, sizeof target - 1);
    if (k < 0) return 0;
    target[k] = '\0';
    if (target[0] == '/') snprintf(next, sizeof next, "%s", target);
    else snprintf(next, sizeof next, "%s/%s", dir, target);
    if (snprintf(cur, sizeof cur, "%s", next) >= (int)sizeof cur) return 0;
  }
  return 0; /* stat() says ELOOP */
}

static const char *kind_of(mode_t m) {
  return S_ISDIR(m)    ? "a directory"
         : S_ISBLK(m)  ? "a block device"
         : S_ISSOCK(m) ? "a socket"
                       : "not a regular file";
}

/* Opens a FIFO or character device as it is: no O_CREAT, no O_TRUNC. A FIFO waits for
 * its reader here, as a shell redirection does. */
static int open_stream(hs_outfile *o, const char *path, hs_error *err) {
  int fd;
  do fd = open(path, O_WRONLY | O_NOCTTY | O_CLOEXEC);
  while (fd < 0 && errno == EINTR);
  if (fd < 0)
    return hs_error_set(err, HS_EIO, "%s: cannot write there: %s", path, strerror(errno));
  struct stat st;
  if (fstat(fd, &st) != 0 || !(S_ISFIFO(st.st_mode) || S_ISCHR(st.st_mode))) {
    close(fd);
    return hs_error_set(err, HS_EIO, "%s: changed while it was opened: not written", path);
  }
  o->fd = fd;
  o->own_fd = 1;
  o->stream = 1;
  return HS_OK;
}

/* Decides where the output goes (outfile.h): sets o->dest for a file, or opens the
 * stream. */
static int classify(hs_outfile *o, const char *path, hs_error *err) {
  snprintf(o->dest, sizeof o->dest, "%s", path);
  struct stat st;
  if (lstat(path, &st) != 0 || S_ISREG(st.st_mode)) return HS_OK; /* creating says why not */
  if (S_ISFIFO(st.st_mode) || S_ISCHR(st.st_mode)) return open_stream(o, path, err);
  if (!S_ISLNK(st.st_mode))
    return hs_error_set(err, HS_EIO, "%s: %s: no output is written over it", path,
                        kind_of(st.st_mode));
  int fdnum = -1;
  int rc = follow_links(path, &fdnum, err);
  if (rc < 0) return rc;
  if (rc == 1) { /* the descriptor as it stands: its offset, its O_APPEND */
    int fl = fcntl(fdnum, F_GETFL);
    if (fl < 0 || (fl & O_ACCMODE) == O_RDONLY)
      return hs_error_set(err, HS_EIO, "%s: descriptor %d is not open for writing", path,
                          fdnum);
    if (fdnum == STDOUT_FILENO) fflush(stdout);
    if (fdnum == STDERR_FILENO) fflush(stderr);
    o->fd = fdnum;
    o->stream = 1;
    return HS_OK;
  }
  if (stat(path, &st) != 0)
    return hs_error_set(err, HS_EIO, "%s: a symbolic link to %s: %s", path,
                        errno == ENOENT ? "nothing (hscara makes no file through a link)"
                                        : "where it cannot look",
                        strerror(errno));
  if (S_ISFIFO(st.st_mode) || S_ISCHR(st.st_mode)) return open_stream(o, path, err);
  if (!S_ISREG(st.st_mode))
    return hs_error_set(err, HS_EIO, "%s: a symbolic link to %s: no output is written over it",
                        path, kind_of(st.st_mode));
  if (!realpath(path, o->dest))
    return hs_error_set(err, HS_EIO, "%s: cannot resolve the symbolic link: %s", path,
                        strerror(errno));
  return HS_OK;
}

/* Creates `DIR/.BASE.tmp-PID-N` (or, with scratch, `DIR/hscara-BASE.tmp-PID-N`)
 * exclusively and opens it in o->fd: registered before it exists, since a signal
 * between open and registration would otherwise leave it (unlinking a name not there
 * is harmless). 0666: the file gets the user's umask like any other output (mkstemp
 * would force 0600); the pid and a counter make the name unique. */
static int create_temp(hs_outfile *o, const char *dir, const char *base, int scratch) {
  static atomic_uint counter;
  int e = 0;
  for (int attempt = 0; attempt < 100; ++attempt) {
    if (snprintf(o->tmp_path, sizeof o->tmp_path, "%s%s%s%s.tmp-%ld-%u", dir, *dir ? "/" : "",
                 scratch ? "hscara-" : ".", base, (long)getpid(),
                 atomic_fetch_add(&counter, 1u)) >= (int)sizeof o->tmp_path) {
      e = ENAMETOOLONG;
      break;
    }
    o->slot = registry_add(o->tmp_path);
    o->fd = open(o->tmp_path, O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, scratch ? 0600 : 0666);
    if (o->fd >= 0) return 0;
    e = errno;
    registry_remove(o->slot);
    o->slot = -1;
    if (e != EEXIST) break;
  }
  o->tmp_path[0] = '\0';
  return e;
}

static int begin(hs_outfile *o, const char *path, int named, hs_error *err) {
  o->dest[0] = o->tmp_path[0] = '\0';
  o->fd = o->stream_fd = -1;
  o->stream = o->own_fd = 0;
  o->slot = -1;
  o->err = 0;
  o->len = 0;
  o->buf = NULL;
  o->to_stdout = strcmp(path, "-") == 0;
  if (snprintf(o->final_path, sizeof o->final_path, "%s", path) >= (int)sizeof o->final_path)
    return hs_error_set(err, HS_EIO, "%.200s...: path too long", path);
  const char *slash = strrchr(path, '/');
  const char *base = slash ? slash + 1 : path;
  if (!*base) return hs_error_set(err, HS_EIO, "%s: not a file name", path);
  int rc;
  if (o->to_stdout) {
    fflush(stdout); /* what stdio holds goes first */
    o->fd = STDOUT_FILENO;
    o->stream = 1;
  } else if ((rc = classify(o, path, err))) {
    return rc;
  }
  o->buf = malloc(HS_OUTFILE_BUF);
  int e = o->buf ? 0 : ENOMEM;
  if (!e && o->stream && named) { /* a scratch file for the writer, copied in at commit */
    const char *tmpdir = getenv("TMPDIR");
    o->stream_fd = o->fd;
    e = create_temp(o, tmpdir && tmpdir[0] == '/' ? tmpdir : "/tmp",
                    o->to_stdout ? "stdout" : base, 1);
  } else if (!e && !o->stream) {
    char dir[4096];
    dir_part(o->dest, dir, sizeof dir);
    const char *dslash = strrchr(o->dest, '/');
    e = create_temp(o, dslash ? dir : "", dslash ? dslash + 1 : o->dest, 0);
  }
  if (!e) return HS_OK;
  const int stream_fd = o->stream_fd >= 0 ? o->stream_fd : o->fd;
  if (o->stream && o->own_fd && stream_fd >= 0) close(stream_fd);
  o->fd = o->stream_fd = -1;
  free(o->buf);
  o->buf = NULL;
  if (e == ENOMEM) return hs_error_set(err, HS_ENOMEM, "%s: out of memory", path);
  if (o->stream)
    return hs_error_set(err, HS_EIO, "%s: cannot create a scratch file in %s: %s", path,
                        getenv("TMPDIR") ? getenv("TMPDIR") : "/tmp", strerror(e));
  return hs_error_set(err, HS_EIO, "%s: cannot create a file there: %s", path, strerror(e));
}

int hs_outfile_begin(hs_outfile *o, const char *path, hs_error *err) {
  return begin(o, path, 0, err);
}

int hs_outfile_begin_named(hs_outfile *o, const char *path, hs_error *err) {
  return begin(o, path, 1, err);
}

/* write(2) to fd until done; records the first error */
static int write_fd(hs_outfile *o, int fd, const char *p, size_t n) {
  while (n > 0 && !o->err) {
    ssize_t w = write(fd, p, n);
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

static int write_all(hs_outfile *o, const char *p, size_t n) { return write_fd(o, o->fd, p, n); }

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
  if (!o->tmp_path[0]) o->err = ESPIPE; /* a stream cannot be taken back */
  else if (ftruncate(o->fd, 0) != 0 || lseek(o->fd, 0, SEEK_SET) != 0) o->err = errno;
  return o->err ? -1 : 0;
}

/* A named writer's scratch file, from its start, into the stream. */
static void copy_scratch(hs_outfile *o) {
  if (lseek(o->fd, 0, SEEK_SET) != 0) {
    o->err = errno;
    return;
  }
  while (!o->err) {
    ssize_t n = read(o->fd, o->buf, HS_OUTFILE_BUF);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) o->err = errno;
    if (n <= 0) break;
    write_fd(o, o->stream_fd, o->buf, (size_t)n);
  }
}

/* Closes what is open, removes the temporary if it is still there, frees the buffer. */
static void finish(hs_outfile *o) {
  const int stream_fd = o->stream_fd >= 0 ? o->stream_fd : o->stream ? o->fd : -1;
  if (o->fd >= 0 && o->fd != stream_fd && close(o->fd) != 0 && !o->err) o->err = errno;
  if (stream_fd >= 0 && o->own_fd && close(stream_fd) != 0 && !o->err) o->err = errno;
  o->fd = o->stream_fd = -1;
  if (o->tmp_path[0]) unlink(o->tmp_path);
  o->tmp_path[0] = '\0';
  registry_remove(o->slot);
  o->slot = -1;
  free(o->buf);
  o->buf = NULL;
}

int hs_outfile_commit(hs_outfile *o, hs_error *err) {
  hs_outfile_flush(o);
  if (o->stream) {
    if (o->stream_fd >= 0 && !o->err) copy_scratch(o);
    finish(o);
    if (o->err)
      return hs_error_set(err, HS_EIO, "%s: write failed: %s", hs_outfile_name(o),
                          strerror(o->err));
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
  if (rename(o->tmp_path, o->dest) != 0) {
    int e = errno;
    hs_outfile_abort(o);
    return hs_error_set(err, HS_EIO, "%s: cannot rename the finished file into place: %s",
                        o->final_path, strerror(e));
  }
  o->tmp_path[0] = '\0';
  finish(o);
  return HS_OK;
}

void hs_outfile_abort(hs_outfile *o) { finish(o); }

int hs_outfile_fail(hs_outfile *o, hs_error *err, const char *what) {
  char name[4096];
  snprintf(name, sizeof name, "%s", hs_outfile_name(o));
  hs_outfile_abort(o);
  return hs_error_set(err, HS_EIO, "%s: %s", name, what);
}

FILE *hs_outfile_stdio(hs_outfile *o) {
  if (hs_outfile_flush(o)) return NULL;
  int fd = dup(o->fd);
  FILE *f = fd >= 0 ? fdopen(fd, "w") : NULL;
  if (!f) {
    o->err = errno ? errno : EIO;
    if (fd >= 0) close(fd);
  }
  return f;
}

int hs_outfile_stdio_end(hs_outfile *o, FILE *f) {
  errno = 0;
  int bad = ferror(f), e = errno;
  if (fclose(f) != 0 && !bad) {
    bad = 1;
    e = errno;
  }
  if (bad && !o->err) o->err = e ? e : EIO;
  return bad ? -1 : 0;
}

int hs_write_stdio(const char *path, int (*fill)(FILE *f, void *ctx), void *ctx,
                   hs_error *err) {
  hs_outfile o;
  int rc = hs_outfile_begin(&o, path, err);
  if (rc) return rc;
  FILE *f = hs_outfile_stdio(&o);
  if (f) {
    int failed = fill(f, ctx);
    if (hs_outfile_stdio_end(&o, f) == 0 && failed && !o.err) o.err = EIO;
  }
  return hs_outfile_commit(&o, err);
}

/* ---- output directories ---- */

int hs_outdir_make(hs_outdir *d, const char *dir) {
  d->made = 0;
  d->kept = 0;
  if (strlen(dir) >= sizeof d->path) {
    errno = ENAMETOOLONG;
    return -1;
  }
  size_t j = 0;
  for (const char *c = dir; *c; ++c) /* "a//b/" -> "a/b" */
    if (*c != '/' || j == 0 || d->path[j - 1] != '/') d->path[j++] = *c;
  while (j > 1 && d->path[j - 1] == '/') --j;
  d->path[j] = '\0';
  if (j == 0) {
    errno = ENOENT;
    return -1;
  }
  for (size_t i = 1; i <= j; ++i) {
    if (d->path[i] != '/' && d->path[i] != '\0') continue;
    char c = d->path[i];
    d->path[i] = '\0';
    int e = mkdir(d->path, 0777) == 0 ? 0 : errno;
    if (!e && !d->made) {
      d->made = 1;
      const char *up = strrchr(d->path, '/');
      d->kept = up ? (size_t)(up - d->path) : 0;
    }
    struct stat st; /* something in the way above: the next mkdir fails with ENOTDIR */
    if (e == EEXIST)
      e = i < j ? 0 : stat(d->path, &st) != 0 ? errno : S_ISDIR(st.st_mode) ? 0 : ENOTDIR;
    if (e) { /* take away what was made above the failure; d->path names where it was */
      char *up = strrchr(d->path, '/');
      if (up && d->made) {
        *up = '\0';
        hs_outdir_undo(d);
        *up = '/';
      }
      d->made = 0;
      errno = e;
      return -1;
    }
    d->path[i] = c;
  }
  return 0;
}

void hs_outdir_undo(hs_outdir *d) {
  if (!d->made) return;
  d->made = 0;
  char p[4096];
  snprintf(p, sizeof p, "%s", d->path);
  while (strlen(p) > d->kept && rmdir(p) == 0) {
    char *up = strrchr(p, '/');
    if (!up) break;
    *up = '\0';
  }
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
