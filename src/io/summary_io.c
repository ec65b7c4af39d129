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

static void put_json(hs_outfile *o, const double *v, int n, const hs_provenance *prov,
                     const char *date) {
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
  hs_outfile_puts(o, "\n}\n");
}

static void put_csv(hs_outfile *o, const double *v, int n, const hs_provenance *prov,
                    const char *date) {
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
}

int hs_write_summary(const char *path, const char *format, const hs_summary *s,
                     const hs_provenance *prov, hs_error *err) {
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
  hs_outfile o;
  int rc = hs_outfile_begin(&o, path, err);
  if (!rc) {
    if (json) put_json(&o, v, n, prov, date);
    else put_csv(&o, v, n, prov, date);
    rc = hs_outfile_commit(&o, err);
  }
  free(v);
  return rc;
}
