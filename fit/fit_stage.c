/* fit_stage.c - the fit stage: inputs, calibration of the baseline,
 * fit.json (written and read in fit_json.c), the Table 2 text. */
#include "fit_stage.h"

#include <stdio.h>

fit_stage_params fit_stage_default_params(void)
{
    fit_stage_params p = {.calib = fit_calib_default_params(), .max_lines = 120};
    /* the calibration is multimodal (a tenth of the synthetic sessions have
     * no good basin within three starts): screen twelve starts for ten
     * iterations and take the best two to the end */
    p.calib.lsq.n_starts = 12;
    p.calib.lsq.n_polish = 2;
    p.calib.lsq.screen_iter = 10;
    return p;
}

static void note(const fit_stage_params *p, const char *line)
{
    if (p->progress)
        p->progress(line, p->progress_user);
}

ema_status fit_stage_run(const char *out_dir, const char *session_dir, const fit_stage_params *sp,
                         ema_error *err)
{
    fit_stage_params p = sp ? *sp : fit_stage_default_params();
    if (!p.calib.lsq.progress) {
        p.calib.lsq.progress = p.progress;
        p.calib.lsq.progress_user = p.progress_user;
    }
    fit_inputs in;
    ema_status st = fit_inputs_load(out_dir, session_dir, 0, p.max_lines, &in, err);
    if (st)
        return st;
    char line[512];
    snprintf(line, sizeof line,
             "fit: %d points, %d identified modes, %d lines in %.0f-%.0f Hz, mass %s", in.npoint,
             in.nmode, in.nfreq, in.band_hz[0], in.band_hz[1],
             in.mass_kg > 0 ? "constrained" : "free (no mass_g)");
    note(&p, line);
    mdl_spider_options o;
    mdl_spider_default_options(&o);
    mdl_model *m = NULL;
    fit_calib *c = NULL;
    fit_result *res = NULL;
    json_t *root = NULL;
    if ((st = fit_inputs_model(&in, &o, &m, err)) != EMA_OK)
        goto out;
    fit_data d;
    fit_inputs_data(&in, in.H, &d);
    if ((st = fit_calib_create(m, &d, &p.calib, &c, err)) != EMA_OK)
        goto out;
    const fit_calib_result *r;
    if ((st = fit_calib_run(c, &r, err)) != EMA_OK)
        goto out;
    if (r->ident_status != EMA_OK) {
        snprintf(line, sizeof line, "fit: identifiability: %.400s", r->ident_message);
        note(&p, line);
    }
    if ((st = fit_result_make(r, &in, m, &p, &res, err)) != EMA_OK)
        goto out;
    ema_json_guard g = {0};
    if (!(root = fit_result_json(res, &g))) {
        st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for fit.json");
        goto out;
    }
    char path[EMA_PATH_MAX];
    if ((st = ema_path_join(path, sizeof path, out_dir, "fit.json", err)) == EMA_OK)
        st = ema_json_write(root, &g, path, err);
out:
    json_decref(root);
    fit_result_free(res);
    fit_calib_free(c);
    mdl_free(m);
    fit_inputs_free(&in);
    return st;
}

ema_status fit_stage_table(const char *out_dir, char **out, ema_error *err)
{
    char path[EMA_PATH_MAX];
    fit_result *r = NULL;
    ema_status st = ema_path_join(path, sizeof path, out_dir, "fit.json", err);
    if (st == EMA_OK)
        st = fit_result_read(path, &r, err);
    if (st == EMA_OK)
        st = fit_result_table(r, out, err);
    fit_result_free(r);
    return st;
}
