/* hscara's real-time runner (hscara rt; docs/realtime.md): the closed loop of the loop
 * module stepped at a fixed period on the wall clock, exchanging signals with an external
 * controller over UDP, Modbus TCP or shared memory.
 *
 * Each period k (deadline T0 + k P on CLOCK_MONOTONIC, simulated time t_k = k P):
 *   wake at the deadline (clock_nanosleep, TIMER_ABSTIME) -> take the newest command each
 *   transport received during period k - 1 (checked: NaN/inf refused, beyond the valve's
 *   saturation clamped; both counted) -> the watchdog (no fresh command for longer than
 *   the watchdog: the valves to null) -> publish the measurements y(t_k) -> step the plant
 *   from t_k to t_{k+1} with that command held (P / solver.dt_s RK4 steps, substeps as the
 *   run has them) -> the record's rows and the period's timing into lock-free rings.
 * So a command computed from y(t_k) and received before T_{k+1} acts on [t_{k+1}, t_{k+2}]:
 * one period of latency, the offline twin's control.delay_s = P.
 *
 * The stepping thread allocates nothing and does no I/O but the sockets' send and receive
 * (and the shared memory): a second thread (the caller of hs_rt_run) drains the rings
 * into the sink. With --controller internal the scenario's own controller runs inside at
 * control.sample_period_s and the transports only publish. */
#ifndef HSCARA_RT_RT_H
#define HSCARA_RT_RT_H

#include <signal.h>
#include <stdio.h>
#include <stdint.h>

#include "hscara/experiment.h"

#define HS_RT_NMEAS 12
#define HS_RT_NCMD 2

typedef struct hs_rt_options {
  double period;           /* s, 1e-3 default; a whole multiple of solver.dt_s */
  double duration;         /* s of simulated (= wall) time; 0 = until stopped */
  double watchdog;         /* s; 0 = 10 periods */
  int internal;            /* 1: the scenario's controller inside, the transports publish */
  int offline;             /* 1: lockstep without the wall clock: each period waits (up to
                              offline_timeout) for the controller's answer to it */
  double offline_timeout;  /* s, 0 = 5 s */
  int priority;            /* SCHED_FIFO priority of the stepping thread (1..99; 0 = 80);
                              -1: do not ask for it */
  int no_lock;             /* 1: no mlockall */
  int cpu;                 /* CPU to pin the stepping thread to; -1: none */
  const char *udp_listen;  /* "ADDR:PORT" or NULL */
  const char *udp_peer;    /* "ADDR:PORT" (needed with udp_listen) */
  const char *modbus;      /* "ADDR:PORT" or NULL */
  const char *shm;         /* "/NAME" or NULL */
} hs_rt_options;
void hs_rt_options_default(hs_rt_options *o);

/* Events of a run, in the order they happened (the sink's event callback). */
typedef enum hs_rt_event_kind {
  HS_RT_EV_WATCHDOG_TRIP = 1, /* value: age of the last command (s) */
  HS_RT_EV_WATCHDOG_CLEAR,    /* a fresh command again */
  HS_RT_EV_OVERRUN,           /* value: the period's work ended this late (s) */
  HS_RT_EV_BAD_DATAGRAM,      /* value: its size (bytes) */
  HS_RT_EV_BAD_COMMAND,       /* a non-finite command, refused; value: transport index */
  HS_RT_EV_CLAMPED,           /* a command beyond the saturation, clamped; value: |u| */
  HS_RT_EV_TIMEOUT            /* offline: no answer in time; value: the timeout (s) */
} hs_rt_event_kind;
typedef struct hs_rt_event {
  int kind;                /* hs_rt_event_kind */
  double t;                /* s, simulated time of the period */
  double value;
} hs_rt_event;

/* Where the second thread puts what the stepping thread produced; any callback may be
 * NULL. A non-zero return from row or timing stops the run (an output error). */
#define HS_RT_TIMING_NCOL 7
typedef struct hs_rt_sink {
  void *ctx;
  int (*row)(void *ctx, const double *row);        /* HS_REC_NCOL values */
  int (*timing)(void *ctx, const double *row);     /* HS_RT_TIMING_NCOL values */
  void (*event)(void *ctx, const hs_rt_event *ev);
} hs_rt_sink;
/* The timing record's columns (name, unit, description). */
const hs_record_column *hs_rt_timing_columns(void);

/* Percentiles of a distribution of times (s). */
typedef struct hs_rt_dist {
  double p50, p99, p999, max, mean;
} hs_rt_dist;

