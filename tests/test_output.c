/* Outputs: exact numbers, provenance, and failure without a trace.
 *   - hs_format_double round-trips every double exactly through strtod (the C library's
 *     correctly rounded reader is the independent truth) and is never longer than the
 *     shortest %.{p}e that round-trips; the CSV writer does the same for whole tables;
 *   - SHA-256 gives the FIPS 180-2 example digests; PNG chunks carry the CRC-32 of the
 *     PNG standard (check value of "123456789": 0xCBF43926);
 *   - the record's provenance lines and MAT variables hold what was given;
 *   - fault injection (tests/faultinject/hs_fault.c, LD_PRELOAD): for every N, the N-th
 *     write/close/rename of a run's CSV or MAT file, of a PNG figure and of reproduce's
 *     CSV files fails (as a full disk: that call and every later one; and as a single
 *     EIO or EPIPE), and each time the command exits 2 with a message naming the file
 *     and leaves no file behind;
 *   - SIGINT/SIGTERM/SIGHUP during a run remove its temporary and end the process by
 *     that signal; standard output that cannot be written is an error (exit 2). */
#define _GNU_SOURCE /* RTLD_DEFAULT */
#include <dirent.h>
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <float.h>
#include <math.h>
#include <matio.h>
#include <signal.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "hscara/io.h"
#include "hscara/plot.h"
#include "hscara/reproduce.h"
#include "testutil.h"

static char g_bin[2048];   /* the hscara tool */
static char g_self[2048];  /* this test program (re-run as a child under the shim) */
static char g_dir[64];     /* scratch directory */
static const char *g_shim; /* the fault-injection library */

/* ------------------------------------------------------------------ helpers */

static uint64_t g_rng = 0x9E3779B97F4A7C15ull;
static uint64_t next_u64(void) { /* xorshift64* */
  g_rng ^= g_rng >> 12;
  g_rng ^= g_rng << 25;
  g_rng ^= g_rng >> 27;
  return g_rng * 2685821657736338717ull;
}

static double from_bits(uint64_t b) {
  double v;
  memcpy(&v, &b, sizeof v);
  return v;
}

static int same_bits(double a, double b) { return memcmp(&a, &b, sizeof a) == 0; }

/* Formats v, reads it back with strtod, and asserts the identical double. */
static void expect_roundtrip(double v) {
  char buf[HS_FORMAT_DOUBLE_MAX];
  int n = hs_format_double(v, buf);
  assert_int_equal(n, (int)strlen(buf));
  assert_true(n < HS_FORMAT_DOUBLE_MAX);
  char *end;
  double r = strtod(buf, &end);
  if (*end || !same_bits(r, v)) print_error("%.17g -> '%s' -> %.17g\n", v, buf, r);
  assert_true(*end == '\0');
  assert_true(same_bits(r, v));
}

/* Significant digits of a decimal text (leading zeros, the point, the sign, trailing
 * zeros and the exponent not counted). */
static int sig_digits(const char *s) {
  char d[40];
  int n = 0, started = 0;
  for (; *s && *s != 'e'; ++s) {
    if (*s < '0' || *s > '9') continue;
    if (!started && *s == '0') continue;
    started = 1;
    d[n++] = *s;
  }
  while (n > 1 && d[n - 1] == '0') --n;
  return n ? n : 1;
}

static int shortest_brute(double v) {
  char b[64];
  for (int p = 1; p <= 17; ++p) {
    snprintf(b, sizeof b, "%.*e", p - 1, v);
    if (same_bits(strtod(b, NULL), v)) return p;
  }
  return 99;
}

static char *read_text(const char *path, size_t *n) { return hs_test_read_file(path, n); }

/* Entries of g_dir/sub; -1 if it does not exist. */
static int count_entries(const char *sub) {
  char path[512];
  snprintf(path, sizeof path, "%s/%s", g_dir, sub);
  return hs_test_count_entries(path);
}

static void clear_dir(const char *sub) {
  char cmd[600];
  snprintf(cmd, sizeof cmd, "rm -rf '%s/%s' && mkdir -p '%s/%s'", g_dir, sub, g_dir, sub);
  assert_int_equal(system(cmd), 0);
}

typedef struct result {
  int status; /* exit code, or 128 + signal */
  char err[1 << 14];
} result;
static result g_res;

/* Runs a shell command line in the scratch directory; stderr into g_res.err. */
static int sh(const char *fmt, ...) {
  char line[4096], cmd[6000], errp[128];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(line, sizeof line, fmt, ap);
  va_end(ap);
  snprintf(errp, sizeof errp, "%s/stderr.txt", g_dir);
  snprintf(cmd, sizeof cmd, "cd '%s' && %s 2>'%s'", g_dir, line, errp);
  int st = system(cmd);
  assert_true(st != -1);
  g_res.status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  FILE *f = fopen(errp, "r");
  size_t n = f ? fread(g_res.err, 1, sizeof g_res.err - 1, f) : 0;
  g_res.err[n] = '\0';
  if (f) fclose(f);
  return g_res.status;
}

