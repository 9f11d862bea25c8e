/* hidden_run.h - one hidden-effect session (synth/effects.h) written and
 * run through the whole pipeline as a user runs it ($EMA_BIN run DIR -o
 * OUT, a subprocess), and what diagnosis.json says; shared by
 * tests/test_diagnose.c and the check-long sweep tests/long_diagnose_sweep.c. */
#ifndef EMA_TEST_HIDDEN_RUN_H
#define EMA_TEST_HIDDEN_RUN_H

#include <stdint.h>

#include "effects.h"

typedef struct {
    int written;          /* the session was written (else message holds why) */
    int leaks;            /* the cause's name is in a file or file name the pipeline reads */
    int ok;               /* pipeline ran and wrote diagnosis.json */
    char cause[64];
    double gain;          /* held-out FRF error reduction of the extended model */
    double explained;     /* share of the baseline's held-out excess error the adopted
                             extension removes (NAN without one) */
    fx_truth truth;
    char message[512];
} hidden_outcome;

/* Write the session for cause, seed and range scale under tmp, run `ema`
 * (the binary ema) on it, read the verdict, remove both folders. */
hidden_outcome hidden_run(const char *ema, fx_cause cause, uint64_t seed, double scale,
                          const char *tmp);

#endif
