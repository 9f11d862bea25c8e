/* test_report.c - report.html: the answer on the first screen, every part
 * present, self-contained; a session measured at a subset of the points
 * (two legs left out) plus a point of another name still gets its report;
 * and, in headless Chromium, from the DOM: the verdict within the first
 * screen, no console errors, the mode animation advancing, a tooltip on a
 * hovered pole and the `ema identify` command after two clicks, which is
 * then run to show that it reproduces the edited selection.
 *
 * Without Chromium the browser checks print "skipped"; under CI=true they
 * fail instead (CI installs it with mk/deps.sh --tests). */
#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "harness.h"
#include "lib/session_gen.h"
#include "lib/tmpdir.h"

static int count(const char *hay, const char *needle)
{
    int n = 0;
    for (const char *p = hay; (p = strstr(p, needle)); p += strlen(needle))
        n++;
    return n;
}

static long file_size(const char *path)
{
    struct stat sb;
    return stat(path, &sb) == 0 ? (long)sb.st_size : -1;
}

static const char *chromium(void)
{
    static const char *const names[] = {"/usr/bin/chromium", "/usr/bin/chromium-browser",
                                        "/usr/bin/google-chrome"};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
        if (access(names[i], X_OK) == 0)
            return names[i];
    return NULL;
}

/* Checks on the page text alone. */
static void page_checks(const char *html, const char *what)
{
    CHECK(!strstr(html, "src=\"http") && !strstr(html, "href=\"http") &&
              !strstr(html, "<script src") && !strstr(html, "url(http") &&
              !strstr(html, "@import") && !strstr(html, "fetch(") &&
              !strstr(html, "XMLHttpRequest"),
          "%s: self-contained (no external resource, no network call)", what);
    const char *verdict = strstr(html, "id=\"verdict\"");
    const char *shapes = strstr(html, "id=\"shapes\"");
    const char *files = strstr(html, "id=\"files\"");
    CHECK(verdict && shapes && verdict < shapes, "%s: the verdict comes before everything else",
          what);
    /* raw keys only inside the collapsed files part */
    const char *raw = strstr(html, "sample_rate_hz");
    CHECK(files && (!raw || raw > files), "%s: no raw key before the files part", what);
    CHECK(strstr(html, "sample rate ") != NULL, "%s: human label 'sample rate'", what);
    const char *parts[] = {"Mode shapes", "Stabilisation diagram", "FRF viewer", "Acquisition",
                           "Transmissibilities", "Identified modes", "AutoMAC",
                           "id=\"ema-data\"", "id=\"identify-cmd\""};
    for (size_t i = 0; i < sizeof parts / sizeof parts[0]; i++)
        CHECK(strstr(html, parts[i]) != NULL, "%s: page has '%s'", what, parts[i]);
    CHECK(count(html, "<svg") == count(html, "</svg>") && count(html, "<svg") >= 3,
          "%s: inline SVG figures, all closed (%d)", what, count(html, "<svg"));
}

/* f_hz of the row-th pole (0-based) of stabilisation.csv, NaN if absent. */
static double pole_f(const char *out, int row)
{
    char path[1024], line[512];
    snprintf(path, sizeof path, "%s/stabilisation.csv", out);
    FILE *fp = fopen(path, "r");
    double f = NAN;
    int r = -1;
    while (fp && fgets(line, sizeof line, fp))
        if (r++ == row) {
            int o;
            if (sscanf(line, "%d,%lf", &o, &f) != 2)
                f = NAN;
            break;
        }
    if (fp)
        fclose(fp);
    return f;
}

/* The report with a probe: errors recorded from the first script on, and
 * after the page script a test that acts on the page and writes what it
 * saw as JSON into <pre id="ema-test">. */
static const char probe_head[] =
    "<script>window.__emaErrors=[];window.addEventListener('error',function(e){"
    "window.__emaErrors.push(String(e.message));});(function(){var ce=console.error;"
    "console.error=function(){window.__emaErrors.push([].join.call(arguments,' '));"
    "ce.apply(console,arguments);};})();</script>";
