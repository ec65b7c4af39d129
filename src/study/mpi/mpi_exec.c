/* MPI: rank 0 owns the database and hands out cases one at a time; every other rank runs
 * them (each in a forked worker of its own, so that a crashing case fails alone) and
 * sends the result back. Messages are the fixed-size command and result structs as
 * bytes: every rank runs the same hscara binary. */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mpi_exec.h"

#if defined(HSCARA_HAVE_MPI)
#include <mpi.h>

enum { TAG_CMD = 1, TAG_RESULT = 2, TAG_STOP = 3 };

static int g_active, g_rank, g_size, g_stopped;

static int launched_by_mpirun(void) {
  static const char *const vars[] = {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE",
                                     "MPI_LOCALNRANKS", NULL};
  for (int i = 0; vars[i]; ++i) {
    const char *v = getenv(vars[i]);
    if (v && atoi(v) > 1) return 1;
  }
  return 0;
}

int hs_mpi_begin(int *argc, char ***argv, int *rank, int *size) {
  *rank = 0;
  *size = 1;
  if (!launched_by_mpirun()) return 0;
  int inited = 0;
  MPI_Initialized(&inited);
  if (!inited && MPI_Init(argc, argv) != MPI_SUCCESS) return 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &g_rank);
  MPI_Comm_size(MPI_COMM_WORLD, &g_size);
  *rank = g_rank;
  *size = g_size;
  g_active = g_size > 1;
  return g_active;
}

static void stop_workers(void) {
  if (!g_active || g_rank != 0 || g_stopped) return;
  for (int r = 1; r < g_size; ++r) MPI_Send(NULL, 0, MPI_BYTE, r, TAG_STOP, MPI_COMM_WORLD);
  g_stopped = 1;
}

void hs_mpi_end(void) {
  if (!g_active) return;
  stop_workers();
  MPI_Finalize();
  g_active = 0;
}

int hs_mpi_worker(hs_case_fn fn, void *ctx, double timeout, hs_error *err) {
  hs_exec *pool = NULL;
  int rc = hs_pool_create(1, fn, ctx, timeout, &pool, err);
  static hs_case_cmd cmd;
  static hs_case_result res;
  for (;;) {
    MPI_Status st;
    MPI_Recv(&cmd, (int)sizeof cmd, MPI_BYTE, 0, MPI_ANY_TAG, MPI_COMM_WORLD, &st);
    if (st.MPI_TAG == TAG_STOP) break;
    if (rc == HS_OK) rc = pool->submit(pool, &cmd, err);
    int got = rc == HS_OK ? pool->wait(pool, &res, -1, err) : -1;
    if (got != 1) {
      /* this rank cannot run cases: the case fails with the reason, the sweep goes on */
      memset(&res, 0, sizeof res);
      res.id = cmd.id;
      res.status = HS_CASE_FAILED;
      snprintf(res.message, sizeof res.message, "MPI rank %d: %.400s", g_rank,
               err ? err->msg : "worker failed");
    }
    MPI_Send(&res, (int)sizeof res, MPI_BYTE, 0, TAG_RESULT, MPI_COMM_WORLD);
  }
  hs_exec_free(&pool);
  return rc;
}

typedef struct mpi_exec {
  int n;          /* worker ranks 1..n */
  int *busy;      /* per rank, index 0 unused */
} mpi_exec;

static int m_idle(hs_exec *x) {
  mpi_exec *m = x->impl;
  int k = 0;
  for (int r = 1; r <= m->n; ++r) k += !m->busy[r];
  return k;
}

static int m_busy(hs_exec *x) { return ((mpi_exec *)x->impl)->n - m_idle(x); }

static int m_submit(hs_exec *x, const hs_case_cmd *cmd, hs_error *err) {
  mpi_exec *m = x->impl;
  for (int r = 1; r <= m->n; ++r)
    if (!m->busy[r]) {
      if (MPI_Send(cmd, (int)sizeof *cmd, MPI_BYTE, r, TAG_CMD, MPI_COMM_WORLD) != MPI_SUCCESS)
        return hs_error_set(err, HS_EIO, "MPI: cannot send a case to rank %d", r);
      m->busy[r] = 1;
      return HS_OK;
    }
  return hs_error_set(err, HS_EINVAL, "MPI: no idle rank");
}

static int m_wait(hs_exec *x, hs_case_result *out, int timeout_ms, hs_error *err) {
  mpi_exec *m = x->impl;
  (void)err;
  struct timespec nap = {0, 1000000}; /* 1 ms: rank 0 does not spin on a shared core */
  for (long waited = 0; timeout_ms < 0 || waited <= timeout_ms; ++waited) {
    int flag = 0;
    MPI_Status st;
    MPI_Iprobe(MPI_ANY_SOURCE, TAG_RESULT, MPI_COMM_WORLD, &flag, &st);
    if (flag) {
      MPI_Recv(out, (int)sizeof *out, MPI_BYTE, st.MPI_SOURCE, TAG_RESULT, MPI_COMM_WORLD,
               MPI_STATUS_IGNORE);
      m->busy[st.MPI_SOURCE] = 0;
      return 1;
    }
    nanosleep(&nap, NULL);
  }
  return 0;
}

static void m_destroy(hs_exec *x) {
  mpi_exec *m = x->impl;
  free(m->busy);
  free(m);
  free(x);
}

int hs_mpi_exec_create(hs_exec **out, hs_error *err) {
  *out = NULL;
  if (!g_active || g_rank != 0) return hs_error_set(err, HS_EINVAL, "MPI: not rank 0 of a job");
  hs_exec *x = calloc(1, sizeof *x);
  mpi_exec *m = calloc(1, sizeof *m);
  int *busy = calloc((size_t)g_size, sizeof *busy);
  if (!x || !m || !busy) {
    free(x), free(m), free(busy);
    return hs_error_set(err, HS_ENOMEM, "out of memory");
  }
  m->n = g_size - 1;
  m->busy = busy;
  x->impl = m;
  x->idle = m_idle;
  x->busy = m_busy;
  x->submit = m_submit;
  x->wait = m_wait;
  x->destroy = m_destroy;
  *out = x;
  return HS_OK;
}

#else /* built without MPI */

int hs_mpi_begin(int *argc, char ***argv, int *rank, int *size) {
  (void)argc;
  (void)argv;
  *rank = 0;
  *size = 1;
  return 0;
}
void hs_mpi_end(void) {}
int hs_mpi_worker(hs_case_fn fn, void *ctx, double timeout, hs_error *err) {
  (void)fn;
  (void)ctx;
  (void)timeout;
  return hs_error_set(err, HS_EINVAL, "hscara was built without MPI");
}
int hs_mpi_exec_create(hs_exec **out, hs_error *err) {
  *out = NULL;
  return hs_error_set(err, HS_EINVAL, "hscara was built without MPI");
}

#endif
