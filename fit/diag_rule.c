/* diag_rule.c - the decision rule of the diagnosis and its settings:
 * which candidate, if any, the held-out errors and their p-values name
 * (docs/diagnosis.md "Decision rule").  The located residual that can
 * override it is diag_locate.c's; diag.c applies both. */
#include "diag.h"

diag_params diag_default_params(void)
{
    diag_params p = {.calib = fit_calib_default_params(),
                     .baseline_starts = 1,
                     .candidate_starts = 1,
                     .max_lines = 80,
                     .tau_none = 1.5,
                     .alpha = 0.05,
                     .min_gain = 0.2,
                     .min_gain_noise = 0.5,
                     .rival_share = 0.8,
                     .one_leg_share = 0.2,
                     .one_leg_factor = 0.5,
                     .max_causes = 2,
                     .null_replicates = 1000,
                     .null_seed = 20261215ul};
    p.calib.lsq.max_iter = 50;
    /* the held-out test is on the FRFs: let them dominate the fits, so that
     * biases of the identified modes do not pull the models off the
     * measured FRFs.  At 100 they still did: on a session of the
     * independent truth that the baseline contains exactly (the control of
     * tests/test_truth_control.c), identification merged two close modes
     * near 145 Hz, the frequency and shape residuals of that pair cost 3
     * times the FRF block at the truth's parameters, and the baseline
     * settled at 1.8 times the noise floor; at 1e4 the modal block's weight is
     * 1e-4 of the FRF block's (the modes only steer the pairing) and it
     * reaches 1.05 */
    p.calib.frf_share = 1e4;
    return p;
}

int diag_qualifies(const diag_params *p, double E_base, double F, const int *ok,
                   const double *E, const double *pval, int c)
{
    double X = E_base - F;
    return ok[c] && X > 0 && pval[c] <= p->alpha / DIAG_NCANDIDATES &&
           E_base - E[c] >= p->min_gain * X && E_base - E[c] >= p->min_gain_noise * F;
}

int diag_rival(const diag_params *p, double E_base, double F, int n, const int *ok,
               const double *E, const double *pval, int win)
{
    int rival = -1;
    for (int c = 0; c < n; c++)
        if (c != win && diag_qualifies(p, E_base, F, ok, E, pval, c) &&
            (rival < 0 || E[c] < E[rival]))
            rival = c;
    if (rival >= 0 && E_base - E[rival] >= p->rival_share * (E_base - E[win]))
        return rival;
    return -1;
}

int diag_decide(const diag_params *p, double E_base, double F, int n, const int *ok,
                const double *E, const double *pval, int *best, const char **why)
{
    double X = E_base - F;
    *best = -1;
    int win = -1;
    for (int c = 0; c < n; c++) {
        if (!ok[c])
            continue;
        if (*best < 0 || E[c] < E[*best])
            *best = c;
        if (diag_qualifies(p, E_base, F, ok, E, pval, c) && (win < 0 || E[c] < E[win]))
            win = c;
    }
    if (win >= 0 && diag_rival(p, E_base, F, n, ok, E, pval, win) >= 0) {
        *best = win;
        *why = "two candidates are beyond what they gain on noise alone and remove enough of the "
               "baseline's excess error, the second nearly as much as the first: the data cannot "
               "tell them apart";
        return DIAG_UNEXPLAINED;
    }
    if (win >= 0) {
        *best = win;
        *why = "the candidate's held-out gain is beyond what it gains on noise alone (p-value "
               "at most alpha / candidates) and removes enough of the baseline's excess error";
        return win;
    }
    if (X <= p->tau_none * F) {
        *why = "no candidate gains more than it would on noise alone and the baseline's "
               "held-out error is consistent with the repeat noise";
        return DIAG_NONE;
    }
    *why = "the baseline fails on held-out data and no candidate removes enough of it beyond "
           "what it would gain on noise alone";
    return DIAG_UNEXPLAINED;
}
