/* diag_nulltest.c - the null distribution of each candidate's held-out
 * gain for one diagnosis (diag_null.h does the linear algebra): the
 * calibrated baseline's and candidates' Jacobians at their optima and the
 * measured repeat noise, drawn as a wild bootstrap of the repeats.
 * docs/diagnosis.md "Decision rule".
 */
#include "diag_impl.h"
#include "diag_null.h"

#include <complex.h>
#include <math.h>
#include <stdlib.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

int diag_null_replicates(const diag_params *p)
{
    return p->null_replicates > 0 ? p->null_replicates : 1;
}

/* The measured repeat noise for the null distribution (a wild bootstrap):
 * each point's repeats about their mean, as complex log deviations scaled
 * by sqrt(n / (n - 1)) so that one draw has one repeat's variance.  A
 * replicate's training mean at point o averages ntr_o draws, its test
 * repeat is one draw; a draw is a random repeat's deviation with a random
 * sign, so each draw keeps the correlation of the noise across lines
 * (trigger jitter, a slightly moved spot) that independent Gaussians would
 * lose.  Points with a single repeat get Gaussian noise at the mean level
 * of the others. */
typedef struct {
    size_t np, nf, nr;
    double wH;
    int ntest;
    const int *row;        /* [np][nf] fit row of the real part, -1 unused */
    const int *trow;       /* [np][nf] test row of the real part, -1 unused */
    const double *w;       /* [np][nf] line weights of the fits (the training data's) */
    const double *wt;      /* [np][nf] line weights of the held-out error (fit_heldout.h) */
    const double *Wt;      /* [np] their sums */
    const int *ntr;        /* [np] training repeats */
    const int *ndev;       /* [np] deviations available (0: Gaussian) */
    const double complex *dev; /* [np][nr][nf] */
    double vmean;          /* Gaussian level: complex variance x weight */
} wild_noise;

static double gauss(void *rng)
{
    double u = diag_null_uniform(rng), v = diag_null_uniform(rng);
    return sqrt(-2 * log(1 - u)) * cos(2 * M_PI * v);
}

/* One draw of point o's noise at every line into d [nf]. */
static void wild_one(const wild_noise *wn, size_t o, void *rng, double complex *d)
{
    int n = wn->ndev[o];
    if (n == 0) {
        for (size_t k = 0; k < wn->nf; k++) {
            double w = wn->w[o * wn->nf + k];
            double sd = w > 0 ? sqrt(wn->vmean / (2 * w)) : 0;
            d[k] = sd * gauss(rng) + I * sd * gauss(rng);
        }
        return;
    }
    size_t r = (size_t)(diag_null_uniform(rng) * n);
    double sg = diag_null_uniform(rng) < 0.5 ? -1 : 1;
    const double complex *src = wn->dev + (o * wn->nr + (r < (size_t)n ? r : (size_t)n - 1)) * wn->nf;
    for (size_t k = 0; k < wn->nf; k++)
        d[k] = sg * src[k];
}

static void wild_draw(void *user, void *rng, double *z_fit, double *z_test)
{
    const wild_noise *wn = user;
    double complex acc[4096], d[4096];
    for (size_t o = 0; o < wn->np; o++) {
        for (size_t k = 0; k < wn->nf; k++)
            acc[k] = 0;
        for (int t = 0; t < wn->ntr[o]; t++) {
            wild_one(wn, o, rng, d);
            for (size_t k = 0; k < wn->nf; k++)
                acc[k] += d[k] / wn->ntr[o];
        }
        wild_one(wn, o, rng, d); /* the test repeat (used where the point has one) */
        for (size_t k = 0; k < wn->nf; k++) {
            size_t i = o * wn->nf + k;
            double sw = sqrt(wn->w[i]);
            if (wn->row[i] >= 0) {
                z_fit[wn->row[i]] = wn->wH * sw * creal(acc[k]);
                z_fit[wn->row[i] + 1] = wn->wH * sw * cimag(acc[k]);
            }
            if (wn->trow[i] >= 0) {
                double sc = sqrt(wn->wt[i] / (wn->Wt[o] * wn->ntest));
                z_test[wn->trow[i]] = sc * creal(d[k]);
                z_test[wn->trow[i] + 1] = sc * cimag(d[k]);
            }
        }
    }
}

