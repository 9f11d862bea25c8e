/* plot.h - figures drawn by gnuplot, returned as SVG text for embedding.
 *
 * A figure is a gnuplot script (with its data in inline datablocks) built
 * in memory; rpt_plot_render() runs gnuplot on it with the svg terminal and
 * returns the SVG document, so report.html stays one self-contained file.
 */
#ifndef EMA_REPORT_PLOT_H
#define EMA_REPORT_PLOT_H

#include <stddef.h>
#include <stdio.h>

#include "ema_error.h"

typedef struct rpt_plot rpt_plot;

/* Start a figure of width x height pixels.  NULL on allocation failure. */
rpt_plot *rpt_plot_create(int width_px, int height_px);

/* The script being built: write gnuplot commands and datablocks here
 * (`$name << EOD ... EOD`).  The terminal line is already written. */
FILE *rpt_plot_script(rpt_plot *p);

/* Write text into the script s as one gnuplot string literal: single
 * quoted, a quote inside doubled, a control character (which would end the
 * command) written as '?'.  gnuplot expands neither back-quoted commands
 * nor macros inside single quotes, so no text from an input file, whatever
 * it holds, runs as a command or changes the script around it. */
void rpt_plot_quote(FILE *s, const char *text);

/* Run gnuplot on the script.  On success *svg points to a NUL-terminated
 * SVG document owned by p (valid until rpt_plot_free) and *len its length.
 * EMA_EIO when gnuplot cannot run, EMA_EDATA when it rejects the script
 * (its first error line is in the message). */
ema_status rpt_plot_render(rpt_plot *p, const char **svg, size_t *len, ema_error *err);

void rpt_plot_free(rpt_plot *p);

/* Name of the gnuplot program (EMA_GNUPLOT overrides "gnuplot"). */
const char *rpt_gnuplot_program(void);

#endif
