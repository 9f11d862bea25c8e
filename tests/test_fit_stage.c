/* test_fit_stage.c - the fit and diagnose stages on an output folder: what
 * they write (fit.json readable as a model file, intervals, the mass
 * constraint, diagnosis.json's contract) and one test per bad input, each
 * built inside a temporary folder. */
#define _XOPEN_SOURCE 700
#include <jansson.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "acq_stage.h"
#include "diag.h"
#include "effects.h"
#include "fit_stage.h"
#include "harness.h"
#include "lib/json_lie.h"
#include "lib/tmpdir.h"
#include "identify.h"
#include "uff.h"

static void copy_dir(const char *from, const char *to)
{
    char cmd[12100];
    snprintf(cmd, sizeof cmd, "rm -rf '%.4000s' && cp -r '%.4000s' '%.4000s'", to, from, to);
    if (system(cmd) != 0)
        printf("# copy %s failed\n", from);
}

static void write_text(const char *dir, const char *name, const char *text)
{
    char path[4200];
    snprintf(path, sizeof path, "%.4000s/%s", dir, name);
    FILE *fp = fopen(path, "w");
    if (fp) {
        fputs(text, fp);
        fclose(fp);
    }
}

/* dir/modes.json with the first mode's damping ratio set to v (key
 * "damping_ratio"), or the band moved to [v, 2 v] (key "band_hz"). */
static void edit_modes(const char *dir, const char *key, double v)
{
    char path[4200];
    snprintf(path, sizeof path, "%.4000s/modes.json", dir);
    json_error_t je;
    json_t *root = json_load_file(path, JSON_PRESERVE_ORDER, &je);
    if (!root)
        return;
    if (!strcmp(key, "band_hz"))
        json_object_set_new(root, "band_hz", json_pack("[f,f]", v, 2 * v));
    else
        json_object_set_new(json_array_get(json_object_get(root, "modes"), 0), key, json_real(v));
    json_dump_file(root, path, JSON_INDENT(2) | JSON_PRESERVE_ORDER);
    json_decref(root);
}

static void drop(const char *dir, const char *name)
{
    char path[4200];
    snprintf(path, sizeof path, "%.4000s/%s", dir, name);
    remove(path);
}

static ema_status read_fit(const char *path, ema_error *err)
{
    fit_result *r = NULL;
    ema_status st = fit_result_read(path, &r, err);
    fit_result_free(r);
    return st;
}

/* dir/frf.uff rewritten with every transmissibility cut to its first line
 * (the reader accepts such datasets); 0 on success. */
static int one_line_frf(const char *dir)
{
    char path[4200], out[4300];
    snprintf(path, sizeof path, "%.4000s/frf.uff", dir);
    snprintf(out, sizeof out, "%.4000s/frf_one.uff", dir);
    uff_file *u = NULL;
    ema_error err;
    if (uff_read_file(path, &u, &err) != EMA_OK)
        return -1;
    FILE *fp = fopen(out, "w");
    int bad = !fp;
    for (size_t i = 0; i < uff_count(u) && !bad; i++) {
        if (uff_type(u, i) == 58) {
            uff_58 r = *uff_get_58(u, i);
            r.num_pts = 1;
            bad = uff_write_58(fp, out, &r, &err) != EMA_OK;
        } else if (uff_type(u, i) == 2411) {
            const uff_nodes *nd = uff_get_nodes(u, i);
            bad = uff_write_2411(fp, out, nd->node, (size_t)nd->nnode, &err) != EMA_OK;
        }
    }
    if (fp)
        bad |= fclose(fp) != 0;
    uff_file_free(u);
    return bad || rename(out, path) != 0 ? -1 : 0;
}

static fit_stage_params quick_fit(void)
{
    fit_stage_params p = fit_stage_default_params();
    p.calib.lsq.n_starts = 2;
    p.max_lines = 60;
    return p;
}

