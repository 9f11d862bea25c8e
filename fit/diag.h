/* diag.h - the diagnose stage: locate where the calibrated baseline fails,
 * fit every candidate extension the same way, decide the cause on data the
 * fits did not see, and measure the gain.  Used by `ema diagnose` and
 * `ema run`.  docs/diagnosis.md states the decision rule.
 */
#ifndef EMA_DIAG_H
#define EMA_DIAG_H

#include "ema_error.h"
#include "fit_calib.h"
#include "fit_io.h"
#include "json_out.h"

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

/* A set of candidates (the causes adopted so far) as bits. */
static inline unsigned diag_cause_bit(diag_candidate c)
{
    return 1u << (unsigned)c;
}

/* The builder's options of the baseline with every extension in set: the
 * extensions are parts of the model, so they combine (a split body whose
 * legs are flexible), never a new catch-all. */
void diag_set_options(unsigned set, mdl_spider_options *o);

/* The name of a combined model: its candidates' names joined by " + ", in
 * the candidates' order ("" for the empty set). */
void diag_set_name(unsigned set, char *buf, size_t n);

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
    double min_gain_noise;  /* ... and gain at least this fraction of the noise floor (0.5):
                               the null knows only the repeat noise, not the structural misfit
                               every model has on real data (docs/diagnosis.md) */
    double rival_share;     /* when a second candidate qualifies too and gains at least this
                               share of the winner's held-out gain (0.8), the data cannot tell
                               the two apart: unexplained, naming both */
    double one_leg_share;   /* a located residual: when freeing one leg's own contact would
                               take at least this share of the baseline's misfit (0.2) ... */
    double one_leg_factor;  /* ... by softening that leg's contact spring to at most this
                               factor (0.5), a leg is losing the plate, a cause on no list: the
                               verdict is unexplained and names the leg, whatever a candidate
                               gains (docs/diagnosis.md) */
    int max_causes;         /* causes the search adopts at most (2; the file holds up to
                               DIAG_MAX_CAUSES): on the development sessions every third
                               cause adopted was flexible legs taking up misfit the other
                               candidates' laws leave (docs/diagnosis.md "Several causes") */
    int null_replicates;    /* replicates of the null distribution of each candidate's
                               held-out gain (1000) */
    unsigned long null_seed; /* their seed (fixed: the same session gives the same verdict) */
    fit_progress_fn progress; /* progress lines (no newline), NULL for silence */
    void *progress_user;
} diag_params;

diag_params diag_default_params(void);

/* EMA_OK when candidate model c and baseline b have every parameter role
 * the candidate's start from the baseline (and the baseline's refit from
 * the candidate) maps; otherwise EMA_EARG naming the missing role. */
ema_status diag_check_roles(diag_candidate ci, const mdl_model *c, const mdl_model *b,
                            ema_error *err);

enum { DIAG_NONE = -1, DIAG_UNEXPLAINED = -2 };

/* The decision rule on held-out errors: E_base the baseline's, F the noise
 * floor, and for n candidates ok[c] (1 when its fit succeeded inside its
 * bounds), E[c] and pval[c] (the p-value of its held-out gain E_base -
 * E[c] against its null distribution).  A candidate is significant when
 * pval <= alpha / DIAG_NCANDIDATES, removes at least min_gain of the
 * excess E_base - F and gains at least min_gain_noise x F; the significant
 * one with the lowest E wins, unless a rival (diag_rival) gains nearly as
 * much.  Returns its index, DIAG_NONE or DIAG_UNEXPLAINED; *best gets the
 * candidate with the lowest error (-1 when none succeeded) and *why a
 * one-line reason. */
/* 1 when candidate c qualifies under diag_decide's rule: its fit ok[c],
 * p-value at most alpha / DIAG_NCANDIDATES, and a held-out gain E_base -
 * E[c] of at least min_gain of the excess and min_gain_noise of F. */
int diag_qualifies(const diag_params *p, double E_base, double F, const int *ok, const double *E,
                   const double *pval, int c);

/* The rival of candidate win under diag_decide's rule: the other
 * candidate that qualifies (significant and material) with the lowest E,
 * when it gains at least p->rival_share of win's gain E_base - E[win];
 * -1 otherwise. */
int diag_rival(const diag_params *p, double E_base, double F, int n, const int *ok,
               const double *E, const double *pval, int win);

int diag_decide(const diag_params *p, double E_base, double F, int n, const int *ok,
                const double *E, const double *pval, int *best, const char **why);

