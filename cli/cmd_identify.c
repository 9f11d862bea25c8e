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
            "by clustering and LSFD shapes, print the mode table on stdout and write into\n"
            "OUT_DIR:\n"
            "  modes.json         modes (frequency, damping, MPC, MPD, shapes, uncertainty),\n"
            "                     AutoMAC, per-point FRF correlation and fit error\n"
            "  modes.uff          UFF 55 complex mode shapes after the node dataset\n"
            "  stabilisation.csv  order, f_hz, zeta, class, selected, mode, mpc of every pole\n\n"
            "      --band LO,HI     analysis band in Hz, 0 < LO < HI, within the data\n"
            "                       (default 20,200)\n"
            "      --max-order P    highest model order of the diagram (default 120)\n"
            "      --pick F,...     force a mode within 10 %% of each frequency (Hz, in the band)\n"
            "      --drop F,...     drop the modes within 10 %% of each frequency (Hz); a\n"
            "                       frequency with none there is named on stderr\n"
            "  -q, --quiet          no progress on stderr (the table and warnings stay)\n"
            "  -h, --help           this text\n");
}

/* The table a technician checks, from the modes.json just written, on
 * stdout; the --drop frequencies that took nothing out on stderr. */
static int print_modes(const char *out_dir)
{
    char path[EMA_PATH_MAX];
    ema_error err;
    idf_modes_file *mf = NULL;
    if (ema_path_join(path, sizeof path, out_dir, "modes.json", &err) ||
        idf_modes_read(path, &mf, &err) != EMA_OK)
        return cli_fail(&err);
    for (int i = 0; i < mf->ndrop; i++)
        if (!(mf->res.drop_hit >> i & 1u))
            fprintf(stderr, "ema identify: warning: --drop %g dropped nothing: no mode within "
                    "10 %% of it (modes.json lists the modes)\n", mf->drop_hz[i]);
    if (mf->res.nmode)
        printf("  mode  f (Hz)    zeta     MPC    MPD (deg)  +-f (Hz)\n");
    for (int q = 0; q < mf->res.nmode; q++) {
        const idf_mode *m = &mf->res.modes[q];
        printf("  %4d  %8.3f  %6.4f  %5.3f  %9.1f  %8.3f%s\n", q + 1, m->freq_hz, m->zeta, m->mpc,
               m->mpd_deg, m->std_f_hz, m->forced ? "  (--pick)" : "");
    }
    idf_modes_free(mf);
    if (fflush(stdout) == EOF) {
        ema_error_set(&err, EMA_EIO, "stdout", 0, "cannot write");
        return cli_fail(&err);
    }
    return EMA_EXIT_OK;
}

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
            if (cli_parse_doubles(optarg, band, 2) != 2 || !(band[0] > 0.0) ||
                !(band[1] > band[0]))
                return cli_usage_error("identify", "--band '%s' is not LO,HI in Hz with "
                                       "0 < LO < HI", optarg);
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
    if (cli_check_picks("identify", &p))
        return EMA_EXIT_USAGE;
    const char *out = argv[optind];
    /* the lock first: while another ema writes here, its outputs may not be there yet */
    if (cli_lock_out(argv[optind], 0))
        return EMA_EXIT_FAIL;
    if (cli_need_input("identify", out, "frf.uff", "ema acquire SESSION -o"))
        return EMA_EXIT_FAIL;
    if (cli_memory_check("identify", argv[optind]))
        return EMA_EXIT_FAIL;
    ema_error err;
    ema_error_clear(&err);
    int nmode = 0;
    if (idf_stage_run(out, &p, &nmode, &err)) {
        /* a band the data do not reach is the command line's fault */
        int code = cli_fail(&err);
        return err.code == EMA_EARG ? EMA_EXIT_USAGE : code;
    }
    cli_note("ema identify: %d mode(s) in %g-%g Hz; wrote modes.json, modes.uff, "
             "stabilisation.csv in %s", nmode, p.f_lo_hz, p.f_hi_hz, out);
    return print_modes(out);
}
