/* report.c - the per-session report page.
 *
 * Design: every section is drawn from the files the stages wrote, never
 * from in-memory state, so `ema report` can be rerun on any OUT_DIR.  Plots
 * are gnuplot scripts with inline datablocks rendered to SVG (plot.h) and
 * pasted into the page; the page has no scripts, no external resources.
 * JSON sections whose schema is richer than a fixed table (fit.json,
 * diagnosis.json) are rendered by a generic object/array-to-table walk so
 * that every figure the stage wrote reaches the reader.
 */
#include "report.h"

#include <complex.h>
#include <dirent.h>
#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "atomic_file.h"
#include "idf_lsfd.h"
#include "identify.h"
#include "model_json.h"
#include "json_out.h"
#include "model.h"
#include "plot.h"
#include "uff.h"

enum { NAME_MAX_LEN = 32, GROUP_COUNT = 10 };

rpt_params rpt_default_params(void)
{
    rpt_params p = {.f_lo_hz = 5.0, .f_hi_hz = 250.0, .width_px = 1100};
    return p;
}

typedef struct {
    char name[NAME_MAX_LEN];
    double x_mm, y_mm;        /* from the node dataset, mm */
    int has_xy;
    const double *f;          /* f: [n] Hz, owned by the UFF file */
    const double complex *t;  /* t: [n] transmissibility, owned by the UFF file */
    const double complex *coh;/* coh: [n] coherence (real part), or NULL */
    long n, ncoh;
    double complex *lsfd;     /* lsfd: [nband] LSFD synthesis at band lines, or NULL */
    double complex *model;    /* model: [nband] calibrated model, equal input, or NULL */
} point_frf;

typedef struct {
    double f_hz, zeta, mpc, mpd;
    size_t nshape;
    char (*shape_name)[NAME_MAX_LEN];
    double complex *shape;    /* shape: [nshape] unit-scaled */
} mode_info;

typedef struct {
    const char *out_dir;
    rpt_params p;
    FILE *html;
    uff_file *frf_file, *coh_file;
    point_frf *pts;
    size_t npts;
    mode_info *modes;
    size_t nmodes;
    json_t *modes_json;
    json_t *fit_json;
    size_t nband;             /* lines of the FRF plots' band */
    double *band_f;           /* band_f: [nband] Hz */
    long band_k0;             /* index of band_f[0] in the UFF abscissa */
    double complex *model_shape; /* model_shape: [nmodel][npts] at the points, or NULL */
    double *model_f;          /* model_f: [nmodel] Hz */
    int nmodel;
} report_ctx;

/* ---- HTML helpers ------------------------------------------------------ */

static void esc(FILE *fp, const char *s)
{
    for (; s && *s; s++) {
        switch (*s) {
        case '<': fputs("&lt;", fp); break;
        case '>': fputs("&gt;", fp); break;
        case '&': fputs("&amp;", fp); break;
        case '"': fputs("&quot;", fp); break;
        default: fputc(*s, fp);
        }
    }
}

/* Render a gnuplot figure into the page; a failed figure is an error,
 * since a report with a silently missing plot misleads. */
static ema_status embed_plot(report_ctx *c, rpt_plot *pl, const char *caption, ema_error *err)
{
    const char *svg;
    size_t len;
    ema_status st = rpt_plot_render(pl, &svg, &len, err);
    if (st) {
        /* name the output and the figure, keeping gnuplot's own words */
        char why[EMA_ERROR_TEXT_MAX];
        snprintf(why, sizeof why, "%s", err->message);
        char path[EMA_PATH_MAX];
        ema_path_join(path, sizeof path, c->out_dir, "report.html", NULL);
        return ema_error_set(err, st, path, 0, "plot \"%.60s...\": %s", caption, why);
    }
    const char *start = strstr(svg, "<svg");
    if (!start)
        return ema_error_set(err, EMA_EDATA, rpt_gnuplot_program(), 0, "no SVG in the output");
    fputs("<figure>", c->html);
    fwrite(start, 1, len - (size_t)(start - svg), c->html);
    fputs("<figcaption>", c->html);
    esc(c->html, caption);
    fputs("</figcaption></figure>\n", c->html);
    return EMA_OK;
}

static void json_value_html(FILE *fp, json_t *v, int depth);

static void json_table(FILE *fp, json_t *v, int depth)
{
    const char *key;
    json_t *val;
    size_t i;
    if (json_is_object(v)) {
        fputs("<table class=\"kv\">", fp);
        json_object_foreach(v, key, val)
        {
            fputs("<tr><th>", fp);
            esc(fp, key);
            fputs("</th><td>", fp);
            json_value_html(fp, val, depth + 1);
            fputs("</td></tr>", fp);
        }
        fputs("</table>", fp);
        return;
    }
    /* an array of objects with the same keys reads best as one table */
    json_t *first = json_array_get(v, 0);
    if (json_is_object(first)) {
        fputs("<table class=\"grid\"><tr>", fp);
        json_object_foreach(first, key, val)
        {
            fputs("<th>", fp);
            esc(fp, key);
            fputs("</th>", fp);
        }
        fputs("</tr>", fp);
        json_array_foreach(v, i, val)
        {
            fputs("<tr>", fp);
            const char *k2;
            json_t *cell;
            json_object_foreach(first, k2, cell)
            {
                fputs("<td>", fp);
                json_value_html(fp, json_object_get(val, k2), depth + 1);
                fputs("</td>", fp);
            }
            fputs("</tr>", fp);
        }
        fputs("</table>", fp);
        return;
    }
    json_array_foreach(v, i, val)
    {
        if (i)
            fputs(", ", fp);
        json_value_html(fp, val, depth + 1);
    }
}

static void json_value_html(FILE *fp, json_t *v, int depth)
{
    if (!v) {
        fputs("&ndash;", fp);
    } else if (json_is_string(v)) {
        esc(fp, json_string_value(v));
    } else if (json_is_integer(v)) {
        fprintf(fp, "%lld", (long long)json_integer_value(v));
    } else if (json_is_real(v)) {
        fprintf(fp, "%.4g", json_real_value(v));
    } else if (json_is_boolean(v)) {
        fputs(json_is_true(v) ? "yes" : "no", fp);
    } else if (json_is_null(v)) {
        fputs("&ndash;", fp);
    } else if (depth > 4) {
        fputs("&hellip;", fp);
    } else {
        json_table(fp, v, depth);
    }
}

/* ---- inputs ------------------------------------------------------------ */

static int point_group(const char *name)
{
    /* legs A..H are groups 0..7, cephalothorax K is 8, abdomen L is 9 */
    if (name[0] >= 'A' && name[0] <= 'H')
        return name[0] - 'A';
    if (name[0] == 'K')
        return 8;
    if (name[0] == 'L')
        return 9;
    return -1;
}

static const char *const group_title[GROUP_COUNT] = {
    "leg A (lr1)", "leg B (lr2)", "leg C (lf2)", "leg D (lf1)",   "leg E (rf1)",
    "leg F (rf2)", "leg G (rr2)", "leg H (rr1)", "cephalothorax", "abdomen"};

/* One colour per group; the body parts dark so they stand out. */
static const char *const group_colour[GROUP_COUNT] = {
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
    "#8c564b", "#e377c2", "#bcbd22", "#000000", "#555555"};

static void first_word(const char *s, char *out, size_t n)
{
    while (*s == ' ')
        s++;
    size_t k = strcspn(s, " \t");
    snprintf(out, n, "%.*s", (int)(k < n ? k : n - 1), s);
}

