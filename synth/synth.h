/* synth.h - synthetic recording sessions in the real on-disk format.
 *
 * Writes session.ini, points.csv and one record per point and repeat
 * (FLAC 24-bit or WAV float32 through libsndfile) from a known
 * transmissibility, so tests of acquisition, identification and fitting
 * can compare what the pipeline finds with the truth.  The records are made
 * in the frequency domain: plate acceleration A = pulse x plate response,
 * LDV velocity V = A T / (j omega) delayed by the decoder delay, then an
 * inverse real FFT; noise, trigger jitter and artefacts are added per
 * repeat.  Deterministic for a seed.
 */
#ifndef EMA_SYNTH_H
#define EMA_SYNTH_H

#include <complex.h>
#include <stddef.h>
#include <stdint.h>

#include "ema_error.h"

/* True acceleration transmissibility (point / plate) of point (0-based
 * index into synth_params.points) at nf frequencies: T: [nf] complex, 1. */
typedef void (*synth_tf_fn)(void *user, int point, const double *f_hz, size_t nf,
                            double complex *T);

typedef struct {
    char name[16];
    char part[24];            /* leg, abdomen, cephalothorax, claw (claws get no records) */
    double x_mm, y_mm, z_mm;
} synth_point;

/* The GP-001 geometry (50 measured points and 8 claws): *n gets 58. */
const synth_point *synth_gp001_points(size_t *n);

typedef enum { SYNTH_PULSE_HALF_SINE = 0, SYNTH_PULSE_RECT = 1 } synth_pulse;
/* FLAC 24-bit integers, WAV float32, or WAV float64 (lossless, for exactness
 * tests). */
typedef enum { SYNTH_FLAC24 = 0, SYNTH_WAV_FLOAT = 1, SYNTH_WAV_DOUBLE = 2 } synth_format;

/* Planted artefacts, per (point, repeat). */
typedef enum {
    SYNTH_DROPOUT = 1, /* burst of garbage in the velocity; amount = amplitude, fraction of
                          full scale (0: 0.3) */
    SYNTH_MOVED,       /* transmissibility T(f / amount) * 0.8 (amount 0: 1.15) */
    SYNTH_CLIP,        /* response peak driven to amount x full scale (0: 2), then clipped */
    SYNTH_NAN,         /* NaN samples (WAV float only) */
    SYNTH_INF,         /* infinite samples (WAV float only) */
    SYNTH_SHORT,       /* only half the frames */
    SYNTH_WRONG_RATE,  /* header rate twice the session's */
    SYNTH_MISSING,     /* no file */
    SYNTH_MONO         /* reference channel only */
} synth_artefact_kind;

typedef struct {
    int point;                 /* 0-based index into points */
    int repeat;                /* 1-based */
    synth_artefact_kind kind;
    double amount;             /* see the kinds; 0 picks the default */
} synth_artefact;

typedef struct {
    const synth_point *points; /* points: [npoint] geometry, written as points.csv */
    size_t npoint;
    synth_tf_fn tf;            /* true transmissibility of each measured point */
    void *tf_user;
    const char *specimen;      /* session.ini specimen */
    double fs_hz;              /* 25600 */
    size_t nframes;            /* 32768 */
    int repeats;               /* 3 */
    synth_pulse pulse;         /* half-sine */
    double pulse_s;            /* pulse length, s; 0.2e-3 */
    double pulse_t0_s;         /* pulse start after the record start, s; 0.02 */
    double plate_peak_ms2;     /* peak plate acceleration, m/s^2; 20 */
    double plate_hp_hz;        /* plate suspension (high-pass) resonance, Hz; 8 */
    double plate_hp_zeta;      /* its damping ratio; 0.5 */
    double amp_spread;         /* relative std. dev. of the pulse amplitude per repeat; 0.05 */
    double ref_sensitivity;    /* V per m/s^2; 0.00102 */
    double ref_full_scale;     /* V; 0.1 */
    double resp_sensitivity;   /* V per m/s; 40 */
    double resp_full_scale;    /* V; 10 */
    double delay_us;           /* decoder delay planted and written to the manifest; 0 */
    double noise_ref_ms2;      /* white noise std. dev. on the reference, m/s^2; 1e-3 */
    double noise_resp_ms;      /* on the response, m/s; 1e-5 */
    double jitter_s;           /* std. dev. of the per-repeat trigger delay, s; 10e-6 */
    uint64_t seed;             /* 1 */
    synth_format format;       /* FLAC 24-bit */
    const synth_artefact *artefact;  /* artefact: [nartefact] */
    size_t nartefact;
    double max_tail;           /* refuse a response whose last 5 % exceeds this fraction of
                                  its peak (does not decay in the record); 1e-3 */
} synth_params;

/* Defaults above, GP-001 geometry, no transfer function (tf must be set). */
synth_params synth_default_params(void);

/* Write the session into dir (created if missing).  EMA_EARG for bad
 * settings (no tf, NaN in FLAC, a response that does not decay), EMA_EIO
 * naming the file for a failed write. */
ema_status synth_write_session(const char *dir, const synth_params *p, ema_error *err);

/* A 2-DOF base-excited chain: plate -> (k1, c1) -> m1 -> (k2, c2) -> m2.
 * synth_2dof_tf gives the transmissibility of mass (point % 2) + 1, in
 * closed form (Cramer's rule on the 2x2 dynamic stiffness). */
typedef struct {
    double m1, m2;   /* kg */
    double k1, k2;   /* N/m */
    double c1, c2;   /* N s/m */
} synth_2dof;

void synth_2dof_tf(void *user, int point, const double *f_hz, size_t nf, double complex *T);

#endif
