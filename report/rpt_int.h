/* rpt_int.h - what the files of report/ share: the report's inputs as read
 * from OUT_DIR, and the functions that write each part of the page.
 *
 * Internal to report/ (the public interface is report.h).  Every array's
 * layout is written next to it; frequencies in Hz, coordinates in mm as
 * the lab writes them.
 */
#ifndef EMA_RPT_INT_H
#define EMA_RPT_INT_H

#include <complex.h>
#include <jansson.h>
#include <stddef.h>
#include <stdio.h>

#include "atomic_file.h"
#include "ema_error.h"
#include "acq_file.h"
#include "plot.h"
#include "diag.h"
#include "fit_stage.h"
#include "identify.h"
#include "report.h"
#include "uff.h"

enum {
    RPT_NAME_MAX = 32,
    RPT_GROUPS = 11, /* legs A..H, cephalothorax, abdomen, other points */
    RPT_GROUP_OTHER = 10,
    RPT_MAX_REPEATS = 8
};

/* One measured point: a transmissibility in frf.uff. */
typedef struct {
    char name[RPT_NAME_MAX];
    char part[RPT_NAME_MAX];  /* from points.csv when read, else guessed from the name */
    double x_mm, y_mm, z_mm;  /* from the node dataset (or points.csv) */
    int has_xy;
    const double *f;          /* f: [n] Hz, owned by the UFF file */
    const double complex *t;  /* t: [n] transmissibility, owned by the UFF file */
    const double complex *coh;/* coh: [ncoh] coherence (real part), or NULL */
    long n, ncoh;
    const double complex *rep[RPT_MAX_REPEATS]; /* rep: [nrep][n] accepted repeats, or none */
    int nrep;
    int in_model;             /* 1 when the lumped model can place the point */
} rpt_point;

/* One row of the geometry: measured points and geometry-only rows (claws). */
typedef struct {
    char name[RPT_NAME_MAX];
    char part[RPT_NAME_MAX];
    double xyz_mm[3];
    long point;               /* index into the measured points, -1 for a claw */
} rpt_geo;

/* One identified mode of modes.json. */
typedef struct {
    double f_hz, zeta, mpc, mpd_deg;
    double se_f_hz, se_zeta;  /* standard errors (Cramer-Rao), 0 when modes.json has none */
    double boot_f_hz, boot_zeta; /* bootstrap-over-repeats standard errors, 0 when none */
    int forced;
    double complex *shape;    /* shape: [npts] at the measured points, 0 where absent */
} rpt_mode;

/* One pole of stabilisation.csv. */
typedef struct {
    int order, selected, mode; /* mode: 1-based, 0 none */
    double f_hz, zeta, mpc;    /* mpc: NaN when the file has no such column */
    char cls;
} rpt_pole;

/* A calibrated model's view at the measured points. */
typedef struct {
    char label[96];
    int nmode;
    double *f_hz, *zeta;      /* f_hz, zeta: [nmode] */
    double complex *shape;    /* shape: [nmode][npts], 0 at points the model cannot place */
    double complex *frf;      /* frf: [npts][nband] equal-input transmissibility, NaN where
                                 the model cannot place the point */
} rpt_model_view;

typedef struct {
    const char *out_dir;
    rpt_params p;
    FILE *html;
    uff_file *frf_file, *coh_file, *rep_file;
    rpt_point *pts;
    size_t npts;
    rpt_geo *geo;
    size_t ngeo;
    int geo_from_session;     /* 1 when the geometry came from the session's points.csv */
    char specimen[128], species[128], date[32];
    double mass_g;            /* -1 when unknown */
    rpt_mode *modes;
    size_t nmodes;
    rpt_pole *poles;
    size_t npoles;
    int poles_have_mpc;
    idf_modes_file *mf;       /* modes.json through identify's reader, NULL when absent */
    fit_result *fit;          /* fit.json through fit's reader, NULL when absent */
    diag_result *diag;        /* diagnosis.json through the diagnosis's reader, NULL when
                                 absent */
    acq_file *acq;            /* acquire.json through acquire's reader, NULL when absent */
    size_t nband;             /* lines of the FRF plots' band */
    double *band_f;           /* band_f: [nband] Hz */
    long band_k0;             /* index of band_f[0] in the UFF abscissa */
    double complex *lsfd;     /* lsfd: [npts][nband] LSFD synthesis, NaN outside the
                                 identification band; NULL when not computed */
    rpt_model_view base, ext; /* nmode 0 and NULL arrays when absent */
} rpt_ctx;

