/* cmd_fit.c - `ema fit OUT_DIR`: calibrate the baseline model against what
 * acquire and identify wrote (fit/fit_stage.h does the work) and print
 * Table 2. */
#include <getopt.h>
#include <stdio.h>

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
            "      --starts N     optimiser starts (default 12), half of them (rounded up)\n"
            "                     from each of two leg geometries: the paper's, and rigid\n"
            "                     legs pivoting at their coxae; each start is screened for\n"
            "                     10 iterations, the best 2 of each geometry run to the end\n"
            "                     and the lower cost wins\n"
            "      --max-lines N  FRF lines of the band used, at most (default 120, >= 8)\n"
            "      --max-iter N   Levenberg-Marquardt iterations per start (default 100)\n"
            "  -j, --threads N    threads for independent fits (default: EMA_THREADS, else\n"
            "                     the machine's cores); results do not depend on it\n"
            "  -q, --quiet        no progress on stderr\n"
            "  -h, --help         this text\n");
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
    cli_fit_opts o = {NULL, p.max_lines, p.calib.lsq.max_iter};
    int c;
    optind = 1;
    while ((c = getopt_long(argc, argv, "s:j:qh", opts, NULL)) != -1) {
        int taken = cli_fit_option("fit", c, optarg, &o);
        if (taken > 0)
            return taken;
        if (taken == 0)
            continue;
        switch (c) {
        case 'n':
            if (cli_count_option("fit", "starts", optarg, 1, 1000, &p.calib.lsq.n_starts))
                return EMA_EXIT_USAGE;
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
    p.max_lines = o.max_lines;
    p.calib.lsq.max_iter = o.max_iter;
    p.progress = cli_progress_note;
    /* the lock first: while another ema writes here, its outputs may not be there yet */
    if (cli_lock_out(argv[optind], 0))
        return EMA_EXIT_FAIL;
    if (cli_need_input("fit", argv[optind], "modes.json", "ema identify"))
        return EMA_EXIT_FAIL;
    if (cli_memory_check("fit", argv[optind]))
        return EMA_EXIT_FAIL;
    ema_error err;
    ema_error_clear(&err);
    if (fit_stage_run(argv[optind], o.session, &p, &err) != EMA_OK)
        return cli_fail(&err);
    return cli_print_table(fit_stage_table, argv[optind]);
}
