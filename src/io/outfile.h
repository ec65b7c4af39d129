/* Atomic output files (private to src/io): write to a temporary file in the
 * destination's directory, then rename over the destination. rename(2) within one
 * directory is atomic on POSIX file systems, so a reader sees the old file or the
 * complete new one, and a failed write leaves nothing behind.
 *
 * Every write, the close and the rename are checked; the first error (its errno) is
 * kept and reported by hs_outfile_commit, which then removes the temporary, so that an
 * error always means "no file". The temporary is named `.NAME.tmp-PID-N` (a dot file
 * beside NAME) and is listed in a registry that hs_io_remove_temporaries() (io.h) walks
 * from a signal handler.
 *
 * The path "-" means standard output: no temporary and no rename; bytes go to fd 1 as
 * they are flushed, so a failure leaves what was already written. */
#ifndef HSCARA_IO_OUTFILE_H
#define HSCARA_IO_OUTFILE_H

#include <stddef.h>

#include "hscara/common.h"

typedef struct hs_outfile {
  char final_path[4096];
  char tmp_path[4096]; /* "" for standard output or when not begun */
  int fd;              /* open on tmp_path (or 1), -1 when closed */
  int to_stdout;
  int slot;            /* registry slot, -1 if none */
  int err;             /* errno of the first failed write, 0 if none */
  char *buf;           /* write buffer (HS_OUTFILE_BUF bytes) */
  size_t len;          /* bytes in buf */
} hs_outfile;

#define HS_OUTFILE_BUF ((size_t)1 << 16)

/* Creates (exclusively) and opens the temporary next to path, or takes standard output
 * for "-". On failure nothing exists and err names path. */
int hs_outfile_begin(hs_outfile *o, const char *path, hs_error *err);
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

/* A MATLAB-safe variable name from a column name: [A-Za-z][A-Za-z0-9_]{0,62}. */
void hs_mat_identifier(const char *name, char *out, size_t n);

#endif
