/* What made an output: commit, command line, date (include/hscara/io.h). */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "hscara/io.h"
#include "line_text.h"

/* Set by CMake on this file only (`git describe` at configure time), so that a new
 * commit recompiles nothing else. The version is hs_version (hscara/version.h). */
#ifndef HSCARA_COMMIT_STRING
#define HSCARA_COMMIT_STRING "unknown"
#endif

const char *hs_commit(void) { return *HSCARA_COMMIT_STRING ? HSCARA_COMMIT_STRING : "unknown"; }

void hs_line_copy(char *out, const char *s, size_t n) {
  for (size_t i = 0; i < n; ++i) {
    const unsigned char c = (unsigned char)s[i];
    out[i] = (char)(c < 0x20 || c == 0x7f ? '?' : c);
  }
}

void hs_fput_line(FILE *f, const char *s) {
  for (; s && *s; ++s) {
    char c;
    hs_line_copy(&c, s, 1);
    fputc(c, f);
  }
}

void hs_fput_csv_field(FILE *f, const char *s) {
  if (!s) return;
  const int quoted = strpbrk(s, ",\"") != NULL;
  if (quoted) fputc('"', f);
  for (; *s; ++s) {
    char c;
    hs_line_copy(&c, s, 1);
    if (c == '"') fputc('"', f);
    fputc(c, f);
  }
  if (quoted) fputc('"', f);
}

static char *g_command;

/* A word as a POSIX shell reads it back: bare if made of safe characters, else in single
 * quotes (a quote inside as '\''). Control characters (a newline in an argument) become
 * '?' so that the command stays on one line of a header. */
static size_t quote_word(const char *w, char *out) {
  static const char safe[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789"
                             "_@%+=:,./-";
  size_t n = 0;
  int bare = *w != '\0';
  for (const char *s = w; *s; ++s)
    if (!strchr(safe, *s)) bare = 0;
  if (!bare && out) out[n] = '\'';
  if (!bare) ++n;
  for (const unsigned char *s = (const unsigned char *)w; *s; ++s) {
    if (*s == '\'') {
      if (out) memcpy(out + n, "'\\''", 4);
      n += 4;
    } else {
      if (out) hs_line_copy(out + n, (const char *)s, 1);
      ++n;
    }
  }
  if (!bare && out) out[n] = '\'';
  if (!bare) ++n;
  return n;
}

void hs_provenance_set_command(int argc, char *const *argv) {
  free(g_command);
  g_command = NULL;
  if (argc < 1 || !argv || !argv[0]) return;
  const char *prog = strrchr(argv[0], '/');
  prog = prog ? prog + 1 : argv[0];
  size_t len = 1;
  for (int i = 0; i < argc; ++i) len += quote_word(i ? argv[i] : prog, NULL) + 1;
  g_command = malloc(len);
  if (!g_command) return;
  size_t n = 0;
  for (int i = 0; i < argc; ++i) {
    if (i) g_command[n++] = ' ';
    n += quote_word(i ? argv[i] : prog, g_command + n);
  }
  g_command[n] = '\0';
}

const char *hs_provenance_command(void) { return g_command ? g_command : ""; }

void hs_provenance_now(char *buf, size_t n) {
  time_t t = time(NULL);
  const char *sde = getenv("SOURCE_DATE_EPOCH");
  if (sde && *sde) {
    char *end;
    errno = 0;
    long long v = strtoll(sde, &end, 10);
    if (!*end && !errno && v >= 0) t = (time_t)v;
  }
  struct tm tm;
  if (!gmtime_r(&t, &tm) || !strftime(buf, n, "%Y-%m-%dT%H:%M:%SZ", &tm))
    snprintf(buf, n, "unknown");
}

/* ---- SHA-256 as specified in FIPS 180-4 (sections 4.1.2, 4.2.2, 5.3.3, 6.2) ---- */
static const uint32_t k_sha_k[64] = {
    0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4,
    0xab1c5ed5, 0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe,
    0x9bdc06a7, 0xc19bf174, 0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f,
    0x4a7484aa, 0x5cb0a9dc, 0x76f988da, 0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7,
    0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967, 0x27b70a85, 0x2e1b2138, 0x4d2c6dfc,
    0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85, 0xa2bfe8a1, 0xa81a664b,
    0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070, 0x19a4c116,
    0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
    0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7,
    0xc67178f2};

static uint32_t rotr(uint32_t x, int n) { return (x >> n) | (x << (32 - n)); }

static void sha256_block(uint32_t h[8], const unsigned char *p) {
  uint32_t w[64];
  for (int t = 0; t < 16; ++t)
    w[t] = (uint32_t)p[4 * t] << 24 | (uint32_t)p[4 * t + 1] << 16 |
           (uint32_t)p[4 * t + 2] << 8 | (uint32_t)p[4 * t + 3];
  for (int t = 16; t < 64; ++t) {
    uint32_t s0 = rotr(w[t - 15], 7) ^ rotr(w[t - 15], 18) ^ (w[t - 15] >> 3);
    uint32_t s1 = rotr(w[t - 2], 17) ^ rotr(w[t - 2], 19) ^ (w[t - 2] >> 10);
    w[t] = w[t - 16] + s0 + w[t - 7] + s1;
  }
  uint32_t a = h[0], b = h[1], c = h[2], d = h[3], e = h[4], f = h[5], g = h[6], hh = h[7];
  for (int t = 0; t < 64; ++t) {
    uint32_t t1 = hh + (rotr(e, 6) ^ rotr(e, 11) ^ rotr(e, 25)) + ((e & f) ^ (~e & g)) +
                  k_sha_k[t] + w[t];
    uint32_t t2 = (rotr(a, 2) ^ rotr(a, 13) ^ rotr(a, 22)) + ((a & b) ^ (a & c) ^ (b & c));
    hh = g;
    g = f;
    f = e;
    e = d + t1;
    d = c;
    c = b;
    b = a;
    a = t1 + t2;
  }
  h[0] += a, h[1] += b, h[2] += c, h[3] += d, h[4] += e, h[5] += f, h[6] += g, h[7] += hh;
}

void hs_sha256_hex(const void *data, size_t n, char hex[65]) {
  uint32_t h[8] = {0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a,
                   0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19};
  const unsigned char *p = data;
  size_t left = n;
  for (; left >= 64; left -= 64, p += 64) sha256_block(h, p);
  /* padding: 0x80, zeros, the message length in bits as a 64-bit big-endian number */
  unsigned char tail[128];
  memset(tail, 0, sizeof tail);
  if (left) memcpy(tail, p, left);
  tail[left] = 0x80;
  size_t tl = left + 1 + 8 <= 64 ? 64 : 128;
  uint64_t bits = (uint64_t)n * 8u;
  for (int i = 0; i < 8; ++i) tail[tl - 1 - (size_t)i] = (unsigned char)(bits >> (8 * i));
  sha256_block(h, tail);
  if (tl == 128) sha256_block(h, tail + 64);
  for (int i = 0; i < 8; ++i) snprintf(hex + 8 * i, 9, "%08x", h[i]);
}
