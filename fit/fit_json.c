/* fit_json.c - fit.json: the result of a calibration as plain structs
 * (fit_result_make), written (fit_result_json), read back with every key
 * checked (fit_result_read), and Table 2 (fit_result_table).
 *
 * Writer and reader sit side by side, one pair per part of the file;
 * test_fit_stage checks that write -> read -> write is byte-identical.
 */
#include "fit_stage.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ema_text.h"
#include "json_in.h"
#include "model_json.h"

/* Parameters whose correlation magnitude exceeds this are listed as
 * practically not separable (docs/algorithms.md, identifiability). */
static const double CORR_HIGH = 0.95;

static const char MODEL_NAME[] =
    "baseline: 11-DOF rigid body + 8 rigid legs, symmetric, viscous (paper section 3)";
static const char WMAC_WEIGHTING[] = "diag(mean coherence of each point over the band lines)";
static const char METHOD[] = "GSL gsl_multifit_nlinear trust-region Levenberg-Marquardt, "
                             "tanh box mapping in ln p, Sobol multistart";
static const char COVARIANCE[] = "s^2 (J^T J)^-1 of the weighted residuals in ln p, "
                                 "s^2 = |r|^2 / (n - p); intervals exp(+-t sd)";
static const char FRF_ERROR_DEFINITION[] =
    "mean over points of the coherence-weighted mean over lines of |log(H_model / "
    "H_measured)|^2 (complex log), weight g/(1-g)";

void fit_result_free(fit_result *r)
{
    if (!r)
        return;
    free(r->corr);
    mdl_free(r->model);
    free(r);
}

/* --- from a calibration ------------------------------------------------ */

static void make_params(const fit_calib_result *r, const mdl_model *m, fit_result *o)
{
    int fitted_pos[FIT_MAX_PARAMS];
    o->nparam = mdl_nparam(m);
    for (int j = 0; j < o->nparam; j++)
        fitted_pos[j] = -1;
    for (int k = 0; k < r->nfree; k++)
        fitted_pos[r->free_index[k]] = k;
    for (int j = 0; j < o->nparam; j++) {
        const mdl_param *pi = mdl_param_info(m, j);
        fit_param_out *p = &o->param[j];
        snprintf(p->name, sizeof p->name, "%s", pi->name);
        snprintf(p->unit, sizeof p->unit, "%s", pi->unit);
        p->value = pi->value;
        int k = fitted_pos[j];
        p->fitted = k >= 0;
        if (k >= 0 && r->ident_status == EMA_OK) {
            fit_ident_interval(&r->ident, k, pi->value, pi->log_scale, &p->ci_lo, &p->ci_hi);
            /* wider than doubles: the data say nothing about it */
            p->ci = isfinite(p->ci_lo) && isfinite(p->ci_hi) ? 1 : 2;
            if (p->ci == 2)
                p->ci_lo = p->ci_hi = 0;
            if (isfinite(r->ident.sd[k]))
                p->sd_kind = pi->log_scale ? 1 : 2, p->sd = r->ident.sd[k];
        }
        p->lo = pi->lo, p->hi = pi->hi;
        p->at_bound = k >= 0 ? r->on_bound[k] : 0;
    }
    fit_bound_report_make(r, m, &o->calibration);
}

static ema_status make_ident(const fit_calib_result *r, const mdl_model *m, fit_result *o,
                             ema_error *err)
{
    o->held_parameters = r->nfixed_insensitive;
    o->ident_ok = r->ident_status == EMA_OK;
    if (!o->ident_ok) {
        snprintf(o->ident_message, sizeof o->ident_message, "%s", r->ident_message);
        return EMA_OK;
    }
    const fit_ident *fi = &r->ident;
    snprintf(o->covariance, sizeof o->covariance, "%s", COVARIANCE);
    o->t_quantile = fi->t_quant;
    o->nsv = fi->npar;
    memcpy(o->sv, fi->sv, (size_t)fi->npar * sizeof *o->sv);
    /* the weakest directions, named by the parameters that carry them */
    for (int k = fi->npar - 1; k >= 0 && k >= fi->npar - FIT_NWEAK_MAX; k--) {
        fit_weak_dir *d = &o->weak[o->nweak++];
        d->sv_ratio = fi->sv[k] / fi->sv[0];
        d->identifiable = fi->sv[k] / fi->sv[0] >= 1e-3;
        for (int j = 0; j < fi->npar; j++) {
            double v = fi->V[(size_t)j * fi->npar + k];
            if (fabs(v) >= 0.25) {
                fit_weak_member *w = &d->member[d->nmember++];
                snprintf(w->name, sizeof w->name, "%s", mdl_param_info(m, r->free_index[j])->name);
                w->weight = v;
            }
        }
    }
    o->unidentifiable_directions = fi->n_weak;
    for (int pass = 0; pass < 2; pass++) {
        o->ncorr = 0;
        for (int a = 0; a < fi->npar; a++)
            for (int b = a + 1; b < fi->npar; b++) {
                double rho = fi->corr[(size_t)a * fi->npar + b];
                if (!(fabs(rho) > CORR_HIGH))
                    continue;
                if (pass) {
                    fit_corr_out *c = &o->corr[o->ncorr];
                    snprintf(c->a, sizeof c->a, "%s", mdl_param_info(m, r->free_index[a])->name);
                    snprintf(c->b, sizeof c->b, "%s", mdl_param_info(m, r->free_index[b])->name);
                    c->rho = rho;
                }
                o->ncorr++;
            }
        if (!pass && !(o->corr = malloc(((size_t)o->ncorr + 1) * sizeof *o->corr)))
            return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for fit.json");
    }
    return EMA_OK;
}

