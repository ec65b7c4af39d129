/* One case: parameters -> experiment -> run -> metrics, inside a worker process. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "hscara/ensemble.h"
#include "hscara/handles.h"
#include "hscara/io.h"
#include "hscara/sweep.h"
#include "internal.h"

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void fail_case(hs_case_result *out, int status, hs_error *err) {
  out->status = status;
  hs_param_qualify_message(err->msg, sizeof err->msg);
  snprintf(out->message, sizeof out->message, "%s", err->msg);
}

/* The case's record with the provenance lines of a run's record: the command (the
 * sweep's), the name and the case's complete effective scenario, which `hscara run`
 * reads back to the same rows. */
static int write_kept_record(const char *path, const char *name, const hs_experiment_params *p,
                             const hs_record *rec, hs_error *err) {
  char title[300];
  snprintf(title, sizeof title, "%.250s", name ? name : "study case");
  char *scenario = hs_scenario_to_text(p, title);
  if (!scenario) return hs_error_set(err, HS_ENOMEM, "%s: out of memory", path);
  hs_table t;
  hs_record_table(rec, &t);
  const hs_provenance prov = {NULL, name, scenario, NULL};
  int rc = hs_write_record_csv(path, &t, &prov, err);
  free(scenario);
  return rc;
}

void hs_case_run_params(const hs_experiment_params *p, const hs_measured *measured,
                        const char *record_path, hs_case_result *out) {
  hs_case_run_named(p, measured, record_path, NULL, out);
}

/* After the run (rc its result): the case's status, metrics and kept record. */
static void case_finish(hs_experiment *e, int rc, hs_error *err, const hs_experiment_params *p,
                        const hs_measured *measured, const char *record_path,
                        const char *record_name, double t0, hs_case_result *out) {
  if (rc != HS_OK) {
    /* an input the model only rejects once it runs is still an input error */
    fail_case(out, rc == HS_EINVAL || rc == HS_EUNREACHABLE ? HS_CASE_INPUT : HS_CASE_FAILED,
              err);
    return;
  }
  hs_summary s;
  hs_experiment_summary(e, &s);
  s.wall_time = now_s() - t0;
  out->status = HS_CASE_OK;
  hs_study_metrics_of(e, &s, measured, out->metrics);
  if (record_path &&
      write_kept_record(record_path, record_name, p, hs_experiment_record(e), err) != HS_OK)
    snprintf(out->message, sizeof out->message, "record not kept: %.400s", err->msg);
}

static void case_clear(hs_case_result *out) {
  for (int i = 0; i < HS_STUDY_MAX_METRICS; ++i) out->metrics[i] = NAN;
  out->message[0] = '\0';
}

void hs_case_run_named(const hs_experiment_params *p, const hs_measured *measured,
                       const char *record_path, const char *record_name, hs_case_result *out) {
  const double t0 = now_s();
  case_clear(out);
  hs_error err = {0};
  hs_experiment *e = NULL;
  if (hs_experiment_create(p, &e, &err) != HS_OK) {
    fail_case(out, HS_CASE_INPUT, &err);
  } else {
    int rc = hs_experiment_run(e, &err);
    case_finish(e, rc, &err, p, measured, record_path, record_name, t0, out);
  }
  hs_experiment_free(&e);
  out->wall_time = now_s() - t0;
}

/* Record j >= 1 of a multi-record identification run at x: its part of the measured
 * metrics added into out (slot0: its first column's measured_rms_i); HS_OK or the run's
 * error. */
static int run_more(const hs_study *s, const hs_measured *m, const double *x, int slot0,
                    hs_case_result *out, hs_error *err) {
  hs_experiment_params p;
  int rc = hs_study_params_from(s, m->base ? m->base : &s->base, x, &p, err);
  if (rc) return rc;
  hs_experiment *e = NULL;
  if ((rc = hs_experiment_create(&p, &e, err)) == HS_OK && (rc = hs_experiment_run(e, err)) == HS_OK) {
    const int i1 = hs_study_metric_index("measured_rms_1");
    hs_measured_add_metrics(m, hs_experiment_record(e), slot0,
                            &out->metrics[hs_study_metric_index("measured_rms")],
                            &out->metrics[i1], 5, &out->metrics[hs_study_metric_index("measured_ssr")]);
  }
  hs_experiment_free(&e);
  return rc;
}

/* The record path and scenario name of case id. */
static void case_names(const hs_study_runner *r, long id, char *path, size_t np, char *name,
                       size_t nn) {
  if (r->records_dir) snprintf(path, np, "%s/case-%06ld.csv", r->records_dir, id);
  snprintf(name, nn, "%s-case-%06ld", r->study->name, id);
}

