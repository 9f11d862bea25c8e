/* json_lie.c - mutated copies of a JSON file for the typed readers (see
 * json_lie.h). */
#include "json_lie.h"

#include <stdio.h>
#include <string.h>

/* One step of a path into the file: a key, or an index when key is NULL. */
typedef struct {
    const char *key;
    size_t index;
} step;

enum { MAX_DEPTH = 16 };

typedef struct {
    const json_t *root;
    const char *dir, *name, *skip_key;
    const char *const *optional;
    jl_reader reader;
    jl_report *rep;
} walker;

static json_t *follow(json_t *root, const step *path, int n)
{
    json_t *v = root;
    for (int k = 0; k < n && v; k++)
        v = path[k].key ? json_object_get(v, path[k].key) : json_array_get(v, path[k].index);
    return v;
}

static int optional(const walker *w, const char *key)
{
    for (const char *const *o = w->optional; o && *o; o++)
        if (!strcmp(*o, key))
            return 1;
    return 0;
}

/* kind 0: remove the key path[n-1]; 1: give its value a wrong type. */
static void try_one(const walker *w, const step *path, int n, int kind)
{
    const step *last = &path[n - 1];
    if (kind == 0 && (!last->key || optional(w, last->key)))
        return;
    json_t *copy = json_deep_copy(w->root);
    json_t *parent = follow(copy, path, n - 1), *v = follow(copy, path, n);
    char key[64];
    if (last->key)
        snprintf(key, sizeof key, "%s", last->key);
    else
        snprintf(key, sizeof key, "[%zu]", last->index);
    if (kind == 0) {
        json_object_del(parent, last->key);
    } else {
        json_t *wrong = json_is_string(v) ? json_integer(7) : json_string("x");
        if (last->key)
            json_object_set_new(parent, last->key, wrong);
        else
            json_array_set_new(parent, last->index, wrong);
    }
    char path_s[4200];
    snprintf(path_s, sizeof path_s, "%.4000s/%s", w->dir, w->name);
    json_dump_file(copy, path_s, JSON_INDENT(2) | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(10));
    json_decref(copy);
    ema_error err;
    ema_error_clear(&err);
    jl_report *r = w->rep;
    r->tried++;
    const char *what = kind ? "wrong type" : "removed";
    if (w->reader(path_s, &err) != EMA_OK) {
        r->refused++;
        if (strstr(err.message, key) && strstr(err.file, w->name))
            r->named++;
        else if (!r->first_bad[0])
            snprintf(r->first_bad, sizeof r->first_bad, "%s (%s): %.400s", key, what,
                     err.message);
    } else if (!r->first_bad[0]) {
        snprintf(r->first_bad, sizeof r->first_bad, "%s (%s): accepted", key, what);
    }
}

static void walk(const walker *w, step *path, int n)
{
    json_t *v = follow((json_t *)w->root, path, n);
    if (n >= MAX_DEPTH - 1)
        return;
    if (json_is_object(v)) {
        const char *key;
        json_t *c;
        json_object_foreach(v, key, c)
        {
            if (w->skip_key && !strcmp(key, w->skip_key))
                continue;
            path[n] = (step){key, 0};
            if (!json_is_null(c)) {
                try_one(w, path, n + 1, 0);
                try_one(w, path, n + 1, 1);
            }
            walk(w, path, n + 1);
        }
    } else if (json_is_array(v)) {
        for (size_t i = 0; i < json_array_size(v); i++) {
            path[n] = (step){NULL, i};
            try_one(w, path, n + 1, 1);
            walk(w, path, n + 1);
        }
    }
}

void jl_mutate_all(const json_t *root, const char *dir, const char *name, const char *skip_key,
                   const char *const *optional_keys, jl_reader reader, jl_report *rep)
{
    memset(rep, 0, sizeof *rep);
    walker w = {root, dir, name, skip_key, optional_keys, reader, rep};
    step path[MAX_DEPTH];
    walk(&w, path, 0);
}
