/* rpt_verdict.c - the first screen: the answer of the session in one
 * sentence built from diagnosis.json (or fit.json / modes.json when the
 * later stages have not run), the identified-against-model comparison in
 * the shape of the paper's Table 2, the gain of the adopted extension and
 * what to look at next.  Nothing here is fixed text about a result: every
 * figure and every mode or part named comes from the files.
 */
#include <math.h>
#include <string.h>

#include "rpt_int.h"

enum { MAX_LIST = 16 };

/* "modes 1, 2 and 5" from a list of 1-based mode numbers. */
static void mode_list(FILE *h, const int *m, int n)
{
    fputs(n > 1 ? "modes " : "mode ", h);
    for (int i = 0; i < n; i++)
        fprintf(h, "%s%d", i == 0 ? "" : i == n - 1 ? " and " : ", ", m[i]);
}

typedef struct {
    int mode[MAX_LIST], n;
    double lo, hi; /* range of |error| or MAC */
} miss;

static void miss_add(miss *s, int mode, double v)
{
    if (s->n == MAX_LIST)
        return;
    if (!s->n || v < s->lo)
        s->lo = v;
    if (!s->n || v > s->hi)
        s->hi = v;
    s->mode[s->n++] = mode;
}

static void miss_range(FILE *h, const miss *s, double scale, const char *unit)
{
    if (s->n == 1 || fabs(s->hi - s->lo) * scale < 0.5)
        fprintf(h, " by %.0f%s", s->hi * scale, unit);
    else
        fprintf(h, " by %.0f\xe2\x80\x93%.0f%s", s->lo * scale, s->hi * scale, unit);
}

/* What the baseline misses, from the per-mode failures: damping,
 * frequency, and the shape for the other reasons (unpaired, low MAC).
 * Returns the number of clauses written. */
static int baseline_misses(FILE *h, const diag_result *d)
{
    miss damp = {0}, freq = {0}, shape = {0};
    const diag_failures *f = &d->failures;
    for (int i = 0; i < f->nmode; i++) {
        const diag_mode_failure *m = &f->mode[i];
        for (unsigned bit = 1; bit <= DIAG_FAIL_MAC; bit <<= 1) {
            if (!(m->fails & bit))
                continue;
            if (bit == DIAG_FAIL_DAMP)
                miss_add(&damp, i + 1, fabs(m->zeta_err));
            else if (bit == DIAG_FAIL_FREQ)
                miss_add(&freq, i + 1, fabs(m->f_err));
            else
                miss_add(&shape, i + 1, m->mac);
        }
    }
    int clauses = 0;
    const struct {
        const miss *s;
        const char *what;
    } list[3] = {{&damp, "the damping of "}, {&freq, "the frequency of "}, {&shape, "the shape of "}};
    for (int q = 0; q < 3; q++) {
        const miss *s = list[q].s;
        if (!s->n)
            continue;
        fputs(clauses ? (q == 2 || (q == 1 && !shape.n) ? " and " : ", ") : " misses ", h);
        fputs(list[q].what, h);
        mode_list(h, s->mode, s->n);
        if (q < 2)
            miss_range(h, s, 100, "&nbsp;%");
        else
            fprintf(h, " (MAC down to %.2f)", s->lo);
        clauses++;
    }
    return clauses;
}

static void group_name(FILE *h, const diag_group *g)
{
    if (strncmp(g->name, "leg ", 4))
        fputs("the ", h); /* "the cephalothorax", but "leg A" */
    rpt_esc(h, g->name);
}

