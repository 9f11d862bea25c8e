/* diag_json.c - diagnosis.json: writing a diag_result, reading it back
 * with every key checked, and the stdout table.
 *
 * The writer and the reader are kept side by side, one pair of functions
 * per part of the file, so a key added to one is seen missing from the
 * other; test_diag_json checks that write -> read -> write is
 * byte-identical.
 */
#include "diag_json_impl.h"
#include "fit_stage.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ema_text.h"
#include "json_in.h"
#include "model_json.h"

/* The texts of the DIAG_FAIL_* bits, in bit order. */
static const char *const fail_text[4] = {
    "no model mode with MAC >= 0.8", "frequency off by more than 2 %",
    "damping off by more than 20 %", "shape MAC below 0.9"};

static const char HELDOUT_TEXT[] =
    "last accepted repeat of every point with >= 2; training = mean of the other repeats";

/* What located_residual names: the only kind so far. */
static const char LOCATED_KIND[] = "one-leg contact";

static const char NULL_METHOD[] =
    "parametric bootstrap from the calibrated baseline with the measured repeat noise, refits "
    "linearised at the optima (docs/diagnosis.md)";

/* --- writing --------------------------------------------------------- */

json_t *diag_errors_to_json(const diag_errors *e, ema_json_guard *g, int *bad)
{
    json_t *o = json_object(), *modes = json_array();
    if (!o || !modes) {
        json_decref(o), json_decref(modes);
        *bad = 1;
        return NULL;
    }
    for (int i = 0; i < e->nmode; i++) {
        const diag_mode_error *m = &e->mode[i];
        json_t *mo = json_object();
        if (!mo) {
            *bad = 1;
            break;
        }
        ema_jput(mo, "mode", json_integer(i + 1), bad);
        ema_jput(mo, "frequency_hz", ema_jreal(g, "f", m->f_hz), bad);
        ema_jput(mo, "paired", json_boolean(m->paired), bad);
        if (m->has_model) {
            ema_jput(mo, "model_frequency_hz", ema_jreal(g, "f", m->f_model_hz), bad);
            ema_jput(mo, "model_damping_ratio", ema_jreal(g, "z", m->zeta_model), bad);
            ema_jput(mo, "frequency_error", ema_jreal(g, "df", m->f_err), bad);
            ema_jput(mo, "damping_error", ema_jreal(g, "dz", m->zeta_err), bad);
            ema_jput(mo, "mac", ema_jreal(g, "mac", m->mac), bad);
        }
        ema_jpush(modes, mo, bad);
    }
    ema_jput(o, "modes", modes, bad);
    ema_jput(o, "paired_modes", json_integer(e->paired_modes), bad);
    ema_jput(o, "mean_abs_frequency_error", ema_jreal(g, "df", e->mean_abs_f_err), bad);
    ema_jput(o, "mean_abs_damping_error", ema_jreal(g, "dz", e->mean_abs_zeta_err), bad);
    ema_jput(o, "mean_mac", ema_jreal(g, "mac", e->mean_mac), bad);
    ema_jput(o, "frf_error_heldout", ema_jreal(g, "E", e->E_heldout), bad);
    ema_jput(o, "frf_error_train", ema_jreal(g, "E", e->E_train), bad);
    ema_jput(o, "frf_heldout_over_noise", ema_jreal(g, "E", e->E_over_noise), bad);
    ema_jput(o, "parameters", json_integer(e->parameters), bad);
    ema_jput(o, "fitted_parameters", json_integer(e->fitted_parameters), bad);
    return o;
}

json_t *diag_gain_to_json(const diag_gain *gn, ema_json_guard *g, int *bad)
{
    json_t *o = json_object(), *modes = json_array();
    if (!o || !modes) {
        json_decref(o), json_decref(modes);
        *bad = 1;
        return NULL;
    }
    ema_jput(o, "frf_error_heldout_reduction", ema_jreal(g, "gain", gn->frf_reduction), bad);
    ema_jput(o, "excess_error_explained", ema_jreal(g, "gain", gn->explained), bad);
    ema_jput(o, "z", ema_jreal(g, "z", gn->z), bad);
    for (int k = 0; k < gn->nmode; k++)
        ema_jpush(modes,
                  json_pack("{s:i,s:o,s:o,s:o}", "mode", gn->mode[k] + 1,
                            "frequency_error_reduction", ema_jreal(g, "df", gn->df[k]),
                            "damping_error_reduction", ema_jreal(g, "dz", gn->dz[k]), "mac_gain",
                            ema_jreal(g, "dm", gn->dmac[k])),
                  bad);
    ema_jput(o, "modes", modes, bad);
    ema_jput(o, "mean_frequency_error_reduction", ema_jreal(g, "df", gn->mean_df), bad);
    ema_jput(o, "mean_damping_error_reduction", ema_jreal(g, "dz", gn->mean_dz), bad);
    ema_jput(o, "mean_mac_gain", ema_jreal(g, "dm", gn->mean_dmac), bad);
    return o;
}

static json_t *candidate_json(const diag_result *r, int ci, ema_json_guard *g, int *bad)
{
    const diag_cand_result *c = &r->cand[ci];
    json_t *o = json_object();
    if (!o) {
        *bad = 1;
        return NULL;
    }
    ema_jput(o, "cause", json_string(diag_candidate_name((diag_candidate)ci)), bad);
    if (!c->ok) {
        ema_jput(o, "status", json_string("failed"), bad);
        ema_jput(o, "message", json_string(c->message), bad);
        return o;
    }
    ema_jput(o, "status", json_string("ok"), bad);
    ema_jput(o, "calibration_failed", json_boolean(c->calibration_failed), bad);
    ema_jput(o, "calibration", fit_bound_report_json(&c->calibration, g), bad);
    ema_jput(o, "excluded", json_string(c->excluded), bad);
    ema_jput(o, "statistic", json_string("held-out FRF error"), bad);
    ema_jput(o, "frf_error_heldout", ema_jreal(g, "E", c->E_heldout), bad);
    ema_jput(o, "frf_heldout_over_noise", ema_jreal(g, "E", c->E_over_noise), bad);
    ema_jput(o, "excess_error_explained", ema_jreal(g, "x", c->explained), bad);
    ema_jput(o, "z", ema_jreal(g, "z", c->z), bad);
    ema_jput(o, "gain_heldout", ema_jreal(g, "G", c->gain_heldout), bad);
    ema_jput(o, "p_value", ema_jreal(g, "p", c->p_value), bad);
    ema_jput(o, "null_quantile", ema_jreal(g, "q", c->null_quantile), bad);
    ema_jput(o, "null_quantile_level", ema_jreal(g, "q", 1 - r->alpha / DIAG_NCANDIDATES), bad);
    ema_jput(o, "null_mean_gain", ema_jreal(g, "m", c->null_mean_gain), bad);
    ema_jput(o, "significant", json_boolean(c->p_value <= r->alpha / DIAG_NCANDIDATES), bad);
    ema_jput(o, "extra_parameters", json_integer(c->extra_parameters), bad);
    ema_jput(o, "errors", diag_errors_to_json(&c->errors, g, bad), bad);
    ema_jput(o, "gain", diag_gain_to_json(&c->gain, g, bad), bad);
    return o;
}

