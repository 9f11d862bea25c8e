/* cmd_batch.c - `ema batch ROOT -o OUT -j N`: every session under ROOT.
 *
 * Each session runs as its own child process (`ema run`), so a crash or a
 * bad session cannot take the others down, and N of them run at once.
 * Resumable: a session whose OUT/<rel>/run.json (written last by `ema run`)
 * is newer than every file of the session is skipped.  summary.csv and
 * summary.html are rewritten atomically after every finished session, so a
 * killed batch loses nothing already finished.
 */
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <ftw.h>
#include <getopt.h>
#include <ini.h>
#include <jansson.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "atomic_file.h"
#include "cli.h"
#include "json_out.h"

enum { MAX_JOBS = 64 };

typedef enum { JOB_PENDING, JOB_RUNNING, JOB_OK, JOB_FAILED, JOB_SKIPPED } job_state;

typedef struct {
    char session[EMA_PATH_MAX]; /* session folder (holds session.ini) */
    char rel[EMA_PATH_MAX];     /* its path relative to ROOT, "." for ROOT itself */
    char out[EMA_PATH_MAX];     /* OUT/<rel> */
    job_state state;
    pid_t pid;
    double started_s, seconds;
} job;

typedef struct {
    job *items;
    size_t n, cap;
    const char *root;
    size_t root_len;
} job_list;

static job_list *walk_list; /* nftw has no user pointer */

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int collect_session(const char *path, const struct stat *sb, int flag, struct FTW *ftw)
{
    (void)sb;
    if (flag != FTW_F || strcmp(path + ftw->base, "session.ini") != 0)
        return 0;
    job_list *L = walk_list;
    if (L->n == L->cap) {
        size_t cap = L->cap ? 2 * L->cap : 16;
        job *items = realloc(L->items, cap * sizeof *items);
        if (!items)
            return -1;
        L->items = items;
        L->cap = cap;
    }
    job *j = &L->items[L->n++];
    memset(j, 0, sizeof *j);
    snprintf(j->session, sizeof j->session, "%.*s", ftw->base > 1 ? ftw->base - 1 : 1, path);
    const char *rel = j->session + L->root_len;
    while (*rel == '/')
        rel++;
    snprintf(j->rel, sizeof j->rel, "%s", *rel ? rel : ".");
    return 0;
}

static int cmp_job(const void *a, const void *b)
{
    return strcmp(((const job *)a)->rel, ((const job *)b)->rel);
}

static time_t newest_mtime;
static int note_mtime(const char *path, const struct stat *sb, int flag, struct FTW *ftw)
{
    (void)path;
    (void)ftw;
    if (flag == FTW_F && sb->st_mtime > newest_mtime)
        newest_mtime = sb->st_mtime;
    return 0;
}

/* Outputs complete (run.json is written last) and newer than every input. */
static int up_to_date(const job *j)
{
    char marker[EMA_PATH_MAX];
    struct stat sb;
    if (ema_path_join(marker, sizeof marker, j->out, "run.json", NULL) || stat(marker, &sb) != 0)
        return 0;
    newest_mtime = 0;
    if (nftw(j->session, note_mtime, 16, FTW_PHYS) != 0)
        return 0;
    return sb.st_mtime >= newest_mtime;
}

/* A session that has a log but no up-to-date run.json ran and failed. */
static int session_ran(const job *j)
{
    char log[EMA_PATH_MAX];
    return !ema_path_join(log, sizeof log, j->out, "ema.log", NULL) && access(log, R_OK) == 0;
}

static pid_t start_job(job *j, const char *self)
{
    ema_error err;
    if (ema_mkdir_p(j->out, &err))
        return -1;
    char log[EMA_PATH_MAX];
    if (ema_path_join(log, sizeof log, j->out, "ema.log", &err))
        return -1;
    pid_t pid = fork();
    if (pid != 0)
        return pid;
    int fd = open(log, O_WRONLY | O_CREAT | O_TRUNC, 0666);
    if (fd >= 0) {
        dup2(fd, STDOUT_FILENO);
        dup2(fd, STDERR_FILENO);
        close(fd);
    }
    char *argv[] = {(char *)self, "run", j->session, "-o", j->out, NULL};
    execv(self, argv);
    fprintf(stderr, "ema: %s: cannot start: %s\n", self, strerror(errno));
    _exit(EMA_EXIT_FAIL);
}

/* ---- summary ---------------------------------------------------------- */

typedef struct {
    char specimen[256], date[64], mass[64];
} session_info;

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

