/* I/O layer: the parameter registry, scenario files and the CSV / MAT writers.
 *   - the registry covers every field of hs_experiment_params (byte coverage: only
 *     alignment padding may be left out), its keys are unique, grouped, typed to their
 *     fields, and its enum names are the ones the owning modules parse;
 *   - format -> parse is the identity for every key of every preset;
 *   - printed scenario -> read -> printed again gives identical text for every preset;
 *   - each input error gives its message (nearest key, line and column, unit and range);
 *   - the writers' files read back (CSV by parsing, MAT through matio) and a failed write
 *     leaves no file. */
#define _POSIX_C_SOURCE 200809L
#include <dirent.h>
#include <math.h>
#include <matio.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "hscara/io.h"
#include "testutil.h"

/* ------------------------------------------------------------------ helpers */

static char *scenario_to_text(const hs_experiment_params *p) {
  char *buf = NULL;
  size_t len = 0;
  FILE *f = open_memstream(&buf, &len);
  assert_non_null(f);
  assert_int_equal(hs_scenario_write(f, p, NULL), HS_OK);
  assert_int_equal(fclose(f), 0);
  return buf;
}

/* Reads text starting from the default; asserts it fails with code and a message that
 * contains every one of the NULL-terminated fragments. */
static void expect_read_error(const char *text, int code, ...) {
  hs_experiment_params p;
  hs_experiment_params_default(&p);
  hs_error err = {0};
  int rc = hs_scenario_read_string(text, "s.yaml", &p, &err);
  if (rc != code) print_error("read of:\n%s\ngave %d (%s), expected %d\n", text, rc, err.msg, code);
  assert_int_equal(rc, code);
  va_list ap;
  va_start(ap, code);
  hs_test_expect_fragments(err.msg, text, ap);
  va_end(ap);
}

static int fields_equal(const hs_experiment_params *a, const hs_experiment_params *b) {
  for (int i = 0; i < hs_param_count(); ++i) {
    const hs_param_info *info = hs_param_at(i);
    char x[4096], y[4096];
    hs_param_format(a, info, x, sizeof x);
    hs_param_format(b, info, y, sizeof y);
    if (strcmp(x, y) != 0) {
      print_error("%s: %s != %s\n", info->key, x, y);
      return 0;
    }
  }
  return 1;
}

/* ------------------------------------------------------------------ registry */

static void test_registry_keys_unique_grouped_typed(void **state) {
  (void)state;
  const int n = hs_param_count();
  assert_true(n > 150);
  for (int i = 0; i < n; ++i) {
    const hs_param_info *a = hs_param_at(i);
    assert_non_null(a->doc);
    assert_true(strlen(a->doc) > 5);
    assert_non_null(a->unit);
    assert_ptr_equal(hs_param_find(a->key), a);
    switch (a->type) {
    case HS_PARAM_DOUBLE: assert_int_equal(a->size, sizeof(double)); break;
    case HS_PARAM_INT:
    case HS_PARAM_ENUM: assert_int_equal(a->size, sizeof(int)); break;
    case HS_PARAM_BOOL: assert_true(a->size == sizeof(int) || a->size == 1); break;
    case HS_PARAM_VEC2: assert_int_equal(a->size, 2 * sizeof(double)); break;
    case HS_PARAM_POINTS: assert_int_equal(a->size % (2 * sizeof(double)), 0); break;
    case HS_PARAM_STRING: assert_int_equal(a->size, HS_PATH_MAX); break;
    }
    if (a->type == HS_PARAM_ENUM) assert_non_null(a->names);
    if (a->type == HS_PARAM_DOUBLE || a->type == HS_PARAM_VEC2) assert_true(a->min < a->max);
    /* every group (each proper prefix of the key) is one contiguous run, so the YAML
     * writer never opens a mapping twice */
    for (const char *dot = strchr(a->key, '.'); dot; dot = strchr(dot + 1, '.')) {
      size_t len = (size_t)(dot - a->key) + 1;
      int seen_gap = 0;
      for (int j = i + 1; j < n; ++j) {
        int in = strncmp(hs_param_at(j)->key, a->key, len) == 0;
        if (!in) seen_gap = 1;
        else if (seen_gap) {
          print_error("group '%.*s' is split: %s ... %s\n", (int)len, a->key, a->key,
                      hs_param_at(j)->key);
          fail();
        }
      }
    }
    for (int j = i + 1; j < n; ++j) assert_string_not_equal(a->key, hs_param_at(j)->key);
  }
}

