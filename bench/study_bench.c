/* Sweep throughput: rig-p2 cases (paper 001's rig, 1 s simulated at 10 us RK4 steps)
 * through the whole sweep path (worker processes, results database, one transaction per
 * case), at -j 1 and -j 2, the scaling ratio, the time 10,000 cases take at -j 2
 * (extrapolated from the measured rate, or run with --full), and the memory of a worker
 * (peak resident set, VmHWM). Medians of --repeat runs; the ratio is of medians measured
 * in the same invocation.
 *   study_bench [--cases N] [--repeat R] [--full] */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <unistd.h>

#include "bench_common.h"
#include "hscara/sweep.h"

static const char *k_study =
    "name: bench-rig-p2\n"
    "scenario: rig-p2\n"
    "grid:\n"
    "  keys:\n"
    "    control.joint1.kp: {linspace: [3, 12, %ld]}\n"
    "metrics: [t_reach, peak_torque1, min_chamber_pressure, hydraulic_energy]\n";

static double self_cpu(void) {
  struct rusage ru;
  getrusage(RUSAGE_SELF, &ru);
  return (double)ru.ru_utime.tv_sec + 1e-6 * (double)ru.ru_utime.tv_usec +
         (double)ru.ru_stime.tv_sec + 1e-6 * (double)ru.ru_stime.tv_usec;
}

static double g_cpu_per_case = 0.0;    /* s of worker CPU per case, last sweep */
static double g_parent_per_case = 0.0; /* s of the parent's CPU per case (database, hand-out) */

/* Cases per second of one sweep of s into a fresh database. */
static double sweep_rate(const hs_study *s, int jobs, const char *db) {
  char wal[600], shm[600];
  snprintf(wal, sizeof wal, "%s-wal", db);
  snprintf(shm, sizeof shm, "%s-shm", db);
  remove(db), remove(wal), remove(shm);
  hs_sweep_options o;
  memset(&o, 0, sizeof o);
  o.db_path = db;
  o.jobs = jobs;
  hs_sweep_stats st;
  hs_error err = {0};
  const double cpu0 = hs_bench_children_cpu(), self0 = self_cpu();
  if (hs_sweep_run(s, &o, &st, &err) != HS_OK || st.failed || st.input_errors) {
    fprintf(stderr, "study_bench: sweep failed: %s\n", err.msg);
    exit(1);
  }
  remove(db), remove(wal), remove(shm);
  g_cpu_per_case = (hs_bench_children_cpu() - cpu0) / (double)st.ran;
  g_parent_per_case = (self_cpu() - self0) / (double)st.ran;
  return (double)st.ran / st.wall;
}

/* kB from /proc/PID/status's line NAME ("VmHWM"), -1 if not there. */
static long proc_kb(long pid, const char *name) {
  char path[64], line[256];
  snprintf(path, sizeof path, "/proc/%ld/status", pid);
  FILE *f = fopen(path, "r");
  if (!f) return -1;
  long kb = -1;
  size_t n = strlen(name);
  while (fgets(line, sizeof line, f))
    if (strncmp(line, name, n) == 0 && line[n] == ':') kb = strtol(line + n + 1, NULL, 10);
  fclose(f);
  return kb;
}

