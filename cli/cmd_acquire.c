/* cmd_acquire.c - `ema acquire SESSION_DIR -o OUT_DIR`: the acquisition
 * stage from the command line (acquisition/acq_stage.h does the work). */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>

#include "acq_stage.h"
#include "cli.h"

static void acquire_usage(FILE *fp)
{
    fprintf(fp,
            "usage: ema acquire SESSION_DIR -o OUT_DIR [--band-hi HZ] [--strict] [--quiet]\n\n"
            "Read a recording session (session.ini, points.csv, records), leave out bad\n"
            "repeats (missing, unreadable, wrong rate or channels, short, NaN/Inf, clipped,\n"
            "LDV dropouts, moved spider) and write into OUT_DIR:\n"
            "  frf.uff          H1 acceleration transmissibility per point (UFF 58, type 5)\n"
            "  coherence.uff    ordinary coherence per point (UFF 58, type 6)\n"
            "  frf_repeats.uff  per-repeat transmissibility of every accepted repeat\n"
            "  frf_h2.uff       H2 transmissibility per point (UFF 58, type 5)\n"
            "  frf_sigma.uff    standard deviation of each H1 line (UFF 58)\n"
            "  acquire.json     every repeat accepted or rejected with reason and statistic,\n"
            "                   band, masked lines, quality figures, excluded points\n\n"
            "  -o, --output DIR   output folder (created if missing; --out is the same)\n"
            "      --band-hi HZ   top of the written band, >= 1000 Hz (default 1000)\n"
            "      --strict       fail on any bad record instead of leaving it out\n"
            "  -q, --quiet        no notes on stderr (errors are still printed)\n"
            "  -h, --help         this text\n");
}

static void print_note(void *user, const char *file, long line, const char *message)
{
    (void)user;
    if (line > 0)
        cli_note("ema: %s:%ld: %s", file, line, message);
    else
        cli_note("ema: %s: %s", file, message);
}

int ema_cmd_acquire(int argc, char **argv)
{
    static const struct option opts[] = {
        {"output", required_argument, NULL, 'o'}, {"out", required_argument, NULL, 'o'},
        {"band-hi", required_argument, NULL, 'b'},
        {"strict", no_argument, NULL, 's'},      {"quiet", no_argument, NULL, 'q'},
        {"help", no_argument, NULL, 'h'},        {NULL, 0, NULL, 0},
    };
    acq_params p = acq_default_params();
    const char *out = NULL;
    int c;
    optind = 1;
    while ((c = getopt_long(argc, argv, "o:qh", opts, NULL)) != -1) {
        switch (c) {
        case 'o':
            out = optarg;
            break;
        case 'b': {
            char *end;
            p.band_hi_hz = strtod(optarg, &end);
            if (end == optarg || *end)
                return cli_usage_error("acquire", "--band-hi '%s' is not a number", optarg);
            if (!(p.band_hi_hz >= 1000))
                return cli_usage_error("acquire", "--band-hi %s: the band must reach 1000 Hz",
                                       optarg);
            break;
        }
        case 's':
            p.strict = 1;
            break;
        case 'q':
            cli_quiet = 1;
            break;
        case 'h':
            acquire_usage(stdout);
            return EMA_EXIT_OK;
        default:
            return cli_usage_error("acquire", "unknown option");
        }
    }
    if (optind != argc - 1)
        return cli_usage_error("acquire", "expected one SESSION_DIR");
    if (!out)
        return cli_usage_error("acquire", "-o OUT_DIR is required");
    if (cli_need_folder("acquire", argv[optind]))
        return EMA_EXIT_FAIL;
    if (cli_lock_out(out, 1))
        return EMA_EXIT_FAIL;
    if (cli_memory_check("acquire", out))
        return EMA_EXIT_FAIL;
    ema_error err;
    ema_error_clear(&err);
    if (acq_stage_run(argv[optind], out, &p, print_note, NULL, &err))
        return cli_fail(&err);
    cli_note("ema acquire: wrote frf.uff, coherence.uff, frf_repeats.uff, frf_h2.uff, "
             "frf_sigma.uff, acquire.json in %s", out);
    return EMA_EXIT_OK;
}
