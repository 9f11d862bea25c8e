/* json_in.c - typed reading of inter-stage JSON files (see json_in.h). */
#include "json_in.h"
#include "ema_input.h"

#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "json_out.h"

char *ema_jin_path(char *buf, size_t n, const char *at, const char *key, long i)
{
    if (!key)
        snprintf(buf, n, "%s[%ld]", at ? at : "", i);
    else if (at && *at)
        snprintf(buf, n, "%s.%s", at, key);
    else
        snprintf(buf, n, "%s", key);
    return buf;
}

/* The value under key, or an error naming it. */
static ema_status get(const json_t *o, const char *key, const char *file, const char *at,
                      const json_t **v, ema_error *err)
{
    char p[512];
    *v = json_is_object(o) ? json_object_get(o, key) : NULL;
    if (!*v)
        return ema_error_set(err, EMA_EMISSING, file, 0, "%s: missing",
                             ema_jin_path(p, sizeof p, at, key, 0));
    return EMA_OK;
}

static ema_status wrong(const char *file, const char *at, const char *key, long i,
                        const char *what, ema_error *err)
{
    char p[512];
    return ema_error_set(err, EMA_EFORMAT, file, 0, "%s: expected %s",
                         ema_jin_path(p, sizeof p, at, key, i), what);
}

static ema_status real_of(const json_t *j, const char *file, const char *at, const char *key,
                          long i, double *v, ema_error *err)
{
    if (!json_is_number(j))
        return wrong(file, at, key, i, "a number", err);
    *v = json_number_value(j);
    if (!isfinite(*v)) {
        char p[512];
        return ema_error_set(err, EMA_ERANGE, file, 0, "%s: not finite",
                             ema_jin_path(p, sizeof p, at, key, i));
    }
    return EMA_OK;
}

ema_status ema_jin_real(const json_t *o, const char *key, const char *file, const char *at,
                        double *v, ema_error *err)
{
    const json_t *j;
    ema_status st = get(o, key, file, at, &j, err);
    return st ? st : real_of(j, file, at, key, 0, v, err);
}

ema_status ema_jin_int(const json_t *o, const char *key, const char *file, const char *at,
                       int *v, ema_error *err)
{
    const json_t *j;
    ema_status st = get(o, key, file, at, &j, err);
    if (st)
        return st;
    if (!json_is_integer(j) || json_integer_value(j) < INT_MIN || json_integer_value(j) > INT_MAX)
        return wrong(file, at, key, 0, "an integer", err);
    *v = (int)json_integer_value(j);
    return EMA_OK;
}

ema_status ema_jin_bool(const json_t *o, const char *key, const char *file, const char *at,
                        int *v, ema_error *err)
{
    const json_t *j;
    ema_status st = get(o, key, file, at, &j, err);
    if (st)
        return st;
    if (!json_is_boolean(j))
        return wrong(file, at, key, 0, "true or false", err);
    *v = json_is_true(j);
    return EMA_OK;
}

ema_status ema_jin_session_id(const json_t *o, const char *file, char *buf, ema_error *err)
{
    buf[0] = '\0';
    if (!json_object_get(o, "session_id"))
        return EMA_OK;
    char id[EMA_SESSION_ID_MAX];
    EMA_TRY(ema_jin_string(o, "session_id", file, "", id, sizeof id, err));
    if (!ema_session_id_valid(id))
        return ema_error_set(err, EMA_EFORMAT, file, 0,
                             "session_id: expected %d lowercase hexadecimal digits",
                             EMA_SESSION_ID_LEN);
    memcpy(buf, id, sizeof id);
    return EMA_OK;
}

ema_status ema_jin_string(const json_t *o, const char *key, const char *file, const char *at,
                          char *buf, size_t n, ema_error *err)
{
    const json_t *j;
    ema_status st = get(o, key, file, at, &j, err);
    if (st)
        return st;
    if (!json_is_string(j))
        return wrong(file, at, key, 0, "a string", err);
    if (json_string_length(j) >= n || strlen(json_string_value(j)) != json_string_length(j)) {
        char p[512];
        return ema_error_set(err, EMA_ERANGE, file, 0,
                             "%s: longer than %zu bytes or holds a NUL",
                             ema_jin_path(p, sizeof p, at, key, 0), n - 1);
    }
    memcpy(buf, json_string_value(j), json_string_length(j) + 1);
    return EMA_OK;
}

