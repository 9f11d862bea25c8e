/* fit_stage.c - the fit stage: inputs, calibration of the baseline,
 * fit.json, the Table 2 text. */
#include "fit_stage.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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

/* Parameters whose correlation magnitude exceeds this are listed as
 * practically not separable (algorithms.md section 5). */
static const double CORR_HIGH = 0.95;

json_t *fit_result_json(const fit_calib_result *r, const fit_inputs *in, const mdl_model *m,
                        int with_model, ema_json_guard *g)
{
    json_t *root = json_object();
    json_t *obj = json_object();
    json_object_set_new(obj, "cost", ema_jreal(g, "cost", r->cost));
    json_object_set_new(obj, "frequency", ema_jreal(g, "cost_freq", r->cost_freq));
    json_object_set_new(obj, "damping", ema_jreal(g, "cost_damp", r->cost_damp));
    json_object_set_new(obj, "shape", ema_jreal(g, "cost_shape", r->cost_shape));
    json_object_set_new(obj, "frf", ema_jreal(g, "cost_frf", r->cost_frf));
    json_object_set_new(obj, "mass", ema_jreal(g, "cost_mass", r->cost_mass));
    json_object_set_new(obj, "frf_weight", ema_jreal(g, "frf_weight", r->frf_weight));
    json_object_set_new(obj, "residuals", json_integer(r->nres));
    json_object_set_new(root, "objective", obj);

    json_t *opt = json_object();
    json_object_set_new(opt, "method",
                        json_string("GSL gsl_multifit_nlinear trust-region Levenberg-Marquardt, "
                                    "tanh box mapping in ln p, Sobol multistart"));
    json_object_set_new(opt, "starts", json_integer(r->lsq_first.n_starts));
    json_object_set_new(opt, "starts_failed", json_integer(r->lsq_first.n_failed));
    json_object_set_new(opt, "starts_at_best", json_integer(r->lsq_first.n_at_best));
    json_object_set_new(opt, "best_start", json_integer(r->lsq_first.best_start + 1));
    json_object_set_new(opt, "iterations_last_run", json_integer(r->lsq.iterations));
    json_object_set_new(opt, "evaluations", json_integer(r->n_evals));
    json_object_set_new(opt, "jacobian_evaluations", json_integer(r->n_jac));
    json_object_set_new(opt, "jacobian", json_string(r->n_jac > 0 ? "exact" : "finite differences"));
    json_object_set_new(opt, "pairing_rounds", json_integer(r->rounds));
    json_object_set_new(root, "optimizer", opt);

    /* parameters: every one of the model, fitted ones with intervals */
    json_t *pars = json_array();
    int fitted_pos[FIT_MAX_PARAMS];
    for (int j = 0; j < mdl_nparam(m); j++)
        fitted_pos[j] = -1;
    for (int k = 0; k < r->nfree; k++)
        fitted_pos[r->free_index[k]] = k;
    for (int j = 0; j < mdl_nparam(m); j++) {
        const mdl_param *pi = mdl_param_info(m, j);
        json_t *o = json_object();
        json_object_set_new(o, "name", json_string(pi->name));
        json_object_set_new(o, "unit", json_string(pi->unit));
        json_object_set_new(o, "value", ema_jreal(g, pi->name, pi->value));
        int k = fitted_pos[j];
        json_object_set_new(o, "fitted", json_boolean(k >= 0));
        if (k >= 0 && r->ident_status == EMA_OK) {
            double lo, hi;
            fit_ident_interval(&r->ident, k, pi->value, pi->log_scale, &lo, &hi);
            if (isfinite(lo) && isfinite(hi))
                json_object_set_new(o, "ci95", json_pack("[o,o]", ema_jreal(g, pi->name, lo),
                                                         ema_jreal(g, pi->name, hi)));
            else /* wider than doubles: the data say nothing about it */
                json_object_set_new(o, "ci95", json_string("unbounded"));
            if (isfinite(r->ident.sd[k]))
                json_object_set_new(o, pi->log_scale ? "sd_ln" : "sd",
                                    ema_jreal(g, pi->name, r->ident.sd[k]));
        }
        if (k >= 0 && k < 64 && r->lsq.at_bound[k])
            json_object_set_new(o, "at_bound", json_true());
        json_array_append_new(pars, o);
    }
    json_object_set_new(root, "parameters", pars);

    json_t *id = json_object();
    if (r->ident_status == EMA_OK) {
        const fit_ident *fi = &r->ident;
        json_object_set_new(id, "status", json_string("ok"));
        json_object_set_new(id, "covariance",
                            json_string("s^2 (J^T J)^-1 of the weighted residuals in ln p, "
                                        "s^2 = |r|^2 / (n - p); intervals exp(+-t sd)"));
        json_object_set_new(id, "t_quantile", ema_jreal(g, "t", fi->t_quant));
        json_t *sv = json_array();
        for (int k = 0; k < fi->npar; k++)
            json_array_append_new(sv, ema_jreal(g, "singular value", fi->sv[k]));
        json_object_set_new(id, "singular_values", sv);
        /* the weakest directions, named by the parameters that carry them */
        json_t *weak = json_array();
        for (int k = fi->npar - 1; k >= 0 && k >= fi->npar - 3; k--) {
            json_t *dir = json_object();
            json_object_set_new(dir, "singular_value_ratio",
                                ema_jreal(g, "ratio", fi->sv[k] / fi->sv[0]));
            json_object_set_new(dir, "identifiable",
                                json_boolean(fi->sv[k] / fi->sv[0] >= 1e-3));
            json_t *who = json_array();
            for (int j = 0; j < fi->npar; j++) {
                double v = fi->V[(size_t)j * fi->npar + k];
                if (fabs(v) >= 0.25)
                    json_array_append_new(
                        who, json_pack("{s:s,s:o}", "name",
                                       mdl_param_info(m, r->free_index[j])->name, "weight",
                                       ema_jreal(g, "weight", v)));
            }
            json_object_set_new(dir, "parameters", who);
            json_array_append_new(weak, dir);
        }
        json_object_set_new(id, "weakest_directions", weak);
        json_object_set_new(id, "unidentifiable_directions", json_integer(fi->n_weak));
        json_t *hc = json_array();
        for (int a = 0; a < fi->npar; a++)
            for (int b = a + 1; b < fi->npar; b++) {
                double rho = fi->corr[(size_t)a * fi->npar + b];
                if (fabs(rho) > CORR_HIGH)
                    json_array_append_new(
                        hc, json_pack("{s:s,s:s,s:o}", "a", mdl_param_info(m, r->free_index[a])->name,
                                      "b", mdl_param_info(m, r->free_index[b])->name, "rho",
                                      ema_jreal(g, "rho", rho)));
            }
        json_object_set_new(id, "high_correlations", hc);
    } else {
        json_object_set_new(id, "status", json_string("singular"));
        json_object_set_new(id, "message", json_string(r->ident_message));
    }
    json_object_set_new(id, "held_parameters", json_integer(r->nfixed_insensitive));
    json_object_set_new(root, "identifiability", id);

    json_t *modes = json_array();
    double sum_f = 0, sum_z = 0, sum_mac = 0;
    int npaired = 0;
    for (int i = 0; i < in->nmode; i++) {
        const fit_pair_result *pr = &r->pair[i];
        json_t *o = json_object();
        json_object_set_new(o, "mode", json_integer(i + 1));
        json_object_set_new(o, "identified",
                            json_pack("{s:o,s:o}", "frequency_hz", ema_jreal(g, "f", in->f_hz[i]),
                                      "damping_ratio", ema_jreal(g, "zeta", in->zeta[i])));
        json_object_set_new(o, "paired", json_boolean(pr->accepted));
        if (pr->model_mode >= 0) {
            json_object_set_new(o, "model",
                                json_pack("{s:i,s:o,s:o}", "index", pr->model_mode + 1,
                                          "frequency_hz", ema_jreal(g, "f", pr->f_model_hz),
                                          "damping_ratio", ema_jreal(g, "zeta", pr->zeta_model)));
            json_object_set_new(o, "frequency_error", ema_jreal(g, "df", pr->f_err_rel));
            json_object_set_new(o, "damping_error", ema_jreal(g, "dz", pr->zeta_err_rel));
            json_object_set_new(o, "mac", ema_jreal(g, "mac", pr->mac));
            json_object_set_new(o, "wmac", ema_jreal(g, "wmac", pr->wmac));
        }
        if (pr->accepted) {
            sum_f += fabs(pr->f_err_rel), sum_z += fabs(pr->zeta_err_rel), sum_mac += pr->mac;
            npaired++;
        }
        json_array_append_new(modes, o);
    }
    json_object_set_new(root, "modes", modes);
    json_t *errs = json_object();
    json_object_set_new(errs, "paired_modes", json_integer(npaired));
    json_object_set_new(errs, "identified_modes", json_integer(in->nmode));
    json_object_set_new(errs, "mean_abs_frequency_error",
                        ema_jreal(g, "mean df", npaired ? sum_f / npaired : 0));
    json_object_set_new(errs, "mean_abs_damping_error",
                        ema_jreal(g, "mean dz", npaired ? sum_z / npaired : 0));
    json_object_set_new(errs, "mean_mac", ema_jreal(g, "mean mac", npaired ? sum_mac / npaired : 0));
    json_object_set_new(errs, "frf_error", ema_jreal(g, "frf error", r->frf_err));
    json_object_set_new(errs, "frf_error_definition",
                        json_string("mean over points of the coherence-weighted mean over lines "
                                    "of |log(H_model / H_measured)|^2 (complex log), weight "
                                    "g/(1-g)"));
    json_object_set_new(root, "errors", errs);
    json_t *mass = json_object();
    json_object_set_new(mass, "model_g", ema_jreal(g, "mass", r->mass_model_kg * 1e3));
    if (in->mass_kg > 0)
        json_object_set_new(mass, "session_g", ema_jreal(g, "mass", in->mass_kg * 1e3));
    json_object_set_new(mass, "constrained", json_boolean(in->mass_kg > 0));
    json_object_set_new(root, "mass", mass);
    if (with_model)
        json_object_set_new(root, "model", mdl_to_json(m, g));
    return root;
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
    mdl_model *m = fit_inputs_model(&in, &o, err);
    fit_calib *c = NULL;
    json_t *root = NULL;
    if (!m) {
        st = err ? err->code : EMA_EARG;
        goto out;
    }
    fit_data d;
    fit_inputs_data(&in, in.H, &d);
    c = fit_calib_create(m, &d, &p.calib, err);
    if (!c) {
        st = err ? err->code : EMA_EARG;
        goto out;
    }
    const fit_calib_result *r;
    if ((st = fit_calib_run(c, &r, err)) != EMA_OK)
        goto out;
    if (r->ident_status != EMA_OK) {
        snprintf(line, sizeof line, "fit: identifiability: %.400s", r->ident_message);
        note(&p, line);
    }
    ema_json_guard g = {0};
    root = json_object();
    json_object_set_new(root, "specimen", json_string(in.specimen));
    json_object_set_new(root, "model_name",
                        json_string("baseline: 11-DOF rigid body + 8 rigid legs, symmetric, "
                                    "viscous (paper section 3)"));
    json_object_set_new(root, "band_hz", json_pack("[o,o]", ema_jreal(&g, "band", in.band_hz[0]),
                                                   ema_jreal(&g, "band", in.band_hz[1])));
    json_object_set_new(root, "wmac_weighting",
                        json_string("diag(mean coherence of each point over the band lines)"));
    json_object_set_new(root, "sigmas",
                        json_pack("{s:o,s:o,s:o,s:o}", "frequency_rel",
                                  ema_jreal(&g, "s", p.calib.sigma_f_rel), "damping_rel",
                                  ema_jreal(&g, "s", p.calib.sigma_zeta_rel), "shape",
                                  ema_jreal(&g, "s", p.calib.sigma_phi), "mass_rel",
                                  ema_jreal(&g, "s", p.calib.sigma_mass_rel)));
    json_t *body = fit_result_json(r, &in, m, 1, &g);
    json_object_update(root, body);
    json_decref(body);
    char path[EMA_PATH_MAX];
    if ((st = ema_path_join(path, sizeof path, out_dir, "fit.json", err)) == EMA_OK)
        st = ema_json_write(root, &g, path, err);
out:
    json_decref(root);
    fit_calib_free(c);
    mdl_free(m);
    fit_inputs_free(&in);
    return st;
}

