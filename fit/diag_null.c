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

#include "ema_pool.h"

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
 * above RANK_TOL of Jc's own scale.  The products run row by row (Ub and
 * Jc are row-major and megabytes), each sum over the rows in their order. */
static ema_status extra_basis(const double *Ub, int rb, const double *Jc, int n, int pc, int extra,
                              double **Ue, int *re, ema_error *err)
{
    *Ue = NULL;
    *re = 0;
    if (extra <= 0 || pc <= 0)
        return EMA_OK;
    /* A [pc][rb] = Jc^T Ub, column j of Jc in Ub's basis */
    double *R = malloc((size_t)n * pc * sizeof *R);
    double *A = calloc((size_t)pc * (rb > 0 ? rb : 1), sizeof *A);
    if (!R || !A) {
        free(R), free(A);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for the null distribution");
    }
    double fro = 0;
    for (size_t i = 0; i < (size_t)n * pc; i++)
        fro += Jc[i] * Jc[i];
    for (int i = 0; i < n; i++) {
        const double *ub = Ub + (size_t)i * rb, *jc = Jc + (size_t)i * pc;
        for (int j = 0; j < pc; j++) {
            double *aj = A + (size_t)j * rb, x = jc[j];
            for (int q = 0; q < rb; q++)
                aj[q] += ub[q] * x;
        }
    }
    for (int i = 0; i < n; i++) {
        const double *ub = Ub + (size_t)i * rb, *jc = Jc + (size_t)i * pc;
        for (int j = 0; j < pc; j++) {
            const double *aj = A + (size_t)j * rb;
            double s = jc[j];
            for (int q = 0; q < rb; q++)
                s -= ub[q] * aj[q];
            R[(size_t)i * pc + j] = s;
        }
    }
    ema_status st = basis(R, n, pc, extra, RANK_TOL * sqrt(fro), Ue, re, err);
    free(R), free(A);
    return st;
}

/* The candidates' extra bases as pool tasks, each with its own error. */
typedef struct {
    const double *Ub;
    int rb, n;
    const diag_null_candidate *c;
    double **Ue;
    int *re;
    ema_status *st;
    ema_error *err;
} extra_jobs;

static void extra_job(int k, void *user)
{
    const extra_jobs *x = user;
    int ex = x->c[k].extra < x->c[k].pc ? x->c[k].extra : x->c[k].pc;
    x->st[k] = extra_basis(x->Ub, x->rb, x->c[k].Jc, x->n, x->c[k].pc, ex, &x->Ue[k], &x->re[k],
                           &x->err[k]);
}

/* Replicates are drawn CHUNK at a time on the caller's thread (the
 * generator is one sequence, and a draw callback need not be
 * thread-safe), then projected on the pool, SLICE replicates per task, so
 * that a task reads each row of the bases (megabytes) once for its whole
 * slice.  Every replicate's sums run over the same rows in the same order
 * as when the replicates ran one by one: the gains do not depend on the
 * slicing or on the number of threads. */
enum { CHUNK = 64, SLICE = 8 };
typedef double lanes __attribute__((vector_size(SLICE * sizeof(double))));

typedef struct {
    const diag_null_problem *pr;
    int ncand, nn, nrep, rb, rtot; /* rtot: rb plus every re[k] */
    const int *noisy;         /* [nn] the fit rows with noise */
    const double *Ub;         /* [nrow][rb] */
    double *const *Ue;        /* [ncand] -> [nrow][re[k]] */
    const int *re;
    int r0, nr;               /* the chunk: replicates r0 .. r0 + nr - 1 */
    const double *zc;         /* [nn][CHUNK] the chunk's fit noise on the noisy rows */
    const double *ztc;        /* [ntest][CHUNK] its test noise */
    lanes *work;              /* [CHUNK / SLICE][slice_work] */
    double *gains;            /* [ncand][nrep] */
} rep_jobs;

static size_t slice_work(const rep_jobs *w)
{
    return (size_t)w->rtot + 1 + w->ncand;
}

/* Gains of the replicates of slice i of the chunk, in one pass over the
 * noisy rows and one over the test rows for the baseline and every
 * candidate together.  The slice's replicates run side by side as the
 * lanes of one vector (GCC's vector extension, element by element, so
 * each replicate's sums are over the same terms in the same order as one
 * at a time): SLICE independent sums in registers, where one dot product
 * waits on every addition.  A partial slice computes every lane (the
 * chunk's unused lanes hold finite noise) and keeps its own. */
