/* acq_stage.h - the acquisition stage: a session folder in, the
 * acceleration transmissibilities (H1, H2, coherence, noise model) of every
 * point out, with each bad repeat left out for a recorded reason.
 *
 * Lifecycle: acq_stage_create (plans, buffers, result storage for one
 * session) / acq_stage_process (read, check, reject, estimate; no
 * allocation) / acq_stage_write (frf.uff, coherence.uff, frf_repeats.uff,
 * acquire.json as one group commit) / acq_stage_free.  acq_stage_run does
 * all of it for `ema acquire` and `ema run`.
 */
#ifndef EMA_ACQ_STAGE_H
#define EMA_ACQ_STAGE_H

#include <complex.h>
#include <stddef.h>

#include "acq_session.h"
#include "ema_error.h"

typedef struct {
    double band_hi_hz;      /* top of the written band, Hz (>= 1000, the output contract);
                               default 1000: the spider modes lie in 20-200 Hz and, for
                               GP-001, coherence is below 0.5 above ~400 Hz, so wider
                               bands mostly write noise (and double the write time) */
    double mask_floor;      /* mask lines with G_ff below this fraction of its max; 1e-3 */
    double alias_fraction;  /* mask lines at or above this fraction of fs; 0.39 */
    double decay_tail;      /* decay check: RMS of this last fraction of the record ... */
    double decay_limit;     /* ... over the peak must stay below this, else exp window; 0.01 */
    double exp_end;         /* exponential window value at the record end; 0.01 */
    double dropout_ratio;   /* dropout when the window energy ratio exceeds this; 100 */
    double moved_ratio;     /* moved when d exceeds the next repeat's d by this factor; 3 */
    double moved_z;         /* ... and the session median d by this many robust sigmas; 6 */
    double moved_lo_hz;     /* band of the moved test, Hz; 20 */
    double moved_hi_hz;     /* 250 (where the spider modes are and coherence is high) */
    double quality_lo_hz;   /* band of the quality figures, Hz; 20 */
    double quality_hi_hz;   /* 200 */
    int strict;             /* 1: any record problem fails the stage; 0: drop and go on */
} acq_params;

acq_params acq_default_params(void);

/* The state of one repeat. */
typedef struct {
    acq_reason reason;        /* ACQ_OK when accepted */
    double statistic;         /* what decided a rejection (count, ratio, distance) */
    char message[256];        /* why, one line; "" when accepted */
    double dropout_ratio;     /* dropout statistic (0 when not computed) */
    double moved_distance;    /* relative distance to the median repeat */
    int moved_tested;         /* 1 when moved_distance was computed (>= 3 repeats left) */
} acq_repeat_state;

/* Results for one measured point.  Arrays have nline = acq_result.nline
 * entries, line k at k * df_hz.  Masked lines (valid[k] = 0) hold 0. */
typedef struct {
    const acq_point *point;   /* name, row, geometry (owned by the session) */
    int excluded;             /* 1: no good repeat; the arrays are all 0 */
    char excluded_why[256];
    int naccepted;
    acq_repeat_state *repeat; /* repeat: [repeats], index r is repeat r+1 */
    double decay_ratio;       /* worst tail RMS / peak over the accepted repeats */
    double tau_s;             /* exponential window time constant, s; 0 = rectangular */
    double complex *h1;       /* h1: [nline] H1, (m/s^2)/(m/s^2) */
    double complex *h2;       /* h2: [nline] H2, (m/s^2)/(m/s^2) */
    double *coh;              /* coh: [nline] ordinary coherence, 1 */
    double *sigma;            /* sigma: [nline] std. error of the mean H over repeats, (m/s^2)/(m/s^2) */
    double *sd_h1, *sd_h2;    /* sd_h1, sd_h2: [nline] jackknife standard deviations of H1 and
                                 H2 over the accepted repeats, (m/s^2)/(m/s^2); 0 with < 2 */
    unsigned char *valid;     /* valid: [nline] 1 = usable line, 0 = masked */
    double *gff;              /* gff: [nline] plate auto-spectrum over the accepted repeats,
                                 (m/s^2)^2 per line of the unscaled DFT (sum over frames) */
    double complex *hrep;     /* hrep: [repeats][nline] per-repeat V_r/F_r in acceleration,
                                 (m/s^2)/(m/s^2); rows of rejected repeats are 0 */
    int nmasked;              /* masked lines */
    double mean_coh;          /* mean coherence over valid lines in the quality band */
    double frac_coh_090;      /* fraction of those lines with coherence >= 0.9 */
} acq_point_result;

typedef struct {
    int nframes;              /* record length, frames (<= ACQ_MAX_FRAMES) */
    double fs_hz;             /* sample rate */
    double df_hz;             /* line spacing fs / nframes */
    int nline;                /* lines 0..nline-1 written */
    int alias_line;           /* first line of the anti-alias roll-off (masked from here) */
    double plate_drop_hz;     /* where the mean plate spectrum falls 20 dB below its
                                 plateau (quality band); 0 when it does not within the band */
    double moved_floor;       /* session-wide d threshold used by the moved test */
    int npoint;               /* measured points */
    acq_point_result *point;  /* point: [npoint] in points.csv order */
    int nexcluded;
} acq_result;

/* A note about data left out (a dropped repeat or point, a stray record):
 * file (and line, 0 when none) and a one-line reason. */
typedef void (*acq_note_fn)(void *user, const char *file, long line, const char *message);

typedef struct acq_stage acq_stage;

/* Size everything for the session s (which must outlive the stage). */
ema_status acq_stage_create(acq_session *s, const acq_params *p, acq_stage **out,
                            ema_error *err);
/* Read every record, reject bad repeats, estimate.  note (may be NULL) is
 * called for each thing left out.  Fails when no point is left, or in
 * strict mode at the first problem. */
ema_status acq_stage_process(acq_stage *h, acq_note_fn note, void *user, ema_error *err);
const acq_result *acq_stage_result(const acq_stage *h);
const acq_session *acq_stage_session(const acq_stage *h);
const acq_params *acq_stage_params(const acq_stage *h);
/* Write frf.uff, coherence.uff, frf_repeats.uff and acquire.json into
 * out_dir (created if missing), all or none. */
ema_status acq_stage_write(const acq_stage *h, const char *out_dir, ema_error *err);
void acq_stage_free(acq_stage *h);

/* Everything `ema acquire` does but parsing and printing. */
ema_status acq_stage_run(const char *session_dir, const char *out_dir, const acq_params *p,
                         acq_note_fn note, void *user, ema_error *err);

#endif
