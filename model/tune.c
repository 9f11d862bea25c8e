/* tune.c - least-squares tuning of the spider's stiffnesses and dampers to
 * target modes.
 *
 * Design.  Unknowns are theta = ln p for the 16 joint/contact stiffnesses
 * and dampers (four leg pairs) and the pitch inertia.  The residual
 * stacks, for the nmode lowest symmetric modes, (f - f_t)/(sigma_f f_t)
 * and (zeta - zeta_t)/(sigma_zeta zeta_t), and one prior term
 * (theta - theta_0)/sigma_prior per unknown, which keeps the solution near
 * the physical guesses where the ten targets leave directions free.
 * gsl_multifit_nlinear (trust region, Levenberg-Marquardt, finite-difference
 * Jacobian) minimises it.  Only symmetric modes count because equal input
 * (the modal test Table 2 comes from) cannot excite the others.
 */
#include <gsl/gsl_blas.h>
#include <gsl/gsl_multifit_nlinear.h>
#include <gsl/gsl_vector.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model_impl.h"
#include "tune.h"

enum { NUNK = 4 * MDL_NPAIR + 1 };

/* Length that weighs roll against leg bounce when classifying modes. */
static const double roll_arm_m = 0.02;
/* Below this share of antisymmetric motion a mode counts as symmetric. */
static const double symmetric_share = 0.5;

void mdl_tune_default_params(mdl_tune_params *tp)
{
    static const double f[5] = {31.83, 36.79, 70.12, 109.51, 137.17};
    static const double z[5] = {0.228, 0.070, 0.229, 0.090, 0.116};
    memset(tp, 0, sizeof *tp);
    tp->nmode = 5;
    memcpy(tp->f_hz, f, sizeof f);
    memcpy(tp->zeta, z, sizeof z);
    tp->sigma_f = 0.005;
    tp->sigma_zeta = 0.05;
    tp->sigma_prior = 1.0;
    tp->max_iter = 200;
}

void mdl_spider_guess_params(mdl_spider_params *p)
{
    mdl_spider_default_params(p);
    /* legs of ~0.085 g bouncing near 100 Hz need ~35 N/m in all; the body
     * of 2.4 g on eight such legs in series bounces near 30 Hz; damping
     * ratios of 0.1-0.2 need ~0.01 N s/m per element */
    for (int i = 0; i < MDL_NPAIR; i++) {
        p->k_leg[i] = 20.0;
        p->k_ground[i] = 15.0;
        p->c_leg[i] = 0.01;
        p->c_ground[i] = 0.01;
    }
    p->i_pitch = 1.0e-7;
}

int mdl_symmetric_modes(mdl_model *m, int max, double *f_hz, double *zeta, ema_error *err)
{
    int n = mdl_ndof(m), nm = 0, found = 0;
    mdl_mode modes[64];
    double complex shape[64 * 64];
    if (n > 64) {
        ema_error_set(err, EMA_EARG, NULL, 0, "model too large to classify modes");
        return -1;
    }
    if (mdl_modes(m, &nm, modes, shape, NULL, err))
        return -1;
    int roll = mdl_dof_find(m, "body_roll");
    int legdof[MDL_NLEG];
    for (int l = 0; l < MDL_NLEG; l++) {
        char name[MDL_NAME_MAX];
        snprintf(name, sizeof name, "leg_%s", mdl_leg_names[l]);
        legdof[l] = mdl_dof_find(m, name);
        if (legdof[l] < 0) {
            ema_error_set(err, EMA_EARG, NULL, 0, "not a spider model: no DOF %s", name);
            return -1;
        }
    }
    for (int r = 0; r < nm && found < max; r++) {
        const double complex *s = shape + (size_t)r * n;
        double anti = 0, tot = 0;
        for (int l = 0; l < MDL_NLEG / 2; l++) {
            double complex a = s[legdof[l]], b = s[legdof[MDL_NLEG - 1 - l]];
            anti += cabs(a - b) * cabs(a - b) / 2;
            tot += (cabs(a) * cabs(a) + cabs(b) * cabs(b));
        }
        if (roll >= 0) {
            double rr = cabs(s[roll]) * roll_arm_m;
            anti += rr * rr;
            tot += rr * rr;
        }
        if (tot > 0 && anti / tot < symmetric_share) {
            f_hz[found] = modes[r].f_hz;
            zeta[found] = modes[r].zeta;
            found++;
        }
    }
    return found;
}

