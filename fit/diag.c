/* diag.c - diagnosis: where the baseline fails, which extension explains
 * it, and by how much it helps on held-out data.
 *
 * Design.  Held-out data: for every point with at least two accepted
 * repeats the last accepted repeat is the TEST set and the mean of the
 * others the TRAINING set (frf_repeats.uff); points with one repeat train
 * only.  Every model (the baseline and each candidate: the baseline plus
 * one extension, built by the model library's spider builder) is fitted
 * the same way (fit_calib, same objectives and settings) to the training
 * FRFs and the identified modes, starting from the calibrated baseline's
 * values, and judged by its held-out error
 *   E = mean over test points of sum_k w_k |log(H_model / H_test)|^2 / sum_k w_k
 * with w = g / (1 - g) from the coherence of the training repeats (never
 * of the test repeat: fit_heldout.h says why).  The repeat-to-repeat noise sets
 * the floor: a model equal to the truth would score about
 *   F = mean_o n_o / (n_o + 1) * e(H_train, H_test)
 * (n_o training repeats), since the test repeat carries one repeat's noise
 * and the training mean 1/n_o of it.  Decision (docs/diagnosis.md):
 *   - the candidate with the lowest E wins if it removes at least min_gain
 *     of the baseline's excess X = E_base - F, its held-out gain is beyond
 *     what it gains on noise alone (p-value from a parametric bootstrap at
 *     most alpha / candidates) and at least min_gain_noise of the noise
 *     floor;
 *   - else "none" when X <= tau_none F (the baseline is as good as the
 *     noise and the richness no candidate captures allow), else
 *     "unexplained";
 *   - whatever the above gave, "unexplained" naming the leg when freeing
 *     one leg's own contact would take most of the baseline's misfit by
 *     softening it (a leg off the plate: a located residual, on no
 *     candidate list, that the candidates would otherwise take).
 * Extra parameters are not rewarded for their own sake: they must lower the
 * error on a repeat the fit never saw, by a margin set by the noise.
 * Locating the failure uses the baseline's held-out misfit per group of
 * points and per frequency range, and model-free patterns of the
 * identified shapes and measured FRFs (rigidity of the body points,
 * left-right differences, spread along each leg, roll content) together
 * with the trend of the damping error with frequency.
 *
 * Files: this one runs the diagnosis (diag_run) and decides; diag_cand.c
 * holds the split and the candidates (one independent unit each);
 * diag_locate.c where the baseline fails; diag_json.c diagnosis.json and
 * the table.
 */
#include "diag_impl.h"

#include "ema_input.h"
#include "ema_pool.h"
#include "fit_stage.h"

#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>



static const char *const cand_names[DIAG_NCANDIDATES] = {
    "body-split", "bilateral-asymmetry", "frequency-dependent-damping", "leg-flexibility",
    "non-uniform-input"};

const char *diag_candidate_name(diag_candidate c)
{
    return (c >= 0 && c < DIAG_NCANDIDATES) ? cand_names[c] : "?";
}

/* One candidate's extension on top of options o (each sets its own part
 * of the builder, so extensions combine: a split body with flexible legs). */
static void add_extension(diag_candidate c, mdl_spider_options *o)
{
    switch (c) {
    case DIAG_BODY_SPLIT:
        o->body_split = 1;
        break;
    case DIAG_BILATERAL_ASYMMETRY:
        /* one side against the other, not every leg on its own: separate
         * legs also take up a lifted leg, a tilted plate and the few percent
         * legs scatter by (docs/diagnosis.md, finding F6) */
        o->side_factors = 1;
        break;
    case DIAG_FREQ_DAMPING:
        /* no law family assumed: the springs and dampers of the joints,
         * and of the contacts, vary smoothly in log-frequency (a power law
         * cannot follow a loss that peaks in the band: finding F10) */
        o->law = MDL_LAW_LOGFREQ;
        break;
    case DIAG_LEG_FLEXIBILITY:
        o->leg_segments = 2;
        break;
    case DIAG_NON_UNIFORM_INPUT:
        /* the plate's field to second order: a tilt and a bend (a dish
         * alone is no gradient, and took a split body's place) */
        o->base_gradient = 2;
        break;
    case DIAG_NCANDIDATES:
        break;
    }
}

void diag_set_options(unsigned set, mdl_spider_options *o)
{
    mdl_spider_default_options(o);
    for (int c = 0; c < DIAG_NCANDIDATES; c++)
        if (set & diag_cause_bit((diag_candidate)c))
            add_extension((diag_candidate)c, o);
}

void diag_candidate_options(diag_candidate c, mdl_spider_options *o)
{
    diag_set_options(diag_cause_bit(c), o);
}

