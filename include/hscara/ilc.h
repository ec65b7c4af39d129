/* hscara ilc: iterative learning control of a repeated cycle (control.ilc.*).
 *
 * A task that repeats with period P (the deboning cycle: 0.6 s) leaves nearly the same
 * tracking error in every cycle; the loop's feedback cannot remove a repeating error it
 * only sees after the fact, but the next cycle can be corrected ahead of time. Per channel
 * (joint) a correction table u over one period at the controller's sample period h
 * (N = round(P / h) + 1 samples) is updated at each cycle's end from the error e_k of the
 * cycle just run (Arimoto, Kawamura & Miyazaki, "Bettering operation of robots by
 * learning", J. Robotic Systems 1(2), 1984), with the robust Q-filtered law of Bristow,
 * Tharayil & Alleyne ("A survey of iterative learning control", IEEE Control Systems
 * 26(3), 2006, eq. (9)) and Norrlof & Gunnarsson ("Time and frequency domain convergence
 * properties in iterative learning control", Int. J. Control 75(14), 2002):
 *
 *     u_{k+1}[n] = Q( u_k[n] + gamma e_k[n + m] ),     m = round(lead_s / h),
 * (gamma and m per channel),
 *
 * L(z) = gamma z^m a learning gain with a phase lead of m samples (non-causal in the
 * cycle's time, causal over iterations: the whole of e_k is known at the update), and Q a
 * zero-phase low-pass: a second-order Butterworth section (bilinear transform, cutoff
 * q_cutoff_Hz prewarped) run forward then backward over the table, |Q(e^{jwh})| =
 * |H(e^{jwh})|^2, no phase. Each pass starts from the steady state of its first sample,
 * so a constant table passes unchanged.
 *
 * Convergence (Norrlof & Gunnarsson 2002, Bristow et al. 2006 sec. "Stability"): with the
 * loop from the correction to the measured error linear, P(z), the iteration
 * u_{k+1} = Q (1 - L P) u_k + Q L r is a contraction, and the error converges
 * monotonically in the 2-norm of long cycles, if
 *
 *     rho = sup_w |Q(e^{jwh}) (1 - L(e^{jwh}) P(e^{jwh}))| < 1;
 *
 * the change of the correction from one cycle to the next then shrinks by at least rho per
 * cycle, and a component at frequency w by exactly |Q (1 - L P)| at w
 * (hs_ilc_factor). The limit is not zero where Q < 1: the error left has no content the
 * filter passes, e_inf = (1 - P (1 - Q (1 - L P))^{-1} Q L) r.
 *
 * The model-inverse filter (filter = HS_ILC_FILTER_INVERSE, control.ilc.filter: inverse;
 * Bristow et al. 2006, sec. "Plant inversion"; Harte, Hatonen & Owens, "Discrete-time
 * inverse model-based iterative learning control: stability, monotonicity and
 * robustness", Int. J. Control 78(8), 2005):
 *
 *     u_{k+1} = Q( u_k + gamma P_hat^{-1} e_k ),
 *
 * P_hat the controller's model of the loop from the correction to the error (its
 * linearisation, hs_loop_ilc_design). The learning runs on a coarser grid of period
 * hl = r h (control.ilc.inverse.grid_s; the error averaged over r samples, zero phase; the
 * correction interpolated linearly back): Q a Butterworth section at hl run forward and
 * backward (cutoff control.ilc.inverse.cutoff_Hz), and Q gamma P_hat^{-1} a non-causal FIR
 * of 2M + 1 taps designed from P_hat's frequency response on NF points
 * (hs_ilc_inverse_design). Against the true loop P a component at f shrinks per cycle by
 *
 *     |Q (1 - gamma P / P_hat)|,
 *
 * < 1 wherever Q passes if the model's relative error P / P_hat has a phase within
 * +-90 deg and gamma |P / P_hat| < 2 cos(phase) (the robust monotonicity condition).
 *
 * Memory: hs_ilc_create allocates the tables; record, update and lookup allocate nothing
 * and do no I/O. */
#ifndef HSCARA_ILC_H
#define HSCARA_ILC_H

#include <stddef.h>

#include "hscara/common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum hs_ilc_filter {
  HS_ILC_FILTER_GAIN = 0,   /* gamma z^m, the gain with a lead (default) */
  HS_ILC_FILTER_INVERSE = 1 /* gamma P_hat^-1 of the controller's linearised loop */
} hs_ilc_filter;

