/* test_synth.c - synthetic sessions: the closed-form 2-DOF chain against a
 * direct complex solve, the records against what was asked for, every
 * planted artefact, determinism for a seed and the refusals. */
#include <complex.h>
#include <gsl/gsl_complex_math.h>
#include <gsl/gsl_linalg.h>
#include <math.h>
#include <sndfile.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "lib/tmpdir.h"
#include "synth.h"

static const synth_2dof chain = {1.0e-3, 0.5e-3, 100.0, 150.0, 0.05, 0.03};
static synth_point pts[3];

/* Slow reference: assemble [K + jwC - w^2 M] and solve with GSL's complex LU. */
static void direct_2dof(const synth_2dof *s, double f, double complex x[2])
{
    double w = 2 * M_PI * f;
    gsl_matrix_complex *A = gsl_matrix_complex_alloc(2, 2);
    gsl_vector_complex *b = gsl_vector_complex_alloc(2), *xv = gsl_vector_complex_alloc(2);
    gsl_permutation *perm = gsl_permutation_alloc(2);
    double K[2][2] = {{s->k1 + s->k2, -s->k2}, {-s->k2, s->k2}};
    double C[2][2] = {{s->c1 + s->c2, -s->c2}, {-s->c2, s->c2}};
    double M[2] = {s->m1, s->m2};
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 2; j++)
            gsl_matrix_complex_set(A, (size_t)i, (size_t)j,
                                   gsl_complex_rect(K[i][j] - (i == j ? w * w * M[i] : 0),
                                                    w * C[i][j]));
    /* base motion xb = 1 enters the first mass through k1 + jw c1 */
    gsl_vector_complex_set(b, 0, gsl_complex_rect(s->k1, w * s->c1));
    gsl_vector_complex_set(b, 1, gsl_complex_rect(0, 0));
    int sg;
    gsl_linalg_complex_LU_decomp(A, perm, &sg);
    gsl_linalg_complex_LU_solve(A, perm, b, xv);
    for (int i = 0; i < 2; i++) {
        gsl_complex z = gsl_vector_complex_get(xv, (size_t)i);
        x[i] = GSL_REAL(z) + I * GSL_IMAG(z);
    }
    gsl_matrix_complex_free(A);
    gsl_vector_complex_free(b);
    gsl_vector_complex_free(xv);
    gsl_permutation_free(perm);
}

static void test_2dof(uint64_t *rng)
{
    double e = 0;
    for (int t = 0; t < 200; t++) {
        double f = 0.1 + 3000 * th_rand_uniform(rng);
        double complex T[2], x[2];
        synth_2dof_tf((void *)&chain, 0, &f, 1, &T[0]);
        synth_2dof_tf((void *)&chain, 1, &f, 1, &T[1]);
        direct_2dof(&chain, f, x);
        for (int i = 0; i < 2; i++)
            e = fmax(e, cabs(T[i] - x[i]) / cabs(x[i]));
    }
    CHECK(e < 1e-12, "2-DOF closed form = direct complex solve (rel. err %.2g)", e);
    double f0 = 1e-6;
    double complex T0;
    synth_2dof_tf((void *)&chain, 1, &f0, 1, &T0);
    CHECK(cabs(T0 - 1) < 1e-9, "transmissibility 1 at DC (the spider moves with the plate)");
}

static synth_params params(synth_format fmt)
{
    size_t n;
    const synth_point *gp = synth_gp001_points(&n);
    CHECK(n == 58 && !strcmp(gp[0].name, "A1") && !strcmp(gp[57].name, "H0") &&
              !strcmp(gp[57].part, "claw"),
          "GP-001 geometry table: 58 rows, A1 first, claw H0 last");
    pts[0] = gp[0];
    pts[1] = gp[1];
    pts[2] = gp[2];
    synth_params p = synth_default_params();
    p.points = pts;
    p.npoint = 3;
    p.nframes = 16384;
    p.tf = synth_2dof_tf;
    p.tf_user = (void *)&chain;
    p.format = fmt;
    return p;
}

