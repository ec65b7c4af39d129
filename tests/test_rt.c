/* hscara rt (src/rt, docs/realtime.md): the real-time runner with controllers on the
 * loopback interface and in shared memory. Each run lasts a fraction of a second of wall
 * time; the assertions are on the protocol and the physics (the step response against
 * the offline twin), not on tight timing, so they hold on a loaded machine and without
 * SCHED_FIFO. */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <netinet/in.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <setjmp.h>
#include <signal.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <cmocka.h>

#include "hscara/hscara.h"
#include "hscara/rt_shm.h"
#include "rt/rt.h"
#include "testutil.h"

static char g_dir[128];

static int setup(void **state) {
  (void)state;
  return hs_test_scratch_make(g_dir, sizeof g_dir, "rt");
}
static int teardown(void **state) {
  (void)state;
  return hs_test_scratch_remove(g_dir);
}

/* ---- the external law: rig-p2's P loop (joint 1 to 18 deg, joint 2 held at 60 deg) ---- */
typedef struct plaw {
  double kp[2], ref[2], umax[2];
} plaw;

static void plaw_init(plaw *l, const hs_experiment_params *p, const hs_model *m) {
  for (int i = 0; i < 2; ++i) {
    l->kp[i] = p->control.joint[i].kp;
    l->umax[i] = m->valve[i].command_max;
  }
  l->ref[0] = 18.0 * HS_DEG; /* the square wave's upper level until 2.5 s */
  l->ref[1] = 60.0 * HS_DEG;
}

static void plaw_eval(const plaw *l, const double theta[2], double u[2]) {
  for (int i = 0; i < 2; ++i) {
    const double v = l->kp[i] * (l->ref[i] - theta[i]);
    u[i] = v > l->umax[i] ? l->umax[i] : v < -l->umax[i] ? -l->umax[i] : v;
  }
}

/* The offline twin: the same law as the loop's user controller, control.delay_s = one
 * period, sampled at the period. */
static int twin_law(void *ctx, const hs_loop_io *io, double u[2]) {
  plaw_eval(ctx, io->sense->theta, u);
  return 0;
}

typedef struct response {
  double t98;          /* s, first time theta1 >= 98 % of the 18 deg step */
  double final_theta1; /* rad */
  long rows;
} response;

static void response_of(const double *rows, long n, response *r) {
  r->t98 = -1.0;
  r->rows = n;
  for (long k = 0; k < n; ++k) {
    const double *row = rows + k * HS_REC_NCOL;
    if (r->t98 < 0.0 && row[HS_REC_THETA1] >= 0.98 * 18.0 * HS_DEG) r->t98 = row[HS_REC_T];
  }
  r->final_theta1 = n ? rows[(n - 1) * HS_REC_NCOL + HS_REC_THETA1] : NAN;
}

static void twin_response(double period, double duration, response *r) {
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("rig-p2", &p), HS_OK);
  p.solver.duration = duration;
  p.control.sample_period = period;
  p.control.delay = period;
  hs_experiment *e = NULL;
  hs_error err = {0};
  assert_int_equal(hs_experiment_create(&p, &e, &err), HS_OK);
  plaw l;
  plaw_init(&l, &p, hs_experiment_model(e));
  assert_int_equal(hs_experiment_set_controller(e, twin_law, &l, HS_LOOP_USER_REPLACE, &err), HS_OK);
  assert_int_equal(hs_experiment_run(e, &err), HS_OK);
  const hs_record *rec = hs_experiment_record(e);
  response_of(rec->data, rec->nrow, r);
  hs_experiment_free(&e);
}

/* The record, kept in memory by the sink. */
typedef struct rows {
  double *data;
  long n, cap;
  long timing_rows, overrun_rows;
} rows;

static int keep_row(void *ctx, const double *row) {
  rows *r = ctx;
  if (r->n == r->cap) {
    r->cap = r->cap ? 2 * r->cap : 4096;
    r->data = realloc(r->data, sizeof(double) * HS_REC_NCOL * (size_t)r->cap);
    assert_non_null(r->data);
  }
  memcpy(r->data + r->n * HS_REC_NCOL, row, sizeof(double) * HS_REC_NCOL);
  ++r->n;
  return 0;
}
static int keep_timing(void *ctx, const double *row) {
  rows *r = ctx;
  ++r->timing_rows;
  r->overrun_rows += row[3] != 0.0;
  return 0;
}

static void quiet_warn(void *ctx, const char *msg) {
  (void)ctx;
  (void)msg;
}