static void make_modes(const fit_calib_result *r, const fit_inputs *in, fit_result *o)
{
    double sum_f = 0, sum_z = 0, sum_mac = 0;
    int npaired = 0;
    o->nmode = in->nmode;
    for (int i = 0; i < in->nmode; i++) {
        const fit_pair_result *pr = &r->pair[i];
        fit_mode_out *mo = &o->mode[i];
        mo->f_hz = in->f_hz[i];
        mo->zeta = in->zeta[i];
        mo->paired = pr->accepted;
        mo->has_model = pr->model_mode >= 0;
        if (mo->has_model) {
            mo->model_index = pr->model_mode + 1;
            mo->f_model_hz = pr->f_model_hz, mo->zeta_model = pr->zeta_model;
            mo->f_err = pr->f_err_rel, mo->zeta_err = pr->zeta_err_rel;
            mo->mac = pr->mac, mo->wmac = pr->wmac;
        }
        if (pr->accepted) {
            sum_f += fabs(pr->f_err_rel), sum_z += fabs(pr->zeta_err_rel), sum_mac += pr->mac;
            npaired++;
        }
    }
    o->paired_modes = npaired;
    o->identified_modes = in->nmode;
    o->mean_abs_f_err = npaired ? sum_f / npaired : 0;
    o->mean_abs_zeta_err = npaired ? sum_z / npaired : 0;
    o->mean_mac = npaired ? sum_mac / npaired : 0;
    o->frf_error = r->frf_err;
    snprintf(o->frf_error_definition, sizeof o->frf_error_definition, "%s", FRF_ERROR_DEFINITION);
}

ema_status fit_result_make(const fit_calib_result *r, const fit_inputs *in, const mdl_model *m,
                           const fit_stage_params *sp, fit_result **out, ema_error *err)
{
    *out = NULL;
    if (mdl_nparam(m) > FIT_MAX_PARAMS || in->nmode > FIT_MAX_MODES)
        return ema_error_set(err, EMA_EARG, NULL, 0, "fit result: %d parameters, %d modes",
                             mdl_nparam(m), in->nmode);
    fit_result *o = calloc(1, sizeof *o);
    if (!o)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for fit.json");
    snprintf(o->specimen, sizeof o->specimen, "%s", in->specimen);
    snprintf(o->session_id, sizeof o->session_id, "%s", in->session_id);
    snprintf(o->model_name, sizeof o->model_name, "%s", MODEL_NAME);
    o->band_hz[0] = in->band_hz[0], o->band_hz[1] = in->band_hz[1];
    snprintf(o->wmac_weighting, sizeof o->wmac_weighting, "%s", WMAC_WEIGHTING);
    o->sigma_f_rel = sp->calib.sigma_f_rel, o->sigma_zeta_rel = sp->calib.sigma_zeta_rel;
    o->sigma_phi = sp->calib.sigma_phi, o->sigma_mass_rel = sp->calib.sigma_mass_rel;
    o->cost = r->cost, o->cost_freq = r->cost_freq, o->cost_damp = r->cost_damp;
    o->cost_shape = r->cost_shape, o->cost_frf = r->cost_frf, o->cost_mass = r->cost_mass;
    o->frf_weight = r->frf_weight;
    o->nres = r->nres;
    snprintf(o->method, sizeof o->method, "%s", METHOD);
    o->starts = r->lsq_first.n_starts, o->starts_failed = r->lsq_first.n_failed;
    o->starts_at_best = r->lsq_first.n_at_best, o->best_start = r->lsq_first.best_start + 1;
    o->iterations_last_run = r->lsq.iterations;
    o->evaluations = r->n_evals;
    o->jacobian_evaluations = r->n_jac;
    o->pairing_rounds = r->rounds;
    make_params(r, m, o);
    ema_status st = make_ident(r, m, o, err);
    make_modes(r, in, o);
    o->model_g = r->mass_model_kg * 1e3;
    o->mass_constrained = in->mass_kg > 0;
    o->session_g = in->mass_kg > 0 ? in->mass_kg * 1e3 : 0;
    if (st == EMA_OK)
        st = mdl_copy(m, &o->model, err);
    if (st != EMA_OK)
        fit_result_free(o);
    else
        *out = o;
    return st;
}

/* --- writing ------------------------------------------------------------ */

static json_t *params_json(const fit_result *r, ema_json_guard *g, int *bad)
{
    json_t *pars = json_array();
    for (int j = 0; j < r->nparam && pars; j++) {
        const fit_param_out *p = &r->param[j];
        json_t *o = json_object();
        if (!o) {
            *bad = 1;
            break;
        }
        ema_jput(o, "name", json_string(p->name), bad);
        ema_jput(o, "unit", json_string(p->unit), bad);
        ema_jput(o, "value", ema_jreal(g, p->name, p->value), bad);
        ema_jput(o, "fitted", json_boolean(p->fitted), bad);
        if (p->ci == 1)
            ema_jput(o, "ci95",
                     json_pack("[o,o]", ema_jreal(g, p->name, p->ci_lo),
                               ema_jreal(g, p->name, p->ci_hi)),
                     bad);
        else if (p->ci == 2)
            ema_jput(o, "ci95", json_string("unbounded"), bad);
        if (p->sd_kind)
            ema_jput(o, p->sd_kind == 1 ? "sd_ln" : "sd", ema_jreal(g, p->name, p->sd), bad);
        ema_jput(o, "bounds",
                 json_pack("[o,o]", ema_jreal(g, p->name, p->lo), ema_jreal(g, p->name, p->hi)),
                 bad);
        if (p->at_bound) {
            ema_jput(o, "at_bound", json_true(), bad);
            ema_jput(o, "bound", json_string(p->at_bound < 0 ? "lower" : "upper"), bad);
        }
        ema_jpush(pars, o, bad);
    }
    return pars;
}

