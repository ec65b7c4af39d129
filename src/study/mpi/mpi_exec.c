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
#include <dlfcn.h>
#include <unistd.h>

#include "mpi_glue.h"

#ifndef HS_MPI_MODULE_INSTALLED
#define HS_MPI_MODULE_INSTALLED "hscara_mpi.so"
#endif

enum { TAG_CMD = 1, TAG_RESULT = 2, TAG_STOP = 3 };

static int g_active, g_rank, g_size, g_stopped;
static const hs_mpi_ops *mpi;

static int launched_by_mpirun(void) {
  static const char *const vars[] = {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE",
                                     "MPI_LOCALNRANKS", NULL};
  for (int i = 0; vars[i]; ++i) {
    const char *v = getenv(vars[i]);
    if (v && atoi(v) > 1) return 1;
  }
  return 0;
}

/* The MPI module: next to the executable (the build tree), else where it is installed.
 * RTLD_GLOBAL: the MPI runtime's own plugins resolve its symbols. */
static const hs_mpi_ops *load_module(void) {
  char path[4096];
  void *h = NULL;
  ssize_t n = readlink("/proc/self/exe", path, sizeof path - 32);
  if (n > 0) {
    path[n] = '\0';
    char *slash = strrchr(path, '/');
    if (slash) {
      snprintf(slash + 1, 32, "hscara_mpi.so");
      if (access(path, R_OK) == 0) h = dlopen(path, RTLD_NOW | RTLD_GLOBAL);
    }
  }
  if (!h) h = dlopen(HS_MPI_MODULE_INSTALLED, RTLD_NOW | RTLD_GLOBAL);
  if (!h) {
    const char *e = dlerror();
    fprintf(stderr, "hscara: under mpirun, but the MPI module cannot be loaded (%s): "
            "running alone\n", e ? e : HS_MPI_MODULE_INSTALLED);
    return NULL;
  }
  void *sym = dlsym(h, HS_MPI_GLUE_ENTRY);
  const hs_mpi_ops *(*entry)(void) = NULL;
  if (sym) memcpy(&entry, &sym, sizeof sym);
  return entry ? entry() : NULL;
}

int hs_mpi_begin(int *argc, char ***argv, int *rank, int *size) {
  *rank = 0;
  *size = 1;
  if (!launched_by_mpirun()) return 0;
  if (!mpi && !(mpi = load_module())) return 0;
  if (mpi->init(argc, argv, &g_rank, &g_size) != 0) return 0;
  *rank = g_rank;
  *size = g_size;
  g_active = g_size > 1;
  return g_active;
}

static void stop_workers(void) {
  if (!g_active || g_rank != 0 || g_stopped) return;
  for (int r = 1; r < g_size; ++r) mpi->send(NULL, 0, r, TAG_STOP);
  g_stopped = 1;
}

void hs_mpi_end(void) {
  if (!g_active) return;
  stop_workers();
  mpi->finalize();
  g_active = 0;
}

int hs_mpi_worker(hs_case_fn fn, void *ctx, double timeout, hs_error *err) {
  hs_exec *pool = NULL;
  int rc = hs_pool_create(1, fn, ctx, timeout, &pool, err);
  static hs_case_cmd cmd;
  static hs_case_result res;
  for (;;) {
    int tag = 0;
    mpi->recv(&cmd, (int)sizeof cmd, 0, -1, NULL, &tag);
    if (tag == TAG_STOP) break;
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
    mpi->send(&res, (int)sizeof res, 0, TAG_RESULT);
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
      if (mpi->send(cmd, (int)sizeof *cmd, r, TAG_CMD) != 0)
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
    int flag = 0, src = 0;
    mpi->iprobe(TAG_RESULT, &flag, &src);
    if (flag) {
      mpi->recv(out, (int)sizeof *out, src, TAG_RESULT, NULL, NULL);
      m->busy[src] = 0;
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
