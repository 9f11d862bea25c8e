/* test_acq_file.c - acquire.json through acq_file_read / acq_file_json:
 * write -> read -> write is byte-identical for GP-001 and for a synthetic
 * session with a dropout, a moved repeat, a point without records
 * (excluded), a stray record and an unknown manifest key; what is read matches what was
 * planted; a file whose summary disagrees with its points, or that lacks
 * a key, is refused naming the file and the key. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "acq_file.h"
#include "harness.h"
#include "lib/tmpdir.h"

/* acquire.json of out read, written again as again.json; 1 when the bytes
 * agree.  *f: what was read (NULL when refused). */
static int round_trip(const char *out, acq_file **f)
{
    char path[1200], again[1200];
    ema_error err;
    snprintf(path, sizeof path, "%s/acquire.json", out);
    snprintf(again, sizeof again, "%s/again.json", out);
    *f = NULL;
    ema_status st = acq_file_read(path, f, &err);
    CHECK(st == EMA_OK, "%s read back (%s)", path, st ? err.message : "ok");
    if (st)
        return 0;
    ema_json_guard g = {0};
    json_t *root = acq_file_json(*f, &g);
    st = ema_json_write(root, &g, again, &err);
    json_decref(root);
    char *a = tmpdir_slurp(path), *b = st ? NULL : tmpdir_slurp(again);
    int same = a && b && !strcmp(a, b);
    free(a), free(b);
    return same;
}

static int run_acquire(const char *session, const char *out)
{
    char cmd[2400], errpath[1300], err[2048];
    snprintf(cmd, sizeof cmd, "'%s' acquire '%s' -o '%s' --quiet", th_ema_bin(), session, out);
    snprintf(errpath, sizeof errpath, "%s.stderr", out);
    return tmpdir_run(cmd, errpath, err, sizeof err);
}

/* A session of `ema synth` (it plants a moved repeat and an LDV dropout)
 * with more faults: no records for point C3 (excluded), a stray record
 * and a manifest key the reader does not know. */
static int faulty_session(const char *dir)
{
    char cmd[2400], errpath[700], err[2048];
    snprintf(cmd, sizeof cmd,
             "('%s' synth --cause none --seed 7 -o '%s' && cd '%s' && rm records/C3_* && "
             "cp records/A1_1.flac records/Z9_1.flac && printf '[lab]\\nroom = 3\\n' >> "
             "session.ini)",
             th_ema_bin(), dir, dir);
    snprintf(errpath, sizeof errpath, "%s.stderr", dir);
    return tmpdir_run(cmd, errpath, err, sizeof err);
}

/* acquire.json of out edited by f, then read: the status and message. */
static ema_status read_edited(const char *out, void (*f)(json_t *), char *msg, size_t n)
{
    char path[1200], bad[1200];
    snprintf(path, sizeof path, "%s/acquire.json", out);
    snprintf(bad, sizeof bad, "%s/bad.json", out);
    json_t *j = json_load_file(path, 0, NULL);
    if (!j)
        return EMA_EIO;
    f(j);
    json_dump_file(j, bad, JSON_INDENT(2) | JSON_PRESERVE_ORDER);
    json_decref(j);
    acq_file *r = NULL;
    ema_error err;
    ema_status st = acq_file_read(bad, &r, &err);
    snprintf(msg, n, "%s", st ? err.message : "");
    acq_file_free(r);
    return st;
}

static void one_more_accepted(json_t *j)
{
    json_t *s = json_object_get(j, "summary");
    json_object_set_new(
        s, "repeats_accepted",
        json_integer(json_integer_value(json_object_get(s, "repeats_accepted")) + 1));
}

static void no_frames(json_t *j)
{
    json_object_del(j, "frames");
}

