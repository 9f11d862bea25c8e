/* fit_ident.c - Fisher information, confidence intervals, correlations and
 * weak directions from the SVD of the weighted Jacobian.
 *
 * Design: with J = U S V^T (J = QR by LAPACK, then GSL's one-sided Jacobi
 * SVD of R, accurate for small singular values), the Fisher information is J^T J = V S^2 V^T and the
 * covariance of ln p is s^2 V S^-2 V^T; it is never formed by inverting
 * J^T J, which would square the condition number.  A direction whose
 * singular value is below sv_ratio_singular of the largest makes the
 * covariance meaningless, so it is an error naming the parameters that
 * carry the direction; directions below sv_ratio_weak are reported as not
 * identifiable.  Intervals are exp(+-t sd) around p (multiplicative),
 * because the fit works in ln p.
 */
#include "fit_ident.h"

#include <gsl/gsl_cdf.h>
#include <gsl/gsl_linalg.h>
#include <lapacke.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

fit_ident_params fit_ident_default_params(void)
{
    fit_ident_params p = {.sv_ratio_weak = 1e-3,
                          .sv_ratio_singular = 1e-12,
                          .scale_by_residual = 1,
                          .level = 0.95};
    return p;
}

void fit_ident_free(fit_ident *id)
{
    if (!id)
        return;
    free(id->sd), free(id->cov), free(id->corr), free(id->sv), free(id->V);
    memset(id, 0, sizeof *id);
}

ema_status fit_ident_compute(const fit_ident_params *ip, int npar, int nres, const double *J,
                             const double *r, const char *const *names, fit_ident *out,
                             ema_error *err)
{
    fit_ident_params P = ip ? *ip : fit_ident_default_params();
    memset(out, 0, sizeof *out);
    if (npar < 1 || nres <= npar)
        return ema_error_set(err, EMA_EARG, NULL, 0,
                             "identifiability needs more residuals (%d) than parameters (%d)",
                             nres, npar);
    for (size_t i = 0; i < (size_t)nres * npar; i++)
        if (!isfinite(J[i]))
            return ema_error_set(err, EMA_ENUMERIC, NULL, 0, "the Jacobian is not finite");
    size_t np = (size_t)npar;
    out->npar = npar;
    out->nres = nres;
    out->sd = malloc(np * sizeof(double));
    out->cov = malloc(np * np * sizeof(double));
    out->corr = malloc(np * np * sizeof(double));
    out->sv = malloc(np * sizeof(double));
    out->V = malloc(np * np * sizeof(double));
    gsl_matrix *A = gsl_matrix_alloc((size_t)nres, np), *V = gsl_matrix_alloc(np, np);
    gsl_vector *S = gsl_vector_alloc(np);
    ema_status st = EMA_OK;
    if (!out->sd || !out->cov || !out->corr || !out->sv || !out->V || !A || !V || !S) {
        st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for identifiability");
        goto out;
    }
    /* J = Q R first (LAPACK, blocked): R has J's singular values and right
     * singular vectors, and the Jacobi SVD then sweeps npar-long columns
     * instead of nres-long ones */
    memcpy(A->data, J, (size_t)nres * np * sizeof(double));
    if (LAPACKE_dgeqrf(LAPACK_ROW_MAJOR, nres, npar, A->data, npar, S->data) != 0) {
        st = ema_error_set(err, EMA_ENUMERIC, NULL, 0, "QR of the Jacobian failed");
        goto out;
    }
    gsl_matrix_view R = gsl_matrix_submatrix(A, 0, 0, np, np);
    for (size_t i = 1; i < np; i++)
        for (size_t k = 0; k < i; k++)
            gsl_matrix_set(&R.matrix, i, k, 0.0);
    if (gsl_linalg_SV_decomp_jacobi(&R.matrix, V, S) != GSL_SUCCESS) {
        st = ema_error_set(err, EMA_ENUMERIC, NULL, 0, "SVD of the Jacobian failed");
        goto out;
    }
    for (size_t k = 0; k < np; k++)
        out->sv[k] = gsl_vector_get(S, k);
    memcpy(out->V, V->data, np * np * sizeof(double));
    double s1 = out->sv[0];
    if (!(s1 > 0)) {
        st = ema_error_set(err, EMA_ENUMERIC, NULL, 0,
                           "singular fit: the residuals do not depend on any parameter");
        goto out;
    }
    for (int k = 0; k < npar; k++) {
        double ratio = out->sv[k] / s1;
        if (ratio < P.sv_ratio_singular) {
            /* name the parameters that carry the null direction */
            char who[512] = "";
            size_t len = 0;
            for (int j = 0; j < npar && len + 40 < sizeof who; j++)
                if (fabs(out->V[(size_t)j * np + (size_t)k]) > 0.2)
                    len += (size_t)snprintf(who + len, sizeof who - len, "%s%s",
                                            len ? ", " : "", names ? names[j] : "?");
            st = ema_error_set(err, EMA_ENUMERIC, NULL, 0,
                               "singular fit: the data do not determine a combination of %s "
                               "(singular value ratio %.2g)",
                               who, ratio);
            goto out;
        }
        if (ratio < P.sv_ratio_weak)
            out->n_weak++;
    }
    double rr = 0;
    for (int i = 0; i < nres; i++)
        rr += r[i] * r[i];
    out->s2 = P.scale_by_residual ? rr / (nres - npar) : 1.0;
    out->t_quant = gsl_cdf_tdist_Pinv(0.5 + 0.5 * P.level, (double)(nres - npar));
    for (size_t a = 0; a < np; a++)
        for (size_t b = 0; b < np; b++) {
            double c = 0;
            for (size_t k = 0; k < np; k++)
                c += out->V[a * np + k] * out->V[b * np + k] / (out->sv[k] * out->sv[k]);
            out->cov[a * np + b] = out->s2 * c;
        }
    for (size_t a = 0; a < np; a++)
        out->sd[a] = sqrt(out->cov[a * np + a]);
    for (size_t a = 0; a < np; a++)
        for (size_t b = 0; b < np; b++)
            out->corr[a * np + b] = out->cov[a * np + b] / (out->sd[a] * out->sd[b]);
out:
    if (A)
        gsl_matrix_free(A);
    if (V)
        gsl_matrix_free(V);
    if (S)
        gsl_vector_free(S);
    if (st != EMA_OK)
        fit_ident_free(out);
    return st;
}

