/* The plant's named modes and the largest RK4 step each one allows (sim.h).
 *
 * A mode is a small group of states whose coupled dynamics are fast: a valve's coil, its
 * spool (position and rate), each chamber's pressure, the pair of chambers across an
 * actuator's leakage, a joint with its two chambers (the oil spring, or the end stop
 * once the joint is in it), and the column. For every group but the column the
 * group's block of the plant Jacobian is formed by central differences of the pure
 * derivative at the state given, so the check follows the model whatever its
 * parameters (a leak, a stiffer stop, a lighter joint) without a formula per case:
 *   rate   = spectral radius of the block (1/s): its fastest eigenvalue's magnitude,
 *   h_max  = largest h for which the RK4 amplification matrix
 *            R(hJ) = I + hJ + (hJ)^2/2 + (hJ)^3/6 + (hJ)^4/24 has spectral radius <= 1
 *            (+1 % for defective marginal modes such as a free joint's 0, 0); for
 *            Heun (hs_modes_set_stages) R(hJ) = I + hJ + (hJ)^2/2,
 * both by Gelfand's formula rho(A) = lim ||A^k||^(1/k), k = 2^20, evaluated by repeated
 * normalised squaring, and h_max by bisection. The column's block is large, so its
 * bound is hs_column_fastest_rate's closed form (Gershgorin), with RK4's conservative
 * 2.5 on both axes (the region reaches 2.785 on the real, 2.828 on the imaginary axis);
 * Heun's region touches the imaginary axis only at 0, so for it the column's damped
 * oscillators are checked one by one (hs_column_max_stable_step).
 *
 * For AB3 (a multistep method: no amplification matrix of one step) h_max is 6/11 over
 * the block's spectral radius, the radius of the half-disk inside its region (exact on
 * the real axis), and the column's 6/11 over its fastest rate.
 *
 * A block ignores its coupling to the rest of the plant, so its eigenvalues are not the
 * plant's: the scan is a fast, named first check at the start and at events (a stop
 * engaged or released); the running h*lambda estimate of hs_sim_run is the check that
 * sees the coupled plant. */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "hscara/sim.h"

#define MAXB HS_MODE_MAX_STATES

static double inf_norm(int n, double A[MAXB][MAXB]) {
  double best = 0.0;
  for (int i = 0; i < n; ++i) {
    double s = 0.0;
    for (int j = 0; j < n; ++j) s += fabs(A[i][j]);
    if (s > best) best = s;
  }
  return best;
}

static void mat_mul(int n, double A[MAXB][MAXB], double B[MAXB][MAXB], double C[MAXB][MAXB]) {
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      double s = 0.0;
      for (int k = 0; k < n; ++k) s += A[i][k] * B[k][j];
      C[i][j] = s;
    }
}

/* rho(A) ~ ||A^(2^K)||^(1/2^K) = exp(sum_k log(n_k) / 2^k), n_k the norm of the k-th
 * normalised square: no overflow for any magnitude of A. */
static double spectral_radius(int n, double A[MAXB][MAXB]) {
  double B[MAXB][MAXB], C[MAXB][MAXB];
  memcpy(B, A, sizeof B);
  double logr = 0.0, w = 1.0;
  for (int k = 0; k <= 20; ++k) {
    double nk = inf_norm(n, B);
    if (!(nk > 0.0)) return 0.0; /* nilpotent: all eigenvalues 0 */
    if (!isfinite(nk)) return INFINITY;
    logr += w * log(nk);
    w *= 0.5;
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) B[i][j] /= nk;
    mat_mul(n, B, B, C);
    memcpy(B, C, sizeof B);
  }
  return exp(logr);
}

/* Spectral radius of the amplification matrix for step h of the s-stage explicit method
 * of order s (s <= 4: RK4, Heun), the degree-s Taylor polynomial of exp(hJ). */