void diag_set_name(unsigned set, char *buf, size_t n)
{
    size_t at = 0;
    buf[0] = 0;
    for (int c = 0; c < DIAG_NCANDIDATES && at < n; c++)
        if (set & diag_cause_bit((diag_candidate)c))
            at += (size_t)snprintf(buf + at, n - at, "%s%s", at ? " + " : "",
                                   diag_candidate_name((diag_candidate)c));
}

void diag_say(const diag_params *p, const char *fmt, ...)
{
    if (!p->progress)
        return;
    char line[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    p->progress(line, p->progress_user);
}

/* A candidate whose training cost is below this fraction of the baseline's
 * triggers a refit of the baseline from the candidate's nearest baseline. */
static const double REFIT_COST_RATIO = 0.9;
/* ... and the refitted baseline replaces the old one when its cost is lower
 * by more than this fraction (a difference of rounding is no better fit). */
static const double REFIT_MIN_GAIN = 1e-6;

/* A task of the candidates' pool: start k of candidate ci
 * (diag_fit_start), or with k = FINISH the candidate from its starts and
 * the baseline refit it may ask for (refit_baseline). */
typedef struct {
    diag_candidate ci;
    int k;
} cand_unit;
enum { FINISH = 2 };

/* The tasks in the order they are handed to the threads: the longest
 * starts first (longest-processing-time order, by their CPU times on
 * GP-001), so that the last task to start is a short one, and each
 * finish after its candidate's starts, where on GP-001 they no longer
 * run: a finish waits for its starts, which, handed out before it, are
 * running or done (no start waits, so none can wait on a finish). */
static const cand_unit unit_order[] = {
    {DIAG_FREQ_DAMPING, 0},             {DIAG_LEG_FLEXIBILITY, 0},
    {DIAG_LEG_FLEXIBILITY, 1},          {DIAG_BODY_SPLIT, 1},
    {DIAG_BODY_SPLIT, 0},               {DIAG_LEG_FLEXIBILITY, FINISH},
    {DIAG_BODY_SPLIT, FINISH},          {DIAG_BILATERAL_ASYMMETRY, 0},
    {DIAG_NON_UNIFORM_INPUT, 0},        {DIAG_FREQ_DAMPING, FINISH},
    {DIAG_BILATERAL_ASYMMETRY, FINISH}, {DIAG_NON_UNIFORM_INPUT, FINISH}};
enum { NUNIT = sizeof unit_order / sizeof unit_order[0] };

const mdl_model *diag_extended_model(const diag_result *r)
{
    return r->ncause >= 2 ? r->final_model : r->best >= 0 ? r->cand[r->best].model : NULL;
}

const diag_errors *diag_extended_errors(const diag_result *r)
{
    return r->ncause >= 2 ? &r->final_errors : r->best >= 0 ? &r->cand[r->best].errors : NULL;
}

const diag_gain *diag_extended_gain(const diag_result *r)
{
    return r->ncause >= 2 ? &r->final_gain : r->best >= 0 ? &r->cand[r->best].gain : NULL;
}

const char *diag_extended_name(const diag_result *r)
{
    return r->ncause >= 2 ? r->final_name
           : r->best >= 0 ? diag_candidate_name((diag_candidate)r->best)
                          : "";
}

const char *diag_verdict_name(int verdict)
{
    return verdict >= 0 ? diag_candidate_name((diag_candidate)verdict)
           : verdict == DIAG_NONE ? "none"
                                  : "unexplained";
}

static ema_status fit_baseline(diag_work *w, const mdl_model *start, ema_error *err)
{
    model_run *b = &w->base;
    snprintf(b->name, sizeof b->name, "baseline");
    ema_status st;
    if (start) {
        st = mdl_copy(start, &b->m, err);
    } else {
        mdl_spider_options o;
        mdl_spider_default_options(&o);
        st = fit_inputs_model(w->in, &o, &b->m, err);
    }
    if (st != EMA_OK)
        return st;
    w->cp.lsq.n_starts = w->p.baseline_starts;
    w->cp.bound_ok = fit_physical_bound_ok;
    diag_run_model(b, w->in, &w->s, &w->d, &w->cp, err);
    if (b->st != EMA_OK)
        return b->st;
    diag_say(&w->p,
        "diagnose: baseline held-out error %.4g (%.2f x noise), train %.4g, cost %.4g (%d "
        "iterations, %ld evaluations)",
        b->E_test, b->E_test / w->s.F, b->E_train, b->r->cost, b->r->lsq.iterations,
        b->r->lsq.n_evals);
    return EMA_OK;
}

/* A candidate fitting the training data this much better than the
 * baseline asks for a refit of the baseline from it (refit_baseline). */
static int asks_refit(const diag_work *w, int ci)
{
    return w->cand[ci].st == EMA_OK && !w->cand[ci].projected &&
           w->cand[ci].r->cost < REFIT_COST_RATIO * w->base.r->cost;
}

/* The baseline refitted from candidate ci into w->pre[ci], reading only
 * the baseline and that candidate; pre_made[ci]: whether the start could
 * be copied (else refit_baseline makes it). */
static void prefit_baseline(diag_work *w, int ci)
{
    model_run *alt = &w->pre[ci];
    memcpy(alt->name, w->base.name, sizeof alt->name);
    ema_error_clear(&w->pre_err[ci]);
    if (mdl_copy(w->base.m, &alt->m, &w->pre_err[ci]) != EMA_OK)
        return;
    diag_project_to_baseline(alt->m, w->cand[ci].m);
    diag_run_model(alt, w->in, &w->s, &w->d, &w->bcp, &w->pre_err[ci]);
    w->pre_made[ci] = 1;
}

/* Candidate fits as independent tasks: task i runs unit[i], a start into
 * its own slot of starts, reading only shared inputs (diag_fit_start), or
 * a finish into out[ci] (and with prefit set, w->pre[ci]) once done[ci]
 * says the candidate's starts have all run. */
typedef struct {
    const cand_unit *unit;
    diag_start (*starts)[2]; /* [DIAG_NCANDIDATES][start] */
    model_run *out;
    diag_work *w;
    int prefit;
    int done[DIAG_NCANDIDATES];
    pthread_mutex_t lock;
    pthread_cond_t ran;
} cand_jobs;

static void cand_job(int i, void *user)
{
    cand_jobs *j = user;
    const cand_unit *u = &j->unit[i];
    diag_work *w = j->w;
    int ci = u->ci, ns = diag_candidate_starts(u->ci);
    if (u->k != FINISH) {
        diag_fit_start(&j->starts[ci][u->k], u->ci, u->k, w->base.m, w->in, &w->s, &w->d, &w->cp);
        pthread_mutex_lock(&j->lock);
        j->done[ci]++;
        pthread_cond_broadcast(&j->ran);
        pthread_mutex_unlock(&j->lock);
        return;
    }
    pthread_mutex_lock(&j->lock);
    while (j->done[ci] < ns)
        pthread_cond_wait(&j->ran, &j->lock);
    pthread_mutex_unlock(&j->lock);
    diag_keep_start(&j->out[ci], &j->starts[ci][0], ns > 1 ? &j->starts[ci][1] : NULL);
    if (j->prefit && asks_refit(w, ci))
        prefit_baseline(w, ci);
}

/* Every candidate ci with todo[ci] set, from the current baseline, on the
 * thread pool, into out[ci] (prefit: out is w->cand, and the baseline
 * refits it asks for are made too); EMA_ENOMEM when a fit ran out of
 * memory: that is no failure of the candidate to report in
 * diagnosis.json, and the diagnosis cannot go on without it. */
static ema_status run_candidates(diag_work *w, const int *todo, model_run *out, int prefit,
                                 ema_error *err)
{
    w->cp.lsq.n_starts = w->p.candidate_starts;
    w->cp.bound_ok = diag_extension_bound_ok;
    w->bcp = w->cp;
    w->bcp.lsq.n_starts = w->p.baseline_starts;
    w->bcp.bound_ok = fit_physical_bound_ok;
    cand_unit unit[NUNIT];
    int n = 0;
    for (int i = 0; i < NUNIT; i++)
        if (todo[unit_order[i].ci])
            unit[n++] = unit_order[i];
    diag_start starts[DIAG_NCANDIDATES][2];
    memset(starts, 0, sizeof starts);
    cand_jobs jobs = {.unit = unit, .starts = starts, .out = out, .w = w, .prefit = prefit};
    pthread_mutex_init(&jobs.lock, NULL);
    pthread_cond_init(&jobs.ran, NULL);
    ema_pool_run(n, cand_job, &jobs);
    pthread_mutex_destroy(&jobs.lock);
    pthread_cond_destroy(&jobs.ran);
    ema_status st = EMA_OK;
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++)
        if (todo[ci] && out[ci].st == EMA_ENOMEM && st == EMA_OK)
            st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "diagnose: %s: %s", out[ci].name,
                               out[ci].message);
    return st;
}

