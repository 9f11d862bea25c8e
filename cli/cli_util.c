/* cli_util.c - error and progress printing for the front end. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "cli.h"
#include "ema_lock.h"
#include "ema_memory.h"
#include "ema_pool.h"

int cli_quiet;

/* Address space each stage needed on GP-001 (50 points, 3 repeats, 32 768
 * frames) under ulimit -v, rounded up to 25 MB, plus a tenth for larger
 * sessions: the first thread, and each further one (its stack, glibc's
 * malloc arena and OpenBLAS's buffer). */
static const struct {
    const char *stage;
    double first_mb, per_thread_mb;
} stage_memory[] = {
    {"acquire", 220, 0}, {"identify", 390, 0}, {"fit", 340, 200},
    {"diagnose", 365, 200}, {"report", 440, 0},
};

int cli_memory_check(const char *stage, const char *out_dir)
{
    for (size_t i = 0; i < sizeof stage_memory / sizeof stage_memory[0]; i++) {
        if (strcmp(stage_memory[i].stage, stage))
            continue;
        int t = stage_memory[i].per_thread_mb > 0 ? ema_threads() : 1;
        double need = 1.1 * (stage_memory[i].first_mb + stage_memory[i].per_thread_mb * (t - 1));
        char what[96];
        snprintf(what, sizeof what, "%s with %d thread%s", stage, t, t > 1 ? "s" : "");
        ema_error err;
        ema_error_clear(&err);
        if (ema_memory_check(need, what, out_dir, &err))
            return cli_fail(&err);
    }
    return 0;
}

static ema_out_lock out_lock = {-1, ""};

static void release_out_lock(void) { ema_out_lock_release(&out_lock); }

int cli_lock_out(const char *out_dir, int create)
{
    ema_error err;
    ema_error_clear(&err);
    struct stat sb;
    if (create) {
        if (ema_mkdir_p(out_dir, &err))
            return cli_fail(&err);
    } else if (stat(out_dir, &sb) != 0 || !S_ISDIR(sb.st_mode)) {
        return 0;
    }
    if (out_lock.fd >= 0)
        return 0;
    if (ema_out_lock_take(&out_lock, out_dir, &err))
        return cli_fail(&err);
    atexit(release_out_lock);
    return 0;
}

int cli_fail(const ema_error *err)
{
    char buf[2 * EMA_ERROR_TEXT_MAX + 64];
    fprintf(stderr, "ema: %s\n", ema_error_format(err, buf, sizeof buf));
    return EMA_EXIT_FAIL;
}

int cli_usage_error(const char *cmd, const char *fmt, ...)
{
    va_list ap;
    fprintf(stderr, "ema %s: ", cmd);
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fprintf(stderr, " (see 'ema %s --help')\n", cmd);
    return EMA_EXIT_USAGE;
}

void cli_note(const char *fmt, ...)
{
    if (cli_quiet)
        return;
    va_list ap;
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fputc('\n', stderr);
}

int cli_need_folder(const char *cmd, const char *dir)
{
    struct stat sb;
    if (stat(dir, &sb) != 0) {
        fprintf(stderr, "ema %s: %s: no such folder\n", cmd, dir);
        return EMA_EXIT_FAIL;
    }
    if (!S_ISDIR(sb.st_mode)) {
        fprintf(stderr, "ema %s: %s: not a folder\n", cmd, dir);
        return EMA_EXIT_FAIL;
    }
    return 0;
}

int cli_need_input(const char *cmd, const char *out_dir, const char *file, const char *next)
{
    if (cli_need_folder(cmd, out_dir))
        return EMA_EXIT_FAIL;
    char path[EMA_PATH_MAX], ini[EMA_PATH_MAX];
    ema_error err;
    struct stat sb;
    if (ema_path_join(path, sizeof path, out_dir, file, &err) ||
        ema_path_join(ini, sizeof ini, out_dir, "session.ini", &err))
        return cli_fail(&err);
    if (stat(path, &sb) == 0)
        return 0;
    if (stat(ini, &sb) == 0)
        fprintf(stderr, "ema %s: %s is a session folder, not an output folder: run "
                        "'ema acquire %s -o OUT' first, then 'ema %s OUT'\n",
                cmd, out_dir, out_dir, cmd);
    else
        fprintf(stderr, "ema %s: %s: no such file; run '%s %s' first\n", cmd, path, next,
                out_dir);
    return EMA_EXIT_FAIL;
}

int cli_check_picks(const char *cmd, const idf_params *p)
{
    for (int i = 0; i < p->npick; i++)
        if (!(p->pick_hz[i] >= p->f_lo_hz && p->pick_hz[i] <= p->f_hi_hz))
            return cli_usage_error(cmd, "--pick %g is outside the band %g-%g Hz (--band of "
                                   "ema identify widens it)", p->pick_hz[i], p->f_lo_hz,
                                   p->f_hi_hz);
    return 0;
}

int cli_parse_doubles(const char *text, double *out, int max)
{
    int n = 0;
    const char *s = text;
    while (*s) {
        char *end;
        double v = strtod(s, &end);
        if (end == s || n == max || !isfinite(v))
            return -1;
        out[n++] = v;
        s = end;
        if (*s == ',')
            s++;
        else if (*s)
            return -1;
    }
    return n;
}

int cli_print_table(cli_table_fn table, const char *out_dir)
{
    ema_error err;
    char *text = NULL;
    if (table(out_dir, &text, &err) != EMA_OK)
        return cli_fail(&err);
    int bad = fputs(text, stdout) == EOF;
    free(text);
    if (bad) {
        ema_error_set(&err, EMA_EIO, "stdout", 0, "cannot write");
        return cli_fail(&err);
    }
    return EMA_EXIT_OK;
}

int cli_threads_option(const char *cmd, const char *arg)
{
    char *end;
    long n = strtol(arg, &end, 10);
    if (end == arg || *end || n < 1 || n > 1024)
        return cli_usage_error(cmd, "-j '%s' is not a thread count 1..1024", arg);
    ema_threads_set((int)n);
    return 0;
}

int cli_count_option(const char *cmd, const char *name, const char *arg, long lo, long hi,
                     int *out)
{
    char *end;
    long n = strtol(arg, &end, 10);
    if (end == arg || *end || n < lo || n > hi)
        return cli_usage_error(cmd, "--%s '%s' is not a count %ld..%ld", name, arg, lo, hi);
    *out = (int)n;
    return 0;
}

void cli_progress_note(const char *line, void *user)
{
    (void)user;
    cli_note("%s", line);
}

int cli_fit_option(const char *cmd, int c, const char *arg, cli_fit_opts *o)
{
    switch (c) {
    case 's':
        o->session = arg;
        return 0;
    /* smaller problems than the defaults: quick looks, and the
       allocation-failure runs */
    case 'l':
        return cli_count_option(cmd, "max-lines", arg, 8, 100000, &o->max_lines);
    case 'i':
        return cli_count_option(cmd, "max-iter", arg, 1, 100000, &o->max_iter);
    case 'j':
        return cli_threads_option(cmd, arg);
    case 'q':
        cli_quiet = 1;
        return 0;
    default:
        return -1;
    }
}

mdl_model *cli_model_or_default(const char *file, ema_error *err)
{
    if (file)
        return mdl_read_file(file, err);
    mdl_spider_params p;
    mdl_spider_options o;
    mdl_spider_default_params(&p);
    mdl_spider_default_options(&o);
    mdl_model *m = NULL;
    mdl_spider_create(&p, &o, &m, err);
    return m;
}
