/* effects.h - synthetic sessions with a hidden effect, for testing the
 * diagnosis: a TRUTH spider richer than every model the pipeline fits, with
 * one named effect at a magnitude drawn from a seed, written as a session
 * in the real on-disk format (synth.h) with noise, trigger jitter and one
 * bad repeat.  Nothing written names the effect: the specimen, file names
 * and manifest are the same for every cause.
 */
#ifndef EMA_EFFECTS_H
#define EMA_EFFECTS_H

#include <stdint.h>

#include "ema_error.h"
#include "model.h"
#include "synth.h"

typedef enum {
    FX_NONE,
    FX_BODY_SPLIT,
    FX_BILATERAL_ASYMMETRY,
    FX_FREQ_DAMPING,
    FX_LEG_FLEXIBILITY,
    FX_NON_UNIFORM_INPUT,
    FX_NCAUSES
} fx_cause;

/* The diagnosis.json word of a cause ("none", "body-split", ...). */
const char *fx_cause_name(fx_cause c);
/* The cause of a word; -1 when unknown. */
int fx_cause_from_name(const char *name);

typedef struct {
    fx_cause cause;
    uint64_t seed;        /* draws the truth's values, the magnitude and the noise (1) */
    double magnitude;     /* position in the cause's range, 0 (weakest) .. 1 (strongest);
                             < 0: drawn from the seed (-1) */
    double range_scale;   /* 1: the normal range; < 1 shrinks the effect towards none (1) */
    synth_format format;  /* record format (FLAC 24-bit) */
} fx_params;

void fx_default_params(fx_params *p);

/* What was hidden (for the test and its log; never written to the session). */
typedef struct {
    double magnitude;        /* the position 0..1 used */
    double value;            /* the effect in physical terms (see description) */
    char description[256];   /* e.g. "pedicel bounce mode at 96 Hz" */
    double mass_kg;          /* the truth's total mass */
} fx_truth;

/* The truth model: the spider with a split body, two-segment legs, left and
 * right differing, fractional damping and a plate gradient, all at small
 * background levels and away from the defaults, plus the chosen effect at
 * its magnitude.  Points set to the GP-001 layout.  NULL on error. */
mdl_model *fx_truth_model(const fx_params *p, fx_truth *t, ema_error *err);

/* Write the session into dir: records, points.csv, session.ini (with
 * mass_g, the truth's mass weighed to 0.5 %). */
ema_status fx_write_session(const char *dir, const fx_params *p, fx_truth *t, ema_error *err);

#endif
