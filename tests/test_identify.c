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
#include <unistd.h>

#include "atomic_file.h"
#include "ema_mac.h"
#include "uff.h"

#include "harness.h"
#include "json_out.h"
#include "idf_lscf.h"
#include "idf_lsfd.h"
#include "idf_select.h"
#include "identify.h"
#include "lib/tmpdir.h"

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

/* Amplitude factor of the 137 Hz mode (the --pick test makes it weak). */
static double mode5_scale = 1.0;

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
                    double complex R = -d->lam[r] * mpart[r] * d->shape[(size_t)r * NO + o] * pr *
                                       (r == 4 ? mode5_scale : 1.0);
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
        double mc = ema_mac(m->shape, d->shape + (size_t)r * d->no, d->no);
        if (verbose)
            printf("#   mode %d: f %.3f (%.3f) zeta %.4f (%.4f) MAC %.5f mpc %.3f mpd %.1f size %d\n",
                   r + 1, m->freq_hz, fr, m->zeta, zr, mc, m->mpc, m->mpd_deg, m->cluster_size);
        *ef = fmax(*ef, e1), *ez = fmax(*ez, e2), *mac = fmin(*mac, mc);
    }
}

static const idf_result *identify(idf **hp, const dataset *d, const idf_params *par,
                                  ema_error *err, ema_status *st)
{
    idf_create(d->nf, d->no, d->ni, par, hp, err);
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
        if (noise > 0.0) {
            /* the refinement's standard errors describe the scatter: truth within 5 se */
            double worst = 0.0;
            int nse = 0;
            for (int q = 0; q < res->nmode && q < NMODE; q++) {
                const idf_mode *m = &res->modes[q];
                if (m->se_f_hz > 0.0 && m->se_zeta > 0.0)
                    nse++;
                worst = fmax(worst, fabs(m->freq_hz - TRUE_F[q]) / fmax(m->se_f_hz, 1e-300));
                worst = fmax(worst, fabs(m->zeta - TRUE_Z[q]) / fmax(m->se_zeta, 1e-300));
            }
            CHECK(nse == NMODE && worst < 5.0,
                  "5 modes, %.0f %% noise: truth within 5 standard errors (worst %.2f se)",
                  100 * noise, worst);
        }
    }
    idf_free(h);
    ds_free(&d);
}


/* Band lines of a dataset, compact: f [nl], H [no][ni][nl]. */
static int band_lines(const dataset *d, double lo, double hi, double *f, double complex *H)
{
    int nl = 0;
    for (int k = 0; k < d->nf; k++)
        if (d->f[k] >= lo && d->f[k] <= hi)
            f[nl++] = d->f[k];
    for (int oi = 0; oi < d->no * d->ni; oi++)
        for (int k = 0, q = 0; k < d->nf; k++)
            if (d->f[k] >= lo && d->f[k] <= hi)
                H[(size_t)oi * nl + q++] = d->H[(size_t)oi * d->nf + k];
    return nl;
}

/* The nested all-orders D_p against D_p formed from its definition for
 * every order: explicit X_o, Y_o, Re() normal equations, Schur complement. */
