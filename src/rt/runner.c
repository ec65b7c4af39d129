/* The real-time runner: see rt.h and docs/realtime.md. */
#define _GNU_SOURCE /* pthread_setaffinity_np, CPU_SET */
#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <sched.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>

#include "hscara/loop.h"
#include "hscara/rt_shm.h"
#include "rt/rt.h"

#if defined(__SANITIZE_ADDRESS__)
#define HS_RT_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define HS_RT_ASAN 1
#endif
#endif

_Static_assert(sizeof(hscara_shm_block) == 256, "shared-memory layout: 256 bytes");

/* ---- a single-producer single-consumer ring of fixed-width items (doubles) ---- */
typedef struct ring {
  double *buf;
  size_t cap, width;       /* items (a power of 2), doubles per item */
  _Atomic size_t head, tail;
} ring;

static int ring_init(ring *r, size_t cap, size_t width) {
  r->cap = cap;
  r->width = width;
  atomic_init(&r->head, 0);
  atomic_init(&r->tail, 0);
  r->buf = calloc(cap * width, sizeof(double)); /* calloc touches nothing: prefault below */
  if (!r->buf) return -1;
  memset(r->buf, 0, cap * width * sizeof(double));
  return 0;
}

static int ring_push(ring *r, const double *v) {
  const size_t h = atomic_load_explicit(&r->head, memory_order_relaxed);
  const size_t t = atomic_load_explicit(&r->tail, memory_order_acquire);
  if (h - t >= r->cap) return -1;
  memcpy(r->buf + (h & (r->cap - 1)) * r->width, v, r->width * sizeof(double));
  atomic_store_explicit(&r->head, h + 1, memory_order_release);
  return 0;
}

static int ring_pop(ring *r, double *v) {
  const size_t t = atomic_load_explicit(&r->tail, memory_order_relaxed);
  const size_t h = atomic_load_explicit(&r->head, memory_order_acquire);
  if (t == h) return 0;
  memcpy(v, r->buf + (t & (r->cap - 1)) * r->width, r->width * sizeof(double));
  atomic_store_explicit(&r->tail, t + 1, memory_order_release);
  return 1;
}

/* ---- distributions of times: 100 ns bins up to 50 ms, the maximum exact ---- */
#define HIST_BIN 1e-7
#define HIST_N 500000
typedef struct hist {
  uint32_t *bin;
  long n;
  double sum, max;
} hist;

static int hist_init(hist *h) {
  h->bin = calloc(HIST_N, sizeof(uint32_t));
  if (!h->bin) return -1;
  memset(h->bin, 0, HIST_N * sizeof(uint32_t));
  h->n = 0;
  h->sum = h->max = 0.0;
  return 0;
}

static void hist_add(hist *h, double v) {
  if (v < 0.0) v = 0.0;
  double b = v / HIST_BIN;
  long i = b >= (double)(HIST_N - 1) ? HIST_N - 1 : (long)b;
  ++h->bin[i];
  ++h->n;
  h->sum += v;
  if (v > h->max) h->max = v;
}

/* The q-quantile: the upper edge of the bin it falls in (capped at the maximum). */
static double hist_quantile(const hist *h, double q) {
  if (h->n == 0) return NAN;
  const double want = ceil(q * (double)h->n);
  double seen = 0.0;
  for (long i = 0; i < HIST_N; ++i) {
    seen += h->bin[i];
    if (seen >= want) {
      const double edge = (double)(i + 1) * HIST_BIN;
      return edge < h->max ? edge : h->max;
    }
  }
  return h->max;
}

static void hist_dist(const hist *h, hs_rt_dist *d) {
  d->p50 = hist_quantile(h, 0.5);
  d->p99 = hist_quantile(h, 0.99);
  d->p999 = hist_quantile(h, 0.999);
  d->max = h->n ? h->max : NAN;
  d->mean = h->n ? h->sum / (double)h->n : NAN;
}

