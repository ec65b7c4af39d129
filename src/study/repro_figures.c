/* The papers' figures redrawn from the reproduction's records (PNG through
 * hs_plot_png_text: checked complete, with provenance text chunks naming the presets). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/plot.h"
#include "repro.h"

typedef struct figs {
  repro_ctx *c;
  double *mem[128];
  int nmem;
  int rc;              /* first error */
  hs_error err;
} figs;

static double *keep(figs *f, double *v) {
  if (!v) return NULL;
  if (f->nmem >= (int)(sizeof f->mem / sizeof f->mem[0])) {
    free(v);
    return NULL;
  }
  f->mem[f->nmem++] = v;
  return v;
}

static double *col_of(figs *f, const repro_run *u, int col, double scale) {
  return keep(f, hs_rp_rec_column(hs_experiment_record(u->e), col, scale));
}

/* Rows of u's record with t <= t_max. */
static int rows_until(const repro_run *u, double t_max) {
  const hs_record *rec = hs_experiment_record(u->e);
  long n = 0;
  while (n < rec->nrow && rec->data[n * rec->ncol + HS_REC_T] <= t_max + 1e-12) ++n;
  return (int)n;
}

static hs_series ser(const double *x, const double *y, int n, const char *label, int style,
                     int color) {
  hs_series s = {x, y, n, label, style, color};
  return s;
}

/* scenarios: the presets whose runs the figure shows (its scenario_name text chunk). */
static void fig_write(figs *f, const char *file, const char *scenarios, int w, int h,
                      const hs_panel *p, int np, int ncols) {
  for (int k = 0; k < np; ++k)
    for (int s = 0; s < p[k].nseries; ++s)
      if ((!p[k].series[s].x || !p[k].series[s].y) && p[k].series[s].n > 0) {
        if (!f->rc) f->rc = hs_error_set(&f->err, HS_ENOMEM, "figure %s: out of memory", file);
        return;
      }
  char path[4096];
  snprintf(path, sizeof path, "%s/%s", f->c->o->out_dir, file);
  hs_error err = {0};
  const hs_png_text text[2] = {{"Title", p[0].title ? p[0].title : file},
                               {"scenario_name", scenarios}};
  if (hs_plot_png_text(path, w, h, p, np, ncols, text, 2, &err) != HS_OK) {
    if (!f->rc) {
      f->rc = err.code;
      f->err = err;
    }
    hs_rp_progress(f->c, "figure %s FAILED: %s", file, err.msg);
    return;
  }
  ++f->c->r->nfigures;
  hs_rp_progress(f->c, "wrote %s", path);
}

