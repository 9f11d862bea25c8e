/* test_idf_coverage.c - do the identified modes' 95 % intervals hold the
 * truth?  Sessions of two independent-truth animals (tests/truth/), each
 * recorded three times with new noise, through `ema acquire` and `ema
 * identify`; the true poles are the animal's exact ones (truthgen --poles).
 * Three sessions cannot measure a coverage: here every paired mode must
 * have an interval, no identified mode may lack a true pole, and no error
 * may exceed twice its half-width (a 95 % interval that holds is passed by
 * 2 half-widths about once in 10^4).  The coverage itself over 20 noise
 * seeds is long_idf_coverage's (make check-long; figures in
 * docs/identify-intervals.md).  Thresholds and seeds (201-203) were fixed
 * before the first run. */
#include <stdio.h>

#include "harness.h"
#include "lib/idf_coverage.h"
#include "lib/tmpdir.h"
#include "lib/truth_session.h"

int main(int argc, char **argv)
{
    (void)argc;
    th_seed("test_idf_coverage", 201);
    const char *gen = truth_gen_bin(argv[0]);
    char tmp[256];
    if (tmpdir_make("ema_idf_cov", tmp, sizeof tmp)) {
        CHECK(0, "scratch folder");
        return th_done();
    }
    static const unsigned animals[] = {1, 7};
    for (int a = 0; a < 2; a++) {
        cov_tally t;
        cov_run(gen, tmp, animals[a], 201, 3, &t);
        cov_print(&t, animals[a]);
        CHECK(t.sessions == 3, "animal %u: 3 sessions through acquire and identify (%s)",
              animals[a], t.why);
        double worst = 0.0;
        int modes = 0;
        for (int p = 0; p < t.npole; p++)
            if (t.found[p])
                modes++, worst = fmax(worst, fmax(t.worst_f[p], t.worst_z[p]));
        CHECK(modes >= 2 && t.unpaired == 0 && t.no_interval == 0,
              "animal %u: %d true poles identified, %d modes without a true pole, %d without an "
              "interval", animals[a], modes, t.unpaired, t.no_interval);
        CHECK(worst <= 2.0, "animal %u: every error within 2 half-widths of its 95 %% interval "
              "(worst %.2f)", animals[a], worst);
    }
    tmpdir_remove(tmp);
    return th_done();
}
