/* idf_mle.c - noise-weighted output-error (maximum-likelihood) fit of
 * poles and residues by variable projection.
 *
 * Design.  Stack each weighted FRF as a real column y_j = c_j g (Re H_j;
 * Im H_j) (2 nl rows) and the weighted basis as A (2 nl x p): two columns
 * per pole pair, 1/D(y) and y/D(y) with y = jw/wref and D(y) = y^2 + alpha y
 * + beta (alpha = a/wref, beta = b/wref^2): real numerator coefficients
 * c0 + c1 y are the same span as R/(jw - l) + conj(R)/(jw - conj(l)), and the
 * parameterisation stays smooth through critical damping; then the residual
 * terms (upper: 1, y; lower: 1/y, 1/y^2, all real).
 * For fixed poles the residues are linear least squares, Y = A X, and
 * eliminating them leaves the projected cost C(l) = ||P_perp Y||_F^2
 * (Golub and Pereyra's variable projection).  All FRFs share A because the
 * weights factor into an FRF part c_j and a line part g_k, so one QR of A
 * serves every FRF; FRFs with a different exponential-window decay s_j form
 * their own group with their own basis (poles l - s_j).
 *
 * Derivatives: with Q the orthonormal basis of A, X = A^+ Y and R = P_perp Y,
 * the exact gradient is dC/dt = -2 sum_a d_a^T R X_a^T over the two pole
 * columns a that depend on t (d_a = dA_a/dt), and Kaufman's Jacobian
 * J_t = -P_perp sum_a d_a X_a gives the Gauss-Newton matrix
 * (J^T J)_tu = sum_ab (e_a . e_b)(X_a . X_b), e = P_perp d.  For a pair,
 * d(1/D)/dalpha = -y/D^2, d(y/D)/dalpha = -y^2/D^2, d(1/D)/dbeta = -1/D^2,
 * d(y/D)/dbeta = -y/D^2.
 * Column scaling of A changes neither the cost nor J (its derivative lies in
 * range(A)), so A is scaled to unit columns for conditioning.
 *
 * The same J^T J, for noise whose real and imaginary parts each have
 * variance 1/2 after weighting, is half the Fisher information of the poles
 * with the residues as nuisance parameters (the Schur complement), so its
 * inverse times 1/2 is the Cramer-Rao covariance.
 */
#include "idf_mle.h"

#include <gsl/gsl_cblas.h>
#include <lapacke.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "identify.h"

/* A basis column whose QR diagonal falls below this (columns have unit
 * norm) duplicates others: two poles on top of each other. */
#define MLE_RANK_TOL 1e-10
/* Converged when an accepted step lowers the cost by less than this
 * (relative): the criteria that use the cost differ by hundreds of units on
 * costs of about the number of data, so further digits change nothing. */
#define MLE_FTOL 1e-9
/* Stop after this many rejected steps in a row (the damping has grown so
 * large that the steps are negligible, or the poles run off to infinity). */
#define MLE_MAX_REJECT 6

struct idf_mle {
    int nl, nrhs, nm_max, res, nres, pmax;
    double wref;
    double *om;                 /* [nl] rad/s */
    double *g;                  /* [nl] line weights */
    double *c;                  /* [nrhs] FRF weights */
    int ngrp;
    int *grp_off;               /* [ngrp + 1] first column of each group in Y */
    double *grp_shift;          /* [ngrp] 1/tau of the group */
    int *col;                   /* [nrhs] column of FRF j in Y */
    double *Y;                  /* [nrhs][2nl] column-major, group order */
    double *Rr;                 /* [nrhs][2nl] residual P_perp Y */
    double *A, *tau, *cs;       /* [p][2nl], [p], [p] column scales */
    double *QtY;                /* [nrhs][p] */
    double *tri;                /* [p][p] the QR triangle */
    double *D, *E;              /* [4nm][2nl] pole-column derivatives, projected */
    double *QtD;                /* [4nm][p] */
    double *M;                  /* [2nm][2nl] R X_poles^T */
    double *EE, *XX;            /* [4nm][4nm], [2nm][2nm] Grams of E and of the pole rows of X */
    double *jtj[2], *grad[2];   /* [2nm][2nm], [2nm]: current and trial */
    double *work;               /* [(2nm)^2] solve */
    long nevals;
};

