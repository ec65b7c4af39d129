#define _GNU_SOURCE
/* hscara rt's timing beside the machine's floor. For each period (1 ms and 0.1 ms) it
 * runs cyclictest (Debian's rt-tests: SCHED_FIFO 80, memory locked, the same interval,
 * the same number of wake-ups) and then hscara's real-time runner for the same time:
 * rig-p2 under an external P loop closed over UDP on the loopback by a controller thread
 * (SCHED_FIFO 70 where permitted). Prints the wake-up latency percentiles of both, the
 * runner's overruns against cyclictest's wake-ups later than a period, and the goals of
 * docs/realtime.md. A program that prints figures, not a test.
 *
 *   usage: rt_bench [--seconds S] (default 60) [--period S] (only this period)
 */
#include <errno.h>
#include <math.h>
#include <netinet/in.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include "hscara/hscara.h"
#include "rt/rt.h"

extern char **environ;

typedef struct floor_stats {
  int ok;
  long n, late;            /* wake-ups, of them later than a period */
  double p50, p99, p999, max; /* s */
} floor_stats;

/* cyclictest -m -p 80 -i US -l N -q -h 10000: its histogram (1 us bins) into f. */
static void run_cyclictest(double period, long loops, floor_stats *f) {
  memset(f, 0, sizeof *f);
  char interval[32], nloops[32];
  snprintf(interval, sizeof interval, "%ld", lround(period * 1e6));
  snprintf(nloops, sizeof nloops, "%ld", loops);
  char *argv[] = {"cyclictest", "-m", "-p", "80", "-i", interval, "-l", nloops, "-q", "-h",
                  "10000", NULL};
  int pfd[2];
  if (pipe(pfd) != 0) return;
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_adddup2(&fa, pfd[1], 1);
  posix_spawn_file_actions_addclose(&fa, pfd[0]);
  pid_t pid;
  int e = posix_spawnp(&pid, "cyclictest", &fa, NULL, argv, environ);
  posix_spawn_file_actions_destroy(&fa);
  close(pfd[1]);
  if (e) {
    fprintf(stderr, "rt_bench: cyclictest: %s (install rt-tests)\n", strerror(e));
    close(pfd[0]);
    return;
  }
  static long hist[10001];
  memset(hist, 0, sizeof hist);
  long overflow = 0, maxus = 0;
  FILE *in = fdopen(pfd[0], "r");
  char line[512];
  while (fgets(line, sizeof line, in)) {
    long b, c;
    if (line[0] != '#' && sscanf(line, "%ld %ld", &b, &c) == 2 && b >= 0 && b <= 10000) {
      hist[b] += c;
    } else if (strncmp(line, "# Max Latencies:", 16) == 0) {
      maxus = atol(line + 16);
    } else if (strncmp(line, "# Histogram Overflows:", 22) == 0) {
      overflow = atol(line + 22);
    }
  }
  fclose(in);
  int st;
  waitpid(pid, &st, 0);
  long n = overflow;
  for (int i = 0; i <= 10000; ++i) n += hist[i];
  if (n == 0) return;
  const long per_us = lround(period * 1e6);
  f->late = overflow;
  for (long i = per_us; i <= 10000; ++i) f->late += hist[i];
  const double q[3] = {0.5, 0.99, 0.999};
  double *out[3] = {&f->p50, &f->p99, &f->p999};
  for (int k = 0; k < 3; ++k) {
    const double want = ceil(q[k] * (double)n);
    double seen = 0.0;
    *out[k] = 1e-6 * (double)maxus;
    for (int i = 0; i <= 10000; ++i) {
      seen += (double)hist[i];
      if (seen >= want) {
        *out[k] = 1e-6 * (double)i;
        break;
      }
    }
  }
  f->max = 1e-6 * (double)maxus;
  f->n = n;
  f->ok = 1;
}

/* ---- the external controller: rig-p2's P law over UDP ---- */
typedef struct client {
  int fd, plant_port;
  double kp[2], ref[2], umax[2];
} client;

static void *client_main(void *arg) {
  client *c = arg;
  struct sched_param sp = {.sched_priority = 70};
  pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
  struct sockaddr_in to;
  memset(&to, 0, sizeof to);
  to.sin_family = AF_INET;
  to.sin_port = htons((uint16_t)c->plant_port);
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  unsigned char b[256];
  for (;;) {
    struct pollfd pf = {c->fd, POLLIN, 0};
    if (poll(&pf, 1, 500) <= 0) break;
    if (recv(c->fd, b, sizeof b, 0) != 96) continue;
    double y[12], u[2];
    memcpy(y, b, sizeof y);
    for (int i = 0; i < 2; ++i) {
      double v = c->kp[i] * (c->ref[i] - y[1 + i]);
      u[i] = v > c->umax[i] ? c->umax[i] : v < -c->umax[i] ? -c->umax[i] : v;
    }
    sendto(c->fd, u, sizeof u, 0, (struct sockaddr *)&to, sizeof to);
  }
  return NULL;
}

static void warn_print(void *ctx, const char *msg) {
  (void)ctx;
  printf("  (runner: %s)\n", msg);
}

