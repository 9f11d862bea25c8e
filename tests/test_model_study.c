/* test_model_study.c - the parametric studies: every study writes a whole
 * CSV and script; the unchanged case equals a direct evaluation; changing
 * one leg of the symmetric model equals the asymmetric model with only that
 * leg changed; single-leg inputs add up to equal input; bad calls; and,
 * when EMA_BIN is set, `ema study` draws a PNG and leaves nothing behind
 * when gnuplot fails. */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include "harness.h"
#include "lib/tmpdir.h"
#include "model.h"
#include "study.h"

static const double two_pi = 6.283185307179586;

typedef struct {
    int ncol, nrow;
    double *v; /* [nrow][ncol] */
} table;

/* Numbers of a CSV with one header line; ncol from the header. */
static int read_csv(const char *path, table *t)
{
    char *s = tmpdir_slurp(path);
    if (!s)
        return -1;
    t->ncol = 1;
    char *p = s;
    for (; *p && *p != '\n'; p++)
        t->ncol += *p == ',';
    int lines = 0;
    for (char *q = p; *q; q++)
        lines += *q == '\n';
    t->nrow = lines - 1;
    t->v = malloc(sizeof *t->v * (size_t)(t->nrow > 0 ? t->nrow : 1) * t->ncol);
    int ok = t->v != NULL && *p == '\n';
    p++;
    for (int r = 0; ok && r < t->nrow; r++)
        for (int c = 0; ok && c < t->ncol; c++) {
            char *end;
            t->v[(size_t)r * t->ncol + c] = strtod(p, &end);
            ok = end != p && isfinite(t->v[(size_t)r * t->ncol + c]) &&
                 *end == (c + 1 < t->ncol ? ',' : '\n');
            p = end + 1;
        }
    free(s);
    return ok ? 0 : -1;
}

static double complex cell(const table *t, int row, int cas, int dof, int ndof)
{
    int col = 1 + 2 * (cas * ndof + dof);
    double a = t->v[(size_t)row * t->ncol + col], ph = t->v[(size_t)row * t->ncol + col + 1];
    return a * cexp(I * ph * two_pi / 360.0);
}

static mdl_model *spider(int asym)
{
    mdl_spider_params p;
    mdl_spider_options o;
    mdl_spider_default_params(&p);
    mdl_spider_default_options(&o);
    o.asymmetric = asym;
    ema_error e;
    mdl_model *m = NULL;
    mdl_spider_create(&p, &o, &m, &e);
    return m;
}

