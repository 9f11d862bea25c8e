/* fit_calib.h - calibrating a lumped model against measured modes and
 * transmissibilities (the paper's four objectives, docs/algorithms.md section 5).
 *
 * Lifecycle: fit_calib_create (model, data, settings) / fit_calib_run /
 * read the result / fit_calib_free.  The model is borrowed: run leaves the
 * calibrated values in it.  Progress goes through the settings' callback.
 */
#ifndef EMA_FIT_CALIB_H
#define EMA_FIT_CALIB_H

#include <complex.h>

#include "ema_error.h"
#include "fit_ident.h"
#include "fit_lsq.h"
#include "fit_modal.h"
#include "model.h"

enum {
    FIT_MAX_MODES = 32,   /* identified modes used */
    FIT_MAX_PARAMS = 128  /* model parameters */
};

/* What was measured.  Every [npoint] array is in the order of points. */
typedef struct {
    int npoint;
    const mdl_point *points;      /* [npoint] measured points (no claws) */
    int nmode;
    const double *f_hz;           /* [nmode] identified natural frequencies, Hz */
    const double *zeta;           /* [nmode] identified damping ratios */
    const double complex *shape;  /* [nmode][npoint] identified shapes, any scaling */
    const double *shape_w;        /* [npoint] weights of the weighted MAC, or NULL (uniform) */
    int nfreq;                    /* lines of the FRF block (0: no FRF block) */
    const double *freq_hz;        /* [nfreq] line frequencies, Hz, > 0, inside the band */
    const double complex *H;      /* [npoint][nfreq] measured acceleration transmissibility,
                                     (m/s^2)/(m/s^2) */
    const double *coh;            /* [npoint][nfreq] coherence 0..1, or NULL (weight 1) */
    const unsigned char *frf_use; /* [npoint] 1 = this point's FRF enters the fit, or NULL */
    double mass_kg;               /* weighed total mass, kg; <= 0 when unknown */
} fit_data;

typedef struct {
    double sigma_f_rel;     /* frequency residual scale, relative (0.005) */
    double sigma_zeta_rel;  /* damping residual scale, relative to the identified zeta (0.25) */
    double sigma_phi;       /* shape residual scale (0.05) */
    double sigma_mass_rel;  /* total-mass residual scale, relative (0.005) */
    double frf_share;       /* total weight of the FRF block / that of the modal block (1) */
    double coh_max;         /* coherence clipped to this before weighting (0.99) */
    double mode_margin;     /* model modes from f_min / m to f_max * m are pairing
                               candidates (1.6) */
    int pair_rounds;        /* LM runs with re-pairing in between (3) */
    double sens_min;        /* parameters whose sensitivity is below this fraction of the
                               largest are held at their values (1e-6) */
    int bound_retry_starts; /* a fit that ends with a parameter on a bound is a
                               calibration failure: it is retried once from this many
                               starts spread a decade around the optimum (6; 0: never) */
    /* NULL, or 1 when parameter pi may legitimately end on its lower
     * (upper = 0) or upper bound: an extension at its neutral value, say
     * (decided by pi->role).  Every other bound reached is reported as a
     * calibration failure. */
    int (*bound_ok)(const mdl_param *pi, int upper);   /* (fit_physical_bound_ok) */
    int exact_jacobian;     /* 1: Jacobians from the model's exact derivatives (default);
                               0: central / forward differences of the residuals */
    fit_pair_params pair;
    fit_lsq_params lsq;
    fit_ident_params ident;
} fit_calib_params;

fit_calib_params fit_calib_default_params(void);

/* The bounds that are physics rather than a box: a viscous damper's lower
 * bound (damping ratio 0.001, the log scale's stand-in for c = 0) means
 * the data see no viscous damping in that element, a value damping
 * cannot go below; a leg's inertia coupling at 0 is a tip mass, and no
 * mass spread along a link makes it negative.  Every other bound is a
 * range we chose and ending on it is a calibration failure
 * (docs/diagnosis.md, "Bounds from physics"). */
int fit_physical_bound_ok(const mdl_param *pi, int upper);

/* One identified mode against the model after the fit. */
typedef struct {
    int model_mode;         /* index among the model's oscillating modes, -1 unpaired */
    int accepted;           /* 1 when MAC >= pair.mac_accept */
    double f_model_hz, zeta_model; /* 0 when unpaired */
    double f_err_rel;       /* (f_model - f_id) / f_id, 0 when unpaired */
    double zeta_err_rel;    /* (zeta_model - zeta_id) / zeta_id, 0 when unpaired */
    double mac, wmac;       /* on the measured points */
} fit_pair_result;