static double rk_growth(int n, double J[MAXB][MAXB], double h, int stages) {
  double Z[MAXB][MAXB], R[MAXB][MAXB], T[MAXB][MAXB];
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) Z[i][j] = h * J[i][j];
  /* Horner: R = I + Z (I + Z/2 (I + Z/3 (I + Z/4))) for s = 4 */
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) R[i][j] = (i == j) + Z[i][j] / (double)stages;
  for (int d = stages - 1; d >= 1; --d) {
    mat_mul(n, Z, R, T);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) R[i][j] = (i == j) + T[i][j] / d;
  }
  return spectral_radius(n, R);
}

/* Spectral radius of the exact flow exp(hJ) (scaling and squaring of its Taylor series):
 * e^(h max Re lambda). A mode that grows physically (a chamber refilling from near
 * vacuum, where the air model's modulus rises with pressure) grows under RK4 too; only
 * growth beyond the exact flow's is numerical instability. */
static double flow_growth(int n, double J[MAXB][MAXB], double h) {
  double Z[MAXB][MAXB], E[MAXB][MAXB], T[MAXB][MAXB], P[MAXB][MAXB];
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) Z[i][j] = h * J[i][j];
  int sq = 0;
  double nz = inf_norm(n, Z);
  while (nz > 0.25 && sq < 60) {
    nz *= 0.5;
    ++sq;
  }
  const double scale = ldexp(1.0, -sq);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      Z[i][j] *= scale;
      E[i][j] = (i == j) + Z[i][j];
      P[i][j] = Z[i][j];
    }
  for (int k = 2; k <= 14; ++k) {
    mat_mul(n, P, Z, T);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        P[i][j] = T[i][j] / k;
        E[i][j] += P[i][j];
      }
  }
  for (int k = 0; k < sq; ++k) {
    mat_mul(n, E, E, T);
    memcpy(E, T, sizeof E);
  }
  return spectral_radius(n, E);
}

static int rk_stable(int n, double J[MAXB][MAXB], double h, int stages) {
  const double g = rk_growth(n, J, h, stages);
  if (g <= 1.0 + 1e-4) return 1; /* the common case: no need for the exact flow */
  return g <= (1.0 + 1e-4) * fmax(1.0, flow_growth(n, J, h));
}

/* AB3's region contains the half-disk |z| <= 6/11, Re z <= 0: its boundary locus (sim.h,
 * hs_ab3_root_max) is in the right half-plane near 0 (z ~ i theta + 3/8 theta^4) and
 * its arc in the left half-plane is nearest to 0 at theta = pi, z = -6/11. */
#define HS_AB3_RADIUS (6.0 / 11.0)

double hs_ab3_root_max(double re, double im) {
  /* the monic cubic zeta^3 + c2 zeta^2 + c1 zeta + c0, its roots by the Weierstrass
   * (Durand-Kerner) iteration */
  const double complex z = re + im * I;
  const double complex c2 = -(1.0 + 23.0 * z / 12.0), c1 = 16.0 * z / 12.0, c0 = -5.0 * z / 12.0;
  double complex r[3] = {1.0, 0.4 + 0.9 * I, -0.65 + 0.72 * I};
  for (int it = 0; it < 500; ++it) {
    double moved = 0.0;
    for (int k = 0; k < 3; ++k) {
      const double complex p = ((r[k] + c2) * r[k] + c1) * r[k] + c0;
      double complex d = 1.0;
      for (int j = 0; j < 3; ++j)
        if (j != k) d *= r[k] - r[j];
      if (d == 0.0) d = 1e-300;
      const double complex step = p / d;
      r[k] -= step;
      moved = fmax(moved, cabs(step));
    }
    if (moved < 1e-15) break;
  }
  return fmax(cabs(r[0]), fmax(cabs(r[1]), cabs(r[2])));
}

