/* diag_steps_json.c - the whole explanation in diagnosis.json: "causes"
 * (every adopted cause in order), "steps" (each round of the search for
 * causes) and "remaining" (what the final model still misses), written and
 * read side by side (docs/outputs.md). */
#include "diag_json_impl.h"

#include <stdio.h>
#include <string.h>

static json_t *try_json(const diag_try *t, ema_json_guard *g, int *bad)
{
    json_t *o = json_object();
    if (!o) {
        *bad = 1;
        return NULL;
    }
    ema_jput(o, "cause", json_string(diag_candidate_name((diag_candidate)t->cand)), bad);
    if (!t->ok) {
        ema_jput(o, "status", json_string("failed"), bad);
        ema_jput(o, "message", json_string(t->message), bad);
        return o;
    }
    ema_jput(o, "status", json_string("ok"), bad);
    ema_jput(o, "frf_error_heldout", ema_jreal(g, "E", t->E_heldout), bad);
    ema_jput(o, "frf_heldout_over_noise", ema_jreal(g, "E", t->E_over_noise), bad);
    ema_jput(o, "excess_error_explained", ema_jreal(g, "x", t->explained), bad);
    ema_jput(o, "gain_heldout", ema_jreal(g, "G", t->gain_heldout), bad);
    ema_jput(o, "z", ema_jreal(g, "z", t->z), bad);
    ema_jput(o, "p_value", ema_jreal(g, "p", t->p_value), bad);
    ema_jput(o, "extra_parameters", json_integer(t->extra_parameters), bad);
    ema_jput(o, "qualifies", json_boolean(t->qualifies), bad);
    ema_jput(o, "excluded", json_string(t->excluded), bad);
    return o;
}

static json_t *step_json(const diag_step *st, int number, ema_json_guard *g, int *bad)
{
    json_t *o = json_object(), *tried = json_array();
    if (!o || !tried) {
        json_decref(o), json_decref(tried);
        *bad = 1;
        return NULL;
    }
    char model[96];
    diag_set_name(st->start_set, model, sizeof model);
    ema_jput(o, "step", json_integer(number), bad);
    ema_jput(o, "model", json_string(st->start_set ? model : "baseline"), bad);
    ema_jput(o, "frf_error_heldout", ema_jreal(g, "E", st->E_start), bad);
    ema_jput(o, "frf_heldout_over_noise", ema_jreal(g, "E", st->E_start_over_noise), bad);
    for (int k = 0; k < st->ntry; k++)
        ema_jpush(tried, try_json(&st->tried[k], g, bad), bad);
    ema_jput(o, "tried", tried, bad);
    ema_jput(o, "adopted",
             st->adopted >= 0 ? json_string(diag_candidate_name((diag_candidate)st->adopted))
                              : json_null(),
             bad);
    ema_jput(o, "outcome", json_string(st->outcome), bad);
    return o;
}

static json_t *remaining_json(const diag_result *r, ema_json_guard *g, int *bad)
{
    if (!r->has_remaining)
        return json_null();
    json_t *o = json_object();
    if (!o) {
        *bad = 1;
        return NULL;
    }
    char model[96];
    unsigned set = 0;
    for (int k = 0; k < r->ncause; k++)
        set |= diag_cause_bit((diag_candidate)r->causes[k]);
    diag_set_name(set, model, sizeof model);
    ema_jput(o, "model", json_string(model), bad);
    ema_jput(o, "frf_error_heldout", ema_jreal(g, "E", r->remaining.E_heldout), bad);
    ema_jput(o, "frf_heldout_over_noise", ema_jreal(g, "E", r->remaining.E_over_noise), bad);
    ema_jput(o, "at_noise",
             json_boolean(r->remaining.E_heldout - r->noise_floor <= r->tau_none * r->noise_floor),
             bad);
    ema_jput(o, "where", diag_failures_to_json(&r->remaining.where, g, bad), bad);
    return o;
}

ema_status diag_steps_to_json(json_t *root, const diag_result *r, ema_json_guard *g)
{
    int bad = 0;
    json_t *causes = json_array(), *steps = json_array();
    if (r->ncause == 0)
        ema_jpush(causes, json_string(diag_verdict_name(r->verdict)), &bad);
    for (int k = 0; k < r->ncause; k++)
        ema_jpush(causes, json_string(diag_candidate_name((diag_candidate)r->causes[k])), &bad);
    ema_jput(root, "causes", causes, &bad);
    for (int k = 0; k < r->nstep; k++)
        ema_jpush(steps, step_json(&r->step[k], k + 1, g, &bad), &bad);
    ema_jput(root, "steps", steps, &bad);
    ema_jput(root, "remaining", remaining_json(r, g, &bad), &bad);
    return bad ? EMA_ENOMEM : EMA_OK;
}

