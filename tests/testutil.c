#define _POSIX_C_SOURCE 200809L
#include "testutil.h"

#include <dirent.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "hscara/io.h"
#include "hscara/plant.h"

void hs_assert_rel_(double a, double b, double tol, double floor_, const char *what,
                    const char *file, int line) {
  double scale = fabs(b) > floor_ ? fabs(b) : floor_;
  double err = fabs(a - b) / scale;
  if (!(err <= tol)) {
    print_error("%s:%d: %s = %.12g, expected %.12g (relative error %.3g > %.3g)\n", file, line,
                what, a, b, err, tol);
    _fail(file, line);
  }
}

double hs_test_uniform(uint64_t *s, double lo, double hi) {
  uint64_t x = *s;
  x ^= x >> 12;
  x ^= x << 25;
  x ^= x >> 27;
  *s = x;
  double u = (double)((x * 2685821657736338717ull) >> 11) * (1.0 / 9007199254740992.0);
  return lo + (hi - lo) * u;
}

#if defined(__has_feature)
#if __has_feature(address_sanitizer)
#define HS_TEST_ASAN 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__)
#define HS_TEST_ASAN 1
#endif

#define HS_TEST_LSAN_SUPP                                                                          \
  "leak:libfontconfig.so\nleak:libltdl.so\nleak:libcairo.so\nleak:libpango\n"

int hs_test_lsan_for_children(const char *dir) {
  char supp[512], env[600];
  snprintf(supp, sizeof supp, "%s/lsan.supp", dir);
  FILE *f = fopen(supp, "w");
  if (!f) return -1;
  fputs(HS_TEST_LSAN_SUPP, f);
  if (fclose(f) != 0) return -1;
  snprintf(env, sizeof env, "suppressions=%s", supp);
  return setenv("LSAN_OPTIONS", env, 1);
}

#ifdef HS_TEST_ASAN
/* PLplot's cairo driver leaves fontconfig's, libltdl's, cairo's and pango's caches
 * allocated at exit (not ours); LeakSanitizer reads this hook in every test. */
const char *__lsan_default_suppressions(void);
const char *__lsan_default_suppressions(void) {
  return HS_TEST_LSAN_SUPP;
}
#endif

double hs_test_hydraulic_energy(const struct hs_model *m, const double *x,
                                const double p_ref[4], double beta) {
  double q[3], qd[3];
  hs_model_coords(m, x, q, qd);
  double e = 0.0;
  for (int i = 0; i < 2; ++i) {
    const hs_actuator_params *ap = &m->actuator[i].p;
    double th = q[i + 1];
    double v[2] = {ap->dead_volume + ap->displacement * (th - ap->angle_min),
                   ap->dead_volume + ap->displacement * (ap->angle_max - th)};
    double p[2] = {x[m->off_pa[i]], x[m->off_pb[i]]};
    for (int k = 0; k < 2; ++k) {
      double pr = p_ref[2 * i + k];
      e += v[k] * ((pr + beta) * exp((p[k] - pr) / beta) - (p[k] + beta));
    }
  }
  return e;
}

double hs_test_total_energy(const struct hs_model *m, const double *x, const double p_ref[4],
                            double beta) {
  return hs_model_mechanical_energy(m, x) + hs_test_hydraulic_energy(m, x, p_ref, beta);
}

char *hs_test_read_file(const char *path, size_t *n_out) {
  FILE *f = fopen(path, "rb");
  if (!f) return NULL;
  size_t cap = 1 << 16, n = 0;
  char *buf = malloc(cap);
  for (size_t got; buf && (got = fread(buf + n, 1, cap - n - 1, f)) > 0;) {
    n += got;
    if (cap - n - 1 == 0) {
      char *bigger = realloc(buf, 2 * cap);
      if (!bigger) free(buf);
      buf = bigger;
      cap *= 2;
    }
  }
  fclose(f);
  if (!buf) return NULL;
  buf[n] = '\0';
  if (n_out) *n_out = n;
  return buf;
}

int hs_test_count_entries(const char *dir) {
  DIR *d = opendir(dir);
  if (!d) return -1;
  int n = 0;
  for (struct dirent *e; (e = readdir(d)) != NULL;)
    if (strcmp(e->d_name, ".") && strcmp(e->d_name, "..")) ++n;
  closedir(d);
  return n;
}

void hs_test_tool_path(char *out, size_t n) {
  const char *bin = getenv("HSCARA_BIN");
  char cwd[512] = "";
  if (!bin || bin[0] != '/') assert_non_null(getcwd(cwd, sizeof cwd));
  int w = snprintf(out, n, "%s%s%s/hscara", cwd, *cwd ? "/" : "", bin ? bin : ".");
  assert_true(w > 0 && (size_t)w < n);
}

char *hs_test_slurp(const char *path) { return hs_test_read_file(path, NULL); }

void hs_test_expect_fragments(const char *msg, const char *what, va_list ap) {
  for (const char *frag; (frag = va_arg(ap, const char *)) != NULL;) {
    if (!strstr(msg, frag)) print_error("%s: message '%s' lacks '%s'\n", what, msg, frag);
    assert_non_null(strstr(msg, frag));
  }
}

int hs_test_scratch_make(char *dir, size_t n, const char *tag) {
  snprintf(dir, n, "/tmp/hscara_%s_XXXXXX", tag);
  return mkdtemp(dir) ? 0 : -1;
}

int hs_test_scratch_remove(const char *dir) {
  char cmd[300];
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
  return system(cmd) == 0 ? 0 : -1;
}

void hs_test_expect_create_error(const struct hs_experiment_params *p, const char *needle) {
  hs_experiment *e = NULL;
  hs_error err = {0};
  int rc = hs_experiment_create(p, &e, &err);
  hs_experiment_free(&e);
  hs_param_qualify_message(err.msg, sizeof err.msg);
  if (rc == HS_OK || !strstr(err.msg, needle))
    print_error("expected an error naming '%s', got rc %d: %s\n", needle, rc, err.msg);
  assert_int_not_equal(rc, HS_OK);
  assert_non_null(strstr(err.msg, needle));
}
