/* acq_session.h - reading one recording session: the manifest
 * (session.ini), the point geometry (points.csv) and the records.
 *
 * The session folder follows docs/session-format.md.  Problems
 * are split by what they break:
 *  - fatal: the manifest or points.csv is missing, malformed, lacks a key or
 *    holds a bad value; the records folder cannot be listed.  acq_session_open
 *    fails with file and line.
 *  - a record problem (missing, unreadable, wrong rate, too few channels,
 *    short, NaN/Inf, clipped) drops only that repeat: acq_record_read returns
 *    EMA_OK with the reason in an acq_issue.
 *  - a record for a point that points.csv lacks, and a measured point with no
 *    record at all, are kept as notes in the session (acq_session_note*).
 * Unknown manifest keys are kept (acq_session_extra*).
 */
#ifndef EMA_ACQ_SESSION_H
#define EMA_ACQ_SESSION_H

#include <stddef.h>

#include "ema_error.h"

enum {
    ACQ_NAME_MAX = 64,    /* a point name, section or key */
    ACQ_TEXT_MAX = 512    /* a free-text manifest value or a path pattern */
};

/* Named limits checked at the boundary. */
#define ACQ_MAX_SAMPLE_RATE_HZ 1.0e7
#define ACQ_MAX_REPEATS 64
#define ACQ_MAX_CHANNEL 64
#define ACQ_MAX_DELAY_US 1.0e4     /* a decoder delay beyond 10 ms is a typo */
#define ACQ_MIN_FRAMES 256         /* shorter records cannot hold a transient */
#define ACQ_MAX_FRAMES (1 << 24)   /* longer records (11 min at 25.6 kHz) are refused, so
                                      frame counts fit an int with room for line counts */
#define ACQ_MAX_POINTS 10000       /* rows of points.csv (GP-001 has 58) */
#define ACQ_MAX_COORD_MM 1000.0    /* |x|, |y|, |z| of a point: the animal and its plate
                                      fit in a metre around the body's centre */
#define ACQ_CLIP_LEVEL 0.99        /* |sample| at or above this fraction of full scale ... */
#define ACQ_CLIP_RUN 3             /* ... for this many consecutive frames is clipping */
#define ACQ_MIN_CREST 15.0         /* plate peak / RMS below this: no pulse (GP-001: 91;
                                      white noise over 32768 frames: about 4.5) */
#define ACQ_FLAT_RANGE 1e-6        /* channel max - min below this fraction of full scale:
                                      it never moves */

typedef enum { ACQ_DISPLACEMENT = 0, ACQ_VELOCITY = 1, ACQ_ACCELERATION = 2 } acq_quantity;

/* One transducer channel as the manifest describes it. */
typedef struct {
    int channel;             /* 1-based channel in each record */
    acq_quantity quantity;
    char unit[ACQ_NAME_MAX]; /* as written; informational */
    double sensitivity;      /* V per physical unit */
    double full_scale;       /* V at digital full scale */
    double delay_s;          /* group delay to compensate, s (response only; 0 when absent) */
} acq_channel;

typedef struct {
    char specimen[ACQ_TEXT_MAX];
    char species[ACQ_TEXT_MAX];   /* "" when absent */
    char date[ACQ_NAME_MAX];      /* "" when absent */
    double mass_kg;               /* -1 when absent */
    double sample_rate_hz;
    int repeats;
    char records[ACQ_TEXT_MAX];   /* path pattern with {point} and {repeat} */
    char points[ACQ_TEXT_MAX];    /* points file, relative to the session folder */
    acq_channel reference;        /* plate accelerometer */
    acq_channel response;         /* LDV */
} acq_manifest;

/* A manifest key the reader does not know, kept as written. */
typedef struct {
    char section[ACQ_NAME_MAX];
    char key[ACQ_NAME_MAX];
    char value[ACQ_TEXT_MAX];
    long line;
} acq_extra;

/* One row of points.csv. */
typedef struct {
    char name[ACQ_NAME_MAX];
    char part[ACQ_NAME_MAX];  /* leg, abdomen, cephalothorax, claw, ... */
    double xyz_m[3];          /* metres, spider body frame (x right, y forward, z up) */
    int measured;             /* 0 for claw rows (geometry only) */
    int row;                  /* 1-based row among measured points; 0 for claws */
    long line;                /* line in points.csv */
} acq_point;

