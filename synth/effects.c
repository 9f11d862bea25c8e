/* effects.c - the hidden-effect session generator.
 *
 * Design.  The truth is built with every extension of the model library's
 * spider builder switched on at once (split body, left/right parameters,
 * fractional-derivative damping, two-segment legs, plate gradient), so it
 * is richer than any model the diagnosis fits (each candidate adds ONE
 * extension, and its damping extension is hysteretic, not fractional):
 * fitting it is never an inverse crime.  Its base values are the model's
 * defaults moved by a seeded random factor (mirrored legs alike), and the
 * four extensions that are not the hidden effect stay at background
 * levels: pedicel and knee modes near 1.5 kHz, 1 % of the
 * damping fractional, a 0.05 1/m plate gradient, 0.3 % left/right scatter
 * (a real spider is never exactly symmetric, but above these levels the
 * candidates measurably capture the background itself).
 * The hidden effect then moves one extension into the band:
 *   body-split                  pedicel modes at 150 .. 70 Hz
 *   bilateral-asymmetry         right-leg stiffness and damping +15 .. +45 %
 *   frequency-dependent-damping 50 .. 90 % of every damper fractional
 *                               (order 0.25 .. 0.45, equal loss at 60 Hz)
 *   leg-flexibility             knee modes at 170 .. 90 Hz
 *   non-uniform-input           plate gradient 3 .. 10 1/m (random direction)
 * (magnitude 0 .. 1 from weakest to strongest; range_scale shrinks the
 * effect towards its background).  Records are made by synth.h with its
 * noise, jitter and per-repeat amplitude spread, plus one moved repeat and
 * one LDV dropout at random points.
 */
#include "effects.h"

#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "atomic_file.h"

static const char *const cause_names[FX_NCAUSES] = {
    "none", "body-split", "bilateral-asymmetry", "frequency-dependent-damping",
    "leg-flexibility", "non-uniform-input"};

/* Background levels and effect ranges (see the design comment). */
static const double PED_DEFAULT_HZ = 250, KNEE_DEFAULT_HZ = 300; /* model/spider.c defaults */
static const double PED_BG_HZ = 1500, PED_WEAK_HZ = 150, PED_STRONG_HZ = 70;
static const double KNEE_BG_HZ = 1500, KNEE_WEAK_HZ = 170, KNEE_STRONG_HZ = 90;
static const double FRAC_BG = 0.01, FRAC_WEAK = 0.5, FRAC_STRONG = 0.9;
static const double FRAC_REF_HZ = 60;
static const double GRAD_BG = 0.05, GRAD_WEAK = 3, GRAD_STRONG = 10;
static const double ASYM_BG = 0.003, ASYM_WEAK = 0.15, ASYM_STRONG = 0.45;
static const double VALUE_SPREAD = 0.12; /* ln-normal spread of the base values */

const char *fx_cause_name(fx_cause c)
{
    return (c >= 0 && c < FX_NCAUSES) ? cause_names[c] : "?";
}

int fx_cause_from_name(const char *name)
{
    for (int c = 0; c < FX_NCAUSES; c++)
        if (!strcmp(name, cause_names[c]))
            return c;
    return -1;
}

void fx_default_params(fx_params *p)
{
    memset(p, 0, sizeof *p);
    p->cause = FX_NONE;
    p->seed = 1;
    p->magnitude = -1;
    p->range_scale = 1;
    p->format = SYNTH_FLAC24;
}

static void scale_param(mdl_model *m, const char *name, double f)
{
    int j = mdl_param_find(m, name);
    if (j >= 0)
        mdl_param_set(m, j, mdl_param_get(m, j) * f, NULL);
}

static void set_param(mdl_model *m, const char *name, double v)
{
    int j = mdl_param_find(m, name);
    if (j >= 0)
        mdl_param_set(m, j, v, NULL);
}

static double get_param(const mdl_model *m, const char *name)
{
    int j = mdl_param_find(m, name);
    return j >= 0 ? mdl_param_get(m, j) : 0;
}

