/* The three FMU variants against hscara run, through an independent importer.
 *
 * For line-full (the paper's line on the 50-segment column, LQG twist damping, a camera
 * with frame rate, latency and noise), deboning (the conveyor cycle, here with a 50 N
 * cut) and rig-p2 (the test rig's square wave): `hscara run` writes the record at every
 * controller sample (every RK4 step), `hscara fmu` exports the same scenario as each
 * variant, and tests/fmu_drive.c (a small FMI 2.0 co-simulation importer written from
 * the standard, sharing no code with the FMU) unpacks nothing itself but loads the
 * unpacked binary, checks that every declared start value reads back, and drives it from
 * the record:
 *   valves      u1, u2 of each row in, held over the step;
 *   references  theta1_ref, theta2_ref of each row in (their rates stay at the declared
 *               start 0: these scenarios have no velocity feed-forward);
 *   none        nothing in (f_ext_x, f_ext_y stay at their start 0).
 * After every step every output (and u1, u2 of the loops) equals the record's next row
 * within 1e-9 of that signal's scale (its largest magnitude in the record). The motion
 * controller plans from the scenario's trajectory and cannot run on references from
 * outside (hscara fmu refuses it, checked here): the references variant of line-full and
 * deboning is compared with their runs without it (no twist damping, no feed-forward).
 *
 * Also: each variant has its own modelIdentifier (the binary's name), units on every
 * variable, the references' declared start values act (an importer that never sets
 * them holds the arm where it starts), and every parameter each variant lists can be
 * set and initialises, and none changes the states of the plant or is a layout key; and
 * the source FMU (sources/ and buildDescription.xml) builds with cc alone and matches; and
 * the win64 DLL, under wine64 with the importer cross-compiled, matches too. */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "fmu/fmi2.h"
#include "fmu_drive.h"
#include "testutil.h"

static char g_bin[2048];
static char g_dir[64];

#define COMMON "--set solver.duration_s=0.25 --set solver.output_interval_s=1e-5"

typedef struct scen_def {
  const char *name;
  const char *sets;       /* for the run and every variant */
  const char *no_motion;  /* the references variant's: the motion controller off */
} scen_def;

#define NO_MOTION "--set control.damping.enabled=false --set control.ff.joint1_gain=0 " \
                  "--set control.ff.joint2_gain=0"
static const scen_def k_scen[] = {
    {"line-full", COMMON, NO_MOTION},
    {"deboning", COMMON " --set traj.cycle.cut_force_N=50", NO_MOTION},
    {"rig-p2", COMMON, ""},
};
static const char *const k_variant[3] = {"valves", "references", "none"};
static const char *const k_id[3] = {"hscara_plant", "hscara_controlled", "hscara_loop"};

