/* R6, R7: paper 001's actuator sizing study. An envelope of joint-1 step moves at the
 * preset's displacement D_M (Fig. 3), and the 1.13 m move for a sweep of D_M at the lab's
 * and the paper's supply, every move one case of the sweep engine's worker pool
 * (hscara/sweep.h), the same engine as `hscara sweep` (studies/sizing-sweep.yaml is this
 * sweep as a study file). The actuators scale geometrically with D_M
 * (hs_study_scale_actuators). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "hscara/study.h"
#include "hscara/sweep.h"
#include "repro.h"

static const double k_envelope_d[] = {0.10, 0.20, 0.30, 0.40, 0.50, 0.60,
                                      0.70, 0.80, 0.90, 1.00, SIZING_DMAX};
#define N_ENVELOPE ((int)(sizeof k_envelope_d / sizeof k_envelope_d[0]))
static const double k_sweep_dm[] = {1.5e-5, 2.0e-5, 2.5e-5, 3.0e-5, 3.5e-5,
                                    4.0e-5, 5.0e-5, 6.5e-5, 8.0e-5};
#define N_SWEEP_DEFAULT ((int)(sizeof k_sweep_dm / sizeof k_sweep_dm[0]))

typedef struct envelope_geom {
  double theta1c;  /* rad, joint 1 centre line: mid-way between its stops */
  double theta2;   /* rad, joint 2, fixed during the moves */
  double reach;    /* m, |joint 1 -> EE| at theta2 */
} envelope_geom;

/* Joint 2 fixed, joint 1 symmetric about the middle of its stops; the reach is chosen so
 * that the largest move (SIZING_DMAX) uses joint 1 up to SIZING_STOP_MARGIN from its
 * stops. Fails if that reach needs joint 2 closer than the margin to its stops. */
