/* PNG figures: a real PNG of the requested size, and no file at all on failure. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "hscara/plot.h"
#include "testutil.h"

static unsigned be32(const unsigned char *b) {
  return (unsigned)b[0] << 24 | (unsigned)b[1] << 16 | (unsigned)b[2] << 8 | (unsigned)b[3];
}

static void test_png_written_with_size(void **state) {
  (void)state;
  char dir[] = "/tmp/hscara_plot_XXXXXX";
  assert_non_null(mkdtemp(dir));
  char path[256];
  snprintf(path, sizeof path, "%s/fig.png", dir);
  double x[50], y[50];
  for (int i = 0; i < 50; ++i) {
    x[i] = 0.01 * i;
    y[i] = sin(20.0 * x[i]);
  }
  hs_series s = {x, y, 50, "sin", HS_LINE_SOLID, 1};
  hs_panel p[2] = {{"a", "time t (s)", "y (-)", &s, 1, 0}, {"b", "x (m)", "y (m)", &s, 1, 1}};
  hs_error err = {0};
  assert_int_equal(hs_plot_png(path, 640, 480, p, 2, 1, &err), HS_OK);
  FILE *f = fopen(path, "rb");
  assert_non_null(f);
  unsigned char head[24];
  assert_int_equal(fread(head, 1, 24, f), 24);
  fclose(f);
  /* PNG signature, then the IHDR chunk: width and height, big-endian */
  assert_memory_equal(head, "\x89PNG\r\n\x1a\n", 8);
  assert_memory_equal(head + 12, "IHDR", 4);
  assert_int_equal(be32(head + 16), 640);
  assert_int_equal(be32(head + 20), 480);
  unlink(path);
  rmdir(dir);
}

static void test_bad_directory_leaves_nothing(void **state) {
  (void)state;
  double x[2] = {0, 1}, y[2] = {0, 1};
  hs_series s = {x, y, 2, NULL, HS_LINE_SOLID, 0};
  hs_panel p = {"a", "x", "y", &s, 1, 0};
  hs_error err = {0};
  const char *path = "/nonexistent_hscara_dir/fig.png";
  assert_int_not_equal(hs_plot_png(path, 640, 480, &p, 1, 1, &err), HS_OK);
  assert_int_equal(access(path, F_OK), -1);
  assert_non_null(strstr(err.msg, "fig.png"));
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_png_written_with_size),
      cmocka_unit_test(test_bad_directory_leaves_nothing),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
