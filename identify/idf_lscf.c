/* idf_lscf.c - poly-reference LSCF (PolyMAX): normal equations built once,
 * every model order solved from them, poles from the companion matrix.
 *
 * Design (docs/algorithms.md section 2).  Right matrix fraction in the z-domain,
 * H_o(w_k) = B_o(Om_k) A(Om_k)^-1, Om_k = exp(-j theta_k), theta_k = pi f_k/f_hi
 * (dt' = 1/(2 f_hi): the band fills the upper half of the unit circle), real
 * coefficients, A's highest coefficient constrained to I.  That pairing of
 * basis sign and constraint makes spurious poles come out unstable, so they
 * drop out of the diagram; poles are lambda = -ln(z)/dt'.
 *
 * Weighting W_o(w_k) = c_o w_k with c_o = 1/rms|H_o| keeps large outputs from
 * dominating.  With uniform spectral weights the numerator Gram matrix R is
 * common to all outputs and every block is Toeplitz, so only lag sums
 * sum_k w_k^2 x_k cos(d theta_k) and sin(...) are needed; they are formed as
 * one matrix product with a cos/sin table.
 *
 * All orders from one build: with R_pmax = L L^T and Q_o = L^-1 S'_o, the
 * leading block of Q_o belongs to every lower order (forward substitution is
 * causal), so S_o^T R_p^-1 S_o = sum_{i<=p} q_oi q_oi^T restricted to the
 * leading block.  A running rank update C_p (dsyrk over the new rows of all
 * outputs) gives D_p = T[lead] - C_p[lead] for each order at the cost of one
 * update, not a rebuild.
 *
 * Conditioning: (i) the dt' normalisation; (ii) c_o; (iii) the band never
 * covers theta near 0 (f_lo > 0), so R is a Toeplitz matrix whose symbol
 * vanishes on an arc and its smallest eigenvalues fall exponentially with the
 * order (cond ~ 1e15 at order 120 for 20-200 Hz; dpotrf fails near 150).  A
 * ridge RIDGE_REL * R[0,0] on R's diagonal bounds that: numerator directions
 * the band cannot see are damped instead of amplified, and the leading-block
 * property (hence the nesting) is kept exactly.  D_p is equilibrated before
 * its Cholesky solve, with a symmetric-indefinite fallback.
 */
#include "idf_lscf.h"

#include <gsl/gsl_cblas.h>
#include <lapacke.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* LAPACK's double-shift Hessenberg QR (no character arguments, so no hidden
 * Fortran string lengths).  LAPACKE does not wrap it; dhseqr switches to the
 * multishift code above n = 75, which measured twice as slow on these
 * companion matrices (orders 2-120: 0.046 s against 0.086 s). */
extern void dlahqr_(const int *wantt, const int *wantz, const int *n, const int *ilo,
                    const int *ihi, double *h, const int *ldh, double *wr, double *wi,
                    const int *iloz, const int *ihiz, double *z, const int *ldz, int *info);

/* Ridge on the numerator Gram matrix relative to its diagonal: well above
 * the rounding level of a Cholesky factor of size 200 (~1e-13) and far below
 * any direction the band actually resolves. */
#define RIDGE_REL 1e-10

