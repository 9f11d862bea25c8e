/* diag_forward.c - several causes at once: the forward selection that
 * follows the first adopted cause, and the exclusions every step applies.
 *
 * Design.  Real animals depart from the lumped model in more than one way.
 * Once a cause is adopted, the model adopted so far (the baseline plus the
 * causes found) becomes the reference of the next step: every remaining
 * candidate is added to it as a part of the model (a split body whose
 * legs are flexible, not a new catch-all), fitted the same way to the
 * training repeats from the adopted model's values, scored on the held-out
 * repeat, and tested against the null distribution of its gain built from
 * the adopted model (the same linearised bootstrap of the measured repeat
 * noise).  The rule is the first step's (diag_decide): significant at
 * alpha / candidates, removing min_gain of the adopted model's excess and
 * at least min_gain_noise of the noise floor, no rival nearly as good, its
 * own extension inside its bounds.  The search stops when nothing
 * qualifies, when the adopted model is so near the noise floor that no
 * candidate could gain the min_gain_noise x F the rule asks for, or after
 * DIAG_MAX_CAUSES causes.
 *
 * Error control.  A step's null is the model adopted so far, so when that
 * model already holds every real effect, the next step adopts a cause the
 * spider does not have with probability at most alpha.  Only one step can
 * be the first whose starting model holds them all, so the chance that the
 * named causes include one beyond a complete set is at most alpha over the
 * whole search (docs/diagnosis.md "Several causes").
 */
#include "diag_impl.h"

#include "ema_pool.h"
#include "fit_calib.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* An extension's material bound disqualifies it only when letting the
 * parameter through would lower the training cost by more than this share
 * of what the extension gains over the model it extends.  Below it the
 * verdict does not rest on the bound: a parameter the test barely excites
 * (a split body's roll inertias and pedicel roll spring under equal input)
 * drifts onto its bound while the extension explains the data with the
 * rest (docs/diagnosis.md, finding F8). */
static const double EXT_BOUND_SHARE = 0.1;

/* A side that differs from the other changes every leg on it: when one
 * leg's points hold more than this share of the bilateral candidate's
 * held-out gain, what it found is that leg (a leg off the plate, say), an
 * effect on no list, not a bilateral asymmetry. */
static const double SIDE_LEG_SHARE_MAX = 0.5;

/* 1 when a parameter of the candidate's extension (a role the model it
 * extends, `from`, lacks) ended on a bound that matters: material, and
 * worth more than EXT_BOUND_SHARE of the extension's gain in training
 * cost.  A material bound on a parameter it shares with `from` (the roll
 * inertia, say) is a shortcoming of the shared part, reported in the
 * candidate's calibration but no evidence against the extension. */
static int extension_on_bound(const model_run *mr, const model_run *from, char *why, size_t n)
{
    const fit_calib_result *r = mr->r;
    double gain = from->r->cost - r->cost;
    for (int k = 0; k < r->nfree; k++) {
        if (!r->bound_material[k])
            continue;
        const mdl_param *pi = mdl_param_info(mr->m, r->free_index[k]);
        if (mdl_param_find_role(from->m, &pi->role) < 0 &&
            !(r->bound_drop[k] <= EXT_BOUND_SHARE * gain)) {
            snprintf(why, n, "its extension's %s ended on its %s bound, which costs it more than "
                     "%.0f %% of its gain", pi->name, r->on_bound[k] > 0 ? "upper" : "lower",
                     100 * EXT_BOUND_SHARE);
            return 1;
        }
    }
    return 0;
}

/* Legs bend when the points along a leg do not move as one: below this
 * spread along every leg in every identified shape (a fraction of the
 * shape's size there) they do, and a flexible leg can only be taking up
 * misfit of another kind. */
static const double LEG_SPREAD_MIN = 0.05;

static int legs_move_as_one(const fit_inputs *in)
{
    return diag_along_leg_spread_max(in) < LEG_SPREAD_MIN;
}

int diag_excluded(const diag_params *p, const fit_inputs *in, const diag_split *s,
                  diag_candidate ci, const model_run *mr, const model_run *from, char *why,
                  size_t n)
{
    why[0] = 0;
    if (extension_on_bound(mr, from, why, n))
        return 1;
    if (ci == DIAG_LEG_FLEXIBILITY) {
        double spread = diag_along_leg_spread_max(in);
        if (legs_move_as_one(in)) {
            snprintf(why, n, "the identified shapes move as one along every leg (largest "
                     "spread %.3f, below %.2f): no leg bends", spread, LEG_SPREAD_MIN);
            return 1;
        }
        return 0;
    }
    if (ci != DIAG_BILATERAL_ASYMMETRY)
        return 0;
    int leg;
    double share = diag_leg_gain_share(in, s, from->e_pt, mr->e_pt, &leg);
    diag_say(p, "diagnose: %s: %.0f %% of its held-out gain on leg %c", mr->name, 100 * share,
             leg >= 0 ? 'A' + leg : '-');
    if (share <= SIDE_LEG_SHARE_MAX)
        return 0;
    snprintf(why, n, "one leg (%c) holds %.0f %% of its held-out gain: a side changes every leg "
             "on it", 'A' + leg, 100 * share);
    return 1;
}

void diag_step_record(diag_step *st, const diag_params *p, double F, const model_run *from,
                      unsigned start_set, const model_run *runs, const int *tried,
                      const int *ok, char (*excluded)[192])
{
    double E[DIAG_NCANDIDATES], pv[DIAG_NCANDIDATES];
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++)
        E[ci] = runs[ci].E_test, pv[ci] = runs[ci].pval;
    st->start_set = start_set;
    st->E_start = from->E_test;
    st->E_start_over_noise = F > 0 ? from->E_test / F : 0;
    st->ntry = 0;
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++) {
        if (!tried[ci])
            continue;
        const model_run *mr = &runs[ci];
        diag_try *t = &st->tried[st->ntry++];
        memset(t, 0, sizeof *t);
        t->cand = ci;
        t->ok = mr->st == EMA_OK;
        if (!t->ok) {
            snprintf(t->message, sizeof t->message, "%s", mr->message);
            continue;
        }
        t->E_heldout = mr->E_test;
        t->E_over_noise = F > 0 ? mr->E_test / F : 0;
        t->explained = mr->explained;
        t->gain_heldout = from->E_test - mr->E_test;
        t->z = mr->z;
        t->p_value = mr->pval;
        t->extra_parameters = mr->nparam - from->nparam;
        t->qualifies = diag_qualifies(p, from->E_test, F, ok, E, pv, ci);
        snprintf(t->excluded, sizeof t->excluded, "%s", excluded[ci]);
    }
}

