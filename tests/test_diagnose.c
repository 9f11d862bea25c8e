/* test_diagnose.c - the diagnosis finds a hidden effect: sessions written
 * by synth/effects.h from a truth richer than every fitted model, with each
 * cause (and none) at a magnitude drawn from the seed, go through the whole
 * pipeline as a user runs it ($EMA_BIN run DIR -o OUT, a subprocess), and
 * diagnosis.json must name the cause with a positive held-out gain.  The
 * pipeline sees only the session folder: the cause is in no file name,
 * manifest or metadata (checked here too).
 *
 * EMA_LONG=1 adds a sweep over more seeds and shrunken effect ranges and
 * prints the detection rate per cause and range. */
#define _XOPEN_SOURCE 700
#include <dirent.h>
#include <jansson.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "diag.h"
#include "effects.h"
#include "harness.h"
#include "lib/tmpdir.h"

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

/* No trace of the cause in what the pipeline reads. */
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

typedef struct {
    int ok;               /* pipeline ran and wrote diagnosis.json */
    char cause[64];
    double gain;          /* held-out FRF error reduction of the extended model */
} outcome;

static outcome run_pipeline(const char *session, const char *out)
{
    outcome r = {0};
    char cmd[8192], path[4096];
    snprintf(cmd, sizeof cmd, "'%.1000s' --quiet run '%.3000s' -o '%.3000s' >/dev/null 2>&1",
             th_ema_bin(), session, out);
    int rc = system(cmd);
    snprintf(path, sizeof path, "%.4000s/diagnosis.json", out);
    if (access(path, R_OK) != 0 && rc == 0) {
        /* a front end whose run stops before diagnose: run the stage */
        snprintf(cmd, sizeof cmd, "'%.1000s' --quiet diagnose '%.3000s' >/dev/null 2>&1", th_ema_bin(),
                 out);
        rc = system(cmd);
    }
    json_error_t je;
    json_t *root = json_load_file(path, 0, &je);
    if (rc != 0 || !root) {
        json_decref(root);
        return r;
    }
    const char *c = json_string_value(json_object_get(root, "cause"));
    snprintf(r.cause, sizeof r.cause, "%s", c ? c : "");
    json_t *g = json_object_get(root, "gain");
    r.gain = json_number_value(json_object_get(g, "frf_error_heldout_reduction"));
    r.ok = 1;
    json_decref(root);
    return r;
}

/* One hidden-effect session through the pipeline; returns 1 when found. */
static int one(fx_cause cause, uint64_t seed, double scale, int check, const char *tmp)
{
    char sdir[4096], odir[4096];
    snprintf(sdir, sizeof sdir, "%s/session_%llu_%d_%03d", tmp, (unsigned long long)seed,
             (int)cause, (int)(scale * 100));
    snprintf(odir, sizeof odir, "%s/out_%llu_%d_%03d", tmp, (unsigned long long)seed, (int)cause,
             (int)(scale * 100));
    fx_params p;
    fx_default_params(&p);
    p.cause = cause;
    p.seed = seed;
    p.range_scale = scale;
    fx_truth t;
    ema_error err;
    if (fx_write_session(sdir, &p, &t, &err) != EMA_OK) {
        CHECK(0, "write session %s seed %llu: %s", fx_cause_name(cause),
              (unsigned long long)seed, err.message);
        return 0;
    }
    if (check)
        CHECK(!leaks(sdir, cause), "session of seed %llu names no cause",
              (unsigned long long)seed);
    outcome r = run_pipeline(sdir, odir);
    int want_gain = cause != FX_NONE;
    int found = r.ok && !strcmp(r.cause, fx_cause_name(cause)) && (!want_gain || r.gain > 0);
    printf("# %-28s seed %llu scale %.2f magnitude %.3f (%s): diagnosed %s, gain %.3f\n",
           fx_cause_name(cause), (unsigned long long)seed, scale, t.magnitude, t.description,
           r.ok ? r.cause : "(pipeline failed)", r.gain);
    if (check) {
        CHECK(r.ok, "pipeline ran on %s seed %llu", fx_cause_name(cause),
              (unsigned long long)seed);
        CHECK(found,
              "hidden %s (seed %llu, %s) diagnosed as %s with gain %.3f "
              "(replay: ema synth --cause %s --seed %llu)",
              fx_cause_name(cause), (unsigned long long)seed, t.description, r.cause, r.gain,
              fx_cause_name(cause), (unsigned long long)seed);
    }
    tmpdir_remove(sdir);
    tmpdir_remove(odir);
    return found;
}

