/* The optional twist sensor at the column top (sense.h): sampled, delayed, noisy; the same
 * scalar instrument serves the knife force sensor (force.c). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/sense.h"

int hs_scalar_sensor_init(hs_twist_sensor *s, const hs_scalar_sensor_spec *sp, double h,
                          hs_error *err) {
  memset(s, 0, sizeof *s);
  if (!(isfinite(sp->rate) && sp->rate >= 0.0))
    return hs_error_set(err, HS_EINVAL, "%s.rate_Hz = %g: must be >= 0 (0 = no %s)", sp->key,
                        sp->rate, sp->what);
  if (!(isfinite(sp->latency) && sp->latency >= 0.0 && sp->latency <= 10.0))
    return hs_error_set(err, HS_EINVAL, "%s.latency_s = %g: must be in [0, 10]", sp->key,
                        sp->latency);
  if (!(isfinite(sp->noise) && sp->noise >= 0.0))
    return hs_error_set(err, HS_EINVAL, "%s.noise_%s = %g: must be >= 0", sp->key,
                        sp->noise_unit, sp->noise);
  if (sp->rate == 0.0) return HS_OK;
  if (!(isfinite(h) && h > 0.0))
    return hs_error_set(err, HS_EINVAL, "%s: call period %g s must be > 0", sp->what, h);
  double cap = ceil(sp->latency / h) + 2.0;
  if (cap > 1e7)
    return hs_error_set(err, HS_EINVAL, "%s.latency_s = %g: %.3g controller samples "
                        "of latency is more than the buffer limit of 1e7", sp->key, sp->latency,
                        cap);
  s->period = 1.0 / sp->rate;
  s->latency = sp->latency;
  s->noise = sp->noise;
  s->h = h;
  s->seed = sp->seed;
  s->capacity = (int)cap;
  s->ring = calloc((size_t)s->capacity * 2u, sizeof(double));
  if (!s->ring)
    return hs_error_set(err, HS_ENOMEM, "sensors: cannot allocate a %d-sample buffer for the "
                        "%s", s->capacity, sp->what);
  hs_twist_sensor_reset(s);
  return HS_OK;
}

int hs_twist_sensor_init(hs_twist_sensor *s, const hs_sense_params *p, double h, hs_error *err) {
  const hs_scalar_sensor_spec sp = {"sense.twist", "twist sensor", "rad", p->twist_rate,
                                    p->twist_latency, p->twist_noise,
                                    (uint64_t)p->seed * 4u + 4u};
  return hs_scalar_sensor_init(s, &sp, h, err);
}

size_t hs_twist_sensor_mem_size(const hs_twist_sensor *s) {
  return sizeof *s + (s->ring ? sizeof(double) * 2u * (size_t)s->capacity : 0);
}

void hs_twist_sensor_mem_save(const hs_twist_sensor *s, void *buf) {
  char *b = buf;
  memcpy(b, s, sizeof *s);
  if (s->ring) memcpy(b + sizeof *s, s->ring, sizeof(double) * 2u * (size_t)s->capacity);
}

void hs_twist_sensor_mem_restore(hs_twist_sensor *s, const void *buf) {
  const char *b = buf;
  double *ring = s->ring;
  memcpy(s, b, sizeof *s);
  s->ring = ring;
  if (s->ring) memcpy(s->ring, b + sizeof *s, sizeof(double) * 2u * (size_t)s->capacity);
}

void hs_twist_sensor_free(hs_twist_sensor *s) {
  if (!s) return;
  free(s->ring);
  s->ring = NULL;
  s->capacity = 0;
}

void hs_twist_sensor_reset(hs_twist_sensor *s) {
  hs_rng_seed(&s->rng, s->seed);
  s->next = 0;
  s->head = s->count = 0;
  s->hold = 0.0;
  s->valid = 0;
}

/* true twist at tq from the ring (linear between entries, clamped at both ends) */
static double lookup(const hs_twist_sensor *s, double tq) {
  const int cap = s->capacity, n = s->count;
  int k = (s->head - 1 + cap) % cap;
  const double *r = s->ring;
  if (tq >= r[2 * k]) return r[2 * k + 1];
  for (int m = 1; m < n; ++m) {
    int prev = (k - 1 + cap) % cap;
    double t0 = r[2 * prev], t1 = r[2 * k];
    if (tq >= t0) {
      double w = t1 > t0 ? (tq - t0) / (t1 - t0) : 1.0;
      return r[2 * prev + 1] + w * (r[2 * k + 1] - r[2 * prev + 1]);
    }
    k = prev;
  }
  return r[2 * k + 1];
}

int hs_twist_sensor_sample(hs_twist_sensor *s, double t, double phi, double *out, int *valid) {
  *out = s->hold;
  *valid = s->valid;
  if (s->period <= 0.0) return 0;
  double *slot = s->ring + 2 * s->head;
  slot[0] = t;
  slot[1] = phi;
  s->head = (s->head + 1) % s->capacity;
  if (s->count < s->capacity) ++s->count;
  if (t < (double)s->next * s->period - 1e-9 * s->period) return 0;
  double v = s->latency > 0.0 ? lookup(s, t - s->latency) : phi;
  if (s->noise > 0.0) v += s->noise * hs_rng_gauss(&s->rng);
  s->hold = v;
  s->valid = 1;
  long k = (long)floor(t / s->period + 1e-9) + 1;
  s->next = k > s->next ? k : s->next + 1;
  *out = v;
  *valid = 1;
  return 1;
}