static int envelope_geometry(const hs_experiment_params *p, envelope_geom *g, hs_error *err) {
  const hs_actuator_params *a1 = &p->plant.actuator[0], *a2 = &p->plant.actuator[1];
  const double l1 = p->plant.arm.link_length[0], l2 = p->plant.arm.link_length[1];
  const double half = 0.5 * (a1->angle_max - a1->angle_min) - SIZING_STOP_MARGIN;
  if (!(half > 0.0 && half < 0.5 * HS_PI))
    return hs_error_set(err, HS_EINVAL, "sizing: joint 1 stops [%g, %g] deg leave no room",
                        a1->angle_min * RAD2DEG, a1->angle_max * RAD2DEG);
  g->theta1c = 0.5 * (a1->angle_min + a1->angle_max);
  g->reach = SIZING_DMAX / (2.0 * sin(half));
  double c2 = (g->reach * g->reach - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
  if (!(c2 >= -1.0 && c2 <= 1.0))
    return hs_error_set(err, HS_EINVAL, "sizing: a %.3g m move does not fit the arm (reach %.3g m)",
                        SIZING_DMAX, g->reach);
  g->theta2 = acos(c2); /* elbow +1 */
  if (g->theta2 < a2->angle_min + SIZING_STOP_MARGIN || g->theta2 > a2->angle_max - SIZING_STOP_MARGIN)
    return hs_error_set(err, HS_EINVAL, "sizing: joint 2 at %.3g deg is too near its stops",
                        g->theta2 * RAD2DEG);
  return HS_OK;
}

static void sizing_move_params(const hs_experiment_params *base, const envelope_geom *g, double d,
                               double dm, double supply, hs_experiment_params *p) {
  *p = *base;
  p->plant.column.segments = 0;
  p->plant.supply_pressure = supply;
  if (dm != base->plant.actuator[0].displacement || dm != base->plant.actuator[1].displacement)
    hs_study_scale_actuators(p, base, dm);
  const double h = asin(d / (2.0 * g->reach));
  p->traj.kind = HS_TRAJ_JOINT_STEP;
  p->traj.step.from[0] = g->theta1c - h;
  p->traj.step.to[0] = g->theta1c + h;
  p->traj.step.from[1] = p->traj.step.to[1] = g->theta2;
  p->initial_from_traj = 1;
  if (p->solver.duration < SIZING_MIN_DURATION) p->solver.duration = SIZING_MIN_DURATION;
}

/* ------------------------------------------------ the moves as cases of the sweep engine */

typedef struct sizing_study {
  hs_experiment_params base;
  envelope_geom g;
} sizing_study;

/* x = (displacement d in m, D_M in m^3/rad, supply in Pa gauge) -> one step move. */
static void sizing_case(void *ctx, const hs_case_cmd *cmd, hs_case_result *out) {
  const sizing_study *z = ctx;
  hs_experiment_params p;
  sizing_move_params(&z->base, &z->g, cmd->x[0], cmd->x[1], cmd->x[2], &p);
  hs_case_run_params(&p, NULL, NULL, out);
}

static void move_from_result(const hs_case_result *res, double d, double dm, double supply,
                             hs_sizing_move *m) {
  static int k_ts = -1, k_ee, k_w1, k_w2, k_t1, k_t2;
  if (k_ts < 0) {
    k_ts = hs_study_metric_index("t_settle");
    k_ee = hs_study_metric_index("peak_ee_speed");
    k_w1 = hs_study_metric_index("peak_joint_speed1");
    k_w2 = hs_study_metric_index("peak_joint_speed2");
    k_t1 = hs_study_metric_index("peak_torque1");
    k_t2 = hs_study_metric_index("peak_torque2");
  }
  const int ok = res->status == HS_CASE_OK;
  const double *v = res->metrics;
  memset(m, 0, sizeof *m);
  m->displacement = d;
  m->dm = dm;
  m->supply = supply;
  m->ok = ok;
  m->t_settle = ok && isfinite(v[k_ts]) ? v[k_ts] : -1.0;
  m->avg_speed = ok && m->t_settle > 0.0 ? d / m->t_settle : NAN;
  m->peak_speed = ok ? v[k_ee] : NAN;
  m->joint_speed[0] = ok ? v[k_w1] : NAN;
  m->joint_speed[1] = ok ? v[k_w2] : NAN;
  m->torque[0] = ok ? v[k_t1] : NAN;
  m->torque[1] = ok ? v[k_t2] : NAN;
}

/* Runs the moves x[n][3] on the sweep engine's workers (o->jobs, 0: every core) into
 * out[n]; a failed move is counted as the reproduction's failure, with its message. */
static void run_moves(repro_ctx *c, sizing_study *z, const double (*x)[3], int n,
                      hs_sizing_move **out) {
  hs_exec *pool = NULL;
  hs_error err = {0};
  int jobs = c->o->jobs > 0 ? c->o->jobs : hs_cpu_count();
  if (jobs > n) jobs = n;
  int rc = hs_pool_create(jobs, sizing_case, z, 0.0, &pool, &err);
  int next = 0, done = 0;
  static hs_case_result res;
  while (rc == HS_OK && done < n) {
    while (next < n && pool->idle(pool) > 0) {
      hs_case_cmd cmd;
      memset(&cmd, 0, sizeof cmd);
      cmd.id = next;
      cmd.nx = 3;
      memcpy(cmd.x, x[next], sizeof x[next]);
      if ((rc = pool->submit(pool, &cmd, &err)) != HS_OK) break;
      ++next;
    }
    if (rc) break;
    int got = pool->wait(pool, &res, -1, &err);
    if (got < 0) {
      rc = got;
      break;
    }
    if (got == 0) continue;
    const double *xi = x[res.id];
    char name[96];
    snprintf(name, sizeof name, "sizing %.2f m, D_M %.3g, %.1f MPa", xi[0], xi[1], 1e-6 * xi[2]);
    ++c->nrun;
    if (res.status != HS_CASE_OK) {
      repro_run u;
      memset(&u, 0, sizeof u);
      u.name = name;
      hs_error e = {res.status == HS_CASE_INPUT ? HS_EINVAL : HS_EDIVERGED, ""};
      snprintf(e.msg, sizeof e.msg, "%s", res.message);
      hs_rp_run_failed(c, &u, &e);
    } else {
      hs_rp_progress(c, "%-34s %.3g s simulated in %.3g s", name,
                     res.metrics[hs_study_metric_index("sim_time")], res.wall_time);
    }
    move_from_result(&res, xi[0], xi[1], xi[2], out[res.id]);
    ++done;
  }
  hs_exec_free(&pool);
  if (rc != HS_OK) {
    /* the workers could not run: every move not done is a failure with that reason */
    hs_case_result lost;
    memset(&lost, 0, sizeof lost);
    lost.status = HS_CASE_FAILED;
    for (int i = 0; i < n; ++i)
      if (!out[i]->ok && out[i]->displacement == 0.0) {
        repro_run u;
        memset(&u, 0, sizeof u);
        u.name = "sizing";
        hs_rp_run_failed(c, &u, &err);
        move_from_result(&lost, x[i][0], x[i][1], x[i][2], out[i]);
      }
  }
}

double hs_sizing_criterion(const double *dm, const double *avg_speed, int n) {
  int best = -1;
  for (int i = 0; i < n; ++i)
    if (isfinite(avg_speed[i]) && (best < 0 || avg_speed[i] > avg_speed[best])) best = i;
  if (best < 0) return NAN;
  if (best == 0 || best == n - 1 || !isfinite(avg_speed[best - 1]) ||
      !isfinite(avg_speed[best + 1]))
    return dm[best];
  /* vertex of the parabola through the three points in x = ln D_M */
  const double x0 = log(dm[best - 1]), x1 = log(dm[best]), x2 = log(dm[best + 1]);
  const double y0 = avg_speed[best - 1], y1 = avg_speed[best], y2 = avg_speed[best + 1];
  const double den = (x0 - x1) * (x0 - x2) * (x1 - x2);
  const double a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / den;
  const double b = (x2 * x2 * (y0 - y1) + x1 * x1 * (y2 - y0) + x0 * x0 * (y1 - y2)) / den;
  if (!(a < 0.0)) return dm[best];
  double xv = -b / (2.0 * a);
  if (xv < x0) xv = x0;
  if (xv > x2) xv = x2;
  return exp(xv);
}

void hs_rp_sizing_rows(repro_ctx *c, const repro_run *arm) {
  hs_repro_result *r = c->r;
  static const char *const ids[] = {"R6.avg_speed", "R6.peak_speed", "R6.joint1_speed",
                                    "R6.joint2_speed", "R6.torque1", "R6.torque2",
                                    "R7.displacement"};
  const int nids = (int)(sizeof ids / sizeof ids[0]);
  r->sizing_dm = r->sizing_dm_low = NAN;
  if (!(c->o->groups & HS_REPRO_SIZING)) {
    for (int q = 0; q < nids; ++q) hs_rp_row_unavailable(r, ids[q], "not run (group not selected)");
    return;
  }
  hs_experiment_params base;
  hs_error err = {0};
  envelope_geom g;
  if (hs_experiment_preset(PRESET_SIZING, &base) != HS_OK ||
      envelope_geometry(&base, &g, &err) != HS_OK) {
    char why[200];
    snprintf(why, sizeof why, "not available: %.150s", err.msg[0] ? err.msg : "no preset " PRESET_SIZING);
    for (int q = 0; q < nids; ++q) hs_rp_row_unavailable(r, ids[q], why);
    return;
  }
  /* RK4: the envelope's full-opening moves (joint speeds to 500 deg/s) are not among the
   * built-in scenarios whose Heun paths were checked against RK4's (the presets' default
   * method, tests/test_default_method.c); with Heun the sizing table's joint speeds move
   * in their fourth digit */
  base.solver.method = HS_METHOD_RK4;
  hs_rp_progress(c, "sizing: joint 2 fixed at %.1f deg (reach %.3f m), joint 1 symmetric about %.1f deg",
           g.theta2 * RAD2DEG, g.reach, g.theta1c * RAD2DEG);
  const double dm0 = base.plant.actuator[0].displacement;
  /* the envelope at the preset's D_M */
  r->nenvelope = N_ENVELOPE;
  /* the D_M sweep of the largest move; the envelope's last move is the sweep's point at
   * the preset's D_M and 20.7 MPa: not run twice */
  int n = c->o->sweep_points > 0 ? c->o->sweep_points : N_SWEEP_DEFAULT;
  if (n > HS_SIZING_MAX_DM) n = HS_SIZING_MAX_DM;
  double dms[HS_SIZING_MAX_DM];
  for (int i = 0; i < n; ++i)
    dms[i] = n == N_SWEEP_DEFAULT ? k_sweep_dm[i]
                                  : k_sweep_dm[0] * pow(k_sweep_dm[N_SWEEP_DEFAULT - 1] / k_sweep_dm[0],
                                                        (double)i / (double)(n - 1));
  r->nsweep = n;
  /* every move is one case of the sweep engine: the envelope at the preset's D_M, then
   * the D_M sweep of the largest move at both supplies */
  const double supplies[2] = {SIZING_SUPPLY_LOW, SIZING_SUPPLY_HIGH};
  double x[N_ENVELOPE + 2 * HS_SIZING_MAX_DM][3];
  hs_sizing_move *dst[N_ENVELOPE + 2 * HS_SIZING_MAX_DM];
  int nm = 0, reuse = -1;
  for (int k = 0; k < N_ENVELOPE; ++k, ++nm) {
    x[nm][0] = k_envelope_d[k], x[nm][1] = dm0, x[nm][2] = SIZING_SUPPLY_HIGH;
    dst[nm] = &r->envelope[k];
  }
  for (int ps = 0; ps < 2; ++ps)
    for (int i = 0; i < n; ++i) {
      if (ps == 1 && fabs(dms[i] - dm0) <= 1e-9 * dm0 &&
          base.plant.actuator[1].displacement == dm0) {
        reuse = i;
        continue;
      }
      x[nm][0] = SIZING_DMAX, x[nm][1] = dms[i], x[nm][2] = supplies[ps];
      dst[nm++] = &r->sweep[ps][i];
    }
  for (int i = 0; i < nm; ++i) memset(dst[i], 0, sizeof *dst[i]);
  sizing_study z = {base, g};
  run_moves(c, &z, (const double(*)[3])x, nm, dst);
  if (reuse >= 0) r->sweep[1][reuse] = r->envelope[N_ENVELOPE - 1];
  double v[2][HS_SIZING_MAX_DM];
  for (int ps = 0; ps < 2; ++ps)
    for (int i = 0; i < n; ++i) v[ps][i] = r->sweep[ps][i].avg_speed;
  r->sizing_dm_low = hs_sizing_criterion(dms, v[0], n);
  r->sizing_dm = hs_sizing_criterion(dms, v[1], n);

  const hs_sizing_move *big = &r->envelope[N_ENVELOPE - 1];
  if (!big->ok) {
    hs_rp_row_unavailable(r, ids[0], "the 1.13 m move failed");
    hs_rp_row_unavailable(r, ids[1], "the 1.13 m move failed");
  } else {
    hs_rp_row_set(r, ids[0], isfinite(big->avg_speed) ? big->avg_speed : 0.0);
    if (!isfinite(big->avg_speed)) hs_rp_row_note(hs_rp_row_get(r, ids[0]), "never settled: 0");
    hs_rp_row_set(r, ids[1], big->peak_speed);
  }
  /* maxima over the envelope (and the arm-step move, where joint 2 moves too) */
  double w[2] = {0.0, 0.0}, tq[2] = {0.0, 0.0};
  int have = 0;
  for (int k = 0; k < N_ENVELOPE; ++k) {
    if (!r->envelope[k].ok) continue;
    have = 1;
    for (int i = 0; i < 2; ++i) {
      w[i] = fmax(w[i], r->envelope[k].joint_speed[i]);
      tq[i] = fmax(tq[i], r->envelope[k].torque[i]);
    }
  }
  if (arm && arm->ok) {
    have = 1;
    for (int i = 0; i < 2; ++i) {
      w[i] = fmax(w[i], arm->s.peak_joint_speed[i]);
      tq[i] = fmax(tq[i], arm->s.peak_torque[i]);
    }
  }
  for (int q = 2; q < 6; ++q) {
    if (!have) {
      hs_rp_row_unavailable(r, ids[q], "no envelope move ran");
      continue;
    }
    int i = (q - 2) % 2;
    hs_rp_row_set(r, ids[q], q < 4 ? w[i] : tq[i]);
    hs_rp_row_note(hs_rp_row_get(r, ids[q]), arm && arm->ok ? "max over the envelope and the arm-step move"
                                                : "max over the envelope (arm-step not run)");
  }
  if (isfinite(r->sizing_dm)) {
    hs_rp_row_set(r, ids[6], r->sizing_dm);
    hs_rp_row_note(hs_rp_row_get(r, ids[6]), "20.7 MPa; at 14.9 MPa: %.3g m^3/rad", r->sizing_dm_low);
  } else {
    hs_rp_row_unavailable(r, ids[6], "no size settled");
  }
}
