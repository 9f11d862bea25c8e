/* test_acq_synth.c - the acquisition stage on synthetic sessions with a
 * known transmissibility (2-DOF base-excited chain) written as real FLAC
 * and WAV-float records: accuracy within the noise, exactness without
 * noise, the bad-repeat detector, and the frf.uff round trip. */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "acq_stage.h"
#include "harness.h"
#include "lib/tmpdir.h"
#include "synth.h"
#include "uff.h"

static const synth_2dof chain = {1.0e-3, 0.5e-3, 100.0, 150.0, 0.05, 0.03};

/* Eight measured points and one claw row from the GP-001 table. */
static synth_point pts[9];

static synth_params base_params(uint64_t seed, synth_format fmt)
{
    size_t n;
    const synth_point *gp = synth_gp001_points(&n);
    for (int i = 0; i < 8; i++)
        pts[i] = gp[i];
    pts[8] = gp[50]; /* A0, a claw: geometry only */
    synth_params p = synth_default_params();
    p.points = pts;
    p.npoint = 9;
    p.tf = synth_2dof_tf;
    p.tf_user = (void *)&chain;
    p.seed = seed;
    p.format = fmt;
    return p;
}

typedef struct {
    acq_session *s;
    acq_stage *h;
    int nnote;
} run_t;

static void count_note(void *user, const char *file, long line, const char *msg)
{
    (void)file;
    (void)line;
    (void)msg;
    ((run_t *)user)->nnote++;
}

static int run_stage_band(const char *dir, run_t *r, double band_hi_hz)
{
    ema_error err;
    acq_params ap = acq_default_params();
    if (band_hi_hz > 0)
        ap.band_hi_hz = band_hi_hz;
    memset(r, 0, sizeof *r);
    if (acq_session_open(dir, &r->s, &err) || acq_stage_create(r->s, &ap, &r->h, &err) ||
        acq_stage_process(r->h, count_note, r, &err)) {
        char buf[2200];
        printf("# stage failed: %s\n", ema_error_format(&err, buf, sizeof buf));
        return -1;
    }
    return 0;
}

static int run_stage(const char *dir, run_t *r)
{
    return run_stage_band(dir, r, 0);
}

static void run_free(run_t *r)
{
    acq_stage_free(r->h);
    acq_session_free(r->s);
}

/* |H1 - T|^2 against its variance from the planted noise:
 * var = N (w^2 s_v^2 + |T|^2 s_a^2) / (n_rep G_ff) (unscaled DFT). */
static void check_accuracy(const char *what, const acq_result *res, const synth_params *p)
{
    double zsum = 0, zmax = 0;
    size_t nz = 0;
    double *f = malloc(res->nline * sizeof *f);
    double complex *T = malloc(res->nline * sizeof *T);
    for (int k = 0; k < res->nline; k++)
        f[k] = (double)k * res->df_hz;
    for (int ip = 0; ip < res->npoint; ip++) {
        const acq_point_result *pr = &res->point[ip];
        synth_2dof_tf((void *)&chain, (int)ip, f, res->nline, T);
        for (int k = (int)(10 / res->df_hz); k < res->nline; k++) {
            if (!pr->valid[k])
                continue;
            double w = 2 * M_PI * f[k];
            double var = (double)res->nframes *
                         (w * w * p->noise_resp_ms * p->noise_resp_ms +
                          cabs(T[k]) * cabs(T[k]) * p->noise_ref_ms2 * p->noise_ref_ms2) /
                         (pr->naccepted * pr->gff[k]);
            double z = cabs(pr->h1[k] - T[k]) * cabs(pr->h1[k] - T[k]) / var;
            zsum += z;
            zmax = fmax(zmax, z);
            nz++;
        }
    }
    double zmean = zsum / (double)nz;
    /* |e|^2 / var is exponential with mean 1: over ~20000 lines the mean is
     * within a few per cent of 1 and the largest below ~12; 30 is e^-30. */
    CHECK(zmean > 0.8 && zmean < 1.2, "%s: mean |H1-T|^2/var = %.3f over %zu lines (1 expected)",
          what, zmean, nz);
    CHECK(zmax < 30, "%s: max |H1-T|^2/var = %.3g (< 30)", what, zmax);
    free(f);
    free(T);
}

