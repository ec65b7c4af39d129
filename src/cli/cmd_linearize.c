/* hscara linearize: the plant (or the closed joint loops) as a linear model about an
 * operating point; modes with names, the RK4 step bound, A B C D and Bode plots. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "cli.h"
#include "io/outfile.h"
#include "hscara/linearize.h"
#include "hscara/plant.h"
#include "hscara/valve.h"
#include "hscara/plot.h"

enum { OPT_SET = 1, OPT_AT, OPT_CLOSED, OPT_OUT, OPT_QUIET, OPT_NOFIG };

static const hs_cli_option options[] = {{"set", 's', 1, OPT_SET},
                                        {"at", 't', 1, OPT_AT},
                                        {"closed-loop", 'c', 0, OPT_CLOSED},
                                        {"output", 'o', 1, OPT_OUT},
                                        {"quiet", 'q', 0, OPT_QUIET},
                                        {"no-figures", 0, 0, OPT_NOFIG},
                                        {NULL, 0, 0, 0}};

#define NF 240 /* Bode frequencies, log-spaced */
#define F_LO 0.1 /* Hz */
#define F_HI 2000.0

/* One frequency response of the Bode figure: output / input of the open or closed loop. */
typedef struct bode_tf {
  int closed;
  const char *input, *output;
  double mag[NF], phase[NF];
} bode_tf;

static void print_modes(const char *name, const hs_linear *l, const hs_mode *md, int n,
                        double dt) {
  char kind[160];
  if (l->kind != HS_LINEAR_CLOSED_LOOP) snprintf(kind, sizeof kind, "plant");
  else if (l->ts > 0.0)
    snprintf(kind, sizeof kind, "closed loop, the controller as configured (sampled: the map "
             "over one period of %.4g s, %d controller states)", l->ts, l->nx - l->n_plant);
  else
    snprintf(kind, sizeof kind, "closed loop, the controller as configured (continuous, %d "
             "controller states)", l->nx - l->n_plant);
  printf("linearize %s: %s about %s (t = %.6g s): %d states, %d inputs, %d outputs\n", name,
         kind, l->t > 0.0 ? "the state of the run" : "the initial state", l->t, l->nx, l->nu,
         l->ny);
  printf("  %4s  %-34s %-24s %11s %8s  %s\n", "mode", "name", "eigenvalue (1/s)",
         "f_n (Hz)", "zeta (-)", "state taking part most (share)");
  for (int k = 0; k < n; ++k) {
    char ev[40], z[16];
    if (!isfinite(md[k].re)) snprintf(ev, sizeof ev, "-inf (1-sample delay)");
    else if (md[k].im > 0.0) snprintf(ev, sizeof ev, "%.5g +- %.5gi", md[k].re, md[k].im);
    else snprintf(ev, sizeof ev, "%.5g", md[k].re);
    if (isnan(md[k].zeta)) snprintf(z, sizeof z, "-");
    else snprintf(z, sizeof z, "%.4f", md[k].zeta);
    printf("  %4d  %-34s %-24s %11.5g %8s  %s (%.0f %%)\n", k + 1, md[k].label, ev, md[k].freq,
           z, l->states[md[k].dominant].name, 100.0 * md[k].participation);
  }
  if (l->ts > 0.0) {
    int unstable = 0;
    for (int k = 0; k < n; ++k) unstable += md[k].re > 0.0;
    if (unstable)
      printf("sampled closed loop: UNSTABLE, %d mode%s with its multiplier outside the unit "
             "circle (Re(lambda) > 0)", unstable, unstable == 1 ? "" : "s");
    else
      printf("sampled closed loop: stable, every multiplier inside the unit circle");
    printf("; modes above the Nyquist frequency %.5g Hz appear at their alias\n", 0.5 / l->ts);
    return;
  }
  int fast = -1;
  double fmax = -1.0;
  for (int k = 0; k < n; ++k)
    if (hypot(md[k].re, md[k].im) > fmax) {
      fmax = hypot(md[k].re, md[k].im);
      fast = k;
    }
  int lim;
  double h = hs_linear_rk4_max_step(md, n, &lim);
  if (fast >= 0)
    printf("fastest eigenvalue: |lambda| = %.5g 1/s (mode %d, %s)\n", fmax, fast + 1,
           md[fast].label);
  if (isfinite(h))
    printf("largest stable RK4 step: %.4g s (set by mode %d, %s; the scenario's dt is %.4g s%s)\n",
           h, lim + 1, md[lim].label, dt, dt > h ? ": too long" : "");
  else printf("largest stable RK4 step: no bound (no mode with Re(lambda) < 0)\n");
}