static int nres_of(int res)
{
    return (res & IDF_RES_UPPER ? 2 : 0) + (res & IDF_RES_LOWER ? 2 : 0);
}

void idf_mle_free(idf_mle *m)
{
    if (!m)
        return;
    free(m->om), free(m->g), free(m->c), free(m->grp_off), free(m->grp_shift), free(m->col);
    free(m->Y), free(m->Rr), free(m->A), free(m->tau), free(m->cs), free(m->QtY);
    free(m->tri), free(m->D), free(m->E), free(m->QtD), free(m->M), free(m->EE), free(m->XX);
    free(m->work);
    for (int s = 0; s < 2; s++)
        free(m->jtj[s]), free(m->grad[s]);
    free(m);
}

/* FRFs with the same window decay share a group (and a basis). */
static void make_groups(idf_mle *m, const double *shift)
{
    m->ngrp = 0;
    int *grp = m->col; /* temporarily: group of each FRF */
    for (int j = 0; j < m->nrhs; j++) {
        double s = shift ? shift[j] : 0.0;
        int g = 0;
        while (g < m->ngrp && m->grp_shift[g] != s)
            g++;
        if (g == m->ngrp)
            m->grp_shift[m->ngrp++] = s;
        grp[j] = g;
    }
    int at = 0;
    for (int g = 0; g < m->ngrp; g++) {
        m->grp_off[g] = at;
        for (int j = 0; j < m->nrhs; j++)
            at += grp[j] == g;
    }
    m->grp_off[m->ngrp] = at;
    int *next = m->grp_off + m->ngrp + 1; /* scratch beyond the offsets */
    for (int g = 0; g < m->ngrp; g++)
        next[g] = m->grp_off[g];
    for (int j = 0; j < m->nrhs; j++)
        grp[j] = next[grp[j]]++;
}