/* Every byte of hs_experiment_params belongs to a registry field, except alignment
 * padding (a gap shorter than a double that ends on a double boundary, or the tail). */
static void test_registry_covers_every_field(void **state) {
  (void)state;
  const size_t size = sizeof(hs_experiment_params);
  unsigned char *covered = calloc(size, 1);
  assert_non_null(covered);
  for (int i = 0; i < hs_param_count(); ++i) {
    const hs_param_info *a = hs_param_at(i);
    assert_true(a->offset + a->size <= size);
    for (size_t b = 0; b < a->size; ++b) {
      if (covered[a->offset + b]) print_error("%s overlaps another key\n", a->key);
      assert_false(covered[a->offset + b]);
      covered[a->offset + b] = 1;
    }
    if (a->type == HS_PARAM_POINTS)
      for (size_t b = 0; b < sizeof(int); ++b) covered[a->count_offset + b] = 1;
  }
  /* the controller's model takes the plant's numbers only: its structure fields (column
   * model, segments, coil mode, ...) have no key of their own, by design */
  const size_t belief = offsetof(hs_experiment_params, control.model.plant),
               plant = offsetof(hs_experiment_params, plant);
  for (int i = 0; i < hs_param_count(); ++i) {
    const hs_param_info *a = hs_param_at(i);
    if (strncmp(a->key, "plant.", 6) != 0 || a->type == HS_PARAM_DOUBLE) continue;
    for (size_t b = 0; b < a->size; ++b) {
      assert_false(covered[a->offset - plant + belief + b]);
      covered[a->offset - plant + belief + b] = 1;
    }
  }
  for (size_t b = 0; b < size;) {
    if (covered[b]) {
      ++b;
      continue;
    }
    size_t e = b;
    while (e < size && !covered[e]) ++e;
    int padding = e - b < sizeof(double) && (e % sizeof(double) == 0 || e == size);
    if (!padding) print_error("bytes %zu..%zu of hs_experiment_params have no key\n", b, e - 1);
    assert_true(padding);
    b = e;
  }
  free(covered);
}

/* the owners' parse functions, with the enum read back as int */
#define AS_INT(fn, type)                                                                      \
  static int fn##_int(const char *s, int *v) {                                                \
    type x;                                                                                   \
    int rc = fn(s, &x);                                                                       \
    *v = (int)x;                                                                              \
    return rc;                                                                                \
  }
AS_INT(hs_setpoint_mode_parse, hs_setpoint_mode)
AS_INT(hs_antiwindup_parse, hs_antiwindup)
AS_INT(hs_angle_source_parse, hs_angle_source)
AS_INT(hs_traj_kind_parse, hs_traj_kind)
AS_INT(hs_time_scaling_parse, hs_time_scaling)
AS_INT(hs_interp_parse, hs_interp)

static void test_enum_names_match_owners(void **state) {
  (void)state;
  static const struct {
    const char *key;
    int (*parse)(const char *, int *);
  } owners[] = {
      {"control.mode", hs_setpoint_mode_parse_int},
      {"control.joint1.antiwindup", hs_antiwindup_parse_int},
      {"control.joint2.antiwindup", hs_antiwindup_parse_int},
      {"sense.angle_source", hs_angle_source_parse_int},
      {"traj.kind", hs_traj_kind_parse_int},
      {"traj.line.scaling", hs_time_scaling_parse_int},
      {"traj.table.interpolation", hs_interp_parse_int},
      {"control.open_loop.interpolation", hs_interp_parse_int},
  };
  for (size_t k = 0; k < sizeof owners / sizeof owners[0]; ++k) {
    const hs_param_info *a = hs_param_find(owners[k].key);
    assert_non_null(a);
    assert_int_equal(a->type, HS_PARAM_ENUM);
    for (const hs_param_enum *e = a->names; e->name; ++e) {
      int v = -99;
      assert_int_equal(owners[k].parse(e->name, &v), HS_OK);
      assert_int_equal(v, e->value);
    }
  }
}

