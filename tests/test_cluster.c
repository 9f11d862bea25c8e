/* test_cluster.c - batches beyond `ema batch`, quickly: contrib/ema-slurm.sh's
 * task and collect steps run as a Slurm array task would run them (on a
 * session that fails at once), its refusals, and the GNU parallel recipe
 * as docs/batch.md has it.  The real runs, against a Slurm started on this
 * machine and with GNU parallel, are tests/long_cluster.c (make
 * check-long).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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
    th_seed("test_cluster", 1);
    char dir[256];
    CHECK(tmpdir_make("ema_cluster_q", dir, sizeof dir) == 0, "scratch folder");
    quick_checks(dir);
    CHECK(tmpdir_remove(dir) == 0, "clean up");
    return th_done();
}
