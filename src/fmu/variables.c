/* The FMU's variables (variables.h). */
#include "fmu/variables.h"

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

int hs_fmu_param_kind(const hs_param_info *info, int controlled) {
  if (strcmp(info->key, "solver.dt_s") == 0) return 'R';
  const int group = strncmp(info->key, "plant.", 6) == 0 ||
                    (controlled && (strncmp(info->key, "control.", 8) == 0 ||
                                    strncmp(info->key, "sense.", 6) == 0));
  if (!group || hs_param_is_belief(info)) return 0; /* the controller's model: fixed */
  if (strcmp(info->key, "plant.column.segments") == 0) return 0; /* the state count */
  switch (info->type) {
  case HS_PARAM_DOUBLE: return 'R';
  case HS_PARAM_INT: return 'I';
  case HS_PARAM_BOOL: return 'B';
  default: return 0;
  }
}

void hs_fmu_compute_outputs(const hs_model *m, const double *x, double out[HS_FMU_NOUT]) {
  double q[3], qd[3], ee[2];
  hs_model_coords(m, x, q, qd);
  hs_arm_ee_fixed(&m->arm, q, qd, ee, NULL);
  for (int i = 0; i < 2; ++i) {
    const double pa = x[m->off_pa[i]], pb = x[m->off_pb[i]];
    out[HS_FMU_THETA1 + i] = q[1 + i];
    out[HS_FMU_OMEGA1 + i] = qd[1 + i];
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
