/* test_acq_frf.c - spectra, H1/H2/coherence, conversion, masks, noise
 * model and the bad-repeat statistics, against slow references and by
 * their algebraic properties. */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "acq_frf.h"
#include "acq_reject.h"
#include "harness.h"
#include "lib/slow_dft.h"

enum { MAXN = 256, MAXR = 4 };

static double cmax_rel(const double complex *a, const double complex *b, size_t n)
{
    double e = 0, s = 0;
    for (size_t k = 0; k < n; k++) {
        if (cabs(a[k] - b[k]) > e)
            e = cabs(a[k] - b[k]);
        if (cabs(b[k]) > s)
            s = cabs(b[k]);
    }
    return s > 0 ? e / s : e;
}

/* The FFT matches the direct DFT for random lengths and data. */
static void test_fft_vs_dft(uint64_t *rng)
{
    double x[MAXN], w[MAXN];
    double complex X[MAXN], R[MAXN];
    for (int trial = 0; trial < 8; trial++) {
        size_t n = 16 + 2 * (th_rand_u64(rng) % 100), nl = n / 2 + 1;
        for (size_t i = 0; i < n; i++) {
            x[i] = th_rand_normal(rng);
            w[i] = th_rand_uniform(rng);
        }
        acq_fft *h;
        ema_error err;
        CHECK(acq_fft_create(n, nl, &h, &err) == EMA_OK, "fft plan for n = %zu", n);
        acq_fft_run(h, x, NULL, X);
        slow_dft(x, n, nl, R);
        CHECK(cmax_rel(X, R, nl) < 1e-13, "FFT = direct DFT, n = %zu (rel. err %.2g)", n,
              cmax_rel(X, R, nl));
        double xw[MAXN];
        for (size_t i = 0; i < n; i++)
            xw[i] = x[i] * w[i];
        acq_fft_run(h, x, w, X);
        slow_dft(xw, n, nl, R);
        CHECK(cmax_rel(X, R, nl) < 1e-13, "windowed FFT = DFT of x w, n = %zu", n);
        acq_fft_free(h);
    }
    acq_fft *h;
    ema_error err;
    CHECK(acq_fft_create(64, 40, &h, &err) == EMA_EARG && h == NULL,
          "more lines than n/2+1 refused");
}

/* H1, H2, coherence from FFT spectra against a direct DFT cross-spectrum. */
static void test_h1_vs_slow(uint64_t *rng)
{
    for (int trial = 0; trial < 6; trial++) {
        size_t n = 32 + 2 * (th_rand_u64(rng) % 50), nl = n / 2 + 1;
        size_t nrep = 1 + th_rand_u64(rng) % MAXR;
        static double f[MAXR][MAXN], v[MAXR][MAXN];
        static double complex F[MAXR * MAXN], V[MAXR * MAXN], Fs[MAXN], Vs[MAXN];
        double complex h1[MAXN], h2[MAXN], r1[MAXN], r2[MAXN];
        double coh[MAXN], gff[MAXN], rc[MAXN];
        acq_fft *h;
        ema_error err;
        acq_fft_create(n, nl, &h, &err);
        long double gffs[MAXN] = {0}, gvvs[MAXN] = {0};
        long double complex gfv[MAXN];
        for (size_t k = 0; k < nl; k++)
            gfv[k] = 0;
        for (size_t r = 0; r < nrep; r++) {
            for (size_t i = 0; i < n; i++) {
                f[r][i] = th_rand_normal(rng);
                v[r][i] = 0.7 * f[r][i] + 0.3 * th_rand_normal(rng);
            }
            acq_fft_run(h, f[r], NULL, F + r * nl);
            acq_fft_run(h, v[r], NULL, V + r * nl);
            slow_dft(f[r], n, nl, Fs);
            slow_dft(v[r], n, nl, Vs);
            for (size_t k = 0; k < nl; k++) {
                gffs[k] += (long double)(creal(Fs[k]) * creal(Fs[k]) + cimag(Fs[k]) * cimag(Fs[k]));
                gvvs[k] += (long double)(creal(Vs[k]) * creal(Vs[k]) + cimag(Vs[k]) * cimag(Vs[k]));
                gfv[k] += conj(Fs[k]) * Vs[k];
            }
        }
        for (size_t k = 0; k < nl; k++) {
            r1[k] = (double complex)(gfv[k] / gffs[k]);
            r2[k] = (double complex)(gvvs[k] / conjl(gfv[k]));
            rc[k] = (double)(cabsl(gfv[k]) * cabsl(gfv[k]) / (gffs[k] * gvvs[k]));
        }
        acq_frf_average(nrep, nl, F, V, h1, h2, coh, gff);
        CHECK(cmax_rel(h1, r1, nl) < 1e-11, "H1 = slow G_fv/G_ff, n %zu, %zu repeat(s)", n, nrep);
        CHECK(cmax_rel(h2, r2, nl) < 1e-11, "H2 = slow G_vv/G_fv*, n %zu", n);
        double ce = 0, ratio = 0;
        int bounded = 1;
        for (size_t k = 0; k < nl; k++) {
            ce = fmax(ce, fabs(coh[k] - rc[k]));
            bounded &= coh[k] <= 1 + 1e-12 && coh[k] >= 0;
            double q = cabs(h1[k] / h2[k] - coh[k]);
            ratio = fmax(ratio, q);
        }
        CHECK(ce < 1e-11, "coherence = slow |G_fv|^2/(G_ff G_vv) (err %.2g)", ce);
        CHECK(bounded, "0 <= coherence <= 1");
        CHECK(ratio < 1e-11, "H1/H2 = coherence");
        if (nrep == 1) {
            double e = 0;
            for (size_t k = 1; k < nl; k++)
                e = fmax(e, fabs(coh[k] - 1) + cabs(h1[k] - V[k] / F[k]));
            CHECK(e < 1e-12, "one repeat: coherence 1 and H1 = V/F");
        }
        acq_fft_free(h);
    }
}

