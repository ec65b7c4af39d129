/* A run's summary in machine form (hs_write_summary, include/hscara/io.h): every metric
 * of the metrics table (hscara/metrics.h), in its order, with its unit. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/io.h"
#include "hscara/metrics.h"
#include "outfile.h"

static void json_string(hs_outfile *o, const char *s) {
  hs_outfile_write(o, "\"", 1);
  for (const unsigned char *c = (const unsigned char *)(s ? s : ""); *c; ++c) {
    if (*c == '"' || *c == '\\') {
      char e[2] = {'\\', (char)*c};
      hs_outfile_write(o, e, 2);
    } else if (*c < 0x20) {
      hs_outfile_printf(o, "\\u%04x", *c);
    } else {
      hs_outfile_write(o, c, 1);
    }
  }
  hs_outfile_write(o, "\"", 1);
}

static void csv_field(hs_outfile *o, const char *s) { /* RFC 4180 quoting */
  hs_outfile_write(o, "\"", 1);
  for (const char *c = s ? s : ""; *c; ++c)
    hs_outfile_write(o, *c == '"' ? "\"\"" : c, *c == '"' ? 2 : 1);
  hs_outfile_write(o, "\"", 1);
}

/* One learnt-cycle figure: a name, its value (NaN or inf: null), unit and description. */
typedef struct cycle_item {
  const char *group; /* "cycle", "ilc", "rls" */
  char name[40];
  double v;
  const char *unit, *description;
} cycle_item;

#define CYCLE_ITEMS_FIXED 16 /* the items besides the per-cycle ones */

/* The cycle's figures in order, grouped (it: CYCLE_ITEMS_FIXED + ncycles); returns how
 * many. The per-cycle cut RMS values are the items cut_rms_1, cut_rms_2, ... */
static int cycle_items(const hs_summary_cycle *c, cycle_item *it) {
  int n = 0;
  if (!c || c->ncycles <= 0) return 0;
  const int nc = c->ncycles;
#define ITEM(G, N, V, U, D) (it[n] = (cycle_item){G, "", (V), U, D}, snprintf(it[n].name, sizeof it[n].name, "%s", N), ++n)
  ITEM("cycle", "count", (double)c->ncycles, "-", "cycles of the run (traj.cycle.count)");
  for (int k = 0; k < nc; ++k) {
    ITEM("cycle", "", c->cut_rms[k], "m", "RMS of |EE - desired| during this cycle's cut");
    snprintf(it[n - 1].name, sizeof it[n - 1].name, "cut_rms_%d", k + 1);
  }
  ITEM("cycle", "cut_rms_goal_m", c->cut_rms_goal, "m", "the goal the next figure judges");
  ITEM("cycle", "cut_rms_within_goal_from_cycle",
       c->within_goal_from > 0 ? (double)c->within_goal_from : INFINITY, "-",
       "the cycle (1-based) from which on every cycle's cut RMS is within the goal "
       "(inf: the last one is not)");
  const hs_loop_learn_info *li = c->learn;
  if (li && li->ilc) {
    ITEM("ilc", "cycles_learnt", (double)li->ilc_cycles, "-", "ILC updates made (cycles learnt)");
    ITEM("ilc", "cycles_to_converge",
         li->ilc_converged_at > 0 ? (double)li->ilc_converged_at : INFINITY, "-",
         "the update (1-based) from which on every update changed the correction by less "
         "than control.ilc.tolerance_rad RMS (inf: not converged)");
    ITEM("ilc", "last_error_rad", li->ilc_last_error, "rad",
         "RMS of the last learnt cycle's joint-mapped EE error");
    ITEM("ilc", "last_change_rad", li->ilc_last_change, "rad",
         "RMS change of the correction at the last update");
  }
  if (li && li->rls) {
    ITEM("rls", "payload_estimate_kg", li->payload_estimate, "kg",
         "the payload estimate at the end of the run");
    ITEM("rls", "updates", (double)li->rls_updates, "-", "samples that updated the estimate");
    ITEM("rls", "payload_at_last_cycle_kg", c->payload_at_last_cycle, "kg",
         "the estimate at the last cycle's start (the one its feed-forward took)");
    ITEM("rls", "final_relative_change",
         (li->payload_estimate - c->payload_at_last_cycle) / fabs(li->payload_estimate), "-",
         "(estimate at the end - at the last cycle's start) / |estimate at the end|");
    ITEM("rls", "plant_payload_kg", li->plant_payload, "kg", "the plant's payload at the end");
  }
#undef ITEM
  return n;
}

