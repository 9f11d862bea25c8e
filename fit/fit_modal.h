/* fit_modal.h - comparing mode shapes: the smooth MAC residual and
 * one-to-one pairing of identified and model modes.
 *
 * Shapes are complex vectors over the same measured points, in the same
 * order; their scaling is arbitrary (every routine here is scale-free).
 */
#ifndef EMA_FIT_MODAL_H
#define EMA_FIT_MODAL_H

#include <complex.h>
#include <stddef.h>

#include "ema_mac.h" /* MAC and weighted MAC */

/* The smooth shape residual r = e^ - alpha a^ with e^ = e/|e|, a^ = a/|a|
 * and alpha = a^^H e^ (the least-squares scale), so |r|^2 = 1 - MAC(e, a)
 * exactly and r is differentiable at MAC = 1.  When w is not NULL the
 * weighted inner product diag(w) is used throughout (|r|_W^2 = 1 - WMAC).
 * e, a: [n] complex; w: [n] or NULL; r: [n] complex out, already
 * multiplied by sqrt(w) so that the plain sum of |r_i|^2 is the residual
 * norm.  A zero vector gives r = e^ (or 0), never NaN. */
void fit_mac_residual(const double complex *e, const double complex *a, const double *w, int n,
                      double complex *r);

/* ema_mac(a, b, n) from the squared norms aa, bb (the real parts of
 * ema_wdot(a, a, NULL, n) and of ema_wdot(b, b, NULL, n)) made beforehand,
 * with ema_mac's operations: where each shape meets many others, its norm
 * is then taken once, not once per pair. */
double fit_mac_normed(const double complex *a, double aa, const double complex *b, double bb,
                      int n);

/* The derivatives of fit_mac_residual(e, a, w, n) along nda changes of the
 * model shape a (da [nda] vectors of n, ld apart): dr [nda][n] out.  Zero
 * where the residual is (e or a zero).  What does not depend on the change
 * (the norms, a^H W e) is taken once for all of them. */
void fit_mac_residual_deriv(const double complex *e, const double complex *a, int nda,
                            const double complex *da, size_t ld, const double *w, int n,
                            double complex *dr);

typedef struct {
    double mac_accept;  /* pairs with MAC below this are reported unpaired (0.8) */
    double freq_weight; /* cost = (1 - MAC) + freq_weight * |fa - fe| / fe (0.5) */
} fit_pair_params;

fit_pair_params fit_pair_default_params(void);

/* One-to-one pairing of ne identified modes with na model modes, minimising
 * the summed cost over all assignments (exhaustive search on the smaller
 * side for up to 8 modes, greedy cheapest-first beyond).
 * fe: [ne] Hz; fa: [na] Hz; phie: [ne][n] complex; phia: [na][n] complex.
 * assign: [ne] out, the model mode assigned to each identified mode (-1 when
 * none is left); mac: [ne] out, the MAC of the assigned pair (0 when none);
 * accepted: [ne] out or NULL, 1 when the pair's MAC >= mac_accept.
 * Returns the number of accepted pairs, or -1 when out of memory. */
int fit_pair_modes(const fit_pair_params *pp, int ne, const double *fe,
                   const double complex *phie, int na, const double *fa,
                   const double complex *phia, int n, int *assign, double *mac, int *accepted);

#endif
