/* fuzz_manifest.c - libFuzzer target for session.ini through the
 * acquisition session reader (acq_session_open).
 *
 * The reader takes a folder, not a buffer, so each input is written as
 * session.ini into a scratch session that holds a fixed points.csv and one
 * valid record.  Every input must either open, with every manifest value
 * inside the reader's documented limits, or fail naming a file with an
 * error code and message; an opened session must read its records without
 * fault.  Inputs naming paths outside the scratch folder are skipped (see
 * fz_escapes).
 */
#include <math.h>

#include "acq_session.h"
#include "fuzz_common.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static char fzm_dir[4096];

static void fzm_cleanup(void)
{
    if (fzm_dir[0])
        fz_remove_tree(fzm_dir);
    fzm_dir[0] = '\0';
}

/* The session's records are readable as the manifest describes them, and
 * an accepted one holds finite physical values. */
static void fzm_read_records(acq_session *s)
{
    size_t nf = acq_session_nframes(s);
    if (nf == 0 || nf > (1u << 20))
        return;
    double *ref = malloc(nf * sizeof *ref), *resp = malloc(nf * sizeof *resp);
    if (!ref || !resp)
        abort();
    const acq_manifest *m = acq_session_manifest(s);
    for (int i = 0; i < acq_session_npoint(s); i++) {
        if (!acq_session_point(s, i)->measured)
            continue;
        for (int r = 1; r <= m->repeats && r <= 4; r++) {
            acq_issue is;
            fz_read_record(s, i, r, ref, resp, nf, &is);
        }
    }
    free(ref);
    free(resp);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (!fzm_dir[0]) {
        char path[4200];
        fz_scratch(fzm_dir, sizeof fzm_dir, "manifest");
        atexit(fzm_cleanup);
        fz_path(path, sizeof path, fzm_dir, "points.csv");
        fz_write(path, FZ_POINTS, strlen(FZ_POINTS));
        fz_path(path, sizeof path, fzm_dir, "records/A1_1.wav");
        fz_write_record(path, 512);
    }
    if (fz_escapes(data, size))
        return 0;
    char ini[4200];
    fz_path(ini, sizeof ini, fzm_dir, "session.ini");
    fz_write(ini, data, size);
    acq_session *s = NULL;
    ema_error err;
    ema_error_clear(&err);
    ema_status st = acq_session_open(fzm_dir, &s, &err);
    if (st != EMA_OK) {
        if (s)
            abort();
        fz_check_failure(st, &err, 1);
        return 0;
    }
    const acq_manifest *m = acq_session_manifest(s);
    if (!(m->sample_rate_hz >= 1.0 && m->sample_rate_hz <= ACQ_MAX_SAMPLE_RATE_HZ) ||
        m->repeats < 1 || m->repeats > ACQ_MAX_REPEATS || m->reference.channel < 1 ||
        m->response.channel < 1 || !(m->reference.sensitivity > 0) ||
        !(m->response.full_scale > 0) || !isfinite(m->response.delay_s))
        abort();
    fzm_read_records(s);
    acq_session_free(s);
    return 0;
}
