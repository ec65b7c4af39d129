/* The FMU's variables (variables.h). */
#include "fmu/variables.h"
#include "hscara/experiment.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const hs_fmu_signal k_outputs[HS_FMU_NOUT] = {
    {"theta1", "rad", "joint 1 angle (link 1 relative to the column top)"},
    {"theta2", "rad", "joint 2 angle (link 2 relative to link 1)"},
    {"omega1", "rad/s", "joint 1 speed"},
    {"omega2", "rad/s", "joint 2 speed"},
    {"pa1", "Pa", "actuator 1 chamber A pressure, gauge"},
    {"pb1", "Pa", "actuator 1 chamber B pressure, gauge"},
    {"pa2", "Pa", "actuator 2 chamber A pressure, gauge"},
    {"pb2", "Pa", "actuator 2 chamber B pressure, gauge"},
    {"torque1", "N m", "actuator 1 hydraulic torque D_M (pa1 - pb1)"},
    {"torque2", "N m", "actuator 2 hydraulic torque D_M (pa2 - pb2)"},
    {"twist", "rad", "column top twist (0 on a rigid support)"},
    {"twist_rate", "rad/s", "column top twist rate"},
    {"x_ee", "m", "end effector x, fixed frame"},
    {"y_ee", "m", "end effector y, fixed frame"},
    {"spool1", "-", "valve 1 spool position, normalised to rated stroke"},
    {"spool2", "-", "valve 2 spool position, normalised to rated stroke"},
};

static const hs_fmu_signal k_refs[4] = {
    {"theta1_ref", "rad", "joint 1 reference, held over a step"},
    {"theta2_ref", "rad", "joint 2 reference, held over a step"},
    {"theta1_ref_rate", "rad/s", "joint 1 reference rate (velocity feedforward; 0 if unused)"},
    {"theta2_ref_rate", "rad/s", "joint 2 reference rate (velocity feedforward; 0 if unused)"},
};

const hs_fmu_signal *hs_fmu_outputs(void) { return k_outputs; }
const hs_fmu_signal *hs_fmu_references(void) { return k_refs; }

static const hs_fmu_signal k_forces[2] = {
    {"f_ext_x", "N", "force on the end effector from outside, x, fixed frame (added to the "
                     "scenario's process force), held over a step"},
    {"f_ext_y", "N", "force on the end effector from outside, y, fixed frame, held over a step"},
};

const hs_fmu_signal *hs_fmu_forces(void) { return k_forces; }

const char *hs_fmu_model_identifier(hs_loop_inputs variant) {
  switch (variant) {
  case HS_LOOP_REFERENCES: return "hscara_controlled";
  case HS_LOOP_SCENARIO: return "hscara_loop";
  default: return "hscara_plant";
  }
}

static int has_prefix(const char *key, const char *prefix) {
  return strncmp(key, prefix, strlen(prefix)) == 0;
}

/* The registry keys the variant's loop reads (the groups), before the type filter. */
static int in_variant(const char *key, hs_loop_inputs variant) {
  if (strcmp(key, "solver.dt_s") == 0 || has_prefix(key, "plant.")) return 1;
  if (variant == HS_LOOP_VALVES) return 0;
  /* the measured loads feed the scenario's plan (adapt.h): as built */
  if (has_prefix(key, "sense.force.") || has_prefix(key, "sense.load_cell.") ||
      has_prefix(key, "control.force."))
    return 0;
  if (has_prefix(key, "sense.")) return 1;
  if (has_prefix(key, "control.model.")) return 0; /* the controller's own model: fixed */
  /* learning over the scenario's own cycles (control.ilc.*, control.rls.*): as built */
  if (has_prefix(key, "control.ilc.") || has_prefix(key, "control.rls.")) return 0;
  if (has_prefix(key, "control.")) {
    /* the motion controller plans from the scenario's trajectory (loop.h): on
     * references from outside it cannot run, so its keys are no parameters there */
    static const char *const motion[] = {"control.ff.", "control.precomp.", "control.damping.",
                                         "control.estimator.", NULL};
    for (int k = 0; variant == HS_LOOP_REFERENCES && motion[k]; ++k)
      if (has_prefix(key, motion[k])) return 0;
    return 1;
  }
  return variant == HS_LOOP_SCENARIO && has_prefix(key, "traj.");
}

void hs_fmu_loop_params(const hs_experiment_params *p, hs_loop_inputs variant,
                        hs_experiment_params *q) {
  *q = *p;
  if (variant != HS_LOOP_VALVES) return;
  hs_experiment_params d;
  hs_experiment_params_default(&d);
  q->control = d.control;
  q->control.sample_period = p->control.sample_period;
}

int hs_fmu_same_states(const hs_model *a, const hs_model *b) {
  if (a->nx != b->nx) return 0;
  for (int i = 0; i < a->nx; ++i)
    if (strcmp(a->states[i].name, b->states[i].name) != 0 ||
        strcmp(a->states[i].unit ? a->states[i].unit : "", b->states[i].unit ? b->states[i].unit : "") != 0)
      return 0;
  return 1;
}

