/* The reproduction of the papers' results (hscara/reproduce.h), private to its files:
 *   repro_rows.c     the table of published rows and filling them
 *   repro_run.c      running the presets' experiments, progress
 *   repro_papers.c   R1-R5, R8-R10: rows from the rig, arm-step and line experiments
 *   repro_sizing.c   R6, R7: the sizing study, its cases run by the sweep engine
 *   repro_figures.c  the papers' figures redrawn
 *   repro_output.c   the tables as text and CSV
 *   reproduce.c      hs_reproduce: the driver */
#ifndef HSCARA_STUDY_REPRO_H
#define HSCARA_STUDY_REPRO_H

#include <math.h>

#include "hscara/experiment.h"
#include "hscara/reproduce.h"

/* ------------------------------------------------ which preset gives which rows */

#define PRESET_ARM "arm-step"           /* R4, R5 */
#define PRESET_CONV "line-conventional" /* R8, R9, R10 */
#define PRESET_COMP "line-compensated"  /* R8, R9, R10 */
#define PRESET_DAMPED "line-damped"     /* Fig. 13's third curve (docs/findings.md 1) */
#define PRESET_SIZING "arm-step"        /* R6, R7: controller, plant and payload */

/* ------------------------------------------------ the sizing study's fixed choices */

#define SIZING_SUPPLY_HIGH 20.7e6   /* Pa gauge: paper 001's simulation */
#define SIZING_SUPPLY_LOW 14.9e6    /* Pa gauge: the lab's supply */
#define SIZING_DMAX 1.13            /* m: the published displacement of R6 */
#define SIZING_STOP_MARGIN (10.0 * HS_DEG) /* rad: set points stay this far from stops */
#define SIZING_MIN_DURATION 1.2     /* s: runs at least this long (settling of slow sizes) */
#define DM_PUBLISHED 4.0e-5
#define RAD2DEG (180.0 / HS_PI)

/* ------------------------------------------------ a reproduction in progress */

typedef struct repro_ctx {
  const hs_repro_options *o;
  hs_repro_result *r;
  hs_error first;      /* first failure */
  double t0;           /* wall clock at the start */
  int nrun;
} repro_ctx;

/* One experiment, its record kept for the figures. */
typedef struct repro_run {
  const char *name;
  int present;         /* the preset exists */
  int ok;              /* ran to the end */
  hs_experiment *e;
  hs_summary s;
  char why[160];       /* why not ok */
} repro_run;

double hs_rp_wall_now(void);
/* "[  t s] message" to the options' progress callback, if any. */
void hs_rp_progress(repro_ctx *c, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
/* A failed simulation: counted, the first one's message kept, u->why set. */
void hs_rp_run_failed(repro_ctx *c, repro_run *u, const hs_error *err);
/* Creates and runs p; keep_record: 1 keeps the experiment in u->e. */
void hs_rp_run_params(repro_ctx *c, repro_run *u, const hs_experiment_params *p,
                      int keep_record);
void hs_rp_run_preset(repro_ctx *c, repro_run *u, const char *name);
/* A column of the record as a new array times scale (free with free()). */
double *hs_rp_rec_column(const hs_record *rec, int col, double scale);

/* ------------------------------------------------ rows */

/* Allocates r->rows with every row of the table, nothing simulated yet. */
int hs_rp_rows_init(hs_repro_result *r, hs_error *err);
hs_repro_row *hs_rp_row_get(hs_repro_result *r, const char *id);
void hs_rp_row_note(hs_repro_row *w, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
/* Fills a quantitative row from its SI value (+inf: "never"). */
void hs_rp_row_set(hs_repro_result *r, const char *id, double si);
void hs_rp_row_unavailable(hs_repro_result *r, const char *id, const char *why);

/* ------------------------------------------------ the experiments' rows */

void hs_rp_rig_rows(repro_ctx *c, repro_run sim[3], repro_run exp_[3]);
void hs_rp_arm_rows(repro_ctx *c, repro_run *arm);
void hs_rp_line_rows(repro_ctx *c, repro_run *conv, repro_run *comp, repro_run *damped);
void hs_rp_sizing_rows(repro_ctx *c, const repro_run *arm);

/* ------------------------------------------------ outputs */

/* The figures into c->o->out_dir; returns HS_OK or the first error (in *err). */
int hs_rp_figures(repro_ctx *c, const repro_run *conv, const repro_run *comp,
                  const repro_run *damped, const repro_run *arm, const repro_run sim[3],
                  const repro_run exp_[3], hs_error *err);
int hs_rp_write_sizing_csv(const char *path, const hs_repro_result *r, hs_error *err);

#endif
