/* Damaged records (CSV and MAT) as `hscara report` and `hscara plot` read them (the
 * binary in $HSCARA_BIN): each is refused with exit status 2 and a message naming the
 * place, never a crash, never a page or figure drawn from part of the file:
 *   - a MAT record whose unit string declares more characters than it holds (one byte of
 *     its dimensions flipped);
 *   - a MAT record cut short inside a variable, and one cut exactly at a variable's end
 *     (the columns after it, or the provenance, would silently be missing);
 *   - a MAT variable whose dimensions element declares 2 GB (libmatio allocated that);
 *   - CSV values 1e309 (infinite once read), nan, inf, and a time column that does not
 *     increase, each named by line and character column;
 *   - the intact records still read.
 * The MAT file is taken apart here with a walker of its own over the top-level elements
 * (MathWorks, "MAT-File Format": a 128-byte header, then 8-byte tags type / byte count). */
#define _POSIX_C_SOURCE 200809L
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "testutil.h"

static char g_dir[64];
static unsigned char *g_mat; /* the intact MAT record */
static size_t g_mat_len;

static uint32_t le32(const unsigned char *b) {
  return (uint32_t)b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16 | (uint32_t)b[3] << 24;
}

/* Byte offsets of the top-level variables of the MAT file (at most n); their count. */
static int mat_variables(const unsigned char *b, size_t len, size_t *off, int n) {
  int k = 0;
  for (size_t pos = 128; pos + 8 <= len && k < n; pos += 8 + le32(b + pos + 4)) off[k++] = pos;
  return k;
}

/* The name of the variable at off (a miMATRIX: flags 16 bytes, dimensions, then the name
 * as a small element or a full one) into name. */
static void mat_name(const unsigned char *b, size_t off, char *name, size_t n) {
  size_t p = off + 8 + 16;                          /* the dimensions' tag */
  p += 8 + ((le32(b + p + 4) + 7u) & ~7u);          /* the name's tag */
  uint32_t w0 = le32(b + p), len = w0 >> 16 ? w0 >> 16 : le32(b + p + 4);
  const unsigned char *s = w0 >> 16 ? b + p + 4 : b + p + 8;
  snprintf(name, n, "%.*s", (int)len, (const char *)s);
}

static int setup(void **state) {
  (void)state;
  if (hs_test_scratch_make(g_dir, sizeof g_dir, "rechostile")) return -1;
  /* the tool draws with PLplot: its caches under LeakSanitizer are not ours */
  if (hs_test_lsan_for_children(g_dir)) return -1;
  /* 0.01 s of the rig at its 0.1 ms output interval: 101 rows */
  if (hs_test_sh(g_dir, "'%s' run rig-p2 --set solver.duration_s=0.01 -o r.mat -q && "
                        "'%s' run rig-p2 --set solver.duration_s=0.01 -o r.csv -q",
                 hs_test_bin(), hs_test_bin()) != 0)
    return -1;
  char path[256];
  snprintf(path, sizeof path, "%s/r.mat", g_dir);
  g_mat = (unsigned char *)hs_test_read_file(path, &g_mat_len);
  return g_mat ? 0 : -1;
}

static int teardown(void **state) {
  (void)state;
  free(g_mat);
  return hs_test_scratch_remove(g_dir);
}

static void write_bytes(const char *name, const void *data, size_t len) {
  char path[256];
  snprintf(path, sizeof path, "%s/%s", g_dir, name);
  hs_test_write_file(path, data, len);
}

/* `hscara report NAME -o page` and `hscara plot NAME -o fig.png` exit 2 with frag in
 * their messages, and write nothing. */
static void expect_refused(const char *name, const char *frag) {
  assert_int_equal(hs_test_sh(g_dir, "rm -rf page fig.png; '%s' report '%s' -o page -q",
                              hs_test_bin(), name), 2);
  hs_test_expect_stderr(g_dir, frag);
  assert_int_equal(hs_test_sh(g_dir, "test ! -e page"), 0);
  assert_int_equal(hs_test_sh(g_dir, "'%s' plot '%s' -o fig.png -q", hs_test_bin(), name), 2);
  hs_test_expect_stderr(g_dir, frag);
  assert_int_equal(hs_test_sh(g_dir, "test ! -e fig.png"), 0);
}

static void test_intact_records_read(void **state) {
  (void)state;
  for (int k = 0; k < 2; ++k) {
    const char *name = k ? "r.csv" : "r.mat";
    assert_int_equal(hs_test_sh(g_dir, "'%s' report %s -o page%d -q && '%s' plot %s -o fig%d.png "
                                       "-q", hs_test_bin(), name, k, hs_test_bin(), name, k), 0);
  }
}

/* The unit of the first column (t: "s", 1 character) declares 1 + 16 * 256 characters. */
static void test_mat_unit_size_flipped(void **state) {
  (void)state;
  size_t off[64];
  const int n = mat_variables(g_mat, g_mat_len, off, 64);
  int units = -1;
  char name[64];
  for (int k = 0; k < n; ++k) {
    mat_name(g_mat, off[k], name, sizeof name);
    if (strcmp(name, "units") == 0) units = k;
  }
  assert_true(units > 0);
  /* inside the struct: flags, dimensions, name, field-name length, field names */
  size_t p = off[units] + 8;
  for (int e = 0; e < 5; ++e) {
    uint32_t w0 = le32(g_mat + p);
    p += w0 >> 16 ? 8 : 8 + ((le32(g_mat + p + 4) + 7u) & ~7u);
  }
  /* the first field: a miMATRIX (14) of class char (4) with dimensions 1 x 1 */
  assert_int_equal(le32(g_mat + p), 14);
  assert_int_equal(g_mat[p + 16] & 0xff, 4);
  const size_t dims = p + 8 + 16 + 8;
  assert_int_equal(le32(g_mat + dims), 1);
  assert_int_equal(le32(g_mat + dims + 4), 1);
  unsigned char *bad = malloc(g_mat_len);
  assert_non_null(bad);
  memcpy(bad, g_mat, g_mat_len);
  bad[dims + 5] ^= 0x10;
  write_bytes("flipped.mat", bad, g_mat_len);
  free(bad);
  expect_refused("flipped.mat", "flipped.mat: units.t: declares 4097 characters but holds 1 bytes");
}

