/* The HTML report writer (report.h): the page skeleton and the embedded assets (page.h),
 * and the record as JSON. All drawing and interaction is the page's script (web/page.js
 * with web/report.js; a study's page is study_page.c with web/study.js). */
#define _POSIX_C_SOURCE 200809L
#include "report/report.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>

#include "hscara/io.h"
#include "hscara/metrics.h"
#include "io/outfile.h"
#include "report/page.h"

/* generated at build time by web/embed.cmake */
extern const char hs_asset_uplot_version[];
extern const unsigned char hs_asset_page_js[], hs_asset_report_js[], hs_asset_study_js[],
    hs_asset_report_css[], hs_asset_uplot_js[], hs_asset_uplot_css[], hs_asset_uplot_license[];
extern const unsigned long hs_asset_page_js_len, hs_asset_report_js_len, hs_asset_study_js_len,
    hs_asset_report_css_len, hs_asset_uplot_js_len, hs_asset_uplot_css_len,
    hs_asset_uplot_license_len;

int hs_report_available(void) { return HS_HAVE_UPLOT && hs_asset_uplot_js_len > 0; }

/* ------------------------------------------------------------------ JSON */

/* A JSON string. '<' is written as \u003c so that no text can close the <script> element
 * that holds the data, whatever the scenario, the study or the command line contain. */
void hs_page_str(FILE *f, const char *s) {
  fputc('"', f);
  for (const unsigned char *p = (const unsigned char *)(s ? s : ""); *p; ++p) {
    switch (*p) {
    case '"': fputs("\\\"", f); break;
    case '\\': fputs("\\\\", f); break;
    case '\n': fputs("\\n", f); break;
    case '\r': fputs("\\r", f); break;
    case '\t': fputs("\\t", f); break;
    case '<': fputs("\\u003c", f); break;
    case '>': fputs("\\u003e", f); break;
    case '&': fputs("\\u0026", f); break;
    default:
      if (*p < 0x20) fprintf(f, "\\u%04x", *p);
      else fputc(*p, f);
    }
  }
  fputc('"', f);
}

/* %.9g as the CSV writer: the page shows the record's own values. JSON has no NaN or
 * infinity: null (the page treats it as a gap). */
void hs_page_num(FILE *f, double v) {
  if (isfinite(v)) fprintf(f, "%.9g", v);
  else fputs("null", f);
}

void hs_page_key(FILE *f, const char *k) {
  hs_page_str(f, k);
  fputc(':', f);
}

static void write_geometry(FILE *f, const hs_experiment_params *p, const char *source) {
  const hs_plant_params *pl = &p->plant;
  const hs_column_params *c = &pl->column;
  fputs("{", f);
  hs_page_key(f, "source");
  hs_page_str(f, source);
  fputs(",\"link_length\":[", f);
  hs_page_num(f, pl->arm.link_length[0]);
  fputc(',', f);
  hs_page_num(f, pl->arm.link_length[1]);
  fputs("],\"base_radius\":", f);
  hs_page_num(f, pl->arm.base_radius);
  fputs(",\"base_angle\":", f);
  hs_page_num(f, pl->arm.base_angle);
  fprintf(f, ",\"segments\":%d,\"section\":", c->segments);
  hs_page_str(f, c->section == HS_SECTION_DIRECT ? "direct" : "ibeam");
  fputs(",\"depth\":", f);
  hs_page_num(f, c->depth);
  fputs(",\"flange_width\":", f);
  hs_page_num(f, c->flange_width);
  fputs(",\"web_thickness\":", f);
  hs_page_num(f, c->web_thickness);
  fputs(",\"flange_thickness\":", f);
  hs_page_num(f, c->flange_thickness);
  fputs(",\"polar_moment\":", f);
  hs_page_num(f, c->polar_moment);
  fputs(",\"angle_limits\":[[", f);
  for (int i = 0; i < 2; ++i) {
    if (i) fputs("],[", f);
    hs_page_num(f, pl->actuator[i].angle_min);
    fputc(',', f);
    hs_page_num(f, pl->actuator[i].angle_max);
  }
  fputs("]]}", f);
}