/* A valve input below the goal of docs/control.md 9 (GM >= 6 dB, PM >= 45 deg): what sets
 * its crossover, in numbers: the joint's PD, the valve's lag and the sample-and-hold's
 * phase at the crossover frequency (a hold of h lags by 180 f h deg). */
#define GOAL_GM_DB 6.0
#define GOAL_PM_DEG 45.0
static void print_margin_reason(const hs_experiment_params *p, int i, const hs_margins *mg) {
  if (mg->gain_margin_db >= GOAL_GM_DB && mg->phase_margin_deg >= GOAL_PM_DEG) return;
  const double f = isfinite(mg->phase_margin_freq) ? mg->phase_margin_freq : mg->gain_margin_freq;
  hs_model *m = NULL;
  hs_error err = {0};
  double tau = NAN;
  int compliant = 0;
  if (hs_model_create(&p->plant, &m, &err) == HS_OK) {
    tau = hs_valve_lag_time(&m->valve[i]);
    compliant = m->compliant;
  }
  hs_model_free(&m);
  const hs_pid_params *pd = &p->control.joint[i];
  const double h = p->control.sample_period > 0.0 ? p->control.sample_period : p->solver.dt;
  const int lqg = i == 0 && p->control.motion.damping.enabled;
  printf("         u%d below the goal (gain >= %g dB, phase >= %g deg): %sjoint %d's PD "
         "(kp %g, Td %g s) crosses over at %.3g Hz, where the valve's lag (%.3g ms) takes "
         "%.0f deg and the sample-and-hold (%g s) %.0f deg%s\n",
         i + 1, GOAL_GM_DB, GOAL_PM_DEG, lqg ? "the twist LQG with " : "", i + 1, pd->kp, pd->td,
         f, 1e3 * tau, atan(2.0 * HS_PI * f * tau) * 180.0 / HS_PI, h, 180.0 * f * h,
         i == 0 && compliant && !lqg
             ? ": the scenario's own gains (the lqg and full schemes, whose LQG takes over "
               "joint 1's feedback, meet the goal)"
             : "");
}

/* Gain, phase and disk margins with the loop broken at each valve input in turn. */
static void print_margins(const char *name, const hs_experiment_params *p, double at) {
  printf("margins at each valve input (the loop broken there, the other closed; L = -G from "
         "the command applied to the controller's):\n");
  printf("  %-6s %12s %10s %12s %10s %8s %10s %10s\n", "input", "gain (dB)", "at (Hz)",
         "phase (deg)", "at (Hz)", "disk a", "disk dB", "disk deg");
  for (int i = 0; i < p->plant.arm.joints; ++i) { /* one joint: valve 1 only */
    hs_error err = {0};
    hs_linear *lb = NULL;
    hs_margins mg;
    int rc = hs_linearize_experiment(p, at, 2 + i, &lb, &err);
    if (!rc) rc = hs_linear_margins(lb, 0.01, 1e5, &mg, &err);
    hs_linear_free(&lb);
    if (rc) {
      printf("  u%d     not available: %s\n", i + 1, err.msg);
      continue;
    }
    printf("  u%-5d %12.4g %10.4g %12.4g %10.4g %8.4f %10.4g %10.4g\n", i + 1, mg.gain_margin_db,
           mg.gain_margin_freq, mg.phase_margin_deg, mg.phase_margin_freq, mg.disk_alpha,
           mg.disk_gain_db, mg.disk_phase_deg);
    print_margin_reason(p, i, &mg);
  }
  (void)name;
}

