/* Sweeps: every case of a grid, Monte Carlo or Morris study not yet in the database,
 * handed out one at a time to the executor's free workers (a slow case holds one worker,
 * never the others), each result stored as it arrives. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "hscara/ensemble.h"
#include "hscara/sweep.h"
#include "internal.h"

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void fmt_duration(double s, char *buf, size_t n) {
  if (!isfinite(s)) snprintf(buf, n, "?");
  else if (s < 60) snprintf(buf, n, "%.0f s", s);
  else if (s < 3600) snprintf(buf, n, "%d min %02d s", (int)(s / 60), (int)fmod(s, 60));
  else snprintf(buf, n, "%d h %02d min", (int)(s / 3600), (int)fmod(s / 60, 60));
}

typedef struct progress {
  int on;
  double start, next;
  int shown;
} progress;

static void progress_show(progress *p, const char *name, const hs_sweep_stats *st, int final) {
  if (!p->on) return;
  double t = now_s();
  if (!final && t < p->next) return;
  p->next = t + 0.25;
  long done = st->stored_before + st->ran;
  double rate = t > p->start ? (double)st->ran / (t - p->start) : 0.0;
  char eta[32], upto[64] = "";
  /* what this call will run (--max-cases), not the whole study */
  fmt_duration(rate > 0 ? (double)(st->planned - st->ran) / rate : INFINITY, eta, sizeof eta);
  if (st->stored_before + st->planned < st->total)
    snprintf(upto, sizeof upto, " (stopping at %ld)", st->stored_before + st->planned);
  fprintf(stderr, "\r\033[Ksweep %s: %ld/%ld cases%s, %ld failed, %.3g cases/s, ETA %s", name,
          done, st->total, upto, st->failed + st->input_errors, rate, final ? "0 s" : eta);
  if (final) fputc('\n', stderr);
  p->shown = 1;
}


/* DB.records/ beside the database for --keep-records. */
int hs_records_dir(const char *db_path, char *buf, size_t n, hs_error *err) {
  if (snprintf(buf, n, "%s.records", db_path) >= (int)n)
    return hs_error_set(err, HS_EINVAL, "%s: path too long", db_path);
  if (mkdir(buf, 0777) != 0 && errno != EEXIST)
    return hs_error_set(err, HS_EIO, "%s: cannot create: %s", buf, strerror(errno));
  struct stat st;
  if (stat(buf, &st) != 0 || !S_ISDIR(st.st_mode))
    return hs_error_set(err, HS_EIO, "%s: not a directory", buf);
  return HS_OK;
}

