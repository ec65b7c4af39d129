/* hscara rt --modbus ADDR:PORT: a Modbus TCP server (libmodbus) for PLCs. The protocol
 * runs in a thread of its own at normal priority, so a slow or misbehaving client never
 * holds the period: the stepping thread leaves each period's measurements in a mailbox
 * (a seqlock), the server copies them into the input registers before it answers a
 * request, and a write to the holding registers puts the new command in a second mailbox
 * that the stepping thread takes at the next period's start.
 *
 * Register map (protocol addresses from 0; every value an IEEE-754 float32 in two
 * registers, the high word first: big-endian word order, "ABCD"):
 *   input registers (function 04), read only:
 *     0-23   the 12 measurements of the UDP datagram, in its order (t s, theta1, theta2
 *            rad, omega1, omega2 rad/s, pa1, pb1, pa2, pb2 Pa absolute, twist rad,
 *            x_ee, y_ee m): measurement i at registers 2i, 2i+1
 *     24-25  the period's index, uint32, high word first
 *     26     status bits: 1 watchdog tripped (valves at null), 2 internal controller,
 *            4 no command received yet, 8 no measurements yet (before the first period:
 *            the registers hold nothing to answer)
 *   holding registers (functions 03, 06, 16, 23):
 *     0-3    u1, u2 (V, or A for current-driven valves): every write request to them is
 *            one new command, in force from the next period; write all four in one
 *            Write Multiple Registers (16) request. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "rt/rt.h"

#define MB_NIN 27
#define MB_NHOLD 4

#ifdef HS_HAVE_MODBUS
#include <modbus.h>
#include <netinet/in.h>
#include <pthread.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <unistd.h>

#define MB_MAX_CLIENTS 8

typedef struct mb {
  modbus_t *ctx;
  modbus_mapping_t *map;
  int listen_fd;
  int clients[MB_MAX_CLIENTS];
  int nclients;
  pthread_t th;
  int started;
  _Atomic int stop;
  /* the measurements: the input registers, written by the stepping thread */
  _Atomic uint64_t mseq;
  _Atomic uint16_t mregs[MB_NIN];
  /* the commands: written by the server thread */
  _Atomic uint64_t cseq;
  _Atomic uint64_t cbits[2];
  uint64_t last_cseq;
} mb;

static void put_f32(uint16_t *r, double v) {
  float f = (float)v;
  uint32_t b;
  memcpy(&b, &f, sizeof b);
  r[0] = (uint16_t)(b >> 16);
  r[1] = (uint16_t)(b & 0xffffu);
}

static double get_f32(const uint16_t *r) {
  const uint32_t b = ((uint32_t)r[0] << 16) | r[1];
  float f;
  memcpy(&f, &b, sizeof f);
  return (double)f;
}

static int mb_publish(void *ctx, uint64_t k, const double y[HS_RT_NMEAS], uint32_t status) {
  mb *c = ctx;
  uint16_t r[MB_NIN];
  for (int i = 0; i < HS_RT_NMEAS; ++i) put_f32(r + 2 * i, y[i]);
  r[24] = (uint16_t)((k >> 16) & 0xffffu);
  r[25] = (uint16_t)(k & 0xffffu);
  r[26] = (uint16_t)status;
  const uint64_t s = atomic_load_explicit(&c->mseq, memory_order_relaxed);
  atomic_store_explicit(&c->mseq, s + 1, memory_order_relaxed);
  atomic_thread_fence(memory_order_release);
  for (int i = 0; i < MB_NIN; ++i) atomic_store_explicit(&c->mregs[i], r[i], memory_order_relaxed);
  atomic_store_explicit(&c->mseq, s + 2, memory_order_release);
  return 0;
}

