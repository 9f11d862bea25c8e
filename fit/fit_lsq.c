/* fit_lsq.c - multistart bounded Levenberg-Marquardt over GSL.
 *
 * Design (docs/algorithms.md section 5): the search variable u_j maps onto the
 * box through ln p_j = ln lo_j + (ln hi_j - ln lo_j) (1 + tanh u_j) / 2, so
 * every trial point is positive and inside the bounds, relative changes are
 * uniform across parameters of different size, and the unconstrained GSL
 * trust-region LM (geodesic-free; More's or, on request, Levenberg's scaling) can be used as is.  The
 * Jacobian is the caller's exact one when given (chain rule through the box
 * map), else GSL's forward differences.  The step solver is Cholesky on
 * J^T J: with thousands of residuals and tens of parameters, forming J^T J
 * once per iteration costs a fraction of the pivoted QR that GSL's default
 * redoes, and the trust region keeps the normal equations well posed.  Starts: the caller's p0 first, then points of
 * a Sobol sequence (Halton above Sobol's 40 dimensions) spread over
 * ln p0 +- ln(start_spread), clipped into the box.  The best end point wins;
 * the number of starts reaching it is reported because several distinct
 * minima of similar cost are an identifiability warning.
 *
 * Starts are independent, so they run on the thread pool (common/ema_pool)
 * when the caller can copy its residual context (fit_lsq_set_parallel):
 * each concurrent start has a slot (its own GSL workspace, buffers and
 * context copy), start points are drawn before any start runs, each start
 * writes only its own row of results, and every choice between starts
 * (which go on past the screen, which is best) is made afterwards in start
 * order; so the result is the same, bit for bit, for any number of threads.
 */
#include "fit_lsq.h"

#include "ema_pool.h"

#include <gsl/gsl_blas.h>
#include <gsl/gsl_errno.h>
#include <gsl/gsl_multifit_nlinear.h>
#include <gsl/gsl_qrng.h>
#include <pthread.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Residual of a trial point the model cannot evaluate (per entry; residuals
 * are in units of their noise, so this is far above any real misfit). */
static const double PENALTY = 1e4;
/* Starts sit at least this fraction of the box inside it: a start on a
 * bound (a loss factor at its neutral 0) would have zero gradient there;
 * close to it, since a physical box is wide and its edge far from typical
 * values (a fractional coefficient box of 0..95 N s^a/m starts at 0.4). */
static const double START_EDGE = 0.004;

/* What one concurrently running start owns. */
typedef struct {
    fit_lsq *w;
    void *ctx;           /* the caller's context (slot 0) or a copy of it */
    gsl_multifit_nlinear_workspace *ws;
    gsl_vector *u0, *fx, *fwork;
    double *p, *rbuf, *jbuf, *dpdu;
    ema_error err;
    ema_status fstatus;
    int first_eval;      /* 1 until a start's initial point has been evaluated */
    int busy;
    long n_evals, n_penalised, n_jac;
} lsq_slot;

struct fit_lsq {
    int npar, nres;
    fit_lsq_params pp;
    gsl_qrng *qrng;
    double *lnlo, *lnw, *q;
    int *islog;   /* [npar] 1: the box is in ln p, 0: in p (may be zero or negative) */
    double *cost; /* [n_starts] end cost of each start, INFINITY when failed */
    double *u_start; /* [n_starts][npar] where each start begins (tanh-mapped) */
    double *u_end; /* [n_starts][npar] where each start's last phase ended */
    int *iters;    /* [n_starts] iterations so far */
    int *done;     /* [n_starts] 1 when the start converged or failed */
    int *gstat;    /* [n_starts] GSL status of its last phase */
    ema_error *serr; /* [n_starts] why a start failed */
    long *s_count;   /* [n_starts][3] evaluations, penalised points, Jacobians of each start */
    int nslot, slot_cap;
    lsq_slot *slot;  /* [slot_cap]; slot 0 uses the caller's context */
    pthread_mutex_t lock;
    pthread_cond_t freed;
    fit_lsq_jac_fn df;
    fit_lsq_clone_fn clone;
    fit_lsq_unclone_fn unclone;
    /* the current call */
    fit_lsq_fn f;
    void *ctx;
    /* the current phase: starts list[k] run budget[s] more iterations from
     * u_start (first phase) or u_end */
    const int *list;
    int from_end, budget;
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
                        .unit_scaling = 0,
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
    lsq_slot *sl = params;
    fit_lsq *w = sl->w;
    u_to_p(w, u, sl->p);
    sl->n_evals++;
    ema_status st = w->f(sl->p, sl->rbuf, sl->ctx, &sl->err);
    if (st == EMA_OK) {
        for (int i = 0; i < w->nres; i++) {
            gsl_vector_set(r, (size_t)i, sl->rbuf[i]);
            if (!isfinite(sl->rbuf[i])) {
                st = ema_error_set(&sl->err, EMA_ENUMERIC, NULL, 0,
                                   "residual %d is not finite", i);
                break;
            }
        }
    }
    if (st != EMA_OK && !sl->first_eval) {
        /* a trial point the model cannot evaluate (an eigenvalue iteration
         * that does not converge, say): a large residual makes the trust
         * region reject the step and shrink, instead of ending the start */
        for (int i = 0; i < w->nres; i++)
            gsl_vector_set(r, (size_t)i, PENALTY);
        sl->n_penalised++;
        return GSL_SUCCESS;
    }
    sl->first_eval = 0;
    if (st != EMA_OK) {
        sl->fstatus = st;
        return GSL_EBADFUNC;
    }
    return GSL_SUCCESS;
}

