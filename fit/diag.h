/* diag.h - the diagnose stage: locate where the calibrated baseline fails,
 * fit every candidate extension the same way, decide the cause on data the
 * fits did not see, and measure the gain.  Used by `ema diagnose` and
 * `ema run`.  docs/diagnosis.md states the decision rule.
 */
#ifndef EMA_DIAG_H
#define EMA_DIAG_H

#include "ema_error.h"
#include "fit_calib.h"

/* The candidate extensions, in the order they are tried. */
typedef enum {
    DIAG_BODY_SPLIT,
    DIAG_BILATERAL_ASYMMETRY,
    DIAG_FREQ_DAMPING,
    DIAG_LEG_FLEXIBILITY,
    DIAG_NON_UNIFORM_INPUT,
    DIAG_NCANDIDATES
} diag_candidate;

/* The diagnosis.json word of a candidate ("body-split", ...). */
const char *diag_candidate_name(diag_candidate c);

/* The spider-builder options of a candidate: the baseline plus one
 * extension. */
void diag_candidate_options(diag_candidate c, mdl_spider_options *o);

typedef struct {
    fit_calib_params calib; /* how every model is fitted (the baseline's settings) */
    int baseline_starts;    /* starts of the baseline refit on the training data (1:
                               from fit.json's calibrated values) */
    int candidate_starts;   /* starts per candidate (1: from the baseline) */
    int max_lines;          /* FRF lines of the band used, at most (80) */
    double tau_none;        /* with no candidate winning, the baseline is adequate when its
                               held-out excess error is at most tau_none x the repeat-noise
                               floor (1.5) */
    double alpha;           /* false-positive rate of the diagnosis when the baseline is the
                               truth: the chance that any candidate wins on noise alone
                               (0.05); each of the DIAG_NCANDIDATES candidates is tested at
                               alpha / DIAG_NCANDIDATES (Bonferroni) */
    double min_gain;        /* a significant candidate must also remove at least this
                               fraction of the baseline's held-out excess error (0.2) */
    int null_replicates;    /* replicates of the null distribution of each candidate's
                               held-out gain (1000) */
    unsigned long null_seed; /* their seed (fixed: the same session gives the same verdict) */
    fit_progress_fn progress; /* progress lines (no newline), NULL for silence */
    void *progress_user;
} diag_params;

diag_params diag_default_params(void);

enum { DIAG_NONE = -1, DIAG_UNEXPLAINED = -2 };

/* The decision rule on held-out errors: E_base the baseline's, F the noise
 * floor, and for n candidates ok[c] (1 when its fit succeeded inside its
 * bounds), E[c] and pval[c] (the p-value of its held-out gain E_base -
 * E[c] against its null distribution).  A candidate is significant when
 * pval <= alpha / DIAG_NCANDIDATES and removes at least min_gain of the
 * excess E_base - F; the significant one with the lowest E wins.  Returns
 * its index, DIAG_NONE or DIAG_UNEXPLAINED; *best gets the candidate with
 * the lowest error (-1 when none succeeded) and *why a one-line reason. */
int diag_decide(const diag_params *p, double E_base, double F, int n, const int *ok,
                const double *E, const double *pval, int *best, const char **why);

/* Read out_dir (modes.json, frf.uff, coherence.uff, frf_repeats.uff,
 * acquire.json, fit.json when present; the session as fit does), diagnose,
 * write out_dir/diagnosis.json atomically. */
ema_status diag_stage_run(const char *out_dir, const char *session_dir, const diag_params *p,
                          ema_error *err);

/* The stdout table from out_dir/diagnosis.json.  *text: malloc'd. */
ema_status diag_stage_table(const char *out_dir, char **text, ema_error *err);

#endif
