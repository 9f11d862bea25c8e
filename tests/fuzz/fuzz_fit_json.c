/* fuzz_fit_json.c - libFuzzer target for fit.json, the file fit writes and
 * diagnose and report read, through its typed reader fit_result_read.
 *
 * Every input must either be refused with a code and a message naming the
 * file, or give a result whose counts are inside their arrays, whose
 * numbers are finite and whose model has as many parameters as the file
 * lists; such a result written back through fit_result_json must read
 * again, and writing that again must give the same bytes.
 */
#include <math.h>

#include "fit_stage.h"
#include "fuzz_common.h"
#include "json_out.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static char fzfj_dir[4096];

static void fzfj_cleanup(void)
{
    if (fzfj_dir[0])
        fz_remove_tree(fzfj_dir);
    fzfj_dir[0] = '\0';
}

/* Every number of r finite and every count inside its array. */
static void fzfj_check(const fit_result *r)
{
    if (r->nparam < 0 || r->nparam > FIT_MAX_PARAMS || r->nmode < 0 ||
        r->nmode > FIT_MAX_MODES || r->nsv < 0 || r->nsv > FIT_MAX_PARAMS || r->nweak < 0 ||
        r->nweak > FIT_NWEAK_MAX || r->ncorr < 0 || (r->ncorr && !r->corr) || !r->model ||
        mdl_nparam(r->model) != r->nparam)
        abort();
    const double head[] = {r->band_hz[0], r->band_hz[1], r->sigma_f_rel, r->sigma_zeta_rel,
                           r->sigma_phi, r->sigma_mass_rel, r->cost, r->cost_freq,
                           r->cost_damp, r->cost_shape, r->cost_frf, r->cost_mass,
                           r->frf_weight, r->t_quantile, r->mean_abs_f_err,
                           r->mean_abs_zeta_err, r->mean_mac, r->frf_error, r->model_g,
                           r->session_g};
    for (size_t k = 0; k < sizeof head / sizeof head[0]; k++)
        if (!isfinite(head[k]))
            abort();
    for (int j = 0; j < r->nparam; j++) {
        const fit_param_out *p = &r->param[j];
        if (!isfinite(p->value) || !isfinite(p->ci_lo) || !isfinite(p->ci_hi) ||
            !isfinite(p->sd) || !isfinite(p->lo) || !isfinite(p->hi))
            abort();
    }
    for (int k = 0; k < r->nsv; k++)
        if (!isfinite(r->sv[k]))
            abort();
    for (int k = 0; k < r->nweak; k++) {
        if (r->weak[k].nmember < 0 || r->weak[k].nmember > FIT_MAX_PARAMS ||
            !isfinite(r->weak[k].sv_ratio))
            abort();
        for (int i = 0; i < r->weak[k].nmember; i++)
            if (!isfinite(r->weak[k].member[i].weight))
                abort();
    }
    for (int k = 0; k < r->ncorr; k++)
        if (!isfinite(r->corr[k].rho))
            abort();
    for (int i = 0; i < r->nmode; i++) {
        const fit_mode_out *m = &r->mode[i];
        if (!isfinite(m->f_hz) || !isfinite(m->zeta) || !isfinite(m->f_model_hz) ||
            !isfinite(m->zeta_model) || !isfinite(m->f_err) || !isfinite(m->zeta_err) ||
            !isfinite(m->mac) || !isfinite(m->wmac))
            abort();
    }
    if (r->calibration.n < 0 || r->calibration.n > FIT_MAX_PARAMS)
        abort();
}

/* Write r to path; 0 when the writer refused (the refusal checked). */
static int fzfj_write(const fit_result *r, const char *path)
{
    ema_json_guard g = {0};
    return fz_json_out(fit_result_json(r, &g), &g, path);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (!fzfj_dir[0]) {
        fz_scratch(fzfj_dir, sizeof fzfj_dir, "fit_json");
        atexit(fzfj_cleanup);
    }
    char in[4200], out1[4200], out2[4200];
    fz_path(in, sizeof in, fzfj_dir, "fit.json");
    fz_path(out1, sizeof out1, fzfj_dir, "again.json");
    fz_path(out2, sizeof out2, fzfj_dir, "again2.json");
    fz_write(in, data, size);
    fit_result *r = NULL;
    ema_error err;
    ema_error_clear(&err);
    ema_status st = fit_result_read(in, &r, &err);
    if (st != EMA_OK) {
        fz_check_failure(st, &err, 1);
        if (r)
            abort();
        return 0;
    }
    fzfj_check(r);
    if (!fzfj_write(r, out1)) {
        fit_result_free(r);
        return 0;
    }
    fit_result *r2 = NULL;
    if (fit_result_read(out1, &r2, &err) != EMA_OK || r2->nparam != r->nparam ||
        r2->nmode != r->nmode || !fzfj_write(r2, out2))
        abort();
    fz_same_files(out1, out2);
    fit_result_free(r2);
    fit_result_free(r);
    return 0;
}
