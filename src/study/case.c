/* One case: parameters -> experiment -> run -> metrics, inside a worker process. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "hscara/io.h"
#include "hscara/sweep.h"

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

void hs_case_run_params(const hs_experiment_params *p, const hs_measured *measured,
                        const char *record_path, hs_case_result *out) {
  const double t0 = now_s();
  for (int i = 0; i < HS_STUDY_MAX_METRICS; ++i) out->metrics[i] = NAN;
  out->message[0] = '\0';
  hs_error err = {0};
  hs_experiment *e = NULL;
  if (hs_experiment_create(p, &e, &err) != HS_OK) {
    fail_case(out, HS_CASE_INPUT, &err);
  } else {
    int rc = hs_experiment_run(e, &err);
    if (rc != HS_OK) {
      /* an input the model only rejects once it runs is still an input error */
      fail_case(out, rc == HS_EINVAL || rc == HS_EUNREACHABLE ? HS_CASE_INPUT : HS_CASE_FAILED,
                &err);
    } else {
      hs_summary s;
      hs_experiment_summary(e, &s);
      s.wall_time = now_s() - t0;
      out->status = HS_CASE_OK;
      hs_study_metrics_of(e, &s, measured, out->metrics);
      if (record_path) {
        hs_table t;
        hs_record_table(hs_experiment_record(e), &t);
        if (hs_write_csv(record_path, &t, &err) != HS_OK)
          snprintf(out->message, sizeof out->message, "record not kept: %.400s", err.msg);
      }
    }
  }
  hs_experiment_free(&e);
  out->wall_time = now_s() - t0;
}

void hs_study_run_case(void *ctx, const hs_case_cmd *cmd, hs_case_result *out) {
  const hs_study_runner *r = ctx;
  const hs_study *s = r->study;
  out->id = cmd->id;
  hs_experiment_params p;
  hs_error err = {0};
  if (hs_study_params_at(s, cmd->x, &p, &err) != HS_OK) {
    for (int i = 0; i < HS_STUDY_MAX_METRICS; ++i) out->metrics[i] = NAN;
    fail_case(out, HS_CASE_INPUT, &err);
    return;
  }
  char path[4096];
  if (r->records_dir) snprintf(path, sizeof path, "%s/case-%06ld.csv", r->records_dir, cmd->id);
  hs_case_run_params(&p, s->measured.ncols ? &s->measured : NULL, r->records_dir ? path : NULL,
                     out);
}