static int write_outputs(const char *dir, const char *name, const hs_linear *l,
                         const hs_mode *md, int n, char *list, size_t list_n, hs_error *err) {
  const char *kind = l->kind == HS_LINEAR_CLOSED_LOOP ? "closed" : "open";
  char path[4096];
  int rc;
  size_t used = 0;
#define LISTED(p)                                                                             \
  do {                                                                                        \
    int w_ = snprintf(list + used, list_n - used, "%s%s", used ? ", " : "", p);               \
    if (w_ > 0 && (size_t)w_ < list_n - used) used += (size_t)w_;                             \
  } while (0)
  snprintf(path, sizeof path, "%s/%s.%s.mat", dir, name, kind);
  if ((rc = hs_linear_write_mat(path, l, md, n, err))) return rc;
  LISTED(path);
  static const char mats[4] = {'A', 'B', 'C', 'D'};
  for (int k = 0; k < 4; ++k) {
    snprintf(path, sizeof path, "%s/%s.%s.%c.csv", dir, name, kind, mats[k]);
    if ((rc = hs_linear_write_csv(path, l, mats[k], err))) return rc;
    LISTED(path);
  }
  snprintf(path, sizeof path, "%s/%s.%s.modes.csv", dir, name, kind);
  if ((rc = hs_linear_write_modes_csv(path, l, md, n, err))) return rc;
  LISTED(path);
#undef LISTED
  return HS_OK;
}

/* The Bode figure's responses (open: valve command -> spool, -> joint angle; closed:
 * set point -> joint angle), as CSV and (figures) PNG. */
static int write_bode(const char *dir, const char *name, const hs_linear *open,
                      const hs_linear *closed, int figures, char *list, size_t list_n,
                      hs_error *err) {
  static const struct {
    int closed;
    const char *input, *output;
  } which[6] = {{0, "u1", "spool1"},         {0, "u2", "spool2"},
                {0, "u1", "theta1"},         {0, "u2", "theta2"},
                {1, "theta1_ref", "theta1"}, {1, "theta2_ref", "theta2"}};
  bode_tf *tf = calloc(6, sizeof *tf);
  double *f = malloc(NF * sizeof *f), *lf = malloc(NF * sizeof *lf);
  double *table = malloc((size_t)NF * 13 * sizeof *table);
  double *db = malloc((size_t)6 * NF * sizeof *db);
  hs_record_column cols[13];
  char cname[13][40];
  int rc = HS_OK;
  if (!tf || !f || !lf || !table || !db) {
    rc = hs_error_set(err, HS_ENOMEM, "linearize: out of memory for the Bode plots");
    goto done;
  }
  for (int k = 0; k < NF; ++k) {
    lf[k] = log10(F_LO) + (log10(F_HI) - log10(F_LO)) * k / (NF - 1);
    f[k] = pow(10.0, lf[k]);
  }
  cols[0] = (hs_record_column){"f_Hz", "Hz", "frequency"};
  /* a plant with one joint (plant.arm.joints = 1) has no joint-2 responses */
  const int nj = hs_linear_output_index(open, "theta2") >= 0 ? 2 : 1;
  int nc = 1;
  for (int j = 0; j < 6; ++j) {
    if (j % 2 >= nj) continue;
    const hs_linear *l = which[j].closed ? closed : open;
    tf[j].closed = which[j].closed;
    tf[j].input = which[j].input;
    tf[j].output = which[j].output;
    rc = hs_linear_freq_response(l, hs_linear_input_index(l, which[j].input),
                                 hs_linear_output_index(l, which[j].output), f, NF, tf[j].mag,
                                 tf[j].phase, err);
    if (rc) goto done;
    snprintf(cname[nc], sizeof cname[0], "%s_%s_dB", which[j].output, which[j].input);
    snprintf(cname[nc + 1], sizeof cname[0], "%s_%s_deg", which[j].output, which[j].input);
    cols[nc] = (hs_record_column){cname[nc], "dB", "20 log10 |G| (output unit per input unit)"};
    cols[nc + 1] = (hs_record_column){cname[nc + 1], "deg", "phase of G"};
    for (int k = 0; k < NF; ++k) db[j * NF + k] = 20.0 * log10(tf[j].mag[k]);
    for (int k = 0; k < NF; ++k) {
      table[k * 13 + nc] = db[j * NF + k];
      table[k * 13 + nc + 1] = tf[j].phase[k];
    }
    nc += 2;
  }
  for (int k = 0; k < NF; ++k) table[k * 13] = f[k];
  char path[4096];
  snprintf(path, sizeof path, "%s/%s.bode.csv", dir, name);
  hs_table t = {nc, NF, cols, table, 13, 1};
  if ((rc = hs_write_csv(path, &t, err))) goto done;
  size_t used = strlen(list);
  snprintf(list + used, list_n - used, ", %s", path);
  if (figures) {
    /* units in the titles: a three-column grid leaves no room for y labels */
    static const char *const titles[3] = {"gain spool/u (dB re 1/V), open loop",
                                          "gain theta/u (dB re 1 rad/V), open loop",
                                          "gain theta/theta_sp (dB), closed loop"};
    static const char *const ptitles[3] = {"phase spool/u (deg), open loop",
                                           "phase theta/u (deg), open loop",
                                           "phase theta/theta_sp (deg), closed loop"};
    static const char *const ylab_mag[3] = {"dB", "dB", "dB"};
    hs_series s[12];
    hs_panel p[6];
    for (int c = 0; c < 3; ++c) {
      for (int i = 0; i < nj; ++i) {
        int j = 2 * c + i;
        s[2 * c + i] = (hs_series){lf, db + j * NF, NF, i ? "joint 2" : "joint 1", 0, 1 + i};
        s[6 + 2 * c + i] = (hs_series){lf, tf[j].phase, NF, i ? "joint 2" : "joint 1", 0, 1 + i};
      }
      p[c] = (hs_panel){titles[c], "frequency f (Hz)", ylab_mag[c], s + 2 * c, nj, 0};
      p[3 + c] = (hs_panel){ptitles[c], "frequency f (Hz)", "deg", s + 6 + 2 * c, nj, 0};
    }
    snprintf(path, sizeof path, "%s/%s.bode.png", dir, name);
    if ((rc = hs_plot_png_flags(path, 1500, 900, p, 6, 3, HS_PLOT_LOG_X, err))) goto done;
    used = strlen(list);
    snprintf(list + used, list_n - used, ", %s", path);
  }
done:
  free(tf);
  free(f);
  free(lf);
  free(table);
  free(db);
  return rc;
}

