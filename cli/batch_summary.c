/* batch_summary.c - the batch's summary.csv, summary.html and --json rows.
 *
 * summary.html is one self-contained page: the table with a link to every
 * session's report.html (its ema.log when it failed), filters by cause,
 * smallest gain, status and text, and sorting by any column.  Its script
 * is inline and loads nothing, so the page works from a file:// URL and
 * when mailed.  The filters can also be set in the address after '#'
 * (summary.html#status=failed&sort=gain&desc=1), which links a colleague
 * straight to "the failed ones" and lets a headless browser test them.
 */
#include <ini.h>
#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/statvfs.h>
#include <sys/wait.h>
#include <unistd.h>

#include "batch.h"
#include "diag.h"
#include "ema_html.h"
#include "identify.h"
#include "json_out.h"

typedef struct {
    char specimen[256], date[64], mass[64];
} session_info;

typedef struct {
    session_info info;
    char modes[512], cause[64], gain[256], status[32], reason[1100];
} summary_row;

static int info_handler(void *user, const char *section, const char *name, const char *value)
{
    session_info *s = user;
    if (strcmp(section, "session") != 0)
        return 1;
    if (!strcmp(name, "specimen"))
        snprintf(s->specimen, sizeof s->specimen, "%s", value);
    else if (!strcmp(name, "date"))
        snprintf(s->date, sizeof s->date, "%s", value);
    else if (!strcmp(name, "mass_g"))
        snprintf(s->mass, sizeof s->mass, "%s", value);
    return 1;
}

void batch_failure_reason(const job *j, char *buf, size_t n)
{
    if (j->why[0]) {
        snprintf(buf, n, "%s", j->why);
        return;
    }
    char log[EMA_PATH_MAX], line[1024];
    int found = 0;
    FILE *fp = ema_path_join(log, sizeof log, j->out, "ema.log", NULL) ? NULL : fopen(log, "r");
    while (fp && fgets(line, sizeof line, fp))
        if (!strncmp(line, "ema: ", 5)) {
            line[strcspn(line, "\r\n")] = '\0';
            snprintf(buf, n, "%s", line + 5);
            found = 1;
        }
    if (fp)
        fclose(fp);
    if (found)
        return;
    /* No reason in the log: say how it ended, and whether its file system
     * is full (the reason could not be written then). */
    int st = j->exit_status;
    if (WIFSIGNALED(st))
        snprintf(buf, n, "killed by signal %d", WTERMSIG(st));
    else
        snprintf(buf, n, "exited with status %d", WIFEXITED(st) ? WEXITSTATUS(st) : -1);
    struct statvfs fs;
    if (statvfs(j->out, &fs) == 0 && fs.f_bavail == 0) {
        size_t k = strlen(buf);
        snprintf(buf + k, n - k, "; no space left on the device of %s (its ema.log holds no "
                 "reason)", j->out);
    }
}

/* The identified frequencies, through the typed reader: a modes.json
 * that does not read leaves the column empty. */
static void gather_modes(const job *j, summary_row *row)
{
    char path[EMA_PATH_MAX];
    idf_modes_file *m = NULL;
    ema_error err;
    if (ema_path_join(path, sizeof path, j->out, "modes.json", NULL) || access(path, R_OK) != 0 ||
        idf_modes_read(path, &m, &err) != EMA_OK)
        return;
    size_t len = 0;
    for (int i = 0; i < m->res.nmode && len < sizeof row->modes; i++)
        len += (size_t)snprintf(row->modes + len, sizeof row->modes - len, "%s%.2f", i ? " " : "",
                                m->res.modes[i].freq_hz);
    idf_modes_free(m);
}

/* The cause and the gain (the best candidate's held-out FRF error
 * reduction, the "gain" block of diagnosis.json) through the typed
 * reader: a diagnosis.json that does not read leaves both empty. */
static void gather_diagnosis(const job *j, summary_row *row)
{
    char path[EMA_PATH_MAX];
    diag_result *d = NULL;
    ema_error err;
    if (ema_path_join(path, sizeof path, j->out, "diagnosis.json", NULL) ||
        access(path, R_OK) != 0 || diag_result_read(path, &d, &err) != EMA_OK)
        return;
    snprintf(row->cause, sizeof row->cause, "%s", diag_verdict_name(d->verdict));
    if (diag_extended_gain(d))
        snprintf(row->gain, sizeof row->gain, "%.3f", diag_extended_gain(d)->frf_reduction);
    /* a cause named while the baseline sat on a material bound is evidence,
       not a clean fit: the row says so, as the report does */
    if (d->calibration_failed) {
        size_t len = (size_t)snprintf(row->reason, sizeof row->reason,
                                      "baseline on a material bound:");
        const fit_bound_report *b = &d->baseline_calibration;
        for (int k = 0; k < b->n && len < sizeof row->reason; k++)
            if (b->p[k].material)
                len += (size_t)snprintf(row->reason + len, sizeof row->reason - len, " %s %s",
                                        b->p[k].name, b->p[k].side < 0 ? "lower" : "upper");
    }
    diag_result_free(d);
}

