/* idf_lscf.h - poly-reference LSCF normal equations for every model order
 * from one build, and the poles (with numerator shapes) at each order.
 * Internal to identify/; exposed for the tests. */
#ifndef EMA_IDF_LSCF_H
#define EMA_IDF_LSCF_H

#include <complex.h>

#include "ema_error.h"

typedef struct idf_lscf idf_lscf;

/* Poles of one order that pass the physical filter (stable, Im > 0, in band,
 * zeta <= zeta_max). */
typedef struct {
    int n;
    double complex *lambda;     /* lambda: [n] rad/s */
    double complex *shape;      /* shape: [n][no] numerator vector B(z) v, units of H */
} idf_lscf_poles;

/* Workspaces for at most nline band lines, no outputs, ni references, orders up to p_max. */
idf_lscf *idf_lscf_create(int nline, int no, int ni, int p_max, ema_error *err);
void idf_lscf_free(idf_lscf *s);

/* Build the reduced normal equations once for nline <= capacity lines.
 *   f_hz: [nline] band lines (Hz, need not be contiguous), f_hi_hz the band top
 *   H:    [no][ni][nline] complex, w: [nline] weights or NULL */
ema_status idf_lscf_build(idf_lscf *s, int nline, const double *f_hz, const double complex *H,
                          const double *w, double f_hi_hz, ema_error *err);

/* Advance to order p (orders must increase between calls after a build) and
 * solve it: fills poles with those passing [f_lo, f_hi] and zeta <= zeta_max.
 * The pointers in *out stay valid until the next call. */
ema_status idf_lscf_order(idf_lscf *s, int p, double f_lo_hz, double f_hi_hz,
                          double zeta_max, idf_lscf_poles *out, ema_error *err);

/* After idf_lscf_order(p): the reduced matrix D_p ((p+1) ni square,
 * column-major, without the factor 2) and the ridge added to R. */
const double *idf_lscf_dmatrix(const idf_lscf *s, int *m);
double idf_lscf_ridge(const idf_lscf *s);
/* Output weights c_o = 1/rms|H_o| used in the build: [no]. */
const double *idf_lscf_weights(const idf_lscf *s);

#endif
