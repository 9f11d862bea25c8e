/* test_pool.c - ema_pool: every task runs exactly once whatever the number
 * of threads, nested loops run serially on the task's thread, per-slot
 * results do not depend on the thread count, EMA_THREADS parsing.
 */
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "ema_pool.h"
#include "harness.h"

enum { N = 257 };

typedef struct {
    atomic_int runs[N];
    double out[N];
    pthread_t who[N];
    int nested_same_thread;
} work;

/* a task with real work: a slowly converging series per slot */
static void task(int i, void *user)
{
    work *w = user;
    atomic_fetch_add(&w->runs[i], 1);
    double s = 0;
    for (int k = 1; k < 2000 + 7 * i; k++)
        s += 1.0 / ((double)k * k + i);
    w->out[i] = s;
    w->who[i] = pthread_self();
}

typedef struct {
    work inner[4];
    atomic_int bad;
} nest;

static void outer(int i, void *user)
{
    nest *n = user;
    work *w = &n->inner[i];
    ema_pool_run(N, task, w);
    for (int k = 0; k < N; k++)
        if (!pthread_equal(w->who[k], pthread_self()) || atomic_load(&w->runs[k]) != 1)
            atomic_fetch_add(&n->bad, 1);
}

/* Tasks that wait for the one before them: they finish only if every
 * index is handed out after the lower ones (a wait longer than a few
 * seconds counts as a failure instead of hanging). */
enum { NCHAIN = 64 };
typedef struct {
    int done[NCHAIN];
    int timeouts;
    pthread_mutex_t lock;
    pthread_cond_t cv;
} chain;

static void chained(int i, void *user)
{
    chain *c = user;
    pthread_mutex_lock(&c->lock);
    struct timespec until;
    clock_gettime(CLOCK_REALTIME, &until);
    until.tv_sec += 5;
    while (i > 0 && !c->done[i - 1])
        if (pthread_cond_timedwait(&c->cv, &c->lock, &until) != 0) {
            c->timeouts++;
            break;
        }
    c->done[i] = 1;
    pthread_cond_broadcast(&c->cv);
    pthread_mutex_unlock(&c->lock);
}

int main(void)
{
    th_seed("test_pool", 0);
    static work ref, w;
    ema_threads_set(1);
    CHECK(ema_threads() == 1, "ema_threads_set(1) holds");
    memset(&ref, 0, sizeof ref);
    ema_pool_run(N, task, &ref);
    for (int nt = 1; nt <= 8; nt *= 2) {
        ema_threads_set(nt);
        memset(&w, 0, sizeof w);
        ema_pool_run(N, task, &w);
        int once = 1;
        for (int i = 0; i < N; i++)
            once = once && atomic_load(&w.runs[i]) == 1;
        CHECK(once, "%d threads: every one of %d tasks ran exactly once", nt, N);
        CHECK(!memcmp(w.out, ref.out, sizeof w.out), "%d threads: results bit for bit as with 1",
              nt);
    }
    ema_threads_set(2);
    static nest ns;
    memset(&ns, 0, sizeof ns);
    ema_pool_run(4, outer, &ns);
    CHECK(atomic_load(&ns.bad) == 0, "a pool loop inside a task runs on that task's thread");
    ema_threads_set(3);
    static chain ch;
    memset(&ch, 0, sizeof ch);
    pthread_mutex_init(&ch.lock, NULL);
    pthread_cond_init(&ch.cv, NULL);
    ema_pool_run(NCHAIN, chained, &ch);
    CHECK(ch.timeouts == 0, "3 threads: %d tasks each waiting for the one before all finish (%d "
          "waits timed out)", NCHAIN, ch.timeouts);
    pthread_mutex_destroy(&ch.lock);
    pthread_cond_destroy(&ch.cv);
    ema_threads_set(2);
    ema_pool_run(0, task, &w);
    CHECK(1, "an empty loop returns");
    ema_threads_set(0);
    setenv("EMA_THREADS", "3", 1);
    CHECK(ema_threads_env() == 3 && ema_threads() == 3, "EMA_THREADS=3 is used");
    setenv("EMA_THREADS", "3x", 1);
    CHECK(ema_threads_env() == -1, "EMA_THREADS=3x is refused");
    setenv("EMA_THREADS", "0", 1);
    CHECK(ema_threads_env() == -1, "EMA_THREADS=0 is refused");
    unsetenv("EMA_THREADS");
    CHECK(ema_threads_env() == 0 && ema_threads() >= 1, "unset: the machine's cores (%d)",
          ema_threads());
    ema_threads_set(5);
    setenv("EMA_THREADS", "3", 1);
    CHECK(ema_threads() == 5, "ema_threads_set (-j) wins over EMA_THREADS");
    return th_done();
}
