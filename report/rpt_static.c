/* rpt_static.c - the sections that are tables and gnuplot figures:
 * acquisition, the transmissibility and coherence overviews, the identified
 * modes with their AutoMAC, and the calibrated model.  Labels are written
 * for people (units, sensible digits); the raw keys are in the "files" part.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "ema_mac.h"
#include "rpt_int.h"

static void kv_row(FILE *h, const char *label, const char *value)
{
    fputs("<tr><th>", h);
    rpt_esc(h, label);
    fputs("</th><td>", h);
    rpt_esc(h, value);
    fputs("</td></tr>\n", h);
}

static void acq_facts(FILE *h, const acq_file *a)
{
    char v[256], n1[32], n2[32];
    double fs = a->fs_hz, frames = a->frames;
    fputs("<table class=\"kv\">", h);
    if (fs > 0) {
        rpt_fmt_thousands(n1, sizeof n1, fs, 0);
        snprintf(v, sizeof v, "%s Hz", n1);
        kv_row(h, "sample rate", v);
    }
    if (frames > 0 && fs > 0) {
        rpt_fmt_thousands(n1, sizeof n1, frames, 0);
        snprintf(v, sizeof v, "%s samples (%.2f s) per repeat", n1, frames / fs);
        kv_row(h, "record length", v);
    }
    snprintf(v, sizeof v, "%g\xe2\x80\x93%g Hz, %g lines %.3g Hz apart", 0.0, a->band_hi_hz,
             (double)a->lines, a->df_hz);
    kv_row(h, "band", v);
    if (a->alias_free_hz > 0) {
        rpt_fmt_thousands(n1, sizeof n1, a->alias_free_hz, 0);
        snprintf(v, sizeof v, "up to %s Hz", n1);
        kv_row(h, "alias-free", v);
    }
    if (a->plate_drop_hz > 0)
        snprintf(v, sizeof v, "20 dB below its peak from %.0f Hz", a->plate_drop_hz);
    else
        snprintf(v, sizeof v, "within 20 dB of its peak over the whole band");
    kv_row(h, "plate input", v);
    static const char *const quantity[3] = {"displacement", "velocity", "acceleration"};
    snprintf(v, sizeof v, "%s (LDV), delay %.1f \xc2\xb5s compensated", quantity[a->quantity],
             a->delay_us);
    kv_row(h, "response", v);
    if (a->npoint > 0) {
        snprintf(v, sizeof v, "%d measured, %d excluded", a->npoint, a->points_excluded);
        kv_row(h, "points", v);
    }
    snprintf(n1, sizeof n1, "%d", a->repeats_accepted);
    snprintf(n2, sizeof n2, "%d", a->repeats_accepted + a->repeats_rejected);
    snprintf(v, sizeof v, "%s of %s accepted", n1, n2);
    for (int r = 1, k = 0; r < ACQ_NREASONS; r++) {
        if (!a->rejected_by_reason[r])
            continue;
        size_t len = strlen(v);
        snprintf(v + len, sizeof v - len, "%s%d %s",
                 k++ ? ", " : "; left out: ", a->rejected_by_reason[r],
                 acq_reason_name((acq_reason)r));
    }
    kv_row(h, "repeats", v);
    snprintf(v, sizeof v, "%.3f mean over %g\xe2\x80\x93%g Hz", a->mean_coh, a->quality_band_hz[0],
             a->quality_band_hz[1]);
    kv_row(h, "coherence", v);
    fputs("</table>\n", h);
}

static void acq_rejections(FILE *h, const acq_file *a)
{
    int nrej = 0;
    fputs("<h3>Repeats left out</h3>\n", h);
    for (int i = 0; i < a->npoint; i++) {
        const acq_file_point *pt = &a->point[i];
        for (int r = 0; r < pt->nrepeat; r++) {
            const acq_file_repeat *rep = &pt->repeat[r];
            if (rep->reason == ACQ_OK)
                continue;
            if (!nrej++)
                fputs("<table class=\"grid\"><tr><th>point</th><th>repeat</th><th>reason</th>"
                      "<th>why</th></tr>\n", h);
            fputs("<tr><td>", h);
            rpt_esc(h, pt->name);
            fprintf(h, "</td><td>%d</td><td>", rep->repeat);
            rpt_esc(h, acq_reason_name(rep->reason));
            fputs("</td><td>", h);
            rpt_esc(h, rep->message);
            fputs("</td></tr>\n", h);
        }
    }
    fputs(nrej ? "</table>\n" : "<p>None: every repeat was accepted.</p>\n", h);
    fputs("<details><summary>Per-point quality</summary>\n<table class=\"grid\"><tr><th>point"
          "</th><th>status</th><th>accepted repeats</th><th>window</th><th>mean coherence</th>"
          "<th>lines with coherence &ge; 0.9</th><th>masked lines</th></tr>\n", h);
    for (int i = 0; i < a->npoint; i++) {
        const acq_file_point *pt = &a->point[i];
        fputs("<tr><td>", h);
        rpt_esc(h, pt->name);
        fprintf(h, "</td><td>%s</td><td>%d</td><td>%s", pt->excluded ? "excluded" : "ok",
                pt->accepted, pt->tau_s > 0 ? "exponential" : "rectangular");
        fprintf(h, "</td><td>%.3f</td><td>%.0f %%</td><td>%d</td></tr>\n", pt->mean_coh,
                100 * pt->frac_coh_090, pt->masked_lines);
    }
    fputs("</table></details>\n", h);
}

ema_status rpt_acquisition_section(rpt_ctx *c, ema_error *err)
{
    (void)err;
    FILE *h = c->html;
    fputs("<h2 id=\"acquisition\">Acquisition</h2>\n", h);
    if (!c->acq) {
        fputs("<p class=\"note\">No acquire.json: acquisition has not run.</p>\n", h);
        return EMA_OK;
    }
    acq_facts(h, c->acq);
    acq_rejections(h, c->acq);
    return EMA_OK;
}

static void mode_lines(const rpt_ctx *c, FILE *s)
{
    for (size_t m = 0; m < c->nmodes; m++)
        fprintf(s, "set arrow from %g, graph 0 to %g, graph 1 nohead dt 2 lc rgb '#999999'\n",
                c->modes[m].f_hz, c->modes[m].f_hz);
}

/* One datablock per point with data; returns how many were written. */
static size_t frf_blocks(const rpt_ctx *c, FILE *s, int coherence, int *has)
{
    size_t block = 0;
    for (size_t p = 0; p < c->npts; p++) {
        const rpt_point *pt = &c->pts[p];
        const double complex *y = coherence ? pt->coh : pt->t;
        long n = coherence ? pt->ncoh : pt->n, kept = 0;
        has[p] = 0;
        if (!y)
            continue;
        fprintf(s, "$P%zu << EOD\n", p);
        for (long k = 0; k < n; k++) {
            double f = pt->f[k];
            double v = coherence ? creal(y[k]) : cabs(y[k]);
            if (f < c->p.f_lo_hz || f > c->p.f_hi_hz || !isfinite(v) || (!coherence && v <= 0))
                continue; /* out of band or a masked line */
            fprintf(s, "%.6g %.6g\n", f, coherence ? v : 20 * log10(v));
            kept++;
        }
        fputs("EOD\n", s);
        has[p] = kept > 0;
        block += has[p];
    }
    return block;
}

