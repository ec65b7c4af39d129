/* A MAT file's structure checked before libmatio reads it (record.h). libmatio trusts the
 * sizes a file declares: a dimensions element of 2 GB, or a text declaring more
 * characters than it holds, becomes an allocation of that size or a read past the end
 * of one. Here every element must lie inside the one that holds it, every array's
 * dimensions must fit the data it holds, and the variables must tile the file, which
 * also tells a file cut short. Compressed variables (MATLAB's default since v7) are
 * inflated (zlib) and checked the same way. MAT 4 and 7.3 (HDF5) files are left to
 * libmatio. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include "io/mat5.h"
#include "record.h"

enum { MAX_DEPTH = 16, MAX_RANK = 32 };

typedef struct checker {
  const char *path;
  long long base; /* byte offset of the variable in the file (compressed: its tag) */
  hs_error *err;
} checker;

static int bad(const checker *k, const char *where, const char *what) {
  return hs_error_set(k->err, HS_EPARSE, "%s: %s: %s (a damaged file, the variable at byte %lld)",
                      k->path, where, what, k->base);
}

/* Bytes per value of a numeric data type, 0 for none. */
static unsigned value_size(uint32_t type) {
  switch (type) {
  case MI_INT8: case MI_UINT8: case MI_UTF8: return 1;
  case MI_INT16: case MI_UINT16: case MI_UTF16: return 2;
  case MI_INT32: case MI_UINT32: case MI_SINGLE: case MI_UTF32: return 4;
  case MI_DOUBLE: case MI_INT64: case MI_UINT64: return 8;
  default: return 0;
  }
}

/* The content of a miMATRIX element (c: its bytes) named where. */
static int check_array(const checker *k, hs_mat5_cursor *c, const char *where, int depth) {
  if (c->pos == c->end) return HS_OK; /* an empty array (a struct field without a value) */
  if (depth > MAX_DEPTH) return bad(k, where, "nested deeper than 16 levels");
  uint32_t type, n;
  const unsigned char *d;
  if (hs_mat5_next(c, &type, &d, &n) || type != MI_UINT32 || n != 8)
    return bad(k, where, "no array flags");
  const uint32_t flags = hs_mat5_u32(c, d), cls = flags & 0xffu;
  const int complex = (flags & 0x800u) != 0;
  if (hs_mat5_next(c, &type, &d, &n) || type != MI_INT32 || n < 8 || n % 4 || n > 4 * MAX_RANK)
    return bad(k, where, "no dimensions");
  double count = 1;
  for (uint32_t i = 0; i < n; i += 4) {
    const int32_t dim = (int32_t)hs_mat5_u32(c, d + i);
    if (dim < 0) return bad(k, where, "a negative dimension");
    count *= dim;
  }
  if (hs_mat5_next(c, &type, &d, &n) || (type != MI_INT8 && type != MI_UINT8))
    return bad(k, where, "no name");
  char what[160];
  if (cls == MX_CHAR || (cls >= MX_DOUBLE && cls <= MX_UINT64)) {
    for (int part = 0; part < 1 + complex; ++part) {
      if (c->pos == c->end && count == 0) return HS_OK;
      if (hs_mat5_next(c, &type, &d, &n) || !value_size(type))
        return bad(k, where, "no data");
      if (count > n / value_size(type)) {
        snprintf(what, sizeof what, "declares %.0f %s but holds %u bytes", count,
                 cls == MX_CHAR ? "characters" : "values", (unsigned)n);
        return bad(k, where, what);
      }
    }
    return HS_OK;
  }
  if (cls != MX_STRUCT && cls != MX_CELL) {
    snprintf(what, sizeof what, "an array of class %u, which a record does not hold", (unsigned)cls);
    return bad(k, where, what);
  }
  uint32_t len = 0, nfields = 1;
  const unsigned char *names = NULL;
  if (cls == MX_STRUCT) {
    if (hs_mat5_next(c, &type, &d, &n) || type != MI_INT32 || n != 4 ||
        (len = hs_mat5_u32(c, d)) < 1 || len > 4096)
      return bad(k, where, "no field-name length");
    if (hs_mat5_next(c, &type, &names, &n) || type != MI_INT8 || n % len)
      return bad(k, where, "no field names");
    nfields = n / len;
  }
  /* count x nfields arrays, each inside this one (the loop ends with the bytes) */
  uint32_t field = 0;
  for (double i = 0; i < count * nfields; ++i, field = field + 1 == nfields ? 0 : field + 1) {
    char sub[300];
    if (cls == MX_STRUCT) {
      const char *fn = (const char *)names + (size_t)field * len;
      snprintf(sub, sizeof sub, "%.100s.%.*s", where, (int)strnlen(fn, len > 100 ? 100 : len), fn);
    } else {
      snprintf(sub, sizeof sub, "%.100s{%.0f}", where, i + 1);
    }
    if (hs_mat5_next(c, &type, &d, &n) || type != MI_MATRIX)
      return bad(k, sub, "missing (the array ends before it)");
    hs_mat5_cursor in = {c->b, (size_t)(d - c->b), (size_t)(d - c->b) + n, c->be};
    int rc = check_array(k, &in, sub, depth + 1);
    if (rc) return rc;
  }
  return HS_OK;
}

/* The variable whose element (tag and content) is b[0..n): its name for messages, then
 * its content. */
