/* The FMU exported by `hscara fmu`, imported as a co-simulation tool would import it.
 *
 *   - the archive has the standard layout (modelDescription.xml at the root,
 *     binaries/linux64/hscara_plant.so, resources/, documentation/);
 *   - modelDescription.xml is well-formed XML (xmllint) and keeps the rules of the FMI 2.0
 *     standard (section 2.2): names and value references unique, every causality /
 *     variability pair legal, initial legal for it, a start value exactly where the
 *     standard asks for one, every unit defined, ModelStructure listing the outputs;
 *   - round trip: the .so, dlopen'ed from the unpacked FMU, instantiated, with a parameter
 *     set through fmi2SetReal, stepped at the controller's sample period with the valve
 *     commands that the library's own run of the built-in scenario held at every sample
 *     (taken from the run through its per-sample hook, not from a rounded CSV), gives the
 *     library's record at every row within 1e-9 relative to each signal's scale;
 *   - two instances stepped in turn in one process each match their own library run (no
 *     state shared);
 *   - the variant with hscara's sensors and controllers inside (--inputs references), fed
 *     a joint-step run's references at every sample, gives that run's record and its
 *     commands at every sample within 1e-9, and replays from a saved state bit for bit;
 *   - fmi2GetFMUstate / SetFMUstate and their serialized form, and fmi2Reset, replay the
 *     same trajectory bit for bit;
 *   - out-of-range parameter, parameter after initialization, a step that is not a
 *     multiple of solver.dt_s, a wrong GUID: fmi2Error (NULL) with a message naming it. */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "fmu/fmi2.h"
#include "fmu/variables.h"
#include "hscara/io.h"
#include "testutil.h"

static char g_bin[2048];
static char g_dir[64];
static char g_guid[64], g_guid2[64];
static void *g_so;
static char g_log[4096];   /* last message logged by the FMU */
static int g_log_status;

/* The scenario: paper 000's compensated line on the 50-segment column, shortened, with a
 * controller sampling every 10 RK4 steps so that every doStep takes 10 substeps. */
#define SCEN "line-compensated"
#define SETS_CLI "--set solver.duration_s=0.08 --set control.sample_period_s=0.0001"
static const char *const k_sets[] = {"solver.duration_s=0.08", "control.sample_period_s=0.0001"};
#define SCEN2 "arm-step" /* a joint step on a rigid support, conventional joint control */
#define SUPPLY_VR_KEY "plant.supply_pressure_Pa"
#define SUPPLY_CHANGED 1.8e7

static int run(const char *cmd) {
  int st = system(cmd);
  return st != -1 && WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status st, fmi2String cat,
                   fmi2String fmt, ...) {
  (void)env;
  (void)name;
  (void)cat;
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(g_log, sizeof g_log, fmt, ap);
  va_end(ap);
  g_log_status = st;
}

static const fmi2CallbackFunctions k_cb = {logger, calloc, free, NULL, NULL};

/* the FMI functions, looked up by their standard names */
static struct {
  fmi2Component (*instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String,
                               const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
  void (*free_instance)(fmi2Component);
  fmi2Status (*setup)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
  fmi2Status (*enter_init)(fmi2Component), (*exit_init)(fmi2Component), (*reset)(fmi2Component);
  fmi2Status (*get_real)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
  fmi2Status (*set_real)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Real *);
  fmi2Status (*do_step)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
  fmi2Status (*get_state)(fmi2Component, fmi2FMUstate *), (*set_state)(fmi2Component, fmi2FMUstate);
  fmi2Status (*free_state)(fmi2Component, fmi2FMUstate *);
  fmi2Status (*ser_size)(fmi2Component, fmi2FMUstate, size_t *);
  fmi2Status (*serialize)(fmi2Component, fmi2FMUstate, fmi2Byte *, size_t);
  fmi2Status (*deserialize)(fmi2Component, const fmi2Byte *, size_t, fmi2FMUstate *);
} F;

static void *sym(const char *name) {
  void *p = dlsym(g_so, name);
  if (!p) fprintf(stderr, "missing symbol %s\n", name);
  assert_non_null(p);
  return p;
}

/* ------------------------------------------------------------ the library's run */