/* The effect level: background when not the hidden cause, else between
 * weak and strong by the magnitude, shrunk towards the background. */
static double level(int active, double u, double scale, double bg, double weak, double strong)
{
    if (!active)
        return bg;
    double x = weak + u * (strong - weak);
    return bg + scale * (x - bg);
}

/* Points of the GP-001 layout as model points. */
static int layout_points(mdl_point *pts, const char **names, double *x, double *y, int *ntot)
{
    size_t n;
    const synth_point *sp = synth_gp001_points(&n);
    int np = 0;
    for (size_t i = 0; i < n; i++) {
        names[i] = sp[i].name;
        x[i] = sp[i].x_mm * 1e-3;
        y[i] = sp[i].y_mm * 1e-3;
        if (!strcmp(sp[i].part, "claw"))
            continue;
        snprintf(pts[np].name, sizeof pts[np].name, "%s", sp[i].name);
        snprintf(pts[np].part, sizeof pts[np].part, "%s", sp[i].part);
        pts[np].x_m = x[i];
        pts[np].y_m = y[i];
        np++;
    }
    *ntot = (int)n;
    return np;
}

mdl_model *fx_truth_model(const fx_params *p, fx_truth *t, ema_error *err)
{
    if (p->cause < 0 || p->cause >= FX_NCAUSES) {
        ema_error_set(err, EMA_EARG, NULL, 0, "unknown cause %d", (int)p->cause);
        return NULL;
    }
    memset(t, 0, sizeof *t);
    gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
    if (!rng) {
        ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
        return NULL;
    }
    /* the truth's draws come from their own stream, apart from the noise */
    gsl_rng_set(rng, (unsigned long)(p->seed * 2654435761u + 12345u));
    double u = p->magnitude >= 0 ? fmin(p->magnitude, 1.0) : gsl_rng_uniform(rng);
    double sc = p->range_scale > 0 ? p->range_scale : 1;
    t->magnitude = u;

    mdl_point pts[64];
    const char *names[64];
    double x[64], y[64];
    int ntot, np = layout_points(pts, names, x, y, &ntot);
    mdl_spider_params sp;
    mdl_spider_default_params(&sp);
    mdl_model *m = NULL;
    if (mdl_spider_params_set_geometry(&sp, ntot, names, x, y, err) != EMA_OK)
        goto fail;
    /* base values away from the defaults, mirrored legs alike */
    sp.m_body *= exp(VALUE_SPREAD * gsl_ran_gaussian(rng, 1.0));
    sp.i_pitch *= exp(VALUE_SPREAD * gsl_ran_gaussian(rng, 1.0));
    sp.i_roll *= exp(VALUE_SPREAD * gsl_ran_gaussian(rng, 1.0));
    for (int k = 0; k < MDL_NPAIR; k++) {
        sp.m_leg[k] *= exp(VALUE_SPREAD * gsl_ran_gaussian(rng, 1.0));
        sp.k_leg[k] *= exp(VALUE_SPREAD * gsl_ran_gaussian(rng, 1.0));
        sp.c_leg[k] *= exp(VALUE_SPREAD * gsl_ran_gaussian(rng, 1.0));
        sp.k_ground[k] *= exp(VALUE_SPREAD * gsl_ran_gaussian(rng, 1.0));
        sp.c_ground[k] *= exp(VALUE_SPREAD * gsl_ran_gaussian(rng, 1.0));
    }
    mdl_spider_options o = {.body_split = 1,
                            .asymmetric = 1,
                            .law = MDL_LAW_FRACTIONAL,
                            .leg_segments = 2,
                            .base_gradient = 1};
    mdl_spider_create(&sp, &o, &m, err);
    if (!m)
        goto fail;

    /* pedicel: levels interpolate the compliance 1/f^2, so a shrunk range
     * stays inside the band instead of jumping to the background */
    double fped = 1 / sqrt(level(p->cause == FX_BODY_SPLIT, u, sc, 1 / (PED_BG_HZ * PED_BG_HZ),
                                 1 / (PED_WEAK_HZ * PED_WEAK_HZ),
                                 1 / (PED_STRONG_HZ * PED_STRONG_HZ)));
    double kf = (fped / PED_DEFAULT_HZ) * (fped / PED_DEFAULT_HZ);
    static const char *const ped_k[3] = {"k_ped", "kp_ped", "kr_ped"};
    static const char *const ped_c[3] = {"c_ped", "cp_ped", "cr_ped"};
    for (int k = 0; k < 3; k++) {
        scale_param(m, ped_k[k], kf);
        scale_param(m, ped_c[k], sqrt(kf));
    }
    /* knees */
    double fknee = 1 / sqrt(level(p->cause == FX_LEG_FLEXIBILITY, u, sc,
                                  1 / (KNEE_BG_HZ * KNEE_BG_HZ), 1 / (KNEE_WEAK_HZ * KNEE_WEAK_HZ),
                                  1 / (KNEE_STRONG_HZ * KNEE_STRONG_HZ)));
    double kk = (fknee / KNEE_DEFAULT_HZ) * (fknee / KNEE_DEFAULT_HZ);
    char name[MDL_NAME_MAX];
    for (int leg = 0; leg < MDL_NLEG; leg++) {
        snprintf(name, sizeof name, "k_knee_%s", mdl_leg_names[leg]);
        scale_param(m, name, kk * exp(0.05 * gsl_ran_gaussian(rng, 1.0)));
        /* the knee damper keeps its default value: a softer knee is then
         * relatively better damped, as a muscle-braced joint would be, and
         * the leg's roll motion stays damped enough to decay in a record */
    }
    /* left/right: background scatter on every leg, the effect on the right */
    double asym =
        level(p->cause == FX_BILATERAL_ASYMMETRY, u, sc, 0.0, ASYM_WEAK, ASYM_STRONG);
    static const char *const leg_k[4] = {"k_leg", "c_leg", "k_ground", "c_ground"};
    for (int leg = 0; leg < MDL_NLEG; leg++)
        for (int q = 0; q < 4; q++) {
            snprintf(name, sizeof name, "%s_%s", leg_k[q], mdl_leg_names[leg]);
            double f = exp(ASYM_BG * gsl_ran_gaussian(rng, 1.0)) *
                       (mdl_leg_names[leg][0] == 'r' ? 1 + asym : 1.0);
            scale_param(m, name, f);
        }
    /* fractional share of the damping, equal loss at FRAC_REF_HZ */
    double q = level(p->cause == FX_FREQ_DAMPING, u, sc, FRAC_BG, FRAC_WEAK, FRAC_STRONG);
    double alpha = 0.25 + 0.2 * gsl_rng_uniform(rng);
    double w0 = 2 * M_PI * FRAC_REF_HZ;
    static const char *const grp[2] = {"leg", "ground"};
    for (int leg = 0; leg < MDL_NLEG; leg++)
        for (int gi = 0; gi < 2; gi++) {
            snprintf(name, sizeof name, "c_%s_%s", grp[gi], mdl_leg_names[leg]);
            double c = get_param(m, name);
            set_param(m, name, c * (1 - q));
            snprintf(name, sizeof name, "cf_%s_%s", grp[gi], mdl_leg_names[leg]);
            set_param(m, name, q * c * pow(w0, 1 - alpha) / sin(alpha * M_PI / 2));
            snprintf(name, sizeof name, "alpha_%s_%s", grp[gi], mdl_leg_names[leg]);
            set_param(m, name, alpha);
        }
    /* plate gradient */
    double gm = level(p->cause == FX_NON_UNIFORM_INPUT, u, sc, GRAD_BG, GRAD_WEAK, GRAD_STRONG);
    double dir = 2 * M_PI * gsl_rng_uniform(rng);
    set_param(m, "g_x", gm * cos(dir));
    set_param(m, "g_y", gm * sin(dir));

    switch (p->cause) {
    case FX_NONE:
        snprintf(t->description, sizeof t->description, "background only");
        t->value = 0;
        break;
    case FX_BODY_SPLIT:
        t->value = fped;
        snprintf(t->description, sizeof t->description, "pedicel modes near %.0f Hz", fped);
        break;
    case FX_BILATERAL_ASYMMETRY:
        t->value = asym;
        snprintf(t->description, sizeof t->description,
                 "right legs %.0f %% stiffer and more damped", 100 * asym);
        break;
    case FX_FREQ_DAMPING:
        t->value = q;
        snprintf(t->description, sizeof t->description,
                 "%.0f %% of the damping fractional, order %.2f", 100 * q, alpha);
        break;
    case FX_LEG_FLEXIBILITY:
        t->value = fknee;
        snprintf(t->description, sizeof t->description, "knee modes near %.0f Hz", fknee);
        break;
    case FX_NON_UNIFORM_INPUT:
        t->value = gm;
        snprintf(t->description, sizeof t->description, "plate gradient %.1f 1/m at %.0f deg", gm,
                 dir * 180 / M_PI);
        break;
    case FX_NCAUSES:
        break;
    }
    t->mass_kg = mdl_total_mass(m);
    if (mdl_set_points(m, np, pts, err) != EMA_OK)
        goto fail;
    gsl_rng_free(rng);
    return m;
fail:
    mdl_free(m);
    gsl_rng_free(rng);
    return NULL;
}