/* ------------------------------------------------------------------ */
/* The result of a diagnosis: everything diagnosis.json holds, as plain
 * structs.  diag_run() fills every field; diag_result_read() fills the same
 * fields from a file except those marked "run only". */

enum {
    DIAG_NGROUP_MAX = 12, /* point groups: ceph, abdomen, left, right, legs A..H */
    DIAG_NRANGE = 6,      /* equal frequency ranges of the band */
    DIAG_ALONG_MAX = 8,   /* points listed along one leg, distal to proximal */
    DIAG_NCELL_MAX = DIAG_NGROUP_MAX * DIAG_NRANGE,
    DIAG_NAME_MAX = 32
};

/* One identified mode against a fitted model. */
typedef struct {
    double f_hz;          /* identified natural frequency, Hz */
    int paired;           /* 1 when the pair's MAC reaches the acceptance threshold */
    int has_model;        /* 1 when a model mode was assigned (the fields below are set) */
    double f_model_hz;    /* the assigned model mode's frequency, Hz */
    double zeta_model;    /* ... and damping ratio */
    double f_err, zeta_err; /* (model - identified) / identified */
    double mac;
} diag_mode_error;

/* A fitted model's figures. */
typedef struct {
    int nmode;
    diag_mode_error mode[FIT_MAX_MODES];
    int paired_modes;
    double mean_abs_f_err, mean_abs_zeta_err, mean_mac; /* over the paired modes */
    double E_heldout;     /* held-out FRF error */
    double E_train;       /* FRF error on the training set */
    double E_over_noise;  /* E_heldout / noise floor (0 when the floor is 0) */
    int parameters, fitted_parameters;
} diag_errors;

/* What a candidate gains over the baseline. */
typedef struct {
    double frf_reduction; /* 1 - E_candidate / E_baseline, held out */
    double explained;     /* fraction of the baseline's excess error removed */
    double z;             /* mean per-point improvement / its standard error */
    int nmode;            /* modes paired in both models (MAC at the acceptance threshold) */
    int mode[FIT_MAX_MODES]; /* their 0-based identified-mode index */
    double df[FIT_MAX_MODES], dz[FIT_MAX_MODES], dmac[FIT_MAX_MODES]; /* reductions of
                             |f err| and |zeta err|, gain of MAC */
    double mean_df, mean_dz, mean_dmac;
} diag_gain;

typedef struct {
    int ok;               /* 1 when the candidate's fit succeeded */
    char message[EMA_ERROR_TEXT_MAX]; /* why it failed (ok 0) */
    double E_heldout, E_over_noise, explained, z;
    double gain_heldout;  /* E_baseline - E_heldout */
    double p_value;       /* of that gain against the null distribution */
    double null_quantile; /* the null gain's 1 - alpha / DIAG_NCANDIDATES quantile */
    double null_mean_gain;
    int calibration_failed; /* it ended on a material bound: no explanation */
    fit_bound_report calibration;
    char excluded[192];   /* why it cannot win although its fit ran ("" when it may): its
                             own extension on a bound that matters, or its gain on one leg */
    int extra_parameters; /* parameters beyond the baseline's */
    diag_errors errors;
    diag_gain gain;
    mdl_model *model;     /* the fitted candidate, owned; after diag_result_read only the
                             best candidate's (the file's "extended"), others NULL */
    double *e_pt;         /* run only: [npoint] held-out error per point */
} diag_cand_result;

/* Why a baseline mode fails (bits of diag_mode_failure.fails). */
enum {
    DIAG_FAIL_UNPAIRED = 1u, /* no model mode with MAC >= 0.8 */
    DIAG_FAIL_FREQ = 2u,     /* frequency off by more than 2 % */
    DIAG_FAIL_DAMP = 4u,     /* damping off by more than 20 % */
    DIAG_FAIL_MAC = 8u       /* paired but MAC below 0.9 */
};

typedef struct {
    double f_hz;
    int paired;
    double f_err, zeta_err, mac;
    unsigned fails;       /* DIAG_FAIL_* */
} diag_mode_failure;

typedef struct {
    char name[DIAG_NAME_MAX]; /* "cephalothorax", "left legs", "leg C", ... */
    int points;           /* held-out points in the group */
    double ratio;         /* the baseline's held-out error / the noise floor */
    int nalong;           /* legs only: points listed distal to proximal (0: none) */
    double along[DIAG_ALONG_MAX]; /* their ratios */
} diag_group;

