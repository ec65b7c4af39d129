/* Learning the repeated cycle (issue 18 item 3): iterative learning control converges on a
 * linear plant at the rate its frequency-domain analysis predicts; the online payload
 * estimate recovers a payload the controller was not told; the cycle's payload schedule
 * reaches the plant the integrator sees, and a malformed one is refused naming its key. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "hscara/hscara.h"
#include "testutil.h"

/* ---- a linear plant: y = P (r + u), a discrete second-order lag of unit DC gain ---- */
typedef struct lin2 {
  double a1, a2, b1;
} lin2;

static lin2 lin2_make(double fn, double zeta, double h) {
  const double wn = 2.0 * HS_PI * fn, r = exp(-zeta * wn * h), th = wn * h * sqrt(1.0 - zeta * zeta);
  lin2 p = {2.0 * r * cos(th), -r * r, 0.0};
  p.b1 = 1.0 - p.a1 - p.a2;
  return p;
}

/* P(e^{jwh}) = b1 z^-1 / (1 - a1 z^-1 - a2 z^-2), computed here independently of ilc.c */
static void lin2_freq(const lin2 *p, double f, double h, double *re, double *im) {
  const double w = 2.0 * HS_PI * f * h;
  const double nr = p->b1 * cos(w), ni = -p->b1 * sin(w);
  const double dr = 1.0 - p->a1 * cos(w) - p->a2 * cos(2.0 * w);
  const double di = p->a1 * sin(w) + p->a2 * sin(2.0 * w);
  const double d2 = dr * dr + di * di;
  *re = (nr * dr + ni * di) / d2;
  *im = (ni * dr - nr * di) / d2;
}

static void lin2_run(const lin2 *p, const double *in, long n, double *y) {
  double y1 = 0.0, y2 = 0.0, u1 = 0.0;
  for (long i = 0; i < n; ++i) {
    const double v = p->a1 * y1 + p->a2 * y2 + p->b1 * u1;
    y[i] = v;
    y2 = y1;
    y1 = v;
    u1 = in[i];
  }
}

static double norm2(const double *a, long n) {
  double s = 0.0;
  for (long i = 0; i < n; ++i) s += a[i] * a[i];
  return sqrt(s);
}

/* Runs iters cycles of the learning on the plant with reference r; ratio[k] is
 * ||d_{k+1}|| / ||d_k||, d_k the error (q = 0: the limit is 0) or its change per cycle.
 * taps: the inverse filter's FIR (NULL for the gain filter). */
static void learn_linear_fir(const hs_ilc_params *ip, const double *taps, const lin2 *pl,
                             double h, const double *r, long n, int iters, int use_change,
                             double *ratio) {
  hs_ilc *c = NULL;
  hs_error err = {0};
  assert_int_equal(hs_ilc_create(ip, 1, n, h, &c, &err), HS_OK);
  if (taps) assert_int_equal(hs_ilc_set_fir(c, 0, taps, &err), HS_OK);
  double *in = malloc(sizeof(double) * (size_t)n), *y = malloc(sizeof(double) * (size_t)n);
  double *e = malloc(sizeof(double) * (size_t)n), *ep = calloc((size_t)n, sizeof(double));
  double *d = malloc(sizeof(double) * (size_t)n);
  assert_non_null(in);
  assert_non_null(y);
  assert_non_null(e);
  assert_non_null(ep);
  assert_non_null(d);
  double prev = -1.0;
  for (int k = 0; k <= iters; ++k) {
    for (long i = 0; i < n; ++i) in[i] = r[i] + hs_ilc_correction(c, 0, i);
    lin2_run(pl, in, n, y);
    for (long i = 0; i < n; ++i) {
      e[i] = r[i] - y[i];
      d[i] = use_change ? e[i] - ep[i] : e[i];
      ep[i] = e[i];
      hs_ilc_record(c, i, &e[i]);
    }
    hs_ilc_update(c);
    const double nd = norm2(d, n);
    if (k >= 1 + use_change && prev > 0.0) ratio[k - 1 - use_change] = nd / prev;
    if (k >= use_change) prev = nd;
  }
  free(in);
  free(y);
  free(e);
  free(ep);
  free(d);
  hs_ilc_free(&c);
}

static void learn_linear(const hs_ilc_params *ip, const lin2 *pl, double h, const double *r,
                         long n, int iters, int use_change, double *ratio) {
  learn_linear_fir(ip, NULL, pl, h, r, n, iters, use_change, ratio);
}

