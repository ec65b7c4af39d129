/* hscara compare: every motion-control scheme on the same plant and the same moves, as one
 * table (Markdown), the goals of docs/control.md judged, the deboning cycle cycle by
 * cycle, and one figure per move (paths, twist, path errors). */
#define _POSIX_C_SOURCE 200809L /* open_memstream */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "cli.h"
#include "compare_robust.h"
#include "io/outfile.h"
#include "io/yamltree.h"
#include "hscara/metrics.h"
#include "hscara/plot.h"

enum { OPT_OUT = 1, OPT_NO_FIGURES, OPT_QUIET, OPT_SET, OPT_MISMATCH, OPT_ROBUST, OPT_JOBS,
       OPT_MOVES, OPT_SCHEMES, OPT_CYCLES, OPT_CYCLE_TABLES, OPT_UPDATE_DOC };

static const hs_cli_option options[] = {{"output", 'o', 1, OPT_OUT},
                                        {"no-figures", 0, 0, OPT_NO_FIGURES},
                                        {"quiet", 'q', 0, OPT_QUIET},
                                        {"set", 's', 1, OPT_SET},
                                        {"mismatch", 0, 1, OPT_MISMATCH},
                                        {"robustness", 0, 0, OPT_ROBUST},
                                        {"jobs", 'j', 1, OPT_JOBS},
                                        {"moves", 0, 1, OPT_MOVES},
                                        {"schemes", 0, 1, OPT_SCHEMES},
                                        {"cycles", 0, 1, OPT_CYCLES},
                                        {"cycle-tables", 0, 1, OPT_CYCLE_TABLES},
                                        {"update-doc", 0, 1, OPT_UPDATE_DOC},
                                        {NULL, 0, 0, 0}};

/* The deviations every run of the table gets, after its scheme: --set changes (known to
 * the controller) and the lines of the --mismatch file (the plant differs from what the
 * controller believes: its belief keeps the move's own value of each key). */
#define MAX_CHANGES 64
typedef struct change {
  char text[512];  /* KEY=VALUE or KEY*=FACTOR */
  char where[300]; /* file:line or "--set" */
  int mismatch;    /* 1: the plant only */
  int cycle_only;  /* 1: a key of the repeated cycle's learning (applied to the cycle moves) */
} change;
static change g_changes[MAX_CHANGES];
static int g_nchanges;
static int g_cycles; /* --cycles N: the cycle moves' count of cycles (0: the preset's) */

/* --cycles N on a cycle move: N cycles, the run as much longer as the cycles are more
 * (the preset's time after its last cycle kept). */
static void set_cycles(hs_experiment_params *p) {
  if (g_cycles <= 0 || p->traj.kind != HS_TRAJ_CYCLE) return;
  const double period = p->traj.cycle.pitch / p->traj.cycle.conveyor_speed;
  p->solver.duration += (g_cycles - p->traj.cycle.count) * period;
  p->traj.cycle.count = g_cycles;
}

static int add_change(const char *text, size_t len, const char *where, int mismatch) {
  if (g_nchanges == MAX_CHANGES) {
    hs_cli_error("compare", "%s: more than %d changes", where, MAX_CHANGES);
    return HS_EXIT_USAGE;
  }
  if (len >= sizeof g_changes[0].text) {
    hs_cli_error("compare", "%s: a line of more than %zu characters", where,
                 sizeof g_changes[0].text - 1);
    return HS_EXIT_USAGE;
  }
  for (size_t k = 0; k < len; ++k)
    if (((unsigned char)text[k] < 0x20 && text[k] != '\t') || text[k] == '`') {
      hs_cli_error("compare", "%s: '%.*s': a control character or backquote in the change",
                   where, (int)len, text);
      return HS_EXIT_USAGE;
    }
  change *c = &g_changes[g_nchanges++];
  memcpy(c->text, text, len);
  c->text[len] = '\0';
  snprintf(c->where, sizeof c->where, "%s", where);
  c->mismatch = mismatch;
  /* the learning of the repeated cycle and its payload schedule apply to the cycle moves
   * only (the lines refuse them); everything else to every move */
  static const char *const learning[] = {"control.ilc.", "control.rls.",
                                         "traj.cycle.payload_file"};
  c->cycle_only = 0;
  for (int k = 0; k < 3; ++k) c->cycle_only |= strncmp(c->text, learning[k], strlen(learning[k])) == 0;
  return HS_EXIT_OK;
}

/* A --mismatch file: one KEY=VALUE or KEY*=FACTOR per line, '#' comments, blank lines;
 * keys plant.* and traj.cycle.cut_force_N. */
static int read_mismatch(const char *path) {
  hs_yt_limits lim;
  hs_yt_limits_default(&lim, "a mismatch file", "a mismatch");
  lim.max_bytes = 64u << 10;
  char *text = NULL;
  size_t len = 0;
  hs_error err = {0};
  if (hs_yt_read_file(path, &lim, &text, &len, &err)) {
    hs_cli_error("compare", "--mismatch %s", err.msg);
    return HS_EXIT_USAGE;
  }
  int rc = HS_EXIT_OK, line = 0, any = 0;
  for (size_t i = 0; i < len && rc == HS_EXIT_OK;) {
    size_t j = i;
    while (j < len && text[j] != '\n') ++j;
    ++line;
    size_t a = i, b = j;
    while (a < b && (text[a] == ' ' || text[a] == '\t')) ++a;
    const char *hash = memchr(text + a, '#', b - a);
    if (hash) b = (size_t)(hash - text);
    while (b > a && (text[b - 1] == ' ' || text[b - 1] == '\t' || text[b - 1] == '\r')) --b;
    char where[300];
    snprintf(where, sizeof where, "%s:%d", path, line);
    for (size_t k = a; k < b && rc == HS_EXIT_OK; ++k)
      if ((unsigned char)text[k] < 0x20 && text[k] != '\t') {
        hs_cli_error("compare", "%s: a control character (byte %u) in the line", where,
                     (unsigned)(unsigned char)text[k]);
        rc = HS_EXIT_USAGE;
      }
    if (rc == HS_EXIT_OK && b > a) {
      const int plant = b - a > 6 && strncmp(text + a, "plant.", 6) == 0;
      const char *cut = "traj.cycle.cut_force_N";
      const int is_cut = b - a > strlen(cut) && strncmp(text + a, cut, strlen(cut)) == 0 &&
                         (text[a + strlen(cut)] == '=' || text[a + strlen(cut)] == '*' ||
                          text[a + strlen(cut)] == ' ');
      if (!plant && !is_cut) {
        hs_cli_error("compare", "%s: '%.*s': a mismatch is the plant differing from the "
                     "controller's model: keys plant.* and traj.cycle.cut_force_N (use --set "
                     "for changes the controller knows)", where, (int)(b - a), text + a);
        rc = HS_EXIT_USAGE;
      } else {
        rc = add_change(text + a, b - a, where, 1);
        any = 1;
      }
    }
    i = j + 1;
  }
  free(text);
  if (rc == HS_EXIT_OK && !any) {
    hs_cli_error("compare", "--mismatch %s: no KEY=VALUE line", path);
    rc = HS_EXIT_USAGE;
  }
  return rc;
}

