/* The ensemble (ensemble.h): several one-joint rig cases integrated at once in SIMD lanes.
 *
 * Independent truths: the scalar code itself. The lane kernel's derivative is compared
 * bit for bit with hs_plant_deriv at random states and parameters that take every branch
 * (chambers below atmospheric pressure, a polytropic air law, the turbulent leak, the
 * relief, friction with stiction, the pilot's rate limit, the spool beyond its stroke,
 * the joint in either stop); each case of a batch run in lanes gives the record, summary
 * and error of its run alone (hs_experiment_run) exactly, a partial vector (13 cases)
 * included; a case that hits its end stop leaves its lane and gives its scalar run's
 * result, one whose step is too long for the plant fails with the scalar run's message;
 * a sweep in lanes stores what a sweep one case at a time stores; HSCARA_ISA=scalar and
 * lanes 1 force the scalar path. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/hscara.h"
#include "sim/ensemble.h"
#include "testutil.h"

hs_lane_deriv_fn hs_lane_deriv_for(int width);
void hs_lane_consts_fill(hs_lane_consts *c, int l, const hs_model *m, const hs_sim *s);

static int cpu_width(int w) {
  int got;
  const char *isa;
  hs_error err = {0};
  return hs_lanes_choose(w, &got, &isa, &err) == HS_OK && got == w;
}

static hs_experiment_params rig(double duration) {
  hs_experiment_params p;
  assert_int_equal(hs_experiment_preset("rig-p2", &p), HS_OK);
  p.solver.duration = duration;
  /* the lanes step Heun and RK4; the default (auto) takes AB3 for rig-p2, which runs one
   * case at a time (test_events_and_failures_leave_lanes) */
  p.solver.method = HS_METHOD_HEUN;
  return p;
}

/* a lane's plant, varied by k: every branch of the derivative somewhere */
static hs_plant_params varied_plant(int k, uint64_t *rs) {
  hs_plant_params p = rig(0.1).plant;
  p.valve[0].rated_flow *= hs_test_uniform(rs, 0.7, 1.3);
  p.supply_pressure = hs_test_uniform(rs, 10e6, 20e6);
  p.actuator[0].viscous = hs_test_uniform(rs, 0.0, 40.0);
  if (k % 2) p.actuator[0].coulomb = hs_test_uniform(rs, 1.0, 10.0);
  if (k % 3 == 1) p.actuator[0].stiction = p.actuator[0].coulomb + 3.0;
  if (k % 3 == 2) p.actuator[0].leak_area = 2e-8;
  if (k % 4 == 1) {
    p.actuator[0].relief_crack_dp = 5e6;
    p.actuator[0].relief_gain = 1e-11;
  }
  if (k % 4 == 2) p.valve[0].spool_rate_limit = 40.0;
  if (k % 5 == 3) p.fluid.polytropic_index = 1.3;
  if (k % 5 == 4) p.fluid.air_fraction = 0.0;
  if (k % 6 == 5) p.valve[0].underlap = 0.02;
  return p;
}

