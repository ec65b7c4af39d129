/* Shortest round-trip decimal form of a double (hs_format_double, include/hscara/io.h).
 *
 * Method: R. Giulietti, "The Schubfach way to render doubles" (2020, revised 2022). A
 * finite double v = c 2^q has the rounding interval R = [(c - 1/2) 2^q, (c + 1/2) 2^q]
 * (the lower half-width is 1/4 2^q at the bottom of a binade, where the neighbour below
 * is closer), closed when c is even (strtod rounds ties to even). With k chosen so that
 * the width of R scaled by 10^-k lies in [1, 10), R scaled holds at least one integer
 * and at most one multiple of 10, so the shortest decimal in R is found by looking at
 * the two multiples of 10 and the two integers next to v 10^-k. Those four comparisons
 * are made exactly on 4 v 10^-k computed with a 126-bit upper approximation g of 10^-k
 * and rounded to odd (in the paper's truncated form, see rop): the paper proves that this
 * product decides every comparison as the exact value would. Among two shortest
 * candidates the one nearer v wins (ties: the even one), so the result is also the
 * correctly rounded decimal of that length.
 *
 * The table of g is computed once, exactly, with integer arithmetic on 1,200-bit numbers
 * (no floating point), at the first call. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "hscara/io.h"

__extension__ typedef unsigned __int128 u128;

/* k = floor(log10(2^q)) over the doubles' q in [-1074, 971] spans [-324, 292]. */
enum { K_MIN = -324, K_MAX = 292, Q_MIN = -1074 };
static u128 g_table[K_MAX - K_MIN + 1]; /* g(k): 2^125 <= g - 1 < 2^126, see above */
static pthread_once_t g_once = PTHREAD_ONCE_INIT;
static atomic_int g_ready; /* set when the table is built: skips pthread_once's call */

/* floor(x / 2^s) for signed x (a right shift of a negative value is not portable C). */
static int64_t floor_shift(int64_t x, int s) {
  return x >= 0 ? x >> s : -(((-x) - 1) >> s) - 1;
}
/* floor(q log10 2), floor(log10(3/4 2^q)) and floor(e log2 10) by fixed-point products
 * (the constants are the logarithms times 2^41 and 2^38, rounded down; exact for |q|, |e|
 * up to a few thousand). flog2pow10 is checked against the exact bit lengths when the
 * table is built; the other two are exercised at every binary exponent by the tests. */
static int flog10pow2(int q) { return (int)floor_shift((int64_t)q * 661971961083LL, 41); }
static int flog10_3q_pow2(int q) {
  return (int)floor_shift((int64_t)q * 661971961083LL - 274743187321LL, 41);
}
static int flog2pow10(int e) { return (int)floor_shift((int64_t)e * 913124641741LL, 38); }

/* ---- exact table construction: little-endian 32-bit limbs ---- */
enum { LIMBS = 40 }; /* 1,280 bits: 10^324 < 2^1077, 2^(125+971) for 10^-292 */
typedef struct big {
  uint32_t w[LIMBS];
} big;

static void big_mul10(big *a) {
  uint64_t carry = 0;
  for (int i = 0; i < LIMBS; ++i) {
    uint64_t t = (uint64_t)a->w[i] * 10u + carry;
    a->w[i] = (uint32_t)t;
    carry = t >> 32;
  }
}
static void big_div10(big *a) { /* floor */
  uint64_t rem = 0;
  for (int i = LIMBS - 1; i >= 0; --i) {
    uint64_t t = (rem << 32) | a->w[i];
    a->w[i] = (uint32_t)(t / 10u);
    rem = t % 10u;
  }
}
static int big_bitlen(const big *a) {
  for (int i = LIMBS - 1; i >= 0; --i)
    if (a->w[i]) {
      int b = 32;
      while (!(a->w[i] >> (b - 1))) --b;
      return 32 * i + b;
    }
  return 0;
}
/* floor(a / 2^s) as a 128-bit number (the caller knows it fits), s >= 0 */
static u128 big_shr128(const big *a, int s) {
  u128 r = 0;
  for (int bit = 127; bit >= 0; --bit) {
    int src = s + bit;
    if (src < 32 * LIMBS && (a->w[src / 32] >> (src % 32)) & 1u) r |= (u128)1 << bit;
  }
  return r;
}

