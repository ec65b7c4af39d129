/* SUNDIALS CVODE as the second integrator of the sampled-data run loop (sim.h).
 *
 * Method: CVODE's variable-order, variable-step BDF (orders 1-5) with Newton iteration, for
 * the stiff hydraulics (oil stiffness against small chamber volumes, the column's fast
 * torsion modes); or Adams-Moulton (orders 1-12) with fixed-point iteration. Error
 * control: weighted RMS norm with rtol and the per-state atol vector of sim.h.
 *
 * Linear algebra of BDF's Newton iteration: KLU (SuiteSparse's sparse LU, Davis &
 * Palamadai Natarajan 2010) on a Jacobian whose pattern is probed from the derivative
 * and whose entries come from coloured forward differences (sparsity.c): for the line
 * with 50 segments 114 states, ~600 nonzeros, a handful of colours, so a Jacobian costs
 * that many derivative calls instead of 114, and a factorisation is linear in N instead
 * of cubic. CVODE reuses the Jacobian over many steps (it re-forms it only when the
 * Newton iteration converges badly or after 51 steps) and keeps KLU's symbolic
 * analysis across refactorisations. Without KLU (not found at configure time), or with
 * dense_jacobian, the dense LU on CVODE's own difference quotients. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <sunnonlinsol/sunnonlinsol_fixedpoint.h>
#ifdef HS_HAVE_KLU
#include <sunlinsol/sunlinsol_klu.h>
#include <sunmatrix/sunmatrix_sparse.h>
#endif

#include "hscara/sim.h"
#include "system.h"

/* internal steps CVODE may take to reach one grid event (an output interval or a
 * controller sample): a run that needs more is reported, not left to hang */
#define HS_CVODE_MAX_STEPS_PER_CALL 500000L

struct hs_cvode {
  const hs_model *model;
  hs_system sys;           /* y = (x, xc) and its derivative */
  hs_sparsity sp;          /* pattern and colours of the sparse Jacobian (BDF + KLU) */
  double *scale;           /* nominal magnitude of each y_i (difference steps) */
  double *jwork;           /* 2 n doubles for the coloured differences */
  long jac_rhs;            /* derivative calls spent on sparse Jacobians */
  hs_sim_method method;
  SUNContext sunctx;
  void *mem;               /* CVODE memory */
  N_Vector y;              /* state CVODE advances (nx) */
  N_Vector atol;           /* per-state absolute tolerances of the run (nx) */
  double *atol_nominal;    /* nominal magnitude of each state, from its unit (sim.h) */
  SUNMatrix jac;           /* BDF: dense nx x nx */
  SUNLinearSolver ls;      /* BDF: dense LU */
  SUNNonlinearSolver nls;  /* Adams: fixed point */
  double *x_prev;          /* state at the previous grid event, for the divergence report */
  double *lo, *hi;         /* the plant states' physical ranges (hs_state_bounds), in x_prev's block */
  double u[2];             /* held controller output */
  int rhs_code;            /* last non-zero code of hs_plant_deriv */
  hs_cvode_stats stats;
  char cv_msg[256];        /* CVODE's last error message (instead of stderr) */
};

/* x' = f(t, x, u held). 0 ok, > 0 recoverable, < 0 fatal, as CVODE expects. A finite
 * state giving a non-finite derivative (a trial state far outside the physical range)
 * is reported as recoverable, so CVODE retries with a smaller step. */
static int cvode_rhs(sunrealtype t, N_Vector y, N_Vector ydot, void *user_data) {
  hs_cvode *s = user_data;
  s->sys.u[0] = s->u[0];
  s->sys.u[1] = s->u[1];
  int rc = hs_system_rhs(&s->sys, t, N_VGetArrayPointer(y), N_VGetArrayPointer(ydot));
  if (rc < 0) s->rhs_code = s->sys.rhs_code;
  return rc;
}

#ifdef HS_HAVE_KLU
/* CVODE's Jacobian callback: the pattern (CVODE zeroes the matrix's index arrays along
 * with its values) and the coloured differences. */
