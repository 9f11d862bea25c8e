/* bench_cues.c - time of the cues stage on a session's outputs.
 *
 * usage: bench_cues SESSION_DIR [RUNS]
 * Runs acquire, identify, fit and diagnose once into a scratch folder (the
 * diagnosis adopts GP-001's extended model), then the cues stage RUNS times
 * (default 5) with its defaults (baseline, extended, propagation) and with
 * every variation (nine models), and prints the median wall and CPU time
 * of each.  The stage's own work is eight single-claw solves per line and
 * model, then algebra per azimuth; writing cues.json and cues.csv takes
 * most of the rest.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>

#include "acq_stage.h"
#include "atomic_file.h"
#include "cues_stage.h"
#include "diag.h"
#include "fit_stage.h"
#include "identify.h"

enum { MAX_RUNS = 20 };

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double cpu_s(void)
{
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    return (double)ru.ru_utime.tv_sec + 1e-6 * (double)ru.ru_utime.tv_usec +
           (double)ru.ru_stime.tv_sec + 1e-6 * (double)ru.ru_stime.tv_usec;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double median(double *v, int n)
{
    qsort(v, (size_t)n, sizeof *v, cmp_double);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

static int fail(const char *what, const ema_error *err)
{
    fprintf(stderr, "bench_cues: %s: %s:%ld: %s\n", what, err->file, err->line, err->message);
    return 1;
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: bench_cues SESSION_DIR [RUNS]\n");
        return 2;
    }
    int runs = argc > 2 ? atoi(argv[2]) : 5;
    if (runs < 1 || runs > MAX_RUNS)
        runs = 5;
    char out[] = "/tmp/ema_bench_cues_XXXXXX";
    if (!mkdtemp(out)) {
        perror("mkdtemp");
        return 1;
    }
    ema_error err;
    ema_error_clear(&err);
    acq_params ap = acq_default_params();
    idf_params ip = idf_default_params();
    fit_stage_params fp = fit_stage_default_params();
    diag_params dp = diag_default_params();
    int nmode = 0;
    if (acq_stage_run(argv[1], out, &ap, NULL, NULL, &err) ||
        idf_stage_run(out, &ip, &nmode, &err) || fit_stage_run(out, NULL, &fp, &err) ||
        diag_stage_run(out, NULL, &dp, &err))
        return fail("the stages before", &err);
    const char *name = strrchr(argv[1], '/');
    name = name && name[1] ? name + 1 : argv[1];
    for (int all = 0; all <= 1; all++) {
        cues_params p;
        cues_default_params(&p);
        p.vary = all ? CUES_VARY_ALL : CUES_VARY_NONE;
        double w[MAX_RUNS], c[MAX_RUNS];
        int nmodel = 0;
        for (int r = 0; r < runs; r++) {
            cues_file *f = NULL;
            double w0 = now_s(), c0 = cpu_s();
            if (cues_stage_run(out, &p, &f, &err))
                return fail("cues", &err);
            w[r] = now_s() - w0, c[r] = cpu_s() - c0;
            nmodel = f->nmodel;
            cues_file_free(f);
        }
        printf("cues %s%s: median %.3f s wall, %.3f s cpu (%d runs, %d models, 72 azimuths, "
               "181 lines)\n",
               name, all ? " --vary all" : "", median(w, runs), median(c, runs), runs, nmodel);
    }
    char cmd[200];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", out);
    return system(cmd) == 0 ? 0 : 1;
}
