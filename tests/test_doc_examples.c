/* test_doc_examples.c - every `ema` command line the documents show runs
 * and does what they say.  The lines are read from the files, so a new
 * example is tested without touching this program: the lines of code
 * blocks of README.md and every docs/NAME.md that start with `ema ` or `./ema `, the
 * command column of README.md's table of stages, and the EXAMPLES of
 * docs/ema.1.  Each runs on one small synthetic session (its placeholders
 * and sample paths mapped onto it) and must exit 0 and write the files
 * README.md's table says its command writes; the outputs are removed first,
 * so a file left by an earlier line does not count. */
#include <ctype.h>
#include <glob.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <jansson.h>

#include "fit_stage.h"
#include "harness.h"
#include "lib/session_gen.h"
#include "lib/tmpdir.h"

enum { MAX_EXAMPLES = 64, MAX_LINE = 1024, MAX_FILES = 24 };

typedef struct {
    char line[MAX_LINE]; /* as written, for the messages */
    char where[128];     /* file:line */
} example;

typedef struct {
    char cmd[32];                 /* the sub-command of a README table row */
    char file[MAX_FILES][64];     /* the files its "writes" column names */
    int nfile;
} writes;

static example ex[MAX_EXAMPLES];
static int nex;
static writes table[16];
static int ntable;

static void add_example(const char *text, const char *file, int line)
{
    while (*text == ' ')
        text++;
    if (!strncmp(text, "./", 2))
        text += 2;
    if (strncmp(text, "ema ", 4) || nex == MAX_EXAMPLES)
        return;
    example *e = &ex[nex];
    snprintf(e->line, sizeof e->line, "%s", text);
    char *hash = strstr(e->line, " #");
    if (hash)
        *hash = '\0';
    size_t n = strlen(e->line);
    while (n && isspace((unsigned char)e->line[n - 1]))
        e->line[--n] = '\0';
    snprintf(e->where, sizeof e->where, "%s:%d", file, line);
    for (int k = 0; k < nex; k++)
        if (!strcmp(ex[k].line, e->line))
            return; /* the same line in two documents runs once */
    nex++;
}

/* The backticked names of output files in one table cell. */
static void table_writes(const char *cmd, const char *cell)
{
    writes *w = &table[ntable++];
    snprintf(w->cmd, sizeof w->cmd, "%s", cmd);
    w->nfile = 0;
    for (const char *s = strchr(cell, '`'); s && w->nfile < MAX_FILES; s = strchr(s + 1, '`')) {
        const char *e = strchr(s + 1, '`');
        if (!e)
            break;
        size_t len = (size_t)(e - s - 1);
        const char *dot = memchr(s + 1, '.', len);
        if (dot && len < sizeof w->file[0] && !memchr(s + 1, ' ', len) &&
            !memchr(s + 1, '/', len))
            snprintf(w->file[w->nfile++], sizeof w->file[0], "%.*s", (int)len, s + 1);
        s = e;
    }
}

static void read_markdown(const char *path)
{
    FILE *fp = fopen(path, "r");
    CHECK(fp != NULL, "%s can be read", path);
    if (!fp)
        return;
    char buf[MAX_LINE];
    int line = 0, code = 0;
    while (fgets(buf, sizeof buf, fp)) {
        line++;
        buf[strcspn(buf, "\n")] = '\0';
        const char *s = buf;
        while (*s == ' ')
            s++;
        if (!strncmp(s, "```", 3)) {
            code = !code;
            continue;
        }
        if (code) {
            add_example(s, path, line);
        } else if (!strcmp(path, "README.md") && !strncmp(s, "| `ema ", 7) && ntable < 16) {
            /* | `ema CMD ...` | reads | writes | */
            char cmdline[MAX_LINE], cmd[32];
            const char *end = strchr(s + 3, '`');
            const char *cell = end ? strchr(end, '|') : NULL;
            cell = cell ? strchr(cell + 1, '|') : NULL;
            if (!end || !cell || sscanf(s + 7, "%31s", cmd) != 1)
                continue;
            snprintf(cmdline, sizeof cmdline, "%.*s", (int)(end - s - 3), s + 3);
            add_example(cmdline, path, line);
            table_writes(cmd, cell);
        }
    }
    fclose(fp);
}

static void read_man(const char *path)
{
    FILE *fp = fopen(path, "r");
    CHECK(fp != NULL, "%s can be read", path);
    if (!fp)
        return;
    char buf[MAX_LINE];
    int line = 0, nofill = 0;
    while (fgets(buf, sizeof buf, fp)) {
        line++;
        buf[strcspn(buf, "\n")] = '\0';
        if (!strcmp(buf, ".nf") || !strcmp(buf, ".fi"))
            nofill = !strcmp(buf, ".nf");
        else if (nofill)
            add_example(buf, path, line);
    }
    fclose(fp);
}

