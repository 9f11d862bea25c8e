/* cli_progress.h - one updating progress line on a terminal.
 *
 * Shown only when stderr is a terminal and --quiet is not set: the line is
 * redrawn in place ("\r", clear to the end of the line), cut to the
 * terminal's width so it never wraps.  Elsewhere (a log file, a pipe)
 * nothing is drawn and callers print plain lines instead. */
#ifndef EMA_CLI_PROGRESS_H
#define EMA_CLI_PROGRESS_H

typedef struct {
    int on;       /* drawing: stderr is a terminal and not --quiet */
    int drawn;    /* a line is on the screen */
    int width;    /* terminal columns */
} cli_progress;

/* Decide whether to draw (after the options are parsed, for --quiet). */
void cli_progress_init(cli_progress *p);

/* Replace the line with the formatted text (nothing when p->on is 0). */
void cli_progress_show(cli_progress *p, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* Remove the line, so that plain lines can follow. */
void cli_progress_clear(cli_progress *p);

/* "1h02m", "3m05s", "42s": a duration for a progress line. */
void cli_duration(double seconds, char *buf, int n);

#endif
