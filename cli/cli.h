/* cli.h - what the ema sub-commands share: the command table entry type,
 * error printing and exit codes.  Only the front end prints. */
#ifndef EMA_CLI_H
#define EMA_CLI_H

#include "ema_error.h"
#include "cues_stage.h"
#include "identify.h"
#include "model.h"

#define EMA_VERSION "0.1.0"

/* Exit codes, documented in ema --help and the README. */
enum {
    EMA_EXIT_OK = 0,      /* every output written */
    EMA_EXIT_FAIL = 1,    /* a stage failed on its input; reason on stderr */
    EMA_EXIT_USAGE = 2,   /* bad command line */
    EMA_EXIT_PARTIAL = 3  /* batch: finished, but at least one session failed */
};

/* Set by --quiet: progress and notes are not printed, errors still are. */
extern int cli_quiet;

/* Print "ema: file:line: message" on stderr; returns EMA_EXIT_FAIL. */
int cli_fail(const ema_error *err);

/* Print "ema CMD: message" on stderr; returns EMA_EXIT_USAGE. */
int cli_usage_error(const char *cmd, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* Progress / notes on stderr unless --quiet. */
void cli_note(const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 1, 2)))
#endif
    ;

/* 0 when out_dir/file, an input of command cmd, is there; else prints on
 * stderr what is missing and what to run first (the command line next,
 * e.g. "ema fit", then out_dir) and returns EMA_EXIT_FAIL.  A session folder
 * given for OUT_DIR is named as such. */
int cli_need_input(const char *cmd, const char *out_dir, const char *file, const char *next);

/* 0 when dir is an existing folder; else says so on stderr and returns
 * EMA_EXIT_FAIL (what is not there is named, not misread as a bad one). */
int cli_need_folder(const char *cmd, const char *dir);

/* EMA_EXIT_USAGE, after saying which, when a --pick frequency of p lies
 * outside its band (the identify stage would refuse it as a failure of
 * its input); else 0. */
int cli_check_picks(const char *cmd, const idf_params *p);

/* Parse "a,b,c" into out[max]; returns the count, or -1 when the text is
 * not a list of at most max finite numbers. */
int cli_parse_doubles(const char *text, double *out, int max);

/* -j N / --threads N of command cmd: sets the number of threads of this
 * process (ema_threads_set).  0 or a usage error's exit code. */
int cli_threads_option(const char *cmd, const char *arg);

/* A whole number lo..hi given to option --name of command cmd: 0 with *out
 * set, or a usage error's exit code. */
int cli_count_option(const char *cmd, const char *name, const char *arg, long lo, long hi,
                     int *out);

/* A stage's progress line (fit_progress_fn) as a note on stderr. */
void cli_progress_note(const char *line, void *user);

/* The options `ema fit` and `ema diagnose` share: -s/--session DIR,
 * --max-lines N (8..100000), --max-iter N (1..100000), -j/--threads N and
 * -q/--quiet.  Fill max_lines and max_iter with the stage's defaults
 * before parsing. */
typedef struct {
    const char *session; /* NULL: the session acquire.json names */
    int max_lines, max_iter;
} cli_fit_opts;

/* Getopt's c (argument arg) for command cmd: 0 when it was one of the
 * shared options (taken into o), EMA_EXIT_USAGE after printing why it is
 * wrong, -1 when c is not one of them. */
int cli_fit_option(const char *cmd, int c, const char *arg, cli_fit_opts *o);

/* The model of `--model FILE` (a model file or fit.json), or the baseline
 * spider with its default parameters when file is NULL; NULL with err set
 * when it cannot be had. */
mdl_model *cli_model_or_default(const char *file, ema_error *err);

/* Print on stdout the text a stage's table function makes for out_dir
 * (fit_stage_table, diag_stage_table); returns an exit code. */
typedef ema_status (*cli_table_fn)(const char *out_dir, char **text, ema_error *err);
int cli_print_table(cli_table_fn table, const char *out_dir);

/* Run gnuplot (EMA_GNUPLOT, else "gnuplot") on script, which draws the
 * file named by its variable outfile: into a temporary name in dir first,
 * renamed onto dir/png only when gnuplot succeeded.  0 on success. */
int cli_run_gnuplot(const char *script, const char *dir, const char *png);

/* The cues stage on out_dir (cues_stage_run), its two figures drawn, its
 * table on stdout when print is set; returns an exit code. */
int cli_cues_stage(const char *out_dir, const cues_params *p, int print);

/* Take the lock of output folder out_dir for the rest of the process
 * (common/ema_lock.h), creating the folder first when create is set; a
 * folder that does not exist (and is not to be created) is left to the
 * stage to report.  0, or EMA_EXIT_FAIL after printing why. */
int cli_lock_out(const char *out_dir, int create);

/* Refuse stage ("acquire", "identify", "fit", "diagnose", "report") on
 * out_dir when the process's memory limit is below what it needs with the
 * threads of this process (common/ema_memory.h; the figures are measured,
 * docs/reliability.md).  0, or EMA_EXIT_FAIL after printing why. */
int cli_memory_check(const char *stage, const char *out_dir);

/* Each sub-command: argv[0] is the command name.  Returns an exit code. */
typedef int (*cli_command_fn)(int argc, char **argv);

int ema_cmd_acquire(int argc, char **argv);
int ema_cmd_identify(int argc, char **argv);
int ema_cmd_fit(int argc, char **argv);
int ema_cmd_diagnose(int argc, char **argv);
int ema_cmd_synth(int argc, char **argv);
int ema_cmd_run(int argc, char **argv);
int ema_cmd_batch(int argc, char **argv);
int ema_cmd_report(int argc, char **argv);
int ema_cmd_study(int argc, char **argv);
int ema_cmd_model(int argc, char **argv);
int ema_cmd_uff(int argc, char **argv);
int ema_cmd_cues(int argc, char **argv);

#endif