/* a Hann-windowed sine at f0 over n samples: its content is within ~2/T of f0 */
static double *windowed_sine(long n, double h, double f0) {
  double *r = malloc(sizeof(double) * (size_t)n);
  assert_non_null(r);
  for (long i = 0; i < n; ++i) {
    const double w = 0.5 - 0.5 * cos(2.0 * HS_PI * (double)i / (double)(n - 1));
    r[i] = 1e-3 * w * sin(2.0 * HS_PI * f0 * (double)i * h);
  }
  return r;
}

static void test_ilc_rate_matches_analysis(void **state) {
  (void)state;
  const double h = 1e-3;
  const long n = 4001; /* 4 s */
  const lin2 pl = lin2_make(4.0, 0.6, h);
  hs_ilc_params ip;
  hs_ilc_params_default(&ip);
  ip.enabled = 1;
  ip.gain[0] = 0.6;
  ip.lead[0] = 0.02;
  const double fs[2] = {1.0, 3.0};
  for (int pass = 0; pass < 2; ++pass) {
    ip.q_cutoff = pass ? 8.0 : 0.0;
    for (int fi = 0; fi < 2; ++fi) {
      double *r = windowed_sine(n, h, fs[fi]);
      double re, im;
      lin2_freq(&pl, fs[fi], h, &re, &im);
      /* the predicted factor at f0, from the analysis (|Q (1 - L P)|) ... */
      const double pred = hs_ilc_factor(&ip, 0, h, fs[fi], re, im);
      /* ... and in closed form here: L = gamma e^{j w m h}, Q = |H_bw2|^2 */
      const double ph = 2.0 * HS_PI * fs[fi] * 20.0 * h;
      const double cr = 1.0 - ip.gain[0] * (cos(ph) * re - sin(ph) * im);
      const double ci = -ip.gain[0] * (cos(ph) * im + sin(ph) * re);
      double qg = 1.0;
      if (pass) { /* Butterworth order 2: |H|^2 = 1 / (1 + (tan(pi f h)/tan(pi fc h))^4) */
        const double x = tan(HS_PI * fs[fi] * h) / tan(HS_PI * ip.q_cutoff * h);
        qg = 1.0 / (1.0 + x * x * x * x);
      }
      assert_true(fabs(pred - qg * hypot(cr, ci)) < 1e-9);
      assert_true(pred < 1.0);
      enum { IT = 6 };
      double ratio[IT];
      learn_linear(&ip, &pl, h, r, n, IT + pass, pass, ratio);
      for (int k = 0; k < IT; ++k) {
        printf("  q %g Hz, f0 %g Hz: cycle %d ratio %.4f, predicted %.4f\n", ip.q_cutoff,
               fs[fi], k + 1, ratio[k], pred);
        assert_true(fabs(ratio[k] - pred) < 0.03 * pred + 0.01);
      }
      free(r);
    }
  }
}

/* The bound: over all frequencies, rho = sup |Q (1 - L P)| < 1 holds every cycle for a
 * broadband error (a step-like reference), and the error converges. */
static void test_ilc_monotone_bound(void **state) {
  (void)state;
  const double h = 1e-3;
  const long n = 3001;
  const lin2 pl = lin2_make(4.0, 0.6, h);
  hs_ilc_params ip;
  hs_ilc_params_default(&ip);
  ip.enabled = 1;
  ip.gain[0] = 0.6;
  ip.lead[0] = 0.02;
  ip.q_cutoff = 8.0;
  double rho = 0.0;
  for (int k = 0; k < 2000; ++k) {
    const double f = 0.01 + (0.5 / h - 0.01) * k / 1999.0;
    double re, im;
    lin2_freq(&pl, f, h, &re, &im);
    rho = fmax(rho, hs_ilc_factor(&ip, 0, h, f, re, im));
  }
  printf("  rho = %.4f\n", rho);
  assert_true(rho < 1.0);
  double *r = malloc(sizeof(double) * (size_t)n);
  assert_non_null(r);
  for (long i = 0; i < n; ++i) { /* a smooth rest-to-rest move and back */
    const double s = (double)i / (double)(n - 1);
    r[i] = 0.01 * pow(sin(HS_PI * s), 4.0);
  }
  enum { IT = 12 };
  double ratio[IT];
  learn_linear(&ip, &pl, h, r, n, IT + 1, 1, ratio);
  for (int k = 0; k < IT; ++k) assert_true(ratio[k] <= rho * 1.01);
  free(r);
}

