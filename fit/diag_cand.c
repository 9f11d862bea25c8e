/* diag_cand.c - the diagnosis's models: the held-out split, fitting and
 * scoring one model, and the candidates as independent units (build,
 * start at the calibrated baseline, fit, score), with the maps between a
 * candidate's parameters and the baseline's.
 */
#include "diag_impl.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void diag_free_run(model_run *mr)
{
    fit_calib_free(mr->c);
    mdl_free(mr->m);
    free(mr->e_pt), free(mr->e_line);
    memset(mr, 0, sizeof *mr);
}

void diag_free_split(diag_split *s)
{
    free(s->Htrain), free(s->Htest), free(s->test_ok), free(s->floor_pt), free(s->floor_line);
}

ema_status diag_make_split(const fit_inputs *in, const fit_calib_params *cp, diag_split *s,
                           ema_error *err)
{
    size_t np = (size_t)in->npoint, nf = (size_t)in->nfreq, nr = (size_t)in->nrep;
    memset(s, 0, sizeof *s);
    s->Htrain = malloc(np * nf * sizeof *s->Htrain);
    s->Htest = calloc(np * nf, sizeof *s->Htest);
    s->test_ok = calloc(np, 1);
    s->floor_pt = calloc(np, sizeof *s->floor_pt);
    s->floor_line = calloc(np * nf, sizeof *s->floor_line);
    if (!s->Htrain || !s->Htest || !s->test_ok || !s->floor_pt || !s->floor_line)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for the held-out split");
    double Fs = 0;
    for (size_t o = 0; o < np; o++) {
        int last = -1, n = 0;
        for (size_t r = 0; r < nr; r++)
            if (in->rep_ok[o * nr + r])
                last = (int)r, n++;
        if (n < 2) {
            memcpy(s->Htrain + o * nf, in->H + o * nf, nf * sizeof *s->Htrain);
            continue;
        }
        s->test_ok[o] = 1;
        s->ntest++;
        int ntr = n - 1;
        double sw = 0, se = 0;
        for (size_t k = 0; k < nf; k++) {
            double complex sum = 0;
            for (size_t r = 0; r < nr; r++)
                if (in->rep_ok[o * nr + r] && (int)r != last)
                    sum += in->Hrep[(o * nr + r) * nf + k];
            s->Htrain[o * nf + k] = sum / ntr;
            s->Htest[o * nf + k] = in->Hrep[(o * nr + (size_t)last) * nf + k];
            double w = fit_coherence_weight(in->coh[o * nf + k], cp->coh_max);
            double e = w * fit_log_misfit2(s->Htrain[o * nf + k], s->Htest[o * nf + k]) * ntr /
                       (ntr + 1.0);
            s->floor_line[o * nf + k] = e;
            se += e, sw += w;
        }
        s->floor_pt[o] = sw > 0 ? se / sw : 0;
        Fs += s->floor_pt[o];
    }
    if (s->ntest == 0)
        return ema_error_set(err, EMA_EDATA, NULL, 0,
                             "no point has two accepted repeats: nothing to hold out");
    s->F = Fs / s->ntest;
    return EMA_OK;
}

void diag_run_model(model_run *mr, const fit_inputs *in, const diag_split *s, const fit_data *d,
                    const fit_calib_params *cp, ema_error *err)
{
    size_t np = (size_t)in->npoint, nf = (size_t)in->nfreq;
    mr->nparam = mdl_nparam(mr->m);
    mr->e_pt = calloc(np, sizeof *mr->e_pt);
    mr->e_line = calloc(np * nf, sizeof *mr->e_line);
    if (!mr->e_pt || !mr->e_line) {
        mr->st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
        return;
    }
    mr->c = fit_calib_create(mr->m, d, cp, err);
    if (!mr->c) {
        mr->st = err ? err->code : EMA_EARG;
        return;
    }
    if ((mr->st = fit_calib_run(mr->c, &mr->r, err)) != EMA_OK)
        return;
    mr->E_train = mr->r->frf_err;
    double tot;
    if ((mr->st = fit_calib_frf_error(mr->c, s->Htest, in->coh, NULL, mr->e_pt, mr->e_line, &tot,
                                      err)) != EMA_OK)
        return;
    double sum = 0;
    for (size_t o = 0; o < np; o++)
        if (s->test_ok[o])
            sum += mr->e_pt[o];
    mr->E_test = sum / s->ntest;
    memcpy(mr->pr, mr->r->pair, sizeof mr->pr);
}

/* Value of a baseline parameter by name; NAN when absent. */
static double base_value(const mdl_model *b, const char *name)
{
    int j = mdl_param_find(b, name);
    return j >= 0 ? mdl_param_get(b, j) : NAN;
}

static void set_if(mdl_model *m, const char *name, double v)
{
    int j = mdl_param_find(m, name);
    if (j >= 0 && isfinite(v) && v > 0)
        mdl_param_set(m, j, v, NULL);
}