double hs_rk_max_stable_step(int n, double J[HS_MODE_MAX_STATES][HS_MODE_MAX_STATES],
                             int stages, double *rate) {
  const double r = spectral_radius(n, J);
  if (rate) *rate = r;
  if (!(r > 0.0)) return INFINITY;
  if (!isfinite(r)) return 0.0;
  /* AB3: the step that keeps every h lambda in its half-disk (exact for the real modes:
   * the coil, a chamber, a friction's smoothing; a little short for an oscillatory one) */
  if (stages == HS_MODES_AB3) return HS_AB3_RADIUS / r;
  /* the regions of Heun and RK4 lie inside |z| < 3 */
  double lo = 0.0, hi = 3.2 / r;
  if (rk_stable(n, J, hi, stages)) return INFINITY; /* e.g. only eigenvalues at 0 */
  for (int it = 0; it < 24; ++it) { /* 3.2/r / 2^24: 2e-7 of the step */
    double mid = 0.5 * (lo + hi);
    if (rk_stable(n, J, mid, stages)) lo = mid;
    else hi = mid;
  }
  return lo;
}

double hs_rk4_max_stable_step(int n, double J[HS_MODE_MAX_STATES][HS_MODE_MAX_STATES],
                              double *rate) {
  return hs_rk_max_stable_step(n, J, 4, rate);
}

/* |R(z)|^2 of the s-stage method's amplification polynomial at the complex z = a + ib. */
static double poly_growth2(double a, double b, int stages) {
  double re = 1.0, im = 0.0; /* Horner from z/s down, as rk_growth */
  for (int d = stages; d >= 1; --d) {
    const double pr = (a * re - b * im) / d, pi = (a * im + b * re) / d;
    re = 1.0 + pr;
    im = pi;
  }
  return re * re + im * im;
}

/* The column's modes are damped oscillators m (s^2 + 2 zeta w s + w^2) = 0 with every
 * undamped w in (0, w_max] (hs_column.w_max) and zeta = tau_d w / 2 (Kelvin-Voigt, the
 * segments and the default modal damping: proportional, so exact per mode) or the one
 * damping ratio of every mode. Stable at h if both roots z = h s of every such mode are
 * inside the region, checked on w log-spaced over six decades below w_max (below them
 * the Kelvin-Voigt condition is independent of w and the ratio one holds a fortiori). */
#define HS_COL_GRID 600
static int column_stable(const hs_column *c, double h, int stages) {
  const int kv = c->model == HS_COLUMN_SEGMENTS ||
                 c->p.modal_damping == HS_COLUMN_DAMPING_KELVIN_VOIGT;
  const double step = pow(10.0, 6.0 / HS_COL_GRID);
  double w = c->w_max * 1e-6;
  for (int g = 0; g <= HS_COL_GRID; ++g, w *= step) {
    if (g == HS_COL_GRID) w = c->w_max; /* the top exactly, whatever the rounding */
    const double zeta = kv ? 0.5 * c->p.damping_time * w : c->p.damping_ratio;
    int ok;
    if (zeta < 1.0) {
      ok = poly_growth2(-h * w * zeta, h * w * sqrt(1.0 - zeta * zeta), stages) <= 1.0 + 1e-12;
    } else {
      const double d = sqrt(zeta * zeta - 1.0);
      ok = poly_growth2(-h * w * (zeta + d), 0.0, stages) <= 1.0 + 1e-12 &&
           poly_growth2(-h * w * (zeta - d), 0.0, stages) <= 1.0 + 1e-12;
    }
    if (!ok) return 0;
  }
  return 1;
}