static int mb_poll(void *ctx, double u[HS_RT_NCMD], long *bad, double *bad_size) {
  (void)bad;
  (void)bad_size;
  mb *c = ctx;
  for (int tries = 0; tries < 4; ++tries) {
    const uint64_t s1 = atomic_load_explicit(&c->cseq, memory_order_acquire);
    if (s1 == c->last_cseq) return 0;
    if (s1 & 1u) continue;
    uint64_t b[2] = {atomic_load_explicit(&c->cbits[0], memory_order_relaxed),
                     atomic_load_explicit(&c->cbits[1], memory_order_relaxed)};
    atomic_thread_fence(memory_order_acquire);
    if (atomic_load_explicit(&c->cseq, memory_order_relaxed) != s1) continue;
    c->last_cseq = s1;
    memcpy(&u[0], &b[0], sizeof b[0]);
    memcpy(&u[1], &b[1], sizeof b[1]);
    return 1;
  }
  return 0;
}

static int mb_wait(void *ctx, double timeout) {
  mb *c = ctx;
  struct timespec a, n;
  clock_gettime(CLOCK_MONOTONIC, &a);
  for (;;) {
    const uint64_t s = atomic_load_explicit(&c->cseq, memory_order_acquire);
    if (s != c->last_cseq && !(s & 1u)) return 1;
    clock_gettime(CLOCK_MONOTONIC, &n);
    if ((double)(n.tv_sec - a.tv_sec) + 1e-9 * (double)(n.tv_nsec - a.tv_nsec) > timeout) return 0;
    struct timespec ts = {0, 50000L};
    nanosleep(&ts, NULL);
  }
}

/* The latest consistent measurements into the input registers. */
static void refresh_inputs(mb *c) {
  for (int tries = 0; tries < 100; ++tries) {
    const uint64_t s1 = atomic_load_explicit(&c->mseq, memory_order_acquire);
    if (s1 & 1u) continue;
    uint16_t r[MB_NIN];
    for (int i = 0; i < MB_NIN; ++i) r[i] = atomic_load_explicit(&c->mregs[i], memory_order_relaxed);
    atomic_thread_fence(memory_order_acquire);
    if (atomic_load_explicit(&c->mseq, memory_order_relaxed) != s1) continue;
    memcpy(c->map->tab_input_registers, r, sizeof r);
    return;
  }
}

static void take_holding(mb *c) {
  double u[2] = {get_f32(c->map->tab_registers), get_f32(c->map->tab_registers + 2)};
  const uint64_t s = atomic_load_explicit(&c->cseq, memory_order_relaxed);
  atomic_store_explicit(&c->cseq, s + 1, memory_order_relaxed);
  atomic_thread_fence(memory_order_release);
  for (int i = 0; i < 2; ++i) {
    uint64_t b;
    memcpy(&b, &u[i], sizeof b);
    atomic_store_explicit(&c->cbits[i], b, memory_order_relaxed);
  }
  atomic_store_explicit(&c->cseq, s + 2, memory_order_release);
}

static void drop_client(mb *c, int i) {
  close(c->clients[i]);
  c->clients[i] = c->clients[--c->nclients];
}

static void *server(void *arg) {
  mb *c = arg;
  uint8_t q[MODBUS_TCP_MAX_ADU_LENGTH];
  const int hdr = modbus_get_header_length(c->ctx);
  while (!atomic_load(&c->stop)) {
    fd_set rd;
    FD_ZERO(&rd);
    FD_SET(c->listen_fd, &rd);
    int maxfd = c->listen_fd;
    for (int i = 0; i < c->nclients; ++i) {
      FD_SET(c->clients[i], &rd);
      if (c->clients[i] > maxfd) maxfd = c->clients[i];
    }
    struct timeval tv = {0, 50000};
    int n = select(maxfd + 1, &rd, NULL, NULL, &tv);
    if (n <= 0) continue;
    if (FD_ISSET(c->listen_fd, &rd)) {
      int fd = accept(c->listen_fd, NULL, NULL);
      if (fd >= 0) {
        if (c->nclients < MB_MAX_CLIENTS) c->clients[c->nclients++] = fd;
        else close(fd);
      }
    }
    for (int i = c->nclients - 1; i >= 0; --i) {
      if (!FD_ISSET(c->clients[i], &rd)) continue;
      modbus_set_socket(c->ctx, c->clients[i]);
      int len = modbus_receive(c->ctx, q);
      if (len == 0) continue; /* a request for another unit: ignored */
      if (len < 0) {
        drop_client(c, i); /* closed, or a malformed frame */
        continue;
      }
      refresh_inputs(c);
      const int fc = q[hdr];
      if (modbus_reply(c->ctx, q, len, c->map) < 0) {
        drop_client(c, i);
        continue;
      }
      if (fc == 0x06 || fc == 0x10 || fc == 0x17) take_holding(c);
    }
  }
  return NULL;
}