/* Cleared if a fixed-point floor above disagreed with the exact bit length while the table
 * was built (it cannot with the constants above; then %.17g is used, slower but exact). */
static int g_table_ok = 1;

static void build_table(void) {
  /* e = -k >= 0: 10^e exactly, scaled into [2^125, 2^126) */
  big p;
  memset(&p, 0, sizeof p);
  p.w[0] = 1;
  for (int e = 0; e <= -K_MIN; ++e) {
    if (e) big_mul10(&p);
    int len = big_bitlen(&p); /* floor(log2 10^e) = len - 1 */
    if (len - 1 != flog2pow10(e)) g_table_ok = 0;
    u128 fl = len <= 126 ? big_shr128(&p, 0) << (126 - len) : big_shr128(&p, len - 126);
    if (fl >> 125 != 1) g_table_ok = 0;
    g_table[-e - K_MIN] = fl + 1;
  }
  /* e = -k < 0: floor(2^M / 10^m) by repeated floor division (floor(floor(x/a)/b) =
   * floor(x/(ab))), then shifted to floor(10^-m 2^(125 - F)), F = floor(log2 10^-m) */
  enum { M = 1150 };
  memset(&p, 0, sizeof p);
  p.w[M / 32] = 1u << (M % 32);
  for (int m = 1; m <= K_MAX; ++m) {
    big_div10(&p);
    int f = flog2pow10(-m);
    int shift = M - (125 - f); /* floor(2^(125-F)/10^m) = floor(floor(2^M/10^m) / 2^shift) */
    u128 fl = big_shr128(&p, shift);
    if (fl >> 125 != 1) g_table_ok = 0; /* must lie in [2^125, 2^126) */
    g_table[m - K_MIN] = fl + 1;
  }
  atomic_store_explicit(&g_ready, 1, memory_order_release);
}

/* floor(g cp / 2^127) with its lowest bit set when the quotient is inexact (rounding to
 * odd), g = g1 2^63 + g0, cp < 2^63. As in the paper, the bits of g0 cp below 2^64 and
 * the lowest bit of g1 cp are not looked at: the +1 in g makes an exact product
 * slightly too large, and it is this truncated product for which the paper proves that
 * every comparison comes out as it would on the exact value (an exactly computed
 * sticky bit gets ties at the ends of the interval wrong). */
static uint64_t rop(u128 g, uint64_t cp) {
  const uint64_t mask63 = (1ull << 63) - 1;
  const uint64_t g1 = (uint64_t)(g >> 63), g0 = (uint64_t)g & mask63;
  const uint64_t x1 = (uint64_t)(((u128)g0 * cp) >> 64);
  const u128 y = (u128)g1 * cp;
  const uint64_t y0 = (uint64_t)y, y1 = (uint64_t)(y >> 64);
  const uint64_t z = (y0 >> 1) + x1;
  const uint64_t vbp = y1 + (z >> 63);
  return vbp | (((z & mask63) + mask63) >> 63);
}

/* The shortest decimal f 10^e in the rounding interval of c 2^q (see the header). */
static void to_decimal(int q, uint64_t c, int dk, uint64_t *f_out, int *e_out) {
  const uint64_t out = c & 1u; /* odd c: the interval is open */
  const uint64_t cb = c << 2, cbr = cb + 2;
  uint64_t cbl;
  int k;
  if (c != (1ull << 52) || q == Q_MIN) {
    cbl = cb - 2;
    k = flog10pow2(q);
  } else { /* bottom of a binade: the neighbour below is half as far */
    cbl = cb - 1;
    k = flog10_3q_pow2(q);
  }
  const int h = q + flog2pow10(-k) + 2; /* 1..4 */
  const u128 g = g_table[k - K_MIN];
  const uint64_t vb = rop(g, cb << h), vbl = rop(g, cbl << h), vbr = rop(g, cbr << h);
  const uint64_t s = vb >> 2; /* floor(v 10^-k) */
  if (s >= 100) {
    const uint64_t sp10 = 10 * (s / 10), tp10 = sp10 + 10;
    const int upin = vbl + out <= sp10 << 2;
    const int wpin = (tp10 << 2) + out <= vbr;
    if (upin != wpin) {
      *f_out = upin ? sp10 : tp10;
      *e_out = k;
      return;
    }
  }
  const uint64_t t = s + 1;
  const int uin = vbl + out <= s << 2;
  const int win = (t << 2) + out <= vbr;
  if (uin != win) {
    *f_out = uin ? s : t;
    *e_out = k + dk;
    return;
  }
  /* both in R: the nearer to v, ties to even */
  const int64_t cmp = (int64_t)(vb - ((s + t) << 1));
  *f_out = cmp < 0 || (cmp == 0 && (s & 1u) == 0) ? s : t;
  *e_out = k + dk;
}

