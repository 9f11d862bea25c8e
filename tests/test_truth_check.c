/* test_truth_check.c - the diagnosis on sessions it did not make: `ema run`
 * on sessions of the independent truth (tests/truth/: its own equations of
 * motion, geometry, damping laws and recording chain; nothing shared with
 * model/, synth/ or the candidates), as a user runs it.  Every cause at two
 * sizes at or above the smallest the held-out runs find it at reliably
 * (docs/diagnosis.md, "Seeds"), none at three geometries (centre-of-mass offsets and coxa joint
 * positions), and one effect on no candidate list (a leg off the plate),
 * whose right answer is unexplained.  Each must get the right word; a
 * listed cause must also lower the held-out error.  (Until 2026-12-18 the
 * unlisted case was a mass stuck to the body, seed 314; a point mass on a
 * rigid body is a heavier body with its centre moved, which the baseline
 * fits, so it is no effect outside the model: docs/diagnosis.md.)
 *
 * Seven sessions hide two causes at once (seeds 316-322): none may get a
 * cause it does not have, and at least four must get both; no single-cause
 * or none session may get a second cause.
 *
 * The seeds (301-313, 315-322) are the check set of docs/diagnosis.md: neither
 * development seeds nor held-out ones.  make check runs every session, and
 * so do make asan and make ubsan with their own ema and truthgen (the whole
 * set costs those suites a few minutes each: docs/reliability.md). */
#define _XOPEN_SOURCE 700
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "lib/tmpdir.h"
#include "lib/truth_session.h"

typedef struct {
    const char *cause;  /* truthgen's cause */
    double size;
    unsigned seed;
    const char *geometry; /* extra truthgen arguments (a second effect: --also) */
    const char *want;   /* the right word (diagnosis.json cause or causes[0]) */
    const char *want2;  /* the second cause of a two-cause session, NULL for one */
} tcase;

/* Two-cause sessions that must have both causes named (of the seven; each
 * of the seven must name no false cause). */
enum { TWO_BOTH_MIN = 4 };

static const tcase cases[] = {
    {"body-split", 0.4, 301, "", "body-split", NULL},
    {"body-split", 0.8, 302, "", "body-split", NULL},
    {"bilateral-asymmetry", 1.0, 303, "", "bilateral-asymmetry", NULL},
    {"bilateral-asymmetry", 0.8, 304, "", "bilateral-asymmetry", NULL},
    {"frequency-dependent-damping", 1.0, 305, "", "frequency-dependent-damping", NULL},
    {"frequency-dependent-damping", 0.8, 306, "", "frequency-dependent-damping", NULL},
    {"leg-flexibility", 0.4, 307, "", "leg-flexibility", NULL},
    {"leg-flexibility", 0.8, 308, "", "leg-flexibility", NULL},
    {"non-uniform-input", 0.4, 309, "", "non-uniform-input", NULL},
    {"non-uniform-input", 0.8, 310, "", "non-uniform-input", NULL},
    {"none", 0, 311, "--com 0,0 --coxa 0.3", "none", NULL},
    {"none", 0, 312, "--com 0.4,2.5 --coxa 0.6", "none", NULL},
    {"none", 0, 313, "--com -0.4,-2.5 --coxa 0.85", "none", NULL},
    {"lost-contact", 1.0, 315, "", "unexplained", NULL},
    /* two effects at once, the pairs held-out sessions from outside had */
    {"body-split", 0.8, 316, "--also bilateral-asymmetry --also-size 1", "body-split",
     "bilateral-asymmetry"},
    {"body-split", 0.8, 317, "--also leg-flexibility", "body-split", "leg-flexibility"},
    {"bilateral-asymmetry", 1.0, 318, "--also non-uniform-input --also-size 0.8",
     "bilateral-asymmetry", "non-uniform-input"},
    {"frequency-dependent-damping", 0.8, 319, "--also leg-flexibility",
     "frequency-dependent-damping", "leg-flexibility"},
    {"body-split", 0.8, 320, "--also frequency-dependent-damping", "body-split",
     "frequency-dependent-damping"},
    /* added 2026-12-25 after the fifth held-out sweep, pairs of distinct parts it finds */
    {"body-split", 0.8, 321, "--also non-uniform-input --also-size 0.8", "body-split",
     "non-uniform-input"},
    {"leg-flexibility", 0.8, 322, "--also non-uniform-input --also-size 0.8", "leg-flexibility",
     "non-uniform-input"},
};

/* What one case gave, passed from the worker that ran it. */
typedef struct {
    int gen_ok, leak;
    truth_outcome r;
    char desc[1024];
} tresult;

/* Run cases i = job, job + jobs, ... and write their results to
 * tmp/results_JOB (binary, one tresult per case, in order). */
