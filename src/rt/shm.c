/* hscara rt --shm NAME: the POSIX shared-memory block of include/hscara/rt_shm.h, written
 * by the plant (measurements, each period, under their seqlock) and by a controller
 * process (commands, under theirs). The plant creates the object exclusively (a name
 * that exists is refused: another run, or one that was killed, owns it) and removes it at
 * the end. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <fcntl.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "hscara/rt_shm.h"
#include "rt/rt.h"

typedef struct shm {
  char name[256];
  hscara_shm_block *b;
  uint64_t last_cmd_seq;
} shm;

static int shm_publish(void *ctx, uint64_t k, const double y[HS_RT_NMEAS], uint32_t status) {
  (void)status;
  hscara_shm_block *b = ((shm *)ctx)->b;
  const uint64_t s = __atomic_load_n(&b->meas_seq, __ATOMIC_RELAXED);
  __atomic_store_n(&b->meas_seq, s + 1u, __ATOMIC_RELAXED);
  __atomic_thread_fence(__ATOMIC_RELEASE);
  __atomic_store_n(&b->period, k, __ATOMIC_RELAXED);
  for (int i = 0; i < HS_RT_NMEAS; ++i) {
    uint64_t bits;
    memcpy(&bits, &y[i], sizeof bits);
    __atomic_store_n((uint64_t *)(void *)&b->meas[i], bits, __ATOMIC_RELAXED);
  }
  __atomic_store_n(&b->meas_seq, s + 2u, __ATOMIC_RELEASE);
  return 0;
}

/* A completed client write since the last look is a new command; a write in progress
 * (odd counter, or one that moved while read) is taken at the next period. */
static int shm_poll(void *ctx, double u[HS_RT_NCMD], long *bad, double *bad_size) {
  (void)bad;
  (void)bad_size;
  shm *c = ctx;
  hscara_shm_block *b = c->b;
  const uint64_t s1 = __atomic_load_n(&b->cmd_seq, __ATOMIC_ACQUIRE);
  if (s1 == c->last_cmd_seq || (s1 & 1u)) return 0;
  double v[HS_RT_NCMD];
  for (int i = 0; i < HS_RT_NCMD; ++i) {
    uint64_t bits = __atomic_load_n((const uint64_t *)(const void *)&b->cmd[i], __ATOMIC_RELAXED);
    memcpy(&v[i], &bits, sizeof bits);
  }
  __atomic_thread_fence(__ATOMIC_ACQUIRE);
  if (__atomic_load_n(&b->cmd_seq, __ATOMIC_RELAXED) != s1) return 0;
  c->last_cmd_seq = s1;
  u[0] = v[0];
  u[1] = v[1];
  return 1;
}

static int shm_wait(void *ctx, double timeout) {
  shm *c = ctx;
  const uint64_t s0 = c->last_cmd_seq;
  struct timespec a, n;
  clock_gettime(CLOCK_MONOTONIC, &a);
  for (;;) {
    uint64_t s = __atomic_load_n(&c->b->cmd_seq, __ATOMIC_ACQUIRE);
    if (s != s0 && !(s & 1u)) return 1;
    clock_gettime(CLOCK_MONOTONIC, &n);
    if ((double)(n.tv_sec - a.tv_sec) + 1e-9 * (double)(n.tv_nsec - a.tv_nsec) > timeout) return 0;
    struct timespec ts = {0, 20000L};
    nanosleep(&ts, NULL);
  }
}

static void shm_close(void *ctx) {
  shm *c = ctx;
  if (c->b) {
    __atomic_store_n(&c->b->state, (uint32_t)HSCARA_SHM_STOPPED, __ATOMIC_RELEASE);
    munmap(c->b, sizeof *c->b);
    shm_unlink(c->name);
  }
  free(c);
}

int hs_rt_shm_open(const char *name, double period, double watchdog, const double umax[2],
                   hs_rt_transport *t, hs_error *err) {
  if (name[0] != '/' || !name[1] || strchr(name + 1, '/') || strlen(name) > 200)
    return hs_error_set(err, HS_EINVAL, "--shm '%s': expected /NAME (one '/', at the start, "
                        "at most 200 characters)", name);
  shm *c = calloc(1, sizeof *c);
  if (!c) return hs_error_set(err, HS_ENOMEM, "--shm: out of memory");
  snprintf(c->name, sizeof c->name, "%s", name);
  int fd = shm_open(name, O_RDWR | O_CREAT | O_EXCL, 0600);
  if (fd < 0) {
    int e = errno;
    free(c);
    if (e == EEXIST)
      return hs_error_set(err, HS_EIO, "--shm %s: exists already (another hscara rt, or one "
                          "that was killed: remove /dev/shm%s if it is stale)", name, name);
    return hs_error_set(err, HS_EIO, "--shm %s: cannot create: %s", name, strerror(e));
  }
  void *mem = MAP_FAILED;
  if (ftruncate(fd, (off_t)sizeof(hscara_shm_block)) == 0)
    mem = mmap(NULL, sizeof(hscara_shm_block), PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  int e = errno;
  close(fd);
  if (mem == MAP_FAILED) {
    shm_unlink(name);
    free(c);
    return hs_error_set(err, HS_EIO, "--shm %s: cannot map: %s", name, strerror(e));
  }
  hscara_shm_block *b = c->b = mem;
  memset(b, 0, sizeof *b);
  b->version = HSCARA_SHM_VERSION;
  b->size = (uint32_t)sizeof *b;
  b->n_meas = HSCARA_SHM_NMEAS;
  b->n_cmd = HSCARA_SHM_NCMD;
  b->state = HSCARA_SHM_RUNNING;
  b->period_s = period;
  b->watchdog_s = watchdog;
  b->command_max[0] = umax[0];
  b->command_max[1] = umax[1];
  __atomic_store_n(&b->magic, HSCARA_SHM_MAGIC, __ATOMIC_RELEASE);
  static const hs_rt_transport_ops ops = {"shm", shm_publish, shm_poll, shm_wait, shm_close};
  return hs_rt_transport_bind(t, &ops, c, 0);
}