/* Runs rt to its end with the record and the timing rows kept in *out; frees it. */
static void run_keeping(hs_rt **rt, rows *out, hs_rt_stats *st) {
  memset(out, 0, sizeof *out);
  const hs_rt_sink sink = {out, keep_row, keep_timing, NULL};
  hs_error err = {0};
  const int rc = hs_rt_run(*rt, NULL, &sink, quiet_warn, NULL, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  hs_rt_get_stats(*rt, st);
  hs_rt_free(rt);
}

/* ---- a UDP controller in a thread ---- */
typedef struct udp_client {
  int fd, plant_port;
  plaw law;
  double stop_after;    /* s of the plant's time: no answer from then on (the watchdog) */
  int misbehave;        /* 1: one bad datagram at 0.02 s, NaN at 0.03 s, -inf at 0.035 s,
                           1e3 V at 0.04 s */
  long answered;
} udp_client;

static void send_to_plant(const udp_client *c, const void *b, size_t n) {
  struct sockaddr_in to;
  memset(&to, 0, sizeof to);
  to.sin_family = AF_INET;
  to.sin_port = htons((uint16_t)c->plant_port);
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  sendto(c->fd, b, n, 0, (struct sockaddr *)&to, sizeof to);
}

static void *udp_client_main(void *arg) {
  udp_client *c = arg;
  struct sched_param sp = {.sched_priority = 70};
  pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp); /* where permitted */
  unsigned char b[256];
  for (;;) {
    struct pollfd pf = {c->fd, POLLIN, 0};
    if (poll(&pf, 1, 300) <= 0) break; /* the plant has stopped */
    ssize_t n = recv(c->fd, b, sizeof b, 0);
    if (n != 96) continue;
    double y[12];
    memcpy(y, b, sizeof y); /* little-endian host: the wire's order */
    const double t = y[0];
    if (t >= c->stop_after) continue;
    double u[2];
    plaw_eval(&c->law, y + 1, u);
    if (c->misbehave && fabs(t - 0.02) < 1e-9) {
      const double three[3] = {1.0, 2.0, 3.0};
      send_to_plant(c, three, sizeof three);
    }
    if (c->misbehave && fabs(t - 0.03) < 1e-9) u[0] = NAN;
    if (c->misbehave && fabs(t - 0.035) < 1e-9) u[1] = -INFINITY;
    if (c->misbehave && fabs(t - 0.04) < 1e-9) u[0] = 1e3;
    send_to_plant(c, u, sizeof u);
    ++c->answered;
  }
  return NULL;
}

static int udp_socket_on_loopback(int *port) {
  int fd = socket(AF_INET, SOCK_DGRAM, 0);
  assert_true(fd >= 0);
  struct sockaddr_in a;
  memset(&a, 0, sizeof a);
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  assert_int_equal(bind(fd, (struct sockaddr *)&a, sizeof a), 0);
  socklen_t l = sizeof a;
  getsockname(fd, (struct sockaddr *)&a, &l);
  *port = ntohs(a.sin_port);
  return fd;
}

/* Runs rig-p2 in real time against the UDP client; rows into *out, stats into *st. */
static void run_udp(double period, double duration, double watchdog, int offline,
                    udp_client *c, rows *out, hs_rt_stats *st) {
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("rig-p2", &p), HS_OK);
  int cport;
  c->fd = udp_socket_on_loopback(&cport);
  char peer[64];
  snprintf(peer, sizeof peer, "127.0.0.1:%d", cport);
  hs_rt_options o;
  hs_rt_options_default(&o);
  o.period = period;
  o.duration = duration;
  o.watchdog = watchdog;
  o.offline = offline;
  o.udp_listen = "127.0.0.1:0";
  o.udp_peer = peer;
  hs_rt *rt = NULL;
  hs_error err = {0};
  assert_int_equal(hs_rt_create(&p, &o, &rt, &err), HS_OK);
  c->plant_port = hs_rt_udp_port(rt);
  assert_true(c->plant_port > 0);
  plaw_init(&c->law, &p, hs_rt_model(rt));
  pthread_t th;
  assert_int_equal(pthread_create(&th, NULL, udp_client_main, c), 0);
  run_keeping(&rt, out, st);
  pthread_join(th, NULL);
  close(c->fd);
}

/* Within 1 % of the twin when the controller answered in time (every period but a
 * handful: the goal on a machine that keeps time); a controller thread the loaded test
 * machine delayed for whole periods (late answers hold the command longer) within 5 %. */
static void expect_twin(const response *got, const response *twin, long answered_in_time,
                        long periods, const char *what) {
  const double tol = answered_in_time >= periods - 5 ? 0.01 : 0.05;
  print_message("%s: t98 %.5g s (twin %.5g s), final %.7g deg (twin %.7g deg); %ld of %ld "
                "periods with a fresh command: tolerance %g %%\n", what, got->t98, twin->t98,
                got->final_theta1 / HS_DEG, twin->final_theta1 / HS_DEG, answered_in_time,
                periods, 100.0 * tol);
  assert_true(got->t98 > 0.0 && twin->t98 > 0.0);
  assert_true(fabs(got->t98 - twin->t98) <= tol * twin->t98);
  assert_true(fabs(got->final_theta1 - twin->final_theta1) <= 0.01 * fabs(twin->final_theta1));
}

