/* mode_iter.c - the modes of frequency-dependent laws: each mode of the
 * first spectrum iterated to the laws at its own frequency, and what to do
 * when a mode has no such solution or two starts reach one mode.
 *
 * Design (docs/algorithms.md 6).  T(lambda; w) = lambda^2 M + lambda C(w)
 * + K(w) with w = Im lambda is solved by Newton steps on the Rayleigh
 * functional (the laws' change with w included) with inverse iteration on
 * the shape; a plain fixed-point iteration on w is the fallback, because
 * it walks to the real axis where a mode is overdamped at every w while
 * Newton's method, without a root, wanders.
 */
#include <lapacke.h>
#include <math.h>
#include <string.h>

#include "model_impl.h"

static const double two_pi = 6.283185307179586;

/* steps of the Newton iteration, then of the plain one from the start again */
enum { NEWTON_ITER_MAX = 30, MODE_ITER_MAX = 60 };
static const double mode_iter_tol = 1e-10;
/* Im lambda / |lambda| below which an iterated mode counts as overdamped
 * (zeta above 1 - 5e-7): its iterates, each allowed to halve Im lambda at
 * most, have walked down to the real axis */
static const double overdamped_ratio = 1e-3;

typedef enum { ITER_SETTLED, ITER_OVERDAMPED, ITER_UNSETTLED } iter_end;

/* At most maxit steps of the iteration of mdl_refine_mode from (*lam, x),
 * Newton steps (newton != 0) or plain ones; on ITER_SETTLED *lam and x
 * hold the eigenpair (x not yet normalised). */
static iter_end iterate_mode(mdl_model *m, double complex *lam, double complex *x, int newton,
                             int maxit)
{
    int n = m->n;
    double complex l = *lam;
    double complex *tp = m->tpx;
    for (int it = 0; it < maxit; it++) {
        double w = cimag(l);
        if (!(w > 0) || !isfinite(creal(l)))
            return ITER_UNSETTLED;
        if (w < overdamped_ratio * cabs(l))
            return ITER_OVERDAMPED;
        mdl_assemble(m, w);
        double complex num = 0, den = 0;
        for (int i = 0; i < n; i++) {
            double complex tx = 0, tpx = 0;
            for (int k = 0; k < n; k++) {
                double mk = m->mm[i * n + k], ck = m->cc[i * n + k], kk = m->kk[i * n + k];
                tx += (l * l * mk + l * ck + kk) * x[k];
                tpx += (2 * l * mk + ck) * x[k];
            }
            num += x[i] * tx;
            den += x[i] * tpx;
            tp[i] = tpx;
        }
        if (cabs(den) == 0)
            return ITER_UNSETTLED;
        double complex dl = -num / den;
        if (newton) {
            /* dl + g Im dl = -num / den, g = F_w / F_l */
            double complex fw = 0;
            for (int c = 0; c < m->d.nconn; c++) {
                const mdl_connector *cn = &m->d.conn[c];
                double complex kd = mdl_conn_kdyn(m, cn, w), kw = mdl_conn_kdyn_dw(m, cn, w);
                double complex sx = 0;
                for (int a = 0; a < m->snnz[c]; a++)
                    sx += m->sval[c][a] * x[m->sidx[c][a]];
                fw += (creal(kw) + l * (cimag(kw) / w - cimag(kd) / (w * w))) * sx * sx;
            }
            double complex g = fw / den;
            if (1 + cimag(g) == 0)
                return ITER_UNSETTLED;
            double y = cimag(dl) / (1 + cimag(g));
            dl = creal(dl) - creal(g) * y + I * y;
        }
        if (cimag(l + dl) < 0.5 * w)
            dl *= 0.5 * w / -cimag(dl);
        l += dl;
        for (int i = 0; i < n; i++)
            for (int k = 0; k < n; k++)
                m->z[k * n + i] = l * l * m->mm[i * n + k] + l * m->cc[i * n + k] +
                                  m->kk[i * n + k];
        memcpy(m->rhs, tp, (size_t)n * sizeof *tp);
        lapack_int info = LAPACKE_zsysv_work(LAPACK_COL_MAJOR, 'L', n, 1, m->z, n, m->ipiv,
                                             m->rhs, n, m->zwork, m->lzwork);
        /* info > 0: T(lambda) exactly singular, lambda is exact, keep x */
        if (info == 0) {
            double big = 0;
            for (int i = 0; i < n; i++)
                big = fmax(big, cabs(m->rhs[i]));
            if (big > 0 && isfinite(big))
                for (int i = 0; i < n; i++)
                    x[i] = m->rhs[i] / big;
        }
        if (cabs(dl) <= mode_iter_tol * cabs(l)) {
            *lam = l;
            return ITER_SETTLED;
        }
    }
    return ITER_UNSETTLED;
}