static void write_metrics(FILE *f, const hs_report_input *in) {
  fputs("{", f);
  hs_page_key(f, "source");
  hs_page_str(f, in->metrics_source);
  fputs(",\"rows\":[", f);
  for (int k = 0; k < in->nmetrics; ++k) {
    const hs_report_metric *m = &in->metrics[k];
    fputs(k ? ",[" : "[", f);
    hs_page_str(f, m->name);
    fputc(',', f);
    /* +inf (never happened) is said in words */
    if (isinf(m->value) && m->value > 0) hs_page_str(f, "never");
    else hs_page_num(f, m->value);
    fputc(',', f);
    hs_page_str(f, m->unit);
    fputc(',', f);
    hs_page_str(f, m->description);
    fputc(']', f);
  }
  fputs("]}", f);
}

static void write_data(FILE *f, const hs_report_input *in) {
  const hs_recfile *r = in->rec;
  const long max_rows = in->max_rows > 1 ? in->max_rows : 4000;
  const long stride = r->nrows > max_rows ? (r->nrows + max_rows - 2) / (max_rows - 1) : 1;
  const hs_record_column *lib = hs_record_columns();
  fprintf(f, "\"rows_total\":%ld,\"stride\":%ld,\"columns\":[", r->nrows, stride);
  for (int j = 0; j < r->ncols; ++j) {
    int lj = hs_record_column_index(r->names[j]);
    fputs(j ? ",{" : "{", f);
    hs_page_key(f, "name");
    hs_page_str(f, r->names[j]);
    fputc(',', f);
    hs_page_key(f, "unit");
    hs_page_str(f, r->units[j]);
    fputc(',', f);
    hs_page_key(f, "description");
    hs_page_str(f, lj >= 0 ? lib[lj].description : "");
    fputc('}', f);
  }
  fputs("],\"data\":[", f);
  for (int j = 0; j < r->ncols; ++j) {
    const double *col = hs_recfile_column(r, j);
    fputs(j ? ",\n[" : "\n[", f);
    long written = 0;
    for (long i = 0; i < r->nrows; i += stride, ++written) {
      if (written) fputc(',', f);
      hs_page_num(f, col[i]);
    }
    /* the last row always: the run's final state is part of every report */
    if ((r->nrows - 1) % stride != 0) {
      fputc(',', f);
      hs_page_num(f, col[r->nrows - 1]);
    }
    fputc(']', f);
  }
  fputs("]", f);
}

static void write_provenance(FILE *f, const hs_report_input *in) {
  const hs_recfile *r = in->rec;
  char now[32];
  time_t t = time(NULL);
  struct tm tm;
  if (gmtime_r(&t, &tm)) strftime(now, sizeof now, "%Y-%m-%dT%H:%M:%SZ", &tm);
  else snprintf(now, sizeof now, "unknown");
  fputs("{", f);
  const char *keys[] = {"record", "version", "commit", "command", "date_utc", "scenario_name",
                        "report_generator", "report_date_utc"};
  const char *vals[] = {r->path, r->version, r->commit, r->command, r->date_utc,
                        r->scenario_name, in->generator, now};
  for (int k = 0; k < 8; ++k) {
    if (k) fputc(',', f);
    hs_page_key(f, keys[k]);
    if (vals[k]) hs_page_str(f, vals[k]);
    else fputs("null", f);
  }
  fprintf(f, ",\"record_format\":%d}", r->format);
}

void hs_report_write_escaped(FILE *f, const char *s) {
  for (; s && *s; ++s) {
    switch (*s) {
    case '<': fputs("&lt;", f); break;
    case '>': fputs("&gt;", f); break;
    case '&': fputs("&amp;", f); break;
    case '"': fputs("&quot;", f); break;
    default: fputc(*s, f);
    }
  }
}

static void write_asset(FILE *f, const unsigned char *a, unsigned long n) { fwrite(a, 1, n, f); }

void hs_page_open(FILE *f, const char *title, const char *generator) {
  fputs("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
        "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
        "<meta name=\"generator\" content=\"",
        f);
  hs_report_write_escaped(f, generator);
  fputs("\">\n<title>hscara report: ", f);
  hs_report_write_escaped(f, title);
  fputs("</title>\n"
        /* first, so that an error in any later script is caught and shown */
        "<script>window.hsErrors=[];window.addEventListener('error',function(e){"
        "window.hsErrors.push(String(e.message)+' ('+(e.lineno||0)+':'+(e.colno||0)+')');});"
        "</script>\n<style>\n",
        f);
  write_asset(f, hs_asset_uplot_css, hs_asset_uplot_css_len);
  fputs("\n</style>\n<style>\n", f);
  write_asset(f, hs_asset_report_css, hs_asset_report_css_len);
  fputs("\n</style>\n</head>\n<body>\n<noscript>This report draws with JavaScript.</noscript>\n"
        "<div id=\"app\"></div>\n<script type=\"application/json\" id=\"hs-data\">\n{",
        f);
}

