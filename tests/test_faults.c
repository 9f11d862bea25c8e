/* test_faults.c - numerical faults give clear errors, never NaN in an
 * output.
 *
 *  - data faults through the front end: a session whose records hold an
 *    all-zero or constant plate channel, a plate channel with no pulse, no
 *    moving point at all (each must fail with a message naming a file and
 *    leave no file of the failed stage), and one point that never moves (it
 *    must be left out with a reason while the others go on).  After every
 *    run, each text output in OUT is scanned for "nan"/"inf" tokens;
 *  - library faults: a singular fit (a parameter the residuals do not see,
 *    two parameters the data cannot tell apart, an all-zero Jacobian), a
 *    least-squares residual that turns NaN, a model whose masses are zero
 *    (through the file reader and through the parameter API);
 *  - writers: the JSON writer and every UFF dataset writer refuse a
 *    non-finite value and leave no file behind.
 */
#include <complex.h>
#include <ctype.h>
#include <dirent.h>
#include <jansson.h>
#include <math.h>
#include <sndfile.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/wait.h>
#include <unistd.h>

#include "model_json.h"
#include "atomic_file.h"
#include "fit_ident.h"
#include "fit_lsq.h"
#include "harness.h"
#include "json_out.h"
#include "lib/tmpdir.h"
#include "model.h"
#include "synth.h"
#include "uff.h"

static const char *ema_bin;
static uint64_t rng;

static int has(const char *text, const char *needle)
{
    return text && strstr(text, needle) != NULL;
}

/* ---- data faults through the front end --------------------------------- */

static const synth_2dof chain = {1.0e-3, 0.5e-3, 100.0, 150.0, 0.05, 0.03};
static synth_point pts[7];
enum { NMEAS = 6 };

static int make_session(char *dir, size_t n)
{
    size_t ngp;
    const synth_point *gp = synth_gp001_points(&ngp);
    for (int i = 0; i < NMEAS; i++)
        pts[i] = gp[i];
    pts[NMEAS] = gp[50];
    synth_params p = synth_default_params();
    p.points = pts;
    p.npoint = NMEAS + 1;
    p.nframes = 16384;
    p.tf = synth_2dof_tf;
    p.tf_user = (void *)&chain;
    p.seed = th_rand_u64(&rng);
    p.format = SYNTH_WAV_FLOAT;
    ema_error err;
    if (tmpdir_make("test_faults", dir, n))
        return -1;
    return synth_write_session(dir, &p, &err) == EMA_OK ? 0 : -1;
}

typedef enum { F_ZERO, F_CONST, F_NOISE } fill_kind;

/* Overwrite channel ch (0-based) of a record: all zero, a constant, or
 * low white noise (a trigger with no pulse). */
static int fill_channel(const char *path, int ch, fill_kind kind)
{
    SF_INFO info;
    memset(&info, 0, sizeof info);
    SNDFILE *f = sf_open(path, SFM_READ, &info);
    if (!f)
        return -1;
    size_t n = (size_t)info.frames * (size_t)info.channels;
    double *x = malloc(n * sizeof *x);
    sf_count_t got = sf_readf_double(f, x, info.frames);
    sf_close(f);
    if (got != info.frames) {
        free(x);
        return -1;
    }
    for (sf_count_t k = 0; k < info.frames; k++)
        x[(size_t)k * (size_t)info.channels + (size_t)ch] =
            kind == F_ZERO ? 0.0 : kind == F_CONST ? 0.25 : 1e-4 * th_rand_normal(&rng);
    /* a fresh SF_INFO: one still holding the read's frame count makes
     * libsndfile write nothing */
    SF_INFO w;
    memset(&w, 0, sizeof w);
    w.samplerate = info.samplerate;
    w.channels = info.channels;
    w.format = info.format;
    f = sf_open(path, SFM_WRITE, &w);
    if (!f) {
        free(x);
        return -1;
    }
    sf_writef_double(f, x, info.frames);
    free(x);
    return sf_close(f) == 0 ? 0 : -1;
}

