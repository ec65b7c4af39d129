/* hscara compare --robustness: the robustness section of compare.md from studies (run
 * into DIR/NAME.db, made anew) or from their results databases:
 * per study and goal metric the percentiles over the ok cases, the worst case with its
 * most influential deviations, the cases within the study's goal and the dominant
 * deviations by the correlation ratio (hs_results_distribution, hs_results_within_goal,
 * hs_sensitivity_compute: the numbers `hscara report` shows on the study's page). */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "compare_robust.h"
#include "hscara/results.h"
#include "hscara/sweep.h"

static int ends_with(const char *s, const char *tail) {
  const size_t n = strlen(s), m = strlen(tail);
  return n >= m && strcmp(s + n - m, tail) == 0;
}

int hs_robust_check(hs_robust_input *in, int n) {
  for (int i = 0; i < n; ++i) {
    hs_error err = {0};
    in[i].is_db = ends_with(in[i].path, ".db");
    if (in[i].is_db) {
      hs_results r;
      if (hs_results_load(in[i].path, &r, &err)) {
        hs_cli_error("compare", "--robustness %s", err.msg);
        return HS_EXIT_USAGE;
      }
      hs_results_free(&r);
      continue;
    }
    hs_study s;
    if (hs_study_read_file(in[i].path, &s, &err)) {
      hs_cli_error("compare", "--robustness %s", err.msg);
      return HS_EXIT_USAGE;
    }
    const int opt = s.kind == HS_STUDY_OPTIMIZE;
    snprintf(in[i].name, sizeof in[i].name, "%s", s.name);
    hs_study_free(&s);
    if (opt) {
      hs_cli_error("compare", "--robustness %s: an optimisation study: give a grid, Monte "
                   "Carlo or Morris study (or its results database)", in[i].path);
      return HS_EXIT_USAGE;
    }
  }
  return HS_EXIT_OK;
}

int hs_robust_run(hs_robust_input *in, int n, const char *dir, int jobs, int quiet) {
  for (int i = 0; i < n; ++i) {
    if (in[i].is_db) {
      snprintf(in[i].db, sizeof in[i].db, "%s", in[i].path);
      continue;
    }
    if (snprintf(in[i].db, sizeof in[i].db, "%s/%s.db", dir, in[i].name) >= (int)sizeof in[i].db) {
      hs_cli_error("compare", "%s: the database path is too long", dir);
      return HS_EXIT_USAGE;
    }
    hs_study s;
    hs_error err = {0};
    if (hs_study_read_file(in[i].path, &s, &err)) {
      hs_cli_error("compare", "--robustness %s", err.msg);
      return HS_EXIT_USAGE;
    }
    hs_sweep_options o;
    memset(&o, 0, sizeof o);
    o.db_path = in[i].db;
    o.jobs = jobs;
    o.fresh = 1; /* the numbers of this build: nothing from an earlier run is reused */
    o.progress = !quiet && isatty(STDERR_FILENO);
    hs_sweep_stats st;
    if (!quiet) fprintf(stderr, "hscara: compare: robustness study %s into %s\n", s.name, o.db_path);
    const int rc = hs_sweep_run(&s, &o, &st, &err);
    hs_study_free(&s);
    if (rc) {
      hs_cli_error("compare", "--robustness %s: %s", in[i].path, err.msg);
      return HS_EXIT_USAGE;
    }
  }
  return HS_EXIT_OK;
}

/* A value with its unit, lengths in mm, as a person reads it. */
static void show(char *b, size_t n, double v, const char *unit) {
  if (isinf(v)) snprintf(b, n, "%s", v > 0 ? "inf" : "-inf");
  else if (isnan(v)) snprintf(b, n, "-");
  else if (strcmp(unit, "m") == 0) snprintf(b, n, "%.3g mm", 1e3 * v);
  else if (strcmp(unit, "-") == 0 || !*unit) snprintf(b, n, "%.3g", v);
  else snprintf(b, n, "%.3g %s", v, unit);
}

static void key_value(char *b, size_t n, const hs_results *r, long row, int k) {
  char v[128];
  hs_results_key_text(r, row, k, v, sizeof v);
  snprintf(b, n, "%s = %s%s%s", r->key[k].name, v, r->key[k].numeric && r->key[k].unit[0] &&
           strcmp(r->key[k].unit, "-") ? " " : "", r->key[k].numeric && strcmp(r->key[k].unit, "-")
           ? r->key[k].unit : "");
}

/* The goal as text: "<= 5 mm", ">= 0.1 MPa and <= ...". */
static void goal_text(char *b, size_t n, const hs_results *r, int m) {
  char lo[64], hi[64];
  show(lo, sizeof lo, r->goal_lo[m], r->metric[m].unit);
  show(hi, sizeof hi, r->goal_hi[m], r->metric[m].unit);
  if (isfinite(r->goal_lo[m]) && isfinite(r->goal_hi[m])) snprintf(b, n, "%s to %s", lo, hi);
  else if (isfinite(r->goal_lo[m])) snprintf(b, n, ">= %s", lo);
  else snprintf(b, n, "<= %s", hi);
}