/* Why a record or repeat is not used. */
typedef enum {
    ACQ_OK = 0,
    ACQ_MISSING,      /* no file */
    ACQ_UNREADABLE,   /* libsndfile cannot open or read it */
    ACQ_WRONG_RATE,   /* sample rate differs from the manifest */
    ACQ_FEW_CHANNELS, /* fewer channels than the manifest names */
    ACQ_SHORT,        /* fewer frames than the session's record length */
    ACQ_LONG,         /* more frames than the session's record length */
    ACQ_NAN,          /* NaN samples */
    ACQ_INF,          /* infinite samples */
    ACQ_CLIPPED,      /* runs at digital full scale */
    ACQ_DROPOUT,      /* LDV speckle dropout (found by acq_reject) */
    ACQ_MOVED,        /* disagrees with the other repeats (found by acq_reject) */
    ACQ_NO_PULSE,     /* the plate channel holds no pulse (crest factor below ACQ_MIN_CREST) */
    ACQ_FLAT,         /* a channel is constant: the point never moves, or a dead transducer */
    ACQ_NREASONS
} acq_reason;

/* Short stable name of a reason ("dropout", "moved", ...); never NULL. */
const char *acq_reason_name(acq_reason r);

/* A problem with one record: reason, the statistic that decided and a
 * one-line message (without the file name, which is in path). */
typedef struct {
    acq_reason reason;
    double statistic;            /* count, ratio or value that decided; 0 when none */
    char message[256];
} acq_issue;

/* A note about the session as a whole (extra record, point without records). */
typedef struct {
    char file[ACQ_TEXT_MAX];
    long line;
    char message[256];
} acq_note;

typedef struct acq_session acq_session;

/* Read dir/session.ini and the points file, list the records folder
 * against the pattern.  Fatal problems return an error naming the file and
 * line; *out is NULL then. */
ema_status acq_session_open(const char *dir, acq_session **out, ema_error *err);
void acq_session_free(acq_session *s);

const acq_manifest *acq_session_manifest(const acq_session *s);
/* The session id (common/ema_input.h): FNV-1a over session.ini's and
 * points.csv's bytes and each expected record's name, size and
 * modification time, as EMA_SESSION_ID_LEN hex digits.  Two folders differ
 * in it unless they hold the same files; the same folder read twice gives
 * the same id, so a rerun's outputs are byte-identical. */
const char *acq_session_id(const acq_session *s);
const char *acq_session_dir(const acq_session *s);
int acq_session_npoint(const acq_session *s);           /* all rows, claws included */
const acq_point *acq_session_point(const acq_session *s, int i);
int acq_session_nmeasured(const acq_session *s);
int acq_session_nextra(const acq_session *s);
const acq_extra *acq_session_extra(const acq_session *s, int i);
int acq_session_nnote(const acq_session *s);
const acq_note *acq_session_note(const acq_session *s, int i);

/* Path of the record of point i (a measured row) and repeat (1-based) into
 * buf of size n. */
ema_status acq_session_record_path(const acq_session *s, int i, int repeat, char *buf,
                                   size_t n, ema_error *err);

/* The session's record length in frames: the most common frame count among
 * the readable records at the manifest's rate (0 when none is readable). */
int acq_session_nframes(const acq_session *s);

/* The first record that exists but could not set the record length (not
 * readable by libsndfile, another rate, too few channels or frames), or NULL
 * when there is none; *why (when why is not NULL) gets the reason.  Both
 * strings live as long as s. */
const char *acq_session_first_unusable(const acq_session *s, const char **why);

/* Read one record, check it, calibrate.  ref and resp: [nframes] physical
 * units (reference m/s^2, response in its quantity's SI unit), nframes =
 * acq_session_nframes().  A bad record returns EMA_OK with issue->reason
 * set (and ref/resp unspecified); only running out of memory is an error. */
ema_status acq_record_read(acq_session *s, int i, int repeat, double *ref, double *resp,
                           acq_issue *issue, ema_error *err);

#endif
