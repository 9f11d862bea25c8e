/* idf_modes.c - modes.json, the identify stage's output, written and read
 * through one struct (idf_modes_file) so that every consumer sees the same
 * validated values.
 *
 * The reader requires every key the writer writes and checks types and
 * ranges, naming the file and the key path ("modes[2].shape.A1") on any
 * fault: a missing frequency is an error, never 0 Hz.  Numbers are written
 * with 10 significant digits (ema_json_dump); a value read from such a file
 * prints back to the same digits, so write -> read -> write is byte-identical.
 */
#include "identify.h"

#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>

#include "idf_modes_json.h"
#include "json_in.h"
#include "json_out.h"

/* MAC, MPC and the correlation are 0..1 up to rounding. */
#define UNIT_SLACK 1e-9
/* Sizes a reader accepts: far above any test, low enough that a hostile
 * file cannot ask for gigabytes. */
enum { MAX_POINTS = 100000, MAX_REFS = 1000, MAX_MODES = 1000, MAX_VALUES = 10000000 };

/* refinement.noise and refinement.noise_estimate: what weighted the
 * refinement (see idf_refine.c): the repeats' noise, an estimate from the
 * FRFs' own line differences when there were no repeats, or nothing (not
 * refined). */
static const char *const NOISE_WORD[3] = {"measured", "estimated", "unknown"};
static const char *const NOISE_HOW[3] = {"repeats", "line differences", "none"};

static int noise_kind(const idf_refinement *rf)
{
    return rf->noise_known ? 0 : rf->noise_estimated ? 1 : 2;
}

/* refinement.interval: how the modes' interval_* half-widths are made
 * (IDF_INTERVAL_*). */
static const char *const INTERVAL_WORD[3] = {"none", "crb_chi2", "cluster_sandwich"};

static int interval_kind(const idf_refinement *rf)
{
    return rf->interval >= 0 && rf->interval < 3 ? rf->interval : 0;
}

/* ---- writing ---- */

static json_t *mode_json(const idf_modes_file *mf, const idf_mode *m, ema_json_guard *g)
{
    const idf_result *r = &mf->res;
    json_t *jm = json_object();
    ema_jset(g, jm, "frequency_hz", ema_jreal(g, "frequency_hz", m->freq_hz));
    ema_jset(g, jm, "damping_ratio", ema_jreal(g, "damping_ratio", m->zeta));
    ema_jset(g, jm, "mpc", ema_jreal(g, "mpc", m->mpc));
    ema_jset(g, jm, "mpd_deg", ema_jreal(g, "mpd_deg", m->mpd_deg));
    json_t *shape = json_object();
    for (int o = 0; o < r->no; o++)
        ema_jset(g, shape, mf->point[o],
                            ema_jcomplex(g, "shape", creal(m->shape[o]), cimag(m->shape[o])));
    ema_jset(g, jm, "shape", shape);
    ema_jset(g, jm, "lambda", ema_jcomplex(g, "lambda", creal(m->lambda), cimag(m->lambda)));
    json_t *unc = json_object();
    ema_jset(g, unc, "std_frequency_hz", ema_jreal(g, "std_frequency_hz", m->std_f_hz));
    ema_jset(g, unc, "std_damping_ratio", ema_jreal(g, "std_damping_ratio", m->std_zeta));
    ema_jset(g, unc, "min_mac", ema_jreal(g, "min_mac", m->min_mac));
    ema_jset(g, unc, "cluster_size", json_integer(m->cluster_size));
    ema_jset(g, unc, "se_frequency_hz", ema_jreal(g, "se_frequency_hz", m->se_f_hz));
    ema_jset(g, unc, "se_damping_ratio", ema_jreal(g, "se_damping_ratio", m->se_zeta));
    ema_jset(g, unc, "bootstrap_frequency_hz",
                        ema_jreal(g, "bootstrap_frequency_hz", m->boot_f_hz));
    ema_jset(g, unc, "bootstrap_damping_ratio",
                        ema_jreal(g, "bootstrap_damping_ratio", m->boot_zeta));
    ema_jset(g, unc, "interval_frequency_hz", ema_jreal(g, "interval_frequency_hz", m->int_f_hz));
    ema_jset(g, unc, "interval_damping_ratio", ema_jreal(g, "interval_damping_ratio", m->int_zeta));
    json_t *sse = json_object();
    for (int o = 0; o < r->no; o++)
        ema_jset(g, sse, mf->point[o], ema_jreal(g, "shape_se", m->shape_se[o]));
    ema_jset(g, unc, "shape_se", sse);
    ema_jset(g, jm, "uncertainty", unc);
    ema_jset(g, jm, "forced", json_boolean(m->forced));
    if (r->ni > 1) {
        json_t *pa = json_array();
        for (int i = 0; i < r->ni; i++)
            ema_jappend(g, pa, "participation", ema_jcomplex(g, "participation", creal(m->participation[i]),
                                                   cimag(m->participation[i])));
        ema_jset(g, jm, "participation", pa);
    }
    return jm;
}

