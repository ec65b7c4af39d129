/* A pool of forked worker processes. Each worker reads case commands from its pipe, runs
 * them and writes the result back; the parent hands out cases and collects results with
 * poll(2). A worker that dies (a crashing case) or overruns the time limit is reaped,
 * its case reported failed, and a fresh worker forked in its place. */
#define _GNU_SOURCE
#include <errno.h>
#include <math.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#if defined(__linux__)
#include <sys/prctl.h>
#endif

#include "hscara/io.h"
#include "hscara/sweep.h"

typedef struct worker {
  pid_t pid;
  int cmd_fd;          /* parent writes commands */
  int res_fd;          /* parent reads results */
  int busy;            /* cases it holds, not yet returned (0 or 1 without batches) */
  hs_case_cmd cmd;     /* the case it runs (one at a time) */
  hs_case_cmd *cmds;   /* batches: the cases it runs, in the order it returns them */
  int nbatch;          /* batches: how many it was given */
  double started;      /* s, monotonic */
} worker;

typedef struct pool {
  int n;
  worker *w;
  hs_case_fn fn;
  hs_case_batch_fn bfn; /* with batch > 1 */
  int batch;
  hs_case_result *pend; /* a lost batch's further failures, returned by the next waits */
  int npend;
  void *ctx;
  double timeout;
  struct sigaction old_pipe;
} pool;

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

int hs_cpu_count(void) {
  long n = sysconf(_SC_NPROCESSORS_ONLN);
  return n > 0 ? (int)n : 1;
}

const char *hs_case_status_name(int status) {
  switch (status) {
  case HS_CASE_OK: return "ok";
  case HS_CASE_FAILED: return "failed";
  case HS_CASE_INPUT: return "input";
  }
  return "?";
}

static int read_full(int fd, void *buf, size_t n) {
  char *p = buf;
  while (n) {
    ssize_t got = read(fd, p, n);
    if (got < 0 && errno == EINTR) continue;
    if (got <= 0) return -1;
    p += got;
    n -= (size_t)got;
  }
  return 0;
}

static int write_full(int fd, const void *buf, size_t n) {
  const char *p = buf;
  while (n) {
    ssize_t put = write(fd, p, n);
    if (put < 0 && errno == EINTR) continue;
    if (put <= 0) return -1;
    p += put;
    n -= (size_t)put;
  }
  return 0;
}

static void worker_batches(pool *pl, int cmd_fd, int res_fd) {
  hs_case_cmd *cmd = calloc((size_t)pl->batch, sizeof *cmd);
  hs_case_result *res = calloc((size_t)pl->batch, sizeof *res);
  int n;
  while (cmd && res && read_full(cmd_fd, &n, sizeof n) == 0 && n >= 1 && n <= pl->batch &&
         read_full(cmd_fd, cmd, sizeof *cmd * (size_t)n) == 0) {
    memset(res, 0, sizeof *res * (size_t)n);
    for (int i = 0; i < n; ++i) res[i].id = cmd[i].id;
    pl->bfn(pl->ctx, cmd, n, res);
    if (write_full(res_fd, res, sizeof *res * (size_t)n) != 0) break;
  }
  _exit(0);
}

static void worker_main(pool *pl, int cmd_fd, int res_fd) {
  if (pl->batch > 1) worker_batches(pl, cmd_fd, res_fd);
  hs_case_cmd cmd;
  static hs_case_result res;
  while (read_full(cmd_fd, &cmd, sizeof cmd) == 0) {
    memset(&res, 0, sizeof res);
    res.id = cmd.id;
    pl->fn(pl->ctx, &cmd, &res);
    if (write_full(res_fd, &res, sizeof res) != 0) break;
  }
  _exit(0); /* no atexit handlers, no stdio flush of the parent's buffers */
}

