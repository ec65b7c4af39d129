/* Sweep throughput with and without the ensemble's SIMD lanes (ensemble.h), in one run:
 * rig-p2 cases (paper 001's rig, 1 s simulated at 10 us) varying the valve's rated flow,
 * the supply pressure and the shaft's viscous friction, through the whole sweep path
 * (worker processes, the results database) at -j 2: with the default method (auto, which
 * takes AB3 on this plant: one case at a time, the lanes step Heun and RK4 only), and
 * with Heun once one case at a time (--lanes 1) and once in lanes (auto: the CPU's
 * widest). Prints for each the
 * wall time, the workers' CPU per case and the time 10,000 cases take at -j 2 (from the
 * measured wall rate, and from the CPU per case on two idle cores), medians of --repeat
 * runs; and the largest relative difference between the two databases' stored metrics
 * (0: the lanes are their scalar runs to the bit). --full runs the 10,000 cases both ways.
 *   ensemble_bench [--cases N] [--repeat R] [--full] */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <unistd.h>

#include "hscara/ensemble.h"
#include "bench_common.h"
#include "hscara/sweep.h"

static const char *k_study =
    "name: bench-rig-lanes\n"
    "scenario: rig-p2\n"
    "%s"
    "monte_carlo:\n"
    "  count: %ld\n"
    "  seed: 22\n"
    "  sampling: lhs\n"
    "  keys:\n"
    "    valves.rated_flow_m3_s: {dist: uniform, min: 2.5e-4, max: 4.0e-4}\n"
    "    plant.supply_pressure_Pa: {dist: uniform, min: 12e6, max: 17e6}\n"
    "    plant.actuator1.viscous_N_m_s_rad: {dist: uniform, min: 0, max: 40}\n"
    "metrics: [t_settle, t_reach, peak_torque1, peak_joint_speed1, min_chamber_pressure,\n"
    "          hydraulic_energy, rms_path_error]\n";

static void remove_db(const char *db) {
  char wal[600], shm[600];
  snprintf(wal, sizeof wal, "%s-wal", db);
  snprintf(shm, sizeof shm, "%s-shm", db);
  remove(db), remove(wal), remove(shm);
}

/* One sweep of s into a fresh db at -j 2: its wall time (s); *cpu the workers' CPU per
 * case (s); the database is kept for the comparison. */
static double sweep_once(const hs_study *s, int lanes, const char *db, double *cpu,
                         hs_sweep_stats *st) {
  remove_db(db);
  hs_sweep_options o;
  memset(&o, 0, sizeof o);
  o.db_path = db;
  o.jobs = 2;
  o.lanes = lanes;
  hs_error err = {0};
  const double cpu0 = hs_bench_children_cpu();
  if (hs_sweep_run(s, &o, st, &err) != HS_OK) {
    fprintf(stderr, "ensemble_bench: sweep failed: %s\n", err.msg);
    exit(1);
  }
  *cpu = (hs_bench_children_cpu() - cpu0) / (double)st->ran;
  return st->wall;
}

/* The largest relative difference of any stored metric between the two databases, and
 * the count of cases whose status or message differ. */
static double compare(const hs_study *s, const char *a, const char *b, long *differ) {
  hs_study_db *da = NULL, *db = NULL;
  hs_error err = {0};
  double worst = 0.0;
  *differ = 0;
  if (hs_db_open(a, s, 0, &da, &err) || hs_db_open(b, s, 0, &db, &err)) {
    fprintf(stderr, "ensemble_bench: %s\n", err.msg);
    exit(1);
  }
  static hs_case_result ra, rb;
  double xa[HS_STUDY_MAX_KEYS], xb[HS_STUDY_MAX_KEYS];
  for (long id = 0; id < s->ncases; ++id) {
    if (hs_db_lookup(da, id, &ra, xa, &err) != 1 || hs_db_lookup(db, id, &rb, xb, &err) != 1) {
      ++*differ;
      continue;
    }
    if (ra.status != rb.status || strcmp(ra.message, rb.message) != 0) ++*differ;
    for (int k = 0; k < HS_STUDY_MAX_METRICS; ++k) {
      const double x = ra.metrics[k], y = rb.metrics[k];
      if (x == y || (isnan(x) && isnan(y))) continue;
      const double r = fabs(x - y) / fmax(fabs(x), fabs(y));
      worst = isnan(r) ? INFINITY : fmax(worst, r);
    }
  }
  hs_db_close(&da);
  hs_db_close(&db);
  return worst;
}