static void test_truth_is_richer(void)
{
    ema_error err;
    fx_params p;
    fx_default_params(&p);
    for (int c = 0; c < FX_NCAUSES; c++) {
        p.cause = (fx_cause)c;
        fx_truth t;
        mdl_model *m = fx_truth_model(&p, &t, &err);
        CHECK(m != NULL, "truth model for %s", fx_cause_name((fx_cause)c));
        if (!m)
            continue;
        int richer = mdl_is_frequency_dependent(m) && mdl_param_find(m, "k_ped") >= 0 &&
                     mdl_param_find(m, "k_knee_lf1") >= 0 && mdl_param_find(m, "g_x") >= 0 &&
                     mdl_param_find(m, "k_leg_rr1") >= 0;
        for (int k = 0; k < DIAG_NCANDIDATES; k++) {
            mdl_spider_options o;
            diag_candidate_options((diag_candidate)k, &o);
            mdl_spider_params sp;
            mdl_spider_default_params(&sp);
            mdl_model *cm = NULL;
            mdl_spider_create(&sp, &o, &cm, &err);
            if (cm) {
                richer &= mdl_nparam(m) > mdl_nparam(cm) && mdl_ndof(m) >= mdl_ndof(cm);
                mdl_free(cm);
            }
        }
        CHECK(richer, "the %s truth has every extension and more parameters than any candidate",
              fx_cause_name((fx_cause)c));
        mdl_free(m);
    }
    p.cause = (fx_cause)FX_NCAUSES;
    fx_truth t;
    CHECK(fx_truth_model(&p, &t, &err) == NULL && err.code == EMA_EARG, "an unknown cause is refused");
    CHECK(fx_cause_from_name("leg-flexibility") == FX_LEG_FLEXIBILITY &&
              fx_cause_from_name("bogus") == -1,
          "cause names round trip");
}

int main(void)
{
    th_seed("test_diagnose", 1);
    test_truth_is_richer();
    char tmp[] = "/tmp/ema_test_diagnose_XXXXXX";
    if (!mkdtemp(tmp)) {
        CHECK(0, "temporary folder");
        return th_done();
    }
    /* the normal run: every cause and none, two seeds each */
    static const uint64_t seeds[2] = {11, 12};
    for (int s = 0; s < 2; s++)
        for (int c = 0; c < FX_NCAUSES; c++)
            one((fx_cause)c, seeds[s], 1.0, 1, tmp);
    /* none at seed 3: the diagnosis' baseline refit stays in a poor basin
     * (6.6 x the noise) that the asymmetric candidate escapes, which used to
     * credit bilateral-asymmetry; refitting the baseline from the candidate
     * (diag.c) gives 1.3 x and none */
    one(FX_NONE, 3, 1.0, 1, tmp);

    if (getenv("EMA_LONG") && *getenv("EMA_LONG") == '1') {
        /* the sweep: more seeds, effects shrunk towards none */
        static const double scales[3] = {0.7, 0.45, 0.25};
        enum { NSEED = 4 };
        int found[FX_NCAUSES][3] = {{0}};
        for (int k = 0; k < 3; k++)
            for (int c = 0; c < FX_NCAUSES; c++)
                for (int s = 0; s < NSEED; s++)
                    found[c][k] += one((fx_cause)c, 100 + (uint64_t)s, scales[k], 0, tmp);
        for (int c = 0; c < FX_NCAUSES; c++) {
            double smallest = -1;
            printf("# detection %-28s", fx_cause_name((fx_cause)c));
            for (int k = 0; k < 3; k++) {
                printf("  scale %.2f: %d/%d", scales[k], found[c][k], NSEED);
                if (found[c][k] * 4 >= NSEED * 3)
                    smallest = scales[k];
            }
            if (c == FX_NONE)
                printf("  (none: the rate of correctly naming no effect)\n");
            else if (smallest > 0)
                printf("  smallest range found in >= 3/4: scale %.2f\n", smallest);
            else
                printf("  not found reliably at these ranges\n");
        }
    }
    tmpdir_remove(tmp);
    return th_done();
}