static ema_status load_frfs(report_ctx *c, ema_error *err)
{
    char path[EMA_PATH_MAX];
    ema_status st = ema_path_join(path, sizeof path, c->out_dir, "frf.uff", err);
    if (st)
        return st;
    if (access(path, R_OK) != 0)
        return ema_error_set(err, EMA_EMISSING, path, 0,
                             "no transmissibilities to report (run ema acquire first)");
    if ((st = uff_read_file(path, &c->frf_file, err)))
        return st;
    size_t n58 = uff_count_type(c->frf_file, 58);
    c->pts = calloc(n58 ? n58 : 1, sizeof *c->pts);
    if (!c->pts)
        return ema_error_set(err, EMA_ENOMEM, path, 0, "out of memory");
    for (long i = uff_next(c->frf_file, 58, -1); i >= 0; i = uff_next(c->frf_file, 58, i)) {
        const uff_58 *r = uff_get_58(c->frf_file, (size_t)i);
        if (r->func_type != UFF_FUNC_TRANSMISSIBILITY && r->func_type != UFF_FUNC_FRF)
            continue;
        point_frf *pt = &c->pts[c->npts++];
        first_word(r->id[0], pt->name, sizeof pt->name);
        pt->f = r->x;
        pt->t = r->y;
        pt->n = r->num_pts;
        for (long k = uff_next(c->frf_file, 2411, -1); k >= 0 && !pt->has_xy;
             k = uff_next(c->frf_file, 2411, k)) {
            const uff_nodes *nd = uff_get_nodes(c->frf_file, (size_t)k);
            for (long q = 0; q < nd->nnode; q++)
                if (nd->node[q].label == r->rsp_node) {
                    pt->x_mm = 1e3 * nd->node[q].x;
                    pt->y_mm = 1e3 * nd->node[q].y;
                    pt->has_xy = 1;
                }
        }
    }
    if (!c->npts)
        return ema_error_set(err, EMA_EMISSING, path, 0, "no transmissibility datasets");

    if ((st = ema_path_join(path, sizeof path, c->out_dir, "coherence.uff", err)))
        return st;
    if (access(path, R_OK) != 0)
        return EMA_OK;
    if ((st = uff_read_file(path, &c->coh_file, err)))
        return st;
    for (long i = uff_next(c->coh_file, 58, -1); i >= 0; i = uff_next(c->coh_file, 58, i)) {
        const uff_58 *r = uff_get_58(c->coh_file, (size_t)i);
        char name[NAME_MAX_LEN];
        first_word(r->id[0], name, sizeof name);
        for (size_t p = 0; p < c->npts; p++)
            if (!strcmp(c->pts[p].name, name)) {
                c->pts[p].coh = r->y;
                c->pts[p].ncoh = r->num_pts;
            }
    }
    return EMA_OK;
}

static json_t *load_json(report_ctx *c, const char *name, ema_error *err, ema_status *st)
{
    char path[EMA_PATH_MAX];
    *st = ema_path_join(path, sizeof path, c->out_dir, name, err);
    if (*st || access(path, R_OK) != 0)
        return NULL;
    json_t *j = ema_json_read(path, err);
    if (!j)
        *st = err->code;
    return j;
}

static ema_status load_modes(report_ctx *c, ema_error *err)
{
    ema_status st;
    c->modes_json = load_json(c, "modes.json", err, &st);
    if (st || !c->modes_json)
        return st;
    json_t *list = json_object_get(c->modes_json, "modes");
    size_t n = json_array_size(list), i;
    c->modes = calloc(n ? n : 1, sizeof *c->modes);
    if (!c->modes)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    json_t *m;
    json_array_foreach(list, i, m)
    {
        mode_info *mi = &c->modes[c->nmodes++];
        mi->f_hz = json_number_value(json_object_get(m, "frequency_hz"));
        mi->zeta = json_number_value(json_object_get(m, "damping_ratio"));
        mi->mpc = json_number_value(json_object_get(m, "mpc"));
        mi->mpd = json_number_value(json_object_get(m, "mpd_deg"));
        json_t *shape = json_object_get(m, "shape");
        size_t ns = json_object_size(shape);
        mi->shape_name = calloc(ns ? ns : 1, sizeof *mi->shape_name);
        mi->shape = calloc(ns ? ns : 1, sizeof *mi->shape);
        if (!mi->shape_name || !mi->shape)
            return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
        const char *key;
        json_t *val;
        json_object_foreach(shape, key, val)
        {
            snprintf(mi->shape_name[mi->nshape], NAME_MAX_LEN, "%s", key);
            mi->shape[mi->nshape++] = json_number_value(json_array_get(val, 0)) +
                                      I * json_number_value(json_array_get(val, 1));
        }
    }
    return EMA_OK;
}


/* Lines of the plotted band, shared by synthesis and model. */
static ema_status set_band(report_ctx *c, ema_error *err)
{
    const point_frf *p0 = &c->pts[0];
    c->band_k0 = -1;
    for (long k = 0; k < p0->n; k++)
        if (p0->f[k] >= c->p.f_lo_hz && p0->f[k] <= c->p.f_hi_hz && p0->f[k] > 0) {
            if (c->band_k0 < 0)
                c->band_k0 = k;
            c->nband++;
        }
    for (size_t p = 1; p < c->npts; p++)
        if (c->pts[p].n != p0->n)
            return ema_error_set(err, EMA_EFORMAT, "frf.uff", 0,
                                 "points %s and %s have different frequency axes", p0->name,
                                 c->pts[p].name);
    if (!c->nband)
        return ema_error_set(err, EMA_ERANGE, "frf.uff", 0, "no line in %g-%g Hz", c->p.f_lo_hz,
                             c->p.f_hi_hz);
    c->band_f = malloc(c->nband * sizeof *c->band_f);
    if (!c->band_f)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    for (size_t k = 0; k < c->nband; k++)
        c->band_f[k] = p0->f[c->band_k0 + (long)k];
    return EMA_OK;
}

/* LSFD synthesis with the identified poles, fitted over the identification
 * band only (outside it the residual terms mean nothing), so the plot shows
 * what the identified modes explain. */
