/* hscara's plant as an FMI 2.0 co-simulation slave (binaries/linux64/hscara_plant.so).
 *
 * One instance owns its parameters, model, integrator and state: nothing is global, so
 * any number of instances live side by side in one process. The scenario fixed at
 * export is read from resources/scenario.txt (one `key=value` line per registry key, as
 * `--set` takes them; the first line "# guid {...}" must match fmi2Instantiate's GUID).
 *
 * Life cycle (standard section 4.2.4): instantiated -> (set parameters) -> initialization
 * mode -> fmi2ExitInitializationMode builds the model from the parameters, refuses a
 * change of the state count made at export, and puts the plant at rest at
 * initial.theta_rad -> step mode: fmi2DoStep(t, H) integrates H / solver.dt_s classical
 * RK4 steps (hscara's own run loop, hs_sim_run) with the valve commands held, the
 * zero-order hold of a sampled-data controller. A diverging state stops with fmi2Error
 * and the run loop's message (time, state, last good value).
 *
 * Second variant ("# inputs references" in resources/scenario.txt): the inputs are the
 * joint references, and hscara's own sensors and controller (control.*, sense.*) run
 * inside at control.sample_period_s, exactly as in hs_experiment_run, the desired point
 * being the forward kinematics of the references at zero twist (traj.h's rule for joint
 * trajectories). The valve commands are then outputs. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu/fmi2.h"
#include "fmu/variables.h"
#include "hscara/sim.h"

enum mode { M_INSTANTIATED, M_INIT, M_STEP, M_TERMINATED, M_ERROR };

typedef struct instance {
  fmi2CallbackLogger logger;
  fmi2ComponentEnvironment env;
  char name[128];
  int logging;
  hs_experiment_params p, p_export;
  hs_model *m;               /* built from p at exit of initialization */
  hs_model *m_export;        /* the export-time model: the state layout that is fixed */
  hs_sim sim;
  int have_sim;
  double *x;                 /* nx of the export model */
  double t0, t;              /* s */
  long steps;                /* RK4 steps since t0: t = t0 + steps dt */
  double u[2];               /* V or A */
  int mode;
  /* the variant with the controllers inside */
  int controlled;
  double ref[4];             /* rad, rad/s: theta1_ref, theta2_ref and their rates */
  long ctl_every;            /* RK4 steps per controller sample */
  hs_controller ctl;
  hs_sensors sens;
  int have_sens;
  hs_sense_out sense;
} instance;

typedef struct snapshot {
  unsigned magic, nx;
  double t0, t, u[2];
  long steps;
  int mode;
  double ref[4];
  hs_controller ctl;         /* plain data (its arm pointer is the instance's own) */
  hs_sensors sens;           /* plain data but the ring, which follows x */
  hs_sense_out sense;
  int ring;                  /* doubles of the sensors' ring after x */
  double x[];                /* nx, then ring */
} snapshot;
#define SNAP_MAGIC 0x48534631u /* "HSF1" */