/* ---- the model-inverse filter (control.ilc.filter = inverse) ---- */

/* A model of the plant: a second-order lag (fn, zeta) with a gain error and a delay of d
 * samples, P_hat = k z^-d lin2(fn, zeta). */
typedef struct model2 {
  lin2 l;
  double k;
  int d;
} model2;

static void model2_freq(const model2 *m, double f, double h, double *re, double *im) {
  double r, i;
  lin2_freq(&m->l, f, h, &r, &i);
  const double w = -2.0 * HS_PI * f * h * m->d;
  *re = m->k * (r * cos(w) - i * sin(w));
  *im = m->k * (r * sin(w) + i * cos(w));
}

/* On a linear plant the inverse filter's measured per-cycle ratio equals
 * |Q (1 - gamma P / P_hat)| at the error's frequency, computed here in closed form from the
 * plant's and the model's responses: with the exact model (Q |1 - gamma|), with a model
 * wrong in gain (+30 %), natural frequency, damping and delay (phase error within 90 deg:
 * still monotone) and with one whose phase error passes 90 deg (the error grows at the
 * predicted rate: Harte, Hatonen & Owens 2005's condition is sharp). */
static void test_ilc_inverse_rate_matches_analysis(void **state) {
  (void)state;
  const double h = 1e-3;
  const long n = 4001;
  const lin2 pl = lin2_make(4.0, 0.6, h);
  hs_ilc_params ip;
  hs_ilc_params_default(&ip);
  ip.enabled = 1;
  ip.filter = HS_ILC_FILTER_INVERSE;
  ip.inv_grid = h; /* the grid is the table */
  ip.inv_cutoff = 10.0;
  ip.inv_gain[0] = 0.8;
  ip.inv_decay = 0.0; /* a constant gamma: the ratio is the same every cycle */
  const model2 models[3] = {
      {lin2_make(4.0, 0.6, h), 1.0, 0},   /* exact */
      {lin2_make(5.0, 0.4, h), 1.3, 15},  /* wrong gain, dynamics, 15 ms delay */
      {lin2_make(4.0, 0.6, h), 1.0, 110}, /* 110 ms of delay: > 90 deg at 3 Hz */
  };
  enum { NH = HS_ILC_NF / 2 };
  static double re[NH + 1], im[NH + 1];
  const long M = hs_ilc_inverse_half(&ip, h);
  double *taps = malloc(sizeof(double) * (size_t)(2 * M + 1));
  assert_non_null(taps);
  const double fs[2] = {1.0, 3.0};
  for (int mi = 0; mi < 3; ++mi) {
    for (int i = 0; i <= NH; ++i) model2_freq(&models[mi], (double)i / (HS_ILC_NF * h), h, &re[i], &im[i]);
    hs_ilc_inverse_design(&ip, 0, h, re, im, taps);
    for (int fi = 0; fi < 2; ++fi) {
      if (mi == 2 && fi == 0) continue; /* 40 deg at 1 Hz: nothing new */
      double pr, pim, mr, mim;
      lin2_freq(&pl, fs[fi], h, &pr, &pim);
      model2_freq(&models[mi], fs[fi], h, &mr, &mim);
      /* P / P_hat, and the factor Q |1 - gamma P / P_hat| */
      const double d2 = mr * mr + mim * mim;
      const double qr = (pr * mr + pim * mim) / d2, qi = (pim * mr - pr * mim) / d2;
      const double x = tan(HS_PI * fs[fi] * h) / tan(HS_PI * ip.inv_cutoff * h);
      const double qg = 1.0 / (1.0 + x * x * x * x);
      const double pred = qg * hypot(1.0 - ip.inv_gain[0] * qr, -ip.inv_gain[0] * qi);
      printf("  model %d, f0 %g Hz: P/P_hat = %.3f at %+.1f deg, predicted %.4f\n", mi,
             fs[fi], hypot(qr, qi), atan2(qi, qr) * 180.0 / HS_PI, pred);
      if (mi < 2) assert_true(pred < 1.0);
      else assert_true(pred > 1.0);
      enum { IT = 5 };
      double ratio[IT];
      double *r = windowed_sine(n, h, fs[fi]);
      learn_linear_fir(&ip, taps, &pl, h, r, n, IT + 1, 1, ratio);
      for (int k = 0; k < IT; ++k) {
        printf("    cycle %d ratio %.4f\n", k + 1, ratio[k]);
        assert_true(fabs(ratio[k] - pred) < 0.03 * pred + 0.01);
      }
      free(r);
    }
  }
  free(taps);
}

