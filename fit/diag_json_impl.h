/* diag_json_impl.h - the parts of diagnosis.json that more than one file
 * of fit/ writes or reads (diag_json.c, diag_steps_json.c).  Not
 * installed. */
#ifndef EMA_DIAG_JSON_IMPL_H
#define EMA_DIAG_JSON_IMPL_H

#include "diag.h"
#include "json_in.h"

typedef ema_jin_ctx rd;

#define bad_value(c, at, key, ...) ema_jin_bad((c)->file, at, key, (c)->err, __VA_ARGS__)

/* Writers: *bad is set when a value could not be added. */
json_t *diag_errors_to_json(const diag_errors *e, ema_json_guard *g, int *bad);
json_t *diag_gain_to_json(const diag_gain *gn, ema_json_guard *g, int *bad);
json_t *diag_failures_to_json(const diag_failures *f, ema_json_guard *g, int *bad);

/* Their readers, every key checked; `at` is the object's path. */
ema_status diag_read_errors(const rd *c, const json_t *o, const char *at, diag_errors *e);
ema_status diag_read_gain(const rd *c, const json_t *o, const char *at, int nmode,
                          diag_gain *g);
ema_status diag_read_failures(const rd *c, const json_t *o, const char *at, diag_failures *f);
ema_status diag_read_model(const rd *c, const json_t *o, const char *at, mdl_model **m);

/* The verdict a word names (a candidate, DIAG_NONE, DIAG_UNEXPLAINED);
 * below DIAG_UNEXPLAINED for any other word. */
int diag_verdict_of(const char *w);

/* "causes", "steps" and "remaining" (diag_steps_json.c). */
ema_status diag_steps_to_json(json_t *root, const diag_result *r, ema_json_guard *g);
ema_status diag_read_steps(const rd *c, const json_t *root, diag_result *r);

#endif
