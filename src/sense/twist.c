/* The optional twist sensor at the column top (sense.h): sampled, delayed, noisy. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/sense.h"

int hs_twist_sensor_init(hs_twist_sensor *s, const hs_sense_params *p, double h, hs_error *err) {
  memset(s, 0, sizeof *s);
  if (!(isfinite(p->twist_rate) && p->twist_rate >= 0.0))
    return hs_error_set(err, HS_EINVAL, "sense.twist.rate_Hz = %g: must be >= 0 (0 = no twist "
                        "sensor)", p->twist_rate);
  if (!(isfinite(p->twist_latency) && p->twist_latency >= 0.0 && p->twist_latency <= 10.0))
    return hs_error_set(err, HS_EINVAL, "sense.twist.latency_s = %g: must be in [0, 10]",
                        p->twist_latency);
  if (!(isfinite(p->twist_noise) && p->twist_noise >= 0.0))
    return hs_error_set(err, HS_EINVAL, "sense.twist.noise_rad = %g: must be >= 0",
                        p->twist_noise);
  if (p->twist_rate == 0.0) return HS_OK;
  if (!(isfinite(h) && h > 0.0))
    return hs_error_set(err, HS_EINVAL, "twist sensor: call period %g s must be > 0", h);
  double cap = ceil(p->twist_latency / h) + 2.0;
  if (cap > 1e7)
    return hs_error_set(err, HS_EINVAL, "sense.twist.latency_s = %g: %.3g controller samples "
                        "of latency is more than the buffer limit of 1e7", p->twist_latency, cap);
  s->period = 1.0 / p->twist_rate;
  s->latency = p->twist_latency;
  s->noise = p->twist_noise;
  s->h = h;
  s->seed = (uint64_t)p->seed * 4u + 4u;
  s->capacity = (int)cap;
  s->ring = calloc((size_t)s->capacity * 2u, sizeof(double));
  if (!s->ring)
    return hs_error_set(err, HS_ENOMEM, "sensors: cannot allocate a %d-sample twist buffer",
                        s->capacity);
  hs_twist_sensor_reset(s);
  return HS_OK;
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
