/* The deboning cycle: parts on a conveyor, one cut per part in the conveyor's frame,
 * approach and return as quintic Hermite curves. See traj.h.
 *
 * Period P = pitch / conveyor speed (0.3 m at 0.5 m/s: 0.6 s, 100 parts a minute). In
 * cycle k (t_k = t0 + k P) the knife
 *   approach  t_k .. t_k + T_a: from home at rest to the station, arriving with the
 *             conveyor's velocity v_c e_c and no acceleration;
 *   cut       t_m = t_k + T_a .. t_m + T_c: C(t) = S + v_c (t - t_m) e_c + l s(tau) e_cut,
 *             tau = (t - t_m) / T_c, s the quintic rest-to-rest scaling: in the frame that
 *             rides with the part (origin where the part was at t_m) the knife runs the
 *             straight cut of length l from rest to rest;
 *   return    until t_k + P: from the cut's end, leaving with v_c e_c and no acceleration,
 *             home to rest;
 * T_a = share (P - T_c), the return the rest. Position, velocity and acceleration are
 * continuous at every phase boundary (the quintic Hermite curve matches all three:
 * Biagiotti & Melchiorri, Trajectory Planning for Automatic Machines and Robots, 2008,
 * sec. 2.1.5). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "traj_internal.h"

#define CYCLE_CHECK_SAMPLES 2000

void hs_traj_cycle_params_default(hs_traj_cycle_params *c) {
  /* a conveyor running in +x at y ~ 0.6 m, 0.40-0.65 m from the column axis: the cut
   * runs across the belt towards the robot, 0.15 m in 0.2 s, while the part moves 0.1 m */
  c->station[0] = 0.40;
  c->station[1] = 0.65;
  c->home[0] = 0.45;
  c->home[1] = 0.60;
  c->conveyor_direction = 0.0;
  c->conveyor_speed = 0.5;
  c->pitch = 0.3;
  c->cut_length = 0.15;
  c->cut_time = 0.2;
  c->cut_direction = -0.5 * HS_PI;
  c->cut_force = 0.0;
  c->approach_share = 0.5;
  c->count = 5;
}

/* Coefficients of the quintic through (p0, v0, a0) at 0 and (p1, v1, a1) at T. */
static void quintic(double p0, double v0, double a0, double p1, double v1, double a1, double T,
                    double c[6]) {
  const double T2 = T * T, T3 = T2 * T, T4 = T3 * T, T5 = T4 * T, d = p1 - p0;
  c[0] = p0;
  c[1] = v0;
  c[2] = 0.5 * a0;
  c[3] = (20.0 * d - (8.0 * v1 + 12.0 * v0) * T - (3.0 * a0 - a1) * T2) / (2.0 * T3);
  c[4] = (-30.0 * d + (14.0 * v1 + 16.0 * v0) * T + (3.0 * a0 - 2.0 * a1) * T2) / (2.0 * T4);
  c[5] = (12.0 * d - 6.0 * (v1 + v0) * T - (a1 - a0) * T2) / (2.0 * T5);
}

static void poly_eval(const double c[6], double t, double *p, double *v, double *a) {
  *p = c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * c[5]))));
  *v = c[1] + t * (2.0 * c[2] + t * (3.0 * c[3] + t * (4.0 * c[4] + t * 5.0 * c[5])));
  *a = 2.0 * c[2] + t * (6.0 * c[3] + t * (12.0 * c[4] + t * 20.0 * c[5]));
}