static const char probe_tail[] =
    "<script>(function(){var R={errors:window.__emaErrors||[]};"
    "function fin(){var p=document.createElement('pre');p.id='ema-test';"
    "p.textContent=JSON.stringify(R);document.body.appendChild(p);}"
    "try{var v=document.getElementById('verdict');R.verdict=v?v.textContent:'';"
    "R.verdict_bottom=v?v.getBoundingClientRect().bottom+window.scrollY:-1;"
    "R.viewport=window.innerHeight;R.load_ms=performance.now();"
    "var cv=document.getElementById('shape-canvas-0');R.f0=cv?cv.toDataURL():'';"
    "}catch(e){R.errors.push('probe: '+e);}"
    "setTimeout(function(){try{var cv=document.getElementById('shape-canvas-0');"
    "var f1=cv?cv.toDataURL():'';R.anim_differs=R.f0!==''&&f1!==''&&f1!==R.f0;delete R.f0;"
    "R.frames=window.emaAnim?window.emaAnim.frames:-1;"
    "var D=JSON.parse(document.getElementById('ema-data').textContent),P=D.poles,sel=[],i,"
    "j=-1,drop=-1,tol=D.ident.tol;for(i=0;i<P.f.length;i++)if(P.s[i])sel.push(i);"
    "var near=function(f,skip){return sel.some(function(k){return k!==skip&&"
    "Math.abs(P.f[k]-f)<=tol*Math.max(f,P.f[k]);});};"
    "sel.forEach(function(k){if(drop<0&&!near(P.f[k],k))drop=k;});"
    "for(i=0;i<P.f.length&&j<0;i++)if(!P.s[i]&&P.c[i]==='s'&&!near(P.f[i],-1)&&"
    "P.f[i]>=D.ident.band[0]&&P.f[i]<=D.ident.band[1])j=i;"
    "var q=function(k){return document.querySelector('#stab-plot .pole[data-i=\"'+k+'\"]');};"
    "var t=q(drop);t.dispatchEvent(new MouseEvent('mouseover',{bubbles:true,clientX:60,"
    "clientY:60}));var tip=document.getElementById('stab-tip');R.tip_shown=!tip.hidden;"
    "R.tip=tip.textContent;t.dispatchEvent(new MouseEvent('click',{bubbles:true}));"
    "q(j).dispatchEvent(new MouseEvent('click',{bubbles:true}));R.drop=drop;R.pick=j;"
    "R.cmd=document.getElementById('identify-cmd').textContent;"
    "var dots=document.querySelectorAll('#frf-skel .pt');R.frf_dots=dots.length;"
    "if(dots.length>1)dots[1].dispatchEvent(new MouseEvent('click',{bubbles:true}));"
    "var tt=document.getElementById('frf-title');R.frf_title=tt?tt.textContent:'';"
    "R.frf_paths=document.querySelectorAll('#frf-svg path').length;"
    "}catch(e){R.errors.push('probe: '+e);}fin();},800);})();</script>";

/* Copy html with the probe into path; 0 on success. */
static int write_probe_page(const char *html, const char *path)
{
    const char *head = strstr(html, "<head>"), *end = strstr(html, "</body>");
    FILE *fp = head && end ? fopen(path, "w") : NULL;
    if (!fp)
        return -1;
    fwrite(html, 1, (size_t)(head + 6 - html), fp);
    fputs(probe_head, fp);
    fwrite(head + 6, 1, (size_t)(end - head - 6), fp);
    fputs(probe_tail, fp);
    fputs(end, fp);
    return fclose(fp) == 0 ? 0 : -1;
}

static void unescape_html(char *s)
{
    static const char *const ent[][2] = {{"&quot;", "\""}, {"&lt;", "<"}, {"&gt;", ">"},
                                         {"&amp;", "&"}};
    char *o = s;
    for (char *p = s; *p;) {
        int hit = 0;
        for (size_t k = 0; k < 4 && !hit; k++)
            if (!strncmp(p, ent[k][0], strlen(ent[k][0]))) {
                *o++ = ent[k][1][0];
                p += strlen(ent[k][0]);
                hit = 1;
            }
        if (!hit)
            *o++ = *p++;
    }
    *o = '\0';
}

static const char *browser_flags =
    "--headless --no-sandbox --disable-gpu --disable-quic --no-first-run "
    "--disable-background-networking --disable-component-update --disable-sync "
    "--hide-scrollbars --window-size=1400,900";