/* An external P loop over UDP at 1 ms: the step response within 1 % of the offline twin
 * (hscara run's loop with the same law and control.delay_s = 1 ms), and the lockstep run
 * (--offline) equal to the twin to the bit: the coupling's semantics are exactly one
 * period of delay. */
static void test_udp_loop_matches_twin(void **state) {
  (void)state;
  response twin, got;
  twin_response(1e-3, 0.3, &twin);
  udp_client c;
  memset(&c, 0, sizeof c);
  c.stop_after = INFINITY;
  rows r;
  hs_rt_stats st;
  run_udp(1e-3, 0.3, 0.0, 0, &c, &r, &st);
  assert_int_equal(st.periods, 300);
  assert_int_equal(r.n, 3001); /* rows every 0.1 ms and the final one */
  assert_int_equal(r.timing_rows, 300);
  assert_true(st.commands > 250);
  assert_int_equal(st.bad_datagrams, 0);
  response_of(r.data, r.n, &got);
  expect_twin(&got, &twin, st.commands, st.periods, "udp, real time");
  free(r.data);

  memset(&c, 0, sizeof c);
  c.stop_after = INFINITY;
  run_udp(1e-3, 0.3, 0.0, 1, &c, &r, &st);
  assert_int_equal(st.commands, 299); /* the answer to the last period has no period left */
  assert_int_equal(st.timeouts, 0);
  response_of(r.data, r.n, &got);
  /* the same row (its time is k dt counted in pieces: equal to rounding) and the same
   * final angle to the bit */
  assert_true(fabs(got.t98 - twin.t98) < 1e-12);
  assert_true(got.final_theta1 == twin.final_theta1);
  free(r.data);
}

/* The protocol's safety: a datagram of the wrong size is counted and ignored, NaN and
 * infinite commands refused and counted (never integrated: every state stays finite), 1e3 V
 * clamped to the valve's saturation; when the client stops, the watchdog puts the valves
 * to null within its time and the run goes on to its end. */
static void test_udp_safety(void **state) {
  (void)state;
  udp_client c;
  memset(&c, 0, sizeof c);
  c.stop_after = 0.1;
  c.misbehave = 1;
  rows r;
  hs_rt_stats st;
  run_udp(1e-3, 0.2, 0.005, 0, &c, &r, &st);
  assert_int_equal(st.periods, 200);
  assert_int_equal(st.bad_datagrams, 1);
  assert_int_equal(st.bad_commands, 2); /* the NaN and the -inf */
  assert_int_equal(st.clamped_commands, 1);
  assert_int_equal(st.watchdog_trips, 1);
  /* the last answer is to y(0.099 s), taken at 0.1 s at the latest; tripped when older
   * than 5 periods: at 0.106 s (later only if answers were late) */
  assert_true(st.first_trip_t >= 0.1 && st.first_trip_t <= 0.12);
  int saw_max = 0;
  for (long k = 0; k < r.n; ++k) {
    const double *row = r.data + k * HS_REC_NCOL;
    for (int j = 0; j < HS_REC_NCOL; ++j) assert_true(isfinite(row[j]));
    if (row[HS_REC_U1] == c.law.umax[0]) saw_max = 1;
    if (row[HS_REC_T] >= st.first_trip_t - 1e-12) {
      assert_true(row[HS_REC_U1] == 0.0);
      assert_true(row[HS_REC_U2] == 0.0);
    }
  }
  assert_true(saw_max);
  assert_true(r.data[(r.n - 1) * HS_REC_NCOL + HS_REC_T] > 0.199);
  free(r.data);
}

/* ---- a controller process on the same machine: a child of the test that knows the
 * plant only through the shared memory's name and the client header ---- */
typedef struct shm_client {
  const char *name;
  plaw law;
  long answered;
} shm_client;

static void *shm_client_main(void *arg) {
  shm_client *c = arg;
  struct sched_param sp = {.sched_priority = 70};
  pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp); /* where permitted */
  int fd = shm_open(c->name, O_RDWR, 0);
  if (fd < 0) return NULL;
  hscara_shm_block *b = mmap(NULL, sizeof *b, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  close(fd);
  if (b == MAP_FAILED) return NULL;
  if (!hscara_shm_valid(b)) {
    munmap(b, sizeof *b);
    return NULL;
  }
  uint64_t last = 0;
  struct timespec a, n;
  clock_gettime(CLOCK_MONOTONIC, &a);
  while (hscara_shm_state(b) == HSCARA_SHM_RUNNING) {
    double y[HSCARA_SHM_NMEAS];
    uint64_t k;
    const uint64_t s = hscara_shm_read_meas(b, y, &k);
    if (s && s != last) {
      last = s;
      double u[2];
      plaw_eval(&c->law, y + 1, u);
      hscara_shm_write_cmd(b, u);
      ++c->answered;
      clock_gettime(CLOCK_MONOTONIC, &a);
    }
    clock_gettime(CLOCK_MONOTONIC, &n);
    if ((double)(n.tv_sec - a.tv_sec) > 2.0) break;
    struct timespec ts = {0, 20000L};
    nanosleep(&ts, NULL);
  }
  munmap(b, sizeof *b);
  return NULL;
}

