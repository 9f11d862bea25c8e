/* study.h - the parametric studies of the paper's section 4.2 on a spider
 * model: transmissibilities of every DOF while one parameter, input or
 * geometry varies, written as CSV with a gnuplot script that draws them.
 */
#ifndef EMA_MODEL_STUDY_H
#define EMA_MODEL_STUDY_H

#include <stddef.h>

#include "model.h"

typedef struct {
    const char *name;     /* "single-leg", "body-mass", ... */
    const char *summary;  /* one line: what varies, which input, which figure */
} mdl_study_info;

/* The studies, in the paper's order; NULL past the end. */
const mdl_study_info *mdl_study_get(int i);
/* Index of a study by name, -1 if unknown. */
int mdl_study_find(const char *name);

typedef struct {
    double f_lo_hz, f_hi_hz;  /* band (20, 200) */
    double df_hz;             /* line spacing (0.25) */
    int png_width, png_height; /* size of the figure the script draws (1800 x 1250) */
} mdl_study_params;

void mdl_study_default_params(mdl_study_params *sp);

/* Run study `name` on the spider model m (unchanged; its copies vary) and
 * write, as one group commit, into dir (created if needed):
 *   NAME.csv  f_hz, then for each case and each DOF the columns
 *             "CASE:DOF:abs" (|T|, acceleration / acceleration) and
 *             "CASE:DOF:phase_deg" (degrees, wrapped to (-180, 180]);
 *   NAME.gp   a gnuplot script (pngcairo) drawing NAME.png from NAME.csv:
 *             one panel per DOF, one curve per case, the original model's
 *             natural frequencies as dashed lines.
 * Inputs: single-leg uses each leg's single input in turn; every other
 * study the point source of table 3 referred to the plate motion under
 * leg lf1.  The full path of the script goes to script (size n) so the
 * caller can run gnuplot on it.  EMA_EARG for an unknown study or a model
 * without the spider's named parts. */
ema_status mdl_study_run(const char *name, const mdl_model *m, const mdl_study_params *sp,
                         const char *dir, char *script, size_t n, ema_error *err);

#endif