static void test_accuracy(synth_format fmt, const char *fmt_name)
{
    char dir[256];
    tmpdir_make("test_acq_synth", dir, sizeof dir);
    synth_params p = base_params(11, fmt);
    p.noise_resp_ms = 2e-5;
    p.jitter_s = 15e-6;
    ema_error err;
    CHECK(synth_write_session(dir, &p, &err) == EMA_OK, "%s session written", fmt_name);
    run_t r;
    if (run_stage(dir, &r) == 0) {
        const acq_result *res = acq_stage_result(r.h);
        CHECK(res->npoint == 8 && res->nexcluded == 0 && r.nnote == 0,
              "%s: 8 measured points (the claw row has no records), no notes", fmt_name);
        int all = 1;
        for (int i = 0; i < res->npoint; i++)
            all &= res->point[i].naccepted == 3 && res->point[i].tau_s == 0;
        CHECK(all, "%s: every repeat accepted, rectangular window", fmt_name);
        check_accuracy(fmt_name, res, &p);
        char what[64];
        snprintf(what, sizeof what, "%s", fmt_name);
        CHECK(res->nline == 1281 && fabs(res->df_hz - 0.78125) < 1e-12,
              "%s: 1281 lines at 0.78125 Hz up to 1 kHz (the default band)", what);
    }
    run_free(&r);
    tmpdir_remove(dir);
}

/* No noise: H1 equals the closed form to the precision of the records,
 * with jitter and a decoder delay planted -- the j w step and the delay
 * compensation are exact (a time-domain difference would be 1 % off at
 * 1 kHz). */
static void test_exact(void)
{
    char dir[256];
    tmpdir_make("test_acq_exact", dir, sizeof dir);
    synth_params p = base_params(5, SYNTH_WAV_DOUBLE);
    p.npoint = 2;
    p.noise_ref_ms2 = 0;
    p.noise_resp_ms = 0;
    p.amp_spread = 0.1;
    p.jitter_s = 30e-6;
    p.delay_us = 25;
    ema_error err;
    CHECK(synth_write_session(dir, &p, &err) == EMA_OK, "noise-free session written");
    run_t r;
    if (run_stage_band(dir, &r, 2000) == 0) {
        const acq_result *res = acq_stage_result(r.h);
        CHECK(res->nline == 2561, "--band-hi 2000: 2561 lines");
        double f[4096], e = 0, e_nodelay = 0;
        double complex T[4096];
        for (int k = 0; k < res->nline; k++)
            f[k] = (double)k * res->df_hz;
        for (int ip = 0; ip < res->npoint; ip++) {
            synth_2dof_tf((void *)&chain, (int)ip, f, res->nline, T);
            for (int k = 13; k < res->nline; k++) {
                const acq_point_result *pr = &res->point[ip];
                if (!pr->valid[k])
                    continue;
                e = fmax(e, cabs(pr->h1[k] - T[k]) / cabs(T[k]));
                /* what the delay would leave uncorrected */
                double complex un = pr->h1[k] * cexp(-I * 2 * M_PI * f[k] * 25e-6);
                e_nodelay = fmax(e_nodelay, cabs(un - T[k]) / cabs(T[k]));
            }
        }
        CHECK(e < 1e-9, "noise-free: |H1 - T|/|T| = %.2g over 10 Hz..2 kHz (float64 records)", e);
        CHECK(e_nodelay > 0.1, "the 25 us delay matters (%.2g without compensation)", e_nodelay);
        double ce = 0;
        for (int k = 13; k < res->nline; k++)
            if (res->point[0].valid[k])
                ce = fmax(ce, fabs(res->point[0].coh[k] - 1));
        CHECK(ce < 1e-12, "noise-free: coherence 1 (max dev %.2g)", ce);
    }
    run_free(&r);
    tmpdir_remove(dir);
}

