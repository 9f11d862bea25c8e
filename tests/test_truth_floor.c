/* test_truth_floor.c - the repeat-noise floor holds on data the pipeline did
 * not make.  Sessions of the independent truth (tests/truth/, its own
 * equations and recording chain) go through `ema acquire` and `ema
 * identify`; the diagnosis' held-out split (fit_heldout_make on the inputs
 * fit_inputs_load reads) then gives the noise floor F, and the generator's
 * noise-free transmissibility is scored on the held-out repeat with the
 * same weights.  A model equal to the truth must reach the floor: the
 * truth's held-out error over F must be about 1 (it was 1.27-1.51 when the
 * weights came from the coherence of all repeats, the held-out one
 * included; that figure is printed too).  And the averaged H1 must sit on
 * the truth within its own noise.  If either fails, no model can be asked
 * to reach the floor, whatever the diagnosis does.
 *
 * Checked on the control truth (the paper's topology written in the
 * generator's formulation, no artefacts) and on a full none session
 * (distributed-mass legs, background effects, artefacts).
 * EMA_TRUTH_VERBOSE=1 prints the figures per 30 Hz range. */
#define _XOPEN_SOURCE 700
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "lib/tmpdir.h"
#include "lib/truth_session.h"
#include "fit_calib.h"
#include "fit_heldout.h"
#include "fit_io.h"

enum { MAXP = 64, MAXL = 400 };
static const double DF = 25600.0 / 32768, COH_MAX = 0.99;

/* The generator's noise-free transmissibility per point on the record's
 * lines 0 .. MAXL-1. */
typedef struct {
    char name[16];
    double complex T[MAXL];
} truth_point;

static truth_point tp[MAXP];
static int ntp;

static int read_truth(const char *path)
{
    FILE *fp = fopen(path, "r");
    if (!fp)
        return -1;
    ntp = 0;
    char line[512];
    while (fgets(line, sizeof line, fp)) {
        char name[16];
        double f, re, im;
        if (sscanf(line, "%15[^,],%lf,%lf,%lf", name, &f, &re, &im) != 4)
            continue;
        long k = lround(f / DF);
        if (ntp == 0 || strcmp(tp[ntp - 1].name, name)) {
            if (ntp == MAXP)
                break;
            memset(&tp[ntp], 0, sizeof tp[ntp]);
            snprintf(tp[ntp++].name, sizeof tp[0].name, "%s", name);
        }
        if (k >= 0 && k < MAXL)
            tp[ntp - 1].T[k] = re + I * im;
    }
    fclose(fp);
    return 0;
}

static const truth_point *truth_of(const char *name)
{
    for (int i = 0; i < ntp; i++)
        if (!strcmp(tp[i].name, name))
            return &tp[i];
    return NULL;
}

typedef struct {
    double floor;    /* F */
    double truth;    /* mean over test points of the truth's weighted error on the test repeat */
    double truth_all;/* the same with the weights of the coherence of all repeats */
    double floor_all;/* F with those weights (the floor before the fix) */
    double h1_bias;  /* mean over points of the weighted e(T, H1 of all repeats) */
    double h1_noise; /* what that should be from the noise: F / n_all */
    int npoint;
} figures;

/* Weighted mean over lines [k0, k1) of point o of e(a, b). */
static double wmean(const fit_inputs *in, const double *coh, int o, int k0, int k1,
                    const double complex *a, const double complex *b, double scale)
{
    double sw = 0, se = 0;
    for (int k = k0; k < k1; k++) {
        size_t i = (size_t)o * (size_t)in->nfreq + (size_t)k;
        double w = fit_coherence_weight(coh[i], COH_MAX);
        se += w * fit_log_misfit2(a[i], b[i]) * scale;
        sw += w;
    }
    return sw > 0 ? se / sw : 0;
}

static figures measure(const fit_inputs *in, const fit_heldout *s, double f0, double f1,
                       double complex *T)
{
    figures g = {0};
    int k0 = 0, k1 = 0;
    for (int k = 0; k < in->nfreq; k++) {
        if (in->freq_hz[k] < f0)
            k0 = k + 1;
        if (in->freq_hz[k] < f1)
            k1 = k + 1;
    }
    for (int o = 0; o < in->npoint; o++) {
        const truth_point *t = truth_of(in->points[o].name);
        if (!t || !s->test_ok[o])
            continue;
        for (int k = 0; k < in->nfreq; k++) {
            long j = lround(in->freq_hz[k] / DF);
            T[(size_t)o * (size_t)in->nfreq + (size_t)k] = j >= 0 && j < MAXL ? t->T[j] : 0;
        }
        int n = 0;
        for (int r = 0; r < in->nrep; r++)
            n += in->rep_ok[o * in->nrep + r];
        g.floor += wmean(in, s->coh_test, o, k0, k1, s->Htrain, s->Htest, (n - 1.0) / n);
        g.truth += wmean(in, s->coh_test, o, k0, k1, T, s->Htest, 1);
        g.floor_all += wmean(in, in->coh, o, k0, k1, s->Htrain, s->Htest, (n - 1.0) / n);
        g.truth_all += wmean(in, in->coh, o, k0, k1, T, s->Htest, 1);
        double f = wmean(in, s->coh_test, o, k0, k1, s->Htrain, s->Htest, (n - 1.0) / n);
        g.h1_bias += wmean(in, s->coh_test, o, k0, k1, T, in->H, 1);
        g.h1_noise += f / n;
        g.npoint++;
    }
    if (g.npoint) {
        double n = g.npoint;
        g.floor /= n, g.truth /= n, g.floor_all /= n, g.truth_all /= n;
        g.h1_bias /= n, g.h1_noise /= n;
    }
    return g;
}