static int cvode_jac(sunrealtype t, N_Vector y, N_Vector fy, SUNMatrix J, void *user_data,
                     N_Vector t1, N_Vector t2, N_Vector t3) {
  (void)t1;
  (void)t2;
  (void)t3;
  hs_cvode *s = user_data;
  sunindextype *cp = SUNSparseMatrix_IndexPointers(J), *ri = SUNSparseMatrix_IndexValues(J);
  for (int j = 0; j <= s->sp.n; ++j) cp[j] = s->sp.colptr[j];
  for (int q = 0; q < s->sp.nnz; ++q) ri[q] = s->sp.rowidx[q];
  s->jac_rhs += s->sp.ncolors;
  int rc = hs_sparsity_jacobian(&s->sp, hs_system_rhs, &s->sys, t, N_VGetArrayPointer(y),
                                N_VGetArrayPointer(fy), s->scale, SUNSparseMatrix_Data(J),
                                s->jwork);
  return rc < 0 ? -1 : rc;
}

#endif

static void cvode_err_handler(int error_code, const char *module, const char *function,
                              char *msg, void *eh_data) {
  (void)error_code;
  (void)module;
  hs_cvode *s = eh_data;
  snprintf(s->cv_msg, sizeof s->cv_msg, "%s: %s", function, msg);
}

void hs_cvode_free(hs_cvode **sp) {
  if (!sp || !*sp) return;
  hs_cvode *s = *sp;
  CVodeFree(&s->mem);
  if (s->ls) SUNLinSolFree(s->ls);
  if (s->nls) SUNNonlinSolFree(s->nls);
  if (s->jac) SUNMatDestroy(s->jac);
  if (s->y) N_VDestroy(s->y);
  if (s->atol) N_VDestroy(s->atol);
  if (s->sunctx) SUNContext_Free(&s->sunctx);
  free(s->x_prev);
  free(s->atol_nominal);
  free(s->scale);
  free(s->jwork);
  hs_sparsity_free(&s->sp);
  free(s);
  *sp = NULL;
}

int hs_cvode_create(const hs_model *m, hs_sim_method method, hs_cvode **out, hs_error *err) {
  return hs_cvode_create_ex(m, method, NULL, 0, NULL, out, err);
}

