/* batch.h - what cmd_batch.c (running the sessions) and batch_summary.c
 * (summary.csv / summary.html / --json) share.  Front end only. */
#ifndef EMA_CLI_BATCH_H
#define EMA_CLI_BATCH_H

#include <stddef.h>
#include <sys/types.h>

#include "atomic_file.h"
#include "ema_error.h"

typedef enum { JOB_PENDING, JOB_RUNNING, JOB_OK, JOB_FAILED, JOB_SKIPPED } job_state;

typedef struct {
    char session[EMA_PATH_MAX]; /* session folder (holds session.ini) */
    char rel[EMA_PATH_MAX];     /* its path relative to ROOT, "." for ROOT itself */
    char out[EMA_PATH_MAX];     /* OUT/<rel> */
    job_state state;
    pid_t pid;
    double started_s, seconds;
    int exit_status;            /* the child's wait() status once it has ended */
    char why[EMA_PATH_MAX + 256]; /* why it could not start, "" otherwise */
} job;

typedef struct {
    job *items; /* items: [n] sorted by rel */
    size_t n, cap;
    const char *root;
    size_t root_len;
} job_list;

/* The last "ema: ..." line of the session's ema.log, or a generic reason. */
void batch_failure_reason(const job *j, char *buf, size_t n);

/* Rewrite OUT/summary.csv and OUT/summary.html (one group commit). */
ema_status batch_write_summary(const job_list *L, const char *out_root, ema_error *err);

/* The summary rows as a JSON array on stdout; nonzero when the write failed. */
int batch_print_json(const job_list *L);

#endif