/* Applies one change to p; a mismatch first fixes the controller's belief of the key at
 * p's value. */
static int apply_change(hs_experiment_params *p, const change *c, hs_error *err) {
  char key[512];
  const char *eq = strchr(c->text, '=');
  if (!eq) return hs_error_set(err, HS_EINVAL, "%s: '%s': not KEY=VALUE", c->where, c->text);
  size_t kl = (size_t)(eq - c->text);
  const int scale = kl > 0 && c->text[kl - 1] == '*';
  if (scale) --kl;
  while (kl > 0 && c->text[kl - 1] == ' ') --kl;
  memcpy(key, c->text, kl);
  key[kl] = '\0';
  const hs_param_info *info = hs_param_find(key);
  if (!info) {
    const char *near = hs_param_nearest(key);
    return hs_error_set(err, HS_EINVAL, "%s: unknown key '%s'%s%s%s", c->where, key,
                        near ? " (did you mean " : "", near ? near : "", near ? "?)" : "");
  }
  char value[2048], assignment[2700];
  int rc;
  if (c->mismatch) {
    char belief[600];
    if (info->type != HS_PARAM_DOUBLE)
      return hs_error_set(err, HS_EINVAL, "%s: %s: the controller's model takes numeric keys "
                          "only (it has the plant's structure)", c->where, key);
    snprintf(belief, sizeof belief, "control.model.%s",
             strcmp(key, "traj.cycle.cut_force_N") == 0 ? "cut_force_N" : key);
    const hs_param_info *bi = hs_param_find(belief);
    if (!bi) return hs_error_set(err, HS_EINVAL, "%s: %s has no belief key", c->where, key);
    if (hs_param_is_unset(p, bi)) {
      hs_param_format(p, info, value, sizeof value);
      snprintf(assignment, sizeof assignment, "%s=%s", belief, value);
      if ((rc = hs_param_set_where(p, assignment, c->where, err))) return rc;
    }
  }
  if (scale) {
    if (info->type != HS_PARAM_DOUBLE)
      return hs_error_set(err, HS_EINVAL, "%s: %s*=: scales numeric keys only", c->where, key);
    char *end = NULL;
    const char *f = eq + 1;
    while (*f == ' ') ++f;
    errno = 0;
    const double factor = strtod(f, &end);
    while (end && *end == ' ') ++end;
    if (end == f || !end || *end || errno || !isfinite(factor))
      return hs_error_set(err, HS_EINVAL, "%s: %s*=%s: the factor is not a number", c->where,
                          key, f);
    double v;
    memcpy(&v, (const char *)p + info->offset, sizeof v);
    char num[HS_FORMAT_DOUBLE_MAX + 1];
    num[hs_format_double(v * factor, num)] = '\0';
    snprintf(assignment, sizeof assignment, "%s=%s", key, num);
  } else {
    snprintf(assignment, sizeof assignment, "%s", c->text);
  }
  return hs_param_set_where(p, assignment, c->where, err);
}

/* The moves: a built-in scenario each, run with every scheme on top. */
typedef struct move {
  const char *preset, *id, *title;
  int cut_and_power_unit;  /* 1: a 50 N cutting force and a 10 L/min power unit with a 1 L
                              accumulator (plant.power_unit.*) */
} move;
static const move k_moves[] = {
    {"line-conventional", "paper", "paper 000's 0.47 m line at its set-point speed (5.5 m/s "
                                   "average, quintic, 85 ms)", 0},
    {"line-optimal", "optimal", "the same line at the planner's minimum time x 1.2 "
                                "(traj.line.scaling: optimal)", 0},
    {"deboning-pd", "cycle", "the deboning cycle, 5 parts at 100 parts/min", 0},
    {"deboning-pd", "cycle50", "the deboning cycle with a 50 N cutting force and a 10 L/min "
                               "power unit with a 1 L accumulator", 1},
};
#define NMOVES 4
#define MAX_SCHEMES 16

/* Goals (issue 11, docs/control.md). */
#define GOAL_PATH 5e-3       /* m, during the move */
#define GOAL_END 1e-3        /* m, from 50 ms after the planned end */
#define GOAL_END_DELAY 0.05  /* s */
#define GOAL_PMIN 0.1e6      /* Pa absolute */
#define GOAL_CUT_RMS 2e-3    /* m */

typedef struct result {
  int ok;                  /* the run finished */
  char error[HS_ERRMSG_LEN];
  double move_time;        /* s, reference motion start to its end */
  double max_err;          /* m, max |EE - reference| from motion start to the planned end */
  double max_twist;        /* rad */
  double max_defl;         /* m */
  double settle1, settle5; /* s after the planned end; -1 never */
  double end_err_late;     /* m, max |EE - end| from 50 ms after the planned end */
  double p_max, p_min;     /* Pa absolute */
  double energy;           /* J */
  double cut_rms, cut_max; /* m, all cuts (cycle) */
  /* series for the figures */
  long n;
  double *t, *x, *y, *xr, *yr, *twist_deg, *err_mm; /* err_mm: log10 of the error in mm */
  int na;                  /* the scheme does not apply to the move (1: shaping on a cycle;
                              2: a learning key the scheme cannot take, error says why) */
  int has_learn;           /* the cycle's learning (control.ilc.*, control.rls.*) */
  hs_loop_learn_info learn;
} result;

