/* test_acq_session.c - the session reader: manifest and CSV quirks,
 * record matching, calibration and the clipping rule, on files built
 * inside the test. */
#include <math.h>
#include <sndfile.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "acq_session.h"
#include "harness.h"
#include "lib/tmpdir.h"

static const char *manifest =
    "; test manifest\r\n"
    "[session]\r\n"
    "specimen = T-1          ; inline comment\r\n"
    "sample_rate = 1000\r\n"
    "repeats = 2\r\n"
    "records = rec/{point}-r{repeat}.wav\r\n"
    "points = geo.csv\r\n"
    "operator = someone\r\n"
    "\r\n"
    "[reference]\r\n"
    "channel = 2\r\n"
    "quantity = acceleration\r\n"
    "sensitivity = 0.5\r\n"
    "full_scale = 2\r\n"
    "[response]\r\n"
    "channel = 1\r\n"
    "quantity = displacement\r\n"
    "sensitivity = 4\r\n"
    "full_scale = 10\r\n"
    "delay_us = 12.5\r\n"
    "[lab]\r\n"
    "room = 3\r\n";

/* Two channels, n frames, values from f(ch, i), doubles (lossless). */
static void write_wav(const char *path, int nch, int rate, int n, double (*f)(int, int))
{
    SF_INFO info;
    memset(&info, 0, sizeof info);
    info.samplerate = rate;
    info.channels = nch;
    info.format = SF_FORMAT_WAV | SF_FORMAT_DOUBLE;
    SNDFILE *s = sf_open(path, SFM_WRITE, &info);
    double *buf = malloc(sizeof(double) * (size_t)(n * nch));
    for (int i = 0; i < n; i++)
        for (int c = 0; c < nch; c++)
            buf[i * nch + c] = f(c, i);
    sf_writef_double(s, buf, n);
    sf_close(s);
    free(buf);
}

static double ramp(int ch, int i)
{
    /* the reference (channel 2) carries a one-frame pulse, as a shaker
       record does: without it the record is rejected as having no pulse */
    if (ch == 1 && i == 20)
        return 0.1;
    return ch == 0 ? 0.001 * sin(0.01 * i) : -0.002 * cos(0.02 * i);
}

/* the trigger fired, the shaker did not: noise-like reference */
static double no_pulse_sig(int ch, int i)
{
    return ch == 1 ? 0.001 * sin(1.7 * i) * cos(0.37 * i * i) : ramp(ch, i);
}

/* the LDV channel stuck at one value: a point that never moves */
static double flat_sig(int ch, int i)
{
    return ch == 0 ? 0.25 : ramp(ch, i);
}

static int clip_frames;
static double clip_sig(int ch, int i)
{
    /* response (channel 1) sits at full scale for clip_frames frames */
    if (ch == 0 && i >= 100 && i < 100 + clip_frames)
        return 1.0;
    return ramp(ch, i);
}

static void build(const char *dir, const char *csv)
{
    char p[512];
    snprintf(p, sizeof p, "%s/session.ini", dir);
    tmpdir_write(p, manifest);
    snprintf(p, sizeof p, "%s/geo.csv", dir);
    tmpdir_write(p, csv);
    snprintf(p, sizeof p, "%s/rec", dir);
    mkdir(p, 0777);
}

static const char *csv_quirky =
    "# geometry, columns reordered, one extra\r\n"
    "z_mm, point ,x_mm,\"part\",y_mm,note\r\n"
    "\r\n"
    "0,P1,1.5,leg,-2,\"first, with comma\"\r\n"
    "0.5,\"P2\",3,abdomen,4,\r\n"
    "0,C0,9,claw,9,claw rows have no records\r\n";