/* One panel per group of points that has data (legs, body parts, other
 * points), two panels a row: a session measured at a subset of the points
 * gets fewer panels, never an empty one (gnuplot refuses a plot with no
 * defined point). */
ema_status rpt_frf_overview(rpt_ctx *c, int coherence, ema_error *err)
{
    static const int order[RPT_GROUPS] = {8, 9, 0, 7, 1, 6, 2, 5, 3, 4, 10};
    int *has = calloc(c->npts, sizeof *has), ngroup = 0, filled[RPT_GROUPS] = {0};
    if (!has)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    for (size_t p = 0; p < c->npts; p++)
        has[p] = coherence ? c->pts[p].coh != NULL : 1;
    for (size_t p = 0; p < c->npts; p++)
        if (has[p])
            filled[rpt_point_group(c->pts[p].name, c->pts[p].part)] = 1;
    for (int g = 0; g < RPT_GROUPS; g++)
        ngroup += filled[g];
    int rows = (ngroup + 1) / 2;
    rpt_plot *pl = ngroup ? rpt_plot_create(c->p.width_px, 40 + 292 * rows) : NULL;
    if (!ngroup) {
        free(has);
        return EMA_OK;
    }
    if (!pl) {
        free(has);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    }
    FILE *s = rpt_plot_script(pl);
    size_t nblock = frf_blocks(c, s, coherence, has);
    memset(filled, 0, sizeof filled);
    for (size_t p = 0; p < c->npts; p++)
        if (has[p])
            filled[rpt_point_group(c->pts[p].name, c->pts[p].part)] = 1;
    ngroup = 0;
    for (int g = 0; g < RPT_GROUPS; g++)
        ngroup += filled[g];
    ema_status st = EMA_OK;
    if (nblock && ngroup) {
        fprintf(s, "set multiplot layout %d,2 margins 0.07,0.98,%.3f,0.97 spacing 0.07,%.3f\n"
                   "set grid\nset key top right font ',9' samplen 2\nset xrange [%g:%g]\n%s",
                rows, 0.2 / rows, 0.3 / rows, c->p.f_lo_hz, c->p.f_hi_hz,
                coherence ? "set yrange [0:1.05]\n" : "set yrange [*:*]\n");
        mode_lines(c, s);
        for (int g = 0; g < RPT_GROUPS; g++) {
            int grp = order[g], first = 1;
            if (!filled[grp])
                continue;
            fprintf(s, "set title '%s' font ',11'\nset ylabel '%s'\nset xlabel 'frequency (Hz)'\n",
                    rpt_group_title[grp], coherence ? "coherence" : "|T| (dB)");
            for (size_t p = 0; p < c->npts; p++) {
                if (!has[p] || rpt_point_group(c->pts[p].name, c->pts[p].part) != grp)
                    continue;
                /* the name as a quoted literal, drawn as written (noenhanced) */
                fprintf(s, "%s $P%zu using 1:2 with lines lw 1.2 title ", first ? "plot" : ",", p);
                rpt_plot_quote(s, c->pts[p].name);
                fputs(" noenhanced", s);
                first = 0;
            }
            fputs("\n", s);
        }
        fputs("unset multiplot\n", s);
        st = rpt_embed_plot(c, pl,
                            coherence ? "Ordinary coherence of every point, grouped by part."
                                      : "Measured acceleration transmissibility (point / plate) "
                                        "of every point, grouped by part; dashed lines: "
                                        "identified modes.",
                            err);
    }
    rpt_plot_free(pl);
    free(has);
    return st;
}

