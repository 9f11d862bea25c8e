/* model_json.h - the model as a JSON object, for the files that embed one
 * (fit.json, diagnosis.json) and the model files.  Kept out of model.h so
 * that the model's API does not need jansson. */
#ifndef EMA_MODEL_JSON_H
#define EMA_MODEL_JSON_H

#include <jansson.h>

#include "json_out.h"
#include "model.h"

/* The model (description + values, with units) as a JSON object:
 *   {"format": "ema-model-1", "parameters": [{"name", "unit", "value",
 *    "lo", "hi", "log"}...], "bodies": [...], "masses": [...],
 *    "connectors": [...], "base_gradient": {...} | null}
 * Parts refer to parameters by name.  Non-finite values go through g. */
json_t *mdl_to_json(const mdl_model *m, ema_json_guard *g);

/* Read that object back.  file names the source in errors (may be NULL).
 * Accepts the model object itself or any object with it under "model"
 * (so fit.json can be read directly).  EMA_EMISSING for a missing key,
 * EMA_EFORMAT for a wrong type, EMA_ERANGE for a bad value (negative
 * mass, ...), each naming the file and the offending key. */
mdl_model *mdl_from_json(const json_t *root, const char *file, ema_error *err);

#endif
