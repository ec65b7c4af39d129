/* The study page of hscara report (report.h, HS_REPORT_STUDY): a results database as read
 * by hs_results_load, written as the page's data for web/study.js. Values are written
 * with 17 significant digits, so that the table shows the database's own doubles; a
 * missing value (a failed case, SQL NULL) is null, an infinite metric (a tolerance never
 * reached) the string "inf". A study of more than max_rows cases keeps every k-th case;
 * the counts are always over every stored case. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "hscara/results.h"
#include "hscara/sweep.h"
#include "report/page.h"

static void exact(FILE *f, double v) {
  if (isfinite(v)) fprintf(f, "%.17g", v);
  else if (isinf(v)) fputs(v > 0 ? "\"inf\"" : "\"-inf\"", f);
  else fputs("null", f);
}

static void column(FILE *f, const hs_results_column *c) {
  fputc('{', f);
  hs_page_key(f, "name");
  hs_page_str(f, c->name);
  fputc(',', f);
  hs_page_key(f, "unit");
  hs_page_str(f, c->unit[0] ? c->unit : "-");
  fputc(',', f);
  hs_page_key(f, "description");
  hs_page_str(f, c->description);
}

static void provenance(FILE *f, const hs_results *r, const char *generator) {
  char now[32];
  time_t t = time(NULL);
  struct tm tm;
  if (!gmtime_r(&t, &tm) || !strftime(now, sizeof now, "%Y-%m-%dT%H:%M:%SZ", &tm))
    snprintf(now, sizeof now, "unknown");
  const char *keys[] = {"database", "study_name", "study_kind", "version", "created_utc",
                        "objective", "report_generator", "report_date_utc"};
  const char *vals[] = {r->path, r->name, r->kind, r->version, r->created,
                        r->objective_text[0] ? r->objective_text : NULL, generator, now};
  fputc('{', f);
  for (int k = 0; k < 8; ++k) {
    if (k) fputc(',', f);
    hs_page_key(f, keys[k]);
    if (vals[k]) hs_page_str(f, vals[k]);
    else fputs("null", f);
  }
  fputs(",\"ncases\":", f);
  if (r->ncases >= 0) fprintf(f, "%ld", r->ncases);
  else fputs("null", f);
  fputc('}', f);
}

/* Per metric its distribution over the ok cases (percentiles, the worst case: the row of
 * the largest value), the study's goal of it and how many cases meet it, and, for a Monte Carlo study, each key's SRC, Spearman rho and
 * correlation ratio eta^2 with the keys in order of eta^2 (hs_sensitivity_compute). */
static void summary(FILE *f, const hs_results *r) {
  static hs_sensitivity sens;
  hs_error err = {0};
  const int mc = strcmp(r->kind, "monte_carlo") == 0 &&
                 hs_sensitivity_compute(r, &sens, &err) == HS_OK;
  fprintf(f, ",\n\"summary\":{\"sensitivity\":%s,\"metrics\":[", mc ? "true" : "false");
  for (int m = 0; m < r->nmetrics; ++m) {
    hs_metric_distribution d;
    hs_results_distribution(r, m, &d);
    fprintf(f, "%s{\"n\":%ld", m ? ",\n" : "", d.n);
    const char *names[] = {"min", "mean", "p5", "p50", "p95", "max"};
    const double vals[] = {d.min, d.mean, d.p5, d.p50, d.p95, d.max};
    for (int j = 0; j < 6; ++j) {
      fprintf(f, ",\"%s\":", names[j]);
      exact(f, vals[j]);
    }
    fputs(",\"worst_id\":", f);
    if (d.worst_row >= 0) fprintf(f, "%ld", r->id[d.worst_row]);
    else fputs("null", f);
    /* the study's goal of the metric (goals:) and how many of the n cases meet it */
    const long within = hs_results_within_goal(r, m);
    fputs(",\"goal_min\":", f);
    exact(f, within >= 0 && isfinite(r->goal_lo[m]) ? r->goal_lo[m] : NAN);
    fputs(",\"goal_max\":", f);
    exact(f, within >= 0 && isfinite(r->goal_hi[m]) ? r->goal_hi[m] : NAN);
    fputs(",\"within\":", f);
    if (within >= 0) fprintf(f, "%ld", within);
    else fputs("null", f);
    if (mc) {
      int order[HS_STUDY_MAX_KEYS];
      hs_sensitivity_rank_eta2(&sens, m, order);
      fputs(",\"r2\":", f);
      exact(f, sens.r2[m]);
      fputs(",\"order\":[", f);
      for (int k = 0; k < r->nkeys; ++k) fprintf(f, k ? ",%d" : "%d", order[k]);
      const char *what[] = {"src", "rho", "eta2"};
      for (int w = 0; w < 3; ++w) {
        fprintf(f, "],\"%s\":[", what[w]);
        for (int k = 0; k < r->nkeys; ++k) {
          if (k) fputc(',', f);
          exact(f, w == 0 ? sens.value[m][k] : w == 1 ? sens.rho[m][k] : sens.eta2[m][k]);
        }
      }
      fputc(']', f);
    }
    fputc('}', f);
  }
  fputs("]}", f);
}