static void put_num(hs_outfile *o, double v) {
  char num[HS_FORMAT_DOUBLE_MAX];
  if (isfinite(v)) {
    hs_format_double(v, num);
    hs_outfile_puts(o, num);
  } else {
    hs_outfile_puts(o, "null");
  }
}

/* A per-cycle item: "cut_rms_K" (K = 1, 2, ...), written as one array. */
static int per_cycle(const cycle_item *it) {
  return strncmp(it->name, "cut_rms_", 8) == 0 && it->name[8] >= '0' && it->name[8] <= '9';
}

static void put_json_cycle(hs_outfile *o, const cycle_item *it, int n) {
  for (int i = 0; i < n;) {
    const char *group = it[i].group;
    hs_outfile_printf(o, ",\n  \"%s\": {", group);
    for (int first = 1; i < n && strcmp(it[i].group, group) == 0; first = 0) {
      hs_outfile_puts(o, first ? "\n    " : ",\n    ");
      if (per_cycle(&it[i])) {
        hs_outfile_puts(o, "\"cut_rms_per_cycle_m\": [");
        for (int k = 0; i < n && per_cycle(&it[i]); ++i, ++k) {
          if (k) hs_outfile_puts(o, ", ");
          put_num(o, it[i].v);
        }
        hs_outfile_puts(o, "]");
        continue;
      }
      json_string(o, it[i].name);
      hs_outfile_puts(o, ": ");
      put_num(o, it[i].v);
      ++i;
    }
    hs_outfile_puts(o, "\n  }");
  }
}

static void put_json(hs_outfile *o, const double *v, int n, const hs_provenance *prov,
                     const char *date, const char *method, const cycle_item *it, int nit) {
  hs_outfile_puts(o, "{\n  \"format\": \"hscara-summary 1\",\n  \"hscara_version\": ");
  json_string(o, hs_version());
  hs_outfile_puts(o, ",\n  \"hscara_commit\": ");
  json_string(o, hs_commit());
  hs_outfile_puts(o, ",\n  \"command\": ");
  json_string(o, prov && prov->command ? prov->command : hs_provenance_command());
  hs_outfile_puts(o, ",\n  \"date_utc\": ");
  json_string(o, date);
  if (prov && prov->scenario_name) {
    hs_outfile_puts(o, ",\n  \"scenario_name\": ");
    json_string(o, prov->scenario_name);
  }
  if (method) {
    hs_outfile_puts(o, ",\n  \"solver_method\": ");
    json_string(o, method);
  }
  char num[HS_FORMAT_DOUBLE_MAX];
  for (int pass = 0; pass < 3; ++pass) { /* metrics, units, never */
    static const char *const head[3] = {",\n  \"metrics\": {", ",\n  \"units\": {",
                                        ",\n  \"never\": ["};
    hs_outfile_puts(o, head[pass]);
    int first = 1;
    for (int i = 0; i < n; ++i) {
      const hs_metric_info *m = hs_metric_at(i);
      if (pass == 2 && !(isinf(v[i]) && v[i] > 0)) continue;
      hs_outfile_puts(o, first ? "\n    " : ",\n    ");
      first = 0;
      json_string(o, m->name);
      if (pass == 2) continue;
      hs_outfile_puts(o, ": ");
      if (pass == 1) {
        json_string(o, m->unit);
      } else if (isfinite(v[i])) {
        hs_format_double(v[i], num);
        hs_outfile_puts(o, num);
      } else {
        hs_outfile_puts(o, "null"); /* JSON has no inf or NaN: see "never" */
      }
    }
    hs_outfile_puts(o, first ? (pass == 2 ? "]" : "}") : (pass == 2 ? "\n  ]" : "\n  }"));
  }
  put_json_cycle(o, it, nit);
  hs_outfile_puts(o, "\n}\n");
}