typedef struct hs_rt_stats {
  long periods;            /* periods stepped */
  double sim_time;         /* s */
  double wall_time;        /* s, from the first deadline to the end of the last period */
  hs_rt_dist latency;      /* wake-up latency: wake time - deadline (the jitter) */
  hs_rt_dist exec;         /* response: end of the period's work - deadline */
  hs_rt_dist step;         /* the plant step alone (end - wake) */
  long overruns;           /* periods whose work ended after the next deadline */
  double first_overrun_t, last_overrun_t; /* s, simulated time (-1: none) */
  long watchdog_trips;
  double first_trip_t;     /* s (-1: none) */
  long commands;           /* commands accepted */
  long bad_datagrams;      /* UDP datagrams of the wrong size */
  long bad_commands;       /* non-finite commands refused */
  long clamped_commands;   /* commands beyond the saturation, clamped */
  long send_errors;        /* measurements that could not be sent */
  long dropped_rows;       /* rows the writer could not keep up with (0 expected) */
  long timeouts;           /* offline: periods without an answer in time */
  int sched_fifo;          /* 1 if the stepping thread ran under SCHED_FIFO */
  int locked;              /* 1 if memory was locked */
  int stopped;             /* 1 if stopped by a signal before the duration */
  double final_theta[2];   /* rad, at the end */
} hs_rt_stats;

typedef struct hs_rt hs_rt;

/* Builds the loop and the plant, opens the transports (sockets bound, the shared memory
 * created, the Modbus server listening), allocates and prefaults everything. Messages
 * name the option or key. */
int hs_rt_create(const hs_experiment_params *p, const hs_rt_options *o, hs_rt **out,
                 hs_error *err);
void hs_rt_free(hs_rt **rt);

/* The dry run of --check: n periods of the step with null commands, timed, on a copy (the
 * state is restored); their p99 and max wall time (s) of the step alone. The first dry
 * run steps one period more, untimed, before them: the start's mode check (n = 0: that
 * alone, as hs_rt_run does before the clock starts). */
int hs_rt_dry_run(hs_rt *rt, int n, double *p99, double *max, hs_error *err);

/* Runs until the duration, *stop non-zero (a signal handler's flag) or an error. Returns
 * HS_OK (stopped too), HS_EDIVERGED / HS_ESOLVER (the plant failed: message in err),
 * HS_EIO (the sink failed). Warnings (no SCHED_FIFO, no memory lock) go to warn(ctx, msg)
 * before the first period. */
int hs_rt_run(hs_rt *rt, volatile sig_atomic_t *stop, const hs_rt_sink *sink,
              void (*warn)(void *ctx, const char *msg), void *warn_ctx, hs_error *err);
void hs_rt_get_stats(const hs_rt *rt, hs_rt_stats *s);
const hs_model *hs_rt_model(const hs_rt *rt);
/* The UDP port actually bound (for ADDR:0), the Modbus one; 0 if none. */
int hs_rt_udp_port(const hs_rt *rt);
int hs_rt_modbus_port(const hs_rt *rt);
/* 1 if built with libmodbus. */
int hs_rt_have_modbus(void);

/* The signal table printed by --layout: the UDP datagrams, the shared memory and the
 * Modbus register map. */
void hs_rt_print_layout(FILE *f);

/* The measurement vector of a plant state at time t: {t, theta1, theta2, omega1, omega2,
 * pa1, pb1, pa2, pb2 (absolute Pa), twist, x_ee, y_ee}. */
void hs_rt_measure(const hs_model *m, double t, const double *x, double y[HS_RT_NMEAS]);

/* ---- internal: the transports (udp.c, shm.c, modbus.c) ---- */
typedef struct hs_rt_transport hs_rt_transport;
struct hs_rt_transport {
  const char *name;                                  /* "udp", "shm", "modbus" */
  void *ctx;
  /* at the start of a period, in the stepping thread: nothing may allocate or block */
  int (*publish)(void *ctx, uint64_t k, const double y[HS_RT_NMEAS], uint32_t status);
  /* the newest command received since the last call into u: 1, or 0 if none; bad
   * datagrams counted into *bad (their last size in *bad_size) */
  int (*poll)(void *ctx, double u[HS_RT_NCMD], long *bad, double *bad_size);
  /* offline: waits up to timeout (s) for anything to arrive; 1 if something did */
  int (*wait)(void *ctx, double timeout);
  void (*close)(void *ctx);
  int port;                                          /* bound port, 0 if none */
};
/* What one kind of transport provides: its name and functions (hs_rt_transport's). */
typedef struct hs_rt_transport_ops {
  const char *name;
  int (*publish)(void *ctx, uint64_t k, const double y[HS_RT_NMEAS], uint32_t status);
  int (*poll)(void *ctx, double u[HS_RT_NCMD], long *bad, double *bad_size);
  int (*wait)(void *ctx, double timeout);
  void (*close)(void *ctx);
} hs_rt_transport_ops;
/* An opened transport into t: ops, its context and bound port (0 if none). HS_OK. */
int hs_rt_transport_bind(hs_rt_transport *t, const hs_rt_transport_ops *ops, void *ctx, int port);
int hs_rt_udp_open(const char *listen, const char *peer, hs_rt_transport *t, hs_error *err);
int hs_rt_shm_open(const char *name, double period, double watchdog, const double umax[2],
                   hs_rt_transport *t, hs_error *err);
int hs_rt_modbus_open(const char *addr, hs_rt_transport *t, hs_error *err);
/* "ADDR:PORT" / "[V6ADDR]:PORT" into host and port strings; opt names the option. */
int hs_rt_split_addr(const char *s, const char *opt, char *host, size_t nh, char *port,
                     size_t np, hs_error *err);

#endif