/* The same P loop through the shared-memory block (include/hscara/rt_shm.h) with a
 * controller in another process: the response within 1 % of the twin, and the block's
 * name gone afterwards (the client sees the plant stopped and ends). */
static void test_shm_loop(void **state) {
  (void)state;
  response twin, got;
  twin_response(1e-3, 0.3, &twin);
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("rig-p2", &p), HS_OK);
  char name[64];
  snprintf(name, sizeof name, "/hscara_test_%d", (int)getpid());
  hs_rt_options o;
  hs_rt_options_default(&o);
  o.duration = 0.3;
  o.shm = name;
  hs_rt *rt = NULL;
  hs_error err = {0};
  assert_int_equal(hs_rt_create(&p, &o, &rt, &err), HS_OK);
  /* a second runner on the same name is refused, naming it */
  hs_rt *rt2 = NULL;
  assert_int_equal(hs_rt_create(&p, &o, &rt2, &err), HS_EIO);
  assert_non_null(strstr(err.msg, name));
  shm_client c = {name, {{0, 0}, {0, 0}, {0, 0}}, 0};
  plaw_init(&c.law, &p, hs_rt_model(rt));
  fflush(NULL);
  const pid_t pid = fork(); /* no thread in this process yet: the child may do anything */
  assert_true(pid >= 0);
  if (pid == 0) {
    shm_client_main(&c);
    _exit(c.answered > 250 ? 0 : 3);
  }
  rows r;
  hs_rt_stats st;
  run_keeping(&rt, &r, &st);
  int status = -1;
  assert_int_equal(waitpid(pid, &status, 0), pid);
  print_message("shm: %ld commands taken; client process exit %d\n", st.commands,
                WIFEXITED(status) ? WEXITSTATUS(status) : -1);
  assert_true(WIFEXITED(status) && WEXITSTATUS(status) == 0); /* it answered > 250 periods */
  assert_true(st.commands > 250);
  response_of(r.data, r.n, &got);
  expect_twin(&got, &twin, st.commands, st.periods, "shm, real time");
  free(r.data);
  int fd = shm_open(name, O_RDONLY, 0);
  assert_true(fd < 0 && errno == ENOENT);
}

/* ---- the command line ---- */

/* SIGINT ends an endless run at the next period: exit 0, a complete record (renamed into
 * place, its last row at the time reached) and a summary that says so. */
static void test_cli_sigint(void **state) {
  (void)state;
  char out[256], sum[300], rec[300], tim[300];
  snprintf(out, sizeof out, "%s/sigint", g_dir);
  snprintf(sum, sizeof sum, "%s/summary.json", g_dir);
  snprintf(rec, sizeof rec, "%s/rig-p2.csv", out);
  snprintf(tim, sizeof tim, "%s/rig-p2-timing.csv", out);
  int pfd[2];
  assert_int_equal(pipe(pfd), 0);
  pid_t pid = fork();
  assert_true(pid >= 0);
  if (pid == 0) {
    dup2(pfd[1], 2);
    close(pfd[0]);
    close(pfd[1]);
    int null = open("/dev/null", O_WRONLY);
    dup2(null, 1);
    execl(hs_test_bin(), "hscara", "rt", "rig-p2", "--controller", "internal", "--udp",
          "127.0.0.1:0", "--peer", "127.0.0.1:9", "-o", out, "--summary", "json",
          "--summary-file", sum, (char *)NULL);
    _exit(127);
  }
  close(pfd[1]);
  /* the signal once the run has started (its handler is in place by then: "running"),
   * however long a loaded machine takes to get there */
  char buf[8192];
  size_t got = 0;
  int running = 0;
  while (!running && got < sizeof buf - 1) {
    struct pollfd pf = {pfd[0], POLLIN, 0};
    if (poll(&pf, 1, 9000) <= 0) break;
    ssize_t n = read(pfd[0], buf + got, sizeof buf - 1 - got);
    if (n <= 0) break;
    got += (size_t)n;
    buf[got] = '\0';
    running = strstr(buf, "hscara: rt: running until SIGINT") != NULL;
  }
  assert_true(running);
  struct timespec ts = {0, 300000000L};
  nanosleep(&ts, NULL);
  kill(pid, SIGINT);
  while (read(pfd[0], buf, sizeof buf) > 0) {
  }
  close(pfd[0]);
  int status = 0;
  assert_int_equal(waitpid(pid, &status, 0), pid);
  assert_true(WIFEXITED(status));
  assert_int_equal(WEXITSTATUS(status), 0);
  char *s = hs_test_slurp(sum);
  assert_non_null(s);
  assert_non_null(strstr(s, "\"stopped_by_signal\": 1"));
  const char *keys[] = {"\"periods\"", "\"overruns\"", "\"jitter_p50_s\"", "\"jitter_p99_s\"",
                        "\"jitter_p999_s\"", "\"jitter_max_s\"", "\"watchdog_trips\"",
                        "\"bad_datagrams\""};
  for (size_t i = 0; i < sizeof keys / sizeof keys[0]; ++i) assert_non_null(strstr(s, keys[i]));
  long periods = atol(strstr(s, "\"periods\": ") + 11);
  free(s);
  assert_true(periods > 0);
  /* the record: every row of 37 values, the last at periods * 1 ms */
  char *csv = hs_test_slurp(rec);
  assert_non_null(csv);
  long nrows = 0;
  double last_t = -1.0;
  for (char *line = strtok(csv, "\n"); line; line = strtok(NULL, "\n")) {
    if (line[0] == '#' || line[0] == 't') continue;
    int commas = 0;
    for (char *q = line; *q; ++q) commas += *q == ',';
    assert_int_equal(commas, HS_REC_NCOL - 1);
    last_t = strtod(line, NULL);
    ++nrows;
  }
  free(csv);
  assert_int_equal(nrows, periods * 10 + 1);
  assert_true(fabs(last_t - (double)periods * 1e-3) < 1e-9);
  struct stat stt;
  assert_int_equal(stat(tim, &stt), 0);
  assert_int_equal(hs_test_count_entries(out), 2); /* no temporaries left */
}

