/* test_acq_bad.c - one test per bad input to `ema acquire`, each built
 * inside the test from a small synthetic session.  Fatal problems (manifest,
 * points.csv) must fail with the file and line and leave no output; record
 * problems must drop the repeat with a note naming the record (and, with
 * --strict, fail naming it and leave no output). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "harness.h"
#include "lib/tmpdir.h"
#include "synth.h"

static const synth_2dof chain = {1.0e-3, 0.5e-3, 100.0, 150.0, 0.05, 0.03};
static synth_point pts[5];
static const char *ema_bin;

static synth_params small_params(synth_format fmt)
{
    size_t n;
    const synth_point *gp = synth_gp001_points(&n);
    for (int i = 0; i < 4; i++)
        pts[i] = gp[i];
    pts[4] = gp[50];
    synth_params p = synth_default_params();
    p.points = pts;
    p.npoint = 5;
    p.nframes = 16384;
    p.tf = synth_2dof_tf;
    p.tf_user = (void *)&chain;
    p.format = fmt;
    return p;
}

typedef struct {
    char dir[256];
    char out[320];
    char err_text[8192];
    int rc;
} tcase;

static int make_session(tcase *t, const synth_params *p)
{
    ema_error err;
    if (tmpdir_make("test_acq_bad", t->dir, sizeof t->dir))
        return -1;
    snprintf(t->out, sizeof t->out, "%s/out", t->dir);
    return synth_write_session(t->dir, p, &err) == EMA_OK ? 0 : -1;
}

/* Run ema acquire on the session; stderr into t->err_text. */
static void run(tcase *t, const char *extra)
{
    char cmd[2048], errpath[400];
    snprintf(errpath, sizeof errpath, "%s/stderr.txt", t->dir);
    snprintf(cmd, sizeof cmd, "'%s' acquire '%s' -o '%s' %s", ema_bin, t->dir, t->out, extra);
    t->rc = tmpdir_run(cmd, errpath, t->err_text, sizeof t->err_text);
}

/* The out folder holds nothing (or was never made). */
static int no_output(const tcase *t)
{
    int n = tmpdir_count(t->out);
    return n <= 0;
}

/* Replace the first line starting with `key` inside [section] by `repl`
 * (NULL deletes it).  Returns its 1-based line number, 0 if not found. */
static long edit_ini(const char *path, const char *section, const char *key, const char *repl)
{
    char *txt = tmpdir_slurp(path);
    if (!txt)
        return 0;
    size_t cap = strlen(txt) + 1024;
    char *out = malloc(cap);
    out[0] = '\0';
    long lineno = 0, hit = 0;
    int in_sec = 0;
    char hdr[80];
    snprintf(hdr, sizeof hdr, "[%s]", section);
    for (char *line = strtok(txt, "\n"); line; line = strtok(NULL, "\n")) {
        lineno++;
        if (line[0] == '[')
            in_sec = !strncmp(line, hdr, strlen(hdr));
        if (!hit && in_sec && !strncmp(line, key, strlen(key))) {
            hit = lineno;
            if (repl) {
                strcat(out, repl);
                strcat(out, "\n");
            }
            continue;
        }
        strcat(out, line);
        strcat(out, "\n");
    }
    tmpdir_write(path, out);
    free(out);
    free(txt);
    return hit;
}

static int has(const char *text, const char *needle)
{
    return strstr(text, needle) != NULL;
}

/* A fatal manifest/CSV problem: exit 1, message names file:line, no output. */
static void expect_fatal(tcase *t, const char *what, const char *where, const char *words)
{
    run(t, "");
    CHECK(t->rc == 1, "%s: exit status 1 (got %d)", what, t->rc);
    CHECK(has(t->err_text, where) && has(t->err_text, words),
          "%s: message names '%s' and says '%s': %s", what, where, words, t->err_text);
    CHECK(no_output(t), "%s: no output left behind", what);
}

/* A fatal edit of session.ini: key in [section] replaced by repl (NULL
 * deletes it).  The message names session.ini:N: with N the edited line
 * (at_line 1) or the section header on line 2 (at_line -1), or else the
 * session folder followed by `where`; and it says `words`. */
typedef struct {
    const char *what, *section, *key, *repl;
    int at_line;
    const char *where, *words;
} ini_case;

