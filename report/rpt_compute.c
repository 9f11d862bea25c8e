/* rpt_compute.c - the curves no stage writes to a file: the LSFD synthesis
 * of the identified poles and the calibrated models' transmissibilities and
 * mode shapes at the measured points.  Both are computed by the stages' own
 * public functions (idf_lsfd_*, mdl_*), never re-implemented here.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "identify.h"
#include "idf_lsfd.h"
#include "model.h"
#include "rpt_int.h"

typedef struct {
    int nl, np, nm;
    double complex *lam, *H, *R, *Hs; /* lam [nm]; H, Hs [np][nl]; R [np][nm] */
    double *f, *w;                    /* [nl] */
} lsfd_work;

static void lsfd_work_free(lsfd_work *w)
{
    free(w->lam), free(w->H), free(w->R), free(w->Hs), free(w->f), free(w->w);
}

static int lsfd_work_alloc(lsfd_work *w)
{
    size_t pl = (size_t)w->np * (size_t)w->nl;
    w->lam = malloc((size_t)w->nm * sizeof *w->lam);
    w->H = malloc(pl * sizeof *w->H);
    w->Hs = malloc(pl * sizeof *w->Hs);
    w->R = malloc((size_t)w->np * (size_t)w->nm * sizeof *w->R);
    w->f = malloc((size_t)w->nl * sizeof *w->f);
    w->w = malloc((size_t)w->nl * sizeof *w->w);
    return w->lam && w->H && w->Hs && w->R && w->f && w->w;
}

/* LSFD synthesis with the identified poles, fitted over the identification
 * band only (outside it the residual terms mean nothing), so the plot shows
 * what the identified modes explain. */
ema_status rpt_lsfd_synthesis(rpt_ctx *c, ema_error *err)
{
    const idf_result *r = &c->mf->res;
    double lo = c->mf->band_hz[0], hi = c->mf->band_hz[1];
    lsfd_work w = {.nm = r->nmode, .np = (int)c->npts};
    if (w.nm < 1 || !(hi > lo))
        return EMA_OK;
    for (size_t k = 0; k < c->nband; k++)
        w.nl += c->band_f[k] >= lo && c->band_f[k] <= hi;
    if (w.nl < 4 * w.nm + 8)
        return EMA_OK;
    ema_status st = EMA_OK;
    if (!lsfd_work_alloc(&w)) {
        st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
        goto done;
    }
    for (int m = 0; m < w.nm; m++) {
        w.lam[m] = r->modes[m].lambda;
        if (!(cimag(w.lam[m]) > 0))
            goto done; /* no usable pole: leave the synthesis out */
    }
    int q = 0;
    for (size_t k = 0; k < c->nband; k++) {
        if (c->band_f[k] < lo || c->band_f[k] > hi)
            continue;
        w.f[q] = c->band_f[k];
        w.w[q] = 1;
        for (int p = 0; p < w.np; p++) {
            double complex v = c->pts[p].t[c->band_k0 + (long)k];
            w.H[(size_t)p * (size_t)w.nl + (size_t)q] = v;
            if (v == 0)
                w.w[q] = 0; /* masked line */
        }
        q++;
    }
    idf_lsfd *ls = idf_lsfd_create(w.nl, w.np, w.nm, IDF_RES_UPPER | IDF_RES_LOWER, err);
    if (!ls) {
        st = err->code;
        goto done;
    }
    st = idf_lsfd_run(ls, w.nl, w.f, w.w, w.H, w.nm, w.lam, w.R, w.Hs, err);
    idf_lsfd_free(ls);
    if (st)
        goto done;
    if (!(c->lsfd = malloc(c->npts * c->nband * sizeof *c->lsfd))) {
        st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
        goto done;
    }
    for (int p = 0; p < w.np; p++) {
        q = 0;
        for (size_t k = 0; k < c->nband; k++)
            c->lsfd[(size_t)p * c->nband + k] =
                c->band_f[k] >= lo && c->band_f[k] <= hi
                    ? w.Hs[(size_t)p * (size_t)w.nl + (size_t)q++]
                    : NAN;
    }
done:
    lsfd_work_free(&w);
    return st;
}