/* Last line of the session's log that carries a reason ("ema: ..."). */
static void failure_reason(const job *j, char *buf, size_t n)
{
    char log[EMA_PATH_MAX], line[1024];
    snprintf(buf, n, "exited with an error");
    if (ema_path_join(log, sizeof log, j->out, "ema.log", NULL))
        return;
    FILE *fp = fopen(log, "r");
    if (!fp)
        return;
    while (fgets(line, sizeof line, fp))
        if (!strncmp(line, "ema: ", 5)) {
            line[strcspn(line, "\r\n")] = '\0';
            snprintf(buf, n, "%s", line + 5);
        }
    fclose(fp);
}

static json_t *load_output(const job *j, const char *name)
{
    char path[EMA_PATH_MAX];
    if (ema_path_join(path, sizeof path, j->out, name, NULL))
        return NULL;
    if (access(path, R_OK) != 0)
        return NULL;
    return ema_json_read(path, NULL);
}

/* CSV field: quoted when it holds a comma, quote or newline. */
static void csv_field(FILE *fp, const char *s, int last)
{
    if (strpbrk(s, ",\"\n")) {
        fputc('"', fp);
        for (; *s; s++) {
            if (*s == '"')
                fputc('"', fp);
            fputc(*s == '\n' ? ' ' : *s, fp);
        }
        fputc('"', fp);
    } else {
        fputs(s, fp);
    }
    fputc(last ? '\n' : ',', fp);
}

static void html_text(FILE *fp, const char *s)
{
    for (; *s; s++) {
        switch (*s) {
        case '<': fputs("&lt;", fp); break;
        case '>': fputs("&gt;", fp); break;
        case '&': fputs("&amp;", fp); break;
        case '"': fputs("&quot;", fp); break;
        default: fputc(*s, fp);
        }
    }
}

typedef struct {
    session_info info;
    char modes[512], cause[64], gain[256], status[32], reason[1100];
} summary_row;

static void gather_row(const job *j, summary_row *row)
{
    memset(row, 0, sizeof *row);
    char ini[EMA_PATH_MAX];
    if (!ema_path_join(ini, sizeof ini, j->session, "session.ini", NULL))
        ini_parse(ini, info_handler, &row->info);
    json_t *modes = load_output(j, "modes.json");
    json_t *list = modes ? json_object_get(modes, "modes") : NULL;
    size_t len = 0, i;
    json_t *m;
    json_array_foreach(list, i, m)
    {
        double f = json_number_value(json_object_get(m, "frequency_hz"));
        len += (size_t)snprintf(row->modes + len, len < sizeof row->modes ? sizeof row->modes - len : 0,
                                "%s%.2f", i ? " " : "", f);
        if (len >= sizeof row->modes)
            break;
    }
    json_decref(modes);
    json_t *diag = load_output(j, "diagnosis.json");
    const char *cause = diag ? json_string_value(json_object_get(diag, "cause")) : NULL;
    snprintf(row->cause, sizeof row->cause, "%s", cause ? cause : "");
    json_t *gain = diag ? json_object_get(diag, "gain") : NULL;
    /* the gain as the share of the baseline's held-out FRF error removed */
    json_t *g = gain ? json_object_get(gain, "frf_error_heldout_reduction") : NULL;
    if (json_is_number(g))
        snprintf(row->gain, sizeof row->gain, "%.3f", json_number_value(g));
    json_decref(diag);
    switch (j->state) {
    case JOB_OK: snprintf(row->status, sizeof row->status, "ok"); break;
    case JOB_SKIPPED: snprintf(row->status, sizeof row->status, "ok (up to date)"); break;
    case JOB_FAILED:
        snprintf(row->status, sizeof row->status, "failed");
        failure_reason(j, row->reason, sizeof row->reason);
        break;
    case JOB_RUNNING: snprintf(row->status, sizeof row->status, "running"); break;
    case JOB_PENDING: snprintf(row->status, sizeof row->status, "not run"); break;
    }
}

static ema_status write_summary(const job_list *L, const char *out_root, ema_error *err)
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
    fputs("<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>ema batch summary</title>\n"
          "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}"
          "td,th{border:1px solid #ccc;padding:4px 8px;text-align:left}"
          ".failed{background:#fdd}</style></head><body>\n<h1>Batch summary</h1>\n"
          "<table><tr><th>session</th><th>specimen</th><th>date</th><th>mass (g)</th>"
          "<th>modes (Hz)</th><th>cause</th><th>gain</th><th>status</th></tr>\n",
          h);
    for (size_t i = 0; i < L->n; i++) {
        const job *j = &L->items[i];
        summary_row r;
        gather_row(j, &r);
        const char *fields[] = {j->rel,  r.info.specimen, r.info.date, r.info.mass, r.modes,
                                r.cause, r.gain,          r.status,    r.reason};
        for (int f = 0; f < 9; f++)
            csv_field(c, fields[f], f == 8);
        fprintf(h, "<tr class=\"%s\"><td><a href=\"", j->state == JOB_FAILED ? "failed" : "");
        html_text(h, j->rel);
        fputs(j->state == JOB_FAILED ? "/ema.log\">" : "/report.html\">", h);
        html_text(h, j->rel);
        fputs("</a></td>", h);
        for (int f = 1; f < 8; f++) {
            fputs("<td>", h);
            html_text(h, fields[f]);
            if (f == 7 && r.reason[0]) {
                fputs(": ", h);
                html_text(h, r.reason);
            }
            fputs("</td>", h);
        }
        fputs("</tr>\n", h);
    }
    fputs("</table>\n</body></html>\n", h);
    return ema_atomic_commit_all(files, 2, err);
}