/* The two parts of the spider the baseline fits worst on held-out data. */
static void worst_groups(FILE *h, const diag_result *d, int after_misses)
{
    const diag_group *best[2] = {NULL, NULL};
    const diag_failures *f = &d->failures;
    for (int i = 0; i < f->ngroup; i++) {
        const diag_group *g = &f->group[i];
        if (strstr(g->name, " legs")) /* sides overlap the legs */
            continue;
        if (!best[0] || g->ratio > best[0]->ratio)
            best[1] = best[0], best[0] = g;
        else if (!best[1] || g->ratio > best[1]->ratio)
            best[1] = g;
    }
    if (!best[0])
        return;
    fputs(after_misses ? "; it fits " : " fits ", h);
    group_name(h, best[0]);
    double v0 = best[0]->ratio;
    int digits = v0 < 10 ? 1 : 0;
    /* name the second only when it is of the same order */
    if (best[1] && best[1]->ratio > 0.4 * v0) {
        fputs(" and ", h);
        group_name(h, best[1]);
        fprintf(h, " worst (%.*f and %.*f&nbsp;&times; the repeat noise)", digits, v0, digits,
                best[1]->ratio);
    } else {
        fprintf(h, " worst (%.*f&nbsp;&times; the repeat noise)", digits, v0);
    }
}

/* The candidate that explains most of the excess among those whose fit
 * succeeded; NULL when none did. */
static const diag_cand_result *best_candidate(const diag_result *d, int *index)
{
    const diag_cand_result *best = NULL;
    for (int i = 0; i < DIAG_NCANDIDATES; i++) {
        const diag_cand_result *cd = &d->cand[i];
        if (cd->ok && (!best || cd->explained > best->explained))
            best = cd, *index = i;
    }
    return best;
}

/* " (z = 2.3, p = 0.01)", or ", z = 2.3, p = 0.01" inside a parenthesis. */
static void stats_of(FILE *h, double z, double p, int replicates, int nested)
{
    fputs(nested ? ", " : " (", h);
    fprintf(h, "z&nbsp;=&nbsp;%.1f, p&nbsp;", z);
    rpt_p_value(h, p, replicates);
    if (!nested)
        fputs(")", h);
}

static void stats(FILE *h, const diag_cand_result *cd, int replicates, int nested)
{
    stats_of(h, cd->z, cd->p_value, replicates, nested);
}

void rpt_p_value(FILE *h, double p, int replicates)
{
    /* a bootstrap of n replicates cannot give a p-value below 1 / (n + 1) */
    double floor_p = replicates > 0 ? 1.0 / (replicates + 1) : 0;
    if (replicates > 0 && p <= floor_p * (1 + 1e-9))
        fprintf(h, "&lt;&nbsp;%.2g", 1.0 / replicates);
    else
        fprintf(h, "=&nbsp;%.2g", p);
}

/* The parameters a failed calibration left on a bound, named; see
 * docs/outputs-extra.md "calibration failures". */
void rpt_on_bound_list(FILE *h, const fit_bound_report *cal)
{
    int n = 0;
    for (int i = 0; i < cal->n; i++) {
        const fit_bound_entry *pb = &cal->p[i];
        if (!pb->material)
            continue; /* an extension at its neutral end is allowed */
        fputs(n++ ? ", " : "", h);
        rpt_esc(h, pb->name);
        fputs(pb->side < 0 ? " (lower bound)" : " (upper bound)", h);
    }
    if (!n)
        fputs("a parameter", h);
}

/* The located residual the diagnosis found, if any: where to look first,
 * whether or not the calibration failed (a leg off the plate is one reason
 * a calibration fails). */
static void located_text(FILE *h, const diag_result *d)
{
    if (!d || d->located_leg < 0)
        return;
    int l = d->located_leg;
    char factor[32];
    diag_format_factor(d->failures.contact_factor[l], factor, sizeof factor);
    fprintf(h, " Leg %c alone takes %.0f&nbsp;%% of the baseline's misfit once its own contact "
               "with the plate is freed, and softened (contact spring &times;&nbsp;", 'A' + l,
            100 * d->failures.contact_share[l]);
    rpt_esc(h, factor);
    fputs("): the leg looks as if it had lost the plate, a cause on no candidate list, so no "
          "candidate is named.", h);
}

/* A sentence of the bound report's own, with its first letter up. */
static void bound_message(FILE *h, const fit_bound_report *cal)
{
    const char *msg = fit_bound_report_message(cal);
    if (!msg || !msg[0])
        return;
    char first[2] = {msg[0] >= 'a' && msg[0] <= 'z' ? (char)(msg[0] - 'a' + 'A') : msg[0], 0};
    fputs(" ", h);
    rpt_esc(h, first);
    rpt_esc(h, msg + 1);
    fputs(".", h);
}

