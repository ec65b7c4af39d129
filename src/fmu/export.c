/* `hscara fmu`: modelDescription.xml and the FMU archive (export.h), packed with libzip. */
#define _POSIX_C_SOURCE 200809L
#include "fmu/export.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>
#if HS_HAVE_LIBZIP
#include <zip.h>
#endif

#include "fmu/variables.h"
#include "report/report.h"

/* SI base-unit exponents of every unit the FMU's variables use (kg, m, s, A, rad). */
static const struct unit_def {
  const char *name;
  int kg, m, s, a, rad;
} k_units[] = {
    {"rad", 0, 0, 0, 0, 1},     {"rad/s", 0, 0, -1, 0, 1},  {"s", 0, 0, 1, 0, 0},
    {"1/s", 0, 0, -1, 0, 0},    {"m", 0, 1, 0, 0, 0},       {"m^2", 0, 2, 0, 0, 0},
    {"m^3", 0, 3, 0, 0, 0},     {"m^4", 0, 4, 0, 0, 0},     {"m^6", 0, 6, 0, 0, 0},
    {"m^3/s", 0, 3, -1, 0, 0},  {"m^3/rad", 0, 3, 0, 0, -1}, {"m^3/(s Pa)", -1, 4, 1, 0, 0},
    {"m^2/s", 0, 2, -1, 0, 0},  {"Pa", 1, -1, -2, 0, 0},    {"N m", 1, 2, -2, 0, 0},
    {"N m/rad", 1, 2, -2, 0, -1}, {"N m s/rad", 1, 2, -1, 0, -1}, {"kg", 1, 0, 0, 0, 0},
    {"kg m^2", 1, 2, 0, 0, 0},  {"kg/m^3", 1, -3, 0, 0, 0}, {"A", 0, 0, 0, 1, 0},
    {"V", 1, 2, -3, -1, 0},     {"H", 1, 2, -2, -2, 0},     {"ohm", 1, 2, -3, -2, 0},
};
#define NUNITS (sizeof k_units / sizeof k_units[0])

static const struct unit_def *unit_find(const char *u) {
  for (size_t k = 0; k < NUNITS; ++k)
    if (strcmp(k_units[k].name, u) == 0) return &k_units[k];
  return NULL;
}

/* One ScalarVariable. type: "Real", "Integer", "Boolean"; start may be NULL. */
static void scalar(FILE *f, const char *name, unsigned vr, const char *causality,
                   const char *variability, const char *initial, const char *desc,
                   const char *type, const char *unit, const char *start) {
  fputs("    <ScalarVariable name=\"", f);
  hs_report_write_escaped(f, name);
  fprintf(f, "\" valueReference=\"%u\" causality=\"%s\" variability=\"%s\"", vr, causality,
          variability);
  if (initial) fprintf(f, " initial=\"%s\"", initial);
  fputs(" description=\"", f);
  hs_report_write_escaped(f, desc);
  fprintf(f, "\">\n      <%s", type);
  if (unit && unit_find(unit)) {
    fputs(" unit=\"", f);
    hs_report_write_escaped(f, unit);
    fputc('"', f);
  }
  if (start) fprintf(f, " start=\"%s\"", start);
  fputs("/>\n    </ScalarVariable>\n", f);
}

static void format_value(const hs_experiment_params *p, const hs_param_info *info, int kind,
                         char *buf, size_t n) {
  if (kind == 'R') {
    double v;
    memcpy(&v, (const char *)p + info->offset, sizeof v);
    snprintf(buf, n, "%.17g", v);
  } else {
    hs_param_format(p, info, buf, n);
  }
}

