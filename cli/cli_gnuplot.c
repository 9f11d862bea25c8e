/* cli_gnuplot.c - running gnuplot on a script a stage wrote (`ema study`,
 * `ema cues`): the figure appears whole or not at all. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "cli.h"

/* Run gnuplot on script so that it draws png: into a temporary name first,
 * renamed onto png only when gnuplot succeeded, so a failed plot leaves no
 * empty or partial figure.  0 on success. */
int cli_run_gnuplot(const char *script, const char *dir, const char *png)
{
    const char *prog = getenv("EMA_GNUPLOT");
    if (!prog || !*prog)
        prog = "gnuplot";
    char tmp[4200], final[4200], expr[4400];
    snprintf(tmp, sizeof tmp, "%s/.%s.tmp.%ld", dir, png, (long)getpid());
    snprintf(final, sizeof final, "%s/%s", dir, png);
    if (strchr(tmp, '\'') || strchr(tmp, '"'))
        return -1;
    snprintf(expr, sizeof expr, "outfile='%s'", tmp);
    pid_t pid = fork();
    if (pid < 0)
        return -1;
    if (pid == 0) {
        execlp(prog, prog, "-e", expr, script, (char *)NULL);
        _exit(127);
    }
    int status;
    if (waitpid(pid, &status, 0) < 0 || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
        unlink(tmp);
        return -1;
    }
    if (rename(tmp, final) != 0) {
        unlink(tmp);
        return -1;
    }
    return 0;
}

