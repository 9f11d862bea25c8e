/* ema_html.c - the HTML escaper (see ema_html.h). */
#include "ema_html.h"

int ema_html_escape(FILE *fp, const char *s)
{
    for (; s && *s; s++) {
        const char *ref = NULL;
        switch (*s) {
        case '&': ref = "&amp;"; break;
        case '<': ref = "&lt;"; break;
        case '>': ref = "&gt;"; break;
        case '"': ref = "&quot;"; break;
        default: break;
        }
        if (ref ? fputs(ref, fp) == EOF : fputc(*s, fp) == EOF)
            return EOF;
    }
    return 0;
}