static void write_model_description(FILE *f, const hs_experiment_params *p, const char *name,
                                    const char *guid, const char *generator,
                                    const hs_model *m, int controlled) {
  char now[32];
  time_t t = time(NULL);
  struct tm tm;
  strftime(now, sizeof now, "%Y-%m-%dT%H:%M:%SZ", gmtime_r(&t, &tm) ? &tm : NULL);
  fputs("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<fmiModelDescription fmiVersion=\"2.0\" "
        "modelName=\"hscara_plant ",
        f);
  hs_report_write_escaped(f, name);
  fprintf(f, "\" guid=\"%s\"\n  description=\"electro-hydraulic SCARA on a twisting column: two "
             "servo valves, two vane actuators, the arm and the column (hscara); inputs are %s"
             "\"\n  generationTool=\"",
          guid, controlled ? "the joint references, hscara's sensors and controllers inside"
                           : "the valve commands");
  hs_report_write_escaped(f, generator);
  fprintf(f, "\" generationDateAndTime=\"%s\" variableNamingConvention=\"structured\" "
             "numberOfEventIndicators=\"0\">\n",
          now);
  fputs("  <CoSimulation modelIdentifier=\"" HS_FMU_MODEL_IDENTIFIER "\" "
        "canHandleVariableCommunicationStepSize=\"true\" canInterpolateInputs=\"false\" "
        "maxOutputDerivativeOrder=\"0\" canRunAsynchronuously=\"false\" "
        "canBeInstantiatedOnlyOncePerProcess=\"false\" canNotUseMemoryManagementFunctions=\"true\" "
        "canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"true\" "
        "providesDirectionalDerivative=\"false\"/>\n",
        f);
  fputs("  <UnitDefinitions>\n", f);
  for (size_t k = 0; k < NUNITS; ++k) {
    const struct unit_def *u = &k_units[k];
    fputs("    <Unit name=\"", f);
    hs_report_write_escaped(f, u->name);
    fputs("\"><BaseUnit", f);
    if (u->kg) fprintf(f, " kg=\"%d\"", u->kg);
    if (u->m) fprintf(f, " m=\"%d\"", u->m);
    if (u->s) fprintf(f, " s=\"%d\"", u->s);
    if (u->a) fprintf(f, " A=\"%d\"", u->a);
    if (u->rad) fprintf(f, " rad=\"%d\"", u->rad);
    fputs("/></Unit>\n", f);
  }
  fputs("  </UnitDefinitions>\n  <LogCategories>\n    <Category name=\"logAll\"/>\n"
        "    <Category name=\"logError\"/>\n  </LogCategories>\n",
        f);
  const double h = p->control.sample_period > 0.0 ? p->control.sample_period : p->solver.dt;
  fprintf(f, "  <DefaultExperiment startTime=\"0\" stopTime=\"%.17g\" stepSize=\"%.17g\"/>\n",
          p->solver.duration, h);
  fputs("  <ModelVariables>\n", f);
  /* outputs first: ModelStructure refers to them by their index 1..NOUT */
  const hs_fmu_signal *out = hs_fmu_outputs();
  for (int k = 0; k < HS_FMU_NOUT; ++k)
    scalar(f, out[k].name, HS_FMU_VR_OUT + (unsigned)k, "output", "continuous", "calculated",
           out[k].description, "Real", out[k].unit, NULL);
  for (int i = 0; i < 2; ++i) {
    char nm[8], desc[160];
    snprintf(nm, sizeof nm, "u%d", i + 1);
    const int volt = m->valve[i].p.coil_mode == HS_COIL_VOLTAGE;
    snprintf(desc, sizeof desc, "valve %d command (%s, saturated at +-%g), %s", i + 1,
             volt ? "coil voltage" : "coil current", m->valve[i].command_max,
             controlled ? "from the controller inside" : "held over a step");
    scalar(f, nm, HS_FMU_VR_IN + (unsigned)i, controlled ? "output" : "input", "continuous",
           controlled ? "calculated" : NULL, desc, "Real", volt ? "V" : "A",
           controlled ? NULL : "0");
  }
  for (int i = 0; controlled && i < 4; ++i) {
    const hs_fmu_signal *r = &hs_fmu_references()[i];
    char start[32];
    snprintf(start, sizeof start, "%.17g", i < 2 ? p->initial_theta[i] : 0.0);
    scalar(f, r->name, HS_FMU_VR_REF + (unsigned)i, "input", "continuous", NULL, r->description,
           "Real", r->unit, start);
  }
  for (int i = 0; i < 2; ++i) {
    char nm[32], start[32];
    snprintf(nm, sizeof nm, "initial.theta_rad[%d]", i + 1);
    snprintf(start, sizeof start, "%.17g", p->initial_theta[i]);
    scalar(f, nm, HS_FMU_VR_INIT + (unsigned)i, "parameter", "fixed", "exact",
           i ? "joint 2 angle at the start, the plant at rest" : "joint 1 angle at the start, "
                                                                 "the plant at rest",
           "Real", "rad", start);
  }
  for (int i = 0; i < hs_param_count(); ++i) {
    const hs_param_info *info = hs_param_at(i);
    const int kind = hs_fmu_param_kind(info, controlled);
    if (!kind) continue;
    char start[64];
    format_value(p, info, kind, start, sizeof start);
    scalar(f, info->key, HS_FMU_VR_PARAM + (unsigned)i, "parameter", "fixed", "exact", info->doc,
           kind == 'R' ? "Real" : kind == 'I' ? "Integer" : "Boolean", info->unit, start);
  }
  /* outputs: indices 1..NOUT, and u1, u2 right after them when they are outputs */
  const int nout = HS_FMU_NOUT + (controlled ? 2 : 0);
  fputs("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n", f);
  for (int k = 0; k < nout; ++k) fprintf(f, "      <Unknown index=\"%d\"/>\n", k + 1);
  fputs("    </Outputs>\n    <InitialUnknowns>\n", f);
  for (int k = 0; k < nout; ++k) fprintf(f, "      <Unknown index=\"%d\"/>\n", k + 1);
  fputs("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n", f);
}