/* Read a record: frames, channels, rate and the samples ([frames][ch]). */
static double *read_rec(const char *dir, const char *name, SF_INFO *info)
{
    char path[512];
    snprintf(path, sizeof path, "%s/records/%s", dir, name);
    memset(info, 0, sizeof *info);
    SNDFILE *f = sf_open(path, SFM_READ, info);
    if (!f)
        return NULL;
    double *d = malloc(sizeof(double) * (size_t)(info->frames * info->channels));
    sf_readf_double(f, d, info->frames);
    sf_close(f);
    return d;
}

static void test_records(void)
{
    char dir[256];
    tmpdir_make("test_synth", dir, sizeof dir);
    synth_params p = params(SYNTH_FLAC24);
    p.noise_ref_ms2 = 0;
    p.noise_resp_ms = 0;
    p.amp_spread = 0;
    p.jitter_s = 0;
    ema_error err;
    CHECK(synth_write_session(dir, &p, &err) == EMA_OK, "session written");
    char path[512];
    snprintf(path, sizeof path, "%s/session.ini", dir);
    char *ini = tmpdir_slurp(path);
    CHECK(ini && strstr(ini, "records = records/{point}_{repeat}.flac") &&
              strstr(ini, "sensitivity = 0.00102"),
          "session.ini names the records and the calibration");
    free(ini);
    SF_INFO info;
    double *d = read_rec(dir, "A1_1.flac", &info);
    CHECK(d && info.frames == 16384 && info.channels == 2 && info.samplerate == 25600 &&
              (info.format & SF_FORMAT_TYPEMASK) == SF_FORMAT_FLAC &&
              (info.format & SF_FORMAT_SUBMASK) == SF_FORMAT_PCM_24,
          "A1_1: FLAC 24-bit, 2 channels, 16384 frames at 25.6 kHz");
    if (d) {
        double fs_ref = p.ref_full_scale / p.ref_sensitivity, peak = 0;
        long at = 0;
        for (long i = 0; i < info.frames; i++)
            if (fabs(d[2 * i]) * fs_ref > peak) {
                peak = fabs(d[2 * i]) * fs_ref;
                at = i;
            }
        CHECK(fabs(peak - p.plate_peak_ms2) < 1e-3 * p.plate_peak_ms2,
              "plate peak %.4f m/s^2 as asked (%.1f)", peak, p.plate_peak_ms2);
        double t = (double)at / p.fs_hz;
        CHECK(t > p.pulse_t0_s && t < p.pulse_t0_s + p.pulse_s,
              "plate peak within the pulse (t = %.5f s)", t);
        free(d);
    }
    tmpdir_remove(dir);

    /* a lightly damped system rings past the record's end: refused */
    synth_2dof ring = chain;
    ring.c1 = ring.c2 = 1e-5;
    p.tf_user = &ring;
    tmpdir_make("test_synth", dir, sizeof dir);
    CHECK(synth_write_session(dir, &p, &err) == EMA_EARG && strstr(err.message, "does not decay"),
          "non-decaying response refused: %s", err.message);
    tmpdir_remove(dir);
}

