/* test_batch_diskfull.c - `ema batch` when its disk is full, quickly.
 *
 * A 256 kB tmpfs filled to the last byte, with sessions that fail at once
 * (a manifest without its sample rate): both are reported as failed on
 * the full device, the summary that cannot be rewritten is named with the
 * reason and left as it was (whole), no temporary is left, and once space
 * is freed the rerun writes the summary again.  The real load test, 40
 * sessions while the disk fills, is tests/long_batch_diskfull.c (make
 * check-long).  Mounting needs root: skipped without it.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "harness.h"
#include "lib/session_gen.h"
#include "lib/tmpdir.h"
#include "lib/tmpfs.h"

int main(void)
{
    th_seed("test_batch_diskfull", 1);
    if (geteuid() != 0) {
        TH_SKIP("mounting a small tmpfs needs root");
        return th_done();
    }
    char dir[256];
    CHECK(tmpdir_make("ema_diskfull_q", dir, sizeof dir) == 0, "scratch folder");
    char root[512], out[512], cmd[4096], path[1024], log[600];
    snprintf(root, sizeof root, "%s/q-season", dir);
    snprintf(out, sizeof out, "%s/q-out", dir);
    snprintf(log, sizeof log, "%s/q.log", dir);
    for (int i = 0; i < 2; i++) {
        snprintf(cmd, sizeof cmd, "mkdir -p %s/q%d && printf '[session]\\nspecimen = Q%d\\n' "
                 ">%s/q%d/session.ini", root, i, i, root, i);
        run_status(cmd);
    }
    mkdir(out, 0755);
    if (tmpfs_mount(out, "size=256k") != 0) {
        TH_SKIP("cannot mount a tmpfs on %s", out);
        tmpdir_remove(dir);
        return th_done();
    }
    snprintf(cmd, sizeof cmd, "%s batch %s -o %s -j 2 >%s 2>&1", th_ema_bin(), root, out, log);
    CHECK(run_status(cmd) == 3, "quick: with room, two failing sessions: exit 3");
    char csv[700], before[700];
    snprintf(csv, sizeof csv, "%s/summary.csv", out);
    snprintf(before, sizeof before, "%s/summary-before.csv", dir);
    char *text = tmpdir_slurp(csv);
    CHECK(text && tmpdir_write(before, text) == 0 && strstr(text, "sample_rate"),
          "quick: the summary names the reason");
    free(text);
    /* fill the file system to its last byte */
    snprintf(cmd, sizeof cmd, "dd if=/dev/zero of=%s/filler bs=4k >/dev/null 2>&1; true", out);
    run_status(cmd);
    snprintf(cmd, sizeof cmd, "%s batch %s -o %s -j 2 --force >%s 2>&1", th_ema_bin(), root, out,
             log);
    int rc = run_status(cmd);
    text = tmpdir_slurp(log);
    CHECK(rc == 1 && text && strstr(text, "q0 FAILED") && strstr(text, "q1 FAILED"),
          "quick: on a full device both sessions are reported FAILED and the batch exits 1 "
          "(its summary could not be written)");
    CHECK(text && strstr(text, "summary.csv: write failed: No space left on device"),
          "quick: the summary that could not be rewritten is named, with the reason");
    free(text);
    CHECK(tmpdir_same_text(csv, before), "quick: the old summary.csv is left whole, unchanged");
    int files;
    char bad[1024];
    CHECK(tmpfs_tree_whole(out, &files, bad, sizeof bad) == 0,
          "quick: every file whole, no temporary left on the full device (%d files, first bad: "
          "%s)", files, bad);
    snprintf(path, sizeof path, "%s/filler", out);
    unlink(path);
    snprintf(cmd, sizeof cmd, "%s batch %s -o %s -j 2 >%s 2>&1", th_ema_bin(), root, out, log);
    CHECK(run_status(cmd) == 3, "quick: space freed, the rerun runs both again: exit 3");
    text = tmpdir_slurp(csv);
    CHECK(text && strstr(text, "q0,Q0") && strstr(text, "sample_rate") &&
              !strstr(text, "no space"),
          "quick: the reasons are the sessions' own again");
    free(text);
    CHECK(tmpfs_unmount(out) == 0, "quick: tmpfs unmounted");
    CHECK(tmpdir_remove(dir) == 0, "clean up");
    return th_done();
}
