/* test_diag_null.c - the null distribution of a candidate's held-out gain
 * (fit/diag_null.c) against explicit least-squares refits of every
 * replicate, and the calibration of its p-values when the baseline is the
 * truth. */
#include <gsl/gsl_multifit.h>
#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>
#include <string.h>

#include "diag_null.h"
#include "ema_pool.h"
#include "harness.h"

enum { NROW = 240, NTEST = 120, PB = 3, NX = 2, PC = PB + NX };

/* The slow reference: fit columns J [NROW][p] to z by explicit weighted
 * least squares (the rows are already weighted) and return the fitted rows
 * in fit [NROW]. */
static void refit(const double *J, int p, const double *z, double *fit)
{
    gsl_matrix *X = gsl_matrix_alloc(NROW, (size_t)p), *cov = gsl_matrix_alloc((size_t)p, (size_t)p);
    gsl_vector *y = gsl_vector_alloc(NROW), *c = gsl_vector_alloc((size_t)p);
    gsl_multifit_linear_workspace *w = gsl_multifit_linear_alloc(NROW, (size_t)p);
    double chi2;
    for (int i = 0; i < NROW; i++) {
        gsl_vector_set(y, (size_t)i, z[i]);
        for (int j = 0; j < p; j++)
            gsl_matrix_set(X, (size_t)i, (size_t)j, J[i * p + j]);
    }
    gsl_multifit_linear(X, y, c, cov, &chi2, w);
    for (int i = 0; i < NROW; i++) {
        double s = 0;
        for (int j = 0; j < p; j++)
            s += J[i * p + j] * gsl_vector_get(c, (size_t)j);
        fit[i] = s;
    }
    gsl_multifit_linear_free(w);
    gsl_matrix_free(X), gsl_matrix_free(cov);
    gsl_vector_free(y), gsl_vector_free(c);
}

/* Held-out error of fitted rows `fit` against test noise zt. */
static double heldout(const double *fit, const int *trow, const double *scale, const double *zt)
{
    double e = 0;
    for (int t = 0; t < NTEST; t++) {
        double d = scale[t] * fit[trow[t]] - zt[t];
        e += d * d;
    }
    return e;
}

