/* cues_json.c - cues.json: its writer and its typed reader side by side
 * (docs/outputs.md lists the keys).  Arrays of azimuth x frequency are
 * arrays of 72 arrays of nf numbers; write -> read -> write is
 * byte-identical. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cues_stage.h"
#include "diag.h"
#include "json_in.h"

static const char *const leg_letters[MDL_NLEG] = {"A", "B", "C", "D", "E", "F", "G", "H"};

static json_t *reals(ema_json_guard *g, const char *what, const double *v, int n)
{
    json_t *a = json_array();
    for (int i = 0; i < n && a; i++)
        ema_jappend(g, a, what, ema_jreal(g, what, v[i]));
    return a;
}

/* [naz][nf] as 72 arrays. */
static json_t *grid(ema_json_guard *g, const char *what, const double *v, int nf)
{
    json_t *a = json_array();
    for (int i = 0; i < CUES_NAZ && a; i++)
        ema_jappend(g, a, what, reals(g, what, v + (size_t)i * nf, nf));
    return a;
}

static json_t *model_json(const cues_file *f, const cues_model *m, ema_json_guard *g)
{
    json_t *o = json_object();
    ema_jset(g, o, "name", json_string(m->name));
    ema_jset(g, o, "source", json_string(m->source));
    ema_jset(g, o, "mean_acuity_deg", ema_jreal(g, "mean_acuity_deg", m->mean_acuity_deg));
    ema_jset(g, o, "acuity_deg", reals(g, "acuity_deg", m->acuity_deg, CUES_NAZ));
    ema_jset(g, o, "acuity_line_deg", grid(g, "acuity_line_deg", m->acuity_line_deg, f->nf));
    json_t *legs = json_object();
    for (int i = 0; i < MDL_NLEG && legs; i++) {
        json_t *l = json_object();
        size_t at = (size_t)i * CUES_NAZ * f->nf;
        ema_jset(g, l, "amplitude", grid(g, "amplitude", m->amplitude + at, f->nf));
        ema_jset(g, l, "phase_deg", grid(g, "phase_deg", m->phase_deg + at, f->nf));
        ema_jset(g, legs, leg_letters[i], l);
    }
    ema_jset(g, o, "legs", legs);
    return o;
}

json_t *cues_file_json(const cues_file *f, ema_json_guard *g)
{
    const mdl_cues_params *w = &f->wave;
    json_t *root = json_object();
    ema_jset(g, root, "format", json_string("ema-cues-1"));
    ema_jset(g, root, "azimuth_deg", reals(g, "azimuth_deg", f->azimuth_deg, CUES_NAZ));
    ema_jset(g, root, "speed_m_s", ema_jreal(g, "speed_m_s", w->speed_m_s));
    ema_jset(g, root, "distance_m", ema_jreal(g, "distance_m", w->distance_m));
    ema_jset(g, root, "attenuation_per_m", ema_jreal(g, "attenuation_per_m", w->attenuation_per_m));
    ema_jset(g, root, "quality_factor", ema_jreal(g, "quality_factor", w->q));
    ema_jset(g, root, "band_hz", reals(g, "band_hz", w->band_hz, 2));
    ema_jset(g, root, "line_spacing_hz", ema_jreal(g, "line_spacing_hz", w->df_hz));
    ema_jset(g, root, "noise", ema_jreal(g, "noise", w->noise));
    ema_jset(g, root, "acuity_cap_deg", ema_jreal(g, "acuity_cap_deg", f->cap_deg));
    ema_jset(g, root, "cause", f->cause[0] ? json_string(f->cause) : json_null());
    ema_jset(g, root, "freq_hz", reals(g, "freq_hz", f->freq_hz, f->nf));
    json_t *ms = json_array();
    for (int i = 0; i < f->nmodel && ms; i++)
        ema_jappend(g, ms, "models", model_json(f, &f->model[i], g));
    ema_jset(g, root, "models", ms);
    return root;
}

/* ------------------------------------------------------------------ */
/* Reader                                                              */

