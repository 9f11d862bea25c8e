/* acq_frf.h - single-block spectra of pulse-test records and the H1 / H2 /
 * coherence estimates averaged over repeats (docs/algorithms.md section 1).
 *
 * Conventions: X_k = sum_n x_n e^{-j 2 pi k n / N} (unscaled DFT, so d/dt
 * is a factor j omega), line k at f_k = k fs / N.  Transmissibilities are
 * ratios, so the DFT scale cancels.
 */
#ifndef EMA_ACQ_FRF_H
#define EMA_ACQ_FRF_H

#include <complex.h>

#include "acq_session.h"
#include "ema_error.h"

/* One FFTW r2c plan for records of nframes, keeping the first nline lines. */
typedef struct acq_fft acq_fft;

/* nline <= nframes/2 + 1.  EMA_EARG / EMA_ENOMEM. */
ema_status acq_fft_create(int nframes, int nline, acq_fft **out, ema_error *err);
/* X: [nline] complex DFT of x[nframes] (times w[nframes] when w is not
 * NULL), units of x.  No allocation. */
void acq_fft_run(acq_fft *h, const double *x, const double *w, double complex *X);
void acq_fft_free(acq_fft *h);

/* Auto- and cross-spectra averaged over nrep repeats, and the estimates:
 *   F, V: [nrep][nline] complex spectra of reference and response
 *   h1 = G_fv/G_ff, h2 = G_vv/G_fv^*, coh = |G_fv|^2/(G_ff G_vv): [nline]
 *   gff: [nline] G_ff = mean |F_k|^2 (may be NULL)
 * Lines where a denominator is zero get 0. */
void acq_frf_average(int nrep, int nline, const double complex *F, const double complex *V,
                     double complex *h1, double complex *h2, double *coh, double *gff);

/* Per-line mask: valid[k] = 0 for DC, for lines at or above alias_line
 * (the anti-alias roll-off) and where gff[k] < rel_floor * max gff over the
 * remaining lines; 1 elsewhere.  Returns the number of masked lines. */
int acq_frf_mask(int nline, const double *gff, double rel_floor, int alias_line,
                    unsigned char *valid);

/* Turn a response/acceleration ratio into acceleration/acceleration and
 * compensate the response delay: H_k *= (j omega_k)^p e^{+j omega_k delay_s}
 * with p = 1 velocity, 2 displacement, 0 acceleration.  H: [nline]. */
void acq_frf_convert(int nline, double df_hz, acq_quantity q, double delay_s,
                     double complex *H);

/* Noise model from repeats: sigma[k] = sqrt(sum_r |H_r - mean|^2 / (n (n-1)))
 * with Hr: [nrep][nline]; nrep >= 2 (sigma = 0 otherwise). */
void acq_frf_sigma(int nrep, int nline, const double complex *Hr, double *sigma);

/* Jackknife standard deviations of H1 and H2 over nrep repeats (same F, V
 * layout as acq_frf_average): from the delete-one estimates H_(-r) of the
 * other repeats' spectra, sd^2 = (n-1)/n sum_r |H_(-r) - mean_r H_(-r)|^2,
 * which follows the ratio estimators themselves (H1 weights repeats by
 * their plate energy).  s1, s2: [nline], 0 when nrep < 2 or a
 * denominator vanishes. */
void acq_frf_jackknife(int nrep, int nline, const double complex *F, const double complex *V,
                       double *s1, double *s2);

/* Decay check: RMS of the last `tail` fraction of v[n] over max |v|. */
double acq_decay_ratio(const double *v, int n, double tail);

/* Exponential window w[i] = exp(-(i - i0) / (tau_s fs)), i = 0..n-1. */
void acq_exp_window(int n, double fs_hz, int i0, double tau_s, double *w);

#endif
