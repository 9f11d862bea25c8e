/* truth_session.c - see truth_session.h. */
#define _XOPEN_SOURCE 700
#include "truth_session.h"
#include "report_story.h"

#include <dirent.h>
#include <jansson.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <sys/wait.h>
#include <unistd.h>

#include "tmpdir.h"


const char *truth_gen_bin(const char *argv0)
{
    static char path[4096];
    const char *env = getenv("EMA_TRUTHGEN");
    if (env && *env)
        return env;
    const char *slash = strrchr(argv0, '/');
    int len = slash ? (int)(slash - argv0) : 1;
    snprintf(path, sizeof path, "%.*s/truthgen", len, slash ? argv0 : ".");
    return path;
}

int truth_gen(const char *gen, const char *args, const char *dir, const char *truth_csv,
              char *describe, size_t n)
{
    char cmd[12288];
    snprintf(cmd, sizeof cmd, "'%.4000s' %.2000s -o '%.3000s'%s%.3000s%s", gen, args, dir,
             truth_csv ? " --truth '" : "", truth_csv ? truth_csv : "", truth_csv ? "'" : "");
    FILE *p = popen(cmd, "r");
    if (!p)
        return -1;
    describe[0] = 0;
    if (!fgets(describe, (int)n, p))
        describe[0] = 0;
    describe[strcspn(describe, "\n")] = 0;
    char rest[512];
    while (fgets(rest, sizeof rest, p))
        ;
    int rc = pclose(p);
    return rc == 0 ? 0 : -1;
}

/* $EMA_BIN (each sanitizer build sets its own), else the normal build's. */
static const char *ema_bin(void)
{
    const char *b = getenv("EMA_BIN");
    return b && *b ? b : "build/ema";
}

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static double num(json_t *o, const char *key)
{
    json_t *v = json_object_get(o, key);
    return json_is_number(v) ? json_number_value(v) : 0;
}

truth_outcome truth_run_pipeline(const char *session, const char *out)
{
    truth_outcome r;
    memset(&r, 0, sizeof r);
    char cmd[8192], path[4096];
    char cli_path[4200];
    snprintf(cli_path, sizeof cli_path, "%.4000s.cli.txt", out);
    snprintf(cmd, sizeof cmd, "'%.1000s' --quiet run '%.2000s' -o '%.2000s' >'%.2000s' 2>&1",
             ema_bin(), session, out, cli_path);
    double t0 = now_s();
    int rc = system(cmd);
    r.seconds = now_s() - t0;
    snprintf(path, sizeof path, "%.4000s/diagnosis.json", out);
    json_error_t je;
    json_t *root = rc == 0 ? json_load_file(path, 0, &je) : NULL;
    if (!root)
        return r;
    const char *c = json_string_value(json_object_get(root, "cause"));
    snprintf(r.cause, sizeof r.cause, "%s", c ? c : "");
    r.gain = num(json_object_get(root, "gain"), "frf_error_heldout_reduction");
    r.base_ratio = num(json_object_get(json_object_get(root, "baseline"), "errors"),
                       "frf_heldout_over_noise");
    const char *leg = json_string_value(json_object_get(json_object_get(root,
                                                                        "located_residual"),
                                                        "leg"));
    r.located = leg && leg[0] >= 'A' && leg[0] <= 'H' && !leg[1] ? leg[0] : 0;
    size_t k;
    json_t *w;
    size_t at = 0;
    json_array_foreach(json_object_get(root, "causes"), k, w) {
        const char *name = json_string_value(w);
        if (name && at < sizeof r.causes)
            at += (size_t)snprintf(r.causes + at, sizeof r.causes - at, "%s%s", k ? "," : "",
                                   name);
        r.ncauses++;
    }
    r.remaining_ratio = num(json_object_get(root, "remaining"), "frf_heldout_over_noise");
    char *cli = tmpdir_slurp(cli_path);
    r.story_ok = !report_story_check(out, cli, r.story_why, sizeof r.story_why);
    free(cli);
    remove(cli_path);
    size_t i;
    json_t *cand;
    r.best_ratio = -1;
    json_array_foreach(json_object_get(root, "candidates"), i, cand) {
        double q = num(cand, "frf_heldout_over_noise");
        const char *nm = json_string_value(json_object_get(cand, "cause"));
        if (nm && q > 0 && (r.best_ratio < 0 || q < r.best_ratio)) {
            r.best_ratio = q;
            snprintf(r.best, sizeof r.best, "%s", nm);
            r.best_z = num(cand, "z");
            r.best_explained = num(cand, "excess_error_explained");
        }
    }
    r.ok = 1;
    json_decref(root);
    return r;
}

static int contains(const char *path, const char *word)
{
    char *text = tmpdir_slurp(path);
    int hit = text && strstr(text, word) != NULL;
    free(text);
    return hit;
}

static int leaks(const char *dir, const char *cause)
{
    char path[4200];
    snprintf(path, sizeof path, "%.4000s/session.ini", dir);
    int bad = contains(path, cause);
    snprintf(path, sizeof path, "%.4000s/points.csv", dir);
    bad |= contains(path, cause);
    snprintf(path, sizeof path, "%.4000s/records", dir);
    DIR *d = opendir(path);
    struct dirent *e;
    while (d && (e = readdir(d)))
        bad |= strstr(e->d_name, cause) != NULL;
    if (d)
        closedir(d);
    return bad;
}

int truth_case(const char *gen, const char *tmp, const char *label, const char *args,
               const char *cause, truth_outcome *out, char *describe, size_t n, int *leak)
{
    char dir[4200], res[4200];
    snprintf(dir, sizeof dir, "%.4000s/%.100s", tmp, label);
    snprintf(res, sizeof res, "%.4000s/%.100s.out", tmp, label);
    memset(out, 0, sizeof *out);
    *leak = 0;
    if (truth_gen(gen, args, dir, NULL, describe, n))
        return -1;
    *leak = leaks(dir, cause);
    *out = truth_run_pipeline(dir, res);
    if (!getenv("EMA_TRUTH_KEEP")) {
        tmpdir_remove(dir);
        tmpdir_remove(res);
    }
    return 0;
}

int truth_causes_are(const truth_outcome *r, const char *want, const char *want2)
{
    char a[160], b[160];
    snprintf(a, sizeof a, "%s,%s", want, want2 ? want2 : "");
    snprintf(b, sizeof b, "%s,%s", want2 ? want2 : "", want);
    if (!want2)
        return !strcmp(r->causes, want);
    return r->ncauses == 2 && (!strcmp(r->causes, a) || !strcmp(r->causes, b));
}

void truth_fork_workers(int jobs, void (*work)(int job, int jobs, void *user), void *user)
{
    pid_t pid[16];
    if (jobs > 16)
        jobs = 16;
    for (int j = 0; j < jobs; j++) {
        pid[j] = fork();
        if (pid[j] == 0) {
            work(j, jobs, user);
            _exit(0);
        }
    }
    for (int j = 0; j < jobs; j++)
        if (pid[j] > 0)
            waitpid(pid[j], NULL, 0);
}

int truth_listed_cause(const char *word)
{
    static const char *const listed[] = {"body-split", "bilateral-asymmetry",
                                         "frequency-dependent-damping", "leg-flexibility",
                                         "non-uniform-input"};
    for (size_t i = 0; i < sizeof listed / sizeof *listed; i++)
        if (!strcmp(word, listed[i]))
            return 1;
    return 0;
}
