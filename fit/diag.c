/* diag.c - diagnosis: where the baseline fails, which extension explains
 * it, and by how much it helps on held-out data.
 *
 * Design.  Held-out data: for every point with at least two accepted
 * repeats the last accepted repeat is the TEST set and the mean of the
 * others the TRAINING set (frf_repeats.uff); points with one repeat train
 * only.  Every model (the baseline and each candidate: the baseline plus
 * one extension, built by the model library's spider builder) is fitted
 * the same way (fit_calib, same objectives and settings) to the training
 * FRFs and the identified modes, starting from the calibrated baseline's
 * values, and judged by its held-out error
 *   E = mean over test points of sum_k w_k |log(H_model / H_test)|^2 / sum_k w_k
 * with w = g / (1 - g) from the coherence.  The repeat-to-repeat noise sets
 * the floor: a model equal to the truth would score about
 *   F = mean_o n_o / (n_o + 1) * e(H_train, H_test)
 * (n_o training repeats), since the test repeat carries one repeat's noise
 * and the training mean 1/n_o of it.  Decision (docs/diagnosis.md):
 *   - the candidate with the lowest E wins if it removes at least min_gain
 *     of the baseline's excess X = E_base - F and its per-point improvement
 *     is significant (mean / standard error >= z_min) and at least
 *     min_gain_noise of the noise floor;
 *   - else "none" when X <= tau_none F (the baseline is as good as the
 *     noise and the richness no candidate captures allow), else
 *     "unexplained".
 * Extra parameters are not rewarded for their own sake: they must lower the
 * error on a repeat the fit never saw, by a margin set by the noise.
 * Locating the failure uses the baseline's held-out misfit per group of
 * points and per frequency range, and model-free patterns of the
 * identified shapes and measured FRFs (rigidity of the body points,
 * left-right differences, spread along each leg, roll content) together
 * with the trend of the damping error with frequency.
 */
#include "diag.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "ema_pool.h"
#include "fit_io.h"
#include "fit_stage.h"
#include "json_out.h"

enum { NRANGE = 6 };

static const char *const cand_names[DIAG_NCANDIDATES] = {
    "body-split", "bilateral-asymmetry", "frequency-dependent-damping", "leg-flexibility",
    "non-uniform-input"};

const char *diag_candidate_name(diag_candidate c)
{
    return (c >= 0 && c < DIAG_NCANDIDATES) ? cand_names[c] : "?";
}

void diag_candidate_options(diag_candidate c, mdl_spider_options *o)
{
    mdl_spider_default_options(o);
    switch (c) {
    case DIAG_BODY_SPLIT:
        o->body_split = 1;
        break;
    case DIAG_BILATERAL_ASYMMETRY:
        o->asymmetric = 1;
        break;
    case DIAG_FREQ_DAMPING:
        o->law = MDL_LAW_FRACTIONAL;
        break;
    case DIAG_LEG_FLEXIBILITY:
        o->leg_segments = 2;
        break;
    case DIAG_NON_UNIFORM_INPUT:
        o->base_gradient = 1;
        break;
    case DIAG_NCANDIDATES:
        break;
    }
}

diag_params diag_default_params(void)
{
    diag_params p = {.calib = fit_calib_default_params(),
                     .baseline_starts = 1,
                     .candidate_starts = 1,
                     .max_lines = 80,
                     .tau_none = 1.5,
                     .min_gain = 0.2,
                     .z_min = 2.0,
                     .min_gain_noise = 0.5};
    p.calib.lsq.max_iter = 50;
    /* the held-out test is on the FRFs: let them dominate the fits, so that
     * biases of the identified damping ratios do not pull the models off
     * the measured FRFs */
    p.calib.frf_share = 100;
    return p;
}