/* The scratch places the documents' names stand for: the batch root
 * (season) holds the one session, whose outputs are OUT_ROOT/s1, so
 * `ema batch ROOT_DIR -o OUT_ROOT` finds them there. */
static char scratch[256], season[512], session[600], results[512], out[600];

/* What a placeholder or a sample path of the documents stands for in
 * sub-command cmd (k numbers the example: its own folder); NULL when it is
 * not one (an option's value the line leaves to the reader). */
static const char *mapped(const char *name, const char *cmd, int k)
{
    static char fresh[600];
    if (!strcmp(name, "SESSION_DIR") || !strcmp(name, "SESSION") ||
        !strcmp(name, "sample_data/GP-001"))
        return session;
    if (!strcmp(name, "OUT_DIR") || !strcmp(name, "OUT") || !strcmp(name, "out/GP-001"))
        return out;
    if (!strcmp(name, "ROOT_DIR") || !strncmp(name, "/data/season", 12))
        return season;
    if (!strcmp(name, "OUT_ROOT") || !strncmp(name, "/results/season", 15))
        return results;
    if (!strcmp(name, "FILE") && !strcmp(cmd, "uff"))
        return "frf.uff"; /* joined to out by the caller */
    if (!strcmp(name, "DIR") || !strcmp(name, "FILE")) {
        snprintf(fresh, sizeof fresh, "%s/example%d%s", scratch, k,
                 !strcmp(name, "FILE") ? ".json" : "");
        return fresh;
    }
    static const char *const value[][2] = {{"NAME", "body-mass"}, {"X", "none"}, {"S", "1"},
                                           {"N", "2"}};
    for (size_t i = 0; i < sizeof value / sizeof value[0]; i++)
        if (!strcmp(name, value[i][0]))
            return value[i][1];
    return NULL;
}

/* A word of the documents' own: capitals, digits and underscores. */
static int placeholder(const char *w)
{
    int upper = 0;
    for (; *w; w++) {
        if (!isupper((unsigned char)*w) && !isdigit((unsigned char)*w) && *w != '_')
            return 0;
        upper |= isupper((unsigned char)*w) != 0;
    }
    return upper;
}

/* One word mapped: the whole word, or its part before a '/'. */
static int map_word(const char *w, const char *cmd, int k, char *dst, size_t n)
{
    char head[MAX_LINE];
    snprintf(head, sizeof head, "%s", w);
    const char *m = mapped(head, cmd, k);
    char *slash = strchr(head, '/');
    if (!m && slash && slash != head) {
        *slash = '\0';
        if ((m = mapped(head, cmd, k)) != NULL)
            return snprintf(dst, n, "%s/%s", m, slash + 1) >= (int)n ? -1 : 0;
    }
    if (!m && placeholder(head))
        return -1;
    if (m && !strcmp(m, "frf.uff"))
        return snprintf(dst, n, "%s/frf.uff", out) >= (int)n ? -1 : 0;
    return snprintf(dst, n, "%s", m ? m : w) >= (int)n ? -1 : 0;
}

/* The line as a shell command of the program under test into cmdline; an
 * optional [group] is kept without its brackets when every placeholder in
 * it is one the test can fill, else left out.  The sub-command into cmd.
 * 0 on success. */
