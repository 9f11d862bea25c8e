/* test_idf_overlap.c - identification of heavily damped, overlapping mode
 * pairs (zeta 0.15-0.3, spacing below the half-power bandwidth 2 zeta f)
 * beside two lighter modes, through the whole of idf_run (PolyMAX, the
 * maximum-likelihood refinement, the final shapes), at several seeds and
 * noise levels.  The truth is a pole-residue sum written here (not model/):
 * random smooth real shapes with a little complexity, complex Gaussian noise
 * of a known, output- and line-dependent level given to idf_set_noise.
 * Every mode must come out with f within 0.5 %, zeta within 5 %, MAC >= 0.95,
 * no extra or missing modes, and the stated (Cramer-Rao) standard errors
 * must cover the truth about as often as they claim.  Two more cases are
 * exponentially windowed (poles moved by -1/tau per output), with the time
 * constants given through idf_set_window.
 */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ema_mac.h"
#include "harness.h"
#include "identify.h"

enum { NO = 20, NMODE = 4, NF = 300 };
static const double DF = 0.78125; /* Hz */

typedef struct {
    double f[NF];
    double complex H[NO * NF];
    double sigma[NO * NF];
    double fn[NMODE], zeta[NMODE];
    double complex lam[NMODE], shape[NMODE][NO];
    double tau[NO];             /* exponential window of each output, s (0 none) */
} truth;

static double complex pole(double f_hz, double zeta)
{
    double w = 2.0 * M_PI * f_hz;
    return -zeta * w + I * w * sqrt(1.0 - zeta * zeta);
}

/* A pair at 28-36 Hz with its spacing a fraction of the half-power
 * bandwidth, a mode near 80 Hz and one near 140 Hz. */
static void make_truth(truth *t, uint64_t *rng, double noise, int windowed)
{
    t->zeta[0] = 0.15 + 0.15 * th_rand_uniform(rng);
    t->zeta[1] = 0.15 + 0.15 * th_rand_uniform(rng);
    t->fn[0] = 28.0 + 8.0 * th_rand_uniform(rng);
    double bw = 2.0 * fmin(t->zeta[0], t->zeta[1]) * t->fn[0];
    t->fn[1] = t->fn[0] + (0.35 + 0.3 * th_rand_uniform(rng)) * bw;
    t->fn[2] = 75.0 + 10.0 * th_rand_uniform(rng), t->zeta[2] = 0.06 + 0.04 * th_rand_uniform(rng);
    t->fn[3] = 130.0 + 15.0 * th_rand_uniform(rng), t->zeta[3] = 0.05 + 0.05 * th_rand_uniform(rng);
    for (int r = 0; r < NMODE; r++) {
        t->lam[r] = pole(t->fn[r], t->zeta[r]);
        /* smooth shapes over the point index, distinct per mode */
        double ph = 2 * M_PI * th_rand_uniform(rng), k = 0.3 + 0.25 * r;
        for (int o = 0; o < NO; o++)
            t->shape[r][o] = cos(k * o + ph) + 0.3 * th_rand_normal(rng) +
                             0.05 * I * th_rand_normal(rng);
    }
    for (int k = 0; k < NF; k++)
        t->f[k] = k * DF;
    for (int o = 0; o < NO; o++) {
        double rms = 0.0;
        /* a window exp(-t/tau) on a decaying response moves its poles by -1/tau */
        t->tau[o] = windowed ? (o % 2 ? 0.25 : 0.3) : 0.0;
        double decay = windowed ? 1.0 / t->tau[o] : 0.0;
        for (int k = 0; k < NF; k++) {
            double complex jw = I * 2 * M_PI * t->f[k], v = 0.0;
            for (int r = 0; r < NMODE; r++) {
                double complex R = -t->lam[r] * 0.3 * t->shape[r][o], l = t->lam[r] - decay;
                v += R / (jw - l) + conj(R) / (jw - conj(l));
            }
            t->H[o * NF + k] = v;
            rms += creal(v * conj(v)) / NF;
        }
        double level = noise * sqrt(rms) * (0.6 + 0.8 * th_rand_uniform(rng));
        for (int k = 0; k < NF; k++) {
            double s = level * (1.0 + 0.4 * sin(0.02 * k));
            t->sigma[o * NF + k] = s;
            t->H[o * NF + k] += s / sqrt(2.0) * (th_rand_normal(rng) + I * th_rand_normal(rng));
        }
    }
}

typedef struct {
    int cases, bad_count, bad_f, bad_z, bad_mac, covered, checks;
    double worst_f, worst_z, worst_mac, z2;
} tally;

