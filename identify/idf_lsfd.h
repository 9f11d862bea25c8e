/* idf_lsfd.h - least-squares frequency-domain residues for known poles, for
 * absolute acceleration transmissibilities, and the shape indicators (MPC,
 * MPD, unit scaling).  Usable on its own, e.g. by a fit stage. */
#ifndef EMA_IDF_LSFD_H
#define EMA_IDF_LSFD_H

#include <complex.h>

#include "ema_error.h"

typedef struct idf_lsfd idf_lsfd;

/* Workspaces for at most nl lines, nrhs FRFs, at most nm_max poles; residuals are
 * IDF_RES_* flags (identify.h). */
idf_lsfd *idf_lsfd_create(int nl, int nrhs, int nm_max, int residuals, ema_error *err);
void idf_lsfd_free(idf_lsfd *h);

/* Fit T(w) = sum_r [R_r/(jw - lam_r) + conj(R_r)/(jw - conj(lam_r))] + residual
 * terms to every FRF, one real least-squares factorisation shared by all.
 *   nl:   lines in use (<= the capacity), f_hz: [nl] lines (Hz, > 0), w: [nl] weights or NULL, H: [nrhs][nl]
 *   lam:  [nm] poles, rad/s, Im > 0
 *   R:    [nrhs][nm] out, residues (units of H times rad/s)
 *   Hs:   [nrhs][nl] out or NULL, synthesis */
ema_status idf_lsfd_run(idf_lsfd *h, int nl, const double *f_hz, const double *w,
                        const double complex *H, int nm, const double complex *lam,
                        double complex *R, double complex *Hs, ema_error *err);

/* The same for the first nrhs <= capacity FRFs of H ([nrhs][nl]). */
ema_status idf_lsfd_run_n(idf_lsfd *h, int nl, int nrhs, const double *f_hz, const double *w,
                          const double complex *H, int nm, const double complex *lam,
                          double complex *R, double complex *Hs, ema_error *err);

/* Modal phase collinearity of phi[n], 0..1 (not mean-centred, Pappa et al.). */
double idf_mpc(const double complex *phi, int n);
/* Mean phase deviation, degrees (Reynders et al.): |phi|-weighted mean angle
 * of each component to the principal direction of the complex plane. */
double idf_mpd_deg(const double complex *phi, int n);
/* Rotate phi by -1/2 arg(sum phi^2), scale to max |phi| = 1 and make the
 * largest component's real part positive.  All-zero phi is left alone. */
void idf_unit_scale(double complex *phi, int n);

#endif
