/* json_lie.h - "files that lie" for the typed JSON readers: every key and
 * array element of a valid file is removed or given a wrong type in turn,
 * the result is written and read back, and each must be refused with the
 * file and the key named. */
#ifndef EMA_TEST_JSON_LIE_H
#define EMA_TEST_JSON_LIE_H

#include <jansson.h>

#include "ema_error.h"

/* Read path, free what was read, return the status (err filled on failure). */
typedef ema_status (*jl_reader)(const char *path, ema_error *err);

typedef struct {
    int tried, refused, named;
    char first_bad[512]; /* the first mutation accepted or refused without naming its key */
} jl_report;

/* Mutate root (not changed) everywhere except below keys named skip_key
 * (a sub-file with its own reader and tests; may be NULL); keys listed in
 * optional (NULL-terminated, may be NULL) may be removed.  Each mutated
 * file is dir/name. */
void jl_mutate_all(const json_t *root, const char *dir, const char *name, const char *skip_key,
                   const char *const *optional, jl_reader reader, jl_report *rep);

#endif
