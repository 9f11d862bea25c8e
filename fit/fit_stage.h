/* fit_stage.h - the fit stage: calibrate the baseline 11-DOF spider against
 * an output folder's identified modes and transmissibilities, and write
 * fit.json (parameters with confidence intervals, identifiability, paired
 * modes, errors, the model itself).  Used by `ema fit` and `ema run`.
 */
#ifndef EMA_FIT_STAGE_H
#define EMA_FIT_STAGE_H

#include <jansson.h>

#include "ema_error.h"
#include "fit_calib.h"
#include "fit_io.h"
#include "json_out.h"

typedef struct {
    fit_calib_params calib; /* objectives, optimiser, identifiability settings */
    int max_lines;          /* FRF lines of the band used, at most (120); 3 starts */
    fit_progress_fn progress; /* progress lines (no newline), NULL for silence */
    void *progress_user;
} fit_stage_params;

fit_stage_params fit_stage_default_params(void);

/* Read out_dir (modes.json, frf.uff, coherence.uff, acquire.json; the
 * session's mass_g and claws when session_dir, or acquire.json's session,
 * can be read), calibrate, write out_dir/fit.json atomically. */
ema_status fit_stage_run(const char *out_dir, const char *session_dir, const fit_stage_params *p,
                         ema_error *err);

/* Table 2 of the paper from out_dir/fit.json: identified vs model
 * frequency, damping, MAC with errors.  *text: malloc'd, caller frees. */
ema_status fit_stage_table(const char *out_dir, char **text, ema_error *err);

/* ------------------------------------------------------------------ */
/* fit.json as plain structs: fit_result_make() from a calibration,
 * fit_result_read() from the file, fit_result_json() back to it. */

enum { FIT_NWEAK_MAX = 3, FIT_TEXT_MAX = 256 };

typedef struct {
    char name[MDL_NAME_MAX], unit[MDL_UNIT_MAX];
    double value;        /* SI */
    int fitted;
    int ci;              /* 0: no interval, 1: [ci_lo, ci_hi], 2: "unbounded" */
    double ci_lo, ci_hi;
    int sd_kind;         /* 0: none, 1: sd of ln value ("sd_ln"), 2: sd of the value ("sd") */
    double sd;
    double lo, hi;       /* its physical bounds (SI) */
    int at_bound;        /* -1 / +1 when the optimum sits on the lower / upper bound, else 0 */
} fit_param_out;

typedef struct {
    char name[MDL_NAME_MAX];
    double weight;       /* its component in the direction, |w| >= 0.25 */
} fit_weak_member;

typedef struct {
    double sv_ratio;     /* s_k / s_1 */
    int identifiable;
    int nmember;
    fit_weak_member member[FIT_MAX_PARAMS];
} fit_weak_dir;

typedef struct {
    char a[MDL_NAME_MAX], b[MDL_NAME_MAX];
    double rho;          /* |rho| > 0.95 */
} fit_corr_out;

typedef struct {
    double f_hz, zeta;   /* identified */
    int paired;
    int has_model;       /* a model mode was assigned: the fields below are set */
    int model_index;     /* 1-based among the model's oscillating modes */
    double f_model_hz, zeta_model, f_err, zeta_err, mac, wmac;
} fit_mode_out;

typedef struct {
    char specimen[256], model_name[FIT_TEXT_MAX], wmac_weighting[FIT_TEXT_MAX];
    char session_id[32]; /* of the inputs (acquire.json); "" when they have none */
    double band_hz[2];
    double sigma_f_rel, sigma_zeta_rel, sigma_phi, sigma_mass_rel;
    /* objective */
    double cost, cost_freq, cost_damp, cost_shape, cost_frf, cost_mass, frf_weight;
    int nres;
    /* optimizer */
    char method[FIT_TEXT_MAX];
    int starts, starts_failed, starts_at_best, best_start, iterations_last_run, pairing_rounds;
    long evaluations;
    long jacobian_evaluations; /* exact Jacobians (0: finite differences, "jacobian" says so) */
    /* parameters, every one of the model */
    int nparam;
    fit_param_out param[FIT_MAX_PARAMS];
    /* identifiability */
    int ident_ok;        /* 0: singular, see ident_message */
    char ident_message[EMA_ERROR_TEXT_MAX], covariance[FIT_TEXT_MAX];
    double t_quantile;
    int nsv;
    double sv[FIT_MAX_PARAMS];
    int nweak;
    fit_weak_dir weak[FIT_NWEAK_MAX];
    int unidentifiable_directions;
    int ncorr;
    fit_corr_out *corr;  /* [ncorr], owned */
    int held_parameters;
    fit_bound_report calibration; /* the parameters at_bound, in their order */
    /* modes and errors */
    int nmode;
    fit_mode_out mode[FIT_MAX_MODES];
    int paired_modes, identified_modes;
    double mean_abs_f_err, mean_abs_zeta_err, mean_mac, frf_error;
    char frf_error_definition[FIT_TEXT_MAX];
    /* mass */
    double model_g, session_g; /* session_g: 0 when the mass is not constrained */
    int mass_constrained;
    mdl_model *model;    /* the calibrated model, owned */
} fit_result;

/* The result of calibration r of model m (copied) on inputs in, with the
 * settings sp.  *out: new, free with fit_result_free. */
ema_status fit_result_make(const fit_calib_result *r, const fit_inputs *in, const mdl_model *m,
                           const fit_stage_params *sp, fit_result **out, ema_error *err);

void fit_result_free(fit_result *r);

/* fit.json of a result; NULL when out of memory.  Non-finite values go
 * through g. */
json_t *fit_result_json(const fit_result *r, ema_json_guard *g);

/* Read fit.json (path), validating every key; errors name the file and
 * the key.  *out: new. */
ema_status fit_result_read(const char *path, fit_result **out, ema_error *err);

/* A "calibration" block (fit.json, and per model in diagnosis.json):
 * status "ok" | "on-bound" (failed), failed, parameters_on_bound [{name,
 * bound lower|upper, value, bounds, neutral, material}],
 * retried_from_other_starts, and a message when failed.  NULL when out of
 * memory. */
json_t *fit_bound_report_json(const fit_bound_report *b, ema_json_guard *g);

/* The "message" of a calibration block: a fixed text when b failed, NULL
 * otherwise. */
const char *fit_bound_report_message(const fit_bound_report *b);

/* Read one written by fit_bound_report_json: o is the block, at its path
 * for messages. */
ema_status fit_bound_report_read(const json_t *o, const char *file, const char *at,
                                 fit_bound_report *b, ema_error *err);

/* Table 2 of a result.  *text: malloc'd. */
ema_status fit_result_table(const fit_result *r, char **text, ema_error *err);

/* fit.json's "calibration" block: status "ok" or "on-bound" (a calibration
 * failure), failed, the parameters on a bound (lower / upper, value,
 * bounds, neutral = an extension's neutral end the caller allows), and
 * whether the fit was retried from other starts.  Part of
 * fit_result_json; the diagnosis writes it per model. */
json_t *fit_calibration_json(const fit_calib_result *r, const mdl_model *m, ema_json_guard *g);

#endif