/* Every candidate from the current baseline. */
static ema_status fit_candidates(diag_work *w, ema_error *err)
{
    int todo[DIAG_NCANDIDATES];
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++)
        todo[ci] = 1;
    ema_status st = run_candidates(w, todo, w->cand, 1, err);
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++)
        if (w->cand[ci].st != EMA_OK)
            diag_say(&w->p, "diagnose: %s: fit failed: %s", w->cand[ci].name, w->cand[ci].message);
    return st;
}

/* A candidate contains the baseline, so one that fits the training data
 * far better may only have escaped a poor optimum of the baseline's fit
 * (multimodal calibration) rather than found an effect: refit the
 * baseline from each such candidate's nearest baseline and keep the
 * better baseline, so that no candidate is credited for the baseline's
 * bad start.  A copy that cannot be made fails the diagnosis: without it
 * the guarantee above does not hold.  The refits from the first baseline
 * were made beside the candidates' fits (cand_job); the loop uses them
 * for as long as that baseline stands (each is what it would compute). */
static ema_status refit_baseline(diag_work *w, ema_error *err)
{
    ema_status st = EMA_OK;
    for (;;) {
        int pick = -1;
        for (int ci = 0; ci < DIAG_NCANDIDATES; ci++)
            if (asks_refit(w, ci) && (pick < 0 || w->cand[ci].r->cost < w->cand[pick].r->cost))
                pick = ci;
        if (pick < 0)
            break;
        w->cand[pick].projected = 1;
        model_run alt = {0};
        ema_error aerr;
        if (!w->refits && w->pre_made[pick]) {
            alt = w->pre[pick];
            aerr = w->pre_err[pick];
            w->pre_made[pick] = 0;
            memset(&w->pre[pick], 0, sizeof w->pre[pick]);
        } else {
            memcpy(alt.name, w->base.name, sizeof alt.name);
            ema_error_clear(&aerr);
            if ((st = mdl_copy(w->base.m, &alt.m, err)) != EMA_OK)
                break;
            diag_project_to_baseline(alt.m, w->cand[pick].m);
            diag_run_model(&alt, w->in, &w->s, &w->d, &w->bcp, &aerr);
        }
        if (alt.st == EMA_ENOMEM) {
            diag_free_run(&alt);
            if (err)
                *err = aerr;
            st = EMA_ENOMEM;
            break;
        }
        /* better by more than rounding: a tie would refit every candidate */
        if (alt.st == EMA_OK && alt.r->cost < w->base.r->cost * (1 - REFIT_MIN_GAIN)) {
            diag_say(&w->p,
                "diagnose: baseline refitted from the %s fit: cost %.4g (was %.4g), held-out "
                "error %.4g (%.2f x noise)",
                w->cand[pick].name, alt.r->cost, w->base.r->cost, alt.E_test,
                alt.E_test / w->s.F);
            diag_free_run(&w->base);
            w->base = alt;
            w->refits++;
        } else {
            diag_free_run(&alt);
        }
    }
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++)
        diag_free_run(&w->pre[ci]);
    return st;
}