typedef struct hs_ilc_params {
  int enabled;         /* 0 (default): no learning */
  int filter;          /* hs_ilc_filter (gain) */
  double gain[2];      /* -, gamma per channel (joint): share of the error learnt per cycle
                          (0.4, 1.5: the deboning loop, docs/control.md) */
  double lead[2];      /* s, phase lead of the learning per channel: the error m h later is
                          used (0.04, 0.02) */
  double q_cutoff;     /* Hz, cutoff of the zero-phase Q filter; 0 = no filter (Q = 1) (18) */
  double tolerance;    /* rad, a cycle whose RMS correction change is below this counts as
                          converged (hs_ilc_converged_at; 1e-4) */
  /* the inverse filter's own (control.ilc.inverse.*) */
  double inv_gain[2];  /* -, gamma per channel (1.2, 1) */
  double inv_cutoff;   /* Hz, its Q's cutoff (25) */
  double inv_grid;     /* s, the learning grid's period hl, a multiple of h (1e-3) */
  double inv_at;       /* s, time of the run at which the model's loop is linearised;
                          0 = half-way through the first cycle (0) */
  /* its gain schedule (control.ilc.inverse.decay, .decay_from): gamma_k = gamma s_k at the
   * update after cycle k (1-based), s_k = 1 for k <= K, s_inf + (1 - s_inf) / (1 + d (k - K))
   * beyond (hs_ilc_gain_schedule) */
  double inv_decay;    /* -, d >= 0; 0 = constant gamma */
  int inv_decay_from;  /* K, updates at the full gamma (the repeating part learnt) */
  double inv_decay_floor; /* -, s_inf in [0, 1]: the share of gamma the schedule tends to */
} hs_ilc_params;

/* The inverse filter's FIR: NF frequency points, M taps either side of the centre */
#define HS_ILC_NF 4096

void hs_ilc_params_default(hs_ilc_params *p);
/* The parameters' checks, messages naming control.ilc.*; h: the sample period (s). */
int hs_ilc_params_check(const hs_ilc_params *p, double h, hs_error *err);

typedef struct hs_ilc hs_ilc; /* opaque */

/* nch channels, n samples per cycle at period h (s). */
int hs_ilc_create(const hs_ilc_params *p, int nch, long n, double h, hs_ilc **out,
                  hs_error *err);
void hs_ilc_free(hs_ilc **c); /* NULL-safe */
/* Corrections and errors to zero, no cycle learnt. */
void hs_ilc_reset(hs_ilc *c);
long hs_ilc_samples(const hs_ilc *c);
/* The error of the running cycle at sample idx (0 <= idx < n; others ignored): e[nch].
 * Samples never recorded in a cycle (a camera slower than the controller) are filled at
 * the update by linear interpolation between their recorded neighbours. */
void hs_ilc_record(hs_ilc *c, long idx, const double *e);
/* End of a cycle: u = Q(u + gamma e(. + m)) on every channel, then the errors cleared.
 * A cycle with no recorded sample leaves u as it is. */
void hs_ilc_update(hs_ilc *c);
/* The correction of channel ch at sample idx (0 outside the table). */
double hs_ilc_correction(const hs_ilc *c, int ch, long idx);
/* Cycles learnt, the RMS of the last update's change of u (over all channels) and of the
 * last cycle's error. */
int hs_ilc_iterations(const hs_ilc *c);
double hs_ilc_last_change(const hs_ilc *c);
double hs_ilc_last_error(const hs_ilc *c);
/* The first cycle (1-based: the update after cycle k) from which on every update changed u
 * by less than tolerance RMS; 0 if none (not converged). */
int hs_ilc_converged_at(const hs_ilc *c);

/* The zero-phase filter's gain |Q(e^{jwh})| at f (Hz). */
double hs_ilc_q_gain(const hs_ilc_params *p, double h, double f);
/* |Q (1 - L P)| at f (Hz) for channel ch (its gain and lead; channels beyond 2 use the
 * first's) and a loop response P = p_re + j p_im there: the factor by which a component at
 * f of the correction's change shrinks per cycle. */
double hs_ilc_factor(const hs_ilc_params *p, int ch, double h, double f, double p_re,
                     double p_im);

