/* test_batch.c - `ema batch` as a lab runs it: several sessions, one bad,
 * N at a time; the summary; resuming; and a batch killed part-way that,
 * run again, ends with the same results as an uninterrupted one. */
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

static int batch(const char *root, const char *out, const char *extra)
{
    char cmd[4096];
    snprintf(cmd, sizeof cmd, "%s batch %s -o %s %s >%s.log 2>&1", th_ema_bin(), root, out, extra,
             out);
    return run_status(cmd);
}

static int exists(const char *path)
{
    struct stat sb;
    return stat(path, &sb) == 0;
}

/* The summary row of a session, or NULL. */
static char *summary_row(const char *out, const char *session)
{
    char path[1024];
    snprintf(path, sizeof path, "%s/summary.csv", out);
    char *csv = tmpdir_slurp(path);
    if (!csv)
        return NULL;
    char *row = NULL;
    for (char *line = strtok(csv, "\n"); line; line = strtok(NULL, "\n"))
        if (!strncmp(line, session, strlen(session)) && line[strlen(session)] == ',') {
            row = strdup(line);
            break;
        }
    free(csv);
    return row;
}

static int count(const char *text, const char *what)
{
    int n = 0;
    for (const char *p = text; p && (p = strstr(p, what)); p += strlen(what))
        n++;
    return n;
}

/* The <tr> of a session in a page (the text from its opening to "</tr>"). */
static char *row_of(const char *html, const char *rel)
{
    char href[256];
    snprintf(href, sizeof href, "href=\"./%s/", rel);
    const char *a = html ? strstr(html, href) : NULL;
    if (!a)
        return NULL;
    const char *b = a;
    while (b > html && strncmp(b, "<tr", 3))
        b--;
    const char *e = strstr(a, "</tr>");
    return e ? strndup(b, (size_t)(e - b)) : NULL;
}

/* summary.html: self-contained, every session linked, the rows carrying
 * what the filters use; and, in a headless browser, the filter given in
 * the address hides the other rows. */
static void check_summary_page(const char *out)
{
    char path[1024];
    snprintf(path, sizeof path, "%s/summary.html", out);
    char *html = tmpdir_slurp(path);
    CHECK(html && strstr(html, "<script>") && !strstr(html, "http:") && !strstr(html, "https:") &&
              !strstr(html, " src=") && !strstr(html, "<link"),
          "summary.html has its script inline and loads nothing");
    CHECK(count(html, "<tr class=") == 3 && count(html, "/report.html\"") == 2 &&
              count(html, "/ema.log\"") == 1,
          "one row per session: two reports and one log linked");
    char *s2 = row_of(html, "lab/s2"), *s1 = row_of(html, "lab/s1");
    CHECK(s2 && strstr(s2, "data-status=\"failed\"") && strstr(s2, "session.ini"),
          "the failed row is marked for the status filter and shows its reason");
    CHECK(s1 && strstr(s1, "data-status=\"ok\"") && strstr(s1, "data-cause=\"") &&
              strstr(s1, "data-gain=\""),
          "an ok row carries its cause and gain for the filters");
    CHECK(html && strstr(html, "id=\"f-cause\"") && strstr(html, "id=\"f-gain\"") &&
              strstr(html, "id=\"f-status\"") && strstr(html, "data-num=\"1\">gain"),
          "filters by cause, gain and status; the gain column sorts as a number");
    free(s1);
    free(s2);
    free(html);

    const char *browsers[] = {"chromium", "chromium-browser", "google-chrome"};
    const char *browser = NULL;
    char cmd[4096];
    for (size_t i = 0; i < sizeof browsers / sizeof browsers[0] && !browser; i++) {
        snprintf(cmd, sizeof cmd, "command -v %s >/dev/null 2>&1", browsers[i]);
        if (run_status(cmd) == 0)
            browser = browsers[i];
    }
    if (!browser) {
        TH_SKIP("no headless browser (chromium) for the summary.html DOM checks");
        return;
    }
    char dom[1024];
    snprintf(dom, sizeof dom, "%s/dom.html", out);
    snprintf(cmd, sizeof cmd,
             "%s --headless --no-sandbox --disable-gpu --dump-dom "
             "'file://%s#status=failed' >%s 2>/dev/null",
             browser, path, dom);
    int rc = run_status(cmd);
    html = tmpdir_slurp(dom);
    s1 = row_of(html, "lab/s1");
    s2 = row_of(html, "lab/s2");
    CHECK(rc == 0 && s1 && s2 && strstr(s1, "hidden") && !strstr(s2, "hidden") &&
              strstr(html, "1 of 3 sessions shown"),
          "in %s, summary.html#status=failed shows only the failed row", browser);
    free(s1);
    free(s2);
    free(html);
    snprintf(cmd, sizeof cmd,
             "%s --headless --no-sandbox --disable-gpu --dump-dom "
             "'file://%s#sort=session&desc=1' >%s 2>/dev/null",
             browser, path, dom);
    rc = run_status(cmd);
    html = tmpdir_slurp(dom);
    char *a = html ? strstr(html, "href=\"./s3/") : NULL, *b = html ? strstr(html, "href=\"./lab/s1/") : NULL;
    CHECK(rc == 0 && a && b && a < b && strstr(html, "3 of 3 sessions shown"),
          "sorting by session, descending, puts s3 before lab/s1");
    free(html);
}

