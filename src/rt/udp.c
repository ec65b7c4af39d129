/* hscara rt --udp LISTEN --peer PEER: raw little-endian float64 datagrams, the convention
 * of Simulink's UDP Send/Receive blocks and VILLASnode's raw format. Each period one
 * datagram of 12 doubles (the measurements, rt.h) goes to the peer; the newest datagram
 * of exactly 2 doubles (u1, u2) received since the last period is the command, from any
 * sender; a datagram of any other size is counted and ignored. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

#include "rt/rt.h"

typedef struct udp {
  int fd;
  struct sockaddr_storage peer;
  socklen_t peer_len;
} udp;

/* little-endian doubles on the wire, whatever the host */
static void put_le(unsigned char *b, double v) {
  uint64_t u;
  memcpy(&u, &v, sizeof u);
  for (int i = 0; i < 8; ++i) b[i] = (unsigned char)(u >> (8 * i));
}
static double get_le(const unsigned char *b) {
  uint64_t u = 0;
  for (int i = 0; i < 8; ++i) u |= (uint64_t)b[i] << (8 * i);
  double v;
  memcpy(&v, &u, sizeof v);
  return v;
}

static int udp_publish(void *ctx, uint64_t k, const double y[HS_RT_NMEAS], uint32_t status) {
  (void)k;
  (void)status;
  udp *c = ctx;
  unsigned char b[8 * HS_RT_NMEAS];
  for (int i = 0; i < HS_RT_NMEAS; ++i) put_le(b + 8 * i, y[i]);
  ssize_t n = sendto(c->fd, b, sizeof b, MSG_DONTWAIT, (const struct sockaddr *)&c->peer, c->peer_len);
  return n == (ssize_t)sizeof b ? 0 : -1;
}

static int udp_poll(void *ctx, double u[HS_RT_NCMD], long *bad, double *bad_size) {
  udp *c = ctx;
  unsigned char b[2048];
  int got = 0;
  for (int n = 0; n < 4096; ++n) { /* bounded: a flood cannot hold the period */
    ssize_t r = recv(c->fd, b, sizeof b, MSG_DONTWAIT | MSG_TRUNC);
    if (r < 0) {
      if (errno == EINTR) continue;
      break; /* EAGAIN: drained; ECONNREFUSED (an ICMP from the peer): nothing to read */
    }
    if (r != 8 * HS_RT_NCMD) {
      ++*bad;
      *bad_size = (double)r;
      continue;
    }
    u[0] = get_le(b);
    u[1] = get_le(b + 8);
    got = 1;
  }
  return got;
}

static int udp_wait(void *ctx, double timeout) {
  udp *c = ctx;
  struct pollfd pf = {c->fd, POLLIN, 0};
  int ms = (int)(timeout * 1e3 + 0.5);
  int r;
  do {
    r = poll(&pf, 1, ms);
  } while (r < 0 && errno == EINTR);
  return r > 0;
}

static void udp_close(void *ctx) {
  udp *c = ctx;
  if (c->fd >= 0) close(c->fd);
  free(c);
}

int hs_rt_split_addr(const char *s, const char *opt, char *host, size_t nh, char *port,
                     size_t np, hs_error *err) {
  const char *colon;
  const char *h = s;
  size_t hl;
  if (s[0] == '[') {
    const char *close_b = strchr(s, ']');
    if (!close_b || close_b[1] != ':')
      return hs_error_set(err, HS_EINVAL, "%s '%s': expected [IPV6ADDR]:PORT", opt, s);
    h = s + 1;
    hl = (size_t)(close_b - h);
    colon = close_b + 1;
  } else {
    colon = strrchr(s, ':');
    if (!colon || strchr(s, ':') != colon)
      return hs_error_set(err, HS_EINVAL, "%s '%s': expected ADDR:PORT (e.g. 127.0.0.1:5000)",
                          opt, s);
    hl = (size_t)(colon - s);
  }
  const char *ps = colon + 1;
  char *end;
  long pn = strtol(ps, &end, 10);
  if (!*ps || *end || pn < 0 || pn > 65535)
    return hs_error_set(err, HS_EINVAL, "%s '%s': port '%s' must be 0..65535", opt, s, ps);
  if (hl == 0 || hl >= nh)
    return hs_error_set(err, HS_EINVAL, "%s '%s': expected an address before ':'", opt, s);
  memcpy(host, h, hl);
  host[hl] = '\0';
  snprintf(port, np, "%ld", pn);
  return HS_OK;
}

static int resolve(const char *s, const char *opt, int passive, struct sockaddr_storage *out,
                   socklen_t *len, int *family, hs_error *err) {
  char host[256], port[16];
  int rc = hs_rt_split_addr(s, opt, host, sizeof host, port, sizeof port, err);
  if (rc) return rc;
  struct addrinfo hints, *res = NULL;
  memset(&hints, 0, sizeof hints);
  hints.ai_family = *family;
  hints.ai_socktype = SOCK_DGRAM;
  hints.ai_flags = AI_NUMERICSERV | (passive ? AI_PASSIVE : 0);
  int e = getaddrinfo(host, port, &hints, &res);
  if (e || !res)
    return hs_error_set(err, HS_EINVAL, "%s '%s': cannot resolve '%s': %s", opt, s, host,
                        gai_strerror(e));
  memcpy(out, res->ai_addr, res->ai_addrlen);
  *len = res->ai_addrlen;
  *family = res->ai_family;
  freeaddrinfo(res);
  return HS_OK;
}

int hs_rt_udp_open(const char *listen_addr, const char *peer, hs_rt_transport *t, hs_error *err) {
  udp *c = calloc(1, sizeof *c);
  if (!c) return hs_error_set(err, HS_ENOMEM, "--udp: out of memory");
  c->fd = -1;
  struct sockaddr_storage la;
  socklen_t ll;
  int fam = AF_UNSPEC, rc;
  if ((rc = resolve(listen_addr, "--udp", 1, &la, &ll, &fam, err))) goto fail;
  if ((rc = resolve(peer, "--peer", 0, &c->peer, &c->peer_len, &fam, err))) goto fail;
  c->fd = socket(fam, SOCK_DGRAM, 0);
  if (c->fd < 0) {
    rc = hs_error_set(err, HS_EIO, "--udp %s: socket: %s", listen_addr, strerror(errno));
    goto fail;
  }
  if (bind(c->fd, (const struct sockaddr *)&la, ll) != 0) {
    rc = hs_error_set(err, HS_EIO, "--udp %s: cannot bind: %s", listen_addr, strerror(errno));
    goto fail;
  }
  fcntl(c->fd, F_SETFL, fcntl(c->fd, F_GETFL) | O_NONBLOCK);
  struct sockaddr_storage got;
  socklen_t gl = sizeof got;
  getsockname(c->fd, (struct sockaddr *)&got, &gl);
  static const hs_rt_transport_ops ops = {"udp", udp_publish, udp_poll, udp_wait, udp_close};
  return hs_rt_transport_bind(t, &ops, c,
                              got.ss_family == AF_INET6
                                  ? ntohs(((struct sockaddr_in6 *)&got)->sin6_port)
                                  : ntohs(((struct sockaddr_in *)&got)->sin_port));
fail:
  udp_close(c);
  return rc;
}