idf_mle *idf_mle_create(int nl, int nrhs, int nm_max, int residuals, const double *f_hz,
                        const double complex *H, const double *g, const double *c,
                        const double *shift, ema_error *err)
{
    if (nl < 2 || nrhs < 1 || nm_max < 1) {
        ema_error_set(err, EMA_EARG, NULL, 0, "mle: %d lines, %d FRFs, %d poles", nl, nrhs,
                      nm_max);
        return NULL;
    }
    for (int k = 0; k < nl; k++)
        if (!(f_hz[k] > 0.0) || !(g[k] > 0.0) || !isfinite(g[k])) {
            ema_error_set(err, EMA_EARG, NULL, 0, "mle: line %d: frequency or weight not > 0",
                          k + 1);
            return NULL;
        }
    for (int j = 0; j < nrhs; j++)
        if (!(c[j] > 0.0) || !isfinite(c[j]) || (shift && !(shift[j] >= 0.0))) {
            ema_error_set(err, EMA_EARG, NULL, 0, "mle: FRF %d: weight or window decay invalid",
                          j + 1);
            return NULL;
        }
    idf_mle *m = calloc(1, sizeof *m);
    if (!m) {
        ema_error_set(err, EMA_ENOMEM, NULL, 0, "mle: out of memory");
        return NULL;
    }
    m->nl = nl, m->nrhs = nrhs, m->nm_max = nm_max, m->res = residuals;
    m->nres = nres_of(residuals), m->pmax = 2 * nm_max + m->nres;
    size_t rows = 2 * (size_t)nl, p = (size_t)m->pmax, q = 2 * (size_t)nm_max;
    m->om = malloc((size_t)nl * sizeof *m->om);
    m->g = malloc((size_t)nl * sizeof *m->g);
    m->c = malloc((size_t)nrhs * sizeof *m->c);
    m->grp_off = malloc(2 * ((size_t)nrhs + 1) * sizeof *m->grp_off);
    m->grp_shift = malloc((size_t)nrhs * sizeof *m->grp_shift);
    m->col = malloc((size_t)nrhs * sizeof *m->col);
    m->Y = malloc(rows * nrhs * sizeof(double));
    m->Rr = malloc(rows * nrhs * sizeof(double));
    m->A = malloc(rows * p * sizeof(double));
    m->tau = malloc(p * sizeof(double));
    m->cs = malloc(p * sizeof(double));
    m->QtY = malloc(p * nrhs * sizeof(double));
    m->tri = malloc(p * p * sizeof(double));
    m->D = malloc(rows * 2 * q * sizeof(double));
    m->E = malloc(rows * 2 * q * sizeof(double));
    m->QtD = malloc(p * 2 * q * sizeof(double));
    m->M = malloc(rows * q * sizeof(double));
    m->EE = malloc(4 * q * q * sizeof(double));
    m->XX = malloc(q * q * sizeof(double));
    m->work = malloc(q * q * sizeof(double));
    int ok = m->om && m->g && m->c && m->grp_off && m->grp_shift && m->col && m->Y && m->Rr &&
             m->A && m->tau && m->cs && m->QtY && m->tri && m->D && m->E && m->QtD && m->M &&
             m->EE && m->XX && m->work;
    for (int s = 0; s < 2; s++) {
        m->jtj[s] = malloc(q * q * sizeof(double)), m->grad[s] = malloc(q * sizeof(double));
        ok = ok && m->jtj[s] && m->grad[s];
    }
    if (!ok) {
        idf_mle_free(m);
        ema_error_set(err, EMA_ENOMEM, NULL, 0, "mle: out of memory");
        return NULL;
    }
    for (int k = 0; k < nl; k++)
        m->om[k] = 2.0 * M_PI * f_hz[k], m->g[k] = g[k];
    m->wref = m->om[nl - 1];
    memcpy(m->c, c, (size_t)nrhs * sizeof *m->c);
    make_groups(m, shift);
    idf_mle_set_data(m, H);
    return m;
}

void idf_mle_set_data(idf_mle *m, const double complex *H)
{
    size_t rows = 2 * (size_t)m->nl;
    for (int j = 0; j < m->nrhs; j++) {
        double *y = m->Y + (size_t)m->col[j] * rows;
        for (int k = 0; k < m->nl; k++) {
            double complex v = m->c[j] * m->g[k] * H[(size_t)j * m->nl + k];
            y[k] = creal(v), y[m->nl + k] = cimag(v);
        }
    }
}

long idf_mle_ndata(const idf_mle *m) { return 2L * m->nl * m->nrhs; }

long idf_mle_nparam(const idf_mle *m, int nm)
{
    return 2L * nm + (long)m->nrhs * (2L * nm + m->nres);
}

long idf_mle_evals(const idf_mle *m) { return m->nevals; }

idf_pair idf_pair_of(double complex lambda)
{
    idf_pair p = {-2.0 * creal(lambda), creal(lambda * conj(lambda))};
    return p;
}

double complex idf_pair_lambda(idf_pair p)
{
    double d = p.b - 0.25 * p.a * p.a;
    if (d >= 0.0)
        return -0.5 * p.a + I * sqrt(d);
    return -0.5 * p.a + sqrt(-d);
}

double idf_pair_f_hz(idf_pair p) { return sqrt(p.b) / (2.0 * M_PI); }

double idf_pair_zeta(idf_pair p) { return p.a / (2.0 * sqrt(p.b)); }

static int poles_ok(int nm, const idf_pair *pp)
{
    for (int r = 0; r < nm; r++)
        if (!(pp[r].a > 0.0) || !(pp[r].b > 0.0) || !isfinite(pp[r].a) || !isfinite(pp[r].b))
            return 0;
    return 1;
}

/* Weighted, unit-scaled basis of a group with window decay s into m->A (and
 * the pole-column derivatives into m->D when want_d); returns the number of
 * columns. */
