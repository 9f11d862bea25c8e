/* idf_refine_impl.h - what idf_refine.c (the search) and idf_interval.c (the
 * uncertainties of its result) share.  Internal to those two files. */
#ifndef EMA_IDF_REFINE_IMPL_H
#define EMA_IDF_REFINE_IMPL_H

#include "idf_refine.h"

/* Iterations of the background steps, the polish and the refits of the
 * interval's model-error term. */
#define ITER_FULL 60

/* A set of pole pairs under fit: modes first (by frequency) once ordered,
 * then background. */
typedef struct {
    int n;
    idf_pair p[IDF_REFINE_MAX];
    int forced[IDF_REFINE_MAX];     /* --pick: a mode, never background */
    int fixed[IDF_REFINE_MAX];      /* held at its start: a --pick pole the fit moved away */
    idf_pair anchor[IDF_REFINE_MAX]; /* start of a forced pole */
    double cost, bic;
} model;

struct idf_refine {
    idf_refine_in in;
    idf_mle *mle;
    double *g, *c;              /* weights: [nl], [nrhs] */
    model best;                 /* modes first (by frequency), then background */
    int nmode;
    double var_scale;           /* variance scale of the standard errors */
    int noise_known;            /* sigma given: the cost is a chi^2 */
    double df_hz;               /* line spacing (the smallest), Hz */
    double complex *R;          /* residue scratch: [nrhs][IDF_REFINE_MAX] */
    idf_refine_out *out;
};

/* Optimise m from where it is (at most max_iter iterations); m->cost and
 * m->bic are set (INFINITY when it fails).  A --pick pole moved out of its
 * window is held there. */
void idf_rf_optimise(idf_refine *h, model *m, int max_iter);

/* 1 when pair p is a background pole, not a mode (forced poles never are). */
int idf_rf_is_background(const idf_refine_in *in, idf_pair p, int forced);

/* Cramer-Rao standard errors of the modes into out (idf_interval.c). */
ema_status idf_rf_crb(idf_refine *h, idf_refine_out *out, ema_error *err);

/* Bootstrap over repeats (nothing without repeats). */
ema_status idf_rf_bootstrap(idf_refine *h, idf_refine_out *out, ema_error *err);

/* The modes' 95 % intervals (after idf_rf_crb and idf_rf_bootstrap). */
ema_status idf_rf_intervals(idf_refine *h, idf_refine_out *out, ema_error *err);

#endif
