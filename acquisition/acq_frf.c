/* acq_frf.c - spectra and H1/H2/coherence for pulse excitation.
 *
 * Design (docs/algorithms.md section 1): each record holds one transient that
 * decays inside it, so each repeat is one block (no Welch segmentation) and
 * the auto/cross spectra are averaged across repeats:
 *   G_ff = <|F|^2>, G_vv = <|V|^2>, G_fv = <F^* V>,
 *   H1 = G_fv / G_ff, H2 = G_vv / G_fv^*, gamma^2 = |G_fv|^2 / (G_ff G_vv).
 * Cross-spectral averaging is immune to a trigger shift common to both
 * channels.  The velocity-to-acceleration step is the exact factor j omega
 * applied to the ratio (not a time-domain difference, whose gain error is
 * -23 % at 5 kHz), and the decoder delay is removed by e^{+j omega tau}.
 */
#include "acq_frf.h"

#include <fftw3.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

struct acq_fft {
    int n, nline;
    double *in;          /* in: [n] work buffer */
    fftw_complex *out;   /* out: [n/2+1] */
    fftw_plan plan;
};

ema_status acq_fft_create(int nframes, int nline, acq_fft **out, ema_error *err)
{
    *out = NULL;
    if (nframes < 2 || nline < 1 || nline > nframes / 2 + 1)
        return ema_error_set(err, EMA_EARG, NULL, 0, "acq_fft_create: %d lines from %d frames",
                             nline, nframes);
    acq_fft *h = calloc(1, sizeof *h);
    if (!h)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    h->n = nframes;
    h->nline = nline;
    h->in = fftw_malloc((size_t)nframes * sizeof *h->in);
    h->out = fftw_malloc((size_t)(nframes / 2 + 1) * sizeof *h->out);
    if (h->in && h->out)
        h->plan = fftw_plan_dft_r2c_1d(nframes, h->in, h->out, FFTW_ESTIMATE);
    if (!h->plan) {
        acq_fft_free(h);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "cannot make an FFT plan for %d frames",
                             nframes);
    }
    *out = h;
    return EMA_OK;
}

void acq_fft_run(acq_fft *h, const double *x, const double *w, double complex *X)
{
    if (w)
        for (int i = 0; i < h->n; i++)
            h->in[i] = x[i] * w[i];
    else
        memcpy(h->in, x, (size_t)h->n * sizeof *x);
    fftw_execute(h->plan);
    for (int k = 0; k < h->nline; k++)
        X[k] = h->out[k]; /* fftw_complex is double complex once complex.h is in */
}

void acq_fft_free(acq_fft *h)
{
    if (!h)
        return;
    if (h->plan)
        fftw_destroy_plan(h->plan);
    fftw_free(h->in);
    fftw_free(h->out);
    free(h);
}

void acq_frf_average(int nrep, int nline, const double complex *F, const double complex *V,
                     double complex *h1, double complex *h2, double *coh, double *gff)
{
    for (int k = 0; k < nline; k++) {
        double ff = 0, vv = 0;
        double complex fv = 0;
        for (int r = 0; r < nrep; r++) {
            double complex f = F[r * nline + k], v = V[r * nline + k];
            ff += creal(f) * creal(f) + cimag(f) * cimag(f);
            vv += creal(v) * creal(v) + cimag(v) * cimag(v);
            fv += conj(f) * v;
        }
        ff /= (double)nrep;
        vv /= (double)nrep;
        fv /= (double)nrep;
        double afv = creal(fv) * creal(fv) + cimag(fv) * cimag(fv);
        h1[k] = ff > 0 ? fv / ff : 0;
        h2[k] = afv > 0 ? vv / conj(fv) : 0;
        coh[k] = ff > 0 && vv > 0 ? afv / (ff * vv) : 0;
        if (gff)
            gff[k] = ff;
    }
}

