/* fit_io.h - what the fit and diagnose stages read from an output folder
 * written by the earlier stages (modes.json, frf.uff, coherence.uff,
 * frf_repeats.uff, acquire.json) and, when known, from the session folder
 * (session.ini mass_g, the claw rows of points.csv).
 */
#ifndef EMA_FIT_IO_H
#define EMA_FIT_IO_H

#include <complex.h>

#include "ema_error.h"
#include "fit_calib.h"
#include "model.h"

enum { FIT_MAX_REPEATS = 16 };

typedef struct {
    char specimen[256];
    char session_dir[4096];      /* "" when unknown */
    char session_id[32];         /* acquire.json's (modes.json's without it); "" when none */
    double band_hz[2];           /* analysis band of the identified modes */
    double mass_kg;              /* weighed total mass, <= 0 when unknown */
    int npoint;
    mdl_point *points;           /* [npoint] in frf.uff order */
    int nclaw;                   /* claw rows found in the session's points file */
    char claw_name[8][8];
    double claw_xy_m[8][2];
    /* lines of the FRF block: the measured lines inside the band, thinned
     * to at most max_lines */
    int nfreq;
    double *freq_hz;             /* [nfreq] Hz */
    double complex *H;           /* [npoint][nfreq] H1 over the accepted repeats, (m/s^2)/(m/s^2) */
    double *coh;                 /* [npoint][nfreq] coherence, 0 on masked lines */
    double *point_coh;           /* [npoint] mean coherence over the lines: the WMAC weights */
    int nrep;                    /* repeats per point in frf_repeats.uff (0: not read) */
    double complex *Hrep;        /* [npoint][nrep][nfreq] per-repeat transmissibility */
    unsigned char *rep_ok;       /* [npoint][nrep] 1 when that repeat was accepted */
    int nmode;
    double f_hz[FIT_MAX_MODES], zeta[FIT_MAX_MODES], mpc[FIT_MAX_MODES];
    double complex *shape;       /* [nmode][npoint] identified shapes */
} fit_inputs;

/* Read out_dir's files; session_dir may be NULL (then acquire.json's
 * "session" is tried).  need_repeats: also read frf_repeats.uff (EMA_EMISSING
 * when absent).  max_lines: most FRF lines kept (>= 8).  Errors name the
 * file (and line). */
ema_status fit_inputs_load(const char *out_dir, const char *session_dir, int need_repeats,
                           int max_lines, fit_inputs *in, ema_error *err);

void fit_inputs_free(fit_inputs *in);

/* The baseline spider for these inputs (geometry from the points and the
 * claws) with the given options into *out (NULL on error). */
ema_status fit_inputs_model(const fit_inputs *in, const mdl_spider_options *o, mdl_model **out,
                            ema_error *err);

/* A fit_data view of in: all points' FRFs with H (which may be in->H or a
 * train set of the same layout). */
void fit_inputs_data(const fit_inputs *in, const double complex *H, fit_data *d);

#endif