static int build_basis(idf_mle *m, int nm, const idf_pair *pp, double s, int want_d)
{
    int nl = m->nl, rows = 2 * nl, p = 2 * nm + m->nres;
    double *A = m->A, sh = s / m->wref;
    for (int r = 0; r < nm; r++) {
        double al = pp[r].a / m->wref, be = pp[r].b / (m->wref * m->wref);
        double *c1 = A + (size_t)(2 * r) * rows, *c2 = c1 + rows;
        /* derivative vectors (alpha: col 1, col 2; beta: col 1, col 2), unscaled;
         * each column's scale is applied where they are combined */
        double *d = m->D + (size_t)(4 * r) * rows;
        for (int k = 0; k < nl; k++) {
            double gk = m->g[k];
            double complex y = sh + I * m->om[k] / m->wref;
            double complex iD = 1.0 / (y * y + al * y + be), v1 = iD, v2 = y * iD;
            c1[k] = gk * creal(v1), c1[nl + k] = gk * cimag(v1);
            c2[k] = gk * creal(v2), c2[nl + k] = gk * cimag(v2);
            if (want_d) {
                double complex q0 = -iD * iD, q1 = y * q0, q2 = y * q1;
                double complex dv[4] = {q1, q2, q0, q1};
                for (int t = 0; t < 4; t++)
                    d[(size_t)t * rows + k] = gk * creal(dv[t]),
                    d[(size_t)t * rows + nl + k] = gk * cimag(dv[t]);
            }
        }
    }
    int cc = 2 * nm;
    for (int t = 0; t < m->nres; t++, cc++) {
        double *col = A + (size_t)cc * rows;
        int kind = (m->res & IDF_RES_UPPER) ? t : t + 2; /* 0 1, 1 y, 2 1/y, 3 1/y^2 */
        for (int k = 0; k < nl; k++) {
            double x = m->om[k] / m->wref, gk = m->g[k];
            col[k] = kind == 0 ? gk : kind == 3 ? -gk / (x * x) : 0.0;
            col[nl + k] = kind == 1 ? gk * x : kind == 2 ? -gk / x : 0.0;
        }
    }
    for (int j = 0; j < p; j++) {
        double *col = A + (size_t)j * rows, n2 = cblas_dnrm2(rows, col, 1);
        m->cs[j] = n2 > 0.0 ? 1.0 / n2 : 1.0;
        cblas_dscal(rows, m->cs[j], col, 1);
    }
    return p;
}

/* QR of m->A (p columns) into Q (in place) and the triangle in m->tri; 0 on
 * rank deficiency or failure. */
static int factor(idf_mle *m, int p)
{
    double *tri = m->tri;
    int rows = 2 * m->nl;
    if (p > rows)
        return 0;
    if (LAPACKE_dgeqrf(LAPACK_COL_MAJOR, rows, p, m->A, rows, m->tau) != 0)
        return 0;
    double dmax = 0.0;
    for (int j = 0; j < p; j++) {
        for (int i = 0; i < p; i++)
            tri[(size_t)j * p + i] = i <= j ? m->A[(size_t)j * rows + i] : 0.0;
        dmax = fmax(dmax, fabs(tri[(size_t)j * p + j]));
    }
    for (int j = 0; j < p; j++)
        if (!(fabs(tri[(size_t)j * p + j]) > MLE_RANK_TOL * dmax))
            return 0;
    return LAPACKE_dorgqr(LAPACK_COL_MAJOR, rows, p, p, m->A, rows, m->tau) == 0;
}

/* The products of the hot path, for column-major operands with contiguous
 * columns.  (The generic CBLAS the project links is a plain triple loop
 * whose indexing costs more than these shapes need; these keep the inner
 * loops contiguous and independent so the compiler can vectorise them.)
 * C (m x n, ldc) = alpha A^T B + beta C, A: k x m (lda), B: k x n (ldb). */
