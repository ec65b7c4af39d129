/* Linearisation of the plant and of the closed joint loops; modes, RK4 step bound and
 * frequency responses (linearize.h). */
#include "hscara/linearize.h"
#include "hscara/handles.h"

#include <complex.h>
#include <float.h>
#include <lapacke.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ------------------------------------------------------------------ allocation */

static hs_linear *linear_alloc(int nx, int nu, int ny, hs_error *err) {
  hs_linear *l = calloc(1, sizeof *l);
  if (!l) goto fail;
  l->nx = nx;
  l->nu = nu;
  l->ny = ny;
  const size_t sx = (size_t)nx, su = (size_t)nu, sy = (size_t)ny;
  l->x0 = calloc(sx, sizeof(double));
  l->u0 = calloc(su, sizeof(double));
  l->A = calloc(sx * sx, sizeof(double));
  l->B = calloc(sx * su, sizeof(double));
  l->C = calloc(sy * sx, sizeof(double));
  l->D = calloc(sy * su, sizeof(double));
  l->states = calloc(sx, sizeof *l->states);
  l->inputs = calloc(su, sizeof *l->inputs);
  l->outputs = calloc(sy, sizeof *l->outputs);
  if (l->x0 && l->u0 && l->A && l->B && l->C && l->D && l->states && l->inputs && l->outputs)
    return l;
fail:
  hs_linear_free(&l);
  hs_error_set(err, HS_ENOMEM, "linearize: cannot allocate a %d-state model", nx);
  return NULL;
}

void hs_linear_free(hs_linear **l) {
  if (!l || !*l) return;
  hs_linear *p = *l;
  free(p->x0);
  free(p->u0);
  free(p->A);
  free(p->B);
  free(p->C);
  free(p->D);
  free(p->states);
  free(p->inputs);
  free(p->outputs);
  free(p);
  *l = NULL;
}

static void set_info(hs_state_info *s, const char *name, const char *unit) {
  snprintf(s->name, sizeof s->name, "%s", name);
  s->unit = unit;
}

static int find_info(const hs_state_info *s, int n, const char *name) {
  if (!name) return -1;
  for (int i = 0; i < n; ++i)
    if (strcmp(s[i].name, name) == 0) return i;
  return -1;
}
int hs_linear_input_index(const hs_linear *l, const char *name) {
  return find_info(l->inputs, l->nu, name);
}
int hs_linear_output_index(const hs_linear *l, const char *name) {
  return find_info(l->outputs, l->ny, name);
}
int hs_linear_state_index(const hs_linear *l, const char *name) {
  return find_info(l->states, l->nx, name);
}

/* ------------------------------------------------------------------ plant */

/* Plant outputs: theta1, theta2, spool1, spool2 (and phi): the selected states. */
static int plant_outputs(const hs_model *m, int *idx) {
  static const char *const names[] = {"theta1", "theta2", "spool1", "spool2", "phi"};
  int ny = 0;
  for (int k = 0; k < 5; ++k) {
    int i = hs_model_state_index(m, names[k]);
    if (i >= 0) idx[ny++] = i;
  }
  return ny;
}

/* Central-difference A (n x n) and B (n x 2) of hs_plant_deriv at (x, u), into
 * caller-sized row-major arrays with leading dimensions lda, ldb. */
