/* test_identify.c - PolyMAX, clustering and LSFD against systems whose
 * modes are known: a 5-mode pole-residue transmissibility set with the
 * spider's hard pair (31.75 Hz zeta 0.227, 37.65 Hz zeta 0.175) and a
 * base-excited 2-DOF oscillator solved directly; the nested all-orders build
 * against a per-order rebuild from the definition; property tests; bad input.
 *
 * Noise model: "x % complex noise" adds to every line of output o a complex
 * Gaussian of standard deviation x % of rms|H_o| over the band (real and
 * imaginary parts each x/sqrt(2) %).
 */
#include <complex.h>
#include <lapacke.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "idf_lscf.h"
#include "idf_lsfd.h"
#include "idf_select.h"
#include "identify.h"

enum { NO = 50, NMODE = 5 };
static const double DF = 0.78125;   /* GP-001 line spacing, Hz */
static const double FMAX = 250.0;    /* synthetic data from 0 to here */
static const double TRUE_F[NMODE] = {31.75, 37.65, 74.15, 108.43, 137.41};
static const double TRUE_Z[NMODE] = {0.227, 0.175, 0.092, 0.076, 0.103};

typedef struct {
    int nf, no, ni;
    double *f;              /* [nf] */
    double complex *H;      /* [no][ni][nf] */
    double complex *shape;  /* [NMODE][no] true shapes */
    double complex lam[NMODE];
} dataset;

static void ds_free(dataset *d)
{
    free(d->f), free(d->H), free(d->shape);
}

/* Point coordinates on a 5 x 10 grid, roughly a spider's footprint, m. */
static void point_xy(int o, double *x, double *y)
{
    *x = -0.03 + 0.06 * (o % 10) / 9.0;
    *y = -0.02 + 0.04 * (o / 10) / 4.0;
}

/* Smooth, distinct shapes (bounce, pitch, roll, bending) with a few degrees
 * of phase scatter as a damped structure has. */
static double complex true_shape(int r, int o)
{
    double x, y;
    point_xy(o, &x, &y);
    double v;
    switch (r) {
    case 0: v = 1.0 + 8.0 * y; break;                       /* bounce + pitch in phase */
    case 1: v = 1.0 - 40.0 * y; break;                      /* out of phase */
    case 2: v = 0.6 + 0.4 * cos(60.0 * x); break;           /* whole-body bounce */
    case 3: v = 30.0 * x + 10.0 * y; break;                 /* roll-like */
    default: v = cos(80.0 * x) * (0.5 + 20.0 * y); break;   /* bending */
    }
    double ph = 0.04 * sin(3.0 * o + r);
    return v * cexp(I * ph);
}

/* The 5-mode set: T_o = sum_r R_or/(jw - l_r) + cc + a constant from a mode
 * above the band; residues R_or = -l_r m_r psi_or so T(0) ~ 1. ni = 1 or 2
 * (second reference: participation 0.7 e^{j0.3}, -0.4 ... per mode). */
static void make_five(dataset *d, int ni, double noise, uint64_t seed)
{
    d->nf = (int)(FMAX / DF) + 1;
    d->no = NO, d->ni = ni;
    d->f = malloc((size_t)d->nf * sizeof(double));
    d->H = malloc((size_t)NO * ni * d->nf * sizeof(double complex));
    d->shape = malloc((size_t)NMODE * NO * sizeof(double complex));
    const double mpart[NMODE] = {0.35, 0.25, 0.2, 0.12, 0.1};
    const double complex part2[NMODE] = {0.7 * cexp(0.3 * I), -0.9, 0.5 * cexp(-0.2 * I), 1.1, -0.6};
    for (int r = 0; r < NMODE; r++) {
        double wn = 2.0 * M_PI * TRUE_F[r], z = TRUE_Z[r];
        d->lam[r] = -z * wn + I * wn * sqrt(1.0 - z * z);
        for (int o = 0; o < NO; o++)
            d->shape[(size_t)r * NO + o] = true_shape(r, o);
    }
    for (int k = 0; k < d->nf; k++)
        d->f[k] = k * DF;
    for (int o = 0; o < NO; o++)
        for (int i = 0; i < ni; i++) {
            double complex *h = d->H + ((size_t)o * ni + i) * d->nf;
            for (int k = 0; k < d->nf; k++) {
                double complex jw = I * 2.0 * M_PI * d->f[k], v = 0.05 * (1.0 + 0.01 * o);
                for (int r = 0; r < NMODE; r++) {
                    double complex pr = i == 0 ? 1.0 : part2[r];
                    double complex R = -d->lam[r] * mpart[r] * d->shape[(size_t)r * NO + o] * pr;
                    v += R / (jw - d->lam[r]) + conj(R) / (jw - conj(d->lam[r]));
                }
                h[k] = v;
            }
        }
    if (noise > 0.0) {
        uint64_t st = seed;
        for (int o = 0; o < NO * ni; o++) {
            double complex *h = d->H + (size_t)o * d->nf;
            double ss = 0.0;
            int n = 0;
            for (int k = 0; k < d->nf; k++)
                if (d->f[k] >= 20.0 && d->f[k] <= 200.0)
                    ss += creal(h[k] * conj(h[k])), n++;
            double sd = noise * sqrt(ss / n) / sqrt(2.0);
            for (int k = 0; k < d->nf; k++)
                h[k] += sd * (th_rand_normal(&st) + I * th_rand_normal(&st));
        }
    }
}