static void result_free(result *r) {
  free(r->t);
  r->t = NULL;
}

static double row(const hs_record *rec, long k, int c) { return rec->data[k * rec->ncol + c]; }

/* Time after t_end from which |EE - final point| stays within tol; 0 if within at and after
 * t_end, -1 if not within at the end of the run. */
static double settle_after(const hs_record *rec, const double fin[2], double t_end, double tol) {
  long last_out = -1, first = -1;
  for (long k = 0; k < rec->nrow; ++k) {
    if (row(rec, k, HS_REC_T) + 1e-12 < t_end) continue;
    if (first < 0) first = k;
    double d = hypot(row(rec, k, HS_REC_X_EE) - fin[0], row(rec, k, HS_REC_Y_EE) - fin[1]);
    if (d > tol) last_out = k;
  }
  if (first < 0 || last_out == rec->nrow - 1) return -1.0;
  if (last_out < 0) return 0.0;
  return row(rec, last_out + 1, HS_REC_T) - t_end;
}

typedef struct cycle_row {
  int fits;                 /* back within 1 mm of home at the end of its period */
  double cut_max, cut_rms;  /* m, |EE - reference| during the cut (conveyor frame) */
  double twist;             /* rad */
  double torque[2];         /* N m */
  double p_max, p_min;      /* Pa absolute */
  double ps_min;            /* Pa gauge, lowest supply pressure at the valves */
  double energy;            /* J */
} cycle_row;

static void cycle_rows(const hs_experiment *e, cycle_row *out, int ncyc) {
  const hs_record *rec = hs_experiment_record(e);
  const hs_traj *tr = hs_experiment_traj(e);
  const hs_model *m = hs_experiment_model(e);
  const double P = tr->cycle_period;
  for (int c = 0; c < ncyc; ++c) {
    cycle_row *cr = &out[c];
    memset(cr, 0, sizeof *cr);
    cr->p_min = cr->ps_min = INFINITY;
    hs_record_cut_errors(rec, tr, c, 1, &cr->cut_max, &cr->cut_rms);
    const double ta = tr->p.start_time + c * P, tb = ta + P;
    double prev_t = NAN, prev_pw = 0.0;
    for (long k = 0; k < rec->nrow; ++k) {
      const double t = row(rec, k, HS_REC_T);
      if (t < ta - 1e-12 || t > tb + 1e-12) continue;
      cr->twist = fmax(cr->twist, fabs(row(rec, k, HS_REC_TWIST)));
      for (int j = 0; j < 2; ++j) cr->torque[j] = fmax(cr->torque[j], fabs(row(rec, k, HS_REC_TORQUE1 + j)));
      for (int c2 = HS_REC_PA1; c2 <= HS_REC_PB2; ++c2) {
        const double pabs = row(rec, k, c2) + HS_P_ATM;
        cr->p_max = fmax(cr->p_max, pabs);
        cr->p_min = fmin(cr->p_min, pabs);
      }
      cr->ps_min = fmin(cr->ps_min, row(rec, k, HS_REC_PS));
      const double pw = (row(rec, k, HS_REC_PS) + HS_P_ATM - m->p_tank) * row(rec, k, HS_REC_QS);
      if (isfinite(prev_t)) cr->energy += 0.5 * (pw + prev_pw) * (t - prev_t);
      prev_t = t;
      prev_pw = pw;
    }
    cr->fits = hs_record_cycle_home_error(rec, tr, c) <= HS_CYCLE_HOME_TOL;
  }
}

