/* test_bad_inputs.c - every bad input of session-format.md end to end
 * through `ema run SESSION -o OUT` as a subprocess.
 *
 * tests/test_acq_bad.c covers the acquisition stage (`ema acquire`, with
 * and without --strict).  Here the whole pipeline runs, and each case
 * checks what a technician sees: the message names the file (and line),
 * the exit status is non-zero or the item is skipped with a reason, and
 * OUT holds no output of the failed stage, no half-written file and no
 * ".NAME.tmp.PID" temporary.
 *
 *  - fatal cases (manifest and points.csv problems, no usable record): one
 *    small session each; `ema run` must stop at acquire, exit 1, leave OUT
 *    empty;
 *  - record problems: one realistic session (tests/lib/session_gen) with
 *    one planted problem per record, written over the synthetic records;
 *    one `ema run` must finish, name every bad record with its reason on
 *    stderr and in acquire.json, and leave the other points in the results
 *    (TBI_FATAL_ONLY=1 skips this part, for a quick run of the rest).
 */
#include <dirent.h>
#include <jansson.h>
#include <math.h>
#include <sndfile.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "harness.h"
#include "lib/session_gen.h"
#include "lib/tmpdir.h"
#include "synth.h"

static const char *ema_bin;
static uint64_t rng;

static int has(const char *text, const char *needle)
{
    return text && needle && strstr(text, needle) != NULL;
}

/* Run `ema run dir -o out`; stderr text into err (size n); exit status. */
static int ema_run(const char *dir, const char *out, char *err, size_t n)
{
    char cmd[4096], errpath[600];
    snprintf(errpath, sizeof errpath, "%s.stderr", out);
    snprintf(cmd, sizeof cmd, "'%s' run '%s' -o '%s'", ema_bin, dir, out);
    return tmpdir_run(cmd, errpath, err, n);
}

/* Files in out that no failed run may leave: temporaries (".x.tmp.PID")
 * always; with want_empty, anything at all.  Returns the count and puts
 * the first name in first. */
static int leftovers(const char *out, int want_empty, char *first, size_t n)
{
    first[0] = '\0';
    DIR *d = opendir(out);
    if (!d)
        return 0;
    int bad = 0;
    struct dirent *e;
    while ((e = readdir(d))) {
        if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, ".."))
            continue;
        if (want_empty || (e->d_name[0] == '.' && strstr(e->d_name, ".tmp."))) {
            if (!bad++)
                snprintf(first, n, "%s", e->d_name);
        }
    }
    closedir(d);
    return bad;
}

/* ---- fatal cases -------------------------------------------------------- */

static const synth_2dof chain = {1.0e-3, 0.5e-3, 100.0, 150.0, 0.05, 0.03};
static synth_point small_pts[5];

static int small_session(char *dir, size_t n)
{
    size_t ngp;
    const synth_point *gp = synth_gp001_points(&ngp);
    for (int i = 0; i < 4; i++)
        small_pts[i] = gp[i];
    small_pts[4] = gp[50];
    synth_params p = synth_default_params();
    p.points = small_pts;
    p.npoint = 5;
    p.nframes = 16384;
    p.tf = synth_2dof_tf;
    p.tf_user = (void *)&chain;
    p.seed = th_rand_u64(&rng);
    ema_error err;
    if (tmpdir_make("test_bad_inputs", dir, n))
        return -1;
    return synth_write_session(dir, &p, &err) == EMA_OK ? 0 : -1;
}

/* Replace the text `from` (first occurrence) in a file by `to`; returns the
 * 1-based line where it was, 0 if absent. */
static long replace_in(const char *path, const char *from, const char *to)
{
    char *txt = tmpdir_slurp(path);
    char *at = txt ? strstr(txt, from) : NULL;
    if (!at) {
        free(txt);
        return 0;
    }
    long line = 1;
    for (const char *p = txt; p < at; p++)
        line += *p == '\n';
    size_t cap = strlen(txt) + strlen(to) + 1;
    char *out = malloc(cap);
    snprintf(out, cap, "%.*s%s%s", (int)(at - txt), txt, to, at + strlen(from));
    tmpdir_write(path, out);
    free(out);
    free(txt);
    return line;
}