/* No cause named and the baseline on a physical bound: the calibration
 * failed (fit.json's, or the held-out test's refit when d is set). */
static void verdict_failed(FILE *h, const fit_bound_report *cal, const diag_result *d)
{
    fputs("The calibration failed: ", h);
    rpt_on_bound_list(h, cal);
    fputs(" ended on a physical bound the data push against, so the model does not describe "
          "this spider", h);
    fputs(d ? " and no candidate extension explains the data within its own bounds." : ".", h);
    bound_message(h, cal);
    located_text(h, d);
}

/* The causes after the first and what the adopted model leaves. */
static void later_causes(FILE *h, const diag_result *d)
{
    for (int k = 1; k < d->ncause && k < d->nstep; k++) {
        const diag_step *st = &d->step[k];
        for (int i = 0; i < st->ntry; i++) {
            const diag_try *t = &st->tried[i];
            if (t->cand != d->causes[k])
                continue;
            fputs(k + 1 == d->ncause ? ", and " : ", ", h);
            rpt_esc(h, rpt_cause_phrase(diag_candidate_name((diag_candidate)t->cand)));
            fprintf(h, " on top of it %.0f&nbsp;%% of what is left", 100 * t->explained);
            stats_of(h, t->z, t->p_value, d->null_replicates, 0);
        }
    }
    fputs(".", h);
    if (!d->has_remaining)
        return;
    double over = d->remaining.E_over_noise;
    fprintf(h, " The adopted model%s is at %.1f&nbsp;&times; the repeat noise on held-out data",
            d->ncause > 1 ? ", with all of them," : "", over);
    if (d->remaining.E_heldout - d->noise_floor <= d->tau_none * d->noise_floor) {
        fputs(", within what the decision allows.", h);
        return;
    }
    const diag_group *g = NULL;
    for (int i = 0; i < d->remaining.where.ngroup; i++) {
        const diag_group *x = &d->remaining.where.group[i];
        if (!strstr(x->name, " legs") && (!g || x->ratio > g->ratio))
            g = x;
    }
    fputs(": something remains that no candidate on the list explains", h);
    if (g) {
        fputs(", most on ", h);
        group_name(h, g);
        fprintf(h, " (%.1f&nbsp;&times;)", g->ratio);
    }
    fputs(".", h);
}

/* A cause named over a baseline on a physical bound: evidence, not a
 * failure; and the adopted model's own bounds, when it has any. */
static void bounds_as_evidence(FILE *h, const diag_result *d)
{
    if (d->baseline_calibration.failed) {
        fputs(" The baseline cannot describe this spider within physical limits: in its refit "
              "on the training repeats ", h);
        rpt_on_bound_list(h, &d->baseline_calibration);
        fputs(" ended on a bound the data push against, which is evidence for the extension.", h);
    }
    const fit_bound_report *x = d->ncause >= 2 ? &d->final_calibration
                                               : &d->cand[d->verdict].calibration;
    if (x->failed) {
        fputs(" In the adopted model, ", h);
        rpt_on_bound_list(h, x);
        fputs(" are on a bound as well; freeing any of the extension's own would gain it less "
              "than a tenth of what it gains, so none decides the verdict.", h);
    }
}