/* format -> parse is the identity, for every key of every preset; presets are inside
 * the registry's ranges */
static void test_format_parse_identity(void **state) {
  (void)state;
  for (const char *const *name = hs_experiment_preset_names(); *name; ++name) {
    hs_experiment_params p, q;
    assert_int_equal(hs_experiment_preset(*name, &p), HS_OK);
    memset(&q, 0, sizeof q);
    for (int i = 0; i < hs_param_count(); ++i) {
      const hs_param_info *a = hs_param_at(i);
      /* the controller's model follows the plant in every preset: no value of its own */
      assert_int_equal(hs_param_is_unset(&p, a), hs_param_is_belief(a));
      if (hs_param_is_unset(&p, a)) continue;
      char text[4096];
      hs_param_format(&p, a, text, sizeof text);
      hs_error err = {0};
      int rc = hs_param_parse(&q, a, text, NULL, &err);
      if (rc) print_error("preset %s: %s\n", *name, err.msg);
      assert_int_equal(rc, HS_OK);
      assert_memory_equal((const char *)&p + a->offset, (const char *)&q + a->offset, a->size);
    }
  }
}

static void test_nearest_key(void **state) {
  (void)state;
  assert_string_equal(hs_param_nearest("plant.valve1.rated_flow"), "plant.valve1.rated_flow_m3_s");
  assert_string_equal(hs_param_nearest("solver.dt"), "solver.dt_s");
  assert_string_equal(hs_param_nearest("plant.valv1"), "plant.valve1");
  assert_string_equal(hs_param_nearest("contrl.joint2.kp"), "control.joint2.kp");
  assert_string_equal(hs_param_nearest("plant.supply_presure_Pa"), "plant.supply_pressure_Pa");
}

static void test_set_overrides(void **state) {
  (void)state;
  hs_experiment_params p;
  hs_experiment_params_default(&p);
  hs_error err = {0};
  assert_int_equal(hs_param_set(&p, "plant.supply_pressure_Pa=14.9e6", &err), HS_OK);
  assert_true(p.plant.supply_pressure == 14.9e6);
  assert_int_equal(hs_param_set(&p, "plant.valve2.coil_mode=current", &err), HS_OK);
  assert_int_equal(p.plant.valve[1].coil_mode, HS_COIL_CURRENT);
  assert_int_equal(hs_param_set(&p, "traj.line.end_m=[0.7, -0.1]", &err), HS_OK);
  assert_true(p.traj.line.end[0] == 0.7 && p.traj.line.end[1] == -0.1);
  assert_int_equal(hs_param_set(&p, "traj.waypoints.points_m=[[0.5,0.2],[0.6,0.3],[0.7,0]]", &err),
                   HS_OK);
  assert_int_equal(p.traj.waypoints.count, 3);
  assert_true(p.traj.waypoints.point[2][0] == 0.7);
  assert_int_equal(hs_param_set(&p, "plant.column.warping_restrained=true", &err), HS_OK);
  assert_int_equal(p.plant.column.warping_restrained, 1);
  assert_int_equal(hs_param_set(&p, "control.elbow=-1", &err), HS_OK);
  assert_int_equal(p.control.elbow, -1);

  assert_int_equal(hs_param_set(&p, "plant.supply_pressure_Pa=2e8", &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "plant.supply_pressure_Pa = '2e8': out of range"));
  assert_non_null(strstr(err.msg, "(0, 1e+08) Pa"));
  assert_int_equal(hs_param_set(&p, "plant.supply_pressure_Pa=abc", &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "not a number"));
  assert_int_equal(hs_param_set(&p, "plant.supply_pressure_Pa=nan", &err), HS_EINVAL);
  assert_int_equal(hs_param_set(&p, "plant.column.segments=2.5", &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "not an integer"));
  assert_int_equal(hs_param_set(&p, "control.mode=compensate", &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "conventional | compensated"));
  assert_int_equal(hs_param_set(&p, "solver.dt=1e-5", &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "did you mean 'solver.dt_s'"));
  assert_int_equal(hs_param_set(&p, "solver.dt_s", &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "expected key=value"));
  assert_int_equal(hs_param_set(&p, "traj.line.end_m=[0.7]", &err), HS_EINVAL);
  assert_int_equal(hs_param_set(&p, "traj.line.end_m=[0.7, 20]", &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "out of range"));
  /* a failed override leaves the value alone */
  assert_true(p.plant.supply_pressure == 14.9e6);
  assert_true(p.traj.line.end[1] == -0.1);
}

