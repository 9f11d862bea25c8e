/* rpt_diag.c - the diagnosis in detail: where the calibrated baseline
 * fails (per group of points and frequency range), the held-out error of
 * every candidate against the repeat-noise floor, and the candidates'
 * figures.  The one-sentence answer is on the first screen (rpt_verdict.c).
 */
#include <math.h>
#include <string.h>

#include "rpt_int.h"

/* Held-out FRF error of the baseline and every candidate against the
 * repeat-noise floor: the statistic the decision is made on. */
static ema_status diag_candidates_plot(rpt_ctx *c, const diag_result *d, ema_error *err)
{
    double floor_err = d->noise_floor, base = d->baseline.E_heldout;
    if (!(base > 0))
        return EMA_OK;
    rpt_plot *pl = rpt_plot_create(c->p.width_px, 380);
    if (!pl)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    FILE *s = rpt_plot_script(pl);
    fprintf(s, "$B << EOD\n0 \"baseline\" %g 0\n", base);
    for (int i = 0; i < DIAG_NCANDIDATES; i++) {
        const diag_cand_result *cd = &d->cand[i];
        double e = cd->ok ? cd->E_heldout : NAN; /* a failed fit has no error */
        fprintf(s, "%d \"%s\" %g %d\n", i + 1, diag_candidate_name((diag_candidate)i),
                e > 0 ? e : NAN, d->verdict == i ? 1 : 0);
    }
    fputs("EOD\n", s);
    fprintf(s,
            "set style fill solid 0.8 border -1\nset boxwidth 0.6\nset logscale y\n"
            "set ylabel 'held-out FRF error'\nset grid ytics\nset key top right\n"
            "set xrange [-0.6:%d.6]\nset xtics rotate by 20 right\n",
            DIAG_NCANDIDATES);
    if (floor_err > 0)
        fprintf(s, "set yrange [%g:*]\n", 0.5 * floor_err);
    if (floor_err > 0)
        fprintf(s, "set arrow from graph 0, first %g to graph 1, first %g nohead dt 2 lw 2 "
                   "lc rgb '#1a9850'\nset label 'repeat-noise floor' at graph 0.01, first %g "
                   "offset 0,0.7 tc rgb '#1a9850'\n",
                floor_err, floor_err, floor_err);
    fputs("plot $B using 1:3:($4 > 0.5 ? 0xd73027 : ($1 < 0.5 ? 0x555555 : 0x92c5de)):xtic(2) "
          "with boxes lc rgb variable notitle\n",
          s);
    ema_status st = rpt_embed_plot(c, pl, "Held-out FRF error of the calibrated baseline and of "
                                      "each candidate extension (red: the one adopted), against "
                                      "what the repeat noise alone would give.", err);
    rpt_plot_free(pl);
    return st;
}

/* Where the baseline fails: held-out error over noise per group of points
 * and frequency range. */
