/* Online payload estimate: recursive least squares with forgetting on the arm's dynamics,
 * affine in the payload mass. See rls.h. */
#include "hscara/rls.h"

#include <math.h>
#include <string.h>

#define RLS_ZETA 0.7     /* damping of the state-variable filter */
#define RLS_MAX_KG 1e3   /* the estimate's bound (plant.arm.payload_mass_kg's range) */

void hs_rls_params_default(hs_rls_params *p) {
  p->enabled = 0;
  p->forgetting = 0.9999;
  p->filter = 20.0;
  p->initial_std = 5.0;
  p->min_excitation = 0.05;
}

int hs_rls_params_check(const hs_rls_params *p, double h, hs_error *err) {
  if (!(isfinite(p->forgetting) && p->forgetting > 0.0 && p->forgetting <= 1.0))
    return hs_error_set(err, HS_EINVAL, "control.rls.forgetting = %g: must be in (0, 1]",
                        p->forgetting);
  if (!(isfinite(p->filter) && p->filter > 0.0 && 2.0 * HS_PI * p->filter * h < 0.5))
    return hs_error_set(err, HS_EINVAL, "control.rls.filter_Hz = %g Hz: must be > 0 and below "
                        "%g Hz (0.5 / (2 pi h) at the controller period %g s)", p->filter,
                        0.5 / (2.0 * HS_PI * h), h);
  if (!(isfinite(p->initial_std) && p->initial_std > 0.0))
    return hs_error_set(err, HS_EINVAL, "control.rls.initial_std_kg = %g kg: must be > 0",
                        p->initial_std);
  if (!(isfinite(p->adopt_after) && p->adopt_after >= 0.0))
    return hs_error_set(err, HS_EINVAL, "control.rls.adopt_after_s = %g s: must be >= 0",
                        p->adopt_after);
  if (!(isfinite(p->min_excitation) && p->min_excitation >= 0.0))
    return hs_error_set(err, HS_EINVAL, "control.rls.min_excitation = %g: must be >= 0",
                        p->min_excitation);
  return HS_OK;
}

int hs_rls_init(hs_rls *r, const hs_rls_params *p, const hs_model *belief, double h,
                hs_error *err) {
  memset(r, 0, sizeof *r);
  int rc = hs_rls_params_check(p, h, err);
  if (rc) return rc;
  r->p = *p;
  r->h = h;
  hs_arm_params ap = belief->arm.p;
  r->m_prior = ap.payload_mass;
  ap.payload_mass = 0.0;
  if ((rc = hs_arm_init(&r->arm0, &ap, err))) return rc;
  ap.payload_mass = 1.0;
  if ((rc = hs_arm_init(&r->arm1, &ap, err))) return rc;
  for (int i = 0; i < 2; ++i) r->act[i] = belief->actuator[i].p;
  r->njoints = belief->njoints;
  r->first = belief->compliant && belief->njoints > 1 ? 1 : 0;
  hs_rls_reset(r);
  return HS_OK;
}

void hs_rls_reset(hs_rls *r) {
  memset(&r->s, 0, sizeof r->s);
  r->s.m = r->m_prior;
  r->s.P = r->p.initial_std * r->p.initial_std;
}

/* One step of x'' = w^2 (u - x) - 2 zeta w x' (semi-implicit Euler): x, its rate v and,
 * out, the acceleration. */
static void svf(double w, double h, double u, double *x, double *v, double *a) {
  *a = w * w * (u - *x) - 2.0 * RLS_ZETA * w * *v;
  *v += h * *a;
  *x += h * *v;
}

void hs_rls_sample(hs_rls *r, double phi, const double theta[2], const double pa[2],
                   const double pb[2], int update) {
  struct hs_rls_mem *s = &r->s;
  const int nj = r->njoints;
  double tau[2] = {0.0, 0.0};
  for (int i = 0; i < nj; ++i) tau[i] = r->act[i].displacement * (pa[i] - pb[i]);
  const double ang[3] = {isfinite(phi) ? phi : 0.0, theta[0], nj > 1 ? theta[1] : 0.0};
  if (!s->primed) {
    for (int i = 0; i < 3; ++i) s->qf[i] = ang[i];
    for (int i = 0; i < nj; ++i) s->tf[i] = tau[i];
    s->primed = 1;
  }
  const double w = 2.0 * HS_PI * r->p.filter;
  double ta[2];
  for (int i = 0; i < 3; ++i) svf(w, r->h, ang[i], &s->qf[i], &s->vf[i], &s->af[i]);
  for (int i = 0; i < nj; ++i) svf(w, r->h, tau[i], &s->tf[i], &s->tv[i], &ta[i]);
  if (!update) return;
  const double q[3] = {s->qf[0], s->qf[1], nj > 1 ? s->qf[2] : r->arm0.p.fixed_theta2};
  const double qd[3] = {s->vf[0], s->vf[1], nj > 1 ? s->vf[2] : 0.0};
  const double qdd[3] = {s->af[0], s->af[1], nj > 1 ? s->af[2] : 0.0};
  double M0[3][3], h0[3], M1[3][3], h1[3];
  hs_arm_dynamics(&r->arm0, q, qd, M0, h0);
  hs_arm_dynamics(&r->arm1, q, qd, M1, h1);
  double yy = 0.0, yz = 0.0, y[2], z[2];
  for (int i = r->first; i < nj; ++i) {
    const int k = i + 1;
    double t0 = h0[k], t1 = h1[k];
    for (int j = 0; j < 3; ++j) {
      t0 += M0[k][j] * qdd[j];
      t1 += M1[k][j] * qdd[j];
    }
    y[i] = t1 - t0;
    /* the filtered hydraulic torque less the friction at the filtered rate */
    z[i] = s->tf[i] - hs_actuator_friction_smooth(&r->act[i], s->vf[k]) - t0;
    yy += y[i] * y[i];
    yz += y[i] * z[i];
  }
  if (!(sqrt(yy) > r->p.min_excitation) || !isfinite(yz)) return;
  const double lam = r->p.forgetting, P = s->P;
  const double den = lam + P * yy;
  const double innov = yz - yy * s->m; /* y.(z - y m) */
  double m = s->m + P * innov / den;
  if (m < 0.0) m = 0.0;
  if (m > RLS_MAX_KG) m = RLS_MAX_KG;
  s->m = m;
  double Pn = (P - P * P * yy / den) / lam;
  const double pmax = r->p.initial_std * r->p.initial_std;
  s->P = Pn > pmax ? pmax : Pn; /* bounded: no wind-up of P */
  ++s->updates;
}

double hs_rls_estimate(const hs_rls *r) { return r->s.m; }
long hs_rls_updates(const hs_rls *r) { return r->s.updates; }