static int run(const char *cmd) {
  int st = system(cmd);
  return st != -1 && WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

/* The record the variant v of s is compared with: the run (S-full.csv), or for the
 * references variant of a scenario with the motion controller the run without it
 * (S-plain.csv). */
static const char *record_kind(const scen_def *s, int v) {
  return v == 1 && s->no_motion[0] ? "plain" : "full";
}

/* The records of scenario s (records 0: none; 1: the one(s) its variants are compared
 * with), and its FMU variants in mask (bit v) unpacked in g_dir/S-V/. */
static int prepare(const scen_def *s, int records, unsigned mask) {
  char cmd[4096];
  snprintf(cmd, sizeof cmd, "cd '%s' && '%s' run %s %s -q -o . --name %s-full >>log.txt 2>&1",
           g_dir, g_bin, s->name, s->sets, s->name);
  if (records && run(cmd)) return -1;
  if (records && s->no_motion[0] && (mask & 2u)) {
    snprintf(cmd, sizeof cmd, "cd '%s' && '%s' run %s %s %s -q -o . --name %s-plain >>log.txt "
             "2>&1", g_dir, g_bin, s->name, s->sets, s->no_motion, s->name);
    if (run(cmd)) return -1;
  }
  for (int v = 0; v < 3; ++v) {
    if (!(mask & (1u << v))) continue;
    const char *extra = v == 1 ? s->no_motion : "";
    snprintf(cmd, sizeof cmd,
             "cd '%s' && '%s' fmu %s %s %s --inputs %s -q -o %s-%s.fmu >>log.txt 2>&1 && "
             "mkdir %s-%s && cd %s-%s && unzip -q ../%s-%s.fmu",
             g_dir, g_bin, s->name, s->sets, extra, k_variant[v], s->name, k_variant[v],
             s->name, k_variant[v], s->name, k_variant[v], s->name, k_variant[v]);
    if (run(cmd)) return -1;
  }
  return 0;
}

static void equal_to_run(const scen_def *s) {
  for (int v = 0; v < 3; ++v) {
    char dir[256], rec[256];
    snprintf(dir, sizeof dir, "%s/%s-%s", g_dir, s->name, k_variant[v]);
    snprintf(rec, sizeof rec, "%s/%s-%s.csv", g_dir, s->name, record_kind(s, v));
    fmu_drive_result r;
    const clock_t c0 = clock();
    const int rc = fmu_drive(dir, NULL, rec, 1e-9, 0, &r);
    printf("%s --inputs %s: %ld rows, %d inputs driven, %d outputs compared, %d start values "
           "read back, worst %.2g of scale (%s), %.2f s\n", s->name, k_variant[v], r.rows,
           r.inputs_driven, r.outputs_compared, r.starts_checked, r.worst, r.worst_what,
           (double)(clock() - c0) / CLOCKS_PER_SEC);
    if (rc) fprintf(stderr, "%s --inputs %s: %s\n", s->name, k_variant[v], r.msg);
    assert_int_equal(rc, 0);
    assert_int_equal(r.rows, 25001);                /* 0.25 s at 1e-5 s */
    /* the rig as built has one joint (plant.arm.joints = 1): valve 1 only, and no
     * chambers, torque or spool of joint 2 (one_joint_lists_its_valve) */
    const int valves = strcmp(s->name, "rig-p2") == 0 ? 1 : 2;
    assert_int_equal(r.inputs_driven, v == 2 ? 0 : v == 1 ? 2 : valves);
    assert_int_equal(r.outputs_compared, (valves == 1 ? 12 : 16) + (v ? valves : 0));
    assert_true(r.starts_checked > 50);
  }
}

static void line_full_equal(void **state) {
  (void)state;
  equal_to_run(&k_scen[0]);
}
static void deboning_equal(void **state) {
  (void)state;
  equal_to_run(&k_scen[1]);
}
static void rig_p2_equal(void **state) {
  (void)state;
  equal_to_run(&k_scen[2]);
}

/* The motion controller on references from outside: refused at export, naming it. */
static void references_refuse_motion(void **state) {
  (void)state;
  char cmd[4096], path[256];
  snprintf(cmd, sizeof cmd, "cd '%s' && '%s' fmu line-full --inputs references -o refused.fmu "
           ">refused.txt 2>&1", g_dir, g_bin);
  assert_int_equal(run(cmd), 2);
  snprintf(path, sizeof path, "%s/refused.txt", g_dir);
  char *s = hs_test_slurp(path);
  assert_non_null(s);
  assert_non_null(strstr(s, "control.damping.enabled"));
  free(s);
  snprintf(path, sizeof path, "%s/refused.fmu", g_dir);
  assert_int_equal(access(path, F_OK), -1); /* no FMU left behind */
}

/* The plant alone (valves) has no controller in it: a scenario whose controller is
 * unstable at its period (line-full's twist LQG with joint 1's PD put back at paper 000's
 * gains, at 2 ms: a multiplier outside the unit circle at ~66 Hz) still exports its plant,
 * while the variant that runs that controller (none) is refused naming the period. */
#define UNSTABLE_2MS "--set control.sample_period_s=2e-3 --set control.joint1.kp=18 " \
                     "--set control.joint1.td_s=0.042"
static void plant_ignores_controller_period(void **state) {
  (void)state;
  char cmd[4096], path[256];
  snprintf(cmd, sizeof cmd, "cd '%s' && '%s' fmu line-full --inputs valves " UNSTABLE_2MS
           " -q -o plant2ms.fmu >plant2ms.txt 2>&1", g_dir, g_bin);
  assert_int_equal(run(cmd), 0);
  snprintf(path, sizeof path, "%s/plant2ms.fmu", g_dir);
  assert_int_equal(access(path, F_OK), 0);
  snprintf(cmd, sizeof cmd, "cd '%s' && '%s' fmu line-full --inputs none " UNSTABLE_2MS
           " -q -o loop2ms.fmu >loop2ms.txt 2>&1", g_dir, g_bin);
  assert_int_equal(run(cmd), 2);
  snprintf(path, sizeof path, "%s/loop2ms.txt", g_dir);
  char *s = hs_test_slurp(path);
  assert_non_null(s);
  assert_non_null(strstr(s, "control.sample_period_s"));
  free(s);
  snprintf(path, sizeof path, "%s/loop2ms.fmu", g_dir);
  assert_int_equal(access(path, F_OK), -1);
}

/* ------------------------------------------------------------ the model descriptions */

static char *model_description(const char *scen, int v) {
  char path[256];
  snprintf(path, sizeof path, "%s/%s-%s/modelDescription.xml", g_dir, scen, k_variant[v]);
  char *s = hs_test_slurp(path);
  assert_non_null(s);
  return s;
}

static int attr(const char *e, const char *end, const char *name, char *out, size_t n) {
  char pat[64];
  snprintf(pat, sizeof pat, " %s=\"", name);
  const char *p = strstr(e, pat);
  if (!p || p > end) return 0;
  p += strlen(pat);
  const char *q = strchr(p, '"');
  snprintf(out, n, "%.*s", (int)(q - p), p);
  return 1;
}

/* Each variant its own modelIdentifier, the binary of that name, and no other. */
static void distinct_identifiers(void **state) {
  (void)state;
  for (int v = 0; v < 3; ++v) {
    char *s = model_description("rig-p2", v), id[64], path[512];
    const char *cs = strstr(s, "<CoSimulation");
    assert_true(attr(cs, strchr(cs, '>'), "modelIdentifier", id, sizeof id));
    assert_string_equal(id, k_id[v]);
    snprintf(path, sizeof path, "%s/rig-p2-%s/binaries/linux64/%s.so", g_dir, k_variant[v], id);
    assert_int_equal(access(path, R_OK), 0);
    for (int w = 0; w < 3; ++w) {
      snprintf(path, sizeof path, "%s/rig-p2-%s/binaries/linux64/%s.so", g_dir, k_variant[v], k_id[w]);
      assert_int_equal(access(path, F_OK) == 0, w == v);
    }
    free(s);
  }
}

/* The names of the ScalarVariables of a modelDescription in order (index 1.. as
 * ModelStructure counts them), with their causality; returns how many (at most max). */
typedef struct md_var {
  char name[96], causality[16];
  unsigned vr;
} md_var;
static int md_variables(const char *s, md_var *out, int max) {
  int n = 0;
  for (const char *e = strstr(s, "<ScalarVariable"); e && n < max;
       e = strstr(e + 1, "<ScalarVariable")) {
    const char *end = strchr(e, '>');
    char vr[32];
    assert_true(attr(e, end, "name", out[n].name, sizeof out[n].name));
    if (!attr(e, end, "causality", out[n].causality, sizeof out[n].causality))
      snprintf(out[n].causality, sizeof out[n].causality, "local");
    assert_true(attr(e, end, "valueReference", vr, sizeof vr));
    out[n].vr = (unsigned)strtoul(vr, NULL, 10);
    ++n;
  }
  return n;
}
static const md_var *md_find(const md_var *v, int n, const char *name) {
  for (int i = 0; i < n; ++i)
    if (strcmp(v[i].name, name) == 0) return &v[i];
  return NULL;
}

/* The valves and joints a modelDescription lists are the plant's: a plant with joint 2
 * held rigid (the rig as built, plant.arm.joints = 1) has valve 1 alone (no u2, input or
 * output), no chambers 2A, 2B, torque or spool of joint 2 (theta2, omega2 stay: the held
 * joint's angle places the end effector); the two-joint line-full lists both. And the
 * ModelStructure's Outputs are exactly the output variables, by their index. */
static void check_lists_valves(const char *scen, int joints) {
  static const char *const joint2[] = {"u2", "pa2", "pb2", "torque2", "spool2"};
  for (int v = 0; v < 3; ++v) {
    char *s = model_description(scen, v);
    md_var *mv = calloc(2000, sizeof *mv);
    assert_non_null(mv);
    const int n = md_variables(s, mv, 2000);
    const md_var *u1 = md_find(mv, n, "u1");
    assert_non_null(u1);
    assert_string_equal(u1->causality, v ? "output" : "input");
    for (size_t k = 0; k < sizeof joint2 / sizeof joint2[0]; ++k) {
      if ((md_find(mv, n, joint2[k]) != NULL) != (joints == 2))
        fprintf(stderr, "%s --inputs %s: %s %s\n", scen, k_variant[v], joint2[k],
                joints == 2 ? "missing" : "listed");
      assert_int_equal(md_find(mv, n, joint2[k]) != NULL, joints == 2);
    }
    assert_non_null(md_find(mv, n, "theta2"));
    assert_non_null(md_find(mv, n, "pa1"));
    int nout = 0;
    for (int i = 0; i < n; ++i) nout += strcmp(mv[i].causality, "output") == 0;
    assert_int_equal(nout, (joints == 2 ? 16 : 12) + (v ? joints : 0));
    const char *o = strstr(s, "<Outputs>"), *oe = strstr(s, "</Outputs>");
    assert_true(o && oe);
    int listed = 0;
    for (const char *u = strstr(o, "<Unknown"); u && u < oe; u = strstr(u + 1, "<Unknown")) {
      char idx[16];
      assert_true(attr(u, strchr(u, '>'), "index", idx, sizeof idx));
      const int i = atoi(idx);
      assert_true(i >= 1 && i <= n);
      assert_string_equal(mv[i - 1].causality, "output");
      ++listed;
    }
    assert_int_equal(listed, nout);
    free(mv);
    free(s);
  }
}
static void one_joint_lists_its_valve(void **state) {
  (void)state;
  check_lists_valves("rig-p2", 1);
}
static void two_joints_list_both_valves(void **state) {
  (void)state;
  check_lists_valves("line-full", 2);
}

/* Units, by the scenario's own convention that a key ends in its unit (docs/io.md):
 * every variable whose key ends in a unit carries exactly that unit, defined in
 * UnitDefinitions; every other Real or Integer variable carries a defined unit or is a
 * dimensionless quantity (a ratio, fraction, gain, exponent, count or seed: named by the
 * endings below). */
/* 1 if the key's last part ends in a unit ("_Pa", "_m3_s", "_N_m_s_rad", ...) */
static int has_unit_suffix(const char *name) {
  static const char *const base[] = {"_Pa", "_s", "_m", "_Hz", "_rad", "_N", "_kg", "_A", "_V",
                                     "_H", "_ohm", "_m2", "_m3", "_m4", "_m6", NULL};
  const size_t n = strlen(name);
  for (int k = 0; base[k]; ++k) {
    const size_t m = strlen(base[k]);
    if (n > m && strcmp(name + n - m, base[k]) == 0) return 1;
  }
  return 0;
}

/* a unit as a key writes it: "m^3/(s Pa)" -> "m3_s_Pa", "N m s/rad" -> "N_m_s_rad" */
static void key_form(const char *unit, char *out, size_t n) {
  size_t j = 0;
  for (const char *c = unit; *c && j + 1 < n; ++c) {
    if (*c == '^' || *c == '(' || *c == ')') continue;
    out[j++] = *c == ' ' || *c == '/' ? '_' : *c;
  }
  out[j] = '\0';
}

static int dimensionless(const char *name) {
  static const char *const ends[] = {
      "coeff", "fraction", "_index", "zeta", "underlap", "ratio", "_n", "_weight", "gain",
      "seed", "joints", "margin", ".damping", "vtol", "share", "count", "spool1", "spool2",
      "forgetting", NULL};
  for (int k = 0; ends[k]; ++k) {
    const size_t n = strlen(name), m = strlen(ends[k]);
    if (n >= m && strcmp(name + n - m, ends[k]) == 0) return 1;
  }
  return 0;
}

static void units_everywhere(void **state) {
  (void)state;
  for (int v = 0; v < 3; ++v) {
      char *s = model_description("rig-p2", v);
      const char *ud = strstr(s, "<UnitDefinitions>"), *ud_end = strstr(s, "</UnitDefinitions>");
      assert_true(ud && ud_end);
      int by_suffix = 0, hz = 0;
      for (const char *e = strstr(s, "<ScalarVariable "); e; e = strstr(e + 1, "<ScalarVariable ")) {
        const char *tag_end = strchr(e, '>'), *close = strstr(e, "</ScalarVariable>");
        char name[128], unit[64];
        attr(e, tag_end, "name", name, sizeof name);
        if (strncmp(tag_end + 1 + strspn(tag_end + 1, " \n"), "<Boolean", 8) == 0) continue;
        const int suffixed = has_unit_suffix(name);
        if (attr(tag_end, close, "unit", unit, sizeof unit)) {
          char def[96], kf[64], tail[80];
          snprintf(def, sizeof def, "<Unit name=\"%s\">", unit);
          const char *d = strstr(ud, def);
          assert_true(d && d < ud_end);
          hz += strcmp(unit, "Hz") == 0;
          key_form(unit, kf, sizeof kf);
          snprintf(tail, sizeof tail, "_%s", kf);
          const size_t n = strlen(name), m = strlen(tail);
          const int matches = n > m && strcmp(name + n - m, tail) == 0;
          if (suffixed && !matches) fprintf(stderr, "%s: unit '%s', not its key's\n", name, unit);
          assert_true(!suffixed || matches);
          by_suffix += matches;
        } else {
          if (suffixed || !dimensionless(name)) fprintf(stderr, "%s: no unit\n", name);
          assert_true(!suffixed && dimensionless(name));
        }
      }
      assert_true(by_suffix > 60);
      if (v != 0) assert_true(hz >= 1); /* the loops' Hz keys (the camera's frame rate) */
      free(s);
    }
}

/* ------------------------------------------------------------ the importer's own calls */

typedef struct fmu {
  void *so;
  fmi2Component (*instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String,
                               const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
  void (*free_instance)(fmi2Component);
  fmi2Status (*setup)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
  fmi2Status (*enter_init)(fmi2Component), (*exit_init)(fmi2Component);
  fmi2Status (*get_real)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
  fmi2Status (*set_real)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Real *);
  fmi2Status (*set_integer)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Integer *);
  fmi2Status (*set_boolean)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Boolean *);
  fmi2Status (*do_step)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
  char guid[64], uri[512];
} fmu;

