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
  /* the inverse filter (p.filter = HS_ILC_FILTER_INVERSE): the learning grid */
  long r, nl, M;        /* grid ratio, grid samples, FIR taps either side */
  double hl;            /* s, grid period r h */
  double bq[3], aq[3];  /* Q's Butterworth section at hl */
  double *fir;          /* nch x nch x (2M + 1): Q gamma P_hat^-1, from channel j's error
                           (fir + (i nch + j)(2M + 1)) to channel i's correction */
  double *ul;           /* nch x nl: the correction on the grid (the learning's state) */
  double *el, *vl;      /* nch x nl, nl: work */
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
  p->filter = HS_ILC_FILTER_GAIN;
  /* joint 1 a little above one cycle's share (the unknown cut's error is joint 1's: 200 N
   * within 0.1 mm from cycle 5), joint 2 below it (at 1 and above the underlapped valves'
   * wandering error is passed on in full: docs/control.md sec. 8) */
  p->inv_gain[0] = 1.2;
  p->inv_gain[1] = 0.8;
  p->inv_cutoff = 25.0;
  p->inv_grid = 1e-3;
  p->inv_at = 0.0;
  /* the schedule: four cycles at the full gamma (the repeating error learnt: every
   * single-deviation row within 0.1 mm by cycle 5), then gamma (0.25 + 0.75 / (1 + 0.5 j))
   * at the j-th update beyond: the error that does not repeat (the underlapped valves') is
   * averaged out instead of passed on, and a quarter of gamma is kept for what drifts */
  p->inv_decay = 0.5;
  p->inv_decay_from = 4;
  p->inv_decay_floor = 0.25;
}

double hs_ilc_gain_schedule(const hs_ilc_params *p, int k) {
  if (!(p->inv_decay > 0.0) || k <= p->inv_decay_from) return 1.0;
  const double f = p->inv_decay_floor;
  return f + (1.0 - f) / (1.0 + p->inv_decay * (double)(k - p->inv_decay_from));
}

long hs_ilc_grid_ratio(const hs_ilc_params *p, double h) {
  const double r = floor(p->inv_grid / h + 0.5);
  return r < 1.0 ? 1 : (long)r;
}

