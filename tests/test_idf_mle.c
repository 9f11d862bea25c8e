/* test_idf_mle.c - the variable-projection maximum-likelihood core
 * (identify/idf_mle.c) against slow obvious references, on data from a
 * pole-residue generator written here (not model/):
 *   - the cost equals a direct weighted least-squares solve per FRF;
 *   - its gradient, as used by the optimiser, matches central differences;
 *   - from a perturbed start the optimiser returns the noise-free truth;
 *   - the Cramer-Rao covariance matches the scatter over noise draws;
 *   - an exponential-window decay is undone (poles of the structure).
 */
#include <complex.h>
#include <lapacke.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "identify.h"
#include "idf_mle.h"

enum { NL = 120, NJ = 12, NP = 3 };

typedef struct {
    double f[NL], g[NL], c[NJ], shift[NJ];
    double complex lam[NP], R[NJ][NP], H[NJ * NL], H0[NJ * NL];
    double upper[NJ];
} problem;

/* Two heavily damped overlapping poles and a lighter one, random residues,
 * a constant upper residual, noise sd 1/(c_j g_k). */
static void make_problem(problem *p, uint64_t *rng, double noise, int windowed)
{
    const double fn[NP] = {31.0, 36.0, 75.0}, zt[NP] = {0.22, 0.18, 0.09};
    for (int k = 0; k < NL; k++) {
        p->f[k] = 20.0 + 1.5 * k;
        p->g[k] = 1.0 / (noise * (1.0 + 0.5 * sin(0.05 * k)));
    }
    for (int r = 0; r < NP; r++) {
        double w = 2 * M_PI * fn[r];
        p->lam[r] = -zt[r] * w + I * w * sqrt(1 - zt[r] * zt[r]);
    }
    for (int j = 0; j < NJ; j++) {
        p->c[j] = 1.0 / (0.5 + th_rand_uniform(rng));
        p->shift[j] = windowed ? (j < NJ / 2 ? 4.0 : 6.0) : 0.0;
        p->upper[j] = th_rand_normal(rng) * 0.3;
        for (int r = 0; r < NP; r++)
            p->R[j][r] = cabs(p->lam[r]) * (th_rand_normal(rng) + 0.2 * I * th_rand_normal(rng));
        for (int k = 0; k < NL; k++) {
            double complex jw = I * 2 * M_PI * p->f[k], v = p->upper[j];
            for (int r = 0; r < NP; r++) {
                double complex l = p->lam[r] - p->shift[j];
                v += p->R[j][r] / (jw - l) + conj(p->R[j][r]) / (jw - conj(l));
            }
            p->H0[j * NL + k] = v;
            double s = 1.0 / (p->c[j] * p->g[k]) / sqrt(2.0);
            p->H[j * NL + k] = v + s * (th_rand_normal(rng) + I * th_rand_normal(rng));
        }
    }
}

/* Slow reference: per FRF, weighted least squares by the normal equations
 * in complex form (residues complex, conjugate terms explicit, upper
 * residual real constant and real jw term). */
