/* rpt_live.c - the interactive parts of the page: animated mode shapes on
 * the spider, the stabilisation diagram one can pick poles from, and the
 * FRF viewer.  The page carries its data as one JSON block (written here
 * directly, number by number, so no tree of the whole data is held) and
 * one inline script (rpt_page.js, built into the program), so it works
 * from a file:// URL or an e-mail attachment with no network.
 */
#include <math.h>
#include <string.h>

#include "identify.h"
#include "rpt_int.h"
#include "rpt_page_js.h"

/* A string as a JSON literal that is also safe inside <script>: quotes,
 * backslashes, control characters and '<' escaped. */
static void js_str(FILE *h, const char *s)
{
    fputc('"', h);
    for (; s && *s; s++) {
        unsigned char ch = (unsigned char)*s;
        if (ch == '"' || ch == '\\')
            fprintf(h, "\\%c", ch);
        else if (ch < 0x20 || ch == '<' || ch == '>' || ch == '&')
            fprintf(h, "\\u%04x", ch);
        else
            fputc(ch, h);
    }
    fputc('"', h);
}

/* A number with digits enough for what it shows; null when not finite. */
static void js_num(FILE *h, double v, int digits)
{
    if (isfinite(v))
        fprintf(h, "%.*g", digits, v);
    else
        fputs("null", h);
}

static void js_shape(FILE *h, const double complex *sh, size_t n)
{
    fputc('[', h);
    for (size_t p = 0; p < n; p++) {
        fputs(p ? "," : "", h);
        js_num(h, creal(sh[p]), 4);
        fputc(',', h);
        js_num(h, cimag(sh[p]), 4);
    }
    fputc(']', h);
}

static void data_geometry(const rpt_ctx *c, FILE *h)
{
    fputs("\"geo\":[", h);
    for (size_t g = 0; g < c->ngeo; g++) {
        const rpt_geo *q = &c->geo[g];
        fputs(g ? ",{\"n\":" : "{\"n\":", h);
        js_str(h, q->name);
        fputs(",\"p\":", h);
        js_str(h, q->part);
        fprintf(h, ",\"g\":%d,\"x\":", rpt_point_group(q->name, q->part));
        js_num(h, q->xyz_mm[0], 5);
        fputs(",\"y\":", h);
        js_num(h, q->xyz_mm[1], 5);
        fputs(",\"z\":", h);
        js_num(h, q->xyz_mm[2], 5);
        fprintf(h, ",\"i\":%ld}", q->point);
    }
    fputs("],\"pts\":[", h);
    for (size_t p = 0; p < c->npts; p++) {
        fputs(p ? "," : "", h);
        js_str(h, c->pts[p].name);
    }
    fputs("]", h);
}

/* The model mode nearest f_hz (a pairing the fit or diagnosis made), or -1. */
static int nearest_mode(const rpt_model_view *v, double f_hz)
{
    int best = -1;
    for (int r = 0; r < v->nmode && isfinite(f_hz); r++)
        if (best < 0 || fabs(v->f_hz[r] - f_hz) < fabs(v->f_hz[best] - f_hz))
            best = r;
    return best >= 0 && fabs(v->f_hz[best] - f_hz) <= 0.02 * f_hz + 0.05 ? best : -1;
}

/* The model frequency paired with identified mode m, NaN when it is not
 * paired: fit.json's for the calibrated model, diagnosis.json's for the
 * extended one. */
static double fit_pair_f(const rpt_ctx *c, size_t m)
{
    const fit_result *f = c->fit;
    return m < (size_t)f->nmode && f->mode[m].paired ? f->mode[m].f_model_hz : NAN;
}

static double ext_pair_f(const rpt_ctx *c, size_t m)
{
    const diag_errors *e = diag_extended_errors(c->diag);
    const diag_mode_error *em = m < (size_t)e->nmode ? &e->mode[m] : NULL;
    return em && em->paired && em->has_model ? em->f_model_hz : NAN;
}

static void data_model(const rpt_ctx *c, FILE *h, const rpt_model_view *v,
                       double (*pair_f)(const rpt_ctx *, size_t))
{
    fputs(",{\"label\":", h);
    js_str(h, v->label);
    fputs(",\"modes\":[", h);
    for (size_t m = 0; m < c->nmodes; m++) {
        int r = nearest_mode(v, pair_f(c, m));
        fputs(m ? "," : "", h);
        if (r < 0) {
            fputs("null", h);
            continue;
        }
        fputs("{\"f\":", h);
        js_num(h, v->f_hz[r], 6);
        fputs(",\"z\":", h);
        js_num(h, v->zeta[r], 4);
        fputs(",\"sh\":", h);
        js_shape(h, v->shape + (size_t)r * c->npts, c->npts);
        fputs("}", h);
    }
    fputs("]}", h);
}