static void test_qualify_message(void **state) {
  (void)state;
  char m[HS_ERRMSG_LEN];
  snprintf(m, sizeof m, "valve1.rated_flow_m3_s = -1: must be > 0");
  hs_param_qualify_message(m, sizeof m);
  assert_string_equal(m, "plant.valve1.rated_flow_m3_s = -1: must be > 0");
  snprintf(m, sizeof m, "traj.line.start = (9, 9) m: unreachable");
  hs_param_qualify_message(m, sizeof m);
  assert_string_equal(m, "traj.line.start_m = (9, 9) m: unreachable");
  snprintf(m, sizeof m, "solver.dt_s = 1: must be small");
  hs_param_qualify_message(m, sizeof m);
  assert_string_equal(m, "solver.dt_s = 1: must be small");
  snprintf(m, sizeof m, "sensors: cannot allocate");
  hs_param_qualify_message(m, sizeof m);
  assert_string_equal(m, "sensors: cannot allocate");
}

/* ------------------------------------------------------------------ scenarios */

static void test_scenario_text_roundtrip_every_preset(void **state) {
  (void)state;
  for (const char *const *name = hs_experiment_preset_names(); *name; ++name) {
    hs_experiment_params p, q;
    assert_int_equal(hs_experiment_preset(*name, &p), HS_OK);
    char *t1 = scenario_to_text(&p);
    hs_experiment_params_default(&q);
    hs_error err = {0};
    int rc = hs_scenario_read_string(t1, *name, &q, &err);
    if (rc) print_error("%s: %s\n", *name, err.msg);
    assert_int_equal(rc, HS_OK);
    assert_true(fields_equal(&p, &q));
    char *t2 = scenario_to_text(&q);
    assert_string_equal(t1, t2);
    free(t1);
    free(t2);
  }
}

