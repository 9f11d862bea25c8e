/* test_cues_stage.c - the cues stage (cues/cues_stage.h) and `ema cues`:
 *   - cues_compute's numbers are mdl_cues's, the per-frequency bound is the
 *     line's, the mean is the mean;
 *   - cues.json: write -> read -> write byte-identical; every key removed
 *     or mistyped refused with the key named;
 *   - the variations change what they say (a stiffer joint, a longer leg)
 *     and nothing else;
 *   - `ema cues` on a folder holding only a model as fit.json writes
 *     cues.json, cues.csv and both figures; bad options exit 2, a folder
 *     without fit.json exits 1 and writes nothing;
 *   - `ema run --cues` times the stage and the report shows its section,
 *     saying so when fit.json is newer than cues.json. */
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "cues_stage.h"
#include "harness.h"
#include "json_in.h"
#include "lib/json_lie.h"
#include "lib/session_gen.h"
#include "lib/tmpdir.h"
#include "model.h"

static const double two_pi = 6.283185307179586;

static mdl_model *baseline(void)
{
    mdl_spider_params p;
    mdl_spider_options o;
    mdl_spider_default_params(&p);
    mdl_spider_default_options(&o);
    mdl_model *m = NULL;
    ema_error err;
    mdl_spider_create(&p, &o, &m, &err);
    return m;
}

static void small_params(cues_params *p)
{
    cues_default_params(p);
    p->cues.band_hz[0] = 30;
    p->cues.band_hz[1] = 150;
    p->cues.df_hz = 2;
    p->cue_step_hz = 40;
}

static void test_compute(void)
{
    mdl_model *m = baseline();
    cues_params p;
    small_params(&p);
    const mdl_model *ms[2] = {m, NULL};
    const char *names[2] = {"baseline", "propagation"}, *src[2] = {"here", "reference"};
    cues_file *f = NULL;
    ema_error err;
    ema_status st = cues_compute(2, ms, names, src, &p, &f, &err);
    CHECK(st == EMA_OK && f && f->nmodel == 2 && f->nf == 4,
          "two models, cue frequencies 30, 70, 110, 150 Hz (%d)", f ? f->nf : -1);
    if (!f) {
        mdl_free(m);
        return;
    }
    mdl_cues *c = NULL;
    mdl_cues_create(m, &p.cues, &c, &err);
    int nl = mdl_cues_nfreq(c);
    double *jl = malloc(sizeof *jl * nl);
    double complex *s = malloc(sizeof *s * MDL_NLEG * nl);
    double worst = 0, sum = 0;
    for (int a = 0; a < CUES_NAZ; a++) {
        double az = a * two_pi / CUES_NAZ;
        double J = mdl_cues_fisher(c, az, jl);
        mdl_cues_signal(c, az, s, NULL);
        worst = fmax(worst, fabs(f->model[0].acuity_deg[a] - 360 / two_pi / sqrt(J)));
        sum += f->model[0].acuity_deg[a];
        for (int k = 0; k < f->nf; k++) {
            int line = (int)lround((f->freq_hz[k] - p.cues.band_hz[0]) / p.cues.df_hz);
            worst = fmax(worst, fabs(f->model[0].acuity_line_deg[(size_t)a * f->nf + k] -
                                     fmin(360 / two_pi / sqrt(jl[line]), p.cap_deg)));
            for (int i = 0; i < MDL_NLEG; i++) {
                double complex v = s[(size_t)i * nl + line];
                size_t at = ((size_t)i * CUES_NAZ + a) * f->nf + k;
                worst = fmax(worst, fabs(f->model[0].amplitude[at] - cabs(v)));
                worst = fmax(worst, fabs(f->model[0].phase_deg[at] - carg(v) * 360 / two_pi));
            }
        }
    }
    CHECK(worst < 1e-9, "the file's acuity, per-line bound, amplitude and phase are mdl_cues's "
                        "(worst %.2e)", worst);
    CHECK_CLOSE(f->model[0].mean_acuity_deg, sum / CUES_NAZ, 1e-12, "mean acuity is the mean");
    CHECK(!strcmp(f->model[1].source, "reference"), "the reference keeps its source");
    free(jl);
    free(s);
    mdl_cues_free(c);
    cues_file_free(f);
    mdl_free(m);
}

static ema_status read_cues(const char *path, ema_error *err)
{
    cues_file *f = NULL;
    ema_status st = cues_file_read(path, &f, err);
    cues_file_free(f);
    return st;
}

