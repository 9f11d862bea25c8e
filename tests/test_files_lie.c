/* test_files_lie.c - inter-stage files that lie (frf.uff, modes.json,
 * fit.json, diagnosis.json): truncated, wrong types, NaN and Inf, missing
 * keys, one-point datasets, point lists that do not match between files.
 * Each case edits one file of a good output folder and runs every stage
 * that consumes it as a user does (`ema identify|fit|diagnose|report OUT`,
 * a subprocess).  The stage must exit 1 with a message naming the file (and
 * the key, or the line of the dataset, where the case says which), and
 * must not write its own output.
 *
 * The good folder comes from `ema synth` cut to 26 measured points, fitted
 * and diagnosed on a small problem (one start, 24 lines, 10 iterations) so
 * that the cases which get past the readers stay short. */
#define _XOPEN_SOURCE 700
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "harness.h"
#include "lib/tmpdir.h"

static char tmp[4096], good[4200];
static int ncase;

static const char *const small = "--max-lines 24 --max-iter 10";

/* The stage's command on folder dir, its own output, what it reads. */
typedef struct {
    const char *name;
    const char *output;
} stage;
static const stage st_identify = {"identify", "modes.json"}, st_fit = {"fit", "fit.json"},
                   st_diag = {"diagnose", "diagnosis.json"}, st_report = {"report", "report.html"};

/* want: the message must hold file:LINE (a line number), not a key */
static const char WANT_LINE[] = "file:LINE";

/* 1 when text holds file followed by ":" and a line number. */
static int names_line(const char *text, const char *file)
{
    for (const char *p = strstr(text, file); p; p = strstr(p + 1, file)) {
        const char *q = p + strlen(file);
        if (q[0] == ':' && q[1] >= '1' && q[1] <= '9')
            return 1;
    }
    return 0;
}

/* Run the command fmt makes, stderr into err; the exit status. */
__attribute__((format(printf, 3, 4))) static int run(char *err, size_t n, const char *fmt, ...);
static int run(char *err, size_t n, const char *fmt, ...)
{
    char cmd[9000], errpath[4300];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(cmd, sizeof cmd, fmt, ap);
    va_end(ap);
    snprintf(errpath, sizeof errpath, "%s/stderr", tmp);
    return tmpdir_run(cmd, errpath, err, n);
}

static int exists(const char *dir, const char *name)
{
    char path[4400];
    snprintf(path, sizeof path, "%.4000s/%s", dir, name);
    struct stat sb;
    return stat(path, &sb) == 0;
}

/* A fresh copy of the good folder without the outputs of fit, diagnose
 * and report after `from` (so each consumer must write its own). */
static void fresh(const char *dir, const stage *s)
{
    char cmd[9000];
    snprintf(cmd, sizeof cmd, "rm -rf '%.2000s' && cp -r '%.2000s' '%.2000s'", dir, good, dir);
    if (system(cmd) != 0)
        printf("# cannot copy %s\n", good);
    char path[4400];
    snprintf(path, sizeof path, "%.4000s/%s", dir, s->output);
    remove(path);
    snprintf(path, sizeof path, "%.4000s/report.html", dir);
    remove(path);
}

static char *slurp(const char *dir, const char *name)
{
    char path[4400];
    snprintf(path, sizeof path, "%.4000s/%s", dir, name);
    return tmpdir_slurp(path);
}

static void spit(const char *dir, const char *name, const char *text)
{
    char path[4400];
    snprintf(path, sizeof path, "%.4000s/%s", dir, name);
    if (tmpdir_write(path, text) != 0)
        printf("# cannot write %s\n", path);
}

/* text with the first occurrence of from (after the first occurrence of
 * after, when given) replaced by to; NULL when from is not there. */
static char *replace(const char *text, const char *after, const char *from, const char *to)
{
    const char *start = after ? strstr(text, after) : text;
    const char *p = start ? strstr(start, from) : NULL;
    if (!p)
        return NULL;
    size_t n = strlen(text) - strlen(from) + strlen(to) + 1;
    char *out = malloc(n);
    if (!out)
        return NULL;
    snprintf(out, n, "%.*s%s%s", (int)(p - text), text, to, p + strlen(from));
    return out;
}