/* The detector: planted dropout and moved repeat found, clean ones kept. */
static void test_detector(void)
{
    for (uint64_t seed = 21; seed < 25; seed++) {
        char dir[256];
        tmpdir_make("test_acq_det", dir, sizeof dir);
        synth_params p = base_params(seed, SYNTH_FLAC24);
        synth_artefact art[2] = {{2, 1 + (int)(seed % 3), SYNTH_DROPOUT, 0},
                                 {5, 3 - (int)(seed % 3), SYNTH_MOVED, 0}};
        p.artefact = art;
        p.nartefact = 2;
        ema_error err;
        synth_write_session(dir, &p, &err);
        run_t r;
        if (run_stage(dir, &r) == 0) {
            const acq_result *res = acq_stage_result(r.h);
            const acq_repeat_state *d = &res->point[2].repeat[art[0].repeat - 1];
            const acq_repeat_state *m = &res->point[5].repeat[art[1].repeat - 1];
            CHECK(d->reason == ACQ_DROPOUT, "seed %llu: dropout in A3 repeat %d found (%s, %.3g)",
                  (unsigned long long)seed, art[0].repeat, acq_reason_name(d->reason),
                  d->dropout_ratio);
            CHECK(m->reason == ACQ_MOVED, "seed %llu: moved B1 repeat %d found (%s, d %.3g)",
                  (unsigned long long)seed, art[1].repeat, acq_reason_name(m->reason),
                  m->moved_distance);
            int others = 0;
            for (int i = 0; i < res->npoint; i++)
                for (int k = 0; k < 3; k++)
                    others += res->point[i].repeat[k].reason != ACQ_OK;
            CHECK(others == 2 && r.nnote == 2, "seed %llu: nothing else rejected (%d in all)",
                  (unsigned long long)seed, others);
        }
        run_free(&r);
        tmpdir_remove(dir);

        /* the same session without artefacts: no rejection at all */
        tmpdir_make("test_acq_clean", dir, sizeof dir);
        p.nartefact = 0;
        p.seed = seed + 100;
        synth_write_session(dir, &p, &err);
        if (run_stage(dir, &r) == 0) {
            const acq_result *res = acq_stage_result(r.h);
            int rej = 0;
            double dmax = 0, drmax = 0;
            for (int i = 0; i < res->npoint; i++)
                for (int k = 0; k < 3; k++) {
                    rej += res->point[i].repeat[k].reason != ACQ_OK;
                    dmax = fmax(dmax, res->point[i].repeat[k].moved_distance);
                    drmax = fmax(drmax, res->point[i].repeat[k].dropout_ratio);
                }
            CHECK(rej == 0, "clean seed %llu: no false rejection (max dropout ratio %.3g, max d "
                            "%.3g, floor %.3g)",
                  (unsigned long long)p.seed, drmax, dmax, res->moved_floor);
        }
        run_free(&r);
        tmpdir_remove(dir);
    }
}

/* frf.uff, coherence.uff and frf_repeats.uff read back to the numbers. */
static void test_roundtrip(void)
{
    char dir[256], out[300], path[400];
    tmpdir_make("test_acq_rt", dir, sizeof dir);
    synth_params p = base_params(3, SYNTH_FLAC24);
    p.npoint = 4;
    synth_artefact art = {1, 2, SYNTH_DROPOUT, 0};
    p.artefact = &art;
    p.nartefact = 1;
    ema_error err;
    synth_write_session(dir, &p, &err);
    snprintf(out, sizeof out, "%s/out", dir);
    run_t r;
    if (run_stage(dir, &r) != 0)
        return;
    CHECK(acq_stage_write(r.h, out, &err) == EMA_OK, "outputs written");
    const acq_result *res = acq_stage_result(r.h);
    uff_file *u = NULL;
    snprintf(path, sizeof path, "%s/frf.uff", out);
    CHECK(uff_read_file(path, &u, &err) == EMA_OK, "frf.uff reads back");
    if (u) {
        CHECK(uff_count(u) >= 2 && (uff_type(u, 0) == 2411 || uff_type(u, 0) == 15),
              "a node dataset comes first");
        const uff_nodes *nd = uff_get_nodes(u, 0);
        CHECK(nd && nd->nnode == 4 && nd->node[1].label == 2 &&
                  fabs(nd->node[1].x - pts[1].x_mm * 1e-3) < 1e-15,
              "nodes: 4, labelled by row, coordinates in metres");
        CHECK(uff_count_type(u, 58) == 4, "one dataset 58 per point");
        double e = 0;
        int hdr = 1;
        size_t ip = 0;
        for (long i = uff_next(u, 58, -1); i >= 0; i = uff_next(u, 58, i), ip++) {
            const uff_58 *d = uff_get_58(u, (size_t)i);
            const acq_point_result *pr = &res->point[ip];
            hdr &= d->func_type == 5 && d->rsp_node == pr->point->row && d->rsp_dir == 3 &&
                   d->ref_node == 0 && d->numerator.data_type == 12 &&
                   d->denominator.data_type == 12 && d->num_pts == (long)res->nline &&
                   d->abscissa_min == 0 && fabs(d->abscissa_inc - res->df_hz) < 1e-9 &&
                   !strncmp(d->id[0], pr->point->name, strlen(pr->point->name)) &&
                   d->id[0][strlen(pr->point->name)] == ' ';
            for (int k = 0; k < res->nline; k++)
                e = fmax(e, cabs(d->y[k] - pr->h1[k]) / (cabs(pr->h1[k]) + 1e-300));
        }
        CHECK(hdr, "frf.uff headers: type 5, rsp_node = row, +Z, ref 0, acceleration/acceleration");
        CHECK(e < 1e-11, "frf.uff values read back (rel. err %.2g)", e);
        uff_file_free(u);
    }
    snprintf(path, sizeof path, "%s/coherence.uff", out);
    u = NULL;
    CHECK(uff_read_file(path, &u, &err) == EMA_OK, "coherence.uff reads back");
    if (u) {
        long i = uff_next(u, 58, -1);
        const uff_58 *d = i >= 0 ? uff_get_58(u, (size_t)i) : NULL;
        double e = 0;
        for (int k = 0; d && k < res->nline; k++)
            e = fmax(e, fabs(creal(d->y[k]) - res->point[0].coh[k]));
        CHECK(d && d->func_type == 6 && e < 1e-11, "coherence.uff: type 6, values back");
        uff_file_free(u);
    }
    snprintf(path, sizeof path, "%s/frf_repeats.uff", out);
    u = NULL;
    CHECK(uff_read_file(path, &u, &err) == EMA_OK, "frf_repeats.uff reads back");
    if (u) {
        CHECK(uff_count_type(u, 58) == 4 * 3 - 1, "one dataset per accepted repeat (11)");
        int ok = 1;
        for (long i = uff_next(u, 58, -1); i >= 0; i = uff_next(u, 58, i)) {
            const uff_58 *d = uff_get_58(u, (size_t)i);
            char want[32];
            snprintf(want, sizeof want, "repeat %d", d->func_id);
            ok &= !strcmp(d->id[1], want) && d->func_id >= 1 && d->func_id <= 3;
            ok &= !(d->rsp_node == 2 && d->func_id == 2); /* the dropout is not there */
            const acq_point_result *pr = &res->point[d->rsp_node - 1];
            for (int k = 0; k < res->nline; k++)
                ok &= cabs(d->y[k] - pr->hrep[(size_t)(d->func_id - 1) * res->nline + k]) <=
                      1e-11 * (cabs(d->y[k]) + 1e-300);
        }
        CHECK(ok, "frf_repeats.uff: function id = repeat, ID line 2 'repeat N', values back");
        uff_file_free(u);
    }
    char *js = NULL;
    snprintf(path, sizeof path, "%s/acquire.json", out);
    js = tmpdir_slurp(path);
    CHECK(js && strstr(js, "\"dropout\"") && strstr(js, "\"masked_ranges\""),
          "acquire.json records the dropout and the masked lines");
    free(js);
    run_free(&r);
    tmpdir_remove(dir);
}

