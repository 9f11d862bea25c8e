/* cmd_study.c - `ema study NAME -o DIR [--model FILE]`: the paper's
 * parametric studies (model/study.h does the work; gnuplot draws). */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "model.h"
#include "study.h"

static void study_usage(FILE *fp)
{
    fprintf(fp, "usage: ema study NAME|all -o DIR [--model FILE] [--df HZ] [--quiet]\n"
                "       ema study --list\n\n"
                "Run a parametric study of the paper's section 4.2 on the spider model (the\n"
                "default parameter set, or the calibrated model of FILE: a model file or a\n"
                "fit.json holding one under \"model\") and write into DIR:\n"
                "  NAME.csv   f_hz, then |T| and phase (deg) of every DOF for every case\n"
                "  NAME.gp    the gnuplot script that draws NAME.png\n"
                "  NAME.png   one panel per DOF, one curve per case (needs gnuplot)\n\n"
                "  -o, --output DIR   output folder (created if needed; --out is the same)\n"
                "  -m, --model FILE   model to study (default: built-in defaults)\n"
                "      --df HZ        line spacing, Hz (default 0.25; band 20-200 Hz)\n"
                "  -l, --list         list the studies\n"
                "  -q, --quiet        no notes on stderr\n"
                "  -h, --help         this text\n"
                "Environment: EMA_GNUPLOT names the gnuplot program (default gnuplot).\n");
}

static void list_studies(void)
{
    for (int i = 0; mdl_study_get(i); i++)
        printf("%-14s %s\n", mdl_study_get(i)->name, mdl_study_get(i)->summary);
}

int ema_cmd_study(int argc, char **argv)
{
    static const struct option opts[] = {
        {"output", required_argument, NULL, 'o'}, {"out", required_argument, NULL, 'o'},
        {"model", required_argument, NULL, 'm'},
        {"df", required_argument, NULL, 'd'},  {"list", no_argument, NULL, 'l'},
        {"quiet", no_argument, NULL, 'q'},     {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0},
    };
    const char *out = NULL, *model_file = NULL;
    mdl_study_params sp;
    mdl_study_default_params(&sp);
    int c;
    optind = 1;
    while ((c = getopt_long(argc, argv, "o:m:lqh", opts, NULL)) != -1) {
        switch (c) {
        case 'o': out = optarg; break;
        case 'm': model_file = optarg; break;
        case 'd': {
            char *end;
            double v = strtod(optarg, &end);
            if (end == optarg || *end || !(v >= 0.01 && v <= 10))
                return cli_usage_error("study", "--df '%s' is not a spacing 0.01..10 Hz",
                                       optarg);
            sp.df_hz = v;
            break;
        }
        case 'l': list_studies(); return EMA_EXIT_OK;
        case 'q': cli_quiet = 1; break;
        case 'h': study_usage(stdout); return EMA_EXIT_OK;
        default: study_usage(stderr); return EMA_EXIT_USAGE;
        }
    }
    if (optind != argc - 1)
        return cli_usage_error("study", "one study NAME (or 'all') is needed");
    const char *name = argv[optind];
    if (strcmp(name, "all") && mdl_study_find(name) < 0)
        return cli_usage_error("study", "unknown study '%s'; 'ema study --list' lists them",
                               name);
    if (!out)
        return cli_usage_error("study", "-o DIR is needed");
    ema_error err;
    ema_error_clear(&err);
    mdl_model *m = cli_model_or_default(model_file, &err);
    if (!m)
        return cli_fail(&err);
    int rc = EMA_EXIT_OK;
    for (int i = 0; mdl_study_get(i); i++) {
        const char *sn = mdl_study_get(i)->name;
        if (strcmp(name, "all") && strcmp(name, sn))
            continue;
        char script[4096];
        if (mdl_study_run(sn, m, &sp, out, script, sizeof script, &err)) {
            rc = cli_fail(&err);
            break;
        }
        char png[300];
        snprintf(png, sizeof png, "%s.png", sn);
        if (cli_run_gnuplot(script, out, png) != 0) {
            ema_error_set(&err, EMA_EIO, script, 0,
                          "gnuplot could not draw the figure (the CSV is written)");
            rc = cli_fail(&err);
            break;
        }
        cli_note("study %s: %s/%s.csv, .png", sn, out, sn);
    }
    mdl_free(m);
    return rc;
}