static void test_artefacts(void)
{
    char dir[256];
    tmpdir_make("test_synth", dir, sizeof dir);
    synth_params p = params(SYNTH_WAV_FLOAT);
    synth_artefact a[] = {
        {0, 1, SYNTH_SHORT, 0},   {0, 2, SYNTH_WRONG_RATE, 0}, {0, 3, SYNTH_MONO, 0},
        {1, 1, SYNTH_MISSING, 0}, {1, 2, SYNTH_NAN, 0},        {1, 3, SYNTH_INF, 0},
        {2, 1, SYNTH_CLIP, 0},    {2, 2, SYNTH_DROPOUT, 0.5},
    };
    p.artefact = a;
    p.nartefact = sizeof a / sizeof a[0];
    ema_error err;
    CHECK(synth_write_session(dir, &p, &err) == EMA_OK, "session with artefacts written");
    SF_INFO info;
    double *d = read_rec(dir, "A1_1.wav", &info);
    CHECK(d && info.frames == 8192, "short: half the frames");
    free(d);
    d = read_rec(dir, "A1_2.wav", &info);
    CHECK(d && info.samplerate == 51200, "wrong rate: 51200 Hz in the header");
    free(d);
    d = read_rec(dir, "A1_3.wav", &info);
    CHECK(d && info.channels == 1, "mono: one channel");
    free(d);
    d = read_rec(dir, "A2_1.wav", &info);
    CHECK(d == NULL, "missing: no file");
    d = read_rec(dir, "A2_2.wav", &info);
    int nan = 0, inf = 0;
    for (long i = 0; d && i < info.frames * info.channels; i++)
        nan += isnan(d[i]) != 0;
    free(d);
    d = read_rec(dir, "A2_3.wav", &info);
    for (long i = 0; d && i < info.frames * info.channels; i++)
        inf += isinf(d[i]) != 0;
    free(d);
    CHECK(nan == 2 && inf == 2, "NaN and Inf samples planted (%d, %d)", nan, inf);
    d = read_rec(dir, "A3_1.wav", &info);
    int at_fs = 0;
    for (long i = 0; d && i < info.frames; i++)
        at_fs += fabs(d[2 * i + 1]) >= 1.0;
    free(d);
    CHECK(at_fs >= 3, "clip: %d response samples at full scale", at_fs);
    d = read_rec(dir, "A3_2.wav", &info);
    double mx = 0;
    long first = -1, last = -1;
    for (long i = 0; d && i < info.frames; i++)
        if (fabs(d[2 * i + 1]) > 0.05) {
            mx = fmax(mx, fabs(d[2 * i + 1]));
            if (first < 0)
                first = i;
            last = i;
        }
    free(d);
    CHECK(mx > 0.1 && mx <= 1.0 && first > 4000 && last - first < 130,
          "dropout: a burst of <= 120 frames at ~0.5 full scale (max %.2f, frames %ld..%ld)", mx,
          first, last);
    tmpdir_remove(dir);

    synth_artefact bad = {5, 1, SYNTH_DROPOUT, 0};
    p.artefact = &bad;
    p.nartefact = 1;
    tmpdir_make("test_synth", dir, sizeof dir);
    CHECK(synth_write_session(dir, &p, &err) == EMA_EARG, "artefact outside the session refused");
    tmpdir_remove(dir);
    p.nartefact = 0;
    p.tf = NULL;
    tmpdir_make("test_synth", dir, sizeof dir);
    CHECK(synth_write_session(dir, &p, &err) == EMA_EARG, "no transmissibility refused");
    tmpdir_remove(dir);
}

static int same_file(const char *a, const char *b)
{
    FILE *fa = fopen(a, "rb"), *fb = fopen(b, "rb");
    int same = fa && fb;
    while (same) {
        int ca = fgetc(fa), cb = fgetc(fb);
        if (ca != cb)
            same = 0;
        if (ca == EOF || cb == EOF)
            break;
    }
    if (fa)
        fclose(fa);
    if (fb)
        fclose(fb);
    return same;
}

static void test_determinism(void)
{
    char d1[256], d2[256], d3[256], a[512], b[512], c[512];
    synth_params p = params(SYNTH_FLAC24);
    ema_error err;
    tmpdir_make("test_synth", d1, sizeof d1);
    tmpdir_make("test_synth", d2, sizeof d2);
    tmpdir_make("test_synth", d3, sizeof d3);
    synth_write_session(d1, &p, &err);
    synth_write_session(d2, &p, &err);
    p.seed = 2;
    synth_write_session(d3, &p, &err);
    snprintf(a, sizeof a, "%s/records/A2_3.flac", d1);
    snprintf(b, sizeof b, "%s/records/A2_3.flac", d2);
    snprintf(c, sizeof c, "%s/records/A2_3.flac", d3);
    CHECK(same_file(a, b), "same seed: identical records");
    CHECK(!same_file(a, c), "another seed: different noise");
    tmpdir_remove(d1);
    tmpdir_remove(d2);
    tmpdir_remove(d3);
}

int main(void)
{
    uint64_t rng = th_seed("test_synth", 7);
    test_2dof(&rng);
    test_records();
    test_artefacts();
    test_determinism();
    return th_done();
}
