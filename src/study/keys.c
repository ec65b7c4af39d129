/* Study keys: how a varied key's value reaches hs_experiment_params. A key is a registry
 * key (a scalar, or one entry KEY[0] / KEY[1] of a pair), or a derived key that sets
 * several registry fields consistently (both actuators sized together, both valves). */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/io.h"
#include "hscara/study.h"
#include "internal.h"

#define VALVE_MASS 1.0 /* kg: G761-class servo valve on the actuator, not scaled with D_M */

void hs_study_scale_actuators(hs_experiment_params *p, const hs_experiment_params *ref,
                              double dm) {
  for (int i = 0; i < 2; ++i) {
    const double s = dm / ref->plant.actuator[i].displacement, s53 = pow(s, 5.0 / 3.0);
    const hs_arm_params *ra = &ref->plant.arm;
    hs_arm_params *a = &p->plant.arm;
    p->plant.actuator[i].displacement = dm;
    p->plant.actuator[i].dead_volume = ref->plant.actuator[i].dead_volume * s;
    double valve = fmin(VALVE_MASS, ra->stator_mass[i]);
    a->stator_mass[i] = valve + (ra->stator_mass[i] - valve) * s;
    a->rotor_mass[i] = ra->rotor_mass[i] * s;
    a->stator_inertia[i] = ra->stator_inertia[i] * s53;
    a->rotor_inertia[i] = ra->rotor_inertia[i] * s53;
  }
}

typedef struct derived_key {
  const char *name, *unit, *doc;
  double min, max;
  unsigned flags;
  void (*apply)(hs_experiment_params *p, double v);
} derived_key;

static void apply_actuators(hs_experiment_params *p, double dm) {
  const hs_experiment_params ref = *p;
  hs_study_scale_actuators(p, &ref, dm);
}

static void apply_valves(hs_experiment_params *p, double q) {
  p->plant.valve[0].rated_flow = q;
  p->plant.valve[1].rated_flow = q;
}

static const derived_key k_derived[] = {
    {"actuators.displacement_m3_rad", "m^3/rad",
     "both actuators' D_M, scaled geometrically (dead volume and masses ~ D_M, inertias ~ "
     "D_M^(5/3), valve mass fixed)",
     0.0, 0.01, HS_PARAM_MIN_OPEN, apply_actuators},
    {"valves.rated_flow_m3_s", "m^3/s", "both valves' rated flow", 0.0, 0.1,
     HS_PARAM_MIN_OPEN, apply_valves},
};
#define NDERIVED ((int)(sizeof k_derived / sizeof k_derived[0]))

static int in_range(const hs_study_target *t, double v) {
  if (t->flags & HS_PARAM_MIN_OPEN ? !(v > t->min) : !(v >= t->min)) return 0;
  if (t->flags & HS_PARAM_MAX_OPEN ? !(v < t->max) : !(v <= t->max)) return 0;
  return 1;
}

static void range_text(const hs_study_target *t, char *buf, size_t n) {
  snprintf(buf, n, "%c%.6g, %.6g%c", (t->flags & HS_PARAM_MIN_OPEN) ? '(' : '[', t->min, t->max,
           (t->flags & HS_PARAM_MAX_OPEN) ? ')' : ']');
}