int hs_cvode_create_ex(const hs_model *m, hs_sim_method method, const hs_continuous *cont,
                       int dense, const double *y_probe, hs_cvode **out, hs_error *err) {
  *out = NULL;
  if (m->nu > 2)
    return hs_error_set(err, HS_EINVAL, "%s: a model with an end-effector force input (hs_model.nu "
                        "= 4) runs under hs_sim_run (RK4 or Heun) only", "CVODE");
  if (method != HS_METHOD_CVODE_BDF && method != HS_METHOD_CVODE_ADAMS)
    return hs_error_set(err, HS_EINVAL, "solver.method = %d: not a CVODE method", (int)method);
  hs_cvode *s = calloc(1, sizeof *s);
  if (!s) return hs_error_set(err, HS_ENOMEM, "cvode: cannot allocate");
  s->model = m;
  s->method = method;
  if (cont && cont->fn && !(cont->nc >= 0 && cont->nc <= HS_SIM_MAX_CTRL_STATES)) {
    free(s);
    return hs_error_set(err, HS_EINVAL, "cvode: %d controller states: must be in [0, %d]",
                        cont->nc, HS_SIM_MAX_CTRL_STATES);
  }
  hs_system_init(&s->sys, m, cont);
  const int ny = s->sys.n;
  const sunindextype n = (sunindextype)ny;
  const char *what = NULL;
  int flag = 0;
  s->x_prev = calloc((size_t)ny + 2u * (size_t)m->nx, sizeof(double));
  s->atol_nominal = calloc((size_t)ny, sizeof(double));
  s->scale = calloc((size_t)ny, sizeof(double));
  s->jwork = calloc((size_t)ny * 2u, sizeof(double));
  if (!s->x_prev || !s->atol_nominal || !s->scale || !s->jwork) {
    what = "state buffer";
    goto fail;
  }
  for (int i = 0; i < ny; ++i) s->scale[i] = hs_system_nominal(&s->sys, i);
  s->lo = s->x_prev + ny;
  s->hi = s->lo + m->nx;
  hs_state_bounds(m, s->lo, s->hi);
  if (SUNContext_Create(NULL, &s->sunctx) != 0) {
    what = "SUNContext";
    goto fail;
  }
  s->y = N_VNew_Serial(n, s->sunctx);
  s->atol = N_VNew_Serial(n, s->sunctx);
  if (!s->y || !s->atol) {
    what = "N_Vector";
    goto fail;
  }
  N_VConst(0.0, s->y);
  N_VConst(1.0, s->atol);
  s->mem = CVodeCreate(method == HS_METHOD_CVODE_BDF ? CV_BDF : CV_ADAMS, s->sunctx);
  if (!s->mem) {
    what = "CVODE memory";
    goto fail;
  }
  /* silence CVODE's stderr printing before anything can fail */
  if ((flag = CVodeSetErrHandlerFn(s->mem, cvode_err_handler, s)) != CV_SUCCESS ||
      /* allocates CVODE's history arrays once; every run re-initialises them */
      (flag = CVodeInit(s->mem, cvode_rhs, 0.0, s->y)) != CV_SUCCESS ||
      (flag = CVodeSetUserData(s->mem, s)) != CV_SUCCESS ||
      /* placeholder tolerances so the vector tolerance array exists from now on */
      (flag = CVodeSVtolerances(s->mem, 1e-6, s->atol)) != CV_SUCCESS ||
      (flag = CVodeSetMaxNumSteps(s->mem, HS_CVODE_MAX_STEPS_PER_CALL)) != CV_SUCCESS) {
    what = "CVODE setup";
    goto fail;
  }
#ifdef HS_HAVE_KLU
  if (method == HS_METHOD_CVODE_BDF && !dense) {
    int rc = hs_system_probe_pattern(&s->sys, s->scale, y_probe, &s->sp, err);
    if (rc) {
      hs_cvode_free(&s);
      return rc;
    }
    s->jac = SUNSparseMatrix(n, n, (sunindextype)s->sp.nnz, CSC_MAT, s->sunctx);
    s->ls = s->jac ? SUNLinSol_KLU(s->y, s->jac, s->sunctx) : NULL;
    if (!s->ls) {
      what = "KLU linear solver";
      goto fail;
    }
    if ((flag = CVodeSetLinearSolver(s->mem, s->ls, s->jac)) != CV_SUCCESS ||
        (flag = CVodeSetJacFn(s->mem, cvode_jac)) != CV_SUCCESS) {
      what = "CVodeSetLinearSolver (KLU)";
      goto fail;
    }
    s->stats.sparse = 1;
  } else
#else
  (void)dense;
#endif
  if (method == HS_METHOD_CVODE_BDF) {
    s->jac = SUNDenseMatrix(n, n, s->sunctx);
    s->ls = s->jac ? SUNLinSol_Dense(s->y, s->jac, s->sunctx) : NULL;
    if (!s->ls) {
      what = "dense linear solver";
      goto fail;
    }
    /* no Jacobian function: CVODE's difference quotients, one RHS call per column */
    if ((flag = CVodeSetLinearSolver(s->mem, s->ls, s->jac)) != CV_SUCCESS) {
      what = "CVodeSetLinearSolver";
      goto fail;
    }
  } else {
    s->nls = SUNNonlinSol_FixedPoint(s->y, 0, s->sunctx);
    if (!s->nls) {
      what = "fixed-point solver";
      goto fail;
    }
    if ((flag = CVodeSetNonlinearSolver(s->mem, s->nls)) != CV_SUCCESS) {
      what = "CVodeSetNonlinearSolver";
      goto fail;
    }
  }
  /* nominal magnitude of each state, from its unit (sim.h); scaled by rtol per run */
  memcpy(s->atol_nominal, s->scale, sizeof(double) * (size_t)ny);
  *out = s;
  return HS_OK;
fail:
  hs_cvode_free(&s);
  if (flag) {
    char *name = CVodeGetReturnFlagName(flag); /* malloc'd by SUNDIALS 6 */
    int rc = hs_error_set(err, flag == CV_MEM_FAIL ? HS_ENOMEM : HS_ESOLVER,
                          "cvode: %s failed with %s", what, name ? name : "?");
    free(name);
    return rc;
  }
  return hs_error_set(err, HS_ENOMEM, "cvode: cannot allocate the %s (%d states)", what, m->nx);
}