/* Refusals: the exit codes and messages of the command. */
static void test_cli_errors(void **state) {
  (void)state;
  /* an external controller needs a transport */
  assert_int_equal(hs_test_sh(g_dir, "'%s' rt rig-p2 --duration 0.01", hs_test_bin()), 2);
  hs_test_expect_stderr(g_dir, "exactly one of --udp, --modbus or --shm");
  /* a plant that cannot be stepped (a step too long for a mode, found before the clock
   * starts): exit 1, no record */
  assert_int_equal(hs_test_sh(g_dir, "'%s' rt rig-p2 --controller internal --set "
                              "plant.arm.joints=2 " /* joint 2's oil column: 0.63 ms */
                              "--set solver.dt_s=1e-3 --set solver.output_interval_s=1e-3 "
                              "--duration 0.05 -o div", hs_test_bin()), 1);
  hs_test_expect_stderr(g_dir, "no record written");
  char d[300];
  snprintf(d, sizeof d, "%s/div", g_dir);
  assert_true(access(d, F_OK) != 0 && errno == ENOENT); /* the directory it made: gone */
  /* a period that is not a whole number of RK4 steps */
  assert_int_equal(hs_test_sh(g_dir, "'%s' rt rig-p2 --controller internal --period 1.5e-5 "
                              "--duration 0.01", hs_test_bin()), 2);
  hs_test_expect_stderr(g_dir, "--period");
}

/* --period 1e-4 works: (a) in real time with the scenario's own controller inside, 2000
 * periods of 0.1 ms give the complete record, and it is hscara run's record of the same
 * scenario (the same loop: equal to rounding, 1e-9 of each column's scale); (b) an
 * external P loop over UDP in lockstep at 0.1 ms is the twin with control.delay_s =
 * 0.1 ms to the bit. Nothing here asserts on timing: a loaded machine overruns 0.1 ms
 * periods, and the run goes on through them. */
static void test_period_1e4(void **state) {
  (void)state;
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("rig-p2", &p), HS_OK);
  p.solver.duration = 0.2;
  hs_experiment *e = NULL;
  hs_error err = {0};
  assert_int_equal(hs_experiment_create(&p, &e, &err), HS_OK);
  assert_int_equal(hs_experiment_run(e, &err), HS_OK);
  const hs_record *ref = hs_experiment_record(e);
  hs_rt_options o;
  hs_rt_options_default(&o);
  o.period = 1e-4;
  o.duration = 0.2;
  o.internal = 1;
  hs_rt *rt = NULL;
  assert_int_equal(hs_rt_create(&p, &o, &rt, &err), HS_OK);
  rows r;
  hs_rt_stats st;
  run_keeping(&rt, &r, &st);
  print_message("0.1 ms internal: %ld periods, %ld overruns (not asserted)\n", st.periods,
                st.overruns);
  assert_int_equal(st.periods, 2000);
  assert_int_equal(r.timing_rows, 2000);
  assert_int_equal(r.n, ref->nrow); /* every 0.1 ms and the final row: 2001 */
  assert_int_equal(r.n, 2001);
  for (int j = 0; j < HS_REC_NCOL; ++j) {
    double scale = 0.0;
    for (long k = 0; k < r.n; ++k) scale = fmax(scale, fabs(ref->data[k * HS_REC_NCOL + j]));
    for (long k = 0; k < r.n; ++k) {
      const double a = r.data[k * HS_REC_NCOL + j], b = ref->data[k * HS_REC_NCOL + j];
      if (!(fabs(a - b) <= 1e-9 * scale + 1e-300))
        print_error("column %d row %ld: rt %.17g, run %.17g\n", j, k, a, b);
      assert_true(fabs(a - b) <= 1e-9 * scale + 1e-300);
    }
  }
  free(r.data);
  hs_experiment_free(&e);

  response twin, got;
  twin_response(1e-4, 0.3, &twin);
  udp_client c;
  memset(&c, 0, sizeof c);
  c.stop_after = INFINITY;
  run_udp(1e-4, 0.3, 0.0, 1, &c, &r, &st);
  assert_int_equal(st.periods, 3000);
  assert_int_equal(st.commands, 2999);
  assert_int_equal(st.timeouts, 0);
  response_of(r.data, r.n, &got);
  assert_true(twin.t98 > 0.0);
  assert_true(fabs(got.t98 - twin.t98) < 1e-12);
  assert_true(got.final_theta1 == twin.final_theta1);
  free(r.data);
}

