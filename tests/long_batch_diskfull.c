/* long_batch_diskfull.c - `ema batch -j 2` over 40 sessions while the disk
 * fills (make check-long; the quick variant is test_batch_diskfull.c).
 *
 * The outputs go to a tmpfs mounted for the test and sized from one
 * session's outputs so that it runs out of space about 40 % of the way
 * through.  The batch must report every session that did not finish,
 * leave no half-written file (every JSON parses, every UFF reads, no
 * temporary is left), and, once space is freed (the tmpfs is remounted
 * larger), a rerun must finish the rest, skip what was done, and give
 * the same results as `ema run` on a disk with room.  The batch runs on a
 * terminal (script(1)), so its progress line with the ETA is exercised
 * too.  Mounting needs root: skipped without it.
 * EMA_DISKFULL_SESSIONS=N runs N sessions instead of 40.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "harness.h"
#include "lib/session_gen.h"
#include "lib/tmpdir.h"
#include "lib/tmpfs.h"

static int exists(const char *path)
{
    struct stat sb;
    return stat(path, &sb) == 0;
}

static int count_lines_with(const char *text, const char *what)
{
    int n = 0;
    for (const char *p = text; p && (p = strstr(p, what)); p += strlen(what))
        n++;
    return n;
}

int main(void)
{
    uint64_t seed = th_seed("long_batch_diskfull", 16);
    if (geteuid() != 0 || run_status("command -v script >/dev/null 2>&1") != 0) {
        TH_SKIP("mounting a small tmpfs needs root (and script(1))");
        return th_done();
    }
    char dir[256], root[512], out[512], ref[512], path[1024], cmd[8192], tty[600];
    CHECK(tmpdir_make("ema_diskfull", dir, sizeof dir) == 0, "scratch folder");
    int n = 40;
    const char *ns = getenv("EMA_DISKFULL_SESSIONS");
    if (ns && atoi(ns) >= 4)
        n = atoi(ns);
    snprintf(root, sizeof root, "%s/season", dir);
    snprintf(out, sizeof out, "%s/out", dir);
    snprintf(ref, sizeof ref, "%s/ref", dir);
    snprintf(tty, sizeof tty, "%s/tty.txt", dir);
    int made = 0;
    for (int i = 0; i < n; i++) {
        char spec[32];
        snprintf(path, sizeof path, "%s/s%02d", root, i);
        snprintf(spec, sizeof spec, "DF-%02d", i);
        made += session_gen_small(path, spec, seed + (uint64_t)i) == 0;
    }
    CHECK(made == n, "%d small sessions written", n);

    /* one session on a disk with room: the reference, and the size */
    snprintf(cmd, sizeof cmd, "%s run %s/s00 -o %s/s00 >%s/ref.log 2>&1", th_ema_bin(), root, ref,
             dir);
    CHECK(run_status(cmd) == 0, "reference run of s00");
    snprintf(path, sizeof path, "%s/s00", ref);
    long long per = tmpfs_tree_bytes(path);
    long long size = per * n * 4 / 10;
    mkdir(out, 0755);
    char opts[64];
    snprintf(opts, sizeof opts, "size=%lldk", size / 1024 + 1);
    if (tmpfs_mount(out, opts) != 0) {
        TH_SKIP("cannot mount a tmpfs on %s", out);
        tmpdir_remove(dir);
        return th_done();
    }
    printf("# one session's outputs: %lld kB; tmpfs of %lld kB for %d sessions\n", per / 1024,
           size / 1024, n);

    time_t t0 = time(NULL);
    snprintf(cmd, sizeof cmd, "script -qec '%s batch %s -o %s -j 2' /dev/null >%s 2>&1; echo $?",
             th_ema_bin(), root, out, tty);
    char rcfile[700];
    snprintf(rcfile, sizeof rcfile, "%s/rc", dir);
    char full[9000];
    snprintf(full, sizeof full, "(%s) >%s", cmd, rcfile);
    run_status(full);
    double first_s = difftime(time(NULL), t0);
    char *rc_text = tmpdir_slurp(rcfile);
    int rc = rc_text ? atoi(rc_text) : -1;
    free(rc_text);
    char *screen = tmpdir_slurp(tty);
    int done = 0, reported = 0, unreported = 0;
    for (int i = 0; i < n; i++) {
        char rel[16];
        snprintf(rel, sizeof rel, "s%02d", i);
        snprintf(path, sizeof path, "%s/%s/run.json", out, rel);
        if (exists(path)) {
            done++;
            continue;
        }
        char line[64];
        snprintf(line, sizeof line, "] %s FAILED", rel);
        if (screen && strstr(screen, line))
            reported++;
        else
            unreported++;
    }
    int nospace = count_lines_with(screen, "No space left") +
                  count_lines_with(screen, "no space left");
    printf("# first run: exit %d in %.0f s, %d finished, %d failed (%d messages name the full "
           "disk)\n",
           rc, first_s, done, n - done, nospace);
    CHECK(done >= 1 && done < n, "the disk filled mid-batch (%d of %d finished)", done, n);
    CHECK(rc == 3 || rc == 1, "the batch exits 3 (sessions failed) or 1 (its summary could not "
                              "be written either), not 0 (exit %d)", rc);
    CHECK(unreported == 0 && reported == n - done,
          "every unfinished session is reported FAILED (%d reported, %d not)", reported,
          unreported);
    CHECK(nospace > 0, "the reasons say the disk is full");
    CHECK(screen && strstr(screen, ", ETA ") && strstr(screen, "\r\033[Kbatch: "),
          "the terminal showed the progress line with an ETA");
    free(screen);
    int files;
    char bad[1024];
    CHECK(tmpfs_tree_whole(out, &files, bad, sizeof bad) == 0,
          "no half-written output: %d files, every JSON, UFF and HTML whole, no temporary left "
          "(first bad: %s)", files, bad);

    /* free space: the tmpfs grows to room for every session */
    snprintf(cmd, sizeof cmd, "mount -o remount,size=%lldk %s", per * (n + 4) / 1024, out);
    CHECK(run_status(cmd) == 0, "space freed (tmpfs remounted larger)");
    t0 = time(NULL);
    snprintf(cmd, sizeof cmd, "%s batch %s -o %s -j 2 >%s/rerun.log 2>&1", th_ema_bin(), root,
             out, dir);
    rc = run_status(cmd);
    double rerun_s = difftime(time(NULL), t0);
    int all = 0;
    for (int i = 0; i < n; i++) {
        snprintf(path, sizeof path, "%s/s%02d/run.json", out, i);
        all += exists(path);
    }
    snprintf(path, sizeof path, "%s/rerun.log", dir);
    char *rerun = tmpdir_slurp(path);
    int skipped = count_lines_with(rerun, "up to date, skipped");
    free(rerun);
    printf("# rerun: exit %d in %.0f s, %d finished, %d skipped as up to date\n", rc, rerun_s,
           all, skipped);
    CHECK(rc == 0 && all == n, "the rerun finishes the rest: all %d sessions done", n);
    CHECK(skipped == done, "the %d sessions finished before the disk filled are skipped (%d)",
          done, skipped);
    snprintf(path, sizeof path, "%s/summary.csv", out);
    char *csv = tmpdir_slurp(path);
    CHECK(csv && count_lines_with(csv, ",ok") == n && !strstr(csv, ",failed,"),
          "summary.csv lists every session ok");
    free(csv);

    /* identical results: s00 (finished before the disk filled) and the last
     * session (failed, then rerun) against runs on a disk with room */
    char last[16];
    snprintf(last, sizeof last, "s%02d", n - 1);
    snprintf(cmd, sizeof cmd, "%s run %s/%s -o %s/%s >>%s/ref.log 2>&1", th_ema_bin(), root, last,
             ref, last, dir);
    CHECK(run_status(cmd) == 0, "reference run of %s", last);
    const char *names[] = {"frf.uff", "modes.json", "fit.json", "diagnosis.json"};
    const char *sessions[] = {"s00", last};
    int same = 0, total = 0;
    for (int s = 0; s < 2; s++)
        for (int f = 0; f < 4; f++) {
            char a[1024], b[1024];
            snprintf(a, sizeof a, "%s/%s/%s", out, sessions[s], names[f]);
            snprintf(b, sizeof b, "%s/%s/%s", ref, sessions[s], names[f]);
            int ok = tmpdir_same_text(a, b);
            same += ok;
            total++;
            if (!ok)
                printf("      differs: %s\n", a);
        }
    CHECK(same == total, "results identical to runs with room (%d of %d files, s00 and %s)", same,
          total, last);
    CHECK(tmpfs_tree_whole(out, &files, bad, sizeof bad) == 0,
          "after the rerun: %d files, all whole (first bad: %s)", files, bad);

    CHECK(tmpfs_unmount(out) == 0, "tmpfs unmounted");
    CHECK(tmpdir_remove(dir) == 0, "clean up");
    return th_done();
}