static ema_status diag_located_plot(rpt_ctx *c, const diag_result *d, ema_error *err)
{
    const diag_failures *f = &d->failures;
    if (!f->ncell)
        return EMA_OK;
    /* rows: groups in order of appearance; columns: band centres */
    char groups[32][48];
    int ngroup = 0;
    for (int i = 0; i < f->ncell; i++) {
        const char *g = f->cell[i].group;
        int k;
        for (k = 0; k < ngroup && strcmp(groups[k], g); k++)
            ;
        if (k == ngroup && ngroup < 32)
            snprintf(groups[ngroup++], sizeof groups[0], "%s", g);
    }
    rpt_plot *pl = rpt_plot_create(c->p.width_px, 120 + 28 * ngroup);
    if (!pl)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    FILE *s = rpt_plot_script(pl);
    fputs("$R << EOD\n", s);
    double fmin = INFINITY, fmax = -INFINITY, rmin = INFINITY, rmax = 0;
    for (int i = 0; i < f->ncell; i++) {
        const diag_cell *r = &f->cell[i];
        double lo = r->lo_hz, hi = r->hi_hz;
        int k;
        for (k = 0; k < ngroup && strcmp(groups[k], r->group); k++)
            ;
        if (k == ngroup)
            continue;
        double ratio = r->ratio;
        if (!(ratio > 0)) /* the log colour scale shows only a positive excess */
            continue;
        fmin = fmin < lo ? fmin : lo;
        fmax = fmax > hi ? fmax : hi;
        rmin = rmin < ratio ? rmin : ratio;
        rmax = rmax > ratio ? rmax : ratio;
        fprintf(s, "%g %d %g %g\n", 0.5 * (lo + hi), k, 0.5 * (hi - lo), ratio);
    }
    fputs("EOD\n", s);
    if (!(fmax > fmin)) {
        rpt_plot_free(pl);
        return EMA_OK;
    }
    /* the colour range is explicit: gnuplot 5.4 autoscales a log colour axis
       of boxes that touch the x range edges to a negative value */
    fputs("set ytics (", s);
    for (int k = 0; k < ngroup; k++) {
        /* group names come from diagnosis.json: quoted literals, never code */
        fputs(k ? ", " : "", s);
        rpt_plot_quote(s, groups[k]);
        fprintf(s, " %d", k);
    }
    fprintf(s,
            ")\nset yrange [-0.5:%d.5] reverse\nset xrange [%g:%g]\nset xlabel 'frequency (Hz)'\n"
            "set logscale cb\nset cbrange [%g:%g]\nset cblabel 'held-out error / noise'\n"
            "set palette defined (0 '#ffffcc', 0.5 '#fd8d3c', 1 '#800026')\n"
            "plot $R using 1:2:3:(0.45):4 with boxxyerror fs solid 1.0 noborder lc palette "
            "notitle\n",
            ngroup - 1, fmin, fmax, rmin, rmax > rmin ? rmax : 10 * rmin);
    ema_status st = rpt_embed_plot(c, pl, "Where the calibrated baseline fails: held-out FRF error "
                                      "over the repeat noise, per group of points and frequency "
                                      "range (only ranges beyond twice the noise are shown).",
                               err);
    rpt_plot_free(pl);
    return st;
}

/* The fit column of a candidate: ok, the parameters it left on a bound
 * (a shortcoming of the shared part unless its extension's own: the
 * exclusion says so), why it cannot be adopted. */
static void fit_cell(FILE *h, int ok, const fit_bound_report *cal, const char *excluded)
{
    fputs(ok ? "ok" : "failed", h);
    if (ok && cal && cal->failed) {
        fputs("; on a bound: ", h);
        rpt_on_bound_list(h, cal);
    }
    if (ok && excluded[0]) {
        fputs("; cannot be adopted: ", h);
        rpt_esc(h, excluded);
    }
}

/* One row of a step's table (ok 0: a fit that failed, no figures). */
static void try_row(FILE *h, const diag_result *d, const diag_try *t, const fit_bound_report *cal,
                    int adopted)
{
    fputs(adopted ? "<tr class=\"adopted\"><td>" : "<tr><td>", h);
    rpt_esc(h, rpt_cause_phrase(diag_candidate_name((diag_candidate)t->cand)));
    fputs(adopted ? " (adopted)</td><td>" : "</td><td>", h);
    fit_cell(h, t->ok, cal, t->excluded);
    if (!t->ok) {
        fputs(": ", h);
        rpt_esc(h, t->message);
        fputs("</td><td colspan=\"6\"></td></tr>\n", h);
        return;
    }
    fprintf(h, "</td><td>%.3g</td><td>%.1f</td><td>%.0f&nbsp;%%</td><td>%.1f</td><td>p&nbsp;",
            t->E_heldout, t->E_over_noise, 100 * t->explained, t->z);
    rpt_p_value(h, t->p_value, d->null_replicates);
    fprintf(h, "</td><td>%d</td></tr>\n", t->extra_parameters);
}

/* Every step of the search for causes: the candidates tried on top of the
 * model adopted so far, their held-out figures, what was adopted. */