static void verdict_diagnosis(FILE *h, const diag_result *d)
{
    double over = d->baseline.E_over_noise, tau = d->tau_none;
    int within = over <= tau;
    fputs("The calibrated baseline model", h);
    int n = baseline_misses(h, d);
    if (!within) /* where it fails, only when it does */
        worst_groups(h, d, n);
    if (d->located_leg >= 0) {
        fputs(".", h);
        located_text(h, d);
        return;
    }
    if (d->verdict >= 0) {
        const diag_cand_result *cd = &d->cand[d->verdict];
        fputs("; ", h);
        rpt_esc(h, rpt_cause_phrase(diag_verdict_name(d->verdict)));
        fprintf(h, " explains %.0f&nbsp;%% of the excess held-out error",
                100 * cd->gain.explained);
        stats(h, cd, d->null_replicates, 0);
        later_causes(h, d);
        bounds_as_evidence(h, d);
        return;
    }
    int bi = -1;
    const diag_cand_result *best = best_candidate(d, &bi);
    if (within) {
        fprintf(h, "%sits held-out error is %.1f&nbsp;&times; the repeat noise, within the "
                   "%.1f&nbsp;&times; the decision allows: no extension is needed",
                n ? "; " : " explains the data: ", over, tau);
        if (best) {
            fputs(" (the best candidate, ", h);
            rpt_esc(h, rpt_cause_phrase(diag_candidate_name((diag_candidate)bi)));
            fprintf(h, ", would explain %.0f&nbsp;%%", 100 * best->explained);
            stats(h, best, d->null_replicates, 1);
            fputs(")", h);
        }
        fputs(".", h);
    }
    else if (best) {
        fputs("; no extension explains enough of the excess held-out error: the best, ", h);
        rpt_esc(h, rpt_cause_phrase(diag_candidate_name((diag_candidate)bi)));
        fprintf(h, ", explains %.0f&nbsp;%%", 100 * best->explained);
        stats(h, best, d->null_replicates, 0);
        fputs(".", h);
    } else {
        fputs("; no extension was tried.", h);
    }
}

static void verdict_fit(FILE *h, const rpt_ctx *c)
{
    const fit_result *f = c->fit;
    if (f) {
        fprintf(h, "The calibrated model pairs %d of the %d identified modes, within "
                   "%.2f&nbsp;%% in frequency and %.0f&nbsp;%% in damping on average "
                   "(mean MAC %.2f); the diagnosis has not run.",
                f->paired_modes, f->identified_modes, 100 * f->mean_abs_f_err,
                100 * f->mean_abs_zeta_err, f->mean_mac);
        return;
    }
    if (c->mf)
        fprintf(h, "%zu modes identified in %g\xe2\x80\x93%g&nbsp;Hz; no model has been "
                   "calibrated yet.", c->nmodes, c->mf->band_hz[0], c->mf->band_hz[1]);
    else
        fprintf(h, "Transmissibilities of %zu points; the modes have not been identified yet.",
                c->npts);
}

/* One row of the comparison: f error, damping error, MAC of one model;
 * fails: the DIAG_FAIL_* bits of the baseline's mode (0 for others). */
static void error_cells(FILE *h, const diag_mode_error *m, unsigned fails)
{
    if (!m || !m->paired) {
        fputs("<td colspan=\"3\">not paired</td>", h);
        return;
    }
    int bad_z = (fails & DIAG_FAIL_DAMP) != 0, bad_f = (fails & DIAG_FAIL_FREQ) != 0,
        bad_s = (fails & (DIAG_FAIL_UNPAIRED | DIAG_FAIL_MAC)) != 0;
    /* a paired mode without an assigned model mode has no figures */
    fprintf(h, "<td%s>%+.1f&nbsp;%%</td><td%s>%+.0f&nbsp;%%</td><td%s>%.2f</td>",
            bad_f ? " class=\"bad\"" : "", m->has_model ? 100 * m->f_err : NAN,
            bad_z ? " class=\"bad\"" : "", m->has_model ? 100 * m->zeta_err : NAN,
            bad_s ? " class=\"bad\"" : "", m->has_model ? m->mac : NAN);
}

void rpt_adopted_phrase(FILE *h, const diag_result *d)
{
    if (d->ncause < 2) {
        rpt_esc(h, rpt_cause_phrase(diag_candidate_name((diag_candidate)d->best)));
        return;
    }
    for (int k = 0; k < d->ncause; k++) {
        fputs(k ? " + " : "", h);
        rpt_esc(h, rpt_cause_phrase(diag_candidate_name((diag_candidate)d->causes[k])));
    }
}

