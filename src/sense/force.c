/* The knife force sensor (sense.h): the twist sensor's sampled, delayed, noisy instrument
 * on the cut's force. */
#include "hscara/sense.h"

int hs_force_sensor_init(hs_twist_sensor *s, const hs_sense_params *p, double h, hs_error *err) {
  const hs_scalar_sensor_spec sp = {"sense.force", "knife force sensor", "N", p->force_rate,
                                    p->force_latency, p->force_noise,
                                    (uint64_t)p->seed * 4u + 4u + (1ull << 40)};
  return hs_scalar_sensor_init(s, &sp, h, err);
}