int hs_traj_cycle_init(hs_traj *tr, hs_error *err) {
  const hs_traj_cycle_params *c = &tr->p.cycle;
#define REQ(cond, key, fmt, ...)                                                              \
  if (!(cond)) return hs_error_set(err, HS_EINVAL, "traj.cycle." key " = " fmt, __VA_ARGS__)
  REQ(isfinite(c->conveyor_speed) && c->conveyor_speed > 0.0, "conveyor_speed_m_s",
      "%g m/s: must be > 0", c->conveyor_speed);
  REQ(isfinite(c->pitch) && c->pitch > 0.0, "pitch_m", "%g m: must be > 0", c->pitch);
  REQ(isfinite(c->cut_length) && c->cut_length > 0.0, "cut_length_m", "%g m: must be > 0",
      c->cut_length);
  const double P = c->pitch / c->conveyor_speed;
  REQ(isfinite(c->cut_time) && c->cut_time > 0.0 && c->cut_time < P, "cut_time_s",
      "%g s: must be in (0, %g) s, the period pitch / conveyor speed", c->cut_time, P);
  REQ(isfinite(c->conveyor_direction), "conveyor_direction_rad", "%g: must be finite",
      c->conveyor_direction);
  REQ(isfinite(c->cut_direction), "cut_direction_rad", "%g: must be finite", c->cut_direction);
  REQ(isfinite(c->cut_force) && c->cut_force >= 0.0, "cut_force_N", "%g N: must be >= 0",
      c->cut_force);
  REQ(isfinite(c->approach_share) && c->approach_share > 0.0 && c->approach_share < 1.0,
      "approach_share", "%g: must be in (0, 1)", c->approach_share);
  REQ(c->count >= 1 && c->count <= 100000, "count", "%d: must be in [1, 100000]", c->count);
  REQ(isfinite(c->station[0]) && isfinite(c->station[1]), "station_m", "(%g, %g) m: must be "
      "finite", c->station[0], c->station[1]);
  REQ(isfinite(c->home[0]) && isfinite(c->home[1]), "home_m", "(%g, %g) m: must be finite",
      c->home[0], c->home[1]);
#undef REQ
  tr->cycle_period = P;
  const double tn = P - c->cut_time;
  tr->cycle_t_approach = c->approach_share * tn;
  tr->cycle_t_return = tn - tr->cycle_t_approach;
  const double ec[2] = {cos(c->conveyor_direction), sin(c->conveyor_direction)};
  const double ang = c->conveyor_direction + c->cut_direction;
  const double eu[2] = {cos(ang), sin(ang)};
  memcpy(tr->cycle_e_conv, ec, sizeof ec);
  memcpy(tr->cycle_e_cut, eu, sizeof eu);
  const double v = c->conveyor_speed;
  for (int i = 0; i < 2; ++i) {
    const double cut_end = c->station[i] + v * c->cut_time * ec[i] + c->cut_length * eu[i];
    quintic(c->home[i], 0.0, 0.0, c->station[i], v * ec[i], 0.0, tr->cycle_t_approach,
            tr->cycle_poly[0][i]);
    quintic(cut_end, v * ec[i], 0.0, c->home[i], 0.0, 0.0, tr->cycle_t_return,
            tr->cycle_poly[1][i]);
  }
  tr->nseg = 0;
  tr->length = 0.0;
  tr->end_time = tr->p.start_time + c->count * P;
  /* one period covers every pose the cycle takes */
  double prev[2] = {c->home[0], c->home[1]};
  for (int k = 0; k <= CYCLE_CHECK_SAMPLES; ++k) {
    const double t = tr->p.start_time + P * k / CYCLE_CHECK_SAMPLES;
    double pos[2], vel[2], acc[2], th[2];
    hs_traj_cycle_eval(tr, t, pos, vel, acc);
    if (hs_traj_cart_point(tr, pos, th) != HS_OK) {
      char where[96];
      snprintf(where, sizeof where, "traj.cycle: point at %.4g s into the cycle",
               t - tr->p.start_time);
      return hs_traj_unreachable(tr, err, where, pos);
    }
    tr->length += hypot(pos[0] - prev[0], pos[1] - prev[1]);
    memcpy(prev, pos, sizeof prev);
  }
  tr->length *= c->count;
  return HS_OK;
}

void hs_traj_cycle_eval(const hs_traj *tr, double t, double pos[2], double vel[2],
                        double acc[2]) {
  const hs_traj_cycle_params *c = &tr->p.cycle;
  const double t0 = tr->p.start_time, P = tr->cycle_period;
  for (int i = 0; i < 2; ++i) {
    pos[i] = c->home[i];
    vel[i] = acc[i] = 0.0;
  }
  if (t < t0 || t >= tr->end_time) return;
  double k = floor((t - t0) / P);
  double tau = t - t0 - k * P;
  const double ta = tr->cycle_t_approach, tc = c->cut_time;
  if (tau < ta) {
    for (int i = 0; i < 2; ++i) poly_eval(tr->cycle_poly[0][i], tau, &pos[i], &vel[i], &acc[i]);
  } else if (tau < ta + tc) {
    const double u = (tau - ta) / tc;
    double s, ds, dds;
    hs_time_scaling_eval2(HS_SCALING_QUINTIC, 0.25, u, &s, &ds, &dds);
    const double v = c->conveyor_speed, l = c->cut_length;
    for (int i = 0; i < 2; ++i) {
      pos[i] = c->station[i] + v * (tau - ta) * tr->cycle_e_conv[i] + l * s * tr->cycle_e_cut[i];
      vel[i] = v * tr->cycle_e_conv[i] + l * ds / tc * tr->cycle_e_cut[i];
      acc[i] = l * dds / (tc * tc) * tr->cycle_e_cut[i];
    }
  } else {
    for (int i = 0; i < 2; ++i)
      poly_eval(tr->cycle_poly[1][i], tau - ta - tc, &pos[i], &vel[i], &acc[i]);
  }
}

int hs_traj_cycle_cut(const hs_traj *tr, int k, double *t0, double *t1) {
  if (tr->p.kind != HS_TRAJ_CYCLE || k < 0 || k >= tr->p.cycle.count) return -1;
  *t0 = tr->p.start_time + k * tr->cycle_period + tr->cycle_t_approach;
  *t1 = *t0 + tr->p.cycle.cut_time;
  return 0;
}

void hs_traj_cycle_part_frame(const hs_traj *tr, int k, double t, const double pos[2],
                              double rel[2]) {
  const hs_traj_cycle_params *c = &tr->p.cycle;
  double tm = tr->p.start_time + k * tr->cycle_period + tr->cycle_t_approach;
  const double *ec = tr->cycle_e_conv;
  double d[2];
  for (int i = 0; i < 2; ++i) d[i] = pos[i] - c->station[i] - c->conveyor_speed * (t - tm) * ec[i];
  rel[0] = d[0] * ec[0] + d[1] * ec[1];
  rel[1] = -d[0] * ec[1] + d[1] * ec[0];
}
