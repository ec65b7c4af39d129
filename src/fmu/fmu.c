/* hscara's robot as an FMI 2.0 co-simulation slave (binaries/linux64/IDENTIFIER.so).
 *
 * One instance owns its parameters, loop, integrator and state: nothing is global, so
 * any number of instances live side by side in one process. The scenario fixed at
 * export is read from resources/scenario.txt (one `key=value` line per registry key, as
 * `--set` takes them; the first line "# guid {...}" must match fmi2Instantiate's GUID;
 * "# inputs valves|references|none" names the variant). The same library serves the
 * three variants (variables.h), packed under each variant's modelIdentifier.
 *
 * Life cycle (standard section 4.2.4): instantiated -> (set parameters) -> initialization
 * mode -> fmi2ExitInitializationMode builds the closed loop (loop.h) from the parameters
 * exactly as hscara run builds it, refuses a change of the state layout made at export,
 * and puts the plant at rest at its initial angles -> step mode: fmi2DoStep(t, H)
 * integrates H / solver.dt_s steps of hscara's own run loop (hs_sim_run, RK4, Heun or AB3
 * as solver.method) from t, the loop sampled every control.sample_period_s: the stability
 * check of the steps against the plant's modes is made at the first step and at the
 * events that change the modes (a joint entering or leaving a stop), not rescanned at
 * every step. A diverging state stops with fmi2Error and the run loop's message (time,
 * state, last good value).
 *
 * Variants (the loop's inputs): valves (the plant alone, the valve commands in, held over
 * a step: the zero-order hold of a sampled-data controller; the scenario's controller
 * keys play no part); references (the joint references in, hscara's instruments and
 * controller inside, the valve commands out); none (the scenario's whole loop and
 * trajectory inside, as hscara run). In each the optional inputs f_ext_x, f_ext_y (N)
 * push on the end effector, held over a step, beside the scenario's own process force
 * (a deboning cycle's cuts, timed by the absolute time). */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu/fmi2.h"
#include "fmu/variables.h"
#include "hscara/loop.h"
#include "hscara/sim.h"

enum mode { M_INSTANTIATED, M_INIT, M_STEP, M_TERMINATED, M_ERROR };

typedef struct instance {
  fmi2CallbackLogger logger;
  fmi2ComponentEnvironment env;
  char name[128];
  int logging;
  hs_experiment_params p, p_export;
  hs_loop_inputs inputs;     /* the variant */
  char *kinds;               /* hs_param_count(): the variant's parameters (variables.h) */
  hs_loop *L;                /* built from p at exit of initialization */
  hs_model *m_export;        /* the export-time model: the state layout that is fixed */
  hs_sim sim;
  int have_sim;
  int checked;               /* the first step's stability check was made */
  double *x;                 /* nx of the export model */
  double t0, t;              /* s */
  long steps;                /* integration steps since t0: t = t0 + steps dt */
  double u[4];               /* V or A: the valve commands, the inputs (valves) or the
                                loop's; N: f_ext_x, f_ext_y */
  double ref[4];             /* rad, rad/s: theta1_ref, theta2_ref and their rates */
  int mode;
  void *snap_mem;            /* the loop's memory at fmi2GetFMUstate (scratch) */
} instance;

typedef struct snapshot {
  unsigned magic, nx;
  double t0, t, u[4];
  long steps;
  int mode, checked;
  double ref[4];
  size_t mem;                /* bytes of the loop's memory after x */
  double x[];                /* nx, then the loop's memory, then the run loop's carry
                                (hs_sim_carry_save: substeps, watch, AB3's history) */
} snapshot;
#define SNAP_MAGIC 0x48534634u /* "HSF4" */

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

/* file:///a/b%20c -> /a/b c (on Windows file:///C:/a/b -> C:/a/b) */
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
#if defined(_WIN32)
  /* file:///C:/a/b -> C:/a/b */
  if (out[0] == '/' && out[1] && out[2] == ':') memmove(out, out + 1, j);