/* GSL's Jacobian dr/du from the caller's dr/dp: column j scaled by
 * dp_j/du_j (the tanh box map, and p itself for a log-scale parameter). */
static int gsl_jacobian(const gsl_vector *u, void *params, gsl_matrix *J)
{
    lsq_slot *sl = params;
    fit_lsq *w = sl->w;
    u_to_p(w, u, sl->p);
    int np = w->npar;
    double *jd = J->tda == (size_t)np ? J->data : sl->jbuf;
    sl->n_jac++;
    for (int j = 0; j < np; j++) {
        double t = tanh(gsl_vector_get(u, (size_t)j));
        sl->dpdu[j] = w->lnw[j] * 0.5 * (1 - t * t) * (w->islog[j] ? sl->p[j] : 1.0);
    }
    /* the columns scaled by dp_j/du_j and checked as df writes them */
    ema_error jerr;
    ema_status st = w->df(sl->p, sl->dpdu, sl->rbuf, jd, sl->ctx, &jerr);
    if (st != EMA_OK) {
        /* a point f evaluated but df could not (a repeated eigenvalue has
         * no shape derivative): forward differences of f there */
        gsl_multifit_nlinear_fdf fdf = {.f = gsl_residual, .df = NULL, .fvv = NULL,
                                        .n = (size_t)w->nres, .p = (size_t)np, .params = sl};
        int gs = gsl_residual(u, sl, sl->fx);
        if (gs != GSL_SUCCESS)
            return gs;
        return gsl_multifit_nlinear_df(GSL_SQRT_DBL_EPSILON, GSL_MULTIFIT_NLINEAR_FWDIFF, u,
                                       NULL, &fdf, sl->fx, J, sl->fwork);
    }
    if (jd == sl->jbuf)
        for (int i = 0; i < w->nres; i++)
            for (int j = 0; j < np; j++)
                gsl_matrix_set(J, (size_t)i, (size_t)j, jd[(size_t)i * np + j]);
    return GSL_SUCCESS;
}

void fit_lsq_set_jacobian(fit_lsq *w, fit_lsq_jac_fn df) { w->df = df; }

void fit_lsq_set_parallel(fit_lsq *w, fit_lsq_clone_fn clone, fit_lsq_unclone_fn unclone)
{
    w->clone = clone;
    w->unclone = unclone;
}

static void slot_clear(fit_lsq *w, lsq_slot *sl, int own_ctx)
{
    if (sl->ws)
        gsl_multifit_nlinear_free(sl->ws);
    if (sl->u0)
        gsl_vector_free(sl->u0);
    if (sl->fx)
        gsl_vector_free(sl->fx);
    if (sl->fwork)
        gsl_vector_free(sl->fwork);
    free(sl->p), free(sl->rbuf), free(sl->jbuf), free(sl->dpdu);
    if (own_ctx && sl->ctx && w->unclone)
        w->unclone(sl->ctx);
    memset(sl, 0, sizeof *sl);
}