/* ---- the inverse filter's gain schedule (control.ilc.inverse.decay) ---- */

/* a reproducible standard normal stream (xorshift64*, Box-Muller) */
static double gauss(unsigned long long *st) {
  double u[2];
  for (int k = 0; k < 2; ++k) {
    *st ^= *st >> 12;
    *st ^= *st << 25;
    *st ^= *st >> 27;
    u[k] = ((double)((*st * 2685821657736338717ULL) >> 11) + 0.5) / 9007199254740992.0;
  }
  return sqrt(-2.0 * log(u[0])) * cos(2.0 * HS_PI * u[1]);
}

/* The learning on the linear plant with the exact model, a repeating error (the windowed
 * sine r through 1 - P) and one that does not repeat: each cycle a new Hann-windowed sum of
 * sines at 1 .. 5 Hz with Gaussian amplitudes (well inside Q's 25 Hz band) added to the
 * measured error. ems[k]: the error's mean square at cycle k + 1 over R realisations and the
 * cycle; *s2: the mean square of the non-repeating error itself (its sigma^2, measured). */
static void learn_noisy(const hs_ilc_params *ip, const lin2 *pl, double h, long n, int R,
                        int cycles, double *ems, double *s2) {
  enum { NH = HS_ILC_NF / 2, NS = 9 };
  static double re[NH + 1], im[NH + 1];
  for (int i = 0; i <= NH; ++i) lin2_freq(pl, (double)i / (HS_ILC_NF * h), h, &re[i], &im[i]);
  const long M = hs_ilc_inverse_half(ip, h);
  double *taps = malloc(sizeof(double) * (size_t)(2 * M + 1));
  double *r = windowed_sine(n, h, 1.0);
  double *in = malloc(sizeof(double) * (size_t)n), *y = malloc(sizeof(double) * (size_t)n);
  double *win = malloc(sizeof(double) * (size_t)n);
  assert_non_null(taps);
  assert_non_null(in);
  assert_non_null(y);
  assert_non_null(win);
  hs_ilc_inverse_design(ip, 0, h, re, im, taps);
  for (long i = 0; i < n; ++i) win[i] = 0.5 - 0.5 * cos(2.0 * HS_PI * (double)i / (double)(n - 1));
  unsigned long long st = 0x9e3779b97f4a7c15ULL;
  double ws = 0.0;
  for (int k = 0; k < cycles; ++k) ems[k] = 0.0;
  for (int rz = 0; rz < R; ++rz) {
    hs_ilc *c = NULL;
    hs_error err = {0};
    assert_int_equal(hs_ilc_create(ip, 1, n, h, &c, &err), HS_OK);
    assert_int_equal(hs_ilc_set_fir(c, 0, taps, &err), HS_OK);
    for (int k = 0; k < cycles; ++k) {
      double a[NS], b[NS];
      for (int m = 0; m < NS; ++m) {
        a[m] = 1e-3 * gauss(&st);
        b[m] = 1e-3 * gauss(&st);
      }
      for (long i = 0; i < n; ++i) in[i] = r[i] + hs_ilc_correction(c, 0, i);
      lin2_run(pl, in, n, y);
      for (long i = 0; i < n; ++i) {
        double w = 0.0;
        for (int m = 0; m < NS; ++m) {
          const double ph = 2.0 * HS_PI * (1.0 + 0.5 * m) * (double)i * h;
          w += a[m] * cos(ph) + b[m] * sin(ph);
        }
        w *= win[i];
        ws += w * w;
        const double e = r[i] - y[i] + w;
        ems[k] += e * e;
        hs_ilc_record(c, i, &e);
      }
      hs_ilc_update(c);
    }
    hs_ilc_free(&c);
  }
  for (int k = 0; k < cycles; ++k) ems[k] /= (double)R * (double)n;
  *s2 = ws / ((double)R * (double)n * (double)cycles);
  free(taps);
  free(r);
  free(in);
  free(y);
  free(win);
}

