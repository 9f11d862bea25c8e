/* identify.h - modal identification: poly-reference LSCF (PolyMAX) over all
 * model orders from one build, a stabilisation diagram, automatic pole
 * selection by clustering, and LSFD mode shapes for absolute acceleration
 * transmissibilities, with quality indicators.
 *
 * Lifecycle: idf_default_params() -> idf_create(sizes) -> idf_run(data) ->
 * read idf_get_result() -> idf_free().  The library never prints or exits.
 * Units inside are SI: frequencies in Hz where a name says _hz, poles in
 * rad/s, damping ratios dimensionless.
 */
#ifndef EMA_IDENTIFY_H
#define EMA_IDENTIFY_H

#include <complex.h>

#include "atomic_file.h"

#include "ema_error.h"

enum { IDF_MAX_LIST = 32 };     /* most --pick / --drop frequencies */

/* Residual terms of the LSFD model (bit flags); see idf_lsfd.c for why these. */
enum {
    IDF_RES_UPPER = 1,          /* modes above the band: real constant + real * j omega */
    IDF_RES_LOWER = 2           /* modes below the band: real / (j omega) + real / (j omega)^2 */
};

typedef struct {
    double f_lo_hz, f_hi_hz;    /* analysis band, Hz (default 20, 200) */
    int p_min, p_max, p_step;   /* model orders of the diagram (default 2..120 step 2) */
    double tol_f;               /* stabilisation: relative frequency change (0.01) */
    double tol_zeta;            /* relative damping change (0.05) */
    double tol_mac;             /* shape MAC to the previous order (0.98) */
    double zeta_max;            /* poles with a larger damping ratio are dropped (0.5; the
                                   spider's first mode has 0.23, so the usual 0.2 is too low) */
    double prune_gain;          /* LSFD pruning: a mode whose removal raises the normalised
                                   synthesis error by less than this is dropped (0.005) */
    int residuals;              /* IDF_RES_* flags (default both) */
    int refine;                 /* 1: maximum-likelihood refinement of the selected poles
                                   from several start sets (default 1); 0: LSCF poles */
    double pick_hz[IDF_MAX_LIST];  /* technician: force a mode near each (Hz) */
    int npick;
    double drop_hz[IDF_MAX_LIST];  /* technician: drop the modes within pick_tol of each (Hz) */
    int ndrop;
    double pick_tol;            /* relative frequency window for pick and drop (0.1) */
} idf_params;

idf_params idf_default_params(void);

/* One identified mode. */
typedef struct {
    double freq_hz;             /* undamped natural frequency |lambda|/(2 pi), Hz */
    double zeta;                /* damping ratio -Re(lambda)/|lambda| */
    double complex lambda;      /* pole, rad/s, Im > 0 */
    double complex *shape;      /* shape: [no] complex, unit-scaled (max |.| = 1, rotated
                                   by -1/2 arg sum phi^2); for several references the
                                   dominant left singular vector of the residues */
    double complex *participation; /* participation: [ni] complex, residue = shape * part. */
    double mpc;                 /* modal phase collinearity, 0..1 (not mean-centred) */
    double mpd_deg;             /* mean phase deviation, degrees, 0..90 */
    double std_f_hz;            /* cluster spread: std of member frequencies, Hz */
    double std_zeta;            /* std of member damping ratios */
    double min_mac;             /* smallest MAC of a member's shape to the representative */
    int cluster_size;           /* members (at most one per order) */
    double se_f_hz, se_zeta;    /* Cramer-Rao standard errors of f and zeta from the
                                   maximum-likelihood refinement, scaled by its chi^2 per
                                   degree of freedom (when above 1 for a measured noise;
                                   always for an estimated one), 0 when not refined; the
                                   95 % interval is +-1.96 of them */
    double boot_f_hz, boot_zeta; /* bootstrap-over-repeats standard errors, 0 without repeats */
    double int_f_hz, int_zeta;  /* half-widths of the 95 % intervals of f (Hz) and zeta:
                                   f +- int_f_hz holds the true f in 95 % of identifications
                                   (refinement.interval says how they are made), 0 when not
                                   refined */
    double *shape_se;           /* shape_se: [no] standard error of each unit-scaled shape
                                   value given the poles, 0 when not refined */
    int forced;                 /* 1 when kept or added by a --pick */
} idf_mode;