/* Runs one move with one scheme. */
static int run_one(const move *mv, const char *scheme, result *r, cycle_row *cyc, int *ncyc) {
  memset(r, 0, sizeof *r);
  *ncyc = 0;
  if (strncmp(mv->id, "cycle", 5) == 0 && strcmp(scheme, "shaped") == 0) {
    r->na = 1;
    return 0;
  }
  hs_experiment_params p;
  hs_experiment_preset(mv->preset, &p);
  hs_experiment_apply_scheme(scheme, &p);
  set_cycles(&p);
  if (mv->cut_and_power_unit) {
    p.traj.cycle.cut_force = 50.0;
    p.plant.power_unit.enabled = 1;
    p.plant.power_unit.pump_flow = 10.0 / 60000.0;
  }
  hs_error err = {0};
  const int is_cycle = strncmp(mv->id, "cycle", 5) == 0;
  for (int k = 0; k < g_nchanges; ++k)
    if ((is_cycle || !g_changes[k].cycle_only) && apply_change(&p, &g_changes[k], &err)) {
      snprintf(r->error, sizeof r->error, "%s", err.msg);
      return -1; /* the change is wrong everywhere: reported once */
    }
  hs_experiment *e = NULL;
  if (hs_experiment_create(&p, &e, &err)) {
    hs_param_qualify_message(err.msg, sizeof err.msg);
    snprintf(r->error, sizeof r->error, "%s", err.msg);
    hs_experiment_free(&e);
    /* a learning key this scheme cannot take (the payload estimate feeds a feed-forward
     * the scheme has none of): not applicable, said why */
    for (int k = 0; k < g_nchanges; ++k)
      if (g_changes[k].cycle_only && strncmp(err.msg, "control.", 8) == 0 &&
          (strncmp(err.msg, "control.ilc.", 12) == 0 || strncmp(err.msg, "control.rls.", 12) == 0)) {
        r->na = 2;
        return 0;
      }
    return 1;
  }
  if (hs_experiment_run(e, &err)) {
    hs_param_qualify_message(err.msg, sizeof err.msg);
    snprintf(r->error, sizeof r->error, "%s", err.msg);
    hs_experiment_free(&e);
    return 1;
  }
  r->has_learn = hs_experiment_learn_info(e, &r->learn) == 0;
  const hs_record *rec = hs_experiment_record(e);
  const hs_traj *tr = hs_experiment_traj(e);
  hs_summary s;
  hs_experiment_summary(e, &s);
  const double t0 = p.traj.start_time, t_end = tr->end_time;
  r->move_time = t_end - t0;
  r->max_twist = s.max_twist;
  r->max_defl = s.max_twist_deflection;
  r->p_min = s.min_chamber_pressure;
  r->energy = s.hydraulic_energy;
  hs_traj_point fin;
  hs_traj_eval(tr, t_end, &fin);
  r->settle1 = settle_after(rec, fin.pos, t_end, 1e-3);
  r->settle5 = settle_after(rec, fin.pos, t_end, 5e-3);
  const long n = rec->nrow;
  r->n = n;
  r->t = malloc(sizeof(double) * 7 * (size_t)n);
  if (!r->t) {
    snprintf(r->error, sizeof r->error, "out of memory");
    hs_experiment_free(&e);
    return 1;
  }
  r->x = r->t + n;
  r->y = r->x + n;
  r->xr = r->y + n;
  r->yr = r->xr + n;
  r->twist_deg = r->yr + n;
  r->err_mm = r->twist_deg + n;
  for (long k = 0; k < n; ++k) {
    const double t = row(rec, k, HS_REC_T);
    const double d = hypot(row(rec, k, HS_REC_X_EE) - row(rec, k, HS_REC_X_REF),
                           row(rec, k, HS_REC_Y_EE) - row(rec, k, HS_REC_Y_REF));
    if (t >= t0 - 1e-12 && t <= t_end + 1e-12 && d > r->max_err) r->max_err = d;
    if (t >= t_end + GOAL_END_DELAY - 1e-12)
      r->end_err_late = fmax(r->end_err_late, hypot(row(rec, k, HS_REC_X_EE) - fin.pos[0],
                                                     row(rec, k, HS_REC_Y_EE) - fin.pos[1]));
    for (int c = HS_REC_PA1; c <= HS_REC_PB2; ++c)
      r->p_max = fmax(r->p_max, row(rec, k, c) + HS_P_ATM);
    r->t[k] = t;
    r->x[k] = row(rec, k, HS_REC_X_EE);
    r->y[k] = row(rec, k, HS_REC_Y_EE);
    r->xr[k] = row(rec, k, HS_REC_X_REF);
    r->yr[k] = row(rec, k, HS_REC_Y_REF);
    r->twist_deg[k] = row(rec, k, HS_REC_TWIST) / HS_DEG;
    r->err_mm[k] = log10(fmax(1e3 * d, 1e-3));
  }
  hs_record_cut_errors(rec, tr, 0, -1, &r->cut_max, &r->cut_rms);
  *ncyc = 0;
  if (tr->p.kind == HS_TRAJ_CYCLE && cyc) {
    *ncyc = tr->p.cycle.count < 32 ? tr->p.cycle.count : 32;
    cycle_rows(e, cyc, *ncyc);
  }
  r->ok = 1;
  hs_experiment_free(&e);
  return 0;
}

static void fmt_time(char *b, size_t n, double t) {
  if (t < 0.0) snprintf(b, n, "never");
  else snprintf(b, n, "%.0f", 1e3 * t);
}

static void table(FILE *f, const move *mv, const char *const *schemes, int ns, result *res) {
  if (g_cycles > 0 && strncmp(mv->id, "cycle", 5) == 0)
    fprintf(f, "\n### %s; here %d parts (--cycles)\n\n", mv->title, g_cycles);
  else
    fprintf(f, "\n### %s\n\n", mv->title);
  fprintf(f, "| scheme | move time (ms) | max path error (mm) | max twist (deg) | twist "
             "deflection (mm) | settle 1 mm (ms after end) | settle 5 mm (ms after end) | "
             "chamber max / min (MPa abs) | energy (J) |%s\n",
          strncmp(mv->id, "cycle", 5) == 0 ? " cut error max / RMS (mm) |" : "");
  fprintf(f, "|---|---|---|---|---|---|---|---|---|%s\n",
          strncmp(mv->id, "cycle", 5) == 0 ? "---|" : "");
  for (int i = 0; i < ns; ++i) {
    const result *r = &res[i];
    if (r->na == 1) {
      fprintf(f, "| %s | n/a: input shaping applies to lines and waypoints |\n", schemes[i]);
      continue;
    }
    if (r->na) {
      fprintf(f, "| %s | n/a: %s |\n", schemes[i], r->error);
      continue;
    }
    if (!r->ok) {
      fprintf(f, "| %s | failed: %s |\n", schemes[i], r->error);
      continue;
    }
    char s1[32], s5[32];
    fmt_time(s1, sizeof s1, r->settle1);
    fmt_time(s5, sizeof s5, r->settle5);
    fprintf(f, "| %s | %.0f | %.3g | %.3g | %.3g | %s | %s | %.3g / %.3g | %.4g |", schemes[i],
            1e3 * r->move_time, 1e3 * r->max_err, r->max_twist / HS_DEG, 1e3 * r->max_defl, s1,
            s5, 1e-6 * r->p_max, 1e-6 * r->p_min, r->energy);
    if (strncmp(mv->id, "cycle", 5) == 0)
      fprintf(f, " %.3g / %.3g |", 1e3 * r->cut_max, 1e3 * r->cut_rms);
    fprintf(f, "\n");
  }
}

