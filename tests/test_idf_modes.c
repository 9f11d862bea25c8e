/* test_idf_modes.c - modes.json through idf_modes_write / idf_modes_read:
 * write -> read -> write is byte-identical, the values come back to the
 * printed precision, and every key the writer writes is required: deleting
 * any one of them, or giving it the wrong type or an out-of-range value,
 * fails with the file and the key named.
 */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "identify.h"
#include "json_out.h"
#include "lib/tmpdir.h"

enum { NO = 4, NM = 3 };

/* A file with random but valid content. */
static double shape_se_buf[NM * NO];
static idf_background bg_buf[2];

static void make_file(idf_modes_file *m, int ni, uint64_t *rng, idf_mode *modes,
                      double complex *shp, double complex *prt, double *am, double *frac,
                      double *fe, char (*names)[IDF_NAME_LEN], idf_dof *refs)
{
    memset(m, 0, sizeof *m);
    snprintf(m->specimen, sizeof m->specimen, "T-%d", ni);
    m->band_hz[0] = 20.0 + th_rand_uniform(rng), m->band_hz[1] = 200.0;
    m->orders[0] = 2, m->orders[1] = 60, m->orders[2] = 2;
    snprintf(m->method, sizeof m->method, "test");
    for (int o = 0; o < NO; o++) {
        snprintf(names[o], IDF_NAME_LEN, "P%d", o + 1);
        frac[o] = th_rand_uniform(rng), fe[o] = 0.1 * th_rand_uniform(rng);
    }
    for (int i = 0; i < ni; i++)
        refs[i].node = i, refs[i].dir = 3;
    for (int q = 0; q < NM; q++) {
        idf_mode *md = &modes[q];
        memset(md, 0, sizeof *md);
        md->freq_hz = 30.0 * (q + 1) + th_rand_uniform(rng);
        md->zeta = 0.3 * th_rand_uniform(rng);
        double wn = 2 * M_PI * md->freq_hz;
        md->lambda = -md->zeta * wn + I * wn * sqrt(1 - md->zeta * md->zeta);
        md->shape = shp + q * NO, md->participation = prt + q * ni;
        for (int o = 0; o < NO; o++)
            md->shape[o] = th_rand_uniform(rng) - 0.5 + I * (th_rand_uniform(rng) - 0.5);
        for (int i = 0; i < ni; i++)
            md->participation[i] = ni == 1 ? 1.0 : th_rand_uniform(rng) + I * th_rand_uniform(rng);
        md->mpc = th_rand_uniform(rng), md->mpd_deg = 90 * th_rand_uniform(rng);
        md->std_f_hz = 0.01, md->std_zeta = 0.002, md->min_mac = 0.99;
        md->cluster_size = 7 + q, md->se_f_hz = 1e-3 * th_rand_uniform(rng);
        md->se_zeta = 1e-4 * th_rand_uniform(rng), md->forced = q == 1;
        md->boot_f_hz = 2e-3 * th_rand_uniform(rng), md->boot_zeta = 3e-4 * th_rand_uniform(rng);
        md->int_f_hz = 4e-3 * th_rand_uniform(rng), md->int_zeta = 6e-4 * th_rand_uniform(rng);
        md->shape_se = shape_se_buf + q * NO;
        for (int o = 0; o < NO; o++)
            md->shape_se[o] = 0.01 * th_rand_uniform(rng);
        for (int b = 0; b < NM; b++)
            am[q * NM + b] = q == b ? 1.0 : 0.5 * th_rand_uniform(rng);
    }
    m->point = names, m->ref = refs;
    m->res.no = NO, m->res.ni = ni, m->res.nmode = NM, m->res.modes = modes;
    m->res.automac = am, m->res.frac = frac, m->res.fit_err = fe, m->res.nline = 231;
    for (int b = 0; b < 2; b++) {
        double w = 2 * M_PI * (10.0 + 200.0 * b), z = 0.7 + 0.6 * b;
        bg_buf[b] = (idf_background){w / (2 * M_PI), z, 2 * z * w, w * w};
    }
    m->res.nbg = 2, m->res.bg = bg_buf, m->res.window_tau_s = 0.25 * th_rand_uniform(rng);
    m->res.refinement = (idf_refinement){1, 1, 123.4, 1.05, -56.7, 2000, 120, 345, 9, 20, 0,
                                          IDF_INTERVAL_SANDWICH, 16};
}