static const ini_case ini_cases[] = {
    {"missing key", "session", "sample_rate", NULL, -1, NULL,
     "missing key 'sample_rate' in section [session]"},
    /* every record at another rate than the manifest's: nothing sets the
     * record length, and the message says which record was tried and why */
    {"every record at another rate", "session", "sample_rate", "sample_rate = 51200", 0,
     "/records/A1_1.flac: sample rate 25600 Hz", "no readable record at 51200 Hz"},
    {"non-numeric value", "session", "sample_rate", "sample_rate = 25600x", 1, NULL,
     "is not a number"},
    {"typo'd value", "response", "quantity", "quantity = velocty", 1, NULL, "'velocty'"},
    {"value out of range", "session", "repeats", "repeats = 0", 1, NULL, "outside"},
    {"typo'd key", "response", "sensitivity", "sensitivty = 40", 0, "/session.ini:",
     "missing key 'sensitivity' in section [response]"},
    {"line without '='", "session", "specimen", "specimen SYNTH", 1, NULL, "key = value"},
};

static void fatal_cases(void)
{
    synth_params p = small_params(SYNTH_FLAC24);
    tcase t;
    char path[400], where[512];

    for (size_t k = 0; k < sizeof ini_cases / sizeof ini_cases[0]; k++) {
        const ini_case *c = &ini_cases[k];
        make_session(&t, &p);
        snprintf(path, sizeof path, "%s/session.ini", t.dir);
        long ln = edit_ini(path, c->section, c->key, c->repl);
        CHECK(ln > 0, "%s: %s line edited", c->what, c->key);
        if (c->at_line)
            snprintf(where, sizeof where, "%s/session.ini:%ld:", t.dir, c->at_line > 0 ? ln : 2L);
        else
            snprintf(where, sizeof where, "%s%s", t.dir, c->where);
        expect_fatal(&t, c->what, where, c->words);
        tmpdir_remove(t.dir);
    }

    make_session(&t, &p);
    snprintf(path, sizeof path, "%s/session.ini", t.dir);
    remove(path);
    snprintf(where, sizeof where, "%s/session.ini", t.dir);
    expect_fatal(&t, "no manifest", where, "cannot open");
    tmpdir_remove(t.dir);

    make_session(&t, &p);
    snprintf(path, sizeof path, "%s/points.csv", t.dir);
    tmpdir_write(path, "point,part,x_mm,y_mm,z_mm\nA1,leg,1,2,3\nA2,leg,abc,2,3\n");
    snprintf(where, sizeof where, "%s/points.csv:3:", t.dir);
    expect_fatal(&t, "points.csv bad number", where, "x_mm = 'abc'");
    tmpdir_remove(t.dir);

    make_session(&t, &p);
    snprintf(path, sizeof path, "%s/points.csv", t.dir);
    tmpdir_write(path, "point,part,x_mm,y_mm\nA1,leg,1,2\n");
    snprintf(where, sizeof where, "%s/points.csv:1:", t.dir);
    expect_fatal(&t, "points.csv missing column", where, "'z_mm'");
    tmpdir_remove(t.dir);

    make_session(&t, &p);
    snprintf(path, sizeof path, "%s/points.csv", t.dir);
    tmpdir_write(path, "point,part,x_mm,y_mm,z_mm\nA1,leg,1,2,3\nA2,leg,1,2\n");
    snprintf(where, sizeof where, "%s/points.csv:3:", t.dir);
    expect_fatal(&t, "points.csv short row", where, "fields");
    tmpdir_remove(t.dir);

    /* every record of every point bad: nothing sound to write */
    synth_artefact all[12];
    for (int i = 0; i < 12; i++)
        all[i] = (synth_artefact){i / 3, 1 + i % 3, SYNTH_MONO, 0};
    synth_params q = p;
    q.artefact = all;
    q.nartefact = 12;
    make_session(&t, &q);
    snprintf(where, sizeof where, "%s", t.dir);
    expect_fatal(&t, "no good record at all", where, "no readable record");

    tmpdir_remove(t.dir);

    /* readable records, every one rejected: fatal too */
    for (int i = 0; i < 12; i++)
        all[i].kind = SYNTH_NAN;
    q.format = SYNTH_WAV_FLOAT;
    make_session(&t, &q);
    snprintf(where, sizeof where, "%s", t.dir);
    expect_fatal(&t, "no point with a good repeat", where, "no point has a good repeat");
    tmpdir_remove(t.dir);
}

/* A record problem: default run drops it with a note naming the record;
 * --strict fails naming it and leaves nothing. */
