/* test_hostile.c - hostile and careless inputs, each built inside the test
 * from a small synthetic session: point names that would be code in a plot
 * script, special files under the names of records and files, paths that
 * leave the session, two runs on one output folder, the files of two
 * sessions in one folder, values no spider has, a memory limit below the
 * stages' need, and batch folder names that would be a script in a page or
 * a formula in a spreadsheet.  Every try must end within a minute with
 * `ema: file:line: message` (or a correct result), and a try that would have
 * run a command must show that it did not: the file the payload would have
 * made does not exist. */
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "atomic_file.h"
#include "ema_lock.h"
#include "ema_memory.h"
#include "harness.h"
#include "identify.h"
#include "lib/tmpdir.h"
#include "plot.h"
#include "synth.h"

static const synth_2dof chain = {1.0e-3, 0.5e-3, 100.0, 150.0, 0.05, 0.03};
static synth_point pts[5];
static char root[256];
static char ema_abs[4096]; /* the program under test, as an absolute path */
static int nsession;

/* A small session (four leg points and one body point, 16 384 frames) in
 * a fresh folder under root; dir gets its path. */
static int make_session(char *dir, size_t n, const char *specimen)
{
    size_t ngp;
    const synth_point *gp = synth_gp001_points(&ngp);
    for (int i = 0; i < 4; i++)
        pts[i] = gp[i];
    pts[4] = gp[50];
    synth_params p = synth_default_params();
    p.points = pts;
    p.npoint = 5;
    p.nframes = 16384;
    p.tf = synth_2dof_tf;
    p.tf_user = (void *)&chain;
    if (specimen)
        p.specimen = specimen;
    snprintf(dir, n, "%s/s%d", root, ++nsession);
    ema_error err;
    return synth_write_session(dir, &p, &err) == EMA_OK ? 0 : -1;
}

/* Run a shell command (built like printf) under a 60 s limit, stdout
 * discarded; stderr into err.  The exit status, 124 when it had to be
 * stopped, -1 when it did not exit. */