/* ---- a controller for the command line: answers each measurement datagram to the
 * address it came from (the plant's port, which hscara chose) ---- */
typedef struct reply_client {
  int fd, port;
  int full;             /* 1: +10 V on valve 1 (drives joint 1 into its stop); 0: null */
  double stop_after;    /* s of the plant's time: no answer to measurements from then on */
  long answered;
} reply_client;

static void *reply_client_main(void *arg) {
  reply_client *c = arg;
  unsigned char b[256];
  int timeout = 8000; /* the tool's start, on a loaded machine */
  for (;;) {
    struct pollfd pf = {c->fd, POLLIN, 0};
    if (poll(&pf, 1, timeout) <= 0) break;
    timeout = 500;
    struct sockaddr_in from;
    socklen_t fl = sizeof from;
    ssize_t n = recvfrom(c->fd, b, sizeof b, 0, (struct sockaddr *)&from, &fl);
    if (n != 96) continue;
    double y[12];
    memcpy(y, b, sizeof y);
    if (y[0] >= c->stop_after) continue;
    const double u[2] = {c->full ? 10.0 : 0.0, 0.0};
    sendto(c->fd, u, sizeof u, 0, (struct sockaddr *)&from, fl);
    ++c->answered;
  }
  return NULL;
}

static void reply_client_start(reply_client *c, pthread_t *th) {
  c->fd = udp_socket_on_loopback(&c->port);
  assert_int_equal(pthread_create(th, NULL, reply_client_main, c), 0);
}

static void reply_client_end(reply_client *c, pthread_t th) {
  pthread_join(th, NULL);
  close(c->fd);
}

/* The value after "key": " in a JSON text (NAN if absent or null). */
static double json_number(const char *s, const char *key) {
  char k[128];
  snprintf(k, sizeof k, "\"%s\": ", key);
  const char *at = strstr(s, k);
  if (!at || strncmp(at + strlen(k), "null", 4) == 0) return NAN;
  return strtod(at + strlen(k), NULL);
}

/* The watchdog's trip is logged with its time on stderr, and that time is the summary's
 * first_watchdog_trip_t_s and the first period of the timing record whose watchdog
 * column is 1 (its command then older than the watchdog); the run goes on to its end. */
static void test_cli_watchdog_logged(void **state) {
  (void)state;
  reply_client c;
  memset(&c, 0, sizeof c);
  c.stop_after = 0.05;
  pthread_t th;
  reply_client_start(&c, &th);
  assert_int_equal(hs_test_sh(g_dir, "'%s' rt rig-p2 --udp 127.0.0.1:0 --peer 127.0.0.1:%d "
                              "--duration 0.3 --watchdog 0.01 -o wd --summary json "
                              "--summary-file wd.json -q", hs_test_bin(), c.port), 0);
  reply_client_end(&c, th);
  assert_true(c.answered > 0);
  char path[300];
  snprintf(path, sizeof path, "%s/err.txt", g_dir);
  char *err = hs_test_slurp(path);
  assert_non_null(err);
  const char *line = strstr(err, "hscara: rt: t = ");
  assert_non_null(line);
  double t_log = NAN, age = NAN;
  assert_int_equal(sscanf(line, "hscara: rt: t = %lf s: watchdog: no command for %lf s: "
                                "valves to null", &t_log, &age), 2);
  free(err);
  snprintf(path, sizeof path, "%s/wd.json", g_dir);
  char *js = hs_test_slurp(path);
  assert_non_null(js);
  assert_true(json_number(js, "watchdog_trips") == 1.0);
  assert_true(json_number(js, "periods") == 300.0);
  const double t_sum = json_number(js, "first_watchdog_trip_t_s");
  free(js);
  print_message("watchdog tripped at t = %.6f s (age %.6g s), summary %.6f s\n", t_log, age, t_sum);
  /* the last command answers y(t < 0.05 s): the trip comes more than 0.01 s later */
  assert_true(t_log >= 0.06 - 1e-9 && t_log < 0.3);
  assert_true(age > 0.01);
  assert_true(fabs(t_log - t_sum) < 1e-6);
  snprintf(path, sizeof path, "%s/wd/rig-p2-timing.csv", g_dir);
  char *csv = hs_test_slurp(path);
  assert_non_null(csv);
  double first_wd = -1.0;
  long n = 0;
  for (char *l = strtok(csv, "\n"); l; l = strtok(NULL, "\n")) {
    double v[HS_RT_TIMING_NCOL];
    if (sscanf(l, "%lf,%lf,%lf,%lf,%lf,%lf,%lf", v, v + 1, v + 2, v + 3, v + 4, v + 5, v + 6) != 7)
      continue;
    ++n;
    if (first_wd < 0.0 && v[5] == 1.0) {
      first_wd = v[0];
      assert_true(v[4] > 0.01); /* the command's age */
    }
  }
  free(csv);
  assert_int_equal(n, 300);
  assert_true(fabs(first_wd - t_log) < 1e-6);
}

