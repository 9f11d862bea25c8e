/* test_faults_kill.c - `ema batch` killed (SIGKILL, whole process group) at
 * random moments, then rerun, ends with the same results as an
 * uninterrupted batch; between the kill and the rerun every output present
 * under its final name is whole, and after the rerun no temporary is left.
 *
 * tests/test_batch.c kills once at a fixed point (after the first
 * modes.json).  Here the moment is drawn uniformly over the length of an
 * uninterrupted batch, for several seeds, so kills land inside acquire,
 * identify, fit, diagnose and report, and inside the commits.  It takes
 * several minutes, so it runs only with EMA_LONG=1 (make check-long) or
 * EMA_LONG=test_faults_kill (CI), and is counted as skipped otherwise;
 * EMA_KILLS sets the number of kills (default 4).
 */
#include <dirent.h>
#include <jansson.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "harness.h"
#include "lib/session_gen.h"
#include "lib/tmpdir.h"
#include "uff.h"

static const char *ema_bin;

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Start `ema batch root -o out -j 2` in its own process group. */
static pid_t start_batch(const char *root, const char *out)
{
    pid_t pid = fork();
    if (pid == 0) {
        setpgid(0, 0);
        char cmd[2048];
        snprintf(cmd, sizeof cmd, "exec '%s' batch '%s' -o '%s' -j 2 >'%s.log' 2>&1", ema_bin,
                 root, out, out);
        execl("/bin/sh", "sh", "-c", cmd, (char *)NULL);
        _exit(127);
    }
    if (pid > 0)
        setpgid(pid, pid);
    return pid;
}

static int wait_status(pid_t pid)
{
    int st = 0;
    if (waitpid(pid, &st, 0) != pid)
        return -1;
    return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

/* Outputs compared between the killed-and-rerun and the reference batch
 * (the ones without timings or paths of their own run). */
static const char *const compared[] = {"acquire.json", "frf.uff",   "coherence.uff",
                                       "modes.json",   "modes.uff", "fit.json"};
enum { NCOMPARED = sizeof compared / sizeof compared[0] };
static const char *const sessions[] = {"s1", "s2"};
enum { NSESSION = 2 };

/* Every .json in dir parses and every .uff reads; the first broken one
 * into bad.  Temporaries (".NAME.tmp.PID") are counted in *ntmp. */
static int whole_outputs(const char *dir, char *bad, size_t n, int *ntmp)
{
    DIR *d = opendir(dir);
    if (!d)
        return 1;
    int ok = 1;
    struct dirent *e;
    while ((e = readdir(d))) {
        if (e->d_name[0] == '.') {
            *ntmp += strstr(e->d_name, ".tmp.") != NULL;
            continue;
        }
        const char *dot = strrchr(e->d_name, '.');
        char path[2048];
        snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
        int whole = 1;
        if (dot && !strcmp(dot, ".json")) {
            json_error_t je;
            json_t *j = json_load_file(path, 0, &je);
            whole = j != NULL;
            json_decref(j);
        } else if (dot && !strcmp(dot, ".uff")) {
            uff_file *f = NULL;
            ema_error err;
            whole = uff_read_file(path, &f, &err) == EMA_OK && uff_count(f) > 0;
            uff_file_free(f);
        }
        if (!whole && ok) {
            snprintf(bad, n, "%s", path);
            ok = 0;
        }
    }
    closedir(d);
    return ok;
}

int main(void)
{
    uint64_t rng = th_seed("test_faults_kill", 5);
    if (!th_long("test_faults_kill")) {
        TH_SKIP("random kills run only with EMA_LONG=1 (make check-long) or "
                "EMA_LONG=test_faults_kill");
        return th_done();
    }
    ema_bin = th_ema_bin();
    const char *ek = getenv("EMA_KILLS");
    int nkill = ek && *ek ? atoi(ek) : 4;

    char dir[256], root[512], ref[512];
    CHECK(tmpdir_make("test_faults_kill", dir, sizeof dir) == 0, "scratch folder");
    snprintf(root, sizeof root, "%s/lab", dir);
    for (int s = 0; s < NSESSION; s++) {
        char sd[700];
        snprintf(sd, sizeof sd, "%s/%s", root, sessions[s]);
        CHECK(session_gen_small(sd, sessions[s], th_rand_u64(&rng)) == 0, "session %s written",
              sessions[s]);
    }
    snprintf(ref, sizeof ref, "%s/ref", dir);
    double t0 = now_s();
    int rc = wait_status(start_batch(root, ref));
    double t_ref = now_s() - t0;
    CHECK(rc == 0, "uninterrupted batch: exit 0 in %.1f s", t_ref);

    for (int k = 0; k < nkill; k++) {
        char out[600], bad[2048] = "";
        snprintf(out, sizeof out, "%s/kill%d", dir, k);
        double at = (0.05 + 0.9 * th_rand_uniform(&rng)) * t_ref;
        pid_t pid = start_batch(root, out);
        struct timespec ts = {(time_t)at, (long)((at - (double)(time_t)at) * 1e9)};
        nanosleep(&ts, NULL);
        kill(-pid, SIGKILL);
        wait_status(pid);
        int whole = 1, ntmp = 0;
        for (int s = 0; s < NSESSION; s++) {
            char sd[700];
            snprintf(sd, sizeof sd, "%s/%s", out, sessions[s]);
            whole &= whole_outputs(sd, bad, sizeof bad, &ntmp);
        }
        CHECK(whole, "kill %d at %.1f s: every output under its final name is whole%s%s", k, at,
              whole ? "" : ": ", bad);
        printf("# kill %d: %d temporary file(s) left by the killed processes\n", k, ntmp);
        rc = wait_status(start_batch(root, out));
        CHECK(rc == 0, "kill %d: rerun exits 0", k);
        /* the rerun's writers remove the temporaries of the killed ones */
        int left = 0;
        for (int s = 0; s < NSESSION; s++) {
            char sd[700];
            snprintf(sd, sizeof sd, "%s/%s", out, sessions[s]);
            whole_outputs(sd, bad, sizeof bad, &left);
        }
        CHECK(left == 0, "kill %d: no temporary file left after the rerun (%d)", k, left);
        int same = 1;
        for (int s = 0; s < NSESSION; s++)
            for (int f = 0; f < NCOMPARED; f++) {
                char a[1200], b[1200];
                snprintf(a, sizeof a, "%s/%s/%s", ref, sessions[s], compared[f]);
                snprintf(b, sizeof b, "%s/%s/%s", out, sessions[s], compared[f]);
                if (!tmpdir_same_text(a, b)) {
                    if (same)
                        printf("# kill %d: %s/%s differs\n", k, sessions[s], compared[f]);
                    same = 0;
                }
            }
        CHECK(same, "kill %d at %.1f s: rerun gives the uninterrupted results", k, at);
    }
    CHECK(tmpdir_remove(dir) == 0, "clean up");
    return th_done();
}
