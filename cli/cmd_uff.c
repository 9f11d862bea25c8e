/* cmd_uff.c - `ema uff FILE...`: check and list UFF files, or rewrite one
 * in the plain layout other tools read (`-o OUT`, optionally `--binary`). */
#include <getopt.h>
#include <stdio.h>
#include <string.h>

#include "atomic_file.h"
#include "cli.h"
#include "uff.h"

static void usage(FILE *fp)
{
    fprintf(fp, "usage: ema uff FILE...                  list every dataset of each file\n"
                "       ema uff FILE -o OUT [--binary]   rewrite FILE into OUT\n\n"
                "Reads UFF/UNV files as the pipeline does (datasets 58, 58b, 15, 2411, 55, 82,\n"
                "151, 164; others are skipped) and prints one line per dataset: its line, kind\n"
                "and contents.  A format error stops with 'ema: file:line: message'.\n"
                "With -o, the datasets read are written again: 58 as ASCII double or single\n"
                "precision as read (58b with --binary, little endian), nodes, mode shapes,\n"
                "trace lines, header and units in the standard layout.\n"
                "  -o, --output OUT   the rewritten file (written atomically)\n"
                "  --binary           write functions as 58b\n");
}

static const char *func_name(int t)
{
    static const char *const names[] = {"general", "time response", "auto spectrum",
                                        "cross spectrum", "FRF", "transmissibility",
                                        "coherence"};
    return t >= 0 && t <= 6 ? names[t] : "function";
}

static void list_one(const char *path, const uff_file *f, size_t i)
{
    printf("%s:%ld: ", path, uff_line(f, i));
    const uff_58 *r = uff_get_58(f, i);
    const uff_nodes *ns = uff_get_nodes(f, i);
    const uff_55 *m = uff_get_55(f, i);
    const uff_82 *t = uff_get_82(f, i);
    const uff_151 *h = uff_get_151(f, i);
    const uff_164 *u = uff_get_164(f, i);
    if (r)
        printf("58%s %s, node %d dir %+d / ref %d dir %+d, %ld %s %s points, %g..%g %s, '%s'\n",
               r->binary ? "b" : "", func_name(r->func_type), r->rsp_node, r->rsp_dir,
               r->ref_node, r->ref_dir, r->num_pts, r->is_complex ? "complex" : "real",
               r->ord_data_type == 2 || r->ord_data_type == 5 ? "single" : "double", r->x[0],
               r->x[r->num_pts - 1], r->abscissa.unit, r->id[0]);
    else if (ns)
        printf("%d %ld nodes\n", ns->dataset, ns->nnode);
    else if (m)
        printf("55 %s mode %d, %.6g Hz, damping %.4g, %ld nodes x %d values, '%s'\n",
               m->analysis_type == UFF_ANALYSIS_NORMAL_MODE ? "normal" : "complex",
               m->mode_number, m->frequency_hz, m->damping_ratio, m->nnode, m->ndv, m->id[0]);
    else if (t)
        printf("82 trace line %d, %ld nodes, '%s'\n", t->trace, t->nnode, t->id);
    else if (h)
        printf("151 header: model '%s', program '%s'\n", h->model_name, h->program);
    else if (u)
        printf("164 units %d '%s', length factor %g\n", u->code, u->description, u->length);
}

static ema_status rewrite(const uff_file *f, const char *out, int binary, ema_error *err)
{
    ema_atomic_file af;
    ema_status st = ema_atomic_open(&af, out, err);
    for (size_t i = 0; !st && i < uff_count(f); i++) {
        const uff_58 *r = uff_get_58(f, i);
        const uff_nodes *ns = uff_get_nodes(f, i);
        if (r)
            st = binary ? uff_write_58b(af.fp, out, r, UFF_LITTLE_ENDIAN, err)
                        : uff_write_58(af.fp, out, r, err);
        else if (ns && ns->dataset == 15)
            st = uff_write_15(af.fp, out, ns->node, (size_t)ns->nnode, err);
        else if (ns)
            st = uff_write_2411(af.fp, out, ns->node, (size_t)ns->nnode, err);
        else if (uff_get_55(f, i))
            st = uff_write_55(af.fp, out, uff_get_55(f, i), err);
        else if (uff_get_82(f, i))
            st = uff_write_82(af.fp, out, uff_get_82(f, i), err);
        else if (uff_get_151(f, i))
            st = uff_write_151(af.fp, out, uff_get_151(f, i), err);
        else if (uff_get_164(f, i))
            st = uff_write_164(af.fp, out, uff_get_164(f, i), err);
    }
    if (st) {
        ema_atomic_abort(&af);
        return st;
    }
    return ema_atomic_commit(&af, err);
}

int ema_cmd_uff(int argc, char **argv)
{
    static const struct option opts[] = {{"output", required_argument, NULL, 'o'},
                                          {"binary", no_argument, NULL, 'b'},
                                          {"help", no_argument, NULL, 'h'},
                                          {NULL, 0, NULL, 0}};
    const char *out = NULL;
    int binary = 0, c;
    optind = 1;
    while ((c = getopt_long(argc, argv, "o:h", opts, NULL)) != -1) {
        switch (c) {
        case 'o': out = optarg; break;
        case 'b': binary = 1; break;
        case 'h': usage(stdout); return EMA_EXIT_OK;
        default: return cli_usage_error("uff", "unknown option");
        }
    }
    if (optind >= argc)
        return cli_usage_error("uff", "needs at least one FILE");
    if (out && optind != argc - 1)
        return cli_usage_error("uff", "-o rewrites exactly one FILE");
    if (binary && !out)
        return cli_usage_error("uff", "--binary needs -o OUT");
    for (int k = optind; k < argc; k++) {
        uff_file *f = NULL;
        ema_error err;
        if (uff_read_file(argv[k], &f, &err))
            return cli_fail(&err);
        ema_status st = EMA_OK;
        if (out) {
            st = rewrite(f, out, binary, &err);
            if (!st)
                cli_note("uff: %zu datasets of %s written to %s", uff_count(f), argv[k], out);
        } else {
            for (size_t i = 0; i < uff_count(f); i++)
                list_one(argv[k], f, i);
            if (uff_skipped(f))
                printf("%s: %zu unknown datasets skipped\n", argv[k], uff_skipped(f));
        }
        uff_file_free(f);
        if (st)
            return cli_fail(&err);
    }
    return EMA_EXIT_OK;
}
