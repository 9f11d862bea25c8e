/* ema_html.h - text into HTML: the one escaper used by report.html and the
 * batch summary.html. */
#ifndef EMA_HTML_H
#define EMA_HTML_H

#include <stdio.h>

/* Write s to fp with & < > " replaced by their character references, so
 * that it is safe as element text and inside a double-quoted attribute
 * (the only quoting our pages use).  s may be NULL (nothing written).  Returns 0,
 * or EOF when a write failed (the stream's error flag is then set too). */
int ema_html_escape(FILE *fp, const char *s);

#endif
