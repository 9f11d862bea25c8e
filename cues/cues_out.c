/* cues_out.c - the cues stage on an output folder: its models, the
 * baseline's variations, and the files cues.json, cues.csv, cues_acuity.gp
 * and cues_legs.gp written as one group commit (cues_stage.h). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "atomic_file.h"
#include "cues_stage.h"
#include "diag.h"
#include "ema_text.h"
#include "json_in.h"
#include "model.h"

/* ------------------------------------------------------------------ */
/* The baseline's variations (the paper's studies of leg span, joint
 * stiffness and body mass, applied to every leg at once)               */

typedef struct {
    cues_vary what;
    const char *word;
    double factor;
} variation;

static const variation variations[] = {
    {CUES_VARY_LEG_SPAN, "leg-span", 0.8},        {CUES_VARY_LEG_SPAN, "leg-span", 1.2},
    {CUES_VARY_JOINT_STIFFNESS, "joint-stiffness", 0.5},
    {CUES_VARY_JOINT_STIFFNESS, "joint-stiffness", 2.0},
    {CUES_VARY_BODY_MASS, "body-mass", 0.5},      {CUES_VARY_BODY_MASS, "body-mass", 2.0},
};
enum { NVARIATION = (int)(sizeof variations / sizeof variations[0]) };

/* Scale every parameter of part and quantity q (any pair, leg, motion). */
static ema_status scale_params(mdl_model *m, mdl_part_role part, mdl_quantity q, double f,
                               ema_error *err)
{
    for (int i = 0; i < mdl_nparam(m); i++) {
        const mdl_param *p = mdl_param_info(m, i);
        if (p->role.part == part && p->role.quantity == q)
            EMA_TRY(mdl_param_set(m, i, p->value * f, err));
    }
    return EMA_OK;
}

/* Every claw moved along its leg so that its distance from the joint is f
 * times what it was. */
static ema_status scale_span(mdl_model *m, double f, ema_error *err)
{
    for (int leg = 0; leg < MDL_NLEG; leg++) {
        char nm[MDL_NAME_MAX];
        snprintf(nm, sizeof nm, "joint_%s", mdl_leg_names[leg]);
        int j = mdl_connector_find(m, nm);
        snprintf(nm, sizeof nm, "ground_%s", mdl_leg_names[leg]);
        int g = mdl_connector_find(m, nm);
        if (j < 0 || g < 0)
            return ema_error_set(err, EMA_EARG, NULL, 0, "cues: the model has no %s", nm);
        const mdl_connector *cj = mdl_connector_info(m, j), *cg = mdl_connector_info(m, g);
        const mdl_anchor *b = cj->a.kind == MDL_AT_BODY ? &cj->a : &cj->b;
        int end = cg->a.kind == MDL_AT_GROUND ? 0 : 1;
        const mdl_anchor *c = end ? &cg->b : &cg->a;
        EMA_TRY(mdl_connector_move(m, g, end, b->x_m + f * (c->x_m - b->x_m),
                                        b->y_m + f * (c->y_m - b->y_m), err));
    }
    return EMA_OK;
}

static ema_status vary_model(const mdl_model *base, const variation *v, mdl_model **out,
                             ema_error *err)
{
    EMA_TRY(mdl_copy(base, out, err));
    ema_status st = EMA_OK;
    switch (v->what) {
    case CUES_VARY_LEG_SPAN: st = scale_span(*out, v->factor, err); break;
    case CUES_VARY_JOINT_STIFFNESS:
        st = scale_params(*out, MDL_ROLE_JOINT, MDL_Q_STIFFNESS, v->factor, err);
        break;
    default:
        for (mdl_part_role r = MDL_ROLE_BODY; r <= MDL_ROLE_ABD && !st; r++)
            st = scale_params(*out, r, MDL_Q_MASS, v->factor, err);
    }
    if (st) {
        mdl_free(*out);
        *out = NULL;
    }
    return st;
}

/* ------------------------------------------------------------------ */
/* Files                                                               */

static const char *const leg_letters = "ABCDEFGH";

