/* cmd_fit.c - `ema fit OUT_DIR`: calibrate the baseline model against what
 * acquire and identify wrote (fit/fit_stage.h does the work) and print
 * Table 2. */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>

#include "cli.h"
#include "fit_stage.h"

static void fit_usage(FILE *fp)
{
    fprintf(fp,
            "usage: ema fit OUT_DIR [--session DIR] [--starts N] [--max-lines N] [--max-iter N]\n"
            "               [-j N] [--quiet]\n\n"
            "Calibrate the baseline 11-DOF spider model (paper section 3) against the\n"
            "identified modes (modes.json) and transmissibilities (frf.uff, coherence.uff)\n"
            "in OUT_DIR: frequency, damping, mode shape (MAC residual) and FRF objectives,\n"
            "Levenberg-Marquardt in log-parameters with bounds and Sobol multistart; total\n"
            "mass held to session.ini mass_g when the session is known.  Writes\n"
            "OUT_DIR/fit.json (parameters with 95 %% intervals, correlations, weak\n"
            "directions, paired modes, errors, the model) and prints identified vs model\n"
            "frequency, damping and MAC.\n\n"
            "  -s, --session DIR  the session folder (default: the one acquire.json names)\n"
            "      --starts N     optimiser starts, each screened for 10 iterations; the best\n"
            "                     2 run to the end (default 12)\n"
            "      --max-lines N  FRF lines of the band used, at most (default 120, >= 8)\n"
            "      --max-iter N   Levenberg-Marquardt iterations per start (default 100)\n"
            "  -j, --threads N    threads for independent fits (default: EMA_THREADS, else\n"
            "                     the machine's cores); results do not depend on it\n"
            "  -q, --quiet        no progress on stderr\n"
            "  -h, --help         this text\n");
}

static void progress(const char *line, void *user)
{
    (void)user;
    cli_note("%s", line);
}

int ema_cmd_fit(int argc, char **argv)
{
    static const struct option opts[] = {
        {"session", required_argument, NULL, 's'}, {"starts", required_argument, NULL, 'n'},
        {"max-lines", required_argument, NULL, 'l'}, {"max-iter", required_argument, NULL, 'i'},
        {"quiet", no_argument, NULL, 'q'},         {"help", no_argument, NULL, 'h'},
        {"threads", required_argument, NULL, 'j'},
        {NULL, 0, NULL, 0},
    };
    fit_stage_params p = fit_stage_default_params();
    const char *session = NULL;
    int c;
    optind = 1;
    while ((c = getopt_long(argc, argv, "s:j:qh", opts, NULL)) != -1) {
        switch (c) {
        case 's':
            session = optarg;
            break;
        case 'n': {
            char *end;
            long n = strtol(optarg, &end, 10);
            if (end == optarg || *end || n < 1 || n > 1000)
                return cli_usage_error("fit", "--starts '%s' is not a count 1..1000", optarg);
            p.calib.lsq.n_starts = (int)n;
            break;
        }
        case 'l':
        case 'i': {
            /* smaller problems: quick looks, and the allocation-failure runs */
            char *end;
            long n = strtol(optarg, &end, 10);
            if (end == optarg || *end || n < (c == 'l' ? 8 : 1) || n > 100000)
                return cli_usage_error("fit", "--%s '%s' is not a count %d..100000",
                                       c == 'l' ? "max-lines" : "max-iter", optarg,
                                       c == 'l' ? 8 : 1);
            if (c == 'l')
                p.max_lines = (int)n;
            else
                p.calib.lsq.max_iter = (int)n;
            break;
        }
        case 'j':
            if (cli_threads_option("fit", optarg))
                return EMA_EXIT_USAGE;
            break;
        case 'q':
            cli_quiet = 1;
            break;
        case 'h':
            fit_usage(stdout);
            return EMA_EXIT_OK;
        default:
            return cli_usage_error("fit", "unknown option");
        }
    }
    if (optind != argc - 1)
        return cli_usage_error("fit", "expected one OUT_DIR");
    p.progress = progress;
    ema_error err;
    ema_error_clear(&err);
    if (fit_stage_run(argv[optind], session, &p, &err) != EMA_OK)
        return cli_fail(&err);
    return cli_print_table(fit_stage_table, argv[optind]);
}