static void faulty_checks(const char *dir)
{
    char session[600], out[600];
    snprintf(session, sizeof session, "%s/faulty", dir);
    snprintf(out, sizeof out, "%s/faulty_out", dir);
    CHECK(faulty_session(session) == 0, "synthetic session with a point without records, a "
                                        "stray record and an unknown key written");
    CHECK(run_acquire(session, out) == 0, "ema acquire on it");
    acq_file *f;
    CHECK(round_trip(out, &f), "faulty session: write -> read -> write is byte-identical");
    if (f) {
        const acq_file_point *c3 = NULL;
        for (int i = 0; i < f->npoint; i++)
            if (!strcmp(f->point[i].name, "C3"))
                c3 = &f->point[i];
        CHECK(f->npoint == 50 && f->points_excluded == 1 && c3 && c3->excluded &&
                  f->rejected_by_reason[ACQ_MISSING] == 3 &&
                  f->rejected_by_reason[ACQ_DROPOUT] >= 1 && f->rejected_by_reason[ACQ_MOVED] >= 1,
              "read: 50 points, C3 excluded (3 records missing), the dropout and the moved "
              "repeat (%d points, %d excluded, %d missing, %d dropout, %d moved)",
              f->npoint, f->points_excluded, f->rejected_by_reason[ACQ_MISSING],
              f->rejected_by_reason[ACQ_DROPOUT], f->rejected_by_reason[ACQ_MOVED]);
        int stray = 0;
        for (int i = 0; i < f->nnote; i++)
            stray |= strstr(f->note[i].file, "Z9_1.flac") != NULL;
        CHECK(stray && f->nextra == 1 && !strcmp(f->extra[0].key, "room") &&
                  !strcmp(f->extra[0].value, "3"),
              "read: the stray record's note and the unknown key room = 3 (%d notes, %d keys)",
              f->nnote, f->nextra);
    }
    acq_file_free(f);
    char msg[EMA_ERROR_TEXT_MAX];
    ema_status st = read_edited(out, one_more_accepted, msg, sizeof msg);
    CHECK(st != EMA_OK && strstr(msg, "accepted"),
          "a summary that disagrees with the points is refused (%s)", msg);
    st = read_edited(out, no_frames, msg, sizeof msg);
    CHECK(st == EMA_EMISSING && strstr(msg, "frames"), "a missing key is refused, named (%s)", msg);
    /* the stages that read acquire.json refuse that file too, naming it and the key, and
       write nothing */
    static const char *const stage[2][2] = {{"identify", "modes.json"}, {"report", "report.html"}};
    /* the command runs in the output folder: the program by its absolute
     * path (make check gives EMA_BIN relative to the tree) */
    char *ema = realpath(th_ema_bin(), NULL);
    CHECK(ema != NULL, "the ema program %s exists", th_ema_bin());
    for (int k = 0; k < 2 && ema; k++) {
        char cmd[2400], errpath[700], text[2048], left[700];
        snprintf(cmd, sizeof cmd,
                 "cd '%s' && cp bad.json acquire.json && rm -f %s && '%s' %s . "
                 "--quiet",
                 out, stage[k][1], ema, stage[k][0]);
        snprintf(errpath, sizeof errpath, "%s.stderr", out);
        int rc = tmpdir_run(cmd, errpath, text, sizeof text);
        snprintf(left, sizeof left, "%s/%s", out, stage[k][1]);
        CHECK(rc == 1 && strstr(text, "acquire.json") && strstr(text, "frames") &&
                  access(left, F_OK) != 0,
              "ema %s refuses it naming acquire.json and frames, writes no %s (exit %d: %s)",
              stage[k][0], stage[k][1], rc, text);
    }
    free(ema);
}

int main(void)
{
    th_seed("test_acq_file", 0);
    char dir[256], out[400];
    if (tmpdir_make("ema_acq_file", dir, sizeof dir) != 0) {
        CHECK(0, "scratch folder");
        return th_done();
    }
    snprintf(out, sizeof out, "%s/gp001", dir);
    CHECK(run_acquire("sample_data/GP-001", out) == 0, "ema acquire sample_data/GP-001");
    acq_file *f;
    CHECK(round_trip(out, &f), "GP-001: write -> read -> write is byte-identical");
    CHECK(f && f->npoint == 50 && f->frames == 32768 && !strcmp(f->specimen, "GP-001"),
          "GP-001 read: 50 points of 32768 frames");
    acq_file_free(f);
    faulty_checks(dir);
    CHECK(tmpdir_remove(dir) == 0, "clean up");
    return th_done();
}
