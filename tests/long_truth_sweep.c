/* long_truth_sweep.c - the held-out sweep of the diagnosis on the
 * independent truth (make check-long): every listed cause over a range of
 * sizes, none at many seeds (geometry from the seed), and effects on no
 * candidate list (legs off the plate, masses stuck to one side of the
 * body).  Prints one line per session, then the rate per cause and size,
 * the false-positive rate on none, what the unlisted effects were called,
 * and the smallest size found in every session.
 *
 * The seeds are docs/diagnosis.md's fourth held-out set (10001-10216, 127
 * sessions: 40 none, five causes at five sizes three times, six legs off
 * the plate, six added masses); they are not for development.
 * EMA_TRUTH_SET=heldout-3 replays the third held-out set (9001-9216, 98
 * sessions), heldout-2 the second (8001-8214, 78) and heldout-1 the first
 * (7001-7213, 66), whose figures belong to the rules frozen before them
 * (all three are development data now); EMA_TRUTH_SET=dev runs the first
 * set's design on development seeds (1-99).  EMA_TRUTH_JOBS=N runs N sessions at a time (default 1).
 * Checks: the pipeline runs on every session, the false-positive rate on
 * none is at most 5 %, no unlisted effect is given a listed cause, a leg
 * off the plate is called unexplained with that leg as the located
 * residual, and every cause is found at the largest size. */
#define _XOPEN_SOURCE 700
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "lib/tmpdir.h"
#include "lib/truth_session.h"

static const char *const causes[5] = {"body-split", "bilateral-asymmetry",
                                      "frequency-dependent-damping", "leg-flexibility",
                                      "non-uniform-input"};
enum { MAXSIZE = 5, MAXREP = 3, MAXNONE = 40, MAXUNL = 6,
       MAXCASE = 5 * MAXSIZE * MAXREP + MAXNONE + 2 * MAXUNL };
static double sizes[MAXSIZE];
static int nsize, nrep;

typedef struct {
    char cause[32];
    double size;
    unsigned seed;
    int kind;  /* 0 listed cause (index in sz), 1 none, 2 unlisted */
    int isize;
    int icause;
} scase;

static scase cs[MAXCASE];
static int ncase, nnone, nunl;

static void add(const char *cause, double size, unsigned seed, int kind, int icause, int isize)
{
    scase *c = &cs[ncase++];
    snprintf(c->cause, sizeof c->cause, "%s", cause);
    c->size = size, c->seed = seed, c->kind = kind, c->icause = icause, c->isize = isize;
}

/* The design; base 9000, 8000 and 7000 are the held-out sets, 0 the
 * development set; n_none no-effect sessions, the causes at the first
 * n_size of 0.15, 0.3, 0.5, 0.8, 1 (n_rep each) and n_unl of each unlisted
 * effect.  A cause's seeds follow on from base + 100 + 5 n_rep times its
 * index (the earlier sets, with two of each, keep their seeds). */
static void design(unsigned base, int n_none, int n_size, int n_unl, int n_rep)
{
    static const double all_sizes[MAXSIZE] = {0.15, 0.3, 0.5, 0.8, 1.0};
    nnone = n_none, nunl = n_unl, nsize = n_size, nrep = n_rep;
    for (int j = 0; j < nsize; j++)
        sizes[j] = all_sizes[j];
    for (int i = 0; i < nnone; i++)
        add("none", 0, base + 1 + (unsigned)i, 1, -1, -1);
    for (int c = 0; c < 5; c++)
        for (int j = 0; j < nsize; j++)
            for (int r = 0; r < nrep; r++)
                add(causes[c], sizes[j],
                    (base ? base + 100 : 40) + (unsigned)(MAXSIZE * nrep * c + nrep * j + r), 0,
                    c, j);
    for (int r = 0; r < nunl; r++) {
        add("lost-contact", 1.0, (base ? base + 201 : 91) + (unsigned)r, 2, -1, -1);
        add("added-mass", 0.8, (base ? base + 211 : 95) + (unsigned)r, 2, -1, -1);
    }
}

