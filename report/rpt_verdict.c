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

/* What the baseline misses, from baseline_failures.modes[].fails. Returns
 * the number of clauses written. */
static int baseline_misses(FILE *h, const json_t *d)
{
    miss damp = {0}, freq = {0}, shape = {0};
    size_t i, k;
    json_t *m, *why;
    json_array_foreach(json_object_get(json_object_get(d, "baseline_failures"), "modes"), i, m)
    {
        int mode = (int)json_integer_value(json_object_get(m, "mode"));
        json_array_foreach(json_object_get(m, "fails"), k, why)
        {
            const char *w = json_string_value(why);
            if (!w)
                continue;
            if (strstr(w, "damping"))
                miss_add(&damp, mode, fabs(rpt_num(m, "damping_error")));
            else if (strstr(w, "frequency"))
                miss_add(&freq, mode, fabs(rpt_num(m, "frequency_error")));
            else
                miss_add(&shape, mode, rpt_num(m, "mac"));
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

static void group_name(FILE *h, const json_t *g)
{
    const char *name = json_string_value(json_object_get(g, "group"));
    if (name && strncmp(name, "leg ", 4))
        fputs("the ", h); /* "the cephalothorax", but "leg A" */
    rpt_esc(h, name);
}

/* The two parts of the spider the baseline fits worst on held-out data. */
static void worst_groups(FILE *h, const json_t *d, int after_misses)
{
    const json_t *best[2] = {NULL, NULL};
    size_t i;
    json_t *g;
    json_array_foreach(json_object_get(json_object_get(d, "baseline_failures"), "groups"), i, g)
    {
        const char *name = json_string_value(json_object_get(g, "group"));
        double v = rpt_num(g, "heldout_error_over_noise");
        if (!name || !isfinite(v) || strstr(name, " legs")) /* sides overlap the legs */
            continue;
        if (!best[0] || v > rpt_num(best[0], "heldout_error_over_noise"))
            best[1] = best[0], best[0] = g;
        else if (!best[1] || v > rpt_num(best[1], "heldout_error_over_noise"))
            best[1] = g;
    }
    if (!best[0])
        return;
    fputs(after_misses ? "; it fits " : " fits ", h);
    group_name(h, best[0]);
    double v0 = rpt_num(best[0], "heldout_error_over_noise");
    int digits = v0 < 10 ? 1 : 0;
    /* name the second only when it is of the same order */
    if (best[1] && rpt_num(best[1], "heldout_error_over_noise") > 0.4 * v0) {
        fputs(" and ", h);
        group_name(h, best[1]);
        fprintf(h, " worst (%.*f and %.*f&nbsp;&times; the repeat noise)", digits, v0, digits,
                rpt_num(best[1], "heldout_error_over_noise"));
    } else {
        fprintf(h, " worst (%.*f&nbsp;&times; the repeat noise)", digits, v0);
    }
}

static const json_t *candidate(const json_t *d, const char *cause)
{
    size_t i;
    json_t *cd;
    json_array_foreach(json_object_get(d, "candidates"), i, cd)
    {
        const char *n = json_string_value(json_object_get(cd, "cause"));
        if (n && cause && !strcmp(n, cause))
            return cd;
    }
    return NULL;
}

static const json_t *best_candidate(const json_t *d)
{
    const json_t *best = NULL;
    size_t i;
    json_t *cd;
    json_array_foreach(json_object_get(d, "candidates"), i, cd)
        if (!best || rpt_num(cd, "excess_error_explained") > rpt_num(best, "excess_error_explained"))
            best = cd;
    return best;
}

/* " (z = 2.3, p = 0.01)", or ", z = 2.3, p = 0.01" inside a parenthesis. */
static void stats(FILE *h, const json_t *cd, int nested)
{
    double z = rpt_num(cd, "z"), p = rpt_p_value(cd);
    if (!isfinite(z) && !isfinite(p))
        return;
    fputs(nested ? ", " : " (", h);
    if (isfinite(z))
        fprintf(h, "z&nbsp;=&nbsp;%.1f%s", z, isfinite(p) ? ", " : "");
    if (isfinite(p))
        fprintf(h, "p&nbsp;=&nbsp;%.2g", p);
    if (!nested)
        fputs(")", h);
}

/* The parameters a failed calibration left on a bound, named; see
 * docs/outputs-extra.md "calibration failures". */
void rpt_on_bound_list(FILE *h, const json_t *cal)
{
    size_t i, n = 0;
    json_t *pb;
    json_array_foreach(json_object_get(cal, "parameters_on_bound"), i, pb)
    {
        if (json_is_false(json_object_get(pb, "material")))
            continue; /* an extension at its neutral end is allowed */
        fputs(n++ ? ", " : "", h);
        rpt_esc(h, json_string_value(json_object_get(pb, "name")));
        const char *b = json_string_value(json_object_get(pb, "bound"));
        if (b) {
            fputs(" (", h);
            rpt_esc(h, b);
            fputs(" bound)", h);
        }
    }
    if (!n)
        fputs("a parameter", h);
}

int rpt_calibration_failed(const json_t *cal)
{
    const char *st = json_string_value(json_object_get(cal, "status"));
    return json_is_true(json_object_get(cal, "failed")) || (st && !strcmp(st, "on-bound"));
}

static void verdict_failed(FILE *h, const json_t *cal, const json_t *d)
{
    fputs("The calibration failed: ", h);
    rpt_on_bound_list(h, cal);
    fputs(" ended on a physical bound the data push against, so the model does not describe "
          "this spider", h);
    fputs(d ? " and the diagnosis cannot name a cause." : ".", h);
    const char *msg = json_string_value(json_object_get(cal, "message"));
    if (msg) {
        fputs(" ", h);
        rpt_esc(h, msg);
    }
}

static void verdict_diagnosis(FILE *h, const json_t *d)
{
    const char *cause = json_string_value(json_object_get(d, "cause"));
    const json_t *be = json_object_get(json_object_get(d, "baseline"), "errors");
    double over = rpt_num(be, "frf_heldout_over_noise"),
           tau = rpt_num(json_object_get(d, "decision"), "tau_none");
    int within = isfinite(over) && isfinite(tau) && over <= tau;
    fputs("The calibrated baseline model", h);
    int n = baseline_misses(h, d);
    if (!within) /* where it fails, only when it does */
        worst_groups(h, d, n);
    if (cause && strcmp(cause, "none")) {
        const json_t *cd = candidate(d, cause);
        fputs("; ", h);
        rpt_esc(h, rpt_cause_phrase(cause));
        fprintf(h, " explains %.0f&nbsp;%% of the excess held-out error",
                100 * rpt_num(json_object_get(d, "gain"), "excess_error_explained"));
        stats(h, cd ? cd : json_object_get(d, "gain"), 0);
        fputs(".", h);
        return;
    }
    const json_t *best = best_candidate(d);
    if (within) {
        fprintf(h, "%sits held-out error is %.1f&nbsp;&times; the repeat noise, within the "
                   "%.1f&nbsp;&times; the decision allows: no extension is needed",
                n ? "; " : " explains the data: ", over, tau);
        if (best) {
            fputs(" (the best candidate, ", h);
            rpt_esc(h, rpt_cause_phrase(json_string_value(json_object_get(best, "cause"))));
            fprintf(h, ", would explain %.0f&nbsp;%%", 100 * rpt_num(best, "excess_error_explained"));
            stats(h, best, 1);
            fputs(")", h);
        }
        fputs(".", h);
    }
    else if (best) {
        fputs("; no extension explains enough of the excess held-out error: the best, ", h);
        rpt_esc(h, rpt_cause_phrase(json_string_value(json_object_get(best, "cause"))));
        fprintf(h, ", explains %.0f&nbsp;%%", 100 * rpt_num(best, "excess_error_explained"));
        stats(h, best, 0);
        fputs(".", h);
    } else {
        fputs("; no extension was tried.", h);
    }
}

static void verdict_fit(FILE *h, const rpt_ctx *c)
{
    const json_t *e = json_object_get(c->fit_json, "errors");
    if (e) {
        fprintf(h, "The calibrated model pairs %.0f of the %.0f identified modes, within "
                   "%.2f&nbsp;%% in frequency and %.0f&nbsp;%% in damping on average "
                   "(mean MAC %.2f); the diagnosis has not run.",
                rpt_num(e, "paired_modes"), rpt_num(e, "identified_modes"),
                100 * rpt_num(e, "mean_abs_frequency_error"),
                100 * rpt_num(e, "mean_abs_damping_error"), rpt_num(e, "mean_mac"));
        return;
    }
    if (c->mf)
        fprintf(h, "%zu modes identified in %g\xe2\x80\x93%g&nbsp;Hz; no model has been "
                   "calibrated yet.", c->nmodes, c->mf->band_hz[0], c->mf->band_hz[1]);
    else
        fprintf(h, "Transmissibilities of %zu points; the modes have not been identified yet.",
                c->npts);
}

/* One row of the comparison: f error, damping error, MAC of one model. */
static void error_cells(FILE *h, const json_t *m, const json_t *fails)
{
    if (!m || !json_is_true(json_object_get(m, "paired"))) {
        fputs("<td colspan=\"3\">not paired</td>", h);
        return;
    }
    int bad_z = 0, bad_f = 0, bad_s = 0;
    size_t k;
    json_t *w;
    json_array_foreach((json_t *)fails, k, w)
    {
        const char *s = json_string_value(w);
        bad_z |= s && strstr(s, "damping");
        bad_f |= s && strstr(s, "frequency");
        bad_s |= s && !strstr(s, "damping") && !strstr(s, "frequency");
    }
    fprintf(h, "<td%s>%+.1f&nbsp;%%</td><td%s>%+.0f&nbsp;%%</td><td%s>%.2f</td>",
            bad_f ? " class=\"bad\"" : "", 100 * rpt_num(m, "frequency_error"),
            bad_z ? " class=\"bad\"" : "", 100 * rpt_num(m, "damping_error"),
            bad_s ? " class=\"bad\"" : "", rpt_num(m, "mac"));
}

static void comparison_table(FILE *h, const rpt_ctx *c)
{
    const json_t *d = c->diag_json;
    const json_t *bm = json_object_get(json_object_get(json_object_get(d, "baseline"), "errors"),
                                       "modes");
    const json_t *em = json_object_get(json_object_get(json_object_get(d, "extended"), "errors"),
                                       "modes");
    const json_t *fails = json_object_get(json_object_get(d, "baseline_failures"), "modes");
    const char *ext = json_string_value(json_object_get(json_object_get(d, "extended"), "name"));
    int have_ext = json_array_size(em) > 0;
    if (!json_array_size(bm))
        return;
    fputs("<table class=\"grid t2\"><caption>Identified modes against the models, on held-out "
          "data</caption><tr><th rowspan=\"2\">mode</th><th rowspan=\"2\">f (Hz)</th>"
          "<th rowspan=\"2\">&zeta;</th><th colspan=\"3\">baseline</th>", h);
    int adopted = !json_is_false(json_object_get(json_object_get(d, "extended"), "adopted"));
    if (have_ext) {
        fputs(adopted ? "<th colspan=\"3\">" : "<th colspan=\"3\">not adopted: ", h);
        rpt_esc(h, rpt_cause_phrase(ext));
        fputs("</th>", h);
    }
    fputs("</tr><tr><th>&Delta;f</th><th>&Delta;&zeta;</th><th>MAC</th>", h);
    if (have_ext)
        fputs("<th>&Delta;f</th><th>&Delta;&zeta;</th><th>MAC</th>", h);
    fputs("</tr>\n", h);
    size_t i;
    json_t *b;
    json_array_foreach((json_t *)bm, i, b)
    {
        double zeta = i < c->nmodes ? c->modes[i].zeta : NAN;
        fprintf(h, "<tr><td>%zu</td><td>%.2f</td><td>%.3f</td>", i + 1, rpt_num(b, "frequency_hz"),
                zeta);
        error_cells(h, b, json_object_get(json_array_get(fails, i), "fails"));
        if (have_ext)
            error_cells(h, json_array_get(em, i), NULL);
        fputs("</tr>\n", h);
    }
    fputs("</table>\n", h);
}

static void gain_box(FILE *h, const json_t *d)
{
    const json_t *be = json_object_get(json_object_get(d, "baseline"), "errors");
    const json_t *ee = json_object_get(json_object_get(d, "extended"), "errors");
    double b = rpt_num(be, "frf_error_heldout"), e = rpt_num(ee, "frf_error_heldout");
    if (!(b > 0) || !(e > 0))
        return;
    int adopted = !json_is_false(json_object_get(json_object_get(d, "extended"), "adopted"));
    fprintf(h, "<div class=\"gain\"><b>%s</b><ul><li>held-out FRF error %.3g &rarr; %.3g "
               "(%+.0f&nbsp;%%)</li><li>%.1f &rarr; %.1f&nbsp;&times; the repeat noise</li>"
               "<li>mean damping error %.0f &rarr; %.0f&nbsp;%%</li><li>mean MAC %.3f &rarr; "
               "%.3f</li></ul></div>\n",
            adopted ? "Gain" : "What the best candidate would gain (not adopted)", b, e,
            100 * (e / b - 1), rpt_num(be, "frf_heldout_over_noise"),
            rpt_num(ee, "frf_heldout_over_noise"), 100 * rpt_num(be, "mean_abs_damping_error"),
            100 * rpt_num(ee, "mean_abs_damping_error"), rpt_num(be, "mean_mac"),
            rpt_num(ee, "mean_mac"));
}

/* What to look at next, each item a link to the part of the page. */
static void look_next(FILE *h, const rpt_ctx *c)
{
    fputs("<div class=\"next\"><b>Look next at</b><ul>", h);
    const json_t *d = c->diag_json;
    const char *cause = json_string_value(json_object_get(d, "cause"));
    if (c->nmodes)
        fprintf(h, "<li><a href=\"#shapes\">the mode shapes</a> on the spider%s</li>",
                cause && strcmp(cause, "none") ? ", beside the baseline's and the extended "
                                                 "model's" : "");
    for (size_t m = 0; m < c->nmodes; m++)
        if (c->modes[m].mpc < 0.5) {
            fprintf(h, "<li>mode %zu (%.1f&nbsp;Hz) has MPC %.2f: a complex shape or a doubtful "
                       "pole &mdash; check it in the <a href=\"#stab\">stabilisation "
                       "diagram</a></li>", m + 1, c->modes[m].f_hz, c->modes[m].mpc);
            break;
        }
    fputs("<li>any point's transmissibility against the models in the <a href=\"#frf\">FRF "
          "viewer</a> (click a point on the spider)</li>", h);
    const json_t *s = json_object_get(c->acq_json, "summary");
    double rej = rpt_num(s, "repeats_rejected");
    if (rej > 0)
        fprintf(h, "<li>%.0f repeat%s left out in <a href=\"#acquisition\">acquisition</a></li>",
                rej, rej > 1 ? "s" : "");
    double un = rpt_num(json_object_get(c->fit_json, "identifiability"),
                        "unidentifiable_directions");
    if (un > 0)
        fprintf(h, "<li>%.0f parameter combination%s the data cannot fix in the "
                   "<a href=\"#model\">calibrated model</a></li>", un, un > 1 ? "s" : "");
    fputs("</ul></div>\n", h);
}

static void facts_line(FILE *h, const rpt_ctx *c)
{
    char fs[32];
    const json_t *a = c->acq_json, *s = json_object_get(a, "summary");
    json_t *band = json_object_get(a, "band_hz");
    fprintf(h, "<p class=\"facts\">%zu points", c->npts);
    double acc = rpt_num(s, "repeats_accepted"), rej = rpt_num(s, "repeats_rejected");
    if (acc >= 0 && rej >= 0)
        fprintf(h, " &middot; %.0f of %.0f repeats accepted", acc, acc + rej);
    if (rpt_num(a, "sample_rate_hz") > 0) {
        rpt_fmt_thousands(fs, sizeof fs, rpt_num(a, "sample_rate_hz"), 0);
        fprintf(h, " &middot; sample rate %s&nbsp;Hz", fs);
    }
    if (json_array_size(band) == 2)
        fprintf(h, " &middot; band %g\xe2\x80\x93%g&nbsp;Hz", json_number_value(json_array_get(band, 0)),
                json_number_value(json_array_get(band, 1)));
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
    const json_t *cal = json_object_get(json_object_get(c->diag_json, "baseline"), "calibration");
    if (!rpt_calibration_failed(cal) && !json_is_true(json_object_get(c->diag_json,
                                                                     "calibration_failed")))
        cal = json_object_get(c->fit_json, "calibration");
    int failed = rpt_calibration_failed(cal) ||
                 json_is_true(json_object_get(c->diag_json, "calibration_failed"));
    fprintf(h, "</span></h1>\n<p class=\"verdict%s\" id=\"verdict\">", failed ? " failed" : "");
    if (failed)
        verdict_failed(h, cal, c->diag_json);
    else if (c->diag_json)
        verdict_diagnosis(h, c->diag_json);
    else
        verdict_fit(h, c);
    fputs("</p>\n<div class=\"cols\"><div>", h);
    comparison_table(h, c);
    fputs("</div><div>", h);
    if (c->diag_json)
        gain_box(h, c->diag_json);
    look_next(h, c);
    fputs("</div></div>\n", h);
    facts_line(h, c);
    fputs("</header>\n", h);
    return EMA_OK;
}
