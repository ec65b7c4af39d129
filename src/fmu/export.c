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

#include "fmu/variables.h"
#include "report/report.h"
#if HS_HAVE_LIBZIP
#include "fmu/zip_lazy.h"
#include "sim/system.h"
#endif

/* Every unit the FMU's variables use, in SI base units (kg, m, s, A, rad): the value in
 * SI = factor x the value in the unit. Dimensionless quantities ("-" in the registry:
 * ratios, fractions, gains, exponents, counts) carry no unit attribute. */
static const struct unit_def {
  const char *name;
  int kg, m, s, a, rad;
  double factor; /* 0: 1 */
} k_units[] = {
    {"rad", 0, 0, 0, 0, 1, 0},         {"rad/s", 0, 0, -1, 0, 1, 0},
    {"s", 0, 0, 1, 0, 0, 0},           {"1/s", 0, 0, -1, 0, 0, 0},
    {"Hz", 0, 0, -1, 0, 0, 0},         {"m", 0, 1, 0, 0, 0, 0},
    {"m^2", 0, 2, 0, 0, 0, 0},         {"m^3", 0, 3, 0, 0, 0, 0},
    {"m^4", 0, 4, 0, 0, 0, 0},         {"m^6", 0, 6, 0, 0, 0, 0},
    {"m/s", 0, 1, -1, 0, 0, 0},        {"m/s^3", 0, 1, -3, 0, 0, 0},
    {"m^3/s", 0, 3, -1, 0, 0, 0},      {"m^3/rad", 0, 3, 0, 0, -1, 0},
    {"m^3/(s Pa)", -1, 4, 1, 0, 0, 0}, {"m^2/s", 0, 2, -1, 0, 0, 0},
    {"Pa", 1, -1, -2, 0, 0, 0},        {"Pa s/m^3", 1, -4, -1, 0, 0, 0},
    {"N", 1, 1, -2, 0, 0, 0},          {"N m", 1, 2, -2, 0, 0, 0},
    {"N m/rad", 1, 2, -2, 0, -1, 0},   {"N m s/rad", 1, 2, -1, 0, -1, 0},
    {"kg", 1, 0, 0, 0, 0, 0},          {"kg m^2", 1, 2, 0, 0, 0, 0},
    {"kg/m^3", 1, -3, 0, 0, 0, 0},     {"A", 0, 0, 0, 1, 0, 0},
    {"V", 1, 2, -3, -1, 0, 0},         {"H", 1, 2, -2, -2, 0, 0},
    {"ohm", 1, 2, -3, -2, 0, 0},       {"V/rad", 1, 2, -3, -1, -1, 0},
    {"A/rad", 0, 0, 0, 1, -1, 0},      {"V s/rad", 1, 2, -2, -1, -1, 0},
    {"A s/rad", 0, 0, 1, 1, -1, 0},
    /* an encoder's resolution: counts per revolution = 1 / (2 pi) counts per radian */
    {"counts/rev", 0, 0, 0, 0, -1, 0.15915494309189535},
};
#define NUNITS (sizeof k_units / sizeof k_units[0])

static const struct unit_def *unit_find(const char *u) {
  for (size_t k = 0; k < NUNITS; ++k)
    if (strcmp(k_units[k].name, u) == 0) return &k_units[k];
  return NULL;
}

/* A registry unit for this FMU: "V or A" (and "V/rad or A/rad", ...) by the coil mode of
 * the valve the key belongs to (valve2, joint2: valve 2; otherwise valve 1, as joint 1's
 * damping command), into buf. */
