/* study.c - the paper's parametric studies (section 4.2) on a spider model.
 *
 * Design.  A study is a list of cases; each case is a copy of the model
 * with one change (a parameter scaled, a claw moved, the input or the wave
 * speed changed), evaluated by mdl_transmissibility on every DOF.  Changing
 * one leg of a symmetric model first unties that leg: its connector gets a
 * parameter of its own (a copy of the shared one), so the mirrored leg
 * keeps its value, as in the paper's figures 6-8 and 10.
 * The input follows the paper: single-leg input for figure 4; the point
 * source of table 3 for the others, the transmissibilities referred to the
 * plate motion under leg lf1 ("from leg lf1 input", section 4.2.2).
 * The study factors are chosen to show the trends of the figures; the
 * paper's own values are in its supplement, which is not at hand.
 */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "atomic_file.h"
#include "model_impl.h"
#include "study.h"

static const double two_pi = 6.283185307179586;

typedef enum {
    ST_SINGLE,   /* each leg's single input */
    ST_PARAM,    /* scale a parameter (of one leg: untied first) */
    ST_ANGLE,    /* rotate a claw about its joint, degrees anticlockwise */
    ST_SPAN,     /* scale the joint-claw distance */
    ST_SPEED     /* wave speed, m/s */
} study_kind;

typedef struct {
    mdl_study_info info;
    study_kind kind;
    const char *param;   /* ST_PARAM: parameter (symmetric name) or connector field */
    const char *leg;     /* leg whose part varies, or NULL */
    int nval;
    double val[8];
} study_def;

static const study_def studies[] = {
    {{"single-leg", "one leg as the only input, each in turn (figure 4 is DOF leg_lf1)"},
     ST_SINGLE, NULL, NULL, 8, {0}},
    {{"body-mass", "body mass m_body x0.5..x1.5, point source (figure 5)"},
     ST_PARAM, "m_body", NULL, 5, {0.5, 0.75, 1.0, 1.25, 1.5}},
    {{"pitch-inertia", "pitch inertia i_pitch x0.5..x1.5, point source (figure S4)"},
     ST_PARAM, "i_pitch", NULL, 5, {0.5, 0.75, 1.0, 1.25, 1.5}},
    {{"leg-stiffness", "joint stiffness k of leg lr2 x0.25..x4, point source (figure 6)"},
     ST_PARAM, "k", "lr2", 5, {0.25, 0.5, 1.0, 2.0, 4.0}},
    {{"leg-damping", "joint damping c of leg lr2 x0.25..x4, point source (figure 7)"},
     ST_PARAM, "c", "lr2", 5, {0.25, 0.5, 1.0, 2.0, 4.0}},
    {{"leg-angle", "claw of leg rf2 turned -20..+20 deg about its joint, point source "
                   "(figure 8)"},
     ST_ANGLE, NULL, "rf2", 5, {-20, -10, 0, 10, 20}},
    {{"leg-span", "joint-claw distance of leg lf2 x0.8..x1.2, point source (figure 10)"},
     ST_SPAN, NULL, "lf2", 5, {0.8, 0.9, 1.0, 1.1, 1.2}},
    {{"wave-speed", "wave speed V 10..160 m/s, point source (figure 11)"},
     ST_SPEED, NULL, NULL, 6, {10, 20, 40, 60, 80, 160}},
};
enum { NSTUDY = (int)(sizeof studies / sizeof studies[0]) };

/* Paper order of the single-leg inputs in figure 4. */
static const char *const single_order[8] = {"rf1", "rf2", "rr2", "rr1",
                                            "lf1", "lf2", "lr2", "lr1"};

const mdl_study_info *mdl_study_get(int i)
{
    return i >= 0 && i < NSTUDY ? &studies[i].info : NULL;
}

int mdl_study_find(const char *name)
{
    for (int i = 0; i < NSTUDY; i++)
        if (!strcmp(studies[i].info.name, name))
            return i;
    return -1;
}

void mdl_study_default_params(mdl_study_params *sp)
{
    sp->f_lo_hz = 20.0;
    sp->f_hi_hz = 200.0;
    sp->df_hz = 0.25;
    sp->png_width = 1800;
    sp->png_height = 1250;
}

/* A copy of m in which field ("k" or "c") of connector cname has a
 * parameter of its own; *pidx receives it. */