/* The starts of one step, longest first (as the first step's order), so
 * that the last to start is a short one. */
static const diag_candidate step_order[] = {DIAG_FREQ_DAMPING, DIAG_LEG_FLEXIBILITY,
                                            DIAG_BODY_SPLIT, DIAG_BILATERAL_ASYMMETRY,
                                            DIAG_NON_UNIFORM_INPUT};

typedef struct {
    const diag_forward_in *fi;
    unsigned have;
    const model_run *from;
    int n;
    diag_candidate ci[2 * DIAG_NCANDIDATES];
    int k[2 * DIAG_NCANDIDATES];
    diag_start starts[DIAG_NCANDIDATES][2];
} step_jobs;

static void step_job(int i, void *user)
{
    step_jobs *j = user;
    const diag_forward_in *fi = j->fi;
    diag_fit_start_on(&j->starts[j->ci[i]][j->k[i]], j->have, j->ci[i], j->k[i], j->from->m,
                      fi->plain->m, fi->in, fi->s, fi->d, fi->cp);
}

/* Every candidate not in have, added to the model `from` (which holds
 * have), fitted and scored into runs[] (the others marked not tried). */
static ema_status fit_step(const diag_forward_in *fi, unsigned have, const model_run *from,
                           model_run *runs, int *tried, ema_error *err)
{
    step_jobs *j = calloc(1, sizeof *j);
    if (!j)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for the diagnosis");
    j->fi = fi, j->have = have, j->from = from;
    for (size_t i = 0; i < sizeof step_order / sizeof *step_order; i++) {
        diag_candidate ci = step_order[i];
        /* flexible legs on legs that move as one could not be adopted
         * whatever they gained (diag_excluded): after the first step, whose
         * table shows what they would gain, they are not fitted */
        tried[ci] = !(have & diag_cause_bit(ci)) &&
                    !(ci == DIAG_LEG_FLEXIBILITY && legs_move_as_one(fi->in));
        for (int k = 0; tried[ci] && k < diag_candidate_starts(ci); k++)
            j->ci[j->n] = ci, j->k[j->n++] = k;
    }
    ema_pool_run(j->n, step_job, j);
    ema_status st = EMA_OK;
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++) {
        model_run *mr = &runs[ci];
        memset(mr, 0, sizeof *mr);
        if (!tried[ci]) {
            mr->st = EMA_EARG;
            snprintf(mr->message, sizeof mr->message, "already adopted");
            continue;
        }
        diag_keep_start(mr, &j->starts[ci][0],
                        diag_candidate_starts((diag_candidate)ci) > 1 ? &j->starts[ci][1] : NULL);
        if (mr->st == EMA_ENOMEM && st == EMA_OK)
            st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "diagnose: %s: %s", mr->name,
                               mr->message);
        if (mr->st != EMA_OK)
            continue;
        mr->z = diag_improvement_z(from->e_pt, mr->e_pt, fi->s->test_ok, fi->in->npoint);
        double X = from->E_test - fi->s->F;
        mr->explained = X > 0 ? (from->E_test - mr->E_test) / X : 0;
        diag_say(fi->p, "diagnose: %-40s held-out %.4g (%.2f x noise), explains %.0f%% of what "
                 "is left, z %.1f", mr->name, mr->E_test, mr->E_test / fi->s->F,
                 100 * mr->explained, mr->z);
    }
    free(j);
    return st;
}