/* resources/scenario.txt: the GUID, then every key of the scenario as --set takes it. */
static void write_resources(FILE *f, const hs_experiment_params *p, const char *guid,
                            int controlled) {
  fprintf(f, "# guid %s\n# the scenario fixed at export: key=value as hscara run --set takes "
             "them\n", guid);
  if (controlled) fputs("# inputs references\n", f);
  for (int i = 0; i < hs_param_count(); ++i) {
    const hs_param_info *info = hs_param_at(i);
    if (hs_param_is_unset(p, info)) continue;
    char buf[2048];
    hs_param_format(p, info, buf, sizeof buf);
    fprintf(f, "%s=%s\n", info->key, buf);
  }
}

static void write_documentation(FILE *f) {
  fputs("<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>hscara_plant</title></head>"
        "<body><h1>hscara_plant</h1><p>The hscara plant (servo valves, vane actuators, arm, "
        "twisting column) for FMI 2.0 co-simulation. Inputs u1, u2: valve commands, held over "
        "a step; outputs: joint angles and speeds, chamber pressures (gauge), torques, twist, "
        "end-effector position, spool positions. fmi2DoStep integrates with classical RK4 at "
        "solver.dt_s; the communication step must be a whole multiple of it. The parameters "
        "are the scenario's keys; resources/scenario.txt holds the scenario fixed at export."
        "</p></body></html>\n",
        f);
}

/* The FMU's library, whole, into memory: a regular file of at most 256 MiB (a FIFO or a
 * device given as --library is refused, not waited on). */