/* ---- the runner ---- */
#define MAX_TR 3
struct hs_rt {
  hs_experiment_params p;
  hs_rt_options o;
  hs_loop *L;
  const hs_model *m;
  hs_sim sim;
  int have_sim;
  double *x, *x_save;
  void *mem_save;
  hs_sim_config cfg;
  double dt;
  long spp;                /* RK4 steps per period */
  long out_every;          /* RK4 steps per record row */
  long n_periods;          /* 0: until stopped */
  long wd_periods;         /* the watchdog in periods */
  double umax[2];
  hs_rt_transport tr[MAX_TR];
  int ntr, cmd_tr;         /* transports; which one carries commands (-1: none) */
  /* the commands */
  double u_cmd[2];         /* the last accepted command */
  double u_apply[4];       /* the command in force this period (u0 of hs_sim_run: room for
                              the end-effector force input's u[2], u[3] of a model with
                              nu = 4, held at zero) */
  long last_cmd_k;         /* period the last command was accepted at (-1: none yet) */
  int tripped;
  /* the record */
  int recording;           /* 0 in the dry run */
  int warm;                /* 1 after a dry run: the start's step check is done */
  long last_row_step;
  double t_end_period;     /* s, end of the period being stepped */
  double u_last[2];        /* the valve command in force at the last step (the final row's) */
  ring rec, tim, ev;
  hist lat, exe, stp;
  hs_rt_stats st;
  _Atomic int done, sink_failed;
  volatile sig_atomic_t *stop;
  int rc;
  hs_error err;
  double t0_wall;
};

static const hs_record_column k_timing_cols[HS_RT_TIMING_NCOL] = {
    {"t", "s", "simulated time of the period's start"},
    {"latency", "s", "wake-up latency: wake time minus the period's deadline (the jitter)"},
    {"exec", "s", "end of the period's work minus its deadline (overrun if > period)"},
    {"overrun", "-", "1 if the period's work ended after the next deadline"},
    {"cmd_age", "s", "age of the command in force (time since it was received); -1 none yet"},
    {"watchdog", "-", "1 while the watchdog holds the valves at null"},
    {"new_cmd", "-", "1 if a new command was taken at this period's start"},
};
const hs_record_column *hs_rt_timing_columns(void) { return k_timing_cols; }

void hs_rt_options_default(hs_rt_options *o) {
  memset(o, 0, sizeof *o);
  o->period = 1e-3;
  o->cpu = -1;
}

const hs_model *hs_rt_model(const hs_rt *rt) { return rt->m; }

static int port_of(const hs_rt *rt, const char *name) {
  for (int i = 0; i < rt->ntr; ++i)
    if (strcmp(rt->tr[i].name, name) == 0) return rt->tr[i].port;
  return 0;
}
int hs_rt_udp_port(const hs_rt *rt) { return port_of(rt, "udp"); }
int hs_rt_modbus_port(const hs_rt *rt) { return port_of(rt, "modbus"); }

int hs_rt_transport_bind(hs_rt_transport *t, const hs_rt_transport_ops *ops, void *ctx,
                         int port) {
  t->name = ops->name;
  t->ctx = ctx;
  t->publish = ops->publish;
  t->poll = ops->poll;
  t->wait = ops->wait;
  t->close = ops->close;
  t->port = port;
  return HS_OK;
}

void hs_rt_measure(const hs_model *m, double t, const double *x, double y[HS_RT_NMEAS]) {
  double q[3], qd[3], ee[2];
  hs_model_coords(m, x, q, qd);
  hs_arm_ee_fixed(&m->arm, q, qd, ee, NULL);
  y[0] = t;
  y[1] = q[1];
  y[2] = q[2];
  y[3] = qd[1];
  y[4] = qd[2];
  /* a joint the plant holds rigid (plant.arm.joints = 1) has no chambers: atmospheric,
   * the record's 0 gauge, so that a client always reads finite numbers */
  for (int i = 0; i < 2; ++i)
    for (int b = 0; b < 2; ++b)
      y[5 + 2 * i + b] = i < m->njoints ? hs_model_chamber_pressure(m, x, i, b) : HS_P_ATM;
  y[9] = q[0];
  y[10] = ee[0];
  y[11] = ee[1];
}

void hs_rt_free(hs_rt **rtp) {
  if (!rtp || !*rtp) return;
  hs_rt *rt = *rtp;
  for (int i = 0; i < rt->ntr; ++i)
    if (rt->tr[i].close) rt->tr[i].close(rt->tr[i].ctx);
  if (rt->have_sim) hs_sim_free(&rt->sim);
  hs_loop_free(&rt->L);
  free(rt->x);
  free(rt->x_save);
  free(rt->mem_save);
  free(rt->rec.buf);
  free(rt->tim.buf);
  free(rt->ev.buf);
  free(rt->lat.bin);
  free(rt->exe.bin);
  free(rt->stp.bin);
  free(rt);
  *rtp = NULL;
}

