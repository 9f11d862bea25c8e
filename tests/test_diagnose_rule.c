/* test_diagnose_rule.c - the diagnosis decision rule on held-out errors,
 * and the candidate list against the output contract's words. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "diag.h"
#include "diag_impl.h"
#include "harness.h"

/* The located residual: the worst single place, never a whole side, and
 * the legs' median beside it. */
/* The share of a gain one leg holds: body points count in the total, not
 * for a leg, and points not held out count nowhere. */
static void test_leg_share(void)
{
    mdl_point pts[6];
    memset(pts, 0, sizeof pts);
    static const char *const nm[6] = {"A1", "A5", "C3", "E2", "K0", "L0"};
    for (int o = 0; o < 6; o++) {
        snprintf(pts[o].name, sizeof pts[o].name, "%s", nm[o]);
        snprintf(pts[o].part, sizeof pts[o].part, "%s",
                 o < 4 ? "leg" : o == 4 ? "cephalothorax" : "abdomen");
    }
    fit_inputs in;
    memset(&in, 0, sizeof in);
    in.npoint = 6, in.points = pts;
    unsigned char ok[6] = {1, 1, 1, 0, 1, 1};
    diag_split s;
    memset(&s, 0, sizeof s);
    s.test_ok = ok;
    double eb[6] = {3, 3, 2, 9, 2, 2}, ec[6] = {1, 2, 2, 1, 1, 1};
    int leg;
    double share = diag_leg_gain_share(&in, &s, eb, ec, &leg);
    /* gains 2 + 1 (leg A), 0 (C), E not held out, 1 + 1 (body): 3 of 5 */
    CHECK(leg == 0 && fabs(share - 0.6) < 1e-12, "leg A holds 60 %% of the gain (%d, %g)", leg,
          share);
    for (int o = 0; o < 6; o++)
        ec[o] = eb[o] + 1;
    CHECK(diag_leg_gain_share(&in, &s, eb, ec, &leg) == 0 && leg == -1,
          "a candidate that gains nothing: share 0, no leg");
}

static void test_worst_part(void)
{
    diag_failures f;
    memset(&f, 0, sizeof f);
    static const char *const names[] = {"cephalothorax", "abdomen", "left legs", "right legs",
                                        "leg A", "leg B", "leg C", "leg D"};
    static const double ratio[] = {1.5, 2.0, 9.0, 1.2, 1.1, 8.5, 1.3, 1.4};
    for (int g = 0; g < 8; g++) {
        snprintf(f.group[g].name, sizeof f.group[g].name, "%s", names[g]);
        f.group[g].points = 3, f.group[g].ratio = ratio[g];
    }
    f.ngroup = 8;
    double med;
    int w = diag_worst_part(&f, &med);
    CHECK(w == 5 && fabs(med - 1.35) < 1e-12,
          "worst place leg B (a side's 9.0 left out), legs' median 1.35 (%d, %g)", w, med);
    f.group[5].points = 0;
    w = diag_worst_part(&f, &med);
    CHECK(w == 1 && fabs(med - 1.3) < 1e-12,
          "a group without held-out points is no place: the abdomen (%d, median %g)", w, med);
    f.ngroup = 0;
    CHECK(diag_worst_part(&f, &med) == -1 && isnan(med), "no groups: none");
}

/* The located residual of the one-leg contact test against its obvious
 * definition, on random shares and factors (mirror pairs share a share, as
 * the test gives them), and the factor's text at its ends. */