struct idf_lscf {
    int nl_max, nl, no, ni, pmax, P, M; /* lines: capacity, in use; P = pmax+1, M = P*ni */
    double f_hi_hz, dt;             /* dt = 1/(2 f_hi), s */
    double ridge;
    double *costab, *sintab;        /* [P][nl] cos(d theta_k), sin(d theta_k) */
    double *wa, *wb;                /* [no*ni][nl] w^2 c_o Re H, w^2 c_o Im H */
    double *ga, *gb;                /* [ni*ni][nl] Re, Im of sum_o w^2 c_o^2 conj(H_oi) H_oj */
    double *lag_a, *lag_b;          /* [P][no*ni] lag sums of wa with cos, wb with sin */
    double *glag_a, *glag_b;        /* [P][ni*ni] same for ga, gb */
    double *c;                      /* [no] output weights */
    double *L;                      /* [P][P] col-major Cholesky factor of R + ridge I */
    double *Q;                      /* [no][M][P]: Q_o = L^-1 S'_o, col-major P x M each */
    double *T;                      /* [M][M] sum_o T_o, col-major */
    double *C;                      /* [M][M] running sum of q q^T (upper triangle) */
    double *gather;                 /* [P*no][M] new rows of Q for dsyrk */
    int p_done;                     /* rows 0..p_done of Q are in C; -1 none */
    double *D, *Daa, *rhs, *sc;     /* order p work: D [M][M], Daa, rhs [M][ni], scale [M] */
    int *ipiv;
    int m_cur;                      /* size of D after the last order */
    double *comp;                   /* companion [pmax*ni]^2 */
    double *wr, *wi, *vr;           /* eigenvalues; vr: a copy of the companion for the fallback */
    double *tau;                    /* [pmax*ni] Hessenberg reflectors */
    double *U;                      /* [no*ni][P] numerators */
    double complex *lam, *shape;    /* pole output buffers: [pmax*ni], [pmax*ni][no] */
    double complex *v;              /* [pmax*ni][ni] right null vectors of A(z) */
    double complex *g;              /* [P] L_p^-1 (1, z, z^2, ...) */
    double complex *Az, *vt;        /* [ni][ni] A(z) and its right singular vectors */
    double *svs, *sup;              /* [ni] singular values, SVD work */
};

idf_lscf *idf_lscf_create(int nline, int no, int ni, int p_max, ema_error *err)
{
    if (nline < 1 || no < 1 || ni < 1 || p_max < 1) {
        ema_error_set(err, EMA_EARG, NULL, 0, "lscf: bad sizes (%d lines, %d outputs, %d refs, order %d)",
                      nline, no, ni, p_max);
        return NULL;
    }
    idf_lscf *s = calloc(1, sizeof *s);
    if (!s) {
        ema_error_set(err, EMA_ENOMEM, NULL, 0, "lscf: out of memory");
        return NULL;
    }
    s->nl_max = nline, s->no = no, s->ni = ni, s->pmax = p_max;
    s->P = p_max + 1;
    s->M = s->P * ni;
    size_t P = (size_t)s->P, M = (size_t)s->M, nl = (size_t)nline, noi = (size_t)no * ni;
    size_t nn = (size_t)p_max * ni;
    s->costab = malloc(P * nl * sizeof(double));
    s->sintab = malloc(P * nl * sizeof(double));
    s->wa = malloc(noi * nl * sizeof(double));
    s->wb = malloc(noi * nl * sizeof(double));
    s->ga = malloc((size_t)ni * ni * nl * sizeof(double));
    s->gb = malloc((size_t)ni * ni * nl * sizeof(double));
    s->lag_a = malloc(P * noi * sizeof(double));
    s->lag_b = malloc(P * noi * sizeof(double));
    s->glag_a = malloc(P * ni * ni * sizeof(double));
    s->glag_b = malloc(P * ni * ni * sizeof(double));
    s->c = malloc((size_t)no * sizeof(double));
    s->L = malloc(P * P * sizeof(double));
    s->Q = malloc((size_t)no * M * P * sizeof(double));
    s->T = malloc(M * M * sizeof(double));
    s->C = malloc(M * M * sizeof(double));
    s->gather = malloc(P * no * M * sizeof(double));
    s->D = malloc(M * M * sizeof(double));
    s->Daa = malloc(M * M * sizeof(double));
    s->rhs = malloc(M * ni * sizeof(double));
    s->sc = malloc(M * sizeof(double));
    s->ipiv = malloc(M * sizeof(int));
    s->comp = malloc(nn * nn * sizeof(double));
    s->wr = malloc(nn * sizeof(double));
    s->wi = malloc(nn * sizeof(double));
    s->tau = malloc(nn * sizeof(double));
    s->vr = malloc(nn * nn * sizeof(double));
    s->U = malloc(noi * P * sizeof(double));
    s->lam = malloc(nn * sizeof(double complex));
    s->shape = malloc(nn * no * sizeof(double complex));
    s->v = malloc(nn * ni * sizeof(double complex));
    s->g = malloc(P * sizeof(double complex));
    s->Az = malloc((size_t)ni * ni * sizeof(double complex));
    s->vt = malloc((size_t)ni * ni * sizeof(double complex));
    s->svs = malloc((size_t)ni * sizeof(double));
    s->sup = malloc((size_t)ni * sizeof(double));
    if (!s->costab || !s->sintab || !s->wa || !s->wb || !s->ga || !s->gb || !s->lag_a ||
        !s->lag_b || !s->glag_a || !s->glag_b || !s->c || !s->L || !s->Q || !s->T || !s->C ||
        !s->gather || !s->D || !s->Daa || !s->rhs || !s->sc || !s->ipiv || !s->comp || !s->wr ||
        !s->wi || !s->vr || !s->U || !s->lam || !s->shape || !s->v || !s->g || !s->Az || !s->vt ||
        !s->svs || !s->sup || !s->tau) {
        idf_lscf_free(s);
        ema_error_set(err, EMA_ENOMEM, NULL, 0, "lscf: out of memory for order %d, %d outputs",
                      p_max, no);
        return NULL;
    }
    s->p_done = -1;
    return s;
}

