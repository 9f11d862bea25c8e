/* acq_file.h - acquire.json as plain structs: acq_file_make() from a
 * processed acquisition, acq_file_json() to the file's tree, acq_file_read()
 * back from the file with every key checked (the file and the key named on
 * a fault).  Write -> read -> write is byte-identical.  The later stages
 * (identify's specimen, the report's facts) read acquire.json through it.
 */
#ifndef EMA_ACQ_FILE_H
#define EMA_ACQ_FILE_H

#include <jansson.h>

#include "acq_stage.h"
#include "atomic_file.h"
#include "ema_error.h"
#include "json_out.h"

/* One repeat of one point. */
typedef struct {
    int repeat;                 /* 1-based */
    int has_file;               /* 0 when the record's path could not be made */
    char file[EMA_PATH_MAX];    /* the record, as the session names it */
    acq_reason reason;          /* ACQ_OK: accepted */
    double statistic;           /* rejected only: what decided */
    char message[256];          /* rejected only: why, one line */
    double dropout_ratio;
    int moved_tested;           /* 1 when moved_distance was computed */
    double moved_distance;
} acq_file_repeat;

/* One measured point. */
typedef struct {
    char name[ACQ_NAME_MAX], part[ACQ_NAME_MAX];
    int row;                    /* 1-based among the measured points */
    int excluded;
    char excluded_why[256];     /* excluded only */
    int accepted;               /* accepted repeats */
    double tau_s;               /* exponential window time constant, s; 0: rectangular */
    double decay_ratio, mean_coh, frac_coh_090;
    int masked_lines;
    int nrange;
    int (*range)[2];            /* range: [nrange] first and last line of each masked run */
    int nrepeat;
    acq_file_repeat *repeat;    /* repeat: [nrepeat] */
} acq_file_point;

typedef struct {
    char specimen[ACQ_TEXT_MAX];
    char session[EMA_PATH_MAX]; /* the session folder as acquire was given it */
    char session_id[32];        /* acq_session_id; "" in a file of an older ema */
    double fs_hz, df_hz;
    int frames, lines;
    double band_hi_hz;          /* band_hz is [0, band_hi_hz] */
    double alias_free_hz, plate_drop_hz;
    acq_quantity quantity;      /* of the response channel */
    double delay_us;
    /* thresholds */
    double mask_floor, dropout_ratio, moved_ratio, moved_floor, moved_band_hz[2], decay_limit;
    double clip_level;
    int clip_run;
    int npoint;
    acq_file_point *point;      /* point: [npoint] in points.csv order */
    /* summary */
    int points_excluded, repeats_accepted, repeats_rejected;
    int rejected_by_reason[ACQ_NREASONS];
    double quality_band_hz[2], mean_coh; /* mean over the points not excluded */
    int nnote;
    acq_note *note;             /* note: [nnote] */
    int nextra;
    acq_extra *extra;           /* extra: [nextra] manifest keys the reader did not know */
} acq_file;

/* The file of a processed acquisition h.  *out: new, free with acq_file_free. */
ema_status acq_file_make(const acq_stage *h, acq_file **out, ema_error *err);

void acq_file_free(acq_file *f);

/* acquire.json of f (keys in the file's order); non-finite values and
 * values that could not be added are recorded in g (not NULL).  NULL when
 * out of memory. */
json_t *acq_file_json(const acq_file *f, ema_json_guard *g);

/* Read acquire.json (path), validating every key and the summary against
 * the points; errors name the file and the key.  *out: new. */
ema_status acq_file_read(const char *path, acq_file **out, ema_error *err);

#endif