static void test_located_leg(uint64_t *rng)
{
    diag_params p = diag_default_params();
    int prop = 1, seen = 0;
    for (int trial = 0; trial < 2000; trial++) {
        diag_failures f;
        memset(&f, 0, sizeof f);
        f.has_contact = trial % 17 != 0;
        for (int l = 0; l < MDL_NLEG / 2; l++) {
            double sh = 0.6 * th_rand_uniform(rng);
            f.contact_share[l] = f.contact_share[MDL_NLEG - 1 - l] = sh;
            f.contact_factor[l] = exp(3 * th_rand_normal(rng));
            f.contact_factor[MDL_NLEG - 1 - l] = exp(3 * th_rand_normal(rng));
        }
        int got = diag_located_leg(&f, p.one_leg_share, p.one_leg_factor);
        /* reference: the largest share, of a pair the softer; located when
         * both settings hold */
        int want = -1;
        if (f.has_contact) {
            int top = 0;
            for (int l = 1; l < MDL_NLEG; l++)
                if (f.contact_share[l] > f.contact_share[top] ||
                    (f.contact_share[l] == f.contact_share[top] &&
                     f.contact_factor[l] < f.contact_factor[top]))
                    top = l;
            if (f.contact_share[top] >= p.one_leg_share &&
                f.contact_factor[top] <= p.one_leg_factor)
                want = top;
        }
        prop &= got == want;
        seen += want >= 0;
    }
    CHECK(prop && seen > 100, "2000 random one-leg tests: the located leg is the top leg when "
          "its share and factor meet the rule (%d located)", seen);
    char t[32];
    diag_format_factor(3.8e-94, t, sizeof t);
    CHECK(!strcmp(t, "< 0.01"), "a vanishing factor reads \"< 0.01\" (%s)", t);
    diag_format_factor(1e5, t, sizeof t);
    CHECK(!strcmp(t, "> 100"), "a huge factor reads \"> 100\" (%s)", t);
    diag_format_factor(0.29, t, sizeof t);
    CHECK(!strcmp(t, "0.29"), "an ordinary one keeps two digits (%s)", t);
}