static void data_modes(const rpt_ctx *c, FILE *h)
{
    fputs(",\"modes\":[", h);
    for (size_t m = 0; m < c->nmodes; m++) {
        const rpt_mode *mi = &c->modes[m];
        fputs(m ? ",{\"f\":" : "{\"f\":", h);
        js_num(h, mi->f_hz, 6);
        fputs(",\"z\":", h);
        js_num(h, mi->zeta, 4);
        fputs(",\"mpc\":", h);
        js_num(h, mi->mpc, 3);
        fputs(",\"sef\":", h);
        js_num(h, mi->se_f_hz, 3);
        fputs(",\"sez\":", h);
        js_num(h, mi->se_zeta, 3);
        fputs(",\"bf\":", h);
        js_num(h, mi->boot_f_hz, 3);
        fputs(",\"bz\":", h);
        js_num(h, mi->boot_zeta, 3);
        fprintf(h, ",\"forced\":%d,\"sh\":", mi->forced);
        js_shape(h, mi->shape, c->npts);
        fputs("}", h);
    }
    fputs("],\"models\":[{\"label\":\"identified\"}", h);
    if (c->base.nmode)
        data_model(c, h, &c->base, fit_pair_f);
    if (c->ext.nmode)
        data_model(c, h, &c->ext, ext_pair_f);
    fputs("]", h);
}

static void data_poles(const rpt_ctx *c, FILE *h)
{
    static const char *const keys[] = {"o", "f", "z", "m", "s", "mode"};
    fputs(",\"poles\":{", h);
    for (int k = 0; k < 6; k++) {
        fprintf(h, "%s\"%s\":[", k ? "," : "", keys[k]);
        for (size_t i = 0; i < c->npoles; i++) {
            const rpt_pole *p = &c->poles[i];
            fputs(i ? "," : "", h);
            if (k == 0 || k >= 4)
                fprintf(h, "%d", k == 0 ? p->order : k == 4 ? p->selected : p->mode);
            else
                js_num(h, k == 1 ? p->f_hz : k == 2 ? p->zeta : p->mpc, k == 1 ? 6 : 3);
        }
        fputs("]", h);
    }
    fputs(",\"c\":\"", h);
    for (size_t i = 0; i < c->npoles; i++)
        fputc(strchr("svdfomb", c->poles[i].cls) && c->poles[i].cls ? c->poles[i].cls : 'o', h);
    fputs("\"}", h);
    /* what the command line needs to reproduce an edited selection */
    idf_params dp = idf_default_params();
    const idf_modes_file *mf = c->mf;
    fputs(",\"ident\":{\"out\":", h);
    js_str(h, c->out_dir);
    fputs(",\"band\":[", h);
    js_num(h, mf ? mf->band_hz[0] : dp.f_lo_hz, 6);
    fputc(',', h);
    js_num(h, mf ? mf->band_hz[1] : dp.f_hi_hz, 6);
    fprintf(h, "],\"default_band\":[%g,%g],\"max_order\":%d,\"default_max_order\":%d,"
               "\"tol\":%g}",
            dp.f_lo_hz, dp.f_hi_hz, mf ? mf->orders[1] : dp.p_max, dp.p_max, dp.pick_tol);
}

/* Curves at the band lines as dB with 0.01 dB steps: enough for a plot,
 * a third of the bytes of full precision. */
static void db_series(FILE *h, const double complex *y, size_t n, long stride0)
{
    fputc('[', h);
    for (size_t k = 0; k < n; k++) {
        double a = cabs(y[stride0 + (long)k]);
        fputs(k ? "," : "", h);
        if (a > 0 && isfinite(a))
            fprintf(h, "%.2f", 20 * log10(a));
        else
            fputs("null", h);
    }
    fputc(']', h);
}

static void data_curves(const rpt_ctx *c, FILE *h, const char *key, const double complex *all)
{
    fprintf(h, ",\"%s\":", key);
    if (!all) {
        fputs("null", h);
        return;
    }
    fputc('[', h);
    for (size_t p = 0; p < c->npts; p++) {
        fputs(p ? "," : "", h);
        db_series(h, all + p * c->nband, c->nband, 0);
    }
    fputc(']', h);
}