json_t *diag_failures_to_json(const diag_failures *f, ema_json_guard *g, int *bad)
{
    json_t *o = json_object(), *modes = json_array(), *groups = json_array(),
           *cells = json_array();
    if (!o || !modes || !groups || !cells) {
        json_decref(o), json_decref(modes), json_decref(groups), json_decref(cells);
        *bad = 1;
        return NULL;
    }
    for (int i = 0; i < f->nmode; i++) {
        const diag_mode_failure *m = &f->mode[i];
        json_t *why = json_array();
        for (int b = 0; b < 4 && why; b++)
            if (m->fails & (1u << b))
                ema_jpush(why, json_string(fail_text[b]), bad);
        ema_jpush(modes,
                  json_pack("{s:i,s:o,s:b,s:o,s:o,s:o,s:o}", "mode", i + 1, "frequency_hz",
                            ema_jreal(g, "f", m->f_hz), "paired", m->paired, "frequency_error",
                            ema_jreal(g, "df", m->f_err), "damping_error",
                            ema_jreal(g, "dz", m->zeta_err), "mac", ema_jreal(g, "mac", m->mac),
                            "fails", why),
                  bad);
    }
    ema_jput(o, "modes", modes, bad);
    for (int i = 0; i < f->ngroup; i++) {
        const diag_group *gr = &f->group[i];
        json_t *go = json_pack("{s:s,s:i,s:o}", "group", gr->name, "points", gr->points,
                               "heldout_error_over_noise", ema_jreal(g, "ratio", gr->ratio));
        if (go && gr->nalong) {
            json_t *along = json_array();
            for (int k = 0; k < gr->nalong && along; k++)
                ema_jpush(along, ema_jreal(g, "ratio", gr->along[k]), bad);
            ema_jput(go, "distal_to_proximal_over_noise", along, bad);
        }
        ema_jpush(groups, go, bad);
    }
    ema_jput(o, "groups", groups, bad);
    if (f->has_contact) {
        json_t *cs = json_array();
        for (int l = 0; l < MDL_NLEG && cs; l++) {
            char leg[2] = {(char)('A' + l), 0};
            ema_jpush(cs,
                      json_pack("{s:s,s:o,s:o}", "leg", leg, "misfit_share",
                                ema_jreal(g, "share", f->contact_share[l]), "spring_factor",
                                ema_jreal(g, "factor", f->contact_factor[l])),
                      bad);
        }
        ema_jput(o, "one_leg_contact", cs, bad);
    } else {
        ema_jput(o, "one_leg_contact", json_null(), bad);
    }
    for (int i = 0; i < f->ncell; i++) {
        const diag_cell *c = &f->cell[i];
        ema_jpush(cells,
                  json_pack("{s:s,s:[o,o],s:o}", "group", c->group, "band_hz",
                            ema_jreal(g, "f", c->lo_hz), ema_jreal(g, "f", c->hi_hz),
                            "heldout_error_over_noise", ema_jreal(g, "ratio", c->ratio)),
                  bad);
    }
    ema_jput(o, "frequency_ranges_beyond_twice_noise", cells, bad);
    return o;
}

static json_t *patterns_json(const diag_patterns *p, ema_json_guard *g, int *bad)
{
    json_t *o = json_object(), *modes = json_array(), *legs = json_object();
    if (!o || !modes || !legs) {
        json_decref(o), json_decref(modes), json_decref(legs);
        *bad = 1;
        return NULL;
    }
    for (int i = 0; i < p->nmode; i++) {
        const diag_shape_pattern *s = &p->mode[i];
        json_t *mo = json_object();
        if (!mo) {
            *bad = 1;
            break;
        }
        ema_jput(mo, "mode", json_integer(i + 1), bad);
        ema_jput(mo, "frequency_hz", ema_jreal(g, "f", s->f_hz), bad);
        if (s->has_body) {
            ema_jput(mo, "body_rigid_residual", ema_jreal(g, "rigid", s->body_rigid), bad);
            ema_jput(mo, "ceph_abdomen_separate_residual",
                     ema_jreal(g, "rigid", s->ceph_abd_separate), bad);
            ema_jput(mo, "roll_fraction", ema_jreal(g, "roll", s->roll_fraction), bad);
            ema_jput(mo, "pitch_fraction", ema_jreal(g, "pitch", s->pitch_fraction), bad);
        }
        ema_jput(mo, "left_right_difference", ema_jreal(g, "lr", s->left_right), bad);
        ema_jput(mo, "along_leg_spread", ema_jreal(g, "spread", s->along_leg_spread), bad);
        ema_jpush(modes, mo, bad);
    }
    ema_jput(o, "identified_shapes", modes, bad);
    ema_jput(o, "frf_left_right_over_noise", ema_jreal(g, "lr", p->frf_left_right_over_noise), bad);
    for (int l = 0; l < MDL_NLEG; l++)
        if (p->has_leg[l]) {
            char key[2] = {(char)('A' + l), 0};
            ema_jput(legs, key, ema_jreal(g, "leg", p->leg_distal_proximal_over_noise[l]), bad);
        }
    ema_jput(o, "frf_distal_vs_proximal_over_noise", legs, bad);
    ema_jput(o, "damping_error_slope_per_100hz", ema_jreal(g, "slope", p->damping_slope_per_100hz),
             bad);
    return o;
}

