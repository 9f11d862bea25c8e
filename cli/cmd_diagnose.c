/* cmd_diagnose.c - `ema diagnose OUT_DIR`: where the baseline fails, which
 * candidate extension explains it, and the gain on held-out data
 * (fit/diag.h does the work). */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>

#include "cli.h"
#include "diag.h"

static void diagnose_usage(FILE *fp)
{
    fprintf(fp,
            "usage: ema diagnose OUT_DIR [--session DIR] [--frf-share X] [--max-lines N]\n"
            "                    [--max-iter N] [-j N] [--quiet]\n\n"
            "Hold out the last accepted repeat of every point (frf_repeats.uff), refit the\n"
            "baseline and every candidate extension (body-split, bilateral-asymmetry,\n"
            "frequency-dependent-damping, leg-flexibility, non-uniform-input) the same way\n"
            "on the rest, and name the cause from the errors on the held-out repeat against\n"
            "the repeat-noise floor (docs/diagnosis.md).  Writes OUT_DIR/diagnosis.json\n"
            "(cause, baseline and extended errors, gain, every candidate, where the baseline\n"
            "fails) and prints a table.  Reads fit.json when present.\n\n"
            "  -s, --session DIR  the session folder (default: the one acquire.json names)\n"
            "      --frf-share X  weight of the FRF block against the modal block\n"
            "      --max-lines N  FRF lines of the band used, at most (default 80, >= 8)\n"
            "      --max-iter N   Levenberg-Marquardt iterations per refit (default 50)\n"
            "  -j, --threads N    threads for independent fits (default: EMA_THREADS, else\n"
            "                     the machine's cores); results do not depend on it\n"
            "  -q, --quiet        no progress on stderr\n"
            "  -h, --help         this text\n");
}

int ema_cmd_diagnose(int argc, char **argv)
{
    static const struct option opts[] = {
        {"session", required_argument, NULL, 's'},
        {"frf-share", required_argument, NULL, 'f'},
        {"max-lines", required_argument, NULL, 'l'},
        {"max-iter", required_argument, NULL, 'i'},
        {"quiet", no_argument, NULL, 'q'},
        {"threads", required_argument, NULL, 'j'},
        {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0},
    };
    diag_params p = diag_default_params();
    cli_fit_opts o = {NULL, p.max_lines, p.calib.lsq.max_iter};
    int c;
    optind = 1;
    while ((c = getopt_long(argc, argv, "s:j:qh", opts, NULL)) != -1) {
        int taken = cli_fit_option("diagnose", c, optarg, &o);
        if (taken > 0)
            return taken;
        if (taken == 0)
            continue;
        switch (c) {
        case 'f': {
            char *end;
            p.calib.frf_share = strtod(optarg, &end);
            if (end == optarg || *end || !(p.calib.frf_share > 0))
                return cli_usage_error("diagnose", "--frf-share '%s' is not a positive number",
                                       optarg);
            break;
        }
        case 'h':
            diagnose_usage(stdout);
            return EMA_EXIT_OK;
        default:
            return cli_usage_error("diagnose", "unknown option");
        }
    }
    if (optind != argc - 1)
        return cli_usage_error("diagnose", "expected one OUT_DIR");
    p.max_lines = o.max_lines;
    p.calib.lsq.max_iter = o.max_iter;
    p.progress = cli_progress_note;
    /* the lock first: while another ema writes here, its outputs may not be there yet */
    if (cli_lock_out(argv[optind], 0))
        return EMA_EXIT_FAIL;
    if (cli_need_input("diagnose", argv[optind], "fit.json", "ema fit"))
        return EMA_EXIT_FAIL;
    if (cli_memory_check("diagnose", argv[optind]))
        return EMA_EXIT_FAIL;
    ema_error err;
    ema_error_clear(&err);
    if (diag_stage_run(argv[optind], o.session, &p, &err) != EMA_OK)
        return cli_fail(&err);
    return cli_print_table(diag_stage_table, argv[optind]);
}
