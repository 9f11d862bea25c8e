/* test_model_files.c - model parameter files: write -> read round trips for
 * the baseline and every extension, fit.json embedding, and one test per
 * bad file (each built in a temporary folder), every error naming the file.
 */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "model_json.h"
#include "harness.h"
#include "model.h"

static char dir[64];

static void path_of(char *out, size_t n, const char *name)
{
    snprintf(out, n, "%s/%s", dir, name);
}

static mdl_model *spider(int variant)
{
    mdl_spider_params p;
    mdl_spider_options o;
    mdl_spider_default_params(&p);
    mdl_spider_default_options(&o);
    switch (variant) {
    case 1: o.body_split = 1; break;
    case 2: o.asymmetric = 1; break;
    case 3: o.law = MDL_LAW_HYSTERETIC; break;
    case 4: o.law = MDL_LAW_FRACTIONAL; break;
    case 5: o.leg_segments = 2; break;
    case 6: o.base_gradient = 1; break;
    case 7: o.side_factors = 1; break;
    case 8: o.base_gradient = 2; break;
    case 9: o.law = MDL_LAW_LOGFREQ; break;
    default: break;
    }
    ema_error e;
    mdl_model *m = NULL;
    mdl_spider_create(&p, &o, &m, &e);
    if (m && variant >= 3) {
        /* non-neutral extension values, so the round trip carries them */
        for (int i = 0; i < mdl_nparam(m); i++) {
            const char *nm = mdl_param_info(m, i)->name;
            if (!strncmp(nm, "eta_", 4))
                mdl_param_set(m, i, 0.1, &e);
            else if (!strncmp(nm, "cf_", 3))
                mdl_param_set(m, i, 0.02, &e);
            else if (!strcmp(nm, "g_x"))
                mdl_param_set(m, i, 3.0, &e);
            else if (!strncmp(nm, "side_", 5))
                mdl_param_set(m, i, 1.4, &e);
            else if (!strcmp(nm, "g_xx") || !strcmp(nm, "g_xy") || !strcmp(nm, "g_yy"))
                mdl_param_set(m, i, -40.0, &e);
            else if (!strncmp(nm, "phase_", 6) || !strncmp(nm, "damper_", 7))
                mdl_param_set(m, i, 0.3, &e);
        }
    }
    return m;
}

/* Largest relative difference of the point-source FRFs of two models. */
static double frf_diff(mdl_model *a, mdl_model *b)
{
    enum { NF = 24 };
    double f[NF];
    for (int i = 0; i < NF; i++)
        f[i] = 20 + 7.5 * i;
    int n = mdl_ndof(a);
    if (mdl_ndof(b) != n)
        return INFINITY;
    double complex *ta = malloc(sizeof *ta * n * NF), *tb = malloc(sizeof *tb * n * NF);
    mdl_input in;
    mdl_input_point_source_default(&in);
    ema_error e;
    double d = INFINITY;
    if (ta && tb && !mdl_transmissibility(a, &in, NF, f, ta, NULL, &e) &&
        !mdl_transmissibility(b, &in, NF, f, tb, NULL, &e)) {
        d = 0;
        for (int i = 0; i < n * NF; i++)
            d = fmax(d, cabs(ta[i] - tb[i]) / (cabs(ta[i]) + 1e-3));
    }
    free(ta);
    free(tb);
    return d;
}

static void test_round_trips(void)
{
    static const char *const names[10] = {"baseline",     "body-split",  "asymmetric",
                                          "hysteretic",   "fractional",  "two-segment",
                                          "gradient",     "side factors", "curvature",
                                          "log-frequency"};
    for (int v = 0; v < 10; v++) {
        mdl_model *m = spider(v);
        char path[128];
        path_of(path, sizeof path, "model.json");
        ema_error e;
        CHECK(m && mdl_write_file(m, path, &e) == EMA_OK, "%s: written", names[v]);
        mdl_model *r = mdl_read_file(path, &e);
        CHECK(r != NULL, "%s: read back%s%s", names[v], r ? "" : ": ", r ? "" : e.message);
        if (!m || !r) {
            mdl_free(m);
            mdl_free(r);
            continue;
        }
        int same = mdl_nparam(r) == mdl_nparam(m) && mdl_ndof(r) == mdl_ndof(m);
        double dv = 0;
        for (int i = 0; same && i < mdl_nparam(m); i++) {
            const mdl_param *a = mdl_param_info(m, i), *b = mdl_param_info(r, i);
            same &= !strcmp(a->name, b->name) && !strcmp(a->unit, b->unit) &&
                    a->log_scale == b->log_scale;
            dv = fmax(dv, fabs(a->value - b->value) / fmax(fabs(a->value), 1e-300));
            dv = fmax(dv, fabs(a->hi - b->hi) / fmax(fabs(a->hi), 1e-300));
        }
        CHECK(same && dv < 1e-9, "%s: names, units and values survive (%.2g)", names[v], dv);
        for (int i = 0; same && i < mdl_ndof(m); i++)
            same &= !strcmp(mdl_dof_name(m, i), mdl_dof_name(r, i));
        CHECK(same && mdl_nconnector(r) == mdl_nconnector(m) &&
                  mdl_is_frequency_dependent(r) == mdl_is_frequency_dependent(m),
              "%s: DOFs and parts survive", names[v]);
        double d = frf_diff(m, r);
        CHECK(d < 1e-8, "%s: the read model's FRFs equal the written one's (%.2g)", names[v],
              d);
        mdl_free(m);
        mdl_free(r);
    }
    /* embedded in a fit.json-like object under "model" */
    mdl_model *m = spider(0);
    ema_json_guard g = {0};
    json_t *root = json_object();
    json_object_set_new(root, "format", json_string("ema-fit-1"));
    json_object_set_new(root, "specimen", json_string("GP-001"));
    json_object_set_new(root, "model", mdl_to_json(m, &g));
    char path[128];
    path_of(path, sizeof path, "fit.json");
    ema_error e;
    CHECK(ema_json_write(root, &g, path, &e) == EMA_OK, "fit.json with an embedded model");
    json_decref(root);
    mdl_model *r = mdl_read_file(path, &e);
    CHECK(r && frf_diff(m, r) < 1e-8, "the model is read back from fit.json's \"model\"");
    mdl_free(r);
    mdl_free(m);
}

