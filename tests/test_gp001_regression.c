/* test_gp001_regression.c - the results of the shipped sample session
 * (sample_data/GP-001, or EMA_GP001) through one `ema run`: its modes, the
 * Table 2 figures (model against identified modes), the fit's summary
 * errors, the cause and the gain, each against a stated tolerance.
 *
 * These are regression figures, not truth: GP-001 is a real measurement
 * whose parameters nobody knows.  A change that moves them by more than the
 * tolerance fails here on purpose.  When a change is meant to move them
 * (a better identification, a new fit rule, a new decision rule), update
 * the table below deliberately, in the same commit, and say so in the
 * commit message; docs/reliability.md says where the figures came from.
 *
 * Figures of commit 647c73b (2026-12-15): 5 modes, cause body-split.  The
 * identified f and zeta moved with the maximum-likelihood refinement of
 * identify (issue 12): modes 1-2 from 30.13/0.416 and 36.98/0.162 to
 * 31.84/0.225 and 37.73/0.176 (Table 2: 31.75/0.227, 37.65/0.175); the
 * model-side figures stayed within their tolerances.  The diagnosis
 * figures moved deliberately with the held-out weights (training repeats'
 * coherence) and the FRF-dominated diagnosis fits (frf_share 1e4): gain
 * 0.696 -> 0.656, excess explained 0.725 -> 0.706, baseline 24.7 -> 14.1
 * times the (no longer biased) noise floor, z 2.1, still body-split.
 * Then moved deliberately by the physical bounds (issue 11 item 2: the fit
 * is no longer held to a decade around the tuned defaults) and the
 * null-distribution rule (item 4): Table 2 damping errors of modes 1-4
 * from -0.173/-0.178/0.079/0.061 to -0.053/-0.032/-0.004/-0.073 (mean
 * |dz| 0.147 -> 0.082), FRF error 0.144 -> 0.124; the diagnosis stays
 * body-split at p 0.001, gain 0.654, explained 0.704, 14.0 x noise.
 * Then moved deliberately (2026-12-18) by the nuisance geometry in every
 * fitted model (issue 11 item 3: centre of mass, joint positions, the
 * legs' pivot, joint lever and inertia coupling): Table 2 damping errors
 * -0.053/-0.032/-0.004/-0.073/+0.248 -> -0.033/+0.048/-0.007/-0.174/+0.252
 * (mean |dz| 0.082 -> 0.103), FRF error 0.124 -> 0.107, MACs 0.96-1.00;
 * the diagnosis stays body-split at p 0.001, gain 0.654 -> 0.755,
 * explained 0.704 -> 0.819, baseline 14.0 -> 12.9 x noise.
 */
#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "lib/report_story.h"
#include "lib/tmpdir.h"

/* One identified mode and its Table 2 row. */
typedef struct {
    double f_hz;      /* identified natural frequency */
    double zeta;      /* identified damping ratio */
    double f_err;     /* fitted model's relative frequency error */
    double zeta_err;  /* fitted model's relative damping error */
    double mac;       /* MAC of the paired model mode */
} gp_mode;

enum { GP_NMODE = 5 };
static const gp_mode expect_modes[GP_NMODE] = {
    {31.840, 0.2250, -0.0000, -0.0330, 0.998},
    {37.727, 0.1757, -0.0001, 0.0483, 0.998},
    {74.147, 0.0921, -0.0000, -0.0066, 1.000},
    {108.450, 0.0762, -0.0007, -0.1744, 0.956},
    {137.540, 0.1029, 0.0004, 0.2521, 0.962},
};

/* Tolerances: identified frequencies to 0.5 %, damping ratios to 15 % of
 * their value (mode 1, MPC 0.19, is the least stable), model frequency
 * errors to 0.5 percentage points, damping errors to 8 points, MACs to
 * 0.03. */
static const double tol_f_rel = 0.005, tol_zeta_rel = 0.15, tol_f_err = 0.005,
                    tol_zeta_err = 0.08, tol_mac = 0.03;

/* The fit's summary (fit.json errors) and the diagnosis. */
static const double expect_mean_f_err = 0.00025, tol_mean_f_err = 0.004;
static const double expect_mean_zeta_err = 0.1029, tol_mean_zeta_err = 0.05;
static const double expect_mean_mac = 0.983, tol_mean_mac = 0.02;
static const double expect_frf_error = 0.107, tol_frf_error = 0.03;
static const char *const expect_cause = "body-split";
static const double expect_gain = 0.755, tol_gain = 0.10;       /* held-out FRF error reduction */
static const double expect_explained = 0.819, tol_explained = 0.10;
static const double expect_excess_ratio = 12.9, tol_excess_ratio = 3; /* baseline / noise */

static double num(json_t *o, const char *key)
{
    json_t *v = json_object_get(o, key);
    return json_is_number(v) ? json_number_value(v) : NAN;
}

static json_t *load(const char *dir, const char *name)
{
    char path[4200];
    snprintf(path, sizeof path, "%.4000s/%s", dir, name);
    json_error_t je;
    json_t *j = json_load_file(path, 0, &je);
    CHECK(j != NULL, "%s is JSON (%s)", name, j ? "ok" : je.text);
    return j;
}