json_t *idf_modes_json(const idf_modes_file *mf, ema_json_guard *g)
{
    const idf_result *r = &mf->res;
    json_t *root = json_object();
    ema_jset(g, root, "specimen", json_string(mf->specimen));
    if (mf->session_id[0])
        ema_jset(g, root, "session_id", json_string(mf->session_id));
    json_t *band = json_array();
    ema_jappend(g, band, "band_hz", ema_jreal(g, "band_hz", mf->band_hz[0]));
    ema_jappend(g, band, "band_hz", ema_jreal(g, "band_hz", mf->band_hz[1]));
    ema_jset(g, root, "band_hz", band);
    json_t *modes = json_array();
    for (int q = 0; q < r->nmode; q++)
        ema_jappend(g, modes, "modes", mode_json(mf, &r->modes[q], g));
    ema_jset(g, root, "modes", modes);
    json_t *am = json_array();
    for (int a = 0; a < r->nmode; a++) {
        json_t *row = json_array();
        for (int b = 0; b < r->nmode; b++)
            ema_jappend(g, row, "automac row", ema_jreal(g, "automac", r->automac[(size_t)a * r->nmode + b]));
        ema_jappend(g, am, "automac", row);
    }
    ema_jset(g, root, "automac", am);
    json_t *pts = json_object();
    for (int o = 0; o < r->no; o++) {
        json_t *jp = json_object();
        ema_jset(g, jp, "frac", ema_jreal(g, "frac", r->frac[o]));
        ema_jset(g, jp, "fit_error", ema_jreal(g, "fit_error", r->fit_err[o]));
        ema_jset(g, pts, mf->point[o], jp);
    }
    ema_jset(g, root, "points", pts);
    json_t *refs = json_array();
    for (int i = 0; i < r->ni; i++)
        ema_jappend(g, refs, "references", json_pack("{s:i,s:i}", "node", mf->ref[i].node, "dir",
                                              mf->ref[i].dir));
    ema_jset(g, root, "references", refs);
    ema_jset(g, root, "orders",
                        json_pack("[i,i,i]", mf->orders[0], mf->orders[1], mf->orders[2]));
    ema_jset(g, root, "lines", json_integer(r->nline));
    ema_jset(g, root, "method", json_string(mf->method));
    json_t *drops = json_array();
    for (int i = 0; i < mf->ndrop; i++)
        ema_jappend(g, drops, "drops",
                    json_pack("{s:o,s:b}", "frequency_hz",
                              ema_jreal(g, "drops frequency_hz", mf->drop_hz[i]), "dropped",
                              (int)(r->drop_hit >> i & 1u)));
    ema_jset(g, root, "drops", drops);
    ema_jset(g, root, "window_tau_s", ema_jreal(g, "window_tau_s", r->window_tau_s));
    json_t *bg = json_array();
    for (int b = 0; b < r->nbg; b++) {
        const idf_background *p = &r->bg[b];
        json_t *jb = json_object();
        ema_jset(g, jb, "frequency_hz", ema_jreal(g, "background frequency_hz", p->freq_hz));
        ema_jset(g, jb, "damping_ratio", ema_jreal(g, "background damping_ratio", p->zeta));
        ema_jset(g, jb, "a", ema_jreal(g, "background a", p->a));
        ema_jset(g, jb, "b", ema_jreal(g, "background b", p->b));
        ema_jappend(g, bg, "background_poles", jb);
    }
    ema_jset(g, root, "background_poles", bg);
    const idf_refinement *rf = &r->refinement;
    json_t *jr = json_object();
    ema_jset(g, jr, "done", json_boolean(rf->done));
    int nk = noise_kind(rf);
    ema_jset(g, jr, "noise", json_string(NOISE_WORD[nk]));
    ema_jset(g, jr, "noise_estimate", json_string(NOISE_HOW[nk]));
    ema_jset(g, jr, "interval", json_string(INTERVAL_WORD[interval_kind(rf)]));
    ema_jset(g, jr, "interval_groups", json_integer(rf->ngroup));
    ema_jset(g, jr, "cost", ema_jreal(g, "refinement cost", rf->cost));
    ema_jset(g, jr, "chi2_per_dof", ema_jreal(g, "refinement chi2_per_dof", rf->chi2_dof));
    ema_jset(g, jr, "bic", ema_jreal(g, "refinement bic", rf->bic));
    ema_jset(g, jr, "data", json_integer(rf->ndata));
    ema_jset(g, jr, "parameters", json_integer(rf->nparam));
    ema_jset(g, jr, "evaluations", json_integer(rf->evals));
    ema_jset(g, jr, "start_sets", json_integer(rf->nstart));
    ema_jset(g, jr, "bootstrap_replicates", json_integer(rf->nboot));
    ema_jset(g, root, "refinement", jr);
    return root;
}