static ema_status automac_plot(rpt_ctx *c, ema_error *err)
{
    rpt_plot *pl = rpt_plot_create(520, 460);
    if (!pl)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    FILE *s = rpt_plot_script(pl);
    fputs("$M << EOD\n", s);
    for (size_t a = 0; a < c->nmodes; a++)
        for (size_t b = 0; b < c->nmodes; b++)
            fprintf(s, "%zu %zu %.4f\n", a + 1, b + 1,
                    ema_mac(c->modes[a].shape, c->modes[b].shape, (int)c->npts));
    fprintf(s,
            "EOD\nset title 'AutoMAC'\nset xrange [0.5:%zu.5]\nset yrange [0.5:%zu.5]\n"
            "set cbrange [0:1]\nset palette defined (0 'white', 1 '#2166ac')\nset xtics 1\n"
            "set ytics 1\nset xlabel 'mode'\nset ylabel 'mode'\nset size ratio -1\n"
            "plot $M using 1:2:3 with image pixels notitle, $M using 1:2:(sprintf('%%.2f',$3)) "
            "with labels font ',9' notitle\n",
            c->nmodes, c->nmodes);
    ema_status st = rpt_embed_plot(c, pl, "AutoMAC of the identified mode set.", err);
    rpt_plot_free(pl);
    return st;
}

/* What the maximum-likelihood refinement did, the bootstrap spread and the
 * background poles it fitted beside the modes. */
static void refinement_text(FILE *h, const idf_modes_file *mf)
{
    const idf_result *r = &mf->res;
    const idf_refinement *rf = &r->refinement;
    if (rf->done) {
        fprintf(h, "<p>Poles refined by maximum likelihood over all FRFs (%d start set%s, %ld "
                   "cost evaluations", rf->nstart, rf->nstart == 1 ? "" : "s", rf->evals);
        if (rf->noise_known && rf->chi2_dof > 0)
            fprintf(h, "; residual %.2f &times; the measured noise level (&chi;&sup2;/dof)",
                    rf->chi2_dof);
        if (rf->nboot > 0)
            fprintf(h, "; %d bootstrap replicates over the repeats", rf->nboot);
        fputs(").</p>\n", h);
    }
    int boot = 0;
    for (int m = 0; m < r->nmode; m++)
        boot |= r->modes[m].boot_f_hz > 0;
    if (boot) {
        fputs("<p>Bootstrap standard errors over the repeats: ", h);
        for (int m = 0; m < r->nmode; m++)
            fprintf(h, "%smode %d &plusmn;%.2g&nbsp;Hz, &zeta; &plusmn;%.2g", m ? "; " : "", m + 1,
                    r->modes[m].boot_f_hz, r->modes[m].boot_zeta);
        fputs(".</p>\n", h);
    }
    if (r->nbg > 0) {
        fputs("<p>Background poles (broad dynamics the refinement fitted beside the modes; not "
              "modes): ", h);
        for (int b = 0; b < r->nbg; b++)
            fprintf(h, "%s%.1f&nbsp;Hz, &zeta; %.2f", b ? "; " : "", r->bg[b].freq_hz,
                    r->bg[b].zeta);
        fputs(".</p>\n", h);
    }
    if (mf->res.window_tau_s > 0)
        fprintf(h, "<p>Frequencies and damping corrected for the exponential window "
                   "(&tau; = %.3g&nbsp;s).</p>\n", mf->res.window_tau_s);
}