static double max_diff(const idf_modes_file *a, const idf_modes_file *b)
{
    double d = fabs(a->band_hz[0] - b->band_hz[0]) + fabs(a->res.fit_err[2] - b->res.fit_err[2]);
    for (int q = 0; q < NM; q++) {
        const idf_mode *x = &a->res.modes[q], *y = &b->res.modes[q];
        d = fmax(d, fabs(x->freq_hz - y->freq_hz) / x->freq_hz);
        d = fmax(d, fabs(x->zeta - y->zeta) + fabs(x->se_f_hz - y->se_f_hz) / 1e-3);
        d = fmax(d, cabs(x->lambda - y->lambda) / cabs(x->lambda));
        for (int o = 0; o < NO; o++)
            d = fmax(d, cabs(x->shape[o] - y->shape[o]));
        for (int i = 0; i < a->res.ni; i++)
            d = fmax(d, cabs(x->participation[i] - y->participation[i]));
        d = fmax(d, fabs(x->boot_zeta - y->boot_zeta) / 1e-4 + fabs(x->shape_se[1] - y->shape_se[1]));
        d = fmax(d, fabs(x->int_f_hz - y->int_f_hz) / 1e-3 + fabs(x->int_zeta - y->int_zeta) / 1e-4);
        if (x->cluster_size != y->cluster_size || x->forced != y->forced)
            d = INFINITY;
    }
    if (strcmp(a->specimen, b->specimen) || strcmp(a->point[3], b->point[3]) ||
        a->res.nline != b->res.nline || a->orders[1] != b->orders[1] || a->ref[0].dir != b->ref[0].dir ||
        a->res.nbg != b->res.nbg || a->res.refinement.nboot != b->res.refinement.nboot ||
        a->res.refinement.noise_known != b->res.refinement.noise_known ||
        a->res.refinement.noise_estimated != b->res.refinement.noise_estimated ||
        a->res.refinement.interval != b->res.refinement.interval ||
        a->res.refinement.ngroup != b->res.refinement.ngroup)
        d = INFINITY;
    d = fmax(d, fabs(a->res.bg[1].zeta - b->res.bg[1].zeta) + fabs(a->res.window_tau_s - b->res.window_tau_s));
    return d;
}

static void test_round_trip(const char *dir, int ni, uint64_t *rng)
{
    idf_mode modes[NM];
    double complex shp[NM * NO], prt[NM * 2];
    double am[NM * NM], frac[NO], fe[NO];
    char names[NO][IDF_NAME_LEN];
    idf_dof refs[2];
    idf_modes_file m;
    make_file(&m, ni, rng, modes, shp, prt, am, frac, fe, names, refs);
    /* one reference: FRFs from another tool, without repeats, the noise estimated */
    if (ni == 1)
        m.res.refinement.noise_known = 0, m.res.refinement.noise_estimated = 1,
        m.res.refinement.interval = IDF_INTERVAL_CRB, m.res.refinement.ngroup = 0;
    char p1[EMA_PATH_MAX], p2[EMA_PATH_MAX];
    snprintf(p1, sizeof p1, "%s/a.json", dir);
    snprintf(p2, sizeof p2, "%s/b.json", dir);
    ema_error err;
    idf_modes_file *back = NULL;
    ema_status st = idf_modes_write(p1, &m, &err);
    if (!st)
        st = idf_modes_read(p1, &back, &err);
    CHECK(st == EMA_OK, "%d reference(s): written and read back (%s)", ni, st ? err.message : "");
    if (st)
        return;
    double d = max_diff(&m, back);
    CHECK(d < 1e-8, "%d reference(s): values back to the printed precision (worst %.3g)", ni, d);
    st = idf_modes_write(p2, back, &err);
    CHECK(st == EMA_OK && tmpdir_same_text(p1, p2),
          "%d reference(s): write -> read -> write is byte-identical", ni);
    idf_modes_free(back);
}

/* The way from the root to a member: object keys, or array index 0. */
typedef struct {
    const char *key[8];
    int depth;
} key_path;

static json_t *follow(json_t *root, const key_path *kp, int depth)
{
    json_t *n = root;
    for (int d = 0; d < depth; d++)
        n = kp->key[d] ? json_object_get(n, kp->key[d]) : json_array_get(n, 0);
    return n;
}

/* Every member of every object in the file (the first element of arrays of
 * objects), deleted in turn from a fresh copy, must make the reader fail
 * naming the file and that key. */
