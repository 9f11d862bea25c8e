/* test_diag_threads.c - the search for several causes gives the same
 * diagnosis.json, byte for byte, with 1, 2 and 3 threads: its fits run as
 * independent tasks on the pool, and nothing they compute may depend on
 * which thread ran them or in which order they finished.  The session is
 * the independent truth's split body with flexible legs (check-set seed
 * 317), so the first step, the second step and the null tests of both
 * run. */
#define _XOPEN_SOURCE 700
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "lib/tmpdir.h"
#include "lib/truth_session.h"

static int run(const char *cmd)
{
    char full[12100];
    snprintf(full, sizeof full, "%.12000s >/dev/null 2>&1", cmd);
    return system(full);
}

int main(int argc, char **argv)
{
    (void)argc;
    th_seed("test_diag_threads", 317);
    const char *gen = truth_gen_bin(argv[0]);
    char tmp[4096];
    if (tmpdir_make("ema_diag_threads", tmp, sizeof tmp)) {
        CHECK(0, "temporary folder");
        return th_done();
    }
    char sess[4200], out[3][4200], cmd[12000], desc[1024];
    /* tmp is under 4096 characters, so every path below fits */
    snprintf(sess, sizeof sess, "%s/session", tmp);
    CHECK(truth_gen(gen, "--cause body-split --size 0.8 --also leg-flexibility --seed 317", sess,
                    NULL, desc, sizeof desc) == 0,
          "truthgen: a split body with flexible legs");
    static const int threads[3] = {2, 1, 3};
    snprintf(out[0], sizeof out[0], "%s/out2", tmp);
    snprintf(cmd, sizeof cmd, "'%s' --quiet run '%s' -o '%s' -j 2", th_ema_bin(), sess, out[0]);
    CHECK(run(cmd) == 0, "ema run -j 2");
    for (int k = 1; k < 3; k++) {
        snprintf(out[k], sizeof out[k], "%s/out%d", tmp, threads[k]);
        snprintf(cmd, sizeof cmd, "cp -r '%s' '%s' && '%s' --quiet diagnose '%s' -j %d", out[0],
                 out[k], th_ema_bin(), out[k], threads[k]);
        CHECK(run(cmd) == 0, "ema diagnose -j %d", threads[k]);
    }
    char path[3][4300];
    for (int k = 0; k < 3; k++)
        snprintf(path[k], sizeof path[k], "%.4200s/diagnosis.json", out[k]);
    char *text = tmpdir_slurp(path[0]);
    CHECK(text && strstr(text, "\"causes\": [\n    \"body-split\",\n    \"leg-flexibility\""),
          "both causes found, so the second step ran (%s)", desc);
    free(text);
    for (int k = 1; k < 3; k++)
        CHECK(tmpdir_same_text(path[0], path[k]),
              "diagnosis.json with %d threads is byte-identical to the one with 2", threads[k]);
    tmpdir_remove(tmp);
    return th_done();
}