double hs_column_max_stable_step(const hs_column *c, int stages) {
  const double rate = hs_column_fastest_rate(c);
  if (!(rate > 0.0)) return INFINITY;
  /* RK4: 2.5 / |lambda|max whatever the damping, inside its region on both axes
   * (2.785 on the real, 2.828 on the imaginary axis) */
  if (stages == 4) return 2.5 / rate;
  if (stages == HS_MODES_AB3) return HS_AB3_RADIUS / rate; /* as for a block */
  /* Heun's region touches the imaginary axis only at 0: the damping decides. Never
   * beyond its real-axis limit 2 / |lambda|max (the bound also holds eigenvalues the
   * oscillators above miss: a damping ratio per mode is not proportional damping) */
  double lo = 0.0, hi = 2.0 / rate;
  if (column_stable(c, hi, stages)) return hi;
  if (!column_stable(c, 1e-12 * hi, stages)) return 0.0; /* undamped modes */
  for (int it = 0; it < 30; ++it) {
    double mid = 0.5 * (lo + hi);
    if (column_stable(c, mid, stages)) lo = mid;
    else hi = mid;
  }
  return lo;
}

/* ---------------------------------------------------------------- the mode table */

static void add_group(hs_modes *md, const char *name, int kind, int joint, int n,
                      const int *idx) {
  if (md->ngroups >= HS_MODE_MAX_GROUPS) return;
  hs_mode_group *g = &md->group[md->ngroups++];
  snprintf(g->name, sizeof g->name, "%s", name);
  g->kind = kind;
  g->joint = joint;
  g->n = n;
  for (int i = 0; i < n; ++i) g->idx[i] = idx[i];
}

/* The groups, from the state table (the components' declarations, common.h): for each
 * part (joint) in turn, then the plant's shared parts (the supply node; the column has
 * its closed form), the groups of each kind in the order of enum hs_mode_kind: the
 * states of one part, kind and mode name form one group (a coil; a spool with its rate;
 * one chamber), and each part's chambers together form its leak group, its joint's
 * states with its chambers its joint group (the oil spring against the inertia). */
static void add_composite(hs_modes *md, const hs_model *m, int part, int kind) {
  int ix[HS_MODE_MAX_STATES], n = 0, nch = 0;
  for (int i = 0; i < m->nx && n < HS_MODE_MAX_STATES; ++i) {
    const hs_state_info *s = &m->states[i];
    if (s->part != part) continue;
    if (s->mode == HS_MODE_CHAMBER) ++nch;
    if (s->mode == HS_MODE_CHAMBER || (kind == HS_MODE_JOINT && s->mode == HS_MODE_JOINT))
      ix[n++] = i;
  }
  if (kind == HS_MODE_LEAK && nch >= 2) {
    char name[HS_MODE_NAME_LEN];
    snprintf(name, sizeof name, "chambers %dA-%dB across the leakage", part + 1, part + 1);
    add_group(md, name, HS_MODE_LEAK, part, n, ix);
  } else if (kind == HS_MODE_JOINT && n > nch) {
    /* named at scan time: the oil spring, or the end stop while the joint is in it; the
     * joint's angle and speed come first (the table's order: q, qd, then the chambers) */
    add_group(md, "joint", HS_MODE_JOINT, part, n, ix);
  }
}

void hs_modes_init(hs_modes *md, const hs_model *m) {
  memset(md, 0, sizeof *md);
  md->model = m;
  md->stages = 4;
  md->column_h_max = m->compliant ? hs_column_max_stable_step(&m->column, 4) : INFINITY;
  int nparts = 0;
  for (int i = 0; i < m->nx; ++i)
    if (m->states[i].part + 1 > nparts) nparts = m->states[i].part + 1;
  for (int pass = 0; pass <= nparts; ++pass) {
    const int part = pass < nparts ? pass : -1;
    for (int kind = 0; kind < HS_MODE_NKINDS; ++kind) {
      if (kind == HS_MODE_COLUMN) continue; /* its closed form (hs_column_max_stable_step) */
      if (kind == HS_MODE_LEAK || kind == HS_MODE_JOINT) {
        if (part >= 0) add_composite(md, m, part, kind);
        continue;
      }
      /* one group per mode name, in the order of its first state */
      for (int i = 0; i < m->nx; ++i) {
        const hs_state_info *s = &m->states[i];
        if (s->part != part || s->mode != kind) continue;
        int seen = 0;
        for (int k = 0; k < i && !seen; ++k)
          seen = m->states[k].part == part && m->states[k].mode == kind &&
                 strcmp(m->states[k].mode_name, s->mode_name) == 0;
        if (seen) continue;
        int ix[HS_MODE_MAX_STATES], n = 0;
        for (int k = i; k < m->nx && n < HS_MODE_MAX_STATES; ++k)
          if (m->states[k].part == part && m->states[k].mode == kind &&
              strcmp(m->states[k].mode_name, s->mode_name) == 0)
            ix[n++] = k;
        add_group(md, s->mode_name, kind, part, n, ix);
      }
    }
  }
}