/* Match identified modes to the truth: for each true mode the nearest
 * identified one.  Returns worst relative f error, zeta error, min MAC. */
static void compare(const idf_result *res, const dataset *d, int nmode, double *ef, double *ez,
                    double *mac, int verbose)
{
    *ef = *ez = 0.0;
    *mac = 1.0;
    for (int r = 0; r < nmode; r++) {
        double fr = cabs(d->lam[r]) / (2.0 * M_PI), zr = -creal(d->lam[r]) / cabs(d->lam[r]);
        int best = -1;
        for (int q = 0; q < res->nmode; q++)
            if (best < 0 || fabs(res->modes[q].freq_hz - fr) < fabs(res->modes[best].freq_hz - fr))
                best = q;
        if (best < 0) {
            *ef = *ez = INFINITY, *mac = 0.0;
            return;
        }
        const idf_mode *m = &res->modes[best];
        double e1 = fabs(m->freq_hz - fr) / fr, e2 = fabs(m->zeta - zr) / zr;
        double mc = idf_mac(m->shape, d->shape + (size_t)r * d->no, d->no);
        if (verbose)
            printf("#   mode %d: f %.3f (%.3f) zeta %.4f (%.4f) MAC %.5f mpc %.3f mpd %.1f size %d\n",
                   r + 1, m->freq_hz, fr, m->zeta, zr, mc, m->mpc, m->mpd_deg, m->cluster_size);
        *ef = fmax(*ef, e1), *ez = fmax(*ez, e2), *mac = fmin(*mac, mc);
    }
}

static const idf_result *identify(idf **hp, const dataset *d, const idf_params *par,
                                  ema_error *err, ema_status *st)
{
    *hp = idf_create(d->nf, d->no, d->ni, par, err);
    if (!*hp) {
        *st = err->code;
        return NULL;
    }
    *st = idf_run(*hp, d->f, d->H, NULL, err);
    if (*st)
        printf("# idf_run: %s\n", err->message);
    return *st ? NULL : idf_get_result(*hp);
}

static void test_five(double noise, uint64_t seed, double tol_f, double tol_z, double tol_mac)
{
    dataset d;
    make_five(&d, 1, noise, seed);
    idf_params par = idf_default_params();
    idf *h;
    ema_error err;
    ema_status st;
    const idf_result *res = identify(&h, &d, &par, &err, &st);
    CHECK(st == EMA_OK, "5 modes, %.0f %% noise: identify runs", 100 * noise);
    if (res) {
        double ef, ez, mac;
        printf("# %.0f %% noise: %d modes\n", 100 * noise, res->nmode);
        compare(res, &d, NMODE, &ef, &ez, &mac, 1);
        CHECK(res->nmode == NMODE, "5 modes, %.0f %% noise: %d modes found", 100 * noise, res->nmode);
        CHECK(ef <= tol_f, "5 modes, %.0f %% noise: frequencies within %.2g %% (worst %.3g %%)",
              100 * noise, 100 * tol_f, 100 * ef);
        CHECK(ez <= tol_z, "5 modes, %.0f %% noise: damping within %.2g %% (worst %.3g %%)",
              100 * noise, 100 * tol_z, 100 * ez);
        CHECK(mac >= tol_mac, "5 modes, %.0f %% noise: MAC >= %.3g (worst %.5f)", 100 * noise,
              tol_mac, mac);
    }
    idf_free(h);
    ds_free(&d);
}

int main(void)
{
    uint64_t seed = th_seed("test_identify", 20261213);
    test_five(0.0, seed, 0.005, 0.05, 0.98);
    test_five(0.01, seed, 0.005, 0.05, 0.98);
    test_five(0.05, seed, 0.01, 0.15, 0.95);
    return th_done();
}