/* Start a candidate at the calibrated baseline: copy the parameters both
 * share, then map the ones the extension renames or splits so that the
 * candidate starts as close to the baseline's behaviour as its structure
 * allows (mirrored legs start equal; split bodies and segmented legs keep
 * the baseline's masses and inertias; neutral extension values stay). */
static void start_from_baseline(mdl_model *c, const mdl_model *b)
{
    mdl_spider_params def;
    mdl_spider_default_params(&def);
    double mb = base_value(b, "m_body"), ip = base_value(b, "i_pitch"), ir = base_value(b, "i_roll");
    /* the candidate's own defaults, before copying, give its split shares */
    double mc = base_value(c, "m_ceph"), ma = base_value(c, "m_abd");
    double mleg_def[MDL_NPAIR], mdist_def[MDL_NPAIR];
    static const char *const pair[MDL_NPAIR] = {"f1", "f2", "r2", "r1"};
    char name[MDL_NAME_MAX];
    for (int k = 0; k < MDL_NPAIR; k++) {
        snprintf(name, sizeof name, "m_leg_%s", pair[k]);
        mleg_def[k] = base_value(c, name);
        snprintf(name, sizeof name, "m_dist_%s", pair[k]);
        mdist_def[k] = base_value(c, name);
    }
    mdl_params_copy_by_name(c, b);
    if (isfinite(mc) && isfinite(ma) && isfinite(mb)) {
        double f = mb / (mc + ma);
        set_if(c, "m_ceph", mc * f);
        set_if(c, "m_abd", ma * f);
        static const char *const ipn[2] = {"i_pitch_ceph", "i_pitch_abd"};
        static const char *const irn[2] = {"i_roll_ceph", "i_roll_abd"};
        for (int k = 0; k < 2; k++) {
            set_if(c, ipn[k], base_value(c, ipn[k]) * ip / def.i_pitch);
            set_if(c, irn[k], base_value(c, irn[k]) * ir / def.i_roll);
        }
    }
    for (int k = 0; k < MDL_NPAIR; k++) {
        if (!isfinite(mdist_def[k]))
            continue;
        snprintf(name, sizeof name, "m_leg_%s", pair[k]);
        double mtot = base_value(b, name), share = mleg_def[k] / (mleg_def[k] + mdist_def[k]);
        set_if(c, name, mtot * share);
        snprintf(name, sizeof name, "m_dist_%s", pair[k]);
        set_if(c, name, mtot * (1 - share));
    }
    /* pedicel and knees start stiff (near the top of their boxes), so the
     * split body and the segmented legs start close to the rigid baseline */
    for (int j = 0; j < mdl_nparam(c); j++) {
        const mdl_param *pi = mdl_param_info(c, j);
        if (!strncmp(pi->name, "k_knee", 6) || !strcmp(pi->name, "k_ped") ||
            !strcmp(pi->name, "kp_ped") || !strcmp(pi->name, "kr_ped"))
            mdl_param_set(c, j, sqrt(pi->value * pi->hi), NULL);
    }
    /* asymmetric: every per-leg parameter from its mirrored pair */
    for (int j = 0; j < mdl_nparam(c); j++) {
        const mdl_param *pi = mdl_param_info(c, j);
        const char *us = strrchr(pi->name, '_');
        if (!us || mdl_param_find(b, pi->name) >= 0)
            continue;
        int leg = mdl_leg_index(us + 1);
        if (leg < 0 || strlen(us + 1) != 3)
            continue;
        snprintf(name, sizeof name, "%.*s_%s", (int)(us - pi->name), pi->name, us + 2);
        double v = base_value(b, name);
        if (isfinite(v))
            mdl_param_set(c, j, v, NULL);
    }
}

/* The baseline nearest a fitted candidate, as a start for refitting the
 * baseline: shared parameters copied, a split body's masses added, left and
 * right legs by their geometric mean, a segmented leg's two masses added;
 * inertias and the extension's own parameters (pedicel, knees, loss factors,
 * gradient) have no baseline counterpart and keep the baseline's values. */