static void gather_row(const job *j, summary_row *row)
{
    memset(row, 0, sizeof *row);
    char ini[EMA_PATH_MAX];
    if (!ema_path_join(ini, sizeof ini, j->session, "session.ini", NULL))
        ini_parse(ini, info_handler, &row->info);
    /* only a finished session's outputs are its results: a failed or
     * running one may still hold an earlier run's files */
    if (j->state == JOB_OK || j->state == JOB_SKIPPED) {
        gather_modes(j, row);
        gather_diagnosis(j, row);
    }
    static const char *const status[] = {"not run", "running", "ok", "failed", "ok (up to date)"};
    snprintf(row->status, sizeof row->status, "%s", status[j->state]);
    if (j->state == JOB_FAILED)
        batch_failure_reason(j, row->reason, sizeof row->reason);
}

/* A cell a spreadsheet would take for a formula: it starts with = + - @,
 * a tab or a carriage return and is not simply a number (-0.5 is data). */
static int formula_like(const char *s)
{
    if (!s[0] || !strchr("=+-@\t\r", s[0]))
        return 0;
    char *end;
    strtod(s, &end);
    return end == s || *end != '\0';
}

/* CSV field: quoted when it holds a comma, quote or newline, or could be
 * read as a formula; a formula-like cell also gets a leading ' so that a
 * spreadsheet shows it as text. */
static void csv_field(FILE *fp, const char *s, int last)
{
    int formula = formula_like(s);
    if (formula || strpbrk(s, ",\"\n\r")) {
        fputc('"', fp);
        if (formula)
            fputc('\'', fp);
        for (; *s; s++) {
            if (*s == '"')
                fputc('"', fp);
            fputc(*s == '\n' || *s == '\r' ? ' ' : *s, fp);
        }
        fputc('"', fp);
    } else {
        fputs(s, fp);
    }
    fputc(last ? '\n' : ',', fp);
}

/* The page's script: filters (cause, smallest gain, status, text) and
 * sorting (click a heading; again to reverse), both also read from and
 * written to the address after '#'.  Rows carry their sort keys in
 * data-v attributes of their cells, so the script never parses text. */
static const char page_script[] =
    "<script>\n"
    "(function(){\n"
    "var tb=document.querySelector('#sessions tbody'),rows=[].slice.call(tb.rows),\n"
    "  heads=[].slice.call(document.querySelectorAll('#sessions th')),\n"
    "  fc=document.getElementById('f-cause'),fg=document.getElementById('f-gain'),\n"
    "  fs=document.getElementById('f-status'),ft=document.getElementById('f-text'),\n"
    "  shown=document.getElementById('shown'),sortCol=-1,desc=false;\n"
    "var causes={};rows.forEach(function(r){var c=r.getAttribute('data-cause');if(c)causes[c]=1;});\n"
    "Object.keys(causes).sort().forEach(function(c){var o=document.createElement('option');"
    "o.value=c;o.textContent=c;fc.appendChild(o);});\n"
    "function key(r,i){var c=r.cells[i],v=c.getAttribute('data-v');"
    "return v===null?c.textContent.toLowerCase():v;}\n"
    "function sortBy(i,d){sortCol=i;desc=d;var num=heads[i].getAttribute('data-num')==='1';\n"
    "  rows.sort(function(a,b){var x=key(a,i),y=key(b,i);\n"
    "    if(num){x=x===''?-Infinity:+x;y=y===''?-Infinity:+y;}\n"
    "    var c=x<y?-1:x>y?1:0;return d?-c:c;});\n"
    "  rows.forEach(function(r){tb.appendChild(r);});\n"
    "  heads.forEach(function(h,k){h.setAttribute('aria-sort',k===i?(d?'descending':'ascending'):'none');});}\n"
    "function apply(){var c=fc.value,g=parseFloat(fg.value),s=fs.value,t=ft.value.toLowerCase(),n=0;\n"
    "  rows.forEach(function(r){var gv=r.getAttribute('data-gain'),ok=true;\n"
    "    if(c&&r.getAttribute('data-cause')!==c)ok=false;\n"
    "    if(!isNaN(g)&&(gv===''||+gv<g))ok=false;\n"
    "    if(s&&r.getAttribute('data-status')!==s)ok=false;\n"
    "    if(t&&r.textContent.toLowerCase().indexOf(t)<0)ok=false;\n"
    "    r.hidden=!ok;n+=ok;});\n"
    "  shown.textContent=n+' of '+rows.length+' sessions shown';\n"
    "  var h=[];if(c)h.push('cause='+encodeURIComponent(c));if(!isNaN(g))h.push('gain='+g);\n"
    "  if(s)h.push('status='+encodeURIComponent(s));if(t)h.push('text='+encodeURIComponent(t));\n"
    "  if(sortCol>=0)h.push('sort='+heads[sortCol].getAttribute('data-key'),'desc='+(desc?1:0));\n"
    "  if(history.replaceState)history.replaceState(null,'',h.length?'#'+h.join('&'):location.pathname);}\n"
    "heads.forEach(function(h,i){h.addEventListener('click',function(){"
    "sortBy(i,sortCol===i?!desc:false);apply();});});\n"
    "[fc,fg,fs,ft].forEach(function(e){e.addEventListener('input',apply);"
    "e.addEventListener('change',apply);});\n"
    "var q={};location.hash.slice(1).split('&').forEach(function(p){var k=p.indexOf('=');"
    "if(k>0)q[p.slice(0,k)]=decodeURIComponent(p.slice(k+1));});\n"
    "if(q.cause)fc.value=q.cause;if(q.gain)fg.value=q.gain;if(q.status)fs.value=q.status;"
    "if(q.text)ft.value=q.text;\n"
    "heads.forEach(function(h,i){if(h.getAttribute('data-key')===q.sort)sortBy(i,q.desc==='1');});\n"
    "apply();\n"
    "})();\n"
    "</script>\n";

