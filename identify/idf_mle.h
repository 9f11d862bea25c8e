/* idf_mle.h - maximum-likelihood (noise-weighted output-error) estimation
 * of poles and residues over all FRFs by variable projection.  Internal to
 * identify/ (not installed); the tests use it directly.
 *
 * Model of FRF j (output o, reference i) at line k:
 *   H_j(w_k) = sum_r [R_jr/(jw - l_r + s_j) + cc] + residual terms,
 * with s_j = 1/tau_j the decay added by an exponential window on that FRF
 * (0 for none), so the l_r are the poles of the structure.  The noise on
 * H_j(w_k) is complex Gaussian with standard deviation c_j^-1 g_k^-1 (the
 * caller's FRF and line weights), and the cost is the weighted residual sum
 * of squares sum_jk c_j^2 g_k^2 |H - Hs|^2; minimised over the residues it
 * depends on the poles only.
 */
#ifndef EMA_IDF_MLE_H
#define EMA_IDF_MLE_H

#include <complex.h>

#include "ema_error.h"

typedef struct idf_mle idf_mle;

/* A pole pair as its denominator s^2 + a s + b (a, b > 0; rad/s, rad^2/s^2):
 * the complex pair lambda, conj(lambda) with a = -2 Re lambda, b = |lambda|^2
 * when a^2 < 4 b, two real poles (an overdamped background term) otherwise.
 * The optimiser works on (a, b), which stays smooth through critical
 * damping, so a background pole may end overdamped. */
typedef struct {
    double a, b;
} idf_pair;

idf_pair idf_pair_of(double complex lambda);
/* The pole with Im >= 0 (for an overdamped pair: the slower real pole). */
double complex idf_pair_lambda(idf_pair p);
double idf_pair_f_hz(idf_pair p);       /* sqrt(b) / (2 pi) */
double idf_pair_zeta(idf_pair p);       /* a / (2 sqrt(b)), > 1 when overdamped */

/* Workspaces for nl lines, nrhs FRFs, at most nm_max poles, residual terms
 * IDF_RES_* (identify.h).  The data:
 *   f_hz: [nl] lines (Hz, > 0), H: [nrhs][nl], g: [nl] line weights > 0,
 *   c: [nrhs] FRF weights > 0, shift: [nrhs] window decay 1/tau (1/s, >= 0) or NULL.
 * Everything is copied.  NULL with err filled on failure. */
idf_mle *idf_mle_create(int nl, int nrhs, int nm_max, int residuals, const double *f_hz,
                        const double complex *H, const double *g, const double *c,
                        const double *shift, ema_error *err);
void idf_mle_free(idf_mle *m);

/* Replace the data (same sizes, lines, weights and shifts): for resampled data. */
void idf_mle_set_data(idf_mle *m, const double complex *H);

/* Weighted cost at the pole pairs pp[nm]; INFINITY when the basis is rank
 * deficient or a pair is not stable (a or b <= 0). */
double idf_mle_cost(idf_mle *m, int nm, const idf_pair *pp);

/* The cost and its exact gradient with respect to (a_1, b_1, a_2, ...),
 * grad: [2nm] out (the optimiser's; exposed for the tests). */
double idf_mle_gradient(idf_mle *m, int nm, const idf_pair *pp, double *grad);

/* Levenberg-Marquardt on the pairs from pp (in/out), at most max_iter
 * iterations; pairs with fixed[r] set (fixed may be NULL) stay where they
 * are; *cost receives the final cost.  The step uses the exact
 * gradient of the projected cost and Kaufman's approximation of its
 * Hessian. */
ema_status idf_mle_optimise(idf_mle *m, int nm, idf_pair *pp, const int *fixed, int max_iter,
                            double *cost,
                            ema_error *err);

/* Covariance of (a_1, b_1, a_2, ...) at pp: the inverse Fisher
 * information of the poles with the residues profiled out, for noise of
 * the stated weights.  cov: [2nm][2nm] out.  EMA_ENUMERIC when singular. */
ema_status idf_mle_covariance(idf_mle *m, int nm, const idf_pair *pp, double *cov,
                              ema_error *err);

/* Residues R: [nrhs][nm] of 1/(jw - lambda) (rad/s times units of H; 0 for
 * an overdamped pair) (may be NULL), synthesis Hs: [nrhs][nl] (may be NULL)
 * and the standard error of each residue given the poles, se: [nrhs][nm]
 * (may be NULL), at pp. */
ema_status idf_mle_residues(idf_mle *m, int nm, const idf_pair *pp, double complex *R,
                            double complex *Hs, double *se, ema_error *err);

/* Real data values (2 per line and FRF) and real parameters of a model with
 * nm poles (2 per pole, 2 per residue and FRF, the residual terms per FRF). */
long idf_mle_ndata(const idf_mle *m);
long idf_mle_nparam(const idf_mle *m, int nm);

/* Cost evaluations so far (for the benchmark). */
long idf_mle_evals(const idf_mle *m);

#endif
