/* Iterative learning control of a repeated cycle: Q-filtered update with a phase-lead
 * learning gain. See ilc.h. */
#include "hscara/ilc.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

struct hs_ilc {
  hs_ilc_params p;
  int nch;
  long n;
  double h;
  long lead_n[2];       /* m per channel (the first's beyond 2), samples */
  int filter;           /* 1 if Q is applied */
  double b[3], a[3];    /* Butterworth section: b0..b2, 1, a1, a2 */
  double *u;            /* nch x n corrections */
  double *e;            /* nch x n errors of the running cycle */
  unsigned char *have;  /* n: 1 where e was recorded this cycle */
  double *w;            /* n, work */
  /* counters (the loop's memory with the tables) */
  int iter;
  int conv_from;        /* first update from which on all changes were below tolerance */
  double last_change, last_error;
};

void hs_ilc_params_default(hs_ilc_params *p) {
  p->enabled = 0;
  /* the deboning loop (docs/control.md, "Learning the cycle"): joint 1 under the LQG
   * designed at the period, joint 2's PD loop slow (-10 dB from 3 to 20 Hz). Joint 1's
   * gain is the largest the linearised loop's analysis shows monotone at 0.04 s of lead
   * (rho 0.67 at 3.7 Hz; 0.7 gives 1.9 at 3.4 Hz although a simulated cycle still
   * converged, faster, with it) */
  p->gain[0] = 0.4;
  p->gain[1] = 1.5;
  p->lead[0] = 0.04;
  p->lead[1] = 0.02;
  p->q_cutoff = 18.0;
  p->tolerance = 1e-4; /* 0.05 mm at 0.5 m: half the cut goal, above the camera noise's share */
}

int hs_ilc_params_check(const hs_ilc_params *p, double h, hs_error *err) {
  for (int j = 0; j < 2; ++j) {
    if (!(isfinite(p->gain[j]) && p->gain[j] > 0.0 && p->gain[j] <= 10.0))
      return hs_error_set(err, HS_EINVAL, "control.ilc.gain = %g (joint %d): must be in "
                          "(0, 10]", p->gain[j], j + 1);
    if (!(isfinite(p->lead[j]) && p->lead[j] >= 0.0 && p->lead[j] <= 1.0))
      return hs_error_set(err, HS_EINVAL, "control.ilc.lead_s = %g s (joint %d): must be in "
                          "[0, 1] s", p->lead[j], j + 1);
  }
  if (!(isfinite(p->q_cutoff) && p->q_cutoff >= 0.0 && (p->q_cutoff == 0.0 || p->q_cutoff < 0.5 / h)))
    return hs_error_set(err, HS_EINVAL, "control.ilc.q_cutoff_Hz = %g Hz: must be 0 (no "
                        "filter) or in (0, %g) Hz, below the Nyquist frequency of the "
                        "controller period %g s", p->q_cutoff, 0.5 / h, h);
  if (!(isfinite(p->tolerance) && p->tolerance > 0.0))
    return hs_error_set(err, HS_EINVAL, "control.ilc.tolerance_rad = %g rad: must be > 0",
                        p->tolerance);
  return HS_OK;
}

/* Second-order Butterworth low-pass at fc (Hz), bilinear transform with prewarping. */
static void butter2(double fc, double h, double b[3], double a[3]) {
  const double k = tan(HS_PI * fc * h), k2 = k * k, r2 = sqrt(2.0);
  const double d = 1.0 + r2 * k + k2;
  b[0] = k2 / d;
  b[1] = 2.0 * k2 / d;
  b[2] = k2 / d;
  a[0] = 1.0;
  a[1] = 2.0 * (k2 - 1.0) / d;
  a[2] = (1.0 - r2 * k + k2) / d;
}

