/* Helpers the sweep benchmarks share (study_bench.c, ensemble_bench.c). */
#ifndef HSCARA_BENCH_COMMON_H
#define HSCARA_BENCH_COMMON_H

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

#endif
