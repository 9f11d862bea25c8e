/* harness.h - a tiny test harness: one PASS/FAIL line per check and a
 * closing "N passed, N failed" line.
 *
 * Each test program includes this once, calls th_seed() for its random
 * seed (EMA_TEST_SEED overrides the default, and the seed is printed so a
 * failure can be replayed), uses CHECK / CHECK_CLOSE, and ends with
 * `return th_done();`.
 */
#ifndef EMA_TEST_HARNESS_H
#define EMA_TEST_HARNESS_H

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

static int th_passed, th_failed;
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

static inline int th_done(void)
{
    printf("%d passed, %d failed\n", th_passed, th_failed);
    return th_failed ? 1 : 0;
}

#endif
