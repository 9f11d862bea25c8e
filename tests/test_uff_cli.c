/* test_uff_cli.c - `ema uff`: listing, a format error reported as
 * file:line with exit 1, rewriting to 58b and back, and usage errors. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "lib/session_gen.h"
#include "lib/tmpdir.h"

static int run(const char *args, const char *out_path)
{
    char cmd[4096];
    snprintf(cmd, sizeof cmd, "%s uff %s >%s 2>&1", th_ema_bin(), args, out_path);
    return run_status(cmd);
}

static const char *good =
    "    -1\n  2411\n         1         0         0         0\n"
    "   1.0000000000000000D-02   2.0000000000000000D-02   0.0000000000000000D+00\n    -1\n"
    "    -1\n    58\nA1 point\nNONE\nNONE\nNONE\nNONE\n"
    "    5         0    0         0 NONE               1   3 NONE               0   3\n"
    "         6         2         1  0.00000E+00  5.00000E-01  0.00000E+00\n"
    "        18    0    0    0 Frequency            Hz\n"
    "        12    1    0   -2 Acceleration         m/s^2\n"
    "        12    1    0   -2 Acceleration         m/s^2\n"
    "         0    0    0    0 NONE                 NONE\n"
    "  1.000000000000E+00 -2.000000000000E+00  3.500000000000E-01  4.000000000000E+00\n"
    "    -1\n";

int main(void)
{
    th_seed("test_uff_cli", 1);
    char dir[256], out[512], in[512], bin[512], back[512], bad[512], args[2048];
    CHECK(tmpdir_make("ema_uff_cli", dir, sizeof dir) == 0, "scratch folder");
    snprintf(out, sizeof out, "%s/out.txt", dir);
    snprintf(in, sizeof in, "%s/in.uff", dir);
    snprintf(bin, sizeof bin, "%s/bin.uff", dir);
    snprintf(back, sizeof back, "%s/back.uff", dir);
    snprintf(bad, sizeof bad, "%s/bad.uff", dir);
    tmpdir_write(in, good);

    CHECK(run("--help", out) == 0, "ema uff --help exits 0");
    char *text = tmpdir_slurp(out);
    CHECK(text && strstr(text, "usage: ema uff"), "ema uff --help prints a usage line");
    free(text);

    snprintf(args, sizeof args, "%s", in);
    CHECK(run(args, out) == 0, "listing a good file exits 0");
    text = tmpdir_slurp(out);
    CHECK(text && strstr(text, ":1: 2411 1 nodes") && strstr(text, ":6: 58 transmissibility") &&
              strstr(text, "2 complex double points, 0..0.5 Hz, 'A1 point'"),
          "one line per dataset with its line and contents");
    free(text);

    snprintf(args, sizeof args, "%s -o %s --binary", in, bin);
    CHECK(run(args, out) == 0, "rewriting as 58b exits 0");
    snprintf(args, sizeof args, "%s -o %s", bin, back);
    CHECK(run(args, out) == 0, "rewriting the 58b file as text exits 0");
    text = tmpdir_slurp(back);
    snprintf(args, sizeof args, "%s", bin);
    CHECK(run(args, out) == 0, "the 58b file lists");
    char *listing = tmpdir_slurp(out);
    CHECK(listing && strstr(listing, "58b transmissibility"), "the rewritten dataset is 58b");
    CHECK(text && strstr(text, "  1.000000000000E+00 -2.000000000000E+00  3.500000000000E-01  "
                               "4.000000000000E+00\n"),
          "values survive text -> 58b -> text unchanged");
    free(text);
    free(listing);

    char broken[2048];
    snprintf(broken, sizeof broken, "%s", good);
    char *p = strstr(broken, "3.500000000000E-01");
    memcpy(p, "3.5000000x0000E-0", 17);
    tmpdir_write(bad, broken);
    snprintf(args, sizeof args, "%s", bad);
    CHECK(run(args, out) == 1, "a bad value: exit 1");
    text = tmpdir_slurp(out);
    if (text && strchr(text, '\n'))
        *strchr(text, '\n') = '\0';
    char want[1024];
    snprintf(want, sizeof want, "ema: %s:19: ", bad);
    CHECK(text && strstr(text, want), "the error names the file and line 19 (%s)", text ? text : "");
    free(text);

    CHECK(run("", out) == 2, "no file: exit 2");
    snprintf(args, sizeof args, "%s %s -o %s", in, in, back);
    CHECK(run(args, out) == 2, "-o with two files: exit 2");
    snprintf(args, sizeof args, "%s --binary", in);
    CHECK(run(args, out) == 2, "--binary without -o: exit 2");
    snprintf(args, sizeof args, "%s/absent.uff", dir);
    CHECK(run(args, out) == 1, "a missing file: exit 1");

    tmpdir_remove(dir);
    return th_done();
}