ema_status idf_modes_dump(const idf_modes_file *m, ema_atomic_file *af, ema_error *err)
{
    ema_json_guard g = {0};
    json_t *root = idf_modes_json(m, &g);
    if (!root)
        return ema_error_set(err, EMA_ENOMEM, af->final_path, 0, "out of memory");
    ema_status st = ema_json_dump(root, &g, af, err);
    json_decref(root);
    return st;
}

ema_status idf_modes_write(const char *path, const idf_modes_file *m, ema_error *err)
{
    ema_atomic_file af;
    ema_status st = ema_atomic_open(&af, path, err);
    if (st)
        return st;
    if ((st = idf_modes_dump(m, &af, err))) {
        ema_atomic_abort(&af);
        return st;
    }
    return ema_atomic_commit(&af, err);
}

/* ---- reading ---- */

typedef struct {
    const char *path;
    ema_error *err;
    ema_status st;              /* the first failure; later checks are skipped */
} rd;

/* Record the first failure; returns it. */
#if defined(__GNUC__)
__attribute__((format(printf, 3, 4)))
#endif
static ema_status fail(rd *c, ema_status code, const char *fmt, ...)
{
    if (c->st)
        return c->st;
    char msg[EMA_ERROR_TEXT_MAX];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    c->st = ema_error_set(c->err, code, c->path, 0, "%s", msg);
    return c->st;
}

/* The member key of obj, failing with its path when absent. */
static json_t *need(rd *c, json_t *obj, const char *key, const char *where)
{
    json_t *v = json_is_object(obj) ? json_object_get(obj, key) : NULL;
    if (!v)
        fail(c, EMA_EMISSING, "missing key \"%s%s%s\"", where, *where ? "." : "", key);
    return v;
}

/* A finite number in [lo, hi]; 0 after a failure. */
static double num(rd *c, json_t *v, const char *what, double lo, double hi)
{
    if (!v || c->st)
        return 0.0;
    if (!json_is_number(v)) {
        fail(c, EMA_EFORMAT, "\"%s\" is not a number", what);
        return 0.0;
    }
    double x = json_number_value(v);
    if (!isfinite(x) || x < lo || x > hi)
        fail(c, EMA_ERANGE, "\"%s\" = %g is outside [%g, %g]", what, x, lo, hi);
    return x;
}

