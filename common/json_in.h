/* json_in.h - typed reading of the JSON files between stages.
 *
 * Each reader of an inter-stage file (modes.json, fit.json,
 * diagnosis.json) validates every key it takes through these helpers, so a
 * wrong or missing value is refused with a message naming the file and the
 * key's path inside it ("candidates[2].errors.mac: expected a number"),
 * never read as 0.  `at` is the path of the object o (e.g.
 * "candidates[2]", or "" for the root); the key is appended to it.
 */
#ifndef EMA_JSON_IN_H
#define EMA_JSON_IN_H

#include <jansson.h>
#include <stddef.h>

#include "ema_error.h"

/* Load the JSON file path, which must hold an object, into *root (the
 * caller json_decref()s it); otherwise an error naming the file (EMA_EIO,
 * EMA_EFORMAT with the line of a syntax error) and *root NULL. */
ema_status ema_jin_load(const char *path, json_t **root, ema_error *err);

/* A finite number (integer or real).  EMA_EMISSING when absent,
 * EMA_EFORMAT for another type, EMA_ERANGE when not finite. */
ema_status ema_jin_real(const json_t *o, const char *key, const char *file, const char *at,
                        double *v, ema_error *err);

/* An integer that fits an int. */
ema_status ema_jin_int(const json_t *o, const char *key, const char *file, const char *at,
                       int *v, ema_error *err);

/* true or false, as 1 or 0. */
ema_status ema_jin_bool(const json_t *o, const char *key, const char *file, const char *at,
                        int *v, ema_error *err);

/* A string shorter than n bytes, copied into buf[n]; EMA_ERANGE when longer. */
ema_status ema_jin_string(const json_t *o, const char *key, const char *file, const char *at,
                          char *buf, size_t n, ema_error *err);

/* The optional key "session_id" (common/ema_input.h): "" into
 * buf[EMA_SESSION_ID_MAX] when absent (a file of an older ema or another
 * tool), else exactly EMA_SESSION_ID_LEN lowercase hex digits. */
ema_status ema_jin_session_id(const json_t *o, const char *file, char *buf, ema_error *err);

/* A [a, b] pair of finite numbers into v[2]; EMA_ERANGE for another
 * length. */
ema_status ema_jin_pair(const json_t *o, const char *key, const char *file, const char *at,
                        double v[2], ema_error *err);

/* What a typed reader passes down its functions: the file every message
 * names and where the error goes. */
typedef struct {
    const char *file;
    ema_error *err;
} ema_jin_ctx;

/* How a stage reads its typed file: size bytes of zeros are allocated
 * for the result, read fills them from the file's object, release frees a
 * result, complete or not. */
typedef struct {
    size_t size;
    ema_status (*read)(const ema_jin_ctx *c, const json_t *root, void *out);
    void (*release)(void *result);
} ema_jin_reader;

/* Load path (a JSON object) and read it with r: *out the new result, or
 * NULL with the reader's error (the partial result released). */
ema_status ema_jin_read_file(const char *path, const ema_jin_reader *r, void **out,
                             ema_error *err);

/* An object or an array (borrowed, valid while o is); *count, which may
 * be NULL, receives the array's length. */
ema_status ema_jin_object(const json_t *o, const char *key, const char *file, const char *at,
                          const json_t **v, ema_error *err);
ema_status ema_jin_array(const json_t *o, const char *key, const char *file, const char *at,
                         const json_t **v, size_t *count, ema_error *err);

/* Element i of array a as a finite number / an object; `at` is the array's
 * path. */
ema_status ema_jin_elem_real(const json_t *a, size_t i, const char *file, const char *at,
                             double *v, ema_error *err);
ema_status ema_jin_elem_object(const json_t *a, size_t i, const char *file, const char *at,
                               const json_t **v, ema_error *err);

/* Element i of the array a, read from key of the object at `at`, as an
 * object; its path ("at.key[i]") goes into ai[n] for the messages about
 * its own keys. */
ema_status ema_jin_item(const json_t *a, int i, const char *file, const char *at, const char *key,
                        char *ai, size_t n, const json_t **o, ema_error *err);

/* Return the status of x from the calling reader unless it is EMA_OK. */
#define EMA_TRY(x)                                                                          \
    do {                                                                                    \
        ema_status ema_try_ = (x);                                                          \
        if (ema_try_ != EMA_OK)                                                             \
            return ema_try_;                                                                \
    } while (0)

/* An array of at most max elements; *count gets its length.  EMA_ERANGE
 * when longer. */
ema_status ema_jin_array_max(const json_t *o, const char *key, const char *file, const char *at,
                             size_t max, const json_t **v, int *count, ema_error *err);

/* A string that must be exactly want (the fixed texts a file carries). */
ema_status ema_jin_word(const json_t *o, const char *key, const char *file, const char *at,
                        const char *want, ema_error *err);

/* EMA_ERANGE "at.key: <what>" (key may be NULL: at alone), for values of
 * the right type that a reader refuses. */
ema_status ema_jin_bad(const char *file, const char *at, const char *key, ema_error *err,
                       const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 5, 6)))
#endif
    ;

/* at + "." + key (or key alone when at is empty) into buf[n]; "[i]" when
 * key is NULL.  Returns buf. */
char *ema_jin_path(char *buf, size_t n, const char *at, const char *key, long i);

#endif
