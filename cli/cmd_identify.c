/* cmd_identify.c - `ema identify OUT_DIR`: modal identification of
 * OUT_DIR/frf.uff from the command line (identify/identify.h does the work). */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "atomic_file.h"
#include "cli.h"
#include "identify.h"
#include "json_out.h"

static void identify_usage(FILE *fp)
{
    fprintf(fp,
            "usage: ema identify OUT_DIR [--band LO,HI] [--max-order P] [--pick F,...]\n"
            "                    [--drop F,...] [--quiet]\n\n"
            "Identify the modes of OUT_DIR/frf.uff (UFF 58 transmissibilities or FRFs, one or\n"
            "several references) with PolyMAX over all model orders, automatic pole selection\n"
            "by clustering and LSFD shapes, and write into OUT_DIR:\n"
            "  modes.json         modes (frequency, damping, MPC, MPD, shapes, uncertainty),\n"
            "                     AutoMAC, per-point FRF correlation and fit error\n"
            "  modes.uff          UFF 55 complex mode shapes after the node dataset\n"
            "  stabilisation.csv  order, f_hz, zeta, class, selected, mode, mpc of every pole\n\n"
            "      --band LO,HI     analysis band in Hz (default 20,200)\n"
            "      --max-order P    highest model order of the diagram (default 120)\n"
            "      --pick F,...     force a mode near each frequency (Hz)\n"
            "      --drop F,...     drop the mode nearest each frequency (Hz)\n"
            "  -q, --quiet          no notes on stderr (errors are still printed)\n"
            "  -h, --help           this text\n");
}

/* Comma-separated numbers into v (at most max); -1 on a bad list. */
int ema_cmd_identify(int argc, char **argv)
{
    static const struct option opts[] = {
        {"band", required_argument, NULL, 'b'}, {"max-order", required_argument, NULL, 'm'},
        {"pick", required_argument, NULL, 'p'}, {"drop", required_argument, NULL, 'd'},
        {"quiet", no_argument, NULL, 'q'},      {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0},
    };
    idf_params p = idf_default_params();
    int c;
    optind = 1;
    while ((c = getopt_long(argc, argv, "qh", opts, NULL)) != -1) {
        switch (c) {
        case 'b': {
            double band[2];
            if (cli_parse_doubles(optarg, band, 2) != 2)
                return cli_usage_error("identify", "--band '%s' is not LO,HI in Hz", optarg);
            p.f_lo_hz = band[0], p.f_hi_hz = band[1];
            break;
        }
        case 'm': {
            char *end;
            long v = strtol(optarg, &end, 10);
            if (end == optarg || *end || v < 2 || v > 400)
                return cli_usage_error("identify", "--max-order '%s' is not an order 2..400",
                                       optarg);
            p.p_max = (int)v;
            break;
        }
        case 'p':
            if ((p.npick = cli_parse_doubles(optarg, p.pick_hz, IDF_MAX_LIST)) < 1)
                return cli_usage_error("identify", "--pick '%s' is not a list of at most %d "
                                       "frequencies", optarg, IDF_MAX_LIST);
            break;
        case 'd':
            if ((p.ndrop = cli_parse_doubles(optarg, p.drop_hz, IDF_MAX_LIST)) < 1)
                return cli_usage_error("identify", "--drop '%s' is not a list of at most %d "
                                       "frequencies", optarg, IDF_MAX_LIST);
            break;
        case 'q':
            cli_quiet = 1;
            break;
        case 'h':
            identify_usage(stdout);
            return EMA_EXIT_OK;
        default:
            return cli_usage_error("identify", "unknown option");
        }
    }
    if (optind != argc - 1)
        return cli_usage_error("identify", "expected one OUT_DIR");
    if (cli_lock_out(argv[optind], 0))
        return EMA_EXIT_FAIL;
    if (cli_memory_check("identify", argv[optind]))
        return EMA_EXIT_FAIL;
    ema_error err;
    ema_error_clear(&err);
    int nmode = 0;
    if (idf_stage_run(argv[optind], &p, &nmode, &err))
        return cli_fail(&err);
    cli_note("ema identify: %d mode(s) in %g-%g Hz; wrote modes.json, modes.uff, "
             "stabilisation.csv in %s", nmode, p.f_lo_hz, p.f_hi_hz, argv[optind]);
    /* the table a technician checks, from the file just written */
    char path[EMA_PATH_MAX];
    idf_modes_file *mf = NULL;
    if (!cli_quiet && !ema_path_join(path, sizeof path, argv[optind], "modes.json", &err) &&
        idf_modes_read(path, &mf, &err) != EMA_OK)
        return cli_fail(&err);
    if (mf && mf->res.nmode)
        cli_note("  mode  f (Hz)    zeta     MPC    MPD (deg)  +-f (Hz)");
    for (int q = 0; mf && q < mf->res.nmode; q++) {
        const idf_mode *m = &mf->res.modes[q];
        cli_note("  %4d  %8.3f  %6.4f  %5.3f  %9.1f  %8.3f%s", q + 1, m->freq_hz, m->zeta, m->mpc,
                 m->mpd_deg, m->std_f_hz, m->forced ? "  (--pick)" : "");
    }
    idf_modes_free(mf);
    return EMA_EXIT_OK;
}
