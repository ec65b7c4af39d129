/* The cycle's learning (control.ilc.*) on the linearised closed loop: its predicted
 * contraction per cycle, and the model-inverse filter's design from the controller's own
 * model of the loop. See loop.h (hs_loop_ilc_analyse, hs_loop_ilc_design) and ilc.h. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/ilc.h"
#include "hscara/linearize.h"
#include "hscara/loop.h"

double hs_loop_ilc_inverse_time(const hs_experiment_params *p) {
  const hs_ilc_params *ip = &p->control.ilc;
  if (ip->inv_at > 0.0) return ip->inv_at;
  const hs_traj_cycle_params *cy = &p->traj.cycle;
  const double period = cy->conveyor_speed > 0.0 ? cy->pitch / cy->conveyor_speed : 0.0;
  return p->traj.start_time + 0.5 * period;
}

/* The loop the controller believes in: the plant as control.model.plant.* says, the cut's
 * force as control.model.cut_force_N says, no payload schedule; the learning's filter the
 * gain (the linearisation does not design again: the correction is zero in the first
 * cycle whatever the filter). */
static void model_params(const hs_experiment_params *p, hs_experiment_params *q) {
  *q = *p;
  hs_plant_params_overlay(&p->plant, &p->control.model.plant, &q->plant);
  hs_plant_params_unset(&q->control.model.plant);
  if (!isnan(p->control.model.cut_force)) q->traj.cycle.cut_force = p->control.model.cut_force;
  q->control.model.cut_force = NAN;
  q->traj.cycle.payload_file[0] = '\0';
}

/* The learning's loop P (2 x 2, P[i][j] from reference offset j to the end effector's
 * joint angle i: theta1 + phi, theta2) of the scenario p linearised at time at, at the nf
 * frequencies f (Hz); re/im: 4 arrays of nf, index 2 i + j. */
static int loop_linearise(const hs_experiment_params *p, double at, hs_linear **l,
                          hs_error *err) {
  hs_experiment_params q = *p;
  q.control.ilc.enabled = 1; /* the loop the learning sees: the plan follows the offsets */
  q.control.ilc.filter = HS_ILC_FILTER_GAIN;
  int rc = hs_linearize_experiment(&q, at, 1, l, err);
  if (rc) return rc;
  if (!((*l)->ts > 0.0)) {
    hs_linear_free(l);
    return hs_error_set(err, HS_EINVAL, "control.ilc: the analysis needs sampled control");
  }
  return HS_OK;
}

static int loop_response_of(hs_linear *l, const double *f, int nf, double *re[4],
                            double *im[4], hs_error *err) {
  int rc = HS_OK;
  const int in[2] = {hs_linear_input_index(l, "theta1_ref"), hs_linear_input_index(l, "theta2_ref")};
  const int out[2] = {hs_linear_output_index(l, "theta1"), hs_linear_output_index(l, "theta2")};
  const int ophi = hs_linear_output_index(l, "phi");
  double *mg = malloc(sizeof(double) * 2 * (size_t)nf);
  if (!mg) {
    hs_linear_free(&l);
    return hs_error_set(err, HS_ENOMEM, "control.ilc: cannot allocate the analysis");
  }
  double *ph = mg + nf;
  for (int i = 0; i < 2 && !rc; ++i)
    for (int j = 0; j < 2 && !rc; ++j) {
      if (in[j] < 0 || out[i] < 0) {
        rc = hs_error_set(err, HS_EINVAL, "control.ilc: the linearised loop lacks joint %d",
                          in[j] < 0 ? j + 1 : i + 1);
        break;
      }
      double *r = re[2 * i + j], *m = im[2 * i + j];
      if ((rc = hs_linear_freq_response(l, in[j], out[i], f, nf, mg, ph, err))) break;
      for (int k = 0; k < nf; ++k) {
        r[k] = mg[k] * cos(ph[k] * HS_PI / 180.0);
        m[k] = mg[k] * sin(ph[k] * HS_PI / 180.0);
      }
      if (i == 0 && ophi >= 0) { /* the end effector's joint-1 angle: theta1 + phi */
        if ((rc = hs_linear_freq_response(l, in[j], ophi, f, nf, mg, ph, err))) break;
        for (int k = 0; k < nf; ++k) {
          r[k] += mg[k] * cos(ph[k] * HS_PI / 180.0);
          m[k] += mg[k] * sin(ph[k] * HS_PI / 180.0);
        }
      }
    }
  free(mg);
  return rc;
}

