/* ema_pool.h - running independent tasks on a few threads.
 *
 * ema_pool_run(n, fn, user) calls fn(i, user) once for every i in 0..n-1
 * on up to ema_threads() threads (the caller's among them) and returns when
 * all have finished.  Tasks take indices from a shared counter, so which
 * thread runs a task varies, but each task must read only shared inputs
 * and write only its own outputs (slot i): then the results are the same,
 * bit for bit, whatever the number of threads, and the caller combines
 * them in index order.  Indices are handed out in increasing order, so a
 * task may wait for the results of tasks with lower indices (they are
 * running or done), never for higher ones.  A task that calls
 * ema_pool_run again runs that inner loop on its own thread (no nesting,
 * no oversubscription).
 *
 * The number of threads: ema_threads_set() (the -j option), else
 * EMA_THREADS from the environment, else the machine's online cores.
 */
#ifndef EMA_POOL_H
#define EMA_POOL_H

/* Threads for the next ema_pool_run calls (>= 1). */
int ema_threads(void);

/* How many tasks an ema_pool_run called here would run at once: 1 inside
 * a task, else ema_threads().  For sizing per-thread state. */
int ema_pool_width(void);

/* Fix the number of threads (n >= 1); 0 goes back to EMA_THREADS / cores. */
void ema_threads_set(int n);

/* EMA_THREADS parsed: its value (1..1024), 0 when unset, -1 when set but
 * not a number in that range. */
int ema_threads_env(void);

/* Run fn(i, user) for i = 0..n-1 as described above.  If a thread cannot
 * be started, the remaining tasks run on the threads that did start (at
 * worst all on the caller's), so every task always runs exactly once. */
void ema_pool_run(int n, void (*fn)(int i, void *user), void *user);

#endif