static void say(const diag_params *p, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
static void say(const diag_params *p, const char *fmt, ...)
{
    if (!p->progress)
        return;
    char line[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    p->progress(line, p->progress_user);
}

/* One fitted model and its held-out figures. */
typedef struct {
    char name[64];
    mdl_model *m;
    fit_calib *c;
    const fit_calib_result *r;
    ema_status st;
    char message[EMA_ERROR_TEXT_MAX];
    int nparam;
    double E_test, E_train;
    double *e_pt;   /* [npoint] held-out error per point */
    double *e_line; /* [npoint][nfreq] held-out weighted error per line */
    fit_pair_result pr[FIT_MAX_MODES];
    double z, explained;
    int projected; /* 1 once the baseline was refitted from this candidate */
} model_run;

/* A candidate whose training cost is below this fraction of the baseline's
 * triggers a refit of the baseline from the candidate's nearest baseline. */
static const double REFIT_COST_RATIO = 0.9;
/* ... and the refitted baseline replaces the old one when its cost is lower
 * by more than this fraction (a difference of rounding is no better fit). */
static const double REFIT_MIN_GAIN = 1e-6;

/* The held-out split and the noise floor. */
typedef struct {
    double complex *Htrain, *Htest; /* [npoint][nfreq] */
    unsigned char *test_ok;         /* [npoint] */
    double *floor_pt;               /* [npoint] */
    double *floor_line;             /* [npoint][nfreq] */
    int ntest;
    double F;
} split;

static void free_run(model_run *mr)
{
    fit_calib_free(mr->c);
    mdl_free(mr->m);
    free(mr->e_pt), free(mr->e_line);
    memset(mr, 0, sizeof *mr);
}

static void free_split(split *s)
{
    free(s->Htrain), free(s->Htest), free(s->test_ok), free(s->floor_pt), free(s->floor_line);
}

static ema_status make_split(const fit_inputs *in, const fit_calib_params *cp, split *s,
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

/* Fit one model (already holding its start values) to the training data
 * and measure it on the test repeat. */
static void run_model(model_run *mr, const fit_inputs *in, const split *s, const fit_data *d,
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
static void project_to_baseline(mdl_model *b, const mdl_model *c)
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

/* Build candidate ci, start it at the fitted baseline `from` (and, for a
 * pedicel or knee, also at a soft extension, keeping the better fit), fit it
 * to the training data and score it on the test repeat.  On failure mr->st
 * and mr->message say why. */
static ema_status fit_candidate(model_run *mr, diag_candidate ci, const mdl_model *from,
                                const fit_inputs *in, const split *s, const fit_data *d,
                                const fit_calib_params *cp)
{
    snprintf(mr->name, sizeof mr->name, "%s", cand_names[ci]);
    mdl_spider_options o;
    diag_candidate_options(ci, &o);
    ema_error cerr;
    ema_error_clear(&cerr);
    mr->m = fit_inputs_model(in, &o, &cerr);
    if (!mr->m) {
        mr->st = cerr.code ? cerr.code : EMA_EARG;
    } else {
        /* the builder's defaults: a soft pedicel or knee, for the second start */
        double *soft = malloc((size_t)mdl_nparam(mr->m) * sizeof *soft);
        if (soft)
            mdl_params_get(mr->m, soft);
        start_from_baseline(mr->m, from);
        run_model(mr, in, s, d, cp, &cerr);
        if (soft && has_soft_start(ci)) {
            /* the extension's own resonance may sit inside the band, far from
             * the stiff start: try it there too and keep the better fit */
            model_run alt = {0};
            memcpy(alt.name, mr->name, sizeof alt.name);
            ema_error aerr;
            alt.m = mdl_copy(mr->m, &aerr);
            if (alt.m) {
                start_from_baseline(alt.m, from);
                soften(alt.m, soft);
                run_model(&alt, in, s, d, cp, &aerr);
            }
            if (alt.m && alt.st == EMA_OK && (mr->st != EMA_OK || alt.r->cost < mr->r->cost)) {
                free_run(mr);
                *mr = alt;
            } else {
                free_run(&alt);
            }
        }
        free(soft);
    }
    if (mr->st != EMA_OK)
        snprintf(mr->message, sizeof mr->message, "%s", cerr.message);
    return mr->st;
}

/* The candidates in the order their fits are handed to the threads: the
 * two-start ones (pedicel, knees) and the widest first, so that the last
 * task to start is a short one. */
static const int cand_order[DIAG_NCANDIDATES] = {
    DIAG_BODY_SPLIT, DIAG_LEG_FLEXIBILITY, DIAG_BILATERAL_ASYMMETRY,
    DIAG_FREQ_DAMPING, DIAG_NON_UNIFORM_INPUT};

/* Candidate fits as independent tasks: task i fits candidate todo[i] into
 * out[todo[i]], reading only shared inputs. */
typedef struct {
    const int *todo;
    model_run *out;
    const mdl_model *from;
    const fit_inputs *in;
    const split *s;
    const fit_data *d;
    const fit_calib_params *cp;
} cand_jobs;

static void cand_job(int i, void *user)
{
    cand_jobs *j = user;
    int ci = j->todo[i];
    fit_candidate(&j->out[ci], (diag_candidate)ci, j->from, j->in, j->s, j->d, j->cp);
}

/* --- model-free patterns of the identified shapes ----------------------- */

/* Least-squares rigid plane w + y phi + x theta through points idx[n] of
 * shape v; returns the relative residual |v - fit| / |v| and the three
 * complex coefficients. */
static double rigid_fit(const fit_inputs *in, const double complex *v, const int *idx, int n,
                        double complex coef[3])
{
    double A[3][3] = {{0}};
    double complex b[3] = {0};
    double vv = 0;
    for (int i = 0; i < n; i++) {
        const mdl_point *p = &in->points[idx[i]];
        double row[3] = {1, p->y_m, p->x_m};
        for (int a = 0; a < 3; a++) {
            for (int c = 0; c < 3; c++)
                A[a][c] += row[a] * row[c];
            b[a] += row[a] * v[idx[i]];
        }
        vv += creal(v[idx[i]] * conj(v[idx[i]]));
    }
    /* Cramer's rule on the 3x3 normal equations (real matrix, complex rhs) */
    double det = A[0][0] * (A[1][1] * A[2][2] - A[1][2] * A[2][1]) -
                 A[0][1] * (A[1][0] * A[2][2] - A[1][2] * A[2][0]) +
                 A[0][2] * (A[1][0] * A[2][1] - A[1][1] * A[2][0]);
    if (fabs(det) < 1e-30 || vv <= 0) {
        coef[0] = coef[1] = coef[2] = 0;
        return 0;
    }
    for (int c = 0; c < 3; c++) {
        double complex M[3][3];
        for (int a = 0; a < 3; a++)
            for (int e = 0; e < 3; e++)
                M[a][e] = e == c ? b[a] : A[a][e];
        coef[c] = (M[0][0] * (M[1][1] * M[2][2] - M[1][2] * M[2][1]) -
                   M[0][1] * (M[1][0] * M[2][2] - M[1][2] * M[2][0]) +
                   M[0][2] * (M[1][0] * M[2][1] - M[1][1] * M[2][0])) /
                  det;
    }
    double rr = 0;
    for (int i = 0; i < n; i++) {
        const mdl_point *p = &in->points[idx[i]];
        double complex f = coef[0] + coef[1] * p->y_m + coef[2] * p->x_m;
        double complex d = v[idx[i]] - f;
        rr += creal(d * conj(d));
    }
    return sqrt(rr / vv);
}

static int mirror_of(const fit_inputs *in, int o)
{
    for (int i = 0; i < in->npoint; i++)
        if (fabs(in->points[i].x_m + in->points[o].x_m) < 1.5e-3 &&
            fabs(in->points[i].y_m - in->points[o].y_m) < 1.5e-3 && i != o)
            return i;
    return -1;
}

/* Leg letter A..H of a point, -1 for body points; its number 1..5 in *n. */
static int leg_of(const mdl_point *p, int *n)
{
    if (strcmp(p->part, "leg") || p->name[0] < 'A' || p->name[0] > 'H')
        return -1;
    *n = atoi(p->name + 1);
    return p->name[0] - 'A';
}

/* Mean weighted log misfit between two measured FRF sets of points a, b. */
static double pair_misfit(const fit_inputs *in, const fit_calib_params *cp, int a, int b)
{
    size_t nf = (size_t)in->nfreq;
    double s = 0, ws = 0;
    for (size_t k = 0; k < nf; k++) {
        double w = fit_coherence_weight(fmin(in->coh[(size_t)a * nf + k], in->coh[(size_t)b * nf + k]),
                                        cp->coh_max);
        s += w * fit_log_misfit2(in->H[(size_t)a * nf + k], in->H[(size_t)b * nf + k]);
        ws += w;
    }
    return ws > 0 ? s / ws : 0;
}

static json_t *patterns_json(const fit_inputs *in, const split *s, const model_run *base,
                             const fit_calib_params *cp, ema_json_guard *g)
{
    json_t *pat = json_object();
    int body[64], nb = 0, ceph[32], nc = 0, abd[32], na = 0;
    for (int o = 0; o < in->npoint && nb < 64; o++) {
        if (!strcmp(in->points[o].part, "cephalothorax") && nc < 32)
            ceph[nc++] = o, body[nb++] = o;
        else if (!strcmp(in->points[o].part, "abdomen") && na < 32)
            abd[na++] = o, body[nb++] = o;
    }
    size_t np = (size_t)in->npoint;
    json_t *modes = json_array();
    for (int i = 0; i < in->nmode; i++) {
        const double complex *v = in->shape + (size_t)i * np;
        json_t *mo = json_object();
        json_object_set_new(mo, "mode", json_integer(i + 1));
        json_object_set_new(mo, "frequency_hz", ema_jreal(g, "f", in->f_hz[i]));
        if (nb >= 4) {
            double complex cf[3], cc[3], ca[3];
            double rj = rigid_fit(in, v, body, nb, cf);
            double rc = nc >= 3 ? rigid_fit(in, v, ceph, nc, cc) : 0;
            double ra = na >= 3 ? rigid_fit(in, v, abd, na, ca) : 0;
            json_object_set_new(mo, "body_rigid_residual", ema_jreal(g, "rigid", rj));
            json_object_set_new(mo, "ceph_abdomen_separate_residual",
                                ema_jreal(g, "rigid", sqrt(0.5 * (rc * rc + ra * ra))));
            /* roll content: |theta| x half-width against bounce and pitch over the body */
            double L = 0.005;
            double wr = cabs(cf[2]) * L, wb = cabs(cf[0]), wp = cabs(cf[1]) * L;
            json_object_set_new(mo, "roll_fraction",
                                ema_jreal(g, "roll", (wr + wb + wp) > 0 ? wr / (wr + wb + wp) : 0));
            json_object_set_new(mo, "pitch_fraction",
                                ema_jreal(g, "pitch", (wr + wb + wp) > 0 ? wp / (wr + wb + wp) : 0));
        }
        /* left-right difference of the shape over mirrored pairs */
        double dn = 0, nn = 0;
        for (int o = 0; o < in->npoint; o++) {
            int m = mirror_of(in, o);
            if (m < 0 || in->points[o].x_m >= 0)
                continue;
            double complex d = v[o] - v[m];
            dn += creal(d * conj(d));
            nn += 0.5 * (creal(v[o] * conj(v[o])) + creal(v[m] * conj(v[m])));
        }
        json_object_set_new(mo, "left_right_difference", ema_jreal(g, "lr", nn > 0 ? sqrt(dn / nn) : 0));
        /* spread along each leg: how far the five points are from moving as one */
        double sp = 0, sn = 0;
        for (int leg = 0; leg < 8; leg++) {
            double complex mean = 0;
            int cnt = 0, idx[8];
            for (int o = 0; o < in->npoint && cnt < 8; o++) {
                int n;
                if (leg_of(&in->points[o], &n) == leg)
                    idx[cnt++] = o, mean += v[o];
            }
            if (cnt < 2)
                continue;
            mean /= cnt;
            for (int k = 0; k < cnt; k++) {
                double complex d = v[idx[k]] - mean;
                sp += creal(d * conj(d));
                sn += creal(v[idx[k]] * conj(v[idx[k]]));
            }
        }
        json_object_set_new(mo, "along_leg_spread", ema_jreal(g, "spread", sn > 0 ? sqrt(sp / sn) : 0));
        json_array_append_new(modes, mo);
    }
    json_object_set_new(pat, "identified_shapes", modes);

    /* measured FRFs: left-right and distal-proximal differences against the
     * repeat noise (ratio 1 = within noise) */
    double lr = 0, lrn = 0;
    for (int o = 0; o < in->npoint; o++) {
        int m = mirror_of(in, o);
        if (m < 0 || in->points[o].x_m >= 0 || !s->test_ok[o] || !s->test_ok[m])
            continue;
        lr += pair_misfit(in, cp, o, m);
        lrn += s->floor_pt[o] + s->floor_pt[m];
    }
    json_object_set_new(pat, "frf_left_right_over_noise", ema_jreal(g, "lr", lrn > 0 ? lr / lrn : 0));
    json_t *legs = json_object();
    for (int leg = 0; leg < 8; leg++) {
        int d1 = -1, d5 = -1;
        for (int o = 0; o < in->npoint; o++) {
            int n;
            if (leg_of(&in->points[o], &n) == leg) {
                if (n == 1)
                    d1 = o;
                if (n == 5)
                    d5 = o;
            }
        }
        if (d1 < 0 || d5 < 0 || !s->test_ok[d1] || !s->test_ok[d5])
            continue;
        double fl = s->floor_pt[d1] + s->floor_pt[d5];
        char key[16];
        snprintf(key, sizeof key, "%c", 'A' + leg);
        json_object_set_new(legs, key, ema_jreal(g, "leg", fl > 0 ? pair_misfit(in, cp, d1, d5) / fl : 0));
    }
    json_object_set_new(pat, "frf_distal_vs_proximal_over_noise", legs);

    /* damping error trend with frequency (baseline, paired modes) */
    double sx = 0, sy = 0, sxx = 0, sxy = 0;
    int n = 0;
    for (int i = 0; i < in->nmode; i++)
        if (base->pr[i].accepted) {
            double x = in->f_hz[i] / 100, y = base->pr[i].zeta_err_rel;
            sx += x, sy += y, sxx += x * x, sxy += x * y, n++;
        }
    double det = n * sxx - sx * sx;
    json_object_set_new(pat, "damping_error_slope_per_100hz",
                        ema_jreal(g, "slope", (n >= 2 && det > 0) ? (n * sxy - sx * sy) / det : 0));
    return pat;
}

/* --- where the baseline fails ------------------------------------------- */

typedef struct {
    const char *name;
    int (*member)(const mdl_point *p, int arg);
    int arg;
} group_def;

static int in_part(const mdl_point *p, int which)
{
    return which == 0 ? !strcmp(p->part, "cephalothorax") : !strcmp(p->part, "abdomen");
}

static int in_side(const mdl_point *p, int right)
{
    int n;
    int leg = leg_of(p, &n);
    return leg >= 0 && (right ? leg >= 4 : leg < 4);
}

static int in_leg(const mdl_point *p, int leg)
{
    int n;
    return leg_of(p, &n) == leg;
}

static json_t *failures_json(const fit_inputs *in, const split *s, const model_run *base,
                             const fit_calib_params *cp, ema_json_guard *g)
{
    json_t *f = json_object();
    size_t nf = (size_t)in->nfreq;
    (void)cp;
    /* modes */
    json_t *modes = json_array();
    for (int i = 0; i < in->nmode; i++) {
        const fit_pair_result *pr = &base->pr[i];
        json_t *o = json_object();
        json_object_set_new(o, "mode", json_integer(i + 1));
        json_object_set_new(o, "frequency_hz", ema_jreal(g, "f", in->f_hz[i]));
        json_object_set_new(o, "paired", json_boolean(pr->accepted));
        json_object_set_new(o, "frequency_error", ema_jreal(g, "df", pr->f_err_rel));
        json_object_set_new(o, "damping_error", ema_jreal(g, "dz", pr->zeta_err_rel));
        json_object_set_new(o, "mac", ema_jreal(g, "mac", pr->mac));
        json_t *why = json_array();
        if (!pr->accepted)
            json_array_append_new(why, json_string("no model mode with MAC >= 0.8"));
        if (fabs(pr->f_err_rel) > 0.02)
            json_array_append_new(why, json_string("frequency off by more than 2 %"));
        if (fabs(pr->zeta_err_rel) > 0.2)
            json_array_append_new(why, json_string("damping off by more than 20 %"));
        if (pr->accepted && pr->mac < 0.9)
            json_array_append_new(why, json_string("shape MAC below 0.9"));
        json_object_set_new(o, "fails", why);
        json_array_append_new(modes, o);
    }
    json_object_set_new(f, "modes", modes);

    /* groups of points: held-out error over the noise floor */
    static const char *const leg_names[8] = {"leg A", "leg B", "leg C", "leg D",
                                             "leg E", "leg F", "leg G", "leg H"};
    group_def groups[12] = {{"cephalothorax", in_part, 0}, {"abdomen", in_part, 1},
                            {"left legs", in_side, 0},     {"right legs", in_side, 1}};
    int ng = 4;
    for (int l = 0; l < 8; l++)
        groups[ng++] = (group_def){leg_names[l], in_leg, l};
    double lo_hz = in->freq_hz[0], hi_hz = in->freq_hz[nf - 1];
    json_t *gj = json_array();
    json_t *cells = json_array();
    for (int gi = 0; gi < ng; gi++) {
        double e = 0, fl = 0;
        double re[NRANGE] = {0}, rf[NRANGE] = {0};
        int cnt = 0;
        json_t *along = json_array();
        for (int o = 0; o < in->npoint; o++) {
            if (!s->test_ok[o] || !groups[gi].member(&in->points[o], groups[gi].arg))
                continue;
            e += base->e_pt[o], fl += s->floor_pt[o], cnt++;
            for (size_t k = 0; k < nf; k++) {
                int r = (int)((in->freq_hz[k] - lo_hz) / (hi_hz - lo_hz + 1e-9) * NRANGE);
                re[r] += base->e_line[(size_t)o * nf + k];
                rf[r] += s->floor_line[(size_t)o * nf + k];
            }
        }
        if (!cnt) {
            json_decref(along);
            continue;
        }
        if (groups[gi].member == in_leg) {
            /* distal (1) to proximal (5) */
            for (int n = 1; n <= 5; n++)
                for (int o = 0; o < in->npoint; o++) {
                    int nn;
                    if (s->test_ok[o] && leg_of(&in->points[o], &nn) == groups[gi].arg && nn == n)
                        json_array_append_new(
                            along, ema_jreal(g, "ratio",
                                             s->floor_pt[o] > 0 ? base->e_pt[o] / s->floor_pt[o] : 0));
                }
        }
        json_t *o = json_object();
        json_object_set_new(o, "group", json_string(groups[gi].name));
        json_object_set_new(o, "points", json_integer(cnt));
        json_object_set_new(o, "heldout_error_over_noise", ema_jreal(g, "ratio", fl > 0 ? e / fl : 0));
        if (json_array_size(along))
            json_object_set_new(o, "distal_to_proximal_over_noise", along);
        else
            json_decref(along);
        json_array_append_new(gj, o);
        for (int r = 0; r < NRANGE; r++)
            if (rf[r] > 0 && re[r] / rf[r] > 2)
                json_array_append_new(
                    cells, json_pack("{s:s,s:[o,o],s:o}", "group", groups[gi].name, "band_hz",
                                     ema_jreal(g, "f", lo_hz + (hi_hz - lo_hz) * r / NRANGE),
                                     ema_jreal(g, "f", lo_hz + (hi_hz - lo_hz) * (r + 1) / NRANGE),
                                     "heldout_error_over_noise", ema_jreal(g, "ratio", re[r] / rf[r])));
    }
    json_object_set_new(f, "groups", gj);
    json_object_set_new(f, "frequency_ranges_beyond_twice_noise", cells);
    return f;
}

/* --- figures and JSON ----------------------------------------------------- */

static json_t *errors_json(const model_run *mr, const fit_inputs *in, const split *s,
                           ema_json_guard *g)
{
    json_t *e = json_object();
    json_t *modes = json_array();
    double sf = 0, sz = 0, sm = 0;
    int n = 0;
    for (int i = 0; i < in->nmode; i++) {
        const fit_pair_result *pr = &mr->pr[i];
        json_t *o = json_object();
        json_object_set_new(o, "mode", json_integer(i + 1));
        json_object_set_new(o, "frequency_hz", ema_jreal(g, "f", in->f_hz[i]));
        json_object_set_new(o, "paired", json_boolean(pr->accepted));
        if (pr->model_mode >= 0) {
            json_object_set_new(o, "model_frequency_hz", ema_jreal(g, "f", pr->f_model_hz));
            json_object_set_new(o, "model_damping_ratio", ema_jreal(g, "z", pr->zeta_model));
            json_object_set_new(o, "frequency_error", ema_jreal(g, "df", pr->f_err_rel));
            json_object_set_new(o, "damping_error", ema_jreal(g, "dz", pr->zeta_err_rel));
            json_object_set_new(o, "mac", ema_jreal(g, "mac", pr->mac));
        }
        if (pr->accepted)
            sf += fabs(pr->f_err_rel), sz += fabs(pr->zeta_err_rel), sm += pr->mac, n++;
        json_array_append_new(modes, o);
    }
    json_object_set_new(e, "modes", modes);
    json_object_set_new(e, "paired_modes", json_integer(n));
    json_object_set_new(e, "mean_abs_frequency_error", ema_jreal(g, "df", n ? sf / n : 0));
    json_object_set_new(e, "mean_abs_damping_error", ema_jreal(g, "dz", n ? sz / n : 0));
    json_object_set_new(e, "mean_mac", ema_jreal(g, "mac", n ? sm / n : 0));
    json_object_set_new(e, "frf_error_heldout", ema_jreal(g, "E", mr->E_test));
    json_object_set_new(e, "frf_error_train", ema_jreal(g, "E", mr->E_train));
    json_object_set_new(e, "frf_heldout_over_noise", ema_jreal(g, "E", s->F > 0 ? mr->E_test / s->F : 0));
    json_object_set_new(e, "parameters", json_integer(mr->nparam));
    json_object_set_new(e, "fitted_parameters", json_integer(mr->r ? mr->r->nfree : 0));
    return e;
}

static json_t *gain_json(const model_run *b, const model_run *x, const fit_inputs *in,
                         ema_json_guard *g)
{
    json_t *gj = json_object();
    json_object_set_new(gj, "frf_error_heldout_reduction",
                        ema_jreal(g, "gain", b->E_test > 0 ? 1 - x->E_test / b->E_test : 0));
    json_object_set_new(gj, "excess_error_explained", ema_jreal(g, "gain", x->explained));
    json_object_set_new(gj, "z", ema_jreal(g, "z", x->z));
    json_t *modes = json_array();
    double sf = 0, sz = 0, sm = 0;
    int n = 0;
    for (int i = 0; i < in->nmode; i++) {
        const fit_pair_result *pb = &b->pr[i], *px = &x->pr[i];
        if (pb->model_mode < 0 || px->model_mode < 0)
            continue;
        double df = fabs(pb->f_err_rel) - fabs(px->f_err_rel);
        double dz = fabs(pb->zeta_err_rel) - fabs(px->zeta_err_rel);
        double dm = px->mac - pb->mac;
        json_array_append_new(modes, json_pack("{s:i,s:o,s:o,s:o}", "mode", i + 1,
                                               "frequency_error_reduction", ema_jreal(g, "df", df),
                                               "damping_error_reduction", ema_jreal(g, "dz", dz),
                                               "mac_gain", ema_jreal(g, "dm", dm)));
        sf += df, sz += dz, sm += dm, n++;
    }
    json_object_set_new(gj, "modes", modes);
    json_object_set_new(gj, "mean_frequency_error_reduction", ema_jreal(g, "df", n ? sf / n : 0));
    json_object_set_new(gj, "mean_damping_error_reduction", ema_jreal(g, "dz", n ? sz / n : 0));
    json_object_set_new(gj, "mean_mac_gain", ema_jreal(g, "dm", n ? sm / n : 0));
    return gj;
}

int diag_decide(const diag_params *p, double E_base, double F, int n, const int *ok,
                const double *E, const double *z, int *best, const char **why)
{
    double X = E_base - F;
    *best = -1;
    for (int c = 0; c < n; c++)
        if (ok[c] && (*best < 0 || E[c] < E[*best]))
            *best = c;
    int b = *best;
    if (X > 0 && b >= 0 && (E_base - E[b]) >= p->min_gain * X && z[b] >= p->z_min &&
        E_base - E[b] >= p->min_gain_noise * F) {
        *why = "the best candidate removes enough of the baseline's held-out excess error, "
               "significantly";
        return b;
    }
    if (X <= p->tau_none * F) {
        *why = "no candidate helps and the baseline's held-out error is consistent with the "
               "repeat noise";
        return DIAG_NONE;
    }
    *why = "the baseline fails on held-out data and no candidate removes enough of it";
    return DIAG_UNEXPLAINED;
}

static int file_exists(const char *path)
{
    struct stat sb;
    return stat(path, &sb) == 0;
}

ema_status diag_stage_run(const char *out_dir, const char *session_dir, const diag_params *pp,
                          ema_error *err)
{
    diag_params p = pp ? *pp : diag_default_params();
    fit_inputs in;
    ema_status st = fit_inputs_load(out_dir, session_dir, 1, p.max_lines, &in, err);
    if (st)
        return st;
    split s;
    model_run base = {0}, cand[DIAG_NCANDIDATES];
    memset(cand, 0, sizeof cand);
    json_t *root = NULL;
    int base_refits = 0;
    if ((st = make_split(&in, &p.calib, &s, err)) != EMA_OK)
        goto out;
    say(&p, "diagnose: %d points held out (last accepted repeat), noise floor %.4g", s.ntest, s.F);
    fit_data d;
    fit_inputs_data(&in, s.Htrain, &d);

    /* the baseline: from fit.json when the fit stage wrote it */
    char path[EMA_PATH_MAX];
    if ((st = ema_path_join(path, sizeof path, out_dir, "fit.json", err)) != EMA_OK)
        goto out;
    snprintf(base.name, sizeof base.name, "baseline");
    if (file_exists(path)) {
        base.m = mdl_read_file(path, err);
        if (!base.m) {
            st = err ? err->code : EMA_EFORMAT;
            goto out;
        }
    } else {
        mdl_spider_options o;
        mdl_spider_default_options(&o);
        if (!(base.m = fit_inputs_model(&in, &o, err))) {
            st = err ? err->code : EMA_EARG;
            goto out;
        }
    }
    fit_calib_params cp = p.calib;
    cp.lsq.progress = NULL; /* one line per model instead of one per start */
    cp.lsq.n_starts = p.baseline_starts;
    run_model(&base, &in, &s, &d, &cp, err);
    if (base.st != EMA_OK) {
        st = base.st;
        goto out;
    }
    say(&p, "diagnose: baseline held-out error %.4g (%.2f x noise), train %.4g, cost %.4g (%d "
            "iterations, %ld evaluations)",
        base.E_test, base.E_test / s.F, base.E_train, base.r->cost, base.r->lsq.iterations,
        base.r->lsq.n_evals);

    cp.lsq.n_starts = p.candidate_starts;
    int todo[DIAG_NCANDIDATES], ntodo = 0;
    for (int k = 0; k < DIAG_NCANDIDATES; k++)
        todo[ntodo++] = cand_order[k];
    cand_jobs jobs = {.todo = todo, .out = cand, .from = base.m, .in = &in, .s = &s, .d = &d,
                      .cp = &cp};
    ema_pool_run(ntodo, cand_job, &jobs);
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++)
        if (cand[ci].st != EMA_OK)
            say(&p, "diagnose: %s: fit failed: %s", cand[ci].name, cand[ci].message);

    /* A candidate contains the baseline, so one that fits the training data
     * far better may only have escaped a poor optimum of the baseline's fit
     * (multimodal calibration) rather than found an effect: refit the
     * baseline from each such candidate's nearest baseline and keep the
     * better baseline, so that no candidate is credited for the baseline's
     * bad start. */
    for (;;) {
        int pick = -1;
        for (int ci = 0; ci < DIAG_NCANDIDATES; ci++)
            if (cand[ci].st == EMA_OK && !cand[ci].projected &&
                cand[ci].r->cost < REFIT_COST_RATIO * base.r->cost &&
                (pick < 0 || cand[ci].r->cost < cand[pick].r->cost))
                pick = ci;
        if (pick < 0)
            break;
        cand[pick].projected = 1;
        model_run alt = {0};
        memcpy(alt.name, base.name, sizeof alt.name);
        ema_error aerr;
        ema_error_clear(&aerr);
        if (!(alt.m = mdl_copy(base.m, &aerr)))
            break;
        project_to_baseline(alt.m, cand[pick].m);
        cp.lsq.n_starts = p.baseline_starts;
        run_model(&alt, &in, &s, &d, &cp, &aerr);
        cp.lsq.n_starts = p.candidate_starts;
        /* better by more than rounding: a tie would refit every candidate */
        if (alt.st == EMA_OK && alt.r->cost < base.r->cost * (1 - REFIT_MIN_GAIN)) {
            say(&p,
                "diagnose: baseline refitted from the %s fit: cost %.4g (was %.4g), held-out "
                "error %.4g (%.2f x noise)",
                cand[pick].name, alt.r->cost, base.r->cost, alt.E_test, alt.E_test / s.F);
            free_run(&base);
            base = alt;
            base_refits++;
        } else {
            free_run(&alt);
        }
    }

    /* a candidate started from the old baseline may now fit worse than the
     * new one it contains: start it again from there and keep the better */
    model_run again[DIAG_NCANDIDATES];
    memset(again, 0, sizeof again);
    ntodo = 0;
    for (int k = 0; k < DIAG_NCANDIDATES && base_refits; k++) {
        int ci = cand_order[k];
        if (!(cand[ci].st == EMA_OK && cand[ci].r->cost < base.r->cost))
            todo[ntodo++] = ci;
    }
    jobs.out = again;
    jobs.from = base.m;
    ema_pool_run(ntodo, cand_job, &jobs);
    for (int k = 0; k < ntodo; k++) {
        int ci = todo[k];
        if (again[ci].st == EMA_OK && (cand[ci].st != EMA_OK || again[ci].r->cost < cand[ci].r->cost)) {
            again[ci].projected = cand[ci].projected;
            free_run(&cand[ci]);
            cand[ci] = again[ci];
        } else {
            free_run(&again[ci]);
        }
    }

    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++) {
        model_run *mr = &cand[ci];
        if (mr->st != EMA_OK)
            continue;
        /* significance of the per-point improvement on the test repeat */
        double sd = 0, sdd = 0;
        for (int pt = 0; pt < in.npoint; pt++)
            if (s.test_ok[pt]) {
                double dd = base.e_pt[pt] - mr->e_pt[pt];
                sd += dd, sdd += dd * dd;
            }
        double mean = sd / s.ntest, var = s.ntest > 1 ? (sdd - s.ntest * mean * mean) / (s.ntest - 1) : 0;
        double se = sqrt(var > 0 ? var / s.ntest : 0);
        mr->z = se > 0 ? mean / se : (mean > 0 ? 1e3 : 0);
        double X = base.E_test - s.F;
        mr->explained = X > 0 ? (base.E_test - mr->E_test) / X : 0;
        say(&p,
            "diagnose: %-27s held-out %.4g (%.2f x noise), explains %.0f%% of the excess, z %.1f "
            "(train %.4g, cost %.4g, %d free, %d iterations, %ld evaluations)",
            mr->name, mr->E_test, mr->E_test / s.F, 100 * mr->explained, mr->z, mr->E_train,
            mr->r->cost, mr->r->nfree, mr->r->lsq.iterations, mr->r->lsq.n_evals);
    }

    /* the decision */
    double X = base.E_test - s.F;
    double Ec[DIAG_NCANDIDATES], zc[DIAG_NCANDIDATES];
    int okc[DIAG_NCANDIDATES];
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++) {
        okc[ci] = cand[ci].st == EMA_OK;
        Ec[ci] = cand[ci].E_test;
        zc[ci] = cand[ci].z;
    }
    int best = -1;
    const char *why = NULL;
    int verdict = diag_decide(&p, base.E_test, s.F, DIAG_NCANDIDATES, okc, Ec, zc, &best, &why);
    const char *cause = verdict >= 0 ? cand_names[verdict]
                        : verdict == DIAG_NONE ? "none"
                                               : "unexplained";
    say(&p, "diagnose: cause %s", cause);

    ema_json_guard g = {0};
    root = json_object();
    json_object_set_new(root, "specimen", json_string(in.specimen));
    json_object_set_new(root, "cause", json_string(cause));
    json_object_set_new(root, "reason", json_string(why));
    json_t *rule = json_object();
    json_object_set_new(rule, "heldout",
                        json_string("last accepted repeat of every point with >= 2; training = "
                                    "mean of the other repeats"));
    json_object_set_new(rule, "noise_floor", ema_jreal(&g, "F", s.F));
    json_object_set_new(rule, "baseline_excess", ema_jreal(&g, "X", X));
    json_object_set_new(rule, "tau_none", ema_jreal(&g, "tau", p.tau_none));
    json_object_set_new(rule, "min_gain", ema_jreal(&g, "g", p.min_gain));
    json_object_set_new(rule, "z_min", ema_jreal(&g, "z", p.z_min));
    json_object_set_new(rule, "min_gain_noise", ema_jreal(&g, "g", p.min_gain_noise));
    json_object_set_new(rule, "heldout_points", json_integer(s.ntest));
    json_object_set_new(root, "decision", rule);
    json_t *bj = json_object();
    json_object_set_new(bj, "name", json_string("baseline"));
    json_object_set_new(bj, "errors", errors_json(&base, &in, &s, &g));
    json_object_set_new(bj, "refitted_from_candidates", json_integer(base_refits));
    json_object_set_new(bj, "model", mdl_to_json(base.m, &g));
    json_object_set_new(root, "baseline", bj);
    if (best >= 0) {
        json_t *xj = json_object();
        json_object_set_new(xj, "name", json_string(cand_names[best]));
        json_object_set_new(xj, "adopted", json_boolean(strcmp(cause, cand_names[best]) == 0));
        json_object_set_new(xj, "errors", errors_json(&cand[best], &in, &s, &g));
        json_object_set_new(xj, "model", mdl_to_json(cand[best].m, &g));
        json_object_set_new(root, "extended", xj);
        json_object_set_new(root, "gain", gain_json(&base, &cand[best], &in, &g));
    } else {
        json_object_set_new(root, "extended", json_null());
        json_object_set_new(root, "gain", json_null());
    }
    json_t *cj = json_array();
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++) {
        model_run *mr = &cand[ci];
        json_t *o = json_object();
        json_object_set_new(o, "cause", json_string(cand_names[ci]));
        if (mr->st != EMA_OK) {
            json_object_set_new(o, "status", json_string("failed"));
            json_object_set_new(o, "message", json_string(mr->message));
        } else {
            json_object_set_new(o, "status", json_string("ok"));
            json_object_set_new(o, "statistic", json_string("held-out FRF error"));
            json_object_set_new(o, "frf_error_heldout", ema_jreal(&g, "E", mr->E_test));
            json_object_set_new(o, "frf_heldout_over_noise", ema_jreal(&g, "E", mr->E_test / s.F));
            json_object_set_new(o, "excess_error_explained", ema_jreal(&g, "x", mr->explained));
            json_object_set_new(o, "z", ema_jreal(&g, "z", mr->z));
            json_object_set_new(o, "extra_parameters", json_integer(mr->nparam - base.nparam));
            json_object_set_new(o, "errors", errors_json(mr, &in, &s, &g));
            json_object_set_new(o, "gain", gain_json(&base, mr, &in, &g));
        }
        json_array_append_new(cj, o);
    }
    json_object_set_new(root, "candidates", cj);
    json_object_set_new(root, "baseline_failures", failures_json(&in, &s, &base, &p.calib, &g));
    json_object_set_new(root, "patterns", patterns_json(&in, &s, &base, &p.calib, &g));
    if ((st = ema_path_join(path, sizeof path, out_dir, "diagnosis.json", err)) == EMA_OK)
        st = ema_json_write(root, &g, path, err);
out:
    json_decref(root);
    free_run(&base);
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++)
        free_run(&cand[ci]);
    free_split(&s);
    fit_inputs_free(&in);
    return st;
}