static void gemm_tn(int m, int n, int k, double alpha, const double *restrict A, int lda,
                    const double *restrict B, int ldb, double beta, double *restrict C, int ldc)
{
    for (int j = 0; j < n; j++) {
        const double *b = B + (size_t)j * ldb;
        for (int i = 0; i < m; i++) {
            const double *a = A + (size_t)i * lda;
            double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
            int l = 0;
            for (; l + 4 <= k; l += 4)
                s0 += a[l] * b[l], s1 += a[l + 1] * b[l + 1], s2 += a[l + 2] * b[l + 2],
                    s3 += a[l + 3] * b[l + 3];
            for (; l < k; l++)
                s0 += a[l] * b[l];
            double *c = C + (size_t)j * ldc + i;
            *c = alpha * ((s0 + s1) + (s2 + s3)) + (beta != 0.0 ? beta * *c : 0.0);
        }
    }
}

/* C (m x n) += alpha A B, A: m x k (lda), B: k x n (ldb, element (l, j) at
 * B[j * ldb + l]); or with trans_b, B: n x k (element (j, l) at B[l * ldb + j]). */
static void gemm_nx(int m, int n, int k, double alpha, const double *restrict A, int lda,
                    const double *restrict B, int ldb, int trans_b, double *restrict C, int ldc)
{
    for (int j = 0; j < n; j++) {
        double *restrict c = C + (size_t)j * ldc;
        for (int l = 0; l < k; l++) {
            double f = alpha * (trans_b ? B[(size_t)l * ldb + j] : B[(size_t)j * ldb + l]);
            const double *restrict a = A + (size_t)l * lda;
            if (f != 0.0)
                for (int i = 0; i < m; i++)
                    c[i] += f * a[i];
        }
    }
}

/* Column c and coefficient of the two terms of J_t (t = 2r: alpha_r,
 * 2r+1: beta_r), and which derivative vector each uses. */
static void jterms(const idf_mle *m, int t, int c[2], double al[2], int v[2])
{
    int r = t / 2;
    for (int a = 0; a < 2; a++)
        c[a] = 2 * r + a, al[a] = m->cs[2 * r + a], v[a] = 4 * r + 2 * (t % 2) + a;
}

/* Gradient and Gauss-Newton terms of group g (basis factored, X in QtY). */
static void accumulate(idf_mle *m, int nm, int p, int g, double *jtj, double *grad)
{
    int rows = 2 * m->nl, q = 2 * nm, nd = 2 * q, off = m->grp_off[g];
    int ng = m->grp_off[g + 1] - off;
    const double *X = m->QtY + (size_t)off * p, *R = m->Rr + (size_t)off * rows;
    gemm_tn(p, nd, rows, 1.0, m->A, rows, m->D, rows, 0.0, m->QtD, p);
    memcpy(m->E, m->D, (size_t)rows * nd * sizeof(double));
    gemm_nx(rows, nd, p, -1.0, m->A, rows, m->QtD, p, 0, m->E, rows);
    gemm_tn(nd, nd, rows, 1.0, m->E, rows, m->E, rows, 0.0, m->EE, nd);
    memset(m->XX, 0, (size_t)q * q * sizeof *m->XX);
    gemm_nx(q, q, ng, 1.0, X, p, X, p, 1, m->XX, q);
    memset(m->M, 0, (size_t)rows * q * sizeof *m->M);
    gemm_nx(rows, q, ng, 1.0, R, rows, X, p, 1, m->M, rows);
    for (int t = 0; t < q; t++) {
        int ct[2], vt[2];
        double at[2];
        jterms(m, t, ct, at, vt);
        for (int a = 0; a < 2; a++)
            grad[t] -= at[a] * cblas_ddot(rows, m->D + (size_t)vt[a] * rows, 1,
                                          m->M + (size_t)ct[a] * rows, 1);
        for (int u = 0; u <= t; u++) {
            int cu[2], vu[2];
            double au[2], s = 0.0;
            jterms(m, u, cu, au, vu);
            for (int a = 0; a < 2; a++)
                for (int b = 0; b < 2; b++)
                    s += at[a] * au[b] * m->EE[(size_t)vu[b] * nd + vt[a]] *
                         m->XX[(size_t)cu[b] * q + ct[a]];
            jtj[(size_t)u * q + t] += s;
            if (u != t)
                jtj[(size_t)t * q + u] += s;
        }
    }
}

