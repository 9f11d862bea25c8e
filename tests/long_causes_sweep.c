/* long_causes_sweep.c - the held-out sweep of the search for several
 * causes on the independent truth (make check-long): sessions with two
 * hidden effects at once (every pair of listed causes), single causes,
 * no effect, and a leg off the plate.  One line per session, then the
 * figures the search is judged by:
 *   - two causes: both named (in either order), at least 80 %;
 *   - single causes: no second cause named, at least 95 %;
 *   - none: no cause named (the rate with its 95 % upper bound);
 *   - a leg off the plate: unexplained with that leg located, every one.
 *
 * The seeds are docs/diagnosis.md's fifth held-out set (11001-11304, 64
 * sessions: 20 none, each cause at sizes 0.8 and 1 twice, each of the ten
 * pairs of causes twice at 0.8 (bilateral asymmetry at 1, the size the
 * single-cause runs find it reliably from), four legs off the plate); they
 * are not for development.  The thresholds above were fixed before the set
 * was first run.  EMA_TRUTH_JOBS=N runs N sessions at a time (default 2);
 * EMA_TRUTH_KEEP keeps the sessions and outputs. */
#define _XOPEN_SOURCE 700
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "lib/tmpdir.h"
#include "lib/truth_session.h"

static const char *const causes[5] = {"body-split", "bilateral-asymmetry",
                                      "frequency-dependent-damping", "leg-flexibility",
                                      "non-uniform-input"};

enum { KIND_NONE, KIND_ONE, KIND_TWO, KIND_LOST, MAXCASE = 80 };

typedef struct {
    int kind;
    int c1, c2;     /* causes (index in causes[], -1 none) */
    double s1, s2;  /* their sizes */
    unsigned seed;
} scase;

static scase cs[MAXCASE];
static int ncase;

/* The size a cause is hidden at in a pair: bilateral asymmetry at 1, the
 * others at 0.8. */
static double pair_size(int c)
{
    return c == 1 ? 1.0 : 0.8;
}

static void design(void)
{
    for (int i = 0; i < 20; i++)
        cs[ncase++] = (scase){KIND_NONE, -1, -1, 0, 0, 11001 + (unsigned)i};
    unsigned seed = 11101;
    for (int c = 0; c < 5; c++)
        for (int r = 0; r < 4; r++)
            cs[ncase++] = (scase){KIND_ONE, c, -1, r < 2 ? 0.8 : 1.0, 0, seed++};
    seed = 11201;
    for (int a = 0; a < 5; a++)
        for (int b = a + 1; b < 5; b++)
            for (int r = 0; r < 2; r++)
                cs[ncase++] = (scase){KIND_TWO, a, b, pair_size(a), pair_size(b), seed++};
    for (int r = 0; r < 4; r++)
        cs[ncase++] = (scase){KIND_LOST, -1, -1, 1.0, 0, 11301 + (unsigned)r};
}

static void args_of(const scase *c, char *args, size_t n)
{
    if (c->kind == KIND_NONE)
        snprintf(args, n, "--cause none --size 0 --seed %u", c->seed);
    else if (c->kind == KIND_LOST)
        snprintf(args, n, "--cause lost-contact --size 1 --seed %u", c->seed);
    else if (c->kind == KIND_ONE)
        snprintf(args, n, "--cause %s --size %g --seed %u", causes[c->c1], c->s1, c->seed);
    else
        snprintf(args, n, "--cause %s --size %g --also %s --also-size %g --seed %u",
                 causes[c->c1], c->s1, causes[c->c2], c->s2, c->seed);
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
        args_of(c, args, sizeof args);
        snprintf(label, sizeof label, "c%03d", i);
        truth_outcome r;
        int leak;
        const char *word = c->kind == KIND_LOST ? "lost-contact"
                           : c->c1 >= 0        ? causes[c->c1]
                                               : "none";
        int rc = truth_case(gen, tmp, label, args, word, &r, desc, sizeof desc, &leak);
        fprintf(fp, "%d\t%d\t%d\t%s\t%.4g\t%.4g\t%.0f\t%c\t%s\n", i, rc == 0 && r.ok, leak,
                r.ok ? r.causes : "-", r.base_ratio, r.remaining_ratio, r.seconds,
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
    char causes[160];
    double base, remaining, secs;
    char located, desc[1024];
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
            if (sscanf(line, "%d\t%d\t%d\t%159[^\t]\t%lf\t%lf\t%lf\t%c\t%1023[^\n]", &i, &r.ok,
                       &r.leak, r.causes, &r.base, &r.remaining, &r.secs, &r.located,
                       r.desc) >= 8 &&
                i >= 0 && i < ncase)
                res[i] = r;
        }
        if (fp)
            fclose(fp);
    }
}