/* Run cases i = job, job + jobs, ... and write one result line each. */
/* Where a worker's sessions are made from and into. */
struct sweep_dirs {
    const char *gen, *tmp;
};

static void worker(const char *gen, const char *tmp, int job, int jobs)
{
    char path[4200];
    snprintf(path, sizeof path, "%s/results_%d.txt", tmp, job);
    FILE *fp = fopen(path, "w");
    if (!fp)
        return;
    for (int i = job; i < ncase; i += jobs) {
        const scase *c = &cs[i];
        char args[256], label[32], desc[1024];
        snprintf(args, sizeof args, "--cause %s --size %g --seed %u", c->cause, c->size, c->seed);
        snprintf(label, sizeof label, "c%03d", i);
        truth_outcome r;
        int leak;
        int rc = truth_case(gen, tmp, label, args, c->cause, &r, desc, sizeof desc, &leak);
        fprintf(fp, "%d\t%d\t%d\t%s\t%.4g\t%.4g\t%s\t%.4g\t%.3g\t%.3g\t%.0f\t%c\t%s\n", i,
                rc == 0 && r.ok, leak, r.ok ? r.cause : "-", r.base_ratio, r.gain,
                r.best[0] ? r.best : "-", r.best_ratio, r.best_explained, r.best_z, r.seconds,
                r.located ? r.located : '-', desc);
        fflush(fp);
    }
    fclose(fp);
}

static void work(int job, int jobs, void *user)
{
    const struct sweep_dirs *d = user;
    worker(d->gen, d->tmp, job, jobs);
}

typedef struct {
    int ok, leak;
    char word[64];
    double base, gain, best_ratio, expl, z, secs;
    char best[64], located, desc[1024];
} result;

static result res[MAXCASE];

static void collect(const char *tmp, int jobs)
{
    for (int j = 0; j < jobs; j++) {
        char path[4200], line[2048];
        snprintf(path, sizeof path, "%s/results_%d.txt", tmp, j);
        FILE *fp = fopen(path, "r");
        while (fp && fgets(line, sizeof line, fp)) {
            int i;
            result r;
            memset(&r, 0, sizeof r);
            if (sscanf(line,
                       "%d\t%d\t%d\t%63[^\t]\t%lf\t%lf\t%63[^\t]\t%lf\t%lf\t%lf\t%lf\t%c\t%1023[^\n]",
                       &i, &r.ok, &r.leak, r.word, &r.base, &r.gain, r.best, &r.best_ratio,
                       &r.expl, &r.z, &r.secs, &r.located, r.desc) >= 12 &&
                i >= 0 && i < ncase)
                res[i] = r;
        }
        if (fp)
            fclose(fp);
    }
}

/* The leg truthgen lifted off the plate, from its description; 0 when none. */
static char lifted_leg(const char *desc)
{
    const char *at = strstr(desc, "lost contact: leg ");
    return at ? at[strlen("lost contact: leg ")] : 0;
}