/* The array a (at path) of exactly n finite numbers in [lo, hi] into v. */
static ema_status read_row(const ema_jin_ctx *c, const json_t *a, const char *path, int n,
                           double lo, double hi, double *v)
{
    if (!json_is_array(a))
        return ema_jin_bad(c->file, path, NULL, c->err, "expected an array");
    if ((int)json_array_size(a) != n)
        return ema_jin_bad(c->file, path, NULL, c->err, "%zu elements, expected %d",
                           json_array_size(a), n);
    for (int i = 0; i < n; i++) {
        EMA_TRY(ema_jin_elem_real(a, (size_t)i, c->file, path, &v[i], c->err));
        if (!(v[i] >= lo && v[i] <= hi)) {
            char ai[300];
            ema_jin_path(ai, sizeof ai, path, NULL, i);
            return ema_jin_bad(c->file, ai, NULL, c->err, "%g is outside %g..%g", v[i], lo, hi);
        }
    }
    return EMA_OK;
}

static ema_status read_reals(const ema_jin_ctx *c, const json_t *o, const char *key,
                             const char *at, int n, double lo, double hi, double *v)
{
    const json_t *a;
    char path[256];
    ema_jin_path(path, sizeof path, at, key, -1);
    EMA_TRY(ema_jin_array(o, key, c->file, at, &a, NULL, c->err));
    return read_row(c, a, path, n, lo, hi, v);
}

/* 72 arrays of nf numbers in [lo, hi]: v [72][nf]. */
static ema_status read_grid(const ema_jin_ctx *c, const json_t *o, const char *key,
                            const char *at, int nf, double lo, double hi, double *v)
{
    const json_t *a;
    size_t len;
    char path[256];
    ema_jin_path(path, sizeof path, at, key, -1);
    EMA_TRY(ema_jin_array(o, key, c->file, at, &a, &len, c->err));
    if ((int)len != CUES_NAZ)
        return ema_jin_bad(c->file, at, key, c->err, "%zu rows, expected %d", len, CUES_NAZ);
    for (int i = 0; i < CUES_NAZ; i++) {
        char ai[300];
        ema_jin_path(ai, sizeof ai, path, NULL, i);
        EMA_TRY(read_row(c, json_array_get(a, (size_t)i), ai, nf, lo, hi, v + (size_t)i * nf));
    }
    return EMA_OK;
}

static ema_status read_model(const ema_jin_ctx *c, const json_t *o, const char *at,
                             const cues_file *f, cues_model *m)
{
    EMA_TRY(ema_jin_string(o, "name", c->file, at, m->name, sizeof m->name, c->err));
    EMA_TRY(ema_jin_string(o, "source", c->file, at, m->source, sizeof m->source, c->err));
    EMA_TRY(ema_jin_real(o, "mean_acuity_deg", c->file, at, &m->mean_acuity_deg, c->err));
    EMA_TRY(read_reals(c, o, "acuity_deg", at, CUES_NAZ, 0, f->cap_deg, m->acuity_deg));
    size_t n = (size_t)CUES_NAZ * f->nf;
    m->acuity_line_deg = malloc(n * sizeof(double));
    m->amplitude = malloc(MDL_NLEG * n * sizeof(double));
    m->phase_deg = malloc(MDL_NLEG * n * sizeof(double));
    if (!m->acuity_line_deg || !m->amplitude || !m->phase_deg)
        return ema_error_set(c->err, EMA_ENOMEM, c->file, 0, "out of memory");
    EMA_TRY(read_grid(c, o, "acuity_line_deg", at, f->nf, 0, f->cap_deg, m->acuity_line_deg));
    const json_t *legs, *l;
    char lat[128];
    EMA_TRY(ema_jin_object(o, "legs", c->file, at, &legs, c->err));
    ema_jin_path(lat, sizeof lat, at, "legs", -1);
    for (int i = 0; i < MDL_NLEG; i++) {
        char li[160];
        EMA_TRY(ema_jin_object(legs, leg_letters[i], c->file, lat, &l, c->err));
        ema_jin_path(li, sizeof li, lat, leg_letters[i], -1);
        EMA_TRY(read_grid(c, l, "amplitude", li, f->nf, 0, HUGE_VAL, m->amplitude + i * n));
        EMA_TRY(read_grid(c, l, "phase_deg", li, f->nf, -180, 180, m->phase_deg + i * n));
    }
    double sum = 0;
    for (int a = 0; a < CUES_NAZ; a++)
        sum += m->acuity_deg[a];
    if (fabs(sum / CUES_NAZ - m->mean_acuity_deg) > 1e-6 * (1 + m->mean_acuity_deg))
        return ema_jin_bad(c->file, at, "mean_acuity_deg", c->err,
                           "is not the mean of acuity_deg");
    return EMA_OK;
}