typedef struct sample_log {
  long n, cap;
  double *t, *u;           /* u[2k], u[2k+1] */
} sample_log;

static void on_sample(void *ctx, double t, const double *x, const double u[2]) {
  (void)x;
  sample_log *s = ctx;
  if (s->n == s->cap) return;
  s->t[s->n] = t;
  s->u[2 * s->n] = u[0];
  s->u[2 * s->n + 1] = u[1];
  s->n++;
}

static hs_experiment *library_run_of(const char *scen, double supply, sample_log *log) {
  hs_experiment_params p;
  hs_error err = {0};
  assert_int_equal(hs_experiment_preset(scen, &p), HS_OK);
  for (size_t k = 0; k < sizeof k_sets / sizeof k_sets[0]; ++k)
    assert_int_equal(hs_param_set(&p, k_sets[k], &err), HS_OK);
  if (supply > 0) p.plant.supply_pressure = supply;
  hs_experiment *e = NULL;
  assert_int_equal(hs_experiment_create(&p, &e, &err), HS_OK);
  log->cap = (long)(p.solver.duration / p.control.sample_period) + 2;
  log->n = 0;
  log->t = calloc((size_t)log->cap, sizeof(double));
  log->u = calloc((size_t)log->cap * 2, sizeof(double));
  hs_experiment_set_sample_hook(e, on_sample, log);
  assert_int_equal(hs_experiment_run(e, &err), HS_OK);
  return e;
}

static hs_experiment *library_run(double supply, sample_log *log) {
  return library_run_of(SCEN, supply, log);
}

static void free_log(sample_log *s) {
  free(s->t);
  free(s->u);
}

/* FMU output k and its record column */
static const int k_out_col[HS_FMU_NOUT] = {
    HS_REC_THETA1, HS_REC_THETA2, HS_REC_OMEGA1, HS_REC_OMEGA2, HS_REC_PA1, HS_REC_PB1,
    HS_REC_PA2, HS_REC_PB2, HS_REC_TORQUE1, HS_REC_TORQUE2, HS_REC_TWIST, HS_REC_TWIST_RATE,
    HS_REC_X_EE, HS_REC_Y_EE, HS_REC_SPOOL1, HS_REC_SPOOL2};

/* ------------------------------------------------------------ the FMU */

static unsigned vr_of(const char *name) {
  char path[256];
  snprintf(path, sizeof path, "%s/unz/modelDescription.xml", g_dir); /* same VRs in both */
  char *s = hs_test_slurp(path);
  assert_non_null(s);
  char pat[256];
  snprintf(pat, sizeof pat, "name=\"%s\" valueReference=\"", name);
  char *p = strstr(s, pat);
  assert_non_null(p);
  unsigned vr = (unsigned)strtoul(p + strlen(pat), NULL, 10);
  free(s);
  return vr;
}

static fmi2Component instantiate_from(const char *name, const char *sub, const char *guid) {
  char uri[512];
  snprintf(uri, sizeof uri, "file://%s/%s/resources", g_dir, sub);
  fmi2Component c = F.instantiate(name, fmi2CoSimulation, guid, uri, &k_cb, fmi2False, fmi2False);
  if (!c) fprintf(stderr, "fmi2Instantiate: %s\n", g_log);
  assert_non_null(c);
  return c;
}

static fmi2Component instantiate(const char *name) { return instantiate_from(name, "unz", g_guid); }

static void initialize(fmi2Component c, double supply) {
  assert_int_equal(F.setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0), fmi2OK);
  assert_int_equal(F.enter_init(c), fmi2OK);
  if (supply > 0) {
    fmi2ValueReference vr = vr_of(SUPPLY_VR_KEY);
    assert_int_equal(F.set_real(c, &vr, 1, &supply), fmi2OK);
  }
  assert_int_equal(F.exit_init(c), fmi2OK);
}

static void outputs(fmi2Component c, double out[HS_FMU_NOUT]) {
  fmi2ValueReference vr[HS_FMU_NOUT];
  for (int k = 0; k < HS_FMU_NOUT; ++k) vr[k] = HS_FMU_VR_OUT + (unsigned)k;
  assert_int_equal(F.get_real(c, vr, HS_FMU_NOUT, out), fmi2OK);
}