/* The progress line: drawn in place on a terminal (run under script(1)),
 * absent from a log, silenced by --quiet. */
static void check_progress(const char *root, const char *out)
{
    if (run_status("command -v script >/dev/null 2>&1") != 0) {
        TH_SKIP("no script(1) to give ema batch a terminal");
        return;
    }
    char cmd[4096], tty[1024], logp[1024];
    snprintf(tty, sizeof tty, "%s.tty", out);
    snprintf(cmd, sizeof cmd, "script -qec '%s batch %s -o %s -j 2' /dev/null >%s 2>&1",
             th_ema_bin(), root, out, tty);
    run_status(cmd);
    char *t = tmpdir_slurp(tty);
    CHECK(t && strstr(t, "\r\033[Kbatch: 3/3 done, 0 running, 1 failed") &&
              strstr(t, "lab/s2 FAILED") && !strstr(t, "up to date, skipped"),
          "on a terminal: one updating line (3/3 done, 1 failed), the failure on its own line");
    free(t);
    snprintf(logp, sizeof logp, "%s.log", out);
    t = tmpdir_slurp(logp);
    CHECK(t && !strchr(t, '\033') && strstr(t, "up to date, skipped"),
          "in a log: plain lines, no terminal codes");
    free(t);
    snprintf(cmd, sizeof cmd, "script -qec '%s batch %s -o %s -j 2 --quiet' /dev/null >%s 2>&1",
             th_ema_bin(), root, out, tty);
    run_status(cmd);
    t = tmpdir_slurp(tty);
    CHECK(t && !strstr(t, "batch:"), "--quiet: no progress line on a terminal either");
    free(t);

    /* ema run: the stage on the line, which gives way to the error */
    snprintf(cmd, sizeof cmd, "script -qec '%s run %s/lab/s2 -o %s.run' /dev/null >%s 2>&1",
             th_ema_bin(), root, out, tty);
    run_status(cmd);
    t = tmpdir_slurp(tty);
    CHECK(t && strstr(t, "\r\033[Krun: [1/5] acquire") &&
              strstr(t, "\r\033[Kema: ") && strstr(t, "session.ini"),
          "ema run on a terminal: [1/5] acquire, then the error on a clean line");
    free(t);
    /* the fit and diagnose lines of a full run: tests/long_cluster.c */
}