int main(void)
{
    uint64_t rng = th_seed("test_diagnose_rule", 3);
    diag_params p = diag_default_params();
    const char *why;
    int best;
    int ok[5] = {1, 1, 1, 1, 1};
    double F = 0.01;
    double E[5], pv[5]; /* held-out errors and p-values of the gains */
    double sig = p.alpha / DIAG_NCANDIDATES, nonsig = 0.3;
    for (int c = 0; c < 5; c++)
        E[c] = 1.0 * F, pv[c] = 1;

    CHECK(diag_decide(&p, 1.0 * F, F, 5, ok, E, pv, &best, &why) == DIAG_NONE,
          "baseline at the noise floor, nothing helps: none (%s)", why);
    E[2] = 2 * F, pv[2] = 0.001;
    for (int c = 0; c < 5; c++)
        if (c != 2)
            E[c] = 9.5 * F, pv[c] = nonsig;
    CHECK(diag_decide(&p, 10 * F, F, 5, ok, E, pv, &best, &why) == 2 && best == 2,
          "a candidate removing 89 %% of a large excess, p 0.001: it wins");
    pv[2] = 1.01 * sig;
    CHECK(diag_decide(&p, 10 * F, F, 5, ok, E, pv, &best, &why) == DIAG_UNEXPLAINED,
          "the same gain but a p-value just above alpha / candidates: unexplained");
    pv[2] = sig;
    CHECK(diag_decide(&p, 10 * F, F, 5, ok, E, pv, &best, &why) == 2,
          "a p-value of exactly alpha / candidates is significant");
    pv[2] = 0.001, E[2] = 9.2 * F;
    CHECK(diag_decide(&p, 10 * F, F, 5, ok, E, pv, &best, &why) == DIAG_UNEXPLAINED,
          "a significant but small (9 %%) gain on a large excess: unexplained");
    for (int c = 0; c < 5; c++)
        E[c] = 1.3 * F, pv[c] = nonsig;
    E[4] = 1.05 * F;
    CHECK(diag_decide(&p, 1.3 * F, F, 5, ok, E, pv, &best, &why) == DIAG_NONE && best == 4,
          "most of a tiny excess removed, but no more than noise would give: none");
    E[4] = 1.2 * F, pv[4] = 0.001;
    CHECK(diag_decide(&p, 1.3 * F, F, 5, ok, E, pv, &best, &why) == DIAG_NONE && best == 4,
          "significant and a third of the excess, but a tenth of the noise floor: none");
    E[4] = 1.05 * F, pv[4] = nonsig;
    E[1] = 0.1 * F, pv[1] = 0.0001, ok[1] = 0;
    E[3] = 3 * F, pv[3] = 0.002;
    E[0] = 2.5 * F, pv[0] = 0.02; /* lower than 3 but not significant */
    for (int c = 0; c < 5; c++)
        if (c != 0 && c != 1 && c != 3)
            E[c] = 9.9 * F, pv[c] = nonsig;
    CHECK(diag_decide(&p, 10 * F, F, 5, ok, E, pv, &best, &why) == 3 && best == 3,
          "a failed candidate is ignored, however low its number; a lower but non-significant "
          "one does not win");
    ok[1] = 1;
    CHECK(diag_decide(&p, 10 * F, F, 0, ok, E, pv, &best, &why) == DIAG_UNEXPLAINED && best == -1,
          "no candidate at all on a failing baseline: unexplained");

    /* two candidates that qualify: the second at 90 % of the first's gain
     * ties (unexplained), at 70 % it does not */
    for (int c = 0; c < 5; c++)
        E[c] = 9.9 * F, pv[c] = nonsig, ok[c] = 1;
    E[0] = 3 * F, pv[0] = 0.001;
    E[4] = 3.7 * F, pv[4] = 0.001;
    CHECK(diag_decide(&p, 10 * F, F, 5, ok, E, pv, &best, &why) == DIAG_UNEXPLAINED &&
              best == 0 && diag_rival(&p, 10 * F, F, 5, ok, E, pv, 0) == 4,
          "a rival with 90 %% of the best gain: the data cannot choose, unexplained (%s)", why);
    E[4] = 5.1 * F;
    CHECK(diag_decide(&p, 10 * F, F, 5, ok, E, pv, &best, &why) == 0 &&
              diag_rival(&p, 10 * F, F, 5, ok, E, pv, 0) == -1,
          "a rival with 70 %% of the best gain: the best wins");
    pv[4] = nonsig, E[4] = 3.1 * F;
    CHECK(diag_decide(&p, 10 * F, F, 5, ok, E, pv, &best, &why) == 0,
          "a close but non-significant runner-up is no rival");

    /* property: a named cause is significant at alpha / candidates, removes
     * min_gain of the excess and min_gain_noise of the floor, has the lowest
     * held-out error among the candidates that qualify, and no other that
     * qualifies gains rival_share of its gain; without a named cause either
     * none qualifies or the best that does has such a rival (unexplained) */
    int prop = 1, ties = 0;
    for (int trial = 0; trial < 500; trial++) {
        double Eb = F * (0.5 + 20 * th_rand_uniform(&rng));
        for (int c = 0; c < 5; c++) {
            ok[c] = th_rand_uniform(&rng) > 0.1;
            E[c] = Eb * (0.05 + 1.2 * th_rand_uniform(&rng));
            pv[c] = pow(th_rand_uniform(&rng), 3);
        }
        int q[5], v = diag_decide(&p, Eb, F, 5, ok, E, pv, &best, &why), top = -1;
        for (int c = 0; c < 5; c++) {
            q[c] = ok[c] && pv[c] <= sig && Eb > F && Eb - E[c] >= p.min_gain * (Eb - F) &&
                   Eb - E[c] >= p.min_gain_noise * F;
            if (q[c] && (top < 0 || E[c] < E[top]))
                top = c;
        }
        int tie = 0;
        for (int c = 0; c < 5 && top >= 0; c++)
            tie |= c != top && q[c] && Eb - E[c] >= p.rival_share * (Eb - E[top]);
        if (v >= 0) {
            prop &= v == top && !tie;
        } else if (top >= 0) {
            prop &= v == DIAG_UNEXPLAINED && tie && best == top;
            ties++;
        } else if (v == DIAG_NONE) {
            prop &= Eb - F <= p.tau_none * F;
        }
    }
    CHECK(prop && ties > 5, "500 random cases: a named cause is the best significant, material "
          "candidate without a rival; a tie is unexplained (%d ties); none only within "
          "tau_none of the noise", ties);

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
    test_worst_part();
    test_leg_share();
    test_located_leg(&rng);
    return th_done();
}