static void step(fmi2Component c, const sample_log *log, long k, double h) {
  const fmi2ValueReference vu[2] = {HS_FMU_VR_IN, HS_FMU_VR_IN + 1};
  assert_int_equal(F.set_real(c, vu, 2, log->u + 2 * k), fmi2OK);
  fmi2Status st = F.do_step(c, log->t[k], h, fmi2True);
  if (st != fmi2OK) fprintf(stderr, "doStep: %s\n", g_log);
  assert_int_equal(st, fmi2OK);
}

/* Every row of the record against the FMU's outputs after the matching number of steps. */
static void compare_row(const hs_record *rec, long row, const double out[HS_FMU_NOUT],
                        const double scale[HS_FMU_NOUT]) {
  const double *r = rec->data + row * rec->ncol;
  for (int k = 0; k < HS_FMU_NOUT; ++k) {
    double want = r[k_out_col[k]];
    if (fabs(out[k] - want) > 1e-9 * fmax(fabs(want), scale[k]))
      fprintf(stderr, "row %ld (t = %g s) %s: FMU %.17g, library %.17g\n", row, r[HS_REC_T],
              hs_fmu_outputs()[k].name, out[k], want);
    assert_true(fabs(out[k] - want) <= 1e-9 * fmax(fabs(want), scale[k]));
  }
}

static void signal_scale(const hs_record *rec, double scale[HS_FMU_NOUT]) {
  for (int k = 0; k < HS_FMU_NOUT; ++k) {
    scale[k] = 1e-300;
    for (long i = 0; i < rec->nrow; ++i)
      scale[k] = fmax(scale[k], fabs(rec->data[i * rec->ncol + k_out_col[k]]));
  }
}

static void archive_layout(void **state) {
  (void)state;
  char cmd[1024], path[256];
  snprintf(cmd, sizeof cmd, "cd '%s' && unzip -Z1 plant.fmu | grep -v '^sources/.*\\.[ch]$' | "
           "grep -v '^binaries/win64/' | sort > list.txt", g_dir);
  assert_int_equal(run(cmd), 0);
  snprintf(path, sizeof path, "%s/list.txt", g_dir);
  char *s = hs_test_slurp(path);
  assert_non_null(s);
  /* the sources' .c and .h files and the win64 binary (when the build made one) aside:
   * test_fmu_variants builds and runs them */
  assert_string_equal(s, "binaries/linux64/hscara_plant.so\ndocumentation/index.html\n"
                         "modelDescription.xml\nresources/scenario.txt\n"
                         "sources/buildDescription.xml\n");
  free(s);
}

/* ------------------------------------------------------------ modelDescription rules */

static int attr(const char *elem, const char *end, const char *name, char *out, size_t n) {
  char pat[64];
  snprintf(pat, sizeof pat, " %s=\"", name);
  const char *p = strstr(elem, pat);
  if (!p || p > end) return 0;
  p += strlen(pat);
  const char *q = strchr(p, '"');
  snprintf(out, n, "%.*s", (int)(q - p), p);
  return 1;
}

static int legal_pair(const char *c, const char *v) {
  /* FMI 2.0 section 2.2.7, the table of causality x variability */
  if (!strcmp(c, "parameter") || !strcmp(c, "calculatedParameter"))
    return !strcmp(v, "fixed") || !strcmp(v, "tunable");
  if (!strcmp(c, "input")) return !strcmp(v, "discrete") || !strcmp(v, "continuous");
  if (!strcmp(c, "output"))
    return !strcmp(v, "constant") || !strcmp(v, "discrete") || !strcmp(v, "continuous");
  if (!strcmp(c, "independent")) return !strcmp(v, "continuous");
  return !strcmp(c, "local");
}

/* the initial values the standard allows for a pair ("" = initial must be absent) */
static int legal_initial(const char *c, const char *v, const char *ini) {
  if (!strcmp(c, "parameter")) return !strcmp(ini, "exact");
  if (!strcmp(c, "calculatedParameter")) return !strcmp(ini, "calculated") || !strcmp(ini, "approx");
  if (!strcmp(c, "input") || !strcmp(c, "independent")) return !ini[0];
  if (!strcmp(c, "output")) {
    if (!strcmp(v, "constant")) return !strcmp(ini, "exact");
    return !strcmp(ini, "calculated") || !strcmp(ini, "exact") || !strcmp(ini, "approx");
  }
  return 1;
}

