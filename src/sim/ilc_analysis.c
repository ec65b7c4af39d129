/* The cycle's learning (control.ilc.*) on the linearised closed loop: its predicted
 * contraction per cycle. See loop.h (hs_loop_ilc_analyse) and ilc.h. */
#include <math.h>
#include <string.h>

#include "hscara/ilc.h"
#include "hscara/linearize.h"
#include "hscara/loop.h"

int hs_loop_ilc_analyse(const hs_experiment_params *p, double at, hs_loop_ilc_analysis *a,
                         hs_error *err) {
  memset(a, 0, sizeof *a);
  hs_experiment_params q = *p;
  q.control.ilc.enabled = 1; /* the loop the learning sees: the plan follows the offsets */
  hs_linear *l = NULL;
  int rc = hs_linearize_experiment(&q, at, 1, &l, err);
  if (rc) return rc;
  const double h = l->ts;
  if (!(h > 0.0)) {
    hs_linear_free(&l);
    return hs_error_set(err, HS_EINVAL, "control.ilc: the analysis needs sampled control");
  }
  const int in1 = hs_linear_input_index(l, "theta1_ref"), in2 = hs_linear_input_index(l, "theta2_ref");
  const int o1 = hs_linear_output_index(l, "theta1"), o2 = hs_linear_output_index(l, "theta2");
  const int ophi = hs_linear_output_index(l, "phi");
  enum { NF = 400 };
  double f[NF], mg[NF], ph[NF], mg2[NF], ph2[NF];
  const double f_lo = 0.05, f_hi = fmin(0.45 / h, 2000.0);
  for (int k = 0; k < NF; ++k) f[k] = f_lo * pow(f_hi / f_lo, (double)k / (NF - 1));
  a->f_max = f_hi;
  for (int j = 0; j < 2 && !rc; ++j) {
    const int in = j ? in2 : in1, out = j ? o2 : o1;
    if (in < 0 || out < 0) {
      rc = hs_error_set(err, HS_EINVAL, "control.ilc: the linearised loop lacks joint %d", j + 1);
      break;
    }
    if ((rc = hs_linear_freq_response(l, in, out, f, NF, mg, ph, err))) break;
    const int twist = j == 0 && ophi >= 0;
    if (twist && (rc = hs_linear_freq_response(l, in, ophi, f, NF, mg2, ph2, err))) break;
    a->rho[j] = 0.0;
    for (int k = 0; k < NF; ++k) {
      /* the end effector's joint-1 angle in the fixed frame: theta1 + phi */
      double re = mg[k] * cos(ph[k] * HS_PI / 180.0), im = mg[k] * sin(ph[k] * HS_PI / 180.0);
      if (twist) {
        re += mg2[k] * cos(ph2[k] * HS_PI / 180.0);
        im += mg2[k] * sin(ph2[k] * HS_PI / 180.0);
      }
      const double r = hs_ilc_factor(&p->control.ilc, j, h, f[k], re, im);
      if (k == 0) a->rate_low[j] = r;
      if (r > a->rho[j]) {
        a->rho[j] = r;
        a->f_rho[j] = f[k];
      }
    }
  }
  hs_linear_free(&l);
  return rc;
}