static double num_key(rd *c, json_t *obj, const char *key, const char *where, double lo, double hi)
{
    char what[256];
    snprintf(what, sizeof what, "%s%s%s", where, *where ? "." : "", key);
    return num(c, need(c, obj, key, where), what, lo, hi);
}

static long int_key(rd *c, json_t *obj, const char *key, const char *where, long lo, long hi)
{
    json_t *v = need(c, obj, key, where);
    if (!v || c->st)
        return 0;
    long x = json_is_integer(v) ? (long)json_integer_value(v) : 0;
    if (!json_is_integer(v))
        fail(c, EMA_EFORMAT, "\"%s%s%s\" is not an integer", where, *where ? "." : "", key);
    else if (x < lo || x > hi)
        fail(c, EMA_ERANGE, "\"%s%s%s\" = %ld is outside [%ld, %ld]", where, *where ? "." : "",
             key, x, lo, hi);
    return x;
}

/* A [re, im] pair of finite numbers. */
static double complex cplx(rd *c, json_t *v, const char *what)
{
    if (!v || c->st)
        return 0.0;
    if (!json_is_array(v) || json_array_size(v) != 2) {
        fail(c, EMA_EFORMAT, "\"%s\" is not a [re, im] pair", what);
        return 0.0;
    }
    double re = num(c, json_array_get(v, 0), what, -INFINITY, INFINITY);
    double im = num(c, json_array_get(v, 1), what, -INFINITY, INFINITY);
    return re + I * im;
}

static void text_key(rd *c, json_t *obj, const char *key, char *dst, size_t n)
{
    json_t *v = need(c, obj, key, "");
    if (!v || c->st)
        return;
    if (!json_is_string(v))
        fail(c, EMA_EFORMAT, "\"%s\" is not a string", key);
    else if (strlen(json_string_value(v)) >= n)
        fail(c, EMA_ERANGE, "\"%s\" is longer than %zu characters", key, n - 1);
    else
        snprintf(dst, n, "%s", json_string_value(v));
}

void idf_modes_free(idf_modes_file *m)
{
    if (!m)
        return;
    if (m->res.modes)
        free(m->res.modes[0].shape), free(m->res.modes[0].participation),
            free(m->res.modes[0].shape_se);
    free(m->res.modes), free(m->res.automac), free(m->res.frac), free(m->res.fit_err);
    free(m->res.bg);
    free(m->point), free(m->ref);
    free(m);
}

int idf_modes_point(const idf_modes_file *m, const char *name)
{
    for (int o = 0; o < m->res.no; o++)
        if (!strcmp(m->point[o], name))
            return o;
    return -1;
}

/* points (names, frac, fit_error) and references, which size the rest. */
static ema_status read_points(rd *c, json_t *root, idf_modes_file *m)
{
    json_t *pts = need(c, root, "points", ""), *refs = need(c, root, "references", "");
    if (c->st)
        return c->st;
    if (!json_is_object(pts) || json_object_size(pts) == 0 || json_object_size(pts) > MAX_POINTS)
        return fail(c, EMA_EFORMAT, "\"points\" is not a non-empty object");
    if (!json_is_array(refs) || json_array_size(refs) == 0 || json_array_size(refs) > MAX_REFS)
        return fail(c, EMA_EFORMAT, "\"references\" is not a non-empty array");
    idf_result *r = &m->res;
    r->no = (int)json_object_size(pts), r->ni = (int)json_array_size(refs);
    m->point = calloc((size_t)r->no, sizeof *m->point);
    m->ref = calloc((size_t)r->ni, sizeof *m->ref);
    r->frac = calloc((size_t)r->no, sizeof *r->frac);
    r->fit_err = calloc((size_t)r->no, sizeof *r->fit_err);
    if (!m->point || !m->ref || !r->frac || !r->fit_err)
        return fail(c, EMA_ENOMEM, "out of memory");
    const char *key;
    json_t *v;
    int o = 0;
    json_object_foreach(pts, key, v)
    {
        char where[IDF_NAME_LEN + 16];
        if (strlen(key) == 0 || strlen(key) >= IDF_NAME_LEN)
            return fail(c, EMA_EFORMAT, "point name \"%.80s\" is empty or longer than %d",
                        key, IDF_NAME_LEN - 1);
        snprintf(m->point[o], IDF_NAME_LEN, "%s", key);
        snprintf(where, sizeof where, "points.%s", key);
        r->frac[o] = num_key(c, v, "frac", where, 0.0, 1.0 + UNIT_SLACK);
        r->fit_err[o] = num_key(c, v, "fit_error", where, 0.0, INFINITY);
        o++;
    }
    for (int i = 0; i < r->ni && !c->st; i++) {
        char where[32];
        snprintf(where, sizeof where, "references[%d]", i);
        json_t *jr = json_array_get(refs, (size_t)i);
        m->ref[i].node = (int)int_key(c, jr, "node", where, 0, 2147483647L);
        m->ref[i].dir = (int)int_key(c, jr, "dir", where, -6, 6);
    }
    return c->st;
}