/* sub: the unpacked FMU's folder; nout, nin: the outputs and inputs it must declare */
static void check_model_description(const char *sub, const char *id, int nout, int nin,
                                    char *guid, size_t gn) {
  char path[256], cmd[512];
  snprintf(cmd, sizeof cmd, "xmllint --noout '%s/%s/modelDescription.xml'", g_dir, sub);
  assert_int_equal(run(cmd), 0);
  snprintf(path, sizeof path, "%s/%s/modelDescription.xml", g_dir, sub);
  char *s = hs_test_slurp(path);
  assert_non_null(s);
  char buf[256];
  const char *root = strstr(s, "<fmiModelDescription");
  assert_true(attr(root, strchr(root, '>'), "fmiVersion", buf, sizeof buf));
  assert_string_equal(buf, "2.0");
  const char *cs = strstr(s, "<CoSimulation");
  assert_non_null(cs);
  assert_true(attr(cs, strchr(cs, '>'), "modelIdentifier", buf, sizeof buf));
  assert_string_equal(buf, id); /* names binaries/linux64/ID.so */
  /* units defined */
  const char *ud = strstr(s, "<UnitDefinitions>"), *ud_end = strstr(s, "</UnitDefinitions>");
  assert_true(ud && ud_end);
  enum { MAXV = 512 };
  static char names[MAXV][96];
  static unsigned vrs[MAXV];
  static char causal[MAXV][32];
  int nv = 0, noutputs = 0, ninputs = 0, nparams = 0;
  for (const char *e = strstr(s, "<ScalarVariable "); e; e = strstr(e + 1, "<ScalarVariable ")) {
    const char *close = strstr(e, "</ScalarVariable>");
    const char *tag_end = strchr(e, '>');
    assert_non_null(close);
    assert_true(nv < MAXV);
    char c[32] = "local", v[32] = "continuous", ini[32] = "", vr[32], start[64], unit[64];
    assert_true(attr(e, tag_end, "name", names[nv], sizeof names[nv]));
    assert_true(attr(e, tag_end, "valueReference", vr, sizeof vr));
    vrs[nv] = (unsigned)strtoul(vr, NULL, 10);
    attr(e, tag_end, "causality", c, sizeof c);
    attr(e, tag_end, "variability", v, sizeof v);
    attr(e, tag_end, "initial", ini, sizeof ini);
    snprintf(causal[nv], sizeof causal[nv], "%s", c);
    if (!legal_pair(c, v)) fprintf(stderr, "%s: causality %s with variability %s\n", names[nv], c, v);
    assert_true(legal_pair(c, v));
    assert_true(legal_initial(c, v, ini));
    /* the type element: start required for exact/approx and inputs, absent if calculated */
    const int has_start = attr(tag_end, close, "start", start, sizeof start);
    const int needs_start = !strcmp(ini, "exact") || !strcmp(ini, "approx") || !strcmp(c, "input") ||
                            (!strcmp(c, "parameter") && !ini[0]);
    if (has_start != needs_start) fprintf(stderr, "%s: start %d, needed %d\n", names[nv], has_start, needs_start);
    assert_int_equal(has_start, needs_start);
    if (has_start && strstr(tag_end, "<Real") && strstr(tag_end, "<Real") < close) {
      char *endp;
      strtod(start, &endp);
      assert_true(*endp == '\0'); /* a number */
    }
    if (attr(tag_end, close, "unit", unit, sizeof unit)) {
      char def[128];
      snprintf(def, sizeof def, "<Unit name=\"%s\">", unit);
      const char *d = strstr(ud, def);
      assert_true(d && d < ud_end);
    }
    if (!strcmp(c, "output")) {
      ++noutputs;
      assert_true(!strcmp(ini, "calculated") || !strcmp(ini, "approx") || !strcmp(ini, "exact"));
    }
    ninputs += !strcmp(c, "input");
    nparams += !strcmp(c, "parameter");
    ++nv;
  }
  for (int i = 0; i < nv; ++i)
    for (int j = i + 1; j < nv; ++j) {
      assert_true(vrs[i] != vrs[j]);
      assert_true(strcmp(names[i], names[j]) != 0);
    }
  assert_int_equal(noutputs, nout);
  assert_int_equal(ninputs, nin);
  assert_true(nparams > 50);
  /* ModelStructure: Outputs lists every output by its 1-based index, in order; every
   * output with initial calculated is an InitialUnknown */
  const char *ms = strstr(s, "<Outputs>"), *ms_end = strstr(s, "</Outputs>");
  assert_true(ms && ms_end);
  int listed = 0;
  for (const char *u = strstr(ms, "<Unknown index=\""); u && u < ms_end; u = strstr(u + 1, "<Unknown index=\"")) {
    int idx = atoi(u + 16);
    assert_true(idx >= 1 && idx <= nv);
    assert_string_equal(causal[idx - 1], "output");
    /* dependencies declared (standard section 2.2.8: absent means "on everything"):
     * held inputs reach the outputs only through the state, so none */
    char deps[64];
    assert_true(attr(u, strchr(u, '>'), "dependencies", deps, sizeof deps));
    assert_string_equal(deps, "");
    ++listed;
  }
  assert_int_equal(listed, noutputs);
  const char *iu = strstr(s, "<InitialUnknowns>"), *iu_end = strstr(s, "</InitialUnknowns>");
  assert_true(iu && iu_end);
  int initial_listed = 0;
  for (const char *u = strstr(iu, "<Unknown index=\""); u && u < iu_end; u = strstr(u + 1, "<Unknown index=\""))
    ++initial_listed;
  assert_int_equal(initial_listed, noutputs);
  /* the GUID for fmi2Instantiate */
  assert_true(attr(root, strchr(root, '>'), "guid", guid, gn));
  free(s);
}