static void kernel_matches(int width) {
  uint64_t rs = 42u + (uint64_t)width;
  hs_model *m[HS_LANES_MAX];
  hs_sim sim[HS_LANES_MAX];
  hs_lane_consts *c = calloc(1, sizeof *c);
  assert_non_null(c);
  hs_error err = {0};
  for (int l = 0; l < width; ++l) {
    hs_plant_params pp = varied_plant(l, &rs);
    assert_int_equal(hs_model_create(&pp, &m[l], &err), HS_OK);
    assert_int_equal(m[l]->nx, HS_LANE_NX);
    assert_int_equal(hs_sim_create(&sim[l], m[l], &err), HS_OK);
    hs_lane_consts_fill(c, l, m[l], &sim[l]);
  }
  const hs_lane_deriv_fn f = hs_lane_deriv_for(width);
  assert_non_null(f);
  double x[HS_LANE_NX][HS_LANES_MAX], dx[HS_LANE_NX][HS_LANES_MAX], u[HS_LANES_MAX];
  long branches[6] = {0};
  for (int trial = 0; trial < 400; ++trial) {
    double xs[HS_LANES_MAX][HS_LANE_NX];
    for (int l = 0; l < width; ++l) {
      const hs_model *ml = m[l];
      const double ps = ml->p_supply, amin = ml->actuator[0].p.angle_min,
                   amax = ml->actuator[0].p.angle_max;
      double *s = xs[l];
      s[LX_TH] = hs_test_uniform(&rs, amin - 0.05, amax + 0.05);
      s[LX_OM] = hs_test_uniform(&rs, -3.0, 3.0);
      /* a tenth of the pressures below atmospheric (and some below 1 Pa) */
      for (int j = LX_PA; j <= LX_PB; ++j) {
        const double r = hs_test_uniform(&rs, 0.0, 1.0);
        s[j] = r < 0.03  ? hs_test_uniform(&rs, -50.0, 1.0)
               : r < 0.1 ? hs_test_uniform(&rs, 1.0, HS_P_ATM)
                         : hs_test_uniform(&rs, HS_P_ATM, 1.2 * ps);
      }
      s[LX_COIL] = hs_test_uniform(&rs, -0.06, 0.06);
      s[LX_SP] = hs_test_uniform(&rs, -1.3, 1.3);
      s[LX_SR] = hs_test_uniform(&rs, -300.0, 300.0);
      u[l] = hs_test_uniform(&rs, -4.0, 4.0);
      for (int i = 0; i < HS_LANE_NX; ++i) x[i][l] = s[i];
      branches[0] += s[LX_PA] < HS_P_ATM;
      branches[1] += s[LX_PA] < 1.0;
      branches[2] += s[LX_TH] > amax;
      branches[3] += s[LX_TH] < amin;
      branches[4] += fabs(s[LX_SP]) > 1.0;
      branches[5] += fabs(u[l]) > ml->valve[0].command_max;
    }
    f(c, (const double(*)[HS_LANES_MAX])x, u, dx);
    for (int l = 0; l < width; ++l) {
      double ref[HS_LANE_NX];
      const double ul[2] = {u[l], 0.0};
      hs_plant_deriv(m[l], 0.0, xs[l], ul, ref, NULL);
      for (int i = 0; i < HS_LANE_NX; ++i) {
        if (memcmp(&ref[i], &dx[i][l], sizeof ref[i]) != 0)
          print_error("width %d trial %d lane %d state %d: lanes %.17g, scalar %.17g\n", width,
                      trial, l, i, dx[i][l], ref[i]);
        assert_memory_equal(&ref[i], &dx[i][l], sizeof ref[i]);
      }
    }
  }
  for (int b = 0; b < 6; ++b) assert_true(branches[b] > 0);
  for (int l = 0; l < width; ++l) {
    hs_sim_free(&sim[l]);
    hs_model_free(&m[l]);
  }
  free(c);
}

static void test_kernel_matches_derivative(void **state) {
  (void)state;
  int tested = 0;
  for (int w = 4; w <= 8; w += 4)
    if (cpu_width(w)) {
      kernel_matches(w);
      ++tested;
    }
  if (!tested) print_message("no AVX2 on this CPU: the lane kernels are not run\n");
}

/* n cases run alone and in lanes: records, summaries and errors identical. */
static void batch_equals_scalar(const hs_experiment_params *p, int n, int width,
                                hs_lanes_stats *st) {
  hs_experiment **a = calloc((size_t)n, sizeof *a), **b = calloc((size_t)n, sizeof *b);
  int *rc = calloc((size_t)n, sizeof *rc);
  hs_error *err = calloc((size_t)n, sizeof *err);
  assert_true(a && b && rc && err);
  for (int i = 0; i < n; ++i) {
    hs_error e = {0};
    assert_int_equal(hs_experiment_create(&p[i], &a[i], &e), HS_OK);
    assert_int_equal(hs_experiment_create(&p[i], &b[i], &e), HS_OK);
  }
  hs_experiment_run_lanes(b, n, width, rc, err, st);
  for (int i = 0; i < n; ++i) {
    hs_error e = {0};
    const int r = hs_experiment_run(a[i], &e);
    assert_int_equal(rc[i], r);
    assert_string_equal(err[i].msg, e.msg);
    const hs_record *ra = hs_experiment_record(a[i]), *rb = hs_experiment_record(b[i]);
    assert_int_equal(ra->nrow, rb->nrow);
    assert_memory_equal(ra->data, rb->data, sizeof(double) * (size_t)(ra->nrow * ra->ncol));
    assert_memory_equal(hs_experiment_state(a[i]), hs_experiment_state(b[i]),
                        sizeof(double) * HS_LANE_NX);
    if (r == HS_OK) {
      hs_summary sa, sb;
      hs_experiment_summary(a[i], &sa);
      hs_experiment_summary(b[i], &sb);
      sa.wall_time = sb.wall_time = 0.0;
      assert_memory_equal(&sa, &sb, sizeof sa);
    }
    hs_experiment_free(&a[i]);
    hs_experiment_free(&b[i]);
  }
  free(a), free(b), free(rc), free(err);
}