static char g_log[2048];
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status st, fmi2String cat,
                   fmi2String fmt, ...) {
  (void)env;
  (void)name;
  (void)cat;
  (void)st;
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(g_log, sizeof g_log, fmt, ap);
  va_end(ap);
}
static const fmi2CallbackFunctions k_cb = {logger, calloc, free, NULL, NULL};

static void fmu_open(fmu *f, const char *scen, int v) {
  char path[512];
  snprintf(path, sizeof path, "%s/%s-%s/binaries/linux64/%s.so", g_dir, scen, k_variant[v], k_id[v]);
  f->so = dlopen(path, RTLD_NOW | RTLD_LOCAL);
  assert_non_null(f->so);
  *(void **)&f->instantiate = dlsym(f->so, "fmi2Instantiate");
  *(void **)&f->free_instance = dlsym(f->so, "fmi2FreeInstance");
  *(void **)&f->setup = dlsym(f->so, "fmi2SetupExperiment");
  *(void **)&f->enter_init = dlsym(f->so, "fmi2EnterInitializationMode");
  *(void **)&f->exit_init = dlsym(f->so, "fmi2ExitInitializationMode");
  *(void **)&f->get_real = dlsym(f->so, "fmi2GetReal");
  *(void **)&f->set_real = dlsym(f->so, "fmi2SetReal");
  *(void **)&f->set_integer = dlsym(f->so, "fmi2SetInteger");
  *(void **)&f->set_boolean = dlsym(f->so, "fmi2SetBoolean");
  *(void **)&f->do_step = dlsym(f->so, "fmi2DoStep");
  char *s = model_description(scen, v);
  const char *root = strstr(s, "<fmiModelDescription");
  assert_true(attr(root, strchr(root, '>'), "guid", f->guid, sizeof f->guid));
  free(s);
  snprintf(f->uri, sizeof f->uri, "file://%s/%s-%s/resources", g_dir, scen, k_variant[v]);
}