static void test_nested(uint64_t seed)
{
    dataset d;
    make_five(&d, 2, 0.02, seed);
    enum { NOS = 4, PMAX = 10 };
    d.no = NOS; /* the first outputs are enough here */
    double f[400];
    double complex *H = malloc((size_t)NOS * 2 * 400 * sizeof *H);
    double complex *Hs = malloc((size_t)NOS * 2 * 400 * sizeof *Hs);
    int nl = band_lines(&d, 20.0, 200.0, f, Hs);
    memcpy(H, Hs, (size_t)NOS * 2 * nl * sizeof *H);
    double *w = malloc((size_t)nl * sizeof *w);
    uint64_t st = seed;
    for (int k = 0; k < nl; k++)
        w[k] = 0.5 + th_rand_uniform(&st);
    ema_error err;
    idf_lscf *s = idf_lscf_create(nl, NOS, 2, PMAX, &err);
    CHECK(s && idf_lscf_build(s, nl, f, H, w, 200.0, &err) == EMA_OK, "nested: build");
    const double *c = idf_lscf_weights(s);
    double ridge = idf_lscf_ridge(s), worst = 0.0;
    int ni = 2;
    for (int p = 1; p <= PMAX; p++) {
        idf_lscf_poles lp;
        ema_status e = idf_lscf_order(s, p, 20.0, 200.0, 0.5, &lp, &err);
        int m;
        const double *D = idf_lscf_dmatrix(s, &m);
        int n1 = p + 1, n2 = (p + 1) * ni;
        double *Dref = calloc((size_t)n2 * n2, sizeof *Dref);
        double *Ro = malloc((size_t)n1 * n1 * sizeof *Ro), *So = malloc((size_t)n1 * n2 * sizeof *So);
        for (int o = 0; o < NOS; o++) {
            /* R_o = c_o^2 (Re X^H X + ridge I); S_o, T_o likewise from the definition */
            for (int a = 0; a < n1; a++)
                for (int b = 0; b < n1; b++) {
                    double v = 0.0;
                    for (int k = 0; k < nl; k++) {
                        double complex Om = cexp(-I * M_PI * f[k] / 200.0);
                        double Wk = c[o] * w[k];
                        v += creal(conj(Wk * cpow(Om, a)) * Wk * cpow(Om, b));
                    }
                    Ro[(size_t)b * n1 + a] = v + (a == b ? c[o] * c[o] * ridge : 0.0);
                }
            for (int a = 0; a < n1; a++)
                for (int b = 0; b < n2; b++) {
                    int sb = b / ni, i = b % ni;
                    double v = 0.0;
                    for (int k = 0; k < nl; k++) {
                        double complex Om = cexp(-I * M_PI * f[k] / 200.0);
                        double Wk = c[o] * w[k];
                        v += creal(conj(Wk * cpow(Om, a)) * (-Wk * cpow(Om, sb) * H[((size_t)o * ni + i) * nl + k]));
                    }
                    So[(size_t)b * n1 + a] = v;
                }
            for (int a = 0; a < n2; a++)
                for (int b = 0; b < n2; b++) {
                    int ra = a / ni, ia = a % ni, rb = b / ni, ib = b % ni;
                    double v = 0.0;
                    for (int k = 0; k < nl; k++) {
                        double complex Om = cexp(-I * M_PI * f[k] / 200.0);
                        double Wk = c[o] * w[k];
                        double complex ya = -Wk * cpow(Om, ra) * H[((size_t)o * ni + ia) * nl + k];
                        double complex yb = -Wk * cpow(Om, rb) * H[((size_t)o * ni + ib) * nl + k];
                        v += creal(conj(ya) * yb);
                    }
                    Dref[(size_t)b * n2 + a] += v;
                }
            /* minus S^T R^-1 S */
            double *X = malloc((size_t)n1 * n2 * sizeof *X);
            memcpy(X, So, (size_t)n1 * n2 * sizeof *X);
            LAPACKE_dposv(LAPACK_COL_MAJOR, 'U', n1, n2, Ro, n1, X, n1);
            for (int a = 0; a < n2; a++)
                for (int b = 0; b < n2; b++) {
                    double v = 0.0;
                    for (int q = 0; q < n1; q++)
                        v += So[(size_t)a * n1 + q] * X[(size_t)b * n1 + q];
                    Dref[(size_t)b * n2 + a] -= v;
                }
            free(X);
        }
        double num = 0.0, den = 0.0;
        for (int q = 0; q < n2 * n2; q++)
            num += (D[q] - Dref[q]) * (D[q] - Dref[q]), den += Dref[q] * Dref[q];
        double rel = m == n2 ? sqrt(num / den) : INFINITY;
        worst = fmax(worst, e == EMA_OK ? rel : INFINITY);
        free(Dref), free(Ro), free(So);
    }
    CHECK(worst < 1e-9, "nested all-orders D equals the per-order rebuild, orders 1..%d, 2 refs "
          "(worst relative difference %.2e)", PMAX, worst);
    idf_lscf_free(s);
    free(H), free(Hs), free(w);
    d.no = NO;
    ds_free(&d);
}

/* LSFD on exact data with the true poles recovers the residues. */
static void test_lsfd_exact(void)
{
    dataset d;
    make_five(&d, 1, 0.0, 1);
    double f[400];
    double complex *H = malloc((size_t)NO * 400 * sizeof *H), *Hs = malloc((size_t)NO * 400 * sizeof *Hs);
    double complex R[NO * NMODE];
    int nl = band_lines(&d, 20.0, 200.0, f, H);
    ema_error err;
    idf_lsfd *l = idf_lsfd_create(nl, NO, NMODE, IDF_RES_UPPER | IDF_RES_LOWER, &err);
    ema_status st = idf_lsfd_run(l, nl, f, NULL, H, NMODE, d.lam, R, Hs, &err);
    const double mpart[NMODE] = {0.35, 0.25, 0.2, 0.12, 0.1};
    double worst = 0.0, serr = 0.0, sref = 0.0;
    for (int r = 0; r < NMODE; r++) {
        double num = 0.0, den = 0.0;
        for (int o = 0; o < NO; o++) {
            double complex Rt = -d.lam[r] * mpart[r] * d.shape[(size_t)r * NO + o];
            num += pow(cabs(R[o * NMODE + r] - Rt), 2), den += pow(cabs(Rt), 2);
        }
        worst = fmax(worst, sqrt(num / den));
    }
    for (int o = 0; o < NO; o++) {
        for (int k = 0; k < nl; k++)
            serr += pow(cabs(H[o * nl + k] - Hs[o * nl + k]), 2), sref += pow(cabs(H[o * nl + k]), 2);
    }
    CHECK(st == EMA_OK && worst < 1e-7, "LSFD: exact residues recovered (worst relative error %.2e)", worst);
    CHECK(serr / sref < 1e-16, "LSFD: synthesis reproduces exact data (error %.2e)", serr / sref);
    idf_lsfd_free(l);
    free(H), free(Hs);
    ds_free(&d);
}