void rpt_model_view_free(rpt_model_view *v)
{
    free(v->f_hz), free(v->zeta), free(v->shape), free(v->frf);
    memset(v, 0, sizeof *v);
}

/* Model src (copied: its points are set to the measured ones) under equal
 * input at the points it can place, and its modes there. */
static ema_status model_view(rpt_ctx *c, const mdl_model *src, rpt_model_view *v,
                             ema_error *err)
{
    mdl_model *m = NULL;
    ema_status st = mdl_copy(src, &m, err);
    if (st)
        return st;
    int np = 0, ndof = mdl_ndof(m);
    size_t nb = c->nband;
    mdl_point *pts = calloc(c->npts, sizeof *pts);
    int *idx = calloc(c->npts, sizeof *idx);
    double complex *t = malloc(c->npts * nb * sizeof *t);
    double complex *sh = malloc((size_t)ndof * c->npts * sizeof *sh);
    mdl_mode *modes = malloc((size_t)ndof * sizeof *modes);
    v->f_hz = malloc((size_t)ndof * sizeof *v->f_hz);
    v->zeta = malloc((size_t)ndof * sizeof *v->zeta);
    v->shape = calloc((size_t)ndof * c->npts, sizeof *v->shape);
    v->frf = malloc(c->npts * nb * sizeof *v->frf);
    if (!pts || !idx || !t || !sh || !modes || !v->f_hz || !v->zeta || !v->shape || !v->frf) {
        st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
        goto done;
    }
    for (size_t p = 0; p < c->npts; p++) {
        const rpt_point *pt = &c->pts[p];
        if (!pt->in_model)
            continue;
        snprintf(pts[np].name, sizeof pts[np].name, "%.7s", pt->name);
        snprintf(pts[np].part, sizeof pts[np].part, "%.15s",
                 rpt_point_group(pt->name, pt->part) < 8 ? "leg" : pt->part);
        pts[np].x_m = 1e-3 * pt->x_mm;
        pts[np].y_m = 1e-3 * pt->y_mm;
        idx[np++] = (int)p;
    }
    for (size_t k = 0; k < c->npts * nb; k++)
        v->frf[k] = NAN;
    mdl_input in;
    mdl_input_default(&in);
    if (!np || (st = mdl_set_points(m, np, pts, err)) ||
        (st = mdl_transmissibility(m, &in, (int)nb, c->band_f, NULL, t, err)) ||
        (st = mdl_modes(m, &v->nmode, modes, NULL, sh, err)))
        goto done;
    for (int r = 0; r < v->nmode; r++) {
        v->f_hz[r] = modes[r].f_hz;
        v->zeta[r] = modes[r].zeta;
        for (int q = 0; q < np; q++)
            v->shape[(size_t)r * c->npts + (size_t)idx[q]] = sh[(size_t)r * (size_t)np + (size_t)q];
    }
    for (int q = 0; q < np; q++)
        memcpy(v->frf + (size_t)idx[q] * nb, t + (size_t)q * nb, nb * sizeof *t);
done:
    free(pts), free(idx), free(t), free(sh), free(modes);
    mdl_free(m);
    if (st || !np)
        rpt_model_view_free(v);
    return st;
}

ema_status rpt_model_views(rpt_ctx *c, ema_error *err)
{
    ema_status st = EMA_OK;
    if (c->fit) {
        st = model_view(c, c->fit->model, &c->base, err);
        snprintf(c->base.label, sizeof c->base.label, "calibrated model");
    }
    const diag_result *d = c->diag;
    if (!st && d && diag_extended_model(d)) {
        st = model_view(c, diag_extended_model(d), &c->ext, err);
        /* a candidate the decision did not adopt is shown as what it is */
        snprintf(c->ext.label, sizeof c->ext.label, "%s (%.60s)",
                 d->verdict != d->best ? "best candidate, not adopted" : "extended model",
                 diag_extended_name(d));
    }
    return st;
}