static int plant_jacobians(const hs_model *m, double t, const double *x, const double u[2],
                           double *A, int lda, double *B, int ldb, hs_error *err) {
  const int n = m->nx;
  double *xp = malloc(3 * (size_t)n * sizeof *xp);
  if (!xp) return hs_error_set(err, HS_ENOMEM, "linearize: cannot allocate %d states", n);
  double *fp = xp + n, *fm = fp + n;
  const double rel = cbrt(DBL_EPSILON);
  memcpy(xp, x, (size_t)n * sizeof *xp);
  for (int j = 0; j < n; ++j) {
    const double nominal = hs_model_state_scale(m, j);
    double s = fabs(x[j]) > nominal ? fabs(x[j]) : nominal;
    double h = rel * s;
    xp[j] = x[j] + h;
    hs_plant_deriv(m, t, xp, u, fp, NULL);
    xp[j] = x[j] - h;
    hs_plant_deriv(m, t, xp, u, fm, NULL);
    xp[j] = x[j];
    for (int i = 0; i < n; ++i) A[i * lda + j] = (fp[i] - fm[i]) / (2.0 * h);
  }
  for (int k = 0; k < 2; ++k) {
    double h = rel * (fabs(u[k]) > m->valve[k].command_max ? fabs(u[k]) : m->valve[k].command_max);
    double up[2] = {u[0], u[1]}, um[2] = {u[0], u[1]};
    up[k] += h;
    um[k] -= h;
    hs_plant_deriv(m, t, x, up, fp, NULL);
    hs_plant_deriv(m, t, x, um, fm, NULL);
    for (int i = 0; i < n; ++i) B[i * ldb + k] = (fp[i] - fm[i]) / (2.0 * h);
  }
  int bad = -1;
  for (int i = 0; i < n * lda && bad < 0; ++i)
    if (!isfinite(A[i])) bad = i;
  free(xp);
  if (bad >= 0)
    return hs_error_set(err, HS_EDIVERGED,
                        "linearize: the derivative is not finite near the operating point "
                        "(d %s'/d %s)",
                        m->states[bad / lda].name, m->states[bad % lda].name);
  return HS_OK;
}

static int check_point(const hs_model *m, const double *x, const double u[2], hs_error *err) {
  int bad = hs_state_check(m, x);
  if (bad >= 0)
    return hs_error_set(err, HS_EINVAL, "linearize: operating point %s = %g %s is not valid",
                        m->states[bad].name, x[bad], m->states[bad].unit);
  if (!u || !isfinite(u[0]) || !isfinite(u[1]))
    return hs_error_set(err, HS_EINVAL, "linearize: the valve commands are not finite");
  return HS_OK;
}

int hs_linearize_plant(const hs_model *m, double t, const double *x, const double u[2],
                       hs_linear **out, hs_error *err) {
  *out = NULL;
  int rc = check_point(m, x, u, err);
  if (rc) return rc;
  int yidx[5];
  const int n = m->nx, ny = plant_outputs(m, yidx);
  hs_linear *l = linear_alloc(n, 2, ny, err);
  if (!l) return HS_ENOMEM;
  l->kind = HS_LINEAR_PLANT;
  l->n_plant = n;
  l->t = t;
  memcpy(l->x0, x, (size_t)n * sizeof *x);
  l->u0[0] = u[0];
  l->u0[1] = u[1];
  if ((rc = plant_jacobians(m, t, x, u, l->A, n, l->B, 2, err))) {
    hs_linear_free(&l);
    return rc;
  }
  memcpy(l->states, m->states, (size_t)n * sizeof *l->states);
  const char *cu = m->valve[0].p.coil_mode == HS_COIL_CURRENT ? "A" : "V";
  set_info(&l->inputs[0], "u1", cu);
  set_info(&l->inputs[1], "u2", m->valve[1].p.coil_mode == HS_COIL_CURRENT ? "A" : "V");
  for (int k = 0; k < ny; ++k) {
    l->outputs[k] = m->states[yidx[k]];
    l->C[k * n + yidx[k]] = 1.0;
  }
  *out = l;
  return HS_OK;
}

/* ------------------------------------------------------------------ closed loop */

