/* hscara reproduce: the driver. Runs the papers' experiments and the sizing study, fills
 * the rows, writes the CSV files and the figures (hscara/reproduce.h, docs/reproduce.md). */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "repro.h"

void hs_repro_options_default(hs_repro_options *o) {
  memset(o, 0, sizeof *o);
  o->figures = 1;
  o->groups = HS_REPRO_ALL;
}

void hs_repro_result_free(hs_repro_result *r) {
  if (!r) return;
  free(r->rows);
  r->rows = NULL;
  r->nrows = 0;
}

static int check_dir(const char *dir, hs_error *err) {
  struct stat st;
  if (!*dir) return hs_error_set(err, HS_EIO, "output directory: empty name");
  if (stat(dir, &st) != 0)
    return hs_error_set(err, HS_EIO, "%s: output directory: %s", dir, strerror(errno));
  if (!S_ISDIR(st.st_mode))
    return hs_error_set(err, HS_EIO, "%s: output directory: not a directory", dir);
  if (access(dir, W_OK | X_OK) != 0)
    return hs_error_set(err, HS_EIO, "%s: output directory: not writable: %s", dir,
                        strerror(errno));
  return HS_OK;
}

/* Why a row is not met with the one parameter set: docs/findings.md gives the analysis.
 * Matched by id prefix; only rows outside tolerance get the note. */
static void explain_misses(hs_repro_result *r) {
  static const struct {
    const char *prefix, *why;
  } k_why[] = {
      {"R8.comp", "set-point modification feeds the twist (docs/findings.md 1)"},
      {"R9.comp", "set-point modification feeds the twist (docs/findings.md 1)"},
      {"R10.", "set-point modification feeds the twist (docs/findings.md 1)"},
      {"R6.", "move set not published; stops limit the swing (docs/findings.md 6)"},
      {"R5.t2max_time", "torque peaks come early (docs/findings.md 7)"},
      {"R4.t1max_time", "torque peaks come early (docs/findings.md 7)"},
      {"R2.p2", "out of line with the other gains (docs/findings.md 5)"},
      {"R3.sim.p2", "near-equal published times force near-equal gains (docs/findings.md 5)"},
      {"R7.", "sizing criterion on a settling time (docs/reproduce.md)"},
  };
  for (int i = 0; i < r->nrows; ++i) {
    hs_repro_row *w = &r->rows[i];
    if (w->pass) continue;
    for (size_t k = 0; k < sizeof k_why / sizeof k_why[0]; ++k)
      if (strncmp(w->id, k_why[k].prefix, strlen(k_why[k].prefix)) == 0) {
        hs_rp_row_note(w, "%s", k_why[k].why);
        break;
      }
  }
}

int hs_reproduce(const hs_repro_options *o, hs_repro_result *r, hs_error *err) {
  memset(r, 0, sizeof *r);
  r->sizing_dm = r->sizing_dm_low = NAN;
  if (!o || (o->groups & ~(unsigned)HS_REPRO_ALL) || o->sweep_points == 1 || o->sweep_points < 0)
    return hs_error_set(err, HS_EINVAL, "reproduce: bad options (groups or sweep_points)");
  if (o->out_dir && check_dir(o->out_dir, err) != HS_OK) return HS_EIO;
  int rc = hs_rp_rows_init(r, err);
  if (rc) return rc;
  repro_ctx c;
  memset(&c, 0, sizeof c);
  c.o = o;
  c.r = r;
  c.t0 = hs_rp_wall_now();
  repro_run sim[3], exp_[3], arm, conv, comp, damped;
  memset(sim, 0, sizeof sim);
  memset(exp_, 0, sizeof exp_);
  hs_rp_rig_rows(&c, sim, exp_);
  hs_rp_arm_rows(&c, &arm);
  hs_rp_line_rows(&c, &conv, &comp, &damped);
  hs_rp_sizing_rows(&c, &arm);
  explain_misses(r);
  for (int i = 0; i < r->nrows; ++i) r->npass += r->rows[i].pass;

  if (o->out_dir) {
    char path[4096];
    hs_error werr = {0};
    snprintf(path, sizeof path, "%s/reproduce.csv", o->out_dir);
    if (hs_repro_write_csv(path, r, &werr) != HS_OK) rc = werr.code;
    snprintf(path, sizeof path, "%s/sizing.csv", o->out_dir);
    if (r->nenvelope && rc == HS_OK && hs_rp_write_sizing_csv(path, r, &werr) != HS_OK)
      rc = werr.code;
    if (o->figures) {
      hs_error ferr = {0};
      int frc = hs_rp_figures(&c, &conv, &comp, &damped, &arm, sim, exp_, &ferr);
      if (frc && rc == HS_OK) {
        rc = frc;
        werr = ferr;
      }
    }
    if (rc != HS_OK && err) *err = werr;
  }
  for (int i = 0; i < 3; ++i) {
    hs_experiment_free(&sim[i].e);
    hs_experiment_free(&exp_[i].e);
  }
  hs_experiment_free(&arm.e);
  hs_experiment_free(&conv.e);
  hs_experiment_free(&comp.e);
  hs_experiment_free(&damped.e);
  hs_rp_progress(&c, "%d simulations, %d failed", c.nrun, r->failures);
  if (r->failures) {
    if (err) *err = c.first;
    return c.first.code ? c.first.code : HS_EDIVERGED;
  }
  return rc;
}

