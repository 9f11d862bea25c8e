/* idf_interval.c - the uncertainties of the refinement's modes: Cramer-Rao
 * standard errors, the bootstrap over repeats, and the 95 % intervals (the
 * cluster sandwich over groups of outputs and the model error carried);
 * see the design note of idf_refine.c and docs/algorithms.md section 4. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "identify.h"
#include "idf_refine_impl.h"

/* Groups of outputs of the cluster sandwich: at most, and at least for
 * it to be made (fewer outputs: the Cramer-Rao interval alone). */
#define MAX_GROUPS 16
#define MIN_GROUPS 8
/* Bootstrap replicates and their refit iterations. */
#define NBOOT 20
#define ITER_BOOT 6

/* Standard errors of f and zeta of pair r from the covariance of (a, b). */
static void fz_se(idf_pair p, const double *cov, int q, int r, double *sf, double *sz)
{
    double sb = sqrt(p.b);
    double gf[2] = {0.0, 1.0 / (4.0 * M_PI * sb)};
    double gz[2] = {1.0 / (2.0 * sb), -p.a / (4.0 * p.b * sb)};
    double vf = 0.0, vz = 0.0;
    for (int u = 0; u < 2; u++)
        for (int v = 0; v < 2; v++) {
            double c = cov[(size_t)(2 * r + v) * q + 2 * r + u];
            vf += gf[u] * c * gf[v], vz += gz[u] * c * gz[v];
        }
    *sf = sqrt(fmax(vf, 0.0)), *sz = sqrt(fmax(vz, 0.0));
}

/* Cramer-Rao standard errors of the modes' f and zeta.  A singular
 * information matrix (a pole the data do not pin down, such as a held
 * --pick pole on nothing) leaves them at 0 ("not available"): it does not
 * fail the identification.  No memory for it does: zeros would then stand
 * for a shortage, not for the data. */
ema_status idf_rf_crb(idf_refine *h, idf_refine_out *out, ema_error *err)
{
    const model *m = &h->best;
    int q = 2 * m->n;
    double *cov = malloc((size_t)q * q * sizeof *cov);
    if (!cov)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "identify: out of memory (standard errors)");
    ema_status st = idf_mle_covariance(h->mle, m->n, m->p, cov, NULL);
    for (int r = 0; r < h->nmode; r++) {
        out->se_f_hz[r] = out->se_zeta[r] = 0.0;
        if (st)
            continue;
        fz_se(m->p[r], cov, q, r, &out->se_f_hz[r], &out->se_zeta[r]);
        out->se_f_hz[r] *= sqrt(h->var_scale), out->se_zeta[r] *= sqrt(h->var_scale);
    }
    free(cov);
    return EMA_OK;
}

/* Bootstrap over repeats: resample each output's repeats, refit from the
 * optimum, spread of f and zeta. */