static void run_case(uint64_t seed, double noise, int windowed, tally *ty)
{
    uint64_t rng = seed;
    truth *t = malloc(sizeof *t);
    make_truth(t, &rng, noise, windowed);
    idf_params par = idf_default_params();
    ema_error err;
    idf *h = NULL;
    idf_create(NF, NO, 1, &par, &h, &err);
    ema_status st = h ? idf_set_noise(h, t->sigma, 1e6, &err) : err.code;
    if (!st && windowed)
        st = idf_set_window(h, t->tau, &err);
    if (!st)
        st = idf_run(h, t->f, t->H, NULL, &err);
    ty->cases++;
    if (st) {
        printf("# seed %llu noise %g: %s\n", (unsigned long long)seed, noise, err.message);
        ty->bad_count++;
        idf_free(h), free(t);
        return;
    }
    const idf_result *r = idf_get_result(h);
    if (r->nmode != NMODE) {
        ty->bad_count++;
        printf("# seed %llu noise %g: %d modes (truth %d)\n", (unsigned long long)seed, noise,
               r->nmode, NMODE);
    }
    for (int q = 0; q < NMODE; q++) {
        int best = -1;
        for (int m = 0; m < r->nmode; m++)
            if (best < 0 || fabs(r->modes[m].freq_hz - t->fn[q]) <
                                fabs(r->modes[best].freq_hz - t->fn[q]))
                best = m;
        if (best < 0)
            continue;
        const idf_mode *md = &r->modes[best];
        double ef = fabs(md->freq_hz - t->fn[q]) / t->fn[q];
        double ez = fabs(md->zeta - t->zeta[q]) / t->zeta[q];
        double mac = ema_mac(md->shape, t->shape[q], NO);
        ty->worst_f = fmax(ty->worst_f, ef), ty->worst_z = fmax(ty->worst_z, ez);
        ty->worst_mac = fmin(ty->worst_mac, mac);
        ty->bad_f += ef > 0.005, ty->bad_z += ez > 0.05, ty->bad_mac += mac < 0.95;
        double zf = (md->freq_hz - t->fn[q]) / md->se_f_hz, zz = (md->zeta - t->zeta[q]) / md->se_zeta;
        ty->covered += (fabs(zf) <= 1.96) + (fabs(zz) <= 1.96), ty->checks += 2;
        ty->z2 += zf * zf + zz * zz;
        if (ef > 0.005 || ez > 0.05 || mac < 0.95)
            printf("# seed %llu noise %g mode %d: f %.3f (%.3f) zeta %.4f (%.4f) MAC %.3f\n",
                   (unsigned long long)seed, noise, q + 1, md->freq_hz, t->fn[q], md->zeta,
                   t->zeta[q], mac);
    }
    idf_free(h);
    free(t);
}

int main(void)
{
    uint64_t seed = th_seed("test_idf_overlap", 2024);
    const double noise[2] = {0.003, 0.01};
    tally ty = {0};
    ty.worst_mac = 1.0;
    for (int n = 0; n < 2; n++)
        for (int s = 0; s < 4; s++)
            run_case(seed + 101 * (uint64_t)s + 7 * (uint64_t)n, noise[n], 0, &ty);
    CHECK(ty.bad_count == 0, "%d cases (4 seeds x noise 0.3 %%, 1 %% of the rms FRF): 4 modes each, no split or "
          "missing mode (%d wrong)", ty.cases, ty.bad_count);
    CHECK(ty.bad_f == 0, "every f within 0.5 %% (worst %.3f %%)", 100 * ty.worst_f);
    CHECK(ty.bad_z == 0, "every zeta within 5 %% (worst %.2f %%)", 100 * ty.worst_z);
    CHECK(ty.bad_mac == 0, "every MAC >= 0.95 (worst %.4f)", ty.worst_mac);
    double cover = ty.checks ? (double)ty.covered / ty.checks : 0.0;
    double rmsz = ty.checks ? sqrt(ty.z2 / ty.checks) : 0.0;
    /* 64 intervals: a true 95 % coverage falls below 85 % with probability < 0.2 % */
    CHECK(cover >= 0.85, "the 95 %% intervals (1.96 Cramer-Rao se) cover the truth in %.1f %% of "
          "%d cases", 100 * cover, ty.checks);
    CHECK(rmsz > 0.6 && rmsz < 1.6, "rms standardised error %.2f (1 when the se are right)", rmsz);
    /* exponentially windowed FRFs (tau 0.25 and 0.3 s on alternate outputs: zeta of the pair
     * would read 0.02 too high): with the time constants given, the structure's poles */
    tally tw = {0};
    tw.worst_mac = 1.0;
    for (int s = 0; s < 2; s++)
        run_case(seed + 977 * (uint64_t)(s + 1), 0.003, 1, &tw);
    CHECK(tw.bad_count == 0 && tw.bad_f == 0 && tw.bad_z == 0 && tw.bad_mac == 0,
          "windowed: %d cases, f within 0.5 %% (worst %.3f %%), zeta within 5 %% (worst %.2f %%), "
          "MAC >= 0.95 (worst %.4f)", tw.cases, 100 * tw.worst_f, 100 * tw.worst_z, tw.worst_mac);
    return th_done();
}
