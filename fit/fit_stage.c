/* fit_stage.c - the fit stage: inputs, calibration of the baseline,
 * fit.json (written and read in fit_json.c), the Table 2 text. */
#include "fit_stage.h"

#include "ema_pool.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

fit_stage_params fit_stage_default_params(void)
{
    fit_stage_params p = {.calib = fit_calib_default_params(), .max_lines = 120};
    /* the calibration is multimodal (a tenth of the synthetic sessions have
     * no good basin within three starts): screen twelve starts for ten
     * iterations and take the best two to the end */
    p.calib.lsq.n_starts = 12;
    p.calib.lsq.n_polish = 2;
    p.calib.lsq.screen_iter = 10;
    /* Levenberg's scaling: u is already box-normalised, so a ball in u
     * treats every parameter alike.  With More's (GSL's default: column
     * norms, the largest seen so far) the steps along the many weak
     * directions of the 31-parameter model shrank: GP-001's calibration
     * crept 100 iterations a round and ended where rounding sent it (cost
     * 61.37 on the reference BLAS, 65.42 on OpenBLAS); with the ball both
     * reach 61.37259 (from the rigid-leg start), in 27 % fewer evaluations.
     * The diagnosis keeps More's: its refits start at this optimum, and
     * there the ball reached higher costs in its 50 iterations. */
    p.calib.lsq.unit_scaling = 1;
    return p;
}

static void note(const fit_stage_params *p, const char *line)
{
    if (p->progress)
        p->progress(line, p->progress_user);
}

/* The nuisance geometry has two families of start far apart: the paper's
 * convention (each leg bounces as one on a vertical joint: every value 0)
 * and a rigid link pivoting at a rotational coxa with its mass spread
 * along it (pivot 1, lever 1, coupling 1/2, a uniform link).  The
 * multistart's spread (a quarter of a linear box) does not cross from one
 * basin to the other, and a spider may sit near either. */
static void rigid_link_start(mdl_model *m)
{
    static const struct {
        mdl_part_role part;
        mdl_quantity q;
        double v;
    } link[] = {{MDL_ROLE_LEG, MDL_Q_PIVOT, 1.0},
                {MDL_ROLE_JOINT, MDL_Q_LEVER, 1.0},
                {MDL_ROLE_LEG, MDL_Q_COUPLING, 0.5}};
    for (size_t k = 0; k < sizeof link / sizeof *link; k++) {
        mdl_role r = mdl_role_make(link[k].part, link[k].q, MDL_DOF_BOUNCE, -1, -1);
        int j = mdl_param_find_role(m, &r);
        if (j >= 0)
            mdl_param_set(m, j, link[k].v, NULL);
    }
}

/* One calibration of a new baseline from the inputs, started from the
 * convention or from a rigid link. */
static ema_status calibrate(const fit_inputs *in, const fit_data *d, const fit_calib_params *cp,
                            int rigid, mdl_model **m, fit_calib **c, const fit_calib_result **r,
                            ema_error *err)
{
    mdl_spider_options o;
    mdl_spider_default_options(&o);
    ema_status st = fit_inputs_model(in, &o, m, err);
    if (st == EMA_OK && rigid)
        rigid_link_start(*m);
    if (st == EMA_OK)
        st = fit_calib_create(*m, d, cp, c, err);
    if (st == EMA_OK)
        st = fit_calib_run(*c, r, err);
    return st;
}

/* The two families are independent fits: they run side by side on the
 * pool (each one's starts then run in turn on its thread; the pairing
 * rounds of each run one start, so one fit alone would leave a core idle
 * for most of its time).  A fit's result does not depend on the number of
 * threads, so neither does the choice between them.  The rigid family's
 * progress lines are kept and passed on after the convention's, so the log
 * reads as when they ran one after the other. */
typedef struct {
    const fit_inputs *in;
    const fit_data *d;
    fit_calib_params cp;
    int rigid;
    mdl_model *m;
    fit_calib *c;
    const fit_calib_result *r;
    ema_status st;
    ema_error err;
    char *log; /* progress lines held back, each ending in '\n' */
    size_t len, cap;
} family;

static void family_hold(const char *line, void *user)
{
    family *f = user;
    size_t n = strlen(line) + 1;
    if (f->len + n + 1 > f->cap) {
        size_t cap = 2 * (f->len + n + 1) + 4096;
        char *nl = realloc(f->log, cap);
        if (!nl)
            return; /* a progress line lost, not a result */
        f->log = nl, f->cap = cap;
    }
    memcpy(f->log + f->len, line, n - 1);
    f->log[f->len + n - 1] = '\n';
    f->len += n;
    f->log[f->len] = '\0';
}

