/* hscara rt: the closed loop in real time for controller-in-the-loop tests (virtual
 * commissioning), over UDP, Modbus TCP or shared memory. docs/realtime.md. */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "io/outfile.h"
#include "rt/rt.h"
#include "sim/system.h"

enum { OPT_SET = 1, OPT_OUT, OPT_QUIET, OPT_NAME, OPT_SUMMARY, OPT_SUMMARY_FILE, OPT_PERIOD,
       OPT_DURATION, OPT_WATCHDOG, OPT_CONTROLLER, OPT_UDP, OPT_PEER, OPT_MODBUS, OPT_SHM,
       OPT_OFFLINE, OPT_OFFLINE_TIMEOUT, OPT_CHECK, OPT_PRIORITY, OPT_NO_LOCK, OPT_CPU,
       OPT_LAYOUT };

static const hs_cli_option options[] = {{"set", 's', 1, OPT_SET},
                                        {"output", 'o', 1, OPT_OUT},
                                        {"quiet", 'q', 0, OPT_QUIET},
                                        {"name", 0, 1, OPT_NAME},
                                        {"summary", 0, 1, OPT_SUMMARY},
                                        {"summary-file", 0, 1, OPT_SUMMARY_FILE},
                                        {"period", 0, 1, OPT_PERIOD},
                                        {"duration", 0, 1, OPT_DURATION},
                                        {"watchdog", 0, 1, OPT_WATCHDOG},
                                        {"controller", 0, 1, OPT_CONTROLLER},
                                        {"udp", 0, 1, OPT_UDP},
                                        {"peer", 0, 1, OPT_PEER},
                                        {"modbus", 0, 1, OPT_MODBUS},
                                        {"shm", 0, 1, OPT_SHM},
                                        {"offline", 0, 0, OPT_OFFLINE},
                                        {"offline-timeout", 0, 1, OPT_OFFLINE_TIMEOUT},
                                        {"check", 0, 0, OPT_CHECK},
                                        {"priority", 0, 1, OPT_PRIORITY},
                                        {"no-lock", 0, 0, OPT_NO_LOCK},
                                        {"cpu", 0, 1, OPT_CPU},
                                        {"layout", 0, 0, OPT_LAYOUT},
                                        {NULL, 0, 0, 0}};

static volatile sig_atomic_t g_stop = 0;
static void on_signal(int sig) {
  (void)sig;
  g_stop = 1;
}

static int parse_seconds(const char *opt, const char *arg, double lo, double *out) {
  char *end;
  errno = 0;
  double v = strtod(arg, &end);
  if (!*arg || *end || errno == ERANGE || !isfinite(v) || v < lo) {
    hs_cli_error("rt", "%s '%s': expected a number of seconds >= %g", opt, arg, lo);
    return -1;
  }
  *out = v;
  return 0;
}

/* The writer thread's sink: both CSV streams, the events on stderr. */
typedef struct sink_ctx {
  hs_csv_writer *rec, *tim;
  int quiet;
  long shown[8], hidden;
} sink_ctx;