/* A background pole pair of the refinement: s^2 + a s + b, broad dynamics
 * (zeta above zeta_max, overdamped, or outside the band), not a mode. */
typedef struct {
    double freq_hz;             /* sqrt(b) / (2 pi), Hz */
    double zeta;                /* a / (2 sqrt(b)); > 1 when overdamped */
    double a, b;                /* rad/s, rad^2/s^2 */
} idf_background;

/* The 95 % interval of a refined mode (idf_refine.c): none (not refined);
 * "crb_chi2": 1.96 Cramer-Rao standard errors scaled by chi^2 per degree of
 * freedom (or t of the bootstrap over repeats when larger); "cluster
 * sandwich" (8 outputs or more): the largest of those and Student's t of
 * the cluster sandwich over groups of outputs (each output's records are
 * independent of the others'; what differs from output to output beyond
 * the noise, such as the animal's stance from record to record, is in its
 * spread).  With a measured noise the poles' move when every line is
 * weighted alike (model error) is added. */
enum { IDF_INTERVAL_NONE = 0, IDF_INTERVAL_CRB = 1, IDF_INTERVAL_SANDWICH = 2 };

/* What the maximum-likelihood refinement did. */
typedef struct {
    int done;                   /* 1 when it ran */
    int noise_known;            /* 1 when weighted by the measured repeat noise */
    double cost;                /* weighted residual sum of squares at the optimum */
    double chi2_dof;            /* 2 cost / (N - k) against the measured or estimated noise
                                   (about 1 when the model explains the data to the noise) */
    double bic;                 /* information criterion of the chosen model */
    long ndata, nparam;         /* N real data, k real parameters */
    long evals;                 /* cost evaluations */
    int nstart;                 /* start sets */
    int nboot;                  /* bootstrap replicates used */
    int noise_estimated;        /* 1 when there was none and each FRF's noise level was
                                   estimated from the second differences of its lines */
    int interval;               /* how the modes' 95 % intervals are made: IDF_INTERVAL_* */
    int ngroup;                 /* groups of outputs of the cluster sandwich, 0 for none */
} idf_refinement;

/* One pole of the stabilisation diagram (stable and in band). */
typedef struct {
    int order;                  /* model order p */
    double freq_hz, zeta;
    double mpc;                 /* modal phase collinearity of the pole's shape, 0..1 */
    char cls;                   /* 'o' new, 'f' f stable, 'd' f+zeta, 'v' f+shape, 's' all */
    int mode;                   /* index of the final mode whose cluster holds it, -1 none */
    int selected;               /* 1 for the pole that represents that mode */
} idf_stab_pole;

typedef struct {
    int no, ni;                 /* outputs and references */
    int nmode;
    idf_mode *modes;            /* modes: [nmode], sorted by frequency */
    double *automac;            /* automac: [nmode][nmode] MAC of the shapes */
    int nstab;
    idf_stab_pole *stab;        /* stab: [nstab], by order then frequency */
    double *frac;               /* frac: [no] FRF correlation of synthesis and data, 0..1
                                   (over all references of an output) */
    double *fit_err;            /* fit_err: [no] sum|H - Hs|^2 / sum|H|^2 over the band */
    int nline;
    double *f_line_hz;          /* f_line_hz: [nline] band lines used, Hz */
    double complex *H_syn;      /* H_syn: [no][ni][nline] LSFD synthesis, units of H */
    int nbg;
    idf_background *bg;         /* bg: [nbg] background pole pairs, by frequency */
    idf_refinement refinement;
    int refine_failed;          /* 1 when the refinement was asked for and failed numerically
                                   from every start: the modes are the selection's, unrefined */
    double window_tau_s;        /* mean exponential-window time constant corrected for
                                   (lambda = lambda_w + 1/tau), s; 0 for none */
    unsigned drop_hit;          /* bit i set when drop_hz[i] took out a candidate or a
                                   refined mode: the front end warns about the others */
} idf_result;

/* modes.json in memory: what the identify stage writes and idf_modes_read
 * returns.  res holds the modes, AutoMAC and per-point figures (res.stab,
 * res.f_line_hz and res.H_syn are not in the file: NULL, counts 0; with one
 * reference each participation is 1).  The layout is docs/outputs.md's plus
 * the extra keys of docs/outputs-extra.md. */
enum { IDF_NAME_LEN = 64, IDF_TEXT_LEN = 256 };

typedef struct {
    int node, dir;              /* UFF node label and direction (+-1..3) */
} idf_dof;

