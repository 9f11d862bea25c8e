/* test_fit_calib.c - the calibration problem on the lumped spider model:
 * recovery of a hidden parameter set, the mass constraint, pairing with
 * missing modes, identifiability at the optimum, bad data refused.
 *
 * Here the data come from the fitted structure itself on purpose: this
 * tests the optimiser and the residual vector, not the diagnosis (the
 * diagnosis tests use a richer truth, see test_diagnose.c). */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <stdlib.h>

#include "fit_calib.h"
#include "harness.h"
#include "model.h"

/* GP-001's measured points, mm (sample_data/GP-001/points.csv). */
static const struct {
    const char *name, *part;
    double x, y;
} layout[50] = {
    {"A1", "leg", -21.18, -28.40}, {"A2", "leg", -17.90, -23.72}, {"A3", "leg", -14.26, -18.52},
    {"A4", "leg", -10.62, -13.32}, {"A5", "leg", -6.98, -8.12},   {"B1", "leg", -28.50, -8.00},
    {"B2", "leg", -24.00, -6.20},  {"B3", "leg", -19.00, -4.20},  {"B4", "leg", -14.00, -2.20},
    {"B5", "leg", -9.00, -0.20},   {"C1", "leg", -30.28, 18.00},  {"C2", "leg", -25.38, 16.20},
    {"C3", "leg", -19.94, 14.20},  {"C4", "leg", -14.50, 12.20},  {"C5", "leg", -9.06, 10.20},
    {"D1", "leg", -19.35, 37.35},  {"D2", "leg", -16.38, 32.58},  {"D3", "leg", -13.08, 27.28},
    {"D4", "leg", -9.78, 21.98},   {"D5", "leg", -6.48, 16.68},   {"E1", "leg", 19.35, 37.35},
    {"E2", "leg", 16.38, 32.58},   {"E3", "leg", 13.08, 27.28},   {"E4", "leg", 9.78, 21.98},
    {"E5", "leg", 6.48, 16.68},    {"F1", "leg", 30.28, 18.00},   {"F2", "leg", 25.38, 16.20},
    {"F3", "leg", 19.94, 14.20},   {"F4", "leg", 14.50, 12.20},   {"F5", "leg", 9.06, 10.20},
    {"G1", "leg", 28.50, -8.00},   {"G2", "leg", 24.00, -6.20},   {"G3", "leg", 19.00, -4.20},
    {"G4", "leg", 14.00, -2.20},   {"G5", "leg", 9.00, -0.20},    {"H1", "leg", 21.18, -28.40},
    {"H2", "leg", 17.90, -23.72},  {"H3", "leg", 14.26, -18.52},  {"H4", "leg", 10.62, -13.32},
    {"H5", "leg", 6.98, -8.12},    {"K0", "cephalothorax", 0, 8}, {"K1", "cephalothorax", 0, 3},
    {"K2", "cephalothorax", 0, 13.5}, {"K3", "cephalothorax", -4.5, 8},
    {"K4", "cephalothorax", 4.5, 8},  {"L0", "abdomen", 0, -8},   {"L1", "abdomen", 0, -15},
    {"L2", "abdomen", 0, -2},      {"L3", "abdomen", -5, -8},     {"L4", "abdomen", 5, -8},
};

enum { NP = 50, NF = 91, MAXM = 40 };

static mdl_point pts[NP];
static double freq[NF];
static double complex Htrue[NP * NF];
static double coh[NP * NF];
static double fe[MAXM], ze[MAXM];
static double complex shape[MAXM * NP];

static int progress_lines;
static void progress(const char *line, void *user)
{
    (void)user;
    progress_lines++;
    if (getenv("EMA_TEST_VERBOSE"))
        printf("# %s\n", line);
}

/* Index of the mirror image (x -> -x) of point o. */
static int mirror(int o)
{
    for (int i = 0; i < NP; i++)
        if (fabs(layout[i].x + layout[o].x) < 1e-9 && fabs(layout[i].y - layout[o].y) < 1e-9)
            return i;
    return o;
}