/* A candidate started from the old baseline may now fit worse than the
 * new one it contains: start it again from there and keep the better. */
static ema_status restart_candidates(diag_work *w, ema_error *err)
{
    if (!w->refits)
        return EMA_OK;
    int todo[DIAG_NCANDIDATES];
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++)
        todo[ci] = !(w->cand[ci].st == EMA_OK && w->cand[ci].r->cost < w->base.r->cost);
    model_run again[DIAG_NCANDIDATES];
    memset(again, 0, sizeof again);
    ema_status st = run_candidates(w, todo, again, 0, err);
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++) {
        if (!todo[ci])
            continue;
        model_run *c = &w->cand[ci];
        if (again[ci].st == EMA_OK && (c->st != EMA_OK || again[ci].r->cost < c->r->cost)) {
            again[ci].projected = c->projected;
            diag_free_run(c);
            *c = again[ci];
        } else {
            diag_free_run(&again[ci]);
        }
    }
    return st;
}

double diag_improvement_z(const double *e_base, const double *e_cand, const unsigned char *use,
                          int npoint)
{
    double sd = 0, sdd = 0;
    int n = 0;
    for (int o = 0; o < npoint; o++)
        if (use[o]) {
            double d = e_base[o] - e_cand[o];
            sd += d, sdd += d * d, n++;
        }
    if (n < 2)
        return 0;
    double mean = sd / n, var = (sdd - n * mean * mean) / (n - 1);
    double se = sqrt(var > 0 ? var / n : 0);
    return se > 0 ? mean / se : 0;
}

/* Significance of each candidate's per-point improvement on the test
 * repeat, and the share of the baseline's excess it removes. */
static void score_candidates(diag_work *w)
{
    const diag_split *s = &w->s;
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++) {
        model_run *mr = &w->cand[ci];
        if (mr->st != EMA_OK)
            continue;
        mr->z = diag_improvement_z(w->base.e_pt, mr->e_pt, s->test_ok, w->in->npoint);
        double X = w->base.E_test - s->F;
        mr->explained = X > 0 ? (w->base.E_test - mr->E_test) / X : 0;
        diag_say(&w->p,
            "diagnose: %-27s held-out %.4g (%.2f x noise), explains %.0f%% of the excess, z %.1f "
            "(train %.4g, cost %.4g, %d free, %d iterations, %ld evaluations)",
            mr->name, mr->E_test, mr->E_test / s->F, 100 * mr->explained, mr->z, mr->E_train,
            mr->r->cost, mr->r->nfree, mr->r->lsq.iterations, mr->r->lsq.n_evals);
    }
}