static void model_description_rules(void **state) {
  (void)state;
  /* the plant: u1, u2 and the optional force f_ext_x, f_ext_y in */
  check_model_description("unz", "hscara_plant", HS_FMU_NOUT, 4, g_guid, sizeof g_guid);
  /* the variant with the controllers inside: u1, u2 become outputs, four reference inputs */
  check_model_description("unz2", "hscara_controlled", HS_FMU_NOUT + 2, 6, g_guid2,
                          sizeof g_guid2);
}

/* ------------------------------------------------------------ round trip */

static void round_trip_two_instances(void **state) {
  (void)state;
  sample_log la, lb;
  hs_experiment *ea = library_run(SUPPLY_CHANGED, &la), *eb = library_run(0, &lb);
  const hs_record *ra = hs_experiment_record(ea), *rb = hs_experiment_record(eb);
  const hs_experiment_params *p = hs_experiment_get_params(ea);
  const double h = p->control.sample_period;
  const long per_row = (long)llround(p->solver.output_interval / h);
  assert_int_equal(la.n, lb.n);
  assert_true(la.n >= 800);
  double sa[HS_FMU_NOUT], sb[HS_FMU_NOUT], out[HS_FMU_NOUT];
  signal_scale(ra, sa);
  signal_scale(rb, sb);
  fmi2Component a = instantiate("a"), b = instantiate("b");
  initialize(a, SUPPLY_CHANGED);
  initialize(b, 0);
  outputs(a, out);
  compare_row(ra, 0, out, sa);
  long rows = 1;
  for (long k = 0; k < la.n; ++k) { /* A and B in turn: neither may see the other */
    step(a, &la, k, h);
    step(b, &lb, k, h);
    if ((k + 1) % per_row == 0 && (k + 1) / per_row < ra->nrow) {
      outputs(a, out);
      compare_row(ra, (k + 1) / per_row, out, sa);
      outputs(b, out);
      compare_row(rb, (k + 1) / per_row, out, sb);
      ++rows;
    }
  }
  assert_true(rows >= ra->nrow - 1);
  /* the two supply pressures gave different motions */
  const double *la_end = ra->data + (ra->nrow - 1) * ra->ncol, *lb_end = rb->data + (rb->nrow - 1) * rb->ncol;
  assert_true(fabs(la_end[HS_REC_PA1] - lb_end[HS_REC_PA1]) > 1e4);
  F.free_instance(a);
  F.free_instance(b);
  hs_experiment_free(&ea);
  hs_experiment_free(&eb);
  free_log(&la);
  free_log(&lb);
}