/* Apply fill to channel ch of every repeat of points [p0, p1). */
static int fill_points(const char *dir, int p0, int p1, int ch, fill_kind kind)
{
    for (int i = p0; i < p1; i++)
        for (int r = 1; r <= 3; r++) {
            char path[600];
            snprintf(path, sizeof path, "%s/records/%s_%d.wav", dir, pts[i].name, r);
            if (fill_channel(path, ch, kind))
                return -1;
        }
    return 0;
}

static int run_cmd(const char *args, const char *errpath, char *err, size_t n)
{
    char cmd[4096];
    snprintf(cmd, sizeof cmd, "'%s' %s", ema_bin, args);
    return tmpdir_run(cmd, errpath, err, n);
}

/* 1 when tok at p is a whole word ("nan", "-inf", ...). */
static int word_at(const char *text, const char *p, size_t len)
{
    int before = p > text && (isalnum((unsigned char)p[-1]) || p[-1] == '_');
    int after = isalnum((unsigned char)p[len]) || p[len] == '_';
    return !before && !after;
}

/* Non-finite tokens in the .json, .uff and .csv files of out; the first
 * offending file into first. */
static int nonfinite_outputs(const char *out, char *first, size_t n)
{
    first[0] = '\0';
    DIR *d = opendir(out);
    if (!d)
        return 0;
    int bad = 0;
    struct dirent *e;
    while ((e = readdir(d))) {
        const char *dot = strrchr(e->d_name, '.');
        if (!dot || (strcmp(dot, ".json") && strcmp(dot, ".uff") && strcmp(dot, ".csv")))
            continue;
        char path[1200];
        snprintf(path, sizeof path, "%s/%s", out, e->d_name);
        char *txt = tmpdir_slurp(path);
        for (char *p = txt; p && *p; p++) {
            char c = (char)tolower((unsigned char)*p);
            if ((c == 'n' && !strncasecmp(p, "nan", 3) && word_at(txt, p, 3)) ||
                (c == 'i' && !strncasecmp(p, "inf", 3) && word_at(txt, p, 3))) {
                if (!bad++)
                    snprintf(first, n, "%s", e->d_name);
                break;
            }
        }
        free(txt);
    }
    closedir(d);
    return bad;
}

/* Files of out with names in the list (NULL-terminated), plus temporaries. */
static int stage_files(const char *out, const char *const *names, char *first, size_t n)
{
    first[0] = '\0';
    DIR *d = opendir(out);
    if (!d)
        return 0;
    int count = 0;
    struct dirent *e;
    while ((e = readdir(d))) {
        int hit = e->d_name[0] == '.' && strstr(e->d_name, ".tmp.");
        for (const char *const *nm = names; *nm && !hit; nm++)
            hit = !strcmp(e->d_name, *nm);
        if (hit && !count++)
            snprintf(first, n, "%s", e->d_name);
    }
    closedir(d);
    return count;
}

static const char *const run_files[] = {"frf.uff",     "coherence.uff",     "frf_repeats.uff",
                                        "acquire.json", "modes.json",        "modes.uff",
                                        "stabilisation.csv", "fit.json", "diagnosis.json",
                                        "report.html",  "run.json",          NULL};

typedef struct {
    const char *what;
    int p0, p1;      /* points whose records are changed */
    int ch;          /* 0 plate, 1 LDV */
    fill_kind kind;
} fatal_fault;

static const fatal_fault fatal_faults[] = {
    {"all-zero plate channel", 0, NMEAS, 0, F_ZERO},
    {"constant plate channel", 0, NMEAS, 0, F_CONST},
    {"plate channel with no pulse", 0, NMEAS, 0, F_NOISE},
    {"no point moves (all-zero LDV)", 0, NMEAS, 1, F_ZERO},
    {"constant LDV channel everywhere", 0, NMEAS, 1, F_CONST},
};