static const char page_head[] =
    "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n"
    "<title>ema batch summary</title>\n"
    "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}"
    "td,th{border:1px solid #ccc;padding:4px 8px;text-align:left}"
    "th{cursor:pointer;background:#f4f4f4;user-select:none}"
    "th[aria-sort=ascending]::after{content:' \\25B2'}"
    "th[aria-sort=descending]::after{content:' \\25BC'}"
    "td.num{text-align:right}.failed{background:#fdd}.pending{background:#eee}"
    "#filters{margin:1em 0}#filters label{margin-right:1.5em}</style></head><body>\n"
    "<h1>Batch summary</h1>\n";

static const char page_filters[] =
    "<div id=\"filters\">"
    "<label>cause <select id=\"f-cause\"><option value=\"\">any</option></select></label>"
    "<label>gain at least <input id=\"f-gain\" type=\"number\" step=\"0.05\" "
    "placeholder=\"any\" size=\"6\"></label>"
    "<label>status <select id=\"f-status\"><option value=\"\">any</option>"
    "<option value=\"ok\">ok</option><option value=\"failed\">failed</option>"
    "<option value=\"not-run\">not run</option></select></label>"
    "<label>find <input id=\"f-text\" type=\"search\" placeholder=\"session, specimen, "
    "reason\"></label><span id=\"shown\"></span></div>\n"
    "<table id=\"sessions\"><thead><tr>"
    "<th data-key=\"session\">session</th><th data-key=\"specimen\">specimen</th>"
    "<th data-key=\"date\">date</th><th data-key=\"mass\" data-num=\"1\">mass (g)</th>"
    "<th data-key=\"modes\" data-num=\"1\">modes (Hz)</th><th data-key=\"cause\">cause</th>"
    "<th data-key=\"gain\" data-num=\"1\">gain</th><th data-key=\"status\">status</th>"
    "</tr></thead><tbody>\n";

/* The status group a row filters under. */
static const char *status_key(job_state s)
{
    return s == JOB_OK || s == JOB_SKIPPED ? "ok" : s == JOB_FAILED ? "failed" : "not-run";
}

/* One cell; sort_key (may be NULL) becomes its data-v attribute. */
static void html_cell(FILE *h, const char *cls, const char *sort_key, const char *text)
{
    fputs(cls ? "<td class=\"num\"" : "<td", h);
    if (sort_key) {
        fputs(" data-v=\"", h);
        ema_html_escape(h, sort_key);
        fputc('"', h);
    }
    fputc('>', h);
    ema_html_escape(h, text);
    fputs("</td>", h);
}