static fmi2Component fmu_new(fmu *f) {
  fmi2Component c = f->instantiate("t", fmi2CoSimulation, f->guid, f->uri, &k_cb, fmi2False, fmi2False);
  if (!c) fprintf(stderr, "fmi2Instantiate: %s\n", g_log);
  assert_non_null(c);
  assert_int_equal(f->setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0), fmi2OK);
  assert_int_equal(f->enter_init(c), fmi2OK);
  return c;
}

/* The references variant, its inputs never set: they hold their declared starts (the
 * start angles, rates 0), so the arm stays where it starts. The declared start is the
 * angle the run starts from, read from its record. */
static void reference_starts_hold_the_arm(void **state) {
  (void)state;
  fmu f;
  fmu_open(&f, "rig-p2", 1);
  fmi2Component c = fmu_new(&f);
  assert_int_equal(f.exit_init(c), fmi2OK);
  const fmi2ValueReference vth[2] = {1, 2}; /* theta1, theta2 */
  double th0[2], th[2];
  assert_int_equal(f.get_real(c, vth, 2, th0), fmi2OK);
  char path[256];
  snprintf(path, sizeof path, "%s/rig-p2-full.csv", g_dir);
  char *rec = hs_test_slurp(path);
  assert_non_null(rec);
  const char *row0 = strstr(rec, "\nt,");
  row0 = strchr(row0 + 1, '\n') + 1;
  double t, r1, r2;
  assert_int_equal(sscanf(row0, "%lf,%lf,%lf", &t, &r1, &r2), 3);
  free(rec);
  assert_true(th0[0] == r1 && th0[1] == r2);
  for (int k = 0; k < 500; ++k) assert_int_equal(f.do_step(c, k * 1e-4, 1e-4, fmi2True), fmi2OK);
  assert_int_equal(f.get_real(c, vth, 2, th), fmi2OK);
  /* 50 ms of holding: within 1 mrad of the start (a reference of 0 drives joint 2, at
   * 60 degrees, a radian away into its stop) */
  assert_true(fabs(th[0] - th0[0]) < 1e-3 && fabs(th[1] - th0[1]) < 1e-3);
  f.free_instance(c);
  dlclose(f.so);
}

