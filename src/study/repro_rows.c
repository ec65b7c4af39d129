/* The reproduction's rows: the published values (docs/reproduce.md) and filling them. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "repro.h"

typedef struct row_spec {
  const char *id, *quantity, *unit;
  double published; /* in unit */
  double scale;     /* unit per SI unit */
} row_spec;

#define NA NAN
static const row_spec k_rows[] = {
    {"R1.p1", "rig sim C1 (low P): time to reach 17.64 deg", "s", 0.217, 1.0},
    {"R1.p2", "rig sim C2 (mid P): time to reach 17.64 deg", "s", 0.077, 1.0},
    {"R1.p3", "rig sim C3 (high P): time to reach 17.64 deg", "s", 0.074, 1.0},
    {"R2.p1", "rig exp C1 (low P): time to reach 17.64 deg", "s", 0.320, 1.0},
    {"R2.p2", "rig exp C2 (mid P): time to reach 17.64 deg", "s", 0.239, 1.0},
    {"R2.p3", "rig exp C3 (high P): time to reach 17.64 deg", "s", 0.117, 1.0},
    {"R3.sim.p1", "rig sim C1: peak |torque|", "N m", 220.0, 1.0},
    {"R3.sim.p2", "rig sim C2: peak |torque|", "N m", 320.0, 1.0},
    {"R3.sim.p3", "rig sim C3: peak |torque|", "N m", 395.0, 1.0},
    {"R3.exp.p1", "rig exp C1: peak |torque|", "N m", 270.0, 1.0},
    {"R3.exp.p2", "rig exp C2: peak |torque|", "N m", 390.0, 1.0},
    {"R3.exp.p3", "rig exp C3: peak |torque|", "N m", 440.0, 1.0},
    {"R4.t1max", "arm step: T1 max", "N m", 770.0, 1.0},
    {"R4.t1max_time", "arm step: time of T1 max", "s", 0.014, 1.0},
    {"R4.t1_zero", "arm step: T1 zero crossing after its max", "s", 0.079, 1.0},
    {"R4.t1rev", "arm step: T1 reverse max (magnitude)", "N m", 860.0, 1.0},
    {"R4.t1rev_time", "arm step: time of T1 reverse max", "s", 0.104, 1.0},
    {"R5.t2max", "arm step: T2 max", "N m", 283.0, 1.0},
    {"R5.t2max_time", "arm step: time of T2 max", "s", 0.015, 1.0},
    {"R5.t2rev", "arm step: T2 reverse max (magnitude)", "N m", 245.0, 1.0},
    {"R5.t2rev_time", "arm step: time of T2 reverse max", "s", 0.105, 1.0},
    {"R6.avg_speed", "envelope 1.13 m move: average EE speed", "m/s", 4.8, 1.0},
    {"R6.peak_speed", "envelope 1.13 m move: peak EE speed", "m/s", 6.1, 1.0},
    {"R6.joint1_speed", "envelope: max joint 1 speed", "deg/s", 490.0, RAD2DEG},
    {"R6.joint2_speed", "envelope: max joint 2 speed", "deg/s", 550.0, RAD2DEG},
    {"R6.torque1", "envelope: max |T1|", "N m", 1470.0, 1.0},
    {"R6.torque2", "envelope: max |T2|", "N m", 480.0, 1.0},
    {"R7.displacement", "sizing: D_M of the fastest 1.13 m move", "m^3/rad", DM_PUBLISHED, 1.0},
    {"R8.conv", "line conventional: max column twist", "deg", 7.2, RAD2DEG},
    {"R8.comp", "line compensated: max column twist", "deg", 2.4, RAD2DEG},
    {"R9.conv.x", "line conventional: max EE x deflection by twist", "mm", 82.0, 1e3},
    {"R9.conv.y", "line conventional: max EE y deflection by twist", "mm", 94.0, 1e3},
    {"R9.comp.x", "line compensated: max EE x deflection by twist", "mm", 30.0, 1e3},
    {"R9.comp.y", "line compensated: max EE y deflection by twist", "mm", 21.0, 1e3},
    {"R10.conv", "line conventional: settling time (comp < conv?)", "s", NA, 1.0},
    {"R10.comp", "line compensated: settling time (comp < conv?)", "s", NA, 1.0},
};
#define N_ROWS ((int)(sizeof k_rows / sizeof k_rows[0]))

const char *const *hs_repro_row_ids(void) {
  static const char *ids[N_ROWS + 1];
  if (!ids[0])
    for (int i = 0; i < N_ROWS; ++i) ids[i] = k_rows[i].id;
  return ids;
}

hs_repro_row *hs_rp_row_get(hs_repro_result *r, const char *id) {
  for (int i = 0; i < r->nrows; ++i)
    if (strcmp(r->rows[i].id, id) == 0) return &r->rows[i];
  return NULL; /* cannot happen for the ids of k_rows */
}

const hs_repro_row *hs_repro_find(const hs_repro_result *r, const char *id) {
  for (int i = 0; r && id && i < r->nrows; ++i)
    if (strcmp(r->rows[i].id, id) == 0) return &r->rows[i];
  return NULL;
}

void hs_rp_row_note(hs_repro_row *w, const char *fmt, ...) {
  size_t used = strlen(w->note);
  if (used + 3 >= sizeof w->note) return;
  if (used) {
    strcpy(w->note + used, "; ");
    used += 2;
  }
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(w->note + used, sizeof w->note - used, fmt, ap);
  va_end(ap);
}

/* Fills a quantitative row from its SI value (+inf: "never"). */
void hs_rp_row_set(hs_repro_result *r, const char *id, double si) {
  hs_repro_row *w = hs_rp_row_get(r, id);
  const row_spec *s = &k_rows[w - r->rows];
  w->available = 1;
  w->simulated = isinf(si) ? si : si * s->scale;
  w->rel_error = isfinite(w->published) && w->published != 0.0
                     ? (w->simulated - w->published) / w->published
                     : NAN;
  w->pass = isfinite(w->rel_error) && fabs(w->rel_error) <= HS_REPRO_TOL;
}

void hs_rp_row_unavailable(hs_repro_result *r, const char *id, const char *why) {
  hs_repro_row *w = hs_rp_row_get(r, id);
  w->available = 0;
  w->pass = 0;
  w->simulated = w->rel_error = NAN;
  hs_rp_row_note(w, "%s", why);
}

int hs_rp_rows_init(hs_repro_result *r, hs_error *err) {
  r->rows = calloc((size_t)N_ROWS, sizeof *r->rows);
  if (!r->rows) return hs_error_set(err, HS_ENOMEM, "reproduce: out of memory");
  r->nrows = N_ROWS;
  for (int i = 0; i < N_ROWS; ++i) {
    r->rows[i].id = k_rows[i].id;
    r->rows[i].quantity = k_rows[i].quantity;
    r->rows[i].unit = k_rows[i].unit;
    r->rows[i].published = k_rows[i].published;
    r->rows[i].simulated = r->rows[i].rel_error = NAN;
  }
  return HS_OK;
}