/* A linear system: v = h * f (circular convolution) + a little noise. */
static void convolve(const double *f, const double *hh, size_t n, size_t nh, double *v)
{
    for (size_t i = 0; i < n; i++) {
        double s = 0;
        for (size_t j = 0; j < nh; j++)
            s += hh[j] * f[(i + n - j) % n];
        v[i] = s;
    }
}

static void test_properties(uint64_t *rng)
{
    enum { N = 128, NL = N / 2 + 1, NR = 3, NH = 12 };
    static double f[NR][N], v[NR][N], fs[NR][N], vs[NR][N], hh[NH];
    static double complex F[NR * NL], V[NR * NL];
    double complex h1a[NL], h1b[NL], h2[NL];
    double coh[NL];
    acq_fft *h;
    ema_error err;
    acq_fft_create(N, NL, &h, &err);
    for (int j = 0; j < NH; j++)
        hh[j] = th_rand_normal(rng) * exp(-0.3 * j);
    double c = 3.7 + 10 * th_rand_uniform(rng);
    for (int r = 0; r < NR; r++) {
        for (int i = 0; i < N; i++)
            f[r][i] = th_rand_normal(rng);
        convolve(f[r], hh, N, NH, v[r]);
        for (int i = 0; i < N; i++) {
            v[r][i] += 0.05 * th_rand_normal(rng);
            fs[r][i] = c * f[r][i];
            vs[r][i] = c * v[r][i];
        }
    }
    for (int r = 0; r < NR; r++) {
        acq_fft_run(h, f[r], NULL, F + r * NL);
        acq_fft_run(h, v[r], NULL, V + r * NL);
    }
    acq_frf_average(NR, NL, F, V, h1a, h2, coh, NULL);
    for (int r = 0; r < NR; r++) {
        acq_fft_run(h, fs[r], NULL, F + r * NL);
        acq_fft_run(h, vs[r], NULL, V + r * NL);
    }
    acq_frf_average(NR, NL, F, V, h1b, h2, coh, NULL);
    CHECK(cmax_rel(h1b, h1a, NL) < 1e-12, "scaling the excitation by %.3g leaves H1 unchanged",
          c);

    /* a delay of d samples in the response: H1 = e^{-j w d}, linear phase */
    int d = 1 + (int)(th_rand_u64(rng) % 9);
    for (int r = 0; r < NR; r++) {
        for (int i = 0; i < N; i++)
            vs[r][i] = f[r][(i + N - d) % N];
        acq_fft_run(h, f[r], NULL, F + r * NL);
        acq_fft_run(h, vs[r], NULL, V + r * NL);
    }
    acq_frf_average(NR, NL, F, V, h1a, h2, coh, NULL);
    double e = 0;
    for (int k = 0; k < NL; k++)
        e = fmax(e, cabs(h1a[k] - cexp(-I * 2 * M_PI * k * d / N)));
    CHECK(e < 1e-12, "a %d-sample delay gives H1 = exp(-j w d) (err %.2g)", d, e);
    /* and the delay compensation removes it exactly */
    double fs_hz = 1000, df = fs_hz / N;
    acq_frf_convert(NL, df, ACQ_ACCELERATION, d / fs_hz, h1a);
    e = 0;
    for (int k = 0; k < NL; k++)
        e = fmax(e, cabs(h1a[k] - 1));
    CHECK(e < 1e-12, "delay compensation e^{+j w tau} restores H1 = 1 (err %.2g)", e);
    /* a common shift of both channels (trigger jitter) changes nothing */
    for (int r = 0; r < NR; r++) {
        int s = (int)(th_rand_u64(rng) % N);
        for (int i = 0; i < N; i++) {
            fs[r][i] = f[r][(i + s) % N];
            vs[r][i] = v[r][(i + s) % N];
        }
        acq_fft_run(h, f[r], NULL, F + r * NL);
        acq_fft_run(h, v[r], NULL, V + r * NL);
    }
    acq_frf_average(NR, NL, F, V, h1a, h2, coh, NULL);
    for (int r = 0; r < NR; r++) {
        acq_fft_run(h, fs[r], NULL, F + r * NL);
        acq_fft_run(h, vs[r], NULL, V + r * NL);
    }
    acq_frf_average(NR, NL, F, V, h1b, h2, coh, NULL);
    CHECK(cmax_rel(h1b, h1a, NL) < 1e-12, "a shift common to both channels leaves H1 unchanged");
    acq_fft_free(h);
}