static const char CALIB_FAILED[] = "the calibration ended with parameters on physical bounds "
                                   "that the data push against (material): a calibration "
                                   "failure, not a result";

const char *fit_bound_report_message(const fit_bound_report *b)
{
    return b->failed ? CALIB_FAILED : NULL;
}

json_t *fit_bound_report_json(const fit_bound_report *b, ema_json_guard *g)
{
    int bad = 0;
    json_t *cal = json_object(), *list = json_array();
    for (int j = 0; j < b->n && list; j++) {
        const fit_bound_entry *e = &b->p[j];
        ema_jpush(list,
                  json_pack("{s:s,s:s,s:o,s:[o,o],s:b,s:b}", "name", e->name, "bound",
                            e->side < 0 ? "lower" : "upper", "value",
                            ema_jreal(g, e->name, e->value), "bounds", ema_jreal(g, e->name, e->lo),
                            ema_jreal(g, e->name, e->hi), "neutral", e->neutral, "material",
                            e->material),
                  &bad);
    }
    if (!cal || !list) {
        json_decref(cal), json_decref(list);
        return NULL;
    }
    ema_jput(cal, "status", json_string(b->failed ? "on-bound" : "ok"), &bad);
    ema_jput(cal, "failed", json_boolean(b->failed), &bad);
    ema_jput(cal, "parameters_on_bound", list, &bad);
    ema_jput(cal, "retried_from_other_starts", json_boolean(b->retried), &bad);
    if (b->failed)
        ema_jput(cal, "message", json_string(fit_bound_report_message(b)), &bad);
    if (bad) {
        json_decref(cal);
        return NULL;
    }
    return cal;
}

static json_t *ident_json(const fit_result *r, ema_json_guard *g, int *bad)
{
    json_t *id = json_object();
    if (!id)
        return NULL;
    if (!r->ident_ok) {
        ema_jput(id, "status", json_string("singular"), bad);
        ema_jput(id, "message", json_string(r->ident_message), bad);
        ema_jput(id, "held_parameters", json_integer(r->held_parameters), bad);
        return id;
    }
    ema_jput(id, "status", json_string("ok"), bad);
    ema_jput(id, "covariance", json_string(r->covariance), bad);
    ema_jput(id, "t_quantile", ema_jreal(g, "t", r->t_quantile), bad);
    json_t *sv = json_array(), *weak = json_array(), *hc = json_array();
    for (int k = 0; k < r->nsv && sv; k++)
        ema_jpush(sv, ema_jreal(g, "singular value", r->sv[k]), bad);
    ema_jput(id, "singular_values", sv, bad);
    for (int k = 0; k < r->nweak && weak; k++) {
        const fit_weak_dir *d = &r->weak[k];
        json_t *who = json_array();
        for (int j = 0; j < d->nmember && who; j++)
            ema_jpush(who,
                      json_pack("{s:s,s:o}", "name", d->member[j].name, "weight",
                                ema_jreal(g, "weight", d->member[j].weight)),
                      bad);
        ema_jpush(weak,
                  json_pack("{s:o,s:b,s:o}", "singular_value_ratio",
                            ema_jreal(g, "ratio", d->sv_ratio), "identifiable", d->identifiable,
                            "parameters", who),
                  bad);
    }
    ema_jput(id, "weakest_directions", weak, bad);
    ema_jput(id, "unidentifiable_directions", json_integer(r->unidentifiable_directions), bad);
    for (int k = 0; k < r->ncorr && hc; k++)
        ema_jpush(hc,
                  json_pack("{s:s,s:s,s:o}", "a", r->corr[k].a, "b", r->corr[k].b, "rho",
                            ema_jreal(g, "rho", r->corr[k].rho)),
                  bad);
    ema_jput(id, "high_correlations", hc, bad);
    ema_jput(id, "held_parameters", json_integer(r->held_parameters), bad);
    return id;
}

static json_t *modes_json(const fit_result *r, ema_json_guard *g, int *bad)
{
    json_t *modes = json_array();
    for (int i = 0; i < r->nmode && modes; i++) {
        const fit_mode_out *m = &r->mode[i];
        json_t *o = json_object();
        if (!o) {
            *bad = 1;
            break;
        }
        ema_jput(o, "mode", json_integer(i + 1), bad);
        ema_jput(o, "identified",
                 json_pack("{s:o,s:o}", "frequency_hz", ema_jreal(g, "f", m->f_hz), "damping_ratio",
                           ema_jreal(g, "zeta", m->zeta)),
                 bad);
        ema_jput(o, "paired", json_boolean(m->paired), bad);
        if (m->has_model) {
            ema_jput(o, "model",
                     json_pack("{s:i,s:o,s:o}", "index", m->model_index, "frequency_hz",
                               ema_jreal(g, "f", m->f_model_hz), "damping_ratio",
                               ema_jreal(g, "zeta", m->zeta_model)),
                     bad);
            ema_jput(o, "frequency_error", ema_jreal(g, "df", m->f_err), bad);
            ema_jput(o, "damping_error", ema_jreal(g, "dz", m->zeta_err), bad);
            ema_jput(o, "mac", ema_jreal(g, "mac", m->mac), bad);
            ema_jput(o, "wmac", ema_jreal(g, "wmac", m->wmac), bad);
        }
        ema_jpush(modes, o, bad);
    }
    return modes;
}