void hs_cvode_get_stats(const hs_cvode *s, hs_cvode_stats *out) {
  *out = s->stats;
  out->nnz = s->sp.nnz;
  out->ncolors = s->sp.ncolors;
}

/* Adds CVODE's counters since the last (re)initialisation to the run's totals. */
static void add_counters(hs_cvode *s) {
  long nst = 0, nfe = 0, nfels = 0, nje = 0;
  CVodeGetNumSteps(s->mem, &nst);
  CVodeGetNumRhsEvals(s->mem, &nfe);
  if (s->method == HS_METHOD_CVODE_BDF) {
    CVodeGetNumLinRhsEvals(s->mem, &nfels);
    CVodeGetNumJacEvals(s->mem, &nje);
  }
  s->stats.steps += nst;
  s->stats.rhs_evals += nfe + nfels + s->jac_rhs;
  s->jac_rhs = 0;
  s->stats.jac_evals += nje;
}

static int solver_failure(hs_cvode *s, int flag, double t, hs_error *err) {
  char *name = CVodeGetReturnFlagName(flag); /* malloc'd by SUNDIALS 6 */
  int rc;
  if (flag == CV_RHSFUNC_FAIL && s->rhs_code < 0)
    rc = hs_error_set(err, HS_ESOLVER, "plant derivative failed (code %d) at t = %.6g s (CVODE "
                      "%s)", s->rhs_code, t, name ? name : "?");
  else
    rc = hs_error_set(err, HS_ESOLVER, "CVODE failed with %s at t = %.6g s: %s",
                      name ? name : "?", t, s->cv_msg);
  free(name);
  return rc;
}