static mdl_model *untie(const mdl_model *m, const char *cname, const char *field, int *pidx,
                        ema_error *err)
{
    int ic = mdl_connector_find(m, cname);
    if (ic < 0) {
        ema_error_set(err, EMA_EARG, NULL, 0, "the model has no connector %s", cname);
        return NULL;
    }
    mdl_desc d;
    if (mdl_desc_copy_into(&d, &m->d, err))
        return NULL;
    mdl_connector *c = &d.conn[ic];
    int *slot = !strcmp(field, "k") ? &c->p_k : &c->p_c;
    if (*slot < 0) {
        mdl_desc_clear(&d);
        ema_error_set(err, EMA_EARG, NULL, 0, "connector %s has no %s", cname, field);
        return NULL;
    }
    mdl_param p = d.param[*slot];
    int shared = 0;
    for (int i = 0; i < d.nconn; i++) {
        const mdl_connector *o = &d.conn[i];
        shared += (!strcmp(field, "k") ? o->p_k : o->p_c) == *slot;
    }
    mdl_model *out = NULL;
    if (shared > 1) {
        char nm[MDL_NAME_MAX + 8];
        snprintf(nm, sizeof nm, "%s_%s_own", field, cname);
        snprintf(p.name, sizeof p.name, "%.*s", MDL_NAME_MAX - 1, nm);
        int ni;
        if (mdl_desc_add_param(&d, &p, &ni, err)) {
            mdl_desc_clear(&d);
            return NULL;
        }
        c = &d.conn[ic];
        slot = !strcmp(field, "k") ? &c->p_k : &c->p_c;
        *slot = ni;
    }
    *pidx = *slot;
    mdl_create(&d, &out, err);
    mdl_desc_clear(&d);
    return out;
}

/* The body anchor of joint_<leg> and the ground anchor of ground_<leg>. */
static ema_status leg_geometry(const mdl_model *m, const char *leg, int *gconn, int *gend,
                               double joint[2], ema_error *err)
{
    char nm[MDL_NAME_MAX];
    snprintf(nm, sizeof nm, "joint_%s", leg);
    int j = mdl_connector_find(m, nm);
    snprintf(nm, sizeof nm, "ground_%s", leg);
    int g = mdl_connector_find(m, nm);
    if (j < 0 || g < 0)
        return ema_error_set(err, EMA_EARG, NULL, 0,
                             "the model has no joint_%s or ground_%s connector", leg, leg);
    const mdl_connector *cj = &m->d.conn[j], *cg = &m->d.conn[g];
    const mdl_anchor *ab = cj->a.kind == MDL_AT_BODY ? &cj->a : &cj->b;
    joint[0] = ab->x_m;
    joint[1] = ab->y_m;
    *gconn = g;
    *gend = cg->a.kind == MDL_AT_GROUND ? 0 : 1;
    return EMA_OK;
}

static void case_label(const study_def *s, int c, char *out, size_t n)
{
    switch (s->kind) {
    case ST_SINGLE: snprintf(out, n, "input %s", single_order[c]); break;
    case ST_PARAM: snprintf(out, n, "%s%s%s x%g", s->param, s->leg ? " " : "",
                            s->leg ? s->leg : "", s->val[c]); break;
    case ST_ANGLE: snprintf(out, n, "%s angle %+g deg", s->leg, s->val[c]); break;
    case ST_SPAN: snprintf(out, n, "%s span x%g", s->leg, s->val[c]); break;
    case ST_SPEED: snprintf(out, n, "V %g m/s", s->val[c]); break;
    }
}

/* Transmissibilities of case c into t [ndof][nf]. */
static ema_status run_case(const study_def *s, int c, const mdl_model *m, int nf,
                           const double *f, double complex *t, ema_error *err)
{
    mdl_input in;
    mdl_input_point_source_default(&in);
    in.ref_ground = mdl_ground_find(m, "lf1");
    if (in.ref_ground < 0)
        return ema_error_set(err, EMA_EARG, NULL, 0, "the model has no ground contact lf1");
    mdl_model *x = NULL;
    ema_status st = EMA_OK;
    switch (s->kind) {
    case ST_SINGLE:
        mdl_input_default(&in);
        in.kind = MDL_IN_SINGLE;
        in.ground = mdl_ground_find(m, single_order[c]);
        if (in.ground < 0)
            return ema_error_set(err, EMA_EARG, NULL, 0, "the model has no ground contact %s",
                                 single_order[c]);
        st = mdl_copy(m, &x, err);
        break;
    case ST_PARAM: {
        int pi;
        if (s->leg) {
            char cn[MDL_NAME_MAX];
            snprintf(cn, sizeof cn, "joint_%s", s->leg);
            x = untie(m, cn, s->param, &pi, err);
        } else {
            pi = mdl_param_find(m, s->param);
            if (pi < 0)
                return ema_error_set(err, EMA_EARG, NULL, 0, "the model has no parameter %s",
                                     s->param);
            st = mdl_copy(m, &x, err);
        }
        if (x)
            st = mdl_param_set(x, pi, mdl_param_get(x, pi) * s->val[c], err);
        break;
    }
    case ST_ANGLE:
    case ST_SPAN: {
        int g = -1, end = 0;
        double jo[2] = {0, 0};
        if ((st = leg_geometry(m, s->leg, &g, &end, jo, err)))
            return st;
        st = mdl_copy(m, &x, err);
        if (!x)
            break;
        const mdl_connector *cg = mdl_connector_info(x, g);
        const mdl_anchor *ga = end ? &cg->b : &cg->a;
        double dx = ga->x_m - jo[0], dy = ga->y_m - jo[1];
        double nx, ny;
        if (s->kind == ST_ANGLE) {
            double a = s->val[c] * two_pi / 360.0;
            nx = jo[0] + cos(a) * dx - sin(a) * dy;
            ny = jo[1] + sin(a) * dx + cos(a) * dy;
        } else {
            nx = jo[0] + s->val[c] * dx;
            ny = jo[1] + s->val[c] * dy;
        }
        st = mdl_connector_move(x, g, end, nx, ny, err);
        break;
    }
    case ST_SPEED:
        in.v_mps = s->val[c];
        st = mdl_copy(m, &x, err);
        break;
    }
    if (!x) /* untie() says why in err */
        return st != EMA_OK ? st : err && err->code ? err->code : EMA_ENOMEM;
    if (!st)
        st = mdl_transmissibility(x, &in, nf, f, t, NULL, err);
    mdl_free(x);
    return st;
}