void hs_study_run_case(void *ctx, const hs_case_cmd *cmd, hs_case_result *out) {
  const hs_study_runner *r = ctx;
  const hs_study *s = r->study;
  out->id = cmd->id;
  hs_experiment_params p;
  hs_error err = {0};
  /* the first measured record's scenario (its own set:, or the study's base) */
  const hs_experiment_params *base = s->measured.base ? s->measured.base : &s->base;
  if (hs_study_params_from(s, base, cmd->x, &p, &err) != HS_OK) {
    for (int i = 0; i < HS_STUDY_MAX_METRICS; ++i) out->metrics[i] = NAN;
    fail_case(out, HS_CASE_INPUT, &err);
    return;
  }
  char path[4096], name[HS_STUDY_NAME_LEN + 40];
  case_names(r, cmd->id, path, sizeof path, name, sizeof name);
  hs_case_run_named(&p, s->measured.ncols ? &s->measured : NULL, r->records_dir ? path : NULL,
                    name, out);
  /* the further records of an identification: the case's other metrics are the first
   * record's, the measured ones summed over every record */
  int slot = s->measured.ncols;
  const double t0 = now_s();
  for (int j = 0; j < s->nmore && out->status == HS_CASE_OK; ++j) {
    int rc = run_more(s, &s->more[j], cmd->x, slot, out, &err);
    if (rc) {
      char msg[2 * sizeof err.msg];
      snprintf(msg, sizeof msg, "measured record %d (%.200s): %s", j + 2, s->more[j].path,
               err.msg);
      msg[sizeof err.msg - 1] = '\0';
      memcpy(err.msg, msg, sizeof err.msg);
      for (int i = 0; i < HS_STUDY_MAX_METRICS; ++i) out->metrics[i] = NAN;
      fail_case(out, rc == HS_EINVAL || rc == HS_EUNREACHABLE ? HS_CASE_INPUT : HS_CASE_FAILED,
                &err);
    }
    slot += s->more[j].ncols;
  }
  out->wall_time += now_s() - t0;
}

void hs_study_run_cases(void *ctx, const hs_case_cmd *cmd, int n, hs_case_result *out) {
  const hs_study_runner *r = ctx;
  const hs_study *s = r->study;
  /* one at a time: no lanes, an identification's measured records, a single case */
  if (r->lanes <= 1 || n <= 1 || s->measured.ncols || s->nmore) {
    for (int i = 0; i < n; ++i) hs_study_run_case(ctx, &cmd[i], &out[i]);
    return;
  }
  const double t0 = now_s();
  hs_experiment_params *p = calloc((size_t)n, sizeof *p);
  hs_experiment **e = calloc((size_t)n, sizeof *e);
  hs_experiment **run = calloc((size_t)n, sizeof *run);
  hs_error *err = calloc((size_t)n, sizeof *err);
  int *rc = calloc((size_t)n, sizeof *rc), *at = calloc((size_t)n, sizeof *at);
  if (!p || !e || !run || !err || !rc || !at) {
    free(p), free(e), free(run), free(err), free(rc), free(at);
    for (int i = 0; i < n; ++i) hs_study_run_case(ctx, &cmd[i], &out[i]);
    return;
  }
  int nrun = 0;
  for (int i = 0; i < n; ++i) {
    out[i].id = cmd[i].id;
    case_clear(&out[i]);
    if (hs_study_params_from(s, s->measured.base ? s->measured.base : &s->base, cmd[i].x, &p[i],
                             &err[i]) != HS_OK ||
        hs_experiment_create(&p[i], &e[i], &err[i]) != HS_OK) {
      fail_case(&out[i], HS_CASE_INPUT, &err[i]);
      continue;
    }
    run[nrun] = e[i];
    at[nrun++] = i;
  }
  int *rcr = calloc((size_t)(nrun > 0 ? nrun : 1), sizeof *rcr);
  hs_error *errr = calloc((size_t)(nrun > 0 ? nrun : 1), sizeof *errr);
  if (rcr && errr) {
    hs_experiment_run_lanes(run, nrun, r->lanes, rcr, errr, NULL);
  } else {
    for (int j = 0; j < nrun && rcr && errr; ++j) rcr[j] = hs_experiment_run(run[j], &errr[j]);
  }
  for (int j = 0; j < nrun; ++j) {
    const int i = at[j];
    char path[4096], name[HS_STUDY_NAME_LEN + 40];
    case_names(r, cmd[i].id, path, sizeof path, name, sizeof name);
    if (!rcr || !errr) {
      hs_error e2 = {0};
      hs_error_set(&e2, HS_ENOMEM, "out of memory");
      fail_case(&out[i], HS_CASE_FAILED, &e2);
      continue;
    }
    case_finish(e[i], rcr[j], &errr[j], &p[i], NULL, r->records_dir ? path : NULL, name, t0,
                &out[i]);
  }
  /* the batch's time, shared among its cases */
  const double wall = (now_s() - t0) / n;
  for (int i = 0; i < n; ++i) {
    out[i].wall_time = wall;
    hs_experiment_free(&e[i]);
  }
  free(rcr), free(errr);
  free(p), free(e), free(run), free(err), free(rc), free(at);
}