static int check_variable(const checker *k, const unsigned char *b, size_t n, int be) {
  hs_mat5_cursor in = {b, 8, n, be};
  /* the tag by hand: a variable's byte count need not be a multiple of 8 */
  if (n < 8 || hs_mat5_u32(&in, b) != MI_MATRIX || hs_mat5_u32(&in, b + 4) > n - 8)
    return bad(k, "?", "not an array");
  in.end = 8 + (size_t)hs_mat5_u32(&in, b + 4);
  uint32_t type, len;
  const unsigned char *d;
  /* the name, for the messages: the third element */
  char name[72] = "?";
  hs_mat5_cursor peek = in;
  for (int e = 0; e < 3 && hs_mat5_next(&peek, &type, &d, &len) == 0; ++e)
    if (e == 2 && (type == MI_INT8 || type == MI_UINT8))
      snprintf(name, sizeof name, "%.*s", (int)(len < 64 ? len : 64), (const char *)d);
  return check_array(k, &in, name, 0);
}

/* The compressed variable data[0..n): inflated, then checked as one variable. */
static int check_compressed(const checker *k, const unsigned char *data, size_t n, int be) {
  const double cap = HS_MAT_MAX_EXPANSION * (double)n + 64;
  size_t size = n * 4 + 64, used = 0;
  unsigned char *out = malloc(size);
  z_stream z;
  memset(&z, 0, sizeof z);
  if (!out || inflateInit(&z) != Z_OK) {
    free(out);
    return hs_error_set(k->err, HS_ENOMEM, "%s: out of memory", k->path);
  }
  z.next_in = (unsigned char *)(size_t)data;
  z.avail_in = (uInt)n;
  int zr = Z_OK;
  while (zr == Z_OK) {
    if (used == size) {
      size = (double)size * 2 > cap ? (size_t)cap : size * 2;
      unsigned char *grown = used < size ? realloc(out, size) : NULL;
      if (!grown) break;
      out = grown;
    }
    z.next_out = out + used;
    z.avail_out = (uInt)(size - used > 1u << 30 ? 1u << 30 : size - used);
    const size_t before = z.avail_out;
    zr = inflate(&z, Z_NO_FLUSH);
    used += before - z.avail_out;
  }
  inflateEnd(&z);
  int rc = zr == Z_STREAM_END ? check_variable(k, out, used, be)
                              : bad(k, "?", "its compressed data do not inflate");
  free(out);
  return rc;
}

int hs_mat5_check_file(const char *path, double *size, hs_error *err) {
  *size = 0;
  int fd = open(path, O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) return hs_error_set(err, HS_EIO, "%s: cannot open: %s", path, strerror(errno));
  struct stat st;
  if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    close(fd);
    return hs_error_set(err, HS_EIO, "%s: not a regular file", path);
  }
  *size = (double)st.st_size;
  if (st.st_size < 128) {
    close(fd);
    return HS_OK; /* too short for a MAT 5 header: libmatio's to refuse */
  }
  void *map = mmap(NULL, (size_t)st.st_size, PROT_READ, MAP_PRIVATE, fd, 0);
  close(fd);
  if (map == MAP_FAILED) return hs_error_set(err, HS_EIO, "%s: cannot read: %s", path, strerror(errno));
  const unsigned char *h = map;
  const size_t end = (size_t)st.st_size;
  const int le = h[126] == 'I' && h[127] == 'M', be = h[126] == 'M' && h[127] == 'I';
  const unsigned version = le ? h[124] | (unsigned)h[125] << 8 : (unsigned)h[124] << 8 | h[125];
  int rc = HS_OK;
  if ((le || be) && version == 0x0100) {
    /* hscara's writer names the number of variables in the header's text */
    static const char tag[] = "hscara simulation record, ";
    long expect = -1, count = 0;
    if (memcmp(h, tag, sizeof tag - 1) == 0) {
      char text[117];
      memcpy(text, h, 116);
      text[116] = '\0';
      char *e;
      long v = strtol(text + sizeof tag - 1, &e, 10);
      if (e > text + sizeof tag - 1 && strncmp(e, " variables", 10) == 0 && v > 0) expect = v;
    }
    const hs_mat5_cursor c = {h, 128, end, be};
    for (size_t pos = 128; rc == HS_OK && pos < end; ++count) {
      checker k = {path, (long long)pos, err};
      if (end - pos < 8) {
        rc = hs_error_set(err, HS_EPARSE, "%s: truncated: %zu bytes after the last variable "
                          "(byte %zu), too few for a variable", path, end - pos, pos);
        break;
      }
      const uint32_t type = hs_mat5_u32(&c, h + pos), n = hs_mat5_u32(&c, h + pos + 4);
      if (type != MI_MATRIX && type != MI_COMPRESSED)
        rc = hs_error_set(err, HS_EPARSE, "%s: byte %zu: not a MAT variable (data type %u; "
                          "expected 14 or 15)", path, pos, (unsigned)type);
      else if (n > end - pos - 8)
        rc = hs_error_set(err, HS_EPARSE, "%s: truncated: the variable at byte %zu declares %u "
                          "bytes, the file ends %zu bytes after its tag", path, pos, (unsigned)n,
                          end - pos - 8);
      else if (type == MI_MATRIX)
        rc = check_variable(&k, h + pos, 8 + (size_t)n, be);
      else
        rc = check_compressed(&k, h + pos + 8, n, be);
      pos += 8 + (size_t)n;
    }
    if (!rc && expect >= 0 && count != expect)
      rc = hs_error_set(err, HS_EPARSE, "%s: truncated: %ld variables of the %ld its header "
                        "names", path, count, expect);
  }
  munmap(map, end);
  return rc;
}