static int slot_init(fit_lsq *w, lsq_slot *sl)
{
    size_t n = (size_t)w->nres, p = (size_t)w->npar;
    gsl_multifit_nlinear_parameters fp = gsl_multifit_nlinear_default_parameters();
    fp.solver = gsl_multifit_nlinear_solver_cholesky;
    if (w->pp.unit_scaling)
        fp.scale = gsl_multifit_nlinear_scale_levenberg;
    sl->w = w;
    sl->ws = gsl_multifit_nlinear_alloc(gsl_multifit_nlinear_trust, &fp, n, p);
    sl->u0 = gsl_vector_alloc(p);
    sl->fx = gsl_vector_alloc(n);
    sl->fwork = gsl_vector_alloc(n);
    sl->p = malloc(p * sizeof *sl->p);
    sl->rbuf = malloc(n * sizeof *sl->rbuf);
    sl->jbuf = malloc(n * p * sizeof *sl->jbuf);
    sl->dpdu = malloc(p * sizeof *sl->dpdu);
    return sl->ws && sl->u0 && sl->fx && sl->fwork && sl->p && sl->rbuf && sl->jbuf && sl->dpdu;
}

/* GSL's handler is process-wide: switched off once, not by every (possibly
 * concurrent) workspace */
static pthread_once_t gsl_quiet_once = PTHREAD_ONCE_INIT;
static void gsl_quiet(void) { gsl_set_error_handler_off(); }

static fit_lsq *lsq_new(int npar, int nres, const fit_lsq_params *pp, ema_error *err)
{
    if (npar < 1 || nres < npar) {
        ema_error_set(err, EMA_EARG, NULL, 0,
                      "least squares needs 1 <= parameters <= residuals (got %d, %d)", npar,
                      nres);
        return NULL;
    }
    pthread_once(&gsl_quiet_once, gsl_quiet);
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
    pthread_mutex_init(&w->lock, NULL);
    pthread_cond_init(&w->freed, NULL);
    size_t ns = (size_t)w->pp.n_starts;
    w->slot_cap = 1;
    w->slot = calloc(1, sizeof *w->slot);
    w->qrng = gsl_qrng_alloc(npar <= 40 ? gsl_qrng_sobol : gsl_qrng_halton, (unsigned)npar);
    w->lnlo = malloc((size_t)npar * sizeof *w->lnlo);
    w->lnw = malloc((size_t)npar * sizeof *w->lnw);
    w->q = malloc((size_t)npar * sizeof *w->q);
    w->islog = malloc((size_t)npar * sizeof *w->islog);
    w->cost = malloc(ns * sizeof *w->cost);
    w->u_start = malloc(ns * (size_t)npar * sizeof *w->u_start);
    w->u_end = malloc(ns * (size_t)npar * sizeof *w->u_end);
    w->iters = malloc(ns * sizeof *w->iters);
    w->done = malloc(ns * sizeof *w->done);
    w->gstat = malloc(ns * sizeof *w->gstat);
    w->serr = malloc(ns * sizeof *w->serr);
    w->s_count = malloc(ns * 3 * sizeof *w->s_count);
    int ok = w->slot && w->qrng && w->lnlo && w->lnw && w->q && w->islog && w->cost &&
             w->u_start && w->u_end && w->iters && w->done && w->gstat && w->serr && w->s_count;
    if (ok) {
        w->nslot = 1;
        ok = slot_init(w, &w->slot[0]);
    }
    if (!ok) {
        fit_lsq_free(w);
        ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for %d x %d least squares",
                      nres, npar);
        return NULL;
    }
    return w;
}

/* The one constructor shape: status returned, object through out (NULL on
 * failure), the reason in err. */
ema_status fit_lsq_create(int npar, int nres, const fit_lsq_params *pp, fit_lsq **out,
                          ema_error *err)
{
    ema_error local, *e = ema_error_use(err, &local);
    *out = lsq_new(npar, nres, pp, e);
    return ema_created(*out, e);
}

void fit_lsq_free(fit_lsq *w)
{
    if (!w)
        return;
    for (int k = 0; k < w->nslot; k++)
        slot_clear(w, &w->slot[k], k > 0);
    free(w->slot);
    if (w->qrng)
        gsl_qrng_free(w->qrng);
    free(w->lnlo), free(w->lnw), free(w->q), free(w->islog), free(w->cost), free(w->u_start);
    free(w->u_end), free(w->iters), free(w->done), free(w->gstat), free(w->serr), free(w->s_count);
    pthread_mutex_destroy(&w->lock);
    pthread_cond_destroy(&w->freed);
    free(w);
}

/* Slots for n concurrent starts (at most the pool's width; copies of the
 * caller's context, made now, before any start runs, for slots past the
 * first).  Fewer when a copy cannot be made: the starts then share them. */