static void test_mat_truncated(void **state) {
  (void)state;
  size_t off[64];
  const int n = mat_variables(g_mat, g_mat_len, off, 64);
  assert_true(n > 40 && n < 64);
  /* inside a column (the 20th variable) */
  const size_t cut = off[19] + 100;
  write_bytes("cut.mat", g_mat, cut);
  char frag[200];
  snprintf(frag, sizeof frag, "cut.mat: truncated: the variable at byte %zu declares %u bytes, "
           "the file ends 92 bytes after its tag", off[19], (unsigned)le32(g_mat + off[19] + 4));
  expect_refused("cut.mat", frag);
  /* exactly at the end of a variable: of the columns, and of the structs (the texts of
   * the provenance lost) */
  const int ends[2] = {20, n - 6};
  for (int k = 0; k < 2; ++k) {
    write_bytes("end.mat", g_mat, off[ends[k]]);
    snprintf(frag, sizeof frag, "end.mat: truncated: %d variables of the %d its header names",
             ends[k], n);
    expect_refused("end.mat", frag);
  }
}

/* A dimensions element declaring 2 GB inside the second variable (found by fuzzing:
 * libmatio allocated what it declared before reading it). */
static void test_mat_dimensions_beyond_the_variable(void **state) {
  (void)state;
  size_t off[64];
  assert_true(mat_variables(g_mat, g_mat_len, off, 64) > 2);
  const size_t tag = off[1] + 8 + 16; /* after the variable's tag and its array flags */
  assert_int_equal(le32(g_mat + tag), 5);
  assert_int_equal(le32(g_mat + tag + 4), 8);
  unsigned char *bad = malloc(g_mat_len);
  assert_non_null(bad);
  memcpy(bad, g_mat, g_mat_len);
  const uint32_t huge = 0x74000008u;
  memcpy(bad + tag + 4, &huge, 4); /* little-endian, as the file */
  write_bytes("dims.mat", bad, g_mat_len);
  free(bad);
  char frag[160];
  snprintf(frag, sizeof frag, "dims.mat: ?: no dimensions (a damaged file, the variable at byte "
           "%zu)", off[1]);
  expect_refused("dims.mat", frag);
}

/* r.csv with the field `col` (0-based) of data row `row` (0-based) replaced by value, into
 * name; the line and character column of that field into *line, *ccol. */
static void csv_with(const char *name, long row, int col, const char *value, long *line,
                     long *ccol) {
  char path[256];
  snprintf(path, sizeof path, "%s/r.csv", g_dir);
  size_t len;
  char *text = hs_test_read_file(path, &len);
  assert_non_null(text);
  snprintf(path, sizeof path, "%s/%s", g_dir, name);
  FILE *f = fopen(path, "w");
  assert_non_null(f);
  long ln = 0, data = -2; /* -1: the header, once the comments end */
  for (char *s = text, *e; *s; s = e + 1) {
    e = strchr(s, '\n');
    assert_non_null(e);
    *e = '\0';
    ++ln;
    if (s[0] != '#') ++data;
    if (data != row) {
      fprintf(f, "%s\n", s);
      continue;
    }
    *line = ln;
    char *p = s;
    for (int j = 0; j < col; ++j) p = strchr(p, ',') + 1;
    *ccol = (long)(p - s) + 1;
    char *q = strchr(p, ',');
    fprintf(f, "%.*s%s%s\n", (int)(p - s), s, value, q ? q : "");
  }
  fclose(f);
  free(text);
}

static void test_csv_values_finite(void **state) {
  (void)state;
  static const char *const values[] = {"1e309", "nan", "-inf", "NAN(0x1)"};
  for (int k = 0; k < 4; ++k) {
    long line = 0, ccol = 0;
    csv_with("bad.csv", 7, 5, values[k], &line, &ccol); /* column 6: theta1_sp */
    char frag[200];
    snprintf(frag, sizeof frag, "bad.csv:%ld:%ld: '%s' is not a finite number (column "
             "theta1_sp)", line, ccol, values[k]);
    expect_refused("bad.csv", frag);
  }
}

static void test_csv_time_increases(void **state) {
  (void)state;
  long line = 0, ccol = 0;
  csv_with("back.csv", 30, 0, "0.0028", &line, &ccol); /* row 30 is t = 0.003 s */
  char frag[200];
  snprintf(frag, sizeof frag, "back.csv:%ld:1: t = 0.0028 s does not increase (the row before: "
           "0.0029 s)", line);
  expect_refused("back.csv", frag);
  csv_with("same.csv", 30, 0, "0.0029", &line, &ccol);
  snprintf(frag, sizeof frag, "same.csv:%ld:1: t = 0.0029 s does not increase", line);
  expect_refused("same.csv", frag);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_intact_records_read),
      cmocka_unit_test(test_mat_unit_size_flipped),
      cmocka_unit_test(test_mat_truncated),
      cmocka_unit_test(test_mat_dimensions_beyond_the_variable),
      cmocka_unit_test(test_csv_values_finite),
      cmocka_unit_test(test_csv_time_increases),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