static void one(const char *gen, const char *args, const char *label, const char *tmp)
{
    char dir[4096], out[4096], csv[4096], desc[1024], cmd[12288], errp[4200], msg[512];
    snprintf(dir, sizeof dir, "%s/%s", tmp, label);
    snprintf(out, sizeof out, "%s/%s.out", tmp, label);
    snprintf(csv, sizeof csv, "%s/%s.truth.csv", tmp, label);
    snprintf(errp, sizeof errp, "%s/%s.err", tmp, label);
    if (truth_gen(gen, args, dir, csv, desc, sizeof desc)) {
        CHECK(0, "%s: truthgen %s", label, args);
        return;
    }
    printf("# %s: %s\n", label, desc);
    snprintf(cmd, sizeof cmd, "'%s' --quiet acquire '%s' -o '%s'", th_ema_bin(), dir, out);
    int rc = tmpdir_run(cmd, errp, msg, sizeof msg);
    CHECK(rc == 0, "%s: ema acquire (%s)", label, msg);
    if (rc)
        return;
    snprintf(cmd, sizeof cmd, "'%s' --quiet identify '%s'", th_ema_bin(), out);
    rc = tmpdir_run(cmd, errp, msg, sizeof msg);
    CHECK(rc == 0, "%s: ema identify (%s)", label, msg);
    fit_inputs in;
    ema_error err;
    if (rc || read_truth(csv) || fit_inputs_load(out, dir, 1, 80, &in, &err) != EMA_OK) {
        CHECK(0, "%s: truth and the diagnosis' inputs read", label);
        return;
    }
    fit_heldout s;
    if (fit_heldout_make(&in, COH_MAX, &s, &err) != EMA_OK) {
        CHECK(0, "%s: held-out split: %s", label, err.message);
        fit_heldout_free(&s);
        fit_inputs_free(&in);
        return;
    }
    double complex *T = calloc((size_t)in.npoint * (size_t)in.nfreq, sizeof *T);
    figures g = measure(&in, &s, 0, 1e9, T);
    printf("# %s: %d points, %d lines in %.0f-%.0f Hz; noise floor F %.4g (diagnosis %.4g), the "
           "truth on the held-out repeat %.4g = %.3f F; with the coherence of all repeats as "
           "weights (before the fix): %.3f F; H1 of all repeats against the truth %.4g (%.2f "
           "times what the noise allows)\n",
           label, g.npoint, in.nfreq, in.freq_hz[0], in.freq_hz[in.nfreq - 1], g.floor, s.F,
           g.truth, g.truth / g.floor, g.truth_all / g.floor_all, g.h1_bias,
           g.h1_bias / g.h1_noise);
    if (getenv("EMA_TRUTH_VERBOSE"))
        for (double f0 = 0; f0 < 300; f0 += 30) {
            figures r = measure(&in, &s, f0, f0 + 30, T);
            if (r.floor > 0)
                printf("#   %3.0f-%3.0f Hz: truth %.3f F (all-repeat weights %.3f F), H1 bias "
                       "%.2f\n",
                       f0, f0 + 30, r.truth / r.floor, r.truth_all / r.floor_all,
                       r.h1_bias / r.h1_noise);
        }
    CHECK(g.npoint >= 45, "%s: %d points with a held-out repeat and a truth", label, g.npoint);
    CHECK_CLOSE(g.floor, s.F, 1e-9 * s.F, "%s: the floor recomputed here is the split's", label);
    /* 50 points x 80 lines: the ratio's sampling spread is a few percent */
    CHECK(g.truth / g.floor > 0.85 && g.truth / g.floor < 1.15,
          "%s: the truth scores the noise floor on the held-out repeat (%.3f F)", label,
          g.truth / g.floor);
    CHECK(g.h1_bias / g.h1_noise < 1.5,
          "%s: H1 sits on the truth within its noise (%.4g against %.4g)", label, g.h1_bias,
          g.h1_noise);
    free(T);
    fit_heldout_free(&s);
    fit_inputs_free(&in);
}

int main(int argc, char **argv)
{
    (void)argc;
    uint64_t seed = th_seed("test_truth_floor", 3);
    const char *gen = truth_gen_bin(argv[0]);
    char tmp[4096];
    if (tmpdir_make("ema_truth_floor", tmp, sizeof tmp)) {
        CHECK(0, "temporary folder");
        return th_done();
    }
    char args[256];
    snprintf(args, sizeof args, "--cause none --size 0 --seed %llu --control",
             (unsigned long long)seed);
    one(gen, args, "control", tmp);
    snprintf(args, sizeof args, "--cause none --size 0 --seed %llu", (unsigned long long)seed);
    one(gen, args, "none", tmp);
    tmpdir_remove(tmp);
    return th_done();
}