static ema_status lsfd_synthesis(report_ctx *c, ema_error *err)
{
    json_t *list = json_object_get(c->modes_json, "modes");
    json_t *band = json_object_get(c->modes_json, "band_hz");
    double lo = json_number_value(json_array_get(band, 0)),
           hi = json_number_value(json_array_get(band, 1));
    int nm = (int)json_array_size(list);
    if (nm < 1 || !(hi > lo))
        return EMA_OK;
    int nl = 0;
    for (size_t k = 0; k < c->nband; k++)
        nl += c->band_f[k] >= lo && c->band_f[k] <= hi;
    if (nl < 4 * nm + 8)
        return EMA_OK;
    int np = (int)c->npts;
    double complex *lam = malloc((size_t)nm * sizeof *lam);
    double complex *H = malloc((size_t)np * (size_t)nl * sizeof *H);
    double complex *R = malloc((size_t)np * (size_t)nm * sizeof *R);
    double complex *Hs = malloc((size_t)np * (size_t)nl * sizeof *Hs);
    double *f = malloc((size_t)nl * sizeof *f), *w = malloc((size_t)nl * sizeof *w);
    ema_status st = EMA_OK;
    if (!lam || !H || !R || !Hs || !f || !w) {
        st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
        goto done;
    }
    for (int m = 0; m < nm; m++) {
        json_t *l = json_object_get(json_array_get(list, (size_t)m), "lambda");
        lam[m] = json_number_value(json_array_get(l, 0)) + I * json_number_value(json_array_get(l, 1));
        if (!(cimag(lam[m]) > 0))
            goto done; /* no usable pole: leave the synthesis out */
    }
    int q = 0;
    for (size_t k = 0; k < c->nband; k++) {
        if (c->band_f[k] < lo || c->band_f[k] > hi)
            continue;
        f[q] = c->band_f[k];
        w[q] = 1;
        for (int p = 0; p < np; p++) {
            double complex v = c->pts[p].t[c->band_k0 + (long)k];
            H[(size_t)p * (size_t)nl + (size_t)q] = v;
            if (v == 0)
                w[q] = 0; /* masked line */
        }
        q++;
    }
    idf_lsfd *ls = idf_lsfd_create(nl, np, nm, IDF_RES_UPPER | IDF_RES_LOWER, err);
    if (!ls) {
        st = err->code;
        goto done;
    }
    st = idf_lsfd_run(ls, nl, f, w, H, nm, lam, R, Hs, err);
    idf_lsfd_free(ls);
    if (st)
        goto done;
    for (int p = 0; p < np; p++) {
        c->pts[p].lsfd = calloc(c->nband, sizeof *c->pts[p].lsfd);
        if (!c->pts[p].lsfd) {
            st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
            goto done;
        }
        q = 0;
        for (size_t k = 0; k < c->nband; k++)
            if (c->band_f[k] >= lo && c->band_f[k] <= hi)
                c->pts[p].lsfd[k] = Hs[(size_t)p * (size_t)nl + (size_t)q++];
            else
                c->pts[p].lsfd[k] = NAN;
    }
done:
    free(lam);
    free(H);
    free(R);
    free(Hs);
    free(f);
    free(w);
    return st;
}

static const char *part_of(const char *name)
{
    return name[0] == 'K' ? "cephalothorax" : name[0] == 'L' ? "abdomen" : "leg";
}

/* The calibrated model of fit.json under equal input at the measured
 * points, and its modes at the points (for the model-vs-experiment MAC). */
static ema_status model_curves(report_ctx *c, ema_error *err)
{
    ema_status st;
    c->fit_json = load_json(c, "fit.json", err, &st);
    if (st || !c->fit_json)
        return st;
    if (!json_object_get(c->fit_json, "model"))
        return EMA_OK;
    mdl_model *m = mdl_from_json(c->fit_json, "fit.json", err);
    if (!m)
        return err->code;
    int np = (int)c->npts, ndof = mdl_ndof(m);
    mdl_point *pts = calloc((size_t)np, sizeof *pts);
    double complex *t = malloc((size_t)np * c->nband * sizeof *t);
    mdl_mode *modes = malloc((size_t)ndof * sizeof *modes);
    c->model_shape = malloc((size_t)ndof * (size_t)np * sizeof *c->model_shape);
    c->model_f = malloc((size_t)ndof * sizeof *c->model_f);
    if (!pts || !t || !modes || !c->model_shape || !c->model_f) {
        st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
        goto done;
    }
    for (int p = 0; p < np; p++) {
        snprintf(pts[p].name, sizeof pts[p].name, "%.7s", c->pts[p].name);
        snprintf(pts[p].part, sizeof pts[p].part, "%s", part_of(c->pts[p].name));
        pts[p].x_m = 1e-3 * c->pts[p].x_mm;
        pts[p].y_m = 1e-3 * c->pts[p].y_mm;
    }
    mdl_input in;
    mdl_input_default(&in);
    if ((st = mdl_set_points(m, np, pts, err)) ||
        (st = mdl_transmissibility(m, &in, (int)c->nband, c->band_f, NULL, t, err)) ||
        (st = mdl_modes(m, &c->nmodel, modes, NULL, c->model_shape, err)))
        goto done;
    for (int r = 0; r < c->nmodel; r++)
        c->model_f[r] = modes[r].f_hz;
    for (int p = 0; p < np; p++) {
        c->pts[p].model = malloc(c->nband * sizeof *c->pts[p].model);
        if (!c->pts[p].model) {
            st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
            goto done;
        }
        memcpy(c->pts[p].model, t + (size_t)p * c->nband, c->nband * sizeof *t);
    }
done:
    if (st)
        c->nmodel = 0;
    free(pts);
    free(t);
    free(modes);
    mdl_free(m);
    return st;
}

/* ---- sections ---------------------------------------------------------- */

static void mode_lines(report_ctx *c, FILE *s)
{
    for (size_t m = 0; m < c->nmodes; m++)
        fprintf(s, "set arrow from %g, graph 0 to %g, graph 1 nohead dt 2 lc rgb '#999999'\n",
                c->modes[m].f_hz, c->modes[m].f_hz);
}

/* Ten panels (eight legs, cephalothorax, abdomen), five points each. */
static ema_status frf_section(report_ctx *c, int coherence, ema_error *err)
{
    rpt_plot *pl = rpt_plot_create(c->p.width_px, 1500);
    if (!pl)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    FILE *s = rpt_plot_script(pl);
    size_t block = 0;
    for (size_t p = 0; p < c->npts; p++) {
        const point_frf *pt = &c->pts[p];
        const double complex *y = coherence ? pt->coh : pt->t;
        long n = coherence ? pt->ncoh : pt->n;
        if (!y)
            continue;
        fprintf(s, "$P%zu << EOD\n", p);
        for (long k = 0; k < n; k++) {
            double f = pt->f[k];
            if (f < c->p.f_lo_hz || f > c->p.f_hi_hz)
                continue;
            double v = coherence ? creal(y[k]) : cabs(y[k]);
            if (!coherence && v <= 0)
                continue; /* masked line */
            fprintf(s, "%.6g %.6g\n", f, coherence ? v : 20 * log10(v));
        }
        fputs("EOD\n", s);
        block++;
    }
    if (!block) {
        rpt_plot_free(pl);
        return EMA_OK;
    }
    fprintf(s, "set multiplot layout 5,2 margins 0.07,0.98,0.04,0.97 spacing 0.07,0.06\n"
               "set grid\nset key top right font ',9' samplen 2\nset xrange [%g:%g]\n",
            c->p.f_lo_hz, c->p.f_hi_hz);
    fputs(coherence ? "set yrange [0:1.05]\n" : "set yrange [*:*]\n", s);
    mode_lines(c, s);
    for (int g = 0; g < GROUP_COUNT; g++) {
        int order[] = {8, 9, 0, 7, 1, 6, 2, 5, 3, 4}; /* body first, then leg pairs */
        int grp = order[g];
        fprintf(s, "set title '%s' font ',11'\nset ylabel '%s'\nset xlabel 'frequency (Hz)'\n",
                group_title[grp], coherence ? "coherence" : "|T| (dB)");
        int first = 1;
        for (size_t p = 0; p < c->npts; p++) {
            if (point_group(c->pts[p].name) != grp || !(coherence ? c->pts[p].coh : c->pts[p].t))
                continue;
            fprintf(s, "%s $P%zu using 1:2 with lines lw 1.2 title '%s'", first ? "plot" : ",",
                    p, c->pts[p].name);
            first = 0;
        }
        if (first)
            fputs("set label 1 'no data' at graph 0.4, 0.5\nplot NaN notitle\nunset label 1\n", s);
        else
            fputs("\n", s);
    }
    fputs("unset multiplot\n", s);
    ema_status st = embed_plot(c, pl,
                               coherence ? "Ordinary coherence of every point, grouped by part."
                                         : "Measured acceleration transmissibility (point / plate) "
                                           "of every point, grouped by part; dashed lines: "
                                           "identified modes.",
                               err);
    rpt_plot_free(pl);
    return st;
}

