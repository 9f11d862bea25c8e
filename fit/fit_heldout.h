/* fit_heldout.h - the diagnosis' held-out split and its repeat-noise floor.
 *
 * For every point with at least two accepted repeats the last accepted
 * repeat is the TEST set and the mean of the others the TRAINING set.  A
 * model's held-out error is sum_k w_k e_k / sum_k w_k per point, with
 * e = |log(H_model / H_test)|^2 and w = g/(1-g) from a coherence g, and the
 * floor F is what the truth would score: n/(n+1) times the same weighted
 * error between the training mean and the test repeat (n training
 * repeats).  The coherence the weights come from must not know the test
 * repeat: the coherence of all repeats is low exactly where the test repeat
 * disagrees with the others, which down-weights those lines in F (not in a
 * model's error) and puts the floor below what the truth itself scores (on
 * independent-truth sessions by 27-51 %; tests/test_truth_floor.c).  So g
 * is the coherence of the training repeats alone, estimated from their
 * transmissibilities as |sum_r H_r|^2 / (n sum_r |H_r|^2) summed over three
 * adjacent lines (equal to the H1 coherence when the plate spectra of the
 * repeats are equal); a point with one training repeat keeps the coherence
 * of coherence.uff.
 */
#ifndef EMA_FIT_HELDOUT_H
#define EMA_FIT_HELDOUT_H

#include <complex.h>

#include "ema_error.h"
#include "fit_io.h"

typedef struct {
    double complex *Htrain, *Htest; /* [npoint][nfreq] training mean (all repeats for a point
                                       without a test repeat), test repeat */
    double *coh_test;               /* [npoint][nfreq] the coherence the held-out errors are
                                       weighted by (see above) */
    unsigned char *test_ok;         /* [npoint] 1 when the point has a test repeat */
    double *floor_pt;               /* [npoint] noise floor of each test point */
    double *floor_line;             /* [npoint][nfreq] weighted floor per line */
    int ntest;
    double F;                       /* mean floor over the test points */
} fit_heldout;

/* Make the split of in (which needs its repeats) with the weights'
 * coherence cap coh_max.  EMA_EDATA when no point has two accepted
 * repeats, EMA_ENOMEM.  Free with fit_heldout_free (also after an error). */
ema_status fit_heldout_make(const fit_inputs *in, double coh_max, fit_heldout *s,
                            ema_error *err);

void fit_heldout_free(fit_heldout *s);

#endif
