/* report.c - the per-session report page: reads OUT_DIR once, writes the
 * page top to bottom into an atomic file.
 *
 * Design: every part is drawn from the files the stages wrote, never from
 * in-memory state of a run, so `ema report` can be rerun on any OUT_DIR.
 * The page opens with the answer (rpt_verdict.c); the interactive parts
 * (rpt_live.c) carry their data inline; the static figures are gnuplot
 * SVG (plot.h).  Nothing is fetched from outside the file.
 *
 * Files: rpt_load.c (inputs), rpt_compute.c (LSFD synthesis and model
 * curves through the stages' libraries), rpt_verdict.c (first screen),
 * rpt_live.c + rpt_page.js (interactive parts), rpt_static.c (tables and
 * figures), rpt_diag.c (the diagnosis), rpt_files.c (studies, raw keys),
 * rpt_cues.c (direction sensing, from cues.json), rpt_html.c (helpers).
 */
#include "report.h"

#include <stdlib.h>
#include <string.h>

#include "atomic_file.h"
#include "json_out.h"
#include "rpt_int.h"

rpt_params rpt_default_params(void)
{
    rpt_params p = {.f_lo_hz = 5.0, .f_hi_hz = 250.0, .width_px = 1100};
    return p;
}

static const char page_css[] =
    "body{font-family:sans-serif;margin:0 auto;max-width:1360px;padding:0 1.2em;color:#222}\n"
    "h1{font-size:1.5em;margin:0.4em 0 0.3em}h1 .sub{font-size:0.6em;color:#555;"
    "font-weight:normal}\nh2{border-bottom:1px solid #ccc;margin-top:1.6em}\n"
    "table{border-collapse:collapse;margin:0.4em 0}td,th{border:1px solid #ccc;"
    "padding:2px 6px;text-align:left;vertical-align:top;font-size:0.9em}\n"
    "table.kv>tbody>tr>th,table.kv>tr>th{background:#f4f4f4}\nfigure{margin:1em 0}"
    "figcaption{font-size:0.9em;color:#555}\nsvg{max-width:100%;height:auto}\n"
    ".note{color:#666;font-size:0.9em}\n"
    ".verdict{font-size:1.15em;line-height:1.4;background:#fff7e6;border-left:4px solid "
    "#d73027;padding:0.45em 0.9em;margin:0.3em 0}\n.verdict.failed,.failed{background:#fddbc7;"
    "color:#67001f}\n"
    ".cols{display:flex;gap:1.5em;align-items:flex-start;flex-wrap:wrap}"
    ".cols>div:first-child{flex:0 0 auto}.cols>div+div{flex:1 1 340px}\n"
    ".t2 caption{text-align:left;font-weight:bold;padding-bottom:2px}td.bad{background:#fddbc7}"
    "\n.gain ul,.next ul{margin:0.2em 0 0.6em 1.1em;padding:0}.gain,.next{font-size:0.95em}\n"
    ".facts{color:#555;font-size:0.9em;margin:0.2em 0}\n"
    "tr.adopted td{background:#fee8c8}\ntr.step th{background:#eef3f8;font-weight:normal}\n"
    ".scroll{overflow-x:auto;max-width:100%}\nnav a{margin-right:1em}\n"
    ".ctl label{margin-right:1em}.panels{display:flex;gap:8px;flex-wrap:wrap}\n"
    ".panel{border:1px solid #ddd}.panel div{font-size:0.85em;padding:2px 6px;"
    "background:#f7f7f7}\n.plot svg{max-width:none}\n"
    ".tip{position:absolute;background:#fff;border:1px solid #888;padding:3px 6px;"
    "font-size:0.85em;pointer-events:none;box-shadow:1px 1px 3px #aaa}\n"
    "code{background:#f2f2f2;padding:2px 4px;word-break:break-all}\n"
    ".frfv{display:flex;gap:10px;flex-wrap:wrap}.pole{cursor:pointer}\n";

