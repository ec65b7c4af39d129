/* Atomic output files (private to src/io): write to a temporary file in the
 * destination's directory, then rename over the destination. rename(2) within one
 * directory is atomic on POSIX file systems, so a reader sees the old file or the
 * complete new one, and a failed write leaves nothing behind. */
#ifndef HSCARA_IO_OUTFILE_H
#define HSCARA_IO_OUTFILE_H

#include <stddef.h>

#include "hscara/common.h"

typedef struct hs_outfile {
  char final_path[4096];
  char tmp_path[4096];
} hs_outfile;

/* Creates an empty temporary file next to path; its name is o->tmp_path. */
int hs_outfile_begin(hs_outfile *o, const char *path, hs_error *err);
/* Renames the temporary over the final path. */
int hs_outfile_commit(hs_outfile *o, hs_error *err);
/* Removes the temporary (after a failure). Safe to call twice. */
void hs_outfile_abort(hs_outfile *o);

/* A MATLAB-safe variable name from a column name: [A-Za-z][A-Za-z0-9_]{0,62}. */
void hs_mat_identifier(const char *name, char *out, size_t n);

#endif