/* A gnuplot single-quoted string (a quote inside is doubled). */
static void gp_quoted(FILE *fp, const char *s)
{
    fputc('\'', fp);
    for (; *s; s++) {
        if (*s == '\'')
            fputc('\'', fp);
        fputc(*s, fp);
    }
    fputc('\'', fp);
}

static ema_status write_script(FILE *fp, const study_def *s, const mdl_model *m,
                               const mdl_study_params *sp, const char *dir,
                               const double *fn, int nfn)
{
    int n = mdl_ndof(m);
    int cols = (int)ceil(sqrt((double)n * 1.4));
    int rows = (n + cols - 1) / cols;
    fprintf(fp, "# %s.gp - draws %s.png from %s.csv (run: gnuplot %s.gp; gnuplot -e\n"
                "# \"outfile='X.png'\" %s.gp draws X.png instead)\n",
            s->info.name, s->info.name, s->info.name, s->info.name, s->info.name);
    fprintf(fp, "set terminal pngcairo size %d,%d font ',9'\n", sp->png_width, sp->png_height);
    fprintf(fp, "if (!exists('outfile')) outfile = '%s.png'\n", s->info.name);
    fprintf(fp, "set output outfile\n");
    fprintf(fp, "cd ");
    gp_quoted(fp, dir);
    fprintf(fp, "\n");
    fprintf(fp, "set datafile separator ','\n");
    fprintf(fp, "set logscale y\nset grid\nset xrange [%g:%g]\n", sp->f_lo_hz, sp->f_hi_hz);
    fprintf(fp, "set termoption noenhanced\n");
    fprintf(fp, "set xlabel 'frequency (Hz)'\nset key font ',7' left bottom\n");
    for (int r = 0; r < nfn; r++)
        fprintf(fp, "set arrow from %.4f, graph 0 to %.4f, graph 1 nohead dt 2 lc 'gray'\n",
                fn[r], fn[r]);
    char title[256];
    snprintf(title, sizeof title, "%s: %s", s->info.name, s->info.summary);
    fprintf(fp, "set multiplot layout %d,%d title ", rows, cols);
    gp_quoted(fp, title);
    fprintf(fp, "\n");
    for (int d = 0; d < n; d++) {
        const char *dn = mdl_dof_name(m, d);
        fprintf(fp, "set title ");
        gp_quoted(fp, dn);
        fprintf(fp, "\nset ylabel '%s'\n",
                strstr(dn, "_pitch") || strstr(dn, "_roll") ? "|T| (rad/m)" : "|T|");
        fprintf(fp, "plot ");
        for (int c = 0; c < s->nval; c++) {
            char lab[64];
            case_label(s, c, lab, sizeof lab);
            int col = 2 + 2 * (c * n + d);
            fprintf(fp, "%s'%s.csv' skip 1 using 1:%d with lines lw 1.5 title ", c ? ", " : "",
                    s->info.name, col);
            gp_quoted(fp, lab);
        }
        fprintf(fp, "\n");
    }
    fprintf(fp, "unset multiplot\n");
    return ferror(fp) ? EMA_EIO : EMA_OK;
}