/* What each candidate gains when there is nothing to find. */
static ema_status null_test(diag_work *w, ema_error *err)
{
    ema_status st = diag_null_test(&w->p, w->in, &w->s, &w->base, w->cand, err);
    for (int ci = 0; ci < DIAG_NCANDIDATES && st == EMA_OK; ci++)
        if (w->cand[ci].st == EMA_OK)
            diag_say(&w->p,
                "diagnose: %-27s held-out gain %.4g, null %.1f%% quantile %.4g (mean %.3g), "
                "p-value %.4f",
                w->cand[ci].name, w->base.E_test - w->cand[ci].E_test,
                100 * (1 - w->p.alpha / DIAG_NCANDIDATES), w->cand[ci].null_q,
                w->cand[ci].null_mean, w->cand[ci].pval);
    return st;
}

void diag_errors_of(const model_run *mr, const fit_inputs *in, const diag_split *s,
                    diag_errors *e)
{
    memset(e, 0, sizeof *e);
    double sf = 0, sz = 0, sm = 0;
    int n = 0;
    e->nmode = in->nmode;
    for (int i = 0; i < in->nmode; i++) {
        const fit_pair_result *pr = &mr->pr[i];
        diag_mode_error *o = &e->mode[i];
        o->f_hz = in->f_hz[i];
        o->paired = pr->accepted;
        o->has_model = pr->model_mode >= 0;
        if (o->has_model) {
            o->f_model_hz = pr->f_model_hz;
            o->zeta_model = pr->zeta_model;
            o->f_err = pr->f_err_rel;
            o->zeta_err = pr->zeta_err_rel;
            o->mac = pr->mac;
        }
        if (pr->accepted)
            sf += fabs(pr->f_err_rel), sz += fabs(pr->zeta_err_rel), sm += pr->mac, n++;
    }
    e->paired_modes = n;
    e->mean_abs_f_err = n ? sf / n : 0;
    e->mean_abs_zeta_err = n ? sz / n : 0;
    e->mean_mac = n ? sm / n : 0;
    e->E_heldout = mr->E_test;
    e->E_train = mr->E_train;
    e->E_over_noise = s->F > 0 ? mr->E_test / s->F : 0;
    e->parameters = mr->nparam;
    e->fitted_parameters = mr->r ? mr->r->nfree : 0;
}

void diag_gain_of(const model_run *b, const model_run *x, const fit_inputs *in, diag_gain *g)
{
    memset(g, 0, sizeof *g);
    g->frf_reduction = b->E_test > 0 ? 1 - x->E_test / b->E_test : 0;
    g->explained = x->explained;
    g->z = x->z;
    double sf = 0, sz = 0, sm = 0;
    for (int i = 0; i < in->nmode; i++) {
        const fit_pair_result *pb = &b->pr[i], *px = &x->pr[i];
        /* the means compare the same modes, paired in both models */
        if (!pb->accepted || !px->accepted || pb->model_mode < 0 || px->model_mode < 0)
            continue;
        int k = g->nmode++;
        g->mode[k] = i;
        g->df[k] = fabs(pb->f_err_rel) - fabs(px->f_err_rel);
        g->dz[k] = fabs(pb->zeta_err_rel) - fabs(px->zeta_err_rel);
        g->dmac[k] = px->mac - pb->mac;
        sf += g->df[k], sz += g->dz[k], sm += g->dmac[k];
    }
    g->mean_df = g->nmode ? sf / g->nmode : 0;
    g->mean_dz = g->nmode ? sz / g->nmode : 0;
    g->mean_dmac = g->nmode ? sm / g->nmode : 0;
}