/* One step on top of `from` (holding the causes in have): fit, test, decide.
 * st: the step's record; *adopt: the candidate adopted or -1, its run moved
 * into *next. */
static ema_status forward_step(const diag_forward_in *fi, unsigned have, const model_run *from,
                               int number, diag_step *st, int *adopt, int *rival,
                               model_run *next, ema_error *err)
{
    const diag_params *p = fi->p;
    double F = fi->s->F;
    model_run runs[DIAG_NCANDIDATES];
    int tried[DIAG_NCANDIDATES], ok[DIAG_NCANDIDATES];
    char excluded[DIAG_NCANDIDATES][192];
    *adopt = *rival = -1;
    ema_status s = fit_step(fi, have, from, runs, tried, err);
    if (s == EMA_OK)
        s = diag_null_test(p, fi->in, fi->s, from, runs, err);
    if (s != EMA_OK)
        goto out;
    double E[DIAG_NCANDIDATES], pv[DIAG_NCANDIDATES];
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++) {
        excluded[ci][0] = 0;
        ok[ci] = tried[ci] && runs[ci].st == EMA_OK &&
                 !diag_excluded(p, fi->in, fi->s, (diag_candidate)ci, &runs[ci], from,
                                excluded[ci], sizeof excluded[ci]);
        E[ci] = runs[ci].E_test, pv[ci] = runs[ci].pval;
    }
    int best;
    const char *why;
    int v = diag_decide(p, from->E_test, F, DIAG_NCANDIDATES, ok, E, pv, &best, &why);
    diag_step_record(st, p, F, from, have, runs, tried, ok, excluded);
    char model[96];
    diag_set_name(have, model, sizeof model);
    if (v >= 0) {
        *adopt = v;
        snprintf(st->outcome, sizeof st->outcome, "%s adopted on top of %s: its held-out gain is "
                 "beyond what it gains on noise alone and removes %.0f %% of what that model "
                 "leaves", diag_candidate_name((diag_candidate)v), model,
                 100 * runs[v].explained);
        *next = runs[v];
        memset(&runs[v], 0, sizeof runs[v]);
    } else if (best >= 0 && diag_qualifies(p, from->E_test, F, ok, E, pv, best)) {
        /* a tie: the better on trial (diag_forward) */
        *adopt = best;
        *rival = diag_rival(p, from->E_test, F, DIAG_NCANDIDATES, ok, E, pv, best);
        snprintf(st->outcome, sizeof st->outcome, "on top of %s, %s and %s gain about as much; "
                 "%s adopted on trial: it stays if %s still qualifies on top of it",
                 model, diag_candidate_name((diag_candidate)best),
                 diag_candidate_name((diag_candidate)*rival),
                 diag_candidate_name((diag_candidate)best),
                 diag_candidate_name((diag_candidate)*rival));
        *next = runs[best];
        memset(&runs[best], 0, sizeof runs[best]);
    } else {
        snprintf(st->outcome, sizeof st->outcome, "nothing adopted on top of %s: no candidate "
                 "gains beyond what it would on noise alone and removes enough of what is left",
                 model);
    }
    diag_say(p, "diagnose: step %d: %s", number, st->outcome);
out:
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++)
        diag_free_run(&runs[ci]);
    return s;
}