#define HS_FMU_LIBRARY_MAX ((size_t)256 << 20)
static int read_library(const char *path, char **data, size_t *n, hs_error *err) {
  *data = NULL;
  *n = 0;
  int fd = open(path, O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
  if (fd < 0)
    return hs_error_set(err, HS_EIO, "%s: cannot read the FMU's library: %s", path,
                        strerror(errno));
  struct stat st;
  const char *bad = fstat(fd, &st) != 0        ? strerror(errno)
                    : !S_ISREG(st.st_mode)      ? "not a regular file"
                    : (size_t)st.st_size > HS_FMU_LIBRARY_MAX ? "larger than 256 MiB"
                                                              : NULL;
  char *buf = bad ? NULL : malloc((size_t)st.st_size + 1);
  if (!bad && !buf) bad = "out of memory";
  size_t got = 0;
  while (!bad && got < (size_t)st.st_size) {
    ssize_t k = read(fd, buf + got, (size_t)st.st_size - got);
    if (k < 0 && errno == EINTR) continue;
    if (k <= 0) bad = k < 0 ? strerror(errno) : "shorter than its size (changed while read)";
    else got += (size_t)k;
  }
  close(fd);
  if (bad) {
    free(buf);
    return hs_error_set(err, HS_EIO, "%s: cannot read the FMU's library: %s", path, bad);
  }
  *data = buf;
  *n = got;
  return HS_OK;
}

/* FNV-1a over the scenario text, twice with different offsets: a GUID that changes with
 * every change of the exported scenario. */
static void make_guid(const char *text, char out[40]) {
  uint64_t a = 0xcbf29ce484222325ull, b = 0x84222325cbf29ce4ull;
  for (const unsigned char *s = (const unsigned char *)text; *s; ++s) {
    a = (a ^ *s) * 0x100000001b3ull;
    b = (b ^ *s) * 0x100000001b3ull;
  }
  snprintf(out, 40, "{%08x-%04x-%04x-%04x-%012llx}", (unsigned)(a >> 32), (unsigned)(a >> 16) & 0xffffu,
           (unsigned)a & 0xffffu, (unsigned)(b >> 48), (unsigned long long)(b & 0xffffffffffffull));
}

/* One member of the FMU, in memory (malloc'd). */
typedef struct member {
  const char *name;
  char *data;
  size_t len;
  unsigned mode; /* Unix permissions, so that unzip gives the files the usual modes */
} member;

#if HS_HAVE_LIBZIP
/* The archive in memory with libzip (no file and no directory on disk, no program), then
 * written to out_path by the output rules (docs/io.md): a temporary renamed into place,
 * or a FIFO or device written as it is. Takes the members' data. */
static int pack(const char *out_path, member *m, int n, hs_error *err) {
  zip_error_t ze;
  zip_error_init(&ze);
  zip_source_t *zs = zip_source_buffer_create(NULL, 0, 0, &ze);
  zip_t *za = zs ? zip_open_from_source(zs, ZIP_TRUNCATE, &ze) : NULL;
  int rc = za ? HS_OK
              : hs_error_set(err, HS_EIO, "%s: cannot start the archive: %s", out_path,
                             zip_error_strerror(&ze));
  zip_error_fini(&ze);
  if (!za) {
    if (zs) zip_source_free(zs);
    for (int k = 0; k < n; ++k) free(m[k].data);
    return rc;
  }
  zip_source_keep(zs); /* the archive's bytes stay after zip_close */
  for (int k = 0; k < n; ++k) {
    const int have = m[k].data != NULL;
    zip_source_t *src = rc || !have ? NULL : zip_source_buffer(za, m[k].data, m[k].len, 1);
    zip_int64_t idx = src ? zip_file_add(za, m[k].name, src, ZIP_FL_ENC_UTF_8) : -1;
    if (src && idx < 0) zip_source_free(src); /* frees the data */
    else if (!src) free(m[k].data);
    if (!rc && idx < 0)
      rc = hs_error_set(err, HS_EIO, "%s: cannot add %s to the archive: %s", out_path,
                        m[k].name, have ? zip_strerror(za) : "out of memory");
    if (idx >= 0)
      zip_file_set_external_attributes(za, (zip_uint64_t)idx, 0, ZIP_OPSYS_UNIX,
                                       (zip_uint32_t)(S_IFREG | m[k].mode) << 16);
  }
  if (!rc && zip_close(za) != 0)
    rc = hs_error_set(err, HS_EIO, "%s: cannot pack the FMU: %s", out_path, zip_strerror(za));
  else if (!rc)
    za = NULL;
  if (za) zip_discard(za);
  zip_stat_t st;
  zip_stat_init(&st);
  char *bytes = NULL;
  zip_int64_t got = -1;
  if (!rc && zip_source_stat(zs, &st) == 0 && (st.valid & ZIP_STAT_SIZE) &&
      zip_source_open(zs) == 0) {
    bytes = malloc(st.size ? (size_t)st.size : 1);
    if (bytes) got = zip_source_read(zs, bytes, st.size);
    zip_source_close(zs);
  }
  if (!rc)
    rc = got >= 0 && (zip_uint64_t)got == st.size
             ? hs_write_text(out_path, bytes, (size_t)got, err)
             : hs_error_set(err, HS_EIO, "%s: cannot pack the FMU: %s", out_path,
                            bytes ? "the archive does not read back" : "out of memory");
  free(bytes);
  zip_source_free(zs);
  return rc;
}
#else
static int pack(const char *out_path, member *m, int n, hs_error *err) {
  for (int k = 0; k < n; ++k) free(m[k].data);
  return hs_error_set(err, HS_EINVAL,
                      "%s: this hscara was built without libzip (Debian libzip-dev), which "
                      "packs the FMU: install it (scripts/setup.sh) and configure again",
                      out_path);
}
#endif

int hs_fmu_export(const char *out_path, const hs_experiment_params *p_in, const char *name,
                  int controlled, const char *so_path, const char *generator, hs_error *err) {
  /* the initial joint angles the run would start from, fixed as the FMU's parameters */
  hs_experiment *e = NULL;
  int rc = hs_experiment_create(p_in, &e, err);
  if (rc) return rc;
  hs_experiment_params p = *p_in;
  double q[3], qd[3];
  const hs_model *m = hs_experiment_model(e);
  hs_model_coords(m, hs_experiment_state(e), q, qd);
  p.initial_from_traj = 0;
  p.initial_theta[0] = q[1];
  p.initial_theta[1] = q[2];

  char *text = NULL;
  size_t len = 0;
  FILE *mf = open_memstream(&text, &len);
  if (mf) {
    for (int i = 0; i < hs_param_count(); ++i) {
      if (hs_param_is_unset(&p, hs_param_at(i))) continue;
      char buf[2048];
      hs_param_format(&p, hs_param_at(i), buf, sizeof buf);
      fprintf(mf, "%s=%s\n", hs_param_at(i)->key, buf);
    }
    fprintf(mf, "%s\n%d\n", name, controlled);
    fclose(mf);
  }
  char guid[40];
  make_guid(text ? text : name, guid);
  free(text);

  member mb[4] = {{"modelDescription.xml", NULL, 0, 0644},
                  {"resources/scenario.txt", NULL, 0, 0644},
                  {"documentation/index.html", NULL, 0, 0644},
                  {"binaries/linux64/" HS_FMU_MODEL_IDENTIFIER ".so", NULL, 0, 0755}};
  rc = read_library(so_path, &mb[3].data, &mb[3].len, err);
  for (int k = 0; k < 3 && !rc; ++k) { /* each text member printed into memory */
    FILE *f = open_memstream(&mb[k].data, &mb[k].len);
    if (!f) break; /* pack says: out of memory */
    if (k == 0) write_model_description(f, &p, name, guid, generator, m, controlled);
    else if (k == 1) write_resources(f, &p, guid, controlled);
    else write_documentation(f);
    if (fclose(f) != 0) {
      free(mb[k].data);
      mb[k].data = NULL;
    }
  }
  if (rc) {
    for (int k = 0; k < 4; ++k) free(mb[k].data);
  } else {
    rc = pack(out_path, mb, 4, err);
  }
  hs_experiment_free(&e);
  return rc;
}