static void worker(const char *gen, const char *tmp, int job, int jobs, int n)
{
    char path[4200];
    snprintf(path, sizeof path, "%s/results_%d", tmp, job);
    FILE *fp = fopen(path, "wb");
    if (!fp)
        return;
    for (int i = job; i < n; i += jobs) {
        const tcase *c = &cases[i];
        char args[512], label[64];
        snprintf(args, sizeof args, "--cause %s --size %g --seed %u %s", c->cause, c->size,
                 c->seed, c->geometry);
        snprintf(label, sizeof label, "s%u", c->seed);
        tresult t;
        memset(&t, 0, sizeof t);
        t.gen_ok = truth_case(gen, tmp, label, args, c->cause, &t.r, t.desc, sizeof t.desc,
                              &t.leak) == 0;
        fwrite(&t, sizeof t, 1, fp);
        fflush(fp);
    }
    fclose(fp);
}

/* Where a worker's sessions are made from and into, and how many. */
struct check_dirs {
    const char *gen, *tmp;
    int n;
};

static void work(int job, int jobs, void *user)
{
    const struct check_dirs *d = user;
    worker(d->gen, d->tmp, job, jobs, d->n);
}

int main(int argc, char **argv)
{
    (void)argc;
    th_seed("test_truth_check", 301);
    const char *gen = truth_gen_bin(argv[0]);
    char tmp[4096];
    if (tmpdir_make("ema_truth", tmp, sizeof tmp)) {
        CHECK(0, "temporary folder");
        return th_done();
    }
    /* two sessions at a time: under tests/run.sh (a program per core) each
     * ema gets one thread (EMA_THREADS), so one session at a time would
     * leave a core idle once the other programs are done; run alone, an ema
     * keeps its cores busy only part of the time (acquire, identify and the
     * report are single-threaded) */
    enum { JOBS = 2 };
    int n = (int)(sizeof cases / sizeof *cases);
    struct check_dirs dirs = {gen, tmp, n};
    truth_fork_workers(JOBS, work, &dirs);
    FILE *fp[JOBS];
    for (int j = 0; j < JOBS; j++) {
        char path[4200];
        snprintf(path, sizeof path, "%s/results_%d", tmp, j);
        fp[j] = fopen(path, "rb");
    }
    int right = 0, two = 0, two_both = 0;
    for (int i = 0; i < n; i++) {
        const tcase *c = &cases[i];
        char args[512];
        snprintf(args, sizeof args, "--cause %s --size %g --seed %u %s", c->cause, c->size,
                 c->seed, c->geometry);
        tresult t;
        int got = fp[i % JOBS] && fread(&t, sizeof t, 1, fp[i % JOBS]) == 1;
        if (!got)
            memset(&t, 0, sizeof t);
        const truth_outcome *r = &t.r;
        CHECK(got && t.gen_ok && !t.leak, "truthgen %s (the session names no cause)", args);
        printf("# %s: %s\n#   diagnosed %s; baseline %.2f x noise, best candidate %s %.2f x "
               "(explains %.0f %%, z %.1f), gain %.3f, %.0f s\n",
               args, t.desc, r->ok ? r->cause : "(pipeline failed)", r->base_ratio, r->best,
               r->best_ratio, 100 * r->best_explained, r->best_z, r->gain, r->seconds);
        printf("#   causes %s; the adopted model %.2f x noise\n", r->causes, r->remaining_ratio);
        CHECK(r->ok, "ema run on %s", args);
        /* a single cause gets its word and no second one; two causes both,
         * in either order (the first named is the one that explains more) */
        /* two causes: at least one of them named and nothing else (both,
         * counted below, in at least TWO_BOTH_MIN sessions) */
        int both = c->want2 && r->ok && truth_causes_are(r, c->want, c->want2);
        two += c->want2 != NULL, two_both += both;
        int ok = r->ok &&
                 (c->want2 ? both || truth_causes_are(r, c->want, NULL) ||
                                 truth_causes_are(r, c->want2, NULL)
                           : !strcmp(r->cause, c->want) && truth_causes_are(r, c->want, NULL)) &&
                 (!truth_listed_cause(c->want) || r->gain > 0) &&
                 (strcmp(c->cause, "lost-contact") || r->located);
        CHECK(!r->ok || r->story_ok, "%s: the CLI, the first screen and every section tell "
              "diagnosis.json's verdict (%s)", args, r->story_why);
        right += ok;
        CHECK(ok, "%s (replay: truthgen %s -o DIR) diagnosed %s, want %s%s%s%s", c->cause, args,
              r->causes, c->want, c->want2 ? " and " : "", c->want2 ? c->want2 : "",
              strcmp(c->cause, "lost-contact") ? "" : " with its leg located");
    }
    for (int j = 0; j < JOBS; j++)
        if (fp[j])
            fclose(fp[j]);
    printf("# test_truth_check: %d of %d sessions got the right word\n", right, n);
    CHECK(two_both >= TWO_BOTH_MIN, "both causes named in at least %d of the %d two-cause "
          "sessions (%d)", TWO_BOTH_MIN, two, two_both);
    tmpdir_remove(tmp);
    return th_done();
}