int hs_linearize_closed_loop(const hs_model *m, const hs_control_params *cp, double h,
                             double t, const double *x, const double u[2],
                             const double r0[2], hs_linear **out, hs_error *err) {
  *out = NULL;
  int rc = check_point(m, x, u, err);
  if (rc) return rc;
  hs_pid pid[2];
  static const char *const loop_name[2] = {"control.joint1", "control.joint2"};
  for (int i = 0; i < 2; ++i)
    if ((rc = hs_pid_init(&pid[i], &cp->joint[i], h, m->valve[i].command_max, loop_name[i],
                          err)))
      return rc;
  const int np = m->nx;
  int th[2] = {hs_model_state_index(m, "theta1"), hs_model_state_index(m, "theta2")};
  /* controller states: integral (V or A) then derivative filter (rad), per joint */
  int off_i[2] = {-1, -1}, off_w[2] = {-1, -1}, n = np;
  for (int i = 0; i < 2; ++i) {
    if (pid[i].p.ti > 0.0) off_i[i] = n++;
    if (pid[i].p.td > 0.0) off_w[i] = n++;
  }
  int yidx[5];
  const int nyp = plant_outputs(m, yidx), ny = nyp + 2;
  hs_linear *l = linear_alloc(n, 2, ny, err);
  if (!l) return HS_ENOMEM;
  l->kind = HS_LINEAR_CLOSED_LOOP;
  l->n_plant = np;
  l->t = t;
  memcpy(l->x0, x, (size_t)np * sizeof *x);
  l->u0[0] = r0 ? r0[0] : x[th[0]];
  l->u0[1] = r0 ? r0[1] : x[th[1]];
  double *bp = malloc((size_t)np * 2 * sizeof *bp);
  if (!bp) {
    hs_linear_free(&l);
    return hs_error_set(err, HS_ENOMEM, "linearize: cannot allocate %d states", np);
  }
  if ((rc = plant_jacobians(m, t, x, u, l->A, n, bp, 2, err))) {
    free(bp);
    hs_linear_free(&l);
    return rc;
  }
  /* the command of loop i as K_x dx + K_z dz + K_r dr (one row each):
   *   u_i = Kp (r - y) + I + Kd ((c r - y) - w),  Kd = Kp Td / Tf */
  double *ku = calloc((size_t)2 * (size_t)n, sizeof *ku), kr[2] = {0, 0};
  if (!ku) {
    free(bp);
    hs_linear_free(&l);
    return hs_error_set(err, HS_ENOMEM, "linearize: cannot allocate %d states", n);
  }
  for (int i = 0; i < 2; ++i) {
    const hs_pid *c = &pid[i];
    double kd = c->p.td > 0.0 ? c->p.kp * c->p.td / c->tf : 0.0;
    double *row = ku + (size_t)i * (size_t)n;
    row[th[i]] = -c->p.kp - kd;
    kr[i] = c->p.kp + kd * c->p.deriv_weight;
    if (off_i[i] >= 0) {
      row[off_i[i]] = 1.0;
      /* I' = Kp/Ti (r - y) */
      l->A[off_i[i] * n + th[i]] = -c->p.kp / c->p.ti;
      l->B[off_i[i] * 2 + i] = c->p.kp / c->p.ti;
    }
    if (off_w[i] >= 0) {
      row[off_w[i]] = -kd;
      /* w' = ((c r - y) - w) / Tf */
      l->A[off_w[i] * n + th[i]] = -1.0 / c->tf;
      l->A[off_w[i] * n + off_w[i]] = -1.0 / c->tf;
      l->B[off_w[i] * 2 + i] = c->p.deriv_weight / c->tf;
    }
  }
  /* plant rows: x' = A_p dx + B_p du with du = K_x dx + K_z dz + K_r dr */
  for (int r = 0; r < np; ++r)
    for (int i = 0; i < 2; ++i) {
      double b = bp[r * 2 + i];
      if (b == 0.0) continue;
      for (int j = 0; j < n; ++j) l->A[r * n + j] += b * ku[(size_t)i * (size_t)n + j];
      l->B[r * 2 + i] += b * kr[i];
    }
  memcpy(l->states, m->states, (size_t)np * sizeof *l->states);
  const char *cu[2] = {m->valve[0].p.coil_mode == HS_COIL_CURRENT ? "A" : "V",
                       m->valve[1].p.coil_mode == HS_COIL_CURRENT ? "A" : "V"};
  char name[HS_STATE_NAME_LEN];
  for (int i = 0; i < 2; ++i) {
    if (off_i[i] >= 0) {
      snprintf(name, sizeof name, "pid%d_integral", i + 1);
      set_info(&l->states[off_i[i]], name, cu[i]);
    }
    if (off_w[i] >= 0) {
      snprintf(name, sizeof name, "pid%d_filter", i + 1);
      set_info(&l->states[off_w[i]], name, "rad");
    }
    snprintf(name, sizeof name, "theta%d_sp", i + 1);
    set_info(&l->inputs[i], name, "rad");
  }
  for (int k = 0; k < nyp; ++k) {
    l->outputs[k] = m->states[yidx[k]];
    l->C[k * n + yidx[k]] = 1.0;
  }
  for (int i = 0; i < 2; ++i) {
    snprintf(name, sizeof name, "u%d", i + 1);
    set_info(&l->outputs[nyp + i], name, cu[i]);
    for (int j = 0; j < n; ++j) l->C[(nyp + i) * n + j] = ku[(size_t)i * (size_t)n + j];
    l->D[(nyp + i) * 2 + i] = kr[i];
  }
  free(ku);
  free(bp);
  *out = l;
  return HS_OK;
}