void idf_lscf_free(idf_lscf *s)
{
    if (!s)
        return;
    free(s->costab), free(s->sintab), free(s->wa), free(s->wb), free(s->ga), free(s->gb);
    free(s->lag_a), free(s->lag_b), free(s->glag_a), free(s->glag_b), free(s->c);
    free(s->L), free(s->Q), free(s->T), free(s->C), free(s->gather), free(s->D);
    free(s->Daa), free(s->rhs), free(s->sc), free(s->ipiv), free(s->comp), free(s->wr);
    free(s->wi), free(s->vr), free(s->U), free(s->lam), free(s->shape), free(s->v), free(s->g);
    free(s->Az), free(s->vt), free(s->svs), free(s->sup), free(s->tau);
    free(s);
}

const double *idf_lscf_dmatrix(const idf_lscf *s, int *m)
{
    *m = s->m_cur;
    return s->D;
}

double idf_lscf_ridge(const idf_lscf *s) { return s->ridge; }

const double *idf_lscf_weights(const idf_lscf *s) { return s->c; }

/* Toeplitz entry from lag sums: Re sum x e^{-j d theta} = a(|d|) + sgn(d) b(|d|). */
static double lagval(const double *la, const double *lb, int stride, int col, int d)
{
    int ad = d < 0 ? -d : d;
    double v = la[(size_t)ad * stride + col];
    if (d > 0)
        v += lb[(size_t)ad * stride + col];
    else if (d < 0)
        v -= lb[(size_t)ad * stride + col];
    return v;
}