static json_t *decision_json(const diag_result *r, ema_json_guard *g, int *bad)
{
    json_t *o = json_object();
    if (!o) {
        *bad = 1;
        return NULL;
    }
    ema_jput(o, "heldout", json_string(HELDOUT_TEXT), bad);
    ema_jput(o, "noise_floor", ema_jreal(g, "F", r->noise_floor), bad);
    ema_jput(o, "baseline_excess", ema_jreal(g, "X", r->excess), bad);
    ema_jput(o, "tau_none", ema_jreal(g, "tau", r->tau_none), bad);
    ema_jput(o, "min_gain", ema_jreal(g, "g", r->min_gain), bad);
    ema_jput(o, "min_gain_noise", ema_jreal(g, "g", r->min_gain_noise), bad);
    ema_jput(o, "alpha", ema_jreal(g, "alpha", r->alpha), bad);
    ema_jput(o, "alpha_per_candidate", ema_jreal(g, "alpha", r->alpha / DIAG_NCANDIDATES), bad);
    ema_jput(o, "rival_gain_share", ema_jreal(g, "share", r->rival_share), bad);
    ema_jput(o, "one_leg_share_min", ema_jreal(g, "share", r->one_leg_share), bad);
    ema_jput(o, "one_leg_factor_max", ema_jreal(g, "factor", r->one_leg_factor), bad);
    ema_jput(o, "null_replicates", json_integer(r->null_replicates), bad);
    ema_jput(o, "null_seed", json_integer((json_int_t)r->null_seed), bad);
    ema_jput(o, "null_method", json_string(NULL_METHOD), bad);
    ema_jput(o, "heldout_points", json_integer(r->heldout_points), bad);
    return o;
}

/* The located residual the verdict rests on, or null. */
static json_t *located_json(const diag_result *r, ema_json_guard *g, int *bad)
{
    if (r->located_leg < 0)
        return json_null();
    json_t *o = json_object();
    if (!o) {
        *bad = 1;
        return NULL;
    }
    int l = r->located_leg;
    char leg[2] = {(char)('A' + l), 0};
    ema_jput(o, "kind", json_string(LOCATED_KIND), bad);
    ema_jput(o, "leg", json_string(leg), bad);
    ema_jput(o, "misfit_share", ema_jreal(g, "share", r->failures.contact_share[l]), bad);
    ema_jput(o, "spring_factor", ema_jreal(g, "factor", r->failures.contact_factor[l]), bad);
    return o;
}

json_t *diag_result_json(const diag_result *r, ema_json_guard *g)
{
    int bad = 0;
    json_t *root = json_object();
    if (!root)
        return NULL;
    ema_jput(root, "specimen", json_string(r->specimen), &bad);
    if (r->session_id[0])
        ema_jput(root, "session_id", json_string(r->session_id), &bad);
    ema_jput(root, "cause", json_string(diag_verdict_name(r->verdict)), &bad);
    ema_jput(root, "reason", json_string(r->reason), &bad);
    ema_jput(root, "decision", decision_json(r, g, &bad), &bad);
    json_t *bj = json_object();
    if (bj) {
        ema_jput(bj, "name", json_string("baseline"), &bad);
        ema_jput(bj, "errors", diag_errors_to_json(&r->baseline, g, &bad), &bad);
        ema_jput(bj, "refitted_from_candidates", json_integer(r->baseline_refits), &bad);
        ema_jput(bj, "calibration", fit_bound_report_json(&r->baseline_calibration, g), &bad);
        ema_jput(bj, "model", mdl_to_json(r->baseline_model, g), &bad);
    }
    ema_jput(root, "calibration_failed", json_boolean(r->calibration_failed), &bad);
    ema_jput(root, "baseline", bj, &bad);
    if (r->ncause >= 2) {
        /* the final model, holding every adopted cause */
        json_t *xj = json_object();
        if (xj) {
            ema_jput(xj, "name", json_string(r->final_name), &bad);
            ema_jput(xj, "adopted", json_true(), &bad);
            ema_jput(xj, "errors", diag_errors_to_json(&r->final_errors, g, &bad), &bad);
            ema_jput(xj, "calibration", fit_bound_report_json(&r->final_calibration, g), &bad);
            ema_jput(xj, "model", mdl_to_json(r->final_model, g), &bad);
        }
        ema_jput(root, "extended", xj, &bad);
        ema_jput(root, "gain", diag_gain_to_json(&r->final_gain, g, &bad), &bad);
    } else if (r->best >= 0) {
        const diag_cand_result *c = &r->cand[r->best];
        json_t *xj = json_object();
        if (xj) {
            ema_jput(xj, "name", json_string(diag_candidate_name((diag_candidate)r->best)), &bad);
            ema_jput(xj, "adopted", json_boolean(r->verdict == r->best), &bad);
            ema_jput(xj, "errors", diag_errors_to_json(&c->errors, g, &bad), &bad);
            ema_jput(xj, "calibration", fit_bound_report_json(&c->calibration, g), &bad);
            ema_jput(xj, "model", mdl_to_json(c->model, g), &bad);
        }
        ema_jput(root, "extended", xj, &bad);
        ema_jput(root, "gain", diag_gain_to_json(&c->gain, g, &bad), &bad);
    } else {
        ema_jput(root, "extended", json_null(), &bad);
        ema_jput(root, "gain", json_null(), &bad);
    }
    json_t *cj = json_array();
    for (int ci = 0; ci < DIAG_NCANDIDATES && cj; ci++)
        ema_jpush(cj, candidate_json(r, ci, g, &bad), &bad);
    ema_jput(root, "candidates", cj, &bad);
    if (diag_steps_to_json(root, r, g) != EMA_OK)
        bad = 1;
    ema_jput(root, "baseline_failures", diag_failures_to_json(&r->failures, g, &bad), &bad);
    ema_jput(root, "located_residual", located_json(r, g, &bad), &bad);
    ema_jput(root, "patterns", patterns_json(&r->patterns, g, &bad), &bad);
    if (bad) {
        json_decref(root);
        return NULL;
    }
    return root;
}

