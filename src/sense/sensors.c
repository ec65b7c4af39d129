/* Encoders, servo potentiometers, PSD camera and pressure transducers. See sense.h. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/sense.h"

void hs_sense_params_default(hs_sense_params *p) {
  memset(p, 0, sizeof *p);
  p->encoder_cpr[0] = p->encoder_cpr[1] = 0.0; /* ideal */
  p->angle_source = HS_ANGLE_ENCODER;
  p->camera_rate = 0.0;
  p->camera_latency = 0.0;
  p->camera_noise = 0.0;
  p->pressure_noise = 0.0;
  p->seed = 1;
}

int hs_sensors_init(hs_sensors *s, const hs_sense_params *p, double h, hs_error *err) {
  memset(s, 0, sizeof *s);
  static const char *const j[2] = {"1", "2"};
  for (int i = 0; i < 2; ++i) {
    if (!(isfinite(p->encoder_cpr[i]) && p->encoder_cpr[i] >= 0.0))
      return hs_error_set(err, HS_EINVAL, "sense.encoder%s.cpr = %g: must be >= 0 (0 = ideal)",
                          j[i], p->encoder_cpr[i]);
    if (!(isfinite(p->pot_noise[i]) && p->pot_noise[i] >= 0.0))
      return hs_error_set(err, HS_EINVAL, "sense.pot%s.noise_rad = %g: must be >= 0", j[i],
                          p->pot_noise[i]);
  }
  if (p->angle_source != HS_ANGLE_ENCODER && p->angle_source != HS_ANGLE_POTENTIOMETER)
    return hs_error_set(err, HS_EINVAL,
                        "sense.angle_source = %d: must be encoder (0) or potentiometer (1)",
                        (int)p->angle_source);
  if (!(isfinite(p->camera_rate) && p->camera_rate >= 0.0))
    return hs_error_set(err, HS_EINVAL, "sense.camera.rate_Hz = %g: must be >= 0 (0 = every "
                        "controller sample)", p->camera_rate);
  if (!(isfinite(p->camera_latency) && p->camera_latency >= 0.0 && p->camera_latency <= 10.0))
    return hs_error_set(err, HS_EINVAL, "sense.camera.latency_s = %g: must be in [0, 10]",
                        p->camera_latency);
  if (!(isfinite(p->camera_noise) && p->camera_noise >= 0.0))
    return hs_error_set(err, HS_EINVAL, "sense.camera.noise_m = %g: must be >= 0",
                        p->camera_noise);
  if (!(isfinite(p->pressure_noise) && p->pressure_noise >= 0.0))
    return hs_error_set(err, HS_EINVAL, "sense.pressure.noise_Pa = %g: must be >= 0",
                        p->pressure_noise);
  if (p->seed < 0)
    return hs_error_set(err, HS_EINVAL, "sense.seed = %d: must be >= 0", p->seed);
  if (!(isfinite(h) && h > 0.0))
    return hs_error_set(err, HS_EINVAL, "sensors: sample period %g s must be > 0", h);
  double cap = ceil(p->camera_latency / h) + 2.0;
  if (cap > 1e7)
    return hs_error_set(err, HS_EINVAL,
                        "sense.camera.latency_s = %g: %.3g controller samples of latency "
                        "is more than the buffer limit of 1e7", p->camera_latency, cap);
  s->p = *p;
  s->h = h;
  for (int i = 0; i < 2; ++i)
    s->enc_q[i] = p->encoder_cpr[i] > 0.0 ? 2.0 * HS_PI / p->encoder_cpr[i] : 0.0;
  s->camera_period = p->camera_rate > 0.0 ? 1.0 / p->camera_rate : 0.0;
  s->ideal = s->enc_q[0] == 0.0 && s->enc_q[1] == 0.0 && p->pot_noise[0] == 0.0 &&
             p->pot_noise[1] == 0.0 && p->pressure_noise == 0.0 && s->camera_period == 0.0 &&
             p->camera_latency == 0.0 && p->camera_noise == 0.0;
  s->capacity = (int)cap;
  s->ring = calloc((size_t)s->capacity * 3u, sizeof(double));
  if (!s->ring)
    return hs_error_set(err, HS_ENOMEM, "sensors: cannot allocate a %d-sample camera buffer",
                        s->capacity);
  hs_sensors_reset(s);
  return HS_OK;
}