static void state_save_restore_and_reset(void **state) {
  (void)state;
  sample_log lg;
  hs_experiment *e = library_run(0, &lg);
  const double h = hs_experiment_get_params(e)->control.sample_period;
  fmi2Component c = instantiate("s");
  initialize(c, 0);
  const long k0 = 200, m = 150;
  for (long k = 0; k < k0; ++k) step(c, &lg, k, h);
  fmi2FMUstate saved = NULL;
  assert_int_equal(F.get_state(c, &saved), fmi2OK);
  size_t size = 0;
  assert_int_equal(F.ser_size(c, saved, &size), fmi2OK);
  fmi2Byte *bytes = malloc(size);
  assert_int_equal(F.serialize(c, saved, bytes, size), fmi2OK);
  double first[HS_FMU_NOUT], again[HS_FMU_NOUT];
  for (long k = k0; k < k0 + m; ++k) step(c, &lg, k, h);
  outputs(c, first);
  assert_int_equal(F.set_state(c, saved), fmi2OK);
  for (long k = k0; k < k0 + m; ++k) step(c, &lg, k, h);
  outputs(c, again);
  assert_memory_equal(first, again, sizeof first);
  fmi2FMUstate restored = NULL;
  assert_int_equal(F.deserialize(c, bytes, size, &restored), fmi2OK);
  assert_int_equal(F.set_state(c, restored), fmi2OK);
  for (long k = k0; k < k0 + m; ++k) step(c, &lg, k, h);
  outputs(c, again);
  assert_memory_equal(first, again, sizeof first);
  /* reset: the same trajectory from the start */
  assert_int_equal(F.reset(c), fmi2OK);
  initialize(c, 0);
  for (long k = 0; k < k0 + m; ++k) step(c, &lg, k, h);
  outputs(c, again);
  assert_memory_equal(first, again, sizeof first);
  F.free_state(c, &saved);
  F.free_state(c, &restored);
  assert_null(saved);
  free(bytes);
  F.free_instance(c);
  hs_experiment_free(&e);
  free_log(&lg);
}

/* The variant with hscara's sensors and controllers inside, fed the joint references of a
 * built-in joint-step run: the record again, and at every sample the commands that the
 * library's controller computed. */