static void page_head(rpt_ctx *c)
{
    FILE *h = c->html;
    fputs("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n"
          "<meta name=\"viewport\" content=\"width=device-width\">\n<title>ema report: ", h);
    rpt_esc(h, c->specimen[0] ? c->specimen : c->out_dir);
    fprintf(h, "</title>\n<style>\n%s</style></head><body>\n", page_css);
}

static void nav(FILE *h)
{
    fputs("<nav><a href=\"#shapes\">mode shapes</a><a href=\"#stab\">stabilisation</a>"
          "<a href=\"#frf\">FRF viewer</a><a href=\"#acquisition\">acquisition</a>"
          "<a href=\"#modes\">modes</a><a href=\"#model\">model</a><a href=\"#diagnosis\">"
          "diagnosis</a><a href=\"#files\">files</a></nav>\n", h);
}

static ema_status load_all(rpt_ctx *c, ema_error *err)
{
    ema_status st = rpt_load_frfs(c, err);
    if (!st)
        st = rpt_load_json_inputs(c, err);
    if (!st)
        st = rpt_load_geometry(c, err);
    if (!st)
        st = rpt_load_modes(c, err);
    if (!st)
        st = rpt_load_check_session(c, err);
    if (!st)
        st = rpt_load_poles(c, err);
    if (!st)
        st = rpt_set_band(c, err);
    if (!st && c->mf)
        st = rpt_lsfd_synthesis(c, err);
    if (!st)
        st = rpt_model_views(c, err);
    return st;
}

static ema_status write_page(rpt_ctx *c, ema_error *err)
{
    page_head(c);
    ema_status st = rpt_first_screen(c, err);
    if (!st) {
        nav(c->html);
        st = rpt_live_sections(c, err);
    }
    if (!st)
        st = rpt_acquisition_section(c, err);
    if (!st) {
        fputs("<h2>Transmissibilities</h2>\n", c->html);
        st = rpt_frf_overview(c, 0, err);
    }
    if (!st)
        st = rpt_frf_overview(c, 1, err);
    if (!st)
        st = rpt_modes_section(c, err);
    if (!st)
        st = rpt_fit_section(c, err);
    if (!st)
        st = rpt_diagnosis_section(c, err);
    if (!st)
        st = rpt_cues_section(c, err);
    if (!st)
        st = rpt_study_section(c, err);
    if (!st)
        st = rpt_files_section(c, err);
    if (!st)
        st = rpt_live_script(c, err);
    if (!st)
        fputs("<p class=\"note\">Written by ema.</p>\n</body></html>\n", c->html);
    return st;
}

static void ctx_free(rpt_ctx *c)
{
    uff_file_free(c->frf_file);
    uff_file_free(c->coh_file);
    uff_file_free(c->rep_file);
    for (size_t m = 0; m < c->nmodes; m++)
        free(c->modes[m].shape);
    free(c->modes);
    free(c->pts);
    free(c->geo);
    free(c->poles);
    free(c->band_f);
    free(c->lsfd);
    rpt_model_view_free(&c->base);
    rpt_model_view_free(&c->ext);
    acq_file_free(c->acq);
    idf_modes_free(c->mf);
    fit_result_free(c->fit);
    diag_result_free(c->diag);
}

ema_status rpt_stage_run(const char *out_dir, const rpt_params *params, ema_error *err)
{
    rpt_ctx c = {.out_dir = out_dir, .p = params ? *params : rpt_default_params(),
                 .mass_g = -1};
    ema_atomic_file af = {0};
    char path[EMA_PATH_MAX];
    ema_status st = load_all(&c, err);
    if (!st)
        st = ema_path_join(path, sizeof path, out_dir, "report.html", err);
    if (!st)
        st = ema_atomic_open(&af, path, err);
    if (!st) {
        c.html = af.fp;
        st = write_page(&c, err);
        if (!st)
            st = ema_atomic_commit(&af, err);
        else
            ema_atomic_abort(&af);
    }
    ctx_free(&c);
    return st;
}
