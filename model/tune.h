/* tune.h - finding a spider parameter set that reproduces given modal
 * frequencies and damping ratios (how the default parameters were made).
 */
#ifndef EMA_MODEL_TUNE_H
#define EMA_MODEL_TUNE_H

#include "model.h"

enum { MDL_TUNE_MAXMODE = 8 };

typedef struct {
    int nmode;                         /* targets: the nmode lowest symmetric modes */
    double f_hz[MDL_TUNE_MAXMODE];     /* target frequencies, Hz */
    double zeta[MDL_TUNE_MAXMODE];     /* target damping ratios */
    double sigma_f;                    /* relative frequency tolerance (0.005) */
    double sigma_zeta;                 /* relative damping tolerance (0.05) */
    double sigma_prior;                /* log-deviation from the start that costs as much
                                          as one sigma of a target (1.0) */
    int max_iter;                      /* (200) */
} mdl_tune_params;

/* Table 2 of the paper (calibrated model column) and the tolerances above. */
void mdl_tune_default_params(mdl_tune_params *tp);

/* The physical starting guesses for a ~3 g immature tarantula on GP-001
 * geometry, before tuning (mdl_spider_default_params is the tuned set). */
void mdl_spider_guess_params(mdl_spider_params *p);

typedef struct {
    int iterations;
    double cost_start, cost_end;       /* 0.5 |r|^2 */
    int nmode;
    double f_hz[MDL_TUNE_MAXMODE];     /* achieved, the nmode lowest symmetric modes */
    double zeta[MDL_TUNE_MAXMODE];
} mdl_tune_report;

/* The symmetric modes of a symmetric spider model (the ones equal input
 * excites: legs moving equally left and right, no roll), lowest first.
 * f_hz, zeta: [max] out; returns how many were found (<= max), or -1 with
 * err filled. */
int mdl_symmetric_modes(mdl_model *m, int max, double *f_hz, double *zeta, ema_error *err);

/* Tune the joint and contact stiffnesses and dampers (per leg pair) and
 * the pitch inertia of *p, starting from *p, by GSL nonlinear least
 * squares (trust-region Levenberg-Marquardt on log-parameters) for the
 * baseline model.  Masses and geometry are kept.  *p receives the result. */
ema_status mdl_spider_tune(mdl_spider_params *p, const mdl_tune_params *tp,
                           mdl_tune_report *rep, ema_error *err);

#endif
