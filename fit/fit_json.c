/* fit_json.c - fit.json: the result of a calibration as plain structs
 * (fit_result_make), written (fit_result_json), read back with every key
 * checked (fit_result_read), and Table 2 (fit_result_table).
 *
 * Writer and reader sit side by side, one pair per part of the file;
 * test_fit_stage checks that write -> read -> write is byte-identical.
 */
#include "fit_stage.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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

/* Set key on o through ema_jset; a failed set (out of memory, a NULL value
 * from a failed builder) is remembered in *bad and the writer returns NULL. */
static void put(json_t *o, const char *key, json_t *v, int *bad)
{
    ema_json_guard g = {0};
    ema_jset(&g, o, key, v);
    if (g.unbuilt)
        *bad = 1;
}

static void push(json_t *a, json_t *v, int *bad)
{
    ema_json_guard g = {0};
    ema_jappend(&g, a, "array", v);
    if (g.unbuilt)
        *bad = 1;
}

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
        put(o, "name", json_string(p->name), bad);
        put(o, "unit", json_string(p->unit), bad);
        put(o, "value", ema_jreal(g, p->name, p->value), bad);
        put(o, "fitted", json_boolean(p->fitted), bad);
        if (p->ci == 1)
            put(o, "ci95",
                json_pack("[o,o]", ema_jreal(g, p->name, p->ci_lo), ema_jreal(g, p->name, p->ci_hi)),
                bad);
        else if (p->ci == 2)
            put(o, "ci95", json_string("unbounded"), bad);
        if (p->sd_kind)
            put(o, p->sd_kind == 1 ? "sd_ln" : "sd", ema_jreal(g, p->name, p->sd), bad);
        put(o, "bounds",
            json_pack("[o,o]", ema_jreal(g, p->name, p->lo), ema_jreal(g, p->name, p->hi)), bad);
        if (p->at_bound) {
            put(o, "at_bound", json_true(), bad);
            put(o, "bound", json_string(p->at_bound < 0 ? "lower" : "upper"), bad);
        }
        push(pars, o, bad);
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
        push(list,
             json_pack("{s:s,s:s,s:o,s:[o,o],s:b,s:b}", "name", e->name, "bound",
                       e->side < 0 ? "lower" : "upper", "value", ema_jreal(g, e->name, e->value),
                       "bounds", ema_jreal(g, e->name, e->lo), ema_jreal(g, e->name, e->hi),
                       "neutral", e->neutral, "material", e->material),
             &bad);
    }
    if (!cal || !list) {
        json_decref(cal), json_decref(list);
        return NULL;
    }
    put(cal, "status", json_string(b->failed ? "on-bound" : "ok"), &bad);
    put(cal, "failed", json_boolean(b->failed), &bad);
    put(cal, "parameters_on_bound", list, &bad);
    put(cal, "retried_from_other_starts", json_boolean(b->retried), &bad);
    if (b->failed)
        put(cal, "message", json_string(fit_bound_report_message(b)), &bad);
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
        put(id, "status", json_string("singular"), bad);
        put(id, "message", json_string(r->ident_message), bad);
        put(id, "held_parameters", json_integer(r->held_parameters), bad);
        return id;
    }
    put(id, "status", json_string("ok"), bad);
    put(id, "covariance", json_string(r->covariance), bad);
    put(id, "t_quantile", ema_jreal(g, "t", r->t_quantile), bad);
    json_t *sv = json_array(), *weak = json_array(), *hc = json_array();
    for (int k = 0; k < r->nsv && sv; k++)
        push(sv, ema_jreal(g, "singular value", r->sv[k]), bad);
    put(id, "singular_values", sv, bad);
    for (int k = 0; k < r->nweak && weak; k++) {
        const fit_weak_dir *d = &r->weak[k];
        json_t *who = json_array();
        for (int j = 0; j < d->nmember && who; j++)
            push(who, json_pack("{s:s,s:o}", "name", d->member[j].name, "weight",
                                ema_jreal(g, "weight", d->member[j].weight)),
                 bad);
        push(weak, json_pack("{s:o,s:b,s:o}", "singular_value_ratio",
                             ema_jreal(g, "ratio", d->sv_ratio), "identifiable", d->identifiable,
                             "parameters", who),
             bad);
    }
    put(id, "weakest_directions", weak, bad);
    put(id, "unidentifiable_directions", json_integer(r->unidentifiable_directions), bad);
    for (int k = 0; k < r->ncorr && hc; k++)
        push(hc, json_pack("{s:s,s:s,s:o}", "a", r->corr[k].a, "b", r->corr[k].b, "rho",
                           ema_jreal(g, "rho", r->corr[k].rho)),
             bad);
    put(id, "high_correlations", hc, bad);
    put(id, "held_parameters", json_integer(r->held_parameters), bad);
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
        put(o, "mode", json_integer(i + 1), bad);
        put(o, "identified",
            json_pack("{s:o,s:o}", "frequency_hz", ema_jreal(g, "f", m->f_hz), "damping_ratio",
                      ema_jreal(g, "zeta", m->zeta)),
            bad);
        put(o, "paired", json_boolean(m->paired), bad);
        if (m->has_model) {
            put(o, "model",
                json_pack("{s:i,s:o,s:o}", "index", m->model_index, "frequency_hz",
                          ema_jreal(g, "f", m->f_model_hz), "damping_ratio",
                          ema_jreal(g, "zeta", m->zeta_model)),
                bad);
            put(o, "frequency_error", ema_jreal(g, "df", m->f_err), bad);
            put(o, "damping_error", ema_jreal(g, "dz", m->zeta_err), bad);
            put(o, "mac", ema_jreal(g, "mac", m->mac), bad);
            put(o, "wmac", ema_jreal(g, "wmac", m->wmac), bad);
        }
        push(modes, o, bad);
    }
    return modes;
}