/* The objective, the optimiser and the sigmas. */
static void settings_json(json_t *root, const fit_result *r, ema_json_guard *g, int *bad)
{
    ema_jput(root, "sigmas",
             json_pack("{s:o,s:o,s:o,s:o}", "frequency_rel", ema_jreal(g, "s", r->sigma_f_rel),
                       "damping_rel", ema_jreal(g, "s", r->sigma_zeta_rel), "shape",
                       ema_jreal(g, "s", r->sigma_phi), "mass_rel",
                       ema_jreal(g, "s", r->sigma_mass_rel)),
             bad);
    json_t *obj = json_object(), *opt = json_object();
    if (obj) {
        ema_jput(obj, "cost", ema_jreal(g, "cost", r->cost), bad);
        ema_jput(obj, "frequency", ema_jreal(g, "cost_freq", r->cost_freq), bad);
        ema_jput(obj, "damping", ema_jreal(g, "cost_damp", r->cost_damp), bad);
        ema_jput(obj, "shape", ema_jreal(g, "cost_shape", r->cost_shape), bad);
        ema_jput(obj, "frf", ema_jreal(g, "cost_frf", r->cost_frf), bad);
        ema_jput(obj, "mass", ema_jreal(g, "cost_mass", r->cost_mass), bad);
        ema_jput(obj, "frf_weight", ema_jreal(g, "frf_weight", r->frf_weight), bad);
        ema_jput(obj, "residuals", json_integer(r->nres), bad);
    }
    ema_jput(root, "objective", obj, bad);
    if (opt) {
        ema_jput(opt, "method", json_string(r->method), bad);
        ema_jput(opt, "starts", json_integer(r->starts), bad);
        ema_jput(opt, "starts_failed", json_integer(r->starts_failed), bad);
        ema_jput(opt, "starts_at_best", json_integer(r->starts_at_best), bad);
        ema_jput(opt, "best_start", json_integer(r->best_start), bad);
        ema_jput(opt, "iterations_last_run", json_integer(r->iterations_last_run), bad);
        ema_jput(opt, "evaluations", json_integer(r->evaluations), bad);
        ema_jput(opt, "jacobian_evaluations", json_integer(r->jacobian_evaluations), bad);
        ema_jput(opt, "jacobian",
                 json_string(r->jacobian_evaluations > 0 ? "exact" : "finite differences"), bad);
        ema_jput(opt, "pairing_rounds", json_integer(r->pairing_rounds), bad);
    }
    ema_jput(root, "optimizer", opt, bad);
}

json_t *fit_result_json(const fit_result *r, ema_json_guard *g)
{
    int bad = 0;
    json_t *root = json_object();
    if (!root)
        return NULL;
    ema_jput(root, "specimen", json_string(r->specimen), &bad);
    if (r->session_id[0])
        ema_jput(root, "session_id", json_string(r->session_id), &bad);
    ema_jput(root, "model_name", json_string(r->model_name), &bad);
    ema_jput(root, "band_hz",
             json_pack("[o,o]", ema_jreal(g, "band", r->band_hz[0]),
                       ema_jreal(g, "band", r->band_hz[1])),
             &bad);
    ema_jput(root, "wmac_weighting", json_string(r->wmac_weighting), &bad);
    settings_json(root, r, g, &bad);
    ema_jput(root, "parameters", params_json(r, g, &bad), &bad);
    ema_jput(root, "calibration", fit_bound_report_json(&r->calibration, g), &bad);
    ema_jput(root, "identifiability", ident_json(r, g, &bad), &bad);
    ema_jput(root, "modes", modes_json(r, g, &bad), &bad);
    json_t *errs = json_object(), *mass = json_object();
    if (errs) {
        ema_jput(errs, "paired_modes", json_integer(r->paired_modes), &bad);
        ema_jput(errs, "identified_modes", json_integer(r->identified_modes), &bad);
        ema_jput(errs, "mean_abs_frequency_error", ema_jreal(g, "mean df", r->mean_abs_f_err),
                 &bad);
        ema_jput(errs, "mean_abs_damping_error", ema_jreal(g, "mean dz", r->mean_abs_zeta_err),
                 &bad);
        ema_jput(errs, "mean_mac", ema_jreal(g, "mean mac", r->mean_mac), &bad);
        ema_jput(errs, "frf_error", ema_jreal(g, "frf error", r->frf_error), &bad);
        ema_jput(errs, "frf_error_definition", json_string(r->frf_error_definition), &bad);
    }
    ema_jput(root, "errors", errs, &bad);
    if (mass) {
        ema_jput(mass, "model_g", ema_jreal(g, "mass", r->model_g), &bad);
        if (r->mass_constrained)
            ema_jput(mass, "session_g", ema_jreal(g, "mass", r->session_g), &bad);
        ema_jput(mass, "constrained", json_boolean(r->mass_constrained), &bad);
    }
    ema_jput(root, "mass", mass, &bad);
    ema_jput(root, "model", mdl_to_json(r->model, g), &bad);
    if (bad) {
        json_decref(root);
        return NULL;
    }
    return root;
}

/* --- reading -------------------------------------------------------------- */

typedef ema_jin_ctx rd;