long hs_ilc_inverse_half(const hs_ilc_params *p, double hl) {
  (void)p;
  const double m = floor(0.4 / hl + 0.5); /* +-0.4 s: the inverse's impulse response */
  return m < 8.0 ? 8 : (m > HS_ILC_NF / 2 - 1 ? HS_ILC_NF / 2 - 1 : (long)m);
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
  if (p->filter != HS_ILC_FILTER_GAIN && p->filter != HS_ILC_FILTER_INVERSE)
    return hs_error_set(err, HS_EINVAL, "control.ilc.filter = %d: must be gain or inverse",
                        p->filter);
  if (p->filter != HS_ILC_FILTER_INVERSE) return HS_OK;
  for (int j = 0; j < 2; ++j)
    if (!(isfinite(p->inv_gain[j]) && p->inv_gain[j] > 0.0 && p->inv_gain[j] <= 2.0))
      return hs_error_set(err, HS_EINVAL, "control.ilc.inverse.gamma = %g (joint %d): must "
                          "be in (0, 2]", p->inv_gain[j], j + 1);
  if (!(isfinite(p->inv_grid) && p->inv_grid > 0.0 && p->inv_grid <= 0.05))
    return hs_error_set(err, HS_EINVAL, "control.ilc.inverse.grid_s = %g s: must be in "
                        "(0, 0.05] s", p->inv_grid);
  const double hl = (double)hs_ilc_grid_ratio(p, h) * h;
  if (!(isfinite(p->inv_cutoff) && p->inv_cutoff > 0.0 && p->inv_cutoff < 0.25 / hl))
    return hs_error_set(err, HS_EINVAL, "control.ilc.inverse.cutoff_Hz = %g Hz: must be in "
                        "(0, %g) Hz, below a quarter of the learning grid's rate (grid %g s)",
                        p->inv_cutoff, 0.25 / hl, hl);
  if (!(isfinite(p->inv_at) && p->inv_at >= 0.0))
    return hs_error_set(err, HS_EINVAL, "control.ilc.inverse.at_s = %g s: must be >= 0",
                        p->inv_at);
  if (!(isfinite(p->inv_decay) && p->inv_decay >= 0.0 && p->inv_decay <= 100.0))
    return hs_error_set(err, HS_EINVAL, "control.ilc.inverse.decay = %g: must be in [0, 100] "
                        "(0: a constant gamma)", p->inv_decay);
  if (!(p->inv_decay_from >= 0 && p->inv_decay_from <= 100000))
    return hs_error_set(err, HS_EINVAL, "control.ilc.inverse.decay_from = %d cycles: must be "
                        "in [0, 100000]", p->inv_decay_from);
  if (!(isfinite(p->inv_decay_floor) && p->inv_decay_floor >= 0.0 && p->inv_decay_floor <= 1.0))
    return hs_error_set(err, HS_EINVAL, "control.ilc.inverse.decay_floor = %g: must be in "
                        "[0, 1] (the share of gamma the schedule tends to)", p->inv_decay_floor);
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
  int ok = c->u && c->e && c->have && c->w;
  if (ok && p->filter == HS_ILC_FILTER_INVERSE) {
    c->r = hs_ilc_grid_ratio(p, h);
    c->hl = (double)c->r * h;
    c->nl = (n - 1 + c->r - 1) / c->r + 1; /* grid points i r, the last at n - 1 */
    c->M = hs_ilc_inverse_half(p, c->hl);
    butter2(p->inv_cutoff, c->hl, c->bq, c->aq);
    c->fir = calloc((size_t)nch * (size_t)nch * (size_t)(2 * c->M + 1), sizeof *c->fir);
    c->ul = calloc((size_t)nch * (size_t)c->nl, sizeof *c->ul);
    c->el = calloc((size_t)c->nl * (size_t)nch, sizeof *c->el);
    c->vl = calloc((size_t)c->nl, sizeof *c->vl);
    ok = c->fir && c->ul && c->el && c->vl;
  }
  if (!ok) {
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
  free(c->fir);
  free(c->ul);
  free(c->el);
  free(c->vl);
  free(c);
  *cp = NULL;
}

void hs_ilc_reset(hs_ilc *c) {
  const size_t nn = (size_t)c->n * (size_t)c->nch;
  memset(c->u, 0, nn * sizeof *c->u);
  memset(c->e, 0, nn * sizeof *c->e);
  memset(c->have, 0, (size_t)c->n);
  if (c->ul) memset(c->ul, 0, (size_t)c->nl * (size_t)c->nch * sizeof *c->ul);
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

/* grid point i's sample in the table */
static long grid_pos(const hs_ilc *c, long i) {
  const long j = i * c->r;
  return j < c->n ? j : c->n - 1;
}

/* The inverse filter's error on the grid: channel ch's e averaged over r samples about
 * each grid point (zero phase). */
static void inverse_decimate(hs_ilc *c, int ch, const double *e) {
  const long n = c->n, nl = c->nl, half = c->r / 2;
  double *el = c->el + (size_t)ch * (size_t)nl;
  for (long i = 0; i < nl; ++i) {
    const long j0 = grid_pos(c, i) - half, j1 = grid_pos(c, i) + half;
    double s = 0.0;
    long cnt = 0;
    for (long j = j0 < 0 ? 0 : j0; j <= j1 && j < n; ++j, ++cnt) s += e[j];
    el[i] = s / (double)cnt;
  }
}

/* The inverse filter's update of channel ch on the grid, its result interpolated into w:
 * ul = Q(ul) + sum_j F_ch,j el_j, F = Q gamma P_hat^-1 the FIRs, the errors beyond the
 * cycle's ends held. */
static void inverse_update(hs_ilc *c, int ch, double s_k) {
  const long n = c->n, nl = c->nl, M = c->M;
  for (long i = 0; i < nl; ++i) c->vl[i] = 0.0;
  for (int jc = 0; jc < c->nch; ++jc) {
    const double *w = c->fir + (size_t)(ch * c->nch + jc) * (size_t)(2 * M + 1);
    const double *el = c->el + (size_t)jc * (size_t)nl;
    for (long i = 0; i < nl; ++i) {
      double s = 0.0;
      for (long k = -M; k <= M; ++k) {
        long j = i - k;
        j = j < 0 ? 0 : (j >= nl ? nl - 1 : j);
        s += w[M + k] * el[j];
      }
      c->vl[i] += s;
    }
  }
  double *ul = c->ul + (size_t)ch * (size_t)nl;
  if (s_k != 1.0) memcpy(c->w, ul, (size_t)nl * sizeof *ul); /* nl <= n */
  pass(c->bq, c->aq, ul, nl, +1);
  pass(c->bq, c->aq, ul, nl, -1);
  if (s_k == 1.0) {
    for (long i = 0; i < nl; ++i) ul[i] += c->vl[i];
  } else {
    /* the scheduled step: u + s (Q u + F e - u). Q's leak is scaled with the learning
     * (a smaller gain against Q's full leak would move the limit: the learnt correction
     * above a few Hz would drain away as the gain decreases), so the schedule changes the
     * rate and the noise passed on, not the limit */
    for (long i = 0; i < nl; ++i) ul[i] = c->w[i] + s_k * (ul[i] + c->vl[i] - c->w[i]);
  }
  /* linear interpolation onto the table */
  for (long i = 0; i + 1 < nl; ++i) {
    const long j0 = grid_pos(c, i), j1 = grid_pos(c, i + 1);
    for (long j = j0; j < j1; ++j)
      c->w[j] = ul[i] + (ul[i + 1] - ul[i]) * (double)(j - j0) / (double)(j1 - j0);
  }
  c->w[n - 1] = ul[nl - 1];
}

void hs_ilc_update(hs_ilc *c) {
  long recorded = 0;
  for (long i = 0; i < c->n; ++i) recorded += c->have[i];
  if (!recorded) return;
  double dsum = 0.0, esum = 0.0;
  const long n = c->n;
  const int inverse = c->p.filter == HS_ILC_FILTER_INVERSE;
  if (inverse) /* every channel's error first: the filter couples them */
    for (int ch = 0; ch < c->nch; ++ch) {
      double *e = c->e + (size_t)ch * (size_t)n;
      fill_gaps(c->have, n, e);
      inverse_decimate(c, ch, e);
    }
  for (int ch = 0; ch < c->nch; ++ch) {
    const int k = ch < 2 ? ch : 0;
    const long m = c->lead_n[k];
    const double g = c->p.gain[k];
    double *u = c->u + (size_t)ch * (size_t)n, *e = c->e + (size_t)ch * (size_t)n;
    if (!inverse) fill_gaps(c->have, n, e);
    for (long i = 0; i < n; ++i) esum += e[i] * e[i];
    if (inverse) {
      inverse_update(c, ch, hs_ilc_gain_schedule(&c->p, c->iter + 1));
    } else {
      for (long i = 0; i < n; ++i) {
        const long j = i + m < n ? i + m : n - 1;
        c->w[i] = u[i] + g * e[j];
      }
    }
    if (c->filter && !inverse) {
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

/* taps[0 .. 2M] of the real FIR whose response at f_i = i / (NF hl) is wr + j wi */
static void taps_of(const double *wr, const double *wi, long M, double *taps) {
  enum { NF = HS_ILC_NF, NH = HS_ILC_NF / 2 };
  const double taper0 = 0.75 * (double)M; /* Tukey taper over the outer quarter */
  for (long k = -M; k <= M; ++k) {
    double s = wr[0] + wr[NH] * ((k & 1) ? -1.0 : 1.0);
    for (int i = 1; i < NH; ++i) {
      const double ph = 2.0 * HS_PI * (double)i * (double)k / NF;
      s += 2.0 * (wr[i] * cos(ph) - wi[i] * sin(ph));
    }
    double win = 1.0;
    const double ak = fabs((double)k);
    if (ak > taper0) win = 0.5 * (1.0 + cos(HS_PI * (ak - taper0) / ((double)M - taper0)));
    taps[M + k] = win * s / NF;
  }
}

#define EPS2 1e-6 /* |P_hat|^2 (or |det P_hat|^2) below which the inverse is regularised */

void hs_ilc_inverse_design(const hs_ilc_params *p, int ch, double hl, const double *re,
                           const double *im, double *taps) {
  const int k0 = ch >= 0 && ch < 2 ? ch : 0;
  enum { NH = HS_ILC_NF / 2 };
  const double g = p->inv_gain[k0];
  const hs_ilc_params qp = {.q_cutoff = p->inv_cutoff};
  double wr[NH + 1], wi[NH + 1];
  for (int i = 0; i <= NH; ++i) {
    const double q = hs_ilc_q_gain(&qp, hl, (double)i / (HS_ILC_NF * hl));
    const double d = re[i] * re[i] + im[i] * im[i];
    const double s = q * g / (d > EPS2 ? d : EPS2);
    wr[i] = s * re[i]; /* W = Q gamma conj(P_hat) / |P_hat|^2 */
    wi[i] = -s * im[i];
  }
  wi[0] = wi[NH] = 0.0; /* a real filter */
  taps_of(wr, wi, hs_ilc_inverse_half(p, hl), taps);
}

void hs_ilc_inverse_design2(const hs_ilc_params *p, double hl, double *const re[4],
                            double *const im[4], double *taps[4]) {
  enum { NH = HS_ILC_NF / 2 };
  const hs_ilc_params qp = {.q_cutoff = p->inv_cutoff};
  static const int adj[4] = {3, 1, 2, 0}; /* inv = adj / det: [P22, -P12; -P21, P11] */
  static const double sgn[4] = {1.0, -1.0, -1.0, 1.0};
  double wr[NH + 1], wi[NH + 1];
  for (int e = 0; e < 4; ++e) {
    const double g = p->inv_gain[e / 2]; /* row i: channel i's gamma */
    for (int i = 0; i <= NH; ++i) {
      const double q = hs_ilc_q_gain(&qp, hl, (double)i / (HS_ILC_NF * hl));
      const double dr = re[0][i] * re[3][i] - im[0][i] * im[3][i] -
                        (re[1][i] * re[2][i] - im[1][i] * im[2][i]);
      const double di = re[0][i] * im[3][i] + im[0][i] * re[3][i] -
                        (re[1][i] * im[2][i] + im[1][i] * re[2][i]);
      const double d = dr * dr + di * di, s = q * g / (d > EPS2 ? d : EPS2);
      const double ar = sgn[e] * re[adj[e]][i], ai = sgn[e] * im[adj[e]][i];
      /* W = Q gamma adj conj(det) / |det|^2 */
      wr[i] = s * (ar * dr + ai * di);
      wi[i] = s * (ai * dr - ar * di);
    }
    wi[0] = wi[NH] = 0.0;
    taps_of(wr, wi, hs_ilc_inverse_half(p, hl), taps[e]);
  }
}

int hs_ilc_set_fir2(hs_ilc *c, int i, int j, const double *taps, hs_error *err) {
  if (c->p.filter != HS_ILC_FILTER_INVERSE || i < 0 || i >= c->nch || j < 0 || j >= c->nch)
    return hs_error_set(err, HS_EINVAL, "control.ilc: no FIR from channel %d to %d (filter "
                        "%s, %d channels)", j, i,
                        c->p.filter == HS_ILC_FILTER_INVERSE ? "inverse" : "gain", c->nch);
  memcpy(c->fir + (size_t)(i * c->nch + j) * (size_t)(2 * c->M + 1), taps,
         (size_t)(2 * c->M + 1) * sizeof *taps);
  return HS_OK;
}

int hs_ilc_set_fir(hs_ilc *c, int ch, const double *taps, hs_error *err) {
  return hs_ilc_set_fir2(c, ch, ch, taps, err);
}

double hs_ilc_grid_period(const hs_ilc *c) {
  return c->p.filter == HS_ILC_FILTER_INVERSE ? c->hl : c->h;
}

double hs_ilc_q_gain_of(const hs_ilc *c, double f) {
  if (c->p.filter != HS_ILC_FILTER_INVERSE) return hs_ilc_q_gain(&c->p, c->h, f);
  return hs_ilc_q_gain(&(hs_ilc_params){.q_cutoff = c->p.inv_cutoff}, c->hl, f);
}

void hs_ilc_fir_at2(const hs_ilc *c, int i, int j, double f, double *re, double *im) {
  const long M = c->M;
  i = i >= 0 && i < c->nch ? i : 0;
  j = j >= 0 && j < c->nch ? j : 0;
  const double *w = c->fir + (size_t)(i * c->nch + j) * (size_t)(2 * M + 1);
  double fr = 0.0, fi = 0.0; /* F(f) = sum_k w_k e^{-j w k hl} */
  for (long k = -M; k <= M; ++k) {
    const double ph = 2.0 * HS_PI * f * c->hl * (double)k;
    fr += w[M + k] * cos(ph);
    fi -= w[M + k] * sin(ph);
  }
  /* the grid's averaging (over r samples of h) and linear interpolation (~ sinc^2) */
  double g = 1.0;
  if (c->r > 1) {
    const long half = c->r / 2;
    double b = 1.0;
    for (long k = 1; k <= half; ++k) b += 2.0 * cos(2.0 * HS_PI * f * c->h * (double)k);
    const double x = HS_PI * f * c->hl, si = x > 1e-12 ? sin(x) / x : 1.0;
    g = b / (double)(2 * half + 1) * si * si;
  }
  *re = g * fr;
  *im = g * fi;
}

void hs_ilc_fir_at(const hs_ilc *c, int ch, double f, double *re, double *im) {
  hs_ilc_fir_at2(c, ch, ch, f, re, im);
}

double hs_ilc_factor_of(const hs_ilc *c, int ch, double f, double p_re, double p_im) {
  if (c->p.filter != HS_ILC_FILTER_INVERSE) return hs_ilc_factor(&c->p, ch, c->h, f, p_re, p_im);
  double fr, fi;
  hs_ilc_fir_at(c, ch, f, &fr, &fi);
  /* Q (1 - L P) = Q - F P */
  const double r = hs_ilc_q_gain_of(c, f) - (fr * p_re - fi * p_im), i = -(fr * p_im + fi * p_re);
  return hypot(r, i);
}

struct ilc_counters {
  int iter, conv_from;
  double last_change, last_error;
};

size_t hs_ilc_mem_size(const hs_ilc *c) {
  const size_t nn = (size_t)c->n * (size_t)c->nch;
  const size_t nl = c->ul ? (size_t)c->nl * (size_t)c->nch : 0;
  return (2u * nn + nl) * sizeof(double) + (size_t)c->n + sizeof(struct ilc_counters);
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
  if (c->ul) {
    memcpy(b, c->ul, (size_t)c->nl * (size_t)c->nch * sizeof(double));
    b += (size_t)c->nl * (size_t)c->nch * sizeof(double);
  }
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
  if (c->ul) {
    memcpy(c->ul, b, (size_t)c->nl * (size_t)c->nch * sizeof(double));
    b += (size_t)c->nl * (size_t)c->nch * sizeof(double);
  }
  struct ilc_counters k;
  memcpy(&k, b, sizeof k);
  c->iter = k.iter;
  c->conv_from = k.conv_from;
  c->last_change = k.last_change;
  c->last_error = k.last_error;
}
