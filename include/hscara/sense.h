/* hscara sense: the instruments between the plant and the controller. Ideal by default.
 *
 *   encoders        relative joint angles quantised to the nearest count:
 *                   theta_enc = q round(theta / q), q = 2 pi / cpr (cpr = 0: ideal)
 *   potentiometer   the rig's servo potentiometer on each joint shaft: theta + N(0, s^2)
 *   PSD camera      EE position in the fixed frame, sampled at camera_rate (held
 *                   between frames), delayed by camera_latency (a ring buffer of the true
 *                   EE position at every controller sample, linearly interpolated at
 *                   t - latency; before t = latency it reports the initial position),
 *                   plus independent N(0, s^2) noise per axis
 *   pressure        chamber pressure transducers: p + N(0, s^2) (absolute, Pa)
 * Every noise source draws from its own stream of a seeded generator (xoshiro256**,
 * seeded through splitmix64; Gaussian by Box-Muller): the same seed gives the same
 * readings on every platform; rand() is never used. The ring buffer is allocated by
 * hs_sensors_init; hs_sensors_sample allocates nothing. */
#ifndef HSCARA_SENSE_H
#define HSCARA_SENSE_H

#include <stdint.h>

#include "hscara/common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum hs_angle_source {
  HS_ANGLE_ENCODER = 0,      /* joint loops read the encoders (the robot) */
  HS_ANGLE_POTENTIOMETER = 1 /* joint loops read the servo potentiometers (the rig) */
} hs_angle_source;

typedef struct hs_sense_params {
  double encoder_cpr[2];     /* counts/rev of the joint 1 and joint 2 encoders; 0 = ideal */
  double pot_noise[2];       /* rad, std of the servo potentiometer noise per joint */
  hs_angle_source angle_source; /* which angle the joint loops use */
  double camera_rate;        /* Hz, PSD camera frame rate; 0 = a frame every controller
                                sample */
  double camera_latency;     /* s, delay from exposure to the controller (>= 0) */
  double camera_noise;       /* m, std of the camera noise on each axis */
  double pressure_noise;     /* Pa, std of each chamber pressure transducer */
  int seed;                  /* -, seed of all noise streams (>= 0) */
  double twist_rate;         /* Hz, twist sensor at the column top (angle of the top
                                against the floor); 0 = not fitted */
  double twist_latency;      /* s, its delay */
  double twist_noise;        /* rad, std of its noise */
  double force_rate;         /* Hz, knife force sensor (the cut's force along the cut);
                                0 = not fitted */
  double force_latency;      /* s, its delay */
  double force_noise;        /* N, std of its noise */
  int load_cell;             /* 0/1: the gripper's load cell weighs the payload at rest (at
                                the start of the run and of each cycle); 0 = not fitted */
  double load_cell_noise;    /* kg, std of its reading */
} hs_sense_params;

/* Seeded generator (xoshiro256**), plain data. */
typedef struct hs_rng {
  uint64_t s[4];
  double spare;              /* second Box-Muller deviate */
  int has_spare;
} hs_rng;

void hs_rng_seed(hs_rng *r, uint64_t seed);
uint64_t hs_rng_next(hs_rng *r);
double hs_rng_uniform(hs_rng *r);  /* [0, 1) with 53 random bits */
double hs_rng_gauss(hs_rng *r);    /* standard normal */

/* What the instruments report at one sample. */
typedef struct hs_sense_out {
  double theta_encoder[2];   /* rad, quantised joint angles */
  double theta_pot[2];       /* rad, potentiometer readings */
  double theta[2];           /* rad, the angle source selected for the loops */
  double ee_camera[2];       /* m, EE in the fixed frame (delayed, noisy, held) */
  int camera_valid;          /* 1 once the camera has delivered a frame */
  int camera_new;            /* 1 if a new frame arrived at this sample */
  double pa[2], pb[2];       /* Pa absolute, measured chamber pressures */
} hs_sense_out;

typedef struct hs_sensors {
  hs_sense_params p;
  double h;                  /* s, sample period of hs_sensors_sample calls */
  double enc_q[2];           /* rad per count, 0 = ideal */
  double camera_period;      /* s, 0 = every sample */
  long next_frame;           /* index of the next camera frame */
  hs_rng rng_pot, rng_cam, rng_pres;
  /* ring buffer of (t, x, y) true EE samples, capacity entries */
  double *ring;              /* 3 * capacity doubles */
  int capacity, head, count;
  double cam_hold[2];        /* m, last camera frame */
  int cam_valid;
  double pot_noise_held[2];  /* rad, the potentiometer noise drawn at the last sample */
  double cam_noise_held[2];  /* m, the camera noise of the last frame */
  int ideal;                 /* 1: exact encoders, no noise, a frame every sample without
                                latency (every reading is the truth: set at init) */
} hs_sensors;

