/* fuzz_common.h - shared pieces of the fuzz targets: a scratch session
 * folder per process, small file writers, and the error contract every
 * parser must keep.
 *
 * The targets are built two ways: with clang -fsanitize=fuzzer (make fuzz,
 * mk/reliability.mk) and, renamed, inside tests/test_fuzz_replay.c with the
 * normal compiler, which replays every corpus file in `make check`.  So
 * every helper here is static inline (no unused-function warnings when a
 * target does not use one) and a broken contract calls abort(), which
 * libFuzzer reports as a crash and the replay as a failed file.
 */
#ifndef EMA_FUZZ_COMMON_H
#define EMA_FUZZ_COMMON_H

#include <ftw.h>
#include <math.h>
#include <sndfile.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "acq_session.h"
#include "ema_error.h"
#include "json_out.h"

/* The fixed manifest the points and record targets use: one repeat,
 * two channels at 25.6 kHz, WAV records. */
#define FZ_MANIFEST                                                                       \
    "[session]\nspecimen = FZ\nsample_rate = 25600\nrepeats = 1\n"                        \
    "records = records/{point}_{repeat}.wav\npoints = points.csv\n"                       \
    "[reference]\nchannel = 1\nquantity = acceleration\nsensitivity = 0.00102\n"          \
    "full_scale = 0.1\n[response]\nchannel = 2\nquantity = velocity\nsensitivity = 40\n"  \
    "full_scale = 10\n"

/* The fixed points.csv the manifest and record targets use. */
#define FZ_POINTS "point,part,x_mm,y_mm,z_mm\nA1,leg,-21.18,-28.40,0.00\nA0,claw,-23,-31,0\n"

static inline int fz_remove_one(const char *path, const struct stat *sb, int flag,
                                struct FTW *ftw)
{
    (void)sb;
    (void)flag;
    (void)ftw;
    return remove(path);
}

/* Remove a scratch folder and everything in it. */
static inline void fz_remove_tree(const char *path)
{
    nftw(path, fz_remove_one, 16, FTW_DEPTH | FTW_PHYS);
}

/* Write n bytes to path, replacing it; aborts when the scratch disk fails,
 * since every later verdict would be meaningless. */
static inline void fz_write(const char *path, const void *data, size_t n)
{
    FILE *fp = fopen(path, "wb");
    if (!fp || (n && fwrite(data, 1, n, fp) != n) || fclose(fp) != 0)
        abort();
}

/* A valid two-channel float WAV record: a decaying tone in both channels. */
static inline void fz_write_record(const char *path, int frames)
{
    SF_INFO info = {0};
    info.samplerate = 25600;
    info.channels = 2;
    info.format = SF_FORMAT_WAV | SF_FORMAT_FLOAT;
    SNDFILE *f = sf_open(path, SFM_WRITE, &info);
    if (!f)
        abort();
    for (int k = 0; k < frames; k++) {
        double v[2];
        v[0] = 0.5 * (k < 8);
        v[1] = 0.1 * (double)((k * 7) % 13 - 6) / 6.0 / (1.0 + 0.01 * k);
        sf_writef_double(f, v, 1);
    }
    sf_close(f);
}

/* Make (once per process) a scratch folder /tmp/fuzz_<tag>.XXXXXX holding
 * a records/ subfolder, and return it.  The caller registers the cleanup
 * (atexit in the fuzzer build, an explicit call in the replay). */
static inline const char *fz_scratch(char *buf, size_t n, const char *tag)
{
    if (buf[0])
        return buf;
    if (snprintf(buf, n, "/tmp/fuzz_%s.XXXXXX", tag) >= (int)n || !mkdtemp(buf))
        abort();
    char sub[4200];
    snprintf(sub, sizeof sub, "%s/records", buf);
    if (mkdir(sub, 0700) != 0)
        abort();
    return buf;
}

/* Join dir and name into a static-size buffer. */
static inline void fz_path(char *out, size_t n, const char *dir, const char *name)
{
    if (snprintf(out, n, "%s/%s", dir, name) >= (int)n)
        abort();
}

/* The contract of every failing call: a known code, the same code in err,
 * and a message; with need_file (readers of files), a file name too. */
static inline void fz_check_failure(ema_status st, const ema_error *err, int need_file)
{
    if (st == EMA_OK || st >= EMA_NCODES || err->code != st || !err->message[0])
        abort();
    if (need_file && st != EMA_ENOMEM && !err->file[0])
        abort();
}

/* Read record `repeat` of point i of s into ref and resp ([nf] each, nf =
 * acq_session_nframes(s)), the issue into is.  The contract: the reader
 * never fails on what a record holds (a bad record is an issue, not an
 * error), the issue names a known reason, and an accepted record holds
 * finite physical values. */
static inline void fz_read_record(acq_session *s, size_t i, int repeat, double *ref,
                                  double *resp, size_t nf, acq_issue *is)
{
    ema_error err;
    if (acq_record_read(s, i, repeat, ref, resp, is, &err) != EMA_OK)
        abort();
    if (is->reason >= ACQ_NREASONS)
        abort();
    for (size_t k = 0; is->reason == ACQ_OK && k < nf; k++)
        if (!isfinite(ref[k]) || !isfinite(resp[k]))
            abort();
}

/* 1 when the bytes hold a path that could leave the scratch folder or
 * reach a device (a fuzzed "points = ../../dev/stdin" would block). */
static inline int fz_escapes(const uint8_t *data, size_t n)
{
    static const char *const bad[] = {"..", "/dev", "/proc", "/sys", "~"};
    for (size_t b = 0; b < sizeof bad / sizeof bad[0]; b++) {
        size_t len = strlen(bad[b]);
        for (size_t i = 0; i + len <= n; i++)
            if (!memcmp(data + i, bad[b], len))
                return 1;
    }
    return 0;
}

/* Abort unless every one of v[n] is finite. */
static inline void fz_finite(const double *v, size_t n)
{
    for (size_t k = 0; k < n; k++)
        if (!isfinite(v[k]))
            abort();
}

/* Write a typed writer's tree (root, built with guard g) to path: 1 when
 * written, 0 when the writer refused (the refusal's contract checked).
 * root is released. */
static inline int fz_json_out(json_t *root, ema_json_guard *g, const char *path)
{
    ema_error err;
    ema_error_clear(&err);
    if (!root)
        abort();
    ema_status st = ema_json_write(root, g, path, &err);
    json_decref(root);
    if (st != EMA_OK)
        fz_check_failure(st, &err, 1);
    return st == EMA_OK;
}

static inline char *fz_slurp(const char *path, size_t *n)
{
    FILE *fp = fopen(path, "rb");
    if (!fp)
        abort();
    char *buf = NULL;
    size_t cap = 0;
    *n = 0;
    for (;;) {
        if (*n + 4096 > cap) {
            cap = 2 * cap + 4096;
            buf = realloc(buf, cap);
            if (!buf)
                abort();
        }
        size_t got = fread(buf + *n, 1, cap - *n, fp);
        *n += got;
        if (got == 0)
            break;
    }
    fclose(fp);
    return buf;
}

/* Abort unless files a and b hold the same bytes (write -> read -> write). */
static inline void fz_same_files(const char *a, const char *b)
{
    size_t na, nb;
    char *x = fz_slurp(a, &na), *y = fz_slurp(b, &nb);
    if (na != nb || memcmp(x, y, na) != 0)
        abort();
    free(x);
    free(y);
}

#endif