/* A decreasing learning gain averages out an error that does not repeat where a constant
 * one passes it on (issue 18, the underlapped valves' row of docs/control.md sec. 8): with the exact model the error's mean square at cycle k + 1 is
 * sigma^2 (1 + v_{k+1}), v_{k+1} = (1 - g_k)^2 v_k + g_k^2, v_1 = 0, g_k the gain of the
 * update after cycle k (stochastic-approximation ILC, Saab 2001; Butcher, Karimi &
 * Longchamp 2008): for a constant gamma the steady value is 2 / (2 - gamma) sigma^2 (2 for
 * gamma 1, 4/3 for 0.5); for gamma_k = gamma (s + (1 - s) / (1 + d (k - K))) beyond K it
 * tends to sigma^2 with s = 0 (gamma 1, d 1: 1 + 1 / (k - K) at cycle k + 1), to
 * 2 / (2 - s gamma) sigma^2 with s > 0. The schedule here is written
 * from its definition (docs/control.md sec. 8), not taken from ilc.c. */
static void test_ilc_inverse_decay_variance(void **state) {
  (void)state;
  const double h = 2e-3;
  const long n = 501;
  const lin2 pl = lin2_make(4.0, 0.6, h);
  enum { R = 40, CY = 30, NC = 4 };
  struct {
    double gamma, d;
    int K;
    double floor;
  } cases[NC] = {{1.0, 0.0, 0, 0.0}, {0.5, 0.0, 0, 0.0}, {1.0, 1.0, 2, 0.0}, {1.0, 1.0, 2, 0.5}};
  double steady[NC];
  for (int ci = 0; ci < NC; ++ci) {
    hs_ilc_params ip;
    hs_ilc_params_default(&ip);
    ip.enabled = 1;
    ip.filter = HS_ILC_FILTER_INVERSE;
    ip.inv_grid = h;
    ip.inv_cutoff = 25.0;
    ip.inv_gain[0] = cases[ci].gamma;
    ip.inv_decay = cases[ci].d;
    ip.inv_decay_from = cases[ci].K;
    ip.inv_decay_floor = cases[ci].floor;
    double ems[CY], s2;
    learn_noisy(&ip, &pl, h, n, R, CY, ems, &s2);
    /* the closed form over the cycles */
    double v = 0.0, pred[CY];
    for (int k = 0; k < CY; ++k) {
      pred[k] = 1.0 + v;
      const int upd = k + 1;
      const double fl = cases[ci].floor;
      const double g = cases[ci].gamma *
                       (upd <= cases[ci].K || cases[ci].d == 0.0
                            ? 1.0 : fl + (1.0 - fl) / (1.0 + cases[ci].d * (upd - cases[ci].K)));
      v = (1.0 - g) * (1.0 - g) * v + g * g;
    }
    printf("  gamma %.1f, decay %.0f from %d to %.2f (sigma %.3g mrad):", cases[ci].gamma,
           cases[ci].d, cases[ci].K, cases[ci].floor, sqrt(s2) * 1e3);
    /* blocks of cycles from the eighth on (the repeating part learnt: 0.5^7 of it left) */
    static const int blk[4][2] = {{7, 11}, {11, 17}, {17, 23}, {23, 30}};
    for (int b = 0; b < 4; ++b) {
      double m = 0.0, pm = 0.0;
      for (int k = blk[b][0]; k < blk[b][1]; ++k) {
        m += ems[k] / s2;
        pm += pred[k];
      }
      m /= blk[b][1] - blk[b][0];
      pm /= blk[b][1] - blk[b][0];
      printf(" cycles %d-%d %.3f (closed form %.3f)", blk[b][0] + 1, blk[b][1], m, pm);
      assert_true(fabs(m - pm) < 0.08 * pm);
      if (b == 3) steady[ci] = m;
    }
    printf("\n");
  }
  /* the constant gains' 2 / (2 - gamma), the decreasing gain below both, and the one that
   * keeps half of gamma between (it tends to 2 / (2 - 0.5)) */
  assert_true(fabs(steady[0] - 2.0) < 0.16);
  assert_true(fabs(steady[1] - 4.0 / 3.0) < 0.11);
  assert_true(steady[2] < 1.12 && steady[2] < steady[1] - 0.15);
  assert_true(steady[3] > steady[2] && steady[3] < steady[0] - 0.5);
}

/* ---- the deboning loop ---- */
static void deboning(hs_experiment_params *p, int cycles) {
  assert_int_equal(hs_experiment_preset("deboning", p), HS_OK);
  p->traj.cycle.count = cycles;
  p->solver.duration = p->traj.start_time + cycles * 0.6 + 0.05;
}