int hs_ilc_create(const hs_ilc_params *p, int nch, long n, double h, hs_ilc **out,
                  hs_error *err) {
  *out = NULL;
  int rc = hs_ilc_params_check(p, h, err);
  if (rc) return rc;
  if (nch < 1 || n < 2 || n > 100000000L)
    return hs_error_set(err, HS_EINVAL, "control.ilc: %ld samples per cycle of %d channels: "
                        "need 2 .. 1e8", n, nch);
  hs_ilc *c = calloc(1, sizeof *c);
  if (!c) return hs_error_set(err, HS_ENOMEM, "control.ilc: cannot allocate");
  c->p = *p;
  c->nch = nch;
  c->n = n;
  c->h = h;
  for (int j = 0; j < 2; ++j) c->lead_n[j] = (long)floor(p->lead[j] / h + 0.5);
  c->filter = p->q_cutoff > 0.0;
  if (c->filter) butter2(p->q_cutoff, h, c->b, c->a);
  const size_t nn = (size_t)n * (size_t)nch;
  c->u = calloc(nn, sizeof *c->u);
  c->e = calloc(nn, sizeof *c->e);
  c->have = calloc((size_t)n, 1);
  c->w = calloc((size_t)n, sizeof *c->w);
  if (!c->u || !c->e || !c->have || !c->w) {
    hs_ilc_free(&c);
    return hs_error_set(err, HS_ENOMEM, "control.ilc: cannot allocate %ld x %d tables", n,
                        nch);
  }
  *out = c;
  return HS_OK;
}

void hs_ilc_free(hs_ilc **cp) {
  if (!cp || !*cp) return;
  hs_ilc *c = *cp;
  free(c->u);
  free(c->e);
  free(c->have);
  free(c->w);
  free(c);
  *cp = NULL;
}

void hs_ilc_reset(hs_ilc *c) {
  const size_t nn = (size_t)c->n * (size_t)c->nch;
  memset(c->u, 0, nn * sizeof *c->u);
  memset(c->e, 0, nn * sizeof *c->e);
  memset(c->have, 0, (size_t)c->n);
  c->iter = 0;
  c->conv_from = 0;
  c->last_change = c->last_error = 0.0;
}

long hs_ilc_samples(const hs_ilc *c) { return c->n; }

void hs_ilc_record(hs_ilc *c, long idx, const double *e) {
  if (idx < 0 || idx >= c->n) return;
  for (int ch = 0; ch < c->nch; ++ch) c->e[(size_t)ch * (size_t)c->n + (size_t)idx] = e[ch];
  c->have[idx] = 1;
}

/* Samples not recorded: linear between recorded neighbours, held beyond the ends. */
static void fill_gaps(const unsigned char *have, long n, double *e) {
  long prev = -1;
  for (long i = 0; i < n; ++i) {
    if (!have[i]) continue;
    if (prev < 0) {
      for (long j = 0; j < i; ++j) e[j] = e[i];
    } else if (i > prev + 1) {
      const double d = (e[i] - e[prev]) / (double)(i - prev);
      for (long j = prev + 1; j < i; ++j) e[j] = e[prev] + d * (double)(j - prev);
    }
    prev = i;
  }
  for (long j = prev + 1; j < n; ++j) e[j] = e[prev];
}

/* One pass of the section over x[0..n) in the direction dir (+1, -1), in place, from the
 * steady state of the first sample it meets. */
static void pass(const double b[3], const double a[3], double *x, long n, int dir) {
  const long i0 = dir > 0 ? 0 : n - 1;
  const double x0 = x[i0];
  double z2 = (b[2] - a[2]) * x0, z1 = (b[1] - a[1]) * x0 + z2;
  for (long k = 0; k < n; ++k) {
    const long i = dir > 0 ? k : n - 1 - k;
    const double xi = x[i];
    const double y = b[0] * xi + z1;
    z1 = b[1] * xi - a[1] * y + z2;
    z2 = b[2] * xi - a[2] * y;
    x[i] = y;
  }
}

void hs_ilc_update(hs_ilc *c) {
  long recorded = 0;
  for (long i = 0; i < c->n; ++i) recorded += c->have[i];
  if (!recorded) return;
  double dsum = 0.0, esum = 0.0;
  const long n = c->n;
  for (int ch = 0; ch < c->nch; ++ch) {
    const int k = ch < 2 ? ch : 0;
    const long m = c->lead_n[k];
    const double g = c->p.gain[k];
    double *u = c->u + (size_t)ch * (size_t)n, *e = c->e + (size_t)ch * (size_t)n;
    fill_gaps(c->have, n, e);
    for (long i = 0; i < n; ++i) {
      const long j = i + m < n ? i + m : n - 1;
      c->w[i] = u[i] + g * e[j];
      esum += e[i] * e[i];
    }
    if (c->filter) {
      pass(c->b, c->a, c->w, n, +1);
      pass(c->b, c->a, c->w, n, -1);
    }
    for (long i = 0; i < n; ++i) {
      const double d = c->w[i] - u[i];
      dsum += d * d;
      u[i] = c->w[i];
    }
    memset(e, 0, (size_t)n * sizeof *e);
  }
  memset(c->have, 0, (size_t)n);
  const double cnt = (double)n * (double)c->nch;
  c->last_change = sqrt(dsum / cnt);
  c->last_error = sqrt(esum / cnt);
  ++c->iter;
  if (c->last_change < c->p.tolerance) {
    if (!c->conv_from) c->conv_from = c->iter;
  } else {
    c->conv_from = 0;
  }
}