int hs_page_close(FILE *f, hs_report_kind kind) {
  fputs(",\"plotlib\":", f);
  hs_page_str(f, hs_asset_uplot_version);
  fputs(",\"plotlib_license\":", f);
  hs_page_str(f, (const char *)hs_asset_uplot_license);
  fputs("}\n</script>\n<script>\n/* uPlot ", f);
  fputs(hs_asset_uplot_version, f);
  fputs(" (https://github.com/leeoniya/uPlot), MIT licence:\n", f);
  /* the licence text contains no comment terminator */
  write_asset(f, hs_asset_uplot_license, hs_asset_uplot_license_len);
  fputs("\n*/\n", f);
  write_asset(f, hs_asset_uplot_js, hs_asset_uplot_js_len);
  fputs("\n</script>\n<script>\n", f);
  write_asset(f, hs_asset_page_js, hs_asset_page_js_len);
  fputs("\n</script>\n<script>\n", f);
  if (kind == HS_REPORT_STUDY) write_asset(f, hs_asset_study_js, hs_asset_study_js_len);
  else write_asset(f, hs_asset_report_js, hs_asset_report_js_len);
  fputs("\n</script>\n</body>\n</html>\n", f);
  return ferror(f) ? -1 : 0;
}

static int write_run_page(FILE *f, const hs_report_input *in) {
  const hs_recfile *r = in->rec;
  hs_experiment_params defaults;
  const hs_experiment_params *geo = in->params;
  if (!geo) {
    hs_experiment_params_default(&defaults);
    geo = &defaults;
  }
  const char *title = r->scenario_name ? r->scenario_name : r->path;
  hs_page_open(f, title, in->generator);
  fprintf(f, "\"kind\":\"run\",\"title\":");
  hs_page_str(f, title);
  fputs(",\"provenance\":", f);
  write_provenance(f, in);
  fputs(",\"scenario\":", f);
  if (r->scenario) hs_page_str(f, r->scenario);
  else fputs("null", f);
  fputs(",\"geometry\":", f);
  write_geometry(f, geo, in->geometry_source ? in->geometry_source
                                              : "built-in default (the record carries no "
                                                "scenario)");
  fputs(",\"metrics\":", f);
  write_metrics(f, in);
  fputc(',', f);
  write_data(f, in);
  return hs_page_close(f, HS_REPORT_RUN);
}

typedef struct page_ctx {
  const hs_report_input *in;
  int study;
} page_ctx;

static int fill_page(FILE *f, void *ctx) {
  const page_ctx *c = ctx;
  return c->study ? hs_report_study_page(f, c->in) : write_run_page(f, c->in);
}

int hs_report_write(const char *dir, const hs_report_input *in, hs_error *err) {
  if (!hs_report_available())
    return hs_error_set(err, HS_EINVAL,
                        "this hscara was built without the page's plotting library (uPlot, "
                        "installed by npm when cmake configures): install nodejs and npm "
                        "(scripts/setup.sh) and configure again");
  const int study = in->kind == HS_REPORT_STUDY;
  if (study ? !in->study : in->kind != HS_REPORT_RUN || !in->rec)
    return hs_error_set(err, HS_EINVAL, "report: nothing to report (no record or study)");
  if (!study && hs_recfile_col(in->rec, "t") < 0)
    return hs_error_set(err, HS_EINVAL, "%s: no time column 't'", in->rec->path);
  /* a directory made here and left empty by a failure is taken away again */
  hs_outdir od;
  if (hs_outdir_make(&od, dir) != 0)
    return hs_error_set(err, HS_EIO, "%s: cannot create the directory: %s", od.path,
                        strerror(errno));
  char path[4096];
  page_ctx ctx = {in, study};
  int rc = snprintf(path, sizeof path, "%s/index.html", dir) >= (int)sizeof path
               ? hs_error_set(err, HS_EIO, "%s: path too long", dir)
               : hs_write_stdio(path, fill_page, &ctx, err);
  if (rc) hs_outdir_undo(&od);
  return rc;
}

/* ------------------------------------------------------------------ summaries */

#define ROW(nm, v, u, d) (out[n++] = (hs_report_metric){nm, v, u, d})

