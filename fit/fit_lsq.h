/* fit_lsq.h - bounded nonlinear least squares with multiple starts:
 * Levenberg-Marquardt (GSL gsl_multifit_nlinear, trust region) on a
 * residual vector, over parameters searched inside a box: positive ones in
 * log space, signed ones (loss factors, gradients) linearly.
 *
 * Many starts are affordable by screening: each start takes a few
 * iterations, and only the most promising go on to convergence; the cost a
 * start reaches within its first iterations tells its basin far better than
 * the cost at the start itself.
 *
 * Lifecycle: fit_lsq_create (sizes) / fit_lsq_run (any number of times) /
 * fit_lsq_free.  Progress goes through a callback; the library prints
 * nothing.
 */
#ifndef EMA_FIT_LSQ_H
#define EMA_FIT_LSQ_H

#include "ema_error.h"

/* Residuals r(p): p: [npar] physical units, all > 0; r: [nres] out,
 * dimensionless (already divided by their standard deviations).  Return
 * EMA_OK or an error (filled into err).  A failure at a start's initial
 * point ends that start; at a trial point it counts as a rejected step. */
typedef ema_status (*fit_lsq_fn)(const double *p, double *r, void *ctx, ema_error *err);

/* Residuals and their Jacobian at p: r [nres], J [nres][npar] row-major,
 * dr_i / dp_j per unit of p_j (physical, not log) times scale[j] (scale
 * [npar], NULL for none: the solver's change of variable, applied as each
 * entry is written rather than in a pass of its own over the large J).
 * EMA_ENUMERIC when an entry is not finite (with scale set; checked before
 * the scaling); otherwise the same error contract as fit_lsq_fn. */
typedef ema_status (*fit_lsq_jac_fn)(const double *p, const double *scale, double *r, double *J,
                                     void *ctx, ema_error *err);

/* One line of progress text, no newline. */
typedef void (*fit_progress_fn)(const char *line, void *user);

typedef struct {
    int n_starts;        /* starts: the given p0, then Sobol points (8) */
    int max_iter;        /* LM iterations per start (100) */
    int n_polish;        /* 0: every start runs to the end.  1 .. n_starts - 1: every start
                            runs screen_iter iterations first, and only the n_polish with the
                            lowest cost then go on to max_iter (0) */
    int screen_iter;     /* iterations of the screening phase (10) */
    double xtol, gtol, ftol; /* GSL stopping tests (1e-8, 1e-8, 1e-10) */
    double start_spread; /* Sobol starts lie within p0 / s .. p0 * s (3), clipped to the box */
    int unit_scaling;    /* 1: the trust region is a ball in the search variable (Levenberg's
                            scaling); 0: GSL's default, More's column-norm scaling (0) */
    fit_progress_fn progress; /* NULL for silence */
    void *progress_user;
} fit_lsq_params;

fit_lsq_params fit_lsq_default_params(void);

typedef struct {
    double cost;        /* |r|^2 at the best start's optimum */
    int best_start;     /* 0-based index of the start that reached it */
    int n_starts;       /* starts run */
    int n_failed;       /* starts whose evaluation failed */
    int n_at_best;      /* starts ending within 1e-6 relative cost of the best */
    int n_polished;     /* starts run past the screen (all of them without screening) */
    int iterations;     /* LM iterations of the best start */
    long n_evals;       /* residual evaluations over all starts */
    long n_jac;         /* exact Jacobian evaluations (0 with finite differences) */
    long n_penalised;   /* trial points the residual function refused (rejected steps) */
    int at_bound[64];   /* first 64 parameters: 1 when the optimum sits on a bound */
} fit_lsq_result;

typedef struct fit_lsq fit_lsq;

/* Workspace for npar parameters (1..) and nres residuals (>= npar).
 * Turns GSL's abort-on-error handler off (errors are returned instead). */
ema_status fit_lsq_create(int npar, int nres, const fit_lsq_params *pp, fit_lsq **out,
                          ema_error *err);

/* Minimise |r(p)|^2 over lo <= p <= hi from p0 and the further starts.
 * p0, lo, hi: [npar], lo < hi, p0 is clipped into the box.
 * is_log: [npar] or NULL (all 1): 1 for a positive parameter searched in
 * ln p (needs 0 < lo), 0 for one searched linearly (loss factors,
 * gradients: may be zero or negative).
 * p: [npar] out, the best optimum.  EMA_ENUMERIC when every start fails. */
ema_status fit_lsq_run(fit_lsq *w, fit_lsq_fn f, void *ctx, const double *p0, const double *lo,
                       const double *hi, const int *is_log, double *p, fit_lsq_result *res,
                       ema_error *err);

/* Exact derivatives for later runs: df evaluates the residuals and their
 * Jacobian (with the same ctx as f).  NULL (the default) has GSL take
 * forward differences of f.  Where df fails at a point f accepted, that
 * Jacobian falls back to forward differences. */
void fit_lsq_set_jacobian(fit_lsq *w, fit_lsq_jac_fn df);

/* Starts on several threads (common/ema_pool): clone makes a private copy
 * of the residual context for one thread (NULL with err set when it
 * cannot; the starts then share fewer copies), unclone frees one.  Copies
 * are made at the start of each phase of fit_lsq_run from the context as it
 * is then, and must compute exactly what the original does.  Without them
 * (the default) the starts run one after another on the caller's context.
 * The result does not depend on the number of threads. */
typedef void *(*fit_lsq_clone_fn)(void *ctx, ema_error *err);
typedef void (*fit_lsq_unclone_fn)(void *copy);
void fit_lsq_set_parallel(fit_lsq *w, fit_lsq_clone_fn clone, fit_lsq_unclone_fn unclone);

void fit_lsq_free(fit_lsq *w);

/* Jacobian of r with respect to ln p (p itself where is_log[j] == 0; is_log
 * may be NULL for all 1) by central differences at p.
 * J: [nres][npar] out (row-major), dr_i / d ln p_j; r: [nres] out, r(p). */
ema_status fit_lsq_jacobian_log(int npar, int nres, fit_lsq_fn f, void *ctx, const double *p,
                                const int *is_log, double *J, double *r, ema_error *err);

#endif