/* A plant that fails mid-run (a controller drives joint 1 into a stop far too stiff for
 * the 10 us step) stops the run with exit 1 and run's message: the time (after the start)
 * and the mode; no record, and the output directory it made is gone. */
static void test_cli_diverging_plant(void **state) {
  (void)state;
  reply_client c;
  memset(&c, 0, sizeof c);
  c.full = 1;
  c.stop_after = INFINITY;
  pthread_t th;
  reply_client_start(&c, &th);
  assert_int_equal(hs_test_sh(g_dir, "'%s' rt rig-p2 --udp 127.0.0.1:0 --peer 127.0.0.1:%d "
                              "--duration 3 --set plant.actuator1.angle_max_rad=0.35 --set "
                              "plant.actuator1.stop_stiffness_N_m_rad=1e12 -o stopdiv -q",
                              hs_test_bin(), c.port), 1);
  reply_client_end(&c, th);
  char path[300];
  snprintf(path, sizeof path, "%s/err.txt", g_dir);
  char *err = hs_test_slurp(path);
  assert_non_null(err);
  const char *at = strstr(err, "hscara: rt: rig-p2: simulation unstable at t = ");
  if (!at) print_error("stderr: %s\n", err);
  assert_non_null(at);
  const double t = strtod(at + strlen("hscara: rt: rig-p2: simulation unstable at t = "), NULL);
  assert_true(t > 0.0 && t < 3.0);
  assert_non_null(strstr(err, "joint 1 end stop"));
  assert_non_null(strstr(err, "(no record written)"));
  assert_int_equal((int)(strchr(err, '\n') - err + 1), (int)strlen(err)); /* one line */
  free(err);
  snprintf(path, sizeof path, "%s/stopdiv", g_dir);
  assert_true(access(path, F_OK) != 0 && errno == ENOENT);
}

/* The scenario's controller run inside is held to what `hscara run` holds it to: a loop
 * unstable at its sample period (line-full's twist LQG with joint 1's PD put back at paper
 * 000's gains, at 2 ms: a multiplier outside the unit circle at ~66 Hz) is refused naming
 * the key before the clock starts, no output. */
static void test_cli_internal_unstable_at_period(void **state) {
  (void)state;
  assert_int_equal(hs_test_sh(g_dir, "'%s' rt line-full --controller internal --duration 0.05 "
                              "--set control.sample_period_s=2e-3 --set control.joint1.kp=18 "
                              "--set control.joint1.td_s=0.042 -o unstable1k -q",
                              hs_test_bin()), 2);
  char path[300];
  snprintf(path, sizeof path, "%s/err.txt", g_dir);
  char *err = hs_test_slurp(path);
  assert_non_null(err);
  if (!strstr(err, "control.sample_period_s = 0.002 s")) print_error("stderr: %s\n", err);
  assert_non_null(strstr(err, "control.sample_period_s = 0.002 s"));
  assert_non_null(strstr(err, "unstable at rest"));
  free(err);
  snprintf(path, sizeof path, "%s/unstable1k", g_dir);
  assert_true(access(path, F_OK) != 0 && errno == ENOENT);
}

/* --check: a step that fits (arm-step at 0.1 s periods, a few ms of RK4 steps: room for the time
 * slices of a loaded machine without SCHED_FIFO) starts and says so; one that cannot fit
 * (rig-p2 at 10 ns steps: 100,000 steps a 1 ms period, about 7 ms of work on this
 * machine; at 100 ns the faster sample of the PID loop came to 0.7 ms and fitted) is
 * refused with exit 2 before anything is written. */
