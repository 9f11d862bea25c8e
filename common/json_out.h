/* json_out.h - JSON outputs that are finite and whole.
 *
 * jansson cannot represent NaN or Inf, and silently dropping such a value
 * would hide a numerical fault.  Stages build numbers through ema_jreal(),
 * which remembers the first non-finite value; ema_json_write() then refuses
 * to write, naming the value, instead of producing a plausible file.
 *
 * Trees are built through ema_jset() / ema_jappend() instead of
 * json_object_set_new() / json_array_append_new(), whose failures (an
 * allocation failing, a builder returning NULL) would otherwise drop a key
 * silently: the guard remembers the first key that could not be added, and
 * the dump refuses with EMA_ENOMEM naming it.
 */
#ifndef EMA_JSON_OUT_H
#define EMA_JSON_OUT_H

#include <jansson.h>

#include "atomic_file.h"
#include "ema_error.h"

typedef struct {
    int nonfinite;      /* count of non-finite values met */
    char first[256];    /* description of the first one */
    int unbuilt;        /* count of values that could not be added */
    char first_unbuilt[128]; /* the key (or "array element") of the first */
} ema_json_guard;

/* json_object_set_new(obj, key, v), remembered in g when it fails (obj or
 * v NULL, or the insertion failing).  v is consumed either way. */
void ema_jset(ema_json_guard *g, json_t *obj, const char *key, json_t *v);

/* json_array_append_new(arr, v), remembered in g when it fails (what names
 * the array in the message).  v is consumed either way. */
void ema_jappend(ema_json_guard *g, json_t *arr, const char *what, json_t *v);

/* ema_jset / ema_jappend for writers that return NULL when their tree is
 * incomplete (fit_result_json, diag_result_json): a failed insertion sets
 * *bad instead of being recorded in a guard.  v is consumed either way. */
void ema_jput(json_t *obj, const char *key, json_t *v, int *bad);
void ema_jpush(json_t *arr, json_t *v, int *bad);

/* json_real(v) for finite v; otherwise json_null(), recorded in g under
 * the name what. */
json_t *ema_jreal(ema_json_guard *g, const char *what, double v);

/* A [re, im] pair through ema_jreal. */
json_t *ema_jcomplex(ema_json_guard *g, const char *what, double re, double im);

/* Serialise root (indented, keys in insertion order) into an open atomic
 * file.  Refuses with EMA_ENUMERIC when g saw a non-finite value, with
 * EMA_ENOMEM when root is NULL or g saw a value that could not be added. */
ema_status ema_json_dump(json_t *root, const ema_json_guard *g, ema_atomic_file *af,
                         ema_error *err);

/* Open, dump and commit path in one step. */
ema_status ema_json_write(json_t *root, const ema_json_guard *g, const char *path,
                          ema_error *err);

/* Load a JSON file; EMA_EIO / EMA_EFORMAT with file and line on failure. */
json_t *ema_json_read(const char *path, ema_error *err);

#endif