typedef struct {
    char specimen[IDF_TEXT_LEN];
    char session_id[32];        /* acquire.json's session id; "" when it has none */
    double band_hz[2];          /* analysis band, Hz */
    int orders[3];              /* model orders of the diagram: p_min, p_max, p_step */
    char method[IDF_TEXT_LEN];  /* one line saying how the modes were found */
    char (*point)[IDF_NAME_LEN]; /* point: [res.no] point names, the keys of each shape */
    idf_dof *ref;               /* ref: [res.ni] references */
    int ndrop;                  /* the --drop frequencies asked for, Hz, and (res.drop_hit) */
    double drop_hz[IDF_MAX_LIST]; /* which of them took a mode out */
    idf_result res;
} idf_modes_file;

/* Read and validate modes.json at path.  Every key the writer writes is
 * required; a missing key, a wrong type or a value out of range fails with
 * the file and the key named (e.g. "modes[2].damping_ratio").  On success
 * *out owns everything; free it with idf_modes_free(). */
ema_status idf_modes_read(const char *path, idf_modes_file **out, ema_error *err);

/* Write m to path (atomically).  idf_modes_write of what idf_modes_read
 * returned reproduces the file byte for byte. */
ema_status idf_modes_write(const char *path, const idf_modes_file *m, ema_error *err);

/* The same into an open atomic file, for a stage's group commit. */
ema_status idf_modes_dump(const idf_modes_file *m, ema_atomic_file *af, ema_error *err);

void idf_modes_free(idf_modes_file *m);

/* The index of point name in m, -1 when absent. */
int idf_modes_point(const idf_modes_file *m, const char *name);

typedef struct idf idf;

/* Workspaces for nf lines, no outputs, ni references into *out.  Checks the
 * params (EMA_EARG: empty band, bad orders, ...); on failure *out is NULL
 * and err says why. */
ema_status idf_create(int nf, int no, int ni, const idf_params *par, idf **out, ema_error *err);

/* Identify.
 *   f_hz: [nf] evenly spaced line frequencies, Hz
 *   H:    [no][ni][nf] complex FRFs (here transmissibilities, (m/s^2)/(m/s^2))
 *   w:    [nf] line weights >= 0 (0 masks a line), or NULL for all ones
 * Errors: EMA_EDATA (NaN/Inf in H on a used line, too few lines, all-zero
 * output, no pole near a --pick), EMA_ERANGE (order larger than the lines
 * allow), EMA_ENUMERIC.  The result stays valid until the next run or free.
 * Besides the workspaces of idf_create, a run allocates only data-dependent
 * scratch: the clustering's distance matrix and the refinement's. */
ema_status idf_run(idf *h, const double *f_hz, const double complex *H, const double *w,
                   ema_error *err);

/* Optional inputs for the next idf_run; the arrays are not copied and must
 * stay valid until it returns.
 * Noise: sigma [no][ni][nf] standard deviation of H (units of H) on each
 * line, each sigma^2 estimated with dof real degrees of freedom (2 (n - 1)
 * for n repeats); weights the refinement and lets it test the number of
 * poles against the noise.  NULL: unknown (white, level estimated). */
ema_status idf_set_noise(idf *h, const double *sigma, double dof, ema_error *err);
/* Repeats for the bootstrap: Hrep [no][ni][nrep][nf], output o having
 * nrep_of[o] <= nrep of them (the rest ignored).  nrep 0: none. */
ema_status idf_set_repeats(idf *h, int nrep, const int *nrep_of, const double complex *Hrep,
                           ema_error *err);
/* Exponential-window time constant of each output's FRFs, tau_s [no] (s,
 * 0 for none): the identified poles are corrected to the structure's,
 * lambda = lambda_w + 1/tau.  NULL: no window. */
ema_status idf_set_window(idf *h, const double *tau_s, ema_error *err);

const idf_result *idf_get_result(const idf *h);

void idf_free(idf *h);

/* The `ema identify` stage without argument parsing or printing: reads
 * out_dir/frf.uff (and acquire.json for the specimen), identifies, and
 * writes modes.json, modes.uff and stabilisation.csv in one group commit.
 * When nmode_out is not NULL it receives the number of modes.  Errors name
 * the file (and line) at fault. */
ema_status idf_stage_run(const char *out_dir, const idf_params *par, int *nmode_out,
                         ema_error *err);

#endif