static void verdicts(FILE *f, const char *const *schemes, int ns, result res[NMOVES][MAX_SCHEMES],
                     cycle_row cyc[2][MAX_SCHEMES][32], int ncyc[2][MAX_SCHEMES],
                     const int *sel) {
  if (!sel[1] && !sel[2] && !sel[3]) return;
  fprintf(f, "\n### Goals\n\n");
  if (sel[1])
    fprintf(f, "Line at the minimum time x 1.2: path error <= 5 mm during the move, within 1 mm "
               "of the end from 50 ms after the planned end, every chamber >= 0.1 MPa "
               "absolute.\n\n");
  for (int i = 0; sel[1] && i < ns; ++i) {
    const result *r = &res[1][i];
    if (!r->ok) continue;
    const int a = r->max_err <= GOAL_PATH, b = r->end_err_late <= GOAL_END,
              c = r->p_min >= GOAL_PMIN;
    fprintf(f, "- %s: %s (path %.3g mm %s, end %.3g mm %s, chamber %.3g MPa %s)\n", schemes[i],
            a && b && c ? "**met**" : "not met", 1e3 * r->max_err, a ? "ok" : "too large",
            1e3 * r->end_err_late, b ? "ok" : "too large", 1e-6 * r->p_min, c ? "ok" : "too low");
  }
  for (int ci = 0; ci < 2; ++ci) {
    if (!sel[2 + ci]) continue;
    fprintf(f, "\nDeboning cycle at 100 parts/min (%s): cut error <= 2 mm RMS, every cycle done "
               "in its 0.6 s (back within 1 mm of home at the end of its period).\n\n",
            k_moves[2 + ci].title);
    for (int i = 0; i < ns; ++i) {
      const result *r = &res[2 + ci][i];
      if (!r->ok) continue;
      int all_fit = ncyc[ci][i] > 0;
      double worst = 0.0;
      for (int c = 0; c < ncyc[ci][i]; ++c) {
        all_fit &= cyc[ci][i][c].fits;
        worst = fmax(worst, cyc[ci][i][c].cut_rms);
      }
      const int a = worst <= GOAL_CUT_RMS;
      fprintf(f, "- %s: %s (worst cycle's cut RMS %.3g mm %s; %s)\n", schemes[i],
              a && all_fit ? "**met**" : "not met", 1e3 * worst, a ? "ok" : "too large",
              all_fit ? "every cycle back home in time" : "a cycle not back home in time");
    }
  }
}

static void cycle_table(FILE *f, const char *title, const char *scheme, const cycle_row *cyc,
                        int n, const result *r) {
  fprintf(f, "\n#### %s: %s, cycle by cycle\n\n", title, scheme);
  fprintf(f, "| cycle | done in 0.6 s | cut error max / RMS (mm) | max twist (deg) | peak "
             "torque 1 / 2 (N m) | chamber max / min (MPa abs) | lowest supply (MPa) | "
             "hydraulic energy (J) |\n");
  fprintf(f, "|---|---|---|---|---|---|---|---|\n");
  for (int c = 0; c < n; ++c)
    fprintf(f, "| %d | %s | %.3g / %.3g | %.3g | %.0f / %.0f | %.3g / %.3g | %.4g | %.4g |\n",
            c + 1, cyc[c].fits ? "yes" : "no", 1e3 * cyc[c].cut_max, 1e3 * cyc[c].cut_rms,
            cyc[c].twist / HS_DEG, cyc[c].torque[0], cyc[c].torque[1], 1e-6 * cyc[c].p_max,
            1e-6 * cyc[c].p_min, 1e-6 * cyc[c].ps_min, cyc[c].energy);
  if (!r->has_learn) return;
  const hs_loop_learn_info *li = &r->learn;
  double rms[32];
  for (int c = 0; c < n; ++c) rms[c] = cyc[c].cut_rms;
  const int from = hs_summary_cycle_within(rms, n, HS_SUMMARY_CUT_RMS_GOAL);
  fprintf(f, "\n");
  if (li->ilc) {
    fprintf(f, "ILC: %d cycles learnt; ", li->ilc_cycles);
    if (li->ilc_converged_at > 0)
      fprintf(f, "converged after update %d", li->ilc_converged_at);
    else
      fprintf(f, "not converged");
    fprintf(f, " (last change %.3g mrad RMS, last cycle's error %.3g mrad RMS). ",
            1e3 * li->ilc_last_change, 1e3 * li->ilc_last_error);
  }
  if (li->rls)
    fprintf(f, "RLS payload estimate %.4g kg at the end (plant %.4g kg). ", li->payload_estimate,
            li->plant_payload);
  if (from > 0)
    fprintf(f, "Cut RMS <= %.3g mm from cycle %d on.\n", 1e3 * HS_SUMMARY_CUT_RMS_GOAL, from);
  else
    fprintf(f, "The last cycle's cut RMS is above %.3g mm.\n", 1e3 * HS_SUMMARY_CUT_RMS_GOAL);
}

static int figure(const char *dir, const move *mv, const char *const *schemes, int ns,
                  const result *res, hs_error *err) {
  hs_series path[MAX_SCHEMES + 1], tw[MAX_SCHEMES], er[MAX_SCHEMES];
  int np = 0;
  for (int i = 0; i < ns; ++i) {
    const result *r = &res[i];
    if (!r->ok) continue;
    const int style = i < 7 ? HS_LINE_SOLID : HS_LINE_DASHED;
    if (np == 0) path[np++] = (hs_series){r->xr, r->yr, (int)r->n, "reference", HS_LINE_DOTTED, 0};
    path[np++] = (hs_series){r->x, r->y, (int)r->n, NULL, style, i % 7};
    tw[np - 2] = (hs_series){r->t, r->twist_deg, (int)r->n, schemes[i], style, i % 7};
    er[np - 2] = (hs_series){r->t, r->err_mm, (int)r->n, schemes[i], style, i % 7};
  }
  if (np == 0) return HS_OK;
  char title[160];
  snprintf(title, sizeof title, "EE path, fixed frame: %s", mv->id);
  const hs_panel panels[3] = {
      {title, "x (m)", "y (m)", path, np, 1},
      {"column twist", "time t (s)", "twist (deg)", tw, np - 1, 0},
      {"path error |EE - ref|", "time t (s)", "log10 of the error in mm",
       er, np - 1, 0},
  };
  char file[4096];
  snprintf(file, sizeof file, "%s/compare_%s.png", dir, mv->id);
  return hs_plot_png(file, 1800, 600, panels, 3, 3, err);
}

