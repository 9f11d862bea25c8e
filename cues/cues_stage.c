/* cues_stage.c - the cues stage: the models of an output folder, the
 * baseline's variations, every azimuth's cues and acuity (cues_stage.h).
 *
 * The azimuths are 5 degrees apart; the band's bound uses every line of the
 * band (mdl_cues_params.df_hz), the cues and the per-frequency bound are
 * kept at every cue_step_hz so that cues.json stays a few megabytes.  The
 * propagation reference (a frame of sensors that the body does not move)
 * is computed on the baseline's claws: the difference between it and the
 * models is what the animal's own dynamics do to the cues.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cues_stage.h"
#include "diag.h"
#include "ema_text.h"
#include "json_in.h"
#include "model.h"

static const double two_pi = 6.283185307179586;

static const char *const vary_names[] = {"", "leg-span", "joint-stiffness", "body-mass", "all"};

int cues_vary_find(const char *name)
{
    for (int i = 1; i < (int)(sizeof vary_names / sizeof vary_names[0]); i++)
        if (!strcmp(name, vary_names[i]))
            return i;
    return -1;
}

void cues_default_params(cues_params *p)
{
    mdl_cues_default_params(&p->cues);
    p->cue_step_hz = 5.0;
    p->cap_deg = 180.0;
    p->vary = CUES_VARY_NONE;
}

void cues_file_free(cues_file *f)
{
    if (!f)
        return;
    for (int i = 0; i < f->nmodel; i++) {
        free(f->model[i].acuity_line_deg);
        free(f->model[i].amplitude);
        free(f->model[i].phase_deg);
    }
    free(f->freq_hz);
    free(f);
}

int cues_file_find(const cues_file *f, const char *name)
{
    for (int i = 0; i < f->nmodel; i++)
        if (!strcmp(f->model[i].name, name))
            return i;
    return -1;
}

/* The stride of the cue frequencies among the band's lines. */
static int cue_stride(const cues_params *p)
{
    int k = (int)lround(p->cue_step_hz / p->cues.df_hz);
    return k < 1 ? 1 : k;
}

static ema_status model_alloc(cues_model *cm, int nf, ema_error *err)
{
    size_t n = (size_t)CUES_NAZ * nf;
    cm->acuity_line_deg = malloc(n * sizeof(double));
    cm->amplitude = malloc(MDL_NLEG * n * sizeof(double));
    cm->phase_deg = malloc(MDL_NLEG * n * sizeof(double));
    if (!cm->acuity_line_deg || !cm->amplitude || !cm->phase_deg)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "cues: out of memory");
    return EMA_OK;
}

/* Every azimuth of one model's sensing c into cm. */
static ema_status sweep(mdl_cues *c, const cues_params *p, const cues_file *f, cues_model *cm,
                        ema_error *err)
{
    EMA_TRY(model_alloc(cm, f->nf, err));
    int nl = mdl_cues_nfreq(c), stride = cue_stride(p);
    double *jl = malloc((size_t)nl * sizeof *jl);
    double complex *s = malloc((size_t)MDL_NLEG * nl * sizeof *s);
    if (!jl || !s) {
        free(jl);
        free(s);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "cues: out of memory");
    }
    double sum = 0;
    for (int a = 0; a < CUES_NAZ; a++) {
        double az = f->azimuth_deg[a] * two_pi / 360.0;
        cm->acuity_deg[a] = mdl_cues_bound_deg(mdl_cues_fisher(c, az, jl), p->cap_deg);
        sum += cm->acuity_deg[a];
        mdl_cues_signal(c, az, s, NULL);
        for (int k = 0; k < f->nf; k++) {
            int line = k * stride;
            cm->acuity_line_deg[(size_t)a * f->nf + k] = mdl_cues_bound_deg(jl[line], p->cap_deg);
            for (int i = 0; i < MDL_NLEG; i++) {
                double complex v = s[(size_t)i * nl + line];
                size_t at = ((size_t)i * CUES_NAZ + a) * f->nf + k;
                cm->amplitude[at] = cabs(v);
                cm->phase_deg[at] = carg(v) * 360.0 / two_pi;
            }
        }
    }
    cm->mean_acuity_deg = sum / CUES_NAZ;
    free(jl);
    free(s);
    return EMA_OK;
}

static ema_status file_alloc(const cues_params *p, cues_file **out, ema_error *err)
{
    *out = NULL;
    EMA_TRY(mdl_cues_check_params(&p->cues, err));
    if (!(p->cue_step_hz > 0) || !(p->cap_deg > 0 && p->cap_deg <= 360))
        return ema_error_set(err, EMA_EARG, NULL, 0, "cues: bad cue step or cap");
    cues_file *f = calloc(1, sizeof *f);
    if (!f)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "cues: out of memory");
    f->wave = p->cues;
    f->cap_deg = p->cap_deg;
    int nl = mdl_cues_line_count(&p->cues);
    int stride = cue_stride(p);
    f->nf = (nl - 1) / stride + 1;
    if (f->nf > CUES_NF_MAX) {
        free(f);
        return ema_error_set(err, EMA_EARG, NULL, 0,
                             "cues: more than %d cue frequencies (a larger cue step)",
                             CUES_NF_MAX);
    }
    f->freq_hz = malloc((size_t)f->nf * sizeof *f->freq_hz);
    if (!f->freq_hz) {
        free(f);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "cues: out of memory");
    }
    for (int k = 0; k < f->nf; k++)
        f->freq_hz[k] = p->cues.band_hz[0] + (double)k * stride * p->cues.df_hz;
    for (int a = 0; a < CUES_NAZ; a++)
        f->azimuth_deg[a] = 360.0 * a / CUES_NAZ;
    *out = f;
    return EMA_OK;
}

/* One model (m NULL: the propagation reference on claws) appended to f;
 * the claws the model stands on into claws_out. */
static ema_status add_model(cues_file *f, const mdl_model *m, const double claws[MDL_NLEG][2],
                            const char *name, const char *source, const cues_params *p,
                            double claws_out[MDL_NLEG][2], ema_error *err)
{
    if (f->nmodel >= CUES_MODELS_MAX)
        return ema_error_set(err, EMA_EARG, NULL, 0, "cues: more than %d models",
                             CUES_MODELS_MAX);
    mdl_cues *c = NULL;
    ema_status st = m ? mdl_cues_create(m, &p->cues, &c, err)
                      : mdl_cues_create_propagation(claws, &p->cues, &c, err);
    if (st)
        return st;
    memcpy(claws_out, mdl_cues_claws(c), sizeof(double[MDL_NLEG][2]));
    cues_model *cm = &f->model[f->nmodel++];
    snprintf(cm->name, sizeof cm->name, "%s", name);
    snprintf(cm->source, sizeof cm->source, "%s", source);
    st = sweep(c, p, f, cm, err);
    mdl_cues_free(c);
    return st;
}

ema_status cues_compute(int n, const mdl_model *const *m, const char *const *names,
                        const char *const *sources, const cues_params *p, cues_file **out,
                        ema_error *err)
{
    cues_file *f;
    EMA_TRY(file_alloc(p, &f, err));
    ema_status st = n < 1 || !m[0] ? ema_error_set(err, EMA_EARG, NULL, 0,
                                                   "cues: the first model must be a model")
                                   : EMA_OK;
    double first[MDL_NLEG][2], here[MDL_NLEG][2];
    for (int i = 0; i < n && !st; i++)
        st = add_model(f, m[i], first, names[i], sources[i], p, i ? here : first, err);
    if (st) {
        cues_file_free(f);
        return st;
    }
    *out = f;
    return EMA_OK;
}
