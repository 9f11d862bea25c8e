/* test_run_sh.c - tests/run.sh, the runner that adds up every program's
 * closing line, on small fake test programs (shell scripts in a scratch
 * build folder): a program that ends without its closing line fails even
 * with exit status 0, skipped checks are counted and printed, and under
 * CI=true every skipped check is a failure. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "harness.h"
#include "lib/tmpdir.h"

static char build[4096];

/* A fake test program: a shell script printing body and exiting rc. */
static void fake(const char *name, const char *body, int rc)
{
    char path[4300], text[2048];
    snprintf(path, sizeof path, "%s/tests/%s", build, name);
    snprintf(text, sizeof text, "#!/bin/sh\nprintf '%s'\nexit %d\n", body, rc);
    if (tmpdir_write(path, text) != 0 || chmod(path, 0755) != 0)
        printf("# cannot write %s\n", path);
}

/* Run tests/run.sh on the fake build; its output into *log (malloc'd),
 * its exit status returned. */
static int run(const char *env, char **log)
{
    char cmd[9000], path[4300];
    snprintf(path, sizeof path, "%s/run.out", build);
    snprintf(cmd, sizeof cmd, "env -u CI %s EMA_TEST_JOBS=1 sh tests/run.sh '%s' >'%s' 2>&1", env,
             build, path);
    int st = system(cmd);
    *log = tmpdir_slurp(path);
    return st == -1 ? -1 : (st >> 8) & 0xff;
}

/* The last line of text (static copy). */
static const char *last_line(const char *text)
{
    static char line[512];
    line[0] = 0;
    if (!text)
        return line;
    size_t n = strlen(text);
    while (n && text[n - 1] == '\n')
        n--;
    size_t b = n;
    while (b && text[b - 1] != '\n')
        b--;
    snprintf(line, sizeof line, "%.*s", (int)(n - b), text + b);
    return line;
}

static void fresh(void)
{
    char cmd[8300];
    snprintf(cmd, sizeof cmd, "rm -rf '%.2000s/tests' '%.2000s/test-logs' && mkdir -p '%.2000s/tests'", build,
             build, build);
    if (system(cmd) != 0)
        printf("# cannot reset %s\n", build);
}

int main(void)
{
    th_seed("test_run_sh", 0);
    if (tmpdir_make("ema_test_run_sh", build, sizeof build) != 0) {
        CHECK(0, "temporary folder");
        return th_done();
    }
    char *log = NULL;

    fresh();
    fake("test_good", "PASS: a\\nPASS: b\\n2 passed, 0 failed, 0 skipped\\n", 0);
    fake("test_old", "PASS: c\\n1 passed, 0 failed\\n", 0);
    int rc = run("", &log);
    CHECK(rc == 0 && !strcmp(last_line(log), "3 passed, 0 failed, 0 skipped"),
          "whole programs add up, the older closing line too (%d: %s)", rc, last_line(log));
    free(log);

    fresh();
    fake("test_good", "PASS: a\\n1 passed, 0 failed, 0 skipped\\n", 0);
    fake("test_cut", "PASS: a\\nPASS: b\\n", 0);
    rc = run("", &log);
    CHECK(rc != 0 && !strcmp(last_line(log), "1 passed, 1 failed, 0 skipped") &&
              strstr(log, "INCOMPLETE: test_cut"),
          "a program without its closing line fails although it exits 0 (%d: %s)", rc,
          last_line(log));
    free(log);

    fresh();
    fake("test_after", "PASS: a\\n1 passed, 0 failed, 0 skipped\\nmore output\\n", 0);
    rc = run("", &log);
    CHECK(rc != 0 && !strcmp(last_line(log), "1 passed, 1 failed, 0 skipped"),
          "a program that prints after its closing line fails (%d: %s)", rc, last_line(log));
    free(log);

    fresh();
    fake("test_crash", "PASS: a\\n", 134);
    rc = run("", &log);
    CHECK(rc != 0 && !strcmp(last_line(log), "0 passed, 1 failed, 0 skipped") &&
              strstr(log, "CRASH: test_crash"),
          "a crash counts as one failure (%d: %s)", rc, last_line(log));
    free(log);

    fresh();
    fake("test_skip", "PASS: a\\nSKIP: no tool (skipped)\\n1 passed, 0 failed, 1 skipped\\n", 0);
    fake("test_good", "PASS: a\\n1 passed, 0 failed, 0 skipped\\n", 0);
    rc = run("", &log);
    CHECK(rc == 0 && !strcmp(last_line(log), "2 passed, 0 failed, 1 skipped") &&
              strstr(log, "test_skip: 1 passed, 0 failed, 1 skipped"),
          "skipped checks are counted per program and in total, not as passed (%d: %s)", rc,
          last_line(log));
    free(log);
    rc = run("CI=true", &log);
    CHECK(rc != 0 && !strcmp(last_line(log), "2 passed, 1 failed, 1 skipped") &&
              strstr(log, "SKIPPED IN CI: test_skip"),
          "under CI=true a skipped check is a failure (%d: %s)", rc, last_line(log));
    free(log);

    fresh();
    fake("test_fail", "FAIL (x.c:1): a\\n0 passed, 1 failed, 0 skipped\\n", 1);
    rc = run("", &log);
    CHECK(rc != 0 && !strcmp(last_line(log), "0 passed, 1 failed, 0 skipped"),
          "a failed check fails the run once (%d: %s)", rc, last_line(log));
    free(log);

    tmpdir_remove(build);
    return th_done();
}
