/* A plant parameter set laid over another, field by field: the controller's own model
 * (control.model.plant.*) over the plant's. The numeric fields are those of the plant's
 * keys (plant_keys.h), so that a key added there is overlaid without a second list. */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "hscara/plant.h"
#include "plant_keys.h"

typedef struct wrap {
  hs_plant_params x;
} wrap;

#define DBL(key, member, unit, lo, hi, fl, doc) offsetof(wrap, member),
#define NUM(e) e
#define SKIP(e)
static const size_t numeric[] = {PLANT_KEYS("", x, NUM, SKIP)};
#undef DBL
#undef NUM
#undef SKIP

void hs_plant_params_unset(hs_plant_params *p) {
  for (size_t i = 0; i < sizeof numeric / sizeof numeric[0]; ++i) {
    const double nan = NAN;
    memcpy((char *)p + numeric[i], &nan, sizeof nan);
  }
}

int hs_plant_params_overlay(const hs_plant_params *base, const hs_plant_params *over,
                            hs_plant_params *out) {
  if (out != base) *out = *base;
  int given = 0;
  for (size_t i = 0; i < sizeof numeric / sizeof numeric[0]; ++i) {
    double v;
    memcpy(&v, (const char *)over + numeric[i], sizeof v);
    if (isnan(v)) continue;
    memcpy((char *)out + numeric[i], &v, sizeof v);
    ++given;
  }
  return given;
}