/* The truth's modes in 20..200 Hz and its FRFs at the lines. */
static int make_data(mdl_model *truth, ema_error *err)
{
    mdl_set_points(truth, NP, pts, err);
    mdl_mode modes[MAXM];
    static double complex sp[MAXM * NP];
    int nm = 0;
    if (mdl_modes(truth, &nm, modes, NULL, sp, err) != EMA_OK)
        return -1;
    int n = 0;
    for (int j = 0; j < nm; j++) {
        /* only modes the equal input excites show up in a modal test: on
         * a symmetric spider, the left-right symmetric ones */
        double s = 0, a = 0;
        for (int o = 0; o < NP; o++) {
            s += cabs(sp[j * NP + o]);
            a += cabs(sp[j * NP + o] - sp[j * NP + mirror(o)]);
        }
        if (modes[j].f_hz < 20 || modes[j].f_hz > 200 || a > 1e-6 * s)
            continue;
        fe[n] = modes[j].f_hz;
        ze[n] = modes[j].zeta;
        memcpy(shape + n * NP, sp + j * NP, sizeof(double complex) * NP);
        n++;
    }
    mdl_input in;
    mdl_input_default(&in);
    if (mdl_transmissibility(truth, &in, NF, freq, NULL, Htrue, err) != EMA_OK)
        return -1;
    return n;
}