ema_status diag_null_test(const diag_params *p, const fit_inputs *in, const diag_split *s,
                          const model_run *base, model_run *cand, ema_error *err)
{
    int nres, pb;
    const double *Jb = fit_calib_optimum_jacobian(base->c, &nres, &pb);
    size_t np = (size_t)in->npoint, nf = (size_t)in->nfreq, nr = (size_t)in->nrep;
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++)
        cand[ci].pval = 1, cand[ci].null_q = cand[ci].null_mean = 0;
    if (!Jb)
        return ema_error_set(err, EMA_EARG, NULL, 0, "null distribution: baseline not fitted");
    if (nf > 4096)
        return ema_error_set(err, EMA_ERANGE, NULL, 0, "null distribution: %zu lines, at most 4096",
                             nf);
    double *w = calloc(np * nf, sizeof *w);
    double *Wt = calloc(np, sizeof *Wt), *wt = calloc(np * nf, sizeof *wt);
    int *ntr = calloc(np, sizeof *ntr), *ndev = calloc(np, sizeof *ndev);
    int *row = malloc(np * nf * sizeof *row), *trowp = malloc(np * nf * sizeof *trowp);
    double complex *dev = calloc(np * (nr ? nr : 1) * nf, sizeof *dev);
    double *sd_fit = calloc((size_t)nres, sizeof *sd_fit);
    int *trow = malloc(2 * np * nf * sizeof *trow);
    double *tscale = malloc(2 * np * nf * sizeof *tscale), *tsd = calloc(2 * np * nf, sizeof *tsd);
    int nrep = diag_null_replicates(p);
    double *gains = malloc((size_t)DIAG_NCANDIDATES * nrep * sizeof *gains);
    diag_null_candidate nc[DIAG_NCANDIDATES];
    int idx[DIAG_NCANDIDATES], ncand = 0;
    ema_status st = EMA_OK;
    if (!w || !Wt || !wt || !ntr || !ndev || !row || !trowp || !dev || !sd_fit || !trow || !tscale || !tsd ||
        !gains) {
        st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for the null distribution");
        goto out;
    }
    double vs = 0;
    int nv = 0;
    for (size_t o = 0; o < np; o++) {
        int n = 0, lines = 0;
        for (size_t r = 0; r < nr; r++)
            n += in->rep_ok[o * nr + r] != 0;
        ntr[o] = s->test_ok[o] ? n - 1 : (n > 0 ? n : 1);
        for (size_t k = 0; k < nf; k++) {
            w[o * nf + k] = fit_coherence_weight(in->coh[o * nf + k], p->calib.coh_max);
            wt[o * nf + k] = fit_coherence_weight(s->coh_test[o * nf + k], p->calib.coh_max);
            Wt[o] += wt[o * nf + k];
            lines += wt[o * nf + k] > 0;
        }
        if (s->test_ok[o] && lines > 0)
            vs += s->floor_pt[o] * Wt[o] / lines, nv++;
        if (n < 2)
            continue;
        /* centred log deviations of the accepted repeats */
        for (size_t k = 0; k < nf; k++) {
            double complex mean = 0, dl[64];
            int m = 0;
            for (size_t r = 0; r < nr && m < 64; r++)
                if (in->rep_ok[o * nr + r]) {
                    double complex h = in->Hrep[(o * nr + r) * nf + k], hm = in->H[o * nf + k];
                    dl[m] = (h != 0 && hm != 0) ? clog(h / hm) : 0;
                    mean += dl[m++];
                }
            mean /= m;
            for (int r = 0; r < m; r++)
                dev[(o * nr + (size_t)r) * nf + k] = (dl[r] - mean) * sqrt(m / (m - 1.0));
            ndev[o] = m;
        }
    }
    double wH = base->r->frf_weight;
    int nt = 0;
    for (size_t o = 0; o < np; o++)
        for (size_t k = 0; k < nf; k++) {
            size_t i = o * nf + k;
            row[i] = fit_calib_frf_row(base->c, (int)o, (int)k);
            trowp[i] = -1;
            if (row[i] < 0 || !(w[i] > 0)) {
                row[i] = -1;
                continue;
            }
            sd_fit[row[i]] = sd_fit[row[i] + 1] = 1; /* marks the rows with noise */
            if (!s->test_ok[o] || !(Wt[o] > 0) || !(wt[i] > 0))
                continue;
            trowp[i] = nt;
            for (int part = 0; part < 2; part++) {
                trow[nt] = row[i] + part;
                tscale[nt] = sqrt(wt[i] / w[i]) / (wH * sqrt(Wt[o] * s->ntest));
                nt++;
            }
        }
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++) {
        int cr, pc;
        const double *Jc = cand[ci].st == EMA_OK ? fit_calib_optimum_jacobian(cand[ci].c, &cr, &pc) : NULL;
        if (!Jc || cr != nres)
            continue;
        nc[ncand] = (diag_null_candidate){pc, Jc, pc - pb};
        idx[ncand++] = ci;
    }
    wild_noise wn = {np, nf, nr, wH, s->ntest, row, trowp, w, wt, Wt, ntr, ndev, dev,
                     nv ? vs / nv : 0};
    diag_null_problem pr = {nres, pb, Jb, sd_fit, nt, trow, tscale, tsd, wild_draw, &wn};
    if ((st = diag_null_gains(&pr, ncand, nc, nrep, p->null_seed, gains, err)) != EMA_OK)
        goto out;
    for (int k = 0; k < ncand; k++) {
        model_run *mr = &cand[idx[k]];
        const double *g = gains + (size_t)k * nrep;
        double mean = 0;
        for (int r = 0; r < nrep; r++)
            mean += g[r] / nrep;
        mr->pval = diag_null_pvalue(g, nrep, base->E_test - mr->E_test);
        mr->null_q = diag_null_quantile(g, nrep, 1 - p->alpha / DIAG_NCANDIDATES);
        mr->null_mean = mean;
    }
out:
    free(w), free(Wt), free(wt), free(ntr), free(ndev), free(row), free(trowp), free(dev), free(sd_fit);
    free(trow), free(tscale), free(tsd), free(gains);
    return st;
}
