/* long_report_gp001.c - report.html of the shipped sample GP-001 (make
 * check-long: one full `ema run`): one self-contained file under 3 MB whose
 * first screen states the answer, with the session's geometry (claws
 * included) on the skeleton.  The results themselves (modes, Table 2, the
 * cause) are tested by test_gp001_regression.c; here only what the page
 * must carry. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "harness.h"
#include "lib/session_gen.h"
#include "lib/tmpdir.h"

int main(void)
{
    th_seed("long_report_gp001", 1);
    char dir[256], cmd[1024], path[512];
    CHECK(tmpdir_make("ema_report_gp001", dir, sizeof dir) == 0, "scratch folder");
    snprintf(cmd, sizeof cmd, "%s run sample_data/GP-001 -o %s/out --quiet >/dev/null",
             th_ema_bin(), dir);
    CHECK(run_status(cmd) == 0, "ema run on sample_data/GP-001");
    snprintf(path, sizeof path, "%s/out/report.html", dir);
    struct stat sb;
    long size = stat(path, &sb) == 0 ? (long)sb.st_size : -1;
    CHECK(size > 0 && size < 3L << 20, "GP-001 report.html is under 3 MB (%ld bytes)", size);
    char *html = tmpdir_slurp(path);
    CHECK(html && !strstr(html, "src=\"http") && !strstr(html, "href=\"http") &&
              !strstr(html, "<script src") && !strstr(html, "url(http") && !strstr(html, "fetch("),
          "self-contained");
    const char *v = html ? strstr(html, "id=\"verdict\">") : NULL;
    const char *end = v ? strstr(v, "</p>") : NULL;
    CHECK(v && end && end - v > 80 && strstr(html, "<h1>GP-001 ") &&
              strstr(html, "Grammostola pulchra") && strstr(html, "2026-11-30"),
          "the first screen names specimen, species and date and states the verdict");
    CHECK(html && strstr(html, "{\"n\":\"A0\",\"p\":\"claw\"") && strstr(html, "\"specimen\":\"GP-001\""),
          "the skeleton has the session's claws (geometry from points.csv)");
    free(html);
    CHECK(tmpdir_remove(dir) == 0, "clean up");
    return th_done();
}
