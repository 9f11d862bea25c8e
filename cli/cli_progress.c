/* cli_progress.c - the updating progress line of `ema batch` and `ema run`. */
#include <stdarg.h>
#include <stdio.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include "cli.h"
#include "cli_progress.h"

enum { DEFAULT_COLUMNS = 80, LINE_MAX_BYTES = 512 };

void cli_progress_init(cli_progress *p)
{
    p->on = !cli_quiet && isatty(STDERR_FILENO);
    p->drawn = 0;
    p->width = DEFAULT_COLUMNS;
    struct winsize ws;
    if (p->on && ioctl(STDERR_FILENO, TIOCGWINSZ, &ws) == 0 && ws.ws_col > 10)
        p->width = ws.ws_col;
}

void cli_progress_show(cli_progress *p, const char *fmt, ...)
{
    if (!p->on)
        return;
    char line[LINE_MAX_BYTES];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    /* one column short of the width: a full last column would wrap on
     * some terminals; cut by characters, not bytes (UTF-8 continuation
     * bytes take no column) */
    int cols = 0, i = 0;
    for (; line[i]; i++) {
        if (((unsigned char)line[i] & 0xC0) != 0x80 && ++cols >= p->width)
            break;
    }
    line[i] = '\0';
    fprintf(stderr, "\r\033[K%s", line);
    fflush(stderr);
    p->drawn = 1;
}

void cli_progress_clear(cli_progress *p)
{
    if (!p->on || !p->drawn)
        return;
    fputs("\r\033[K", stderr);
    fflush(stderr);
    p->drawn = 0;
}

void cli_duration(double seconds, char *buf, int n)
{
    long s = seconds > 0 ? (long)(seconds + 0.5) : 0;
    if (s >= 3600)
        snprintf(buf, (size_t)n, "%ldh%02ldm", s / 3600, s / 60 % 60);
    else if (s >= 60)
        snprintf(buf, (size_t)n, "%ldm%02lds", s / 60, s % 60);
    else
        snprintf(buf, (size_t)n, "%lds", s);
}