/* One mode's keys into m->res.modes[q]. */
static ema_status read_mode(rd *c, json_t *jm, int q, idf_modes_file *m)
{
    const idf_result *r = &m->res;
    idf_mode *md = &r->modes[q];
    char where[64], what[IDF_NAME_LEN + 96];
    snprintf(where, sizeof where, "modes[%d]", q);
    if (!json_is_object(jm))
        return fail(c, EMA_EFORMAT, "\"%s\" is not an object", where);
    md->freq_hz = num_key(c, jm, "frequency_hz", where, 1e-300, INFINITY);
    md->zeta = num_key(c, jm, "damping_ratio", where, 0.0, 1.0);
    md->mpc = num_key(c, jm, "mpc", where, 0.0, 1.0 + UNIT_SLACK);
    md->mpd_deg = num_key(c, jm, "mpd_deg", where, 0.0, 90.0 + UNIT_SLACK);
    json_t *sh = need(c, jm, "shape", where);
    if (c->st)
        return c->st;
    if (!json_is_object(sh) || (int)json_object_size(sh) != r->no)
        return fail(c, EMA_EFORMAT, "\"%s.shape\" does not have one value per point (%d)", where,
                    r->no);
    for (int o = 0; o < r->no && !c->st; o++) {
        snprintf(what, sizeof what, "%s.shape.%s", where, m->point[o]);
        json_t *v = json_object_get(sh, m->point[o]);
        if (!v)
            return fail(c, EMA_EMISSING, "missing key \"%s\"", what);
        md->shape[o] = cplx(c, v, what);
    }
    snprintf(what, sizeof what, "%s.lambda", where);
    md->lambda = cplx(c, need(c, jm, "lambda", where), what);
    if (!c->st && !(cimag(md->lambda) > 0.0))
        return fail(c, EMA_ERANGE, "\"%s\" has Im <= 0", what);
    json_t *u = need(c, jm, "uncertainty", where);
    snprintf(what, sizeof what, "%s.uncertainty", where);
    md->std_f_hz = num_key(c, u, "std_frequency_hz", what, 0.0, INFINITY);
    md->std_zeta = num_key(c, u, "std_damping_ratio", what, 0.0, INFINITY);
    md->min_mac = num_key(c, u, "min_mac", what, 0.0, 1.0 + UNIT_SLACK);
    md->cluster_size = (int)int_key(c, u, "cluster_size", what, 0, 1000000);
    md->se_f_hz = num_key(c, u, "se_frequency_hz", what, 0.0, INFINITY);
    md->se_zeta = num_key(c, u, "se_damping_ratio", what, 0.0, INFINITY);
    md->boot_f_hz = num_key(c, u, "bootstrap_frequency_hz", what, 0.0, INFINITY);
    md->boot_zeta = num_key(c, u, "bootstrap_damping_ratio", what, 0.0, INFINITY);
    md->int_f_hz = num_key(c, u, "interval_frequency_hz", what, 0.0, INFINITY);
    md->int_zeta = num_key(c, u, "interval_damping_ratio", what, 0.0, INFINITY);
    json_t *sse = need(c, u, "shape_se", what);
    if (c->st)
        return c->st;
    if (!json_is_object(sse) || (int)json_object_size(sse) != r->no)
        return fail(c, EMA_EFORMAT, "\"%s.shape_se\" does not have one value per point (%d)",
                    what, r->no);
    for (int o = 0; o < r->no && !c->st; o++) {
        char w2[IDF_NAME_LEN + 128];
        snprintf(w2, sizeof w2, "%s.shape_se.%s", what, m->point[o]);
        json_t *v = json_object_get(sse, m->point[o]);
        if (!v)
            return fail(c, EMA_EMISSING, "missing key \"%s\"", w2);
        md->shape_se[o] = num(c, v, w2, 0.0, INFINITY);
    }
    json_t *fo = need(c, jm, "forced", where);
    if (fo && !json_is_boolean(fo))
        return fail(c, EMA_EFORMAT, "\"%s.forced\" is not true or false", where);
    md->forced = json_is_true(fo);
    if (r->ni == 1) {
        md->participation[0] = 1.0;
        return c->st;
    }
    json_t *pa = need(c, jm, "participation", where);
    if (c->st)
        return c->st;
    if (!json_is_array(pa) || (int)json_array_size(pa) != r->ni)
        return fail(c, EMA_EFORMAT, "\"%s.participation\" does not have one value per reference "
                    "(%d)", where, r->ni);
    for (int i = 0; i < r->ni; i++) {
        snprintf(what, sizeof what, "%s.participation[%d]", where, i);
        md->participation[i] = cplx(c, json_array_get(pa, (size_t)i), what);
    }
    return c->st;
}