static void comparison_table(FILE *h, const rpt_ctx *c)
{
    const diag_result *d = c->diag;
    if (!d || !d->baseline.nmode)
        return;
    const diag_errors *bm = &d->baseline;
    const diag_errors *em = diag_extended_errors(d);
    int have_ext = em && em->nmode > 0;
    fputs("<table class=\"grid t2\"><caption>Identified modes against the models refitted on "
          "the training repeats, scored on the held-out repeat</caption><tr>"
          "<th rowspan=\"2\">mode</th><th rowspan=\"2\">f (Hz)</th>"
          "<th rowspan=\"2\">&zeta;</th><th colspan=\"3\">baseline</th>", h);
    if (have_ext) {
        fputs(d->verdict == d->best ? "<th colspan=\"3\">" : "<th colspan=\"3\">not adopted: ", h);
        rpt_adopted_phrase(h, d);
        fputs("</th>", h);
    }
    fputs("</tr><tr><th>&Delta;f</th><th>&Delta;&zeta;</th><th>MAC</th>", h);
    if (have_ext)
        fputs("<th>&Delta;f</th><th>&Delta;&zeta;</th><th>MAC</th>", h);
    fputs("</tr>\n", h);
    for (int i = 0; i < bm->nmode; i++) {
        double zeta = (size_t)i < c->nmodes ? c->modes[i].zeta : NAN;
        fprintf(h, "<tr><td>%d</td><td>%.2f</td><td>%.3f</td>", i + 1, bm->mode[i].f_hz, zeta);
        error_cells(h, &bm->mode[i], i < d->failures.nmode ? d->failures.mode[i].fails : 0);
        if (have_ext)
            error_cells(h, i < em->nmode ? &em->mode[i] : NULL, 0);
        fputs("</tr>\n", h);
    }
    fputs("</table>\n", h);
}

/* Means of |damping error| and MAC over the modes paired in both models
 * (gain->mode[], diag_gain), so both sides average the same modes. */
static void paired_means(const diag_errors *e, const diag_gain *gain, double *dz, double *mac)
{
    *dz = *mac = 0;
    for (int k = 0; k < gain->nmode; k++) {
        const diag_mode_error *m = &e->mode[gain->mode[k]];
        *dz += fabs(m->zeta_err) / gain->nmode, *mac += m->mac / gain->nmode;
    }
}

static void gain_box(FILE *h, const diag_result *d)
{
    const diag_gain *gain = diag_extended_gain(d);
    const diag_errors *be = &d->baseline, *ee = diag_extended_errors(d);
    if (!ee)
        return;
    double b = be->E_heldout, e = ee->E_heldout;
    if (!(b > 0) || !(e > 0))
        return;
    int adopted = d->verdict == d->best;
    double bz, bm, ez, em;
    paired_means(be, gain, &bz, &bm);
    paired_means(ee, gain, &ez, &em);
    fprintf(h, "<div class=\"gain\"><b>%s</b><ul><li>held-out FRF error %.3g &rarr; %.3g "
               "(%+.0f&nbsp;%%)</li><li>%.1f &rarr; %.1f&nbsp;&times; the repeat noise</li>",
            adopted ? "Gain" : "What the best candidate would gain (not adopted)", b, e,
            100 * (e / b - 1), be->E_over_noise, ee->E_over_noise);
    if (gain->nmode > 0)
        fprintf(h, "<li>over the %d mode%s paired in both: mean damping error %.0f &rarr; "
                   "%.0f&nbsp;%%, mean MAC %.3f &rarr; %.3f</li>",
                gain->nmode, gain->nmode > 1 ? "s" : "", 100 * bz, 100 * ez, bm, em);
    fprintf(h, "</ul><p class=\"note\">z: the mean improvement per held-out point over its "
               "standard error. p: the chance that the extension would gain as much on repeat "
               "noise alone (%d bootstrap replicates, so the smallest it can show is "
               "&lt;&nbsp;%.2g).</p></div>\n", d->null_replicates, 1.0 / d->null_replicates);
}

