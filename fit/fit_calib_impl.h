/* fit_calib_impl.h - the calibration's state and the pieces of it that
 * fit_calib.c and fit_bounds.c share.  Internal: not installed, not
 * included by any public header. */
#ifndef EMA_FIT_CALIB_IMPL_H
#define EMA_FIT_CALIB_IMPL_H

#include "fit_calib.h"

struct fit_calib {
    mdl_model *m;
    const fit_data *d;
    fit_calib_params cp;
    int ndof, nparam, nuse;
    double *values;              /* [nparam] all parameter values */
    int nfree, free_index[FIT_MAX_PARAMS], islog[FIT_MAX_PARAMS];
    double lo[FIT_MAX_PARAMS], hi[FIT_MAX_PARAMS], p[FIT_MAX_PARAMS];
    mdl_mode *modes;             /* [ndof] */
    double complex *shape_pt;    /* [ndof][npoint] */
    double complex *Hm;          /* [npoint][nfreq] */
    double *wline;               /* [npoint][nfreq] sqrt of the line weights, 0 unused */
    double complex *ihx;         /* [npoint][nfreq] 1 / H measured, 0 where H is 0 */
    int all_index[FIT_MAX_PARAMS]; /* 0 .. nparam - 1 */
    double complex *dlam;        /* [nparam][ndof] exact derivatives of the eigenvalues */
    double complex *dshape;      /* [nparam][ndof][npoint] and of the point shapes */
    double complex *dres;        /* [nparam + 1][npoint] shape residual derivatives, scratch */
    double complex *sres;        /* [npoint] shape residual scratch */
    int nres, nmodal;
    int assign[FIT_MAX_MODES];     /* model mode paired with each identified mode, at pairing */
    double complex *ref_shape;     /* [nmode][npoint] that model mode's shape at pairing */
    double ref_f[FIT_MAX_MODES];   /* and its frequency */
    int track[FIT_MAX_MODES];      /* the current model mode that continues assign[i] */
    double frf_weight;
    fit_calib_result res;
    mdl_input input;
    double *J;                     /* [nres][nfree] at the last optimum, in ln p (p for a
                                      linear parameter); NULL before the first run */
    int paired;                    /* assign[] and the frozen shapes are set */
};

/* Progress through the settings' callback (nothing when it is NULL). */
void fit_calib_say(const fit_calib *c, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* fit_lsq_fn / fit_lsq_jac_fn over the free parameters (ctx: the calibration). */
ema_status fit_calib_lsq_residual(const double *p, double *r, void *ctx, ema_error *err);
ema_status fit_calib_lsq_jacobian(const double *p, const double *scale, double *r, double *J,
                                  void *ctx, ema_error *err);

/* A Jacobian per SI unit into one per unit of ln p where is_log (in place). */
void fit_calib_log_columns(int nres, int n, const int *is_log, const double *p, double *J);

/* fit_lsq_clone_fn / fit_lsq_unclone_fn: one calibration per thread. */
void *fit_calib_clone(void *ctx, ema_error *err);
void fit_calib_unclone(void *copy);

/* fit_bounds.c: which free parameters ended on a bound, the Jacobian at
 * the optimum, and the search off the bounds. */
int fit_calib_mark_bounds(const fit_calib *c, const double *J, const double *r,
                          signed char *side, unsigned char *neutral, unsigned char *material,
                          double *drop);
ema_status fit_calib_jacobian_at_optimum(fit_calib *c, double *J, double *r, ema_error *err);
ema_status fit_calib_retry_off_bounds(fit_calib *c, ema_error *err);

#endif
