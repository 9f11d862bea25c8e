/* cmd_report.c - `ema report OUT_DIR`: the self-contained report page. */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/stat.h>

#include "atomic_file.h"
#include "cli.h"
#include "report.h"

static void usage(FILE *fp)
{
    fprintf(fp, "usage: ema report OUT_DIR [--band LO,HI] [--quiet]\n\n"
                "Writes OUT_DIR/report.html from what the earlier stages wrote there:\n"
                "transmissibilities and coherence, the stabilisation diagram, the modes and\n"
                "their shapes, the calibrated model and the diagnosis.  The page is one\n"
                "self-contained file (plots inlined as SVG, drawn by gnuplot).\n"
                "      --band LO,HI   frequency range of the FRF plots in Hz (default 5,250)\n"
                "  -q, --quiet        no notes on stderr (warnings are still printed)\n"
                "  -h, --help         this text\n");
}

/* The page leaves out the sections of a stage not run yet: say which, and
 * what to run, so a report written too early is not taken for complete. */
static void warn_missing(const char *out_dir)
{
    static const char *const later[][3] = {{"modes.json", "modes", "identify"},
                                           {"fit.json", "model", "fit"},
                                           {"diagnosis.json", "diagnosis", "diagnose"}};
    for (size_t k = 0; k < sizeof later / sizeof later[0]; k++) {
        char path[EMA_PATH_MAX];
        ema_error err;
        struct stat sb;
        if (!ema_path_join(path, sizeof path, out_dir, later[k][0], &err) && stat(path, &sb))
            fprintf(stderr, "ema report: warning: no %s in %s, so the page has no %s section: "
                    "run 'ema %s %s' first\n", later[k][0], out_dir, later[k][1], later[k][2],
                    out_dir);
    }
}

int ema_cmd_report(int argc, char **argv)
{
    static const struct option opts[] = {{"band", required_argument, NULL, 'b'},
                                          {"quiet", no_argument, NULL, 'q'},
                                          {"help", no_argument, NULL, 'h'},
                                          {NULL, 0, NULL, 0}};
    rpt_params p = rpt_default_params();
    int c;
    optind = 1;
    while ((c = getopt_long(argc, argv, "b:qh", opts, NULL)) != -1) {
        switch (c) {
        case 'b':
            if (sscanf(optarg, "%lf,%lf", &p.f_lo_hz, &p.f_hi_hz) != 2 || p.f_lo_hz < 0 ||
                p.f_hi_hz <= p.f_lo_hz)
                return cli_usage_error("report", "--band takes LO,HI in Hz with LO < HI");
            break;
        case 'q': cli_quiet = 1; break;
        case 'h': usage(stdout); return EMA_EXIT_OK;
        default: return cli_usage_error("report", "unknown option");
        }
    }
    if (optind != argc - 1)
        return cli_usage_error("report", "needs OUT_DIR");
    /* the lock first: while another ema writes here, its outputs may not be there yet */
    if (cli_lock_out(argv[optind], 0))
        return EMA_EXIT_FAIL;
    if (cli_need_input("report", argv[optind], "frf.uff", "ema acquire SESSION -o"))
        return EMA_EXIT_FAIL;
    if (cli_memory_check("report", argv[optind]))
        return EMA_EXIT_FAIL;
    ema_error err;
    if (rpt_stage_run(argv[optind], &p, &err))
        return cli_fail(&err);
    warn_missing(argv[optind]);
    cli_note("report: %s/report.html", argv[optind]);
    return EMA_EXIT_OK;
}