ema_status fit_ident_compute_seen(const fit_ident_params *ip, int npar, int nres,
                                  const double *J, const double *r, const char *const *names,
                                  fit_ident *out, ema_error *err)
{
    memset(out, 0, sizeof *out);
    if (npar < 1 || nres < 1)
        return fit_ident_compute(ip, npar, nres, J, r, names, out, err);
    fit_ident_params P = ip ? *ip : fit_ident_default_params();
    int *seen = malloc((size_t)npar * sizeof *seen), ns = 0;
    double *norm = malloc((size_t)npar * sizeof *norm), big = 0;
    if (!seen || !norm) {
        free(seen), free(norm);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for identifiability");
    }
    for (int j = 0; j < npar; j++) {
        double s = 0;
        for (int i = 0; i < nres; i++)
            s += J[(size_t)i * npar + j] * J[(size_t)i * npar + j];
        norm[j] = sqrt(s);
        big = fmax(big, norm[j]);
    }
    for (int j = 0; j < npar; j++)
        if (norm[j] > P.sv_ratio_singular * big)
            seen[ns++] = j;
    free(norm);
    if (ns == npar || ns == 0) {
        free(seen);
        return fit_ident_compute(ip, npar, nres, J, r, names, out, err);
    }
    double *Js = malloc((size_t)nres * ns * sizeof *Js);
    const char **ns_names = malloc((size_t)ns * sizeof *ns_names);
    fit_ident sub;
    memset(&sub, 0, sizeof sub);
    ema_status st = Js && ns_names ? EMA_OK
                                   : ema_error_set(err, EMA_ENOMEM, NULL, 0,
                                                   "out of memory for identifiability");
    if (st == EMA_OK) {
        for (int i = 0; i < nres; i++)
            for (int a = 0; a < ns; a++)
                Js[(size_t)i * ns + a] = J[(size_t)i * npar + seen[a]];
        for (int a = 0; a < ns; a++)
            ns_names[a] = names ? names[seen[a]] : NULL;
        st = fit_ident_compute(ip, ns, nres, Js, r, names ? ns_names : NULL, &sub, err);
    }
    size_t np = (size_t)npar;
    if (st == EMA_OK) {
        out->npar = npar, out->nres = nres, out->s2 = sub.s2, out->t_quant = sub.t_quant;
        out->n_weak = sub.n_weak + (npar - ns);
        out->sd = malloc(np * sizeof(double));
        out->cov = calloc(np * np, sizeof(double));
        out->corr = calloc(np * np, sizeof(double));
        out->sv = calloc(np, sizeof(double));
        out->V = calloc(np * np, sizeof(double));
        if (!out->sd || !out->cov || !out->corr || !out->sv || !out->V)
            st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for identifiability");
    }
    if (st == EMA_OK) {
        for (size_t j = 0; j < np; j++)
            out->sd[j] = INFINITY, out->corr[j * np + j] = 1;
        for (int a = 0; a < ns; a++) {
            size_t ja = (size_t)seen[a];
            out->sd[ja] = sub.sd[a];
            out->sv[a] = sub.sv[a];
            for (int b = 0; b < ns; b++) {
                size_t jb = (size_t)seen[b];
                out->cov[ja * np + jb] = sub.cov[(size_t)a * ns + b];
                out->corr[ja * np + jb] = sub.corr[(size_t)a * ns + b];
                out->V[ja * np + (size_t)b] = sub.V[(size_t)a * ns + b];
            }
        }
        /* the unseen ones: a zero singular value each, after the others */
        for (int j = 0, k = ns; j < npar; j++) {
            int is_seen = 0;
            for (int a = 0; a < ns && !is_seen; a++)
                is_seen = seen[a] == j;
            if (!is_seen)
                out->V[(size_t)j * np + (size_t)k++] = 1;
        }
    }
    if (st != EMA_OK)
        fit_ident_free(out);
    fit_ident_free(&sub);
    free(Js), free(ns_names), free(seen);
    return st;
}

void fit_ident_interval(const fit_ident *id, int j, double p, int is_log, double *lo,
                        double *hi)
{
    if (!is_log) {
        *lo = p - id->t_quant * id->sd[j];
        *hi = p + id->t_quant * id->sd[j];
        return;
    }
    double f = exp(id->t_quant * id->sd[j]);
    *lo = p / f;
    *hi = p * f;
}
