/* The metrics table: every summary number with its name, unit and description. See
 * metrics.h. */
#include "hscara/metrics.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

typedef enum metric_kind {
  M_DOUBLE = 0, /* a double field as it is */
  M_TIME,       /* a double field where -1 means "never": reported as +inf */
  M_LONG,       /* a long field */
  M_RTF         /* real-time factor: sim_time / wall_time, NaN without a wall time */
} metric_kind;

typedef struct metric_row {
  hs_metric_info info;
  size_t offset;
  metric_kind kind;
} metric_row;

#define F(field) offsetof(hs_summary, field)
static const metric_row k_metrics[] = {
    {{"max_twist", "rad", "max |column top twist|"}, F(max_twist), M_DOUBLE},
    {{"max_twist_time", "s", "time of the max twist"}, F(max_twist_time), M_DOUBLE},
    {{"max_path_dev", "m", "max |EE - desired| in the fixed frame"}, F(max_dev), M_DOUBLE},
    {{"max_path_dev_x", "m", "max |x_ee - x_ref|"}, F(max_dev_x), M_DOUBLE},
    {{"max_path_dev_y", "m", "max |y_ee - y_ref|"}, F(max_dev_y), M_DOUBLE},
    {{"rms_path_error", "m", "RMS of |EE - desired| from motion start to the end of the run"},
     F(rms_path_error), M_DOUBLE},
    {{"max_twist_deflection", "m",
      "max |actual EE - encoder-implied EE| (deflection caused by the twist)"},
     F(max_twist_deflection), M_DOUBLE},
    {{"max_twist_deflection_x", "m", "max |dx_twist|"}, F(max_dx_twist), M_DOUBLE},
    {{"max_twist_deflection_y", "m", "max |dy_twist|"}, F(max_dy_twist), M_DOUBLE},
    {{"peak_torque1", "N m", "max |hydraulic torque| of joint 1"}, F(peak_torque[0]), M_DOUBLE},
    {{"peak_torque1_time", "s", "time of peak_torque1"}, F(peak_torque_time[0]), M_DOUBLE},
    {{"peak_torque2", "N m", "max |hydraulic torque| of joint 2"}, F(peak_torque[1]), M_DOUBLE},
    {{"peak_torque2_time", "s", "time of peak_torque2"}, F(peak_torque_time[1]), M_DOUBLE},
    {{"torque1_max", "N m", "most positive hydraulic torque of joint 1"}, F(torque_max[0]),
     M_DOUBLE},
    {{"torque1_max_time", "s", "time of torque1_max"}, F(torque_max_time[0]), M_DOUBLE},
    {{"torque1_min", "N m", "most negative hydraulic torque of joint 1"}, F(torque_min[0]),
     M_DOUBLE},
    {{"torque1_min_time", "s", "time of torque1_min"}, F(torque_min_time[0]), M_DOUBLE},
    {{"torque2_max", "N m", "most positive hydraulic torque of joint 2"}, F(torque_max[1]),
     M_DOUBLE},
    {{"torque2_max_time", "s", "time of torque2_max"}, F(torque_max_time[1]), M_DOUBLE},
    {{"torque2_min", "N m", "most negative hydraulic torque of joint 2"}, F(torque_min[1]),
     M_DOUBLE},
    {{"torque2_min_time", "s", "time of torque2_min"}, F(torque_min_time[1]), M_DOUBLE},
    {{"peak_joint_speed1", "rad/s", "max |joint 1 speed|"}, F(peak_joint_speed[0]), M_DOUBLE},
    {{"peak_joint_speed2", "rad/s", "max |joint 2 speed|"}, F(peak_joint_speed[1]), M_DOUBLE},
    {{"peak_ee_speed", "m/s", "max end-effector speed, fixed frame"}, F(peak_ee_speed),
     M_DOUBLE},
    {{"avg_ee_speed", "m/s", "EE path length from motion start to settling (or the end) over "
                             "that time"},
     F(avg_ee_speed), M_DOUBLE},
    {{"path_length", "m", "EE path length used for avg_ee_speed"}, F(path_length), M_DOUBLE},
    {{"motion_start", "s", "when the reference starts to move"}, F(motion_start), M_DOUBLE},
    {{"move_duration", "s", "duration of the planned Cartesian move (a line's length / speed, "
                            "a planned move's time); 0 for a joint-space reference"},
     F(ref_duration), M_DOUBLE},
    {{"t_reach", "s", "after motion start: first time within the settling tolerance (inf: "
                      "never)"},
     F(t_reach), M_TIME},
    {{"t_settle", "s", "after motion start: from then on within the tolerance (inf: not "
                       "within at the end)"},
     F(t_settle), M_TIME},
    {{"final_error_pos", "m", "|EE - final desired point| at the end"}, F(final_error_pos),
     M_DOUBLE},
    {{"final_error_angle1", "rad", "joint 1 minus its final reference at the end"},
     F(final_error_angle[0]), M_DOUBLE},
    {{"final_error_angle2", "rad", "joint 2 minus its final reference at the end"},
     F(final_error_angle[1]), M_DOUBLE},
    {{"min_chamber_pressure", "Pa", "lowest ABSOLUTE chamber pressure (cavitation margin; 0 "
                                    "is vacuum)"},
     F(min_chamber_pressure), M_DOUBLE},
    {{"min_chamber_pressure_time", "s", "time of min_chamber_pressure"},
     F(min_chamber_pressure_time), M_DOUBLE},
    {{"peak_spool", "-", "max |spool position| of either valve (1 = rated stroke)"},
     F(peak_spool), M_DOUBLE},
    {{"peak_supply_flow", "m^3/s", "max total flow drawn from the supply (both valves)"},
     F(peak_supply_flow), M_DOUBLE},
    {{"hydraulic_energy", "J", "energy drawn from the supply: integral of (p_s - p_t) Q_s dt"},
     F(hydraulic_energy), M_DOUBLE},
    {{"ik_failures", "-", "controller samples whose modified set point was unreachable"},
     F(ik_failures), M_LONG},
    {{"twist_rejects", "-", "camera samples rejected by control.twist_limit"},
     F(twist_rejects), M_LONG},
    {{"steps", "-", "integrator steps"}, F(steps), M_LONG},
    {{"sim_time", "s", "simulated time"}, F(sim_time), M_DOUBLE},
    {{"wall_time", "s", "wall-clock time of the run (machine-dependent)"}, F(wall_time),
     M_DOUBLE},
    {{"realtime_factor", "-", "simulated time over wall time (machine-dependent)"},
     F(sim_time), M_RTF},
    {{"cut_max_error", "m", "deboning cycle: max |EE - desired| during the cuts, every cycle "
                            "(NaN for other trajectories)"},
     F(cut_max_error), M_DOUBLE},
    {{"cut_rms_error", "m", "deboning cycle: RMS of |EE - desired| during the cuts, every "
                            "cycle (NaN for other trajectories)"},
     F(cut_rms_error), M_DOUBLE},
    {{"cycles_late", "-", "deboning cycle: cycles not back within 1 mm of home at the end of "
                          "their period (NaN for other trajectories)"},
     F(cycles_late), M_DOUBLE},
    {{"standstill_cmd_rms1", "V", "valve 1 command's RMS about its mean while the reference "
                                  "has rested 0.2 s or more (a limit cycle's amplitude / sqrt 2; "
                                  "NaN: never at rest)"},
     F(standstill_cmd_rms[0]), M_DOUBLE},
    {{"standstill_cmd_rms2", "V", "the same for valve 2"}, F(standstill_cmd_rms[1]), M_DOUBLE},
    {{"standstill_supply_flow", "m^3/s", "mean flow drawn from the supply while the reference "
                                         "has rested 0.2 s or more (NaN: never at rest)"},
     F(standstill_supply_flow), M_DOUBLE},
};
#undef F
#define NMETRICS ((int)(sizeof k_metrics / sizeof k_metrics[0]))