/* Cost at pp; with jtj and grad not NULL also J^T J and J^T r with respect
 * to (alpha, beta).  Leaves X (scaled) in QtY and P_perp Y in Rr. */
static double eval(idf_mle *m, int nm, const idf_pair *pp, double *jtj, double *grad)
{
    m->nevals++;
    if (!poles_ok(nm, pp))
        return INFINITY;
    int rows = 2 * m->nl, q = 2 * nm;
    if (jtj)
        memset(jtj, 0, (size_t)q * q * sizeof *jtj), memset(grad, 0, (size_t)q * sizeof *grad);
    double cost = 0.0;
    for (int g = 0; g < m->ngrp; g++) {
        int p = build_basis(m, nm, pp, m->grp_shift[g], jtj != NULL);
        if (!factor(m, p))
            return INFINITY;
        int off = m->grp_off[g], ng = m->grp_off[g + 1] - off;
        const double *Y = m->Y + (size_t)off * rows;
        double *R = m->Rr + (size_t)off * rows, *QtY = m->QtY + (size_t)off * p;
        gemm_tn(p, ng, rows, 1.0, m->A, rows, Y, rows, 0.0, QtY, p);
        memcpy(R, Y, (size_t)rows * ng * sizeof *R);
        gemm_nx(rows, ng, p, -1.0, m->A, rows, QtY, p, 0, R, rows);
        for (size_t i = 0; i < (size_t)rows * ng; i++)
            cost += R[i] * R[i];
        cblas_dtrsm(CblasColMajor, CblasLeft, CblasUpper, CblasNoTrans, CblasNonUnit, p, ng, 1.0,
                    m->tri, p, QtY, p);
        if (jtj)
            accumulate(m, nm, p, g, jtj, grad);
    }
    return cost;
}

double idf_mle_cost(idf_mle *m, int nm, const idf_pair *pp)
{
    if (nm < 0 || nm > m->nm_max)
        return INFINITY;
    return eval(m, nm, pp, NULL, NULL);
}

/* (a, b) per unit of (alpha, beta). */
static double pscale(const idf_mle *m, int t) { return t % 2 ? m->wref * m->wref : m->wref; }

double idf_mle_gradient(idf_mle *m, int nm, const idf_pair *pp, double *grad)
{
    if (nm < 1 || nm > m->nm_max)
        return INFINITY;
    double c = eval(m, nm, pp, m->jtj[0], m->grad[0]);
    for (int t = 0; t < 2 * nm; t++)
        grad[t] = 2.0 * m->grad[0][t] / pscale(m, t);
    return c;
}

/* Decouple the parameters of fixed pairs: unit rows and columns, zero
 * gradient, so their step is 0. */
static void hold(int q, const int *fixed, double *jtj, double *grad)
{
    for (int t = 0; t < q; t++) {
        if (!fixed[t / 2])
            continue;
        for (int u = 0; u < q; u++)
            jtj[(size_t)t * q + u] = jtj[(size_t)u * q + t] = 0.0;
        jtj[(size_t)t * q + t] = 1.0, grad[t] = 0.0;
    }
}

/* Solve (J^T J + mu diag) delta = -g; 0 when not positive definite. */
static int lm_step(idf_mle *m, int q, const double *jtj, const double *grad, double mu,
                   double *delta)
{
    memcpy(m->work, jtj, (size_t)q * q * sizeof *m->work);
    double dmax = 0.0;
    for (int t = 0; t < q; t++)
        dmax = fmax(dmax, jtj[(size_t)t * q + t]);
    for (int t = 0; t < q; t++)
        m->work[(size_t)t * q + t] += mu * fmax(jtj[(size_t)t * q + t], 1e-12 * dmax);
    for (int t = 0; t < q; t++)
        delta[t] = -grad[t];
    return LAPACKE_dposv(LAPACK_COL_MAJOR, 'U', q, 1, m->work, q, delta, q) == 0;
}

