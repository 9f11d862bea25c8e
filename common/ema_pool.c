/* ema_pool.c - independent tasks on a few pthreads.
 *
 * Design: a parallel loop rather than a long-lived pool: each call starts
 * threads - 1 helpers that, like the caller, take the next task index from
 * an atomic counter until none is left, and joins them.  Tasks here are
 * whole model fits (tenths of a second and more), so starting a thread
 * (tens of microseconds) costs nothing measurable, and there is no idle
 * thread to shut down or to inherit across fork() (ema batch forks).
 */
#include "ema_pool.h"

#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <unistd.h>

enum { MAX_THREADS = 1024 };

static atomic_int forced;             /* ema_threads_set, 0 when not set */
static _Thread_local int in_task;     /* 1 inside a task: inner loops run serially */

/* OpenBLAS, when the programs run on it (the Makefile prefers Debian's
 * pthread build), would start threads of its own inside every BLAS call:
 * with this pool's threads on top they oversubscribe the cores, and its
 * split of a reduction varies with its thread count.  So every BLAS call
 * runs on its caller's thread.  (Its serial build cannot be used instead:
 * that one is not safe to call from two threads at once, and the fits
 * came out different from run to run.)  Weak: with another BLAS the
 * symbol is absent and there is nothing to do.  Set in a constructor,
 * after the shared libraries' own initialisers and before any stage runs. */
extern void openblas_set_num_threads(int n) __attribute__((weak));
static void blas_serial(void) __attribute__((constructor));
static void blas_serial(void)
{
    if (openblas_set_num_threads)
        openblas_set_num_threads(1);
}

int ema_threads_env(void)
{
    const char *s = getenv("EMA_THREADS");
    if (!s || !*s)
        return 0;
    char *end;
    long v = strtol(s, &end, 10);
    if (*end || v < 1 || v > MAX_THREADS)
        return -1;
    return (int)v;
}

int ema_threads(void)
{
    int n = atomic_load(&forced);
    if (n > 0)
        return n;
    n = ema_threads_env();
    if (n > 0)
        return n;
    long c = sysconf(_SC_NPROCESSORS_ONLN);
    return c >= 1 ? (c > MAX_THREADS ? MAX_THREADS : (int)c) : 1;
}

int ema_pool_width(void) { return in_task ? 1 : ema_threads(); }

void ema_threads_set(int n)
{
    atomic_store(&forced, n > 0 ? (n > MAX_THREADS ? MAX_THREADS : n) : 0);
}

typedef struct {
    void (*fn)(int, void *);
    void *user;
    int n;
    atomic_int next;
} loop;

static void drain(loop *l)
{
    in_task = 1;
    for (;;) {
        int i = atomic_fetch_add(&l->next, 1);
        if (i >= l->n)
            break;
        l->fn(i, l->user);
    }
    in_task = 0;
}

static void *helper(void *arg)
{
    drain(arg);
    return NULL;
}

void ema_pool_run(int n, void (*fn)(int i, void *user), void *user)
{
    if (n <= 0)
        return;
    int nt = in_task ? 1 : ema_threads();
    if (nt > n)
        nt = n;
    if (nt <= 1) {
        /* also the nested case: keep in_task as it is */
        for (int i = 0; i < n; i++)
            fn(i, user);
        return;
    }
    loop l = {.fn = fn, .user = user, .n = n};
    atomic_init(&l.next, 0);
    pthread_t tid[64];
    if (nt > 65)
        nt = 65;
    int started = 0;
    for (int t = 0; t < nt - 1; t++) {
        if (pthread_create(&tid[started], NULL, helper, &l) != 0)
            break;
        started++;
    }
    drain(&l);
    for (int t = 0; t < started; t++)
        pthread_join(tid[t], NULL);
}