ema_status idf_rf_bootstrap(idf_refine *h, idf_refine_out *out, ema_error *err)
{
    const idf_refine_in *in = &h->in;
    int nl = in->nl, nj = in->nrhs, ni = nj / in->no, nm = h->nmode, ntot = h->best.n;
    out->nboot = 0;
    if (in->nrep < 2 || !in->Hrep || nm == 0)
        return EMA_OK;
    double complex *Hb = malloc((size_t)nj * nl * sizeof *Hb);
    double *s1 = calloc(2 * (size_t)nm, sizeof *s1), *s2 = calloc(2 * (size_t)nm, sizeof *s2);
    if (!Hb || !s1 || !s2) {
        free(Hb), free(s1), free(s2);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "identify: out of memory (bootstrap)");
    }
    uint64_t rng = in->seed ? in->seed : 1;
    int nmed = 0;
    for (int b = 0; b < NBOOT; b++) {
        for (int o = 0; o < in->no; o++) {
            int n = in->nrep_of[o] < in->nrep ? in->nrep_of[o] : in->nrep, pick[64];
            for (int d = 0; d < n && d < 64; d++) {
                rng = rng * 6364136223846793005ULL + 1442695040888963407ULL;
                pick[d] = (int)((rng >> 33) % (uint64_t)n);
            }
            for (int i = 0; i < ni; i++) {
                int j = o * ni + i;
                for (int k = 0; k < nl; k++) {
                    double complex s = 0.0;
                    for (int d = 0; d < n && d < 64; d++)
                        s += in->Hrep[((size_t)j * in->nrep + pick[d]) * nl + k];
                    Hb[(size_t)j * nl + k] = n >= 2 ? s / n : in->H[(size_t)j * nl + k];
                }
            }
            if (b == 0)
                nmed += n;
        }
        idf_mle_set_data(h->mle, Hb);
        model t = h->best;
        idf_rf_optimise(h, &t, ITER_BOOT);
        int ok = isfinite(t.cost);
        for (int r = 0; r < nm && ok; r++)
            ok = !idf_rf_is_background(in, t.p[r], t.forced[r]) &&
                 fabs(idf_pair_f_hz(t.p[r]) / idf_pair_f_hz(h->best.p[r]) - 1.0) < 0.1;
        for (int r = 0; r < nm && ok; r++) {
            double f = idf_pair_f_hz(t.p[r]), z = idf_pair_zeta(t.p[r]);
            s1[2 * r] += f, s2[2 * r] += f * f, s1[2 * r + 1] += z, s2[2 * r + 1] += z * z;
        }
        out->nboot += ok;
    }
    idf_mle_set_data(h->mle, in->H);
    (void)idf_mle_cost(h->mle, ntot, h->best.p);
    double n = (double)nmed / in->no, B = out->nboot;
    double corr = n > 1.0 ? n / (n - 1.0) : 1.0;
    for (int r = 0; r < nm && out->nboot >= 2; r++) {
        double vf = (s2[2 * r] - s1[2 * r] * s1[2 * r] / B) / (B - 1.0);
        double vz = (s2[2 * r + 1] - s1[2 * r + 1] * s1[2 * r + 1] / B) / (B - 1.0);
        out->boot_f_hz[r] = sqrt(fmax(vf * corr, 0.0));
        out->boot_zeta[r] = sqrt(fmax(vz * corr, 0.0));
    }
    free(Hb), free(s1), free(s2);
    return EMA_OK;
}

/* Student's t quantile 0.975 with nu degrees of freedom (Cornish-Fisher
 * to nu^-2: within 0.5 % of the table from nu = 5). */
static double t975(double nu)
{
    double z = 1.959963985, z3 = z * z * z, z5 = z3 * z * z;
    return z + (z3 + z) / (4.0 * nu) + (5.0 * z5 + 16.0 * z3 + 3.0 * z) / (96.0 * nu * nu);
}

/* Model error carried: with the model right, the line weights of the
 * measured noise change how precise the poles are, not where they are; the
 * chosen model refitted with every line weighted alike moves each pole by
 * what the model does not explain (a line part of the weights that rises
 * at the resonances, where the repeats differ by more than the noise: the
 * animal's stance changes from record to record).  The move is added to
 * the interval's half-width.  Without a measured noise all lines already
 * weigh alike.  A refit that does not converge adds nothing (the interval
 * is then the sandwich's alone). */
static ema_status weight_shift(idf_refine *h, idf_refine_out *out, ema_error *err)
{
    const idf_refine_in *in = &h->in;
    int nl = in->nl, nm = h->nmode;
    if (!in->sigma || nm == 0)
        return EMA_OK;
    double *one = malloc((size_t)nl * sizeof *one);
    if (!one)
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "identify: out of memory (weights)");
    double gm = 0.0;
    for (int k = 0; k < nl; k++)
        gm += log(h->g[k]) / nl;
    for (int k = 0; k < nl; k++)
        one[k] = exp(gm);
    idf_mle *flat = idf_mle_create(nl, in->nrhs, IDF_REFINE_MAX, in->residuals, in->f_hz, in->H,
                                   one, h->c, in->shift, err);
    free(one);
    if (!flat)
        return err ? err->code : EMA_ENOMEM;
    idf_mle *full = h->mle;
    model t = h->best;
    h->mle = flat;
    idf_rf_optimise(h, &t, ITER_FULL);
    h->mle = full;
    for (int r = 0; r < nm && isfinite(t.cost); r++) {
        out->int_f_hz[r] += fabs(idf_pair_f_hz(t.p[r]) - idf_pair_f_hz(h->best.p[r]));
        out->int_zeta[r] += fabs(idf_pair_zeta(t.p[r]) - idf_pair_zeta(h->best.p[r]));
    }
    idf_mle_free(flat);
    return EMA_OK;
}