#define REAL(o, key, at, v) ema_jin_real(o, key, c->file, at, v, c->err)
#define INT(o, key, at, v) ema_jin_int(o, key, c->file, at, v, c->err)
#define BOOL(o, key, at, v) ema_jin_bool(o, key, c->file, at, v, c->err)
#define STR(o, key, at, buf) ema_jin_string(o, key, c->file, at, buf, sizeof buf, c->err)
#define OBJ(o, key, at, v) ema_jin_object(o, key, c->file, at, v, c->err)

/* Element i of array key of the object at `at` as an object, its path
 * into ai. */
#define ELEM(a, i, at, key, ai, o) ema_jin_item(a, i, c->file, at, key, ai, sizeof ai, o, c->err)

static ema_status read_param(const rd *c, const json_t *o, const char *ai, fit_param_out *p)
{
    EMA_TRY(STR(o, "name", ai, p->name));
    EMA_TRY(STR(o, "unit", ai, p->unit));
    EMA_TRY(REAL(o, "value", ai, &p->value));
    EMA_TRY(BOOL(o, "fitted", ai, &p->fitted));
    const json_t *ci = json_object_get(o, "ci95");
    if (json_is_string(ci)) {
        EMA_TRY(ema_jin_word(o, "ci95", c->file, ai, "unbounded", c->err));
        p->ci = 2;
    } else if (ci) {
        double v[2];
        EMA_TRY(ema_jin_pair(o, "ci95", c->file, ai, v, c->err));
        p->ci = 1, p->ci_lo = v[0], p->ci_hi = v[1];
    }
    int has_ln = json_object_get(o, "sd_ln") != NULL, has_sd = json_object_get(o, "sd") != NULL;
    if (has_ln && has_sd)
        return ema_jin_bad(c->file, ai, "sd", c->err, "both sd and sd_ln");
    if (has_ln || has_sd) {
        p->sd_kind = has_ln ? 1 : 2;
        EMA_TRY(REAL(o, has_ln ? "sd_ln" : "sd", ai, &p->sd));
    }
    double b[2];
    EMA_TRY(ema_jin_pair(o, "bounds", c->file, ai, b, c->err));
    p->lo = b[0], p->hi = b[1];
    if (!(p->lo <= p->hi))
        return ema_jin_bad(c->file, ai, "bounds", c->err, "[%g, %g] is not a range", b[0], b[1]);
    /* the calibration never leaves the physical bounds (a mass of 0, a
       stiffness of 1e300 is a lie); rounding in the last digits is not */
    double slack = 1e-9 * fmax(fabs(p->lo), fabs(p->hi));
    if (!(p->value >= p->lo - slack && p->value <= p->hi + slack))
        return ema_jin_bad(c->file, ai, "value", c->err, "%g is outside its bounds [%g, %g]",
                           p->value, p->lo, p->hi);
    if (json_object_get(o, "at_bound")) {
        int on = 0;
        EMA_TRY(BOOL(o, "at_bound", ai, &on));
        if (!on)
            return ema_jin_bad(c->file, ai, "at_bound", c->err, "false is written as absent");
        char side[16];
        EMA_TRY(STR(o, "bound", ai, side));
        if (strcmp(side, "lower") && strcmp(side, "upper"))
            return ema_jin_bad(c->file, ai, "bound", c->err, "\"%s\", expected lower or upper",
                               side);
        p->at_bound = side[0] == 'l' ? -1 : 1;
    } else if (json_object_get(o, "bound")) {
        return ema_jin_bad(c->file, ai, "bound", c->err, "given without at_bound");
    }
    if (!p->fitted && (p->ci || p->sd_kind || p->at_bound))
        return ema_jin_bad(c->file, ai, "fitted", c->err,
                           "false, yet an interval, sd or bound is given");
    return EMA_OK;
}

static ema_status read_weak(const rd *c, const json_t *o, const char *ai, fit_weak_dir *d)
{
    const json_t *who, *w;
    char aj[600];
    EMA_TRY(REAL(o, "singular_value_ratio", ai, &d->sv_ratio));
    EMA_TRY(BOOL(o, "identifiable", ai, &d->identifiable));
    EMA_TRY(
        ema_jin_array_max(o, "parameters", c->file, ai, FIT_MAX_PARAMS, &who, &d->nmember, c->err));
    for (int j = 0; j < d->nmember; j++) {
        EMA_TRY(ELEM(who, j, ai, "parameters", aj, &w));
        EMA_TRY(STR(w, "name", aj, d->member[j].name));
        EMA_TRY(REAL(w, "weight", aj, &d->member[j].weight));
    }
    return EMA_OK;
}