/* The analysis of the shipped defaults on the linearised deboning loop predicts monotone
 * convergence (rho < 1 for both joints). */
static void test_ilc_deboning_analysis(void **state) {
  (void)state;
  hs_experiment_params p;
  deboning(&p, 2);
  p.control.ilc.enabled = 1;
  hs_loop_ilc_analysis a;
  hs_error err = {0};
  int rc = hs_loop_ilc_analyse(&p, 0.32, &a, &err);
  if (rc) printf("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  for (int j = 0; j < 2; ++j) {
    printf("  joint %d: rho %.4f at %.3g Hz, %.4f at 0.05 Hz\n", j + 1, a.rho[j], a.f_rho[j],
           a.rate_low[j]);
    assert_true(a.rho[j] > 0.0 && a.rho[j] < 1.0);
  }
  /* a closed loop that tracks its reference has unit gain at low frequency, so the slow
   * error's factor is 1 - gamma (0.6 for joint 1's 0.4); the linearised loop once counted
   * joint 1's offset twice (P_11 = 2, factor 0.2) where a run's correction moves it by 1 */
  assert_true(fabs(a.rate_low[0] - (1.0 - p.control.ilc.gain[0])) < 0.02);
}

/* The inverse filter designed on the controller's (nominal) model of the deboning loop is
 * monotone (rho < 1 on both joints) against the nominal plant and against each deviated
 * plant's own linearisation (the controller's belief pinned at nominal); the
 * gain-with-lead filter at the same loop for comparison. */
static void test_ilc_inverse_deboning_analysis(void **state) {
  (void)state;
  hs_experiment_params p;
  deboning(&p, 2);
  p.control.ilc.enabled = 1;
  p.control.ilc.filter = HS_ILC_FILTER_INVERSE;
  static const char *const devs[][2] = {
      {"none", NULL},
      {"payload +20 %", "plant.arm.payload_mass_kg=6"},
      {"column G -10 %", "plant.column.shear_modulus_Pa=7.29e10"},
      {"unknown 200 N cut", "traj.cycle.cut_force_N=200"},
      {"valves' flow -10 %", "plant.valve1.rated_flow_m3_s=0.000285"},
      {"underlap 2 %", "plant.valve1.underlap=0.02"},
  };
  for (size_t d = 0; d < sizeof devs / sizeof devs[0]; ++d) {
    hs_experiment_params q = p;
    hs_error err = {0};
    if (devs[d][1]) {
      assert_int_equal(hs_param_set(&q, devs[d][1], &err), HS_OK);
      if (strstr(devs[d][1], "valve1.")) { /* both valves */
        char s2[96];
        snprintf(s2, sizeof s2, "plant.valve2.%s", devs[d][1] + strlen("plant.valve1."));
        assert_int_equal(hs_param_set(&q, s2, &err), HS_OK);
      }
      q.control.model.plant = p.plant; /* the controller keeps the nominal model */
      q.control.model.cut_force = p.traj.cycle.cut_force;
    }
    hs_loop_ilc_analysis a;
    int rc = hs_loop_ilc_analyse(&q, 0.32, &a, &err);
    if (rc) printf("%s\n", err.msg);
    assert_int_equal(rc, HS_OK);
    printf("  %-20s rho %.3f at %.3g Hz, %.3f at %.3g Hz; coupled %.3f at %.3g Hz; "
           "|P12/P11| %.3f |P21/P22| %.3f\n", devs[d][0], a.rho[0], a.f_rho[0], a.rho[1],
           a.f_rho[1], a.rho_coupled, a.f_rho_coupled, a.coupling[0], a.coupling[1]);
    for (int j = 0; j < 2; ++j) assert_true(a.rho[j] > 0.0 && a.rho[j] < 1.0);
    assert_true(a.rho_coupled < 1.0);
    if (d == 0) /* the exact model: Q |1 - gamma| at low frequency */
      for (int j = 0; j < 2; ++j)
        assert_true(fabs(a.rate_low[j] - fabs(1.0 - p.control.ilc.inv_gain[j])) < 0.02 + 0.05);
  }
}