int main(void)
{
    th_seed("test_fit_stage", 5);
    char tmp[] = "/tmp/ema_test_fit_stage_XXXXXX";
    if (!mkdtemp(tmp)) {
        CHECK(0, "temporary folder");
        return th_done();
    }
    char sess[4200], out[4200], bad[4200], path[4300];
    snprintf(sess, sizeof sess, "%s/session", tmp);
    snprintf(out, sizeof out, "%s/out", tmp);
    snprintf(bad, sizeof bad, "%s/bad", tmp);
    ema_error err;
    fx_params fx;
    fx_default_params(&fx);
    fx.seed = 5;
    fx_truth truth;
    CHECK(fx_write_session(sess, &fx, &truth, &err) == EMA_OK, "synthetic session written");
    acq_params ap = acq_default_params();
    idf_params ip = idf_default_params();
    int nmode = 0;
    CHECK(acq_stage_run(sess, out, &ap, NULL, NULL, &err) == EMA_OK, "acquire (%s)", err.message);
    CHECK(idf_stage_run(out, &ip, &nmode, &err) == EMA_OK && nmode >= 3, "identify: %d modes",
          nmode);

    fit_stage_params fp = quick_fit();
    ema_status st = fit_stage_run(out, NULL, &fp, &err);
    CHECK(st == EMA_OK, "fit stage runs (%s)", st ? err.message : "ok");
    snprintf(path, sizeof path, "%s/fit.json", out);
    json_error_t je;
    json_t *fj = json_load_file(path, 0, &je);
    CHECK(fj != NULL, "fit.json is JSON");
    if (fj) {
        json_t *mass = json_object_get(fj, "mass");
        double mg = json_number_value(json_object_get(mass, "model_g"));
        double sg = json_number_value(json_object_get(mass, "session_g"));
        CHECK(json_is_true(json_object_get(mass, "constrained")) && fabs(mg / sg - 1) < 0.02,
              "total mass held to session.ini mass_g (%.4f vs %.4f g)", mg, sg);
        json_t *pars = json_object_get(fj, "parameters"), *pa;
        size_t i;
        int with_ci = 0, ci_brackets = 1;
        json_array_foreach(pars, i, pa)
        {
            json_t *ci = json_object_get(pa, "ci95");
            if (json_is_array(ci)) {
                with_ci++;
                double v = json_number_value(json_object_get(pa, "value"));
                ci_brackets &= json_number_value(json_array_get(ci, 0)) <= v &&
                               v <= json_number_value(json_array_get(ci, 1));
            }
        }
        CHECK(with_ci >= 10 && ci_brackets, "%d fitted parameters with a 95 %% interval around "
              "the value", with_ci);
        json_t *modes = json_object_get(fj, "modes");
        CHECK((int)json_array_size(modes) == nmode, "every identified mode listed (%zu)",
              json_array_size(modes));
        CHECK(json_is_object(json_object_get(fj, "identifiability")) &&
                  json_is_array(json_object_get(json_object_get(fj, "identifiability"),
                                                "weakest_directions")),
              "identifiability with the weakest directions");
        json_decref(fj);
    }
    /* the typed reader: write -> read -> write, and every key checked */
    fit_result *fr = NULL;
    char again[4300];
    snprintf(again, sizeof again, "%s/fit_again.json", tmp);
    CHECK(fit_result_read(path, &fr, &err) == EMA_OK, "fit.json reads (%s)", err.message);
    if (fr) {
        ema_json_guard g = {0};
        json_t *j = fit_result_json(fr, &g);
        CHECK(j && ema_json_write(j, &g, again, &err) == EMA_OK && tmpdir_same_text(path, again),
              "fit.json: write -> read -> write is byte-identical");
        json_decref(j);
        CHECK(fr->nmode == nmode && fr->nparam == 32 && fr->model, "%d modes, %d parameters",
              fr->nmode, fr->nparam);
    }
    fit_result_free(fr);
    fj = json_load_file(path, 0, &je);
    static const char *const fit_optional[] = {"sd_ln", "sd", "at_bound", "session_id", NULL};
    jl_report lie;
    if (fj)
        jl_mutate_all(fj, tmp, "fit_lie.json", "model", fit_optional, read_fit, &lie);
    CHECK(fj && lie.tried > 200 && lie.refused == lie.tried && lie.named == lie.refused,
          "fit.json: %d removed or mistyped keys, %d refused, %d naming the key%s%s", lie.tried,
          lie.refused, lie.named, lie.first_bad[0] ? "; first not: " : "", lie.first_bad);
    json_decref(fj);
    mdl_model *m = mdl_read_file(path, &err);
    CHECK(m != NULL && mdl_nparam(m) == 32,
          "fit.json reads back as a model file (23 parameters and 9 of nuisance geometry)");
    mdl_free(m);
    char *table = NULL;
    CHECK(fit_stage_table(out, &table, &err) == EMA_OK && table && strstr(table, "MAC") &&
              strstr(table, "paired"),
          "Table 2 text");
    free(table);

    diag_params dp = diag_default_params();
    st = diag_stage_run(out, NULL, &dp, &err);
    CHECK(st == EMA_OK, "diagnose stage runs (%s)", st ? err.message : "ok");
    snprintf(path, sizeof path, "%s/diagnosis.json", out);
    json_t *dj = json_load_file(path, 0, &je);
    if (dj) {
        /* the session hides no effect (fx default cause none): any other
         * word, including one from the contract's list, is wrong */
        const char *cause = json_string_value(json_object_get(dj, "cause"));
        CHECK(fx.cause == FX_NONE && cause && !strcmp(cause, "none"),
              "a session with no hidden effect is diagnosed none (%s)", cause ? cause : "null");
        CHECK(json_array_size(json_object_get(dj, "candidates")) == DIAG_NCANDIDATES,
              "every candidate listed");
        json_t *be = json_object_get(json_object_get(dj, "baseline"), "errors");
        json_t *xe = json_object_get(json_object_get(dj, "extended"), "errors");
        CHECK(be && xe && json_object_get(be, "frf_error_heldout") &&
                  json_object_get(xe, "frf_error_heldout") && json_object_get(dj, "gain"),
              "baseline and extended carry the same held-out figures, and a gain");
        CHECK(json_is_object(json_object_get(dj, "baseline_failures")) &&
                  json_is_object(json_object_get(dj, "patterns")),
              "where the baseline fails, and the patterns");
        json_decref(dj);
    } else {
        CHECK(0, "diagnosis.json is JSON");
    }
    CHECK(diag_stage_table(out, &table, &err) == EMA_OK && strstr(table, "cause:"),
          "diagnosis table text");
    free(table);

    /* the typed reader on the stage's file: write -> read -> write */
    diag_result *dr = NULL;
    snprintf(again, sizeof again, "%s/diagnosis_again.json", tmp);
    CHECK(diag_result_read(path, &dr, &err) == EMA_OK, "diagnosis.json reads (%s)", err.message);
    if (dr) {
        ema_json_guard g = {0};
        json_t *j = diag_result_json(dr, &g);
        CHECK(j && ema_json_write(j, &g, again, &err) == EMA_OK && tmpdir_same_text(path, again),
              "diagnosis.json: write -> read -> write is byte-identical");
        json_decref(j);
    }
    diag_result_free(dr);

    /* the diagnosis in memory, without JSON: the same result as the stage */
    fit_inputs in;
    char fitjson[4300];
    snprintf(fitjson, sizeof fitjson, "%s/fit.json", out);
    mdl_model *start = mdl_read_file(fitjson, &err);
    dr = NULL;
    if (start && fit_inputs_load(out, NULL, 1, dp.max_lines, &in, &err) == EMA_OK) {
        st = diag_run(&in, start, &dp, &dr, &err);
        CHECK(st == EMA_OK && dr, "diag_run in memory (%s)", st ? err.message : "ok");
        if (dr) {
            int best = -1, nok = 0;
            for (int c = 0; c < DIAG_NCANDIDATES; c++)
                if (dr->cand[c].ok) {
                    nok++;
                    if (best < 0 || dr->cand[c].E_heldout < dr->cand[best].E_heldout)
                        best = c;
                    CHECK_CLOSE(dr->cand[c].z,
                                diag_improvement_z(dr->base_e_pt, dr->cand[c].e_pt, dr->test_ok,
                                                   dr->npoint),
                                1e-12, "candidate %d: z from its per-point errors", c);
                }
            int held = 0;
            for (int o = 0; o < dr->npoint; o++)
                held += dr->test_ok[o];
            CHECK(best == dr->best && held == dr->heldout_points && nok > 0,
                  "best = lowest held-out error (%d, %d); %d held-out points", best, dr->best,
                  held);
            ema_json_guard g = {0};
            json_t *j = diag_result_json(dr, &g);
            CHECK(j && ema_json_write(j, &g, again, &err) == EMA_OK &&
                      tmpdir_same_text(path, again),
                  "diag_run's result is what the stage wrote");
            json_decref(j);
        }
        fit_inputs_free(&in);
    } else {
        CHECK(0, "inputs for diag_run (%s)", err.message);
    }
    diag_result_free(dr);
    mdl_free(start);

    /* bad inputs, one each */
    copy_dir(out, bad);
    drop(bad, "modes.json");
    st = fit_stage_run(bad, NULL, &fp, &err);
    CHECK(st == EMA_EIO && strstr(err.file, "modes.json"), "missing modes.json: %s: %s",
          err.file, err.message);

    copy_dir(out, bad);
    write_text(bad, "modes.json", "{\"modes\": [\n  {\"frequency_hz\": 30,\n");
    st = fit_stage_run(bad, NULL, &fp, &err);
    CHECK(st == EMA_EFORMAT && strstr(err.file, "modes.json") && err.line > 0,
          "truncated modes.json: %s:%ld: %s", err.file, err.line, err.message);

    copy_dir(out, bad);
    edit_modes(bad, "damping_ratio", 0);
    st = fit_stage_run(bad, NULL, &fp, &err);
    CHECK(st == EMA_ERANGE && strstr(err.file, "modes.json"), "zero damping ratio: %s",
          err.message);

    copy_dir(out, bad);
    write_text(bad, "modes.json", "{\"band_hz\": [20, 200]}\n");
    st = fit_stage_run(bad, NULL, &fp, &err);
    CHECK(st == EMA_EMISSING && strstr(err.file, "modes.json"), "no modes array: %s",
          err.message);

    copy_dir(out, bad);
    edit_modes(bad, "band_hz", 5000);
    st = fit_stage_run(bad, NULL, &fp, &err);
    CHECK(st == EMA_EDATA && strstr(err.file, "frf.uff"), "a band without lines: %s",
          err.message);

    copy_dir(out, bad);
    drop(bad, "frf.uff");
    st = fit_stage_run(bad, NULL, &fp, &err);
    CHECK(st != EMA_OK && strstr(err.file, "frf.uff"), "missing frf.uff: %s: %s", err.file,
          err.message);

    /* one line per dataset: there is no second abscissa to compare */
    copy_dir(out, bad);
    CHECK(one_line_frf(bad) == 0, "a frf.uff with one line per dataset written");
    st = fit_stage_run(bad, NULL, &fp, &err);
    CHECK(st == EMA_EFORMAT && strstr(err.file, "frf.uff") && err.line > 0 &&
              strstr(err.message, "1 line"),
          "one-line datasets refused: %s:%ld: %s", err.file, err.line, err.message);

    copy_dir(out, bad);
    drop(bad, "coherence.uff");
    st = fit_stage_run(bad, NULL, &fp, &err);
    CHECK(st != EMA_OK && strstr(err.file, "coherence.uff"), "missing coherence.uff: %s",
          err.message);

    copy_dir(out, bad);
    write_text(bad, "frf.uff", "    -1\n    58\nnot a dataset\n");
    st = fit_stage_run(bad, NULL, &fp, &err);
    CHECK(st != EMA_OK && strstr(err.file, "frf.uff"), "garbage frf.uff: %s:%ld: %s", err.file,
          err.line, err.message);

    copy_dir(out, bad);
    drop(bad, "frf_repeats.uff");
    st = diag_stage_run(bad, NULL, &dp, &err);
    CHECK(st != EMA_OK && strstr(err.file, "frf_repeats.uff"), "diagnose without "
          "frf_repeats.uff: %s", err.message);

    copy_dir(out, bad);
    st = fit_stage_run(bad, "/nonexistent/session", &fp, &err);
    CHECK(st != EMA_OK && strstr(err.file, "/nonexistent/session"),
          "a named session that cannot be read: %s: %s", err.file, err.message);

    st = fit_stage_run("/nonexistent/out", NULL, &fp, &err);
    CHECK(st == EMA_EIO, "a missing output folder: %s: %s", err.file, err.message);

    tmpdir_remove(tmp);
    return th_done();
}
