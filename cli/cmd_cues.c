/* cmd_cues.c - `ema cues OUT [options]`: what the legs sense of a point
 * source's substrate wave and how well they tell its direction
 * (cues/cues_stage.h does the work; gnuplot draws). */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"

static void usage(FILE *fp)
{
    fprintf(fp,
            "usage: ema cues OUT_DIR [--speed V] [--distance R] [--attenuation A] [--q Q]\n"
            "                [--substrate plate|sand] [--band LO,HI] [--noise N]\n"
            "                [--vary leg-span|joint-stiffness|body-mass|all] [--quiet]\n\n"
            "From OUT_DIR's calibrated model (fit.json) and the extended model diagnosis.json\n"
            "adopts, when it adopts one: a point source on the substrate at every azimuth (5 deg\n"
            "apart; 0 straight ahead, positive to the spider's right) at distance R from the\n"
            "body's centre; what each leg senses (its joint's deformation) and the\n"
            "Cramer-Rao bound on the azimuth from all eight legs over the band\n"
            "(docs/cues.md).  Writes OUT_DIR/cues.json, cues.csv, cues_acuity.png (polar\n"
            "acuity of every model) and cues_legs.png (each leg's amplitude over azimuth and\n"
            "frequency), and prints the acuity table.\n"
            "      --speed V         wave speed, m/s (80)\n"
            "      --distance R      source distance from the body's centre, m (0.2)\n"
            "      --attenuation A   amplitude decay, 1/m (6.977)\n"
            "      --q Q             the substrate's quality factor: a further decay of\n"
            "                        pi f / (Q V) per metre (0: none)\n"
            "      --substrate S     plate: the paper's table 3 (the defaults above);\n"
            "                        sand: V 45 m/s, A 0, Q 18 (the sand scorpion's surface\n"
            "                        wave); options after it override it\n"
            "      --band LO,HI      band of the acuity, Hz (20,200)\n"
            "      --noise N         sensory noise per leg and 1-Hz line, in units of the\n"
            "                        wave's motion at the body's centre (1)\n"
            "      --vary P          also the baseline with P changed: leg-span x0.8, x1.2;\n"
            "                        joint-stiffness x0.5, x2; body-mass x0.5, x2; all\n"
            "  -q, --quiet           no notes on stderr\n"
            "  -h, --help            this text\n"
            "Environment: EMA_GNUPLOT names the gnuplot program (default gnuplot).\n");
}

/* A finite number lo < v <= hi (lo_open) or lo <= v <= hi. */
static int number_option(const char *name, const char *arg, double lo, double hi, int lo_open,
                         double *out)
{
    char *end;
    double v = strtod(arg, &end);
    if (end == arg || *end || !(lo_open ? v > lo : v >= lo) || !(v <= hi))
        return cli_usage_error("cues", "--%s '%s' is not a number in %s%g..%g", name, arg,
                               lo_open ? "(" : "", lo, hi);
    *out = v;
    return 0;
}