/* ---- RLS: a payload the controller does not know, recovered from a planned move ---- */
static void rls_case(int rigid, double payload) {
  hs_experiment_params p;
  deboning(&p, 2);
  if (rigid) { /* the estimator's own equations: both joints' */
    p.plant.column.model = HS_COLUMN_RIGID;
    p.control.motion.damping.enabled = 0;
  }
  p.plant.arm.payload_mass = payload;            /* the part is heavier or lighter ... */
  p.control.model.plant.arm.payload_mass = 5.0;  /* ... than the controller believes */
  p.control.rls.enabled = 1;
  hs_experiment *e = NULL;
  hs_error err = {0};
  int rc = hs_experiment_create(&p, &e, &err);
  if (rc) printf("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  assert_int_equal(hs_experiment_run(e, &err), HS_OK);
  hs_loop_learn_info info;
  assert_int_equal(hs_experiment_learn_info(e, &info), 0);
  printf("  %s support: payload estimate %.4f kg (plant %g kg, belief 5 kg), %ld updates\n",
         rigid ? "rigid" : "compliant", info.payload_estimate, payload, info.rls_updates);
  assert_true(info.rls);
  assert_true(info.rls_updates > 1000);
  assert_true(fabs(info.payload_estimate - payload) < 0.02 * payload);
  hs_experiment_free(&e);
}

static void test_rls_recovers_payload(void **state) {
  (void)state;
  rls_case(1, 6.5);
  rls_case(0, 6.0); /* the deboning cell as it is: twisting column, LQG damping */
  rls_case(0, 4.0);
}

/* ---- the payload schedule ---- */
static char g_dir[160];

static int setup(void **state) {
  (void)state;
  return hs_test_scratch_make(g_dir, sizeof g_dir, "ilc");
}
static int teardown(void **state) {
  (void)state;
  return hs_test_scratch_remove(g_dir);
}

static void write_text(const char *path, const char *text) {
  hs_test_write_file(path, text, strlen(text));
}

static void test_payload_schedule_per_cycle(void **state) {
  (void)state;
  char path[200];
  snprintf(path, sizeof path, "%s/payload.csv", g_dir);
  /* cycle k starts at 0.02 + 0.6 k s: cycles 0..4 start at 0.02, 0.62, 1.22, 1.82, 2.42;
   * the held value at each start: 5, 7, 7, 3, 3 kg */
  write_text(path, "t_s,payload_mass_kg\n0,5\n0.62,7\n1.5,3\n");
  const double want[5] = {5.0, 7.0, 7.0, 3.0, 3.0};
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("deboning-pd", &p), HS_OK);
  snprintf(p.traj.cycle.payload_file, sizeof p.traj.cycle.payload_file, "%s", path);
  hs_loop *L = NULL;
  hs_error err = {0};
  int rc = hs_loop_create(&p, HS_LOOP_SCENARIO, &L, &err);
  if (rc) printf("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  const hs_model *m = hs_loop_model(L);
  double *x = calloc((size_t)m->nx, sizeof(double));
  assert_non_null(x);
  hs_loop_initial_state(L, x);
  const hs_arm_params *ap = &m->arm.p;
  for (int k = 0; k < 5; ++k) {
    double u[2] = {0.0, 0.0};
    const double t = 0.02 + 0.6 * k + 0.3;
    assert_int_equal(hs_loop_sample(L, t, x, u), 0);
    assert_true(m->arm.p.payload_mass == want[k]);
    /* body 2 (link 2, rotor 2, end effector, payload), arm.h */
    const double m2 = ap->link_mass[1] + ap->rotor_mass[1] + ap->ee_mass + want[k];
    assert_true(fabs(m->arm.body_mass[2] - m2) < 1e-12);
    /* the controller is not told */
    assert_true(hs_loop_belief(L)->arm.p.payload_mass == 5.0);
  }
  free(x);
  hs_loop_free(&L);

  /* the integrator sees it: the run with the schedule equals the run at 5 kg until the
   * second cycle starts, and differs after */
  hs_experiment *e1 = NULL, *e0 = NULL;
  assert_int_equal(hs_experiment_create(&p, &e1, &err), HS_OK);
  p.traj.cycle.payload_file[0] = '\0';
  assert_int_equal(hs_experiment_create(&p, &e0, &err), HS_OK);
  assert_int_equal(hs_experiment_run(e1, &err), HS_OK);
  assert_int_equal(hs_experiment_run(e0, &err), HS_OK);
  const hs_record *r1 = hs_experiment_record(e1), *r0 = hs_experiment_record(e0);
  assert_int_equal(r1->nrow, r0->nrow);
  int same_before = 1, differ_after = 0;
  for (long i = 0; i < r1->nrow; ++i) {
    const double *a = r1->data + i * r1->ncol, *b = r0->data + i * r0->ncol;
    const int eq = memcmp(a, b, sizeof(double) * (size_t)r1->ncol) == 0;
    if (a[HS_REC_T] <= 0.62 - 1e-9 && !eq) same_before = 0;
    if (a[HS_REC_T] > 0.7 && a[HS_REC_T] < 1.2 && !eq) differ_after = 1;
  }
  assert_true(same_before);
  assert_true(differ_after);
  hs_experiment_free(&e1);
  hs_experiment_free(&e0);
}

static void expect_refused(const hs_experiment_params *p, const char *frag1, const char *frag2) {
  hs_loop *L = NULL;
  hs_error err = {0};
  int rc = hs_loop_create(p, HS_LOOP_SCENARIO, &L, &err);
  assert_int_not_equal(rc, HS_OK);
  assert_null(L);
  printf("  refused: %s\n", err.msg);
  assert_non_null(strstr(err.msg, frag1));
  if (frag2) assert_non_null(strstr(err.msg, frag2));
}

static void test_payload_schedule_refused(void **state) {
  (void)state;
  char path[200];
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("deboning-pd", &p), HS_OK);
  snprintf(path, sizeof path, "%s/neg.csv", g_dir);
  write_text(path, "t_s,payload_mass_kg\n0,5\n1,-2\n");
  snprintf(p.traj.cycle.payload_file, sizeof p.traj.cycle.payload_file, "%s", path);
  expect_refused(&p, "traj.cycle.payload_file", "-2 kg");
  snprintf(path, sizeof path, "%s/text.csv", g_dir);
  write_text(path, "t_s,payload_mass_kg\n0,5\n1,heavy\n");
  snprintf(p.traj.cycle.payload_file, sizeof p.traj.cycle.payload_file, "%s", path);
  expect_refused(&p, "traj.cycle.payload_file", "heavy");
  snprintf(path, sizeof path, "%s/cols.csv", g_dir);
  write_text(path, "t_s,payload_mass_kg\n0,5,1\n");
  snprintf(p.traj.cycle.payload_file, sizeof p.traj.cycle.payload_file, "%s", path);
  expect_refused(&p, "traj.cycle.payload_file", NULL);
  snprintf(p.traj.cycle.payload_file, sizeof p.traj.cycle.payload_file, "%s/absent.csv", g_dir);
  expect_refused(&p, "traj.cycle.payload_file", NULL);
  /* not a cycle */
  hs_experiment_params q;
  assert_int_equal(hs_experiment_preset("line-optimal", &q), HS_OK);
  snprintf(q.traj.cycle.payload_file, sizeof q.traj.cycle.payload_file, "%s", path);
  expect_refused(&q, "traj.cycle.payload_file", "cycle");
  /* the learning's keys */
  assert_int_equal(hs_experiment_preset("deboning", &q), HS_OK);
  q.control.ilc.enabled = 1;
  q.control.ilc.q_cutoff = 1e6;
  expect_refused(&q, "control.ilc.q_cutoff_Hz", NULL);
  q.control.ilc.q_cutoff = 18.0;
  q.control.ilc.filter = HS_ILC_FILTER_INVERSE;
  q.control.ilc.inv_cutoff = 300.0; /* above a quarter of the 1 ms grid's rate */
  expect_refused(&q, "control.ilc.inverse.cutoff_Hz", "300");
  q.control.ilc.inv_cutoff = 25.0;
  q.control.ilc.inv_gain[1] = 2.5;
  expect_refused(&q, "control.ilc.inverse.gamma", "joint 2");
  assert_int_equal(hs_experiment_preset("deboning-pd", &q), HS_OK);
  q.control.rls.enabled = 1;
  expect_refused(&q, "control.rls.enabled", "feed-forward");
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_ilc_rate_matches_analysis),
      cmocka_unit_test(test_ilc_monotone_bound),
      cmocka_unit_test(test_ilc_deboning_analysis),
      cmocka_unit_test(test_ilc_inverse_rate_matches_analysis),
      cmocka_unit_test(test_ilc_inverse_decay_variance),
      cmocka_unit_test(test_ilc_inverse_deboning_analysis),
      cmocka_unit_test(test_rls_recovers_payload),
      cmocka_unit_test(test_payload_schedule_per_cycle),
      cmocka_unit_test(test_payload_schedule_refused),
  };
  return cmocka_run_group_tests(tests, setup, teardown);
}