static void test_indicators(uint64_t seed)
{
    double complex a[20], b[20];
    uint64_t st = seed;
    for (int i = 0; i < 20; i++)
        a[i] = th_rand_normal(&st) * cexp(I * 0.7);
    CHECK_CLOSE(idf_mpc(a, 20), 1.0, 1e-12, "MPC of a collinear vector is 1");
    CHECK_CLOSE(idf_mpd_deg(a, 20), 0.0, 1e-5, "MPD of a collinear vector is 0");
    for (int i = 0; i < 20; i++)
        b[i] = i % 2 ? 1.0 : I;
    CHECK_CLOSE(idf_mpc(b, 20), 0.0, 1e-12, "MPC of equal parts at 0 and 90 degrees is 0");
    CHECK_CLOSE(idf_mpd_deg(b, 20), 45.0, 1e-9, "MPD of equal parts at 0 and 90 degrees is 45");
    for (int i = 0; i < 20; i++)
        b[i] = (th_rand_normal(&st) + 0.2 * I * th_rand_normal(&st)) * cexp(I * 2.0);
    memcpy(a, b, sizeof a);
    idf_unit_scale(a, 20);
    double amax = 0.0;
    double complex s2 = 0.0;
    for (int i = 0; i < 20; i++)
        amax = fmax(amax, cabs(a[i])), s2 += a[i] * a[i];
    CHECK_CLOSE(amax, 1.0, 1e-12, "unit scaling: max |phi| = 1");
    CHECK(fabs(cimag(s2)) < 1e-12 * cabs(s2), "unit scaling: sum phi^2 is real");
    CHECK_CLOSE(ema_mac(a, b, 20), 1.0, 1e-12, "unit scaling keeps the shape (MAC 1)");
    CHECK_CLOSE(idf_mpc(a, 20), idf_mpc(b, 20), 1e-12, "MPC does not depend on scaling");
}

/* Base-excited 2-DOF chain (base -k1,c1- m1 -k2,c2- m2), non-proportional
 * damping, transmissibility solved directly per line; poles and shapes from
 * the first-order state matrix. */
static void test_two_dof(double noise, uint64_t seed)
{
    const double m1 = 2e-3, m2 = 0.5e-3, k1 = 300.0, k2 = 250.0, c1 = 0.15, c2 = 0.02;
    dataset d;
    memset(&d, 0, sizeof d);
    d.nf = (int)(FMAX / DF) + 1, d.no = 2, d.ni = 1;
    d.f = malloc((size_t)d.nf * sizeof(double));
    d.H = malloc(2 * (size_t)d.nf * sizeof(double complex));
    d.shape = malloc(2 * 2 * sizeof(double complex));
    for (int k = 0; k < d.nf; k++) {
        d.f[k] = k * DF;
        double w = 2.0 * M_PI * d.f[k];
        double complex z11 = k1 + k2 - w * w * m1 + I * w * (c1 + c2), z12 = -(k2 + I * w * c2);
        double complex z22 = k2 - w * w * m2 + I * w * c2, fb = k1 + I * w * c1;
        double complex det = z11 * z22 - z12 * z12;
        d.H[k] = z22 * fb / det;
        d.H[d.nf + k] = -z12 * fb / det;
    }
    /* state matrix [[0 I][-M^-1 K, -M^-1 C]] */
    double A[16] = {0}, wr[4], wi[4], vr[16];
    double Mi[2] = {1 / m1, 1 / m2}, K[4] = {k1 + k2, -k2, -k2, k2}, C[4] = {c1 + c2, -c2, -c2, c2};
    A[0 * 4 + 2] = A[1 * 4 + 3] = 1.0;
    for (int r = 0; r < 2; r++)
        for (int q = 0; q < 2; q++) {
            A[(2 + r) * 4 + q] = -Mi[r] * K[r * 2 + q];
            A[(2 + r) * 4 + 2 + q] = -Mi[r] * C[r * 2 + q];
        }
    LAPACKE_dgeev(LAPACK_ROW_MAJOR, 'N', 'V', 4, A, 4, wr, wi, NULL, 4, vr, 4);
    int nm = 0;
    for (int e = 0; e < 4 && nm < 2; e++)
        if (wi[e] > 0) {
            d.lam[nm] = wr[e] + I * wi[e];
            for (int o = 0; o < 2; o++)
                d.shape[nm * 2 + o] = vr[o * 4 + e] + I * vr[o * 4 + e + 1];
            nm++;
        }
    if (nm == 2 && cabs(d.lam[0]) > cabs(d.lam[1])) {
        double complex t = d.lam[0];
        d.lam[0] = d.lam[1], d.lam[1] = t;
        for (int o = 0; o < 2; o++)
            t = d.shape[o], d.shape[o] = d.shape[2 + o], d.shape[2 + o] = t;
    }
    if (noise > 0.0) {
        uint64_t st = seed;
        for (int o = 0; o < 2; o++) {
            double ss = 0.0;
            int n = 0;
            for (int k = 0; k < d.nf; k++)
                if (d.f[k] >= 20.0 && d.f[k] <= 200.0)
                    ss += pow(cabs(d.H[o * d.nf + k]), 2), n++;
            for (int k = 0; k < d.nf; k++)
                d.H[o * d.nf + k] += noise * sqrt(ss / n / 2) * (th_rand_normal(&st) + I * th_rand_normal(&st));
        }
    }
    idf_params par = idf_default_params();
    par.p_max = 40;
    idf *h;
    ema_error err;
    ema_status st;
    const idf_result *res = identify(&h, &d, &par, &err, &st);
    CHECK(res != NULL, "2-DOF base-excited, %.0f %% noise: identify runs", 100 * noise);
    if (res) {
        double ef, ez, mac;
        compare(res, &d, 2, &ef, &ez, &mac, 1);
        CHECK(res->nmode == 2, "2-DOF, %.0f %% noise: 2 modes (found %d)", 100 * noise, res->nmode);
        CHECK(ef <= 0.005 && ez <= 0.05 && mac >= 0.98,
              "2-DOF, %.0f %% noise: f within 0.5 %% (%.3g %%), zeta within 5 %% (%.3g %%), MAC >= 0.98 (%.5f)",
              100 * noise, 100 * ef, 100 * ez, mac);
    }
    idf_free(h);
    ds_free(&d);
}

