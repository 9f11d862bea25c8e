/* fuzz_points.c - libFuzzer target for points.csv through the acquisition
 * session reader (acq_session_open).
 *
 * Each input is written as points.csv into a scratch session with a fixed
 * manifest (FZ_MANIFEST) and one record, A1_1.wav.  Every input must open,
 * with unique point names, finite coordinates and consistent row numbers,
 * or fail naming the file (points.csv) with a line.
 */
#include <math.h>

#include "acq_session.h"
#include "fuzz_common.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static char fzp_dir[4096];

static void fzp_cleanup(void)
{
    if (fzp_dir[0])
        fz_remove_tree(fzp_dir);
    fzp_dir[0] = '\0';
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char path[4200];
    if (!fzp_dir[0]) {
        fz_scratch(fzp_dir, sizeof fzp_dir, "points");
        atexit(fzp_cleanup);
        fz_path(path, sizeof path, fzp_dir, "session.ini");
        fz_write(path, FZ_MANIFEST, strlen(FZ_MANIFEST));
        fz_path(path, sizeof path, fzp_dir, "records/A1_1.wav");
        fz_write_record(path, 512);
    }
    fz_path(path, sizeof path, fzp_dir, "points.csv");
    fz_write(path, data, size);
    acq_session *s = NULL;
    ema_error err;
    ema_error_clear(&err);
    ema_status st = acq_session_open(fzp_dir, &s, &err);
    if (st != EMA_OK) {
        if (s)
            abort();
        fz_check_failure(st, &err, 1);
        /* a content problem names points.csv and its line (an empty
         * file has no line to name) */
        if ((st == EMA_EFORMAT || st == EMA_ERANGE) &&
            (!strstr(err.file, "points.csv") || (err.line < 1 && !strstr(err.message, "empty"))))
            abort();
        return 0;
    }
    int n = acq_session_npoint(s), nmeas = 0;
    for (int i = 0; i < n; i++) {
        const acq_point *p = acq_session_point(s, i);
        if (!p->name[0] || p->line < 2)
            abort();
        for (int c = 0; c < 3; c++)
            if (!isfinite(p->xyz_m[c]))
                abort();
        if (p->measured && p->row != (int)++nmeas)
            abort();
        for (int j = 0; j < i; j++)
            if (!strcmp(acq_session_point(s, j)->name, p->name))
                abort();
    }
    if (nmeas != acq_session_nmeasured(s))
        abort();
    acq_session_free(s);
    return 0;
}
