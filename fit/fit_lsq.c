/* fit_lsq.c - multistart bounded Levenberg-Marquardt over GSL.
 *
 * Design (algorithms.md section 5): the search variable u_j maps onto the
 * box through ln p_j = ln lo_j + (ln hi_j - ln lo_j) (1 + tanh u_j) / 2, so
 * every trial point is positive and inside the bounds, relative changes are
 * uniform across parameters of different size, and the unconstrained GSL
 * trust-region LM (geodesic-free, More scaling) can be used as is.  The
 * Jacobian is the caller's exact one when given (chain rule through the box
 * map), else GSL's forward differences.  The step solver is Cholesky on
 * J^T J: with thousands of residuals and tens of parameters, forming J^T J
 * once per iteration costs a fraction of the pivoted QR that GSL's default
 * redoes, and the trust region keeps the normal equations well posed.  Starts: the caller's p0 first, then points of
 * a Sobol sequence (Halton above Sobol's 40 dimensions) spread over
 * ln p0 +- ln(start_spread), clipped into the box.  The best end point wins;
 * the number of starts reaching it is reported because several distinct
 * minima of similar cost are an identifiability warning.
 */
#include "fit_lsq.h"

#include <gsl/gsl_blas.h>
#include <gsl/gsl_errno.h>
#include <gsl/gsl_multifit_nlinear.h>
#include <gsl/gsl_qrng.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Residual of a trial point the model cannot evaluate (per entry; residuals
 * are in units of their noise, so this is far above any real misfit). */
static const double PENALTY = 1e4;
/* Starts sit at least this fraction of the box inside it: a start on a
 * bound (a loss factor at its neutral 0) would have zero gradient there. */
static const double START_EDGE = 0.02;

struct fit_lsq {
    int npar, nres;
    fit_lsq_params pp;
    gsl_multifit_nlinear_workspace *ws;
    gsl_qrng *qrng;
    gsl_vector *u0;
    double *p, *lnlo, *lnw, *q;
    int *islog; /* [npar] 1: the box is in ln p, 0: in p (may be zero or negative) */
    double *cost; /* [n_starts] end cost of each start, INFINITY when failed */
    double *u_end; /* [n_starts][npar] where each start's screen ended (tanh-mapped) */
    int *iters;    /* [n_starts] iterations so far */
    int *done;     /* [n_starts] 1 when the start converged or failed */
    int *taken;    /* [n_starts] 1 once the start was picked for polishing */
    double *rbuf; /* [nres]: GSL may hand over strided vectors (Jacobian columns) */
    fit_lsq_jac_fn df;  /* exact Jacobian, or NULL */
    double *jbuf;       /* [nres][npar] when df is set and GSL's J is strided */
    gsl_vector *fx;     /* [nres] f at the point of a fallback Jacobian */
    gsl_vector *fwork;  /* [nres] its workspace */
    /* the current call */
    fit_lsq_fn f;
    void *ctx;
    ema_error *err;
    ema_status fstatus;
    int first_eval;     /* 1 until a start's initial point has been evaluated */
    long n_evals, n_penalised, n_jac;
};

fit_lsq_params fit_lsq_default_params(void)
{
    fit_lsq_params p = {.n_starts = 8,
                        .max_iter = 100,
                        .n_polish = 0,
                        .screen_iter = 10,
                        .xtol = 1e-8,
                        .gtol = 1e-8,
                        .ftol = 1e-10,
                        .start_spread = 3.0,
                        .progress = NULL,
                        .progress_user = NULL};
    return p;
}