static void record_case(const char *what, synth_format fmt, synth_artefact_kind kind,
                        const char *words, const char *reason)
{
    synth_params p = small_params(fmt);
    synth_artefact a = {1, 2, kind, 0};
    p.artefact = &a;
    p.nartefact = 1;
    tcase t;
    if (make_session(&t, &p)) {
        CHECK(0, "%s: session written", what);
        return;
    }
    char rec[512], json[400];
    snprintf(rec, sizeof rec, "ema: %s/records/A2_2.%s: ", t.dir,
             fmt == SYNTH_FLAC24 ? "flac" : "wav");
    run(&t, "");
    CHECK(t.rc == 0, "%s: the run goes on (exit %d)", what, t.rc);
    CHECK(has(t.err_text, rec) && has(t.err_text, words),
          "%s: note names the record and says '%s': %s", what, words, t.err_text);
    snprintf(json, sizeof json, "%s/acquire.json", t.out);
    char *js = tmpdir_slurp(json);
    char want[64];
    snprintf(want, sizeof want, "\"reason\": \"%s\"", reason);
    CHECK(js && has(js, want), "%s: acquire.json records reason %s", what, reason);
    free(js);
    snprintf(t.out, sizeof t.out, "%s/out_strict", t.dir);
    run(&t, "--strict");
    CHECK(t.rc == 1 && has(t.err_text, rec + 5) && has(t.err_text, words),
          "%s --strict: fails naming the record: %s", what, t.err_text);
    CHECK(no_output(&t), "%s --strict: no output left behind", what);
    tmpdir_remove(t.dir);
}

static void record_cases(void)
{
    record_case("missing record", SYNTH_FLAC24, SYNTH_MISSING, "record missing", "missing");
    record_case("wrong sample rate", SYNTH_FLAC24, SYNTH_WRONG_RATE, "sample rate 51200 Hz",
                "wrong-rate");
    record_case("mono record", SYNTH_FLAC24, SYNTH_MONO, "1 channel(s)", "too-few-channels");
    record_case("short record", SYNTH_FLAC24, SYNTH_SHORT, "8192 frames", "short");
    record_case("NaN samples", SYNTH_WAV_FLOAT, SYNTH_NAN, "NaN sample(s) in channel 2",
                "nan");
    record_case("Inf samples", SYNTH_WAV_FLOAT, SYNTH_INF, "infinite sample(s) in channel 2",
                "inf");
    record_case("clipped response", SYNTH_FLAC24, SYNTH_CLIP, "clipped", "clipped");
    record_case("LDV dropout", SYNTH_FLAC24, SYNTH_DROPOUT, "LDV dropout", "dropout");
}

