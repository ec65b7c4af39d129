/* Helpers the sweep benchmarks share (study_bench.c, ensemble_bench.c). */
#ifndef HSCARA_BENCH_COMMON_H
#define HSCARA_BENCH_COMMON_H

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>

/* qsort order of doubles, for medians */
static inline int hs_bench_cmp(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

/* CPU time (s, user + system) of the children waited for so far: the sweep's workers */
static inline double hs_bench_children_cpu(void) {
  struct rusage ru;
  getrusage(RUSAGE_CHILDREN, &ru);
  return (double)ru.ru_utime.tv_sec + 1e-6 * (double)ru.ru_utime.tv_usec +
         (double)ru.ru_stime.tv_sec + 1e-6 * (double)ru.ru_stime.tv_usec;
}


/* The sweep benchmarks' options, [--cases N] [--repeat R] [--full], into *n, *repeat,
 * *full (left at the caller's defaults where absent); 0, or 2 after printing the usage of
 * prog for an unknown option */
static inline int hs_bench_args(int argc, char **argv, const char *prog, long *n, int *repeat,
                                int *full) {
  for (int i = 1; i < argc; ++i) {
    if (strcmp(argv[i], "--cases") == 0 && i + 1 < argc) *n = strtol(argv[++i], NULL, 10);
    else if (strcmp(argv[i], "--repeat") == 0 && i + 1 < argc) *repeat = atoi(argv[++i]);
    else if (strcmp(argv[i], "--full") == 0) *full = 1;
    else {
      fprintf(stderr, "usage: %s [--cases N] [--repeat R] [--full]\n", prog);
      return 2;
    }
  }
  return 0;
}

#endif
