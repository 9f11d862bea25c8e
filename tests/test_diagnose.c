/* test_diagnose.c - the diagnosis finds a hidden effect: sessions written
 * by synth/effects.h from a truth richer than every fitted model, with each
 * cause (and none) at a magnitude drawn from the seed, go through the whole
 * pipeline as a user runs it ($EMA_BIN run DIR -o OUT, a subprocess), and
 * diagnosis.json must name the cause, and the adopted extension must
 * explain the data to near the repeat noise.  The
 * pipeline sees only the session folder: the cause is in no file name,
 * manifest or metadata (checked here too).
 *
 * The sweep over more seeds and shrunken effect ranges is
 * tests/long_diagnose_sweep.c (make check-long). */
#define _XOPEN_SOURCE 700
#include <jansson.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "diag.h"
#include "effects.h"
#include "harness.h"
#include "lib/hidden_run.h"
#include "lib/tmpdir.h"

/* The adopted extension must explain the data, not only beat the baseline:
 * diag_decide already guarantees a positive gain whenever it names a cause
 * (the extension removes at least min_gain, 0.2, of the baseline's held-out
 * excess error), so the check here is what it does not promise, that the
 * extension removes at least this share.  The sessions of make check show
 * 0.6-1.0 (docs/diagnosis.md). */
#define EXPLAINED_MIN 0.5

/* One hidden-effect session through the pipeline, with its checks. */
static void one(fx_cause cause, uint64_t seed, const char *tmp)
{
    hidden_outcome r = hidden_run(th_ema_bin(), cause, seed, 1.0, tmp);
    const char *name = fx_cause_name(cause);
    if (!r.written) {
        CHECK(0, "write session %s seed %llu: %s", name, (unsigned long long)seed, r.message);
        return;
    }
    CHECK(!r.leaks, "session of seed %llu names no cause", (unsigned long long)seed);
    printf("# %-28s seed %llu magnitude %.3f (%s): diagnosed %s, gain %.3f, explains %.2f of "
           "the excess\n",
           name, (unsigned long long)seed, r.truth.magnitude, r.truth.description,
           r.ok ? r.cause : "(pipeline failed)", r.gain, r.explained);
    CHECK(r.ok, "pipeline ran on %s seed %llu", name, (unsigned long long)seed);
    CHECK(r.ok && !strcmp(r.cause, name),
          "hidden %s (seed %llu, %s) diagnosed as %s (replay: ema synth --cause %s --seed %llu)",
          name, (unsigned long long)seed, r.truth.description, r.cause, name,
          (unsigned long long)seed);
    if (cause != FX_NONE)
        CHECK(r.ok && r.explained >= EXPLAINED_MIN,
              "the %s extension explains %.2f >= %.2f of the excess error at seed %llu", name,
              r.explained, EXPLAINED_MIN, (unsigned long long)seed);
}

/* The value of a named parameter of m, NAN when m lacks it. */
static double pval(const mdl_model *m, const char *name)
{
    int i = mdl_param_find(m, name);
    return i >= 0 ? mdl_param_get(m, i) : NAN;
}

/* The truth is richer than every candidate in substance, not in a count:
 * each of the five extensions a candidate may add is switched on in the
 * truth with a value away from its neutral one (pedicel and knee joints
 * present with a finite stiffness, left and right legs different, part of
 * the damping fractional, a plate gradient), so every candidate, which adds
 * only one of them, lacks four that are active. */
static void test_truth_is_richer(void)
{
    ema_error err;
    fx_params p;
    fx_default_params(&p);
    for (int c = 0; c < FX_NCAUSES; c++) {
        p.cause = (fx_cause)c;
        fx_truth t;
        mdl_model *m = fx_truth_model(&p, &t, &err);
        CHECK(m != NULL, "truth model for %s", fx_cause_name((fx_cause)c));
        if (!m)
            continue;
        int active[5];
        active[0] = pval(m, "k_ped") > 0 && isfinite(pval(m, "k_ped"));
        double lr = 0;
        for (int leg = 0; leg < MDL_NLEG / 2; leg++) {
            char l[32], r[32];
            snprintf(l, sizeof l, "k_leg_%s", mdl_leg_names[leg]);
            snprintf(r, sizeof r, "k_leg_r%s", mdl_leg_names[leg] + 1);
            double d = fabs(pval(m, r) / pval(m, l) - 1);
            lr = d > lr ? d : lr;
        }
        active[1] = lr > 1e-3;
        active[2] = mdl_is_frequency_dependent(m) && pval(m, "cf_leg_lf1") > 0;
        active[3] = pval(m, "k_knee_lf1") > 0 && isfinite(pval(m, "k_knee_lf1"));
        active[4] = hypot(pval(m, "g_x"), pval(m, "g_y")) > 0;
        CHECK(active[0] && active[1] && active[2] && active[3] && active[4],
              "the %s truth has every extension active (pedicel %d, left/right %.3f, "
              "fractional %d, knees %d, gradient %d)",
              fx_cause_name((fx_cause)c), active[0], lr, active[2], active[3], active[4]);
        for (int k = 0; k < DIAG_NCANDIDATES; k++) {
            mdl_spider_options o;
            diag_candidate_options((diag_candidate)k, &o);
            int lacks = (!o.body_split && active[0]) + (!o.asymmetric && active[1]) +
                        (o.law != MDL_LAW_FRACTIONAL && active[2]) +
                        (o.leg_segments < 2 && active[3]) + (!o.base_gradient && active[4]);
            CHECK(lacks >= 4, "candidate %d lacks %d of the truth's active extensions", k, lacks);
        }
        mdl_free(m);
    }
    p.cause = (fx_cause)FX_NCAUSES;
    fx_truth t;
    CHECK(fx_truth_model(&p, &t, &err) == NULL && err.code == EMA_EARG, "an unknown cause is refused");
    CHECK(fx_cause_from_name("leg-flexibility") == FX_LEG_FLEXIBILITY &&
              fx_cause_from_name("bogus") == -1,
          "cause names round trip");
}

int main(void)
{
    th_seed("test_diagnose", 1);
    test_truth_is_richer();
    char tmp[] = "/tmp/ema_test_diagnose_XXXXXX";
    if (!mkdtemp(tmp)) {
        CHECK(0, "temporary folder");
        return th_done();
    }
    /* every cause and none, two seeds each */
    static const uint64_t seeds[2] = {11, 12};
    for (int k = 0; k < 2; k++)
        for (int c = 0; c < FX_NCAUSES; c++)
            one((fx_cause)c, seeds[k], tmp);
    /* none at seed 3: the diagnosis' baseline refit stays in a poor basin
     * (6.6 x the noise) that the asymmetric candidate escapes, which used to
     * credit bilateral-asymmetry; refitting the baseline from the candidate
     * (diag.c) gives 1.3 x and none */
    one(FX_NONE, 3, tmp);
    tmpdir_remove(tmp);
    return th_done();
}