static void figs_line(figs *f, const repro_run *conv, const repro_run *comp, const repro_run *damped) {
  if (!conv->ok || !comp->ok) return;
  const repro_run *u[2] = {comp, conv};
  const char *which[2] = {"compensated", "conventional"};
  const int n[2] = {(int)hs_experiment_record(comp->e)->nrow,
                    (int)hs_experiment_record(conv->e)->nrow};
  double *t[2];
  for (int k = 0; k < 2; ++k) t[k] = col_of(f, u[k], HS_REC_T, 1.0);
  /* Fig. 13: twist */
  hs_series tw[3] = {ser(t[1], col_of(f, conv, HS_REC_TWIST, RAD2DEG), n[1], "conventional", 0, 2),
                     ser(t[0], col_of(f, comp, HS_REC_TWIST, RAD2DEG), n[0], "compensated", 0, 1),
                     {0}};
  int ntw = 2;
  if (damped->ok) {
    const int nd = (int)hs_experiment_record(damped->e)->nrow;
    tw[ntw++] = ser(col_of(f, damped, HS_REC_T, 1.0), col_of(f, damped, HS_REC_TWIST, RAD2DEG),
                    nd, "reversed, damping (line-damped)", HS_LINE_DASHED, 3);
  }
  hs_panel p13 = {"Fig. 13 (paper 000): angle of twist of the support column", "time t (s)",
                  "twist phi (deg)", tw, ntw, 0};
  fig_write(f, "fig000_13_twist.png",
            damped->ok ? PRESET_CONV ", " PRESET_COMP ", " PRESET_DAMPED
                       : PRESET_CONV ", " PRESET_COMP,
            1000, 550, &p13, 1, 1);
  /* Figs. 14, 15: joint angles against their set points */
  for (int j = 0; j < 2; ++j) {
    hs_series s[2][2];
    hs_panel p[2];
    char title[2][96], ylab[64];
    snprintf(ylab, sizeof ylab, "joint %d angle theta%d (deg)", j + 1, j + 1);
    for (int k = 0; k < 2; ++k) {
      int spcol = k == 0 ? HS_REC_THETA1_SP + j : HS_REC_THETA1_REF + j;
      s[k][0] = ser(t[k], col_of(f, u[k], spcol, RAD2DEG), n[k],
                    k == 0 ? "modified set point" : "set point", HS_LINE_DASHED, 2);
      s[k][1] = ser(t[k], col_of(f, u[k], HS_REC_THETA1 + j, RAD2DEG), n[k], "actual", 0, 1);
      snprintf(title[k], sizeof title[k], "Fig. %d(%c) (paper 000): joint %d, %s", 14 + j,
               'a' + k, j + 1, which[k]);
      hs_panel pk = {title[k], "time t (s)", ylab, s[k], 2, 0};
      p[k] = pk;
    }
    fig_write(f, j == 0 ? "fig000_14_joint1.png" : "fig000_15_joint2.png",
              PRESET_CONV ", " PRESET_COMP, 1000, 1000, p, 2, 1);
  }
  /* Figs. 16, 17: EE x and y: desired, actual, encoder-implied */
  for (int ax = 0; ax < 2; ++ax) {
    hs_series s[2][3];
    hs_panel p[2];
    char title[2][96], ylab[64];
    snprintf(ylab, sizeof ylab, "EE %c position (mm)", ax ? 'y' : 'x');
    for (int k = 0; k < 2; ++k) {
      s[k][0] = ser(t[k], col_of(f, u[k], HS_REC_X_REF + ax, 1e3), n[k], "desired", HS_LINE_DASHED, 0);
      s[k][1] = ser(t[k], col_of(f, u[k], HS_REC_X_EE + ax, 1e3), n[k], "actual", 0, 1);
      s[k][2] = ser(t[k], col_of(f, u[k], HS_REC_X_ENC + ax, 1e3), n[k], "encoder-implied",
                    HS_LINE_DOTTED, 2);
      snprintf(title[k], sizeof title[k], "Fig. %d(%c) (paper 000): EE %c, %s", 16 + ax, 'a' + k,
               ax ? 'y' : 'x', which[k]);
      hs_panel pk = {title[k], "time t (s)", ylab, s[k], 3, 0};
      p[k] = pk;
    }
    fig_write(f, ax == 0 ? "fig000_16_x.png" : "fig000_17_y.png", PRESET_CONV ", " PRESET_COMP,
              1000, 1000, p, 2, 1);
  }
  /* Fig. 18: the path in the workspace */
  hs_series path[3] = {
      ser(col_of(f, comp, HS_REC_X_REF, 1.0), col_of(f, comp, HS_REC_Y_REF, 1.0), n[0], "desired",
          HS_LINE_DASHED, 0),
      ser(col_of(f, conv, HS_REC_X_EE, 1.0), col_of(f, conv, HS_REC_Y_EE, 1.0), n[1],
          "actual, conventional", 0, 2),
      ser(col_of(f, comp, HS_REC_X_EE, 1.0), col_of(f, comp, HS_REC_Y_EE, 1.0), n[0],
          "actual, compensated", 0, 1)};
  hs_panel p18 = {"Fig. 18 (paper 000): EE path in the workspace", "x (m)", "y (m)", path, 3, 1};
  fig_write(f, "fig000_18_path.png", PRESET_CONV ", " PRESET_COMP, 900, 900, &p18, 1, 1);
}

static void figs_arm(figs *f, const repro_run *arm) {
  if (!arm->ok) return;
  int n = rows_until(arm, 0.4);
  double *t = col_of(f, arm, HS_REC_T, 1.0);
  hs_series s[2] = {ser(t, col_of(f, arm, HS_REC_TORQUE1, 1.0), n, "T1 (joint 1)", 0, 1),
                    ser(t, col_of(f, arm, HS_REC_TORQUE2, 1.0), n, "T2 (joint 2)", 0, 2)};
  hs_panel p = {"Fig. 4 (paper 001): actuator torque, step (0.9, 0) -> (0.5, 0.6) m",
                "time t (s)", "hydraulic torque D_M (pa - pb) (N m)", s, 2, 0};
  fig_write(f, "fig001_04_torque.png", PRESET_ARM, 1000, 550, &p, 1, 1);
}

