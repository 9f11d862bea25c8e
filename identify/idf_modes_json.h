/* idf_modes_json.h - modes.json as a JSON tree, for a reader that shows the
 * file under its own keys (the report's "files" part) without parsing it a
 * second time.  Kept out of identify.h so that identify's API does not need
 * jansson. */
#ifndef EMA_IDF_MODES_JSON_H
#define EMA_IDF_MODES_JSON_H

#include <jansson.h>

#include "identify.h"
#include "json_out.h"

/* The tree idf_modes_write writes for m (keys in the file's order); values
 * that could not be added or were not finite are recorded in g, which must
 * not be NULL.  NULL when out of memory. */
json_t *idf_modes_json(const idf_modes_file *m, ema_json_guard *g);

#endif
