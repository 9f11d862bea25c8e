/* test_idf_beam.c - identification of FRFs it did not make: a lightly
 * damped free-free beam (tests/lib/beam_gen.c, the continuous beam's modal
 * sum with its rigid modes and the bending modes far above the band), one
 * response and three roving-hammer references, accelerance, 1 Hz lines from
 * 0 Hz, no repeats, written to UFF 58 and given to `ema identify --band`.
 * It must report exactly the bending modes in the band: no pole split in
 * two within the line spacing, no extra pole, no background pole at a
 * damping ratio of about 0, with and without measurement noise.  The
 * thresholds were fixed before the first run of the held-out seeds. */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "atomic_file.h"
#include "ema_mac.h"
#include "harness.h"
#include "identify.h"
#include "lib/beam_gen.h"
#include "lib/tmpdir.h"
#include "uff.h"

#define NF 1001
#define F_LO 10.0
#define F_HI 1000.0

static ema_status write_frf(const char *path, const beam_spec *s, const double complex *H,
                            ema_error *err)
{
    ema_atomic_file af;
    ema_status st = ema_atomic_open(&af, path, err);
    for (int i = 0; i < s->nref && !st; i++) {
        uff_58 r;
        uff_58_init(&r);
        snprintf(r.id[0], sizeof r.id[0], "R1 accelerance");
        r.func_type = UFF_FUNC_FRF;
        r.rsp_node = 1, r.rsp_dir = 3, r.ref_node = 11 + i, r.ref_dir = 3;
        r.num_pts = s->nf, r.abscissa_min = 0.0, r.abscissa_inc = s->df_hz;
        r.y = (double complex *)H + (size_t)i * s->nf;
        st = uff_write_58(af.fp, path, &r, err);
    }
    if (st) {
        if (af.fp)
            ema_atomic_abort(&af);
        return st;
    }
    return ema_atomic_commit(&af, err);
}

/* A beam whose bending modes 1..6 lie in the band and 7.. above it. */
static beam_spec beam_of(uint64_t seed, double noise)
{
    beam_spec s = {.f1_hz = 45.0, .x_resp = 0.0, .nref = 3, .x_ref = {0.17, 0.41, 0.62},
                   .mass_kg = 2.0, .df_hz = 1.0, .nf = NF, .noise = noise, .seed = seed};
    uint64_t r = seed * 2654435761u + 7;
    for (int n = 0; n < BEAM_NFLEX; n++) {
        /* 0.01 % .. 0.1 %, log-uniform */
        r = r * 6364136223846793005ULL + 1442695040888963407ULL;
        double u = (double)(r >> 11) / 9007199254740992.0;
        s.zeta[n] = 1e-4 * pow(10.0, u);
    }
    return s;
}

static int nband(const beam_spec *s)
{
    int n = 0;
    for (int k = 0; k < BEAM_NFLEX; k++)
        n += beam_freq_hz(s, k) >= F_LO && beam_freq_hz(s, k) <= F_HI;
    return n;
}

static void run_case(uint64_t seed, double noise, double drift)
{
    char dir[256], path[512], cmd[1024], errtext[512];
    if (tmpdir_make("ema_beam", dir, sizeof dir)) {
        CHECK(0, "scratch folder");
        return;
    }
    beam_spec s = beam_of(seed, noise);
    s.drift = drift;
    double complex *H = malloc((size_t)s.nref * s.nf * sizeof *H);
    ema_error err;
    beam_frf(&s, H);
    snprintf(path, sizeof path, "%s/frf.uff", dir);
    ema_status st = write_frf(path, &s, H, &err);
    free(H);
    snprintf(cmd, sizeof cmd, "%s identify %s --band %g,%g --quiet", th_ema_bin(), dir, F_LO, F_HI);
    snprintf(path, sizeof path, "%s/err.txt", dir);
    int rc = st ? -1 : tmpdir_run(cmd, path, errtext, sizeof errtext);
    CHECK(rc == 0, "seed %llu noise %g: ema identify --band %g,%g on the beam exits 0 (%s)",
          (unsigned long long)seed, noise, F_LO, F_HI, errtext);
    idf_modes_file *m = NULL;
    snprintf(path, sizeof path, "%s/modes.json", dir);
    st = rc == 0 ? idf_modes_read(path, &m, &err) : EMA_EIO;
    CHECK(st == EMA_OK, "seed %llu: modes.json read back", (unsigned long long)seed);
    if (st == EMA_OK) {
        const idf_result *res = &m->res;
        int want = nband(&s), matched = 0, split = 0, flat_bg = 0;
        double worst = 0.0;
        for (int k = 0; k < want; k++) {
            double ft = beam_freq_hz(&s, k);
            int hits = 0;
            for (int q = 0; q < res->nmode; q++)
                if (fabs(res->modes[q].freq_hz - ft) < 0.1 + 3e-4 * ft)
                    hits++, worst = fmax(worst, fabs(res->modes[q].freq_hz / ft - 1.0));
            matched += hits == 1;
        }
        for (int q = 0; q + 1 < res->nmode; q++)
            split += res->modes[q + 1].freq_hz - res->modes[q].freq_hz < s.df_hz;
        for (int b = 0; b < res->nbg; b++)
            flat_bg += res->bg[b].zeta < 0.01;
        CHECK(res->nmode == want && matched == want,
              "seed %llu noise %g drift %g: exactly the %d bending modes in the band (%d modes, "
              "%d matched once, worst f %.2g %%)", (unsigned long long)seed, noise, drift, want,
              res->nmode, matched, 100 * worst);
        CHECK(split == 0 && flat_bg == 0,
              "seed %llu: no two modes within the line spacing (%d), no background pole at "
              "zeta < 0.01 (%d of %d)", (unsigned long long)seed, split, flat_bg, res->nbg);
        CHECK(res->refinement.done && !res->refinement.noise_known &&
                  res->refinement.noise_estimated && res->refinement.chi2_dof > 0.0,
              "seed %llu: without repeats the noise is estimated from the lines (chi2/dof %.3g)",
              (unsigned long long)seed, res->refinement.chi2_dof);
        if (res->nmode != want || matched != want || split || flat_bg) {
            for (int q = 0; q < res->nmode; q++)
                printf("#   mode %d  %9.4f Hz  zeta %.3e\n", q + 1, res->modes[q].freq_hz,
                       res->modes[q].zeta);
            for (int b = 0; b < res->nbg; b++)
                printf("#   background  %9.4f Hz  zeta %.3e\n", res->bg[b].freq_hz,
                       res->bg[b].zeta);
            for (int k = 0; k < want; k++)
                printf("#   true  %9.4f Hz  zeta %.3e\n", beam_freq_hz(&s, k), s.zeta[k]);
        }
    }
    idf_modes_free(m);
    tmpdir_remove(dir);
}

int main(void)
{
    uint64_t seed = th_seed("test_idf_beam", 25);
    /* noise-free, and noisy with the references drifting apart (the cases
     * the thresholds were set on) */
    run_case(seed, 0.0, 0.0);
    run_case(seed, 1e-3, 1e-4);
    run_case(seed + 1, 1e-2, 2e-4);
    run_case(seed + 2, 3e-3, 5e-5);
    /* held out: run once after the thresholds above were fixed */
    run_case(seed + 3, 1e-3, 0.0);
    run_case(seed + 4, 3e-3, 1.5e-4);
    return th_done();
}