ema_status idf_mle_optimise(idf_mle *m, int nm, idf_pair *pp, const int *fixed, int max_iter,
                            double *cost, ema_error *err)
{
    if (nm < 1 || nm > m->nm_max)
        return ema_error_set(err, EMA_EARG, NULL, 0, "mle: %d poles, workspace for %d", nm,
                             m->nm_max);
    int q = 2 * nm, cur = 0;
    idf_pair trial[nm];
    double delta[q];
    double c0 = eval(m, nm, pp, m->jtj[cur], m->grad[cur]), mu = 1e-3;
    int rejected = 0;
    for (int it = 0; it < max_iter && isfinite(c0) && rejected < MLE_MAX_REJECT; it++) {
        if (fixed)
            hold(q, fixed, m->jtj[cur], m->grad[cur]);
        if (!lm_step(m, q, m->jtj[cur], m->grad[cur], mu, delta)) {
            mu *= 10.0, rejected++;
            continue;
        }
        for (int r = 0; r < nm; r++) {
            trial[r].a = pp[r].a + pscale(m, 0) * delta[2 * r];
            trial[r].b = pp[r].b + pscale(m, 1) * delta[2 * r + 1];
        }
        double c1 = eval(m, nm, trial, m->jtj[1 - cur], m->grad[1 - cur]);
        if (c1 < c0) {
            double gain = c0 - c1;
            memcpy(pp, trial, (size_t)nm * sizeof *pp);
            c0 = c1, cur = 1 - cur, mu = fmax(mu / 3.0, 1e-9), rejected = 0;
            if (gain <= MLE_FTOL * c0)
                break;
        } else {
            mu *= 4.0, rejected++;
        }
    }
    /* leave the state (X, residual) at the returned poles */
    *cost = eval(m, nm, pp, NULL, NULL);
    return EMA_OK;
}

ema_status idf_mle_covariance(idf_mle *m, int nm, const idf_pair *pp, double *cov,
                              ema_error *err)
{
    int q = 2 * nm;
    if (nm < 1 || nm > m->nm_max)
        return ema_error_set(err, EMA_EARG, NULL, 0, "mle: %d poles", nm);
    double c = eval(m, nm, pp, m->jtj[0], m->grad[0]);
    if (!isfinite(c))
        return ema_error_set(err, EMA_ENUMERIC, NULL, 0, "mle: covariance at invalid poles");
    memcpy(cov, m->jtj[0], (size_t)q * q * sizeof *cov);
    if (LAPACKE_dpotrf(LAPACK_COL_MAJOR, 'U', q, cov, q) != 0 ||
        LAPACKE_dpotri(LAPACK_COL_MAJOR, 'U', q, cov, q) != 0)
        return ema_error_set(err, EMA_ENUMERIC, NULL, 0,
                             "mle: the Fisher information of the poles is singular");
    for (int t = 0; t < q; t++)
        for (int u = 0; u <= t; u++) {
            double v = 0.5 * pscale(m, t) * pscale(m, u) * cov[(size_t)t * q + u];
            cov[(size_t)t * q + u] = cov[(size_t)u * q + t] = v;
        }
    return EMA_OK;
}

/* Residue of 1/(jw - lambda) and its conditional standard error from the
 * pair's numerator coefficients (scaled x0, x1, unscaled by cs) of FRF j;
 * T: rows of the inverse triangle (NULL: no se). */