#endif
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
    if (strncmp(line, "# inputs ", 9) == 0) {
      const char *v = line + 9;
      if (strcmp(v, "valves") == 0) c->inputs = HS_LOOP_VALVES;
      else if (strcmp(v, "references") == 0) c->inputs = HS_LOOP_REFERENCES;
      else if (strcmp(v, "none") == 0) c->inputs = HS_LOOP_SCENARIO;
      else {
        logmsg(c, fmi2Error, "%s:%d: inputs %s: expected valves, references or none", path,
               lineno, v);
        rc = -1;
      }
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
  snprintf(c->name, sizeof c->name, "%s", instanceName ? instanceName : "hscara");
  c->logging = loggingOn;
  c->inputs = HS_LOOP_VALVES;
  char dir[4096];
  hs_error err = {0};
  if (fmuType != fmi2CoSimulation) {
    logmsg(c, fmi2Error, "this FMU implements co-simulation only");
  } else if (!fmuResourceLocation || uri_to_path(fmuResourceLocation, dir, sizeof dir)) {
    logmsg(c, fmi2Error, "no usable fmuResourceLocation");
  } else if (!load_scenario(c, dir, fmuGUID)) {
    if (hs_model_create(&c->p.plant, &c->m_export, &err)) {
      logmsg(c, fmi2Error, "the exported scenario does not build: %s", err.msg);
    } else if (!(c->x = calloc((size_t)c->m_export->nx, sizeof(double))) ||
               !(c->kinds = calloc((size_t)hs_param_count(), 1)) ||
               hs_fmu_param_kinds(&c->p, c->inputs, c->kinds)) {
      logmsg(c, fmi2Error, "out of memory");
    } else {
      c->p_export = c->p;
      /* the references' declared start values (modelDescription.xml): the start angles */
      c->ref[0] = c->p.initial_theta[0];
      c->ref[1] = c->p.initial_theta[1];
      c->mode = M_INSTANTIATED;
      logmsg(c, fmi2OK, "instantiated: %d states", c->m_export->nx);
      return c;
    }
  }
  hs_model_free(&c->m_export);
  free(c->x);
  free(c->kinds);
  free(c);
  return NULL;
}

static void release_model(instance *c) {
  if (c->have_sim) hs_sim_free(&c->sim);
  c->have_sim = 0;
  hs_loop_free(&c->L);
  free(c->snap_mem);
  c->snap_mem = NULL;
}