static void slots_for(fit_lsq *w, int n)
{
    int want = ema_pool_width();
    if (want > n)
        want = n;
    if (!w->clone)
        want = 1;
    /* the caller's context may have changed since the copies were made */
    for (int k = 1; k < w->nslot; k++)
        slot_clear(w, &w->slot[k], 1);
    w->nslot = 1;
    w->slot[0].ctx = w->ctx;
    if (want > w->slot_cap) {
        lsq_slot *ns = realloc(w->slot, (size_t)want * sizeof *ns);
        if (!ns)
            return;
        memset(ns + w->slot_cap, 0, (size_t)(want - w->slot_cap) * sizeof *ns);
        w->slot = ns;
        w->slot_cap = want;
    }
    while (w->nslot < want) {
        lsq_slot *sl = &w->slot[w->nslot];
        ema_error cerr;
        if (!slot_init(w, sl) || !(sl->ctx = w->clone(w->ctx, &cerr))) {
            slot_clear(w, sl, 0);
            break;
        }
        w->nslot++;
    }
}

static lsq_slot *slot_take(fit_lsq *w)
{
    pthread_mutex_lock(&w->lock);
    lsq_slot *sl = NULL;
    for (;;) {
        for (int k = 0; k < w->nslot && !sl; k++)
            if (!w->slot[k].busy)
                sl = &w->slot[k];
        if (sl)
            break;
        /* fewer slots than threads (a context copy failed): wait for one */
        pthread_cond_wait(&w->freed, &w->lock);
    }
    sl->busy = 1;
    pthread_mutex_unlock(&w->lock);
    return sl;
}

static void slot_give(fit_lsq *w, lsq_slot *sl)
{
    pthread_mutex_lock(&w->lock);
    sl->busy = 0;
    pthread_cond_signal(&w->freed);
    pthread_mutex_unlock(&w->lock);
}

/* Run start s on slot sl for at most n iterations from sl->u0: its cost
 * (INFINITY when it failed), where it ended, its iteration count, GSL's
 * status and its failure message go into row s. */
static void iterate(fit_lsq *w, lsq_slot *sl, int s, int n)
{
    sl->fstatus = EMA_OK;
    sl->first_eval = 1;
    ema_error_clear(&sl->err);
    w->cost[s] = INFINITY;
    gsl_multifit_nlinear_fdf fdf = {.f = gsl_residual,
                                    .df = w->df ? gsl_jacobian : NULL,
                                    .fvv = NULL,
                                    .n = (size_t)w->nres,
                                    .p = (size_t)w->npar,
                                    .params = sl};
    int info = 0, gs = gsl_multifit_nlinear_init(sl->u0, &fdf, sl->ws);
    if (gs == GSL_SUCCESS)
        gs = gsl_multifit_nlinear_driver((size_t)n, w->pp.xtol, w->pp.gtol, w->pp.ftol, NULL,
                                         NULL, &info, sl->ws);
    if (sl->fstatus != EMA_OK || (gs != GSL_SUCCESS && gs != GSL_EMAXITER && gs != GSL_ENOPROG)) {
        if (w->serr[s].code == EMA_OK) {
            if (sl->fstatus != EMA_OK)
                w->serr[s] = sl->err;
            else
                ema_error_set(&w->serr[s], EMA_ENUMERIC, NULL, 0, "least squares: %s",
                              gsl_strerror(gs));
        }
        w->gstat[s] = gs == GSL_SUCCESS ? GSL_EBADFUNC : gs;
        return;
    }
    gsl_vector *r = gsl_multifit_nlinear_residual(sl->ws);
    double cost;
    gsl_blas_ddot(r, r, &cost);
    w->cost[s] = cost;
    w->iters[s] += (int)gsl_multifit_nlinear_niter(sl->ws);
    const gsl_vector *u = gsl_multifit_nlinear_position(sl->ws);
    for (int j = 0; j < w->npar; j++)
        w->u_end[(size_t)s * w->npar + j] = gsl_vector_get(u, (size_t)j);
    w->gstat[s] = gs;
}

static void phase_task(int k, void *user)
{
    fit_lsq *w = user;
    int s = w->list[k];
    lsq_slot *sl = slot_take(w);
    const double *u = (w->from_end ? w->u_end : w->u_start) + (size_t)s * w->npar;
    for (int j = 0; j < w->npar; j++)
        gsl_vector_set(sl->u0, (size_t)j, u[j]);
    long e0 = sl->n_evals, p0 = sl->n_penalised, j0 = sl->n_jac;
    iterate(w, sl, s, w->from_end ? w->pp.max_iter - w->iters[s] : w->budget);
    w->s_count[3 * s] += sl->n_evals - e0;
    w->s_count[3 * s + 1] += sl->n_penalised - p0;
    w->s_count[3 * s + 2] += sl->n_jac - j0;
    slot_give(w, sl);
}

