/* hscara shaper: input shapers against the column's first torsional mode (its frequency
 * from the model: analysis.h).
 *
 * A shaper is a train of impulses A_i at times t_i (sum A_i = 1, A_i > 0); the shaped
 * reference is r_s(t) = sum A_i r(t - t_i). For a mode of natural frequency w and damping
 * ratio z, the residual vibration after the last impulse relative to a single impulse is
 * (Singer & Seering, Preshaping command inputs to reduce system vibration, ASME J. Dyn.
 * Syst. Meas. Control 112(1), 1990, eq. 5)
 *     V(w, z) = exp(-z w t_n) sqrt(C^2 + S^2),
 *     C = sum A_i exp(z w t_i) cos(w_d t_i),  S = sum A_i exp(z w t_i) sin(w_d t_i),
 * w_d = w sqrt(1 - z^2). Designed at (w_m, z_m), with K = exp(-z_m pi / sqrt(1 - z_m^2)) and
 * the damped period T_d = 2 pi / (w_m sqrt(1 - z_m^2)):
 *   ZV   A = (1, K) / (1 + K),                t = (0, T_d/2)            V(w_m) = 0
 *   ZVD  A = (1, 2K, K^2) / (1 + K)^2,        t = (0, T_d/2, T_d)       V and dV/dw = 0
 *   EI   V(w_m) = V_tol with dV/dw(w_m) = 0, zero vibration on either side (Singhose,
 *        Seering & Singer, Residual vibration reduction using vector diagrams to generate
 *        shaping inputs, ASME J. Mech. Design 116(2), 1994); undamped:
 *        A = ((1 + V_tol)/4, (1 - V_tol)/2, (1 + V_tol)/4), t = (0, T_d/2, T_d); damped:
 *        impulses at the same times with A_1 and A_3 solved (Newton's method) for the two
 *        defining conditions V(w_m) = V_tol and dV/dw(w_m) = 0.
 * The frequency range over which V stays below a level is the shaper's insensitivity: ZV
 * tolerates about +-5 % for V <= 5 %, ZVD about +-15 %, EI about +-20 % (undamped).
 *
 */
#ifndef HSCARA_SHAPER_H
#define HSCARA_SHAPER_H

#include "hscara/common.h"

#ifdef __cplusplus
extern "C" {
#endif

struct hs_model;

typedef enum hs_shaper_kind {
  HS_SHAPER_NONE = 0,
  HS_SHAPER_ZV = 1,
  HS_SHAPER_ZVD = 2,
  HS_SHAPER_EI = 3
} hs_shaper_kind;

#define HS_SHAPER_MAX_IMPULSES 4

typedef struct hs_shaper {
  hs_shaper_kind kind;
  int n;                               /* impulses (1 for none) */
  double amp[HS_SHAPER_MAX_IMPULSES];  /* -, sum 1 */
  double time[HS_SHAPER_MAX_IMPULSES]; /* s, time[0] = 0 */
  double omega, zeta;                  /* rad/s, -: design point */
  double vtol;                         /* -, EI's residual at the design point */
} hs_shaper;

/* Designs a shaper for (omega > 0 rad/s, 0 <= zeta < 0.5). vtol: EI only, in (0, 0.5).
 * HS_SHAPER_NONE gives the single unit impulse. Messages name the traj.shaper keys. */
int hs_shaper_design(hs_shaper_kind kind, double omega, double zeta, double vtol,
                     hs_shaper *out, hs_error *err);
/* Singer & Seering's residual V(omega, zeta) of the shaper for a mode (omega, zeta). */
double hs_shaper_residual(const hs_shaper *s, double omega, double zeta);
/* Duration of the impulse train (s): time[n - 1]. */
double hs_shaper_duration(const hs_shaper *s);

const char *hs_shaper_kind_name(hs_shaper_kind k);
int hs_shaper_kind_parse(const char *s, hs_shaper_kind *out); /* none zv zvd ei */

#ifdef __cplusplus
}
#endif
#endif