static ema_status stabilisation_section(report_ctx *c, ema_error *err)
{
    char path[EMA_PATH_MAX];
    ema_status st = ema_path_join(path, sizeof path, c->out_dir, "stabilisation.csv", err);
    if (st)
        return st;
    FILE *in = fopen(path, "r");
    if (!in)
        return EMA_OK;
    rpt_plot *pl = rpt_plot_create(c->p.width_px, 520);
    if (!pl) {
        fclose(in);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    }
    FILE *s = rpt_plot_script(pl);
    /* columns by header name, so added columns do not break the plot */
    char line[1024];
    int col_order = -1, col_f = -1, col_class = -1, col_sel = -1, ncol = 0;
    if (fgets(line, sizeof line, in)) {
        char *save, *tok = strtok_r(line, ",\r\n", &save);
        for (; tok; tok = strtok_r(NULL, ",\r\n", &save), ncol++) {
            if (!strcmp(tok, "order"))
                col_order = ncol;
            else if (!strcmp(tok, "f_hz") || !strcmp(tok, "frequency_hz"))
                col_f = ncol;
            else if (!strcmp(tok, "class"))
                col_class = ncol;
            else if (!strcmp(tok, "selected"))
                col_sel = ncol;
        }
    }
    if (col_order < 0 || col_f < 0) {
        fclose(in);
        rpt_plot_free(pl);
        return ema_error_set(err, EMA_EFORMAT, path, 1, "needs 'order' and 'f_hz' columns");
    }
    static const char *const classes[] = {"s", "v", "d", "f", "o"};
    FILE *blocks[6];
    char *bufs[6] = {0};
    size_t lens[6] = {0};
    for (int b = 0; b < 6; b++)
        blocks[b] = open_memstream(&bufs[b], &lens[b]);
    long lineno = 1;
    while (fgets(line, sizeof line, in)) {
        lineno++;
        char *fields[16] = {0}, *save;
        int nf = 0;
        for (char *tok = strtok_r(line, ",\r\n", &save); tok && nf < 16;
             tok = strtok_r(NULL, ",\r\n", &save))
            fields[nf++] = tok;
        if (nf <= col_order || nf <= col_f)
            continue;
        double f = atof(fields[col_f]);
        int order = atoi(fields[col_order]);
        int b = 4;
        if (col_class >= 0 && col_class < nf)
            for (int k = 0; k < 5; k++)
                if (!strcmp(fields[col_class], classes[k]))
                    b = k;
        fprintf(blocks[b], "%g %d\n", f, order);
        if (col_sel >= 0 && col_sel < nf && (atoi(fields[col_sel]) == 1 ||
                                               !strcmp(fields[col_sel], "true")))
            fprintf(blocks[5], "%g %d\n", f, order);
    }
    fclose(in);
    const char *titles[] = {"stable (all)", "stable f + shape", "stable f + damping",
                            "stable f", "new / unstable", "selected"};
    const char *styles[] = {"pt 7 ps 0.5 lc rgb '#1b7837'", "pt 6 ps 0.5 lc rgb '#5aae61'",
                            "pt 4 ps 0.5 lc rgb '#762a83'", "pt 2 ps 0.4 lc rgb '#9970ab'",
                            "pt 1 ps 0.3 lc rgb '#bbbbbb'", "pt 3 ps 1.2 lw 2 lc rgb '#d73027'"};
    int any = 0;
    for (int b = 0; b < 6; b++) {
        fclose(blocks[b]);
        fprintf(s, "$S%d << EOD\n%sEOD\n", b, lens[b] ? bufs[b] : "NaN NaN\n");
        any |= lens[b] > 0;
        free(bufs[b]);
    }
    if (!any) {
        rpt_plot_free(pl);
        return EMA_OK;
    }
    /* mean |T| over the points as the classic backdrop */
    fputs("$MEAN << EOD\n", s);
    const point_frf *p0 = &c->pts[0];
    for (long k = 0; k < p0->n; k++) {
        if (p0->f[k] < c->p.f_lo_hz || p0->f[k] > c->p.f_hi_hz)
            continue;
        double sum = 0;
        size_t cnt = 0;
        for (size_t p = 0; p < c->npts; p++)
            if (k < c->pts[p].n && cabs(c->pts[p].t[k]) > 0) {
                sum += cabs(c->pts[p].t[k]);
                cnt++;
            }
        if (cnt)
            fprintf(s, "%g %g\n", p0->f[k], sum / (double)cnt);
    }
    fputs("EOD\n", s);
    fprintf(s,
            "set xrange [%g:%g]\nset xlabel 'frequency (Hz)'\nset ylabel 'model order'\n"
            "set y2label 'mean |T|'\nset logscale y2\nset y2tics\nset grid\n"
            "set key outside right top font ',9'\n",
            c->p.f_lo_hz, c->p.f_hi_hz);
    fputs("plot $MEAN using 1:2 axes x1y2 with lines lc rgb '#444444' title 'mean |T|'", s);
    for (int b = 0; b < 6; b++)
        fprintf(s, ", $S%d using 1:2 with points %s title '%s'", b, styles[b], titles[b]);
    fputs("\n", s);
    st = embed_plot(c, pl, "Stabilisation diagram: poles per model order by class; crosses: the "
                           "poles selected automatically.", err);
    rpt_plot_free(pl);
    return st;
}

static double mac(const double complex *a, const double complex *b, size_t n)
{
    double complex ab = 0;
    double aa = 0, bb = 0;
    for (size_t i = 0; i < n; i++) {
        ab += conj(a[i]) * b[i];
        aa += creal(conj(a[i]) * a[i]);
        bb += creal(conj(b[i]) * b[i]);
    }
    return aa > 0 && bb > 0 ? creal(ab * conj(ab)) / (aa * bb) : 0;
}