typedef enum { EDIT_INI, EDIT_CSV, EDIT_RECORDS } edit_kind;

typedef struct {
    const char *what;
    edit_kind kind;
    const char *from, *to;  /* text edit; to = NULL: write `from` as the whole file */
    const char *file;       /* file the message must name (under the session) */
    int want_line;          /* 1: the message gives file:LINE of the edit */
    const char *words;      /* the message must say this */
} fatal_case;

static const fatal_case fatal_cases[] = {
    {"manifest: missing key", EDIT_INI, "repeats = 3\n", "", "session.ini", 0,
     "missing key 'repeats'"},
    {"manifest: misspelt key", EDIT_INI, "full_scale = 0.1", "ful_scale = 0.1", "session.ini",
     0, "missing key 'full_scale' in section [reference]"},
    {"manifest: non-numeric value", EDIT_INI, "sensitivity = 40", "sensitivity = forty",
     "session.ini", 1, "is not a number"},
    {"manifest: misspelt section", EDIT_INI, "[reference]", "[refrence]", "session.ini", 0,
     "missing section [reference] (key 'channel'); is [refrence] a typo?"},
    {"manifest: value out of range", EDIT_INI, "channel = 2", "channel = 0", "session.ini", 1,
     "outside"},
    {"manifest: records pattern without {repeat}", EDIT_INI, "{point}_{repeat}", "{point}",
     "session.ini", 1, "{repeat}"},
    {"manifest: empty file", EDIT_INI, "", NULL, "session.ini", 0, "missing"},
    {"points.csv: missing column", EDIT_CSV, "point,part,x_mm,y_mm,z_mm",
     "point,part,x_mm,y_mm,zz_mm", "points.csv", 1, "'z_mm'"},
    {"points.csv: bad number", EDIT_CSV, ",0.00\n", ",0.0.0\n", "points.csv", 1,
     "is not a number"},
    {"points.csv: duplicate point", EDIT_CSV, "A2,", "A1,", "points.csv", 1, "already on line"},
    {"points.csv: bad point name", EDIT_CSV, "A2,", "A 2,", "points.csv", 1, "bad point name"},
    {"points.csv: header only", EDIT_CSV, "point,part,x_mm,y_mm,z_mm\n", NULL, "points.csv", 0,
     "no measured points"},
    {"points.csv: absent", EDIT_CSV, NULL, NULL, "points.csv", 0, "cannot open"},
    {"records folder absent", EDIT_RECORDS, NULL, NULL, "records", 0,
     "cannot list the records folder"},
};

static void run_fatal(const fatal_case *c)
{
    char dir[256], path[400], out[400], want[600], err[8192], first[256];
    if (small_session(dir, sizeof dir)) {
        CHECK(0, "%s: session written", c->what);
        return;
    }
    long line = 0;
    snprintf(path, sizeof path, "%s/%s", dir, c->kind == EDIT_INI ? "session.ini"
                                             : c->kind == EDIT_CSV ? "points.csv"
                                                                   : "records");
    if (c->kind == EDIT_RECORDS) {
        tmpdir_remove(path);
    } else if (!c->from) {
        remove(path);
    } else if (!c->to) {
        tmpdir_write(path, c->from);
    } else {
        line = replace_in(path, c->from, c->to);
        CHECK(line > 0, "%s: edit applied", c->what);
    }
    snprintf(out, sizeof out, "%s/out", dir);
    int rc = ema_run(dir, out, err, sizeof err);
    if (c->want_line)
        snprintf(want, sizeof want, "ema: %s/%s:%ld: ", dir, c->file, line);
    else
        snprintf(want, sizeof want, "ema: %s/%s", dir, c->file);
    CHECK(rc == 1, "%s: ema run exits 1 (got %d)", c->what, rc);
    CHECK(has(err, want) && has(err, c->words), "%s: message names '%s' and says '%s': %s",
          c->what, want + 5, c->words, err);
    int nleft = leftovers(out, 1, first, sizeof first);
    CHECK(nleft == 0, "%s: OUT holds no file (%d, first '%s')", c->what, nleft, first);
    tmpdir_remove(dir);
}

/* Every record unusable: nothing sound to write, and a stale result of an
 * earlier good run in OUT is not mistaken for this one. */