static int sink_row(void *ctx, const double *row) {
  sink_ctx *c = ctx;
  return c->rec ? hs_csv_write_row(c->rec, row) : 0;
}
static int sink_timing(void *ctx, const double *row) {
  sink_ctx *c = ctx;
  return c->tim ? hs_csv_write_row(c->tim, row) : 0;
}
static void sink_event(void *ctx, const hs_rt_event *ev) {
  sink_ctx *c = ctx;
  if (ev->kind < 1 || ev->kind > 7) return;
  /* the watchdog's every change; of the frequent kinds the first 10 */
  const int always = ev->kind == HS_RT_EV_WATCHDOG_TRIP || ev->kind == HS_RT_EV_WATCHDOG_CLEAR;
  if (!always && c->shown[ev->kind] >= 10) {
    ++c->hidden;
    return;
  }
  ++c->shown[ev->kind];
  if (c->quiet && !always) return;
  switch (ev->kind) {
  case HS_RT_EV_WATCHDOG_TRIP:
    fprintf(stderr, "hscara: rt: t = %.6f s: watchdog: no command for %.6g s: valves to null\n",
            ev->t, ev->value);
    break;
  case HS_RT_EV_WATCHDOG_CLEAR:
    fprintf(stderr, "hscara: rt: t = %.6f s: watchdog: commands again\n", ev->t);
    break;
  case HS_RT_EV_OVERRUN:
    fprintf(stderr, "hscara: rt: t = %.6f s: overrun: the period's work ended %.3g s after "
            "the next deadline\n", ev->t, ev->value);
    break;
  case HS_RT_EV_BAD_DATAGRAM:
    fprintf(stderr, "hscara: rt: t = %.6f s: a datagram of %.0f bytes ignored (a command is "
            "16: two little-endian float64)\n", ev->t, ev->value);
    break;
  case HS_RT_EV_BAD_COMMAND:
    fprintf(stderr, "hscara: rt: t = %.6f s: command refused: %g is not finite (the one "
            "before stays in force)\n", ev->t, ev->value);
    break;
  case HS_RT_EV_CLAMPED:
    fprintf(stderr, "hscara: rt: t = %.6f s: command %g clamped to the valve's saturation\n",
            ev->t, ev->value);
    break;
  case HS_RT_EV_TIMEOUT:
    fprintf(stderr, "hscara: rt: t = %.6f s: offline: no answer within %g s\n", ev->t, ev->value);
    break;
  default: break;
  }
}

static void warn_cb(void *ctx, const char *msg) {
  if (!*(const int *)ctx) fprintf(stderr, "hscara: rt: warning: %s\n", msg);
}

/* ---- the machine summary: the timing metrics, with units ---- */
typedef struct metric {
  const char *name, *unit;
  double v;
} metric;

static int collect(const hs_rt_stats *s, double period, metric *m) {
  int n = 0;
#define M(nm, u, val) m[n++] = (metric){nm, u, (double)(val)}
  M("periods", "-", s->periods);
  M("period_s", "s", period);
  M("sim_time_s", "s", s->sim_time);
  M("wall_time_s", "s", s->wall_time);
  M("overruns", "-", s->overruns);
  M("overrun_fraction", "-", s->periods ? (double)s->overruns / (double)s->periods : 0.0);
  M("first_overrun_t_s", "s", s->first_overrun_t >= 0.0 ? s->first_overrun_t : NAN);
  M("last_overrun_t_s", "s", s->last_overrun_t >= 0.0 ? s->last_overrun_t : NAN);
  M("jitter_p50_s", "s", s->latency.p50);
  M("jitter_p99_s", "s", s->latency.p99);
  M("jitter_p999_s", "s", s->latency.p999);
  M("jitter_max_s", "s", s->latency.max);
  M("jitter_mean_s", "s", s->latency.mean);
  M("exec_p50_s", "s", s->exec.p50);
  M("exec_p99_s", "s", s->exec.p99);
  M("exec_p999_s", "s", s->exec.p999);
  M("exec_max_s", "s", s->exec.max);
  M("step_p50_s", "s", s->step.p50);
  M("step_p99_s", "s", s->step.p99);
  M("step_max_s", "s", s->step.max);
  M("watchdog_trips", "-", s->watchdog_trips);
  M("first_watchdog_trip_t_s", "s", s->first_trip_t >= 0.0 ? s->first_trip_t : NAN);
  M("commands", "-", s->commands);
  M("bad_datagrams", "-", s->bad_datagrams);
  M("bad_commands", "-", s->bad_commands);
  M("clamped_commands", "-", s->clamped_commands);
  M("send_errors", "-", s->send_errors);
  M("dropped_rows", "-", s->dropped_rows);
  M("offline_timeouts", "-", s->timeouts);
  M("sched_fifo", "-", s->sched_fifo);
  M("memory_locked", "-", s->locked);
  M("stopped_by_signal", "-", s->stopped);
  M("final_theta1_rad", "rad", s->final_theta[0]);
  M("final_theta2_rad", "rad", s->final_theta[1]);
#undef M
  return n;
}

typedef struct sbuf {
  char *b;
  size_t n, cap;
  int oom;
} sbuf;

