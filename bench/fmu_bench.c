#define _XOPEN_SOURCE 700 /* realpath */
/* The FMU's fmi2DoStep against the library's own run of the same scenario. A program that
 * prints figures, not a test.
 *
 *   usage: fmu_bench [--duration S] [--step S] [--runs R] FMU_DIR...
 *
 * FMU_DIR is an unpacked FMU (hscara fmu SCENARIO --inputs V -o x.fmu; unzip x.fmu -d
 * FMU_DIR). Its scenario is read from FMU_DIR/resources/scenario.txt (the key=value lines
 * fixed at export), solver.duration_s set to S (default 0.5 s), and run twice:
 *   library  hs_experiment_create + hs_experiment_run (the record in memory, as hscara
 *            run without the file);
 *   FMU      binaries/linux64/ID.so loaded with dlopen, instantiated and initialised,
 *            then fmi2DoStep(t, step) over S (default communication step 1e-4 s), inputs
 *            left at their start values.
 * Printed: CPU time of each (median over R runs, default 3), split into the set-up
 * (create / instantiate + initialise) and the simulation (run / the doSteps), the cost
 * per communication step of both (the library's simulation time over the same number
 * of steps) and their ratio. bench/fmu_bench.sh exports, unpacks and runs it for the
 * three variants of line-full. */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "hscara/hscara.h"