static ema_status read_ident(const rd *c, const json_t *root, fit_result *r)
{
    const json_t *id, *a, *o;
    const char *at = "identifiability";
    char status[32], ai[512];
    EMA_TRY(OBJ(root, "identifiability", "", &id));
    EMA_TRY(STR(id, "status", at, status));
    if (strcmp(status, "ok") && strcmp(status, "singular"))
        return ema_jin_bad(c->file, at, "status", c->err, "\"%s\", expected ok or singular",
                           status);
    r->ident_ok = !strcmp(status, "ok");
    if (!r->ident_ok) {
        EMA_TRY(STR(id, "message", at, r->ident_message));
        return INT(id, "held_parameters", at, &r->held_parameters);
    }
    EMA_TRY(STR(id, "covariance", at, r->covariance));
    EMA_TRY(REAL(id, "t_quantile", at, &r->t_quantile));
    EMA_TRY(
        ema_jin_array_max(id, "singular_values", c->file, at, FIT_MAX_PARAMS, &a, &r->nsv, c->err));
    for (int k = 0; k < r->nsv; k++)
        EMA_TRY(ema_jin_elem_real(a, (size_t)k, c->file, "identifiability.singular_values",
                                  &r->sv[k], c->err));
    EMA_TRY(ema_jin_array_max(id, "weakest_directions", c->file, at, FIT_NWEAK_MAX, &a, &r->nweak,
                              c->err));
    for (int k = 0; k < r->nweak; k++) {
        EMA_TRY(ELEM(a, k, at, "weakest_directions", ai, &o));
        EMA_TRY(read_weak(c, o, ai, &r->weak[k]));
    }
    EMA_TRY(INT(id, "unidentifiable_directions", at, &r->unidentifiable_directions));
    EMA_TRY(ema_jin_array_max(id, "high_correlations", c->file, at,
                              (size_t)FIT_MAX_PARAMS * FIT_MAX_PARAMS / 2, &a, &r->ncorr, c->err));
    if (!(r->corr = calloc((size_t)r->ncorr + 1, sizeof *r->corr)))
        return ema_error_set(c->err, EMA_ENOMEM, c->file, 0, "out of memory");
    for (int k = 0; k < r->ncorr; k++) {
        EMA_TRY(ELEM(a, k, at, "high_correlations", ai, &o));
        EMA_TRY(STR(o, "a", ai, r->corr[k].a));
        EMA_TRY(STR(o, "b", ai, r->corr[k].b));
        EMA_TRY(REAL(o, "rho", ai, &r->corr[k].rho));
    }
    return INT(id, "held_parameters", at, &r->held_parameters);
}

/* A MAC a little above 1 is rounding (modes.json's reader allows the same). */
#define MAC_SLACK 1e-9

/* The ranges modes.json's reader holds a mode to (identify/idf_modes.c):
 * a frequency above 0 Hz and a damping ratio in [0, 1]; a fit.json that
 * says otherwise lies, whatever its syntax. */
static ema_status mode_ranges(const rd *c, const char *at, double f_hz, double zeta)
{
    if (!(f_hz > 0))
        return ema_jin_bad(c->file, at, "frequency_hz", c->err, "%g Hz is not above 0", f_hz);
    if (!(zeta >= 0 && zeta <= 1))
        return ema_jin_bad(c->file, at, "damping_ratio", c->err, "%g is outside [0, 1]", zeta);
    return EMA_OK;
}

static ema_status read_mode(const rd *c, const json_t *o, const char *ai, int i, fit_mode_out *m)
{
    const json_t *id, *md;
    char sub[600];
    int n;
    EMA_TRY(INT(o, "mode", ai, &n));
    if (n != i + 1)
        return ema_jin_bad(c->file, ai, "mode", c->err, "%d, expected %d", n, i + 1);
    EMA_TRY(OBJ(o, "identified", ai, &id));
    ema_jin_path(sub, sizeof sub, ai, "identified", 0);
    EMA_TRY(REAL(id, "frequency_hz", sub, &m->f_hz));
    EMA_TRY(REAL(id, "damping_ratio", sub, &m->zeta));
    EMA_TRY(mode_ranges(c, sub, m->f_hz, m->zeta));
    EMA_TRY(BOOL(o, "paired", ai, &m->paired));
    m->has_model = json_object_get(o, "model") || json_object_get(o, "frequency_error") ||
                   json_object_get(o, "damping_error") || json_object_get(o, "mac") ||
                   json_object_get(o, "wmac");
    if (!m->has_model) /* all or none */
        return m->paired ? ema_jin_bad(c->file, ai, "paired", c->err, "true without a model mode")
                         : EMA_OK;
    EMA_TRY(OBJ(o, "model", ai, &md));
    ema_jin_path(sub, sizeof sub, ai, "model", 0);
    EMA_TRY(INT(md, "index", sub, &m->model_index));
    EMA_TRY(REAL(md, "frequency_hz", sub, &m->f_model_hz));
    EMA_TRY(REAL(md, "damping_ratio", sub, &m->zeta_model));
    EMA_TRY(mode_ranges(c, sub, m->f_model_hz, m->zeta_model));
    EMA_TRY(REAL(o, "frequency_error", ai, &m->f_err));
    EMA_TRY(REAL(o, "damping_error", ai, &m->zeta_err));
    EMA_TRY(REAL(o, "mac", ai, &m->mac));
    EMA_TRY(REAL(o, "wmac", ai, &m->wmac));
    if (!(m->mac >= 0 && m->mac <= 1 + MAC_SLACK))
        return ema_jin_bad(c->file, ai, "mac", c->err, "%g is outside [0, 1]", m->mac);
    if (!(m->wmac >= 0 && m->wmac <= 1 + MAC_SLACK))
        return ema_jin_bad(c->file, ai, "wmac", c->err, "%g is outside [0, 1]", m->wmac);
    return EMA_OK;
}