/* A variable's value reference, by its name in the variant's modelDescription. */
static unsigned vr_named(const char *scen, int v, const char *name) {
  char *s = model_description(scen, v);
  md_var *mv = calloc(2000, sizeof *mv);
  assert_non_null(mv);
  const md_var *x = md_find(mv, md_variables(s, mv, 2000), name);
  if (!x) fprintf(stderr, "%s --inputs %s: no variable %s\n", scen, k_variant[v], name);
  assert_non_null(x);
  const unsigned vr = x->vr;
  free(mv);
  free(s);
  return vr;
}

/* The one-joint rig's valves FMU takes u1 and refuses u2 (it has no valve 2), and has
 * no pa2 to read. */
static void one_joint_refuses_u2(void **state) {
  (void)state;
  fmu f;
  fmu_open(&f, "rig-p2", 0);
  fmi2Component c = fmu_new(&f);
  assert_int_equal(f.exit_init(c), fmi2OK);
  const fmi2ValueReference u1 = vr_named("rig-p2", 0, "u1");
  const double one = 1.0;
  assert_int_equal(f.set_real(c, &u1, 1, &one), fmi2OK);
  const fmi2ValueReference u2 = u1 + 1, pa2 = vr_named("rig-p2", 0, "pa1") + 2;
  g_log[0] = '\0';
  assert_int_not_equal(f.set_real(c, &u2, 1, &one), fmi2OK);
  assert_non_null(strstr(g_log, "plant.arm.joints = 1"));
  double got;
  assert_int_not_equal(f.get_real(c, &pa2, 1, &got), fmi2OK);
  f.free_instance(c);
  dlclose(f.so);
}

/* f_ext_x, f_ext_y are a force on the end effector: the rig's whole loop (--inputs
 * none; the rigid support, joint 2 held, the square wave's first half 2.5 s at its
 * level), held by its controller against a constant force F, comes to rest where the
 * actuator's torque D (pa1 - pb1) balances F's moment about joint 1's axis, (r x F)_z,
 * r from the axis (at the base radius on the fixed x axis) to the end effector: the
 * statics of the arm, nothing of hscara's. Without friction at rest (Coulomb and
 * stiction set to 0), to 1e-4 of it; without F the torque at rest is 0. */
