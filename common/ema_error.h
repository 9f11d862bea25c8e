/* ema_error.h - the one error type shared by every stage of the pipeline.
 *
 * Libraries never print or exit: a failing call fills a caller-owned
 * ema_error (file, line, message) and returns its code.  The front end
 * prints it as "ema: file:line: message" and exits non-zero.
 */
#ifndef EMA_ERROR_H
#define EMA_ERROR_H

#include <stddef.h>

typedef enum {
    EMA_OK = 0,
    EMA_ENOMEM,   /* out of memory */
    EMA_EIO,      /* a file could not be opened, read, written or renamed */
    EMA_EFORMAT,  /* a file's content does not follow its format */
    EMA_EMISSING, /* a required key, column, record or point is absent */
    EMA_ERANGE,   /* a value is outside its allowed range */
    EMA_EDATA,    /* the data cannot support a sound result (NaN, clipping, no pulse, ...) */
    EMA_ENUMERIC, /* a numerical routine failed (singular system, no convergence) */
    EMA_EARG,     /* a bad argument or setting from the caller */
    EMA_NCODES    /* number of codes; not an error */
} ema_status;

enum { EMA_ERROR_TEXT_MAX = 1024 };

typedef struct {
    ema_status code;
    char file[EMA_ERROR_TEXT_MAX];    /* file at fault, "" when none */
    long line;                        /* 1-based line in that file, 0 when none */
    char message[EMA_ERROR_TEXT_MAX]; /* what is wrong, one line, no trailing newline */
} ema_error;

/* Short fixed description of a code ("out of memory", ...); never NULL. */
const char *ema_strerror(ema_status code);

/* Fill err (which may be NULL) and return code, so a caller can write
 * `return ema_error_set(err, EMA_EFORMAT, path, line, "bad %s", key);`.
 * file may be NULL; line 0 means no line. */
ema_status ema_error_set(ema_error *err, ema_status code, const char *file, long line,
                         const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 5, 6)))
#endif
    ;

/* Reset err to EMA_OK with empty texts. */
void ema_error_clear(ema_error *err);

/* err when it is not NULL, else local; cleared either way.  For the
 * constructors, whose callers may pass no error. */
ema_error *ema_error_use(ema_error *err, ema_error *local);

/* The status of a constructor that gave obj (NULL on failure) after
 * filling e: EMA_OK, e's code, or EMA_ENOMEM (set in e) when it failed
 * without saying why (a failed allocation). */
ema_status ema_created(const void *obj, ema_error *e);

/* Write "file:line: message" (parts omitted when absent) into buf of size n;
 * returns buf. */
char *ema_error_format(const ema_error *err, char *buf, size_t n);

#endif
