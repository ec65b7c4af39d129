/* hscara plan: the minimum time of a scenario's path and the limit that binds where
 * (plan.h), and whether the scenario's own reference fits the plant, by how much it does
 * not, and what supply pressure or valve would make it fit. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "hscara/damping.h"
#include "hscara/plan.h"
#include "hscara/shaper.h"

enum { OPT_SET = 1, OPT_INTERVALS };

static const hs_cli_option options[] = {
    {"set", 's', 1, OPT_SET}, {"intervals", 'n', 1, OPT_INTERVALS}, {NULL, 0, 0, 0}};

static void print_limits(const hs_model *m, const hs_plan_limits *l, const hs_traj_params *tp) {
  const double deg = 180.0 / HS_PI;
  printf("plant limits (supply %.4g MPa gauge):\n", 1e-6 * m->params.supply_pressure);
  for (int j = 0; j < 2; ++j) {
    /* no-load speed at full opening, leak neglected: q sqrt(p_s - p_t) / D_M */
    const double w0 = l->q_coef[j] * sqrt(l->p_avail) / l->dm[j];
    printf("  joint %d  torque %.4g N m (D_M %.3g m^3/rad), full-opening no-load speed %.4g "
           "rad/s (%.4g deg/s), stops [%.4g, %.4g] deg\n", j + 1, l->torque_max[j], l->dm[j], w0,
           w0 * deg, l->angle_min[j] * deg, l->angle_max[j] * deg);
  }
  if (l->k_col > 0.0) {
    double wc;
    hs_column_top_mode(m, &wc, NULL);
    printf("  column   %.5g N m/rad (1 deg of twist per %.4g N m of actuator 1's torque), top "
           "mode with the arm's motion prescribed %.4g Hz\n", l->k_col, l->k_col * HS_DEG,
           wc / (2.0 * HS_PI));
  } else {
    printf("  column   rigid support\n");
  }
  printf("  jerk limit %.4g m/s^3%s, margin %.4g on the minimum time\n", tp->line.jerk_limit,
         tp->line.jerk_limit > 0.0 ? "" : " (none)", tp->line.margin);
}

static void print_segment(int k, const hs_segment_plan *sp, double margin) {
  char b[64];
  printf("segment %d: (%.4g, %.4g) -> (%.4g, %.4g) m, %.4g m\n", k, sp->p0[0], sp->p0[1],
         sp->p1[0], sp->p1[1], sp->length);
  printf("  acceleration-limited minimum (TOPP-RA): %.4g s, peak %.4g m/s; binding:\n",
         sp->t_topp, sp->peak_speed_topp);
  for (int i = 0; i < sp->nruns; ++i) {
    hs_limit_describe(sp->runs[i].bind, b, sizeof b);
    printf("    %6.4f - %6.4f m  %s\n", sp->runs[i].s0, sp->runs[i].s1, b);
  }
  if (sp->runs_truncated) printf("    (more stretches not shown)\n");
  hs_limit_describe(sp->bind_profile, b, sizeof b);
  printf("  jerk-limited minimum (double-S): %.4g s = %.3g x the bound; peak %.4g m/s, %.4g "
         "m/s^2; closest limit %s at %.4g m (slack %.2g %%)\n", sp->t_min, sp->t_min / sp->t_topp,
         sp->profile.v_lim, sp->profile.a_lim, b, sp->bind_profile_s, 100.0 * sp->slack);
  printf("  planned move (margin %.4g): %.4g s, average %.4g m/s\n", margin, margin * sp->t_min,
         sp->length / (margin * sp->t_min));
}