static void test_parse(void)
{
    char dir[256], p[512];
    tmpdir_make("test_acq_session", dir, sizeof dir);
    build(dir, csv_quirky);
    for (int pt = 1; pt <= 2; pt++)
        for (int r = 1; r <= 2; r++) {
            snprintf(p, sizeof p, "%s/rec/P%d-r%d.wav", dir, pt, r);
            write_wav(p, 2, 1000, 512, ramp);
        }
    /* strays: a claw record, an out-of-range repeat, an unknown point, a non-match */
    snprintf(p, sizeof p, "%s/rec/C0-r1.wav", dir);
    write_wav(p, 2, 1000, 512, ramp);
    snprintf(p, sizeof p, "%s/rec/P1-r3.wav", dir);
    write_wav(p, 2, 1000, 512, ramp);
    snprintf(p, sizeof p, "%s/rec/Q7-r1.wav", dir);
    write_wav(p, 2, 1000, 512, ramp);
    snprintf(p, sizeof p, "%s/rec/notes.txt", dir);
    tmpdir_write(p, "not a record\n");

    acq_session *s = NULL;
    ema_error err;
    ema_status st = acq_session_open(dir, &s, &err);
    char buf[2200];
    CHECK(st == EMA_OK, "quirky session opens (CRLF, inline comments, quotes, reordered "
                        "columns): %s",
          st ? ema_error_format(&err, buf, sizeof buf) : "ok");
    if (st) {
        tmpdir_remove(dir);
        return;
    }
    const acq_manifest *m = acq_session_manifest(s);
    CHECK(!strcmp(m->specimen, "T-1") && m->sample_rate_hz == 1000 && m->repeats == 2,
          "session keys");
    CHECK(m->reference.channel == 2 && m->response.channel == 1 &&
              m->response.quantity == ACQ_DISPLACEMENT && fabs(m->response.delay_s - 12.5e-6) < 1e-18,
          "channel keys, quantity, delay in seconds");
    CHECK(m->mass_kg == -1 && m->species[0] == '\0', "optional keys absent");
    CHECK(acq_session_nextra(s) == 2 && !strcmp(acq_session_extra(s, 0)->key, "operator") &&
              acq_session_extra(s, 0)->line == 8 && !strcmp(acq_session_extra(s, 1)->section, "lab") &&
              acq_session_extra(s, 1)->line == 22,
          "unknown keys kept with section and line");
    CHECK(acq_session_npoint(s) == 3 && acq_session_nmeasured(s) == 2, "3 rows, 2 measured");
    const acq_point *p1 = acq_session_point(s, 0), *p2 = acq_session_point(s, 1),
                    *c0 = acq_session_point(s, 2);
    CHECK(!strcmp(p1->name, "P1") && p1->row == 1 && p1->line == 4 &&
              fabs(p1->xyz_m[0] - 1.5e-3) < 1e-18 && fabs(p1->xyz_m[1] + 2e-3) < 1e-18,
          "P1: row 1, line 4, mm -> m");
    CHECK(!strcmp(p2->part, "abdomen") && p2->row == 2 && fabs(p2->xyz_m[2] - 0.5e-3) < 1e-18,
          "P2 quoted name, z");
    CHECK(!c0->measured && c0->row == 0, "claw row is geometry only");
    CHECK(acq_session_nframes(s) == 512, "record length from the records");
    size_t nn = acq_session_nnote(s);
    int claw = 0, range = 0, unknown = 0, other = 0;
    for (size_t i = 0; i < nn; i++) {
        const char *msg = acq_session_note(s, i)->message, *f = acq_session_note(s, i)->file;
        if (strstr(f, "C0-r1.wav") && strstr(msg, "claw row"))
            claw++;
        else if (strstr(f, "P1-r3.wav") && strstr(msg, "outside 1..2"))
            range++;
        else if (strstr(f, "Q7-r1.wav") && strstr(msg, "'Q7', which geo.csv lacks"))
            unknown++;
        else
            other++;
    }
    CHECK(claw == 1 && range == 1 && unknown == 1 && other == 0,
          "strays noted: claw record, repeat out of range, unknown point; non-matching file "
          "ignored");

    /* calibration: physical = sample * full_scale / sensitivity */
    double ref[512], resp[512];
    acq_issue is;
    st = acq_record_read(s, 0, 1, ref, resp, &is, &err);
    double e = 0;
    for (int i = 0; i < 512; i++) {
        e = fmax(e, fabs(ref[i] - ramp(1, i) * 2 / 0.5));
        e = fmax(e, fabs(resp[i] - ramp(0, i) * 10 / 4));
    }
    CHECK(st == EMA_OK && is.reason == ACQ_OK && e < 1e-15,
          "calibrated: reference x 4 (m/s^2), response x 2.5 (m), channels as named");

    /* the clipping rule: 2 frames at full scale pass, 3 clip */
    snprintf(p, sizeof p, "%s/rec/P2-r1.wav", dir);
    clip_frames = 2;
    write_wav(p, 2, 1000, 512, clip_sig);
    acq_record_read(s, 1, 1, ref, resp, &is, &err);
    CHECK(is.reason == ACQ_OK, "two frames at full scale are not clipping");
    clip_frames = 3;
    write_wav(p, 2, 1000, 512, clip_sig);
    acq_record_read(s, 1, 1, ref, resp, &is, &err);
    CHECK(is.reason == ACQ_CLIPPED && is.statistic == 3 && strstr(is.message, "channel 1"),
          "three frames at full scale clip: %s", is.message);
    clip_frames = 40;
    write_wav(p, 2, 1000, 512, clip_sig);
    acq_record_read(s, 1, 1, ref, resp, &is, &err);
    CHECK(is.reason == ACQ_CLIPPED && is.statistic == 40 && strstr(is.message, "frame 100"),
          "a 40-frame run: 40 clipped samples from frame 100");
    write_wav(p, 2, 1000, 600, ramp);
    acq_record_read(s, 1, 1, ref, resp, &is, &err);
    CHECK(is.reason == ACQ_LONG, "a longer record is flagged, not cut: %s", is.message);
    write_wav(p, 2, 1000, 512, no_pulse_sig);
    acq_record_read(s, 1, 1, ref, resp, &is, &err);
    CHECK(is.reason == ACQ_NO_PULSE && strstr(is.message, "no pulse"),
          "a reference without a pulse is rejected: %s", is.message);
    write_wav(p, 2, 1000, 512, flat_sig);
    acq_record_read(s, 1, 1, ref, resp, &is, &err);
    CHECK(is.reason == ACQ_FLAT && strstr(is.message, "never moves") &&
              strstr(is.message, "response"),
          "a response channel that never moves is rejected: %s", is.message);
    acq_session_free(s);
    tmpdir_remove(dir);
}