static int parse(int argc, char **argv, cues_params *p, const char **out)
{
    static const struct option opts[] = {
        {"speed", required_argument, NULL, 'V'},     {"distance", required_argument, NULL, 'R'},
        {"attenuation", required_argument, NULL, 'A'}, {"q", required_argument, NULL, 'Q'},
        {"substrate", required_argument, NULL, 'S'}, {"band", required_argument, NULL, 'b'},
        {"noise", required_argument, NULL, 'N'},     {"vary", required_argument, NULL, 'v'},
        {"quiet", no_argument, NULL, 'q'},           {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0},
    };
    mdl_cues_params *w = &p->cues;
    int c, rc = 0;
    optind = 1;
    while (!rc && (c = getopt_long(argc, argv, "qh", opts, NULL)) != -1) {
        switch (c) {
        case 'V': rc = number_option("speed", optarg, 0, 1e5, 1, &w->speed_m_s); break;
        case 'R': rc = number_option("distance", optarg, 0, 1e4, 1, &w->distance_m); break;
        case 'A': rc = number_option("attenuation", optarg, 0, 1e4, 0, &w->attenuation_per_m); break;
        case 'Q': rc = number_option("q", optarg, 0, 1e6, 0, &w->q); break;
        case 'N': rc = number_option("noise", optarg, 0, 1e6, 1, &w->noise); break;
        case 'S':
            if (!strcmp(optarg, "plate")) {
                mdl_cues_params d;
                mdl_cues_default_params(&d);
                w->speed_m_s = d.speed_m_s;
                w->attenuation_per_m = d.attenuation_per_m;
                w->q = d.q;
            } else if (!strcmp(optarg, "sand")) {
                w->speed_m_s = 45.0;
                w->attenuation_per_m = 0.0;
                w->q = 18.0;
            } else
                rc = cli_usage_error("cues", "--substrate '%s' is not plate or sand", optarg);
            break;
        case 'b': {
            double b[2];
            if (cli_parse_doubles(optarg, b, 2) != 2 || !(b[0] > 0 && b[1] > b[0] && b[1] <= 1e4))
                rc = cli_usage_error("cues", "--band '%s' is not LO,HI with 0 < LO < HI <= 1e4 Hz",
                                     optarg);
            else
                memcpy(w->band_hz, b, sizeof b);
            break;
        }
        case 'v': {
            int v = cues_vary_find(optarg);
            if (v < 0)
                rc = cli_usage_error("cues", "--vary '%s' is not leg-span, joint-stiffness, "
                                             "body-mass or all", optarg);
            else
                p->vary = (cues_vary)v;
            break;
        }
        case 'q': cli_quiet = 1; break;
        case 'h': usage(stdout); return -1;
        default: usage(stderr); return EMA_EXIT_USAGE;
        }
    }
    if (!rc && optind != argc - 1)
        rc = cli_usage_error("cues", "one OUT_DIR is needed");
    *out = rc ? NULL : argv[optind];
    return rc;
}

int cli_cues_stage(const char *out_dir, const cues_params *p, int print)
{
    ema_error err;
    ema_error_clear(&err);
    cues_file *f = NULL;
    if (cues_stage_run(out_dir, p, &f, &err))
        return cli_fail(&err);
    static const char *const gp[2][2] = {{CUES_ACUITY_GP, "cues_acuity.png"},
                                         {CUES_LEGS_GP, "cues_legs.png"}};
    int rc = EMA_EXIT_OK;
    for (int i = 0; i < 2 && !rc; i++) {
        char script[EMA_PATH_MAX];
        if (ema_path_join(script, sizeof script, out_dir, gp[i][0], &err) ||
            cli_run_gnuplot(script, out_dir, gp[i][1]) != 0) {
            ema_error_set(&err, EMA_EIO, script, 0,
                          "gnuplot could not draw the figure (cues.json and cues.csv are written)");
            rc = cli_fail(&err);
        }
    }
    char *text = NULL;
    if (!rc && print) {
        if (cues_file_table(f, &text, &err))
            rc = cli_fail(&err);
        else {
            fputs(text, stdout);
            fflush(stdout);
        }
    }
    free(text);
    if (!rc)
        cli_note("cues: %s/cues.json, cues.csv, cues_acuity.png, cues_legs.png", out_dir);
    cues_file_free(f);
    return rc;
}

int ema_cmd_cues(int argc, char **argv)
{
    cues_params p;
    cues_default_params(&p);
    const char *out;
    int rc = parse(argc, argv, &p, &out);
    if (rc)
        return rc < 0 ? EMA_EXIT_OK : rc;
    /* the lock first: while another ema writes here, its outputs may not be there yet */
    if (cli_lock_out(out, 0))
        return EMA_EXIT_FAIL;
    if (cli_need_input("cues", out, "fit.json", "ema fit"))
        return EMA_EXIT_FAIL;
    return cli_cues_stage(out, &p, 1);
}
