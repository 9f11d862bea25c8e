/* diag_cand.c - the diagnosis's models: fitting and scoring one model (on
 * the held-out split of fit_heldout.h), and the candidates as independent units (build,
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
    if ((mr->st = fit_calib_create(mr->m, d, cp, &mr->c, err)) != EMA_OK)
        return;
    if ((mr->st = fit_calib_run(mr->c, &mr->r, err)) != EMA_OK)
        return;
    mr->E_train = mr->r->frf_err;
    double tot;
    if ((mr->st = fit_calib_frf_error(mr->c, s->Htest, s->coh_test, NULL, mr->e_pt,
                                      mr->e_line, &tot, err)) != EMA_OK)
        return;
    double sum = 0;
    for (size_t o = 0; o < np; o++)
        if (s->test_ok[o])
            sum += mr->e_pt[o];
    mr->E_test = sum / s->ntest;
    memcpy(mr->pr, mr->r->pair, sizeof mr->pr);
}

/* Roles the maps below use. */
static mdl_role role(mdl_part_role part, mdl_quantity q, unsigned motion, int pair)
{
    return mdl_role_make(part, q, motion, pair, -1);
}

/* Value of the parameter with role r; NAN when the model has none. */
static double value(const mdl_model *m, mdl_role r)
{
    int j = mdl_param_find_role(m, &r);
    return j >= 0 ? mdl_param_get(m, j) : NAN;
}

static void set_if(mdl_model *m, mdl_role r, double v)
{
    int j = mdl_param_find_role(m, &r);
    if (j >= 0 && isfinite(v) && v > 0)
        mdl_param_set(m, j, v, NULL);
}

static int is_spring_of(const mdl_role *r, mdl_part_role part)
{
    return r->part == part && r->quantity == MDL_Q_STIFFNESS;
}

/* The pedicel's and the knees' springs and dampers: the extension's own
 * resonances. */
static int is_extension_spring(const mdl_role *r)
{
    return is_spring_of(r, MDL_ROLE_PEDICEL) || is_spring_of(r, MDL_ROLE_KNEE);
}

static int is_extension_damper(const mdl_role *r)
{
    return (r->part == MDL_ROLE_PEDICEL || r->part == MDL_ROLE_KNEE) &&
           r->quantity == MDL_Q_DAMPING;
}

/* A pedicel or a knee may end at its stiff end (rigid), their dampers
 * anywhere (they do nothing once the spring is rigid); and, as for every
 * model, a damper at no damping (fit_physical_bound_ok).  Every other
 * bound, a log-frequency shape's included, is a calibration failure. */
int diag_extension_bound_ok(const mdl_param *pi, int upper)
{
    const mdl_role *r = &pi->role;
    if (fit_physical_bound_ok(pi, upper))
        return 1;
    if (is_extension_spring(r))
        return upper;
    return is_extension_damper(r);
}

/* The split body starts with the baseline's mass in the builder's shares
 * and the baseline's inertias scaled from the builder's. */
static void start_split_body(mdl_model *c, const mdl_model *b, double mc, double ma)
{
    mdl_spider_params def;
    mdl_spider_default_params(&def);
    double mb = value(b, role(MDL_ROLE_BODY, MDL_Q_MASS, MDL_DOF_BOUNCE, -1));
    double ip = value(b, role(MDL_ROLE_BODY, MDL_Q_INERTIA, MDL_DOF_PITCH, -1));
    double ir = value(b, role(MDL_ROLE_BODY, MDL_Q_INERTIA, MDL_DOF_ROLL, -1));
    if (!isfinite(mc) || !isfinite(ma) || !isfinite(mb))
        return;
    double f = mb / (mc + ma);
    set_if(c, role(MDL_ROLE_CEPH, MDL_Q_MASS, MDL_DOF_BOUNCE, -1), mc * f);
    set_if(c, role(MDL_ROLE_ABD, MDL_Q_MASS, MDL_DOF_BOUNCE, -1), ma * f);
    static const mdl_part_role half[2] = {MDL_ROLE_CEPH, MDL_ROLE_ABD};
    for (int k = 0; k < 2; k++) {
        mdl_role rp = role(half[k], MDL_Q_INERTIA, MDL_DOF_PITCH, -1);
        mdl_role rr = role(half[k], MDL_Q_INERTIA, MDL_DOF_ROLL, -1);
        set_if(c, rp, value(c, rp) * ip / def.i_pitch);
        set_if(c, rr, value(c, rr) * ir / def.i_roll);
    }
}