typedef struct {
    mdl_spider_params base;
    const mdl_tune_params *tp;
    double theta0[NUNK];
    mdl_model *m;
    int idx[NUNK]; /* model parameter index of each unknown */
} tune_ctx;

static int residual(const gsl_vector *x, void *data, gsl_vector *f)
{
    tune_ctx *c = data;
    const mdl_tune_params *tp = c->tp;
    ema_error e;
    for (int i = 0; i < NUNK; i++)
        if (mdl_param_set(c->m, c->idx[i], exp(gsl_vector_get(x, i)), &e))
            return GSL_EDOM;
    double fh[MDL_TUNE_MAXMODE], z[MDL_TUNE_MAXMODE];
    int got = mdl_symmetric_modes(c->m, tp->nmode, fh, z, &e);
    if (got < 0)
        return GSL_EDOM;
    for (int r = 0; r < tp->nmode; r++) {
        /* a missing mode is charged as if it sat at twice the target */
        double fr = r < got ? fh[r] : 2 * tp->f_hz[r];
        double zr = r < got ? z[r] : 2 * tp->zeta[r];
        gsl_vector_set(f, 2 * r, (fr - tp->f_hz[r]) / (tp->sigma_f * tp->f_hz[r]));
        gsl_vector_set(f, 2 * r + 1, (zr - tp->zeta[r]) / (tp->sigma_zeta * tp->zeta[r]));
    }
    for (int i = 0; i < NUNK; i++)
        gsl_vector_set(f, 2 * tp->nmode + i,
                       (gsl_vector_get(x, i) - c->theta0[i]) / tp->sigma_prior);
    return GSL_SUCCESS;
}