void fmi2FreeInstance(fmi2Component comp) {
  instance *c = comp;
  if (!c) return;
  release_model(c);
  hs_model_free(&c->m_export);
  free(c->x);
  free(c->kinds);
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

/* The states that appear or go between the export model a and b, into msg. */
static void state_change(const hs_model *a, const hs_model *b, char *msg, size_t n) {
  size_t len = (size_t)snprintf(msg, n, "%d states at export, %d now", a->nx, b->nx);
  int shown = 0;
  for (int pass = 0; pass < 2; ++pass) {
    const hs_model *from = pass ? b : a, *to = pass ? a : b;
    for (int i = 0; i < from->nx && shown < 4 && len < n; ++i) {
      if (i < to->nx && strcmp(from->states[i].name, to->states[i].name) == 0) continue;
      len += (size_t)snprintf(msg + len, n - len, "%s%c%s", shown ? ", " : ": ",
                              pass ? '+' : '-', from->states[i].name);
      ++shown;
    }
  }
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
  instance *c = comp;
  if (c->mode != M_INIT) return fail(c, "fmi2ExitInitializationMode: %s", "not in initialization mode");
  release_model(c);
  hs_error err = {0};
  hs_experiment_params q;
  hs_fmu_loop_params(&c->p, c->inputs, &q);
  if (q.control.ilc.enabled && q.control.ilc.filter == HS_ILC_FILTER_INVERSE) {
    c->mode = M_ERROR; /* its design linearises the whole loop: not inside the FMU */
    return fail(c, "parameters: %s", "control.ilc.filter = inverse: not available inside "
                "the FMU (its design linearises the loop); use gain");
  }
  if (hs_loop_create_ex(&q, c->inputs, HS_LOOP_FORCE_INPUT, &c->L, &err)) {
    hs_param_qualify_message(err.msg, sizeof err.msg);
    c->mode = M_ERROR;
    return fail(c, "parameters: %s", err.msg);
  }
  const hs_model *m = hs_loop_model(c->L);
  if (!hs_fmu_same_states(m, c->m_export)) {
    char what[512];
    state_change(c->m_export, m, what, sizeof what);
    c->mode = M_ERROR;
    logmsg(c, fmi2Error, "parameters: the values set change the plant's states (%s); the "
                         "states are fixed at export: export the FMU again with these values",
           what);
    return fmi2Error;
  }
  if (hs_loop_continuous(c->L)) {
    c->mode = M_ERROR;
    return fail(c, "parameters: %s", "control.evaluation = continuous: the FMU's loop is "
                                     "sampled (control.sample_period_s); use sampled");
  }
  const double dt = c->p.solver.dt;
  if (!(isfinite(dt) && dt > 0.0 && dt <= 1e-2)) {
    c->mode = M_ERROR;
    return fail(c, "parameters: %s", "solver.dt_s must be in (0, 0.01] s");
  }
  if (hs_sim_create(&c->sim, m, &err)) {
    c->mode = M_ERROR;
    return fail(c, "%s", err.msg);
  }
  c->have_sim = 1;
  c->snap_mem = malloc(hs_loop_mem_size(c->L));
  if (!c->snap_mem) {
    c->mode = M_ERROR;
    return fail(c, "%s", "out of memory");
  }
  hs_loop_initial_state(c->L, c->x);
  if (c->inputs == HS_LOOP_SCENARIO) { /* the start the loop chose (the trajectory's) */
    double th[2];
    hs_loop_initial_angles(c->L, th);
    c->p.initial_theta[0] = th[0];
    c->p.initial_theta[1] = th[1];
  }
  if (c->inputs == HS_LOOP_REFERENCES) hs_loop_set_references(c->L, c->ref);
  if (c->inputs != HS_LOOP_VALVES) c->u[0] = c->u[1] = 0.0;
  c->steps = 0;
  c->checked = 0;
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
  c->u[0] = c->u[1] = c->u[2] = c->u[3] = 0.0;
  c->ref[0] = c->p.initial_theta[0];
  c->ref[1] = c->p.initial_theta[1];
  c->ref[2] = c->ref[3] = 0.0;
  c->t0 = c->t = 0.0;
  c->steps = 0;
  c->mode = M_INSTANTIATED;
  return fmi2OK;
}

/* ------------------------------------------------------------------ variables */

static const hs_param_info *param_of(const instance *c, fmi2ValueReference vr, int kind) {
  if (vr < HS_FMU_VR_PARAM) return NULL;
  const unsigned i = vr - HS_FMU_VR_PARAM;
  if (i >= (unsigned)hs_param_count()) return NULL;
  return c->kinds[i] == kind ? hs_param_at((int)i) : NULL;
}

/* initial.theta_rad[1], [2] are parameters unless the loop starts from its trajectory */
static int has_initial(const instance *c) {
  return !(c->inputs == HS_LOOP_SCENARIO && c->p_export.initial_from_traj);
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
  const hs_model *m = c->L && (c->mode == M_STEP || c->mode == M_TERMINATED) ? hs_loop_model(c->L)
                                                                           : c->m_export;
  if (c->mode == M_INSTANTIATED || c->mode == M_INIT) {
    hs_model_rest_state(m, c->p.initial_theta, c->x);
  }
  hs_fmu_compute_outputs(m, c->x, out);
  for (size_t k = 0; k < nvr; ++k) {
    const fmi2ValueReference r = vr[k];
    const hs_param_info *info;
    if (!hs_fmu_has_variable(c->m_export, r)) {
      logmsg(c, fmi2Error, "fmi2GetReal: no Real variable has value reference %u (joint 2 "
             "is held rigid, plant.arm.joints = 1: no valve, chambers or torque of its own)", r);
      return fmi2Error;
    }
    if (r >= HS_FMU_VR_OUT && r < HS_FMU_VR_OUT + HS_FMU_NOUT) value[k] = out[r - HS_FMU_VR_OUT];
    else if (r == HS_FMU_VR_IN || r == HS_FMU_VR_IN + 1) value[k] = c->u[r - HS_FMU_VR_IN];
    else if (c->inputs == HS_LOOP_REFERENCES && r >= HS_FMU_VR_REF && r < HS_FMU_VR_REF + 4) value[k] = c->ref[r - HS_FMU_VR_REF];
    else if (r == HS_FMU_VR_FEXT || r == HS_FMU_VR_FEXT + 1) value[k] = c->u[2 + r - HS_FMU_VR_FEXT];
    else if ((r == HS_FMU_VR_INIT || r == HS_FMU_VR_INIT + 1) && has_initial(c)) value[k] = c->p.initial_theta[r - HS_FMU_VR_INIT];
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
    if (!hs_fmu_has_variable(c->m_export, r)) {
      logmsg(c, fmi2Error, "fmi2SetReal: value reference %u is not a Real input or parameter "
             "(joint 2 is held rigid, plant.arm.joints = 1: it has no valve)", r);
      return fmi2Error;
    }
    if (c->inputs == HS_LOOP_REFERENCES && r >= HS_FMU_VR_REF && r < HS_FMU_VR_REF + 4) {
      if (!isfinite(value[k])) {
        logmsg(c, fmi2Error, "%s = %g: a reference must be finite",
               hs_fmu_references()[r - HS_FMU_VR_REF].name, value[k]);
        return fmi2Error;
      }
      c->ref[r - HS_FMU_VR_REF] = value[k];
    } else if (c->inputs != HS_LOOP_VALVES && (r == HS_FMU_VR_IN || r == HS_FMU_VR_IN + 1)) {
      logmsg(c, fmi2Error, "u%u is an output of this FMU (its controller computes it)",
             r - HS_FMU_VR_IN + 1);
      return fmi2Error;
    } else if (r == HS_FMU_VR_IN || r == HS_FMU_VR_IN + 1) {
      if (!isfinite(value[k])) {
        logmsg(c, fmi2Error, "u%u = %g: a valve command must be finite", r - HS_FMU_VR_IN + 1, value[k]);
        return fmi2Error;
      }
      c->u[r - HS_FMU_VR_IN] = value[k];
    } else if (r == HS_FMU_VR_FEXT || r == HS_FMU_VR_FEXT + 1) {
      if (!isfinite(value[k])) {
        logmsg(c, fmi2Error, "%s = %g: a force must be finite",
               hs_fmu_forces()[r - HS_FMU_VR_FEXT].name, value[k]);
        return fmi2Error;
      }
      c->u[2 + r - HS_FMU_VR_FEXT] = value[k];
    } else if ((r == HS_FMU_VR_INIT || r == HS_FMU_VR_INIT + 1) && has_initial(c)) {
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

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
  instance *c = comp;
  (void)noSetPrior;
  if (c->mode != M_STEP) return fail(c, "fmi2DoStep: %s", "not in step mode (after fmi2ExitInitializationMode)");
  if (!isfinite(t) || !isfinite(h)) {
    logmsg(c, fmi2Error, "fmi2DoStep: currentCommunicationPoint = %g s, "
                         "communicationStepSize = %g s: must be finite", t, h);
    return fmi2Error;
  }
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
  /* the plant alone takes its commands once per step; a loop samples on its own grid,
   * which the steps must keep */
  const long every = c->inputs == HS_LOOP_VALVES ? (long)n : hs_loop_steps_per_sample(c->L);
  if ((long)n % every != 0) {
    logmsg(c, fmi2Error, "fmi2DoStep: communicationStepSize = %g s must be a whole multiple "
                         "of the controller's sample period %g s", h, (double)every * dt);
    return fmi2Error;
  }
  if (c->inputs == HS_LOOP_REFERENCES) hs_loop_set_references(c->L, c->ref);
  if (c->inputs == HS_LOOP_VALVES) hs_loop_set_commands(c->L, c->u);
  hs_sim_config cfg;
  hs_sim_config_default(&cfg);
  cfg.dt = dt;
  cfg.duration = n * dt;
  cfg.control_every = (int)every;
  cfg.output_every = (int)n;
  /* the fixed-step methods as the scenario names them (AB3's history carries from one
   * step to the next: hs_sim_run's continuation, restarted if the state or the force
   * inputs were changed in between); the export refuses the others, so RK4 here is only
   * for an FMU whose parameters were written by hand */
  cfg.method = c->p.solver.method == HS_METHOD_HEUN || c->p.solver.method == HS_METHOD_AB3 ||
                       c->p.solver.method == HS_METHOD_AUTO
                   ? c->p.solver.method
                   : HS_METHOD_RK4;
  cfg.substeps_auto = c->p.solver.substeps_auto;
  /* the start's check once; later steps continue a checked run (events only) */
  cfg.step_check = c->checked ? 3 : 1;
  /* time from the step count, as the library's run loop counts it */
  cfg.t0 = c->t0 + (double)c->steps * dt;
  hs_error err = {0};
  int rc = hs_sim_run(&c->sim, &cfg, c->x, c->u, hs_loop_sample, c->L, NULL, NULL, &err);
  if (c->inputs != HS_LOOP_VALVES) {
    c->u[0] = c->sim.u[0];
    c->u[1] = c->sim.u[1];
  }
  if (rc) {
    c->mode = M_ERROR;
    logmsg(c, fmi2Error, "fmi2DoStep from t = %.9g s: %s", c->t, err.msg);
    return fmi2Error;
  }
  c->checked = 1;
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

static size_t mem_len(const instance *c) { return c->L ? hs_loop_mem_size(c->L) : 0; }

static size_t snap_size(const instance *c) {
  return sizeof(snapshot) + sizeof(double) * (size_t)c->m_export->nx + mem_len(c) +
         hs_sim_carry_size(c->m_export->nx);
}

static void snap_fill(const instance *c, snapshot *s) {
  s->magic = SNAP_MAGIC;
  s->nx = (unsigned)c->m_export->nx;
  s->t0 = c->t0;
  s->t = c->t;
  memcpy(s->u, c->u, sizeof s->u);
  s->steps = c->steps;
  s->mode = c->mode;
  s->checked = c->checked;
  memcpy(s->ref, c->ref, sizeof s->ref);
  s->mem = mem_len(c);
  memcpy(s->x, c->x, sizeof(double) * s->nx);
  if (s->mem) hs_loop_mem_save(c->L, (char *)(s->x + s->nx));
  const int nx = c->m_export->nx;
  char *carry = (char *)(s->x + s->nx) + s->mem;
  if (c->have_sim) hs_sim_carry_save(&c->sim, nx, carry);
  else memset(carry, 0, hs_sim_carry_size(nx));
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
  if (!s || s->magic != SNAP_MAGIC || s->nx != (unsigned)c->m_export->nx)
    return fail(c, "fmi2SetFMUstate: %s", "not a state of this FMU");
  if (s->mode == M_STEP && c->mode != M_STEP)
    return fail(c, "fmi2SetFMUstate: %s", "a state saved in step mode needs an initialized instance");
  if (s->mem != mem_len(c))
    return fail(c, "fmi2SetFMUstate: %s", "a state of an instance with other parameters");
  c->t0 = s->t0;
  c->t = s->t;
  memcpy(c->u, s->u, sizeof c->u);
  c->steps = s->steps;
  if (c->have_sim)
    hs_sim_carry_restore(&c->sim, (int)s->nx, (const char *)(s->x + s->nx) + s->mem);
  c->checked = s->checked;
  memcpy(c->x, s->x, sizeof(double) * s->nx);
  memcpy(c->ref, s->ref, sizeof c->ref);
  if (s->mem) hs_loop_mem_restore(c->L, (const char *)(s->x + s->nx));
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
