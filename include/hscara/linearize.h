/* hscara linearize: the plant (or the closed loop with the joint controllers) as a linear
 * state-space model about an operating point, its modes, and its frequency responses.
 *
 *   x' = A dx + B du,   dy = C dx + D du      (dx = x - x0, du = u - u0)
 *
 * Open loop (HS_LINEAR_PLANT): x = the plant's state (plant.h's layout and names), u = the
 * two valve commands (V or A), y = theta1, theta2, spool1, spool2 and, on a compliant
 * column, the twist phi. Closed loop (HS_LINEAR_CLOSED_LOOP): the plant with both joint
 * PID loops, x = plant states then each loop's integral (Ti > 0) and derivative-filter
 * (Td > 0) state, u = the two joint set points (rad), y = the open loop's outputs and the
 * two valve commands (so D is non-zero: the set points reach the commands directly).
 *
 * The closed loop is the continuous-time equivalent of the sampled PID of control.h:
 *     u = Kp (r - y) + I + Kp Td/Tf ((c r - y) - w),   I' = Kp/Ti (r - y),
 *     w' = ((c r - y) - w)/Tf
 * (derivative filter Kp Td s/(1 + Tf s) on c r - y), valid well below the Nyquist
 * frequency of the sample period (the papers sample every 10 us); the hold's delay of
 * half a sample, the output saturation, the velocity feedforward and set-point
 * modification (camera, compensated mode) are not part of it.
 *
 * A and B come from central differences of hs_plant_deriv,
 *     A[:, j] = (f(x0 + h_j e_j, u0) - f(x0 - h_j e_j, u0)) / (2 h_j),
 * with a step per state from its scale, h_j = eps^(1/3) max(|x0_j|, s_j), where s_j is the
 * nominal size of the state (hs_model_state_scale, handles.h), and
 * eps^(1/3) ~ 6e-6 balances truncation (h^2) against rounding (eps/h) (Nocedal & Wright,
 * Numerical Optimization, 2nd ed., sec. 8.1). The plant's parts are smooth at the usual
 * operating points (rest with centred spools, or any point of a run away from the end
 * stops and valve lap edges); at a kink the differences average its two slopes.
 *
 * Modes: eigenvalues of A (LAPACK dgeev), each with natural frequency |lambda|/(2 pi),
 * damping ratio -Re(lambda)/|lambda| and the participation factors of the states,
 * p_k = |l_k r_k| / sum_i |l_i r_i| (left and right eigenvectors; Perez-Arriaga, Verghese
 * & Schweppe, IEEE Trans. PAS 101(9), 1982), which unlike the eigenvector entries do not
 * depend on the states' units. A mode is named after the group of states that takes part
 * most: "column torsion K" (twist and column nodes; K counts the column's oscillatory
 * modes from the slowest), "chamber I hydraulic" (pa_I, pb_I and omega_I: the oil spring
 * against the arm's inertia: pa_I - pb_I; "(overdamped)" when its eigenvalues are real),
 * "chamber I mean pressure" (a real mode moving pa_I and pb_I together), "joint I position"
 * (theta_I), "spool I", "coil I", "controller I" (the PID's integral and filter states).
 * Eigenvalues within 1e-12 of the largest magnitude are set to zero (integrators).
 *
 * Memory: hs_linearize_* allocate the result; hs_linear_free releases it. Nothing here
 * runs inside a simulation step. */
#ifndef HSCARA_LINEARIZE_H
#define HSCARA_LINEARIZE_H

#include "hscara/common.h"
#include "hscara/experiment.h"
#include "hscara/loop.h"
#include "hscara/plant.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum hs_linear_kind {
  HS_LINEAR_PLANT = 0,      /* valve commands -> plant */
  HS_LINEAR_CLOSED_LOOP = 1 /* joint set points -> plant with its joint PID loops */
} hs_linear_kind;