static void test_lanes_equal_scalar(void **state) {
  (void)state;
  enum { N = 13 };
  hs_experiment_params p[N];
  uint64_t rs = 7;
  for (int i = 0; i < N; ++i) {
    p[i] = rig(0.25);
    p[i].plant = varied_plant(i, &rs);
    if (i == 5) p[i].solver.method = HS_METHOD_RK4; /* another grid: its own group */
    if (i == 6) p[i].sense.pot_noise[0] = 1e-3;    /* the instruments' noise stream */
  }
  for (int w = 4; w <= 8; w += 4) {
    if (!cpu_width(w)) continue;
    hs_lanes_stats st;
    batch_equals_scalar(p, N, w, &st);
    assert_int_equal(st.in_lanes, N);
    assert_int_equal(st.left + st.alone, 0);
  }
}

/* A case whose joint overshoots into its end stop leaves its lane; a case whose step is
 * too long for its chambers fails at the start as alone; another solver runs alone, and
 * so does the default (auto: AB3 here, which the lanes do not step). */
static void test_events_and_failures_leave_lanes(void **state) {
  (void)state;
  enum { N = 6 };
  hs_experiment_params p[N];
  for (int i = 0; i < N; ++i) p[i] = rig(0.25);
  p[1].control.joint[0].kp = 30.0; /* overshoots the 18 deg step to 20.1 deg */
  p[1].plant.actuator[0].angle_max = 19.0 * HS_DEG;
  p[3].plant.actuator[0].dead_volume = 1e-9; /* a chamber mode far too fast for 10 us */
  p[3].plant.actuator[0].displacement = 1e-7;
  p[4].solver.method = HS_METHOD_DOPRI5;
  p[5].solver.method = HS_METHOD_AUTO;
  for (int w = 4; w <= 8; w += 4) {
    if (!cpu_width(w)) continue;
    hs_lanes_stats st;
    batch_equals_scalar(p, N, w, &st);
    assert_int_equal(st.left, 1);
    assert_int_equal(st.alone, 3);
    assert_int_equal(st.in_lanes, N - 4);
  }
  /* the failing case's own error, as hs_experiment_run gives it */
  hs_experiment *e = NULL;
  hs_error err = {0};
  assert_int_equal(hs_experiment_create(&p[3], &e, &err), HS_OK);
  int rc = 0;
  hs_experiment_run_lanes(&e, 1, cpu_width(4) ? 4 : 1, &rc, &err, NULL);
  assert_int_not_equal(rc, HS_OK);
  assert_non_null(strstr(err.msg, "too long"));
  hs_experiment_free(&e);
}

static void test_choose(void **state) {
  (void)state;
  int w;
  const char *isa;
  hs_error err = {0};
  assert_int_equal(hs_lanes_choose(1, &w, &isa, &err), HS_OK);
  assert_int_equal(w, 1);
  assert_string_equal(isa, "scalar");
  assert_int_equal(hs_lanes_choose(3, &w, &isa, &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "lanes = 3"));
  setenv("HSCARA_ISA", "scalar", 1);
  assert_int_equal(hs_lanes_choose(0, &w, &isa, &err), HS_OK);
  assert_int_equal(w, 1);
  assert_string_equal(isa, "scalar");
  setenv("HSCARA_ISA", "sse9", 1);
  assert_int_equal(hs_lanes_choose(0, &w, &isa, &err), HS_EINVAL);
  assert_non_null(strstr(err.msg, "HSCARA_ISA = \"sse9\""));
  unsetenv("HSCARA_ISA");
  assert_int_equal(hs_lanes_choose(0, &w, &isa, &err), HS_OK);
  assert_true(w == 1 || w == 4 || w == 8);
}