static const char k_digits2[200] = {
    '0', '0', '0', '1', '0', '2', '0', '3', '0', '4', '0', '5', '0', '6', '0', '7', '0', '8',
    '0', '9', '1', '0', '1', '1', '1', '2', '1', '3', '1', '4', '1', '5', '1', '6', '1', '7',
    '1', '8', '1', '9', '2', '0', '2', '1', '2', '2', '2', '3', '2', '4', '2', '5', '2', '6',
    '2', '7', '2', '8', '2', '9', '3', '0', '3', '1', '3', '2', '3', '3', '3', '4', '3', '5',
    '3', '6', '3', '7', '3', '8', '3', '9', '4', '0', '4', '1', '4', '2', '4', '3', '4', '4',
    '4', '5', '4', '6', '4', '7', '4', '8', '4', '9', '5', '0', '5', '1', '5', '2', '5', '3',
    '5', '4', '5', '5', '5', '6', '5', '7', '5', '8', '5', '9', '6', '0', '6', '1', '6', '2',
    '6', '3', '6', '4', '6', '5', '6', '6', '6', '7', '6', '8', '6', '9', '7', '0', '7', '1',
    '7', '2', '7', '3', '7', '4', '7', '5', '7', '6', '7', '7', '7', '8', '7', '9', '8', '0',
    '8', '1', '8', '2', '8', '3', '8', '4', '8', '5', '8', '6', '8', '7', '8', '8', '8', '9',
    '9', '0', '9', '1', '9', '2', '9', '3', '9', '4', '9', '5', '9', '6', '9', '7', '9', '8',
    '9', '9'};

static const uint64_t k_pow10[20] = {1ull,
                                     10ull,
                                     100ull,
                                     1000ull,
                                     10000ull,
                                     100000ull,
                                     1000000ull,
                                     10000000ull,
                                     100000000ull,
                                     1000000000ull,
                                     10000000000ull,
                                     100000000000ull,
                                     1000000000000ull,
                                     10000000000000ull,
                                     100000000000000ull,
                                     1000000000000000ull,
                                     10000000000000000ull,
                                     100000000000000000ull,
                                     1000000000000000000ull,
                                     10000000000000000000ull};

/* Decimal digits of f >= 1: from its bit length (log10 2 ~ 1233 / 4096), then one
 * comparison. */
static int count_digits(uint64_t f) {
  const int t = ((64 - __builtin_clzll(f)) * 1233) >> 12;
  return t + (f >= k_pow10[t]);
}

/* Exactly 8 digits of v < 10^8, two at a time in 32-bit arithmetic. */
static void put8(char *p, uint32_t v) {
  const uint32_t hi = v / 10000, lo = v % 10000;
  memcpy(p, k_digits2 + 2 * (hi / 100), 2);
  memcpy(p + 2, k_digits2 + 2 * (hi % 100), 2);
  memcpy(p + 4, k_digits2 + 2 * (lo / 100), 2);
  memcpy(p + 6, k_digits2 + 2 * (lo % 100), 2);
}

/* The last k (1..8) of the 8 digits of v < 10^8 into out[0..k-1]. */
static void put_last(char *out, uint32_t v, int k) {
  char tmp[8];
  put8(tmp, v);
  memcpy(out, tmp + 8 - k, (size_t)k);
}

/* The n (1..17) decimal digits of f into out[0..n-1], in 8-digit groups of 32-bit
 * arithmetic. */