void hs_modes_set_stages(hs_modes *md, int stages) {
  if (stages == md->stages) return;
  md->stages = stages;
  md->column_h_max =
      md->model->compliant ? hs_column_max_stable_step(&md->model->column, stages) : INFINITY;
}

int hs_joint_in_stop(const hs_model *m, const double *x, int i) {
  if (i < 0 || i >= m->njoints) return 0; /* joint 2 held rigid */
  const hs_actuator_params *ap = &m->actuator[i].p;
  if (ap->stop_stiffness <= 0.0 && ap->stop_damping <= 0.0) return 0;
  const double th = x[m->off_theta[i]];
  return th > ap->angle_max ? 1 : (th < ap->angle_min ? -1 : 0);
}

void hs_mode_group_name(const hs_modes *md, const hs_mode_group *g, const double *x,
                        char *buf, size_t len) {
  if (g->kind == HS_MODE_JOINT) {
    if (hs_joint_in_stop(md->model, x, g->joint))
      snprintf(buf, len, "joint %d end stop", g->joint + 1);
    else
      snprintf(buf, len, "joint %d on its oil column", g->joint + 1);
  } else {
    snprintf(buf, len, "%s", g->name);
  }
}

/* Nominal magnitude of state i: the scale of a difference step and of the weighted
 * norms (sim.h's CVODE tolerance scales). */
double hs_state_nominal(const hs_model *m, int i) { return m->states[i].scale; }

/* The slope dT_f/dw (N m s/rad) of actuator i's Coulomb and Stribeck friction at speed w:
 * the regularised sign(w) = tanh(w / w_reg) is steepest at w = 0, Tc / w_reg there. */
static double coulomb_slope(const hs_actuator_params *p, double w) {
  if (!(p->coulomb > 0.0 || p->stiction > 0.0)) return 0.0;
  double level = p->coulomb, dlevel = 0.0;
  if (p->stiction > p->coulomb) {
    const double r = w / p->stribeck_speed, e = exp(-r * r);
    level += (p->stiction - p->coulomb) * e;
    dlevel = -2.0 * r / p->stribeck_speed * (p->stiction - p->coulomb) * e;
  }
  const double th = tanh(w / p->friction_reg_speed);
  return level * (1.0 - th * th) / p->friction_reg_speed + dlevel * th;
}

/* A joint's mode (not in its stop) is the friction's regularisation when the joint's
 * speed feeds back on itself at about the mode's rate (the block's dw'/dw) and the
 * friction's slope is most of that damping: then the step it needs is set by w_reg. */
static int friction_dominates(const hs_model *m, const double *x, int i, double jww,
                              double rate) {
  const hs_actuator_params *ap = &m->actuator[i].p;
  const double w = x[m->off_omega[i]];
  const double cf = coulomb_slope(ap, w);
  return cf > ap->viscous && -jww >= 0.5 * rate;
}