static int spawn(pool *pl, int k, hs_error *err) {
  int c[2], r[2];
  if (pipe(c) != 0) return hs_error_set(err, HS_EIO, "worker: pipe: %s", strerror(errno));
  if (pipe(r) != 0) {
    close(c[0]);
    close(c[1]);
    return hs_error_set(err, HS_EIO, "worker: pipe: %s", strerror(errno));
  }
  fflush(NULL);
  pid_t pid = fork();
  if (pid < 0) {
    close(c[0]), close(c[1]), close(r[0]), close(r[1]);
    return hs_error_set(err, HS_EIO, "worker: fork: %s", strerror(errno));
  }
  if (pid == 0) {
#if defined(__linux__)
    prctl(PR_SET_PDEATHSIG, SIGKILL); /* the parent killed: workers go too */
#endif
    signal(SIGPIPE, SIG_DFL);
    /* the parent decides when a case ends: Ctrl-C at the terminal reaches the whole
     * process group, and a worker that died of it would store its case as failed. The
     * parent ends a running case with SIGTERM, which removes the temporary of a record
     * being written (a handler the parent had for it is not the worker's) */
    signal(SIGINT, SIG_IGN);
    signal(SIGTERM, SIG_DFL);
    signal(SIGHUP, SIG_DFL);
    hs_io_install_signal_cleanup();
    /* the other workers' pipe ends: a worker must see EOF when the parent goes */
    for (int j = 0; j < pl->n; ++j)
      if (j != k && pl->w[j].pid > 0) {
        close(pl->w[j].cmd_fd);
        close(pl->w[j].res_fd);
      }
    close(c[1]);
    close(r[0]);
    worker_main(pl, c[0], r[1]);
  }
  close(c[0]);
  close(r[1]);
  worker *w = &pl->w[k];
  w->pid = pid;
  w->cmd_fd = c[1];
  w->res_fd = r[0];
  w->busy = 0;
  return HS_OK;
}

static void reap(worker *w, int kill_it, char *why, size_t n) {
  if (kill_it) kill(w->pid, SIGKILL);
  close(w->cmd_fd);
  close(w->res_fd);
  int st = 0;
  while (waitpid(w->pid, &st, 0) < 0 && errno == EINTR) {
  }
  if (why) {
    if (WIFSIGNALED(st))
      snprintf(why, n, "worker process killed by signal %d (%s)", WTERMSIG(st),
               strsignal(WTERMSIG(st)));
    else
      snprintf(why, n, "worker process exited with status %d", WEXITSTATUS(st));
  }
  w->pid = -1;
  w->busy = 0;
}

static int p_idle(hs_exec *x) {
  pool *pl = x->impl;
  int n = 0;
  for (int k = 0; k < pl->n; ++k) n += !pl->w[k].busy;
  return n;
}

/* cases running (and lost ones not yet returned) */
static int p_busy(hs_exec *x) {
  pool *pl = x->impl;
  int n = pl->npend;
  for (int k = 0; k < pl->n; ++k) n += pl->w[k].busy;
  return n;
}

static int p_submit_batch(hs_exec *x, const hs_case_cmd *cmd, int n, hs_error *err) {
  pool *pl = x->impl;
  if (n < 1 || n > pl->batch)
    return hs_error_set(err, HS_EINVAL, "worker pool: a batch of %d cases (1 to %d)", n,
                        pl->batch);
  for (int k = 0; k < pl->n; ++k) {
    worker *w = &pl->w[k];
    if (w->busy) continue;
    for (int tries = 0; tries < 2; ++tries) {
      if (write_full(w->cmd_fd, &n, sizeof n) == 0 &&
          write_full(w->cmd_fd, cmd, sizeof *cmd * (size_t)n) == 0)
        break;
      if (tries) return hs_error_set(err, HS_EIO, "worker: cannot send cases: %s", strerror(errno));
      reap(w, 1, NULL, 0); /* the idle worker died: a new one takes the cases */
      int rc = spawn(pl, k, err);
      if (rc) return rc;
    }
    memcpy(w->cmds, cmd, sizeof *cmd * (size_t)n);
    w->nbatch = n;
    w->busy = n;
    w->started = now_s();
    return HS_OK;
  }
  return hs_error_set(err, HS_EINVAL, "worker pool: no idle worker");
}