int main(void)
{
    th_seed("test_model_study", 1);
    char dir[256], path[512];
    if (tmpdir_make("test_model_study", dir, sizeof dir)) {
        CHECK(0, "mkdtemp");
        return th_done();
    }
    mdl_model *m = spider(0);
    int nd = mdl_ndof(m);
    mdl_study_params sp;
    mdl_study_default_params(&sp);
    sp.df_hz = 10.0;
    int nf = 19, nstudy = 0;
    ema_error e;
    for (int i = 0; mdl_study_get(i); i++, nstudy++) {
        const char *nm = mdl_study_get(i)->name;
        char script[512];
        CHECK(mdl_study_run(nm, m, &sp, dir, script, sizeof script, &e) == EMA_OK,
              "study %s runs", nm);
        snprintf(path, sizeof path, "%s/%s.csv", dir, nm);
        table t = {0, 0, NULL};
        int ok = read_csv(path, &t) == 0;
        CHECK(ok && t.nrow == nf && (t.ncol - 1) % (2 * nd) == 0,
              "%s.csv: %d lines, f + |T|, phase per case and DOF (%d x %d)", nm, nf, t.nrow,
              t.ncol);
        snprintf(path, sizeof path, "%s/%s.gp", dir, nm);
        char *gp = tmpdir_slurp(path);
        CHECK(gp && strstr(gp, "pngcairo") && strstr(gp, "multiplot") && !strcmp(script, path),
              "%s.gp: a pngcairo multiplot script", nm);
        free(gp);
        free(t.v);
    }
    CHECK(tmpdir_count(dir) == 2 * nstudy, "exactly one CSV and one script per study");
    /* the unchanged case (x1) and the asymmetric equivalent of x4 */
    double f[19];
    for (int i = 0; i < nf; i++)
        f[i] = 20 + 10 * i;
    static double complex direct[19 * 40];
    mdl_input in;
    mdl_input_point_source_default(&in);
    in.ref_ground = mdl_ground_find(m, "lf1");
    mdl_transmissibility(m, &in, nf, f, direct, NULL, &e);
    snprintf(path, sizeof path, "%s/leg-stiffness.csv", dir);
    table t = {0, 0, NULL};
    if (read_csv(path, &t) == 0) {
        double d = 0;
        for (int k = 0; k < nd; k++)
            for (int i = 0; i < nf; i++)
                d = fmax(d, cabs(cell(&t, i, 2, k, nd) - direct[k * nf + i]) /
                                cabs(direct[k * nf + i]));
        CHECK(d < 1e-5, "leg-stiffness x1 equals the point-source FRFs referred to lf1 (%.2g)",
              d);
        mdl_model *a = spider(1);
        int pk = mdl_param_find(a, "k_leg_lr2");
        mdl_param_set(a, pk, 4 * mdl_param_get(a, pk), &e);
        mdl_transmissibility(a, &in, nf, f, direct, NULL, &e);
        d = 0;
        for (int k = 0; k < nd; k++)
            for (int i = 0; i < nf; i++)
                d = fmax(d, cabs(cell(&t, i, 4, k, nd) - direct[k * nf + i]) /
                                cabs(direct[k * nf + i]));
        CHECK(d < 1e-5, "leg-stiffness x4 changes lr2 alone, not its mirror rr2 (%.2g)", d);
        mdl_free(a);
    }
    free(t.v);
    snprintf(path, sizeof path, "%s/single-leg.csv", dir);
    if (read_csv(path, &t) == 0) {
        mdl_input_default(&in);
        mdl_transmissibility(m, &in, nf, f, direct, NULL, &e);
        double d = 0;
        for (int k = 0; k < nd; k++)
            for (int i = 0; i < nf; i++) {
                double complex s = 0;
                double scale = 0;
                for (int c = 0; c < 8; c++) {
                    s += cell(&t, i, c, k, nd);
                    scale += cabs(cell(&t, i, c, k, nd));
                }
                /* relative to the terms: roll cancels to zero under equal input */
                d = fmax(d, cabs(s - direct[k * nf + i]) / scale);
            }
        CHECK(d < 1e-5, "the eight single-leg cases add up to equal input (%.2g)", d);
    }
    free(t.v);
    CHECK(mdl_study_run("no-such-study", m, &sp, dir, NULL, 0, &e) == EMA_EARG,
          "an unknown study is refused");
    sp.df_hz = -1;
    CHECK(mdl_study_run("body-mass", m, &sp, dir, NULL, 0, &e) == EMA_EARG,
          "a negative line spacing is refused");
    mdl_study_default_params(&sp);
    sp.df_hz = 10;
    /* a model that is not a spider has no lf1 contact */
    mdl_desc *d = mdl_desc_create();
    mdl_param pp;
    memset(&pp, 0, sizeof pp);
    snprintf(pp.name, sizeof pp.name, "m");
    pp.value = 1;
    pp.lo = 0.1;
    pp.hi = 10;
    pp.log_scale = 1;
    int pm, mi;
    mdl_desc_add_param(d, &pp, &pm, &e);
    mdl_mass ms;
    memset(&ms, 0, sizeof ms);
    snprintf(ms.name, sizeof ms.name, "mass");
    ms.p_m = pm;
    mdl_desc_add_mass(d, &ms, &mi, &e);
    mdl_connector c;
    memset(&c, 0, sizeof c);
    snprintf(c.name, sizeof c.name, "spring");
    c.a.kind = MDL_AT_MASS;
    c.a.index = mi;
    c.b.kind = MDL_AT_GROUND;
    c.p_k = pm;
    c.p_c = c.p_eta = c.p_cfrac = c.p_alpha = -1;
    c.p_phase_slope = c.p_phase_curve = c.p_damper_slope = c.p_damper_curve = -1;
    mdl_desc_add_connector(d, &c, NULL, &e);
    mdl_model *one = NULL;
    mdl_create(d, &one, &e);
    mdl_desc_free(d);
    CHECK(one && mdl_study_run("body-mass", one, &sp, dir, NULL, 0, &e) == EMA_EARG,
          "a study on a model without spider parts is refused: %s", e.message);
    mdl_free(one);
    mdl_free(m);
    CHECK(tmpdir_remove(dir) == 0, "scratch folder removed");

    const char *ema = getenv("EMA_BIN");
    if (ema && *ema && system("gnuplot --version >/dev/null 2>&1") == 0) {
        tmpdir_make("test_model_study_cli", dir, sizeof dir);
        char cmd[2048];
        snprintf(cmd, sizeof cmd, "%s -q study wave-speed --df 5 -o %s/out", ema, dir);
        int rc = system(cmd);
        snprintf(path, sizeof path, "%s/out/wave-speed.png", dir);
        struct stat stt;
        CHECK(rc == 0 && stat(path, &stt) == 0 && stt.st_size > 1000,
              "ema study wave-speed draws wave-speed.png");
        snprintf(cmd, sizeof cmd,
                 "EMA_GNUPLOT=false %s -q study body-mass --df 5 -o %s/bad 2>/dev/null", ema,
                 dir);
        rc = system(cmd);
        snprintf(path, sizeof path, "%s/bad", dir);
        CHECK(WIFEXITED(rc) && WEXITSTATUS(rc) == 1 && tmpdir_count(path) == 2,
              "a failing gnuplot: exit 1, CSV and script kept, no PNG or temporary left");
        snprintf(cmd, sizeof cmd, "%s study no-such -o %s/x 2>/dev/null", ema, dir);
        rc = system(cmd);
        CHECK(WIFEXITED(rc) && WEXITSTATUS(rc) == 2, "an unknown study name: exit 2");
        snprintf(cmd, sizeof cmd, "%s study --list | grep -c . > %s/list.txt", ema, dir);
        rc = system(cmd);
        snprintf(path, sizeof path, "%s/list.txt", dir);
        char *ls = tmpdir_slurp(path);
        CHECK(rc == 0 && ls && atoi(ls) == nstudy, "ema study --list lists %d studies", nstudy);
        free(ls);
        snprintf(cmd, sizeof cmd, "%s model write %s/split.json --split --law hysteretic && "
                                  "%s -q study leg-span --df 5 --model %s/split.json -o %s/s",
                 ema, dir, ema, dir, dir);
        CHECK(system(cmd) == 0, "ema study --model reads a written model (split, hysteretic)");
        tmpdir_remove(dir);
    } else {
        TH_SKIP("command-line checks: EMA_BIN unset or no gnuplot");
    }
    return th_done();
}