int hs_cvode_run(hs_cvode *s, const hs_sim_config *cfg, double *x, const double u0[2],
                 hs_controller_fn controller, void *cctx, hs_observer_fn observer, void *octx,
                 hs_error *err) {
  const hs_model *m = s->model;
  const int n = s->sys.n;
  const int sparse = s->stats.sparse;
  memset(&s->stats, 0, sizeof s->stats);
  s->stats.sparse = sparse;
  s->jac_rhs = 0;
  if (cfg->method != s->method)
    return hs_error_set(err, HS_EINVAL, "solver.method = %d: the CVODE handle was created "
                        "for method %d", (int)cfg->method, (int)s->method);
  int rc0 = hs_sim_check_start(m, cfg, x, err);
  if (rc0) return rc0;
  if (!(cfg->rtol >= 1e-12 && cfg->rtol <= 0.1))
    return hs_error_set(err, HS_EINVAL, "solver.rtol = %g: must be in [1e-12, 0.1]", cfg->rtol);
  if (!(isfinite(cfg->atol_scale) && cfg->atol_scale > 0.0 && cfg->atol_scale <= 1e6))
    return hs_error_set(err, HS_EINVAL, "solver.atol_scale = %g: must be in (0, 1e6]",
                        cfg->atol_scale);
  if (!(isfinite(cfg->max_step) && cfg->max_step >= 0.0))
    return hs_error_set(err, HS_EINVAL, "solver.max_step_s = %g s: must be >= 0 (0 = no "
                        "limit)", cfg->max_step);
  /* the run's tolerances: the nominal magnitudes scaled (CVODE copies the vector) */
  const double k_atol = cfg->atol_scale * cfg->rtol;
  double *a = N_VGetArrayPointer(s->atol);
  for (int i = 0; i < n; ++i) a[i] = k_atol * s->atol_nominal[i];
  int flag = CVodeSVtolerances(s->mem, cfg->rtol, s->atol);
  if (flag != CV_SUCCESS) return solver_failure(s, flag, 0.0, err);
  /* CVODE treats 0 as "no limit" too */
  if ((flag = CVodeSetMaxStep(s->mem, cfg->max_step)) != CV_SUCCESS)
    return solver_failure(s, flag, 0.0, err);

  s->u[0] = u0 ? u0[0] : 0.0;
  s->u[1] = u0 ? u0[1] : 0.0;
  s->rhs_code = 0;
  s->cv_msg[0] = '\0';
  double *y = N_VGetArrayPointer(s->y);
  const long nsteps = (long)ceil(cfg->duration / cfg->dt - 1e-9);
  const long ce = cfg->control_every, oe = cfg->output_every;
  int need_init = 1; /* CVODE's history is empty or belongs to an earlier input */
  int rc;
  long k = 0;
  for (;;) {
    /* t from the grid index, as in hs_sim_run */
    const double t = (double)k * cfg->dt;
    if (controller && k % ce == 0 && k < nsteps) {
      if (s->sys.cont.fn) {
        /* continuous control: the sampler of the sampled sensors; u is the RHS's own */
        double u_dummy[2] = {s->u[0], s->u[1]};
        if ((rc = controller(cctx, t, x, u_dummy))) return rc;
      } else {
        double u_old[2] = {s->u[0], s->u[1]};
        if ((rc = controller(cctx, t, x, s->u))) return rc;
        /* a changed held input is a jump in the RHS: the multistep history must not
         * straddle it (integrating on through such kinks leaves an error of ~1e-6 rad
         * that no tolerance removes, measured on the arm step). An unchanged one (a
         * saturated or settled loop) keeps the RHS smooth: CVODE stops at the sample
         * (CVodeSetStopTime) and continues without a restart. Under continuous control
         * there is no held input and no restart at all */
        if (memcmp(u_old, s->u, sizeof u_old) != 0) need_init = 1;
      }
    }
    if (observer && (k % oe == 0 || k == nsteps)) {
      if ((rc = observer(octx, t, x, s->u))) return rc;
    }
    if (k == nsteps) break;
    /* next grid event: controller sample, observer call or the end */
    long k_ctl = controller ? (k / ce + 1) * ce : nsteps;
    if (k_ctl > nsteps) k_ctl = nsteps;
    long k_next = observer ? (k / oe + 1) * oe : nsteps;
    if (k_next > k_ctl) k_next = k_ctl;
    if (need_init) {
      if (k > 0) { /* CVodeReInit zeroes CVODE's counters: keep this run's so far */
        add_counters(s);
        ++s->stats.restarts;
      }
      memcpy(y, x, sizeof(double) * (size_t)n);
      if ((flag = CVodeReInit(s->mem, t, s->y)) != CV_SUCCESS)
        return solver_failure(s, flag, t, err);
      need_init = 0;
    }
    /* the held input changes at the next controller sample: CVODE must not step past
     * it (it would integrate the old input beyond the sample and interpolate back) */
    const double t_stop = (double)k_ctl * cfg->dt;
    if ((flag = CVodeSetStopTime(s->mem, t_stop)) != CV_SUCCESS)
      return solver_failure(s, flag, t, err);
    const double t_next = (double)k_next * cfg->dt;
    double t_ret = t;
    memcpy(s->x_prev, x, sizeof(double) * (size_t)n);
    flag = CVode(s->mem, t_next, s->y, &t_ret, CV_NORMAL);
    s->stats.t = t_ret;
    if (flag < 0) {
      add_counters(s);
      return solver_failure(s, flag, t_ret, err);
    }
    memcpy(x, y, sizeof(double) * (size_t)n);
    int bad = hs_state_check_ranges(m, s->lo, s->hi, x); /* the plant's part of y */
    if (bad >= 0) {
      add_counters(s);
      return hs_error_set(err, HS_EDIVERGED,
                          "simulation diverged at t = %.6g s: state %s = %g %s (last good "
                          "value %g %s at t = %.6g s)",
                          t_next, m->states[bad].name, x[bad], m->states[bad].unit,
                          s->x_prev[bad], m->states[bad].unit, t);
    }
    k = k_next;
  }
  add_counters(s);
  s->stats.t = (double)nsteps * cfg->dt;
  return HS_OK;
}
