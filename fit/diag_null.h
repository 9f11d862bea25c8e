/* diag_null.h - what a candidate gains on held-out data when there is
 * nothing to find: the null distribution of the decision statistic.
 *
 * The null hypothesis is that the calibrated baseline is the truth and
 * the training and test repeats differ from it only by the measured
 * repeat noise (a parametric bootstrap; the caller draws the noise, from
 * the repeats themselves or as independent Gaussians).  Each replicate draws that noise,
 * refits the baseline and the candidate to the noisy training data, and
 * scores both on the noisy test repeat; the gain is E_baseline - E_cand.
 * The refits are linearised: near the calibrated optimum a weighted
 * least-squares fit moves its prediction by the projection of the noise
 * onto the span of its Jacobian, so a replicate costs two projections
 * instead of two nonlinear fits.  The candidate's span is the baseline's
 * plus the k directions of the candidate's Jacobian (at its own optimum)
 * that the baseline cannot produce, k = its extra free parameters.  A
 * candidate that can move only one way (a stiffness below rigid, a loss
 * factor above 0) gains less than a two-sided linear family on noise, so
 * the linearised null is conservative for it.  docs/diagnosis.md.
 */
#ifndef EMA_DIAG_NULL_H
#define EMA_DIAG_NULL_H

#include "ema_error.h"

/* The fitted problem, shared by every candidate.  Fit rows are those of
 * the calibration's weighted residual vector (fit_calib_jacobian). */
typedef struct {
    int nrow;               /* fit rows */
    int pb;                 /* baseline free parameters */
    const double *Jb;       /* [nrow][pb] the baseline's Jacobian at its optimum */
    const double *sd_fit;   /* [nrow] sd of the training noise in each fit row (0 for
                               rows without noise: modal, mass) */
    int ntest;              /* rows of the held-out error (two per test point and line) */
    const int *test_row;    /* [ntest] the fit row predicting the same quantity */
    const double *test_scale; /* [ntest] test-metric prediction = scale x fit row */
    const double *test_sd;  /* [ntest] sd of the test repeat's noise, test metric */
    /* NULL: Gaussian noise of sd_fit and test_sd, independent per row.  Else
     * the noise of one replicate: fill z_fit [nrow] (only rows with sd_fit >
     * 0 are read) and z_test [ntest], drawing with diag_null_uniform(rng). */
    void (*draw)(void *user, void *rng, double *z_fit, double *z_test);
    void *draw_user;
} diag_null_problem;

/* A uniform deviate in [0, 1) from the generator handed to draw. */
double diag_null_uniform(void *rng);

/* One candidate: its Jacobian at its own optimum (same rows) and how many
 * directions it adds to the baseline. */
typedef struct {
    int pc;                 /* its free parameters */
    const double *Jc;       /* [nrow][pc] */
    int extra;              /* directions it adds: its free parameters minus the
                               baseline's (<= 0: none, every null gain is 0) */
} diag_null_candidate;

/* nrep replicates from seed: gains [ncand][nrep] out, the held-out gain
 * E_baseline - E_candidate of each candidate in each replicate, in the
 * units of the held-out error.  The projections run on the thread pool
 * (ema_pool.h), the draws on the caller's thread in replicate order: the
 * gains are the same, bit for bit, whatever the number of threads.
 * EMA_ENOMEM, EMA_EARG for bad sizes, EMA_ENUMERIC when a decomposition
 * fails. */
ema_status diag_null_gains(const diag_null_problem *pr, int ncand, const diag_null_candidate *c,
                           int nrep, unsigned long seed, double *gains, ema_error *err);

/* p-value of an observed gain against its null replicates g [n]:
 * (1 + #{g >= observed}) / (n + 1). */
double diag_null_pvalue(const double *g, int n, double observed);

/* The q-quantile (0..1) of g [n] (sorted copy, linear interpolation). */
double diag_null_quantile(const double *g, int n, double q);

#endif