/* Write the JSON of spider(variant) after edit() into name; read it;
 * return the error code and check that the error names the file. */
static ema_status bad_file_of(int variant, const char *name, void (*edit)(json_t *),
                              const char *want)
{
    mdl_model *m = spider(variant);
    ema_json_guard g = {0};
    json_t *root = mdl_to_json(m, &g);
    mdl_free(m);
    edit(root);
    char path[128];
    path_of(path, sizeof path, name);
    ema_error e;
    FILE *fp = fopen(path, "w");
    json_dumpf(root, fp, JSON_INDENT(1));
    fclose(fp);
    json_decref(root);
    ema_error_clear(&e);
    mdl_model *r = mdl_read_file(path, &e);
    CHECK(r == NULL && !strcmp(e.file, path) && strstr(e.message, want),
          "%s refused naming the file and '%s': %s: %s", name, want, e.file, e.message);
    mdl_free(r);
    unlink(path);
    return e.code;
}

static ema_status bad_file(const char *name, void (*edit)(json_t *), const char *want)
{
    return bad_file_of(0, name, edit, want);
}

static json_t *param_named(json_t *root, const char *name)
{
    size_t i;
    json_t *p;
    json_array_foreach(json_object_get(root, "parameters"), i, p)
        if (!strcmp(json_string_value(json_object_get(p, "name")), name))
            return p;
    return NULL;
}

static void drop_value(json_t *root) { json_object_del(param_named(root, "k_leg_f1"), "value"); }
static void negative_mass(json_t *root)
{
    json_t *p = param_named(root, "m_body");
    json_object_set_new(p, "log", json_false());
    json_object_set_new(p, "lo", json_real(-1));
    json_object_set_new(p, "value", json_real(-2.4e-3));
}
static void negative_log_mass(json_t *root)
{
    json_object_set_new(param_named(root, "m_leg_f1"), "value", json_real(-1e-4));
}
static void not_a_number(json_t *root)
{
    json_object_set_new(param_named(root, "c_leg_r2"), "value", json_string("abc"));
}
static void unknown_param(json_t *root)
{
    json_object_set_new(json_array_get(json_object_get(root, "connectors"), 0), "k",
                        json_string("k_nothing"));
}
static void drop_bodies(json_t *root) { json_object_del(root, "bodies"); }
static void wrong_format(json_t *root)
{
    json_object_set_new(root, "format", json_string("ema-model-9"));
}
static void bad_kind(json_t *root)
{
    json_object_set_new(json_array_get(json_object_get(root, "connectors"), 2), "kind",
                        json_string("twist"));
}
static void negative_stiffness(json_t *root)
{
    json_t *p = param_named(root, "k_ground_f2");
    json_object_set_new(p, "log", json_false());
    json_object_set_new(p, "lo", json_real(-100));
    json_object_set_new(p, "value", json_real(-5));
}

/* a factor on a connector the file does not have */
static void factor_unknown_connector(json_t *root)
{
    json_array_append_new(json_object_get(root, "factors"),
                          json_pack("{ssssss}", "connector", "joint_xx9", "k", "k_leg_f1", "c",
                                    "c_leg_f1"));
}
/* a factor whose parameter is linear (a factor is a log-scale quantity) */
static void factor_linear(json_t *root)
{
    json_array_append_new(json_object_get(root, "factors"),
                          json_pack("{ssss}", "connector", "joint_lf1", "k", "y_cm"));
}
static void factors_not_array(json_t *root)
{
    json_object_set_new(root, "factors", json_string("right"));
}

