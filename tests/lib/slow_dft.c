/* slow_dft.c - direct DFT for tests. */
#include "slow_dft.h"

#include <math.h>

void slow_dft(const double *x, size_t n, size_t nline, double complex *X)
{
    const long double two_pi = 6.283185307179586476925286766559L;
    for (size_t k = 0; k < nline; k++) {
        long double re = 0, im = 0;
        for (size_t i = 0; i < n; i++) {
            /* reduce k*i mod n first so the angle stays exact */
            long double a = two_pi * (long double)((k * i) % n) / (long double)n;
            re += x[i] * cosl(a);
            im -= x[i] * sinl(a);
        }
        X[k] = (double)re + I * (double)im;
    }
}
