/* acq_reject.c - dropout and moved-repeat statistics.
 *
 * Design.  Dropouts: an LDV speckle dropout replaces a few milliseconds of
 * the velocity signal by large, broadband garbage.  The first difference
 * suppresses the smooth structural response and keeps broadband content;
 * its windowed energy is compared, window by window, with the median of the
 * other repeats of the same point (which saw the same response), plus the
 * median noise floor so quiet stretches do not divide by ~0.  Ratios are
 * ~1 for clean repeats (the repeats differ by a few per cent in amplitude)
 * and 10^3..10^6 for a burst.
 * Moved repeats: the spider shifting its stance changes the transmissibility
 * (resonances move, amplitudes change); the repeat's relative distance to the
 * line-by-line median of the repeats is compared with the others' distances
 * (docs/algorithms.md section 1: drop a repeat more than 3x further than the
 * others) and with a session-wide robust floor, so random scatter among
 * three clean repeats is not taken for a move.
 */
#include "acq_reject.h"

#include <gsl/gsl_sort.h>
#include <gsl/gsl_statistics_double.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

struct acq_dropout {
    int n, nwin;
    int maxrep;
    double *energy;   /* energy: [maxrep][nwin] window energies */
    double *scratch;  /* scratch: [nwin] for medians */
    double *floor;    /* floor: [maxrep] noise floor per repeat */
};

ema_status acq_dropout_create(int nframes, int maxrep, acq_dropout **out, ema_error *err)
{
    *out = NULL;
    if (nframes < 2 * ACQ_DROPOUT_WINDOW || maxrep < 1)
        return ema_error_set(err, EMA_EARG, NULL, 0, "acq_dropout_create: %d frames", nframes);
    acq_dropout *h = calloc(1, sizeof *h);
    if (!h)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    h->n = nframes;
    h->nwin = (nframes - 1) / ACQ_DROPOUT_WINDOW;
    h->maxrep = maxrep;
    h->energy = malloc((size_t)maxrep * (size_t)h->nwin * sizeof *h->energy);
    h->scratch = malloc((size_t)(h->nwin > maxrep ? h->nwin : maxrep) * sizeof(double));
    h->floor = malloc((size_t)maxrep * sizeof *h->floor);
    if (!h->energy || !h->scratch || !h->floor) {
        acq_dropout_free(h);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
    }
    *out = h;
    return EMA_OK;
}

void acq_dropout_free(acq_dropout *h)
{
    if (!h)
        return;
    free(h->energy);
    free(h->scratch);
    free(h->floor);
    free(h);
}

/* Median of x[n], which gsl_stats_median reorders: work on a copy. */
static double median_copy(const double *x, int n, double *scratch)
{
    memcpy(scratch, x, (size_t)n * sizeof *x);
    return gsl_stats_median(scratch, 1, (size_t)n);
}

void acq_dropout_run(acq_dropout *h, int nrep, const double *const *v, double *stat)
{
    if (nrep > h->maxrep)
        nrep = h->maxrep;
    if (nrep < 2) {
        for (int r = 0; r < nrep; r++)
            stat[r] = 0;
        return;
    }
    for (int r = 0; r < nrep; r++) {
        double *e = h->energy + (size_t)r * (size_t)h->nwin;
        for (int w = 0; w < h->nwin; w++) {
            double s = 0;
            const double *x = v[r] + (size_t)w * ACQ_DROPOUT_WINDOW;
            for (int i = 0; i < ACQ_DROPOUT_WINDOW; i++) {
                double d = x[i + 1] - x[i];
                s += d * d;
            }
            e[w] = s / ACQ_DROPOUT_WINDOW;
        }
        h->floor[r] = median_copy(e, h->nwin, h->scratch);
    }
    double noise = median_copy(h->floor, nrep, h->scratch);
    for (int r = 0; r < nrep; r++) {
        double worst = 0;
        for (int w = 0; w < h->nwin; w++) {
            size_t m = 0;
            for (int q = 0; q < nrep; q++)
                if (q != r)
                    h->scratch[m++] = h->energy[(size_t)q * (size_t)h->nwin + (size_t)w];
            /* with one other repeat its value is the reference; with more,
             * their median, so a second burst elsewhere cannot mask this one */
            double ref = m == 1 ? h->scratch[0] : gsl_stats_median(h->scratch, 1, m);
            double ratio = h->energy[(size_t)r * (size_t)h->nwin + (size_t)w] / (ref + noise);
            if (ratio > worst)
                worst = ratio;
        }
        stat[r] = worst;
    }
}

enum { ACQ_MAX_MEDIAN_REP = 64 };

void acq_moved_distance(int nrep, int nline, const double complex *Hr,
                        const unsigned char *valid, int lo, int hi, double *d)
{
    double re[ACQ_MAX_MEDIAN_REP], im[ACQ_MAX_MEDIAN_REP];
    double num[ACQ_MAX_MEDIAN_REP] = {0}, den = 0;
    if (nrep > ACQ_MAX_MEDIAN_REP)
        nrep = ACQ_MAX_MEDIAN_REP;
    if (hi > nline)
        hi = nline;
    for (int k = lo < 0 ? 0 : lo; k < hi; k++) {
        if (!valid[k])
            continue;
        for (int r = 0; r < nrep; r++) {
            re[r] = creal(Hr[(size_t)r * (size_t)nline + (size_t)k]);
            im[r] = cimag(Hr[(size_t)r * (size_t)nline + (size_t)k]);
        }
        gsl_sort(re, 1, (size_t)nrep);
        gsl_sort(im, 1, (size_t)nrep);
        double complex med = gsl_stats_median_from_sorted_data(re, 1, (size_t)nrep) +
                             I * gsl_stats_median_from_sorted_data(im, 1, (size_t)nrep);
        den += creal(med) * creal(med) + cimag(med) * cimag(med);
        for (int r = 0; r < nrep; r++) {
            double complex e = Hr[(size_t)r * (size_t)nline + (size_t)k] - med;
            num[r] += creal(e) * creal(e) + cimag(e) * cimag(e);
        }
    }
    for (int r = 0; r < nrep; r++)
        d[r] = den > 0 ? sqrt(num[r] / den) : 0;
}

int acq_moved_pick(int nrep, const double *d, double ratio, double floor, double *ratio_out)
{
    *ratio_out = 0;
    if (nrep < 3)
        return -1;
    int worst = 0;
    for (int r = 1; r < nrep; r++)
        if (d[r] > d[worst])
            worst = r;
    double next = 0;
    for (int r = 0; r < nrep; r++)
        if (r != worst && d[r] > next)
            next = d[r];
    double q = next > 0 ? d[worst] / next : (d[worst] > 0 ? HUGE_VAL : 0);
    *ratio_out = isfinite(q) ? q : 1e300;
    return (q > ratio && d[worst] > floor) ? worst : -1;
}

double acq_robust_stats(const double *x, int n, double *scratch, double *scale)
{
    if (n <= 0) {
        *scale = 0;
        return 0;
    }
    size_t un = (size_t)n;
    memcpy(scratch, x, un * sizeof *x);
    gsl_sort(scratch, 1, un);
    double med = gsl_stats_median_from_sorted_data(scratch, 1, un);
    for (int i = 0; i < n; i++)
        scratch[i] = fabs(x[i] - med);
    gsl_sort(scratch, 1, un);
    *scale = 1.4826 * gsl_stats_median_from_sorted_data(scratch, 1, un);
    return med;
}