static void data_fault(const fatal_fault *c)
{
    char dir[256], out[400], errp[400], err[16384], first[256], args[1200];
    if (make_session(dir, sizeof dir) || fill_points(dir, c->p0, c->p1, c->ch, c->kind)) {
        CHECK(0, "%s: session written", c->what);
        return;
    }
    snprintf(out, sizeof out, "%s/out", dir);
    snprintf(errp, sizeof errp, "%s/stderr.txt", dir);
    snprintf(args, sizeof args, "run '%s' -o '%s'", dir, out);
    int rc = run_cmd(args, errp, err, sizeof err);
    CHECK(rc == 1, "%s: ema run exits 1 (got %d)", c->what, rc);
    const char *last = err;
    for (const char *p = strstr(err, "ema: "); p; p = strstr(p + 1, "ema: "))
        last = p;
    CHECK(has(last, dir), "%s: the error names a file of the session or OUT: %.300s", c->what,
          last);
    int nbad = nonfinite_outputs(out, first, sizeof first);
    CHECK(nbad == 0, "%s: no NaN/Inf in any output (%d, first '%s')", c->what, nbad, first);
    int nrun = stage_files(out, run_files + 4, first, sizeof first);
    CHECK(nrun == 0, "%s: no output of a later stage (%d, first '%s')", c->what, nrun, first);
    tmpdir_remove(dir);
}

/* One point that never moves, and one whose LDV is stuck at a constant:
 * left out with a reason, the others go on, nothing non-finite. */
static void one_point_faults(void)
{
    char dir[256], out[400], errp[400], err[16384], first[256], args[1200], path[600];
    if (make_session(dir, sizeof dir) || fill_points(dir, 1, 2, 1, F_ZERO) ||
        fill_points(dir, 2, 3, 1, F_CONST)) {
        CHECK(0, "one point faults: session written");
        return;
    }
    snprintf(out, sizeof out, "%s/out", dir);
    snprintf(errp, sizeof errp, "%s/stderr.txt", dir);
    snprintf(args, sizeof args, "acquire '%s' -o '%s'", dir, out);
    int rc = run_cmd(args, errp, err, sizeof err);
    CHECK(rc == 0, "one point never moves: acquire goes on (exit %d): %.400s", rc, err);
    for (int i = 1; i <= 2; i++) {
        snprintf(path, sizeof path, "%s/records/%s_1.wav", dir, pts[i].name);
        CHECK(has(err, path), "%s: a record of %s named on stderr",
              i == 1 ? "never-moving point" : "stuck LDV", pts[i].name);
    }
    int nbad = nonfinite_outputs(out, first, sizeof first);
    CHECK(nbad == 0, "one point faults: no NaN/Inf in any output (%d, first '%s')", nbad, first);
    snprintf(path, sizeof path, "%s/acquire.json", out);
    json_error_t je;
    json_t *acq = json_load_file(path, 0, &je);
    int left_out = 0, kept = 0;
    size_t i;
    json_t *pt;
    json_array_foreach(json_object_get(acq, "points"), i, pt) {
        const char *nm = json_string_value(json_object_get(pt, "name"));
        const char *st = json_string_value(json_object_get(pt, "status"));
        if (!nm || !st)
            continue;
        if (!strcmp(nm, pts[1].name) || !strcmp(nm, pts[2].name))
            left_out += !strcmp(st, "excluded");
        else
            kept += !strcmp(st, "ok");
    }
    CHECK(left_out == 2 && kept == NMEAS - 2,
          "acquire.json: both faulty points excluded (%d), the others ok (%d)", left_out, kept);
    json_decref(acq);
    tmpdir_remove(dir);
}

/* ---- library faults ------------------------------------------------------ */

