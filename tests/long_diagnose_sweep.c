/* long_diagnose_sweep.c - the detection sweep of make check-long: every
 * hidden effect of synth/effects.h at four seeds (100-103) and three ranges
 * shrunk towards none (0.7, 0.45, 0.25), and none at the four seeds, each
 * through `ema run` (tests/lib/hidden_run.c); prints the detection rate per
 * cause and range.
 *
 * What it asserts (the figures of docs/diagnosis.md, with a margin; update
 * them deliberately when a change to the diagnosis is meant to move them):
 * at range 0.7 every cause is found in at least 3 of 4 sessions, none is
 * named in at least 3 of 4 background-only sessions, and over the whole
 * sweep a wrong cause (another effect than the hidden one, not none or
 * unexplained) is named at most MAX_WRONG times.  About an hour on 2
 * cores, so run.sh runs it only with EMA_LONG=1 or EMA_LONG=long_diagnose_sweep. */
#define _XOPEN_SOURCE 700
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "lib/hidden_run.h"
#include "lib/tmpdir.h"

enum { NSEED = 4, NSCALE = 3, MAX_WRONG = 2 };

int main(void)
{
    th_seed("long_diagnose_sweep", 100);
    char tmp[4096];
    if (tmpdir_make("ema_long_diagnose_sweep", tmp, sizeof tmp) != 0) {
        CHECK(0, "temporary folder");
        return th_done();
    }
    static const double scales[NSCALE] = {0.7, 0.45, 0.25};
    int found[FX_NCAUSES][NSCALE] = {{0}};
    int wrong = 0;
    for (int k = 0; k < NSCALE; k++)
        for (int c = 0; c < FX_NCAUSES; c++) {
            if (c == FX_NONE && k > 0)
                continue; /* none does not shrink */
            for (int s = 0; s < NSEED; s++) {
                const char *name = fx_cause_name((fx_cause)c);
                hidden_outcome r = hidden_run(th_ema_bin(), (fx_cause)c, 100 + (uint64_t)s,
                                              scales[k], tmp);
                int hit = r.ok && !strcmp(r.cause, name);
                int other = r.ok && !hit && strcmp(r.cause, "none") &&
                            strcmp(r.cause, "unexplained");
                found[c][k] += hit;
                wrong += other;
                printf("# %-28s seed %d scale %.2f (%s): diagnosed %s, gain %.3f\n", name,
                       100 + s, scales[k], r.truth.description,
                       r.ok ? r.cause : "(pipeline failed)", r.gain);
                CHECK(r.written && r.ok, "pipeline ran on %s seed %d scale %.2f", name, 100 + s,
                      scales[k]);
            }
        }
    for (int c = 0; c < FX_NCAUSES; c++) {
        printf("# detection %-28s", fx_cause_name((fx_cause)c));
        for (int k = 0; k < (c == FX_NONE ? 1 : NSCALE); k++)
            printf("  scale %.2f: %d/%d", scales[k], found[c][k], NSEED);
        printf("\n");
        CHECK(found[c][0] >= 3, "%s %s in >= 3 of %d sessions at range 0.7 (%d)",
              fx_cause_name((fx_cause)c), c == FX_NONE ? "named" : "found", NSEED, found[c][0]);
    }
    CHECK(wrong <= MAX_WRONG, "a wrong cause named %d times (<= %d)", wrong, MAX_WRONG);
    tmpdir_remove(tmp);
    return th_done();
}
