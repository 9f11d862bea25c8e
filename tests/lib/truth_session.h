/* truth_session.h - independent-truth sessions for tests: write one with
 * the test-only generator (build/tests/truthgen, tests/truth/), run the
 * pipeline on it as a user does, and read what diagnosis.json says. */
#ifndef EMA_TEST_TRUTH_SESSION_H
#define EMA_TEST_TRUTH_SESSION_H

#include <stddef.h>

/* The generator beside this test program (argv0's folder)/truthgen, or
 * $EMA_TRUTHGEN. */
const char *truth_gen_bin(const char *argv0);

/* Run `truthgen ARGS -o dir [--truth truth_csv]`; its description of what
 * was built goes into describe (size n).  0 on success. */
int truth_gen(const char *gen, const char *args, const char *dir, const char *truth_csv,
              char *describe, size_t n);

typedef struct {
    int ok;              /* the pipeline ran and diagnosis.json was read */
    char cause[64];      /* diagnosis.json cause */
    double gain;         /* gain.frf_error_heldout_reduction (0 when none) */
    double base_ratio;   /* baseline held-out FRF error over the noise floor */
    double best_ratio;   /* best candidate's held-out error over the noise floor */
    char best[64];       /* and its name */
    double best_z, best_explained;
    char located;        /* located_residual's leg ('A'..'H'), 0 when null */
    char causes[160];    /* diagnosis.json causes, in order, joined by "," */
    int ncauses;
    double remaining_ratio; /* remaining's held-out error over the noise (0 when null) */
    int story_ok;        /* the CLI's table and report.html tell diagnosis.json's verdict
                            (report_story_check) */
    char story_why[320]; /* the first disagreement when not */
    double seconds;      /* wall time of ema run */
} truth_outcome;

/* `$EMA_BIN --quiet run session -o out`, then diagnosis.json. */
truth_outcome truth_run_pipeline(const char *session, const char *out);

/* One case: generate the session (truthgen ARGS) under tmp/label, run the
 * pipeline, fill the outcome and the generator's description.  leak is set
 * when the cause's name shows in session.ini, points.csv or a record name
 * (the pipeline must see only what a lab writes).  The session and its
 * outputs are removed afterwards unless EMA_TRUTH_KEEP is set. */
int truth_case(const char *gen, const char *tmp, const char *label, const char *args,
               const char *cause, truth_outcome *out, char *describe, size_t n, int *leak);

/* 1 when the outcome's causes are exactly want (and want2 when not NULL),
 * in any order. */
int truth_causes_are(const truth_outcome *r, const char *want, const char *want2);

/* Run work(job, jobs, user) in `jobs` child processes (at most 16), job
 * 0..jobs-1, and wait for them all: each child takes every jobs-th case,
 * so a sweep keeps that many sessions going at once. */
void truth_fork_workers(int jobs, void (*work)(int job, int jobs, void *user), void *user);

/* 1 when word is one of the pipeline's five causes. */
int truth_listed_cause(const char *word);

#endif