static void print_demand(const hs_model *m, const hs_plan_demand *d, double t0, double t1) {
  printf("the scenario's reference, %.4g - %.4g s:\n", t0, t1);
  int fits = 1;
  for (int j = 0; j < 2; ++j) {
    char flow[96];
    if (isfinite(d->flow_ratio[j]))
      snprintf(flow, sizeof flow, "valve flow %.3g %% of what the valve passes there",
               100.0 * d->flow_ratio[j]);
    else
      snprintf(flow, sizeof flow, "a load pressure beyond the supply (no flow possible)");
    printf("  joint %d  torque %.3g %% of the limit (at %.4g s), %s (at %.4g s), %.3g deg from "
           "a stop\n", j + 1, 100.0 * d->torque_ratio[j], d->torque_time[j], flow,
           d->flow_time[j], d->stop_margin[j] / HS_DEG);
    if (d->torque_ratio[j] > 1.0 || d->flow_ratio[j] > 1.0 || d->stop_margin[j] < 0.0) fits = 0;
  }
  if (d->twist_max > 0.0)
    printf("  twist a compensated move takes up: %.3g deg\n", d->twist_max / HS_DEG);
  if (fits) {
    printf("  fits the plant's limits\n");
    return;
  }
  printf("  does NOT fit:");
  for (int j = 0; j < 2; ++j) {
    if (d->torque_ratio[j] > 1.0)
      printf(" joint %d needs %.3g x its torque;", j + 1, d->torque_ratio[j]);
    if (d->flow_ratio[j] > 1.0 && isfinite(d->flow_ratio[j]))
      printf(" joint %d needs %.3g x the flow its valve passes;", j + 1, d->flow_ratio[j]);
    if (d->stop_margin[j] < 0.0)
      printf(" joint %d goes %.3g deg beyond a stop;", j + 1, -d->stop_margin[j] / HS_DEG);
  }
  printf("\n  it would fit with a supply of %.4g MPa gauge (now %.4g MPa)", 1e-6 * d->supply_needed,
         1e-6 * m->params.supply_pressure);
  for (int j = 0; j < 2; ++j)
    if (d->flow_ratio[j] > 1.0) {
      if (isfinite(d->rated_flow_needed[j]))
        printf(", or joint %d with a %.3g L/min valve (now %.3g L/min)", j + 1,
               6e4 * d->rated_flow_needed[j], 6e4 * m->valve[j].p.rated_flow);
      else
        printf(", joint %d not with any valve at this supply", j + 1);
    }
  printf("; or take longer (traj.line.scaling: optimal)\n");
}