/* The external controller as the loop's user controller: the command in force. */
static int external_law(void *ctx, const hs_loop_io *io, double u[2]) {
  (void)io;
  const hs_rt *rt = ctx;
  u[0] = rt->u_apply[0];
  u[1] = rt->u_apply[1];
  return 0;
}

int hs_rt_create(const hs_experiment_params *p_in, const hs_rt_options *o, hs_rt **out,
                 hs_error *err) {
  *out = NULL;
  hs_rt *rt = calloc(1, sizeof *rt);
  if (!rt) return hs_error_set(err, HS_ENOMEM, "rt: out of memory");
  int rc = HS_OK;
  rt->p = *p_in;
  rt->o = *o;
  hs_experiment_params *p = &rt->p;
  const double P = o->period, dt = p->solver.dt;
  rt->dt = dt;
  rt->cmd_tr = -1;
  rt->last_cmd_k = -1;
  atomic_init(&rt->done, 0);
  atomic_init(&rt->sink_failed, 0);
  if (!(isfinite(P) && P >= 1e-5 && P <= 1.0)) {
    rc = hs_error_set(err, HS_EINVAL, "--period %g s: must be in [1e-05, 1] s", P);
    goto fail;
  }
  if (!(isfinite(o->duration) && o->duration >= 0.0 && o->duration / P < 1e12)) {
    rc = hs_error_set(err, HS_EINVAL, "--duration %g s: must be >= 0 (0: until SIGINT)",
                      o->duration);
    goto fail;
  }
  if (!(isfinite(o->watchdog) && o->watchdog >= 0.0)) {
    rc = hs_error_set(err, HS_EINVAL, "--watchdog %g s: must be >= 0 (0: 10 periods)", o->watchdog);
    goto fail;
  }
  if (o->priority < -1 || o->priority > 99) {
    rc = hs_error_set(err, HS_EINVAL, "--priority %d: must be 1..99 (SCHED_FIFO), or 0 for 80",
                      o->priority);
    goto fail;
  }
  if (!(isfinite(dt) && dt > 0.0 && dt <= 1e-2)) {
    rc = hs_error_set(err, HS_EINVAL, "solver.dt_s = %g: must be in (0, 0.01]", dt);
    goto fail;
  }
  if ((rc = hs_sim_steps_per(P, dt, "--period", &rt->spp, err))) goto fail;
  if (p->solver.method != HS_METHOD_RK4 && p->solver.method != HS_METHOD_HEUN &&
      p->solver.method != HS_METHOD_AB3 && p->solver.method != HS_METHOD_AUTO) {
    rc = hs_error_set(err, HS_EINVAL, "solver.method: hscara rt steps the plant with the "
                      "fixed-step methods only (auto, rk4, heun, ab3): a period must take a "
                      "known time");
    goto fail;
  }
  if ((rc = hs_sim_steps_per(p->solver.output_interval, dt, "solver.output_interval_s",
                             &rt->out_every, err)))
    goto fail;
  if (p->control.evaluation == HS_EVAL_CONTINUOUS) {
    rc = hs_error_set(err, HS_EINVAL, "control.evaluation = continuous: hscara rt samples "
                      "its controller (external or internal) once a sample; use sampled");
    goto fail;
  }
  const int n_in = (o->udp_listen != NULL) + (o->modbus != NULL) + (o->shm != NULL);
  if ((o->udp_listen != NULL) != (o->udp_peer != NULL)) {
    rc = hs_error_set(err, HS_EINVAL, "--udp and --peer go together: the address to listen "
                      "on and the controller's address to send to");
    goto fail;
  }
  if (!o->internal && n_in != 1) {
    rc = hs_error_set(err, HS_EINVAL, "an external controller needs exactly one of --udp, "
                      "--modbus or --shm (%d given); --controller internal keeps the "
                      "scenario's controller and publishes on any of them", n_in);
    goto fail;
  }
  if (o->offline && o->internal) {
    rc = hs_error_set(err, HS_EINVAL, "--offline: the lockstep run waits for an external "
                      "controller; with --controller internal use hscara run");
    goto fail;
  }
  if (o->offline && o->duration == 0.0) {
    rc = hs_error_set(err, HS_EINVAL, "--offline needs --duration S");
    goto fail;
  }
  if (o->modbus && !hs_rt_have_modbus()) {
    rc = hs_error_set(err, HS_EINVAL, "--modbus: this hscara was built without libmodbus "
                      "(install libmodbus-dev and configure again)");
    goto fail;
  }
  rt->n_periods = o->duration > 0.0 ? (long)llround(ceil(o->duration / P - 1e-9)) : 0;
  rt->wd_periods = o->watchdog > 0.0 ? (long)llround(ceil(o->watchdog / P - 1e-9)) : 10;
  if (rt->wd_periods < 1) rt->wd_periods = 1;
  if (!o->internal) {
    /* the external controller is sampled once a period, with no delay of its own (the
     * coupling is the delay), in place of the scenario's controller */
    p->control.sample_period = P;
    p->control.delay = 0.0;
    if (p->control.mode == HS_SETPOINT_OPEN_LOOP) p->control.mode = HS_SETPOINT_CONVENTIONAL;
    memset(&p->control.motion, 0, sizeof p->control.motion);
  }
  if ((rc = hs_loop_create(p, HS_LOOP_SCENARIO, &rt->L, err))) goto fail;
  if ((rc = hs_loop_ilc_prepare(p, rt->L, err))) goto fail;
  rt->m = hs_loop_model(rt->L);
  if (o->internal) {
    const long every = hs_loop_steps_per_sample(rt->L);
    if (rt->spp % every != 0) {
      rc = hs_error_set(err, HS_EINVAL, "--period %g s: must be a whole multiple of "
                        "control.sample_period_s = %g s (the internal controller's samples "
                        "fall on period starts)", P, hs_loop_sample_period(rt->L));
      goto fail;
    }
    rt->cfg.control_every = (int)every;
  } else {
    if ((rc = hs_loop_set_controller(rt->L, external_law, rt, HS_LOOP_USER_REPLACE, err)))
      goto fail;
    rt->cfg.control_every = (int)rt->spp;
  }
  rt->umax[0] = rt->m->valve[0].command_max;
  rt->umax[1] = rt->m->valve[1].command_max;
  if ((rc = hs_sim_create(&rt->sim, rt->m, err))) goto fail;
  rt->have_sim = 1;
  const int nx = rt->m->nx;
  rt->x = calloc((size_t)nx, sizeof(double));
  rt->x_save = calloc((size_t)nx, sizeof(double));
  rt->mem_save = malloc(hs_loop_mem_size(rt->L) + 1);
  /* rings: about 8 s of record rows and timing rows, 64 k events */
  size_t rows = 1;
  while ((double)rows < 8.0 / (p->solver.output_interval) && rows < ((size_t)1 << 20)) rows <<= 1;
  size_t tims = 1;
  while ((double)tims < 8.0 / P && tims < ((size_t)1 << 20)) tims <<= 1;
  if (!rt->x || !rt->x_save || !rt->mem_save || ring_init(&rt->rec, rows, HS_REC_NCOL) ||
      ring_init(&rt->tim, tims, HS_RT_TIMING_NCOL) || ring_init(&rt->ev, (size_t)1 << 16, 3) ||
      hist_init(&rt->lat) || hist_init(&rt->exe) || hist_init(&rt->stp)) {
    rc = hs_error_set(err, HS_ENOMEM, "rt: cannot allocate the rings and histograms");
    goto fail;
  }
  hs_loop_initial_state(rt->L, rt->x);
  rt->cfg.dt = dt;
  rt->cfg.duration = (double)rt->spp * dt;
  rt->cfg.output_every = 1;
  rt->cfg.method = p->solver.method;
  rt->cfg.substeps_auto = p->solver.substeps_auto;
  rt->cfg.step_check = 1;
  /* the transports last: they are what a controller sees */
  if (o->udp_listen) {
    if ((rc = hs_rt_udp_open(o->udp_listen, o->udp_peer, &rt->tr[rt->ntr], err))) goto fail;
    ++rt->ntr;
  }
  if (o->shm) {
    if ((rc = hs_rt_shm_open(o->shm, P, (double)rt->wd_periods * P, rt->umax, &rt->tr[rt->ntr], err)))
      goto fail;
    ++rt->ntr;
  }
  if (o->modbus) {
    if ((rc = hs_rt_modbus_open(o->modbus, &rt->tr[rt->ntr], err))) goto fail;
    ++rt->ntr;
  }
  if (!o->internal) rt->cmd_tr = 0;
  rt->st.first_overrun_t = rt->st.last_overrun_t = rt->st.first_trip_t = -1.0;
  *out = rt;
  return HS_OK;
fail:
  hs_rt_free(&rt);
  return rc;
}

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void event(hs_rt *rt, int kind, double t, double value) {
  const double v[3] = {(double)kind, t, value};
  ring_push(&rt->ev, v);
}