int hs_study_target_find(const char *name, hs_study_target *t, hs_error *err) {
  memset(t, 0, sizeof *t);
  t->element = -1;
  t->derived = -1;
  for (int i = 0; i < NDERIVED; ++i)
    if (strcmp(name, k_derived[i].name) == 0) {
      t->derived = i;
      t->unit = k_derived[i].unit;
      t->doc = k_derived[i].doc;
      t->numeric = 1;
      t->min = k_derived[i].min;
      t->max = k_derived[i].max;
      t->flags = k_derived[i].flags;
      return HS_OK;
    }
  char key[128];
  snprintf(key, sizeof key, "%s", name);
  char *br = strchr(key, '[');
  if (br) {
    if ((strcmp(br, "[0]") != 0 && strcmp(br, "[1]") != 0))
      return hs_error_set(err, HS_EINVAL, "'%s': an entry of a pair is KEY[0] or KEY[1]", name);
    t->element = br[1] - '0';
    *br = '\0';
  }
  const hs_param_info *info = hs_param_find(key);
  if (!info) {
    const char *near = hs_param_nearest(key);
    for (int i = 0; i < NDERIVED && !near; ++i) near = k_derived[i].name;
    return hs_error_set(err, HS_EINVAL, "unknown key '%s'%s%s%s", name,
                        near ? " (did you mean '" : "", near ? near : "", near ? "'?)" : "");
  }
  if (info->type == HS_PARAM_POINTS)
    return hs_error_set(err, HS_EINVAL, "'%s' is a list of points: a study cannot vary it", name);
  if (info->type == HS_PARAM_VEC2 && t->element < 0)
    return hs_error_set(err, HS_EINVAL, "'%s' is a pair: vary %s[0] or %s[1]", name, key, key);
  if (info->type != HS_PARAM_VEC2 && t->element >= 0)
    return hs_error_set(err, HS_EINVAL, "'%s' is not a pair: no [%d]", key, t->element);
  t->info = info;
  t->unit = info->unit;
  t->doc = info->doc;
  t->numeric = info->type == HS_PARAM_DOUBLE || info->type == HS_PARAM_INT ||
               info->type == HS_PARAM_VEC2;
  t->min = info->min;
  t->max = info->max;
  t->flags = info->flags;
  return HS_OK;
}

/* Shortest "%.Ng" that reads back to exactly v. */
static void exact_text(double v, char *buf, size_t n) {
  for (int prec = 6; prec <= 17; ++prec) {
    snprintf(buf, n, "%.*g", prec, v);
    if (strtod(buf, NULL) == v) return;
  }
}

int hs_study_target_apply(const hs_study_target *t, const char *name, hs_experiment_params *p,
                          double v, const char *text, const char *where, hs_error *err) {
  char num[40];
  if (t->numeric && !text) {
    exact_text(v, num, sizeof num);
    text = num;
  }
  if (t->derived >= 0) {
    if (!isfinite(v) || !in_range(t, v)) {
      char range[96];
      range_text(t, range, sizeof range);
      return hs_error_set(err, HS_EINVAL, "%s%s%s = '%s': out of range; expected %s %s",
                          where ? where : "", where ? ": " : "", name, text, range, t->unit);
    }
    k_derived[t->derived].apply(p, v);
    return HS_OK;
  }
  if (t->element < 0) return hs_param_parse(p, t->info, text, where, err);
  /* one entry of a pair: the pair with that entry replaced, parsed as a whole so that the
   * registry's range check and message apply */
  double pair[2];
  memcpy(pair, (const char *)p + t->info->offset, sizeof pair);
  char a[40], b[40], full[100];
  if (t->element == 0) {
    snprintf(a, sizeof a, "%s", text);
    exact_text(pair[1], b, sizeof b);
  } else {
    exact_text(pair[0], a, sizeof a);
    snprintf(b, sizeof b, "%s", text);
  }
  snprintf(full, sizeof full, "[%s, %s]", a, b);
  return hs_param_parse(p, t->info, full, where, err);
}

int hs_derived_key_set(hs_experiment_params *p, const char *name, const char *text,
                       const char *where, hs_error *err) {
  int d = -1;
  for (int i = 0; i < NDERIVED && d < 0; ++i)
    if (strcmp(name, k_derived[i].name) == 0) d = i;
  if (d < 0) return 1;
  hs_study_target t;
  if (hs_study_target_find(name, &t, err)) return HS_EINVAL;
  while (*text == ' ' || *text == '\t') ++text;
  char *end;
  errno = 0;
  double v = strtod(text, &end);
  while (end && (*end == ' ' || *end == '\t')) ++end;
  if (end == text || *end || errno == ERANGE || !isfinite(v))
    return hs_error_set(err, HS_EINVAL, "%s%s%s = '%s': not a number (%s)", where ? where : "",
                        where ? ": " : "", name, text, k_derived[d].unit);
  return hs_study_target_apply(&t, name, p, v, NULL, where, err);
}