int hs_metric_count(void) { return NMETRICS; }

const hs_metric_info *hs_metric_at(int i) {
  return i >= 0 && i < NMETRICS ? &k_metrics[i].info : NULL;
}

/* Names the run report used for the same quantities before it took this table's: still
 * read (a study file, an objective) as the metric they named. */
static const struct {
  const char *old, *name;
} k_aliases[] = {
    {"max_path_deviation", "max_path_dev"},     {"max_dev_x", "max_path_dev_x"},
    {"max_dev_y", "max_path_dev_y"},            {"max_dx_twist", "max_twist_deflection_x"},
    {"max_dy_twist", "max_twist_deflection_y"}, {"real_time_factor", "realtime_factor"},
};

int hs_metric_index(const char *name) {
  if (!name) return -1;
  for (int i = 0; i < NMETRICS; ++i)
    if (strcmp(k_metrics[i].info.name, name) == 0) return i;
  for (size_t a = 0; a < sizeof k_aliases / sizeof k_aliases[0]; ++a)
    if (strcmp(k_aliases[a].old, name) == 0) return hs_metric_index(k_aliases[a].name);
  return -1;
}

void hs_summary_metrics(const hs_summary *s, double *values) {
  const char *base = (const char *)s;
  for (int i = 0; i < NMETRICS; ++i) {
    const metric_row *r = &k_metrics[i];
    double v;
    long l;
    switch (r->kind) {
    case M_LONG:
      memcpy(&l, base + r->offset, sizeof l);
      v = (double)l;
      break;
    case M_RTF:
      v = s->wall_time > 0.0 ? s->sim_time / s->wall_time : NAN;
      break;
    default:
      memcpy(&v, base + r->offset, sizeof v);
      if (r->kind == M_TIME && v < 0.0) v = INFINITY;
      break;
    }
    if (r->offset == offsetof(hs_summary, wall_time) && !(v > 0.0)) v = NAN;
    values[i] = v;
  }
}