/* A lightly damped system still ringing at the record's end: the decay
 * check fails and an exponential window ending at 1 % is used, with tau
 * stored. */
static void test_exp_window(void)
{
    char dir[256];
    tmpdir_make("test_acq_exp", dir, sizeof dir);
    synth_2dof light = chain;
    light.c1 = light.c2 = 0.002;
    synth_params p = base_params(9, SYNTH_FLAC24);
    p.npoint = 2;
    p.tf_user = &light;
    p.max_tail = 1; /* let synth write it */
    ema_error err;
    CHECK(synth_write_session(dir, &p, &err) == EMA_OK, "ringing session written");
    run_t r;
    if (run_stage(dir, &r) == 0) {
        const acq_result *res = acq_stage_result(r.h);
        const acq_point_result *pr = &res->point[0];
        /* the pulse peaks at about t0 + Tp/2; tau = (T - t_pulse) / ln(100) */
        double t_pulse = p.pulse_t0_s + p.pulse_s / 2;
        double tau = ((double)res->nframes / res->fs_hz - t_pulse) / log(100.0);
        CHECK(pr->decay_ratio > 0.01, "decay check fails (tail/peak %.3g)", pr->decay_ratio);
        CHECK(fabs(pr->tau_s - tau) < 2e-4, "exponential window, tau %.4f s (expected %.4f)",
              pr->tau_s, tau);
        CHECK(res->point[1].tau_s > 0, "second point windowed too");
        char out[300], path[400];
        snprintf(out, sizeof out, "%s/out", dir);
        acq_stage_write(r.h, out, &err);
        snprintf(path, sizeof path, "%s/acquire.json", out);
        char *js = tmpdir_slurp(path);
        CHECK(js && strstr(js, "\"exponential\"") && strstr(js, "\"tau_s\""),
              "acquire.json stores the window and tau");
        free(js);
    }
    run_free(&r);
    tmpdir_remove(dir);
}

static void test_synth_refuses(void)
{
    char dir[256];
    tmpdir_make("test_acq_ref", dir, sizeof dir);
    synth_params p = base_params(1, SYNTH_FLAC24);
    synth_artefact art = {0, 1, SYNTH_NAN, 0};
    p.artefact = &art;
    p.nartefact = 1;
    ema_error err;
    CHECK(synth_write_session(dir, &p, &err) == EMA_EARG, "synth refuses NaN in FLAC: %s",
          err.message);
    tmpdir_remove(dir);
}

int main(void)
{
    th_seed("test_acq_synth", 0);
    test_accuracy(SYNTH_FLAC24, "FLAC 24-bit");
    test_accuracy(SYNTH_WAV_FLOAT, "WAV float32");
    test_exact();
    test_detector();
    test_roundtrip();
    test_exp_window();
    test_synth_refuses();
    return th_done();
}
