/* Example 2: run a built-in scenario and read its record.
 *
 * Runs "arm-step" (paper 001's joint step on a rigid support, PD control, 0.8 s) through
 * the experiment API, the same path as `hscara run arm-step`, then reads the record
 * column by column by name and prints the final joint angles against their references
 * and the summary's peak torques and settling time. Checks every row against two closed
 * forms, with the constants taken from the scenario: the vane actuator's torque law
 * (torque1 = D_M (pa1 - pb1) of the recorded chamber pressures) and the planar two-link
 * kinematics (x_ee, y_ee from theta1, theta2 and the link lengths; the support is rigid).
 * Exits 1 if either fails.
 *
 * Build: cc run_scenario.c $(pkg-config --cflags --libs hscara) -o run_scenario */
#include <math.h>
#include <stdio.h>

#include <hscara/hscara.h>

/* The value of column `name` in row `row` (the record is row-major). */
static double cell(const hs_record *r, long row, const char *name) {
  int j = hs_record_column_index(name);
  return j < 0 ? NAN : r->data[row * r->ncol + j];
}

int main(void) {
  hs_experiment_params p;
  if (hs_experiment_preset("arm-step", &p)) return 2;
  hs_error err = {HS_OK, ""};
  hs_experiment *e = NULL;
  if (hs_experiment_create(&p, &e, &err) || hs_experiment_run(e, &err)) {
    fprintf(stderr, "run_scenario: %s: %s\n", hs_status_name(err.code), err.msg);
    hs_experiment_free(&e);
    return 1;
  }
  const hs_record *r = hs_experiment_record(e);
  const long last = r->nrow - 1;
  printf("arm-step: %ld rows x %d columns, t = 0 .. %.4g s\n", r->nrow, r->ncol,
         cell(r, last, "t"));
  for (int i = 1; i <= 2; ++i) {
    char th[16], ref[16];
    snprintf(th, sizeof th, "theta%d", i);
    snprintf(ref, sizeof ref, "theta%d_ref", i);
    printf("  joint %d: final %.5f rad, reference %.5f rad\n", i, cell(r, last, th),
           cell(r, last, ref));
  }
  hs_summary s;
  hs_experiment_summary(e, &s);
  printf("  peak torque: joint 1 %.1f N m, joint 2 %.1f N m; settled after %.3f s\n",
         s.peak_torque[0], s.peak_torque[1], s.t_settle);

  /* torque law T = D_M (pa - pb): gauge or absolute pressures give the same difference */
  const double dm = p.plant.actuator[0].displacement; /* m^3/rad */
  double worst = 0.0;
  for (long k = 0; k < r->nrow; ++k) {
    double t_law = dm * (cell(r, k, "pa1") - cell(r, k, "pb1"));
    double d = fabs(cell(r, k, "torque1") - t_law) / (1.0 + fabs(t_law));
    if (d > worst) worst = d;
  }
  int ok_torque = worst < 1e-12;
  printf("check: torque1 = D_M (pa1 - pb1) on every row (worst relative %.2g): %s\n", worst,
         ok_torque ? "ok" : "FAILED");
  /* planar two-link kinematics on the rigid support (no twist), from the link lengths:
   * EE = A + a1 (cos th1, sin th1) + a2 (cos(th1 + th2), sin(th1 + th2)) */
  const hs_arm_params *arm = &p.plant.arm;
  double worst_fk = 0.0;
  for (long k = 0; k < r->nrow; ++k) {
    double th1 = cell(r, k, "theta1"), th2 = cell(r, k, "theta2");
    double x = arm->base_radius * cos(arm->base_angle) + arm->link_length[0] * cos(th1) +
               arm->link_length[1] * cos(th1 + th2);
    double y = arm->base_radius * sin(arm->base_angle) + arm->link_length[0] * sin(th1) +
               arm->link_length[1] * sin(th1 + th2);
    double d = hypot(cell(r, k, "x_ee") - x, cell(r, k, "y_ee") - y);
    if (d > worst_fk) worst_fk = d;
  }
  int ok_fk = worst_fk < 1e-9;
  printf("check: x_ee, y_ee = two-link kinematics of theta1, theta2 (worst %.2g m): %s\n",
         worst_fk, ok_fk ? "ok" : "FAILED");
  hs_experiment_free(&e);
  return ok_torque && ok_fk ? 0 : 1;
}