static int write_csv(FILE *fp, const cues_file *f)
{
    fprintf(fp, "model,azimuth_deg,f_hz,leg,amplitude,phase_deg,delay_s,acuity_line_deg,"
                "acuity_deg\n");
    for (int m = 0; m < f->nmodel; m++) {
        const cues_model *cm = &f->model[m];
        for (int a = 0; a < CUES_NAZ; a++)
            for (int k = 0; k < f->nf; k++)
                for (int i = 0; i < MDL_NLEG; i++) {
                    size_t at = ((size_t)i * CUES_NAZ + a) * f->nf + k;
                    double ph = cm->phase_deg[at];
                    fprintf(fp, "%s,%g,%g,%c,%.6g,%.6g,%.6g,%.6g,%.6g\n", cm->name,
                            f->azimuth_deg[a], f->freq_hz[k], leg_letters[i], cm->amplitude[at],
                            ph, -ph / 360.0 / f->freq_hz[k], cm->acuity_line_deg[(size_t)a * f->nf + k],
                            cm->acuity_deg[a]);
                }
    }
    return ferror(fp) ? -1 : 0;
}

/* A model's name for a gnuplot title: our own words, but only plain
 * characters go into a script. */
static void plain(const char *s, char *out, size_t n)
{
    size_t j = 0;
    for (; *s && j + 1 < n; s++)
        out[j++] = (strchr(" .,+-_:", *s) || (*s >= '0' && *s <= '9') ||
                    (*s >= 'a' && *s <= 'z') || (*s >= 'A' && *s <= 'Z'))
                       ? *s
                       : '_';
    out[j] = 0;
}

/* Polar plot of every model's acuity: 0 deg (ahead) at the top, positive
 * azimuths (the spider's right) clockwise, as seen from above. */
static int write_acuity_gp(FILE *fp, const cues_file *f)
{
    fprintf(fp, "# cues_acuity.gp - the Cramer-Rao bound on the source's azimuth, per model\n"
                "if (!exists('outfile')) outfile = 'cues_acuity.png'\n"
                "set terminal pngcairo size 900,900 font ',11'\n"
                "set output outfile\n"
                "$acuity << EOD\n");
    for (int a = 0; a <= CUES_NAZ; a++) {
        fprintf(fp, "%g", a == CUES_NAZ ? 360.0 : f->azimuth_deg[a]);
        for (int m = 0; m < f->nmodel; m++)
            fprintf(fp, " %.6g", f->model[m].acuity_deg[a % CUES_NAZ]);
        fputc('\n', fp);
    }
    fprintf(fp, "EOD\n"
                "set polar\nset angles degrees\nset theta top clockwise\n"
                "set grid polar 30\nset ttics 0,30\nunset border\nunset xtics\nunset ytics\n"
                "set rtics\nset size square\nset key outside bottom center\n"
                "set title 'acuity (deg, CRB) of a source at %.3g m, V %.4g m/s, noise %.3g; "
                "0 deg ahead, clockwise to the right'\n",
            f->wave.distance_m, f->wave.speed_m_s, f->wave.noise);
    fprintf(fp, "plot ");
    for (int m = 0; m < f->nmodel; m++) {
        char t[CUES_NAME_MAX];
        plain(f->model[m].name, t, sizeof t);
        fprintf(fp, "%s$acuity using 1:%d with lines lw 2 title '%s'", m ? ", " : "", m + 2, t);
    }
    fputc('\n', fp);
    return ferror(fp) ? -1 : 0;
}

/* Leg-amplitude maps of the first model: one panel per leg, azimuth
 * against frequency, colour the sensed amplitude in dB. */