static ema_status modes_section(report_ctx *c, ema_error *err)
{
    FILE *h = c->html;
    fputs("<h2>Identified modes</h2>\n", h);
    if (!c->modes_json) {
        fputs("<p class=\"note\">No modes.json: identification has not run.</p>\n", h);
        return EMA_OK;
    }
    fputs("<table class=\"grid\"><tr><th>mode</th><th>frequency (Hz)</th><th>damping ratio</th>"
          "<th>MPC</th><th>MPD (&deg;)</th></tr>\n",
          h);
    for (size_t m = 0; m < c->nmodes; m++)
        fprintf(h, "<tr><td>%zu</td><td>%.2f</td><td>%.3f</td><td>%.2f</td><td>%.1f</td></tr>\n",
                m + 1, c->modes[m].f_hz, c->modes[m].zeta, c->modes[m].mpc, c->modes[m].mpd);
    fputs("</table>\n", h);
    if (!c->nmodes)
        return EMA_OK;

    rpt_plot *pl = rpt_plot_create(520, 460);
    if (!pl)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    FILE *s = rpt_plot_script(pl);
    fputs("$M << EOD\n", s);
    for (size_t a = 0; a < c->nmodes; a++)
        for (size_t b = 0; b < c->nmodes; b++)
            fprintf(s, "%zu %zu %.4f\n", a + 1, b + 1,
                    c->modes[a].nshape == c->modes[b].nshape
                        ? mac(c->modes[a].shape, c->modes[b].shape, c->modes[a].nshape)
                        : 0.0);
    fprintf(s,
            "EOD\nset title 'AutoMAC'\nset xrange [0.5:%zu.5]\nset yrange [0.5:%zu.5]\n"
            "set cbrange [0:1]\nset palette defined (0 'white', 1 '#2166ac')\nset xtics 1\n"
            "set ytics 1\nset xlabel 'mode'\nset ylabel 'mode'\nset size ratio -1\n"
            "plot $M using 1:2:3 with image pixels notitle, $M using 1:2:(sprintf('%%.2f',$3)) "
            "with labels font ',9' notitle\n",
            c->nmodes, c->nmodes);
    ema_status st = embed_plot(c, pl, "AutoMAC of the identified mode set.", err);
    rpt_plot_free(pl);
    if (st)
        return st;

    fputs("<h2>Mode shapes</h2>\n<p>Top view: each point coloured by the real part of the "
          "unit-scaled shape (rotated to be mostly real), its size by the magnitude. Side view: "
          "the same value against the forward position.</p>\n",
          h);
    for (size_t m = 0; m < c->nmodes; m++) {
        const mode_info *mi = &c->modes[m];
        pl = rpt_plot_create(c->p.width_px, 420);
        if (!pl)
            return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
        s = rpt_plot_script(pl);
        for (int g = 0; g < GROUP_COUNT; g++) {
            fprintf(s, "$G%d << EOD\n", g);
            /* legs drawn distal (1) to proximal (5) so the line follows the leg */
            for (char k = '0'; k <= '9'; k++)
                for (size_t q = 0; q < mi->nshape; q++) {
                    const char *nm = mi->shape_name[q];
                    if (point_group(nm) != g || nm[1] != k)
                        continue;
                    for (size_t p = 0; p < c->npts; p++)
                        if (!strcmp(c->pts[p].name, nm) && c->pts[p].has_xy)
                            fprintf(s, "%g %g %g %g\n", c->pts[p].x_mm, c->pts[p].y_mm,
                                    creal(mi->shape[q]), cabs(mi->shape[q]));
                }
            fputs("NaN NaN NaN NaN\nEOD\n", s);
        }
        fprintf(s,
                "set multiplot layout 1,2 title 'mode %zu: %.2f Hz, damping %.3f'\n"
                "set palette defined (-1 '#b2182b', 0 '#f7f7f7', 1 '#2166ac')\nset cbrange [-1:1]\n"
                "set size ratio -1\nset xlabel 'x (mm, right)'\nset ylabel 'y (mm, forward)'\n"
                "set grid\nplot ",
                m + 1, mi->f_hz, mi->zeta);
        for (int g = 0; g < GROUP_COUNT; g++)
            fprintf(s, "%s$G%d using 1:2 with lines lc rgb '#aaaaaa' notitle, $G%d using "
                       "1:2:(0.6+1.8*$4):3 with points pt 7 ps variable lc palette notitle",
                    g ? ", " : "", g, g);
        fputs("\nset size noratio\nset xlabel 'y (mm, forward)'\nset ylabel 'Re shape'\n"
              "set yrange [-1.1:1.1]\nunset colorbox\nplot ",
              s);
        for (int g = 0; g < GROUP_COUNT; g++)
            fprintf(s, "%s$G%d using 2:3 with linespoints pt 7 ps 0.6 lw %d lc rgb '%s' title '%s'",
                    g ? ", " : "", g, g >= 8 ? 3 : 1, group_colour[g], group_title[g]);
        fputs("\nunset multiplot\n", s);
        char caption[128];
        snprintf(caption, sizeof caption, "Mode %zu at %.2f Hz: top view and side view.", m + 1,
                 mi->f_hz);
        st = embed_plot(c, pl, caption, err);
        rpt_plot_free(pl);
        if (st)
            return st;
    }
    return EMA_OK;
}


/* Index of the point shown for a group in the comparison figure: the
 * proximal leg point *5 (as the paper compares), K0 / L0 on the body. */
static int group_point(const report_ctx *c, int grp)
{
    static const char letters[] = "ABCDEFGHKL";
    char want[4] = {letters[grp], grp >= 8 ? '0' : '5', '\0'};
    int fallback = -1;
    for (size_t p = 0; p < c->npts; p++) {
        if (!strcmp(c->pts[p].name, want))
            return (int)p;
        if (fallback < 0 && point_group(c->pts[p].name) == grp)
            fallback = (int)p;
    }
    return fallback;
}

static ema_status comparison_section(report_ctx *c, ema_error *err)
{
    int have_lsfd = c->pts[0].lsfd != NULL, have_model = c->pts[0].model != NULL;
    if (!have_lsfd && !have_model)
        return EMA_OK;
    rpt_plot *pl = rpt_plot_create(c->p.width_px, 1500);
    if (!pl)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    FILE *s = rpt_plot_script(pl);
    for (int g = 0; g < GROUP_COUNT; g++) {
        int p = group_point(c, g);
        fprintf(s, "$C%d << EOD\n", g);
        for (size_t k = 0; p >= 0 && k < c->nband; k++) {
            const point_frf *pt = &c->pts[p];
            double meas = cabs(pt->t[c->band_k0 + (long)k]);
            double ls = have_lsfd ? cabs(pt->lsfd[k]) : NAN;
            double mo = have_model ? cabs(pt->model[k]) : NAN;
            fprintf(s, "%g %g %g %g\n", c->band_f[k], meas > 0 ? 20 * log10(meas) : NAN,
                    ls > 0 ? 20 * log10(ls) : NAN, mo > 0 ? 20 * log10(mo) : NAN);
        }
        fputs("NaN NaN NaN NaN\nEOD\n", s);
    }
    fprintf(s, "set multiplot layout 5,2 margins 0.07,0.98,0.04,0.97 spacing 0.07,0.06\n"
               "set grid\nset key top right font ',9' samplen 2\nset xrange [%g:%g]\n"
               "set datafile missing NaN\n",
            c->p.f_lo_hz, c->p.f_hi_hz);
    mode_lines(c, s);
    int order[] = {8, 9, 0, 7, 1, 6, 2, 5, 3, 4};
    for (int g = 0; g < GROUP_COUNT; g++) {
        int grp = order[g], p = group_point(c, grp);
        fprintf(s, "set title '%s %s' font ',11'\nset ylabel '|T| (dB)'\n"
                   "set xlabel 'frequency (Hz)'\n",
                group_title[grp], p >= 0 ? c->pts[p].name : "(no point)");
        fprintf(s, "plot $C%d using 1:2 with lines lw 3 lc rgb '#bbbbbb' title 'measured'",
                grp);
        if (have_lsfd)
            fprintf(s, ", $C%d using 1:3 with lines lw 1.2 dt 2 lc rgb '#2166ac' title 'LSFD synthesis'",
                    grp);
        if (have_model)
            fprintf(s, ", $C%d using 1:4 with lines lw 1.5 lc rgb '#d6604d' title 'model'", grp);
        fputs("\n", s);
    }
    fputs("unset multiplot\n", s);
    ema_status st = embed_plot(c, pl, "Measured transmissibility against the LSFD synthesis of "
                                      "the identified modes and the calibrated model (equal "
                                      "input), one point per part.", err);
    rpt_plot_free(pl);
    return st;
}

