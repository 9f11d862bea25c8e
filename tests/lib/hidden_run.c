/* hidden_run.c - see hidden_run.h. */
#define _XOPEN_SOURCE 700
#include "hidden_run.h"

#include <dirent.h>
#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "tmpdir.h"

/* 1 when a file's text (first 64 kB) contains s. */
static int file_contains(const char *path, const char *s)
{
    FILE *fp = fopen(path, "rb");
    if (!fp)
        return 0;
    static char buf[65536];
    size_t n = fread(buf, 1, sizeof buf - 1, fp);
    fclose(fp);
    buf[n] = 0;
    return strstr(buf, s) != NULL;
}

/* A trace of the cause in what the pipeline reads. */
static int leaks(const char *dir, fx_cause cause)
{
    char path[4096];
    const char *name = fx_cause_name(cause);
    int bad = 0;
    snprintf(path, sizeof path, "%.4000s/session.ini", dir);
    bad |= file_contains(path, name);
    snprintf(path, sizeof path, "%.4000s/points.csv", dir);
    bad |= file_contains(path, name);
    snprintf(path, sizeof path, "%.4000s/records", dir);
    DIR *d = opendir(path);
    struct dirent *e;
    while (d && (e = readdir(d)))
        bad |= strstr(e->d_name, name) != NULL || strstr(e->d_name, "none") != NULL;
    if (d)
        closedir(d);
    return bad;
}

static void run_pipeline(const char *ema, const char *session, const char *out, hidden_outcome *r)
{
    char cmd[8192], path[4096];
    snprintf(cmd, sizeof cmd, "'%.1000s' --quiet run '%.3000s' -o '%.3000s' >/dev/null 2>&1", ema,
             session, out);
    int rc = system(cmd);
    snprintf(path, sizeof path, "%.4000s/diagnosis.json", out);
    json_error_t je;
    json_t *root = json_load_file(path, 0, &je);
    if (rc != 0 || !root) {
        json_decref(root);
        return;
    }
    const char *c = json_string_value(json_object_get(root, "cause"));
    snprintf(r->cause, sizeof r->cause, "%s", c ? c : "");
    json_t *g = json_object_get(root, "gain");
    r->gain = json_number_value(json_object_get(g, "frf_error_heldout_reduction"));
    json_t *x = json_object_get(g, "excess_error_explained");
    r->explained = json_is_number(x) ? json_number_value(x) : NAN;
    r->ok = 1;
    json_decref(root);
}

hidden_outcome hidden_run(const char *ema, fx_cause cause, uint64_t seed, double scale,
                          const char *tmp)
{
    hidden_outcome r;
    memset(&r, 0, sizeof r);
    r.explained = NAN;
    char sdir[4096], odir[4096];
    snprintf(sdir, sizeof sdir, "%.3900s/session_%llu_%d_%03d", tmp, (unsigned long long)seed,
             (int)cause, (int)(scale * 100));
    snprintf(odir, sizeof odir, "%.3900s/out_%llu_%d_%03d", tmp, (unsigned long long)seed,
             (int)cause, (int)(scale * 100));
    fx_params p;
    fx_default_params(&p);
    p.cause = cause;
    p.seed = seed;
    p.range_scale = scale;
    ema_error err;
    if (fx_write_session(sdir, &p, &r.truth, &err) != EMA_OK) {
        snprintf(r.message, sizeof r.message, "%.500s", err.message);
        return r;
    }
    r.written = 1;
    r.leaks = leaks(sdir, cause);
    run_pipeline(ema, sdir, odir, &r);
    tmpdir_remove(sdir);
    tmpdir_remove(odir);
    return r;
}
