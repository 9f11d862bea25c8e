/* test_cli.c - the front end's contract: help, version, exit codes, and
 * that every command answers --help. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "lib/session_gen.h"
#include "lib/tmpdir.h"

static int run(const char *args, const char *out_path)
{
    char cmd[2048];
    snprintf(cmd, sizeof cmd, "%s %s >%s 2>&1", th_ema_bin(), args, out_path);
    return run_status(cmd);
}

int main(void)
{
    th_seed("test_cli", 1);
    char dir[256], out[512];
    CHECK(tmpdir_make("ema_cli", dir, sizeof dir) == 0, "scratch folder");
    snprintf(out, sizeof out, "%s/out.txt", dir);

    CHECK(run("--help", out) == 0, "ema --help exits 0");
    char *text = tmpdir_slurp(out);
    const char *cmds[] = {"acquire", "identify", "fit",    "diagnose", "synth", "study",
                          "model",   "cues",     "report", "run",      "batch", "uff"};
    for (size_t i = 0; i < sizeof cmds / sizeof cmds[0]; i++)
        CHECK(text && strstr(text, cmds[i]), "--help lists '%s'", cmds[i]);
    CHECK(text && strstr(text, "Exit status"), "--help documents exit codes");
    free(text);

    CHECK(run("--version", out) == 0, "ema --version exits 0");
    text = tmpdir_slurp(out);
    CHECK(text && !strncmp(text, "ema ", 4), "--version prints 'ema VERSION' (%s)", text ? text : "");
    free(text);

    CHECK(run("", out) == 2, "no command: exit 2");
    CHECK(run("frobnicate", out) == 2, "unknown command: exit 2");
    text = tmpdir_slurp(out);
    CHECK(text && strstr(text, "unknown command 'frobnicate'"), "unknown command named");
    free(text);
    CHECK(run("--bogus", out) == 2, "unknown option: exit 2");

    for (size_t i = 0; i < sizeof cmds / sizeof cmds[0]; i++) {
        char args[64];
        snprintf(args, sizeof args, "%s --help", cmds[i]);
        CHECK(run(args, out) == 0, "ema %s --help exits 0", cmds[i]);
        text = tmpdir_slurp(out);
        CHECK(text && strstr(text, "usage: ema"), "ema %s --help prints a usage line", cmds[i]);
        free(text);
        snprintf(args, sizeof args, "%s --no-such-option", cmds[i]);
        CHECK(run(args, out) == 2, "ema %s with an unknown option: exit 2", cmds[i]);
    }

    char args[1024];
    snprintf(args, sizeof args, "run %s/none -o %s/o", dir, dir);
    CHECK(run(args, out) == 1, "run on a missing session: exit 1");
    text = tmpdir_slurp(out);
    CHECK(text && strstr(text, "/none: no such folder"),
          "the reason names the session and says it is not there (%s)", text ? text : "");
    free(text);
    snprintf(args, sizeof args, "run %s/none -o %s/o --pick 500", dir, dir);
    CHECK(run(args, out) == 2, "run --pick outside the band: exit 2, a bad command line");
    text = tmpdir_slurp(out);
    CHECK(text && strstr(text, "--pick 500"), "the message names the option (%s)",
          text ? text : "");
    free(text);
    snprintf(args, sizeof args, "batch %s/none -o %s/o", dir, dir);
    CHECK(run(args, out) == 1, "batch on a missing root: exit 1");
    text = tmpdir_slurp(out);
    CHECK(text && strstr(text, "/none: no such folder"), "the message says it is not there (%s)",
          text ? text : "");
    free(text);
    snprintf(args, sizeof args, "report %s", dir);
    CHECK(run(args, out) == 1, "report on an empty folder: exit 1");
    text = tmpdir_slurp(out);
    CHECK(text && strstr(text, "frf.uff") && strstr(text, "ema acquire"),
          "the reason names frf.uff and the command that writes it (%s)", text ? text : "");
    free(text);
    CHECK(tmpdir_remove(dir) == 0, "clean up");
    return th_done();
}