static int write_legs_gp(FILE *fp, const cues_file *f)
{
    const cues_model *cm = &f->model[0];
    char t[CUES_NAME_MAX];
    plain(cm->name, t, sizeof t);
    fprintf(fp, "# cues_legs.gp - what each leg senses, azimuth x frequency (%s model)\n"
                "if (!exists('outfile')) outfile = 'cues_legs.png'\n"
                "set terminal pngcairo size 1600,900 font ',10'\n"
                "set output outfile\n", t);
    for (int i = 0; i < MDL_NLEG; i++) {
        fprintf(fp, "$leg%c << EOD\n", leg_letters[i]);
        for (int a = 0; a <= CUES_NAZ; a++) {
            for (int k = 0; k < f->nf; k++) {
                size_t at = ((size_t)i * CUES_NAZ + a % CUES_NAZ) * f->nf + k;
                fprintf(fp, "%g %g %.5g\n", a == CUES_NAZ ? 360.0 : f->azimuth_deg[a],
                        f->freq_hz[k], 20 * log10(fmax(cm->amplitude[at], 1e-12)));
            }
            fputc('\n', fp);
        }
        fprintf(fp, "EOD\n");
    }
    /* one colour scale for the eight panels, so that legs compare */
    double lo = HUGE_VAL, hi = -HUGE_VAL;
    for (size_t v = 0; v < (size_t)MDL_NLEG * CUES_NAZ * f->nf; v++) {
        double db = 20 * log10(fmax(cm->amplitude[v], 1e-12));
        lo = fmin(lo, db);
        hi = fmax(hi, db);
    }
    fprintf(fp, "set multiplot layout 2,4 title 'sensed joint deformation, dB re the wave at the "
                "centre (%s model)'\n"
                "set view map\nset xrange [0:360]\nset xtics 90\nset xlabel 'azimuth (deg)'\n"
                "set ylabel 'f (Hz)'\nset palette rgb 33,13,10\nset cbrange [%.4g:%.4g]\n",
            t, floor(lo), ceil(hi));
    for (int i = 0; i < MDL_NLEG; i++)
        fprintf(fp, "set title 'leg %c (%s)'\nsplot $leg%c using 1:2:3 with pm3d notitle\n",
                leg_letters[i], mdl_leg_names[i], leg_letters[i]);
    fprintf(fp, "unset multiplot\n");
    return ferror(fp) ? -1 : 0;
}

static ema_status write_files(const char *dir, const cues_file *f, ema_error *err)
{
    static const char *const names[4] = {CUES_JSON, CUES_CSV, CUES_ACUITY_GP, CUES_LEGS_GP};
    ema_atomic_file af[4];
    char path[EMA_PATH_MAX];
    int open = 0;
    ema_status st = EMA_OK;
    for (; open < 4 && !st; open++) {
        if ((st = ema_path_join(path, sizeof path, dir, names[open], err)) ||
            (st = ema_atomic_open(&af[open], path, err)))
            break;
    }
    if (!st) {
        ema_json_guard g;
        memset(&g, 0, sizeof g);
        json_t *root = cues_file_json(f, &g);
        st = ema_json_dump(root, &g, &af[0], err);
        json_decref(root);
    }
    if (!st && (write_csv(af[1].fp, f) || write_acuity_gp(af[2].fp, f) ||
                write_legs_gp(af[3].fp, f)))
        st = ema_error_set(err, EMA_EIO, dir, 0, "cannot write the cues files");
    if (st) {
        for (int i = 0; i < open; i++)
            ema_atomic_abort(&af[i]);
        return st;
    }
    return ema_atomic_commit_all(af, 4, err);
}

/* ------------------------------------------------------------------ */
/* The stage                                                           */

static int exists(const char *path)
{
    struct stat sb;
    return stat(path, &sb) == 0;
}

/* The models of out_dir: baseline, extended when adopted, the propagation
 * reference (NULL), the variations.  m[], names[], sources[] hold up to
 * CUES_MODELS_MAX; *dr the diagnosis (owns the extended model). */
typedef struct {
    int n;
    const mdl_model *m[CUES_MODELS_MAX];
    mdl_model *own[CUES_MODELS_MAX];
    char name[CUES_MODELS_MAX][CUES_NAME_MAX];
    char source[CUES_MODELS_MAX][128];
    diag_result *dr;
    char cause[32];
} model_set;

static void set_add(model_set *s, const mdl_model *m, mdl_model *own, const char *name,
                    const char *source)
{
    s->m[s->n] = m;
    s->own[s->n] = own;
    snprintf(s->name[s->n], CUES_NAME_MAX, "%s", name);
    snprintf(s->source[s->n], sizeof s->source[s->n], "%s", source);
    s->n++;
}