static int run_hscara(double period, double seconds, hs_rt_stats *st) {
  hs_experiment_params p;
  hs_experiment_preset("rig-p2", &p);
  p.solver.output_interval = period > 1e-3 ? period : 1e-3; /* the record as a user keeps it */
  client c;
  memset(&c, 0, sizeof c);
  c.fd = socket(AF_INET, SOCK_DGRAM, 0);
  struct sockaddr_in a;
  memset(&a, 0, sizeof a);
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  bind(c.fd, (struct sockaddr *)&a, sizeof a);
  socklen_t l = sizeof a;
  getsockname(c.fd, (struct sockaddr *)&a, &l);
  char peer[64];
  snprintf(peer, sizeof peer, "127.0.0.1:%d", ntohs(a.sin_port));
  hs_rt_options o;
  hs_rt_options_default(&o);
  o.period = period;
  o.duration = seconds;
  o.udp_listen = "127.0.0.1:0";
  o.udp_peer = peer;
  hs_rt *rt = NULL;
  hs_error err = {0};
  if (hs_rt_create(&p, &o, &rt, &err)) {
    fprintf(stderr, "rt_bench: %s\n", err.msg);
    return 1;
  }
  c.plant_port = hs_rt_udp_port(rt);
  for (int i = 0; i < 2; ++i) {
    c.kp[i] = p.control.joint[i].kp;
    c.umax[i] = hs_rt_model(rt)->valve[i].command_max;
  }
  c.ref[0] = 18.0 * HS_DEG;
  c.ref[1] = 60.0 * HS_DEG;
  pthread_t th;
  pthread_create(&th, NULL, client_main, &c);
  const hs_rt_sink sink = {NULL, NULL, NULL, NULL};
  int rc = hs_rt_run(rt, NULL, &sink, warn_print, NULL, &err);
  hs_rt_get_stats(rt, st);
  pthread_join(th, NULL);
  close(c.fd);
  hs_rt_free(&rt);
  if (rc) fprintf(stderr, "rt_bench: %s\n", err.msg);
  return rc != 0;
}

static void row(const char *what, double a, double b) {
  printf("  %-24s %12.1f %12.1f\n", what, 1e6 * a, 1e6 * b);
}

int main(int argc, char **argv) {
  double seconds = 60.0, only = 0.0;
  for (int i = 1; i < argc; ++i) {
    if (strcmp(argv[i], "--seconds") == 0 && i + 1 < argc) seconds = atof(argv[++i]);
    else if (strcmp(argv[i], "--period") == 0 && i + 1 < argc) only = atof(argv[++i]);
    else {
      fprintf(stderr, "usage: rt_bench [--seconds S] [--period S]\n");
      return 2;
    }
  }
  const double periods[2] = {1e-3, 1e-4};
  int fails = 0;
  for (int k = 0; k < 2; ++k) {
    const double P = periods[k];
    if (only > 0.0 && fabs(only - P) > 1e-12) continue;
    const long n = lround(seconds / P);
    floor_stats f;
    run_cyclictest(P, n, &f);
    hs_rt_stats st;
    if (run_hscara(P, seconds, &st)) return 1;
    printf("\nperiod %g s, %g s (%ld wake-ups each); hscara: rig-p2, external P loop over UDP "
           "on the loopback, %s, memory %s\n", P, seconds, n,
           st.sched_fifo ? "SCHED_FIFO 80" : "normal priority", st.locked ? "locked" : "not locked");
    printf("  %-24s %12s %12s\n", "wake-up latency (us)", "hscara rt", "cyclictest");
    row("p50", st.latency.p50, f.ok ? f.p50 : NAN);
    row("p99", st.latency.p99, f.ok ? f.p99 : NAN);
    row("p99.9", st.latency.p999, f.ok ? f.p999 : NAN);
    row("max", st.latency.max, f.ok ? f.max : NAN);
    printf("  %-24s %12ld %12ld\n", "overruns / late wake-ups", st.overruns, f.ok ? f.late : -1L);
    printf("  %-24s %12.1f\n", "work done p50 (us)", 1e6 * st.exec.p50);
    printf("  %-24s %12.1f\n", "work done p99 (us)", 1e6 * st.exec.p99);
    printf("  %-24s %12.1f\n", "plant step p50 (us)", 1e6 * st.step.p50);
    printf("  %-24s %12.1f\n", "plant step p99 (us)", 1e6 * st.step.p99);
    printf("  %-24s %12ld of %ld\n", "commands taken", st.commands, st.periods);
    if (f.ok) {
      int good = 1;
      const double lim[3] = {1.5 * f.p50 + 20e-6, 1.5 * f.p99 + 20e-6, 1.5 * f.p999 + 20e-6};
      const double got[3] = {st.latency.p50, st.latency.p99, st.latency.p999};
      for (int i = 0; i < 3; ++i) good &= got[i] <= lim[i];
      if (P >= 1e-3) {
        printf("  goal: jitter p50/p99/p99.9 within 1.5 x floor + 20 us: %s; overruns <= late "
               "wake-ups: %s\n", good ? "met" : "NOT met", st.overruns <= f.late ? "met" : "NOT met");
        fails += !good || st.overruns > f.late;
      } else {
        const double frac = st.periods ? (double)st.overruns / (double)st.periods : 1.0;
        printf("  goal: <= 1 %% overruns: %.3g %%: %s (the floor: %.3g %% of its wake-ups later "
               "than a period)\n", 100.0 * frac, frac <= 0.01 ? "met" : "NOT met",
               100.0 * (double)f.late / (double)f.n);
        fails += frac > 0.01;
      }
    }
  }
  return fails ? 3 : 0;
}