static const char *resolve_unit(const char *unit, const char *key, const hs_model *m,
                                char *buf, size_t n) {
  const char *or = strstr(unit, " or ");
  if (!or) return unit;
  const int v = strstr(key, "valve2") || strstr(key, "joint2") ? 1 : 0;
  if (m->valve[v].p.coil_mode == HS_COIL_VOLTAGE) snprintf(buf, n, "%.*s", (int)(or - unit), unit);
  else snprintf(buf, n, "%s", or + 4);
  return buf;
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
  if (unit && strcmp(type, "Boolean") != 0 && unit_find(unit)) {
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

static const char *variant_text(hs_loop_inputs v) {
  switch (v) {
  case HS_LOOP_REFERENCES: return "the joint references; hscara's instruments and controller "
                                  "inside, the valve commands out";
  case HS_LOOP_SCENARIO: return "none but an optional force on the end effector; the "
                                "scenario's whole loop and trajectory inside";
  default: return "the valve commands";
  }
}

/* The files of sources/ (FILES.txt of the sources folder), n of them. */
typedef struct source_list {
  char **name;
  int n;
} source_list;

/* <ELEM name="X.c"/> for every .c file of the sources, one a line */
static void write_c_files(FILE *f, const char *elem, const source_list *src) {
  for (int k = 0; k < src->n; ++k) {
    const size_t len = strlen(src->name[k]);
    if (len < 2 || strcmp(src->name[k] + len - 2, ".c") != 0) continue;
    fprintf(f, "      <%s name=\"", elem);
    hs_report_write_escaped(f, src->name[k]);
    fputs("\"/>\n", f);
  }
}

static void write_model_description(FILE *f, const hs_experiment_params *p, const char *name,
                                    const char *guid, const char *generator,
                                    const hs_model *m, hs_loop_inputs variant,
                                    const char *kinds, const source_list *src) {
  const int loop = variant != HS_LOOP_VALVES;
  const char *id = hs_fmu_model_identifier(variant);
  char now[32];
  time_t t = time(NULL);
  struct tm tm;
  strftime(now, sizeof now, "%Y-%m-%dT%H:%M:%SZ", gmtime_r(&t, &tm) ? &tm : NULL);
  fprintf(f, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<fmiModelDescription fmiVersion=\"2.0\" "
             "modelName=\"%s ", id);
  hs_report_write_escaped(f, name);
  fprintf(f, "\" guid=\"%s\"\n  description=\"electro-hydraulic SCARA on a twisting column: two "
             "servo valves, two vane actuators, the arm and the column (hscara); inputs: %s\"\n"
             "  generationTool=\"",
          guid, variant_text(variant));
  hs_report_write_escaped(f, generator);
  fprintf(f, "\" generationDateAndTime=\"%s\" variableNamingConvention=\"structured\" "
             "numberOfEventIndicators=\"0\">\n",
          now);
  fprintf(f, "  <CoSimulation modelIdentifier=\"%s\" "
             "canHandleVariableCommunicationStepSize=\"true\" canInterpolateInputs=\"false\" "
             "maxOutputDerivativeOrder=\"0\" canRunAsynchronuously=\"false\" "
             "canBeInstantiatedOnlyOncePerProcess=\"false\" canNotUseMemoryManagementFunctions=\"true\" "
             "canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"true\" "
             "providesDirectionalDerivative=\"false\">\n    <SourceFiles>\n", id);
  write_c_files(f, "File", src);
  fputs("    </SourceFiles>\n  </CoSimulation>\n  <UnitDefinitions>\n", f);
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
    if (u->factor != 0.0) fprintf(f, " factor=\"%.17g\"", u->factor);
    fputs("/></Unit>\n", f);
  }
  fputs("  </UnitDefinitions>\n  <LogCategories>\n    <Category name=\"logAll\"/>\n"
        "    <Category name=\"logError\"/>\n  </LogCategories>\n",
        f);
  const double h = p->control.sample_period > 0.0 ? p->control.sample_period : p->solver.dt;
  fprintf(f, "  <DefaultExperiment startTime=\"0\" stopTime=\"%.17g\" stepSize=\"%.17g\"/>\n",
          p->solver.duration, h);
  fputs("  <ModelVariables>\n", f);
  /* outputs first: ModelStructure refers to them by their index 1.., then the valve
   * commands u1, u2 of the valves the plant has */
  const hs_fmu_signal *out = hs_fmu_outputs();
  int nvar = 0, nplant = 0; /* variables listed; of them the plant's outputs */
  for (int k = 0; k < HS_FMU_NOUT; ++k) {
    if (!hs_fmu_has_variable(m, HS_FMU_VR_OUT + (unsigned)k)) continue; /* joint 2 rigid */
    scalar(f, out[k].name, HS_FMU_VR_OUT + (unsigned)k, "output", "continuous", "calculated",
           out[k].description, "Real", out[k].unit, NULL);
    nvar = ++nplant;
  }
  for (int i = 0; i < 2; ++i) {
    if (!hs_fmu_has_variable(m, HS_FMU_VR_IN + (unsigned)i)) continue; /* no valve 2 */
    ++nvar;
    char nm[8], desc[200];
    snprintf(nm, sizeof nm, "u%d", i + 1);
    const int volt = m->valve[i].p.coil_mode == HS_COIL_VOLTAGE;
    snprintf(desc, sizeof desc, "valve %d command (%s, saturated at +-%g), %s", i + 1,
             volt ? "coil voltage" : "coil current", m->valve[i].command_max,
             loop ? "from the controller inside: the command held over the last step"
                  : "held over a step");
    scalar(f, nm, HS_FMU_VR_IN + (unsigned)i, loop ? "output" : "input", "continuous",
           loop ? "calculated" : NULL, desc, "Real", volt ? "V" : "A", loop ? NULL : "0");
  }
  const int nout = loop ? nvar : nplant; /* ModelStructure's outputs: indices 1..nout */
  for (int i = 0; variant == HS_LOOP_REFERENCES && i < 4; ++i, ++nvar) {
    const hs_fmu_signal *r = &hs_fmu_references()[i];
    char start[32];
    snprintf(start, sizeof start, "%.17g", i < 2 ? p->initial_theta[i] : 0.0);
    scalar(f, r->name, HS_FMU_VR_REF + (unsigned)i, "input", "continuous", NULL, r->description,
           "Real", r->unit, start);
  }
  for (int i = 0; i < 2; ++i, ++nvar) {
    const hs_fmu_signal *r = &hs_fmu_forces()[i];
    scalar(f, r->name, HS_FMU_VR_FEXT + (unsigned)i, "input", "continuous", NULL,
           r->description, "Real", r->unit, "0");
  }
  const int first_param = nvar + 1;
  if (!(variant == HS_LOOP_SCENARIO && p->initial_from_traj))
    for (int i = 0; i < 2; ++i, ++nvar) {
      char nm[32], start[32];
      snprintf(nm, sizeof nm, "initial.theta_rad[%d]", i + 1);
      snprintf(start, sizeof start, "%.17g", p->initial_theta[i]);
      scalar(f, nm, HS_FMU_VR_INIT + (unsigned)i, "parameter", "fixed", "exact",
             i ? "joint 2 angle at the start, the plant at rest"
               : "joint 1 angle at the start, the plant at rest",
             "Real", "rad", start);
    }
  for (int i = 0; i < hs_param_count(); ++i) {
    const hs_param_info *info = hs_param_at(i);
    const int kind = kinds[i];
    if (!kind) continue;
    char start[64], ubuf[32];
    format_value(p, info, kind, start, sizeof start);
    scalar(f, info->key, HS_FMU_VR_PARAM + (unsigned)i, "parameter", "fixed", "exact", info->doc,
           kind == 'R' ? "Real" : kind == 'I' ? "Integer" : "Boolean",
           resolve_unit(info->unit, info->key, m, ubuf, sizeof ubuf), start);
    ++nvar;
  }
  /* Outputs: no direct feedthrough. Over a step the inputs are held and the outputs at its
   * end are functions of the state alone; u1, u2 of a loop are the command held over the
   * step just taken, sampled before the inputs set now can act: dependencies="" (standard
   * section 2.2.8). At initialization the plant rests at its start angles: its outputs
   * depend on the parameters (every one may), on no input; u1, u2 start at 0. */
  fputs("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n", f);
  for (int k = 0; k < nout; ++k)
    fprintf(f, "      <Unknown index=\"%d\" dependencies=\"\"/>\n", k + 1);
  fputs("    </Outputs>\n    <InitialUnknowns>\n", f);
  for (int k = 0; k < nout; ++k) {
    fprintf(f, "      <Unknown index=\"%d\" dependencies=\"", k + 1);
    for (int j = first_param; k < nplant && j <= nvar; ++j)
      fprintf(f, j > first_param ? " %d" : "%d", j);
    fputs("\"/>\n", f);
  }
  fputs("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n", f);
}

/* resources/scenario.txt: the GUID, the variant, then every key of the scenario as --set
 * takes it. */
static void write_resources(FILE *f, const hs_experiment_params *p, const char *guid,
                            hs_loop_inputs variant) {
  fprintf(f, "# guid %s\n# the scenario fixed at export: key=value as hscara run --set takes "
             "them\n# inputs %s\n", guid, hs_loop_inputs_name(variant));
  for (int i = 0; i < hs_param_count(); ++i) {
    const hs_param_info *info = hs_param_at(i);
    if (hs_param_is_unset(p, info)) continue;
    char buf[2048];
    hs_param_format(p, info, buf, sizeof buf);
    fprintf(f, "%s=%s\n", info->key, buf);
  }
}

/* sources/buildDescription.xml (the FMI 3.0 build description, which FMI 2.0.4 adopted
 * for source FMUs): one configuration, every .c file of sources/, libm. */
static void write_build_description(FILE *f, const char *id, const source_list *src) {
  fprintf(f, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<fmiBuildDescription fmiVersion=\"3.0\">\n"
             "  <BuildConfiguration modelIdentifier=\"%s\" description=\"C11, any compiler: "
             "cc -shared -fPIC sources/*.c -lm (no include path, no definition)\">\n"
             "    <SourceFileSet language=\"C11\">\n", id);
  write_c_files(f, "SourceFile", src);
  fputs("    </SourceFileSet>\n    <Library name=\"m\"/>\n  </BuildConfiguration>\n"
        "</fmiBuildDescription>\n", f);
}

static void write_documentation(FILE *f, const char *id, hs_loop_inputs variant) {
  fprintf(f, "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>%s</title></head>"
             "<body><h1>%s</h1><p>hscara's electro-hydraulic SCARA (servo valves, vane "
             "actuators, arm, twisting column) for FMI 2.0 co-simulation. Inputs: %s; "
             "f_ext_x, f_ext_y (N): a force on the end effector, optional. Outputs: joint "
             "angles and speeds, chamber pressures (gauge), torques, twist, end-effector "
             "position, spool positions%s. fmi2DoStep integrates with hscara's own run loop at "
             "solver.dt_s; the communication step must be a whole multiple of it%s. The "
             "parameters are the scenario's keys; resources/scenario.txt holds the scenario "
             "fixed at export; sources/ builds the library with cc -shared -fPIC sources/*.c "
             "-lm.</p></body></html>\n",
          id, id, variant_text(variant), variant == HS_LOOP_VALVES ? "" : ", the valve commands",
          variant == HS_LOOP_VALVES ? "" : " and of the controller's sample period");
}
/* A member from the build (the library, a source file), whole, into memory: a regular
 * file of at most 256 MiB (a FIFO or a device given as --library is refused, not waited
 * on). what names it in the message. */
#define HS_FMU_LIBRARY_MAX ((size_t)256 << 20)
static int read_member(const char *path, const char *what, char **data, size_t *n,
                       hs_error *err) {
  *data = NULL;
  *n = 0;
  int fd = open(path, O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
  if (fd < 0)
    return hs_error_set(err, HS_EIO, "%s: cannot read the FMU's %s: %s", path, what,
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
    return hs_error_set(err, HS_EIO, "%s: cannot read the FMU's %s: %s", path, what, bad);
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
  if (!hs_zip_load(err)) {
    for (int k = 0; k < n; ++k) free(m[k].data);
    return HS_EIO;
  }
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

static void free_sources(source_list *s) {
  for (int k = 0; k < s->n; ++k) free(s->name[k]);
  free(s->name);
  s->name = NULL;
  s->n = 0;
}

/* FILES.txt of the sources folder: one relative name a line (letters, digits, '_', '-',
 * '.', one '/' at most, no "..": the build wrote it), at most 512 of them. */
static int read_sources(const char *dir, source_list *s, hs_error *err) {
  char path[4200];
  snprintf(path, sizeof path, "%s/FILES.txt", dir);
  char *text = NULL;
  size_t len = 0;
  int rc = read_member(path, "list of sources", &text, &len, err);
  if (rc) return rc;
  text[len] = '\0';
  s->name = calloc(512, sizeof *s->name);
  if (!s->name) {
    free(text);
    return hs_error_set(err, HS_ENOMEM, "fmu: out of memory");
  }
  int line = 0;
  for (char *p = text, *nl; *p && !rc; p = nl ? nl + 1 : p + strlen(p)) {
    nl = strchr(p, '\n');
    if (nl) *nl = '\0';
    ++line;
    if (!*p) continue;
    int ok = strlen(p) < 100 && !strstr(p, "..") && p[0] != '/' && s->n < 512;
    for (const char *q = p; ok && *q; ++q)
      ok = (*q >= 'a' && *q <= 'z') || (*q >= 'A' && *q <= 'Z') || (*q >= '0' && *q <= '9') ||
           *q == '_' || *q == '-' || *q == '.' || *q == '/';
    if (!ok) rc = hs_error_set(err, HS_EINVAL, "%s:%d: '%.60s': not a source file name", path,
                               line, p);
    else if (!(s->name[s->n++] = strdup(p))) rc = hs_error_set(err, HS_ENOMEM, "fmu: out of memory");
  }
  free(text);
  if (rc) free_sources(s);
  return rc;
}

int hs_fmu_export(const char *out_path, const hs_experiment_params *p_in, const char *name,
                  hs_loop_inputs variant, const hs_fmu_files *files, const char *generator,
                  hs_error *err) {
  if (variant != HS_LOOP_VALVES && variant != HS_LOOP_REFERENCES && variant != HS_LOOP_SCENARIO)
    return hs_error_set(err, HS_EINVAL, "fmu: inputs = %d: must be valves, references or none",
                        (int)variant);
  /* between communication points the FMU integrates with hscara's fixed-step run loop
   * at solver.dt_s (fmu.c): a variable-step method would not be the one it runs */
  const hs_sim_method meth = p_in->solver.method;
  if (meth != HS_METHOD_RK4 && meth != HS_METHOD_HEUN && meth != HS_METHOD_AB3 &&
      meth != HS_METHOD_AUTO) {
    char name_m[64] = "?";
    hs_param_format(p_in, hs_param_find("solver.method"), name_m, sizeof name_m);
    return hs_error_set(err, HS_EINVAL,
                        "solver.method = %s: an FMU steps with a fixed-step method at "
                        "solver.dt_s between its communication points; set solver.method to "
                        "auto, rk4, heun or ab3",
                        name_m);
  }
  /* the initial joint angles the run would start from, fixed as the FMU's parameters */
  hs_experiment *e = NULL;
  /* the plant alone (valves) carries no controller: whether the scenario's controller is
   * stable at its period is not this FMU's question, so only the variants that run one
   * are checked */
  int rc = hs_experiment_create_checked(p_in, variant != HS_LOOP_VALVES, &e, err);
  if (rc) return rc;
  hs_experiment_params p = *p_in;
  double q[3], qd[3];
  const hs_model *m = hs_experiment_model(e);
  hs_model_coords(m, hs_experiment_state(e), q, qd);
  /* the loop keeps starting from its trajectory in none, as hscara run does */
  if (variant != HS_LOOP_SCENARIO) p.initial_from_traj = 0;
  p.initial_theta[0] = q[1];
  p.initial_theta[1] = q[2];
  /* the variant's loop, as the FMU will build it: a scheme it cannot carry is refused
   * here, with the loop's message, not at the importer's initialization */
  hs_experiment_params lp;
  hs_fmu_loop_params(&p, variant, &lp);
  hs_loop *L = NULL;
  rc = hs_loop_create_ex(&lp, variant, HS_LOOP_FORCE_INPUT, &L, err);
  hs_loop_free(&L);
  if (rc) {
    hs_experiment_free(&e);
    return rc;
  }
  const char *id = hs_fmu_model_identifier(variant);
  source_list src = {NULL, 0};
  char *kinds = calloc((size_t)hs_param_count(), 1);
  if (!kinds) rc = hs_error_set(err, HS_ENOMEM, "fmu: out of memory");
  if (!rc) rc = hs_fmu_param_kinds(&p, variant, kinds);
  if (!rc && files->sources_dir) rc = read_sources(files->sources_dir, &src, err);

  char *text = NULL;
  size_t len = 0;
  FILE *mf = rc ? NULL : open_memstream(&text, &len);
  if (mf) {
    for (int i = 0; i < hs_param_count(); ++i) {
      if (hs_param_is_unset(&p, hs_param_at(i))) continue;
      char buf[2048];
      hs_param_format(&p, hs_param_at(i), buf, sizeof buf);
      fprintf(mf, "%s=%s\n", hs_param_at(i)->key, buf);
    }
    fprintf(mf, "%s\n%s\n", name, hs_loop_inputs_name(variant));
    fclose(mf);
  }
  char guid[40];
  make_guid(text ? text : name, guid);
  free(text);

  /* text members, the binaries, sources/: every one read or printed into memory first */
  enum { N_TEXT = 4 };
  const int ntext = files->sources_dir ? N_TEXT : N_TEXT - 1; /* buildDescription last */
  const int nmb = N_TEXT + 2 + src.n;
  member *mb = rc ? NULL : calloc((size_t)nmb, sizeof *mb);
  char (*names)[160] = rc ? NULL : calloc((size_t)nmb, sizeof *names);
  if (!rc && (!mb || !names)) rc = hs_error_set(err, HS_ENOMEM, "fmu: out of memory");
  int n = 0;
  if (!rc) {
    static const char *const text_names[N_TEXT] = {"modelDescription.xml", "resources/scenario.txt",
                                                   "documentation/index.html",
                                                   "sources/buildDescription.xml"};
    for (int k = 0; k < ntext; ++k, ++n) {
      snprintf(names[n], sizeof names[n], "%s", text_names[k]);
      mb[n].name = names[n];
      mb[n].mode = 0644;
      FILE *f = open_memstream(&mb[n].data, &mb[n].len);
      if (!f) continue; /* pack says: out of memory */
      if (k == 0) write_model_description(f, &p, name, guid, generator, m, variant, kinds, &src);
      else if (k == 1) write_resources(f, &p, guid, variant);
      else if (k == 2) write_documentation(f, id, variant);
      else write_build_description(f, id, &src);
      if (fclose(f) != 0) {
        free(mb[n].data);
        mb[n].data = NULL;
      }
    }
    snprintf(names[n], sizeof names[n], "binaries/linux64/%s.so", id);
    mb[n].name = names[n];
    mb[n].mode = 0755;
    rc = read_member(files->so_path, "library", &mb[n].data, &mb[n].len, err);
    ++n;
    if (!rc && files->dll_path) {
      snprintf(names[n], sizeof names[n], "binaries/win64/%s.dll", id);
      mb[n].name = names[n];
      mb[n].mode = 0755;
      rc = read_member(files->dll_path, "win64 library", &mb[n].data, &mb[n].len, err);
      ++n;
    }
    for (int k = 0; k < src.n && !rc; ++k, ++n) {
      char path[4200];
      snprintf(path, sizeof path, "%s/%s", files->sources_dir, src.name[k]);
      snprintf(names[n], sizeof names[n], "sources/%s", src.name[k]);
      mb[n].name = names[n];
      mb[n].mode = 0644;
      rc = read_member(path, "source file", &mb[n].data, &mb[n].len, err);
    }
  }
  if (rc) {
    for (int k = 0; mb && k < n; ++k) free(mb[k].data);
  } else {
    rc = pack(out_path, mb, n, err);
  }
  free(mb);
  free(names);
  free(kinds);
  free_sources(&src);
  hs_experiment_free(&e);
  return rc;
}