static void html_row(FILE *h, const job *j, const summary_row *r)
{
    const char *cls = j->state == JOB_FAILED ? "failed" : j->state == JOB_OK ||
                      j->state == JOB_SKIPPED ? "" : "pending";
    fprintf(h, "<tr class=\"%s\" data-status=\"%s\" data-cause=\"", cls, status_key(j->state));
    ema_html_escape(h, r->cause);
    fputs("\" data-gain=\"", h);
    ema_html_escape(h, r->gain);
    fputs("\"><td><a href=\"", h);
    ema_url_path(h, j->rel);
    /* a session that has not run has no log yet: its folder then */
    fputs(j->state == JOB_FAILED    ? "/ema.log\">"
          : j->state == JOB_PENDING ? "/\">"
                                    : "/report.html\">",
          h);
    ema_html_escape(h, j->rel);
    fputs("</a></td>", h);
    html_cell(h, NULL, NULL, r->info.specimen);
    html_cell(h, NULL, NULL, r->info.date);
    html_cell(h, "num", r->info.mass, r->info.mass);
    /* modes sort by the first (lowest) frequency */
    char first[32];
    snprintf(first, sizeof first, "%.*s", (int)strcspn(r->modes, " "), r->modes);
    html_cell(h, NULL, first, r->modes);
    html_cell(h, NULL, NULL, r->cause);
    html_cell(h, "num", r->gain, r->gain);
    char status[sizeof r->status + sizeof r->reason + 2];
    snprintf(status, sizeof status, "%s%s%s", r->status, r->reason[0] ? ": " : "", r->reason);
    html_cell(h, NULL, NULL, status);
    fputs("</tr>\n", h);
}

ema_status batch_write_summary(const job_list *L, const char *out_root, ema_error *err)
{
    ema_atomic_file files[2];
    char csv[EMA_PATH_MAX], html[EMA_PATH_MAX];
    ema_status st = ema_path_join(csv, sizeof csv, out_root, "summary.csv", err);
    if (!st)
        st = ema_path_join(html, sizeof html, out_root, "summary.html", err);
    if (!st)
        st = ema_atomic_open(&files[0], csv, err);
    if (st)
        return st;
    if ((st = ema_atomic_open(&files[1], html, err))) {
        ema_atomic_abort(&files[0]);
        return st;
    }
    FILE *c = files[0].fp, *h = files[1].fp;
    fputs("session,specimen,date,mass_g,modes_hz,cause,gain_frf_heldout,status,reason\n", c);
    size_t nok = 0, nfail = 0;
    for (size_t i = 0; i < L->n; i++) {
        nok += L->items[i].state == JOB_OK || L->items[i].state == JOB_SKIPPED;
        nfail += L->items[i].state == JOB_FAILED;
    }
    fputs(page_head, h);
    fprintf(h, "<p>%zu sessions: %zu ok, %zu failed, %zu not run. Click a heading to sort; "
               "the gain is the share of the baseline model's held-out FRF error that the "
               "extended model removes.</p>\n",
            L->n, nok, nfail, L->n - nok - nfail);
    fputs(page_filters, h);
    for (size_t i = 0; i < L->n; i++) {
        const job *j = &L->items[i];
        summary_row r;
        gather_row(j, &r);
        const char *fields[] = {j->rel,  r.info.specimen, r.info.date, r.info.mass, r.modes,
                                r.cause, r.gain,          r.status,    r.reason};
        for (int f = 0; f < 9; f++)
            csv_field(c, fields[f], f == 8);
        html_row(h, j, &r);
    }
    fputs("</tbody></table>\n", h);
    fputs(page_script, h);
    fputs("</body></html>\n", h);
    return ema_atomic_commit_all(files, 2, err);
}

/* A number of the summary as JSON: null when the column is empty or not
 * a number (a session.ini's mass_g is free text until acquire checks it). */
static json_t *json_number_or_null(ema_json_guard *g, const char *what, const char *text)
{
    char *end;
    double v = strtod(text, &end);
    return end != text && !*end && isfinite(v) ? ema_jreal(g, what, v) : json_null();
}

int batch_print_json(const job_list *L)
{
    ema_json_guard g = {0};
    json_t *rows = json_array();
    for (size_t i = 0; i < L->n; i++) {
        summary_row r;
        gather_row(&L->items[i], &r);
        /* the CSV's columns under the CSV's names, numbers as numbers */
        json_t *modes = json_array();
        for (char *s = r.modes, *end;; s = end) {
            double f = strtod(s, &end);
            if (end == s)
                break;
            ema_jappend(&g, modes, "modes_hz", ema_jreal(&g, "modes_hz", f));
        }
        ema_jappend(&g, rows, "summary row",
                    json_pack("{s:s,s:s,s:s,s:o,s:o,s:s,s:o,s:s,s:s}", "session",
                              L->items[i].rel, "specimen", r.info.specimen, "date", r.info.date,
                              "mass_g", json_number_or_null(&g, "mass_g", r.info.mass),
                              "modes_hz", modes, "cause", r.cause, "gain_frf_heldout",
                              json_number_or_null(&g, "gain_frf_heldout", r.gain), "status",
                              r.status, "reason", r.reason));
    }
    int bad = !rows || g.unbuilt ||
              json_dumpf(rows, stdout, JSON_INDENT(2) | JSON_REAL_PRECISION(10)) != 0 ||
              fputc('\n', stdout) == EOF;
    json_decref(rows);
    return bad;
}
