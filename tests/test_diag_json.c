/* test_diag_json.c - diagnosis.json without running a diagnosis: a result
 * built here by hand goes through the writer and the typed reader
 * (write -> read -> write byte-identical, the same table), every key of
 * the file is removed or given a wrong type in turn and must be refused
 * with the key named, and the significance statistic is checked against a
 * slow two-pass reference. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "diag.h"
#include "harness.h"
#include "lib/json_lie.h"
#include "lib/tmpdir.h"

static void fill_errors(diag_errors *e, int nmode, double scale)
{
    e->nmode = nmode;
    for (int i = 0; i < nmode; i++) {
        diag_mode_error *m = &e->mode[i];
        m->f_hz = 30.5 + 20 * i;
        m->paired = i != 1;
        m->has_model = i != 2;
        if (m->has_model) {
            m->f_model_hz = m->f_hz * (1 + 0.01 * scale);
            m->zeta_model = 0.05 + 0.001 * i;
            m->f_err = 0.01 * scale;
            m->zeta_err = -0.2 * scale + 0.01 * i;
            m->mac = 0.9 + 0.01 * i;
        }
    }
    e->paired_modes = nmode - 1;
    e->mean_abs_f_err = 0.01 * scale;
    e->mean_abs_zeta_err = 0.15 * scale;
    e->mean_mac = 0.93;
    e->E_heldout = 0.1 * scale;
    e->E_train = 0.09 * scale;
    e->E_over_noise = 10 * scale;
    e->parameters = 23;
    e->fitted_parameters = 21;
}

/* The search's record to match r->verdict: one step on the baseline over
 * every candidate, the verdict adopted when it is a cause, and what the
 * adopted model leaves. */
static void set_verdict(diag_result *r, int verdict)
{
    r->verdict = verdict;
    r->ncause = verdict >= 0;
    r->causes[0] = verdict;
    r->nstep = 1;
    diag_step *st = &r->step[0];
    memset(st, 0, sizeof *st);
    st->E_start = 0.11, st->E_start_over_noise = 0.11 / r->noise_floor;
    st->ntry = DIAG_NCANDIDATES;
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++) {
        const diag_cand_result *c = &r->cand[ci];
        diag_try *t = &st->tried[ci];
        t->cand = ci, t->ok = c->ok;
        snprintf(t->message, sizeof t->message, "%s", c->message);
        t->E_heldout = c->E_heldout, t->E_over_noise = c->E_over_noise;
        t->explained = c->explained, t->gain_heldout = c->gain_heldout;
        t->z = c->z, t->p_value = c->p_value, t->extra_parameters = c->extra_parameters;
        t->qualifies = ci == verdict;
        snprintf(t->excluded, sizeof t->excluded, "%s", c->excluded);
    }
    st->adopted = verdict >= 0 ? verdict : -1;
    snprintf(st->outcome, sizeof st->outcome, "the rule's sentence <%d>", verdict);
    r->has_remaining = verdict >= 0;
    memset(&r->remaining, 0, sizeof r->remaining);
    if (r->has_remaining) {
        r->remaining.E_heldout = 0.03125;
        r->remaining.E_over_noise = r->remaining.E_heldout / r->noise_floor;
        r->remaining.where.nmode = 1;
        r->remaining.where.mode[0] = (diag_mode_failure){30.5, 1, 0.01, 0.25, 0.95,
                                                         DIAG_FAIL_DAMP};
        r->remaining.where.ngroup = 1;
        r->remaining.where.group[0] = (diag_group){"leg B", 5, 2.5, 0, {0}};
    }
}