static void singular_fits(void)
{
    enum { NR = 12, NP = 3 };
    double J[NR * NP], r[NR];
    const char *names[NP] = {"k_leg", "c_leg", "m_body"};
    fit_ident_params ip = fit_ident_default_params();
    for (int i = 0; i < NR; i++) {
        r[i] = 0.1 * th_rand_normal(&rng);
        J[i * NP + 0] = th_rand_normal(&rng);
        J[i * NP + 1] = 0.0; /* the residuals do not see c_leg */
        J[i * NP + 2] = th_rand_normal(&rng);
    }
    fit_ident id;
    ema_error err;
    ema_error_clear(&err);
    ema_status st = fit_ident_compute(&ip, NP, NR, J, r, names, &id, &err);
    CHECK(st == EMA_ENUMERIC && has(err.message, "c_leg"),
          "singular fit (parameter not seen): EMA_ENUMERIC naming c_leg: %s", err.message);
    if (st == EMA_OK)
        fit_ident_free(&id);

    for (int i = 0; i < NR; i++)
        J[i * NP + 1] = J[i * NP + 2]; /* c_leg and m_body indistinguishable */
    ema_error_clear(&err);
    st = fit_ident_compute(&ip, NP, NR, J, r, names, &id, &err);
    CHECK(st == EMA_ENUMERIC && has(err.message, "c_leg") && has(err.message, "m_body"),
          "singular fit (two equal columns): EMA_ENUMERIC naming both: %s", err.message);
    if (st == EMA_OK)
        fit_ident_free(&id);

    memset(J, 0, sizeof J);
    ema_error_clear(&err);
    st = fit_ident_compute(&ip, NP, NR, J, r, names, &id, &err);
    CHECK(st == EMA_ENUMERIC && err.message[0], "all-zero Jacobian: EMA_ENUMERIC: %s",
          err.message);
    if (st == EMA_OK)
        fit_ident_free(&id);

    /* a well-posed Jacobian: finite intervals (the check above can pass) */
    for (int i = 0; i < NR; i++)
        for (int j = 0; j < NP; j++)
            J[i * NP + j] = th_rand_normal(&rng);
    st = fit_ident_compute(&ip, NP, NR, J, r, names, &id, &err);
    CHECK(st == EMA_OK, "regular Jacobian: identifiability computed");
    if (st == EMA_OK) {
        int finite = 1;
        for (int j = 0; j < NP; j++) {
            double lo, hi;
            fit_ident_interval(&id, j, 2.0, 1, &lo, &hi);
            finite &= isfinite(lo) && isfinite(hi) && lo < 2.0 && hi > 2.0;
        }
        CHECK(finite, "regular Jacobian: finite intervals around the value");
        fit_ident_free(&id);
    }
}

/* r = p - 1 for a while, then NaN everywhere: every start that reaches
 * the NaN region must end with an error, none with a NaN optimum. */
static ema_status nan_residual(const double *p, double *r, void *ctx, ema_error *err)
{
    (void)ctx;
    (void)err;
    for (int i = 0; i < 4; i++)
        r[i] = p[i % 2] > 0 ? NAN : p[i % 2] - 1.0;
    return EMA_OK;
}

static void nan_least_squares(void)
{
    fit_lsq_params lp = fit_lsq_default_params();
    lp.n_starts = 2;
    ema_error err;
    ema_error_clear(&err);
    fit_lsq *w = NULL;
    fit_lsq_create(2, 4, &lp, &w, &err);
    CHECK(w != NULL, "least squares workspace");
    if (!w)
        return;
    double p0[2] = {1.0, 2.0}, lo[2] = {0.1, 0.1}, hi[2] = {10, 10}, p[2] = {0, 0};
    fit_lsq_result res;
    ema_status st = fit_lsq_run(w, nan_residual, NULL, p0, lo, hi, NULL, p, &res, &err);
    CHECK(st == EMA_ENUMERIC && err.message[0],
          "residuals that are NaN everywhere: EMA_ENUMERIC, not a NaN optimum: %s",
          err.message);
    fit_lsq_free(w);
}