static int write_file(const cues_file *f, const char *path)
{
    ema_json_guard g;
    memset(&g, 0, sizeof g);
    ema_error err;
    json_t *root = cues_file_json(f, &g);
    int rc = ema_json_write(root, &g, path, &err) ? -1 : 0;
    json_decref(root);
    return rc;
}

static void test_file(const char *dir)
{
    mdl_model *m = baseline();
    cues_params p;
    small_params(&p);
    p.cues.band_hz[1] = 40; /* one cue frequency keeps the mutations few */
    const mdl_model *ms[2] = {m, NULL};
    const char *names[2] = {"baseline", "propagation"}, *src[2] = {"fit.json", "reference"};
    cues_file *f = NULL, *back = NULL;
    ema_error err;
    cues_compute(2, ms, names, src, &p, &f, &err);
    snprintf(f->cause, sizeof f->cause, "none");
    char p1[512], p2[512];
    snprintf(p1, sizeof p1, "%s/one.json", dir);
    snprintf(p2, sizeof p2, "%s/two.json", dir);
    int ok = write_file(f, p1) == 0 && cues_file_read(p1, &back, &err) == EMA_OK &&
             write_file(back, p2) == 0 && tmpdir_same_text(p1, p2);
    CHECK(ok, "cues.json: write -> read -> write byte-identical%s%s", ok ? "" : ": ",
          ok ? "" : err.message);
    CHECK(back && !strcmp(back->cause, "none") && back->nmodel == 2 &&
              !strcmp(back->model[1].name, "propagation"),
          "cause and model names read back");
    /* every key and element but the legs' thousands of cues (each mutation
       rewrites the whole file); the legs' own shapes are mutated below */
    json_error_t je;
    json_t *root = json_load_file(p1, 0, &je);
    json_t *one = root ? json_deep_copy(root) : NULL;
    if (one)
        json_array_remove(json_object_get(one, "models"), 1);
    jl_report rep;
    memset(&rep, 0, sizeof rep);
    if (one)
        jl_mutate_all(one, dir, "mutated.json", "legs", NULL, read_cues, &rep);
    CHECK(one && rep.tried > 250 && rep.refused == rep.tried,
          "every removed or mistyped key refused: %d of %d%s%s", rep.refused, rep.tried,
          rep.first_bad[0] ? "; first not: " : "", rep.first_bad);
    CHECK(one && rep.named == rep.refused, "each refusal names the file and the key: %d of %d",
          rep.named, rep.refused);
    json_decref(one);
    static const char *const legs_bad[][2] = {
        {"no leg C", "models[0].legs.C"},
        {"leg C's amplitude a string", "models[0].legs.C.amplitude"},
        {"a row of leg C's phases gone", "models[0].legs.C.phase_deg"},
        {"an element of a row gone", "models[0].legs.C.amplitude[5]"},
        {"an element a string", "models[0].legs.C.amplitude[5][0]"},
    };
    for (int b = 0; b < 5 && root; b++) {
        json_t *x = json_deep_copy(root);
        json_t *legs = json_object_get(json_array_get(json_object_get(x, "models"), 0), "legs");
        json_t *c = json_object_get(legs, "C");
        json_t *amp = json_object_get(c, "amplitude");
        switch (b) {
        case 0: json_object_del(legs, "C"); break;
        case 1: json_object_set_new(c, "amplitude", json_string("loud")); break;
        case 2: json_array_remove(json_object_get(c, "phase_deg"), 7); break;
        case 3: json_array_remove(json_array_get(amp, 5), 0); break;
        default: json_array_set_new(json_array_get(amp, 5), 0, json_string("1")); break;
        }
        json_dump_file(x, p2, JSON_INDENT(2) | JSON_PRESERVE_ORDER);
        json_decref(x);
        ema_status st = read_cues(p2, &err);
        CHECK(st != EMA_OK && strstr(err.message, legs_bad[b][1]) && strstr(err.file, "two.json"),
              "%s: refused naming %s (%s)", legs_bad[b][0], legs_bad[b][1], err.message);
    }
    if (root) {
        json_t *x = json_deep_copy(root);
        json_object_set_new(x, "cause", json_string("bananas"));
        json_dump_file(x, p2, JSON_INDENT(2) | JSON_PRESERVE_ORDER);
        json_decref(x);
        CHECK(read_cues(p2, &err) != EMA_OK && strstr(err.message, "cause"),
              "a cause that is not diagnosis.json's word refused (%s)", err.message);
    }
    json_decref(root);
    /* values of the right type that are not possible */
    char *text = tmpdir_slurp(p1);
    char *at = text ? strstr(text, "\"phase_deg\": [") : NULL;
    at = at ? strstr(at, "[\n") : NULL;
    at = at ? strstr(at + 2, "[\n") : NULL;
    if (at) {
        char *num = at + 2;
        while (*num == ' ')
            num++;
        char *end = num;
        while (*end && *end != ',' && *end != '\n')
            end++;
        char *rest = malloc(strlen(text) + 16);
        sprintf(rest, "%.*s400%s", (int)(num - text), text, end);
        tmpdir_write(p2, rest);
        free(rest);
        ema_status st = read_cues(p2, &err);
        CHECK(st != EMA_OK && strstr(err.message, "phase_deg[0]"),
              "a phase of 400 deg refused naming it: %s", err.message);
    } else
        CHECK(0, "the file has phase rows");
    free(text);
    cues_file_free(back);
    cues_file_free(f);
    mdl_free(m);
}