static double cpu_now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int cmp(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

static double median(double *v, int n) {
  qsort(v, (size_t)n, sizeof *v, cmp);
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/* the FMI 2.0 calls used, declared from the standard */
typedef void *comp_t;
typedef struct {
  void (*logger)(void *, const char *, int, const char *, const char *, ...);
  void *(*alloc)(size_t, size_t);
  void (*release)(void *);
  void (*finished)(void *, int);
  void *env;
} callbacks;

static void logger(void *env, const char *name, int st, const char *cat, const char *fmt, ...) {
  (void)env;
  (void)cat;
  if (st < 3) return;
  va_list ap;
  va_start(ap, fmt);
  fprintf(stderr, "%s: ", name);
  vfprintf(stderr, fmt, ap);
  fputc('\n', stderr);
  va_end(ap);
}

static int attr(const char *s, const char *elem, const char *name, char *out, size_t n) {
  const char *e = strstr(s, elem);
  if (!e) return -1;
  char pat[64];
  snprintf(pat, sizeof pat, " %s=\"", name);
  const char *p = strstr(e, pat);
  if (!p) return -1;
  p += strlen(pat);
  const char *q = strchr(p, '"');
  if (!q || (size_t)(q - p) >= n) return -1;
  memcpy(out, p, (size_t)(q - p));
  out[q - p] = '\0';
  return 0;
}

static char *slurp(const char *path) {
  FILE *f = fopen(path, "rb");
  if (!f) return NULL;
  fseek(f, 0, SEEK_END);
  long n = ftell(f);
  fseek(f, 0, SEEK_SET);
  char *s = n >= 0 ? malloc((size_t)n + 1) : NULL;
  if (s && fread(s, 1, (size_t)n, f) != (size_t)n) {
    free(s);
    s = NULL;
  }
  if (s) s[n] = '\0';
  fclose(f);
  return s;
}

static int bench_one(const char *dir, double duration, double step, int runs) {
  char path[4200], id[128], guid[128], inputs[32] = "valves";
  snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
  char *md = slurp(path);
  if (!md || attr(md, "<CoSimulation", "modelIdentifier", id, sizeof id) ||
      attr(md, "<fmiModelDescription", "guid", guid, sizeof guid)) {
    fprintf(stderr, "fmu_bench: %s: not an unpacked FMU\n", dir);
    free(md);
    return 2;
  }
  free(md);
  /* the exported scenario */
  hs_experiment_params p;
  hs_experiment_params_default(&p);
  snprintf(path, sizeof path, "%s/resources/scenario.txt", dir);
  FILE *f = fopen(path, "r");
  if (!f) {
    fprintf(stderr, "fmu_bench: %s: cannot read\n", path);
    return 2;
  }
  char line[4096];
  hs_error err = {0};
  while (fgets(line, sizeof line, f)) {
    line[strcspn(line, "\r\n")] = '\0';
    if (strncmp(line, "# inputs ", 9) == 0) snprintf(inputs, sizeof inputs, "%.31s", line + 9);
    if (!line[0] || line[0] == '#') continue;
    if (hs_param_set(&p, line, &err)) {
      fprintf(stderr, "fmu_bench: %s: %s\n", path, err.msg);
      fclose(f);
      return 2;
    }
  }
  fclose(f);
  p.solver.duration = duration;
  const long nsteps = (long)llround(duration / step);

  /* the library */
  double lib_setup[16], lib_run[16];
  for (int r = 0; r < runs; ++r) {
    hs_experiment *e = NULL;
    const double c0 = cpu_now();
    if (hs_experiment_create(&p, &e, &err)) {
      fprintf(stderr, "fmu_bench: %s: %s\n", dir, err.msg);
      return 1;
    }
    const double c1 = cpu_now();
    if (hs_experiment_run(e, &err)) {
      fprintf(stderr, "fmu_bench: %s: run: %s\n", dir, err.msg);
      hs_experiment_free(&e);
      return 1;
    }
    lib_setup[r] = c1 - c0;
    lib_run[r] = cpu_now() - c1;
    hs_experiment_free(&e);
  }

  /* the FMU */
  snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, id);
  void *so = dlopen(path, RTLD_NOW | RTLD_LOCAL);
  if (!so) {
    fprintf(stderr, "fmu_bench: %s\n", dlerror());
    return 2;
  }
  comp_t (*instantiate)(const char *, int, const char *, const char *, const callbacks *, int, int);
  void (*free_instance)(comp_t);
  int (*setup)(comp_t, int, double, double, int, double), (*enter)(comp_t), (*exit_)(comp_t);
  int (*do_step)(comp_t, double, double, int);
  *(void **)&instantiate = dlsym(so, "fmi2Instantiate");
  *(void **)&free_instance = dlsym(so, "fmi2FreeInstance");
  *(void **)&setup = dlsym(so, "fmi2SetupExperiment");
  *(void **)&enter = dlsym(so, "fmi2EnterInitializationMode");
  *(void **)&exit_ = dlsym(so, "fmi2ExitInitializationMode");
  *(void **)&do_step = dlsym(so, "fmi2DoStep");
  char uri[4400], real[4096];
  if (!realpath(dir, real)) return 2;
  snprintf(uri, sizeof uri, "file://%s/resources", real);
  static const callbacks cb = {logger, calloc, free, NULL, NULL};
  double fmu_setup[16], fmu_run[16];
  int rc = 0;
  for (int r = 0; r < runs && !rc; ++r) {
    const double c0 = cpu_now();
    comp_t c = instantiate("bench", 1, guid, uri, &cb, 0, 0);
    if (!c || setup(c, 0, 0.0, 0.0, 0, 0.0) || enter(c) || exit_(c)) {
      fprintf(stderr, "fmu_bench: %s: the FMU does not initialise\n", dir);
      rc = 1;
      break;
    }
    const double c1 = cpu_now();
    for (long k = 0; k < nsteps && !rc; ++k)
      if (do_step(c, (double)k * step, step, 1)) {
        fprintf(stderr, "fmu_bench: %s: fmi2DoStep at %g s failed\n", dir, (double)k * step);
        rc = 1;
      }
    fmu_setup[r] = c1 - c0;
    fmu_run[r] = cpu_now() - c1;
    free_instance(c);
  }
  dlclose(so);
  if (rc) return rc;
  const double ls = median(lib_setup, runs), lr = median(lib_run, runs);
  const double fs = median(fmu_setup, runs), fr = median(fmu_run, runs);
  printf("%-20s %-10s %9.3f %9.3f %10.2f | %9.3f %9.3f %10.2f | %6.2f %6.2f\n", id, inputs,
         ls, lr, 1e6 * lr / (double)nsteps, fs, fr, 1e6 * fr / (double)nsteps, fr / lr,
         (fs + fr) / (ls + lr));
  return 0;
}

int main(int argc, char **argv) {
  double duration = 0.5, step = 1e-4;
  int runs = 3, first = 1, rc = 0;
  for (; first < argc && strncmp(argv[first], "--", 2) == 0; first += 2) {
    if (first + 1 >= argc) break;
    if (!strcmp(argv[first], "--duration")) duration = atof(argv[first + 1]);
    else if (!strcmp(argv[first], "--step")) step = atof(argv[first + 1]);
    else if (!strcmp(argv[first], "--runs")) runs = atoi(argv[first + 1]);
    else break;
  }
  if (first >= argc || !(duration > 0) || !(step > 0) || runs < 1 || runs > 16) {
    fprintf(stderr, "usage: fmu_bench [--duration S] [--step S] [--runs R (1..16)] FMU_DIR...\n");
    return 2;
  }
  printf("fmu_bench: %g s simulated, communication step %g s (%ld steps), CPU time, median of "
         "%d\n", duration, step, (long)llround(duration / step), runs);
  printf("%-20s %-10s %9s %9s %10s | %9s %9s %10s | %6s %6s\n", "modelIdentifier", "inputs",
         "lib set", "lib run", "us/step", "fmu init", "fmu steps", "us/step", "steps", "total");
  printf("%-20s %-10s %9s %9s %10s | %9s %9s %10s | %6s %6s\n", "", "", "s", "s", "", "s", "s",
         "", "ratio", "ratio");
  for (int k = first; k < argc; ++k) rc |= bench_one(argv[k], duration, step, runs);
  return rc;
}