ema_status ema_jin_object(const json_t *o, const char *key, const char *file, const char *at,
                          const json_t **v, ema_error *err)
{
    ema_status st = get(o, key, file, at, v, err);
    if (!st && !json_is_object(*v))
        st = wrong(file, at, key, 0, "an object", err);
    return st;
}

ema_status ema_jin_array(const json_t *o, const char *key, const char *file, const char *at,
                         const json_t **v, size_t *count, ema_error *err)
{
    ema_status st = get(o, key, file, at, v, err);
    if (!st && !json_is_array(*v))
        st = wrong(file, at, key, 0, "an array", err);
    if (!st && count)
        *count = json_array_size(*v);
    return st;
}

ema_status ema_jin_elem_real(const json_t *a, size_t i, const char *file, const char *at,
                             double *v, ema_error *err)
{
    const json_t *j = json_array_get(a, i);
    if (!j)
        return wrong(file, at, NULL, (long)i, "an element", err);
    return real_of(j, file, at, NULL, (long)i, v, err);
}

ema_status ema_jin_elem_object(const json_t *a, size_t i, const char *file, const char *at,
                               const json_t **v, ema_error *err)
{
    *v = json_array_get(a, i);
    if (!json_is_object(*v))
        return wrong(file, at, NULL, (long)i, "an object", err);
    return EMA_OK;
}

ema_status ema_jin_bad(const char *file, const char *at, const char *key, ema_error *err,
                       const char *fmt, ...)
{
    char p[512], what[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(what, sizeof what, fmt, ap);
    va_end(ap);
    return ema_error_set(err, EMA_ERANGE, file, 0, "%s: %s",
                         key ? ema_jin_path(p, sizeof p, at, key, 0) : at, what);
}

ema_status ema_jin_array_max(const json_t *o, const char *key, const char *file, const char *at,
                             size_t max, const json_t **v, int *count, ema_error *err)
{
    size_t n;
    ema_status st = ema_jin_array(o, key, file, at, v, &n, err);
    if (st)
        return st;
    if (n > max)
        return ema_jin_bad(file, at, key, err, "%zu elements, at most %zu", n, max);
    *count = (int)n;
    return EMA_OK;
}

ema_status ema_jin_word(const json_t *o, const char *key, const char *file, const char *at,
                        const char *want, ema_error *err)
{
    char buf[1024];
    ema_status st = ema_jin_string(o, key, file, at, buf, sizeof buf, err);
    if (st)
        return st;
    if (strcmp(buf, want))
        return ema_jin_bad(file, at, key, err, "\"%.200s\", expected \"%.200s\"", buf, want);
    return EMA_OK;
}

ema_status ema_jin_item(const json_t *a, int i, const char *file, const char *at, const char *key,
                        char *ai, size_t n, const json_t **o, ema_error *err)
{
    char ap[400];
    ema_jin_path(ap, sizeof ap, at, key, 0);
    ema_jin_path(ai, n, ap, NULL, i);
    return ema_jin_elem_object(a, (size_t)i, file, ap, o, err);
}

ema_status ema_jin_load(const char *path, json_t **root, ema_error *err)
{
    *root = ema_json_read(path, err);
    if (!*root)
        return err && err->code ? err->code : EMA_EIO;
    if (json_is_object(*root))
        return EMA_OK;
    json_decref(*root);
    *root = NULL;
    return ema_error_set(err, EMA_EFORMAT, path, 0, "not a JSON object");
}

ema_status ema_jin_pair(const json_t *o, const char *key, const char *file, const char *at,
                        double v[2], ema_error *err)
{
    const json_t *a;
    size_t n;
    char ap[512];
    EMA_TRY(ema_jin_array(o, key, file, at, &a, &n, err));
    if (n != 2)
        return ema_jin_bad(file, at, key, err, "%zu elements, expected 2", n);
    ema_jin_path(ap, sizeof ap, at, key, 0);
    EMA_TRY(ema_jin_elem_real(a, 0, file, ap, &v[0], err));
    return ema_jin_elem_real(a, 1, file, ap, &v[1], err);
}

ema_status ema_jin_read_file(const char *path, const ema_jin_reader *r, void **out,
                             ema_error *err)
{
    *out = NULL;
    json_t *root;
    ema_status st = ema_jin_load(path, &root, err);
    if (st)
        return st;
    void *res = calloc(1, r->size);
    ema_jin_ctx c = {path, err};
    st = res ? r->read(&c, root, res)
             : ema_error_set(err, EMA_ENOMEM, path, 0, "out of memory");
    json_decref(root);
    if (st != EMA_OK)
        r->release(res);
    else
        *out = res;
    return st;
}
