/* idf_coverage.h - how often the identified modes' 95 % intervals hold the
 * true poles: sessions of one independent-truth animal (tests/truth/, its
 * exact poles from truthgen --poles) recorded with new noise
 * (truthgen --noise-seed), each through `ema acquire` and `ema identify`
 * as a user runs them; each identified mode is paired with the nearest
 * true pole (within 5 %). */
#ifndef EMA_TEST_IDF_COVERAGE_H
#define EMA_TEST_IDF_COVERAGE_H

#include <stdint.h>

enum { COV_MAX_MODES = 16 };

typedef struct {
    int npole;                      /* true poles of the animal under 400 Hz */
    double f_true[COV_MAX_MODES], z_true[COV_MAX_MODES];
    int found[COV_MAX_MODES];       /* sessions in which a mode paired with the pole */
    int hold_f[COV_MAX_MODES], hold_z[COV_MAX_MODES]; /* ... and its interval held it */
    double ratio_f[COV_MAX_MODES], ratio_z[COV_MAX_MODES]; /* sum of |error| / half-width */
    double worst_f[COV_MAX_MODES], worst_z[COV_MAX_MODES]; /* largest |error| / half-width */
    double sum_rel_f[COV_MAX_MODES], sum_rel_z[COV_MAX_MODES]; /* sum of relative errors */
    int sessions, failed;           /* sessions run, and those that did not run through */
    int unpaired;                   /* identified modes with no true pole within 5 % */
    int no_interval;                /* paired modes without an interval (0 half-width) */
    char why[512];                  /* the first failure */
} cov_tally;

/* Run nseed sessions of the animal `--cause none --size 0 --seed animal`
 * with noise seeds seed0, seed0 + 1, ... under the scratch folder tmp. */
void cov_run(const char *truthgen, const char *tmp, unsigned animal, uint64_t seed0, int nseed,
             cov_tally *t);

/* One line per true pole that any session paired: coverage of f and zeta,
 * mean and largest |error| / half-width, mean relative error (the bias). */
void cov_print(const cov_tally *t, unsigned animal);

#endif
