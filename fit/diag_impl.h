/* diag_impl.h - internal to the diagnosis (fit/diag*.c): one fitted model
 * and the held-out split.  Not installed.
 *
 * A candidate is an independent unit: diag_fit_start() builds, starts,
 * fits and scores one model from read-only inputs (the fit inputs, the
 * split, the training data, the settings and the baseline to start from)
 * into its own model_run, so candidates may run on separate threads.
 */
#ifndef EMA_DIAG_IMPL_H
#define EMA_DIAG_IMPL_H

#include "diag.h"
#include "fit_heldout.h"

/* One fitted model and its held-out figures. */
typedef struct {
    char name[64];
    mdl_model *m;
    fit_calib *c;
    const fit_calib_result *r;
    ema_status st;
    char message[EMA_ERROR_TEXT_MAX];
    int nparam;
    double E_test, E_train;
    double *e_pt;   /* [npoint] held-out error per point */
    double *e_line; /* [npoint][nfreq] held-out weighted error per line */
    fit_pair_result pr[FIT_MAX_MODES];
    double z, explained;
    double pval;      /* p-value of the held-out gain against its null distribution */
    double null_q;    /* the null gain's 1 - alpha/candidates quantile */
    double null_mean; /* and its mean (negative: extra parameters fitted to noise hurt) */
    int projected; /* 1 once the baseline was refitted from this candidate */
} model_run;

/* The held-out split and the noise floor (fit_heldout.h: the last accepted
 * repeat of each point with two or more is its test repeat, the mean of
 * the others trains; the weights come from the training repeats). */
typedef fit_heldout diag_split;

void diag_free_run(model_run *mr);

/* Fit mr->m (holding its start values) to the training data d and score
 * it on the test repeat; mr->st says how it went. */
void diag_run_model(model_run *mr, const fit_inputs *in, const diag_split *s, const fit_data *d,
                    const fit_calib_params *cp, ema_error *err);

/* One start of a candidate's fit. */
typedef struct {
    model_run run;
    ema_status built; /* building its start model */
    ema_error err;    /* why it failed */
} diag_start;

/* Starts of candidate ci: 2 for a pedicel or knee (the second at a soft
 * extension), else 1. */
int diag_candidate_starts(diag_candidate ci);

/* Build candidate ci, start it at the fitted baseline `from` (start k = 1:
 * with a soft extension), fit and score it into st (zeroed by the caller);
 * st->run.st says how it went. */
void diag_fit_start(diag_start *st, diag_candidate ci, int k, const mdl_model *from,
                    const fit_inputs *in, const diag_split *s, const fit_data *d,
                    const fit_calib_params *cp);

/* The same with the causes in `have` already in the model: the candidate
 * is the model of have plus ci, started at the fitted model `from` (which
 * holds have), its roles checked against `plain` (the plain baseline). */
void diag_fit_start_on(diag_start *st, unsigned have, diag_candidate ci, int k,
                       const mdl_model *from, const mdl_model *plain, const fit_inputs *in,
                       const diag_split *s, const fit_data *d, const fit_calib_params *cp);

/* The candidate from its starts (soft: NULL when it has one): the better
 * fit into mr, the other freed; on failure mr->st and mr->message say
 * why.  The starts are independent, so they may run on separate threads. */
void diag_keep_start(model_run *mr, diag_start *first, diag_start *soft);

/* Set b (a baseline) to the baseline nearest the fitted candidate c. */
void diag_project_to_baseline(mdl_model *b, const mdl_model *c);

/* Where the fitted baseline fails, and the model-free patterns. */
void diag_locate_failures(const fit_inputs *in, const diag_split *s, const model_run *base,
                          diag_failures *f);
/* The group of f that is one place (the cephalothorax, the abdomen or one
 * leg, not a side) with the largest held-out error over the noise, -1 when
 * none has points; *median_leg: the legs' median ratio (NAN without legs). */
int diag_worst_part(const diag_failures *f, double *median_leg);

/* The largest share of a candidate's held-out gain (the sum over held-out
 * points of e_base - e_cand, [npoint] each) that the points of one leg
 * hold, and that leg (0..7, -1 when no leg gains); 0 when the candidate
 * gains nothing in total. */
/* The baseline's model with separate legs (every leg's parameters from
 * its pair's) into *out: the same behaviour, one column per leg. */
ema_status diag_separate_legs_at(const fit_inputs *in, const mdl_model *base, mdl_model **out,
                                 ema_error *err);

/* For each leg A..H, the share of the baseline's training misfit that
 * freeing that one leg's contact (its spring and damper) would take: one
 * Gauss-Newton step, the misfit r projected on that leg's two columns
 * after the baseline's own span is removed from them (a score test), and
 * the factor the step on the contact spring alone would give it.  d and
 * cp: the baseline's training data and settings. */
ema_status diag_contact_shares(const fit_inputs *in, const fit_data *d, const fit_calib_params *cp,
                               const mdl_model *base, double share[MDL_NLEG],
                               double factor[MDL_NLEG], ema_error *err);