ema_status rpt_modes_section(rpt_ctx *c, ema_error *err)
{
    FILE *h = c->html;
    fputs("<h2 id=\"modes\">Identified modes</h2>\n", h);
    if (!c->mf) {
        fputs("<p class=\"note\">No modes.json: identification has not run.</p>\n", h);
        return EMA_OK;
    }
    int have_se = 0;
    for (size_t m = 0; m < c->nmodes; m++)
        have_se |= c->modes[m].se_f_hz > 0;
    fputs("<table class=\"grid\"><tr><th>mode</th><th>frequency (Hz)</th><th>damping ratio</th>"
          "<th>MPC</th><th>MPD (&deg;)</th><th>how selected</th></tr>\n", h);
    for (size_t m = 0; m < c->nmodes; m++) {
        const rpt_mode *mi = &c->modes[m];
        fprintf(h, "<tr><td>%zu</td><td>%.2f", m + 1, mi->f_hz);
        if (have_se && mi->se_f_hz > 0)
            fprintf(h, " &plusmn; %.2g", mi->se_f_hz);
        fprintf(h, "</td><td>%.3f", mi->zeta);
        if (have_se && mi->se_zeta > 0)
            fprintf(h, " &plusmn; %.2g", mi->se_zeta);
        fprintf(h, "</td><td>%.2f</td><td>%.1f</td><td>%s</td></tr>\n", mi->mpc, mi->mpd_deg,
                mi->forced ? "--pick" : "automatic");
    }
    fputs("</table>\n", h);
    if (have_se)
        fputs("<p class=\"note\">&plusmn;: one standard error of the refined pole (from the "
              "likelihood).</p>\n", h);
    refinement_text(h, c->mf);
    return c->nmodes ? automac_plot(c, err) : EMA_OK;
}

static void fit_modes_table(FILE *h, const fit_result *f)
{
    fputs("<table class=\"grid\"><tr><th>mode</th><th>f identified (Hz)</th><th>f model (Hz)"
          "</th><th>error</th><th>&zeta; identified</th><th>&zeta; model</th><th>error</th>"
          "<th>MAC</th><th>WMAC</th></tr>\n", h);
    for (int i = 0; i < f->nmode; i++) {
        const fit_mode_out *m = &f->mode[i];
        fprintf(h, "<tr><td>%d</td><td>%.2f</td>", i + 1, m->f_hz);
        if (m->paired) /* fit.json's reader has refused a pair without a model mode */
            fprintf(h, "<td>%.2f</td><td>%+.1f %%</td><td>%.3f</td><td>%.3f</td><td>%+.1f %%</td>"
                       "<td>%.2f</td><td>%.2f</td></tr>\n",
                    m->f_model_hz, 100 * m->f_err, m->zeta, m->zeta_model, 100 * m->zeta_err,
                    m->mac, m->wmac);
        else
            fputs("<td colspan=\"7\">not paired with a model mode</td></tr>\n", h);
    }
    fputs("</table>\n", h);
}

static void fit_parameters(FILE *h, const fit_result *f)
{
    fputs("<h3>Parameters (95 % intervals)</h3>\n<table class=\"grid\"><tr><th>parameter</th>"
          "<th>value</th><th>unit</th><th>95 % interval</th><th>fitted</th>"
          "<th>physical bounds</th></tr>\n", h);
    for (int i = 0; i < f->nparam; i++) {
        const fit_param_out *m = &f->param[i];
        fputs("<tr><td>", h);
        rpt_esc(h, m->name);
        fprintf(h, "</td><td>%.4g</td><td>", m->value);
        rpt_esc(h, m->unit);
        if (m->ci == 1)
            fprintf(h, "</td><td>%.4g &ndash; %.4g", m->ci_lo, m->ci_hi);
        else /* none, or "unbounded" */
            fputs("</td><td>&ndash;", h);
        fprintf(h, "</td><td>%s</td>", m->fitted ? "yes" : "held");
        fprintf(h, "<td%s>%.3g &ndash; %.3g%s</td></tr>\n", m->at_bound ? " class=\"bad\"" : "",
                m->lo, m->hi, m->at_bound ? " (on it)" : "");
    }
    fputs("</table>\n", h);
    int un = f->ident_ok ? f->unidentifiable_directions : 0;
    fprintf(h, "<p>Identifiability: <b>");
    rpt_esc(h, f->ident_ok ? "ok" : "singular");
    if (un > 0)
        fprintf(h, "</b>; %d parameter combination%s the data cannot fix", un, un > 1 ? "s" : "");
    else
        fputs("</b>", h);
    fputs(".</p>\n", h);
}