/* --- reading ---------------------------------------------------------- */


/* An array of at most max elements. */
static ema_status read_array(const rd *c, const json_t *o, const char *key, const char *at,
                             size_t max, const json_t **a, int *n)
{
    return ema_jin_array_max(o, key, c->file, at, max, a, n, c->err);
}

/* Element i of array key of the object at `at` as an object, its path
 * into ai. */
#define ELEM(a, i, at, key, ai, o) ema_jin_item(a, i, c->file, at, key, ai, sizeof ai, o, c->err)

/* The "mode" key of element i must be i + 1. */
static ema_status mode_number(const rd *c, const json_t *o, const char *at, int i)
{
    int m;
    EMA_TRY(ema_jin_int(o, "mode", c->file, at, &m, c->err));
    if (m != i + 1)
        return bad_value(c, at, "mode", "%d, expected %d", m, i + 1);
    return EMA_OK;
}

ema_status diag_read_errors(const rd *c, const json_t *o, const char *at, diag_errors *e)
{
    const json_t *modes;
    char ai[512];
    EMA_TRY(read_array(c, o, "modes", at, FIT_MAX_MODES, &modes, &e->nmode));
    for (int i = 0; i < e->nmode; i++) {
        const json_t *mo;
        diag_mode_error *m = &e->mode[i];
        EMA_TRY(ELEM(modes, i, at, "modes", ai, &mo));
        EMA_TRY(mode_number(c, mo, ai, i));
        EMA_TRY(ema_jin_real(mo, "frequency_hz", c->file, ai, &m->f_hz, c->err));
        EMA_TRY(ema_jin_bool(mo, "paired", c->file, ai, &m->paired, c->err));
        m->has_model = json_object_get(mo, "model_frequency_hz") ||
                       json_object_get(mo, "model_damping_ratio") ||
                       json_object_get(mo, "frequency_error") ||
                       json_object_get(mo, "damping_error") || json_object_get(mo, "mac");
        if (m->has_model) { /* all or none */
            EMA_TRY(ema_jin_real(mo, "model_frequency_hz", c->file, ai, &m->f_model_hz, c->err));
            EMA_TRY(ema_jin_real(mo, "model_damping_ratio", c->file, ai, &m->zeta_model, c->err));
            EMA_TRY(ema_jin_real(mo, "frequency_error", c->file, ai, &m->f_err, c->err));
            EMA_TRY(ema_jin_real(mo, "damping_error", c->file, ai, &m->zeta_err, c->err));
            EMA_TRY(ema_jin_real(mo, "mac", c->file, ai, &m->mac, c->err));
        }
    }
    EMA_TRY(ema_jin_int(o, "paired_modes", c->file, at, &e->paired_modes, c->err));
    EMA_TRY(ema_jin_real(o, "mean_abs_frequency_error", c->file, at, &e->mean_abs_f_err, c->err));
    EMA_TRY(ema_jin_real(o, "mean_abs_damping_error", c->file, at, &e->mean_abs_zeta_err, c->err));
    EMA_TRY(ema_jin_real(o, "mean_mac", c->file, at, &e->mean_mac, c->err));
    EMA_TRY(ema_jin_real(o, "frf_error_heldout", c->file, at, &e->E_heldout, c->err));
    EMA_TRY(ema_jin_real(o, "frf_error_train", c->file, at, &e->E_train, c->err));
    EMA_TRY(ema_jin_real(o, "frf_heldout_over_noise", c->file, at, &e->E_over_noise, c->err));
    EMA_TRY(ema_jin_int(o, "parameters", c->file, at, &e->parameters, c->err));
    EMA_TRY(ema_jin_int(o, "fitted_parameters", c->file, at, &e->fitted_parameters, c->err));
    return EMA_OK;
}

ema_status diag_read_gain(const rd *c, const json_t *o, const char *at, int nmode,
                            diag_gain *g)
{
    const json_t *modes;
    char ai[512];
    EMA_TRY(ema_jin_real(o, "frf_error_heldout_reduction", c->file, at, &g->frf_reduction, c->err));
    EMA_TRY(ema_jin_real(o, "excess_error_explained", c->file, at, &g->explained, c->err));
    EMA_TRY(ema_jin_real(o, "z", c->file, at, &g->z, c->err));
    EMA_TRY(read_array(c, o, "modes", at, (size_t)nmode, &modes, &g->nmode));
    for (int k = 0; k < g->nmode; k++) {
        const json_t *mo;
        int m;
        EMA_TRY(ELEM(modes, k, at, "modes", ai, &mo));
        EMA_TRY(ema_jin_int(mo, "mode", c->file, ai, &m, c->err));
        if (m < 1 || m > nmode || (k > 0 && m - 1 <= g->mode[k - 1]))
            return bad_value(c, ai, "mode", "%d: not an increasing mode number 1..%d", m, nmode);
        g->mode[k] = m - 1;
        EMA_TRY(ema_jin_real(mo, "frequency_error_reduction", c->file, ai, &g->df[k], c->err));
        EMA_TRY(ema_jin_real(mo, "damping_error_reduction", c->file, ai, &g->dz[k], c->err));
        EMA_TRY(ema_jin_real(mo, "mac_gain", c->file, ai, &g->dmac[k], c->err));
    }
    EMA_TRY(ema_jin_real(o, "mean_frequency_error_reduction", c->file, at, &g->mean_df, c->err));
    EMA_TRY(ema_jin_real(o, "mean_damping_error_reduction", c->file, at, &g->mean_dz, c->err));
    EMA_TRY(ema_jin_real(o, "mean_mac_gain", c->file, at, &g->mean_dmac, c->err));
    return EMA_OK;
}

/* A string key that must hold one fixed text. */
static ema_status read_word(const rd *c, const json_t *o, const char *key, const char *at,
                            const char *want)
{
    return ema_jin_word(o, key, c->file, at, want, c->err);
}

