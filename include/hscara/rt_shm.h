/* hscara rt --shm NAME: the shared-memory block between the real-time plant and a
 * controller process on the same machine. Header-only, no library to link: a client
 * maps the POSIX shared-memory object NAME (shm_open(NAME, O_RDWR, 0) and mmap of
 * sizeof(hscara_shm_block) bytes, PROT_READ | PROT_WRITE, MAP_SHARED), checks it with
 * hscara_shm_valid, then each cycle reads the measurements with hscara_shm_read_meas and
 * writes its commands with hscara_shm_write_cmd. docs/realtime.md has a complete client.
 *
 * Each half of the block is guarded by its own sequence counter (a seqlock: the writer
 * makes the counter odd, writes, makes it even again; a reader that saw an odd counter
 * or a changed one retries), so neither side ever waits for the other:
 *   measurements  written by the plant at the start of every period: meas_seq advances
 *                 by 2 a period; meas[] is the UDP datagram's 12 doubles (t s, theta1,
 *                 theta2 rad, omega1, omega2 rad/s, pa1, pb1, pa2, pb2 Pa absolute,
 *                 twist rad, x_ee, y_ee m), period the period's index;
 *   commands      written by the client: every completed write (cmd_seq advanced by 2)
 *                 is one new command {u1, u2} (V, or A for current-driven valves), in
 *                 force from the start of the next period; the watchdog counts from the
 *                 last one.
 * The plant creates the object (it refuses to start if NAME exists), sets magic last,
 * and on stopping sets state to HSCARA_SHM_STOPPED and removes the name.
 *
 * C11 or C++; the counters use the GCC/Clang __atomic builtins. Every field is naturally
 * aligned and the two halves sit on their own 64-byte cache lines. */
#ifndef HSCARA_RT_SHM_H
#define HSCARA_RT_SHM_H

#include <stdint.h>
#include <string.h>

#ifdef __cplusplus
extern "C" {
#endif

#define HSCARA_SHM_MAGIC 0x54525348u /* "HSRT" in memory on a little-endian machine */
#define HSCARA_SHM_VERSION 1u
#define HSCARA_SHM_NMEAS 12
#define HSCARA_SHM_NCMD 2
enum { HSCARA_SHM_RUNNING = 1, HSCARA_SHM_STOPPED = 2 };

typedef struct hscara_shm_block {
  /* header, written once by the plant (magic last) */
  uint32_t magic;          /* HSCARA_SHM_MAGIC once the block is ready */
  uint32_t version;        /* HSCARA_SHM_VERSION */
  uint32_t size;           /* sizeof(hscara_shm_block) */
  uint32_t n_meas, n_cmd;  /* HSCARA_SHM_NMEAS, HSCARA_SHM_NCMD */
  uint32_t state;          /* HSCARA_SHM_RUNNING, HSCARA_SHM_STOPPED */
  double period_s;         /* s, the plant's period */
  double watchdog_s;       /* s, commands older than this put the valves to null */
  double command_max[2];   /* V or A, each valve's saturation (larger commands are
                              clamped, and counted) */
  uint8_t pad0[8];           /* to 64 bytes */
  /* the plant's half */
  uint64_t meas_seq;       /* seqlock counter: odd while the plant writes */
  uint64_t period;         /* index of the period the measurements belong to */
  double meas[HSCARA_SHM_NMEAS];
  uint8_t pad1[16];          /* to 128 bytes */
  /* the client's half */
  uint64_t cmd_seq;        /* seqlock counter: odd while the client writes */
  double cmd[HSCARA_SHM_NCMD];
  uint8_t pad2[40];          /* to 64 bytes */
} hscara_shm_block;

/* 1 if p points at a ready block of this layout. */
static inline int hscara_shm_valid(const hscara_shm_block *p) {
  return __atomic_load_n(&p->magic, __ATOMIC_ACQUIRE) == HSCARA_SHM_MAGIC &&
         p->version == HSCARA_SHM_VERSION && p->size == (uint32_t)sizeof(hscara_shm_block) &&
         p->n_meas == HSCARA_SHM_NMEAS && p->n_cmd == HSCARA_SHM_NCMD;
}

/* The plant's state: HSCARA_SHM_RUNNING or HSCARA_SHM_STOPPED. */
static inline uint32_t hscara_shm_state(const hscara_shm_block *p) {
  return __atomic_load_n(&p->state, __ATOMIC_ACQUIRE);
}

/* A consistent copy of the latest measurements into meas[12] and *period (may be NULL).
 * Returns the sequence counter it read (it advances by 2 a period: a client that waits
 * for a new period compares it with the last), or 0 if the plant has not written yet
 * or tries ran out while the plant was writing (retry later). */
static inline uint64_t hscara_shm_read_meas(const hscara_shm_block *p, double meas[HSCARA_SHM_NMEAS],
                                            uint64_t *period) {
  for (int tries = 0; tries < 1000; ++tries) {
    const uint64_t s1 = __atomic_load_n(&p->meas_seq, __ATOMIC_ACQUIRE);
    if (s1 == 0) return 0;
    if (s1 & 1u) continue;
    uint64_t k = __atomic_load_n(&p->period, __ATOMIC_RELAXED);
    for (int i = 0; i < HSCARA_SHM_NMEAS; ++i) {
      uint64_t bits = __atomic_load_n((const uint64_t *)(const void *)&p->meas[i], __ATOMIC_RELAXED);
      memcpy(&meas[i], &bits, sizeof bits);
    }
    __atomic_thread_fence(__ATOMIC_ACQUIRE);
    if (__atomic_load_n(&p->meas_seq, __ATOMIC_RELAXED) == s1) {
      if (period) *period = k;
      return s1;
    }
  }
  return 0;
}

/* Publishes one new command {u1, u2} (V or A). */
static inline void hscara_shm_write_cmd(hscara_shm_block *p, const double u[HSCARA_SHM_NCMD]) {
  const uint64_t s = __atomic_load_n(&p->cmd_seq, __ATOMIC_RELAXED);
  __atomic_store_n(&p->cmd_seq, s + 1u, __ATOMIC_RELAXED);
  __atomic_thread_fence(__ATOMIC_RELEASE);
  for (int i = 0; i < HSCARA_SHM_NCMD; ++i) {
    uint64_t bits;
    memcpy(&bits, &u[i], sizeof bits);
    __atomic_store_n((uint64_t *)(void *)&p->cmd[i], bits, __ATOMIC_RELAXED);
  }
  __atomic_store_n(&p->cmd_seq, s + 2u, __ATOMIC_RELEASE);
}

#ifdef __cplusplus
}
#endif
#endif