/* One mode of a frequency-dependent model: the pair (lambda, x) with
 * T(lambda; w) x = 0, T = lambda^2 M + lambda C(w) + K(w), at w = Im lambda.
 * Each step evaluates the laws at the current Im lambda, takes a Newton
 * step on the Rayleigh functional F = x^T T(lambda; Im lambda) x and one
 * inverse-iteration step for x (solve T(lambda) y = T' x).  F depends on
 * lambda directly (F_l = x^T T' x, T' = 2 lambda M + C) and through the
 * laws' w = Im lambda (F_w = x^T (lambda C_w + K_w) x), so the Newton step
 * solves F + F_l dlambda + F_w Im dlambda = 0 as two real equations.  The
 * plain step leaves F_w out: a fixed-point iteration on w, linear at the
 * rate |dIm lambda / dw|, which nears 1 where the laws change fast (a soft
 * fractional contact) and then needed more than 60 steps.  Either costs an
 * n x n complex factorisation per step instead of a 2n x 2n dggev.
 *
 * A mode can have no oscillating solution at all: with a fractional term
 * of order alpha < 1 the equivalent damping Im k_dyn / w grows without
 * bound as w falls, so a mode that is damped more at a lower frequency
 * may find, at every w, its eigenvalue's Im lambda below w (a leg on a
 * soft contact whose stiffness is mostly the fractional term's).  Newton's
 * method then has no root to settle on and wanders; the plain iteration
 * walks down to the real axis.  So Newton runs first, and when it does not
 * settle the plain iteration runs from the start again: settled, or
 * overdamped (*overdamped set; the mode is not a result and the caller
 * leaves it out, as the first spectrum's real eigenvalues are).  A step
 * may halve Im lambda at most, so an overshoot from a distant start is not
 * mistaken for that walk.  newton = 0: the plain iteration only.  On
 * return x is A-normalised at the final w. */
ema_status mdl_refine_mode(mdl_model *m, double complex *lam, double complex *x, int newton,
                           int *overdamped, ema_error *err)
{
    int n = m->n;
    double complex l = *lam;
    memcpy(m->xstart, x, (size_t)n * sizeof *x);
    iter_end e = newton ? iterate_mode(m, &l, x, 1, NEWTON_ITER_MAX) : ITER_UNSETTLED;
    if (e == ITER_UNSETTLED) {
        l = *lam;
        memcpy(x, m->xstart, (size_t)n * sizeof *x);
        e = iterate_mode(m, &l, x, 0, MODE_ITER_MAX);
    }
    *overdamped = e == ITER_OVERDAMPED;
    if (e == ITER_OVERDAMPED)
        return EMA_OK;
    if (e == ITER_UNSETTLED)
        return ema_error_set(err, EMA_ENUMERIC, NULL, 0,
                             "mode near %.2f Hz did not settle in %d Newton and %d plain "
                             "iterations",
                             cabs(*lam) / two_pi, NEWTON_ITER_MAX, MODE_ITER_MAX);
    mdl_assemble(m, cimag(l));
    double complex a = 0;
    for (int i = 0; i < n; i++) {
        double complex row = 0;
        for (int k = 0; k < n; k++)
            row += (2 * l * m->mm[i * n + k] + m->cc[i * n + k]) * x[k];
        a += x[i] * row;
    }
    if (cabs(a) == 0)
        return ema_error_set(err, EMA_ENUMERIC, NULL, 0, "defective mode near %.2f Hz",
                             cabs(l) / two_pi);
    double complex sa = csqrt(a);
    for (int i = 0; i < n; i++)
        x[i] /= sa;
    if (creal(l) > 1e-9 * cabs(l))
        return ema_error_set(err, EMA_ENUMERIC, NULL, 0,
                             "unstable mode %g%+gi rad/s: a parameter is negative", creal(l),
                             cimag(l));
    *lam = l;
    return EMA_OK;
}

/* Two starts whose Newton iterations ended on one eigenpair: the mode
 * stays with the start nearer to it, and the other start (Newton wanders
 * where its own mode has no solution, and may land on a neighbour's) is
 * iterated again by plain steps: its own mode, overdamped, or onto a
 * listed mode again (then left out, counted as merged).  Decided by
 * distance, not by the order of the starts.  Entries nm of m->mlam, mphi,
 * mfrom are compacted in place. */
ema_status mdl_resolve_merged(mdl_model *m, int *nm, ema_error *err)
{
    int n = m->n, k = *nm;
    for (int i = 0; i < k; i++) {
        for (int q = 0; q < i; q++) {
            double complex l = m->mlam[i];
            if (m->mfrom[q] < 0 || cabs(m->mlam[q] - l) > 1e-6 * cabs(l))
                continue;
            /* the loser: the start farther from the eigenpair */
            int lose = cabs(m->lam2[m->mfrom[i]] - l) < cabs(m->lam2[m->mfrom[q]] - l) ? q : i;
            int j = m->mfrom[lose];
            double complex l2 = m->lam2[j], *x = m->xmode;
            memcpy(x, m->phi2 + (size_t)j * n, (size_t)n * sizeof *x);
            int over, again = 0;
            ema_status st = mdl_refine_mode(m, &l2, x, 0, &over, err);
            if (st)
                return st;
            for (int r = 0; r < k && !over && !again; r++)
                again = r != lose && m->mfrom[r] >= 0 &&
                        cabs(m->mlam[r] - l2) <= 1e-6 * cabs(l2);
            m->noverdamped += over;
            m->nmerged += again;
            if (over || again) {
                m->mfrom[lose] = -1;
            } else {
                m->mlam[lose] = l2;
                memcpy(m->mphi + (size_t)lose * n, x, (size_t)n * sizeof *x);
            }
            if (lose == i)
                break;
        }
    }
    int keep = 0;
    for (int i = 0; i < k; i++)
        if (m->mfrom[i] >= 0) {
            m->mlam[keep] = m->mlam[i];
            m->mfrom[keep] = m->mfrom[i];
            memmove(m->mphi + (size_t)keep * n, m->mphi + (size_t)i * n,
                    (size_t)n * sizeof *m->mphi);
            keep++;
        }
    *nm = keep;
    return EMA_OK;
}

