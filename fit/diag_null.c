/* diag_null.c - the linearised parametric bootstrap of the held-out gain.
 *
 * Design.  With z the training noise in the fit rows and t the test
 * noise in the test rows, a weighted least-squares fit linearised at the
 * truth moves its fit rows by P z, P the orthogonal projector onto the
 * span of its Jacobian (the rows are already weighted, so this is what
 * the calibration's Gauss-Newton step does).  The held-out residual of
 * test row i is then  s_i (P z)_{row i} - t_i.  For the baseline P = U_b
 * U_b^T (U_b an orthonormal basis of J_b from its SVD); a candidate adds
 * U_e, the leading `extra` left singular vectors of J_c with the span of
 * J_b removed, so its projector U_b U_b^T + U_e U_e^T contains the
 * baseline's exactly: a candidate that adds nothing gains nothing.  Only
 * rows with noise enter U^T z, so a replicate costs O(rows x (p_b + k)).
 */
#include "diag_null.h"

#include <gsl/gsl_errno.h>
#include <gsl/gsl_linalg.h>
#include <gsl/gsl_randist.h>
#include <gsl/gsl_rng.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Singular values below this fraction of the largest span no direction. */
static const double RANK_TOL = 1e-9;

/* Orthonormal basis of the columns of A [n][p] (row-major): U [n][*rank]
 * (malloc'd, row-major with stride *rank), the columns of the at most
 * max_cols largest singular values above tol_abs (or RANK_TOL of the
 * largest when tol_abs <= 0). */
static ema_status basis(const double *A, int n, int p, int max_cols, double tol_abs, double **U,
                        int *rank, ema_error *err)
{
    *U = NULL;
    *rank = 0;
    if (p == 0 || max_cols <= 0)
        return EMA_OK;
    gsl_matrix *M = gsl_matrix_alloc((size_t)n, (size_t)p);
    gsl_matrix *V = gsl_matrix_alloc((size_t)p, (size_t)p);
    gsl_vector *S = gsl_vector_alloc((size_t)p), *w = gsl_vector_alloc((size_t)p);
    ema_status st = EMA_OK;
    if (!M || !V || !S || !w) {
        st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for the null distribution");
        goto out;
    }
    memcpy(M->data, A, (size_t)n * p * sizeof(double));
    if (gsl_linalg_SV_decomp(M, V, S, w) != GSL_SUCCESS) {
        st = ema_error_set(err, EMA_ENUMERIC, NULL, 0, "null distribution: SVD failed");
        goto out;
    }
    double smax = gsl_vector_get(S, 0), tol = tol_abs > 0 ? tol_abs : RANK_TOL * smax;
    int r = 0;
    while (r < p && r < max_cols && gsl_vector_get(S, (size_t)r) > tol && smax > 0)
        r++;
    if (r > 0) {
        *U = malloc((size_t)n * r * sizeof **U);
        if (!*U) {
            st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for the null distribution");
            goto out;
        }
        for (int i = 0; i < n; i++)
            for (int j = 0; j < r; j++)
                (*U)[(size_t)i * r + j] = gsl_matrix_get(M, (size_t)i, (size_t)j);
    }
    *rank = r;
out:
    gsl_matrix_free(M), gsl_matrix_free(V), gsl_vector_free(S), gsl_vector_free(w);
    return st;
}

/* The directions of Jc [n][pc] outside span(Ub [n][rb]): at most `extra`,
 * above RANK_TOL of Jc's own scale. */
static ema_status extra_basis(const double *Ub, int rb, const double *Jc, int n, int pc, int extra,
                              double **Ue, int *re, ema_error *err)
{
    *Ue = NULL;
    *re = 0;
    if (extra <= 0 || pc <= 0)
        return EMA_OK;
    double *R = malloc((size_t)n * pc * sizeof *R), *a = malloc((size_t)(rb > 0 ? rb : 1) * sizeof *a);
    if (!R || !a) {
        free(R), free(a);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for the null distribution");
    }
    double fro = 0;
    for (size_t i = 0; i < (size_t)n * pc; i++)
        fro += Jc[i] * Jc[i];
    for (int j = 0; j < pc; j++) {
        for (int q = 0; q < rb; q++) {
            double s = 0;
            for (int i = 0; i < n; i++)
                s += Ub[(size_t)i * rb + q] * Jc[(size_t)i * pc + j];
            a[q] = s;
        }
        for (int i = 0; i < n; i++) {
            double s = Jc[(size_t)i * pc + j];
            for (int q = 0; q < rb; q++)
                s -= Ub[(size_t)i * rb + q] * a[q];
            R[(size_t)i * pc + j] = s;
        }
    }
    ema_status st = basis(R, n, pc, extra, RANK_TOL * sqrt(fro), Ue, re, err);
    free(R), free(a);
    return st;
}

