#define _POSIX_C_SOURCE 200809L
/* Benchmark of the CSV record writer against the printf path it replaced, on a real
 * record (the rig-p2 preset simulated for a few seconds, 36 columns). In one run, each
 * writer writes the same table to a file in a scratch directory several times; printed
 * are the medians of the wall time, the MB/s and ns per value, and the ratios:
 *   fprintf %.9g   the old writer (9 significant digits: not exact)
 *   fprintf %.17g  what printf needs to be exact (round-trips, but long)
 *   hs_write_csv   shortest round-trip digits (exact), atomic temporary + rename
 * A program, not a test.   usage: csv_bench [runs] [simulated seconds] */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "hscara/hscara.h"
#include "hscara/io.h"

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int cmp(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

/* The old writer, as it was: header, then fprintf per value. */
static int write_printf(const char *path, const hs_table *t, const char *fmt) {
  FILE *f = fopen(path, "w");
  if (!f) return -1;
  for (int j = 0; j < t->ncols; ++j) fprintf(f, "%s%s", j ? "," : "", t->cols[j].name);
  fputc('\n', f);
  for (long i = 0; i < t->nrows; ++i) {
    for (int j = 0; j < t->ncols; ++j) {
      if (j) fputc(',', f);
      fprintf(f, fmt, t->data[i * t->row_stride + j * t->col_stride]);
    }
    fputc('\n', f);
  }
  int bad = ferror(f);
  return fclose(f) != 0 || bad ? -1 : 0;
}

static long file_size(const char *path) {
  struct stat st;
  return stat(path, &st) == 0 ? (long)st.st_size : -1;
}

int main(int argc, char **argv) {
  int runs = argc > 1 ? atoi(argv[1]) : 7;
  double seconds = argc > 2 ? atof(argv[2]) : 3.0;
  if (runs < 1 || runs > 99 || !(seconds > 0.0)) {
    fprintf(stderr, "usage: csv_bench [runs 1..99] [simulated seconds > 0]\n");
    return 2;
  }
  hs_experiment_params p;
  hs_error err = {0};
  hs_experiment *e = NULL;
  if (hs_experiment_preset("rig-p2", &p) != HS_OK) return 1;
  p.solver.duration = seconds;
  if (hs_experiment_create(&p, &e, &err) || hs_experiment_run(e, &err)) {
    fprintf(stderr, "csv_bench: %s\n", err.msg);
    return 1;
  }
  hs_table t;
  hs_record_table(hs_experiment_record(e), &t);
  const double nvalues = (double)t.nrows * t.ncols;

  char dir[] = "/tmp/hscara_csv_bench_XXXXXX";
  if (!mkdtemp(dir)) return 1;
  char path[128];
  snprintf(path, sizeof path, "%s/record.csv", dir);

  const char *names[3] = {"fprintf %.9g", "fprintf %.17g", "hs_write_csv"};
  double med[3];
  long size[3];
  for (int w = 0; w < 3; ++w) {
    double wall[99];
    /* interleaved would share the page cache state; one writer at a time, same file */
    for (int r = 0; r < runs; ++r) {
      double t0 = now();
      int rc = w == 0   ? write_printf(path, &t, "%.9g")
               : w == 1 ? write_printf(path, &t, "%.17g")
                        : hs_write_csv(path, &t, &err);
      wall[r] = now() - t0;
      if (rc) {
        fprintf(stderr, "csv_bench: %s: write failed\n", names[w]);
        return 1;
      }
    }
    qsort(wall, (size_t)runs, sizeof wall[0], cmp);
    med[w] = wall[runs / 2];
    size[w] = file_size(path);
  }
  unlink(path);
  rmdir(dir);

  printf("CSV writer on the rig-p2 record: %ld rows x %d columns (%.3g s simulated), "
         "median of %d runs each\n",
         t.nrows, t.ncols, seconds, runs);
  printf("%-15s %10s %10s %10s %12s %9s\n", "writer", "time (s)", "MB/s", "ns/value",
         "file (bytes)", "speed-up");
  for (int w = 0; w < 3; ++w)
    printf("%-15s %10.4f %10.1f %10.1f %12ld %8.2fx\n", names[w], med[w],
           (double)size[w] / med[w] / 1e6, 1e9 * med[w] / nvalues, size[w], med[0] / med[w]);
  printf("hs_write_csv vs fprintf %%.9g: %.2fx faster; vs fprintf %%.17g: %.2fx faster\n",
         med[0] / med[2], med[1] / med[2]);
  hs_experiment_free(&e);
  return 0;
}