ema_status mdl_spider_tune(mdl_spider_params *p, const mdl_tune_params *tp,
                           mdl_tune_report *rep, ema_error *err)
{
    if (tp->nmode < 1 || tp->nmode > MDL_TUNE_MAXMODE || !(tp->sigma_f > 0) ||
        !(tp->sigma_zeta > 0) || !(tp->sigma_prior > 0))
        return ema_error_set(err, EMA_EARG, NULL, 0, "bad tuning settings");
    mdl_spider_options o;
    mdl_spider_default_options(&o);
    tune_ctx c;
    memset(&c, 0, sizeof c);
    c.base = *p;
    c.tp = tp;
    ema_status cst = mdl_spider_create(p, &o, &c.m, err);
    if (cst != EMA_OK)
        return cst;
    /* the unknowns by role: joint and contact stiffness and damping per
     * pair, then the pitch inertia */
    static const mdl_part_role part[4] = {MDL_ROLE_JOINT, MDL_ROLE_JOINT, MDL_ROLE_GROUND,
                                          MDL_ROLE_GROUND};
    static const mdl_quantity quantity[4] = {MDL_Q_STIFFNESS, MDL_Q_DAMPING, MDL_Q_STIFFNESS,
                                             MDL_Q_DAMPING};
    for (int g = 0; g < 4; g++)
        for (int q = 0; q < MDL_NPAIR; q++) {
            mdl_role r = mdl_role_make(part[g], quantity[g], MDL_DOF_BOUNCE, q, -1);
            c.idx[g * MDL_NPAIR + q] = mdl_param_find_role(c.m, &r);
        }
    mdl_role rip = mdl_role_make(MDL_ROLE_BODY, MDL_Q_INERTIA, MDL_DOF_PITCH, -1, -1);
    c.idx[NUNK - 1] = mdl_param_find_role(c.m, &rip);
    for (int i = 0; i < NUNK; i++)
        if (c.idx[i] < 0) {
            mdl_free(c.m);
            return ema_error_set(err, EMA_EARG, NULL, 0,
                                 "tuning: the baseline spider lacks unknown %d", i);
        }
    size_t nres = (size_t)(2 * tp->nmode + NUNK);
    gsl_multifit_nlinear_parameters fp = gsl_multifit_nlinear_default_parameters();
    gsl_multifit_nlinear_workspace *w =
        gsl_multifit_nlinear_alloc(gsl_multifit_nlinear_trust, &fp, nres, NUNK);
    gsl_vector *x = gsl_vector_alloc(NUNK);
    if (!w || !x) {
        gsl_multifit_nlinear_free(w);
        gsl_vector_free(x);
        mdl_free(c.m);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    }
    for (int i = 0; i < NUNK; i++) {
        c.theta0[i] = log(mdl_param_get(c.m, c.idx[i]));
        gsl_vector_set(x, i, c.theta0[i]);
    }
    gsl_multifit_nlinear_fdf fdf;
    memset(&fdf, 0, sizeof fdf);
    fdf.f = residual;
    fdf.n = nres;
    fdf.p = NUNK;
    fdf.params = &c;
    gsl_error_handler_t *old = gsl_set_error_handler_off();
    ema_status st = EMA_OK;
    int info = 0;
    if (gsl_multifit_nlinear_init(x, &fdf, w) != GSL_SUCCESS) {
        st = ema_error_set(err, EMA_ENUMERIC, NULL, 0, "the starting point has no modes");
        goto done;
    }
    double chi;
    gsl_blas_ddot(gsl_multifit_nlinear_residual(w), gsl_multifit_nlinear_residual(w), &chi);
    rep->cost_start = 0.5 * chi;
    int gs = gsl_multifit_nlinear_driver((size_t)tp->max_iter, 1e-10, 1e-10, 1e-10, NULL, NULL,
                                         &info, w);
    if (gs != GSL_SUCCESS && gs != GSL_EMAXITER) {
        st = ema_error_set(err, EMA_ENUMERIC, NULL, 0, "tuning failed: %s", gsl_strerror(gs));
        goto done;
    }
    gsl_blas_ddot(gsl_multifit_nlinear_residual(w), gsl_multifit_nlinear_residual(w), &chi);
    rep->cost_end = 0.5 * chi;
    rep->iterations = (int)gsl_multifit_nlinear_niter(w);
    const gsl_vector *xs = gsl_multifit_nlinear_position(w);
    for (int i = 0; i < NUNK; i++)
        mdl_param_set(c.m, c.idx[i], exp(gsl_vector_get(xs, i)), NULL);
    for (int q = 0; q < MDL_NPAIR; q++) {
        p->k_leg[q] = mdl_param_get(c.m, c.idx[q]);
        p->c_leg[q] = mdl_param_get(c.m, c.idx[MDL_NPAIR + q]);
        p->k_ground[q] = mdl_param_get(c.m, c.idx[2 * MDL_NPAIR + q]);
        p->c_ground[q] = mdl_param_get(c.m, c.idx[3 * MDL_NPAIR + q]);
    }
    p->i_pitch = mdl_param_get(c.m, c.idx[NUNK - 1]);
    rep->nmode = mdl_symmetric_modes(c.m, tp->nmode, rep->f_hz, rep->zeta, err);
    if (rep->nmode < 0)
        st = err ? err->code : EMA_ENUMERIC;
done:
    gsl_set_error_handler(old);
    gsl_multifit_nlinear_free(w);
    gsl_vector_free(x);
    mdl_free(c.m);
    return st;
}