int main(void)
{
    uint64_t seed = th_seed("test_batch", 11);
    char dir[256], root[512], path[1024], out[512], out2[512];
    CHECK(tmpdir_make("ema_batch", dir, sizeof dir) == 0, "scratch folder");
    snprintf(root, sizeof root, "%s/season", dir);
    snprintf(path, sizeof path, "%s/lab/s1", root);
    CHECK(session_gen_small(path, "S-1", seed) == 0, "session s1 written");
    snprintf(path, sizeof path, "%s/s3", root);
    CHECK(session_gen_small(path, "S-3", seed + 1) == 0, "session s3 written");
    snprintf(path, sizeof path, "%s/lab/s2", root);
    CHECK(session_gen_small(path, "S-2", seed + 2) == 0, "session s2 written");
    /* s2 loses its sample rate: a manifest error the batch must report */
    snprintf(path, sizeof path, "%s/lab/s2/session.ini", root);
    char *ini = tmpdir_slurp(path);
    char *rate = ini ? strstr(ini, "sample_rate") : NULL;
    if (rate)
        rate[0] = ';';
    CHECK(rate && tmpdir_write(path, ini) == 0, "s2 manifest broken");
    free(ini);

    snprintf(out, sizeof out, "%s/out", dir);
    CHECK(batch(root, out, "-j 2") == 3, "a batch with a failed session exits 3");
    char *r1 = summary_row(out, "lab/s1"), *r2 = summary_row(out, "lab/s2"),
         *r3 = summary_row(out, "s3");
    CHECK(r1 && strstr(r1, ",ok,") && strstr(r1, "S-1"), "s1 ok in summary.csv (%s)", r1 ? r1 : "");
    CHECK(r3 && strstr(r3, ",ok,"), "s3 ok in summary.csv");
    CHECK(r2 && strstr(r2, ",failed,") && strstr(r2, "session.ini"),
          "s2 failed with a reason naming session.ini (%s)", r2 ? r2 : "");
    free(r1);
    free(r2);
    free(r3);
    snprintf(path, sizeof path, "%s/summary.html", out);
    char *html = tmpdir_slurp(path);
    CHECK(html && strstr(html, "lab/s1/report.html") && strstr(html, "lab/s2/ema.log"),
          "summary.html links the reports and the failed session's log");
    free(html);
    snprintf(path, sizeof path, "%s/lab/s1/run.json", out);
    CHECK(exists(path), "s1 finished (run.json)");
    snprintf(path, sizeof path, "%s/lab/s2/ema.log", out);
    char *log = tmpdir_slurp(path);
    CHECK(log && strstr(log, "ema: "), "s2 has a log with the reason");
    free(log);

    /* resume: done sessions are skipped, the failed one is tried again */
    time_t t0 = time(NULL);
    CHECK(batch(root, out, "-j 2") == 3, "rerun exits 3 again");
    r1 = summary_row(out, "lab/s1");
    CHECK(r1 && strstr(r1, "up to date"), "rerun skips s1 (%s)", r1 ? r1 : "");
    free(r1);
    CHECK(time(NULL) - t0 < 10, "rerun of finished sessions is quick");
    check_summary_page(out);
    check_progress(root, out);

    /* an input newer than the outputs makes the session run again */
    sleep(1);
    snprintf(path, sizeof path, "%s/s3/points.csv", root);
    char *pts = tmpdir_slurp(path);
    CHECK(pts && tmpdir_write(path, pts) == 0, "touch s3 input");
    free(pts);
    CHECK(batch(root, out, "") == 3, "rerun after a change");
    r3 = summary_row(out, "s3");
    r1 = summary_row(out, "lab/s1");
    CHECK(r3 && strstr(r3, ",ok,") && !strstr(r3, "up to date"), "s3 ran again");
    CHECK(r1 && strstr(r1, "up to date"), "s1 still skipped");
    free(r1);
    free(r3);

    /* killed part-way, then rerun: the same results as uninterrupted */
    snprintf(out2, sizeof out2, "%s/out2", dir);
    pid_t pid = fork();
    if (pid == 0) {
        setpgid(0, 0);
        char cmd[2048];
        snprintf(cmd, sizeof cmd, "exec %s batch %s -o %s -j 1 >/dev/null 2>&1", th_ema_bin(),
                 root, out2);
        execl("/bin/sh", "sh", "-c", cmd, (char *)NULL);
        _exit(127);
    }
    setpgid(pid, pid);
    /* kill once the first session has written its modes, mid-pipeline */
    char first_modes[1024];
    snprintf(first_modes, sizeof first_modes, "%s/lab/s1/modes.json", out2);
    for (int i = 0; i < 600 && !exists(first_modes); i++)
        usleep(100000);
    CHECK(exists(first_modes), "the batch got going before the kill");
    kill(-pid, SIGKILL);
    waitpid(pid, NULL, 0);
    snprintf(path, sizeof path, "%s/lab/s1/fit.json", out2);
    char *fit = tmpdir_slurp(path);
    CHECK(!fit || strstr(fit, "\"model\""), "no half-written fit.json under its name");
    free(fit);
    CHECK(batch(root, out2, "-j 2") == 3, "rerun of the killed batch");
    const char *files[] = {"lab/s1/modes.json", "lab/s1/fit.json", "s3/modes.json",
                           "s3/fit.json", "lab/s1/frf.uff"};
    for (size_t i = 0; i < sizeof files / sizeof files[0]; i++) {
        char a[1024], b[1024];
        snprintf(a, sizeof a, "%s/%s", out, files[i]);
        snprintf(b, sizeof b, "%s/%s", out2, files[i]);
        CHECK(tmpdir_same_text(a, b), "%s identical after kill and rerun", files[i]);
    }

    CHECK(batch(dir, out, "-j 0") == 2, "-j 0 is a usage error");
    snprintf(path, sizeof path, "%s/none", dir);
    CHECK(batch(path, out, "") == 1, "a missing root is an error");
    CHECK(tmpdir_remove(dir) == 0, "clean up");
    return th_done();
}