static void study_rows(FILE *f, const hs_results *r) {
  static hs_sensitivity sens;
  hs_error err = {0};
  const int mc = strcmp(r->kind, "monte_carlo") == 0 &&
                 hs_sensitivity_compute(r, &sens, &err) == HS_OK;
  long ok, failed, input;
  hs_results_counts(r, &ok, &failed, &input);
  int any_goal = 0;
  for (int m = 0; m < r->nmetrics; ++m) any_goal |= r->has_goal[m];
  for (int m = 0; m < r->nmetrics; ++m) {
    if (any_goal ? !r->has_goal[m] : m > 0) continue; /* no goals: the first kept metric */
    hs_metric_distribution d;
    hs_results_distribution(r, m, &d);
    const char *u = r->metric[m].unit;
    char p5[64], p50[64], p95[64], mx[64];
    show(p5, sizeof p5, d.p5, u);
    show(p50, sizeof p50, d.p50, u);
    show(p95, sizeof p95, d.p95, u);
    show(mx, sizeof mx, d.max, u);
    int order[HS_STUDY_MAX_KEYS];
    if (mc) hs_sensitivity_rank_eta2(&sens, m, order);
    fprintf(f, "| `%s` | %s | %s | %s | %s | %s", r->name, r->metric[m].name, p5, p50, p95, mx);
    if (d.worst_row >= 0) {
      fprintf(f, " (case %ld", r->id[d.worst_row]);
      for (int j = 0; mc && j < 3 && j < r->nkeys; ++j) {
        char kv[300];
        key_value(kv, sizeof kv, r, d.worst_row, order[j]);
        fprintf(f, "%s%s", j ? ", " : ": ", kv);
      }
      fputs(")", f);
    }
    fputs(" | ", f);
    const long within = hs_results_within_goal(r, m);
    if (within >= 0) {
      char g[160];
      goal_text(g, sizeof g, r, m);
      fprintf(f, "%ld of %ld %s", within, d.n, g);
    } else {
      fprintf(f, "no goal (%ld cases)", d.n);
    }
    if (failed || input)
      fprintf(f, "; %ld failed, %ld refused", failed, input);
    fputs(" | ", f);
    if (mc) {
      int shown = 0;
      for (int j = 0; j < r->nkeys && shown < 3; ++j) {
        const double e = sens.eta2[m][order[j]];
        if (!isfinite(e)) continue;
        fprintf(f, "%s%s %.2f", shown ? ", " : "", r->key[order[j]].name, e);
        ++shown;
      }
      if (!shown) fputs("-", f);
    } else {
      fputs("- (not a Monte Carlo study)", f);
    }
    fputs(" |\n", f);
  }
}

/* The failed and refused cases' messages, up to three a study. */
static void failures(FILE *f, const hs_results *r) {
  int shown = 0;
  for (long i = 0; i < r->nrows && shown < 3; ++i) {
    if (r->status[i] == HS_CASE_OK) continue;
    if (!shown) fprintf(f, "\n`%s`, cases that did not run to their end:\n\n", r->name);
    fprintf(f, "- case %ld (%s): %s\n", r->id[i], hs_case_status_name(r->status[i]),
            r->message[i] ? r->message[i] : "(no message)");
    ++shown;
  }
}

int hs_robust_section(FILE *f, const hs_robust_input *in, int n, const char *cmd) {
  fprintf(f, "\n## Robustness\n\n<!-- begin generated: robustness, by `%s` -->\n\n", cmd);
  fputs("Per study and goal metric (the study's `goals:`; without goals its first metric), over "
        "the cases that ran to their end: the 5th, 50th and 95th percentiles (linear "
        "interpolation between order statistics, numpy's default), the largest value and its "
        "case with that case's values of the three most influential keys, how many cases meet "
        "the goal, and the keys that dominate the metric by the correlation ratio eta^2 (the "
        "share of its variance a key explains alone; `hscara results DB --sensitivity` gives "
        "every measure of every key).\n\n", f);
  fputs("| study | metric | p5 | median | p95 | worst (case) | within the goal | dominant "
        "deviation (eta^2) |\n|---|---|---|---|---|---|---|---|\n", f);
  hs_results *rs = calloc((size_t)(n > 0 ? n : 1), sizeof *rs);
  if (!rs) {
    hs_cli_error("compare", "out of memory");
    return HS_EXIT_USAGE;
  }
  int rc = HS_EXIT_OK;
  for (int i = 0; i < n && rc == HS_EXIT_OK; ++i) {
    hs_error err = {0};
    if (hs_results_load(in[i].db, &rs[i], &err)) {
      hs_cli_error("compare", "--robustness %s", err.msg);
      rc = HS_EXIT_USAGE;
      break;
    }
    study_rows(f, &rs[i]);
  }
  for (int i = 0; i < n && rc == HS_EXIT_OK; ++i) failures(f, &rs[i]);
  fputs("\n<!-- end generated: robustness -->\n", f);
  for (int i = 0; i < n; ++i) hs_results_free(&rs[i]);
  free(rs);
  return rc;
}
