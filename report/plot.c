/* plot.c - run gnuplot on an in-memory script and capture its SVG.
 *
 * The script goes to a temporary file in TMPDIR (or /tmp; gnuplot reads it
 * by name), stdout is captured through a pipe, stderr into a second
 * temporary file so its first error line can be reported.  Nothing is left
 * behind on any path.
 */
#include "plot.h"

#include <errno.h>
#include <fcntl.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "atomic_file.h"

struct rpt_plot {
    char *script;             /* script: [script_len] the text written so far */
    size_t script_len, script_cap;
    int write_errno;          /* why a write to the script failed, 0 when none did */
    FILE *fp;
    char *svg;
    size_t svg_len;
};

const char *rpt_gnuplot_program(void)
{
    const char *env = getenv("EMA_GNUPLOT");
    return env && *env ? env : "gnuplot";
}

/* The script stream's sink.  A memory stream (open_memstream) that cannot
 * grow returns short writes without setting the stream's error flag, so a
 * truncated script would be drawn; this sink remembers the failure. */
static ssize_t script_write(void *cookie, const char *buf, size_t n)
{
    rpt_plot *p = cookie;
    if (p->write_errno)
        return -1;
    if (n > p->script_cap - p->script_len) {
        size_t cap = p->script_cap ? p->script_cap : 65536;
        while (cap - p->script_len < n && cap < SIZE_MAX / 2)
            cap *= 2;
        char *nb = cap - p->script_len >= n ? realloc(p->script, cap) : NULL;
        if (!nb) {
            p->write_errno = errno = ENOMEM;
            return -1;
        }
        p->script = nb, p->script_cap = cap;
    }
    memcpy(p->script + p->script_len, buf, n);
    p->script_len += n;
    return (ssize_t)n;
}

rpt_plot *rpt_plot_create(int width_px, int height_px)
{
    rpt_plot *p = calloc(1, sizeof *p);
    if (!p)
        return NULL;
    cookie_io_functions_t io = {.write = script_write};
    p->fp = fopencookie(p, "w", io);
    if (!p->fp) {
        free(p);
        return NULL;
    }
    fprintf(p->fp,
            "set terminal svg size %d,%d enhanced font 'sans,11' background rgb 'white'\n"
            "set output\n",
            width_px, height_px);
    return p;
}

FILE *rpt_plot_script(rpt_plot *p) { return p->fp; }

void rpt_plot_quote(FILE *s, const char *text)
{
    fputc('\'', s);
    for (const unsigned char *t = (const unsigned char *)text; *t; t++) {
        if (*t == '\'')
            fputs("''", s);
        else
            fputc(*t < ' ' || *t == 0x7f ? '?' : *t, s);
    }
    fputc('\'', s);
}

static ema_status write_all(int fd, const char *buf, size_t n)
{
    while (n) {
        ssize_t w = write(fd, buf, n);
        if (w < 0) {
            if (errno == EINTR)
                continue;
            return EMA_EIO;
        }
        buf += w;
        n -= (size_t)w;
    }
    return EMA_OK;
}

/* gnuplot's complaint from its stderr (at fd): the "line N: what" part and
 * the command it echoes above it, so the message points at the bad line. */
static void first_error_line(int fd, char *out, size_t n)
{
    char buf[4096];
    lseek(fd, 0, SEEK_SET);
    ssize_t got = read(fd, buf, sizeof buf - 1);
    buf[got > 0 ? got : 0] = '\0';
    char *cmd = buf + strspn(buf, " \n");
    char *line = strstr(buf, "line ");
    cmd[strcspn(cmd, "\n")] = '\0';
    if (!line || line < cmd + strlen(cmd)) {
        snprintf(out, n, "%.*s", (int)(n > 1 ? n - 1 : 0), cmd);
        return;
    }
    line[strcspn(line, "\n")] = '\0';
    snprintf(out, n, "%.200s (in: %.200s)", line, cmd);
}

/* The folder for the script and the log: TMPDIR when set, else /tmp. */
static const char *tmp_dir(void)
{
    const char *t = getenv("TMPDIR");
    return t && *t ? t : "/tmp";
}