/* ------------------------------------------------------------------ from a scenario */

int hs_linearize_experiment(const hs_experiment_params *p, double at, int closed_loop,
                            hs_linear **out, hs_error *err) {
  *out = NULL;
  if (!(at >= 0.0 && isfinite(at)))
    return hs_error_set(err, HS_EINVAL, "linearize: --at %g s: must be >= 0", at);
  hs_experiment_params q = *p;
  if (at > 0.0) q.solver.duration = at;
  hs_experiment *e = NULL;
  int rc = hs_experiment_create(&q, &e, err);
  if (rc) return rc;
  double u[2] = {0.0, 0.0}, r0[2], t = 0.0;
  const hs_model *m = hs_experiment_model(e);
  const double *x = hs_experiment_state(e); /* the initial state until a run */
  r0[0] = x[hs_model_state_index(m, "theta1")];
  r0[1] = x[hs_model_state_index(m, "theta2")];
  if (at > 0.0) {
    if ((rc = hs_experiment_run(e, err))) {
      hs_experiment_free(&e);
      return rc;
    }
    const hs_record *r = hs_experiment_record(e);
    const double *last = r->data + (r->nrow - 1) * r->ncol;
    t = last[HS_REC_T];
    u[0] = last[HS_REC_U1];
    u[1] = last[HS_REC_U2];
    r0[0] = last[HS_REC_THETA1_SP];
    r0[1] = last[HS_REC_THETA2_SP];
    x = hs_experiment_state(e);
  }
  if (closed_loop) {
    double h = q.control.sample_period > 0.0 ? q.control.sample_period : q.solver.dt;
    rc = hs_linearize_closed_loop(m, &q.control, h, t, x, u, r0, out, err);
  } else {
    rc = hs_linearize_plant(m, t, x, u, out, err);
  }
  hs_experiment_free(&e);
  return rc;
}

/* ------------------------------------------------------------------ modes */

/* Named groups of states (linearize.h). */
enum { G_COLUMN, G_CHAMBER, G_JOINT, G_SPOOL, G_COIL, G_CONTROL, G_OTHER };

static int state_group(const char *name, int *which) {
  size_t n = strlen(name);
  *which = n > 0 && name[n - 1] == '2' ? 2 : 1;
  if (strcmp(name, "phi") == 0 || strcmp(name, "dphi") == 0 || strncmp(name, "col_", 4) == 0)
    return G_COLUMN;
  if (strncmp(name, "pa", 2) == 0 || strncmp(name, "pb", 2) == 0 ||
      strncmp(name, "omega", 5) == 0)
    return G_CHAMBER;
  if (strncmp(name, "theta", 5) == 0) return G_JOINT;
  if (strncmp(name, "spool", 5) == 0) return G_SPOOL;
  if (strncmp(name, "coil", 4) == 0) return G_COIL;
  if (strncmp(name, "pid", 3) == 0) {
    *which = name[3] == '2' ? 2 : 1;
    return G_CONTROL;
  }
  return G_OTHER;
}

/* A real mode of actuator i's chambers that moves both pressures the same way is their
 * mean pressure (the load pressure pa - pb, which drives the joint, moves them apart). */
static int same_sign_chambers(const hs_linear *l, const double *vr, int n, int j, int i) {
  char a[8], b[8];
  snprintf(a, sizeof a, "pa%d", i);
  snprintf(b, sizeof b, "pb%d", i);
  int ia = hs_linear_state_index(l, a), ib = hs_linear_state_index(l, b);
  return ia >= 0 && ib >= 0 && vr[ia * n + j] * vr[ib * n + j] > 0.0;
}

static int cmp_modes(const void *a, const void *b) {
  const hs_mode *x = a, *y = b;
  if (x->freq != y->freq) return x->freq < y->freq ? -1 : 1;
  return x->re < y->re ? -1 : (x->re > y->re);
}

