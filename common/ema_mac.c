/* ema_mac.c - the modal assurance criterion (see ema_mac.h). */
#include "ema_mac.h"

#include <stddef.h>

double complex ema_wdot(const double complex *a, const double complex *b, const double *w, int n)
{
    double complex s = 0;
    for (int i = 0; i < n; i++)
        s += conj(a[i]) * b[i] * (w ? w[i] : 1.0);
    return s;
}

double ema_wmac(const double complex *a, const double complex *b, const double *w, int n)
{
    double aa = creal(ema_wdot(a, a, w, n)), bb = creal(ema_wdot(b, b, w, n));
    if (!(aa > 0) || !(bb > 0))
        return 0;
    double complex ab = ema_wdot(a, b, w, n);
    double m = (creal(ab) * creal(ab) + cimag(ab) * cimag(ab)) / (aa * bb);
    return m > 1 ? 1 : m;
}

double ema_mac(const double complex *a, const double complex *b, int n)
{
    return ema_wmac(a, b, NULL, n);
}