ema_status idf_lscf_build(idf_lscf *s, int nline, const double *f_hz, const double complex *H,
                          const double *w, double f_hi_hz, ema_error *err)
{
    if (nline < 1 || nline > s->nl_max)
        return ema_error_set(err, EMA_EARG, NULL, 0, "lscf: %d lines, workspace for %d", nline,
                             s->nl_max);
    s->nl = nline;
    int nl = s->nl, no = s->no, ni = s->ni, P = s->P, M = s->M, noi = no * ni;
    s->f_hi_hz = f_hi_hz;
    s->dt = 1.0 / (2.0 * f_hi_hz);
    for (int d = 0; d < P; d++)
        for (int k = 0; k < nl; k++) {
            double th = M_PI * f_hz[k] / f_hi_hz * d;
            s->costab[(size_t)d * nl + k] = cos(th);
            s->sintab[(size_t)d * nl + k] = sin(th);
        }
    for (int o = 0; o < no; o++) {
        double ss = 0.0;
        int cnt = 0;
        for (int i = 0; i < ni; i++)
            for (int k = 0; k < nl; k++) {
                double wk = w ? w[k] : 1.0;
                if (wk > 0.0) {
                    double a = cabs(H[((size_t)o * ni + i) * nl + k]);
                    ss += a * a;
                    cnt++;
                }
            }
        if (!(ss > 0.0) || cnt == 0)
            return ema_error_set(err, EMA_EDATA, NULL, 0,
                                 "output %d is zero over the whole band", o + 1);
        s->c[o] = 1.0 / sqrt(ss / cnt);
    }
    for (int o = 0; o < no; o++)
        for (int i = 0; i < ni; i++)
            for (int k = 0; k < nl; k++) {
                double wk = w ? w[k] : 1.0;
                double complex h = H[((size_t)o * ni + i) * nl + k];
                size_t at = ((size_t)o * ni + i) * nl + k;
                s->wa[at] = wk * wk * s->c[o] * creal(h);
                s->wb[at] = wk * wk * s->c[o] * cimag(h);
            }
    for (int i = 0; i < ni; i++)
        for (int j = 0; j < ni; j++)
            for (int k = 0; k < nl; k++) {
                double complex g = 0.0;
                for (int o = 0; o < no; o++)
                    g += s->c[o] * s->c[o] * conj(H[((size_t)o * ni + i) * nl + k]) *
                         H[((size_t)o * ni + j) * nl + k];
                double wk = w ? w[k] : 1.0;
                s->ga[((size_t)i * ni + j) * nl + k] = wk * wk * creal(g);
                s->gb[((size_t)i * ni + j) * nl + k] = wk * wk * cimag(g);
            }
    /* lag sums: lag_a[d][oi] = sum_k wa[oi][k] cos(d theta_k), etc. (row-major view) */
    cblas_dgemm(CblasRowMajor, CblasNoTrans, CblasTrans, P, noi, nl, 1.0, s->costab, nl, s->wa,
                nl, 0.0, s->lag_a, noi);
    cblas_dgemm(CblasRowMajor, CblasNoTrans, CblasTrans, P, noi, nl, 1.0, s->sintab, nl, s->wb,
                nl, 0.0, s->lag_b, noi);
    cblas_dgemm(CblasRowMajor, CblasNoTrans, CblasTrans, P, ni * ni, nl, 1.0, s->costab, nl,
                s->ga, nl, 0.0, s->glag_a, ni * ni);
    cblas_dgemm(CblasRowMajor, CblasNoTrans, CblasTrans, P, ni * ni, nl, 1.0, s->sintab, nl,
                s->gb, nl, 0.0, s->glag_b, ni * ni);

    /* R[r][s] = sum_k w^2 cos((s-r) theta_k) + ridge on the diagonal */
    double r0 = 0.0;
    for (int k = 0; k < nl; k++) {
        double wk = w ? w[k] : 1.0;
        r0 += wk * wk;
    }
    s->ridge = RIDGE_REL * r0;
    for (int d = 0; d < P; d++) { /* R's lags into the first column, then fill */
        double v = 0.0;
        for (int k = 0; k < nl; k++) {
            double wk = w ? w[k] : 1.0;
            v += wk * wk * s->costab[(size_t)d * nl + k];
        }
        s->sc[d] = v;
    }
    for (int cidx = 0; cidx < P; cidx++)
        for (int r = 0; r < P; r++)
            s->L[(size_t)cidx * P + r] = s->sc[abs(cidx - r)] + (r == cidx ? s->ridge : 0.0);
    if (LAPACKE_dpotrf(LAPACK_COL_MAJOR, 'L', P, s->L, P) != 0)
        return ema_error_set(err, EMA_ENUMERIC, NULL, 0,
                             "lscf: numerator Gram matrix not positive definite at order %d",
                             s->pmax);
    /* S'_o[r][(s,i)] = -Re sum w^2 c_o H_oi e^{-j(s-r)theta}, then Q_o = L^-1 S'_o */
    for (int o = 0; o < no; o++) {
        double *Qo = s->Q + (size_t)o * M * P;
        for (int sb = 0; sb < P; sb++)
            for (int i = 0; i < ni; i++) {
                int col = sb * ni + i;
                for (int r = 0; r < P; r++)
                    Qo[(size_t)col * P + r] = -lagval(s->lag_a, s->lag_b, noi, o * ni + i, sb - r);
            }
    }
    cblas_dtrsm(CblasColMajor, CblasLeft, CblasLower, CblasNoTrans, CblasNonUnit, P, no * M, 1.0,
                s->L, P, s->Q, P);
    /* T[(r,i)][(s,j)] = sum_o Re sum_k w^2 c_o^2 conj(H_oi) H_oj e^{-j(s-r)theta} */
    for (int sb = 0; sb < P; sb++)
        for (int j = 0; j < ni; j++)
            for (int r = 0; r < P; r++)
                for (int i = 0; i < ni; i++)
                    s->T[(size_t)(sb * ni + j) * M + r * ni + i] =
                        lagval(s->glag_a, s->glag_b, ni * ni, i * ni + j, sb - r);
    memset(s->C, 0, (size_t)M * M * sizeof(double));
    s->p_done = -1;
    s->m_cur = 0;
    return EMA_OK;
}

