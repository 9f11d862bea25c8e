/* idf_lsfd.c - LSFD residues for absolute acceleration transmissibilities
 * and the mode-shape indicators.
 *
 * Design.  Base-excited structure M x'' + C x' + K x = C E y' + K E y (E: the
 * rigid-body vector of base motion y).  In relative coordinates u = x - E y,
 * M u'' + C u' + K u = -M E y'', so with the receptance
 * G(w) = (K + jwC - w^2 M)^-1 the absolute acceleration transmissibility is
 *     T(w) = E + w^2 G(w) M E.
 * Expand G in first-order modes, G = sum_r [A_r/(jw - l_r) + cc], and use
 * (jw)^2/(jw - l) = jw + l + l^2/(jw - l).  Two exact sum rules of a second-
 * order system, sum_r (A_r + cc) = 0 (G ~ 1/w^2 at high frequency) and
 * sum_r (l_r A_r + cc) = M^-1, cancel the jw term and the constant E, leaving
 *     T_o(w) = sum_r [R_or/(jw - l_r) + cc],   R_or = -l_r^2 (A_r M E)_o,
 * a pure pole-residue form with residues proportional to the mode shape
 * (A_r = psi_r psi_r^T / a_r).  Hence the in-band modes are fitted exactly as
 * for a receptance, and T -> 1 at w -> 0 is carried by the residues
 * themselves (sum -2 Re(R/l) = 1), not by a residual.
 * Out-of-band modes then look like this over the band:
 *   a mode far above (|l| >> w):  R/(jw-l) + cc = -2Re(R/l) - jw 2Re(R/l^2) - ...
 *       a real constant plus a real multiple of jw  -> upper residual {1, jw};
 *   a mode far below (|l| << w):  R/(jw-l) + cc = 2Re(R)/(jw) + 2Re(R l)/(jw)^2 + ...
 *       real multiples of 1/(jw) and 1/(jw)^2       -> lower residual.
 * (This differs from a receptance, whose lower and upper residuals are a
 * mass line -1/w^2 and a constant: a transmissibility's low band-edge limit
 * is the constant, and rigid-body motion is already in the modes.)
 *
 * Real unknowns: R = a + jb multiplies P1 = 1/(jw-l) + 1/(jw-l*) and
 * P2 = j/(jw-l) - j/(jw-l*), so conjugate residues are enforced.  The matrix
 * [Re; Im] of the columns is the same for every output, so one rank-revealing
 * QR (dgelsy, NRHS = number of FRFs) solves them all; columns are scaled to
 * unit norm first so that residual and modal columns are comparable.
 */
#include "idf_lsfd.h"

#include <gsl/gsl_cblas.h>
#include <lapacke.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "identify.h"

/* Relative rank threshold of the shared QR: columns below it (duplicate
 * poles) get no weight instead of huge cancelling residues. */
#define LSFD_RCOND 1e-12

struct idf_lsfd {
    int nl_max, nrhs, nm_max, res, ncol_max;
    double *A, *A0, *B, *S, *cs; /* A, A0 (unweighted basis): [ncol][2nl]; B, S (synthesis):
                                    [nrhs][2nl]; cs: [ncol] column scales */
    lapack_int *jpvt;
};

static int nres_of(int res)
{
    return (res & IDF_RES_UPPER ? 2 : 0) + (res & IDF_RES_LOWER ? 2 : 0);
}

idf_lsfd *idf_lsfd_create(int nl, int nrhs, int nm_max, int residuals, ema_error *err)
{
    if (nl < 1 || nrhs < 1 || nm_max < 0) {
        ema_error_set(err, EMA_EARG, NULL, 0, "lsfd: bad sizes");
        return NULL;
    }
    idf_lsfd *h = calloc(1, sizeof *h);
    if (!h) {
        ema_error_set(err, EMA_ENOMEM, NULL, 0, "lsfd: out of memory");
        return NULL;
    }
    h->nl_max = nl, h->nrhs = nrhs, h->nm_max = nm_max, h->res = residuals;
    h->ncol_max = 2 * nm_max + nres_of(residuals);
    size_t rows = 2 * (size_t)nl, nc = (size_t)h->ncol_max + 1;
    h->A = malloc(rows * nc * sizeof(double));
    h->B = malloc(rows * (size_t)nrhs * sizeof(double));
    h->A0 = malloc(rows * nc * sizeof(double));
    h->S = malloc(rows * (size_t)nrhs * sizeof(double));
    h->cs = malloc(nc * sizeof(double));
    h->jpvt = malloc(nc * sizeof(lapack_int));
    if (!h->A || !h->A0 || !h->S || !h->B || !h->cs || !h->jpvt) {
        idf_lsfd_free(h);
        ema_error_set(err, EMA_ENOMEM, NULL, 0, "lsfd: out of memory");
        return NULL;
    }
    return h;
}