static void figs_rig(figs *f, const repro_run sim[3], const repro_run exp_[3]) {
  hs_series s[6][3];
  hs_panel p[6];
  char title[6][96];
  int any = 0;
  for (int i = 0; i < 3; ++i) {
    int ns = 0, nt = 0;
    hs_series *pos = s[2 * i], *tq = s[2 * i + 1];
    if (sim[i].ok) {
      int n = rows_until(&sim[i], 0.5);
      double *t = col_of(f, &sim[i], HS_REC_T, 1.0);
      pos[ns++] = ser(t, col_of(f, &sim[i], HS_REC_THETA1_REF, RAD2DEG), n, "reference",
                      HS_LINE_DASHED, 0);
      pos[ns++] = ser(t, col_of(f, &sim[i], HS_REC_THETA1, RAD2DEG), n, "simulation", 0, 1);
      tq[nt++] = ser(t, col_of(f, &sim[i], HS_REC_TORQUE1, 1.0), n, "simulation", 0, 1);
      any = 1;
    }
    if (exp_[i].ok) {
      int n = rows_until(&exp_[i], 0.5);
      double *t = col_of(f, &exp_[i], HS_REC_T, 1.0);
      pos[ns++] = ser(t, col_of(f, &exp_[i], HS_REC_THETA1, RAD2DEG), n, "experiment variant", 0, 2);
      tq[nt++] = ser(t, col_of(f, &exp_[i], HS_REC_TORQUE1, 1.0), n, "experiment variant", 0, 2);
      any = 1;
    }
    snprintf(title[2 * i], sizeof title[0], "Fig. 7(%c) (paper 001): C%d position", 'a' + 2 * i, i + 1);
    snprintf(title[2 * i + 1], sizeof title[0], "Fig. 7(%c) (paper 001): C%d torque", 'b' + 2 * i,
             i + 1);
    hs_panel a = {title[2 * i], "time t (s)", "joint angle (deg)", pos, ns, 0};
    hs_panel b = {title[2 * i + 1], "time t (s)", "torque (N m)", tq, nt, 0};
    p[2 * i] = a;
    p[2 * i + 1] = b;
  }
  if (any)
    fig_write(f, "fig001_07_rig.png", "rig-p1, rig-p2, rig-p3, rig-exp-p1, rig-exp-p2, rig-exp-p3",
              1300, 1300, p, 6, 2);
}