/* synth_tf_fn over the truth: all points solved at once per frequency set
 * and kept, since synth asks point by point on the same lines. */
typedef struct {
    mdl_model *m;
    int npoint;
    int *model_index;       /* [synth point] model point index, -1 for claws */
    size_t nf;
    double f1;              /* second line of the cached set, identifies it */
    double complex *T;      /* [npoint][nf] */
    double complex *Tx;     /* scratch for other frequency sets */
    double *fpos;
    ema_status st;
    ema_error err;
} tf_ctx;

static ema_status solve(tf_ctx *c, const double *f_hz, size_t nf, double complex *T)
{
    /* the model needs f > 0; at 0 Hz the spider rides the plate (T = 1) */
    size_t k0 = 0;
    while (k0 < nf && !(f_hz[k0] > 0))
        k0++;
    size_t n = nf - k0;
    double complex *tmp = malloc(((size_t)c->npoint * (n ? n : 1)) * sizeof *tmp);
    if (!tmp)
        return ema_error_set(&c->err, EMA_ENOMEM, NULL, 0, "out of memory");
    mdl_input in;
    mdl_input_default(&in);
    ema_status st = n ? mdl_transmissibility(c->m, &in, (int)n, f_hz + k0, NULL, tmp, &c->err)
                      : EMA_OK;
    if (st == EMA_OK)
        for (int o = 0; o < c->npoint; o++) {
            for (size_t k = 0; k < k0; k++)
                T[(size_t)o * nf + k] = 1;
            memcpy(T + (size_t)o * nf + k0, tmp + (size_t)o * n, n * sizeof *tmp);
        }
    free(tmp);
    return st;
}