static void f_ext_acts_as_a_force(void **state) {
  (void)state;
  const char *sc = "rig-p2";
  const fmi2ValueReference vf[2] = {vr_named(sc, 2, "f_ext_x"), vr_named(sc, 2, "f_ext_y")};
  const fmi2ValueReference vout[6] = {vr_named(sc, 2, "omega1"), vr_named(sc, 2, "pa1"),
                                      vr_named(sc, 2, "pb1"),    vr_named(sc, 2, "x_ee"),
                                      vr_named(sc, 2, "y_ee"),   vr_named(sc, 2, "twist")};
  const fmi2ValueReference vpar[2] = {vr_named(sc, 2, "plant.actuator1.displacement_m3_rad"),
                                      vr_named(sc, 2, "plant.arm.base_radius_m")};
  const fmi2ValueReference vfric[2] = {vr_named(sc, 2, "plant.actuator1.coulomb_N_m"),
                                       vr_named(sc, 2, "plant.actuator1.stiction_N_m")};
  const double forces[3][2] = {{0.0, 0.0}, {40.0, -25.0}, {-15.0, 60.0}}; /* N */
  fmu f;
  fmu_open(&f, sc, 2);
  for (int k = 0; k < 3; ++k) {
    fmi2Component c = fmu_new(&f);
    const double zero[2] = {0.0, 0.0};
    assert_int_equal(f.set_real(c, vfric, 2, zero), fmi2OK);
    assert_int_equal(f.exit_init(c), fmi2OK);
    assert_int_equal(f.set_real(c, vf, 2, forces[k]), fmi2OK);
    for (int i = 0; i < 15000; ++i) /* 1.5 s */
      assert_int_equal(f.do_step(c, i * 1e-4, 1e-4, fmi2True), fmi2OK);
    double y[6], par[2];
    assert_int_equal(f.get_real(c, vout, 6, y), fmi2OK);
    assert_int_equal(f.get_real(c, vpar, 2, par), fmi2OK);
    const double torque = par[0] * (y[1] - y[2]); /* D (pa - pb), N m */
    const double rx = y[3] - par[1], ry = y[4];
    const double moment = rx * forces[k][1] - ry * forces[k][0]; /* (r x F)_z, N m */
    printf("f_ext = (%g, %g) N: omega1 %.3g rad/s, D (pa1 - pb1) = %.6g N m, (r x F)_z = "
           "%.6g N m\n", forces[k][0], forces[k][1], y[0], torque, moment);
    assert_true(fabs(y[0]) < 1e-4);     /* at rest */
    assert_true(y[5] == 0.0);           /* rigid support */
    if (k == 0) assert_true(fabs(torque) < 1e-3);
    else {
      assert_true(fabs(moment) > 1.0);
      assert_true(fabs(torque + moment) < 1e-4 * fabs(moment));
    }
    f.free_instance(c);
  }
  dlclose(f.so);
}

/* Every parameter a variant lists: some other valid value of it is taken by fmi2Set and
 * fmi2ExitInitializationMode builds the loop with it. And none is a layout key (the
 * states fixed at export) or the controller's own model. */
static void every_listed_parameter_settable(void **state) {
  (void)state;
  static const char *const never[] = {"plant.power_unit.enabled", "plant.column.modes",
                                      "plant.column.segments", "control.model.", NULL};
  for (int v = 0; v < 3; ++v) {
    /* the loop of the variant none with the motion controller, which needs a Cartesian
     * trajectory: line-full */
    const char *scen = v == 2 ? "line-full" : "rig-p2";
    char *s = model_description(scen, v);
    fmu f;
    fmu_open(&f, scen, v);
    int nparam = 0, njoint = 0;
    for (const char *e = strstr(s, "<ScalarVariable "); e; e = strstr(e + 1, "<ScalarVariable ")) {
      const char *tag_end = strchr(e, '>'), *close = strstr(e, "</ScalarVariable>");
      char name[128], caus[32], vrs[32], start[64];
      attr(e, tag_end, "name", name, sizeof name);
      attr(e, tag_end, "causality", caus, sizeof caus);
      if (strcmp(caus, "parameter") != 0) continue;
      for (int k = 0; never[k]; ++k) {
        if (strncmp(name, never[k], strlen(never[k])) == 0) fprintf(stderr, "listed: %s\n", name);
        assert_false(strncmp(name, never[k], strlen(never[k])) == 0);
      }
      attr(e, tag_end, "valueReference", vrs, sizeof vrs);
      assert_true(attr(tag_end, close, "start", start, sizeof start));
      const fmi2ValueReference vr = (fmi2ValueReference)strtoul(vrs, NULL, 10);
      const char *type = tag_end + 1 + strspn(tag_end + 1, " \n");
      int ok = 0;
      for (int trial = 0; trial < 6 && !ok; ++trial) {
        fmi2Component c = fmu_new(&f);
        fmi2Status st;
        if (!strncmp(type, "<Boolean", 8)) {
          const fmi2Boolean b = strcmp(start, "true") != 0;
          st = f.set_boolean(c, &vr, 1, &b);
          trial = 6;
        } else if (!strncmp(type, "<Integer", 8)) {
          const fmi2Integer i = atoi(start) + (trial ? -1 : 1);
          st = f.set_integer(c, &vr, 1, &i);
          if (trial) trial = 6;
        } else {
          static const double mul[6] = {1.01, 0.99, 2.0, 0.5, 0.0, 0.0};
          const double x0 = strtod(start, NULL);
          double x = trial < 4 ? x0 * mul[trial] : trial == 4 ? x0 + 1e-3 : x0 - 1e-3;
          if (x == x0) x = x0 + 1e-3 * (trial + 1);
          st = f.set_real(c, &vr, 1, &x);
        }
        ok = st == fmi2OK && f.exit_init(c) == fmi2OK;
        /* a value that needs another key set with it (a crossover on the twist sensor
         * needs the sensor fitted): refused at initialisation by a message naming that
         * key, which this FMU lists too, so the importer can set both */
        if (!ok && st == fmi2OK && !strstr(g_log, "states")) {
          for (const char *q = strstr(s, "<ScalarVariable name=\""); q && !ok;
               q = strstr(q + 1, "<ScalarVariable name=\"")) {
            char other[128], oc[32];
            attr(q, strchr(q, '>'), "name", other, sizeof other);
            attr(q, strchr(q, '>'), "causality", oc, sizeof oc);
            if (strcmp(oc, "parameter") == 0 && strcmp(other, name) != 0 && strstr(g_log, other))
              ok = 2;
          }
        }
        f.free_instance(c);
      }
      njoint += ok == 2;
      if (!ok) fprintf(stderr, "--inputs %s: parameter %s (start %s): no other value sets and "
                               "initialises: %s\n", k_variant[v], name, start, g_log);
      assert_true(ok);
      ++nparam;
    }
    printf("%s --inputs %s: %d parameters, each set to another value and initialised (%d "
           "of them refused until another listed key is set with it, which the message "
           "names)\n", scen, k_variant[v], nparam, njoint);
    assert_true(nparam > 40);
    dlclose(f.so);
    free(s);
  }
}