static void test_variations(const char *dir)
{
    mdl_model *m = baseline();
    ema_error err;
    char path[512];
    snprintf(path, sizeof path, "%s/fit.json", dir);
    CHECK(mdl_write_file(m, path, &err) == EMA_OK, "a model written as fit.json");
    cues_params p;
    small_params(&p);
    p.vary = CUES_VARY_ALL;
    cues_file *f = NULL;
    ema_status st = cues_stage_run(dir, &p, &f, &err);
    CHECK(st == EMA_OK && f && f->nmodel == 8, "stage: baseline, propagation, six variations "
                                                "(%d models)%s", f ? f->nmodel : 0,
          st ? err.message : "");
    if (!f) {
        mdl_free(m);
        return;
    }
    CHECK(!f->cause[0], "no diagnosis.json: no cause, no extended model (%s)",
          cues_file_find(f, "extended") < 0 ? "none" : "one");
    /* the variations' own references, built by hand */
    const char *which[3] = {"baseline joint-stiffness x2", "baseline leg-span x1.2",
                            "baseline body-mass x0.5"};
    for (int v = 0; v < 3; v++) {
        mdl_model *x = NULL;
        mdl_copy(m, &x, &err);
        for (int i = 0; i < mdl_nparam(x); i++) {
            const char *nm = mdl_param_info(x, i)->name;
            double val = mdl_param_get(x, i);
            if ((v == 0 && !strncmp(nm, "k_leg_", 6)) || (v == 2 && !strcmp(nm, "m_body")))
                mdl_param_set(x, i, val * (v == 0 ? 2.0 : 0.5), &err);
        }
        if (v == 1) {
            mdl_spider_params sp;
            mdl_spider_default_params(&sp);
            for (int leg = 0; leg < MDL_NLEG; leg++) {
                char nm[32];
                snprintf(nm, sizeof nm, "ground_%s", mdl_leg_names[leg]);
                int g = mdl_connector_find(x, nm);
                const mdl_connector *c = mdl_connector_info(x, g);
                int end = c->a.kind == MDL_AT_GROUND ? 0 : 1;
                mdl_connector_move(x, g, end,
                                   sp.joint_xy[leg][0] + 1.2 * (sp.claw_xy[leg][0] - sp.joint_xy[leg][0]),
                                   sp.joint_xy[leg][1] + 1.2 * (sp.claw_xy[leg][1] - sp.joint_xy[leg][1]),
                                   &err);
            }
        }
        const mdl_model *ms[1] = {x};
        const char *names[1] = {"x"}, *src[1] = {"x"};
        cues_file *r = NULL;
        cues_compute(1, ms, names, src, &p, &r, &err);
        int i = cues_file_find(f, which[v]);
        double worst = i < 0 || !r ? 1 : 0;
        for (int a = 0; i >= 0 && r && a < CUES_NAZ; a++)
            worst = fmax(worst, fabs(f->model[i].acuity_deg[a] / r->model[0].acuity_deg[a] - 1));
        CHECK(worst < 1e-12, "%s = the model changed by hand (%.2e)", which[v], worst);
        cues_file_free(r);
        mdl_free(x);
    }
    cues_file_free(f);
    mdl_free(m);
}

static int file_exists(const char *dir, const char *name)
{
    char path[600];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    struct stat sb;
    return stat(path, &sb) == 0 && sb.st_size > 0;
}