static void family_task(int i, void *user)
{
    family *f = (family *)user + i;
    f->st = calibrate(f->in, f->d, &f->cp, f->rigid, &f->m, &f->c, &f->r, &f->err);
}

ema_status fit_stage_run(const char *out_dir, const char *session_dir, const fit_stage_params *sp,
                         ema_error *err)
{
    fit_stage_params p = sp ? *sp : fit_stage_default_params();
    if (!p.calib.lsq.progress) {
        p.calib.lsq.progress = p.progress;
        p.calib.lsq.progress_user = p.progress_user;
    }
    fit_inputs in;
    ema_status st = fit_inputs_load(out_dir, session_dir, 0, p.max_lines, &in, err);
    if (st)
        return st;
    char line[512];
    snprintf(line, sizeof line,
             "fit: %d points, %d identified modes, %d lines in %.0f-%.0f Hz, mass %s", in.npoint,
             in.nmode, in.nfreq, in.band_hz[0], in.band_hz[1],
             in.mass_kg > 0 ? "constrained" : "free (no mass_g)");
    note(&p, line);
    mdl_model *m = NULL, *m2 = NULL;
    fit_calib *c = NULL, *c2 = NULL;
    fit_result *res = NULL;
    json_t *root = NULL;
    fit_data d;
    fit_inputs_data(&in, in.H, &d);
    /* half the starts from each family of geometry; the lower cost wins */
    fit_calib_params half = p.calib;
    half.lsq.n_starts = (p.calib.lsq.n_starts + 1) / 2;
    const fit_calib_result *r, *r2;
    family fam[2];
    memset(fam, 0, sizeof fam);
    for (int k = 0; k < 2; k++) {
        fam[k].in = &in, fam[k].d = &d, fam[k].cp = half, fam[k].rigid = k;
        ema_error_clear(&fam[k].err);
    }
    if (half.lsq.progress)
        fam[1].cp.lsq.progress = family_hold, fam[1].cp.lsq.progress_user = &fam[1];
    note(&p, "fit: starts from the paper's leg geometry");
    ema_pool_run(2, family_task, fam);
    m = fam[0].m, c = fam[0].c, r = fam[0].r;
    m2 = fam[1].m, c2 = fam[1].c, r2 = fam[1].r;
    if (fam[0].st == EMA_OK) {
        note(&p, "fit: starts from rigid legs pivoting at their coxae");
        for (char *l = fam[1].log, *e; l && (e = strchr(l, '\n')); l = e + 1) {
            *e = '\0';
            half.lsq.progress(l, half.lsq.progress_user);
        }
    }
    free(fam[1].log);
    for (int k = 0; k < 2; k++)
        if (fam[k].st != EMA_OK) {
            st = fam[k].st;
            if (err)
                *err = fam[k].err;
            goto out;
        }
    snprintf(line, sizeof line, "fit: cost %.6g from the paper's geometry, %.6g from rigid legs",
             r->lsq.cost, r2->lsq.cost);
    note(&p, line);
    if (r2->lsq.cost < r->lsq.cost) {
        fit_calib *tc = c;
        mdl_model *tm = m;
        c = c2, m = m2, r = r2;
        c2 = tc, m2 = tm;
    }
    if (r->ident_status != EMA_OK) {
        snprintf(line, sizeof line, "fit: identifiability: %.400s", r->ident_message);
        note(&p, line);
    }
    for (int k = 0; k < r->nfree; k++)
        if (r->bound_material[k]) {
            snprintf(line, sizeof line, "fit: CALIBRATION FAILURE: %s ended on its %s bound",
                     mdl_param_info(m, r->free_index[k])->name,
                     r->on_bound[k] < 0 ? "lower" : "upper");
            note(&p, line);
        }
    if ((st = fit_result_make(r, &in, m, &p, &res, err)) != EMA_OK)
        goto out;
    ema_json_guard g = {0};
    if (!(root = fit_result_json(res, &g))) {
        st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for fit.json");
        goto out;
    }
    char path[EMA_PATH_MAX];
    if ((st = ema_path_join(path, sizeof path, out_dir, "fit.json", err)) == EMA_OK)
        st = ema_json_write(root, &g, path, err);
out:
    json_decref(root);
    fit_result_free(res);
    fit_calib_free(c);
    fit_calib_free(c2);
    mdl_free(m);
    mdl_free(m2);
    fit_inputs_free(&in);
    return st;
}

ema_status fit_stage_table(const char *out_dir, char **out, ema_error *err)
{
    char path[EMA_PATH_MAX];
    fit_result *r = NULL;
    ema_status st = ema_path_join(path, sizeof path, out_dir, "fit.json", err);
    if (st == EMA_OK)
        st = fit_result_read(path, &r, err);
    if (st == EMA_OK)
        st = fit_result_table(r, out, err);
    fit_result_free(r);
    return st;
}