static int delete_each(json_t *root, json_t *node, key_path *kp, const char *path,
                       const char *file, int *tried)
{
    int bad = 0;
    if (kp->depth >= 7)
        return 0;
    if (json_is_array(node) && json_array_size(node) > 0 && json_is_object(json_array_get(node, 0))) {
        kp->key[kp->depth++] = NULL;
        bad += delete_each(root, json_array_get(node, 0), kp, path, file, tried);
        kp->depth--;
    }
    if (!json_is_object(node))
        return bad;
    const char *key;
    json_t *v;
    json_object_foreach(node, key, v)
    {
        /* the one optional key: files of an older ema have no session id */
        if (kp->depth == 0 && !strcmp(key, "session_id"))
            continue;
        json_t *copy = json_deep_copy(root);
        json_object_del(follow(copy, kp, kp->depth), key);
        ema_error err;
        idf_modes_file *m = NULL;
        ema_json_guard g = {0};
        ema_status st = ema_json_write(copy, &g, path, &err);
        if (!st)
            st = idf_modes_read(path, &m, &err);
        json_decref(copy);
        (*tried)++;
        /* a point's whole entry gone also reads as a count mismatch; either
         * way the reader must refuse.  "drops" alone may be absent (files
         * from before it): read as no --drop asked for. */
        int named = strstr(err.message, key) != NULL || strstr(err.message, "one value per");
        if (kp->depth == 0 && !strcmp(key, "drops")) {
            if (st != EMA_OK || m->ndrop != 0) {
                bad++;
                printf("      deleting drops: %s\n", st ? err.message : "read as drops asked");
            }
        } else if (st == EMA_OK || !strstr(err.file, file) || !named) {
            bad++;
            printf("      deleting %s (depth %d): %s\n", key, kp->depth,
                   st ? err.message : "accepted");
        }
        idf_modes_free(m);
        kp->key[kp->depth++] = key;
        bad += delete_each(root, v, kp, path, file, tried);
        kp->depth--;
    }
    return bad;
}

/* The --drop record goes through the file: which frequencies took a mode
 * out, in order. */
static void test_drops(const char *dir, uint64_t *rng)
{
    idf_mode modes[NM];
    double complex shp[NM * NO], prt[NM * 2];
    double am[NM * NM], frac[NO], fe[NO];
    char names[NO][IDF_NAME_LEN];
    idf_dof refs[2];
    idf_modes_file m;
    make_file(&m, 1, rng, modes, shp, prt, am, frac, fe, names, refs);
    m.ndrop = 3, m.drop_hz[0] = 55.0, m.drop_hz[1] = 74.5, m.drop_hz[2] = 140.0;
    m.res.drop_hit = 2u | 4u;
    char p[EMA_PATH_MAX + 16];
    snprintf(p, sizeof p, "%s/drops.json", dir);
    ema_error err;
    idf_modes_file *back = NULL;
    int ok = idf_modes_write(p, &m, &err) == EMA_OK && idf_modes_read(p, &back, &err) == EMA_OK;
    CHECK(ok && back->ndrop == 3 && back->drop_hz[0] == 55.0 && back->drop_hz[1] == 74.5 &&
              back->drop_hz[2] == 140.0 && back->res.drop_hit == (2u | 4u),
          "drops: 3 --drop frequencies and which dropped a mode read back (%s)",
          ok ? "read" : err.message);
    idf_modes_free(back);
}

static void test_missing_keys(const char *dir, int ni, uint64_t *rng)
{
    idf_mode modes[NM];
    double complex shp[NM * NO], prt[NM * 2];
    double am[NM * NM], frac[NO], fe[NO];
    char names[NO][IDF_NAME_LEN];
    idf_dof refs[2];
    idf_modes_file m;
    make_file(&m, ni, rng, modes, shp, prt, am, frac, fe, names, refs);
    char p[EMA_PATH_MAX];
    snprintf(p, sizeof p, "%s/k.json", dir);
    ema_error err;
    json_t *root = NULL;
    if (idf_modes_write(p, &m, &err) == EMA_OK)
        root = ema_json_read(p, &err);
    if (!root) {
        CHECK(0, "%d reference(s): test file written", ni);
        return;
    }
    key_path kp = {{NULL}, 0};
    int tried = 0, bad = delete_each(root, root, &kp, p, "k.json", &tried);
    CHECK(bad == 0 && tried > 40, "%d reference(s): each of %d keys deleted in turn is refused "
          "naming the file and key (%d accepted or unnamed)", ni, tried, bad);
    json_decref(root);
}