static void residue(const idf_mle *m, idf_pair pp, int r, int j, const double *x, const double *T,
                    int p, double complex *R, double *se)
{
    double complex lam = idf_pair_lambda(pp), mu = lam / m->wref;
    if (!(cimag(lam) > 0.0)) {
        *R = 0.0;
        if (se)
            *se = 0.0;
        return;
    }
    /* (c1 y + c0)/((y - mu)(y - conj mu)) = R_y/(y - mu) + cc, R = wref R_y */
    double complex k0 = m->wref / (mu - conj(mu)), k1 = k0 * mu;
    double s0 = m->cs[2 * r], s1 = m->cs[2 * r + 1];
    *R = (k0 * s0 * x[2 * r] + k1 * s1 * x[2 * r + 1]) / m->c[j];
    if (!se)
        return;
    double v00 = 0.0, v11 = 0.0, v01 = 0.0;
    for (int k = 2 * r + 1; k < p; k++) {
        double t0 = T[(size_t)k * p + 2 * r], t1 = T[(size_t)k * p + 2 * r + 1];
        v00 += t0 * t0, v11 += t1 * t1, v01 += t0 * t1;
    }
    v00 += T[(size_t)(2 * r) * p + 2 * r] * T[(size_t)(2 * r) * p + 2 * r];
    double complex a0 = k0 * s0, a1 = k1 * s1;
    double v = 0.5 * (creal(a0 * conj(a0)) * v00 + creal(a1 * conj(a1)) * v11 +
                      2.0 * creal(a0 * conj(a1)) * v01);
    *se = sqrt(fmax(v, 0.0)) / m->c[j];
}

ema_status idf_mle_residues(idf_mle *m, int nm, const idf_pair *pp, double complex *R,
                            double complex *Hs, double *se, ema_error *err)
{
    if (nm < 0 || nm > m->nm_max)
        return ema_error_set(err, EMA_EARG, NULL, 0, "mle: %d poles", nm);
    int rows = 2 * m->nl, nl = m->nl;
    if (!poles_ok(nm, pp))
        return ema_error_set(err, EMA_ENUMERIC, NULL, 0, "mle: residues at unstable poles");
    for (int g = 0; g < m->ngrp; g++) {
        int p = build_basis(m, nm, pp, m->grp_shift[g], 0);
        if (!factor(m, p))
            return ema_error_set(err, EMA_ENUMERIC, NULL, 0,
                                 "mle: the basis of %d poles is rank deficient", nm);
        int off = m->grp_off[g], ng = m->grp_off[g + 1] - off;
        const double *Y = m->Y + (size_t)off * rows;
        double *QtY = m->QtY + (size_t)off * p, *S = m->Rr + (size_t)off * rows;
        gemm_tn(p, ng, rows, 1.0, m->A, rows, Y, rows, 0.0, QtY, p);
        memset(S, 0, (size_t)rows * ng * sizeof *S);
        gemm_nx(rows, ng, p, 1.0, m->A, rows, QtY, p, 0, S, rows);
        cblas_dtrsm(CblasColMajor, CblasLeft, CblasUpper, CblasNoTrans, CblasNonUnit, p, ng, 1.0,
                    m->tri, p, QtY, p);
        if (se && LAPACKE_dtrtri(LAPACK_COL_MAJOR, 'U', 'N', p, m->tri, p) != 0)
            return ema_error_set(err, EMA_ENUMERIC, NULL, 0, "mle: singular residue system");
        for (int j = 0; j < m->nrhs; j++) {
            int cj = m->col[j];
            if (cj < off || cj >= off + ng)
                continue;
            const double *x = m->QtY + (size_t)cj * p, *sj = m->Rr + (size_t)cj * rows;
            for (int r = 0; r < nm && (R || se); r++) {
                double complex Rv;
                residue(m, pp[r], r, j, x, se ? m->tri : NULL, p, &Rv,
                        se ? &se[(size_t)j * nm + r] : NULL);
                if (R)
                    R[(size_t)j * nm + r] = Rv;
            }
            for (int k = 0; k < nl && Hs; k++)
                Hs[(size_t)j * nl + k] = (sj[k] + I * sj[nl + k]) / (m->g[k] * m->c[j]);
        }
    }
    return EMA_OK;
}
