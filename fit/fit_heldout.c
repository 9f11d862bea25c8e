/* fit_heldout.c - the held-out split and the noise floor (fit_heldout.h). */
#include "fit_heldout.h"

#include <stdlib.h>
#include <string.h>

#include "fit_calib.h"

void fit_heldout_free(fit_heldout *s)
{
    free(s->Htrain), free(s->Htest), free(s->coh_test), free(s->test_ok), free(s->floor_pt);
    free(s->floor_line);
    memset(s, 0, sizeof *s);
}

/* Coherence of the training repeats of point o (idx: [ntr] repeat rows) on
 * every line, from their transmissibilities over three adjacent lines. */
static void train_coherence(const fit_inputs *in, size_t o, const int *idx, int ntr, double *g)
{
    size_t nf = (size_t)in->nfreq, nr = (size_t)in->nrep;
    for (size_t k = 0; k < nf; k++) {
        double num = 0, den = 0;
        for (size_t j = k > 0 ? k - 1 : 0; j <= k + 1 && j < nf; j++) {
            double complex sum = 0;
            double pw = 0;
            for (int a = 0; a < ntr; a++) {
                double complex h = in->Hrep[(o * nr + (size_t)idx[a]) * nf + j];
                sum += h;
                pw += creal(h) * creal(h) + cimag(h) * cimag(h);
            }
            num += creal(sum) * creal(sum) + cimag(sum) * cimag(sum);
            den += ntr * pw;
        }
        /* a masked line (zero coherence in coherence.uff) stays unweighted */
        g[k] = den > 0 && in->coh[o * nf + k] > 0 ? num / den : 0;
    }
}

ema_status fit_heldout_make(const fit_inputs *in, double coh_max, fit_heldout *s,
                            ema_error *err)
{
    size_t np = (size_t)in->npoint, nf = (size_t)in->nfreq, nr = (size_t)in->nrep;
    memset(s, 0, sizeof *s);
    s->Htrain = malloc(np * nf * sizeof *s->Htrain);
    s->Htest = calloc(np * nf, sizeof *s->Htest);
    s->coh_test = malloc(np * nf * sizeof *s->coh_test);
    s->test_ok = calloc(np, 1);
    s->floor_pt = calloc(np, sizeof *s->floor_pt);
    s->floor_line = calloc(np * nf, sizeof *s->floor_line);
    if (!s->Htrain || !s->Htest || !s->coh_test || !s->test_ok || !s->floor_pt || !s->floor_line)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for the held-out split");
    memcpy(s->coh_test, in->coh, np * nf * sizeof *s->coh_test);
    double Fs = 0;
    for (size_t o = 0; o < np; o++) {
        int idx[FIT_MAX_REPEATS], n = 0;
        for (size_t r = 0; r < nr && n < FIT_MAX_REPEATS; r++)
            if (in->rep_ok[o * nr + r])
                idx[n++] = (int)r;
        if (n < 2) {
            memcpy(s->Htrain + o * nf, in->H + o * nf, nf * sizeof *s->Htrain);
            continue;
        }
        s->test_ok[o] = 1;
        s->ntest++;
        int ntr = n - 1, last = idx[n - 1];
        if (ntr >= 2)
            train_coherence(in, o, idx, ntr, s->coh_test + o * nf);
        double sw = 0, se = 0;
        for (size_t k = 0; k < nf; k++) {
            double complex sum = 0;
            for (int a = 0; a < ntr; a++)
                sum += in->Hrep[(o * nr + (size_t)idx[a]) * nf + k];
            s->Htrain[o * nf + k] = sum / ntr;
            s->Htest[o * nf + k] = in->Hrep[(o * nr + (size_t)last) * nf + k];
            double w = fit_coherence_weight(s->coh_test[o * nf + k], coh_max);
            double e = w * fit_log_misfit2(s->Htrain[o * nf + k], s->Htest[o * nf + k]) * ntr /
                       (ntr + 1.0);
            s->floor_line[o * nf + k] = e;
            se += e, sw += w;
        }
        s->floor_pt[o] = sw > 0 ? se / sw : 0;
        Fs += s->floor_pt[o];
    }
    if (s->ntest == 0)
        return ema_error_set(err, EMA_EDATA, NULL, 0,
                             "no point has two accepted repeats: nothing to hold out");
    s->F = Fs / s->ntest;
    return EMA_OK;
}