/* Selected modes of one run, copied out: f, zeta. */
typedef struct {
    int n;
    double f[16], z[16];
    unsigned drop_hit;          /* idf_result.drop_hit */
} modeset;

static int run_modes(const dataset *d, const idf_params *par, double scale, modeset *ms)
{
    double complex *H = malloc((size_t)d->no * d->ni * d->nf * sizeof *H);
    for (size_t q = 0; q < (size_t)d->no * d->ni * d->nf; q++)
        H[q] = d->H[q] * scale;
    ema_error err;
    idf *h = NULL;
    idf_create(d->nf, d->no, d->ni, par, &h, &err);
    ema_status st = h ? idf_run(h, d->f, H, NULL, &err) : err.code;
    ms->n = 0, ms->drop_hit = 0;
    if (!st) {
        const idf_result *r = idf_get_result(h);
        for (int q = 0; q < r->nmode && q < 16; q++)
            ms->f[q] = r->modes[q].freq_hz, ms->z[q] = r->modes[q].zeta, ms->n++;
        ms->drop_hit = r->drop_hit;
    }
    idf_free(h);
    free(H);
    return st;
}

/* Worst relative differences between two sets with the same count. */
static void modeset_diff(const modeset *a, const modeset *b, double *df, double *dz)
{
    *df = *dz = a->n == b->n ? 0.0 : INFINITY;
    for (int q = 0; q < a->n && a->n == b->n; q++) {
        *df = fmax(*df, fabs(a->f[q] - b->f[q]) / b->f[q]);
        *dz = fmax(*dz, fabs(a->z[q] - b->z[q]) / b->z[q]);
    }
}

static void test_properties(uint64_t seed)
{
    dataset d;
    idf_params par = idf_default_params();
    modeset a, b;
    double df, dz;
    /* scaling the FRFs: the output weights absorb it, so the poles stay to rounding */
    make_five(&d, 1, 0.01, seed);
    int ok = !run_modes(&d, &par, 1.0, &a) && !run_modes(&d, &par, 1e4, &b);
    modeset_diff(&a, &b, &df, &dz);
    CHECK(ok && a.n == b.n && df < 1e-7 && dz < 1e-7,
          "FRFs scaled by 1e4: same %d modes (f moves %.1e, zeta %.1e relative)", a.n, df, dz);
    ok = !run_modes(&d, &par, 1e-5, &b);
    modeset_diff(&a, &b, &df, &dz);
    CHECK(ok && a.n == b.n && df < 1e-7 && dz < 1e-7,
          "FRFs scaled by 1e-5: same %d modes (f moves %.1e, zeta %.1e relative)", a.n, df, dz);
    /* band edges moved a little */
    idf_params p2 = par;
    p2.f_lo_hz = 21.5, p2.f_hi_hz = 196.0;
    ok = !run_modes(&d, &p2, 1.0, &b);
    modeset_diff(&a, &b, &df, &dz);
    CHECK(ok && a.n == b.n && df < 0.003 && dz < 0.03,
          "1 %% noise, band 21.5-196 instead of 20-200 Hz: same modes (f moves %.3g %%, zeta %.3g %%)",
          100 * df, 100 * dz);
    ds_free(&d);
    make_five(&d, 1, 0.0, seed);
    ok = !run_modes(&d, &par, 1.0, &a) && !run_modes(&d, &p2, 1.0, &b);
    modeset_diff(&a, &b, &df, &dz);
    CHECK(ok && a.n == b.n && df < 1e-4 && dz < 1e-3,
          "noise-free, band 21.5-196 Hz: poles stay (f moves %.2e, zeta %.2e relative)", df, dz);
    ds_free(&d);
    /* different noise seeds of the same level: the same modes */
    modeset ref;
    make_five(&d, 1, 0.01, seed + 101);
    ok = !run_modes(&d, &par, 1.0, &ref);
    ds_free(&d);
    for (int k = 2; k <= 4; k++) {
        make_five(&d, 1, 0.01, seed + 101 * k);
        ok = !run_modes(&d, &par, 1.0, &b);
        modeset_diff(&ref, &b, &df, &dz);
        CHECK(ok && ref.n == NMODE && b.n == NMODE && df < 0.005 && dz < 0.06,
              "1 %% noise, seed %d: the same %d modes (f within %.3g %%, zeta within %.3g %%)", k,
              b.n, 100 * df, 100 * dz);
        ds_free(&d);
    }
}