static void figs_sizing(figs *f) {
  const hs_repro_result *r = f->c->r;
  if (r->nenvelope == 0) return;
  /* Fig. 3 */
  double *d = keep(f, malloc(sizeof(double) * HS_SIZING_MAX_MOVES));
  double *va = keep(f, malloc(sizeof(double) * HS_SIZING_MAX_MOVES));
  double *vp = keep(f, malloc(sizeof(double) * HS_SIZING_MAX_MOVES));
  if (!d || !va || !vp) return;
  for (int k = 0; k < r->nenvelope; ++k) {
    d[k] = r->envelope[k].displacement;
    va[k] = r->envelope[k].avg_speed;
    vp[k] = r->envelope[k].peak_speed;
  }
  const int ne = r->nenvelope;
  hs_series s3[4] = {ser(d, vp, ne, "peak EE speed", 0, 2), ser(d, vp, ne, NULL, HS_LINE_POINTS, 2),
                     ser(d, va, ne, "average EE speed", 0, 1),
                     ser(d, va, ne, NULL, HS_LINE_POINTS, 1)};
  hs_panel p3 = {"Fig. 3 (paper 001): EE speed of step moves, D_M 4e-5 m^3/rad, 20.7 MPa",
                 "EE displacement (m)", "EE speed (m/s)", s3, 4, 0};
  fig_write(f, "fig001_03_speed.png", PRESET_SIZING " (sizing study)", 1000, 600, &p3, 1, 1);
  /* sizing: speed, torque and joint speed against D_M at both pressures */
  const int n = r->nsweep;
  if (n == 0) return;
  double *x = keep(f, malloc(sizeof(double) * HS_SIZING_MAX_DM));
  double *y[2][6];
  for (int ps = 0; ps < 2; ++ps)
    for (int q = 0; q < 6; ++q) y[ps][q] = keep(f, malloc(sizeof(double) * HS_SIZING_MAX_DM));
  for (int ps = 0; ps < 2; ++ps)
    for (int q = 0; q < 6; ++q)
      if (!y[ps][q]) return;
  if (!x) return;
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (int i = 0; i < n; ++i) {
    x[i] = 1e5 * r->sweep[1][i].dm;
    for (int ps = 0; ps < 2; ++ps) {
      const hs_sizing_move *m = &r->sweep[ps][i];
      const double v[6] = {m->avg_speed, m->peak_speed, m->torque[0], m->torque[1],
                           m->joint_speed[0] * RAD2DEG, m->joint_speed[1] * RAD2DEG};
      for (int q = 0; q < 6; ++q) {
        y[ps][q][i] = v[q];
        int pan = q < 2 ? 0 : (q < 4 ? 1 : 2);
        if (isfinite(v[q])) {
          lo[pan] = fmin(lo[pan], v[q]);
          hi[pan] = fmax(hi[pan], v[q]);
        }
      }
    }
  }
  double *mx = keep(f, malloc(sizeof(double) * 2)), *my[3];
  for (int pan = 0; pan < 3; ++pan) {
    my[pan] = keep(f, malloc(sizeof(double) * 2));
    if (!my[pan]) return;
    my[pan][0] = isfinite(lo[pan]) ? lo[pan] : 0.0;
    my[pan][1] = isfinite(hi[pan]) ? hi[pan] : 1.0;
  }
  if (!mx) return;
  mx[0] = mx[1] = 1e5 * DM_PUBLISHED;
  const char *ps_label[2][2] = {{"average, 14.9 MPa", "average, 20.7 MPa"},
                                {"peak, 14.9 MPa", "peak, 20.7 MPa"}};
  hs_series sv[5] = {ser(x, y[1][0], n, ps_label[0][1], 0, 1), ser(x, y[0][0], n, ps_label[0][0], 0, 2),
                     ser(x, y[1][1], n, ps_label[1][1], HS_LINE_DASHED, 1),
                     ser(x, y[0][1], n, ps_label[1][0], HS_LINE_DASHED, 2),
                     ser(mx, my[0], 2, "published 4.0e-5", HS_LINE_DOTTED, 0)};
  hs_panel pv = {"Sizing: EE speed of the 1.13 m move against actuator displacement",
                 "actuator displacement D_M (1e-5 m^3/rad)", "EE speed (m/s)", sv, 5, 0};
  fig_write(f, "sizing_speed_dm.png", PRESET_SIZING " (sizing study)", 1000, 600, &pv, 1, 1);
  hs_series st[5] = {ser(x, y[1][2], n, "T1, 20.7 MPa", 0, 1), ser(x, y[0][2], n, "T1, 14.9 MPa", 0, 2),
                     ser(x, y[1][3], n, "T2, 20.7 MPa", HS_LINE_DASHED, 1),
                     ser(x, y[0][3], n, "T2, 14.9 MPa", HS_LINE_DASHED, 2),
                     ser(mx, my[1], 2, "published 4.0e-5", HS_LINE_DOTTED, 0)};
  hs_series sw[5] = {ser(x, y[1][4], n, "joint 1, 20.7 MPa", 0, 1),
                     ser(x, y[0][4], n, "joint 1, 14.9 MPa", 0, 2),
                     ser(x, y[1][5], n, "joint 2, 20.7 MPa", HS_LINE_DASHED, 1),
                     ser(x, y[0][5], n, "joint 2, 14.9 MPa", HS_LINE_DASHED, 2),
                     ser(mx, my[2], 2, "published 4.0e-5", HS_LINE_DOTTED, 0)};
  hs_panel pt[2] = {{"Sizing: peak |torque| of the 1.13 m move", "actuator displacement D_M (1e-5 m^3/rad)",
                     "peak |torque| (N m)", st, 5, 0},
                    {"Sizing: peak joint speed of the 1.13 m move",
                     "actuator displacement D_M (1e-5 m^3/rad)", "peak joint speed (deg/s)", sw, 5, 0}};
  fig_write(f, "sizing_torque_dm.png", PRESET_SIZING " (sizing study)", 1000, 1000, pt, 2, 1);
}

int hs_rp_figures(repro_ctx *c, const repro_run *conv, const repro_run *comp,
                  const repro_run *damped, const repro_run *arm, const repro_run sim[3],
                  const repro_run exp_[3], hs_error *err) {
  figs f;
  memset(&f, 0, sizeof f);
  f.c = c;
  figs_line(&f, conv, comp, damped);
  figs_arm(&f, arm);
  figs_rig(&f, sim, exp_);
  figs_sizing(&f);
  for (int k = 0; k < f.nmem; ++k) free(f.mem[k]);
  if (f.rc && err) *err = f.err;
  return f.rc;
}