/* A comma-separated list of names into sel[n] (1 = chosen): "none" chooses nothing. */
static int choose(const char *opt, const char *arg, const char *const *names, int n, int *sel) {
  for (int k = 0; k < n; ++k) sel[k] = 0;
  if (strcmp(arg, "none") == 0) return HS_EXIT_OK;
  for (const char *a = arg;;) {
    const char *e = strchr(a, ',');
    const size_t len = e ? (size_t)(e - a) : strlen(a);
    int found = -1;
    for (int k = 0; k < n && found < 0; ++k)
      if (strlen(names[k]) == len && strncmp(names[k], a, len) == 0) found = k;
    if (found < 0) {
      char list[512] = "";
      for (int k = 0; k < n; ++k)
        snprintf(list + strlen(list), sizeof list - strlen(list), "%s%s", k ? ", " : "", names[k]);
      hs_cli_error("compare", "%s %s: '%.*s' is not one of %s (or none)", opt, arg, (int)len, a,
                   list);
      return HS_EXIT_USAGE;
    }
    sel[found] = 1;
    if (!e) return HS_EXIT_OK;
    a = e + 1;
  }
}

#define MAX_ROBUST 32

static int compare_main(int argc, char **argv) {
  hs_cli_parser ps = {argc, argv, 1, 0, "compare"};
  const char *out_dir = "out", *arg;
  int figures = 1, quiet = 0, id, robust = 0, jobs = 0, nin = 0;
  static hs_robust_input in[MAX_ROBUST];
  const char *const *schemes = hs_experiment_scheme_names();
  int ns = 0;
  while (schemes[ns] && ns < MAX_SCHEMES) ++ns;
  int sel[NMOVES] = {1, 1, 1, 1}, ssel[MAX_SCHEMES], tsel[2][MAX_SCHEMES];
  for (int i = 0; i < ns; ++i) ssel[i] = tsel[0][i] = tsel[1][i] = 1;
  const char *update_doc = NULL;
  const char *move_ids[NMOVES];
  for (int mi = 0; mi < NMOVES; ++mi) move_ids[mi] = k_moves[mi].id;
  long v;
  while ((id = hs_cli_next(&ps, options, &arg)) != HS_CLI_END) {
    switch (id) {
    case 'h': fputs(hs_cmd_compare.usage, stdout); return HS_EXIT_OK;
    case OPT_OUT: out_dir = arg; break;
    case OPT_NO_FIGURES: figures = 0; break;
    case OPT_QUIET: quiet = 1; break;
    case OPT_SET:
      if (add_change(arg, strlen(arg), "--set", 0)) return HS_EXIT_USAGE;
      break;
    case OPT_MISMATCH:
      if (read_mismatch(arg)) return HS_EXIT_USAGE;
      break;
    case OPT_ROBUST: robust = 1; break;
    case OPT_JOBS:
      if (hs_cli_parse_count("compare", "--jobs", arg, 1, 256, &v)) return HS_EXIT_USAGE;
      jobs = (int)v;
      break;
    case OPT_MOVES:
      if (choose("--moves", arg, move_ids, NMOVES, sel)) return HS_EXIT_USAGE;
      break;
    case OPT_SCHEMES:
      if (choose("--schemes", arg, schemes, ns, ssel)) return HS_EXIT_USAGE;
      break;
    case OPT_CYCLE_TABLES: {
      /* MOVE:SCHEME,... (or SCHEME,...: both cycle moves), none */
      for (int c = 0; c < 2; ++c)
        for (int i = 0; i < ns; ++i) tsel[c][i] = 0;
      if (strcmp(arg, "none") == 0) break;
      for (const char *a = arg;;) {
        const char *e = strchr(a, ',');
        const size_t len = e ? (size_t)(e - a) : strlen(a);
        const char *colon = memchr(a, ':', len);
        const size_t ml = colon ? (size_t)(colon - a) : 0;
        const char *sch = colon ? colon + 1 : a;
        const size_t sl = len - (size_t)(sch - a);
        int mv = -1, sc = -1;
        if (colon && ml == 5 && strncmp(a, "cycle", 5) == 0) mv = 0;
        if (colon && ml == 7 && strncmp(a, "cycle50", 7) == 0) mv = 1;
        for (int i = 0; i < ns && sc < 0; ++i)
          if (strlen(schemes[i]) == sl && strncmp(schemes[i], sch, sl) == 0) sc = i;
        if (sc < 0 || (colon && mv < 0)) {
          hs_cli_error("compare", "--cycle-tables %s: '%.*s' is not SCHEME or cycle:SCHEME or "
                       "cycle50:SCHEME with a scheme of hscara compare --help", arg, (int)len, a);
          return HS_EXIT_USAGE;
        }
        for (int c = 0; c < 2; ++c)
          if (mv < 0 || mv == c) tsel[c][sc] = 1;
        if (!e) break;
        a = e + 1;
      }
      break;
    }
    case OPT_UPDATE_DOC: update_doc = arg; break;
    case OPT_CYCLES:
      if (hs_cli_parse_count("compare", "--cycles", arg, 1, 32, &v)) return HS_EXIT_USAGE;
      g_cycles = (int)v;
      break;
    case HS_CLI_POSITIONAL:
      if (nin == MAX_ROBUST) {
        hs_cli_error("compare", "%s: more than %d robustness studies", arg, MAX_ROBUST);
        return HS_EXIT_USAGE;
      }
      in[nin].path = arg;
      ++nin;
      break;
    default: return HS_EXIT_USAGE;
    }
  }
  if (nin && !robust) {
    hs_cli_error("compare", "unexpected argument '%s' (study files and databases follow "
                 "--robustness)", in[0].path);
    return HS_EXIT_USAGE;
  }
  if (robust && !nin) {
    hs_cli_error("compare", "--robustness: no study file or results database given (e.g. "
                 "studies/robust-*.yaml)");
    return HS_EXIT_USAGE;
  }
  int nsel = 0;
  for (int i = 0; i < ns; ++i) nsel += ssel[i];
  int nmoves = 0;
  for (int mi = 0; mi < NMOVES; ++mi) nmoves += sel[mi];
  if (nmoves && !nsel) {
    hs_cli_error("compare", "--schemes none: no scheme to run the moves with (--moves none "
                 "for the robustness section alone)");
    return HS_EXIT_USAGE;
  }
  if (!nmoves && !robust) {
    hs_cli_error("compare", "--moves none: nothing to compare (add --robustness STUDY...)");
    return HS_EXIT_USAGE;
  }
  /* the changes are checked once, on every move's scenario, before anything runs */
  for (int mi = 0; mi < NMOVES; ++mi) {
    hs_experiment_params p;
    hs_error err = {0};
    hs_experiment_preset(k_moves[mi].preset, &p);
    set_cycles(&p);
    const int is_cycle = strncmp(k_moves[mi].id, "cycle", 5) == 0;
    for (int k = 0; k < g_nchanges; ++k)
      if ((is_cycle || !g_changes[k].cycle_only) && apply_change(&p, &g_changes[k], &err)) {
        hs_cli_error("compare", "%s", err.msg);
        return HS_EXIT_USAGE;
      }
  }
  if (robust && hs_robust_check(in, nin)) return HS_EXIT_USAGE;
  if (update_doc && hs_compare_check_doc(update_doc, nmoves > 0, robust)) return HS_EXIT_USAGE;
  hs_outdir od;
  if (!*out_dir || hs_outdir_make(&od, out_dir) != 0) {
    hs_cli_error("compare", "%s: cannot create the output directory: %s", out_dir,
                 *out_dir ? strerror(errno) : "empty name");
    return HS_EXIT_USAGE;
  }
  static result res[NMOVES][MAX_SCHEMES];
  static cycle_row cyc[2][MAX_SCHEMES][32]; /* the two cycle moves */
  int ncyc[2][MAX_SCHEMES] = {{0}};
  int failed = 0;
  for (int mi = 0; mi < NMOVES; ++mi)
    for (int i = 0; i < ns; ++i) {
      int dummy = 0;
      if (!sel[mi] || !ssel[i]) continue;
      if (!quiet) fprintf(stderr, "hscara: compare: %s with %s\n", k_moves[mi].id, schemes[i]);
      const int ci = mi - 2; /* moves 2 and 3 are cycles */
      if (run_one(&k_moves[mi], schemes[i], &res[mi][i], ci >= 0 ? cyc[ci][i] : NULL,
                  ci >= 0 ? &ncyc[ci][i] : &dummy))
        ++failed;
    }
  if (robust && hs_robust_run(in, nin, out_dir, jobs, quiet)) {
    hs_outdir_undo(&od);
    return HS_EXIT_USAGE;
  }
  /* the chosen schemes in order (the table's rows) */
  const char *chosen[MAX_SCHEMES];
  int nc = 0;
  for (int i = 0; i < ns; ++i)
    if (ssel[i]) chosen[nc++] = schemes[i];
  static result cres[NMOVES][MAX_SCHEMES];
  static cycle_row ccyc[2][MAX_SCHEMES][32];
  int cncyc[2][MAX_SCHEMES] = {{0}}, ctab[2][MAX_SCHEMES];
  for (int mi = 0; mi < NMOVES; ++mi)
    for (int i = 0, j = 0; i < ns; ++i) {
      if (!ssel[i]) continue;
      cres[mi][j] = res[mi][i];
      if (mi >= 2) {
        memcpy(ccyc[mi - 2][j], cyc[mi - 2][i], sizeof ccyc[0][0]);
        cncyc[mi - 2][j] = ncyc[mi - 2][i];
        ctab[mi - 2][j] = tsel[mi - 2][i];
      }
      ++j;
    }
  char path[4096];
  snprintf(path, sizeof path, "%s/compare.md", out_dir);
  /* the table in memory: written by the output rules (docs/io.md), printed from here */
  char *text = NULL;
  size_t text_len = 0;
  FILE *f = open_memstream(&text, &text_len);
  if (!f) {
    hs_cli_error("compare", "%s: out of memory", path);
    hs_outdir_undo(&od);
    return HS_EXIT_USAGE;
  }
  fprintf(f, "<!-- generated by `%s` -->\n", hs_provenance_command());
  int rrc = HS_EXIT_OK;
  if (nmoves) {
    fprintf(f, "\n## Comparison\n\n<!-- begin generated: comparison, by `%s` -->\n\n",
            hs_provenance_command());
    if (g_nchanges) {
      fputs("Every run with these changes (mismatch: the plant differs, the controller's model "
            "keeps the move's own value; the learning of the cycle, control.ilc.*, "
            "control.rls.* and traj.cycle.payload_file, on the cycle moves only):\n\n", f);
      for (int k = 0; k < g_nchanges; ++k) {
        fprintf(f, "- `%s` (%s%s)\n", g_changes[k].text,
                g_changes[k].mismatch ? "mismatch" : "known",
                g_changes[k].cycle_only ? ", the cycle moves only" : "");
      }
      fputs("\n", f);
    }
    fputs("Schemes:\n\n", f);
    for (int i = 0; i < nc; ++i)
      fprintf(f, "- `%s`: %s\n", chosen[i], hs_experiment_scheme_description(chosen[i]));
    fprintf(f, "\nMove time: start of the reference to its end. Path error: max |EE - reference| "
               "in the fixed frame from the start to the planned end. Settling: from the planned "
               "end until |EE - end point| stays within the tolerance (0: already within). "
               "Energy: (p_s - p_t) Q_s integrated over the whole run.\n");
    for (int mi = 0; mi < NMOVES; ++mi)
      if (sel[mi]) table(f, &k_moves[mi], chosen, nc, cres[mi]);
    verdicts(f, chosen, nc, cres, ccyc, cncyc, sel);
    for (int ci = 0; ci < 2; ++ci)
      for (int i = 0; sel[2 + ci] && i < nc; ++i)
        if (cres[2 + ci][i].ok && ctab[ci][i])
          cycle_table(f, k_moves[2 + ci].id, chosen[i], ccyc[ci][i], cncyc[ci][i], &cres[2 + ci][i]);
    fputs("\n<!-- end generated: comparison -->\n", f);
  }
  if (robust) rrc = hs_robust_section(f, in, nin, hs_provenance_command());
  int werr = ferror(f);
  hs_error err = {0};
  if (fclose(f) != 0 || werr || !text || rrc) {
    if (!rrc) hs_cli_error("compare", "%s: out of memory", path);
    free(text);
    hs_outdir_undo(&od);
    return HS_EXIT_USAGE;
  }
  if (hs_write_text(path, text, text_len, &err) != HS_OK) {
    hs_cli_error("compare", "%s", err.msg);
    free(text);
    hs_outdir_undo(&od);
    return HS_EXIT_USAGE;
  }
  if (figures)
    for (int mi = 0; mi < NMOVES; ++mi) {
      if (sel[mi] && figure(out_dir, &k_moves[mi], chosen, nc, cres[mi], &err) != HS_OK) {
        hs_cli_error("compare", "%s", err.msg);
        free(text);
        return HS_EXIT_USAGE;
      }
    }
  for (int mi = 0; mi < NMOVES; ++mi)
    for (int i = 0; i < ns; ++i) result_free(&res[mi][i]);
  if (update_doc && hs_compare_update_doc(update_doc, text, text_len)) {
    free(text);
    return HS_EXIT_USAGE;
  }
  if (!quiet) fwrite(text, 1, text_len, stdout);
  free(text);
  return failed ? HS_EXIT_SIM : HS_EXIT_OK;
}

