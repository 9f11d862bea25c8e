/* session_gen.c - see session_gen.h. */
#include "session_gen.h"

#include <complex.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>

#include "model.h"
#include "synth.h"

typedef struct {
    mdl_model *model;
    int npoint;
} model_tf;

/* The truth at every measured point, recomputed per call: cheap for an
 * 11-DOF model and keeps the callback stateless. */
static void model_tf_fn(void *user, int point, const double *f_hz, size_t nf, double complex *T)
{
    model_tf *mt = user;
    double complex *all = malloc((size_t)mt->npoint * nf * sizeof *all);
    double *f = malloc(nf * sizeof *f);
    ema_error err;
    mdl_input in;
    mdl_input_default(&in);
    if (!all || !f) {
        free(all);
        free(f);
        for (size_t k = 0; k < nf; k++)
            T[k] = 0;
        return;
    }
    for (size_t k = 0; k < nf; k++)
        f[k] = f_hz[k] > 0 ? f_hz[k] : 1e-3; /* DC: the static limit */
    if (mdl_transmissibility(mt->model, &in, (int)nf, f, NULL, all, &err) != EMA_OK)
        memset(all, 0, (size_t)mt->npoint * nf * sizeof *all);
    memcpy(T, all + (size_t)point * nf, nf * sizeof *T);
    free(all);
    free(f);
}

int session_gen_small(const char *dir, const char *specimen, uint64_t seed)
{
    size_t ngp;
    const synth_point *gp = synth_gp001_points(&ngp);
    synth_point pts[64];
    mdl_point mpts[64];
    size_t n = 0, nmeas = 0;
    for (size_t i = 0; i < ngp; i++) {
        const char *nm = gp[i].name;
        int keep = nm[0] == 'K' || nm[0] == 'L' || nm[1] == '5' || nm[1] == '1' || nm[1] == '0';
        if (!keep)
            continue;
        pts[n++] = gp[i];
    }
    /* measured points first (the model's point order), claws after */
    synth_point ordered[64];
    size_t m = 0;
    for (size_t i = 0; i < n; i++)
        if (strcmp(pts[i].part, "claw") != 0) {
            ordered[m] = pts[i];
            snprintf(mpts[m].name, sizeof mpts[m].name, "%.7s", pts[i].name);
            snprintf(mpts[m].part, sizeof mpts[m].part, "%.15s", pts[i].part);
            mpts[m].x_m = 1e-3 * pts[i].x_mm;
            mpts[m].y_m = 1e-3 * pts[i].y_mm;
            m++;
        }
    nmeas = m;
    for (size_t i = 0; i < n; i++)
        if (!strcmp(pts[i].part, "claw"))
            ordered[m++] = pts[i];

    ema_error err;
    mdl_spider_params sp;
    mdl_spider_options so;
    mdl_spider_default_params(&sp);
    mdl_spider_default_options(&so);
    model_tf mt = {NULL, (int)nmeas};
    mdl_spider_create(&sp, &so, &mt.model, &err);
    if (!mt.model || mdl_set_points(mt.model, (int)nmeas, mpts, &err) != EMA_OK) {
        printf("# session_gen: model: %s\n", err.message);
        mdl_free(mt.model);
        return -1;
    }
    synth_params p = synth_default_params();
    p.points = ordered;
    p.npoint = m;
    p.tf = model_tf_fn;
    p.tf_user = &mt;
    p.specimen = specimen;
    p.seed = seed;
    ema_status st = synth_write_session(dir, &p, &err);
    mdl_free(mt.model);
    if (st) {
        printf("# session_gen: %s: %s\n", err.file, err.message);
        return -1;
    }
    return 0;
}

int run_status(const char *cmdline)
{
    int rc = system(cmdline);
    if (rc == -1 || !WIFEXITED(rc))
        return -1;
    return WEXITSTATUS(rc);
}