static void check_modes(json_t *mj)
{
    json_t *modes = json_object_get(mj, "modes");
    CHECK(json_array_size(modes) == GP_NMODE, "%d modes identified (%zu)", GP_NMODE,
          json_array_size(modes));
    for (size_t i = 0; i < GP_NMODE && i < json_array_size(modes); i++) {
        json_t *m = json_array_get(modes, i);
        const gp_mode *e = &expect_modes[i];
        CHECK_CLOSE(num(m, "frequency_hz"), e->f_hz, tol_f_rel * e->f_hz,
                    "mode %zu identified at %.2f Hz", i + 1, e->f_hz);
        CHECK_CLOSE(num(m, "damping_ratio"), e->zeta, tol_zeta_rel * e->zeta,
                    "mode %zu damping ratio %.3f", i + 1, e->zeta);
    }
}

static void check_table2(json_t *fj)
{
    json_t *modes = json_object_get(fj, "modes");
    CHECK(json_array_size(modes) == GP_NMODE, "Table 2 lists %d modes (%zu)", GP_NMODE,
          json_array_size(modes));
    for (size_t i = 0; i < GP_NMODE && i < json_array_size(modes); i++) {
        json_t *m = json_array_get(modes, i);
        const gp_mode *e = &expect_modes[i];
        CHECK(json_is_true(json_object_get(m, "paired")), "mode %zu paired with a model mode",
              i + 1);
        CHECK_CLOSE(num(m, "frequency_error"), e->f_err, tol_f_err, "mode %zu frequency error",
                    i + 1);
        CHECK_CLOSE(num(m, "damping_error"), e->zeta_err, tol_zeta_err,
                    "mode %zu damping error", i + 1);
        CHECK(num(m, "mac") >= e->mac - tol_mac, "mode %zu MAC %.3f >= %.3f", i + 1,
              num(m, "mac"), e->mac - tol_mac);
    }
    json_t *er = json_object_get(fj, "errors");
    CHECK(num(er, "paired_modes") == GP_NMODE, "%d of %d modes paired", GP_NMODE, GP_NMODE);
    CHECK_CLOSE(num(er, "mean_abs_frequency_error"), expect_mean_f_err, tol_mean_f_err,
                "mean |frequency error|");
    CHECK_CLOSE(num(er, "mean_abs_damping_error"), expect_mean_zeta_err, tol_mean_zeta_err,
                "mean |damping error|");
    CHECK_CLOSE(num(er, "mean_mac"), expect_mean_mac, tol_mean_mac, "mean MAC");
    CHECK_CLOSE(num(er, "frf_error"), expect_frf_error, tol_frf_error, "FRF error");
    json_t *mass = json_object_get(fj, "mass");
    CHECK(json_is_true(json_object_get(mass, "constrained")) &&
              fabs(num(mass, "model_g") / 3.074 - 1) < 0.01,
          "model mass %.4f g held to the weighed 3.074 g", num(mass, "model_g"));
}

static void check_diagnosis(json_t *dj)
{
    const char *cause = json_string_value(json_object_get(dj, "cause"));
    CHECK(cause && !strcmp(cause, expect_cause), "cause %s (%s)", expect_cause,
          cause ? cause : "null");
    json_t *g = json_object_get(dj, "gain");
    CHECK_CLOSE(num(g, "frf_error_heldout_reduction"), expect_gain, tol_gain,
                "held-out FRF error reduction");
    CHECK_CLOSE(num(g, "excess_error_explained"), expect_explained, tol_explained,
                "share of the baseline's excess error explained");
    json_t *d = json_object_get(dj, "decision");
    double ratio = (num(d, "baseline_excess") + num(d, "noise_floor")) / num(d, "noise_floor");
    CHECK_CLOSE(ratio, expect_excess_ratio, tol_excess_ratio,
                "baseline held-out error in units of the repeat noise");
}

int main(void)
{
    th_seed("test_gp001_regression", 0);
    const char *sess = getenv("EMA_GP001");
    if (!sess || !*sess)
        sess = "sample_data/GP-001";
    char tmp[4096], out[4200], cmd[12000], msg[2048];
    if (tmpdir_make("ema_test_gp001", tmp, sizeof tmp) != 0) {
        CHECK(0, "temporary folder");
        return th_done();
    }
    snprintf(out, sizeof out, "%s/out", tmp);
    char errpath[4300], clipath[4300];
    snprintf(errpath, sizeof errpath, "%s/stderr", tmp);
    snprintf(clipath, sizeof clipath, "%s/cli.txt", tmp);
    /* the tables ema run prints are kept: the story check reads them */
    snprintf(cmd, sizeof cmd, "{ '%s' --quiet run '%s' -o '%s' >'%s'; }", th_ema_bin(), sess, out,
             clipath);
    int rc = tmpdir_run(cmd, errpath, msg, sizeof msg);
    CHECK(rc == 0, "ema run %s exits 0 (%s)", sess, msg);
    char *cli = tmpdir_slurp(clipath), why[400] = "";
    CHECK(rc == 0 && !report_story_check(out, cli, why, sizeof why),
          "the CLI, the report's first screen, its model and diagnosis sections tell one "
          "verdict (%s)", why);
    free(cli);
    json_t *mj = load(out, "modes.json"), *fj = load(out, "fit.json"),
           *dj = load(out, "diagnosis.json");
    if (mj)
        check_modes(mj);
    if (fj)
        check_table2(fj);
    if (dj)
        check_diagnosis(dj);
    json_decref(mj);
    json_decref(fj);
    json_decref(dj);
    tmpdir_remove(tmp);
    return th_done();
}