static int p_submit(hs_exec *x, const hs_case_cmd *cmd, hs_error *err) {
  pool *pl = x->impl;
  if (pl->batch > 1) return p_submit_batch(x, cmd, 1, err);
  for (int k = 0; k < pl->n; ++k) {
    worker *w = &pl->w[k];
    if (w->busy) continue;
    if (write_full(w->cmd_fd, cmd, sizeof *cmd) != 0) {
      /* the idle worker died (out of memory, a signal): a new one takes the case */
      reap(w, 1, NULL, 0);
      int rc = spawn(pl, k, err);
      if (rc) return rc;
      if (write_full(w->cmd_fd, cmd, sizeof *cmd) != 0)
        return hs_error_set(err, HS_EIO, "worker: cannot send a case: %s", strerror(errno));
    }
    w->busy = 1;
    w->cmd = *cmd;
    w->started = now_s();
    return HS_OK;
  }
  return hs_error_set(err, HS_EINVAL, "worker pool: no idle worker");
}

/* The case of worker k failed without a result: report it, replace the worker. */
static int lost(pool *pl, int k, int killed, const char *why_in, hs_case_result *out,
                hs_error *err) {
  worker *w = &pl->w[k];
  /* a batch's cases not yet returned: the first into out, the others pending */
  const int left = pl->batch > 1 ? w->busy : 1;
  const double wall = now_s() - w->started;
  char why[200];
  long ids[64];
  for (int j = 0; j < left && j < 64; ++j)
    ids[j] = pl->batch > 1 ? w->cmds[w->nbatch - w->busy + j].id : w->cmd.id;
  reap(w, killed, why, sizeof why);
  for (int j = 0; j < left && j < 64; ++j) {
    hs_case_result *r = j == 0 ? out : &pl->pend[pl->npend++];
    memset(r, 0, sizeof *r);
    r->id = ids[j];
    r->status = HS_CASE_FAILED;
    r->wall_time = wall;
    for (int i = 0; i < HS_STUDY_MAX_METRICS; ++i) r->metrics[i] = NAN;
    snprintf(r->message, sizeof r->message, "%s%s", why_in ? why_in : why,
             left > 1 ? " (with the other cases of its batch of lanes)" : "");
  }
  int rc = spawn(pl, k, err);
  return rc ? rc : 1;
}

static int p_wait(hs_exec *x, hs_case_result *out, int timeout_ms, hs_error *err) {
  pool *pl = x->impl;
  if (pl->npend > 0) { /* a lost batch's further cases */
    *out = pl->pend[--pl->npend];
    return 1;
  }
  const double t_end = timeout_ms >= 0 ? now_s() + 1e-3 * timeout_ms : INFINITY;
  struct pollfd fds[256];
  int map[256];
  for (;;) {
    int nf = 0;
    double next_deadline = INFINITY;
    for (int k = 0; k < pl->n && nf < 256; ++k) {
      worker *w = &pl->w[k];
      if (!w->busy) continue;
      if (pl->timeout > 0.0) {
        double dl = w->started + pl->timeout * (pl->batch > 1 ? w->nbatch : 1);
        if (now_s() >= dl) {
          char why[120];
          snprintf(why, sizeof why, "timed out: still running after case_timeout_s = %g s",
                   pl->timeout);
          return lost(pl, k, 1, why, out, err);
        }
        if (dl < next_deadline) next_deadline = dl;
      }
      fds[nf].fd = w->res_fd;
      fds[nf].events = POLLIN;
      fds[nf].revents = 0;
      map[nf++] = k;
    }
    if (nf == 0) return 0;
    double until = fmin(t_end, next_deadline);
    int ms = isfinite(until) ? (int)ceil(1e3 * fmax(0.0, until - now_s())) : -1;
    int got = poll(fds, (nfds_t)nf, ms);
    if (got < 0) {
      if (errno == EINTR) continue;
      return hs_error_set(err, HS_EIO, "worker pool: poll: %s", strerror(errno));
    }
    for (int i = 0; i < nf; ++i) {
      if (!fds[i].revents) continue;
      worker *w = &pl->w[map[i]];
      if (read_full(w->res_fd, out, sizeof *out) != 0) return lost(pl, map[i], 0, NULL, out, err);
      w->busy = pl->batch > 1 ? w->busy - 1 : 0;
      return 1;
    }
    if (got == 0 && now_s() >= t_end) return 0;
  }
}

/* Ends a worker that is running a case: SIGTERM first, so that its signal cleanup
 * (hs_io_install_signal_cleanup, spawn) removes the temporary of a record it is writing;
 * SIGKILL after 2 s if it is still there. */