/* Rows of the record on the output grid, inside the period (its end is the next
 * period's start, recorded there after that period's sample). */
static int rt_observer(void *ctx, double t, const double *x, const double u[2]) {
  hs_rt *rt = ctx;
  rt->u_last[0] = u[0];
  rt->u_last[1] = u[1];
  if (!rt->recording || t > rt->t_end_period - 0.5 * rt->dt) return 0;
  const long g = lround(t / rt->dt);
  if (g % rt->out_every != 0 || g == rt->last_row_step) return 0;
  rt->last_row_step = g;
  double row[HS_REC_NCOL];
  hs_record_row(rt->L, t, x, u, NULL, row);
  if (ring_push(&rt->rec, row)) ++rt->st.dropped_rows;
  return 0;
}

/* Period k's plant step: t_k to t_{k+1}. */
static int step_period(hs_rt *rt, long k, hs_error *err) {
  const double t0 = (double)(k * rt->spp) * rt->dt;
  rt->cfg.t0 = t0;
  rt->cfg.step_check = k == 0 && !rt->warm ? 1 : 3;
  rt->t_end_period = (double)((k + 1) * rt->spp) * rt->dt;
  return hs_sim_run(&rt->sim, &rt->cfg, rt->x, rt->u_apply, hs_loop_sample, rt->L, rt_observer,
                    rt, err);
}