static void test_convert_mask_sigma(uint64_t *rng)
{
    enum { NL = 50 };
    double complex H[NL], H0[NL];
    double df = 0.78125;
    for (int k = 0; k < NL; k++)
        H[k] = H0[k] = th_rand_normal(rng) + I * th_rand_normal(rng);
    acq_frf_convert(NL, df, ACQ_VELOCITY, 0, H);
    double e = 0;
    for (int k = 0; k < NL; k++)
        e = fmax(e, cabs(H[k] - I * 2 * M_PI * df * k * H0[k]) / (1 + cabs(H[k])));
    CHECK(e < 4 * 2.2e-16, "velocity -> acceleration is exactly j w (err %.2g)", e);
    CHECK(H[0] == 0, "velocity -> acceleration: DC becomes 0");
    for (int k = 0; k < NL; k++)
        H[k] = H0[k];
    acq_frf_convert(NL, df, ACQ_DISPLACEMENT, 0, H);
    e = 0;
    for (int k = 0; k < NL; k++) {
        double w = 2 * M_PI * df * k;
        e = fmax(e, cabs(H[k] + w * w * H0[k]) / (1 + cabs(H[k])));
    }
    CHECK(e < 4 * 2.2e-16, "displacement -> acceleration is exactly -w^2");
    for (int k = 0; k < NL; k++)
        H[k] = H0[k];
    acq_frf_convert(NL, df, ACQ_ACCELERATION, 0, H);
    CHECK(cmax_rel(H, H0, NL) == 0, "acceleration is left as it is");

    double gff[NL];
    unsigned char valid[NL];
    for (int k = 0; k < NL; k++)
        gff[k] = 1.0;
    gff[7] = 0.5e-3;  /* below 1e-3 of the max */
    gff[8] = 2e-3;    /* above */
    gff[20] = 0;
    size_t nm = acq_frf_mask(NL, gff, 1e-3, 40, valid);
    CHECK(!valid[0] && !valid[7] && valid[8] && !valid[20] && valid[39] && !valid[40] &&
              !valid[NL - 1],
          "mask: DC, weak plate lines and the roll-off are masked, the rest kept");
    CHECK(nm == 1 + 1 + 1 + (NL - 40), "mask count %zu", nm);

    /* noise model on three repeats by hand */
    double complex Hr[3 * 2] = {1, 2, 3, 2 + I, 5, 2 - I};
    double sigma[2];
    acq_frf_sigma(3, 2, Hr, sigma);
    /* line 0: 1, 3, 5 -> mean 3, sum sq 8, /(3*2) */
    CHECK_CLOSE(sigma[0], sqrt(8.0 / 6.0), 1e-15, "sigma_H line 0");
    /* line 1: 2, 2+i, 2-i -> mean 2, sum sq 2 */
    CHECK_CLOSE(sigma[1], sqrt(2.0 / 6.0), 1e-15, "sigma_H line 1");

    double v[1000], w[1000];
    for (int i = 0; i < 1000; i++)
        v[i] = exp(-i / 100.0) * sin(0.3 * i);
    double q = acq_decay_ratio(v, 1000, 0.05);
    CHECK(q > 0 && q < 1e-3, "decaying record passes the decay check (%.2g)", q);
    for (int i = 0; i < 1000; i++)
        v[i] = sin(0.3 * i);
    CHECK(acq_decay_ratio(v, 1000, 0.05) > 0.5, "non-decaying record fails it");
    acq_exp_window(1000, 100.0, 10, 2.0, w);
    CHECK_CLOSE(w[10], 1.0, 1e-15, "exp window is 1 at the pulse");
    CHECK_CLOSE(w[210], exp(-1.0), 1e-15, "exp window falls by e over tau");
    CHECK(w[0] > 1, "exp window slightly above 1 before the pulse");
}