/* --- reading ---------------------------------------------------------- */

static ema_status read_candidate_name(const rd *c, const json_t *o, const char *key,
                                      const char *at, int *ci)
{
    char w[64];
    EMA_TRY(ema_jin_string(o, key, c->file, at, w, sizeof w, c->err));
    *ci = diag_verdict_of(w);
    if (*ci < 0)
        return bad_value(c, at, key, "\"%s\" is not a candidate", w);
    return EMA_OK;
}

static ema_status read_try(const rd *c, const json_t *o, const char *at, diag_try *t)
{
    char status[16];
    EMA_TRY(read_candidate_name(c, o, "cause", at, &t->cand));
    EMA_TRY(ema_jin_string(o, "status", c->file, at, status, sizeof status, c->err));
    if (!strcmp(status, "failed")) {
        t->ok = 0;
        return ema_jin_string(o, "message", c->file, at, t->message, sizeof t->message, c->err);
    }
    if (strcmp(status, "ok"))
        return bad_value(c, at, "status", "\"%s\", expected \"ok\" or \"failed\"", status);
    t->ok = 1;
    EMA_TRY(ema_jin_real(o, "frf_error_heldout", c->file, at, &t->E_heldout, c->err));
    EMA_TRY(ema_jin_real(o, "frf_heldout_over_noise", c->file, at, &t->E_over_noise, c->err));
    EMA_TRY(ema_jin_real(o, "excess_error_explained", c->file, at, &t->explained, c->err));
    EMA_TRY(ema_jin_real(o, "gain_heldout", c->file, at, &t->gain_heldout, c->err));
    EMA_TRY(ema_jin_real(o, "z", c->file, at, &t->z, c->err));
    EMA_TRY(ema_jin_real(o, "p_value", c->file, at, &t->p_value, c->err));
    if (!(t->p_value >= 0 && t->p_value <= 1))
        return bad_value(c, at, "p_value", "%g is not a probability", t->p_value);
    EMA_TRY(ema_jin_int(o, "extra_parameters", c->file, at, &t->extra_parameters, c->err));
    EMA_TRY(ema_jin_bool(o, "qualifies", c->file, at, &t->qualifies, c->err));
    return ema_jin_string(o, "excluded", c->file, at, t->excluded, sizeof t->excluded, c->err);
}

/* Step `at` (number k + 1) starting from the causes adopted before it. */
static ema_status read_step(const rd *c, const json_t *o, const char *at, int k,
                            const diag_result *r, diag_step *st)
{
    int number;
    EMA_TRY(ema_jin_int(o, "step", c->file, at, &number, c->err));
    if (number != k + 1)
        return bad_value(c, at, "step", "%d, expected %d", number, k + 1);
    st->start_set = 0;
    for (int j = 0; j < k && j < r->ncause; j++)
        st->start_set |= diag_cause_bit((diag_candidate)r->causes[j]);
    char model[96], want[96];
    diag_set_name(st->start_set, want, sizeof want);
    EMA_TRY(ema_jin_string(o, "model", c->file, at, model, sizeof model, c->err));
    if (strcmp(model, st->start_set ? want : "baseline"))
        return bad_value(c, at, "model", "\"%s\" is not the model adopted before step %d", model,
                         k + 1);
    EMA_TRY(ema_jin_real(o, "frf_error_heldout", c->file, at, &st->E_start, c->err));
    EMA_TRY(ema_jin_real(o, "frf_heldout_over_noise", c->file, at, &st->E_start_over_noise,
                         c->err));
    const json_t *tried, *t;
    char ai[512];
    EMA_TRY(ema_jin_array_max(o, "tried", c->file, at, DIAG_NCANDIDATES, &tried, &st->ntry,
                              c->err));
    for (int i = 0; i < st->ntry; i++) {
        EMA_TRY(ema_jin_item(tried, i, c->file, at, "tried", ai, sizeof ai, &t, c->err));
        EMA_TRY(read_try(c, t, ai, &st->tried[i]));
        if (st->start_set & diag_cause_bit((diag_candidate)st->tried[i].cand))
            return bad_value(c, ai, "cause", "already adopted before this step");
    }
    const json_t *a = json_object_get(o, "adopted");
    st->adopted = -1;
    if (!json_is_null(a))
        EMA_TRY(read_candidate_name(c, o, "adopted", at, &st->adopted));
    return ema_jin_string(o, "outcome", c->file, at, st->outcome, sizeof st->outcome, c->err);
}