void hs_record_cut_errors(const hs_record *r, const hs_traj *tr, int first, int n, double *max,
                          double *rms) {
  *max = *rms = NAN;
  if (tr->p.kind != HS_TRAJ_CYCLE) return;
  const int last = n < 0 ? tr->p.cycle.count : first + n;
  double sum = 0.0, dmax = 0.0;
  long count = 0;
  for (int c = first; c < last && c < tr->p.cycle.count; ++c) {
    double c0, c1;
    if (hs_traj_cycle_cut(tr, c, &c0, &c1)) continue;
    for (long k = 0; k < r->nrow; ++k) {
      const double *row = r->data + k * r->ncol;
      if (row[HS_REC_T] < c0 - 1e-12 || row[HS_REC_T] > c1 + 1e-12) continue;
      const double d = hypot(row[HS_REC_X_EE] - row[HS_REC_X_REF],
                             row[HS_REC_Y_EE] - row[HS_REC_Y_REF]);
      dmax = fmax(dmax, d);
      sum += d * d;
      ++count;
    }
  }
  if (count > 0) {
    *max = dmax;
    *rms = sqrt(sum / (double)count);
  }
}

double hs_record_cycle_home_error(const hs_record *r, const hs_traj *tr, int k) {
  const double P = tr->cycle_period, ta = tr->p.start_time + k * P, tb = ta + P;
  double home_err = INFINITY;
  for (long i = 0; i < r->nrow; ++i) {
    const double *row = r->data + i * r->ncol;
    if (row[HS_REC_T] < ta - 1e-12 || row[HS_REC_T] > tb + 1e-12) continue;
    home_err = hypot(row[HS_REC_X_EE] - tr->p.cycle.home[0],
                     row[HS_REC_Y_EE] - tr->p.cycle.home[1]);
  }
  return home_err;
}

double hs_record_cycles_late(const hs_record *r, const hs_traj *tr) {
  if (tr->p.kind != HS_TRAJ_CYCLE) return NAN;
  int late = 0;
  for (int k = 0; k < tr->p.cycle.count; ++k)
    if (!(hs_record_cycle_home_error(r, tr, k) <= HS_CYCLE_HOME_TOL)) ++late;
  return (double)late;
}

/* Row k's reference differs from row k - 1's (k > 0). */
static int ref_moves(const hs_record *r, long k) {
  const double *row = r->data + k * r->ncol, *prev = row - r->ncol;
  return fabs(row[HS_REC_THETA1_REF] - prev[HS_REC_THETA1_REF]) > 1e-9 ||
         fabs(row[HS_REC_THETA2_REF] - prev[HS_REC_THETA2_REF]) > 1e-9;
}

void hs_record_standstill(const hs_record *r, double rest, double cmd_rms[2], double *flow,
                          long *rows) {
  cmd_rms[0] = cmd_rms[1] = *flow = NAN;
  if (rows) *rows = 0;
  double ss[2] = {0, 0}, q = 0.0;
  long count = 0;
  /* each stretch of rows with the reference unchanged: [a, b); its standstill rows are
   * those rest seconds or more after its start, and of these the last half */
  for (long a = 0; a < r->nrow;) {
    long b = a + 1;
    while (b < r->nrow && !ref_moves(r, b)) ++b;
    const double ta = r->data[a * r->ncol + HS_REC_T];
    long k0 = a;
    while (k0 < b && r->data[k0 * r->ncol + HS_REC_T] - ta < rest - 1e-12) ++k0;
    k0 += (b - k0) / 2;
    /* the commands' mean over the stretch's rows, then their squared deviations */
    double mean[2] = {0, 0};
    for (long k = k0; k < b; ++k)
      for (int i = 0; i < 2; ++i) mean[i] += r->data[k * r->ncol + HS_REC_U1 + i];
    for (int i = 0; k0 < b && i < 2; ++i) mean[i] /= (double)(b - k0);
    for (long k = k0; k < b; ++k) {
      const double *row = r->data + k * r->ncol;
      for (int i = 0; i < 2; ++i) ss[i] += (row[HS_REC_U1 + i] - mean[i]) * (row[HS_REC_U1 + i] - mean[i]);
      q += row[HS_REC_QS];
      ++count;
    }
    a = b;
  }
  if (rows) *rows = count;
  if (count == 0) return;
  for (int i = 0; i < 2; ++i) cmd_rms[i] = sqrt(ss[i] / (double)count);
  *flow = q / (double)count;
}