static void end_busy(worker *w) {
  kill(w->pid, SIGTERM);
  for (int i = 0; i < 200; ++i) {
    int st;
    pid_t got = waitpid(w->pid, &st, WNOHANG);
    if (got == w->pid || (got < 0 && errno != EINTR)) {
      close(w->cmd_fd);
      close(w->res_fd);
      w->pid = -1;
      w->busy = 0;
      return;
    }
    struct timespec nap = {0, 10000000};
    nanosleep(&nap, NULL);
  }
  reap(w, 1, NULL, 0);
}

static void p_destroy(hs_exec *x) {
  pool *pl = x->impl;
  for (int k = 0; k < pl->n; ++k)
    if (pl->w[k].pid > 0 && pl->w[k].busy) end_busy(&pl->w[k]);
  for (int k = 0; k < pl->n; ++k)
    if (pl->w[k].pid > 0) reap(&pl->w[k], 0, NULL, 0);
  sigaction(SIGPIPE, &pl->old_pipe, NULL);
  for (int k = 0; k < pl->n; ++k) free(pl->w[k].cmds);
  free(pl->w);
  free(pl->pend);
  free(pl);
  free(x);
}

int hs_pool_create(int n, hs_case_fn fn, void *ctx, double timeout, hs_exec **out,
                   hs_error *err) {
  return hs_pool_create_batch(n, fn, NULL, 1, ctx, timeout, out, err);
}

int hs_pool_create_batch(int n, hs_case_fn fn, hs_case_batch_fn bfn, int batch, void *ctx,
                         double timeout, hs_exec **out, hs_error *err) {
  *out = NULL;
  if (n < 1 || n > 256) return hs_error_set(err, HS_EINVAL, "jobs = %d: expected 1 to 256", n);
  if (!bfn || batch < 1) batch = 1;
  if (batch > 64) return hs_error_set(err, HS_EINVAL, "batch = %d: expected 1 to 64", batch);
  hs_exec *x = calloc(1, sizeof *x);
  pool *pl = calloc(1, sizeof *pl);
  worker *w = calloc((size_t)n, sizeof *w);
  hs_case_result *pend = batch > 1 ? calloc((size_t)(batch * n), sizeof *pend) : NULL;
  int ok = x && pl && w && (batch == 1 || pend);
  for (int k = 0; ok && batch > 1 && k < n; ++k) ok = (w[k].cmds = calloc((size_t)batch, sizeof *w[k].cmds)) != NULL;
  if (!ok) {
    for (int k = 0; w && k < n; ++k) free(w[k].cmds);
    free(x), free(pl), free(w), free(pend);
    return hs_error_set(err, HS_ENOMEM, "worker pool: out of memory");
  }
  for (int k = 0; k < n; ++k) w[k].pid = -1;
  pl->batch = batch;
  pl->bfn = bfn;
  pl->pend = pend;
  pl->n = n;
  pl->w = w;
  pl->fn = fn;
  pl->ctx = ctx;
  pl->timeout = timeout;
  /* a write to a dead worker's pipe must be an error, not the end of the parent */
  struct sigaction ign;
  memset(&ign, 0, sizeof ign);
  ign.sa_handler = SIG_IGN;
  sigaction(SIGPIPE, &ign, &pl->old_pipe);
  x->impl = pl;
  x->idle = p_idle;
  x->busy = p_busy;
  x->submit = p_submit;
  x->wait = p_wait;
  x->destroy = p_destroy;
  if (batch > 1) {
    x->batch = batch;
    x->submit_batch = p_submit_batch;
  }
  for (int k = 0; k < n; ++k) {
    int rc = spawn(pl, k, err);
    if (rc) {
      p_destroy(x);
      return rc;
    }
  }
  *out = x;
  return HS_OK;
}

int hs_pool_pids(hs_exec *x, long *pids, int n) {
  pool *pl = x->impl;
  int m = 0;
  for (int k = 0; k < pl->n && m < n; ++k)
    if (pl->w[k].pid > 0) pids[m++] = (long)pl->w[k].pid;
  return m;
}

void hs_exec_free(hs_exec **x) {
  if (!x || !*x) return;
  (*x)->destroy(*x);
  *x = NULL;
}