/* The objective, the optimiser and the sigmas. */
static void settings_json(json_t *root, const fit_result *r, ema_json_guard *g, int *bad)
{
    put(root, "sigmas",
        json_pack("{s:o,s:o,s:o,s:o}", "frequency_rel", ema_jreal(g, "s", r->sigma_f_rel),
                  "damping_rel", ema_jreal(g, "s", r->sigma_zeta_rel), "shape",
                  ema_jreal(g, "s", r->sigma_phi), "mass_rel", ema_jreal(g, "s", r->sigma_mass_rel)),
        bad);
    json_t *obj = json_object(), *opt = json_object();
    if (obj) {
        put(obj, "cost", ema_jreal(g, "cost", r->cost), bad);
        put(obj, "frequency", ema_jreal(g, "cost_freq", r->cost_freq), bad);
        put(obj, "damping", ema_jreal(g, "cost_damp", r->cost_damp), bad);
        put(obj, "shape", ema_jreal(g, "cost_shape", r->cost_shape), bad);
        put(obj, "frf", ema_jreal(g, "cost_frf", r->cost_frf), bad);
        put(obj, "mass", ema_jreal(g, "cost_mass", r->cost_mass), bad);
        put(obj, "frf_weight", ema_jreal(g, "frf_weight", r->frf_weight), bad);
        put(obj, "residuals", json_integer(r->nres), bad);
    }
    put(root, "objective", obj, bad);
    if (opt) {
        put(opt, "method", json_string(r->method), bad);
        put(opt, "starts", json_integer(r->starts), bad);
        put(opt, "starts_failed", json_integer(r->starts_failed), bad);
        put(opt, "starts_at_best", json_integer(r->starts_at_best), bad);
        put(opt, "best_start", json_integer(r->best_start), bad);
        put(opt, "iterations_last_run", json_integer(r->iterations_last_run), bad);
        put(opt, "evaluations", json_integer(r->evaluations), bad);
        put(opt, "jacobian_evaluations", json_integer(r->jacobian_evaluations), bad);
        put(opt, "jacobian",
            json_string(r->jacobian_evaluations > 0 ? "exact" : "finite differences"), bad);
        put(opt, "pairing_rounds", json_integer(r->pairing_rounds), bad);
    }
    put(root, "optimizer", opt, bad);
}

