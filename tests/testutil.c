#define _POSIX_C_SOURCE 200809L
#include "testutil.h"

#include <dirent.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "hscara/io.h"
#include "hscara/loop.h"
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
  for (int i = 0; i < m->njoints; ++i) { /* a joint held rigid has no chambers */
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

/* ------------------------------------------------ hostile input */

hs_test_outcome hs_test_guarded(int (*fn)(const void *arg, hs_error *err), const void *arg,
                                unsigned seconds) {
  int fds[2];
  assert_int_equal(pipe(fds), 0);
  pid_t pid = fork();
  assert_true(pid >= 0);
  if (pid == 0) {
    close(fds[0]);
    alarm(seconds);
    hs_error err = {0};
    hs_test_outcome o = {0, ""};
    o.rc = fn(arg, &err);
    if (o.rc) snprintf(o.msg, sizeof o.msg, "%s", err.msg);
    ssize_t w = write(fds[1], &o, sizeof o);
    _exit(w == (ssize_t)sizeof o ? 0 : 3);
  }
  close(fds[1]);
  hs_test_outcome o;
  size_t got = 0;
  while (got < sizeof o) {
    ssize_t n = read(fds[0], (char *)&o + got, sizeof o - got);
    if (n <= 0) break;
    got += (size_t)n;
  }
  close(fds[0]);
  int st;
  assert_int_equal(waitpid(pid, &st, 0), pid);
  if (WIFSIGNALED(st)) print_error("the read was killed by signal %d (a hang?)\n", WTERMSIG(st));
  assert_true(WIFEXITED(st) && WEXITSTATUS(st) == 0);
  assert_int_equal(got, sizeof o);
  return o;
}

void hs_test_expect_outcome(const hs_test_outcome *o, int code, const char *what, va_list ap) {
  if (o->rc != code) print_error("%s: rc %d (%s), expected %d\n", what, o->rc, o->msg, code);
  assert_int_equal(o->rc, code);
  assert_true(strlen(o->msg) > 10);
  hs_test_expect_fragments(o->msg, what, ap);
}

void hs_test_put(hs_test_text *t, const char *fmt, ...) {
  va_list ap;
  for (;;) {
    va_start(ap, fmt);
    int n = vsnprintf(t->s ? t->s + t->len : NULL, t->s ? t->cap - t->len : 0, fmt, ap);
    va_end(ap);
    assert_true(n >= 0);
    if (t->s && t->len + (size_t)n < t->cap) {
      t->len += (size_t)n;
      return;
    }
    t->cap = t->cap ? 2 * t->cap + (size_t)n : 4096 + (size_t)n;
    t->s = realloc(t->s, t->cap);
    assert_non_null(t->s);
  }
}

char *hs_test_alias_bomb(void) {
  hs_test_text t = {0};
  hs_test_put(&t, "a0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol]\n");
  for (int i = 1; i < 10; ++i)
    hs_test_put(&t, "a%d: &a%d [*a%d, *a%d, *a%d, *a%d, *a%d, *a%d, *a%d, *a%d, *a%d]\n", i, i,
                i - 1, i - 1, i - 1, i - 1, i - 1, i - 1, i - 1, i - 1, i - 1);
  return t.s;
}

const char *hs_test_bin(void) {
  static char path[2048];
  if (!path[0]) hs_test_tool_path(path, sizeof path);
  return path;
}

int hs_test_sh(const char *dir, const char *fmt, ...) {
  char cmd[4096], line[4400];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(cmd, sizeof cmd, fmt, ap);
  va_end(ap);
  snprintf(line, sizeof line, "cd '%s' && { %s ; } 2>'%s/err.txt'", dir, cmd, dir);
  int st = system(line);
  assert_true(st != -1 && WIFEXITED(st));
  return WEXITSTATUS(st);
}

void hs_test_expect_stderr(const char *dir, const char *frag) {
  char path[1200], buf[4096] = "";
  snprintf(path, sizeof path, "%s/err.txt", dir);
  FILE *f = fopen(path, "r");
  assert_non_null(f);
  size_t n = fread(buf, 1, sizeof buf - 1, f);
  buf[n] = '\0';
  fclose(f);
  if (!strstr(buf, frag)) print_error("stderr '%s' lacks '%s'\n", buf, frag);
  assert_non_null(strstr(buf, frag));
}

void hs_test_write_file(const char *path, const void *data, size_t len) {
  FILE *f = fopen(path, "wb");
  assert_non_null(f);
  assert_int_equal(fwrite(data, 1, len, f), len);
  assert_int_equal(fclose(f), 0);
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

hs_experiment *hs_test_run_experiment(const hs_experiment_params *p) {
  hs_experiment *e = NULL;
  hs_error err = {0};
  int rc = hs_experiment_create(p, &e, &err);
  if (rc == HS_OK) rc = hs_experiment_run(e, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  return e;
}

void hs_test_loop_memory_roundtrip(struct hs_loop *L, const char *const *names, int nnames) {
  hs_state_ref refs[256];
  const int n = hs_loop_states(L, refs, 256);
  for (int j = 0; j < nnames; ++j) {
    int found = 0;
    for (int i = 0; i < n && i < 256; ++i) found += strcmp(refs[i].info.name, names[j]) == 0;
    if (found != 1) print_error("state %s exposed %d times\n", names[j], found);
    assert_int_equal(found, 1);
  }
  const hs_model *m = hs_loop_model(L);
  double *x = calloc((size_t)m->nx, sizeof(double));
  assert_non_null(x);
  hs_loop_initial_state(L, x);
  double u[2] = {0.0, 0.0};
  for (int k = 0; k < 200; ++k) assert_int_equal(hs_loop_sample(L, 0.02 + k * 1e-5, x, u), 0);
  void *buf = malloc(hs_loop_mem_size(L));
  assert_non_null(buf);
  hs_loop_mem_save(L, buf);
  double u1[2] = {0.0, 0.0}, u2[2] = {0.0, 0.0};
  x[m->off_pa[0]] += 1e5; /* a pressure the loop's filters and inner loops act on */
  assert_int_equal(hs_loop_sample(L, 0.03, x, u1), 0);
  assert_int_equal(hs_loop_sample(L, 0.03001, x, u1), 0);
  hs_loop_mem_restore(L, buf);
  assert_int_equal(hs_loop_sample(L, 0.03, x, u2), 0);
  assert_int_equal(hs_loop_sample(L, 0.03001, x, u2), 0);
  assert_true(u1[0] == u2[0] && u1[1] == u2[1]);
  free(buf);
  free(x);
}