double hs_ilc_correction(const hs_ilc *c, int ch, long idx) {
  if (idx < 0 || idx >= c->n || ch < 0 || ch >= c->nch) return 0.0;
  return c->u[(size_t)ch * (size_t)c->n + (size_t)idx];
}

int hs_ilc_iterations(const hs_ilc *c) { return c->iter; }
double hs_ilc_last_change(const hs_ilc *c) { return c->last_change; }
double hs_ilc_last_error(const hs_ilc *c) { return c->last_error; }
int hs_ilc_converged_at(const hs_ilc *c) { return c->conv_from; }

double hs_ilc_q_gain(const hs_ilc_params *p, double h, double f) {
  if (!(p->q_cutoff > 0.0)) return 1.0;
  double b[3], a[3];
  butter2(p->q_cutoff, h, b, a);
  const double w = 2.0 * HS_PI * f * h;
  /* H(e^{jw}) = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2) */
  const double nr = b[0] + b[1] * cos(w) + b[2] * cos(2.0 * w);
  const double ni = -b[1] * sin(w) - b[2] * sin(2.0 * w);
  const double dr = 1.0 + a[1] * cos(w) + a[2] * cos(2.0 * w);
  const double di = -a[1] * sin(w) - a[2] * sin(2.0 * w);
  return (nr * nr + ni * ni) / (dr * dr + di * di); /* |H|^2: forward and backward */
}

double hs_ilc_factor(const hs_ilc_params *p, int ch, double h, double f, double p_re,
                     double p_im) {
  const int k = ch >= 0 && ch < 2 ? ch : 0;
  const double m = floor(p->lead[k] / h + 0.5);
  const double ph = 2.0 * HS_PI * f * h * m; /* L = gamma e^{j w m h} */
  const double lr = p->gain[k] * cos(ph), li = p->gain[k] * sin(ph);
  const double r = 1.0 - (lr * p_re - li * p_im), i = -(lr * p_im + li * p_re);
  return hs_ilc_q_gain(p, h, f) * hypot(r, i);
}

struct ilc_counters {
  int iter, conv_from;
  double last_change, last_error;
};

size_t hs_ilc_mem_size(const hs_ilc *c) {
  const size_t nn = (size_t)c->n * (size_t)c->nch;
  return 2u * nn * sizeof(double) + (size_t)c->n + sizeof(struct ilc_counters);
}

void hs_ilc_mem_save(const hs_ilc *c, void *buf) {
  char *b = buf;
  const size_t nn = (size_t)c->n * (size_t)c->nch;
  memcpy(b, c->u, nn * sizeof(double));
  b += nn * sizeof(double);
  memcpy(b, c->e, nn * sizeof(double));
  b += nn * sizeof(double);
  memcpy(b, c->have, (size_t)c->n);
  b += c->n;
  struct ilc_counters k = {c->iter, c->conv_from, c->last_change, c->last_error};
  memcpy(b, &k, sizeof k);
}

void hs_ilc_mem_restore(hs_ilc *c, const void *buf) {
  const char *b = buf;
  const size_t nn = (size_t)c->n * (size_t)c->nch;
  memcpy(c->u, b, nn * sizeof(double));
  b += nn * sizeof(double);
  memcpy(c->e, b, nn * sizeof(double));
  b += nn * sizeof(double);
  memcpy(c->have, b, (size_t)c->n);
  b += c->n;
  struct ilc_counters k;
  memcpy(&k, b, sizeof k);
  c->iter = k.iter;
  c->conv_from = k.conv_from;
  c->last_change = k.last_change;
  c->last_error = k.last_error;
}
