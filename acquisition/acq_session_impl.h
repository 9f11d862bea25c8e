/* acq_session_impl.h - the session reader's state, shared by
 * acq_session.c (points, records) and acq_manifest.c (session.ini).  Not
 * installed. */
#ifndef EMA_ACQ_SESSION_IMPL_H
#define EMA_ACQ_SESSION_IMPL_H

#include "acq_session.h"
#include "atomic_file.h"

struct acq_session {
    char dir[EMA_PATH_MAX];
    char ini_path[EMA_PATH_MAX];
    char csv_path[EMA_PATH_MAX];
    acq_manifest m;
    acq_point *point;      /* point: [npoint] rows of points.csv in file order */
    int npoint, nmeasured;
    acq_extra *extra;      /* extra: [nextra] unknown manifest keys */
    int nextra;
    acq_note *note;        /* note: [nnote] */
    int nnote, note_cap;
    int nframes;
    /* the first record found but not usable for the record length, and why,
     * so "no usable record" can say what was wrong */
    char first_unusable[EMA_PATH_MAX];
    char first_unusable_why[256];
    char id[32];           /* the session id (acq_session_id) */
    double *chunk;         /* chunk: [ACQ_CHUNK_FRAMES][chunk_channels] read buffer */
    int chunk_channels;
};

/* ACQ_MAX_EXTRA unknown manifest keys and ACQ_MAX_NOTES notes at most, so
 * that a hostile session.ini or records folder cannot overflow the counts. */
enum { ACQ_CHUNK_FRAMES = 4096, ACQ_LINE_MAX = 4096, ACQ_MAX_EXTRA = 1 << 16,
       ACQ_MAX_NOTES = 1 << 20 };

/* A number in v (all of it, finite); 1 on success. */
int acq_parse_real(const char *v, double *out);

/* Read s->ini_path into s->m (and unknown keys into s->extra); errors name
 * the file and line. */
ema_status acq_read_manifest(acq_session *s, ema_error *err);

#endif