static void set_free(model_set *s)
{
    for (int i = 0; i < s->n; i++)
        mdl_free(s->own[i]);
    diag_result_free(s->dr);
}

static ema_status load_models(const char *dir, const cues_params *p, model_set *s,
                              ema_error *err)
{
    char path[EMA_PATH_MAX];
    EMA_TRY(ema_path_join(path, sizeof path, dir, "fit.json", err));
    mdl_model *base = mdl_read_file(path, err);
    if (!base)
        return err->code;
    set_add(s, base, base, "baseline", "fit.json");
    EMA_TRY(ema_path_join(path, sizeof path, dir, "diagnosis.json", err));
    if (exists(path)) {
        EMA_TRY(diag_result_read(path, &s->dr, err));
        snprintf(s->cause, sizeof s->cause, "%s", diag_verdict_name(s->dr->verdict));
        /* the adopted model with every cause (diag_extended_model) */
        if (s->dr->verdict >= 0 && diag_extended_model(s->dr)) {
            char src[128];
            snprintf(src, sizeof src, "diagnosis.json: %.100s", diag_extended_name(s->dr));
            set_add(s, diag_extended_model(s->dr), NULL, "extended", src);
        }
    }
    set_add(s, NULL, NULL, "propagation", "reference");
    for (int v = 0; v < NVARIATION; v++) {
        if (p->vary != CUES_VARY_ALL && p->vary != variations[v].what)
            continue;
        mdl_model *x;
        EMA_TRY(vary_model(base, &variations[v], &x, err));
        char nm[CUES_NAME_MAX], src[64];
        snprintf(nm, sizeof nm, "baseline %s x%g", variations[v].word, variations[v].factor);
        snprintf(src, sizeof src, "fit.json, %s x%g", variations[v].word, variations[v].factor);
        set_add(s, x, x, nm, src);
    }
    return EMA_OK;
}

ema_status cues_stage_run(const char *out_dir, const cues_params *p, cues_file **out,
                          ema_error *err)
{
    if (out)
        *out = NULL;
    model_set s;
    memset(&s, 0, sizeof s);
    cues_file *f = NULL;
    const char *names[CUES_MODELS_MAX], *sources[CUES_MODELS_MAX];
    ema_status st = load_models(out_dir, p, &s, err);
    for (int i = 0; i < s.n; i++) {
        names[i] = s.name[i];
        sources[i] = s.source[i];
    }
    if (!st)
        st = cues_compute(s.n, s.m, names, sources, p, &f, err);
    if (!st) {
        snprintf(f->cause, sizeof f->cause, "%s", s.cause);
        st = write_files(out_dir, f, err);
    }
    set_free(&s);
    if (st || !out)
        cues_file_free(f);
    else
        *out = f;
    return st;
}

ema_status cues_file_table(const cues_file *f, char **text, ema_error *err)
{
    ema_text t = {0};
    ema_text_add(&t, "acuity (deg, Cramer-Rao bound on the azimuth; V %g m/s, R %g m, "
                     "noise %g, %g-%g Hz)\n",
                 f->wave.speed_m_s, f->wave.distance_m, f->wave.noise, f->wave.band_hz[0],
                 f->wave.band_hz[1]);
    ema_text_add(&t, "%-30s %6s", "model", "mean");
    for (int a = 0; a < CUES_NAZ; a += 6)
        ema_text_add(&t, " %6g", f->azimuth_deg[a]);
    ema_text_add(&t, "\n");
    for (int m = 0; m < f->nmodel; m++) {
        const cues_model *cm = &f->model[m];
        ema_text_add(&t, "%-30s %6.3g", cm->name, cm->mean_acuity_deg);
        for (int a = 0; a < CUES_NAZ; a += 6)
            ema_text_add(&t, " %6.3g", cm->acuity_deg[a]);
        ema_text_add(&t, "\n");
    }
    return ema_text_finish(&t, text, "the cues table", err);
}