/* A result with every optional part both present and absent somewhere. */
static diag_result *hand_made(ema_error *err)
{
    diag_result *r = calloc(1, sizeof *r);
    if (!r)
        return NULL;
    snprintf(r->specimen, sizeof r->specimen, "T-7 \"quoted\"");
    r->verdict = DIAG_BODY_SPLIT;
    snprintf(r->reason, sizeof r->reason, "a reason");
    r->noise_floor = 0.004781234567;
    r->excess = 0.11;
    r->heldout_points = 44;
    r->tau_none = 1.5, r->min_gain = 0.2, r->min_gain_noise = 0.5, r->alpha = 0.05;
    r->null_replicates = 1000, r->null_seed = 20261215ul;
    r->one_leg_share = 0.2, r->one_leg_factor = 0.5, r->rival_share = 0.8;
    r->located_leg = -1;
    /* the baseline on one immaterial bound, not failed */
    r->baseline_calibration.n = 1;
    r->baseline_calibration.retried = 1;
    r->baseline_calibration.p[0] = (fit_bound_entry){"i_roll", -1, 2e-9, 2e-9, 4e-6, 0, 0};
    fill_errors(&r->baseline, 3, 1);
    r->baseline_refits = 1;
    mdl_spider_params sp;
    mdl_spider_options so;
    mdl_spider_default_params(&sp);
    mdl_spider_default_options(&so);
    mdl_spider_create(&sp, &so, &r->baseline_model, err);
    diag_candidate_options(DIAG_BODY_SPLIT, &so);
    mdl_spider_create(&sp, &so, &r->cand[0].model, err);
    if (!r->baseline_model || !r->cand[0].model) {
        diag_result_free(r);
        return NULL;
    }
    r->best = 0;
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++) {
        diag_cand_result *c = &r->cand[ci];
        c->ok = ci != 3;
        if (!c->ok) {
            snprintf(c->message, sizeof c->message, "LM failed: singular <Jacobian>");
            continue;
        }
        c->E_heldout = 0.03 + 0.01 * ci;
        c->E_over_noise = c->E_heldout / r->noise_floor;
        c->explained = 0.7 - 0.1 * ci;
        c->z = 2.5 - 0.3 * ci;
        c->gain_heldout = 0.11 - c->E_heldout;
        c->p_value = 0.001 + 0.2 * ci;
        c->null_quantile = 1e-5 * (ci + 1);
        c->null_mean_gain = -2e-6 * ci;
        if (ci == 2) { /* a failed calibration: one material and one neutral bound */
            c->calibration_failed = c->calibration.failed = 1;
            c->calibration.n = 2;
            c->calibration.p[0] = (fit_bound_entry){"k_leg_f1", 1, 2400, 0.006, 2400, 0, 1};
            c->calibration.p[1] = (fit_bound_entry){"cf_leg_f1", -1, 0, 0, 95, 1, 0};
        }
        if (ci == 1) /* one that cannot win although its fit ran */
            snprintf(c->excluded, sizeof c->excluded, "one leg (F) holds 62 %% of its held-out "
                     "gain: a side changes every leg on it");
        c->extra_parameters = 9 + ci;
        fill_errors(&c->errors, 3, 0.3 + 0.1 * ci);
        c->gain.frf_reduction = 0.6, c->gain.explained = c->explained, c->gain.z = c->z;
        c->gain.nmode = 2;
        c->gain.mode[0] = 0, c->gain.mode[1] = 2;
        c->gain.df[0] = 0.001, c->gain.dz[0] = 0.1, c->gain.dmac[0] = 0.01;
        c->gain.df[1] = -0.002, c->gain.dz[1] = 0.2, c->gain.dmac[1] = -0.01;
        c->gain.mean_df = -0.0005, c->gain.mean_dz = 0.15, c->gain.mean_dmac = 0;
    }
    diag_failures *f = &r->failures;
    f->nmode = 3;
    for (int i = 0; i < 3; i++)
        f->mode[i] = (diag_mode_failure){30.5 + 20 * i, i != 1, 0.03 * i, 0.3 - 0.1 * i, 0.85,
                                         i == 0 ? 0u : i == 1 ? (DIAG_FAIL_UNPAIRED | DIAG_FAIL_FREQ)
                                                              : DIAG_FAIL_DAMP | DIAG_FAIL_MAC};
    f->ngroup = 2;
    f->group[0] = (diag_group){"cephalothorax", 5, 3.5, 0, {0}};
    f->group[1] = (diag_group){"leg C", 5, 12.25, 5, {1, 2, 3, 4, 5.5}};
    f->ncell = 1;
    f->cell[0] = (diag_cell){"leg C", 50, 80, 4.5};
    f->has_contact = 1;
    for (int l = 0; l < MDL_NLEG; l++)
        f->contact_share[l] = 0.0625 * l, f->contact_factor[l] = 0.25 + 0.5 * l;
    diag_patterns *p = &r->patterns;
    p->nmode = 2;
    p->mode[0] = (diag_shape_pattern){30.5, 1, 0.1, 0.05, 0.2, 0.3, 0.4, 0.5};
    p->mode[1] = (diag_shape_pattern){50.5, 0, 0, 0, 0, 0, 0.6, 0.7};
    p->frf_left_right_over_noise = 1.25;
    p->has_leg[1] = p->has_leg[6] = 1;
    p->leg_distal_proximal_over_noise[1] = 2.5;
    p->leg_distal_proximal_over_noise[6] = 3.5;
    p->damping_slope_per_100hz = -0.125;
    set_verdict(r, DIAG_BODY_SPLIT);
    return r;
}

