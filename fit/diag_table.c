/* diag_table.c - the stdout table of a diagnosis (ema diagnose, ema run):
 * the verdict, every step of the search for causes, the candidates of the
 * first step and the adopted model's figures beside the baseline's. */
#include "diag.h"

#include <stdio.h>
#include <string.h>

#include "ema_text.h"

/* A p-value for the table: at the floor a bootstrap of `replicates` can
 * give (1 / (replicates + 1)), "<" the next round figure, as the report
 * says it. */
static const char *p_text(double p, int replicates, char *buf, size_t n)
{
    if (replicates > 0 && p <= (1 + 1e-9) / (replicates + 1))
        snprintf(buf, n, "<%.2g", 1.0 / replicates);
    else
        snprintf(buf, n, "%.4f", p);
    return buf;
}

/* A step after the first: the candidates tried on top of the model
 * adopted so far, and what it decided. */
static void add_step(ema_text *t, const diag_step *st, int number, int replicates)
{
    char model[96];
    diag_set_name(st->start_set, model, sizeof model);
    char pb[16];
    ema_text_add(t, "step %d, on %s (%.2f x noise):\n", number, model, st->E_start_over_noise);
    for (int i = 0; i < st->ntry; i++) {
        const diag_try *y = &st->tried[i];
        const char *name = diag_candidate_name((diag_candidate)y->cand);
        if (!y->ok)
            ema_text_add(t, "+%-27s failed: %s\n", name, y->message);
        else
            ema_text_add(t, "+%-27s %10.4g %8.2f %8.0f%% %6.1f %7s %6d%s\n", name,
                         y->E_heldout, y->E_over_noise, 100 * y->explained, y->z,
                         p_text(y->p_value, replicates, pb, sizeof pb), y->extra_parameters,
                         y->excluded[0] ? "  (cannot be adopted)" : "");
    }
    ema_text_add(t, "  %s\n", st->outcome);
}

/* The identified modes against the baseline and the adopted model. */
static void add_modes(ema_text *t, const diag_result *r, const char *name, const diag_errors *x,
                      const diag_gain *gain)
{
    ema_text_add(t, "\n%-4s %9s | %-24s | %-24s\n", "mode", "f id Hz", "baseline df dz MAC", name);
    for (int k = 0; k < r->baseline.nmode; k++) {
        const diag_mode_error *a = &r->baseline.mode[k];
        diag_mode_error none = {0};
        const diag_mode_error *b = k < x->nmode ? &x->mode[k] : &none;
        ema_text_add(t, "%-4d %9.2f | %6.1f%% %6.1f%% %5.2f   | %6.1f%% %6.1f%% %5.2f\n", k + 1,
                     a->f_hz, 100 * a->f_err, 100 * a->zeta_err, a->mac, 100 * b->f_err,
                     100 * b->zeta_err, b->mac);
    }
    ema_text_add(t,
                 "gain: held-out FRF error %.1f%% lower; over the %d modes paired in both: mean "
                 "|df| %+.2f, mean |dz| %+.1f percentage points; mean MAC %+.3f\n",
                 100 * gain->frf_reduction, gain->nmode, -100 * gain->mean_df,
                 -100 * gain->mean_dz, gain->mean_dmac);
}

ema_status diag_result_table(const diag_result *r, char **out, ema_error *err)
{
    ema_text t = {0};
    char pb[16];
    ema_text_add(&t, "cause: %s  (%s)\n", diag_verdict_name(r->verdict), r->reason);
    ema_text_add(&t, "noise floor %.4g; baseline held-out error %.4g (%.2f x noise)\n",
                 r->noise_floor, r->baseline.E_heldout, r->baseline.E_over_noise);
    if (r->ncause >= 2) {
        ema_text_add(&t, "causes: %s", diag_candidate_name((diag_candidate)r->causes[0]));
        for (int k = 1; k < r->ncause; k++)
            ema_text_add(&t, ", then %s", diag_candidate_name((diag_candidate)r->causes[k]));
        ema_text_add(&t, "\n");
    }
    if (r->calibration_failed) {
        ema_text_add(&t, "%s", r->verdict >= 0 ? "the baseline cannot describe this spider "
                                                 "within physical limits:"
                                               : "CALIBRATION FAILURE: the baseline ended on");
        for (int i = 0; i < r->baseline_calibration.n; i++)
            if (r->baseline_calibration.p[i].material)
                ema_text_add(&t, " %s at its %s bound", r->baseline_calibration.p[i].name,
                             r->baseline_calibration.p[i].side > 0 ? "upper" : "lower");
        ema_text_add(&t, "\n");
    }
    if (r->located_leg >= 0) {
        char factor[32];
        diag_format_factor(r->failures.contact_factor[r->located_leg], factor, sizeof factor);
        ema_text_add(&t, "LOCATED RESIDUAL: leg %c's own contact takes %.0f %% of the baseline's "
                     "misfit (contact spring times %s)\n", 'A' + r->located_leg,
                     100 * r->failures.contact_share[r->located_leg], factor);
    }
    ema_text_add(&t, "step 1, on the baseline:\n");
    ema_text_add(&t, "%-28s %10s %8s %9s %6s %7s %6s\n", "candidate", "held-out", "x noise",
                 "explained", "z", "p", "+par");
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++) {
        const diag_cand_result *c = &r->cand[ci];
        const char *name = diag_candidate_name((diag_candidate)ci);
        if (!c->ok)
            ema_text_add(&t, "%-28s failed: %s\n", name, c->message);
        else
            ema_text_add(&t, "%-28s %10.4g %8.2f %8.0f%% %6.1f %7s %6d%s\n", name, c->E_heldout,
                         c->E_over_noise, 100 * c->explained, c->z,
                         p_text(c->p_value, r->null_replicates, pb, sizeof pb),
                         c->extra_parameters, c->calibration_failed ? "  (on a bound)" : "");
    }
    for (int ci = 0; ci < DIAG_NCANDIDATES; ci++)
        if (r->cand[ci].ok && r->cand[ci].excluded[0])
            ema_text_add(&t, "%s cannot win: %s\n", diag_candidate_name((diag_candidate)ci),
                         r->cand[ci].excluded);
    for (int k = 1; k < r->nstep; k++)
        add_step(&t, &r->step[k], k + 1, r->null_replicates);
    if (r->has_remaining)
        ema_text_add(&t, "remaining: the adopted model's held-out error is %.2f x the noise%s\n",
                     r->remaining.E_over_noise,
                     r->remaining.E_heldout - r->noise_floor <= r->tau_none * r->noise_floor
                         ? " (within the none zone)"
                         : "");
    if (r->ncause >= 2)
        add_modes(&t, r, r->final_name, &r->final_errors, &r->final_gain);
    else if (r->best >= 0)
        add_modes(&t, r, diag_candidate_name((diag_candidate)r->best), &r->cand[r->best].errors,
                  &r->cand[r->best].gain);
    return ema_text_finish(&t, out, "the table", err);
}

ema_status diag_stage_table(const char *out_dir, char **text_out, ema_error *err)
{
    char path[EMA_PATH_MAX];
    ema_status st = ema_path_join(path, sizeof path, out_dir, "diagnosis.json", err);
    diag_result *r = NULL;
    if (st == EMA_OK)
        st = diag_result_read(path, &r, err);
    if (st == EMA_OK)
        st = diag_result_table(r, text_out, err);
    diag_result_free(r);
    return st;
}