/* A decaying transient plus noise, one per repeat, with small amplitude
 * and phase spread as real repeats have. */
static void transient(double *v, size_t n, uint64_t *rng, double noise)
{
    double g = 1 + 0.05 * th_rand_normal(rng), ph = 0.02 * th_rand_normal(rng);
    for (size_t i = 0; i < n; i++) {
        double t = (double)i / 25600.0;
        v[i] = (i >= 400 ? g * 0.01 * exp(-(t - 0.0156) * 60) * sin(2 * M_PI * 40 * t + ph) : 0) +
               noise * th_rand_normal(rng);
    }
}

static void test_reject(uint64_t *rng)
{
    enum { N = 8192 };
    static double v[3][N];
    const double *vp[3] = {v[0], v[1], v[2]};
    double stat[3];
    acq_dropout *d;
    ema_error err;
    CHECK(acq_dropout_create(N, 3, &d, &err) == EMA_OK, "dropout workspace");
    int clean_ok = 1;
    double worst = 0;
    for (int trial = 0; trial < 20; trial++) {
        for (int r = 0; r < 3; r++)
            transient(v[r], N, rng, 6e-5);
        acq_dropout_run(d, 3, vp, stat);
        for (int r = 0; r < 3; r++) {
            worst = fmax(worst, stat[r]);
            clean_ok &= stat[r] < 10;
        }
    }
    CHECK(clean_ok, "clean repeats: dropout ratio stays below 10 (worst %.3g)", worst);
    for (int trial = 0; trial < 10; trial++) {
        int bad = (int)(th_rand_u64(rng) % 3);
        for (int r = 0; r < 3; r++)
            transient(v[r], N, rng, 6e-5);
        size_t at = 500 + th_rand_u64(rng) % (N - 700);
        for (size_t i = at; i < at + 120; i++)
            v[bad][i] = 0.05 * th_rand_normal(rng);
        acq_dropout_run(d, 3, vp, stat);
        int others = 1;
        for (int r = 0; r < 3; r++)
            if (r != bad)
                others &= stat[r] < 10;
        CHECK(stat[bad] > 1e3 && others,
              "burst at frame %zu of repeat %d found (ratio %.3g), others left alone", at,
              bad + 1, stat[bad]);
    }
    /* two repeats: each is compared with the other */
    transient(v[0], N, rng, 6e-5);
    transient(v[1], N, rng, 6e-5);
    for (size_t i = 3000; i < 3120; i++)
        v[1][i] = 0.05 * th_rand_normal(rng);
    acq_dropout_run(d, 2, vp, stat);
    CHECK(stat[1] > 1e3 && stat[0] < 10, "two repeats: the burst is in the second");
    acq_dropout_run(d, 1, vp, stat);
    CHECK(stat[0] == 0, "one repeat: nothing to compare, statistic 0");
    acq_dropout_free(d);

    /* moved: one repeat with a shifted resonance */
    enum { NL = 300 };
    static double complex Hr[3 * NL];
    unsigned char valid[NL];
    for (int k = 0; k < NL; k++) {
        valid[k] = 1;
        for (int r = 0; r < 3; r++) {
            double fr = r == 2 ? 46.0 : 40.0;
            double f = k * 0.78125;
            Hr[r * NL + k] = 1.0 / (1 - (f / fr) * (f / fr) + 0.2 * I * f / fr) +
                             0.002 * (th_rand_normal(rng) + I * th_rand_normal(rng));
        }
    }
    double dist[3], ratio;
    acq_moved_distance(3, NL, Hr, valid, 25, NL, dist);
    int pick = acq_moved_pick(3, dist, 3.0, 0.05, &ratio);
    CHECK(pick == 2, "moved repeat 3 picked (d = %.3g %.3g %.3g, ratio %.3g)", dist[0], dist[1],
          dist[2], ratio);
    CHECK(acq_moved_pick(3, dist, 3.0, 10.0, &ratio) == -1,
          "not picked when below the session floor");
    double same[3] = {0.030, 0.031, 0.029};
    CHECK(acq_moved_pick(3, same, 3.0, 0.0, &ratio) == -1, "similar distances: none picked");
    CHECK(acq_moved_pick(2, dist, 3.0, 0.0, &ratio) == -1, "two repeats: cannot tell, none");

    double x[7] = {1, 2, 3, 4, 100, 5, 6}, scr[7], sc;
    double med = acq_robust_stats(x, 7, scr, &sc);
    /* median 4; deviations 3,2,1,0,96,1,2 -> MAD 2 */
    CHECK(med == 4 && fabs(sc - 1.4826 * 2) < 1e-12, "robust stats: median %g, scale %g", med,
          sc);
}

