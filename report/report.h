/* report.h - report.html: one self-contained page per session.
 *
 * Reads what the earlier stages wrote into OUT_DIR (frf.uff, coherence.uff,
 * frf_repeats.uff, acquire.json, modes.json, stabilisation.csv, fit.json,
 * diagnosis.json, the PNG plots of study folders OUT_DIR/study*, and the
 * session's points.csv when acquire.json names a session that still opens)
 * and writes OUT_DIR/report.html: the answer first, animated mode shapes,
 * a stabilisation diagram to pick poles from and an FRF viewer (inline
 * script and data), then tables and gnuplot figures inlined as SVG.  The
 * page loads nothing from outside itself.  Any subset of the standard
 * points, and points of other names, are reported.  Sections whose inputs
 * are absent are left out and said to be so; a present but unreadable input
 * is an error.
 */
#ifndef EMA_REPORT_H
#define EMA_REPORT_H

#include "ema_error.h"

typedef struct {
    double f_lo_hz, f_hi_hz; /* frequency range shown in the FRF plots, Hz */
    int width_px;            /* width of the plots, pixels */
} rpt_params;

rpt_params rpt_default_params(void);

/* Write OUT_DIR/report.html atomically.  EMA_EMISSING when OUT_DIR has no
 * frf.uff (nothing to report); other codes from the inputs or gnuplot. */
ema_status rpt_stage_run(const char *out_dir, const rpt_params *p, ema_error *err);

#endif