int hs_sweep_run(const hs_study *s, const hs_sweep_options *o, hs_sweep_stats *st,
                 hs_error *err) {
  memset(st, 0, sizeof *st);
  if (s->kind == HS_STUDY_OPTIMIZE)
    return hs_error_set(err, HS_EINVAL, "%s: an optimisation study: use hscara optimize", s->name);
  const double t0 = now_s();
  st->total = s->ncases;
  hs_study_db *db = NULL;
  int rc = hs_db_open(o->db_path, s, o->fresh, &db, err);
  if (rc) return rc;
  unsigned char *done = calloc((size_t)(s->ncases > 0 ? s->ncases : 1), 1);
  if (!done) {
    hs_db_close(&db);
    return hs_error_set(err, HS_ENOMEM, "out of memory");
  }
  long before = hs_db_done(db, done, s->ncases, err);
  if (before < 0) {
    free(done);
    hs_db_close(&db);
    return (int)before;
  }
  st->stored_before = before;
  char rdir[4096];
  hs_study_runner runner = {s, NULL, 1};
  /* the cases' SIMD lanes (ensemble.h): on the local pool only */
  const char *isa = "scalar";
  if (!o->exec && (rc = hs_lanes_choose(o->lanes, &runner.lanes, &isa, err))) {
    free(done);
    hs_db_close(&db);
    return rc;
  }
  /* one case at a time where no case of the study can take a lane (its base scenario
   * is not the one-joint rig under RK4 or Heun), and with --keep-records: a batch writes
   * its cases' records before the parent stores them, and a stopped sweep must leave a
   * record for each stored case only */
  if (runner.lanes > 1 && (o->keep_records || !hs_lanes_params_eligible(&s->base))) {
    runner.lanes = 1;
    isa = "scalar";
  }
  st->lanes = runner.lanes;
  st->isa = isa;
  if (o->keep_records) {
    if ((rc = hs_records_dir(o->db_path, rdir, sizeof rdir, err))) {
      free(done);
      hs_db_close(&db);
      return rc;
    }
    runner.records_dir = rdir;
  }
  hs_exec *x = o->exec;
  if (before < s->ncases && !x) {
    rc = hs_pool_create_batch(o->jobs > 0 ? o->jobs : hs_cpu_count(), hs_study_run_case,
                              hs_study_run_cases, runner.lanes, &runner, s->case_timeout, &x,
                              err);
    if (rc) {
      free(done);
      hs_db_close(&db);
      return rc;
    }
  }
  progress pr = {o->progress, t0, t0, 0};
  static hs_case_cmd batch[HS_LANES_MAX];
  long next = 0, limit = o->max_cases > 0 ? o->max_cases : s->ncases;
  long submitted = 0;
  st->planned = s->ncases - before < limit ? s->ncases - before : limit;
  while (x && rc == HS_OK) {
    while (x->idle(x) > 0 && submitted < limit && !st->stopped) {
      /* a worker's batch: up to x->batch cases (the lanes), else one */
      int nb = x->batch > 1 && x->submit_batch ? x->batch : 1;
      /* the last cases shared among the workers rather than one batch for one worker */
      const long left = limit - submitted, workers = x->idle(x) + x->busy(x) / nb;
      if (nb > 1 && workers > 0 && left < (long)nb * workers)
        nb = (int)(left / workers > 1 ? left / workers : 1);
      int got = 0;
      while (got < nb && submitted < limit) {
        while (next < s->ncases && done[next]) ++next;
        if (next >= s->ncases) break;
        hs_case_cmd *cmd = &batch[got++];
        memset(cmd, 0, sizeof *cmd);
        cmd->id = next;
        cmd->nx = s->nkeys;
        memcpy(cmd->x, s->cases + next * s->nkeys, sizeof(double) * (size_t)s->nkeys);
        done[next++] = 1;
        ++submitted;
      }
      if (got == 0) break;
      if ((rc = nb > 1 ? x->submit_batch(x, batch, got, err) : x->submit(x, &batch[0], err)))
        break;
    }
    if (rc || x->busy(x) == 0) break;
    static hs_case_result res;
    int got = x->wait(x, &res, 250, err);
    if (got < 0) {
      rc = got;
      break;
    }
    if (got > 0) {
      hs_case_cmd cmd;
      memset(&cmd, 0, sizeof cmd);
      cmd.id = res.id;
      cmd.nx = s->nkeys;
      memcpy(cmd.x, s->cases + res.id * s->nkeys, sizeof(double) * (size_t)s->nkeys);
      if ((rc = hs_db_insert(db, &cmd, &res, NAN, -1, err))) break;
      ++st->ran;
      if (res.status == HS_CASE_FAILED) ++st->failed;
      if (res.status == HS_CASE_INPUT) ++st->input_errors;
    }
    progress_show(&pr, s->name, st, 0);
    if (o->on_progress && !st->stopped && o->on_progress(o->progress_ctx, st)) {
      /* the running cases are ended unstored (a rerun runs them): the pool's destroy
       * ends its workers; a caller's executor is the caller's to end */
      st->stopped = 1;
      break;
    }
  }
  if (pr.on && (st->ran || pr.shown)) progress_show(&pr, s->name, st, 1);
  if (x != o->exec) hs_exec_free(&x);
  free(done);
  hs_db_close(&db);
  st->wall = now_s() - t0;
  return rc;
}