/* Move what the result keeps out of w (models, per-point errors). */
static ema_status fill_result(diag_work *w, diag_result *r, ema_error *err)
{
    const fit_inputs *in = w->in;
    size_t np = (size_t)in->npoint;
    snprintf(r->specimen, sizeof r->specimen, "%s", in->specimen);
    snprintf(r->session_id, sizeof r->session_id, "%s", in->session_id);
    r->noise_floor = w->s.F;
    r->excess = w->base.E_test - w->s.F;
    r->heldout_points = w->s.ntest;
    r->tau_none = w->p.tau_none, r->min_gain = w->p.min_gain, r->alpha = w->p.alpha;
    r->min_gain_noise = w->p.min_gain_noise;
    r->one_leg_share = w->p.one_leg_share, r->one_leg_factor = w->p.one_leg_factor;
    r->rival_share = w->p.rival_share;
    r->null_replicates = diag_null_replicates(&w->p);
    r->null_seed = w->p.null_seed;
    diag_errors_of(&w->base, in, &w->s, &r->baseline);
    fit_bound_report_make(w->base.r, w->base.m, &r->baseline_calibration);
    r->calibration_failed = r->baseline_calibration.failed;
    r->baseline_refits = w->refits;
    r->npoint = in->npoint;
    r->test_ok = malloc(np + 1);
    r->floor_pt = malloc((np + 1) * sizeof *r->floor_pt);
    if (!r->test_ok || !r->floor_pt)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for the diagnosis");
    memcpy(r->test_ok, w->s.test_ok, np);
    memcpy(r->floor_pt, w->s.floor_pt, np * sizeof *r->floor_pt);
    r->baseline_model = w->base.m, w->base.m = NULL;
    r->base_e_pt = w->base.e_pt, w->base.e_pt = NULL;
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++) {
        model_run *mr = &w->cand[ci];
        diag_cand_result *c = &r->cand[ci];
        c->ok = mr->st == EMA_OK;
        if (!c->ok) {
            snprintf(c->message, sizeof c->message, "%s", mr->message);
            continue;
        }
        c->E_heldout = mr->E_test;
        c->E_over_noise = mr->E_test / w->s.F;
        c->explained = mr->explained;
        c->z = mr->z;
        c->gain_heldout = w->base.E_test - mr->E_test;
        c->p_value = mr->pval;
        c->null_quantile = mr->null_q;
        c->null_mean_gain = mr->null_mean;
        fit_bound_report_make(mr->r, mr->m, &c->calibration);
        c->calibration_failed = c->calibration.failed;
        c->extra_parameters = mr->nparam - w->base.nparam;
        diag_errors_of(mr, in, &w->s, &c->errors);
        diag_gain_of(&w->base, mr, in, &c->gain);
        c->model = mr->m, mr->m = NULL;
        c->e_pt = mr->e_pt, mr->e_pt = NULL;
    }
    return EMA_OK;
}

/* A named cause is reported with the one-leg contact test beside it when
 * one leg's contact alone would take more than this share of the
 * baseline's misfit (no verdict changes). */
static const double ONE_LEG_NOTE_SHARE = 0.5;

/* r->reason from the rule's why and the located failures: an effect on no
 * list still has a place, so an unexplained verdict says where the
 * baseline misses most and which one leg's own contact would take most of
 * its misfit (a leg off the plate); a named cause that one leg's contact
 * would explain as well says so (a lifted leg taken for a side). */
static void compose_reason(diag_result *r, const char *why, int ruled)
{
    const diag_failures *f = &r->failures;
    double median_leg;
    int worst = diag_worst_part(f, &median_leg);
    int top = diag_contact_top(f);
    char top_factor[32] = "";
    if (top >= 0)
        diag_format_factor(f->contact_factor[top], top_factor, sizeof top_factor);
    if (r->located_leg >= 0) {
        int l = r->located_leg;
        char factor[32];
        diag_format_factor(f->contact_factor[l], factor, sizeof factor);
        snprintf(r->reason, sizeof r->reason,
                 "a located residual, on no candidate list: leg %c's own contact would take "
                 "%.0f %% of the baseline's misfit by softening its contact spring (times %s), "
                 "as a leg losing the plate would; without it the rule would have said %s",
                 'A' + l, 100 * f->contact_share[l], factor, diag_verdict_name(ruled));
    } else if (r->verdict == DIAG_UNEXPLAINED && worst >= 0) {
        const diag_group *g = &f->group[worst];
        if (top >= 0)
            snprintf(r->reason, sizeof r->reason,
                     "%s; worst on %s, %.1f times the noise (the legs' median %.1f); one leg's "
                     "own contact would take %.0f %% of the misfit: leg %c, its contact spring "
                     "times %s", why, g->name, g->ratio, median_leg,
                     100 * f->contact_share[top], 'A' + top, top_factor);
        else
            snprintf(r->reason, sizeof r->reason, "%s; worst on %s, %.1f times the noise (the "
                     "legs' median %.1f)", why, g->name, g->ratio, median_leg);
    } else if (r->verdict >= 0 && top >= 0 && f->contact_share[top] > ONE_LEG_NOTE_SHARE) {
        snprintf(r->reason, sizeof r->reason, "%s; but one leg's own contact would take %.0f %% "
                 "of the baseline's misfit as well: leg %c, its contact spring times %s",
                 why, 100 * f->contact_share[top], 'A' + top, top_factor);
    } else {
        snprintf(r->reason, sizeof r->reason, "%s", why);
    }
    if (r->ncause < 2)
        return;
    /* several causes: the first's reason stays, the later steps lead */
    char first[sizeof r->reason], later[256] = "";
    memcpy(first, r->reason, sizeof first);
    size_t at = 0;
    for (int k = 1; k < r->ncause && at < sizeof later; k++)
        at += (size_t)snprintf(later + at, sizeof later - at, "%s%s", k > 1 ? ", then " : "",
                               diag_candidate_name((diag_candidate)r->causes[k]));
    snprintf(r->reason, sizeof r->reason, "%s first, then %s on top of it, each adopted by the "
             "same rule against the model adopted before it; first step: %s",
             diag_candidate_name((diag_candidate)r->causes[0]), later, first);
}