static double slow_cost(const problem *p, int nm, const idf_pair *pp, const double complex *H)
{
    double complex lam[8];
    for (int r = 0; r < nm; r++)
        lam[r] = idf_pair_lambda(pp[r]);
    int nc = 2 * nm + 2;
    double total = 0.0;
    for (int j = 0; j < NJ; j++) {
        double A[2 * NL * 16], b[2 * NL];
        for (int k = 0; k < NL; k++) {
            double w = 2 * M_PI * p->f[k], wt = p->c[j] * p->g[k];
            double complex jw = I * w;
            for (int r = 0; r < nm; r++) {
                double complex l = lam[r] - p->shift[j];
                double complex u = 1.0 / (jw - l), v = 1.0 / (jw - conj(l));
                double complex c1 = u + v, c2 = I * (u - v);
                A[(2 * r) * 2 * NL + k] = wt * creal(c1), A[(2 * r) * 2 * NL + NL + k] = wt * cimag(c1);
                A[(2 * r + 1) * 2 * NL + k] = wt * creal(c2);
                A[(2 * r + 1) * 2 * NL + NL + k] = wt * cimag(c2);
            }
            A[(2 * nm) * 2 * NL + k] = wt, A[(2 * nm) * 2 * NL + NL + k] = 0.0;
            A[(2 * nm + 1) * 2 * NL + k] = 0.0;
            A[(2 * nm + 1) * 2 * NL + NL + k] = wt * w / (2 * M_PI * p->f[NL - 1]);
            b[k] = wt * creal(H[j * NL + k]), b[NL + k] = wt * cimag(H[j * NL + k]);
        }
        double A2[2 * NL * 16], b2[2 * NL];
        memcpy(A2, A, sizeof A2), memcpy(b2, b, sizeof b2);
        LAPACKE_dgels(LAPACK_COL_MAJOR, 'N', 2 * NL, nc, 1, A2, 2 * NL, b2, 2 * NL);
        for (int k = 0; k < 2 * NL; k++) {
            double s = b[k];
            for (int q = 0; q < nc; q++)
                s -= A[q * 2 * NL + k] * b2[q];
            total += s * s;
        }
    }
    return total;
}

static idf_mle *make_mle(const problem *p, int windowed, const double complex *H)
{
    ema_error err;
    idf_mle *m = idf_mle_create(NL, NJ, 6, IDF_RES_UPPER, p->f, H, p->g, p->c,
                                windowed ? p->shift : NULL, &err);
    if (!m)
        printf("# idf_mle_create: %s\n", err.message);
    return m;
}

static void test_cost_and_gradient(uint64_t *rng)
{
    problem p;
    make_problem(&p, rng, 0.01, 1);
    idf_mle *m = make_mle(&p, 1, p.H);
    if (!m) {
        CHECK(0, "mle created");
        return;
    }
    idf_pair pp[NP];
    for (int r = 0; r < NP; r++)
        pp[r] = idf_pair_of(p.lam[r] * (1.0 + 0.02 * th_rand_normal(rng)) + 3.0 * th_rand_normal(rng));
    double c = idf_mle_cost(m, NP, pp), cs = slow_cost(&p, NP, pp, p.H);
    CHECK(fabs(c - cs) <= 1e-9 * cs, "cost = direct per-FRF weighted least squares (%.10g vs %.10g)",
          c, cs);
    double worst = 0.0, grad[2 * NP];
    idf_mle_gradient(m, NP, pp, grad);
    for (int t = 0; t < 2 * NP; t++) {
        double x = t % 2 ? pp[t / 2].b : pp[t / 2].a, h = 1e-6 * x;
        idf_pair lp[NP], lm[NP];
        memcpy(lp, pp, sizeof lp), memcpy(lm, pp, sizeof lm);
        if (t % 2)
            lp[t / 2].b += h, lm[t / 2].b -= h;
        else
            lp[t / 2].a += h, lm[t / 2].a -= h;
        double fd = (slow_cost(&p, NP, lp, p.H) - slow_cost(&p, NP, lm, p.H)) / (2 * h);
        worst = fmax(worst, fabs(fd - grad[t]) / (fabs(fd) + 1e-6 * cs / x));
    }
    CHECK(worst < 1e-4, "gradient = central differences of the direct cost (worst rel. %.2g)", worst);
    idf_mle_free(m);
}