/* Append to a growing text buffer. */
typedef struct {
    char *s;
    size_t n, cap;
    int oom;
} text;

static void add(text *t, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

static void add(text *t, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    int need = vsnprintf(NULL, 0, fmt, ap);
    va_end(ap);
    if (need < 0 || t->oom)
        return;
    if (t->n + (size_t)need + 1 > t->cap) {
        size_t cap = (t->cap + (size_t)need + 1) * 2;
        char *s = realloc(t->s, cap);
        if (!s) {
            t->oom = 1;
            return;
        }
        t->s = s, t->cap = cap;
    }
    va_start(ap, fmt);
    vsnprintf(t->s + t->n, t->cap - t->n, fmt, ap);
    va_end(ap);
    t->n += (size_t)need;
}

static double num(const json_t *o, const char *key)
{
    return json_number_value(json_object_get(o, key));
}

ema_status fit_stage_table(const char *out_dir, char **out, ema_error *err)
{
    char path[EMA_PATH_MAX];
    ema_status st = ema_path_join(path, sizeof path, out_dir, "fit.json", err);
    if (st)
        return st;
    json_t *root = ema_json_read(path, err);
    if (!root)
        return err ? err->code : EMA_EIO;
    text t = {0};
    add(&t, "%-4s  %9s %9s %7s  %7s %7s %7s  %5s %5s\n", "mode", "f id Hz", "f mdl Hz", "err",
        "z id", "z mdl", "err", "MAC", "WMAC");
    json_t *modes = json_object_get(root, "modes"), *mo;
    size_t i;
    json_array_foreach(modes, i, mo)
    {
        json_t *id = json_object_get(mo, "identified"), *md = json_object_get(mo, "model");
        if (md)
            add(&t, "%-4d  %9.2f %9.2f %6.1f%%  %7.3f %7.3f %6.1f%%  %5.2f %5.2f%s\n", (int)i + 1,
                num(id, "frequency_hz"), num(md, "frequency_hz"),
                100 * num(mo, "frequency_error"), num(id, "damping_ratio"),
                num(md, "damping_ratio"), 100 * num(mo, "damping_error"), num(mo, "mac"),
                num(mo, "wmac"), json_is_true(json_object_get(mo, "paired")) ? "" : "  unpaired");
        else
            add(&t, "%-4d  %9.2f %9s %7s  %7.3f %7s %7s  %5s %5s  unpaired\n", (int)i + 1,
                num(id, "frequency_hz"), "-", "-", num(id, "damping_ratio"), "-", "-", "-", "-");
    }
    json_t *e = json_object_get(root, "errors");
    add(&t, "paired %d of %d; mean |f err| %.1f%%, mean |zeta err| %.1f%%, mean MAC %.2f, FRF "
            "error %.3g\n",
        (int)json_integer_value(json_object_get(e, "paired_modes")),
        (int)json_integer_value(json_object_get(e, "identified_modes")),
        100 * num(e, "mean_abs_frequency_error"), 100 * num(e, "mean_abs_damping_error"),
        num(e, "mean_mac"), num(e, "frf_error"));
    json_decref(root);
    if (t.oom) {
        free(t.s);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    }
    *out = t.s;
    return EMA_OK;
}