static ema_status read_candidate(const rd *c, const json_t *o, const char *at, int ci,
                                 int nmode, diag_cand_result *x)
{
    char buf[64], sub[512];
    EMA_TRY(read_word(c, o, "cause", at, diag_candidate_name((diag_candidate)ci)));
    EMA_TRY(ema_jin_string(o, "status", c->file, at, buf, sizeof buf, c->err));
    if (!strcmp(buf, "failed")) {
        x->ok = 0;
        return ema_jin_string(o, "message", c->file, at, x->message, sizeof x->message, c->err);
    }
    if (strcmp(buf, "ok"))
        return bad_value(c, at, "status", "\"%s\", expected \"ok\" or \"failed\"", buf);
    x->ok = 1;
    const json_t *cal;
    EMA_TRY(ema_jin_bool(o, "calibration_failed", c->file, at, &x->calibration_failed, c->err));
    EMA_TRY(ema_jin_object(o, "calibration", c->file, at, &cal, c->err));
    EMA_TRY(fit_bound_report_read(cal, c->file, ema_jin_path(sub, sizeof sub, at, "calibration", 0),
                                  &x->calibration, c->err));
    if (x->calibration_failed != x->calibration.failed)
        return bad_value(c, at, "calibration_failed", "%s", "differs from calibration.failed");
    EMA_TRY(ema_jin_string(o, "excluded", c->file, at, x->excluded, sizeof x->excluded, c->err));
    EMA_TRY(read_word(c, o, "statistic", at, "held-out FRF error"));
    EMA_TRY(ema_jin_real(o, "frf_error_heldout", c->file, at, &x->E_heldout, c->err));
    EMA_TRY(ema_jin_real(o, "frf_heldout_over_noise", c->file, at, &x->E_over_noise, c->err));
    EMA_TRY(ema_jin_real(o, "excess_error_explained", c->file, at, &x->explained, c->err));
    EMA_TRY(ema_jin_real(o, "z", c->file, at, &x->z, c->err));
    double v;
    int sig;
    EMA_TRY(ema_jin_real(o, "gain_heldout", c->file, at, &x->gain_heldout, c->err));
    EMA_TRY(ema_jin_real(o, "p_value", c->file, at, &x->p_value, c->err));
    if (!(x->p_value > 0 && x->p_value <= 1))
        return bad_value(c, at, "p_value", "%g is not in (0, 1]", x->p_value);
    EMA_TRY(ema_jin_real(o, "null_quantile", c->file, at, &x->null_quantile, c->err));
    EMA_TRY(ema_jin_real(o, "null_quantile_level", c->file, at, &v, c->err));
    EMA_TRY(ema_jin_real(o, "null_mean_gain", c->file, at, &x->null_mean_gain, c->err));
    EMA_TRY(ema_jin_bool(o, "significant", c->file, at, &sig, c->err));
    EMA_TRY(ema_jin_int(o, "extra_parameters", c->file, at, &x->extra_parameters, c->err));
    const json_t *e, *g;
    EMA_TRY(ema_jin_object(o, "errors", c->file, at, &e, c->err));
    EMA_TRY(diag_read_errors(c, e, ema_jin_path(sub, sizeof sub, at, "errors", 0), &x->errors));
    EMA_TRY(ema_jin_object(o, "gain", c->file, at, &g, c->err));
    return diag_read_gain(c, g, ema_jin_path(sub, sizeof sub, at, "gain", 0), nmode, &x->gain);
}

static ema_status read_mode_failure(const rd *c, const json_t *mo, const char *ai,
                                    diag_mode_failure *m)
{
    EMA_TRY(ema_jin_real(mo, "frequency_hz", c->file, ai, &m->f_hz, c->err));
    EMA_TRY(ema_jin_bool(mo, "paired", c->file, ai, &m->paired, c->err));
    EMA_TRY(ema_jin_real(mo, "frequency_error", c->file, ai, &m->f_err, c->err));
    EMA_TRY(ema_jin_real(mo, "damping_error", c->file, ai, &m->zeta_err, c->err));
    EMA_TRY(ema_jin_real(mo, "mac", c->file, ai, &m->mac, c->err));
    const json_t *why;
    int n;
    EMA_TRY(read_array(c, mo, "fails", ai, 4, &why, &n));
    m->fails = 0;
    for (int k = 0; k < n; k++) {
        const char *t = json_string_value(json_array_get(why, (size_t)k));
        int b = 0;
        while (b < 4 && !(t && !strcmp(t, fail_text[b])))
            b++;
        if (b == 4 || (m->fails >> b)) {
            char ak[600], af[600];
            ema_jin_path(af, sizeof af, ai, "fails", 0);
            return bad_value(c, ema_jin_path(ak, sizeof ak, af, NULL, k), NULL,
                             "not one of the reasons, in their order");
        }
        m->fails |= 1u << b;
    }
    return EMA_OK;
}

static ema_status read_group(const rd *c, const json_t *go, const char *ai, diag_group *gr)
{
    EMA_TRY(ema_jin_string(go, "group", c->file, ai, gr->name, sizeof gr->name, c->err));
    EMA_TRY(ema_jin_int(go, "points", c->file, ai, &gr->points, c->err));
    EMA_TRY(ema_jin_real(go, "heldout_error_over_noise", c->file, ai, &gr->ratio, c->err));
    gr->nalong = 0;
    if (!json_object_get(go, "distal_to_proximal_over_noise"))
        return EMA_OK;
    const json_t *along;
    char ap[512];
    EMA_TRY(read_array(c, go, "distal_to_proximal_over_noise", ai, DIAG_ALONG_MAX, &along,
                       &gr->nalong));
    ema_jin_path(ap, sizeof ap, ai, "distal_to_proximal_over_noise", 0);
    if (gr->nalong == 0)
        return bad_value(c, ai, "distal_to_proximal_over_noise", "empty");
    for (int k = 0; k < gr->nalong; k++)
        EMA_TRY(ema_jin_elem_real(along, (size_t)k, c->file, ap, &gr->along[k], c->err));
    return EMA_OK;
}

