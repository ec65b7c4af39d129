/* A small FMI 2.0 co-simulation importer (fmu_drive.h). */
#if !defined(_WIN32)
#define _XOPEN_SOURCE 700 /* realpath */
#endif
#include "fmu_drive.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#if defined(_WIN32)
#include <windows.h>
#else
#include <dlfcn.h>
#include <limits.h>
#endif

/* ---- the FMI 2.0 types this importer uses (standard section 2.1.2) ---- */
typedef void *Comp;
typedef unsigned int VR;
typedef enum { ST_OK, ST_WARNING, ST_DISCARD, ST_ERROR, ST_FATAL, ST_PENDING } Status;
typedef void (*Logger)(void *, const char *, Status, const char *, const char *, ...);
typedef struct {
  Logger logger;
  void *(*alloc)(size_t, size_t);
  void (*release)(void *);
  void (*step_finished)(void *, Status);
  void *env;
} Callbacks;

typedef struct api {
  Comp (*instantiate)(const char *, int, const char *, const char *, const Callbacks *, int, int);
  void (*free_instance)(Comp);
  Status (*setup)(Comp, int, double, double, int, double);
  Status (*enter_init)(Comp);
  Status (*exit_init)(Comp);
  Status (*terminate)(Comp);
  Status (*get_real)(Comp, const VR *, size_t, double *);
  Status (*set_real)(Comp, const VR *, size_t, const double *);
  Status (*get_integer)(Comp, const VR *, size_t, int *);
  Status (*get_boolean)(Comp, const VR *, size_t, int *);
  Status (*do_step)(Comp, double, double, int);
} api;

static char g_last_log[768]; /* fits in a result message with its context */

static void logger(void *env, const char *name, Status st, const char *cat, const char *fmt, ...) {
  (void)env;
  (void)name;
  (void)st;
  (void)cat;
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(g_last_log, sizeof g_last_log, fmt, ap);
  va_end(ap);
}

/* ---- modelDescription.xml: the few attributes an importer needs ---- */
typedef struct var {
  char name[96];
  VR vr;
  char causality[24];
  char type; /* 'R', 'I', 'B' */
  int has_start;
  char start[64];
  int col; /* the record's column of the same name, -1 none */
} var;

/* attribute name="..." of the element starting at e and ending before end */
static int attr(const char *e, const char *end, const char *name, char *out, size_t n) {
  char pat[48];
  snprintf(pat, sizeof pat, " %s=\"", name);
  const char *p = strstr(e, pat);
  if (!p || p >= end) return 0;
  p += strlen(pat);
  const char *q = strchr(p, '"');
  if (!q || q >= end || (size_t)(q - p) >= n) return 0;
  memcpy(out, p, (size_t)(q - p));
  out[q - p] = '\0';
  return 1;
}

static char *slurp(const char *path) {
  FILE *f = fopen(path, "rb");
  if (!f) return NULL;
  size_t cap = 1 << 16, n = 0;
  char *s = malloc(cap);
  size_t k;
  while (s && (k = fread(s + n, 1, cap - n - 1, f)) > 0) {
    n += k;
    if (n + 1 == cap) {
      char *t = realloc(s, cap *= 2);
      if (!t) {
        free(s);
        s = NULL;
      } else {
        s = t;
      }
    }
  }
  fclose(f);
  if (s) s[n] = '\0';
  return s;
}

/* ---- the record: hscara run's CSV ('#' lines, a header, rows of numbers) ---- */
typedef struct record {
  int ncol;
  long nrow;
  char **names;
  double *data; /* nrow x ncol */
} record;

static void record_free(record *r) {
  for (int j = 0; j < r->ncol; ++j) free(r->names[j]);
  free(r->names);
  free(r->data);
}