static int run(char *err, size_t n, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static int run(char *err, size_t n, const char *fmt, ...)
{
    char cmd[8192], errpath[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(cmd, sizeof cmd, fmt, ap);
    va_end(ap);
    snprintf(errpath, sizeof errpath, "%s/stderr.txt", root);
    /* the command line goes through the environment, so its own quoting
       needs no second level for timeout's shell */
    setenv("TEST_HOSTILE_CMD", cmd, 1);
    int rc = tmpdir_run("timeout -s KILL 60 sh -c \"$TEST_HOSTILE_CMD\"", errpath, err, n);
    return rc == 137 ? 124 : rc;
}

static int has(const char *text, const char *needle) { return strstr(text, needle) != NULL; }

static int exists(const char *path)
{
    struct stat sb;
    return lstat(path, &sb) == 0;
}

/* Replace the first occurrence of from by to in the file; 0 on success. */
static int edit(const char *path, const char *from, const char *to)
{
    char *t = tmpdir_slurp(path);
    char *at = t ? strstr(t, from) : NULL;
    if (!at) {
        free(t);
        return -1;
    }
    size_t n = strlen(t) + strlen(to) + 1;
    char *o = malloc(n);
    snprintf(o, n, "%.*s%s%s", (int)(at - t), t, to, at + strlen(from));
    int rc = tmpdir_write(path, o);
    free(o);
    free(t);
    return rc;
}

static void join(char *out, size_t n, const char *a, const char *b)
{
    if (snprintf(out, n, "%s/%s", a, b) >= (int)n)
        out[0] = '\0';
}

/* ---- point names ---------------------------------------------------------- */

/* points.csv's row of A1 renamed to name: acquire (alone and in `ema
 * run`) refuses naming points.csv and the row's line; the payload's file
 * does not appear. */
static void bad_name(const char *what, const char *name, const char *words, const char *payload_file)
{
    char dir[512], csv[600], out[600], err[4096];
    if (make_session(dir, sizeof dir, NULL)) {
        CHECK(0, "%s: session written", what);
        return;
    }
    join(csv, sizeof csv, dir, "points.csv");
    char row[256];
    snprintf(row, sizeof row, "\n%s,", name);
    CHECK(edit(csv, "\nA1,", row) == 0, "%s: points.csv edited", what);
    join(out, sizeof out, dir, "out");
    int rc = run(err, sizeof err, "cd '%s' && '%s' run '%s' -o '%s' -q", root, ema_abs, dir, out);
    CHECK(rc == 1 && has(err, "points.csv:2:") && has(err, "bad point name") && has(err, words),
          "%s: ema run refuses naming points.csv:2 (%s) (exit %d: %s)", what, words, rc, err);
    if (payload_file)
        CHECK(!exists(payload_file), "%s: the payload did not run (%s absent)", what, payload_file);
    CHECK(tmpdir_count(out) <= 0, "%s: no output written", what);
}

static void name_cases(void)
{
    char pwned[600], name[700];
    join(pwned, sizeof pwned, root, "pwned_csv");
    bad_name("a single quote in a point name", "K'", "character other than", NULL);
    snprintf(name, sizeof name, "K`id>%s`", pwned);
    bad_name("a back-quoted command in a point name", name, "", pwned);
    /* seven characters, so only the characters can refuse it; run from
       root, where its command would write P */
    char p_file[600];
    join(p_file, sizeof p_file, root, "P");
    bad_name("K`id>P` as a point name", "K`id>P`", "character other than", p_file);
    bad_name("an 8-character point name", "ABCDEFGH", "longer than 7", NULL);
    bad_name("a point name starting with '-'", "-A1", "start with a letter", NULL);
    /* 7 characters is the limit everywhere: acquire and the fit take it */
    char dir[512], csv[600], out[600], err[4096];
    if (!make_session(dir, sizeof dir, NULL)) {
        join(csv, sizeof csv, dir, "points.csv");
        join(out, sizeof out, dir, "out");
        edit(csv, "\nK0,", "\nK0_long,");
        int rc = run(err, sizeof err, "'%s' acquire '%s' -o '%s' -q", ema_abs, dir, out);
        CHECK(rc == 0, "a 7-character point name is accepted by acquire (exit %d: %s)", rc, err);
    }
}

/* frf.uff from another tool, its ID line naming the point with a payload:
 * the report refuses naming frf.uff and a line, and nothing ran. */
static void uff_name_case(void)
{
    char dir[512], out[600], frf[700], err[4096], pwned[600], id[700];
    if (make_session(dir, sizeof dir, NULL)) {
        CHECK(0, "uff name: session written");
        return;
    }
    join(out, sizeof out, dir, "out");
    join(frf, sizeof frf, out, "frf.uff");
    join(pwned, sizeof pwned, root, "pwned_uff");
    int rc = run(err, sizeof err, "'%s' acquire '%s' -o '%s' -q", ema_abs, dir, out);
    CHECK(rc == 0, "uff name: acquire (exit %d: %s)", rc, err);
    snprintf(id, sizeof id, "\n`touch %s` ", pwned);
    CHECK(edit(frf, "\nA1 ", id) == 0, "uff name: frf.uff ID line edited");
    rc = run(err, sizeof err, "cd '%s' && '%s' report '%s' -q", root, ema_abs, out);
    CHECK(rc == 1 && has(err, "frf.uff:") && has(err, "bad point name"),
          "a payload in frf.uff's ID line: ema report refuses naming frf.uff and its line (exit %d: %s)",
          rc, err);
    CHECK(!exists(pwned), "a payload in frf.uff's ID line did not run (%s absent)", pwned);
    char html[700];
    join(html, sizeof html, out, "report.html");
    CHECK(!exists(html), "a payload in frf.uff's ID line: no report.html");
}

/* The plot script's quoting alone, for any text: quotes, back quotes and
 * newlines in a title are drawn, never run. */
static void plot_quote_case(void)
{
    if (access("/usr/bin/gnuplot", X_OK) != 0 && !getenv("EMA_GNUPLOT")) {
        TH_SKIP("gnuplot quoting: no gnuplot here");
        return;
    }
    char pwned[600], title[1400];
    join(pwned, sizeof pwned, root, "pwned_plot");
    snprintf(title, sizeof title, "K'`touch %s`'\n`touch %s` @{^x}", pwned, pwned);
    rpt_plot *p = rpt_plot_create(300, 200);
    FILE *s = rpt_plot_script(p);
    fputs("$D << EOD\n1 1\n2 3\nEOD\nset title ", s);
    rpt_plot_quote(s, title);
    fputs(" noenhanced\nplot $D using 1:2 with lines title ", s);
    rpt_plot_quote(s, title);
    fputs(" noenhanced\n", s);
    const char *svg = NULL;
    size_t len = 0;
    ema_error err;
    ema_error_clear(&err);
    ema_status st = rpt_plot_render(p, &svg, &len, &err);
    CHECK(st == EMA_OK && len > 0 && has(svg, "touch"),
          "gnuplot draws a title holding quotes, back quotes and a newline as text (%s)",
          st ? err.message : "ok");
    CHECK(!exists(pwned), "gnuplot ran no back-quoted command (%s absent)", pwned);
    rpt_plot_free(p);
}

/* ---- special files and paths ---------------------------------------------- */

static void special_file_cases(void)
{
    char dir[512], rec[700], out[600], err[4096], csv[600], tmp[700];
    /* a FIFO as a record: the repeat is left out with the reason, no hang */
    if (make_session(dir, sizeof dir, NULL))
        return;
    join(out, sizeof out, dir, "out");
    snprintf(rec, sizeof rec, "%s/records/A1_1.flac", dir);
    unlink(rec);
    CHECK(mkfifo(rec, 0644) == 0, "a FIFO made at records/A1_1.flac");
    int rc = run(err, sizeof err, "'%s' acquire '%s' -o '%s'", ema_abs, dir, out);
    CHECK(rc == 0 && has(err, "A1_1.flac") && has(err, "not a regular file (a FIFO)"),
          "a FIFO as a record: acquire ends, the repeat left out naming it (exit %d: %s)", rc, err);
    rc = run(err, sizeof err, "'%s' acquire '%s' -o '%s' --strict", ema_abs, dir, out);
    CHECK(rc == 1 && has(err, "A1_1.flac"), "a FIFO as a record: --strict refuses it (exit %d: %s)",
          rc, err);
    /* a folder as a record */
    unlink(rec);
    mkdir(rec, 0755);
    rc = run(err, sizeof err, "'%s' acquire '%s' -o '%s'", ema_abs, dir, out);
    CHECK(rc == 0 && has(err, "not a regular file (a folder)"),
          "a folder as a record: left out with the reason (exit %d: %s)", rc, err);
    /* a FIFO as points.csv: fatal, naming it */
    join(csv, sizeof csv, dir, "points.csv");
    snprintf(tmp, sizeof tmp, "%s/points.keep", dir);
    rename(csv, tmp);
    mkfifo(csv, 0644);
    rc = run(err, sizeof err, "'%s' acquire '%s' -o '%s'", ema_abs, dir, out);
    CHECK(rc == 1 && has(err, "points.csv") && has(err, "not a regular file (a FIFO)"),
          "a FIFO as points.csv: refused naming it, no hang (exit %d: %s)", rc, err);
    unlink(csv);
    rename(tmp, csv);
    /* a FIFO as an output another stage reads */
    rc = run(err, sizeof err, "'%s' acquire '%s' -o '%s' -q", ema_abs, dir, out);
    char frf[700];
    join(frf, sizeof frf, out, "frf.uff");
    unlink(frf);
    mkfifo(frf, 0644);
    rc = run(err, sizeof err, "'%s' identify '%s' -q", ema_abs, out);
    CHECK(rc == 1 && has(err, "frf.uff") && has(err, "not a regular file"),
          "a FIFO as frf.uff: identify refuses it, no hang (exit %d: %s)", rc, err);
    rc = run(err, sizeof err, "'%s' report '%s' -q", ema_abs, out);
    CHECK(rc == 1 && has(err, "frf.uff") && has(err, "not a regular file"),
          "a FIFO as frf.uff: report refuses it, no hang (exit %d: %s)", rc, err);
}

/* session.ini's line of key replaced by `key = value`: acquire refuses
 * naming session.ini and that line. */
static void path_case(const char *what, const char *key, const char *value, const char *words)
{
    char dir[512], ini[600], out[600], err[4096], from[64], to[1024];
    if (make_session(dir, sizeof dir, NULL))
        return;
    join(ini, sizeof ini, dir, "session.ini");
    join(out, sizeof out, dir, "out");
    char *t = tmpdir_slurp(ini);
    snprintf(from, sizeof from, "\n%s = ", key);
    char *at = t ? strstr(t, from) : NULL;
    if (t && !at) { /* an optional key the session lacks: added before sample_rate */
        at = strstr(t, "\nsample_rate = ");
        if (at) {
            size_t n2 = strlen(t) + strlen(key) + 8;
            char *o = malloc(n2);
            snprintf(o, n2, "%.*s\n%s = x%s", (int)(at - t), t, key, at);
            free(t);
            t = o;
            at = strstr(t, from);
        }
    }
    long line = 1;
    for (char *q = t; at && q <= at; q++)
        line += *q == '\n';
    char *eol = at ? strchr(at + 1, '\n') : NULL;
    if (!eol) {
        CHECK(0, "%s: session.ini has %s", what, key);
        free(t);
        return;
    }
    snprintf(to, sizeof to, "%.*s\n%s = %s%s", (int)(at - t), t, key, value, eol);
    tmpdir_write(ini, to);
    free(t);
    int rc = run(err, sizeof err, "'%s' acquire '%s' -o '%s'", ema_abs, dir, out);
    char where[64];
    snprintf(where, sizeof where, "session.ini:%ld:", line);
    CHECK(rc == 1 && has(err, where) && has(err, words),
          "%s: refused naming %s and saying '%s' (exit %d: %s)", what, where, words, rc, err);
    CHECK(tmpdir_count(out) <= 0, "%s: no output", what);
}

static void path_cases(void)
{
    path_case("records = ../../outside/...", "records", "../../outside/{point}_{repeat}.flac",
              "leaves the session folder");
    path_case("records through a '..' inside the path", "records",
              "records/../../x/{point}_{repeat}.flac", "leaves the session folder");
    path_case("points = /etc/passwd", "points", "/etc/passwd", "absolute path");
    path_case("points = ../points.csv", "points", "../points.csv", "leaves the session folder");
    path_case("mass_g = 0", "mass_g", "0", "outside");
    path_case("mass_g = 1e300", "mass_g", "1e300", "outside");

    /* links leaving the session */
    char dir[512], out[600], err[4096], rec[700], outside[600], csv[600];
    if (make_session(dir, sizeof dir, NULL))
        return;
    join(out, sizeof out, dir, "out");
    snprintf(outside, sizeof outside, "%s/outside", root);
    mkdir(outside, 0755);
    snprintf(rec, sizeof rec, "%s/records/A1_1.flac", dir);
    char moved[700];
    snprintf(moved, sizeof moved, "%s/A1_1.flac", outside);
    rename(rec, moved);
    CHECK(symlink(moved, rec) == 0, "a record made a link to a file outside the session");
    int rc = run(err, sizeof err, "'%s' acquire '%s' -o '%s'", ema_abs, dir, out);
    CHECK(rc == 0 && has(err, "A1_1.flac") && has(err, "outside the session folder"),
          "a record linked outside the session: left out with the reason (exit %d: %s)", rc, err);
    join(csv, sizeof csv, dir, "points.csv");
    snprintf(moved, sizeof moved, "%s/points.csv", outside);
    rename(csv, moved);
    symlink(moved, csv);
    rc = run(err, sizeof err, "'%s' acquire '%s' -o '%s'", ema_abs, dir, out);
    CHECK(rc == 1 && has(err, "points.csv") && has(err, "outside the session folder"),
          "points.csv linked outside the session: refused naming it (exit %d: %s)", rc, err);
    /* the records folder itself a link leaving the session */
    char recs[700], away[700];
    snprintf(recs, sizeof recs, "%s/records", dir);
    snprintf(away, sizeof away, "%s/records_away", outside);
    rename(recs, away);
    symlink(away, recs);
    unlink(csv);
    rename(moved, csv);
    rc = run(err, sizeof err, "'%s' acquire '%s' -o '%s'", ema_abs, dir, out);
    CHECK(rc == 1 && has(err, "records") && has(err, "leaving the session folder"),
          "the records folder linked outside the session: refused (exit %d: %s)", rc, err);
    unlink(recs);
    rename(away, recs);
    rename(csv, moved);
    /* a link inside the session is fine */
    unlink(csv);
    char inside[700];
    snprintf(inside, sizeof inside, "%s/geometry.csv", dir);
    rename(moved, inside);
    symlink("geometry.csv", csv);
    rc = run(err, sizeof err, "'%s' acquire '%s' -o '%s' -q", ema_abs, dir, out);
    CHECK(rc == 0, "points.csv linked to a file inside the session: accepted (exit %d: %s)", rc, err);
}

static void coordinate_case(void)
{
    char dir[512], csv[600], out[600], err[4096];
    if (make_session(dir, sizeof dir, NULL))
        return;
    join(csv, sizeof csv, dir, "points.csv");
    join(out, sizeof out, dir, "out");
    char *t = tmpdir_slurp(csv);
    /* line 2 is the first point: its x replaced by 1e300 mm */
    char *l2 = t ? strchr(t, '\n') : NULL;
    char *c1 = l2 ? strchr(l2, ',') : NULL;
    char *c2 = c1 ? strchr(c1 + 1, ',') : NULL;
    char *c3 = c2 ? strchr(c2 + 1, ',') : NULL;
    if (!c3) {
        CHECK(0, "coordinates: points.csv has a first row");
        free(t);
        return;
    }
    size_t n = strlen(t) + 16;
    char *o = malloc(n);
    snprintf(o, n, "%.*s1e300%s", (int)(c2 + 1 - t), t, c3);
    tmpdir_write(csv, o);
    free(o);
    free(t);
    int rc = run(err, sizeof err, "'%s' acquire '%s' -o '%s'", ema_abs, dir, out);
    CHECK(rc == 1 && has(err, "points.csv:2:") && has(err, "x_mm") && has(err, "outside"),
          "a coordinate of 1e300 mm: refused naming points.csv:2 and x_mm (exit %d: %s)", rc, err);
}

/* A link planted under the temporary name of an output (the name is
 * predictable: it holds the writer's pid) must not send the output out. */
static void planted_link_case(void)
{
    char dir[600], victim[700], link[800], final[700];
    snprintf(dir, sizeof dir, "%s/planted", root);
    mkdir(dir, 0755);
    snprintf(victim, sizeof victim, "%s/victim.txt", root);
    tmpdir_write(victim, "untouched\n");
    snprintf(final, sizeof final, "%s/out.json", dir);
    snprintf(link, sizeof link, "%s/.out.json.tmp.%ld", dir, (long)getpid());
    CHECK(symlink(victim, link) == 0, "a link planted at the output's temporary name");
    ema_atomic_file af;
    ema_error e;
    ema_error_clear(&e);
    ema_status st = ema_atomic_open(&af, final, &e);
    if (!st) {
        fputs("{\"ok\": 1}\n", af.fp);
        st = ema_atomic_commit(&af, &e);
    }
    char *v = tmpdir_slurp(victim), *f = tmpdir_slurp(final);
    CHECK(st == EMA_OK && v && !strcmp(v, "untouched\n") && f && has(f, "\"ok\""),
          "the output is written in its folder, the link's target untouched (%s)",
          st ? e.message : "ok");
    free(v);
    free(f);
}

/* ---- one run per folder, one session per folder ----------------------------- */

static void lock_cases(void)
{
    char dir[512], out[600], err[4096], lockf[700];
    if (make_session(dir, sizeof dir, NULL))
        return;
    join(out, sizeof out, dir, "out");
    mkdir(out, 0755);
    join(lockf, sizeof lockf, out, ".lock");
    /* the test holds the folder as another ema would */
    ema_out_lock l;
    ema_error e;
    ema_error_clear(&e);
    CHECK(ema_out_lock_take(&l, out, &e) == EMA_OK, "the test takes out/.lock (%s)", e.message);
    char pid[64];
    snprintf(pid, sizeof pid, "process %ld", (long)getpid());
    int rc = run(err, sizeof err, "'%s' acquire '%s' -o '%s'", ema_abs, dir, out);
    CHECK(rc == 1 && has(err, pid) && has(err, out),
          "a second writer: acquire refused naming the folder and the holder's pid (exit %d: %s)",
          rc, err);
    rc = run(err, sizeof err, "'%s' run '%s' -o '%s'", ema_abs, dir, out);
    CHECK(rc == 1 && has(err, pid), "a second writer: ema run refused (exit %d: %s)", rc, err);
    rc = run(err, sizeof err, "'%s' report '%s'", ema_abs, out);
    CHECK(rc == 1 && has(err, pid), "a second writer: ema report refused (exit %d: %s)", rc, err);
    CHECK(tmpdir_count(out) == 1, "a refused writer wrote nothing (only .lock there)");
    ema_out_lock_release(&l);
    CHECK(!exists(lockf), "released, the lock file is gone");
    rc = run(err, sizeof err, "'%s' acquire '%s' -o '%s' -q", ema_abs, dir, out);
    CHECK(rc == 0 && !exists(lockf), "after release acquire runs and leaves no lock file (exit %d: %s)",
          rc, err);

    /* a run removes an earlier run's files before it starts, so a run that
       stops at acquire leaves no later stage's file of another session */
    const char *stale[] = {"diagnosis.json", "fit.json", "report.html", "run.json", "modes.json"};
    for (int i = 0; i < 5; i++) {
        char p[700];
        join(p, sizeof p, out, stale[i]);
        tmpdir_write(p, "{}\n");
    }
    char csv[600];
    join(csv, sizeof csv, dir, "points.csv");
    edit(csv, "\nA1,", "\nA'1,");
    rc = run(err, sizeof err, "'%s' run '%s' -o '%s' -q", ema_abs, dir, out);
    int left = 0;
    for (int i = 0; i < 5; i++) {
        char p[700];
        join(p, sizeof p, out, stale[i]);
        left += exists(p);
    }
    CHECK(rc == 1 && left == 0,
          "a run that fails at acquire has removed the earlier run's later files (%d left, exit %d)",
          left, rc);
}

static void session_cases(void)
{
    ema_error e0;
    ema_error_clear(&e0);
    char a[512], b[512], oa[600], ob[600], err[4096], p1[700], p2[700];
    if (make_session(a, sizeof a, "SPEC-A") || make_session(b, sizeof b, "SPEC-B"))
        return;
    join(oa, sizeof oa, a, "out");
    join(ob, sizeof ob, b, "out");
    int rc = run(err, sizeof err, "'%s' acquire '%s' -o '%s' -q && '%s' identify '%s' -q", ema_abs,
                 a, oa, ema_abs, oa);
    CHECK(rc == 0, "session A: acquire and identify (exit %d: %s)", rc, err);
    rc = run(err, sizeof err, "'%s' acquire '%s' -o '%s' -q && '%s' identify '%s' -q", ema_abs,
             b, ob, ema_abs, ob);
    CHECK(rc == 0, "session B: acquire and identify (exit %d: %s)", rc, err);
    join(p1, sizeof p1, oa, "acquire.json");
    join(p2, sizeof p2, ob, "acquire.json");
    char *ja = tmpdir_slurp(p1), *jb = tmpdir_slurp(p2);
    char *ia = ja ? strstr(ja, "\"session_id\": \"") : NULL, *ib = jb ? strstr(jb, "\"session_id\": \"") : NULL;
    CHECK(ia && ib && strncmp(ia, ib, 32) != 0, "the two sessions' acquire.json carry different ids");
    /* the same folder acquired again gives the same id: reruns stay byte-identical */
    char oa2[700];
    snprintf(oa2, sizeof oa2, "%s2", oa);
    rc = run(err, sizeof err, "'%s' acquire '%s' -o '%s' -q", ema_abs, a, oa2);
    join(p2, sizeof p2, oa2, "acquire.json");
    CHECK(rc == 0 && tmpdir_same_text(p1, p2), "session A acquired twice: the same acquire.json");
    free(ja);
    free(jb);
    /* B's modes in A's folder */
    join(p1, sizeof p1, ob, "modes.json");
    join(p2, sizeof p2, oa, "modes.json");
    char *m = tmpdir_slurp(p1);
    tmpdir_write(p2, m ? m : "");
    free(m);
    rc = run(err, sizeof err, "'%s' fit '%s' -q --starts 1 --max-iter 5", ema_abs, oa);
    CHECK(rc == 1 && has(err, "modes.json") && has(err, "acquire.json") && has(err, "session"),
          "another session's modes.json: ema fit refuses naming both files (exit %d: %s)", rc, err);
    rc = run(err, sizeof err, "'%s' report '%s' -q", ema_abs, oa);
    CHECK(rc == 1 && has(err, "modes.json") && has(err, "acquire.json") && has(err, "session"),
          "another session's modes.json: ema report refuses naming both files (exit %d: %s)", rc, err);
    join(p1, sizeof p1, oa, "fit.json");
    CHECK(!exists(p1), "another session's modes.json: no fit.json written");
    /* a session id that is not one */
    join(p1, sizeof p1, oa, "acquire.json");
    char *t = tmpdir_slurp(p1), *at = t ? strstr(t, "\"session_id\": \"") : NULL;
    if (at) {
        memcpy(at + 15, "ZZ", 2);
        tmpdir_write(p1, t);
    }
    free(t);
    rc = run(err, sizeof err, "'%s' identify '%s' -q", ema_abs, oa);
    CHECK(at && rc == 1 && has(err, "acquire.json") && has(err, "session_id"),
          "a malformed session_id: refused naming acquire.json and the key (exit %d: %s)", rc, err);

    /* a modes.json with no mode (identify's own writer, so the file is
       otherwise valid): the fit refuses instead of fitting nothing */
    join(p1, sizeof p1, ob, "modes.json");
    idf_modes_file *mf = NULL;
    ema_status st = idf_modes_read(p1, &mf, &e0);
    int emptied = 0;
    if (!st) {
        mf->res.nmode = 0;
        emptied = idf_modes_write(p1, mf, &e0) == EMA_OK;
    }
    idf_modes_free(mf);
    rc = run(err, sizeof err, "'%s' fit '%s' -q --starts 1 --max-iter 5", ema_abs, ob);
    join(p2, sizeof p2, ob, "fit.json");
    CHECK(emptied && rc == 1 && has(err, "modes.json") && has(err, "no modes") && !exists(p2),
          "modes.json with no mode: ema fit refuses naming it, no fit.json (exit %d: %s)", rc, err);
}

/* ---- memory ------------------------------------------------------------------ */

static void memory_case(void)
{
    char dir[512], out[600], err[4096];
    if (make_session(dir, sizeof dir, NULL))
        return;
    join(out, sizeof out, dir, "out");
    /* the check itself, in a child whose limit is lowered after it started
       (so this runs in the sanitizer builds too) */
    pid_t pid = fork();
    if (pid == 0) {
        struct rlimit rl = {300u << 20, 300u << 20};
        ema_error e;
        int ok = setrlimit(RLIMIT_AS, &rl) == 0 &&
                 ema_memory_check(429, "identify", "OUT", &e) == EMA_ENOMEM &&
                 has(e.message, "429 MB") && has(e.message, "300 MB") &&
                 ema_memory_check(100, "identify", "OUT", &e) == EMA_OK;
        _exit(ok ? 0 : 1);
    }
    int status = -1;
    waitpid(pid, &status, 0);
    CHECK(pid > 0 && WIFEXITED(status) && WEXITSTATUS(status) == 0,
          "under a 300 MB RLIMIT_AS a 429 MB need is refused naming both figures, 100 MB is not");
    int rc = run(err, sizeof err, "ulimit -v 300000 && '%s' --help", ema_abs);
#if defined(__SANITIZE_ADDRESS__)
    /* an AddressSanitizer build reserves terabytes of shadow memory and
       cannot start under any such limit; the plain build runs the rest */
    if (rc != 0) {
        printf("# ulimit -v: %s cannot start under a 300 MB limit (AddressSanitizer)\n", ema_abs);
        return;
    }
#endif
    CHECK(rc == 0, "ema starts under a 300 MB limit (exit %d: %s)", rc, err);
    /* the child's address space is limited (setrlimit through ulimit -v);
       before, the fit spun inside OpenBLAS for ever */
    rc = run(err, sizeof err, "ulimit -v 300000 && '%s' run '%s' -o '%s' -j 2", ema_abs, dir, out);
    CHECK(rc == 1 && has(err, "needs about") && has(err, "MB") && has(err, "limit"),
          "ulimit -v 300 MB: ema run refused up front with the figures (exit %d: %s)", rc, err);
    CHECK(tmpdir_count(out) <= 0, "ulimit -v 300 MB: no output written");
    rc = run(err, sizeof err, "ulimit -v 300000 && EMA_THREADS=2 '%s' fit '%s' -q", ema_abs, out);
    CHECK(rc == 1 && rc != 124, "ulimit -v 300 MB: ema fit ends at once (exit %d: %s)", rc, err);
}

/* ---- batch summary ------------------------------------------------------------ */

static void batch_case(void)
{
    char broot[600], bout[600], dir[700], err[4096], p[800];
    snprintf(broot, sizeof broot, "%s/batch", root);
    snprintf(bout, sizeof bout, "%s/batch_out", root);
    mkdir(broot, 0755);
    char sdir[512];
    if (make_session(sdir, sizeof sdir, "=HYPERLINK(\"http://x\";\"y\")"))
        return;
    snprintf(dir, sizeof dir, "%s/javascript:alert(1)", broot);
    CHECK(rename(sdir, dir) == 0, "a session folder named javascript:alert(1)");
    /* it fails fast (a bad point name), so its row links its log */
    join(p, sizeof p, dir, "points.csv");
    edit(p, "\nA1,", "\nA'1,");
    int rc = run(err, sizeof err, "'%s' batch '%s' -o '%s' -j 1 -q", ema_abs, broot, bout);
    CHECK(rc == 3, "the batch ends with its one session failed (exit %d: %s)", rc, err);
    join(p, sizeof p, bout, "summary.html");
    char *h = tmpdir_slurp(p);
    CHECK(h && !has(h, "href=\"javascript") && has(h, "href=\"./javascript%3Aalert%281%29/"),
          "summary.html links the folder relative (./) and percent-encoded");
    free(h);
    join(p, sizeof p, bout, "summary.csv");
    char *c = tmpdir_slurp(p);
    CHECK(c && !has(c, ",=HYPERLINK") && has(c, "\"'=HYPERLINK("),
          "summary.csv writes a formula-like specimen as quoted text: %s", c ? c : "(none)");
    free(c);
}

int main(void)
{
    th_seed("test_hostile", 0);
    /* some tries run from the scratch folder, where the payload would write */
    if (!realpath(th_ema_bin(), ema_abs)) {
        CHECK(0, "the program under test %s exists", th_ema_bin());
        return th_done();
    }
    signal(SIGPIPE, SIG_IGN);
    if (tmpdir_make("test_hostile", root, sizeof root)) {
        CHECK(0, "scratch folder");
        return th_done();
    }
    name_cases();
    uff_name_case();
    plot_quote_case();
    special_file_cases();
    path_cases();
    coordinate_case();
    planted_link_case();
    lock_cases();
    session_cases();
    memory_case();
    batch_case();
    tmpdir_remove(root);
    return th_done();
}