static void zero_mass_models(void)
{
    mdl_spider_params sp;
    mdl_spider_options so;
    mdl_spider_default_params(&sp);
    mdl_spider_default_options(&so);
    ema_error err;
    mdl_model *m = NULL;
    mdl_spider_create(&sp, &so, &m, &err);
    CHECK(m != NULL, "default spider model");
    if (!m)
        return;
    /* through the parameter API */
    int im = mdl_param_find(m, "m_body");
    ema_error_clear(&err);
    CHECK(im >= 0 && mdl_param_set(m, im, 0.0, &err) == EMA_ERANGE && has(err.message, "m_body"),
          "mdl_param_set m_body = 0: EMA_ERANGE naming it: %s", err.message);

    /* through a model file with every mass zero */
    ema_json_guard g = {0};
    json_t *root = mdl_to_json(m, &g);
    size_t i;
    json_t *par;
    int nzero = 0;
    json_array_foreach(json_object_get(root, "parameters"), i, par) {
        const char *unit = json_string_value(json_object_get(par, "unit"));
        if (unit && !strcmp(unit, "kg")) {
            json_object_set_new(par, "value", json_real(0.0));
            nzero++;
        }
    }
    CHECK(nzero >= 5, "model file: %d mass parameters set to 0", nzero);
    char dir[256], path[400];
    tmpdir_make("test_faults", dir, sizeof dir);
    snprintf(path, sizeof path, "%s/zero_mass.json", dir);
    json_dump_file(root, path, JSON_INDENT(1));
    json_decref(root);
    ema_error_clear(&err);
    mdl_model *z = mdl_read_file(path, &err);
    CHECK(!z && err.code == EMA_ERANGE && has(err.file, "zero_mass.json") &&
              has(err.message, "m_"),
          "zero masses in a model file: EMA_ERANGE naming the file and a mass: %s: %s",
          err.file, err.message);
    mdl_free(z);

    /* the front end on that file: exit 1, no NaN printed */
    char args[900], errp[500], text[8192];
    snprintf(args, sizeof args, "model modes --model '%s'", path);
    snprintf(errp, sizeof errp, "%s/stderr.txt", dir);
    int rc = run_cmd(args, errp, text, sizeof text);
    CHECK(rc == 1 && has(text, "zero_mass.json"), "ema model modes on it: exit 1 naming the file");
    tmpdir_remove(dir);

    /* modes of the valid model are finite (the checks above can pass) */
    mdl_mode modes[64];
    int nmode = 0;
    CHECK(mdl_modes(m, &nmode, modes, NULL, NULL, &err) == EMA_OK && nmode > 0 &&
              isfinite(modes[0].f_hz),
          "default model: %d finite modes", nmode);
    mdl_free(m);
}

/* ---- writers refuse non-finite values ------------------------------------ */

static void json_refuses_nan(void)
{
    char dir[256], path[400];
    tmpdir_make("test_faults", dir, sizeof dir);
    snprintf(path, sizeof path, "%s/x.json", dir);
    ema_json_guard g = {0};
    json_t *root = json_object();
    json_object_set_new(root, "ok", ema_jreal(&g, "ok", 1.5));
    json_object_set_new(root, "f_hz", ema_jreal(&g, "mode 3 f_hz", NAN));
    ema_error err;
    ema_error_clear(&err);
    ema_status st = ema_json_write(root, &g, path, &err);
    json_decref(root);
    CHECK(st == EMA_ENUMERIC && has(err.message, "mode 3 f_hz"),
          "JSON writer refuses NaN naming the value: %s", err.message);
    CHECK(tmpdir_count(dir) == 0, "JSON writer: no file and no temporary left");
    tmpdir_remove(dir);
}

/* Read the first dataset of a corpus file, poison one value, write it:
 * every writer must refuse. */