void idf_lsfd_free(idf_lsfd *h)
{
    if (!h)
        return;
    free(h->A), free(h->A0), free(h->S), free(h->B), free(h->cs), free(h->jpvt);
    free(h);
}

/* 1/(jw - l) in real arithmetic (no library complex division in the hot loop). */
static void inv_jw(double om, double complex l, double *re, double *im)
{
    double a = -creal(l), b = om - cimag(l), d = a * a + b * b;
    *re = a / d, *im = -b / d;
}

ema_status idf_lsfd_run_n(idf_lsfd *h, int nl, int nrhs, const double *f_hz, const double *w,
                        const double complex *H, int nm, const double complex *lam,
                        double complex *R, double complex *Hs, ema_error *err)
{
    if (nl < 1 || nl > h->nl_max || nrhs < 1 || nrhs > h->nrhs)
        return ema_error_set(err, EMA_EARG, NULL, 0,
                             "lsfd: %d lines, %d FRFs; workspace for %d, %d", nl, nrhs,
                             h->nl_max, h->nrhs);
    int rows = 2 * nl;
    if (nm > h->nm_max)
        return ema_error_set(err, EMA_EARG, NULL, 0, "lsfd: %d poles, workspace for %d", nm,
                             h->nm_max);
    int ncol = 2 * nm + nres_of(h->res);
    if (ncol > rows)
        return ema_error_set(err, EMA_ERANGE, NULL, 0,
                             "lsfd: %d unknowns per FRF but only %d band lines", ncol, nl);
    double wref = 2.0 * M_PI * f_hz[nl - 1];
    double *A0 = h->A0;
    /* unweighted basis, rows 0..nl-1 real parts, nl..2nl-1 imaginary parts */
    for (int k = 0; k < nl; k++) {
        double om = 2.0 * M_PI * f_hz[k];
        int col = 0;
        for (int r = 0; r < nm; r++, col += 2) {
            double ar, ai, br, bi;
            inv_jw(om, lam[r], &ar, &ai);
            inv_jw(om, conj(lam[r]), &br, &bi);
            /* P1 = a + b, P2 = j a - j b */
            A0[(size_t)col * rows + k] = ar + br;
            A0[(size_t)col * rows + nl + k] = ai + bi;
            A0[(size_t)(col + 1) * rows + k] = -ai + bi;
            A0[(size_t)(col + 1) * rows + nl + k] = ar - br;
        }
        double x = om / wref;
        if (h->res & IDF_RES_UPPER) {
            /* 1 and j w / wref */
            A0[(size_t)col * rows + k] = 1.0, A0[(size_t)col * rows + nl + k] = 0.0, col++;
            A0[(size_t)col * rows + k] = 0.0, A0[(size_t)col * rows + nl + k] = x, col++;
        }
        if (h->res & IDF_RES_LOWER) {
            /* wref/(j w) = -j/x and (wref/(j w))^2 = -1/x^2 */
            A0[(size_t)col * rows + k] = 0.0, A0[(size_t)col * rows + nl + k] = -1.0 / x, col++;
            A0[(size_t)col * rows + k] = -1.0 / (x * x), A0[(size_t)col * rows + nl + k] = 0.0, col++;
        }
        double wk = w ? w[k] : 1.0;
        for (int o = 0; o < nrhs; o++) {
            double complex v = H[(size_t)o * nl + k];
            h->B[(size_t)o * rows + k] = wk * creal(v);
            h->B[(size_t)o * rows + nl + k] = wk * cimag(v);
        }
    }
    for (int col = 0; col < ncol; col++) {
        double ss = 0.0;
        for (int k = 0; k < rows; k++) {
            double wk = w ? w[k % nl] : 1.0;
            double v = wk * A0[(size_t)col * rows + k];
            h->A[(size_t)col * rows + k] = v;
            ss += v * v;
        }
        h->cs[col] = ss > 0.0 ? 1.0 / sqrt(ss) : 1.0;
        for (int k = 0; k < rows; k++)
            h->A[(size_t)col * rows + k] *= h->cs[col];
    }
    memset(h->jpvt, 0, (size_t)(ncol + 1) * sizeof(lapack_int));
    lapack_int rank;
    lapack_int info = LAPACKE_dgelsy(LAPACK_COL_MAJOR, rows, ncol, nrhs, h->A, rows, h->B, rows,
                                     h->jpvt, LSFD_RCOND, &rank);
    if (info != 0)
        return ema_error_set(err, EMA_ENUMERIC, NULL, 0, "lsfd: least squares failed (%d)",
                             (int)info);
    for (int o = 0; o < nrhs; o++) {
        double *x = h->B + (size_t)o * rows;
        for (int col = 0; col < ncol; col++)
            x[col] *= h->cs[col];
        for (int r = 0; r < nm; r++)
            R[(size_t)o * nm + r] = x[2 * r] + I * x[2 * r + 1];
    }
    if (Hs) {
        cblas_dgemm(CblasColMajor, CblasNoTrans, CblasNoTrans, rows, nrhs, ncol, 1.0, A0, rows,
                    h->B, rows, 0.0, h->S, rows);
        for (int o = 0; o < nrhs; o++)
            for (int k = 0; k < nl; k++)
                Hs[(size_t)o * nl + k] =
                    h->S[(size_t)o * rows + k] + I * h->S[(size_t)o * rows + nl + k];
    }
    return EMA_OK;
}

