/* bench_acquire.c - wall time and peak memory of the acquisition stage in
 * process on a session (default sample_data/GP-001): the whole stage
 * (read + check + estimate + write) and the part before writing.
 *
 * usage: bench_acquire [SESSION_DIR] [RUNS]
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include "acq_stage.h"

enum { MAX_RUNS = 50 };

static double clock_s(clockid_t id)
{
    struct timespec ts;
    clock_gettime(id, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double now_s(void) { return clock_s(CLOCK_MONOTONIC); }

/* CPU time too: on a loaded machine wall time measures the neighbours. */
static double cpu_s(void) { return clock_s(CLOCK_PROCESS_CPUTIME_ID); }

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static void rm_outputs(const char *dir)
{
    static const char *const names[] = {"frf.uff", "coherence.uff", "frf_repeats.uff",
                                        "acquire.json"};
    char path[4200];
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++) {
        snprintf(path, sizeof path, "%s/%s", dir, names[i]);
        remove(path);
    }
    rmdir(dir);
}

int main(int argc, char **argv)
{
    const char *session = argc > 1 ? argv[1] : "sample_data/GP-001";
    int runs = argc > 2 ? atoi(argv[2]) : 7;
    if (runs < 1 || runs > MAX_RUNS)
        runs = 7;
    char out[64];
    snprintf(out, sizeof out, "/tmp/bench_acquire.%ld", (long)getpid());
    double total[MAX_RUNS], compute[MAX_RUNS], cpu_total[MAX_RUNS], cpu_write[MAX_RUNS];
    acq_params p = acq_default_params();
    const char *name = strrchr(session, '/');
    name = name && name[1] ? name + 1 : session;
    for (int i = 0; i < runs; i++) {
        ema_error err;
        char buf[2200];
        double t0 = now_s(), c0 = cpu_s();
        acq_session *s = NULL;
        acq_stage *h = NULL;
        ema_status st = acq_session_open(session, &s, &err);
        if (!st)
            st = acq_stage_create(s, &p, &h, &err);
        if (!st)
            st = acq_stage_process(h, NULL, NULL, &err);
        double t1 = now_s(), c1 = cpu_s();
        if (!st)
            st = acq_stage_write(h, out, &err);
        double t2 = now_s(), c2 = cpu_s();
        acq_stage_free(h);
        acq_session_free(s);
        rm_outputs(out);
        if (st) {
            fprintf(stderr, "bench_acquire: %s\n", ema_error_format(&err, buf, sizeof buf));
            return 1;
        }
        total[i] = t2 - t0;
        compute[i] = t1 - t0;
        cpu_total[i] = c2 - c0;
        cpu_write[i] = c2 - c1;
    }
    qsort(total, (size_t)runs, sizeof *total, cmp_double);
    qsort(compute, (size_t)runs, sizeof *compute, cmp_double);
    qsort(cpu_total, (size_t)runs, sizeof *cpu_total, cmp_double);
    qsort(cpu_write, (size_t)runs, sizeof *cpu_write, cmp_double);
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    printf("acquire %s: median %.3f s wall (read + estimate %.3f s, write %.3f s), peak %.0f MB, "
           "%d runs in process\n",
           name, total[runs / 2], compute[runs / 2], total[runs / 2] - compute[runs / 2],
           (double)ru.ru_maxrss / 1024.0, runs);
    printf("acquire %s: median %.3f s CPU (write %.3f s CPU)\n", name, cpu_total[runs / 2],
           cpu_write[runs / 2]);
    return 0;
}