static void expect_err(const char *frag) {
  if (!strstr(g_res.err, frag)) print_error("stderr '%s' lacks '%s'\n", g_res.err, frag);
  assert_non_null(strstr(g_res.err, frag));
}

/* The environment prefix that loads the shim: fail at call `at` of files matching
 * `match` (0: count only, into count.txt). */
static const char *fault_env(const char *match, long at, int sticky, const char *errname) {
  static char env[3000];
  const char *asan = getenv("ASAN_OPTIONS");
  snprintf(env, sizeof env,
           "env LD_PRELOAD='%s' ASAN_OPTIONS='%s%sverify_asan_link_order=0' "
           "HSCARA_FAULT_MATCH='%s' HSCARA_FAULT_AT=%ld HSCARA_FAULT_STICKY=%d "
           "HSCARA_FAULT_ERRNO=%s HSCARA_FAULT_COUNT='%s/count.txt' SOURCE_DATE_EPOCH=1767225600",
           g_shim, asan ? asan : "", asan && *asan ? ":" : "", match, at, sticky, errname,
           g_dir);
  return env;
}

static long read_count(void) {
  char path[128];
  snprintf(path, sizeof path, "%s/count.txt", g_dir);
  char *t = read_text(path, NULL);
  assert_non_null(t);
  long n = atol(t);
  free(t);
  return n;
}

/* ------------------------------------------------------------------ numbers */

static void test_format_roundtrip_every_kind(void **state) {
  (void)state;
  /* uniform random bit patterns: every exponent, subnormals, both signs */
  for (long i = 0; i < 1500000; ++i) {
    double v = from_bits(next_u64());
    if (!isnan(v)) expect_roundtrip(v);
  }
  /* every binary exponent, at and around the bottom of its binade (where the gap below
   * is half the gap above) and at the top */
  for (uint64_t e = 0; e < 2047; ++e)
    for (int d = -4; d <= 4; ++d) {
      int64_t b = (int64_t)(e << 52) + d;
      if (b < 0 || (b >> 52) >= 2047) continue;
      expect_roundtrip(from_bits((uint64_t)b));
      expect_roundtrip(-from_bits((uint64_t)b));
    }
  /* subnormals: the smallest ones one by one, then random ones */
  for (uint64_t t = 1; t < 20000; ++t) expect_roundtrip(from_bits(t));
  for (int i = 0; i < 100000; ++i) expect_roundtrip(from_bits(next_u64() & ((1ull << 52) - 1)));
  /* extremes and neighbours */
  const double ext[] = {DBL_MAX, DBL_MIN, DBL_TRUE_MIN, DBL_EPSILON, 1.0, 0.1, 0.2, 0.3,
                        1.0 / 3.0, 2.0 / 3.0, 5e-324, 1.7976931348623157e308, 9007199254740992.0,
                        9007199254740993.0, 4503599627370496.5, 1e23, 8.41e21, 5e-310,
                        2.2250738585072009e-308, 2.2250738585072014e-308};
  for (size_t i = 0; i < sizeof ext / sizeof ext[0]; ++i) {
    expect_roundtrip(ext[i]);
    expect_roundtrip(nextafter(ext[i], INFINITY));
    expect_roundtrip(nextafter(ext[i], 0.0));
    expect_roundtrip(-ext[i]);
  }
  /* integers: small, around 2^53 and beyond (where not every integer is a double) */
  for (long k = -100000; k <= 100000; ++k) expect_roundtrip((double)k);
  for (int k = 0; k < 100000; ++k) {
    expect_roundtrip((double)(next_u64() >> (11 + k % 30)));
    expect_roundtrip((double)(int64_t)next_u64());
  }
  /* powers of ten and their neighbours, the decimal exponent range end to end */
  char b[32];
  for (int k = -330; k <= 310; ++k)
    for (int m = 1; m <= 9; ++m) {
      snprintf(b, sizeof b, "%de%d", m, k);
      double v = strtod(b, NULL);
      expect_roundtrip(v);
      expect_roundtrip(nextafter(v, INFINITY));
    }
  /* the values a record holds: physical quantities of moderate range */
  for (int i = 0; i < 200000; ++i) {
    double u = (double)(next_u64() >> 11) / 9007199254740992.0;
    expect_roundtrip(u);
    expect_roundtrip(2.07e7 * u);
    expect_roundtrip(1e-5 * (double)i);
  }
}