/* Wrong types and values out of range, each naming the key. */
static void test_bad_values(const char *dir, uint64_t *rng)
{
    static const struct {
        const char *key, *sub;
        const char *json;
        ema_status code;
    } cases[] = {
        {"modes", "frequency_hz", "\"31\"", EMA_EFORMAT},
        {"modes", "frequency_hz", "-3.0", EMA_ERANGE},
        {"modes", "damping_ratio", "1.5", EMA_ERANGE},
        {"modes", "mpc", "null", EMA_EFORMAT},
        {"modes", "lambda", "[1.0]", EMA_EFORMAT},
        {"modes", "forced", "1", EMA_EFORMAT},
        {"modes", "participation", "[[1.0, 0.0]]", EMA_EFORMAT},
        {"band_hz", NULL, "[200.0, 20.0]", EMA_ERANGE},
        {"orders", NULL, "[2, 60]", EMA_EFORMAT},
        {"lines", NULL, "2.5", EMA_EFORMAT},
        {"specimen", NULL, "7", EMA_EFORMAT},
    };
    idf_mode modes[NM];
    double complex shp[NM * NO], prt[NM * 2];
    double am[NM * NM], frac[NO], fe[NO];
    char names[NO][IDF_NAME_LEN];
    idf_dof refs[2];
    idf_modes_file m;
    make_file(&m, 2, rng, modes, shp, prt, am, frac, fe, names, refs);
    char p[EMA_PATH_MAX + 16];
    snprintf(p, sizeof p, "%s/v.json", dir);
    for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
        ema_error err;
        json_t *root = NULL;
        if (idf_modes_write(p, &m, &err) == EMA_OK)
            root = ema_json_read(p, &err);
        json_t *v = json_loads(cases[k].json, JSON_DECODE_ANY, NULL);
        json_t *obj = cases[k].sub ? json_array_get(json_object_get(root, cases[k].key), 1) : root;
        json_object_set_new(obj, cases[k].sub ? cases[k].sub : cases[k].key, v);
        ema_json_guard g = {0};
        idf_modes_file *back = NULL;
        ema_status st = ema_json_write(root, &g, p, &err);
        if (!st)
            st = idf_modes_read(p, &back, &err);
        const char *name = cases[k].sub ? cases[k].sub : cases[k].key;
        CHECK(st == cases[k].code && strstr(err.file, "v.json") && strstr(err.message, name),
              "%s%s%s = %s refused (%s)", cases[k].key, cases[k].sub ? "[1]." : "",
              cases[k].sub ? cases[k].sub : "", cases[k].json, st ? err.message : "accepted");
        idf_modes_free(back);
        json_decref(root);
    }
    /* the noise's three words must agree: measured noise is the repeats' */
    {
        ema_error err;
        json_t *root = NULL;
        if (idf_modes_write(p, &m, &err) == EMA_OK)
            root = ema_json_read(p, &err);
        json_object_set_new(json_object_get(root, "refinement"), "noise_estimate",
                            json_string("line differences"));
        ema_json_guard g = {0};
        idf_modes_file *back = NULL;
        ema_status st = ema_json_write(root, &g, p, &err);
        if (!st)
            st = idf_modes_read(p, &back, &err);
        CHECK(st == EMA_EFORMAT && strstr(err.message, "noise_estimate"),
              "refinement.noise \"measured\" with noise_estimate \"line differences\" refused (%s)",
              st ? err.message : "accepted");
        idf_modes_free(back);
        json_decref(root);
    }
    ema_error err;
    idf_modes_file *back = NULL;
    snprintf(p, sizeof p, "%s/none.json", dir);
    ema_status st = idf_modes_read(p, &back, &err);
    CHECK(st == EMA_EIO && back == NULL && strstr(err.file, "none.json"),
          "a missing file is refused naming it");
    tmpdir_write(p, "{\"specimen\": ");
    st = idf_modes_read(p, &back, &err);
    CHECK(st == EMA_EFORMAT && err.line == 1, "truncated JSON refused with its line (%ld)", err.line);
}

int main(void)
{
    uint64_t rng = th_seed("test_idf_modes", 12);
    char dir[EMA_PATH_MAX];
    if (tmpdir_make("test_idf_modes", dir, sizeof dir)) {
        CHECK(0, "scratch folder");
        return th_done();
    }
    test_round_trip(dir, 1, &rng);
    test_round_trip(dir, 2, &rng);
    test_missing_keys(dir, 1, &rng);
    test_missing_keys(dir, 2, &rng);
    test_drops(dir, &rng);
    test_bad_values(dir, &rng);
    tmpdir_remove(dir);
    return th_done();
}
