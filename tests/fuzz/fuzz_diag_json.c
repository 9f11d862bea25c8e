/* fuzz_diag_json.c - libFuzzer target for diagnosis.json, the file
 * diagnose writes and report reads, through its typed reader
 * diag_result_read.
 *
 * Every input must either be refused with a code and a message naming the
 * file, or give a result whose verdict and best candidate are known, whose
 * counts are inside their arrays and whose numbers are finite, with the
 * baseline's model and the best candidate's; such a result written back
 * through diag_result_json must read again, and writing that again must
 * give the same bytes.
 */
#include <math.h>

#include "diag.h"
#include "fuzz_common.h"
#include "json_out.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static char fzdj_dir[4096];

static void fzdj_cleanup(void)
{
    if (fzdj_dir[0])
        fz_remove_tree(fzdj_dir);
    fzdj_dir[0] = '\0';
}

static void fzdj_errors(const diag_errors *e)
{
    if (e->nmode < 0 || e->nmode > FIT_MAX_MODES || e->paired_modes < 0 ||
        e->paired_modes > e->nmode)
        abort();
    const double v[] = {e->mean_abs_f_err, e->mean_abs_zeta_err, e->mean_mac, e->E_heldout,
                        e->E_train, e->E_over_noise};
    fz_finite(v, sizeof v / sizeof v[0]);
    for (int i = 0; i < e->nmode; i++) {
        const diag_mode_error *m = &e->mode[i];
        const double w[] = {m->f_hz, m->f_model_hz, m->zeta_model, m->f_err, m->zeta_err,
                            m->mac};
        fz_finite(w, sizeof w / sizeof w[0]);
    }
}

/* The verdict, the counts and every number of r. */
static void fzdj_check(const diag_result *r)
{
    if (r->verdict < DIAG_UNEXPLAINED || r->verdict >= DIAG_NCANDIDATES || r->best < -1 ||
        r->best >= DIAG_NCANDIDATES || !r->baseline_model ||
        (r->best >= 0 && !r->cand[r->best].model))
        abort();
    const double head[] = {r->noise_floor, r->excess, r->tau_none, r->min_gain,
                           r->min_gain_noise, r->alpha, r->patterns.frf_left_right_over_noise,
                           r->patterns.damping_slope_per_100hz};
    fz_finite(head, sizeof head / sizeof head[0]);
    fzdj_errors(&r->baseline);
    for (int c = 0; c < DIAG_NCANDIDATES; c++) {
        const diag_cand_result *k = &r->cand[c];
        const double v[] = {k->E_heldout, k->E_over_noise, k->explained, k->z,
                            k->gain_heldout, k->p_value, k->null_quantile, k->null_mean_gain,
                            k->gain.frf_reduction, k->gain.explained, k->gain.z,
                            k->gain.mean_df, k->gain.mean_dz, k->gain.mean_dmac};
        fz_finite(v, sizeof v / sizeof v[0]);
        fzdj_errors(&k->errors);
        if (k->gain.nmode < 0 || k->gain.nmode > FIT_MAX_MODES || k->calibration.n < 0 ||
            k->calibration.n > FIT_MAX_PARAMS)
            abort();
        fz_finite(k->gain.df, (size_t)k->gain.nmode);
        fz_finite(k->gain.dz, (size_t)k->gain.nmode);
        fz_finite(k->gain.dmac, (size_t)k->gain.nmode);
    }
    const diag_failures *f = &r->failures;
    if (f->nmode < 0 || f->nmode > FIT_MAX_MODES || f->ngroup < 0 ||
        f->ngroup > DIAG_NGROUP_MAX || f->ncell < 0 || f->ncell > DIAG_NCELL_MAX)
        abort();
    for (int g = 0; g < f->ngroup; g++) {
        if (f->group[g].nalong < 0 || f->group[g].nalong > DIAG_ALONG_MAX ||
            !isfinite(f->group[g].ratio))
            abort();
        fz_finite(f->group[g].along, (size_t)f->group[g].nalong);
    }
    for (int k = 0; k < f->ncell; k++) {
        const double v[] = {f->cell[k].lo_hz, f->cell[k].hi_hz, f->cell[k].ratio};
        fz_finite(v, 3);
    }
    if (r->patterns.nmode < 0 || r->patterns.nmode > FIT_MAX_MODES)
        abort();
    fz_finite(r->patterns.leg_distal_proximal_over_noise, MDL_NLEG);
}

/* Write r to path; 0 when the writer refused (the refusal checked). */
static int fzdj_write(const diag_result *r, const char *path)
{
    ema_json_guard g = {0};
    return fz_json_out(diag_result_json(r, &g), &g, path);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (!fzdj_dir[0]) {
        fz_scratch(fzdj_dir, sizeof fzdj_dir, "diag_json");
        atexit(fzdj_cleanup);
    }
    char in[4200], out1[4200], out2[4200];
    fz_path(in, sizeof in, fzdj_dir, "diagnosis.json");
    fz_path(out1, sizeof out1, fzdj_dir, "again.json");
    fz_path(out2, sizeof out2, fzdj_dir, "again2.json");
    fz_write(in, data, size);
    diag_result *r = NULL;
    ema_error err;
    ema_error_clear(&err);
    ema_status st = diag_result_read(in, &r, &err);
    if (st != EMA_OK) {
        fz_check_failure(st, &err, 1);
        if (r)
            abort();
        return 0;
    }
    fzdj_check(r);
    if (!fzdj_write(r, out1)) {
        diag_result_free(r);
        return 0;
    }
    diag_result *r2 = NULL;
    if (diag_result_read(out1, &r2, &err) != EMA_OK || r2->verdict != r->verdict ||
        r2->best != r->best || !fzdj_write(r2, out2))
        abort();
    fz_same_files(out1, out2);
    diag_result_free(r2);
    diag_result_free(r);
    return 0;
}