/* 1 when step st tried candidate c and c qualified under the rule. */
static int qualified_in(const diag_step *st, int c)
{
    for (int i = 0; i < st->ntry; i++)
        if (st->tried[i].cand == c)
            return st->tried[i].qualifies;
    return 0;
}

/* Withdraw the cause adopted on trial at step k: the rival it tied with no
 * longer qualifies on top of it, so the two explain the same thing. */
static void withdraw(diag_result *r, int k, int rival)
{
    diag_step *st = &r->step[k];
    char model[96];
    diag_set_name(st->start_set, model, sizeof model);
    snprintf(st->outcome, sizeof st->outcome, "on top of %s, %s and %s gain about as much, and "
             "%s no longer qualifies on top of %s: the two explain the same thing and the data "
             "cannot tell them apart, so neither is adopted", st->start_set ? model : "the baseline",
             diag_candidate_name((diag_candidate)st->adopted),
             diag_candidate_name((diag_candidate)rival), diag_candidate_name((diag_candidate)rival),
             diag_candidate_name((diag_candidate)st->adopted));
    st->adopted = -1;
    r->ncause = k;
    r->nstep = k + 1;
}

ema_status diag_forward(const diag_forward_in *fi, const model_run *first, int first_rival,
                        diag_result *r, model_run *final, ema_error *err)
{
    const diag_params *p = fi->p;
    double F = fi->s->F;
    const model_run *cur = first;
    unsigned have = diag_cause_bit((diag_candidate)r->causes[0]);
    model_run prev = {0}; /* the model before the last one adopted */
    int rival = first_rival, trial_step = 0, undo = 0;
    memset(final, 0, sizeof *final);
    ema_status st = EMA_OK;
    for (;;) {
        int room = r->ncause < p->max_causes && r->ncause < DIAG_MAX_CAUSES &&
                   r->nstep < DIAG_MAX_CAUSES;
        /* at the noise: no candidate could gain the min_gain_noise x F the
         * rule asks for, so none is fitted */
        int at_noise = cur->E_test - F < p->min_gain_noise * F;
        if (at_noise)
            diag_say(p, "diagnose: %s is at the noise (%.2f x): nothing left to explain",
                     cur->name, cur->E_test / F);
        if (!room || at_noise) {
            /* a trial not yet resolved cannot stand: its rival had no room */
            if (rival >= 0)
                withdraw(r, trial_step, rival), undo = 1;
            break;
        }
        model_run next;
        int adopt, tie, k = r->nstep;
        st = forward_step(fi, have, cur, k + 1, &r->step[k], &adopt, &tie, &next, err);
        if (st != EMA_OK)
            break;
        r->step[r->nstep++].adopted = adopt;
        if (rival >= 0 && !qualified_in(&r->step[k], rival)) {
            if (adopt >= 0)
                diag_free_run(&next);
            withdraw(r, trial_step, rival), undo = 1;
            break;
        }
        rival = tie, trial_step = k;
        if (adopt < 0)
            break;
        r->causes[r->ncause++] = adopt;
        have |= diag_cause_bit((diag_candidate)adopt);
        diag_free_run(&prev);
        prev = *final;
        *final = next;
        cur = final;
    }
    /* a withdrawn trial after the first step was the last model adopted:
     * the final model is the one before it (none: the first step's) */
    if (undo && trial_step >= 1) {
        diag_free_run(final);
        *final = prev;
        memset(&prev, 0, sizeof prev);
    }
    diag_free_run(&prev);
    return st;
}

/* The reason of a cause named over a baseline that ended on a physical
 * bound: the bound is evidence that the baseline cannot describe this
 * spider, not a failure of the diagnosis. */
void diag_bound_evidence(const diag_work *w, char *buf, size_t n)
{
    fit_bound_report rep;
    fit_bound_report_make(w->base.r, w->base.m, &rep);
    char which[256] = "";
    size_t at = 0;
    for (int i = 0; i < rep.n && at < sizeof which; i++)
        if (rep.p[i].material)
            at += (size_t)snprintf(which + at, sizeof which - at, "%s%s at its %s bound",
                                   at ? ", " : "", rep.p[i].name,
                                   rep.p[i].side > 0 ? "upper" : "lower");
    snprintf(buf, n, "the candidate's held-out gain is beyond what it gains on noise alone and "
             "removes enough of the baseline's excess error; the baseline cannot describe this "
             "spider within physical limits (%s), which is evidence for the extension",
             at ? which : "parameters on their bounds");
}