/* ---- rpt_load.c: inputs ---- */
ema_status rpt_load_frfs(rpt_ctx *c, ema_error *err);
ema_status rpt_load_geometry(rpt_ctx *c, ema_error *err);
ema_status rpt_load_json_inputs(rpt_ctx *c, ema_error *err);
ema_status rpt_load_modes(rpt_ctx *c, ema_error *err);
/* The files read are of one session: acquire.json, modes.json, fit.json and
 * diagnosis.json carry the same session id (a file without one is not
 * compared); otherwise EMA_EDATA naming the two that disagree. */
ema_status rpt_load_check_session(const rpt_ctx *c, ema_error *err);
ema_status rpt_load_poles(rpt_ctx *c, ema_error *err);
ema_status rpt_set_band(rpt_ctx *c, ema_error *err);
/* legs A..H are groups 0..7, cephalothorax 8, abdomen 9, anything else 10 */
int rpt_point_group(const char *name, const char *part);
extern const char *const rpt_group_title[RPT_GROUPS];

/* ---- rpt_compute.c: what must be computed, by the stages' libraries ---- */
ema_status rpt_lsfd_synthesis(rpt_ctx *c, ema_error *err);
ema_status rpt_model_views(rpt_ctx *c, ema_error *err);
void rpt_model_view_free(rpt_model_view *v);

/* ---- rpt_html.c: page helpers ---- */
void rpt_esc(FILE *fp, const char *s);
void rpt_json_html(FILE *fp, const json_t *v, int depth);
ema_status rpt_embed_plot(rpt_ctx *c, rpt_plot *plot, const char *caption, ema_error *err);
int rpt_embed_png(FILE *h, const char *path);
/* "body-split" -> "a split body at the pedicel"; unknown names as written */
const char *rpt_cause_phrase(const char *cause);
/* 25600 -> "25 600"; digits after the point as given */
void rpt_fmt_thousands(char *out, size_t n, double v, int decimals);

/* ---- sections ---- */
ema_status rpt_first_screen(rpt_ctx *c, ema_error *err);       /* rpt_verdict.c */
void rpt_on_bound_list(FILE *h, const fit_bound_report *calibration);
/* "= 0.02", or "< 0.001" at the floor a bootstrap of `replicates` can
 * give (rpt_verdict.c) */
void rpt_p_value(FILE *h, double p, int replicates);
/* The adopted model in words: the cause's phrase, or the causes' joined
 * by " + " (rpt_verdict.c) */
void rpt_adopted_phrase(FILE *h, const diag_result *d);
ema_status rpt_diagnosis_section(rpt_ctx *c, ema_error *err);  /* rpt_diag.c */
ema_status rpt_acquisition_section(rpt_ctx *c, ema_error *err);/* rpt_static.c */
ema_status rpt_frf_overview(rpt_ctx *c, int coherence, ema_error *err);
ema_status rpt_modes_section(rpt_ctx *c, ema_error *err);
ema_status rpt_fit_section(rpt_ctx *c, ema_error *err);
ema_status rpt_live_sections(rpt_ctx *c, ema_error *err);      /* rpt_live.c */
ema_status rpt_live_script(rpt_ctx *c, ema_error *err);
ema_status rpt_cues_section(rpt_ctx *c, ema_error *err);       /* rpt_cues.c */
ema_status rpt_study_section(rpt_ctx *c, ema_error *err);      /* rpt_files.c */
ema_status rpt_files_section(rpt_ctx *c, ema_error *err);

#endif