int hs_rt_dry_run(hs_rt *rt, int n, double *p99, double *max, hs_error *err) {
  memcpy(rt->x_save, rt->x, sizeof(double) * (size_t)rt->m->nx);
  hs_loop_mem_save(rt->L, rt->mem_save);
  rt->recording = 0;
  rt->u_apply[0] = rt->u_apply[1] = 0.0;
  double *w = malloc(sizeof(double) * (size_t)(n > 0 ? n : 1));
  if (!w) return hs_error_set(err, HS_ENOMEM, "rt: out of memory");
  /* timed as the run will be stepped: under SCHED_FIFO where permitted (else other
   * processes' time slices would count as the step's) */
  int policy = SCHED_OTHER, fifo = 0;
  struct sched_param old_sp;
  if (n > 0 && rt->o.priority >= 0 && !rt->o.offline &&
      pthread_getschedparam(pthread_self(), &policy, &old_sp) == 0) {
    struct sched_param sp;
    memset(&sp, 0, sizeof sp);
    sp.sched_priority = rt->o.priority > 0 ? rt->o.priority : 80;
    fifo = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
  }
  int rc = HS_OK, done = 0, first = 0;
  /* the start's mode check (eigenvalues of the plant, once) is no period's work: the
   * first period untimed, then n timed */
  if (!rt->warm) {
    rc = step_period(rt, 0, err);
    first = 1;
  }
  for (; rc == HS_OK && done < n; ++done) {
    const double a = now_s();
    if ((rc = step_period(rt, first + done, err))) break;
    w[done] = now_s() - a;
  }
  if (fifo) pthread_setschedparam(pthread_self(), policy, &old_sp);
  /* p99 by sorting: a dry run is short */
  for (int i = 1; i < done; ++i)
    for (int j = i; j > 0 && w[j - 1] > w[j]; --j) {
      double s = w[j];
      w[j] = w[j - 1];
      w[j - 1] = s;
    }
  *p99 = done ? w[(int)fmin((double)done - 1.0, ceil(0.99 * done) - 1.0)] : NAN;
  *max = done ? w[done - 1] : NAN;
  free(w);
  memcpy(rt->x, rt->x_save, sizeof(double) * (size_t)rt->m->nx);
  hs_loop_mem_restore(rt->L, rt->mem_save);
  /* the start's mode check was made (its substeps stay in force): the run continues it */
  if (rc == HS_OK) rt->warm = 1;
  return rc;
}

