/* The loop's measured loads: the knife force sensor feeding the cut's feed-forward and the
 * load cell feeding the payload's. See adapt.h.
 *
 * Knife force sensor. The cut's timing is the cycle's (where along the path the knife meets
 * the part); its force is what nobody knows in advance. The controller keeps the cut's
 * shape s(t) in [0, 1] (the smoothstep windows of the cuts, supply.h) and estimates its
 * magnitude from each new reading r taken at the exposure time t_e = t - latency while
 * s(t_e) >= 1/2 (away from the ramps, where a small timing error divides badly):
 *     F_hat <- F_hat + kappa (r / s(t_e) - F_hat),  kappa = 1 - exp(-2 pi f_c / rate),
 * f_c = control.force.crossover_Hz (0: kappa = 1, every reading taken as it is). F_hat
 * starts at the model's cut (control.model.cut_force_N) and is held between the cuts, so
 * that from the second cut on the plan (feed-forward, pre-compensation, the LQG's
 * reference: all affine in the force, hs_motion_cut_force_enable) anticipates the cut as
 * it does a known one; the first cut is met by the model's value until the sensor has seen
 * it (its onset, the sensor's latency and 1/f_c).
 *
 * Load cell. The gripper's load cell weighs the part at rest at the start of the run and of
 * each cycle (the arm is home; with a payload schedule, traj.cycle.payload_file, each part
 * is weighed as it is picked): m_hat = m + N(0, sigma^2), and the plan's payload is set to
 * it for the cycle (hs_motion_payload_enable). Its noise stream: seed * 4 + 4 + 2^41. */
#include "adapt.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/plant.h"
#include "hscara/sense.h"
#include "hscara/traj.h"

struct hs_adapt {
  const hs_model *m;        /* the plant */
  hs_motion *motion;
  /* knife force sensor */
  int force_on;
  hs_twist_sensor fs;
  hs_ee_load shape;         /* the cuts' windows at 1 N */
  double f_plant;           /* N, the plant's cut (what the sensor reads at s = 1) */
  double f_belief;          /* N, the model's */
  double kappa;
  /* load cell */
  int cell_on;
  double cell_noise;        /* kg */
  uint64_t cell_seed;
  double m_belief;          /* kg */
  double t0, period;
  int count;
  struct adapt_mem {
    double f_hat;           /* N */
    double reading;         /* N, the sensor's held reading */
    int valid;
    int cell_cycle;         /* cycle last weighed, -1 none */
    double m_hat;           /* kg */
    hs_rng cell_rng;
  } s;
};

int hs_adapt_create(const hs_experiment_params *p, hs_loop_inputs inputs, const hs_model *m,
                    const hs_model *mb, const hs_plant_params *bp, const hs_traj *tr,
                    hs_motion *motion, double h, hs_adapt **out, hs_error *err) {
  *out = NULL;
  const hs_sense_params *sp = &p->sense;
  const int force = sp->force_rate != 0.0, cell = sp->load_cell != 0;
  /* the ranges first, whatever else is on (the messages name the keys) */
  hs_twist_sensor probe;
  int rc = hs_force_sensor_init(&probe, sp, h, err);
  hs_twist_sensor_free(&probe);
  if (rc) return rc;
  if (!(isfinite(p->control.force_crossover) && p->control.force_crossover >= 0.0 &&
        (!force || p->control.force_crossover < 0.5 * sp->force_rate)))
    return hs_error_set(err, HS_EINVAL, "control.force.crossover_Hz = %g Hz: must be >= 0 and "
                        "below half the force sensor's rate (sense.force.rate_Hz = %g Hz)",
                        p->control.force_crossover, sp->force_rate);
  if (!(isfinite(sp->load_cell_noise) && sp->load_cell_noise >= 0.0))
    return hs_error_set(err, HS_EINVAL, "sense.load_cell.noise_kg = %g kg: must be >= 0",
                        sp->load_cell_noise);
  if (!force && !cell) return HS_OK;
  const char *key = force ? "sense.force.rate_Hz" : "sense.load_cell.enabled";
  if (inputs != HS_LOOP_SCENARIO || !motion)
    return hs_error_set(err, HS_EINVAL, "%s: the reading feeds the feed-forward's plan "
                        "(control.ff.joint1_gain / joint2_gain > 0, the scenario's own "
                        "trajectory); there is none", key);
  if (force && (p->traj.kind != HS_TRAJ_CYCLE || p->traj.cycle.cut_force < 0.0))
    return hs_error_set(err, HS_EINVAL, "sense.force.rate_Hz = %g Hz: the knife force sensor "
                        "measures a cycle's cuts (traj.kind cycle), not %s", sp->force_rate,
                        hs_traj_kind_name(p->traj.kind));
  if (cell && p->control.rls.enabled)
    return hs_error_set(err, HS_EINVAL, "sense.load_cell.enabled: the payload is weighed; "
                        "control.rls.enabled would estimate it too (one source of it)");
  hs_adapt *a = calloc(1, sizeof *a);
  if (!a) return hs_error_set(err, HS_ENOMEM, "loop: cannot allocate the load sensors");
  a->m = m;
  a->motion = motion;
  if (force) {
    if ((rc = hs_force_sensor_init(&a->fs, sp, h, err))) goto fail;
    a->force_on = 1;
    a->f_plant = p->traj.cycle.cut_force;
    a->f_belief = isnan(p->control.model.cut_force) ? p->traj.cycle.cut_force
                                                    : p->control.model.cut_force;
    /* the cuts' windows at 1 N, and the controller's model with its cut 1 N stronger */
    const double e[2] = {tr->cycle_e_cut[0], tr->cycle_e_cut[1]};
    memset(&a->shape, 0, sizeof a->shape);
    a->shape.force[0] = -e[0];
    a->shape.force[1] = -e[1];
    a->shape.period = tr->cycle_period;
    a->shape.count = p->traj.cycle.count;
    a->shape.ramp = 5e-3; /* as the loop's cycle load */
    hs_traj_cycle_cut(tr, 0, &a->shape.t_on, &a->shape.t_off);
    hs_ee_load l1 = a->shape;
    l1.force[0] *= a->f_belief + 1.0;
    l1.force[1] *= a->f_belief + 1.0;
    hs_model *plus1 = NULL;
    if ((rc = hs_model_create_loaded(bp, &l1, &plus1, err))) goto fail;
    rc = hs_motion_cut_force_enable(motion, tr, p->solver.duration, plus1, err);
    hs_model_free(&plus1);
    if (rc) goto fail;
    a->kappa = p->control.force_crossover > 0.0
                   ? 1.0 - exp(-2.0 * HS_PI * p->control.force_crossover / sp->force_rate)
                   : 1.0;
  }
  if (cell) {
    if ((rc = hs_motion_payload_enable(motion, tr, p->solver.duration, err))) goto fail;
    a->cell_on = 1;
    a->cell_noise = sp->load_cell_noise;
    a->cell_seed = (uint64_t)sp->seed * 4u + 4u + (1ull << 41);
    a->m_belief = mb->arm.p.payload_mass;
    a->t0 = p->traj.start_time;
    a->period = p->traj.kind == HS_TRAJ_CYCLE ? tr->cycle_period : 0.0;
    a->count = p->traj.kind == HS_TRAJ_CYCLE ? p->traj.cycle.count : 1;
  }
  hs_adapt_reset(a);
  *out = a;
  return HS_OK;
fail:
  hs_adapt_free(&a);
  return rc;
}