/* The default method's sweep, one case at a time: its line of figures. */
static void run_default(const hs_study *s, int repeat, const char *db) {
  double w[99], c[99];
  hs_sweep_stats st;
  for (int k = 0; k < repeat; ++k) w[k] = sweep_once(s, 1, db, &c[k], &st);
  remove_db(db);
  qsort(w, (size_t)repeat, sizeof *w, hs_bench_cmp);
  qsort(c, (size_t)repeat, sizeof *c, hs_bench_cmp);
  const int m = repeat / 2;
  const double n = (double)s->ncases;
  printf("  default method (auto: AB3), one at a time: %8.2f s wall, %.5f s worker CPU per "
         "case; 10,000 cases at -j 2: %.0f s at this rate, %.0f s on two idle cores\n", w[m],
         c[m], 1e4 * w[m] / n, 1e4 * c[m] / 2.0);
}

static void run_pair(const hs_study *s, int repeat, const char *dba, const char *dbb) {
  /* one at a time and in lanes alternately, so that the machine's drift falls on both */
  double w1[99], w8[99], c1[99], c8[99];
  hs_sweep_stats st1, st8;
  for (int k = 0; k < repeat; ++k) {
    w1[k] = sweep_once(s, 1, dba, &c1[k], &st1);
    w8[k] = sweep_once(s, 0, dbb, &c8[k], &st8);
  }
  long differ = 0;
  const double worst = compare(s, dba, dbb, &differ);
  remove_db(dba);
  remove_db(dbb);
  qsort(w1, (size_t)repeat, sizeof *w1, hs_bench_cmp);
  qsort(w8, (size_t)repeat, sizeof *w8, hs_bench_cmp);
  qsort(c1, (size_t)repeat, sizeof *c1, hs_bench_cmp);
  qsort(c8, (size_t)repeat, sizeof *c8, hs_bench_cmp);
  const int m = repeat / 2;
  const double n = (double)s->ncases;
  printf("  heun, one at a time (lanes 1):  %8.2f s wall, %.5f s worker CPU per case; 10,000 cases at "
         "-j 2: %.0f s at this rate, %.0f s on two idle cores\n", w1[m], c1[m], 1e4 * w1[m] / n,
         1e4 * c1[m] / 2.0);
  printf("  heun, in lanes (%d, %s):%*s %8.2f s wall, %.5f s worker CPU per case; 10,000 cases at "
         "-j 2: %.0f s at this rate, %.0f s on two idle cores\n", st8.lanes, st8.isa,
         (int)(7 - strlen(st8.isa)), "", w8[m], c8[m], 1e4 * w8[m] / n, 1e4 * c8[m] / 2.0);
  printf("  speed-up in worker CPU: %.2f x, in wall time: %.2f x (goal: 10,000 cases <= 60 s)\n",
         c1[m] / c8[m], w1[m] / w8[m]);
  printf("  the two databases: %ld cases differ in status or message, largest relative "
         "difference of a metric %.3g (goal <= 1e-12)\n", differ, worst);
}

int main(int argc, char **argv) {
  long n = 200;
  int repeat = 3, full = 0;
  if (hs_bench_args(argc, argv, "ensemble_bench", &n, &repeat, &full)) return 2;
  if (n < 2 || n > 100000 || repeat < 1 || repeat > 99) return 2;
  char text[2048], dba[512], dbb[512];
  snprintf(dba, sizeof dba, "/tmp/hscara-ensemble-bench-%ld-1.db", (long)getpid());
  snprintf(dbb, sizeof dbb, "/tmp/hscara-ensemble-bench-%ld-l.db", (long)getpid());
  double load[3] = {0, 0, 0};
  FILE *lf = fopen("/proc/loadavg", "r");
  if (lf) {
    if (fscanf(lf, "%lf %lf %lf", &load[0], &load[1], &load[2]) != 3) load[0] = -1;
    fclose(lf);
  }
  for (int pass = 0; pass < 1 + full; ++pass) {
    const long cases = pass ? 10000L : n;
    hs_study s, sh;
    hs_error err = {0};
    snprintf(text, sizeof text, k_study, "", cases);
    if (hs_study_read_string(text, "bench", NULL, &s, &err) != HS_OK) {
      fprintf(stderr, "ensemble_bench: %s\n", err.msg);
      return 1;
    }
    snprintf(text, sizeof text, k_study, "set:\n  solver.method: heun\n", cases);
    if (hs_study_read_string(text, "bench", NULL, &sh, &err) != HS_OK) {
      fprintf(stderr, "ensemble_bench: %s\n", err.msg);
      return 1;
    }
    printf("ensemble_bench: %ld rig-p2 cases of %.3g s simulated (dt %.3g s), -j 2, %d cores "
           "online, load average %.2f %.2f %.2f, median of %d runs\n", cases,
           s.base.solver.duration, s.base.solver.dt, hs_cpu_count(), load[0], load[1], load[2],
           pass ? 1 : repeat);
    run_default(&s, pass ? 1 : repeat, dba);
    run_pair(&sh, pass ? 1 : repeat, dba, dbb);
    hs_study_free(&s);
    hs_study_free(&sh);
  }
  return 0;
}
