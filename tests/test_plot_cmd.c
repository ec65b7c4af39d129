/* `hscara plot`: figures of a record's columns as PNG, SVG and PDF, checked against the
 * formats' own rules rather than against pictures:
 *   PNG (ISO/IEC 15948): the 8-byte signature, IHDR first with the figure's size, every
 *       chunk's CRC-32 right, IEND last;
 *   SVG: well-formed XML (xmllint) whose root element is <svg>;
 *   PDF (ISO 32000-1): "%PDF-1.x" header, "%%EOF" at the end, and startxref pointing at
 *       the cross-reference section ("xref" or an xref stream object).
 * Overlaying a second record adds its lines; x_ee against y_ee works; an unknown column
 * or format is an input error (exit 2) that leaves no file. */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "testutil.h"

static char g_bin[2048];
static char g_dir[64];

static int sh(const char *fmt, const char *arg) {
  char cmd[16384], inner[8192];
  snprintf(inner, sizeof inner, fmt, arg);
  snprintf(cmd, sizeof cmd, "cd '%s' && %s >>log.txt 2>err.txt", g_dir, inner);
  int st = system(cmd);
  return st != -1 && WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

static int hscara(const char *args) {
  char cmd[4096];
  snprintf(cmd, sizeof cmd, "'%s' %s", g_bin, args);
  return sh("%s", cmd);
}

static unsigned char *slurp(const char *name, long *n) {
  char path[256];
  snprintf(path, sizeof path, "%s/%s", g_dir, name);
  FILE *f = fopen(path, "rb");
  if (!f) return NULL;
  fseek(f, 0, SEEK_END);
  *n = ftell(f);
  fseek(f, 0, SEEK_SET);
  unsigned char *s = malloc((size_t)*n + 1);
  if (s && fread(s, 1, (size_t)*n, f) != (size_t)*n) *n = -1;
  fclose(f);
  if (s) s[*n > 0 ? *n : 0] = 0;
  return s;
}

static int exists(const char *name) {
  char path[256];
  struct stat st;
  snprintf(path, sizeof path, "%s/%s", g_dir, name);
  return stat(path, &st) == 0;
}

/* CRC-32 of ISO 3309 as the PNG standard specifies it (polynomial 0xEDB88320, reflected). */
static unsigned long crc32(const unsigned char *p, long n) {
  unsigned long c = 0xffffffffUL;
  for (long i = 0; i < n; ++i) {
    c ^= p[i];
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xedb88320UL & (0UL - (c & 1UL)));
  }
  return c ^ 0xffffffffUL;
}

static unsigned long be32(const unsigned char *p) {
  return ((unsigned long)p[0] << 24) | ((unsigned long)p[1] << 16) | ((unsigned long)p[2] << 8) | p[3];
}

static void check_png(const char *name, unsigned long width, unsigned long height) {
  long n;
  unsigned char *s = slurp(name, &n);
  assert_non_null(s);
  assert_true(n > 8 + 25 + 12);
  assert_memory_equal(s, "\x89PNG\r\n\x1a\n", 8);
  long off = 8;
  int chunks = 0, iend = 0;
  while (off + 12 <= n) {
    unsigned long len = be32(s + off);
    assert_true(off + 12 + (long)len <= n);
    const unsigned char *type = s + off + 4;
    if (chunks == 0) {
      assert_memory_equal(type, "IHDR", 4); /* IHDR comes first */
      assert_int_equal(len, 13);
      assert_int_equal(be32(type + 4), width);
      assert_int_equal(be32(type + 8), height);
    }
    assert_int_equal(crc32(type, 4 + (long)len), be32(type + 4 + len));
    ++chunks;
    off += 12 + (long)len;
    if (memcmp(type, "IEND", 4) == 0) {
      iend = 1;
      break;
    }
  }
  assert_true(iend);
  assert_int_equal(off, n); /* nothing after IEND */
  free(s);
}

static int count(const char *hay, const char *needle) {
  int c = 0;
  for (const char *p = strstr(hay, needle); p; p = strstr(p + 1, needle)) ++c;
  return c;
}

static int check_svg(const char *name) {
  assert_int_equal(sh("xmllint --noout %s", name), 0);
  long n;
  char *s = (char *)slurp(name, &n);
  assert_non_null(s);
  /* the root element, after the XML declaration */
  const char *p = s;
  if (strncmp(p, "<?xml", 5) == 0) p = strstr(p, "?>") + 2;
  while (*p == ' ' || *p == '\n' || *p == '\r') ++p;
  assert_memory_equal(p, "<svg", 4);
  int paths = count(s, "<path");
  free(s);
  return paths;
}