static void test_format_is_shortest(void **state) {
  (void)state;
  char buf[HS_FORMAT_DOUBLE_MAX];
  for (int i = 0; i < 60000; ++i) {
    double v = from_bits(next_u64());
    if (!isfinite(v)) continue;
    if (i % 3 == 1) v = (double)(next_u64() >> 11) / 9007199254740992.0;
    hs_format_double(v, buf);
    int got = sig_digits(buf), want = shortest_brute(v);
    if (got > want) print_error("%.17g: '%s' has %d digits, %d round-trip\n", v, buf, got, want);
    assert_true(got <= want);
  }
  /* and the familiar forms */
  const struct {
    double v;
    const char *text;
  } k[] = {{0.1, "0.1"},   {20.7e6, "20700000"}, {1e-5, "1e-05"}, {1.5e-4, "0.00015"},
           {-2.5, "-2.5"}, {1e17, "1e+17"},      {123.0, "123"},  {5e-324, "4.9e-324"},
           {1e300, "1e+300"}};
  for (size_t i = 0; i < sizeof k / sizeof k[0]; ++i) {
    hs_format_double(k[i].v, buf);
    assert_string_equal(buf, k[i].text);
  }
}

/* Policy: zero keeps its sign ("-0" reads back as negative zero); the non-finite values
 * are written as strtod and pandas read them. */
static void test_format_zero_and_nonfinite(void **state) {
  (void)state;
  char buf[HS_FORMAT_DOUBLE_MAX];
  hs_format_double(0.0, buf);
  assert_string_equal(buf, "0");
  hs_format_double(-0.0, buf);
  assert_string_equal(buf, "-0");
  assert_true(signbit(strtod(buf, NULL)));
  hs_format_double(INFINITY, buf);
  assert_string_equal(buf, "inf");
  assert_true(strtod(buf, NULL) == INFINITY);
  hs_format_double(-INFINITY, buf);
  assert_string_equal(buf, "-inf");
  hs_format_double(NAN, buf);
  assert_string_equal(buf, "nan");
  assert_true(isnan(strtod(buf, NULL)));
}

static const hs_record_column k_cols[6] = {{"t", "s", "time"},         {"a", "N m", "torque"},
                                           {"b", "rad", "angle"},      {"c", "-", "ratio"},
                                           {"d", "Pa", "pressure"},    {"e", "m^3/s", "flow"}};

/* A table of random doubles (every finite kind) through hs_write_csv, read back with
 * strtod: every value identical, row-major and column-major storage alike. */
static void test_csv_writer_roundtrips_every_double(void **state) {
  (void)state;
  enum { ROWS = 20000, COLS = 6 };
  double *data = malloc(sizeof(double) * ROWS * COLS);
  assert_non_null(data);
  for (int layout = 0; layout < 2; ++layout) {
    hs_table t = {COLS, ROWS, k_cols, data, layout ? 1 : COLS, layout ? ROWS : 1};
    for (long i = 0; i < ROWS; ++i)
      for (int j = 0; j < COLS; ++j) {
        double v;
        do v = from_bits(next_u64() >> (j == 0 ? 0 : 2 * j));
        while (!isfinite(v));
        if (i == 0) v = j % 2 ? -0.0 : DBL_TRUE_MIN;
        if (i == 1) v = j % 2 ? DBL_MAX : -DBL_MIN;
        /* the writer copies a value equal in every bit to the one above (held
         * references): a quarter of the values repeat, and 0 and -0, equal under ==,
         * alternate in column a */
        if (i >= 2 && (next_u64() & 3) == 0) v = data[(i - 1) * t.row_stride + j * t.col_stride];
        if (i >= 2 && i < 6 && j == 1) v = i == 3 || i == 4 ? -0.0 : 0.0;
        data[i * t.row_stride + j * t.col_stride] = v;
      }
    char path[128];
    snprintf(path, sizeof path, "%s/table.csv", g_dir);
    hs_error err = {0};
    assert_int_equal(hs_write_csv(path, &t, &err), HS_OK);
    char *text = read_text(path, NULL);
    assert_non_null(text);
    const char *s = strchr(text, '\n');
    assert_memory_equal(text, "t,a,b,c,d,e\n", 12);
    ++s;
    for (long i = 0; i < ROWS; ++i)
      for (int j = 0; j < COLS; ++j) {
        char *end;
        double v = strtod(s, &end);
        assert_true(end != s);
        assert_int_equal(*end, j + 1 < COLS ? ',' : '\n');
        assert_true(same_bits(v, data[i * t.row_stride + j * t.col_stride]));
        s = end + 1;
      }
    assert_int_equal(*s, '\0');
    free(text);
    unlink(path);
  }
  free(data);
}

/* ------------------------------------------------------------------ provenance */