ema_status idf_lsfd_run(idf_lsfd *h, int nl, const double *f_hz, const double *w,
                        const double complex *H, int nm, const double complex *lam,
                        double complex *R, double complex *Hs, ema_error *err)
{
    return idf_lsfd_run_n(h, nl, h->nrhs, f_hz, w, H, nm, lam, R, Hs, err);
}

/* Sums of the 2x2 Gram matrix of [Re phi, Im phi]. */
static void gram2(const double complex *phi, int n, double *sxx, double *syy, double *sxy)
{
    *sxx = *syy = *sxy = 0.0;
    for (int i = 0; i < n; i++) {
        double x = creal(phi[i]), y = cimag(phi[i]);
        *sxx += x * x, *syy += y * y, *sxy += x * y;
    }
}

double idf_mpc(const double complex *phi, int n)
{
    double sxx, syy, sxy;
    gram2(phi, n, &sxx, &syy, &sxy);
    double tr = sxx + syy;
    if (!(tr > 0.0))
        return 0.0;
    return ((sxx - syy) * (sxx - syy) + 4.0 * sxy * sxy) / (tr * tr);
}

double idf_mpd_deg(const double complex *phi, int n)
{
    double sxx, syy, sxy;
    gram2(phi, n, &sxx, &syy, &sxy);
    /* principal direction of the points phi_i in the complex plane */
    double psi = 0.5 * atan2(2.0 * sxy, sxx - syy), cp = cos(psi), sp = sin(psi);
    double num = 0.0, den = 0.0;
    for (int i = 0; i < n; i++) {
        double a = cabs(phi[i]);
        if (!(a > 0.0))
            continue;
        double c = fabs(creal(phi[i]) * cp + cimag(phi[i]) * sp) / a;
        num += a * acos(c > 1.0 ? 1.0 : c);
        den += a;
    }
    return den > 0.0 ? num / den * 180.0 / M_PI : 0.0;
}

void idf_unit_scale(double complex *phi, int n)
{
    double complex s2 = 0.0;
    for (int i = 0; i < n; i++)
        s2 += phi[i] * phi[i];
    double complex rot = cexp(-0.5 * I * carg(s2));
    double amax = 0.0;
    int imax = -1;
    for (int i = 0; i < n; i++) {
        phi[i] *= rot;
        if (cabs(phi[i]) > amax)
            amax = cabs(phi[i]), imax = i;
    }
    if (imax < 0)
        return;
    double scale = (creal(phi[imax]) < 0.0 ? -1.0 : 1.0) / amax;
    for (int i = 0; i < n; i++)
        phi[i] *= scale;
}