/* Shapes of identified mode m aligned with c->pts (0 where absent). */
static void identified_shape(const report_ctx *c, size_t m, double complex *out)
{
    const mode_info *mi = &c->modes[m];
    for (size_t p = 0; p < c->npts; p++) {
        out[p] = 0;
        for (size_t q = 0; q < mi->nshape; q++)
            if (!strcmp(mi->shape_name[q], c->pts[p].name))
                out[p] = mi->shape[q];
    }
}

static double mac(const double complex *a, const double complex *b, size_t n);

static ema_status fit_section(report_ctx *c, ema_error *err)
{
    FILE *h = c->html;
    fputs("<h2>Calibrated model</h2>\n", h);
    if (!c->fit_json) {
        fputs("<p class=\"note\">No fit.json: the model has not been calibrated.</p>\n", h);
        return EMA_OK;
    }
    json_t *f = c->fit_json;
    const char *model_name = json_string_value(json_object_get(f, "model_name"));
    if (model_name) {
        fputs("<p>Model: ", h);
        esc(h, model_name);
        fputs("</p>\n", h);
    }
    fputs("<table class=\"grid\"><tr><th>mode</th><th>f identified (Hz)</th><th>f model (Hz)"
          "</th><th>error</th><th>&zeta; identified</th><th>&zeta; model</th><th>error</th>"
          "<th>MAC</th><th>WMAC</th></tr>\n",
          h);
    size_t i;
    json_t *m;
    json_array_foreach(json_object_get(f, "modes"), i, m)
    {
        json_t *id = json_object_get(m, "identified"), *mo = json_object_get(m, "model");
        int paired = json_is_true(json_object_get(m, "paired"));
        fprintf(h, "<tr><td>%lld</td><td>%.2f</td>", (long long)json_integer_value(json_object_get(m, "mode")),
                json_number_value(json_object_get(id, "frequency_hz")));
        if (paired)
            fprintf(h, "<td>%.2f</td><td>%+.1f %%</td><td>%.3f</td><td>%.3f</td><td>%+.1f %%</td>"
                       "<td>%.2f</td><td>%.2f</td></tr>\n",
                    json_number_value(json_object_get(mo, "frequency_hz")),
                    100 * json_number_value(json_object_get(m, "frequency_error")),
                    json_number_value(json_object_get(id, "damping_ratio")),
                    json_number_value(json_object_get(mo, "damping_ratio")),
                    100 * json_number_value(json_object_get(m, "damping_error")),
                    json_number_value(json_object_get(m, "mac")),
                    json_number_value(json_object_get(m, "wmac")));
        else
            fprintf(h, "<td colspan=\"7\">not paired with a model mode</td></tr>\n");
    }
    fputs("</table>\n<h3>Errors</h3>\n", h);
    json_value_html(h, json_object_get(f, "errors"), 0);
    fputs("\n<h3>Parameters (95 % intervals)</h3>\n<table class=\"grid\"><tr><th>parameter</th>"
          "<th>value</th><th>unit</th><th>95 % interval</th><th>fitted</th></tr>\n",
          h);
    json_array_foreach(json_object_get(f, "parameters"), i, m)
    {
        fputs("<tr><td>", h);
        esc(h, json_string_value(json_object_get(m, "name")));
        fprintf(h, "</td><td>%.4g</td><td>", json_number_value(json_object_get(m, "value")));
        esc(h, json_string_value(json_object_get(m, "unit")));
        fputs("</td><td>", h);
        json_value_html(h, json_object_get(m, "ci95"), 3);
        fprintf(h, "</td><td>%s</td></tr>\n",
                json_is_true(json_object_get(m, "fitted")) ? "yes" : "held");
    }
    fputs("</table>\n", h);
    json_t *ident = json_object_get(f, "identifiability");
    if (ident) {
        fputs("<h3>Identifiability</h3>\n<table class=\"kv\">", h);
        const char *keys[] = {"status", "covariance", "unidentifiable_directions",
                              "held_parameters"};
        for (int k = 0; k < 4; k++) {
            json_t *v = json_object_get(ident, keys[k]);
            if (!v)
                continue;
            fprintf(h, "<tr><th>%s</th><td>", keys[k]);
            json_value_html(h, v, 3);
            fputs("</td></tr>", h);
        }
        fputs("</table>\n", h);
        json_t *weak = json_object_get(ident, "weakest_directions");
        if (json_array_size(weak)) {
            fputs("<p>Weakest parameter combinations (singular value ratio, parameters "
                  "involved):</p>\n",
                  h);
            json_value_html(h, weak, 1);
        }
    }
    if (!c->nmodel || !c->nmodes)
        return EMA_OK;
    double complex *a = malloc(c->npts * sizeof *a);
    if (!a)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    rpt_plot *pl = rpt_plot_create(620, 460);
    if (!pl) {
        free(a);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    }
    FILE *s = rpt_plot_script(pl);
    int nshow = 0;
    for (int r = 0; r < c->nmodel; r++)
        if (c->model_f[r] <= 1.5 * c->p.f_hi_hz)
            nshow = r + 1;
    fputs("$X << EOD\n", s);
    for (size_t e = 0; e < c->nmodes; e++) {
        identified_shape(c, e, a);
        for (int r = 0; r < nshow; r++)
            fprintf(s, "%d %zu %.4f\n", r + 1, e + 1,
                    mac(a, c->model_shape + (size_t)r * c->npts, c->npts));
    }
    fputs("EOD\n", s);
    fputs("set xtics (", s);
    for (int r = 0; r < nshow; r++)
        fprintf(s, "%s'%.0f' %d", r ? ", " : "", c->model_f[r], r + 1);
    fputs(") rotate by 45 right\nset ytics (", s);
    for (size_t e = 0; e < c->nmodes; e++)
        fprintf(s, "%s'%.1f' %zu", e ? ", " : "", c->modes[e].f_hz, e + 1);
    fprintf(s, ")\nset title 'MAC: model vs experiment'\nset xlabel 'model mode (Hz)'\n"
               "set ylabel 'identified mode (Hz)'\nset xrange [0.5:%d.5]\nset yrange [0.5:%zu.5]\n"
               "set cbrange [0:1]\nset palette defined (0 'white', 1 '#b2182b')\n"
               "plot $X using 1:2:3 with image pixels notitle, $X using 1:2:(sprintf('%%.2f',$3)) with "
               "labels font ',8' notitle\n",
            nshow, c->nmodes);
    free(a);
    ema_status st = embed_plot(c, pl, "MAC between the calibrated model's modes (at the measured "
                                      "points) and the identified modes.", err);
    rpt_plot_free(pl);
    return st;
}