static int plan_main(int argc, char **argv) {
  hs_cli_parser ps = {argc, argv, 1, 0, "plan"};
  hs_cli_scenario sc = {NULL, (const char **)argv, 0};
  const char *arg;
  int id, intervals = 0;
  while ((id = hs_cli_next(&ps, options, &arg)) != HS_CLI_END) {
    int taken = hs_cli_scenario_arg(&sc, "plan", id, OPT_SET, arg);
    if (taken < 0) return HS_EXIT_USAGE;
    if (taken) continue;
    switch (id) {
    case 'h': fputs(hs_cmd_plan.usage, stdout); return HS_EXIT_OK;
    case OPT_INTERVALS: {
      char *end;
      long v = strtol(arg, &end, 10);
      if (*end || v < 10 || v > 100000) {
        hs_cli_error("plan", "--intervals %s: expected an integer in [10, 100000]", arg);
        return HS_EXIT_USAGE;
      }
      intervals = (int)v;
      break;
    }
    default: return HS_EXIT_USAGE;
    }
  }
  hs_experiment_params p;
  char name[256];
  int rc = hs_cli_load("plan", &sc, &p, name, sizeof name);
  if (rc) return rc;
  hs_error err = {0};
  hs_model *m = NULL;
  if (hs_model_create(&p.plant, &m, &err)) {
    hs_param_qualify_message(err.msg, sizeof err.msg);
    hs_cli_error("plan", "%s: %s", name, err.msg);
    return HS_EXIT_USAGE;
  }
  hs_traj tr;
  hs_j1_pd pd1;
  hs_pid_j1_pd(&p.control.joint[0], &pd1);
  if ((rc = hs_traj_init(&tr, &p.traj, &m->arm, &err)) ||
      (rc = hs_traj_prepare(&tr, m, &pd1, &err))) {
    hs_param_qualify_message(err.msg, sizeof err.msg);
    hs_cli_error("plan", "%s: %s", name, err.msg);
    hs_model_free(&m);
    return HS_EXIT_USAGE;
  }
  if (!tr.cartesian) {
    hs_cli_error("plan", "%s: traj.kind = %s: the planner needs a Cartesian path (line, "
                 "waypoints or cycle)", name, hs_traj_kind_name(p.traj.kind));
    hs_model_free(&m);
    return HS_EXIT_USAGE;
  }
  hs_plan_config cfg;
  hs_plan_config_default(&cfg);
  cfg.jerk = p.traj.line.jerk_limit;
  cfg.torque_fraction = p.traj.line.torque_fraction;
  cfg.flow_fraction = p.traj.line.flow_fraction;
  if (intervals) cfg.intervals = intervals;
  hs_plan_limits lim;
  if (hs_plan_limits_init(&lim, m, p.traj.elbow, &cfg, &err)) {
    hs_cli_error("plan", "%s: %s", name, err.msg);
    hs_model_free(&m);
    return HS_EXIT_USAGE;
  }
  printf("scenario %s: traj.kind %s, scaling %s\n", name, hs_traj_kind_name(p.traj.kind),
         p.traj.kind == HS_TRAJ_CYCLE ? "-" : hs_time_scaling_name(p.traj.line.scaling));
  print_limits(m, &lim, &p.traj);
  if (p.traj.kind != HS_TRAJ_CYCLE) {
    double total = 0.0, total_topp = 0.0;
    for (int k = 0; k < tr.nseg; ++k) {
      const double *a = p.traj.kind == HS_TRAJ_LINE ? p.traj.line.start : p.traj.waypoints.point[k];
      const double *b = p.traj.kind == HS_TRAJ_LINE ? p.traj.line.end : p.traj.waypoints.point[k + 1];
      hs_segment_plan sp;
      if (hs_plan_segment(&lim, &cfg, a, b, &sp, &err)) {
        hs_cli_error("plan", "%s: segment %d: %s", name, k, err.msg);
        hs_model_free(&m);
        return HS_EXIT_USAGE;
      }
      print_segment(k, &sp, p.traj.line.margin);
      total += sp.t_min;
      total_topp += sp.t_topp;
    }
    if (tr.nseg > 1)
      printf("path: minimum %.4g s (bound %.4g s) in motion, plus %.4g s of dwell\n", total,
             total_topp, (tr.nseg - 1) * p.traj.waypoints.dwell);
  } else {
    printf("cycle: period %.4g s (%.4g parts/min): approach %.4g s, cut %.4g s, return %.4g s\n",
           tr.cycle_period, 60.0 / tr.cycle_period, tr.cycle_t_approach, p.traj.cycle.cut_time,
           tr.cycle_t_return);
  }
  if (tr.prepared && isfinite(tr.end_time)) {
    hs_plan_demand d;
    const double t0 = p.traj.start_time, t1 = tr.end_time;
    if (hs_plan_demand_traj(&lim, m, &tr, t0, t1, 4000, &d) == HS_OK) print_demand(m, &d, t0, t1);
  }
  hs_model_free(&m);
  return HS_EXIT_OK;
}

const hs_cli_command hs_cmd_plan = {
    "plan", "the minimum time of a path, the limit that binds where, and what would fit",
    "usage: hscara plan [SCENARIO|NAME] [--set KEY=VALUE ...] [--intervals N]\n"
    "\n"
    "For each straight segment of the scenario's path (traj.kind line or waypoints) prints\n"
    "the plant's limits (stall torque D_M (p_s - p_t), the valve's flow at the load pressure,\n"
    "the stops, joint 1 with the column's twist), the acceleration-limited minimum time\n"
    "(TOPP-RA, N intervals, default 1000) with the limit that binds on each stretch of the\n"
    "path, the jerk-limited minimum time (traj.line.jerk_limit_m_s3) that\n"
    "traj.line.scaling: optimal executes, and the planned move (x traj.line.margin).\n"
    "\n"
    "Then checks the scenario's own reference (any scaling, and the deboning cycle): the\n"
    "torque and valve flow it needs against the limits, by how much it exceeds them, and\n"
    "the supply pressure or valve size with which it would fit. Units: s, m, N m, MPa.\n",
    plan_main};
