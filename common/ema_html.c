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

int ema_url_path(FILE *fp, const char *s)
{
    static const char hex[] = "0123456789ABCDEF";
    if (fputs("./", fp) == EOF)
        return EOF;
    for (const unsigned char *p = (const unsigned char *)s; p && *p; p++) {
        int plain = (*p >= 'A' && *p <= 'Z') || (*p >= 'a' && *p <= 'z') ||
                    (*p >= '0' && *p <= '9') || *p == '-' || *p == '.' || *p == '_' ||
                    *p == '~' || *p == '/';
        if (plain ? fputc(*p, fp) == EOF
                  : fprintf(fp, "%%%c%c", hex[*p >> 4], hex[*p & 15]) < 0)
            return EOF;
    }
    return 0;
}
