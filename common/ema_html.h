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

/* Write the relative path s to fp as a link target: "./" first, so no
 * folder name reads as a scheme ("javascript:"), then every byte other than
 * A-Z a-z 0-9 - . _ ~ / percent-encoded, so the result needs no further
 * escaping inside a double-quoted attribute.  Returns 0 or EOF. */
int ema_url_path(FILE *fp, const char *s);

#endif