/* Two references in memory: modes and the participation ratio. */
static void test_multiref(uint64_t seed)
{
    dataset d;
    make_five(&d, 2, 0.01, seed);
    idf_params par = idf_default_params();
    idf *h;
    ema_error err;
    ema_status st;
    const idf_result *res = identify(&h, &d, &par, &err, &st);
    CHECK(res != NULL, "2 references: identify runs");
    if (res) {
        double ef, ez, mac;
        compare(res, &d, NMODE, &ef, &ez, &mac, 1);
        CHECK(res->nmode == NMODE && ef <= 0.005 && ez <= 0.05 && mac >= 0.98,
              "2 references, 1 %% noise: %d modes, f %.3g %%, zeta %.3g %%, MAC %.5f", res->nmode,
              100 * ef, 100 * ez, mac);
        const double complex part2[NMODE] = {0.7 * cexp(0.3 * I), -0.9, 0.5 * cexp(-0.2 * I), 1.1, -0.6};
        double worst = 0.0;
        for (int q = 0; q < res->nmode && q < NMODE; q++) {
            double complex ratio = res->modes[q].participation[1] / res->modes[q].participation[0];
            worst = fmax(worst, cabs(ratio - part2[q]) / cabs(part2[q]));
        }
        CHECK(worst < 0.05, "2 references: participation ratios recovered (worst %.3g %%)", 100 * worst);
    }
    idf_free(h);
    ds_free(&d);
}

static ema_status write_uff(const char *path, const dataset *d, int skip_one, ema_error *err)
{
    ema_atomic_file af;
    ema_status st = ema_atomic_open(&af, path, err);
    if (st)
        return st;
    uff_node nodes[NO];
    for (int o = 0; o < d->no; o++) {
        double x, y;
        point_xy(o, &x, &y);
        nodes[o] = (uff_node){o + 1, 1, 1, 1, x, y, 0.0};
    }
    st = uff_write_2411(af.fp, path, nodes, (size_t)d->no, err);
    for (int o = 0; o < d->no && !st; o++)
        for (int i = 0; i < d->ni && !st; i++) {
            if (skip_one && o == 3 && i == 1)
                continue;
            uff_58 r;
            uff_58_init(&r);
            snprintf(r.id[0], sizeof r.id[0], "P%d transmissibility", o + 1);
            r.func_type = UFF_FUNC_FRF;
            r.rsp_node = o + 1, r.rsp_dir = 3, r.ref_node = 100 + i, r.ref_dir = 3;
            r.num_pts = d->nf, r.abscissa_min = 0.0, r.abscissa_inc = DF;
            r.y = d->H + ((size_t)o * d->ni + i) * d->nf;
            st = uff_write_58(af.fp, path, &r, err);
        }
    if (st) {
        ema_atomic_abort(&af);
        return st;
    }
    return ema_atomic_commit(&af, err);
}

static void rm_dir(const char *dir)
{
    const char *names[] = {"frf.uff", "modes.json", "modes.uff", "stabilisation.csv", "acquire.json"};
    char p[EMA_PATH_MAX];
    for (size_t k = 0; k < sizeof names / sizeof names[0]; k++) {
        snprintf(p, sizeof p, "%s/%s", dir, names[k]);
        unlink(p);
    }
    rmdir(dir);
}