static void test_scenario_partial_and_base(void **state) {
  (void)state;
  hs_experiment_params p, want;
  hs_error err = {0};
  hs_experiment_params_default(&p);
  assert_int_equal(hs_scenario_read_string("", "empty.yaml", &p, &err), HS_OK);
  hs_experiment_params_default(&want);
  assert_true(fields_equal(&p, &want));

  const char *text = "# comment\n"
                     "base: rig-p2\n"
                     "plant:\n"
                     "  supply_pressure_Pa: 1.0e7\n"
                     "  valve1: {coil_mode: current, rated_current_A: 0.02}\n"
                     "solver:\n"
                     "  duration_s: 0.25\n"
                     "traj:\n"
                     "  line: {start_m: [0.5, 0.1]}\n";
  hs_experiment_params_default(&p);
  assert_int_equal(hs_scenario_read_string(text, "b.yaml", &p, &err), HS_OK);
  assert_int_equal(hs_experiment_preset("rig-p2", &want), HS_OK);
  want.plant.supply_pressure = 1.0e7;
  want.plant.valve[0].coil_mode = HS_COIL_CURRENT;
  want.plant.valve[0].rated_current = 0.02;
  want.solver.duration = 0.25;
  want.traj.line.start[0] = 0.5;
  want.traj.line.start[1] = 0.1;
  assert_true(fields_equal(&p, &want));

  /* `default` (what `hscara list` shows and `run` names a run without a scenario) is a
   * built-in name everywhere: as a base, and as an argument, whatever directory of that
   * name the current one holds */
  hs_experiment_params_default(&want);
  want.solver.duration = 0.125;
  assert_int_equal(hs_experiment_preset("rig-p2", &p), HS_OK);
  int rc = hs_scenario_read_string("base: default\nsolver: {duration_s: 0.125}\n", "d.yaml",
                                   &p, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  assert_true(fields_equal(&p, &want));
  char name[64] = "";
  assert_int_equal(hs_experiment_preset("rig-p2", &p), HS_OK);
  assert_int_equal(hs_scenario_resolve("default", &p, name, sizeof name, &err), HS_OK);
  hs_experiment_params_default(&want);
  assert_true(fields_equal(&p, &want));
  assert_string_equal(name, "default");
}

static void test_scenario_errors(void **state) {
  (void)state;
  expect_read_error("plant:\n  valve1:\n    rated_flow: 1e-3\n", HS_EINVAL, "s.yaml:3:5:",
                    "unknown key 'plant.valve1.rated_flow'",
                    "did you mean 'plant.valve1.rated_flow_m3_s'", NULL);
  expect_read_error("plant:\n  valv2:\n    rated_flow_m3_s: 1e-3\n", HS_EINVAL, "s.yaml:2:3:",
                    "unknown key 'plant.valv2'", "did you mean 'plant.valve2'", NULL);
  expect_read_error("solver:\n  dt_s: 1e-5\n  duration_s: [1, 2\n", HS_EPARSE, "s.yaml:",
                    "YAML syntax error", NULL);
  expect_read_error("solver:\n  dt_s: 1: 2\n", HS_EPARSE, "s.yaml:2:", "YAML syntax error", NULL);
  expect_read_error("solver:\n  dt_s: 1\n  dt_s: 2\n", HS_EPARSE, "s.yaml:3:3:", "duplicate key",
                    NULL);
  expect_read_error("plant:\n  supply_pressure_Pa: -3\n", HS_EINVAL, "s.yaml:2:3:",
                    "plant.supply_pressure_Pa = '-3': out of range", "(0, 1e+08) Pa", NULL);
  expect_read_error("plant:\n  supply_pressure_Pa: high\n", HS_EINVAL,
                    "plant.supply_pressure_Pa = 'high': not a number", NULL);
  expect_read_error("plant:\n  supply_pressure_Pa:\n", HS_EINVAL, "missing value", NULL);
  expect_read_error("plant:\n  supply_pressure_Pa: {a: 1}\n", HS_EINVAL,
                    "expected a scalar, got a mapping", NULL);
  expect_read_error("plant:\n  supply_pressure_Pa: [1, 2]\n", HS_EINVAL,
                    "expected a scalar, got a sequence", NULL);
  expect_read_error("plant: 3\n", HS_EINVAL, "s.yaml:1:1: 'plant' is a section, not a key",
                    "its keys: supply_pressure_Pa, tank_pressure_Pa, fluid.*, valve1.*", NULL);
  expect_read_error("plant:\n  column:\n    section: tube\n", HS_EINVAL, "s.yaml:3:5:",
                    "ibeam | direct", NULL);
  expect_read_error("traj:\n  line:\n    end_m: [0.5]\n", HS_EINVAL, "not a pair of numbers",
                    "[a, b], each in [-10, 10] m", NULL);
  expect_read_error("traj:\n  waypoints:\n    points_m: [[0.5, 0.1], [x, 2]]\n", HS_EINVAL,
                    "traj.waypoints.points_m", NULL);
  expect_read_error("- 1\n- 2\n", HS_EINVAL, "top level must be a mapping", NULL);
  expect_read_error("base: no-such-preset\n", HS_EINVAL, "unknown scenario 'no-such-preset'",
                    "line-compensated", NULL);

  hs_experiment_params p;
  hs_error err = {0};
  assert_int_equal(hs_scenario_read_file("/nonexistent/x.yaml", &p, &err), HS_EIO);
  assert_non_null(strstr(err.msg, "/nonexistent/x.yaml: cannot open"));
  assert_int_equal(hs_scenario_resolve("no-such-name", &p, NULL, 0, &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "unknown scenario 'no-such-name'"));

  /* an assignment's messages start with the given place, or with the key for none */
  hs_experiment_params_default(&p);
  assert_int_equal(hs_param_set(&p, "control.joint1.kp=-1", &err), HS_EINVAL);
  const char *cli = "--set: control.joint1.kp = '-1': out of range";
  assert_memory_equal(err.msg, cli, strlen(cli));
  const char *bad[][2] = {{"control.joint1.kp=-1", "control.joint1.kp = '-1': out of range"},
                          {"control.joint1.kpp=1", "unknown key 'control.joint1.kpp'"},
                          {"plant=1", "'plant' is a section, not a key"},
                          {"=1", "'=1': expected key=value"}};
  for (int k = 0; k < 4; ++k) {
    assert_int_equal(hs_param_set_where(&p, bad[k][0], NULL, &err), HS_EINVAL);
    assert_memory_equal(err.msg, bad[k][1], strlen(bad[k][1]));
    assert_int_equal(hs_param_set_where(&p, bad[k][0], "here", &err), HS_EINVAL);
    assert_memory_equal(err.msg, "here: ", 6);
  }
}

/* ------------------------------------------------------------------ writers */

static const hs_record_column cols3[3] = {
    {"t", "s", "time"}, {"theta1", "rad", "joint 1 angle"}, {"p a1", "Pa", "bad name for MAT"}};

static int count_entries(const char *dir) {
  DIR *d = opendir(dir);
  assert_non_null(d);
  int n = 0;
  for (struct dirent *e; (e = readdir(d)) != NULL;)
    if (strcmp(e->d_name, ".") && strcmp(e->d_name, "..")) ++n;
  closedir(d);
  return n;
}

static void remove_dir(const char *dir) {
  DIR *d = opendir(dir);
  if (!d) return;
  char path[600];
  for (struct dirent *e; (e = readdir(d)) != NULL;) {
    if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, "..")) continue;
    snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
    struct stat st;
    if (stat(path, &st) == 0 && S_ISDIR(st.st_mode)) remove_dir(path);
    else remove(path);
  }
  closedir(d);
  rmdir(dir);
}