/* The summary as a JSON array on stdout, for scripts (--json). */
static int print_json_summary(const job_list *L)
{
    ema_json_guard g = {0};
    json_t *rows = json_array();
    for (size_t i = 0; i < L->n; i++) {
        summary_row r;
        gather_row(&L->items[i], &r);
        ema_jappend(&g, rows, "summary row", json_pack("{s:s,s:s,s:s,s:s,s:s,s:s,s:s,s:s,s:s}",
                                              "session", L->items[i].rel, "specimen",
                                              r.info.specimen, "date", r.info.date, "mass_g",
                                              r.info.mass, "modes_hz", r.modes, "cause", r.cause,
                                              "gain", r.gain, "status", r.status, "reason",
                                              r.reason));
    }
    int bad = !rows || g.unbuilt || json_dumpf(rows, stdout, JSON_INDENT(2)) != 0 ||
              fputc('\n', stdout) == EOF;
    json_decref(rows);
    return bad;
}

/* ---- main loop -------------------------------------------------------- */

static void usage(FILE *fp)
{
    fprintf(fp,
            "usage: ema batch ROOT_DIR -o OUT_ROOT [-j N] [--force] [--summary-only] [--json]\n"
            "                 [--quiet]\n\n"
            "Runs `ema run` on every session folder (a folder holding session.ini) under\n"
            "ROOT_DIR, N at a time (default 1), into OUT_ROOT/<path of the session>.\n"
            "Each session's messages go to its ema.log; OUT_ROOT/summary.csv and\n"
            "summary.html list every session with its modes, cause, gain and status.\n"
            "A session whose outputs are complete and newer than its inputs is skipped\n"
            "(--force runs it again).  --summary-only runs nothing and only writes the\n"
            "summary of what is in OUT_ROOT (e.g. after a Slurm array or GNU parallel did\n"
            "the runs; see docs/batch.md).  Exit status 0 when every session succeeded, 3\n"
            "when some failed (or, with --summary-only, have not run), 1 or 2 when the\n"
            "batch itself could not run.  --json prints the summary rows on stdout too.\n");
}

static const char *self_path(void)
{
    static char buf[EMA_PATH_MAX];
    ssize_t n = readlink("/proc/self/exe", buf, sizeof buf - 1);
    if (n <= 0)
        return NULL;
    buf[n] = '\0';
    return buf;
}

