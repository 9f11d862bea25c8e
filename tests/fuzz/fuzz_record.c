/* fuzz_record.c - libFuzzer target for record ingestion.
 *
 * Two paths per input:
 *  1. libsndfile's virtual I/O on the fuzz buffer (sf_open_virtual): what
 *     opens must report a sane header and read back no more frames than it
 *     claims.  This is the decoding the acquisition reader relies on.
 *  2. The acquisition reader's own checks.  acq_record_read takes a path,
 *     not an SNDFILE*, so the input is written as the one record of a
 *     scratch session (FZ_MANIFEST) and the session is opened and read the
 *     way `ema acquire` does: a record either passes with finite physical
 *     values or is refused with a reason and a message, never an error.
 */
#include <math.h>

#include "acq_session.h"
#include "fuzz_common.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static char fzr_dir[4096];

static void fzr_cleanup(void)
{
    if (fzr_dir[0])
        fz_remove_tree(fzr_dir);
    fzr_dir[0] = '\0';
}

/* A read-only memory file for sf_open_virtual. */
typedef struct {
    const uint8_t *data;
    sf_count_t size, pos;
} fzr_mem;

static sf_count_t fzr_len(void *user) { return ((fzr_mem *)user)->size; }

static sf_count_t fzr_seek(sf_count_t off, int whence, void *user)
{
    fzr_mem *m = user;
    sf_count_t base = whence == SEEK_CUR ? m->pos : whence == SEEK_END ? m->size : 0;
    sf_count_t to = base + off;
    if (to < 0 || to > m->size)
        return -1;
    m->pos = to;
    return to;
}

static sf_count_t fzr_read(void *ptr, sf_count_t n, void *user)
{
    fzr_mem *m = user;
    sf_count_t left = m->size - m->pos;
    if (n > left)
        n = left;
    if (n > 0)
        memcpy(ptr, m->data + m->pos, (size_t)n);
    m->pos += n > 0 ? n : 0;
    return n > 0 ? n : 0;
}

static sf_count_t fzr_write(const void *ptr, sf_count_t n, void *user)
{
    (void)ptr;
    (void)n;
    (void)user;
    return 0;
}

static sf_count_t fzr_tell(void *user) { return ((fzr_mem *)user)->pos; }

enum { FZR_MAX_FRAMES = 1 << 18 };

static void fzr_virtual(const uint8_t *data, size_t size)
{
    SF_VIRTUAL_IO io = {fzr_len, fzr_seek, fzr_read, fzr_write, fzr_tell};
    fzr_mem m = {data, (sf_count_t)size, 0};
    SF_INFO info;
    memset(&info, 0, sizeof info);
    SNDFILE *f = sf_open_virtual(&io, SFM_READ, &info, &m);
    if (!f)
        return;
    if (info.channels < 1 || info.frames < 0)
        abort();
    if (info.channels <= 64) {
        double buf[64 * 256];
        sf_count_t total = 0, got;
        while (total < FZR_MAX_FRAMES && (got = sf_readf_double(f, buf, 256)) > 0)
            total += got;
        if (total > info.frames && info.frames > 0 && total < FZR_MAX_FRAMES)
            abort();
    }
    sf_close(f);
}

static void fzr_acquire(const uint8_t *data, size_t size)
{
    char path[4200];
    fz_path(path, sizeof path, fzr_dir, "records/A1_1.wav");
    fz_write(path, data, size);
    acq_session *s = NULL;
    ema_error err;
    ema_error_clear(&err);
    ema_status st = acq_session_open(fzr_dir, &s, &err);
    if (st != EMA_OK) {
        /* a bad record never makes the session fail to open */
        if (st != EMA_ENOMEM)
            abort();
        return;
    }
    size_t nf = acq_session_nframes(s);
    if (nf > 0 && nf <= FZR_MAX_FRAMES) {
        double *ref = malloc(nf * sizeof *ref), *resp = malloc(nf * sizeof *resp);
        if (!ref || !resp)
            abort();
        acq_issue is;
        fz_read_record(s, 0, 1, ref, resp, nf, &is);
        if (is.reason != ACQ_OK && !is.message[0])
            abort();
        free(ref);
        free(resp);
    }
    acq_session_free(s);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (!fzr_dir[0]) {
        char path[4200];
        fz_scratch(fzr_dir, sizeof fzr_dir, "record");
        atexit(fzr_cleanup);
        fz_path(path, sizeof path, fzr_dir, "session.ini");
        fz_write(path, FZ_MANIFEST, strlen(FZ_MANIFEST));
        fz_path(path, sizeof path, fzr_dir, "points.csv");
        fz_write(path, FZ_POINTS, strlen(FZ_POINTS));
    }
    fzr_virtual(data, size);
    fzr_acquire(data, size);
    return 0;
}