static void uff_refuses_nan(void)
{
    uff_file *f = NULL;
    ema_error err;
    char *mem = NULL;
    size_t len = 0;
    ema_status st;

    CHECK(uff_read_file("tests/fuzz/corpus_uff_ds/frf_ds58.uff", &f, &err) == EMA_OK &&
              uff_get_58(f, 0),
          "UFF 58 seed read");
    if (f && uff_get_58(f, 0)) {
        uff_58 r = *uff_get_58(f, 0);
        double complex *y = malloc((size_t)r.num_pts * sizeof *y);
        memcpy(y, r.y, (size_t)r.num_pts * sizeof *y);
        y[r.num_pts / 2] = NAN;
        r.y = y;
        FILE *fp = open_memstream(&mem, &len);
        st = uff_write_58(fp, "poisoned.uff", &r, &err);
        CHECK(st != EMA_OK && has(err.file, "poisoned.uff"), "uff_write_58 refuses NaN: %s",
              err.message);
        st = uff_write_58b(fp, "poisoned.uff", &r, UFF_LITTLE_ENDIAN, &err);
        CHECK(st != EMA_OK, "uff_write_58b refuses NaN: %s", err.message);
        y[r.num_pts / 2] = 0;
        r.abscissa_inc = INFINITY;
        st = uff_write_58(fp, "poisoned.uff", &r, &err);
        CHECK(st != EMA_OK, "uff_write_58 refuses an infinite abscissa: %s", err.message);
        fclose(fp);
        free(mem);
        free(y);
    }
    uff_file_free(f);
    f = NULL;

    CHECK(uff_read_file("tests/fuzz/corpus_uff_ds/mixed_2411_55.uff", &f, &err) == EMA_OK,
          "UFF 2411 + 55 seed read");
    for (size_t i = 0; f && i < uff_count(f); i++) {
        const uff_nodes *ns = uff_get_nodes(f, i);
        const uff_55 *m = uff_get_55(f, i);
        FILE *fp = open_memstream(&mem, &len);
        if (ns && ns->nnode > 0) {
            uff_node *node = malloc((size_t)ns->nnode * sizeof *node);
            memcpy(node, ns->node, (size_t)ns->nnode * sizeof *node);
            node[0].y = NAN;
            st = uff_write_2411(fp, "poisoned.uff", node, (size_t)ns->nnode, &err);
            CHECK(st != EMA_OK, "uff_write_2411 refuses a NaN coordinate: %s", err.message);
            st = uff_write_15(fp, "poisoned.uff", node, (size_t)ns->nnode, &err);
            CHECK(st != EMA_OK, "uff_write_15 refuses a NaN coordinate: %s", err.message);
            free(node);
        }
        if (m && m->nnode > 0) {
            uff_55 c = *m;
            size_t nv = (size_t)c.nnode * (size_t)c.ndv;
            double complex *v = malloc(nv * sizeof *v);
            memcpy(v, m->value, nv * sizeof *v);
            v[nv - 1] = CMPLX(0.0, INFINITY);
            c.value = v;
            st = uff_write_55(fp, "poisoned.uff", &c, &err);
            CHECK(st != EMA_OK, "uff_write_55 refuses an infinite shape value: %s", err.message);
            free(v);
        }
        fclose(fp);
        free(mem);
    }
    uff_file_free(f);
}

int main(void)
{
    rng = th_seed("test_faults", 11);
    ema_bin = th_ema_bin();
    CHECK(access(ema_bin, X_OK) == 0, "ema binary at %s (set EMA_BIN)", ema_bin);
    singular_fits();
    nan_least_squares();
    zero_mass_models();
    json_refuses_nan();
    uff_refuses_nan();
    if (access(ema_bin, X_OK) != 0)
        return th_done();
    for (size_t i = 0; i < sizeof fatal_faults / sizeof fatal_faults[0]; i++)
        data_fault(&fatal_faults[i]);
    one_point_faults();
    return th_done();
}