typedef struct {
    char group[DIAG_NAME_MAX];
    double lo_hz, hi_hz;  /* the frequency range */
    double ratio;         /* held-out error / noise there, > 2 */
} diag_cell;

/* Where the baseline fails: per mode, per group of points, per group and
 * frequency range. */
typedef struct {
    int nmode;
    diag_mode_failure mode[FIT_MAX_MODES];
    int ngroup;
    diag_group group[DIAG_NGROUP_MAX];
    int ncell;
    diag_cell cell[DIAG_NCELL_MAX];
    int has_contact;      /* 1 when contact_share was computed */
    double contact_share[MDL_NLEG]; /* legs A..H: the share of the baseline's training misfit
                             that freeing that one leg's contact (spring and damper) would
                             take (a score test: one Gauss-Newton step off the baseline's span;
                             a leg and its mirror get the same share, the pair's mean being in
                             the baseline) */
    double contact_factor[MDL_NLEG]; /* the factor that step alone would put on that leg's
                             contact spring (< 1 softer: a leg losing the plate) */
} diag_failures;

/* The leg of f's one-leg contact test with the largest share; of a leg and
 * its mirror (equal shares) the one whose contact the step softens, the
 * one that would be losing the plate.  -1 when the test did not run. */
int diag_contact_top(const diag_failures *f);

/* The leg of f's one-leg contact test that is a located residual: the top
 * leg (diag_contact_top) when its share is at least min_share and the step
 * softens its contact spring to at most max_factor; -1 otherwise. */
int diag_located_leg(const diag_failures *f, double min_share, double max_factor);

/* A contact-spring factor for a reason or a table: two digits, or "< 0.01"
 * / "> 100" beyond them (a linearised step can leave any number). */
void diag_format_factor(double factor, char *buf, size_t n);

/* Model-free patterns of one identified shape. */
typedef struct {
    double f_hz;
    int has_body;         /* 1 when >= 4 body points (the next four fields are set) */
    double body_rigid;    /* relative residual of one rigid plane through the body points */
    double ceph_abd_separate; /* ... of one plane per body part */
    double roll_fraction, pitch_fraction;
    double left_right;    /* relative left-right difference over mirrored points */
    double along_leg_spread; /* how far the points of each leg are from moving as one */
} diag_shape_pattern;

typedef struct {
    int nmode;
    diag_shape_pattern mode[FIT_MAX_MODES];
    double frf_left_right_over_noise;
    int has_leg[MDL_NLEG];    /* legs A..H with both a distal and a proximal held-out point */
    double leg_distal_proximal_over_noise[MDL_NLEG];
    double damping_slope_per_100hz; /* of the baseline's relative damping errors */
} diag_patterns;

/* The forward selection of causes (docs/diagnosis.md "Several causes"):
 * after the first cause is adopted, each remaining candidate is tried as
 * an addition to the model adopted so far, under the same rule, until
 * none qualifies, the held-out error reaches the none zone, or
 * DIAG_MAX_CAUSES are adopted. */
enum { DIAG_MAX_CAUSES = 3 };

/* One candidate tried in a step, on top of the step's starting model. */
typedef struct {
    int cand;             /* the candidate added */
    int ok;               /* its fit succeeded */
    char message[EMA_ERROR_TEXT_MAX]; /* why not (ok 0) */
    double E_heldout, E_over_noise;
    double explained;     /* share of the starting model's excess it removes */
    double gain_heldout;  /* E_start - E_heldout */
    double z, p_value;
    int extra_parameters; /* beyond the starting model's */
    int qualifies;        /* passes the rule (significant, material, not excluded) */
    char excluded[192];   /* why it cannot be adopted although it ran ("" when it may) */
} diag_try;

typedef struct {
    unsigned start_set;   /* causes in the model the step starts from (diag_cause_bit) */
    double E_start, E_start_over_noise; /* that model's held-out error, and over the noise */
    int ntry;
    diag_try tried[DIAG_NCANDIDATES];
    int adopted;          /* the candidate adopted, or -1 */
    char outcome[700];    /* one sentence: what the step decided and why */
} diag_step;

/* What the final model still misses on held-out data. */
typedef struct {
    double E_heldout, E_over_noise;
    diag_failures where;  /* per mode, group, frequency range (no one-leg test) */
} diag_remaining;