/* A scratch directory, a destination path in it and a 3-column table of nrows rows,
 * stored column-major when column_major (the writers take any strides). */
typedef struct fixture {
  char dir[64], path[160];
  double data[3 * 64];
  hs_table t;
} fixture;

static double value_at(long i, int j) {
  return j == 0 ? 1e-3 * (double)i : j == 1 ? sin((double)i) * 1.234567891234
                                            : 2.07e7 + 1e3 * (double)i;
}

static void fixture_init(fixture *fx, const char *file, long nrows, int column_major) {
  snprintf(fx->dir, sizeof fx->dir, "/tmp/hscara_test_io_XXXXXX");
  assert_non_null(mkdtemp(fx->dir));
  snprintf(fx->path, sizeof fx->path, "%s/%s", fx->dir, file);
  assert_true(nrows <= 64);
  fx->t.ncols = 3;
  fx->t.nrows = nrows;
  fx->t.cols = cols3;
  fx->t.data = fx->data;
  fx->t.row_stride = column_major ? 1 : 3;
  fx->t.col_stride = column_major ? nrows : 1;
  for (long i = 0; i < nrows; ++i)
    for (int j = 0; j < 3; ++j)
      fx->data[i * fx->t.row_stride + j * fx->t.col_stride] = value_at(i, j);
}

static void test_csv_reads_back(void **state) {
  (void)state;
  for (int column_major = 0; column_major < 2; ++column_major) {
    fixture fx;
    fixture_init(&fx, "run.csv", 50, column_major);
    hs_error err = {0};
    assert_int_equal(hs_write_csv(fx.path, &fx.t, &err), HS_OK);
    assert_int_equal(count_entries(fx.dir), 1); /* no temporary left */
    FILE *f = fopen(fx.path, "r");
    assert_non_null(f);
    char line[512];
    assert_non_null(fgets(line, sizeof line, f));
    assert_string_equal(line, "t,theta1,p a1\n");
    long rows = 0;
    while (fgets(line, sizeof line, f)) {
      char *s = line, *e;
      for (int j = 0; j < 3; ++j) {
        double v = strtod(s, &e);
        assert_true(e != s);
        assert_true(*e == (j < 2 ? ',' : '\n'));
        s = e + 1;
        assert_rel(v, value_at(rows, j), 1e-8, 1e-12); /* %.9g */
      }
      ++rows;
    }
    fclose(f);
    assert_int_equal(rows, 50);
    remove_dir(fx.dir);
  }
}