static void put_csv(hs_outfile *o, const double *v, int n, const hs_provenance *prov,
                    const char *date, const char *method, const cycle_item *it, int nit) {
  hs_outfile_printf(o, "# hscara-summary 1\n# version: %s\n# commit: %s\n", hs_version(),
                    hs_commit());
  const char *cmd = prov && prov->command ? prov->command : hs_provenance_command();
  hs_outfile_puts(o, "# command: ");
  for (const char *c = cmd; *c; ++c) hs_outfile_write(o, *c == '\n' ? " " : c, 1);
  hs_outfile_printf(o, "\n# date_utc: %s\n", date);
  if (prov && prov->scenario_name) {
    hs_outfile_puts(o, "# scenario_name: ");
    for (const char *c = prov->scenario_name; *c; ++c)
      hs_outfile_write(o, (unsigned char)*c < 0x20 ? "?" : c, 1);
    hs_outfile_puts(o, "\n");
  }
  if (method) hs_outfile_printf(o, "# solver_method: %s\n", method);
  hs_outfile_puts(o, "metric,value,unit,description\n");
  char num[HS_FORMAT_DOUBLE_MAX];
  for (int i = 0; i < n; ++i) {
    const hs_metric_info *m = hs_metric_at(i);
    hs_format_double(v[i], num); /* inf for never, nan for not applicable */
    hs_outfile_printf(o, "%s,%s,", m->name, num);
    csv_field(o, m->unit);
    hs_outfile_puts(o, ",");
    csv_field(o, m->description);
    hs_outfile_puts(o, "\n");
  }
  for (int i = 0; i < nit; ++i) {
    hs_format_double(it[i].v, num);
    hs_outfile_printf(o, "%s_%s,%s,", it[i].group, it[i].name, num);
    csv_field(o, it[i].unit);
    hs_outfile_puts(o, ",");
    csv_field(o, it[i].description);
    hs_outfile_puts(o, "\n");
  }
}

int hs_summary_cycle_within(const double *cut_rms, int n, double goal) {
  int from = 0;
  for (int k = n - 1; k >= 0 && cut_rms[k] <= goal; --k) from = k + 1;
  return from;
}

int hs_write_summary(const char *path, const char *format, const hs_summary *s,
                     const hs_provenance *prov, hs_error *err) {
  return hs_write_summary_cycle(path, format, s, NULL, prov, err);
}

int hs_write_summary_cycle(const char *path, const char *format, const hs_summary *s,
                           const hs_summary_cycle *cyc, const hs_provenance *prov,
                           hs_error *err) {
  const int json = format && strcmp(format, "json") == 0;
  if (!json && !(format && strcmp(format, "csv") == 0))
    return hs_error_set(err, HS_EINVAL, "summary: format '%s': expected json or csv",
                        format ? format : "");
  const int n = hs_metric_count();
  double *v = malloc(sizeof(double) * (size_t)(n > 0 ? n : 1));
  if (!v) return hs_error_set(err, HS_ENOMEM, "%s: out of memory", path);
  hs_summary_metrics(s, v);
  char date[32];
  if (prov && prov->date_utc) snprintf(date, sizeof date, "%s", prov->date_utc);
  else hs_provenance_now(date, sizeof date);
  const int ncyc = cyc && cyc->ncycles > 0 ? cyc->ncycles : 0;
  cycle_item *it = malloc(sizeof *it * (size_t)(CYCLE_ITEMS_FIXED + ncyc));
  if (!it) {
    free(v);
    return hs_error_set(err, HS_ENOMEM, "%s: out of memory", path);
  }
  const int nit = cycle_items(cyc, it);
  hs_outfile o;
  int rc = hs_outfile_begin(&o, path, err);
  if (!rc) {
    const char *method = hs_solver_method_key(s->method);
    if (json) put_json(&o, v, n, prov, date, method, it, nit);
    else put_csv(&o, v, n, prov, date, method, it, nit);
    rc = hs_outfile_commit(&o, err);
  }
  free(it);
  free(v);
  return rc;
}