static ema_status read_head(const rd *c, const json_t *root, fit_result *r)
{
    const json_t *s, *o;
    EMA_TRY(STR(root, "specimen", "", r->specimen));
    EMA_TRY(ema_jin_session_id(root, c->file, r->session_id, c->err));
    EMA_TRY(STR(root, "model_name", "", r->model_name));
    EMA_TRY(ema_jin_pair(root, "band_hz", c->file, "", r->band_hz, c->err));
    EMA_TRY(STR(root, "wmac_weighting", "", r->wmac_weighting));
    EMA_TRY(OBJ(root, "sigmas", "", &s));
    EMA_TRY(REAL(s, "frequency_rel", "sigmas", &r->sigma_f_rel));
    EMA_TRY(REAL(s, "damping_rel", "sigmas", &r->sigma_zeta_rel));
    EMA_TRY(REAL(s, "shape", "sigmas", &r->sigma_phi));
    EMA_TRY(REAL(s, "mass_rel", "sigmas", &r->sigma_mass_rel));
    EMA_TRY(OBJ(root, "objective", "", &o));
    EMA_TRY(REAL(o, "cost", "objective", &r->cost));
    EMA_TRY(REAL(o, "frequency", "objective", &r->cost_freq));
    EMA_TRY(REAL(o, "damping", "objective", &r->cost_damp));
    EMA_TRY(REAL(o, "shape", "objective", &r->cost_shape));
    EMA_TRY(REAL(o, "frf", "objective", &r->cost_frf));
    EMA_TRY(REAL(o, "mass", "objective", &r->cost_mass));
    EMA_TRY(REAL(o, "frf_weight", "objective", &r->frf_weight));
    EMA_TRY(INT(o, "residuals", "objective", &r->nres));
    EMA_TRY(OBJ(root, "optimizer", "", &o));
    EMA_TRY(STR(o, "method", "optimizer", r->method));
    EMA_TRY(INT(o, "starts", "optimizer", &r->starts));
    EMA_TRY(INT(o, "starts_failed", "optimizer", &r->starts_failed));
    EMA_TRY(INT(o, "starts_at_best", "optimizer", &r->starts_at_best));
    EMA_TRY(INT(o, "best_start", "optimizer", &r->best_start));
    EMA_TRY(INT(o, "iterations_last_run", "optimizer", &r->iterations_last_run));
    int ev;
    EMA_TRY(INT(o, "evaluations", "optimizer", &ev));
    r->evaluations = ev;
    EMA_TRY(INT(o, "jacobian_evaluations", "optimizer", &ev));
    r->jacobian_evaluations = ev;
    EMA_TRY(ema_jin_word(o, "jacobian", c->file, "optimizer",
                         ev > 0 ? "exact" : "finite differences", c->err));
    return INT(o, "pairing_rounds", "optimizer", &r->pairing_rounds);
}

static ema_status read_tail(const rd *c, const json_t *root, fit_result *r)
{
    const json_t *e, *m, *mj;
    EMA_TRY(OBJ(root, "errors", "", &e));
    EMA_TRY(INT(e, "paired_modes", "errors", &r->paired_modes));
    EMA_TRY(INT(e, "identified_modes", "errors", &r->identified_modes));
    if (r->identified_modes != r->nmode)
        return ema_jin_bad(c->file, "errors", "identified_modes", c->err,
                           "%d, but %d modes are listed", r->identified_modes, r->nmode);
    EMA_TRY(REAL(e, "mean_abs_frequency_error", "errors", &r->mean_abs_f_err));
    EMA_TRY(REAL(e, "mean_abs_damping_error", "errors", &r->mean_abs_zeta_err));
    EMA_TRY(REAL(e, "mean_mac", "errors", &r->mean_mac));
    EMA_TRY(REAL(e, "frf_error", "errors", &r->frf_error));
    EMA_TRY(STR(e, "frf_error_definition", "errors", r->frf_error_definition));
    EMA_TRY(OBJ(root, "mass", "", &m));
    EMA_TRY(REAL(m, "model_g", "mass", &r->model_g));
    EMA_TRY(BOOL(m, "constrained", "mass", &r->mass_constrained));
    if (r->mass_constrained || json_object_get(m, "session_g"))
        EMA_TRY(REAL(m, "session_g", "mass", &r->session_g));
    if (!r->mass_constrained && json_object_get(m, "session_g"))
        return ema_jin_bad(c->file, "mass", "session_g", c->err, "given while not constrained");
    EMA_TRY(OBJ(root, "model", "", &mj));
    if (!(r->model = mdl_from_json(mj, c->file, c->err)))
        return c->err && c->err->code ? c->err->code : EMA_EFORMAT;
    if (mdl_nparam(r->model) != r->nparam)
        return ema_jin_bad(c->file, "", "parameters", c->err,
                           "%d listed, the model has %d", r->nparam, mdl_nparam(r->model));
    return EMA_OK;
}

ema_status fit_bound_report_read(const json_t *cal, const char *file, const char *at,
                                 fit_bound_report *b, ema_error *err)
{
    rd cc = {file, err}, *c = &cc;
    const json_t *a, *o;
    memset(b, 0, sizeof *b);
    EMA_TRY(BOOL(cal, "failed", at, &b->failed));
    EMA_TRY(ema_jin_word(cal, "status", file, at, b->failed ? "on-bound" : "ok", err));
    EMA_TRY(BOOL(cal, "retried_from_other_starts", at, &b->retried));
    if (b->failed)
        EMA_TRY(ema_jin_word(cal, "message", file, at, CALIB_FAILED, err));
    else if (json_object_get(cal, "message"))
        return ema_jin_bad(file, at, "message", err, "given while not failed");
    int material = 0;
    char ai[400];
    EMA_TRY(
        ema_jin_array_max(cal, "parameters_on_bound", file, at, FIT_MAX_PARAMS, &a, &b->n, err));
    for (int i = 0; i < b->n; i++) {
        fit_bound_entry *e = &b->p[i];
        EMA_TRY(ELEM(a, i, at, "parameters_on_bound", ai, &o));
        EMA_TRY(STR(o, "name", ai, e->name));
        char side[16];
        EMA_TRY(STR(o, "bound", ai, side));
        if (strcmp(side, "lower") && strcmp(side, "upper"))
            return ema_jin_bad(file, ai, "bound", err, "\"%s\", expected lower or upper", side);
        e->side = side[0] == 'l' ? -1 : 1;
        double v[2];
        EMA_TRY(REAL(o, "value", ai, &e->value));
        EMA_TRY(ema_jin_pair(o, "bounds", c->file, ai, v, c->err));
        e->lo = v[0], e->hi = v[1];
        EMA_TRY(BOOL(o, "neutral", ai, &e->neutral));
        EMA_TRY(BOOL(o, "material", ai, &e->material));
        if (e->neutral && e->material)
            return ema_jin_bad(file, ai, "material", err, "true on a neutral bound");
        material += e->material;
    }
    if ((material > 0) != (b->failed != 0))
        return ema_jin_bad(file, at, "failed", err, "%s with %d material bounds",
                           b->failed ? "true" : "false", material);
    return EMA_OK;
}