/* The source FMU: sources/ builds with an ordinary C compiler and no flag but -shared
 * -fPIC and -lm (buildDescription.xml names every .c file there and nothing else), the
 * library needs nothing but libc and libm, and it gives the run's record as the packed
 * binary does (0.05 s of rig-p2, the whole loop inside; built without optimisation to
 * keep the test short). */
static void source_fmu_builds(void **state) {
  (void)state;
  char cmd[4096], path[512];
  const char *d = "rig-p2-none";
  snprintf(cmd, sizeof cmd, "cd '%s/%s' && ls sources | grep '\\.c$' | sort > c_files.txt && "
           "grep -o 'SourceFile name=\"[^\"]*\"' sources/buildDescription.xml | "
           "sed 's/SourceFile name=\"//; s/\"$//' | sort > described.txt && "
           "cmp c_files.txt described.txt", g_dir, d);
  assert_int_equal(run(cmd), 0);
  snprintf(cmd, sizeof cmd, "cd '%s/%s' && cc -O0 -shared -fPIC -o built.so sources/*.c -lm "
           ">cc.txt 2>&1 && readelf -d built.so | grep NEEDED | sed 's/.*\\[//; s/\\]//' | sort "
           "> needed.txt", g_dir, d);
  if (run(cmd) != 0) {
    snprintf(path, sizeof path, "%s/%s/cc.txt", g_dir, d);
    char *log = hs_test_slurp(path);
    fprintf(stderr, "cc: %s\n", log ? log : "?");
    free(log);
    fail();
  }
  snprintf(path, sizeof path, "%s/%s/needed.txt", g_dir, d);
  char *needed = hs_test_slurp(path);
  assert_non_null(needed);
  assert_string_equal(needed, "libc.so.6\nlibm.so.6\n");
  free(needed);
  char dir[256], rec[256], lib[256];
  snprintf(dir, sizeof dir, "%s/%s", g_dir, d);
  snprintf(rec, sizeof rec, "%s/rig-p2-full.csv", g_dir);
  snprintf(lib, sizeof lib, "%s/%s/built.so", g_dir, d);
  fmu_drive_result r;
  const int rc = fmu_drive(dir, lib, rec, 1e-9, 5001, &r);
  printf("rig-p2 --inputs none, built from sources/: %ld rows, worst %.2g of scale\n", r.rows,
         r.worst);
  if (rc) fprintf(stderr, "source FMU: %s\n", r.msg);
  assert_int_equal(rc, 0);
  assert_int_equal(r.rows, 5001);
  assert_int_equal(r.outputs_compared, 13); /* one joint: 12 of the plant's and u1 */
}

/* binaries/win64: the DLL cross-compiled with mingw-w64, loaded by the same importer
 * built the same way (fmu_drive.exe, beside hscara), run under wine64, gives the run's
 * record within 1e-9 for the plant and the whole loop. Wine's prefix lives in the build
 * folder (its first start, slow, is made once), every wine run bounded by timeout. */
