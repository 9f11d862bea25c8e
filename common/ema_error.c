/* ema_error.c - error codes, their messages, and formatting. */
#include "ema_error.h"

#include <stdarg.h>
#include <stdio.h>
#include <string.h>

static const char *const code_text[EMA_NCODES] = {
    [EMA_OK] = "success",
    [EMA_ENOMEM] = "out of memory",
    [EMA_EIO] = "input/output error",
    [EMA_EFORMAT] = "malformed file",
    [EMA_EMISSING] = "missing item",
    [EMA_ERANGE] = "value out of range",
    [EMA_EDATA] = "unusable data",
    [EMA_ENUMERIC] = "numerical failure",
    [EMA_EARG] = "bad argument",
};

const char *ema_strerror(ema_status code)
{
    if ((int)code < 0 || code >= EMA_NCODES || !code_text[code])
        return "unknown error code";
    return code_text[code];
}

ema_status ema_error_set(ema_error *err, ema_status code, const char *file, long line,
                         const char *fmt, ...)
{
    if (!err)
        return code;
    err->code = code;
    snprintf(err->file, sizeof err->file, "%s", file ? file : "");
    err->line = line;
    if (fmt) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(err->message, sizeof err->message, fmt, ap);
        va_end(ap);
    } else {
        snprintf(err->message, sizeof err->message, "%s", ema_strerror(code));
    }
    return code;
}

void ema_error_clear(ema_error *err)
{
    if (!err)
        return;
    err->code = EMA_OK;
    err->file[0] = '\0';
    err->line = 0;
    err->message[0] = '\0';
}

ema_error *ema_error_use(ema_error *err, ema_error *local)
{
    ema_error *e = err ? err : local;
    ema_error_clear(e);
    return e;
}

ema_status ema_created(const void *obj, ema_error *e)
{
    if (obj)
        return EMA_OK;
    return e->code != EMA_OK ? e->code : ema_error_set(e, EMA_ENOMEM, NULL, 0, "out of memory");
}

char *ema_error_format(const ema_error *err, char *buf, size_t n)
{
    if (!n)
        return buf;
    const char *msg = err->message[0] ? err->message : ema_strerror(err->code);
    if (err->file[0] && err->line > 0)
        snprintf(buf, n, "%s:%ld: %s", err->file, err->line, msg);
    else if (err->file[0])
        snprintf(buf, n, "%s: %s", err->file, msg);
    else
        snprintf(buf, n, "%s", msg);
    return buf;
}