static int loop_response(const hs_experiment_params *p, double at, const double *f, int nf,
                         double *re[4], double *im[4], hs_error *err) {
  hs_linear *l = NULL;
  int rc = loop_linearise(p, at, &l, err);
  if (!rc) rc = loop_response_of(l, f, nf, re, im, err);
  hs_linear_free(&l);
  return rc;
}

static int alloc_resp(int nf, double **buf, double *re[4], double *im[4], hs_error *err) {
  *buf = malloc(sizeof(double) * 8 * (size_t)nf);
  if (!*buf) return hs_error_set(err, HS_ENOMEM, "control.ilc: cannot allocate the analysis");
  for (int k = 0; k < 4; ++k) {
    re[k] = *buf + (size_t)(2 * k) * (size_t)nf;
    im[k] = *buf + (size_t)(2 * k + 1) * (size_t)nf;
  }
  return HS_OK;
}

int hs_loop_ilc_design(const hs_experiment_params *p, hs_ilc *c, hs_error *err) {
  enum { NH = HS_ILC_NF / 2 };
  const double hl = hs_ilc_grid_period(c);
  const long M = hs_ilc_inverse_half(&p->control.ilc, hl);
  double *f = malloc(sizeof(double) * (NH + 1)), *buf = NULL, *re[4], *im[4];
  double *taps = malloc(sizeof(double) * 4 * (size_t)(2 * M + 1));
  int rc = !f || !taps ? hs_error_set(err, HS_ENOMEM, "control.ilc: cannot allocate the design")
                       : alloc_resp(NH + 1, &buf, re, im, err);
  if (!rc) {
    for (int i = 0; i <= NH; ++i) f[i] = (double)i / (HS_ILC_NF * hl);
    f[0] = 1e-3; /* the DC gain, from a response the solver takes (s = 0 may be singular) */
    hs_experiment_params q;
    model_params(p, &q);
    rc = loop_response(&q, hs_loop_ilc_inverse_time(p), f, NH + 1, re, im, err);
    if (rc) {
      /* name the design as the cause */
      hs_error e2 = *err;
      rc = hs_error_set(err, rc, "control.ilc.filter = inverse: the model's loop at %g s: %s",
                        hs_loop_ilc_inverse_time(p), e2.msg);
    }
    double *t4[4];
    for (int k = 0; k < 4; ++k) t4[k] = taps + (size_t)k * (size_t)(2 * M + 1);
    if (!rc) hs_ilc_inverse_design2(&p->control.ilc, hl, re, im, t4);
    for (int k = 0; k < 4 && !rc; ++k) rc = hs_ilc_set_fir2(c, k / 2, k % 2, t4[k], err);
  }
  free(f);
  free(buf);
  free(taps);
  return rc;
}

/* the largest singular value of a complex 2 x 2 (row-major re/im) */
static double smax2(const double ar[4], const double ai[4]) {
  /* ||A||_2^2 = the larger eigenvalue of A^H A = (t + sqrt(t^2 - 4 |det A|^2)) / 2 */
  double t = 0.0;
  for (int k = 0; k < 4; ++k) t += ar[k] * ar[k] + ai[k] * ai[k];
  const double dr = ar[0] * ar[3] - ai[0] * ai[3] - (ar[1] * ar[2] - ai[1] * ai[2]);
  const double di = ar[0] * ai[3] + ai[0] * ar[3] - (ar[1] * ai[2] + ai[1] * ar[2]);
  const double d2 = dr * dr + di * di, disc = t * t - 4.0 * d2;
  return sqrt(0.5 * (t + sqrt(disc > 0.0 ? disc : 0.0)));
}

