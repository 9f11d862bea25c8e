/* cues_stage.h - the cues stage: from an output folder's calibrated model
 * (fit.json) and adopted extended model (diagnosis.json), what each leg
 * senses of a point source's substrate wave at every azimuth and how well
 * the eight legs tell its direction (model/cues.h does the physics;
 * docs/cues.md the definitions).  Writes cues.json (cues_file: writer and
 * typed reader side by side in cues_json.c), cues.csv and two gnuplot
 * scripts.  Used by `ema cues`, `ema run --cues` and the report.
 */
#ifndef EMA_CUES_STAGE_H
#define EMA_CUES_STAGE_H

#include <stddef.h>

#include "cues.h"
#include "ema_error.h"
#include "json_out.h"

enum {
    CUES_NAZ = 72,          /* azimuths, 5 degrees apart from 0 */
    CUES_MODELS_MAX = 16,   /* models in one file */
    CUES_NAME_MAX = 48,     /* a model's name, including the NUL */
    CUES_NF_MAX = 2001      /* frequencies of the cues */
};

/* What --vary changes, on the baseline: each at two factors. */
typedef enum {
    CUES_VARY_NONE,
    CUES_VARY_LEG_SPAN,        /* every claw's distance from its joint x0.8, x1.2 */
    CUES_VARY_JOINT_STIFFNESS, /* every leg joint's spring x0.5, x2 */
    CUES_VARY_BODY_MASS,       /* the body's mass (each part's when split) x0.5, x2 */
    CUES_VARY_ALL              /* the three above */
} cues_vary;

/* "leg-span", "joint-stiffness", "body-mass", "all" (-1 when unknown). */
int cues_vary_find(const char *name);

typedef struct {
    mdl_cues_params cues;   /* the wave, the band and the noise (mdl_cues_default_params) */
    double cue_step_hz;     /* spacing of the frequencies the cues are kept at, a multiple of
                               the band's line spacing (5) */
    double cap_deg;         /* the largest bound written: a local bound says nothing
                               beyond it (180) */
    cues_vary vary;         /* CUES_VARY_NONE */
} cues_params;

void cues_default_params(cues_params *p);

/* One model's cues. */
typedef struct {
    char name[CUES_NAME_MAX]; /* "baseline", "extended", "propagation", "baseline leg-span
                                 x0.8", ... */
    char source[64];          /* where it comes from: "fit.json", "diagnosis.json: body-split",
                                 "reference", "fit.json, leg-span x0.8" */
    double acuity_deg[CUES_NAZ]; /* the band's CRB on the azimuth, degrees */
    double mean_acuity_deg;   /* their mean over the azimuths */
    double *acuity_line_deg;  /* [naz][nf]: the CRB from each frequency's line alone */
    double *amplitude;        /* [8][naz][nf]: |s|, joint deformation / wave at the centre */
    double *phase_deg;        /* [8][naz][nf]: arg s, degrees in (-180, 180] */
} cues_model;

typedef struct {
    mdl_cues_params wave;     /* speed, distance, attenuation, Q, band, line spacing, noise */
    double cap_deg;
    char cause[32];           /* diagnosis.json's cause, "" when there is none */
    double azimuth_deg[CUES_NAZ];
    int nf;
    double *freq_hz;          /* [nf] */
    int nmodel;
    cues_model model[CUES_MODELS_MAX];
} cues_file;

void cues_file_free(cues_file *f);

/* Index of the model named name, -1 if absent. */
int cues_file_find(const cues_file *f, const char *name);

/* The cues of models m[n] (borrowed) named names[n] with sources[n], in
 * that order, into *out (a new file; free with cues_file_free).  m[i] NULL
 * (i > 0) stands for the propagation reference on m[0]'s claws.  EMA_EARG
 * for a model without the spider's joints or contacts, or bad
 * parameters. */
ema_status cues_compute(int n, const mdl_model *const *m, const char *const *names,
                        const char *const *sources, const cues_params *p, cues_file **out,
                        ema_error *err);

/* cues.json of a file (keys in the order of docs/outputs.md). */
json_t *cues_file_json(const cues_file *f, ema_json_guard *g);

/* Read cues.json (path), validating every key; errors name the file and
 * the key.  *out: a new file. */
ema_status cues_file_read(const char *path, cues_file **out, ema_error *err);

/* The output names the stage writes into a folder. */
#define CUES_JSON "cues.json"
#define CUES_CSV "cues.csv"
#define CUES_ACUITY_GP "cues_acuity.gp"
#define CUES_LEGS_GP "cues_legs.gp"

/* Read out_dir/fit.json's model and, when diagnosis.json adopts one, the
 * extended model; with p->vary the baseline's variations; compute; write
 * out_dir/cues.json, cues.csv and the scripts cues_acuity.gp and
 * cues_legs.gp (gnuplot pngcairo, data inline; they draw the file named by
 * the gnuplot variable outfile) as one group commit.  *out (may be NULL)
 * receives the file. */
ema_status cues_stage_run(const char *out_dir, const cues_params *p, cues_file **out,
                          ema_error *err);

/* The stdout table: the band's acuity of every model at every 30 degrees and
 * its mean.  *text: malloc'd. */
ema_status cues_file_table(const cues_file *f, char **text, ema_error *err);

#endif