int hs_report_metrics_from_summary(const hs_summary *s, double wall, hs_report_metric *out) {
  /* the metrics table (hscara/metrics.h): the names, units and descriptions of
   * `run --summary json` and of the studies */
  hs_summary sw = *s;
  sw.wall_time = wall > 0.0 ? wall : 0.0;
  double v[HS_REPORT_MAX_METRICS];
  const int nt = hs_metric_count();
  if (nt > HS_REPORT_MAX_METRICS) return 0; /* tests/test_report.c checks that it fits */
  hs_summary_metrics(&sw, v);
  int n = 0;
  for (int i = 0; i < nt; ++i) {
    const hs_metric_info *m = hs_metric_at(i);
    ROW(m->name, v[i], m->unit, m->description);
  }
  return n;
}

/* A row of a quantity the metrics table has, computed here: its name, unit and
 * description from the table. */
static void table_row(hs_report_metric *out, int *n, const char *name, double v) {
  const hs_metric_info *m = hs_metric_at(hs_metric_index(name));
  out[(*n)++] = (hs_report_metric){m->name, v, m->unit, m->description};
}

int hs_report_metrics_from_record(const hs_recfile *r, hs_report_metric *out) {
  int n = 0;
  const long nr = r->nrows;
  const int jt = hs_recfile_col(r, "t");
  const double *t = hs_recfile_column(r, jt);
  /* largest |column| and its time, for each column that is there */
  static const struct { const char *col, *name, *unit, *desc; } peaks[] = {
      {"twist", "max_twist", "rad", "largest |column twist|"},
      {"torque1", "peak_torque1", "N m", "largest |hydraulic torque|, joint 1"},
      {"torque2", "peak_torque2", "N m", "largest |hydraulic torque|, joint 2"},
      {"omega1", "peak_joint_speed1", "rad/s", "largest |joint 1 speed|"},
      {"omega2", "peak_joint_speed2", "rad/s", "largest |joint 2 speed|"},
      {"v_ee", "peak_ee_speed", "m/s", "largest end-effector speed"},
      {"spool1", "peak_spool1", "-", "largest |valve 1 spool position|"},
      {"spool2", "peak_spool2", "-", "largest |valve 2 spool position|"},
  };
  for (size_t k = 0; k < sizeof peaks / sizeof peaks[0]; ++k) {
    int j = hs_recfile_col(r, peaks[k].col);
    if (j < 0) continue;
    const double *v = hs_recfile_column(r, j);
    double best = 0.0, when = t[0];
    for (long i = 0; i < nr; ++i)
      if (fabs(v[i]) > best) best = fabs(v[i]), when = t[i];
    ROW(peaks[k].name, best, peaks[k].unit, peaks[k].desc);
    if (k == 0) ROW("max_twist_time", when, "s", "when the twist was largest");
  }
  const int jx = hs_recfile_col(r, "x_ee"), jy = hs_recfile_col(r, "y_ee"),
            jxr = hs_recfile_col(r, "x_ref"), jyr = hs_recfile_col(r, "y_ref");
  if (jx >= 0 && jy >= 0 && jxr >= 0 && jyr >= 0) {
    const double *x = hs_recfile_column(r, jx), *y = hs_recfile_column(r, jy),
                 *xr = hs_recfile_column(r, jxr), *yr = hs_recfile_column(r, jyr);
    double worst = 0.0, sum2 = 0.0;
    for (long i = 0; i < nr; ++i) {
      double d = hypot(x[i] - xr[i], y[i] - yr[i]);
      if (d > worst) worst = d;
      sum2 += d * d;
    }
    table_row(out, &n, "max_path_dev", worst);
    ROW("rms_path_error", sqrt(sum2 / (double)nr), "m", "RMS of |EE - desired point| over "
                                                         "the record's rows");
    ROW("final_error_pos", hypot(x[nr - 1] - xr[nr - 1], y[nr - 1] - yr[nr - 1]), "m",
        "|EE - desired point| at the last row");
  }
  double pmin = INFINITY;
  static const char *const chambers[] = {"pa1", "pb1", "pa2", "pb2"};
  for (int k = 0; k < 4; ++k) {
    int j = hs_recfile_col(r, chambers[k]);
    if (j < 0) continue;
    const double *v = hs_recfile_column(r, j);
    for (long i = 0; i < nr; ++i)
      if (v[i] < pmin) pmin = v[i];
  }
  /* the record's pressures are gauge; the metric, as the table says, absolute */
  if (isfinite(pmin)) table_row(out, &n, "min_chamber_pressure", pmin + HS_P_ATM);
  ROW("duration", t[nr - 1] - t[0], "s", "time spanned by the record");
  return n;
}
