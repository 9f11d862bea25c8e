/* ema_mac.h - the modal assurance criterion, shared by identify (auto-MAC,
 * pole clustering), fit (pairing, shape residuals) and report.
 *
 *   MAC(a, b) = |a^H W b|^2 / ((a^H W a) (b^H W b)),  W = diag(w)
 *
 * 1 for shapes equal up to a complex factor, 0 for W-orthogonal ones.
 */
#ifndef EMA_MAC_H
#define EMA_MAC_H

#include <complex.h>

/* The weighted inner product a^H diag(w) b of a[n] and b[n] (w NULL: all
 * 1); fit's shape residuals build on it. */
double complex ema_wdot(const double complex *a, const double complex *b, const double *w, int n);

/* Weighted MAC of a[n] and b[n] with weights w[n] >= 0 (NULL: all 1).
 * Clipped to [0, 1] against rounding; 0 when either vector has zero
 * weighted norm (not NaN). */
double ema_wmac(const double complex *a, const double complex *b, const double *w, int n);

/* ema_wmac with uniform weights. */
double ema_mac(const double complex *a, const double complex *b, int n);

#endif