static void data_frf(const rpt_ctx *c, FILE *h)
{
    fputs(",\"frf\":{\"f\":[", h);
    for (size_t k = 0; k < c->nband; k++)
        fprintf(h, "%s%.6g", k ? "," : "", c->band_f[k]);
    fputs("],\"meas\":[", h);
    for (size_t p = 0; p < c->npts; p++) {
        fputs(p ? "," : "", h);
        db_series(h, c->pts[p].t, c->nband, c->band_k0);
    }
    fputs("],\"reps\":[", h);
    for (size_t p = 0; p < c->npts; p++) {
        fputs(p ? ",[" : "[", h);
        for (int r = 0; r < c->pts[p].nrep; r++) {
            fputs(r ? "," : "", h);
            db_series(h, c->pts[p].rep[r], c->nband, c->band_k0);
        }
        fputs("]", h);
    }
    fputs("],\"coh\":[", h);
    for (size_t p = 0; p < c->npts; p++) {
        const rpt_point *pt = &c->pts[p];
        fputs(p ? ",[" : "[", h);
        for (size_t k = 0; pt->coh && k < c->nband; k++) {
            fputs(k ? "," : "", h);
            js_num(h, creal(pt->coh[c->band_k0 + (long)k]), 3);
        }
        fputs("]", h);
    }
    fputs("]", h);
    data_curves(c, h, "lsfd", c->lsfd);
    data_curves(c, h, "base", c->base.nmode ? c->base.frf : NULL);
    data_curves(c, h, "ext", c->ext.nmode ? c->ext.frf : NULL);
    fputs(",\"labels\":{\"base\":", h);
    js_str(h, c->base.label);
    fputs(",\"ext\":", h);
    js_str(h, c->ext.label);
    fputs("}}", h);
}

ema_status rpt_live_sections(rpt_ctx *c, ema_error *err)
{
    (void)err;
    FILE *h = c->html;
    fputs("<section id=\"shapes\"><h2>Mode shapes</h2>\n<div class=\"ctl\">"
          "<label>mode <select id=\"mode-sel\"></select></label> "
          "<label>view <select id=\"view-sel\"><option value=\"persp\">perspective</option>"
          "<option value=\"side\">side</option><option value=\"front\">front</option>"
          "</select></label> "
          "<label>speed <input id=\"speed\" type=\"range\" min=\"0\" max=\"2\" step=\"0.05\" "
          "value=\"0.5\"></label> "
          "<label>amplitude <input id=\"amp\" type=\"range\" min=\"0\" max=\"1\" step=\"0.02\" "
          "value=\"0.4\"></label> <button id=\"play\" type=\"button\">pause</button></div>\n"
          "<div id=\"shape-panels\" class=\"panels\"></div>\n<p class=\"note\" id=\"shape-note\">"
          "Vertical motion of each point, Re(&phi; e<sup>i&omega;t</sup>): a real mode moves in "
          "phase, a complex one travels. Model shapes are scaled and rotated onto the "
          "identified one (least squares). Points without a record (claws) move with the "
          "nearest measured point of their leg.</p>\n"
          "<noscript><p class=\"note\">The animations, the stabilisation diagram and the FRF "
          "viewer need JavaScript.</p></noscript></section>\n", h);
    fputs("<section id=\"stab\"><h2>Stabilisation diagram</h2>\n<p>Poles of every model order; "
          "hover a pole for its figures, click it to add it to or take it out of the "
          "selection.</p>\n<div id=\"stab-plot\" class=\"plot\"></div>\n<div id=\"stab-tip\" "
          "class=\"tip\" hidden></div>\n<p>To reproduce this selection: <code id=\"identify-cmd\">"
          "</code> <button id=\"stab-reset\" type=\"button\">reset</button></p>\n"
          "<ul id=\"cmd-notes\" class=\"note\"></ul></section>\n", h);
    fputs("<section id=\"frf\"><h2>FRF viewer</h2>\n<p>Click a point on the spider.</p>\n"
          "<div class=\"frfv\"><div id=\"frf-skel\"></div><div id=\"frf-plot\" class=\"plot\">"
          "</div></div></section>\n", h);
    return EMA_OK;
}

ema_status rpt_live_script(rpt_ctx *c, ema_error *err)
{
    (void)err;
    FILE *h = c->html;
    fputs("<script type=\"application/json\" id=\"ema-data\">{\"specimen\":", h);
    js_str(h, c->specimen);
    fputc(',', h);
    data_geometry(c, h);
    data_modes(c, h);
    data_poles(c, h);
    data_frf(c, h);
    fputs("}</script>\n<script>\n", h);
    fputs(rpt_page_js, h);
    fputs("</script>\n", h);
    return EMA_OK;
}