int main(int argc, char **argv) {
  long n = 40;
  int repeat = 3, full = 0;
  if (hs_bench_args(argc, argv, "study_bench", &n, &repeat, &full)) return 2;
  if (n < 2 || repeat < 1 || repeat > 99) return 2;
  char text[1024], db[512];
  snprintf(text, sizeof text, k_study, n);
  snprintf(db, sizeof db, "/tmp/hscara-study-bench-%ld.db", (long)getpid());
  hs_study s;
  hs_error err = {0};
  if (hs_study_read_string(text, "bench", NULL, &s, &err) != HS_OK) {
    fprintf(stderr, "study_bench: %s\n", err.msg);
    return 1;
  }
  printf("study_bench: %ld rig-p2 cases of %.3g s simulated (RK4, dt %.3g s), %d cores online, "
         "median of %d runs\n", n, s.base.solver.duration, s.base.solver.dt, hs_cpu_count(), repeat);
  double load[3] = {0, 0, 0};
  FILE *lf = fopen("/proc/loadavg", "r");
  if (lf) {
    if (fscanf(lf, "%lf %lf %lf", &load[0], &load[1], &load[2]) != 3) load[0] = -1;
    fclose(lf);
  }
  printf("  load average before: %.2f %.2f %.2f (the rates below need idle cores)\n", load[0],
         load[1], load[2]);
  double r1[99], r2[99], c1[99], c2[99];
  for (int k = 0; k < repeat; ++k) {
    r1[k] = sweep_rate(&s, 1, db);
    c1[k] = g_cpu_per_case;
    r2[k] = sweep_rate(&s, 2, db);
    c2[k] = g_cpu_per_case;
  }
  const double parent = g_parent_per_case;
  qsort(c1, (size_t)repeat, sizeof *c1, hs_bench_cmp);
  qsort(c2, (size_t)repeat, sizeof *c2, hs_bench_cmp);
  qsort(r1, (size_t)repeat, sizeof *r1, hs_bench_cmp);
  qsort(r2, (size_t)repeat, sizeof *r2, hs_bench_cmp);
  const double m1 = r1[repeat / 2], m2 = r2[repeat / 2];
  printf("  -j 1: %8.2f cases/s (min %.2f, max %.2f)\n", m1, r1[0], r1[repeat - 1]);
  printf("  -j 2: %8.2f cases/s (min %.2f, max %.2f)\n", m2, r2[0], r2[repeat - 1]);
  printf("  scaling -j 2 / -j 1: %.2f (goal >= 1.8)\n", m2 / m1);
  printf("  10,000 cases at -j 2: %.0f s extrapolated (goal < 300 s)\n", 1e4 / m2);
  printf("  worker CPU per case: %.4f s at -j 1, %.4f s at -j 2: on idle cores %.1f cases/s at "
         "-j 2, 10,000 cases in %.0f s\n", c1[repeat / 2], c2[repeat / 2], 2.0 / c2[repeat / 2],
         1e4 * c2[repeat / 2] / 2.0);
  printf("  parent CPU per case (hand-out, database): %.5f s (%.1f %% of a case)\n", parent,
         100.0 * parent / c2[repeat / 2]);
  /* memory: a worker's peak resident set after running cases */
  hs_study_runner runner = {&s, NULL, 1};
  hs_exec *pool = NULL;
  if (hs_pool_create(1, hs_study_run_case, &runner, 0.0, &pool, &err) == HS_OK) {
    for (long i = 0; i < 4 && i < s.ncases; ++i) {
      hs_case_cmd cmd;
      memset(&cmd, 0, sizeof cmd);
      cmd.id = i;
      cmd.nx = s.nkeys;
      cmd.x[0] = s.cases[i];
      static hs_case_result res;
      if (pool->submit(pool, &cmd, &err) != HS_OK || pool->wait(pool, &res, -1, &err) != 1) break;
    }
    long pid;
    if (hs_pool_pids(pool, &pid, 1) == 1)
      printf("  memory per worker: peak resident %ld kB, now %ld kB (parent: peak %ld kB)\n",
             proc_kb(pid, "VmHWM"), proc_kb(pid, "VmRSS"), proc_kb((long)getpid(), "VmHWM"));
    hs_exec_free(&pool);
  }
  hs_study_free(&s);
  if (full) {
    snprintf(text, sizeof text, k_study, 10000L);
    if (hs_study_read_string(text, "bench", NULL, &s, &err) != HS_OK) return 1;
    double rate = sweep_rate(&s, 2, db);
    printf("  10,000 cases at -j 2, run: %.0f s (%.2f cases/s)\n", 1e4 / rate, rate);
    hs_study_free(&s);
  }
  return 0;
}