int hs_linear_modes(const hs_linear *l, hs_mode *modes, int *nmodes, hs_error *err) {
  const int n = l->nx;
  const size_t nn = (size_t)n * (size_t)n;
  double *a = malloc((3 * nn + 2 * (size_t)n) * sizeof *a);
  if (!a) return hs_error_set(err, HS_ENOMEM, "linearize: cannot allocate the eigenproblem");
  double *vl = a + nn, *vr = vl + nn, *wr = vr + nn, *wi = wr + n;
  memcpy(a, l->A, nn * sizeof *a);
  lapack_int info = LAPACKE_dgeev(LAPACK_ROW_MAJOR, 'V', 'V', n, a, n, wr, wi, vl, n, vr, n);
  if (info != 0) {
    free(a);
    return hs_error_set(err, HS_ESOLVER, "linearize: LAPACK dgeev failed (info %d)", (int)info);
  }
  /* eigenvalues within rounding of zero (the joints' positions, the chambers' mean
   * pressure at a closed valve) are zero: a speck of the differences' noise must not
   * turn an integrator into an "unstable" or "damped" mode */
  double lmax = 0.0;
  for (int j = 0; j < n; ++j)
    if (hypot(wr[j], wi[j]) > lmax) lmax = hypot(wr[j], wi[j]);
  for (int j = 0; j < n; ++j)
    if (hypot(wr[j], wi[j]) <= 1e-12 * lmax) wr[j] = 0.0;
  int k = 0;
  for (int j = 0; j < n; ++j) {
    /* a conjugate pair is columns j (real part) and j+1 (imaginary part) of vl and vr */
    const int pair = wi[j] != 0.0;
    if (pair && wi[j] < 0.0) continue; /* the second of a pair: already reported */
    hs_mode *md = &modes[k++];
    memset(md, 0, sizeof *md);
    md->re = wr[j];
    md->im = fabs(wi[j]);
    double mag = hypot(md->re, md->im);
    md->freq = mag / (2.0 * HS_PI);
    md->zeta = mag > 0.0 ? -md->re / mag : NAN;
    double total = 0.0, best = -1.0, group[G_OTHER + 1][3];
    memset(group, 0, sizeof group);
    for (int s = 0; s < n; ++s) {
      double lr = vl[s * n + j], li = pair ? vl[s * n + j + 1] : 0.0;
      double rr = vr[s * n + j], ri = pair ? vr[s * n + j + 1] : 0.0;
      double ps = hypot(lr, li) * hypot(rr, ri); /* |conj(l_s) r_s| */
      total += ps;
      if (ps > best) {
        best = ps;
        md->dominant = s;
      }
      int which, g = state_group(l->states[s].name, &which);
      group[g][which] += ps;
    }
    int gbest = G_OTHER, wbest = 1;
    double gmax = -1.0;
    for (int g = 0; g <= G_OTHER; ++g)
      for (int w = 1; w <= 2; ++w)
        if (group[g][w] > gmax) {
          gmax = group[g][w];
          gbest = g;
          wbest = w;
        }
    md->participation = total > 0.0 ? best / total : 1.0;
    md->group_share = total > 0.0 ? gmax / total : 1.0;
    const int osc = md->im > 0.0;
    switch (gbest) {
    case G_COLUMN:
      snprintf(md->label, sizeof md->label, "column torsion%s", osc ? "" : " (overdamped)");
      break;
    case G_CHAMBER:
      /* the oil spring against the inertia moves the joint; the chambers' mean pressure
       * does not */
      if (!osc && same_sign_chambers(l, vr, n, j, wbest))
        snprintf(md->label, sizeof md->label, "chamber %d mean pressure", wbest);
      else
        snprintf(md->label, sizeof md->label, "chamber %d hydraulic%s", wbest,
                 osc ? "" : " (overdamped)");
      break;
    case G_JOINT: snprintf(md->label, sizeof md->label, "joint %d position", wbest); break;
    case G_SPOOL: snprintf(md->label, sizeof md->label, "spool %d", wbest); break;
    case G_COIL: snprintf(md->label, sizeof md->label, "coil %d", wbest); break;
    case G_CONTROL: snprintf(md->label, sizeof md->label, "controller %d", wbest); break;
    default: snprintf(md->label, sizeof md->label, "%s", l->states[md->dominant].name); break;
    }
  }
  free(a);
  qsort(modes, (size_t)k, sizeof *modes, cmp_modes);
  /* number the column's oscillatory modes from the slowest: "column torsion 1", ... */
  int col = 0;
  for (int j = 0; j < k; ++j)
    if (strcmp(modes[j].label, "column torsion") == 0)
      snprintf(modes[j].label, sizeof modes[j].label, "column torsion %d", ++col);
  *nmodes = k;
  return HS_OK;
}