static void test_recover(uint64_t *rng, int windowed)
{
    problem p;
    make_problem(&p, rng, 0.01, windowed);
    idf_mle *m = make_mle(&p, windowed, p.H0);
    if (!m) {
        CHECK(0, "mle created");
        return;
    }
    idf_pair pp[NP];
    double complex lam[NP];
    for (int r = 0; r < NP; r++)
        pp[r] = idf_pair_of(p.lam[r] * (1.0 + 0.03 * th_rand_normal(rng)) + 5.0 * th_rand_normal(rng));
    double cost;
    ema_error err;
    ema_status st = idf_mle_optimise(m, NP, pp, NULL, 200, &cost, &err);
    for (int r = 0; r < NP; r++)
        lam[r] = idf_pair_lambda(pp[r]);
    double worst = 0.0;
    for (int r = 0; r < NP; r++) {
        double best = INFINITY;
        for (int q = 0; q < NP; q++)
            best = fmin(best, cabs(lam[q] - p.lam[r]) / cabs(p.lam[r]));
        worst = fmax(worst, best);
    }
    CHECK(st == EMA_OK && worst < 1e-7, "%s: noise-free poles recovered from a 3 %% start (worst "
          "%.2g, cost %.3g, %ld evaluations)", windowed ? "windowed" : "rectangular", worst, cost,
          idf_mle_evals(m));
    double complex R[NJ * NP];
    st = idf_mle_residues(m, NP, pp, R, NULL, NULL, &err);
    double rw = 0.0;
    for (int j = 0; j < NJ; j++)
        for (int r = 0; r < NP; r++)
            for (int q = 0; q < NP; q++)
                if (cabs(lam[q] - p.lam[r]) < 1e-3 * cabs(p.lam[r]))
                    rw = fmax(rw, cabs(R[j * NP + q] - p.R[j][r]) / cabs(p.R[j][r]));
    CHECK(st == EMA_OK && rw < 1e-6, "%s: residues recovered (worst rel. %.2g)",
          windowed ? "windowed" : "rectangular", rw);
    idf_mle_free(m);
}

/* The Cramer-Rao standard deviations against the scatter of the estimates
 * over independent noise draws. */
static void test_crb(uint64_t *rng)
{
    enum { DRAWS = 40 };
    problem p;
    make_problem(&p, rng, 0.02, 0);
    double sum2[2 * NP] = {0}, crb[2 * NP] = {0};
    int ok = 1;
    for (int d = 0; d < DRAWS && ok; d++) {
        if (d > 0)
            for (int j = 0; j < NJ; j++)
                for (int k = 0; k < NL; k++) {
                    double s = 1.0 / (p.c[j] * p.g[k]) / sqrt(2.0);
                    p.H[j * NL + k] = p.H0[j * NL + k] +
                                      s * (th_rand_normal(rng) + I * th_rand_normal(rng));
                }
        idf_mle *m = make_mle(&p, 0, p.H);
        idf_pair pp[NP];
        for (int r = 0; r < NP; r++)
            pp[r] = idf_pair_of(p.lam[r]);
        double cost, cov[4 * NP * NP];
        ema_error err;
        ok = m && idf_mle_optimise(m, NP, pp, NULL, 200, &cost, &err) == EMA_OK;
        if (ok && d == 0) {
            ok = idf_mle_covariance(m, NP, pp, cov, &err) == EMA_OK;
            for (int t = 0; t < 2 * NP; t++)
                crb[t] = sqrt(cov[t * 2 * NP + t]);
        }
        for (int r = 0; r < NP && ok; r++) {
            idf_pair t = idf_pair_of(p.lam[r]);
            double ea = pp[r].a - t.a, eb = pp[r].b - t.b;
            sum2[2 * r] += ea * ea, sum2[2 * r + 1] += eb * eb;
        }
        idf_mle_free(m);
    }
    double lo = INFINITY, hi = 0.0;
    for (int t = 0; t < 2 * NP && ok; t++) {
        double ratio = sqrt(sum2[t] / DRAWS) / crb[t];
        lo = fmin(lo, ratio), hi = fmax(hi, ratio);
    }
    /* 40 draws: the sample sd is within about +-25 % of the true sd */
    CHECK(ok && lo > 0.7 && hi < 1.35, "Cramer-Rao sd matches the scatter over %d noise draws "
          "(ratios %.2f..%.2f)", DRAWS, lo, hi);
}

int main(void)
{
    uint64_t rng = th_seed("test_idf_mle", 5);
    test_cost_and_gradient(&rng);
    test_recover(&rng, 0);
    test_recover(&rng, 1);
    test_crb(&rng);
    return th_done();
}