/* FIPS 180-2, Appendix B: the examples' message digests. */
static void test_sha256_fips_examples(void **state) {
  (void)state;
  char hex[65];
  hs_sha256_hex("abc", 3, hex);
  assert_string_equal(hex, "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  const char *two = "abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq";
  hs_sha256_hex(two, strlen(two), hex);
  assert_string_equal(hex, "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  char *million = malloc(1000000);
  assert_non_null(million);
  memset(million, 'a', 1000000);
  hs_sha256_hex(million, 1000000, hex);
  assert_string_equal(hex, "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
  free(million);
  hs_sha256_hex("", 0, hex); /* the empty message (NIST's published value) */
  assert_string_equal(hex, "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
}

static void test_record_csv_provenance_lines(void **state) {
  (void)state;
  double data[2 * 6] = {0, 1, 2, 3, 4, 5, 1e-5, -1, 0.5, 7, 2.07e7, 6.3e-4};
  hs_table t = {6, 2, k_cols, data, 6, 1};
  const char *scenario = "plant:\n  supply_pressure_Pa: 20700000\nsolver:\n  dt_s: 1e-05";
  hs_provenance prov = {"hscara run x --set a=1", "x", scenario, "2026-01-02T03:04:05Z"};
  char path[128];
  snprintf(path, sizeof path, "%s/rec.csv", g_dir);
  hs_error err = {0};
  assert_int_equal(hs_write_record_csv(path, &t, &prov, &err), HS_OK);
  char *text = read_text(path, NULL);
  assert_non_null(text);
  char expect[2048];
  snprintf(expect, sizeof expect,
           "# hscara-record 1\n# version: %s\n# commit: %s\n# command: hscara run x --set a=1\n"
           "# date_utc: 2026-01-02T03:04:05Z\n# scenario_name: x\n"
           "# units: t=s a=N_m b=rad c=- d=Pa e=m^3/s\n",
           hs_version(), hs_commit());
  assert_memory_equal(text, expect, strlen(expect));
  /* the embedded scenario: each line after "#   ", newline-terminated, and its hash */
  const char *h = strstr(text, "# scenario_sha256: ");
  assert_non_null(h);
  char embedded[512] = "";
  const char *s = strstr(text, "# scenario:\n");
  assert_non_null(s);
  for (s += 12; strncmp(s, "#   ", 4) == 0;) {
    const char *nl = strchr(s, '\n');
    strncat(embedded, s + 4, (size_t)(nl - s - 4) + 1);
    s = nl + 1;
  }
  char want[512];
  snprintf(want, sizeof want, "%s\n", scenario);
  assert_string_equal(embedded, want);
  char hex[65];
  hs_sha256_hex(embedded, strlen(embedded), hex);
  assert_memory_equal(h + 19, hex, 64);
  assert_string_equal(s, "t,a,b,c,d,e\n0,1,2,3,4,5\n1e-05,-1,0.5,7,20700000,0.00063\n");
  free(text);
  unlink(path);
}

static void expect_mat_text(mat_t *mat, const char *name, const char *text) {
  matvar_t *v = Mat_VarRead(mat, name);
  if (!v) print_error("no variable %s\n", name);
  assert_non_null(v);
  assert_int_equal(v->class_type, MAT_C_CHAR);
  assert_int_equal(v->dims[1], strlen(text));
  assert_memory_equal(v->data, text, strlen(text));
  Mat_VarFree(v);
}

static void test_record_mat_provenance_variables(void **state) {
  (void)state;
  double data[3 * 6];
  for (int i = 0; i < 18; ++i) data[i] = 0.1 * i;
  hs_table t = {6, 3, k_cols, data, 6, 1};
  hs_provenance prov = {"hscara run y", "y", "solver:\n  dt_s: 1e-05\n", "2026-01-02T03:04:05Z"};
  char path[128];
  snprintf(path, sizeof path, "%s/rec.mat", g_dir);
  hs_error err = {0};
  assert_int_equal(hs_write_record_mat(path, &t, &prov, &err), HS_OK);
  mat_t *mat = Mat_Open(path, MAT_ACC_RDONLY);
  assert_non_null(mat);
  expect_mat_text(mat, "hscara_version", hs_version());
  expect_mat_text(mat, "hscara_commit", hs_commit());
  expect_mat_text(mat, "command", "hscara run y");
  expect_mat_text(mat, "date_utc", "2026-01-02T03:04:05Z");
  expect_mat_text(mat, "scenario_name", "y");
  expect_mat_text(mat, "scenario", "solver:\n  dt_s: 1e-05\n");
  matvar_t *v = Mat_VarRead(mat, "a");
  assert_non_null(v);
  for (int i = 0; i < 3; ++i) assert_true(((double *)v->data)[i] == data[i * 6 + 1]);
  Mat_VarFree(v);
  Mat_Close(mat);
  unlink(path);
}

/* CRC-32 as the PNG standard's Annex D gives it, bit by bit (no table). */
static uint32_t crc32_bitwise(const unsigned char *p, size_t n) {
  uint32_t c = 0xffffffffu;
  for (size_t i = 0; i < n; ++i) {
    c ^= p[i];
    for (int k = 0; k < 8; ++k) c = c & 1u ? 0xEDB88320u ^ (c >> 1) : c >> 1;
  }
  return ~c;
}

static uint32_t be32(const unsigned char *b) {
  return (uint32_t)b[0] << 24 | (uint32_t)b[1] << 16 | (uint32_t)b[2] << 8 | (uint32_t)b[3];
}

static void small_figure(const char *path, int *rc, hs_error *err) {
  double x[40], y[40];
  for (int i = 0; i < 40; ++i) {
    x[i] = 0.025 * i;
    y[i] = cos(8.0 * x[i]);
  }
  hs_series s = {x, y, 40, "cos", HS_LINE_SOLID, 1};
  hs_panel p = {"a figure", "time t (s)", "y (-)", &s, 1, 0};
  const hs_png_text text[2] = {{"Title", "a figure"},
                               {"scenario_name", "rig-p2, \xc3\xa9t\xc3\xa9"}};
  *rc = hs_plot_png_text(path, 320, 240, &p, 1, 1, text, 2, err);
}

/* Every chunk's CRC right (a second, bitwise CRC); the text chunks there. */
static void test_png_chunks_and_text(void **state) {
  (void)state;
  assert_int_equal(crc32_bitwise((const unsigned char *)"123456789", 9), 0xCBF43926u);
  char path[128];
  snprintf(path, sizeof path, "%s/fig.png", g_dir);
  hs_error err = {0};
  int rc;
  hs_provenance_set_command(2, (char *const[]){"/usr/bin/hscara", "reproduce", NULL});
  small_figure(path, &rc, &err);
  assert_int_equal(rc, HS_OK);
  size_t n;
  unsigned char *png = (unsigned char *)read_text(path, &n);
  assert_non_null(png);
  assert_memory_equal(png, "\x89PNG\r\n\x1a\n", 8);
  size_t pos = 8;
  int ntext = 0, saw_iend = 0, saw_itxt = 0;
  char texts[2048] = "";
  while (pos + 12 <= n) {
    uint32_t len = be32(png + pos);
    assert_true(pos + 12 + len <= n);
    assert_int_equal(crc32_bitwise(png + pos + 4, 4 + len), be32(png + pos + 8 + len));
    if (memcmp(png + pos + 4, "tEXt", 4) == 0) {
      ++ntext;
      char kv[512]; /* key NUL value -> "key=value|" */
      assert_true(len + 2 < sizeof kv);
      memcpy(kv, png + pos + 8, len);
      for (uint32_t c = 0; c < len; ++c)
        if (!kv[c]) kv[c] = '=';
      kv[len] = '|';
      kv[len + 1] = '\0';
      strncat(texts, kv, sizeof texts - strlen(texts) - 1);
    }
    if (memcmp(png + pos + 4, "iTXt", 4) == 0) saw_itxt = 1;
    if (memcmp(png + pos + 4, "IEND", 4) == 0) saw_iend = 1, assert_int_equal(pos + 12, n);
    pos += 12 + len;
  }
  assert_true(saw_iend);
  assert_true(saw_itxt); /* the non-ASCII scenario name */
  char want[256];
  snprintf(want, sizeof want, "hscara_version=%s|", hs_version());
  assert_non_null(strstr(texts, want));
  snprintf(want, sizeof want, "hscara_commit=%s|", hs_commit());
  assert_non_null(strstr(texts, want));
  assert_non_null(strstr(texts, "command=hscara reproduce|"));
  assert_non_null(strstr(texts, "date_utc=20"));
  assert_non_null(strstr(texts, "Title=a figure|"));
  assert_true(ntext >= 6);
  free(png);
  unlink(path);
}

/* ------------------------------------------------------------------ fault injection */

static const struct {
  int sticky;
  const char *name, *text;
  int err;
} k_modes[] = {{1, "ENOSPC", "No space left on device", ENOSPC},
               {0, "EIO", "Input/output error", EIO},
               {0, "EPIPE", "Broken pipe", EPIPE}};

/* One failed command: exit 2, `target` named with the reason (the injected one, or the
 * verification's finding for writers that do not report it: matio, cairo), sub/ empty. */
static void expect_failed_cleanly(const char *cmd, const char *sub, const char *target,
                                  size_t mode, long at, long calls) {
  int rc = g_res.status, left = count_entries(sub);
  if (rc != 2 || !strstr(g_res.err, target) || left != 0)
    print_error("%s with %s at call %ld of %ld: exit %d, %d files left, stderr: %s\n", cmd,
                k_modes[mode].name, at, calls, rc, left, g_res.err);
  assert_int_equal(rc, 2);
  expect_err(target);
  if (!strstr(g_res.err, k_modes[mode].text)) expect_err("write failed: the ");
  assert_int_equal(left, 0);
}

/* Runs `cmd` (in the scratch directory, writing into sub/) once to count the calls on
 * files matching `match`, then fails call N for each N in `ats` (NULL: every N), in
 * every mode (or only the first, sticky one). Returns the number of calls. */
static long fault_command(const char *cmd, const char *sub, const char *match,
                          const char *target, int all_modes, const long *ats, int nats) {
  clear_dir(sub);
  assert_int_equal(sh("%s %s >/dev/null", fault_env(match, 0, 1, "ENOSPC"), cmd), 0);
  const long calls = read_count();
  assert_true(calls >= 3); /* at least a write, the close and the rename */
  assert_true(count_entries(sub) >= 1);
  for (size_t m = 0; m < (all_modes ? 3u : 1u); ++m)
    for (long k = 0; k < (ats ? nats : calls); ++k) {
      long at = ats ? ats[k] : k + 1;
      if (at > calls) at = calls;
      clear_dir(sub);
      sh("%s %s >/dev/null", fault_env(match, at, k_modes[m].sticky, k_modes[m].name), cmd);
      expect_failed_cleanly(cmd, sub, target, m, at, calls);
    }
  return calls;
}

static void need_shim(void) {
  if (!g_shim || access(g_shim, R_OK) != 0) print_error("HSCARA_FAULT_SHIM not set or missing\n");
  assert_non_null(g_shim);
  assert_int_equal(access(g_shim, R_OK), 0);
}

/* `hscara run`'s CSV: every call, every mode, through the command. */
static void test_fault_run_csv(void **state) {
  (void)state;
  need_shim();
  char cmd[2600];
  snprintf(cmd, sizeof cmd, "'%s' run rig-p2 --set solver.duration_s=0.01 -q -o fcsv", g_bin);
  fault_command(cmd, "fcsv", "fcsv/", "fcsv/rig-p2.csv", 1, NULL, 0);
}

/* `hscara run`'s MAT through the command, at calls spread over the file (matio makes
 * thousands; test_fault_writers_every_call fails every one of them in process). */
static void test_fault_run_mat(void **state) {
  (void)state;
  need_shim();
  char cmd[2600];
  snprintf(cmd, sizeof cmd,
           "'%s' run rig-p2 --set solver.duration_s=0.002 --format mat -q -o fmat", g_bin);
  const long ats[] = {1, 2, 3, 50, 400, 900, 1500, 2000, 1000000 /* the last */};
  long calls = fault_command(cmd, "fmat", "fmat/", "fmat/rig-p2.mat", 0, ats, 9);
  assert_true(calls > 1000); /* matio's many small writes */
}

/* The writers in a child process under the shim, failing every call N of one write in
 * every mode: the run's CSV and MAT records (all the record's columns), a PNG figure
 * and reproduce's CSV. The child prints how many calls one write makes. */
static void test_fault_writers_every_call(void **state) {
  (void)state;
  need_shim();
  const char *kinds[4] = {"csv", "mat", "png", "repro"};
  const long least[4] = {3, 200, 10, 3};
  for (int k = 0; k < 4; ++k) {
    clear_dir("floop");
    char out[128];
    snprintf(out, sizeof out, "%s/calls.txt", g_dir);
    int rc = sh("%s '%s' --child-loop %s '%s/floop' >'%s'", fault_env("", 0, 1, "ENOSPC"),
                g_self, kinds[k], g_dir, out);
    if (rc) print_error("%s: %s\n", kinds[k], g_res.err);
    assert_int_equal(rc, 0);
    char *t = read_text(out, NULL);
    assert_non_null(t);
    long calls = 0, unharmed = -1;
    assert_int_equal(sscanf(t, "%ld %ld", &calls, &unharmed), 2);
    free(t);
    if (calls < least[k]) print_error("%s: only %ld calls\n", kinds[k], calls);
    assert_true(calls >= least[k]);
    assert_true(unharmed <= 4); /* at most the final flush and close, in two modes */
  }
}
/* The whole command: a disk that fills up inside one figure. That figure is missing,
 * the message names it, the other files are complete, no temporary remains. */
static void test_fault_reproduce_command(void **state) {
  (void)state;
  need_shim();
  clear_dir("frc");
  int rc = sh("%s '%s' reproduce -q -o frc --sweep-points 2 >/dev/null",
              fault_env("fig000_14_joint1", 3, 1, "ENOSPC"), g_bin);
  assert_int_equal(rc, 2);
  expect_err("frc/fig000_14_joint1.png");
  char path[256];
  snprintf(path, sizeof path, "%s/frc/fig000_14_joint1.png", g_dir);
  assert_int_equal(access(path, F_OK), -1);
  snprintf(path, sizeof path, "%s/frc/fig000_15_joint2.png", g_dir);
  assert_int_equal(access(path, F_OK), 0);
  char sub[128];
  snprintf(sub, sizeof sub, "%s/frc", g_dir);
  DIR *d = opendir(sub);
  assert_non_null(d);
  for (struct dirent *e; (e = readdir(d)) != NULL;) assert_null(strstr(e->d_name, ".tmp-"));
  closedir(d);
}

/* ------------------------------------------------------------------ signals, stdout */

static void test_signals_remove_the_temporary(void **state) {
  (void)state;
  const int sigs[3] = {SIGINT, SIGTERM, SIGHUP};
  for (int k = 0; k < 3; ++k) {
    clear_dir("sig");
    char out[128];
    snprintf(out, sizeof out, "%s/sig", g_dir);
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
      for (int s = 0; s < 3; ++s) signal(sigs[s], SIG_DFL);
      int devnull = open("/dev/null", O_WRONLY);
      dup2(devnull, 1);
      dup2(devnull, 2);
      execl(g_bin, "hscara", "run", "--set", "solver.duration_s=1000", "-q", "-o", out,
            (char *)NULL);
      _exit(127);
    }
    /* the temporary exists from before the simulation starts */
    int seen = 0;
    for (int i = 0; i < 2000 && !seen; ++i) {
      seen = count_entries("sig") == 1;
      if (!seen) nanosleep(&(struct timespec){0, 5000000}, NULL);
    }
    assert_true(seen);
    assert_int_equal(kill(pid, sigs[k]), 0);
    int st;
    assert_int_equal(waitpid(pid, &st, 0), pid);
    assert_true(WIFSIGNALED(st));
    assert_int_equal(WTERMSIG(st), sigs[k]);
    assert_int_equal(count_entries("sig"), 0);
  }
}

static void test_stdout_that_cannot_be_written(void **state) {
  (void)state;
  assert_int_equal(sh("'%s' list >/dev/full", g_bin), 2);
  expect_err("hscara: list: stdout: write failed: No space left on device");
  assert_int_equal(sh("'%s' params >/dev/full", g_bin), 2);
  expect_err("stdout: write failed");
  assert_int_equal(sh("'%s' run --help >/dev/full", g_bin), 2);
  assert_int_equal(sh("'%s' run rig-p2 --set solver.duration_s=0.02 -o - >/dev/full", g_bin), 2);
  expect_err("stdout: write failed: No space left on device");
  /* a reader that goes away: EPIPE, reported, not a silent SIGPIPE death */
  int p[2];
  assert_int_equal(pipe(p), 0);
  close(p[0]);
  pid_t pid = fork();
  assert_true(pid >= 0);
  if (pid == 0) {
    dup2(p[1], 1);
    int devnull = open("/dev/null", O_WRONLY);
    dup2(devnull, 2);
    execl(g_bin, "hscara", "run", "rig-p2", "--set", "solver.duration_s=0.05", "-o", "-",
          (char *)NULL);
    _exit(127);
  }
  close(p[1]);
  int st;
  assert_int_equal(waitpid(pid, &st, 0), pid);
  assert_true(WIFEXITED(st));
  assert_int_equal(WEXITSTATUS(st), 2);
}

/* ------------------------------------------------------------------ the child, main */

/* One output through the library, as the commands write it: a record of the record's
 * columns (a MAT file of its first four: each kind of variable, columns, both structs
 * and the text rows, at a tenth of the ~2,500 calls of all 36 columns, which matio
 * makes at ~10 ms a file since it rereads the file for every variable; the command's
 * full MAT record is failed at calls spread over it by test_fault_run_mat). */
static int write_one(const char *kind, const char *path, hs_error *err) {
  static double data[5 * HS_REC_NCOL];
  for (int i = 0; i < 5 * HS_REC_NCOL; ++i) data[i] = 1e-3 * i - 0.05;
  const int is_mat = strcmp(kind, "mat") == 0;
  hs_table t = {is_mat ? 4 : HS_REC_NCOL, 5, hs_record_columns(), data, HS_REC_NCOL, 1};
  hs_provenance prov = {NULL, "rig-p2", "solver:\n  dt_s: 1e-05\n", NULL};
  if (strcmp(kind, "csv") == 0) return hs_write_record_csv(path, &t, &prov, err);
  if (strcmp(kind, "mat") == 0) return hs_write_record_mat(path, &t, &prov, err);
  if (strcmp(kind, "png") == 0) {
    int rc;
    small_figure(path, &rc, err);
    return rc;
  }
  hs_repro_row rows[3];
  for (int i = 0; i < 3; ++i)
    rows[i] = (hs_repro_row){"R1.x", "a quantity", "s", 1.5, 1.6, 0.0667, 1, 1, ""};
  hs_repro_result r;
  memset(&r, 0, sizeof r);
  r.rows = rows;
  r.nrows = 3;
  return hs_repro_write_csv(path, &r, err);
}

static int dir_is_empty(const char *dir) { return hs_test_count_entries(dir) == 0; }

/* Under the shim (re-armed through its hs_fault_arm between writes): every call N of one
 * write fails in every mode; each must give HS_EIO naming the file, and no file. */
static int child_loop(const char *kind, const char *dir) {
  void (*arm)(const char *, long, int, int);
  long (*calls)(void);
  *(void **)&arm = dlsym(RTLD_DEFAULT, "hs_fault_arm");
  *(void **)&calls = dlsym(RTLD_DEFAULT, "hs_fault_calls");
  if (!arm || !calls) {
    fprintf(stderr, "the fault-injection library is not loaded\n");
    return 3;
  }
  char match[600], path[700];
  snprintf(match, sizeof match, "%s/", dir);
  snprintf(path, sizeof path, "%s/out.%s", dir,
           strcmp(kind, "mat") == 0 ? "mat" : strcmp(kind, "png") == 0 ? "png" : "csv");
  hs_provenance_set_command(2, (char *const[]){"hscara", "run", NULL});
  setenv("SOURCE_DATE_EPOCH", "1767225600", 1); /* the same bytes every time */
  hs_error err = {0};
  arm(match, 0, 1, ENOSPC);
  int rc = write_one(kind, path, &err);
  const long n = calls();
  arm(NULL, 0, 1, ENOSPC);
  size_t ref_n = 0, got_n = 0;
  char *ref = rc ? NULL : read_text(path, &ref_n);
  if (rc || !ref || unlink(path) != 0) {
    fprintf(stderr, "%s: the write without faults failed: %s\n", kind, err.msg);
    return 1;
  }
  long unharmed = 0;
  for (size_t m = 0; m < sizeof k_modes / sizeof k_modes[0]; ++m)
    for (long at = 1; at <= n; ++at) {
      memset(&err, 0, sizeof err);
      arm(match, at, k_modes[m].sticky, k_modes[m].err);
      rc = write_one(kind, path, &err);
      arm(NULL, 0, 1, ENOSPC);
      if (rc == HS_OK && !k_modes[m].sticky) {
        /* a single failed fflush/fclose of a library's stream with nothing left in its
         * buffer loses nothing: the file must then be complete and the same */
        char *got = read_text(path, &got_n);
        const int same = got && got_n == ref_n && memcmp(got, ref, ref_n) == 0;
        free(got);
        unlink(path);
        if (same) {
          ++unharmed;
          continue;
        }
        fprintf(stderr, "%s with %s at call %ld of %ld: success with a different file\n",
                kind, k_modes[m].name, at, n);
        return 1;
      }
      const int named = strstr(err.msg, path) != NULL;
      const int why = strstr(err.msg, k_modes[m].text) || strstr(err.msg, "write failed: the ");
      if (rc != HS_EIO || !named || !why || !dir_is_empty(dir)) {
        fprintf(stderr, "%s with %s at call %ld of %ld: rc %d, message '%s', %s\n", kind,
                k_modes[m].name, at, n, rc, err.msg,
                dir_is_empty(dir) ? "no file" : "FILES LEFT");
        return 1;
      }
    }
  free(ref);
  printf("%ld %ld\n", n, unharmed);
  return 0;
}
static int setup(void **state) {
  (void)state;
  hs_test_tool_path(g_bin, sizeof g_bin); /* the commands run in the scratch directory */
  g_shim = getenv("HSCARA_FAULT_SHIM");
  snprintf(g_dir, sizeof g_dir, "/tmp/hscara_test_output_XXXXXX");
  assert_non_null(mkdtemp(g_dir));
  /* reproduce draws with PLplot: its font caches under LeakSanitizer are not ours */
  assert_int_equal(hs_test_lsan_for_children(g_dir), 0);
  return 0;
}

static int teardown(void **state) {
  (void)state;
  return hs_test_scratch_remove(g_dir);
}

int main(int argc, char **argv) {
  if (argc == 4 && strcmp(argv[1], "--child-loop") == 0) return child_loop(argv[2], argv[3]);
  if (!realpath(argv[0], g_self)) snprintf(g_self, sizeof g_self, "%s", argv[0]);
  const char *filter = getenv("HS_TEST_FILTER"); /* while working on one test */
  if (filter && *filter) cmocka_set_test_filter(filter);
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_format_roundtrip_every_kind),
      cmocka_unit_test(test_format_is_shortest),
      cmocka_unit_test(test_format_zero_and_nonfinite),
      cmocka_unit_test(test_csv_writer_roundtrips_every_double),
      cmocka_unit_test(test_sha256_fips_examples),
      cmocka_unit_test(test_record_csv_provenance_lines),
      cmocka_unit_test(test_record_mat_provenance_variables),
      cmocka_unit_test(test_png_chunks_and_text),
      cmocka_unit_test(test_fault_run_csv),
      cmocka_unit_test(test_fault_run_mat),
      cmocka_unit_test(test_fault_writers_every_call),
      cmocka_unit_test(test_fault_reproduce_command),
      cmocka_unit_test(test_signals_remove_the_temporary),
      cmocka_unit_test(test_stdout_that_cannot_be_written),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