static void round_trip_controlled(void **state) {
  (void)state;
  sample_log lg;
  hs_experiment *e = library_run_of(SCEN2, 0, &lg);
  const hs_record *rec = hs_experiment_record(e);
  const hs_experiment_params *p = hs_experiment_get_params(e);
  const double h = p->control.sample_period;
  const long per_row = (long)llround(p->solver.output_interval / h);
  double sc[HS_FMU_NOUT], out[HS_FMU_NOUT], u[2];
  signal_scale(rec, sc);
  fmi2Component c = instantiate_from("c", "unz2", g_guid2);
  initialize(c, 0);
  const fmi2ValueReference vref[4] = {HS_FMU_VR_REF, HS_FMU_VR_REF + 1, HS_FMU_VR_REF + 2,
                                      HS_FMU_VR_REF + 3};
  const fmi2ValueReference vu[2] = {HS_FMU_VR_IN, HS_FMU_VR_IN + 1};
  assert_int_equal(F.set_real(c, vu, 2, (double[]){1.0, 1.0}), fmi2Error); /* outputs here */
  double umax = 0.0;
  const long half = lg.n / 2;
  fmi2FMUstate mid = NULL;
  for (long k = 0; k < lg.n; ++k) {
    if (k == half) assert_int_equal(F.get_state(c, &mid), fmi2OK);
    hs_traj_point tp;
    hs_traj_eval(hs_experiment_traj(e), lg.t[k], &tp);
    const double r[4] = {tp.theta[0], tp.theta[1], tp.theta_rate[0], tp.theta_rate[1]};
    assert_int_equal(F.set_real(c, vref, 4, r), fmi2OK);
    fmi2Status st = F.do_step(c, lg.t[k], h, fmi2True);
    if (st != fmi2OK) fprintf(stderr, "doStep: %s\n", g_log);
    assert_int_equal(st, fmi2OK);
    assert_int_equal(F.get_real(c, vu, 2, u), fmi2OK);
    for (int i = 0; i < 2; ++i) {
      assert_true(fabs(u[i] - lg.u[2 * k + i]) <= 1e-9 * fmax(fabs(lg.u[2 * k + i]), 1.0));
      umax = fmax(umax, fabs(u[i]));
    }
    if ((k + 1) % per_row == 0 && (k + 1) / per_row < rec->nrow) {
      outputs(c, out);
      compare_row(rec, (k + 1) / per_row, out, sc);
    }
  }
  assert_true(umax > 0.1); /* the controller did drive the valves */
  /* the saved state holds the controller's and the sensors' memory too: the second half
   * replays bit for bit */
  double end1[HS_FMU_NOUT], end2[HS_FMU_NOUT];
  outputs(c, end1);
  assert_int_equal(F.set_state(c, mid), fmi2OK);
  for (long k = half; k < lg.n; ++k) {
    hs_traj_point tp;
    hs_traj_eval(hs_experiment_traj(e), lg.t[k], &tp);
    const double r[4] = {tp.theta[0], tp.theta[1], tp.theta_rate[0], tp.theta_rate[1]};
    assert_int_equal(F.set_real(c, vref, 4, r), fmi2OK);
    assert_int_equal(F.do_step(c, lg.t[k], h, fmi2True), fmi2OK);
  }
  outputs(c, end2);
  assert_memory_equal(end1, end2, sizeof end1);
  F.free_state(c, &mid);
  F.free_instance(c);
  hs_experiment_free(&e);
  free_log(&lg);
}

static void errors_have_messages(void **state) {
  (void)state;
  fmi2Component c = instantiate("e");
  assert_int_equal(F.setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0), fmi2OK);
  assert_int_equal(F.enter_init(c), fmi2OK);
  fmi2ValueReference vr = vr_of(SUPPLY_VR_KEY);
  double bad = -5.0;
  g_log[0] = '\0';
  assert_int_equal(F.set_real(c, &vr, 1, &bad), fmi2Error);
  assert_int_equal(g_log_status, fmi2Error);
  assert_non_null(strstr(g_log, SUPPLY_VR_KEY));
  assert_non_null(strstr(g_log, "-5"));
  assert_int_equal(F.exit_init(c), fmi2OK); /* the bad value was not taken */
  double good = 2e7;
  assert_int_equal(F.set_real(c, &vr, 1, &good), fmi2Error); /* fixed after initialization */
  assert_non_null(strstr(g_log, "fmi2ExitInitializationMode"));
  assert_int_equal(F.do_step(c, 0.0, 1.5e-5, fmi2True), fmi2Error); /* not a multiple of dt */
  assert_non_null(strstr(g_log, "solver.dt_s"));
  const double nan = strtod("nan", NULL);
  assert_int_equal(F.do_step(c, nan, 1e-4, fmi2True), fmi2Error); /* not a time */
  assert_non_null(strstr(g_log, "finite"));
  assert_int_equal(F.do_step(c, 0.0, nan, fmi2True), fmi2Error);
  assert_int_equal(F.do_step(c, 0.0, 1e-4, fmi2True), fmi2OK);
  F.free_instance(c);
  char uri[512];
  snprintf(uri, sizeof uri, "file://%s/unz/resources", g_dir);
  assert_null(F.instantiate("g", fmi2CoSimulation, "{not-this-one}", uri, &k_cb, fmi2False, fmi2False));
  assert_non_null(strstr(g_log, "GUID"));
}