static int linearize_main(int argc, char **argv) {
  hs_cli_parser ps = {argc, argv, 1, 0, "linearize"};
  hs_cli_scenario sc = {NULL, (const char **)argv, 0};
  const char *out_dir = "out", *arg;
  double at = 0.0;
  int closed = 0, quiet = 0, figures = 1, id;
  while ((id = hs_cli_next(&ps, options, &arg)) != HS_CLI_END) {
    int taken = hs_cli_scenario_arg(&sc, "linearize", id, OPT_SET, arg);
    if (taken < 0) return HS_EXIT_USAGE;
    if (taken) continue;
    switch (id) {
    case 'h': fputs(hs_cmd_linearize.usage, stdout); return HS_EXIT_OK;
    case OPT_AT: {
      char *end;
      errno = 0;
      at = strtod(arg, &end);
      if (end == arg || *end || errno || !(at >= 0.0) || !isfinite(at)) {
        hs_cli_error("linearize", "--at %s: expected a time >= 0 in s", arg);
        return HS_EXIT_USAGE;
      }
      break;
    }
    case OPT_CLOSED: closed = 1; break;
    case OPT_OUT: out_dir = arg; break;
    case OPT_QUIET: quiet = 1; break;
    case OPT_NOFIG: figures = 0; break;
    default: return HS_EXIT_USAGE;
    }
  }
  if (!*out_dir) {
    hs_cli_error("linearize", "--output: empty directory name");
    return HS_EXIT_USAGE;
  }
  hs_experiment_params p;
  char name[256];
  int rc = hs_cli_load("linearize", &sc, &p, name, sizeof name);
  if (rc) return rc;
  /* the output directory first, so that a long run to --at is not lost */
  hs_outdir od; /* taken away again if nothing could be written into it */
  if (hs_outdir_make(&od, out_dir) != 0) {
    hs_cli_error("linearize", "%s: cannot create the output directory: %s", out_dir,
                 strerror(errno));
    return HS_EXIT_USAGE;
  }

  hs_error err = {0};
  hs_linear *lo = NULL, *lc = NULL;
  rc = hs_linearize_experiment(&p, at, 0, &lo, &err);
  if (!rc) rc = hs_linearize_experiment(&p, at, 1, &lc, &err);
  if (rc) {
    hs_param_qualify_message(err.msg, sizeof err.msg);
    hs_cli_error("linearize", "%s: %s", name, err.msg);
    hs_linear_free(&lo);
    hs_linear_free(&lc);
    hs_outdir_undo(&od);
    return rc == HS_EINVAL || rc == HS_EUNREACHABLE ? HS_EXIT_USAGE : HS_EXIT_SIM;
  }
  const hs_linear *l = closed ? lc : lo;
  hs_mode *md = malloc((size_t)l->nx * sizeof *md);
  int n = 0, status = HS_EXIT_OK;
  char list[8192] = "";
  if (!md || hs_linear_modes(l, md, &n, &err)) {
    hs_cli_error("linearize", "%s: %s", name, md ? err.msg : "out of memory");
    status = HS_EXIT_SIM;
  } else {
    if (!quiet) print_modes(name, l, md, n, p.solver.dt);
    if (closed && !quiet) print_margins(name, &p, at);
    if (write_outputs(out_dir, name, l, md, n, list, sizeof list, &err) ||
        write_bode(out_dir, name, lo, lc, figures, list, sizeof list, &err)) {
      hs_cli_error("linearize", "%s", err.msg);
      status = HS_EXIT_USAGE;
    } else if (!quiet) {
      printf("wrote %s\n", list);
    }
  }
  free(md);
  hs_linear_free(&lo);
  hs_linear_free(&lc);
  if (status != HS_EXIT_OK) hs_outdir_undo(&od);
  if (fflush(stdout) != 0 || ferror(stdout)) {
    hs_cli_error("linearize", "stdout: write failed");
    return HS_EXIT_USAGE;
  }
  return status;
}