int main(void)
{
    uint64_t rng = th_seed("test_diag_null", 11);
    static double Jb[NROW * PB], Jc[NROW * PC], Jr[NROW * PC], sd[NROW], tscale[NTEST], tsd[NTEST];
    int trow[NTEST];
    for (int i = 0; i < NROW; i++) {
        /* the first 20 rows are noiseless (like the modal block) */
        sd[i] = i < 20 ? 0 : 0.5 + th_rand_uniform(&rng);
        for (int j = 0; j < PB; j++)
            Jb[i * PB + j] = th_rand_normal(&rng);
    }
    for (int t = 0; t < NTEST; t++) {
        trow[t] = 20 + t; /* half of the noisy rows are also held out */
        tscale[t] = 0.1 + th_rand_uniform(&rng);
        tsd[t] = 0.2 + th_rand_uniform(&rng);
    }
    /* the candidate: the baseline's columns recombined (its own parameters)
     * plus NX new directions */
    for (int i = 0; i < NROW; i++) {
        for (int j = 0; j < PB; j++) {
            double s = 0;
            for (int q = 0; q < PB; q++)
                s += Jb[i * PB + q] * (q == j ? 2.0 : 0.3 * (q + 1) * (j + 1));
            Jc[i * PC + j] = s;
        }
        for (int j = PB; j < PC; j++)
            Jc[i * PC + j] = th_rand_normal(&rng);
    }
    diag_null_problem pr = {NROW, PB, Jb, sd, NTEST, trow, tscale, tsd, NULL, NULL};
    enum { NREP = 200 };
    static double g[NREP], g0[NREP];
    diag_null_candidate cand = {PC, Jc, NX};
    ema_error err;
    unsigned long seed = 4242;
    CHECK(diag_null_gains(&pr, 1, &cand, NREP, seed, g, &err) == EMA_OK, "null gains computed");

    /* replay the same noise (same generator, order: fit rows with noise,
     * then test rows) and refit explicitly */
    gsl_rng *r = gsl_rng_alloc(gsl_rng_mt19937);
    gsl_rng_set(r, seed);
    double maxdiff = 0, scale = 0;
    static double z[NROW], zt[NTEST], fb[NROW], fc[NROW];
    for (int k = 0; k < NREP; k++) {
        for (int i = 0; i < NROW; i++)
            z[i] = sd[i] > 0 ? sd[i] * gsl_ran_gaussian_ziggurat(r, 1.0) : 0;
        for (int t = 0; t < NTEST; t++)
            zt[t] = tsd[t] * gsl_ran_gaussian_ziggurat(r, 1.0);
        refit(Jb, PB, z, fb);
        refit(Jc, PC, z, fc);
        double ref = heldout(fb, trow, tscale, zt) - heldout(fc, trow, tscale, zt);
        maxdiff = fmax(maxdiff, fabs(ref - g[k]));
        scale = fmax(scale, fabs(ref));
    }
    gsl_rng_free(r);
    CHECK(maxdiff <= 1e-9 * scale, "%d replicates equal explicit refits of baseline and candidate "
                                   "(largest difference %.3g of %.3g)", NREP, maxdiff, scale);
    double mean = 0;
    for (int k = 0; k < NREP; k++)
        mean += g[k] / NREP;
    CHECK(mean < 0, "on noise alone extra parameters lose on held-out data on average (mean "
                    "gain %.4g)", mean);

    /* the same gains, bit for bit, on one thread and on three (NREP is no
     * multiple of the replicates a task or a draw takes at a time) */
    static double g1[NREP], g3[NREP];
    ema_threads_set(1);
    CHECK(diag_null_gains(&pr, 1, &cand, NREP, seed, g1, &err) == EMA_OK, "null on one thread");
    ema_threads_set(3);
    CHECK(diag_null_gains(&pr, 1, &cand, NREP, seed, g3, &err) == EMA_OK, "null on three threads");
    ema_threads_set(0);
    CHECK(memcmp(g1, g, sizeof g) == 0 && memcmp(g3, g, sizeof g) == 0,
          "null gains identical with 1, 3 and the default threads");

    /* the baseline's own columns, recombined, add nothing */
    for (int i = 0; i < NROW; i++)
        for (int j = 0; j < PC; j++)
            Jr[i * PC + j] = j < PB ? Jc[i * PC + j] : Jc[i * PC + (j - PB)];
    diag_null_candidate same = {PC, Jr, 0};
    CHECK(diag_null_gains(&pr, 1, &same, NREP, seed, g0, &err) == EMA_OK, "null of a candidate "
                                                                           "without extra "
                                                                           "directions");
    double gmax = 0;
    for (int k = 0; k < NREP; k++)
        gmax = fmax(gmax, fabs(g0[k]));
    CHECK(gmax < 1e-12, "a candidate spanning only the baseline gains nothing (|gain| <= %.3g)",
          gmax);

    /* calibration: data made by the baseline plus noise; the p-value of the
     * explicit refits' gain against the null must be uniform */
    enum { NTRIAL = 300, NREP2 = 400 };
    static double g2[NREP2];
    CHECK(diag_null_gains(&pr, 1, &cand, NREP2, 99, g2, &err) == EMA_OK, "reference null");
    int below5 = 0, below20 = 0;
    gsl_rng *r2 = gsl_rng_alloc(gsl_rng_mt19937);
    gsl_rng_set(r2, 7 + (unsigned long)(rng & 0xffff));
    for (int trial = 0; trial < NTRIAL; trial++) {
        for (int i = 0; i < NROW; i++)
            z[i] = sd[i] > 0 ? sd[i] * gsl_ran_gaussian(r2, 1.0) : 0;
        for (int t = 0; t < NTEST; t++)
            zt[t] = tsd[t] * gsl_ran_gaussian(r2, 1.0);
        refit(Jb, PB, z, fb);
        refit(Jc, PC, z, fc);
        double obs = heldout(fb, trow, tscale, zt) - heldout(fc, trow, tscale, zt);
        double pv = diag_null_pvalue(g2, NREP2, obs);
        below5 += pv <= 0.05;
        below20 += pv <= 0.20;
    }
    gsl_rng_free(r2);
    /* binomial 300 x 0.05: mean 15, sd 3.8; 300 x 0.2: mean 60, sd 6.9 */
    CHECK(below5 >= 4 && below5 <= 28, "p <= 0.05 in %d of %d null sessions (expected 15)", below5,
          NTRIAL);
    CHECK(below20 >= 38 && below20 <= 82, "p <= 0.20 in %d of %d null sessions (expected 60)",
          below20, NTRIAL);

    /* helpers */
    double v[5] = {3, 1, 2, 5, 4};
    CHECK_CLOSE(diag_null_quantile(v, 5, 0.5), 3, 1e-12, "median of 1..5");
    CHECK_CLOSE(diag_null_quantile(v, 5, 1.0), 5, 1e-12, "top quantile is the largest");
    CHECK_CLOSE(diag_null_pvalue(v, 5, 4.5), 2.0 / 6, 1e-12, "p-value counts the observation");
    CHECK(diag_null_gains(&pr, 1, &cand, 0, seed, g, &err) == EMA_EARG,
          "zero replicates are refused: %s", err.message);
    return th_done();
}
