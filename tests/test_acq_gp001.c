/* test_acq_gp001.c - acquisition end to end on the sample session GP-001
 * (sample_data/GP-001, or EMA_GP001): what it rejects and why, the band,
 * the quality, the outputs. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "acq_stage.h"
#include "harness.h"
#include "lib/tmpdir.h"
#include "uff.h"

static void note_print(void *user, const char *file, long line, const char *msg)
{
    (void)user;
    printf("# note: %s:%ld: %s\n", file, line, msg);
}

int main(void)
{
    th_seed("test_acq_gp001", 0);
    const char *dir = getenv("EMA_GP001");
    if (!dir || !*dir)
        dir = "sample_data/GP-001";
    acq_session *s = NULL;
    acq_stage *h = NULL;
    ema_error err;
    char buf[2200];
    ema_status st = acq_session_open(dir, &s, &err);
    CHECK(st == EMA_OK, "GP-001 opens: %s", st ? ema_error_format(&err, buf, sizeof buf) : "ok");
    if (st)
        return th_done();
    CHECK(acq_session_npoint(s) == 58 && acq_session_nmeasured(s) == 50,
          "58 rows, 50 measured points");
    CHECK(acq_session_nframes(s) == 32768 && acq_session_manifest(s)->sample_rate_hz == 25600,
          "records of 32768 frames at 25.6 kHz");
    CHECK(acq_session_nnote(s) == 0, "no stray or missing records");
    acq_params p = acq_default_params();
    st = acq_stage_create(s, &p, &h, &err);
    if (!st)
        st = acq_stage_process(h, note_print, NULL, &err);
    CHECK(st == EMA_OK, "GP-001 processed: %s", st ? ema_error_format(&err, buf, sizeof buf) : "ok");
    if (st) {
        acq_stage_free(h);
        acq_session_free(s);
        return th_done();
    }
    const acq_result *res = acq_stage_result(h);
    /* What the data show (see the report): four speckle dropouts -- bursts
     * of ~120 frames at ~0.6 of full scale, ~10^6 times the other repeats'
     * broadband energy -- and one repeat whose transmissibility lies ~0.55
     * from the median while the others are within ~0.03. */
    static const struct {
        const char *point;
        int repeat;
        acq_reason why;
    } expect[] = {{"C1", 2, ACQ_DROPOUT}, {"C4", 1, ACQ_DROPOUT}, {"F5", 1, ACQ_DROPOUT},
                  {"H5", 3, ACQ_DROPOUT}, {"H4", 3, ACQ_MOVED}};
    int nrej = 0, matched = 0;
    for (int i = 0; i < res->npoint; i++) {
        const acq_point_result *pr = &res->point[i];
        for (int r = 0; r < 3; r++) {
            if (pr->repeat[r].reason == ACQ_OK)
                continue;
            nrej++;
            printf("# rejected %s_%d: %s (statistic %.4g)\n", pr->point->name, r + 1,
                   acq_reason_name(pr->repeat[r].reason), pr->repeat[r].statistic);
            for (size_t e = 0; e < sizeof expect / sizeof expect[0]; e++)
                matched += !strcmp(expect[e].point, pr->point->name) && expect[e].repeat == r + 1 &&
                           expect[e].why == pr->repeat[r].reason;
        }
    }
    CHECK(nrej == 5 && matched == 5,
          "rejected: C1_2, C4_1, F5_1, H5_3 (dropout), H4_3 (moved); %d rejected, %d as expected",
          nrej, matched);
    double dmax_clean = 0, drmax_clean = 0;
    for (int i = 0; i < res->npoint; i++)
        for (int r = 0; r < 3; r++)
            if (res->point[i].repeat[r].reason == ACQ_OK) {
                dmax_clean = fmax(dmax_clean, res->point[i].repeat[r].moved_distance);
                drmax_clean = fmax(drmax_clean, res->point[i].repeat[r].dropout_ratio);
            }
    CHECK(drmax_clean < 3 && dmax_clean < res->moved_floor,
          "accepted repeats are far from the limits (dropout ratio <= %.3g, d <= %.3g < floor "
          "%.3g)",
          drmax_clean, dmax_clean, res->moved_floor);
    CHECK(res->nexcluded == 0, "no point excluded");
    double cmin = 1, cmean = 0;
    int rect = 1;
    int maxmask = 0;
    for (int i = 0; i < res->npoint; i++) {
        cmin = fmin(cmin, res->point[i].mean_coh);
        cmean += res->point[i].mean_coh / (double)res->npoint;
        rect &= res->point[i].tau_s == 0;
        if (res->point[i].nmasked > maxmask)
            maxmask = res->point[i].nmasked;
    }
    printf("# mean coherence 20-200 Hz: %.4f (lowest point %.4f)\n", cmean, cmin);
    CHECK(cmin > 0.9, "every point has mean coherence > 0.9 in 20-200 Hz (lowest %.3f)", cmin);
    CHECK(rect, "every point decays inside the record: rectangular window");
    CHECK((double)(res->nline - 1) * res->df_hz >= 1000, "band reaches at least 1 kHz");
    int lowmask = 1;
    for (int i = 0; i < res->npoint; i++)
        for (int k = (int)(5 / res->df_hz); k < res->nline; k++)
            lowmask &= res->point[i].valid[k];
    CHECK(lowmask && maxmask < 10,
          "only lines below 5 Hz are masked (suspension high-pass; at most %d lines)", maxmask);

    char tmp[256], out[300], path[400];
    tmpdir_make("test_acq_gp001", tmp, sizeof tmp);
    snprintf(out, sizeof out, "%s/out", tmp);
    st = acq_stage_write(h, out, &err);
    CHECK(st == EMA_OK, "outputs written");
    snprintf(path, sizeof path, "%s/frf.uff", out);
    uff_file *u = NULL;
    if (uff_read_file(path, &u, &err) == EMA_OK) {
        CHECK(uff_count_type(u, 58) == 50, "frf.uff holds 50 transmissibilities");
        uff_file_free(u);
    } else {
        CHECK(0, "frf.uff reads back: %s", ema_error_format(&err, buf, sizeof buf));
    }
    snprintf(path, sizeof path, "%s/frf_repeats.uff", out);
    u = NULL;
    if (uff_read_file(path, &u, &err) == EMA_OK) {
        CHECK(uff_count_type(u, 58) == 145, "frf_repeats.uff holds the 145 accepted repeats");
        uff_file_free(u);
    } else {
        CHECK(0, "frf_repeats.uff reads back");
    }
    tmpdir_remove(tmp);
    acq_stage_free(h);
    acq_session_free(s);
    return th_done();
}
