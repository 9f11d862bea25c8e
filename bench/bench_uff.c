/* bench_uff.c - speed of the UFF writer and reader on frf.uff-like files.
 *
 * usage: bench_uff [SESSION_DIR]   (the argument is accepted for bench/run.sh
 * and not used: the files are synthetic, sized like GP-001's outputs).
 * For 50 complex double transmissibilities of 1281 points (0-1 kHz at
 * 0.78125 Hz, what acquire writes) and of 16385 points (the whole 0-12.8
 * kHz spectrum), in ASCII 58 and binary 58b: the median over 5 runs of
 * the wall time to write the file (atomically, under /tmp) and to read it
 * back, and the peak RSS of this process.
 */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "atomic_file.h"
#include "uff.h"

enum { RUNS = 5, NREC = 50 };

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double peak_mb(void)
{
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    return (double)ru.ru_maxrss / 1024.0;
}

static int write_file(const char *path, const uff_58 *r, int binary, ema_error *err)
{
    ema_atomic_file af;
    if (ema_atomic_open(&af, path, err))
        return -1;
    for (int k = 0; k < NREC; k++) {
        uff_58 one = *r;
        one.rsp_node = k + 1;
        ema_status st = binary ? uff_write_58b(af.fp, path, &one, UFF_LITTLE_ENDIAN, err)
                               : uff_write_58(af.fp, path, &one, err);
        if (st) {
            ema_atomic_abort(&af);
            return -1;
        }
    }
    return ema_atomic_commit(&af, err) ? -1 : 0;
}

static int bench(long npts, int binary)
{
    double complex *y = malloc((size_t)npts * sizeof *y);
    if (!y)
        return -1;
    for (long k = 0; k < npts; k++) {
        double f = 0.78125 * (double)k;
        y[k] = 1.0 / (1.0 - (f / 31.8) * (f / 31.8) + I * 0.45 * f / 31.8);
    }
    uff_58 r;
    uff_58_init(&r);
    r.num_pts = npts;
    r.abscissa_inc = 0.78125;
    r.numerator.data_type = r.denominator.data_type = UFF_DATA_ACCELERATION;
    r.y = y;
    char path[] = "/tmp/ema_bench_uff_XXXXXX";
    int fd = mkstemp(path);
    if (fd < 0) {
        free(y);
        return -1;
    }
    close(fd);
    double tw[RUNS], tr[RUNS];
    ema_error err;
    int rc = 0;
    for (int run = 0; run < RUNS && !rc; run++) {
        double t0 = now_s();
        rc = write_file(path, &r, binary, &err);
        tw[run] = now_s() - t0;
        uff_file *f = NULL;
        t0 = now_s();
        if (!rc && uff_read_file(path, &f, &err))
            rc = -1;
        tr[run] = now_s() - t0;
        if (!rc && uff_count(f) != NREC)
            rc = -1;
        uff_file_free(f);
    }
    struct stat sb;
    double mb = stat(path, &sb) == 0 ? (double)sb.st_size / 1e6 : 0.0;
    unlink(path);
    free(y);
    if (rc) {
        char buf[2048];
        fprintf(stderr, "bench_uff: %s\n", ema_error_format(&err, buf, sizeof buf));
        return -1;
    }
    qsort(tw, RUNS, sizeof tw[0], cmp_double);
    qsort(tr, RUNS, sizeof tr[0], cmp_double);
    const char *kind = binary ? "58b" : "58 ASCII";
    printf("uff write %dx%ld complex double %s (%.1f MB): median %.3f s wall, %.0f MB/s\n", NREC,
           npts, kind, mb, tw[RUNS / 2], mb / tw[RUNS / 2]);
    printf("uff read  %dx%ld complex double %s (%.1f MB): median %.3f s wall, %.0f MB/s, "
           "peak %.0f MB\n",
           NREC, npts, kind, mb, tr[RUNS / 2], mb / tr[RUNS / 2], peak_mb());
    return 0;
}

int main(void)
{
    int rc = 0;
    rc |= bench(1281, 0);
    rc |= bench(1281, 1);
    rc |= bench(16385, 0);
    rc |= bench(16385, 1);
    return rc ? 1 : 0;
}