static ema_status read_causes(const rd *c, const json_t *root, diag_result *r)
{
    const json_t *a;
    size_t n;
    EMA_TRY(ema_jin_array(root, "causes", c->file, "", &a, &n, c->err));
    if (n < 1 || n > DIAG_MAX_CAUSES)
        return bad_value(c, "", "causes", "%zu elements, expected 1 to %d", n, DIAG_MAX_CAUSES);
    r->ncause = 0;
    for (size_t k = 0; k < n; k++) {
        const char *w = json_string_value(json_array_get(a, k));
        int v = w ? diag_verdict_of(w) : -3;
        char key[32];
        snprintf(key, sizeof key, "causes[%zu]", k);
        if (v < DIAG_UNEXPLAINED)
            return bad_value(c, "", key, "not a cause");
        if (k == 0 && v != r->verdict)
            return bad_value(c, "", "causes", "the first differs from \"cause\"");
        if (v < 0 && n > 1)
            return bad_value(c, "", "causes", "\"%s\" stands alone", w);
        for (int j = 0; j < r->ncause; j++)
            if (r->causes[j] == v)
                return bad_value(c, "", "causes", "\"%s\" twice", w);
        if (v >= 0)
            r->causes[r->ncause++] = v;
    }
    return EMA_OK;
}

static ema_status read_remaining(const rd *c, const json_t *root, diag_result *r)
{
    const json_t *o = json_object_get(root, "remaining"), *w;
    r->has_remaining = 0;
    if (json_is_null(o)) {
        if (r->ncause > 0)
            return bad_value(c, "", "remaining", "null although a cause was adopted");
        return EMA_OK;
    }
    EMA_TRY(ema_jin_object(root, "remaining", c->file, "", &o, c->err));
    if (r->ncause == 0)
        return bad_value(c, "", "remaining", "set although no cause was adopted");
    r->has_remaining = 1;
    char model[96], want[96];
    unsigned set = 0;
    for (int k = 0; k < r->ncause; k++)
        set |= diag_cause_bit((diag_candidate)r->causes[k]);
    diag_set_name(set, want, sizeof want);
    EMA_TRY(ema_jin_string(o, "model", c->file, "remaining", model, sizeof model, c->err));
    if (strcmp(model, want))
        return bad_value(c, "remaining", "model", "\"%s\" is not the adopted model", model);
    EMA_TRY(ema_jin_real(o, "frf_error_heldout", c->file, "remaining", &r->remaining.E_heldout,
                         c->err));
    EMA_TRY(ema_jin_real(o, "frf_heldout_over_noise", c->file, "remaining",
                         &r->remaining.E_over_noise, c->err));
    int at_noise;
    EMA_TRY(ema_jin_bool(o, "at_noise", c->file, "remaining", &at_noise, c->err));
    EMA_TRY(ema_jin_object(o, "where", c->file, "remaining", &w, c->err));
    return diag_read_failures(c, w, "remaining.where", &r->remaining.where);
}

ema_status diag_read_steps(const rd *c, const json_t *root, diag_result *r)
{
    EMA_TRY(read_causes(c, root, r));
    const json_t *steps, *o;
    char ai[64];
    EMA_TRY(ema_jin_array_max(root, "steps", c->file, "", DIAG_MAX_CAUSES, &steps, &r->nstep,
                              c->err));
    if (r->nstep < 1 || r->nstep < r->ncause)
        return bad_value(c, "", "steps", "%d steps for %d causes", r->nstep, r->ncause);
    for (int k = 0; k < r->nstep; k++) {
        EMA_TRY(ema_jin_item(steps, k, c->file, "", "steps", ai, sizeof ai, &o, c->err));
        EMA_TRY(read_step(c, o, ai, k, r, &r->step[k]));
        int want = k < r->ncause ? r->causes[k] : -1;
        if (r->step[k].adopted != want)
            return bad_value(c, ai, "adopted", "disagrees with \"causes\"");
    }
    return read_remaining(c, root, r);
}