static void put_digits(char *out, uint64_t f, int n) {
  if (n <= 8) {
    put_last(out, (uint32_t)f, n);
    return;
  }
  const uint64_t hi = f / 100000000u;
  put8(out + n - 8, (uint32_t)(f - hi * 100000000u));
  if (n <= 16) {
    put_last(out, (uint32_t)hi, n - 8);
  } else { /* 17 digits: hi < 10^9 */
    out[0] = (char)('0' + hi / 100000000u);
    put8(out + 1, (uint32_t)(hi % 100000000u));
  }
}

/* f 10^e as text in the manner of printf's %g: positional when the decimal exponent x of
 * the leading digit is in [-4, 17), else d.ddde+XX (two exponent digits at least); no
 * trailing zeros. The digits are written once, in place, and moved by one for the
 * decimal point. */
static int to_chars(char *buf, int neg, uint64_t f, int e) {
  char *p = buf;
  if (neg) *p++ = '-';
  if (f % 10 == 0) /* rare: the shorter candidate or a small integer */
    while (f % 10 == 0 && f) {
      f /= 10;
      ++e;
    }
  const int n = count_digits(f);
  const int x = e + n - 1;
  if (x >= -4 && x < 17) {
    if (x >= n - 1) { /* an integer: digits, then zeros */
      put_digits(p, f, n);
      p += n;
      memset(p, '0', (size_t)(x - n + 1));
      p += x - n + 1;
    } else if (x >= 0) { /* ddd.ddd */
      put_digits(p + 1, f, n);
      memmove(p, p + 1, (size_t)x + 1);
      p[x + 1] = '.';
      p += n + 1;
    } else { /* 0.000ddd */
      const int z = -x - 1;
      p[0] = '0';
      p[1] = '.';
      memset(p + 2, '0', (size_t)z);
      put_digits(p + 2 + z, f, n);
      p += 2 + z + n;
    }
  } else {
    put_digits(p + 1, f, n);
    p[0] = p[1];
    if (n > 1) {
      p[1] = '.';
      p += n + 1;
    } else {
      p += 1;
    }
    *p++ = 'e';
    int ax = x;
    if (ax < 0) {
      *p++ = '-';
      ax = -ax;
    } else {
      *p++ = '+';
    }
    if (ax >= 100) {
      *p++ = (char)('0' + ax / 100);
      ax %= 100;
    }
    memcpy(p, k_digits2 + 2 * ax, 2);
    p += 2;
  }
  *p = '\0';
  return (int)(p - buf);
}

int hs_format_double(double v, char *buf) {
  uint64_t bits;
  memcpy(&bits, &v, sizeof bits);
  const int neg = (int)(bits >> 63);
  const uint64_t t = bits & ((1ull << 52) - 1);
  const int bq = (int)((bits >> 52) & 0x7ff);
  if (bq == 0x7ff) {
    const char *s = t ? "nan" : neg ? "-inf" : "inf";
    size_t n = strlen(s);
    memcpy(buf, s, n + 1);
    return (int)n;
  }
  if (bq == 0 && t == 0) {
    if (neg) memcpy(buf, "-0", 3);
    else memcpy(buf, "0", 2);
    return neg ? 2 : 1;
  }
  if (!atomic_load_explicit(&g_ready, memory_order_acquire)) pthread_once(&g_once, build_table);
  if (!g_table_ok) return snprintf(buf, HS_FORMAT_DOUBLE_MAX, "%.17g", v);
  uint64_t f;
  int e;
  if (bq != 0) {
    const int mq = 1075 - bq; /* -q */
    const uint64_t c = (1ull << 52) | t;
    if (mq > 0 && mq < 53 && ((c >> mq) << mq) == c) { /* an integer below 2^53 */
      f = c >> mq;
      e = 0;
    } else {
      to_decimal(-mq, c, 0, &f, &e);
    }
  } else if (t < 3) {
    /* the two smallest subnormals: scaled by 10 so that the method's precision bounds
     * hold (the paper's C_TINY), the exponent corrected by dk = -1 */
    to_decimal(Q_MIN, 10 * t, -1, &f, &e);
  } else {
    to_decimal(Q_MIN, t, 0, &f, &e);
  }
  return to_chars(buf, neg, f, e);
}
