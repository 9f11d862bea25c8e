/* json_out.h - JSON outputs that are finite and whole.
 *
 * jansson cannot represent NaN or Inf, and silently dropping such a value
 * would hide a numerical fault.  Stages build numbers through ema_jreal(),
 * which remembers the first non-finite value; ema_json_write() then refuses
 * to write, naming the value, instead of producing a plausible file.
 */
#ifndef EMA_JSON_OUT_H
#define EMA_JSON_OUT_H

#include <jansson.h>

#include "atomic_file.h"
#include "ema_error.h"

typedef struct {
    int nonfinite;      /* count of non-finite values met */
    char first[256];    /* description of the first one */
} ema_json_guard;

/* json_real(v) for finite v; otherwise json_null(), recorded in g under
 * the name what. */
json_t *ema_jreal(ema_json_guard *g, const char *what, double v);

/* A [re, im] pair through ema_jreal. */
json_t *ema_jcomplex(ema_json_guard *g, const char *what, double re, double im);

/* Serialise root (indented, keys in insertion order) into an open atomic
 * file.  Refuses with EMA_ENUMERIC when g saw a non-finite value. */
ema_status ema_json_dump(json_t *root, const ema_json_guard *g, ema_atomic_file *af,
                         ema_error *err);

/* Open, dump and commit path in one step. */
ema_status ema_json_write(json_t *root, const ema_json_guard *g, const char *path,
                          ema_error *err);

/* Load a JSON file; EMA_EIO / EMA_EFORMAT with file and line on failure. */
json_t *ema_json_read(const char *path, ema_error *err);

#endif