/* Jackknife sd of H1/H2 against slow references: with equal plate spectra
 * H1 is the plain mean of V/F, whose jackknife sd is the standard error of
 * the mean; in general each delete-one estimate recomputed from scratch. */
static void test_jackknife(uint64_t *rng)
{
    enum { R = 4, L = 3 };
    double complex F[R * L], V[R * L];
    for (int i = 0; i < R * L; i++)
        F[i] = 2.0, V[i] = th_rand_normal(rng) + I * th_rand_normal(rng);
    double s1[L], s2[L];
    acq_frf_jackknife(R, L, F, V, s1, s2);
    double worst = 0.0;
    for (int k = 0; k < L; k++) {
        double complex m = 0;
        for (int r = 0; r < R; r++)
            m += V[r * L + k] / F[r * L + k];
        m /= R;
        double ss = 0;
        for (int r = 0; r < R; r++)
            ss += creal((V[r * L + k] / F[r * L + k] - m) * conj(V[r * L + k] / F[r * L + k] - m));
        worst = fmax(worst, fabs(s1[k] - sqrt(ss / (R * (R - 1.0)))));
    }
    CHECK(worst < 1e-12, "jackknife sd of H1 with equal plate spectra = standard error of the mean "
          "(worst %.2g)", worst);
    for (int i = 0; i < R * L; i++)
        F[i] = th_rand_normal(rng) + I * th_rand_normal(rng);
    acq_frf_jackknife(R, L, F, V, s1, s2);
    worst = 0.0;
    for (int k = 0; k < L; k++) {
        double complex h1[R], h2[R], m1 = 0, m2 = 0;
        for (int d = 0; d < R; d++) {
            double ff = 0, vv = 0;
            double complex fv = 0;
            for (int r = 0; r < R; r++)
                if (r != d) {
                    double complex f = F[r * L + k], v = V[r * L + k];
                    ff += creal(f * conj(f)), vv += creal(v * conj(v)), fv += conj(f) * v;
                }
            h1[d] = fv / ff, h2[d] = vv / conj(fv), m1 += h1[d] / R, m2 += h2[d] / R;
        }
        double v1 = 0, v2 = 0;
        for (int d = 0; d < R; d++)
            v1 += creal((h1[d] - m1) * conj(h1[d] - m1)), v2 += creal((h2[d] - m2) * conj(h2[d] - m2));
        worst = fmax(worst, fabs(s1[k] - sqrt(v1 * (R - 1.0) / R)) + fabs(s2[k] - sqrt(v2 * (R - 1.0) / R)));
    }
    CHECK(worst < 1e-12, "jackknife sd of H1 and H2 = delete-one estimates from scratch (worst %.2g)",
          worst);
    acq_frf_jackknife(1, L, F, V, s1, s2);
    CHECK(s1[0] == 0 && s2[2] == 0, "one repeat: sd 0 (no estimate)");
}

int main(void)
{
    uint64_t rng = th_seed("test_acq_frf", 20261213);
    test_jackknife(&rng);
    test_fft_vs_dft(&rng);
    test_h1_vs_slow(&rng);
    test_properties(&rng);
    test_convert_mask_sigma(&rng);
    test_reject(&rng);
    return th_done();
}