static int setup_all(void **state) {
  (void)state;
  char cmd[8192];
  snprintf(cmd, sizeof cmd, "cd '%s' && '%s' fmu " SCEN " " SETS_CLI " -o plant.fmu >log.txt 2>&1 && "
           "'%s' fmu " SCEN2 " " SETS_CLI " --inputs references -o controlled.fmu >>log.txt "
           "2>&1 && mkdir unz unz2 && (cd unz && unzip -q ../plant.fmu) && "
           "(cd unz2 && unzip -q ../controlled.fmu)", g_dir, g_bin, g_bin);
  if (run(cmd) != 0) return -1;
  char so[512];
  snprintf(so, sizeof so, "%s/unz/binaries/linux64/hscara_plant.so", g_dir); /* all variants' */
  g_so = dlopen(so, RTLD_NOW | RTLD_LOCAL);
  if (!g_so) {
    fprintf(stderr, "dlopen: %s\n", dlerror());
    return -1;
  }
  return 0;
}

static void symbols(void **state) {
  (void)state;
  /* every function of a co-simulation FMU (standard sections 2.1 and 4.2) is exported */
  static const char *const all[] = {
      "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate",
      "fmi2FreeInstance", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
      "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset", "fmi2GetReal",
      "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal", "fmi2SetInteger",
      "fmi2SetBoolean", "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate",
      "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate",
      "fmi2DeSerializeFMUstate", "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives",
      "fmi2GetRealOutputDerivatives", "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus",
      "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus",
      "fmi2GetStringStatus"};
  for (size_t k = 0; k < sizeof all / sizeof all[0]; ++k) sym(all[k]);
  /* nothing of hscara itself is visible from outside the FMU */
  assert_null(dlsym(g_so, "hs_plant_deriv"));
  const char *(*version)(void) = (const char *(*)(void))sym("fmi2GetVersion");
  assert_string_equal(version(), "2.0");
  *(void **)&F.instantiate = sym("fmi2Instantiate");
  *(void **)&F.free_instance = sym("fmi2FreeInstance");
  *(void **)&F.setup = sym("fmi2SetupExperiment");
  *(void **)&F.enter_init = sym("fmi2EnterInitializationMode");
  *(void **)&F.exit_init = sym("fmi2ExitInitializationMode");
  *(void **)&F.reset = sym("fmi2Reset");
  *(void **)&F.get_real = sym("fmi2GetReal");
  *(void **)&F.set_real = sym("fmi2SetReal");
  *(void **)&F.do_step = sym("fmi2DoStep");
  *(void **)&F.get_state = sym("fmi2GetFMUstate");
  *(void **)&F.set_state = sym("fmi2SetFMUstate");
  *(void **)&F.free_state = sym("fmi2FreeFMUstate");
  *(void **)&F.ser_size = sym("fmi2SerializedFMUstateSize");
  *(void **)&F.serialize = sym("fmi2SerializeFMUstate");
  *(void **)&F.deserialize = sym("fmi2DeSerializeFMUstate");
}

int main(void) {
  const char *zip = getenv("HSCARA_HAVE_LIBZIP");
  if (zip && strcmp(zip, "0") == 0) { /* an optional dependency (CMakeLists.txt) */
    printf("test_fmu: skipped: hscara was built without libzip, so hscara fmu cannot pack "
           "an FMU (scripts/setup.sh installs libzip-dev)\n");
    return 0;
  }
  const char *bin = getenv("HSCARA_BIN");
  snprintf(g_bin, sizeof g_bin, "%s/hscara", bin ? bin : ".");
  snprintf(g_dir, sizeof g_dir, "/tmp/hscara-fmu-XXXXXX");
  if (!mkdtemp(g_dir)) return 1;
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(archive_layout),
      cmocka_unit_test(model_description_rules),
      cmocka_unit_test(symbols),
      cmocka_unit_test(round_trip_two_instances),
      cmocka_unit_test(state_save_restore_and_reset),
      cmocka_unit_test(round_trip_controlled),
      cmocka_unit_test(errors_have_messages),
  };
  if (setup_all(NULL) != 0) { /* cmocka counts a failed group setup as no failure */
    fprintf(stderr, "test_fmu: could not export, unpack or dlopen the FMU (see %s/log.txt)\n",
            g_dir);
    return 1;
  }
  int failed = cmocka_run_group_tests(tests, NULL, NULL);
  if (g_so) dlclose(g_so);
  if (!failed) {
    char cmd[128];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", g_dir);
    run(cmd);
  }
  return failed;
}