/* The decision and the located failures, once every model is fitted. */
static ema_status conclude(diag_work *w, diag_result *r, ema_error *err)
{
    double Ec[DIAG_NCANDIDATES], zc[DIAG_NCANDIDATES];
    int okc[DIAG_NCANDIDATES];
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++) {
        /* a candidate whose own extension ended on a bound is no explanation */
        char *why_not = r->cand[ci].excluded;
        size_t nw = sizeof r->cand[ci].excluded;
        okc[ci] = w->cand[ci].st == EMA_OK &&
                  !diag_excluded(&w->p, w->in, &w->s, (diag_candidate)ci, &w->cand[ci], &w->base,
                                 why_not, nw);
        Ec[ci] = w->cand[ci].E_test;
        zc[ci] = w->cand[ci].pval;
    }
    const char *why = NULL;
    r->verdict =
        diag_decide(&w->p, w->base.E_test, w->s.F, DIAG_NCANDIDATES, okc, Ec, zc, &r->best, &why);
    char tie[400], tie_on_bound[600], bound_why[600];
    int rival = r->verdict == DIAG_UNEXPLAINED && r->best >= 0 &&
                        diag_qualifies(&w->p, w->base.E_test, w->s.F, okc, Ec, zc, r->best)
                    ? diag_rival(&w->p, w->base.E_test, w->s.F, DIAG_NCANDIDATES, okc, Ec, zc,
                                 r->best)
                    : -1;
    if (rival >= 0) {
        snprintf(tie, sizeof tie, "%s and %s are both beyond what they gain on noise alone and "
                 "remove enough of the baseline's excess error, the second at least %.0f %% of "
                 "the first's gain: the data cannot tell them apart",
                 diag_candidate_name((diag_candidate)r->best),
                 diag_candidate_name((diag_candidate)rival), 100 * w->p.rival_share);
        why = tie;
        diag_say(&w->p, "diagnose: %s and %s explain about as much", w->cand[r->best].name,
            w->cand[rival].name);
    }
    if (w->base.r->n_on_bound > 0) {
        /* never passed on silently.  A box that stops the baseline leaves
         * an excess a candidate may then explain, so with an excess beyond
         * the none zone the baseline is not adequate: the verdict is a
         * candidate that fits inside its own bounds (an effect the baseline
         * lacks pushes its parameters to their bounds) or unexplained.  A
         * baseline that reaches the none zone on a bound left nothing for a
         * candidate to take: none, with the bound reported. */
        if (r->verdict >= 0) {
            diag_bound_evidence(w, bound_why, sizeof bound_why);
            why = bound_why;
        } else if (r->verdict == DIAG_NONE) {
            why = "no candidate gains more than it would on noise alone and the baseline's "
                  "held-out error is consistent with the repeat noise, although its fit ended "
                  "with parameters on physical bounds (see baseline.calibration)";
        } else if (rival >= 0) {
            /* the tie stays the reason: it is what kept a candidate from winning */
            snprintf(tie_on_bound, sizeof tie_on_bound, "calibration failure: the baseline's "
                     "fit ended with parameters on their physical bounds (see "
                     "baseline.calibration); %s", tie);
            why = tie_on_bound;
        } else {
            r->verdict = DIAG_UNEXPLAINED;
            why = "calibration failure: the baseline's fit ended with parameters on their "
                  "physical bounds (see baseline.calibration) and no candidate explains the data";
        }
        diag_say(&w->p, "diagnose: CALIBRATION FAILURE: the baseline ended on %d bounds",
            w->base.r->n_on_bound);
    }
    diag_locate_failures(w->in, &w->s, &w->base, &r->failures);
    ema_error lerr;
    ema_status lst = diag_contact_shares(w->in, &w->d, &w->cp, w->base.m,
                                         r->failures.contact_share, r->failures.contact_factor,
                                         &lerr);
    if (lst == EMA_ENOMEM)
        return ema_error_set(err, lst, NULL, 0, "%s", lerr.message);
    /* another failure of the test leaves it out (null in the file), no verdict rests on it */
    r->failures.has_contact = lst == EMA_OK;
    r->located_leg = diag_located_leg(&r->failures, w->p.one_leg_share, w->p.one_leg_factor);
    int ruled = r->verdict;
    if (r->located_leg >= 0) {
        diag_say(&w->p, "diagnose: a located residual: leg %c's own contact", 'A' + r->located_leg);
        r->verdict = DIAG_UNEXPLAINED;
    }
    char resolved[700];
    ema_status st = diag_search_causes(w, r, okc, rival, &why, resolved, sizeof resolved, err);
    if (st != EMA_OK)
        return st;
    compose_reason(r, why, ruled);
    diag_say(&w->p, "diagnose: cause %s", diag_verdict_name(r->verdict));
    diag_find_patterns(w->in, &w->s, &w->base, &w->p.calib, &r->patterns);
    return fill_result(w, r, err);
}

