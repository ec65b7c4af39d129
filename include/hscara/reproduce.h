/* hscara reproduce: the papers' published numbers (rows R1-R10, docs/reproduce.md) against this model,
 * the actuator sizing study of paper 001 sec. III, and the papers' figures.
 *
 * Every experiment's parameters come from the built-in presets (hs_experiment_preset),
 * so calibration of the presets and of the plant defaults flows through unchanged. The
 * preset behind each row is a small table in src/study/repro_papers.c; a preset
 * that does not exist (e.g. the rig's experiment variants "rig-exp-p1..3" before they
 * are added) makes its rows "not available", never an error.
 *
 * Row values are held in the units the papers publish them in (s, N m, m/s, deg/s,
 * m^3/rad, deg, mm); the simulation's SI values are converted when a row is filled.
 * Definitions of every quantity: docs/reproduce.md. */
#ifndef HSCARA_REPRODUCE_H
#define HSCARA_REPRODUCE_H

#include <stdio.h>

#include "hscara/common.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Groups of experiments (bit mask hs_repro_options.groups). */
enum {
  HS_REPRO_RIG = 1,     /* R1, R2, R3: rig presets, sim and experiment variants */
  HS_REPRO_ARM = 2,     /* R4, R5: arm-step */
  HS_REPRO_LINE = 4,    /* R8, R9, R10: line-conventional, line-compensated */
  HS_REPRO_SIZING = 8,  /* R6, R7: the envelope of step moves and the D_M sweep */
  HS_REPRO_ALL = 15
};

#define HS_REPRO_TOL 0.15 /* |rel_error| within which a quantitative row passes */

typedef struct hs_repro_row {
  const char *id;        /* "R4.t1max" */
  const char *quantity;  /* one line, no commas */
  const char *unit;      /* as published: "s", "N m", "deg", "mm", ... */
  double published;      /* in unit; NaN for a qualitative claim */
  double simulated;      /* in unit; NaN if not available, +inf for "never" (settling) */
  double rel_error;      /* (simulated - published) / published; NaN if not computable */
  int available;         /* 0: its experiment was not run, is missing, or failed */
  int pass;              /* |rel_error| <= HS_REPRO_TOL, or the qualitative test */
  char note[160];        /* why not available, sign conventions, ...; "" if none */
} hs_repro_row;

/* One step move of the sizing study. */
typedef struct hs_sizing_move {
  double displacement;   /* m, straight-line EE distance start -> end */
  double dm;             /* m^3/rad, actuator displacement of both actuators */
  double supply;         /* Pa gauge */
  double t_settle;       /* s after the step: within tolerance from then on; -1 never */
  double avg_speed;      /* m/s, displacement / t_settle; NaN if it never settles */
  double peak_speed;     /* m/s, max |v_ee| */
  double joint_speed[2]; /* rad/s, max |omega_i| */
  double torque[2];      /* N m, max |D_M (pa - pb)| */
  int ok;                /* 1: the simulation ran to its end */
} hs_sizing_move;

#define HS_SIZING_MAX_MOVES 16
#define HS_SIZING_MAX_DM 16

typedef struct hs_repro_result {
  hs_repro_row *rows;    /* nrows entries, in the fixed order of hs_repro_row_ids() */
  int nrows;
  int npass;             /* rows with pass = 1 */
  /* envelope of step moves at the preset's D_M and 20.7 MPa (Fig. 3) */
  hs_sizing_move envelope[HS_SIZING_MAX_MOVES];
  int nenvelope;
  /* D_M sweep, 1.13 m move: [0] at 14.9 MPa, [1] at 20.7 MPa */
  hs_sizing_move sweep[2][HS_SIZING_MAX_DM];
  int nsweep;
  double sizing_dm;      /* m^3/rad, the criterion's choice at 20.7 MPa (R7); NaN if none */
  double sizing_dm_low;  /* m^3/rad, the same criterion at 14.9 MPa */
  int nfigures;          /* PNG files written */
  int failures;          /* simulations that failed (their rows are not available) */
} hs_repro_result;

typedef void (*hs_repro_progress_fn)(void *ctx, const char *message);

typedef struct hs_repro_options {
  const char *out_dir;   /* existing writable directory for reproduce.csv, sizing.csv and
                            the figures; NULL: write nothing */
  int figures;           /* 1: write the PNG figures into out_dir */
  unsigned groups;       /* HS_REPRO_* mask; rows of groups not run are "not available" */
  int sweep_points;      /* D_M values in the sweep (2..HS_SIZING_MAX_DM; 0: default 9) */
  hs_repro_progress_fn progress; /* may be NULL */
  void *progress_ctx;
  int jobs;              /* worker processes for the sizing study's moves (0: every core) */
} hs_repro_options;

void hs_repro_options_default(hs_repro_options *o); /* everything, figures on, no dir */

/* The row ids in table order, NULL-terminated (every result has exactly these rows). */
const char *const *hs_repro_row_ids(void);

/* Runs the selected experiments and fills *r (free with hs_repro_result_free, also after
 * an error). Writes reproduce.csv, sizing.csv and the figures into o->out_dir if given.
 * Returns HS_OK when every simulation ran (rows outside tolerance are findings, not
 * errors), HS_EDIVERGED/HS_ESOLVER if one failed (all that could be computed is still in
 * *r and written), HS_EIO if out_dir is not a writable directory (checked before
 * anything runs: nothing is written) or a file could not be written, HS_EINVAL for bad
 * options. */
int hs_reproduce(const hs_repro_options *o, hs_repro_result *r, hs_error *err);
void hs_repro_result_free(hs_repro_result *r);

/* The row with this id, or NULL. */
const hs_repro_row *hs_repro_find(const hs_repro_result *r, const char *id);

/* The aligned table (id, quantity, published, simulated, unit, deviation %, within
 * tolerance) with the notes, ending in the line "N of M rows within tolerance". */
void hs_repro_print(FILE *f, const hs_repro_result *r);
/* The sizing study as text (envelope and sweep tables, the chosen D_M). */
void hs_repro_print_sizing(FILE *f, const hs_repro_result *r);

/* CSV with the header `id,quantity,published,simulated,unit,rel_error,pass`; empty
 * fields for NaN, "inf" for never; pass 1/0. Atomic (temporary file + rename). */
int hs_repro_write_csv(const char *path, const hs_repro_result *r, hs_error *err);

/* The sizing criterion (R7): the displacement whose 1.13 m move has the highest average
 * EE speed (shortest move time), refined by a parabola in log(D_M) through the best
 * point and its two neighbours when the best is interior. Points with a NaN speed (never
 * settled) are skipped. dm ascending. Returns NaN if no point has a speed. */
double hs_sizing_criterion(const double *dm, const double *avg_speed, int n);

#ifdef __cplusplus
}
#endif
#endif