/* The value of key (a JSON number or string after "key": ) replaced by to. */
static char *replace_value(const char *text, const char *after, const char *key, const char *to)
{
    char pat[128];
    snprintf(pat, sizeof pat, "\"%s\": ", key);
    const char *start = after ? strstr(text, after) : text;
    const char *p = start ? strstr(start, pat) : NULL;
    if (!p)
        return NULL;
    p += strlen(pat);
    const char *e = p;
    if (*e == '"')
        e = strchr(e + 1, '"') + 1;
    else
        while (*e && *e != ',' && *e != '\n' && *e != '}' && *e != ']')
            e++;
    size_t n = strlen(text) + strlen(to) + 1;
    char *out = malloc(n);
    if (out)
        snprintf(out, n, "%.*s%s%s", (int)(p - text), text, to, e);
    return out;
}

/* Remove "key": value, from the first object holding it after `after`. */
static char *drop_key(const char *text, const char *after, const char *key)
{
    char pat[128];
    snprintf(pat, sizeof pat, "\"%s\": ", key);
    const char *start = after ? strstr(text, after) : text;
    const char *p = start ? strstr(start, pat) : NULL;
    if (!p)
        return NULL;
    /* the value ends at the comma at depth 0 */
    const char *e = p + strlen(pat);
    int depth = 0, instr = 0;
    for (; *e; e++) {
        if (instr) {
            if (*e == '"' && e[-1] != '\\')
                instr = 0;
            continue;
        }
        if (*e == '"')
            instr = 1;
        else if (*e == '[' || *e == '{')
            depth++;
        else if (*e == ']' || *e == '}') {
            if (depth-- == 0)
                break;
        } else if (*e == ',' && depth == 0) {
            e++;
            break;
        }
    }
    size_t n = strlen(text) + 1;
    char *out = malloc(n);
    if (out)
        snprintf(out, n, "%.*s%s", (int)(p - text), text, e);
    return out;
}

/* One case: file name in a fresh copy gets text; each consumer must
 * refuse naming the file and (when given) want. */
static void lie(const char *what, const char *file, char *text, const char *want,
                const stage *const *consumers)
{
    if (!text) {
        CHECK(0, "%s: the edit found nothing to change in %s", what, file);
        return;
    }
    ncase++;
    for (const stage *const *s = consumers; *s; s++) {
        char dir[4300], err[4096];
        snprintf(dir, sizeof dir, "%s/case", tmp);
        fresh(dir, *s);
        spit(dir, file, text);
        int rc = !strcmp((*s)->name, "report")
                     ? run(err, sizeof err, "'%s' report '%s' --quiet%s", th_ema_bin(), dir, "")
                 : !strcmp((*s)->name, "identify")
                     ? run(err, sizeof err, "'%s' identify '%s' --quiet%s", th_ema_bin(), dir, "")
                 : !strcmp((*s)->name, "fit")
                     ? run(err, sizeof err, "'%s' fit '%s' --quiet --starts 1 %s", th_ema_bin(), dir, small)
                     : run(err, sizeof err, "'%s' diagnose '%s' --quiet %s", th_ema_bin(), dir, small);
        int named = want == WANT_LINE ? names_line(err, file)
                                      : strstr(err, file) != NULL && (!want || strstr(err, want));
        CHECK(rc == 1 && named && !exists(dir, (*s)->output),
              "%s: ema %s refuses naming %s%s%s and writes no %s (exit %d: %s)", what,
              (*s)->name, file, want ? " and " : "", want ? want : "", (*s)->output, rc, err);
    }
    free(text);
}

/* frf.uff with the imaginary part of line 1 (0-based) of the first
 * dataset 58 written as tok. */
static char *frf_value(const char *frf, const char *tok)
{
    const char *p = strstr(frf, "\n    58\n");
    /* the dataset's line, its 11 header records, the first data line */
    for (int k = 0; p && k < 13; k++)
        p = strchr(p + 1, '\n');
    if (!p)
        return NULL;
    p++;
    /* a data line holds re im of two lines: skip the first three numbers */
    const char *q = p;
    for (int k = 0; k < 3; k++) {
        while (*q == ' ')
            q++;
        while (*q && *q != ' ' && *q != '\n')
            q++;
    }
    while (*q == ' ')
        q++;
    const char *e = q;
    while (*e && *e != ' ' && *e != '\n')
        e++;
    size_t n = strlen(frf) + strlen(tok) + 1;
    char *out = malloc(n);
    if (out)
        snprintf(out, n, "%.*s%s%s", (int)(q - frf), frf, tok, e);
    return out;
}

