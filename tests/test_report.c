/* test_report.c - report.html: self-contained, every section present, and
 * rendered by headless Chromium without console errors into a screenshot
 * that shows the plots.  The browser part is skipped (with a note) only
 * where no Chromium is installed; mk/deps.sh installs it where it can. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "harness.h"
#include "lib/session_gen.h"
#include "lib/tmpdir.h"

static long file_size(const char *path)
{
    struct stat sb;
    return stat(path, &sb) == 0 ? (long)sb.st_size : -1;
}

static int count(const char *hay, const char *needle)
{
    int n = 0;
    for (const char *p = hay; (p = strstr(p, needle)); p += strlen(needle))
        n++;
    return n;
}

static const char *chromium(void)
{
    static const char *const names[] = {"/usr/bin/chromium", "/usr/bin/chromium-browser",
                                        "/usr/bin/google-chrome"};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
        if (access(names[i], X_OK) == 0)
            return names[i];
    return NULL;
}

/* Screenshot url into png; the browser's log goes to log. */
static int screenshot(const char *browser, const char *dir, const char *url, const char *png,
                      const char *log)
{
    char cmd[4096];
    snprintf(cmd, sizeof cmd,
             "timeout 120 %s --headless --no-sandbox --disable-gpu --disable-quic "
             "--no-first-run --disable-background-networking --disable-component-update "
             "--disable-sync --hide-scrollbars --user-data-dir=%s/profile-%d "
             "--enable-logging=stderr --v=0 --window-size=1200,4000 --screenshot=%s '%s' "
             ">%s 2>&1",
             browser, dir, (int)getpid() ^ (int)strlen(png), png, url, log);
    return run_status(cmd);
}

int main(void)
{
    uint64_t seed = th_seed("test_report", 5);
    char dir[256], session[512], out[512], path[1024], cmd[2048];
    CHECK(tmpdir_make("ema_report", dir, sizeof dir) == 0, "scratch folder");
    snprintf(session, sizeof session, "%s/session", dir);
    snprintf(out, sizeof out, "%s/out", dir);
    CHECK(session_gen_small(session, "R-1", seed) == 0, "session written");
    snprintf(cmd, sizeof cmd, "%s run %s -o %s --quiet", th_ema_bin(), session, out);
    CHECK(run_status(cmd) == 0, "ema run succeeds");
    snprintf(path, sizeof path, "%s/report.html", out);
    char *html = tmpdir_slurp(path);
    CHECK(html != NULL, "report.html written");
    if (!html)
        return th_done();
    CHECK(!strstr(html, "src=\"http") && !strstr(html, "href=\"http") && !strstr(html, "<script"),
          "self-contained: no external resources, no scripts");
    const char *sections[] = {"Acquisition", "Transmissibilities", "Stabilisation diagram",
                              "Identified modes", "Mode shapes", "Calibrated model",
                              "AutoMAC", "MAC: model vs experiment", "LSFD synthesis"};
    for (size_t i = 0; i < sizeof sections / sizeof sections[0]; i++)
        CHECK(strstr(html, sections[i]) != NULL, "report has '%s'", sections[i]);
    int nsvg = count(html, "<svg");
    CHECK(nsvg >= 7, "report has its plots inline (%d SVG)", nsvg);
    CHECK(count(html, "<svg") == count(html, "</svg>"), "every SVG is closed");
    free(html);

    /* a report is rebuilt from the files alone, with a study when one was run */
    snprintf(cmd, sizeof cmd, "%s study body-mass -o %s/study --model %s/fit.json --quiet "
                              ">/dev/null 2>&1", th_ema_bin(), out, out);
    CHECK(run_status(cmd) == 0, "ema study on the calibrated model");
    snprintf(cmd, sizeof cmd, "%s report %s --quiet", th_ema_bin(), out);
    CHECK(run_status(cmd) == 0, "ema report reruns on the outputs");
    html = tmpdir_slurp(path);
    CHECK(html && strstr(html, "Parametric studies") && strstr(html, "data:image/png;base64,"),
          "the study plot is in the page");
    CHECK(html && strstr(html, "Diagnosis") && strstr(html, "Cause: <b>"),
          "the diagnosis and its verdict are in the page");
    free(html);

    const char *browser = chromium();
    if (!browser) {
        TH_SKIP("browser checks: no Chromium on this machine (mk/deps.sh --tests installs it "
                "where the package can be had)");
    } else {
        char png[1024], blank_png[1024], log[1024], url[1200], blank[1024];
        snprintf(png, sizeof png, "%s/report.png", dir);
        snprintf(log, sizeof log, "%s/chromium.log", dir);
        snprintf(url, sizeof url, "file://%s", path);
        CHECK(screenshot(browser, dir, url, png, log) == 0, "Chromium renders the report");
        char *text = tmpdir_slurp(log);
        int console_errors = text ? count(text, "Uncaught") + count(text, ":CONSOLE(") : -1;
        CHECK(console_errors == 0, "no console errors (%d)", console_errors);
        free(text);
        /* a page with the same styles but no plots, as the baseline */
        snprintf(blank, sizeof blank, "%s/blank.html", dir);
        tmpdir_write(blank, "<!DOCTYPE html><html><body><h1>Modal test report</h1>"
                            "<p>nothing</p></body></html>\n");
        snprintf(blank_png, sizeof blank_png, "%s/blank.png", dir);
        snprintf(url, sizeof url, "file://%s", blank);
        screenshot(browser, dir, url, blank_png, log);
        long shot = file_size(png), base = file_size(blank_png);
        CHECK(shot > 0 && base > 0 && shot > 8 * base,
              "the screenshot shows the plots (%ld bytes against %ld for an empty page)", shot,
              base);
    }
    CHECK(tmpdir_remove(dir) == 0, "clean up");
    return th_done();
}