static void test_cli_check(void **state) {
  (void)state;
  assert_int_equal(hs_test_sh(g_dir, "'%s' rt arm-step --controller internal --period 0.1 "
                              "--duration 0.2 --check > check.txt", hs_test_bin()), 0);
  char path[300];
  snprintf(path, sizeof path, "%s/check.txt", g_dir);
  char *out = hs_test_slurp(path);
  assert_non_null(out);
  assert_non_null(strstr(out, ": fits"));
  assert_non_null(strstr(out, "p99 of 100 dry-run periods"));
  assert_non_null(strstr(out, "2 periods of 0.1 s"));
  free(out);
  assert_int_equal(hs_test_sh(g_dir, "'%s' rt rig-p2 --controller internal --set "
                              "solver.dt_s=1e-8 --duration 0.01 --check -o chk2", hs_test_bin()), 2);
  hs_test_expect_stderr(g_dir, "cannot keep a period of 0.001 s");
  snprintf(path, sizeof path, "%s/chk2", g_dir);
  assert_true(access(path, F_OK) != 0 && errno == ENOENT);
}

/* --layout: the UDP datagrams in the order and units of docs/realtime.md (t, theta1,
 * theta2, omega1, omega2, pa1, pb1, pa2, pb2, twist, x_ee, y_ee; 8 bytes each), the
 * command u1, u2, and the Modbus map: measurement i in input registers 2i, 2i+1, the
 * commands in holding registers 0-1 and 2-3, float32 high word first. */
static void test_cli_layout(void **state) {
  (void)state;
  assert_int_equal(hs_test_sh(g_dir, "'%s' rt --layout > layout.txt", hs_test_bin()), 0);
  char lp[300];
  snprintf(lp, sizeof lp, "%s/layout.txt", g_dir);
  char *lay = hs_test_slurp(lp);
  assert_non_null(lay);
  static const char *const meas[12] = {"t", "theta1", "theta2", "omega1", "omega2", "pa1",
                                       "pb1", "pa2", "pb2", "twist", "x_ee", "y_ee"};
  static const char *const unit[12] = {"s", "rad", "rad", "rad/s", "rad/s", "Pa",
                                       "Pa", "Pa", "Pa", "rad", "m", "m"};
  char *modbus = strstr(lay, "Modbus TCP");
  assert_non_null(modbus);
  char *holding = strstr(modbus, "holding registers");
  assert_non_null(holding);
  assert_non_null(strstr(modbus, "big-endian word order"));
  assert_non_null(strstr(lay, "little-endian"));
  int udp_meas = 0, udp_cmd = 0, in_regs = 0, hold = 0;
  int in_cmd = 0;
  for (char *l = strtok(lay, "\n"); l; l = strtok(NULL, "\n")) {
    int a, b;
    char name[32], u[32];
    if (l < modbus) {
      if (strstr(l, "controller -> plant")) in_cmd = 1;
      if (sscanf(l, " %d %d %31s %31s", &a, &b, name, u) != 4) continue;
      if (!in_cmd) {
        assert_int_equal(a, udp_meas);
        assert_int_equal(b, 8 * udp_meas);
        assert_string_equal(name, meas[udp_meas]);
        assert_string_equal(u, unit[udp_meas]);
        ++udp_meas;
      } else {
        assert_int_equal(a, udp_cmd);
        assert_int_equal(b, 8 * udp_cmd);
        assert_string_equal(name, udp_cmd ? "u2" : "u1");
        assert_string_equal(u, "V");
        ++udp_cmd;
      }
    } else if (sscanf(l, " %d-%d %31s", &a, &b, name) == 3) {
      if (l < holding && in_regs < 12) {
        assert_int_equal(a, 2 * in_regs);
        assert_int_equal(b, 2 * in_regs + 1);
        assert_string_equal(name, meas[in_regs]);
        ++in_regs;
      } else if (l > holding) {
        assert_int_equal(a, 2 * hold);
        assert_int_equal(b, 2 * hold + 1);
        assert_string_equal(name, hold ? "u2" : "u1");
        ++hold;
      }
    }
  }
  assert_int_equal(udp_meas, 12);
  assert_int_equal(udp_cmd, 2);
  assert_int_equal(in_regs, 12);
  assert_int_equal(hold, 2);
  free(lay);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_udp_loop_matches_twin),
      cmocka_unit_test(test_udp_safety),
      cmocka_unit_test(test_shm_loop),
      cmocka_unit_test(test_cli_sigint),
      cmocka_unit_test(test_cli_errors),
      cmocka_unit_test(test_period_1e4),
      cmocka_unit_test(test_cli_watchdog_logged),
      cmocka_unit_test(test_cli_diverging_plant),
      cmocka_unit_test(test_cli_internal_unstable_at_period),
      cmocka_unit_test(test_cli_check),
      cmocka_unit_test(test_cli_layout),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
