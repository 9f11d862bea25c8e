/* bench_stages.c - wall time and peak memory of each `ema` stage on a session.
 *
 * usage: bench_stages EMA SESSION_DIR [RUNS]
 * Runs each stage as a user would (a child process), RUNS times (default 5),
 * and prints the median wall time, the median CPU time (user + system over
 * all its threads: on a shared machine the wall time measures the
 * neighbours too) and the largest peak resident set size of the child
 * (wait4's ru_maxrss).  Stages run in pipeline order on one
 * scratch output folder, so each reads what the previous one wrote; a stage
 * the front end does not offer yet is skipped with a note.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

enum { MAX_RUNS = 50 };

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Run argv silently; *wall_s, *cpu_s (user + system, every thread) and
 * *peak_mb of the child.  Returns its exit status. */
static int run_child(char *const argv[], double *wall_s, double *cpu_s, double *peak_mb)
{
    fflush(stdout); /* or the child's freopen would print our buffer again */
    double t0 = now_s();
    pid_t pid = fork();
    if (pid < 0)
        return -1;
    if (pid == 0) {
        freopen("/dev/null", "w", stdout);
        freopen("/dev/null", "w", stderr);
        execv(argv[0], argv);
        _exit(127);
    }
    int status = 0;
    struct rusage ru;
    if (wait4(pid, &status, 0, &ru) < 0)
        return -1;
    *wall_s = now_s() - t0;
    *peak_mb = (double)ru.ru_maxrss / 1024.0;
    *cpu_s = (double)ru.ru_utime.tv_sec + 1e-6 * (double)ru.ru_utime.tv_usec +
             (double)ru.ru_stime.tv_sec + 1e-6 * (double)ru.ru_stime.tv_usec;
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv)
{
    if (argc < 3) {
        fprintf(stderr, "usage: bench_stages EMA SESSION_DIR [RUNS]\n");
        return 2;
    }
    char *ema = argv[1], *session = argv[2];
    int runs = argc > 3 ? atoi(argv[3]) : 5;
    if (runs < 1 || runs > MAX_RUNS)
        runs = 5;
    char out[] = "/tmp/ema_bench_XXXXXX";
    if (!mkdtemp(out)) {
        perror("mkdtemp");
        return 1;
    }
    struct {
        const char *name;
        char *argv[8];
    } stages[] = {
        {"acquire", {ema, "acquire", session, "-o", out, "--quiet", NULL}},
        {"identify", {ema, "identify", out, "--quiet", NULL}},
        {"fit", {ema, "fit", out, "--quiet", NULL}},
        {"diagnose", {ema, "diagnose", out, "--quiet", NULL}},
        {"report", {ema, "report", out, "--quiet", NULL}},
        {"run (all stages)", {ema, "run", session, "-o", out, "--quiet", NULL}},
    };
    const char *specimen = strrchr(session, '/') ? strrchr(session, '/') + 1 : session;
    for (size_t s = 0; s < sizeof stages / sizeof stages[0]; s++) {
        double wall[MAX_RUNS], cpu[MAX_RUNS], peak = 0, w, cs, p;
        int rc = 0, r;
        for (r = 0; r < runs; r++) {
            rc = run_child(stages[s].argv, &w, &cs, &p);
            if (rc != 0)
                break;
            wall[r] = w;
            cpu[r] = cs;
            if (p > peak)
                peak = p;
        }
        if (rc != 0) {
            printf("%-18s %s: skipped (exit status %d)\n", stages[s].name, specimen, rc);
            continue;
        }
        qsort(wall, (size_t)runs, sizeof wall[0], cmp_double);
        qsort(cpu, (size_t)runs, sizeof cpu[0], cmp_double);
        printf("%-18s %s: median %.3f s wall, %.3f s cpu, peak %.1f MB (%d runs)\n",
               stages[s].name, specimen, wall[runs / 2], cpu[runs / 2], peak, runs);
    }
    char cmd[256];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", out);
    return system(cmd) == 0 ? 0 : 1;
}