static void sb_printf(sbuf *s, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
static void sb_printf(sbuf *s, const char *fmt, ...) {
  for (;;) {
    va_list ap;
    va_start(ap, fmt);
    int k = vsnprintf(s->b ? s->b + s->n : NULL, s->b ? s->cap - s->n : 0, fmt, ap);
    va_end(ap);
    if (k < 0) return;
    if (s->b && s->n + (size_t)k < s->cap) {
      s->n += (size_t)k;
      return;
    }
    size_t cap = (s->cap ? 2 * s->cap : 4096) + (size_t)k;
    char *nb = realloc(s->b, cap);
    if (!nb) {
      s->oom = 1;
      return;
    }
    s->b = nb;
    s->cap = cap;
  }
}

static void sb_json_string(sbuf *s, const char *str) {
  sb_printf(s, "\"");
  for (const unsigned char *c = (const unsigned char *)str; *c; ++c) {
    if (*c == '"' || *c == '\\') sb_printf(s, "\\%c", *c);
    else if (*c < 0x20) sb_printf(s, "\\u%04x", *c);
    else sb_printf(s, "%c", *c);
  }
  sb_printf(s, "\"");
}

static int write_summary(const char *path, const char *fmt, const char *name,
                         const hs_rt_stats *st, double period) {
  metric m[64];
  const int n = collect(st, period, m);
  char date[32], num[HS_FORMAT_DOUBLE_MAX];
  hs_provenance_now(date, sizeof date);
  sbuf s = {NULL, 0, 0, 0};
  if (strcmp(fmt, "json") == 0) {
    sb_printf(&s, "{\n  \"format\": \"hscara-rt-summary 1\",\n  \"hscara_version\": ");
    sb_json_string(&s, hs_version());
    sb_printf(&s, ",\n  \"hscara_commit\": ");
    sb_json_string(&s, hs_commit());
    sb_printf(&s, ",\n  \"command\": ");
    sb_json_string(&s, hs_provenance_command());
    sb_printf(&s, ",\n  \"date_utc\": ");
    sb_json_string(&s, date);
    sb_printf(&s, ",\n  \"scenario_name\": ");
    sb_json_string(&s, name);
    for (int pass = 0; pass < 2; ++pass) {
      sb_printf(&s, pass ? ",\n  \"units\": {" : ",\n  \"metrics\": {");
      for (int i = 0; i < n; ++i) {
        sb_printf(&s, "%s\n    \"%s\": ", i ? "," : "", m[i].name);
        if (pass) {
          sb_printf(&s, "\"%s\"", m[i].unit);
        } else if (isfinite(m[i].v)) {
          hs_format_double(m[i].v, num);
          sb_printf(&s, "%s", num);
        } else {
          sb_printf(&s, "null"); /* did not occur (no overrun, no trip) */
        }
      }
      sb_printf(&s, "\n  }");
    }
    sb_printf(&s, "\n}\n");
  } else {
    sb_printf(&s, "# hscara-rt-summary 1\n# version: %s\n# commit: %s\n# date_utc: %s\n",
              hs_version(), hs_commit(), date);
    sb_printf(&s, "metric,value,unit\n");
    for (int i = 0; i < n; ++i) {
      hs_format_double(m[i].v, num);
      sb_printf(&s, "%s,%s,%s\n", m[i].name, num, m[i].unit);
    }
  }
  if (s.oom) {
    free(s.b);
    hs_cli_error("rt", "%s: out of memory", path);
    return HS_EXIT_USAGE;
  }
  hs_error err = {0};
  int rc = hs_write_text(path, s.b, s.n, &err);
  free(s.b);
  if (rc) {
    hs_cli_error("rt", "%s", err.msg);
    return HS_EXIT_USAGE;
  }
  return HS_EXIT_OK;
}

static void print_dist(FILE *f, const char *label, const hs_rt_dist *d) {
  fprintf(f, "  %-22s p50 %7.1f us, p99 %7.1f us, p99.9 %7.1f us, max %8.1f us\n", label,
          1e6 * d->p50, 1e6 * d->p99, 1e6 * d->p999, 1e6 * d->max);
}

static void print_summary(FILE *f, const char *name, const hs_rt_options *o,
                          const hs_rt_stats *s, const char *rec_path) {
  const double deg = 180.0 / HS_PI;
  fprintf(f, "scenario %s in real time: %ld periods of %g s (%.4g s simulated in %.4g s wall "
          "time), %s controller%s\n", name, s->periods, o->period, s->sim_time, s->wall_time,
          o->internal ? "internal" : "external", o->offline ? ", offline (lockstep, no wall "
          "clock)" : "");
  fprintf(f, "  scheduling             %s, memory %s%s\n",
          s->sched_fifo ? "SCHED_FIFO" : "normal priority (no SCHED_FIFO)",
          s->locked ? "locked" : "not locked", s->stopped ? "; stopped by a signal" : "");
  if (!o->offline) {
    print_dist(f, "wake-up latency", &s->latency);
    print_dist(f, "period's work done", &s->exec);
  }
  print_dist(f, "plant step", &s->step);
  fprintf(f, "  overruns               %ld (%.3g %% of the periods)", s->overruns,
          s->periods ? 100.0 * (double)s->overruns / (double)s->periods : 0.0);
  if (s->overruns) fprintf(f, ", first at %.6g s, last at %.6g s", s->first_overrun_t, s->last_overrun_t);
  fputs("\n", f);
  if (!o->internal) {
    fprintf(f, "  commands               %ld taken, %ld bad datagrams, %ld refused (not "
            "finite), %ld clamped\n", s->commands, s->bad_datagrams, s->bad_commands,
            s->clamped_commands);
    fprintf(f, "  watchdog               %ld trips", s->watchdog_trips);
    if (s->watchdog_trips) fprintf(f, ", first at %.6g s", s->first_trip_t);
    if (o->offline) fprintf(f, "; %ld periods without an answer in time", s->timeouts);
    fputs("\n", f);
  }
  if (s->send_errors) fprintf(f, "  send errors            %ld\n", s->send_errors);
  if (s->dropped_rows) fprintf(f, "  rows dropped           %ld (the writer fell behind)\n", s->dropped_rows);
  fprintf(f, "  final angles           joint 1 %.6g deg, joint 2 %.6g deg\n",
          s->final_theta[0] * deg, s->final_theta[1] * deg);
  if (rec_path) fprintf(f, "  output                 %s (and its -timing.csv)\n", rec_path);
}

static int rt_main(int argc, char **argv) {
  hs_cli_parser ps = {argc, argv, 1, 0, "rt"};
  hs_cli_scenario sc = {NULL, (const char **)argv, 0};
  const char *out = NULL, *base_name = NULL, *arg, *summary_fmt = NULL, *summary_path = "-";
  int quiet = 0, check = 0, id;
  hs_rt_options o;
  hs_rt_options_default(&o);
  long lv;
  while ((id = hs_cli_next(&ps, options, &arg)) != HS_CLI_END) {
    int taken = hs_cli_scenario_arg(&sc, "rt", id, OPT_SET, arg);
    if (taken < 0) return HS_EXIT_USAGE;
    if (taken) continue;
    switch (id) {
    case 'h': fputs(hs_cmd_rt.usage, stdout); return HS_EXIT_OK;
    case OPT_LAYOUT: hs_rt_print_layout(stdout); return HS_EXIT_OK;
    case OPT_OUT: out = arg; break;
    case OPT_QUIET: quiet = 1; break;
    case OPT_NAME: base_name = arg; break;
    case OPT_SUMMARY: summary_fmt = arg; break;
    case OPT_SUMMARY_FILE: summary_path = arg; break;
    case OPT_PERIOD:
      if (parse_seconds("--period", arg, 0.0, &o.period)) return HS_EXIT_USAGE;
      break;
    case OPT_DURATION:
      if (parse_seconds("--duration", arg, 0.0, &o.duration)) return HS_EXIT_USAGE;
      break;
    case OPT_WATCHDOG:
      if (parse_seconds("--watchdog", arg, 0.0, &o.watchdog)) return HS_EXIT_USAGE;
      break;
    case OPT_OFFLINE_TIMEOUT:
      if (parse_seconds("--offline-timeout", arg, 0.0, &o.offline_timeout)) return HS_EXIT_USAGE;
      break;
    case OPT_CONTROLLER:
      if (strcmp(arg, "internal") == 0) o.internal = 1;
      else if (strcmp(arg, "external") == 0) o.internal = 0;
      else {
        hs_cli_error("rt", "--controller '%s': expected external or internal", arg);
        return HS_EXIT_USAGE;
      }
      break;
    case OPT_UDP: o.udp_listen = arg; break;
    case OPT_PEER: o.udp_peer = arg; break;
    case OPT_MODBUS: o.modbus = arg; break;
    case OPT_SHM: o.shm = arg; break;
    case OPT_OFFLINE: o.offline = 1; break;
    case OPT_CHECK: check = 1; break;
    case OPT_NO_LOCK: o.no_lock = 1; break;
    case OPT_PRIORITY:
      if (strcmp(arg, "none") == 0) {
        o.priority = -1;
        break;
      }
      if (hs_cli_parse_count("rt", "--priority", arg, 1, 99, &lv)) return HS_EXIT_USAGE;
      o.priority = (int)lv;
      break;
    case OPT_CPU:
      if (hs_cli_parse_count("rt", "--cpu", arg, 0, 1023, &lv)) return HS_EXIT_USAGE;
      o.cpu = (int)lv;
      break;
    default: return HS_EXIT_USAGE;
    }
  }
  if (hs_cli_check_summary_name("rt", summary_fmt, summary_path, base_name))
    return HS_EXIT_USAGE;
  if (out && (!*out || strcmp(out, "-") == 0)) {
    hs_cli_error("rt", "-o '%s': expected a directory or a file name ending in .csv (the "
                 "record is streamed to a file while the run goes)", out);
    return HS_EXIT_USAGE;
  }
  hs_experiment_params p;
  char name[256];
  int rc = hs_cli_load("rt", &sc, &p, name, sizeof name);
  if (rc) return rc;
  if (!base_name) base_name = name;
  hs_error err = {0};
  hs_rt *rt = NULL;
  /* the scenario's controller run inside, unstable at its period: refused as by run */
  if ((o.internal && hs_sampled_loop_check(&p, &err)) || hs_rt_create(&p, &o, &rt, &err)) {
    hs_param_qualify_message(err.msg, sizeof err.msg);
    hs_cli_error("rt", "%s: %s", name, err.msg);
    return HS_EXIT_USAGE;
  }
  FILE *report = summary_fmt && strcmp(summary_path, "-") == 0 ? stderr : stdout;
  if (check) {
    /* at least 100 timed periods: their p99 is not simply the slowest */
    const int n = (int)fmax(100.0, fmin(1000.0, 0.2 / o.period));
    double p99 = NAN, mx = NAN;
    if (hs_rt_dry_run(rt, n, &p99, &mx, &err)) {
      hs_cli_error("rt", "%s: the dry run failed: %s", name, err.msg);
      hs_rt_free(&rt);
      return HS_EXIT_SIM;
    }
    /* a quarter of the period is left for the wake-up latency and the exchange */
    const int fits = p99 <= 0.75 * o.period;
    if (!quiet || !fits)
      fprintf(fits ? report : stderr, "hscara: rt: check: the plant step takes %.1f us (p99 of "
              "%d dry-run periods, max %.1f us) of the %.1f us period: %s\n", 1e6 * p99, n,
              1e6 * mx, 1e6 * o.period, fits ? "fits" : "too slow");
    if (!fits) {
      hs_cli_error("rt", "--check: %s cannot keep a period of %g s on this machine (the step "
                   "needs %.3g s at p99, more than 75 %% of it); lengthen --period or "
                   "solver.dt_s", name, o.period, p99);
      hs_rt_free(&rt);
      return HS_EXIT_USAGE;
    }
  }
  /* the outputs: created now (temporaries), renamed when the run is complete */
  char rec_path[4096], tim_path[4200], dir[4096];
  hs_outdir od = {"", 0, 0}; /* what is made here goes again if the run fails */
  sink_ctx sk;
  memset(&sk, 0, sizeof sk);
  sk.quiet = quiet;
  char *scenario = NULL;
  if (out) {
    size_t len = strlen(out);
    int file = len > 4 && strcmp(out + len - 4, ".csv") == 0;
    int n1 = file ? snprintf(rec_path, sizeof rec_path, "%s", out)
                  : snprintf(rec_path, sizeof rec_path, "%s/%s.csv", out, base_name);
    if (n1 >= (int)sizeof rec_path) {
      hs_cli_error("rt", "-o %s: path too long", out);
      hs_rt_free(&rt);
      return HS_EXIT_USAGE;
    }
    snprintf(tim_path, sizeof tim_path, "%.*s-timing.csv", (int)(strlen(rec_path) - 4), rec_path);
    hs_cli_dir_of(rec_path, dir, sizeof dir);
    scenario = hs_cli_scenario_text(&p);
    const hs_provenance prov = {NULL, name, scenario, NULL};
    if (hs_outdir_make(&od, dir) != 0) {
      hs_cli_error("rt", "%s: cannot create the output directory: %s", dir, strerror(errno));
      rc = HS_EXIT_USAGE;
    } else if (hs_csv_open(&sk.rec, rec_path, hs_record_columns(), HS_REC_NCOL, &prov, &err) ||
               hs_csv_open(&sk.tim, tim_path, hs_rt_timing_columns(), HS_RT_TIMING_NCOL, &prov, &err)) {
      hs_cli_error("rt", "%s", err.msg);
      rc = HS_EXIT_USAGE;
    }
    if (rc) {
      if (sk.rec) hs_csv_abort(sk.rec);
      hs_outdir_undo(&od);
      free(scenario);
      hs_rt_free(&rt);
      return rc;
    }
  }
  /* SIGINT and SIGTERM end the run at the next period: the record is completed. In
   * place before "running" is printed: a controller that waits for it may stop the run */
  struct sigaction sa;
  memset(&sa, 0, sizeof sa);
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  struct sigaction old_int, old_term;
  sigaction(SIGINT, &sa, &old_int);
  sigaction(SIGTERM, &sa, &old_term);
  if (!quiet) {
    if (hs_rt_udp_port(rt))
      fprintf(stderr, "hscara: rt: udp: listening on port %d, sending to %s\n", hs_rt_udp_port(rt),
              o.udp_peer);
    if (hs_rt_modbus_port(rt))
      fprintf(stderr, "hscara: rt: modbus: listening on port %d\n", hs_rt_modbus_port(rt));
    if (o.shm) fprintf(stderr, "hscara: rt: shm: %s\n", o.shm);
    fprintf(stderr, "hscara: rt: running%s\n", o.duration > 0.0 ? "" : " until SIGINT (Ctrl-C)");
  }
  const hs_rt_sink sink = {&sk, sink_row, sink_timing, sink_event};
  int run_rc = hs_rt_run(rt, &g_stop, &sink, warn_cb, &quiet, &err);
  hs_rt_stats st;
  hs_rt_get_stats(rt, &st);
  const int sim_failed = run_rc == HS_EDIVERGED || run_rc == HS_ESOLVER;
  if (run_rc == HS_OK && out) {
    if (hs_csv_close(sk.rec, &err) || hs_csv_close(sk.tim, &err)) {
      hs_cli_error("rt", "%s", err.msg);
      rc = HS_EXIT_USAGE;
    }
    sk.rec = sk.tim = NULL;
  } else if (out) {
    hs_csv_abort(sk.rec);
    hs_csv_abort(sk.tim);
    sk.rec = sk.tim = NULL;
  }
  /* the signals back as they were (the temporaries are gone or renamed) */
  sigaction(SIGINT, &old_int, NULL);
  sigaction(SIGTERM, &old_term, NULL);
  if (run_rc != HS_OK) {
    hs_param_qualify_message(err.msg, sizeof err.msg);
    hs_cli_error("rt", "%s: %s%s", name, err.msg, sim_failed ? " (no record written)" : "");
    rc = sim_failed ? HS_EXIT_SIM : HS_EXIT_USAGE;
  }
  if (sk.hidden && !quiet)
    fprintf(stderr, "hscara: rt: %ld further events not shown (counted in the summary)\n", sk.hidden);
  if (rc == HS_EXIT_OK && !quiet) print_summary(report, name, &o, &st, out ? rec_path : NULL);
  if (rc == HS_EXIT_OK && summary_fmt) rc = write_summary(summary_path, summary_fmt, name, &st, o.period);
  if (rc != HS_EXIT_OK && out) hs_outdir_undo(&od);
  free(scenario);
  hs_rt_free(&rt);
  return rc;
}

const hs_cli_command hs_cmd_rt = {
    "rt", "run the robot in real time against an external controller (UDP, Modbus, shm)",
    "usage: hscara rt [SCENARIO|NAME|-] [--set KEY=VALUE ...] [--period S] [--duration S]\n"
    "                 [--udp LISTEN_ADDR:PORT --peer ADDR:PORT] [--modbus ADDR:PORT]\n"
    "                 [--shm /NAME] [--controller external|internal] [--watchdog S]\n"
    "                 [--offline [--offline-timeout S]] [--check] [-o DIR|FILE.csv]\n"
    "                 [--name NAME] [--summary json|csv [--summary-file PATH]]\n"
    "                 [--priority N|none] [--cpu N] [--no-lock] [--quiet]\n"
    "       hscara rt --layout\n"
    "\n"
    "Steps the scenario's closed loop at a fixed period on the wall clock (absolute\n"
    "deadlines on CLOCK_MONOTONIC, memory locked, SCHED_FIFO where permitted) and\n"
    "exchanges signals with an external controller in place of the scenario's: each\n"
    "period the measurements of its start go out, and the newest command received\n"
    "during it is in force from the next period's start (one period of latency: the\n"
    "offline twin is `hscara run` with control.sample_period_s = control.delay_s = the\n"
    "period and the same law). docs/realtime.md has the details and the timing figures.\n"
    "\n"
    "  SCENARIO              as for hscara run; -s, --set K=V overrides a key\n"
    "      --period S        the period in s (default 0.001; a whole multiple of\n"
    "                        solver.dt_s, whose RK4 steps run inside it)\n"
    "      --duration S      run this long (s) and stop; default: until SIGINT or SIGTERM\n"
    "      --udp ADDR:PORT   listen for commands there (two little-endian float64, V)\n"
    "      --peer ADDR:PORT  and send the measurements there (twelve float64)\n"
    "      --modbus ADDR:PORT  a Modbus TCP server (float32 register pairs) for a PLC\n"
    "      --shm /NAME       a POSIX shared-memory block (<hscara/rt_shm.h>)\n"
    "      --layout          print the signals and the register map, and exit\n"
    "      --controller C    external (default): the commands come from outside;\n"
    "                        internal: the scenario's controller runs inside at\n"
    "                        control.sample_period_s and the transports only publish\n"
    "      --watchdog S      no new command for longer than S s puts the valves to null\n"
    "                        until the next one (default 10 periods); logged with the time\n"
    "      --offline         lockstep without the wall clock: each period waits for the\n"
    "                        controller's answer (up to --offline-timeout S, default 5)\n"
    "                        before the next; the same coupling, none of the timing\n"
    "      --check           time a dry run of the step first and refuse to start (exit 2)\n"
    "                        if it takes more than 75 % of the period at p99\n"
    "  -o, --output OUT      write the record (the columns of hscara run, at\n"
    "                        solver.output_interval_s) to DIR/NAME.csv or FILE.csv, and\n"
    "                        each period's timing to ...-timing.csv; streamed while the\n"
    "                        run goes, renamed into place when it ends (SIGINT included);\n"
    "                        a failed run leaves neither\n"
    "      --name NAME       base name of the record in DIR (default: the scenario's)\n"
    "      --summary FMT     also write the timing summary (periods, overruns, jitter\n"
    "                        percentiles, watchdog trips, bad datagrams, ...) as json or\n"
    "                        csv to stdout, or to --summary-file PATH\n"
    "      --priority N      SCHED_FIFO priority of the stepping thread (default 80);\n"
    "                        none: do not ask. Without the permission: a warning, and the\n"
    "                        run goes on at normal priority\n"
    "      --cpu N           pin the stepping thread to CPU N (an isolated core)\n"
    "      --no-lock         do not lock memory (mlockall)\n"
    "  -q, --quiet           print nothing but errors and the watchdog's changes\n"
    "  -h, --help            this text\n"
    "\n"
    "Commands that are not finite are refused (the one before stays in force), those\n"
    "beyond a valve's saturation are clamped; both are counted. exit status: 0 ok (also\n"
    "when stopped by SIGINT or SIGTERM: the record and summary are complete), 1 the plant\n"
    "diverged (message names time and state; no record), 2 usage, input or output error,\n"
    "or --check found the period too short.\n",
    rt_main};