/* Start a candidate at the calibrated baseline: copy the parameters both
 * share, then map the ones the extension renames or splits so that the
 * candidate starts as close to the baseline's behaviour as its structure
 * allows (mirrored legs start equal; split bodies and segmented legs keep
 * the baseline's masses and inertias; neutral extension values stay). */
static void start_from_baseline(mdl_model *c, const mdl_model *b)
{
    /* the candidate's own defaults, before copying, give its split shares */
    double mc = value(c, role(MDL_ROLE_CEPH, MDL_Q_MASS, MDL_DOF_BOUNCE, -1));
    double ma = value(c, role(MDL_ROLE_ABD, MDL_Q_MASS, MDL_DOF_BOUNCE, -1));
    double mleg_def[MDL_NPAIR], mdist_def[MDL_NPAIR];
    for (int k = 0; k < MDL_NPAIR; k++) {
        mleg_def[k] = value(c, role(MDL_ROLE_LEG, MDL_Q_MASS, MDL_DOF_BOUNCE, k));
        mdist_def[k] = value(c, role(MDL_ROLE_LEG_DIST, MDL_Q_MASS, MDL_DOF_BOUNCE, k));
    }
    mdl_params_copy_by_name(c, b);
    start_split_body(c, b, mc, ma);
    for (int k = 0; k < MDL_NPAIR; k++) {
        /* a start that already has segmented legs (a cause adopted before)
         * copied its two masses by name */
        if (!isfinite(mdist_def[k]) ||
            isfinite(value(b, role(MDL_ROLE_LEG_DIST, MDL_Q_MASS, MDL_DOF_BOUNCE, k))))
            continue;
        mdl_role rl = role(MDL_ROLE_LEG, MDL_Q_MASS, MDL_DOF_BOUNCE, k);
        double mtot = value(b, rl), share = mleg_def[k] / (mleg_def[k] + mdist_def[k]);
        set_if(c, rl, mtot * share);
        set_if(c, role(MDL_ROLE_LEG_DIST, MDL_Q_MASS, MDL_DOF_BOUNCE, k), mtot * (1 - share));
    }
    /* pedicel and knees start stiff (near the top of their boxes), so the
     * split body and the segmented legs start close to the rigid baseline;
     * those the start already has keep their fitted values */
    for (int j = 0; j < mdl_nparam(c); j++) {
        const mdl_param *pi = mdl_param_info(c, j);
        if (is_extension_spring(&pi->role) && mdl_param_find_role(b, &pi->role) < 0)
            mdl_param_set(c, j, sqrt(pi->value * pi->hi), NULL);
    }
    /* asymmetric: every per-leg parameter from its mirrored pair's */
    for (int j = 0; j < mdl_nparam(c); j++) {
        const mdl_param *pi = mdl_param_info(c, j);
        if (pi->role.leg < 0 || mdl_param_find_role(b, &pi->role) >= 0)
            continue;
        mdl_role pair = pi->role;
        pair.leg = -1;
        double v = value(b, pair);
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
    double mc = value(c, role(MDL_ROLE_CEPH, MDL_Q_MASS, MDL_DOF_BOUNCE, -1));
    double ma = value(c, role(MDL_ROLE_ABD, MDL_Q_MASS, MDL_DOF_BOUNCE, -1));
    set_if(b, role(MDL_ROLE_BODY, MDL_Q_MASS, MDL_DOF_BOUNCE, -1), mc + ma);
    /* a pair's parameter from its left and right legs' */
    for (int j = 0; j < mdl_nparam(b); j++) {
        const mdl_param *pi = mdl_param_info(b, j);
        if (pi->role.pair < 0 || pi->role.leg >= 0 || mdl_param_find_role(c, &pi->role) >= 0)
            continue;
        double v[2] = {NAN, NAN};
        int side = 0;
        for (int l = 0; l < MDL_NLEG && side < 2; l++)
            if (mdl_leg_pair[l] == pi->role.pair) {
                mdl_role one = pi->role;
                one.leg = l;
                v[side++] = value(c, one);
            }
        /* geometric mean of a positive quantity, plain mean of a linear one
         * (nuisance geometry, loss factors) */
        if (isfinite(v[0]) && isfinite(v[1]) && !pi->log_scale)
            mdl_param_set(b, j, (v[0] + v[1]) / 2, NULL);
        else if (isfinite(v[0]) && isfinite(v[1]) && v[0] > 0 && v[1] > 0)
            mdl_param_set(b, j, sqrt(v[0] * v[1]), NULL);
    }
    for (int k = 0; k < MDL_NPAIR; k++) {
        mdl_role rl = role(MDL_ROLE_LEG, MDL_Q_MASS, MDL_DOF_BOUNCE, k);
        double md = value(c, role(MDL_ROLE_LEG_DIST, MDL_Q_MASS, MDL_DOF_BOUNCE, k));
        set_if(b, rl, value(c, rl) + md);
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
static void soften(mdl_model *m, const double *defaults, const mdl_model *from)
{
    for (int j = 0; j < mdl_nparam(m); j++) {
        const mdl_role *r = &mdl_param_info(m, j)->role;
        if (mdl_param_find_role(from, r) >= 0)
            continue; /* a cause adopted before: its fitted values stay */
        if (is_extension_spring(r))
            mdl_param_set(m, j, 0.5 * defaults[j], NULL);
        else if (is_extension_damper(r))
            mdl_param_set(m, j, defaults[j], NULL);
    }
}

/* Every role the maps above use for candidate ci, in the candidate (c)
 * and in the baseline (b). */
ema_status diag_check_roles(diag_candidate ci, const mdl_model *c, const mdl_model *b,
                            ema_error *err)
{
    enum { MAXR = 64 };
    mdl_role need[MAXR];
    int of_cand[MAXR]; /* 1: needed in the candidate, 0: in the baseline */
    int n = 0;
#define NEED(cand, part, q, motion, pair, leg)                                                \
    (need[n] = mdl_role_make(part, q, motion, pair, leg), of_cand[n++] = (cand))
    NEED(0, MDL_ROLE_BODY, MDL_Q_MASS, MDL_DOF_BOUNCE, -1, -1);
    NEED(0, MDL_ROLE_BODY, MDL_Q_INERTIA, MDL_DOF_PITCH, -1, -1);
    NEED(0, MDL_ROLE_BODY, MDL_Q_INERTIA, MDL_DOF_ROLL, -1, -1);
    for (int k = 0; k < MDL_NPAIR; k++)
        NEED(0, MDL_ROLE_LEG, MDL_Q_MASS, MDL_DOF_BOUNCE, k, -1);
    static const unsigned motion[3] = {MDL_DOF_BOUNCE, MDL_DOF_PITCH, MDL_DOF_ROLL};
    switch (ci) {
    case DIAG_BODY_SPLIT:
        for (int h = 0; h < 2; h++) {
            mdl_part_role half = h ? MDL_ROLE_ABD : MDL_ROLE_CEPH;
            NEED(1, half, MDL_Q_MASS, MDL_DOF_BOUNCE, -1, -1);
            NEED(1, half, MDL_Q_INERTIA, MDL_DOF_PITCH, -1, -1);
            NEED(1, half, MDL_Q_INERTIA, MDL_DOF_ROLL, -1, -1);
        }
        for (int k = 0; k < 3; k++) {
            NEED(1, MDL_ROLE_PEDICEL, MDL_Q_STIFFNESS, motion[k], -1, -1);
            NEED(1, MDL_ROLE_PEDICEL, MDL_Q_DAMPING, motion[k], -1, -1);
        }
        break;
    case DIAG_LEG_FLEXIBILITY:
        for (int k = 0; k < MDL_NPAIR; k++) {
            NEED(1, MDL_ROLE_LEG, MDL_Q_MASS, MDL_DOF_BOUNCE, k, -1);
            NEED(1, MDL_ROLE_LEG_DIST, MDL_Q_MASS, MDL_DOF_BOUNCE, k, -1);
            NEED(1, MDL_ROLE_KNEE, MDL_Q_STIFFNESS, MDL_DOF_BOUNCE, k, -1);
            NEED(1, MDL_ROLE_KNEE, MDL_Q_DAMPING, MDL_DOF_BOUNCE, k, -1);
        }
        break;
    case DIAG_BILATERAL_ASYMMETRY:
        NEED(1, MDL_ROLE_JOINT, MDL_Q_SIDE_STIFFNESS, MDL_DOF_BOUNCE, -1, -1);
        NEED(1, MDL_ROLE_JOINT, MDL_Q_SIDE_DAMPING, MDL_DOF_BOUNCE, -1, -1);
        NEED(1, MDL_ROLE_GROUND, MDL_Q_SIDE_STIFFNESS, MDL_DOF_BOUNCE, -1, -1);
        NEED(1, MDL_ROLE_GROUND, MDL_Q_SIDE_DAMPING, MDL_DOF_BOUNCE, -1, -1);
        break;
    case DIAG_FREQ_DAMPING:
        for (int g = 0; g < 2; g++) {
            mdl_part_role part = g ? MDL_ROLE_GROUND : MDL_ROLE_JOINT;
            NEED(1, part, MDL_Q_PHASE_SLOPE, MDL_DOF_BOUNCE, -1, -1);
            NEED(1, part, MDL_Q_PHASE_CURVE, MDL_DOF_BOUNCE, -1, -1);
            NEED(1, part, MDL_Q_DAMPER_SLOPE, MDL_DOF_BOUNCE, -1, -1);
            NEED(1, part, MDL_Q_DAMPER_CURVE, MDL_DOF_BOUNCE, -1, -1);
        }
        break;
    case DIAG_NON_UNIFORM_INPUT:
        NEED(1, MDL_ROLE_BASE, MDL_Q_GRADIENT_X, MDL_DOF_BOUNCE, -1, -1);
        NEED(1, MDL_ROLE_BASE, MDL_Q_GRADIENT_Y, MDL_DOF_BOUNCE, -1, -1);
        NEED(1, MDL_ROLE_BASE, MDL_Q_CURVATURE_XX, MDL_DOF_BOUNCE, -1, -1);
        NEED(1, MDL_ROLE_BASE, MDL_Q_CURVATURE_XY, MDL_DOF_BOUNCE, -1, -1);
        NEED(1, MDL_ROLE_BASE, MDL_Q_CURVATURE_YY, MDL_DOF_BOUNCE, -1, -1);
        break;
    case DIAG_NCANDIDATES:
        break;
    }
#undef NEED
    for (int i = 0; i < n; i++)
        if (mdl_param_find_role(of_cand[i] ? c : b, &need[i]) < 0) {
            char t[128];
            return ema_error_set(err, EMA_EARG, NULL, 0, "%s: the %s has no parameter for %s",
                                 diag_candidate_name(ci), of_cand[i] ? "candidate" : "baseline",
                                 mdl_role_text(&need[i], t, (int)sizeof t));
        }
    return EMA_OK;
}

ema_status diag_separate_legs_at(const fit_inputs *in, const mdl_model *base, mdl_model **out,
                                 ema_error *err)
{
    mdl_spider_options o;
    mdl_spider_default_options(&o);
    o.asymmetric = 1;
    ema_status st = fit_inputs_model(in, &o, out, err);
    if (st == EMA_OK)
        start_from_baseline(*out, base);
    return st;
}

/* A new model of candidate ci for in's geometry into *out, started at the
 * fitted baseline `from`.  defaults (may be NULL) receives the builder's
 * values before the start, [nparam], malloc'd. */
static ema_status start_candidate(unsigned have, diag_candidate ci, const mdl_model *from,
                                  const mdl_model *plain, const fit_inputs *in, double **defaults,
                                  mdl_model **out, ema_error *err)
{
    mdl_spider_options o;
    diag_set_options(have | diag_cause_bit(ci), &o);
    ema_status st = fit_inputs_model(in, &o, out, err);
    if (st == EMA_OK)
        st = diag_check_roles(ci, *out, plain, err);
    if (st == EMA_OK && defaults) {
        if ((*defaults = malloc((size_t)mdl_nparam(*out) * sizeof **defaults)))
            mdl_params_get(*out, *defaults);
        else
            st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for the %s start",
                               diag_candidate_name(ci));
    }
    if (st != EMA_OK) {
        mdl_free(*out);
        *out = NULL;
        return st;
    }
    start_from_baseline(*out, from);
    return EMA_OK;
}

int diag_candidate_starts(diag_candidate ci)
{
    return has_soft_start(ci) ? 2 : 1;
}

void diag_fit_start(diag_start *st, diag_candidate ci, int k, const mdl_model *from,
                    const fit_inputs *in, const diag_split *s, const fit_data *d,
                    const fit_calib_params *cp)
{
    diag_fit_start_on(st, 0, ci, k, from, from, in, s, d, cp);
}

void diag_fit_start_on(diag_start *st, unsigned have, diag_candidate ci, int k,
                       const mdl_model *from, const mdl_model *plain, const fit_inputs *in,
                       const diag_split *s, const fit_data *d, const fit_calib_params *cp)
{
    model_run *mr = &st->run;
    diag_set_name(have | diag_cause_bit(ci), mr->name, sizeof mr->name);
    ema_error_clear(&st->err);
    /* the builder's defaults: the soft start is built from them, and it
     * counts only when the first start could read them (diag_keep_start) */
    double *soft = NULL;
    st->built = start_candidate(have, ci, from, plain, in, has_soft_start(ci) ? &soft : NULL,
                                &mr->m, &st->err);
    mr->st = st->built;
    if (st->built == EMA_OK && k == 1) {
        /* the extension's own resonance may sit inside the band, far from
         * the stiff start: try it there too (diag_keep_start keeps the
         * better fit).  This start is built afresh, not copied from the
         * first fit, so the baseline's values are mapped onto the
         * builder's defaults once. */
        soften(mr->m, soft, from);
    }
    free(soft);
    if (st->built == EMA_OK)
        diag_run_model(mr, in, s, d, cp, &st->err);
}

void diag_keep_start(model_run *mr, diag_start *first, diag_start *soft)
{
    *mr = first->run;
    memset(&first->run, 0, sizeof first->run);
    ema_error cerr = first->err;
    if (soft && first->built == EMA_OK) {
        model_run *alt = &soft->run;
        if (soft->built == EMA_OK && alt->st == EMA_OK &&
            (mr->st != EMA_OK || alt->r->cost < mr->r->cost)) {
            diag_free_run(mr);
            *mr = *alt;
            memset(alt, 0, sizeof *alt);
        } else {
            /* no memory for the second start (or its fit): not whole */
            if (soft->built != EMA_OK || alt->st == EMA_ENOMEM) {
                mr->st = soft->built != EMA_OK ? soft->built : alt->st;
                cerr = soft->err;
            }
        }
    }
    if (soft)
        diag_free_run(&soft->run);
    if (mr->st != EMA_OK)
        snprintf(mr->message, sizeof mr->message, "%s", cerr.message);
}
