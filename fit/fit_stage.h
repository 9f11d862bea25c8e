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

/* The JSON of one calibration (shared with the diagnosis): parameters
 * with intervals, identifiability, pairs and errors; the model itself
 * under "model" when with_model. */
json_t *fit_result_json(const fit_calib_result *r, const fit_inputs *in, const mdl_model *m,
                        int with_model, ema_json_guard *g);

/* fit.json's "calibration" block: status "ok" or "on-bound" (a calibration
 * failure), failed, the parameters on a bound (lower / upper, value,
 * bounds, neutral = an extension's neutral end the caller allows), and
 * whether the fit was retried from other starts.  Part of
 * fit_result_json; the diagnosis writes it per model. */
json_t *fit_calibration_json(const fit_calib_result *r, const mdl_model *m, ema_json_guard *g);

#endif
