/* ema_text.c - a growing text; see ema_text.h. */
#include "ema_text.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void ema_text_add(ema_text *t, const char *fmt, ...)
{
    if (t->failed)
        return;
    va_list ap;
    va_start(ap, fmt);
    int need = vsnprintf(NULL, 0, fmt, ap);
    va_end(ap);
    if (need < 0) {
        t->failed = 1;
        return;
    }
    if (t->n + (size_t)need + 1 > t->cap) {
        size_t cap = (t->cap + (size_t)need + 1) * 2;
        char *s = realloc(t->s, cap);
        if (!s) {
            t->failed = 1;
            return;
        }
        t->s = s, t->cap = cap;
    }
    va_start(ap, fmt);
    vsnprintf(t->s + t->n, t->cap - t->n, fmt, ap);
    va_end(ap);
    t->n += (size_t)need;
}

ema_status ema_text_finish(ema_text *t, char **out, const char *what, ema_error *err)
{
    *out = NULL;
    if (!t->failed && !t->s)
        t->s = calloc(1, 1);
    ema_status st = EMA_OK;
    if (t->failed || !t->s) {
        free(t->s);
        st = ema_error_set(err, EMA_ENOMEM, NULL, 0, "out of memory for %s", what);
    } else {
        *out = t->s;
    }
    memset(t, 0, sizeof *t);
    return st;
}