static ema_status read_modes(rd *c, json_t *root, idf_modes_file *m)
{
    idf_result *r = &m->res;
    json_t *modes = need(c, root, "modes", ""), *am = need(c, root, "automac", "");
    if (c->st)
        return c->st;
    if (!json_is_array(modes) || json_array_size(modes) > MAX_MODES)
        return fail(c, EMA_EFORMAT, "\"modes\" is not an array of at most %d modes", MAX_MODES);
    int nm = (int)json_array_size(modes);
    if ((long)nm * (r->no + r->ni) > MAX_VALUES)
        return fail(c, EMA_ERANGE, "%d modes of %d points and %d references is too large", nm,
                    r->no, r->ni);
    r->nmode = nm;
    size_t n1 = (size_t)(nm ? nm : 1);
    r->modes = calloc(n1, sizeof *r->modes);
    r->automac = calloc(n1 * n1, sizeof *r->automac);
    double complex *shp = malloc(n1 * (size_t)r->no * sizeof *shp);
    double complex *prt = malloc(n1 * (size_t)r->ni * sizeof *prt);
    double *sse = malloc(n1 * (size_t)r->no * sizeof *sse);
    if (!r->modes || !r->automac || !shp || !prt || !sse) {
        free(shp), free(prt), free(sse);
        return fail(c, EMA_ENOMEM, "out of memory");
    }
    for (size_t q = 0; q < n1; q++)
        r->modes[q].shape = shp + q * r->no, r->modes[q].participation = prt + q * r->ni,
        r->modes[q].shape_se = sse + q * r->no;
    for (int q = 0; q < nm && !c->st; q++) {
        read_mode(c, json_array_get(modes, (size_t)q), q, m);
        if (!c->st && q > 0 && r->modes[q].freq_hz < r->modes[q - 1].freq_hz)
            fail(c, EMA_EFORMAT, "\"modes[%d]\" is below modes[%d] in frequency: modes are sorted",
                 q, q - 1);
    }
    if (c->st)
        return c->st;
    if (!json_is_array(am) || (int)json_array_size(am) != nm)
        return fail(c, EMA_EFORMAT, "\"automac\" is not a %d x %d array", nm, nm);
    for (int a = 0; a < nm && !c->st; a++) {
        json_t *row = json_array_get(am, (size_t)a);
        if (!json_is_array(row) || (int)json_array_size(row) != nm)
            return fail(c, EMA_EFORMAT, "\"automac[%d]\" is not an array of %d", a, nm);
        for (int b = 0; b < nm; b++) {
            char what[48];
            snprintf(what, sizeof what, "automac[%d][%d]", a, b);
            r->automac[(size_t)a * nm + b] =
                num(c, json_array_get(row, (size_t)b), what, 0.0, 1.0 + UNIT_SLACK);
        }
    }
    return c->st;
}