static ema_status acquisition_section(report_ctx *c, ema_error *err)
{
    ema_status st;
    json_t *a = load_json(c, "acquire.json", err, &st);
    if (st)
        return st;
    FILE *h = c->html;
    fputs("<h2>Acquisition</h2>\n", h);
    if (!a) {
        fputs("<p class=\"note\">No acquire.json: acquisition has not run.</p>\n", h);
        return EMA_OK;
    }
    /* the scalars and the summary; per-point detail goes in a fold */
    fputs("<table class=\"kv\">", h);
    const char *key;
    json_t *v;
    json_object_foreach(a, key, v)
    {
        if (json_is_array(v) && !json_array_size(v))
            continue;
        if (!strcmp(key, "points") || !strcmp(key, "thresholds"))
            continue;
        fputs("<tr><th>", h);
        esc(h, key);
        fputs("</th><td>", h);
        json_value_html(h, v, 1);
        fputs("</td></tr>", h);
    }
    fputs("</table>\n<h3>Repeats left out</h3>\n", h);
    size_t i, r, nrej = 0;
    json_t *pt, *rep;
    json_t *points = json_object_get(a, "points");
    json_array_foreach(points, i, pt)
    {
        json_array_foreach(json_object_get(pt, "repeats"), r, rep)
        {
            const char *status = json_string_value(json_object_get(rep, "status"));
            if (status && !strcmp(status, "accepted"))
                continue;
            if (!nrej++)
                fputs("<table class=\"grid\"><tr><th>point</th><th>repeat</th><th>reason</th>"
                      "<th>why</th></tr>\n",
                      h);
            fputs("<tr><td>", h);
            esc(h, json_string_value(json_object_get(pt, "name")));
            fprintf(h, "</td><td>%lld</td><td>", (long long)json_integer_value(json_object_get(rep, "repeat")));
            esc(h, json_string_value(json_object_get(rep, "reason")));
            fputs("</td><td>", h);
            esc(h, json_string_value(json_object_get(rep, "message")));
            fputs("</td></tr>\n", h);
        }
    }
    fputs(nrej ? "</table>\n" : "<p>None: every repeat was accepted.</p>\n", h);
    fputs("<details><summary>Per-point quality</summary>\n<table class=\"grid\"><tr><th>point"
          "</th><th>status</th><th>accepted repeats</th><th>window</th><th>mean coherence</th>"
          "<th>lines with coherence &ge; 0.9</th><th>masked lines</th></tr>\n",
          h);
    json_array_foreach(points, i, pt)
    {
        fputs("<tr><td>", h);
        esc(h, json_string_value(json_object_get(pt, "name")));
        fputs("</td><td>", h);
        esc(h, json_string_value(json_object_get(pt, "status")));
        fprintf(h, "</td><td>%lld</td><td>", (long long)json_integer_value(json_object_get(pt, "accepted")));
        esc(h, json_string_value(json_object_get(json_object_get(pt, "window"), "type")));
        fprintf(h, "</td><td>%.3f</td><td>%.0f %%</td><td>%lld</td></tr>\n",
                json_number_value(json_object_get(pt, "mean_coherence_quality_band")),
                100 * json_number_value(json_object_get(pt, "fraction_coherence_ge_0_9")),
                (long long)json_integer_value(json_object_get(pt, "masked_lines")));
    }
    fputs("</table></details>\n", h);
    json_decref(a);
    return EMA_OK;
}


static double num(json_t *obj, const char *key)
{
    json_t *v = json_object_get(obj, key);
    return json_is_number(v) ? json_number_value(v) : NAN;
}

/* Held-out FRF error of the baseline and every candidate against the
 * repeat-noise floor: the statistic the decision is made on. */
static ema_status diag_candidates_plot(report_ctx *c, json_t *d, ema_error *err)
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
    ema_status st = embed_plot(c, pl, "Held-out FRF error of the calibrated baseline and of "
                                      "each candidate extension (red: the one adopted), against "
                                      "what the repeat noise alone would give.", err);
    rpt_plot_free(pl);
    return st;
}

/* Where the baseline fails: held-out error over noise per group of points
 * and frequency range. */
static ema_status diag_located_plot(report_ctx *c, json_t *d, ema_error *err)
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
    ema_status st = embed_plot(c, pl, "Where the calibrated baseline fails: held-out FRF error "
                                      "over the repeat noise, per group of points and frequency "
                                      "range (only ranges beyond twice the noise are shown).",
                               err);
    rpt_plot_free(pl);
    return st;
}

static void diag_mode_table(FILE *h, json_t *d)
{
    json_t *bm = json_object_get(json_object_get(json_object_get(d, "baseline"), "errors"), "modes");
    json_t *em = json_object_get(json_object_get(json_object_get(d, "extended"), "errors"), "modes");
    if (!json_array_size(bm))
        return;
    const char *ext = json_string_value(json_object_get(json_object_get(d, "extended"), "name"));
    fputs("<h3>Baseline against extended model, on held-out data</h3>\n<table class=\"grid\">"
          "<tr><th rowspan=\"2\">mode</th><th rowspan=\"2\">f (Hz)</th><th colspan=\"3\">baseline"
          "</th><th colspan=\"3\">",
          h);
    esc(h, ext ? ext : "extended");
    fputs("</th></tr><tr><th>f error</th><th>&zeta; error</th><th>MAC</th><th>f error</th>"
          "<th>&zeta; error</th><th>MAC</th></tr>\n",
          h);
    size_t i;
    json_t *b;
    json_array_foreach(bm, i, b)
    {
        json_t *e = json_array_get(em, i);
        fprintf(h, "<tr><td>%zu</td><td>%.2f</td>", i + 1, num(b, "frequency_hz"));
        json_t *row[2] = {b, e};
        for (int k = 0; k < 2; k++) {
            if (row[k] && json_is_true(json_object_get(row[k], "paired")))
                fprintf(h, "<td>%+.2f %%</td><td>%+.1f %%</td><td>%.3f</td>",
                        100 * num(row[k], "frequency_error"), 100 * num(row[k], "damping_error"),
                        num(row[k], "mac"));
            else
                fputs("<td colspan=\"3\">not paired</td>", h);
        }
        fputs("</tr>\n", h);
    }
    fputs("</table>\n", h);
}


/* PNG bytes as base64 into the page, so the study plots stay inside the
 * one file. */