/* Add rows p_done+1..p of every Q_o into the running sum C. */
static void update_c(idf_lscf *s, int p)
{
    int no = s->no, P = s->P, M = s->M;
    int k = (p - s->p_done) * no;
    if (k <= 0)
        return;
    for (int col = 0; col < M; col++)
        for (int r = s->p_done + 1, row = 0; r <= p; r++)
            for (int o = 0; o < no; o++, row++)
                s->gather[(size_t)col * k + row] = s->Q[((size_t)o * M + col) * P + r];
    cblas_dsyrk(CblasColMajor, CblasUpper, CblasTrans, M, k, 1.0, s->gather, k, 1.0, s->C, M);
    s->p_done = p;
}

/* Solve D_aa x = -D_ab after symmetric equilibration; x into s->rhs ([ma][ni]). */
static ema_status solve_alpha(idf_lscf *s, int m, ema_error *err)
{
    int ni = s->ni, ma = m - ni;
    for (int i = 0; i < ma; i++) {
        double d = s->D[(size_t)i * m + i];
        s->sc[i] = d > 0.0 ? 1.0 / sqrt(d) : 1.0;
    }
    for (int cidx = 0; cidx < ma; cidx++)
        for (int r = 0; r < ma; r++)
            s->Daa[(size_t)cidx * ma + r] = s->D[(size_t)cidx * m + r] * s->sc[r] * s->sc[cidx];
    for (int cidx = 0; cidx < ni; cidx++)
        for (int r = 0; r < ma; r++)
            s->rhs[(size_t)cidx * ma + r] = -s->D[(size_t)(ma + cidx) * m + r] * s->sc[r];
    int info = LAPACKE_dposv(LAPACK_COL_MAJOR, 'U', ma, ni, s->Daa, ma, s->rhs, ma);
    if (info > 0) {
        /* not numerically positive definite (noise-free data above the true
         * order): the indefinite solver still gives a usable minimiser */
        for (int cidx = 0; cidx < ma; cidx++)
            for (int r = 0; r < ma; r++)
                s->Daa[(size_t)cidx * ma + r] = s->D[(size_t)cidx * m + r] * s->sc[r] * s->sc[cidx];
        for (int cidx = 0; cidx < ni; cidx++)
            for (int r = 0; r < ma; r++)
                s->rhs[(size_t)cidx * ma + r] = -s->D[(size_t)(ma + cidx) * m + r] * s->sc[r];
        info = LAPACKE_dsysv(LAPACK_COL_MAJOR, 'U', ma, ni, s->Daa, ma, s->ipiv, s->rhs, ma);
    }
    if (info != 0)
        return ema_error_set(err, EMA_ENUMERIC, NULL, 0,
                             "lscf: reduced normal equations singular at order %d", m / ni - 1);
    for (int cidx = 0; cidx < ni; cidx++)
        for (int r = 0; r < ma; r++)
            s->rhs[(size_t)cidx * ma + r] *= s->sc[r];
    return EMA_OK;
}