/* Load the probe page, return what the probe wrote (parsed), or NULL. */
static json_t *run_probe(const char *browser, const char *dir, const char *page, int *console)
{
    char cmd[4096], dom[1024], log[1024];
    snprintf(dom, sizeof dom, "%s/dom.html", dir);
    snprintf(log, sizeof log, "%s/chromium.log", dir);
    snprintf(cmd, sizeof cmd,
             "timeout 120 %s %s --user-data-dir=%s/profile-dom --enable-logging=stderr --v=0 "
             "--virtual-time-budget=4000 --dump-dom 'file://%s' >%s 2>%s",
             browser, browser_flags, dir, page, dom, log);
    int rc = run_status(cmd);
    char *text = tmpdir_slurp(log);
    *console = text ? count(text, "Uncaught") + count(text, ":CONSOLE(") : -1;
    free(text);
    char *out = tmpdir_slurp(dom);
    char *start = out ? strstr(out, "<pre id=\"ema-test\">") : NULL;
    json_t *j = NULL;
    if (rc == 0 && start) {
        start += strlen("<pre id=\"ema-test\">");
        char *stop = strstr(start, "</pre>");
        if (stop) {
            *stop = '\0';
            unescape_html(start);
            j = json_loads(start, 0, NULL);
        }
    }
    free(out);
    return j;
}

static void screenshot(const char *browser, const char *dir, const char *page, const char *png)
{
    char cmd[4096];
    snprintf(cmd, sizeof cmd,
             "timeout 120 %s %s --user-data-dir=%s/profile-shot --virtual-time-budget=2000 "
             "--screenshot=%s 'file://%s' >/dev/null 2>&1",
             browser, browser_flags, dir, png, page);
    CHECK(run_status(cmd) == 0 && file_size(png) > 20000, "Chromium draws the first screen (%ld "
          "bytes of PNG)", file_size(png));
}

/* Run the command the page generated and look at the modes it gives. */
static void reproduce(const char *out, const char *cmd, double f_drop, double f_pick)
{
    char line[4096];
    CHECK(!strncmp(cmd, "ema identify ", 13), "the command is an ema identify call");
    snprintf(line, sizeof line, "%s %s --quiet >/dev/null 2>&1", th_ema_bin(), cmd + 4);
    CHECK(run_status(line) == 0, "the generated command runs: %s", cmd);
    snprintf(line, sizeof line, "%s/modes.json", out);
    json_t *m = json_load_file(line, 0, NULL);
    int near_drop = 0, near_pick = 0;
    size_t i;
    json_t *md;
    json_array_foreach(json_object_get(m, "modes"), i, md)
    {
        double f = json_number_value(json_object_get(md, "frequency_hz"));
        near_drop += fabs(f - f_drop) <= 0.1 * f_drop;
        near_pick += fabs(f - f_pick) <= 0.1 * f_pick;
    }
    CHECK(m && near_drop == 0, "after it, no mode within 10 %% of the dropped %.2f Hz", f_drop);
    CHECK(m && near_pick == 1, "after it, one mode within 10 %% of the picked %.2f Hz", f_pick);
    json_decref(m);
}

