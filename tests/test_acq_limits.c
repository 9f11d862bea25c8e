/* test_acq_limits.c - sizes the session reader takes from files are
 * range-checked before they become int counts: a points.csv with more
 * than ACQ_MAX_POINTS rows is refused naming the file and the line, and a
 * record longer than ACQ_MAX_FRAMES cannot set the record length (it is
 * named as the first unusable record, with its frame count).  The files
 * are built inside the test. */
#include <sndfile.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "acq_session.h"
#include "harness.h"
#include "lib/tmpdir.h"

static const char *manifest = "[session]\n"
                              "specimen = L-1\n"
                              "sample_rate = 1000\n"
                              "repeats = 1\n"
                              "records = rec/{point}-r{repeat}.flac\n"
                              "points = geo.csv\n"
                              "[reference]\n"
                              "channel = 1\n"
                              "quantity = acceleration\n"
                              "sensitivity = 1\n"
                              "full_scale = 1\n"
                              "[response]\n"
                              "channel = 2\n"
                              "quantity = velocity\n"
                              "sensitivity = 1\n"
                              "full_scale = 1\n";

static int write_text(const char *dir, const char *name, const char *text)
{
    char path[1200];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    return tmpdir_write(path, text);
}

/* points.csv with n measured rows P0..P(n-1). */
static int write_points(const char *dir, int n)
{
    char path[1200];
    snprintf(path, sizeof path, "%s/geo.csv", dir);
    FILE *fp = fopen(path, "w");
    if (!fp)
        return -1;
    fputs("point,part,x_mm,y_mm,z_mm\n", fp);
    /* coordinates kept inside the reader's +-1000 mm */
    for (int i = 0; i < n; i++)
        fprintf(fp, "P%d,leg,%d,0,0\n", i, i % 1000);
    return fclose(fp);
}

/* A two-channel FLAC record of n silent frames (FLAC stores the frame
 * count in its header and silence in a few bytes, so a record past the
 * limit stays small on disk). */
static int write_silent_flac(const char *path, long n)
{
    SF_INFO info = {.samplerate = 1000, .channels = 2, .format = SF_FORMAT_FLAC | SF_FORMAT_PCM_16};
    SNDFILE *f = sf_open(path, SFM_WRITE, &info);
    if (!f)
        return -1;
    static short zero[2 * 65536];
    for (long done = 0; done < n;) {
        long k = n - done < 65536 ? n - done : 65536;
        if (sf_writef_short(f, zero, k) != k) {
            sf_close(f);
            return -1;
        }
        done += k;
    }
    return sf_close(f);
}

static void too_many_points(const char *dir)
{
    CHECK(write_text(dir, "session.ini", manifest) == 0 && write_points(dir, ACQ_MAX_POINTS + 1) == 0,
          "a points.csv of %d rows written", ACQ_MAX_POINTS + 1);
    acq_session *s = NULL;
    ema_error err = {0};
    ema_status st = acq_session_open(dir, &s, &err);
    char line[32];
    snprintf(line, sizeof line, "%d", ACQ_MAX_POINTS + 2); /* the header is line 1 */
    CHECK(st == EMA_ERANGE && !s && strstr(err.file, "geo.csv") && err.line == ACQ_MAX_POINTS + 2,
          "%d points are refused at line %s of geo.csv (%s:%ld: %s)", ACQ_MAX_POINTS + 1, line,
          err.file, err.line, err.message);
    acq_session_free(s);
}

static void too_long_a_record(const char *dir)
{
    char path[1200];
    snprintf(path, sizeof path, "%s/rec", dir);
    mkdir(path, 0755);
    snprintf(path, sizeof path, "%s/rec/P0-r1.flac", dir);
    CHECK(write_text(dir, "session.ini", manifest) == 0 && write_points(dir, 1) == 0 &&
              write_silent_flac(path, (long)ACQ_MAX_FRAMES + 1) == 0,
          "a record of %ld frames written", (long)ACQ_MAX_FRAMES + 1);
    acq_session *s = NULL;
    ema_error err = {0};
    ema_status st = acq_session_open(dir, &s, &err);
    CHECK(st == EMA_OK, "the session opens (%s)", err.message);
    if (!s)
        return;
    const char *why = NULL, *bad = acq_session_first_unusable(s, &why);
    char want[64];
    snprintf(want, sizeof want, "%ld frames, more than %d", (long)ACQ_MAX_FRAMES + 1,
             ACQ_MAX_FRAMES);
    CHECK(acq_session_nframes(s) == 0 && bad && strstr(bad, "P0-r1.flac") && why &&
              strstr(why, want),
          "the record cannot set the record length: %s: %s", bad ? bad : "(none)",
          why ? why : "");
    acq_session_free(s);
}

int main(void)
{
    th_seed("test_acq_limits", 0);
    char dir[256], a[300], b[300];
    if (tmpdir_make("ema_acq_limits", dir, sizeof dir) != 0) {
        CHECK(0, "scratch folder");
        return th_done();
    }
    snprintf(a, sizeof a, "%s/points", dir);
    snprintf(b, sizeof b, "%s/frames", dir);
    mkdir(a, 0755);
    mkdir(b, 0755);
    too_many_points(a);
    too_long_a_record(b);
    CHECK(tmpdir_remove(dir) == 0, "clean up");
    return th_done();
}