static void test_mat_reads_back(void **state) {
  (void)state;
  fixture fx;
  fixture_init(&fx, "run.mat", 40, 0);
  hs_error err = {0};
  assert_int_equal(hs_write_mat(fx.path, &fx.t, "solver:\n  dt_s: 1e-05\n", &err), HS_OK);
  assert_int_equal(count_entries(fx.dir), 1);
  mat_t *mat = Mat_Open(fx.path, MAT_ACC_RDONLY);
  assert_non_null(mat);
  const char *names[3] = {"t", "theta1", "p_a1"};
  for (int j = 0; j < 3; ++j) {
    matvar_t *v = Mat_VarRead(mat, names[j]);
    if (!v) print_error("no variable %s\n", names[j]);
    assert_non_null(v);
    assert_int_equal(v->class_type, MAT_C_DOUBLE);
    assert_int_equal(v->rank, 2);
    assert_int_equal(v->dims[0], 40);
    assert_int_equal(v->dims[1], 1);
    const double *x = v->data;
    for (int i = 0; i < 40; ++i) assert_true(x[i] == value_at(i, j)); /* exact: binary */
    Mat_VarFree(v);
  }
  matvar_t *u = Mat_VarRead(mat, "units");
  assert_non_null(u);
  assert_int_equal(u->class_type, MAT_C_STRUCT);
  matvar_t *f = Mat_VarGetStructFieldByName(u, "theta1", 0);
  assert_non_null(f);
  assert_int_equal(f->class_type, MAT_C_CHAR);
  assert_int_equal(f->dims[1], 3);
  assert_memory_equal(f->data, "rad", 3);
  Mat_VarFree(u);
  matvar_t *d = Mat_VarRead(mat, "descriptions");
  assert_non_null(d);
  Mat_VarFree(d);
  matvar_t *s = Mat_VarRead(mat, "scenario");
  assert_non_null(s);
  assert_int_equal(s->class_type, MAT_C_CHAR);
  Mat_VarFree(s);
  Mat_Close(mat);
  remove_dir(fx.dir);
}

/* A write that fails (no such directory; a directory in the way of the rename) leaves
 * no file and no temporary behind. */
static void test_failed_write_leaves_nothing(void **state) {
  (void)state;
  fixture fx;
  fixture_init(&fx, "missing/run.csv", 4, 0);
  hs_error err = {0};
  assert_int_equal(hs_write_csv(fx.path, &fx.t, &err), HS_EIO);
  assert_non_null(strstr(err.msg, fx.path));
  assert_int_equal(hs_write_mat(fx.path, &fx.t, NULL, &err), HS_EIO);
  assert_int_equal(count_entries(fx.dir), 0);

  snprintf(fx.path, sizeof fx.path, "%s/run.csv", fx.dir);
  assert_int_equal(mkdir(fx.path, 0777), 0); /* rename(file, directory) fails */
  assert_int_equal(hs_write_csv(fx.path, &fx.t, &err), HS_EIO);
  assert_int_equal(hs_write_mat(fx.path, &fx.t, NULL, &err), HS_EIO);
  assert_int_equal(count_entries(fx.dir), 1); /* only the directory in the way */
  remove_dir(fx.dir);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_registry_keys_unique_grouped_typed),
      cmocka_unit_test(test_registry_covers_every_field),
      cmocka_unit_test(test_enum_names_match_owners),
      cmocka_unit_test(test_format_parse_identity),
      cmocka_unit_test(test_nearest_key),
      cmocka_unit_test(test_set_overrides),
      cmocka_unit_test(test_qualify_message),
      cmocka_unit_test(test_scenario_text_roundtrip_every_preset),
      cmocka_unit_test(test_scenario_partial_and_base),
      cmocka_unit_test(test_scenario_errors),
      cmocka_unit_test(test_csv_reads_back),
      cmocka_unit_test(test_mat_reads_back),
      cmocka_unit_test(test_failed_write_leaves_nothing),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