ema_status diag_read_failures(const rd *c, const json_t *o, const char *at, diag_failures *f)
{
    const json_t *modes, *groups, *cells, *x;
    char ai[512];
    EMA_TRY(read_array(c, o, "modes", at, FIT_MAX_MODES, &modes, &f->nmode));
    for (int i = 0; i < f->nmode; i++) {
        EMA_TRY(ELEM(modes, i, at, "modes", ai, &x));
        EMA_TRY(mode_number(c, x, ai, i));
        EMA_TRY(read_mode_failure(c, x, ai, &f->mode[i]));
    }
    EMA_TRY(read_array(c, o, "groups", at, DIAG_NGROUP_MAX, &groups, &f->ngroup));
    for (int i = 0; i < f->ngroup; i++) {
        EMA_TRY(ELEM(groups, i, at, "groups", ai, &x));
        EMA_TRY(read_group(c, x, ai, &f->group[i]));
    }
    const json_t *cs = json_object_get(o, "one_leg_contact");
    if (!cs)
        return ema_error_set(c->err, EMA_EMISSING, c->file, 0, "%s: missing key one_leg_contact",
                             at);
    f->has_contact = !json_is_null(cs);
    if (f->has_contact) {
        int nl;
        const json_t *arr;
        EMA_TRY(read_array(c, o, "one_leg_contact", at, MDL_NLEG, &arr, &nl));
        if (nl != MDL_NLEG)
            return bad_value(c, at, "one_leg_contact", "%d legs, expected %d", nl, MDL_NLEG);
        for (int l = 0; l < MDL_NLEG; l++) {
            char leg[2] = {(char)('A' + l), 0};
            EMA_TRY(ELEM(arr, l, at, "one_leg_contact", ai, &x));
            EMA_TRY(read_word(c, x, "leg", ai, leg));
            EMA_TRY(ema_jin_real(x, "misfit_share", c->file, ai, &f->contact_share[l], c->err));
            EMA_TRY(ema_jin_real(x, "spring_factor", c->file, ai, &f->contact_factor[l], c->err));
        }
    }
    EMA_TRY(read_array(c, o, "frequency_ranges_beyond_twice_noise", at, DIAG_NCELL_MAX, &cells,
                       &f->ncell));
    for (int i = 0; i < f->ncell; i++) {
        diag_cell *cl = &f->cell[i];
        double band[2];
        EMA_TRY(ELEM(cells, i, at, "frequency_ranges_beyond_twice_noise", ai, &x));
        EMA_TRY(ema_jin_string(x, "group", c->file, ai, cl->group, sizeof cl->group, c->err));
        EMA_TRY(ema_jin_pair(x, "band_hz", c->file, ai, band, c->err));
        cl->lo_hz = band[0], cl->hi_hz = band[1];
        EMA_TRY(ema_jin_real(x, "heldout_error_over_noise", c->file, ai, &cl->ratio, c->err));
    }
    return EMA_OK;
}

static ema_status read_shape_pattern(const rd *c, const json_t *mo, const char *ai,
                                     diag_shape_pattern *s)
{
    EMA_TRY(ema_jin_real(mo, "frequency_hz", c->file, ai, &s->f_hz, c->err));
    s->has_body = json_object_get(mo, "body_rigid_residual") ||
                  json_object_get(mo, "ceph_abdomen_separate_residual") ||
                  json_object_get(mo, "roll_fraction") || json_object_get(mo, "pitch_fraction");
    if (s->has_body) { /* all or none */
        EMA_TRY(ema_jin_real(mo, "body_rigid_residual", c->file, ai, &s->body_rigid, c->err));
        EMA_TRY(ema_jin_real(mo, "ceph_abdomen_separate_residual", c->file, ai,
                             &s->ceph_abd_separate, c->err));
        EMA_TRY(ema_jin_real(mo, "roll_fraction", c->file, ai, &s->roll_fraction, c->err));
        EMA_TRY(ema_jin_real(mo, "pitch_fraction", c->file, ai, &s->pitch_fraction, c->err));
    }
    EMA_TRY(ema_jin_real(mo, "left_right_difference", c->file, ai, &s->left_right, c->err));
    return ema_jin_real(mo, "along_leg_spread", c->file, ai, &s->along_leg_spread, c->err);
}

static ema_status read_patterns(const rd *c, const json_t *o, const char *at, diag_patterns *p)
{
    const json_t *modes, *legs, *x;
    char ai[512];
    EMA_TRY(read_array(c, o, "identified_shapes", at, FIT_MAX_MODES, &modes, &p->nmode));
    for (int i = 0; i < p->nmode; i++) {
        EMA_TRY(ELEM(modes, i, at, "identified_shapes", ai, &x));
        EMA_TRY(mode_number(c, x, ai, i));
        EMA_TRY(read_shape_pattern(c, x, ai, &p->mode[i]));
    }
    EMA_TRY(ema_jin_real(o, "frf_left_right_over_noise", c->file, at, &p->frf_left_right_over_noise,
                         c->err));
    EMA_TRY(ema_jin_object(o, "frf_distal_vs_proximal_over_noise", c->file, at, &legs, c->err));
    ema_jin_path(ai, sizeof ai, at, "frf_distal_vs_proximal_over_noise", 0);
    const char *key;
    json_t *v;
    int last = -1;
    json_object_foreach((json_t *)legs, key, v)
    {
        int l = key[0] >= 'A' && key[0] < 'A' + MDL_NLEG && !key[1] ? key[0] - 'A' : -1;
        if (l <= last)
            return bad_value(c, ai, key, "not a leg letter A..H in order");
        last = l;
        p->has_leg[l] = 1;
        EMA_TRY(
            ema_jin_real(legs, key, c->file, ai, &p->leg_distal_proximal_over_noise[l], c->err));
    }
    return ema_jin_real(o, "damping_error_slope_per_100hz", c->file, at,
                        &p->damping_slope_per_100hz, c->err);
}