/* The first step's exclusions as the record wants them. */
static char (*excluded_of(const diag_result *r, char (*excl)[192]))[192]
{
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++)
        memcpy(excl[ci], r->cand[ci].excluded, sizeof excl[ci]);
    return excl;
}

/* What the final adopted model (last: its run) still misses, and with two
 * or more causes its own figures against the baseline. */
static void describe_final(const diag_work *w, diag_result *r, const model_run *last)
{
    r->has_remaining = 1;
    r->remaining.E_heldout = last->E_test;
    r->remaining.E_over_noise = w->s.F > 0 ? last->E_test / w->s.F : 0;
    diag_locate_failures(w->in, &w->s, last, &r->remaining.where);
    if (r->ncause < 2)
        return;
    snprintf(r->final_name, sizeof r->final_name, "%s", last->name);
    diag_errors_of(last, w->in, &w->s, &r->final_errors);
    diag_gain_of(&w->base, last, w->in, &r->final_gain);
    /* last's own explained and z are against the model it extended; the
     * final model's gain is against the baseline */
    double X = w->base.E_test - w->s.F;
    r->final_gain.explained = X > 0 ? (w->base.E_test - last->E_test) / X : 0;
    r->final_gain.z = diag_improvement_z(w->base.e_pt, last->e_pt, w->s.test_ok, w->in->npoint);
    fit_bound_report_make(last->r, last->m, &r->final_calibration);
}

/* A tie at the first step (two candidates qualify, the second nearly as
 * good) is also what two real effects at once look like: the better is
 * adopted on trial, and the tie is resolved when the other still
 * qualifies on top of it; otherwise the two explain the same thing, the
 * data cannot tell them apart and the verdict stays unexplained
 * (diag_forward). */
ema_status diag_search_causes(diag_work *w, diag_result *r, const int *okc, int rival,
                              const char **why, char *resolved, size_t n, ema_error *err)
{
    char excl[DIAG_NCANDIDATES][192];
    int all_tried[DIAG_NCANDIDATES];
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++)
        all_tried[ci] = 1;
    int on_trial = r->verdict < 0 && rival >= 0 && r->located_leg < 0;
    int first = r->verdict >= 0 ? r->verdict : on_trial ? r->best : -1;
    diag_step_record(&r->step[0], &w->p, w->s.F, &w->base, 0, w->cand, all_tried, okc,
                     excluded_of(r, excl));
    r->step[0].adopted = first;
    snprintf(r->step[0].outcome, sizeof r->step[0].outcome, "%s", *why);
    r->nstep = 1;
    if (first < 0)
        return EMA_OK;
    r->causes[0] = first;
    r->ncause = 1;
    model_run final = {0};
    diag_forward_in fi = {&w->p, &w->cp, w->in, &w->s, &w->d, &w->base};
    ema_status st = diag_forward(&fi, &w->cand[first], on_trial ? rival : -1, r, &final, err);
    if (st == EMA_OK && r->ncause == 0) {
        /* the first step's tie stands: unexplained, as the rule says */
        diag_say(&w->p, "diagnose: %s no longer qualifies on top of %s: the tie stands",
                 diag_candidate_name((diag_candidate)rival),
                 diag_candidate_name((diag_candidate)first));
        snprintf(r->step[0].outcome, sizeof r->step[0].outcome, "%s", *why);
        diag_free_run(&final);
        return EMA_OK;
    }
    if (st == EMA_OK && on_trial) {
        r->verdict = first;
        if (w->base.r->n_on_bound > 0)
            diag_bound_evidence(w, resolved, n);
        else
            snprintf(resolved, n, "%s and %s both gain beyond what they gain on noise alone and "
                     "remove enough of the baseline's excess error, and %s still qualifies on "
                     "top of %s: two effects at once, not one the data cannot place",
                     diag_candidate_name((diag_candidate)first),
                     diag_candidate_name((diag_candidate)rival),
                     diag_candidate_name((diag_candidate)rival),
                     diag_candidate_name((diag_candidate)first));
        *why = resolved;
        snprintf(r->step[0].outcome, sizeof r->step[0].outcome, "%s", resolved);
    }
    if (st == EMA_OK)
        describe_final(w, r, final.m ? &final : &w->cand[first]);
    if (final.m)
        r->final_model = final.m, final.m = NULL;
    diag_free_run(&final);
    return st;
}