static int write_result(const diag_result *r, const char *path, ema_error *err)
{
    ema_json_guard g = {0};
    json_t *j = diag_result_json(r, &g);
    int ok = j && ema_json_write(j, &g, path, err) == EMA_OK;
    json_decref(j);
    return ok;
}

static ema_status read_diag(const char *path, ema_error *err)
{
    diag_result *r = NULL;
    ema_status st = diag_result_read(path, &r, err);
    diag_result_free(r);
    return st;
}

static void test_round_trip(const char *dir)
{
    ema_error err;
    ema_error_clear(&err);
    diag_result *r = hand_made(&err);
    CHECK(r != NULL, "a hand-made result (%s)", err.message);
    if (!r)
        return;
    char p1[4200], p2[4200];
    snprintf(p1, sizeof p1, "%.4000s/diagnosis.json", dir);
    snprintf(p2, sizeof p2, "%.4000s/again.json", dir);
    CHECK(write_result(r, p1, &err), "written (%s)", err.message);
    diag_result *back = NULL;
    CHECK(diag_result_read(p1, &back, &err) == EMA_OK, "read back (%s)", err.message);
    if (back) {
        CHECK(write_result(back, p2, &err) && tmpdir_same_text(p1, p2),
              "write -> read -> write is byte-identical");
        CHECK(back->verdict == DIAG_BODY_SPLIT && back->best == 0 && back->cand[0].model &&
                  !back->cand[3].ok && !strcmp(back->cand[3].message, r->cand[3].message),
              "verdict, best, the extended model and a failed candidate's message");
        CHECK(!strcmp(back->cand[1].excluded, r->cand[1].excluded) && !back->cand[0].excluded[0],
              "why a candidate cannot win survives, and an empty one stays empty");
        CHECK(back->failures.has_contact && back->failures.contact_share[7] == 0.4375 &&
                  back->failures.contact_factor[3] == 1.75,
              "the one-leg contact test survives, leg by leg");
        CHECK(back->failures.mode[1].fails == (DIAG_FAIL_UNPAIRED | DIAG_FAIL_FREQ) &&
                  back->failures.group[1].nalong == 5 && back->patterns.has_leg[6] &&
                  !back->patterns.has_leg[0] && !back->patterns.mode[1].has_body,
              "failure reasons, points along a leg, legs and body patterns");
        char *t1 = NULL, *t2 = NULL;
        CHECK(diag_result_table(r, &t1, &err) == EMA_OK &&
                  diag_result_table(back, &t2, &err) == EMA_OK && !strcmp(t1, t2) &&
                  strstr(t1, "cause: body-split") && strstr(t1, "failed: LM failed"),
              "the table is the same from the result and from the file");
        free(t1), free(t2);
    }
    diag_result_free(back);

    /* no extended model: "extended" and "gain" are null */
    set_verdict(r, DIAG_NONE);
    r->best = -1;
    CHECK(write_result(r, p1, &err) && diag_result_read(p1, &back, &err) == EMA_OK &&
              back->best == -1 && write_result(back, p2, &err) && tmpdir_same_text(p1, p2),
          "a verdict without an extended model round-trips (%s)", err.message);
    diag_result_free(back);
    back = NULL;
    set_verdict(r, DIAG_BODY_SPLIT);
    r->best = 0;
    CHECK(write_result(r, p1, &err), "written again");

    /* a group without points along it and a leg without a distal and a
     * proximal point are valid files, and so is one of an older ema
     * without a session id; the models have their own reader */
    static const char *const optional[] = {"distal_to_proximal_over_noise", "A", "B", "C", "D",
                                           "E", "F", "G", "H", "session_id", NULL};
    json_error_t je;
    json_t *root = json_load_file(p1, 0, &je);
    jl_report m;
    if (root)
        jl_mutate_all(root, dir, "mutated.json", "model", optional, read_diag, &m);
    CHECK(root && m.tried > 300 && m.refused == m.tried,
          "every removed or mistyped key refused: %d of %d%s%s", m.refused, m.tried,
          m.first_bad[0] ? "; first not: " : "", m.first_bad);
    CHECK(root && m.named == m.refused, "each refusal names the file and the key: %d of %d%s%s",
          m.named, m.refused, m.first_bad[0] ? "; first not: " : "", m.first_bad);
    json_decref(root);

    /* a candidate's status that is not a string: the table reader used to
     * pass NULL to strcmp */
    char *text = tmpdir_slurp(p1);
    char *cands = text ? strstr(text, "\"candidates\"") : NULL;
    char *at = cands ? strstr(cands, "\"status\": \"ok\"") : NULL;
    if (at) {
        memcpy(at, "\"status\": 5   ", strlen("\"status\": \"ok\""));
        tmpdir_write(p1, text);
    }
    char *table = NULL;
    ema_status st = diag_stage_table(dir, &table, &err);
    CHECK(at && st == EMA_EFORMAT && strstr(err.message, "candidates[0].status") &&
              strstr(err.file, "diagnosis.json") && !table,
          "a non-string status is refused: %s: %s", err.file, err.message);
    free(table);
    free(text);
    diag_result_free(r);
}