static double num(const json_t *o, const char *key)
{
    return json_number_value(json_object_get(o, key));
}

ema_status diag_stage_table(const char *out_dir, char **text, ema_error *err)
{
    char path[EMA_PATH_MAX];
    ema_status st = ema_path_join(path, sizeof path, out_dir, "diagnosis.json", err);
    if (st)
        return st;
    json_t *root = ema_json_read(path, err);
    if (!root)
        return err ? err->code : EMA_EIO;
    size_t cap = 8192, n = 0;
    char *t = malloc(cap);
    if (!t) {
        json_decref(root);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    }
#define ADD(...)                                                                          \
    do {                                                                                  \
        int k_ = snprintf(t + n, cap - n, __VA_ARGS__);                                   \
        if (k_ > 0)                                                                       \
            n = n + (size_t)k_ < cap ? n + (size_t)k_ : cap - 1;                          \
    } while (0)
    json_t *dec = json_object_get(root, "decision");
    ADD("cause: %s  (%s)\n", json_string_value(json_object_get(root, "cause")),
        json_string_value(json_object_get(root, "reason")));
    ADD("noise floor %.4g; baseline held-out error %.4g (%.2f x noise)\n", num(dec, "noise_floor"),
        num(json_object_get(json_object_get(root, "baseline"), "errors"), "frf_error_heldout"),
        num(json_object_get(json_object_get(root, "baseline"), "errors"), "frf_heldout_over_noise"));
    ADD("%-28s %10s %8s %9s %6s %6s\n", "candidate", "held-out", "x noise", "explained", "z",
        "+par");
    json_t *c;
    size_t i;
    json_array_foreach(json_object_get(root, "candidates"), i, c)
    {
        if (strcmp(json_string_value(json_object_get(c, "status")), "ok"))
            ADD("%-28s failed: %s\n", json_string_value(json_object_get(c, "cause")),
                json_string_value(json_object_get(c, "message")));
        else
            ADD("%-28s %10.4g %8.2f %8.0f%% %6.1f %6d\n",
                json_string_value(json_object_get(c, "cause")), num(c, "frf_error_heldout"),
                num(c, "frf_heldout_over_noise"), 100 * num(c, "excess_error_explained"),
                num(c, "z"), (int)json_integer_value(json_object_get(c, "extra_parameters")));
    }
    json_t *x = json_object_get(root, "extended");
    if (json_is_object(x)) {
        json_t *be = json_object_get(json_object_get(root, "baseline"), "errors");
        json_t *xe = json_object_get(x, "errors");
        ADD("\n%-4s %9s | %-24s | %-24s\n", "mode", "f id Hz", "baseline df dz MAC",
            json_string_value(json_object_get(x, "name")));
        json_t *bm = json_object_get(be, "modes"), *xm = json_object_get(xe, "modes");
        for (size_t k = 0; k < json_array_size(bm); k++) {
            json_t *a = json_array_get(bm, k), *b = json_array_get(xm, k);
            ADD("%-4d %9.2f | %6.1f%% %6.1f%% %5.2f   | %6.1f%% %6.1f%% %5.2f\n", (int)k + 1,
                num(a, "frequency_hz"), 100 * num(a, "frequency_error"),
                100 * num(a, "damping_error"), num(a, "mac"), 100 * num(b, "frequency_error"),
                100 * num(b, "damping_error"), num(b, "mac"));
        }
        json_t *gj = json_object_get(root, "gain");
        ADD("gain: held-out FRF error %.1f%% lower; mean |df| %+.2f, mean |dz| %+.1f "
            "percentage points; mean MAC %+.3f\n",
            100 * num(gj, "frf_error_heldout_reduction"),
            -100 * num(gj, "mean_frequency_error_reduction"),
            -100 * num(gj, "mean_damping_error_reduction"), num(gj, "mean_mac_gain"));
    }
#undef ADD
    json_decref(root);
    *text = t;
    return EMA_OK;
}
