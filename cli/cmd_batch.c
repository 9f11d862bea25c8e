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
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "atomic_file.h"
#include "batch.h"
#include "cli.h"
#include "cli_progress.h"
#include "ema_pool.h"

enum { MAX_JOBS = 64 };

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

/* Threads of each session: the cores shared among the -j sessions that run
 * at once (at least 1), so that sessions and their fits do not
 * oversubscribe the machine; EMA_THREADS, when set, wins. */
static int session_threads(int jobs)
{
    int cores = ema_threads();
    int t = cores / (jobs > 0 ? jobs : 1);
    return t > 1 ? t : 1;
}

/* Start `ema run` on the session, its stdout and stderr into OUT/<rel>/ema.log
 * (opened here, so a folder or log that cannot be made fails the session
 * with the reason in j->why instead of the child writing to our stderr). */
static pid_t start_job(job *j, const char *self, int threads)
{
    ema_error err;
    char log[EMA_PATH_MAX], buf[2 * EMA_ERROR_TEXT_MAX + 64];
    if (ema_mkdir_p(j->out, &err) || ema_path_join(log, sizeof log, j->out, "ema.log", &err)) {
        snprintf(j->why, sizeof j->why, "%s", ema_error_format(&err, buf, sizeof buf));
        return -1;
    }
    int fd = open(log, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
    if (fd < 0) {
        snprintf(j->why, sizeof j->why, "%s: cannot create: %s", log, strerror(errno));
        return -1;
    }
    pid_t pid = fork();
    if (pid < 0)
        snprintf(j->why, sizeof j->why, "cannot start a process: %s", strerror(errno));
    if (pid != 0) {
        close(fd);
        return pid;
    }
    dup2(fd, STDOUT_FILENO);
    dup2(fd, STDERR_FILENO);
    char nt[16];
    snprintf(nt, sizeof nt, "%d", threads);
    if (ema_threads_env() == 0)
        setenv("EMA_THREADS", nt, 1);
    char *argv[] = {(char *)self, "run", j->session, "-o", j->out, NULL};
    execv(self, argv);
    fprintf(stderr, "ema: %s: cannot start: %s\n", self, strerror(errno));
    _exit(EMA_EXIT_FAIL);
}

/* ---- running ---------------------------------------------------------- */

typedef struct {
    size_t done, failed, running, ran; /* ran: finished in this run (not skipped) */
} batch_counts;

/* How often the terminal line is redrawn while sessions run. */
static const double REDRAW_S = 1.0;
static const long POLL_NS = 200000000L;

/* "batch: 12/40 done, 2 running, 1 failed, 3m05s, ETA 9m40s": the ETA is
 * the wall time per session finished so far in this run (which includes
 * the parallelism) times the sessions left. */
static void draw(cli_progress *p, const batch_counts *n, size_t total, double t0)
{
    char el[32], eta[48] = "";
    double elapsed = now_s() - t0;
    cli_duration(elapsed, el, sizeof el);
    if (n->ran > 0 && n->done < total) {
        char d[32];
        cli_duration(elapsed / (double)n->ran * (double)(total - n->done), d, sizeof d);
        snprintf(eta, sizeof eta, ", ETA %s", d);
    }
    cli_progress_show(p, "batch: %zu/%zu done, %zu running, %zu failed, %s%s", n->done, total,
                      n->running, n->failed, el, eta);
}

/* A session's child has ended with `status`: record it, say so, and
 * rewrite the summary. */
static void finish(job_list *L, job *j, int status, batch_counts *n, cli_progress *p,
                   const char *out_root)
{
    n->running--;
    n->done++;
    n->ran++;
    j->seconds = now_s() - j->started_s;
    j->exit_status = status;
    int ok = WIFEXITED(status) && WEXITSTATUS(status) == 0;
    j->state = ok ? JOB_OK : JOB_FAILED;
    n->failed += !ok;
    cli_progress_clear(p);
    /* on a terminal only the failures get a line of their own */
    if (!ok || !p->on) {
        char reason[1100] = "";
        if (!ok)
            batch_failure_reason(j, reason, sizeof reason);
        cli_note("batch: [%zu/%zu] %s %s (%.1f s)%s%s", n->done, L->n, j->rel,
                 ok ? "ok" : "FAILED", j->seconds, ok ? "" : ": ", reason);
    }
    ema_error err;
    if (batch_write_summary(L, out_root, &err))
        cli_fail(&err);
}

/* Run the pending sessions, `jobs` at a time, each as `ema run` in its own
 * process.  On a terminal the progress line is redrawn every REDRAW_S
 * (the children are polled); elsewhere the loop sleeps in wait(). */
static batch_counts run_jobs(job_list *L, int jobs, const char *self, const char *out_root)
{
    cli_progress p;
    cli_progress_init(&p);
    batch_counts n = {0, 0, 0, 0};
    size_t next = 0;
    double t0 = now_s(), drawn_s = 0;
    for (size_t i = 0; i < L->n; i++)
        if (L->items[i].state == JOB_SKIPPED) {
            n.done++;
            if (!p.on)
                cli_note("batch: [%zu/%zu] %s up to date, skipped", n.done, L->n,
                         L->items[i].rel);
        }
    while (n.done < L->n) {
        while (n.running < (size_t)jobs && next < L->n) {
            job *j = &L->items[next++];
            if (j->state != JOB_PENDING)
                continue;
            j->started_s = now_s();
            j->pid = start_job(j, self, session_threads(jobs));
            if (j->pid < 0) {
                j->state = JOB_FAILED;
                n.done++;
                n.failed++;
                cli_progress_clear(&p);
                cli_note("batch: [%zu/%zu] %s FAILED: %s", n.done, L->n, j->rel, j->why);
                continue;
            }
            j->state = JOB_RUNNING;
            n.running++;
        }
        if (!n.running)
            break;
        if (p.on && now_s() - drawn_s >= REDRAW_S) {
            draw(&p, &n, L->n, t0);
            drawn_s = now_s();
        }
        int status;
        pid_t pid = waitpid(-1, &status, p.on ? WNOHANG : 0);
        if (pid == 0) {
            nanosleep(&(struct timespec){0, POLL_NS}, NULL);
            continue;
        }
        if (pid < 0) {
            if (errno == EINTR)
                continue;
            break;
        }
        for (size_t i = 0; i < L->n; i++) {
            job *j = &L->items[i];
            if (j->state == JOB_RUNNING && j->pid == pid) {
                finish(L, j, status, &n, &p, out_root);
                drawn_s = 0;
            }
        }
    }
    if (p.on) {
        draw(&p, &n, L->n, t0);
        fputc('\n', stderr);
    }
    return n;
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
    int absent = stat(root, &sb) != 0;
    if (absent || !S_ISDIR(sb.st_mode)) {
        ema_error_set(&err, EMA_EIO, root, 0, "%s",
                      !absent ? "not a folder" : errno == ENOENT ? "no such folder"
                                                                 : strerror(errno));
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
    /* with --summary-only, the sessions not up to date are the ones to report:
       those that ran and failed apart from those never run */
    size_t bad = 0, failed = 0;
    if (summary_only)
        for (size_t i = 0; i < L.n; i++)
            bad += L.items[i].state != JOB_SKIPPED, failed += L.items[i].state == JOB_FAILED;
    else
        bad = run_jobs(&L, jobs, self, out_root).failed;
    ema_status st = batch_write_summary(&L, out_root, &err);
    if (!st && json_out)
        batch_print_json(&L);
    free(L.items);
    if (st)
        return cli_fail(&err);
    if (summary_only)
        cli_note("batch: %zu sessions, %zu failed, %zu not run; summary in %s/summary.csv",
                 L.n, failed, bad - failed, out_root);
    else
        cli_note("batch: %zu sessions, %zu failed; summary in %s/summary.csv and summary.html",
                 L.n, bad, out_root);
    return bad ? EMA_EXIT_PARTIAL : EMA_EXIT_OK;
}