static void say(const fit_lsq *w, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

static void say(const fit_lsq *w, const char *fmt, ...)
{
    if (!w->pp.progress)
        return;
    char line[256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    w->pp.progress(line, w->pp.progress_user);
}

/* ln p (or p for a linear parameter) */
static double fwd(const fit_lsq *w, int j, double p)
{
    return w->islog[j] ? log(p) : p;
}

static double back(const fit_lsq *w, int j, double v)
{
    return w->islog[j] ? exp(v) : v;
}

static void u_to_p(const fit_lsq *w, const gsl_vector *u, double *p)
{
    for (int j = 0; j < w->npar; j++)
        p[j] = back(w, j,
                    w->lnlo[j] + w->lnw[j] * 0.5 * (1 + tanh(gsl_vector_get(u, (size_t)j))));
}

static double p_to_u(const fit_lsq *w, int j, double p, double edge)
{
    double t = (fwd(w, j, p) - w->lnlo[j]) / w->lnw[j];
    if (t < edge)
        t = edge;
    if (t > 1 - edge)
        t = 1 - edge;
    return atanh(2 * t - 1);
}

static int gsl_residual(const gsl_vector *u, void *params, gsl_vector *r)
{
    fit_lsq *w = params;
    u_to_p(w, u, w->p);
    w->n_evals++;
    ema_status st = w->f(w->p, w->rbuf, w->ctx, w->err);
    if (st == EMA_OK) {
        for (int i = 0; i < w->nres; i++) {
            gsl_vector_set(r, (size_t)i, w->rbuf[i]);
            if (!isfinite(w->rbuf[i])) {
                st = ema_error_set(w->err, EMA_ENUMERIC, NULL, 0,
                                   "residual %d is not finite", i);
                break;
            }
        }
    }
    if (st != EMA_OK && !w->first_eval) {
        /* a trial point the model cannot evaluate (an eigenvalue iteration
         * that does not converge, say): a large residual makes the trust
         * region reject the step and shrink, instead of ending the start */
        for (int i = 0; i < w->nres; i++)
            gsl_vector_set(r, (size_t)i, PENALTY);
        w->n_penalised++;
        return GSL_SUCCESS;
    }
    w->first_eval = 0;
    if (st != EMA_OK) {
        w->fstatus = st;
        return GSL_EBADFUNC;
    }
    return GSL_SUCCESS;
}

/* GSL's Jacobian dr/du from the caller's dr/dp: column j scaled by
 * dp_j/du_j (the tanh box map, and p itself for a log-scale parameter). */
static int gsl_jacobian(const gsl_vector *u, void *params, gsl_matrix *J)
{
    fit_lsq *w = params;
    u_to_p(w, u, w->p);
    int np = w->npar;
    double *jd = J->tda == (size_t)np ? J->data : w->jbuf;
    w->n_jac++;
    ema_error jerr;
    ema_status st = w->df(w->p, w->rbuf, jd, w->ctx, &jerr);
    for (int i = 0; st == EMA_OK && i < w->nres * np; i++)
        if (!isfinite(jd[i]))
            st = EMA_ENUMERIC;
    if (st != EMA_OK) {
        /* a point f evaluated but df could not (a repeated eigenvalue has
         * no shape derivative): forward differences of f there */
        gsl_multifit_nlinear_fdf fdf = {.f = gsl_residual, .df = NULL, .fvv = NULL,
                                        .n = (size_t)w->nres, .p = (size_t)np, .params = w};
        int gs = gsl_residual(u, w, w->fx);
        if (gs != GSL_SUCCESS)
            return gs;
        return gsl_multifit_nlinear_df(GSL_SQRT_DBL_EPSILON, GSL_MULTIFIT_NLINEAR_FWDIFF, u,
                                       NULL, &fdf, w->fx, J, w->fwork);
    }
    for (int j = 0; j < np; j++) {
        double t = tanh(gsl_vector_get(u, (size_t)j));
        double dpdu = w->lnw[j] * 0.5 * (1 - t * t) * (w->islog[j] ? w->p[j] : 1.0);
        for (int i = 0; i < w->nres; i++)
            jd[(size_t)i * np + j] *= dpdu;
    }
    if (jd == w->jbuf)
        for (int i = 0; i < w->nres; i++)
            for (int j = 0; j < np; j++)
                gsl_matrix_set(J, (size_t)i, (size_t)j, jd[(size_t)i * np + j]);
    return GSL_SUCCESS;
}

void fit_lsq_set_jacobian(fit_lsq *w, fit_lsq_jac_fn df) { w->df = df; }

fit_lsq *fit_lsq_create(int npar, int nres, const fit_lsq_params *pp, ema_error *err)
{
    if (npar < 1 || nres < npar) {
        ema_error_set(err, EMA_EARG, NULL, 0,
                      "least squares needs 1 <= parameters <= residuals (got %d, %d)", npar,
                      nres);
        return NULL;
    }
    gsl_set_error_handler_off();
    fit_lsq *w = calloc(1, sizeof *w);
    if (!w) {
        ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
        return NULL;
    }
    w->npar = npar;
    w->nres = nres;
    w->pp = pp ? *pp : fit_lsq_default_params();
    if (w->pp.n_starts < 1)
        w->pp.n_starts = 1;
    gsl_multifit_nlinear_parameters fp = gsl_multifit_nlinear_default_parameters();
    fp.solver = gsl_multifit_nlinear_solver_cholesky;
    w->ws = gsl_multifit_nlinear_alloc(gsl_multifit_nlinear_trust, &fp, (size_t)nres,
                                       (size_t)npar);
    w->qrng = gsl_qrng_alloc(npar <= 40 ? gsl_qrng_sobol : gsl_qrng_halton, (unsigned)npar);
    w->u0 = gsl_vector_alloc((size_t)npar);
    w->p = malloc((size_t)npar * sizeof *w->p);
    w->lnlo = malloc((size_t)npar * sizeof *w->lnlo);
    w->lnw = malloc((size_t)npar * sizeof *w->lnw);
    w->q = malloc((size_t)npar * sizeof *w->q);
    w->islog = malloc((size_t)npar * sizeof *w->islog);
    w->rbuf = malloc((size_t)nres * sizeof *w->rbuf);
    w->jbuf = malloc((size_t)nres * npar * sizeof *w->jbuf);
    w->fx = gsl_vector_alloc((size_t)nres);
    w->fwork = gsl_vector_alloc((size_t)nres);
    size_t ns = (size_t)w->pp.n_starts;
    w->cost = malloc(ns * sizeof *w->cost);
    w->u_end = malloc(ns * (size_t)npar * sizeof *w->u_end);
    w->iters = malloc(ns * sizeof *w->iters);
    w->done = malloc(ns * sizeof *w->done);
    w->taken = malloc(ns * sizeof *w->taken);
    if (!w->cost || !w->u_end || !w->iters || !w->done || !w->taken || !w->ws || !w->qrng || !w->u0 || !w->p || !w->lnlo || !w->lnw || !w->q || !w->rbuf || !w->islog || !w->jbuf || !w->fx || !w->fwork) {
        fit_lsq_free(w);
        ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for %d x %d least squares",
                      nres, npar);
        return NULL;
    }
    return w;
}

void fit_lsq_free(fit_lsq *w)
{
    if (!w)
        return;
    if (w->ws)
        gsl_multifit_nlinear_free(w->ws);
    if (w->qrng)
        gsl_qrng_free(w->qrng);
    if (w->u0)
        gsl_vector_free(w->u0);
    if (w->fx)
        gsl_vector_free(w->fx);
    if (w->fwork)
        gsl_vector_free(w->fwork);
    free(w->jbuf);
    free(w->p), free(w->lnlo), free(w->lnw), free(w->q), free(w->rbuf), free(w->cost), free(w->islog);
    free(w->u_end), free(w->iters), free(w->done), free(w->taken);
    free(w);
}

/* Run start s from w->u0 for at most n iterations: its cost (INFINITY when
 * it failed), where it ended and its iteration count go into w; the first
 * failure's message into first_err.  Returns GSL's status. */
static int iterate(fit_lsq *w, int s, gsl_multifit_nlinear_fdf *fdf, int n, ema_error *first_err)
{
    w->fstatus = EMA_OK;
    w->first_eval = 1;
    w->cost[s] = INFINITY;
    int info = 0, gs = gsl_multifit_nlinear_init(w->u0, fdf, w->ws);
    if (gs == GSL_SUCCESS)
        gs = gsl_multifit_nlinear_driver((size_t)n, w->pp.xtol, w->pp.gtol, w->pp.ftol, NULL,
                                         NULL, &info, w->ws);
    if (w->fstatus != EMA_OK || (gs != GSL_SUCCESS && gs != GSL_EMAXITER && gs != GSL_ENOPROG)) {
        if (first_err->code == EMA_OK) {
            if (w->fstatus != EMA_OK && w->err)
                *first_err = *w->err;
            else
                ema_error_set(first_err, EMA_ENUMERIC, NULL, 0, "least squares: %s",
                              gsl_strerror(gs));
        }
        return gs == GSL_SUCCESS ? GSL_EBADFUNC : gs;
    }
    gsl_vector *r = gsl_multifit_nlinear_residual(w->ws);
    double cost;
    gsl_blas_ddot(r, r, &cost);
    w->cost[s] = cost;
    w->iters[s] += (int)gsl_multifit_nlinear_niter(w->ws);
    const gsl_vector *u = gsl_multifit_nlinear_position(w->ws);
    for (int j = 0; j < w->npar; j++)
        w->u_end[(size_t)s * w->npar + j] = gsl_vector_get(u, (size_t)j);
    return gs;
}

ema_status fit_lsq_run(fit_lsq *w, fit_lsq_fn f, void *ctx, const double *p0, const double *lo,
                       const double *hi, const int *is_log, double *p, fit_lsq_result *res,
                       ema_error *err)
{
    for (int j = 0; j < w->npar; j++) {
        w->islog[j] = is_log ? is_log[j] != 0 : 1;
        int ok = hi[j] > lo[j] && isfinite(hi[j]) && isfinite(lo[j]) && isfinite(p0[j]);
        if (w->islog[j])
            ok = ok && lo[j] > 0 && p0[j] > 0;
        if (!ok)
            return ema_error_set(err, EMA_EARG, NULL, 0,
                                 "parameter %d: need lo < hi (0 < lo for a log-scale one) and "
                                 "a finite start (lo %g, hi %g, p0 %g)",
                                 j, lo[j], hi[j], p0[j]);
    }
    memset(res, 0, sizeof *res);
    res->cost = INFINITY;
    res->best_start = -1;
    w->f = f;
    w->ctx = ctx;
    w->err = err;
    w->n_evals = 0;
    w->n_penalised = 0;
    w->n_jac = 0;
    for (int j = 0; j < w->npar; j++) {
        w->lnlo[j] = fwd(w, j, lo[j]);
        w->lnw[j] = fwd(w, j, hi[j]) - w->lnlo[j];
    }
    gsl_qrng_init(w->qrng);
    gsl_qrng_get(w->qrng, w->q); /* the first Sobol point is the corner 0: skip it */
    gsl_multifit_nlinear_fdf fdf = {.f = gsl_residual,
                                    .df = w->df ? gsl_jacobian : NULL,
                                    .fvv = NULL,
                                    .n = (size_t)w->nres,
                                    .p = (size_t)w->npar,
                                    .params = w};
    ema_error first_err;
    ema_error_clear(&first_err);
    int ns = w->pp.n_starts;
    int screening = w->pp.n_polish > 0 && w->pp.n_polish < ns && w->pp.screen_iter > 0 &&
                    w->pp.screen_iter < w->pp.max_iter;
    int budget = screening ? w->pp.screen_iter : w->pp.max_iter;
    double spread = log(w->pp.start_spread > 1 ? w->pp.start_spread : 1.0);
    for (int s = 0; s < ns; s++) {
        if (s > 0)
            gsl_qrng_get(w->qrng, w->q);
        for (int j = 0; j < w->npar; j++) {
            /* linear parameters spread over the same fraction of their box as
             * ln(spread) is of a log box decade-wise: a quarter of the box */
            double sp = w->islog[j] ? spread : 0.25 * w->lnw[j];
            double lp = fwd(w, j, p0[j]) + (s > 0 ? sp * (2 * w->q[j] - 1) : 0.0);
            double plo = w->lnlo[j], phi = w->lnlo[j] + w->lnw[j];
            lp = lp < plo ? plo : lp > phi ? phi : lp;
            gsl_vector_set(w->u0, (size_t)j, p_to_u(w, j, back(w, j, lp), START_EDGE));
        }
        w->iters[s] = 0;
        w->taken[s] = 0;
        res->n_starts++;
        int gs = iterate(w, s, &fdf, budget, &first_err);
        w->done[s] = w->cost[s] == INFINITY || !screening || gs != GSL_EMAXITER;
        if (w->cost[s] == INFINITY)
            say(w, "start %d/%d failed", s + 1, ns);
        else if (!w->done[s])
            say(w, "start %d/%d: cost %.6g after %d iterations (screen)", s + 1, ns, w->cost[s],
                w->iters[s]);
        else
            say(w, "start %d/%d: cost %.6g after %d iterations", s + 1, ns, w->cost[s],
                w->iters[s]);
    }
    /* the n_polish lowest costs go on (a converged one is already final) */
    for (int k = 0; k < (screening ? w->pp.n_polish : ns); k++) {
        int s = -1;
        for (int t = 0; t < ns; t++)
            if (w->cost[t] < INFINITY && !w->taken[t] && (s < 0 || w->cost[t] < w->cost[s]))
                s = t;
        if (s < 0)
            break;
        res->n_polished++;
        w->taken[s] = 1;
        if (!w->done[s]) {
            for (int j = 0; j < w->npar; j++)
                gsl_vector_set(w->u0, (size_t)j, w->u_end[(size_t)s * w->npar + j]);
            iterate(w, s, &fdf, w->pp.max_iter - w->iters[s], &first_err);
            if (w->cost[s] == INFINITY)
                say(w, "start %d/%d failed", s + 1, ns);
            else
                say(w, "start %d/%d: cost %.6g after %d iterations", s + 1, ns, w->cost[s],
                    w->iters[s]);
        }
        if (w->cost[s] < res->cost) {
            res->cost = w->cost[s];
            res->best_start = s;
            res->iterations = w->iters[s];
            for (int j = 0; j < w->npar; j++)
                gsl_vector_set(w->u0, (size_t)j, w->u_end[(size_t)s * w->npar + j]);
            u_to_p(w, w->u0, p);
        }
    }
    for (int s = 0; s < ns; s++)
        res->n_failed += w->cost[s] == INFINITY;
    if (res->best_start >= 0)
        say(w, "best: start %d/%d, cost %.6g (%d of %d starts run to the end)",
            res->best_start + 1, ns, res->cost, res->n_polished, ns);
    res->n_evals = w->n_evals;
    res->n_penalised = w->n_penalised;
    res->n_jac = w->n_jac;
    if (res->best_start < 0) {
        if (err)
            *err = first_err;
        return first_err.code ? first_err.code : EMA_ENUMERIC;
    }
    ema_error_clear(err);
    for (int s = 0; s < w->pp.n_starts; s++)
        /* residuals are in units of their noise, so 1e-14 is an absolute zero */
        res->n_at_best += fabs(w->cost[s] - res->cost) <= 1e-6 * res->cost + 1e-14;
    for (int j = 0; j < w->npar && j < 64; j++) {
        double t = (fwd(w, j, p[j]) - w->lnlo[j]) / w->lnw[j];
        res->at_bound[j] = t < 1e-4 || t > 1 - 1e-4;
    }
    return EMA_OK;
}

ema_status fit_lsq_jacobian_log(int npar, int nres, fit_lsq_fn f, void *ctx, const double *p,
                                const int *is_log, double *J, double *r, ema_error *err)
{
    double *pp = malloc((size_t)npar * sizeof *pp);
    double *rp = malloc((size_t)nres * sizeof *rp), *rm = malloc((size_t)nres * sizeof *rm);
    ema_status st = EMA_OK;
    if (!pp || !rp || !rm) {
        st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for the Jacobian");
        goto out;
    }
    memcpy(pp, p, (size_t)npar * sizeof *pp);
    if ((st = f(p, r, ctx, err)) != EMA_OK)
        goto out;
    for (int j = 0; j < npar; j++) {
        /* central differences: step ~ eps^(1/3) in ln p */
        int lg = is_log ? is_log[j] != 0 : 1;
        double th = lg ? log(p[j]) : p[j], h = 6e-6 * fmax(lg ? 1.0 : 1e-3, fabs(th));
        pp[j] = lg ? exp(th + h) : th + h;
        if ((st = f(pp, rp, ctx, err)) != EMA_OK)
            goto out;
        pp[j] = lg ? exp(th - h) : th - h;
        if ((st = f(pp, rm, ctx, err)) != EMA_OK)
            goto out;
        pp[j] = p[j];
        for (int i = 0; i < nres; i++)
            J[(size_t)i * npar + j] = (rp[i] - rm[i]) / (2 * h);
    }
out:
    free(pp), free(rp), free(rm);
    return st;
}