void acq_frf_jackknife(int nrep, int nline, const double complex *F, const double complex *V,
                       double *s1, double *s2)
{
    enum { MAXR = 64 };
    for (int k = 0; k < nline; k++) {
        s1[k] = s2[k] = 0;
        if (nrep < 2 || nrep > MAXR)
            continue;
        double ff = 0, vv = 0;
        double complex fv = 0, h1[MAXR], h2[MAXR], m1 = 0, m2 = 0;
        for (int r = 0; r < nrep; r++) {
            double complex f = F[r * nline + k], v = V[r * nline + k];
            ff += creal(f * conj(f)), vv += creal(v * conj(v)), fv += conj(f) * v;
        }
        int ok = 1;
        for (int r = 0; r < nrep && ok; r++) {
            double complex f = F[r * nline + k], v = V[r * nline + k];
            double a = ff - creal(f * conj(f)), b = vv - creal(v * conj(v));
            double complex c = fv - conj(f) * v;
            ok = a > 0 && cabs(c) > 0;
            if (ok)
                h1[r] = c / a, h2[r] = b / conj(c), m1 += h1[r], m2 += h2[r];
        }
        if (!ok)
            continue;
        m1 /= (double)nrep, m2 /= (double)nrep;
        double v1 = 0, v2 = 0;
        for (int r = 0; r < nrep; r++)
            v1 += creal((h1[r] - m1) * conj(h1[r] - m1)), v2 += creal((h2[r] - m2) * conj(h2[r] - m2));
        s1[k] = sqrt(v1 * (double)(nrep - 1) / (double)nrep);
        s2[k] = sqrt(v2 * (double)(nrep - 1) / (double)nrep);
    }
}

int acq_frf_mask(int nline, const double *gff, double rel_floor, int alias_line,
                    unsigned char *valid)
{
    double mx = 0;
    for (int k = 1; k < nline && k < alias_line; k++)
        if (gff[k] > mx)
            mx = gff[k];
    int nmask = 0;
    for (int k = 0; k < nline; k++) {
        valid[k] = k > 0 && k < alias_line && gff[k] >= rel_floor * mx && gff[k] > 0;
        nmask += !valid[k];
    }
    return nmask;
}

void acq_frf_convert(int nline, double df_hz, acq_quantity q, double delay_s,
                     double complex *H)
{
    int p = q == ACQ_VELOCITY ? 1 : q == ACQ_DISPLACEMENT ? 2 : 0;
    for (int k = 0; k < nline; k++) {
        double w = 2 * M_PI * df_hz * (double)k;
        double complex jw = I * w, f = 1;
        for (int i = 0; i < p; i++)
            f *= jw;
        if (delay_s != 0)
            f *= cexp(I * w * delay_s);
        H[k] *= f;
    }
}

void acq_frf_sigma(int nrep, int nline, const double complex *Hr, double *sigma)
{
    for (int k = 0; k < nline; k++) {
        if (nrep < 2) {
            sigma[k] = 0;
            continue;
        }
        double complex mean = 0;
        for (int r = 0; r < nrep; r++)
            mean += Hr[r * nline + k];
        mean /= (double)nrep;
        double s = 0;
        for (int r = 0; r < nrep; r++) {
            double complex d = Hr[r * nline + k] - mean;
            s += creal(d) * creal(d) + cimag(d) * cimag(d);
        }
        sigma[k] = sqrt(s / ((double)nrep * (double)(nrep - 1)));
    }
}

double acq_decay_ratio(const double *v, int n, double tail)
{
    int nt = (int)(tail * (double)n);
    if (nt < 1)
        nt = 1;
    double peak = 0, s = 0;
    for (int i = 0; i < n; i++)
        if (fabs(v[i]) > peak)
            peak = fabs(v[i]);
    for (int i = n - nt; i < n; i++)
        s += v[i] * v[i];
    return peak > 0 ? sqrt(s / (double)nt) / peak : 0;
}

void acq_exp_window(int n, double fs_hz, int i0, double tau_s, double *w)
{
    double a = 1.0 / (tau_s * fs_hz);
    for (int i = 0; i < n; i++)
        w[i] = exp(-((double)i - (double)i0) * a);
}
