/* test_report_plot.c - report/plot.c, the gnuplot runner: its temporary
 * files go where TMPDIR says (and nowhere when that folder is unusable),
 * nothing is left behind, and a plot script whose stream failed is refused
 * with the stream's own reason instead of being drawn or called "out of
 * memory".  gnuplot is replaced by a small shell script (EMA_GNUPLOT) that
 * records the script path it was given. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "harness.h"
#include "lib/tmpdir.h"
#include "plot.h"

#if defined(__SANITIZE_ADDRESS__)
#define UNDER_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define UNDER_ASAN 1
#endif
#endif

/* The child's part: fill a script until its stream cannot grow, render.
 * Exit 0 when refused as out of memory with the reason, 1 when drawn, 2
 * when it could not set up, 3 on another error. */
static int stream_child(void)
{
    rpt_plot *p = rpt_plot_create(200, 100);
    if (!p)
        return 2;
    FILE *s = rpt_plot_script(p);
    for (long i = 0; i < (1L << 22) && !ferror(s); i++)
        fputs("# a comment line that fills the script buffer .................\n", s);
    ema_error err = {0};
    const char *svg;
    size_t len;
    ema_status st = rpt_plot_render(p, &svg, &len, &err);
    printf("# child: %s\n", st ? err.message : "rendered");
    fflush(stdout);
    rpt_plot_free(p);
    return st == EMA_ENOMEM && strstr(err.message, "plot script") ? 0 : st ? 3 : 1;
}

/* A script stream that ran out of memory while the script was written: the
 * script is incomplete, so it must be refused, never drawn, and the reason
 * said.  The memory is capped in a child: by the address-space limit, or,
 * under AddressSanitizer (whose shadow memory such a limit breaks), by its
 * own largest-allocation option in a re-executed child. */
static void stream_failure(const char *rec)
{
    remove(rec);
    fflush(stdout);
    pid_t pid = fork();
    if (pid == 0) {
#ifdef UNDER_ASAN
        char opts[1024];
        const char *old = getenv("ASAN_OPTIONS");
        snprintf(opts, sizeof opts, "%s%sallocator_may_return_null=1:max_allocation_size_mb=64",
                 old ? old : "", old && *old ? ":" : "");
        setenv("ASAN_OPTIONS", opts, 1);
        execl("/proc/self/exe", "test_report_plot", "--stream-child", (char *)NULL);
        _exit(2);
#else
        long pages = 0;
        FILE *sm = fopen("/proc/self/statm", "r");
        if (!sm || fscanf(sm, "%ld", &pages) != 1)
            _exit(2);
        fclose(sm);
        struct rlimit rl = {.rlim_cur = (rlim_t)pages * 4096 + (64u << 20),
                            .rlim_max = RLIM_INFINITY};
        _exit(setrlimit(RLIMIT_AS, &rl) != 0 ? 2 : stream_child());
#endif
    }
    int status = -1;
    waitpid(pid, &status, 0);
    CHECK(WIFEXITED(status) && WEXITSTATUS(status) == 0 && access(rec, F_OK) != 0,
          "a script stream that ran out of memory is refused with that reason, gnuplot not "
          "run (child exit %d)", WIFEXITED(status) ? WEXITSTATUS(status) : -1);
}

static ema_status render(const char **svg, ema_error *err)
{
    rpt_plot *p = rpt_plot_create(200, 100);
    if (!p)
        return EMA_ENOMEM;
    fputs("plot x\n", rpt_plot_script(p));
    size_t len;
    ema_status st = rpt_plot_render(p, svg, &len, err);
    *svg = st ? NULL : "ok"; /* the document dies with p */
    rpt_plot_free(p);
    return st;
}

int main(int argc, char **argv)
{
    if (argc > 1 && !strcmp(argv[1], "--stream-child"))
        return stream_child();
    th_seed("test_report_plot", 1);
    char dir[256], fake[512], rec[512], tmp[512], text[2048];
    CHECK(tmpdir_make("ema_plot", dir, sizeof dir) == 0, "scratch folder");
    snprintf(fake, sizeof fake, "%s/fake-gnuplot", dir);
    snprintf(rec, sizeof rec, "%s/script-path", dir);
    snprintf(tmp, sizeof tmp, "%s/tmp", dir);
    snprintf(text, sizeof text,
             "#!/bin/sh\necho \"$1\" > '%s'\ntest -s \"$1\" || exit 3\n"
             "echo '<svg xmlns=\"http://www.w3.org/2000/svg\"></svg>'\n", rec);
    CHECK(tmpdir_write(fake, text) == 0 && chmod(fake, 0755) == 0 && mkdir(tmp, 0700) == 0,
          "fake gnuplot and a private TMPDIR");
    setenv("EMA_GNUPLOT", fake, 1);
    setenv("TMPDIR", tmp, 1);

    ema_error err = {0};
    const char *svg = NULL;
    ema_status st = render(&svg, &err);
    char *where = tmpdir_slurp(rec);
    CHECK(st == EMA_OK && svg, "a plot renders through the fake gnuplot (%s)",
          st ? err.message : "ok");
    CHECK(where && !strncmp(where, tmp, strlen(tmp)) && where[strlen(tmp)] == '/',
          "the script was written into TMPDIR (%s)", where ? where : "no record");
    free(where);
    CHECK(tmpdir_count(tmp) == 0, "nothing left in TMPDIR after a plot (%d entries)",
          tmpdir_count(tmp));

    /* an unusable TMPDIR is an error naming it, not a silent fall back */
    char gone[600];
    snprintf(gone, sizeof gone, "%s/does-not-exist", dir);
    setenv("TMPDIR", gone, 1);
    remove(rec);
    st = render(&svg, &err);
    CHECK(st == EMA_EIO && strstr(err.file, "does-not-exist") && access(rec, F_OK) != 0,
          "a missing TMPDIR is refused naming it, gnuplot not run (%s: %s)", err.file,
          err.message);
    setenv("TMPDIR", tmp, 1);

    stream_failure(rec);
    CHECK(tmpdir_count(tmp) == 0, "nothing left in TMPDIR after the failures");
    CHECK(tmpdir_remove(dir) == 0, "clean up");
    return th_done();
}