/* The largest along-leg spread of the identified shapes (diag_patterns'
 * along_leg_spread over the modes): 0 when every leg's points move as one
 * in every mode. */
double diag_along_leg_spread_max(const fit_inputs *in);

double diag_leg_gain_share(const fit_inputs *in, const diag_split *s, const double *e_base,
                           const double *e_cand, int *leg);
void diag_find_patterns(const fit_inputs *in, const diag_split *s, const model_run *base,
                        const fit_calib_params *cp, diag_patterns *pat);

/* Replicates of the null distribution (p->null_replicates, at least 1). */
int diag_null_replicates(const diag_params *p);

/* The null distribution of every fitted candidate's held-out gain
 * E_base - E_cand (diag_null.h) from the baseline's and the candidates'
 * Jacobians at their optima, with the measured repeat noise: a wild
 * bootstrap of each point's repeat deviations, so that the noise keeps its
 * correlation across lines.  Sets pval, null_q and null_mean of every
 * candidate whose fit succeeded (others: p 1). */
ema_status diag_null_test(const diag_params *p, const fit_inputs *in, const diag_split *s,
                          const model_run *base, model_run *cand, ema_error *err);

/* fit_calib_params.bound_ok of the candidates: an extension parameter may
 * end on the bound that is its neutral end (diag_cand.c). */
int diag_extension_bound_ok(const mdl_param *pi, int upper);

/* Everything one diagnosis works on (diag.c runs it, diag_forward.c
 * searches it for causes). */
typedef struct {
    diag_params p;
    fit_calib_params cp;  /* the fits' settings (no per-start progress) */
    const fit_inputs *in;
    diag_split s;
    fit_data d;           /* the training view of in */
    model_run base;
    model_run cand[DIAG_NCANDIDATES];
    int refits;
    /* the baseline refitted from each candidate that asks for it, made
     * beside the candidates' fits while the first baseline stands */
    fit_calib_params bcp; /* the baseline's fit settings */
    model_run pre[DIAG_NCANDIDATES];
    ema_error pre_err[DIAG_NCANDIDATES];
    int pre_made[DIAG_NCANDIDATES];
} diag_work;

/* The first step's record and the search for further causes
 * (diag_forward.c): r holds the first step's verdict and located leg, okc
 * its candidates' eligibility, rival the first step's tie (-1 none), *why
 * its reason; resolved (size n) receives a new reason when the search
 * changes it, and *why then points there. */
ema_status diag_search_causes(diag_work *w, diag_result *r, const int *okc, int rival,
                              const char **why, char *resolved, size_t n, ema_error *err);

/* The reason of a cause named over a baseline that ended on a physical
 * bound (buf, size n): the bound is evidence that the baseline cannot
 * describe this spider, not a failure of the diagnosis. */
void diag_bound_evidence(const diag_work *w, char *buf, size_t n);

/* A progress line through p->progress (nothing when it is NULL). */
void diag_say(const diag_params *p, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* A fitted model's figures against the identified modes and the split. */
void diag_errors_of(const model_run *mr, const fit_inputs *in, const diag_split *s,
                    diag_errors *e);

/* What model x gains over model b. */
void diag_gain_of(const model_run *b, const model_run *x, const fit_inputs *in, diag_gain *g);

/* 1 when candidate ci's fitted run mr, an extension of `from`, cannot be
 * adopted although it ran: its own extension on a bound that matters, or
 * (bilateral asymmetry) one leg holding most of its gain.  why (size n)
 * says so ("" when it may be adopted). */
int diag_excluded(const diag_params *p, const fit_inputs *in, const diag_split *s,
                  diag_candidate ci, const model_run *mr, const model_run *from, char *why,
                  size_t n);

/* The record of one step: the candidates with tried[ci] set, fitted on top
 * of `from` (holding start_set) into runs[], ok[] their eligibility under
 * the rule and excluded[] why not. */
void diag_step_record(diag_step *st, const diag_params *p, double F, const model_run *from,
                      unsigned start_set, const model_run *runs, const int *tried,
                      const int *ok, char (*excluded)[192]);

/* What the forward selection reads (borrowed). */
typedef struct {
    const diag_params *p;
    const fit_calib_params *cp; /* the candidates' fit settings */
    const fit_inputs *in;
    const diag_split *s;
    const fit_data *d;
    const model_run *plain;     /* the fitted baseline */
} diag_forward_in;

/* The steps after the first: r->causes[0] adopted as `first` (its fitted
 * run), r->step[0] recorded; first_rival: the candidate the first step's
 * adoption tied with (it is then on trial), -1 none.  A tie at any step
 * adopts the better on trial, kept when the rival still qualifies at the
 * next step and withdrawn when it does not (the two explain the same
 * thing).  Appends to r->causes and r->step (r->ncause 0 on return: the
 * first step's trial was withdrawn); *final receives the run of the last
 * model adopted after the first (zeroed when none was), owned by the
 * caller. */
ema_status diag_forward(const diag_forward_in *fi, const model_run *first, int first_rival,
                        diag_result *r, model_run *final, ema_error *err);

#endif