static int record_read(const char *path, record *r, char *msg, size_t mn) {
  memset(r, 0, sizeof *r);
  char *s = slurp(path);
  if (!s) {
    snprintf(msg, mn, "%s: cannot read the record", path);
    return 2;
  }
  char *p = s;
  while (*p == '#') p = strchr(p, '\n') ? strchr(p, '\n') + 1 : p + strlen(p);
  char *eol = strchr(p, '\n');
  if (!eol) {
    free(s);
    snprintf(msg, mn, "%s: no header", path);
    return 2;
  }
  *eol = '\0';
  for (char *q = p; q; q = strchr(q, ',') ? strchr(q, ',') + 1 : NULL) ++r->ncol;
  r->names = calloc((size_t)r->ncol, sizeof *r->names);
  int j = 0;
  for (char *q = p; q && r->names; ++j) {
    char *c = strchr(q, ',');
    size_t len = c ? (size_t)(c - q) : strlen(q);
    if (len && q[len - 1] == '\r') --len;
    r->names[j] = malloc(len + 1);
    if (r->names[j]) {
      memcpy(r->names[j], q, len);
      r->names[j][len] = '\0';
    }
    q = c ? c + 1 : NULL;
  }
  long cap = 1024;
  r->data = malloc(sizeof(double) * (size_t)cap * (size_t)r->ncol);
  for (p = eol + 1; *p && r->data;) {
    if (r->nrow == cap) {
      double *t = realloc(r->data, sizeof(double) * (size_t)(cap *= 2) * (size_t)r->ncol);
      if (!t) break;
      r->data = t;
    }
    double *row = r->data + r->nrow * r->ncol;
    for (j = 0; j < r->ncol; ++j) {
      char *end;
      row[j] = strtod(p, &end);
      if (end == p) {
        free(s);
        snprintf(msg, mn, "%s: row %ld column %d is not a number", path, r->nrow + 1, j + 1);
        return 2;
      }
      p = *end == ',' ? end + 1 : end;
    }
    while (*p == '\r' || *p == '\n') ++p;
    ++r->nrow;
  }
  free(s);
  if (!r->data || r->nrow < 2) {
    snprintf(msg, mn, "%s: fewer than two rows", path);
    return 2;
  }
  return 0;
}

