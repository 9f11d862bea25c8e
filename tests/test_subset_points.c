/* test_subset_points.c - sessions whose points.csv is not the full 50:
 * two legs left out (40 points, a common shortcut in a lab: legs G and H,
 * their records absent) and two extra points (a sixth point on leg A and
 * a sixth on the cephalothorax, measured like their neighbours).  Every
 * stage runs on each through `ema` as a user runs it (acquire, identify,
 * fit, diagnose, report; fit and diagnose on a small problem, one start,
 * 24 lines, 10 iterations) and must finish, with every output naming
 * exactly the points the session measured. */
#define _XOPEN_SOURCE 700
#include <jansson.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "lib/tmpdir.h"

static char tmp[4096];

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

static json_t *load(const char *dir, const char *name)
{
    char path[4400];
    snprintf(path, sizeof path, "%.4000s/%s", dir, name);
    json_error_t je;
    return json_load_file(path, 0, &je);
}

/* How many times "NAME " opens an ID line of a dataset 58 in frf.uff:
 * the datasets per point. */
static int uff_datasets_of(const char *dir, const char *point)
{
    char path[4400], pat[64];
    snprintf(path, sizeof path, "%.4000s/frf.uff", dir);
    snprintf(pat, sizeof pat, "\n%s ", point);
    char *t = tmpdir_slurp(path);
    int n = 0;
    for (const char *p = t; p && (p = strstr(p, pat)) != NULL; p++)
        n++;
    free(t);
    return n;
}

/* All stages on session sess into out; npoint measured points; present
 * and absent are points that must and must not be in every output. */
static void all_stages(const char *label, const char *sess, const char *out, int npoint,
                       const char *const *present, const char *const *absent)
{
    char err[4096];
    const char *ema = th_ema_bin();
    int rc = run(err, sizeof err, "'%s' acquire '%s' -o '%s' --quiet", ema, sess, out);
    CHECK(rc == 0, "%s: acquire (%s)", label, err);
    json_t *a = load(out, "acquire.json");
    json_t *sum = json_object_get(a, "summary");
    CHECK(json_integer_value(json_object_get(sum, "points")) == npoint,
          "%s: acquire.json counts %d points (%lld)", label, npoint,
          (long long)json_integer_value(json_object_get(sum, "points")));
    json_decref(a);
    int ok = 1;
    for (const char *const *p = present; *p; p++)
        ok &= uff_datasets_of(out, *p) == 1;
    for (const char *const *p = absent; *p; p++)
        ok &= uff_datasets_of(out, *p) == 0;
    CHECK(ok, "%s: frf.uff holds one dataset per measured point and none for the others", label);

    rc = run(err, sizeof err, "'%s' identify '%s' --quiet", ema, out);
    CHECK(rc == 0, "%s: identify (%s)", label, err);
    json_t *m = load(out, "modes.json");
    json_t *modes = json_object_get(m, "modes");
    ok = json_array_size(modes) > 0;
    size_t i;
    json_t *mode;
    json_array_foreach(modes, i, mode)
    {
        json_t *sh = json_object_get(mode, "shape");
        ok &= (int)json_object_size(sh) == npoint;
        for (const char *const *p = present; *p; p++)
            ok &= json_object_get(sh, *p) != NULL;
        for (const char *const *p = absent; *p; p++)
            ok &= json_object_get(sh, *p) == NULL;
    }
    CHECK(ok, "%s: %zu modes, each shape over exactly the %d measured points", label,
          json_array_size(modes), npoint);
    json_decref(m);

    rc = run(err, sizeof err,
             "'%s' fit '%s' --starts 1 --max-lines 24 --max-iter 10 --quiet", ema, out);
    CHECK(rc == 0, "%s: fit (%s)", label, err);
    json_t *f = load(out, "fit.json");
    json_t *fe = json_object_get(f, "errors");
    CHECK(f && json_is_number(json_object_get(fe, "frf_error")) &&
              json_integer_value(json_object_get(fe, "paired_modes")) > 0,
          "%s: fit.json with paired modes and an FRF error", label);
    json_decref(f);

    rc = run(err, sizeof err, "'%s' diagnose '%s' --max-lines 24 --max-iter 10 --quiet", ema, out);
    CHECK(rc == 0, "%s: diagnose (%s)", label, err);
    json_t *d = load(out, "diagnosis.json");
    json_t *dec = json_object_get(d, "decision");
    CHECK(d && json_is_string(json_object_get(d, "cause")) &&
              json_integer_value(json_object_get(dec, "heldout_points")) == npoint,
          "%s: diagnosis.json names a cause, %d points held out (%lld)", label, npoint,
          (long long)json_integer_value(json_object_get(dec, "heldout_points")));
    json_decref(d);

    rc = run(err, sizeof err, "'%s' report '%s' --quiet", ema, out);
    CHECK(rc == 0, "%s: report (%s)", label, err);
    char path[4400];
    snprintf(path, sizeof path, "%.4000s/report.html", out);
    char *html = tmpdir_slurp(path);
    ok = html != NULL;
    for (const char *const *p = present; ok && *p; p++) {
        char q[64];
        snprintf(q, sizeof q, "\"%s\"", *p);
        ok &= strstr(html, q) != NULL;
    }
    CHECK(ok, "%s: report.html written, naming the measured points", label);
    free(html);
}

