/* test_cluster.c - batches beyond `ema batch`: contrib/ema-slurm.sh against
 * a real Slurm started on this machine (tests/cluster/slurm.sh), and the
 * GNU parallel recipe of docs/batch.md run as the document writes it
 * (tests/cluster/parallel.sh).  Three small sessions, one with a broken
 * manifest: both ways must end with a summary listing two finished
 * sessions and the failed one with its reason, and the same modes as a
 * plain `ema run`.  That part starts daemons and takes minutes: EMA_LONG=1
 * only (make check-long), skipped there where Slurm or parallel cannot
 * run (not installed, not root).  make check runs the quick part: the
 * script's task and collect steps as an array task would run them (on a
 * session that fails at once), its usage errors, and the recipe as read
 * from the document.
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

static int sh(const char *cmd)
{
    return run_status(cmd);
}

/* contrib/ema-slurm.sh without Slurm: what one array task and the
 * collector do, its refusals; the parallel recipe as the document has it. */
static void quick_checks(const char *dir)
{
    char root[512], out[512], cmd[4096], path[1024];
    snprintf(root, sizeof root, "%s/quick", dir);
    snprintf(out, sizeof out, "%s/quick-out", dir);
    snprintf(cmd, sizeof cmd, "mkdir -p %s/bad", root);
    CHECK(sh(cmd) == 0, "quick: a session folder");
    snprintf(path, sizeof path, "%s/bad/session.ini", root);
    CHECK(tmpdir_write(path, "[session]\nspecimen = Q\n") == 0, "quick: a manifest without a rate");
    CHECK(sh("bash -n contrib/ema-slurm.sh && sh -n tests/cluster/slurm.sh && "
             "sh -n tests/cluster/parallel.sh") == 0,
          "the Slurm script and the test helpers parse");
    snprintf(cmd, sizeof cmd, "bash contrib/ema-slurm.sh bogus %s %s >/dev/null 2>&1", root, out);
    CHECK(sh(cmd) == 2, "ema-slurm.sh with an unknown step exits 2");
    snprintf(cmd, sizeof cmd, "mkdir -p %s && printf 'bad\n' >%s/sessions.txt && "
             "env -u SLURM_ARRAY_TASK_ID bash contrib/ema-slurm.sh task %s %s >%s/task.txt 2>&1",
             out, out, root, out, dir);
    CHECK(sh(cmd) != 0, "a task outside a Slurm array refuses");
    snprintf(path, sizeof path, "%s/task.txt", dir);
    char *text = tmpdir_slurp(path);
    CHECK(text && strstr(text, "not inside a Slurm array task"), "... saying why");
    free(text);
    snprintf(cmd, sizeof cmd, "SLURM_ARRAY_TASK_ID=0 EMA=%s bash contrib/ema-slurm.sh task %s %s",
             th_ema_bin(), root, out);
    CHECK(sh(cmd) == 1, "array task 0 runs ema run on line 1 of sessions.txt, which fails");
    snprintf(cmd, sizeof cmd, "EMA=%s bash contrib/ema-slurm.sh collect %s %s >/dev/null 2>&1",
             th_ema_bin(), root, out);
    CHECK(sh(cmd) == 3, "the collector writes the summary and exits 3 for the failed task");
    char *bad = row(out, "bad");
    CHECK(bad && strstr(bad, ",failed,") && strstr(bad, "sample_rate"),
          "the summary lists the task's session as failed with its reason (%s)", bad ? bad : "-");
    free(bad);
    snprintf(cmd, sizeof cmd, "mkdir -p %s/empty && bash contrib/ema-slurm.sh submit %s/empty "
             "%s/empty-out >/dev/null 2>&1", dir, dir, dir);
    CHECK(sh(cmd) == 1, "submit refuses a root without sessions");
    snprintf(cmd, sizeof cmd, "sh tests/cluster/parallel.sh --print ema /R /O >%s/recipe.txt",
             dir);
    CHECK(sh(cmd) == 0, "docs/batch.md has the GNU parallel recipe");
    snprintf(path, sizeof path, "%s/recipe.txt", dir);
    text = tmpdir_slurp(path);
    CHECK(text && strstr(text, "mkdir -p /O\n") && strstr(text, "cd /R\n") &&
              strstr(text, "parallel -j 2 --joblog /O/parallel.log") &&
              strstr(text, "ema run {} -o /O/{}") &&
              strstr(text, "ema batch /R -o /O --summary-only"),
          "the recipe makes OUT, runs ema run per session under parallel, then the summary");
    free(text);
}

int main(void)
{
    uint64_t seed = th_seed("test_cluster", 5);
    char dir[256], root[512], path[1024], ref[512], out[512], work[512], log[512], args[4096];
    CHECK(tmpdir_make("ema_cluster", dir, sizeof dir) == 0, "scratch folder");
    quick_checks(dir);
    const char *lng = getenv("EMA_LONG");
    if (!lng || strcmp(lng, "1")) {
        printf("# the Slurm and GNU parallel runs are long-only (EMA_LONG=1, make check-long)\n");
        CHECK(tmpdir_remove(dir) == 0, "clean up");
        return th_done();
    }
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
    snprintf(cmd, sizeof cmd, "%s run %s/lab/a -o %s >%s.log 2>&1", th_ema_bin(), root, ref, ref);
    CHECK(run_status(cmd) == 0, "plain ema run of lab/a, the reference");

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