int hs_report_study_page(FILE *f, const hs_report_input *in) {
  const hs_results *r = in->study;
  const long max = in->max_rows > 1 ? in->max_rows : 4000;
  const long stride = r->nrows > max ? (r->nrows + max - 1) / max : 1;
  const int opt = strcmp(r->kind, "optimize") == 0;
  char title[HS_STUDY_NAME_LEN + 8];
  snprintf(title, sizeof title, "study %s", r->name);
  hs_page_open(f, title, in->generator);
  fputs("\"kind\":\"study\",\"title\":", f);
  hs_page_str(f, title);
  fputs(",\"provenance\":", f);
  provenance(f, r, in->generator);
  fputs(",\"study_text\":", f);
  hs_page_str(f, r->study_text);
  long ok, failed, input;
  hs_results_counts(r, &ok, &failed, &input);
  fprintf(f, ",\"counts\":{\"ok\":%ld,\"failed\":%ld,\"input\":%ld,\"stored\":%ld}", ok, failed,
          input, r->nrows);
  fputs(",\"keys\":[", f);
  for (int k = 0; k < r->nkeys; ++k) {
    const hs_results_column *c = &r->key[k];
    if (k) fputc(',', f);
    column(f, c);
    fprintf(f, ",\"numeric\":%s,\"log_scale\":%s,\"levels\":", c->numeric ? "true" : "false",
            c->log_scale ? "true" : "false");
    if (c->numeric) {
      fputs("null", f);
    } else {
      fputc('[', f);
      for (int j = 0; j < r->nlevels[k]; ++j) {
        if (j) fputc(',', f);
        hs_page_str(f, r->levels[k][j]);
      }
      fputc(']', f);
    }
    fputc('}', f);
  }
  fputs("],\"metrics\":[", f);
  for (int m = 0; m < r->nmetrics; ++m) {
    if (m) fputc(',', f);
    column(f, &r->metric[m]);
    fputc('}', f);
  }
  fprintf(f, "],\"optimize\":%s,\"cases_total\":%ld,\"stride\":%ld", opt ? "true" : "false",
          r->nrows, stride);
  /* the cases, column by column */
  fputs(",\n\"id\":[", f);
  for (long i = 0, n = 0; i < r->nrows; i += stride, ++n) fprintf(f, n ? ",%ld" : "%ld", r->id[i]);
  fputs("],\n\"status\":[", f);
  for (long i = 0, n = 0; i < r->nrows; i += stride, ++n) {
    if (n) fputc(',', f);
    hs_page_str(f, hs_case_status_name(r->status[i]));
  }
  fputs("],\n\"message\":[", f);
  for (long i = 0, n = 0; i < r->nrows; i += stride, ++n) {
    if (n) fputc(',', f);
    if (r->message[i]) hs_page_str(f, r->message[i]);
    else fputs("null", f);
  }
  fputs("],\n\"x\":[", f);
  for (int k = 0; k < r->nkeys; ++k) {
    fputs(k ? ",\n[" : "\n[", f);
    char buf[256];
    for (long i = 0, n = 0; i < r->nrows; i += stride, ++n) {
      if (n) fputc(',', f);
      if (r->key[k].numeric) {
        exact(f, r->x[i * r->nkeys + k]);
      } else {
        hs_results_key_text(r, i, k, buf, sizeof buf);
        hs_page_str(f, buf);
      }
    }
    fputc(']', f);
  }
  fputs("],\n\"m\":[", f);
  for (int m = 0; m < r->nmetrics; ++m) {
    fputs(m ? ",\n[" : "\n[", f);
    for (long i = 0, n = 0; i < r->nrows; i += stride, ++n) {
      if (n) fputc(',', f);
      exact(f, r->m[i * r->nmetrics + m]);
    }
    fputc(']', f);
  }
  fputs("]", f);
  summary(f, r);
  if (opt) {
    fputs(",\n\"objective\":[", f);
    for (long i = 0, n = 0; i < r->nrows; i += stride, ++n) {
      if (n) fputc(',', f);
      exact(f, r->objective[i]);
    }
    fputs("],\"feasible\":[", f);
    for (long i = 0, n = 0; i < r->nrows; i += stride, ++n)
      fputs(n ? (r->feasible[i] < 0 ? ",null" : r->feasible[i] ? ",true" : ",false")
              : (r->feasible[i] < 0 ? "null" : r->feasible[i] ? "true" : "false"),
            f);
    fputc(']', f);
  }
  return hs_page_close(f, HS_REPORT_STUDY);
}