json_t *fit_result_json(const fit_result *r, ema_json_guard *g)
{
    int bad = 0;
    json_t *root = json_object();
    if (!root)
        return NULL;
    put(root, "specimen", json_string(r->specimen), &bad);
    put(root, "model_name", json_string(r->model_name), &bad);
    put(root, "band_hz",
        json_pack("[o,o]", ema_jreal(g, "band", r->band_hz[0]), ema_jreal(g, "band", r->band_hz[1])),
        &bad);
    put(root, "wmac_weighting", json_string(r->wmac_weighting), &bad);
    settings_json(root, r, g, &bad);
    put(root, "parameters", params_json(r, g, &bad), &bad);
    put(root, "calibration", fit_bound_report_json(&r->calibration, g), &bad);
    put(root, "identifiability", ident_json(r, g, &bad), &bad);
    put(root, "modes", modes_json(r, g, &bad), &bad);
    json_t *errs = json_object(), *mass = json_object();
    if (errs) {
        put(errs, "paired_modes", json_integer(r->paired_modes), &bad);
        put(errs, "identified_modes", json_integer(r->identified_modes), &bad);
        put(errs, "mean_abs_frequency_error", ema_jreal(g, "mean df", r->mean_abs_f_err), &bad);
        put(errs, "mean_abs_damping_error", ema_jreal(g, "mean dz", r->mean_abs_zeta_err), &bad);
        put(errs, "mean_mac", ema_jreal(g, "mean mac", r->mean_mac), &bad);
        put(errs, "frf_error", ema_jreal(g, "frf error", r->frf_error), &bad);
        put(errs, "frf_error_definition", json_string(r->frf_error_definition), &bad);
    }
    put(root, "errors", errs, &bad);
    if (mass) {
        put(mass, "model_g", ema_jreal(g, "mass", r->model_g), &bad);
        if (r->mass_constrained)
            put(mass, "session_g", ema_jreal(g, "mass", r->session_g), &bad);
        put(mass, "constrained", json_boolean(r->mass_constrained), &bad);
    }
    put(root, "mass", mass, &bad);
    put(root, "model", mdl_to_json(r->model, g), &bad);
    if (bad) {
        json_decref(root);
        return NULL;
    }
    return root;
}

/* --- reading -------------------------------------------------------------- */

typedef struct {
    const char *file;
    ema_error *err;
} rd;

#define TRY(x)                                                                              \
    do {                                                                                    \
        ema_status st_ = (x);                                                               \
        if (st_ != EMA_OK)                                                                  \
            return st_;                                                                     \
    } while (0)
#define REAL(o, key, at, v) ema_jin_real(o, key, c->file, at, v, c->err)
#define INT(o, key, at, v) ema_jin_int(o, key, c->file, at, v, c->err)
#define BOOL(o, key, at, v) ema_jin_bool(o, key, c->file, at, v, c->err)
#define STR(o, key, at, buf) ema_jin_string(o, key, c->file, at, buf, sizeof buf, c->err)
#define OBJ(o, key, at, v) ema_jin_object(o, key, c->file, at, v, c->err)

/* Element i of array `key` of the object at `at`, as an object; its path
 * goes into ai. */
static ema_status elem(const rd *c, const json_t *a, int i, const char *at, const char *key,
                       char *ai, size_t n, const json_t **o)
{
    char ap[400];
    ema_jin_path(ap, sizeof ap, at, key, 0);
    ema_jin_path(ai, n, ap, NULL, i);
    return ema_jin_elem_object(a, (size_t)i, c->file, ap, o, c->err);
}

/* A [a, b] pair of numbers. */
static ema_status read_pair(const rd *c, const json_t *o, const char *key, const char *at,
                            double v[2])
{
    const json_t *a;
    size_t n;
    char ap[512];
    TRY(ema_jin_array(o, key, c->file, at, &a, &n, c->err));
    if (n != 2)
        return ema_jin_bad(c->file, at, key, c->err, "%zu elements, expected 2", n);
    ema_jin_path(ap, sizeof ap, at, key, 0);
    TRY(ema_jin_elem_real(a, 0, c->file, ap, &v[0], c->err));
    return ema_jin_elem_real(a, 1, c->file, ap, &v[1], c->err);
}

