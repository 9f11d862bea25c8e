/* bench_model.c - time of one model evaluation (complex modes plus
 * transmissibilities at the 50 LDV points over 20-200 Hz at the record's
 * 0.78125 Hz line spacing) for the baseline and each extension, and of
 * the exact derivatives of both by every parameter (what a Jacobian of a
 * fit costs the model).
 *
 * usage: bench_model [SESSION_DIR]   (points.csv of the session; GP-001's
 * geometry built in when absent).  Prints the median over 7 runs of the
 * mean time of 200 evaluations (after one warm-up run), single-threaded,
 * wall and process CPU time (the CPU figure is steadier on a shared
 * machine), and the peak RSS.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>

#include "ema_pool.h"
#include "model.h"

enum { RUNS = 7, REPS = 200, MAXPT = 64 };
static const double df_hz = 0.78125, f_lo = 20.0, f_hi = 200.0;

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double cpu_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Measured points of SESSION/points.csv (claws skipped), metres. */
static int read_points(const char *session, mdl_point *pts)
{
    char path[4096];
    snprintf(path, sizeof path, "%s/points.csv", session);
    FILE *fp = fopen(path, "r");
    if (!fp)
        return -1;
    char line[256];
    int n = 0;
    if (!fgets(line, sizeof line, fp)) {
        fclose(fp);
        return -1;
    }
    while (n < MAXPT && fgets(line, sizeof line, fp)) {
        char name[8], part[16];
        double x, y, z;
        if (sscanf(line, "%7[^,],%15[^,],%lf,%lf,%lf", name, part, &x, &y, &z) != 5)
            continue;
        if (!strcmp(part, "claw"))
            continue;
        memset(&pts[n], 0, sizeof pts[n]);
        snprintf(pts[n].name, sizeof pts[n].name, "%s", name);
        snprintf(pts[n].part, sizeof pts[n].part, "%s", part);
        pts[n].x_m = x * 1e-3;
        pts[n].y_m = y * 1e-3;
        n++;
    }
    fclose(fp);
    return n;
}

/* The 50 GP-001 points, synthesised when no session is given: five points
 * per leg from the joint (*5) to near the claw (*1), five per body part. */
static int default_points(mdl_point *pts)
{
    mdl_spider_params p;
    mdl_spider_default_params(&p);
    int n = 0;
    for (int l = 0; l < MDL_NLEG; l++)
        for (int k = 1; k <= 5; k++) {
            double t = (5 - k) / 5.0;
            memset(&pts[n], 0, sizeof pts[n]);
            snprintf(pts[n].name, sizeof pts[n].name, "%c%d", 'A' + l, k);
            snprintf(pts[n].part, sizeof pts[n].part, "leg");
            pts[n].x_m = p.joint_xy[l][0] + t * (p.claw_xy[l][0] - p.joint_xy[l][0]);
            pts[n].y_m = p.joint_xy[l][1] + t * (p.claw_xy[l][1] - p.joint_xy[l][1]);
            n++;
        }
    for (int b = 0; b < 2; b++)
        for (int k = 0; k < 5; k++) {
            memset(&pts[n], 0, sizeof pts[n]);
            snprintf(pts[n].name, sizeof pts[n].name, "%c%d", b ? 'L' : 'K', k);
            snprintf(pts[n].part, sizeof pts[n].part, "%s", b ? "abdomen" : "cephalothorax");
            pts[n].x_m = (k == 3 ? -4.5e-3 : k == 4 ? 4.5e-3 : 0);
            pts[n].y_m = (b ? -8e-3 : 8e-3) + (k == 1 ? -5e-3 : k == 2 ? 5e-3 : 0);
            n++;
        }
    return n;
}

