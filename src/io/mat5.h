/* MAT 5 data elements (MathWorks, "MAT-File Format", ch. 1), parsed in place (private to
 * the libraries: the MAT writer's check of what it wrote, src/io/mat.c, and the record
 * reader's check of a file before libmatio reads it, src/report/mat_check.c).
 * A data element is an 8-byte tag (type, byte count) and its data padded to 8 bytes, or
 * a "small" element (count <= 4 in the tag's upper half, data in its second word). A
 * variable is a miMATRIX element holding array flags, dimensions, name and data; a
 * struct holds its field-name length, the names and one miMATRIX per field. */
#ifndef HSCARA_IO_MAT5_H
#define HSCARA_IO_MAT5_H

#include <stddef.h>
#include <stdint.h>

enum { MI_INT8 = 1, MI_UINT8 = 2, MI_INT16 = 3, MI_UINT16 = 4, MI_INT32 = 5, MI_UINT32 = 6,
       MI_SINGLE = 7, MI_DOUBLE = 9, MI_INT64 = 12, MI_UINT64 = 13, MI_MATRIX = 14,
       MI_COMPRESSED = 15, MI_UTF8 = 16, MI_UTF16 = 17, MI_UTF32 = 18 };
enum { MX_CELL = 1, MX_STRUCT = 2, MX_CHAR = 4, MX_DOUBLE = 6, MX_UINT64 = 15 };

/* Deflate expands by at most 1032:1 (zlib's limit): a compressed variable of n bytes
 * holds no more than 1032 n bytes. */
#define HS_MAT_MAX_EXPANSION 1032.0

/* Bytes [pos, end) of b; be: the file is big-endian (its header says "MI"). */
typedef struct hs_mat5_cursor {
  const unsigned char *b;
  size_t pos, end;
  int be;
} hs_mat5_cursor;

static inline uint32_t hs_mat5_u32(const hs_mat5_cursor *c, const unsigned char *p) {
  return c->be ? (uint32_t)p[3] | (uint32_t)p[2] << 8 | (uint32_t)p[1] << 16 | (uint32_t)p[0] << 24
               : (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

/* The next element of c: its type, data and byte count; c moves past it. -1 if it does
 * not fit inside c. */
static inline int hs_mat5_next(hs_mat5_cursor *c, uint32_t *type, const unsigned char **data,
                               uint32_t *n) {
  if (c->end - c->pos < 8) return -1;
  const uint32_t w0 = hs_mat5_u32(c, c->b + c->pos), w1 = hs_mat5_u32(c, c->b + c->pos + 4);
  if (w0 >> 16) { /* small element */
    *type = w0 & 0xffffu;
    *n = w0 >> 16;
    if (*n > 4) return -1;
    *data = c->b + c->pos + 4;
    c->pos += 8;
    return 0;
  }
  *type = w0;
  *n = w1;
  const size_t padded = ((size_t)w1 + 7u) & ~(size_t)7u;
  if (c->end - c->pos - 8 < padded) return -1;
  *data = c->b + c->pos + 8;
  c->pos += 8 + padded;
  return 0;
}

#endif