static void run_no_good_record(void)
{
    char dir[256], out[400], err[8192], first[256], path[600];
    if (small_session(dir, sizeof dir)) {
        CHECK(0, "no good record: session written");
        return;
    }
    snprintf(out, sizeof out, "%s/out", dir);
    for (int i = 0; i < 4; i++)
        for (int r = 1; r <= 3; r++) {
            snprintf(path, sizeof path, "%s/records/%s_%d.flac", dir, small_pts[i].name, r);
            tmpdir_write(path, "not a sound file\n");
        }
    int rc = ema_run(dir, out, err, sizeof err);
    CHECK(rc == 1 && has(err, dir) && has(err, "no readable record"),
          "no good record: exit 1 naming the session: %s", err);
    CHECK(has(err, "/records/A1_1.flac: unreadable record: "),
          "no good record: the first unreadable record and libsndfile's reason are named: %s",
          err);
    int nleft = leftovers(out, 1, first, sizeof first);
    CHECK(nleft == 0, "no good record: OUT holds no file (%d, first '%s')", nleft, first);
    tmpdir_remove(dir);
}

/* ---- record problems in one realistic session -------------------------- */

typedef struct {
    int channels, rate;
    sf_count_t frames;
    double *x; /* x: [frames][channels], normalised samples */
} record;

static int rec_read(const char *path, record *r)
{
    SF_INFO info;
    memset(&info, 0, sizeof info);
    SNDFILE *f = sf_open(path, SFM_READ, &info);
    if (!f)
        return -1;
    r->channels = info.channels;
    r->rate = info.samplerate;
    r->frames = info.frames;
    r->x = malloc((size_t)info.frames * (size_t)info.channels * sizeof *r->x);
    sf_count_t got = r->x ? sf_readf_double(f, r->x, info.frames) : 0;
    sf_close(f);
    return got == info.frames ? 0 : -1;
}

/* Write r (channels 0..nch-1 of it) as FLAC 24-bit, or WAV float to carry
 * NaN and Inf. */
static int rec_write(const char *path, const record *r, int nch, int rate, int as_float)
{
    SF_INFO info;
    memset(&info, 0, sizeof info);
    info.samplerate = rate;
    info.channels = nch;
    info.format = as_float ? SF_FORMAT_WAV | SF_FORMAT_FLOAT : SF_FORMAT_FLAC | SF_FORMAT_PCM_24;
    SNDFILE *f = sf_open(path, SFM_WRITE, &info);
    if (!f)
        return -1;
    sf_command(f, SFC_SET_CLIPPING, NULL, SF_TRUE);
    double *fr = malloc((size_t)nch * sizeof *fr);
    for (sf_count_t k = 0; k < r->frames; k++) {
        for (int c = 0; c < nch; c++)
            fr[c] = r->x[(size_t)k * (size_t)r->channels + (size_t)c];
        sf_writef_double(f, fr, 1);
    }
    free(fr);
    return sf_close(f) == 0 ? 0 : -1;
}

typedef enum {
    P_MISSING, P_TRUNCATED, P_RATE, P_MONO, P_CLIP, P_DROPOUT, P_NAN, P_INF, P_MOVED
} planted;

typedef struct {
    planted kind;
    const char *point;
    int repeat;
    const char *reason;  /* in acquire.json */
    const char *words;   /* on stderr after the record's path */
} plant;

static const plant plants[] = {
    {P_MISSING, "A1", 1, "missing", "record missing"},
    {P_TRUNCATED, "A5", 2, "unreadable", "unreadable record"},
    {P_RATE, "B1", 1, "wrong-rate", "sample rate 51200 Hz"},
    {P_MONO, "B5", 3, "too-few-channels", "1 channel(s)"},
    {P_CLIP, "C1", 2, "clipped", "clipped"},
    {P_DROPOUT, "C5", 3, "dropout", "dropout"},
    {P_NAN, "D1", 1, "nan", "NaN sample(s) in channel 2"},
    {P_INF, "D5", 2, "inf", "infinite sample(s) in channel 2"},
    {P_MOVED, "E1", 3, "moved", "moved"},
};
enum { NPLANT = sizeof plants / sizeof plants[0] };