/* Eigenvalues (s->wr, s->wi) of the companion matrix of A(z) v = 0 at
 * order p, alpha_p = I: first block row -alpha_{p-1} .. -alpha_0. */
static ema_status companion_roots(idf_lscf *s, int p, ema_error *err)
{
    int ni = s->ni, ma = p * ni;
    int n = ma;
    memset(s->comp, 0, (size_t)n * n * sizeof(double));
    for (int bj = 0; bj < p; bj++) {
        int rr = p - 1 - bj; /* alpha_rr */
        for (int i = 0; i < ni; i++)
            for (int cidx = 0; cidx < ni; cidx++)
                s->comp[(size_t)(bj * ni + cidx) * n + i] = -s->rhs[(size_t)cidx * ma + rr * ni + i];
    }
    for (int i = ni; i < n; i++)
        s->comp[(size_t)(i - ni) * n + i] = 1.0;
    /* scaling only (a permutation would break the structure), then for several
     * references a Hessenberg reduction (one reference: already Hessenberg),
     * then the double-shift QR */
    int ilo, ihi;
    int info = LAPACKE_dgebal(LAPACK_COL_MAJOR, 'S', n, s->comp, n, &ilo, &ihi, s->sc);
    if (info == 0 && ni > 1)
        info = LAPACKE_dgehrd(LAPACK_COL_MAJOR, n, ilo, ihi, s->comp, n, s->tau);
    if (info == 0) {
        int no_t = 0, no_z = 0, one = 1, fi = 0;
        memcpy(s->vr, s->comp, (size_t)n * n * sizeof(double));
        dlahqr_(&no_t, &no_z, &n, &ilo, &ihi, s->comp, &n, s->wr, s->wi, &one, &n, NULL, &n, &fi);
        if (fi != 0) /* did not converge: the multishift driver from the same matrix */
            info = LAPACKE_dhseqr(LAPACK_COL_MAJOR, 'E', 'N', n, ilo, ihi, s->vr, n, s->wr, s->wi,
                                  NULL, n);
    }
    if (info != 0)
        return ema_error_set(err, EMA_ENUMERIC, NULL, 0,
                             "lscf: companion eigenvalues did not converge at order %d", p);
    return EMA_OK;
}

/* The numerator shapes of the nk kept poles (s->lam) into s->shape. */
static void numerator_shapes(idf_lscf *s, int p, int nk)
{
    int ni = s->ni, no = s->no, P = s->P, M = s->M, ma = p * ni;
    /* numerators: beta_o = -(1/c_o) L_p^-T u_o with u_o = Q_o[0..p][0..m) alpha */
    int pp = p + 1;
    for (int o = 0; o < no; o++) {
        const double *Qo = s->Q + (size_t)o * M * P;
        for (int cidx = 0; cidx < ni; cidx++) {
            double *u = s->U + (size_t)(o * ni + cidx) * pp;
            const double *al = s->rhs + (size_t)cidx * ma;
            memcpy(u, Qo + (size_t)(ma + cidx) * P, (size_t)pp * sizeof *u); /* alpha_p = I */
            for (int q = 0; q < ma; q++) {
                const double *qc = Qo + (size_t)q * P, a = al[q];
                for (int r = 0; r < pp; r++)
                    u[r] += qc[r] * a;
            }
        }
    }
    /* B_o(z) = zvec^T beta_o = -(1/c_o) (L_p^-1 zvec)^T u_o: one complex forward
     * substitution per pole instead of a triangular solve per output */
    for (int e = 0; e < nk; e++) {
        double complex z = cexp(-s->lam[e] * s->dt), zj = 1.0;
        double complex *g = s->g;
        for (int j = 0; j < pp; j++, zj *= z) {
            double complex acc = zj;
            for (int q = 0; q < j; q++)
                acc -= s->L[(size_t)q * P + j] * g[q];
            g[j] = acc / s->L[(size_t)j * P + j];
        }
        for (int o = 0; o < no; o++) {
            double complex acc = 0.0;
            for (int cidx = 0; cidx < ni; cidx++) {
                const double *u = s->U + (size_t)(o * ni + cidx) * pp;
                double complex b = 0.0;
                for (int j = 0; j < pp; j++)
                    b += g[j] * u[j];
                acc += b * s->v[(size_t)e * ni + cidx];
            }
            s->shape[(size_t)e * no + o] = -acc / s->c[o];
        }
    }
}