static void test_cli(const char *dir)
{
    const char *ema = th_ema_bin();
    char cmd[2048], errp[600], msg[1024];
    snprintf(errp, sizeof errp, "%s/stderr.txt", dir);
    snprintf(cmd, sizeof cmd, "%s cues %s --band 20,100 --speed 45 -q", ema, dir);
    if (system("gnuplot --version >/dev/null 2>&1") != 0)
        TH_SKIP("gnuplot is not installed: ema cues draws its figures with it");
    else {
        int rc = tmpdir_run(cmd, errp, msg, sizeof msg);
        CHECK(rc == 0 && file_exists(dir, "cues.json") && file_exists(dir, "cues.csv") &&
                  file_exists(dir, "cues_acuity.png") && file_exists(dir, "cues_legs.png"),
              "ema cues writes cues.json, cues.csv and both figures (exit %d%s%s)", rc,
              msg[0] ? ": " : "", msg);
        char path[600];
        snprintf(path, sizeof path, "%s/cues.json", dir);
        cues_file *f = NULL;
        ema_error err;
        CHECK(cues_file_read(path, &f, &err) == EMA_OK && f->wave.speed_m_s == 45 &&
                  f->wave.band_hz[1] == 100 && f->nmodel == 2,
              "its cues.json reads back with the options given");
        cues_file_free(f);
    }
    const char *bad[] = {"--speed 0", "--band 50,20", "--noise -1", "--vary legs",
                         "--substrate mud", ""};
    for (int i = 0; i < 6; i++) {
        snprintf(cmd, sizeof cmd, "%s cues %s %s -q", ema, i == 5 ? "" : dir, bad[i]);
        int rc = tmpdir_run(cmd, errp, msg, sizeof msg);
        CHECK(rc == 2, "'ema cues %s' is a usage error (exit %d: %s)", i == 5 ? "" : bad[i], rc,
              msg);
    }
    char empty[600];
    snprintf(empty, sizeof empty, "%s/empty", dir);
    mkdir(empty, 0755);
    snprintf(cmd, sizeof cmd, "%s cues %s -q", ema, empty);
    int rc = tmpdir_run(cmd, errp, msg, sizeof msg);
    CHECK(rc == 1 && strstr(msg, "fit.json") && tmpdir_count(empty) == 0,
          "a folder without fit.json: exit 1 naming it, nothing written (%d: %s)", rc, msg);
}

static void test_run(const char *dir, uint64_t seed)
{
    if (system("gnuplot --version >/dev/null 2>&1") != 0) {
        TH_SKIP("gnuplot is not installed: the report draws its figures with it");
        return;
    }
    char session[512], out[512], cmd[2048], path[600];
    snprintf(session, sizeof session, "%s/session", dir);
    snprintf(out, sizeof out, "%s/out", dir);
    CHECK(session_gen_small(session, "C-1", seed) == 0, "small session written");
    snprintf(cmd, sizeof cmd, "%s run %s -o %s --cues --quiet >/dev/null", th_ema_bin(), session,
             out);
    CHECK(run_status(cmd) == 0, "ema run --cues succeeds");
    snprintf(path, sizeof path, "%s/run.json", out);
    char *run = tmpdir_slurp(path);
    CHECK(run && strstr(run, "\"stage\": \"cues\""), "run.json times the cues stage");
    free(run);
    snprintf(path, sizeof path, "%s/report.html", out);
    char *html = tmpdir_slurp(path);
    CHECK(html && strstr(html, "<h2 id=\"cues\">Direction sensing</h2>") &&
              strstr(html, "<td>propagation</td>"),
          "the report has the Direction sensing section with the propagation reference");
    free(html);
    /* a refit after the cues: the report says the cues are of older models */
    snprintf(cmd, sizeof cmd, "sleep 0.02 && touch %s/fit.json && %s report %s --quiet", out,
             th_ema_bin(), out);
    CHECK(run_status(cmd) == 0, "ema report after fit.json changed");
    html = tmpdir_slurp(path);
    CHECK(html && strstr(html, "cues.json is older than fit.json"),
          "the report says cues.json is older than fit.json");
    free(html);
    snprintf(path, sizeof path, "%s/cues.json", out);
    cues_file *f = NULL;
    ema_error err;
    CHECK(cues_file_read(path, &f, &err) == EMA_OK && f->cause[0] &&
              (cues_file_find(f, "extended") >= 0) == (strcmp(f->cause, "none") &&
                                                       strcmp(f->cause, "unexplained")),
          "cues.json has the extended model exactly when the diagnosis adopts one (cause %s)",
          f ? f->cause : "?");
    cues_file_free(f);
}

int main(void)
{
    uint64_t seed = th_seed("test_cues_stage", 27);
    char dir[256];
    if (tmpdir_make("test_cues_stage", dir, sizeof dir)) {
        CHECK(0, "scratch folder");
        return th_done();
    }
    test_compute();
    test_file(dir);
    test_variations(dir);
    test_cli(dir);
    test_run(dir, seed);
    tmpdir_remove(dir);
    return th_done();
}