static void truth_tf(void *user, int point, const double *f_hz, size_t nf, double complex *T)
{
    tf_ctx *c = user;
    int o = c->model_index[point];
    for (size_t k = 0; k < nf; k++)
        T[k] = 0;
    if (o < 0 || c->st)
        return;
    if (!c->T || c->nf != nf || c->f1 != (nf > 1 ? f_hz[1] : 0)) {
        /* a new frequency set: the shared lines, or synth's shifted ones */
        int shared = !c->T;
        double complex *dst = shared ? NULL : c->Tx;
        if (shared) {
            c->T = malloc((size_t)c->npoint * nf * sizeof *c->T);
            c->Tx = malloc((size_t)c->npoint * nf * sizeof *c->Tx);
            if (!c->T || !c->Tx) {
                c->st = ema_error_set(&c->err, EMA_ENOMEM, NULL, 0, "out of memory");
                return;
            }
            c->nf = nf;
            c->f1 = nf > 1 ? f_hz[1] : 0;
            dst = c->T;
        }
        if (nf != c->nf) {
            c->st = ema_error_set(&c->err, EMA_EARG, NULL, 0, "synth asked for %zu lines", nf);
            return;
        }
        if ((c->st = solve(c, f_hz, nf, dst)) != EMA_OK)
            return;
        if (!shared) {
            memcpy(T, c->Tx + (size_t)o * nf, nf * sizeof *T);
            return;
        }
    }
    memcpy(T, c->T + (size_t)o * nf, nf * sizeof *T);
}