static void check_pdf(const char *name) {
  long n;
  char *s = (char *)slurp(name, &n);
  assert_non_null(s);
  assert_true(n > 100);
  assert_memory_equal(s, "%PDF-1.", 7);
  /* the last line is %%EOF (followed by at most an end of line) */
  long e = n;
  while (e > 0 && (s[e - 1] == '\n' || s[e - 1] == '\r')) --e;
  assert_true(e >= 5 && memcmp(s + e - 5, "%%EOF", 5) == 0);
  /* startxref gives the byte offset of the cross-reference section */
  char *sx = NULL; /* the last one (the file holds binary streams: no strstr) */
  for (long i = n - 9; i >= 0 && !sx; --i)
    if (memcmp(s + i, "startxref", 9) == 0) sx = s + i;
  assert_non_null(sx);
  long xref = strtol(sx + 9, NULL, 10);
  assert_true(xref > 0 && xref < n);
  int table = strncmp(s + xref, "xref", 4) == 0;
  int stream = 0;
  if (!table) { /* "N G obj" of a cross-reference stream */
    long a, b;
    char word[8];
    stream = sscanf(s + xref, "%ld %ld %7s", &a, &b, word) == 3 && strcmp(word, "obj") == 0;
  }
  assert_true(table || stream);
  free(s);
}

static void writes_png_svg_pdf(void **state) {
  (void)state;
  assert_int_equal(hscara("run arm-step -q -o rec --set solver.duration_s=0.2"), 0);
  assert_int_equal(hscara("plot rec/arm-step.csv theta1 theta1_ref torque1 -o fig.png --size 800x500"), 0);
  check_png("fig.png", 800, 500);
  assert_int_equal(hscara("plot rec/arm-step.csv theta1 theta1_ref torque1 -o fig.svg"), 0);
  check_svg("fig.svg");
  assert_int_equal(hscara("plot rec/arm-step.csv theta1 theta1_ref torque1 -o fig.pdf"), 0);
  check_pdf("fig.pdf");
}

static void overlays_and_xy(void **state) {
  (void)state;
  assert_int_equal(hscara("run arm-step -q -o rec --set solver.duration_s=0.2"), 0);
  assert_int_equal(hscara("run arm-step -q -o rec2 --set solver.duration_s=0.2 --set control.joint1.kp=4"), 0);
  assert_int_equal(hscara("plot rec/arm-step.csv theta1 -o one.svg"), 0);
  assert_int_equal(hscara("plot rec/arm-step.csv rec2/arm-step.csv theta1 -o two.svg"), 0);
  int one = check_svg("one.svg"), two = check_svg("two.svg");
  assert_true(two > one); /* the second record's line and its legend entry */
  assert_int_equal(hscara("plot rec/arm-step.mat theta1 -o m.png"), 2); /* no such file yet */
  assert_int_equal(hscara("run arm-step -q -o rec --format mat --set solver.duration_s=0.2"), 0);
  assert_int_equal(hscara("plot rec/arm-step.mat rec/arm-step.csv -x x_ee y_ee -o xy.png"), 0);
  check_png("xy.png", 1000, 600);
}

static void bad_input_leaves_no_file(void **state) {
  (void)state;
  assert_int_equal(hscara("run arm-step -q -o rec --set solver.duration_s=0.1"), 0);
  assert_int_equal(hscara("plot rec/arm-step.csv theta9 -o bad.png"), 2);
  long n;
  char *err = (char *)slurp("err.txt", &n);
  assert_non_null(strstr(err, "no column 'theta9'"));
  free(err);
  assert_false(exists("bad.png"));
  assert_int_equal(hscara("plot rec/arm-step.csv theta1 -o bad.gif"), 2);
  assert_false(exists("bad.gif"));
  assert_int_equal(hscara("plot theta1 -o bad.png"), 2);
  assert_false(exists("bad.png"));
}

int main(void) {
  const char *bin = getenv("HSCARA_BIN");
  snprintf(g_bin, sizeof g_bin, "%s/hscara", bin ? bin : ".");
  snprintf(g_dir, sizeof g_dir, "/tmp/hscara-plot-XXXXXX");
  if (!mkdtemp(g_dir)) return 1;
  /* under LeakSanitizer the hscara processes drawing with PLplot's cairo driver report
   * the caches fontconfig, libltdl, cairo and pango keep until exit (not ours): the same
   * suppressions as the tests' own (testutil.c), for the child processes */
  if (hs_test_lsan_for_children(g_dir)) return 1;
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(writes_png_svg_pdf),
      cmocka_unit_test(overlays_and_xy),
      cmocka_unit_test(bad_input_leaves_no_file),
  };
  int failed = cmocka_run_group_tests(tests, NULL, NULL);
  if (!failed) {
    char cmd[128];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", g_dir);
    if (system(cmd) != 0) return 1;
  }
  return failed;
}
