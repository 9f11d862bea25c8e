/* slow_dft.h - the obvious O(N^2) DFT, the reference the FFT-based
 * estimators are tested against. */
#ifndef EMA_TEST_SLOW_DFT_H
#define EMA_TEST_SLOW_DFT_H

#include <complex.h>
#include <stddef.h>

/* X[k] = sum_n x[n] e^{-j 2 pi k n / N}, k = 0..nline-1, summed in long
 * double with exactly reduced angles.  x: [n], X: [nline]. */
void slow_dft(const double *x, size_t n, size_t nline, double complex *X);

#endif