static void expect_open_error(const char *what, const char *csv, const char *ini_edit_from,
                              const char *ini_edit_to, long line, const char *words)
{
    char dir[256], p[512];
    tmpdir_make("test_acq_session", dir, sizeof dir);
    build(dir, csv);
    if (ini_edit_from) {
        char text[4096];
        const char *at = strstr(manifest, ini_edit_from);
        snprintf(text, sizeof text, "%.*s%s%s", (int)(at - manifest), manifest, ini_edit_to,
                 at + strlen(ini_edit_from));
        snprintf(p, sizeof p, "%s/session.ini", dir);
        tmpdir_write(p, text);
    }
    acq_session *s = NULL;
    ema_error err;
    ema_status st = acq_session_open(dir, &s, &err);
    CHECK(st != EMA_OK && s == NULL && err.line == line && strstr(err.message, words),
          "%s: line %ld, '%s' (got %ld: %s)", what, line, words, err.line, err.message);
    acq_session_free(s);
    tmpdir_remove(dir);
}

static void test_errors(void)
{
    const char *csv = "point,part,x_mm,y_mm,z_mm\nP1,leg,0,0,0\nP2,leg,1,1,1\n";
    expect_open_error("duplicate point", "point,part,x_mm,y_mm,z_mm\nP1,leg,0,0,0\nP1,leg,1,1,1\n",
                      NULL, NULL, 3, "already on line 2");
    expect_open_error("duplicate key", csv, "repeats = 2", "repeats = 2\r\nrepeats = 3", 6,
                      "given twice (first on line 5)");
    expect_open_error("reference not an accelerometer", csv, "quantity = acceleration",
                      "quantity = velocity", 12, "must be acceleration");
    expect_open_error("pattern without {repeat}", csv, "rec/{point}-r{repeat}.wav",
                      "rec/{point}.wav", 6, "{repeat}");
    expect_open_error("placeholder in a folder", csv, "rec/{point}-r{repeat}.wav",
                      "{point}/r{repeat}.wav", 6, "file name");
    expect_open_error("same channel twice", csv, "channel = 1", "channel = 2", 16,
                      "is the reference channel");
    expect_open_error("whole number expected", csv, "repeats = 2", "repeats = 2.5", 5,
                      "not a whole number");
    expect_open_error("no measured points", "point,part,x_mm,y_mm,z_mm\nA0,claw,0,0,0\n", NULL,
                      NULL, 0, "no measured points");
    expect_open_error("empty points file", "", NULL, NULL, 0, "empty file");
    expect_open_error("missing records folder", csv, "rec/{point}", "gone/{point}", 0,
                      "cannot list the records folder");
}