static int plant_one(const char *dir, const plant *p)
{
    char path[600], other[600];
    snprintf(path, sizeof path, "%s/records/%s_%d.flac", dir, p->point, p->repeat);
    if (p->kind == P_MISSING)
        return remove(path);
    if (p->kind == P_TRUNCATED)
        return truncate(path, 30000);
    record r = {0};
    if (rec_read(path, &r))
        return -1;
    int rc = 0;
    size_t nch = (size_t)r.channels, n = (size_t)r.frames;
    double peak = 0;
    for (size_t k = 0; k < n; k++)
        peak = fmax(peak, fabs(r.x[k * nch + 1]));
    switch (p->kind) {
    case P_RATE: rc = rec_write(path, &r, r.channels, 2 * r.rate, 0); break;
    case P_MONO: rc = rec_write(path, &r, 1, r.rate, 0); break;
    case P_CLIP:
        /* the LDV peak driven to twice full scale, then clipped */
        for (size_t k = 0; k < n; k++)
            r.x[k * nch + 1] = fmax(-1.0, fmin(1.0, r.x[k * nch + 1] * 2.0 / peak));
        rc = rec_write(path, &r, r.channels, r.rate, 0);
        break;
    case P_DROPOUT:
        /* a speckle dropout: 40 ms of garbage late in the record */
        for (size_t k = n / 2; k < n / 2 + 1024 && k < n; k++)
            r.x[k * nch + 1] = 0.3 * (2.0 * th_rand_uniform(&rng) - 1.0);
        rc = rec_write(path, &r, r.channels, r.rate, 0);
        break;
    case P_NAN:
    case P_INF:
        r.x[(n / 3) * nch + 1] = p->kind == P_NAN ? NAN : INFINITY;
        r.x[(n / 3 + 7) * nch + 1] = p->kind == P_NAN ? NAN : -INFINITY;
        rc = rec_write(path, &r, r.channels, r.rate, 1);
        break;
    case P_MOVED: {
        /* the spider moved: the laser saw another spot (K0's response) */
        record o = {0};
        snprintf(other, sizeof other, "%s/records/K0_%d.flac", dir, p->repeat);
        rc = rec_read(other, &o);
        for (size_t k = 0; !rc && k < n && k < (size_t)o.frames; k++)
            r.x[k * nch + 1] = o.x[k * (size_t)o.channels + 1];
        free(o.x);
        if (!rc)
            rc = rec_write(path, &r, r.channels, r.rate, 0);
        break;
    }
    default: rc = -1;
    }
    free(r.x);
    return rc;
}

static const char *jstr(json_t *o, const char *key)
{
    const char *v = json_string_value(json_object_get(o, key));
    return v ? v : "";
}

/* The reason acquire.json gives for point/repeat, "" when accepted. */
static const char *json_reason(json_t *acq, const char *point, int repeat)
{
    size_t i;
    json_t *pt;
    json_array_foreach(json_object_get(acq, "points"), i, pt) {
        if (strcmp(jstr(pt, "name"), point))
            continue;
        json_t *rp = json_array_get(json_object_get(pt, "repeats"), (size_t)repeat - 1);
        return jstr(rp, "reason");
    }
    return "(point absent)";
}

static int point_status_is(json_t *acq, const char *point, const char *status)
{
    size_t i;
    json_t *pt;
    json_array_foreach(json_object_get(acq, "points"), i, pt) {
        if (!strcmp(jstr(pt, "name"), point))
            return !strcmp(jstr(pt, "status"), status);
    }
    return 0;
}