typedef struct hs_linear {
  hs_linear_kind kind;
  int nx, nu, ny;
  int n_plant;              /* plant states (the first n_plant of x) */
  double ts;                /* s, 0: continuous time (x' = A x + B u); > 0: a map over one
                               sample period ts, x_{k+1} = A x_k + B u_k (the sampled
                               closed loop) */
  int broken;               /* closed loop: -1, or the valve input (0 or 1) at which the
                               loop is broken: input u_in applied to the valve, output the
                               controller's command u for it (hs_linear_margins) */
  double t;                 /* s, time of the operating point */
  double *x0;               /* nx: operating point (controller states: 0) */
  double *u0;               /* nu: valve commands (open loop) or set points (closed) */
  double *A, *B, *C, *D;    /* row-major: A[i * nx + j], B[i * nu + j], C[i * nx + j], ... */
  hs_state_info *states;    /* nx names and units */
  hs_state_info *inputs;    /* nu */
  hs_state_info *outputs;   /* ny */
} hs_linear;

/* The plant about (x, u) at time t. */
int hs_linearize_plant(const hs_model *m, double t, const double *x, const double u[2],
                       hs_linear **out, hs_error *err);


/* A scenario about its initial state (at = 0: the rest state the run starts from, valves
 * closed) or about the state its run reaches at time at (s), with the commands the
 * controller holds then. Runs the experiment up to `at` (HS_EDIVERGED etc. from the run).
 * closed_loop: 0 plant, 1 the closed loop (hs_linearize_loop, broken -1), 2 or 3 the loop
 * broken at valve 1 or 2 (for hs_linear_margins). */
int hs_linearize_experiment(const hs_experiment_params *p, double at, int closed_loop,
                            hs_linear **out, hs_error *err);

void hs_linear_free(hs_linear **l); /* NULL-safe; sets *l = NULL */

/* The closed loop as the scenario configures it (loop.h: instruments, PID, set-point
 * modification, feed-forward, pre-compensation, the twist estimator and LQG damping,
 * whatever the loop carries) about time t, plant state x (nx entries; under continuous
 * evaluation nx + nc) and the loop's present memory (restored on return).
 *   sampled control: the map over one controller period h, x_{k+1} = A x_k + B r_k
 *     (ts = h), z = (plant, the controllers' states: hs_loop_states), differenced by
 *     running the loop's sample and the plant's integrator (RK4, or Heun when the scenario
 *     uses it) over the period;
 *   continuous control: z' = A z + B r with the controller's ODE states.
 * broken = -1: inputs r = offsets of the joint references theta1_ref, theta2_ref (rad),
 * outputs the plant's (theta1, theta2, spool1, spool2, phi) and the commands u1, u2 the
 * controller computes at the sample. broken = 0 or 1: the loop broken at that valve's
 * input: input u_in (the command applied), output u (the controller's command for it),
 * the other valve's loop closed; for hs_linear_margins. Slow measurements (a camera with
 * a frame rate, latency or noise; the twist sensor) are held (hs_loop_hold_slow_sources):
 * the set-point modification on such a camera is refused (HS_EINVAL). */
int hs_linearize_loop(hs_loop *L, double t, const double *x, int broken, hs_linear **out,
                      hs_error *err);

/* Stability margins of a loop broken at a valve input (hs_linearize_loop, broken >= 0),
 * loop gain L = -G (G: u_in -> u), over [f_lo, f_hi] Hz (at most the Nyquist frequency of
 * a sampled loop): the classical gain margin (dB, at the phase crossover of least margin)
 * and phase margin (deg, at the gain crossover of least margin), and the symmetric disk
 * margin alpha = 1 / max |S - 1/2|, S = 1/(1 + L) (Seiler, Packard & Gahinet, "An
 * introduction to disk margins", IEEE Control Systems 40(5), 2020): the loop tolerates
 * any simultaneous gain change in [(2 - alpha)/(2 + alpha), (2 + alpha)/(2 - alpha)] and
 * phase change up to 2 atan(alpha/2). An infinite margin means no crossover in the range. */