static int embed_png(FILE *h, const char *path)
{
    static const char b64[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    FILE *in = fopen(path, "rb");
    if (!in)
        return -1;
    unsigned char buf[3];
    size_t n;
    fputs("<img alt=\"study plot\" style=\"max-width:100%\" src=\"data:image/png;base64,", h);
    while ((n = fread(buf, 1, 3, in)) > 0) {
        unsigned v = (unsigned)buf[0] << 16 | (n > 1 ? (unsigned)buf[1] << 8 : 0) |
                     (n > 2 ? buf[2] : 0);
        fputc(b64[v >> 18 & 63], h);
        fputc(b64[v >> 12 & 63], h);
        fputc(n > 1 ? b64[v >> 6 & 63] : '=', h);
        fputc(n > 2 ? b64[v & 63] : '=', h);
    }
    fputs("\">\n", h);
    int bad = ferror(in);
    fclose(in);
    return bad ? -1 : 0;
}

static int cmp_name(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

/* Plots of `ema study NAME -o OUT_DIR/study...` when they were run. */
static ema_status study_section(report_ctx *c, ema_error *err)
{
    DIR *top = opendir(c->out_dir);
    if (!top)
        return ema_error_set(err, EMA_EIO, c->out_dir, 0, "cannot list the folder");
    char *names[256];
    int n = 0;
    struct dirent *e;
    while ((e = readdir(top)) && n < 256) {
        if (strncmp(e->d_name, "study", 5) != 0)
            continue;
        char dir[EMA_PATH_MAX];
        if (ema_path_join(dir, sizeof dir, c->out_dir, e->d_name, NULL))
            continue;
        DIR *sd = opendir(dir);
        if (!sd)
            continue;
        struct dirent *f;
        while ((f = readdir(sd)) && n < 256) {
            size_t len = strlen(f->d_name);
            if (len < 5 || strcmp(f->d_name + len - 4, ".png") != 0)
                continue;
            char path[EMA_PATH_MAX];
            if (ema_path_join(path, sizeof path, dir, f->d_name, NULL))
                continue;
            names[n] = strdup(path);
            if (names[n])
                n++;
        }
        closedir(sd);
    }
    closedir(top);
    if (!n)
        return EMA_OK;
    qsort(names, (size_t)n, sizeof names[0], cmp_name);
    fputs("<h2>Parametric studies</h2>\n", c->html);
    ema_status st = EMA_OK;
    for (int i = 0; i < n; i++) {
        if (!st) {
            fputs("<figure>", c->html);
            if (embed_png(c->html, names[i]))
                st = ema_error_set(err, EMA_EIO, names[i], 0, "cannot read the plot");
            fputs("<figcaption>", c->html);
            esc(c->html, strrchr(names[i], '/') + 1);
            fputs("</figcaption></figure>\n", c->html);
        }
        free(names[i]);
    }
    return st;
}

static ema_status diagnosis_section(report_ctx *c, ema_error *err)
{
    ema_status st;
    json_t *d = load_json(c, "diagnosis.json", err, &st);
    if (st)
        return st;
    FILE *h = c->html;
    fputs("<h2>Diagnosis</h2>\n", h);
    if (!d) {
        fputs("<p class=\"note\">No diagnosis.json: the diagnosis has not run.</p>\n", h);
        return EMA_OK;
    }
    fputs("<p class=\"verdict\">Cause: <b>", h);
    esc(h, json_string_value(json_object_get(d, "cause")));
    fputs("</b>", h);
    const char *reason = json_string_value(json_object_get(d, "reason"));
    if (reason) {
        fputs(" &mdash; ", h);
        esc(h, reason);
    }
    fputs("</p>\n", h);
    st = diag_located_plot(c, d, err);
    if (!st)
        st = diag_candidates_plot(c, d, err);
    if (st) {
        json_decref(d);
        return st;
    }
    diag_mode_table(h, d);
    json_t *gain = json_deep_copy(json_object_get(d, "gain"));
    if (gain) {
        json_object_del(gain, "modes");
        fputs("<h3>Gain</h3>\n", h);
        json_value_html(h, gain, 0);
        json_decref(gain);
    }
    fputs("<h3>Candidates</h3>\n<table class=\"grid\"><tr><th>cause</th><th>status</th>"
          "<th>held-out FRF error</th><th>over noise</th><th>excess explained</th><th>z</th>"
          "<th>extra parameters</th></tr>\n",
          h);
    size_t i;
    json_t *cd;
    json_array_foreach(json_object_get(d, "candidates"), i, cd)
    {
        fputs("<tr><td>", h);
        esc(h, json_string_value(json_object_get(cd, "cause")));
        fputs("</td><td>", h);
        esc(h, json_string_value(json_object_get(cd, "status")));
        fprintf(h, "</td><td>%.4g</td><td>%.3g</td><td>%.0f %%</td><td>%.2f</td><td>%lld</td></tr>\n",
                num(cd, "frf_error_heldout"), num(cd, "frf_heldout_over_noise"),
                100 * num(cd, "excess_error_explained"), num(cd, "z"),
                (long long)json_integer_value(json_object_get(cd, "extra_parameters")));
    }
    fputs("</table>\n", h);
    const char *folds[][2] = {{"decision", "Decision rule and its figures"},
                              {"baseline_failures", "Where the baseline fails (figures)"},
                              {"patterns", "Residual patterns"}};
    for (int k = 0; k < 3; k++) {
        json_t *v = json_object_get(d, folds[k][0]);
        if (!v)
            continue;
        fprintf(h, "<details><summary>%s</summary>\n", folds[k][1]);
        json_value_html(h, v, 0);
        fputs("</details>\n", h);
    }
    json_decref(d);
    return EMA_OK;
}


static void page_head(report_ctx *c, const char *specimen)
{
    FILE *h = c->html;
    fputs("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<title>ema report: ",
          h);
    esc(h, specimen);
    fputs("</title>\n<style>\nbody{font-family:sans-serif;margin:1.5em auto;max-width:1150px;"
          "color:#222}\nh1{font-size:1.6em}h2{border-bottom:1px solid #ccc;margin-top:2em}\n"
          "table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #ccc;"
          "padding:3px 7px;text-align:left;vertical-align:top;font-size:0.92em}\n"
          "table.kv>tbody>tr>th,table.kv>tr>th{background:#f4f4f4}\nfigure{margin:1em 0}"
          "figcaption{font-size:0.9em;color:#555}\nsvg{max-width:100%;height:auto}\n"
          ".note{color:#777;font-style:italic}\n.verdict{font-size:1.2em;background:#fff7e6;border-left:4px solid #d73027;padding:0.5em 1em}\n</style></head><body>\n<h1>Modal test report: ",
          h);
    esc(h, specimen);
    fputs("</h1>\n", h);
}

ema_status rpt_stage_run(const char *out_dir, const rpt_params *params, ema_error *err)
{
    report_ctx c = {.out_dir = out_dir, .p = params ? *params : rpt_default_params()};
    ema_atomic_file af = {0};
    char path[EMA_PATH_MAX];
    ema_status st = load_frfs(&c, err);
    if (!st)
        st = load_modes(&c, err);
    if (!st)
        st = set_band(&c, err);
    if (!st && c.modes_json)
        st = lsfd_synthesis(&c, err);
    if (!st)
        st = model_curves(&c, err);
    if (!st)
        st = ema_path_join(path, sizeof path, out_dir, "report.html", err);
    if (!st)
        st = ema_atomic_open(&af, path, err);
    if (!st) {
        c.html = af.fp;
        const char *specimen =
            c.modes_json ? json_string_value(json_object_get(c.modes_json, "specimen")) : NULL;
        page_head(&c, specimen ? specimen : out_dir);
        st = acquisition_section(&c, err);
    }
    if (!st) {
        fputs("<h2>Transmissibilities</h2>\n", c.html);
        st = frf_section(&c, 0, err);
    }
    if (!st)
        st = frf_section(&c, 1, err);
    if (!st)
        st = comparison_section(&c, err);
    if (!st) {
        fputs("<h2>Stabilisation diagram</h2>\n", c.html);
        st = stabilisation_section(&c, err);
    }
    if (!st)
        st = modes_section(&c, err);
    if (!st)
        st = fit_section(&c, err);
    if (!st)
        st = diagnosis_section(&c, err);
    if (!st)
        st = study_section(&c, err);
    if (!st) {
        fputs("<p class=\"note\">Written by ema.</p>\n</body></html>\n", c.html);
        st = ema_atomic_commit(&af, err);
    } else {
        ema_atomic_abort(&af);
    }
    uff_file_free(c.frf_file);
    uff_file_free(c.coh_file);
    for (size_t m = 0; m < c.nmodes; m++) {
        free(c.modes[m].shape_name);
        free(c.modes[m].shape);
    }
    free(c.modes);
    for (size_t p = 0; p < c.npts; p++) {
        free(c.pts[p].lsfd);
        free(c.pts[p].model);
    }
    free(c.pts);
    free(c.band_f);
    free(c.model_shape);
    free(c.model_f);
    json_decref(c.modes_json);
    json_decref(c.fit_json);
    return st;
}
