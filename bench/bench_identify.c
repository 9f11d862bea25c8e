/* bench_identify.c - wall and CPU time and peak memory of identification in
 * process: orders 2..120 over 20-200 Hz for 50 outputs of a synthetic
 * 5-mode transmissibility set (1 % noise; poles, selection, refinement and
 * LSFD included), how that grows with the highest order and the number of
 * outputs, and the whole `identify` stage on a session's frf.uff (the session
 * is acquired into a temporary folder first).
 *
 * usage: bench_identify [SESSION_DIR] [RUNS]
 */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include "acq_stage.h"
#include "identify.h"

enum { MAX_RUNS = 25, NMODE = 5 };

static double clock_s(clockid_t id)
{
    struct timespec ts;
    clock_gettime(id, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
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

static double peak_mb(void)
{
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    return (double)ru.ru_maxrss / 1024.0;
}

/* Deterministic Gaussian pairs (splitmix64 + Box-Muller). */
static double gauss(unsigned long long *s)
{
    double u[2];
    for (int k = 0; k < 2; k++) {
        unsigned long long z = (*s += 0x9e3779b97f4a7c15ULL);
        z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
        z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
        u[k] = ((double)((z ^ (z >> 31)) >> 11) + 0.5) / 9007199254740992.0;
    }
    return sqrt(-2.0 * log(u[0])) * cos(2.0 * M_PI * u[1]);
}

/* 5 modes like the spider's, no outputs with smooth shapes, 0..250 Hz. */
static double complex *make_data(int no, int nf, const double *f)
{
    static const double fr[NMODE] = {31.75, 37.65, 74.15, 108.43, 137.41};
    static const double zr[NMODE] = {0.227, 0.175, 0.092, 0.076, 0.103};
    double complex *H = malloc((size_t)no * nf * sizeof *H);
    if (!H)
        return NULL;
    unsigned long long s = 12345;
    for (int o = 0; o < no; o++) {
        double x = (o % 10) / 9.0 - 0.5, y = (double)(o / 10) / (no / 10 > 1 ? no / 10 - 1 : 1) - 0.5;
        double ss = 0.0;
        for (int k = 0; k < nf; k++) {
            double complex jw = I * 2.0 * M_PI * f[k], v = 0.05;
            for (int r = 0; r < NMODE; r++) {
                double wn = 2.0 * M_PI * fr[r];
                double complex lam = -zr[r] * wn + I * wn * sqrt(1.0 - zr[r] * zr[r]);
                double shape = r == 0 ? 1 + y : r == 1 ? 1 - 2 * y : r == 2 ? 0.6 + 0.4 * cos(3 * x)
                             : r == 3 ? x + 0.3 * y : cos(4 * x) * (0.5 + y);
                double complex R = -lam * 0.2 * shape;
                v += R / (jw - lam) + conj(R) / (jw - conj(lam));
            }
            H[(size_t)o * nf + k] = v;
            ss += creal(v * conj(v));
        }
        double sd = 0.01 * sqrt(ss / nf / 2.0);
        for (int k = 0; k < nf; k++)
            H[(size_t)o * nf + k] += sd * (gauss(&s) + I * gauss(&s));
    }
    return H;
}

/* Median wall and CPU seconds of create + run + free. */
/* Cost evaluations of the last run's maximum-likelihood refinement. */
static long last_evals;

static int time_identify(int no, int ni, int pmax, int runs, double *wall, double *cpu,
                         int *nmode)
{
    const double df = 0.78125;
    int nf = (int)(250.0 / df) + 1;
    double *f = malloc((size_t)nf * sizeof *f);
    for (int k = 0; k < nf; k++)
        f[k] = k * df;
    /* several references: the same data seen from each with another scale
     * per mode would need a second generator; a rotated copy is enough for
     * timing (the pole problem has the same size) */
    double complex *H1 = make_data(no, nf, f);
    double complex *H = H1 ? malloc((size_t)no * ni * nf * sizeof *H) : NULL;
    if (H)
        for (int o = 0; o < no; o++)
            for (int i = 0; i < ni; i++)
                for (int k = 0; k < nf; k++)
                    H[((size_t)o * ni + i) * nf + k] =
                        H1[(size_t)o * nf + k] * (i == 0 ? 1.0 : cexp(I * (0.3 * i + 0.01 * k)));
    free(H1);
    if (!H) {
        free(f);
        return -1;
    }
    idf_params par = idf_default_params();
    par.p_max = pmax;
    double w[MAX_RUNS], c[MAX_RUNS];
    int rc = 0;
    for (int r = 0; r < runs && !rc; r++) {
        double w0 = clock_s(CLOCK_MONOTONIC), c0 = clock_s(CLOCK_PROCESS_CPUTIME_ID);
        ema_error err;
        idf *h = NULL;
        idf_create(nf, no, ni, &par, &h, &err);
        if (!h || idf_run(h, f, H, NULL, &err)) {
            fprintf(stderr, "bench_identify: %s\n", err.message);
            rc = -1;
        } else {
            *nmode = idf_get_result(h)->nmode;
            last_evals = idf_get_result(h)->refinement.evals;
        }
        idf_free(h);
        w[r] = clock_s(CLOCK_MONOTONIC) - w0, c[r] = clock_s(CLOCK_PROCESS_CPUTIME_ID) - c0;
    }
    free(f), free(H);
    if (!rc)
        *wall = median(w, runs), *cpu = median(c, runs);
    return rc;
}

int main(int argc, char **argv)
{
    const char *session = argc > 1 ? argv[1] : "sample_data/GP-001";
    int runs = argc > 2 ? atoi(argv[2]) : 7;
    if (runs < 1 || runs > MAX_RUNS)
        runs = 7;
    double wall, cpu;
    int nm = 0;
    if (time_identify(50, 1, 120, runs, &wall, &cpu, &nm))
        return 1;
    printf("identify synthetic 50 outputs, orders 2-120, 20-200 Hz: median %.3f s wall, "
           "%.3f s CPU, %d modes, peak %.0f MB (target 0.2 s wall)\n", wall, cpu, nm, peak_mb());
    static const int orders[] = {40, 80, 120, 160, 200};
    for (size_t i = 0; i < sizeof orders / sizeof orders[0]; i++)
        if (!time_identify(50, 1, orders[i], runs > 3 ? 3 : runs, &wall, &cpu, &nm))
            printf("identify synthetic 50 outputs, max order %3d: median %.3f s wall, %.3f s CPU, "
                   "%ld refinement evaluations\n", orders[i], wall, cpu, last_evals);
    static const int outs[] = {10, 25, 50, 100, 200};
    for (size_t i = 0; i < sizeof outs / sizeof outs[0]; i++)
        if (!time_identify(outs[i], 1, 120, runs > 3 ? 3 : runs, &wall, &cpu, &nm))
            printf("identify synthetic %3d outputs, max order 120: median %.3f s wall, %.3f s CPU, "
                   "%ld refinement evaluations\n", outs[i], wall, cpu, last_evals);
    if (!time_identify(50, 2, 120, runs > 3 ? 3 : runs, &wall, &cpu, &nm))
        printf("identify synthetic 50 outputs x 2 references, max order 120: median %.3f s wall, "
               "%.3f s CPU\n", wall, cpu);

    /* the stage on the session's acquired frf.uff */
    char dir[] = "/tmp/bench_identify_XXXXXX";
    if (!mkdtemp(dir))
        return 1;
    ema_error err;
    acq_params ap = acq_default_params();
    if (acq_stage_run(session, dir, &ap, NULL, NULL, &err)) {
        fprintf(stderr, "bench_identify: acquire %s: %s\n", session, err.message);
    } else {
        idf_params par = idf_default_params();
        double w[MAX_RUNS], c[MAX_RUNS];
        int ok = 1;
        for (int r = 0; r < runs && ok; r++) {
            double w0 = clock_s(CLOCK_MONOTONIC), c0 = clock_s(CLOCK_PROCESS_CPUTIME_ID);
            ok = !idf_stage_run(dir, &par, &nm, &err);
            w[r] = clock_s(CLOCK_MONOTONIC) - w0, c[r] = clock_s(CLOCK_PROCESS_CPUTIME_ID) - c0;
        }
        if (ok)
            printf("identify stage %s (read frf.uff, frf_sigma.uff, frf_repeats.uff; identify "
                   "with the ML refinement and bootstrap; write 3 files): median %.3f s wall, "
                   "%.3f s CPU (target 1 s on one core), %d modes, peak %.0f MB\n", session,
                   median(w, runs), median(c, runs), nm, peak_mb());
        else
            fprintf(stderr, "bench_identify: %s\n", err.message);
    }
    static const char *const names[] = {"frf.uff",      "coherence.uff", "frf_repeats.uff",
                                        "acquire.json", "modes.json",    "modes.uff",
                                        "stabilisation.csv", "frf_h2.uff", "frf_sigma.uff"};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++) {
        char p[4200];
        snprintf(p, sizeof p, "%s/%s", dir, names[i]);
        unlink(p);
    }
    rmdir(dir);
    return 0;
}