static void report(void)
{
    int found[5][MAXSIZE] = {{0}}, none_right = 0, none_cause = 0, unl_unexpl = 0, unl_cause = 0;
    int unl_none = 0, ran = 0, nlost = 0, lost_named = 0;
    for (int i = 0; i < ncase; i++) {
        const scase *c = &cs[i];
        const result *r = &res[i];
        printf("# %-28s size %.2f seed %u: %-28s baseline %6.2f x, best %s %.2f x (%.0f %%, z "
               "%.1f), gain %.3f, located %c, %.0f s | %s\n",
               c->cause, c->size, c->seed, r->ok ? r->word : "(failed)", r->base, r->best,
               r->best_ratio, 100 * r->expl, r->z, r->gain, r->located ? r->located : '-',
               r->secs, r->desc);
        ran += r->ok && !r->leak;
        char lifted = lifted_leg(r->desc);
        nlost += c->kind == 2 && !strcmp(c->cause, "lost-contact");
        if (!r->ok)
            continue;
        if (c->kind == 0)
            found[c->icause][c->isize] += !strcmp(r->word, c->cause) && r->gain > 0;
        else if (c->kind == 1)
            none_right += !strcmp(r->word, "none"), none_cause += truth_listed_cause(r->word);
        else
            unl_unexpl += !strcmp(r->word, "unexplained"), unl_cause += truth_listed_cause(r->word),
                unl_none += !strcmp(r->word, "none");
        lost_named += lifted && !strcmp(r->word, "unexplained") && r->located == lifted;
    }
    CHECK(ran == ncase, "the pipeline ran on %d of %d sessions (none naming its cause)", ran,
          ncase);
    printf("# rate per cause and size (found / sessions; found = named, with a held-out gain):\n");
    int all_at_largest = 1;
    for (int c = 0; c < 5; c++) {
        printf("#   %-28s", causes[c]);
        double smallest = -1;
        for (int j = nsize - 1; j >= 0 && found[c][j] == nrep; j--)
            smallest = sizes[j];
        for (int j = 0; j < nsize; j++)
            printf("  %.2f: %d/%d", sizes[j], found[c][j], nrep);
        if (smallest > 0)
            printf("  smallest size found in every session (and at all larger): %.2f\n", smallest);
        else
            printf("  not found in every session at any size\n");
        all_at_largest &= found[c][nsize - 1] == nrep;
    }
    double fp = (double)(nnone - none_right) / nnone;
    printf("# none: %d/%d called none; false-positive rate %.0f %% (%d named a listed cause, %d "
           "unexplained)\n",
           none_right, nnone, 100 * fp, none_cause, nnone - none_right - none_cause);
    printf("# unlisted effects: %d/%d unexplained, %d none, %d named a listed cause; legs off "
           "the plate located: %d/%d\n",
           unl_unexpl, 2 * nunl, unl_none, unl_cause, lost_named, nlost);
    CHECK(fp <= 0.05, "false-positive rate on none %.0f %% (target <= 5 %%)", 100 * fp);
    CHECK(unl_cause == 0, "no unlisted effect is given a listed cause (%d of %d were)", unl_cause,
          2 * nunl);
    CHECK(lost_named == nlost, "every leg off the plate is called unexplained with that leg "
          "located (%d of %d)", lost_named, nlost);
    CHECK(all_at_largest, "every cause is found in every session at size %.2f", sizes[nsize - 1]);
}

int main(int argc, char **argv)
{
    (void)argc;
    th_seed("long_truth_sweep", 10000);
    const char *set = getenv("EMA_TRUTH_SET");
    const char *name = "fourth held-out (10001-10216)";
    if (set && !strcmp(set, "dev"))
        design(0, 20, 4, 3, 2), name = "development";
    else if (set && !strcmp(set, "heldout-1"))
        design(7000, 20, 4, 3, 2), name = "first held-out (7001-7213)";
    else if (set && !strcmp(set, "heldout-2"))
        design(8000, 30, 4, 4, 2), name = "second held-out (8001-8214)";
    else if (set && !strcmp(set, "heldout-3"))
        design(9000, 36, MAXSIZE, MAXUNL, 2), name = "third held-out (9001-9216)";
    else if (set && *set) {
        CHECK(0, "EMA_TRUTH_SET=%s: expected dev, heldout-1, heldout-2 or heldout-3 (unset: "
              "the fourth held-out set)", set);
        return th_done();
    } else
        design(10000, MAXNONE, MAXSIZE, MAXUNL, MAXREP);
    printf("# %s set: %d sessions\n", name, ncase);
    const char *js = getenv("EMA_TRUTH_JOBS");
    int jobs = js && atoi(js) > 0 ? atoi(js) : 1;
    const char *gen = truth_gen_bin(argv[0]);
    char tmp[4096];
    if (tmpdir_make("ema_truth_sweep", tmp, sizeof tmp)) {
        CHECK(0, "temporary folder");
        return th_done();
    }
    if (jobs > 16)
        jobs = 16;
    struct sweep_dirs dirs = {gen, tmp};
    truth_fork_workers(jobs, work, &dirs);
    collect(tmp, jobs);
    report();
    if (!getenv("EMA_TRUTH_KEEP"))
        tmpdir_remove(tmp);
    return th_done();
}
