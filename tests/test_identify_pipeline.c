/* test_identify_pipeline.c - identification through the real chain: a
 * session on disk (synth/, FLAC records with noise, trigger jitter and
 * pulse-amplitude spread) from a known 5-mode transmissibility with the
 * spider's hard pair, `acquire` into a folder, then the identify stage on
 * its frf.uff.  The modes found must be the planted ones.
 */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "acq_stage.h"
#include "harness.h"
#include "identify.h"
#include "json_out.h"
#include "synth.h"

enum { NMODE = 5 };
static const double TRUE_F[NMODE] = {31.75, 37.65, 74.15, 108.43, 137.41};
static const double TRUE_Z[NMODE] = {0.227, 0.175, 0.092, 0.076, 0.103};

typedef struct {
    const synth_point *pts;
} truth;

/* Shapes from the point coordinates (mm): bounce + pitch, out of phase,
 * whole body, roll, bending. */
static double shape_of(int r, double x, double y)
{
    x *= 1e-3, y *= 1e-3;
    switch (r) {
    case 0: return 1.0 + 8.0 * y;
    case 1: return 1.0 - 40.0 * y;
    case 2: return 0.6 + 0.4 * cos(60.0 * x);
    case 3: return 30.0 * x + 10.0 * y;
    default: return cos(80.0 * x) * (0.5 + 20.0 * y);
    }
}

static void lambda_of(int r, double complex *lam)
{
    double wn = 2.0 * M_PI * TRUE_F[r], z = TRUE_Z[r];
    *lam = -z * wn + I * wn * sqrt(1.0 - z * z);
}

static void tf(void *user, int point, const double *f_hz, size_t nf, double complex *T)
{
    const truth *t = user;
    const synth_point *p = &t->pts[point];
    const double mpart[NMODE] = {0.35, 0.25, 0.2, 0.12, 0.1};
    for (size_t k = 0; k < nf; k++) {
        double complex jw = I * 2.0 * M_PI * f_hz[k], v = 0.05;
        for (int r = 0; r < NMODE; r++) {
            double complex lam;
            lambda_of(r, &lam);
            double complex R = -lam * mpart[r] * shape_of(r, p->x_mm, p->y_mm);
            v += R / (jw - lam) + conj(R) / (jw - conj(lam));
        }
        T[k] = v;
    }
}

static void rm_tree(const char *dir)
{
    char cmd[512];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
    if (system(cmd) != 0)
        printf("# could not remove %s\n", dir);
}

int main(void)
{
    uint64_t seed = th_seed("test_identify_pipeline", 7);
    char root[] = "/tmp/test_idf_pipe_XXXXXX";
    if (!mkdtemp(root)) {
        CHECK(0, "mkdtemp");
        return th_done();
    }
    char sess[600], out[600];
    snprintf(sess, sizeof sess, "%s/session", root);
    snprintf(out, sizeof out, "%s/out", root);
    size_t npt;
    truth t = {synth_gp001_points(&npt)};
    synth_params sp = synth_default_params();
    sp.tf = tf, sp.tf_user = &t, sp.seed = seed, sp.specimen = "SYN-IDF";
    ema_error err;
    ema_status st = synth_write_session(sess, &sp, &err);
    CHECK(st == EMA_OK, "pipeline: synthetic session written (%s)", st ? err.message : "ok");
    acq_params ap = acq_default_params();
    if (!st)
        st = acq_stage_run(sess, out, &ap, NULL, NULL, &err);
    CHECK(st == EMA_OK, "pipeline: acquire (%s)", st ? err.message : "ok");
    idf_params par = idf_default_params();
    int nm = 0;
    if (!st)
        st = idf_stage_run(out, &par, &nm, &err);
    CHECK(st == EMA_OK && nm == NMODE, "pipeline: identify finds %d modes (%s)", nm,
          st ? err.message : "ok");
    char path[700];
    snprintf(path, sizeof path, "%s/modes.json", out);
    json_t *j = st ? NULL : ema_json_read(path, &err);
    json_t *modes = j ? json_object_get(j, "modes") : NULL;
    const char *spec = j ? json_string_value(json_object_get(j, "specimen")) : NULL;
    CHECK(spec && !strcmp(spec, "SYN-IDF"), "pipeline: specimen from acquire.json (%s)",
          spec ? spec : "none");
    double ef = 0.0, ez = 0.0, mac = 1.0;
    for (int r = 0; modes && r < NMODE; r++) {
        double complex lam;
        lambda_of(r, &lam);
        double fr = TRUE_F[r], best = INFINITY;
        json_t *bm = NULL;
        for (size_t q = 0; q < json_array_size(modes); q++) {
            json_t *m = json_array_get(modes, q);
            double fq = json_real_value(json_object_get(m, "frequency_hz"));
            if (fabs(fq - fr) < best)
                best = fabs(fq - fr), bm = m;
        }
        double fq = json_real_value(json_object_get(bm, "frequency_hz"));
        double zq = json_real_value(json_object_get(bm, "damping_ratio"));
        /* MAC against the planted shape over the named points */
        json_t *shape = json_object_get(bm, "shape");
        double complex ab = 0.0;
        double aa = 0.0, bb = 0.0;
        for (size_t i = 0; i < npt; i++) {
            json_t *v = json_object_get(shape, t.pts[i].name);
            if (!v)
                continue;
            double complex a = json_real_value(json_array_get(v, 0)) +
                               I * json_real_value(json_array_get(v, 1));
            double b = shape_of(r, t.pts[i].x_mm, t.pts[i].y_mm);
            ab += conj(a) * b, aa += creal(a * conj(a)), bb += b * b;
        }
        double mc = aa > 0 && bb > 0 ? creal(ab * conj(ab)) / (aa * bb) : 0.0;
        printf("#   mode %d: %.3f Hz (%.2f) zeta %.4f (%.3f) MAC %.4f\n", r + 1, fq, fr, zq,
               TRUE_Z[r], mc);
        ef = fmax(ef, fabs(fq - fr) / fr), ez = fmax(ez, fabs(zq - TRUE_Z[r]) / TRUE_Z[r]);
        mac = fmin(mac, mc);
    }
    CHECK(modes && ef < 0.005, "pipeline: frequencies within 0.5 %% (worst %.3g %%)", 100 * ef);
    CHECK(modes && ez < 0.05, "pipeline: damping within 5 %% (worst %.3g %%)", 100 * ez);
    CHECK(modes && mac > 0.98, "pipeline: MAC > 0.98 against the planted shapes (worst %.4f)", mac);
    json_decref(j);
    rm_tree(root);
    return th_done();
}
