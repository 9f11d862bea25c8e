/* rpt_diag.c - the diagnosis in detail: where the calibrated baseline
 * fails (per group of points and frequency range), the held-out error of
 * every candidate against the repeat-noise floor, and the candidates'
 * figures.  The one-sentence answer is on the first screen (rpt_verdict.c).
 */
#include <math.h>
#include <string.h>

#include "rpt_int.h"

static double num(const json_t *obj, const char *key) { return rpt_num(obj, key); }

/* Held-out FRF error of the baseline and every candidate against the
 * repeat-noise floor: the statistic the decision is made on. */
static ema_status diag_candidates_plot(rpt_ctx *c, json_t *d, ema_error *err)
{
    json_t *cands = json_object_get(d, "candidates");
    double floor_err = num(json_object_get(d, "decision"), "noise_floor");
    double base = num(json_object_get(json_object_get(d, "baseline"), "errors"),
                      "frf_error_heldout");
    if (!json_array_size(cands) || !(base > 0))
        return EMA_OK;
    rpt_plot *pl = rpt_plot_create(c->p.width_px, 380);
    if (!pl)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    FILE *s = rpt_plot_script(pl);
    const char *cause = json_string_value(json_object_get(d, "cause"));
    fprintf(s, "$B << EOD\n0 \"baseline\" %g 0\n", base);
    size_t i;
    json_t *cd;
    json_array_foreach(cands, i, cd)
    {
        const char *name = json_string_value(json_object_get(cd, "cause"));
        double e = num(cd, "frf_error_heldout");
        fprintf(s, "%zu \"%s\" %g %d\n", i + 1, name ? name : "?", e > 0 ? e : NAN,
                name && cause && !strcmp(name, cause) ? 1 : 0);
    }
    fputs("EOD\n", s);
    fprintf(s,
            "set style fill solid 0.8 border -1\nset boxwidth 0.6\nset logscale y\n"
            "set ylabel 'held-out FRF error'\nset grid ytics\nset key top right\n"
            "set xrange [-0.6:%zu.6]\nset xtics rotate by 20 right\n",
            json_array_size(cands));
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
static ema_status diag_located_plot(rpt_ctx *c, json_t *d, ema_error *err)
{
    json_t *ranges = json_object_get(json_object_get(d, "baseline_failures"),
                                     "frequency_ranges_beyond_twice_noise");
    if (!json_array_size(ranges))
        return EMA_OK;
    /* rows: groups in order of appearance; columns: band centres */
    char groups[32][48];
    int ngroup = 0;
    size_t i;
    json_t *r;
    json_array_foreach(ranges, i, r)
    {
        const char *g = json_string_value(json_object_get(r, "group"));
        int k;
        for (k = 0; g && k < ngroup && strcmp(groups[k], g); k++)
            ;
        if (g && k == ngroup && ngroup < 32)
            snprintf(groups[ngroup++], sizeof groups[0], "%s", g);
    }
    if (!ngroup)
        return EMA_OK;
    rpt_plot *pl = rpt_plot_create(c->p.width_px, 120 + 28 * ngroup);
    if (!pl)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    FILE *s = rpt_plot_script(pl);
    fputs("$R << EOD\n", s);
    double fmin = INFINITY, fmax = -INFINITY, rmin = INFINITY, rmax = 0;
    json_array_foreach(ranges, i, r)
    {
        const char *g = json_string_value(json_object_get(r, "group"));
        json_t *band = json_object_get(r, "band_hz");
        double lo = json_number_value(json_array_get(band, 0)),
               hi = json_number_value(json_array_get(band, 1));
        int k;
        for (k = 0; g && k < ngroup && strcmp(groups[k], g); k++)
            ;
        if (!g || k == ngroup)
            continue;
        double ratio = num(r, "heldout_error_over_noise");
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
    for (int k = 0; k < ngroup; k++)
        fprintf(s, "%s'%s' %d", k ? ", " : "", groups[k], k);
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

/* A candidate's probability of a gain this large by chance, under the
 * name the decision rule writes it (either spelling); NaN when absent. */
double rpt_p_value(const json_t *o)
{
    double p = rpt_num(o, "p_value");
    return isfinite(p) ? p : rpt_num(o, "p");
}

static void candidates_table(FILE *h, const json_t *d)
{
    size_t i;
    json_t *cd;
    int have_p = 0;
    json_array_foreach(json_object_get(d, "candidates"), i, cd)
        have_p |= isfinite(rpt_p_value(cd));
    fprintf(h, "<h3>Candidates</h3>\n<table class=\"grid\"><tr><th>extension</th><th>fit</th>"
               "<th>held-out FRF error</th><th>&times; repeat noise</th><th>excess error "
               "explained</th><th>z</th>%s<th>extra parameters</th></tr>\n",
            have_p ? "<th>p</th>" : "");
    const char *cause = json_string_value(json_object_get(d, "cause"));
    json_array_foreach(json_object_get(d, "candidates"), i, cd)
    {
        const char *name = json_string_value(json_object_get(cd, "cause"));
        int adopted = name && cause && !strcmp(name, cause);
        fputs(adopted ? "<tr class=\"adopted\"><td>" : "<tr><td>", h);
        rpt_esc(h, rpt_cause_phrase(name));
        fputs("</td><td>", h);
        if (json_is_true(json_object_get(cd, "calibration_failed")))
            fputs("<b>calibration failed</b>", h);
        else
            rpt_esc(h, json_string_value(json_object_get(cd, "status")));
        fprintf(h, "</td><td>%.3g</td><td>%.1f</td><td>%.0f %%</td><td>%.1f</td>",
                num(cd, "frf_error_heldout"), num(cd, "frf_heldout_over_noise"),
                100 * num(cd, "excess_error_explained"), num(cd, "z"));
        if (have_p)
            fprintf(h, "<td>%.2g</td>", rpt_p_value(cd));
        fprintf(h, "<td>%lld</td></tr>\n",
                (long long)json_integer_value(json_object_get(cd, "extra_parameters")));
    }
    fputs("</table>\n", h);
}

static void decision_text(FILE *h, const json_t *d)
{
    const json_t *dec = json_object_get(d, "decision");
    double floor_err = num(dec, "noise_floor"), tau = num(dec, "tau_none"),
           gain = num(dec, "min_gain"), z = num(dec, "z_min");
    if (!isfinite(floor_err))
        return;
    fprintf(h, "<p>Decision rule: the held-out data are the last accepted repeat of each point "
               "(%.0f points); their error floor from the repeat noise alone is %.3g.",
            num(dec, "heldout_points"), floor_err);
    if (isfinite(tau) && isfinite(gain) && isfinite(z))
        fprintf(h, " An extension is adopted when the baseline's held-out error exceeds %.1f "
                   "&times; that floor, and the extension removes at least %.0f %% of the excess "
                   "with z &ge; %.1f.", tau, 100 * gain, z);
    fputs("</p>\n", h);
}

ema_status rpt_diagnosis_section(rpt_ctx *c, ema_error *err)
{
    const json_t *d = c->diag_json;
    FILE *h = c->html;
    fputs("<h2 id=\"diagnosis\">Diagnosis</h2>\n", h);
    if (!d) {
        fputs("<p class=\"note\">No diagnosis.json: the diagnosis has not run.</p>\n", h);
        return EMA_OK;
    }
    const char *reason = json_string_value(json_object_get(d, "reason"));
    fputs("<p>Adopted: <b>", h);
    rpt_esc(h, rpt_cause_phrase(json_string_value(json_object_get(d, "cause"))));
    fputs("</b>", h);
    if (reason) {
        fputs(" &mdash; ", h);
        rpt_esc(h, reason);
    }
    fputs(".</p>\n", h);
    decision_text(h, d);
    ema_status st = diag_located_plot(c, (json_t *)d, err);
    if (!st)
        st = diag_candidates_plot(c, (json_t *)d, err);
    if (st)
        return st;
    candidates_table(h, d);
    return EMA_OK;
}
