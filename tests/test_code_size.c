/* test_code_size.c - the sizes docs/architecture.md promises a newcomer:
 * no C file of the program (the stage libraries, the front end, the
 * benchmarks) longer than MAX_FILE lines, and no function in fit/,
 * identify/ or report/ longer than MAX_FUNCTION lines, from the first line
 * of its signature to its closing brace.
 *
 * Functions are found the way the code is written: the opening brace of a
 * function body alone at the start of a line, the closing one likewise,
 * and the signature on the lines just above the opening brace.  Run from
 * the repository root (as tests/run.sh does). */
#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"

enum { MAX_FILE = 900, MAX_FUNCTION = 120, LINE_MAX_LEN = 4096, MAX_LINES = 20000 };

static const char *const folders[] = {"common", "acquisition", "identify", "model", "fit", "cues",
                                      "synth",  "report",      "cli",      "bench"};
static const char *const function_folders[] = {"fit", "identify", "report"};

static int ends_with(const char *s, const char *tail)
{
    size_t n = strlen(s), m = strlen(tail);
    return n >= m && !strcmp(s + n - m, tail);
}

/* The lines of path into lines[] (at most MAX_LINES, each cut to its first
 * LINE_MAX_LEN bytes); their count, or -1 when the file cannot be read. */
static int read_lines(const char *path, char (*lines)[LINE_MAX_LEN])
{
    FILE *fp = fopen(path, "r");
    if (!fp)
        return -1;
    int n = 0;
    char buf[LINE_MAX_LEN];
    while (n < MAX_LINES && fgets(buf, sizeof buf, fp)) {
        size_t len = strlen(buf);
        int whole = len && buf[len - 1] == '\n';
        if (whole)
            buf[--len] = '\0';
        snprintf(lines[n++], LINE_MAX_LEN, "%s", buf);
        /* the rest of an over-long line is not another line */
        for (int ch = whole ? '\n' : 0; ch != '\n' && ch != EOF;)
            ch = fgetc(fp);
    }
    fclose(fp);
    return n;
}

/* Where the signature of the function whose body opens at line open
 * starts: the first of the non-blank lines above it that are not a
 * comment, a preprocessor line, a statement or the end of the previous
 * definition. */
static int signature_start(char (*lines)[LINE_MAX_LEN], int open)
{
    int s = open;
    while (s > 0) {
        const char *l = lines[s - 1];
        size_t len = strlen(l);
        if (!len || l[0] == '}' || l[0] == '#' || !strncmp(l, "/*", 2) || !strncmp(l, " *", 2) ||
            l[len - 1] == ';')
            break;
        s--;
    }
    return s;
}

typedef struct {
    int files, functions;
    int longest_file, longest_function;
    char longest_file_name[512], longest_function_name[600];
} totals;

/* Measure path (its functions too when functions is set); 0, or -1 when
 * it cannot be read. */
static int check_file(const char *path, int functions, char (*lines)[LINE_MAX_LEN], totals *t)
{
    int n = read_lines(path, lines);
    if (n < 0)
        return -1;
    t->files++;
    if (n > t->longest_file) {
        t->longest_file = n;
        snprintf(t->longest_file_name, sizeof t->longest_file_name, "%s", path);
    }
    if (n > MAX_FILE)
        CHECK(0, "%s: %d lines, more than %d", path, n, MAX_FILE);
    for (int i = 0; functions && i < n; i++) {
        if (strcmp(lines[i], "{"))
            continue;
        int s = signature_start(lines, i), e = i + 1;
        while (e < n && strcmp(lines[e], "}"))
            e++;
        int len = e - s + 1;
        t->functions++;
        if (len > t->longest_function) {
            t->longest_function = len;
            snprintf(t->longest_function_name, sizeof t->longest_function_name, "%s:%d %.60s",
                     path, s + 1, lines[s]);
        }
        if (len > MAX_FUNCTION)
            CHECK(0, "%s:%d: a function of %d lines, more than %d: %.80s", path, s + 1, len,
                  MAX_FUNCTION, lines[s]);
        i = e;
    }
    return 0;
}

int main(void)
{
    th_seed("test_code_size", 0);
    char(*lines)[LINE_MAX_LEN] = malloc(sizeof(*lines) * MAX_LINES);
    CHECK(lines != NULL, "line buffer");
    if (!lines)
        return th_done();
    totals t = {0};
    int unreadable = 0;
    for (size_t f = 0; f < sizeof folders / sizeof folders[0]; f++) {
        int functions = 0;
        for (size_t k = 0; k < sizeof function_folders / sizeof function_folders[0]; k++)
            functions |= !strcmp(folders[f], function_folders[k]);
        DIR *d = opendir(folders[f]);
        CHECK(d != NULL, "folder %s/ (run from the repository root)", folders[f]);
        if (!d)
            continue;
        struct dirent *e;
        while ((e = readdir(d))) {
            if (!ends_with(e->d_name, ".c") && !ends_with(e->d_name, ".h"))
                continue;
            char path[512];
            snprintf(path, sizeof path, "%s/%s", folders[f], e->d_name);
            if (check_file(path, functions && ends_with(e->d_name, ".c"), lines, &t)) {
                CHECK(0, "%s cannot be read", path);
                unreadable++;
            }
        }
        closedir(d);
    }
    /* a scan that finds nothing proves nothing */
    CHECK(!unreadable && t.files > 100 && t.functions > 300,
          "%d files measured, %d functions of fit/, identify/ and report/", t.files, t.functions);
    CHECK(t.longest_file <= MAX_FILE, "longest file %s: %d lines (at most %d)",
          t.longest_file_name, t.longest_file, MAX_FILE);
    CHECK(t.longest_function <= MAX_FUNCTION, "longest function %s: %d lines (at most %d)",
          t.longest_function_name, t.longest_function, MAX_FUNCTION);
    free(lines);
    return th_done();
}