static ema_status read_decision(const rd *c, const json_t *root, diag_result *r)
{
    const json_t *o;
    const char *at = "decision";
    EMA_TRY(ema_jin_object(root, "decision", c->file, "", &o, c->err));
    EMA_TRY(read_word(c, o, "heldout", at, HELDOUT_TEXT));
    EMA_TRY(ema_jin_real(o, "noise_floor", c->file, at, &r->noise_floor, c->err));
    EMA_TRY(ema_jin_real(o, "baseline_excess", c->file, at, &r->excess, c->err));
    EMA_TRY(ema_jin_real(o, "tau_none", c->file, at, &r->tau_none, c->err));
    EMA_TRY(ema_jin_real(o, "min_gain", c->file, at, &r->min_gain, c->err));
    EMA_TRY(ema_jin_real(o, "min_gain_noise", c->file, at, &r->min_gain_noise, c->err));
    EMA_TRY(ema_jin_real(o, "alpha", c->file, at, &r->alpha, c->err));
    if (!(r->alpha > 0 && r->alpha < 1))
        return bad_value(c, at, "alpha", "%g is not in (0, 1)", r->alpha);
    double v;
    EMA_TRY(ema_jin_real(o, "alpha_per_candidate", c->file, at, &v, c->err));
    EMA_TRY(ema_jin_real(o, "rival_gain_share", c->file, at, &r->rival_share, c->err));
    if (!(r->rival_share > 0 && r->rival_share <= 1))
        return bad_value(c, at, "rival_gain_share", "%g is not in (0, 1]", r->rival_share);
    EMA_TRY(ema_jin_real(o, "one_leg_share_min", c->file, at, &r->one_leg_share, c->err));
    if (!(r->one_leg_share > 0 && r->one_leg_share <= 1))
        return bad_value(c, at, "one_leg_share_min", "%g is not in (0, 1]", r->one_leg_share);
    EMA_TRY(ema_jin_real(o, "one_leg_factor_max", c->file, at, &r->one_leg_factor, c->err));
    if (!(r->one_leg_factor > 0 && r->one_leg_factor <= 1))
        return bad_value(c, at, "one_leg_factor_max", "%g is not in (0, 1]", r->one_leg_factor);
    EMA_TRY(ema_jin_int(o, "null_replicates", c->file, at, &r->null_replicates, c->err));
    if (r->null_replicates < 1)
        return bad_value(c, at, "null_replicates", "%d, expected at least 1", r->null_replicates);
    int seed;
    EMA_TRY(ema_jin_int(o, "null_seed", c->file, at, &seed, c->err));
    if (seed < 0)
        return bad_value(c, at, "null_seed", "%d is negative", seed);
    r->null_seed = (unsigned long)seed;
    EMA_TRY(read_word(c, o, "null_method", at, NULL_METHOD));
    return ema_jin_int(o, "heldout_points", c->file, at, &r->heldout_points, c->err);
}

/* located_residual: null, or the leg the one-leg contact test and the
 * rule's settings make a located residual (the file must agree with itself:
 * that leg, and an unexplained verdict). */
static ema_status read_located(const rd *c, const json_t *root, diag_result *r)
{
    const json_t *o = json_object_get(root, "located_residual");
    if (!o)
        return ema_error_set(c->err, EMA_EMISSING, c->file, 0, "missing key located_residual");
    int expect = diag_located_leg(&r->failures, r->one_leg_share, r->one_leg_factor);
    if (json_is_null(o)) {
        r->located_leg = -1;
        if (expect >= 0)
            return bad_value(c, "", "located_residual", "null, but leg %c's one-leg contact "
                             "test meets the rule's settings", 'A' + expect);
        return EMA_OK;
    }
    const char *at = "located_residual";
    char leg[8];
    if (!json_is_object(o))
        return bad_value(c, "", at, "%s", "neither null nor an object");
    EMA_TRY(read_word(c, o, "kind", at, LOCATED_KIND));
    EMA_TRY(ema_jin_string(o, "leg", c->file, at, leg, sizeof leg, c->err));
    if (strlen(leg) != 1 || leg[0] < 'A' || leg[0] >= 'A' + MDL_NLEG)
        return bad_value(c, at, "leg", "\"%s\" is not a leg A..%c", leg, 'A' + MDL_NLEG - 1);
    r->located_leg = leg[0] - 'A';
    if (r->located_leg != expect)
        return bad_value(c, at, "leg", "%s differs from baseline_failures.one_leg_contact and "
                         "the rule's settings", leg);
    if (r->verdict != DIAG_UNEXPLAINED)
        return bad_value(c, "", "cause", "\"%s\" with a located residual (expected unexplained)",
                         diag_verdict_name(r->verdict));
    return EMA_OK;
}

/* A verdict word back to its number; -3 when unknown. */
int diag_verdict_of(const char *w)
{
    for (int v = DIAG_UNEXPLAINED; v < DIAG_NCANDIDATES; v++)
        if (!strcmp(w, diag_verdict_name(v)))
            return v;
    return -3;
}

ema_status diag_read_model(const rd *c, const json_t *o, const char *at, mdl_model **m)
{
    const json_t *mj;
    EMA_TRY(ema_jin_object(o, "model", c->file, at, &mj, c->err));
    *m = mdl_from_json(mj, c->file, c->err);
    return *m ? EMA_OK : (c->err && c->err->code ? c->err->code : EMA_EFORMAT);
}

static ema_status read_baseline(const rd *c, const json_t *root, diag_result *r)
{
    const json_t *b, *e;
    EMA_TRY(ema_jin_object(root, "baseline", c->file, "", &b, c->err));
    EMA_TRY(read_word(c, b, "name", "baseline", "baseline"));
    EMA_TRY(ema_jin_object(b, "errors", c->file, "baseline", &e, c->err));
    EMA_TRY(diag_read_errors(c, e, "baseline.errors", &r->baseline));
    EMA_TRY(ema_jin_int(b, "refitted_from_candidates", c->file, "baseline", &r->baseline_refits,
                        c->err));
    const json_t *cal;
    EMA_TRY(ema_jin_object(b, "calibration", c->file, "baseline", &cal, c->err));
    EMA_TRY(fit_bound_report_read(cal, c->file, "baseline.calibration", &r->baseline_calibration,
                                  c->err));
    EMA_TRY(ema_jin_bool(root, "calibration_failed", c->file, "", &r->calibration_failed, c->err));
    if (r->calibration_failed != r->baseline_calibration.failed)
        return bad_value(c, "", "calibration_failed", "%s",
                         "differs from baseline.calibration.failed");
    return diag_read_model(c, b, "baseline", &r->baseline_model);
}

