/* test_diagnose_rule.c - the diagnosis decision rule on held-out errors,
 * and the candidate list against the output contract's words. */
#include <string.h>

#include "diag.h"
#include "harness.h"

int main(void)
{
    uint64_t rng = th_seed("test_diagnose_rule", 3);
    diag_params p = diag_default_params();
    const char *why;
    int best;
    int ok[5] = {1, 1, 1, 1, 1};
    double F = 0.01;
    double E[5], z[5];
    for (int c = 0; c < 5; c++)
        E[c] = 1.0 * F, z[c] = 0;

    CHECK(diag_decide(&p, 1.0 * F, F, 5, ok, E, z, &best, &why) == DIAG_NONE,
          "baseline at the noise floor, nothing helps: none (%s)", why);
    E[2] = 2 * F, z[2] = 10;
    for (int c = 0; c < 5; c++)
        if (c != 2)
            E[c] = 9.5 * F, z[c] = 1;
    CHECK(diag_decide(&p, 10 * F, F, 5, ok, E, z, &best, &why) == 2 && best == 2,
          "a candidate removing 89 %% of a large excess, z 10: it wins");
    z[2] = 1.0;
    CHECK(diag_decide(&p, 10 * F, F, 5, ok, E, z, &best, &why) == DIAG_UNEXPLAINED,
          "the same gain but not significant across points: unexplained");
    z[2] = 10, E[2] = 9.2 * F;
    CHECK(diag_decide(&p, 10 * F, F, 5, ok, E, z, &best, &why) == DIAG_UNEXPLAINED,
          "a significant but small (9 %%) gain on a large excess: unexplained");
    for (int c = 0; c < 5; c++)
        E[c] = 1.3 * F, z[c] = 0;
    E[4] = 1.0 * F, z[4] = 20;
    CHECK(diag_decide(&p, 1.3 * F, F, 5, ok, E, z, &best, &why) == DIAG_NONE && best == 4,
          "all of a tiny excess removed, but less than half the noise: none");
    E[1] = 0.1 * F, z[1] = 50, ok[1] = 0;
    E[3] = 3 * F, z[3] = 8;
    for (int c = 0; c < 5; c++)
        if (c != 1 && c != 3)
            E[c] = 9.9 * F, z[c] = 0;
    CHECK(diag_decide(&p, 10 * F, F, 5, ok, E, z, &best, &why) == 3 && best == 3,
          "a failed candidate is ignored, however low its number");
    ok[1] = 1;
    CHECK(diag_decide(&p, 10 * F, F, 0, ok, E, z, &best, &why) == DIAG_UNEXPLAINED && best == -1,
          "no candidate at all on a failing baseline: unexplained");

    /* property: a named cause is always the lowest held-out error among the
     * candidates that ran, and never worse than the baseline */
    int prop = 1;
    for (int trial = 0; trial < 500; trial++) {
        double Eb = F * (0.5 + 20 * th_rand_uniform(&rng));
        for (int c = 0; c < 5; c++) {
            ok[c] = th_rand_uniform(&rng) > 0.1;
            E[c] = Eb * (0.05 + 1.2 * th_rand_uniform(&rng));
            z[c] = 10 * th_rand_normal(&rng);
        }
        int v = diag_decide(&p, Eb, F, 5, ok, E, z, &best, &why);
        if (v >= 0) {
            for (int c = 0; c < 5; c++)
                prop &= !ok[c] || E[c] >= E[v];
            prop &= ok[v] && E[v] < Eb && z[v] >= p.z_min;
        } else if (v == DIAG_NONE) {
            prop &= Eb - F <= p.tau_none * F;
        }
    }
    CHECK(prop, "500 random cases: a named cause is the best running candidate and beats the "
                "baseline significantly; none only within tau_none of the noise");

    static const char *const words[DIAG_NCANDIDATES] = {
        "body-split", "bilateral-asymmetry", "frequency-dependent-damping", "leg-flexibility",
        "non-uniform-input"};
    ema_error err;
    for (int c = 0; c < DIAG_NCANDIDATES; c++) {
        CHECK(!strcmp(diag_candidate_name((diag_candidate)c), words[c]),
              "candidate %d is '%s' as in outputs.md", c, words[c]);
        mdl_spider_options o, base;
        diag_candidate_options((diag_candidate)c, &o);
        mdl_spider_default_options(&base);
        mdl_spider_params sp;
        mdl_spider_default_params(&sp);
        mdl_model *m = NULL, *b = NULL;
        mdl_spider_create(&sp, &o, &m, &err);
        mdl_spider_create(&sp, &base, &b, &err);
        CHECK(m && b && mdl_nparam(m) > mdl_nparam(b),
              "%s adds parameters to the baseline (%d > %d)", words[c], m ? mdl_nparam(m) : 0,
              b ? mdl_nparam(b) : 0);
        mdl_free(m);
        mdl_free(b);
    }
    CHECK(!strcmp(diag_candidate_name((diag_candidate)99), "?"), "an unknown candidate has no word");
    return th_done();
}
