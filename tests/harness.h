/* harness.h - a tiny test harness: one PASS/FAIL/SKIP line per check and a
 * closing "N passed, N failed, N skipped" line.
 *
 * Each test program includes this once, calls th_seed() for its random
 * seed (EMA_TEST_SEED overrides the default, and the seed is printed so a
 * failure can be replayed), uses CHECK / CHECK_CLOSE, and ends with
 * `return th_done();`.  A part that cannot run here (a tool missing, a
 * long run not asked for) calls TH_SKIP with the reason: it is counted as
 * skipped, never as passed, and tests/run.sh fails it under CI=true.
 */
#ifndef EMA_TEST_HARNESS_H
#define EMA_TEST_HARNESS_H

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int th_passed, th_failed, th_skipped;
static const char *th_program = "test";

/* Record one check; fmt names what was checked. */
#define CHECK(cond, ...)                                                                 \
    do {                                                                                 \
        if (cond) {                                                                      \
            th_passed++;                                                                 \
            printf("PASS: ");                                                            \
        } else {                                                                         \
            th_failed++;                                                                 \
            printf("FAIL (%s:%d): ", __FILE__, __LINE__);                                \
        }                                                                                \
        printf(__VA_ARGS__);                                                             \
        printf("\n");                                                                    \
        fflush(stdout);                                                                  \
    } while (0)

/* |observed - expected| <= tol, printing both on failure. */
#define CHECK_CLOSE(observed, expected, tol, ...)                                        \
    do {                                                                                 \
        double th_o_ = (observed), th_e_ = (expected), th_t_ = (tol);                    \
        int th_ok_ = fabs(th_o_ - th_e_) <= th_t_;                                        \
        CHECK(th_ok_, __VA_ARGS__);                                                      \
        if (!th_ok_)                                                                     \
            printf("      expected %.12g, observed %.12g, tolerance %.3g\n", th_e_, th_o_, \
                   th_t_);                                                               \
    } while (0)

/* One part not run, with the reason; counts as one skipped check. */
#define TH_SKIP(...)                                                                     \
    do {                                                                                 \
        th_skipped++;                                                                    \
        printf("SKIP: ");                                                                \
        printf(__VA_ARGS__);                                                             \
        printf(" (skipped)\n");                                                          \
        fflush(stdout);                                                                  \
    } while (0)

/* The seed for this program's random inputs, printed once. */
static inline uint64_t th_seed(const char *program, uint64_t fallback)
{
    th_program = program;
    const char *env = getenv("EMA_TEST_SEED");
    uint64_t seed = env && *env ? strtoull(env, NULL, 0) : fallback;
    printf("# %s: seed %llu (replay with EMA_TEST_SEED=%llu)\n", program,
           (unsigned long long)seed, (unsigned long long)seed);
    return seed;
}

/* The ema program under test: $EMA_BIN (each sanitizer build sets its own),
 * else the normal build's. */
static inline const char *th_ema_bin(void)
{
    const char *b = getenv("EMA_BIN");
    return b && *b ? b : "build/ema";
}

/* Small deterministic generator (splitmix64) so tests need no library RNG. */
static inline uint64_t th_rand_u64(uint64_t *state)
{
    uint64_t z = (*state += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

/* Uniform in [0, 1). */
static inline double th_rand_uniform(uint64_t *state)
{
    return (double)(th_rand_u64(state) >> 11) * (1.0 / 9007199254740992.0);
}

/* Standard normal (Box-Muller). */
static inline double th_rand_normal(uint64_t *state)
{
    double u1 = th_rand_uniform(state), u2 = th_rand_uniform(state);
    if (u1 < 1e-300)
        u1 = 1e-300;
    return sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
}

/* 1 when the long parts of this program are asked for: EMA_LONG=1 (make
 * check-long) runs every long part, EMA_LONG=NAME[,NAME...] those of the
 * named programs only (CI runs the kill test that way). */
static inline int th_long(const char *program)
{
    const char *e = getenv("EMA_LONG");
    if (!e || !*e)
        return 0;
    if (!strcmp(e, "1"))
        return 1;
    size_t n = strlen(program);
    for (const char *p = e; (p = strstr(p, program)) != NULL; p += n)
        if ((p == e || p[-1] == ',') && (p[n] == 0 || p[n] == ','))
            return 1;
    return 0;
}

static inline int th_done(void)
{
    printf("%d passed, %d failed, %d skipped\n", th_passed, th_failed, th_skipped);
    return th_failed ? 1 : 0;
}

#endif