int hs_loop_ilc_analyse(const hs_experiment_params *p, double at, hs_loop_ilc_analysis *a,
                         hs_error *err) {
  memset(a, 0, sizeof *a);
  enum { NF = 400 };
  double f[NF], *buf = NULL, *re[4], *im[4];
  int rc = alloc_resp(NF, &buf, re, im, err);
  if (rc) return rc;
  const int inverse = p->control.ilc.filter == HS_ILC_FILTER_INVERSE;
  hs_linear *l = NULL;
  hs_ilc *c = NULL;
  if ((rc = loop_linearise(p, at, &l, err))) goto done;
  const double ts = l->ts;
  double hgrid = ts;
  if (inverse) {
    /* the learning as the run builds it: designed on the controller's model */
    if ((rc = hs_ilc_create(&p->control.ilc, 2, 3, ts, &c, err))) goto done;
    if ((rc = hs_loop_ilc_design(p, c, err))) goto done;
    hgrid = hs_ilc_grid_period(c);
  }
  const double f_lo = 0.05, f_hi = fmin(0.45 / hgrid, 2000.0);
  for (int k = 0; k < NF; ++k) f[k] = f_lo * pow(f_hi / f_lo, (double)k / (NF - 1));
  a->f_max = f_hi;
  if ((rc = loop_response_of(l, f, NF, re, im, err))) goto done;
  for (int j = 0; j < 2 && !c; ++j) {
    a->rho[j] = 0.0;
    for (int k = 0; k < NF; ++k) {
      const int d = 3 * j; /* the diagonal */
      const double r = hs_ilc_factor(&p->control.ilc, j, ts, f[k], re[d][k], im[d][k]);
      if (k == 0) a->rate_low[j] = r;
      if (r > a->rho[j]) {
        a->rho[j] = r;
        a->f_rho[j] = f[k];
      }
    }
  }
  /* the coupled loop: ||Q (I - L P)||_2 with L diagonal, and how large the coupling is */
  a->rho_coupled = 0.0;
  for (int k = 0; k < NF; ++k) {
    /* Q - F P with F = diag(Q L): its entries from the factors of unit loops */
    double mr[4], mi[4], fr[4], fi[4];
    const double qg = c ? hs_ilc_q_gain_of(c, f[k]) : hs_ilc_q_gain(&p->control.ilc, ts, f[k]);
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 2; ++j) {
        if (c) {
          hs_ilc_fir_at2(c, i, j, f[k], &fr[2 * i + j], &fi[2 * i + j]);
        } else if (i == j) { /* Q gamma z^m */
          const double m = floor(p->control.ilc.lead[i] / ts + 0.5);
          const double ph = 2.0 * HS_PI * f[k] * ts * m;
          fr[2 * i + j] = qg * p->control.ilc.gain[i] * cos(ph);
          fi[2 * i + j] = qg * p->control.ilc.gain[i] * sin(ph);
        } else {
          fr[2 * i + j] = fi[2 * i + j] = 0.0;
        }
      }
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 2; ++j) { /* (Q I - F P)_ij */
        double sr = i == j ? qg : 0.0, si = 0.0;
        for (int m = 0; m < 2; ++m) {
          const double ar = fr[2 * i + m], ai = fi[2 * i + m];
          const double br = re[2 * m + j][k], bi = im[2 * m + j][k];
          sr -= ar * br - ai * bi;
          si -= ar * bi + ai * br;
        }
        mr[2 * i + j] = sr;
        mi[2 * i + j] = si;
      }
    for (int j = 0; j < 2 && c; ++j) { /* the inverse: its coupled iteration's diagonal */
      const double r = hypot(mr[3 * j], mi[3 * j]);
      if (k == 0) a->rate_low[j] = r;
      if (r > a->rho[j]) {
        a->rho[j] = r;
        a->f_rho[j] = f[k];
      }
    }
    const double s = smax2(mr, mi);
    if (s > a->rho_coupled) {
      a->rho_coupled = s;
      a->f_rho_coupled = f[k];
    }
    for (int i = 0; i < 2; ++i) {
      const double off = hypot(re[2 * i + 1 - i][k], im[2 * i + 1 - i][k]);
      const double dia = hypot(re[3 * i][k], im[3 * i][k]);
      if (f[k] <= 30.0 && dia > 0.0 && off / dia > a->coupling[i]) a->coupling[i] = off / dia;
    }
  }
done:
  hs_linear_free(&l);
  hs_ilc_free(&c);
  free(buf);
  return rc;
}

int hs_loop_ilc_prepare(const hs_experiment_params *p, hs_loop *L, hs_error *err) {
  if (!p->control.ilc.enabled || p->control.ilc.filter != HS_ILC_FILTER_INVERSE) return HS_OK;
  hs_ilc *c = hs_loop_ilc(L);
  return c ? hs_loop_ilc_design(p, c, err) : HS_OK;
}