ema_status mdl_study_run(const char *name, const mdl_model *m, const mdl_study_params *sp,
                         const char *dir, char *script, size_t n, ema_error *err)
{
    int si = mdl_study_find(name);
    if (si < 0)
        return ema_error_set(err, EMA_EARG, NULL, 0, "unknown study '%s' (see --list)", name);
    if (!(sp->f_lo_hz > 0 && sp->f_hi_hz > sp->f_lo_hz && sp->df_hz > 0) ||
        (sp->f_hi_hz - sp->f_lo_hz) / sp->df_hz > 1e6)
        return ema_error_set(err, EMA_EARG, NULL, 0, "bad study band %g..%g Hz step %g",
                             sp->f_lo_hz, sp->f_hi_hz, sp->df_hz);
    const study_def *s = &studies[si];
    int nd = mdl_ndof(m);
    int nf = (int)floor((sp->f_hi_hz - sp->f_lo_hz) / sp->df_hz + 1e-9) + 1;
    double *f = malloc(sizeof *f * nf);
    double complex *t = malloc(sizeof *t * (size_t)s->nval * nd * nf);
    mdl_mode *modes = malloc(sizeof *modes * nd);
    ema_status st = EMA_OK;
    if (!f || !t || !modes) {
        st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory");
        goto done;
    }
    for (int i = 0; i < nf; i++)
        f[i] = sp->f_lo_hz + i * sp->df_hz;
    for (int c = 0; c < s->nval && !st; c++)
        st = run_case(s, c, m, nf, f, t + (size_t)c * nd * nf, err);
    if (st)
        goto done;
    /* natural frequencies of the original model, for the dashed lines */
    mdl_model *orig = NULL;
    int nm = 0;
    if ((st = mdl_copy(m, &orig, err)) || (st = mdl_modes(orig, &nm, modes, NULL, NULL, err))) {
        mdl_free(orig);
        goto done;
    }
    mdl_free(orig);
    double fn[64];
    int nfn = 0;
    for (int r = 0; r < nm && nfn < 64; r++)
        if (modes[r].f_hz >= sp->f_lo_hz && modes[r].f_hz <= sp->f_hi_hz)
            fn[nfn++] = modes[r].f_hz;
    if ((st = ema_mkdir_p(dir, err)))
        goto done;
    char csvp[EMA_PATH_MAX], gpp[EMA_PATH_MAX], fname[300];
    snprintf(fname, sizeof fname, "%s.csv", s->info.name);
    if ((st = ema_path_join(csvp, sizeof csvp, dir, fname, err)))
        goto done;
    snprintf(fname, sizeof fname, "%s.gp", s->info.name);
    if ((st = ema_path_join(gpp, sizeof gpp, dir, fname, err)))
        goto done;
    ema_atomic_file af[2];
    if ((st = ema_atomic_open(&af[0], csvp, err)))
        goto done;
    if ((st = ema_atomic_open(&af[1], gpp, err))) {
        ema_atomic_abort(&af[0]);
        goto done;
    }
    FILE *fp = af[0].fp;
    fprintf(fp, "f_hz");
    for (int c = 0; c < s->nval; c++) {
        char lab[64];
        case_label(s, c, lab, sizeof lab);
        for (int d = 0; d < nd; d++)
            fprintf(fp, ",%s:%s:abs,%s:%s:phase_deg", lab, mdl_dof_name(m, d), lab,
                    mdl_dof_name(m, d));
    }
    fputc('\n', fp);
    int finite = 1;
    for (int i = 0; i < nf; i++) {
        fprintf(fp, "%.6g", f[i]);
        for (int c = 0; c < s->nval; c++)
            for (int d = 0; d < nd; d++) {
                double complex v = t[((size_t)c * nd + d) * nf + i];
                finite &= isfinite(creal(v)) && isfinite(cimag(v));
                fprintf(fp, ",%.8g,%.6g", cabs(v), carg(v) * 360.0 / two_pi);
            }
        fputc('\n', fp);
    }
    if (!finite) {
        ema_atomic_abort(&af[0]);
        ema_atomic_abort(&af[1]);
        st = ema_error_set(err, EMA_ENUMERIC, csvp, 0, "non-finite transmissibility");
        goto done;
    }
    if (ferror(fp) || write_script(af[1].fp, s, m, sp, dir, fn, nfn)) {
        ema_atomic_abort(&af[0]);
        ema_atomic_abort(&af[1]);
        st = ema_error_set(err, EMA_EIO, csvp, 0, "cannot write");
        goto done;
    }
    if ((st = ema_atomic_commit_all(af, 2, err)))
        goto done;
    if (script)
        snprintf(script, n, "%s", gpp);
done:
    free(f);
    free(t);
    free(modes);
    return st;
}