/* 1 if some other valid value of the integer or boolean plant key info changes the
 * plant's states: the neighbours of its value (a boolean: the other one). */
static int changes_states(const hs_experiment_params *p, const hs_param_info *info,
                          const hs_model *base) {
  char now[64];
  hs_param_format(p, info, now, sizeof now);
  const char *tries[2] = {NULL, NULL};
  char up[32], down[32];
  if (info->type == HS_PARAM_BOOL) {
    tries[0] = strcmp(now, "true") == 0 ? "false" : "true";
  } else {
    const long v = strtol(now, NULL, 10);
    snprintf(up, sizeof up, "%ld", v + 1);
    snprintf(down, sizeof down, "%ld", v - 1);
    tries[0] = up;
    tries[1] = down;
  }
  for (int k = 0; k < 2 && tries[k]; ++k) {
    hs_experiment_params q = *p;
    hs_error err = {0};
    if (hs_param_parse(&q, info, tries[k], NULL, &err)) continue; /* out of range */
    hs_model *m = NULL;
    if (hs_model_create(&q.plant, &m, &err)) continue;           /* not a valid plant */
    const int same = hs_fmu_same_states(m, base);
    hs_model_free(&m);
    if (!same) return 1;
  }
  return 0;
}

int hs_fmu_param_kinds(const hs_experiment_params *p, hs_loop_inputs variant, char *kinds) {
  hs_model *base = NULL;
  hs_error err = {0};
  const int have_base = hs_model_create(&p->plant, &base, &err) == HS_OK;
  for (int i = 0; i < hs_param_count(); ++i) {
    const hs_param_info *info = hs_param_at(i);
    char kind = 0;
    if (in_variant(info->key, variant) && !hs_param_is_belief(info)) {
      switch (info->type) {
      case HS_PARAM_DOUBLE: kind = 'R'; break;
      case HS_PARAM_INT: kind = 'I'; break;
      case HS_PARAM_BOOL: kind = 'B'; break;
      default: kind = 0;
      }
    }
    /* the keys that lay out the plant's states, whatever this scenario's values (the
     * segments of a modal column, say, count only in the segment model), and any other
     * integer or boolean plant key that changes this model's states: fixed at export */
    static const char *const layout[] = {"plant.column.segments", "plant.column.modes",
                                         "plant.power_unit.enabled", "plant.arm.joints", NULL};
    for (int k = 0; kind && layout[k]; ++k)
      if (strcmp(info->key, layout[k]) == 0) kind = 0;
    if (kind && kind != 'R' && has_prefix(info->key, "plant.") &&
        (!have_base || changes_states(p, info, base)))
      kind = 0;
    kinds[i] = kind;
  }
  hs_model_free(&base);
  return HS_OK;
}

int hs_fmu_has_variable(const hs_model *m, unsigned vr) {
  if (m->njoints >= 2) return 1;
  static const int joint2[] = {HS_FMU_PA2, HS_FMU_PB2, HS_FMU_TORQUE2, HS_FMU_SPOOL2};
  for (size_t k = 0; k < sizeof joint2 / sizeof joint2[0]; ++k)
    if (vr == HS_FMU_VR_OUT + (unsigned)joint2[k]) return 0;
  return vr != HS_FMU_VR_IN + 1;
}

void hs_fmu_compute_outputs(const hs_model *m, const double *x, double out[HS_FMU_NOUT]) {
  double q[3], qd[3], ee[2];
  hs_model_coords(m, x, q, qd);
  hs_arm_ee_fixed(&m->arm, q, qd, ee, NULL);
  for (int i = 0; i < 2; ++i) {
    out[HS_FMU_THETA1 + i] = q[1 + i];
    out[HS_FMU_OMEGA1 + i] = qd[1 + i];
    if (i >= m->njoints) { /* joint 2 held rigid (plant.arm.joints = 1): no chambers, no
                              valve; an output is a finite number, so 0 gauge, 0 N m, 0 */
      out[HS_FMU_PA1 + 2 * i] = out[HS_FMU_PB1 + 2 * i] = 0.0;
      out[HS_FMU_TORQUE1 + i] = out[HS_FMU_SPOOL1 + i] = 0.0;
      continue;
    }
    const double pa = x[m->off_pa[i]], pb = x[m->off_pb[i]];
    out[HS_FMU_PA1 + 2 * i] = pa - HS_P_ATM;
    out[HS_FMU_PB1 + 2 * i] = pb - HS_P_ATM;
    out[HS_FMU_TORQUE1 + i] = m->actuator[i].p.displacement * (pa - pb);
    out[HS_FMU_SPOOL1 + i] = x[m->off_valve[i] + m->valve[i].off_spool];
  }
  out[HS_FMU_TWIST] = q[0];
  out[HS_FMU_TWIST_RATE] = qd[0];
  out[HS_FMU_X_EE] = ee[0];
  out[HS_FMU_Y_EE] = ee[1];
}