/* fit.json's "calibration": every parameter with at_bound listed once, in
 * order, with the same side, value and bounds. */
static ema_status read_calibration(const rd *c, const json_t *root, fit_result *r)
{
    const json_t *cal;
    fit_bound_report *b = &r->calibration;
    EMA_TRY(OBJ(root, "calibration", "", &cal));
    EMA_TRY(fit_bound_report_read(cal, c->file, "calibration", b, c->err));
    int i = 0;
    for (int j = 0; j < r->nparam; j++) {
        const fit_param_out *p = &r->param[j];
        if (!p->at_bound)
            continue;
        const fit_bound_entry *e = i < b->n ? &b->p[i] : NULL;
        if (!e || strcmp(e->name, p->name) || e->side != p->at_bound || e->value != p->value ||
            e->lo != p->lo || e->hi != p->hi)
            return ema_jin_bad(c->file, "calibration", "parameters_on_bound", c->err,
                               "entry %d does not match parameter %s at its bound", i + 1,
                               p->name);
        i++;
    }
    if (i != b->n)
        return ema_jin_bad(c->file, "calibration", "parameters_on_bound", c->err,
                           "%d listed, %d parameters are at a bound", b->n, i);
    return EMA_OK;
}

static ema_status read_root(const rd *c, const json_t *root, void *out)
{
    fit_result *r = out;
    const json_t *a, *o;
    char ai[64];
    EMA_TRY(read_head(c, root, r));
    EMA_TRY(
        ema_jin_array_max(root, "parameters", c->file, "", FIT_MAX_PARAMS, &a, &r->nparam, c->err));
    for (int j = 0; j < r->nparam; j++) {
        EMA_TRY(ELEM(a, j, "", "parameters", ai, &o));
        EMA_TRY(read_param(c, o, ai, &r->param[j]));
    }
    EMA_TRY(read_calibration(c, root, r));
    EMA_TRY(read_ident(c, root, r));
    for (int j = 0; j < r->nparam && r->ident_ok; j++)
        if (r->param[j].fitted && !r->param[j].ci) {
            snprintf(ai, sizeof ai, "parameters[%d]", j);
            return ema_jin_bad(c->file, ai, "ci95", c->err,
                               "missing for a fitted parameter with identifiability ok");
        }
    EMA_TRY(ema_jin_array_max(root, "modes", c->file, "", FIT_MAX_MODES, &a, &r->nmode, c->err));
    if (r->nmode == 0) /* the fit stage refuses to fit no mode */
        return ema_jin_bad(c->file, "", "modes", c->err, "empty: a fit is of at least one mode");
    for (int i = 0; i < r->nmode; i++) {
        EMA_TRY(ELEM(a, i, "", "modes", ai, &o));
        EMA_TRY(read_mode(c, o, ai, i, &r->mode[i]));
    }
    return read_tail(c, root, r);
}

static void release(void *r)
{
    fit_result_free(r);
}

ema_status fit_result_read(const char *path, fit_result **out, ema_error *err)
{
    static const ema_jin_reader reader = {sizeof(fit_result), read_root, release};
    void *r;
    ema_status st = ema_jin_read_file(path, &reader, &r, err);
    *out = r;
    return st;
}

/* --- Table 2 ------------------------------------------------------------- */

ema_status fit_result_table(const fit_result *r, char **out, ema_error *err)
{
    ema_text t = {0};
    ema_text_add(&t, "%-4s  %9s %9s %7s  %7s %7s %7s  %5s %5s\n", "mode", "f id Hz", "f mdl Hz",
                 "err", "z id", "z mdl", "err", "MAC", "WMAC");
    for (int i = 0; i < r->nmode; i++) {
        const fit_mode_out *m = &r->mode[i];
        if (m->has_model)
            ema_text_add(&t, "%-4d  %9.2f %9.2f %6.1f%%  %7.3f %7.3f %6.1f%%  %5.2f %5.2f%s\n",
                         i + 1, m->f_hz, m->f_model_hz, 100 * m->f_err, m->zeta, m->zeta_model,
                         100 * m->zeta_err, m->mac, m->wmac, m->paired ? "" : "  unpaired");
        else
            ema_text_add(&t, "%-4d  %9.2f %9s %7s  %7.3f %7s %7s  %5s %5s  unpaired\n", i + 1,
                         m->f_hz, "-", "-", m->zeta, "-", "-", "-", "-");
    }
    ema_text_add(&t,
                 "paired %d of %d; mean |f err| %.1f%%, mean |zeta err| %.1f%%, mean MAC %.2f, FRF "
                 "error %.3g\n",
                 r->paired_modes, r->identified_modes, 100 * r->mean_abs_f_err,
                 100 * r->mean_abs_zeta_err, r->mean_mac, r->frf_error);
    return ema_text_finish(&t, out, "the table", err);
}