/* A sweep in lanes stores what a sweep one case at a time stores. */
static void sweep_into(const hs_study *s, const char *db, int lanes, hs_sweep_stats *st) {
  hs_sweep_options o;
  memset(&o, 0, sizeof o);
  o.db_path = db;
  o.jobs = 2;
  o.fresh = 1;
  o.lanes = lanes;
  hs_error err = {0};
  int rc = hs_sweep_run(s, &o, st, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
}

static void test_sweep_in_lanes(void **state) {
  (void)state;
  char dir[256];
  assert_int_equal(hs_test_scratch_make(dir, sizeof dir, "ensemble"), 0);
  const char *text = "format: 1\nname: lanes13\nscenario: rig-p2\nset:\n  solver.duration_s: 0.2\n"
                     "monte_carlo:\n  count: 13\n  seed: 3\n  keys:\n"
                     "    valves.rated_flow_m3_s: {dist: uniform, min: 2.5e-4, max: 4e-4}\n"
                     "    control.joint1.kp: {dist: uniform, min: 5, max: 30}\n"
                     "    plant.actuator1.angle_max_rad: {dist: uniform, min: 0.33, max: 0.5}\n"
                     "metrics: [t_settle, peak_torque1, min_chamber_pressure, hydraulic_energy, "
                     "rms_path_error, peak_joint_speed1]\n";
  hs_study s;
  hs_error err = {0};
  int rc = hs_study_read_string(text, "lanes13.yaml", NULL, &s, &err);
  if (rc) print_error("%s\n", err.msg);
  assert_int_equal(rc, HS_OK);
  char a[300], b[300];
  snprintf(a, sizeof a, "%s/lanes.db", dir);
  snprintf(b, sizeof b, "%s/scalar.db", dir);
  hs_sweep_stats st;
  sweep_into(&s, a, 0, &st);
  assert_int_equal(st.ran, 13);
  sweep_into(&s, b, 1, &st);
  assert_int_equal(st.lanes, 1);
  assert_string_equal(st.isa, "scalar");
  hs_study_db *da = NULL, *db = NULL;
  assert_int_equal(hs_db_open(a, &s, 0, &da, &err), HS_OK);
  assert_int_equal(hs_db_open(b, &s, 0, &db, &err), HS_OK);
  long stops = 0;
  for (long id = 0; id < 13; ++id) {
    hs_case_result ra, rb;
    double xa[HS_STUDY_MAX_KEYS], xb[HS_STUDY_MAX_KEYS];
    assert_int_equal(hs_db_lookup(da, id, &ra, xa, &err), 1);
    assert_int_equal(hs_db_lookup(db, id, &rb, xb, &err), 1);
    assert_int_equal(ra.status, rb.status);
    assert_string_equal(ra.message, rb.message);
    for (int k = 0; k < HS_STUDY_MAX_METRICS; ++k) {
      const double va = ra.metrics[k], vb = rb.metrics[k];
      assert_true(memcmp(&va, &vb, sizeof va) == 0 || (isnan(va) && isnan(vb)));
    }
    stops += ra.status != HS_CASE_OK;
  }
  (void)stops;
  hs_db_close(&da);
  hs_db_close(&db);
  hs_study_free(&s);
  hs_test_scratch_remove(dir);
}

int main(void) {
  const struct CMUnitTest tests[] = {
      cmocka_unit_test(test_kernel_matches_derivative),
      cmocka_unit_test(test_lanes_equal_scalar),
      cmocka_unit_test(test_events_and_failures_leave_lanes),
      cmocka_unit_test(test_choose),
      cmocka_unit_test(test_sweep_in_lanes),
  };
  return cmocka_run_group_tests(tests, NULL, NULL);
}
