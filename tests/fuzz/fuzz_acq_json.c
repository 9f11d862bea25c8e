/* fuzz_acq_json.c - libFuzzer target for acquire.json, the file acquire
 * writes and identify and report read, through its typed reader
 * acq_file_read.
 *
 * Every input must either be refused with a code and a message naming the
 * file, or give a result whose counts are inside their arrays (arrays
 * present when they have elements), whose reasons are known and whose
 * numbers are finite; such a result written back through acq_file_json
 * must read again, and writing that again must give the same bytes.
 */
#include <math.h>

#include "acq_file.h"
#include "fuzz_common.h"
#include "json_out.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static char fzaj_dir[4096];

static void fzaj_cleanup(void)
{
    if (fzaj_dir[0])
        fz_remove_tree(fzaj_dir);
    fzaj_dir[0] = '\0';
}

static void fzaj_check(const acq_file *f)
{
    if (f->npoint < 0 || (f->npoint && !f->point) || f->nnote < 0 || (f->nnote && !f->note) ||
        f->nextra < 0 || (f->nextra && !f->extra))
        abort();
    const double head[] = {f->fs_hz, f->df_hz, f->band_hi_hz, f->alias_free_hz,
                           f->plate_drop_hz, f->delay_us, f->mask_floor, f->dropout_ratio,
                           f->moved_ratio, f->moved_floor, f->moved_band_hz[0],
                           f->moved_band_hz[1], f->decay_limit, f->clip_level,
                           f->quality_band_hz[0], f->quality_band_hz[1], f->mean_coh};
    fz_finite(head, sizeof head / sizeof head[0]);
    for (int i = 0; i < f->npoint; i++) {
        const acq_file_point *p = &f->point[i];
        if (p->nrange < 0 || (p->nrange && !p->range) || p->nrepeat < 0 ||
            (p->nrepeat && !p->repeat))
            abort();
        const double v[] = {p->tau_s, p->decay_ratio, p->mean_coh, p->frac_coh_090};
        fz_finite(v, sizeof v / sizeof v[0]);
        for (int r = 0; r < p->nrepeat; r++) {
            const acq_file_repeat *q = &p->repeat[r];
            if ((unsigned)q->reason >= ACQ_NREASONS)
                abort();
            const double w[] = {q->statistic, q->dropout_ratio, q->moved_distance};
            fz_finite(w, sizeof w / sizeof w[0]);
        }
    }
}

/* Write f to path; 0 when the writer refused (the refusal checked). */
static int fzaj_write(const acq_file *f, const char *path)
{
    ema_json_guard g = {0};
    return fz_json_out(acq_file_json(f, &g), &g, path);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (!fzaj_dir[0]) {
        fz_scratch(fzaj_dir, sizeof fzaj_dir, "acq_json");
        atexit(fzaj_cleanup);
    }
    char in[4200], out1[4200], out2[4200];
    fz_path(in, sizeof in, fzaj_dir, "acquire.json");
    fz_path(out1, sizeof out1, fzaj_dir, "again.json");
    fz_path(out2, sizeof out2, fzaj_dir, "again2.json");
    fz_write(in, data, size);
    acq_file *f = NULL;
    ema_error err;
    ema_error_clear(&err);
    ema_status st = acq_file_read(in, &f, &err);
    if (st != EMA_OK) {
        fz_check_failure(st, &err, 1);
        if (f)
            abort();
        return 0;
    }
    fzaj_check(f);
    if (!fzaj_write(f, out1)) {
        acq_file_free(f);
        return 0;
    }
    acq_file *f2 = NULL;
    if (acq_file_read(out1, &f2, &err) != EMA_OK || f2->npoint != f->npoint || !fzaj_write(f2, out2))
        abort();
    fz_same_files(out1, out2);
    acq_file_free(f2);
    acq_file_free(f);
    return 0;
}