void hs_sense_params_default(hs_sense_params *p);
/* h: period at which hs_sensors_sample will be called (s, > 0): sizes the latency ring
 * buffer (ceil(latency / h) + 2 entries). */
int hs_sensors_init(hs_sensors *s, const hs_sense_params *p, double h, hs_error *err);
void hs_sensors_free(hs_sensors *s); /* NULL-safe */
/* Back to the state after init (same seed: the same noise sequence again). */
void hs_sensors_reset(hs_sensors *s);
/* One sample at time t (s) of the true plant quantities: joint angles theta (rad), EE in
 * the fixed frame ee (m), chamber pressures pa, pb (Pa abs). Calls must come at
 * nondecreasing t, normally every h. */
void hs_sensors_sample(hs_sensors *s, double t, const double theta[2], const double ee[2],
                       const double pa[2], const double pb[2], hs_sense_out *out);

/* Twist sensor at the column top (optional, sense.twist.*): samples the true twist at
 * twist_rate, held between samples, delayed by twist_latency (a ring buffer of the true
 * twist at every call, linearly interpolated), plus N(0, twist_noise^2). Its own noise
 * stream (seed + 4 through splitmix64). Allocates at init only. */
typedef struct hs_twist_sensor {
  double period, latency, noise, h;
  long next;                 /* index of the next sample */
  hs_rng rng;
  uint64_t seed;
  double *ring;              /* 2 * capacity doubles: (t, phi) */
  int capacity, head, count;
  double hold;               /* rad, last sample */
  int valid;
} hs_twist_sensor;
/* h: call period (s). Fitted only if p->twist_rate > 0 (otherwise init succeeds and
 * sample reports nothing). */
int hs_twist_sensor_init(hs_twist_sensor *s, const hs_sense_params *p, double h, hs_error *err);
void hs_twist_sensor_free(hs_twist_sensor *s);
/* Its memory (the struct, then its ring) for a snapshot: size in bytes, a copy into buf and
 * back into s (initialised the same way: its ring is kept). */
size_t hs_twist_sensor_mem_size(const hs_twist_sensor *s);
void hs_twist_sensor_mem_save(const hs_twist_sensor *s, void *buf);
void hs_twist_sensor_mem_restore(hs_twist_sensor *s, const void *buf);
void hs_twist_sensor_reset(hs_twist_sensor *s);
/* One call at time t with the true twist phi (rad): *out the held reading, returns 1 if a
 * new sample arrived; *valid 1 once there is one. */
int hs_twist_sensor_sample(hs_twist_sensor *s, double t, double phi, double *out, int *valid);
/* The same instrument for any scalar quantity: key prefix (for messages: "<key>.rate_Hz"),
 * what it is, the unit of its noise key, rate (Hz, 0 = not fitted), latency (s), noise
 * (std, in the quantity's unit) and the seed of its own stream. */
typedef struct hs_scalar_sensor_spec {
  const char *key, *what, *noise_unit;
  double rate, latency, noise;
  uint64_t seed;
} hs_scalar_sensor_spec;
int hs_scalar_sensor_init(hs_twist_sensor *s, const hs_scalar_sensor_spec *sp, double h,
                          hs_error *err);
/* Knife force sensor (optional, sense.force.*): a load cell in the knife's holder reading
 * the process force along the cut (N, positive against the knife's motion) through the
 * instrument above (sampled at force_rate, delayed by force_latency, N(0, force_noise^2),
 * its stream seed * 4 + 4 + 2^40). Read it with hs_twist_sensor_sample. */
int hs_force_sensor_init(hs_twist_sensor *s, const hs_sense_params *p, double h, hs_error *err);

/* Continuous readout for continuous control (control.h): the instruments at the true
 * quantities now, the sampled parts held from the last hs_sensors_sample: encoders
 * quantise theta as it is; potentiometer noise is the last sample's; the camera sees the
 * EE now (plus its last noise) when it has neither a frame rate nor a latency (rate 0:
 * "every sample" is continuous here), else its last frame. Pure: s is not changed. */
void hs_sensors_read(const hs_sensors *s, const double theta[2], const double ee[2],
                     hs_sense_out *out);
/* 1 if some instrument is sampled by nature (camera rate or latency, any noise): then
 * continuous control still needs hs_sensors_sample at the sample instants. */
int hs_sensors_sampled(const hs_sensors *s);

const char *hs_angle_source_name(hs_angle_source a);
int hs_angle_source_parse(const char *s, hs_angle_source *out); /* "encoder"/"potentiometer" */

#ifdef __cplusplus
}
#endif
#endif