void diag_project_to_baseline(mdl_model *b, const mdl_model *c)
{
    mdl_params_copy_by_name(b, c);
    double mc = base_value(c, "m_ceph"), ma = base_value(c, "m_abd");
    set_if(b, "m_body", mc + ma);
    char name[MDL_NAME_MAX], lname[MDL_NAME_MAX], rname[MDL_NAME_MAX];
    for (int j = 0; j < mdl_nparam(b); j++) {
        const char *n = mdl_param_info(b, j)->name;
        if (mdl_param_find(c, n) >= 0)
            continue;
        const char *us = strrchr(n, '_');
        if (!us)
            continue;
        /* left/right copies are named with l or r before the pair: k_leg_lf1 */
        snprintf(lname, sizeof lname, "%.*s_l%s", (int)(us - n), n, us + 1);
        snprintf(rname, sizeof rname, "%.*s_r%s", (int)(us - n), n, us + 1);
        double vl = base_value(c, lname), vr = base_value(c, rname);
        if (isfinite(vl) && isfinite(vr) && vl > 0 && vr > 0)
            mdl_param_set(b, j, sqrt(vl * vr), NULL);
    }
    static const char *const pair[MDL_NPAIR] = {"f1", "f2", "r2", "r1"};
    for (int k = 0; k < MDL_NPAIR; k++) {
        snprintf(name, sizeof name, "m_dist_%s", pair[k]);
        double md = base_value(c, name);
        snprintf(name, sizeof name, "m_leg_%s", pair[k]);
        set_if(b, name, base_value(c, name) + md);
    }
}

/* Candidates whose extension has its own resonance (pedicel, knees). */
static int has_soft_start(diag_candidate c)
{
    return c == DIAG_BODY_SPLIT || c == DIAG_LEG_FLEXIBILITY;
}

/* Put the pedicel and knee springs and dampers back to the builder's
 * defaults (soft: resonances at a few hundred Hz) and halve the springs,
 * which brings those resonances into the upper band. */
static void soften(mdl_model *m, const double *defaults)
{
    for (int j = 0; j < mdl_nparam(m); j++) {
        const char *n = mdl_param_info(m, j)->name;
        int spring = !strncmp(n, "k_knee", 6) || !strcmp(n, "k_ped") || !strcmp(n, "kp_ped") ||
                     !strcmp(n, "kr_ped");
        int damper = !strncmp(n, "c_knee", 6) || !strcmp(n, "c_ped") || !strcmp(n, "cp_ped") ||
                     !strcmp(n, "cr_ped");
        if (spring)
            mdl_param_set(m, j, 0.5 * defaults[j], NULL);
        else if (damper)
            mdl_param_set(m, j, defaults[j], NULL);
    }
}

/* A new model of candidate ci for in's geometry, started at the fitted
 * baseline `from`.  defaults (may be NULL) receives the builder's values
 * before the start, [nparam], malloc'd. */
static mdl_model *start_candidate(diag_candidate ci, const mdl_model *from, const fit_inputs *in,
                                  double **defaults, ema_error *err)
{
    mdl_spider_options o;
    diag_candidate_options(ci, &o);
    mdl_model *m = fit_inputs_model(in, &o, err);
    if (!m)
        return NULL;
    if (defaults) {
        if (!(*defaults = malloc((size_t)mdl_nparam(m) * sizeof **defaults))) {
            mdl_free(m);
            ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for the %s start",
                          diag_candidate_name(ci));
            return NULL;
        }
        mdl_params_get(m, *defaults);
    }
    start_from_baseline(m, from);
    return m;
}

ema_status diag_fit_candidate(model_run *mr, diag_candidate ci, const mdl_model *from,
                              const fit_inputs *in, const diag_split *s, const fit_data *d,
                              const fit_calib_params *cp)
{
    snprintf(mr->name, sizeof mr->name, "%s", diag_candidate_name(ci));
    ema_error cerr;
    ema_error_clear(&cerr);
    /* the builder's defaults: a soft pedicel or knee, for the second start */
    double *soft = NULL;
    mr->m = start_candidate(ci, from, in, has_soft_start(ci) ? &soft : NULL, &cerr);
    if (!mr->m)
        mr->st = cerr.code ? cerr.code : EMA_ENOMEM;
    else
        diag_run_model(mr, in, s, d, cp, &cerr);
    if (soft) {
        /* the extension's own resonance may sit inside the band, far from
         * the stiff start: try it there too and keep the better fit.  This
         * start is built afresh, not copied from the first fit, so the
         * baseline's values are mapped onto the builder's defaults once. */
        model_run alt = {0};
        memcpy(alt.name, mr->name, sizeof alt.name);
        ema_error aerr;
        ema_error_clear(&aerr);
        alt.m = start_candidate(ci, from, in, NULL, &aerr);
        if (alt.m) {
            soften(alt.m, soft);
            diag_run_model(&alt, in, s, d, cp, &aerr);
        }
        if (alt.m && alt.st == EMA_OK && (mr->st != EMA_OK || alt.r->cost < mr->r->cost)) {
            diag_free_run(mr);
            *mr = alt;
        } else {
            if (!alt.m) { /* no memory for the second start: the candidate is not whole */
                mr->st = aerr.code ? aerr.code : EMA_ENOMEM;
                cerr = aerr;
            }
            diag_free_run(&alt);
        }
        free(soft);
    }
    if (mr->st != EMA_OK)
        snprintf(mr->message, sizeof mr->message, "%s", cerr.message);
    return mr->st;
}