/* 1 when the comma list `list` holds word. */
static int has(const char *list, const char *word)
{
    size_t n = strlen(word);
    for (const char *p = list; (p = strstr(p, word)); p += n)
        if ((p == list || p[-1] == ',') && (p[n] == ',' || !p[n]))
            return 1;
    return 0;
}

static int count_of(const char *list)
{
    int n = list[0] ? 1 : 0;
    for (const char *p = list; *p; p++)
        n += *p == ',';
    return n;
}

/* The leg truthgen lifted off the plate, from its description; 0 when none. */
static char lifted_leg(const char *desc)
{
    const char *p = strstr(desc, "lost contact: leg ");
    return p ? p[strlen("lost contact: leg ")] : 0;
}

/* The 95 % upper bound of a rate with k events in n (exact, one-sided). */
static double upper95(int k, int n)
{
    double lo = (double)k / n, hi = 1;
    for (int it = 0; it < 60; it++) {
        double mid = 0.5 * (lo + hi), cdf = 0, term = pow(1 - mid, n);
        for (int j = 0; j <= k; j++) {
            cdf += term;
            term *= (double)(n - j) / (j + 1) * mid / (1 - mid);
        }
        if (cdf > 0.05)
            lo = mid;
        else
            hi = mid;
    }
    return hi;
}

static void report(void)
{
    int ran = 0, two = 0, two_both = 0, one = 0, one_alone = 0, one_right = 0, none = 0,
        none_false = 0, lost = 0, lost_named = 0, leaks = 0;
    for (int i = 0; i < ncase; i++) {
        const scase *c = &cs[i];
        const result *r = &res[i];
        char args[256];
        args_of(c, args, sizeof args);
        printf("# %-80s -> %-48s baseline %6.2f x, adopted %5.2f x, %3.0f s\n", args,
               r->ok ? r->causes : "(failed)", r->base, r->remaining, r->secs);
        ran += r->ok;
        leaks += r->leak;
        if (!r->ok)
            continue;
        if (c->kind == KIND_TWO) {
            two++;
            two_both += count_of(r->causes) == 2 && has(r->causes, causes[c->c1]) &&
                        has(r->causes, causes[c->c2]);
        } else if (c->kind == KIND_ONE) {
            one++;
            one_alone += count_of(r->causes) == 1;
            one_right += !strcmp(r->causes, causes[c->c1]);
        } else if (c->kind == KIND_NONE) {
            none++;
            int named = 0;
            for (int k = 0; k < 5; k++)
                named |= has(r->causes, causes[k]);
            none_false += named;
        } else {
            lost++;
            lost_named += !strcmp(r->causes, "unexplained") && r->located &&
                          r->located == lifted_leg(r->desc);
        }
    }
    printf("# two causes: both named in %d of %d (%.0f %%)\n", two_both, two,
           two ? 100.0 * two_both / two : 0);
    printf("# single causes: no second cause in %d of %d (%.0f %%); the right single word in "
           "%d\n", one_alone, one, one ? 100.0 * one_alone / one : 0, one_right);
    printf("# none: a cause named in %d of %d (rate %.1f %%, 95 %% upper bound %.1f %%)\n",
           none_false, none, none ? 100.0 * none_false / none : 0,
           none ? 100 * upper95(none_false, none) : 0);
    printf("# legs off the plate: unexplained with the lifted leg located in %d of %d\n",
           lost_named, lost);
    CHECK(ran == ncase, "the pipeline ran on every session (%d of %d)", ran, ncase);
    CHECK(!leaks, "no session names its cause (%d do)", leaks);
    CHECK(two && two_both >= 0.8 * two, "two causes: both named in at least 80 %% (%d of %d)",
          two_both, two);
    CHECK(one && one_alone >= 0.95 * one, "single causes: no second cause in at least 95 %% "
          "(%d of %d)", one_alone, one);
    CHECK(none_false == 0, "none: no cause named (%d of %d)", none_false, none);
    CHECK(lost_named == lost, "every leg off the plate is unexplained with that leg located "
          "(%d of %d)", lost_named, lost);
}

int main(int argc, char **argv)
{
    (void)argc;
    th_seed("long_causes_sweep", 11000);
    design();
    printf("# fifth held-out set (11001-11304): %d sessions\n", ncase);
    const char *js = getenv("EMA_TRUTH_JOBS");
    int jobs = js && atoi(js) > 0 ? atoi(js) : 2;
    const char *gen = truth_gen_bin(argv[0]);
    char tmp[4096];
    if (tmpdir_make("ema_causes_sweep", tmp, sizeof tmp)) {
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