/* The newest command of the command transport: checked, then in force. */
static int take_command(hs_rt *rt, long k, double t) {
  if (rt->cmd_tr < 0) return 0;
  hs_rt_transport *tr = &rt->tr[rt->cmd_tr];
  double u[2], bad_size = 0.0;
  long bad = 0;
  int got = tr->poll(tr->ctx, u, &bad, &bad_size);
  /* before the first period no measurement was out: what came answers none (a client
   * that wrote at connection) and is dropped */
  if (k == 0) got = 0;
  if (bad) {
    rt->st.bad_datagrams += bad;
    event(rt, HS_RT_EV_BAD_DATAGRAM, t, bad_size);
  }
  if (!got) return 0;
  if (!isfinite(u[0]) || !isfinite(u[1])) {
    ++rt->st.bad_commands; /* refused: the command before stays in force, and ages */
    event(rt, HS_RT_EV_BAD_COMMAND, t, isfinite(u[0]) ? u[1] : u[0]);
    return 0;
  }
  for (int i = 0; i < 2; ++i)
    if (fabs(u[i]) > rt->umax[i]) {
      ++rt->st.clamped_commands;
      event(rt, HS_RT_EV_CLAMPED, t, u[i]);
      u[i] = u[i] > 0.0 ? rt->umax[i] : -rt->umax[i];
    }
  rt->u_cmd[0] = u[0];
  rt->u_cmd[1] = u[1];
  rt->last_cmd_k = k;
  ++rt->st.commands;
  return 1;
}