ema_status idf_lscf_order(idf_lscf *s, int p, double f_lo_hz, double f_hi_hz, double zeta_max,
                          idf_lscf_poles *out, ema_error *err)
{
    int ni = s->ni, M = s->M;
    if (p < 1 || p > s->pmax || p <= s->p_done)
        return ema_error_set(err, EMA_EARG, NULL, 0, "lscf: order %d out of sequence", p);
    update_c(s, p);
    int m = (p + 1) * ni, ma = p * ni;
    for (int cidx = 0; cidx < m; cidx++)
        for (int r = 0; r < m; r++) {
            int a = r < cidx ? r : cidx, b = r < cidx ? cidx : r; /* upper triangle of C */
            s->D[(size_t)cidx * m + r] = s->T[(size_t)cidx * M + r] - s->C[(size_t)b * M + a];
        }
    s->m_cur = m;
    ema_status st = solve_alpha(s, m, err);
    if (st)
        return st;
    if ((st = companion_roots(s, p, err)))
        return st;
    int n = ma, nk = 0;
    for (int e = 0; e < n; e++) {
        double complex z = s->wr[e] + I * s->wi[e];
        if (cabs(z) == 0.0)
            continue;
        double complex lam = -clog(z) / s->dt;
        double wn = cabs(lam), fn = wn / (2.0 * M_PI), zeta = -creal(lam) / wn;
        if (!(cimag(lam) > 0.0) || !(zeta > 0.0) || zeta > zeta_max || fn < f_lo_hz ||
            fn > f_hi_hz)
            continue;
        s->lam[nk] = lam;
        if (ni == 1) {
            s->v[nk] = 1.0;
        } else {
            /* right null vector of A(z) (ni x ni) from its smallest singular pair: far
             * cheaper than the companion's eigenvectors for the few poles kept */
            double complex zr = 1.0;
            for (int q = 0; q < ni * ni; q++)
                s->Az[q] = 0.0;
            for (int rr = 0; rr <= p; rr++, zr *= z)
                for (int cidx = 0; cidx < ni; cidx++)
                    for (int i = 0; i < ni; i++) {
                        double a = rr < p ? s->rhs[(size_t)cidx * ma + rr * ni + i] : (i == cidx);
                        s->Az[(size_t)cidx * ni + i] += a * zr;
                    }
            if (LAPACKE_zgesvd(LAPACK_COL_MAJOR, 'N', 'A', ni, ni, s->Az, ni, s->svs, NULL, 1,
                               s->vt, ni, s->sup) != 0)
                return ema_error_set(err, EMA_ENUMERIC, NULL, 0,
                                     "lscf: null vector of A(z) failed at order %d", p);
            for (int i = 0; i < ni; i++) /* last row of V^H, conjugated */
                s->v[(size_t)nk * ni + i] = conj(s->vt[(size_t)i * ni + ni - 1]);
        }
        nk++;
    }
    out->n = nk;
    out->lambda = s->lam;
    out->shape = s->shape;
    if (nk == 0)
        return EMA_OK;
    numerator_shapes(s, p, nk);
    return EMA_OK;
}