/* The cluster sandwich over groups of outputs.  Group g's data replaced by
 * the model at the optimum, the refit moves the poles by -A^-1 s_g to first
 * order (A the information of all the data, s_g the score of group g's
 * residuals), so the sum over groups of the squared moves is the sandwich
 * A^-1 (sum_g s_g s_g^T) A^-1, scaled by G/(G-1): a covariance that holds
 * whatever the noise is, so long as the groups are independent.  It needs
 * enough groups (MIN_GROUPS) to be an estimate.  int_* get the largest of
 * its t interval, the bootstrap's (which on truth sessions spread wider
 * than the sandwich for the lightest mode) and the Cramer-Rao one, and then
 * weight_shift's model error on top. */
ema_status idf_rf_intervals(idf_refine *h, idf_refine_out *out, ema_error *err)
{
    const idf_refine_in *in = &h->in;
    int nl = in->nl, nj = in->nrhs, ni = nj / in->no, nm = h->nmode, ntot = h->best.n;
    int G = in->no < MAX_GROUPS ? in->no : MAX_GROUPS, ok = 1;
    double qb = out->nboot >= 2 ? t975(out->nboot - 1.0) : 0.0;
    for (int r = 0; r < nm; r++)
        out->int_f_hz[r] = fmax(1.959963985 * out->se_f_hz[r], qb * out->boot_f_hz[r]),
        out->int_zeta[r] = fmax(1.959963985 * out->se_zeta[r], qb * out->boot_zeta[r]);
    out->interval = IDF_INTERVAL_CRB, out->ngroup = 0;
    if (G < MIN_GROUPS || nm == 0)
        return EMA_OK;
    double complex *Hs = malloc((size_t)nj * nl * sizeof *Hs);
    double complex *Hb = malloc((size_t)nj * nl * sizeof *Hb);
    double *acc = calloc(2 * (size_t)nm, sizeof *acc);
    if (!Hs || !Hb || !acc) {
        free(Hs), free(Hb), free(acc);
        return ema_error_set(err, EMA_ENOMEM, NULL, 0, "identify: out of memory (sandwich)");
    }
    ema_status st = idf_mle_residues(h->mle, ntot, h->best.p, NULL, Hs, NULL, err);
    for (int g = 0; g < G && !st && ok; g++) {
        memcpy(Hb, in->H, (size_t)nj * nl * sizeof *Hb);
        for (int o = g; o < in->no; o += G)
            memcpy(Hb + (size_t)o * ni * nl, Hs + (size_t)o * ni * nl,
                   (size_t)ni * nl * sizeof *Hb);
        idf_mle_set_data(h->mle, Hb);
        model t = h->best;
        idf_rf_optimise(h, &t, ITER_BOOT);
        ok = isfinite(t.cost);
        for (int r = 0; r < nm && ok; r++) {
            double df = idf_pair_f_hz(t.p[r]) - idf_pair_f_hz(h->best.p[r]);
            double dz = idf_pair_zeta(t.p[r]) - idf_pair_zeta(h->best.p[r]);
            acc[2 * r] += df * df, acc[2 * r + 1] += dz * dz;
        }
    }
    idf_mle_set_data(h->mle, in->H);
    (void)idf_mle_cost(h->mle, ntot, h->best.p);
    if (!st && ok) {
        double q = t975(G - 1.0), sc = (double)G / (G - 1.0);
        for (int r = 0; r < nm; r++) {
            out->int_f_hz[r] = fmax(out->int_f_hz[r], q * sqrt(sc * acc[2 * r]));
            out->int_zeta[r] = fmax(out->int_zeta[r], q * sqrt(sc * acc[2 * r + 1]));
        }
        out->interval = IDF_INTERVAL_SANDWICH, out->ngroup = G;
    }
    free(Hs), free(Hb), free(acc);
    return st ? st : weight_shift(h, out, err);
}