static int expand(const example *e, int k, char *cmdline, size_t n, char *cmd, size_t ncmd)
{
    char words[MAX_LINE];
    snprintf(words, sizeof words, "%s", e->line);
    char *save = NULL, *w = strtok_r(words, " ", &save);
    w = strtok_r(NULL, " ", &save); /* after "ema" */
    if (!w)
        return -1;
    snprintf(cmd, ncmd, "%s", w);
    size_t len = (size_t)snprintf(cmdline, n, "%s --quiet %s", th_ema_bin(), cmd);
    char group[MAX_LINE] = "";
    int in_group = 0, group_ok = 1;
    while ((w = strtok_r(NULL, " ", &save)) != NULL) {
        size_t wl = strlen(w);
        while (wl >= 3 && !strcmp(w + wl - 3, "..."))
            w[wl -= 3] = '\0'; /* "FILE..." is one FILE, a lone "..." nothing */
        int opens = w[0] == '[', closes = wl && w[wl - 1] == ']';
        if (opens)
            w++, in_group = 1, group_ok = 1, group[0] = '\0';
        if (closes)
            w[strlen(w) - 1] = '\0';
        char m[MAX_LINE] = "";
        if (*w && map_word(w, cmd, k, m, sizeof m))
            group_ok = 0;
        if (!in_group && !group_ok)
            return -1; /* a placeholder outside brackets that the test cannot fill */
        char *dst = in_group ? group : cmdline;
        size_t *at = in_group ? NULL : &len, glen = strlen(group);
        size_t room = in_group ? sizeof group - glen : n - len;
        int wrote = *m ? snprintf(dst + (in_group ? glen : len), room, " %s", m) : 0;
        if (wrote < 0 || (size_t)wrote >= room)
            return -1;
        if (at)
            *at += (size_t)wrote;
        if (in_group && closes) {
            in_group = 0;
            if (group_ok) {
                if (len + strlen(group) >= n)
                    return -1;
                strcat(cmdline, group), len += strlen(group);
            }
            group_ok = 1;
        }
    }
    return 0; /* a group still open at the end of the line (a synopsis going on) is left out */
}

/* The files the documents say cmd writes, as paths, into file[]. */
static int expected(const char *cmd, const char *cmdline, int k, char file[][700], int max)
{
    int n = 0;
    const char *dir = out;
    char fresh[600];
    if (!strcmp(cmd, "run")) {
        /* every stage's outputs, then run.json; cues' only with --cues */
        for (int t = 0; t < ntable; t++) {
            if (!strcmp(table[t].cmd, "cues") && !strstr(cmdline, "--cues"))
                continue;
            for (int f = 0; f < table[t].nfile && n < max; f++)
                snprintf(file[n++], 700, "%s/%s", out, table[t].file[f]);
        }
        if (n < max)
            snprintf(file[n++], 700, "%s/run.json", out);
        return n;
    }
    if (!strcmp(cmd, "batch")) {
        snprintf(file[n++], 700, "%s/summary.csv", results);
        snprintf(file[n++], 700, "%s/summary.html", results);
        return n;
    }
    snprintf(fresh, sizeof fresh, "%s/example%d", scratch, k);
    if (!strcmp(cmd, "study")) {
        snprintf(file[n++], 700, "%s/body-mass.csv", fresh);
        return n;
    }
    if (!strcmp(cmd, "synth")) {
        snprintf(file[n++], 700, "%s/session.ini", fresh);
        return n;
    }
    if (!strcmp(cmd, "model")) {
        if (strstr(cmdline, " write "))
            snprintf(file[n++], 700, "%s.json", fresh);
        return n;
    }
    for (int t = 0; t < ntable; t++)
        if (!strcmp(table[t].cmd, cmd))
            for (int f = 0; f < table[t].nfile && n < max; f++)
                snprintf(file[n++], 700, "%s/%s", dir, table[t].file[f]);
    return n;
}

static void run_example(const example *e, int k, const char *log)
{
    char cmdline[4 * MAX_LINE], cmd[32];
    if (expand(e, k, cmdline, sizeof cmdline, cmd, sizeof cmd)) {
        CHECK(0, "%s: '%s' can be made a command line", e->where, e->line);
        return;
    }
    static char file[MAX_FILES * 2][700];
    int nf = expected(cmd, cmdline, k, file, MAX_FILES * 2);
    for (int f = 0; f < nf; f++)
        unlink(file[f]);
    char shell[sizeof cmdline + 700];
    snprintf(shell, sizeof shell, "%s >%s 2>&1 </dev/null", cmdline, log);
    int rc = run_status(shell);
    CHECK(rc == 0, "%s: '%s' exits 0 (%d)", e->where, e->line, rc);
    if (rc != 0) {
        char *text = tmpdir_slurp(log);
        printf("#   %s\n#   %s\n", cmdline, text ? text : "");
        free(text);
    }
    int missing = 0;
    struct stat sb;
    for (int f = 0; f < nf; f++)
        if (stat(file[f], &sb) != 0 || sb.st_size == 0) {
            printf("#   missing: %s\n", file[f]);
            missing++;
        }
    CHECK(missing == 0, "%s: '%s' writes the %d file(s) the documents name", e->where,
          e->line, nf);
}

/* Run `ema ARGS` with stdout into out_path and stderr into err_path; the
 * exit status. */
static int ema_run(const char *args, const char *out_path, const char *err_path)
{
    char cmd[4096];
    snprintf(cmd, sizeof cmd, "%s %s >%s 2>%s </dev/null", th_ema_bin(), args, out_path,
             err_path);
    return run_status(cmd);
}