static void run_record_problems(void)
{
    char dir[256], out[400], err[65536], first[256], path[800], src[800];
    if (tmpdir_make("test_bad_inputs", dir, sizeof dir) ||
        session_gen_small(dir, "BAD", th_rand_u64(&rng))) {
        CHECK(0, "record problems: session written");
        return;
    }
    for (int i = 0; i < NPLANT; i++)
        CHECK(plant_one(dir, &plants[i]) == 0, "planted %s in %s_%d", plants[i].reason,
              plants[i].point, plants[i].repeat);
    /* a point without records: every repeat of F1 gone */
    for (int r = 1; r <= 3; r++) {
        snprintf(path, sizeof path, "%s/records/F1_%d.flac", dir, r);
        remove(path);
    }
    /* records without a point: a copy under a name points.csv lacks, and a
     * repeat number beyond the manifest's */
    snprintf(src, sizeof src, "%s/records/K1_1.flac", dir);
    char *cmd = malloc(4096);
    snprintf(cmd, 4096, "cp '%s' '%s/records/Z9_1.flac' && cp '%s' '%s/records/K1_7.flac'", src,
             dir, src, dir);
    CHECK(system(cmd) == 0, "stray records copied");
    free(cmd);

    snprintf(out, sizeof out, "%s/out", dir);
    int rc = ema_run(dir, out, err, sizeof err);
    CHECK(rc == 0, "record problems: ema run goes on and finishes (exit %d)", rc);
    if (rc != 0) {
        size_t len = strlen(err);
        printf("# stderr (end): %s\n", err + (len > 1500 ? len - 1500 : 0));
    }
    for (int i = 0; i < NPLANT; i++) {
        char want[900];
        snprintf(want, sizeof want, "ema: %s/records/%s_%d.flac: ", dir, plants[i].point,
                 plants[i].repeat);
        const char *at = strstr(err, want);
        const char *eol = at ? strchr(at, '\n') : NULL;
        int says = at && (eol ? (size_t)(eol - at) : strlen(at)) > strlen(want) &&
                   strstr(at, plants[i].words) && (!eol || strstr(at, plants[i].words) < eol);
        CHECK(says, "%s: stderr names %s_%d.flac and says '%s'", plants[i].reason,
              plants[i].point, plants[i].repeat, plants[i].words);
    }
    snprintf(path, sizeof path, "ema: %s/points.csv:", dir);
    CHECK(has(err, path) && has(err, "point 'F1' has no records"),
          "point without records: named with its points.csv line");
    snprintf(path, sizeof path, "%s/records/Z9_1.flac: record for point 'Z9'", dir);
    CHECK(has(err, path), "record without point: Z9_1.flac named");
    snprintf(path, sizeof path, "%s/records/K1_7.flac: repeat 7 outside 1..3", dir);
    CHECK(has(err, path), "record beyond the repeats: K1_7.flac named");

    snprintf(path, sizeof path, "%s/acquire.json", out);
    json_error_t je;
    json_t *acq = json_load_file(path, 0, &je);
    CHECK(acq != NULL, "acquire.json written and valid JSON");
    for (int i = 0; acq && i < NPLANT; i++) {
        const char *got = json_reason(acq, plants[i].point, plants[i].repeat);
        CHECK(!strcmp(got, plants[i].reason), "acquire.json: %s_%d rejected as '%s' (got '%s')",
              plants[i].point, plants[i].repeat, plants[i].reason, got);
    }
    CHECK(acq && point_status_is(acq, "F1", "excluded"), "acquire.json: F1 excluded");
    CHECK(acq && point_status_is(acq, "A1", "ok") && point_status_is(acq, "E1", "ok"),
          "points with one bad repeat stay in the results");
    json_decref(acq);
    static const char *const outputs[] = {"frf.uff", "modes.json", "fit.json", "diagnosis.json",
                                          "report.html", "run.json"};
    for (size_t k = 0; k < sizeof outputs / sizeof outputs[0]; k++) {
        snprintf(path, sizeof path, "%s/%s", out, outputs[k]);
        CHECK(access(path, R_OK) == 0, "record problems: %s written", outputs[k]);
    }
    int nleft = leftovers(out, 0, first, sizeof first);
    CHECK(nleft == 0, "record problems: no temporary file left (%d, first '%s')", nleft, first);
    tmpdir_remove(dir);
}

int main(void)
{
    rng = th_seed("test_bad_inputs", 7);
    ema_bin = th_ema_bin();
    CHECK(access(ema_bin, X_OK) == 0, "ema binary at %s (set EMA_BIN)", ema_bin);
    if (access(ema_bin, X_OK) != 0)
        return th_done();
    for (size_t i = 0; i < sizeof fatal_cases / sizeof fatal_cases[0]; i++)
        run_fatal(&fatal_cases[i]);
    run_no_good_record();
    if (!getenv("TBI_FATAL_ONLY"))
        run_record_problems();
    return th_done();
}