ema_status diag_run(const fit_inputs *in, const mdl_model *baseline, const diag_params *pp,
                    diag_result **out, ema_error *err)
{
    *out = NULL;
    diag_work *w = calloc(1, sizeof *w);
    diag_result *r = calloc(1, sizeof *r);
    if (!w || !r) {
        free(w), free(r);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for the diagnosis");
    }
    w->p = pp ? *pp : diag_default_params();
    w->in = in;
    w->cp = w->p.calib;
    w->cp.lsq.progress = NULL; /* one line per model instead of one per start */
    ema_status st = fit_heldout_make(in, w->p.calib.coh_max, &w->s, err);
    if (st == EMA_OK) {
        diag_say(&w->p, "diagnose: %d points held out (last accepted repeat), noise floor %.4g",
            w->s.ntest, w->s.F);
        fit_inputs_data(in, w->s.Htrain, &w->d);
        st = fit_baseline(w, baseline, err);
    }
    if (st == EMA_OK)
        st = fit_candidates(w, err);
    if (st == EMA_OK)
        st = refit_baseline(w, err);
    if (st == EMA_OK)
        st = restart_candidates(w, err);
    if (st == EMA_OK) {
        score_candidates(w);
        st = null_test(w, err);
    }
    if (st == EMA_OK)
        st = conclude(w, r, err);
    diag_free_run(&w->base);
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++)
        diag_free_run(&w->cand[ci]), diag_free_run(&w->pre[ci]);
    fit_heldout_free(&w->s);
    free(w);
    if (st != EMA_OK)
        diag_result_free(r);
    else
        *out = r;
    return st;
}

void diag_result_free(diag_result *r)
{
    if (!r)
        return;
    mdl_free(r->baseline_model);
    mdl_free(r->final_model);
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++)
        mdl_free(r->cand[ci].model), free(r->cand[ci].e_pt);
    free(r->test_ok), free(r->floor_pt), free(r->base_e_pt);
    free(r);
}

static int file_exists(const char *path)
{
    struct stat sb;
    return stat(path, &sb) == 0;
}

ema_status diag_stage_run(const char *out_dir, const char *session_dir, const diag_params *pp,
                          ema_error *err)
{
    diag_params p = pp ? *pp : diag_default_params();
    fit_inputs in;
    ema_status st = fit_inputs_load(out_dir, session_dir, 1, p.max_lines, &in, err);
    if (st)
        return st;
    /* the baseline starts from fit.json when the fit stage wrote it, read
     * through the fit stage's typed reader (every key checked) */
    char path[EMA_PATH_MAX];
    fit_result *fr = NULL;
    diag_result *r = NULL;
    json_t *root = NULL;
    if ((st = ema_path_join(path, sizeof path, out_dir, "fit.json", err)) != EMA_OK)
        goto out;
    if (file_exists(path) && (st = fit_result_read(path, &fr, err)) != EMA_OK)
        goto out;
    /* a baseline fitted to another session's data is no start for this one */
    char modes_path[EMA_PATH_MAX];
    if (fr && ((st = ema_path_join(modes_path, sizeof modes_path, out_dir, "modes.json", err)) ||
               (st = ema_session_id_agree(modes_path, in.session_id, path, fr->session_id, err))))
        goto out;
    if ((st = diag_run(&in, fr ? fr->model : NULL, &p, &r, err)) != EMA_OK)
        goto out;
    ema_json_guard g = {0};
    root = diag_result_json(r, &g);
    if (!root) {
        st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for diagnosis.json");
        goto out;
    }
    if ((st = ema_path_join(path, sizeof path, out_dir, "diagnosis.json", err)) == EMA_OK)
        st = ema_json_write(root, &g, path, err);
out:
    json_decref(root);
    diag_result_free(r);
    fit_result_free(fr);
    fit_inputs_free(&in);
    return st;
}