int main(void)
{
    th_seed("test_subset_points", 4);
    if (tmpdir_make("ema_test_subset_points", tmp, sizeof tmp) != 0) {
        CHECK(0, "temporary folder");
        return th_done();
    }
    char full[4300], s40[4300], sx[4300], o40[4300], ox[4300], err[4096], cmd[20000];
    snprintf(full, sizeof full, "%s/full", tmp);
    snprintf(s40, sizeof s40, "%s/s40", tmp);
    snprintf(sx, sizeof sx, "%s/extra", tmp);
    snprintf(o40, sizeof o40, "%s/o40", tmp);
    snprintf(ox, sizeof ox, "%s/oextra", tmp);
    int rc = run(err, sizeof err, "'%s' synth --cause none --seed 4 -o '%s'", th_ema_bin(), full);
    CHECK(rc == 0, "synthetic session (%s)", err);
    /* 40 points: legs G and H (and their claws) left out, no records */
    snprintf(cmd, sizeof cmd,
             "cp -r '%.4000s' '%.4000s' && cd '%.4000s' && grep -v '^[GH][0-9],' points.csv > p && "
             "mv p points.csv && rm -f records/G* records/H*",
             full, s40, s40);
    rc = system(cmd);
    /* two extra points, measured like their neighbours */
    snprintf(cmd, sizeof cmd,
             "cp -r '%.4000s' '%.4000s' && cd '%.4000s' && "
             "printf 'K5,cephalothorax,0.00,4.00,0.00\\nA6,leg,-5.00,-6.00,0.00\\n' >> points.csv && "
             "for r in 1 2 3; do cp records/K4_$r.flac records/K5_$r.flac && "
             "cp records/A5_$r.flac records/A6_$r.flac; done",
             full, sx, sx);
    rc |= system(cmd);
    CHECK(rc == 0, "the 40-point and the extra-point sessions");
    if (rc) {
        tmpdir_remove(tmp);
        return th_done();
    }
    static const char *const kept[] = {"A1", "F5", "K0", "L4", NULL};
    static const char *const gone[] = {"G1", "H5", "G3", NULL};
    all_stages("40 points", s40, o40, 40, kept, gone);
    static const char *const extra[] = {"A1", "H5", "K5", "A6", NULL};
    static const char *const none[] = {NULL};
    all_stages("52 points", sx, ox, 52, extra, none);
    tmpdir_remove(tmp);
    return th_done();
}