/* session.ini gets the weighed mass under [session]. */
static ema_status add_mass(const char *dir, double mass_g, ema_error *err)
{
    char path[EMA_PATH_MAX];
    ema_status st = ema_path_join(path, sizeof path, dir, "session.ini", err);
    if (st)
        return st;
    FILE *fp = fopen(path, "rb");
    if (!fp)
        return ema_error_set(err, EMA_EIO, path, 0, "cannot read back");
    char text[16384];
    size_t n = fread(text, 1, sizeof text - 1, fp);
    fclose(fp);
    text[n] = 0;
    char *sec = strstr(text, "[session]\n");
    if (!sec)
        return ema_error_set(err, EMA_EFORMAT, path, 0, "no [session] section");
    sec += strlen("[session]\n");
    ema_atomic_file af;
    if ((st = ema_atomic_open(&af, path, err)) != EMA_OK)
        return st;
    fwrite(text, 1, (size_t)(sec - text), af.fp);
    fprintf(af.fp, "mass_g = %.4f\n", mass_g);
    fputs(sec, af.fp);
    return ema_atomic_commit(&af, err);
}

ema_status fx_write_session(const char *dir, const fx_params *p, fx_truth *t, ema_error *err)
{
    tf_ctx c;
    memset(&c, 0, sizeof c);
    c.m = fx_truth_model(p, t, err);
    if (!c.m)
        return err ? err->code : EMA_EARG;
    size_t n;
    const synth_point *sp = synth_gp001_points(&n);
    c.npoint = mdl_npoint(c.m);
    c.model_index = malloc(n * sizeof *c.model_index);
    ema_status st = EMA_OK;
    if (!c.model_index) {
        st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
        goto out;
    }
    int o = 0;
    for (size_t i = 0; i < n; i++)
        c.model_index[i] = strcmp(sp[i].part, "claw") ? o++ : -1;

    gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
    if (!rng) {
        st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
        goto out;
    }
    gsl_rng_set(rng, (unsigned long)(p->seed * 40503u + 7u));
    synth_artefact art[2];
    art[0].point = (int)gsl_rng_uniform_int(rng, (unsigned long)c.npoint);
    art[0].repeat = 1 + (int)gsl_rng_uniform_int(rng, 3);
    art[0].kind = SYNTH_MOVED;
    art[0].amount = 0;
    art[1].point = (art[0].point + 1 + (int)gsl_rng_uniform_int(rng, (unsigned long)c.npoint - 1)) %
                   c.npoint;
    art[1].repeat = 1 + (int)gsl_rng_uniform_int(rng, 3);
    art[1].kind = SYNTH_DROPOUT;
    art[1].amount = 0;
    double mass_g = t->mass_kg * 1e3 * (1 + 0.005 * gsl_ran_gaussian(rng, 1.0));
    gsl_rng_free(rng);

    synth_params s = synth_default_params();
    s.points = sp;
    s.npoint = n;
    s.tf = truth_tf;
    s.tf_user = &c;
    s.specimen = "SPIDER";
    s.seed = p->seed;
    s.format = p->format;
    s.artefact = art;
    s.nartefact = 2;
    /* the acquisition's own decay test (tail RMS below 1 % of the peak) is
     * the real limit; soft knees leave a lightly damped roll mode near
     * 20 Hz whose tail reaches a few 1e-3 */
    s.max_tail = 0.01;
    st = synth_write_session(dir, &s, err);
    if (st == EMA_OK && c.st != EMA_OK) {
        st = c.st;
        if (err)
            *err = c.err;
    }
    if (st == EMA_OK)
        st = add_mass(dir, mass_g, err);
out:
    free(c.model_index), free(c.T), free(c.Tx);
    mdl_free(c.m);
    return st;
}