/* An imported 2-reference UFF file through the stage, and the files it writes. */
static void test_stage_multiref(uint64_t seed)
{
    char dir[] = "/tmp/test_identify_XXXXXX";
    if (!mkdtemp(dir)) {
        CHECK(0, "mkdtemp");
        return;
    }
    dataset d;
    make_five(&d, 2, 0.01, seed);
    char path[EMA_PATH_MAX];
    snprintf(path, sizeof path, "%s/frf.uff", dir);
    ema_error err;
    CHECK(write_uff(path, &d, 0, &err) == EMA_OK, "stage: 2-reference frf.uff written");
    idf_params par = idf_default_params();
    int nm = 0;
    ema_status st = idf_stage_run(dir, &par, &nm, &err);
    CHECK(st == EMA_OK && nm == NMODE, "stage: imported 2-reference UFF identified (%d modes)", nm);
    snprintf(path, sizeof path, "%s/modes.json", dir);
    json_t *j = ema_json_read(path, &err);
    json_t *modes = j ? json_object_get(j, "modes") : NULL;
    int good = modes && json_array_size(modes) == NMODE &&
               json_array_size(json_object_get(j, "references")) == 2;
    double worst = 0.0;
    for (size_t q = 0; good && q < NMODE; q++) {
        json_t *m = json_array_get(modes, q);
        double fq = json_real_value(json_object_get(m, "frequency_hz"));
        double fr = cabs(d.lam[q]) / (2 * M_PI);
        worst = fmax(worst, fabs(fq - fr) / fr);
        good = good && json_object_size(json_object_get(m, "shape")) == NO &&
               json_array_size(json_object_get(json_object_get(m, "shape"), "P7")) == 2;
    }
    CHECK(good && worst < 0.005, "stage: modes.json has 5 modes by frequency, 50 named points, 2 "
          "references (f within %.3g %%)", 100 * worst);
    json_decref(j);
    /* the typed reader on the stage's own output, and its round trip */
    idf_modes_file *mf = NULL;
    st = idf_modes_read(path, &mf, &err);
    CHECK(st == EMA_OK && mf->res.nmode == NMODE && mf->res.no == NO && mf->res.ni == 2 &&
              idf_modes_point(mf, "P7") == 6 && mf->ref[1].node == 101,
          "stage: idf_modes_read takes the stage's modes.json (%s)", st ? err.message : "");
    char path2[EMA_PATH_MAX + 16];
    snprintf(path2, sizeof path2, "%s/modes2.json", dir);
    CHECK(st == EMA_OK && idf_modes_write(path2, mf, &err) == EMA_OK &&
              tmpdir_same_text(path, path2),
          "stage: modes.json -> idf_modes_read -> idf_modes_write is byte-identical");
    unlink(path2);
    idf_modes_free(mf);
    snprintf(path, sizeof path, "%s/modes.uff", dir);
    uff_file *uf = NULL;
    st = uff_read_file(path, &uf, &err);
    CHECK(st == EMA_OK && uff_count_type(uf, 55) == NMODE && uff_type(uf, 0) == 2411,
          "stage: modes.uff holds the node dataset then 5 datasets 55");
    if (st == EMA_OK && uff_count_type(uf, 55) > 0) {
        const uff_55 *m = uff_get_55(uf, (size_t)uff_next(uf, 55, -1));
        CHECK(m->nnode == NO && m->node[6] == 7 && fabs(m->frequency_hz - 31.75) < 0.2,
              "stage: dataset 55 on the same node numbers (mode 1 at %.3f Hz)", m->frequency_hz);
    }
    uff_file_free(uf);
    snprintf(path, sizeof path, "%s/stabilisation.csv", dir);
    FILE *fp = fopen(path, "r");
    char line[256] = "";
    int rows = 0, sel = 0, bad_mpc = 0;
    if (fp && fgets(line, sizeof line, fp)) {
        char row[256];
        while (fgets(row, sizeof row, fp)) {
            int o, s, md;
            double f, z, mpc;
            char c;
            if (sscanf(row, "%d,%lf,%lf,%c,%d,%d,%lf", &o, &f, &z, &c, &s, &md, &mpc) == 7)
                rows++, sel += s, bad_mpc += !(mpc >= 0 && mpc <= 1);
        }
    }
    if (fp)
        fclose(fp);
    CHECK(!strncmp(line, "order,f_hz,zeta,class,selected,mode,mpc", 39) && rows > 100 &&
              sel == NMODE && bad_mpc == 0,
          "stage: stabilisation.csv has %d poles, %d selected, %d MPC outside 0..1", rows, sel,
          bad_mpc);
    /* bad input: no FRF at all (coherence only) */
    {
        ema_atomic_file af;
        snprintf(path, sizeof path, "%s/frf.uff", dir);
        if (!ema_atomic_open(&af, path, &err)) {
            uff_58 r;
            uff_58_init(&r);
            r.func_type = UFF_FUNC_COHERENCE, r.rsp_node = 1, r.rsp_dir = 3;
            r.ord_data_type = UFF_REAL_DOUBLE, r.is_complex = 0;
            r.num_pts = d.nf, r.abscissa_inc = DF;
            double complex *re = malloc((size_t)d.nf * sizeof *re);
            for (int k = 0; k < d.nf; k++)
                re[k] = 0.9;
            r.y = re;
            st = uff_write_58(af.fp, path, &r, &err);
            free(re);
            if (!st)
                st = ema_atomic_commit(&af, &err);
            else
                ema_atomic_abort(&af);
        }
        st = idf_stage_run(dir, &par, &nm, &err);
        CHECK(st == EMA_EMISSING && strstr(err.file, "frf.uff") && strstr(err.message, "no FRF"),
              "stage: a file without FRFs is refused naming it (%s)", err.message);
    }
    /* bad input: one output/reference pair missing */
    snprintf(path, sizeof path, "%s/frf.uff", dir);
    write_uff(path, &d, 1, &err);
    st = idf_stage_run(dir, &par, &nm, &err);
    CHECK(st == EMA_EMISSING && strstr(err.file, "frf.uff"),
          "stage: a missing output/reference pair is refused naming the file (%s)", err.message);
    rm_dir(dir);
    ds_free(&d);
}

static void test_bad_inputs(uint64_t seed)
{
    dataset d;
    make_five(&d, 1, 0.0, seed);
    ema_error err;
    idf_params par = idf_default_params();
    par.f_lo_hz = 120.0, par.f_hi_hz = 120.0;
    idf *h = NULL;
    idf_create(d.nf, d.no, 1, &par, &h, &err);
    CHECK(!h && err.code == EMA_EARG && strstr(err.message, "band"), "bad: empty band refused (%s)",
          err.message);
    idf_free(h);
    par = idf_default_params();
    par.f_lo_hz = 20.0, par.f_hi_hz = 23.0;
    par.p_max = 4;
    idf_create(d.nf, d.no, 1, &par, &h, &err);
    ema_status st = h ? idf_run(h, d.f, d.H, NULL, &err) : EMA_EARG;
    CHECK(st == EMA_EDATA && strstr(err.message, "too few lines"), "bad: too few lines (%s)", err.message);
    idf_free(h);
    par = idf_default_params();
    par.f_hi_hz = 100.0, par.p_max = 220; /* 103 lines: 206 real equations per output */
    idf_create(d.nf, d.no, 1, &par, &h, &err);
    st = h ? idf_run(h, d.f, d.H, NULL, &err) : EMA_EARG;
    CHECK(st == EMA_ERANGE && strstr(err.message, "order 220"), "bad: order larger than the data allow (%s)",
          err.message);
    idf_free(h);
    par = idf_default_params();
    d.H[7 * d.nf + 100] = NAN;
    idf_create(d.nf, d.no, 1, &par, &h, &err);
    st = h ? idf_run(h, d.f, d.H, NULL, &err) : EMA_EARG;
    CHECK(st == EMA_EDATA && strstr(err.message, "output 8"), "bad: NaN in an FRF (%s)", err.message);
    idf_free(h);
    par.npick = 1, par.pick_hz[0] = 500.0;
    idf_create(d.nf, d.no, 1, &par, &h, &err);
    CHECK(!h && err.code == EMA_EARG, "bad: --pick outside the band (%s)", err.message);
    idf_free(h);
    char dir[] = "/tmp/test_identify_XXXXXX";
    if (mkdtemp(dir)) {
        st = idf_stage_run(dir, &par, NULL, &err);
        CHECK(st == EMA_EIO && strstr(err.file, "frf.uff"), "bad: missing frf.uff names it (%s)",
              err.file);
        rmdir(dir);
    }
    ds_free(&d);
}

