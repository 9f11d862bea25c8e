/* ema_text.h - a text that grows by printf-style appends: the stdout
 * tables of the stages (fit_result_table, diag_result_table).
 *
 * An append that fails (out of memory, or a format the C library cannot
 * convert) marks the text and later appends do nothing, so the writer
 * checks once, in ema_text_finish, instead of after every line.
 */
#ifndef EMA_TEXT_H
#define EMA_TEXT_H

#include <stddef.h>

#include "ema_error.h"

typedef struct {
    char *s;       /* s: [cap] NUL-terminated, NULL until the first append */
    size_t n, cap; /* n: length without the NUL */
    int failed;    /* an append failed: the text is incomplete */
} ema_text;

/* Append printf(fmt, ...) to t (zero-initialised before the first call). */
void ema_text_add(ema_text *t, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* Hand the text over: *out gets it (malloc'd, the caller frees; "" when
 * nothing was appended) and EMA_OK, or, when an append failed or the
 * final allocation fails, *out NULL and EMA_ENOMEM naming what ("the
 * table").  t is empty afterwards either way. */
ema_status ema_text_finish(ema_text *t, char **out, const char *what, ema_error *err);

#endif