static ema_status read_param(const rd *c, const json_t *o, const char *ai, fit_param_out *p)
{
    TRY(STR(o, "name", ai, p->name));
    TRY(STR(o, "unit", ai, p->unit));
    TRY(REAL(o, "value", ai, &p->value));
    TRY(BOOL(o, "fitted", ai, &p->fitted));
    const json_t *ci = json_object_get(o, "ci95");
    if (json_is_string(ci)) {
        TRY(ema_jin_word(o, "ci95", c->file, ai, "unbounded", c->err));
        p->ci = 2;
    } else if (ci) {
        double v[2];
        TRY(read_pair(c, o, "ci95", ai, v));
        p->ci = 1, p->ci_lo = v[0], p->ci_hi = v[1];
    }
    int has_ln = json_object_get(o, "sd_ln") != NULL, has_sd = json_object_get(o, "sd") != NULL;
    if (has_ln && has_sd)
        return ema_jin_bad(c->file, ai, "sd", c->err, "both sd and sd_ln");
    if (has_ln || has_sd) {
        p->sd_kind = has_ln ? 1 : 2;
        TRY(REAL(o, has_ln ? "sd_ln" : "sd", ai, &p->sd));
    }
    double b[2];
    TRY(read_pair(c, o, "bounds", ai, b));
    p->lo = b[0], p->hi = b[1];
    if (!(p->lo <= p->hi))
        return ema_jin_bad(c->file, ai, "bounds", c->err, "[%g, %g] is not a range", b[0], b[1]);
    if (json_object_get(o, "at_bound")) {
        int on = 0;
        TRY(BOOL(o, "at_bound", ai, &on));
        if (!on)
            return ema_jin_bad(c->file, ai, "at_bound", c->err, "false is written as absent");
        char side[16];
        TRY(STR(o, "bound", ai, side));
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
    TRY(REAL(o, "singular_value_ratio", ai, &d->sv_ratio));
    TRY(BOOL(o, "identifiable", ai, &d->identifiable));
    TRY(ema_jin_array_max(o, "parameters", c->file, ai, FIT_MAX_PARAMS, &who, &d->nmember,
                          c->err));
    for (int j = 0; j < d->nmember; j++) {
        TRY(elem(c, who, j, ai, "parameters", aj, sizeof aj, &w));
        TRY(STR(w, "name", aj, d->member[j].name));
        TRY(REAL(w, "weight", aj, &d->member[j].weight));
    }
    return EMA_OK;
}

static ema_status read_ident(const rd *c, const json_t *root, fit_result *r)
{
    const json_t *id, *a, *o;
    const char *at = "identifiability";
    char status[32], ai[512];
    TRY(OBJ(root, "identifiability", "", &id));
    TRY(STR(id, "status", at, status));
    if (strcmp(status, "ok") && strcmp(status, "singular"))
        return ema_jin_bad(c->file, at, "status", c->err, "\"%s\", expected ok or singular",
                           status);
    r->ident_ok = !strcmp(status, "ok");
    if (!r->ident_ok) {
        TRY(STR(id, "message", at, r->ident_message));
        return INT(id, "held_parameters", at, &r->held_parameters);
    }
    TRY(STR(id, "covariance", at, r->covariance));
    TRY(REAL(id, "t_quantile", at, &r->t_quantile));
    TRY(ema_jin_array_max(id, "singular_values", c->file, at, FIT_MAX_PARAMS, &a, &r->nsv,
                          c->err));
    for (int k = 0; k < r->nsv; k++)
        TRY(ema_jin_elem_real(a, (size_t)k, c->file, "identifiability.singular_values",
                              &r->sv[k], c->err));
    TRY(ema_jin_array_max(id, "weakest_directions", c->file, at, FIT_NWEAK_MAX, &a, &r->nweak,
                          c->err));
    for (int k = 0; k < r->nweak; k++) {
        TRY(elem(c, a, k, at, "weakest_directions", ai, sizeof ai, &o));
        TRY(read_weak(c, o, ai, &r->weak[k]));
    }
    TRY(INT(id, "unidentifiable_directions", at, &r->unidentifiable_directions));
    TRY(ema_jin_array_max(id, "high_correlations", c->file, at,
                          (size_t)FIT_MAX_PARAMS * FIT_MAX_PARAMS / 2, &a, &r->ncorr, c->err));
    if (!(r->corr = calloc((size_t)r->ncorr + 1, sizeof *r->corr)))
        return ema_error_set(c->err, EMA_ENOMEM, c->file, 0, "out of memory");
    for (int k = 0; k < r->ncorr; k++) {
        TRY(elem(c, a, k, at, "high_correlations", ai, sizeof ai, &o));
        TRY(STR(o, "a", ai, r->corr[k].a));
        TRY(STR(o, "b", ai, r->corr[k].b));
        TRY(REAL(o, "rho", ai, &r->corr[k].rho));
    }
    return INT(id, "held_parameters", at, &r->held_parameters);
}

static ema_status read_mode(const rd *c, const json_t *o, const char *ai, int i, fit_mode_out *m)
{
    const json_t *id, *md;
    char sub[600];
    int n;
    TRY(INT(o, "mode", ai, &n));
    if (n != i + 1)
        return ema_jin_bad(c->file, ai, "mode", c->err, "%d, expected %d", n, i + 1);
    TRY(OBJ(o, "identified", ai, &id));
    ema_jin_path(sub, sizeof sub, ai, "identified", 0);
    TRY(REAL(id, "frequency_hz", sub, &m->f_hz));
    TRY(REAL(id, "damping_ratio", sub, &m->zeta));
    TRY(BOOL(o, "paired", ai, &m->paired));
    m->has_model = json_object_get(o, "model") || json_object_get(o, "frequency_error") ||
                   json_object_get(o, "damping_error") || json_object_get(o, "mac") ||
                   json_object_get(o, "wmac");
    if (!m->has_model) /* all or none */
        return m->paired ? ema_jin_bad(c->file, ai, "paired", c->err, "true without a model mode")
                         : EMA_OK;
    TRY(OBJ(o, "model", ai, &md));
    ema_jin_path(sub, sizeof sub, ai, "model", 0);
    TRY(INT(md, "index", sub, &m->model_index));
    TRY(REAL(md, "frequency_hz", sub, &m->f_model_hz));
    TRY(REAL(md, "damping_ratio", sub, &m->zeta_model));
    TRY(REAL(o, "frequency_error", ai, &m->f_err));
    TRY(REAL(o, "damping_error", ai, &m->zeta_err));
    TRY(REAL(o, "mac", ai, &m->mac));
    return REAL(o, "wmac", ai, &m->wmac);
}

static ema_status read_head(const rd *c, const json_t *root, fit_result *r)
{
    const json_t *s, *o;
    TRY(STR(root, "specimen", "", r->specimen));
    TRY(STR(root, "model_name", "", r->model_name));
    TRY(read_pair(c, root, "band_hz", "", r->band_hz));
    TRY(STR(root, "wmac_weighting", "", r->wmac_weighting));
    TRY(OBJ(root, "sigmas", "", &s));
    TRY(REAL(s, "frequency_rel", "sigmas", &r->sigma_f_rel));
    TRY(REAL(s, "damping_rel", "sigmas", &r->sigma_zeta_rel));
    TRY(REAL(s, "shape", "sigmas", &r->sigma_phi));
    TRY(REAL(s, "mass_rel", "sigmas", &r->sigma_mass_rel));
    TRY(OBJ(root, "objective", "", &o));
    TRY(REAL(o, "cost", "objective", &r->cost));
    TRY(REAL(o, "frequency", "objective", &r->cost_freq));
    TRY(REAL(o, "damping", "objective", &r->cost_damp));
    TRY(REAL(o, "shape", "objective", &r->cost_shape));
    TRY(REAL(o, "frf", "objective", &r->cost_frf));
    TRY(REAL(o, "mass", "objective", &r->cost_mass));
    TRY(REAL(o, "frf_weight", "objective", &r->frf_weight));
    TRY(INT(o, "residuals", "objective", &r->nres));
    TRY(OBJ(root, "optimizer", "", &o));
    TRY(STR(o, "method", "optimizer", r->method));
    TRY(INT(o, "starts", "optimizer", &r->starts));
    TRY(INT(o, "starts_failed", "optimizer", &r->starts_failed));
    TRY(INT(o, "starts_at_best", "optimizer", &r->starts_at_best));
    TRY(INT(o, "best_start", "optimizer", &r->best_start));
    TRY(INT(o, "iterations_last_run", "optimizer", &r->iterations_last_run));
    int ev;
    TRY(INT(o, "evaluations", "optimizer", &ev));
    r->evaluations = ev;
    TRY(INT(o, "jacobian_evaluations", "optimizer", &ev));
    r->jacobian_evaluations = ev;
    TRY(ema_jin_word(o, "jacobian", c->file, "optimizer",
                     ev > 0 ? "exact" : "finite differences", c->err));
    return INT(o, "pairing_rounds", "optimizer", &r->pairing_rounds);
}

static ema_status read_tail(const rd *c, const json_t *root, fit_result *r)
{
    const json_t *e, *m, *mj;
    TRY(OBJ(root, "errors", "", &e));
    TRY(INT(e, "paired_modes", "errors", &r->paired_modes));
    TRY(INT(e, "identified_modes", "errors", &r->identified_modes));
    if (r->identified_modes != r->nmode)
        return ema_jin_bad(c->file, "errors", "identified_modes", c->err,
                           "%d, but %d modes are listed", r->identified_modes, r->nmode);
    TRY(REAL(e, "mean_abs_frequency_error", "errors", &r->mean_abs_f_err));
    TRY(REAL(e, "mean_abs_damping_error", "errors", &r->mean_abs_zeta_err));
    TRY(REAL(e, "mean_mac", "errors", &r->mean_mac));
    TRY(REAL(e, "frf_error", "errors", &r->frf_error));
    TRY(STR(e, "frf_error_definition", "errors", r->frf_error_definition));
    TRY(OBJ(root, "mass", "", &m));
    TRY(REAL(m, "model_g", "mass", &r->model_g));
    TRY(BOOL(m, "constrained", "mass", &r->mass_constrained));
    if (r->mass_constrained || json_object_get(m, "session_g"))
        TRY(REAL(m, "session_g", "mass", &r->session_g));
    if (!r->mass_constrained && json_object_get(m, "session_g"))
        return ema_jin_bad(c->file, "mass", "session_g", c->err, "given while not constrained");
    TRY(OBJ(root, "model", "", &mj));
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
    TRY(BOOL(cal, "failed", at, &b->failed));
    TRY(ema_jin_word(cal, "status", file, at, b->failed ? "on-bound" : "ok", err));
    TRY(BOOL(cal, "retried_from_other_starts", at, &b->retried));
    if (b->failed)
        TRY(ema_jin_word(cal, "message", file, at, CALIB_FAILED, err));
    else if (json_object_get(cal, "message"))
        return ema_jin_bad(file, at, "message", err, "given while not failed");
    int material = 0;
    char ai[400];
    TRY(ema_jin_array_max(cal, "parameters_on_bound", file, at, FIT_MAX_PARAMS, &a, &b->n, err));
    for (int i = 0; i < b->n; i++) {
        fit_bound_entry *e = &b->p[i];
        TRY(elem(c, a, i, at, "parameters_on_bound", ai, sizeof ai, &o));
        TRY(STR(o, "name", ai, e->name));
        char side[16];
        TRY(STR(o, "bound", ai, side));
        if (strcmp(side, "lower") && strcmp(side, "upper"))
            return ema_jin_bad(file, ai, "bound", err, "\"%s\", expected lower or upper", side);
        e->side = side[0] == 'l' ? -1 : 1;
        double v[2];
        TRY(REAL(o, "value", ai, &e->value));
        TRY(read_pair(c, o, "bounds", ai, v));
        e->lo = v[0], e->hi = v[1];
        TRY(BOOL(o, "neutral", ai, &e->neutral));
        TRY(BOOL(o, "material", ai, &e->material));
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
    TRY(OBJ(root, "calibration", "", &cal));
    TRY(fit_bound_report_read(cal, c->file, "calibration", b, c->err));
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

static ema_status read_root(const rd *c, const json_t *root, fit_result *r)
{
    const json_t *a, *o;
    char ai[64];
    TRY(read_head(c, root, r));
    TRY(ema_jin_array_max(root, "parameters", c->file, "", FIT_MAX_PARAMS, &a, &r->nparam,
                          c->err));
    for (int j = 0; j < r->nparam; j++) {
        TRY(elem(c, a, j, "", "parameters", ai, sizeof ai, &o));
        TRY(read_param(c, o, ai, &r->param[j]));
    }
    TRY(read_calibration(c, root, r));
    TRY(read_ident(c, root, r));
    for (int j = 0; j < r->nparam && r->ident_ok; j++)
        if (r->param[j].fitted && !r->param[j].ci) {
            snprintf(ai, sizeof ai, "parameters[%d]", j);
            return ema_jin_bad(c->file, ai, "ci95", c->err,
                               "missing for a fitted parameter with identifiability ok");
        }
    TRY(ema_jin_array_max(root, "modes", c->file, "", FIT_MAX_MODES, &a, &r->nmode, c->err));
    for (int i = 0; i < r->nmode; i++) {
        TRY(elem(c, a, i, "", "modes", ai, sizeof ai, &o));
        TRY(read_mode(c, o, ai, i, &r->mode[i]));
    }
    return read_tail(c, root, r);
}

ema_status fit_result_read(const char *path, fit_result **out, ema_error *err)
{
    *out = NULL;
    json_t *root = ema_json_read(path, err);
    if (!root)
        return err && err->code ? err->code : EMA_EIO;
    fit_result *r = calloc(1, sizeof *r);
    ema_status st;
    if (!r) {
        st = ema_error_set(err, EMA_ENOMEM, path, 0, "out of memory");
    } else {
        rd c = {path, err};
        st = json_is_object(root) ? read_root(&c, root, r)
                                  : ema_error_set(err, EMA_EFORMAT, path, 0, "not a JSON object");
    }
    json_decref(root);
    if (st != EMA_OK)
        fit_result_free(r);
    else
        *out = r;
    return st;
}

/* --- Table 2 ------------------------------------------------------------- */

/* A growing text; oom once any append failed. */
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
    if (need < 0 || t->oom) {
        t->oom = 1;
        return;
    }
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

ema_status fit_result_table(const fit_result *r, char **out, ema_error *err)
{
    text t = {0};
    add(&t, "%-4s  %9s %9s %7s  %7s %7s %7s  %5s %5s\n", "mode", "f id Hz", "f mdl Hz", "err",
        "z id", "z mdl", "err", "MAC", "WMAC");
    for (int i = 0; i < r->nmode; i++) {
        const fit_mode_out *m = &r->mode[i];
        if (m->has_model)
            add(&t, "%-4d  %9.2f %9.2f %6.1f%%  %7.3f %7.3f %6.1f%%  %5.2f %5.2f%s\n", i + 1,
                m->f_hz, m->f_model_hz, 100 * m->f_err, m->zeta, m->zeta_model,
                100 * m->zeta_err, m->mac, m->wmac, m->paired ? "" : "  unpaired");
        else
            add(&t, "%-4d  %9.2f %9s %7s  %7.3f %7s %7s  %5s %5s  unpaired\n", i + 1, m->f_hz,
                "-", "-", m->zeta, "-", "-", "-", "-");
    }
    add(&t, "paired %d of %d; mean |f err| %.1f%%, mean |zeta err| %.1f%%, mean MAC %.2f, FRF "
            "error %.3g\n",
        r->paired_modes, r->identified_modes, 100 * r->mean_abs_f_err,
        100 * r->mean_abs_zeta_err, r->mean_mac, r->frf_error);
    if (t.oom) {
        free(t.s);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for the table");
    }
    *out = t.s;
    return EMA_OK;
}