void hs_sensors_free(hs_sensors *s) {
  if (!s) return;
  free(s->ring);
  s->ring = NULL;
  s->capacity = 0;
}

void hs_sensors_reset(hs_sensors *s) {
  /* one independent stream per instrument: adding noise to one never changes another */
  uint64_t seed = (uint64_t)s->p.seed;
  hs_rng_seed(&s->rng_pot, seed * 4u + 1u);
  hs_rng_seed(&s->rng_cam, seed * 4u + 2u);
  hs_rng_seed(&s->rng_pres, seed * 4u + 3u);
  s->head = 0;
  s->count = 0;
  s->next_frame = 0;
  s->cam_hold[0] = s->cam_hold[1] = 0.0;
  s->cam_valid = 0;
  s->pot_noise_held[0] = s->pot_noise_held[1] = 0.0;
  s->cam_noise_held[0] = s->cam_noise_held[1] = 0.0;
}

/* True EE position at time tq from the ring buffer, linear between samples. */
static void ring_lookup(const hs_sensors *s, double tq, double out[2]) {
  const int cap = s->capacity, n = s->count;
  /* oldest at (head - n), newest at (head - 1) */
  int newest = (s->head - 1 + cap) % cap, oldest = (s->head - n + cap) % cap;
  const double *r = s->ring;
  if (tq >= r[3 * newest]) {
    out[0] = r[3 * newest + 1];
    out[1] = r[3 * newest + 2];
    return;
  }
  if (tq <= r[3 * oldest]) {
    out[0] = r[3 * oldest + 1];
    out[1] = r[3 * oldest + 2];
    return;
  }
  /* walk back from the newest: latency is a few samples, the walk is short */
  int k = newest;
  for (int m = 1; m < n; ++m) {
    int prev = (k - 1 + cap) % cap;
    double t0 = r[3 * prev], t1 = r[3 * k];
    if (tq >= t0) {
      double w = t1 > t0 ? (tq - t0) / (t1 - t0) : 1.0;
      out[0] = r[3 * prev + 1] + w * (r[3 * k + 1] - r[3 * prev + 1]);
      out[1] = r[3 * prev + 2] + w * (r[3 * k + 2] - r[3 * prev + 2]);
      return;
    }
    k = prev;
  }
  out[0] = r[3 * oldest + 1];
  out[1] = r[3 * oldest + 2];
}