/* What to look at next, each item a link to the part of the page. */
static void look_next(FILE *h, const rpt_ctx *c)
{
    fputs("<div class=\"next\"><b>Look next at</b><ul>", h);
    if (c->nmodes)
        fprintf(h, "<li><a href=\"#shapes\">the mode shapes</a> on the spider%s</li>",
                c->diag && c->diag->verdict != DIAG_NONE ? ", beside the baseline's and the "
                                                           "extended model's" : "");
    for (size_t m = 0; m < c->nmodes; m++)
        if (c->modes[m].mpc < 0.5) {
            fprintf(h, "<li>mode %zu (%.1f&nbsp;Hz) has MPC %.2f: a complex shape or a doubtful "
                       "pole &mdash; check it in the <a href=\"#stab\">stabilisation "
                       "diagram</a></li>", m + 1, c->modes[m].f_hz, c->modes[m].mpc);
            break;
        }
    fputs("<li>any point's transmissibility against the models in the <a href=\"#frf\">FRF "
          "viewer</a> (click a point on the spider)</li>", h);
    int rej = c->acq ? c->acq->repeats_rejected : 0;
    if (rej > 0)
        fprintf(h, "<li>%d repeat%s left out in <a href=\"#acquisition\">acquisition</a></li>", rej,
                rej > 1 ? "s" : "");
    int un = c->fit && c->fit->ident_ok ? c->fit->unidentifiable_directions : 0;
    if (un > 0)
        fprintf(h, "<li>%d parameter combination%s the data cannot fix in the "
                   "<a href=\"#model\">calibrated model</a></li>", un, un > 1 ? "s" : "");
    fputs("</ul></div>\n", h);
}

static void facts_line(FILE *h, const rpt_ctx *c)
{
    char fs[32];
    const acq_file *a = c->acq;
    fprintf(h, "<p class=\"facts\">%zu points", c->npts);
    if (a) {
        fprintf(h, " &middot; %d of %d repeats accepted", a->repeats_accepted,
                a->repeats_accepted + a->repeats_rejected);
        if (a->fs_hz > 0) {
            rpt_fmt_thousands(fs, sizeof fs, a->fs_hz, 0);
            fprintf(h, " &middot; sample rate %s&nbsp;Hz", fs);
        }
        fprintf(h, " &middot; band %g\xe2\x80\x93%g&nbsp;Hz", 0.0, a->band_hi_hz);
    }
    if (c->mf)
        fprintf(h, " &middot; %zu modes identified in %g\xe2\x80\x93%g&nbsp;Hz", c->nmodes,
                c->mf->band_hz[0], c->mf->band_hz[1]);
    fputs("</p>\n", h);
}

ema_status rpt_first_screen(rpt_ctx *c, ema_error *err)
{
    (void)err;
    FILE *h = c->html;
    fputs("<header class=\"answer\" id=\"answer\">\n<h1>", h);
    rpt_esc(h, c->specimen[0] ? c->specimen : c->out_dir);
    fputs(" <span class=\"sub\">", h);
    if (c->species[0]) {
        fputs("<i>", h);
        rpt_esc(h, c->species);
        fputs("</i> &middot; ", h);
    }
    if (c->mass_g > 0)
        fprintf(h, "%.2f&nbsp;g &middot; ", c->mass_g);
    fputs("modal test", h);
    if (c->date[0]) {
        fputs(" of ", h);
        rpt_esc(h, c->date);
    }
    /* the diagnosis's baseline when it failed there, else fit.json's; a
     * cause named over a failed baseline is no failure (bounds_as_evidence) */
    const fit_bound_report *cal = c->diag ? &c->diag->baseline_calibration : NULL;
    if (!(cal && cal->failed))
        cal = c->fit ? &c->fit->calibration : NULL;
    int failed = cal && cal->failed && !(c->diag && c->diag->verdict >= 0);
    fprintf(h, "</span></h1>\n<p class=\"verdict%s\" id=\"verdict\">", failed ? " failed" : "");
    if (failed)
        verdict_failed(h, cal, c->diag);
    else if (c->diag)
        verdict_diagnosis(h, c->diag);
    else
        verdict_fit(h, c);
    fputs("</p>\n<div class=\"cols\"><div>", h);
    comparison_table(h, c);
    fputs("</div><div>", h);
    if (c->diag)
        gain_box(h, c->diag);
    look_next(h, c);
    fputs("</div></div>\n", h);
    facts_line(h, c);
    fputs("</header>\n", h);
    return EMA_OK;
}