static void file_cases(void)
{
    synth_params p = small_params(SYNTH_FLAC24);
    tcase t;
    char path[400], rec[512];

    /* unreadable: not a sound file */
    make_session(&t, &p);
    snprintf(path, sizeof path, "%s/records/A2_2.flac", t.dir);
    tmpdir_write(path, "this is not a FLAC file\n");
    run(&t, "");
    snprintf(rec, sizeof rec, "ema: %s: unreadable record", path);
    CHECK(t.rc == 0 && has(t.err_text, rec), "unreadable record noted: %s", t.err_text);
    snprintf(t.out, sizeof t.out, "%s/out_strict", t.dir);
    run(&t, "--strict");
    CHECK(t.rc == 1 && has(t.err_text, path) && no_output(&t),
          "unreadable record --strict: fails naming it, no output");
    tmpdir_remove(t.dir);

    /* truncated: the header promises more frames than the file holds */
    make_session(&t, &p);
    snprintf(path, sizeof path, "%s/records/A2_2.flac", t.dir);
    if (truncate(path, 20000) != 0)
        CHECK(0, "truncate %s", path);
    run(&t, "");
    snprintf(rec, sizeof rec, "ema: %s: unreadable record: read ", path);
    CHECK(t.rc == 0 && has(t.err_text, rec), "truncated record noted: %s", t.err_text);
    snprintf(t.out, sizeof t.out, "%s/out_strict", t.dir);
    run(&t, "--strict");
    CHECK(t.rc == 1 && has(t.err_text, path) && no_output(&t),
          "truncated record --strict: fails naming it, no output");
    tmpdir_remove(t.dir);

    /* a record for a point that points.csv lacks */
    make_session(&t, &p);
    char src[400], *data;
    snprintf(src, sizeof src, "%s/records/A1_1.flac", t.dir);
    snprintf(path, sizeof path, "%s/records/Z9_1.flac", t.dir);
    data = NULL;
    {
        FILE *in = fopen(src, "rb"), *out = fopen(path, "wb");
        char buf[65536];
        size_t n;
        while (in && out && (n = fread(buf, 1, sizeof buf, in)) > 0)
            fwrite(buf, 1, n, out);
        if (in)
            fclose(in);
        if (out)
            fclose(out);
    }
    free(data);
    run(&t, "");
    snprintf(rec, sizeof rec, "ema: %s: record for point 'Z9', which points.csv lacks", path);
    CHECK(t.rc == 0 && has(t.err_text, rec), "extra point noted: %s", t.err_text);
    snprintf(t.out, sizeof t.out, "%s/out_strict", t.dir);
    run(&t, "--strict");
    CHECK(t.rc == 1 && has(t.err_text, path) && no_output(&t),
          "extra point --strict: fails naming the record, no output");
    tmpdir_remove(t.dir);

    /* a points.csv point without any record: excluded, the run goes on */
    synth_artefact miss[3] = {{2, 1, SYNTH_MISSING, 0}, {2, 2, SYNTH_MISSING, 0},
                              {2, 3, SYNTH_MISSING, 0}};
    synth_params q = p;
    q.artefact = miss;
    q.nartefact = 3;
    make_session(&t, &q);
    run(&t, "");
    snprintf(rec, sizeof rec, "ema: %s/points.csv:4: point 'A3' has no records", t.dir);
    CHECK(t.rc == 0 && has(t.err_text, rec), "point without records noted with its line: %s",
          t.err_text);
    snprintf(path, sizeof path, "%s/acquire.json", t.out);
    char *js = tmpdir_slurp(path);
    CHECK(js && has(js, "\"excluded_points\"") && has(js, "\"name\": \"A3\""),
          "acquire.json lists A3 as excluded");
    free(js);
    snprintf(path, sizeof path, "%s/frf.uff", t.out);
    js = tmpdir_slurp(path);
    CHECK(js && !has(js, "\nA3 ") && has(js, "\nA4 "), "frf.uff leaves A3 out, keeps A4");
    free(js);
    snprintf(t.out, sizeof t.out, "%s/out_strict", t.dir);
    run(&t, "--strict");
    CHECK(t.rc == 1 && has(t.err_text, "points.csv:4:") && no_output(&t),
          "point without records --strict: fails with points.csv:4, no output");
    tmpdir_remove(t.dir);

    /* unknown manifest keys are kept */
    make_session(&t, &p);
    snprintf(path, sizeof path, "%s/session.ini", t.dir);
    edit_ini(path, "session", "species", "species = synthetic\noperator = J. Doe");
    run(&t, "");
    snprintf(path, sizeof path, "%s/acquire.json", t.out);
    js = tmpdir_slurp(path);
    CHECK(t.rc == 0 && js && has(js, "\"key\": \"operator\"") && has(js, "\"J. Doe\""),
          "unknown key 'operator' kept in acquire.json");
    free(js);
    tmpdir_remove(t.dir);

    /* an output folder that cannot be made: fails, names it */
    make_session(&t, &p);
    snprintf(path, sizeof path, "%s/blocker", t.dir);
    tmpdir_write(path, "a file where the output folder should go\n");
    snprintf(t.out, sizeof t.out, "%s/blocker/out", t.dir);
    run(&t, "");
    CHECK(t.rc == 1 && has(t.err_text, "blocker"), "unwritable output folder: %s", t.err_text);
    tmpdir_remove(t.dir);

    /* usage */
    make_session(&t, &p);
    char cmd[600];
    snprintf(cmd, sizeof cmd, "'%s' acquire '%s' >/dev/null 2>&1", ema_bin, t.dir);
    int st = system(cmd);
    CHECK(WIFEXITED(st) && WEXITSTATUS(st) == 2, "no -o: usage error, exit 2");
    snprintf(cmd, sizeof cmd, "'%s' acquire '%s' -o '%s/o' --band-hi 500 >/dev/null 2>&1",
             ema_bin, t.dir, t.dir);
    st = system(cmd);
    CHECK(WIFEXITED(st) && WEXITSTATUS(st) == 2, "--band-hi 500: usage error, exit 2");
    snprintf(cmd, sizeof cmd, "'%s' acquire '%s' -o '%s/o' --band-hi 20000 2>&1 | grep -q 'band top'",
             ema_bin, t.dir, t.dir);
    st = system(cmd);
    CHECK(WIFEXITED(st) && WEXITSTATUS(st) == 0, "--band-hi above half the rate refused");
    snprintf(cmd, sizeof cmd, "'%s' acquire --help >/dev/null 2>&1", ema_bin);
    st = system(cmd);
    CHECK(WIFEXITED(st) && WEXITSTATUS(st) == 0, "--help: exit 0");
    tmpdir_remove(t.dir);
}

int main(void)
{
    th_seed("test_acq_bad", 0);
    ema_bin = th_ema_bin();
    FILE *fp = fopen(ema_bin, "rb");
    CHECK(fp != NULL, "ema binary at %s (set EMA_BIN)", ema_bin);
    if (!fp)
        return th_done();
    fclose(fp);
    fatal_cases();
    record_cases();
    file_cases();
    return th_done();
}