static void mb_close(void *ctx) {
  mb *c = ctx;
  if (c->started) {
    atomic_store(&c->stop, 1);
    pthread_join(c->th, NULL);
  }
  for (int i = 0; i < c->nclients; ++i) close(c->clients[i]);
  if (c->listen_fd >= 0) close(c->listen_fd);
  if (c->ctx) {
    modbus_set_socket(c->ctx, -1);
    modbus_free(c->ctx);
  }
  if (c->map) modbus_mapping_free(c->map);
  free(c);
}

int hs_rt_have_modbus(void) { return 1; }

int hs_rt_modbus_open(const char *addr, hs_rt_transport *t, hs_error *err) {
  char host[256], port[16];
  int rc = hs_rt_split_addr(addr, "--modbus", host, sizeof host, port, sizeof port, err);
  if (rc) return rc;
  mb *c = calloc(1, sizeof *c);
  if (!c) return hs_error_set(err, HS_ENOMEM, "--modbus: out of memory");
  c->listen_fd = -1;
  atomic_init(&c->stop, 0);
  atomic_init(&c->mseq, 0);
  atomic_init(&c->cseq, 0);
  for (int i = 0; i < MB_NIN; ++i) atomic_init(&c->mregs[i], 0);
  atomic_init(&c->mregs[26], 8); /* no measurements yet: nothing to answer */
  atomic_init(&c->cbits[0], 0);
  atomic_init(&c->cbits[1], 0);
  c->ctx = modbus_new_tcp(host, atoi(port));
  c->map = modbus_mapping_new_start_address(0, 0, 0, 0, 0, MB_NHOLD, 0, MB_NIN);
  if (c->map) c->map->tab_input_registers[26] = 8;
  if (!c->ctx || !c->map) {
    rc = hs_error_set(err, HS_EINVAL, "--modbus %s: %s (the address must be numeric IPv4, "
                      "e.g. 127.0.0.1 or 0.0.0.0)", addr, modbus_strerror(errno));
    goto fail;
  }
  modbus_set_indication_timeout(c->ctx, 0, 500000); /* a stalled frame: dropped after 0.5 s */
  c->listen_fd = modbus_tcp_listen(c->ctx, MB_MAX_CLIENTS);
  if (c->listen_fd < 0) {
    rc = hs_error_set(err, HS_EIO, "--modbus %s: cannot listen: %s", addr, modbus_strerror(errno));
    goto fail;
  }
  struct sockaddr_in got;
  socklen_t gl = sizeof got;
  getsockname(c->listen_fd, (struct sockaddr *)&got, &gl);
  if (pthread_create(&c->th, NULL, server, c) != 0) {
    rc = hs_error_set(err, HS_ENOMEM, "--modbus: cannot start the server thread");
    goto fail;
  }
  c->started = 1;
  static const hs_rt_transport_ops ops = {"modbus", mb_publish, mb_poll, mb_wait, mb_close};
  return hs_rt_transport_bind(t, &ops, c, ntohs(got.sin_port));
fail:
  mb_close(c);
  return rc;
}

#else /* no libmodbus */

int hs_rt_have_modbus(void) { return 0; }

int hs_rt_modbus_open(const char *addr, hs_rt_transport *t, hs_error *err) {
  (void)t;
  return hs_error_set(err, HS_EINVAL, "--modbus %s: this hscara was built without libmodbus "
                      "(install libmodbus-dev and configure again)", addr);
}

#endif