const hs_cli_command hs_cmd_compare = {
    "compare", "every control scheme on the same plant and moves: table, goals, figures",
    "usage: hscara compare [-o DIR] [--set KEY=VALUE ...] [--mismatch FILE] [--no-figures]\n"
    "                      [--moves LIST] [--schemes LIST] [--cycles N] [--quiet]\n"
    "                      [--robustness STUDY.yaml|RESULTS.db ... [-j N]]\n"
    "                      [--cycle-tables LIST] [--update-doc FILE]\n"
    "\n"
    "Runs each motion-control scheme (pd, paper000, damped, ff, shaped, precomp, lqg, full;\n"
    "docs/control.md) on paper 000's line at its set-point speed (line-conventional), on the\n"
    "same line at the planner's minimum time x 1.2 (line-optimal) and on the deboning cycle\n"
    "(deboning-pd; and again with a 50 N cutting force and a 10 L/min power unit), all on\n"
    "the same plant. Writes DIR/compare.md (the table: move time,\n"
    "max path error in the fixed frame, max twist, twist-induced deflection, settling to 1 and\n"
    "5 mm, chamber pressures, energy; the goals judged; the cycle cycle by cycle) and one\n"
    "figure per move, DIR/compare_paper.png, compare_optimal.png, compare_cycle.png,\n"
    "compare_cycle50.png (paths, twist, path errors). Prints the table unless --quiet.\n"
    "Default DIR: out.\n"
    "\n"
    "  --set KEY=VALUE   a change to every run, known to the controller (its model follows\n"
    "                    the plant), e.g. control.sample_period_s=1e-3; repeatable. The\n"
    "                    learning of the repeated cycle (control.ilc.*, control.rls.*,\n"
    "                    traj.cycle.payload_file) applies to the cycle moves only: the lines\n"
    "                    run without it, a scheme that cannot take it (control.rls.* without\n"
    "                    a feed-forward) is n/a with the reason, and each learnt cycle's table\n"
    "                    says when it converged and from which cycle on the cut RMS is\n"
    "                    <= 0.1 mm (more cycles: --cycles N)\n"
    "  --mismatch FILE   the plant differs from the controller's model: FILE holds lines\n"
    "                    KEY=VALUE or KEY*=FACTOR ('#' comments) of plant.* keys and\n"
    "                    traj.cycle.cut_force_N; each run's controller keeps the move's own\n"
    "                    value (control.model.*), only the plant changes. E.g.\n"
    "                    plant.arm.payload_mass_kg*=1.1 (a part 10 % heavier than designed\n"
    "                    for) or traj.cycle.cut_force_N=50 (a cut nobody measured)\n"
    "  --cycles N        the cycle moves cut N parts (1 to 32; the preset's 5 by default), the\n"
    "                    run as much longer: how the learning converges cycle by cycle\n"
    "  --moves LIST      the moves to run, comma-separated: paper, optimal, cycle, cycle50\n"
    "                    (default: all), or none (the robustness section alone)\n"
    "  --schemes LIST    the schemes to run, comma-separated (default: all)\n"
    "  --robustness STUDY.yaml|RESULTS.db ...\n"
    "                    add the section \"Robustness\" to compare.md: for each study (run\n"
    "                    now into DIR/NAME.db, made anew) or results database (read as it\n"
    "                    is) and each metric of its goals: (its first metric without goals)\n"
    "                    the 5th, 50th and 95th percentiles, the worst case, the cases within\n"
    "                    the goal and the dominant deviations (correlation ratio eta^2),\n"
    "                    as hscara report shows them on the study's page. E.g.\n"
    "                    hscara compare -o out --robustness studies/robust-*.yaml -j 2\n"
    "  -j, --jobs N      worker processes of those studies (default: one per processor)\n"
    "  --cycle-tables LIST  the cycle-by-cycle tables to write: SCHEME (both cycle moves),\n"
    "                    cycle:SCHEME or cycle50:SCHEME, comma-separated, or none\n"
    "                    (default: every scheme run on each cycle move)\n"
    "  --update-doc FILE also put the generated blocks of compare.md (the comparison, the\n"
    "                    robustness table: from \"<!-- begin generated: NAME\" to\n"
    "                    \"<!-- end generated: NAME -->\") in place of the same blocks of\n"
    "                    the Markdown file FILE (docs/control.md; written atomically; each\n"
    "                    block generated must be there). docs/control.md's are made by\n"
    "                    hscara compare -o out --no-figures -q --cycle-tables cycle:pd,\n"
    "                    cycle50:full --robustness studies/robust-*.yaml -j 2\n"
    "                    --update-doc docs/control.md\n"
    "  --no-figures      no PNG figures\n"
    "  -q, --quiet       print nothing but errors\n"
    "\n"
    "exit status: 0 ok, 1 a run of the table failed (its row says why), 2 usage, input or\n"
    "output error (the message names the option, file or key).\n",
    compare_main};