/* Replace the first `from` after `anchor` (NULL: the start) in file path
 * by `to`; 1 when found. */
static int edit_file(const char *path, const char *anchor, const char *from, const char *to)
{
    char *text = tmpdir_slurp(path);
    char *start = text && anchor ? strstr(text, anchor) : text;
    char *at = start ? strstr(start, from) : NULL;
    if (at) {
        size_t n = strlen(text) + strlen(to) + 1;
        char *out = malloc(n);
        if (out) {
            snprintf(out, n, "%.*s%s%s", (int)(at - text), text, to, at + strlen(from));
            tmpdir_write(path, out);
        }
        free(out);
    }
    free(text);
    return at != NULL;
}

/* A verdict resting on a located residual (one leg's contact): it
 * round-trips, the table says so, and a file that disagrees with itself
 * (another leg, a named cause, null where the test meets the rule) is
 * refused naming the key. */
static void test_located(const char *dir)
{
    ema_error err;
    ema_error_clear(&err);
    diag_result *r = hand_made(&err);
    CHECK(r != NULL, "a hand-made result (%s)", err.message);
    if (!r)
        return;
    set_verdict(r, DIAG_UNEXPLAINED);
    r->failures.contact_share[2] = r->failures.contact_share[5] = 0.625;
    r->failures.contact_factor[2] = 0.03125, r->failures.contact_factor[5] = 8;
    r->located_leg = diag_located_leg(&r->failures, r->one_leg_share, r->one_leg_factor);
    CHECK(r->located_leg == 2, "leg C (the softened one of the pair) is located: %d",
          r->located_leg);
    char p1[4200], p2[4200];
    snprintf(p1, sizeof p1, "%.4000s/located.json", dir);
    snprintf(p2, sizeof p2, "%.4000s/located2.json", dir);
    diag_result *back = NULL;
    CHECK(write_result(r, p1, &err) && diag_result_read(p1, &back, &err) == EMA_OK,
          "a located residual is written and read (%s)", err.message);
    if (back) {
        CHECK(back->located_leg == 2 && write_result(back, p2, &err) && tmpdir_same_text(p1, p2),
              "it round-trips byte for byte");
        char *t = NULL;
        CHECK(diag_result_table(back, &t, &err) == EMA_OK && t &&
                  strstr(t, "LOCATED RESIDUAL: leg C") && strstr(t, "cause: unexplained"),
              "the table names the leg");
        free(t);
    }
    diag_result_free(back);
    static const struct {
        const char *from, *to, *key;
    } bad[] = {
        {"\"leg\": \"C\"", "\"leg\": \"F\"", "located_residual.leg"},
        {"\"leg\": \"C\"", "\"leg\": \"CC\"", "located_residual.leg"},
        {"\"one_leg_share_min\": 0.2", "\"one_leg_share_min\": 0.75", "located_residual"},
        {"\"one_leg_share_min\": 0.2", "\"one_leg_share_min\": 1.5", "decision.one_leg_share_min"},
        {"\"one_leg_factor_max\": 0.5", "\"one_leg_factor_max\": 0", "decision.one_leg_factor_max"},
        {"\"rival_gain_share\": 0.8", "\"rival_gain_share\": -1", "decision.rival_gain_share"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof *bad; i++) {
        CHECK(write_result(r, p1, &err), "written");
        /* the leg is edited in located_residual, not in the test's own table */
        const char *anchor = strstr(bad[i].from, "\"leg\"") ? "\"located_residual\"" : NULL;
        int edited = edit_file(p1, anchor, bad[i].from, bad[i].to);
        ema_error_clear(&err);
        ema_status st = read_diag(p1, &err);
        CHECK(edited && st == EMA_ERANGE && strstr(err.message, bad[i].key) &&
                  strstr(err.file, "located.json"),
              "case %zu (%s -> %s) refused naming %s: %s", i, bad[i].from, bad[i].to, bad[i].key,
              err.message);
    }
    /* null where the rule's settings make the test a located residual */
    r->located_leg = -1;
    CHECK(write_result(r, p1, &err), "written");
    ema_error_clear(&err);
    CHECK(read_diag(p1, &err) == EMA_ERANGE && strstr(err.message, "located_residual"),
          "a null located residual the test contradicts is refused: %s", err.message);
    /* a named cause with a located residual */
    r->located_leg = 2;
    CHECK(write_result(r, p1, &err) && edit_file(p1, NULL, "\"cause\": \"unexplained\"",
                                                 "\"cause\": \"none\""),
          "written and edited");
    ema_error_clear(&err);
    CHECK(read_diag(p1, &err) == EMA_ERANGE && strstr(err.message, "cause"),
          "a verdict other than unexplained with a located residual is refused: %s", err.message);
    diag_result_free(r);
}

/* The improvement statistic against the obvious two-pass formula. */
static void test_z(uint64_t *rng)
{
    enum { N = 40 };
    double eb[N], ec[N];
    unsigned char use[N];
    for (int trial = 0; trial < 20; trial++) {
        int n = 0;
        double sum = 0;
        for (int o = 0; o < N; o++) {
            eb[o] = 0.1 + th_rand_uniform(rng);
            ec[o] = eb[o] - (0.05 + 0.1 * th_rand_normal(rng));
            use[o] = th_rand_uniform(rng) < 0.8;
            if (use[o])
                sum += eb[o] - ec[o], n++;
        }
        double mean = sum / n, ss = 0;
        for (int o = 0; o < N; o++)
            if (use[o])
                ss += (eb[o] - ec[o] - mean) * (eb[o] - ec[o] - mean);
        double z = mean / sqrt(ss / (n - 1) / n);
        CHECK_CLOSE(diag_improvement_z(eb, ec, use, N), z, 1e-9 * fabs(z),
                    "z against the two-pass formula (trial %d, %d points)", trial, n);
    }
    memset(use, 0, sizeof use);
    use[3] = 1;
    CHECK(diag_improvement_z(eb, ec, use, N) == 0,
          "one held-out point gives no significance (z %g)", diag_improvement_z(eb, ec, use, N));
    for (int o = 0; o < N; o++)
        ec[o] = eb[o] - 0.25, use[o] = 1;
    CHECK(diag_improvement_z(eb, ec, use, N) == 0,
          "differences without spread give no significance, not z = 1000 (z %g)",
          diag_improvement_z(eb, ec, use, N));
}

/* Two causes: body-split adopted on the baseline, leg-flexibility on top
 * of it, a third step that adopts nothing.  The file round-trips, the
 * table and "extended" are the final model's, and a file whose causes,
 * steps and extended model disagree is refused naming the key. */
static void test_two_causes(const char *dir)
{
    ema_error err;
    ema_error_clear(&err);
    diag_result *r = hand_made(&err);
    CHECK(r != NULL, "a hand-made result (%s)", err.message);
    if (!r)
        return;
    r->causes[1] = DIAG_LEG_FLEXIBILITY;
    r->ncause = 2;
    r->nstep = 3;
    for (int k = 1; k < 3; k++) {
        diag_step *st = &r->step[k];
        memset(st, 0, sizeof *st);
        st->start_set = diag_cause_bit(DIAG_BODY_SPLIT) |
                        (k == 2 ? diag_cause_bit(DIAG_LEG_FLEXIBILITY) : 0u);
        st->E_start = k == 1 ? 0.03 : 0.015;
        st->E_start_over_noise = st->E_start / r->noise_floor;
        for (int ci = 1; ci < DIAG_NCANDIDATES; ci++) {
            if (k == 2 && ci == DIAG_LEG_FLEXIBILITY)
                continue;
            diag_try *t = &st->tried[st->ntry++];
            t->cand = ci, t->ok = 1;
            t->E_heldout = st->E_start * (ci == DIAG_LEG_FLEXIBILITY ? 0.5 : 0.96875);
            t->E_over_noise = t->E_heldout / r->noise_floor;
            t->gain_heldout = st->E_start - t->E_heldout;
            t->explained = 0.25, t->z = 1.5, t->p_value = 0.000999000999;
            t->extra_parameters = 4 + ci;
            t->qualifies = k == 1 && ci == DIAG_LEG_FLEXIBILITY;
        }
        st->adopted = k == 1 ? DIAG_LEG_FLEXIBILITY : -1;
        snprintf(st->outcome, sizeof st->outcome, "step %d's sentence", k + 1);
    }
    diag_set_name(diag_cause_bit(DIAG_BODY_SPLIT) | diag_cause_bit(DIAG_LEG_FLEXIBILITY),
                  r->final_name, sizeof r->final_name);
    fill_errors(&r->final_errors, 3, 0.125);
    r->final_gain = r->cand[0].gain;
    r->final_gain.frf_reduction = 0.875;
    mdl_spider_params sp;
    mdl_spider_options so;
    mdl_spider_default_params(&sp);
    diag_set_options(diag_cause_bit(DIAG_BODY_SPLIT) | diag_cause_bit(DIAG_LEG_FLEXIBILITY), &so);
    CHECK(mdl_spider_create(&sp, &so, &r->final_model, &err) == EMA_OK,
          "a split body with flexible legs builds (%s)", err.message);
    char p1[4200], p2[4200];
    snprintf(p1, sizeof p1, "%.4000s/two.json", dir);
    snprintf(p2, sizeof p2, "%.4000s/two2.json", dir);
    diag_result *back = NULL;
    CHECK(write_result(r, p1, &err) && diag_result_read(p1, &back, &err) == EMA_OK,
          "two causes are written and read (%s)", err.message);
    if (back) {
        CHECK(write_result(back, p2, &err) && tmpdir_same_text(p1, p2),
              "they round-trip byte for byte");
        CHECK(back->ncause == 2 && back->causes[1] == DIAG_LEG_FLEXIBILITY && back->nstep == 3 &&
                  back->step[2].adopted == -1 && back->final_model &&
                  back->final_gain.frf_reduction == 0.875,
              "causes, steps and the final model survive");
        char *t = NULL;
        CHECK(diag_result_table(back, &t, &err) == EMA_OK && t &&
                  strstr(t, "causes: body-split, then leg-flexibility") &&
                  strstr(t, "step 2, on body-split") &&
                  strstr(t, "body-split + leg-flexibility") && strstr(t, "87.5% lower"),
              "the table names both causes, the steps and the final model");
        free(t);
    }
    diag_result_free(back);
    static const struct {
        const char *anchor, *from, *to, *key;
    } bad[] = {
        {"\"causes\"", "\"leg-flexibility\"", "\"body-split\"", "causes"},
        {"\"causes\"", "\"leg-flexibility\"", "\"none\"", "causes"},
        {"\"extended\"", "\"body-split + leg-flexibility\"", "\"leg-flexibility\"",
         "extended.name"},
        {"\"steps\"", "\"step\": 2", "\"step\": 3", "steps[1].step"},
        {"\"steps\"", "\"adopted\": \"leg-flexibility\"", "\"adopted\": null", "adopted"},
        {"\"step\": 3", "\"model\": \"body-split + leg-flexibility\"", "\"model\": \"baseline\"",
         "steps[2].model"},
        {"\"remaining\"", "\"model\": \"body-split + leg-flexibility\"", "\"model\": \"body-split\"",
         "remaining.model"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof *bad; i++) {
        CHECK(write_result(r, p1, &err), "written");
        int edited = edit_file(p1, bad[i].anchor, bad[i].from, bad[i].to);
        ema_error_clear(&err);
        ema_status st = read_diag(p1, &err);
        CHECK(edited && st == EMA_ERANGE && strstr(err.message, bad[i].key) &&
                  strstr(err.file, "two.json"),
              "case %zu (%s -> %s) refused naming %s: %s", i, bad[i].from, bad[i].to, bad[i].key,
              err.message);
    }
    diag_result_free(r);
}

int main(void)
{
    uint64_t rng = th_seed("test_diag_json", 14);
    char dir[4096];
    if (tmpdir_make("ema_test_diag_json", dir, sizeof dir) != 0) {
        CHECK(0, "temporary folder");
        return th_done();
    }
    test_round_trip(dir);
    test_located(dir);
    test_two_causes(dir);
    test_z(&rng);
    tmpdir_remove(dir);
    return th_done();
}