/* a log-frequency shape without its band, with three of its four
 * parameters, and over a band upside down (log-frequency model) */
static json_t *first_connector(json_t *root)
{
    return json_array_get(json_object_get(root, "connectors"), 0);
}
static void shape_no_band(json_t *root) { json_object_del(first_connector(root), "shape_lo_hz"); }
static void shape_three_terms(json_t *root)
{
    json_object_del(first_connector(root), "phase_curve");
}
static void shape_band_reversed(json_t *root)
{
    json_object_set_new(first_connector(root), "shape_lo_hz", json_real(300));
}

static void test_bad_files(void)
{
    CHECK(bad_file("factor-conn.json", factor_unknown_connector, "joint_xx9") == EMA_EFORMAT,
          "factor on an unknown connector: EMA_EFORMAT");
    CHECK(bad_file("factor-linear.json", factor_linear, "factors[0]") == EMA_EARG,
          "factor with a linear parameter: EMA_EARG");
    CHECK(bad_file("factors-type.json", factors_not_array, "factors") == EMA_EFORMAT,
          "factors not an array: EMA_EFORMAT");
    CHECK(bad_file_of(9, "shape-band.json", shape_no_band, "shape_lo_hz") == EMA_EMISSING,
          "log-frequency shape without its band: EMA_EMISSING");
    CHECK(bad_file_of(9, "shape-terms.json", shape_three_terms, "log-frequency shape") ==
              EMA_EARG,
          "log-frequency shape with three of its four parameters: EMA_EARG");
    CHECK(bad_file_of(9, "shape-reversed.json", shape_band_reversed, "0 < lo < hi") == EMA_EARG,
          "log-frequency shape over a band upside down: EMA_EARG");
    CHECK(bad_file("missing-key.json", drop_value, "parameters[") == EMA_EMISSING,
          "missing key: EMA_EMISSING");
    CHECK(bad_file("negative-mass.json", negative_mass, "m_body") == EMA_ERANGE,
          "negative mass: EMA_ERANGE");
    CHECK(bad_file("negative-log-mass.json", negative_log_mass, "m_leg_f1") == EMA_ERANGE,
          "negative log-scale mass: EMA_ERANGE");
    CHECK(bad_file("not-a-number.json", not_a_number, "not a number") == EMA_EFORMAT,
          "non-number: EMA_EFORMAT");
    CHECK(bad_file("unknown-param.json", unknown_param, "k_nothing") == EMA_EMISSING,
          "unknown parameter reference: EMA_EMISSING");
    CHECK(bad_file("no-bodies.json", drop_bodies, "bodies") == EMA_EMISSING,
          "missing bodies: EMA_EMISSING");
    CHECK(bad_file("format.json", wrong_format, "ema-model-9") == EMA_EFORMAT,
          "wrong format tag: EMA_EFORMAT");
    CHECK(bad_file("kind.json", bad_kind, "twist") == EMA_EFORMAT,
          "unknown connector kind: EMA_EFORMAT");
    CHECK(bad_file("negative-k.json", negative_stiffness, "k_ground_f2") == EMA_ERANGE,
          "negative stiffness: EMA_ERANGE");
    char path[128];
    path_of(path, sizeof path, "broken.json");
    FILE *fp = fopen(path, "w");
    fputs("{\n  \"format\": \"ema-model-1\",\n  \"parameters\": [1, 2\n", fp);
    fclose(fp);
    ema_error e;
    mdl_model *r = mdl_read_file(path, &e);
    CHECK(!r && e.code == EMA_EFORMAT && !strcmp(e.file, path) && e.line > 0,
          "truncated JSON: EMA_EFORMAT at %s:%ld", e.file, e.line);
    unlink(path);
    path_of(path, sizeof path, "absent.json");
    r = mdl_read_file(path, &e);
    CHECK(!r && e.code == EMA_EIO && !strcmp(e.file, path), "missing file: EMA_EIO naming it");
    path_of(path, sizeof path, "empty.json");
    fp = fopen(path, "w");
    fclose(fp);
    r = mdl_read_file(path, &e);
    CHECK(!r && e.code == EMA_EFORMAT && !strcmp(e.file, path), "empty file: EMA_EFORMAT");
    unlink(path);
    mdl_model *m = spider(0);
    CHECK(mdl_write_file(m, "/nonexistent-dir/model.json", &e) == EMA_EIO,
          "unwritable folder: EMA_EIO");
    mdl_free(m);
}

int main(void)
{
    th_seed("test_model_files", 1);
    snprintf(dir, sizeof dir, "/tmp/test_model_files.XXXXXX");
    if (!mkdtemp(dir)) {
        CHECK(0, "mkdtemp");
        return th_done();
    }
    test_round_trips();
    test_bad_files();
    char path[128];
    path_of(path, sizeof path, "model.json");
    unlink(path);
    path_of(path, sizeof path, "fit.json");
    unlink(path);
    CHECK(rmdir(dir) == 0, "temporary folder removed (nothing left behind)");
    return th_done();
}