/* frf.uff with the first dataset 58 (every one, with all) cut to its
 * first line; with all, that line at f0 Hz. */
static char *frf_one_line(const char *frf, int all, double f0)
{
    size_t n = strlen(frf) + 1;
    char *out = malloc(n), *o = out;
    if (!out)
        return NULL;
    const char *p = frf;
    int done = 0;
    for (const char *d; (d = strstr(p, "    -1\n    58\n")) && (all || !done);) {
        /* up to and with record 6, then record 7 rewritten */
        const char *r7 = d;
        for (int k = 0; r7 && k < 8; k++)
            r7 = strchr(r7, '\n') + 1;
        memcpy(o, p, (size_t)(r7 - p));
        o += r7 - p;
        int ord, step;
        long npts;
        double x0, dx, z;
        if (sscanf(r7, "%d %ld %d %lf %lf %lf", &ord, &npts, &step, &x0, &dx, &z) != 6) {
            free(out);
            return NULL;
        }
        o += sprintf(o, "%10d%10d%10d%13.5E%13.5E%13.5E\n", ord, 1, step, all ? f0 : x0, dx, z);
        /* records 8-11 as they are, then the first line's re and im */
        const char *data = r7;
        for (int k = 0; k < 5; k++)
            data = strchr(data, '\n') + 1;
        const char *r8 = strchr(r7, '\n') + 1;
        memcpy(o, r8, (size_t)(data - r8));
        o += data - r8;
        double re, im;
        if (sscanf(data, "%lf %lf", &re, &im) != 2) {
            free(out);
            return NULL;
        }
        o += sprintf(o, "%20.12E%20.12E\n", re, im);
        p = strstr(data, "\n    -1\n") + 1;
        done = 1;
    }
    strcpy(o, p);
    return out;
}