/* ---- the platform's loader ---- */
#if defined(_WIN32)
typedef HMODULE lib_t;
static lib_t lib_open(const char *path) { return LoadLibraryA(path); }
static void *lib_sym(lib_t h, const char *name) {
  FARPROC f = GetProcAddress(h, name);
  void *p;
  memcpy(&p, &f, sizeof p);
  return p;
}
static void lib_close(lib_t h) { FreeLibrary(h); }
#define PLATFORM "win64"
#define LIBEXT ".dll"
#else
typedef void *lib_t;
static lib_t lib_open(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *lib_sym(lib_t h, const char *name) { return dlsym(h, name); }
static void lib_close(lib_t h) { dlclose(h); }
#define PLATFORM "linux64"
#define LIBEXT ".so"
#endif

/* file:///abs/path/resources (on Windows file:///C:/abs/path/resources) */
static int resource_uri(const char *dir, char *out, size_t n) {
  char abs[4096];
#if defined(_WIN32)
  if (!_fullpath(abs, dir, sizeof abs)) return -1;
  for (char *c = abs; *c; ++c)
    if (*c == '\\') *c = '/';
  return snprintf(out, n, "file:///%s/resources", abs) >= (int)n ? -1 : 0;
#else
  char buf[PATH_MAX];
  if (!realpath(dir, buf)) return -1;
  snprintf(abs, sizeof abs, "%s", buf);
  return snprintf(out, n, "file://%s/resources", abs) >= (int)n ? -1 : 0;
#endif
}

static int load_api(lib_t h, api *F, char *msg, size_t mn) {
  struct {
    const char *name;
    void **slot;
  } t[] = {{"fmi2Instantiate", (void **)&F->instantiate},
           {"fmi2FreeInstance", (void **)&F->free_instance},
           {"fmi2SetupExperiment", (void **)&F->setup},
           {"fmi2EnterInitializationMode", (void **)&F->enter_init},
           {"fmi2ExitInitializationMode", (void **)&F->exit_init},
           {"fmi2Terminate", (void **)&F->terminate},
           {"fmi2GetReal", (void **)&F->get_real},
           {"fmi2SetReal", (void **)&F->set_real},
           {"fmi2GetInteger", (void **)&F->get_integer},
           {"fmi2GetBoolean", (void **)&F->get_boolean},
           {"fmi2DoStep", (void **)&F->do_step}};
  for (size_t k = 0; k < sizeof t / sizeof t[0]; ++k) {
    void *p = lib_sym(h, t[k].name);
    if (!p) {
      snprintf(msg, mn, "the FMU's binary has no %s", t[k].name);
      return 2;
    }
    memcpy(t[k].slot, &p, sizeof p);
  }
  return 0;
}

static int is_held(const var *v) {
  return !strcmp(v->causality, "output") && (!strcmp(v->name, "u1") || !strcmp(v->name, "u2"));
}

int fmu_drive(const char *fmu_dir, const char *lib, const char *record_path, double tol,
              long max_rows, fmu_drive_result *res) {
  memset(res, 0, sizeof *res);
  char path[4200], id[128] = "", guid[128] = "", uri[4200];
  snprintf(path, sizeof path, "%s/modelDescription.xml", fmu_dir);
  char *md = slurp(path);
  if (!md) {
    snprintf(res->msg, sizeof res->msg, "%.900s: cannot read", path);
    return 2;
  }
  const char *root = strstr(md, "<fmiModelDescription");
  const char *cs = strstr(md, "<CoSimulation");
  if (!root || !cs || !attr(root, strchr(root, '>'), "guid", guid, sizeof guid) ||
      !attr(cs, strchr(cs, '>'), "modelIdentifier", id, sizeof id)) {
    free(md);
    snprintf(res->msg, sizeof res->msg, "%.900s: no guid or CoSimulation modelIdentifier", path);
    return 2;
  }
  int nv = 0;
  for (const char *e = strstr(md, "<ScalarVariable "); e; e = strstr(e + 1, "<ScalarVariable ")) ++nv;
  var *v = calloc((size_t)nv + 1, sizeof *v);
  int k = 0;
  for (const char *e = strstr(md, "<ScalarVariable "); e && v; e = strstr(e + 1, "<ScalarVariable "), ++k) {
    const char *tag_end = strchr(e, '>'), *close = strstr(e, "</ScalarVariable>");
    char vr[32] = "";
    attr(e, tag_end, "name", v[k].name, sizeof v[k].name);
    attr(e, tag_end, "valueReference", vr, sizeof vr);
    v[k].vr = (VR)strtoul(vr, NULL, 10);
    snprintf(v[k].causality, sizeof v[k].causality, "local");
    attr(e, tag_end, "causality", v[k].causality, sizeof v[k].causality);
    const char *te = strchr(tag_end, '<');
    v[k].type = te && !strncmp(te, "<Real", 5) ? 'R' : te && !strncmp(te, "<Integer", 8) ? 'I' : 'B';
    v[k].has_start = close && attr(te, close, "start", v[k].start, sizeof v[k].start);
    v[k].col = -1;
  }
  free(md);
  record rec;
  int rc = v ? record_read(record_path, &rec, res->msg, sizeof res->msg) : 2;
  if (rc) {
    free(v);
    return rc;
  }
  for (k = 0; k < nv; ++k)
    for (int j = 0; j < rec.ncol; ++j)
      if (rec.names[j] && !strcmp(rec.names[j], v[k].name)) v[k].col = j;
  char libpath[4200];
  if (lib) snprintf(libpath, sizeof libpath, "%s", lib);
  else snprintf(libpath, sizeof libpath, "%s/binaries/" PLATFORM "/%s" LIBEXT, fmu_dir, id);
  lib_t h = lib_open(libpath);
  api F;
  Comp c = NULL;
  double *scale = calloc((size_t)rec.ncol, sizeof *scale);
  if (!h) {
    snprintf(res->msg, sizeof res->msg, "%.900s: cannot load", libpath);
    rc = 2;
  } else {
    rc = load_api(h, &F, res->msg, sizeof res->msg);
  }
  static const Callbacks cb = {logger, calloc, free, NULL, NULL};
  if (!rc && resource_uri(fmu_dir, uri, sizeof uri)) {
    snprintf(res->msg, sizeof res->msg, "%s: no absolute path", fmu_dir);
    rc = 2;
  }
  if (!rc && !(c = F.instantiate("drive", 1 /* fmi2CoSimulation */, guid, uri, &cb, 0, 0))) {
    snprintf(res->msg, sizeof res->msg, "fmi2Instantiate: %s", g_last_log);
    rc = 2;
  }
  /* every declared start value of an input or a parameter reads back as declared */
  for (k = 0; !rc && k < nv; ++k) {
    if (!v[k].has_start) continue;
    int ok = 1;
    char got[64];
    if (v[k].type == 'R') {
      double x = 0.0;
      ok = F.get_real(c, &v[k].vr, 1, &x) == ST_OK && x == strtod(v[k].start, NULL);
      snprintf(got, sizeof got, "%.17g", x);
    } else if (v[k].type == 'I') {
      int x = 0;
      ok = F.get_integer(c, &v[k].vr, 1, &x) == ST_OK && x == atoi(v[k].start);
      snprintf(got, sizeof got, "%d", x);
    } else {
      int x = 0;
      ok = F.get_boolean(c, &v[k].vr, 1, &x) == ST_OK && (x != 0) == !strcmp(v[k].start, "true");
      snprintf(got, sizeof got, "%s", x ? "true" : "false");
    }
    if (!ok) {
      snprintf(res->msg, sizeof res->msg, "%s: declared start %s, reads %s", v[k].name,
               v[k].start, got);
      rc = 1;
    }
    ++res->starts_checked;
  }
  const double t0 = rec.data[0];
  if (!rc && (F.setup(c, 0, 0.0, t0, 0, 0.0) != ST_OK || F.enter_init(c) != ST_OK ||
              F.exit_init(c) != ST_OK)) {
    snprintf(res->msg, sizeof res->msg, "initialization: %s", g_last_log);
    rc = 2;
  }
  for (int j = 0; !rc && scale && j < rec.ncol; ++j) {
    scale[j] = 0.0;
    for (long i = 0; i < rec.nrow; ++i) scale[j] = fmax(scale[j], fabs(rec.data[i * rec.ncol + j]));
  }
  for (k = 0; k < nv; ++k) {
    if (v[k].col < 0) continue;
    res->inputs_driven += !strcmp(v[k].causality, "input");
    res->outputs_compared += !strcmp(v[k].causality, "output");
  }
  const long nrow = max_rows > 0 && max_rows < rec.nrow ? max_rows : rec.nrow;
  for (long i = 0; !rc && i < nrow; ++i) {
    const double *row = rec.data + i * rec.ncol;
    /* the outputs at row i: the states (and u1, u2 of a loop, held since row i - 1) */
    for (k = 0; k < nv && !rc; ++k) {
      if (v[k].col < 0 || strcmp(v[k].causality, "output") || v[k].type != 'R') continue;
      if (is_held(&v[k]) && i == 0) continue;
      const double want = is_held(&v[k]) ? (row - rec.ncol)[v[k].col] : row[v[k].col];
      double got = 0.0;
      if (F.get_real(c, &v[k].vr, 1, &got) != ST_OK) {
        snprintf(res->msg, sizeof res->msg, "fmi2GetReal %s: %s", v[k].name, g_last_log);
        rc = 2;
        break;
      }
      const double s = scale[v[k].col] > 0.0 ? scale[v[k].col] : 1e-300;
      const double dev = fabs(got - want) / s;
      if (dev > res->worst) {
        res->worst = dev;
        snprintf(res->worst_what, sizeof res->worst_what, "%s at t = %.17g s: FMU %.17g, record "
                 "%.17g (scale %g)", v[k].name, row[0], got, want, s);
      }
      if (!(dev <= tol)) {
        snprintf(res->msg, sizeof res->msg, "%s", res->worst_what);
        rc = 1;
      }
    }
    res->rows = i + 1;
    if (rc || i + 1 == nrow) break;
    for (k = 0; k < nv && !rc; ++k) {
      if (v[k].col < 0 || strcmp(v[k].causality, "input") || v[k].type != 'R') continue;
      if (F.set_real(c, &v[k].vr, 1, &row[v[k].col]) != ST_OK) {
        snprintf(res->msg, sizeof res->msg, "fmi2SetReal %s: %s", v[k].name, g_last_log);
        rc = 2;
      }
    }
    const double t1 = row[rec.ncol];
    if (!rc && F.do_step(c, row[0], t1 - row[0], 1) != ST_OK) {
      snprintf(res->msg, sizeof res->msg, "fmi2DoStep at t = %.17g s: %s", row[0], g_last_log);
      rc = 2;
    }
  }
  if (c) {
    F.terminate(c);
    F.free_instance(c);
  }
  if (h) lib_close(h);
  free(scale);
  free(v);
  record_free(&rec);
  return rc;
}

#ifdef FMU_DRIVE_MAIN
/* fmu_drive FMU_DIR RECORD.csv TOL [LIB]: prints the result, exits as fmu_drive returns. */
int main(int argc, char **argv) {
  if (argc < 4) {
    fprintf(stderr, "usage: fmu_drive FMU_DIR RECORD.csv TOL [LIB]\n");
    return 2;
  }
  fmu_drive_result r;
  const int rc = fmu_drive(argv[1], argc > 4 ? argv[4] : NULL, argv[2], strtod(argv[3], NULL), 0, &r);
  printf("rows %ld inputs %d outputs %d starts %d worst %.3g (%s)\n", r.rows, r.inputs_driven,
         r.outputs_compared, r.starts_checked, r.worst, r.worst_what);
  if (rc) printf("fmu_drive: %s\n", r.msg);
  return rc;
}
#endif