static void rep_slice(int i, void *user)
{
    const rep_jobs *w = user;
    const diag_null_problem *pr = w->pr;
    int s0 = i * SLICE, ns = w->nr - s0 < SLICE ? w->nr - s0 : SLICE, nt = pr->ntest;
    int nk = w->ncand, rb = w->rb;
    /* acc: the baseline's rb columns, then each candidate's re[k] */
    lanes *acc = w->work + (size_t)i * slice_work(w);
    lanes *E = acc + w->rtot; /* [1 + ncand]: the held-out errors, baseline first */
    memset(acc, 0, slice_work(w) * sizeof *acc);
    for (int q = 0; q < w->nn; q++) {
        lanes z, *a = acc;
        memcpy(&z, w->zc + (size_t)q * CHUNK + s0, sizeof z);
        for (int k = -1; k < nk; k++) {
            int r = k < 0 ? rb : w->re[k];
            const double *u = (k < 0 ? w->Ub : w->Ue[k]) + (size_t)w->noisy[q] * r;
            for (int j = 0; j < r; j++)
                *a++ += u[j] * z;
        }
    }
    for (int t = 0; t < nt; t++) {
        lanes zt, db = {0};
        memcpy(&zt, w->ztc + (size_t)t * CHUNK + s0, sizeof zt);
        const lanes *a = acc;
        double sc = pr->test_scale[t];
        for (int k = -1; k < nk; k++) {
            int r = k < 0 ? rb : w->re[k];
            const double *u = (k < 0 ? w->Ub : w->Ue[k]) + (size_t)pr->test_row[t] * r;
            lanes y = {0};
            for (int j = 0; j < r; j++)
                y += u[j] * *a++;
            /* the baseline's residual, then each candidate's on top of it */
            lanes d = k < 0 ? (db = sc * y - zt) : db + sc * y;
            E[k + 1] += d * d;
        }
    }
    for (int k = 0; k < nk; k++)
        for (int s = 0; s < ns; s++)
            w->gains[(size_t)k * w->nrep + w->r0 + s0 + s] = E[0][s] - E[k + 1][s];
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
    int n = pr->nrow, nt = pr->ntest, rb = 0, nk = ncand > 0 ? ncand : 1;
    double *Ub = NULL, *zc = NULL, *ztc = NULL;
    lanes *work = NULL;
    double **Ue = calloc((size_t)nk, sizeof *Ue);
    int *re = calloc((size_t)nk, sizeof *re);
    ema_status *stk = malloc((size_t)nk * sizeof *stk);
    ema_error *errk = malloc((size_t)nk * sizeof *errk);
    int *noisy = malloc((size_t)n * sizeof *noisy);
    double *z = calloc((size_t)n, sizeof *z), *zt = malloc((size_t)nt * sizeof *zt);
    gsl_rng *rng = gsl_rng_alloc(gsl_rng_mt19937);
    ema_status st = EMA_OK;
    if (!Ue || !re || !stk || !errk || !noisy || !z || !zt || !rng) {
        st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for the null distribution");
        goto out;
    }
    if ((st = basis(pr->Jb, n, pr->pb, pr->pb, 0, &Ub, &rb, err)) != EMA_OK)
        goto out;
    extra_jobs xj = {Ub, rb, n, c, Ue, re, stk, errk};
    ema_pool_run(ncand, extra_job, &xj);
    for (int k = 0; k < ncand; k++)
        if (stk[k] != EMA_OK) {
            st = stk[k];
            if (err)
                *err = errk[k];
            goto out;
        }
    int nn = 0, rtot = rb;
    for (int i = 0; i < n; i++)
        if (pr->sd_fit[i] > 0)
            noisy[nn++] = i;
    for (int k = 0; k < ncand; k++)
        rtot += re[k];
    rep_jobs rj = {pr, ncand, nn, nrep, rb, rtot, noisy, Ub, Ue, re, 0, 0, NULL, NULL, NULL, gains};
    zc = calloc(((size_t)nn + 1) * CHUNK, sizeof *zc);
    ztc = calloc((size_t)nt * CHUNK, sizeof *ztc);
    /* a size that is a multiple of the alignment, as aligned_alloc wants */
    work = aligned_alloc(sizeof *work, (size_t)(CHUNK / SLICE) * slice_work(&rj) * sizeof *work);
    if (!zc || !ztc || !work) {
        st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for the null distribution");
        goto out;
    }
    rj.zc = zc, rj.ztc = ztc, rj.work = work;
    gsl_rng_set(rng, seed);
    for (int r0 = 0; r0 < nrep; r0 += CHUNK) {
        int nr = nrep - r0 < CHUNK ? nrep - r0 : CHUNK;
        /* one z and zt for every replicate, as the draw callback may count on */
        for (int s = 0; s < nr; s++) {
            if (pr->draw)
                pr->draw(pr->draw_user, rng, z, zt);
            else {
                for (int q = 0; q < nn; q++)
                    z[noisy[q]] = pr->sd_fit[noisy[q]] * gsl_ran_gaussian_ziggurat(rng, 1.0);
                for (int t = 0; t < nt; t++)
                    zt[t] = pr->test_sd[t] * gsl_ran_gaussian_ziggurat(rng, 1.0);
            }
            for (int q = 0; q < nn; q++)
                zc[(size_t)q * CHUNK + s] = z[noisy[q]];
            for (int t = 0; t < nt; t++)
                ztc[(size_t)t * CHUNK + s] = zt[t];
        }
        rj.r0 = r0, rj.nr = nr;
        ema_pool_run((nr + SLICE - 1) / SLICE, rep_slice, &rj);
    }
out:
    for (int k = 0; Ue && k < ncand; k++)
        free(Ue[k]);
    free(Ue), free(re), free(stk), free(errk), free(noisy), free(z), free(zt), free(Ub);
    free(zc), free(ztc), free(work);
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