typedef struct {
    double cost;            /* |r|^2 of the weighted residual vector */
    double cost_freq, cost_damp, cost_shape, cost_frf, cost_mass; /* its blocks */
    double frf_weight;      /* the balancing factor w_H applied to the FRF block */
    int nres;               /* residuals */
    int nfree;              /* parameters fitted */
    int free_index[FIT_MAX_PARAMS]; /* their model parameter indices */
    int nfixed_insensitive; /* parameters held because the data do not see them */
    int n_on_bound;         /* free parameters that end on a bound bound_ok does not allow
                               and the data push against: a calibration failure when > 0 */
    signed char on_bound[FIT_MAX_PARAMS]; /* per free parameter: -1 on its lower bound, +1
                               on its upper, 0 inside (bounds bound_ok allows included) */
    unsigned char bound_neutral[FIT_MAX_PARAMS]; /* per free parameter: 1 when it is on a
                               bound that bound_ok allows */
    unsigned char bound_material[FIT_MAX_PARAMS]; /* per free parameter: 1 when it is on a
                               bound the data push it through (a failure, counted in
                               n_on_bound) */
    double bound_drop[FIT_MAX_PARAMS]; /* per free parameter on a bound: how much the cost
                               would fall if it were let through (one Gauss-Newton step,
                               fit_calib_mark_bounds); 0 inside */
    int bound_retried;      /* 1 when the fit was retried because it ended on a bound */
    int rounds;             /* pairing rounds used */
    fit_lsq_result lsq;     /* of the last LM run */
    fit_lsq_result lsq_first; /* of the first, multistart run */
    long n_evals;           /* residual evaluations over all runs */
    long n_jac;             /* exact Jacobian evaluations over all runs */
    fit_pair_result pair[FIT_MAX_MODES]; /* [nmode] */
    double mass_model_kg;
    double frf_err;         /* mean coherence-weighted |log H_model - log H|^2 over the
                               fitted points and lines */
    ema_status ident_status; /* EMA_OK, or why identifiability could not be computed */
    char ident_message[EMA_ERROR_TEXT_MAX];
    fit_ident ident;        /* over the free parameters, in free_index order (owned by
                               the calibration; valid when ident_status is EMA_OK) */
} fit_calib_result;

/* The parameters of a calibration that ended on a bound, for fit.json and
 * diagnosis.json ("calibration"): failed when one is material. */
typedef struct {
    char name[MDL_NAME_MAX];
    int side;                 /* -1 lower, +1 upper */
    double value, lo, hi;     /* SI */
    int neutral;              /* an extension's neutral end, allowed (bound_ok) */
    int material;             /* the data push against it: a calibration failure */
} fit_bound_entry;

typedef struct {
    int failed;               /* a material bound was reached */
    int retried;              /* the fit was retried from other starts */
    int n;
    fit_bound_entry p[FIT_MAX_PARAMS];
} fit_bound_report;

/* The report of result r of model m (at its fitted values). */
void fit_bound_report_make(const fit_calib_result *r, const mdl_model *m, fit_bound_report *b);

typedef struct fit_calib fit_calib;

/* Bind model m (borrowed; its points are set from d) to data d (borrowed,
 * must outlive the calibration).  EMA_EARG for inconsistent sizes. */
ema_status fit_calib_create(mdl_model *m, const fit_data *d, const fit_calib_params *cp,
                            fit_calib **out, ema_error *err);

/* Fit.  On success the model holds the calibrated values and the result
 * (owned by the calibration, valid until the next run or free) describes
 * them.  Failure of the identifiability analysis (a singular fit) does not
 * fail the run: it is reported in result->ident_status / ident_message. */
ema_status fit_calib_run(fit_calib *c, const fit_calib_result **result, ema_error *err);

/* Evaluate the model at its current values against the measured FRF set Hx
 * (same points and lines as the data; coherence cx or NULL):
 *   Hm:    [npoint][nfreq] out, the model transmissibility, or NULL;
 *   e_pt:  [npoint] out, each point's mean weighted |log Hm - log Hx|^2
 *          over the lines, or NULL;
 *   e_line:[npoint][nfreq] out, the weighted squared log error per line, or
 *          NULL.
 * *e_total receives the mean over the points with frf_use set. */
ema_status fit_calib_frf_error(fit_calib *c, const double complex *Hx, const double *cx,
                               double complex *Hm, double *e_pt, double *e_line,
                               double *e_total, ema_error *err);

/* Modal comparison at the model's current values (pairing recomputed):
 * pr: [nmode] out. */
ema_status fit_calib_compare_modes(fit_calib *c, fit_pair_result *pr, ema_error *err);

/* The complex-log misfit of one line, |log(hm / hx)|^2 with the phase of
 * the ratio in (-pi, pi]; 0 when either is zero. */
double fit_log_misfit2(double complex hm, double complex hx);

/* Weight of a line with coherence g (clipped to coh_max): g / (1 - g), the
 * inverse relative variance of an H1 estimate. */
double fit_coherence_weight(double g, double coh_max);

/* The weighted residual Jacobian at the last run's optimum: [nres][nfree]
 * row-major, d r_i / d ln p_j (d r_i / d p_j for a linear parameter), the
 * columns in the result's free_index order; NULL before a successful run.
 * Rows follow the residual vector: the modal block, then two rows (real,
 * imaginary) per fitted point and line (fit_calib_frf_row), then the mass. */
const double *fit_calib_optimum_jacobian(const fit_calib *c, int *nres, int *nfree);

/* The row of the real part of the FRF residual of point o at line k (the
 * imaginary part is the next row); -1 when that point is not fitted. */
int fit_calib_frf_row(const fit_calib *c, int o, int k);
/* The residual vector r [nres] and its Jacobian J [nres][nparam]
 * (row-major, per SI unit of each model parameter, all of them) at the
 * model's current values with the pairing of the last run (or of the
 * model's modes now, before any run): exactly (exact != 0) or by central
 * differences.  nres as in the result (fit_calib_nres). */
ema_status fit_calib_jacobian(fit_calib *c, int exact, double *r, double *J, ema_error *err);
int fit_calib_nres(const fit_calib *c);

void fit_calib_free(fit_calib *c);

#endif
