/* long_cluster.c - batches beyond `ema batch` (make check-long):
 * contrib/ema-slurm.sh against a real Slurm started on this machine
 * (tests/cluster/slurm.sh), and the GNU parallel recipe of docs/batch.md
 * run as the document writes it (tests/cluster/parallel.sh).  Three small
 * sessions, one with a broken manifest: both ways must end with a summary
 * listing two finished sessions and the failed one with its reason, and
 * the same modes as a plain `ema run`.  Skipped where Slurm or parallel
 * cannot run (not installed, not root).  The quick checks of the same
 * scripts are in test_cluster.c.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "harness.h"
#include "lib/session_gen.h"
#include "lib/tmpdir.h"

/* The summary.csv row of a session, or NULL. */
static char *row(const char *out, const char *rel)
{
    char path[1024];
    snprintf(path, sizeof path, "%s/summary.csv", out);
    char *csv = tmpdir_slurp(path), *found = NULL;
    for (char *l = csv ? strtok(csv, "\n") : NULL; l; l = strtok(NULL, "\n"))
        if (!strncmp(l, rel, strlen(rel)) && l[strlen(rel)] == ',')
            found = strdup(l);
    free(csv);
    return found;
}

static void check_summary(const char *how, const char *out, const char *ref)
{
    char *a = row(out, "lab/a"), *b = row(out, "lab/b"), *bad = row(out, "bad");
    CHECK(a && strstr(a, ",ok") && b && strstr(b, ",ok"),
          "%s: both good sessions finished (%s | %s)", how, a ? a : "-", b ? b : "-");
    CHECK(bad && strstr(bad, ",failed,") && strstr(bad, "sample_rate"),
          "%s: the broken session is listed as failed with its reason (%s)", how,
          bad ? bad : "-");
    char x[1024], y[1024];
    snprintf(x, sizeof x, "%s/lab/a/modes.json", out);
    snprintf(y, sizeof y, "%s/modes.json", ref);
    CHECK(tmpdir_same_text(x, y), "%s: the modes of lab/a are those of a plain ema run", how);
    free(a);
    free(b);
    free(bad);
}

/* Run a helper script; its exit status, 77 meaning "cannot run here". */
static int helper(const char *script, const char *args, const char *log, double *secs)
{
    char cmd[4096];
    snprintf(cmd, sizeof cmd, "sh tests/cluster/%s %s >%s 2>&1", script, args, log);
    time_t t0 = time(NULL);
    int rc = run_status(cmd);
    *secs = difftime(time(NULL), t0);
    char *text = tmpdir_slurp(log);
    printf("# %s (exit %d, %.0f s):\n%s", script, rc, *secs, text ? text : "");
    free(text);
    return rc;
}

int main(void)
{
    uint64_t seed = th_seed("long_cluster", 5);
    char dir[256], root[512], path[1024], ref[512], out[512], work[512], log[512], args[4096];
    CHECK(tmpdir_make("ema_cluster", dir, sizeof dir) == 0, "scratch folder");
    snprintf(root, sizeof root, "%s/season", dir);
    snprintf(path, sizeof path, "%s/lab/a", root);
    CHECK(session_gen_small(path, "A", seed) == 0, "session lab/a");
    snprintf(path, sizeof path, "%s/lab/b", root);
    CHECK(session_gen_small(path, "B", seed + 1) == 0, "session lab/b");
    snprintf(path, sizeof path, "%s/bad", root);
    CHECK(session_gen_small(path, "BAD", seed + 2) == 0, "session bad");
    snprintf(path, sizeof path, "%s/bad/session.ini", root);
    char *ini = tmpdir_slurp(path), *rate = ini ? strstr(ini, "sample_rate") : NULL;
    if (rate)
        rate[0] = ';';
    CHECK(rate && tmpdir_write(path, ini) == 0, "bad loses its sample rate");
    free(ini);

    snprintf(ref, sizeof ref, "%s/ref", dir);
    char cmd[4096];
    /* on a terminal (script(1)), which also shows ema run's progress line */
    snprintf(cmd, sizeof cmd, "script -qec '%s run %s/lab/a -o %s' /dev/null >%s.tty 2>&1",
             th_ema_bin(), root, ref, ref);
    CHECK(run_status(cmd) == 0, "plain ema run of lab/a, the reference");
    snprintf(path, sizeof path, "%s.tty", ref);
    char *tty = tmpdir_slurp(path);
    CHECK(tty && strstr(tty, "\r\033[Krun: [3/5] fit ") &&
              strstr(tty, "\r\033[Krun: [4/5] diagnose ") && strstr(tty, "run: done in"),
          "ema run on a terminal: the fit and diagnose progress lines redrawn in place");
    free(tty);

    char *ema = realpath(th_ema_bin(), NULL);
    double secs;
    snprintf(out, sizeof out, "%s/slurm-out", dir);
    snprintf(work, sizeof work, "%s/slurm", dir);
    snprintf(log, sizeof log, "%s/slurm.txt", dir);
    snprintf(args, sizeof args, "%s %s %s %s", ema ? ema : "ema", root, out, work);
    int rc = helper("slurm.sh", args, log, &secs);
    if (rc == 77) {
        TH_SKIP("Slurm cannot run here (see above)");
    } else {
        CHECK(rc == 0, "contrib/ema-slurm.sh: array of 3 tasks and the collector ran (%.0f s)",
              secs);
        check_summary("Slurm", out, ref);
    }

    snprintf(out, sizeof out, "%s/parallel-out", dir);
    snprintf(log, sizeof log, "%s/parallel.txt", dir);
    snprintf(args, sizeof args, "%s %s %s", ema ? ema : "ema", root, out);
    rc = helper("parallel.sh", args, log, &secs);
    if (rc == 77) {
        TH_SKIP("GNU parallel is not installed");
    } else {
        CHECK(rc == 3, "docs/batch.md's parallel recipe ran; the summary exits 3 for the failed "
                       "session (%.0f s)", secs);
        check_summary("GNU parallel", out, ref);
    }
    free(ema);
    CHECK(tmpdir_remove(dir) == 0, "clean up");
    return th_done();
}
