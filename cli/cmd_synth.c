/* cmd_synth.c - `ema synth --cause X --seed S -o DIR`: write a synthetic
 * session with a hidden effect (synth/effects.h).  The files do not name the
 * effect; what was hidden is printed on stderr. */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "effects.h"

static void synth_usage(FILE *fp)
{
    fprintf(fp,
            "usage: ema synth --cause CAUSE --seed S -o DIR [--magnitude U] [--scale F] [--wav]\n\n"
            "Write a recording session (session.ini, points.csv, records) from a truth spider\n"
            "richer than every model the pipeline fits, with one hidden effect, noise, trigger\n"
            "jitter, a moved repeat and an LDV dropout.  CAUSE is one of none, body-split,\n"
            "bilateral-asymmetry, frequency-dependent-damping, leg-flexibility,\n"
            "non-uniform-input.  The effect's magnitude is drawn from the seed unless given;\n"
            "it is printed on stderr and written nowhere in DIR.\n\n"
            "  -c, --cause CAUSE    the hidden effect\n"
            "  -s, --seed S         seed of the truth, the magnitude and the noise (default 1)\n"
            "  -o, --output DIR     session folder (created if missing; --out is the same)\n"
            "  -m, --magnitude U    position in the effect's range, 0 weakest .. 1 strongest\n"
            "      --scale F        shrink the effect's range towards none (0 < F <= 1)\n"
            "      --wav            WAV float32 records instead of FLAC 24-bit\n"
            "  -h, --help           this text\n");
}

static int number(const char *s, double *v)
{
    char *end;
    *v = strtod(s, &end);
    return end != s && !*end;
}

int ema_cmd_synth(int argc, char **argv)
{
    static const struct option opts[] = {
        {"cause", required_argument, NULL, 'c'}, {"seed", required_argument, NULL, 's'},
        {"output", required_argument, NULL, 'o'}, {"out", required_argument, NULL, 'o'},
        {"magnitude", required_argument, NULL, 'm'},
        {"scale", required_argument, NULL, 'S'}, {"wav", no_argument, NULL, 'w'},
        {"help", no_argument, NULL, 'h'},        {NULL, 0, NULL, 0},
    };
    fx_params p;
    fx_default_params(&p);
    const char *out = NULL, *cause = NULL;
    int c;
    double v;
    optind = 1;
    while ((c = getopt_long(argc, argv, "c:s:o:m:h", opts, NULL)) != -1) {
        switch (c) {
        case 'c':
            cause = optarg;
            break;
        case 's': {
            char *end;
            p.seed = strtoull(optarg, &end, 0);
            if (end == optarg || *end)
                return cli_usage_error("synth", "--seed '%s' is not a number", optarg);
            break;
        }
        case 'o':
            out = optarg;
            break;
        case 'm':
            if (!number(optarg, &v) || v < 0 || v > 1)
                return cli_usage_error("synth", "--magnitude '%s' is not in 0..1", optarg);
            p.magnitude = v;
            break;
        case 'S':
            if (!number(optarg, &v) || !(v > 0) || v > 1)
                return cli_usage_error("synth", "--scale '%s' is not in (0, 1]", optarg);
            p.range_scale = v;
            break;
        case 'w':
            p.format = SYNTH_WAV_FLOAT;
            break;
        case 'h':
            synth_usage(stdout);
            return EMA_EXIT_OK;
        default:
            return cli_usage_error("synth", "unknown option");
        }
    }
    if (optind != argc)
        return cli_usage_error("synth", "unexpected argument '%s'", argv[optind]);
    if (!out || !cause)
        return cli_usage_error("synth", "--cause and -o DIR are required");
    int cc = fx_cause_from_name(cause);
    if (cc < 0)
        return cli_usage_error("synth", "unknown cause '%s'", cause);
    p.cause = (fx_cause)cc;
    fx_truth t;
    ema_error err;
    ema_error_clear(&err);
    if (fx_write_session(out, &p, &t, &err) != EMA_OK)
        return cli_fail(&err);
    cli_note("ema synth: seed %llu: %s, magnitude %.3f: %s; wrote %s",
             (unsigned long long)p.seed, fx_cause_name(p.cause), t.magnitude, t.description,
             out);
    return EMA_EXIT_OK;
}