static void *stepping_thread(void *arg) {
  hs_rt *rt = arg;
  {
    /* the stack this thread will use, touched now (memory locked: it stays) */
    volatile unsigned char stack[256 * 1024];
    memset((void *)stack, 0, sizeof stack);
  }
  const double P = rt->o.period;
  const long P_ns = llround(P * 1e9);
  const double timeout = rt->o.offline_timeout > 0.0 ? rt->o.offline_timeout : 5.0;
  struct timespec T0;
  clock_gettime(CLOCK_MONOTONIC, &T0);
  /* the first deadline a little ahead: the threads are up and the caches warm */
  T0.tv_nsec += 2000000L;
  while (T0.tv_nsec >= 1000000000L) {
    T0.tv_nsec -= 1000000000L;
    ++T0.tv_sec;
  }
  rt->t0_wall = (double)T0.tv_sec + 1e-9 * (double)T0.tv_nsec;
  rt->recording = 1;
  rt->last_row_step = -1;
  double y[HS_RT_NMEAS], trow[HS_RT_TIMING_NCOL];
  double end = rt->t0_wall;
  long k = 0;
  for (; rt->n_periods == 0 || k < rt->n_periods; ++k) {
    if (*rt->stop || atomic_load_explicit(&rt->sink_failed, memory_order_relaxed)) {
      rt->st.stopped = *rt->stop != 0;
      break;
    }
    /* the deadline T0 + k P, in integer nanoseconds: no drift */
    const long long dl_ns = (long long)T0.tv_sec * 1000000000LL + T0.tv_nsec + (long long)k * P_ns;
    struct timespec dl = {(time_t)(dl_ns / 1000000000LL), (long)(dl_ns % 1000000000LL)};
    const double deadline = (double)dl.tv_sec + 1e-9 * (double)dl.tv_nsec;
    const double t = (double)(k * rt->spp) * rt->dt;
    if (rt->o.offline) {
      if (k > 0 && rt->cmd_tr >= 0 && !rt->tr[rt->cmd_tr].wait(rt->tr[rt->cmd_tr].ctx, timeout)) {
        ++rt->st.timeouts;
        event(rt, HS_RT_EV_TIMEOUT, t, timeout);
      }
    } else {
      while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &dl, NULL) == EINTR) {
      }
    }
    const double wake = now_s();
    const double lat = rt->o.offline ? 0.0 : wake - deadline;
    /* the command for [t_k, t_{k+1}]: the newest received during the last period */
    const int fresh = take_command(rt, k, t);
    int wd = 0;
    if (!rt->o.internal) {
      if (rt->last_cmd_k >= 0 && k - rt->last_cmd_k > rt->wd_periods) {
        wd = 1;
        if (!rt->tripped) {
          rt->tripped = 1;
          ++rt->st.watchdog_trips;
          if (rt->st.first_trip_t < 0.0) rt->st.first_trip_t = t;
          event(rt, HS_RT_EV_WATCHDOG_TRIP, t, (double)(k - rt->last_cmd_k) * P);
        }
      } else if (rt->tripped && fresh) {
        rt->tripped = 0;
        event(rt, HS_RT_EV_WATCHDOG_CLEAR, t, 0.0);
      }
      const int have = rt->last_cmd_k >= 0 && !wd;
      rt->u_apply[0] = have ? rt->u_cmd[0] : 0.0;
      rt->u_apply[1] = have ? rt->u_cmd[1] : 0.0;
    }
    /* the measurements y(t_k) */
    hs_rt_measure(rt->m, t, rt->x, y);
    const uint32_t status = (uint32_t)(wd | (rt->o.internal ? 2 : 0) | (rt->last_cmd_k < 0 ? 4 : 0));
    for (int i = 0; i < rt->ntr; ++i)
      if (rt->tr[i].publish(rt->tr[i].ctx, (uint64_t)k, y, status)) ++rt->st.send_errors;
    const double ws = now_s();
    int rc = step_period(rt, k, &rt->err);
    end = now_s();
    if (rc) {
      rt->rc = rc;
      break;
    }
    const double exec = rt->o.offline ? end - wake : end - deadline;
    const int over = !rt->o.offline && end > deadline + P;
    if (over) {
      ++rt->st.overruns;
      if (rt->st.first_overrun_t < 0.0) rt->st.first_overrun_t = t;
      rt->st.last_overrun_t = t;
      event(rt, HS_RT_EV_OVERRUN, t, end - (deadline + P));
    }
    hist_add(&rt->lat, lat);
    hist_add(&rt->exe, exec);
    hist_add(&rt->stp, end - ws);
    trow[0] = t;
    trow[1] = lat;
    trow[2] = exec;
    trow[3] = over;
    trow[4] = rt->last_cmd_k >= 0 ? (double)(k - rt->last_cmd_k) * P : -1.0;
    trow[5] = wd;
    trow[6] = fresh;
    if (ring_push(&rt->tim, trow)) ++rt->st.dropped_rows;
  }
  rt->st.periods = k;
  rt->st.sim_time = (double)(k * rt->spp) * rt->dt;
  rt->st.wall_time = end - rt->t0_wall;
  if (rt->rc == HS_OK && rt->recording) {
    /* the final state's row, when it falls on the output grid; on a controller sample
     * instant with that sample taken, as hscara run's final row has it (the steps end
     * before sampling there) */
    const long g = k * rt->spp;
    if (g % rt->out_every == 0 && g != rt->last_row_step) {
      double row[HS_REC_NCOL], u_now[2] = {rt->u_last[0], rt->u_last[1]};
      if (g % rt->cfg.control_every == 0 &&
          hs_loop_sample(rt->L, rt->st.sim_time, rt->x, u_now) != 0) {
        u_now[0] = rt->u_last[0];
        u_now[1] = rt->u_last[1];
      }
      hs_record_row(rt->L, rt->st.sim_time, rt->x, u_now, NULL, row);
      if (ring_push(&rt->rec, row)) ++rt->st.dropped_rows;
    }
  }
  double q[3], qd[3];
  hs_model_coords(rt->m, rt->x, q, qd);
  rt->st.final_theta[0] = q[1];
  rt->st.final_theta[1] = q[2];
  atomic_store_explicit(&rt->done, 1, memory_order_release);
  return NULL;
}

/* What the rings hold, to the sink. */
static void drain(hs_rt *rt, const hs_rt_sink *sink) {
  double v[HS_REC_NCOL];
  while (ring_pop(&rt->ev, v))
    if (sink->event) {
      const hs_rt_event ev = {(int)v[0], v[1], v[2]};
      sink->event(sink->ctx, &ev);
    }
  while (ring_pop(&rt->rec, v))
    if (sink->row && !atomic_load(&rt->sink_failed) && sink->row(sink->ctx, v))
      atomic_store(&rt->sink_failed, 1);
  while (ring_pop(&rt->tim, v))
    if (sink->timing && !atomic_load(&rt->sink_failed) && sink->timing(sink->ctx, v))
      atomic_store(&rt->sink_failed, 1);
}

