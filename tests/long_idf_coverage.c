/* long_idf_coverage.c - make check-long: the coverage of the identified
 * modes' 95 % intervals over 20 noise seeds (1001-1020, never used while
 * the intervals were developed) of each of two independent-truth animals
 * (tests/truth/, seeds 1 and 7), through `ema acquire` and `ema identify`
 * (tests/lib/idf_coverage.c).  Every true pole paired in at least 10
 * sessions must have its f and its zeta inside the interval in at least
 * 85 % of them; and the intervals must not be wide for nothing: the mean
 * |error| / half-width at least 0.15 (0.41 for an exact 95 % Gaussian
 * interval).  Thresholds fixed before the run; figures in
 * docs/identify-intervals.md. */
#include <stdio.h>

#include "harness.h"
#include "lib/idf_coverage.h"
#include "lib/tmpdir.h"
#include "lib/truth_session.h"

enum { NSEED = 20 };

int main(int argc, char **argv)
{
    (void)argc;
    th_seed("long_idf_coverage", 1001);
    const char *gen = truth_gen_bin(argv[0]);
    char tmp[256];
    if (tmpdir_make("ema_idf_cov_long", tmp, sizeof tmp)) {
        CHECK(0, "scratch folder");
        return th_done();
    }
    static const unsigned animals[] = {1, 7};
    for (int a = 0; a < 2; a++) {
        cov_tally t;
        cov_run(gen, tmp, animals[a], 1001, NSEED, &t);
        cov_print(&t, animals[a]);
        CHECK(t.sessions == NSEED && t.unpaired == 0 && t.no_interval == 0,
              "animal %u: %d of %d sessions ran, %d modes without a true pole, %d without an "
              "interval (%s)", animals[a], t.sessions, NSEED, t.unpaired, t.no_interval, t.why);
        for (int p = 0; p < t.npole; p++) {
            int n = t.found[p];
            if (n < NSEED / 2)
                continue;
            CHECK(t.hold_f[p] >= 0.85 * n && t.hold_z[p] >= 0.85 * n,
                  "animal %u, %.2f Hz: the 95 %% intervals hold f in %d and zeta in %d of %d "
                  "sessions (>= 85 %%)", animals[a], t.f_true[p], t.hold_f[p], t.hold_z[p], n);
            CHECK(t.ratio_f[p] / n >= 0.15 && t.ratio_z[p] / n >= 0.15,
                  "animal %u, %.2f Hz: mean |error| / half-width f %.2f, zeta %.2f (>= 0.15)",
                  animals[a], t.f_true[p], t.ratio_f[p] / n, t.ratio_z[p] / n);
        }
    }
    tmpdir_remove(tmp);
    return th_done();
}