static ema_status read_head(rd *c, json_t *root, idf_modes_file *m)
{
    if (!json_is_object(root))
        return fail(c, EMA_EFORMAT, "the top level is not an object");
    text_key(c, root, "specimen", m->specimen, sizeof m->specimen);
    if (!c->st)
        c->st = ema_jin_session_id(root, c->path, m->session_id, c->err);
    json_t *band = need(c, root, "band_hz", "");
    if (band && !c->st && (!json_is_array(band) || json_array_size(band) != 2))
        return fail(c, EMA_EFORMAT, "\"band_hz\" is not a [lo, hi] pair");
    m->band_hz[0] = num(c, json_array_get(band, 0), "band_hz[0]", 0.0, INFINITY);
    m->band_hz[1] = num(c, json_array_get(band, 1), "band_hz[1]", 0.0, INFINITY);
    if (!c->st && !(m->band_hz[1] > m->band_hz[0]))
        return fail(c, EMA_ERANGE, "\"band_hz\" [%g, %g] is empty", m->band_hz[0], m->band_hz[1]);
    json_t *ord = need(c, root, "orders", "");
    if (ord && !c->st && (!json_is_array(ord) || json_array_size(ord) != 3))
        return fail(c, EMA_EFORMAT, "\"orders\" is not [p_min, p_max, p_step]");
    for (int k = 0; k < 3 && !c->st; k++) {
        json_t *v = json_array_get(ord, (size_t)k);
        if (!json_is_integer(v) || json_integer_value(v) < 1 || json_integer_value(v) > 100000)
            return fail(c, EMA_EFORMAT, "\"orders[%d]\" is not a positive integer", k);
        m->orders[k] = (int)json_integer_value(v);
    }
    m->res.nline = (int)int_key(c, root, "lines", "", 0, 100000000L);
    text_key(c, root, "method", m->method, sizeof m->method);
    /* "drops" came after the first files: one without it asked for none */
    json_t *drops = json_object_get(root, "drops");
    if (drops && !c->st && (!json_is_array(drops) || json_array_size(drops) > IDF_MAX_LIST))
        return fail(c, EMA_EFORMAT, "\"drops\" is not an array of at most %d", IDF_MAX_LIST);
    for (size_t i = 0; drops && !c->st && i < json_array_size(drops); i++) {
        json_t *d = json_array_get(drops, i), *hit = json_object_get(d, "dropped");
        m->drop_hz[i] = num(c, need(c, d, "frequency_hz", "drops[]"), "drops[].frequency_hz", 0.0,
                            INFINITY);
        if (!c->st && !json_is_boolean(hit))
            return fail(c, EMA_EFORMAT, "\"drops[%zu].dropped\" is not true or false", i);
        m->res.drop_hit |= json_is_true(hit) ? 1u << i : 0u;
        m->ndrop = (int)i + 1;
    }
    return c->st;
}