static ema_status read_root(const ema_jin_ctx *c, const json_t *root, void *out)
{
    cues_file *f = out;
    mdl_cues_params *w = &f->wave;
    mdl_cues_default_params(w);
    EMA_TRY(ema_jin_word(root, "format", c->file, "", "ema-cues-1", c->err));
    EMA_TRY(read_reals(c, root, "azimuth_deg", "", CUES_NAZ, 0, 360, f->azimuth_deg));
    for (int a = 0; a < CUES_NAZ; a++)
        if (fabs(f->azimuth_deg[a] - 360.0 * a / CUES_NAZ) > 1e-9)
            return ema_jin_bad(c->file, "", "azimuth_deg", c->err, "not 0, 5, ..., 355");
    EMA_TRY(ema_jin_real(root, "speed_m_s", c->file, "", &w->speed_m_s, c->err));
    EMA_TRY(ema_jin_real(root, "distance_m", c->file, "", &w->distance_m, c->err));
    EMA_TRY(ema_jin_real(root, "attenuation_per_m", c->file, "", &w->attenuation_per_m, c->err));
    EMA_TRY(ema_jin_real(root, "quality_factor", c->file, "", &w->q, c->err));
    EMA_TRY(ema_jin_pair(root, "band_hz", c->file, "", w->band_hz, c->err));
    EMA_TRY(ema_jin_real(root, "line_spacing_hz", c->file, "", &w->df_hz, c->err));
    EMA_TRY(ema_jin_real(root, "noise", c->file, "", &w->noise, c->err));
    EMA_TRY(ema_jin_real(root, "acuity_cap_deg", c->file, "", &f->cap_deg, c->err));
    ema_error pe;
    if (mdl_cues_check_params(w, &pe))
        return ema_jin_bad(c->file, "", NULL, c->err, "%s", pe.message);
    if (!(f->cap_deg > 0 && f->cap_deg <= 360))
        return ema_jin_bad(c->file, "", "acuity_cap_deg", c->err, "not in (0, 360]");
    const json_t *cause = json_object_get(root, "cause");
    if (!json_is_null(cause)) {
        EMA_TRY(ema_jin_string(root, "cause", c->file, "", f->cause, sizeof f->cause, c->err));
        int known = 0;
        for (int v = DIAG_UNEXPLAINED; v < DIAG_NCANDIDATES && !known; v++)
            known = !strcmp(f->cause, diag_verdict_name(v));
        if (!known)
            return ema_jin_bad(c->file, "", "cause", c->err, "\"%s\" is not a cause", f->cause);
    }
    const json_t *a, *ms;
    size_t nf;
    EMA_TRY(ema_jin_array(root, "freq_hz", c->file, "", &a, &nf, c->err));
    if (nf < 1 || nf > CUES_NF_MAX)
        return ema_jin_bad(c->file, "", "freq_hz", c->err, "%zu elements, expected 1..%d", nf,
                           CUES_NF_MAX);
    f->nf = (int)nf;
    if (!(f->freq_hz = malloc(nf * sizeof *f->freq_hz)))
        return ema_error_set(c->err, EMA_ENOMEM, c->file, 0, "out of memory");
    EMA_TRY(read_reals(c, root, "freq_hz", "", f->nf, w->band_hz[0], w->band_hz[1], f->freq_hz));
    int nm;
    EMA_TRY(ema_jin_array_max(root, "models", c->file, "", CUES_MODELS_MAX, &ms, &nm, c->err));
    if (nm < 1)
        return ema_jin_bad(c->file, "", "models", c->err, "no model");
    for (int i = 0; i < nm; i++) {
        const json_t *o;
        char ai[64];
        EMA_TRY(ema_jin_item(ms, i, c->file, "", "models", ai, sizeof ai, &o, c->err));
        f->nmodel = i + 1;
        EMA_TRY(read_model(c, o, ai, f, &f->model[i]));
    }
    return EMA_OK;
}

static void release(void *f)
{
    cues_file_free(f);
}

ema_status cues_file_read(const char *path, cues_file **out, ema_error *err)
{
    static const ema_jin_reader reader = {sizeof(cues_file), read_root, release};
    void *f;
    ema_status st = ema_jin_read_file(path, &reader, &f, err);
    *out = f;
    return st;
}
