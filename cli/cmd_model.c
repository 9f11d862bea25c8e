/* cmd_model.c - `ema model write|modes|tune`: model files from the spider
 * builder, the complex modes of a model, and the tuning that produced the
 * default parameters (model/model.h, model/tune.h do the work). */
#include <getopt.h>
#include <complex.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "model.h"
#include "tune.h"

static void model_usage(FILE *fp)
{
    fprintf(fp,
            "usage: ema model write FILE [--split] [--asymmetric] [--law LAW] [--segments N]\n"
            "                       [--gradient]\n"
            "       ema model modes [--model FILE]\n"
            "       ema model tune\n\n"
            "write   the spider model with the default parameters as a model file (JSON);\n"
            "        options add the extensions: --split (cephalothorax and abdomen),\n"
            "        --asymmetric (left/right parameters),\n"
            "        --law viscous|hysteretic|fractional|logfreq (the damping law),\n"
            "        --segments 2 (two masses per leg), --gradient (plate gradient)\n"
            "modes   frequency, damping ratio and largest DOF of each complex mode of FILE\n"
            "        (default: the built-in baseline)\n"
            "tune    rerun the least-squares tuning that gave the default parameters (paper\n"
            "        Table 2 targets) and print the result\n"
            "  -h, --help   this text\n");
}

static int model_write(int argc, char **argv)
{
    static const struct option opts[] = {
        {"split", no_argument, NULL, 's'},         {"asymmetric", no_argument, NULL, 'a'},
        {"law", required_argument, NULL, 'l'},     {"segments", required_argument, NULL, 'n'},
        {"gradient", no_argument, NULL, 'g'},      {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0},
    };
    mdl_spider_options o;
    mdl_spider_default_options(&o);
    int c;
    optind = 1;
    while ((c = getopt_long(argc, argv, "h", opts, NULL)) != -1) {
        switch (c) {
        case 's': o.body_split = 1; break;
        case 'a': o.asymmetric = 1; break;
        case 'g': o.base_gradient = 1; break;
        case 'l':
            if (!strcmp(optarg, "viscous"))
                o.law = MDL_LAW_VISCOUS;
            else if (!strcmp(optarg, "hysteretic"))
                o.law = MDL_LAW_HYSTERETIC;
            else if (!strcmp(optarg, "fractional"))
                o.law = MDL_LAW_FRACTIONAL;
            else if (!strcmp(optarg, "logfreq"))
                o.law = MDL_LAW_LOGFREQ;
            else
                return cli_usage_error("model", "--law '%s' is not viscous, hysteretic, "
                                                "fractional or logfreq",
                                       optarg);
            break;
        case 'n':
            if (strcmp(optarg, "1") && strcmp(optarg, "2"))
                return cli_usage_error("model", "--segments is 1 or 2, not '%s'", optarg);
            o.leg_segments = atoi(optarg);
            break;
        case 'h': model_usage(stdout); return EMA_EXIT_OK;
        default: model_usage(stderr); return EMA_EXIT_USAGE;
        }
    }
    if (optind != argc - 1)
        return cli_usage_error("model", "write needs one FILE");
    mdl_spider_params p;
    mdl_spider_default_params(&p);
    ema_error err;
    mdl_model *m = NULL;
    mdl_spider_create(&p, &o, &m, &err);
    if (!m)
        return cli_fail(&err);
    int rc = mdl_write_file(m, argv[optind], &err) ? cli_fail(&err) : EMA_EXIT_OK;
    mdl_free(m);
    return rc;
}

static int model_modes(int argc, char **argv)
{
    static const struct option opts[] = {
        {"model", required_argument, NULL, 'm'}, {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0},
    };
    const char *file = NULL;
    int c;
    optind = 1;
    while ((c = getopt_long(argc, argv, "m:h", opts, NULL)) != -1) {
        switch (c) {
        case 'm': file = optarg; break;
        case 'h': model_usage(stdout); return EMA_EXIT_OK;
        default: model_usage(stderr); return EMA_EXIT_USAGE;
        }
    }
    if (optind != argc)
        return cli_usage_error("model", "modes takes no operand");
    ema_error err;
    mdl_model *m = cli_model_or_default(file, &err);
    if (!m)
        return cli_fail(&err);
    int n = mdl_ndof(m), nm = 0;
    mdl_mode *modes = malloc(sizeof *modes * n);
    double complex *sh = malloc(sizeof *sh * (size_t)n * n);
    int rc = EMA_EXIT_OK;
    if (!modes || !sh) {
        ema_error_set(&err, EMA_ENOMEM, NULL, 0, "out of memory");
        rc = cli_fail(&err);
    } else if (mdl_modes(m, &nm, modes, sh, NULL, &err)) {
        rc = cli_fail(&err);
    } else {
        printf("mode,f_hz,zeta,largest_dof\n");
        for (int r = 0; r < nm; r++) {
            /* largest DOF in mass-weighted terms, so rotations compare with bounce */
            double best = -1;
            int bi = 0;
            for (int i = 0; i < n; i++) {
                const char *dn = mdl_dof_name(m, i);
                double arm = strstr(dn, "_pitch") || strstr(dn, "_roll") ? 0.01 : 1.0;
                double a = cabs(sh[(size_t)r * n + i]) * arm;
                if (a > best) {
                    best = a;
                    bi = i;
                }
            }
            printf("%d,%.3f,%.4f,%s\n", r + 1, modes[r].f_hz, modes[r].zeta,
                   mdl_dof_name(m, bi));
        }
    }
    free(modes);
    free(sh);
    mdl_free(m);
    return rc;
}

static int model_tune(void)
{
    mdl_spider_params p;
    mdl_tune_params tp;
    mdl_tune_report rep;
    ema_error err;
    mdl_spider_guess_params(&p);
    mdl_tune_default_params(&tp);
    if (mdl_spider_tune(&p, &tp, &rep, &err))
        return cli_fail(&err);
    printf("# %d iterations, cost %.6g -> %.6g\n", rep.iterations, rep.cost_start,
           rep.cost_end);
    printf("mode,f_target_hz,f_hz,zeta_target,zeta\n");
    for (int r = 0; r < rep.nmode; r++)
        printf("%d,%.2f,%.3f,%.3f,%.4f\n", r + 1, tp.f_hz[r], rep.f_hz[r], tp.zeta[r],
               rep.zeta[r]);
    printf("i_pitch = %.6g kg m^2\n", p.i_pitch);
    for (int q = 0; q < MDL_NPAIR; q++)
        printf("%s: k_leg = %.6g N/m, c_leg = %.6g N s/m, k_ground = %.6g N/m, "
               "c_ground = %.6g N s/m\n",
               mdl_pair_names[q], p.k_leg[q], p.c_leg[q], p.k_ground[q], p.c_ground[q]);
    return EMA_EXIT_OK;
}

int ema_cmd_model(int argc, char **argv)
{
    if (argc < 2 || !strcmp(argv[1], "--help") || !strcmp(argv[1], "-h")) {
        model_usage(argc < 2 ? stderr : stdout);
        return argc < 2 ? EMA_EXIT_USAGE : EMA_EXIT_OK;
    }
    if (!strcmp(argv[1], "write"))
        return model_write(argc - 1, argv + 1);
    if (!strcmp(argv[1], "modes"))
        return model_modes(argc - 1, argv + 1);
    if (!strcmp(argv[1], "tune"))
        return model_tune();
    return cli_usage_error("model", "unknown action '%s'", argv[1]);
}