/* Technician overrides: --drop removes a mode, --pick brings it back. */
static void test_pick_drop(uint64_t seed)
{
    dataset d;
    make_five(&d, 1, 0.01, seed);
    idf_params par = idf_default_params();
    par.ndrop = 1, par.drop_hz[0] = 75.0;
    modeset a;
    int ok = !run_modes(&d, &par, 1.0, &a);
    int has74 = 0;
    for (int q = 0; q < a.n; q++)
        has74 |= fabs(a.f[q] - 74.15) < 2.0;
    CHECK(ok && a.n == NMODE - 1 && !has74, "--drop 75: the 74 Hz mode is gone (%d modes)", a.n);
    CHECK(ok && a.drop_hit == 1u, "--drop 75 is recorded as having dropped a mode (%#x)",
          a.drop_hit);
    /* the front end warns about a drop frequency with no mode near it */
    par.ndrop = 2, par.drop_hz[1] = 55.0;
    ok = !run_modes(&d, &par, 1.0, &a);
    CHECK(ok && a.n == NMODE - 1 && a.drop_hit == 1u,
          "--drop 75,55: 55 Hz (no mode within 10 %%) is recorded as dropping nothing (%#x)",
          a.drop_hit);
    for (int q = 0; q < a.n; q++)
        printf("#   after --drop 75: %.3f Hz zeta %.4f\n", a.f[q], a.z[q]);
    par = idf_default_params();
    par.npick = 2, par.pick_hz[0] = 31.8, par.pick_hz[1] = 37.6;
    ok = !run_modes(&d, &par, 1.0, &a);
    CHECK(ok && a.n == NMODE, "--pick 31.8,37.6 on modes already found keeps %d modes", a.n);
    ds_free(&d);
    /* a mode too weak for the LSFD test (0.2 % of the FRF energy) comes back with --pick;
     * the refinement's information criterion, which weighs it against the (here zero)
     * noise, finds it unaided */
    mode5_scale = 0.03;
    make_five(&d, 1, 0.0, seed);
    par = idf_default_params();
    par.refine = 0;
    ok = !run_modes(&d, &par, 1.0, &a);
    CHECK(ok && a.n == NMODE - 1, "weak 137 Hz mode: the PolyMAX selection leaves it out (%d modes)", a.n);
    par.refine = 1;
    ok = !run_modes(&d, &par, 1.0, &a);
    int found137 = 0;
    for (int q = 0; q < a.n; q++)
        found137 |= fabs(a.f[q] - 137.41) < 0.01 * 137.41;
    CHECK(ok && a.n == NMODE && found137, "weak 137 Hz mode: the refinement finds it in noise-free "
          "data (%d modes)", a.n);
    par.refine = 0;
    par.npick = 1, par.pick_hz[0] = 137.0;
    ok = !run_modes(&d, &par, 1.0, &a);
    int has137 = 0;
    for (int q = 0; q < a.n; q++)
        has137 |= fabs(a.f[q] - 137.41) < 0.01 * 137.41;
    CHECK(ok && a.n == NMODE && has137, "--pick 137 brings the weak mode back (%d modes)", a.n);
    mode5_scale = 1.0;
    ds_free(&d);
}

/* Masked lines (weight 0, even NaN there), the highest orders, and the
 * stabilisation classes of the selected clusters. */
