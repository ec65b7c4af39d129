/* The reproduction as text (the aligned tables) and CSV (reproduce.csv, sizing.csv). */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "../io/outfile.h"
#include "repro.h"

static void fmt_value(char *buf, size_t n, double v) {
  if (isnan(v)) snprintf(buf, n, "-");
  else if (isinf(v)) snprintf(buf, n, "never");
  else snprintf(buf, n, "%.4g", v);
}

void hs_repro_print(FILE *f, const hs_repro_result *r) {
  fprintf(f, "%-16s %-50s %10s %10s %-8s %8s  %s\n", "id", "quantity", "published", "simulated",
          "unit", "dev %", "within tolerance");
  int npass = 0;
  for (int i = 0; i < r->nrows; ++i) {
    const hs_repro_row *w = &r->rows[i];
    char pub[32], sim[32], dev[32];
    fmt_value(pub, sizeof pub, w->published);
    if (!w->available) snprintf(sim, sizeof sim, "n/a");
    else fmt_value(sim, sizeof sim, w->simulated);
    if (isfinite(w->rel_error)) snprintf(dev, sizeof dev, "%+.1f", 100.0 * w->rel_error);
    else snprintf(dev, sizeof dev, "-");
    const char *within = w->pass ? "yes" : "no";
    if (!w->available) within = "not available";
    fprintf(f, "%-16s %-50s %10s %10s %-8s %8s  %s\n", w->id, w->quantity, pub, sim, w->unit, dev,
            within);
    npass += w->pass;
  }
  fprintf(f, "notes:\n");
  for (int i = 0; i < r->nrows; ++i)
    if (r->rows[i].note[0]) fprintf(f, "  %-16s %s\n", r->rows[i].id, r->rows[i].note);
  fprintf(f, "%d of %d rows within tolerance\n", npass, r->nrows);
}

static void print_move(FILE *f, const hs_sizing_move *m) {
  char ts[32], va[32];
  fmt_value(ts, sizeof ts, m->t_settle >= 0.0 ? m->t_settle : INFINITY);
  fmt_value(va, sizeof va, m->avg_speed);
  if (!m->ok) {
    fprintf(f, "  %6.3f %9.3g %6.1f   simulation failed\n", m->displacement, m->dm,
            1e-6 * m->supply);
    return;
  }
  fprintf(f, "  %6.3f %9.3g %6.1f %9s %8s %8.3g %8.4g %8.4g %8.4g %8.4g\n", m->displacement,
          m->dm, 1e-6 * m->supply, ts, va, m->peak_speed, m->joint_speed[0] * RAD2DEG,
          m->joint_speed[1] * RAD2DEG, m->torque[0], m->torque[1]);
}

void hs_repro_print_sizing(FILE *f, const hs_repro_result *r) {
  if (r->nenvelope == 0) return;
  const char *head = "  %6s %9s %6s %9s %8s %8s %8s %8s %8s %8s\n";
  fprintf(f, "envelope of step moves (joint 2 fixed, rigid support):\n");
  fprintf(f, head, "d_m", "D_M", "MPa", "settle_s", "avg_m/s", "peak_m/s", "w1_deg/s", "w2_deg/s",
          "T1_Nm", "T2_Nm");
  for (int k = 0; k < r->nenvelope; ++k) print_move(f, &r->envelope[k]);
  fprintf(f, "actuator sizing, 1.13 m move:\n");
  fprintf(f, head, "d_m", "D_M", "MPa", "settle_s", "avg_m/s", "peak_m/s", "w1_deg/s", "w2_deg/s",
          "T1_Nm", "T2_Nm");
  for (int ps = 0; ps < 2; ++ps)
    for (int i = 0; i < r->nsweep; ++i) print_move(f, &r->sweep[ps][i]);
  fprintf(f, "fastest 1.13 m move: D_M = %.3g m^3/rad at 20.7 MPa, %.3g m^3/rad at 14.9 MPa "
             "(published 4.0e-5)\n\n",
          r->sizing_dm, r->sizing_dm_low);
}

static void csv_num(hs_outfile *f, double v) {
  if (isnan(v)) return;
  if (isinf(v)) hs_outfile_puts(f, v > 0 ? "inf" : "-inf");
  else hs_outfile_printf(f, "%.9g", v);
}

/* Both files through outfile's checked, buffered writes: every write, the close and the
 * rename checked, the reason named, nothing left on failure. */
int hs_repro_write_csv(const char *path, const hs_repro_result *r, hs_error *err) {
  hs_outfile of;
  int rc = hs_outfile_begin(&of, path, err);
  if (rc) return rc;
  hs_outfile_puts(&of, "id,quantity,published,simulated,unit,rel_error,pass\n");
  for (int i = 0; i < r->nrows; ++i) {
    const hs_repro_row *w = &r->rows[i];
    hs_outfile_printf(&of, "%s,\"%s\",", w->id, w->quantity);
    csv_num(&of, w->published);
    hs_outfile_puts(&of, ",");
    csv_num(&of, w->available ? w->simulated : NAN);
    hs_outfile_printf(&of, ",%s,", w->unit);
    csv_num(&of, w->rel_error);
    hs_outfile_printf(&of, ",%d\n", w->pass);
  }
  return hs_outfile_commit(&of, err);
}

int hs_rp_write_sizing_csv(const char *path, const hs_repro_result *r, hs_error *err) {
  hs_outfile of;
  int rc = hs_outfile_begin(&of, path, err);
  if (rc) return rc;
  hs_outfile_puts(&of, "set,supply_Pa,displacement_m3_rad,move_m,t_settle_s,avg_speed_m_s,"
                       "peak_speed_m_s,joint1_speed_rad_s,joint2_speed_rad_s,torque1_N_m,"
                       "torque2_N_m\n");
  for (int set = 0; set < 3; ++set) {
    int n = set == 0 ? r->nenvelope : r->nsweep;
    for (int i = 0; i < n; ++i) {
      const hs_sizing_move *m = set == 0 ? &r->envelope[i] : &r->sweep[set - 1][i];
      hs_outfile_printf(&of, "%s,%.9g,%.9g,%.9g,", set == 0 ? "envelope" : "sweep", m->supply,
                        m->dm, m->displacement);
      const double v[7] = {m->t_settle >= 0.0 ? m->t_settle : INFINITY,
                           m->avg_speed, m->peak_speed, m->joint_speed[0], m->joint_speed[1],
                           m->torque[0], m->torque[1]};
      for (int q = 0; q < 7; ++q) {
        if (q) hs_outfile_puts(&of, ",");
        csv_num(&of, m->ok ? v[q] : NAN);
      }
      hs_outfile_puts(&of, "\n");
    }
  }
  return hs_outfile_commit(&of, err);
}