/* The inverse filter's gain schedule: s_k, the factor on gamma at update k (1-based: the
 * update after cycle k), 1 for k <= K = inv_decay_from, s_inf + (1 - s_inf) / (1 + d (k - K))
 * beyond (d = inv_decay, s_inf = inv_decay_floor). A decreasing gain (stochastic-approximation ILC: Saab, IEEE TAC 46(6), 2001;
 * Butcher, Karimi & Longchamp, Int. J. Control 81(1), 2008) learns the repeating error
 * (sum of gamma_k infinite) while the error that does not repeat is averaged out instead
 * of passed on: with the exact model, in Q's band, the error's non-repeating variance at
 * cycle k + 1 is sigma^2 + v_{k+1}, v_{k+1} = (1 - gamma_k)^2 v_k + gamma_k^2 sigma^2
 * (sigma^2 the non-repeating error's own variance): 2 / (2 - gamma) sigma^2 for a constant
 * gamma, -> sigma^2 for d > 0 (gamma 1, d 1: the mean of the errors since cycle K). */
double hs_ilc_gain_schedule(const hs_ilc_params *p, int k);

/* The inverse filter (filter = HS_ILC_FILTER_INVERSE). The learning grid of a table at
 * period h: hl = r h with r = max(1, round(inv_grid / h)); M taps either side. */
long hs_ilc_grid_ratio(const hs_ilc_params *p, double h);
long hs_ilc_inverse_half(const hs_ilc_params *p, double hl);
/* The FIR Q gamma P_hat^{-1} of channel ch from P_hat = re + j im at f_i = i / (NF hl),
 * i = 0 .. NF / 2 (a Tikhonov-regularised inverse where |P_hat| < 1e-3): taps[0 .. 2M],
 * the centre at M; (L e)[i] = sum_k taps[M + k] e[i - k]. */
void hs_ilc_inverse_design(const hs_ilc_params *p, int ch, double hl, const double *re,
                           const double *im, double *taps);
/* The coupled design for two channels: W = Q diag(gamma) P_hat^{-1} of the 2 x 2 model
 * P_hat (re[2 i + j], im[2 i + j]: from channel j's correction to channel i's error, at
 * the same frequencies); taps[2 i + j]: the FIR from channel j's error to channel i's
 * correction. */
void hs_ilc_inverse_design2(const hs_ilc_params *p, double hl, double *const re[4],
                            double *const im[4], double *taps[4]);
/* Install a FIR (2M + 1 taps, copied) in an inverse-filter learning: channel ch's own
 * (from its error to its correction), or from channel j's error to channel i's. Not
 * installed: 0 (nothing learnt through it). */
int hs_ilc_set_fir(hs_ilc *c, int ch, const double *taps, hs_error *err);
int hs_ilc_set_fir2(hs_ilc *c, int i, int j, const double *taps, hs_error *err);
/* The learning grid period (s) and the response of channel ch's installed learning filter
 * and Q at f (Hz): L(f) = (Q gamma P_hat^-1)(f) / Q(f) (the FIR's own response), and
 * |Q (1 - L P)| for a loop P = p_re + j p_im at f: the inverse filter's factor. For the
 * gain filter the same as hs_ilc_factor. */
double hs_ilc_grid_period(const hs_ilc *c);
double hs_ilc_factor_of(const hs_ilc *c, int ch, double f, double p_re, double p_im);
/* The inverse filter's F = Q gamma P_hat^-1 of channel ch at f as installed (its FIR, with
 * the grid's averaging and interpolation): Q (1 - L P) = Q - F P. */
void hs_ilc_fir_at(const hs_ilc *c, int ch, double f, double *re, double *im);
void hs_ilc_fir_at2(const hs_ilc *c, int i, int j, double f, double *re, double *im);
/* The zero-phase Q of the learning as installed (the inverse filter's at its grid). */
double hs_ilc_q_gain_of(const hs_ilc *c, double f);

/* The loop's memory (tables, counters): size in bytes, save, restore. */
size_t hs_ilc_mem_size(const hs_ilc *c);
void hs_ilc_mem_save(const hs_ilc *c, void *buf);
void hs_ilc_mem_restore(hs_ilc *c, const void *buf);

#ifdef __cplusplus
}
#endif
#endif