int main(void)
{
    uint64_t rng = th_seed("test_fit_calib", 7);
    ema_error err;
    for (int i = 0; i < NP; i++) {
        snprintf(pts[i].name, sizeof pts[i].name, "%s", layout[i].name);
        snprintf(pts[i].part, sizeof pts[i].part, "%s", layout[i].part);
        pts[i].x_m = layout[i].x * 1e-3;
        pts[i].y_m = layout[i].y * 1e-3;
    }
    for (int k = 0; k < NF; k++)
        freq[k] = 20 + 2.0 * k;
    for (int i = 0; i < NP * NF; i++)
        coh[i] = 0.95;

    mdl_spider_params sp;
    mdl_spider_options so;
    mdl_spider_default_params(&sp);
    mdl_spider_default_options(&so);
    mdl_model *truth = NULL;
    mdl_spider_create(&sp, &so, &truth, &err);
    mdl_model *m = NULL;
    mdl_spider_create(&sp, &so, &m, &err);
    CHECK(truth && m, "baseline models built");
    if (!truth || !m)
        return th_done();
    /* hidden values: every log-scale parameter moved by up to +-25 % */
    int npar = mdl_nparam(truth);
    for (int j = 0; j < npar; j++) {
        const mdl_param *pi = mdl_param_info(truth, j);
        if (pi->log_scale)
            mdl_param_set(truth, j, pi->value * exp(0.22 * (2 * th_rand_uniform(&rng) - 1)),
                          NULL);
    }
    int nmode = make_data(truth, &err);
    CHECK(nmode >= 3, "the truth has %d excited modes in 20-200 Hz", nmode);
    for (int i = 0; i < nmode; i++)
        printf("# truth mode %d: %.2f Hz, zeta %.3f\n", i + 1, fe[i], ze[i]);

    fit_data d = {.npoint = NP,
                  .points = pts,
                  .nmode = nmode,
                  .f_hz = fe,
                  .zeta = ze,
                  .shape = shape,
                  .nfreq = NF,
                  .freq_hz = freq,
                  .H = Htrue,
                  .coh = coh,
                  .mass_kg = mdl_total_mass(truth)};
    fit_calib_params cp = fit_calib_default_params();
    cp.lsq.n_starts = 4;
    cp.lsq.progress = progress;
    fit_calib *c = NULL;
    fit_calib_create(m, &d, &cp, &c, &err);
    CHECK(c != NULL, "calibration created");
    const fit_calib_result *res = NULL;
    ema_status st = c ? fit_calib_run(c, &res, &err) : EMA_EARG;
    CHECK(st == EMA_OK, "calibration runs (%s)", st ? err.message : "ok");
    if (st == EMA_OK) {
        printf("# cost %.3g (freq %.3g damp %.3g shape %.3g frf %.3g mass %.3g), %d free, %d "
               "held, %ld evaluations\n",
               res->cost, res->cost_freq, res->cost_damp, res->cost_shape, res->cost_frf,
               res->cost_mass, res->nfree, res->nfixed_insensitive, res->lsq.n_evals);
        CHECK(progress_lines > 0, "progress reported (%d lines)", progress_lines);
        /* 22 parameters from +-25 %: the best start ends near the truth (the
         * cost scale is 1 per residual at the noise level assumed) */
        CHECK(res->cost < 1.0, "noise-free data are fitted to a small cost (%.3g)", res->cost);
        for (int i = 0; i < nmode; i++) {
            const fit_pair_result *pr = &res->pair[i];
            CHECK(pr->accepted && fabs(pr->f_err_rel) < 2e-3 && fabs(pr->zeta_err_rel) < 3e-2 &&
                      pr->mac > 0.995,
                  "mode %d: df %.2e, dzeta %.2e, MAC %.5f", i + 1, pr->f_err_rel,
                  pr->zeta_err_rel, pr->mac);
        }
        CHECK(fabs(res->mass_model_kg / d.mass_kg - 1) < 0.01,
              "total mass held to the weighed mass (%.4g vs %.4g g)", res->mass_model_kg * 1e3,
              d.mass_kg * 1e3);
        CHECK(res->frf_err < 1e-3, "FRF error at the optimum %.3g", res->frf_err);
        CHECK(res->nfixed_insensitive >= 1,
              "roll inertia held: equal input on a symmetric model does not excite roll (%d)",
              res->nfixed_insensitive);
        int roll = mdl_param_find(m, "i_roll"), roll_free = 0;
        for (int j = 0; j < res->nfree; j++)
            roll_free |= res->free_index[j] == roll;
        CHECK(roll >= 0 && !roll_free, "i_roll is not among the fitted parameters");
        CHECK(res->ident_status == EMA_OK || strstr(res->ident_message, "singular"),
              "identifiability computed or a named singular direction (%s)",
              res->ident_message);
        /* held-out style evaluation against the data itself */
        double e_pt[NP], etot;
        CHECK(fit_calib_frf_error(c, Htrue, coh, NULL, e_pt, NULL, &etot, &err) == EMA_OK &&
                  fabs(etot - res->frf_err) < 1e-12,
              "fit_calib_frf_error agrees with the result (%.3g)", etot);
    }
    fit_calib_free(c);

    /* a mode the model cannot produce is reported unpaired, not forced */
    fe[nmode] = 190.0;
    ze[nmode] = 0.05;
    for (int o = 0; o < NP; o++)
        shape[nmode * NP + o] = (o % 2 ? 1.0 : -1.0) * (1 + o);
    mdl_model *m2 = NULL;
    mdl_spider_create(&sp, &so, &m2, &err);
    d.nmode = nmode + 1;
    fit_calib_create(m2, &d, &cp, &c, &err);
    fit_pair_result pr[MAXM];
    CHECK(c && fit_calib_compare_modes(c, pr, &err) == EMA_OK && !pr[nmode].accepted,
          "a foreign shape at 190 Hz is not accepted (MAC %.3f)", pr[nmode].mac);
    fit_calib_free(c);

    /* bad inputs */
    double zbad = ze[0];
    ze[0] = 0;
    CHECK(fit_calib_create(m2, &d, &cp, &c, &err) == EMA_ERANGE && !c && err.code == EMA_ERANGE,
          "a zero damping ratio is refused: %s", err.message);
    ze[0] = zbad;
    d.nmode = FIT_MAX_MODES + 1;
    CHECK(fit_calib_create(m2, &d, &cp, &c, &err) == EMA_EARG && !c && err.code == EMA_EARG,
          "too many modes refused");
    d.nmode = nmode;
    strcpy(pts[3].part, "claw");
    CHECK(fit_calib_create(m2, &d, &cp, &c, &err) != EMA_OK && !c, "a claw row among the points is refused: %s",
          err.message);
    mdl_free(m2);
    mdl_free(m);
    mdl_free(truth);
    return th_done();
}