/* Starts list[n] on the pool. */
static void run_phase(fit_lsq *w, const int *list, int n, int from_end)
{
    w->list = list;
    w->from_end = from_end;
    slots_for(w, n);
    ema_pool_run(n, phase_task, w);
}

/* The starts: p0 itself, then Sobol points spread around it, each inside its
 * box; list[s] = s for the first phase. */
static void draw_starts(fit_lsq *w, const double *p0, int ns, int *list)
{
    double spread = log(w->pp.start_spread > 1 ? w->pp.start_spread : 1.0);
    gsl_qrng_init(w->qrng);
    gsl_qrng_get(w->qrng, w->q); /* the first Sobol point is the corner 0: skip it */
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
            w->u_start[(size_t)s * w->npar + j] = p_to_u(w, j, back(w, j, lp), START_EDGE);
        }
        w->iters[s] = 0;
        w->s_count[3 * s] = w->s_count[3 * s + 1] = w->s_count[3 * s + 2] = 0;
        ema_error_clear(&w->serr[s]);
        list[s] = s;
    }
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
    for (int j = 0; j < w->npar; j++) {
        w->lnlo[j] = fwd(w, j, lo[j]);
        w->lnw[j] = fwd(w, j, hi[j]) - w->lnlo[j];
    }
    int ns = w->pp.n_starts;
    int screening = w->pp.n_polish > 0 && w->pp.n_polish < ns && w->pp.screen_iter > 0 &&
                    w->pp.screen_iter < w->pp.max_iter;
    w->budget = screening ? w->pp.screen_iter : w->pp.max_iter;
    int list[ns > 0 ? ns : 1];
    draw_starts(w, p0, ns, list);
    long evals = 0, pen = 0, jac = 0;
    run_phase(w, list, ns, 0);
    for (int s = 0; s < ns; s++) {
        res->n_starts++;
        w->done[s] = w->cost[s] == INFINITY || !screening || w->gstat[s] != GSL_EMAXITER;
        if (w->cost[s] == INFINITY)
            say(w, "start %d/%d failed", s + 1, ns);
        else if (!w->done[s])
            say(w, "start %d/%d: cost %.6g after %d iterations (screen)", s + 1, ns, w->cost[s],
                w->iters[s]);
        else
            say(w, "start %d/%d: cost %.6g after %d iterations", s + 1, ns, w->cost[s],
                w->iters[s]);
    }
    /* the n_polish lowest costs go on (a converged one is already final),
     * chosen from the screen's costs, in order of them */
    int pick[ns > 0 ? ns : 1], npick = 0, taken[ns > 0 ? ns : 1];
    memset(taken, 0, sizeof taken);
    for (int k = 0; k < (screening ? w->pp.n_polish : ns); k++) {
        int s = -1;
        for (int t = 0; t < ns; t++)
            if (w->cost[t] < INFINITY && !taken[t] && (s < 0 || w->cost[t] < w->cost[s]))
                s = t;
        if (s < 0)
            break;
        taken[s] = 1;
        pick[npick++] = s;
    }
    int nrun = 0;
    for (int k = 0; k < npick; k++)
        if (!w->done[pick[k]])
            list[nrun++] = pick[k];
    if (nrun > 0)
        run_phase(w, list, nrun, 1);
    for (int k = 0; k < npick; k++) {
        int s = pick[k];
        res->n_polished++;
        if (!w->done[s]) {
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
            gsl_vector *u0 = w->slot[0].u0;
            for (int j = 0; j < w->npar; j++)
                gsl_vector_set(u0, (size_t)j, w->u_end[(size_t)s * w->npar + j]);
            u_to_p(w, u0, p);
        }
    }
    for (int s = 0; s < ns; s++)
        evals += w->s_count[3 * s], pen += w->s_count[3 * s + 1], jac += w->s_count[3 * s + 2];
    for (int s = 0; s < ns; s++)
        res->n_failed += w->cost[s] == INFINITY;
    if (res->best_start >= 0)
        say(w, "best: start %d/%d, cost %.6g (%d of %d starts run to the end)",
            res->best_start + 1, ns, res->cost, res->n_polished, ns);
    res->n_evals = evals;
    res->n_penalised = pen;
    res->n_jac = jac;
    if (res->best_start < 0) {
        /* the failure of the first start that failed */
        ema_error first;
        ema_error_clear(&first);
        for (int s = 0; s < ns && first.code == EMA_OK; s++)
            if (w->serr[s].code != EMA_OK)
                first = w->serr[s];
        if (err)
            *err = first;
        return first.code ? first.code : EMA_ENUMERIC;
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