ema_status diag_null_gains(const diag_null_problem *pr, int ncand, const diag_null_candidate *c,
                           int nrep, unsigned long seed, double *gains, ema_error *err)
{
    if (pr->nrow < 1 || pr->pb < 1 || pr->ntest < 1 || nrep < 1 || ncand < 0 || pr->pb > pr->nrow)
        return ema_error_set(err, EMA_EARG, NULL, 0,
                             "null distribution: %d rows, %d parameters, %d test rows, %d "
                             "replicates",
                             pr->nrow, pr->pb, pr->ntest, nrep);
    for (int t = 0; t < pr->ntest; t++)
        if (pr->test_row[t] < 0 || pr->test_row[t] >= pr->nrow)
            return ema_error_set(err, EMA_EARG, NULL, 0, "null distribution: test row %d -> %d",
                                 t, pr->test_row[t]);
    gsl_set_error_handler_off();
    int n = pr->nrow, nt = pr->ntest, rb = 0;
    double *Ub = NULL;
    double **Ue = calloc((size_t)(ncand > 0 ? ncand : 1), sizeof *Ue);
    int *re = calloc((size_t)(ncand > 0 ? ncand : 1), sizeof *re);
    int *noisy = malloc((size_t)n * sizeof *noisy);
    double *z = calloc((size_t)n, sizeof *z), *db = malloc((size_t)nt * sizeof *db);
    double *zt = malloc((size_t)nt * sizeof *zt);
    double *a = malloc((size_t)(pr->pb + 1) * sizeof *a);
    double *e = malloc((size_t)(n + 1) * sizeof *e);
    gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
    ema_status st = EMA_OK;
    if (!Ue || !re || !noisy || !z || !db || !zt || !a || !e || !rng) {
        st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for the null distribution");
        goto out;
    }
    if ((st = basis(pr->Jb, n, pr->pb, pr->pb, 0, &Ub, &rb, err)) != EMA_OK)
        goto out;
    for (int k = 0; k < ncand && st == EMA_OK; k++) {
        int ex = c[k].extra < c[k].pc ? c[k].extra : c[k].pc;
        st = extra_basis(Ub, rb, c[k].Jc, n, c[k].pc, ex, &Ue[k], &re[k], err);
    }
    if (st != EMA_OK)
        goto out;
    int nn = 0;
    for (int i = 0; i < n; i++)
        if (pr->sd_fit[i] > 0)
            noisy[nn++] = i;
    gsl_rng_set(rng, seed);
    for (int r = 0; r < nrep; r++) {
        if (pr->draw)
            pr->draw(pr->draw_user, rng, z, zt);
        else {
            for (int q = 0; q < nn; q++)
                z[noisy[q]] = pr->sd_fit[noisy[q]] * gsl_ran_gaussian_ziggurat(rng, 1.0);
            for (int t = 0; t < nt; t++)
                zt[t] = pr->test_sd[t] * gsl_ran_gaussian_ziggurat(rng, 1.0);
        }
        for (int j = 0; j < rb; j++)
            a[j] = 0;
        for (int q = 0; q < nn; q++) {
            const double *u = Ub + (size_t)noisy[q] * rb;
            for (int j = 0; j < rb; j++)
                a[j] += u[j] * z[noisy[q]];
        }
        double Eb = 0;
        for (int t = 0; t < nt; t++) {
            const double *u = Ub + (size_t)pr->test_row[t] * rb;
            double y = 0;
            for (int j = 0; j < rb; j++)
                y += u[j] * a[j];
            db[t] = pr->test_scale[t] * y - zt[t];
            Eb += db[t] * db[t];
        }
        for (int k = 0; k < ncand; k++) {
            int rk = re[k];
            double Ec = 0;
            for (int j = 0; j < rk; j++)
                e[j] = 0;
            for (int q = 0; q < nn && rk > 0; q++) {
                const double *u = Ue[k] + (size_t)noisy[q] * rk;
                for (int j = 0; j < rk; j++)
                    e[j] += u[j] * z[noisy[q]];
            }
            for (int t = 0; t < nt; t++) {
                double y = 0;
                if (rk > 0) {
                    const double *u = Ue[k] + (size_t)pr->test_row[t] * rk;
                    for (int j = 0; j < rk; j++)
                        y += u[j] * e[j];
                }
                double d = db[t] + pr->test_scale[t] * y;
                Ec += d * d;
            }
            gains[(size_t)k * nrep + r] = Eb - Ec;
        }
    }
out:
    for (int k = 0; Ue && k < ncand; k++)
        free(Ue[k]);
    free(Ue), free(re), free(noisy), free(z), free(db), free(zt), free(a), free(e), free(Ub);
    gsl_rng_free(rng);
    return st;
}

double diag_null_uniform(void *rng)
{
    return gsl_rng_uniform(rng);
}

double diag_null_pvalue(const double *g, int n, double observed)
{
    int above = 0;
    for (int i = 0; i < n; i++)
        above += g[i] >= observed;
    return (1.0 + above) / (n + 1.0);
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

double diag_null_quantile(const double *g, int n, double q)
{
    if (n < 1)
        return NAN;
    double *s = malloc((size_t)n * sizeof *s);
    if (!s)
        return NAN;
    memcpy(s, g, (size_t)n * sizeof *s);
    qsort(s, (size_t)n, sizeof *s, cmp_double);
    double x = q * (n - 1);
    int i = (int)floor(x);
    double v = i + 1 < n ? s[i] + (x - i) * (s[i + 1] - s[i]) : s[n - 1];
    free(s);
    return v;
}