/* 1 when the file at path holds text (want 1) or can be read and does
 * not (want 0); the file is shown when not. */
static int holds_if(const char *path, const char *text, int want)
{
    char *s = tmpdir_slurp(path);
    int yes = s && (strstr(s, text) != NULL) == want;
    if (!yes)
        printf("#   %s: %s\n", path, s ? s : "(cannot read)");
    free(s);
    return yes;
}

static int holds(const char *path, const char *text)
{
    return holds_if(path, text, 1);
}

/* Rows of identify's mode table in the file at path; -1 when unreadable. */
static int table_rows(const char *path)
{
    char *s = tmpdir_slurp(path);
    if (!s)
        return -1;
    int n = 0;
    for (char *line = s; line; line = strchr(line, '\n'), line = line ? line + 1 : NULL) {
        int q;
        n += sscanf(line, " %d", &q) == 1;
    }
    free(s);
    return n;
}

/* What README.md and the help promise of the command line beyond the
 * examples: data on stdout, errors that name the option (exit 2), and
 * messages that say what to run next. */
static void check_promises(void)
{
    char args[2048], o[700], e[700];
    snprintf(o, sizeof o, "%s/stdout.txt", scratch);
    snprintf(e, sizeof e, "%s/stderr.txt", scratch);
    snprintf(args, sizeof args, "--quiet identify %s", out);
    CHECK(ema_run(args, o, e) == 0 && holds(o, "mode  f (Hz)"),
          "identify -q: the mode table is data, on stdout");
    snprintf(args, sizeof args, "identify %s --drop 55 -q", out);
    CHECK(ema_run(args, o, e) == 0 && holds(e, "--drop 55 dropped nothing"),
          "identify --drop 55 away from every mode says it dropped nothing");
    static const char *const bad[][2] = {{"--band 200,20", "--band"},
                                         {"--pick 500", "--pick 500"},
                                         {"--band 20,2000", "beyond the data"}};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        snprintf(args, sizeof args, "identify %s %s", out, bad[i][0]);
        CHECK(ema_run(args, o, e) == 2 && holds(e, bad[i][1]),
              "identify %s: exit 2, the message names it", bad[i][0]);
    }
    snprintf(args, sizeof args, "identify %s", session);
    CHECK(ema_run(args, o, e) == 1 && holds(e, "run 'ema acquire"),
          "identify on a session folder says to run ema acquire first");
    snprintf(args, sizeof args, "run %s/nosuch -o %s/x", scratch, scratch);
    CHECK(ema_run(args, o, e) == 1 && holds(e, "nosuch: no such folder"),
          "run on a folder that is not there says so");
    /* README: on the sample, --drop 137.5 leaves four modes of five */
    char sample[700];
    snprintf(sample, sizeof sample, "%s/gp001", scratch);
    snprintf(args, sizeof args, "--quiet acquire sample_data/GP-001 -o %s", sample);
    int ok = ema_run(args, o, e) == 0;
    snprintf(args, sizeof args, "--quiet identify %s", sample);
    int all = ok && ema_run(args, o, e) == 0 ? table_rows(o) : -1;
    snprintf(args, sizeof args, "--quiet identify %s --drop 137.5", sample);
    int dropped = ok && ema_run(args, o, e) == 0 ? table_rows(o) : -1;
    CHECK(all == 5 && dropped == 4, "the sample: %d modes, %d after --drop 137.5 (README: 5, 4)",
          all, dropped);
    /* -o/--output everywhere, the old --out still accepted */
    for (int k = 0; k < 2; k++) {
        snprintf(args, sizeof args, "--quiet acquire %s %s %s/acq%d", session,
                 k ? "--out" : "--output", scratch, k);
        CHECK(ema_run(args, o, e) == 0, "acquire %s DIR", k ? "--out" : "--output");
    }
    /* a report before fit says what it leaves out */
    snprintf(args, sizeof args, "--quiet report %s/acq0", scratch);
    CHECK(ema_run(args, o, e) == 0 && holds(e, "no fit.json") && holds(e, "'ema fit "),
          "report before fit names the missing fit.json and the command to run");
    snprintf(args, sizeof args, "fit %s/acq1", scratch);
    CHECK(ema_run(args, o, e) == 1 && holds(e, "modes.json") && holds(e, "'ema identify "),
          "fit before identify names modes.json and the command to run");
    /* batch --json: typed numbers under the CSV's names */
    snprintf(args, sizeof args, "--quiet batch %s -o %s --json", season, results);
    CHECK(ema_run(args, o, e) == 0 && holds(o, "\"gain_frf_heldout\": ") &&
              holds(o, "\"modes_hz\": [") && holds_if(o, "\"mass_g\": \"", 0),
          "batch --json: the CSV's column names, numbers as numbers");
    /* a cause named with the baseline on a material bound: the row says so */
    char diag[800];
    snprintf(diag, sizeof diag, "%s/diagnosis.json", out);
    json_t *dj = json_load_file(diag, 0, NULL);
    json_t *cal = json_object_get(json_object_get(dj, "baseline"), "calibration");
    json_t *bound = json_pack("{s:s,s:s,s:f,s:[f,f],s:b,s:b}", "name", "m_body", "bound",
                              "upper", "value", 2e-3, "bounds", 1e-4, 2e-3, "neutral", 0,
                              "material", 1);
    int doctored = dj && cal && bound &&
                   !json_object_set_new(dj, "calibration_failed", json_true()) &&
                   !json_object_set_new(cal, "status", json_string("on-bound")) &&
                   !json_object_set_new(cal, "failed", json_true()) &&
                   !json_object_set_new(cal, "message", json_string(fit_bound_report_message(
                                                            &(fit_bound_report){.failed = 1}))) &&
                   !json_array_append_new(json_object_get(cal, "parameters_on_bound"), bound) &&
                   !json_dump_file(dj, diag, JSON_INDENT(2));
    json_decref(dj);
    snprintf(args, sizeof args, "--quiet batch %s -o %s --summary-only --json", season, results);
    CHECK(doctored && ema_run(args, o, e) == 0 &&
              holds(o, "\"reason\": \"baseline on a material bound: m_body upper\""),
          "batch: a session diagnosed with its baseline on a material bound says so");
    /* --summary-only after a failed session counts it as failed */
    char bad_ini[800];
    snprintf(bad_ini, sizeof bad_ini, "%s/bad/s2", scratch);
    snprintf(args, sizeof args, "mkdir -p %s", bad_ini);
    CHECK(run_status(args) == 0, "a folder for a broken session");
    snprintf(bad_ini + strlen(bad_ini), sizeof bad_ini - strlen(bad_ini), "/session.ini");
    CHECK(tmpdir_write(bad_ini, "[session]\nsample_rate = nonsense\n") == 0,
          "a session.ini that cannot be read");
    snprintf(args, sizeof args, "batch %s/bad -o %s/bad_out", scratch, scratch);
    CHECK(ema_run(args, o, e) == 3, "batch with a broken session: exit 3");
    snprintf(args, sizeof args, "batch %s/bad -o %s/bad_out --summary-only", scratch, scratch);
    CHECK(ema_run(args, o, e) == 3 && holds(e, "1 sessions, 1 failed, 0 not run"),
          "batch --summary-only counts the failed session as failed");
}