static void browser_checks(const char *browser, const char *dir, const char *out,
                           const char *html)
{
    char page[1024], png[1024];
    snprintf(page, sizeof page, "%s/probe.html", dir);
    CHECK(write_probe_page(html, page) == 0, "probe page written");
    int console = -1;
    json_t *r = run_probe(browser, dir, page, &console);
    CHECK(r != NULL, "Chromium ran the page and the probe reported");
    if (!r)
        return;
    const char *verdict = json_string_value(json_object_get(r, "verdict"));
    double bottom = json_number_value(json_object_get(r, "verdict_bottom")),
           vh = json_number_value(json_object_get(r, "viewport"));
    CHECK(verdict && strlen(verdict) > 40 && bottom > 0 && bottom <= vh,
          "the verdict is on the first screen (bottom at %.0f px of %.0f): %.80s", bottom, vh,
          verdict ? verdict : "(none)");
    CHECK(json_array_size(json_object_get(r, "errors")) == 0 && console == 0,
          "no console errors (%zu from the page, %d in the browser log)",
          json_array_size(json_object_get(r, "errors")), console);
    CHECK(json_is_true(json_object_get(r, "anim_differs")),
          "the mode animation advances: two frames differ (%lld frames drawn)",
          (long long)json_integer_value(json_object_get(r, "frames")));
    const char *tip = json_string_value(json_object_get(r, "tip"));
    CHECK(json_is_true(json_object_get(r, "tip_shown")) && tip && strstr(tip, "order ") &&
              strstr(tip, " Hz") && strstr(tip, "MPC") && strstr(tip, "\xce\xb6"),
          "hovering a pole shows its order, f, zeta, MPC and class: %s", tip ? tip : "(none)");
    const char *cmd = json_string_value(json_object_get(r, "cmd"));
    int di = (int)json_integer_value(json_object_get(r, "drop")),
        pi = (int)json_integer_value(json_object_get(r, "pick"));
    double fd = pole_f(out, di), fp = pole_f(out, pi);
    char want_drop[64], want_pick[64];
    snprintf(want_drop, sizeof want_drop, "--drop %.2f", fd);
    snprintf(want_pick, sizeof want_pick, "--pick %.2f", fp);
    CHECK(cmd && strstr(cmd, want_drop) && strstr(cmd, want_pick) && strstr(cmd, out),
          "two clicks give the command with '%s' and '%s': %s", want_drop, want_pick,
          cmd ? cmd : "(none)");
    const char *title = json_string_value(json_object_get(r, "frf_title"));
    CHECK(json_integer_value(json_object_get(r, "frf_dots")) > 1 && title &&
              strstr(title, "point ") && json_integer_value(json_object_get(r, "frf_paths")) >= 3,
          "clicking a point on the spider shows its FRFs (%s, %lld curves)", title ? title : "-",
          (long long)json_integer_value(json_object_get(r, "frf_paths")));
    double ms = json_number_value(json_object_get(r, "load_ms"));
    /* a loose bound: this machine is shared, the figure for GP-001 on an idle
       machine is in the report note; the bound still catches a page that
       hangs in its setup */
    CHECK(ms > 0 && ms < 10000, "the page is ready %.0f ms after navigation (bound 10 s)", ms);
    snprintf(png, sizeof png, "%s/first-screen.png", dir);
    screenshot(browser, dir, page, png);
    if (cmd && isfinite(fd) && isfinite(fp))
        reproduce(out, cmd, fd, fp);
    json_decref(r);
}

/* A session with legs C and D left out (40 points, a common shortcut) and
 * one point of a name the model does not know; fit.json and
 * diagnosis.json from another session, so the models meet points they
 * cannot place. */
static void subset_session(const char *dir, const char *full_out, uint64_t seed)
{
    char s[1024], o[1024], cmd[8192], path[1200];
    snprintf(s, sizeof s, "%s/s40", dir);
    snprintf(o, sizeof o, "%s/o40", dir);
    snprintf(cmd, sizeof cmd,
             "%s synth --cause none --seed %llu -o %s >/dev/null 2>&1 && cd %s && "
             "awk -F, 'NR == 1 || $1 !~ /^[CD]/' points.csv > p && mv p points.csv && "
             "rm records/C* records/D* && echo 'X1,other,30.00,30.00,0.00' >> points.csv && "
             "for r in 1 2 3; do cp records/A3_$r.flac records/X1_$r.flac; done",
             th_ema_bin(), (unsigned long long)seed, s, s);
    CHECK(run_status(cmd) == 0, "40-point session with an extra point X1 written");
    snprintf(cmd, sizeof cmd, "%s acquire %s -o %s --quiet && %s identify %s --quiet && "
                              "cp %s/fit.json %s/diagnosis.json %s/",
             th_ema_bin(), s, o, th_ema_bin(), o, full_out, full_out, o);
    CHECK(run_status(cmd) == 0, "40-point session acquired and identified");
    /* files of two sessions in one folder are refused; without their ids
       (an older ema's or another tool's files) the report draws them */
    snprintf(cmd, sizeof cmd, "%s report %s --quiet", th_ema_bin(), o);
    CHECK(run_status(cmd) == 1, "ema report refuses another session's fit.json and diagnosis.json");
    snprintf(cmd, sizeof cmd, "sed -i '/\"session_id\"/d' %s/fit.json %s/diagnosis.json", o, o);
    CHECK(run_status(cmd) == 0, "their session ids removed");
    snprintf(cmd, sizeof cmd, "%s report %s --quiet", th_ema_bin(), o);
    CHECK(run_status(cmd) == 0, "ema report succeeds on 40 points plus an unknown one");
    snprintf(path, sizeof path, "%s/report.html", o);
    char *html = tmpdir_slurp(path);
    CHECK(html != NULL, "40-point report.html written");
    if (!html)
        return;
    page_checks(html, "40 points");
    CHECK(!strstr(html, "leg C (lf2)") && !strstr(html, "leg D (lf1)") &&
              strstr(html, "leg A (lr1)") && strstr(html, "other points"),
          "panels only for the groups measured, X1 under 'other points'");
    CHECK(strstr(html, "{\"n\":\"X1\",\"p\":\"other\"") != NULL,
          "X1 is on the interactive skeleton");
    free(html);
}