int main(int argc, char **argv)
{
    /* one thread, and through ema_pool (linked in by this call) OpenBLAS
     * on one thread too, as in the programs: left to itself it spreads
     * the derivatives' triangular solves over the cores */
    ema_threads_set(1);
    static mdl_point pts[MAXPT];
    int np = argc > 1 ? read_points(argv[1], pts) : -1;
    if (np <= 0)
        np = default_points(pts);
    int k0 = (int)(f_lo / df_hz + 0.999999), k1 = (int)(f_hi / df_hz + 1e-9);
    int nf = k1 - k0 + 1;
    double *f = malloc(sizeof *f * nf);
    double complex *t = malloc(sizeof *t * (size_t)np * nf);
    if (!f || !t)
        return 1;
    for (int i = 0; i < nf; i++)
        f[i] = (k0 + i) * df_hz;
    static const char *const names[7] = {"baseline",          "body split",
                                         "asymmetric",        "hysteretic",
                                         "fractional",        "two-segment legs",
                                         "base gradient"};
    for (int v = 0; v < 7; v++) {
        mdl_spider_params p;
        mdl_spider_options o;
        mdl_spider_default_params(&p);
        mdl_spider_default_options(&o);
        o.body_split = v == 1;
        o.asymmetric = v == 2;
        o.law = v == 3 ? MDL_LAW_HYSTERETIC : v == 4 ? MDL_LAW_FRACTIONAL : MDL_LAW_VISCOUS;
        o.leg_segments = v == 5 ? 2 : 1;
        o.base_gradient = v == 6;
        ema_error e;
        mdl_model *m = NULL;
        mdl_spider_create(&p, &o, &m, &e);
        if (!m || mdl_set_points(m, np, pts, &e)) {
            fprintf(stderr, "bench_model: %s: %s\n", names[v], e.message);
            return 1;
        }
        /* frequency-dependent terms at a non-neutral value, so the mode
         * iteration does its real work */
        for (int i = 0; i < mdl_nparam(m); i++) {
            const char *nm = mdl_param_info(m, i)->name;
            if (!strncmp(nm, "eta_", 4))
                mdl_param_set(m, i, 0.1, &e);
            if (!strncmp(nm, "cf_", 3))
                mdl_param_set(m, i, 0.01, &e);
        }
        int n = mdl_ndof(m), nm;
        mdl_mode *modes = malloc(sizeof *modes * n);
        double complex *shp = malloc(sizeof *shp * (size_t)n * np);
        mdl_input in;
        mdl_input_default(&in);
        int npar = mdl_nparam(m), *which = malloc(sizeof *which * npar);
        double complex *dl = malloc(sizeof *dl * (size_t)npar * n);
        double complex *ds = malloc(sizeof *ds * (size_t)npar * n * np);
        double complex *dt = malloc(sizeof *dt * (size_t)npar * np * nf);
        if (!modes || !shp || !which || !dl || !ds || !dt)
            return 1;
        for (int j = 0; j < npar; j++)
            which[j] = j;
        double m0 = mdl_param_get(m, 0);
        /* 0: an evaluation (the residuals' part of a fit), 1: the exact
         * derivatives by every parameter (a Jacobian's) */
        for (int kind = 0; kind < 2; kind++) {
            double per[RUNS], cpu[RUNS];
            int reps = kind ? REPS / 10 : REPS;
            /* run 0 is a warm-up (page faults, caches) and is not counted */
            for (int r = -1; r < RUNS; r++) {
                double t0 = now_s(), c0 = cpu_s();
                for (int k = 0; k < reps; k++) {
                    /* a new point each time, as in a fit: the model keeps
                     * what it computed at the same values */
                    mdl_param_set(m, 0, m0 * (1 + 1e-9 * (k % 2)), &e);
                    ema_status st =
                        kind ? mdl_modes_deriv(m, npar, which, &nm, modes, shp, dl, ds, &e) ||
                                   mdl_transmissibility_deriv(m, &in, nf, f, npar, which, t,
                                                              dt, &e)
                             : mdl_modes(m, &nm, modes, NULL, shp, &e) ||
                                   mdl_transmissibility(m, &in, nf, f, NULL, t, &e);
                    if (st) {
                        fprintf(stderr, "bench_model: %s: %s\n", names[v], e.message);
                        return 1;
                    }
                }
                if (r >= 0) {
                    per[r] = (now_s() - t0) / reps;
                    cpu[r] = (cpu_s() - c0) / reps;
                }
            }
            qsort(per, RUNS, sizeof per[0], cmp_double);
            qsort(cpu, RUNS, sizeof cpu[0], cmp_double);
            struct rusage ru;
            getrusage(RUSAGE_SELF, &ru);
            if (kind)
                printf("  derivatives by all %d parameters: median %.3f ms wall (%.3f ms CPU), "
                       "peak %.0f MB\n",
                       npar, 1e3 * per[RUNS / 2], 1e3 * cpu[RUNS / 2],
                       (double)ru.ru_maxrss / 1024.0);
            else
                printf("model %s (%d DOF): median %.3f ms wall (%.3f ms CPU) per evaluation "
                       "(modes + %d points x %d lines), peak %.0f MB\n",
                       names[v], n, 1e3 * per[RUNS / 2], 1e3 * cpu[RUNS / 2], np, nf,
                       (double)ru.ru_maxrss / 1024.0);
        }
        free(modes);
        free(shp);
        free(which), free(dl), free(ds), free(dt);
        mdl_free(m);
    }
    free(f);
    free(t);
    return 0;
}
