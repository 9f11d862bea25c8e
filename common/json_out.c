/* json_out.c - guarded JSON numbers and atomic JSON files. */
#include "json_out.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "ema_input.h"

json_t *ema_jreal(ema_json_guard *g, const char *what, double v)
{
    if (isfinite(v))
        return json_real(v);
    if (g && g->nonfinite++ == 0)
        snprintf(g->first, sizeof g->first, "%s", what ? what : "a value");
    return json_null();
}

static void unbuilt(ema_json_guard *g, const char *what)
{
    if (g && g->unbuilt++ == 0)
        snprintf(g->first_unbuilt, sizeof g->first_unbuilt, "%s", what ? what : "a value");
}

/* jansson releases v when the insertion fails, obj NULL included */
void ema_jset(ema_json_guard *g, json_t *obj, const char *key, json_t *v)
{
    if (json_object_set_new(obj, key, v) != 0)
        unbuilt(g, key);
}

void ema_jappend(ema_json_guard *g, json_t *arr, const char *what, json_t *v)
{
    if (json_array_append_new(arr, v) != 0)
        unbuilt(g, what);
}

void ema_jput(json_t *obj, const char *key, json_t *v, int *bad)
{
    if (json_object_set_new(obj, key, v) != 0)
        *bad = 1;
}

void ema_jpush(json_t *arr, json_t *v, int *bad)
{
    if (json_array_append_new(arr, v) != 0)
        *bad = 1;
}

json_t *ema_jcomplex(ema_json_guard *g, const char *what, double re, double im)
{
    json_t *a = json_array();
    ema_jappend(g, a, what, ema_jreal(g, what, re));
    ema_jappend(g, a, what, ema_jreal(g, what, im));
    if (!a)
        unbuilt(g, what);
    return a;
}

ema_status ema_json_dump(json_t *root, const ema_json_guard *g, ema_atomic_file *af,
                         ema_error *err)
{
    if (!root || (g && g->unbuilt))
        return ema_error_set(err, EMA_ENOMEM, af->final_path, 0,
                             "out of memory building the JSON tree (first value lost: %s)",
                             g && g->unbuilt ? g->first_unbuilt : "the root");
    if (g && g->nonfinite)
        return ema_error_set(err, EMA_ENUMERIC, af->final_path, 0,
                             "refusing to write %d non-finite value(s), first: %s", g->nonfinite,
                             g->first);
    if (json_dumpf(root, af->fp, JSON_INDENT(2) | JSON_PRESERVE_ORDER | JSON_REAL_PRECISION(10)) !=
            0 ||
        fputc('\n', af->fp) == EOF)
        return ema_error_set(err, EMA_EIO, af->final_path, 0, "cannot write JSON");
    return EMA_OK;
}

ema_status ema_json_write(json_t *root, const ema_json_guard *g, const char *path,
                          ema_error *err)
{
    ema_atomic_file af;
    ema_status st = ema_atomic_open(&af, path, err);
    if (st)
        return st;
    st = ema_json_dump(root, g, &af, err);
    if (st) {
        ema_atomic_abort(&af);
        return st;
    }
    return ema_atomic_commit(&af, err);
}

json_t *ema_json_read(const char *path, ema_error *err)
{
    json_error_t je;
    FILE *fp;
    if (ema_fopen_regular(path, &fp, err))
        return NULL;
    json_t *root = json_loadf(fp, 0, &je);
    fclose(fp);
    /* jansson reports running out of memory as a syntax error: a caller
     * cannot tell the two apart, so none may skip a file that fails here */
    if (!root)
        ema_error_set(err, EMA_EFORMAT, path, je.line > 0 ? je.line : 0, "%s", je.text);
    return root;
}