/* Edit a JSON file in place with f; 0 on success. */
static int edit_json(const char *path, void (*f)(json_t *))
{
    json_t *j = json_load_file(path, 0, NULL);
    if (!j)
        return -1;
    f(j);
    int rc = json_dump_file(j, path, JSON_INDENT(1));
    json_decref(j);
    return rc;
}

/* The parameter fail_calibration puts on its upper bound. */
static char failed_param[64];

/* A failed calibration as docs/outputs-extra.md writes it: the first
 * fitted parameter not on a bound is put on its upper bound, marked so in
 * "parameters" and listed, in parameter order with those already on a
 * bound, in "calibration" (fit.json's reader checks that the two agree). */
static void fail_calibration(json_t *fit)
{
    json_t *pars = json_object_get(fit, "parameters"), *cal = json_object_get(fit, "calibration");
    json_t *old = json_object_get(cal, "parameters_on_bound"), *list = json_array(), *p;
    size_t i, k;
    failed_param[0] = '\0';
    json_array_foreach(pars, i, p)
    {
        const char *name = json_string_value(json_object_get(p, "name"));
        json_t *entry = NULL, *e;
        json_array_foreach(old, k, e)
            if (name && !strcmp(name, json_string_value(json_object_get(e, "name"))))
                entry = json_incref(e);
        if (!entry && !failed_param[0] && json_is_true(json_object_get(p, "fitted")) &&
            !json_object_get(p, "at_bound")) {
            json_t *b = json_object_get(p, "bounds");
            snprintf(failed_param, sizeof failed_param, "%s", name);
            json_object_set(p, "value", json_array_get(b, 1));
            json_object_set_new(p, "at_bound", json_true());
            json_object_set_new(p, "bound", json_string("upper"));
            entry = json_pack("{s:s,s:s,s:O,s:O,s:b,s:b}", "name", name, "bound", "upper",
                              "value", json_array_get(b, 1), "bounds", b, "neutral", 0,
                              "material", 1);
        }
        if (entry)
            json_array_append_new(list, entry);
    }
    json_object_set_new(fit, "calibration",
                        json_pack("{s:s,s:b,s:o,s:b,s:s}", "status", "on-bound", "failed", 1,
                                  "parameters_on_bound", list, "retried_from_other_starts", 1,
                                  "message", "the calibration ended with parameters on physical "
                                  "bounds that the data push against (material): a calibration "
                                  "failure, not a result"));
}

/* Per-candidate probabilities as the decision rule writes them. */
static void add_p_values(json_t *diag)
{
    size_t i;
    json_t *cd;
    json_array_foreach(json_object_get(diag, "candidates"), i, cd)
        json_object_set_new(cd, "p_value", json_real(0.0123 + 0.1 * (double)i));
}

/* An "unexplained" verdict (the baseline beyond the rule's tolerance, no
 * candidate adopted), as the decision rule writes it. */
static void make_unexplained(json_t *diag)
{
    json_object_set_new(diag, "cause", json_string("unexplained"));
    json_t *causes = json_array();
    json_array_append_new(causes, json_string("unexplained"));
    json_object_set_new(diag, "causes", causes);
    /* the search's record of a verdict that adopts nothing: one step */
    json_t *steps = json_object_get(diag, "steps");
    while (json_array_size(steps) > 1)
        json_array_remove(steps, json_array_size(steps) - 1);
    json_object_set_new(json_array_get(steps, 0), "adopted", json_null());
    json_object_set_new(diag, "remaining", json_null());
    json_object_set_new(json_object_get(diag, "decision"), "tau_none", json_real(0.01));
    json_t *ext = json_object_get(diag, "extended");
    const char *name = json_string_value(json_object_get(ext, "name"));
    if (name && strstr(name, " + ")) {
        /* a model of several causes is no candidate's: none left to show */
        json_object_set_new(diag, "extended", json_null());
        json_object_set_new(diag, "gain", json_null());
    } else if (json_is_object(ext)) {
        json_object_set_new(ext, "adopted", json_false());
    }
}