int main(void)
{
    th_seed("test_files_lie", 0);
    if (tmpdir_make("ema_test_files_lie", tmp, sizeof tmp) != 0) {
        CHECK(0, "temporary folder");
        return th_done();
    }
    char sess[4300], err[4096];
    snprintf(sess, sizeof sess, "%s/session", tmp);
    snprintf(good, sizeof good, "%s/good", tmp);
    int rc = run(err, sizeof err, "'%s' synth --cause none --seed 3 -o '%s'%s", th_ema_bin(), sess, "");
    char cut[9000];
    snprintf(cut, sizeof cut,
             "cd '%s' && awk -F, 'NR == 1 || $1 ~ /^(K[0-4]|L[0-4]|[A-H][015])$/' points.csv > p && "
             "mv p points.csv && for f in records/*; do p=${f#records/}; p=${p%%%%_*}; "
             "grep -q \"^$p,\" points.csv || rm -f \"$f\"; done",
             sess);
    rc |= system(cut);
    if (!rc)
        rc = run(err, sizeof err, "'%s' acquire '%s' -o '%s' --quiet", th_ema_bin(), sess, good);
    if (!rc)
        rc = run(err, sizeof err, "'%s' identify '%s' --quiet%s", th_ema_bin(), good, "");
    if (!rc)
        rc = run(err, sizeof err, "'%s' fit '%s' --starts 1 --max-lines 24 --max-iter 10 --quiet%s", th_ema_bin(), good, "");
    if (!rc)
        rc = run(err, sizeof err, "'%s' diagnose '%s' --max-lines 24 --max-iter 10 --quiet%s", th_ema_bin(), good, "");
    CHECK(rc == 0, "a good output folder to edit (%s)", err);
    if (rc) {
        tmpdir_remove(tmp);
        return th_done();
    }
    char *modes = slurp(good, "modes.json"), *fit = slurp(good, "fit.json"),
         *diag = slurp(good, "diagnosis.json"), *frf = slurp(good, "frf.uff");
    static const stage *const of_modes[] = {&st_fit, &st_diag, &st_report, NULL};
    static const stage *const of_fit[] = {&st_diag, &st_report, NULL};
    static const stage *const of_acq[] = {&st_identify, &st_fit, &st_diag, &st_report, NULL};
    static const stage *const of_diag[] = {&st_report, NULL};
    static const stage *const of_frf[] = {&st_identify, &st_fit, &st_diag, &st_report, NULL};

    /* modes.json */
    char *t = strdup(modes);
    t[strlen(t) / 2] = 0;
    lie("modes.json cut in half", "modes.json", t, NULL, of_modes);
    lie("a frequency given as text", "modes.json",
        replace_value(modes, "\"modes\"", "frequency_hz", "\"thirty\""), "frequency_hz",
        of_modes);
    lie("a damping ratio of NaN", "modes.json",
        replace_value(modes, "\"modes\"", "damping_ratio", "NaN"), NULL, of_modes);
    lie("a shape value of NaN", "modes.json", replace(modes, "\"shape\"", "[\n", "[\n NaN, "),
        NULL, of_modes);
    lie("a frequency overflowing to Inf", "modes.json",
        replace_value(modes, "\"modes\"", "frequency_hz", "1e999"), NULL, of_modes);
    lie("a mode without damping_ratio", "modes.json",
        drop_key(modes, "\"modes\"", "damping_ratio"), "damping_ratio", of_modes);
    lie("a mode without a shape", "modes.json", drop_key(modes, "\"modes\"", "shape"), "shape",
        of_modes);
    lie("modes as an object", "modes.json", replace(modes, NULL, "\"modes\": [", "\"modes\": {\"x\": ["),
        NULL, of_modes);
    lie("a shape naming a point frf.uff lacks", "modes.json",
        replace(modes, "\"shape\"", "\"K0\":", "\"Z9\":"), "shape", of_modes);

    /* fit.json */
    t = strdup(fit);
    t[strlen(t) / 2] = 0;
    lie("fit.json cut in half", "fit.json", t, NULL, of_fit);
    lie("a parameter value given as text", "fit.json",
        replace_value(fit, "\"model\"", "value", "\"heavy\""), "value", of_fit);
    lie("a parameter value of NaN", "fit.json", replace_value(fit, "\"model\"", "value", "NaN"),
        NULL, of_fit);
    /* values of the right type no fit gives: the ranges modes.json's reader
       holds a mode to, and the parameters' own bounds */
    lie("a mode frequency of -5 Hz", "fit.json",
        replace_value(fit, "\"identified\"", "frequency_hz", "-5"), "frequency_hz", of_fit);
    lie("a damping ratio of 5", "fit.json",
        replace_value(fit, "\"identified\"", "damping_ratio", "5"), "damping_ratio", of_fit);
    lie("a mass of 0 (below its bounds)", "fit.json",
        replace_value(fit, "\"parameters\"", "value", "0"), "value", of_fit);
    /* fit.json without "model" is not a lie: its top level is a model file
     * too (parameters with values), which is what the readers fall back to */

    /* diagnosis.json */
    t = strdup(diag);
    t[strlen(t) / 2] = 0;
    lie("diagnosis.json cut in half", "diagnosis.json", t, NULL, of_diag);
    lie("a cause given as a number", "diagnosis.json",
        replace_value(diag, NULL, "cause", "3"), "cause", of_diag);
    lie("diagnosis.json without a cause", "diagnosis.json", drop_key(diag, NULL, "cause"),
        "cause", of_diag);

    /* acquire.json names the session (the mass, the claws) and the
     * specimen; fit took a cut one for none, as running out of memory
     * reading it was */
    char *acq = slurp(good, "acquire.json");
    t = acq ? strdup(acq) : NULL;
    if (t)
        t[strlen(t) / 2] = 0;
    lie("acquire.json cut in half", "acquire.json", t, NULL, of_acq);
    free(acq);

    /* frf.uff */
    t = strdup(frf);
    t[strlen(t) / 2] = 0;
    lie("frf.uff cut in half", "frf.uff", t, NULL, of_frf);
    /* the UFF reader takes numbers as strtod does, which reads nan and inf */
    lie("a transmissibility value NaN", "frf.uff", frf_value(frf, "NaN"), WANT_LINE, of_frf);
    lie("a transmissibility value Inf", "frf.uff", frf_value(frf, "-Inf"), WANT_LINE, of_frf);
    lie("a transmissibility value overflowing", "frf.uff", frf_value(frf, "1.0E+999"),
        WANT_LINE, of_frf);
    lie("one dataset of one line", "frf.uff", frf_one_line(frf, 0, 0.0), WANT_LINE, of_frf);
    lie("every dataset of one line, at 100 Hz", "frf.uff", frf_one_line(frf, 1, 100.0),
        WANT_LINE, of_frf);

    printf("# %d lying files, each through every stage that reads it\n", ncase);
    free(modes);
    free(fit);
    free(diag);
    free(frf);
    tmpdir_remove(tmp);
    return th_done();
}