int main(void)
{
    uint64_t seed = th_seed("test_doc_examples", 29);
    read_markdown("README.md");
    glob_t docs;
    CHECK(glob("docs/*.md", 0, NULL, &docs) == 0 && docs.gl_pathc >= 10,
          "the documents docs/*.md (%zu)", docs.gl_pathc);
    for (size_t i = 0; i < docs.gl_pathc; i++)
        read_markdown(docs.gl_pathv[i]);
    read_man("docs/ema.1");
    CHECK(ntable >= 6, "README.md's table names what %d stage commands write", ntable);
    CHECK(nex >= 10, "%d distinct example command lines in the documents", nex);

    CHECK(tmpdir_make("ema_docex", scratch, sizeof scratch) == 0, "scratch folder");
    snprintf(season, sizeof season, "%s/season", scratch);
    snprintf(session, sizeof session, "%s/s1", season);
    snprintf(results, sizeof results, "%s/results", scratch);
    snprintf(out, sizeof out, "%s/s1", results);
    char mk[2048], log[600];
    snprintf(mk, sizeof mk, "mkdir -p %s %s", session, out);
    CHECK(run_status(mk) == 0 && session_gen_small(session, "DOC-1", seed) == 0,
          "small session written");
    snprintf(log, sizeof log, "%s/example.log", scratch);

    /* the `ema run` lines first, so every other line finds its inputs */
    for (int pass = 0; pass < 2; pass++)
        for (int k = 0; k < nex; k++)
            if (!strncmp(ex[k].line, "ema run ", 8) == !pass)
                run_example(&ex[k], k, log);
    check_promises();
    CHECK(tmpdir_remove(scratch) == 0, "clean up");
    globfree(&docs);
    return th_done();
}