/* A leg off the plate: leg D's contact test past the rule's settings and
 * the verdict resting on it. */
static void make_located(json_t *diag)
{
    make_unexplained(diag);
    json_t *legs = json_object_get(json_object_get(diag, "baseline_failures"), "one_leg_contact");
    for (size_t l = 0; l < json_array_size(legs); l++) {
        json_t *e = json_array_get(legs, l);
        json_object_set_new(e, "misfit_share", json_real(l == 3 || l == 4 ? 0.5 : 0.01));
        json_object_set_new(e, "spring_factor", json_real(l == 3 ? 0.05 : l == 4 ? 3 : 1));
    }
    json_t *loc = json_object();
    json_object_set_new(loc, "kind", json_string("one-leg contact"));
    json_object_set_new(loc, "leg", json_string("D"));
    json_object_set_new(loc, "misfit_share", json_real(0.5));
    json_object_set_new(loc, "spring_factor", json_real(0.05));
    json_object_set_new(diag, "located_residual", loc);
}

static void drop_damping(json_t *modes)
{
    json_object_del(json_array_get(json_object_get(modes, "modes"), 0), "damping_ratio");
}

/* Inputs the stages did not write that way: a failed calibration is shown
 * as a failure on the first screen; a damaged modes.json is refused with
 * the file and key named, and no report.html is left. */
static void doctored_inputs(const char *dir, const char *src)
{
    char o[1024], cmd[8192], path[1200], err[1024];
    snprintf(o, sizeof o, "%s/doctored", dir);
    snprintf(cmd, sizeof cmd, "cp -r %s %s && rm -f %s/report.html", src, o, o);
    CHECK(run_status(cmd) == 0, "copy of the 40-point outputs");
    snprintf(path, sizeof path, "%s/diagnosis.json", o);
    CHECK(edit_json(path, add_p_values) == 0, "diagnosis.json with p-values");
    snprintf(cmd, sizeof cmd, "%s report %s --quiet", th_ema_bin(), o);
    CHECK(run_status(cmd) == 0, "ema report on it");
    snprintf(path, sizeof path, "%s/report.html", o);
    char *html = tmpdir_slurp(path);
    const char *v = html ? strstr(html, "id=\"verdict\">") : NULL;
    const char *end = v ? strstr(v, "</p>") : NULL;
    const char *p = v ? strstr(v, "p&nbsp;=&nbsp;0.") : NULL;
    CHECK(p && end && p < end && strstr(html, "<th>p</th>"),
          "a candidate's p-value is in the verdict and the candidate table");
    free(html);
    snprintf(path, sizeof path, "%s/diagnosis.json", o);
    CHECK(edit_json(path, make_unexplained) == 0, "diagnosis.json with an unexplained verdict");
    snprintf(cmd, sizeof cmd, "%s report %s --quiet", th_ema_bin(), o);
    CHECK(run_status(cmd) == 0, "ema report on it");
    snprintf(path, sizeof path, "%s/report.html", o);
    html = tmpdir_slurp(path);
    v = html ? strstr(html, "id=\"verdict\">") : NULL;
    end = v ? strstr(v, "</p>") : NULL;
    const char *none = v ? strstr(v, "no extension explains enough of the excess held-out "
                                     "error: the best, ") : NULL;
    CHECK(none && end && none < end && !strstr(v, "nothing the candidates explain explains"),
          "an unexplained verdict says no extension explains enough, naming the best candidate");
    free(html);
    snprintf(path, sizeof path, "%s/diagnosis.json", o);
    CHECK(edit_json(path, make_located) == 0, "diagnosis.json with a located residual (leg D)");
    CHECK(run_status(cmd) == 0, "ema report on it");
    snprintf(path, sizeof path, "%s/report.html", o);
    html = tmpdir_slurp(path);
    v = html ? strstr(html, "id=\"verdict\">") : NULL;
    end = v ? strstr(v, "</p>") : NULL;
    const char *leg = v ? strstr(v, "Leg D alone takes 50&nbsp;%") : NULL;
    CHECK(leg && end && leg < end && strstr(v, "lost the plate"),
          "a located residual is on the first screen, naming the leg");
    free(html);
    snprintf(path, sizeof path, "%s/diagnosis.json", o);
    remove(path);
    snprintf(path, sizeof path, "%s/fit.json", o);
    CHECK(edit_json(path, fail_calibration) == 0, "fit.json with a failed calibration");
    snprintf(cmd, sizeof cmd, "%s report %s --quiet", th_ema_bin(), o);
    CHECK(run_status(cmd) == 0, "ema report on it");
    snprintf(path, sizeof path, "%s/report.html", o);
    html = tmpdir_slurp(path);
    char want[256];
    snprintf(want, sizeof want, "class=\"verdict failed\" id=\"verdict\">The calibration "
                                "failed: %s (upper bound)", failed_param);
    v = html && failed_param[0] ? strstr(html, want) : NULL;
    CHECK(v != NULL, "a failed calibration (%s) is the first screen's verdict, shown as a failure",
          failed_param);
    CHECK(html && strstr(html, "<b>Calibration failed:</b>"), "and in the model part");
    free(html);
    remove(path);
    snprintf(path, sizeof path, "%s/modes.json", o);
    CHECK(edit_json(path, drop_damping) == 0, "modes.json without modes[0].damping_ratio");
    snprintf(cmd, sizeof cmd, "%s report %s --quiet", th_ema_bin(), o);
    snprintf(path, sizeof path, "%s/err.txt", dir);
    int rc = tmpdir_run(cmd, path, err, sizeof err);
    snprintf(path, sizeof path, "%s/report.html", o);
    CHECK(rc == 1 && strstr(err, "modes.json") && strstr(err, "damping_ratio") &&
              access(path, F_OK) != 0,
          "a damaged modes.json is refused naming file and key, no report left: %s", err);
}