typedef struct hs_margins {
  double gain_margin_db, gain_margin_freq;   /* dB, Hz (NaN without a phase crossover) */
  double phase_margin_deg, phase_margin_freq;/* deg, Hz (NaN without a gain crossover) */
  double disk_alpha;                         /* - */
  double disk_gain_db, disk_phase_deg;       /* dB, deg: what alpha guarantees */
  double disk_freq;                          /* Hz, where |S - 1/2| is largest */
} hs_margins;
int hs_linear_margins(const hs_linear *l, double f_lo, double f_hi, hs_margins *mg,
                      hs_error *err);

/* One eigenvalue, or one complex-conjugate pair (reported once, im > 0). */
#define HS_MODE_LABEL_LEN 40
typedef struct hs_mode {
  double re, im;            /* 1/s, the eigenvalue (im >= 0) */
  double freq;              /* Hz, natural frequency |lambda| / (2 pi) */
  double zeta;              /* -, damping ratio -re/|lambda|; NaN for lambda = 0 */
  int dominant;             /* the state with the largest participation */
  double participation;     /* -, its share of the mode, in (0, 1] */
  double group_share;       /* -, the named group's share of the mode */
  char label[HS_MODE_LABEL_LEN]; /* "column torsion 1", "chamber 1 hydraulic", "spool 2" */
} hs_mode;

/* The modes of A, sorted by natural frequency, into modes[l->nx]; *nmodes receives how
 * many (conjugate pairs count once). HS_ESOLVER if LAPACK fails. */
int hs_linear_modes(const hs_linear *l, hs_mode *modes, int *nmodes, hs_error *err);

/* Largest step of classical RK4 that is stable for every mode with Re(lambda) < 0:
 * the least over them of the largest h with |R(h lambda)| <= 1, R(z) = 1 + z + z^2/2 +
 * z^3/6 + z^4/24 (on the negative real axis h |lambda| <= 2.785, on the imaginary axis
 * 2.828). Modes with Re(lambda) >= 0 (integrators, unstable modes) impose no bound. s;
 * +inf if none does. *limiting (may be NULL) receives the index of the mode that sets it,
 * or -1. */
double hs_linear_rk4_max_step(const hs_mode *modes, int nmodes, int *limiting);

/* Frequency response of output `output` to input `input` at nf frequencies f (Hz):
 * G(j 2 pi f) = C (j 2 pi f I - A)^-1 B + D, as magnitude (output unit per input unit)
 * and phase (deg, unwrapped along f, starting in (-180, 180]). */
int hs_linear_freq_response(const hs_linear *l, int input, int output, const double *f,
                            int nf, double *mag, double *phase_deg, hs_error *err);

/* Writers (io layer; atomic: a temporary file renamed into place, nothing left on error).
 * CSV of one matrix (which = 'A', 'B', 'C', 'D'): comment lines with the operating point
 * and every row's and column's unit (`# row units: theta1=rad ...`), a header of column
 * names, then one line per row starting with its name; pandas:
 * read_csv(path, comment='#', index_col=0). Entries are %.17g. */
int hs_linear_write_csv(const char *path, const hs_linear *l, char which, hs_error *err);
/* The modes as CSV: mode,label,re_1_s,im_1_s,freq_Hz,zeta,dominant_state,participation,
 * group_share. */
int hs_linear_write_modes_csv(const char *path, const hs_linear *l, const hs_mode *modes,
                              int nmodes, hs_error *err);
/* MAT v5: A, B, C, D; state_names, state_units, input_names, input_units, output_names,
 * output_units (cell arrays of strings); x0, u0, t, kind; and with modes (nmodes > 0)
 * eig_re, eig_im, mode_freq_Hz, mode_zeta, mode_labels. */
int hs_linear_write_mat(const char *path, const hs_linear *l, const hs_mode *modes, int nmodes,
                        hs_error *err);

/* Index of the input / output / state called name, or -1. */
int hs_linear_input_index(const hs_linear *l, const char *name);
int hs_linear_output_index(const hs_linear *l, const char *name);
int hs_linear_state_index(const hs_linear *l, const char *name);

#ifdef __cplusplus
}
#endif
#endif