static ema_status model_mac_plot(rpt_ctx *c, ema_error *err)
{
    const rpt_model_view *v = &c->base;
    rpt_plot *pl = rpt_plot_create(620, 460);
    if (!pl)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    FILE *s = rpt_plot_script(pl);
    int nshow = 0;
    for (int r = 0; r < v->nmode; r++)
        if (v->f_hz[r] <= 1.5 * c->p.f_hi_hz)
            nshow = r + 1;
    fputs("$X << EOD\n", s);
    for (size_t e = 0; e < c->nmodes; e++)
        for (int r = 0; r < nshow; r++)
            fprintf(s, "%d %zu %.4f\n", r + 1, e + 1,
                    ema_mac(c->modes[e].shape, v->shape + (size_t)r * c->npts, (int)c->npts));
    fputs("EOD\nset xtics (", s);
    for (int r = 0; r < nshow; r++)
        fprintf(s, "%s'%.0f' %d", r ? ", " : "", v->f_hz[r], r + 1);
    fputs(") rotate by 45 right\nset ytics (", s);
    for (size_t e = 0; e < c->nmodes; e++)
        fprintf(s, "%s'%.1f' %zu", e ? ", " : "", c->modes[e].f_hz, e + 1);
    fprintf(s, ")\nset title 'MAC: model vs experiment'\nset xlabel 'model mode (Hz)'\n"
               "set ylabel 'identified mode (Hz)'\nset xrange [0.5:%d.5]\nset yrange [0.5:%zu.5]\n"
               "set cbrange [0:1]\nset palette defined (0 'white', 1 '#b2182b')\n"
               "plot $X using 1:2:3 with image pixels notitle, $X using 1:2:(sprintf('%%.2f',$3)) "
               "with labels font ',8' notitle\n",
            nshow, c->nmodes);
    ema_status st = nshow ? rpt_embed_plot(c, pl, "MAC between the calibrated model's modes (at "
                                                  "the measured points) and the identified modes.",
                                           err)
                          : EMA_OK;
    rpt_plot_free(pl);
    return st;
}

ema_status rpt_fit_section(rpt_ctx *c, ema_error *err)
{
    FILE *h = c->html;
    const fit_result *f = c->fit;
    fputs("<h2 id=\"model\">Calibrated model</h2>\n", h);
    if (!f) {
        fputs("<p class=\"note\">No fit.json: the model has not been calibrated.</p>\n", h);
        return EMA_OK;
    }
    fputs("<p>Model: ", h);
    rpt_esc(h, f->model_name);
    fputs(", calibrated on all accepted repeats (fit.json). The diagnosis refits it on the "
          "training repeats for its held-out test; its figures are in the first screen and the "
          "diagnosis section.</p>\n", h);
    if (f->calibration.failed) {
        fputs("<p class=\"failed\"><b>Calibration failed:</b> ", h);
        rpt_on_bound_list(h, &f->calibration);
        fputs(" ended on a physical bound the data push against; the figures below are not a "
              "fit of this spider.</p>\n", h);
    } else {
        fputs("<p>Calibration on all repeats: ok (no fitted parameter on a physical bound the "
              "data push against)", h);
        if (c->diag && c->diag->baseline_calibration.failed) {
            fputs("; in the diagnosis's refit on the training repeats ", h);
            rpt_on_bound_list(h, &c->diag->baseline_calibration);
            fputs(" ended on a bound", h);
        }
        fputs(".</p>\n", h);
    }
    fit_modes_table(h, f);
    fprintf(h, "<p>%d of %d modes paired; mean frequency error %.2f %%, mean damping "
               "error %.1f %%, mean MAC %.2f; FRF error %.3f.</p>\n",
            f->paired_modes, f->identified_modes, 100 * f->mean_abs_f_err,
            100 * f->mean_abs_zeta_err, f->mean_mac, f->frf_error);
    fit_parameters(h, f);
    if (!c->base.nmode || !c->nmodes)
        return EMA_OK;
    return model_mac_plot(c, err);
}