static void steps_table(FILE *h, const diag_result *d)
{
    fputs("<h3>Candidates, step by step</h3>\n<p>Each step adds every remaining candidate to "
          "the model adopted so far, fits it the same way and tests its held-out gain against "
          "what it would gain on repeat noise alone from that model. z: the mean improvement "
          "per held-out point over its standard error; p: the chance of that gain on noise "
          "alone.</p>\n<div class=\"scroll\"><table class=\"grid\"><tr><th>extension</th>"
          "<th>fit</th><th>held-out FRF error</th><th>&times; repeat noise</th><th>share of "
          "the excess explained</th><th>z</th><th>p</th><th>extra parameters</th></tr>\n", h);
    for (int k = 0; k < d->nstep; k++) {
        const diag_step *st = &d->step[k];
        char model[96];
        diag_set_name(st->start_set, model, sizeof model);
        fprintf(h, "<tr class=\"step\"><th colspan=\"8\">Step %d, on ", k + 1);
        rpt_esc(h, st->start_set ? model : "the baseline");
        fprintf(h, " (%.1f&nbsp;&times; the repeat noise): ", st->E_start_over_noise);
        rpt_esc(h, st->outcome);
        fputs("</th></tr>\n", h);
        for (int i = 0; i < st->ntry; i++) {
            const diag_try *t = &st->tried[i];
            const fit_bound_report *cal = k == 0 ? &d->cand[t->cand].calibration : NULL;
            try_row(h, d, t, cal, st->adopted == t->cand);
        }
    }
    fputs("</table></div>\n", h);
}

/* The one-leg contact test: the leg whose own contact would take most of
 * the baseline's misfit (of a leg and its mirror, the one it softens). */
static void contact_text(FILE *h, const diag_result *d)
{
    const diag_failures *f = &d->failures;
    int top = diag_contact_top(f);
    if (top < 0)
        return;
    char factor[32];
    diag_format_factor(f->contact_factor[top], factor, sizeof factor);
    fprintf(h, "<p>One leg alone: freeing a single leg's contact with the plate would take at "
               "most %.0f %% of the baseline's misfit, for leg %c (its contact spring times ",
            100 * f->contact_share[top], 'A' + top);
    rpt_esc(h, factor);
    fprintf(h, "; a leg losing the plate shows as a large share and a factor well below 1: at "
               "least %.0f %% and at most %.2g make it the verdict's located residual).</p>\n",
            100 * d->one_leg_share, d->one_leg_factor);
}

static void decision_text(FILE *h, const diag_result *d)
{
    fprintf(h, "<p>Decision rule: the held-out data are the last accepted repeat of each point "
               "(%d points); their error floor from the repeat noise alone is %.3g.",
            d->heldout_points, d->noise_floor);
    fprintf(h, " An extension is adopted when its held-out gain has a p-value of at most "
               "%.3g against what it gains on noise alone (false-positive rate %.2g over "
               "the candidates), and removes at least %.0f %% of the baseline's excess and "
               "at least %.0f %% of the floor; otherwise the baseline is adequate when its "
               "excess is at most %.1f &times; the floor. After a cause is adopted the same "
               "rule is applied again with the adopted model in the baseline's place, until "
               "nothing qualifies, the adopted model is too near the floor for any candidate to "
               "gain enough, or %d causes are adopted; the chance of naming a cause beyond a "
               "complete set is at most %.2g.",
            d->alpha / DIAG_NCANDIDATES, d->alpha, 100 * d->min_gain, 100 * d->min_gain_noise,
            d->tau_none, DIAG_MAX_CAUSES, d->alpha);
    fputs("</p>\n", h);
}

ema_status rpt_diagnosis_section(rpt_ctx *c, ema_error *err)
{
    const diag_result *d = c->diag;
    FILE *h = c->html;
    fputs("<h2 id=\"diagnosis\">Diagnosis</h2>\n", h);
    if (!d) {
        fputs("<p class=\"note\">No diagnosis.json: the diagnosis has not run.</p>\n", h);
        return EMA_OK;
    }
    fputs("<p>Adopted: <b>", h);
    if (d->verdict >= 0)
        rpt_adopted_phrase(h, d);
    else
        rpt_esc(h, rpt_cause_phrase(diag_verdict_name(d->verdict)));
    fputs("</b> &mdash; ", h);
    rpt_esc(h, d->reason);
    fputs(".</p>\n<p class=\"note\">Every figure of this section comes from the held-out "
          "test: each model refitted on the training repeats and scored on the held-out repeat. "
          "The calibrated model section shows the calibration on all repeats.</p>\n", h);
    decision_text(h, d);
    ema_status st = diag_located_plot(c, d, err);
    if (!st)
        st = diag_candidates_plot(c, d, err);
    if (st)
        return st;
    steps_table(h, d);
    contact_text(h, d);
    return EMA_OK;
}
