/* idf_refine.h - the maximum-likelihood refinement after PolyMAX: several
 * start sets, background poles, the number of poles by an information
 * criterion on the measured noise, Cramer-Rao and bootstrap uncertainties.
 * Internal to identify/ (not installed); identify.c is its user. */
#ifndef EMA_IDF_REFINE_H
#define EMA_IDF_REFINE_H

#include <complex.h>
#include <stdint.h>

#include "ema_error.h"
#include "idf_mle.h"

enum { IDF_REFINE_MAX = 64 };   /* most poles (modes + background) of a result */

/* One selected PolyMAX pole and the same cluster's poles at other orders. */
typedef struct {
    double complex lam;         /* rad/s, Im > 0 */
    double complex alt[2];      /* the cluster's poles at its lowest and highest order */
    int nalt;
    int forced;                 /* --pick: kept as a mode in every start, never split or merged */
} idf_start_pole;

typedef struct {
    int nl, nrhs, no;           /* band lines, FRFs (no outputs x ni references), outputs */
    const double *f_hz;         /* [nl] Hz */
    const double complex *H;    /* [nrhs][nl] band data, output-major */
    const double *sigma;        /* [nrhs][nl] standard deviation of H, or NULL (unknown) */
    double sigma_dof;           /* real degrees of freedom of each sigma^2 estimate */
    const double *shift;        /* [nrhs] window decay 1/tau (1/s) or NULL */
    int nrep;                   /* repeats per output in Hrep (0: no bootstrap) */
    const int *nrep_of;         /* [no] repeats of output o actually present (<= nrep) */
    const double complex *Hrep; /* [nrhs][nrep][nl] band data of each repeat */
    double f_lo_hz, f_hi_hz, zeta_max;
    double pick_tol;            /* a --pick pole moved further than this (relative) is held */
    int residuals;              /* IDF_RES_* */
    uint64_t seed;              /* bootstrap resampling */
} idf_refine_in;

typedef struct {
    int nmode;                  /* physical modes, by frequency */
    double complex lam[IDF_REFINE_MAX];
    int src[IDF_REFINE_MAX];    /* start pole it is nearest to (relative distance < 0.1), -1 */
    int forced[IDF_REFINE_MAX];
    double se_f_hz[IDF_REFINE_MAX], se_zeta[IDF_REFINE_MAX];     /* Cramer-Rao */
    double boot_f_hz[IDF_REFINE_MAX], boot_zeta[IDF_REFINE_MAX]; /* bootstrap, 0 without */
    double int_f_hz[IDF_REFINE_MAX], int_zeta[IDF_REFINE_MAX];   /* 95 % half-widths */
    int interval;               /* IDF_INTERVAL_* of identify.h */
    int ngroup;                 /* groups of outputs of the cluster sandwich, 0 for none */
    int nbg;                    /* background pole pairs */
    idf_pair bg[IDF_REFINE_MAX];
    double cost;                /* weighted residual sum of squares at the optimum */
    double chi2_dof;            /* 2 cost / (N - k) against the measured noise, or without
                                   one against the line-difference estimate */
    double bic;                 /* of the chosen model */
    long ndata, nparam;         /* N real data, k real parameters */
    int nstart;                 /* start sets optimised */
    int nboot;                  /* bootstrap replicates that converged */
    long evals;                 /* cost evaluations */
    int noise_known;            /* 1 when sigma was given */
} idf_refine_out;

typedef struct idf_refine idf_refine;

/* Refine from the n start poles.  On success *out is filled and the handle
 * keeps the data for idf_refine_residues; free with idf_refine_free. */
ema_status idf_refine_run(const idf_refine_in *in, const idf_start_pole *start, int n,
                          idf_refine **h_out, idf_refine_out *out, ema_error *err);

/* Residues of the modes R: [nrhs][nmode], their standard errors given the
 * poles se: [nrhs][nmode] (scaled like the poles' uncertainty), and the
 * synthesis with background poles and residual terms Hs: [nrhs][nl]. */
ema_status idf_refine_residues(idf_refine *h, double complex *R, double *se, double complex *Hs,
                               ema_error *err);

/* --drop after the refinement: a mode within tol (relative) of a drop
 * frequency becomes a background pole (the data still hold it; the
 * technician says it is not a mode); out is updated.  Returns the drop
 * frequencies that took a mode out, bit i for drop_hz[i]. */
unsigned idf_refine_drop(idf_refine *h, idf_refine_out *out, const double *drop_hz, int ndrop,
                         double tol);

void idf_refine_free(idf_refine *h);

#endif