static void test_weights_orders(uint64_t seed)
{
    dataset d;
    make_five(&d, 1, 0.01, seed);
    double *w = malloc((size_t)d.nf * sizeof *w);
    for (int k = 0; k < d.nf; k++)
        w[k] = (k % 7 == 3 || (d.f[k] > 36.0 && d.f[k] < 39.0)) ? 0.0 : 1.0;
    for (int k = 0; k < d.nf; k++)
        if (w[k] == 0.0)
            d.H[5 * d.nf + k] = NAN; /* a masked line is never read */
    idf_params par = idf_default_params();
    ema_error err;
    idf *h = NULL;
    idf_create(d.nf, d.no, 1, &par, &h, &err);
    ema_status st = h ? idf_run(h, d.f, d.H, w, &err) : err.code;
    if (st)
        printf("# idf_run: %s\n", err.message);
    const idf_result *res = st ? NULL : idf_get_result(h);
    if (res) {
        double ef, ez, mac;
        compare(res, &d, NMODE, &ef, &ez, &mac, 0);
        CHECK(res->nmode == NMODE && ef <= 0.005 && ez <= 0.05 && mac >= 0.98 &&
              res->nline < 231 - 25,
              "masked lines (%d used, NaN on masked ones): %d modes, f %.3g %%, zeta %.3g %%, MAC %.5f",
              res->nline, res->nmode, 100 * ef, 100 * ez, mac);
    } else {
        CHECK(0, "masked lines: identify runs");
    }
    idf_free(h);
    free(w);
    ds_free(&d);
    make_five(&d, 1, 0.01, seed);
    par.p_max = 200;
    res = identify(&h, &d, &par, &err, &st);
    if (res) {
        double ef, ez, mac;
        compare(res, &d, NMODE, &ef, &ez, &mac, 0);
        CHECK(res->nmode == NMODE && ef <= 0.005 && ez <= 0.05 && mac >= 0.98,
              "orders 2-200: %d modes, f %.3g %%, zeta %.3g %%, MAC %.5f", res->nmode, 100 * ef,
              100 * ez, mac);
        /* poles of orders 120-200 near the truth stay sane */
        int near = 0, high = 0, stable = 0;
        for (int i = 0; i < res->nstab; i++) {
            const idf_stab_pole *sp = &res->stab[i];
            if (sp->order < 120)
                continue;
            for (int r = 0; r < NMODE; r++)
                if (fabs(sp->freq_hz - TRUE_F[r]) < 0.01 * TRUE_F[r]) {
                    high++;
                    near += fabs(sp->zeta - TRUE_Z[r]) < 0.1 * TRUE_Z[r];
                }
            if (sp->mode >= 0)
                stable += sp->cls == 's' || sp->cls == 'v';
        }
        /* 41 orders x 5 modes = 205 poles if every order held every mode */
        CHECK(high >= 0.8 * 205 && near >= 0.8 * high,
              "orders 120-200: %d poles within 1 %% of a true frequency (of 205), %d of them with "
              "its damping within 10 %%", high, near);
        int members = 0;
        for (int i = 0; i < res->nstab; i++)
            members += res->stab[i].order >= 120 && res->stab[i].mode >= 0;
        CHECK(members > 0 && stable >= 0.8 * members,
              "orders 120-200: %d of %d poles of the selected clusters are stable in f and shape",
              stable, members);
    } else {
        CHECK(0, "orders 2-200: identify runs");
    }
    idf_free(h);
    ds_free(&d);
}

/* Without repeats the noise level comes from each FRF's second line
 * differences: on data with white noise of a known level (the generator's)
 * the fit's chi^2 per degree of freedom against that estimate is about 1,
 * the refinement says the noise was estimated, and the modes' intervals are
 * the cluster sandwich's (50 outputs) and hold the true poles. */
static void test_noise_estimate(uint64_t seed)
{
    for (int c = 0; c < 2; c++) {
        double noise = c ? 0.03 : 0.01;
        dataset d;
        make_five(&d, 1, noise, seed + (uint64_t)c);
        idf_params par = idf_default_params();
        ema_error err;
        ema_status st;
        idf *h = NULL;
        const idf_result *res = identify(&h, &d, &par, &err, &st);
        if (!res) {
            CHECK(0, "noise %g: identified (%s)", noise, err.message);
            idf_free(h);
            ds_free(&d);
            continue;
        }
        const idf_refinement *rf = &res->refinement;
        CHECK(rf->done && !rf->noise_known && rf->noise_estimated && rf->chi2_dof > 0.8 &&
                  rf->chi2_dof < 1.25,
              "noise %g without repeats: the line-difference estimate gives chi2/dof %.3f (0.8..1.25)",
              noise, rf->chi2_dof);
        double worst = 0.0;
        int held = res->nmode == NMODE && rf->interval == IDF_INTERVAL_SANDWICH;
        for (int q = 0; q < res->nmode && held; q++) {
            double ft = cabs(d.lam[q]) / (2 * M_PI), zt = -creal(d.lam[q]) / cabs(d.lam[q]);
            const idf_mode *m = &res->modes[q];
            double e = fmax(fabs(m->freq_hz - ft) / m->int_f_hz, fabs(m->zeta - zt) / m->int_zeta);
            worst = fmax(worst, e);
        }
        CHECK(held && worst <= 2.0, "noise %g: 5 modes, cluster-sandwich intervals, every error "
              "within 2 half-widths (worst %.2f)", noise, worst);
        idf_free(h);
        ds_free(&d);
    }
}

int main(void)
{
    uint64_t seed = th_seed("test_identify", 20261213);
    test_indicators(seed);
    test_lsfd_exact();
    test_nested(seed);
    test_five(0.0, seed, 0.005, 0.05, 0.98);
    test_five(0.01, seed, 0.005, 0.05, 0.98);
    test_five(0.05, seed, 0.01, 0.05, 0.98);
    test_two_dof(0.0, seed);
    test_two_dof(0.01, seed);
    test_properties(seed);
    test_multiref(seed);
    test_stage_multiref(seed);
    test_pick_drop(seed);
    test_weights_orders(seed);
    test_noise_estimate(seed);
    test_bad_inputs(seed);
    return th_done();
}
