#define _POSIX_C_SOURCE 200809L
#include "outfile.h"

#include <ctype.h>
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

int hs_outfile_begin(hs_outfile *o, const char *path, hs_error *err) {
  o->tmp_path[0] = '\0';
  if (snprintf(o->final_path, sizeof o->final_path, "%s", path) >= (int)sizeof o->final_path)
    return hs_error_set(err, HS_EIO, "%s: path too long", path);
  const char *slash = strrchr(path, '/');
  int dir_len = slash ? (int)(slash - path + 1) : 0;
  const char *base = slash ? slash + 1 : path;
  if (!*base) return hs_error_set(err, HS_EIO, "%s: not a file name", path);
  /* O_EXCL with 0666: the file gets the user's umask like any other output (mkstemp
   * would force 0600); the pid and a counter make the name unique */
  static unsigned counter;
  int e = 0;
  for (int attempt = 0; attempt < 100; ++attempt) {
    if (snprintf(o->tmp_path, sizeof o->tmp_path, "%.*s.%s.tmp-%ld-%u", dir_len, path, base,
                 (long)getpid(), counter++) >= (int)sizeof o->tmp_path) {
      o->tmp_path[0] = '\0';
      return hs_error_set(err, HS_EIO, "%s: path too long", path);
    }
    int fd = open(o->tmp_path, O_WRONLY | O_CREAT | O_EXCL, 0666);
    if (fd >= 0) {
      close(fd);
      return HS_OK;
    }
    e = errno;
    if (e != EEXIST) break;
  }
  o->tmp_path[0] = '\0';
  return hs_error_set(err, HS_EIO, "%s: cannot create a file there: %s", path, strerror(e));
}

int hs_outfile_commit(hs_outfile *o, hs_error *err) {
  if (rename(o->tmp_path, o->final_path) != 0) {
    int e = errno;
    hs_outfile_abort(o);
    return hs_error_set(err, HS_EIO, "%s: cannot rename the finished file into place: %s",
                        o->final_path, strerror(e));
  }
  o->tmp_path[0] = '\0';
  return HS_OK;
}

void hs_outfile_abort(hs_outfile *o) {
  if (o->tmp_path[0]) remove(o->tmp_path);
  o->tmp_path[0] = '\0';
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