static ema_status read_calibration(const rd *c, const json_t *x, fit_bound_report *b)
{
    const json_t *cal;
    EMA_TRY(ema_jin_object(x, "calibration", c->file, "extended", &cal, c->err));
    return fit_bound_report_read(cal, c->file, "extended.calibration", b, c->err);
}

/* "extended" and "gain" of two or more causes: the final model's. */
static ema_status read_final(const rd *c, const json_t *x, const json_t *g, const char *name,
                             diag_result *r)
{
    unsigned set = 0;
    for (int k = 0; k < r->ncause; k++)
        set |= diag_cause_bit((diag_candidate)r->causes[k]);
    diag_set_name(set, r->final_name, sizeof r->final_name);
    if (strcmp(name, r->final_name))
        return bad_value(c, "extended", "name", "\"%s\" is not the model of \"causes\"", name);
    int adopted;
    EMA_TRY(ema_jin_bool(x, "adopted", c->file, "extended", &adopted, c->err));
    if (!adopted)
        return bad_value(c, "extended", "adopted", "false for the adopted causes");
    r->best = r->verdict;
    const json_t *e;
    EMA_TRY(ema_jin_object(x, "errors", c->file, "extended", &e, c->err));
    EMA_TRY(diag_read_errors(c, e, "extended.errors", &r->final_errors));
    EMA_TRY(read_calibration(c, x, &r->final_calibration));
    EMA_TRY(diag_read_gain(c, g, "gain", r->baseline.nmode, &r->final_gain));
    return diag_read_model(c, x, "extended", &r->final_model);
}

/* "extended" and "gain": null together, or the best candidate's (with two
 * or more causes, the final model's). */
static ema_status read_extended(const rd *c, const json_t *root, diag_result *r)
{
    const json_t *x = json_object_get(root, "extended"), *g = json_object_get(root, "gain");
    if (json_is_null(x) && json_is_null(g)) {
        r->best = -1;
        return EMA_OK;
    }
    const json_t *e;
    char name[64];
    int adopted;
    EMA_TRY(ema_jin_object(root, "extended", c->file, "", &x, c->err));
    EMA_TRY(ema_jin_object(root, "gain", c->file, "", &g, c->err));
    EMA_TRY(ema_jin_string(x, "name", c->file, "extended", name, sizeof name, c->err));
    if (r->ncause >= 2)
        return read_final(c, x, g, name, r);
    r->best = diag_verdict_of(name);
    if (r->best < 0 || !r->cand[r->best].ok)
        return bad_value(c, "extended", "name", "\"%s\" is not a candidate whose fit succeeded",
                         name);
    EMA_TRY(ema_jin_bool(x, "adopted", c->file, "extended", &adopted, c->err));
    if (adopted != (r->verdict == r->best))
        return bad_value(c, "extended", "adopted", "disagrees with \"cause\"");
    diag_cand_result *b = &r->cand[r->best];
    EMA_TRY(ema_jin_object(x, "errors", c->file, "extended", &e, c->err));
    EMA_TRY(diag_read_errors(c, e, "extended.errors", &b->errors));
    EMA_TRY(read_calibration(c, x, &b->calibration));
    EMA_TRY(diag_read_gain(c, g, "gain", r->baseline.nmode, &b->gain));
    return diag_read_model(c, x, "extended", &b->model);
}

static ema_status read_root(const rd *c, const json_t *root, void *out)
{
    diag_result *r = out;
    char cause[64], ai[64];
    EMA_TRY(ema_jin_string(root, "specimen", c->file, "", r->specimen, sizeof r->specimen, c->err));
    EMA_TRY(ema_jin_session_id(root, c->file, r->session_id, c->err));
    EMA_TRY(ema_jin_string(root, "cause", c->file, "", cause, sizeof cause, c->err));
    if ((r->verdict = diag_verdict_of(cause)) < DIAG_UNEXPLAINED)
        return bad_value(c, "", "cause", "\"%s\" is not a cause", cause);
    EMA_TRY(ema_jin_string(root, "reason", c->file, "", r->reason, sizeof r->reason, c->err));
    EMA_TRY(read_decision(c, root, r));
    EMA_TRY(read_baseline(c, root, r));
    const json_t *cands, *o;
    int n;
    EMA_TRY(read_array(c, root, "candidates", "", DIAG_NCANDIDATES, &cands, &n));
    if (n != DIAG_NCANDIDATES)
        return bad_value(c, "", "candidates", "%d elements, expected %d", n, DIAG_NCANDIDATES);
    for (int ci = 0; ci < n; ci++) {
        EMA_TRY(ELEM(cands, ci, "", "candidates", ai, &o));
        EMA_TRY(read_candidate(c, o, ai, ci, r->baseline.nmode, &r->cand[ci]));
    }
    if (r->verdict >= 0 && !r->cand[r->verdict].ok)
        return bad_value(c, "", "cause", "\"%s\" names a candidate whose fit failed", cause);
    EMA_TRY(diag_read_steps(c, root, r));
    EMA_TRY(read_extended(c, root, r));
    if (r->verdict >= 0 && r->verdict != r->best)
        return bad_value(c, "", "cause", "\"%s\" is not the extended model", cause);
    EMA_TRY(ema_jin_object(root, "baseline_failures", c->file, "", &o, c->err));
    EMA_TRY(diag_read_failures(c, o, "baseline_failures", &r->failures));
    EMA_TRY(read_located(c, root, r));
    EMA_TRY(ema_jin_object(root, "patterns", c->file, "", &o, c->err));
    return read_patterns(c, o, "patterns", &r->patterns);
}

static void release(void *r)
{
    diag_result_free(r);
}

ema_status diag_result_read(const char *path, diag_result **out, ema_error *err)
{
    static const ema_jin_reader reader = {sizeof(diag_result), read_root, release};
    void *r;
    ema_status st = ema_jin_read_file(path, &reader, &r, err);
    *out = r;
    return st;
}