typedef struct {
    char specimen[256];
    char session_id[32];  /* of the inputs (acquire.json); "" when they have none */
    int verdict;          /* the winning candidate, DIAG_NONE or DIAG_UNEXPLAINED */
    char reason[1024];    /* one line */
    double noise_floor;   /* F */
    double excess;        /* X = E_baseline - F */
    int heldout_points;
    double tau_none, min_gain, min_gain_noise, alpha, rival_share; /* the rule's settings */
    double one_leg_share, one_leg_factor;             /* ... */
    int null_replicates;
    unsigned long null_seed;
    int calibration_failed; /* the baseline ended on a material bound */
    diag_errors baseline;
    fit_bound_report baseline_calibration;
    int baseline_refits;  /* times the baseline was refitted from a candidate */
    mdl_model *baseline_model; /* owned */
    int best;             /* candidate with the lowest held-out error, -1 none */
    diag_cand_result cand[DIAG_NCANDIDATES];
    diag_failures failures;
    int located_leg;      /* 0..7 (legs A..H) when the verdict rests on a located residual
                             (one leg's contact, see diag_params.one_leg_share), else -1 */
    diag_patterns patterns;
    /* the whole explanation: ncause >= 1 when verdict >= 0, causes[0] ==
     * verdict (the file's "cause"), and with two or more the final model
     * holding them all (the file's "extended"; with one it is cand[best]) */
    int ncause;
    int causes[DIAG_MAX_CAUSES];
    int nstep;
    diag_step step[DIAG_MAX_CAUSES];
    char final_name[96];
    diag_errors final_errors;
    diag_gain final_gain;          /* the final model against the baseline */
    fit_bound_report final_calibration;
    mdl_model *final_model;        /* owned; NULL with fewer than two causes */
    int has_remaining;             /* 1 when a cause was adopted */
    diag_remaining remaining;
    /* run only (NULL after diag_result_read) */
    int npoint;
    unsigned char *test_ok; /* [npoint] 1 when the point has a held-out repeat */
    double *floor_pt;     /* [npoint] its noise floor */
    double *base_e_pt;    /* [npoint] the baseline's held-out error */
} diag_result;

/* The extended model of a result (diagnosis.json's "extended"): with two
 * or more causes the final model holding them all, else the first step's
 * best candidate; its errors against the identified modes, its gain over
 * the baseline and its name ("body-split + leg-flexibility").  NULL (and
 * "") when no candidate's fit succeeded. */
const mdl_model *diag_extended_model(const diag_result *r);
const diag_errors *diag_extended_errors(const diag_result *r);
const diag_gain *diag_extended_gain(const diag_result *r);
const char *diag_extended_name(const diag_result *r);

/* The diagnosis.json word of a verdict: a candidate's name, "none" or
 * "unexplained". */
const char *diag_verdict_name(int verdict);

/* Diagnose in memory: in (from fit_inputs_load or built by the caller,
 * with repeats), baseline (the calibrated baseline to start from, borrowed;
 * NULL: the spider builder's defaults for in's geometry).  *out: a new
 * result, free with diag_result_free. */
ema_status diag_run(const fit_inputs *in, const mdl_model *baseline, const diag_params *p,
                    diag_result **out, ema_error *err);

void diag_result_free(diag_result *r);

/* diagnosis.json from a result (keys in the order of docs/outputs.md). */
json_t *diag_result_json(const diag_result *r, ema_json_guard *g);

/* Read diagnosis.json (path), validating every key; errors name the file
 * and the key.  *out: a new result. */
ema_status diag_result_read(const char *path, diag_result **out, ema_error *err);

/* The significance of a candidate's held-out improvement over the
 * baseline: over the n points with use[o] set, d_o = e_base[o] - e_cand[o]
 * and z = mean(d) / (sd(d) / sqrt(n)).  0 when fewer than two points are
 * used or the differences have no spread: without an estimate of the
 * noise in d no improvement is called significant. */
double diag_improvement_z(const double *e_base, const double *e_cand, const unsigned char *use,
                          int npoint);

/* Read out_dir (modes.json, frf.uff, coherence.uff, frf_repeats.uff,
 * acquire.json, fit.json when present; the session as fit does), diagnose,
 * write out_dir/diagnosis.json atomically. */
ema_status diag_stage_run(const char *out_dir, const char *session_dir, const diag_params *p,
                          ema_error *err);

/* The stdout table of a result.  *text: malloc'd. */
ema_status diag_result_table(const diag_result *r, char **text, ema_error *err);

/* The stdout table from out_dir/diagnosis.json.  *text: malloc'd. */
ema_status diag_stage_table(const char *out_dir, char **text, ema_error *err);

#endif