int main(void)
{
    uint64_t seed = th_seed("test_report", 5);
    char dir[256], session[512], out[512], path[1024], cmd[2048];
    CHECK(tmpdir_make("ema_report", dir, sizeof dir) == 0, "scratch folder");
    snprintf(session, sizeof session, "%s/session", dir);
    snprintf(out, sizeof out, "%s/out", dir);
    CHECK(session_gen_small(session, "R-1", seed) == 0, "session written");
    snprintf(cmd, sizeof cmd, "%s run %s -o %s --quiet >/dev/null", th_ema_bin(), session, out);
    CHECK(run_status(cmd) == 0, "ema run succeeds");
    snprintf(path, sizeof path, "%s/report.html", out);
    char *html = tmpdir_slurp(path);
    CHECK(html != NULL, "report.html written");
    if (!html)
        return th_done();
    page_checks(html, "small session");
    CHECK(strstr(html, "The calibrated baseline model") && strstr(html, "Calibrated model") &&
              strstr(html, "Diagnosis") && strstr(html, "MAC: model vs experiment"),
          "the verdict is built from the diagnosis, the model and diagnosis parts follow");
    CHECK(file_size(path) < 3L << 20, "report.html is under 3 MB (%ld bytes)", file_size(path));
    free(html);

    /* a report is rebuilt from the files alone, with a study when one was run */
    snprintf(cmd, sizeof cmd, "%s study body-mass -o %s/study --model %s/fit.json --quiet "
                              ">/dev/null 2>&1", th_ema_bin(), out, out);
    CHECK(run_status(cmd) == 0, "ema study on the calibrated model");
    snprintf(cmd, sizeof cmd, "%s report %s --quiet", th_ema_bin(), out);
    CHECK(run_status(cmd) == 0, "ema report reruns on the outputs");
    html = tmpdir_slurp(path);
    CHECK(html && strstr(html, "Parametric studies") && strstr(html, "data:image/png;base64,"),
          "the study plot is in the page");

    subset_session(dir, out, seed);
    snprintf(cmd, sizeof cmd, "%s/o40", dir);
    doctored_inputs(dir, cmd);

    const char *browser = chromium();
    const char *ci = getenv("CI");
    if (!browser && ci && !strcmp(ci, "true")) {
        CHECK(0, "browser checks: no Chromium under CI=true (mk/deps.sh --tests installs it)");
    } else if (!browser) {
        TH_SKIP("browser checks: no Chromium on this machine (mk/deps.sh --tests installs it "
                "where the package can be had)");
    } else if (html) {
        browser_checks(browser, dir, out, html);
    }
    free(html);
    CHECK(tmpdir_remove(dir) == 0, "clean up");
    return th_done();
}
