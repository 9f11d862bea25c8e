/* ema.c - the front end: dispatches `ema CMD ...` to the stage commands.
 * It parses arguments, calls the stage libraries and prints; the
 * numerics live in the libraries. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "ema_pool.h"

typedef struct {
    const char *name;
    cli_command_fn run;
    const char *summary;
} command;

static const command commands[] = {
    /* one line per command, in pipeline order */
    {"acquire", ema_cmd_acquire, "read a session, reject bad repeats, write H1 transmissibilities"},
    {"identify", ema_cmd_identify, "PolyMAX modes, stabilisation diagram, LSFD shapes (modes.json)"},
    {"fit", ema_cmd_fit, "calibrate the baseline model: parameters, intervals, Table 2 (fit.json)"},
    {"diagnose", ema_cmd_diagnose, "name what the baseline gets wrong, fit the extension, gain"},
    {"synth", ema_cmd_synth, "write a synthetic session with a hidden effect (for tests)"},
    {"study", ema_cmd_study, "parametric studies of the paper's section 4.2 (CSV and PNG)"},
    {"model", ema_cmd_model, "spider model files, complex modes, the default-parameter tuning"},
    {"cues", ema_cmd_cues, "what the legs sense of a substrate wave; acuity of direction (cues.json)"},
    {"report", ema_cmd_report, "report.html: plots and tables of everything in OUT_DIR"},
    {"run", ema_cmd_run, "every stage on one session: acquire, identify, fit, diagnose, report"},
    {"batch", ema_cmd_batch, "every session folder under ROOT, N at a time, with a summary"},
    {"uff", ema_cmd_uff, "check and list UFF files, or rewrite one in the plain layout"},
    {NULL, NULL, NULL},
};

static void usage(FILE *fp)
{
    fprintf(fp, "usage: ema [--quiet] COMMAND [ARGS]\n"
                "       ema --help | --version\n\n"
                "Experimental modal analysis of laser-vibrometer tests on arthropods.\n\n"
                "commands:\n");
    for (const command *c = commands; c->name; c++)
        fprintf(fp, "  %-10s %s\n", c->name, c->summary);
    fprintf(fp, "\n'ema COMMAND --help' describes one command.\n"
                "Exit status: 0 every output written; 1 a stage failed on its input (reason on\n"
                "stderr as 'ema: file:line: message'); 2 bad command line; 3 batch finished\n"
                "with failed sessions.\n");
}

int main(int argc, char **argv)
{
    int i = 1;
    for (; i < argc && argv[i][0] == '-'; i++) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            usage(stdout);
            return EMA_EXIT_OK;
        } else if (!strcmp(argv[i], "--version")) {
            printf("ema %s\n", EMA_VERSION);
            return EMA_EXIT_OK;
        } else if (!strcmp(argv[i], "--quiet") || !strcmp(argv[i], "-q")) {
            cli_quiet = 1;
        } else {
            fprintf(stderr, "ema: unknown option '%s'\n", argv[i]);
            usage(stderr);
            return EMA_EXIT_USAGE;
        }
    }
    if (i >= argc) {
        usage(stderr);
        return EMA_EXIT_USAGE;
    }
    if (ema_threads_env() < 0) {
        fprintf(stderr, "ema: EMA_THREADS='%s' is not a thread count 1..1024\n",
                getenv("EMA_THREADS"));
        return EMA_EXIT_USAGE;
    }
    for (const command *c = commands; c->name; c++)
        if (!strcmp(c->name, argv[i]))
            return c->run(argc - i, argv + i);
    fprintf(stderr, "ema: unknown command '%s'\n", argv[i]);
    usage(stderr);
    return EMA_EXIT_USAGE;
}
