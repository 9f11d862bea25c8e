/* fit_ident.h - sensitivity and identifiability at a least-squares optimum:
 * Fisher information from the weighted Jacobian, covariance, 95 %
 * confidence intervals (multiplicative in physical units), correlations and
 * the SVD directions the data cannot determine (paper section S3,
 * docs/algorithms.md section 5).
 */
#ifndef EMA_FIT_IDENT_H
#define EMA_FIT_IDENT_H

#include "ema_error.h"

typedef struct {
    double sv_ratio_weak; /* s_k / s_1 below this marks an unidentifiable direction (1e-3) */
    double sv_ratio_singular; /* below this the fit is singular: an error (1e-12) */
    int scale_by_residual; /* 1: covariance s^2 (J^T J)^-1, s^2 = |r|^2 / (n - p) (1);
                              0: (J^T J)^-1, when the residuals carry true noise levels */
    double level;          /* confidence level of the intervals (0.95) */
} fit_ident_params;

fit_ident_params fit_ident_default_params(void);

typedef struct {
    int npar, nres;
    double s2;       /* residual variance factor used (1 when not scaled) */
    double t_quant;  /* Student t quantile for the level, n - p degrees of freedom */
    double *sd;      /* [npar] standard deviation of ln p_j */
    double *cov;     /* [npar][npar] covariance of ln p, row-major */
    double *corr;    /* [npar][npar] correlation of ln p, row-major */
    double *sv;      /* [npar] singular values of J, descending */
    double *V;       /* [npar][npar] right singular vectors: V[j * npar + k] is
                        parameter j's part in direction k */
    int n_weak;      /* directions with sv[k] / sv[0] < sv_ratio_weak */
} fit_ident;

/* Analyse J: [nres][npar] row-major, dr_i / d ln p_j of the weighted residuals
 * r: [nres].  Fills *out (arrays allocated here, released by fit_ident_free).
 * EMA_ENUMERIC naming the parameters involved (names: [npar], may be NULL)
 * when J is singular, EMA_EARG when nres <= npar. */
/* As fit_ident_compute, but a parameter whose column of J is below
 * sv_ratio_singular of the largest column (the data do not see it, e.g.
 * one at a bound where the fit's box mapping is flat, or a roll inertia
 * under equal input) is left out of the analysis and carried as undetermined:
 * sd infinite, no correlation, a zero singular value of its own (counted
 * weak) whose direction is that parameter alone.  The others' figures are
 * those of fit_ident_compute on the remaining columns. */
ema_status fit_ident_compute_seen(const fit_ident_params *ip, int npar, int nres,
                                  const double *J, const double *r, const char *const *names,
                                  fit_ident *out, ema_error *err);

ema_status fit_ident_compute(const fit_ident_params *ip, int npar, int nres, const double *J,
                             const double *r, const char *const *names, fit_ident *out,
                             ema_error *err);

/* The confidence interval of parameter j at value p: [lo, hi] physical;
 * multiplicative p e^(-+t sd) when the Jacobian column was taken in ln p
 * (is_log 1), additive p -+ t sd otherwise. */
void fit_ident_interval(const fit_ident *id, int j, double p, int is_log, double *lo,
                        double *hi);

void fit_ident_free(fit_ident *id);

#endif