ema_status rpt_plot_render(rpt_plot *p, const char **svg, size_t *len, ema_error *err)
{
    /* a write that failed while the script was built: the script is
       incomplete and must not be drawn */
    errno = 0;
    if (fflush(p->fp) != 0 || ferror(p->fp) || p->write_errno) {
        int e = p->write_errno ? p->write_errno : errno;
        return ema_error_set(err, e == ENOMEM ? EMA_ENOMEM : EMA_EIO, NULL, 0,
                             "cannot build the plot script: %s",
                             e ? strerror(e) : "a write to it failed");
    }
    char script_path[EMA_PATH_MAX], err_path[EMA_PATH_MAX];
    const char *dir = tmp_dir();
    if (snprintf(script_path, sizeof script_path, "%s/ema_plot_XXXXXX", dir) >=
            (int)sizeof script_path ||
        snprintf(err_path, sizeof err_path, "%s/ema_plot_err_XXXXXX", dir) >= (int)sizeof err_path)
        return ema_error_set(err, EMA_EARG, dir, 0, "temporary folder name too long");
    int sfd = mkstemp(script_path);
    if (sfd < 0)
        return ema_error_set(err, EMA_EIO, dir, 0, "cannot create a plot script: %s",
                             strerror(errno));
    int efd = mkstemp(err_path);
    if (efd < 0) {
        int e = errno;
        close(sfd);
        unlink(script_path);
        return ema_error_set(err, EMA_EIO, dir, 0, "cannot create a plot log: %s", strerror(e));
    }
    unlink(err_path);
    ema_status st = write_all(sfd, p->script, p->script_len);
    close(sfd);
    int out[2] = {-1, -1};
    if (st || pipe(out) != 0) {
        close(efd);
        unlink(script_path);
        return ema_error_set(err, EMA_EIO, script_path, 0, "cannot prepare gnuplot");
    }
    pid_t pid = fork();
    if (pid == 0) {
        dup2(out[1], STDOUT_FILENO);
        dup2(efd, STDERR_FILENO);
        close(out[0]);
        close(out[1]);
        int devnull = open("/dev/null", O_RDONLY);
        if (devnull >= 0)
            dup2(devnull, STDIN_FILENO);
        execlp(rpt_gnuplot_program(), rpt_gnuplot_program(), script_path, (char *)NULL);
        _exit(127);
    }
    close(out[1]);
    free(p->svg);
    p->svg = NULL;
    p->svg_len = 0;
    size_t cap = 0;
    int oom = 0;
    if (pid > 0) {
        for (;;) {
            if (p->svg_len + 65536 + 1 > cap) {
                size_t ncap = cap ? 2 * cap : 262144;
                char *nb = realloc(p->svg, ncap);
                if (!nb) {
                    oom = 1;
                    break;
                }
                p->svg = nb;
                cap = ncap;
            }
            ssize_t got = read(out[0], p->svg + p->svg_len, cap - p->svg_len - 1);
            if (got < 0 && errno == EINTR)
                continue;
            if (got <= 0)
                break;
            p->svg_len += (size_t)got;
        }
    }
    close(out[0]);
    int status = 0;
    if (pid > 0)
        while (waitpid(pid, &status, 0) < 0 && errno == EINTR)
            ;
    unlink(script_path);
    if (pid < 0 || oom) {
        close(efd);
        return ema_error_set(err, pid < 0 ? EMA_EIO : EMA_ENOMEM, NULL, 0,
                             pid < 0 ? "cannot start gnuplot" : "plot too large");
    }
    if (!WIFEXITED(status) || WEXITSTATUS(status) == 127) {
        close(efd);
        return ema_error_set(err, EMA_EIO, rpt_gnuplot_program(), 0,
                             "gnuplot could not run (is it installed?)");
    }
    if (WEXITSTATUS(status) != 0 || p->svg_len == 0 || !strstr(p->svg ? p->svg : "", "</svg>")) {
        char line[512];
        first_error_line(efd, line, sizeof line);
        close(efd);
        if (!line[0])
            snprintf(line, sizeof line, "exit status %d and no SVG, no message",
                     WEXITSTATUS(status));
        return ema_error_set(err, EMA_EDATA, rpt_gnuplot_program(), 0, "gnuplot failed: %s",
                             line);
    }
    close(efd);
    p->svg[p->svg_len] = '\0';
    *svg = p->svg;
    *len = p->svg_len;
    return EMA_OK;
}

void rpt_plot_free(rpt_plot *p)
{
    if (!p)
        return;
    if (p->fp)
        fclose(p->fp);
    free(p->script);
    free(p->svg);
    free(p);
}