const hs_cli_command hs_cmd_linearize = {
    "linearize", "linear model about an operating point: modes, RK4 step bound, Bode plots",
    "usage: hscara linearize [SCENARIO|NAME] [--set KEY=VALUE ...] [--at T] [--closed-loop]\n"
    "                        [-o DIR] [--no-figures] [--quiet]\n"
    "\n"
    "Linearises the plant (valve commands -> states) about the scenario's initial state\n"
    "(valves closed), or about the state its run reaches at time T with the commands held\n"
    "then, by central differences of the plant derivative (a step per state from its\n"
    "scale). --closed-loop linearises the closed loop with the controller as the scenario\n"
    "configures it (PID, set-point modification on an ideal camera, feed-forward, pre-\n"
    "compensation, twist estimator, LQG damping): sampled control as its map over one\n"
    "controller period (modes from its multipliers, lambda = log(mu)/h), continuous control\n"
    "as an ODE; inputs the joint reference offsets (rad); slow measurements (a camera with\n"
    "a frame rate, latency or noise, the twist sensor) held. It also prints the gain,\n"
    "phase and disk margins with the loop broken at each valve input, and for an input\n"
    "below the goal (gain >= 6 dB, phase >= 45 deg) the reason: the joint's PD, its\n"
    "crossover and the phase the valve's lag and the hold take there. Prints every mode:\n"
    "its name (the\n"
    "group of states taking part most: column torsion K, chamber I hydraulic, spool I,\n"
    "...), eigenvalue (1/s), natural frequency (Hz), damping ratio and the state with the\n"
    "largest participation factor; then the fastest eigenvalue and the largest RK4 step\n"
    "that is stable for every decaying mode. Writes into DIR, KIND being open or closed:\n"
    "  NAME.KIND.mat         A, B, C, D, names and units of states, inputs and outputs,\n"
    "                        the operating point x0, u0, t and the modes\n"
    "  NAME.KIND.A.csv ...D  each matrix with row and column names, units in '#' lines\n"
    "  NAME.KIND.modes.csv   mode,label,re_1_s,im_1_s,freq_Hz,zeta,dominant_state,...\n"
    "  NAME.bode.csv         f_Hz and gain (dB) and phase (deg) of u -> spool and u -> theta\n"
    "                        (open loop) and theta_sp -> theta (closed loop), both joints,\n"
    "                        0.1 to 2000 Hz\n"
    "  NAME.bode.png         the same as Bode plots\n"
    "\n"
    "  SCENARIO             a YAML file, or a built-in name (hscara list)\n"
    "  -s, --set K=V        override one key (see hscara params); repeatable\n"
    "  -t, --at T           operating point: the state at T seconds of the run (default 0:\n"
    "                       the initial state)\n"
    "  -c, --closed-loop    modes and matrices of the closed loop (default: the plant)\n"
    "  -o, --output DIR     output directory, created if needed (its parent must exist;\n"
    "                       default: out)\n"
    "      --no-figures     no PNG\n"
    "  -q, --quiet          print nothing but errors\n"
    "  -h, --help           this text\n"
    "\n"
    "Files are written to temporaries and renamed: an error leaves no partial file.\n"
    "exit status: 0 ok, 1 the run to T failed, 2 usage or input error.\n",
    linearize_main};