static const char *g_wine;
static void win64_under_wine(void **state) {
  (void)state;
  static const int vs[2] = {0, 2};
  for (int k = 0; k < 2; ++k) {
    const int v = vs[k];
    char cmd[8192], path[512];
    snprintf(path, sizeof path, "%s/rig-p2-%s/binaries/win64/%s.dll", g_dir, k_variant[v], k_id[v]);
    assert_int_equal(access(path, R_OK), 0);
    snprintf(cmd, sizeof cmd,
             "cd '%s' && WINEPREFIX='%s/wine-prefix' WINEDEBUG=-all "
             "WINEDLLOVERRIDES='mscoree,mshtml=' timeout 240 '%s' '%s/fmu_drive.exe' "
             "rig-p2-%s rig-p2-full.csv 1e-9 > wine-%s.txt 2>wine-%s.err",
             g_dir, getenv("HSCARA_BIN"), g_wine, getenv("HSCARA_BIN"), k_variant[v],
             k_variant[v], k_variant[v]);
    const int rc = run(cmd);
    snprintf(path, sizeof path, "%s/wine-%s.txt", g_dir, k_variant[v]);
    char *out = hs_test_slurp(path);
    printf("win64 under wine, rig-p2 --inputs %s: %s", k_variant[v], out ? out : "(no output)\n");
    if (rc) fprintf(stderr, "wine64 fmu_drive.exe: exit %d (124: timed out)\n", rc);
    assert_int_equal(rc, 0);
    assert_non_null(out);
    assert_non_null(strstr(out, "rows 25001 "));
    free(out);
  }
}

int main(int argc, char **argv) {
  const char *zip = getenv("HSCARA_HAVE_LIBZIP");
  if (zip && strcmp(zip, "0") == 0) { /* an optional dependency (CMakeLists.txt) */
    printf("test_fmu_variants: skipped: hscara was built without libzip, so hscara fmu cannot "
           "pack an FMU (scripts/setup.sh installs libzip-dev)\n");
    return 0;
  }
  const char *bin = getenv("HSCARA_BIN");
  snprintf(g_bin, sizeof g_bin, "%s/hscara", bin ? bin : ".");
  snprintf(g_dir, sizeof g_dir, "/tmp/hscara-fmuv-XXXXXX");
  if (!mkdtemp(g_dir)) return 1;
  /* one part per ctest (each well under 10 s): the argument names it */
  const char *part = argc > 1 ? argv[1] : "rig-p2";
  const struct CMUnitTest t_rig[] = {
      cmocka_unit_test(rig_p2_equal),
      cmocka_unit_test(references_refuse_motion),
      cmocka_unit_test(plant_ignores_controller_period),
      cmocka_unit_test(distinct_identifiers),
      cmocka_unit_test(units_everywhere),
      cmocka_unit_test(reference_starts_hold_the_arm),
      cmocka_unit_test(one_joint_lists_its_valve),
      cmocka_unit_test(one_joint_refuses_u2),
      cmocka_unit_test(f_ext_acts_as_a_force),
  };
  const struct CMUnitTest t_line[] = {cmocka_unit_test(line_full_equal),
                                       cmocka_unit_test(two_joints_list_both_valves)};
  const struct CMUnitTest t_deb[] = {cmocka_unit_test(deboning_equal)};
  const struct CMUnitTest t_par[] = {cmocka_unit_test(every_listed_parameter_settable)};
  const struct CMUnitTest t_src[] = {cmocka_unit_test(source_fmu_builds)};
  int rc = -1, failed = 1;
  if (!strcmp(part, "rig-p2")) {
    rc = prepare(&k_scen[2], 1, 7u);
    if (!rc) failed = cmocka_run_group_tests_name("rig-p2", t_rig, NULL, NULL);
  } else if (!strcmp(part, "line-full")) {
    rc = prepare(&k_scen[0], 1, 7u);
    if (!rc) failed = cmocka_run_group_tests_name("line-full", t_line, NULL, NULL);
  } else if (!strcmp(part, "deboning")) {
    rc = prepare(&k_scen[1], 1, 7u);
    if (!rc) failed = cmocka_run_group_tests_name("deboning", t_deb, NULL, NULL);
  } else if (!strcmp(part, "parameters")) {
    rc = prepare(&k_scen[2], 0, 3u) || prepare(&k_scen[0], 0, 4u);
    if (!rc) failed = cmocka_run_group_tests_name("parameters", t_par, NULL, NULL);
  } else if (!strcmp(part, "sources")) {
    rc = prepare(&k_scen[2], 1, 4u);
    if (!rc) failed = cmocka_run_group_tests_name("sources", t_src, NULL, NULL);
  } else if (!strcmp(part, "win64")) {
    const char *have = getenv("HSCARA_HAVE_WIN64");
    g_wine = getenv("HSCARA_WINE64");
    if (!have || strcmp(have, "1") != 0 || !g_wine || access(g_wine, X_OK) != 0) {
      printf("test_fmu_variants win64: skipped: %s (scripts/setup.sh installs "
             "gcc-mingw-w64-x86-64 and wine64)\n",
             have && !strcmp(have, "1") ? "wine64 not found" : "built without mingw-w64");
      rmdir(g_dir);
      return 0;
    }
    const struct CMUnitTest t_win[] = {cmocka_unit_test(win64_under_wine)};
    rc = prepare(&k_scen[2], 1, 5u);
    if (!rc) failed = cmocka_run_group_tests_name("win64", t_win, NULL, NULL);
  } else {
    fprintf(stderr, "usage: test_fmu_variants [rig-p2|line-full|deboning|parameters|sources|"
                    "win64]\n");
    return 2;
  }
  if (rc) {
    fprintf(stderr, "test_fmu_variants: could not run, export or unpack (see %s/log.txt)\n", g_dir);
    return 1;
  }
  if (!failed) {
    char cmd[128];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", g_dir);
    run(cmd);
  }
  return failed;
}