/* The refinement's keys: window, background poles, summary. */
static ema_status read_refinement(rd *c, json_t *root, idf_modes_file *m)
{
    idf_result *r = &m->res;
    r->window_tau_s = num_key(c, root, "window_tau_s", "", 0.0, INFINITY);
    json_t *bg = need(c, root, "background_poles", "");
    if (c->st)
        return c->st;
    if (!json_is_array(bg) || json_array_size(bg) > MAX_MODES)
        return fail(c, EMA_EFORMAT, "\"background_poles\" is not an array");
    r->nbg = (int)json_array_size(bg);
    if (!(r->bg = calloc((size_t)r->nbg + 1, sizeof *r->bg)))
        return fail(c, EMA_ENOMEM, "out of memory");
    for (int b = 0; b < r->nbg && !c->st; b++) {
        char where[48];
        snprintf(where, sizeof where, "background_poles[%d]", b);
        json_t *jb = json_array_get(bg, (size_t)b);
        r->bg[b].freq_hz = num_key(c, jb, "frequency_hz", where, 0.0, INFINITY);
        r->bg[b].zeta = num_key(c, jb, "damping_ratio", where, 0.0, INFINITY);
        r->bg[b].a = num_key(c, jb, "a", where, 0.0, INFINITY);
        r->bg[b].b = num_key(c, jb, "b", where, 0.0, INFINITY);
    }
    json_t *jr = need(c, root, "refinement", "");
    if (c->st)
        return c->st;
    idf_refinement *rf = &r->refinement;
    json_t *done = need(c, jr, "done", "refinement"), *noise = need(c, jr, "noise", "refinement");
    if (c->st)
        return c->st;
    json_t *how = need(c, jr, "noise_estimate", "refinement");
    json_t *iv = need(c, jr, "interval", "refinement");
    if (c->st)
        return c->st;
    const char *ns = json_string_value(noise), *hs = json_string_value(how);
    const char *is = json_string_value(iv);
    int nk = -1;
    for (int k = 0; k < 3 && ns; k++)
        if (!strcmp(ns, NOISE_WORD[k]))
            nk = k;
    if (!json_is_boolean(done) || nk < 0)
        return fail(c, EMA_EFORMAT, "\"refinement.done\" is not true or false or "
                    "\"refinement.noise\" not \"measured\", \"estimated\" or \"unknown\"");
    rf->done = json_is_true(done), rf->noise_known = nk == 0, rf->noise_estimated = nk == 1;
    rf->interval = -1;
    for (int k = 0; k < 3 && is; k++)
        if (!strcmp(is, INTERVAL_WORD[k]))
            rf->interval = k;
    if (nk != noise_kind(rf) || !hs || strcmp(hs, NOISE_HOW[nk]) || rf->interval < 0 ||
        (rf->interval == IDF_INTERVAL_NONE) != !rf->done)
        return fail(c, EMA_EFORMAT, "\"refinement.noise\" \"%s\", \"noise_estimate\" and "
                    "\"interval\" do not agree with each other and with \"done\"", ns);
    rf->ngroup = (int)int_key(c, jr, "interval_groups", "refinement", 0, 1000000);
    if (!c->st && (rf->ngroup > 0) != (rf->interval == IDF_INTERVAL_SANDWICH))
        return fail(c, EMA_ERANGE, "\"refinement.interval_groups\" %d with interval \"%s\"",
                    rf->ngroup, is);
    rf->cost = num_key(c, jr, "cost", "refinement", 0.0, INFINITY);
    rf->chi2_dof = num_key(c, jr, "chi2_per_dof", "refinement", 0.0, INFINITY);
    rf->bic = num_key(c, jr, "bic", "refinement", -INFINITY, INFINITY);
    rf->ndata = int_key(c, jr, "data", "refinement", 0, 2147483647L);
    rf->nparam = int_key(c, jr, "parameters", "refinement", 0, 2147483647L);
    rf->evals = int_key(c, jr, "evaluations", "refinement", 0, 2147483647L);
    rf->nstart = (int)int_key(c, jr, "start_sets", "refinement", 0, 1000000);
    rf->nboot = (int)int_key(c, jr, "bootstrap_replicates", "refinement", 0, 1000000);
    return c->st;
}

ema_status idf_modes_read(const char *path, idf_modes_file **out, ema_error *err)
{
    *out = NULL;
    json_t *root = ema_json_read(path, err);
    if (!root)
        return err ? err->code : EMA_EIO;
    idf_modes_file *m = calloc(1, sizeof *m);
    if (!m) {
        json_decref(root);
        return ema_error_set(err, EMA_ENOMEM, path, 0, "out of memory");
    }
    rd c = {path, err, EMA_OK};
    read_head(&c, root, m);
    read_points(&c, root, m);
    read_modes(&c, root, m);
    read_refinement(&c, root, m);
    json_decref(root);
    if (c.st) {
        idf_modes_free(m);
        return c.st;
    }
    *out = m;
    return EMA_OK;
}