/* ------------------------------------------------------------------ RK4 step bound */

static double rk4_amplification(double complex z) {
  return cabs(1.0 + z * (1.0 + z * (0.5 + z * (1.0 / 6.0 + z / 24.0))));
}

double hs_linear_rk4_max_step(const hs_mode *modes, int nmodes, int *limiting) {
  double hmin = INFINITY;
  if (limiting) *limiting = -1;
  for (int j = 0; j < nmodes; ++j) {
    const double mag = hypot(modes[j].re, modes[j].im);
    if (!(modes[j].re < 0.0) || mag == 0.0) continue;
    const double complex d = (modes[j].re + I * modes[j].im) / mag;
    /* the region along this ray is [0, r*]: scan to the first unstable radius, then
     * bisect (|R| <= 1 near 0 for Re(d) < 0; the region reaches no further than 2.79
     * on the real axis and 2.83 on the imaginary one) */
    double lo = 0.0, hi = 0.0;
    for (double r = 0.01; r <= 3.0; r += 0.01) {
      if (rk4_amplification(r * d) > 1.0) {
        hi = r;
        break;
      }
      lo = r;
    }
    if (hi == 0.0) continue; /* not reached: cannot happen for RK4's bounded region */
    for (int it = 0; it < 60; ++it) {
      double mid = 0.5 * (lo + hi);
      if (rk4_amplification(mid * d) > 1.0) hi = mid;
      else lo = mid;
    }
    double h = lo / mag;
    if (h < hmin) {
      hmin = h;
      if (limiting) *limiting = j;
    }
  }
  return hmin;
}

/* ------------------------------------------------------------------ frequency response */

int hs_linear_freq_response(const hs_linear *l, int input, int output, const double *f,
                            int nf, double *mag, double *phase_deg, hs_error *err) {
  if (input < 0 || input >= l->nu || output < 0 || output >= l->ny)
    return hs_error_set(err, HS_EINVAL, "linearize: no input %d / output %d", input, output);
  const int n = l->nx;
  const size_t nn = (size_t)n * (size_t)n;
  lapack_complex_double *m = malloc((nn + (size_t)n) * sizeof *m);
  lapack_int *ipiv = malloc((size_t)n * sizeof *ipiv);
  if (!m || !ipiv) {
    free(m);
    free(ipiv);
    return hs_error_set(err, HS_ENOMEM, "linearize: cannot allocate the frequency response");
  }
  lapack_complex_double *rhs = m + nn;
  double prev = 0.0;
  int rc = HS_OK;
  for (int k = 0; k < nf; ++k) {
    const double w = 2.0 * HS_PI * f[k];
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < n; ++j) m[(size_t)i * n + j] = -l->A[(size_t)i * n + j];
      m[(size_t)i * n + i] += I * w;
      rhs[i] = l->B[(size_t)i * l->nu + input];
    }
    lapack_int info = LAPACKE_zgesv(LAPACK_ROW_MAJOR, n, 1, m, n, ipiv, rhs, 1);
    if (info != 0) {
      rc = hs_error_set(err, HS_ESOLVER,
                        "linearize: j w I - A is singular at f = %g Hz (a mode on the "
                        "imaginary axis: LAPACK zgesv info %d)",
                        f[k], (int)info);
      break;
    }
    double complex g = l->D[(size_t)output * l->nu + input];
    for (int j = 0; j < n; ++j) g += l->C[(size_t)output * n + j] * rhs[j];
    mag[k] = cabs(g);
    double ph = carg(g) * 180.0 / HS_PI;
    if (k > 0) {
      while (ph - prev > 180.0) ph -= 360.0;
      while (ph - prev <= -180.0) ph += 360.0;
    }
    phase_deg[k] = prev = ph;
  }
  free(m);
  free(ipiv);
  return rc;
}