int hs_rt_run(hs_rt *rt, volatile sig_atomic_t *stop, const hs_rt_sink *sink,
              void (*warn)(void *ctx, const char *msg), void *warn_ctx, hs_error *err) {
  static volatile sig_atomic_t never = 0;
  rt->stop = stop ? stop : &never;
  char msg[256];
  /* one period's step before the clock starts: the start's mode check, warm caches */
  if (!rt->warm) {
    double p99, mx;
    int rc = hs_rt_dry_run(rt, 0, &p99, &mx, err);
    if (rc) return rc;
  }
  /* memory locked and prefaulted (the rings and histograms were written at create) */
  rt->st.locked = 0;
  if (!rt->o.no_lock) {
#ifdef HS_RT_ASAN
    if (warn) warn(warn_ctx, "memory not locked: the AddressSanitizer build maps terabytes of "
                             "shadow memory (a timing run wants the Release build)");
#else
    if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
      rt->st.locked = 1;
    } else if (warn) {
      snprintf(msg, sizeof msg, "memory not locked (mlockall: %s): page faults may add "
               "latency; run as root or raise RLIMIT_MEMLOCK (ulimit -l)", strerror(errno));
      warn(warn_ctx, msg);
    }
#endif
  }
  pthread_attr_t attr;
  pthread_attr_init(&attr);
  pthread_t th;
  int created = 0;
  if (rt->o.priority >= 0 && !rt->o.offline) {
    struct sched_param sp;
    memset(&sp, 0, sizeof sp);
    sp.sched_priority = rt->o.priority > 0 ? rt->o.priority : 80;
    pthread_attr_setinheritsched(&attr, PTHREAD_EXPLICIT_SCHED);
    pthread_attr_setschedpolicy(&attr, SCHED_FIFO);
    pthread_attr_setschedparam(&attr, &sp);
    int e = pthread_create(&th, &attr, stepping_thread, rt);
    if (e == 0) {
      created = 1;
      rt->st.sched_fifo = 1;
    } else if (warn) {
      snprintf(msg, sizeof msg, "no SCHED_FIFO (priority %d: %s): the period runs at normal "
               "priority, best effort; run as root, with CAP_SYS_NICE or an rtprio limit",
               sp.sched_priority, strerror(e));
      warn(warn_ctx, msg);
    }
    pthread_attr_destroy(&attr);
    pthread_attr_init(&attr);
  }
  if (!created) {
    int e = pthread_create(&th, &attr, stepping_thread, rt);
    if (e) {
      pthread_attr_destroy(&attr);
      if (rt->st.locked) munlockall();
      return hs_error_set(err, HS_ENOMEM, "rt: cannot start the stepping thread: %s", strerror(e));
    }
  }
  pthread_attr_destroy(&attr);
  if (rt->o.cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(rt->o.cpu, &set);
    int e = pthread_setaffinity_np(th, sizeof set, &set);
    if (e && warn) {
      snprintf(msg, sizeof msg, "--cpu %d: cannot pin the stepping thread: %s", rt->o.cpu,
               strerror(e));
      warn(warn_ctx, msg);
    }
  }
  /* this thread writes what the stepping thread produced */
  while (!atomic_load_explicit(&rt->done, memory_order_acquire)) {
    drain(rt, sink);
    struct timespec ts = {0, 5000000L};
    nanosleep(&ts, NULL);
  }
  pthread_join(th, NULL);
  drain(rt, sink);
  if (rt->st.locked) munlockall();
  hist_dist(&rt->lat, &rt->st.latency);
  hist_dist(&rt->exe, &rt->st.exec);
  hist_dist(&rt->stp, &rt->st.step);
  if (rt->rc) {
    if (err) *err = rt->err;
    return rt->rc;
  }
  if (atomic_load(&rt->sink_failed))
    return hs_error_set(err, HS_EIO, "rt: the record could not be written");
  return HS_OK;
}

void hs_rt_get_stats(const hs_rt *rt, hs_rt_stats *s) { *s = rt->st; }
