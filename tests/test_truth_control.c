/* test_truth_control.c - a session the baseline contains exactly must fit
 * to the noise floor.  The independent truth's control (tests/truth/,
 * truthgen --control: the paper's topology and conventions written in the
 * generator's own formulation -- lumped legs on vertical joint and contact
 * elements, joints at point 5, the body's centre of mass at the origin, no
 * scatter, no background effect, no artefacts) goes through `ema run` as a
 * user runs it.  Nothing is hidden and the baseline family holds the truth
 * (its FRFs at the truth's parameters agree with the generator's within
 * 0.3 % of the noise floor), so the baseline's held-out error must be
 * within sampling error of the floor and the verdict must be none.  When
 * the identified modes weighed a hundredth of the FRF block in the
 * diagnosis fits, their bias (two close modes merged by identification)
 * held the baseline at 1.8 times the floor on this session (seed 2). */
#define _XOPEN_SOURCE 700
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "lib/tmpdir.h"
#include "lib/truth_session.h"

int main(int argc, char **argv)
{
    (void)argc;
    uint64_t seed = th_seed("test_truth_control", 2);
    const char *gen = truth_gen_bin(argv[0]);
    char tmp[4096];
    if (tmpdir_make("ema_truth_control", tmp, sizeof tmp)) {
        CHECK(0, "temporary folder");
        return th_done();
    }
    char args[256], desc[1024];
    snprintf(args, sizeof args, "--cause none --size 0 --seed %llu --control",
             (unsigned long long)seed);
    truth_outcome r;
    int leak;
    int rc = truth_case(gen, tmp, "control", args, "none", &r, desc, sizeof desc, &leak);
    CHECK(rc == 0, "truthgen %s", args);
    printf("# %s\n# baseline %.3f x noise, best candidate %s %.3f x, diagnosed %s, %.0f s\n", desc,
           r.base_ratio, r.best, r.best_ratio, r.ok ? r.cause : "(pipeline failed)", r.seconds);
    CHECK(r.ok, "ema run on the control session");
    /* 50 points x 80 lines; the floor's own sampling spread is a few percent
     * and the fit's 23 parameters take a little of the noise */
    CHECK(r.ok && r.base_ratio > 0 && r.base_ratio < 1.25,
          "the baseline reaches the noise floor on a truth it contains (%.3f x)", r.base_ratio);
    CHECK(r.ok && !strcmp(r.cause, "none"), "nothing hidden: diagnosed %s", r.cause);
    tmpdir_remove(tmp);
    return th_done();
}