static void logmsg(instance *c, fmi2Status st, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
static void logmsg(instance *c, fmi2Status st, const char *fmt, ...) {
  if (!c->logger || (st == fmi2OK && !c->logging)) return;
  char msg[1024];
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(msg, sizeof msg, fmt, ap);
  va_end(ap);
  c->logger(c->env, c->name, st, st >= fmi2Error ? "logError" : "logAll", "%s", msg);
}

static fmi2Status fail(instance *c, const char *fmt, const char *detail) {
  logmsg(c, fmi2Error, fmt, detail);
  return fmi2Error;
}

/* file:///a/b%20c -> /a/b c */
static int uri_to_path(const char *uri, char *out, size_t n) {
  const char *s = uri;
  if (strncmp(s, "file://", 7) == 0) {
    s += 7;
    if (strncmp(s, "localhost/", 10) == 0) s += 9;
  } else if (strncmp(s, "file:", 5) == 0) {
    s += 5;
  }
  size_t j = 0;
  for (; *s && j + 1 < n; ++s) {
    if (*s == '%' && s[1] && s[2]) {
      char hex[3] = {s[1], s[2], 0};
      out[j++] = (char)strtol(hex, NULL, 16);
      s += 2;
    } else {
      out[j++] = *s;
    }
  }
  out[j] = '\0';
  while (j > 1 && out[j - 1] == '/') out[--j] = '\0';
  return *s ? -1 : 0;
}

/* resources/scenario.txt into p; checks the GUID. */
static int load_scenario(instance *c, const char *dir, const char *guid) {
  char path[4200], line[4096];
  snprintf(path, sizeof path, "%s/scenario.txt", dir);
  FILE *f = fopen(path, "r");
  if (!f) {
    logmsg(c, fmi2Error, "cannot open %s (fmuResourceLocation must be the FMU's resources "
                         "folder)", path);
    return -1;
  }
  hs_experiment_params_default(&c->p);
  int lineno = 0, rc = 0;
  while (!rc && fgets(line, sizeof line, f)) {
    ++lineno;
    line[strcspn(line, "\r\n")] = '\0';
    if (strcmp(line, "# inputs references") == 0) {
      c->controlled = 1;
      continue;
    }
    if (strncmp(line, "# guid ", 7) == 0) {
      if (!guid || strcmp(line + 7, guid) != 0) {
        logmsg(c, fmi2Error, "GUID %s does not match this FMU's %s", guid ? guid : "(none)",
               line + 7);
        rc = -1;
      }
      continue;
    }
    if (!line[0] || line[0] == '#') continue;
    hs_error err = {0};
    if (hs_param_set(&c->p, line, &err)) {
      logmsg(c, fmi2Error, "%s:%d: %s", path, lineno, err.msg);
      rc = -1;
    }
  }
  fclose(f);
  return rc;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
  (void)visible;
  instance *c = calloc(1, sizeof *c);
  if (!c) return NULL;
  if (functions) {
    c->logger = functions->logger;
    c->env = functions->componentEnvironment;
  }
  snprintf(c->name, sizeof c->name, "%s", instanceName ? instanceName : "hscara_plant");
  c->logging = loggingOn;
  char dir[4096];
  hs_error err = {0};
  if (fmuType != fmi2CoSimulation) {
    logmsg(c, fmi2Error, "this FMU implements co-simulation only");
  } else if (!fmuResourceLocation || uri_to_path(fmuResourceLocation, dir, sizeof dir)) {
    logmsg(c, fmi2Error, "no usable fmuResourceLocation");
  } else if (!load_scenario(c, dir, fmuGUID)) {
    if (hs_model_create(&c->p.plant, &c->m_export, &err))
      logmsg(c, fmi2Error, "the exported scenario does not build: %s", err.msg);
    else if (!(c->x = calloc((size_t)c->m_export->nx, sizeof(double))))
      logmsg(c, fmi2Error, "out of memory");
    else {
      c->p_export = c->p;
      c->mode = M_INSTANTIATED;
      logmsg(c, fmi2OK, "instantiated: %d states", c->m_export->nx);
      return c;
    }
  }
  hs_model_free(&c->m_export);
  free(c);
  return NULL;
}

static void release_model(instance *c) {
  if (c->have_sim) hs_sim_free(&c->sim);
  c->have_sim = 0;
  if (c->have_sens) hs_sensors_free(&c->sens);
  c->have_sens = 0;
  hs_model_free(&c->m);
}

void fmi2FreeInstance(fmi2Component comp) {
  instance *c = comp;
  if (!c) return;
  release_model(c);
  hs_model_free(&c->m_export);
  free(c->x);
  free(c);
}

const char *fmi2GetTypesPlatform(void) { return HS_FMI2_TYPES_PLATFORM; }
const char *fmi2GetVersion(void) { return HS_FMI2_VERSION; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean on, size_t n,
                               const fmi2String cats[]) {
  (void)n;
  (void)cats;
  ((instance *)comp)->logging = on;
  return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean tolDefined, fmi2Real tol,
                               fmi2Real start, fmi2Boolean stopDefined, fmi2Real stop) {
  instance *c = comp;
  (void)tolDefined;
  (void)tol;
  (void)stopDefined;
  (void)stop;
  if (c->mode != M_INSTANTIATED) return fail(c, "fmi2SetupExperiment: %s", "only after fmi2Instantiate or fmi2Reset");
  if (!isfinite(start)) return fail(c, "fmi2SetupExperiment: %s", "startTime is not finite");
  c->t0 = c->t = start;
  return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
  instance *c = comp;
  if (c->mode != M_INSTANTIATED) return fail(c, "fmi2EnterInitializationMode: %s", "not after fmi2Instantiate");
  c->mode = M_INIT;
  return fmi2OK;
}

/* The state layout of m equals the export model's (same states at the same offsets). */
static int same_layout(const hs_model *a, const hs_model *b) {
  if (a->nx != b->nx || a->off_q != b->off_q || a->off_col_phi != b->off_col_phi) return 0;
  for (int i = 0; i < 2; ++i)
    if (a->off_pa[i] != b->off_pa[i] || a->off_valve[i] != b->off_valve[i]) return 0;
  for (int i = 0; i < a->nx; ++i)
    if (strcmp(a->states[i].name, b->states[i].name) != 0) return 0;
  return 1;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
  instance *c = comp;
  if (c->mode != M_INIT) return fail(c, "fmi2ExitInitializationMode: %s", "not in initialization mode");
  release_model(c);
  hs_error err = {0};
  if (hs_model_create(&c->p.plant, &c->m, &err)) {
    hs_param_qualify_message(err.msg, sizeof err.msg);
    c->mode = M_ERROR;
    return fail(c, "parameters: %s", err.msg);
  }
  if (!same_layout(c->m, c->m_export)) {
    c->mode = M_ERROR;
    return fail(c, "parameters: %s", "the values set change the plant's states (a coil or "
                                     "amplifier state appears or goes): fixed at export");
  }
  const hs_model *m = c->m;
  const double dt = c->p.solver.dt;
  const double rate = hs_column_fastest_rate(&m->column);
  if (rate * dt > 2.5) { /* RK4's stability bound, as hs_experiment_create checks it */
    logmsg(c, fmi2Error, "solver.dt_s = %g s is too long for RK4 with this column (fastest "
                         "eigenvalue %.3g 1/s needs dt <= %.3g s)", dt, rate, 2.5 / rate);
    c->mode = M_ERROR;
    return fmi2Error;
  }
  for (int i = 0; i < m->njoints; ++i) {
    const double th = c->p.initial_theta[i];
    const hs_actuator_params *ap = &m->actuator[i].p;
    if (!(th >= ap->angle_min && th <= ap->angle_max)) {
      logmsg(c, fmi2Error, "initial.theta_rad[%d] = %g rad: outside actuator%d's stops "
                           "[%g, %g] rad", i + 1, th, i + 1, ap->angle_min, ap->angle_max);
      c->mode = M_ERROR;
      return fmi2Error;
    }
  }
  if (hs_sim_create(&c->sim, m, &err)) {
    c->mode = M_ERROR;
    return fail(c, "%s", err.msg);
  }
  c->have_sim = 1;
  if (c->controlled) {
    const double sp = c->p.control.sample_period, r = sp / dt, n = floor(r + 0.5);
    if (sp > 0.0 && (!(n >= 1.0) || fabs(r - n) > 1e-6 * n)) {
      logmsg(c, fmi2Error, "control.sample_period_s = %g s: must be a whole multiple of "
                           "solver.dt_s = %g s", sp, dt);
      c->mode = M_ERROR;
      return fmi2Error;
    }
    c->ctl_every = sp > 0.0 ? (long)n : 1;
    const double h = (double)c->ctl_every * dt;
    const double umax[2] = {m->valve[0].command_max, m->valve[1].command_max};
    if (hs_controller_init(&c->ctl, &c->p.control, &m->arm, h, umax, &err) ||
        hs_sensors_init(&c->sens, &c->p.sense, h, &err)) {
      hs_param_qualify_message(err.msg, sizeof err.msg);
      c->mode = M_ERROR;
      return fail(c, "parameters: %s", err.msg);
    }
    c->have_sens = 1;
    memset(&c->sense, 0, sizeof c->sense);
    c->u[0] = c->u[1] = 0.0;
  }
  hs_model_rest_state(m, c->p.initial_theta, c->x);
  c->steps = 0;
  c->t = c->t0;
  c->mode = M_STEP;
  return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp) {
  ((instance *)comp)->mode = M_TERMINATED;
  return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
  instance *c = comp;
  release_model(c);
  c->p = c->p_export;
  c->u[0] = c->u[1] = 0.0;
  memset(c->ref, 0, sizeof c->ref);
  c->t0 = c->t = 0.0;
  c->steps = 0;
  c->mode = M_INSTANTIATED;
  return fmi2OK;
}

/* ------------------------------------------------------------------ variables */

static const hs_param_info *param_of(const instance *c, fmi2ValueReference vr, int kind) {
  if (vr < HS_FMU_VR_PARAM) return NULL;
  const int i = (int)(vr - HS_FMU_VR_PARAM);
  if (i >= hs_param_count()) return NULL;
  const hs_param_info *info = hs_param_at(i);
  return hs_fmu_param_kind(info, c->controlled) == kind ? info : NULL;
}

/* A parameter's value through the registry's own parser: the range check and its
 * message (key, value, unit, range) are the scenario file's. */
static fmi2Status set_param(instance *c, const hs_param_info *info, const char *text) {
  if (c->mode != M_INSTANTIATED && c->mode != M_INIT)
    return fail(c, "%s: a fixed parameter is set before fmi2ExitInitializationMode", info->key);
  hs_error err = {0};
  if (hs_param_parse(&c->p, info, text, "fmi2Set", &err)) return fail(c, "%s", err.msg);
  return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
  instance *c = comp;
  double out[HS_FMU_NOUT];
  const hs_model *m = c->m && (c->mode == M_STEP || c->mode == M_TERMINATED) ? c->m : c->m_export;
  if (c->mode == M_INSTANTIATED || c->mode == M_INIT) {
    hs_model_rest_state(m, c->p.initial_theta, c->x);
  }
  hs_fmu_compute_outputs(m, c->x, out);
  for (size_t k = 0; k < nvr; ++k) {
    const fmi2ValueReference r = vr[k];
    const hs_param_info *info;
    if (r >= HS_FMU_VR_OUT && r < HS_FMU_VR_OUT + HS_FMU_NOUT) value[k] = out[r - HS_FMU_VR_OUT];
    else if (r == HS_FMU_VR_IN || r == HS_FMU_VR_IN + 1) value[k] = c->u[r - HS_FMU_VR_IN];
    else if (c->controlled && r >= HS_FMU_VR_REF && r < HS_FMU_VR_REF + 4) value[k] = c->ref[r - HS_FMU_VR_REF];
    else if (r == HS_FMU_VR_INIT || r == HS_FMU_VR_INIT + 1) value[k] = c->p.initial_theta[r - HS_FMU_VR_INIT];
    else if ((info = param_of(c, r, 'R')) != NULL) memcpy(&value[k], (const char *)&c->p + info->offset, sizeof(double));
    else {
      logmsg(c, fmi2Error, "fmi2GetReal: no Real variable has value reference %u", r);
      return fmi2Error;
    }
  }
  return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
  instance *c = comp;
  for (size_t k = 0; k < nvr; ++k) {
    const fmi2ValueReference r = vr[k];
    const hs_param_info *info;
    if (c->controlled && r >= HS_FMU_VR_REF && r < HS_FMU_VR_REF + 4) {
      if (!isfinite(value[k])) {
        logmsg(c, fmi2Error, "%s = %g: a reference must be finite",
               hs_fmu_references()[r - HS_FMU_VR_REF].name, value[k]);
        return fmi2Error;
      }
      c->ref[r - HS_FMU_VR_REF] = value[k];
    } else if (c->controlled && (r == HS_FMU_VR_IN || r == HS_FMU_VR_IN + 1)) {
      logmsg(c, fmi2Error, "u%u is an output of this FMU (its controller computes it)",
             r - HS_FMU_VR_IN + 1);
      return fmi2Error;
    } else if (r == HS_FMU_VR_IN || r == HS_FMU_VR_IN + 1) {
      if (!isfinite(value[k])) {
        logmsg(c, fmi2Error, "u%u = %g: a valve command must be finite", r - HS_FMU_VR_IN + 1, value[k]);
        return fmi2Error;
      }
      c->u[r - HS_FMU_VR_IN] = value[k];
    } else if (r == HS_FMU_VR_INIT || r == HS_FMU_VR_INIT + 1) {
      if (c->mode != M_INSTANTIATED && c->mode != M_INIT)
        return fail(c, "%s: a fixed parameter is set before fmi2ExitInitializationMode", "initial.theta_rad");
      if (!isfinite(value[k])) return fail(c, "initial.theta_rad: %s", "not finite");
      c->p.initial_theta[r - HS_FMU_VR_INIT] = value[k];
    } else if ((info = param_of(c, r, 'R')) != NULL) {
      char text[40];
      snprintf(text, sizeof text, "%.17g", value[k]);
      fmi2Status st = set_param(c, info, text);
      if (st != fmi2OK) return st;
    } else {
      logmsg(c, fmi2Error, "fmi2SetReal: value reference %u is not a Real input or parameter", r);
      return fmi2Error;
    }
  }
  return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
  instance *c = comp;
  for (size_t k = 0; k < nvr; ++k) {
    const hs_param_info *info = param_of(c, vr[k], 'I');
    if (!info) {
      logmsg(c, fmi2Error, "fmi2GetInteger: no Integer variable has value reference %u", vr[k]);
      return fmi2Error;
    }
    int v;
    memcpy(&v, (const char *)&c->p + info->offset, sizeof v);
    value[k] = v;
  }
  return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
  instance *c = comp;
  for (size_t k = 0; k < nvr; ++k) {
    const hs_param_info *info = param_of(c, vr[k], 'I');
    if (!info) {
      logmsg(c, fmi2Error, "fmi2SetInteger: value reference %u is not an Integer parameter", vr[k]);
      return fmi2Error;
    }
    char text[24];
    snprintf(text, sizeof text, "%d", value[k]);
    fmi2Status st = set_param(c, info, text);
    if (st != fmi2OK) return st;
  }
  return fmi2OK;
}

static int get_bool(const instance *c, const hs_param_info *info) {
  if (info->size == sizeof(int)) {
    int v;
    memcpy(&v, (const char *)&c->p + info->offset, sizeof v);
    return v != 0;
  }
  return *((const unsigned char *)&c->p + info->offset) != 0;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
  instance *c = comp;
  for (size_t k = 0; k < nvr; ++k) {
    const hs_param_info *info = param_of(c, vr[k], 'B');
    if (!info) {
      logmsg(c, fmi2Error, "fmi2GetBoolean: no Boolean variable has value reference %u", vr[k]);
      return fmi2Error;
    }
    value[k] = get_bool(c, info) ? fmi2True : fmi2False;
  }
  return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
  instance *c = comp;
  for (size_t k = 0; k < nvr; ++k) {
    const hs_param_info *info = param_of(c, vr[k], 'B');
    if (!info) {
      logmsg(c, fmi2Error, "fmi2SetBoolean: value reference %u is not a Boolean parameter", vr[k]);
      return fmi2Error;
    }
    fmi2Status st = set_param(c, info, value[k] ? "true" : "false");
    if (st != fmi2OK) return st;
  }
  return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
  (void)value;
  if (nvr == 0) return fmi2OK;
  logmsg(comp, fmi2Error, "fmi2GetString: this FMU has no String variables (value reference %u)", vr[0]);
  return fmi2Error;
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
  (void)value;
  if (nvr == 0) return fmi2OK;
  logmsg(comp, fmi2Error, "fmi2SetString: this FMU has no String variables (value reference %u)", vr[0]);
  return fmi2Error;
}

/* ------------------------------------------------------------------ stepping */

/* The sampled-data controller of the second variant: hs_experiment_run's, with the
 * trajectory point taken from the inputs. */
static int fmu_controller(void *ctx, double t_rel, const double *x, double u[2]) {
  instance *c = ctx;
  const hs_model *m = c->m;
  const double dt = c->p.solver.dt;
  /* time from the step count, as the library's run loop counts it */
  const double t = c->t0 + (double)(c->steps + (long)llround(t_rel / dt)) * dt;
  double q[3], qd[3], ee[2], pa[2], pb[2], fk[2], a0[2];
  hs_model_coords(m, x, q, qd);
  hs_arm_ee_fixed(&m->arm, q, qd, ee, NULL);
  for (int i = 0; i < 2; ++i) { /* NaN for a joint held rigid */
    pa[i] = hs_model_chamber_pressure(m, x, i, 0);
    pb[i] = hs_model_chamber_pressure(m, x, i, 1);
  }
  hs_sensors_sample(&c->sens, t, q + 1, ee, pa, pb, &c->sense);
  hs_arm_base_point(&m->arm, 0.0, a0);
  hs_arm_fk(&m->arm, c->ref[0], c->ref[1], fk);
  hs_control_input in;
  for (int i = 0; i < 2; ++i) {
    in.theta[i] = c->sense.theta[i];
    in.ee_camera[i] = c->sense.ee_camera[i];
    in.desired[i] = a0[i] + fk[i];
    in.theta_ref[i] = c->ref[i];
    in.theta_ref_rate[i] = c->ref[2 + i];
  }
  in.camera_valid = c->sense.camera_valid;
  in.have_theta_fk = 0;
  hs_controller_update(&c->ctl, &in, u);
  return 0;
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
  instance *c = comp;
  (void)noSetPrior;
  if (c->mode != M_STEP) return fail(c, "fmi2DoStep: %s", "not in step mode (after fmi2ExitInitializationMode)");
  if (fabs(t - c->t) > 1e-9 * fmax(1.0, fabs(c->t))) {
    logmsg(c, fmi2Error, "fmi2DoStep: currentCommunicationPoint = %.17g s, but the FMU is at "
                         "%.17g s", t, c->t);
    return fmi2Error;
  }
  const double dt = c->p.solver.dt;
  const double r = h / dt, n = floor(r + 0.5);
  if (!(n >= 1.0) || fabs(r - n) > 1e-6 * n || n > 1e9) {
    logmsg(c, fmi2Error, "fmi2DoStep: communicationStepSize = %g s must be a positive whole "
                         "multiple of solver.dt_s = %g s", h, dt);
    return fmi2Error;
  }
  if (c->controlled && (long)n % c->ctl_every != 0) {
    logmsg(c, fmi2Error, "fmi2DoStep: communicationStepSize = %g s must be a whole multiple "
                         "of the controller's sample period %g s", h, (double)c->ctl_every * dt);
    return fmi2Error;
  }
  hs_sim_config cfg;
  hs_sim_config_default(&cfg);
  cfg.dt = dt;
  cfg.duration = n * dt;
  cfg.control_every = c->controlled ? (int)c->ctl_every : 1;
  cfg.output_every = 1;
  hs_error err = {0};
  int rc = hs_sim_run(&c->sim, &cfg, c->x, c->u, c->controlled ? fmu_controller : NULL, c, NULL,
                      NULL, &err);
  if (c->controlled) {
    c->u[0] = c->sim.u[0];
    c->u[1] = c->sim.u[1];
  }
  if (rc) {
    c->mode = M_ERROR;
    logmsg(c, fmi2Error, "fmi2DoStep from t = %.9g s (times in this message count from "
                         "there): %s", c->t, err.msg);
    return fmi2Error;
  }
  c->steps += (long)n;
  /* time from the step count, not by accumulation: no drift over many steps */
  c->t = c->t0 + (double)c->steps * dt;
  return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component comp) {
  return fail(comp, "fmi2CancelStep: %s", "doStep is synchronous here; nothing to cancel");
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {
  (void)s;
  (void)value;
  return fail(comp, "fmi2GetStatus: %s", "doStep is synchronous; no status to ask for");
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
  instance *c = comp;
  if (s == fmi2LastSuccessfulTime) {
    *value = c->t;
    return fmi2OK;
  }
  return fail(c, "fmi2GetRealStatus: %s", "only fmi2LastSuccessfulTime");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value) {
  (void)s;
  (void)value;
  return fail(comp, "fmi2GetIntegerStatus: %s", "no integer status");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value) {
  instance *c = comp;
  if (s == fmi2Terminated) {
    *value = fmi2False;
    return fmi2OK;
  }
  return fail(c, "fmi2GetBooleanStatus: %s", "only fmi2Terminated");
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value) {
  (void)s;
  (void)value;
  return fail(comp, "fmi2GetStringStatus: %s", "no string status");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
  (void)vr;
  (void)nvr;
  (void)order;
  (void)value;
  return fail(comp, "fmi2SetRealInputDerivatives: %s", "inputs are held constant over a step "
                                                        "(canInterpolateInputs=false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[], fmi2Real value[]) {
  (void)vr;
  (void)nvr;
  (void)order;
  (void)value;
  return fail(comp, "fmi2GetRealOutputDerivatives: %s", "maxOutputDerivativeOrder is 0");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference u[],
                                        size_t nu, const fmi2ValueReference k[], size_t nk,
                                        const fmi2Real dk[], fmi2Real du[]) {
  (void)u;
  (void)nu;
  (void)k;
  (void)nk;
  (void)dk;
  (void)du;
  return fail(comp, "fmi2GetDirectionalDerivative: %s", "providesDirectionalDerivative is false");
}

/* ------------------------------------------------------------------ FMU state */

static int ring_len(const instance *c) { return c->have_sens ? 3 * c->sens.capacity : 0; }

static size_t snap_size(const instance *c) {
  return sizeof(snapshot) + sizeof(double) * (size_t)(c->m_export->nx + ring_len(c));
}

static void snap_fill(const instance *c, snapshot *s) {
  s->magic = SNAP_MAGIC;
  s->nx = (unsigned)c->m_export->nx;
  s->t0 = c->t0;
  s->t = c->t;
  s->u[0] = c->u[0];
  s->u[1] = c->u[1];
  s->steps = c->steps;
  s->mode = c->mode;
  memcpy(s->ref, c->ref, sizeof s->ref);
  s->ctl = c->ctl;
  s->sens = c->sens;
  s->sense = c->sense;
  s->ring = ring_len(c);
  memcpy(s->x, c->x, sizeof(double) * s->nx);
  if (s->ring) memcpy(s->x + s->nx, c->sens.ring, sizeof(double) * (size_t)s->ring);
}

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *state) {
  instance *c = comp;
  snapshot *s = *state ? *state : malloc(snap_size(c));
  if (!s) return fail(c, "fmi2GetFMUstate: %s", "out of memory");
  snap_fill(c, s);
  *state = s;
  return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate state) {
  instance *c = comp;
  const snapshot *s = state;
  if (!s || s->magic != SNAP_MAGIC || s->nx != (unsigned)c->m_export->nx || s->ring != ring_len(c))
    return fail(c, "fmi2SetFMUstate: %s", "not a state of this FMU");
  if (s->mode == M_STEP && c->mode != M_STEP)
    return fail(c, "fmi2SetFMUstate: %s", "a state saved in step mode needs an initialized instance");
  c->t0 = s->t0;
  c->t = s->t;
  c->u[0] = s->u[0];
  c->u[1] = s->u[1];
  c->steps = s->steps;
  memcpy(c->x, s->x, sizeof(double) * s->nx);
  memcpy(c->ref, s->ref, sizeof c->ref);
  if (c->controlled && c->have_sens) {
    const hs_arm *arm = c->ctl.arm;
    double *ring = c->sens.ring;
    c->ctl = s->ctl;
    c->ctl.arm = arm;
    c->sens = s->sens;
    c->sens.ring = ring;
    c->sense = s->sense;
    memcpy(ring, s->x + s->nx, sizeof(double) * (size_t)s->ring);
  }
  return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *state) {
  (void)comp;
  if (state) {
    free(*state);
    *state = NULL;
  }
  return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate state, size_t *size) {
  (void)state;
  *size = snap_size(comp);
  return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate state, fmi2Byte out[],
                                 size_t size) {
  instance *c = comp;
  if (!state || size != snap_size(c)) return fail(c, "fmi2SerializeFMUstate: %s", "wrong size");
  memcpy(out, state, size);
  return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte in[], size_t size,
                                   fmi2FMUstate *state) {
  instance *c = comp;
  snapshot probe;
  if (size != snap_size(c)) return fail(c, "fmi2DeSerializeFMUstate: %s", "wrong size");
  memcpy(&probe, in, sizeof probe);
  if (probe.magic != SNAP_MAGIC) return fail(c, "fmi2DeSerializeFMUstate: %s", "not a state of this FMU");
  snapshot *s = *state ? *state : malloc(size);
  if (!s) return fail(c, "fmi2DeSerializeFMUstate: %s", "out of memory");
  memcpy(s, in, size);
  *state = s;
  return fmi2OK;
}