/* Mutated manifests and CSVs (bytes flipped, lines cut, garbage appended):
 * the reader must never crash, and every failure names a file. */
static void test_mutations(uint64_t *rng)
{
    char dir[256], p[512];
    tmpdir_make("test_acq_mut", dir, sizeof dir);
    build(dir, csv_quirky);
    for (int pt = 1; pt <= 2; pt++)
        for (int r = 1; r <= 2; r++) {
            snprintf(p, sizeof p, "%s/rec/P%d-r%d.wav", dir, pt, r);
            write_wav(p, 2, 1000, 512, ramp);
        }
    int named = 1, opened = 0, failed = 0;
    for (int trial = 0; trial < 400; trial++) {
        int which = trial % 2;
        const char *src = which ? csv_quirky : manifest;
        size_t n = strlen(src);
        char text[4096];
        memcpy(text, src, n + 1);
        int edits = 1 + (int)(th_rand_u64(rng) % 4);
        for (int e = 0; e < edits; e++) {
            size_t at = th_rand_u64(rng) % n;
            switch (th_rand_u64(rng) % 4) {
            case 0: /* flip a byte to anything, NUL and high bytes included */
                text[at] = (char)(th_rand_u64(rng) & 0xff);
                break;
            case 1: /* cut the file */
                text[at] = '\0';
                break;
            case 2: /* a separator where it does not belong */
                text[at] = "=,[]\";\n"[th_rand_u64(rng) % 7];
                break;
            default: /* a very long line */
                if (n + 600 < sizeof text) {
                    memmove(text + at + 500, text + at, n - at + 1);
                    memset(text + at, 'x', 500);
                    n += 500;
                }
                break;
            }
            n = strlen(text);
            if (!n)
                break;
        }
        snprintf(p, sizeof p, "%s/%s", dir, which ? "geo.csv" : "session.ini");
        tmpdir_write(p, text);
        acq_session *s = NULL;
        ema_error err;
        ema_error_clear(&err);
        if (acq_session_open(dir, &s, &err) == EMA_OK) {
            opened++;
            acq_session_free(s);
        } else {
            failed++;
            named &= err.file[0] != '\0' && err.message[0] != '\0';
        }
        /* restore both files for the next trial */
        snprintf(p, sizeof p, "%s/session.ini", dir);
        tmpdir_write(p, manifest);
        snprintf(p, sizeof p, "%s/geo.csv", dir);
        tmpdir_write(p, csv_quirky);
    }
    CHECK(named, "400 mutated inputs: no crash, every failure names a file (%d opened, %d "
                 "refused)",
          opened, failed);
    CHECK(failed > 100, "most mutations are refused (%d)", failed);
    tmpdir_remove(dir);
}

int main(void)
{
    uint64_t rng = th_seed("test_acq_session", 42);
    test_parse();
    test_errors();
    test_mutations(&rng);
    return th_done();
}