void hs_adapt_free(hs_adapt **ap) {
  if (!ap || !*ap) return;
  hs_twist_sensor_free(&(*ap)->fs);
  free(*ap);
  *ap = NULL;
}

void hs_adapt_reset(hs_adapt *a) {
  memset(&a->s, 0, sizeof a->s);
  a->s.f_hat = a->f_belief;
  a->s.cell_cycle = -1;
  a->s.m_hat = NAN;
  hs_rng_seed(&a->s.cell_rng, a->cell_seed);
  if (a->force_on) {
    hs_twist_sensor_reset(&a->fs);
    hs_motion_set_cut_force(a->motion, 0.0);
  }
  if (a->cell_on) hs_motion_set_payload(a->motion, 0.0);
}

void hs_adapt_sample(hs_adapt *a, double t) {
  struct adapt_mem *s = &a->s;
  if (a->cell_on) {
    int k = 0;
    if (a->period > 0.0 && t >= a->t0) k = (int)floor((t - a->t0) / a->period);
    if (k >= a->count) k = a->count - 1;
    if (k != s->cell_cycle) {
      /* the part at rest in the gripper: the plant's payload of this cycle */
      s->m_hat = a->m->arm.p.payload_mass + a->cell_noise * hs_rng_gauss(&s->cell_rng);
      s->cell_cycle = k;
      hs_motion_set_payload(a->motion, s->m_hat - a->m_belief);
    }
  }
  if (a->force_on) {
    const double f = a->f_plant * hs_ee_load_factor(&a->m->load, t);
    if (hs_twist_sensor_sample(&a->fs, t, f, &s->reading, &s->valid)) {
      const double sh = hs_ee_load_factor(&a->shape, t - a->fs.latency);
      if (sh >= 0.5) s->f_hat += a->kappa * (s->reading / sh - s->f_hat);
    }
    hs_motion_set_cut_force(a->motion, s->f_hat - a->f_belief);
  }
}

void hs_adapt_estimates(const hs_adapt *a, double *cut_force, double *payload) {
  *cut_force = a && a->force_on ? a->s.f_hat : NAN;
  *payload = a && a->cell_on ? a->s.m_hat : NAN;
}

size_t hs_adapt_mem_size(const hs_adapt *a) {
  return sizeof a->s + hs_twist_sensor_mem_size(&a->fs);
}

void hs_adapt_mem_save(const hs_adapt *a, void *buf) {
  char *b = buf;
  memcpy(b, &a->s, sizeof a->s);
  hs_twist_sensor_mem_save(&a->fs, b + sizeof a->s);
}

void hs_adapt_mem_restore(hs_adapt *a, const void *buf) {
  const char *b = buf;
  memcpy(&a->s, b, sizeof a->s);
  hs_twist_sensor_mem_restore(&a->fs, b + sizeof a->s);
}