int ema_cmd_batch(int argc, char **argv)
{
    static const struct option opts[] = {{"output", required_argument, NULL, 'o'},
                                          {"jobs", required_argument, NULL, 'j'},
                                          {"force", no_argument, NULL, 'f'},
                                          {"summary-only", no_argument, NULL, 's'},
                                          {"json", no_argument, NULL, 'J'},
                                          {"quiet", no_argument, NULL, 'q'},
                                          {"help", no_argument, NULL, 'h'},
                                          {NULL, 0, NULL, 0}};
    const char *out_root = NULL;
    int jobs = 1, force = 0, summary_only = 0, json_out = 0, c;
    optind = 1;
    while ((c = getopt_long(argc, argv, "o:j:fqh", opts, NULL)) != -1) {
        switch (c) {
        case 'o': out_root = optarg; break;
        case 'j': {
            char *end;
            long v = strtol(optarg, &end, 10);
            if (*end || v < 1 || v > MAX_JOBS)
                return cli_usage_error("batch", "-j takes a number from 1 to %d", MAX_JOBS);
            jobs = (int)v;
            break;
        }
        case 'f': force = 1; break;
        case 's': summary_only = 1; break;
        case 'J': json_out = 1; break;
        case 'q': cli_quiet = 1; break;
        case 'h': usage(stdout); return EMA_EXIT_OK;
        default: return cli_usage_error("batch", "unknown option");
        }
    }
    if (optind != argc - 1 || !out_root)
        return cli_usage_error("batch", "needs ROOT_DIR and -o OUT_ROOT");
    const char *root = argv[optind];
    const char *self = self_path();
    ema_error err;
    if (!self)
        return cli_fail(&(ema_error){EMA_EIO, "/proc/self/exe", 0, "cannot find the ema program"});

    job_list L = {.root = root, .root_len = strlen(root)};
    walk_list = &L;
    struct stat sb;
    if (stat(root, &sb) != 0 || !S_ISDIR(sb.st_mode)) {
        ema_error_set(&err, EMA_EIO, root, 0, "not a folder");
        return cli_fail(&err);
    }
    if (nftw(root, collect_session, 16, FTW_PHYS) != 0) {
        ema_error_set(&err, EMA_EIO, root, 0, "cannot list the sessions: %s", strerror(errno));
        free(L.items);
        return cli_fail(&err);
    }
    if (L.n == 0) {
        ema_error_set(&err, EMA_EMISSING, root, 0, "no session folder (with session.ini) found");
        free(L.items);
        return cli_fail(&err);
    }
    qsort(L.items, L.n, sizeof L.items[0], cmp_job);
    if (ema_mkdir_p(out_root, &err)) {
        free(L.items);
        return cli_fail(&err);
    }
    for (size_t i = 0; i < L.n; i++) {
        job *j = &L.items[i];
        if (ema_path_join(j->out, sizeof j->out, out_root, j->rel, &err)) {
            free(L.items);
            return cli_fail(&err);
        }
        if (!force && up_to_date(j))
            j->state = JOB_SKIPPED;
        else if (summary_only)
            j->state = session_ran(j) ? JOB_FAILED : JOB_PENDING;
    }
    if (summary_only) {
        size_t bad = 0;
        for (size_t i = 0; i < L.n; i++)
            bad += L.items[i].state != JOB_SKIPPED;
        ema_status st = write_summary(&L, out_root, &err);
        if (!st && json_out)
            print_json_summary(&L);
        free(L.items);
        if (st)
            return cli_fail(&err);
        cli_note("batch: %zu sessions, %zu not finished; summary in %s/summary.csv", L.n, bad,
                 out_root);
        return bad ? EMA_EXIT_PARTIAL : EMA_EXIT_OK;
    }

    int tty = isatty(STDERR_FILENO);
    size_t next = 0, done = 0, failed = 0, running = 0;
    for (size_t i = 0; i < L.n; i++)
        if (L.items[i].state == JOB_SKIPPED) {
            done++;
            if (!tty)
                cli_note("batch: [%zu/%zu] %s up to date, skipped", done, L.n, L.items[i].rel);
        }
    while (done < L.n) {
        while (running < (size_t)jobs && next < L.n) {
            job *j = &L.items[next++];
            if (j->state != JOB_PENDING)
                continue;
            j->pid = start_job(j, self);
            j->started_s = now_s();
            if (j->pid < 0) {
                j->state = JOB_FAILED;
                done++;
                failed++;
                continue;
            }
            j->state = JOB_RUNNING;
            running++;
        }
        if (!running)
            break;
        int status;
        pid_t pid = wait(&status);
        if (pid < 0) {
            if (errno == EINTR)
                continue;
            break;
        }
        for (size_t i = 0; i < L.n; i++) {
            job *j = &L.items[i];
            if (j->state != JOB_RUNNING || j->pid != pid)
                continue;
            running--;
            done++;
            j->seconds = now_s() - j->started_s;
            int ok = WIFEXITED(status) && WEXITSTATUS(status) == 0;
            j->state = ok ? JOB_OK : JOB_FAILED;
            failed += !ok;
            if (tty && !cli_quiet)
                fprintf(stderr, "\r\033[K");
            if (!ok || !tty) {
                char reason[1100] = "";
                if (!ok)
                    failure_reason(j, reason, sizeof reason);
                cli_note("batch: [%zu/%zu] %s %s (%.1f s)%s%s", done, L.n, j->rel,
                         ok ? "ok" : "FAILED", j->seconds, ok ? "" : ": ", reason);
            }
            if (tty && !cli_quiet)
                fprintf(stderr, "batch: %zu/%zu done, %zu running, %zu failed", done, L.n,
                        running, failed);
            if (write_summary(&L, out_root, &err))
                cli_fail(&err);
        }
    }
    if (tty && !cli_quiet)
        fprintf(stderr, "\n");
    ema_status st = write_summary(&L, out_root, &err);
    if (!st && json_out)
        print_json_summary(&L);
    free(L.items);
    if (st)
        return cli_fail(&err);
    cli_note("batch: %zu sessions, %zu failed; summary in %s/summary.csv and summary.html", L.n,
             failed, out_root);
    return failed ? EMA_EXIT_PARTIAL : EMA_EXIT_OK;
}
