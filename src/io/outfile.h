/* Output files (private to the library): the one place where hscara decides how an
 * output reaches its destination. What the destination is decides how (docs/io.md,
 * "Where an output goes"):
 *   - nothing there, or a regular file: a temporary in the destination's directory,
 *     `.NAME.tmp-PID-N` (created with O_EXCL, so never an existing file or a link), is
 *     written and renamed over the destination when complete. rename(2) within one
 *     directory is atomic on POSIX file systems: a reader sees the old file or the
 *     complete new one, and a failed write leaves nothing behind;
 *   - "-", /dev/stdout, /dev/fd/N, /proc/self/fd/N: that descriptor, as it stands;
 *   - a FIFO or a character device (or a symbolic link to one): opened for writing as
 *     it is (no O_CREAT, no O_TRUNC) and written in place, like "-": nothing is
 *     unlinked or renamed, and a failure leaves what was already written;
 *   - a symbolic link to a regular file: the link is left alone and the file it points
 *     to is replaced atomically (the temporary beside that file). A link that another
 *     user put into a sticky, world-writable directory (/tmp) is refused, the kernel's
 *     rule for opening (fs.protected_symlinks); so is a link to nothing;
 *   - a directory, a block device, a socket: refused before anything is written.
 *
 * Every write, the close and the rename are checked; the first error (its errno) is
 * kept and reported by hs_outfile_commit, which then removes the temporary, so that an
 * error always means "no new file". Temporaries are listed in a registry that
 * hs_io_remove_temporaries() (io.h) walks from a signal handler. */
#ifndef HSCARA_IO_OUTFILE_H
#define HSCARA_IO_OUTFILE_H

#include <stddef.h>
#include <stdio.h>

#include "hscara/common.h"

typedef struct hs_outfile {
  char final_path[4096]; /* as given: the name in messages */
  char dest[4096];       /* what the temporary is renamed over: final_path, or the file a
                            symbolic link there points to */
  char tmp_path[4096];   /* the temporary; for a stream, a named writer's scratch file in
                            $TMPDIR; "" if none */
  int fd;                /* where writes go: tmp_path's file or the stream; -1 when closed */
  int stream_fd;         /* the stream a named writer's scratch is copied into; -1 if none */
  int stream;            /* written in place (stdout, a FIFO, a device): no rename */
  int own_fd;            /* the stream's descriptor was opened here (closed at the end) */
  int to_stdout;         /* the path "-" */
  int slot;              /* registry slot, -1 if none */
  int err;               /* errno of the first failed write, 0 if none */
  char *buf;             /* write buffer (HS_OUTFILE_BUF bytes) */
  size_t len;            /* bytes in buf */
} hs_outfile;

#define HS_OUTFILE_BUF ((size_t)1 << 16)

/* Creates (exclusively) and opens the temporary next to path, or opens the stream path
 * names (above). On failure nothing exists and err names path. */
int hs_outfile_begin(hs_outfile *o, const char *path, hs_error *err);
/* The same for a writer that fills a file by name (PLplot, matio) and then reads it
 * back: tmp_path is always a regular file, fd open on it. For a stream destination it is
 * a scratch file in $TMPDIR (or /tmp), registered like a temporary, whose bytes commit
 * copies into the stream. */
int hs_outfile_begin_named(hs_outfile *o, const char *path, hs_error *err);
/* Buffered write; -1 after an error (kept in o->err; later writes are skipped). */
int hs_outfile_write(hs_outfile *o, const void *data, size_t n);
int hs_outfile_puts(hs_outfile *o, const char *s);
int hs_outfile_printf(hs_outfile *o, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
/* At least n (<= HS_OUTFILE_BUF) free bytes at the end of the buffer, flushing first if
 * needed; NULL after an error. The caller fills them and adds what it used to o->len. */
char *hs_outfile_space(hs_outfile *o, size_t n);
/* Writes the buffer out (for a stream that a reader follows); -1 after an error. */
int hs_outfile_flush(hs_outfile *o);
/* Empties the temporary (after a foreign writer filled it by name, to write the final
 * content through the buffer instead). */
int hs_outfile_truncate(hs_outfile *o);
/* Flushes, closes and renames the temporary over the final path. Any error so far, or
 * one now, removes the temporary and returns HS_EIO with "PATH: write failed: REASON". */
int hs_outfile_commit(hs_outfile *o, hs_error *err);
/* Removes the temporary (after a failure). Safe to call twice. */
void hs_outfile_abort(hs_outfile *o);
/* Aborts with a message "PATH: what" (HS_EIO); what may end in ": %s" of strerror. */
int hs_outfile_fail(hs_outfile *o, hs_error *err, const char *what);
/* The name to use in messages: the path, or "stdout". */
const char *hs_outfile_name(const hs_outfile *o);

/* A stdio stream on the output (a duplicate of its descriptor, the buffer flushed
 * first), for writers that print with stdio; NULL after an error (kept in o->err).
 * hs_outfile_stdio_end closes it, keeping its first error in o->err (-1). */
FILE *hs_outfile_stdio(hs_outfile *o);
int hs_outfile_stdio_end(hs_outfile *o, FILE *f);
/* A whole output printed by fill(f, ctx) (nonzero: it failed): begun, filled, ended and
 * committed, or on any failure aborted with "PATH: write failed: REASON" (HS_EIO). */
int hs_write_stdio(const char *path, int (*fill)(FILE *f, void *ctx), void *ctx,
                   hs_error *err);

/* Output directories: mkdir -p that remembers which directories it made, so that a
 * command that failed can take them away again (hs_outdir_undo: deepest first, each only
 * while it is empty), never one that was there before. */
typedef struct hs_outdir {
  char path[4096]; /* the directory; after a failure, the part that could not be made */
  size_t kept;     /* length of the leading part that existed before */
  int made;        /* 1 if a directory was made */
} hs_outdir;
/* 0, or -1 with errno (ENOTDIR if something else is in the way). */
int hs_outdir_make(hs_outdir *d, const char *dir);
void hs_outdir_undo(hs_outdir *d);

/* A MATLAB-safe variable name from a column name: [A-Za-z][A-Za-z0-9_]{0,62}. */
void hs_mat_identifier(const char *name, char *out, size_t n);

#endif
