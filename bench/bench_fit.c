/* bench_fit.c - time of the fit and diagnose stages on a session.
 *
 * usage: bench_fit SESSION_DIR [RUNS]
 * Runs acquire and identify once into a scratch folder, then the fit stage
 * and the diagnose stage RUNS times each (default 3) in this process, on
 * one thread and on every core, and prints the median wall and CPU time of
 * each and the peak resident set size.  CPU time is printed beside wall
 * time because on a shared machine the wall time also measures the
 * neighbours.  Then one fit with finite-difference Jacobians (the code
 * before exact derivatives) against one with exact ones: residual and
 * Jacobian evaluations per fit, CPU time per evaluation and the cost
 * each reaches.
 */
#include <jansson.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include "acq_stage.h"
#include "ema_pool.h"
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

static double peak_mb(void)
{
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    return (double)ru.ru_maxrss / 1024.0;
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

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: bench_fit SESSION_DIR [RUNS]\n");
        return 2;
    }
    int runs = argc > 2 ? atoi(argv[2]) : 3;
    if (runs < 1 || runs > MAX_RUNS)
        runs = 3;
    char out[] = "/tmp/ema_bench_fit_XXXXXX";
    if (!mkdtemp(out)) {
        perror("mkdtemp");
        return 1;
    }
    ema_error err;
    ema_error_clear(&err);
    acq_params ap = acq_default_params();
    idf_params ip = idf_default_params();
    int nmode = 0;
    if (acq_stage_run(argv[1], out, &ap, NULL, NULL, &err) != EMA_OK ||
        idf_stage_run(out, &ip, &nmode, &err) != EMA_OK) {
        fprintf(stderr, "bench_fit: %s:%ld: %s\n", err.file, err.line, err.message);
        return 1;
    }
    const char *name = strrchr(argv[1], '/');
    name = name && name[1] ? name + 1 : argv[1];
    int cores = ema_threads();
    int tcount[2] = {1, cores};
    for (int ti = 0; ti < (cores > 1 ? 2 : 1); ti++) {
        ema_threads_set(tcount[ti]);
        double wf[MAX_RUNS], cf[MAX_RUNS], wd[MAX_RUNS], cd[MAX_RUNS];
        fit_stage_params fp = fit_stage_default_params();
        diag_params dp = diag_default_params();
        for (int r = 0; r < runs; r++) {
            double w0 = now_s(), c0 = cpu_s();
            if (fit_stage_run(out, NULL, &fp, &err) != EMA_OK) {
                fprintf(stderr, "bench_fit: fit: %s\n", err.message);
                return 1;
            }
            wf[r] = now_s() - w0, cf[r] = cpu_s() - c0;
            w0 = now_s(), c0 = cpu_s();
            if (diag_stage_run(out, NULL, &dp, &err) != EMA_OK) {
                fprintf(stderr, "bench_fit: diagnose: %s\n", err.message);
                return 1;
            }
            wd[r] = now_s() - w0, cd[r] = cpu_s() - c0;
        }
        printf("fit %s, %d thread%s: median %.2f s wall, %.2f s cpu (%d runs, %d modes)\n", name,
               tcount[ti], tcount[ti] > 1 ? "s" : "", median(wf, runs), median(cf, runs), runs,
               nmode);
        printf("diagnose %s, %d thread%s: median %.2f s wall, %.2f s cpu (%d runs, 5 "
               "candidates)\n",
               name, tcount[ti], tcount[ti] > 1 ? "s" : "", median(wd, runs), median(cd, runs),
               runs);
    }
    printf("fit+diagnose peak %.0f MB\n", peak_mb());

    /* evaluations: finite differences (before) against exact derivatives */
    ema_threads_set(1);
    char fjson[4200];
    snprintf(fjson, sizeof fjson, "%s/fit.json", out);
    for (int exact = 0; exact <= 1; exact++) {
        fit_stage_params fp = fit_stage_default_params();
        fp.calib.exact_jacobian = exact;
        double c0 = cpu_s();
        if (fit_stage_run(out, NULL, &fp, &err) != EMA_OK) {
            fprintf(stderr, "bench_fit: fit: %s\n", err.message);
            return 1;
        }
        double c = cpu_s() - c0;
        json_error_t je;
        json_t *root = json_load_file(fjson, 0, &je);
        json_t *opt = json_object_get(root, "optimizer");
        long ne = (long)json_integer_value(json_object_get(opt, "evaluations"));
        long nj = (long)json_integer_value(json_object_get(opt, "jacobian_evaluations"));
        double cost = json_real_value(json_object_get(json_object_get(root, "objective"), "cost"));
        json_decref(root);
        printf("fit %s, %s Jacobian: %ld residual + %ld Jacobian evaluations, %.2f s cpu, "
               "%.2f ms cpu per evaluation (Jacobians included), cost %.10g\n",
               name, exact ? "exact" : "finite-difference", ne, nj, c,
               1e3 * c / (double)(ne + nj > 0 ? ne + nj : 1), cost);
    }
    char cmd[256];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", out);
    return system(cmd) == 0 ? 0 : 1;
}