void hs_sensors_sample(hs_sensors *s, double t, const double theta[2], const double ee[2],
                       const double pa[2], const double pb[2], hs_sense_out *out) {
  const hs_sense_params *p = &s->p;
  if (s->ideal) {
    /* what the general path below computes for ideal instruments, without its tests;
     * the inputs read first (the arrays could overlap for the compiler, whose vector
     * loop then began with overlap checks longer than the copies) */
    const double th0 = theta[0], th1 = theta[1], pa0 = pa[0], pa1 = pa[1];
    const double pb0 = pb[0], pb1 = pb[1], e0 = ee[0], e1 = ee[1];
    out->theta_encoder[0] = out->theta_pot[0] = out->theta[0] = th0;
    out->theta_encoder[1] = out->theta_pot[1] = out->theta[1] = th1;
    s->pot_noise_held[0] = s->pot_noise_held[1] = 0.0;
    out->pa[0] = pa0;
    out->pa[1] = pa1;
    out->pb[0] = pb0;
    out->pb[1] = pb1;
    out->ee_camera[0] = s->cam_hold[0] = e0;
    out->ee_camera[1] = s->cam_hold[1] = e1;
    s->cam_valid = out->camera_valid = out->camera_new = 1;
    return;
  }
  for (int i = 0; i < 2; ++i) {
    double q = s->enc_q[i];
    out->theta_encoder[i] = q > 0.0 ? q * round(theta[i] / q) : theta[i];
    s->pot_noise_held[i] = p->pot_noise[i] > 0.0 ? p->pot_noise[i] * hs_rng_gauss(&s->rng_pot) : 0.0;
    out->theta_pot[i] = p->pot_noise[i] > 0.0 ? theta[i] + s->pot_noise_held[i] : theta[i];
    out->theta[i] =
        p->angle_source == HS_ANGLE_POTENTIOMETER ? out->theta_pot[i] : out->theta_encoder[i];
    double np = p->pressure_noise;
    out->pa[i] = np > 0.0 ? pa[i] + np * hs_rng_gauss(&s->rng_pres) : pa[i];
    out->pb[i] = np > 0.0 ? pb[i] + np * hs_rng_gauss(&s->rng_pres) : pb[i];
  }

  /* camera: record the truth (read back only to delay the frames: with a latency),
   * then deliver a frame if one is due */
  if (p->camera_latency > 0.0) {
    double *slot = s->ring + 3 * s->head;
    slot[0] = t;
    slot[1] = ee[0];
    slot[2] = ee[1];
    s->head = s->head + 1 == s->capacity ? 0 : s->head + 1;
    if (s->count < s->capacity) ++s->count;
  }
  out->camera_new = 0;
  int due = s->camera_period <= 0.0 ||
            t >= (double)s->next_frame * s->camera_period - 1e-9 * s->camera_period;
  if (due) {
    double pos[2];
    if (p->camera_latency > 0.0) ring_lookup(s, t - p->camera_latency, pos);
    else {
      pos[0] = ee[0];
      pos[1] = ee[1];
    }
    if (p->camera_noise > 0.0) {
      s->cam_noise_held[0] = p->camera_noise * hs_rng_gauss(&s->rng_cam);
      s->cam_noise_held[1] = p->camera_noise * hs_rng_gauss(&s->rng_cam);
      pos[0] += s->cam_noise_held[0];
      pos[1] += s->cam_noise_held[1];
    }
    s->cam_hold[0] = pos[0];
    s->cam_hold[1] = pos[1];
    s->cam_valid = 1;
    out->camera_new = 1;
    if (s->camera_period > 0.0) {
      /* next frame strictly after t (frames missed between samples are skipped) */
      long k = (long)floor(t / s->camera_period + 1e-9) + 1;
      s->next_frame = k > s->next_frame ? k : s->next_frame + 1;
    }
  }
  out->ee_camera[0] = s->cam_hold[0];
  out->ee_camera[1] = s->cam_hold[1];
  out->camera_valid = s->cam_valid;
}

void hs_sensors_read(const hs_sensors *s, const double theta[2], const double ee[2],
                     hs_sense_out *out) {
  const hs_sense_params *p = &s->p;
  for (int i = 0; i < 2; ++i) {
    double q = s->enc_q[i];
    out->theta_encoder[i] = q > 0.0 ? q * round(theta[i] / q) : theta[i];
    out->theta_pot[i] = theta[i] + s->pot_noise_held[i];
    out->theta[i] =
        p->angle_source == HS_ANGLE_POTENTIOMETER ? out->theta_pot[i] : out->theta_encoder[i];
  }
  out->camera_new = 0;
  if (s->camera_period <= 0.0 && p->camera_latency <= 0.0) {
    out->ee_camera[0] = ee[0] + s->cam_noise_held[0];
    out->ee_camera[1] = ee[1] + s->cam_noise_held[1];
    out->camera_valid = 1;
  } else {
    out->ee_camera[0] = s->cam_hold[0];
    out->ee_camera[1] = s->cam_hold[1];
    out->camera_valid = s->cam_valid;
  }
}

int hs_sensors_sampled(const hs_sensors *s) {
  const hs_sense_params *p = &s->p;
  return s->camera_period > 0.0 || p->camera_latency > 0.0 || p->camera_noise > 0.0 ||
         p->pot_noise[0] > 0.0 || p->pot_noise[1] > 0.0;
}

const char *hs_angle_source_name(hs_angle_source a) {
  switch (a) {
  case HS_ANGLE_ENCODER: return "encoder";
  case HS_ANGLE_POTENTIOMETER: return "potentiometer";
  default: return "?";
  }
}

int hs_angle_source_parse(const char *s, hs_angle_source *out) {
  if (!s) return HS_EINVAL;
  if (strcmp(s, "encoder") == 0) *out = HS_ANGLE_ENCODER;
  else if (strcmp(s, "potentiometer") == 0 || strcmp(s, "pot") == 0) *out = HS_ANGLE_POTENTIOMETER;
  else return HS_EINVAL;
  return HS_OK;
}