int hs_modes_scan(hs_modes *md, const double *x, const double u[2], double *work,
                  hs_mode_result *worst, int *nresults, hs_mode_result *all) {
  const hs_model *m = md->model;
  const int nx = m->nx;
  double *xp = work, *fp = work + nx, *fm = work + 2 * nx;
  double J[HS_MODE_MAX_GROUPS][MAXB][MAXB];
  memset(J, 0, sizeof J);
  memcpy(xp, x, sizeof(double) * (size_t)nx);
  /* a joint in its stop: linearise a little inside it and at rest, so that the
   * differences neither straddle the stop's edge nor find the one-sided damper let go
   * (on the rebound it never pulls): the engaged stop is the mode that limits the step */
  for (int i = 0; i < m->njoints; ++i) {
    const int st = hs_joint_in_stop(m, x, i), j = m->off_theta[i];
    const hs_actuator_params *ap = &m->actuator[i].p;
    if (st) xp[m->off_omega[i]] = 0.0;
    if (st > 0 && xp[j] < ap->angle_max + 1e-4) xp[j] = ap->angle_max + 1e-4;
    if (st < 0 && xp[j] > ap->angle_min - 1e-4) xp[j] = ap->angle_min - 1e-4;
  }
  x = xp; /* the base point from here on (restored after each difference) */
  double xj0;
  /* central differences, one state column at a time, filling every group that has it */
  for (int gi = 0; gi < md->ngroups; ++gi) {
    const hs_mode_group *g = &md->group[gi];
    for (int b = 0; b < g->n; ++b) {
      const int j = g->idx[b];
      xj0 = xp[j];
      const double d = 1e-6 * fmax(fabs(xj0), hs_state_nominal(m, j));
      xp[j] = xj0 + d;
      int rc = hs_plant_deriv(m, 0.0, xp, u, fp, NULL);
      xp[j] = xj0 - d;
      if (!rc) rc = hs_plant_deriv(m, 0.0, xp, u, fm, NULL);
      xp[j] = xj0;
      if (rc) return rc;
      for (int a = 0; a < g->n; ++a) {
        const int r = g->idx[a];
        J[gi][a][b] = (fp[r] - fm[r]) / (2.0 * d);
      }
    }
  }
  hs_mode_result best = {"", 0.0, INFINITY, 0};
  int k = 0;
  for (int gi = 0; gi <= md->ngroups; ++gi) {
    hs_mode_result r;
    r.friction = 0;
    if (gi < md->ngroups) {
      const hs_mode_group *g = &md->group[gi];
      r.h_max = hs_rk_max_stable_step(g->n, J[gi], md->stages, &r.rate);
      hs_mode_group_name(md, g, x, r.name, sizeof r.name);
      if (g->kind == HS_MODE_JOINT && !hs_joint_in_stop(m, x, g->joint) &&
          friction_dominates(m, x, g->joint, J[gi][1][1], r.rate)) {
        const hs_actuator_params *ap = &m->actuator[g->joint].p;
        r.friction = g->joint + 1;
        snprintf(r.name, sizeof r.name, "Coulomb friction smoothing of actuator %d "
                 "(coulomb_N_m = %g N m, smoothing speed %g rad/s)", g->joint + 1,
                 ap->coulomb, ap->friction_reg_speed);
      }
    } else {
      if (!m->compliant) break;
      r.rate = hs_column_fastest_rate(&m->column);
      r.h_max = md->column_h_max;
      if (m->column.model == HS_COLUMN_MODAL)
        snprintf(r.name, sizeof r.name, "column torsion modes (%d modes)", m->column.nmodes);
      else
        snprintf(r.name, sizeof r.name, "column torsion modes (%d segments)", m->column.n);
    }
    if (all && nresults && k < HS_MODE_MAX_GROUPS + 1) all[k] = r;
    ++k;
    /* a group inside a larger one (a chamber pair inside its joint's group) keeps the
     * name when the larger adds nothing faster: the simpler explanation */
    if (r.h_max < 0.95 * best.h_max) best = r;
  }
  if (nresults) *nresults = k;
  if (worst) *worst = best;
  return 0;
}
